#include "fringe/acceptance/volume.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/sim/scene.h"

#include <Eigen/Geometry>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <numbers>
#include <random>

namespace fringe {
namespace {

using ::testing::HasSubstr;

// The built-in VDI rig: camera at the origin, projector 110 mm to the right aimed at
// (0, 0, 350) mm (sim/scene_catalogue.cc).
Calibration Rig() { return MakeBuiltInScene("vdi-sphere").calibration; }

TEST(MeasuringVolume, WorkingDistanceIsWhereTheOpticalAxesCross) {
  // Both axes pass through the aim point exactly (principal points at the image centres,
  // where the distortion is zero): 1e-9 mm is rounding of the line-line solution.
  const MeasuringVolume volume = ComputeMeasuringVolume(Rig());
  EXPECT_NEAR(volume.working_distance_mm, 350.0, 1e-9);
  // Default depth: half the smaller camera field extent at 350 mm (1024 px / 2600 px).
  EXPECT_NEAR(volume.Size().z(), 0.5 * 1024.0 / 2600.0 * 350.0, 1e-9);
  EXPECT_NEAR(volume.Center().z(), 350.0, 1e-9);
}

TEST(MeasuringVolume, EveryPointOfTheBoxIsInBothFieldsAndTheBoxIsMaximal) {
  const Calibration rig = Rig();
  const MeasuringVolumeOptions options;
  const MeasuringVolume volume = ComputeMeasuringVolume(rig, options);
  // The camera's aspect ratio and the built-in field (~155 x 124 mm at the near face).
  EXPECT_NEAR(volume.Size().x() / volume.Size().y(), 1280.0 / 1024.0, 1e-9);
  EXPECT_GT(volume.Size().x(), 100.0);
  std::mt19937_64 rng = testing::TestRng();
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d f(unit(rng), unit(rng), unit(rng));
    const Eigen::Vector3d p = volume.min + f.cwiseProduct(volume.Size());
    ASSERT_TRUE(InsideBothFields(rig, p, options.border_margin_px)) << p.transpose();
  }
  for (int i = 0; i < 8; ++i) EXPECT_TRUE(InsideBothFields(rig, volume.Corner(i), 8.0));
  // 1 % wider laterally, some point of its edges leaves a field (with the barrel distortion
  // the limit is on an edge, not at a corner): the bisection found the largest box.
  MeasuringVolume wider = volume;
  const Eigen::Vector3d grow(0.005 * volume.Size().x(), 0.005 * volume.Size().y(), 0.0);
  wider.min -= grow;
  wider.max += grow;
  bool some_outside = false;
  for (int i = 0; i < 8; ++i) {
    for (int axis = 0; axis < 3; ++axis) {
      const Eigen::Vector3d a = wider.Corner(i), b = wider.Corner(i ^ (1 << axis));
      for (int k = 0; k <= 16; ++k) {
        some_outside |= !InsideBothFields(rig, a + (k / 16.0) * (b - a), 8.0);
      }
    }
  }
  EXPECT_TRUE(some_outside);
}

TEST(MeasuringVolume, BodyDiagonalsJoinOppositeCorners) {
  const MeasuringVolume volume = ComputeMeasuringVolume(Rig());
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d d = volume.BodyDiagonal(i);
    EXPECT_NEAR(d.norm(), 1.0, 1e-12);
    EXPECT_GT(d.z(), 0.0);  // from the near face to the far face
    const Eigen::Vector3d far = volume.Corner(i) + volume.Diagonal() * d;
    EXPECT_NEAR((far - volume.Corner(7 - i)).norm(), 0.0, 1e-9);
  }
}

TEST(MeasuringVolume, GivenDepthRangeIsKept) {
  MeasuringVolumeOptions options;
  options.near_mm = 330.0;
  options.far_mm = 370.0;
  const MeasuringVolume volume = ComputeMeasuringVolume(Rig(), options);
  EXPECT_DOUBLE_EQ(volume.min.z(), 330.0);
  EXPECT_DOUBLE_EQ(volume.max.z(), 370.0);
  EXPECT_DOUBLE_EQ(volume.working_distance_mm, 350.0);
}

TEST(MeasuringVolume, EmptyVolumesSayWhy) {
  // The projector turned half round: its axis points away from the scene.
  Calibration away = Rig();
  away.R =
      Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitY()).toRotationMatrix() * away.R;
  EXPECT_EQ(testing::ErrorMessage([&] { ComputeMeasuringVolume(away); }),
            "measuring volume is empty: the optical axes of camera and projector do not cross "
            "in front of the camera (give near_mm and far_mm)");
  // At 100-110 mm the projector (aimed at 350 mm from 110 mm aside) lights x = 45..112 mm,
  // the camera sees |x| < 25 mm: no common point.
  MeasuringVolumeOptions close;
  close.near_mm = 100.0;
  close.far_mm = 110.0;
  EXPECT_THAT(testing::ErrorMessage([&] { ComputeMeasuringVolume(Rig(), close); }),
              HasSubstr("measuring volume is empty: the centre of the depth range ("));
  EXPECT_THAT(testing::ErrorMessage([&] { ComputeMeasuringVolume(Rig(), close); }),
              HasSubstr(" mm is outside the camera's or the projector's field"));
}

TEST(MeasuringVolume, InvalidOptionsAreNamed) {
  MeasuringVolumeOptions options;
  options.near_mm = 400.0;
  options.far_mm = 300.0;
  EXPECT_EQ(testing::ErrorMessage([&] { ComputeMeasuringVolume(Rig(), options); }),
            "measuring volume: MeasuringVolumeOptions: near_mm, far_mm: expected both 0 "
            "(automatic) or 0 < near_mm < far_mm, got 400.000000 and 300.000000");
  options = {};
  options.depth_fraction = 0.0;
  EXPECT_EQ(testing::ErrorMessage([&] { ComputeMeasuringVolume(Rig(), options); }),
            "measuring volume: MeasuringVolumeOptions: depth_fraction must be in (0, 2], got "
            "0.000000");
}

}  // namespace
}  // namespace fringe
