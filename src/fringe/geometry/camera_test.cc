#include "fringe/geometry/camera.h"

#include "fringe/core/test_util.h"
#include "fringe/geometry/distortion.h"

#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

namespace fringe {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Realistic coefficient sets with every term class, for each legal count (OpenCV order
// k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tx ty]]]]).
std::vector<double> DistortionWithTerms(int n) {
  const std::vector<double> all = {-0.21,
                                   0.11,
                                   8e-4,
                                   -6e-4,
                                   -0.03,
                                   0.05,
                                   -0.02,
                                   0.01,
                                   1.5e-3,
                                   -4e-4,
                                   -1e-3,
                                   3e-4,
                                   0.012,
                                   -0.008};
  return std::vector<double>(all.begin(), all.begin() + n);
}

PinholeModel Camera(const std::vector<double>& dist) {
  PinholeModel m;
  m.width = 1280;
  m.height = 1024;
  m.K << 1400.0, 0.0, 640.5, 0.0, 1398.0, 511.2, 0.0, 0.0, 1.0;
  m.dist = dist;
  return m;
}

// Random points in front of the device whose undistorted normalized coordinates cover the
// image (|x| <= 0.5, |y| <= 0.4) at depths 200–2000.
std::vector<Eigen::Vector3d> RandomPoints(std::mt19937_64& rng, int n) {
  std::uniform_real_distribution<double> ux(-0.5, 0.5), uy(-0.4, 0.4), uz(200.0, 2000.0);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < n; ++i) {
    const double z = uz(rng);
    points.emplace_back(ux(rng) * z, uy(rng) * z, z);
  }
  return points;
}

class ProjectVsOpenCvTest : public ::testing::TestWithParam<int> {};

TEST_P(ProjectVsOpenCvTest, MatchesProjectPoints) {
  const int terms = GetParam();
  const PinholeModel camera = Camera(DistortionWithTerms(terms));
  auto rng = testing::TestRng();
  const std::vector<Eigen::Vector3d> points = RandomPoints(rng, 2000);
  std::vector<cv::Point3d> cv_points;
  for (const auto& p : points) cv_points.emplace_back(p(0), p(1), p(2));
  cv::Mat k(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) k.at<double>(r, c) = camera.K(r, c);
  std::vector<cv::Point2d> cv_pixels;
  cv::projectPoints(cv_points,
                    cv::Vec3d(0, 0, 0),
                    cv::Vec3d(0, 0, 0),
                    k,
                    terms == 0 ? cv::Mat() : cv::Mat(camera.dist),
                    cv_pixels);
  double max_error = 0.0, sum_sq = 0.0;
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector2d pixel = camera.Project(points[i]);
    const double e = (pixel - Eigen::Vector2d(cv_pixels[i].x, cv_pixels[i].y)).norm();
    max_error = std::max(max_error, e);
    sum_sq += e * e;
  }
  // Both evaluate the same closed form in double: only rounding differs (~1e-12 px).
  constexpr double kMaxErrorPx = 1e-9;
  EXPECT_LE(max_error, kMaxErrorPx) << terms << " terms";
  RecordProperty("max_error_px", std::to_string(max_error));
  std::printf("[ %2d terms ] Project vs cv::projectPoints: max %.2e px, RMS %.2e px\n",
              terms,
              max_error,
              std::sqrt(sum_sq / points.size()));
}

INSTANTIATE_TEST_SUITE_P(AllTermCounts, ProjectVsOpenCvTest, ::testing::Values(0, 4, 5, 8, 12, 14));

class DistortionTermsTest : public ::testing::TestWithParam<int> {};

TEST_P(DistortionTermsTest, JacobianMatchesFiniteDifferences) {
  const internal::Distortion d(DistortionWithTerms(GetParam()));
  auto rng = testing::TestRng();
  std::uniform_real_distribution<double> ux(-0.5, 0.5), uy(-0.4, 0.4);
  double max_error = 0.0;
  for (int i = 0; i < 500; ++i) {
    const double x = ux(rng), y = uy(rng);
    Eigen::Matrix2d j;
    d.Apply(x, y, &j);
    constexpr double h = 1e-6;
    Eigen::Matrix2d fd;
    fd.col(0) = (d.Apply(x + h, y) - d.Apply(x - h, y)) / (2 * h);
    fd.col(1) = (d.Apply(x, y + h) - d.Apply(x, y - h)) / (2 * h);
    max_error = std::max(max_error, (j - fd).cwiseAbs().maxCoeff());
  }
  // Central differences: truncation h²·|f'''| ~ 1e-12, rounding eps/h ~ 1e-10.
  constexpr double kMaxError = 1e-8;
  EXPECT_LE(max_error, kMaxError);
}

TEST_P(DistortionTermsTest, UndistortRoundTrip) {
  const PinholeModel camera = Camera(DistortionWithTerms(GetParam()));
  auto rng = testing::TestRng();
  std::uniform_real_distribution<double> ux(-0.5, 0.5), uy(-0.4, 0.4);
  double max_residual = 0.0, max_error = 0.0;
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector2d p(ux(rng), uy(rng));
    const Eigen::Vector2d d = camera.Distort(p);
    const Eigen::Vector2d q = camera.Undistort(d);
    ASSERT_TRUE(q.allFinite()) << p.transpose();
    max_residual = std::max(max_residual, (camera.Distort(q) - d).norm());
    max_error = std::max(max_error, (q - p).norm());
  }
  // The contract of Undistort.
  constexpr double kMaxResidual = 1e-12;
  // The map is well conditioned here (|J^-1| < 2), so the point error is of the same order.
  constexpr double kMaxPointError = 1e-11;
  EXPECT_LE(max_residual, kMaxResidual);
  EXPECT_LE(max_error, kMaxPointError);
}

TEST_P(DistortionTermsTest, RayOfProjectionIsTheViewingDirection) {
  const PinholeModel camera = Camera(DistortionWithTerms(GetParam()));
  auto rng = testing::TestRng();
  double max_angle = 0.0;
  for (const Eigen::Vector3d& p : RandomPoints(rng, 1000)) {
    const Eigen::Vector3d ray = camera.Ray(camera.Project(p));
    EXPECT_EQ(ray(2), 1.0);
    max_angle = std::max(max_angle, ray.normalized().cross(p.normalized()).norm());
  }
  constexpr double kMaxAngleRad = 1e-11;  // Undistort to 1e-12 in normalized units
  EXPECT_LE(max_angle, kMaxAngleRad);
}

INSTANTIATE_TEST_SUITE_P(AllTermCounts, DistortionTermsTest, ::testing::Values(0, 4, 5, 8, 12, 14));

TEST(PinholeModelTest, UndistortMatchesOpenCvUndistortPoints) {
  const PinholeModel camera = Camera(DistortionWithTerms(5));
  cv::Mat k(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) k.at<double>(r, c) = camera.K(r, c);
  std::vector<cv::Point2d> pixels, normalized;
  for (int y = 0; y < camera.height; y += 64)
    for (int x = 0; x < camera.width; x += 64) pixels.emplace_back(x, y);
  cv::undistortPoints(pixels,
                      normalized,
                      k,
                      cv::Mat(camera.dist),
                      cv::noArray(),
                      cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT, 200, 0));
  double max_error = 0.0;
  for (size_t i = 0; i < pixels.size(); ++i) {
    const Eigen::Vector3d ray = camera.Ray({pixels[i].x, pixels[i].y});
    max_error = std::max(max_error, std::hypot(ray(0) - normalized[i].x, ray(1) - normalized[i].y));
  }
  // OpenCV's fixed-point iteration, run 200 times, converges to the same point.
  constexpr double kMaxError = 1e-10;
  EXPECT_LE(max_error, kMaxError);
}

TEST(PinholeModelTest, UndistortBeyondTheFoldIsNaN) {
  // r_d = r (1 - 0.5 r²) peaks at r_d = 0.544 (r = 0.816): larger r_d has no inverse.
  PinholeModel camera = Camera({-0.5, 0.0, 0.0, 0.0});
  EXPECT_TRUE(camera.Undistort({0.5, 0.0}).allFinite());
  EXPECT_FALSE(camera.Undistort({0.6, 0.0}).allFinite());
  EXPECT_FALSE(camera.Undistort({kNaN, 0.0}).allFinite());
}

TEST(PinholeModelTest, NoDistortionIsIdentity) {
  const PinholeModel camera = Camera({});
  EXPECT_FALSE(camera.HasDistortion());
  EXPECT_TRUE(Camera({0, 0, 0, 0, 0}).dist.size() == 5 && !Camera({0, 0, 0, 0, 0}).HasDistortion());
  EXPECT_TRUE(Camera(DistortionWithTerms(4)).HasDistortion());
  const Eigen::Vector2d p(0.3, -0.2);
  EXPECT_EQ(camera.Distort(p), p);
  EXPECT_EQ(camera.Undistort(p), p);
  const Eigen::Vector2d pixel = camera.Project({30.0, -20.0, 100.0});
  EXPECT_NEAR(pixel(0), 1400.0 * 0.3 + 640.5, 1e-12);
  EXPECT_NEAR(pixel(1), 1398.0 * -0.2 + 511.2, 1e-12);
}

TEST(PinholeModelTest, SkewEntersTheColumn) {
  PinholeModel camera = Camera({});
  camera.K(0, 1) = 2.5;
  const Eigen::Vector2d pixel = camera.Project({30.0, -20.0, 100.0});
  EXPECT_NEAR(pixel(0), 1400.0 * 0.3 + 2.5 * -0.2 + 640.5, 1e-12);
  const Eigen::Vector3d ray = camera.Ray(pixel);
  EXPECT_NEAR(ray(0), 0.3, 1e-15);
  EXPECT_NEAR(ray(1), -0.2, 1e-15);
}

TEST(PinholeModelTest, IsValidAcceptsGoodModels) {
  for (int n : {0, 4, 5, 8, 12, 14}) {
    std::string why;
    EXPECT_TRUE(Camera(DistortionWithTerms(n)).IsValid(&why)) << why;
  }
  EXPECT_TRUE(Camera({}).IsValid(nullptr));
}

// The message of IsValid for a model changed by `edit`.
template <typename Edit>
std::string WhyInvalid(Edit edit) {
  PinholeModel m = Camera(DistortionWithTerms(5));
  edit(m);
  std::string why;
  EXPECT_FALSE(m.IsValid(&why));
  EXPECT_FALSE(m.IsValid(nullptr));
  return why;
}

TEST(PinholeModelTest, IsValidNamesTheKey) {
  EXPECT_EQ(WhyInvalid([](PinholeModel& m) { m.K(0, 0) = -5; }),
            "K[0][0] (fx) must be finite and > 0 (got -5)");
  EXPECT_EQ(WhyInvalid([](PinholeModel& m) { m.K(0, 0) = 0; }),
            "K[0][0] (fx) must be finite and > 0 (got 0)");
  EXPECT_EQ(WhyInvalid([](PinholeModel& m) { m.K(1, 1) = kNaN; }),
            "K[1][1] (fy) must be finite and > 0 (got nan)");
  EXPECT_EQ(
      WhyInvalid([](PinholeModel& m) { m.K(0, 0) = std::numeric_limits<double>::infinity(); }),
      "K[0][0] (fx) must be finite and > 0 (got inf)");
  EXPECT_EQ(WhyInvalid([](PinholeModel& m) { m.K(0, 2) = kNaN; }),
            "K[0][2] (cx) must be finite (got nan)");
  EXPECT_EQ(WhyInvalid([](PinholeModel& m) { m.K(1, 2) = -INFINITY; }),
            "K[1][2] (cy) must be finite (got -inf)");
  EXPECT_EQ(WhyInvalid([](PinholeModel& m) { m.K(0, 1) = kNaN; }),
            "K[0][1] (skew) must be finite (got nan)");
  EXPECT_EQ(WhyInvalid([](PinholeModel& m) { m.K(1, 0) = 0.5; }), "K[1][0] must be 0 (got 0.5)");
  EXPECT_EQ(WhyInvalid([](PinholeModel& m) { m.K(2, 2) = 2; }),
            "K[2] must be [0, 0, 1] (got [0, 0, 2])");
  EXPECT_EQ(WhyInvalid([](PinholeModel& m) { m.dist.resize(6); }),
            "dist: 6 terms (expected 0, 4, 5, 8, 12 or 14)");
  EXPECT_EQ(WhyInvalid([](PinholeModel& m) { m.dist.resize(1); }),
            "dist: 1 terms (expected 0, 4, 5, 8, 12 or 14)");
  EXPECT_EQ(WhyInvalid([](PinholeModel& m) { m.dist[4] = kNaN; }),
            "dist[4] (k3) must be finite (got nan)");
  EXPECT_EQ(WhyInvalid([](PinholeModel& m) { m.dist[2] = INFINITY; }),
            "dist[2] (p1) must be finite (got inf)");
  EXPECT_EQ(WhyInvalid([](PinholeModel& m) { m.width = 0; }), "width must be > 0 (got 0)");
  EXPECT_EQ(WhyInvalid([](PinholeModel& m) { m.height = -3; }), "height must be > 0 (got -3)");
  EXPECT_EQ(WhyInvalid([](PinholeModel& m) {
              m.dist = DistortionWithTerms(14);
              m.dist[13] = 2.0;
            }),
            "dist[12..13] (tx, ty): tilt angles must be within (-pi/2, pi/2) rad (got 0.012, 2)");
}

Calibration GoodCalibration() {
  Calibration c;
  c.camera = Camera(DistortionWithTerms(5));
  c.projector = Camera(DistortionWithTerms(5));
  c.projector.width = 1920;
  c.R = Eigen::AngleAxisd(0.2, Eigen::Vector3d(0.1, 1.0, 0.05).normalized()).toRotationMatrix();
  c.T = Eigen::Vector3d(-150.0, 3.0, 20.0);
  return c;
}

template <typename Edit>
std::string WhyCalibrationInvalid(Edit edit) {
  Calibration c = GoodCalibration();
  edit(c);
  std::string why;
  EXPECT_FALSE(c.IsValid(&why));
  return why;
}

TEST(CalibrationTest, IsValidAcceptsAProperRotationAndBaseline) {
  std::string why;
  EXPECT_TRUE(GoodCalibration().IsValid(&why)) << why;
}

TEST(CalibrationTest, IsValidNamesTheProblem) {
  EXPECT_EQ(WhyCalibrationInvalid([](Calibration& c) { c.camera.K(0, 0) = kNaN; }),
            "camera: K[0][0] (fx) must be finite and > 0 (got nan)");
  EXPECT_EQ(WhyCalibrationInvalid([](Calibration& c) { c.projector.dist.resize(7); }),
            "projector: dist: 7 terms (expected 0, 4, 5, 8, 12 or 14)");
  EXPECT_EQ(WhyCalibrationInvalid([](Calibration& c) { c.R(1, 2) = kNaN; }),
            "R[1][2] must be finite (got nan)");
  EXPECT_EQ(WhyCalibrationInvalid([](Calibration& c) { c.T(1) = kNaN; }),
            "T must be finite (got -150, nan, 20)");
  EXPECT_EQ(WhyCalibrationInvalid([](Calibration& c) { c.T.setZero(); }),
            "T must be non-zero (got 0, 0, 0): a baseline is needed to triangulate");
  EXPECT_EQ(WhyCalibrationInvalid(
                [](Calibration& c) { c.R = Eigen::Vector3d(1.0, 1.0, -1.0).asDiagonal(); }),
            "R: det = -1, expected +1 (a reflection)");
  const std::string singular = WhyCalibrationInvalid([](Calibration& c) { c.R.setZero(); });
  EXPECT_EQ(singular.find("R: not a rotation (|R^T R - I| = 1.73205"), 0u) << singular;
  const std::string scaled = WhyCalibrationInvalid([](Calibration& c) { c.R *= 1.001; });
  EXPECT_EQ(scaled.find("R: not a rotation (|R^T R - I| = "), 0u) << scaled;
  EXPECT_NE(scaled.find("expected < 1e-6)"), std::string::npos) << scaled;
}

TEST(CalibrationTest, ProjectorCenterMapsToTheProjectorOrigin) {
  const Calibration c = GoodCalibration();
  const Eigen::Vector3d centre = c.ProjectorCenterInCamera();
  EXPECT_LE((c.R * centre + c.T).norm(), 1e-12);
}

}  // namespace
}  // namespace fringe
