#include "fringe/phase/unknown_shifts.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/phase/fast_atan2.h"
#include "fringe/phase/phase_internal.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <numbers>
#include <sstream>
#include <vector>

namespace fringe {
namespace {

using phase_internal::AllocateOutputs;
using phase_internal::CheckFrames;
using phase_internal::CheckOptions;
using phase_internal::SaturationLevel;
using phase_internal::WrapAngle;

constexpr double kPi = std::numbers::pi;

// One block of Carré: a = B' cos Φ, b = B' sin Φ (B' = B·8 sin²α cos α), top and the offset;
// out of line to vectorise.
template <typename T>
[[gnu::noinline]] void CarreBlock(const T* __restrict f0,
                                  const T* __restrict f1,
                                  const T* __restrict f2,
                                  const T* __restrict f3,
                                  int len,
                                  float rotate_c,
                                  float rotate_s,
                                  float gain,
                                  float* __restrict a,
                                  float* __restrict b,
                                  float* __restrict top,
                                  float* __restrict offset) {
  for (int i = 0; i < len; ++i) {
    const float i0 = static_cast<float>(f0[i]), i1 = static_cast<float>(f1[i]);
    const float i2 = static_cast<float>(f2[i]), i3 = static_cast<float>(f3[i]);
    const float d1 = i1 - i2, d0 = i0 - i3;
    const float p = (3.0f * d1 - d0) * (d1 + d0);
    const float root = std::sqrt(std::max(p, 0.0f));
    const float num = (d1 < 0.0f ? -root : root) * gain;  // B sin φc
    const float den = ((i1 + i2) - (i0 + i3)) * gain;     // B cos φc
    // Φ = φc − 3α: rotate (den, num) by −3α before the arctangent.
    a[i] = den * rotate_c + num * rotate_s;
    b[i] = num * rotate_c - den * rotate_s;
    top[i] = std::max(std::max(i0, i1), std::max(i2, i3));
    offset[i] = 0.25f * (i0 + i1 + i2 + i3);
  }
}

template <typename T>
void CarreRows(std::span<const cv::Mat> frames,
               double half_step,
               const PhaseShiftOptions& o,
               double saturation_level,
               int y0,
               int y1,
               WrappedPhase* out) {
  constexpr int kBlock = phase_internal::kBlock;
  const int cols = frames[0].cols;
  const double sa = std::sin(half_step), ca = std::cos(half_step);
  const float gain = static_cast<float>(1.0 / (8.0 * sa * sa * ca));
  const float rotate_c = static_cast<float>(std::cos(3.0 * half_step));
  const float rotate_s = static_cast<float>(std::sin(3.0 * half_step));
  const float level = saturation_level > 0.0 ? static_cast<float>(saturation_level) : FLT_MAX;
  alignas(64) float a[kBlock], b[kBlock], top[kBlock], spare_m[kBlock], spare_o[kBlock];
  for (int y = y0; y < y1; ++y) {
    const T* f0 = frames[0].ptr<T>(y);
    const T* f1 = frames[1].ptr<T>(y);
    const T* f2 = frames[2].ptr<T>(y);
    const T* f3 = frames[3].ptr<T>(y);
    float* phase = out->phase.ptr<float>(y);
    uint8_t* valid = out->valid.ptr<uint8_t>(y);
    float* modulation = o.output_modulation ? out->modulation.ptr<float>(y) : nullptr;
    float* offset = o.output_offset ? out->offset.ptr<float>(y) : nullptr;
    for (int x0 = 0; x0 < cols; x0 += kBlock) {
      const int len = std::min(kBlock, cols - x0);
      CarreBlock<T>(f0 + x0,
                    f1 + x0,
                    f2 + x0,
                    f3 + x0,
                    len,
                    rotate_c,
                    rotate_s,
                    gain,
                    a,
                    b,
                    top,
                    offset ? offset + x0 : spare_o);
      phase_internal::FinishBlock(len,
                                  a,
                                  b,
                                  top,
                                  o.min_modulation,
                                  level,
                                  phase + x0,
                                  modulation ? modulation + x0 : spare_m,
                                  valid + x0);
    }
    if (o.output_samples) std::fill_n(out->samples.ptr<uint8_t>(y), cols, uint8_t{4});
  }
}

double Median(std::vector<double>* v) {
  const auto mid = v->begin() + static_cast<long>(v->size() / 2);
  std::nth_element(v->begin(), mid, v->end());
  return *mid;
}

// Every `stride`-th row and column of `frame`, same type.
cv::Mat Subsample(const cv::Mat& frame, int stride) {
  if (stride == 1) return frame;
  cv::Mat out((frame.rows + stride - 1) / stride, (frame.cols + stride - 1) / stride, frame.type());
  const size_t elem = frame.elemSize();
  for (int y = 0; y < out.rows; ++y) {
    const uint8_t* src = frame.ptr<uint8_t>(y * stride);
    uint8_t* dst = out.ptr<uint8_t>(y);
    for (int x = 0; x < out.cols; ++x) std::memcpy(dst + x * elem, src + x * stride * elem, elem);
  }
  return out;
}

double SampleAt(const cv::Mat& m, int y, int x) {
  switch (m.depth()) {
    case CV_8U:
      return m.at<uint8_t>(y, x);
    case CV_16U:
      return m.at<uint16_t>(y, x);
    default:
      return m.at<float>(y, x);
  }
}

}  // namespace

bool CarreOptions::IsValid(std::string* why) const {
  if (min_step_signal > 0.0 && min_step_signal < 1.0) return true;
  if (why != nullptr) {
    std::ostringstream s;
    s << "min_step_signal = " << min_step_signal << ", expected a value in (0, 1)";
    *why = s.str();
  }
  return false;
}

bool AiaOptions::IsValid(std::string* why) const {
  std::ostringstream s;
  if (max_iterations < 1) {
    s << "max_iterations = " << max_iterations << ", expected >= 1";
  } else if (!(tolerance_rad > 0.0 && std::isfinite(tolerance_rad))) {
    s << "tolerance_rad = " << tolerance_rad << ", expected a finite value > 0";
  } else if (stride < 1) {
    s << "stride = " << stride << ", expected >= 1";
  } else if (!(min_modulation_factor >= 1.0 && std::isfinite(min_modulation_factor))) {
    s << "min_modulation_factor = " << min_modulation_factor << ", expected a finite value >= 1";
  } else {
    return true;
  }
  if (why != nullptr) *why = s.str();
  return false;
}

double CarrePixel(double i0, double i1, double i2, double i3, double* half_step) {
  const double d1 = i1 - i2, d0 = i0 - i3;
  const double p = (3.0 * d1 - d0) * (d1 + d0);
  const double root = std::sqrt(std::max(p, 0.0));
  const double num = d1 < 0.0 ? -root : root;
  const double den = (i1 + i2) - (i0 + i3);
  if (half_step != nullptr) {
    const double tan2 = (3.0 * d1 - d0) / (d1 + d0);
    *half_step = (d1 + d0 != 0.0 && tan2 >= 0.0) ? std::atan(std::sqrt(tan2))
                                                 : std::numeric_limits<double>::quiet_NaN();
  }
  double phi = std::atan2(num, den);
  if (phi <= -kPi) phi = kPi;
  return phi;
}

CarreResult ComputeCarrePhase(std::span<const cv::Mat> frames,
                              const PhaseShiftOptions& phase_options,
                              const CarreOptions& options,
                              WrappedPhase* out) {
  const std::string who = "carre";
  FRINGE_CHECK(out != nullptr) << who << ": out is null";
  CheckOptions(who, phase_options);
  std::string why;
  if (!options.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << who << ": options: " << why;
  CheckFrames(who, frames, 4);
  const double level = SaturationLevel(frames[0].type(), phase_options.saturation_level);
  // The step from the pixels where it is well determined: |sin φc| >= min_step_signal, B well
  // above the threshold, no saturated sample. Every 4th row and column is plenty (a median
  // over ~1/16 of the pixels).
  std::vector<double> halves;
  const int rows = frames[0].rows, cols = frames[0].cols;
  for (int y = 0; y < rows; y += 4) {
    for (int x = 0; x < cols; x += 4) {
      const double i0 = SampleAt(frames[0], y, x), i1 = SampleAt(frames[1], y, x);
      const double i2 = SampleAt(frames[2], y, x), i3 = SampleAt(frames[3], y, x);
      if (level > 0.0 && std::max({i0, i1, i2, i3}) >= level) continue;
      double half = 0.0;
      const double phi = CarrePixel(i0, i1, i2, i3, &half);
      if (!std::isfinite(half)) continue;
      const double contrast = std::max({i0, i1, i2, i3}) - std::min({i0, i1, i2, i3});
      if (contrast < 4.0 * phase_options.min_modulation) continue;
      if (std::abs(std::sin(phi)) < options.min_step_signal) continue;
      halves.push_back(half);
    }
  }
  if (halves.empty()) {
    FRINGE_THROW(InvalidArgumentError)
        << who << ": no pixel determines the step (blank frames or no modulation)";
  }
  CarreResult result;
  result.step_pixels = static_cast<long>(halves.size());
  const double half_step = Median(&halves);
  result.step_rad = 2.0 * half_step;
  AllocateOutputs(frames[0].size(), phase_options, out);
  ParallelForRows(rows, [&](int y0, int y1) {
    phase_internal::DispatchDepth(frames[0].depth(), [&](auto pixel) {
      CarreRows<decltype(pixel)>(frames, half_step, phase_options, level, y0, y1, out);
    });
  });
  return result;
}

AiaResult ComputeAiaPhase(std::span<const cv::Mat> frames,
                          std::span<const double> initial_shifts,
                          const PhaseShiftOptions& phase_options,
                          const AiaOptions& options,
                          WrappedPhase* out) {
  const std::string who = "aia";
  FRINGE_CHECK(out != nullptr) << who << ": out is null";
  CheckOptions(who, phase_options);
  std::string why;
  if (!options.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << who << ": options: " << why;
  CheckFrames(who, frames, -1, 3);
  const int n = static_cast<int>(frames.size());
  std::vector<double> shifts(n);
  if (initial_shifts.empty()) {
    for (int k = 0; k < n; ++k) shifts[k] = 2.0 * kPi * k / n;
  } else {
    if (static_cast<int>(initial_shifts.size()) != n) {
      FRINGE_THROW(InvalidArgumentError)
          << who << ": " << initial_shifts.size() << " initial shifts for " << n << " frames";
    }
    for (int k = 0; k < n; ++k) {
      if (!std::isfinite(initial_shifts[k])) {
        FRINGE_THROW(InvalidArgumentError) << who << ": initial shift " << k << " = "
                                           << initial_shifts[k] << ", expected a finite value";
      }
      shifts[k] = initial_shifts[k];
    }
  }
  std::vector<cv::Mat> small(n);
  for (int k = 0; k < n; ++k) small[k] = Subsample(frames[k], options.stride);
  PhaseShiftOptions fit = phase_options;
  fit.output_modulation = fit.output_offset = fit.output_samples = true;
  const double min_b =
      options.min_modulation_factor * std::max(phase_options.min_modulation, 1e-6f);

  AiaResult result;
  WrappedPhase estimate;
  for (int it = 0; it < options.max_iterations; ++it) {
    ComputeWrappedPhase(small, shifts, fit, &estimate);  // step 1: per-pixel phase
    // Step 2 (the paper's): per frame, I_k = a_k + b_k cos Φ + c_k sin Φ over the pixels,
    // b_k = B cos s_k and c_k = −B sin s_k, by least squares (3×3 normal equations in double).
    // A per-pixel offset from step 1 is not used: with wrong shifts it carries a fringe-locked
    // error that makes wrong shifts a fixed point.
    // One pass over the pixels: cos Φ, sin Φ once per pixel, the normal matrix (the same for
    // every frame) and one right-hand side per frame.
    Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
    std::vector<Eigen::Vector3d> rhs(n, Eigen::Vector3d::Zero());
    long used = 0;
    for (int y = 0; y < small[0].rows; ++y) {
      const float* phi = estimate.phase.ptr<float>(y);
      const float* b = estimate.modulation.ptr<float>(y);
      const uint8_t* valid = estimate.valid.ptr<uint8_t>(y);
      const uint8_t* samples = estimate.samples.ptr<uint8_t>(y);
      for (int x = 0; x < small[0].cols; ++x) {
        if (!valid[x] || samples[x] != n || !(b[x] >= min_b)) continue;
        const Eigen::Vector3d row(1.0, std::cos(phi[x]), std::sin(phi[x]));
        normal += row * row.transpose();
        for (int k = 0; k < n; ++k) rhs[k] += row * SampleAt(small[k], y, x);
        ++used;
      }
    }
    if (used < 16 || !(std::abs(normal.determinant()) > 0.0)) {
      FRINGE_THROW(InvalidArgumentError)
          << who << ": only " << used << " pixels with modulation >= " << min_b
          << " to estimate the shifts from";
    }
    const Eigen::LDLT<Eigen::Matrix3d> solver(normal);
    std::vector<double> next(n);
    for (int k = 0; k < n; ++k) {
      const Eigen::Vector3d p = solver.solve(rhs[k]);
      next[k] = std::atan2(-p(2), p(1));
    }
    double change = 0.0;
    for (int k = 0; k < n; ++k) {
      double s = WrapAngle(next[k] - next[0]);
      if (s < 0.0) s += 2.0 * kPi;
      change = std::max(change, std::abs(WrapAngle(s - shifts[k])));
      shifts[k] = s;
    }
    shifts[0] = 0.0;
    result.iterations = it + 1;
    result.last_change_rad = change;
    if (change < options.tolerance_rad) {
      result.converged = true;
      break;
    }
  }
  result.shifts = shifts;
  ComputeWrappedPhase(frames, shifts, phase_options, out);
  return result;
}

}  // namespace fringe
