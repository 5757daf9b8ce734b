// Pictures of a mesh coloured by a per-vertex value (deviation maps): the surface seen from
// several directions around an axis, orthographic, with a z-buffer, Lambert shading, a
// diverging colour scale (blue − / white 0 / red +) and its colour bar. The pieces (colour
// scale, one view into an image region, the colour bar, text) are public so that pictures of
// other layouts (ios/: an arch seen from the occlusal side) draw the same way.
#pragma once

#include "fringe/mesh/surface_mesh.h"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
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

enum class DeviationPalette {
  /// Blue (−range) through white (0) to red (+range): RenderDeviationViews' scale.
  kDiverging,
  /// The maps of dental and inspection software: green within ±tolerance, then yellow, orange
  /// to red at +range and cyan to blue at −range, the end colours beyond.
  kTolerance,
};

/// Colour of a signed value, mm.
struct DeviationColorScale {
  double range_mm = 1.0;  ///< the ends of the scale, > 0.
  DeviationPalette palette = DeviationPalette::kDiverging;
  double tolerance_mm = 0.0;  ///< kTolerance: the green band's half width, in [0, range_mm).
  bool IsValid(std::string* why) const;
  /// BGR colour of `value_mm` (NaN: grey 150).
  cv::Vec3b Color(double value_mm) const;
};

/// An orthographic view: seen from `front` (pointing from the object towards the viewer) with
/// `up` up on the screen (its part orthogonal to `front`); `centre` (mm) maps to the centre of
/// the image region, at `px_per_mm`.
struct DeviationView {
  Eigen::Vector3d front = -Eigen::Vector3d::UnitZ();
  Eigen::Vector3d up = -Eigen::Vector3d::UnitY();
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double px_per_mm = 1.0;  ///< > 0.
};

/// Draws `mesh`'s triangles (those with draw[t] != 0 when `draw` is not empty, #T) into the
/// CV_8UC3 region `image` (an ROI of a larger picture works; pixels nothing covers are kept):
/// z-buffered, Lambert-shaded with the face normal (two-sided), coloured by `values` (#V, mm)
/// interpolated across each triangle. Throws InvalidArgumentError for an invalid mesh, view or
/// scale, value or draw counts that differ from #V or #T, or an image that is not CV_8UC3.
void DrawDeviationView(const SurfaceMesh& mesh,
                       std::span<const float> values,
                       const DeviationColorScale& scale,
                       const DeviationView& view,
                       cv::Mat* image,
                       std::span<const std::uint8_t> draw = {});

/// The scale as a vertical bar filling `bar` of `image` (+range at the top), outlined, with
/// ticks and labels to its right (about 110 px): ±range, ±range/2 and 0 for kDiverging;
/// ±range, ±range/2, ±tolerance and 0 for kTolerance; in µm below 0.1 mm, else in mm.
void DrawDeviationColorBar(const DeviationColorScale& scale, cv::Mat* image, const cv::Rect& bar);

/// `text` (UTF-8) at `origin` (its baseline's left end) in OpenCV's Hershey simplex font,
/// which has ASCII only: µ is drawn as a u with a descender, −, – and — as '-', ± as "+/-",
/// ° as a small circle, other non-ASCII characters as '?'. `height_px`: cap height.
void DrawText(cv::Mat* image,
              std::string_view text,
              const cv::Point& origin,
              double height_px,
              const cv::Scalar& color,
              int thickness = 1);

/// The width DrawText takes for `text`, px.
int TextWidth(std::string_view text, double height_px, int thickness = 1);

}  // namespace fringe
