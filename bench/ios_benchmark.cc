// The intraoral probe's per-patch budget: reconstruct one patch (12 images, 480 × 360), then
// register it against the growing model and fuse it (ios/stitch.h), on a sweep of the
// virtual probe over the built-in molar (sim/intraoral.h probe, 0.5 mm between patches).
// items/s = patches/s.
//
//   ios_benchmark --benchmark_counters_tabular=true
#include "fringe/ios/stitch.h"
#include "fringe/pattern/pattern_set.h"
#include "fringe/pipeline/reconstruct.h"
#include "fringe/sim/intraoral.h"
#include "fringe/sim/simulator.h"

#include <benchmark/benchmark.h>

namespace fringe {
namespace {

constexpr int kPatches = 24;

struct Sweep {
  Scene scene;
  std::vector<PatternSpec> patterns;
  std::vector<std::vector<cv::Mat>> images;  // per patch
  std::vector<OrganizedMap> maps;
  std::vector<cv::Mat> sigmas;
};

const Sweep& BenchSweep() {
  static const Sweep sweep = [] {
    Sweep s;
    s.scene = MakeProbeScene(IntraoralProbeOptions());
    Primitive tooth = MakeBuiltInScene("tooth").objects.at(0);
    tooth.center = Eigen::Vector3d(-6.0, 0.0, 26.0);  // crown top near the focus depth (20 mm)
    s.scene.objects.push_back(tooth);
    PatternSetOptions set;
    set.periods = {1, 8, 48};
    s.patterns = MakePatternSet(set);
    ReconstructOptions options;
    options.decode.significant_bits = s.scene.sensor.bit_depth;
    const Reconstructor reconstructor(s.scene.calibration, s.patterns, options);
    for (int k = 0; k < kPatches; ++k) {
      Scene posed = s.scene;
      posed.objects[0].center.x() += 0.5 * k;
      posed.sensor.seed = 1 + k;
      s.images.push_back(Simulate(posed, s.patterns).images);
      Reconstruction r;
      reconstructor.Reconstruct(s.images.back(), &r);
      s.maps.push_back({r.xyz.clone(), r.valid.clone(), {}, {}, {}});
      s.sigmas.push_back(PredictRangeSigma(
          reconstructor, r.xyz, r.decoded.modulation, r.decoded.summary.noise_sigma));
    }
    return s;
  }();
  return sweep;
}

void BM_IosReconstructPatch(benchmark::State& state) {
  const Sweep& s = BenchSweep();
  ReconstructOptions options;
  options.decode.significant_bits = s.scene.sensor.bit_depth;
  const Reconstructor reconstructor(s.scene.calibration, s.patterns, options);
  ReconstructionWorkspace workspace;
  Reconstruction r;
  int k = 0;
  for (auto _ : state) {
    reconstructor.Reconstruct(s.images[k], &workspace, &r);
    benchmark::DoNotOptimize(r.xyz.data);
    k = (k + 1) % kPatches;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_IosReconstructPatch)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_IosPredictSigma(benchmark::State& state) {
  const Sweep& s = BenchSweep();
  ReconstructOptions options;
  options.decode.significant_bits = s.scene.sensor.bit_depth;
  const Reconstructor reconstructor(s.scene.calibration, s.patterns, options);
  Reconstruction r;
  reconstructor.Reconstruct(s.images[0], &r);
  for (auto _ : state) {
    benchmark::DoNotOptimize(PredictRangeSigma(
        reconstructor, r.xyz, r.decoded.modulation, r.decoded.summary.noise_sigma));
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_IosPredictSigma)->Unit(benchmark::kMillisecond)->UseRealTime();

// Register + fuse, patch after patch; a new stitcher (not timed) after each sweep. The first
// patch of a sweep (no registration) is not timed either.
void StitchBench(benchmark::State& state, bool fuse) {
  const Sweep& s = BenchSweep();
  StitchOptions options;
  options.fuse = fuse;
  auto stitcher = std::make_unique<Stitcher>(s.scene.calibration.camera, options);
  int k = 0;
  double register_ms = 0.0, fuse_ms = 0.0, iterations = 0.0;
  long timed = 0;
  for (auto _ : state) {
    if (k == 0) {
      state.PauseTiming();
      stitcher = std::make_unique<Stitcher>(s.scene.calibration.camera, options);
      stitcher->AddPatch(s.maps[0], s.sigmas[0]);
      k = 1;
      state.ResumeTiming();
    }
    const PatchStatus status = stitcher->AddPatch(s.maps[k], s.sigmas[k]);
    if (!status.accepted) state.SkipWithError(status.reason.c_str());
    register_ms += status.register_ms;
    fuse_ms += status.fuse_ms;
    iterations += status.iterations;
    ++timed;
    k = (k + 1) % kPatches;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["register_ms"] = register_ms / std::max<long>(timed, 1);
  state.counters["fuse_ms"] = fuse_ms / std::max<long>(timed, 1);
  state.counters["iterations"] = iterations / std::max<long>(timed, 1);
}

void BM_IosRegisterAndFuse(benchmark::State& state) { StitchBench(state, true); }
BENCHMARK(BM_IosRegisterAndFuse)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_IosRegisterOnly(benchmark::State& state) { StitchBench(state, false); }
BENCHMARK(BM_IosRegisterOnly)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace fringe

BENCHMARK_MAIN();
