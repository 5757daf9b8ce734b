#include "fringe/mesh/distance.h"

#include "fringe/core/error.h"
#include "fringe/mesh/mesh_test_util.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace fringe {
namespace {

using mesh_test::IcosphereMesh;
using ::testing::ThrowsMessage;

// Points at known signed distances from a finely tessellated sphere of radius 10 mm: the
// distance to the mesh is that to the sphere up to the tessellation's sagitta (the flat
// triangles lie inside the sphere by at most r(1 − cos(edge/(2r))): ~2e-3 mm at 5 subdivisions).
TEST(DistanceTest, SignedDistancesToASphereMeshFollowTheSphere) {
  const SurfaceMesh sphere = IcosphereMesh(10.0, 5);
  std::mt19937 rng(3);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<Eigen::Vector3f> points;
  std::vector<float> expected;
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3f d = Eigen::Vector3f(g(rng), g(rng), g(rng)).normalized();
    const float offset = 0.5f * g(rng);
    points.push_back((10.0f + offset) * d);
    expected.push_back(offset);
  }
  const std::vector<float> distances = SignedDistancesToMesh(points, sphere);
  ASSERT_EQ(distances.size(), points.size());
  for (size_t i = 0; i < points.size(); ++i) EXPECT_NEAR(distances[i], expected[i], 3e-3f);
  const DistanceSummary s = SummarizeDistances(distances);
  EXPECT_EQ(s.count, 2000);
  EXPECT_NEAR(s.rms_mm, 0.5, 0.05);  // σ = 0.5 mm, 2000 samples: ±3 %
  EXPECT_NEAR(s.mean_mm, 0.0, 0.05);
  EXPECT_GE(s.max_abs_mm, s.p95_abs_mm);
}

TEST(DistanceTest, BadInputsAreErrors) {
  const SurfaceMesh sphere = IcosphereMesh(10.0, 2);
  SurfaceMesh cloud = sphere;
  cloud.triangles.clear();
  const std::vector<Eigen::Vector3f> points = {{0, 0, 11}, {0, 0, NAN}};
  EXPECT_THAT([&] { SignedDistancesToMesh(points, cloud); },
              ThrowsMessage<InvalidArgumentError>("distances: the reference has no triangles"));
  EXPECT_THAT([&] { SignedDistancesToMesh(points, sphere); },
              ThrowsMessage<InvalidArgumentError>("distances: point 1 is not finite"));
}

}  // namespace
}  // namespace fringe
