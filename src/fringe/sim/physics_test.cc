// Laws of the virtual scanner's optics and sensor (docs/simulation.md): the sensor's
// mean–variance law, thin-lens defocus of camera and projector, the pixel-grid projector,
// gamma harmonics and the 2f ripple of phase-shift detuning (DESIGN.md §4), motion, shadows
// and interreflection, the new built-in scenes.
#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/sim/scene_test_util.h"
#include "fringe/sim/simulator.h"
#include "fringe/sim/tracer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

namespace fringe {
namespace {

using testing::Fit;
using testing::FitNStep;
using testing::FrontalPlaneScene;
using testing::Inner;
using testing::NarrowCalibration;
using testing::NStep;
using testing::PixelDn;
using testing::Sci;
using testing::TestPlane;
using testing::TestSphere;

constexpr double kPi = std::numbers::pi;

// ---- Sensor -------------------------------------------------------------------------------

// Flat white target, physical noise: per pixel over 48 frames, the temporal mean m and
// variance v follow v = K·m + (K·σ_read)² + 1/12 with K = gain·(2^bits − 1)/full_well.
TEST(Sensor, MeanAndVarianceFollowShotReadAndQuantization) {
  for (const int bits : {8, 10, 12, 16}) {
    for (const double level : {0.15, 0.6}) {
      Scene scene = FrontalPlaneScene();
      scene.sensor.noise_model = NoiseModel::kPhysical;
      scene.sensor.bit_depth = bits;
      scene.sensor.full_well_e = 20000.0;
      scene.sensor.read_noise_e = 12.0;
      scene.sensor.gain = 1.0;
      const double max_dn = std::ldexp(1.0, bits) - 1.0;
      scene.illumination.projector_dn = 0.8 * max_dn;
      const double k = max_dn / scene.sensor.full_well_e;
      constexpr int kFrames = 48;
      std::vector<PatternSpec> patterns(kFrames, PatternSpec::Flat(level));
      const TracedScene traced = TraceScene(scene);
      Scene ideal = scene;
      ideal.sensor.noise_model = NoiseModel::kGaussian;
      const TracedScene traced_ideal = TraceScene(ideal);
      cv::Mat expected;
      ShadePattern(traced_ideal, patterns[0], 0, &expected);
      std::vector<cv::Mat> images(kFrames);
      for (int f = 0; f < kFrames; ++f) ShadePattern(traced, patterns[f], f, &images[f]);
      double sum_v = 0.0, sum_pred = 0.0, max_mean_err = 0.0;
      long n = 0;
      for (int y = 0; y < expected.rows; ++y) {
        for (int x = 0; x < expected.cols; ++x) {
          double m = 0.0, m2 = 0.0;
          for (int f = 0; f < kFrames; ++f) {
            const double v = PixelDn(images[f], x, y);
            m += v;
            m2 += v * v;
          }
          m /= kFrames;
          const double var = (m2 - kFrames * m * m) / (kFrames - 1);
          sum_v += var;
          const double pred = k * m + k * k * 144.0 + 1.0 / 12.0;
          sum_pred += pred;
          // The mean is unbiased: within 5 standard errors (+ rounding of the ideal image).
          max_mean_err =
              std::max(max_mean_err,
                       (std::abs(m - PixelDn(expected, x, y)) - 0.5) / std::sqrt(pred / kFrames));
          ++n;
        }
      }
      SCOPED_TRACE(::testing::Message() << bits << " bits, level " << level);
      // 19200 pixels × 47 degrees of freedom: the mean variance is known to ±0.1 %; 5 % is
      // the tolerance.
      EXPECT_NEAR(sum_v / sum_pred, 1.0, 0.05);
      EXPECT_LT(max_mean_err, 5.5);
      RecordProperty("variance_ratio_" + std::to_string(bits) + "_" + Sci(level),
                     Sci(sum_v / sum_pred));
    }
  }
}

TEST(Sensor, FullWellSaturatesAndTheResponseCurveBends) {
  Scene scene = FrontalPlaneScene();
  scene.sensor.noise_model = NoiseModel::kPhysical;
  scene.sensor.bit_depth = 12;
  scene.sensor.gain = 2.0;  // full scale at half the full well
  scene.illumination.projector_dn = 4000.0;
  cv::Mat image;
  ShadePattern(TraceScene(scene), PatternSpec::Flat(1.0), 0, &image);
  double lo = 0, hi = 0;
  cv::minMaxLoc(image, &lo, &hi);
  EXPECT_EQ(lo, 4095.0);  // 2·4000 DN expected, clipped at full scale: no noise left
  scene.sensor.gain = 1.0;
  scene.sensor.noise_model = NoiseModel::kGaussian;
  scene.illumination.projector_dn = 1000.0;
  scene.sensor.response_gamma = 0.5;
  const TracedScene traced = TraceScene(scene);
  const double linear = traced.projector_dn(60, 80);  // noise-free linear DN of white
  ShadePattern(traced, PatternSpec::Flat(1.0), 0, &image);
  EXPECT_NEAR(PixelDn(image, 80, 60), 4095.0 * std::sqrt(linear / 4095.0), 0.5 + 1e-9);
  scene.sensor.exposure = 2.0;
  scene.sensor.response_gamma = 1.0;
  ShadePattern(TraceScene(scene), PatternSpec::Flat(1.0), 0, &image);
  EXPECT_NEAR(PixelDn(image, 80, 60), 2.0 * linear, 0.5 + 1e-9);
}

// ---- Defocus ------------------------------------------------------------------------------

// Camera thin lens: fringe modulation falls as the blur disc's transfer function
// 2·J1(πc/p)/(πc/p), c = A·fx·|z − z_f|/(z·z_f) px, p = fringe period px.
TEST(Defocus, CameraModulationFollowsTheThinLens) {
  Scene scene = FrontalPlaneScene();
  scene.camera.samples_per_pixel = 64;
  scene.camera.pixel_pitch_um = 5.0;  // f = 10 mm
  const double periods = 100.0;       // ≈ 8 px per period on the camera
  const auto patterns = NStep(4, periods);
  const Simulation focused = Simulate(scene, patterns);
  for (const double focus : {280.0, 270.0}) {
    Scene blurred = scene;
    blurred.camera.f_number = 2.0;
    blurred.camera.focus_distance_mm = focus;
    const double c = blurred.camera.BlurDiameterPx(2000.0, 300.0);
    const Simulation sim = Simulate(blurred, patterns);
    const Fit a = FitNStep(focused.images, 4), b = FitNStep(sim.images, 4);
    double sum_ratio = 0.0, sum_pred = 0.0;
    int n = 0;
    for (int y = 1; y + 1 < 120; ++y) {
      for (int x = 1; x + 1 < 160; ++x) {
        if (!Inner(a.modulation, x, y, 12)) continue;
        // Local period from the true phase gradient.
        const double g =
            std::hypot(WrapAngle(sim.truth.phase(y, x + 1) - sim.truth.phase(y, x - 1)),
                       WrapAngle(sim.truth.phase(y + 1, x) - sim.truth.phase(y - 1, x))) /
            2.0;
        const double arg = kPi * c * g / (2.0 * kPi);
        sum_pred += 2.0 * std::cyl_bessel_j(1.0, arg) / arg;
        sum_ratio += b.modulation(y, x) / a.modulation(y, x);
        ++n;
      }
    }
    SCOPED_TRACE(::testing::Message() << "blur " << c << " px");
    EXPECT_GT(c, 2.0);
    // Stratified 8 × 8 lens samples: the per-pixel estimate scatters by ~1 %, the mean
    // over ~10⁴ pixels by far less; 2 % covers the lens-sampling bias.
    EXPECT_NEAR(sum_ratio / n, sum_pred / n, 0.02);
    EXPECT_LT(sum_ratio / n, 0.95);  // visibly lower
    RecordProperty("camera_mtf_" + Sci(c), Sci(sum_ratio / n) + " vs " + Sci(sum_pred / n));
  }
}

// Projector thin lens (pixel grid): the blur is a Gaussian of σ = c/4 projector px, so the
// modulation ratio is exp(−2π²σ²/p²), p = projector period in pixels.
TEST(Defocus, ProjectorModulationFollowsTheThinLens) {
  Scene scene = FrontalPlaneScene();
  scene.projector.sampling = PatternSampling::kPixelGrid;
  scene.projector.pattern_bits = 16;
  const double periods = 800.0 / 7.0;  // p = 7 projector px
  const auto patterns = NStep(4, periods);
  const Simulation focused = Simulate(scene, patterns);
  Scene blurred = scene;
  blurred.projector.f_number = 2.0;
  blurred.projector.pixel_pitch_um = 7.6;
  blurred.projector.focus_distance_mm = 320.0;
  const TracedScene traced = TraceScene(blurred);
  const Simulation sim = Simulate(blurred, patterns);
  const Fit a = FitNStep(focused.images, 4), b = FitNStep(sim.images, 4);
  const Eigen::Vector3d Xp = scene.calibration.R * Eigen::Vector3d(0, 0, 300) + scene.calibration.T;
  const double c = blurred.projector.BlurDiameterPx(2000.0, Xp.z());
  const double sigma = c / 4.0;
  const double predicted = std::exp(-2.0 * kPi * kPi * sigma * sigma / 49.0);
  double sum = 0.0;
  int n = 0;
  for (int y = 0; y < 120; ++y) {
    for (int x = 0; x < 160; ++x) {
      if (!Inner(a.modulation, x, y) || !sim.truth.lit_visible(y, x)) continue;
      sum += b.modulation(y, x) / a.modulation(y, x);
      ++n;
    }
  }
  EXPECT_GT(c, 1.5);
  EXPECT_LT(c, 2.8);  // inside the 6-tap kernel
  // The depth (hence c) varies by ±3 % across the tilted view of the projector.
  EXPECT_NEAR(sum / n, predicted, 0.01);
  RecordProperty("projector_mtf", Sci(sum / n) + " vs " + Sci(predicted));
  (void)traced;
}

// ---- Pixel grid ---------------------------------------------------------------------------

// A coarse projector (160 px, 2.3 mm pixels at 300 mm) seen by a fine camera (0.15 mm pixels):
// each camera pixel shows the quantized value of the projector pixel it falls in, and the
// gaps between emitters (fill factor) are dark.
TEST(PixelGrid, CameraSeesTheQuantizedProjectorPixels) {
  Scene scene = FrontalPlaneScene();
  scene.calibration = NarrowCalibration(160, 100, 130.0);
  scene.projector.sampling = PatternSampling::kPixelGrid;
  const PatternSpec pattern = PatternSpec::Sinusoid(Axis::kX, 7.3, 0.4);
  for (const double fill : {1.0, 0.49}) {
    scene.projector.fill_factor = fill;
    const Simulation sim = Simulate(scene, std::vector<PatternSpec>{pattern});
    const TracedScene traced = TraceScene(scene);
    const double aperture = std::sqrt(fill);
    double max_err = 0.0;
    int checked = 0, dark = 0;
    for (int y = 0; y < 120; ++y) {
      for (int x = 0; x < 160; ++x) {
        if (!sim.truth.lit_visible(y, x)) continue;
        const cv::Vec2f uv = sim.truth.projector_uv(y, x);
        const double iu = std::round(uv[0]), iv = std::round(uv[1]);
        const double du = std::abs(uv[0] - iu), dv = std::abs(uv[1] - iv);
        const double white = traced.projector_dn(y, x);
        // Footprint: 0.065 projector px per camera pixel, a Gaussian of σ ≈ 0.02 px: 5σ.
        const double margin = 0.1;
        double expected;
        if (du < 0.5 * aperture - margin && dv < 0.5 * aperture - margin) {
          const double q = std::round(PatternValue(pattern, iu, iv, 160, 100) * 255.0) / 255.0;
          expected = white * q / fill;
        } else if (du > 0.5 * aperture + margin || dv > 0.5 * aperture + margin) {
          expected = 0.0;
          ++dark;
        } else {
          continue;
        }
        max_err = std::max(max_err, std::abs(PixelDn(sim.images[0], x, y) - expected));
        ++checked;
      }
    }
    SCOPED_TRACE(fill);
    EXPECT_GT(checked, 8000);
    // Rounding + the Gaussian tail beyond 5σ (3e-7 of white).
    EXPECT_LE(max_err, 0.5 + 0.05);
    if (fill < 1.0) EXPECT_GT(dark, 2000);
    if (fill == 1.0) EXPECT_EQ(dark, 0);
  }
}

// A telecentric projector: u = m_x·X_p + c_x exactly, the same brightness at every depth (no
// falloff) and the incidence angle of its axis.
TEST(Collimated, ProjectsOrthographicallyAtItsIncidenceAngle) {
  const Scene scene = MakeBuiltInScene("half-sphere-collimated");
  const Simulation sim = Simulate(scene, std::vector<PatternSpec>{PatternSpec::Flat(1.0)});
  const TracedScene traced = TraceScene(scene);
  const Calibration& c = scene.calibration;
  double max_err = 0.0;
  int lit = 0;
  for (int y = 0; y < 512; y += 3) {
    for (int x = 0; x < 512; x += 3) {
      if (!sim.truth.lit_visible(y, x)) continue;
      ++lit;
      const cv::Vec3f p = sim.truth.xyz(y, x);
      const Eigen::Vector3d xp = c.R * Eigen::Vector3d(p[0], p[1], p[2]) + c.T;
      const double u = c.projector.K(0, 0) * xp.x() + c.projector.K(0, 2);
      max_err = std::max(max_err, std::abs(u - sim.truth.projector_uv(y, x)[0]));
      // On the plane, white = ρ·projector_dn·cos(8.53°) everywhere.
      if (sim.truth.object_id(y, x) == 1 && sim.truth.shadow(y, x) == 0) {
        EXPECT_NEAR(
            traced.projector_dn(y, x), 0.8 * 40000.0 * std::cos(std::atan(30.0 / 200.0)), 1e-2);
      }
    }
  }
  EXPECT_GT(lit, 20000);
  EXPECT_LT(max_err, 1e-3);  // float32 truth
}

// ---- Gamma: harmonic law ------------------------------------------------------------------

// Projector gamma 2.2 on a full-range fringe: peak phase error 0.29 rad (N = 3) and 10.6 mrad
// (N = 4), the harmonic law of DESIGN.md §4.
TEST(Gamma, ProducesTheHarmonicErrorsOfTheDesign) {
  Scene scene = FrontalPlaneScene();
  scene.projector.gamma = 2.2;
  for (const auto& [n, peak] : {std::pair{3, 0.2909}, std::pair{4, 0.01063}}) {
    const auto patterns = NStep(n, 20.0);
    const Simulation sim = Simulate(scene, patterns);
    const Fit fit = FitNStep(sim.images, n);
    double max_err = 0.0;
    for (int y = 0; y < 120; ++y) {
      for (int x = 0; x < 160; ++x) {
        if (!sim.truth.lit_visible(y, x)) continue;
        max_err = std::max(max_err, std::abs(WrapAngle(fit.phase(y, x) - sim.truth.phase(y, x))));
      }
    }
    SCOPED_TRACE(n);
    // 16-bit noise-free camera: quantization moves the phase by < 1e-4 rad.
    EXPECT_NEAR(max_err, peak, 0.03 * peak);
    RecordProperty("gamma_peak_error_N" + std::to_string(n), Sci(max_err));
  }
}

// ---- Detuning: phase-shifter error and motion ---------------------------------------------

// Amplitude of the 2f component of e(Φ) = a + b·cos 2Φ + c·sin 2Φ over the given samples.
double TwoFAmplitude(const std::vector<double>& phi, const std::vector<double>& err) {
  Eigen::MatrixXd a(phi.size(), 3);
  Eigen::VectorXd b(phi.size());
  for (size_t i = 0; i < phi.size(); ++i) {
    a(i, 0) = 1.0;
    a(i, 1) = std::cos(2.0 * phi[i]);
    a(i, 2) = std::sin(2.0 * phi[i]);
    b(i) = err[i];
  }
  const Eigen::Vector3d x = a.colPivHouseholderQr().solve(b);
  return std::hypot(x(1), x(2));
}

// A linear phase-shifter miscalibration (actual shift of image k = 2πk/4 + k·Δ) gives a 2f
// ripple of amplitude Δ/2 for 4-step least squares.
TEST(Detuning, ShiftErrorsGiveTheTwoFRipple) {
  Scene scene = FrontalPlaneScene();
  const double delta = 0.03;
  scene.frames.shift_errors_rad = {0.0, delta, 2.0 * delta, 3.0 * delta};
  const Simulation sim = Simulate(scene, NStep(4, 20.0));
  const Fit fit = FitNStep(sim.images, 4);
  std::vector<double> phi, err;
  for (int y = 0; y < 120; ++y) {
    for (int x = 0; x < 160; ++x) {
      if (!sim.truth.lit_visible(y, x)) continue;
      phi.push_back(sim.truth.phase(y, x));
      err.push_back(WrapAngle(fit.phase(y, x) - sim.truth.phase(y, x)));
    }
  }
  const double amplitude = TwoFAmplitude(phi, err);
  EXPECT_NEAR(amplitude, delta / 2.0, 0.02 * delta / 2.0);
  RecordProperty("ripple_over_law", Sci(amplitude / (delta / 2.0)));
}

// A plane moving along the optical axis between the 4 frames: the phase of each pixel
// advances by Δ(x) per frame (from the truth of frames 0 and 1), the same detuning: a 2f
// ripple of Δ/2.
TEST(Detuning, ConveyorMotionGivesTheTwoFRipple) {
  Scene scene = FrontalPlaneScene();
  scene.frames.velocity_mm_per_frame = Eigen::Vector3d(0.0, 0.0, 0.1);
  EXPECT_FALSE(scene.frames.IsStatic());
  const auto patterns = NStep(4, 20.0);
  const Simulation sim = Simulate(scene, patterns);
  const SceneTracer tracer(scene.objects);
  const TracedScene frame1 = TraceSceneFrame(scene, tracer, 1);
  // Frame 1's truth: the plane 0.02 mm further.
  EXPECT_NEAR(frame1.truth.xyz(60, 80)[2] - sim.truth.xyz(60, 80)[2], 0.1, 1e-4);
  const Fit fit = FitNStep(sim.images, 4);
  const double scale = 2.0 * kPi * 20.0 / 800.0;
  std::vector<double> phi, err;
  double delta_sum = 0.0;
  for (int y = 0; y < 120; ++y) {
    for (int x = 0; x < 160; ++x) {
      if (!sim.truth.lit_visible(y, x) || !frame1.truth.lit_visible(y, x)) continue;
      const double delta =
          scale * (frame1.truth.projector_uv(y, x)[0] - sim.truth.projector_uv(y, x)[0]);
      phi.push_back(sim.truth.phase(y, x));
      err.push_back(WrapAngle(fit.phase(y, x) - sim.truth.phase(y, x)) / delta);  // in units of Δ
      delta_sum += delta;
    }
  }
  const double mean_delta = delta_sum / phi.size();
  EXPECT_GT(std::abs(mean_delta), 0.01);
  // Normalised by Δ(x): the law predicts 1/2 (the mean offset is 3/2).
  EXPECT_NEAR(TwoFAmplitude(phi, err), 0.5, 0.03);
  RecordProperty("motion_ripple_over_delta", Sci(TwoFAmplitude(phi, err)));
}

TEST(Frames, HandheldTrajectoryIsSmoothAndStartsAtIdentity) {
  const auto poses = MakeHandheldTrajectory(12, 0.5, 0.3, Eigen::Vector3d(0, 0, 300), 7);
  ASSERT_EQ(poses.size(), 12u);
  EXPECT_TRUE(poses[0].isApprox(Eigen::Isometry3d::Identity(), 1e-12));
  for (size_t k = 1; k < poses.size(); ++k) {
    EXPECT_LT((poses[k].translation() - poses[k - 1].translation()).norm(), 2.0);
    const double angle = Eigen::AngleAxisd(poses[k].linear()).angle();
    EXPECT_LT(angle, 0.3 * 1.8 * kPi / 180.0);
  }
  Scene scene = FrontalPlaneScene();
  scene.frames.poses = poses;
  EXPECT_THROW_MSG(Simulate(scene, std::vector<PatternSpec>(13, PatternSpec::Flat(1.0))),
                   InvalidArgumentError,
                   "frames.poses: one pose per image needed");
  const Simulation sim = Simulate(scene, std::vector<PatternSpec>(4, PatternSpec::Flat(1.0)));
  EXPECT_EQ(sim.images.size(), 4u);
}

// ---- Shadows, specular, interreflection, ground truth -------------------------------------

TEST(Truth, MasksAndPhaseAreConsistent) {
  Scene scene = FrontalPlaneScene();
  scene.objects.push_back(TestSphere(Eigen::Vector3d(0, 0, 285), 6.0));
  const Simulation sim = Simulate(scene, NStep(4, 16.0));
  int shadow = 0, lit = 0;
  for (int y = 0; y < 120; ++y) {
    for (int x = 0; x < 160; ++x) {
      EXPECT_EQ(sim.truth.visible(y, x), 1);
      EXPECT_FALSE(sim.truth.shadow(y, x) && sim.truth.lit_visible(y, x));
      shadow += sim.truth.shadow(y, x);
      if (sim.truth.lit_visible(y, x)) {
        ++lit;
        EXPECT_NEAR(sim.truth.phase(y, x),
                    2.0 * kPi * 16.0 * sim.truth.projector_uv(y, x)[0] / 800.0,
                    1e-4);
      } else {
        EXPECT_TRUE(std::isnan(sim.truth.phase(y, x)));
      }
    }
  }
  EXPECT_GT(shadow, 200);  // the sphere's shadow on the plane
  EXPECT_GT(lit, 10000);
  EXPECT_EQ(sim.truth.phase_periods, 16.0);
  const auto dir = testing::TempDir();
  WriteSimulation(scene, NStep(4, 16.0), sim, dir);
  const GroundTruth back = ReadGroundTruth(dir / "truth");
  EXPECT_EQ(cv::norm(back.shadow, sim.truth.shadow, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(back.visible, sim.truth.visible, cv::NORM_INF), 0.0);
  EXPECT_EQ(back.phase_periods, 16.0);
  EXPECT_EQ(back.phase_axis, "x");
}

TEST(Surface, SpecularLobePeaksAtTheMirrorDirection) {
  Scene scene = FrontalPlaneScene();
  scene.objects[0].specular = 0.5;
  scene.objects[0].shininess = 200.0;
  const TracedScene traced = TraceScene(scene);
  // Mirror direction: the half vector between camera and projector is the plane normal where
  // the camera ray and the projector ray are symmetric: x ≈ 30 mm at 300 mm is out of view, so
  // brightness rises monotonically towards the projector side (+x).
  EXPECT_GT(traced.projector_dn(60, 159), traced.projector_dn(60, 0));
  scene.objects[0].specular = 0.0;
  const TracedScene lambert = TraceScene(scene);
  EXPECT_GT(traced.projector_dn(60, 159), lambert.projector_dn(60, 159));
}

// A checkerboard albedo texture (planar map, 4 mm tiles of 2 × 2 texels) modulates the image:
// dark texels reflect 0.2 of the light of bright ones; the texture survives the scene file.
TEST(Surface, TextureModulatesTheAlbedo) {
  Scene scene = FrontalPlaneScene();
  auto texture = std::make_shared<cv::Mat>(2, 2, CV_32FC1);
  texture->at<float>(0, 0) = texture->at<float>(1, 1) = 1.0f;
  texture->at<float>(0, 1) = texture->at<float>(1, 0) = 0.2f;
  scene.objects[0].texture = texture;
  scene.objects[0].texture_size_mm = 4.0;
  scene.objects[0].albedo = 1.0;
  const TracedScene traced = TraceScene(scene);
  double lo = 1e9, hi = 0.0;
  // Row 53 sees y ≈ −1 mm: the centres of a row of texels (y = ±1 mm within a tile).
  for (int x = 0; x < 160; ++x) {
    lo = std::min(lo, static_cast<double>(traced.projector_dn(53, x)));
    hi = std::max(hi, static_cast<double>(traced.projector_dn(53, x)));
  }
  // Bilinear between texel centres: the extremes are the texel values, up to the pixels'
  // 0.075 mm (3.75 % of a texel) from the nearest centre in x and y, and cos θ_p (< 1 %).
  EXPECT_NEAR(lo / hi, 0.2, 0.04);
  const auto dir = testing::TempDir();
  WriteSceneJson(scene, dir / "scene.json");
  const Scene back = ReadSceneJson(dir / "scene.json");
  ASSERT_TRUE(back.objects[0].texture);
  EXPECT_EQ(cv::norm(*back.objects[0].texture, *texture, cv::NORM_INF), 0.0);
  EXPECT_EQ(back.objects[0].texture_size_mm, 4.0);
}

TEST(Interreflection, ConcaveCornersGetSecondLightConvexObjectsDoNot) {
  Scene sphere = FrontalPlaneScene();
  sphere.objects = {TestSphere(Eigen::Vector3d(0, 0, 300), 5.0)};
  Scene with = sphere;
  with.illumination.interreflection = true;
  const PatternSpec flat = PatternSpec::Flat(1.0);
  cv::Mat a, b;
  ShadePattern(TraceScene(sphere), flat, 0, &a);
  ShadePattern(TraceScene(with), flat, 0, &b);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);  // a convex object cannot see itself

  // A V-groove: two planes meeting at 90° along the y axis.
  Scene groove = FrontalPlaneScene();
  groove.objects = {TestPlane(Eigen::Vector3d(0, 0, 300), Eigen::Vector3d(1, 0, -1).normalized()),
                    TestPlane(Eigen::Vector3d(0, 0, 300), Eigen::Vector3d(-1, 0, -1).normalized())};
  groove.illumination.interreflection = true;
  groove.illumination.interreflection_samples = 64;
  Scene direct = groove;
  direct.illumination.interreflection = false;
  ShadePattern(TraceScene(direct), flat, 0, &a);
  ShadePattern(TraceScene(groove), flat, 0, &b);
  double gain = 0.0;
  int n = 0;
  for (int x = 20; x < 140; ++x) {
    if (PixelDn(a, x, 60) > 100.0) {
      gain += PixelDn(b, x, 60) / PixelDn(a, x, 60);
      ++n;
    }
  }
  ASSERT_GT(n, 50);
  // Each face sees the other over a quarter of its hemisphere's cosine-weighted solid angle
  // (≤ 0.5 near the fold): ρ·(0..0.5) = 0–40 % more light with albedo 0.8.
  EXPECT_GT(gain / n, 1.05);
  EXPECT_LT(gain / n, 1.45);
}

// ---- Built-in scenes ----------------------------------------------------------------------

TEST(BuiltInScene, NewScenesRenderAndSeeTheirObjects) {
  for (const std::string name : {"jig",
                                 "half-sphere",
                                 "half-sphere-collimated",
                                 "vdi-sphere",
                                 "vdi-ball-bar",
                                 "vdi-plate",
                                 "tooth",
                                 "face",
                                 "steps"}) {
    SCOPED_TRACE(name);
    Scene scene = MakeBuiltInScene(name);
    std::string why;
    ASSERT_TRUE(scene.IsValid(&why)) << why;
    scene = WithCameraWidth(scene, 128);
    const Simulation sim = Simulate(scene, std::vector<PatternSpec>{PatternSpec::Flat(1.0)});
    std::vector<int> count(scene.objects.size() + 1, 0);
    int lit = 0;
    for (int y = 0; y < sim.truth.object_id.rows; ++y) {
      for (int x = 0; x < sim.truth.object_id.cols; ++x) {
        ++count[sim.truth.object_id(y, x)];
        lit += sim.truth.lit_visible(y, x);
      }
    }
    for (size_t i = 1; i < count.size(); ++i) {
      EXPECT_GT(count[i], 3) << scene.objects[i - 1].name;
    }
    // Most of what is seen is lit (the rest: shadows and faces turned from the projector).
    EXPECT_GT(lit, 0.6 * cv::countNonZero(sim.truth.visible)) << name;
    double max_v = 0.0;
    cv::minMaxLoc(sim.images[0], nullptr, &max_v);
    EXPECT_LT(max_v, scene.sensor.MaxDn());  // nothing saturates in white light
  }
  EXPECT_EQ(MakeBuiltInScene("face").calibration.camera.width, 1280);
  EXPECT_EQ(MakeBuiltInScene("face").calibration.camera.height, 1024);
  const Scene half = MakeBuiltInScene("half-sphere");
  EXPECT_EQ(half.calibration.camera.width, 512);
  EXPECT_EQ(half.calibration.camera.K(0, 0), 973.0);
  EXPECT_NEAR(half.calibration.ProjectorCenterInCamera().norm(), 30.0, 1e-9);
  EXPECT_EQ(BuiltInSceneDescriptions().size(), BuiltInSceneNames().size());
}

TEST(SceneJson, NewKeysRoundTrip) {
  Scene scene = MakeBuiltInScene("tooth");
  scene.camera.samples_per_pixel = 4;
  scene.frames.shift_errors_rad = {0.0, 0.01};
  scene.frames.velocity_mm_per_frame = Eigen::Vector3d(0.1, 0, 0);
  const auto dir = testing::TempDir();
  WriteSceneJson(scene, dir / "scene.json");
  EXPECT_TRUE(std::filesystem::exists(dir / "tooth.ply"));
  const Scene back = ReadSceneJson(dir / "scene.json");
  ASSERT_EQ(back.objects.size(), 1u);
  EXPECT_EQ(back.objects[0].kind, PrimitiveKind::kMesh);
  EXPECT_EQ(back.objects[0].mesh->triangles.size(), scene.objects[0].mesh->triangles.size());
  EXPECT_EQ(back.objects[0].specular, 0.05);
  EXPECT_EQ(back.sensor.noise_model, NoiseModel::kPhysical);
  EXPECT_EQ(back.sensor.bit_depth, 12);
  EXPECT_EQ(back.projector.sampling, PatternSampling::kPixelGrid);
  EXPECT_EQ(back.projector.fill_factor, 0.92);
  EXPECT_EQ(back.camera.samples_per_pixel, 4);
  EXPECT_EQ(back.frames.shift_errors_rad, scene.frames.shift_errors_rad);
  EXPECT_EQ(back.frames.velocity_mm_per_frame, scene.frames.velocity_mm_per_frame);

  Scene bad = scene;
  bad.camera.samples_per_pixel = 3;
  std::string why;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_EQ(why, "camera.samples_per_pixel: must be a square 1, 4, 9, ... <= 1024 (got 3)");
  bad = scene;
  bad.projector.sampling = PatternSampling::kAnalytic;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_NE(why.find("need \"pixel-grid\" sampling"), std::string::npos) << why;
  EXPECT_THROW_MSG(ParseNoiseModel("pink"),
                   InvalidArgumentError,
                   "unknown noise model \"pink\" (expected one of gaussian, physical)");
}

}  // namespace
}  // namespace fringe
