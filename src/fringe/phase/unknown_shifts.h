// Phase from frames whose shifts are unknown: Carré's algorithm (4 frames, one equal unknown
// step) and the advanced iterative algorithm (AIA, any N >= 3 unknown shifts).
//
// Carré (1966): frames at −3α, −α, α, 3α around the centre (step 2α in (0, π)):
//   tan²α = (3(I1−I2) − (I0−I3)) / ((I1−I2) + (I0−I3)),
//   tan φ_c = sign(I1−I2)·sqrt((3(I1−I2) − (I0−I3))·((I1−I2) + (I0−I3))) /
//             ((I1+I2) − (I0+I3)),
// exact for any step (for cos α > 0); φ_c is the phase at the centre, Φ = φ_c − 3α for frame 0.
//
// AIA (Z. Wang and B. Han, "Advanced iterative algorithm for phase extraction of randomly
// phase-shifted interferograms", Opt. Lett. 29(14), 1671–1673, 2004): alternately (1) the
// per-pixel least squares of ComputeWrappedPhase for the current shifts and (2) per frame the
// least squares I_k = a_k + b_k cos Φ + c_k sin Φ over all pixels for the current phase,
// s_k = atan2(−c_k, b_k), until the shifts change by less than a tolerance. Step (2) assumes
// A and B uncorrelated with the fringe phase over the image (true with several fringes and a
// smooth scene); using per-pixel A, B from step (1) instead would make wrong shifts a fixed
// point (step 1's offset then carries a fringe-locked error).
#pragma once

#include "fringe/phase/phase_shift.h"

#include <opencv2/core.hpp>

#include <span>
#include <string>
#include <vector>

namespace fringe {

struct CarreOptions {
  /// Pixels whose |sin φ_c|·B (the signal that determines α) is below this fraction of B do
  /// not enter the global step estimate (they are still solved). In (0, 1).
  double min_step_signal = 0.5;
  bool IsValid(std::string* why) const;
};

/// One pixel of Carré's algorithm in double precision: frames I0..I3 at −3α, −α, α, 3α around
/// the centre. Returns the centre phase φ_c in (−π, π] and writes α (rad, NaN where the
/// pixel does not determine it: (I1−I2) + (I0−I3) = 0 or a negative tan²α from noise).
double CarrePixel(double i0, double i1, double i2, double i3, double* half_step);

struct CarreResult {
  double step_rad = 0.0;  ///< the common step 2α, median over the pixels that determine it.
  long step_pixels = 0;   ///< pixels that entered the median.
};

/// Carré on 4 frames (CV_8UC1, CV_16UC1 or CV_32FC1). out->phase is Φ of frame 0 (= φ_c − 3α
/// with the global α), modulation B = sqrt(num² + den²)/(8 sin²α cos α) of the formula above
/// with the global α, offset the mean of the 4 frames. Throws InvalidArgumentError unless 4 frames
/// of one size and depth, or when no pixel determines the step (e.g. blank frames).
CarreResult ComputeCarrePhase(std::span<const cv::Mat> frames,
                              const PhaseShiftOptions& phase_options,
                              const CarreOptions& options,
                              WrappedPhase* out);

struct AiaOptions {
  int max_iterations = 50;      ///< >= 1.
  double tolerance_rad = 1e-5;  ///< stop when every shift moved less than this, > 0.
  /// Shift estimation uses every `stride`-th row and column (1 = all pixels), >= 1; the final
  /// phase is always solved on every pixel.
  int stride = 2;
  /// Pixels with B below this multiple of options.min_modulation are left out of the shift
  /// estimate, >= 1.
  double min_modulation_factor = 2.0;
  bool IsValid(std::string* why) const;
};

struct AiaResult {
  std::vector<double> shifts;  ///< estimated, rad, shifts[0] = 0, others in [0, 2π).
  int iterations = 0;
  bool converged = false;
  double last_change_rad = 0.0;  ///< largest shift change of the last iteration.
};

/// AIA on N >= 3 frames. `initial_shifts`: N starting values (rad) or empty for 2πk/N. The
/// result's shifts are the estimate with the sign fixed by the start (the algorithm cannot
/// tell {s, Φ} from {−s, −Φ}); out is the least-squares phase for them. Throws
/// InvalidArgumentError on bad frames/options or when too few pixels have modulation.
AiaResult ComputeAiaPhase(std::span<const cv::Mat> frames,
                          std::span<const double> initial_shifts,
                          const PhaseShiftOptions& phase_options,
                          const AiaOptions& options,
                          WrappedPhase* out);

}  // namespace fringe
