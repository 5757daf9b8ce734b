// Decoded images -> point map: the per-frame work of the scanner (phase of every group,
// temporal unwrapping, fringe-order repair, triangulation), for a 1280x1024 camera.
//
// The images come from the scan named by FRINGE_BENCH_SCAN (a scan.json), so a peer can be
// timed on exactly the same files; without it the built-in demo scene is simulated in
// process. items/s = camera pixels/s. The accuracy of the timed reconstruction is printed
// as counters next to the time (points, valid fraction).
#include "fringe/io/scan.h"
#include "fringe/pattern/pattern_set.h"
#include "fringe/pipeline/reconstruct.h"
#include "fringe/sim/scene.h"
#include "fringe/sim/simulator.h"

#include <benchmark/benchmark.h>

#include <cstdlib>
#include <memory>

namespace fringe {
namespace {

struct Frame {
  Calibration calibration;
  std::vector<PatternSpec> patterns;
  std::vector<cv::Mat> images;
};

Frame LoadFrame(const std::vector<double>& periods, int steps, int gray_bits) {
  Frame frame;
  if (const char* path = std::getenv("FRINGE_BENCH_SCAN")) {
    const Scan scan = LoadScan(path);
    frame.calibration = scan.calibration;
    for (const ScanImage& image : scan.manifest.images) frame.patterns.push_back(image.pattern);
    frame.images = scan.images;
    return frame;
  }
  const Scene scene = MakeBuiltInScene("demo");
  PatternSetOptions set;
  set.periods = periods;
  set.steps = steps;
  set.gray_bits = gray_bits;
  frame.patterns = MakePatternSet(set);
  frame.calibration = scene.calibration;
  frame.images = Simulate(scene, frame.patterns).images;
  return frame;
}

void Run(benchmark::State& state, const Frame& frame, bool repair) {
  ReconstructOptions options;
  options.decode.repair_fringe_orders = repair;
  const Reconstructor reconstructor(frame.calibration, frame.patterns, options);
  Reconstruction r;
  reconstructor.Reconstruct(frame.images, &r);  // sizes the buffers
  for (auto _ : state) {
    reconstructor.Reconstruct(frame.images, &r);
    benchmark::DoNotOptimize(r.xyz.data);
  }
  const double pixels = static_cast<double>(r.valid.total());
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * pixels));
  state.counters["points"] = static_cast<double>(r.summary.points);
  state.counters["valid_fraction"] = r.summary.points / pixels;
  state.counters["phase_ms"] = r.summary.times.phase_ms;
  state.counters["unwrap_ms"] = r.summary.times.unwrap_ms;
  state.counters["repair_ms"] = r.summary.times.repair_ms;
  state.counters["triangulate_ms"] = r.summary.times.triangulate_ms;
}

void BM_Reconstruct_4step_1_8_64(benchmark::State& state) {
  static const Frame frame = LoadFrame({1, 8, 64}, 4, 0);
  Run(state, frame, state.range(0) != 0);
}
BENCHMARK(BM_Reconstruct_4step_1_8_64)
    ->Arg(0)
    ->Arg(1)
    ->ArgName("majority_repair")
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_Reconstruct_12step_32_gray(benchmark::State& state) {
  if (std::getenv("FRINGE_BENCH_SCAN")) {
    state.SkipWithError("uses the built-in scene only");
    return;
  }
  static const Frame frame = LoadFrame({32}, 12, -1);
  Run(state, frame, true);
}
BENCHMARK(BM_Reconstruct_12step_32_gray)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace fringe

BENCHMARK_MAIN();
