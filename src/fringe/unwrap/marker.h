// Absolute phase for single-frequency scans: one 2π order per region of a spatially unwrapped
// map, from a projected marker line or from a reference phase map.
//
// Marker (pattern kind "marker", docs/formats.md): a bright line of 2 projector pixels' width
// centred on projector column u_m (axis x; row v_m for axis y), dark elsewhere. With the phase
// shift's offset A and modulation B (I_k = A + B cos(Φ + s_k), so a projector value P in
// [0, 1] images as A - B + 2B·P) the marker image I gives the pattern value seen,
// r = (I - A + B)/(2B): ~1 on the line, ~0 elsewhere, whatever the albedo. Along each camera
// row (axis x; each column for axis y) every run of valid pixels with r >= min_response is
// one sighting, located to sub-pixel by the centroid of r over the run and its two
// neighbours. At a sighting the absolute phase is Φ_m = 2π·periods·u_m/W_p, so the region's
// order is k = round((Φ_m - ψ)/2π) with ψ interpolated linearly at the sighting. Each
// sighting votes; a region takes the majority order when it has at least `min_votes` votes
// and the majority holds at least `min_agreement` of them. Regions without such a decision
// stay invalid: their absolute phase is unknown.
#pragma once

#include "fringe/unwrap/spatial.h"

#include <opencv2/core.hpp>

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace fringe {

/// Direction of the search for the marker line: along camera rows for a line of constant
/// projector column (fringes along x), along columns for constant projector row (along y).
enum class MarkerSearch { kAlongRows, kAlongColumns };

/// Width of the marker line, projector pixels: the same as kMarkerLineWidthPx of
/// fringe/pattern/pattern.h, which renders it (this module does not depend on pattern).
inline constexpr double kMarkerWidthPx = 2.0;

struct MarkerOptions {
  /// Pattern value r (0..1, see above) a pixel needs to belong to the line. Default 0.5.
  float min_response = 0.5f;
  /// Runs longer than this (camera pixels) are not a line (e.g. a saturated patch). Default 16.
  int max_width_px = 16;
  /// Sightings a region needs for a decision, >= 1. Default 3.
  int min_votes = 3;
  /// Fraction of its votes the majority order needs, in (0.5, 1]. Default 0.6.
  double min_agreement = 0.6;

  bool IsValid(std::string* why) const;
};

/// One sighting of the marker line: sub-pixel camera coordinates (x, y).
using MarkerSighting = cv::Point2f;

/// Sightings of the marker line in `marker_image` (H×W CV_8UC1, CV_16UC1 or CV_32FC1) with the
/// phase shift's `offset` A and `modulation` B (H×W CV_32FC1, input units) over `valid`
/// (H×W CV_8UC1, or empty = B > 0). Throws InvalidArgumentError on types, sizes or options.
std::vector<MarkerSighting> LocateMarker(const cv::Mat& marker_image,
                                         const cv::Mat& offset,
                                         const cv::Mat& modulation,
                                         const cv::Mat& valid,
                                         MarkerSearch search,
                                         const MarkerOptions& options = {});

struct AbsolutePhaseResult {
  /// H×W, absolute phase Φ = ψ + 2πk_region, radians; NaN where invalid.
  cv::Mat_<float> phase;
  /// H×W, 1 = absolute (its region had a decision).
  cv::Mat_<uint8_t> valid;
  /// Per region label (index 0 unused): the order k added, its votes, the majority's votes.
  std::vector<int> order;
  std::vector<int> votes;
  std::vector<int> agreeing;
  int decided_regions = 0;
};

/// Absolute phase from marker `sightings` (LocateMarker) in the spatially unwrapped `relative`
/// map, the line having absolute phase `marker_phase_rad` (2π·periods·u_m/W_p). Throws
/// InvalidArgumentError when `relative` is empty or inconsistent, the phase is not finite or
/// the options are invalid.
AbsolutePhaseResult AbsoluteFromMarker(const SpatialUnwrapResult& relative,
                                       std::span<const MarkerSighting> sightings,
                                       MarkerSearch search,
                                       double marker_phase_rad,
                                       const MarkerOptions& options = {});

/// Absolute phase from a reference absolute phase map (H×W CV_32FC1 radians, NaN = none,
/// e.g. the phase of a reference plane): each pixel of a region with a finite reference votes
/// k = round((reference - ψ)/2π); decisions as for the marker (votes = pixels). Right where
/// the object's phase stays within ±π of the reference over most of each region. Throws as
/// AbsoluteFromMarker, and on a reference of the wrong type or size.
AbsolutePhaseResult AbsoluteFromReference(const SpatialUnwrapResult& relative,
                                          const cv::Mat& reference_phase,
                                          const MarkerOptions& options = {});

}  // namespace fringe
