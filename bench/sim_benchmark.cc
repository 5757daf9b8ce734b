// Virtual scanner throughput on the built-in demo scene (1280×1024 camera): tracing the
// static geometry once, and shading one pattern image from the cached hits. items/s =
// camera pixels/s; time per iteration = ms per image (shading) or per trace.
#include "fringe/pattern/pattern.h"
#include "fringe/sim/scene.h"
#include "fringe/sim/simulator.h"

#include <benchmark/benchmark.h>

#include <numbers>
#include <vector>

namespace fringe {
namespace {

const Scene& DemoScene(int bits, double sigma) {
  static Scene scenes[2][2];
  static bool made[2][2] = {};
  const int i = bits == 16, j = sigma > 0.0;
  if (!made[i][j]) {
    scenes[i][j] = MakeBuiltInScene("demo");
    scenes[i][j].sensor.bit_depth = bits;
    scenes[i][j].sensor.noise_sigma_dn = sigma;
    if (bits == 16) scenes[i][j].illumination.projector_dn *= 256.0;
    made[i][j] = true;
  }
  return scenes[i][j];
}

const TracedScene& DemoTrace(int bits, double sigma) {
  static TracedScene traced[2][2];
  static bool made[2][2] = {};
  const int i = bits == 16, j = sigma > 0.0;
  if (!made[i][j]) {
    traced[i][j] = TraceScene(DemoScene(bits, sigma));
    made[i][j] = true;
  }
  return traced[i][j];
}

void BM_TraceDemo(benchmark::State& state) {
  const Scene& scene = DemoScene(8, 1.0);
  for (auto _ : state) {
    TracedScene traced = TraceScene(scene);
    benchmark::DoNotOptimize(traced.projector_dn.data);
  }
  const int pixels = scene.calibration.camera.width * scene.calibration.camera.height;
  state.SetItemsProcessed(state.iterations() * pixels);
}
BENCHMARK(BM_TraceDemo)->Unit(benchmark::kMillisecond)->UseRealTime();

// Args: pattern (0 sinusoid, 1 gray, 2 flat), bit depth, noise (0 off, 1 σ = 1 DN).
void BM_ShadeDemo(benchmark::State& state) {
  const int bits = static_cast<int>(state.range(1));
  const double sigma = state.range(2) ? 1.0 : 0.0;
  const TracedScene& traced = DemoTrace(bits, sigma);
  PatternSpec pattern = PatternSpec::Flat(1.0);
  if (state.range(0) == 0) pattern = PatternSpec::Sinusoid(Axis::kX, 64.0, std::numbers::pi / 2);
  if (state.range(0) == 1) pattern = PatternSpec::Gray(Axis::kX, 3, 7);
  cv::Mat image;
  int index = 0;
  for (auto _ : state) {
    ShadePattern(traced, pattern, index++, &image);
    benchmark::DoNotOptimize(image.data);
  }
  state.SetItemsProcessed(state.iterations() * traced.ambient_dn.total());
  state.SetLabel(pattern.Describe() + (bits == 16 ? " 16-bit" : " 8-bit") +
                 (sigma > 0 ? " noise" : " noise-free"));
}
BENCHMARK(BM_ShadeDemo)
    ->Args({0, 8, 1})
    ->Args({0, 8, 0})
    ->Args({0, 16, 1})
    ->Args({1, 8, 1})
    ->Args({2, 8, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// A 12-image scan (4-step × 3 frequencies): trace + shade, ms per scan.
void BM_SimulateDemo12(benchmark::State& state) {
  const Scene& scene = DemoScene(8, 1.0);
  const std::vector<PatternSpec> patterns =
      MakeSinusoidSet(Axis::kX, std::vector<double>{1.0, 8.0, 64.0}, 4);
  for (auto _ : state) {
    Simulation sim = Simulate(scene, patterns);
    benchmark::DoNotOptimize(sim.images.back().data);
  }
  const int pixels = scene.calibration.camera.width * scene.calibration.camera.height;
  state.SetItemsProcessed(state.iterations() * pixels * static_cast<long>(patterns.size()));
}
BENCHMARK(BM_SimulateDemo12)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

}  // namespace
}  // namespace fringe

BENCHMARK_MAIN();
