#include "fringe/mesh/distance.h"

#include "fringe/core/error.h"
#include "fringe/mesh/open3d_internal.h"

#include <open3d/core/Tensor.h>
#include <open3d/t/geometry/RaycastingScene.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace fringe {

std::vector<float> SignedDistancesToMesh(std::span<const Eigen::Vector3f> points,
                                         const SurfaceMesh& reference) {
  CheckMesh(reference, "distances: reference");
  if (reference.triangles.empty()) {
    FRINGE_THROW(InvalidArgumentError) << "distances: the reference has no triangles";
  }
  for (size_t i = 0; i < points.size(); ++i) {
    if (!points[i].allFinite()) {
      FRINGE_THROW(InvalidArgumentError) << "distances: point " << i << " is not finite";
    }
  }
  std::vector<float> out(points.size(), 0.0f);
  if (points.empty()) return out;
  namespace core = open3d::core;
  const auto nv = static_cast<int64_t>(reference.vertices.size());
  const auto nt = static_cast<int64_t>(reference.triangles.size());
  std::vector<float> vertices(3 * nv);
  for (int64_t i = 0; i < nv; ++i) {
    for (int c = 0; c < 3; ++c) vertices[3 * i + c] = reference.vertices[i](c);
  }
  std::vector<uint32_t> triangles(3 * nt);
  for (int64_t i = 0; i < nt; ++i) {
    for (int c = 0; c < 3; ++c)
      triangles[3 * i + c] = static_cast<uint32_t>(reference.triangles[i](c));
  }
  open3d::t::geometry::RaycastingScene scene;
  scene.AddTriangles(core::Tensor(vertices, {nv, 3}, core::Float32),
                     core::Tensor(triangles, {nt, 3}, core::UInt32));
  const auto np = static_cast<int64_t>(points.size());
  std::vector<float> query(3 * np);
  for (int64_t i = 0; i < np; ++i) {
    for (int c = 0; c < 3; ++c) query[3 * i + c] = points[i](c);
  }
  auto result = scene.ComputeClosestPoints(core::Tensor(query, {np, 3}, core::Float32));
  const core::Tensor closest = result["points"].Contiguous();
  const core::Tensor ids = result["primitive_ids"].To(core::Int64).Contiguous();
  const core::Tensor uvs = result["primitive_uvs"].Contiguous();
  const core::Tensor face_normals = result["primitive_normals"].Contiguous();
  const float* c = closest.GetDataPtr<float>();
  const int64_t* id = ids.GetDataPtr<int64_t>();
  const float* uv = uvs.GetDataPtr<float>();
  const float* fn = face_normals.GetDataPtr<float>();
  const bool smooth = reference.normals.size() == reference.vertices.size();
  for (int64_t i = 0; i < np; ++i) {
    const Eigen::Vector3f q(c[3 * i], c[3 * i + 1], c[3 * i + 2]);
    const Eigen::Vector3f d = points[i] - q;
    Eigen::Vector3f n(fn[3 * i], fn[3 * i + 1], fn[3 * i + 2]);
    if (smooth && id[i] >= 0 && id[i] < nt) {
      // Barycentric (u, v) of the closest point: p = (1 − u − v)·a + u·b + v·c.
      const Eigen::Vector3i& t = reference.triangles[id[i]];
      const float u = uv[2 * i], v = uv[2 * i + 1];
      const Eigen::Vector3f interpolated = (1.0f - u - v) * reference.normals[t(0)] +
                                           u * reference.normals[t(1)] +
                                           v * reference.normals[t(2)];
      if (interpolated.squaredNorm() > 0.0f) n = interpolated;
    }
    const float distance = d.norm();
    out[i] = d.dot(n) < 0.0f ? -distance : distance;
  }
  return out;
}

DistanceSummary SummarizeDistances(std::span<const float> d) {
  DistanceSummary s;
  s.count = static_cast<long>(d.size());
  if (d.empty()) return s;
  double sum = 0.0, sum2 = 0.0;
  std::vector<float> abs(d.size());
  for (size_t i = 0; i < d.size(); ++i) {
    sum += d[i];
    sum2 += static_cast<double>(d[i]) * d[i];
    abs[i] = std::abs(d[i]);
  }
  const double n = static_cast<double>(d.size());
  s.mean_mm = sum / n;
  s.rms_mm = std::sqrt(sum2 / n);
  s.std_mm = std::sqrt(std::max(0.0, sum2 / n - s.mean_mm * s.mean_mm));
  auto p95 = abs.begin() + static_cast<long>(0.95 * (n - 1));
  std::nth_element(abs.begin(), p95, abs.end());
  s.p95_abs_mm = *p95;
  s.max_abs_mm = *std::max_element(abs.begin(), abs.end());
  return s;
}

std::string DistanceSummary::BriefReport() const {
  char line[256];
  std::snprintf(
      line,
      sizeof(line),
      "%ld points: mean %+.4f mm, RMS %.4f mm, sigma %.4f mm, |d| 95 %% %.4f mm, max %.4f mm",
      count,
      mean_mm,
      rms_mm,
      std_mm,
      p95_abs_mm,
      max_abs_mm);
  return line;
}

}  // namespace fringe
