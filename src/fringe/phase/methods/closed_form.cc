// The closed-form N-step methods: 3-step, 4-step, Schwider–Hariharan 5-frame, 6-step and the
// 7-frame error-compensating window. Each is a set of weights (B cos φ, B sin φ, A as sums of
// the frames) evaluated in one vectorised pass per row block.
#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/phase/methods/methods_internal.h"
#include "fringe/phase/phase_internal.h"
#include "fringe/phase/phase_method.h"

#include <algorithm>
#include <array>
#include <cfloat>
#include <cmath>
#include <numbers>
#include <string>
#include <utility>

namespace fringe {
namespace {

using phase_internal::AllocateOutputs;
using phase_internal::CheckFrames;
using phase_internal::CheckOptions;
using phase_internal::CheckShiftsMatch;
using phase_internal::SaturationLevel;

constexpr double kPi = std::numbers::pi;
constexpr int kMaxClosedFormFrames = 7;
constexpr int kBlock = phase_internal::kBlock;

// A closed form: B cos φc = Σ ca_k I_k, B sin φc = Σ cb_k I_k, A = Σ cc_k I_k for frames at
// s0 + step·k, where φc = Φ + s0 + reference_offset (the phase of the reference frame).
struct ClosedForm {
  int frames = 0;
  double step = 0.0;
  double reference_offset = 0.0;
  std::array<double, kMaxClosedFormFrames> ca{}, cb{}, cc{};
};

ClosedForm GetClosedForm(PhaseMethod method) {
  ClosedForm f;
  const double r3 = std::sqrt(3.0);
  switch (method) {
    case PhaseMethod::kThreeStep:  // I_k = A + B cos(φ + 2πk/3)
      f.frames = 3;
      f.step = 2.0 * kPi / 3.0;
      f.ca = {2.0 / 3.0, -1.0 / 3.0, -1.0 / 3.0};
      f.cb = {0.0, -1.0 / r3, 1.0 / r3};
      f.cc = {1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0};
      break;
    case PhaseMethod::kFourStep:  // tan φ = (I3 − I1)/(I0 − I2)
      f.frames = 4;
      f.step = kPi / 2.0;
      f.ca = {0.5, 0.0, -0.5, 0.0};
      f.cb = {0.0, -0.5, 0.0, 0.5};
      f.cc = {0.25, 0.25, 0.25, 0.25};
      break;
    case PhaseMethod::kHariharan5:  // tan φc = 2(I1 − I3)/(2I2 − I0 − I4), φc at frame 2
      f.frames = 5;
      f.step = kPi / 2.0;
      f.reference_offset = kPi;
      f.ca = {-0.25, 0.0, 0.5, 0.0, -0.25};
      f.cb = {0.0, 0.5, 0.0, -0.5, 0.0};
      f.cc = {0.125, 0.25, 0.25, 0.25, 0.125};
      break;
    case PhaseMethod::kSixStep:  // I_k = A + B cos(φ + k·60°): the N-step sums, N = 6
      f.frames = 6;
      f.step = kPi / 3.0;
      for (int k = 0; k < 6; ++k) {
        f.ca[k] = std::cos(k * kPi / 3.0) / 3.0;
        f.cb[k] = -std::sin(k * kPi / 3.0) / 3.0;
        f.cc[k] = 1.0 / 6.0;
      }
      break;
    case PhaseMethod::kSevenStep:  // tan φc = (−I0 + 7I2 − 7I4 + I6)/(−4I1 + 8I3 − 4I5)
      f.frames = 7;
      f.step = kPi / 2.0;
      f.reference_offset = 1.5 * kPi;
      f.ca = {0.0, -0.25, 0.0, 0.5, 0.0, -0.25, 0.0};
      f.cb = {-1.0 / 16, 0.0, 7.0 / 16, 0.0, -7.0 / 16, 0.0, 1.0 / 16};
      f.cc = {0.125, 0.125, 0.125, 0.25, 0.125, 0.125, 0.125};
      break;
    default:
      break;
  }
  return f;
}

bool IsClosedForm(PhaseMethod m) { return GetClosedForm(m).frames > 0; }

// Weights of one closed form in float, rotated to the phase of a shift-0 frame, plus what the
// row kernel needs.
struct WeightPlan {
  std::array<float, kMaxClosedFormFrames> wa{}, wb{}, wc{};
  float min_modulation = 0.0f;
  double saturation_level = 0.0;  // 0: off
  bool output_modulation = true, output_offset = true, output_samples = true;
};

WeightPlan MakeWeightPlan(const ClosedForm& f, double s0, const PhaseShiftOptions& options) {
  WeightPlan p;
  const double reference = s0 + f.reference_offset;
  const double c = std::cos(reference), s = std::sin(reference);
  // cos Φ = cos φc cos ref + sin φc sin ref, sin Φ = sin φc cos ref − cos φc sin ref.
  for (int k = 0; k < f.frames; ++k) {
    p.wa[k] = static_cast<float>(f.ca[k] * c + f.cb[k] * s);
    p.wb[k] = static_cast<float>(f.cb[k] * c - f.ca[k] * s);
    p.wc[k] = static_cast<float>(f.cc[k]);
  }
  p.min_modulation = options.min_modulation;
  p.output_modulation = options.output_modulation;
  p.output_offset = options.output_offset;
  p.output_samples = options.output_samples;
  return p;
}

// The fixed-N weighted sums over one block of a row: a = Σ wa_k I_k (B cos Φ), b = Σ wb_k
// I_k (B sin Φ), c = Σ wc_k I_k (A), top = max_k I_k. All N frames in one pass (fold
// expressions: straight-line code per pixel that GCC vectorises), so the float buffers are
// written once per block; out of line, as inlined into the row loop GCC keeps it scalar.
template <typename T, int N, size_t... K>
[[gnu::noinline]] void AccumulateWeighted(const WeightPlan& p,
                                          const T* const* src,
                                          int x0,
                                          int len,
                                          float* __restrict a,
                                          float* __restrict b,
                                          float* __restrict c,
                                          float* __restrict top,
                                          std::index_sequence<K...>) {
  const T* __restrict s[N] = {(src[K] + x0)...};
  const float wa[N] = {p.wa[K]...}, wb[N] = {p.wb[K]...}, wc[N] = {p.wc[K]...};
  for (int i = 0; i < len; ++i) {
    const float v[N] = {static_cast<float>(s[K][i])...};
    a[i] = (... + (wa[K] * v[K]));
    b[i] = (... + (wb[K] * v[K]));
    c[i] = (... + (wc[K] * v[K]));
    float m = v[0];
    ((m = std::max(m, v[K])), ...);
    top[i] = m;
  }
}

template <typename T, int N>
void WeightedRows(
    const WeightPlan& p, std::span<const cv::Mat> frames, int y0, int y1, WrappedPhase* out) {
  const int cols = frames[0].cols;
  const bool check = p.saturation_level > 0.0;
  const float level = check ? static_cast<float>(p.saturation_level) : FLT_MAX;
  alignas(64) float a[kBlock], b[kBlock], c[kBlock], top[kBlock], spare[kBlock];
  std::array<const T*, N> src;
  for (int y = y0; y < y1; ++y) {
    for (int k = 0; k < N; ++k) src[k] = frames[k].ptr<T>(y);
    float* phase = out->phase.ptr<float>(y);
    float* modulation = p.output_modulation ? out->modulation.ptr<float>(y) : nullptr;
    float* offset = p.output_offset ? out->offset.ptr<float>(y) : nullptr;
    uint8_t* valid = out->valid.ptr<uint8_t>(y);
    for (int x0 = 0; x0 < cols; x0 += kBlock) {
      const int len = std::min(kBlock, cols - x0);
      AccumulateWeighted<T, N>(p, src.data(), x0, len, a, b, c, top, std::make_index_sequence<N>{});
      phase_internal::FinishBlock(len,
                                  a,
                                  b,
                                  top,
                                  p.min_modulation,
                                  level,
                                  phase + x0,
                                  modulation ? modulation + x0 : spare,
                                  valid + x0);
      if (offset != nullptr) std::copy_n(c, len, offset + x0);
    }
    if (p.output_samples) std::fill_n(out->samples.ptr<uint8_t>(y), cols, static_cast<uint8_t>(N));
  }
}

template <int N>
void RunWeighted(const WeightPlan& p, std::span<const cv::Mat> frames, WrappedPhase* out) {
  ParallelForRows(frames[0].rows, [&](int y0, int y1) {
    phase_internal::DispatchDepth(frames[0].depth(), [&](auto pixel) {
      WeightedRows<decltype(pixel), N>(p, frames, y0, y1, out);
    });
  });
}

void RetrieveClosedForm(std::span<const cv::Mat> frames,
                        std::span<const double> shifts,
                        const PhaseMethodOptions& options,
                        PhaseRetrieval* out) {
  ComputeClosedFormPhase(
      frames, shifts, out->method, options.phase, &out->phase, options.closed_form_tolerance_rad);
}

constexpr const char* kClosedFormOptions = "closed_form_tolerance_rad";

}  // namespace

namespace phase_internal {

extern const PhaseMethodInfo kThreeStepMethod = {
    .method = PhaseMethod::kThreeStep,
    .name = "3-step",
    .summary = "3 frames s0 + k·120°, closed form",
    .min_frames = 3,
    .max_frames = 3,
    .step_rad = 2.0 * kPi / 3.0,
    .auto_candidate = true,
    .corrects_response = true,
    .options = kClosedFormOptions,
    .retrieve = RetrieveClosedForm,
};

extern const PhaseMethodInfo kFourStepMethod = {
    .method = PhaseMethod::kFourStep,
    .name = "4-step",
    .summary = "4 frames s0 + k·90°, closed form",
    .min_frames = 4,
    .max_frames = 4,
    .step_rad = kPi / 2.0,
    .auto_candidate = true,
    .corrects_response = true,
    .options = kClosedFormOptions,
    .retrieve = RetrieveClosedForm,
};

extern const PhaseMethodInfo kHariharan5Method = {
    .method = PhaseMethod::kHariharan5,
    .name = "hariharan-5",
    .summary = "5 frames s0 + k·90°, Schwider–Hariharan (detuning error ~Δ²/4)",
    .min_frames = 5,
    .max_frames = 5,
    .step_rad = kPi / 2.0,
    .auto_candidate = true,
    .corrects_response = true,
    .options = kClosedFormOptions,
    .retrieve = RetrieveClosedForm,
};

extern const PhaseMethodInfo kSixStepMethod = {
    .method = PhaseMethod::kSixStep,
    .name = "6-step",
    .summary = "6 frames s0 + k·60°, closed form (harmonics up to the 4th cancel)",
    .min_frames = 6,
    .max_frames = 6,
    .step_rad = kPi / 3.0,
    .auto_candidate = true,
    .corrects_response = true,
    .options = kClosedFormOptions,
    .retrieve = RetrieveClosedForm,
};

extern const PhaseMethodInfo kSevenStepMethod = {
    .method = PhaseMethod::kSevenStep,
    .name = "7-step",
    .summary = "7 frames s0 + k·90°, error-compensating window",
    .min_frames = 7,
    .max_frames = 7,
    .step_rad = kPi / 2.0,
    .auto_candidate = true,
    .corrects_response = true,
    .options = kClosedFormOptions,
    .retrieve = RetrieveClosedForm,
};

}  // namespace phase_internal

void ComputeClosedFormPhase(std::span<const cv::Mat> frames,
                            std::span<const double> shifts,
                            PhaseMethod method,
                            const PhaseShiftOptions& options,
                            WrappedPhase* out,
                            double tolerance_rad) {
  const std::string who = std::string(ToString(method));
  if (!IsClosedForm(method)) {
    FRINGE_THROW(InvalidArgumentError)
        << "ComputeClosedFormPhase: " << who << " is not a closed-form N-step method";
  }
  FRINGE_CHECK(out != nullptr) << who << ": out is null";
  CheckOptions(who, options);
  const ClosedForm f = GetClosedForm(method);
  CheckFrames(who, frames, f.frames);
  CheckShiftsMatch(who.c_str(), shifts, f.frames, f.step, tolerance_rad);
  WeightPlan plan = MakeWeightPlan(f, shifts[0], options);
  plan.saturation_level = SaturationLevel(frames[0].type(), options.saturation_level);
  AllocateOutputs(frames[0].size(), options, out);
  switch (f.frames) {
    case 3:
      RunWeighted<3>(plan, frames, out);
      break;
    case 4:
      RunWeighted<4>(plan, frames, out);
      break;
    case 5:
      RunWeighted<5>(plan, frames, out);
      break;
    case 6:
      RunWeighted<6>(plan, frames, out);
      break;
    default:
      RunWeighted<7>(plan, frames, out);
      break;
  }
}

}  // namespace fringe
