// The rows of the phase method table (each defined in its method's file in this folder) and
// the shift checks the fixed-pattern methods share. Not installed.
#pragma once

#include "fringe/core/error.h"
#include "fringe/phase/phase_internal.h"
#include "fringe/phase/phase_method.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <span>

namespace fringe::phase_internal {

extern const PhaseMethodInfo kLeastSquaresMethod;   // least_squares.cc
extern const PhaseMethodInfo kThreeStepMethod;      // closed_form.cc
extern const PhaseMethodInfo kFourStepMethod;       // closed_form.cc
extern const PhaseMethodInfo kHariharan5Method;     // closed_form.cc
extern const PhaseMethodInfo kSixStepMethod;        // closed_form.cc
extern const PhaseMethodInfo kSevenStepMethod;      // closed_form.cc
extern const PhaseMethodInfo kCarreMethod;          // carre.cc
extern const PhaseMethodInfo kAiaMethod;            // aia.cc
extern const PhaseMethodInfo kRatio3Method;         // ratio3.cc
extern const PhaseMethodInfo kTwoPlusOneMethod;     // two_plus_one.cc
extern const PhaseMethodInfo kFtpMethod;            // ftp.cc
extern const PhaseMethodInfo kFtpOrthogonalMethod;  // ftp.cc

/// Largest |wrap(s_k − s_0 − step·k)|.
inline double PatternDeviation(std::span<const double> shifts, double step) {
  double worst = 0.0;
  for (size_t k = 0; k < shifts.size(); ++k) {
    worst = std::max(worst, std::abs(WrapAngle(shifts[k] - shifts[0] - step * k)));
  }
  return worst;
}

/// Throws InvalidArgumentError "<who>: shift k = ..." unless `shifts` holds `frames` known
/// values s0 + step·k within `tolerance`.
inline void CheckShiftsMatch(
    const char* who, std::span<const double> shifts, int frames, double step, double tolerance) {
  if (static_cast<int>(shifts.size()) != frames) {
    FRINGE_THROW(InvalidArgumentError)
        << who << ": " << shifts.size() << " shifts, expected " << frames;
  }
  for (int k = 0; k < frames; ++k) {
    if (!std::isfinite(shifts[k])) {
      FRINGE_THROW(InvalidArgumentError) << who << ": shift " << k << " = " << shifts[k]
                                         << ", expected a known finite value (radians)";
    }
    const double expected = shifts[0] + step * k;
    if (std::abs(WrapAngle(shifts[k] - expected)) > tolerance) {
      FRINGE_THROW(InvalidArgumentError)
          << who << ": shift " << k << " = " << shifts[k] << " rad, expected " << expected << " ± "
          << tolerance << " (s0 + k·" << step * 180.0 / std::numbers::pi << "°)";
    }
  }
}

}  // namespace fringe::phase_internal
