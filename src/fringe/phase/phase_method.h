// Phase retrieval methods behind one table: closed-form N-step algorithms, methods for
// unknown shifts (Carré, the advanced iterative algorithm), the fast intensity-ratio 3-step,
// the 2+1 method and Fourier-transform profilometry. docs/phase.md says when to use which.
//
// Each method is one row of PhaseMethods() (name, frames, shift pattern, extra images,
// options, entry point), defined in its own file under phase/methods/; the decoder, the CLI
// help, the benchmarks and the every-method tests iterate the table.
//
// Every method returns the wrapped phase Φ of I_k = A + B cos(Φ + s_k) in the convention of
// DESIGN.md §2 and ComputeWrappedPhase: Φ is the phase of the frame whose shift is s = 0 (for
// unknown shifts: of frame 0, whose shift is defined as 0).
#pragma once

#include "fringe/phase/fourier.h"
#include "fringe/phase/phase_shift.h"
#include "fringe/phase/unknown_shifts.h"

#include <opencv2/core.hpp>

#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace fringe {

/// A shift value meaning "unknown" in the shift lists given to RetrievePhase (a pattern whose
/// manifest says "shift": null, PatternSpec::shift_known = false).
inline constexpr double kUnknownShift = std::numeric_limits<double>::quiet_NaN();

enum class PhaseMethod {
  kAuto,          ///< "auto": a closed form when the shifts match one, AIA/Carré when unknown,
                  ///< else least squares (see ChoosePhaseMethod).
  kLeastSquares,  ///< "least-squares": any N >= 3 known shifts (ComputeWrappedPhase).
  kThreeStep,     ///< "3-step": s0 + {0, 120°, 240°}.
  kFourStep,      ///< "4-step": s0 + {0, 90°, 180°, 270°}.
  kHariharan5,    ///< "hariharan-5": Schwider–Hariharan, s0 + k·90°, k < 5.
  kSixStep,       ///< "6-step": s0 + k·60°, k < 6 (the equal-step N-step closed form).
  kSevenStep,     ///< "7-step": 7 frames s0 + k·90° (error-compensating window).
  kCarre,         ///< "carre": 4 frames, equal unknown step in (0°, 180°).
  kAia,           ///< "aia": N >= 3 frames, unknown arbitrary shifts (Wang & Han 2004).
  kRatio3,        ///< "ratio-3": fast 3-step intensity ratio + LUT (Huang 2006), 120° steps.
  kTwoPlusOne,    ///< "2+1": two fringe frames (any two known shifts) + one flat frame.
  kFtp,           ///< "ftp": one frame, Fourier-transform profilometry.
  kFtpOrthogonal  ///< "ftp-orthogonal": x-fringe frame + y-fringe frame (same A, B).
};

/// CLI / file name of a method ("least-squares", "3-step", ...).
const char* ToString(PhaseMethod method);
/// Inverse of ToString. Throws InvalidArgumentError listing the names on an unknown one.
PhaseMethod ParsePhaseMethod(std::string_view name);
/// Every method, in declaration order (for help texts and tests).
std::vector<PhaseMethod> AllPhaseMethods();

struct PhaseMethodOptions {
  PhaseMethod method = PhaseMethod::kAuto;
  /// Thresholds, saturation and outputs; every method honours min_modulation and the output_*
  /// switches. Saturation: least squares re-solves pixels from their unsaturated samples;
  /// closed forms, Carré, ratio-3 and 2+1 mark pixels with a saturated sample invalid; AIA
  /// leaves saturated pixels out of its shift estimate; FTP ignores it.
  PhaseShiftOptions phase;
  /// Largest |s_k − s_closed_form| (rad, after removing a common offset) for which auto and
  /// the explicit closed forms accept the shifts. The explicit ones throw beyond it.
  double closed_form_tolerance_rad = 1e-6;
  AiaOptions aia;
  CarreOptions carre;
  /// ratio-3: entries of the error-compensation table, 0 (none: Huang's linear ratio, peak
  /// error 0.0195 rad) or >= 2.
  int ratio_lut_size = 1024;
  /// 2+1: the flat frame shows the fringes' mean level (0.5) and gives A directly; its value
  /// is multiplied by this (e.g. 0.5 for a flat frame at level 1 with no ambient light).
  double flat_offset_scale = 1.0;
  FtpOptions ftp;

  bool IsValid(std::string* why) const;
};

/// What a method needs besides the fringe frames of its group.
enum class PhaseExtraImage {
  kNone,
  kMeanFlat,           ///< a flat frame at the fringes' mean level, after the fringes (2+1).
  kOrthogonalPartner,  ///< the frame of the same frequency along the other axis, after the
                       ///< fringe frame (ftp-orthogonal).
};

struct PhaseRetrieval;

/// One row of the method table: what the decoder, help texts, benchmarks and tests need to know
/// of a method.
struct PhaseMethodInfo {
  PhaseMethod method = PhaseMethod::kAuto;
  const char* name = "";     ///< CLI / file name (ToString).
  const char* summary = "";  ///< one line for help texts: frames and shifts.
  int min_frames = 1;        ///< fringe frames per group, the extra image not counted.
  int max_frames = 0;        ///< 0 = no upper bound.
  /// The fixed shift pattern s0 + k·step_rad it requires (closed forms, ratio-3), rad; 0 = any.
  double step_rad = 0.0;
  PhaseExtraImage extra = PhaseExtraImage::kNone;
  bool estimates_shifts = false;   ///< accepts unknown shifts and estimates them (Carré, AIA).
  bool uses_shifts = true;         ///< false: the shifts are ignored (FTP).
  bool auto_candidate = false;     ///< auto picks it when the shifts match step_rad.
  bool corrects_response = false;  ///< a projector response can be inverted after it.
  const char* options = "";        ///< the PhaseMethodOptions fields it reads besides `phase`.
  /// Runs the method (null for auto, which RetrievePhase resolves first): writes out->phase,
  /// out->shifts (given as the input shifts), iterations and converged, and appends its
  /// details to out->message (which starts with the name). Throws as RetrievePhase.
  void (*retrieve)(std::span<const cv::Mat> frames,
                   std::span<const double> shifts,
                   const PhaseMethodOptions& options,
                   PhaseRetrieval* out) = nullptr;
};

/// The method table, auto first, in PhaseMethod order.
std::span<const PhaseMethodInfo> PhaseMethods();
/// The row of `method`.
const PhaseMethodInfo& GetPhaseMethodInfo(PhaseMethod method);

/// What RetrievePhase did.
struct PhaseRetrieval {
  WrappedPhase phase;
  PhaseMethod method = PhaseMethod::kLeastSquares;  ///< the method that ran (auto resolved).
  /// The shifts used, one per frame, rad: the given ones, or for Carré/AIA the estimated
  /// ones with shifts[0] = 0. Empty for FTP.
  std::vector<double> shifts;
  int iterations = 0;     ///< AIA iterations (0 for the others).
  bool converged = true;  ///< AIA: shift change below tolerance.
  std::string message;    ///< one line: method, shifts, iterations.
};

/// The method `auto` picks for these shifts (NaN = unknown): all unknown → AIA (any N >= 3;
/// Carré only when asked for, as it needs equal steps); all known and matching a closed form
/// within `tolerance_rad` → that closed form (the rows with auto_candidate: 3-step, 4-step,
/// hariharan-5, 6-step, 7-step; 4- to 7-frame closed forms only when `saturation_checked` is
/// false, since least squares
/// re-solves saturated pixels); else least squares. Throws InvalidArgumentError when only
/// some shifts are unknown or a known one is not finite.
PhaseMethod ChoosePhaseMethod(std::span<const double> shifts,
                              double tolerance_rad,
                              bool saturation_checked);

/// Wrapped phase of `frames` (CV_8UC1, CV_16UC1 or CV_32FC1, same size and depth) by
/// `options.method`. `shifts`: one per frame, radians, kUnknownShift (NaN) where unknown;
/// for 2+1 the flat frame is last and its shift is ignored; FTP ignores the shifts (may be
/// empty). Throws InvalidArgumentError naming the frame or shift when the frames, shifts or
/// options do not suit the method (e.g. "4-step: shift 2 = 3.0 rad, expected 3.14159 ±
/// 1e-06 (s0 + k·90°)"). Per-pixel failures go to phase.valid.
PhaseRetrieval RetrievePhase(std::span<const cv::Mat> frames,
                             std::span<const double> shifts,
                             const PhaseMethodOptions& options = {});

/// As above, writing into `out` and reusing its buffers.
void RetrievePhase(std::span<const cv::Mat> frames,
                   std::span<const double> shifts,
                   const PhaseMethodOptions& options,
                   PhaseRetrieval* out);

/// The closed forms on their own. `shifts` must match the method's pattern (see
/// PhaseMethod) up to a common offset s0 and `options`' tolerance; 3-step/4-step/hariharan-5/
/// 6-step/7-step only. Same outputs and errors as ComputeWrappedPhase; pixels with a saturated
/// sample are invalid.
void ComputeClosedFormPhase(std::span<const cv::Mat> frames,
                            std::span<const double> shifts,
                            PhaseMethod method,
                            const PhaseShiftOptions& options,
                            WrappedPhase* out,
                            double tolerance_rad = 1e-6);

/// Fast 3-step intensity-ratio phase (Huang & Zhang 2006): frames at s0 + {0, 120°, 240°};
/// per pixel r = (I_med − I_min)/(I_max − I_min) in one of 6 sectors, phase = sector start ±
/// θ(r) with θ(r) = π/3·r + e(r) and e the error table (lut_size entries, linear
/// interpolation; 0 = uncompensated: e = 0). No arctangent. Outputs and errors as
/// ComputeWrappedPhase.
void ComputeRatioPhase(std::span<const cv::Mat> frames,
                       std::span<const double> shifts,
                       const PhaseShiftOptions& options,
                       int lut_size,
                       WrappedPhase* out,
                       double tolerance_rad = 1e-6);

/// 2+1 method: frames[0], frames[1] fringes at the known shifts[0], shifts[1] (not equal mod
/// π), frames[2] a flat image at the fringes' mean level: A = flat_offset_scale·I_2, then
/// (I_k − A) = B cos(Φ + s_k) is solved for B cos Φ, B sin Φ. Outputs as ComputeWrappedPhase
/// (offset = A).
void ComputeTwoPlusOnePhase(std::span<const cv::Mat> frames,
                            std::span<const double> shifts,
                            const PhaseShiftOptions& options,
                            double flat_offset_scale,
                            WrappedPhase* out);

}  // namespace fringe
