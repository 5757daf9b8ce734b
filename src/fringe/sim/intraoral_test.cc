#include "fringe/sim/intraoral.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <gtest/gtest.h>

#include <cmath>

namespace fringe {
namespace {

using testing::ErrorMessage;

// A U-shaped arch curve like a jaw's occlusal line: a parabola 50 mm wide, 40 mm deep.
std::vector<Eigen::Vector3d> UCurve() {
  std::vector<Eigen::Vector3d> curve;
  for (int i = 0; i <= 200; ++i) {
    const double x = -25.0 + 50.0 * i / 200.0;
    curve.emplace_back(x, -40.0 * (x / 25.0) * (x / 25.0), 0.0);
  }
  return curve;
}

TEST(IntraoralTest, ProbeHasTheFieldAndDepthOfFieldOfAnIntraoralScanner) {
  IntraoralProbeOptions probe;
  const Scene scene = MakeProbeScene(probe);
  std::string why;
  ASSERT_TRUE(scene.calibration.IsValid(&why)) << why;
  const double f = scene.calibration.camera.K(0, 0);
  const double focus = probe.FocusDepthMm();
  // Field at the focus depth: width · z / f = 15 mm by construction, height 3/4 of it.
  EXPECT_NEAR(probe.camera_width * focus / f, 15.0, 1e-9);
  EXPECT_EQ(scene.calibration.camera.height, probe.camera_width * 3 / 4);
  // The f-number keeps the blur within 2 px over the whole 0–20 mm depth of field (and reaches
  // it at the near end, the worse one).
  const double near = probe.standoff_mm, far = probe.standoff_mm + probe.depth_of_field_mm;
  EXPECT_NEAR(std::max(scene.camera.BlurDiameterPx(f, near), scene.camera.BlurDiameterPx(f, far)),
              probe.max_defocus_px,
              1e-9);
  EXPECT_LT(scene.camera.BlurDiameterPx(f, focus), 1e-9);
  // The projector's axis passes through the focus point on the camera axis.
  const Eigen::Vector3d p =
      scene.calibration.R * Eigen::Vector3d(0.0, 0.0, focus) + scene.calibration.T;
  EXPECT_NEAR(p.x(), 0.0, 1e-9);
  EXPECT_NEAR(p.y(), 0.0, 1e-9);
  IntraoralProbeOptions grating;
  grating.projector = ProbeProjector::kGrating;
  EXPECT_EQ(MakeProbeScene(grating).calibration.projector_lens, ProjectorLens::kTelecentric);
}

TEST(IntraoralTest, PiezoShiftErrorsFollowTheModel) {
  IntraoralProbeOptions probe;
  probe.projector = ProbeProjector::kGrating;
  probe.piezo_jitter_rad = 0.0;
  const std::vector<double> nominal = {0.0, M_PI / 2, M_PI, 3 * M_PI / 2};
  const std::vector<double> e = PiezoShiftErrors(probe, nominal, 1);
  for (size_t k = 0; k < nominal.size(); ++k) {
    const double s = nominal[k];
    EXPECT_NEAR(e[k], probe.piezo_gain_error * s + probe.piezo_nonlinearity * s * s / M_PI, 1e-12);
  }
  IntraoralProbeOptions dlp;
  for (double v : PiezoShiftErrors(dlp, nominal, 1)) EXPECT_EQ(v, 0.0);
}

TEST(IntraoralTest, ScanPathSweepsTheArchAtTheGivenSpeed) {
  IntraoralProbeOptions probe;
  ScanPathOptions path;
  path.tremor_mm = 0.0;
  path.tremor_deg = 0.0;
  const std::vector<Eigen::Vector3d> curve = UCurve();
  const std::vector<PatchCapture> patches = MakeScanPath(curve, probe, path, 12);
  double length = 0.0;
  for (size_t i = 1; i < curve.size(); ++i) length += (curve[i] - curve[i - 1]).norm();
  // Three sweeps at 15 mm/s plus two 1 s turns, 10 patches per second.
  const double duration = 3.0 * length / path.speed_mm_s + 2.0 * path.turn_s;
  EXPECT_NEAR(static_cast<double>(patches.size()), duration * path.patches_per_s, 1.5);
  EXPECT_LT(ScanDurationS(patches, probe), 60.0);
  int occlusal = 0, buccal = 0, lingual = 0;
  for (const PatchCapture& p : patches) {
    ASSERT_EQ(p.cam_from_jaw.size(), 12u);
    occlusal += p.pass == ScanPass::kOcclusal;
    buccal += p.pass == ScanPass::kBuccal;
    lingual += p.pass == ScanPass::kLingual;
  }
  EXPECT_GT(occlusal, 0);
  EXPECT_GT(buccal, 0);
  EXPECT_GT(lingual, 0);
  // The occlusal pass looks straight down (−z of the jaw) at the curve from the focus depth.
  const Eigen::Isometry3d jaw_from_cam = patches[3].middle_cam_from_jaw.inverse();
  EXPECT_NEAR(jaw_from_cam.linear().col(2).dot(-Eigen::Vector3d::UnitZ()), 1.0, 1e-9);
  EXPECT_NEAR(jaw_from_cam.translation().z(), probe.FocusDepthMm(), 1e-6);
  // Consecutive patches of a sweep are one speed / rate apart (1.5 mm).
  const double step = (patches[4].middle_cam_from_jaw.inverse().translation() -
                       patches[3].middle_cam_from_jaw.inverse().translation())
                          .norm();
  EXPECT_NEAR(step, path.speed_mm_s / path.patches_per_s, 0.05);
  // Within a patch the probe moves speed × capture time (12 images at 1200 fps = 10 ms).
  const double in_patch = (patches[3].cam_from_jaw.back().inverse().translation() -
                           patches[3].cam_from_jaw.front().inverse().translation())
                              .norm();
  EXPECT_NEAR(in_patch, path.speed_mm_s * 11.0 / probe.camera_fps, 0.01);
  // The buccal pass is tilted by tilt_deg from the occlusal view, towards the outside.
  int seen = 0;
  for (const PatchCapture& p : patches) {
    // The first second of the pass is the turn from the occlusal view.
    if (p.pass != ScanPass::kBuccal || ++seen <= path.turn_s * path.patches_per_s + 1) continue;
    const Eigen::Vector3d view = p.middle_cam_from_jaw.inverse().linear().col(2);
    EXPECT_NEAR(std::acos(-view.z()) * 180.0 / M_PI, path.tilt_deg, 1.0);
  }
}

TEST(IntraoralTest, TremorMovesTheProbeByItsAmplitude) {
  IntraoralProbeOptions probe;
  ScanPathOptions still, shaky;
  still.tremor_mm = still.tremor_deg = 0.0;
  shaky.tremor_mm = 0.1;
  shaky.tremor_deg = 0.0;
  const std::vector<PatchCapture> a = MakeScanPath(UCurve(), probe, still, 12);
  const std::vector<PatchCapture> b = MakeScanPath(UCurve(), probe, shaky, 12);
  ASSERT_EQ(a.size(), b.size());
  double sum2 = 0.0;
  for (size_t k = 0; k < a.size(); ++k) {
    sum2 += (a[k].middle_cam_from_jaw.inverse().translation() -
             b[k].middle_cam_from_jaw.inverse().translation())
                .squaredNorm();
  }
  // Three axes of unit-RMS wobble × 0.1 mm: RMS displacement ≈ 0.1·√3, within sampling error.
  EXPECT_NEAR(std::sqrt(sum2 / a.size()), 0.1 * std::sqrt(3.0), 0.05);
}

TEST(IntraoralTest, BadOptionsThrowTheExactError) {
  IntraoralProbeOptions probe;
  probe.field_width_mm = -1.0;
  EXPECT_EQ(ErrorMessage([&] { MakeProbeScene(probe); }),
            "probe.field_width_mm: must be finite and > 0 (got -1)");
  ScanPathOptions path;
  path.tilt_deg = 90.0;
  EXPECT_EQ(ErrorMessage([&] { MakeScanPath(UCurve(), IntraoralProbeOptions(), path, 12); }),
            "path.tilt_deg: must be in [0, 85] (got 90)");
  ScanPathOptions fast;
  fast.patches_per_s = 200.0;
  EXPECT_EQ(ErrorMessage([&] { MakeScanPath(UCurve(), IntraoralProbeOptions(), fast, 12); }),
            "scan path: a patch of 12 images takes 10 ms at 1200 fps, longer than the 5 ms "
            "between patches (200 patches/s)");
  EXPECT_EQ(ErrorMessage([] { ParseScanPass("side"); }),
            "unknown scan pass \"side\" (expected occlusal, buccal, lingual or bite)");
  EXPECT_EQ(ErrorMessage([] { ParseProbeProjector("laser"); }),
            "unknown probe projector \"laser\" (expected dlp or grating)");
}

}  // namespace
}  // namespace fringe
