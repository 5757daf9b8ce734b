// Internal to fringe::sim (not installed): the noise model of the virtual scanner, shared by
// the trace (sub-pixel, lens and interreflection strata) and the shading (sensor noise), and
// the sub-surface scattering kernel the shading calls (simulator_subsurface.cc).
//
// Counter-based Gaussian noise: each (seed, image, row) has a key hashed from the three;
// pixels 2j and 2j+1 of the row take the two normals of Marsaglia's polar method fed by
// SplitMix64 hashes of (key, j, attempt). So every pixel's noise is a pure function of
// (seed, image, row, column), whatever the thread scheduling.
//
// These are per-pixel helpers of the hot loops: they stay inline here.
#pragma once

#include "fringe/sim/scene.h"
#include "fringe/sim/simulator.h"

#include <opencv2/core.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <span>

namespace fringe::sim_internal {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

constexpr uint64_t kGolden = 0x9e3779b97f4a7c15ULL;

inline uint64_t Mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

inline uint64_t RowKey(uint64_t seed, int image_index, int row) {
  return Mix64(Mix64(Mix64(seed) + static_cast<uint64_t>(image_index) * kGolden) +
               static_cast<uint64_t>(row));
}

// Two independent N(0, 1) for pair `pair` of a row stream (Marsaglia's polar method): the
// k-th attempt draws (a, b) uniform in (-1, 1)² from the 64-bit hash of (stream, pair, k),
// accepted when 0 < s = a² + b² < 1 (probability π/4), then g = (a, b)·sqrt(-2 ln s / s).
// 32 bits per uniform; the attempt count depends only on the counter, not on scheduling.
inline void PolarGaussianPair(uint64_t row_key, uint64_t pair, double* g0, double* g1) {
  constexpr double kTwoPow31Inv = 1.0 / 2147483648.0;
  const uint64_t pair_key = Mix64(row_key + (pair + 1) * kGolden);
  for (uint64_t attempt = 0;; ++attempt) {
    const uint64_t h = attempt == 0 ? pair_key : Mix64(pair_key + attempt * kGolden);
    const double a = (static_cast<double>(h >> 32) + 0.5) * kTwoPow31Inv - 1.0;
    const double b = (static_cast<double>(h & 0xffffffffULL) + 0.5) * kTwoPow31Inv - 1.0;
    const double s = a * a + b * b;
    if (s < 1.0 && s > 0.0) {
      const double m = std::sqrt(-2.0 * std::log(s) / s);
      *g0 = a * m;
      *g1 = b * m;
      return;
    }
  }
}

// Uniform in [0, 1) from a 64-bit hash.
inline double Uniform(uint64_t h) { return static_cast<double>(h >> 11) * 0x1.0p-53; }

// Poisson(λ) by inversion for small λ (< 30), from one uniform.
inline double PoissonSmall(double lambda, double uniform) {
  double p = std::exp(-lambda), cdf = p;
  int k = 0;
  while (uniform > cdf && k < 200) {
    ++k;
    p *= lambda / k;
    cdf += p;
  }
  return k;
}

// The sensor: expected linear DN `value` → output DN (noise, saturation, response, rounding).
struct SensorModel {
  bool physical = false;
  double sigma = 0.0;      // gaussian
  double k = 1.0;          // DN per electron (physical)
  double full_well = 0.0;  // electrons
  double read_e = 0.0;     // electrons
  double max_dn = 255.0;
  double response_gamma = 1.0;

  explicit SensorModel(const SensorOptions& s)
      : physical(s.noise_model == NoiseModel::kPhysical),
        sigma(s.noise_sigma_dn),
        k(s.gain * s.MaxDn() / s.full_well_e),
        full_well(s.full_well_e),
        read_e(s.read_noise_e),
        max_dn(s.MaxDn()),
        response_gamma(s.response_gamma) {}
};

// ---- Sub-surface scattering (simulator_subsurface.cc) ------------------------------------

/// Channels of a scattering batch: up to kSubsurfaceChannels - 1 patterns' diffuse light, then
/// the pixel area (the normalisation) in the last channel. Always all of them, so that every
/// pattern's light takes the same arithmetic whatever the batch (a batch of one gives the
/// images of a batch of fifteen bit for bit).
inline constexpr int kSubsurfaceChannels = 16;

/// Adds the light that scatters under the surface: for every pixel p of a scattering object
/// (fraction f, σ) and every pattern k < linear.size(),
///   linear[k](p) += f·Σ_q G(|X_q − X_p|)·mass[q][k] / Σ_q G(|X_q − X_p|)·mass[q][15]
/// with G(r) = exp(−r²/(2σ²)) over the pixels q of the same object within 4σ (see the file).
/// `mass`: H·W·kSubsurfaceChannels floats, [pixel][channel], area × diffuse light (0 off the
/// scattering objects) and the area in the last channel; `linear`: up to 15 H×W images, DN, the
/// light less f·diffuse.
void ScatterSubsurface(const TracedSubsurface& subsurface,
                       const float* mass,
                       std::span<cv::Mat_<double>> linear);

}  // namespace fringe::sim_internal
