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
#include <cstdint>
#include <vector>

namespace fringe {
namespace {

// The built-in rig at half resolution (640×512) keeps this under a minute. A user calibrates
// at full resolution, where the same feature precision in pixels is twice as fine in angle:
// half resolution is the harder case.
constexpr int kCameraWidth = 640;

struct ScanFigures {
  double spacing_error_mm = NAN;       // sphere spacing error of the ball bar (signed)
  double spacing_sigma_mm = NAN;       // its standard uncertainty from the two sphere fits
  double max_abs_size_error_mm = NAN;  // max |P_S| over the spheres
  double size_sigma_mm = NAN;          // the largest P_S uncertainty of the fits
  double rms_mm = NAN;
};

ScanFigures Measure(const Simulation& sim,
                    const std::vector<PatternSpec>& patterns,
                    const Calibration& reconstruct_with) {
  Reconstructor reconstructor(reconstruct_with, patterns);
  Reconstruction rec;
  reconstructor.Reconstruct(sim.images, &rec);
  const EvaluationReport report = Evaluate(rec.xyz, rec.valid, sim.truth);
  ScanFigures f;
  f.rms_mm = report.rms_mm;
  f.max_abs_size_error_mm = 0;
  f.size_sigma_mm = 0;
  for (const ObjectFigures& o : report.objects) {
    if (o.kind == "sphere") {
      f.max_abs_size_error_mm = std::max(f.max_abs_size_error_mm, std::abs(o.size_error_mm));
      f.size_sigma_mm = std::max(f.size_sigma_mm, o.size_error_sigma_mm);
    }
  }
  if (!report.sphere_spacing_errors.empty()) {
    f.spacing_error_mm = report.sphere_spacing_errors.front().second;
    f.spacing_sigma_mm = report.sphere_spacing_sigmas_mm.front();
  }
  return f;
}

double Rms(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x * x;
  return std::sqrt(s / v.size());
}

TEST(BoardToScanTest, EstimatedCalibrationScansLikeTheTrueOne) {
  const Scene bar = WithCameraWidth(MakeBuiltInScene("ball-bar"), kCameraWidth);
  const Calibration truth = bar.calibration;
  const auto dir = testing::TempDir();
  BoardCaptureOptions o;  // the defaults: 24 poses, sigma = 1 DN, 8 bit
  SimulateBoardCaptures(truth, o, dir);
  ASSERT_TRUE(std::filesystem::exists(dir / "calibration_true.json"));
  const SystemCalibration cal = CalibrateFolder(dir);
  std::printf("%s", cal.report.BriefReport().c_str());
  ASSERT_TRUE(cal.usable);
  EXPECT_NE(cal.report.verdict, "bad");
  WriteCalibration(cal.calibration, dir / "calibration.json");
  WriteCalibrationReport(cal, dir / "calibration_report.json");
  const Calibration estimated = ReadCalibration(dir / "calibration.json");
  std::printf("baseline %.4f mm vs true %.4f mm (%.4f %%)\n",
              estimated.T.norm(),
              truth.T.norm(),
              100 * (estimated.T.norm() / truth.T.norm() - 1));

  // The spacing error and P_S of one noisy scan are random numbers of a few um even with the
  // true calibration. Both calibrations reconstruct the same images (the noise is common),
  // and the figures are RMS over several noise realisations of the scan, so the ratio
  // compares what the calibration adds with the scan's own noise.
  const std::vector<PatternSpec> patterns = MakePatternSet(PatternSetOptions());
  std::vector<double> spacing_true, spacing_est, size_true, size_est;
  double spacing_sigma = 0, size_sigma = 0;
  for (uint64_t seed : {1, 2, 3, 4}) {
    Scene scene = bar;
    scene.sensor.seed = seed;
    const Simulation sim = Simulate(scene, patterns);
    const ScanFigures t = Measure(sim, patterns, truth);
    const ScanFigures e = Measure(sim, patterns, estimated);
    std::printf(
        "scan seed %d: spacing error %+.4f (true calibration) vs %+.4f mm (estimated), fit "
        "sigma %.4f mm; max |P_S| %.4f vs %.4f mm (sigma %.4f); RMS %.4f vs %.4f mm\n",
        static_cast<int>(seed),
        t.spacing_error_mm,
        e.spacing_error_mm,
        t.spacing_sigma_mm,
        t.max_abs_size_error_mm,
        e.max_abs_size_error_mm,
        t.size_sigma_mm,
        t.rms_mm,
        e.rms_mm);
    spacing_true.push_back(t.spacing_error_mm);
    spacing_est.push_back(e.spacing_error_mm);
    size_true.push_back(t.max_abs_size_error_mm);
    size_est.push_back(e.max_abs_size_error_mm);
    spacing_sigma = std::max(spacing_sigma, t.spacing_sigma_mm);
    size_sigma = std::max(size_sigma, t.size_sigma_mm);
  }
  const double st = Rms(spacing_true), se = Rms(spacing_est);
  const double pt = Rms(size_true), pe = Rms(size_est);
  std::printf(
      "ball bar over %zu scans: RMS spacing error %.4f (true) vs %.4f mm (estimated) = %.2fx; "
      "RMS max |P_S| %.4f vs %.4f mm = %.2fx; fit sigmas %.4f, %.4f mm\n",
      spacing_true.size(),
      st,
      se,
      se / st,
      pt,
      pe,
      pe / pt,
      spacing_sigma,
      size_sigma);
  // Issue target: sphere-spacing error and P_S at most 2x their values with the true
  // calibration (RMS over the scans above).
  EXPECT_LE(se, 2 * st);
  EXPECT_LE(pe, 2 * pt);
}

}  // namespace
}  // namespace fringe
