// Mesh kernels at scanner resolution: the demo scene's 1280×1024 virtual scan (reconstructed
// once at start-up), items/s = map pixels/s (triangulation, outliers, depth filters) or
// vertices/s (mesh smoothers). Open3D's own calls are the peers, in bench/mesh_peers.py.
//
//   mesh_benchmark --benchmark_counters_tabular=true
#include "fringe/mesh/organized.h"
#include "fringe/mesh/outliers.h"
#include "fringe/mesh/smooth.h"
#include "fringe/mesh/topology.h"
#include "fringe/pattern/pattern_set.h"
#include "fringe/pipeline/reconstruct.h"
#include "fringe/sim/scene.h"
#include "fringe/sim/simulator.h"

#include <benchmark/benchmark.h>

namespace fringe {
namespace {

const OrganizedMap& DemoMap() {
  static const OrganizedMap map = [] {
    const Scene scene = MakeBuiltInScene("demo");
    PatternSetOptions set;
    set.periods = {1, 8, 64};
    set.steps = 4;
    const std::vector<PatternSpec> patterns = MakePatternSet(set);
    const Simulation sim = Simulate(scene, patterns);
    Reconstruction r;
    Reconstructor(scene.calibration, patterns).Reconstruct(sim.images, &r);
    return OrganizedMap{r.xyz, r.valid, {}, {}, {}};
  }();
  return map;
}

const SurfaceMesh& DemoMesh() {
  static const SurfaceMesh mesh = TriangulateOrganizedMap(DemoMap());
  return mesh;
}

void BM_OrganizedTriangulation(benchmark::State& state) {
  const OrganizedMap& map = DemoMap();
  OrganizedTriangulationSummary summary;
  for (auto _ : state) benchmark::DoNotOptimize(TriangulateOrganizedMap(map, {}, &summary));
  state.SetItemsProcessed(state.iterations() * static_cast<long>(map.xyz.total()));
  state.counters["triangles"] = static_cast<double>(summary.triangles);
}
BENCHMARK(BM_OrganizedTriangulation)->Unit(benchmark::kMillisecond)->UseRealTime();

// A stream of frames: the mesh and the workspace reused (no page faults after the first).
void BM_OrganizedTriangulationReused(benchmark::State& state) {
  const OrganizedMap& map = DemoMap();
  SurfaceMesh mesh;
  OrganizedTriangulationWorkspace workspace;
  OrganizedTriangulationSummary summary;
  for (auto _ : state) TriangulateOrganizedMap(map, {}, &mesh, &workspace, &summary);
  state.SetItemsProcessed(state.iterations() * static_cast<long>(map.xyz.total()));
  state.counters["triangles"] = static_cast<double>(summary.triangles);
}
BENCHMARK(BM_OrganizedTriangulationReused)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_OrganizedOutliers(benchmark::State& state) {
  const OrganizedMap& map = DemoMap();
  OutlierOptions options;
  if (state.range(0) == 0) {
    options.k = static_cast<int>(state.range(1));
    options.std_ratio = 1.0;
  } else {
    options.method = OutlierMethod::kRadius;
    options.radius_mm = 0.5;
    options.min_neighbours = 2;
  }
  OutlierSummary summary;
  for (auto _ : state) benchmark::DoNotOptimize(FindOrganizedInliers(map, options, &summary));
  state.SetItemsProcessed(state.iterations() * static_cast<long>(map.xyz.total()));
  state.counters["removed"] = static_cast<double>(summary.removed);
}
BENCHMARK(BM_OrganizedOutliers)
    ->ArgNames({"radius", "k"})
    ->Args({0, 8})
    ->Args({0, 20})
    ->Args({1, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_VertexNeighbours(benchmark::State& state) {
  const SurfaceMesh& mesh = DemoMesh();
  for (auto _ : state) benchmark::DoNotOptimize(BuildVertexNeighbours(mesh));
  state.SetItemsProcessed(state.iterations() * static_cast<long>(mesh.VertexCount()));
}
BENCHMARK(BM_VertexNeighbours)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_Smooth(benchmark::State& state) {
  const SurfaceMesh& mesh = DemoMesh();
  SmoothOptions options;
  options.method = static_cast<SmoothMethod>(state.range(0));
  options.iterations = static_cast<int>(state.range(1));
  state.SetLabel(std::string(SmoothMethodName(options.method)));
  for (auto _ : state) {
    state.PauseTiming();
    SurfaceMesh copy = mesh;
    state.ResumeTiming();
    SmoothMesh(&copy, options);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<long>(mesh.VertexCount()));
}
BENCHMARK(BM_Smooth)
    ->ArgNames({"method", "iterations"})
    ->Args({static_cast<int>(SmoothMethod::kTaubin), 10})
    ->Args({static_cast<int>(SmoothMethod::kLaplacian), 10})
    ->Args({static_cast<int>(SmoothMethod::kHc), 10})
    ->Args({static_cast<int>(SmoothMethod::kBilateral), 3})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_SmoothDepth(benchmark::State& state) {
  const OrganizedMap& map = DemoMap();
  SmoothOptions options;
  options.method = static_cast<SmoothMethod>(state.range(0));
  options.iterations = 1;
  state.SetLabel(std::string(SmoothMethodName(options.method)));
  for (auto _ : state) {
    state.PauseTiming();
    cv::Mat xyz = map.xyz.clone();
    state.ResumeTiming();
    SmoothDepthMap(&xyz, map.valid, options);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<long>(map.xyz.total()));
}
BENCHMARK(BM_SmoothDepth)
    ->ArgNames({"method"})
    ->Arg(static_cast<int>(SmoothMethod::kDepthMean))
    ->Arg(static_cast<int>(SmoothMethod::kDepthMedian))
    ->Arg(static_cast<int>(SmoothMethod::kSusan))
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace fringe

BENCHMARK_MAIN();
