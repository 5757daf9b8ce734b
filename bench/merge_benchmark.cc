// TSDF fusion kernels at scanner resolution: one 1280×1024 view (a sphere in front of a
// tilted plane, merge_test_util.h), items/s = map pixels/s. Open3D's own integration of the
// same view as a depth image is the peer, in bench/merge_peers.py.
//
//   merge_benchmark --benchmark_counters_tabular=true
#include "fringe/merge/merge_test_util.h"
#include "fringe/merge/tsdf.h"

#include <benchmark/benchmark.h>

namespace fringe {
namespace {

const MergeView& BenchView() {
  static const MergeView view = merge_test::PlaneAndSphereView({});
  return view;
}

const TsdfOptions& BenchOptions() {
  static const TsdfOptions options =
      ResolveTsdfOptions(std::span<const MergeView>(&BenchView(), 1), {});
  return options;
}

// A fresh volume per iteration: block allocation included.
void BM_TsdfIntegrateFresh(benchmark::State& state) {
  const MergeView& view = BenchView();
  TsdfReport report;
  for (auto _ : state) {
    TsdfVolume volume(BenchOptions());
    volume.Integrate(view);
    state.PauseTiming();
    report = volume.Report();
    volume = TsdfVolume(BenchOptions());  // the release is not timed.
    state.ResumeTiming();
  }
  state.SetItemsProcessed(state.iterations() * static_cast<long>(view.map.xyz.total()));
  state.counters["voxel_mm"] = report.voxel_mm;
  state.counters["blocks"] = static_cast<double>(report.blocks);
  state.counters["updated_M"] = static_cast<double>(report.updated_voxels.at(0)) * 1e-6;
}
BENCHMARK(BM_TsdfIntegrateFresh)->Unit(benchmark::kMillisecond)->UseRealTime();

// The same view again into an allocated volume: the per-voxel work alone.
void BM_TsdfIntegrateAgain(benchmark::State& state) {
  const MergeView& view = BenchView();
  TsdfVolume volume(BenchOptions());
  volume.Integrate(view);
  for (auto _ : state) volume.Integrate(view);
  state.SetItemsProcessed(state.iterations() * static_cast<long>(view.map.xyz.total()));
  state.counters["blocks"] = static_cast<double>(volume.Report().blocks);
}
BENCHMARK(BM_TsdfIntegrateAgain)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_TsdfExtract(benchmark::State& state) {
  TsdfVolume volume(BenchOptions());
  volume.Integrate(BenchView());
  TsdfReport report;
  for (auto _ : state) benchmark::DoNotOptimize(volume.ExtractMesh(&report));
  state.SetItemsProcessed(state.iterations() * report.voxels);  // voxels/s
  state.counters["vertices"] = static_cast<double>(report.vertices);
  state.counters["triangles"] = static_cast<double>(report.triangles);
}
BENCHMARK(BM_TsdfExtract)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace fringe

BENCHMARK_MAIN();
