#include "fringe/sim/multiview.h"

#include "fringe/core/error.h"
#include "fringe/sim/mesh.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <utility>

namespace fringe {
namespace {

using ::testing::ThrowsMessage;

double AngleDeg(const Eigen::Matrix3d& r) { return Eigen::AngleAxisd(r).angle() * 180.0 / M_PI; }

// Camera rays that hit the posed scene land, mapped back to the world, on the unmoved
// objects: the posed scene is the same scene seen from another pose.
TEST(MultiviewSceneTest, PosedSceneIsTheSceneSeenFromThePose) {
  const Scene scene = MakeBuiltInScene("demo");
  const MultiviewPoses poses = TurntablePoses(scene, TurntableOptions{});
  for (int k : {1, 5}) {
    const Eigen::Isometry3d world_from_view = poses.world_from_view[k];
    const Scene posed = PosedScene(scene, world_from_view.inverse());
    int hits = 0;
    for (double u = -0.15; u <= 0.15; u += 0.05) {
      for (double v = -0.1; v <= 0.1; v += 0.05) {
        RayHit hit;
        const Eigen::Vector3d direction = Eigen::Vector3d(u, v, 1.0).normalized();
        if (!IntersectScene(posed.objects, Eigen::Vector3d::Zero(), direction, 0.0, 1e4, &hit)) {
          continue;
        }
        const Eigen::Vector3d world = world_from_view * hit.point;
        const Eigen::Vector3d world_origin = world_from_view.translation();
        RayHit original;
        ASSERT_TRUE(IntersectScene(
            scene.objects, world_origin, (world - world_origin).normalized(), 0.0, 1e4, &original));
        // Double-precision closed-form intersections: 1e-9 mm.
        EXPECT_LT((original.point - world).norm(), 1e-9);
        ++hits;
      }
    }
    EXPECT_GT(hits, 10);
  }
}

// The turntable turns about its axis by the nominal angles plus the drawn errors: the
// relative rotation of views j and k is their angle difference, points on the axis stay.
TEST(MultiviewSceneTest, TurntableTurnsByItsAnglesAboutItsAxis) {
  const Scene scene = MakeBuiltInScene("tooth-360");
  TurntableOptions options;
  options.views = 24;
  options.angle_error_deg = 1.0;
  options.seed = 7;
  const MultiviewPoses poses = TurntablePoses(scene, options);
  ASSERT_EQ(poses.world_from_view.size(), 24u);
  double sum2 = 0.0;
  const double e = kTurntableElevationDeg * M_PI / 180.0;
  const Eigen::Vector3d axis(0.0, -std::cos(e), -std::sin(e));
  for (int k = 0; k < 24; ++k) {
    EXPECT_DOUBLE_EQ(poses.nominal_angles_deg[k], 15.0 * k);
    const double error = poses.angles_deg[k] - poses.nominal_angles_deg[k];
    sum2 += error * error;
    const Eigen::Isometry3d relative =
        poses.world_from_view[0].inverse() * poses.world_from_view[k];
    const double expected = std::remainder(poses.angles_deg[k] - poses.angles_deg[0], 360.0);
    EXPECT_NEAR(AngleDeg(relative.linear()), std::abs(expected), 1e-9);
    EXPECT_LT(
        (poses.world_from_view[k] * (scene.Center() + 10.0 * axis) - (scene.Center() + 10.0 * axis))
            .norm(),
        1e-9);
    EXPECT_LT(AngleDeg(poses.nominal_world_from_view[k].linear().transpose() *
                       poses.world_from_view[k].linear()),
              5.0);  // 5 σ
  }
  // The sample σ of 24 draws of σ = 1°: within ±40 % (χ² with 24 dof, 3 σ).
  EXPECT_NEAR(std::sqrt(sum2 / 24.0), 1.0, 0.4);
  TurntableOptions bad;
  bad.views = 1;
  EXPECT_THAT([&] { TurntablePoses(scene, bad); },
              ThrowsMessage<InvalidArgumentError>("turntable.views must be >= 2, got 1"));
}

// The closed objects are closed: every edge is shared by exactly two triangles, and the
// enclosed volume (divergence theorem) is positive (outward normals) and of the right size.
TEST(MultiviewSceneTest, ClosedObjectsAreWatertight) {
  struct Case {
    const char* name;
    TriangleMesh mesh;
    double min_volume, max_volume;  // mm³: bounds from their ellipsoids
  };
  const Case cases[] = {
      {"molar", MakeRadialMesh(MolarRadiusMm, 20000), 500.0, 1500.0},
      {"head", MakeRadialMesh(HeadRadiusMm, 20000), 1.5e6, 3.0e6},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    std::map<std::pair<int, int>, int> edges;
    double volume = 0.0;
    for (const Eigen::Vector3i& t : c.mesh.triangles) {
      for (int i = 0; i < 3; ++i) {
        const int a = t(i), b = t((i + 1) % 3);
        ++edges[{std::min(a, b), std::max(a, b)}];
      }
      const Eigen::Vector3d p0 = c.mesh.vertices[t(0)].cast<double>();
      const Eigen::Vector3d p1 = c.mesh.vertices[t(1)].cast<double>();
      const Eigen::Vector3d p2 = c.mesh.vertices[t(2)].cast<double>();
      volume += p0.dot(p1.cross(p2)) / 6.0;
    }
    for (const auto& [edge, count] : edges) ASSERT_EQ(count, 2);
    EXPECT_GT(volume, c.min_volume);
    EXPECT_LT(volume, c.max_volume);
  }
  EXPECT_THAT([] { MakeRadialMesh([](const Eigen::Vector3d&) { return -1.0; }, 100); },
              ThrowsMessage<InvalidArgumentError>(
                  ::testing::HasSubstr("radial mesh: radius -1 at direction")));
}

// The scanner sees the whole turning object: every vertex of the closed objects, in every
// view of a turntable, projects inside the camera image.
TEST(MultiviewSceneTest, ClosedObjectsStayInTheFieldWhileTheyTurn) {
  for (const char* name : {"tooth-360", "head-360"}) {
    SCOPED_TRACE(name);
    const Scene scene = MakeBuiltInScene(name);
    const Primitive& object = scene.objects.front();
    const MultiviewPoses poses = TurntablePoses(scene, TurntableOptions{});
    const PinholeModel& camera = scene.calibration.camera;
    for (const Eigen::Isometry3d& world_from_view : poses.world_from_view) {
      const Eigen::Isometry3d cam_from_world = world_from_view.inverse();
      for (size_t i = 0; i < object.mesh->vertices.size(); i += 97) {
        const Eigen::Vector3d world =
            object.center + object.rotation * object.mesh->vertices[i].cast<double>();
        const Eigen::Vector2d px = camera.Project(cam_from_world * world);
        ASSERT_GT(px.x(), 0.0);
        ASSERT_LT(px.x(), camera.width - 1.0);
        ASSERT_GT(px.y(), 0.0);
        ASSERT_LT(px.y(), camera.height - 1.0);
      }
    }
  }
}

TEST(MultiviewSceneTest, ScannerPosesCarryTheirReportedErrors) {
  std::vector<Eigen::Isometry3d> list(3, Eigen::Isometry3d::Identity());
  list[1].translation() = Eigen::Vector3d(10.0, 0.0, 0.0);
  list[2].linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const MultiviewPoses exact = ScannerPoses(list);
  for (int k = 0; k < 3; ++k) {
    EXPECT_TRUE(exact.world_from_view[k].isApprox(list[k]));
    EXPECT_TRUE(exact.nominal_world_from_view[k].isApprox(list[k]));
  }
  const MultiviewPoses noisy = ScannerPoses(list, 0.5, 0.2, 3);
  EXPECT_FALSE(noisy.nominal_world_from_view[1].isApprox(list[1], 1e-6));
  EXPECT_THAT([&] { ScannerPoses({Eigen::Isometry3d::Identity()}); },
              ThrowsMessage<InvalidArgumentError>("scanner poses: 1 poses; at least 2"));
}

}  // namespace
}  // namespace fringe
