#include "fringe/geometry/telecentric.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>

namespace fringe {
namespace {

// 320×256 camera; telecentric projector 20° off the camera axis, 10 px/mm, 100 mm away.
Calibration Rig() {
  Calibration c;
  c.camera.width = 320;
  c.camera.height = 256;
  c.camera.K << 800, 0, 159.5, 0, 800, 127.5, 0, 0, 1;
  c.camera.dist = {-0.05, 0.02, 0.0, 0.0, 0.0};
  c.projector.width = 912;
  c.projector.height = 1140;
  c.projector.K << 10.0, 0, 455.5, 0, 10.0, 569.5, 0, 0, 1;
  c.projector_lens = ProjectorLens::kTelecentric;
  c.R = Eigen::AngleAxisd(-20.0 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
  c.T = -c.R * Eigen::Vector3d(0, 0, 200);  // the field centre (0, 0, 200) maps to X_p = 0
  return c;
}

TEST(TelecentricTest, SphereAndPlaneAreExact) {
  const Calibration c = Rig();
  const TelecentricTriangulator tri(c, ProjectorCoordinate::kColumn);
  // Ground truth: a sphere r = 15 mm at 200 mm in front of a plane at 215 mm.
  const Eigen::Vector3d centre(0, 0, 200);
  cv::Mat_<float> u(c.camera.height, c.camera.width);
  cv::Mat_<cv::Vec3f> truth(u.size());
  for (int y = 0; y < u.rows; ++y) {
    for (int x = 0; x < u.cols; ++x) {
      const Eigen::Vector3d r = c.camera.Ray(Eigen::Vector2d(x, y));
      const double a = r.squaredNorm(), b = -r.dot(centre), cc = centre.squaredNorm() - 225.0;
      const double disc = b * b - a * cc;
      const double z = disc >= 0 ? (-b - std::sqrt(disc)) / a : 215.0;  // r.z = 1
      const Eigen::Vector3d p = z * r;
      truth(y, x) = cv::Vec3f(p.x(), p.y(), p.z());
      u(y, x) = static_cast<float>(ProjectTelecentric(c, p).x());
    }
  }
  const PointMap map = tri.Triangulate(u);
  double max_err = 0, sum = 0;
  long n = 0;
  for (int y = 0; y < u.rows; ++y) {
    for (int x = 0; x < u.cols; ++x) {
      ASSERT_TRUE(map.valid(y, x)) << x << "," << y;
      const double e = cv::norm(map.xyz(y, x) - truth(y, x));
      max_err = std::max(max_err, e);
      sum += e * e;
      ++n;
    }
  }
  std::printf("telecentric triangulation: max %.2e mm, RMS %.2e mm\n", max_err, std::sqrt(sum / n));
  // Float input (u ~ 500 px, eps 3e-5 px) over 10 px/mm at ~2.8 mm/mm gain: ~1e-5 mm.
  EXPECT_LE(max_err, 2e-4);
}

TEST(TelecentricTest, InvalidPixelsAndInputs) {
  const Calibration c = Rig();
  const TelecentricTriangulator tri(c, ProjectorCoordinate::kColumn);
  cv::Mat_<float> u(c.camera.height, c.camera.width, NAN);
  u(0, 0) = 2000.f;  // outside the projector
  u(1, 1) = 455.5f;
  const PointMap map = tri.Triangulate(u);
  EXPECT_EQ(map.valid(0, 0), 0);
  EXPECT_TRUE(std::isnan(map.xyz(0, 0)[0]));
  EXPECT_EQ(map.valid(2, 2), 0);
  EXPECT_EQ(map.valid(1, 1), 1);
  EXPECT_THROW_MSG(
      tri.Triangulate(cv::Mat_<float>(3, 3)), InvalidArgumentError, "expected the camera size");
  Calibration bad = c;
  bad.projector.dist = {0.1, 0, 0, 0};
  EXPECT_THROW_MSG(TelecentricTriangulator(bad, ProjectorCoordinate::kColumn),
                   InvalidArgumentError,
                   "projector.dist");
  bad = c;
  bad.projector_lens = ProjectorLens::kPinhole;
  EXPECT_THROW_MSG(TelecentricTriangulator(bad, ProjectorCoordinate::kColumn),
                   InvalidArgumentError,
                   "expected telecentric");
}

}  // namespace
}  // namespace fringe
