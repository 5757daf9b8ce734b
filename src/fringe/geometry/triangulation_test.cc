#include "fringe/geometry/triangulation.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/core/test_util.h"
#include "fringe/geometry/triangulation_test_util.h"

#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <memory>
#include <string>

namespace fringe {
namespace {

using testing::CameraRays;
using testing::Downscaled;
using testing::E;
using testing::Plane;
using testing::RotationAbout;
using testing::Scene;
using testing::Sphere;
using testing::SyntheticColumnCalibration;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();

// The stated exactness of Triangulate: |u_d(result) - u| <= 1e-4 projector px.
constexpr double kExactnessPx = 1e-4;
// Float rounding of the result relative to |X|: the xyz output (2^-24 per component, 1.7·2^-24
// as a vector) plus the float ray correction of the table (|correction| <= 0.1, so <= 1e-8 rad,
// times 1/sin(parallax) <= 10 here): 1e-7 + 1e-7, rounded up to 3e-7.
constexpr double kRelativeRounding = 3e-7;

// Row coding needs a vertical baseline: the projector 150 mm below the camera, turned 15°
// about x towards the camera axis.
Calibration SyntheticRowCalibration() {
  Calibration c = SyntheticColumnCalibration();
  const Eigen::Matrix3d cam_from_proj = RotationAbout(Eigen::Vector3d::UnitX(), 15.0);
  const Eigen::Vector3d centre(4.0, 150.0, -5.0);
  c.R = cam_from_proj.transpose();
  c.T = -c.R * centre;
  return c;
}

// ../shared/data/slmaster-mono/calibration.json, inline (geometry sits below io): camera 1280×1024,
// projector 1920×1024 with k2 = -0.66, k3 = 3.46.
Calibration RealCalibration() {
  Calibration c;
  c.camera.width = 1280;
  c.camera.height = 1024;
  c.camera.K << 1754.1123627841946, 0.0, 645.384741542759, 0.0, 1752.9027557721547,
      529.4902280989559, 0.0, 0.0, 1.0;
  c.camera.dist = {-0.07116843005138582,
                   -0.18504732992084422,
                   0.00023178169769376712,
                   0.0005540765476375295,
                   1.8431788041215542};
  c.projector.width = 1920;
  c.projector.height = 1024;
  c.projector.K << 2496.6331464214777, 0.0, 990.3216733040263, 0.0, 2495.8149904072193,
      547.0095947242822, 0.0, 0.0, 1.0;
  c.projector.dist = {-0.04249638620994965,
                      -0.6599269678957869,
                      -0.0006887353112717599,
                      0.0010583521629718045,
                      3.456627454290788};
  c.R << 0.9959240612880754, -0.009630228571037727, 0.08968011398930867, 0.010052906594322801,
      0.9999403825610722, -0.0042626743509623565, -0.08963371696226621, 0.005146845760861684,
      0.9959614986344815;
  c.T << -108.18012009065924, -5.156730311323322, -15.731733622707548;
  return c;
}

// What each camera pixel sees of a scene: the true point and its projector coordinate,
// exact (double) and as the float input of Triangulate (NaN where off the projector).
struct Truth {
  cv::Mat_<cv::Vec3d> point;
  cv::Mat_<double> coord_exact;
  cv::Mat_<float> coord;
  cv::Mat_<double> other;  // the other projector coordinate (v for columns)
  long inputs = 0;
};

Truth MakeTruth(const Calibration& c,
                ProjectorCoordinate which,
                const cv::Mat_<cv::Vec3d>& rays,
                const Scene& scene) {
  const int ci = which == ProjectorCoordinate::kColumn ? 0 : 1;
  Truth t;
  t.point.create(rays.size());
  t.coord_exact.create(rays.size());
  t.coord.create(rays.size());
  t.other.create(rays.size());
  ParallelForRows(rays.rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y)
      for (int x = 0; x < rays.cols; ++x) {
        const Eigen::Vector3d r = E(rays(y, x));
        const double z = scene(r);
        const Eigen::Vector3d p = z * r;
        const Eigen::Vector3d pp = c.R * p + c.T;
        const Eigen::Vector2d q = c.projector.Project(pp);
        const bool inside = std::isfinite(z) && z > 0 && pp(2) > 0 && q(0) >= -0.5 &&
                            q(0) <= c.projector.width - 0.5 && q(1) >= -0.5 &&
                            q(1) <= c.projector.height - 0.5;
        t.point(y, x) = cv::Vec3d(p(0), p(1), p(2));
        t.coord_exact(y, x) = inside ? q(ci) : kNaN;
        t.coord(y, x) = inside ? static_cast<float>(q(ci)) : kNaNf;
        t.other(y, x) = inside ? q(1 - ci) : kNaN;
      }
  });
  t.inputs = cv::countNonZero(t.coord == t.coord);
  return t;
}

// Depth along ray r at which the projector coordinate equals `coord` exactly (double Newton
// from z0): the oracle for the float input.
double OracleDepth(
    const Calibration& c, int ci, const Eigen::Vector3d& r, double coord, double z0) {
  auto g = [&](double z) { return c.projector.Project(c.R * (z * r) + c.T)(ci) - coord; };
  double z = z0;
  for (int i = 0; i < 30; ++i) {
    const double h = 1e-5 * z;
    const double step = g(z) * 2 * h / (g(z + h) - g(z - h));
    z -= step;
    if (std::abs(step) < 1e-13 * z) break;
  }
  return z;
}

struct Stats {
  long inputs = 0, valid = 0, violations = 0;
  double max_mm = 0, sum_sq = 0, max_ratio = 0;
  double Rms() const { return valid ? std::sqrt(sum_sq / valid) : 0.0; }
};

// Checks the triangulated map against the truth: each valid pixel within
// |dr/du|·(|u_float - u_exact| + kExactnessPx) + kRelativeRounding·|X| of the true point.
Stats Compare(const Triangulator& tri, const Truth& truth, const PointMap& map, const char* label) {
  const cv::Mat_<float> dr_du = tri.RangeDerivative(map.xyz);
  Stats s;
  for (int y = 0; y < map.xyz.rows; ++y)
    for (int x = 0; x < map.xyz.cols; ++x) {
      const bool input = std::isfinite(truth.coord(y, x));
      s.inputs += input;
      if (!map.valid(y, x)) {
        EXPECT_TRUE(std::isnan(map.xyz(y, x)[0]) && std::isnan(map.xyz(y, x)[2]));
        continue;
      }
      ++s.valid;
      if (!input) {
        ++s.violations;  // a point from no input
        continue;
      }
      const Eigen::Vector3d p = E(truth.point(y, x));
      const double error = (E(map.xyz(y, x)) - p).norm();
      const double bound =
          std::abs(dr_du(y, x)) *
              (std::abs(double(truth.coord(y, x)) - truth.coord_exact(y, x)) + kExactnessPx) +
          kRelativeRounding * p.norm();
      s.max_mm = std::max(s.max_mm, error);
      s.sum_sq += error * error;
      s.max_ratio = std::max(s.max_ratio, error / bound);
      if (!(error <= bound)) ++s.violations;
    }
  std::printf(
      "[ %-28s ] inputs %ld valid %ld (%.4f %%) error max %.2e mm RMS %.2e mm, "
      "max error/bound %.2f\n",
      label,
      s.inputs,
      s.valid,
      100.0 * s.valid / std::max(1L, s.inputs),
      s.max_mm,
      s.Rms(),
      s.max_ratio);
  return s;
}

// Every pixel whose true point is on the projector image must come back (including
// epipolar curves that only clip a corner of the image), each within its bound.
void ExpectAccurateAndComplete(const Stats& s) {
  EXPECT_EQ(s.violations, 0);
  EXPECT_EQ(s.valid, s.inputs);
  EXPECT_GT(s.inputs, 0);
}

// The full-size synthetic column scanner, built once for the suite.
class SyntheticColumnTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    calibration_ = new Calibration(SyntheticColumnCalibration());
    rays_ = new cv::Mat_<cv::Vec3d>(CameraRays(calibration_->camera));
    triangulator_ = new Triangulator(*calibration_, ProjectorCoordinate::kColumn);
  }
  static void TearDownTestSuite() {
    delete triangulator_;
    delete rays_;
    delete calibration_;
  }
  static Calibration* calibration_;
  static cv::Mat_<cv::Vec3d>* rays_;
  static Triangulator* triangulator_;
};
Calibration* SyntheticColumnTest::calibration_ = nullptr;
cv::Mat_<cv::Vec3d>* SyntheticColumnTest::rays_ = nullptr;
Triangulator* SyntheticColumnTest::triangulator_ = nullptr;

TEST_F(SyntheticColumnTest, SummaryShowsAnExactFastPath) {
  const TriangulatorSummary& s = triangulator_->summary();
  EXPECT_EQ(s.pixels, 1280 * 1024);
  EXPECT_EQ(s.polynomial_pixels + s.newton_pixels + s.unusable_pixels, s.pixels);
  EXPECT_GT(s.polynomial_pixels, s.pixels / 3);  // the projector sees ~40 % of the camera view
  EXPECT_LE(s.max_fit_error_px, kExactnessPx);
  EXPECT_EQ(s.newton_pixels, 0);  // degree 5 + Newton step: every pixel on the fast path
  // 4 + degree + 1 = 10 float planes, and the row index of the (empty) Newton list.
  EXPECT_EQ(s.table_bytes, s.pixels * 10 * sizeof(float) + (1024 + 1) * sizeof(int));
  std::printf("polynomial %ld, newton %ld, unusable %ld pixels, max fit error %.2e px, %.1f MB\n",
              s.polynomial_pixels,
              s.newton_pixels,
              s.unusable_pixels,
              s.max_fit_error_px,
              s.table_bytes / 1e6);
}

TEST_F(SyntheticColumnTest, MatchesPlanesAndSpheres) {
  const struct {
    const char* name;
    Scene scene;
  } scenes[] = {
      {"plane 300 mm, tilted", Plane({0.25, -0.1, -1.0}, {0.0, 0.0, 300.0})},
      {"plane 550 mm", Plane({0.0, 0.0, -1.0}, {0.0, 0.0, 550.0})},
      {"plane 800 mm, tilted", Plane({-0.3, 0.2, -1.0}, {0.0, 0.0, 800.0})},
      {"sphere r 60 at 360 mm", Sphere({10.0, -5.0, 360.0}, 60.0)},
      {"sphere r 150 at 750 mm", Sphere({-20.0, 15.0, 750.0}, 150.0)},
  };
  for (const auto& sc : scenes) {
    SCOPED_TRACE(sc.name);
    const Truth truth = MakeTruth(*calibration_, ProjectorCoordinate::kColumn, *rays_, sc.scene);
    const PointMap map = triangulator_->Triangulate(truth.coord);
    ExpectAccurateAndComplete(Compare(*triangulator_, truth, map, sc.name));
  }
}

TEST_F(SyntheticColumnTest, ExactForTheFloatInput) {
  // Against the exact solution for the float coordinate itself, only the stated exactness and
  // the output rounding remain.
  const Truth truth = MakeTruth(
      *calibration_, ProjectorCoordinate::kColumn, *rays_, Sphere({0.0, 0.0, 600.0}, 200.0));
  const PointMap map = triangulator_->Triangulate(truth.coord);
  const cv::Mat_<float> dr_du = triangulator_->RangeDerivative(map.xyz);
  long checked = 0;
  double max_error = 0, max_ratio = 0;
  for (int y = 0; y < map.xyz.rows; y += 5)
    for (int x = 0; x < map.xyz.cols; x += 5) {
      if (!map.valid(y, x)) continue;
      const Eigen::Vector3d r = E((*rays_)(y, x));
      const double z = OracleDepth(*calibration_, 0, r, truth.coord(y, x), truth.point(y, x)[2]);
      const double error = (E(map.xyz(y, x)) - z * r).norm();
      const double bound = std::abs(dr_du(y, x)) * kExactnessPx + kRelativeRounding * z * r.norm();
      EXPECT_LE(error, bound) << "pixel " << x << ", " << y;
      max_error = std::max(max_error, error);
      max_ratio = std::max(max_ratio, error / bound);
      ++checked;
    }
  EXPECT_GT(checked, 10000);
  std::printf("vs exact solution of the float input: %ld pixels, max %.2e mm, max/bound %.2f\n",
              checked,
              max_error,
              max_ratio);
}

TEST_F(SyntheticColumnTest, RangeDerivativeMatchesFiniteDifferences) {
  const Truth truth = MakeTruth(*calibration_,
                                ProjectorCoordinate::kColumn,
                                *rays_,
                                Plane({0.2, 0.1, -1.0}, {0.0, 0.0, 500.0}));
  const PointMap map = triangulator_->Triangulate(truth.coord);
  const cv::Mat_<float> dr_du = triangulator_->RangeDerivative(map.xyz);
  // Shifted inputs for a finite difference through Triangulate itself (0.25 px steps keep the
  // float input exact).
  cv::Mat_<float> plus = truth.coord + 0.25f, minus = truth.coord - 0.25f;
  const PointMap map_plus = triangulator_->Triangulate(plus);
  const PointMap map_minus = triangulator_->Triangulate(minus);
  double max_rel_oracle = 0, max_abs_kernel = 0;
  long checked = 0;
  for (int y = 0; y < map.xyz.rows; y += 7)
    for (int x = 0; x < map.xyz.cols; x += 7) {
      if (!map.valid(y, x) || !map_plus.valid(y, x) || !map_minus.valid(y, x)) continue;
      const Eigen::Vector3d r = E((*rays_)(y, x));
      const double u = truth.coord_exact(y, x), z0 = truth.point(y, x)[2];
      constexpr double h = 1e-3;  // px
      const double fd = (OracleDepth(*calibration_, 0, r, u + h, z0) -
                         OracleDepth(*calibration_, 0, r, u - h, z0)) *
                        r.norm() / (2 * h);
      // Oracle: both sides exact to ~1e-11 mm; truncation h²·r''' negligible. The float xyz
      // where RangeDerivative is evaluated moves it by ~1e-7 relative.
      max_rel_oracle = std::max(max_rel_oracle, std::abs(dr_du(y, x) - fd) / std::abs(fd));
      // Through the kernel: output rounding 3e-7·|X| ~ 2e-4 mm over 0.5 px, truncation
      // (0.25 px)²·|r'''|/6 ~ 1e-5 mm/px.
      const double kernel_fd = (E(map_plus.xyz(y, x)).norm() - E(map_minus.xyz(y, x)).norm()) / 0.5;
      max_abs_kernel = std::max(max_abs_kernel, std::abs(dr_du(y, x) - kernel_fd));
      ++checked;
    }
  constexpr double kMaxRelativeErrorOracle = 1e-5;
  constexpr double kMaxAbsErrorKernelMmPerPx = 1e-3;
  EXPECT_GT(checked, 5000);
  EXPECT_LE(max_rel_oracle, kMaxRelativeErrorOracle);
  EXPECT_LE(max_abs_kernel, kMaxAbsErrorKernelMmPerPx);
  std::printf("dr/du vs oracle FD: max rel %.2e; vs kernel FD: max abs %.2e mm/px (%ld px)\n",
              max_rel_oracle,
              max_abs_kernel,
              checked);
  // The noise law's scale: z²/(f_p·b) at 500 mm is 500²/(1600·150) ≈ 1 mm/px.
  const double centre = std::abs(dr_du(512, 640));
  EXPECT_GT(centre, 0.6);
  EXPECT_LT(centre, 1.6);
}

TEST_F(SyntheticColumnTest, CoordinatesOutsideTheProjectorAreInvalid) {
  const Truth truth = MakeTruth(*calibration_,
                                ProjectorCoordinate::kColumn,
                                *rays_,
                                Plane({0.0, 0.0, -1.0}, {0.0, 0.0, 560.0}));
  cv::Mat_<float> coord = truth.coord.clone();
  long outside_u = 0, outside_v = 0;
  for (int y = 0; y < coord.rows; ++y)
    for (int x = 0; x < coord.cols; ++x) {
      if ((x + y) % 3 == 0) {
        coord(y, x) = (x % 2) ? -0.6f : calibration_->projector.width - 0.4f;
        ++outside_u;
      } else if (!std::isfinite(coord(y, x))) {
        // The true point is off the projector. Where its column still lies in [-0.5, W - 0.5]
        // (the row is outside), no point on this pixel's ray shows that column inside the
        // projector image.
        const Eigen::Vector3d pp = calibration_->R * E(truth.point(y, x)) + calibration_->T;
        const Eigen::Vector2d q = calibration_->projector.Project(pp);
        if (pp(2) > 0 && q(0) >= 0 && q(0) <= calibration_->projector.width - 1) {
          coord(y, x) = static_cast<float>(q(0));
          ++outside_v;
        }
      }
    }
  const PointMap map = triangulator_->Triangulate(coord);
  long wrong = 0;
  for (int y = 0; y < coord.rows; ++y)
    for (int x = 0; x < coord.cols; ++x) {
      const bool should_fail = (x + y) % 3 == 0 || !std::isfinite(truth.coord(y, x));
      if (should_fail && map.valid(y, x)) ++wrong;
    }
  EXPECT_GT(outside_u, 100000);
  EXPECT_GT(outside_v, 100000);
  EXPECT_EQ(wrong, 0);
}

TEST_F(SyntheticColumnTest, NaNInputOrMaskGivesNaNAndInvalid) {
  const Truth truth = MakeTruth(*calibration_,
                                ProjectorCoordinate::kColumn,
                                *rays_,
                                Plane({0.0, 0.0, -1.0}, {0.0, 0.0, 560.0}));
  cv::Mat_<float> coord = truth.coord.clone();
  cv::Mat_<uint8_t> mask(coord.size(), 1);
  for (int y = 0; y < coord.rows; ++y)
    for (int x = 0; x < coord.cols; ++x) {
      if (x % 4 == 1) coord(y, x) = kNaNf;
      if (x % 4 == 2) coord(y, x) = std::numeric_limits<float>::infinity();
      if (x % 4 == 3) mask(y, x) = 0;
    }
  cv::Mat_<cv::Vec3f> xyz;
  cv::Mat_<uint8_t> valid;
  triangulator_->Triangulate(coord, mask, &xyz, &valid);
  long valid_count = 0;
  for (int y = 0; y < coord.rows; ++y)
    for (int x = 0; x < coord.cols; ++x) {
      if (x % 4 != 0) {
        EXPECT_EQ(valid(y, x), 0);
        EXPECT_TRUE(std::isnan(xyz(y, x)[0]) && std::isnan(xyz(y, x)[1]) &&
                    std::isnan(xyz(y, x)[2]));
      } else {
        valid_count += valid(y, x);
      }
      if (valid(y, x)) {
        EXPECT_TRUE(std::isfinite(xyz(y, x)[2]));
      }
    }
  EXPECT_GT(valid_count, 100000);
}

TEST_F(SyntheticColumnTest, WritesIntoCallerBuffers) {
  const Truth truth = MakeTruth(*calibration_,
                                ProjectorCoordinate::kColumn,
                                *rays_,
                                Plane({0.0, 0.0, -1.0}, {0.0, 0.0, 560.0}));
  cv::Mat_<cv::Vec3f> xyz(1024, 1280);
  cv::Mat_<uint8_t> valid(1024, 1280);
  const void* xyz_data = xyz.data;
  const void* valid_data = valid.data;
  triangulator_->Triangulate(truth.coord, cv::Mat_<uint8_t>(), &xyz, &valid);
  EXPECT_EQ(xyz.data, xyz_data);
  EXPECT_EQ(valid.data, valid_data);
  // Without the valid_out buffer, xyz is the same.
  cv::Mat_<cv::Vec3f> xyz2;
  triangulator_->Triangulate(truth.coord, cv::Mat_<uint8_t>(), &xyz2, nullptr);
  long differences = 0;
  for (int y = 0; y < xyz.rows; ++y)
    for (int x = 0; x < xyz.cols; ++x) {
      const bool both_nan = std::isnan(xyz(y, x)[2]) && std::isnan(xyz2(y, x)[2]);
      differences += !both_nan && xyz(y, x) != xyz2(y, x);
    }
  EXPECT_EQ(differences, 0);
  // A wrongly sized buffer is replaced.
  cv::Mat_<cv::Vec3f> small(10, 10);
  triangulator_->Triangulate(truth.coord, cv::Mat_<uint8_t>(), &small, nullptr);
  EXPECT_EQ(small.rows, 1024);
  EXPECT_EQ(small.cols, 1280);
}

TEST_F(SyntheticColumnTest, WrongSizesThrow) {
  const cv::Mat_<float> small(100, 100, 0.0f);
  cv::Mat_<cv::Vec3f> xyz;
  EXPECT_THROW_MSG(triangulator_->Triangulate(small, cv::Mat_<uint8_t>(), &xyz, nullptr),
                   InvalidArgumentError,
                   "Triangulate: projector_coord is 100x100, the camera 1280x1024");
  const cv::Mat_<float> coord(1024, 1280, 0.0f);
  EXPECT_THROW_MSG(
      triangulator_->Triangulate(coord, cv::Mat_<uint8_t>(5, 5, uint8_t(1)), &xyz, nullptr),
      InvalidArgumentError,
      "Triangulate: valid_in is 5x5, the camera 1280x1024");
  EXPECT_THROW_MSG(triangulator_->Triangulate(coord, cv::Mat_<uint8_t>(), nullptr, nullptr),
                   InvalidArgumentError,
                   "Triangulate: xyz");
  EXPECT_THROW_MSG(triangulator_->RangeDerivative(cv::Mat_<cv::Vec3f>(3, 4)),
                   InvalidArgumentError,
                   "RangeDerivative: xyz is 4x3, the camera 1280x1024");
}

TEST(TriangulatorTest, RowCoordinateWithVerticalBaseline) {
  const Calibration calibration = Downscaled(SyntheticRowCalibration(), 2);
  const cv::Mat_<cv::Vec3d> rays = CameraRays(calibration.camera);
  const Triangulator tri(calibration, ProjectorCoordinate::kRow);
  EXPECT_LE(tri.summary().max_fit_error_px, kExactnessPx);
  const Truth plane = MakeTruth(
      calibration, ProjectorCoordinate::kRow, rays, Plane({0.1, 0.3, -1.0}, {0.0, 0.0, 500.0}));
  ExpectAccurateAndComplete(Compare(tri, plane, tri.Triangulate(plane.coord), "row: plane"));
  const Truth sphere =
      MakeTruth(calibration, ProjectorCoordinate::kRow, rays, Sphere({15.0, 10.0, 650.0}, 180.0));
  ExpectAccurateAndComplete(Compare(tri, sphere, tri.Triangulate(sphere.coord), "row: sphere"));
}

TEST(TriangulatorTest, RealCalibrationIsExactEverywhere) {
  const Calibration calibration = RealCalibration();
  const cv::Mat_<cv::Vec3d> rays = CameraRays(calibration.camera);
  const Triangulator tri(calibration, ProjectorCoordinate::kColumn);
  const TriangulatorSummary& s = tri.summary();
  std::printf("real: polynomial %ld, newton %ld, unusable %ld, max fit error %.2e px\n",
              s.polynomial_pixels,
              s.newton_pixels,
              s.unusable_pixels,
              s.max_fit_error_px);
  EXPECT_LE(s.max_fit_error_px, kExactnessPx);
  EXPECT_GT(s.polynomial_pixels, s.pixels / 2);
  const Truth plane = MakeTruth(calibration,
                                ProjectorCoordinate::kColumn,
                                rays,
                                Plane({0.2, -0.15, -1.0}, {0.0, 0.0, 450.0}));
  ExpectAccurateAndComplete(Compare(tri, plane, tri.Triangulate(plane.coord), "real: plane"));
  const Truth sphere = MakeTruth(
      calibration, ProjectorCoordinate::kColumn, rays, Sphere({-10.0, 20.0, 400.0}, 120.0));
  ExpectAccurateAndComplete(Compare(tri, sphere, tri.Triangulate(sphere.coord), "real: sphere"));
}

TEST(TriangulatorTest, PurePolynomialAndNewtonFallbackAreExact) {
  const Calibration calibration = Downscaled(RealCalibration(), 4);
  const cv::Mat_<cv::Vec3d> rays = CameraRays(calibration.camera);
  const Truth truth = MakeTruth(
      calibration, ProjectorCoordinate::kColumn, rays, Sphere({-10.0, 20.0, 500.0}, 150.0));
  for (int degree : {3, 14}) {
    TriangulatorOptions options;
    options.polynomial_degree = degree;
    options.newton_step = false;
    const Triangulator tri(calibration, ProjectorCoordinate::kColumn, options);
    const TriangulatorSummary& s = tri.summary();
    std::printf("degree %d without step: polynomial %ld, newton %ld\n",
                degree,
                s.polynomial_pixels,
                s.newton_pixels);
    if (degree == 3) {
      EXPECT_GT(s.newton_pixels, s.polynomial_pixels);  // the fallback runs
    } else {
      EXPECT_GT(s.polynomial_pixels, 10 * s.newton_pixels);
    }
    const std::string label = "degree " + std::to_string(degree) + ", no step";
    ExpectAccurateAndComplete(Compare(tri, truth, tri.Triangulate(truth.coord), label.c_str()));
  }
}

TEST(TriangulatorTest, NewtonStepOnlyOnRowsThatNeedIt) {
  // A mild projector (the built-in scenes': f = 1900 px, k1 = -0.03, k2 = 0.01): degree 5
  // alone meets the tolerance everywhere, so no row takes the step; the real rig (k3 = 3.46)
  // needs it on some rows. Both stay exact.
  Calibration mild = Downscaled(SyntheticColumnCalibration(), 4);
  mild.projector.K << 1900.0, 0.0, 639.5, 0.0, 1900.0, 399.5, 0.0, 0.0, 1.0;
  mild.projector.dist = {-0.03, 0.01, 2e-4, 1e-4, 0.0};
  const Calibration real = Downscaled(RealCalibration(), 4);
  const cv::Mat_<cv::Vec3d> mild_rays = CameraRays(mild.camera);
  const cv::Mat_<cv::Vec3d> real_rays = CameraRays(real.camera);
  const Triangulator mild_tri(mild, ProjectorCoordinate::kColumn);
  const Triangulator real_tri(real, ProjectorCoordinate::kColumn);
  std::printf("step rows: mild %ld of %d (max fit error %.2e px), real %ld of %d (%.2e px)\n",
              mild_tri.summary().step_rows,
              mild.camera.height,
              mild_tri.summary().max_fit_error_px,
              real_tri.summary().step_rows,
              real.camera.height,
              real_tri.summary().max_fit_error_px);
  EXPECT_EQ(mild_tri.summary().step_rows, 0);
  EXPECT_GT(real_tri.summary().step_rows, 0);
  for (const Triangulator* tri : {&mild_tri, &real_tri}) {
    EXPECT_LE(tri->summary().max_fit_error_px, kExactnessPx);
    EXPECT_EQ(tri->summary().newton_pixels, 0);
  }
  const Truth mild_truth =
      MakeTruth(mild, ProjectorCoordinate::kColumn, mild_rays, Sphere({-10.0, 20.0, 500.0}, 150.0));
  ExpectAccurateAndComplete(
      Compare(mild_tri, mild_truth, mild_tri.Triangulate(mild_truth.coord), "mild, no step"));
  const Truth real_truth =
      MakeTruth(real, ProjectorCoordinate::kColumn, real_rays, Sphere({-10.0, 20.0, 500.0}, 150.0));
  ExpectAccurateAndComplete(
      Compare(real_tri, real_truth, real_tri.Triangulate(real_truth.coord), "real, step rows"));
}

TEST(TriangulatorTest, ListedPixelsMatchTheFullMap) {
  // Oracle: TriangulatePixels on a random subset (with NaN and out-of-range coordinates, and
  // the run-time Newton pixels of a degree-3 table without step) writes exactly what
  // Triangulate writes there, and nothing elsewhere.
  const Calibration calibration = Downscaled(RealCalibration(), 4);
  const cv::Mat_<cv::Vec3d> rays = CameraRays(calibration.camera);
  Truth truth = MakeTruth(
      calibration, ProjectorCoordinate::kColumn, rays, Sphere({-10.0, 20.0, 500.0}, 150.0));
  cv::RNG rng(7);
  for (int i = 0; i < 200; ++i) {
    truth.coord(rng.uniform(0, truth.coord.rows), rng.uniform(0, truth.coord.cols)) =
        rng.uniform(0, 2) == 0 ? kNaNf : 5000.0f;
  }
  for (const bool step : {true, false}) {
    TriangulatorOptions options;
    options.polynomial_degree = step ? 5 : 3;
    options.newton_step = step;
    const Triangulator tri(calibration, ProjectorCoordinate::kColumn, options);
    if (!step) {
      EXPECT_GT(tri.summary().newton_pixels, 0);
    }
    const PointMap full = tri.Triangulate(truth.coord);
    std::vector<int> indices;
    std::vector<float> coords;
    for (int index = 0; index < static_cast<int>(truth.coord.total()); ++index) {
      if (rng.uniform(0, 3) != 0) continue;
      indices.push_back(index);
      coords.push_back(truth.coord(index / truth.coord.cols, index % truth.coord.cols));
    }
    cv::Mat_<cv::Vec3f> xyz(truth.coord.size(), cv::Vec3f(-1, -1, -1));
    cv::Mat_<uint8_t> valid(truth.coord.size(), uint8_t{7});
    tri.TriangulatePixels(indices, coords, &xyz, &valid);
    std::vector<uint8_t> listed(truth.coord.total(), 0);
    for (const int index : indices) listed[index] = 1;
    long mismatches = 0, untouched_changed = 0;
    for (int index = 0; index < static_cast<int>(truth.coord.total()); ++index) {
      const int y = index / truth.coord.cols, x = index % truth.coord.cols;
      if (!listed[index]) {
        untouched_changed += valid(y, x) != 7 || xyz(y, x) != cv::Vec3f(-1, -1, -1);
        continue;
      }
      const cv::Vec3f a = xyz(y, x), b = full.xyz(y, x);
      const bool same_point = (std::isnan(a[2]) && std::isnan(b[2])) || a == b;
      mismatches += !same_point || valid(y, x) != full.valid(y, x);
    }
    EXPECT_EQ(mismatches, 0) << (step ? "degree 5 + step" : "degree 3, Newton pixels");
    EXPECT_EQ(untouched_changed, 0);
  }
  cv::Mat_<cv::Vec3f> xyz(3, 3);
  const Triangulator tri(calibration, ProjectorCoordinate::kColumn);
  const std::vector<int> one{0};
  const std::vector<float> coord{100.0f};
  EXPECT_THROW(tri.TriangulatePixels(one, coord, &xyz, nullptr), InvalidArgumentError);
  cv::Mat_<cv::Vec3f> sized(calibration.camera.height, calibration.camera.width);
  const std::vector<int> outside{calibration.camera.height * calibration.camera.width};
  EXPECT_THROW(tri.TriangulatePixels(outside, coord, &sized, nullptr), InvalidArgumentError);
}

TEST(TriangulatorTest, FullDistortionModelsAndSkewAreExact) {
  // Rational, thin-prism and tilt terms (the general Newton step) and skew on both devices.
  Calibration calibration = Downscaled(SyntheticColumnCalibration(), 4);
  calibration.camera.dist = {
      -0.25, 0.1, 1e-3, -8e-4, -0.02, 0.03, -0.01, 0.005, 1e-3, -2e-4, -8e-4, 1e-4, 0.01, -0.006};
  calibration.camera.K(0, 1) = 0.3;
  for (int terms : {8, 12, 14}) {
    calibration.projector.dist = {
        0.16, -0.3, -1.1e-3, 8e-4, 0.4, 0.02, -0.03, 0.01, -1e-3, 3e-4, 6e-4, -2e-4, -0.008, 0.012};
    calibration.projector.dist.resize(terms);
    calibration.projector.K(0, 1) = 1.2;
    const cv::Mat_<cv::Vec3d> rays = CameraRays(calibration.camera);
    const Triangulator tri(calibration, ProjectorCoordinate::kColumn);
    EXPECT_LE(tri.summary().max_fit_error_px, kExactnessPx);
    const Truth truth = MakeTruth(
        calibration, ProjectorCoordinate::kColumn, rays, Sphere({10.0, -5.0, 600.0}, 200.0));
    const std::string label = "projector " + std::to_string(terms) + " terms, skew";
    ExpectAccurateAndComplete(Compare(tri, truth, tri.Triangulate(truth.coord), label.c_str()));
  }
}

TEST(TriangulatorTest, DepthOutsideTheRangeIsInvalid) {
  const Calibration calibration = Downscaled(SyntheticColumnCalibration(), 4);
  const cv::Mat_<cv::Vec3d> rays = CameraRays(calibration.camera);
  TriangulatorOptions options;
  options.min_depth_mm = 500;
  options.max_depth_mm = 600;
  const Triangulator tri(calibration, ProjectorCoordinate::kColumn, options);
  const struct {
    double depth;
    bool valid;
  } cases[] = {{450, false}, {520, true}, {580, true}, {650, false}};
  for (const auto& c : cases) {
    const Truth truth = MakeTruth(calibration,
                                  ProjectorCoordinate::kColumn,
                                  rays,
                                  Plane({0.0, 0.0, -1.0}, {0.0, 0.0, c.depth}));
    const PointMap map = tri.Triangulate(truth.coord);
    EXPECT_GT(truth.inputs, 1000);
    if (c.valid) {
      ExpectAccurateAndComplete(Compare(tri, truth, map, "inside the depth range"));
    } else {
      EXPECT_EQ(cv::countNonZero(map.valid), 0) << c.depth << " mm";
    }
  }
}

template <typename Edit>
void ExpectInvalidCalibration(Edit edit, const std::string& message) {
  Calibration c = Downscaled(SyntheticColumnCalibration(), 8);
  edit(c);
  EXPECT_THROW_MSG(Triangulator(c, ProjectorCoordinate::kColumn), InvalidArgumentError, message);
  cv::Mat_<float> u(c.camera.height > 0 ? c.camera.height : 1, 1, 0.0f);
  cv::Mat_<cv::Vec3f> xyz;
  EXPECT_THROW_MSG(TriangulateColumnRow(c, u, u, cv::Mat_<uint8_t>(), &xyz, nullptr),
                   InvalidArgumentError,
                   message);
}

TEST(TriangulatorTest, InvalidCalibrationThrows) {
  ExpectInvalidCalibration([](Calibration& c) { c.camera.K(0, 0) = kNaN; },
                           "calibration: camera: K[0][0] (fx) must be finite and > 0 (got nan)");
  ExpectInvalidCalibration([](Calibration& c) { c.projector.K(1, 1) = -1600; },
                           "calibration: projector: K[1][1] (fy) must be finite and > 0 (got "
                           "-1600)");
  ExpectInvalidCalibration([](Calibration& c) { c.projector.K(0, 0) = 0; },
                           "calibration: projector: K[0][0] (fx) must be finite and > 0 (got 0)");
  ExpectInvalidCalibration([](Calibration& c) { c.R.col(2) = c.R.col(0); },
                           "calibration: R: not a rotation (|R^T R - I| = ");
  ExpectInvalidCalibration([](Calibration& c) { c.R.row(1) *= -1.0; },
                           "calibration: R: det = -1, expected +1 (a reflection)");
  ExpectInvalidCalibration([](Calibration& c) { c.T.setZero(); },
                           "calibration: T must be non-zero (got 0, 0, 0)");
  ExpectInvalidCalibration([](Calibration& c) { c.camera.dist.resize(3); },
                           "calibration: camera: dist: 3 terms (expected 0, 4, 5, 8, 12 or 14)");
  ExpectInvalidCalibration([](Calibration& c) { c.projector.dist.push_back(0.1); },
                           "calibration: projector: dist: 6 terms (expected 0, 4, 5, 8, 12 or "
                           "14)");
}

TEST(TriangulatorTest, InvalidOptionsThrow) {
  const Calibration c = Downscaled(SyntheticColumnCalibration(), 8);
  auto expect = [&](auto edit, const std::string& message) {
    TriangulatorOptions o;
    edit(o);
    EXPECT_THROW_MSG(
        Triangulator(c, ProjectorCoordinate::kColumn, o), InvalidArgumentError, message);
  };
  expect([](TriangulatorOptions& o) { o.min_depth_mm = 0; },
         "TriangulatorOptions: min_depth_mm must be finite and > 0 (got 0)");
  expect([](TriangulatorOptions& o) { o.max_depth_mm = 0.5; },
         "TriangulatorOptions: max_depth_mm must be finite and > min_depth_mm (got 0.5 vs 1)");
  expect([](TriangulatorOptions& o) { o.max_depth_mm = INFINITY; },
         "TriangulatorOptions: max_depth_mm must be finite and > min_depth_mm (got inf vs 1)");
  expect([](TriangulatorOptions& o) { o.polynomial_degree = 2; },
         "TriangulatorOptions: polynomial_degree must be in [3, 15] (got 2)");
  expect([](TriangulatorOptions& o) { o.tolerance_px = 0; },
         "TriangulatorOptions: tolerance_px must be finite and > 0 (got 0)");
  std::string why;
  EXPECT_TRUE(TriangulatorOptions().IsValid(&why)) << why;
}

TEST(TriangulateColumnRowTest, MatchesGroundTruth) {
  const Calibration calibration = Downscaled(SyntheticColumnCalibration(), 4);
  const cv::Mat_<cv::Vec3d> rays = CameraRays(calibration.camera);
  const Truth truth = MakeTruth(
      calibration, ProjectorCoordinate::kColumn, rays, Sphere({10.0, -5.0, 600.0}, 150.0));
  cv::Mat_<float> v(truth.other.size());
  truth.other.convertTo(v, CV_32F);
  cv::Mat_<cv::Vec3f> xyz;
  cv::Mat_<uint8_t> valid;
  TriangulateColumnRow(calibration, truth.coord, v, cv::Mat_<uint8_t>(), &xyz, &valid);
  const Triangulator tri(calibration, ProjectorCoordinate::kColumn);
  const cv::Mat_<float> dr_du = tri.RangeDerivative(xyz);
  long inputs = 0, valid_count = 0;
  double max_error = 0;
  for (int y = 0; y < xyz.rows; ++y)
    for (int x = 0; x < xyz.cols; ++x) {
      if (!std::isfinite(truth.coord(y, x))) {
        EXPECT_EQ(valid(y, x), 0);
        continue;
      }
      ++inputs;
      if (!valid(y, x)) continue;
      ++valid_count;
      const Eigen::Vector3d p = E(truth.point(y, x));
      const double error = (E(xyz(y, x)) - p).norm();
      // u rounding moves the point along the camera ray by |dr/du|·du; v rounding turns the
      // projector ray by dv/f_p, moving the least-squares point by at most |X_p|·dv/f_p.
      const double du = std::abs(double(truth.coord(y, x)) - truth.coord_exact(y, x));
      const double dv = std::abs(double(v(y, x)) - truth.other(y, x));
      const double xp = (calibration.R * p + calibration.T).norm();
      const double bound = std::abs(dr_du(y, x)) * du + xp * dv / calibration.projector.K(1, 1) +
                           kRelativeRounding * p.norm();
      EXPECT_LE(error, bound) << x << ", " << y;
      max_error = std::max(max_error, error);
    }
  EXPECT_EQ(valid_count, inputs);
  EXPECT_GT(inputs, 5000);
  std::printf("TriangulateColumnRow: %ld points, max error %.2e mm\n", valid_count, max_error);
}

TEST(TriangulateColumnRowTest, InvalidWhereOffTheProjectorOrOutOfRange) {
  const Calibration calibration = Downscaled(SyntheticColumnCalibration(), 8);
  const cv::Mat_<cv::Vec3d> rays = CameraRays(calibration.camera);
  const Truth truth = MakeTruth(
      calibration, ProjectorCoordinate::kColumn, rays, Plane({0.0, 0.0, -1.0}, {0.0, 0.0, 560.0}));
  cv::Mat_<float> u = truth.coord.clone(), v;
  truth.other.convertTo(v, CV_32F);
  cv::Mat_<uint8_t> mask(u.size(), 1);
  for (int y = 0; y < u.rows; ++y)
    for (int x = 0; x < u.cols; ++x) {
      if (x % 4 == 1) v(y, x) = calibration.projector.height - 0.4f;
      if (x % 4 == 2) u(y, x) = -0.6f;
      if (x % 4 == 3) mask(y, x) = 0;
    }
  cv::Mat_<cv::Vec3f> xyz;
  cv::Mat_<uint8_t> valid;
  TriangulateColumnRow(calibration, u, v, mask, &xyz, &valid);
  long valid_count = 0;
  for (int y = 0; y < u.rows; ++y)
    for (int x = 0; x < u.cols; ++x) {
      if (x % 4 != 0) {
        EXPECT_EQ(valid(y, x), 0);
      }
      if (!valid(y, x)) {
        EXPECT_TRUE(std::isnan(xyz(y, x)[2]));
      }
      valid_count += valid(y, x);
    }
  EXPECT_GT(valid_count, 200);
  // Outside the depth range.
  TriangulatorOptions options;
  options.max_depth_mm = 500;
  TriangulateColumnRow(calibration, truth.coord, v, cv::Mat_<uint8_t>(), &xyz, &valid, options);
  EXPECT_EQ(cv::countNonZero(valid), 0);
}

}  // namespace
}  // namespace fringe
