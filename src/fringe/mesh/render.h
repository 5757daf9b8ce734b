// Pictures of a mesh coloured by a per-vertex value (deviation maps): the surface seen from
// several directions around an axis, orthographic, with a z-buffer, Lambert shading, a
// diverging colour scale (blue − / white 0 / red +) and its colour bar.
#pragma once

#include "fringe/mesh/surface_mesh.h"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <span>
#include <string>
#include <vector>

namespace fringe {

struct DeviationRenderOptions {
  int panel_px = 420;  ///< side of each panel, pixels, >= 64.
  /// One panel per angle: the mesh turned by this about `up` (through its bounding-box
  /// centre) before it is seen from `front`, degrees.
  std::vector<double> azimuths_deg = {0.0, 90.0, 180.0, 270.0};
  Eigen::Vector3d up = -Eigen::Vector3d::UnitY();     ///< up on screen (a scan's frame: −y).
  Eigen::Vector3d front = -Eigen::Vector3d::UnitZ();  ///< towards the viewer of panel 0.
  /// The colour scale runs over ±range_mm; 0 = automatic: 3 × the RMS of the values (at least
  /// 1e-3 mm).
  double range_mm = 0.0;
  std::string title;  ///< a line above the panels; empty: none.
  bool IsValid(std::string* why) const;
};

/// H×W CV_8UC3 BGR picture: the panels side by side, the colour bar (labelled in mm, µm
/// below 0.1 mm) at the right. `values` has one entry per vertex (NaN: drawn grey). Throws
/// InvalidArgumentError for an invalid mesh or options, a mesh without triangles, or a value
/// count that differs from the vertex count.
cv::Mat RenderDeviationViews(const SurfaceMesh& mesh,
                             std::span<const float> values,
                             const DeviationRenderOptions& options = {});

}  // namespace fringe
