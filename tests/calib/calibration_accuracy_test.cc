// Calibration from synthetic board captures against the truth (the accuracy figures),
// circle grids, and the degenerate-pose verdict, on the built-in rig at 640 px.
#include "fringe/calib/board_capture.h"
#include "fringe/calib/calibrate.h"
#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/sim/scene.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>

namespace fringe {
namespace {

Calibration TestRig() { return WithCameraWidth(MakeBuiltInScene("sphere"), 640).calibration; }

const BoardCaptureSet& TwelvePoses() {
  static const BoardCaptureSet set = [] {
    BoardCaptureOptions o;
    o.poses = 12;
    return RenderBoardCaptureSet(TestRig(), o);
  }();
  return set;
}

TEST(CalibrationAccuracyTest, RecoversTheTrueRig) {
  const Calibration truth = TestRig();
  const SystemCalibration r = CalibrateSystem(TwelvePoses());
  std::printf("%s", r.report.BriefReport().c_str());
  ASSERT_TRUE(r.usable);
  EXPECT_EQ(r.report.verdict, "good");
  const Calibration& c = r.calibration;
  auto rel = [](double a, double b) { return std::abs(a - b) / b; };
  const double fx_c = rel(c.camera.K(0, 0), truth.camera.K(0, 0));
  const double fy_c = rel(c.camera.K(1, 1), truth.camera.K(1, 1));
  const double fx_p = rel(c.projector.K(0, 0), truth.projector.K(0, 0));
  const double fy_p = rel(c.projector.K(1, 1), truth.projector.K(1, 1));
  const double cx_c = std::abs(c.camera.K(0, 2) - truth.camera.K(0, 2));
  const double cy_c = std::abs(c.camera.K(1, 2) - truth.camera.K(1, 2));
  const double cx_p = std::abs(c.projector.K(0, 2) - truth.projector.K(0, 2));
  const double cy_p = std::abs(c.projector.K(1, 2) - truth.projector.K(1, 2));
  const double baseline = rel(c.T.norm(), truth.T.norm());
  std::printf(
      "focal error camera %.4f %% %.4f %%, projector %.4f %% %.4f %%; principal point error "
      "camera %.3f %.3f px, projector %.3f %.3f px; baseline %.4f %% (%.3f vs %.3f mm)\n",
      100 * fx_c,
      100 * fy_c,
      100 * fx_p,
      100 * fy_p,
      cx_c,
      cy_c,
      cx_p,
      cy_p,
      100 * baseline,
      c.T.norm(),
      truth.T.norm());
  // Issue targets: focal lengths within 0.1 %, principal points within 0.5 px, baseline within
  // 0.1 %, reprojection RMS <= 0.1 px at sigma = 1 DN.
  EXPECT_LE(fx_c, 1e-3);
  EXPECT_LE(fy_c, 1e-3);
  EXPECT_LE(fx_p, 1e-3);
  EXPECT_LE(fy_p, 1e-3);
  EXPECT_LE(cx_c, 0.5);
  EXPECT_LE(cy_c, 0.5);
  EXPECT_LE(cx_p, 0.5);
  EXPECT_LE(cy_p, 0.5);
  EXPECT_LE(baseline, 1e-3);
  EXPECT_LE(r.report.camera.stereo_rms_px, 0.1);
  EXPECT_LE(r.report.projector.stereo_rms_px, 0.1);
  // Rotation within 0.05 deg: a 0.1 % baseline at a 17 deg angle is ~this order.
  const double angle = Eigen::AngleAxisd(c.R * truth.R.transpose()).angle() * 180 / M_PI;
  std::printf("rotation error %.4f deg\n", angle);
  EXPECT_LE(angle, 0.05);
  // The rendered shifts are the nominal ones: the estimates agree to a few mrad (noise).
  ASSERT_FALSE(r.report.phase_shifts.empty());
  for (size_t g = 0; g < r.report.phase_shifts.size(); ++g) {
    const auto& est = r.report.phase_shifts[g].second;
    const auto& nom = r.report.nominal_shifts[g].second;
    for (size_t k = 0; k < est.size(); ++k) {
      EXPECT_NEAR(est[k], nom[k], 0.01) << r.report.phase_shifts[g].first << " frame " << k;
    }
  }
}

TEST(CalibrationAccuracyTest, CircleGridCalibrates) {
  const Calibration truth = TestRig();
  BoardCaptureOptions o;
  o.board.kind = BoardKind::kCircleGrid;
  o.board.cols = 7;
  o.board.rows = 5;
  o.board.pitch_mm = 14;
  o.board.margin_mm = 10;
  o.poses = 8;
  const SystemCalibration r = CalibrateSystem(RenderBoardCaptureSet(truth, o));
  std::printf("%s", r.report.BriefReport().c_str());
  ASSERT_TRUE(r.usable);
  EXPECT_NE(r.report.verdict, "bad");
  const double f_err = std::abs(r.calibration.camera.K(0, 0) / truth.camera.K(0, 0) - 1);
  std::printf("circle grid: camera focal error %.4f %%\n", 100 * f_err);
  // Circle centres are imaged ellipse centres, biased by perspective (~0.01 px here), so the
  // tolerance is looser than the checkerboard's 0.1 %.
  EXPECT_LE(f_err, 0.003);
}

TEST(CalibrationAccuracyTest, ParallelBoardsAreDegenerate) {
  const Calibration rig = TestRig();
  BoardCaptureOptions o;
  o.poses = 3;
  o.max_tilt_deg = 2.0;  // every board nearly fronto-parallel
  const SystemCalibration r = CalibrateSystem(RenderBoardCaptureSet(rig, o));
  EXPECT_EQ(r.report.verdict, "bad");
  bool found = false;
  for (const auto& reason : r.report.reasons) {
    found = found || reason.find("degenerate poses") != std::string::npos;
  }
  EXPECT_TRUE(found) << r.report.BriefReport();
}

}  // namespace
}  // namespace fringe
