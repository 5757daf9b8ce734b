#include "fringe/acceptance/protocol.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/sim/scene.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <functional>

namespace fringe {
namespace {

// Directions are built from the volume's size and normalised: 1e-12 is rounding.
constexpr double kDirectionTol = 1e-12;
// Two positions "along the same direction" would have |cos| = 1; distinct ones differ by
// degrees (the closest pair here are ~15° apart), so 1 - cos(1°) is a safe separation.
constexpr double kDistinctCos = 0.99985;

MeasuringVolume Volume() {
  return ComputeMeasuringVolume(MakeBuiltInScene("vdi-sphere").calibration);
}

std::vector<ArtefactPosition> Of(const std::vector<ArtefactPosition>& all, ArtefactKind kind) {
  std::vector<ArtefactPosition> out;
  for (const ArtefactPosition& p : all) {
    if (p.kind == kind) out.push_back(p);
  }
  return out;
}

TEST(Protocol, DefaultCountsAndSizesFollowTheGuideline) {
  const MeasuringVolume volume = Volume();
  const double l0 = volume.Diagonal();
  const std::vector<ArtefactPosition> all = MakeProtocol(volume);
  ASSERT_EQ(Of(all, ArtefactKind::kSphere).size(), 10u);
  ASSERT_EQ(Of(all, ArtefactKind::kBallBar).size(), 7u);
  ASSERT_EQ(Of(all, ArtefactKind::kPlane).size(), 6u);
  for (const ArtefactPosition& p : all) {
    EXPECT_TRUE(p.InsideVolume(volume)) << p.Label();
    if (p.kind == ArtefactKind::kSphere) {
      EXPECT_GE(p.diameter_mm, 0.1 * l0);
      EXPECT_LE(p.diameter_mm, 0.2 * l0);
    } else if (p.kind == ArtefactKind::kBallBar) {
      EXPECT_GE(p.length_mm, 0.3 * l0);
      EXPECT_NEAR((p.centers[1] - p.centers[0]).norm(), p.length_mm, 1e-9);
    } else {
      EXPECT_GE(p.length_mm, 0.5 * l0);
    }
  }
}

TEST(Protocol, SpherePositionsAreDistinctInsideAndReachTheCorners) {
  const MeasuringVolume volume = Volume();
  const std::vector<ArtefactPosition> spheres = Of(MakeProtocol(volume), ArtefactKind::kSphere);
  const double r = 0.5 * spheres[0].diameter_mm;
  EXPECT_NEAR((spheres[0].centers[0] - volume.Center()).norm(), 0.0, 1e-9);
  for (size_t i = 0; i < spheres.size(); ++i) {
    // Whole sphere inside: the centre at least r from every face.
    EXPECT_TRUE(volume.Contains(spheres[i].centers[0], -r + 1e-9)) << spheres[i].Label();
    for (size_t j = 0; j < i; ++j) {
      EXPECT_GT((spheres[i].centers[0] - spheres[j].centers[0]).norm(), r) << i << " " << j;
    }
  }
  // Positions 2-9 touch three faces each: the corners of the volume are probed.
  for (int i = 1; i <= 8; ++i) {
    const Eigen::Vector3d c = spheres[i].centers[0];
    for (int axis = 0; axis < 3; ++axis) {
      const double to_face = std::min(c[axis] - volume.min[axis], volume.max[axis] - c[axis]);
      EXPECT_NEAR(to_face, r, 1e-9) << spheres[i].Label();
    }
  }
}

TEST(Protocol, SevenBallBarPositionsAreDistinctAndAlongThePrescribedDirections) {
  const MeasuringVolume volume = Volume();
  const std::vector<ArtefactPosition> bars = Of(MakeProtocol(volume), ArtefactKind::kBallBar);
  ASSERT_EQ(bars.size(), 7u);
  const Eigen::Vector3d s = volume.Size();
  const Eigen::Vector3d expected[7] = {volume.BodyDiagonal(0),
                                       volume.BodyDiagonal(1),
                                       volume.BodyDiagonal(2),
                                       volume.BodyDiagonal(3),
                                       Eigen::Vector3d(s.x(), s.y(), 0.0).normalized(),
                                       Eigen::Vector3d(s.x(), 0.0, s.z()).normalized(),
                                       Eigen::Vector3d(0.0, s.y(), s.z()).normalized()};
  for (int i = 0; i < 7; ++i) {
    EXPECT_NEAR((bars[i].Direction() - expected[i]).norm(), 0.0, kDirectionTol) << i;
    // Through the centre of the volume.
    const Eigen::Vector3d mid = 0.5 * (bars[i].centers[0] + bars[i].centers[1]);
    EXPECT_NEAR((mid - volume.Center()).norm(), 0.0, 1e-9) << i;
    for (int j = 0; j < i; ++j) {
      EXPECT_LT(std::abs(bars[i].Direction().dot(bars[j].Direction())), kDistinctCos)
          << i << " " << j;
    }
  }
  // The body diagonals are parallel to the lines joining opposite corners of the volume.
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d corner_line = (volume.Corner(7 - i) - volume.Corner(i)).normalized();
    EXPECT_NEAR(bars[i].Direction().dot(corner_line), 1.0, kDirectionTol);
  }
}

TEST(Protocol, PlatesFaceTheCameraInSixDistinctPoses) {
  const MeasuringVolume volume = Volume();
  const std::vector<ArtefactPosition> plates = Of(MakeProtocol(volume), ArtefactKind::kPlane);
  ASSERT_EQ(plates.size(), 6u);
  for (size_t i = 0; i < plates.size(); ++i) {
    const ArtefactPosition& p = plates[i];
    EXPECT_LT(p.normal.z(), 0.0) << p.Label();
    EXPECT_NEAR(p.normal.dot(p.length_axis), 0.0, kDirectionTol);
    EXPECT_NEAR(p.normal.norm(), 1.0, kDirectionTol);
    for (size_t j = 0; j < i; ++j) {
      const bool same = std::abs(p.normal.dot(plates[j].normal)) > kDistinctCos &&
                        std::abs(p.length_axis.dot(plates[j].length_axis)) > kDistinctCos;
      EXPECT_FALSE(same) << i << " " << j;
    }
    // The box's front face is the plate's: its centre sits half a thickness behind.
    const std::vector<Primitive> objects = p.Primitives();
    ASSERT_EQ(objects.size(), 1u);
    EXPECT_NEAR(
        (objects[0].center + 0.5 * p.thickness_mm * p.normal - p.centers[0]).norm(), 0.0, 1e-9);
    EXPECT_NEAR(objects[0].rotation.determinant(), 1.0, 1e-12);
  }
}

TEST(Protocol, CountsSelectTheFirstPositions) {
  ProtocolOptions options;
  options.sphere_positions = 3;
  options.ball_bar_positions = 0;
  options.plane_positions = 1;
  const std::vector<ArtefactPosition> all = MakeProtocol(Volume(), options);
  ASSERT_EQ(all.size(), 4u);
  EXPECT_EQ(all[2].Label(), "sphere 3");
  EXPECT_EQ(all[3].Label(), "plane 1");
}

TEST(Protocol, BadOptionsAreNamed) {
  ProtocolOptions options;
  options.sphere_positions = 0;
  options.ball_bar_positions = 0;
  options.plane_positions = 0;
  EXPECT_EQ(testing::ErrorMessage([&] { MakeProtocol(Volume(), options); }),
            "protocol: ProtocolOptions: sphere_positions, ball_bar_positions, plane_positions: "
            "all 0, at least one position is needed");
  options = {};
  options.sphere_diameter_fraction = 0.3;
  EXPECT_EQ(testing::ErrorMessage([&] { MakeProtocol(Volume(), options); }),
            "protocol: ProtocolOptions: sphere_diameter_fraction must be in [0.1, 0.2], got 0.3");
  options = {};
  options.ball_bar_positions = 8;
  EXPECT_EQ(testing::ErrorMessage([&] { MakeProtocol(Volume(), options); }),
            "protocol: ProtocolOptions: ball_bar_positions must be in [0, 7], got 8");
  options = {};
  options.ball_bar_length_fraction = 0.9;  // longer than the y-z section allows
  EXPECT_THAT(testing::ErrorMessage([&] { MakeProtocol(Volume(), options); }),
              ::testing::MatchesRegex("ball-bar [0-9]: does not fit in the .* mm measuring "
                                      "volume \\(lower ball_bar_length_fraction\\)"));
}

}  // namespace
}  // namespace fringe
