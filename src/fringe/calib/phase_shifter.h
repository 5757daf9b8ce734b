// Phase-shifter calibration: the actual phase shift of every frame of an N-step sequence,
// estimated from the images themselves (advanced iterative algorithm, Wang & Han 2004).
#pragma once

#include <opencv2/core.hpp>

#include <cmath>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace fringe {

struct PhaseShiftEstimationOptions {
  int max_iterations = 30;      ///< >= 1.
  double tolerance_rad = 1e-5;  ///< stop when no shift changes by more than this, > 0.
  /// Pixels with modulation below this (input units) are left out of the per-frame fit.
  float min_modulation = 3.0f;
  /// The per-frame fit needs the phase spread over the region: when the mean resultant
  /// length |mean e^{iφ}| of the used pixels exceeds this, the shifts are not identifiable
  /// (result not converged, shifts NaN). In (0, 1).
  double max_phase_concentration = 0.3;
  bool IsValid(std::string* why) const;
};

struct PhaseShiftEstimate {
  std::vector<double> shifts;  ///< rad, one per frame, frame 0 = its initial shift; NaN if failed.
  int iterations = 0;
  bool converged = false;
  long pixels = 0;            ///< pixels used in the per-frame fits.
  double rms_residual = NAN;  ///< RMS of I - model over those pixels, input units.
  std::string message;        ///< why not converged.
};

/// Alternates (1) the per-pixel least-squares phase for the current shifts
/// (ComputeWrappedPhase) and (2) per frame k the least-squares fit over the masked pixels of
/// I_k = a_k + b_k cos φ + c_k sin φ, whose shift is s_k = atan2(-c_k, b_k); shifts are
/// referred to frame 0 (s_0 fixed to initial_shifts[0]). `frames` N >= 3 images as for
/// ComputeWrappedPhase; `mask` H×W 0/1 (empty = all). InvalidArgumentError on bad input.
PhaseShiftEstimate EstimatePhaseShifts(std::span<const cv::Mat> frames,
                                       std::span<const double> initial_shifts,
                                       const cv::Mat_<uint8_t>& mask = {},
                                       const PhaseShiftEstimationOptions& options = {});

}  // namespace fringe
