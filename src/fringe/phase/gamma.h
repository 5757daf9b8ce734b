// Projector response (gamma): calibration from captures, and its compensation.
//
// A camera pixel sees I = a + g·r(v) for pattern value v in [0, 1], with a (ambient + black
// level) and g (reflectance·gain) per pixel and r the projector's normalised response
// (ProjectorResponse, fringe/geometry/camera.h). A non-linear r puts harmonics into the
// fringes; harmonic k leaks into an N-step estimate when k ≡ ±1 (mod N), as a ripple at N
// times the fringe frequency (DESIGN.md §4 harmonic law).
//
// Compensation:
//  - pre-distortion: project r⁻¹(v) instead of v (PreDistortPattern; for a pure power law
//    RenderPattern8(..., gamma) does the same);
//  - post-correction: least squares is invariant to a per-pixel affine map of the intensities,
//    so its phase error Δ(Φ) depends only on r and the shifts. PhaseCorrectionLut tabulates the
//    measured phase as a function of the true one and inverts it; CorrectPhase applies it.
#pragma once

#include "fringe/geometry/camera.h"
#include "fringe/phase/phase_shift.h"

#include <opencv2/core.hpp>

#include <span>
#include <string>
#include <vector>

namespace fringe {

/// r(v) for v in [0, 1] (clamped). Throws InvalidArgumentError when `response` is invalid.
double ApplyResponse(const ProjectorResponse& response, double value);
/// r⁻¹(y) for y in [0, 1] (clamped): the smallest v with r(v) = y (flat LUT segments: their
/// start).
double InvertResponse(const ProjectorResponse& response, double brightness);
/// gamma > 0 and finite; lut empty, or >= 2 non-decreasing values from 0 to 1 (within 1e-9).
bool IsValidResponse(const ProjectorResponse& response, std::string* why);

/// `pattern` (values in [0, 1], CV_32FC1) pre-distorted so that the projector shows `pattern`:
/// r⁻¹(value) per pixel. Same size, CV_32FC1.
cv::Mat_<float> PreDistortPattern(const cv::Mat_<float>& pattern,
                                  const ProjectorResponse& response);

struct ResponseCalibrationOptions {
  /// LUT entries of the result, >= 2; 0: gamma only.
  int lut_size = 33;
  /// Every `stride`-th row and column is used, >= 1.
  int stride = 4;
  /// Pixels whose brightest minus darkest sample is below this (input units) are skipped
  /// (unlit background), > 0.
  double min_contrast = 20.0;
  /// Samples at or above this are skipped (saturated); <= 0: 255 / 65535 by depth (off for
  /// float input).
  double saturation_level = -1.0;
  bool IsValid(std::string* why) const;
};

struct ResponseCalibration {
  ProjectorResponse response;       ///< the LUT (or gamma when lut_size = 0).
  double gamma = 1.0;               ///< best power law r = v^gamma over the same samples.
  double rms_residual = 0.0;        ///< RMS of the normalised samples about the LUT, fraction of g.
  double gamma_rms_residual = 0.0;  ///< same about the power law.
  long pixels = 0;                  ///< pixels used.
};

/// Response from captures of a flat target lit by flat patterns of `levels` (values in
/// [0, 1], at least 3 distinct, including 0 and 1; one frame per level): per pixel
/// (I − I(v=0))/(I(v=1) − I(v=0)) gives r at each level; pooled over pixels by the median,
/// interpolated (monotone piecewise cubic) into the LUT, and fitted by the power law.
/// Throws InvalidArgumentError on bad frames, levels or options, or when no pixel has
/// contrast.
ResponseCalibration CalibrateProjectorResponse(std::span<const cv::Mat> frames,
                                               std::span<const double> levels,
                                               const ResponseCalibrationOptions& options = {});

/// Response from N >= 8 phase-shifted fringe frames (full-range sinusoids at `shifts`) of a
/// flat target: per pixel the least-squares phase Φ gives each sample its pattern value v_k =
/// 0.5 + 0.5 cos(Φ + s_k); (v_k, I_k) are fitted by I = a + g·v^γ (γ common to all pixels,
/// golden-section search) and the normalised samples (I − a)/g, binned by v, give the LUT.
/// With N >= 8 the phase error from the response itself is below 0.1 mrad for gamma <= 2.5.
ResponseCalibration CalibrateProjectorResponseFromFringes(
    std::span<const cv::Mat> frames,
    std::span<const double> shifts,
    const ResponseCalibrationOptions& options = {});

/// Phase post-correction for one response and shift set: the true phase as a function of
/// the phase least squares measures on fringes distorted by the response.
class PhaseCorrectionLut {
 public:
  /// Tabulates the measured phase at `size` true phases over [−π, π) (N-step least squares on
  /// r(0.5 + 0.5 cos(Φ + s_k)) in double), and inverts it. Throws InvalidArgumentError when
  /// the response or shifts are invalid, size < 16, or the measured phase is not monotone in
  /// the true one (a response so strong that the correction is ambiguous).
  PhaseCorrectionLut(const ProjectorResponse& response,
                     std::span<const double> shifts,
                     int size = 4096);

  /// True phase for a measured one (rad, any value; NaN stays NaN), in (−π, π].
  float Correct(float measured) const;
  /// Peak |measured − true| over the table, rad (the uncorrected error).
  double peak_error_rad() const { return peak_error_rad_; }

 private:
  std::vector<float> correction_;  // true − measured at equally spaced measured phases
  double peak_error_rad_ = 0.0;
};

/// phase->phase = lut.Correct(phase) over the valid pixels, in parallel over rows.
void CorrectPhase(const PhaseCorrectionLut& lut, WrappedPhase* phase);

}  // namespace fringe
