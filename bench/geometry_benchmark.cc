// Triangulation kernels at 1280×1024 on the real calibration of slmaster-mono (projector
// k3 = 3.46) and on a synthetic scanner; items/s = camera pixels/s. Accuracy (max error against
// the true surface, mm) is reported next to the runtime. The peer is the naive per-pixel
// solve: Newton iterations on the full projection model along the precomputed camera ray.
//
//   geometry_benchmark --benchmark_counters_tabular=true
#include "fringe/core/parallel.h"
#include "fringe/geometry/distortion.h"
#include "fringe/geometry/normals.h"
#include "fringe/geometry/triangulation.h"
#include "fringe/geometry/triangulation_test_util.h"
#include "fringe/io/calibration_io.h"

#include <Eigen/Geometry>
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdlib>
#include <limits>
#include <memory>
#include <vector>

namespace fringe {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The real rig of the shared capture (projector k3 = 3.46): ../shared/data/slmaster-mono.
// The captures folder is $FRINGE_SHARED_DATA_DIR when set, else the configured one; a missing
// file stops the benchmark with the error naming it.
Calibration RealCalibration() {
  const char* env = std::getenv("FRINGE_SHARED_DATA_DIR");
  const std::string dir = (env && *env) ? env : FRINGE_SHARED_DATA_DIR;
  return ReadCalibration(dir + "/slmaster-mono/calibration.json");
}

// The triangulation tests' synthetic scanner (geometry/triangulation_test_util.h): camera
// 1280×1024 f = 1400, projector 1280×800 f = 1600, 150 mm baseline, 15° about y.
Calibration SyntheticCalibration() { return testing::SyntheticColumnCalibration(); }

// A tilted plane through (0, 0, 450 mm) seen by the camera: exact rays, true points and the
// projector column each pixel sees (float, NaN off the projector).
struct Scene {
  Calibration calibration;
  cv::Mat_<cv::Vec3d> rays;
  cv::Mat_<cv::Vec3d> truth;
  cv::Mat_<float> column;
};

// The synthetic scanner with the mild projector of the built-in scenes (f = 1900 px,
// k1 = -0.03, k2 = 0.01): the degree-5 polynomial alone meets the tolerance, no Newton step.
Calibration MildCalibration() {
  Calibration c = SyntheticCalibration();
  c.projector.K << 1900.0, 0.0, 639.5, 0.0, 1900.0, 399.5, 0.0, 0.0, 1.0;
  c.projector.dist = {-0.03, 0.01, 2e-4, 1e-4, 0.0};
  return c;
}

// kind: 0 synthetic, 1 real (slmaster-mono), 2 mild projector.
const Scene& GetScene(int kind) {
  static std::unique_ptr<Scene> scenes[3];
  std::unique_ptr<Scene>& scene = scenes[kind];
  if (scene) return *scene;
  scene = std::make_unique<Scene>();
  Scene& s = *scene;
  s.calibration = kind == 1   ? RealCalibration()
                  : kind == 2 ? MildCalibration()
                              : SyntheticCalibration();
  const Calibration& c = s.calibration;
  const int h = c.camera.height, w = c.camera.width;
  s.rays.create(h, w);
  s.truth.create(h, w);
  s.column.create(h, w);
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, -0.15, -1.0).normalized();
  const double d = n.dot(Eigen::Vector3d(0, 0, 450.0));
  ParallelForRows(h, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y)
      for (int x = 0; x < w; ++x) {
        const Eigen::Vector3d r = c.camera.Ray({double(x), double(y)});
        const Eigen::Vector3d p = d / n.dot(r) * r;
        const Eigen::Vector3d pp = c.R * p + c.T;
        const Eigen::Vector2d q = c.projector.Project(pp);
        const bool inside = r.allFinite() && pp(2) > 0 && q(0) >= -0.5 &&
                            q(0) <= c.projector.width - 0.5 && q(1) >= -0.5 &&
                            q(1) <= c.projector.height - 0.5;
        s.rays(y, x) = cv::Vec3d(r(0), r(1), r(2));
        s.truth(y, x) = cv::Vec3d(p(0), p(1), p(2));
        s.column(y, x) =
            inside ? static_cast<float>(q(0)) : std::numeric_limits<float>::quiet_NaN();
      }
  });
  return s;
}

// Max |xyz - truth| over valid pixels (mm), and the fraction of input pixels made valid.
void ReportAccuracy(benchmark::State& state,
                    const Scene& s,
                    const cv::Mat_<cv::Vec3f>& xyz,
                    const cv::Mat_<uint8_t>& valid) {
  double max_error = 0;
  long inputs = 0, valid_count = 0;
  for (int y = 0; y < xyz.rows; ++y)
    for (int x = 0; x < xyz.cols; ++x) {
      inputs += std::isfinite(s.column(y, x));
      if (!valid(y, x)) continue;
      ++valid_count;
      const cv::Vec3d e = cv::Vec3d(xyz(y, x)) - s.truth(y, x);
      max_error = std::max(max_error, cv::norm(e));
    }
  state.counters["max_err_mm"] = max_error;
  state.counters["complete"] = double(valid_count) / std::max(1L, inputs);
}

// Arguments: real (1) or synthetic (0) calibration, threads.
void BM_TriangulatorConstruction(benchmark::State& state) {
  const Scene& s = GetScene(static_cast<int>(state.range(0)));
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(1));
  for (auto _ : state) {
    Triangulator tri(s.calibration, ProjectorCoordinate::kColumn);
    benchmark::DoNotOptimize(tri.summary().polynomial_pixels);
  }
  state.SetItemsProcessed(state.iterations() * s.rays.total());
}

// Arguments: scene (0 synthetic, 1 real, 2 mild projector), threads, polynomial degree,
// Newton step allowed (1: on the rows that need it) or pure polynomial.
void BM_Triangulate(benchmark::State& state) {
  const Scene& s = GetScene(static_cast<int>(state.range(0)));
  TriangulatorOptions options;
  options.polynomial_degree = static_cast<int>(state.range(2));
  options.newton_step = state.range(3) != 0;
  const Triangulator tri(s.calibration, ProjectorCoordinate::kColumn, options);
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(1));
  cv::Mat_<cv::Vec3f> xyz(s.column.size());
  cv::Mat_<uint8_t> valid(s.column.size());
  for (auto _ : state) {
    tri.Triangulate(s.column, cv::Mat_<uint8_t>(), &xyz, &valid);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * s.column.total());
  state.counters["table_MB"] = tri.summary().table_bytes / 1e6;
  state.counters["newton_px"] = double(tri.summary().newton_pixels);
  state.counters["step_rows"] = double(tri.summary().step_rows);
  ReportAccuracy(state, s, xyz, valid);
}

// The naive peer: per pixel and per frame, Newton on z along the (precomputed) camera ray with
// the full projector model and its analytic Jacobian, from z = 500 mm to |du| < 1e-6 px.
void BM_NaiveNewton(benchmark::State& state) {
  const Scene& s = GetScene(static_cast<int>(state.range(0)));
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(1));
  const Calibration& c = s.calibration;
  const internal::Distortion dist(c.projector.dist);
  cv::Mat_<cv::Vec3f> xyz(s.column.size());
  cv::Mat_<uint8_t> valid(s.column.size());
  for (auto _ : state) {
    ParallelForRows(s.column.rows, [&](int y0, int y1) {
      for (int y = y0; y < y1; ++y)
        for (int x = 0; x < s.column.cols; ++x) {
          const double u = s.column(y, x);
          const Eigen::Vector3d r(s.rays(y, x)[0], s.rays(y, x)[1], s.rays(y, x)[2]);
          const Eigen::Vector3d a = c.R * r;
          double z = 500.0;
          bool ok = std::isfinite(u);
          for (int i = 0; ok && i < 30; ++i) {
            const Eigen::Vector3d p = z * a + c.T;
            const double iz = 1.0 / p(2);
            Eigen::Matrix2d j;
            const Eigen::Vector2d d = dist.Apply(p(0) * iz, p(1) * iz, &j);
            const double f =
                c.projector.K(0, 0) * d(0) + c.projector.K(0, 1) * d(1) + c.projector.K(0, 2) - u;
            const Eigen::Vector2d dn((a(0) - p(0) * iz * a(2)) * iz,
                                     (a(1) - p(1) * iz * a(2)) * iz);
            const Eigen::Vector2d dd = j * dn;
            const double df = c.projector.K(0, 0) * dd(0) + c.projector.K(0, 1) * dd(1);
            z -= f / df;
            if (std::abs(f) < 1e-6) break;
            if (!std::isfinite(z)) ok = false;
          }
          ok = ok && z >= 1.0 && z <= 1e5;
          const double zz = ok ? z : kNaN;
          xyz(y, x) = cv::Vec3f(float(zz * r(0)), float(zz * r(1)), float(zz));
          valid(y, x) = ok;
        }
    });
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * s.column.total());
  ReportAccuracy(state, s, xyz, valid);
}

// The memory-traffic floor of Triangulate: streams the same bytes (10 float planes of the
// default table and the input in, xyz and validity out) with one add per value.
void BM_StreamFloor(benchmark::State& state) {
  const Scene& s = GetScene(1);
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  constexpr int kPlanes = 10;
  const int h = s.column.rows, w = s.column.cols;
  std::vector<float> table(size_t(kPlanes) * h * w, 1.0f);
  cv::Mat_<cv::Vec3f> xyz(h, w);
  cv::Mat_<uint8_t> valid(h, w);
  for (auto _ : state) {
    ParallelForRows(h, [&](int y0, int y1) {
      for (int y = y0; y < y1; ++y) {
        const float* in = s.column.ptr<float>(y);
        float* out = reinterpret_cast<float*>(xyz.ptr<cv::Vec3f>(y));
        uint8_t* v = valid.ptr<uint8_t>(y);
        const float* planes[kPlanes];
        for (int k = 0; k < kPlanes; ++k) planes[k] = table.data() + (size_t(k) * h + y) * w;
        for (int x = 0; x < w; ++x) {
          float sum = in[x];
          for (int k = 0; k < kPlanes; ++k) sum += planes[k][x];
          out[3 * x] = sum;
          out[3 * x + 1] = sum;
          out[3 * x + 2] = sum;
          v[x] = sum > 0;
        }
      }
    });
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * s.column.total());
  state.SetBytesProcessed(state.iterations() * s.column.total() * (4 * kPlanes + 4 + 12 + 1));
}

// The slow path with both coordinates (iterative undistortion of both rays per pixel).
void BM_TriangulateColumnRow(benchmark::State& state) {
  const Scene& s = GetScene(1);
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  const Calibration& c = s.calibration;
  cv::Mat_<float> v(s.column.size());
  for (int y = 0; y < v.rows; ++y)
    for (int x = 0; x < v.cols; ++x) {
      const cv::Vec3d p = s.truth(y, x);
      v(y, x) = float(c.projector.Project(c.R * Eigen::Vector3d(p[0], p[1], p[2]) + c.T)(1));
    }
  cv::Mat_<cv::Vec3f> xyz;
  cv::Mat_<uint8_t> valid;
  for (auto _ : state) {
    TriangulateColumnRow(c, s.column, v, cv::Mat_<uint8_t>(), &xyz, &valid);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * s.column.total());
  ReportAccuracy(state, s, xyz, valid);
}

void BM_ComputeMapNormals(benchmark::State& state) {
  const Scene& s = GetScene(1);
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  cv::Mat_<cv::Vec3f> xyz;
  s.truth.convertTo(xyz, CV_32FC3);
  cv::Mat_<cv::Vec3f> normals(xyz.size());
  for (auto _ : state) {
    ComputeMapNormals(xyz, &normals);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * xyz.total());
}

BENCHMARK(BM_TriangulatorConstruction)
    ->ArgNames({"real", "threads"})
    ->Args({1, 2})
    ->Args({0, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_Triangulate)
    ->ArgNames({"scene", "threads", "degree", "step"})
    ->Args({1, 1, 5, 1})
    ->Args({1, 2, 5, 1})
    ->Args({1, 2, 14, 0})
    ->Args({0, 2, 5, 1})
    ->Args({0, 2, 12, 0})
    ->Args({2, 2, 5, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_NaiveNewton)
    ->ArgNames({"real", "threads"})
    ->Args({1, 1})
    ->Args({1, 2})
    ->Args({0, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_StreamFloor)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_TriangulateColumnRow)
    ->ArgName("threads")
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_ComputeMapNormals)
    ->ArgName("threads")
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace fringe

BENCHMARK_MAIN();
