// Quality maps for spatial unwrapping (fringe/unwrap/spatial.h): per pixel, how far its wrapped
// phase can be trusted; larger = better, H×W CV_32FC1, 0 where invalid.
//
//   modulation          B (fringe contrast, input units): σ_φ ∝ 1/B for a fixed σ_I.
//   modulation/σ        B/σ_I with a per-pixel intensity noise σ_I² = read² + gain·A (read noise
//                       plus shot noise of the offset A), i.e. ∝ 1/σ_φ of the noise law
//                       σ_φ = sqrt(2/N)·σ_I/B (DESIGN.md §4): what modulation alone misses on
//                       bright, low-contrast surfaces.
//   phase-derivative variance  Ghiglia & Pritt (1998) eq. 3.92: in a k×k window,
//                       z = (sqrt(Σ(Δx - mean Δx)²) + sqrt(Σ(Δy - mean Δy)²))/k² of the wrapped
//                       differences; quality 1/(1 + z).
//   second difference   Herráez et al. (2002): 1/D, D² = H² + V² + D₁² + D₂² (the
//                       reliability that reliability-sorting unwrapping uses internally).
#pragma once

#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace fringe {

enum class QualityMapKind {
  kModulation,
  kModulationOverNoise,
  kPhaseDerivativeVariance,
  kSecondDifference,
};

/// CLI name: "modulation", "snr", "pdv", "second-difference".
const char* ToString(QualityMapKind kind);
/// Inverse of ToString. Throws InvalidArgumentError listing the names for an unknown one.
QualityMapKind ParseQualityMapKind(const std::string& name);
std::vector<QualityMapKind> AllQualityMapKinds();

struct QualityMapOptions {
  QualityMapKind kind = QualityMapKind::kModulation;
  /// Phase-derivative variance: window side k, odd, >= 3. Default 3.
  int window = 3;
  /// Modulation/σ: read noise σ_read (input units, >= 0) and shot-noise gain (input units per
  /// unit of A, >= 0); not both 0. Defaults 1 DN and 0 (the simulator's Gaussian noise).
  double read_noise = 1.0;
  double shot_gain = 0.0;

  bool IsValid(std::string* why) const;
};

/// Inputs of ComputeQualityMap: the phase shift's outputs (fringe/phase/phase_shift.h).
///   phase       H×W CV_32FC1 wrapped phase, radians (pdv, second difference).
///   modulation  H×W CV_32FC1 B (modulation, modulation/σ).
///   offset      H×W CV_32FC1 A (modulation/σ with shot_gain > 0).
///   valid       H×W CV_8UC1, non-zero = usable; empty = all finite pixels.
/// Maps a kind does not need may be empty.
struct QualityInputs {
  cv::Mat phase, modulation, offset, valid;
};

/// The quality map of `options.kind`. Parallel over rows where it matters. Throws
/// InvalidArgumentError when a needed input is missing, of the wrong type or size (naming it),
/// or the options are invalid.
cv::Mat_<float> ComputeQualityMap(const QualityInputs& inputs,
                                  const QualityMapOptions& options = {});

}  // namespace fringe
