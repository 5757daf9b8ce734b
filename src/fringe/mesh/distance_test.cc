#include "fringe/mesh/distance.h"

#include "fringe/core/error.h"
#include "fringe/mesh/mesh_test_util.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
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

// Distance from p to triangle (a, b, c) the slow, obvious way: the foot of the perpendicular
// when it falls inside, else the nearest of the three edges (an oracle independent of the
// Voronoi-region test the library uses).
double BruteForceDistance(const Eigen::Vector3d& p,
                          const Eigen::Vector3d& a,
                          const Eigen::Vector3d& b,
                          const Eigen::Vector3d& c) {
  const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
  const Eigen::Vector3d foot = p - n.dot(p - a) * n;
  const auto inside = [&](const Eigen::Vector3d& u, const Eigen::Vector3d& v) {
    return (v - u).cross(foot - u).dot(n) >= 0.0;
  };
  if (inside(a, b) && inside(b, c) && inside(c, a)) return std::abs(n.dot(p - a));
  const auto segment = [&](const Eigen::Vector3d& u, const Eigen::Vector3d& v) {
    const double t = std::clamp((p - u).dot(v - u) / (v - u).squaredNorm(), 0.0, 1.0);
    return (p - (u + t * (v - u))).norm();
  };
  return std::min({segment(a, b), segment(b, c), segment(c, a)});
}

// The overload that also names each point's closest triangle: the distances are those of the
// plain function bit for bit, the named triangle is at that distance, and no triangle of the
// mesh is closer (brute force over all 1280 triangles; 1e-5 mm is float rounding at 10 mm).
TEST(DistanceTest, ClosestTrianglesAreTheClosestOfAllTriangles) {
  const SurfaceMesh sphere = IcosphereMesh(10.0, 3);
  std::mt19937 rng(5);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<Eigen::Vector3f> points;
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3f d = Eigen::Vector3f(g(rng), g(rng), g(rng)).normalized();
    points.push_back((10.0f + 0.3f * g(rng)) * d);
  }
  std::vector<float> distances;
  std::vector<int> triangles;
  SignedDistancesToMesh(points, sphere, &distances, &triangles);
  EXPECT_EQ(distances, SignedDistancesToMesh(points, sphere));
  ASSERT_EQ(triangles.size(), points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    ASSERT_GE(triangles[i], 0);
    ASSERT_LT(triangles[i], static_cast<int>(sphere.triangles.size()));
    const Eigen::Vector3d p = points[i].cast<double>();
    const auto distance_to = [&](int t) {
      const Eigen::Vector3i& f = sphere.triangles[t];
      return BruteForceDistance(p,
                                sphere.vertices[f(0)].cast<double>(),
                                sphere.vertices[f(1)].cast<double>(),
                                sphere.vertices[f(2)].cast<double>());
    };
    double best = HUGE_VAL;
    for (int t = 0; t < static_cast<int>(sphere.triangles.size()); ++t) {
      best = std::min(best, distance_to(t));
    }
    EXPECT_NEAR(distance_to(triangles[i]), std::abs(distances[i]), 1e-5) << "point " << i;
    EXPECT_NEAR(std::abs(distances[i]), best, 1e-5) << "point " << i;
  }
  // Either output may be left out.
  std::vector<int> only_triangles;
  SignedDistancesToMesh(points, sphere, nullptr, &only_triangles);
  EXPECT_EQ(only_triangles, triangles);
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
