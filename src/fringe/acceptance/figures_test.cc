#include "fringe/acceptance/figures.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <numbers>

namespace fringe {
namespace {

// Evaluate stores points as float32 relative to the artefact's first centre: coordinates of
// <= 60 mm carry ~4e-6 mm rounding (2^-24 · 60), and the fits' sums keep that order.
// 2e-5 mm leaves a margin of five and is 1000x below a micrometre.
constexpr double kFloatTolMm = 2e-5;

ArtefactPosition Sphere(const Eigen::Vector3d& center, double diameter) {
  ArtefactPosition p;
  p.kind = ArtefactKind::kSphere;
  p.centers = {center};
  p.diameter_mm = diameter;
  return p;
}

// Directions in antipodal pairs (a Fibonacci lattice on a hemisphere, each with its
// opposite): any radial offset shared by both members of a pair leaves the best-fit centre
// where it is, by symmetry.
std::vector<Eigen::Vector3d> AntipodalDirections(int pairs) {
  std::vector<Eigen::Vector3d> directions;
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < pairs; ++i) {
    const double z = (i + 0.5) / pairs;  // upper hemisphere
    const double r = std::sqrt(1.0 - z * z);
    const Eigen::Vector3d d(r * std::cos(golden * i), r * std::sin(golden * i), z);
    directions.push_back(d);
    directions.push_back(-d);
  }
  return directions;
}

// Points of a sphere of radius `radius` whose pairs alternate between +form/2 and -form/2:
// the least-squares sphere has radius `radius` (the mean) and residuals of exactly ±form/2.
std::vector<Eigen::Vector3d> SpherePoints(const Eigen::Vector3d& center,
                                          double radius,
                                          double form,
                                          int pairs = 1000) {
  std::vector<Eigen::Vector3d> points;
  const std::vector<Eigen::Vector3d> directions = AntipodalDirections(pairs);
  for (size_t i = 0; i < directions.size(); ++i) {
    const double offset = ((i / 2) % 2 == 0 ? 0.5 : -0.5) * form;
    points.push_back(center + (radius + offset) * directions[i]);
  }
  return points;
}

TEST(Figures, SphereFormAndSizeErrorsAreReproduced) {
  const Eigen::Vector3d center(10.0, -20.0, 350.0);
  const ArtefactPosition nominal = Sphere(center, 30.0);
  // Measured 0.012 mm too large in diameter, with a 0.008 mm two-level form error.
  const std::vector<Eigen::Vector3d> points = SpherePoints(center, 15.006, 0.008);
  const PositionFigures f = MeasureArtefact(nominal, points);
  EXPECT_EQ(f.points, 2000);
  EXPECT_NEAR(f.size_mm, 0.012, kFloatTolMm);
  EXPECT_NEAR(f.form_mm, 0.008, kFloatTolMm);
  EXPECT_TRUE(std::isnan(f.spacing_mm));
  EXPECT_TRUE(std::isnan(f.flatness_mm));
  EXPECT_NEAR((f.fitted_centers[0] - center).norm(), 0.0, kFloatTolMm);
}

TEST(Figures, SegmentationKeepsOnlyTheSphereNearItsNominalPosition) {
  const Eigen::Vector3d center(0.0, 0.0, 340.0);
  std::vector<Eigen::Vector3d> points = SpherePoints(center, 15.0, 0.0);
  // A background wall behind the sphere and a second sphere beside it: not the artefact's.
  for (int i = 0; i < 400; ++i) points.emplace_back(-60.0 + 0.3 * i, 5.0, 380.0);
  const std::vector<Eigen::Vector3d> other =
      SpherePoints(center + Eigen::Vector3d(60, 0, 0), 15.0, 0.0, 100);
  points.insert(points.end(), other.begin(), other.end());
  points.emplace_back(NAN, 0.0, 340.0);
  // The nominal position 3 mm off the true one (an operator's placement): still found.
  const ArtefactPosition nominal = Sphere(center + Eigen::Vector3d(0.0, 3.0, 0.0), 30.0);
  const PositionFigures f = MeasureArtefact(nominal, points);
  EXPECT_EQ(f.points, 2000);
  EXPECT_NEAR(f.size_mm, 0.0, kFloatTolMm);
  EXPECT_NEAR(f.form_mm, 0.0, kFloatTolMm);
}

TEST(Figures, FormDropsTheWorstThreeInAThousand) {
  // 2000 points at ±0.004 mm plus 5 gross ones 1 mm out: the 0.3 % rule drops
  // floor(0.003 · 2005) = 6 points, the 5 outliers among them, so P_F stays that of the
  // clean points up to the pair the sixth drop breaks (its asymmetry moves the fit by
  // ~form/N, 1e-5 of the form).
  const Eigen::Vector3d center(0.0, 0.0, 350.0);
  std::vector<Eigen::Vector3d> points = SpherePoints(center, 15.0, 0.008);
  for (int i = 0; i < 5; ++i) {
    points.push_back(center + 16.0 * Eigen::Vector3d(1.0, 0.1 * i, 0.2).normalized());
  }
  const PositionFigures f = MeasureArtefact(Sphere(center, 30.0), points);
  EXPECT_NEAR(f.form_mm, 0.008, 1e-4);
  EXPECT_NEAR(f.size_mm, 0.0, 1e-4);
}

TEST(Figures, SphereSpacingErrorIsTheMeasuredMinusCalibratedLength) {
  ArtefactPosition bar;
  bar.kind = ArtefactKind::kBallBar;
  const Eigen::Vector3d a(-40.0, -20.0, 330.0);
  const Eigen::Vector3d u = Eigen::Vector3d(3.0, 2.0, 1.0).normalized();
  bar.length_mm = 90.0;
  bar.diameter_mm = 20.0;
  bar.centers = {a, a + bar.length_mm * u};
  // The measured bar is 0.015 mm long: each sphere 0.0075 mm further out along the bar.
  std::vector<Eigen::Vector3d> points = SpherePoints(a - 0.0075 * u, 10.0, 0.0);
  const std::vector<Eigen::Vector3d> b = SpherePoints(bar.centers[1] + 0.0075 * u, 10.0, 0.0);
  points.insert(points.end(), b.begin(), b.end());
  const PositionFigures f = MeasureArtefact(bar, points);
  EXPECT_EQ(f.points, 4000);
  EXPECT_NEAR(f.spacing_mm, 0.015, kFloatTolMm);
  ASSERT_EQ(f.fitted_centers.size(), 2u);
  EXPECT_NEAR(f.sphere_size_mm[0], 0.0, kFloatTolMm);
  EXPECT_NEAR(f.sphere_size_mm[1], 0.0, kFloatTolMm);
}

TEST(Figures, FlatnessIsTheRangeAboutTheFittedPlane) {
  ArtefactPosition plate;
  plate.kind = ArtefactKind::kPlane;
  plate.centers = {Eigen::Vector3d(5.0, 0.0, 350.0)};
  plate.length_mm = 100.0;
  plate.width_mm = 30.0;
  plate.thickness_mm = 5.0;
  plate.length_axis = Eigen::Vector3d(0.9, 0.0, 0.3).normalized();
  plate.normal = Eigen::Vector3d(0.3, 0.0, -0.9).normalized();
  const Eigen::Vector3d w = plate.normal.cross(plate.length_axis).normalized();
  // A checkerboard of ±0.01 mm heights over the face: the fitted plane is the mid plane
  // (the two levels balance in every row and column), F = 0.02 mm.
  std::vector<Eigen::Vector3d> points;
  for (int i = -40; i <= 39; ++i) {
    for (int j = -12; j <= 11; ++j) {
      const double h = ((i + j) % 2 == 0 ? 0.01 : -0.01);
      points.push_back(plate.centers[0] + (i + 0.5) * 1.2 * plate.length_axis +
                       (j + 0.5) * 1.1 * w + h * plate.normal);
    }
  }
  const int face_points = static_cast<int>(points.size());
  // Points on a side face (behind the front face, at the end of the plate) and a background
  // wall: left out by the edge margin and the search slab.
  for (int k = 0; k < 50; ++k) {
    points.push_back(plate.centers[0] + 50.0 * plate.length_axis - 0.1 * k * plate.normal);
    points.push_back(plate.centers[0] - (20.0 + k) * plate.normal);
  }
  // No 0.3 % drop here: every residual ties at 0.01 mm, so which five points it drops is
  // arbitrary, and five dropped at one end would tilt the refit (the drop is tested on the
  // sphere above).
  FigureOptions options;
  options.evaluation.form_drop_fraction = 0.0;
  const PositionFigures f = MeasureArtefact(plate, points, options);
  EXPECT_EQ(f.points, face_points);
  EXPECT_NEAR(f.flatness_mm, 0.02, kFloatTolMm);
  EXPECT_NEAR(std::abs(f.fitted_normal.dot(plate.normal)), 1.0, 1e-9);
}

TEST(Figures, TooFewPointsLeaveTheFiguresUndefined) {
  const ArtefactPosition nominal = Sphere(Eigen::Vector3d(0.0, 0.0, 350.0), 30.0);
  const PositionFigures none = MeasureArtefact(nominal, {});
  EXPECT_EQ(none.points, 0);
  EXPECT_TRUE(std::isnan(none.size_mm));
  EXPECT_TRUE(std::isnan(none.form_mm));
  const std::vector<Eigen::Vector3d> three = {
      {15.0, 0.0, 350.0}, {0.0, 15.0, 350.0}, {0.0, 0.0, 335.0}};
  EXPECT_TRUE(std::isnan(MeasureArtefact(nominal, three).size_mm));
}

TEST(Mpe, ParsesConstantsAndLengthDependentForms) {
  const MpeLimit constant = ParseMpeLimit("0.05", "--mpe-pf");
  EXPECT_DOUBLE_EQ(constant.At(1000.0), 0.05);
  EXPECT_EQ(constant.ToString(), "0.05");
  const MpeLimit linear = ParseMpeLimit(" 0.03 + L / 5000 ", "--mpe-sd");
  EXPECT_DOUBLE_EQ(linear.a_mm, 0.03);
  EXPECT_DOUBLE_EQ(linear.k, 5000.0);
  EXPECT_DOUBLE_EQ(linear.At(100.0), 0.05);
  EXPECT_EQ(linear.ToString(), "0.03 + L/5000");
  EXPECT_EQ(testing::ErrorMessage([] { ParseMpeLimit("abc", "--mpe-sd"); }),
            "--mpe-sd: expected A or A+L/K with A >= 0 and K > 0 (mm), got \"abc\"");
  EXPECT_EQ(testing::ErrorMessage([] { ParseMpeLimit("-0.01", "--mpe-ps"); }),
            "--mpe-ps: expected A or A+L/K with A >= 0 and K > 0 (mm), got \"-0.01\"");
  EXPECT_EQ(testing::ErrorMessage([] { ParseMpeLimit("0.01+L/0", "--mpe-ps"); }),
            "--mpe-ps: expected A or A+L/K with A >= 0 and K > 0 (mm), got \"0.01+L/0\"");
}

TEST(Mpe, ReadsTheJsonForms) {
  const MaximumPermissibleErrors mpe = MaximumPermissibleErrors::FromJson(
      nlohmann::json::parse(R"({"P_F": 0.02, "P_S": "0.01", "SD": {"a": 0.03, "K": 4000}})"));
  EXPECT_DOUBLE_EQ(mpe.form.At(0.0), 0.02);
  EXPECT_DOUBLE_EQ(mpe.size.At(0.0), 0.01);
  EXPECT_DOUBLE_EQ(mpe.spacing.At(100.0), 0.055);
  EXPECT_FALSE(mpe.flatness.Given());
  EXPECT_EQ(testing::ErrorMessage([] {
              MaximumPermissibleErrors::FromJson(nlohmann::json::parse(R"({"PS": 0.01})"));
            }),
            "mpe_mm.PS: unknown key (expected P_F, P_S, SD or F)");
  EXPECT_EQ(testing::ErrorMessage(
                [] { MaximumPermissibleErrors::FromJson(nlohmann::json::parse(R"({"F": -1})")); }),
            "mpe_mm.F: expected A >= 0 and K > 0 (mm), got a = -1, K = inf");
}

TEST(Mpe, VerdictsCompareMagnitudesAndFailWithoutAFit) {
  const MpeLimit limit = ParseMpeLimit("0.01+L/10000", "x");  // 0.02 mm at L = 100 mm
  EXPECT_TRUE(Judge(-0.019, limit, 100.0).pass);
  EXPECT_FALSE(Judge(0.021, limit, 100.0).pass);
  EXPECT_STREQ(Judge(0.021, limit, 100.0).Text(), "fail");
  EXPECT_FALSE(Judge(NAN, limit, 100.0).pass);
  const Verdict none = Judge(5.0, MpeLimit{}, 100.0);
  EXPECT_TRUE(none.pass);
  EXPECT_STREQ(none.Text(), "no-mpe");
  MaximumPermissibleErrors bad;
  bad.size.a_mm = -0.01;
  std::string why;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_EQ(why, "P_S: a must be finite and >= 0 (got -0.01)");
}

}  // namespace
}  // namespace fringe
