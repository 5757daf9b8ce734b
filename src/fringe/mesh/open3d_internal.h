// Conversions between SurfaceMesh and Open3D's legacy geometry (double precision). Kept out
// of the public headers so that no user of fringe::mesh needs Open3D's headers.
#pragma once

#include "fringe/mesh/surface_mesh.h"

#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>

namespace fringe::mesh_internal {

/// Vertices, triangles, normals and colours (0..1) to an Open3D mesh.
open3d::geometry::TriangleMesh ToOpen3DMesh(const SurfaceMesh& mesh);
/// Vertices, normals and colours to an Open3D cloud (triangles ignored).
open3d::geometry::PointCloud ToOpen3DCloud(const SurfaceMesh& mesh);

/// Back from Open3D: vertices, triangles, vertex normals, colours. Attributes Open3D does not
/// carry (quality, uvs, pixels, texture) are dropped.
SurfaceMesh FromOpen3DMesh(const open3d::geometry::TriangleMesh& mesh);
SurfaceMesh FromOpen3DCloud(const open3d::geometry::PointCloud& cloud);

}  // namespace fringe::mesh_internal
