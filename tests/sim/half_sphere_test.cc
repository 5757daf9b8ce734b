// The virtual scanner end to end: simulated scans reconstructed by the pipeline and compared
// with the analytic ground truth.
#include "fringe/eval/evaluate.h"
#include "fringe/pattern/pattern_set.h"
#include "fringe/pipeline/reconstruct.h"
#include "fringe/sim/scene.h"
#include "fringe/sim/simulator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace fringe {
namespace {

const ObjectFigures& Figures(const EvaluationReport& report, const std::string& name) {
  for (const ObjectFigures& o : report.objects) {
    if (o.name == name) return o;
  }
  ADD_FAILURE() << "no object " << name;
  return report.objects.front();
}

struct HalfSphereResult {
  EvaluationReport report;
  double rms_mm[8] = {};  // along-ray RMS on the sphere in rings of 0.5 mm radius
  int count[8] = {};
};

HalfSphereResult ReconstructHalfSphere(const Scene& scene) {
  PatternSetOptions set;
  set.periods = {1, 8, 64};
  set.steps = 4;
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  const Simulation sim = Simulate(scene, patterns);
  const Reconstructor reconstructor(scene.calibration, patterns);
  Reconstruction r;
  reconstructor.Reconstruct(sim.images, &r);
  HalfSphereResult out;
  out.report = Evaluate(r.xyz, r.valid, sim.truth);
  const cv::Mat_<float> err = ErrorMap(r.xyz, r.valid, sim.truth);
  double sum[8] = {};
  for (int y = 0; y < err.rows; ++y) {
    for (int x = 0; x < err.cols; ++x) {
      if (sim.truth.object_id(y, x) != 2 || !std::isfinite(err(y, x))) continue;
      const cv::Vec3f p = sim.truth.xyz(y, x);
      const int ring = std::min(7, static_cast<int>(std::hypot(p[0], p[1]) / 0.5));
      sum[ring] += static_cast<double>(err(y, x)) * err(y, x);
      ++out.count[ring];
    }
  }
  for (int i = 0; i < 8; ++i) out.rms_mm[i] = std::sqrt(sum[i] / std::max(1, out.count[i]));
  return out;
}

// The intraoral paper's simulation: half-sphere r = 4 mm on a plane, 512 × 512 camera,
// f = 973 px, L = 200 mm, D = 30 mm, 4-step (here × 3 frequencies for absolute phase), the
// projector image sampled on its 16-bit pixel grid, the fringe evaluated at the pixel centres
// as the paper does: RMS 0.001–0.003 mm against the analytic surface.
TEST(HalfSphere, ReconstructsWithinThePapersAccuracy) {
  const HalfSphereResult r = ReconstructHalfSphere(MakeBuiltInScene("half-sphere"));
  const ObjectFigures& sphere = Figures(r.report, "half_sphere");
  const ObjectFigures& plane = Figures(r.report, "plane");
  RecordProperty("sphere_rms_mm", std::to_string(sphere.rms_mm));
  RecordProperty("plane_rms_mm", std::to_string(plane.rms_mm));
  std::printf(
      "half-sphere (point samples): sphere RMS %.5f mm (%d points), plane RMS %.5f mm, "
      "P_S %.5f mm, completeness %.4f\n",
      sphere.rms_mm,
      sphere.points,
      plane.rms_mm,
      sphere.size_error_mm,
      r.report.completeness);
  EXPECT_GT(sphere.points, 1000);   // r = 4 mm at 0.2 mm/px: ≈ π·20² px
  EXPECT_LE(sphere.rms_mm, 0.003);  // the paper's upper figure
  EXPECT_LE(plane.rms_mm, 0.003);
  EXPECT_LT(std::abs(sphere.size_error_mm), 0.005);
  EXPECT_GT(r.report.completeness, 0.99);
  EXPECT_EQ(r.report.gross_outliers, 0);
}

// The same with each camera pixel integrating its area (the tangent-plane footprint): where
// the slope stays below 61° (r < 3.5 mm) the accuracy is unchanged; the steep rim averages
// the fringe over up to ~1 mm of depth per pixel, which a real camera does too (reported, not
// bounded by the paper's figure).
TEST(HalfSphere, AreaIntegratingPixelsKeepTheAccuracyBelowSixtyDegrees) {
  Scene scene = MakeBuiltInScene("half-sphere");
  scene.camera.integrate_pixel_area = true;
  const HalfSphereResult r = ReconstructHalfSphere(scene);
  double sum = 0.0;
  int n = 0;
  for (int i = 0; i < 7; ++i) {
    sum += r.rms_mm[i] * r.rms_mm[i] * r.count[i];
    n += r.count[i];
    std::printf("ring %.1f-%.1f mm: RMS %.5f mm (%d px)\n",
                0.5 * i,
                0.5 * i + 0.5,
                r.rms_mm[i],
                r.count[i]);
  }
  std::printf("ring 3.5-4.0 mm: RMS %.5f mm (%d px)\n", r.rms_mm[7], r.count[7]);
  EXPECT_GT(n, 800);
  EXPECT_LE(std::sqrt(sum / n), 0.003);
  RecordProperty("rim_rms_mm", std::to_string(r.rms_mm[7]));
}

// Shot-noise-limited scan (physical sensor, 12 bits): the along-ray RMS error meets the noise
// law of DESIGN.md §4 with the per-pixel effective σ_I² = K·A + (K·σ_read)² + 1/12, A the mean
// level of the pixel.
TEST(ShotNoise, ReconstructionMeetsTheNoiseLawWithTheEffectiveSigma) {
  Scene scene = WithCameraWidth(MakeBuiltInScene("vdi-plate"), 640);
  PatternSetOptions set;
  set.periods = {1, 8, 64};
  set.steps = 4;
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  const Simulation sim = Simulate(scene, patterns);
  ReconstructOptions options;
  options.decode.min_modulation_8bit = 0.5;  // a 12-bit image in a 16-bit container
  const Reconstructor reconstructor(scene.calibration, patterns, options);
  Reconstruction r;
  reconstructor.Reconstruct(sim.images, &r);
  // σ_r per unit σ_I, then scaled per pixel by the effective σ of its mean level A (the mean of
  // the finest frequency's four images: A's own noise changes σ_I by < 0.1 %).
  cv::Mat_<float> predicted =
      PredictRangeSigma(reconstructor, sim.truth.xyz, sim.truth.modulation, 1.0);
  const SensorOptions& s = scene.sensor;
  const double k = s.gain * s.MaxDn() / s.full_well_e;
  const size_t first = patterns.size() - 4;
  for (int y = 0; y < predicted.rows; ++y) {
    for (int x = 0; x < predicted.cols; ++x) {
      double a = 0.0;
      for (size_t i = first; i < patterns.size(); ++i) a += sim.images[i].at<uint16_t>(y, x);
      a /= 4.0;
      predicted(y, x) *= static_cast<float>(
          std::sqrt(k * a + k * k * s.read_noise_e * s.read_noise_e + 1.0 / 12.0));
    }
  }
  const EvaluationReport e = Evaluate(r.xyz, r.valid, sim.truth, predicted);
  std::printf("shot noise: RMS %.5f mm, predicted %.5f mm, ratio %.4f, completeness %.4f\n",
              e.rms_mm,
              e.predicted_rms_mm,
              e.rms_over_predicted,
              e.completeness);
  RecordProperty("rms_over_predicted", std::to_string(e.rms_over_predicted));
  EXPECT_GT(e.completeness, 0.99);
  // DESIGN.md §4: RMS / predicted <= 1.05; and not below the law either (0.95: the estimate
  // over ~10⁵ pixels is good to < 1 %).
  EXPECT_LE(e.rms_over_predicted, 1.05);
  EXPECT_GE(e.rms_over_predicted, 0.95);
}

}  // namespace
}  // namespace fringe
