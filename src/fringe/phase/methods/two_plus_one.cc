// The 2+1 method: two fringe frames at known shifts and a flat frame that gives the offset A.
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
using phase_internal::SaturationLevel;

constexpr double kPi = std::numbers::pi;
constexpr int kBlock = phase_internal::kBlock;

// One block of 2+1: a = B cos Φ, b = B sin Φ, top and the offset A; out of line to vectorise.
template <typename T>
[[gnu::noinline]] void TwoPlusOneBlock(const std::array<float, 4>& inv,
                                       float flat_scale,
                                       const T* __restrict f0,
                                       const T* __restrict f1,
                                       const T* __restrict f2,
                                       int len,
                                       float* __restrict a,
                                       float* __restrict b,
                                       float* __restrict top,
                                       float* __restrict offset) {
  const float m0 = inv[0], m1 = inv[1], m2 = inv[2], m3 = inv[3];
  for (int i = 0; i < len; ++i) {
    const float v0 = static_cast<float>(f0[i]), v1 = static_cast<float>(f1[i]);
    const float v2 = static_cast<float>(f2[i]);
    const float offset_value = flat_scale * v2;
    const float d0 = v0 - offset_value, d1 = v1 - offset_value;
    a[i] = m0 * d0 + m1 * d1;
    b[i] = m2 * d0 + m3 * d1;
    top[i] = std::max(v0, std::max(v1, v2));
    offset[i] = offset_value;
  }
}

template <typename T>
void TwoPlusOneRows(const std::array<float, 4>& inv,
                    float flat_scale,
                    const PhaseShiftOptions& o,
                    double saturation_level,
                    std::span<const cv::Mat> frames,
                    int y0,
                    int y1,
                    WrappedPhase* out) {
  const int cols = frames[0].cols;
  const float level = saturation_level > 0.0 ? static_cast<float>(saturation_level) : FLT_MAX;
  alignas(64) float a[kBlock], b[kBlock], top[kBlock], spare_m[kBlock], spare_o[kBlock];
  for (int y = y0; y < y1; ++y) {
    const T* f0 = frames[0].ptr<T>(y);
    const T* f1 = frames[1].ptr<T>(y);
    const T* f2 = frames[2].ptr<T>(y);
    float* phase = out->phase.ptr<float>(y);
    uint8_t* valid = out->valid.ptr<uint8_t>(y);
    float* modulation = o.output_modulation ? out->modulation.ptr<float>(y) : nullptr;
    float* offset = o.output_offset ? out->offset.ptr<float>(y) : nullptr;
    for (int x0 = 0; x0 < cols; x0 += kBlock) {
      const int len = std::min(kBlock, cols - x0);
      TwoPlusOneBlock<T>(inv,
                         flat_scale,
                         f0 + x0,
                         f1 + x0,
                         f2 + x0,
                         len,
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
    if (o.output_samples) std::fill_n(out->samples.ptr<uint8_t>(y), cols, uint8_t{3});
  }
}

void RetrieveTwoPlusOne(std::span<const cv::Mat> frames,
                        std::span<const double> shifts,
                        const PhaseMethodOptions& options,
                        PhaseRetrieval* out) {
  ComputeTwoPlusOnePhase(frames, shifts, options.phase, options.flat_offset_scale, &out->phase);
}

}  // namespace

namespace phase_internal {

extern const PhaseMethodInfo kTwoPlusOneMethod = {
    .method = PhaseMethod::kTwoPlusOne,
    .name = "2+1",
    .summary = "2 frames at any two known shifts (not equal mod 180°) + a flat frame",
    .min_frames = 2,
    .max_frames = 2,
    .extra = PhaseExtraImage::kMeanFlat,
    .options = "flat_offset_scale",
    .retrieve = RetrieveTwoPlusOne,
};

}  // namespace phase_internal

void ComputeTwoPlusOnePhase(std::span<const cv::Mat> frames,
                            std::span<const double> shifts,
                            const PhaseShiftOptions& options,
                            double flat_offset_scale,
                            WrappedPhase* out) {
  const std::string who = "2+1";
  FRINGE_CHECK(out != nullptr) << who << ": out is null";
  CheckOptions(who, options);
  CheckFrames(who, frames, 3);
  if (shifts.size() < 2) {
    FRINGE_THROW(InvalidArgumentError)
        << who << ": " << shifts.size() << " shifts, expected those of frames 0 and 1";
  }
  for (int k = 0; k < 2; ++k) {
    if (!std::isfinite(shifts[k])) {
      FRINGE_THROW(InvalidArgumentError) << who << ": shift " << k << " = " << shifts[k]
                                         << ", expected a known finite value (radians)";
    }
  }
  if (!(std::isfinite(flat_offset_scale) && flat_offset_scale > 0.0)) {
    FRINGE_THROW(InvalidArgumentError)
        << who << ": flat_offset_scale = " << flat_offset_scale << ", expected a finite value > 0";
  }
  // (I_k − A) = a cos s_k − b sin s_k, k = 0, 1: [a, b] = M⁻¹ [d0, d1].
  const double c0 = std::cos(shifts[0]), s0 = std::sin(shifts[0]);
  const double c1 = std::cos(shifts[1]), s1 = std::sin(shifts[1]);
  const double det = -c0 * s1 + s0 * c1;  // sin(s0 − s1)
  if (std::abs(det) < 0.05) {
    FRINGE_THROW(InvalidArgumentError)
        << who << ": shifts " << shifts[0] << " and " << shifts[1]
        << " rad are (nearly) equal mod π; expected them about 90° apart";
  }
  const std::array<float, 4> inv = {static_cast<float>(-s1 / det),
                                    static_cast<float>(s0 / det),
                                    static_cast<float>(-c1 / det),
                                    static_cast<float>(c0 / det)};
  const double level = SaturationLevel(frames[0].type(), options.saturation_level);
  AllocateOutputs(frames[0].size(), options, out);
  const float scale = static_cast<float>(flat_offset_scale);
  ParallelForRows(frames[0].rows, [&](int y0, int y1) {
    phase_internal::DispatchDepth(frames[0].depth(), [&](auto pixel) {
      TwoPlusOneRows<decltype(pixel)>(inv, scale, options, level, frames, y0, y1, out);
    });
  });
}

}  // namespace fringe
