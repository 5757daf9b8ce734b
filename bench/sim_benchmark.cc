// CPU = process CPU time (all threads): on a shared, loaded machine the wall time of a
// 2-thread kernel is inflated by other processes, while CPU/2 is what two idle cores take.
//
// Virtual scanner throughput (1280×1024 camera unless stated): tracing the static geometry
// once, and shading one pattern image from the cached hits — the analytic demo scene, the
// physically based pixel-grid projector + shot-noise sensor on the face mesh, scaling with
// samples per pixel and with mesh size (1 K – 1 M triangles), and a 12-image scan of the tooth
// with and without sub-surface scattering. items/s = camera pixels/s; time per iteration = ms
// per image (shading), per trace or per scan.
#include "fringe/pattern/pattern.h"
#include "fringe/sim/mesh.h"
#include "fringe/sim/scene.h"
#include "fringe/sim/simulator.h"

#include <benchmark/benchmark.h>

#include <map>
#include <memory>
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
BENCHMARK(BM_TraceDemo)->Unit(benchmark::kMillisecond)->UseRealTime()->MeasureProcessCPUTime();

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
    ->UseRealTime()
    ->MeasureProcessCPUTime();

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
BENCHMARK(BM_SimulateDemo12)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime()
    ->Iterations(3);

// ---- Physically based path: pixel-grid projector, physical sensor ----------------------

// The "face" scene (a 515 K-triangle mesh, 8-bit projector image on its pixel grid, 12-bit
// camera with shot + read noise) at `width` camera pixels across and `spp` samples per pixel.
const TracedScene& FaceTrace(int width, int spp) {
  static std::map<std::pair<int, int>, std::unique_ptr<TracedScene>> cache;
  auto& slot = cache[{width, spp}];
  if (!slot) {
    Scene scene = MakeBuiltInScene("face");
    if (width != scene.calibration.camera.width) scene = WithCameraWidth(scene, width);
    scene.camera.samples_per_pixel = spp;
    slot = std::make_unique<TracedScene>(TraceScene(scene));
  }
  return *slot;
}

// Args: camera width, samples per pixel. One 64-period sinusoid per iteration.
void BM_ShadeFacePixelGrid(benchmark::State& state) {
  const TracedScene& traced =
      FaceTrace(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  const PatternSpec pattern = PatternSpec::Sinusoid(Axis::kX, 64.0, std::numbers::pi / 2);
  cv::Mat image;
  int index = 0;
  for (auto _ : state) {
    ShadePattern(traced, pattern, index++, &image);
    benchmark::DoNotOptimize(image.data);
  }
  state.SetItemsProcessed(state.iterations() * traced.ambient_dn.total());
  state.SetLabel(std::to_string(traced.ambient_dn.cols) + "x" +
                 std::to_string(traced.ambient_dn.rows) + " spp " +
                 std::to_string(traced.samples_per_pixel) + " pixel-grid physical");
}
BENCHMARK(BM_ShadeFacePixelGrid)
    ->Args({1280, 1})
    ->Args({640, 1})
    ->Args({640, 4})
    ->Args({640, 16})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();

// Args: camera width, samples per pixel: tracing the face mesh (BVH built outside the loop
// by TraceScene each iteration: included).
void BM_TraceFace(benchmark::State& state) {
  Scene scene = MakeBuiltInScene("face");
  const int width = static_cast<int>(state.range(0));
  if (width != scene.calibration.camera.width) scene = WithCameraWidth(scene, width);
  scene.camera.samples_per_pixel = static_cast<int>(state.range(1));
  for (auto _ : state) {
    TracedScene traced = TraceScene(scene);
    benchmark::DoNotOptimize(traced.sample_white.data());
  }
  state.SetItemsProcessed(state.iterations() * scene.calibration.camera.width *
                          scene.calibration.camera.height);
}
BENCHMARK(BM_TraceFace)
    ->Args({1280, 1})
    ->Args({640, 1})
    ->Args({640, 4})
    ->Args({640, 16})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime()
    ->Iterations(2);

// Mesh size: a tessellated sphere of 1 K – 1 M triangles filling the demo camera's view on a
// plane, 1280×1024, pixel grid, 1 spp. Trace (BVH build included) per iteration.
Scene MeshSphereScene(int triangles) {
  Scene scene = MakeBuiltInScene("sphere");
  Primitive& p = scene.objects[0];
  const double radius = p.radius;
  p.kind = PrimitiveKind::kMesh;
  p.mesh = std::make_shared<TriangleMesh>(MakeSphereMesh(radius, triangles));
  scene.projector.sampling = PatternSampling::kPixelGrid;
  return scene;
}

void BM_TraceMeshSphere(benchmark::State& state) {
  const Scene scene = MeshSphereScene(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    TracedScene traced = TraceScene(scene);
    benchmark::DoNotOptimize(traced.sample_white.data());
  }
  state.SetItemsProcessed(state.iterations() * scene.calibration.camera.width *
                          scene.calibration.camera.height);
  state.SetLabel(std::to_string(scene.objects[0].mesh->triangles.size()) + " triangles");
}
BENCHMARK(BM_TraceMeshSphere)
    ->Arg(1000)
    ->Arg(10000)
    ->Arg(100000)
    ->Arg(1000000)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime()
    ->Iterations(2);

// Shading cost does not depend on the mesh: one sinusoid from the cached hits.
void BM_ShadeMeshSphere(benchmark::State& state) {
  const TracedScene traced = TraceScene(MeshSphereScene(static_cast<int>(state.range(0))));
  const PatternSpec pattern = PatternSpec::Sinusoid(Axis::kX, 64.0, 0.0);
  cv::Mat image;
  int index = 0;
  for (auto _ : state) {
    ShadePattern(traced, pattern, index++, &image);
    benchmark::DoNotOptimize(image.data);
  }
  state.SetItemsProcessed(state.iterations() * traced.ambient_dn.total());
}
BENCHMARK(BM_ShadeMeshSphere)
    ->Arg(1000)
    ->Arg(1000000)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();

// ---- Sub-surface scattering ---------------------------------------------------------------

// A 12-image scan (4-step × 1, 8, 64 periods) of the "tooth" scene (640×480, 185 K-triangle
// mesh, pixel grid, physical sensor), trace + shade. Arg: σ of the enamel's sub-surface
// scattering in µm at f = 0.5 (0 = opaque, the scene as built in); the kernel covers σ ≈ 3.6–5
// camera pixels at 100 µm.
void BM_SimulateTooth12(benchmark::State& state) {
  Scene scene = MakeBuiltInScene("tooth");
  const double sigma_um = static_cast<double>(state.range(0));
  if (sigma_um > 0.0) {
    scene.objects[0].subsurface_fraction = 0.5;
    scene.objects[0].subsurface_sigma_mm = sigma_um * 1e-3;
  }
  const std::vector<PatternSpec> patterns =
      MakeSinusoidSet(Axis::kX, std::vector<double>{1.0, 8.0, 64.0}, 4);
  for (auto _ : state) {
    Simulation sim = Simulate(scene, patterns);
    benchmark::DoNotOptimize(sim.images.back().data);
  }
  const int pixels = scene.calibration.camera.width * scene.calibration.camera.height;
  state.SetItemsProcessed(state.iterations() * pixels * static_cast<long>(patterns.size()));
  state.SetLabel(sigma_um > 0.0 ? "f 0.5, sigma " + std::to_string(state.range(0)) + " um"
                                : "opaque");
}
BENCHMARK(BM_SimulateTooth12)
    ->Arg(0)
    ->Arg(50)
    ->Arg(100)
    ->Arg(300)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime()
    ->Iterations(3);

}  // namespace
}  // namespace fringe

BENCHMARK_MAIN();
