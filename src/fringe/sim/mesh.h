// Triangle meshes of the virtual scanner: import (STL, OBJ, PLY and every other format Assimp
// reads) and procedural generators for the built-in scenes (no downloads).
//
// Vertices are in the object's own frame, millimetres; a scene object places them with its
// pose and scale (scene.h).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace fringe {

/// An indexed triangle mesh. Triangles are counter-clockwise seen from outside (the outward
/// normal is (b − a) × (c − a)); open meshes are rendered two-sided.
struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;   ///< #V, mm, object frame.
  std::vector<Eigen::Vector3i> triangles;  ///< #T vertex indices.
  std::vector<Eigen::Vector3f> normals;    ///< #V unit vertex normals; empty = flat shading.
  std::vector<Eigen::Vector2f> uvs;        ///< #V texture coordinates in [0, 1]; may be empty.

  /// At least one triangle, finite vertices, indices in range, normals/uvs empty or one per
  /// vertex. On failure returns false and says why ("triangles[3]: index 12 >= 10 vertices").
  bool IsValid(std::string* why) const;
  /// Area-weighted vertex normals from the triangles (replaces `normals`).
  void ComputeVertexNormals();
  /// Axis-aligned bounds of the vertices, object frame, mm.
  Eigen::AlignedBox3d Bounds() const;
};

/// Reads a mesh file with Assimp (STL, OBJ, PLY, ...), joining all its meshes, triangulated,
/// identical vertices merged; keeps the file's texture coordinates (first channel) and
/// computes vertex normals when the file has none. Units are taken as millimetres. Throws
/// IoError when the file cannot be opened, FormatError naming the file when Assimp cannot
/// parse it or it holds no triangle.
TriangleMesh ReadMesh(const std::filesystem::path& path);

/// Writes a binary little-endian PLY (vertices, optional normals, triangles). Throws IoError.
void WriteMeshPly(const TriangleMesh& mesh, const std::filesystem::path& path);

/// A closed UV sphere centred at the origin with at least `min_triangles` triangles
/// (>= 8), smooth vertex normals.
TriangleMesh MakeSphereMesh(double radius_mm, int min_triangles);

/// A closed star-shaped surface: the UV sphere of MakeSphereMesh with each vertex moved to
/// radius_mm(d)·d along its unit direction d (object frame); area-weighted normals. Throws
/// InvalidArgumentError when the radius is not finite and > 0 at a vertex.
TriangleMesh MakeRadialMesh(const std::function<double(const Eigen::Vector3d&)>& radius_mm,
                            int min_triangles);

/// Radius (mm) of a closed molar along the unit direction d (object frame, y up towards the
/// crown): an 11 × 10 mm crown, 7 mm tall, with four cusps and a central fissure on a tapered
/// root stump, 14 mm overall. The built-in "tooth-360" scene meshes it.
double MolarRadiusMm(const Eigen::Vector3d& direction);

/// Radius (mm) of a closed head along d (y up, the face towards −z): a 140 × 180 × 170 mm
/// head with a nose, brows, eye sockets, cheeks, lips, chin and ears. The built-in
/// "head-360" scene meshes it.
double HeadRadiusMm(const Eigen::Vector3d& direction);

/// The surface (x, y, −height(x, y)) over [x0, x1] × [y0, y1] on an nx × ny vertex grid (>= 2
/// each): `height` is measured towards a camera looking along +z, and the triangles face −z
/// (towards that camera). Smooth vertex normals; uvs = the grid position in [0, 1]. Throws
/// InvalidArgumentError for nx or ny < 2 or an empty range.
TriangleMesh MakeHeightFieldMesh(const std::function<double(double, double)>& height_mm,
                                 double x0,
                                 double x1,
                                 double y0,
                                 double y1,
                                 int nx,
                                 int ny);

/// Height (mm, towards the viewer) of the face-like freeform surface at (x, y) mm: a head-sized
/// smooth dome (≈ 150 × 200 mm, 60 mm deep) with a nose, eye sockets, brows, cheeks, lips
/// and chin, all smooth (C¹); 0 outside the head. The built-in "face" scene meshes it.
double FaceHeightMm(double x_mm, double y_mm);

/// Height (mm, towards the viewer) of the tooth-like surface: a molar crown ≈ 10 × 11 mm,
/// 7 mm tall with steep walls, four cusps and a central fissure; 0 outside (the gum level).
double ToothHeightMm(double x_mm, double y_mm);

}  // namespace fringe
