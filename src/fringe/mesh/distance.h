// Distances from points to a reference surface: how far a merged model or a scan lies from
// the ground-truth mesh (or from a CAD model), for deviation maps and accuracy figures.
#pragma once

#include "fringe/mesh/surface_mesh.h"

#include <Eigen/Core>

#include <span>
#include <string>
#include <vector>

namespace fringe {

/// Signed distance of each point (#P, mm) to the closest point of `reference`'s triangles:
/// positive on the side the reference faces (its outward side for a closed mesh with
/// counter-clockwise triangles seen from outside), the sign taken from the reference's vertex
/// normals interpolated at the closest point (face normals when it has none), which keeps it
/// right at edges and vertices of smooth surfaces. The closest point is searched exactly
/// (Ericson's point-triangle test) over the triangles around the point's 8 nearest reference
/// vertices (an Open3D k-d tree): exact for points nearer the surface than about its edge
/// length, which is what a model compared with its ground truth is. (Open3D 0.16's
/// RaycastingScene::ComputeClosestPoints, the obvious tool, trips an Eigen assertion in
/// Debian's build at random.) Throws InvalidArgumentError when the reference
/// has no triangles or is not valid, or a point is not finite ("distances: point 3 is not
/// finite").
std::vector<float> SignedDistancesToMesh(std::span<const Eigen::Vector3f> points,
                                         const SurfaceMesh& reference);

/// The same distances into `distances_mm` (#P, resized) and, per point, the index of the
/// reference triangle its closest point lies on into `closest_triangles` (#P, resized; −1 for
/// a point whose nearest reference vertices belong to no triangle, whose distance is then that
/// to the nearest vertex). Either output may be null. Where two triangles are equally close
/// (a point over a shared edge or vertex) the one found first is kept, as for the distance.
/// What labelled references need: the label of the surface part each point is compared with.
/// Throws like the function above.
void SignedDistancesToMesh(std::span<const Eigen::Vector3f> points,
                           const SurfaceMesh& reference,
                           std::vector<float>* distances_mm,
                           std::vector<int>* closest_triangles);

/// Summary of signed distances (mm).
struct DistanceSummary {
  long count = 0;
  double mean_mm = 0.0;     ///< signed mean: a bias (inflated or shrunk surface).
  double rms_mm = 0.0;      ///< root mean square of the signed distances.
  double std_mm = 0.0;      ///< standard deviation about the mean.
  double p95_abs_mm = 0.0;  ///< 95th percentile of |d|.
  double max_abs_mm = 0.0;
  /// "12345 points: mean +0.0012 mm, RMS 0.0120 mm, σ 0.0119 mm, |d| 95 % 0.024 mm, max
  /// 0.081 mm".
  std::string BriefReport() const;
};
DistanceSummary SummarizeDistances(std::span<const float> distances_mm);

}  // namespace fringe
