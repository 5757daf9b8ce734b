// Wrapped-phase kernels on 8-bit fringes: fringe's least-squares N-step (multi-threaded and
// on one thread) against a plain per-pixel std::atan2 loop doing the same math on one thread,
// and every method of RetrievePhase (BM_PhaseMethod) at 1280×1024 and 4096×3000. items/s =
// pixels/s. Accuracy counters: the largest phase difference to the std::atan2 baseline
// (BM_ComputeWrappedPhase) and the RMS error against the true phase (BM_PhaseMethod).
// bench/phase_peers.py runs BM_PhaseMethod beside OpenCV structured_light and numpy.
#include "fringe/phase/fast_atan2.h"
#include "fringe/phase/phase_method.h"
#include "fringe/phase/phase_shift.h"

#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <numbers>
#include <random>
#include <string>
#include <tuple>
#include <vector>

namespace fringe {
namespace {

constexpr int kWidth = 1280;
// With --benchmark_repetitions, the fastest repetition is the least disturbed by other load
// on a shared machine.
double Min(const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); }

constexpr int kHeight = 1024;

// N frames A + B cos (A = `offset`, B = 100)(φ + 2πk/N) + noise, 8-bit, with a tilted-plane phase
// of 64 periods.
std::vector<cv::Mat> MakeFringes(int steps, double periods = 64.0, double offset = 120.0) {
  std::mt19937_64 rng(steps);
  std::normal_distribution<double> noise(0.0, 1.5);
  std::vector<cv::Mat> frames;
  for (int k = 0; k < steps; ++k) {
    cv::Mat frame(kHeight, kWidth, CV_8UC1);
    for (int y = 0; y < kHeight; ++y) {
      uint8_t* row = frame.ptr<uint8_t>(y);
      for (int x = 0; x < kWidth; ++x) {
        const double phase = 2 * std::numbers::pi * periods * (x + 0.1 * y) / kWidth;
        const double v = offset + 100 * std::cos(phase + 2 * std::numbers::pi * k / steps);
        row[x] = cv::saturate_cast<uint8_t>(v + noise(rng));
      }
    }
    frames.push_back(frame);
  }
  return frames;
}

// The same least squares, written plainly: per pixel N multiply-adds per coefficient,
// std::sqrt and std::atan2, one thread.
void BaselineWrappedPhase(const std::vector<cv::Mat>& frames,
                          const std::vector<double>& shifts,
                          float min_modulation,
                          WrappedPhase* out) {
  const int n = static_cast<int>(frames.size());
  std::vector<float> c0(n, 1.0f / n), c1(n), c2(n);  // equal shifts: closed-form pinv
  for (int k = 0; k < n; ++k) {
    c1[k] = static_cast<float>(2.0 / n * std::cos(shifts[k]));
    c2[k] = static_cast<float>(-2.0 / n * std::sin(shifts[k]));
  }
  std::vector<const uint8_t*> src(n);
  for (int y = 0; y < kHeight; ++y) {
    for (int k = 0; k < n; ++k) src[k] = frames[k].ptr<uint8_t>(y);
    float* phase = out->phase.ptr<float>(y);
    float* modulation = out->modulation.ptr<float>(y);
    float* offset = out->offset.ptr<float>(y);
    uint8_t* valid = out->valid.ptr<uint8_t>(y);
    for (int x = 0; x < kWidth; ++x) {
      float s0 = 0, s1 = 0, s2 = 0;
      for (int k = 0; k < n; ++k) {
        const float v = src[k][x];
        s0 += c0[k] * v;
        s1 += c1[k] * v;
        s2 += c2[k] * v;
      }
      const float b = std::sqrt(s1 * s1 + s2 * s2);
      valid[x] = b > min_modulation;
      phase[x] = valid[x] ? std::atan2(s2, s1) : std::numeric_limits<float>::quiet_NaN();
      modulation[x] = b;
      offset[x] = s0;
    }
  }
}

WrappedPhase Allocate() {
  WrappedPhase out;
  out.phase.create(kHeight, kWidth);
  out.modulation.create(kHeight, kWidth);
  out.offset.create(kHeight, kWidth);
  out.valid.create(kHeight, kWidth);
  out.samples.create(kHeight, kWidth);
  return out;
}

double MaxDifference(const WrappedPhase& a, const WrappedPhase& b) {
  double max_diff = 0;
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      if (!a.valid(y, x) || !b.valid(y, x)) continue;
      double d = std::abs(static_cast<double>(a.phase(y, x)) - b.phase(y, x));
      d = std::min(d, 2 * std::numbers::pi - d);
      max_diff = std::max(max_diff, d);
    }
  }
  return max_diff;
}

// Args: steps, threads (0 = all).
void BM_ComputeWrappedPhase(benchmark::State& state) {
  const int steps = static_cast<int>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  std::unique_ptr<tbb::global_control> limit;
  if (threads > 0) {
    limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                  threads);
  }
  const std::vector<cv::Mat> frames = MakeFringes(steps);
  const std::vector<double> shifts = EqualPhaseShifts(steps);
  const PhaseShiftOptions options;
  WrappedPhase out = Allocate();
  for (auto _ : state) {
    ComputeWrappedPhase(frames, shifts, options, &out);
    benchmark::DoNotOptimize(out.phase.data);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * kWidth * kHeight);
  state.SetBytesProcessed(state.iterations() * kWidth * kHeight * steps);
  WrappedPhase baseline = Allocate();
  BaselineWrappedPhase(frames, shifts, options.min_modulation, &baseline);
  state.counters["max_diff_vs_std_rad"] = MaxDifference(out, baseline);
  state.counters["valid_frac"] =
      static_cast<double>(cv::countNonZero(out.valid)) / (kWidth * kHeight);
}
BENCHMARK(BM_ComputeWrappedPhase)
    ->ArgNames({"steps", "threads"})
    ->Args({3, 0})
    ->Args({4, 0})
    ->Args({12, 0})
    ->Args({3, 1})
    ->Args({4, 1})
    ->Args({12, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->ComputeStatistics("min", Min);

// Saturated fringes (B = 100, offset A = second argument): A = 200 puts a sample at 255 in
// every pixel, A = 157 in a fringe-locked fraction of them. The saturation-aware path.
void BM_ComputeWrappedPhaseSaturated(benchmark::State& state) {
  const int steps = static_cast<int>(state.range(0));
  const std::vector<cv::Mat> frames = MakeFringes(steps, 64.0, static_cast<double>(state.range(1)));
  const std::vector<double> shifts = EqualPhaseShifts(steps);
  WrappedPhase out = Allocate();
  for (auto _ : state) {
    ComputeWrappedPhase(frames, shifts, {}, &out);
    benchmark::DoNotOptimize(out.phase.data);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * kWidth * kHeight);
  state.counters["dropped_frac"] =
      static_cast<double>(cv::countNonZero(out.samples != steps)) / (kWidth * kHeight);
  state.counters["valid_frac"] =
      static_cast<double>(cv::countNonZero(out.valid)) / (kWidth * kHeight);
}
BENCHMARK(BM_ComputeWrappedPhaseSaturated)
    ->ArgNames({"steps", "offset"})
    ->Args({4, 157})
    ->Args({4, 200})
    ->Args({12, 157})
    ->Args({12, 200})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->ComputeStatistics("min", Min);

void BM_BaselineStdAtan2(benchmark::State& state) {
  const int steps = static_cast<int>(state.range(0));
  const std::vector<cv::Mat> frames = MakeFringes(steps);
  const std::vector<double> shifts = EqualPhaseShifts(steps);
  WrappedPhase out = Allocate();
  for (auto _ : state) {
    BaselineWrappedPhase(frames, shifts, 2.0f, &out);
    benchmark::DoNotOptimize(out.phase.data);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * kWidth * kHeight);
  state.SetBytesProcessed(state.iterations() * kWidth * kHeight * steps);
}
BENCHMARK(BM_BaselineStdAtan2)
    ->ArgName("steps")
    ->Arg(3)
    ->Arg(4)
    ->Arg(12)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->ComputeStatistics("min", Min);

// Three 4-step frequencies (12 images, the phase part of a 12-image scan). Argument 1: the
// two coarse frequencies skip modulation, offset and samples (only phase and valid feed the
// unwrapping), saving their memory traffic.
void BM_ThreeFrequencyFourStep(benchmark::State& state) {
  const bool lean = state.range(0) != 0;
  std::vector<std::vector<cv::Mat>> sets;
  for (double periods : {1.0, 8.0, 64.0}) sets.push_back(MakeFringes(4, periods));
  const std::vector<double> shifts = EqualPhaseShifts(4);
  PhaseShiftOptions coarse;
  if (lean) coarse.output_modulation = coarse.output_offset = coarse.output_samples = false;
  std::vector<WrappedPhase> out = {Allocate(), Allocate(), Allocate()};
  for (auto _ : state) {
    for (int f = 0; f < 3; ++f)
      ComputeWrappedPhase(sets[f], shifts, f < 2 ? coarse : PhaseShiftOptions{}, &out[f]);
    benchmark::DoNotOptimize(out[2].phase.data);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * kWidth * kHeight);
  state.SetBytesProcessed(state.iterations() * kWidth * kHeight * 12);
}
BENCHMARK(BM_ThreeFrequencyFourStep)
    ->ArgName("lean")
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->ComputeStatistics("min", Min);

// atan2 alone over one frame of (y, x) pairs, one thread: libm vs FastAtan2.
void BM_Atan2Only(benchmark::State& state) {
  const bool fast = state.range(0) != 0;
  const int n = kWidth * kHeight;
  std::vector<float> y(n), x(n), out(n);
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<float> value(-100.0f, 100.0f);
  for (int i = 0; i < n; ++i) {
    y[i] = value(rng);
    x[i] = value(rng);
  }
  for (auto _ : state) {
    if (fast) {
      FastAtan2(y.data(), x.data(), out.data(), n);
    } else {
      for (int i = 0; i < n; ++i) out[i] = std::atan2(y[i], x[i]);
    }
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
  state.SetLabel(fast ? "FastAtan2" : "std::atan2");
}
BENCHMARK(BM_Atan2Only)
    ->ArgName("fast")
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->ComputeStatistics("min", Min);

// ---- Every method of RetrievePhase --------------------------------------------------------

struct MethodCase {
  const PhaseMethodInfo* method;
  int frames;           // fringe frames, the extra image not counted
  bool no_lut = false;  // ratio-3 without its error table
};

// Every row of the method table but auto, with the fringe frames it takes (4 for the methods
// that estimate shifts or take any number), plus least squares at N = 4 and ratio-3 without
// its table.
const std::vector<MethodCase>& MethodCases() {
  static const std::vector<MethodCase> cases = [] {
    std::vector<MethodCase> all;
    for (const PhaseMethodInfo& m : PhaseMethods()) {
      if (m.method == PhaseMethod::kAuto) continue;
      all.push_back({&m, m.estimates_shifts ? std::max(m.min_frames, 4) : m.min_frames});
      if (m.method == PhaseMethod::kLeastSquares) all.push_back({&m, 4});
      if (m.method == PhaseMethod::kRatio3) all.push_back({&m, 3, true});
    }
    return all;
  }();
  return cases;
}

constexpr int kSizes[2][2] = {{1280, 1024}, {4096, 3000}};

// The test image: A = 120, B = 100, 64 fringes across 1280 px (scaled with the width), tilted,
// σ = 1.5 DN, 8-bit. `axis_y` gives the orthogonal (row-coded) frame.
cv::Mat MakeFrameUncached(
    int width, int height, double shift, bool axis_y, bool flat, uint64_t seed) {
  cv::Mat noise(height, width, CV_32F);
  cv::theRNG().state = seed;
  cv::randn(noise, 0.0, 1.5);
  cv::Mat frame(height, width, CV_8UC1);
  const double periods = 64.0 * width / 1280.0;
  for (int y = 0; y < height; ++y) {
    uint8_t* row = frame.ptr<uint8_t>(y);
    const float* n = noise.ptr<float>(y);
    for (int x = 0; x < width; ++x) {
      const double phase = axis_y ? 2 * std::numbers::pi * periods * (y + 0.1 * x) / width
                                  : 2 * std::numbers::pi * periods * (x + 0.1 * y) / width;
      const double v = flat ? 120.0 : 120.0 + 100.0 * std::cos(phase + shift);
      row[x] = cv::saturate_cast<uint8_t>(v + n[x]);
    }
  }
  return frame;
}

// Frames are shared between the cases that use them (generating 4096×3000 ones is slow).
cv::Mat MakeFrame(int width, int height, double shift, bool axis_y, bool flat, uint64_t seed) {
  static std::map<std::tuple<int, double, bool, bool, uint64_t>, cv::Mat> cache;
  const auto key = std::make_tuple(width, shift, axis_y, flat, seed);
  auto it = cache.find(key);
  if (it == cache.end()) {
    it = cache.emplace(key, MakeFrameUncached(width, height, shift, axis_y, flat, seed)).first;
  }
  return it->second;
}

double TruePhase(int y, int x, int width) {
  return 2 * std::numbers::pi * 64.0 * width / 1280.0 * (x + 0.1 * y) / width;
}

// Args: case index into MethodCases(), size index into kSizes. Threads: all (2 on the VM).
void BM_PhaseMethod(benchmark::State& state) {
  const MethodCase& c = MethodCases()[state.range(0)];
  const PhaseMethodInfo& m = *c.method;
  const int width = kSizes[state.range(1)][0], height = kSizes[state.range(1)][1];
  std::vector<double> shifts, actual;
  for (int k = 0; k < c.frames; ++k) {
    if (m.step_rad > 0.0) {
      actual.push_back(k * m.step_rad);
    } else if (m.estimates_shifts) {
      actual.push_back(k * 1.3);  // Carré's equal step, also fine for AIA
    } else if (m.extra == PhaseExtraImage::kMeanFlat) {
      actual.push_back(k * std::numbers::pi / 2);
    } else {
      actual.push_back(2 * std::numbers::pi * k / c.frames);
    }
  }
  shifts = actual;
  if (m.estimates_shifts) shifts.assign(c.frames, kUnknownShift);
  std::vector<cv::Mat> frames;
  for (int k = 0; k < c.frames; ++k) {
    frames.push_back(MakeFrame(width, height, actual[k], false, false, k + 1));
  }
  if (m.extra == PhaseExtraImage::kMeanFlat) {
    frames.push_back(MakeFrame(width, height, 0.0, false, true, c.frames + 1));
    shifts.push_back(0.0);
  } else if (m.extra == PhaseExtraImage::kOrthogonalPartner) {
    frames.push_back(MakeFrame(width, height, 0.0, true, false, c.frames + 1));
  }
  if (!m.uses_shifts) shifts.clear();
  PhaseMethodOptions options;
  options.method = m.method;
  if (c.no_lut) options.ratio_lut_size = 0;
  PhaseRetrieval out;
  for (auto _ : state) {
    RetrievePhase(frames, shifts, options, &out);
    benchmark::DoNotOptimize(out.phase.phase.data);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(width) * height);
  // Accuracy: RMS of the wrapped error over valid pixels away from the borders (FTP's taper).
  double sum2 = 0.0;
  long n = 0;
  for (int y = height / 8; y < height - height / 8; y += 4) {
    for (int x = width / 8; x < width - width / 8; x += 4) {
      if (!out.phase.valid(y, x)) continue;
      const double e =
          std::remainder(out.phase.phase(y, x) - TruePhase(y, x, width), 2 * std::numbers::pi);
      sum2 += e * e;
      ++n;
    }
  }
  state.counters["rms_error_rad"] = std::sqrt(sum2 / std::max<long>(n, 1));
  state.counters["width"] = width;
  state.counters["height"] = height;
  state.SetLabel(std::string(m.name) + (c.no_lut ? "-nolut" : "") +
                 " N=" + std::to_string(frames.size()));
}

void MethodArgs(benchmark::internal::Benchmark* b) {
  b->ArgNames({"case", "size"});
  for (int size = 0; size < 2; ++size) {
    for (int i = 0; i < static_cast<int>(MethodCases().size()); ++i) b->Args({i, size});
  }
}
BENCHMARK(BM_PhaseMethod)
    ->Apply(MethodArgs)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->ComputeStatistics("min", Min);

}  // namespace
}  // namespace fringe

BENCHMARK_MAIN();
