#include "fringe/mesh/distance.h"

#include "fringe/core/error.h"
#include "fringe/mesh/open3d_internal.h"
#include "fringe/mesh/topology.h"

#include <open3d/geometry/KDTreeFlann.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace fringe {

namespace {

// Closest point of triangle (a, b, c) to p (Ericson, Real-Time Collision Detection, 5.1.5),
// with its barycentric weights (wa, wb, wc).
Eigen::Vector3d ClosestOnTriangle(const Eigen::Vector3d& p,
                                  const Eigen::Vector3d& a,
                                  const Eigen::Vector3d& b,
                                  const Eigen::Vector3d& c,
                                  Eigen::Vector3d* weights) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return *weights = {1, 0, 0}, a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return *weights = {0, 1, 0}, b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    const double v = d1 / (d1 - d3);
    return *weights = {1 - v, v, 0}, a + v * ab;
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return *weights = {0, 0, 1}, c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    const double w = d2 / (d2 - d6);
    return *weights = {1 - w, 0, w}, a + w * ac;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return *weights = {0, 1 - w, w}, b + w * (c - b);
  }
  const double denom = 1.0 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  return *weights = {1 - v - w, v, w}, a + ab * v + ac * w;
}

}  // namespace

std::vector<float> SignedDistancesToMesh(std::span<const Eigen::Vector3f> points,
                                         const SurfaceMesh& reference) {
  std::vector<float> out;
  SignedDistancesToMesh(points, reference, &out, nullptr);
  return out;
}

void SignedDistancesToMesh(std::span<const Eigen::Vector3f> points,
                           const SurfaceMesh& reference,
                           std::vector<float>* distances_mm,
                           std::vector<int>* closest_triangles) {
  CheckMesh(reference, "distances: reference");
  if (reference.triangles.empty()) {
    FRINGE_THROW(InvalidArgumentError) << "distances: the reference has no triangles";
  }
  for (size_t i = 0; i < points.size(); ++i) {
    if (!points[i].allFinite()) {
      FRINGE_THROW(InvalidArgumentError) << "distances: point " << i << " is not finite";
    }
  }
  std::vector<float> local;
  std::vector<float>& out = distances_mm != nullptr ? *distances_mm : local;
  out.assign(points.size(), 0.0f);
  if (closest_triangles != nullptr) closest_triangles->assign(points.size(), -1);
  if (points.empty()) return;
  // The k nearest reference vertices of each point, then the exact closest point over the
  // triangles around them.
  const open3d::geometry::PointCloud cloud = mesh_internal::ToOpen3DCloud(reference);
  const open3d::geometry::KDTreeFlann tree(cloud);
  const VertexFaces faces = BuildVertexFaces(reference);
  const std::vector<Eigen::Vector3f> face_normals = ComputeFaceNormals(reference);
  const bool smooth = reference.normals.size() == reference.vertices.size();
  constexpr int kNearest = 8;
  tbb::parallel_for(
      tbb::blocked_range<size_t>(0, points.size(), 512),
      [&](const tbb::blocked_range<size_t>& range) {
        std::vector<int> index(kNearest);
        std::vector<double> distance2(kNearest);
        for (size_t i = range.begin(); i < range.end(); ++i) {
          const Eigen::Vector3d p = points[i].cast<double>();
          const int found = tree.SearchKNN(p, kNearest, index, distance2);
          double best = HUGE_VAL;
          Eigen::Vector3d best_point = p, best_weights = Eigen::Vector3d::Zero();
          int best_triangle = -1;
          for (int k = 0; k < found; ++k) {
            for (int t : faces.Of(index[k])) {
              const Eigen::Vector3i& tri = reference.triangles[t];
              Eigen::Vector3d w;
              const Eigen::Vector3d q = ClosestOnTriangle(p,
                                                          reference.vertices[tri(0)].cast<double>(),
                                                          reference.vertices[tri(1)].cast<double>(),
                                                          reference.vertices[tri(2)].cast<double>(),
                                                          &w);
              const double d2 = (p - q).squaredNorm();
              if (d2 < best) best = d2, best_point = q, best_weights = w, best_triangle = t;
            }
          }
          if (best_triangle < 0) {  // isolated vertices only: the distance to the nearest one
            out[i] = static_cast<float>(std::sqrt(distance2[0]));
            continue;
          }
          if (closest_triangles != nullptr) (*closest_triangles)[i] = best_triangle;
          const Eigen::Vector3i& tri = reference.triangles[best_triangle];
          Eigen::Vector3d n = face_normals[best_triangle].cast<double>();
          if (smooth) {
            const Eigen::Vector3d interpolated =
                best_weights(0) * reference.normals[tri(0)].cast<double>() +
                best_weights(1) * reference.normals[tri(1)].cast<double>() +
                best_weights(2) * reference.normals[tri(2)].cast<double>();
            if (interpolated.squaredNorm() > 0.0) n = interpolated;
          }
          const double distance = std::sqrt(best);
          out[i] = static_cast<float>((p - best_point).dot(n) < 0.0 ? -distance : distance);
        }
      });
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
