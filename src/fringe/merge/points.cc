#include "fringe/merge/points.h"

#include "fringe/core/error.h"
#include "fringe/core/timing.h"
#include "fringe/merge/merge_internal.h"

#include <chrono>
#include <cmath>
#include <cstdio>

namespace fringe {
namespace {

using Clock = std::chrono::steady_clock;

void CheckInputs(std::span<const MergeView> views, const PoissonMergeOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "merge: " << why;
  if (views.empty()) FRINGE_THROW(InvalidArgumentError) << "merge: no views";
  for (std::size_t i = 0; i < views.size(); ++i) {
    CheckMergeView(views[i], static_cast<int>(i), /*needs_camera=*/false);
  }
}

// The samples of one view, in the view frame, normals facing its viewpoint.
SurfaceMesh ViewPoints(const MergeView& view,
                       const PoissonMergeOptions& options,
                       bool colors,
                       bool* estimated) {
  const cv::Mat usable = merge_internal::MergeablePixels(view);
  const OrganizedMap& map = view.map;
  const bool has_normals = !map.normals.empty();
  const Eigen::Vector3f viewpoint = view.view.viewpoint;
  SurfaceMesh cloud;
  for (int r = 0; r < usable.rows; r += options.stride) {
    const std::uint8_t* u = usable.ptr<std::uint8_t>(r);
    const cv::Vec3f* xyz = map.xyz.ptr<cv::Vec3f>(r);
    for (int c = 0; c < usable.cols; c += options.stride) {
      if (!u[c]) continue;
      const Eigen::Vector3f p(xyz[c][0], xyz[c][1], xyz[c][2]);
      if (has_normals) {
        const cv::Vec3f& n = map.normals.at<cv::Vec3f>(r, c);
        Eigen::Vector3f normal(n[0], n[1], n[2]);
        const float norm = normal.norm();
        if (!(std::isfinite(norm) && norm > 0.0f)) continue;
        normal /= norm;
        if (normal.dot(viewpoint - p) < 0.0f) normal = -normal;
        cloud.normals.push_back(normal);
      }
      cloud.vertices.push_back(p);
      if (colors)
        cloud.colors.push_back(merge_internal::ToRgb8(merge_internal::TexelRgb(map.texture, r, c)));
    }
  }
  *estimated = !has_normals;
  if (!has_normals && cloud.VertexCount() >= 3) {
    EstimateCloudNormals(&cloud, options.normal_neighbours, viewpoint);
  }
  return cloud;
}

}  // namespace

bool PoissonMergeOptions::IsValid(std::string* why) const {
  if (stride < 1 || stride > 64)
    return Fail(why, "stride must be in [1, 64], got " + std::to_string(stride));
  if (normal_neighbours < 3) {
    return Fail(why, "normal_neighbours must be >= 3, got " + std::to_string(normal_neighbours));
  }
  std::string inner;
  if (!poisson.IsValid(&inner)) return Fail(why, "poisson: " + inner);
  return true;
}

std::string PoissonMergeReport::BriefReport() const {
  char buffer[320];
  std::snprintf(buffer,
                sizeof(buffer),
                "Poisson: %zu views, %ld points, %ld vertices, %ld triangles (%ld trimmed), "
                "points %.0f ms, Poisson %.0f ms",
                points_per_view.size(),
                points,
                vertices,
                triangles,
                trimmed_vertices,
                points_ms,
                poisson_ms);
  return buffer;
}

namespace {

SurfaceMesh GatherPoints(std::span<const MergeView> views,
                         const PoissonMergeOptions& options,
                         PoissonMergeReport* report,
                         const ProgressCallback& progress) {
  const auto start = Clock::now();
  bool colors = options.colors;
  for (const MergeView& view : views) colors = colors && !view.map.texture.empty();
  Progress stage(progress, "Poisson points", static_cast<long>(views.size()));
  SurfaceMesh all;
  PoissonMergeReport out;
  for (std::size_t i = 0; i < views.size(); ++i) {
    bool estimated = false;
    SurfaceMesh cloud = ViewPoints(views[i], options, colors, &estimated);
    if (cloud.VertexCount() < 3 || cloud.normals.size() != cloud.VertexCount()) {
      FRINGE_THROW(InvalidArgumentError)
          << "merge: view " << i << " has " << cloud.VertexCount()
          << " points with normals at stride " << options.stride << " (at least 3 needed)";
    }
    TransformMesh(&cloud, views[i].world_from_view);
    out.views_with_estimated_normals += estimated;
    out.points_per_view.push_back(static_cast<long>(cloud.VertexCount()));
    all.vertices.insert(all.vertices.end(), cloud.vertices.begin(), cloud.vertices.end());
    all.normals.insert(all.normals.end(), cloud.normals.begin(), cloud.normals.end());
    all.colors.insert(all.colors.end(), cloud.colors.begin(), cloud.colors.end());
    stage.Advance();
  }
  out.points = static_cast<long>(all.VertexCount());
  out.points_ms = MillisecondsSince(start);
  if (report) *report = std::move(out);
  return all;
}

}  // namespace

SurfaceMesh MergeViewPoints(std::span<const MergeView> views,
                            const PoissonMergeOptions& options,
                            PoissonMergeReport* report) {
  CheckInputs(views, options);
  return GatherPoints(views, options, report, {});
}

SurfaceMesh MergePoisson(std::span<const MergeView> views,
                         const PoissonMergeOptions& options,
                         PoissonMergeReport* report,
                         const ProgressCallback& progress) {
  CheckInputs(views, options);
  PoissonMergeReport out;
  const SurfaceMesh points = GatherPoints(views, options, &out, progress);
  const auto start = Clock::now();
  Progress stage(progress, "Poisson reconstruction", 1);
  PoissonResult result = ReconstructPoisson(points, options.poisson);
  if (points.colors.empty()) result.mesh.colors.clear();  // Open3D gives zeros otherwise.
  stage.Advance();
  out.poisson_ms = MillisecondsSince(start);
  out.vertices = static_cast<long>(result.mesh.VertexCount());
  out.triangles = static_cast<long>(result.mesh.TriangleCount());
  out.trimmed_vertices = result.trimmed_vertices;
  if (report) *report = std::move(out);
  return std::move(result.mesh);
}

}  // namespace fringe
