// 2π and wrapping to the principal interval, in one place for every module (DESIGN.md §2:
// wrapped phase lies in (−π, π]).
#pragma once

#include <cmath>
#include <numbers>

namespace fringe {

inline constexpr double kTwoPi = 2.0 * std::numbers::pi;
inline constexpr float kTwoPiF = static_cast<float>(kTwoPi);
inline constexpr float kInvTwoPiF = static_cast<float>(1.0 / kTwoPi);

/// x wrapped into (−π, π] (exact: std::remainder, then the −π end moved to +π).
inline double WrapAngle(double x) {
  double r = std::remainder(x, kTwoPi);
  if (r <= -std::numbers::pi) r += kTwoPi;
  return r;
}

/// x − 2π·round(x/2π) in float: branch-free (vectorises), in [−π, π] up to rounding; for the
/// per-pixel loops, where the ±π end does not matter (differences of wrapped phases).
inline float WrapAngleFast(float x) { return x - kTwoPiF * std::nearbyint(x * kInvTwoPiF); }

}  // namespace fringe
