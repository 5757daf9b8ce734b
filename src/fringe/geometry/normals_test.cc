#include "fringe/geometry/normals.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/geometry/triangulation_test_util.h"

#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>

namespace fringe {
namespace {

using testing::CameraRays;
using testing::Downscaled;
using testing::E;
using testing::Plane;
using testing::Scene;
using testing::Sphere;
using testing::SyntheticColumnCalibration;

constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();

// An organized map of the surface seen by the camera (float, like a triangulated map).
cv::Mat_<cv::Vec3f> SurfaceMap(const cv::Mat_<cv::Vec3d>& rays, const Scene& scene) {
  cv::Mat_<cv::Vec3f> xyz(rays.size());
  for (int y = 0; y < rays.rows; ++y)
    for (int x = 0; x < rays.cols; ++x) {
      const Eigen::Vector3d p = scene(E(rays(y, x))) * E(rays(y, x));
      xyz(y, x) = cv::Vec3f(float(p(0)), float(p(1)), float(p(2)));
    }
  return xyz;
}

TEST(ComputeMapNormalsTest, PlaneAndSphere) {
  const Calibration calibration = Downscaled(SyntheticColumnCalibration(), 4);
  const cv::Mat_<cv::Vec3d> rays = CameraRays(calibration.camera);
  const Eigen::Vector3d plane_normal = Eigen::Vector3d(0.3, -0.2, -1.0).normalized();
  const Eigen::Vector3d centre(10.0, -5.0, 500.0);
  constexpr double radius = 150.0;
  struct Case {
    const char* name;
    Scene scene;
    std::function<Eigen::Vector3d(const Eigen::Vector3d&)> normal;
    double curvature;  // 1/mm
  };
  const Case cases[] = {
      {"plane",
       Plane(plane_normal, {0.0, 0.0, 500.0}),
       [&](const Eigen::Vector3d&) { return plane_normal; },
       0.0},
      {"sphere",
       Sphere(centre, radius),
       [&](const Eigen::Vector3d& p) { return Eigen::Vector3d((p - centre) / radius); },
       1.0 / radius},
  };
  for (const Case& c : cases) {
    const cv::Mat_<cv::Vec3f> xyz = SurfaceMap(rays, c.scene);
    const cv::Mat_<cv::Vec3f> normals = ComputeMapNormals(xyz);
    double max_angle = 0, max_ratio = 0;
    long count = 0;
    for (int y = 0; y < xyz.rows; ++y)
      for (int x = 0; x < xyz.cols; ++x) {
        const bool border = x == 0 || y == 0 || x == xyz.cols - 1 || y == xyz.rows - 1;
        const bool neighbours =
            std::isfinite(xyz(y, x)[2]) &&
            (border || (std::isfinite(xyz(y, x - 1)[2]) && std::isfinite(xyz(y, x + 1)[2]) &&
                        std::isfinite(xyz(y - 1, x)[2]) && std::isfinite(xyz(y + 1, x)[2])));
        if (border || !neighbours) {
          EXPECT_TRUE(std::isnan(normals(y, x)[0])) << c.name << " " << x << ", " << y;
          continue;
        }
        const Eigen::Vector3d n = E(normals(y, x)), p = E(xyz(y, x));
        EXPECT_NEAR(n.norm(), 1.0, 1e-6);
        EXPECT_LT(n.dot(p), 0.0);  // towards the camera
        const Eigen::Vector3d truth = c.normal(p);
        // On a circle of curvature k the chord between neighbours h- and h+ away is parallel
        // to the tangent at the middle of the arc, k·(h+ - h-)/2 from the tangent here
        // (central differences on a perspective grid are uneven towards the limb), plus
        // second-order terms ~(k·h)²; 0 on a plane. Float xyz (3e-5 mm over ~3 mm baselines)
        // adds 1e-5.
        const double k = c.curvature;
        auto gap = [&](int dx, int dy) { return E(xyz(y + dy, x + dx) - xyz(y, x)).norm(); };
        const double hx = std::max(gap(1, 0), gap(-1, 0)), hy = std::max(gap(0, 1), gap(0, -1));
        // The cross product of chords at angle g amplifies their errors by up to 1/sin g.
        const Eigen::Vector3d cx = E(xyz(y, x + 1) - xyz(y, x - 1));
        const Eigen::Vector3d cy = E(xyz(y + 1, x) - xyz(y - 1, x));
        const double sin_g = cx.cross(cy).norm() / (cx.norm() * cy.norm());
        const double bound =
            0.5 * k * (std::abs(gap(1, 0) - gap(-1, 0)) + std::abs(gap(0, 1) - gap(0, -1))) /
                sin_g +
            2.0 * std::pow(k * std::max(hx, hy), 2) + 1e-4;
        const double angle = std::atan2(n.cross(truth).norm(), n.dot(truth));
        EXPECT_LE(angle, bound) << c.name << " " << x << ", " << y;
        max_angle = std::max(max_angle, angle);
        max_ratio = std::max(max_ratio, angle / bound);
        ++count;
      }
    EXPECT_GT(count, 10000) << c.name;
    std::printf(
        "normals of the %s: max angle error %.2e rad (%.2f of the bound) over %ld "
        "pixels\n",
        c.name,
        max_angle,
        max_ratio,
        count);
  }
}

TEST(ComputeMapNormalsTest, MissingNeighboursGiveNaN) {
  cv::Mat_<cv::Vec3f> xyz(5, 6);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 6; ++x) xyz(y, x) = cv::Vec3f(float(x), float(y), 100.0f);
  xyz(2, 3) = cv::Vec3f(kNaNf, kNaNf, kNaNf);
  const cv::Mat_<cv::Vec3f> n = ComputeMapNormals(xyz);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 6; ++x) {
      const bool border = x == 0 || y == 0 || x == 5 || y == 4;
      const bool touches = (y == 2 && std::abs(x - 3) <= 1) || (x == 3 && std::abs(y - 2) <= 1);
      if (border || touches) {
        EXPECT_TRUE(std::isnan(n(y, x)[0])) << x << ", " << y;
      } else {
        EXPECT_NEAR(n(y, x)[2], -1.0f, 1e-6f) << x << ", " << y;
      }
    }
  const cv::Mat_<cv::Vec3f> tiny = ComputeMapNormals(cv::Mat_<cv::Vec3f>(2, 2, cv::Vec3f(0, 0, 1)));
  EXPECT_EQ(tiny.rows, 2);
  EXPECT_TRUE(std::isnan(tiny(1, 1)[0]));
  // Into a caller buffer: the same values, the buffer kept.
  cv::Mat_<cv::Vec3f> buffer(5, 6);
  const void* data = buffer.data;
  ComputeMapNormals(xyz, &buffer);
  EXPECT_EQ(buffer.data, data);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 6; ++x) {
      EXPECT_TRUE(std::isnan(n(y, x)[2]) ? std::isnan(buffer(y, x)[2]) : n(y, x) == buffer(y, x));
    }
  EXPECT_THROW_MSG(
      ComputeMapNormals(xyz, nullptr), InvalidArgumentError, "ComputeMapNormals: normals");
  cv::Mat_<cv::Vec3f> same = xyz;
  EXPECT_THROW_MSG(ComputeMapNormals(xyz, &same),
                   InvalidArgumentError,
                   "ComputeMapNormals: normals must not share xyz's buffer");
}

}  // namespace
}  // namespace fringe
