#include "fringe/mesh/open3d_internal.h"

#include <algorithm>
#include <cmath>

namespace fringe::mesh_internal {
namespace {

Eigen::Vector3d ColorToUnit(const Rgb8& c) { return c.cast<double>() / 255.0; }

Rgb8 UnitToColor(const Eigen::Vector3d& c) {
  Rgb8 out;
  for (int i = 0; i < 3; ++i) {
    out(i) = static_cast<std::uint8_t>(std::lround(std::clamp(c(i), 0.0, 1.0) * 255.0));
  }
  return out;
}

template <typename Geometry>
void CopyVertexAttributes(const SurfaceMesh& mesh,
                          std::vector<Eigen::Vector3d>* points,
                          std::vector<Eigen::Vector3d>* normals,
                          std::vector<Eigen::Vector3d>* colors) {
  points->resize(mesh.vertices.size());
  for (std::size_t v = 0; v < mesh.vertices.size(); ++v)
    (*points)[v] = mesh.vertices[v].cast<double>();
  normals->resize(mesh.normals.size());
  for (std::size_t v = 0; v < mesh.normals.size(); ++v)
    (*normals)[v] = mesh.normals[v].cast<double>();
  colors->resize(mesh.colors.size());
  for (std::size_t v = 0; v < mesh.colors.size(); ++v) (*colors)[v] = ColorToUnit(mesh.colors[v]);
}

void CopyBack(const std::vector<Eigen::Vector3d>& points,
              const std::vector<Eigen::Vector3d>& normals,
              const std::vector<Eigen::Vector3d>& colors,
              SurfaceMesh* out) {
  out->vertices.resize(points.size());
  for (std::size_t v = 0; v < points.size(); ++v) out->vertices[v] = points[v].cast<float>();
  if (normals.size() == points.size()) {
    out->normals.resize(points.size());
    for (std::size_t v = 0; v < points.size(); ++v) out->normals[v] = normals[v].cast<float>();
  }
  if (colors.size() == points.size()) {
    out->colors.resize(points.size());
    for (std::size_t v = 0; v < points.size(); ++v) out->colors[v] = UnitToColor(colors[v]);
  }
}

}  // namespace

open3d::geometry::TriangleMesh ToOpen3DMesh(const SurfaceMesh& mesh) {
  open3d::geometry::TriangleMesh out;
  CopyVertexAttributes<open3d::geometry::TriangleMesh>(
      mesh, &out.vertices_, &out.vertex_normals_, &out.vertex_colors_);
  out.triangles_.resize(mesh.triangles.size());
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) out.triangles_[t] = mesh.triangles[t];
  return out;
}

open3d::geometry::PointCloud ToOpen3DCloud(const SurfaceMesh& mesh) {
  open3d::geometry::PointCloud out;
  CopyVertexAttributes<open3d::geometry::PointCloud>(
      mesh, &out.points_, &out.normals_, &out.colors_);
  return out;
}

SurfaceMesh FromOpen3DMesh(const open3d::geometry::TriangleMesh& mesh) {
  SurfaceMesh out;
  CopyBack(mesh.vertices_, mesh.vertex_normals_, mesh.vertex_colors_, &out);
  out.triangles.assign(mesh.triangles_.begin(), mesh.triangles_.end());
  return out;
}

SurfaceMesh FromOpen3DCloud(const open3d::geometry::PointCloud& cloud) {
  SurfaceMesh out;
  CopyBack(cloud.points_, cloud.normals_, cloud.colors_, &out);
  return out;
}

}  // namespace fringe::mesh_internal
