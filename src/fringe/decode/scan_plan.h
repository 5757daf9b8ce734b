// What a scan's patterns allow: groups of phase-shifted sinusoids, Gray codes and flat
// images, and the decoding chosen from them (or from the user's options).
#pragma once

#include "fringe/pattern/pattern.h"

#include <optional>
#include <span>
#include <string>
#include <vector>

namespace fringe {

/// Temporal unwrapping method. kAuto picks hierarchical when the axis has a sinusoid of at
/// most one period, else Gray code + phase when the axis has a Gray code.
/// kSpatial: one frequency unwrapped spatially (unwrap/spatial.h), made absolute by a marker
/// line image of the same axis; auto picks it when neither temporal method is possible.
enum class UnwrapMethod { kAuto, kHierarchical, kGrayCode, kSpatial };
const char* ToString(UnwrapMethod method);
/// Parses "auto", "hierarchical", "gray", "spatial"; throws InvalidArgumentError otherwise.
UnwrapMethod ParseUnwrapMethod(const std::string& name);

/// Phase-shifted images of one sinusoid frequency along one axis.
struct SinusoidGroup {
  Axis axis = Axis::kX;
  double periods = 1.0;
  std::vector<int> images;     ///< indices into the scan's image list.
  std::vector<double> shifts;  ///< radians, one per image; NaN = unknown ("shift": null).
  bool ShiftsKnown() const;
};

/// The images of one Gray code along one axis (MSB first), with optional inverted images.
struct GrayGroup {
  Axis axis = Axis::kX;
  int bits = 0;
  std::vector<int> images;           ///< #bits, image index of bit b.
  std::vector<int> inverted_images;  ///< empty or #bits.
};

/// How one projector axis is decoded.
struct AxisPlan {
  Axis axis = Axis::kX;
  UnwrapMethod method = UnwrapMethod::kHierarchical;  ///< never kAuto once planned.
  std::vector<int> sinusoid_groups;  ///< hierarchical: all groups of the axis; gray: the finest.
  int finest_group = -1;             ///< index into ScanPlan::sinusoids.
  int gray_group = -1;               ///< index into ScanPlan::grays (gray method).
  int marker = -1;                   ///< index into ScanPlan::markers (spatial method).
};

/// A marker line image: a bright line at a known projector column (axis x) or row (y).
struct MarkerImage {
  Axis axis = Axis::kX;
  int image = -1;
  double position = 0.0;  ///< projector pixels.
};

struct ScanPlan {
  std::vector<SinusoidGroup> sinusoids;
  std::vector<MarkerImage> markers;
  std::vector<GrayGroup> grays;
  int white_image = -1;        ///< a flat image of level 1, or -1.
  int black_image = -1;        ///< a flat image of level 0, or -1.
  std::vector<AxisPlan> axes;  ///< the decodable axes, x first.

  /// Which axis the triangulation uses: x (projector column) when decodable, else y.
  const AxisPlan& PrimaryAxis() const { return axes.front(); }
  /// One line per axis, e.g. "x: hierarchical over 4-step x {1, 8, 64} periods".
  std::string Describe() const;
};

/// Groups the patterns and picks a decoding for each axis. Throws InvalidArgumentError when
/// nothing can be decoded, naming what is missing (e.g. "axis x: 64-period sinusoid needs a
/// sinusoid of at most 1 period or a Gray code of >= 6 bits for temporal unwrapping"), when a
/// sinusoid group has fewer than 3 shifts (naming the images), when a Gray code lacks a bit,
/// or when `method` asks for what the patterns do not have.
/// `min_group_images`: fewest images a sinusoid group may have (3 for phase shifting; 1 for
/// Fourier-transform profilometry, 2 for the 2+1 method).
ScanPlan PlanScan(std::span<const PatternSpec> patterns,
                  UnwrapMethod method = UnwrapMethod::kAuto,
                  int min_group_images = 3);

}  // namespace fringe
