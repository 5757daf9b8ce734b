// EvaluateTrueness at full-arch size: a ~585 K-vertex scan (teeth at icosphere level 6 plus the
// gingiva) against a ~1.2 M-triangle reference, with the accuracy it reports beside the time.
#include "fringe/ios/arch_test_util.h"
#include "fringe/ios/evaluate.h"

#include <benchmark/benchmark.h>

#include <cmath>
#include <random>

namespace fringe {
namespace {

void BM_EvaluateTrueness(benchmark::State& state) {
  static const ios_test::SyntheticArch reference = ios_test::MakeArch(6, 0.2, 1);
  static const ios_test::SyntheticArch sampling = ios_test::MakeArch(6, 0.2, 2);
  std::mt19937_64 rng(7);
  ios_test::ScanErrors errors;
  errors.sigma_mm = 0.010;
  errors.tooth_bias_mm = 0.005;
  Eigen::Isometry3d scan_from_reference = Eigen::Isometry3d::Identity();
  scan_from_reference.linear() =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  scan_from_reference.translation() = Eigen::Vector3d(5, -3, 20);
  const SurfaceMesh scan = ios_test::MakeScan(sampling, errors, scan_from_reference, rng);
  Eigen::Isometry3d initial = scan_from_reference.inverse();
  initial.translation() += Eigen::Vector3d(0.1, -0.1, 0.15);
  const DentalReference ref = reference.Reference();
  DentalEvaluation e;
  for (auto _ : state) {
    e = EvaluateTrueness(scan, ref, initial);
    // The whole result: DoNotOptimize on the double alone changed its value in this build
    // (Debian's Google Benchmark 1.7.1, GCC 12, -O3 -march=native).
    benchmark::DoNotOptimize(e);
  }
  state.counters["scan_vertices"] = static_cast<double>(scan.vertices.size());
  state.counters["reference_triangles"] = static_cast<double>(ref.mesh.triangles.size());
  state.counters["rms_um"] = 1000.0 * e.rms_mm;
  state.counters["expected_rms_um"] = 1000.0 * std::sqrt(0.010 * 0.010 + 0.005 * 0.005 * 0.97);
  state.SetLabel(e.BriefReport());
}
BENCHMARK(BM_EvaluateTrueness)->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace
}  // namespace fringe

BENCHMARK_MAIN();
