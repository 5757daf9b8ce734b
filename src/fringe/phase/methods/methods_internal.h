// What the phase methods of this folder share: the shift checks of the fixed-pattern methods.
// Each method file defines its row (extern const PhaseMethodInfo k…Method); phase_method.cc
// lists them. Not installed.
#pragma once

#include "fringe/core/error.h"
#include "fringe/phase/phase_internal.h"
#include "fringe/phase/phase_method.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <span>

namespace fringe::phase_internal {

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
