// Temporal phase unwrapping: absolute phase from wrapped phases of several fringe frequencies.
//
// Conventions (DESIGN.md §2): a sinusoid with `periods` periods across the projector width W_p
// has absolute phase Φ = 2π·periods·u/W_p (u = projector column, pixel centres at integers);
// its wrapped phase is φ = wrap(Φ) in (-π, π]. The projector column follows from the finest
// absolute phase as u = Φ·W_p/(2π·periods) (rows v and H_p for patterns along y).
//
// Reliability: with Gaussian phase noise σ on every level, a pixel-wise hierarchical step with
// frequency ratio R picks the wrong fringe order with probability
// erfc(π / (sqrt(2)·σ·sqrt(R² + 1))) (DESIGN.md §4, temporal unwrapping law). The order margin
// of each pixel is returned so that callers can reject or spatially repair unreliable pixels
// (see order_consistency.h).
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

namespace fringe {

/// One frequency of a temporal set: wrapped phase of a `periods`-period sinusoid.
struct WrappedLevel {
  /// H×W, radians in (-π, π] (values outside are re-wrapped); NaN where invalid.
  cv::Mat_<float> phase;
  /// H×W, 1 = usable; may be empty: then every finite phase is valid.
  cv::Mat_<uint8_t> valid;
  /// Periods across the projector extent; > 0, any real value.
  double periods = 1.0;
};

/// Absolute phase of the finest level of a temporal set.
struct UnwrappedPhase {
  /// H×W, absolute phase Φ of the finest level, radians; NaN where invalid.
  cv::Mat_<float> phase;
  /// H×W, 1 = usable.
  cv::Mat_<uint8_t> valid;
  /// Periods of the finest level (u = Φ·W_p/(2π·periods)).
  double periods = 1.0;
  /// H×W, per pixel the distance of the worst rounding decision from the nearest .5 (0..0.5;
  /// small = unreliable); NaN where invalid.
  cv::Mat_<float> order_margin;
};

/// Options of UnwrapHierarchical.
struct HierarchicalOptions {
  /// The coarsest wrapped phase φ_0 is made absolute as Φ_0 = φ_0 mod 2π into
  /// [coarse_cut_rad - 2π, coarse_cut_rad). NaN (default) = π·(1 + p_0) for a coarsest level
  /// of p_0 periods: the middle of the phase range (2π·p_0, 2π) that no projector pixel uses,
  /// so noise at either projector edge does not wrap around. With p_0 = 1 there is no such gap
  /// (Φ spans [0, 2π·(W_p-1)/W_p]) and the cut is 2π: a pixel of the first projector column
  /// whose noisy phase falls just below 0 is read as the last column and its order is wrong.
  /// Give the coarsest pattern slightly fewer than one period (e.g. 0.95) to leave a guard
  /// band at both edges. Must be NaN or finite.
  double coarse_cut_rad = std::numeric_limits<double>::quiet_NaN();
  /// Pixels whose order margin (see UnwrappedPhase::order_margin) is below this are marked
  /// invalid. 0 (default) keeps every pixel. Must be in [0, 0.5).
  float min_order_margin = 0.0f;

  /// On failure returns false and says why in `why` (may be null).
  bool IsValid(std::string* why) const;
};

/// Hierarchical multi-frequency unwrapping for any number of levels, given in any order, with
/// any frequency ratios (not necessarily integer).
///
/// Levels are sorted by `periods`; the coarsest must have periods <= 1 (absolute without
/// ambiguity) and becomes Φ_0 (see HierarchicalOptions::coarse_cut_rad). Each finer level i
/// takes the fringe order k = round((Φ_prev·p_i/p_prev - φ_i)/2π) and Φ_i = φ_i + 2πk. A pixel
/// is valid when it is valid and finite in every level (and its order margin reaches
/// `min_order_margin`). A single level of periods <= 1 is allowed: its order margin is 0.5.
///
/// Throws InvalidArgumentError (naming the level index as given) for: no levels, an empty or
/// differently sized phase or valid map, periods not finite or <= 0, two levels with the same
/// periods, a coarsest level with periods > 1, invalid options.
UnwrappedPhase UnwrapHierarchical(std::span<const WrappedLevel> levels,
                                  const HierarchicalOptions& options = {});

/// As above, writing into caller-owned buffers (reallocated only when their size or type
/// differs). `out` must not alias any input.
void UnwrapHierarchical(std::span<const WrappedLevel> levels,
                        const HierarchicalOptions& options,
                        UnwrappedPhase* out);

/// The chain of UnwrapHierarchical prepared once for a set of levels' periods, for callers
/// that walk the image row by row inside their own loop. Same results as UnwrapHierarchical.
class HierarchicalUnwrapper {
 public:
  /// `periods` of the levels in the caller's order. Throws InvalidArgumentError (naming the
  /// level index) as UnwrapHierarchical does for the periods and the options.
  explicit HierarchicalUnwrapper(std::span<const double> periods,
                                 const HierarchicalOptions& options = {});

  /// One row: `phases[i]` / `valid[i]` (may be null: finite phases are valid) are row i of
  /// level i, in the order given at construction, `cols` pixels each. Writes the absolute
  /// phase (NaN where invalid), the order margin and the validity of the row.
  void UnwrapRow(std::span<const float* const> phases,
                 std::span<const uint8_t* const> valid,
                 int cols,
                 float* phase_out,
                 float* margin,
                 uint8_t* valid_out) const;

  double finest_periods() const { return finest_periods_; }

 private:
  std::vector<size_t> order_;  ///< level indices, coarse to fine.
  std::vector<float> ratio_;   ///< periods ratio of each step along the chain.
  float cut_low_ = 0.0f;
  float min_margin_ = 0.0f;
  double finest_periods_ = 1.0;
};

}  // namespace fringe
