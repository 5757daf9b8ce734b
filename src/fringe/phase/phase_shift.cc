#include "fringe/phase/phase_shift.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/phase/fast_atan2.h"

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cfloat>
#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <sstream>
#include <type_traits>

namespace fringe {
namespace {

constexpr int kMaxFrames = 255;  // `samples` is uint8
constexpr int kChunk = 256;      // pixels per inner block; its buffers stay in L1

std::string TypeName(int type) { return cv::typeToString(type); }

// Conditioning of a symmetric positive semi-definite 3×3 normal matrix N = XᵀX from its
// determinant, trace and cofactor trace tr(C) (N⁻¹ = C/det): the reciprocal Frobenius
// condition number of X is rcond_F = 1/sqrt(tr(N)·tr(N⁻¹)) = sqrt(det/(tr(N)·tr(C))).
// Accepts when rcond_F >= r, i.e. det >= r²·tr(N)·tr(C), and also requires
// tr(C) >= r²/9·tr(N)², which every N passing the first test satisfies exactly (rcond_F² <=
// λ_min/λ_max, and tr(C)/tr(N)² >= λ_mid/(9λ_max)) but which rejects the (numerically)
// rank-1 matrices whose rounding noise could make the first ratio look fine. No division,
// no branch: usable in vectorised loops.
inline bool WellConditioned(double det,
                            double trace,
                            double cofactor_trace,
                            double min_rcond_squared) {
  return (det > 0.0) & (9.0 * cofactor_trace >= min_rcond_squared * trace * trace) &
         (det >= min_rcond_squared * trace * cofactor_trace);
}

// Pseudo-inverse M = (XᵀX)⁻¹Xᵀ (3×n, rows A, a, b) of the design matrix X with rows
// [1, cos s_k, −sin s_k], into `m`, when X passes WellConditioned (returns false and leaves
// `m` untouched otherwise). `rcond` gets rcond_F (0 when rank-deficient).
bool PseudoInverse(std::span<const double> cos_s,
                   std::span<const double> sin_s,
                   double min_rcond,
                   float* m,
                   double* rcond) {
  const int n = static_cast<int>(cos_s.size());
  double a01 = 0.0, a02 = 0.0, a11 = 0.0, a12 = 0.0, a22 = 0.0;
  const double a00 = n;
  for (int k = 0; k < n; ++k) {
    a01 += cos_s[k];
    a02 -= sin_s[k];
    a11 += cos_s[k] * cos_s[k];
    a12 -= cos_s[k] * sin_s[k];
    a22 += sin_s[k] * sin_s[k];
  }
  const Eigen::Matrix3d cofactors{
      {a11 * a22 - a12 * a12, a02 * a12 - a01 * a22, a01 * a12 - a02 * a11},
      {a02 * a12 - a01 * a22, a00 * a22 - a02 * a02, a01 * a02 - a00 * a12},
      {a01 * a12 - a02 * a11, a01 * a02 - a00 * a12, a00 * a11 - a01 * a01}};
  const double det = a00 * cofactors(0, 0) + a01 * cofactors(0, 1) + a02 * cofactors(0, 2);
  const double trace = a00 + a11 + a22;
  const double cofactor_trace = cofactors.trace();
  const bool full_rank = 9.0 * cofactor_trace >= min_rcond * min_rcond * trace * trace;
  *rcond = full_rank && det > 0.0 ? std::sqrt(det / (trace * cofactor_trace)) : 0.0;
  if (!WellConditioned(det, trace, cofactor_trace, min_rcond * min_rcond)) return false;
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector3d column = cofactors * Eigen::Vector3d(1.0, cos_s[k], -sin_s[k]) / det;
    for (int r = 0; r < 3; ++r) m[r * n + k] = static_cast<float>(column(r));
  }
  return true;
}

// Everything the row kernel needs, fixed for one call.
struct Plan {
  int n = 0;
  int rows = 0;
  int cols = 0;
  std::vector<float> m;  // 3×n pseudo-inverse, rows A, a, b
  // Design-matrix entries per sample for the re-solve: c = cos s, d = −sin s and products.
  std::vector<double> c, d, cc, cd, dd;
  float min_modulation = 0.0f;
  int min_samples = 3;
  double min_rcond_squared = 0.0;
  bool check_saturation = false;
  double saturation_level = 0.0;  // in input units; used when check_saturation
  bool output_modulation = true;
  bool output_offset = true;
  bool output_samples = true;
};

// The block kernels below are kept out of line: inlined into the row loop GCC 12 falls back
// to scalar code for them (it tries the enclosing loops), out of line they vectorise.

// acc_r[i] = Σ_k m[r][k]·I_k[x0 + i] (acc0 = the offset row); saturated[i] = #{k : I_k >=
// level} (kCheck only).
template <typename T, bool kCheck>
[[gnu::noinline]] void Accumulate(const Plan& plan,
                                  const T* const* src,
                                  int x0,
                                  int len,
                                  T level,
                                  float* __restrict acc0,
                                  float* __restrict acc1,
                                  float* __restrict acc2,
                                  float* __restrict saturated) {
  const int n = plan.n;
  const float* m0 = plan.m.data();
  const float* m1 = m0 + n;
  const float* m2 = m1 + n;
  {
    const T* __restrict s = src[0] + x0;
    const float c0 = m0[0], c1 = m1[0], c2 = m2[0];
    for (int i = 0; i < len; ++i) {
      const float v = static_cast<float>(s[i]);
      acc0[i] = c0 * v;
      acc1[i] = c1 * v;
      acc2[i] = c2 * v;
      if constexpr (kCheck) saturated[i] = s[i] >= level ? 1.0f : 0.0f;
    }
  }
  int k = 1;
  for (; k + 1 < n; k += 2) {  // two frames per pass: half the accumulator traffic
    const T* __restrict s = src[k] + x0;
    const T* __restrict t = src[k + 1] + x0;
    const float c0 = m0[k], c1 = m1[k], c2 = m2[k];
    const float d0 = m0[k + 1], d1 = m1[k + 1], d2 = m2[k + 1];
    for (int i = 0; i < len; ++i) {
      const float v = static_cast<float>(s[i]);
      const float w = static_cast<float>(t[i]);
      acc0[i] += c0 * v + d0 * w;
      acc1[i] += c1 * v + d1 * w;
      acc2[i] += c2 * v + d2 * w;
      if constexpr (kCheck) {
        saturated[i] += (s[i] >= level ? 1.0f : 0.0f) + (t[i] >= level ? 1.0f : 0.0f);
      }
    }
  }
  if (k < n) {
    const T* __restrict s = src[k] + x0;
    const float c0 = m0[k], c1 = m1[k], c2 = m2[k];
    for (int i = 0; i < len; ++i) {
      const float v = static_cast<float>(s[i]);
      acc0[i] += c0 * v;
      acc1[i] += c1 * v;
      acc2[i] += c2 * v;
      if constexpr (kCheck) saturated[i] += s[i] >= level ? 1.0f : 0.0f;
    }
  }
}

// Outputs of one block from its accumulators (all samples used); the offset A was
// accumulated in place.
[[gnu::noinline]] void Finish(const Plan& plan,
                              int len,
                              const float* __restrict acc1,
                              const float* __restrict acc2,
                              float* __restrict phase,
                              float* __restrict modulation,
                              uint8_t* __restrict valid,
                              uint8_t* __restrict samples) {
  constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
  const float min_modulation = plan.min_modulation;
  for (int i = 0; i < len; ++i) {
    const float a = acc1[i];
    const float b = acc2[i];
    const float modulus = std::sqrt(a * a + b * b);
    const float phi = FastAtan2(b, a);  // computed for every pixel: no branch in the loop
    const bool ok = (modulus > min_modulation) & (modulus <= FLT_MAX);
    phase[i] = ok ? phi : kNan;
    modulation[i] = modulus;
    valid[i] = ok;
  }
  std::fill(samples, samples + len, static_cast<uint8_t>(plan.n));
}

// The pixels of a block that have saturated samples, compacted, with the per-pixel normal
// equations over their unsaturated samples: N = Σ_k w_k x_k x_kᵀ and r = Σ_k w_k x_k I_k,
// x_k = [1, c_k, d_k], w_k = [I_k < level]; N_00 = kept count. `total` = Σ_k I_k (all
// samples). In double: solving the normal equations squares the condition number of the kept
// subset (up to ~1e4 at the default limit), and float sums would cost up to ~1e-4 rad.
// Work is proportional to the number of saturated pixels, vectorised over them.
struct SaturatedPixels {
  int count = 0;
  alignas(64) int index[kChunk];    // position in the block
  alignas(64) float value[kChunk];  // one frame's samples of those pixels
  alignas(64) double kept[kChunk];
  alignas(64) double n01[kChunk], n02[kChunk], n11[kChunk], n12[kChunk], n22[kChunk];
  alignas(64) double r0[kChunk], r1[kChunk], r2[kChunk], total[kChunk];
  // Results, scattered back afterwards.
  alignas(64) float phase[kChunk], modulation[kChunk], offset[kChunk];
  alignas(64) uint8_t valid[kChunk];
};

// Collects the pixels with saturated[i] > 0 and accumulates their normal equations.
template <typename T>
[[gnu::noinline]] void AccumulateUnsaturated(const Plan& plan,
                                             const T* const* src,
                                             int x0,
                                             int len,
                                             const float* saturated,
                                             T level,
                                             SaturatedPixels* p) {
  int count = 0;
  for (int i = 0; i < len; ++i) {  // branch-free compaction
    p->index[count] = i;
    p->kept[count] = plan.n - saturated[i];
    count += saturated[i] > 0.0f;
  }
  p->count = count;
  double* __restrict n01 = p->n01;
  double* __restrict n02 = p->n02;
  double* __restrict n11 = p->n11;
  double* __restrict n12 = p->n12;
  double* __restrict n22 = p->n22;
  double* __restrict r0 = p->r0;
  double* __restrict r1 = p->r1;
  double* __restrict r2 = p->r2;
  double* __restrict total = p->total;
  float* __restrict value = p->value;
  for (double* a : {n01, n02, n11, n12, n22, r0, r1, r2, total}) std::fill(a, a + count, 0.0);
  // Integer samples convert to float exactly (< 2^24), so comparing in float is exact too.
  const float ceiling = static_cast<float>(level);
  for (int k = 0; k < plan.n; ++k) {
    const T* s = src[k] + x0;
    for (int m = 0; m < count; ++m) value[m] = static_cast<float>(s[p->index[m]]);
    const double c = plan.c[k], d = plan.d[k], cc = plan.cc[k], cd = plan.cd[k], dd = plan.dd[k];
    for (int m = 0; m < count; ++m) {
      const double v = value[m];
      const double w = value[m] >= ceiling ? 0.0 : 1.0;  // as counted in `saturated`
      const double wv = w * v;
      n01[m] += w * c;
      n02[m] += w * d;
      n11[m] += w * cc;
      n12[m] += w * cd;
      n22[m] += w * dd;
      r0[m] += wv;
      r1[m] += wv * c;
      r2[m] += wv * d;
      total[m] += v;
    }
  }
}

// Solves the collected pixels from their unsaturated samples (closed-form 3×3 inverse).
// Unsolvable (too few samples, or rcond_F below the limit): NaN phase, modulation 0, offset =
// mean of all samples.
[[gnu::noinline]] void SolveUnsaturated(const Plan& plan, SaturatedPixels* __restrict p) {
  constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
  const double n = plan.n;
  const double min_samples = plan.min_samples;
  const double min_rcond_squared = plan.min_rcond_squared;
  const float min_modulation = plan.min_modulation;
  const int count = p->count;
  for (int m = 0; m < count; ++m) {
    const double a00 = p->kept[m];
    const double a01 = p->n01[m], a02 = p->n02[m], a11 = p->n11[m], a12 = p->n12[m],
                 a22 = p->n22[m];
    // Cofactors of the symmetric N; N⁻¹ = C / det, tr(N⁻¹) = tr(C) / det.
    const double c00 = a11 * a22 - a12 * a12;
    const double c01 = a02 * a12 - a01 * a22;
    const double c02 = a01 * a12 - a02 * a11;
    const double c11 = a00 * a22 - a02 * a02;
    const double c12 = a01 * a02 - a00 * a12;
    const double c22 = a00 * a11 - a01 * a01;
    const double det = a00 * c00 + a01 * c01 + a02 * c02;
    const double trace = a00 + a11 + a22;
    const double cofactor_trace = c00 + c11 + c22;
    const bool solvable =
        (a00 >= min_samples) & WellConditioned(det, trace, cofactor_trace, min_rcond_squared);
    const double inv_det = 1.0 / (det > 0.0 ? det : 1.0);
    const double r0 = p->r0[m], r1 = p->r1[m], r2 = p->r2[m];
    const float big_a = static_cast<float>((c00 * r0 + c01 * r1 + c02 * r2) * inv_det);
    const float a = static_cast<float>((c01 * r0 + c11 * r1 + c12 * r2) * inv_det);
    const float b = static_cast<float>((c02 * r0 + c12 * r1 + c22 * r2) * inv_det);
    const float modulus = std::sqrt(a * a + b * b);
    const float phi = FastAtan2(b, a);
    const bool ok = solvable & (modulus > min_modulation) & (modulus <= FLT_MAX);
    const float mean = static_cast<float>(p->total[m] / n);
    p->phase[m] = ok ? phi : kNan;
    p->modulation[m] = solvable ? modulus : 0.0f;
    p->offset[m] = solvable ? big_a : mean;
    p->valid[m] = ok;
  }
}

// Whether any sample of the block is at or above `level`: the largest sample of the block,
// a max reduction in the samples' own width (32 or 64 lanes of 8-bit).
template <typename T>
[[gnu::noinline]] bool ReachesCeiling(
    const Plan& plan, const T* const* src, int x0, int len, T level) {
  T peak = 0;
  for (int k = 0; k < plan.n; ++k) {
    const T* __restrict s = src[k] + x0;
    T m = 0;
    for (int i = 0; i < len; ++i) m = s[i] > m ? s[i] : m;
    peak = m > peak ? m : peak;
  }
  return peak >= level;
}

// saturated[i] = #{k : I_k >= level} of the block (as Accumulate<T, true> counts them).
template <typename T>
[[gnu::noinline]] void CountSaturated(
    const Plan& plan, const T* const* src, int x0, int len, T level, float* __restrict saturated) {
  std::fill(saturated, saturated + len, 0.0f);
  for (int k = 0; k < plan.n; ++k) {
    const T* __restrict s = src[k] + x0;
    for (int i = 0; i < len; ++i) saturated[i] += s[i] >= level ? 1.0f : 0.0f;
  }
}

// One row: the fit of every pixel into `out` (all pointers non-null). `redo` is allocated
// on the first saturated block and kept for the next calls.
template <typename T, bool kCheck>
void FitRow(const Plan& plan,
            std::span<const cv::Mat> frames,
            int y,
            T level,
            const PhaseRow& out,
            std::unique_ptr<SaturatedPixels>* redo) {
  std::array<const T*, kMaxFrames> src;
  alignas(64) float acc1[kChunk];
  alignas(64) float acc2[kChunk];
  alignas(64) float saturated[kChunk];
  for (int k = 0; k < plan.n; ++k) src[k] = frames[k].ptr<T>(y);
  float* phase = out.phase;
  float* modulation = out.modulation;
  float* offset = out.offset;
  uint8_t* valid = out.valid;
  uint8_t* samples = out.samples;
  // Integer samples: the saturation check is a max over the frames in the samples' own width
  // (32 or 64 lanes of 8-bit), and the per-pixel counts are made only for blocks that reach
  // the ceiling; float samples count in the accumulation pass.
  constexpr bool kIntegerCheck = kCheck && std::is_integral_v<T>;
  for (int x0 = 0; x0 < plan.cols; x0 += kChunk) {
    const int len = std::min(kChunk, plan.cols - x0);
    Accumulate<T, kCheck && !kIntegerCheck>(
        plan, src.data(), x0, len, level, offset + x0, acc1, acc2, saturated);
    Finish(plan, len, acc1, acc2, phase + x0, modulation + x0, valid + x0, samples + x0);
    if constexpr (kCheck) {
      if constexpr (kIntegerCheck) {
        if (!ReachesCeiling<T>(plan, src.data(), x0, len, level)) continue;
        CountSaturated<T>(plan, src.data(), x0, len, level, saturated);
      }
      unsigned any = 0;  // an integer OR reduction vectorises (a float max would not)
      for (int i = 0; i < len; ++i) any |= saturated[i] > 0.0f;
      if (any == 0) continue;
      if (!*redo) *redo = std::make_unique<SaturatedPixels>();
      SaturatedPixels* p = redo->get();
      AccumulateUnsaturated<T>(plan, src.data(), x0, len, saturated, level, p);
      SolveUnsaturated(plan, p);
      for (int m = 0; m < p->count; ++m) {
        const int x = x0 + p->index[m];
        phase[x] = p->phase[m];
        modulation[x] = p->modulation[m];
        offset[x] = p->offset[m];
        valid[x] = p->valid[m];
        samples[x] = static_cast<uint8_t>(p->kept[m]);
      }
    }
  }
}

// FitRow for the frames' depth, with or without the saturation check.
void FitRowAnyDepth(const Plan& plan,
                    std::span<const cv::Mat> frames,
                    int y,
                    const PhaseRow& out,
                    std::unique_ptr<SaturatedPixels>* redo) {
  const int depth = frames[0].depth();
  if (plan.check_saturation) {
    if (depth == CV_8U) {
      FitRow<uint8_t, true>(
          plan, frames, y, static_cast<uint8_t>(plan.saturation_level), out, redo);
    } else if (depth == CV_16U) {
      FitRow<uint16_t, true>(
          plan, frames, y, static_cast<uint16_t>(plan.saturation_level), out, redo);
    } else {
      FitRow<float, true>(plan, frames, y, static_cast<float>(plan.saturation_level), out, redo);
    }
  } else if (depth == CV_8U) {
    FitRow<uint8_t, false>(plan, frames, y, 0, out, redo);
  } else if (depth == CV_16U) {
    FitRow<uint16_t, false>(plan, frames, y, 0, out, redo);
  } else {
    FitRow<float, false>(plan, frames, y, 0.0f, out, redo);
  }
}

void Run(const Plan& plan, std::span<const cv::Mat> frames, WrappedPhase* out) {
  ParallelForRows(plan.rows, [&](int y0, int y1) {
    std::unique_ptr<SaturatedPixels> redo;
    // One reused row (stays in cache) for each output switched off.
    std::vector<float> spare_modulation(plan.output_modulation ? 0 : plan.cols);
    std::vector<float> spare_offset(plan.output_offset ? 0 : plan.cols);
    std::vector<uint8_t> spare_samples(plan.output_samples ? 0 : plan.cols);
    for (int y = y0; y < y1; ++y) {
      const PhaseRow row{
          out->phase.ptr<float>(y),
          plan.output_modulation ? out->modulation.ptr<float>(y) : spare_modulation.data(),
          plan.output_offset ? out->offset.ptr<float>(y) : spare_offset.data(),
          out->valid.ptr<uint8_t>(y),
          plan.output_samples ? out->samples.ptr<uint8_t>(y) : spare_samples.data()};
      FitRowAnyDepth(plan, frames, y, row, &redo);
    }
  });
}

// Checks the frames against what the plan was built for (count, type, size).
void CheckFramesAgainst(std::span<const cv::Mat> frames, int n, int type, cv::Size size) {
  if (static_cast<int>(frames.size()) != n) {
    FRINGE_THROW(InvalidArgumentError) << "ComputeWrappedPhase: " << frames.size()
                                       << " frames, expected " << n << " (one per shift)";
  }
  for (int k = 0; k < n; ++k) {
    const cv::Mat& f = frames[k];
    if (f.empty()) {
      FRINGE_THROW(InvalidArgumentError) << "ComputeWrappedPhase: frame " << k << ": empty image";
    }
    if (f.dims != 2) {
      FRINGE_THROW(InvalidArgumentError) << "ComputeWrappedPhase: frame " << k << ": " << f.dims
                                         << " dimensions, expected a 2-D image";
    }
    if (f.type() != CV_8UC1 && f.type() != CV_16UC1 && f.type() != CV_32FC1) {
      FRINGE_THROW(InvalidArgumentError)
          << "ComputeWrappedPhase: frame " << k << ": type " << TypeName(f.type())
          << ", expected CV_8UC1, CV_16UC1 or CV_32FC1";
    }
    if (f.type() != type) {
      FRINGE_THROW(InvalidArgumentError)
          << "ComputeWrappedPhase: frame " << k << ": type " << TypeName(f.type()) << ", expected "
          << TypeName(type) << " like frame 0";
    }
    if (f.size() != size) {
      FRINGE_THROW(InvalidArgumentError)
          << "ComputeWrappedPhase: frame " << k << ": size " << f.cols << "x" << f.rows
          << ", expected " << size.width << "x" << size.height;
    }
  }
}

// Checks the options, the frame count and the shift count (n frames).
void CheckCounts(int n, std::span<const double> shifts, const PhaseShiftOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) {
    FRINGE_THROW(InvalidArgumentError) << "ComputeWrappedPhase: options: " << why;
  }
  if (n < 3) {
    FRINGE_THROW(InvalidArgumentError)
        << "ComputeWrappedPhase: " << n << " frames, expected at least 3";
  }
  if (n > kMaxFrames) {
    FRINGE_THROW(InvalidArgumentError)
        << "ComputeWrappedPhase: " << n << " frames, expected at most " << kMaxFrames;
  }
  if (shifts.size() != static_cast<size_t>(n)) {
    FRINGE_THROW(InvalidArgumentError) << "ComputeWrappedPhase: " << shifts.size() << " shifts for "
                                       << n << " frames, expected one shift per frame";
  }
  if (options.min_samples > n) {
    FRINGE_THROW(InvalidArgumentError)
        << "ComputeWrappedPhase: options.min_samples = " << options.min_samples << " exceeds the "
        << n << " frames";
  }
}

// The plan for n frames of `type` and `size` (counts already checked).
Plan MakePlanFor(int type,
                 cv::Size size,
                 std::span<const double> shifts,
                 const PhaseShiftOptions& options) {
  const int n = static_cast<int>(shifts.size());
  Plan plan;
  plan.n = n;
  plan.rows = size.height;
  plan.cols = size.width;
  std::vector<double> cos_s(n), sin_s(n);
  for (int k = 0; k < n; ++k) {
    if (!std::isfinite(shifts[k])) {
      FRINGE_THROW(InvalidArgumentError) << "ComputeWrappedPhase: shift " << k << " = " << shifts[k]
                                         << ", expected a finite value (radians)";
    }
    cos_s[k] = std::cos(shifts[k]);
    sin_s[k] = std::sin(shifts[k]);
    plan.c.push_back(cos_s[k]);
    plan.d.push_back(-sin_s[k]);
    plan.cc.push_back(cos_s[k] * cos_s[k]);
    plan.cd.push_back(-cos_s[k] * sin_s[k]);
    plan.dd.push_back(sin_s[k] * sin_s[k]);
  }
  plan.m.resize(3 * n);
  const double min_rcond = options.min_reciprocal_condition;
  double rcond = 0.0;
  if (!PseudoInverse(cos_s, sin_s, min_rcond, plan.m.data(), &rcond)) {
    FRINGE_THROW(InvalidArgumentError)
        << "ComputeWrappedPhase: degenerate shifts: reciprocal condition number " << rcond
        << " of the design matrix [1, cos s, -sin s] is below min_reciprocal_condition "
        << min_rcond << " (shifts must spread over the circle, not all be equal mod 2pi)";
  }
  plan.min_rcond_squared = min_rcond * min_rcond;
  plan.min_modulation = options.min_modulation;
  plan.output_modulation = options.output_modulation;
  plan.output_offset = options.output_offset;
  plan.output_samples = options.output_samples;
  plan.min_samples = options.min_samples;

  // Saturation ceiling in input units.
  double level = options.saturation_level;
  const int depth = CV_MAT_DEPTH(type);
  const double depth_max = depth == CV_8U ? 255.0 : depth == CV_16U ? 65535.0 : 0.0;
  if (level < 0.0) level = depth_max;             // auto; 0 (off) for float input
  if (depth != CV_32F) level = std::ceil(level);  // v >= 250.5 <=> v >= 251 for integers
  plan.check_saturation = level > 0.0 && (depth == CV_32F || level <= depth_max);
  plan.saturation_level = level;
  return plan;
}

// Checks the frames and shifts and builds the plan.
Plan MakePlan(std::span<const cv::Mat> frames,
              std::span<const double> shifts,
              const PhaseShiftOptions& options) {
  const int n = static_cast<int>(frames.size());
  CheckCounts(n, shifts, options);
  CheckFramesAgainst(frames, n, frames[0].type(), frames[0].size());
  return MakePlanFor(frames[0].type(), frames[0].size(), shifts, options);
}

}  // namespace

bool PhaseShiftOptions::IsValid(std::string* why) const {
  std::ostringstream s;
  if (!(std::isfinite(min_modulation) && min_modulation >= 0.0f)) {
    s << "min_modulation = " << min_modulation << ", expected a finite value >= 0";
    return Fail(why, s.str());
  }
  if (std::isnan(saturation_level) || std::isinf(saturation_level)) {
    s << "saturation_level = " << saturation_level << ", expected a finite value (< 0 auto, 0 off)";
    return Fail(why, s.str());
  }
  if (min_samples < 3 || min_samples > kMaxFrames) {
    s << "min_samples = " << min_samples << ", expected 3 <= min_samples <= " << kMaxFrames;
    return Fail(why, s.str());
  }
  if (!(min_reciprocal_condition > 0.0 && min_reciprocal_condition <= 1.0)) {
    s << "min_reciprocal_condition = " << min_reciprocal_condition
      << ", expected a value in (0, 1]";
    return Fail(why, s.str());
  }
  return true;
}

void ComputeWrappedPhase(std::span<const cv::Mat> frames,
                         std::span<const double> shifts,
                         const PhaseShiftOptions& options,
                         WrappedPhase* out) {
  if (out == nullptr) FRINGE_THROW(InvalidArgumentError) << "ComputeWrappedPhase: out is null";
  const Plan plan = MakePlan(frames, shifts, options);
  out->phase.create(plan.rows, plan.cols);
  out->valid.create(plan.rows, plan.cols);
  auto create_or_release = [&](bool wanted, auto* mat) {
    if (wanted) {
      mat->create(plan.rows, plan.cols);
    } else {
      mat->release();
    }
  };
  create_or_release(plan.output_modulation, &out->modulation);
  create_or_release(plan.output_offset, &out->offset);
  create_or_release(plan.output_samples, &out->samples);
  Run(plan, frames, out);
}

struct PhaseShiftFitter::Impl {
  Plan plan;
  int type = 0;
};

struct PhaseShiftFitter::Scratch::Block {
  std::unique_ptr<SaturatedPixels> redo;
};

PhaseShiftFitter::Scratch::Scratch() : block_(std::make_unique<Block>()) {}
PhaseShiftFitter::Scratch::~Scratch() = default;
PhaseShiftFitter::Scratch::Scratch(Scratch&&) noexcept = default;
PhaseShiftFitter::Scratch& PhaseShiftFitter::Scratch::operator=(Scratch&&) noexcept = default;

PhaseShiftFitter::PhaseShiftFitter(int frame_type,
                                   cv::Size frame_size,
                                   std::span<const double> shifts,
                                   const PhaseShiftOptions& options) {
  const int n = static_cast<int>(shifts.size());
  CheckCounts(n, shifts, options);
  if (frame_type != CV_8UC1 && frame_type != CV_16UC1 && frame_type != CV_32FC1) {
    FRINGE_THROW(InvalidArgumentError) << "PhaseShiftFitter: frame type " << TypeName(frame_type)
                                       << ", expected CV_8UC1, CV_16UC1 or CV_32FC1";
  }
  if (frame_size.width <= 0 || frame_size.height <= 0) {
    FRINGE_THROW(InvalidArgumentError) << "PhaseShiftFitter: frame size " << frame_size.width << "x"
                                       << frame_size.height << ", expected a positive size";
  }
  auto impl = std::make_shared<Impl>();
  impl->plan = MakePlanFor(frame_type, frame_size, shifts, options);
  impl->type = frame_type;
  impl_ = std::move(impl);
}

void PhaseShiftFitter::CheckFrames(std::span<const cv::Mat> frames) const {
  const Plan& plan = impl_->plan;
  CheckFramesAgainst(frames, plan.n, impl_->type, cv::Size(plan.cols, plan.rows));
}

void PhaseShiftFitter::FitRow(std::span<const cv::Mat> frames,
                              int y,
                              const PhaseRow& out,
                              Scratch* scratch) const {
  FitRowAnyDepth(impl_->plan, frames, y, out, &scratch->block_->redo);
}

int PhaseShiftFitter::steps() const { return impl_->plan.n; }
int PhaseShiftFitter::cols() const { return impl_->plan.cols; }

WrappedPhase ComputeWrappedPhase(std::span<const cv::Mat> frames,
                                 std::span<const double> shifts,
                                 const PhaseShiftOptions& options) {
  WrappedPhase out;
  ComputeWrappedPhase(frames, shifts, options, &out);
  return out;
}

std::vector<double> EqualPhaseShifts(int steps) {
  if (steps < 1) {
    FRINGE_THROW(InvalidArgumentError)
        << "EqualPhaseShifts: steps = " << steps << ", expected >= 1";
  }
  std::vector<double> shifts(steps);
  for (int k = 0; k < steps; ++k) shifts[k] = 2.0 * std::numbers::pi * k / steps;
  return shifts;
}

double PhaseNoiseSigma(int steps, double sigma_intensity, double modulation) {
  if (steps < 3) {
    FRINGE_THROW(InvalidArgumentError) << "PhaseNoiseSigma: steps = " << steps << ", expected >= 3";
  }
  if (!(std::isfinite(sigma_intensity) && sigma_intensity >= 0.0)) {
    FRINGE_THROW(InvalidArgumentError) << "PhaseNoiseSigma: sigma_intensity = " << sigma_intensity
                                       << ", expected a finite value >= 0";
  }
  if (!(std::isfinite(modulation) && modulation > 0.0)) {
    FRINGE_THROW(InvalidArgumentError)
        << "PhaseNoiseSigma: modulation = " << modulation << ", expected a finite value > 0";
  }
  return std::sqrt(2.0 / steps) * sigma_intensity / modulation;
}

}  // namespace fringe
