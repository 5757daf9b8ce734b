#include "fringe/mesh/operations.h"

#include "fringe/core/error.h"
#include "fringe/core/names.h"
#include "fringe/mesh/open3d_internal.h"

#include <open3d/geometry/KDTreeSearchParam.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <tuple>

namespace fringe {
namespace {

constexpr NamedValue<SubdivisionScheme> kSubdivisionSchemeNames[] = {
    {SubdivisionScheme::kLoop, "loop"},
    {SubdivisionScheme::kMidpoint, "midpoint"},
};

template <typename T>
std::string Str(const T& value) {
  std::ostringstream s;
  s << value;
  return s.str();
}

template <typename Options>
void CheckOptions(const Options& options, std::string_view what) {
  std::string why;
  if (!options.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << what << " options: " << why;
}

void CheckTriangleMesh(const SurfaceMesh& mesh, std::string_view what) {
  CheckMesh(mesh, what);
  FRINGE_CHECK(mesh.HasTriangles()) << what << ": needs triangles (a point cloud has none)";
}

// Normalises carried normals (Open3D averages unit normals into shorter ones); a zero one
// stays zero.
void NormaliseNormals(SurfaceMesh* mesh) {
  tbb::parallel_for(std::size_t{0}, mesh->normals.size(), [&](std::size_t v) {
    const float length = mesh->normals[v].norm();
    mesh->normals[v] =
        length > 0.0f ? Eigen::Vector3f(mesh->normals[v] / length) : Eigen::Vector3f::Zero();
  });
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Decimation

bool DecimateOptions::IsValid(std::string* why) const {
  if (target_triangles < 0)
    return Fail(why, "target_triangles must be >= 0, got " + Str(target_triangles));
  if (!(std::isfinite(max_error) && max_error >= 0.0)) {
    return Fail(why, "max_error must be >= 0 and finite, got " + Str(max_error));
  }
  if (!(std::isfinite(boundary_weight) && boundary_weight > 0.0)) {
    return Fail(why, "boundary_weight must be > 0 and finite, got " + Str(boundary_weight));
  }
  if (target_triangles == 0 && max_error == 0.0) {
    return Fail(why, "set target_triangles or max_error (both are 0)");
  }
  return true;
}

SurfaceMesh DecimateMesh(const SurfaceMesh& mesh, const DecimateOptions& options) {
  CheckOptions(options, "decimation");
  CheckTriangleMesh(mesh, "decimation");
  const open3d::geometry::TriangleMesh in = mesh_internal::ToOpen3DMesh(mesh);
  const int target =
      static_cast<int>(std::min<long>(options.target_triangles, std::numeric_limits<int>::max()));
  const double max_error =
      options.max_error > 0.0 ? options.max_error : std::numeric_limits<double>::infinity();
  const auto out = in.SimplifyQuadricDecimation(target, max_error, options.boundary_weight);
  SurfaceMesh result = mesh_internal::FromOpen3DMesh(*out);
  NormaliseNormals(&result);
  // Open3D compacts the collapsed vertices away but keeps vertices no triangle used before.
  RemoveUnreferencedVertices(&result);
  return result;
}

// ---------------------------------------------------------------------------------------------
// Subdivision

const char* ToString(SubdivisionScheme scheme) { return NameOf(kSubdivisionSchemeNames, scheme); }

SubdivisionScheme ParseSubdivisionScheme(std::string_view name) {
  return ParseName(kSubdivisionSchemeNames, name, "subdivision scheme");
}

std::vector<SubdivisionScheme> AllSubdivisionSchemes() {
  return AllValues(kSubdivisionSchemeNames);
}

SurfaceMesh SubdivideMesh(const SurfaceMesh& mesh, SubdivisionScheme scheme, int iterations) {
  if (iterations < 0 || iterations > 8) {
    FRINGE_THROW(InvalidArgumentError)
        << "subdivision: iterations must be in [0, 8], got " << iterations;
  }
  CheckTriangleMesh(mesh, "subdivision");
  const open3d::geometry::TriangleMesh in = mesh_internal::ToOpen3DMesh(mesh);
  const auto out = scheme == SubdivisionScheme::kLoop ? in.SubdivideLoop(iterations)
                                                      : in.SubdivideMidpoint(iterations);
  SurfaceMesh result = mesh_internal::FromOpen3DMesh(*out);
  NormaliseNormals(&result);
  return result;
}

// ---------------------------------------------------------------------------------------------
// Normals and Poisson reconstruction

void EstimateCloudNormals(SurfaceMesh* cloud, int k_neighbours, const Eigen::Vector3f& viewpoint) {
  if (k_neighbours < 3) {
    FRINGE_THROW(InvalidArgumentError)
        << "normal estimation: k_neighbours must be >= 3, got " << k_neighbours;
  }
  CheckMesh(*cloud, "normal estimation");
  if (cloud->VertexCount() < 3) {
    FRINGE_THROW(InvalidArgumentError)
        << "normal estimation: needs at least 3 vertices, got " << cloud->VertexCount();
  }
  SurfaceMesh points;
  points.vertices = cloud->vertices;  // without old normals: Open3D would orient to them
  open3d::geometry::PointCloud o3d = mesh_internal::ToOpen3DCloud(points);
  o3d.EstimateNormals(open3d::geometry::KDTreeSearchParamKNN(k_neighbours),
                      /*fast_normal_computation=*/true);
  o3d.OrientNormalsTowardsCameraLocation(viewpoint.cast<double>());
  cloud->normals.resize(o3d.normals_.size());
  for (std::size_t v = 0; v < o3d.normals_.size(); ++v) {
    cloud->normals[v] = o3d.normals_[v].cast<float>();
  }
  NormaliseNormals(cloud);
}

bool PoissonOptions::IsValid(std::string* why) const {
  if (depth < 1 || depth > 16) return Fail(why, "depth must be in [1, 16], got " + Str(depth));
  if (!(scale >= 1.0f && scale <= 4.0f)) {
    return Fail(why, "scale must be in [1, 4], got " + Str(scale));
  }
  if (!(trim_density_quantile >= 0.0 && trim_density_quantile < 1.0)) {
    return Fail(why, "trim_density_quantile must be in [0, 1), got " + Str(trim_density_quantile));
  }
  if (threads < 0) return Fail(why, "threads must be >= 0, got " + Str(threads));
  return true;
}

PoissonResult ReconstructPoisson(const SurfaceMesh& oriented_points,
                                 const PoissonOptions& options) {
  CheckOptions(options, "Poisson");
  CheckMesh(oriented_points, "Poisson reconstruction");
  if (oriented_points.normals.empty()) {
    FRINGE_THROW(InvalidArgumentError)
        << "Poisson reconstruction needs oriented points (normals); estimate them first";
  }
  const open3d::geometry::PointCloud cloud = mesh_internal::ToOpen3DCloud(oriented_points);
  auto [o3d_mesh, densities] = open3d::geometry::TriangleMesh::CreateFromPointCloudPoisson(
      cloud,
      static_cast<std::size_t>(options.depth),
      /*width=*/0.0f,
      options.scale,
      options.linear_fit,
      options.threads == 0 ? -1 : options.threads);
  PoissonResult result;
  result.mesh = mesh_internal::FromOpen3DMesh(*o3d_mesh);
  if (result.mesh.VertexCount() == 0) {
    FRINGE_THROW(InvalidArgumentError)
        << "Poisson reconstruction: no surface from " << oriented_points.VertexCount()
        << " oriented points (too few, or all in one place)";
  }
  if (result.mesh.normals.size() != result.mesh.VertexCount()) {
    ComputeVertexNormals(&result.mesh);
  } else {
    NormaliseNormals(&result.mesh);
  }
  result.densities = std::move(densities);
  FRINGE_CHECK_EQ(result.densities.size(), result.mesh.VertexCount())
      << "Poisson reconstruction: one density per vertex";

  if (options.trim_density_quantile > 0.0) {
    std::vector<double> sorted = result.densities;
    const auto rank = static_cast<std::size_t>(
        std::floor(options.trim_density_quantile * static_cast<double>(sorted.size() - 1)));
    std::nth_element(
        sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(rank), sorted.end());
    const double threshold = sorted[rank];
    std::vector<std::uint8_t> keep(result.densities.size());
    std::vector<double> kept_densities;
    kept_densities.reserve(result.densities.size());
    for (std::size_t v = 0; v < keep.size(); ++v) {
      keep[v] = result.densities[v] >= threshold ? 1 : 0;
      if (keep[v] != 0) kept_densities.push_back(result.densities[v]);
    }
    result.trimmed_vertices = static_cast<long>(keep.size() - kept_densities.size());
    if (result.trimmed_vertices > 0) {
      result.mesh = SelectVertices(result.mesh, keep);
      result.densities = std::move(kept_densities);
    }
  }
  return result;
}

// ---------------------------------------------------------------------------------------------
// Connected components

bool ComponentFilterOptions::IsValid(std::string* why) const {
  if (min_triangles < 0) return Fail(why, "min_triangles must be >= 0, got " + Str(min_triangles));
  if (!(std::isfinite(min_area_mm2) && min_area_mm2 >= 0.0)) {
    return Fail(why, "min_area_mm2 must be >= 0 and finite, got " + Str(min_area_mm2));
  }
  return true;
}

SurfaceMesh RemoveSmallComponents(const SurfaceMesh& mesh,
                                  const ComponentFilterOptions& options,
                                  ComponentSummary* summary) {
  CheckOptions(options, "component filter");
  CheckTriangleMesh(mesh, "component filter");
  open3d::geometry::TriangleMesh o3d;
  o3d.vertices_.resize(mesh.VertexCount());
  for (std::size_t v = 0; v < mesh.VertexCount(); ++v) {
    o3d.vertices_[v] = mesh.vertices[v].cast<double>();
  }
  o3d.triangles_.assign(mesh.triangles.begin(), mesh.triangles.end());
  const auto [cluster_of, cluster_triangles, cluster_area] = o3d.ClusterConnectedTriangles();

  const std::size_t clusters = cluster_triangles.size();
  std::vector<std::uint8_t> keep_cluster(clusters, 1);
  for (std::size_t c = 0; c < clusters; ++c) {
    if (static_cast<long>(cluster_triangles[c]) < options.min_triangles ||
        cluster_area[c] < options.min_area_mm2) {
      keep_cluster[c] = 0;
    }
  }
  if (options.largest_only) {
    // Open3D numbers the clusters in the order of their lowest triangle index.
    std::size_t best = clusters;
    for (std::size_t c = 0; c < clusters; ++c) {
      if (keep_cluster[c] != 0 &&
          (best == clusters || cluster_triangles[c] > cluster_triangles[best])) {
        best = c;
      }
    }
    for (std::size_t c = 0; c < clusters; ++c) keep_cluster[c] = c == best ? 1 : 0;
  }
  std::vector<std::uint8_t> keep(mesh.TriangleCount());
  long removed_triangles = 0;
  for (std::size_t t = 0; t < keep.size(); ++t) {
    keep[t] = keep_cluster[static_cast<std::size_t>(cluster_of[t])];
    if (keep[t] == 0) ++removed_triangles;
  }
  if (summary != nullptr) {
    summary->components = static_cast<long>(clusters);
    summary->removed_components =
        static_cast<long>(std::count(keep_cluster.begin(), keep_cluster.end(), 0));
    summary->removed_triangles = removed_triangles;
  }
  return SelectTriangles(mesh, keep);
}

}  // namespace fringe
