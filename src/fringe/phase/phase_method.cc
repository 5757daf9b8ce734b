#include "fringe/phase/phase_method.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/phase/fast_atan2.h"
#include "fringe/phase/phase_internal.h"

#include <algorithm>
#include <array>
#include <cfloat>
#include <cmath>
#include <numbers>
#include <sstream>
#include <utility>

namespace fringe {
namespace {

using phase_internal::AllocateOutputs;
using phase_internal::CheckFrames;
using phase_internal::CheckOptions;
using phase_internal::SaturationLevel;
using phase_internal::WrapAngle;

constexpr double kPi = std::numbers::pi;
constexpr int kMaxClosedFormFrames = 7;
constexpr int kBlock = phase_internal::kBlock;

struct MethodName {
  PhaseMethod method;
  const char* name;
};
constexpr std::array<MethodName, 12> kNames = {{{PhaseMethod::kAuto, "auto"},
                                                {PhaseMethod::kLeastSquares, "least-squares"},
                                                {PhaseMethod::kThreeStep, "3-step"},
                                                {PhaseMethod::kFourStep, "4-step"},
                                                {PhaseMethod::kHariharan5, "hariharan-5"},
                                                {PhaseMethod::kSevenStep, "7-step"},
                                                {PhaseMethod::kCarre, "carre"},
                                                {PhaseMethod::kAia, "aia"},
                                                {PhaseMethod::kRatio3, "ratio-3"},
                                                {PhaseMethod::kTwoPlusOne, "2+1"},
                                                {PhaseMethod::kFtp, "ftp"},
                                                {PhaseMethod::kFtpOrthogonal, "ftp-orthogonal"}}};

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

bool IsClosedForm(PhaseMethod m) {
  return m == PhaseMethod::kThreeStep || m == PhaseMethod::kFourStep ||
         m == PhaseMethod::kHariharan5 || m == PhaseMethod::kSevenStep;
}

// Largest |wrap(s_k − s_0 − step·k)|.
double PatternDeviation(std::span<const double> shifts, double step) {
  double worst = 0.0;
  for (size_t k = 0; k < shifts.size(); ++k) {
    worst = std::max(worst, std::abs(WrapAngle(shifts[k] - shifts[0] - step * k)));
  }
  return worst;
}

void CheckShiftsMatch(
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
          << tolerance << " (s0 + k·" << step * 180.0 / kPi << "°)";
    }
  }
}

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
    switch (frames[0].depth()) {
      case CV_8U:
        WeightedRows<uint8_t, N>(p, frames, y0, y1, out);
        break;
      case CV_16U:
        WeightedRows<uint16_t, N>(p, frames, y0, y1, out);
        break;
      default:
        WeightedRows<float, N>(p, frames, y0, y1, out);
        break;
    }
  });
}

// ---- Fast 3-step intensity ratio ------------------------------------------------------------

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
  constexpr float kTwoPi = static_cast<float>(2.0 * kPi);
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
    phi = phi > kPiF ? phi - kTwoPi : phi;
    phi = phi <= -kPiF ? phi + kTwoPi : phi;
    phi = phi > kPiF ? phi - kTwoPi : phi;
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

// ---- 2+1 ------------------------------------------------------------------------------------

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

std::string ShiftList(std::span<const double> shifts) {
  std::ostringstream s;
  s.precision(4);
  for (size_t k = 0; k < shifts.size(); ++k) {
    s << (k ? ", " : "") << shifts[k] * 180.0 / kPi;
  }
  return s.str();
}

}  // namespace

const char* ToString(PhaseMethod method) {
  for (const MethodName& n : kNames) {
    if (n.method == method) return n.name;
  }
  return "unknown";
}

PhaseMethod ParsePhaseMethod(std::string_view name) {
  for (const MethodName& n : kNames) {
    if (name == n.name) return n.method;
  }
  std::ostringstream list;
  for (size_t i = 0; i < kNames.size(); ++i) list << (i ? ", " : "") << kNames[i].name;
  FRINGE_THROW(InvalidArgumentError)
      << "unknown phase method \"" << name << "\" (expected one of " << list.str() << ")";
}

std::vector<PhaseMethod> AllPhaseMethods() {
  std::vector<PhaseMethod> all;
  for (const MethodName& n : kNames) all.push_back(n.method);
  return all;
}

bool PhaseMethodOptions::IsValid(std::string* why) const {
  std::ostringstream s;
  std::string inner;
  if (!phase.IsValid(&inner)) {
    s << "phase: " << inner;
  } else if (!(closed_form_tolerance_rad >= 0.0 && closed_form_tolerance_rad < 0.5)) {
    s << "closed_form_tolerance_rad = " << closed_form_tolerance_rad << ", expected [0, 0.5)";
  } else if (!aia.IsValid(&inner)) {
    s << "aia: " << inner;
  } else if (!carre.IsValid(&inner)) {
    s << "carre: " << inner;
  } else if (ratio_lut_size < 0 || ratio_lut_size == 1 || ratio_lut_size > (1 << 20)) {
    s << "ratio_lut_size = " << ratio_lut_size << ", expected 0 or 2 .. 2^20";
  } else if (!(std::isfinite(flat_offset_scale) && flat_offset_scale > 0.0)) {
    s << "flat_offset_scale = " << flat_offset_scale << ", expected a finite value > 0";
  } else if (!ftp.IsValid(&inner)) {
    s << "ftp: " << inner;
  } else {
    return true;
  }
  if (why != nullptr) *why = s.str();
  return false;
}

PhaseMethod ChoosePhaseMethod(std::span<const double> shifts,
                              double tolerance_rad,
                              bool saturation_checked) {
  size_t unknown = 0;
  for (size_t k = 0; k < shifts.size(); ++k) {
    if (std::isnan(shifts[k])) {
      ++unknown;
    } else if (!std::isfinite(shifts[k])) {
      FRINGE_THROW(InvalidArgumentError) << "phase method auto: shift " << k << " = " << shifts[k]
                                         << ", expected a finite value or unknown (NaN)";
    }
  }
  if (unknown == shifts.size() && !shifts.empty()) return PhaseMethod::kAia;
  if (unknown > 0) {
    FRINGE_THROW(InvalidArgumentError)
        << "phase method auto: " << unknown << " of " << shifts.size()
        << " shifts unknown; expected all known or all unknown";
  }
  for (PhaseMethod m : {PhaseMethod::kThreeStep,
                        PhaseMethod::kFourStep,
                        PhaseMethod::kHariharan5,
                        PhaseMethod::kSevenStep}) {
    const ClosedForm f = GetClosedForm(m);
    if (static_cast<int>(shifts.size()) != f.frames) continue;
    if (saturation_checked && f.frames > 3) continue;
    if (PatternDeviation(shifts, f.step) <= tolerance_rad) return m;
  }
  return PhaseMethod::kLeastSquares;
}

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
    default:
      RunWeighted<7>(plan, frames, out);
      break;
  }
}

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
    switch (frames[0].depth()) {
      case CV_8U:
        RatioRows<uint8_t>(plan, frames, y0, y1, out);
        break;
      case CV_16U:
        RatioRows<uint16_t>(plan, frames, y0, y1, out);
        break;
      default:
        RatioRows<float>(plan, frames, y0, y1, out);
        break;
    }
  });
}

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
    switch (frames[0].depth()) {
      case CV_8U:
        TwoPlusOneRows<uint8_t>(inv, scale, options, level, frames, y0, y1, out);
        break;
      case CV_16U:
        TwoPlusOneRows<uint16_t>(inv, scale, options, level, frames, y0, y1, out);
        break;
      default:
        TwoPlusOneRows<float>(inv, scale, options, level, frames, y0, y1, out);
        break;
    }
  });
}

void RetrievePhase(std::span<const cv::Mat> frames,
                   std::span<const double> shifts,
                   const PhaseMethodOptions& options,
                   PhaseRetrieval* out) {
  FRINGE_CHECK(out != nullptr) << "RetrievePhase: out is null";
  std::string why;
  if (!options.IsValid(&why)) {
    FRINGE_THROW(InvalidArgumentError) << "RetrievePhase: options: " << why;
  }
  PhaseMethod method = options.method;
  if (method == PhaseMethod::kAuto) {
    if (frames.size() == 1) {
      method = PhaseMethod::kFtp;
    } else {
      const double level =
          frames.empty() ? 0.0 : SaturationLevel(frames[0].type(), options.phase.saturation_level);
      method = ChoosePhaseMethod(shifts, options.closed_form_tolerance_rad, level > 0.0);
    }
  }
  out->method = method;
  out->iterations = 0;
  out->converged = true;
  out->shifts.assign(shifts.begin(), shifts.end());
  std::ostringstream message;
  message << ToString(method);
  switch (method) {
    case PhaseMethod::kAuto:  // resolved above
    case PhaseMethod::kLeastSquares:
      ComputeWrappedPhase(frames, shifts, options.phase, &out->phase);
      break;
    case PhaseMethod::kThreeStep:
    case PhaseMethod::kFourStep:
    case PhaseMethod::kHariharan5:
    case PhaseMethod::kSevenStep:
      ComputeClosedFormPhase(
          frames, shifts, method, options.phase, &out->phase, options.closed_form_tolerance_rad);
      break;
    case PhaseMethod::kCarre: {
      const CarreResult r = ComputeCarrePhase(frames, options.phase, options.carre, &out->phase);
      out->shifts = {0.0, r.step_rad, 2.0 * r.step_rad, 3.0 * r.step_rad};
      message << " step " << r.step_rad * 180.0 / kPi << "° from " << r.step_pixels << " pixels";
      break;
    }
    case PhaseMethod::kAia: {
      // Known shifts (a manifest's nominal values) start the iteration; unknown: 2πk/N.
      std::vector<double> start;
      bool all_known = !shifts.empty();
      for (double s : shifts) all_known = all_known && std::isfinite(s);
      if (all_known) start.assign(shifts.begin(), shifts.end());
      const AiaResult r = ComputeAiaPhase(frames, start, options.phase, options.aia, &out->phase);
      out->shifts = r.shifts;
      out->iterations = r.iterations;
      out->converged = r.converged;
      message << " " << r.iterations << " iterations" << (r.converged ? "" : " (not converged)");
      break;
    }
    case PhaseMethod::kRatio3:
      ComputeRatioPhase(frames,
                        shifts,
                        options.phase,
                        options.ratio_lut_size,
                        &out->phase,
                        options.closed_form_tolerance_rad);
      break;
    case PhaseMethod::kTwoPlusOne:
      ComputeTwoPlusOnePhase(frames, shifts, options.phase, options.flat_offset_scale, &out->phase);
      break;
    case PhaseMethod::kFtp: {
      CheckFrames("ftp", frames, 1);
      const FtpResult r = ComputeFtpPhase(frames[0], options.phase, options.ftp, &out->phase);
      out->shifts.clear();
      message << " carrier (" << r.carrier_cycles.x << ", " << r.carrier_cycles.y << ") cycles";
      break;
    }
    case PhaseMethod::kFtpOrthogonal: {
      CheckFrames("ftp-orthogonal", frames, 2);
      const FtpResult r =
          ComputeOrthogonalFtpPhase(frames[0], frames[1], options.phase, options.ftp, &out->phase);
      out->shifts.clear();
      message << " carrier (" << r.carrier_cycles.x << ", " << r.carrier_cycles.y << ") cycles";
      break;
    }
  }
  if (!out->shifts.empty()) message << "; shifts [" << ShiftList(out->shifts) << "]°";
  out->message = message.str();
}

PhaseRetrieval RetrievePhase(std::span<const cv::Mat> frames,
                             std::span<const double> shifts,
                             const PhaseMethodOptions& options) {
  PhaseRetrieval out;
  RetrievePhase(frames, shifts, options, &out);
  return out;
}

}  // namespace fringe
