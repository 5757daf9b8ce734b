// A vectorisable float atan2 for the per-pixel phase kernels.
//
// Range reduction to t = min(|x|, |y|) / max(|x|, |y|) in [0, 1], then atan(t) ≈ t·P(t²)
// with P the degree-6 minimax polynomial (absolute error, computed by a Remez exchange in
// long double on [0, 1]): its own error is 2.5e-7 rad; evaluated in float with FMA, plus the
// rounding of the division and of the final π/2 − r and π − r, the measured maximum error
// against std::atan2 is below 5e-7 rad. kFastAtan2MaxError states the guaranteed bound
// (tested on a dense grid covering axes, zeros and all sign combinations).
//
// Branch-free (selects only), so loops calling it auto-vectorise at -O3.
#pragma once

#include <cmath>
#include <numbers>

namespace fringe {

/// Bound on |FastAtan2(y, x) − atan2(y, x)| in radians, for finite inputs, measured as the
/// angular distance (−π and π are the same angle).
inline constexpr float kFastAtan2MaxError = 1e-6f;

namespace internal {
/// a·b + c, fused where the target has FMA (ISO C++ mode does not contract a*b + c itself).
inline float MulAdd(float a, float b, float c) {
#if defined(__FMA__) || defined(__AVX512F__)
  return std::fma(a, b, c);
#else
  return a * b + c;
#endif
}
}  // namespace internal

/// atan2(y, x) in float, result in (−π, π]: atan2(±0, x < 0) = π, atan2(±0, ±0) = 0 and
/// atan2(y, x) = π for the y < 0 values whose true angle rounds to −π. NaN in → NaN out.
/// Infinite inputs are not supported (unspecified result).
inline float FastAtan2(float y, float x) {
  // Minimax coefficients of atan(t)/t as a polynomial in t², t in [0, 1].
  constexpr float kC0 = 9.999961257e-01f;
  constexpr float kC1 = -3.331736922e-01f;
  constexpr float kC2 = 1.980781555e-01f;
  constexpr float kC3 = -1.323334277e-01f;
  constexpr float kC4 = 7.962366939e-02f;
  constexpr float kC5 = -3.360421956e-02f;
  constexpr float kC6 = 6.811792962e-03f;
  constexpr float kPi = std::numbers::pi_v<float>;
  constexpr float kHalfPi = 0.5f * std::numbers::pi_v<float>;

  const float ax = std::fabs(x);
  const float ay = std::fabs(y);
  const float hi = ax > ay ? ax : ay;
  const float lo = ax > ay ? ay : ax;
  const float t = lo / (hi > 0.0f ? hi : 1.0f);  // unconditional division: no branch
  const float t2 = t * t;
  float p = kC6;
  p = internal::MulAdd(p, t2, kC5);
  p = internal::MulAdd(p, t2, kC4);
  p = internal::MulAdd(p, t2, kC3);
  p = internal::MulAdd(p, t2, kC2);
  p = internal::MulAdd(p, t2, kC1);
  p = internal::MulAdd(p, t2, kC0);
  float r = t * p;
  r = ay > ax ? kHalfPi - r : r;
  r = x < 0.0f ? kPi - r : r;
  r = y < 0.0f ? -r : r;
  r = r <= -kPi ? kPi : r;  // keep (−π, π]
  // NaN propagation: comparisons with NaN are false, so a NaN input could otherwise vanish.
  return (x == x && y == y) ? r : x + y;
}

/// out[i] = FastAtan2(y[i], x[i]) for i < n. `out` may alias `y` or `x`.
inline void FastAtan2(const float* y, const float* x, float* out, int n) {
  for (int i = 0; i < n; ++i) out[i] = FastAtan2(y[i], x[i]);
}

}  // namespace fringe
