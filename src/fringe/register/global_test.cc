#include "fringe/register/global.h"

#include "fringe/core/error.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace fringe {
namespace {

// A surface without symmetry: a tilted saddle with one off-centre dome and a ridge (mm).
double Height(double x, double y) {
  return 100.0 + 6.0 * std::exp(-((x - 6) * (x - 6) + (y + 4) * (y + 4)) / 40.0) + 0.015 * x * y +
         2.0 * std::exp(-(x + y + 8) * (x + y + 8) / 20.0) + 0.05 * x;
}

SurfaceMesh Sample(
    double x0, double y0, double w, double h, double offset, const Eigen::Isometry3d& pose) {
  SurfaceMesh cloud;
  for (double y = y0 + offset * h; y <= y0 + w; y += h) {
    for (double x = x0 + offset * h; x <= x0 + w; x += h) {
      cloud.vertices.push_back((pose * Eigen::Vector3d(x, y, Height(x, y))).cast<float>());
    }
  }
  return cloud;
}

// From 20 random poses (any rotation, translation up to 50 mm) of a view overlapping the
// target by ~75 %, global registration + ICP finds the pose to 0.001° and 0.001 mm.
TEST(GlobalRegistrationTest, FindsThePoseFromArbitraryStarts) {
  const SurfaceMesh target = Sample(-20, -20, 40, 0.4, 0.0, Eigen::Isometry3d::Identity());
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int successes = 0;
  const int trials = 20;
  for (int i = 0; i < trials; ++i) {
    Eigen::Isometry3d truth = Eigen::Isometry3d::Identity();
    // A uniformly random rotation: a normalised 4-D Gaussian as a quaternion.
    std::normal_distribution<double> g(0.0, 1.0);
    truth.linear() =
        Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized().toRotationMatrix();
    truth.translation() = Eigen::Vector3d(50 * u(rng), 50 * u(rng), 50 * u(rng));
    const SurfaceMesh source = Sample(-15, -15, 35, 0.4, 0.5, truth.inverse());
    GlobalRegistrationOptions options;
    options.voxel_mm = 1.0;
    options.seed = i + 1;
    const Registration r = RegisterGlobal(source, target, options);
    const double angle =
        Eigen::AngleAxisd(r.target_from_source.linear().transpose() * truth.linear()).angle() *
        180 / M_PI;
    const double shift = (r.target_from_source.translation() - truth.translation()).norm();
    successes += angle < 1e-3 && shift < 1e-3;
  }
  std::printf("global registration: %d of %d random starts\n", successes, trials);
  EXPECT_GE(successes, trials - 1);
}

TEST(GlobalRegistrationTest, BadOptionsAndNoOverlapAreErrors) {
  const SurfaceMesh target = Sample(-20, -20, 40, 0.5, 0.0, Eigen::Isometry3d::Identity());
  GlobalRegistrationOptions options;
  options.voxel_mm = -1.0;
  EXPECT_THAT([&] { RegisterGlobal(target, target, options); },
              ::testing::ThrowsMessage<InvalidArgumentError>(
                  "global registration: voxel_mm must be > 0, got -1.000000"));
  options = {};
  options.voxel_mm = 100.0;
  EXPECT_THAT([&] { RegisterGlobal(target, target, options); },
              ::testing::ThrowsMessage<InvalidArgumentError>(
                  ::testing::HasSubstr("fewer than 10 points after 100 mm voxels")));
}

}  // namespace
}  // namespace fringe
