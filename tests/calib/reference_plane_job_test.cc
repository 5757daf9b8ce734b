// End to end on the virtual scanner: a reference-plane scanner (the half-sphere under a
// telecentric projector, the dissertation's Case 2) calibrated from simulated captures of the
// reference plane and of planes at known heights (or one inclined plane) by the job behind
// `fringe calibrate-reference-plane`, then the half-sphere reconstructed by the job behind
// `fringe reconstruct --calibration` and compared with the simulator's ground truth.
#include "fringe/jobs/reference_plane_job.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/io/calibration_io.h"
#include "fringe/io/ground_truth.h"
#include "fringe/jobs/jobs.h"
#include "fringe/pattern/pattern_set.h"
#include "fringe/sim/scene.h"
#include "fringe/sim/simulator.h"

#include <gtest/gtest.h>

#include <cmath>

namespace fringe {
namespace {

namespace fs = std::filesystem;

// The reference plane of the scene lies at camera depth 200 mm; the plane frame has z up
// towards the camera (docs/calibration.md §5): X_plane = R·X_cam + C.
const Eigen::Matrix3d kPlaneFromCamera = Eigen::Vector3d(1, -1, -1).asDiagonal();
const Eigen::Vector3d kCameraCenter(0, 0, 200);

// The paper's set-up evaluates continuous fringes (no projector pixel staircase, which under
// pixel-grid sampling adds a phase ripple of ~0.02 rad, 40 um of height, that no
// phase-to-height model removes). `noisy`: an 8-bit camera with sigma = 1 DN at the same
// exposure instead of the scene's noise-free 16-bit render.
Scene BaseScene(bool noisy) {
  Scene scene = MakeBuiltInScene("half-sphere-collimated");
  scene.projector.sampling = PatternSampling::kAnalytic;
  scene.projector.blur_px = 0.0;  // blur applies to the pixel grid only
  if (noisy) {
    scene.illumination.projector_dn /= 257.0;
    scene.illumination.ambient_dn /= 257.0;
    scene.sensor.bit_depth = 8;
    scene.sensor.noise_sigma_dn = 1.0;
  }
  return scene;
}

// The geometry a user would know: the calibrated camera, its pose above the plane, the
// collimated light direction and the fringe frequency on the plane (nominal values).
ReferencePlaneGeometry Geometry(const Scene& scene) {
  const Calibration& c = scene.calibration;
  ReferencePlaneGeometry g;
  g.camera = c.camera;
  g.R = kPlaneFromCamera;
  g.camera_center = kCameraCenter;
  g.illumination = Illumination::kCollimated;
  // The light travels along the telecentric projector's +z axis.
  g.light_direction = kPlaneFromCamera * (c.R.transpose() * Eigen::Vector3d::UnitZ());
  // Φ = 2π·periods·u/W_p with u = m_x·(r_1·X + T_x) + c_x: along plane x (= camera x),
  // f0 = periods·m_x·R(0,0)/W_p.
  const double periods = 64;
  g.fringe_frequency_per_mm = periods * c.projector.K(0, 0) * c.R(0, 0) / c.projector.width;
  return g;
}

// Writes a simulated scan of `scene` with only `plane` in it (or the whole scene if null),
// each capture with its own noise seed.
void WriteScan(const Scene& base, const Primitive* plane, const fs::path& folder, uint64_t seed) {
  Scene scene = base;
  scene.sensor.seed = seed;
  if (plane != nullptr) scene.objects = {*plane};
  const std::vector<PatternSpec> patterns = MakePatternSet(PatternSetOptions());
  WriteSimulation(scene, patterns, Simulate(scene, patterns), folder);
}

// A plane at `height` mm above the reference plane with plane-frame normal `normal` through
// plane-frame point (0, 0, height).
Primitive PlaneAt(double height, const Eigen::Vector3d& normal = Eigen::Vector3d::UnitZ()) {
  Primitive p = BaseScene(false).objects.front();  // the scene's reference plane
  EXPECT_EQ(p.kind, PrimitiveKind::kPlane);
  p.center = kPlaneFromCamera.transpose() * (Eigen::Vector3d(0, 0, height) - kCameraCenter);
  p.normal = kPlaneFromCamera.transpose() * normal.normalized();  // towards the camera: -z
  return p;
}

struct Fixture {
  fs::path dir, geometry, reference, object;
  std::vector<std::pair<double, fs::path>> planes;
  fs::path inclined;
  Eigen::Vector3d inclined_point{0, 0, 2.5};
  Eigen::Vector3d inclined_normal{0.04, 0.02, 1.0};
};

Fixture MakeScans(bool noisy) {
  Fixture f;
  f.dir = fs::temp_directory_path() /
          (std::string("fringe_reference_plane_job_test_") + (noisy ? "noisy" : "clean"));
  fs::remove_all(f.dir);
  const Scene base = BaseScene(noisy);
  f.geometry = f.dir / "rig.json";
  fs::create_directories(f.dir);
  WriteReferencePlaneCalibration(Geometry(base), f.geometry);
  const Primitive ref = PlaneAt(0.0);
  f.reference = f.dir / "reference" / "scan.json";
  uint64_t seed = 11;
  WriteScan(base, &ref, f.reference.parent_path(), seed++);
  // Heights spanning the half-sphere's 4 mm.
  for (double h : {1.0, 2.0, 3.0, 4.5}) {
    const Primitive p = PlaneAt(h);
    const fs::path scan =
        f.dir / ("plane_" + std::to_string(static_cast<int>(10 * h))) / "scan.json";
    WriteScan(base, &p, scan.parent_path(), seed++);
    f.planes.emplace_back(h, scan);
  }
  const Primitive tilted = PlaneAt(f.inclined_point.z(), f.inclined_normal);
  f.inclined = f.dir / "inclined" / "scan.json";
  WriteScan(base, &tilted, f.inclined.parent_path(), seed++);
  f.object = f.dir / "object" / "scan.json";
  WriteScan(base, nullptr, f.object.parent_path(), seed++);
  return f;
}

const Fixture& Scans(bool noisy = false) {
  static const Fixture clean = MakeScans(false);
  if (!noisy) return clean;
  static const Fixture with_noise = MakeScans(true);
  return with_noise;
}

struct Measured {
  double rms_mm = NAN, completeness = NAN;
  long gross = -1;
};

Measured Reconstruct(const fs::path& calibration,
                     const std::string& carrier,
                     const std::string& name,
                     bool noisy = false) {
  const Fixture& f = Scans(noisy);
  ReconstructJob job;
  job.scan = f.object;
  job.calibration = calibration;
  job.carrier = carrier;
  job.xyz_map = f.dir / (name + "_xyz.tiff");
  job.cloud = f.dir / (name + ".ply");
  const nlohmann::json rec = RunReconstructJob(job);
  EXPECT_EQ(rec["model"], "reference-plane");
  EvaluateJob eval;
  eval.cloud = job.xyz_map;
  eval.truth = f.object.parent_path() / "truth";
  const nlohmann::json e = RunEvaluateJob(eval);
  Measured m;
  m.rms_mm = e["rms_mm"].get<double>();
  m.completeness = e["completeness"].get<double>();
  m.gross = e["gross_outliers"].get<long>();
  std::printf("%-28s carrier %-10s rms %.5f mm, completeness %.4f, gross %ld, points %ld\n",
              name.c_str(),
              carrier.c_str(),
              m.rms_mm,
              m.completeness,
              m.gross,
              rec["points"].get<long>());
  return m;
}

// Calibrates; returns the file and sets *worst_plane_rms_mm and *sensitivity (median
// |dΔΦ/dh|, rad/mm).
fs::path Calibrate(PhaseHeightFit method,
                   const std::string& name,
                   bool noisy = false,
                   double* worst_plane_rms_mm = nullptr,
                   double* sensitivity = nullptr) {
  const Fixture& f = Scans(noisy);
  CalibrateReferencePlaneJob job;
  job.geometry = f.geometry;
  job.reference = f.reference;
  job.planes = f.planes;
  job.method = method;
  if (method == PhaseHeightFit::kInclined || method == PhaseHeightFit::kInclinedQuadratic) {
    job.inclined = f.inclined;
    job.inclined_point = f.inclined_point;
    job.inclined_normal = f.inclined_normal;
  }
  job.output = f.dir / (name + ".json");
  const nlohmann::json summary = RunCalibrateReferencePlaneJob(job);
  std::printf("%s", summary["summary"].get<std::string>().c_str());
  if (worst_plane_rms_mm != nullptr) *worst_plane_rms_mm = summary["worst_plane_rms_mm"];
  if (sensitivity != nullptr) *sensitivity = summary["fit"]["median_sensitivity_rad_per_mm"];
  if (!noisy) {
    // Noise-free 16-bit renders: a model that holds reproduces the planes to the phase
    // quantisation, ~1 um; 3 um is the paper's upper figure.
    EXPECT_LE(summary["worst_plane_rms_mm"].get<double>(), 0.003) << name;
  }
  return job.output;
}

// Target (DESIGN.md §4, intraoral paper, noise-free simulation): half-sphere r = 4 mm,
// 512×512, RMS 0.001–0.003 mm; 0.003 mm is the bound. Completeness: the band of pixels around
// the camera ray parallel to the light (x ≈ 110 px, Q_x = -30 mm: no parallax) is not
// measured (sensitivity below a quarter of the median, ~14 % of the field); of the rest, 99 %.
constexpr double kRmsBoundMm = 0.003;
constexpr double kCompleteness = 0.85;

TEST(ReferencePlaneJobTest, PerPixelLinearFromPlanes) {
  const fs::path cal = Calibrate(PhaseHeightFit::kLinear, "linear");
  const ReferencePlaneSystem sys = ReadReferencePlaneSystem(cal);
  EXPECT_EQ(sys.method, PhaseHeightMethod::kPerPixel);
  EXPECT_EQ(sys.maps.degree, 1);
  EXPECT_FALSE(sys.reference_phase.empty());
  EXPECT_EQ(sys.fringe_periods, 64);
  const Measured m = Reconstruct(cal, "reference", "linear");
  EXPECT_LE(m.rms_mm, kRmsBoundMm);
  EXPECT_GE(m.completeness, kCompleteness);
  EXPECT_EQ(m.gross, 0);
}

TEST(ReferencePlaneJobTest, PerPixelQuadraticFromPlanes) {
  const fs::path cal = Calibrate(PhaseHeightFit::kQuadratic, "quadratic");
  EXPECT_TRUE(fs::exists(cal.parent_path() / "quadratic_phase_height_a.tiff"));
  const Measured m = Reconstruct(cal, "reference", "quadratic");
  EXPECT_LE(m.rms_mm, kRmsBoundMm);
  EXPECT_GE(m.completeness, kCompleteness);
}

TEST(ReferencePlaneJobTest, InclinedPlaneWithCalibratedCamera) {
  const fs::path cal = Calibrate(PhaseHeightFit::kInclined, "inclined");
  const Measured m = Reconstruct(cal, "reference", "inclined");
  EXPECT_LE(m.rms_mm, kRmsBoundMm);
  EXPECT_GE(m.completeness, kCompleteness);
}

TEST(ReferencePlaneJobTest, GeometryModelAndCarrierFits) {
  const fs::path cal = Calibrate(PhaseHeightFit::kGeometry, "geometry");
  const Measured exact = Reconstruct(cal, "reference", "geometry");
  EXPECT_LE(exact.rms_mm, kRmsBoundMm);
  // With a telecentric projector the reference fringes are linear on the plane: a plane fit
  // over the bare plane around the object (and P-PMP's quadratic) recover the carrier.
  const fs::path linear = Calibrate(PhaseHeightFit::kLinear, "linear_fit");
  for (const std::string carrier : {"plane", "polynomial"}) {
    const Measured m = Reconstruct(linear, carrier, "linear_" + carrier);
    EXPECT_LE(m.rms_mm, kRmsBoundMm) << carrier;
    EXPECT_GE(m.completeness, kCompleteness) << carrier;
  }
}

// 8-bit, sigma = 1 DN, every capture with its own noise: the noise law of DESIGN §4 mapped to
// height. sigma_phi = sqrt(2/N)·sigma_I/B (N = 4) per capture; ΔΦ of two captures has
// sqrt(2)·sigma_phi; height sigma = that / |dΔΦ/dh|. The planes' residuals and the object's
// RMS must stay within 1.3x that prediction (the fitted per-pixel K adds its own noise,
// ~0.5 % of the height from four planes, and the object's B differs from the plane's on the
// sphere's flanks).
TEST(ReferencePlaneJobTest, NoisyCapturesFollowTheNoiseLaw) {
  const Fixture& f = Scans(true);
  const GroundTruth truth = ReadGroundTruth(f.object.parent_path() / "truth");
  // The prediction per pixel, with its own B and sensitivity K = dh/dΔΦ (the linear maps),
  // over the measured pixels; RMS over them.
  const fs::path linear = Calibrate(PhaseHeightFit::kLinear, "noisy_sensitivity", true);
  const ReferencePlaneSystem sys = ReadReferencePlaneSystem(linear);
  double sum = 0;
  long n = 0;
  for (int y = 0; y < truth.modulation.rows; ++y) {
    for (int x = 0; x < truth.modulation.cols; ++x) {
      const double b = truth.modulation(y, x), k = std::abs(sys.maps.b(y, x));
      if (!(b > 0) || !std::isfinite(k) || !(1.0 / k >= sys.min_sensitivity_rad_per_mm)) continue;
      const double sigma_phi = std::sqrt(2.0 / 4.0) * 1.0 / b;
      sum += 2.0 * sigma_phi * sigma_phi * k * k;
      ++n;
    }
  }
  ASSERT_GT(n, 1000);
  const double predicted = std::sqrt(sum / n);
  for (const PhaseHeightFit method : {PhaseHeightFit::kLinear, PhaseHeightFit::kGeometry}) {
    double worst = NAN;
    const std::string name = std::string("noisy_") + ToString(method);
    const fs::path cal = Calibrate(method, name, true, &worst);
    const Measured m = Reconstruct(cal, "reference", name, true);
    std::printf("%s: predicted height RMS %.4f mm; worst plane RMS %.4f, object RMS %.4f mm\n",
                name.c_str(),
                predicted,
                worst,
                m.rms_mm);
    EXPECT_LE(worst, 1.3 * predicted) << name;
    EXPECT_LE(m.rms_mm, 1.3 * predicted) << name;
    EXPECT_GE(m.completeness, kCompleteness) << name;
    EXPECT_EQ(m.gross, 0) << name;
  }
}

TEST(ReferencePlaneJobTest, ErrorsNameTheProblem) {
  const Fixture& f = Scans();
  CalibrateReferencePlaneJob job;
  job.geometry = f.geometry;
  job.reference = f.reference;
  job.method = PhaseHeightFit::kQuadratic;
  job.planes = {f.planes[0]};
  job.output = f.dir / "never.json";
  try {
    RunCalibrateReferencePlaneJob(job);
    ADD_FAILURE() << "quadratic with one plane accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("at least 3 --plane"), std::string::npos) << e.what();
  }
  // A calibration without a reference phase and no --reference.
  ReferencePlaneSystem sys;
  sys.geometry = Geometry(BaseScene(false));
  WriteReferencePlaneSystem(sys, f.dir / "bare.json");
  ReconstructJob rec;
  rec.scan = f.object;
  rec.calibration = f.dir / "bare.json";
  try {
    RunReconstructJob(rec);
    ADD_FAILURE() << "reference subtraction without a reference accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--reference"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace fringe
