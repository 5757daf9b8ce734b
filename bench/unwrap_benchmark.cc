// Unwrapping kernels at camera resolution (1280×1024); items/s = pixels/s.
//
//   BM_UnwrapHierarchical3     3 levels {1, 8, 64}, noisy, caller-owned output.
//   BM_DecodeGrayCode6         6 Gray-code bits, 8-bit images, against a threshold map.
//   BM_DecodeGrayCode6Inverted 6 bits with their inverted images.
//   BM_UnwrapWithGrayCode6     complementary code (2^6 = 2·32 periods), decoded stripes given.
//   BM_GrayCodeDecodeAndUnwrap both steps, as a scan runs them.
//   BM_RepairFringeOrders      a smooth absolute phase map with 1 % isolated order errors.
//   BM_UnwrapSpatial/<i>       spatial unwrapping of one wrapped map (64 periods across, a
//                              wavy surface, σ = 0.1 rad) by every row i of SpatialMethods()
//                              (label: its name), default options, no quality map;
//                              counter `correct` = fraction of pixels with the right order.
//   BM_LocateMarker            sub-pixel marker line per row + absolute phase for one region.
#include "fringe/core/angles.h"
#include "fringe/unwrap/gray_code.h"
#include "fringe/unwrap/marker.h"
#include "fringe/unwrap/order_consistency.h"
#include "fringe/unwrap/spatial.h"
#include "fringe/unwrap/temporal.h"

#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

namespace fringe {
namespace {

constexpr int kCols = 1280, kRows = 1024;
constexpr double kPi = std::numbers::pi;

// Camera pixel (x, y) sees projector column u = x + 0.5·sin(y/50) (projector as wide as the
// camera).
double Column(int x, int y) { return std::min(kCols - 1.0, x + 0.5 * std::sin(y / 50.0)); }

WrappedLevel MakeLevel(double periods, double noise_rad, std::mt19937_64* rng) {
  WrappedLevel level;
  level.periods = periods;
  level.phase.create(kRows, kCols);
  level.valid = cv::Mat_<uint8_t>(kRows, kCols, uint8_t{1});
  std::normal_distribution<double> noise(0.0, noise_rad);
  for (int y = 0; y < kRows; ++y) {
    for (int x = 0; x < kCols; ++x) {
      const double u = std::max(0.0, Column(x, y));
      level.phase(y, x) =
          static_cast<float>(WrapAngle(2 * kPi * periods * u / kCols + noise(*rng)));
    }
  }
  return level;
}

struct GrayImages {
  std::vector<cv::Mat> bits, inverted;
  cv::Mat threshold;
};

GrayImages MakeGray(int bits) {
  GrayImages g;
  for (int b = 0; b < bits; ++b) {
    cv::Mat_<uint8_t> img(kRows, kCols), inv(kRows, kCols);
    for (int y = 0; y < kRows; ++y) {
      for (int x = 0; x < kCols; ++x) {
        const double u = std::max(0.0, Column(x, y));
        const int s = std::min((1 << bits) - 1,
                               static_cast<int>(std::floor((u + 0.5) * (1 << bits) / kCols)));
        const int bit = ((s ^ (s >> 1)) >> (bits - 1 - b)) & 1;
        img(y, x) = bit ? 210 : 30;
        inv(y, x) = bit ? 30 : 210;
      }
    }
    g.bits.push_back(img);
    g.inverted.push_back(inv);
  }
  g.threshold = cv::Mat(kRows, kCols, CV_32F, cv::Scalar(120.0f));
  return g;
}

void SetPixels(benchmark::State& state) {
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(kCols) * kRows);
}

void BM_UnwrapHierarchical3(benchmark::State& state) {
  std::mt19937_64 rng(1);
  const std::vector<WrappedLevel> levels = {
      MakeLevel(1, 0.02, &rng), MakeLevel(8, 0.02, &rng), MakeLevel(64, 0.02, &rng)};
  UnwrappedPhase out;
  for (auto _ : state) {
    UnwrapHierarchical(levels, {}, &out);
    benchmark::DoNotOptimize(out.phase.data);
  }
  SetPixels(state);
}
BENCHMARK(BM_UnwrapHierarchical3)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_DecodeGrayCode6(benchmark::State& state) {
  const GrayImages g = MakeGray(6);
  GrayCodeDecode code;
  for (auto _ : state) {
    DecodeGrayCode(g.bits, {}, g.threshold, {}, &code);
    benchmark::DoNotOptimize(code.stripe.data);
  }
  SetPixels(state);
}
BENCHMARK(BM_DecodeGrayCode6)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_DecodeGrayCode6Inverted(benchmark::State& state) {
  const GrayImages g = MakeGray(6);
  GrayCodeDecode code;
  for (auto _ : state) {
    DecodeGrayCode(g.bits, g.inverted, cv::Mat(), {}, &code);
    benchmark::DoNotOptimize(code.stripe.data);
  }
  SetPixels(state);
}
BENCHMARK(BM_DecodeGrayCode6Inverted)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_UnwrapWithGrayCode6(benchmark::State& state) {
  std::mt19937_64 rng(2);
  const GrayImages g = MakeGray(6);
  const GrayCodeDecode code = DecodeGrayCode(g.bits, {}, g.threshold);
  const WrappedLevel wrapped = MakeLevel(32, 0.02, &rng);
  UnwrappedPhase out;
  for (auto _ : state) {
    UnwrapWithGrayCode(wrapped, code, 6, kCols, {}, &out);
    benchmark::DoNotOptimize(out.phase.data);
  }
  SetPixels(state);
}
BENCHMARK(BM_UnwrapWithGrayCode6)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_GrayCodeDecodeAndUnwrap(benchmark::State& state) {
  std::mt19937_64 rng(3);
  const GrayImages g = MakeGray(6);
  const WrappedLevel wrapped = MakeLevel(32, 0.02, &rng);
  GrayCodeDecode code;
  UnwrappedPhase out;
  for (auto _ : state) {
    DecodeGrayCode(g.bits, {}, g.threshold, {}, &code);
    UnwrapWithGrayCode(wrapped, code, 6, kCols, {}, &out);
    benchmark::DoNotOptimize(out.phase.data);
  }
  SetPixels(state);
}
BENCHMARK(BM_GrayCodeDecodeAndUnwrap)->Unit(benchmark::kMillisecond)->UseRealTime();

// The map is restored from a copy outside the timed region before each run.
void BM_RepairFringeOrders(benchmark::State& state) {
  std::mt19937_64 rng(4);
  std::normal_distribution<double> noise(0.0, 0.05);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  cv::Mat_<float> damaged(kRows, kCols);
  long errors = 0;
  for (int y = 0; y < kRows; ++y) {
    for (int x = 0; x < kCols; ++x) {
      const double phi = 2 * kPi * 64 * Column(x, y) / kCols + 3.0 * std::sin(y / 90.0);
      const bool error = uniform(rng) < 0.01;
      errors += error ? 1 : 0;
      damaged(y, x) = static_cast<float>(phi + noise(rng) + (error ? 2 * kPi : 0.0));
    }
  }
  const cv::Mat_<uint8_t> all_valid(kRows, kCols, uint8_t{1});
  cv::Mat_<float> phase(kRows, kCols);
  cv::Mat_<uint8_t> valid(kRows, kCols);
  OrderConsistencySummary summary;
  for (auto _ : state) {
    state.PauseTiming();
    damaged.copyTo(phase);
    all_valid.copyTo(valid);
    state.ResumeTiming();
    summary = RepairFringeOrders(&phase, &valid);
    benchmark::DoNotOptimize(phase.data);
  }
  state.counters["errors"] = static_cast<double>(errors);
  state.counters["corrected"] = static_cast<double>(summary.pixels_changed);
  state.counters["passes"] = summary.iterations;
  SetPixels(state);
}
BENCHMARK(BM_RepairFringeOrders)->Unit(benchmark::kMillisecond)->UseRealTime();

// The finest level of MakeLevel's surface (64 periods across), absolute and wrapped.
struct SpatialInput {
  cv::Mat_<float> truth, wrapped;
};

const SpatialInput& Spatial() {
  static const SpatialInput input = [] {
    SpatialInput in;
    std::mt19937_64 rng(11);
    std::normal_distribution<double> noise(0.0, 0.1);
    in.truth.create(kRows, kCols);
    in.wrapped.create(kRows, kCols);
    for (int y = 0; y < kRows; ++y) {
      for (int x = 0; x < kCols; ++x) {
        const double phi = 2 * kPi * 64 * Column(x, y) / kCols + 3.0 * std::sin(y / 90.0);
        in.truth(y, x) = static_cast<float>(phi);
        in.wrapped(y, x) = static_cast<float>(WrapAngle(phi + noise(rng)));
      }
    }
    return in;
  }();
  return input;
}

// Argument i = row i of the method table (SpatialMethods(): SpatialMethod i).
void BM_UnwrapSpatial(benchmark::State& state) {
  const SpatialInput& in = Spatial();
  const SpatialMethodInfo& method = SpatialMethods()[state.range(0)];
  SpatialUnwrapOptions options;
  options.method = method.method;
  state.SetLabel(method.name);
  SpatialUnwrapResult r;
  for (auto _ : state) {
    r = UnwrapSpatial(in.wrapped, cv::Mat(), cv::Mat(), options);
    benchmark::DoNotOptimize(r.phase.data);
  }
  const double k0 = std::nearbyint((r.phase(0, 0) - in.truth(0, 0)) / (2 * kPi));
  long good = 0;
  for (int i = 0; i < kRows * kCols; ++i)
    good += std::nearbyint((r.phase(i) - in.truth(i)) / (2 * kPi)) == k0 ? 1 : 0;
  state.counters["correct"] = static_cast<double>(good) / (kRows * kCols);
  SetPixels(state);
}
BENCHMARK(BM_UnwrapSpatial)
    ->DenseRange(0, static_cast<int>(SpatialMethods().size()) - 1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_LocateMarker(benchmark::State& state) {
  const SpatialInput& in = Spatial();
  // Offset 100, modulation 80, a 2-px line at projector column 640 (camera ≈ projector here).
  const cv::Mat_<float> offset(kRows, kCols, 100.0f), modulation(kRows, kCols, 80.0f);
  cv::Mat_<float> marker(kRows, kCols, 20.0f);
  for (int y = 0; y < kRows; ++y) {
    for (int x = 0; x < kCols; ++x) {
      const double u = Column(x, y);
      const double cover = std::min(u + 0.5, 641.0) - std::max(u - 0.5, 639.0);
      marker(y, x) = static_cast<float>(20.0 + 160.0 * std::clamp(cover, 0.0, 1.0));
    }
  }
  const SpatialUnwrapResult relative = UnwrapSpatial(in.wrapped, cv::Mat(), cv::Mat(), {});
  const double marker_phase = 2 * kPi * 64 * 640.0 / kCols;
  AbsolutePhaseResult a;
  for (auto _ : state) {
    const std::vector<MarkerSighting> s =
        LocateMarker(marker, offset, modulation, cv::Mat(), MarkerSearch::kAlongRows);
    a = AbsoluteFromMarker(relative, s, MarkerSearch::kAlongRows, marker_phase);
    benchmark::DoNotOptimize(a.phase.data);
  }
  state.counters["decided"] = a.decided_regions;
  SetPixels(state);
}
BENCHMARK(BM_LocateMarker)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace fringe

BENCHMARK_MAIN();
