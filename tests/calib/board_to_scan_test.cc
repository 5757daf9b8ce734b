// End to end on the virtual scanner: synthetic board captures written as a folder, calibrated
// from the folder, and a VDI/VDE 2634-2 style scan (ball bar, sphere) reconstructed with the
// estimated calibration versus the true one.
#include "fringe/calib/board_capture.h"
#include "fringe/calib/calibrate.h"
#include "fringe/core/test_util.h"
#include "fringe/eval/evaluate.h"
#include "fringe/io/calibration_io.h"
#include "fringe/pattern/pattern_set.h"
#include "fringe/pipeline/reconstruct.h"
#include "fringe/sim/scene.h"
#include "fringe/sim/simulator.h"

#include <gtest/gtest.h>

#include <cmath>

namespace fringe {
namespace {

constexpr int kCameraWidth = 640;  // the built-in rig at half resolution keeps this fast

struct ScanFigures {
  double spacing_error_mm = NAN;       // |sphere spacing error| of the ball bar
  double max_abs_size_error_mm = NAN;  // max |P_S| over the spheres
  double rms_mm = NAN;
};

ScanFigures Measure(const Scene& scene, const Calibration& reconstruct_with) {
  const std::vector<PatternSpec> patterns = MakePatternSet(PatternSetOptions());
  const Simulation sim = Simulate(scene, patterns);
  Reconstructor reconstructor(reconstruct_with, patterns);
  Reconstruction rec;
  reconstructor.Reconstruct(sim.images, &rec);
  const EvaluationReport report = Evaluate(rec.xyz, rec.valid, sim.truth);
  ScanFigures f;
  f.rms_mm = report.rms_mm;
  f.max_abs_size_error_mm = 0;
  for (const ObjectFigures& o : report.objects) {
    if (o.kind == "sphere") {
      f.max_abs_size_error_mm = std::max(f.max_abs_size_error_mm, std::abs(o.size_error_mm));
    }
  }
  if (!report.sphere_spacing_errors.empty()) {
    f.spacing_error_mm = std::abs(report.sphere_spacing_errors.front().second);
  }
  return f;
}

TEST(BoardToScanTest, EstimatedCalibrationScansLikeTheTrueOne) {
  const Scene bar = WithCameraWidth(MakeBuiltInScene("ball-bar"), kCameraWidth);
  const Calibration truth = bar.calibration;
  const auto dir = testing::TempDir();
  BoardCaptureOptions o;
  o.poses = 12;
  SimulateBoardCaptures(truth, o, dir);
  ASSERT_TRUE(std::filesystem::exists(dir / "calibration_true.json"));
  const SystemCalibration cal = CalibrateFolder(dir);
  std::printf("%s", cal.report.BriefReport().c_str());
  ASSERT_TRUE(cal.usable);
  EXPECT_NE(cal.report.verdict, "bad");
  WriteCalibration(cal.calibration, dir / "calibration.json");
  WriteCalibrationReport(cal, dir / "calibration_report.json");
  const Calibration estimated = ReadCalibration(dir / "calibration.json");

  const ScanFigures with_truth = Measure(bar, truth);
  const ScanFigures with_estimate = Measure(bar, estimated);
  std::printf(
      "ball bar: spacing error %.4f mm (true calibration) vs %.4f mm (estimated); max |P_S| "
      "%.4f vs %.4f mm; RMS %.4f vs %.4f mm\n",
      with_truth.spacing_error_mm,
      with_estimate.spacing_error_mm,
      with_truth.max_abs_size_error_mm,
      with_estimate.max_abs_size_error_mm,
      with_truth.rms_mm,
      with_estimate.rms_mm);
  // Issue target: sphere-spacing error and P_S at most 2x their values with the true
  // calibration. Both are noise-limited near zero with the truth, so the bound is 2x the true
  // value or 0.02 mm (5e-5 of the 400 mm working distance, below one camera pixel footprint),
  // whichever is larger.
  EXPECT_LE(with_estimate.spacing_error_mm, std::max(2 * with_truth.spacing_error_mm, 0.02));
  EXPECT_LE(with_estimate.max_abs_size_error_mm,
            std::max(2 * with_truth.max_abs_size_error_mm, 0.02));
}

}  // namespace
}  // namespace fringe
