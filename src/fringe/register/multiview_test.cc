#include "fringe/register/multiview.h"

#include "fringe/core/error.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace fringe {
namespace {

using ::testing::HasSubstr;
using ::testing::ThrowsMessage;

// A closed, star-shaped, asymmetric surface: radius 20 mm modulated by two lobes, so that
// every patch of it pins all six degrees of freedom.
double Radius(const Eigen::Vector3d& d) {
  const double theta = std::acos(std::clamp(d.z(), -1.0, 1.0));
  const double phi = std::atan2(d.y(), d.x());
  return 20.0 * (1.0 + 0.08 * std::sin(3.0 * theta) * std::cos(2.0 * phi) +
                 0.05 * std::cos(5.0 * phi + theta));
}
Eigen::Vector3d SurfacePoint(const Eigen::Vector3d& d) { return Radius(d) * d; }
// Outward normal: the gradient of |p| − r(p/|p|), by central differences.
Eigen::Vector3d SurfaceNormal(const Eigen::Vector3d& p) {
  const auto f = [](const Eigen::Vector3d& q) { return q.norm() - Radius(q.normalized()); };
  const double h = 1e-4;
  Eigen::Vector3d g;
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector3d e = Eigen::Vector3d::Zero();
    e(i) = h;
    g(i) = (f(p + e) - f(p - e)) / (2 * h);
  }
  return g.normalized();
}

// A camera 150 mm from the centre at azimuth `azimuth_deg` about the y axis, 20° up, looking
// at the centre: world_from_camera.
Eigen::Isometry3d CameraPose(double azimuth_deg) {
  const double a = azimuth_deg * M_PI / 180.0, e = 20.0 * M_PI / 180.0;
  const Eigen::Vector3d centre(
      150.0 * std::cos(e) * std::sin(a), -150.0 * std::sin(e), 150.0 * std::cos(e) * std::cos(a));
  const Eigen::Vector3d z = -centre.normalized();
  const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized();
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear().col(0) = x;
  pose.linear().col(1) = z.cross(x);
  pose.linear().col(2) = z;
  pose.translation() = centre;
  return pose;
}

// The view of the surface from `world_from_camera`: points on a Fibonacci sphere of
// directions (a per-view random rotation of it, so no two views sample the same points) that
// face the camera, in the camera frame, with noise σ along the viewing ray.
SurfaceMesh View(const Eigen::Isometry3d& world_from_camera, double sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  const Eigen::Matrix3d spin =
      Eigen::AngleAxisd(std::uniform_real_distribution<double>(0, 2 * M_PI)(rng),
                        Eigen::Vector3d::Random().normalized())
          .toRotationMatrix();
  const Eigen::Isometry3d camera_from_world = world_from_camera.inverse();
  const Eigen::Vector3d centre = world_from_camera.translation();
  SurfaceMesh view;
  const int n = 40000;
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n;
    const double r = std::sqrt(1.0 - z * z);
    const double phi = i * M_PI * (3.0 - std::sqrt(5.0));
    const Eigen::Vector3d d = spin * Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z);
    const Eigen::Vector3d p = SurfacePoint(d);
    const Eigen::Vector3d normal = SurfaceNormal(p);
    const Eigen::Vector3d to_camera = (centre - p).normalized();
    if (normal.dot(to_camera) < 0.3) continue;
    const Eigen::Vector3d noisy = p - (sigma > 0.0 ? sigma * noise(rng) : 0.0) * to_camera;
    view.vertices.push_back((camera_from_world * noisy).cast<float>());
    view.normals.push_back((camera_from_world.linear() * normal).cast<float>());
  }
  return view;
}

// RMS displacement of the view's points between two poses: how far the model moves.
double PoseErrorMm(const SurfaceMesh& view,
                   const Eigen::Isometry3d& a,
                   const Eigen::Isometry3d& b) {
  double sum2 = 0.0;
  for (const Eigen::Vector3f& v : view.vertices) {
    sum2 += (a * v.cast<double>() - b * v.cast<double>()).squaredNorm();
  }
  return std::sqrt(sum2 / static_cast<double>(view.vertices.size()));
}

struct Ring {
  std::vector<SurfaceMesh> views;
  std::vector<Eigen::Isometry3d> truth, initial;
};

// `count` views 360/count degrees apart; the initial poses are the truth with errors of ~1°
// and ~0.5 mm (a turntable with an uncalibrated axis), view 0 exact.
Ring MakeRing(int count, double sigma, unsigned seed) {
  Ring ring;
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int k = 0; k < count; ++k) {
    const Eigen::Isometry3d pose = CameraPose(360.0 * k / count);
    ring.truth.push_back(pose);
    ring.views.push_back(View(pose, sigma, seed + 17 * k));
    Eigen::Isometry3d error = Eigen::Isometry3d::Identity();
    if (k > 0) {
      error.linear() = Eigen::AngleAxisd(1.0 * M_PI / 180.0,
                                         Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized())
                           .toRotationMatrix();
      error.translation() = 0.3 * Eigen::Vector3d(g(rng), g(rng), g(rng));
    }
    ring.initial.push_back(error * pose);
  }
  return ring;
}

MultiviewOptions Options() {
  MultiviewOptions options;
  options.icp.max_correspondence_mm = 1.5;
  options.icp.max_iterations = 100;
  options.min_overlap = 0.4;  // neighbours 45° apart keep ~0.44 at the final gate
  options.icp.method = IcpMethod::kFiltered;
  return options;
}

// Noise-free views sampled differently (~0.35 mm apart): the filtered ICP's quadric residual
// removes the tangent-plane bias κd²/2 (~1e-3 mm here, which plain point-to-plane shows), and
// the pose graph adds none: every pose to 1e-3 mm (measured 1.1e-4 mm; float vertices
// at 150 mm carry 1e-5 mm).
TEST(MultiviewTest, NoiseFreeRingIsRegisteredExactly) {
  const Ring ring = MakeRing(8, 0.0, 11);
  const MultiviewRegistration r = RegisterMultiview(ring.views, ring.initial, Options());
  ASSERT_EQ(r.world_from_view.size(), 8u);
  double worst = 0.0;
  for (int k = 0; k < 8; ++k) {
    worst = std::max(worst, PoseErrorMm(ring.views[k], r.world_from_view[k], ring.truth[k]));
  }
  std::printf("noise-free ring of 8: worst pose error %.2e mm, %zu edges, closure %.2e deg\n",
              worst,
              r.edges.size(),
              r.ring_closure_deg);
  EXPECT_LT(worst, 1e-3);
  EXPECT_TRUE(r.world_from_view[0].isApprox(ring.truth[0], 1e-12));  // the reference stays
  // A ring: the odometry edges plus loop closures including the one from the last view.
  EXPECT_GE(r.edges.size(), 8u);
  EXPECT_TRUE(std::isfinite(r.ring_closure_deg));
}

// Noisy views (σ = 0.03 mm): chaining the pairwise poses around the ring accumulates their
// errors; the pose graph spreads the closure over all edges, so its worst pose error is below
// the chain's (averaged over seeds, deterministic).
TEST(MultiviewTest, PoseGraphClosesTheRingWithLessDriftThanTheChain) {
  double chain_sum = 0.0, graph_sum = 0.0;
  const int count = 12;
  for (unsigned seed : {3u, 5u, 9u}) {
    const Ring ring = MakeRing(count, 0.03, seed);
    const MultiviewRegistration r = RegisterMultiview(ring.views, ring.initial, Options());
    // The chain: view k's pose from the odometry edges alone.
    Eigen::Isometry3d chain = ring.truth[0];
    double chain_worst = 0.0, graph_worst = 0.0;
    for (int k = 1; k < count; ++k) {
      for (const ViewEdge& e : r.edges) {
        if (!e.loop_closure && e.source == k) chain = chain * e.registration.target_from_source;
      }
      chain_worst = std::max(chain_worst, PoseErrorMm(ring.views[k], chain, ring.truth[k]));
      graph_worst =
          std::max(graph_worst, PoseErrorMm(ring.views[k], r.world_from_view[k], ring.truth[k]));
    }
    std::printf(
        "seed %u: chain worst %.4f mm, pose graph worst %.4f mm, closure %.4f deg %.4f mm\n",
        seed,
        chain_worst,
        graph_worst,
        r.ring_closure_deg,
        r.ring_closure_mm);
    chain_sum += chain_worst;
    graph_sum += graph_worst;
  }
  EXPECT_LT(graph_sum, chain_sum);
}

TEST(MultiviewTest, BadInputsAreErrors) {
  const Ring ring = MakeRing(4, 0.0, 2);
  const MultiviewOptions options = Options();
  EXPECT_THAT(
      [&] {
        RegisterMultiview(
            std::span(ring.views).first(1), std::span(ring.initial).first(1), options);
      },
      ThrowsMessage<InvalidArgumentError>("multiview: 1 views; at least 2"));
  EXPECT_THAT([&] { RegisterMultiview(ring.views, std::span(ring.initial).first(3), options); },
              ThrowsMessage<InvalidArgumentError>(
                  "multiview: 3 poses for 4 views (one initial pose per view)"));
  std::vector<SurfaceMesh> with_empty = ring.views;
  with_empty[2] = SurfaceMesh{};
  EXPECT_THAT([&] { RegisterMultiview(with_empty, ring.initial, options); },
              ThrowsMessage<InvalidArgumentError>("multiview: view 2 is empty"));
  // A view whose initial pose puts it 300 mm away overlaps nothing: its odometry edges fail.
  std::vector<Eigen::Isometry3d> lost = ring.initial;
  lost[3].translation() += Eigen::Vector3d(300.0, 0.0, 0.0);
  EXPECT_THAT([&] { RegisterMultiview(ring.views, lost, options); },
              ThrowsMessage<InvalidArgumentError>(
                  HasSubstr("multiview: views 3 and 2: registration: no overlap")));
  MultiviewOptions bad = options;
  bad.min_overlap = 0.0;
  EXPECT_THAT([&] { RegisterMultiview(ring.views, ring.initial, bad); },
              ThrowsMessage<InvalidArgumentError>(
                  "multiview: min_overlap must be in (0, 1], got 0.000000"));
}

}  // namespace
}  // namespace fringe
