// Triangle meshes and point clouds of a finished scan, the type every mesh/ step reads and
// writes. A point cloud is a SurfaceMesh without triangles.
//
// Frames and units follow DESIGN.md: vertices in the camera frame (or whatever frame a
// transform moved them to), millimetres. Triangles are counter-clockwise seen from the side
// their normal (b − a) × (c − a) points to; meshes made from a scan face the camera.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace fringe {

using Rgb8 = Eigen::Matrix<std::uint8_t, 3, 1>;

/// An indexed triangle mesh with optional per-vertex attributes; every attribute vector is
/// empty or has one entry per vertex.
struct SurfaceMesh {
  std::vector<Eigen::Vector3f> vertices;   ///< #V, mm.
  std::vector<Eigen::Vector3i> triangles;  ///< #T vertex indices; empty: a point cloud.
  std::vector<Eigen::Vector3f> normals;    ///< #V unit vertex normals, or empty.
  std::vector<Rgb8> colors;                ///< #V RGB texture, or empty.
  std::vector<float> quality;              ///< #V fringe modulation B (DN), or empty.
  /// #V texture coordinates into `texture`, or empty: u = (column + 0.5) / width,
  /// v = (row + 0.5) / height, image convention (v grows downwards; OBJ writers flip it).
  std::vector<Eigen::Vector2f> uvs;
  /// #V (column, row) of the organized-map pixel each vertex came from, or empty.
  std::vector<Eigen::Vector2i> pixels;
  /// The image `uvs` point into (CV_8UC1 grey or CV_8UC3 BGR), or empty.
  cv::Mat texture;

  std::size_t VertexCount() const { return vertices.size(); }
  std::size_t TriangleCount() const { return triangles.size(); }
  bool HasTriangles() const { return !triangles.empty(); }

  /// At least one vertex; every vertex finite; attribute counts equal to #V; triangle
  /// indices in range and three distinct vertices per triangle; `texture` present when
  /// `uvs` are. On failure returns false and says why in `why` (optional), e.g.
  /// "triangles[3]: index 12 >= 10 vertices" or "colors: 9 entries for 10 vertices".
  bool IsValid(std::string* why = nullptr) const;
};

/// Throws InvalidArgumentError "<what>: <reason>" when !mesh.IsValid().
void CheckMesh(const SurfaceMesh& mesh, std::string_view what);

/// #T unit face normals (b − a) × (c − a) / |…|; zero for a triangle of zero area.
std::vector<Eigen::Vector3f> ComputeFaceNormals(const SurfaceMesh& mesh);

/// Replaces `normals` with area-weighted vertex normals of the triangles (unit; a vertex in
/// no triangle of non-zero area gets (0, 0, 0)). Requires triangles.
void ComputeVertexNormals(SurfaceMesh* mesh);

/// The vertices with keep[v] != 0 and the triangles whose three vertices are all kept,
/// attributes carried along and indices renumbered. keep  #V. Throws InvalidArgumentError
/// when keep.size() != #V.
SurfaceMesh SelectVertices(const SurfaceMesh& mesh, const std::vector<std::uint8_t>& keep);

/// The triangles with keep[t] != 0 and the vertices they use (unreferenced vertices are
/// dropped). keep  #T. Throws InvalidArgumentError when keep.size() != #T.
SurfaceMesh SelectTriangles(const SurfaceMesh& mesh, const std::vector<std::uint8_t>& keep);

/// Drops the vertices no triangle uses (no-op for a point cloud).
void RemoveUnreferencedVertices(SurfaceMesh* mesh);

/// Moves every vertex to pose · (scale · v) and rotates the normals (scale > 0; a negative
/// or zero scale throws InvalidArgumentError). Units stay millimetres.
void TransformMesh(SurfaceMesh* mesh, const Eigen::Isometry3d& pose, double scale = 1.0);

/// Axis-aligned bounds of the vertices (empty box for no vertices).
Eigen::AlignedBox3f MeshBounds(const SurfaceMesh& mesh);

/// Sum of the triangle areas, mm².
double SurfaceArea(const SurfaceMesh& mesh);

}  // namespace fringe
