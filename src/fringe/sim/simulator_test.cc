#include "fringe/sim/simulator.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/io/scan.h"
#include "fringe/sim/scene_test_util.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <tbb/global_control.h>

#include <cmath>
#include <iomanip>
#include <limits>
#include <numbers>
#include <sstream>

namespace fringe {
namespace {

using testing::Sci;
using testing::SmallCalibration;
using testing::SmallPlaneScene;
using testing::TestPlane;
using testing::TestSphere;

// Noise-free pixel value the physics of docs/simulation.md predicts, from the ground truth:
// gain·albedo·ambient + (2B/(1-black))·(black + (1-black)·P(u, v)), B = truth modulation.
double ExpectedDn(
    const Scene& scene, const GroundTruth& truth, const PatternSpec& pattern, int x, int y) {
  const int id = truth.object_id(y, x);
  if (id == 0) return 0.0;
  const double reflect = scene.sensor.gain * scene.objects[id - 1].albedo;
  double value = reflect * scene.illumination.ambient_dn;
  if (truth.lit_visible(y, x)) {
    const double black = scene.illumination.black_level;
    const double white = 2.0 * truth.modulation(y, x) / (1.0 - black);
    const cv::Vec2f uv = truth.projector_uv(y, x);
    value += white * (black + (1.0 - black) * PatternValue(pattern,
                                                           uv[0],
                                                           uv[1],
                                                           scene.calibration.projector.width,
                                                           scene.calibration.projector.height));
  }
  return value;
}

double PixelDn(const cv::Mat& image, int x, int y) {
  return image.depth() == CV_8U ? image.at<uint8_t>(y, x) : image.at<uint16_t>(y, x);
}

TEST(Simulate, PlaneTruthIsTheAnalyticPlane) {
  Scene scene = SmallPlaneScene();
  const Primitive& plane = scene.objects[0];
  const Eigen::Vector3d n = plane.normal.normalized();
  const PinholeModel& camera = scene.calibration.camera;

  // Double-precision ray cast: on the plane to 1e-6 mm (rounding of O(300 mm) values in double
  // is ~1e-13 mm; the tolerance is the figure the truth is meant to support).
  double max_plane_mm = 0.0;
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const Eigen::Vector3d d = camera.Ray(Eigen::Vector2d(x, y));
      RayHit hit;
      ASSERT_TRUE(IntersectScene(scene.objects,
                                 Eigen::Vector3d::Zero(),
                                 d,
                                 0.0,
                                 std::numeric_limits<double>::infinity(),
                                 &hit));
      max_plane_mm = std::max(max_plane_mm, std::abs(n.dot(hit.point - plane.center)));
      // Closed form: X = d·(n·c)/(n·d).
      const Eigen::Vector3d expected = d * (n.dot(plane.center) / n.dot(d));
      ASSERT_LT((hit.point - expected).norm(), 1e-6);
    }
  }
  EXPECT_LT(max_plane_mm, 1e-6);

  // The stored map is float32: each coordinate is rounded to 2^-24 relative, so |ΔX| <=
  // sqrt(3)·2^-24·|X| (≈ 3e-5 mm at 300 mm). Its reprojection then lands within
  // f·|ΔX|/Z ≈ 2e-5 px of the pixel centre; 1e-3 px leaves margin for the undistortion
  // tolerance.
  const Simulation sim = Simulate(scene, std::vector<PatternSpec>{PatternSpec::Flat(1.0)});
  const GroundTruth& truth = sim.truth;
  double max_xyz_err = 0.0, max_reproj_px = 0.0, sum_sq = 0.0;
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const cv::Vec3f p = truth.xyz(y, x);
      const Eigen::Vector3d X(p[0], p[1], p[2]);
      const Eigen::Vector3d d = camera.Ray(Eigen::Vector2d(x, y));
      const Eigen::Vector3d expected = d * (n.dot(plane.center) / n.dot(d));
      const double err = (X - expected).norm();
      EXPECT_LE(err, std::sqrt(3.0) * std::ldexp(expected.norm(), -24)) << x << "," << y;
      max_xyz_err = std::max(max_xyz_err, err);
      sum_sq += err * err;
      max_reproj_px = std::max(max_reproj_px, (camera.Project(X) - Eigen::Vector2d(x, y)).norm());
      EXPECT_EQ(truth.object_id(y, x), 1);
      EXPECT_EQ(truth.lit_visible(y, x), 1) << x << "," << y;
      const cv::Vec3f nt = truth.normal(y, x);
      // The camera sees the side whose normal points back at it (n·d < 0).
      const Eigen::Vector3d seen = n.dot(d) < 0 ? n : Eigen::Vector3d(-n);
      EXPECT_LT((Eigen::Vector3d(nt[0], nt[1], nt[2]) - seen).norm(), 1e-6);
    }
  }
  EXPECT_LT(max_reproj_px, 1e-3);
  RecordProperty("max_xyz_error_mm", Sci(max_xyz_err));
  RecordProperty("rms_xyz_error_mm", Sci(std::sqrt(sum_sq / camera.width / camera.height)));
  RecordProperty("max_reprojection_px", Sci(max_reproj_px));
  ASSERT_EQ(truth.objects.size(), 1u);
  EXPECT_EQ(truth.objects[0].kind, "plane");
  EXPECT_LT((truth.objects[0].normal - n).norm(), 1e-15);
}

TEST(Simulate, ModulationFollowsTheRadiometricLaw) {
  Scene scene = SmallPlaneScene();
  scene.objects[0].albedo = 0.6;
  scene.sensor.gain = 1.3;
  const Simulation sim = Simulate(scene, std::vector<PatternSpec>{PatternSpec::Flat(0.5)});
  const Eigen::Vector3d cp = scene.calibration.ProjectorCenterInCamera();
  const double d_ref = (scene.objects[0].center - cp).norm();  // one object: its centre.
  EXPECT_NEAR(scene.ReferenceDistanceMm(), d_ref, 1e-12);
  double max_rel = 0.0;
  for (int y = 0; y < sim.truth.xyz.rows; ++y) {
    for (int x = 0; x < sim.truth.xyz.cols; ++x) {
      const cv::Vec3f p = sim.truth.xyz(y, x);
      const cv::Vec3f nv = sim.truth.normal(y, x);
      const Eigen::Vector3d X(p[0], p[1], p[2]), nrm(nv[0], nv[1], nv[2]);
      const double dist = (cp - X).norm();
      const double cos_p = nrm.dot(cp - X) / dist;
      const double b = 1.3 * 0.6 * scene.illumination.projector_dn * cos_p *
                       std::pow(d_ref / dist, 2) * (1.0 - scene.illumination.black_level) / 2.0;
      max_rel = std::max(max_rel, std::abs(sim.truth.modulation(y, x) - b) / b);
    }
  }
  // float32 storage of xyz, normal and B: a few 1e-7 relative.
  EXPECT_LT(max_rel, 1e-5);
}

TEST(Simulate, NoiseFreeSinusoidsEqualTheFormulaAtTheTrueProjectorPixel) {
  Scene scene;
  scene.calibration = SmallCalibration();
  scene.objects.push_back(
      TestPlane(Eigen::Vector3d(0, 0, 320), Eigen::Vector3d(0.1, -0.05, -1.0).normalized()));
  scene.objects.push_back(TestSphere(Eigen::Vector3d(-10, 5, 280), 25.0));
  scene.sensor.noise_sigma_dn = 0.0;
  std::vector<PatternSpec> patterns;
  for (int k = 0; k < 4; ++k) {
    patterns.push_back(PatternSpec::Sinusoid(Axis::kX, 8.0, k * std::numbers::pi / 2));
  }
  patterns.push_back(PatternSpec::Sinusoid(Axis::kY, 5.0, 0.3));
  patterns.push_back(PatternSpec::Gray(Axis::kX, 2, 4));
  const Simulation sim = Simulate(scene, patterns);
  ASSERT_EQ(sim.images.size(), patterns.size());
  // Rounding to integers: |error| <= 0.5 DN. The formula is evaluated at the float32 truth
  // (u, v): 1e-5 px of rounding moves an 8-period fringe by 3e-6 rad, < 1e-3 DN.
  // Gray images are discontinuous: skip pixels within 1e-3 px of a stripe edge.
  constexpr double kTolDn = 0.5 + 1e-3;
  int lit = 0;
  for (size_t k = 0; k < patterns.size(); ++k) {
    double max_err = 0.0, sum_sq = 0.0;
    int count = 0;
    for (int y = 0; y < sim.truth.xyz.rows; ++y) {
      for (int x = 0; x < sim.truth.xyz.cols; ++x) {
        if (patterns[k].kind == PatternKind::kGray && sim.truth.lit_visible(y, x)) {
          const double s = (sim.truth.projector_uv(y, x)[0] + 0.5) * 16.0 / 160.0;
          if (std::abs(s - std::round(s)) < 1e-4) continue;
        }
        const double err =
            PixelDn(sim.images[k], x, y) - ExpectedDn(scene, sim.truth, patterns[k], x, y);
        max_err = std::max(max_err, std::abs(err));
        sum_sq += err * err;
        ++count;
        if (k == 0) lit += sim.truth.lit_visible(y, x);
      }
    }
    SCOPED_TRACE(patterns[k].Describe());
    EXPECT_LE(max_err, kTolDn);
    // Rounding errors of smoothly varying values are uniform: RMS ≈ 1/sqrt(12) = 0.289.
    EXPECT_LT(std::sqrt(sum_sq / count), 0.35);
    RecordProperty("max_error_dn_" + std::to_string(k), Sci(max_err));
  }
  EXPECT_GT(lit, 15000);  // most of the 19200 pixels are lit.

  // The 4-step estimate of B from the images: each sample is off by <= 0.5 DN, so
  // |B_est - B| <= (2/N)·N·0.5 = 1 DN.
  double max_b_err = 0.0;
  for (int y = 0; y < sim.truth.xyz.rows; ++y) {
    for (int x = 0; x < sim.truth.xyz.cols; ++x) {
      if (!sim.truth.lit_visible(y, x)) continue;
      double s = 0.0, c = 0.0;
      for (int k = 0; k < 4; ++k) {
        const double i = PixelDn(sim.images[k], x, y);
        s += i * std::sin(k * std::numbers::pi / 2);
        c += i * std::cos(k * std::numbers::pi / 2);
      }
      const double b = 0.5 * std::hypot(s, c);
      max_b_err = std::max(max_b_err, std::abs(b - sim.truth.modulation(y, x)));
    }
  }
  EXPECT_LE(max_b_err, 1.0);
  RecordProperty("max_modulation_error_dn", Sci(max_b_err));
}

// True when the segment from X to the projector centre crosses the sphere (closed form).
double SegmentSphereClearance(const Eigen::Vector3d& X,
                              const Eigen::Vector3d& cp,
                              const Primitive& sphere) {
  const Eigen::Vector3d d = cp - X;
  const double t = std::clamp((sphere.center - X).dot(d) / d.squaredNorm(), 0.0, 1.0);
  return (X + t * d - sphere.center).norm() - sphere.radius;
}

TEST(Simulate, ASphereCastsAShadowThatSeesAmbientOnly) {
  Scene scene;
  scene.calibration = SmallCalibration();
  scene.objects.push_back(TestPlane(Eigen::Vector3d(0, 0, 330), Eigen::Vector3d(0, 0, -1)));
  scene.objects.push_back(TestSphere(Eigen::Vector3d(0, 0, 250), 20.0));
  scene.sensor.noise_sigma_dn = 0.0;
  scene.illumination.ambient_dn = 12.0;
  const std::vector<PatternSpec> patterns = {PatternSpec::Flat(1.0)};
  const Simulation sim = Simulate(scene, patterns);
  const Eigen::Vector3d cp = scene.calibration.ProjectorCenterInCamera();
  const double ambient = scene.objects[0].albedo * 12.0;
  int shadowed = 0, boundary = 0;
  for (int y = 0; y < sim.truth.xyz.rows; ++y) {
    for (int x = 0; x < sim.truth.xyz.cols; ++x) {
      if (sim.truth.object_id(y, x) != 1) continue;
      const cv::Vec3f p = sim.truth.xyz(y, x);
      const double clearance =
          SegmentSphereClearance(Eigen::Vector3d(p[0], p[1], p[2]), cp, scene.objects[1]);
      // float32 xyz moves the segment by ~3e-5 mm: decide only away from the shadow edge.
      if (std::abs(clearance) < 1e-3) {
        ++boundary;
        continue;
      }
      const bool in_shadow = clearance < 0;
      EXPECT_EQ(sim.truth.lit_visible(y, x), in_shadow ? 0 : 1) << x << "," << y;
      if (in_shadow) {
        ++shadowed;
        EXPECT_EQ(PixelDn(sim.images[0], x, y), std::round(ambient));
        EXPECT_EQ(sim.truth.modulation(y, x), 0.0f);
        EXPECT_TRUE(std::isnan(sim.truth.projector_uv(y, x)[0]));
      } else {
        EXPECT_GT(PixelDn(sim.images[0], x, y), 2 * ambient);
      }
    }
  }
  EXPECT_GT(shadowed, 300);
  RecordProperty("shadow_pixels", shadowed);
  RecordProperty("boundary_pixels_skipped", boundary);

  // Without shadow rays the same pixels are lit.
  SimulationOptions no_shadows;
  no_shadows.shadows = false;
  const Simulation lit = Simulate(scene, patterns, no_shadows);
  int plane_lit = 0, plane = 0;
  for (int y = 0; y < lit.truth.xyz.rows; ++y) {
    for (int x = 0; x < lit.truth.xyz.cols; ++x) {
      if (lit.truth.object_id(y, x) != 1) continue;
      ++plane;
      plane_lit += lit.truth.lit_visible(y, x);
    }
  }
  EXPECT_EQ(plane_lit, plane);
}

TEST(Simulate, RaysThatHitNothingSeeZeroPlusNoise) {
  Scene scene;
  scene.calibration = SmallCalibration();
  scene.objects.push_back(TestSphere(Eigen::Vector3d(0, 0, 300), 30.0));
  scene.sensor.noise_sigma_dn = 0.0;
  const std::vector<PatternSpec> patterns = {PatternSpec::Flat(1.0)};
  Simulation sim = Simulate(scene, patterns);
  int background = 0;
  for (int y = 0; y < sim.truth.xyz.rows; ++y) {
    for (int x = 0; x < sim.truth.xyz.cols; ++x) {
      if (sim.truth.object_id(y, x) != 0) continue;
      ++background;
      EXPECT_EQ(PixelDn(sim.images[0], x, y), 0.0);
      EXPECT_TRUE(std::isnan(sim.truth.xyz(y, x)[2]));
      EXPECT_EQ(sim.truth.lit_visible(y, x), 0);
    }
  }
  ASSERT_GT(background, 10000);
  // With noise: round(n) clipped at 0 is 0 when n < 0.5, probability Φ(0.5/σ) = Φ(0.25) =
  // 0.5987 for σ = 2. Binomial standard error with ~13000 pixels: 0.0043; 0.02 ≈ 4.6 of them.
  scene.sensor.noise_sigma_dn = 2.0;
  sim = Simulate(scene, patterns);
  int zeros = 0;
  for (int y = 0; y < sim.truth.xyz.rows; ++y) {
    for (int x = 0; x < sim.truth.xyz.cols; ++x) {
      if (sim.truth.object_id(y, x) == 0) zeros += PixelDn(sim.images[0], x, y) == 0.0;
    }
  }
  EXPECT_NEAR(static_cast<double>(zeros) / background, 0.5987, 0.02);
}

// Residuals image - noise-free prediction over all hit pixels.
std::vector<double> Residuals(const Scene& scene,
                              const Simulation& sim,
                              const PatternSpec& p,
                              int image) {
  std::vector<double> r;
  for (int y = 0; y < sim.truth.xyz.rows; ++y) {
    for (int x = 0; x < sim.truth.xyz.cols; ++x) {
      if (sim.truth.object_id(y, x) == 0) continue;
      r.push_back(PixelDn(sim.images[image], x, y) - ExpectedDn(scene, sim.truth, p, x, y));
    }
  }
  return r;
}

void MeanStd(const std::vector<double>& v, double* mean, double* std_dev) {
  double s = 0.0, s2 = 0.0;
  for (double x : v) s += x;
  *mean = s / v.size();
  for (double x : v) s2 += (x - *mean) * (x - *mean);
  *std_dev = std::sqrt(s2 / (v.size() - 1));
}

TEST(Simulate, NoiseStdMatchesSigmaPlusQuantization) {
  for (const auto& [bits, sigma, projector_dn] :
       {std::tuple{8, 2.0, 200.0}, std::tuple{8, 0.8, 200.0}, std::tuple{16, 40.0, 40000.0}}) {
    Scene scene = SmallPlaneScene();
    scene.sensor.bit_depth = bits;
    scene.sensor.noise_sigma_dn = sigma;
    scene.illumination.projector_dn = projector_dn;
    const PatternSpec flat = PatternSpec::Flat(0.5);
    const std::vector<PatternSpec> patterns = {flat, flat};
    const Simulation sim = Simulate(scene, patterns);
    EXPECT_DOUBLE_EQ(sim.truth.noise_sigma_dn, std::sqrt(sigma * sigma + 1.0 / 12.0));
    for (int image = 0; image < 2; ++image) {
      const std::vector<double> r = Residuals(scene, sim, flat, image);
      double mean, std_dev;
      MeanStd(r, &mean, &std_dev);
      SCOPED_TRACE("bits " + std::to_string(bits) + " sigma " + std::to_string(sigma));
      // 19200 samples: the sample std has relative standard error 1/sqrt(2N) = 0.51 %, so 3 %
      // is ~6 standard errors. Quantization adds 1/12 DN² (Sheppard); for σ >= 0.8 DN its
      // deviation from 1/12 is below exp(-2π²σ²) < 1e-5 DN².
      EXPECT_NEAR(std_dev / sim.truth.noise_sigma_dn, 1.0, 0.03);
      // The mean of N samples has standard error σ/sqrt(N) = 0.0072·σ; 5 of them.
      EXPECT_LT(std::abs(mean), 5.0 * sim.truth.noise_sigma_dn / std::sqrt(r.size()));
      if (bits == 16) {
        // σ = 40 DN: quantization is negligible and the residuals are N(0, σ_eff²). Fractions
        // within ±1σ and ±2σ: 0.6827 and 0.9545, binomial standard errors 0.0034 and 0.0015
        // for 19200 pixels; 5 of them.
        int within1 = 0, within2 = 0;
        for (double v : r) {
          within1 += std::abs(v) < sim.truth.noise_sigma_dn;
          within2 += std::abs(v) < 2.0 * sim.truth.noise_sigma_dn;
        }
        EXPECT_NEAR(static_cast<double>(within1) / r.size(), 0.6827, 5 * 0.0034);
        EXPECT_NEAR(static_cast<double>(within2) / r.size(), 0.9545, 5 * 0.0015);
      }
      RecordProperty("std_over_sigma_" + std::to_string(bits) + "bit_sigma" + Sci(sigma) +
                         "_image" + std::to_string(image),
                     Sci(std_dev / sim.truth.noise_sigma_dn));
    }
  }
}

TEST(Simulate, SaturationClipsAtTheTopOfTheRange) {
  for (int bits : {8, 16}) {
    Scene scene = SmallPlaneScene();
    scene.sensor.bit_depth = bits;
    scene.illumination.projector_dn = bits == 8 ? 600.0 : 150000.0;
    const Simulation sim = Simulate(scene, std::vector<PatternSpec>{PatternSpec::Flat(1.0)});
    const cv::Mat& image = sim.images[0];
    EXPECT_EQ(image.type(), bits == 8 ? CV_8UC1 : CV_16UC1);
    double min_v, max_v;
    cv::minMaxLoc(image, &min_v, &max_v);
    const double top = bits == 8 ? 255.0 : 65535.0;
    EXPECT_EQ(max_v, top);
    // Every pixel's noise-free value is above the top (by > 5σ): all saturated.
    EXPECT_EQ(cv::countNonZero(image == top), image.total()) << bits;
  }
}

TEST(Simulate, SixteenBitOutputHasSixteenBitValues) {
  Scene scene = SmallPlaneScene();
  scene.sensor.bit_depth = 16;
  scene.sensor.noise_sigma_dn = 0.0;
  scene.illumination.projector_dn = 40000.0;
  scene.illumination.ambient_dn = 2000.0;
  const PatternSpec p = PatternSpec::Sinusoid(Axis::kX, 4.0, 0.0);
  const Simulation sim = Simulate(scene, std::vector<PatternSpec>{p});
  ASSERT_EQ(sim.images[0].type(), CV_16UC1);
  double min_v, max_v;
  cv::minMaxLoc(sim.images[0], &min_v, &max_v);
  EXPECT_GT(max_v, 30000.0);
  EXPECT_GT(min_v, 255.0);  // the ambient floor alone is 0.8·2000 = 1600 DN.
  double max_err = 0.0;
  for (int y = 0; y < sim.images[0].rows; ++y) {
    for (int x = 0; x < sim.images[0].cols; ++x) {
      max_err = std::max(
          max_err, std::abs(PixelDn(sim.images[0], x, y) - ExpectedDn(scene, sim.truth, p, x, y)));
    }
  }
  // Rounding (0.5 DN) plus float32 storage of B (~1e-7 relative of 3e4 DN = 3e-3 DN) and of
  // (u, v): 1e-5 px · 2π·4/160 rad/px · 3e4 DN ≈ 0.05 DN.
  EXPECT_LE(max_err, 0.6);
}

TEST(Simulate, NoiseIsDeterministicAndIndependentAcrossImages) {
  Scene scene = SmallPlaneScene();
  scene.sensor.noise_sigma_dn = 3.0;
  const PatternSpec flat = PatternSpec::Flat(0.5);
  const std::vector<PatternSpec> patterns = {flat, flat, flat};
  const Simulation a = Simulate(scene, patterns);
  Simulation b;
  {
    tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
    b = Simulate(scene, patterns);
  }
  for (size_t k = 0; k < patterns.size(); ++k) {
    EXPECT_EQ(cv::norm(a.images[k], b.images[k], cv::NORM_INF), 0.0) << "image " << k;
  }
  // Same pattern, different image index: the residuals are uncorrelated. Under independence
  // the sample correlation of N = 19200 pairs is ~N(0, 1/N): |r| < 5/sqrt(N) = 0.036.
  const std::vector<double> r0 = Residuals(scene, a, flat, 0), r1 = Residuals(scene, a, flat, 1);
  double m0, s0, m1, s1;
  MeanStd(r0, &m0, &s0);
  MeanStd(r1, &m1, &s1);
  double c = 0.0;
  for (size_t i = 0; i < r0.size(); ++i) c += (r0[i] - m0) * (r1[i] - m1);
  const double corr = c / (r0.size() - 1) / (s0 * s1);
  EXPECT_LT(std::abs(corr), 5.0 / std::sqrt(static_cast<double>(r0.size())));
  EXPECT_GT(cv::norm(a.images[0], a.images[1], cv::NORM_L1), 0.0);
  RecordProperty("correlation_image0_image1", Sci(corr));

  // Neighbouring pixels (the two outputs of one polar-method draw) are uncorrelated too.
  double cn = 0.0;
  int pairs = 0;
  for (size_t i = 0; i + 1 < r0.size(); i += 2) {
    cn += (r0[i] - m0) * (r0[i + 1] - m0);
    ++pairs;
  }
  EXPECT_LT(std::abs(cn / pairs / (s0 * s0)), 5.0 / std::sqrt(static_cast<double>(pairs)));

  // Another seed: other noise.
  scene.sensor.seed = 2;
  const Simulation c2 = Simulate(scene, patterns);
  EXPECT_GT(cv::norm(a.images[0], c2.images[0], cv::NORM_L1), 0.0);
}

TEST(ShadePattern, WritesIntoTheCallersBuffer) {
  const TracedScene traced = TraceScene(SmallPlaneScene());
  cv::Mat image(traced.ambient_dn.size(), CV_8UC1);
  const uint8_t* data = image.data;
  ShadePattern(traced, PatternSpec::Sinusoid(Axis::kX, 4.0, 0.0), 0, &image);
  EXPECT_EQ(image.data, data);
  const Simulation sim = Simulate(
      SmallPlaneScene(), std::vector<PatternSpec>{PatternSpec::Sinusoid(Axis::kX, 4.0, 0.0)});
  EXPECT_EQ(cv::norm(image, sim.images[0], cv::NORM_INF), 0.0);
}

TEST(Simulate, BadInputsThrowNamingTheCulprit) {
  Scene scene = SmallPlaneScene();
  PatternSpec bad = PatternSpec::Sinusoid(Axis::kX, -1.0, 0.0);
  EXPECT_THROW_MSG(Simulate(scene, std::vector<PatternSpec>{PatternSpec::Flat(1.0), bad}),
                   InvalidArgumentError,
                   "pattern 1: ");
  scene.objects[0].albedo = -1.0;
  EXPECT_THROW_MSG(Simulate(scene, std::vector<PatternSpec>{PatternSpec::Flat(1.0)}),
                   InvalidArgumentError,
                   "scene: objects[0] (plane): albedo");
  SimulationOptions options;
  options.shadow_epsilon_mm = 0.0;
  EXPECT_THROW_MSG(TraceScene(SmallPlaneScene(), options),
                   InvalidArgumentError,
                   "simulation options: shadow_epsilon_mm: must be finite and > 0 (got 0)");
  const TracedScene traced = TraceScene(SmallPlaneScene());
  cv::Mat image;
  EXPECT_THROW_MSG(ShadePattern(traced, PatternSpec::Flat(1.0), -1, &image),
                   InvalidArgumentError,
                   "image index");
}

TEST(Simulate, ReportsProgress) {
  std::vector<std::string> stages;
  Simulate(SmallPlaneScene(),
           std::vector<PatternSpec>{PatternSpec::Flat(1.0)},
           {},
           [&](std::string_view stage, double fraction) {
             if (fraction == 1.0) stages.emplace_back(stage);
           });
  EXPECT_EQ(stages, (std::vector<std::string>{"simulate: trace", "simulate: render"}));
}

TEST(Simulate, DemoSceneAtLowResolutionSeesEveryObject) {
  // An eighth of the resolution: same field of view.
  const Scene scene = WithCameraWidth(MakeBuiltInScene("demo"), 160);
  EXPECT_EQ(scene.calibration.camera.height, 128);
  EXPECT_DOUBLE_EQ(scene.calibration.camera.K(0, 0), 2600.0 / 8);
  EXPECT_DOUBLE_EQ(scene.calibration.camera.K(0, 2), 79.5);
  const Simulation sim = Simulate(scene, MakeSinusoidSet(Axis::kX, std::vector<double>{16.0}, 4));
  std::vector<int> count(scene.objects.size() + 1, 0);
  int lit = 0;
  for (int y = 0; y < sim.truth.xyz.rows; ++y) {
    for (int x = 0; x < sim.truth.xyz.cols; ++x) {
      ++count[sim.truth.object_id(y, x)];
      lit += sim.truth.lit_visible(y, x);
    }
  }
  EXPECT_EQ(count[0], 0);  // the floor fills the view.
  for (size_t i = 1; i < count.size(); ++i) EXPECT_GT(count[i], 3) << scene.objects[i - 1].name;
  const int total = sim.truth.xyz.rows * sim.truth.xyz.cols;
  EXPECT_GT(lit, 0.85 * total);  // shadows of the spheres and the rod take the rest.
  double max_v;
  cv::minMaxLoc(sim.images[0], nullptr, &max_v);
  EXPECT_LT(max_v, 255.0);  // the demo's light level does not saturate.
}

TEST(WriteSimulation, WritesAScanFolderThatReadsBack) {
  const auto dir = testing::TempDir() / "scan";
  const Scene scene = SmallPlaneScene();
  const std::vector<PatternSpec> patterns = MakeSinusoidSet(Axis::kX, std::vector<double>{4.0}, 3);
  const Simulation sim = Simulate(scene, patterns);
  WriteSimulation(scene, patterns, sim, dir);
  for (const char* f : {"scan.json", "calibration.json", "scene.json", "truth"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / f)) << f;
  }
  const ScanManifest manifest = ReadScanManifest(dir / "scan.json");
  ASSERT_EQ(manifest.images.size(), 3u);
  EXPECT_EQ(manifest.calibration, "calibration.json");
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(manifest.images[k].file, SimulationImageName(k));
    EXPECT_EQ(manifest.images[k].pattern.shift, patterns[k].shift);
    const cv::Mat read = cv::imread((dir / SimulationImageName(k)).string(), cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(read.empty());
    EXPECT_EQ(cv::norm(read, sim.images[k], cv::NORM_INF), 0.0);
  }
  EXPECT_EQ(SimulationImageName(12), "img_012.png");
  EXPECT_EQ(ReadSceneJson(dir / "scene.json").objects.size(), 1u);
  EXPECT_THROW_MSG(WriteSimulation(scene, std::vector<PatternSpec>{patterns[0]}, sim, dir),
                   InvalidArgumentError,
                   "one image per pattern");
}

}  // namespace
}  // namespace fringe
