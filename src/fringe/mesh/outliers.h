// Outlier removal for clouds and organized maps: a range window, the statistical test (mean
// distance to the k nearest neighbours, Rusu et al. 2008) and the radius test (too few
// neighbours within r). Clouds use Open3D's k-d tree; organized maps have pixel
// neighbourhoods that make the tree unnecessary, and use the same statistics on them.
#pragma once

#include "fringe/core/progress.h"
#include "fringe/mesh/organized.h"
#include "fringe/mesh/surface_mesh.h"

#include <Eigen/Geometry>

#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

namespace fringe {

enum class OutlierMethod {
  kRange,        ///< outside a box or a depth window.
  kStatistical,  ///< mean k-NN distance above mean + std_ratio·std of all points.
  kRadius,       ///< fewer than min_neighbours other points within radius_mm.
};
std::string_view OutlierMethodName(OutlierMethod method);  ///< "range", "statistical", "radius"
/// Throws InvalidArgumentError `unknown outlier method "x" (expected one of range, statistical,
/// radius)`.
OutlierMethod ParseOutlierMethod(std::string_view name);

struct OutlierOptions {
  OutlierMethod method = OutlierMethod::kStatistical;
  // kRange: a point is kept when inside `box` (empty box = no box test) and with
  // min_depth_mm <= z <= max_depth_mm.
  Eigen::AlignedBox3f box;
  double min_depth_mm = -std::numeric_limits<double>::infinity();
  double max_depth_mm = std::numeric_limits<double>::infinity();
  // kStatistical (Open3D's remove_statistical_outlier semantics: the point itself counts
  // among its k nearest, at distance 0).
  int k = 20;              ///< neighbours, >= 2.
  double std_ratio = 2.0;  ///< > 0.
  // kRadius (Open3D's remove_radius_outlier: kept with at least min_neighbours others).
  int min_neighbours = 8;  ///< >= 1.
  double radius_mm = 0.0;  ///< > 0 required for kRadius.
  /// Organized maps: the window half-size searched for neighbours, pixels, [0, 8]. 0 =
  /// automatic: statistical searches rings of pixels outwards until the k nearest are
  /// certain (exact k-NN within 8 rings, for a map in the camera frame: rays from the
  /// origin); radius takes the window that covers radius_mm at the map's pixel spacing.
  /// > 0: every pixel of the (2w+1)² window is a candidate.
  int window_px = 0;
  bool IsValid(std::string* why) const;
};

struct OutlierSummary {
  long tested = 0;
  long removed = 0;
  double threshold_mm = 0.0;  ///< statistical: the mean-distance threshold used.
  double time_ms = 0.0;
};

/// Per-vertex 1 = inlier for a cloud or mesh (triangles ignored), k-d tree (Open3D).
/// Throws InvalidArgumentError for invalid options or mesh.
std::vector<std::uint8_t> FindInliers(const SurfaceMesh& cloud,
                                      const OutlierOptions& options,
                                      OutlierSummary* summary = nullptr);
/// The cloud or mesh without its outliers (and the triangles that used them).
SurfaceMesh RemoveOutliers(const SurfaceMesh& cloud,
                           const OutlierOptions& options,
                           OutlierSummary* summary = nullptr);

/// H×W CV_8UC1, 1 = inlier, for the usable pixels of an organized map; neighbours are the
/// usable pixels of the (2w+1)² window (w = window_px). No tree: O(#pixels · window).
cv::Mat FindOrganizedInliers(const OrganizedMap& map,
                             const OutlierOptions& options,
                             OutlierSummary* summary = nullptr);
/// Clears the validity (and sets NaN xyz) of the map's outliers; creates `valid` if empty.
void RemoveOrganizedOutliers(OrganizedMap* map,
                             const OutlierOptions& options,
                             OutlierSummary* summary = nullptr);

}  // namespace fringe
