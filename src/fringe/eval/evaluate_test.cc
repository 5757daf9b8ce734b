#include "fringe/eval/evaluate.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <optional>
#include <random>
#include <vector>

namespace fringe {
namespace {

// Float32 rounding of the map coordinates (ranges below 256 mm: ulp 1.5e-5 mm, so ≤ 7.6e-6 mm
// per coordinate) moves the range |X| of a pixel by at most sqrt(3)·7.6e-6 ≈ 1.3e-5 mm, in the
// truth and in the reconstruction alike: a per-pixel error bound of 2.7e-5 mm; radial and plane
// residuals move by as much. Ranges (max - min) of such residuals: twice that.
constexpr double kPixelRoundingMm = 2.7e-5;
constexpr double kRangeRoundingMm = 2.0 * kPixelRoundingMm;

constexpr int kWidth = 200;
constexpr int kHeight = 160;
constexpr double kFocalPx = 400.0;
constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();
// A shadowed patch of the plane: truth surface there, but not lit.
const cv::Rect kShadow(10, 10, 20, 10);
// A patch of the plane labelled as a box face (object 4), to exercise box figures.
const cv::Rect kBoxPatch(150, 120, 30, 20);

PinholeModel Camera() {
  PinholeModel camera;
  camera.width = kWidth;
  camera.height = kHeight;
  camera.K << kFocalPx, 0.0, (kWidth - 1) / 2.0, 0.0, kFocalPx, (kHeight - 1) / 2.0, 0.0, 0.0, 1.0;
  return camera;
}

// Unnormalised viewing ray of pixel (x, y) of Camera() (no distortion).
Eigen::Vector3d Ray(int x, int y) {
  return Eigen::Vector3d(
      (x - (kWidth - 1) / 2.0) / kFocalPx, (y - (kHeight - 1) / 2.0) / kFocalPx, 1.0);
}

// Ray parameter t of the first hit of X = t·d with an analytic object, if any.
std::optional<double> Hit(const TruthObject& object, const Eigen::Vector3d& d) {
  if (object.kind == "sphere") {
    const double a = d.squaredNorm(), b = d.dot(object.center);
    const double c = object.center.squaredNorm() - object.radius * object.radius;
    const double disc = b * b - a * c;
    if (disc < 0.0) return std::nullopt;
    const double t = (b - std::sqrt(disc)) / a;
    return t > 0.0 ? std::optional<double>(t) : std::nullopt;
  }
  const double nd = object.normal.dot(d);  // plane (a box patch uses its plane)
  if (nd == 0.0) return std::nullopt;
  const double t = object.normal.dot(object.center) / nd;
  return t > 0.0 ? std::optional<double>(t) : std::nullopt;
}

TruthObject Plane() {
  TruthObject o;
  o.name = "plane";
  o.kind = "plane";
  o.center = Eigen::Vector3d(0.0, 0.0, 200.0);
  o.normal = Eigen::Vector3d(0.1, -0.05, -1.0).normalized();
  return o;
}

TruthObject Sphere(const std::string& name, const Eigen::Vector3d& center) {
  TruthObject o;
  o.name = name;
  o.kind = "sphere";
  o.center = center;
  o.radius = 8.0;
  return o;
}

// A tilted plane at 200 mm with two 8 mm spheres in front, seen by Camera(); all lit except
// kShadow; kBoxPatch of the plane carries the id of a "box" object.
GroundTruth MakeTruth() {
  GroundTruth truth;
  truth.objects = {
      Plane(), Sphere("sphere_a", {-15.0, 0.0, 170.0}), Sphere("sphere_b", {15.0, 5.0, 175.0})};
  TruthObject box;
  box.name = "box";
  box.kind = "box";
  box.center = Eigen::Vector3d(30.0, 25.0, 200.0);
  box.size = Eigen::Vector3d(10.0, 10.0, 10.0);
  truth.objects.push_back(box);

  truth.xyz.create(kHeight, kWidth);
  truth.lit_visible.create(kHeight, kWidth);
  truth.object_id.create(kHeight, kWidth);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      const Eigen::Vector3d d = Ray(x, y);
      double best_t = std::numeric_limits<double>::infinity();
      int best = -1;
      for (int i = 0; i < 3; ++i) {
        const auto t = Hit(truth.objects[i], d);
        if (t && *t < best_t) {
          best_t = *t;
          best = i;
        }
      }
      const Eigen::Vector3d X = best_t * d;
      truth.xyz(y, x) = best >= 0 ? cv::Vec3f(X.x(), X.y(), X.z()) : cv::Vec3f(kNaNf, kNaNf, kNaNf);
      int id = best + 1;
      if (id == 1 && kBoxPatch.contains(cv::Point(x, y))) id = 4;
      truth.object_id(y, x) = static_cast<uint16_t>(id);
      truth.lit_visible(y, x) = best >= 0 && !kShadow.contains(cv::Point(x, y));
    }
  }
  return truth;
}

// The truth map with the unlit pixels invalid: a perfect reconstruction.
cv::Mat_<cv::Vec3f> PerfectReconstruction(const GroundTruth& truth) {
  cv::Mat_<cv::Vec3f> xyz = truth.xyz.clone();
  xyz.setTo(cv::Vec3f(kNaNf, kNaNf, kNaNf), truth.lit_visible == 0);
  return xyz;
}

// Moves a point by `offset_mm` along its camera ray.
cv::Vec3f AlongRay(const cv::Vec3f& p, double offset_mm) {
  const Eigen::Vector3d X(p[0], p[1], p[2]);
  const Eigen::Vector3d moved = X * ((X.norm() + offset_mm) / X.norm());
  return cv::Vec3f(moved.x(), moved.y(), moved.z());
}

long CountLit(const GroundTruth& truth) { return cv::countNonZero(truth.lit_visible); }

TEST(EvaluateTest, PerfectReconstructionHasZeroError) {
  const GroundTruth truth = MakeTruth();
  const EvaluationReport report = Evaluate(PerfectReconstruction(truth), cv::Mat(), truth);
  EXPECT_EQ(report.lit_visible_pixels, kWidth * kHeight - kShadow.area());
  EXPECT_EQ(report.reconstructed_pixels, report.lit_visible_pixels);
  EXPECT_EQ(report.spurious_pixels, 0);
  EXPECT_EQ(report.completeness, 1.0);
  EXPECT_EQ(report.rms_mm, 0.0);
  EXPECT_EQ(report.bias_mm, 0.0);
  EXPECT_EQ(report.max_abs_mm, 0.0);
  EXPECT_EQ(report.mean_abs_mm, 0.0);
  EXPECT_EQ(report.gross_outliers, 0);
  EXPECT_EQ(report.gross_outlier_fraction, 0.0);
  EXPECT_TRUE(std::isnan(report.predicted_rms_mm));
  EXPECT_TRUE(std::isnan(report.rms_over_predicted));

  ASSERT_EQ(report.objects.size(), 4u);
  const ObjectFigures& plane = report.objects[0];
  EXPECT_EQ(plane.name, "plane");
  EXPECT_LT(plane.flatness_mm, kRangeRoundingMm);
  EXPECT_LT(plane.normal_error_rad, 1e-6);
  EXPECT_EQ(plane.rms_mm, 0.0);
  for (int i : {1, 2}) {
    const ObjectFigures& s = report.objects[i];
    SCOPED_TRACE(s.name);
    EXPECT_GT(s.points, 1000);  // 8 mm at 170 mm, 400 px focal: ~1100 px
    EXPECT_TRUE(s.fit_converged);
    EXPECT_NEAR(s.fitted_radius_mm, 8.0, kPixelRoundingMm);
    EXPECT_NEAR(s.size_error_mm, 0.0, 2.0 * kPixelRoundingMm);
    EXPECT_LT(s.form_error_mm, kRangeRoundingMm);
    EXPECT_LT(s.center_error_mm, kPixelRoundingMm);
    EXPECT_EQ(s.fit_points, s.points - static_cast<int>(std::floor(0.003 * s.points)));
    EXPECT_TRUE(std::isnan(s.flatness_mm));
  }
  const ObjectFigures& box = report.objects[3];
  EXPECT_EQ(box.kind, "box");
  EXPECT_EQ(box.points, kBoxPatch.area());
  EXPECT_EQ(box.rms_mm, 0.0);
  EXPECT_TRUE(std::isnan(box.flatness_mm));
  EXPECT_TRUE(std::isnan(box.size_error_mm));

  ASSERT_EQ(report.sphere_spacing_errors.size(), 1u);
  EXPECT_EQ(report.sphere_spacing_errors[0].first, "sphere_a-sphere_b");
  EXPECT_NEAR(report.sphere_spacing_errors[0].second, 0.0, 2.0 * kPixelRoundingMm);
}

TEST(EvaluateTest, ConstantAlongRayOffsetIsBias) {
  const GroundTruth truth = MakeTruth();
  cv::Mat_<cv::Vec3f> xyz = PerfectReconstruction(truth);
  const double offset_mm = 0.01;
  xyz.forEach([&](cv::Vec3f& p, const int*) { p = AlongRay(p, offset_mm); });
  const EvaluationReport report = Evaluate(xyz, cv::Mat(), truth);
  EXPECT_NEAR(report.bias_mm, offset_mm, kPixelRoundingMm);
  EXPECT_NEAR(report.rms_mm, offset_mm, kPixelRoundingMm);
  EXPECT_NEAR(report.mean_abs_mm, offset_mm, kPixelRoundingMm);
  EXPECT_NEAR(report.max_abs_mm, offset_mm, kPixelRoundingMm);
  EXPECT_EQ(report.completeness, 1.0);
  EXPECT_EQ(report.gross_outliers, 0);

  const cv::Mat_<float> error = ErrorMap(xyz, cv::Mat(), truth);
  int finite = 0;
  double max_dev = 0.0;
  for (float e : error) {
    if (!std::isfinite(e)) continue;
    ++finite;
    max_dev = std::max(max_dev, std::abs(e - offset_mm));
  }
  EXPECT_EQ(finite, report.reconstructed_pixels);
  EXPECT_LT(max_dev, kPixelRoundingMm);
  EXPECT_TRUE(std::isnan(error(kShadow.y, kShadow.x)));
}

TEST(EvaluateTest, GaussianNoiseMatchesPrediction) {
  // e_i ~ N(0, σ_i²) with σ_i growing like range² (the triangulation law); then
  // rms_over_predicted² = Σe²/Σσ² has mean 1 and std sqrt(2Σσ⁴)/Σσ², so the ratio has std
  // half that (≈ 1/sqrt(2N) ≈ 0.004 here). Accept 4 of them; float rounding (≤ 2.7e-5 mm per
  // pixel against σ ≥ 0.006 mm) shifts the ratio by < 1e-5.
  const GroundTruth truth = MakeTruth();
  cv::Mat_<cv::Vec3f> xyz = PerfectReconstruction(truth);
  cv::Mat_<float> sigma(kHeight, kWidth, kNaNf);
  auto rng = testing::TestRng();
  std::normal_distribution<double> unit(0.0, 1.0);
  double sum_s2 = 0.0, sum_s4 = 0.0;
  long n = 0;
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      cv::Vec3f& p = xyz(y, x);
      if (!std::isfinite(p[2])) continue;
      if (x == 5) continue;  // a column with no prediction: left out of both figures
      const double range = cv::norm(p);
      const float s = static_cast<float>(0.01 * (range / 200.0) * (range / 200.0));
      sigma(y, x) = s;
      p = AlongRay(p, s * unit(rng));
      sum_s2 += double{s} * s;
      sum_s4 += double{s} * s * s * s;
      ++n;
    }
  }
  const EvaluationReport report = Evaluate(xyz, cv::Mat(), truth, sigma);
  EXPECT_EQ(report.predicted_pixels, n);
  EXPECT_EQ(report.predicted_pixels, report.reconstructed_pixels - kHeight);
  EXPECT_NEAR(report.predicted_rms_mm, std::sqrt(sum_s2 / n), 1e-12);
  const double ratio_std = 0.5 * std::sqrt(2.0 * sum_s4) / sum_s2;
  EXPECT_NEAR(report.rms_over_predicted, 1.0, 4.0 * ratio_std);
  EXPECT_NEAR(report.bias_mm, 0.0, 4.0 * report.predicted_rms_mm / std::sqrt(double(n)));
  std::printf("rms %.5f mm, predicted %.5f mm, ratio %.4f (std %.4f), bias %.2g mm\n",
              report.rms_mm,
              report.predicted_rms_mm,
              report.rms_over_predicted,
              ratio_std,
              report.bias_mm);
}

TEST(EvaluateTest, GrossOutliersCountedExactly) {
  const GroundTruth truth = MakeTruth();
  cv::Mat_<cv::Vec3f> xyz = PerfectReconstruction(truth);
  // 37 pixels 5 mm farther, 13 pixels 3 mm nearer (gross); 20 pixels 0.9 mm off (not gross).
  int k = 0;
  for (int y = 40; y < 150 && k < 70; y += 3) {
    for (int x = 60; x < 190 && k < 70; x += 7, ++k) {
      const double offset = k < 37 ? 5.0 : k < 50 ? -3.0 : 0.9;
      xyz(y, x) = AlongRay(xyz(y, x), offset);
    }
  }
  ASSERT_EQ(k, 70);
  const EvaluationReport report = Evaluate(xyz, cv::Mat(), truth);
  EXPECT_EQ(report.gross_outliers, 50);
  EXPECT_DOUBLE_EQ(report.gross_outlier_fraction, 50.0 / report.reconstructed_pixels);
  EXPECT_NEAR(report.max_abs_mm, 5.0, kPixelRoundingMm);
  const double n = static_cast<double>(report.reconstructed_pixels);
  EXPECT_NEAR(report.rms_mm, std::sqrt((37 * 25.0 + 13 * 9.0 + 20 * 0.81) / n), 1e-6);
  EXPECT_NEAR(report.bias_mm, (37 * 5.0 - 13 * 3.0 + 20 * 0.9) / n, 1e-6);

  EvaluationOptions strict;
  strict.gross_outlier_mm = 0.5;
  EXPECT_EQ(Evaluate(xyz, cv::Mat(), truth, {}, strict).gross_outliers, 70);
}

TEST(EvaluateTest, HolesReduceCompletenessExactly) {
  const GroundTruth truth = MakeTruth();
  cv::Mat_<cv::Vec3f> xyz = PerfectReconstruction(truth);
  cv::Mat_<uint8_t> valid(kHeight, kWidth, uint8_t{1});
  // 30×20 NaN hole and a 10×10 patch marked invalid in the mask (its points stay finite).
  xyz(cv::Rect(50, 60, 30, 20)).setTo(cv::Vec3f(kNaNf, kNaNf, kNaNf));
  valid(cv::Rect(120, 30, 10, 10)).setTo(0);
  const EvaluationReport report = Evaluate(xyz, valid, truth);
  const long lit = CountLit(truth);
  EXPECT_EQ(report.lit_visible_pixels, lit);
  EXPECT_EQ(report.reconstructed_pixels, lit - 600 - 100);
  EXPECT_DOUBLE_EQ(report.completeness, static_cast<double>(lit - 700) / lit);
  EXPECT_EQ(report.rms_mm, 0.0);
}

TEST(EvaluateTest, SpuriousPointsCountedAsGrossOutliers) {
  const GroundTruth truth = MakeTruth();
  // The shadowed patch reconstructed anyway (its truth surface exists but is not lit).
  const cv::Mat_<cv::Vec3f> xyz = truth.xyz.clone();
  EvaluationReport report = Evaluate(xyz, cv::Mat(), truth);
  EXPECT_EQ(report.spurious_pixels, kShadow.area());
  EXPECT_EQ(report.gross_outliers, kShadow.area());
  EXPECT_EQ(report.completeness, 1.0);
  EXPECT_EQ(report.rms_mm, 0.0) << "spurious pixels have no truth to compare with";
  EXPECT_DOUBLE_EQ(report.gross_outlier_fraction,
                   double(kShadow.area()) / (report.reconstructed_pixels + kShadow.area()));

  // The valid mask removes the left half of the patch.
  cv::Mat_<uint8_t> valid(kHeight, kWidth, uint8_t{255});
  valid(cv::Rect(kShadow.x, kShadow.y, kShadow.width / 2, kShadow.height)).setTo(0);
  report = Evaluate(xyz, valid, truth);
  EXPECT_EQ(report.spurious_pixels, kShadow.area() / 2);
}

TEST(EvaluateTest, SphereSpacingIsProjectionOfShift) {
  // Shifting sphere_b by s changes the centre distance by |d + s| - |d| = s·d̂ + p²/(2|d|) + ...
  // (p the perpendicular part): with |s·d̂| = 0.05 mm and p = 0.002 mm the second-order term is
  // 6e-8 mm, below the rounding bound.
  GroundTruth truth = MakeTruth();
  const Eigen::Vector3d d = truth.objects[2].center - truth.objects[1].center;
  const Eigen::Vector3d along = d.normalized();
  const Eigen::Vector3d across = along.unitOrthogonal();
  const Eigen::Vector3d shift = 0.05 * along + 0.002 * across;
  TruthObject moved = truth.objects[2];
  moved.center += shift;

  cv::Mat_<cv::Vec3f> xyz = PerfectReconstruction(truth);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      if (truth.object_id(y, x) != 3) continue;
      const auto t = Hit(moved, Ray(x, y));
      const Eigen::Vector3d X = t ? Eigen::Vector3d(*t * Ray(x, y)) : Eigen::Vector3d::Zero();
      xyz(y, x) = t ? cv::Vec3f(X.x(), X.y(), X.z()) : cv::Vec3f(kNaNf, kNaNf, kNaNf);
    }
  }
  const EvaluationReport report = Evaluate(xyz, cv::Mat(), truth);
  ASSERT_EQ(report.sphere_spacing_errors.size(), 1u);
  const double tol = 0.002 * 0.002 / (2.0 * d.norm()) + 2.0 * kPixelRoundingMm;
  EXPECT_NEAR(report.sphere_spacing_errors[0].second, shift.dot(along), tol);
  EXPECT_NEAR(report.objects[2].center_error_mm, shift.norm(), kPixelRoundingMm);
  EXPECT_NEAR(report.objects[2].size_error_mm, 0.0, 2.0 * kPixelRoundingMm);
  EXPECT_LT(report.objects[1].center_error_mm, kPixelRoundingMm);
}

// Points of object `id` nearest its image centre, in order of distance.
std::vector<cv::Point> CentralPixels(const GroundTruth& truth, int id, int count) {
  std::vector<cv::Point> pixels;
  cv::Point2d mean(0, 0);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      if (truth.object_id(y, x) == id) {
        pixels.emplace_back(x, y);
        mean += cv::Point2d(x, y);
      }
    }
  }
  mean /= static_cast<double>(pixels.size());
  std::sort(pixels.begin(), pixels.end(), [&](const cv::Point& a, const cv::Point& b) {
    return cv::norm(cv::Point2d(a) - mean) < cv::norm(cv::Point2d(b) - mean);
  });
  pixels.resize(count);
  return pixels;
}

TEST(EvaluateTest, FormFiguresDropThreeTenthsOfAPercent) {
  // VDI/VDE 2634-2: P_F and F ignore the 0.3 % of points with the largest residuals. Exactly
  // floor(0.003 N) outliers leave the form figures at the rounding level; one more shows up.
  const GroundTruth truth = MakeTruth();
  const EvaluationReport clean = Evaluate(PerfectReconstruction(truth), cv::Mat(), truth);
  for (const auto& [id, offset_mm] : {std::pair{2, 0.5}, std::pair{1, 0.3}}) {
    const ObjectFigures& figures = clean.objects[id - 1];
    SCOPED_TRACE(figures.name);
    const int dropped = static_cast<int>(std::floor(0.003 * figures.points));
    ASSERT_GE(dropped, 2);
    for (int extra : {0, 1}) {
      cv::Mat_<cv::Vec3f> xyz = PerfectReconstruction(truth);
      for (const cv::Point& p : CentralPixels(truth, id, dropped + extra)) {
        xyz(p) = AlongRay(xyz(p), offset_mm);
      }
      const ObjectFigures result = Evaluate(xyz, cv::Mat(), truth).objects[id - 1];
      const double form = id == 2 ? result.form_error_mm : result.flatness_mm;
      if (extra == 0) {
        EXPECT_LT(form, kRangeRoundingMm);
      } else {
        // The extra point lies near the centre of the view, so most of the offset is normal to
        // the surface (cos > 0.9 there); the refit moves by only ~offset/N.
        EXPECT_GT(form, 0.9 * offset_mm);
      }
    }
  }
}

TEST(EvaluateTest, ReportKeysCarryUnits) {
  const GroundTruth truth = MakeTruth();
  const EvaluationReport report = Evaluate(PerfectReconstruction(truth), cv::Mat(), truth);
  const nlohmann::json j = report.ToJson();
  EXPECT_EQ(j["format"], "fringe-evaluation/1");
  for (const char* key : {"rms_mm",
                          "bias_mm",
                          "mean_abs_mm",
                          "max_abs_mm",
                          "completeness",
                          "gross_outliers",
                          "gross_outlier_fraction",
                          "lit_visible_pixels",
                          "reconstructed_pixels",
                          "spurious_pixels",
                          "gross_outlier_threshold_mm"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["rms_mm"].get<double>(), 0.0);
  EXPECT_TRUE(j["predicted_rms_mm"].is_null()) << "NaN is written as null";
  ASSERT_EQ(j["objects"].size(), 4u);
  EXPECT_EQ(j["objects"][1]["name"], "sphere_a");
  EXPECT_TRUE(j["objects"][1].contains("size_error_mm"));
  EXPECT_TRUE(j["objects"][1].contains("form_error_mm"));
  EXPECT_TRUE(j["objects"][1].contains("center_error_mm"));
  EXPECT_EQ(j["objects"][1]["fitted_center_mm"].size(), 3u);
  EXPECT_TRUE(j["objects"][0].contains("flatness_mm"));
  EXPECT_EQ(j["sphere_spacing_errors"][0]["pair"], "sphere_a-sphere_b");
  EXPECT_TRUE(j["sphere_spacing_errors"][0].contains("error_mm"));
  // Round trip through text: no NaN tokens.
  EXPECT_NO_THROW(nlohmann::json::parse(j.dump()));

  const std::string brief = report.BriefReport();
  EXPECT_NE(brief.find("rms_mm"), std::string::npos) << brief;
  EXPECT_NE(brief.find("completeness 100 %"), std::string::npos) << brief;
  EXPECT_NE(brief.find("sphere_a-sphere_b"), std::string::npos) << brief;
  std::printf("%s", brief.c_str());
}

TEST(EvaluateTest, EmptyReconstructionGivesNaNErrors) {
  const GroundTruth truth = MakeTruth();
  const cv::Mat_<cv::Vec3f> xyz(kHeight, kWidth, cv::Vec3f(kNaNf, kNaNf, kNaNf));
  const EvaluationReport report = Evaluate(xyz, cv::Mat(), truth);
  EXPECT_EQ(report.completeness, 0.0);
  EXPECT_TRUE(std::isnan(report.rms_mm));
  EXPECT_TRUE(std::isnan(report.gross_outlier_fraction));
  EXPECT_EQ(report.objects[1].points, 0);
  EXPECT_TRUE(std::isnan(report.objects[1].size_error_mm));
  EXPECT_TRUE(std::isnan(report.sphere_spacing_errors[0].second));
}

TEST(EvaluateTest, RejectsMismatchedSizesNamingBoth) {
  const GroundTruth truth = MakeTruth();
  const cv::Mat_<cv::Vec3f> small(80, 100, cv::Vec3f(0, 0, 1));
  EXPECT_THROW_MSG(Evaluate(small, cv::Mat(), truth),
                   InvalidArgumentError,
                   "reconstruction xyz is 100x80 (width x height) but truth.xyz is 200x160");
  EXPECT_THROW_MSG(ErrorMap(small, cv::Mat(), truth), InvalidArgumentError, "ErrorMap: ");
  const cv::Mat xyz = PerfectReconstruction(truth);
  EXPECT_THROW_MSG(Evaluate(xyz, cv::Mat_<uint8_t>(80, 100), truth),
                   InvalidArgumentError,
                   "200x160 (width x height) but valid is 100x80");
  EXPECT_THROW_MSG(Evaluate(xyz, cv::Mat(), truth, cv::Mat_<float>(80, 100)),
                   InvalidArgumentError,
                   "but predicted_sigma_mm is 100x80");
  GroundTruth no_ids = truth;
  no_ids.object_id.release();
  EXPECT_THROW_MSG(
      Evaluate(xyz, cv::Mat(), no_ids), InvalidArgumentError, "truth.object_id is 0x0");
  GroundTruth no_lit = truth;
  no_lit.lit_visible = cv::Mat_<uint8_t>(80, 100);
  EXPECT_THROW_MSG(
      Evaluate(xyz, cv::Mat(), no_lit), InvalidArgumentError, "truth.lit_visible is 100x80");
}

TEST(EvaluateTest, RejectsWrongTypesAndOptions) {
  const GroundTruth truth = MakeTruth();
  const cv::Mat xyz = PerfectReconstruction(truth);
  cv::Mat xyz64;
  xyz.convertTo(xyz64, CV_64FC3);
  EXPECT_THROW_MSG(Evaluate(xyz64, cv::Mat(), truth), InvalidArgumentError, "xyz must be CV_32FC3");
  EXPECT_THROW_MSG(Evaluate(cv::Mat(), cv::Mat(), truth), InvalidArgumentError, "empty");
  EXPECT_THROW_MSG(Evaluate(xyz, cv::Mat(kHeight, kWidth, CV_16UC1), truth),
                   InvalidArgumentError,
                   "valid must be CV_8UC1");
  EXPECT_THROW_MSG(Evaluate(xyz, cv::Mat(), truth, cv::Mat(kHeight, kWidth, CV_64FC1)),
                   InvalidArgumentError,
                   "predicted_sigma_mm must be CV_32FC1");
  EvaluationOptions options;
  options.gross_outlier_mm = 0.0;
  std::string why;
  EXPECT_FALSE(options.IsValid(&why));
  EXPECT_THROW_MSG(
      Evaluate(xyz, cv::Mat(), truth, {}, options), InvalidArgumentError, "gross_outlier_mm");
  options = EvaluationOptions();
  options.form_drop_fraction = 0.5;
  EXPECT_THROW_MSG(
      Evaluate(xyz, cv::Mat(), truth, {}, options), InvalidArgumentError, "form_drop_fraction");
  EXPECT_TRUE(EvaluationOptions().IsValid(&why));
}

TEST(OrganizeCloudTest, RecoversMapFromShuffledPixelCentrePoints) {
  const GroundTruth truth = MakeTruth();
  const PinholeModel camera = Camera();
  std::vector<cv::Vec3f> points;
  for (const cv::Vec3f& p : truth.xyz) {
    if (std::isfinite(p[2])) points.push_back(p);
  }
  const size_t surface_points = points.size();
  // Occluded points farther along the same rays must lose to the visible ones.
  for (size_t i = 0; i < surface_points; i += 5) points.push_back(1.1f * points[i]);
  points.emplace_back(0.0f, 0.0f, -100.0f);    // behind the camera
  points.emplace_back(kNaNf, 0.0f, 100.0f);    // not finite
  points.emplace_back(1000.0f, 0.0f, 100.0f);  // outside the image
  auto rng = testing::TestRng();
  std::shuffle(points.begin(), points.end(), rng);

  const cv::Mat_<cv::Vec3f> organized = OrganizeCloud(points, camera);
  ASSERT_EQ(organized.rows, kHeight);
  ASSERT_EQ(organized.cols, kWidth);
  int mismatches = 0;
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      const cv::Vec3f& a = organized(y, x);
      const cv::Vec3f& b = truth.xyz(y, x);
      const bool same = std::isfinite(b[2]) ? a == b : !std::isfinite(a[2]);
      mismatches += !same;
    }
  }
  EXPECT_EQ(mismatches, 0);
}

TEST(OrganizeCloudTest, RoundTripsThroughDistortedCamera) {
  PinholeModel camera = Camera();
  camera.dist = {-0.12, 0.03, 0.001, -0.0005, 0.0};
  std::vector<cv::Vec3f> points;
  cv::Mat_<cv::Vec3f> expected(kHeight, kWidth);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      const Eigen::Vector3d X = (150.0 + 0.1 * x) * camera.Ray(Eigen::Vector2d(x, y));
      expected(y, x) = cv::Vec3f(X.x(), X.y(), X.z());
      points.push_back(expected(y, x));
    }
  }
  const cv::Mat_<cv::Vec3f> organized = OrganizeCloud(points, camera);
  int mismatches = 0;
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) mismatches += organized(y, x) != expected(y, x);
  }
  EXPECT_EQ(mismatches, 0);
}

TEST(OrganizeCloudTest, RejectsInvalidCamera) {
  PinholeModel camera = Camera();
  camera.width = 0;
  const std::vector<cv::Vec3f> points = {cv::Vec3f(0, 0, 100)};
  EXPECT_THROW_MSG(OrganizeCloud(points, camera), InvalidArgumentError, "OrganizeCloud: camera");
}

}  // namespace
}  // namespace fringe
