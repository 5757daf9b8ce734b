// Fourier-transform profilometry (FTP, Takeda & Mutoh 1983) on one fringe image, and the
// orthogonal-pattern variant.
//
// One image I = A + B cos Φ with Φ = carrier + object phase: the mean is removed, the image
// is multiplied by a Tukey window (flat centre, raised-cosine taper of `taper_fraction` of
// each side, which keeps the borders from leaking a cross of energy through the spectrum),
// zero-padded to cv::getOptimalDFTSize and transformed with cv::dft. The carrier is the
// strongest bin within 45° of the +axis direction (k_axis > 0, |k_across| <= k_axis) outside
// a disc of `dc_exclusion_bins` around DC.
// The filter is a radially symmetric raised-cosine band-pass centred on the carrier: 1 out to
// (1 − filter_taper)·R, cos² down to 0 at R, with R = filter_radius_fraction·|k_carrier|. A
// smooth edge rings much less than a rectangular window (OpenCV's SinusoidalPattern uses a
// fixed 42×42-bin box); R = |k|/2 (default) is the widest radius whose disc cannot meet the
// zero order when that lobe spreads as far as the first order does. The inverse transform of
// the filtered lobe is (B/2)·w·e^{iΦ}; Φ = arg, B = 2|·|/w, w the Tukey window.
//
// Orthogonal variant: a second image of the same scene with fringes at a right angle,
// I2 = A + B cos Ψ. I1 − I2 has no zero order (A cancels, and B·cos, B·cos at right angles
// put their lobes on different axes), so the filter radius may reach |k| (default
// orthogonal_radius_fraction = 1.0, twice the single-image width): the nearest other lobes
// are ±k rotated by 90° at distance √2|k|.
#pragma once

#include "fringe/phase/phase_shift.h"

#include <opencv2/core.hpp>

#include <span>
#include <string>

namespace fringe {

struct FtpOptions {
  /// Fringe direction: the carrier is searched in the half-plane k_x > 0 (true: Φ grows with
  /// the camera column, vertical fringes) or k_y > 0 (false: with the row). For a set-up
  /// where Φ decreases along that camera coordinate set phase_increases = false.
  bool carrier_along_x = true;
  bool phase_increases = true;
  /// Tukey taper width per side, fraction of the image side, [0, 0.5].
  double taper_fraction = 0.1;
  /// Bins around DC excluded from the carrier search, >= 1.
  int dc_exclusion_bins = 4;
  /// Filter radius R as a fraction of |k_carrier|, (0, 1]; single image.
  double filter_radius_fraction = 0.5;
  /// Same for the orthogonal variant, (0, 1.4].
  double orthogonal_radius_fraction = 1.0;
  /// Fraction of R over which the filter falls from 1 to 0, [0, 1].
  double filter_taper = 0.5;
  /// Pixels whose Tukey weight w is below this are invalid (B cannot be restored), (0, 1].
  double min_window_weight = 0.05;
  bool IsValid(std::string* why) const;
};

struct FtpResult {
  cv::Point2d carrier_bins;    ///< (k_x, k_y) of the carrier peak, DFT bins of the padded size.
  cv::Point2d carrier_cycles;  ///< the same in cycles per image side (k·side/padded side).
  cv::Size padded_size;
};

/// FTP on one image (CV_8UC1, CV_16UC1 or CV_32FC1). Writes phase (Φ wrapped), modulation B,
/// offset A = I − B cos Φ, valid (B > min_modulation and w >= min_window_weight); samples = 1.
/// Throws InvalidArgumentError on an empty image, bad options or when no carrier is found (a blank
/// image).
FtpResult ComputeFtpPhase(const cv::Mat& frame,
                          const PhaseShiftOptions& phase_options,
                          const FtpOptions& options,
                          WrappedPhase* out);

/// Orthogonal FTP: `frame` with its carrier as options say and `orthogonal` with fringes at a
/// right angle, same scene, A and B. Phase of `frame`. Throws as ComputeFtpPhase and when
/// the sizes or depths differ.
FtpResult ComputeOrthogonalFtpPhase(const cv::Mat& frame,
                                    const cv::Mat& orthogonal,
                                    const PhaseShiftOptions& phase_options,
                                    const FtpOptions& options,
                                    WrappedPhase* out);

}  // namespace fringe
