#include "fringe/calib/calibrate.h"

#include "fringe/calib/board_capture.h"
#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/io/calibration_io.h"
#include "fringe/pattern/pattern_set.h"
#include "fringe/sim/scene.h"
#include "fringe/sim/simulator.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

namespace fringe {
namespace {

// The built-in rig at 320 px camera width: enough for the verdict and report checks here (the
// accuracy against truth is measured at 640 px in tests/calib/calibration_accuracy_test.cc).
Calibration TestRig() { return WithCameraWidth(MakeBuiltInScene("sphere"), 320).calibration; }

// Rendered once for the whole suite.
const BoardCaptureSet& SixPoses() {
  static const BoardCaptureSet set = [] {
    BoardCaptureOptions o;
    o.poses = 6;
    return RenderBoardCaptureSet(TestRig(), o);
  }();
  return set;
}

TEST(DecodeProjectorCoordinatesTest, RejectsBadInput) {
  std::vector<cv::Mat> images(2, cv::Mat(8, 8, CV_8UC1, cv::Scalar(0)));
  std::vector<PatternSpec> patterns = {PatternSpec::Flat(1.0)};
  EXPECT_THROW_MSG(DecodeProjectorCoordinates(images, patterns, 100, 100),
                   InvalidArgumentError,
                   "images and patterns");
  patterns.push_back(PatternSpec::Flat(0.0));
  EXPECT_THROW_MSG(DecodeProjectorCoordinates(images, patterns, 100, 100),
                   InvalidArgumentError,
                   "the scan has no sinusoid images");
  patterns[1] = PatternSpec::Sinusoid(Axis::kX, 1, 0);
  EXPECT_THROW_MSG(DecodeProjectorCoordinates(images, patterns, 100, 100),
                   InvalidArgumentError,
                   "at least 3 phase shifts are needed");
}

// Board captures decode through the scan decoder, so any pattern family works for them, not
// only multi-frequency sinusoids: here Gray code + phase on both axes. Against the
// simulator's true projector pixel, a fringe-order error is a whole period (40 px); noise at
// σ = 0.5 DN is ~0.02 px, so every decoded pixel must lie within a quarter period.
TEST(DecodeProjectorCoordinatesTest, DecodesGrayCodeOnBothAxes) {
  Scene scene = WithCameraWidth(MakeBuiltInScene("plane"), 320);
  scene.sensor.noise_sigma_dn = 0.5;
  PatternSetOptions set;
  set.axes = {Axis::kX, Axis::kY};
  set.periods = {32};
  set.steps = 8;
  set.gray_bits = -1;
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  const Simulation sim = Simulate(scene, patterns);
  DecodeOptions options;
  options.significant_bits = scene.sensor.bit_depth;
  const ProjectorCoordinates c = DecodeProjectorCoordinates(sim.images,
                                                            patterns,
                                                            scene.calibration.projector.width,
                                                            scene.calibration.projector.height,
                                                            options);
  const double quarter_u = 0.25 * scene.calibration.projector.width / 32.0;
  const double quarter_v = 0.25 * scene.calibration.projector.height / 32.0;
  long lit = 0, decoded = 0, wrong = 0;
  for (int y = 0; y < c.valid.rows; ++y) {
    for (int x = 0; x < c.valid.cols; ++x) {
      if (!sim.truth.lit_visible(y, x)) continue;
      ++lit;
      if (!c.valid(y, x)) continue;
      ++decoded;
      const cv::Vec2f truth = sim.truth.projector_uv(y, x);
      wrong +=
          std::abs(c.u(y, x) - truth[0]) > quarter_u || std::abs(c.v(y, x) - truth[1]) > quarter_v;
    }
  }
  EXPECT_EQ(wrong, 0);
  EXPECT_GE(static_cast<double>(decoded) / lit, 0.97);
}

TEST(CalibrateSystemTest, TooFewViewsIsABadVerdictWithTheReason) {
  BoardCaptureSet set = SixPoses();
  set.poses.resize(2);
  const SystemCalibration r = CalibrateSystem(set);
  EXPECT_FALSE(r.usable);
  EXPECT_EQ(r.report.verdict, "bad");
  ASSERT_FALSE(r.report.reasons.empty());
  EXPECT_NE(r.report.reasons[0].find("too few views: 2 usable"), std::string::npos);
}

TEST(CalibrateSystemTest, ViewWithoutCornersIsReported) {
  BoardCaptureSet set = SixPoses();
  set.poses.resize(5);
  set.poses[1].images[0].setTo(cv::Scalar(0));  // white image blank: no corners
  const SystemCalibration r = CalibrateSystem(set);
  EXPECT_FALSE(r.report.views[1].used);
  EXPECT_NE(r.report.views[1].reason.find("corners not found"), std::string::npos);
  EXPECT_EQ(r.report.verdict, "warning");  // 4 views < 6 recommended, one unused
}

TEST(CalibrateSystemTest, InvalidOptionsThrow) {
  CalibrationOptions o;
  o.min_views = 2;
  EXPECT_THROW_MSG(CalibrateSystem(SixPoses(), o), InvalidArgumentError, "min_views");
}

TEST(CalibrationReportTest, WritesJsonAndResidualMaps) {
  const SystemCalibration r = CalibrateSystem(SixPoses());
  ASSERT_TRUE(r.usable);
  const auto dir = testing::TempDir();
  WriteCalibrationReport(r, dir / "report.json");
  EXPECT_TRUE(std::filesystem::exists(dir / "report.json"));
  EXPECT_TRUE(std::filesystem::exists(dir / "report_camera.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "report_projector.png"));
  const auto j = r.report.ToJson();
  EXPECT_EQ(j["format"], "fringe-calibration-report/1");
  EXPECT_EQ(j["views"].size(), 6u);
  EXPECT_GT(j["camera"]["std"]["fx"].get<double>(), 0.0);
}

// The calibration models this module produces, through fringe-calibration/1.
TEST(CalibrationModelsIoTest, ReferencePlaneAndTelecentricRoundTrip) {
  const auto dir = testing::TempDir();
  ReferencePlaneGeometry g;
  g.camera.width = g.camera.height = 512;
  g.camera.K << 973, 0, 255.5, 0, 973, 255.5, 0, 0, 1;
  g.illumination = Illumination::kCollimated;
  g.light_direction = {-0.15, 0, -1};
  g.fringe_frequency_per_mm = 2.0;
  WriteReferencePlaneCalibration(g, dir / "rp.json");
  const ReferencePlaneGeometry r = ReadReferencePlaneCalibration(dir / "rp.json");
  EXPECT_EQ(r.illumination, Illumination::kCollimated);
  EXPECT_EQ(r.light_direction, g.light_direction);
  EXPECT_EQ(r.camera.K, g.camera.K);
  EXPECT_EQ(r.fringe_frequency_per_mm, 2.0);
  EXPECT_THROW_MSG(
      ReadCalibration(dir / "rp.json"), FormatError, "read it with ReadReferencePlaneCalibration");
  g.fringe_frequency_per_mm = -1;
  EXPECT_THROW_MSG(WriteReferencePlaneCalibration(g, dir / "bad.json"),
                   InvalidArgumentError,
                   "fringe_frequency_per_mm");

  Calibration t = TestRig();
  t.projector_lens = ProjectorLens::kTelecentric;
  t.projector.dist.clear();
  t.projector.K << 8.0, 0, 640, 0, 8.0, 400, 0, 0, 1;
  WriteCalibration(t, dir / "tele.json");
  const Calibration tr = ReadCalibration(dir / "tele.json");
  EXPECT_EQ(tr.projector_lens, ProjectorLens::kTelecentric);
  EXPECT_EQ(tr.projector.K, t.projector.K);
  EXPECT_EQ(ReadCalibration(dir / "tele.json").camera.K, t.camera.K);
}

}  // namespace
}  // namespace fringe
