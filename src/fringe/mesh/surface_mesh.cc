#include "fringe/mesh/surface_mesh.h"

#include "fringe/core/error.h"

#include <tbb/parallel_for.h>

#include <cmath>
#include <sstream>

namespace fringe {
namespace {

template <typename T>
bool CheckCount(const std::vector<T>& attribute,
                const char* name,
                std::size_t vertex_count,
                std::string* why) {
  if (attribute.empty() || attribute.size() == vertex_count) return true;
  if (why != nullptr) {
    *why = std::string(name) + ": " + std::to_string(attribute.size()) + " entries for " +
           std::to_string(vertex_count) + " vertices";
  }
  return false;
}

template <typename T>
void KeepEntries(std::vector<T>* attribute, const std::vector<int>& new_index, int new_count) {
  if (attribute->empty()) return;
  std::vector<T> kept(static_cast<std::size_t>(new_count));
  for (std::size_t v = 0; v < new_index.size(); ++v) {
    if (new_index[v] >= 0) kept[static_cast<std::size_t>(new_index[v])] = (*attribute)[v];
  }
  *attribute = std::move(kept);
}

// Renumbers the vertices by `new_index` (-1 = dropped) and drops the triangles that use a
// dropped vertex.
void Renumber(SurfaceMesh* mesh, const std::vector<int>& new_index, int new_count) {
  std::vector<Eigen::Vector3i> triangles;
  triangles.reserve(mesh->triangles.size());
  for (const Eigen::Vector3i& t : mesh->triangles) {
    const Eigen::Vector3i m(new_index[t(0)], new_index[t(1)], new_index[t(2)]);
    if (m.minCoeff() >= 0) triangles.push_back(m);
  }
  mesh->triangles = std::move(triangles);
  KeepEntries(&mesh->vertices, new_index, new_count);
  KeepEntries(&mesh->normals, new_index, new_count);
  KeepEntries(&mesh->colors, new_index, new_count);
  KeepEntries(&mesh->quality, new_index, new_count);
  KeepEntries(&mesh->uvs, new_index, new_count);
  KeepEntries(&mesh->pixels, new_index, new_count);
}

}  // namespace

bool SurfaceMesh::IsValid(std::string* why) const {
  const std::size_t n = vertices.size();
  if (n == 0) {
    if (why != nullptr) *why = "no vertices";
    return false;
  }
  for (std::size_t v = 0; v < n; ++v) {
    if (!vertices[v].allFinite()) {
      if (why != nullptr) {
        std::ostringstream s;
        s << "vertices[" << v << "] is not finite (" << vertices[v].transpose() << ")";
        *why = s.str();
      }
      return false;
    }
  }
  if (!CheckCount(normals, "normals", n, why) || !CheckCount(colors, "colors", n, why) ||
      !CheckCount(quality, "quality", n, why) || !CheckCount(uvs, "uvs", n, why) ||
      !CheckCount(pixels, "pixels", n, why)) {
    return false;
  }
  for (std::size_t t = 0; t < triangles.size(); ++t) {
    const Eigen::Vector3i& f = triangles[t];
    for (int i = 0; i < 3; ++i) {
      if (f(i) < 0 || static_cast<std::size_t>(f(i)) >= n) {
        if (why != nullptr) {
          *why = "triangles[" + std::to_string(t) + "]: index " + std::to_string(f(i)) +
                 (f(i) < 0 ? " < 0" : " >= " + std::to_string(n) + " vertices");
        }
        return false;
      }
    }
    if (f(0) == f(1) || f(1) == f(2) || f(0) == f(2)) {
      if (why != nullptr) {
        *why = "triangles[" + std::to_string(t) + "] is degenerate (vertex " +
               std::to_string(f(0) == f(1) || f(0) == f(2) ? f(0) : f(1)) + " twice)";
      }
      return false;
    }
  }
  if (!uvs.empty() && texture.empty()) {
    if (why != nullptr) *why = "uvs without a texture image";
    return false;
  }
  return true;
}

void CheckMesh(const SurfaceMesh& mesh, std::string_view what) {
  std::string why;
  if (!mesh.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << what << ": " << why;
}

std::vector<Eigen::Vector3f> ComputeFaceNormals(const SurfaceMesh& mesh) {
  std::vector<Eigen::Vector3f> normals(mesh.triangles.size());
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, mesh.triangles.size(), 4096),
      [&](const tbb::blocked_range<std::size_t>& range) {
        for (std::size_t t = range.begin(); t != range.end(); ++t) {
          const Eigen::Vector3i& f = mesh.triangles[t];
          const Eigen::Vector3f& a = mesh.vertices[f(0)];
          const Eigen::Vector3f n = (mesh.vertices[f(1)] - a).cross(mesh.vertices[f(2)] - a);
          const float length = n.norm();
          normals[t] = length > 0.0f ? Eigen::Vector3f(n / length) : Eigen::Vector3f::Zero();
        }
      });
  return normals;
}

void ComputeVertexNormals(SurfaceMesh* mesh) {
  FRINGE_CHECK(mesh->HasTriangles()) << "vertex normals need triangles (a point cloud has none)";
  // Accumulate per vertex the un-normalised face normals (|n| = 2 × area): area weighting.
  std::vector<Eigen::Vector3f> sum(mesh->vertices.size(), Eigen::Vector3f::Zero());
  for (const Eigen::Vector3i& f : mesh->triangles) {
    const Eigen::Vector3f& a = mesh->vertices[f(0)];
    const Eigen::Vector3f n = (mesh->vertices[f(1)] - a).cross(mesh->vertices[f(2)] - a);
    for (int i = 0; i < 3; ++i) sum[f(i)] += n;
  }
  tbb::parallel_for(std::size_t{0}, sum.size(), [&](std::size_t v) {
    const float length = sum[v].norm();
    sum[v] = length > 0.0f ? Eigen::Vector3f(sum[v] / length) : Eigen::Vector3f::Zero();
  });
  mesh->normals = std::move(sum);
}

SurfaceMesh SelectVertices(const SurfaceMesh& mesh, const std::vector<std::uint8_t>& keep) {
  FRINGE_CHECK_EQ(keep.size(), mesh.vertices.size()) << "SelectVertices: one flag per vertex";
  std::vector<int> new_index(keep.size(), -1);
  int count = 0;
  for (std::size_t v = 0; v < keep.size(); ++v) {
    if (keep[v] != 0) new_index[v] = count++;
  }
  SurfaceMesh out = mesh;
  Renumber(&out, new_index, count);
  return out;
}

SurfaceMesh SelectTriangles(const SurfaceMesh& mesh, const std::vector<std::uint8_t>& keep) {
  FRINGE_CHECK_EQ(keep.size(), mesh.triangles.size()) << "SelectTriangles: one flag per triangle";
  SurfaceMesh out = mesh;
  out.triangles.clear();
  for (std::size_t t = 0; t < keep.size(); ++t) {
    if (keep[t] != 0) out.triangles.push_back(mesh.triangles[t]);
  }
  RemoveUnreferencedVertices(&out);
  return out;
}

void RemoveUnreferencedVertices(SurfaceMesh* mesh) {
  if (!mesh->HasTriangles()) return;
  std::vector<std::uint8_t> used(mesh->vertices.size(), 0);
  for (const Eigen::Vector3i& f : mesh->triangles) used[f(0)] = used[f(1)] = used[f(2)] = 1;
  std::vector<int> new_index(used.size(), -1);
  int count = 0;
  for (std::size_t v = 0; v < used.size(); ++v) {
    if (used[v] != 0) new_index[v] = count++;
  }
  if (static_cast<std::size_t>(count) == used.size()) return;
  Renumber(mesh, new_index, count);
}

void TransformMesh(SurfaceMesh* mesh, const Eigen::Isometry3d& pose, double scale) {
  FRINGE_CHECK(std::isfinite(scale) && scale > 0.0)
      << "transform: scale must be > 0, got " << scale;
  const Eigen::Matrix3f rotation = pose.linear().cast<float>();
  const Eigen::Vector3f translation = pose.translation().cast<float>();
  const float s = static_cast<float>(scale);
  tbb::parallel_for(std::size_t{0}, mesh->vertices.size(), [&](std::size_t v) {
    mesh->vertices[v] = rotation * (s * mesh->vertices[v]) + translation;
  });
  for (Eigen::Vector3f& n : mesh->normals) n = rotation * n;
}

Eigen::AlignedBox3f MeshBounds(const SurfaceMesh& mesh) {
  Eigen::AlignedBox3f box;
  for (const Eigen::Vector3f& v : mesh.vertices) box.extend(v);
  return box;
}

double SurfaceArea(const SurfaceMesh& mesh) {
  double area = 0.0;
  for (const Eigen::Vector3i& f : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[f(0)].cast<double>();
    area += 0.5 * (mesh.vertices[f(1)].cast<double>() - a)
                      .cross(mesh.vertices[f(2)].cast<double>() - a)
                      .norm();
  }
  return area;
}

}  // namespace fringe
