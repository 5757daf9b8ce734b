#include "fringe/phase/noise_estimate.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

namespace fringe {
namespace {

double Sample(const cv::Mat& frame, int y, int x) {
  switch (frame.depth()) {
    case CV_8U:
      return frame.at<uint8_t>(y, x);
    case CV_16U:
      return frame.at<uint16_t>(y, x);
    default:
      return frame.at<float>(y, x);
  }
}

double Median(std::vector<double>* values) {
  auto middle = values->begin() + values->size() / 2;
  std::nth_element(values->begin(), middle, values->end());
  return *middle;
}

}  // namespace

FitResiduals MeasureFitResiduals(std::span<const cv::Mat> frames,
                                 std::span<const double> shifts,
                                 const WrappedPhase& phase,
                                 double min_modulation,
                                 double saturation_level,
                                 int stride) {
  FRINGE_CHECK_EQ(frames.size(), shifts.size()) << "MeasureFitResiduals: frames and shifts";
  FRINGE_CHECK_GE(stride, 1) << "MeasureFitResiduals: stride";
  FitResiduals result;
  const size_t n = frames.size();
  if (n < 4) {
    result.sigma_intensity = std::numeric_limits<double>::quiet_NaN();
    return result;
  }
  std::vector<double> cos_shift(n), sin_shift(n);
  for (size_t k = 0; k < n; ++k) {
    cos_shift[k] = std::cos(shifts[k]);
    sin_shift[k] = std::sin(shifts[k]);
  }
  // Sampled rows in parallel (the samples are latency-bound gathers); per-row results are
  // merged in row order, so the estimate does not depend on the thread count.
  const int sampled_rows = (phase.phase.rows + stride - 1) / stride;
  std::vector<std::vector<double>> row_ratios(sampled_rows);
  std::vector<double> row_variance(sampled_rows, 0.0);
  ParallelForRows(
      sampled_rows,
      [&](int r0, int r1) {
        for (int r = r0; r < r1; ++r) {
          const int y = r * stride;
          std::vector<double>& ratios = row_ratios[r];
          for (int x = 0; x < phase.phase.cols; x += stride) {
            const double b = phase.modulation(y, x);
            if (!phase.valid(y, x) || !(b > min_modulation)) continue;
            // A + B cos(φ + s) = A + (B cos φ) cos s - (B sin φ) sin s: one sincos per pixel.
            const double a = phase.offset(y, x), phi = phase.phase(y, x);
            const double bc = b * std::cos(phi), bs = b * std::sin(phi);
            double ssr = 0.0;
            bool saturated = false;
            for (size_t k = 0; k < n; ++k) {
              const double value = Sample(frames[k], y, x);
              saturated |= saturation_level > 0.0 && value >= saturation_level;
              const double res = value - (a + bc * cos_shift[k] - bs * sin_shift[k]);
              ssr += res * res;
            }
            if (saturated) continue;
            row_variance[r] += ssr / static_cast<double>(n - 3);
            ratios.push_back(std::sqrt(ssr / static_cast<double>(n)) / b);
          }
        }
      },
      4);
  double sum_variance = 0.0;
  std::vector<double> ratios;
  for (int r = 0; r < sampled_rows; ++r) {
    sum_variance += row_variance[r];
    ratios.insert(ratios.end(), row_ratios[r].begin(), row_ratios[r].end());
  }
  result.pixels = static_cast<long>(ratios.size());
  if (ratios.empty()) {
    result.sigma_intensity = std::numeric_limits<double>::quiet_NaN();
    return result;
  }
  result.sigma_intensity = std::sqrt(sum_variance / static_cast<double>(ratios.size()));
  result.median_residual_over_modulation = Median(&ratios);
  return result;
}

double EstimateNoiseFromPhaseRoughness(const WrappedPhase& phase, int steps, int stride) {
  FRINGE_CHECK_GE(steps, 3) << "EstimateNoiseFromPhaseRoughness: steps";
  FRINGE_CHECK_GE(stride, 1) << "EstimateNoiseFromPhaseRoughness: stride";
  std::vector<double> z;
  const double two_over_n = 2.0 / steps;
  auto wrap = [](double v) {
    return v - 2.0 * std::numbers::pi * std::round(v / (2.0 * std::numbers::pi));
  };
  for (int y = 0; y < phase.phase.rows; y += stride) {
    const float* p = phase.phase[y];
    const float* b = phase.modulation[y];
    const uint8_t* v = phase.valid[y];
    for (int x = 1; x + 1 < phase.phase.cols; x += stride) {
      if (!v[x - 1] || !v[x] || !v[x + 1]) continue;
      const double d = wrap(p[x + 1] - 2.0 * p[x] + p[x - 1]);
      const double unit = two_over_n * (1.0 / (b[x - 1] * b[x - 1]) + 4.0 / (b[x] * b[x]) +
                                        1.0 / (b[x + 1] * b[x + 1]));
      z.push_back(std::abs(d) / std::sqrt(unit));
    }
  }
  if (z.empty()) return std::numeric_limits<double>::quiet_NaN();
  constexpr double kMedianAbsNormal = 0.6744897501960817;
  return Median(&z) / kMedianAbsNormal;
}

}  // namespace fringe
