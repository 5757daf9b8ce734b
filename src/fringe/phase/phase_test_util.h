// Synthetic fringes and phase-error statistics for the phase tests (not installed).
#pragma once

#include "fringe/phase/phase_shift.h"

#include <opencv2/core.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>
#include <random>
#include <vector>

namespace fringe::testing {

/// Phase of the synthetic scenes: a tilted plane, `periods` fringes across `cols` plus a slow
/// bump, rad (not wrapped).
inline double SceneTruePhase(int y, int x, int cols, double periods = 16.0) {
  return 2.0 * std::numbers::pi * periods * (x + 0.13 * y) / cols +
         0.7 * std::sin(0.02 * x) * std::cos(0.015 * y);
}

/// Frames I_k = offset + b·f(cos(Φ + s_k)) + N(0, σ) as CV_32FC1, Φ from SceneTruePhase;
/// `shape` maps the unit cosine (default: identity). f(c) applies before the offset.
inline std::vector<cv::Mat> MakeFrames(int rows,
                                       int cols,
                                       const std::vector<double>& shifts,
                                       double offset,
                                       double b,
                                       double sigma,
                                       std::mt19937_64* rng,
                                       const std::function<double(double)>& shape = {}) {
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<cv::Mat> frames;
  for (double s : shifts) {
    cv::Mat_<float> f(rows, cols);
    for (int y = 0; y < rows; ++y) {
      for (int x = 0; x < cols; ++x) {
        const double c = std::cos(SceneTruePhase(y, x, cols) + s);
        const double v = shape ? shape(c) : c;
        f(y, x) = static_cast<float>(offset + b * v + (sigma > 0 ? sigma * noise(*rng) : 0.0));
      }
    }
    frames.push_back(f);
  }
  return frames;
}

struct PhaseErrorStats {
  double rms = 0.0;   ///< about zero (the bias included), rad
  double std = 0.0;   ///< about the mean, rad
  double max = 0.0;   ///< max |error|, rad
  double mean = 0.0;  ///< rad
  long pixels = 0;
};

/// Error of `phase` against SceneTruePhase (wrapped difference) over the valid pixels at least
/// `margin` from the border.
inline PhaseErrorStats PhaseError(const WrappedPhase& phase,
                                  int margin = 0,
                                  double periods = 16.0) {
  PhaseErrorStats s;
  double sum = 0.0, sum2 = 0.0;
  const int rows = phase.phase.rows, cols = phase.phase.cols;
  for (int y = margin; y < rows - margin; ++y) {
    for (int x = margin; x < cols - margin; ++x) {
      if (!phase.valid(y, x)) continue;
      const double e = std::remainder(phase.phase(y, x) - SceneTruePhase(y, x, cols, periods),
                                      2 * std::numbers::pi);
      sum += e;
      sum2 += e * e;
      s.max = std::max(s.max, std::abs(e));
      ++s.pixels;
    }
  }
  if (s.pixels > 0) {
    s.mean = sum / s.pixels;
    s.rms = std::sqrt(sum2 / s.pixels);
    s.std = std::sqrt(std::max(0.0, sum2 / s.pixels - s.mean * s.mean));
  }
  return s;
}

}  // namespace fringe::testing
