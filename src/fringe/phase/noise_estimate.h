// Sensor noise measured from the scan itself, so that validity thresholds follow the noise
// level rather than a fixed number of grey levels.
#pragma once

#include "fringe/phase/phase_shift.h"

#include <opencv2/core.hpp>

#include <span>

namespace fringe {

/// Residuals of the N-step fit I_k ≈ A + B cos(φ + s_k), sampled on a sparse grid.
struct FitResiduals {
  /// Per-sample intensity noise σ_I, input units: sqrt(mean(SSR / (N - 3))), the unbiased
  /// least-squares estimate (NaN when N < 4 or no pixel qualified).
  double sigma_intensity = 0.0;
  /// Median over pixels of RMS residual / B. Noise alone gives about σ_I·sqrt((N-3)/N)/B;
  /// frames in the wrong order or wrong shifts give a large fraction of 1.
  double median_residual_over_modulation = 0.0;
  long pixels = 0;  ///< pixels that entered the estimate.
};

/// Fit residuals over every `stride`-th row and column, on valid pixels with B above
/// `min_modulation` and no sample at or above `saturation_level` (<= 0: no such check).
/// frames and shifts as for ComputeWrappedPhase; `phase` is its result for them.
FitResiduals MeasureFitResiduals(std::span<const cv::Mat> frames,
                                 std::span<const double> shifts,
                                 const WrappedPhase& phase,
                                 double min_modulation,
                                 double saturation_level,
                                 int stride = 16);

/// σ_I from the spatial roughness of a wrapped phase (any N, also 3): along rows, the second
/// difference d = wrap(φ(x+1) - 2φ(x) + φ(x-1)) of a smooth surface is noise with variance
/// σ_I²·(2/N)·(1/B₋² + 4/B₀² + 1/B₊²); σ_I is the median of |d| / sqrt(that / σ_I²) over
/// valid triplets divided by 0.6745 (the median of |N(0,1)|). Surface curvature biases it up
/// slightly; the median ignores edges. Returns NaN when no triplet is valid.
double EstimateNoiseFromPhaseRoughness(const WrappedPhase& phase, int steps, int stride = 2);

}  // namespace fringe
