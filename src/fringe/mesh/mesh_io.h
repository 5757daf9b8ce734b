// Mesh and point-cloud files: PLY, OBJ (+ MTL and texture image) and STL, read and written
// with every SurfaceMesh attribute each format can hold.
//
// Written by hand rather than with Open3D's io: Open3D returns only true/false (no message
// naming the file and the line), keeps no quality, stores uvs per triangle corner instead of
// per vertex, and writes no MeshLab vertex colours in OBJ. Files written here open in
// MeshLab and Open3D (mesh_io_open3d_test.py reads them back with Open3D).
//
// What each format holds:
//   attribute   PLY                          OBJ                         STL
//   vertices    float x y z                  v x y z                     per face, welded
//   triangles   list uchar int               f (fan-triangulated)        yes
//   normals     float nx ny nz               vn                          face normals only
//   colors      uchar red green blue         v x y z r g b (0..1)        no
//   quality     float quality                no                          no
//   uvs         float texture_u texture_v    vt                          no
//   texture     <stem>.png, "comment         <stem>.mtl map_Kd           no
//               TextureFile <stem>.png"      <stem>.png
//   pixels      no                           no                          no
// uvs in files follow OpenGL (v grows upwards, as MeshLab and OBJ define it); SurfaceMesh
// uvs follow the image convention (v grows downwards): v is flipped on both write and read.
#pragma once

#include "fringe/mesh/surface_mesh.h"

#include <filesystem>
#include <string>

namespace fringe {

enum class MeshFileFormat { kPly, kObj, kStl };

/// The format named by the extension of `path`: .ply, .obj or .stl, case-insensitive.
/// Throws InvalidArgumentError "<path>: unknown mesh format \".xyz\" (expected .ply, .obj or
/// .stl)".
MeshFileFormat MeshFileFormatFromPath(const std::filesystem::path& path);

/// What WriteSurfaceMesh writes besides vertices and triangles. An attribute is written only
/// when the mesh has it and its flag is set.
struct MeshWriteOptions {
  /// PLY and STL: ASCII instead of binary little-endian (default false). OBJ is always text.
  bool ascii = false;
  /// Vertex normals (PLY nx ny nz, OBJ vn), default true. STL always writes face normals
  /// (b − a) × (c − a), unit, computed from the vertices.
  bool normals = true;
  /// Vertex colours, default true: PLY uchar red green blue; OBJ "v x y z r g b" with
  /// r, g, b in 0..1 (MeshLab's extension).
  bool colors = true;
  /// PLY float quality (fringe modulation B, DN), default true.
  bool quality = true;
  /// Texture coordinates and the texture image, default true: PLY texture_u texture_v and
  /// "comment TextureFile <stem>.png"; OBJ vt, "mtllib <stem>.mtl" and an .mtl naming
  /// map_Kd <stem>.png. The image is written beside the mesh file as <stem>.png.
  bool texture = true;

  /// Every combination is valid; returns true.
  bool IsValid(std::string* why = nullptr) const;
};

/// Writes `mesh` in the format of the extension of `path` (MeshFileFormatFromPath). ASCII
/// numbers are the shortest text that reads back to the same float, so ASCII files read back
/// exactly; binary files are bit-exact. Throws InvalidArgumentError for an unknown extension,
/// "<path>: <reason>" when the mesh is invalid (CheckMesh), and for STL of a point cloud
/// "<path>: STL holds triangles; this mesh has none (write .ply for a point cloud)" (PLY and
/// OBJ write a point cloud as vertices only); IoError naming the file when it (or the .mtl or
/// texture image beside it) cannot be written.
void WriteSurfaceMesh(const SurfaceMesh& mesh,
                      const std::filesystem::path& path,
                      const MeshWriteOptions& options = {});

/// Reads a mesh or point cloud in the format of the extension of `path`:
/// - PLY: ascii, binary_little_endian or binary_big_endian; any numeric property type
///   (char … double and int8 … float64); x y z, nx ny nz, red green blue (integer types
///   0..255, float types 0..1), quality, texture_u texture_v (or s t / u v) on the vertex
///   element; faces from `vertex_indices` or `vertex_index` (any integer types), polygons
///   fan-triangulated; other properties and elements skipped. uvs are kept when a "comment
///   TextureFile <image>" names the texture (MeshLab's convention), dropped otherwise.
/// - OBJ: v (optionally with r g b in 0..1), vt, vn, f in the forms v, v/vt, v//vn, v/vt/vn
///   with negative (relative) indices, polygons fan-triangulated; the texture is the first
///   map_Kd of the mtllib files, read with OpenCV (uvs are dropped without one). Each
///   distinct (v, vt) pair of the faces becomes its own vertex, so uvs are per vertex; a
///   vertex takes the normal of the first face corner that names it. Without faces, vn and
///   vt lines are taken one per v line when their counts match.
/// - STL: binary (detected by its size, 84 + 50 · #T bytes, even when it starts with
///   "solid") or ASCII. Exactly equal vertex positions are welded into one vertex; triangles
///   that welding leaves with a repeated vertex are dropped. No normals are read (STL has
///   face normals only; ComputeVertexNormals makes vertex normals).
/// Throws InvalidArgumentError for an unknown extension; IoError "<path>: does not exist"
/// or naming what failed when it cannot be read; FormatError "<path>: <problem>" for
/// malformed content, e.g. "<path>: truncated at vertex 17 of 100" (0-based index of the
/// first incomplete item), "<path>: line 12: not a number: \"abc\"", "<path>: face 3 of 5:
/// vertex index 12 out of range (10 vertices)", "<path>: no vertices" (also for an empty
/// file), and for a read mesh that is not valid the SurfaceMesh::IsValid reason, e.g.
/// "<path>: vertices[2] is not finite (…)".
SurfaceMesh ReadSurfaceMesh(const std::filesystem::path& path);

}  // namespace fringe
