// The fast 3-step intensity-ratio method (Huang & Zhang 2006): no arctangent, a sector from
// the frames' order and the intensity ratio through an error-compensation table.
#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/phase/methods/methods_internal.h"
#include "fringe/phase/phase_internal.h"
#include "fringe/phase/phase_method.h"

#include <algorithm>
#include <array>
#include <cfloat>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

namespace fringe {
namespace {

using phase_internal::AllocateOutputs;
using phase_internal::CheckFrames;
using phase_internal::CheckOptions;
using phase_internal::CheckShiftsMatch;
using phase_internal::SaturationLevel;

constexpr double kPi = std::numbers::pi;
constexpr int kBlock = phase_internal::kBlock;

struct RatioPlan {
  // Per ordering code (I0>I1) | (I1>I2)<<1 | (I2>I0)<<2: sector start (rad, for Φ + s0) and
  // direction (+1: phase grows with r, −1: falls).
  std::array<float, 8> start{}, direction{};
  std::vector<float> error;  // e(r) at r = i/(size−1); empty: none
  float s0 = 0.0f;
  float min_modulation = 0.0f;
  double saturation_level = 0.0;
  bool output_modulation = true, output_offset = true, output_samples = true;
};

int OrderCode(double i0, double i1, double i2) {
  return (i0 > i1 ? 1 : 0) | (i1 > i2 ? 2 : 0) | (i2 > i0 ? 4 : 0);
}

double Ratio(double i0, double i1, double i2) {
  const double hi = std::max({i0, i1, i2}), lo = std::min({i0, i1, i2});
  return (i0 + i1 + i2 - hi - lo - lo) / (hi - lo);
}

RatioPlan MakeRatioPlan(double s0, int lut_size, const PhaseShiftOptions& options) {
  RatioPlan p;
  // The six sectors of π/3 between the phases where two frames are equal, found by sampling
  // (so the table follows from the frame model rather than from a hand-written case list).
  for (int j = 0; j < 6; ++j) {
    const double mid = (j + 0.5) * kPi / 3.0;
    auto frames_at = [](double phi, double* v) {
      for (int k = 0; k < 3; ++k) v[k] = std::cos(phi + 2.0 * kPi * k / 3.0);
    };
    double v[3], lo[3], hi[3];
    frames_at(mid, v);
    frames_at(mid - 0.1, lo);
    frames_at(mid + 0.1, hi);
    const int code = OrderCode(v[0], v[1], v[2]);
    p.start[code] = static_cast<float>(j * kPi / 3.0);
    p.direction[code] = Ratio(hi[0], hi[1], hi[2]) > Ratio(lo[0], lo[1], lo[2]) ? 1.0f : -1.0f;
  }
  // Within a rising sector r = (1 + √3 tan(θ − π/6))/2 exactly, so θ(r) = π/6 +
  // atan((2r − 1)/√3); e(r) = θ(r) − π/3·r is what the linear ratio misses.
  p.error.assign(2, 0.0f);  // none: e = 0 (the kernel always interpolates)
  if (lut_size >= 2) {
    p.error.resize(lut_size);
    for (int i = 0; i < lut_size; ++i) {
      const double r = static_cast<double>(i) / (lut_size - 1);
      p.error[i] = static_cast<float>(kPi / 6.0 + std::atan((2.0 * r - 1.0) / std::sqrt(3.0)) -
                                      kPi / 3.0 * r);
    }
  }
  p.s0 = static_cast<float>(s0);
  p.min_modulation = options.min_modulation;
  p.output_modulation = options.output_modulation;
  p.output_offset = options.output_offset;
  p.output_samples = options.output_samples;
  return p;
}

// One block of the ratio method: branch-free per pixel (table reads become gathers), out of
// line so that it vectorises; writes phase, modulation, offset and valid of the block.
template <typename T>
[[gnu::noinline]] void RatioBlock(const RatioPlan& p,
                                  const T* __restrict s0,
                                  const T* __restrict s1,
                                  const T* __restrict s2,
                                  int len,
                                  float level,
                                  float* __restrict phase,
                                  float* __restrict modulation,
                                  float* __restrict offset,
                                  uint8_t* __restrict valid) {
  constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
  constexpr float kThird = static_cast<float>(kPi / 3.0);
  constexpr float kPiF = static_cast<float>(kPi);
  const float inv_sqrt3 = static_cast<float>(1.0 / std::sqrt(3.0));
  const int lut_last = static_cast<int>(p.error.size()) - 1;
  const float lut_scale = static_cast<float>(lut_last);
  const float* __restrict error = p.error.data();
  const float* __restrict start = p.start.data();
  const float* __restrict direction = p.direction.data();
  const float reference = p.s0;
  for (int i = 0; i < len; ++i) {
    const float i0 = static_cast<float>(s0[i]), i1 = static_cast<float>(s1[i]),
                i2 = static_cast<float>(s2[i]);
    const float hi = std::max(i0, std::max(i1, i2));
    const float lo = std::min(i0, std::min(i1, i2));
    const float range = hi - lo;
    const float r = (i0 + i1 + i2 - hi - lo - lo) / (range > 0.0f ? range : 1.0f);
    const float t = r * lut_scale;
    const int j = std::min(static_cast<int>(t), lut_last - 1);
    const float f = t - static_cast<float>(j);
    const float theta = kThird * r + error[j] + f * (error[j + 1] - error[j]);
    const int code = (i0 > i1 ? 1 : 0) | (i1 > i2 ? 2 : 0) | (i2 > i0 ? 4 : 0);
    const float dir = direction[code];
    float phi = start[code] + (dir > 0.0f ? theta : kThird - theta) - reference;
    phi = phi > kPiF ? phi - kTwoPiF : phi;
    phi = phi <= -kPiF ? phi + kTwoPiF : phi;
    phi = phi > kPiF ? phi - kTwoPiF : phi;
    // B from the same three samples (no arctangent): B² = ((2I0−I1−I2)/3)² + ((I2−I1)/√3)².
    const float a = (2.0f * i0 - i1 - i2) * (1.0f / 3.0f);
    const float b = (i2 - i1) * inv_sqrt3;
    const float modulus = std::sqrt(a * a + b * b);
    const bool ok = (modulus > p.min_modulation) & (modulus <= FLT_MAX) & (hi < level);
    phase[i] = ok ? phi : kNan;
    valid[i] = ok;
    modulation[i] = modulus;
    offset[i] = (i0 + i1 + i2) * (1.0f / 3.0f);
  }
}

template <typename T>
void RatioRows(
    const RatioPlan& p, std::span<const cv::Mat> frames, int y0, int y1, WrappedPhase* out) {
  const int cols = frames[0].cols;
  const float level = p.saturation_level > 0.0 ? static_cast<float>(p.saturation_level) : FLT_MAX;
  alignas(64) float spare_m[kBlock], spare_o[kBlock];
  for (int y = y0; y < y1; ++y) {
    const T* f0 = frames[0].ptr<T>(y);
    const T* f1 = frames[1].ptr<T>(y);
    const T* f2 = frames[2].ptr<T>(y);
    float* phase = out->phase.ptr<float>(y);
    uint8_t* valid = out->valid.ptr<uint8_t>(y);
    float* modulation = p.output_modulation ? out->modulation.ptr<float>(y) : nullptr;
    float* offset = p.output_offset ? out->offset.ptr<float>(y) : nullptr;
    for (int x0 = 0; x0 < cols; x0 += kBlock) {
      const int len = std::min(kBlock, cols - x0);
      RatioBlock<T>(p,
                    f0 + x0,
                    f1 + x0,
                    f2 + x0,
                    len,
                    level,
                    phase + x0,
                    modulation ? modulation + x0 : spare_m,
                    offset ? offset + x0 : spare_o,
                    valid + x0);
    }
    if (p.output_samples) std::fill_n(out->samples.ptr<uint8_t>(y), cols, uint8_t{3});
  }
}

void RetrieveRatio(std::span<const cv::Mat> frames,
                   std::span<const double> shifts,
                   const PhaseMethodOptions& options,
                   PhaseRetrieval* out) {
  ComputeRatioPhase(frames,
                    shifts,
                    options.phase,
                    options.ratio_lut_size,
                    &out->phase,
                    options.closed_form_tolerance_rad);
}

}  // namespace

namespace phase_internal {

extern const PhaseMethodInfo kRatio3Method = {
    .method = PhaseMethod::kRatio3,
    .name = "ratio-3",
    .summary = "3 frames s0 + k·120°, intensity ratio + table, no arctangent",
    .min_frames = 3,
    .max_frames = 3,
    .step_rad = 2.0 * kPi / 3.0,
    .corrects_response = true,
    .options = "ratio_lut_size, closed_form_tolerance_rad",
    .retrieve = RetrieveRatio,
};

}  // namespace phase_internal

void ComputeRatioPhase(std::span<const cv::Mat> frames,
                       std::span<const double> shifts,
                       const PhaseShiftOptions& options,
                       int lut_size,
                       WrappedPhase* out,
                       double tolerance_rad) {
  const std::string who = "ratio-3";
  FRINGE_CHECK(out != nullptr) << who << ": out is null";
  CheckOptions(who, options);
  if (lut_size < 0 || lut_size == 1 || lut_size > (1 << 20)) {
    FRINGE_THROW(InvalidArgumentError)
        << who << ": lut_size = " << lut_size << ", expected 0 or 2 .. 2^20";
  }
  CheckFrames(who, frames, 3);
  CheckShiftsMatch(who.c_str(), shifts, 3, 2.0 * kPi / 3.0, tolerance_rad);
  RatioPlan plan = MakeRatioPlan(shifts[0], lut_size, options);
  plan.saturation_level = SaturationLevel(frames[0].type(), options.saturation_level);
  AllocateOutputs(frames[0].size(), options, out);
  ParallelForRows(frames[0].rows, [&](int y0, int y1) {
    phase_internal::DispatchDepth(frames[0].depth(), [&](auto pixel) {
      RatioRows<decltype(pixel)>(plan, frames, y0, y1, out);
    });
  });
}

}  // namespace fringe
