// Sub-surface scattering of the projected light (simulator_subsurface.cc, docs/simulation.md):
// the modulation law (1 − f) + f·exp(−2π²σ²/p²) on a frontal and a steeply tilted plane, the
// opaque images unchanged where nothing scatters, light conserved in the interior, light
// bleeding into a shadow, light kept on its object, batches equal to single images, and the
// scene fields' validation and file keys.
#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/io/calibration_io.h"
#include "fringe/sim/scene_test_util.h"
#include "fringe/sim/simulator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <numbers>
#include <vector>

namespace fringe {
namespace {

using testing::ErrorMessage;
using testing::FitNStep;
using testing::FrontalPlaneScene;
using testing::NStep;
using testing::PixelDn;
using testing::Sci;
using testing::TestPlane;
using testing::TestSphere;

constexpr double kPi = std::numbers::pi;

// The frontal plane of FrontalPlaneScene is at z = 300 mm seen with f = 2000 px, no distortion:
// every pixel covers exactly 0.15 mm of it.
constexpr double kFrontalPixelMm = 0.15;

// Statistics of |measured − predicted| over a set of pixels.
struct ErrorStats {
  double max = 0.0, sum = 0.0;
  long n = 0;
  void Add(double e) {
    max = std::max(max, std::abs(e));
    sum += std::abs(e);
    ++n;
  }
  double Mean() const { return n > 0 ? sum / n : 0.0; }
};

// The fringe's frequency on the surface, rad/mm, at pixel (x, y) of a plane from the true phase
// and the true surface points: |∇_S φ|² = gᵀ·M⁻¹·g with g the phase gradient per pixel and M
// the metric of the pixel steps a = ∂X/∂x, b = ∂X/∂y on the surface (central differences, exact
// to second order on a plane).
double SurfaceFrequency(const GroundTruth& truth, int x, int y) {
  const double gx = WrapAngle(truth.phase(y, x + 1) - truth.phase(y, x - 1)) / 2.0;
  const double gy = WrapAngle(truth.phase(y + 1, x) - truth.phase(y - 1, x)) / 2.0;
  const cv::Vec3f a = (truth.xyz(y, x + 1) - truth.xyz(y, x - 1)) * 0.5f;
  const cv::Vec3f b = (truth.xyz(y + 1, x) - truth.xyz(y - 1, x)) * 0.5f;
  const double aa = a.dot(a), ab = a.dot(b), bb = b.dot(b);
  const double det = aa * bb - ab * ab;
  return std::sqrt((bb * gx * gx - 2.0 * ab * gx * gy + aa * gy * gy) / det);
}

// The modulation ratio B(f, σ)/B(opaque) of each interior pixel against the law
// (1 − f) + f·exp(−σ²k²/2), k the fringe's frequency on the surface (k = 2π/p).
ErrorStats ModulationLawError(const Scene& opaque_scene,
                              double fraction,
                              double sigma_mm,
                              int margin_px,
                              const std::vector<PatternSpec>& patterns) {
  Scene scene = opaque_scene;
  scene.objects[0].subsurface_fraction = fraction;
  scene.objects[0].subsurface_sigma_mm = sigma_mm;
  const Simulation opaque = Simulate(opaque_scene, patterns);
  const Simulation scattered = Simulate(scene, patterns);
  const auto b0 = FitNStep(opaque.images, 4).modulation;
  const auto b1 = FitNStep(scattered.images, 4).modulation;
  ErrorStats stats;
  for (int y = margin_px; y < b0.rows - margin_px; ++y) {
    for (int x = margin_px; x < b0.cols - margin_px; ++x) {
      if (!opaque.truth.lit_visible(y, x)) continue;
      const double k = SurfaceFrequency(opaque.truth, x, y);
      const double law = (1.0 - fraction) + fraction * std::exp(-0.5 * sigma_mm * sigma_mm * k * k);
      stats.Add(b1(y, x) / b0(y, x) - law);
    }
  }
  return stats;
}

// The pixels of the kernel's reach (4σ, and the 15 % search margin) plus the central
// differences: the interior where the plane around a pixel is all in view.
int Margin(double sigma_px) { return static_cast<int>(std::ceil(4.6 * sigma_px)) + 2; }

// ---- The modulation law -------------------------------------------------------------------

// A plane facing the camera, 4-step sinusoids of p ≈ 3.12 mm (20.8 camera pixels) on it, noise
// free, 16-bit: B(f, σ)/B(opaque) = (1 − f) + f·exp(−2π²σ²/p²) per pixel, for σ/p = 0.05 ...
// 0.45 (σ = 1 ... 9.4 camera pixels; the Gaussian part keeps 0.95 down to 0.02), f = 0.5 and 1,
// analytic and pixel-grid projection (with a 0.7 px projector blur, so that the projector's
// pixel staircase — other frequencies than the fringe's, which the law does not speak of —
// is gone from the opaque B as well). Tolerance 1.5e-3 of the opaque B: the kernel's
// truncation at 4σ moves the transfer function by < 3.3e-4, the 16-bit rounding of
// B ≈ 20 000 DN by < 1e-4, the float sums by < 1e-5; the rest is the fringe's chirp across the
// kernel and, on the pixel grid, what remains of the emitter staircase (measured ≤ 3.5e-4
// analytic, ≤ 1.3e-3 pixel grid).
TEST(Subsurface, ModulationFollowsTheLawOnAFrontalPlane) {
  const auto patterns = NStep(4, 40.0);
  for (const PatternSampling sampling : {PatternSampling::kAnalytic, PatternSampling::kPixelGrid}) {
    Scene scene = FrontalPlaneScene();
    scene.projector.sampling = sampling;
    scene.projector.pattern_bits = 16;
    if (sampling == PatternSampling::kPixelGrid) scene.projector.blur_px = 0.7;
    const Simulation opaque = Simulate(scene, patterns);
    // The mean period on the surface over the view.
    double k_sum = 0.0;
    int n = 0;
    for (int y = 20; y < 100; y += 4) {
      for (int x = 20; x < 140; x += 4) {
        k_sum += SurfaceFrequency(opaque.truth, x, y);
        ++n;
      }
    }
    const double period_mm = 2.0 * kPi / (k_sum / n);
    EXPECT_NEAR(period_mm, 3.12, 0.02);
    for (const double sigma_over_p : {0.05, 0.1, 0.2, 0.3, 0.45}) {
      for (const double fraction : {0.5, 1.0}) {
        const double sigma = sigma_over_p * period_mm;
        const ErrorStats e =
            ModulationLawError(scene, fraction, sigma, Margin(sigma / kFrontalPixelMm), patterns);
        SCOPED_TRACE(::testing::Message()
                     << ToString(sampling) << " sigma/p " << sigma_over_p << " f " << fraction);
        ASSERT_GT(e.n, 1000);
        EXPECT_LT(e.max, 1.5e-3);
        EXPECT_LT(e.Mean(), 5e-4);
        RecordProperty(
            std::string(ToString(sampling)) + "_s" + Sci(sigma_over_p) + "_f" + Sci(fraction),
            "max " + Sci(e.max) + " mean " + Sci(e.Mean()));
      }
    }
  }
}

// Foreshortening: a plane turned 55° about the image diagonal (so that the pixel grid's steps
// on it are neither equal nor orthogonal, cos ∠(a, b) ≈ 0.5) keeps the law in the surface's
// own units. The camera at 320 px (0.075 mm pixels at 300 mm): the steps along the tilt are
// 1/cos 55° = 1.74 × longer, so the image kernel is σ/0.13 mm px wide there (σ = 0.3, 0.6,
// 1.1 mm: 2.3, 4.6, 8.4 px) and σ/0.075 mm px along the tilt axis. Tolerance 1e-3 (measured
// ≤ 5e-4): the law is evaluated per pixel with the local period (the plane's depth changes by
// 60 % across the view), the rest as on the frontal plane.
TEST(Subsurface, ModulationFollowsTheLawOnASteepPlane) {
  Scene scene = WithCameraWidth(FrontalPlaneScene(), 320);
  const Eigen::Vector3d axis = Eigen::Vector3d(1.0, 1.0, 0.0).normalized();
  const Eigen::Vector3d normal =
      Eigen::AngleAxisd(55.0 * kPi / 180.0, axis) * Eigen::Vector3d(0.0, 0.0, -1.0);
  scene.objects[0] = TestPlane(Eigen::Vector3d(0.0, 0.0, 300.0), normal);
  const auto patterns = NStep(4, 40.0);
  for (const double sigma : {0.3, 0.6, 1.1}) {
    const ErrorStats e = ModulationLawError(scene, 1.0, sigma, Margin(sigma / 0.075), patterns);
    SCOPED_TRACE(::testing::Message() << "sigma " << sigma);
    ASSERT_GT(e.n, 1000);
    EXPECT_LT(e.max, 1e-3);
    EXPECT_LT(e.Mean(), 5e-4);
    RecordProperty("steep_plane_sigma_" + Sci(sigma),
                   "max " + Sci(e.max) + " mean " + Sci(e.Mean()));
  }
}

// ---- What does not change -----------------------------------------------------------------

// A fraction or a σ of 0 is an opaque surface: the scene is shaded by the opaque path, so its
// images are bit for bit those of the scene without the fields (the physically based tooth
// with its noise, specular gloss and pixel-grid projector, with and without area samples and
// interreflection). A tiny fraction takes the scattering path and gives the same images to
// the sensor's rounding (the noise streams are the same).
TEST(Subsurface, ZeroFractionOrSigmaIsOpaque) {
  std::vector<PatternSpec> patterns = NStep(4, 16.0);
  patterns.push_back(PatternSpec::Gray(Axis::kX, 2, 6));
  patterns.push_back(PatternSpec::Flat(0.8));
  for (const int spp : {1, 4}) {
    Scene scene = WithCameraWidth(MakeBuiltInScene("tooth"), 160);
    scene.camera.samples_per_pixel = spp;
    scene.illumination.interreflection = spp > 1;
    const Simulation reference = Simulate(scene, patterns);
    for (const auto& [fraction, sigma] :
         {std::pair{0.0, 0.2}, std::pair{0.6, 0.0}, std::pair{1e-7, 0.2}}) {
      Scene s = scene;
      s.objects[0].subsurface_fraction = fraction;
      s.objects[0].subsurface_sigma_mm = sigma;
      const bool active = fraction > 0.0 && sigma > 0.0;
      EXPECT_EQ(TraceScene(s).subsurface.active, active);
      const Simulation sim = Simulate(s, patterns);
      for (size_t k = 0; k < patterns.size(); ++k) {
        SCOPED_TRACE(::testing::Message()
                     << "spp " << spp << " f " << fraction << " sigma " << sigma << " image " << k);
        EXPECT_LE(cv::norm(sim.images[k], reference.images[k], cv::NORM_INF), active ? 1.0 : 0.0);
      }
    }
  }
}

// Scattering moves light, it does not make or absorb it: on a plane under 4-step fringes the
// mean A of the sequence (the texture image) is unchanged in the interior (f = 0.5, σ = 3 px,
// a fringe of 20 px; uniform A, so the scattered A equals A to second order in its slow
// variation; 16-bit rounding: 3e-5 of A).
TEST(Subsurface, ConservesTheMeanInTheInterior) {
  Scene scene = FrontalPlaneScene();
  scene.illumination.ambient_dn = 500.0;  // ambient light does not scatter: it stays as it was
  const auto patterns = NStep(4, 40.0);
  const Simulation opaque = Simulate(scene, patterns);
  scene.objects[0].subsurface_fraction = 0.5;
  scene.objects[0].subsurface_sigma_mm = 3.0 * kFrontalPixelMm;
  const Simulation scattered = Simulate(scene, patterns);
  const int margin = Margin(3.0);
  double max_rel = 0.0;
  for (int y = margin; y < 120 - margin; ++y) {
    for (int x = margin; x < 160 - margin; ++x) {
      double a0 = 0.0, a1 = 0.0;
      for (int k = 0; k < 4; ++k) {
        a0 += PixelDn(opaque.images[k], x, y) / 4.0;
        a1 += PixelDn(scattered.images[k], x, y) / 4.0;
      }
      max_rel = std::max(max_rel, std::abs(a1 / a0 - 1.0));
    }
  }
  EXPECT_LT(max_rel, 1e-4);
  RecordProperty("mean_change_max", Sci(max_rel));
}

// Light stays on its object: a scattering sphere before an opaque plane leaves every plane
// pixel as it was (bit for bit, right up to the silhouette), and its own pixels change.
TEST(Subsurface, StaysOnItsObject) {
  Scene scene = FrontalPlaneScene();
  scene.objects.push_back(TestSphere(Eigen::Vector3d(0.0, 0.0, 290.0), 5.0));
  const std::vector<PatternSpec> patterns = NStep(4, 40.0);
  const Simulation opaque = Simulate(scene, patterns);
  scene.objects[1].subsurface_fraction = 1.0;
  scene.objects[1].subsurface_sigma_mm = 1.0;
  const Simulation scattered = Simulate(scene, patterns);
  int sphere = 0, changed = 0;
  for (size_t k = 0; k < patterns.size(); ++k) {
    for (int y = 0; y < 120; ++y) {
      for (int x = 0; x < 160; ++x) {
        const double d = PixelDn(scattered.images[k], x, y) - PixelDn(opaque.images[k], x, y);
        if (opaque.truth.object_id(y, x) == 1) {
          ASSERT_EQ(d, 0.0) << "plane pixel " << x << ", " << y << " image " << k;
        } else if (opaque.truth.object_id(y, x) == 2 && opaque.truth.lit_visible(y, x)) {
          ++sphere;
          changed += std::abs(d) > 100.0;
        }
      }
    }
  }
  EXPECT_GT(sphere, 4 * 1000);
  EXPECT_GT(changed, sphere / 2);  // f = 1, σ/p = 0.3: the fringe loses ~80 % of its contrast
}

// ShadePatterns (one kernel for a batch of up to 15 patterns) gives the images ShadePattern
// gives one by one, across a batch boundary (16 patterns), and Simulate the same again.
TEST(Subsurface, BatchesEqualSingleImages) {
  Scene scene = FrontalPlaneScene();
  scene.objects.push_back(TestSphere(Eigen::Vector3d(0.0, 0.0, 285.0), 6.0));
  scene.sensor.noise_sigma_dn = 2.0;
  for (Primitive& p : scene.objects) {
    p.subsurface_fraction = 0.4;
    p.subsurface_sigma_mm = 0.5;
  }
  std::vector<PatternSpec> patterns = MakeSinusoidSet(Axis::kX, std::vector<double>{1, 8, 64}, 4);
  for (int bit = 0; bit < 4; ++bit) patterns.push_back(PatternSpec::Gray(Axis::kY, bit, 4));
  ASSERT_EQ(patterns.size(), 16u);
  const TracedScene traced = TraceScene(scene);
  std::vector<cv::Mat> batch;
  ShadePatterns(traced, patterns, 0, &batch);
  const Simulation sim = Simulate(scene, patterns);
  ASSERT_EQ(batch.size(), patterns.size());
  for (size_t k = 0; k < patterns.size(); ++k) {
    cv::Mat single;
    ShadePattern(traced, patterns[k], static_cast<int>(k), &single);
    EXPECT_EQ(cv::norm(batch[k], single, cv::NORM_INF), 0.0) << "image " << k;
    EXPECT_EQ(cv::norm(sim.images[k], single, cv::NORM_INF), 0.0) << "image " << k;
  }
}

// ---- Shadows ------------------------------------------------------------------------------

// A thin sheet between the projector and a frontal plane casts a straight shadow whose edge
// falls on x = 0 mm, between camera columns 79 and 80. Under a flat white pattern the diffuse
// light D is E left of the edge and 0 right of it, so the scattered light across the edge is
// E·Φ((79.5 − x)/σ_px): lit pixels near the edge lose light to the shadow, shadowed ones
// receive it (f·Φ(−0.5/3) = 22 % of E on the first shadowed column, none without scattering).
// Tolerance 1e-3·E: truncation (3.3e-4), 16-bit rounding, the disc's rim on the pixel grid.
TEST(Subsurface, LightBleedsIntoTheShadow) {
  Scene scene = FrontalPlaneScene();
  // Sheet at z = 150 over x ∈ [30, 70] mm: the projector centre (60, 0, 0) sees its edge
  // x = 30 along rays that reach z = 300 at x = 2·30 − 60 = 0.
  Primitive sheet = TestPlane(Eigen::Vector3d(50.0, 0.0, 150.0), Eigen::Vector3d(0, 0, -1));
  sheet.name = "sheet";
  sheet.half_size = 20.0;
  scene.objects.push_back(sheet);
  const double fraction = 0.5, sigma_px = 3.0;
  const std::vector<PatternSpec> flat = {PatternSpec::Flat(1.0)};
  const Simulation opaque = Simulate(scene, flat);
  Scene scattering = scene;
  scattering.objects[0].subsurface_fraction = fraction;
  scattering.objects[0].subsurface_sigma_mm = sigma_px * kFrontalPixelMm;
  const Simulation sim = Simulate(scattering, flat);
  ErrorStats e;
  for (int y = 30; y < 90; y += 10) {
    ASSERT_TRUE(opaque.truth.lit_visible(y, 79)) << y;
    ASSERT_TRUE(opaque.truth.shadow(y, 80)) << y;
    EXPECT_EQ(PixelDn(opaque.images[0], 80, y), 0.0);
    const double white = PixelDn(opaque.images[0], 79, y);  // E, slowly varying (cos θ_p)
    for (int x = 79 - 15; x <= 80 + 15; ++x) {
      const double phi = 0.5 * std::erfc((x - 79.5) / (sigma_px * std::sqrt(2.0)));
      const double d = x <= 79 ? PixelDn(opaque.images[0], x, y) : 0.0;
      const double predicted = (1.0 - fraction) * d + fraction * white * phi;
      e.Add((PixelDn(sim.images[0], x, y) - predicted) / white);
    }
    EXPECT_GT(PixelDn(sim.images[0], 80, y), 0.2 * white);
    EXPECT_GT(PixelDn(sim.images[0], 84, y), 0.03 * white);  // 1.5σ into the shadow
    EXPECT_LT(PixelDn(sim.images[0], 79, y), 0.8 * white);   // the lit side gives light away
  }
  EXPECT_LT(e.max, 1e-3);
  RecordProperty("shadow_edge_max_error", Sci(e.max));
  // The ground truth is the geometry's: the shadow mask does not change.
  EXPECT_EQ(cv::norm(sim.truth.shadow, opaque.truth.shadow, cv::NORM_INF), 0.0);
}

// ---- Scene fields -------------------------------------------------------------------------

TEST(Subsurface, FieldsAreValidatedWithTheirNames) {
  const auto why = [](double fraction, double sigma) {
    Primitive p = TestPlane(Eigen::Vector3d(0, 0, 300), Eigen::Vector3d(0, 0, -1));
    p.subsurface_fraction = fraction;
    p.subsurface_sigma_mm = sigma;
    std::string reason = "(valid)";
    if (!p.IsValid(&reason)) return reason;
    return std::string("(valid)");
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(why(1.5, 0.1), "subsurface_fraction: must be in [0, 1] (got 1.5)");
  EXPECT_EQ(why(-0.1, 0.1), "subsurface_fraction: must be in [0, 1] (got -0.1)");
  EXPECT_EQ(why(nan, 0.1), "subsurface_fraction: must be in [0, 1] (got nan)");
  EXPECT_EQ(why(0.5, -0.2), "subsurface_sigma_mm: must be finite and >= 0 (got -0.2)");
  EXPECT_EQ(why(0.5, inf), "subsurface_sigma_mm: must be finite and >= 0 (got inf)");
  EXPECT_EQ(why(0.5, nan), "subsurface_sigma_mm: must be finite and >= 0 (got nan)");
  EXPECT_EQ(why(1.0, 0.0), "(valid)");
  EXPECT_EQ(why(0.0, 5.0), "(valid)");
  // The simulator refuses such a scene, naming the object.
  Scene scene = FrontalPlaneScene();
  scene.objects[0].subsurface_fraction = 1.5;
  EXPECT_EQ(ErrorMessage([&] { TraceScene(scene); }),
            "scene: objects[0] (plane): subsurface_fraction: must be in [0, 1] (got 1.5): expected "
            "scene.IsValid(&why)");
  EXPECT_EQ(ErrorMessage([&] { Simulate(scene, NStep(4, 8.0)); }),
            "scene: objects[0] (plane): subsurface_fraction: must be in [0, 1] (got 1.5): expected "
            "scene.IsValid(&why)");
}

// The message of the FormatError ReadSceneJson throws for `path`.
std::string ReadError(const std::filesystem::path& path) {
  try {
    ReadSceneJson(path);
  } catch (const FormatError& e) {
    return e.what();
  }
  return "(no FormatError)";
}

TEST(Subsurface, SceneFileKeysRoundTripAndBadValuesNameTheKey) {
  Scene scene = FrontalPlaneScene();
  scene.objects.push_back(TestSphere(Eigen::Vector3d(0.0, 0.0, 290.0), 5.0));
  scene.objects[1].subsurface_fraction = 0.35;
  scene.objects[1].subsurface_sigma_mm = 0.125;
  const auto dir = testing::TempDir();
  WriteSceneJson(scene, dir / "scene.json");
  const Scene back = ReadSceneJson(dir / "scene.json");
  ASSERT_EQ(back.objects.size(), 2u);
  EXPECT_EQ(back.objects[0].subsurface_fraction, 0.0);  // absent: opaque
  EXPECT_EQ(back.objects[0].subsurface_sigma_mm, 0.0);
  EXPECT_EQ(back.objects[1].subsurface_fraction, 0.35);
  EXPECT_EQ(back.objects[1].subsurface_sigma_mm, 0.125);

  WriteCalibration(scene.calibration, dir / "calibration.json");
  const auto write = [&](const std::string& keys) {
    std::ofstream(dir / "bad.json")
        << R"({"format": "fringe-scene/1", "calibration": "calibration.json",)"
        << R"( "objects": [{"kind": "sphere", "center": [0, 0, 300], "radius": 5)" << keys << "}]}";
    return ReadError(dir / "bad.json");
  };
  const std::string file = (dir / "bad.json").string();
  EXPECT_EQ(write(R"(, "subsurface_fraction": 1.5, "subsurface_sigma_mm": 0.1)"),
            file + ": objects[0].subsurface_fraction: must be in [0, 1] (got 1.5)");
  EXPECT_EQ(write(R"(, "subsurface_fraction": 0.5, "subsurface_sigma_mm": -0.1)"),
            file + ": objects[0].subsurface_sigma_mm: must be finite and >= 0 (got -0.1)");
  EXPECT_EQ(write(R"(, "subsurface_sigma_mm": "wide")"),
            file + ": objects[0].subsurface_sigma_mm: expected a number (got string \"wide\")");
  EXPECT_EQ(write(R"(, "subsurface_fraction": null)"),
            file + ": objects[0].subsurface_fraction: expected a number (got null)");
  EXPECT_EQ(write(R"(, "subsurface_fraction": 0.5, "subsurface_sigma_mm": 0.1)"),
            "(no FormatError)");
}

}  // namespace
}  // namespace fringe
