// Organized point maps (one 3-D point per camera pixel, DESIGN.md §3) and the mesh made
// straight from them: two triangles per 2×2 pixel cell, minus the unreliable ones.
#pragma once

#include "fringe/mesh/surface_mesh.h"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <limits>
#include <memory>
#include <string>
#include <string_view>

namespace fringe {

/// What a scan gives besides its cloud: the organized maps, all H×W and optional but `xyz`.
struct OrganizedMap {
  cv::Mat xyz;      ///< H×W CV_32FC3, mm (camera frame), NaN = invalid.
  cv::Mat valid;    ///< H×W CV_8UC1, nonzero = valid; empty: every finite pixel.
  cv::Mat texture;  ///< H×W CV_8UC1 grey, CV_8UC3 BGR, or CV_32FC1 grey in [0, 255]; or empty.
  cv::Mat normals;  ///< H×W CV_32FC3 unit normals; or empty.
  cv::Mat quality;  ///< H×W CV_32FC1 fringe modulation B; or empty.
};

/// Throws InvalidArgumentError "<what>: <problem>" when xyz is not a non-empty CV_32FC3 map
/// or another map has the wrong type or size.
void CheckOrganizedMap(const OrganizedMap& map, std::string_view what);

/// The usable pixels: valid (or, with no mask, all) and with a finite xyz. H×W CV_8UC1 0/1.
cv::Mat UsablePixels(const OrganizedMap& map);
/// The same into a caller-owned image (reallocated only when its size or type differs).
void UsablePixels(const OrganizedMap& map, cv::Mat* usable);

/// Where the camera looks from, in the map's frame: the triangle tests measure angles to the
/// viewing ray. A perspective camera in its own frame is the default (rays from the origin).
struct ViewModel {
  Eigen::Vector3f viewpoint = Eigen::Vector3f::Zero();  ///< camera centre, mm.
  /// Non-zero: parallel rays along this direction instead (a telecentric camera, or a
  /// reference-plane frame where the camera looks down −z from far away).
  Eigen::Vector3f direction = Eigen::Vector3f::Zero();
  /// Unit viewing ray towards `point`.
  Eigen::Vector3f RayTo(const Eigen::Vector3f& point) const {
    const Eigen::Vector3f ray = direction.squaredNorm() > 0.0f ? Eigen::Vector3f(direction)
                                                               : Eigen::Vector3f(point - viewpoint);
    return ray.normalized();
  }
};

/// The unreliable-triangle criteria. A triangle of a 2×2 cell is kept when all hold:
///  - every edge is at most `max_edge_footprints` local pixel footprints long. The footprint
///    of a cell is the smallest spacing, across the viewing ray, between two of its
///    edge-adjacent pixels: the size of one pixel on the surface seen head-on, whatever the
///    camera model, and not inflated by a depth jump that crosses the cell;
///  - the angle between the triangle's normal and the viewing ray is at most
///    `max_obliquity_deg` (surfaces seen that grazing are too noisy to trust);
///  - no two of its vertices differ in depth along the ray by more than `max_depth_jump_mm`.
/// Holes stay holes: only the cells whose pixels are usable give triangles.
struct OrganizedTriangulationOptions {
  /// Longest edge, in local pixel footprints; > 1 (a diagonal is √2). Default 6: an edge
  /// along a surface tilted 80° from the ray is 1/cos 80° ≈ 5.8 footprints.
  double max_edge_footprints = 6.0;
  /// Largest angle between triangle normal and viewing ray, degrees, (0, 90]; 90 = off.
  double max_obliquity_deg = 80.0;
  /// Largest depth difference within a triangle along the ray, mm; 0 = off (default; the
  /// edge test already cuts depth jumps of a few footprints).
  double max_depth_jump_mm = 0.0;
  ViewModel view;
  /// Vertex normals: the map's own when it has them, else computed from the triangles.
  bool normals = true;
  /// Keep usable pixels that end up in no triangle as lone vertices (default: dropped).
  bool keep_isolated_vertices = false;
  bool IsValid(std::string* why) const;
};

struct OrganizedTriangulationSummary {
  long usable_pixels = 0;
  long candidate_triangles = 0;  ///< triangles of cells with usable pixels.
  long triangles = 0;            ///< kept.
  long rejected_edge = 0;        ///< by the edge-length test (counted first).
  long rejected_obliquity = 0;   ///< by the obliquity test (of those passing the edge test).
  long rejected_depth_jump = 0;  ///< by the depth-jump test (of those passing both).
  double time_ms = 0.0;
};

/// The mesh of an organized map: vertices are usable pixels (row-major order), each carrying
/// its pixel, texture colour (grey to RGB), uvs into the texture (mesh.texture holds it as
/// 8-bit), quality and normal; triangles face the viewpoint. Each cell is split along its
/// shorter diagonal; a cell with three usable pixels gives one triangle. Throws
/// InvalidArgumentError for an invalid map or options; a map with no usable pixel gives a
/// mesh without vertices (check summary / VertexCount()).
SurfaceMesh TriangulateOrganizedMap(const OrganizedMap& map,
                                    const OrganizedTriangulationOptions& options = {},
                                    OrganizedTriangulationSummary* summary = nullptr);

/// Scratch buffers of TriangulateOrganizedMap, kept between calls (one per thread).
class OrganizedTriangulationWorkspace {
 public:
  OrganizedTriangulationWorkspace();
  ~OrganizedTriangulationWorkspace();
  OrganizedTriangulationWorkspace(const OrganizedTriangulationWorkspace&) = delete;
  OrganizedTriangulationWorkspace& operator=(const OrganizedTriangulationWorkspace&) = delete;

 private:
  friend void TriangulateOrganizedMap(const OrganizedMap&,
                                      const OrganizedTriangulationOptions&,
                                      SurfaceMesh*,
                                      OrganizedTriangulationWorkspace*,
                                      OrganizedTriangulationSummary*);
  struct Buffers;
  std::unique_ptr<Buffers> buffers_;
};

/// The streaming form: writes into `mesh` (its vectors keep their capacity, so a stream of
/// frames of one camera allocates nothing after the first) with the workspace's scratch.
/// Same result as the form above.
void TriangulateOrganizedMap(const OrganizedMap& map,
                             const OrganizedTriangulationOptions& options,
                             SurfaceMesh* mesh,
                             OrganizedTriangulationWorkspace* workspace,
                             OrganizedTriangulationSummary* summary = nullptr);

/// The usable pixels as a point cloud with the same attributes (no triangles); normals are the
/// map's, or those of the default triangulation ((0, 0, 0) for a pixel in no triangle).
SurfaceMesh OrganizedMapToCloud(const OrganizedMap& map);

}  // namespace fringe
