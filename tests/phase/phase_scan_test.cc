// Phase methods end to end on the virtual scanner: scans whose shifts are unknown (a piezo-like
// shifter) and a projector with gamma 2.2, reconstructed and compared with the ground truth
// and the noise bound of DESIGN.md §4.
#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/eval/evaluate.h"
#include "fringe/pattern/pattern.h"
#include "fringe/pattern/pattern_set.h"
#include "fringe/phase/gamma.h"
#include "fringe/phase/phase_method.h"
#include "fringe/pipeline/reconstruct.h"
#include "fringe/sim/scene.h"
#include "fringe/sim/simulator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <numbers>
#include <random>

namespace fringe {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

Scene SmallScene(const std::string& name, int width, double sigma) {
  Scene scene = WithCameraWidth(MakeBuiltInScene(name), width);
  scene.sensor.noise_sigma_dn = sigma;
  return scene;
}

EvaluationReport Reconstruct(const Scene& scene,
                             std::span<const PatternSpec> patterns,
                             std::span<const cv::Mat> images,
                             const GroundTruth& truth) {
  const Reconstructor reconstructor(scene.calibration, patterns);
  Reconstruction r;
  reconstructor.Reconstruct(images, &r);
  const cv::Mat_<float> predicted =
      PredictRangeSigma(reconstructor, truth.xyz, truth.modulation, truth.noise_sigma_dn);
  return Evaluate(r.xyz, r.valid, truth, predicted);
}

// A projector whose light is black + (1 − black)·r(p) for an 8-bit pattern value p.
struct GammaProjector {
  ProjectorResponse response;           // true response of the projector
  const ProjectorResponse* predistort;  // calibrated response to pre-distort with, or null
};

// One image of `pattern` as the simulator's Gaussian model shades it (ambient + projector
// light + N(0, σ), rounded to 8 bits), through the projector response: the gamma scan is
// shaded from the traced scene by this function rather than by Simulate, so that the
// projector response is under the test's control.
cv::Mat Shade(const TracedScene& t,
              const PatternSpec& pattern,
              const GammaProjector& projector,
              uint64_t seed) {
  // Tables: pre-distortion at 2^16 pattern values, the response at the 256 8-bit inputs (or
  // 2^16 values without rounding).
  constexpr int kFine = 65536;
  std::vector<double> predistort(kFine), light(256);
  for (int i = 0; i < kFine; ++i) {
    const double v = static_cast<double>(i) / (kFine - 1);
    predistort[i] = projector.predistort ? InvertResponse(*projector.predistort, v) : v;
  }
  for (size_t i = 0; i < light.size(); ++i) {
    light[i] = t.black_level +
               (1.0 - t.black_level) *
                   ApplyResponse(projector.response, static_cast<double>(i) / (light.size() - 1));
  }
  cv::Mat_<uint8_t> image(t.ambient_dn.size());
  ParallelForRows(image.rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      std::mt19937_64 rng(seed * 1000003 + y);  // per row: independent of the scheduling
      std::normal_distribution<double> noise(0.0, t.noise_sigma_dn);
      for (int x = 0; x < image.cols; ++x) {
        double value = t.ambient_dn(y, x);
        if (t.projector_dn(y, x) > 0.0f) {
          const double p = PatternValue(pattern,
                                        t.projector_uv(y, x)[0],
                                        t.projector_uv(y, x)[1],
                                        t.projector_width,
                                        t.projector_height);
          const double q = predistort[static_cast<int>(std::lround(p * (kFine - 1)))];
          value += t.projector_dn(y, x) * light[std::lround(q * (light.size() - 1))];
        }
        image(y, x) = cv::saturate_cast<uint8_t>(value + noise(rng));
      }
    }
  });
  return image;
}

// The seeds' piezo shifter: positions 5, 11, 17, 25 µm at 15°/µm give 0°, 90°, 180°, 300°
// where a linear drive would give 0°, 90°, 180°, 270°.
TEST(PhaseScanTest, UnknownPiezoShiftsReconstructAtTheNoiseBound) {
  const Scene scene = SmallScene("demo", 640, 1.0);
  PatternSetOptions set;
  set.periods = {1, 8, 64};
  set.steps = 4;
  std::vector<PatternSpec> patterns = MakePatternSet(set);
  const std::vector<double> piezo = {0.0, 90 * kDeg, 180 * kDeg, 300 * kDeg};
  for (size_t i = 0; i < patterns.size(); ++i) patterns[i].shift = piezo[i % 4];
  const Simulation sim = Simulate(scene, patterns);  // the shifts as the patterns say

  // What a manifest with "shift": null gives: every shift unknown. The finest frequency has
  // the most fringes, which AIA's per-frame step needs; the shifter moves all frequencies by
  // the same fraction of a period.
  std::vector<PatternSpec> unknown = patterns;
  for (PatternSpec& p : unknown) p.shift_known = false;
  std::vector<double> shifts;
  for (int k = 8; k < 12; ++k) {
    shifts.push_back(unknown[k].shift_known ? unknown[k].shift : kUnknownShift);
  }
  const PhaseRetrieval aia =
      RetrievePhase(std::span(sim.images).subspan(8, 4), shifts, PhaseMethodOptions{});
  ASSERT_EQ(aia.method, PhaseMethod::kAia);
  std::cout << aia.message << "\n";
  double worst = 0.0;
  for (int k = 0; k < 4; ++k) {
    worst = std::max(worst, std::abs(std::remainder(aia.shifts[k] - piezo[k], 2 * kPi)));
  }
  EXPECT_LT(worst, 0.5 * kDeg);

  std::vector<PatternSpec> estimated = patterns;
  for (size_t i = 0; i < estimated.size(); ++i) estimated[i].shift = aia.shifts[i % 4];
  const EvaluationReport e = Reconstruct(scene, estimated, sim.images, sim.truth);
  std::vector<PatternSpec> nominal = MakePatternSet(set);
  const EvaluationReport wrong = Reconstruct(scene, nominal, sim.images, sim.truth);
  std::cout << "estimated shifts: " << e.BriefReport() << "\nnominal shifts: rms " << wrong.rms_mm
            << " mm, rms/predicted " << wrong.rms_over_predicted << "\n";
  // Target 1.1: the bound assumes equal shifts; 0°, 90°, 180°, 300° raise the least-squares
  // noise gain by 4.3 % (mean over the phase of sqrt of the pseudo-inverse variance ratio).
  EXPECT_LE(e.rms_over_predicted, 1.1);
  EXPECT_GE(e.completeness, 0.99);
  EXPECT_LE(e.gross_outlier_fraction, 1e-5);
  EXPECT_GT(wrong.rms_over_predicted, 2.0 * e.rms_over_predicted);  // the shifts matter
}

// RMS over the lit pixels of the wrapped-phase error of the 16-period group against the truth.
double WrappedPhaseRms(const WrappedPhase& phase, const GroundTruth& truth, int projector_width) {
  double sum2 = 0.0;
  long n = 0;
  for (int y = 0; y < phase.phase.rows; ++y) {
    for (int x = 0; x < phase.phase.cols; ++x) {
      if (!truth.lit_visible(y, x) || !phase.valid(y, x)) continue;
      const double expected = 2 * kPi * 16 * truth.projector_uv(y, x)[0] / projector_width;
      const double e = std::remainder(phase.phase(y, x) - expected, 2 * kPi);
      sum2 += e * e;
      ++n;
    }
  }
  return std::sqrt(sum2 / std::max<long>(n, 1));
}

TEST(PhaseScanTest, GammaTwoPointTwoWithTheCalibratedResponse) {
  const Scene scene = SmallScene("plane", 640, 1.0);
  const TracedScene traced = TraceScene(scene);
  ProjectorResponse gamma;
  gamma.gamma = 2.2;

  // Calibration: the flat target under 17 flat levels.
  std::vector<cv::Mat> flats;
  std::vector<double> levels;
  for (int j = 0; j <= 16; ++j) {
    levels.push_back(j / 16.0);
    flats.push_back(Shade(traced, PatternSpec::Flat(j / 16.0), {gamma, nullptr}, 1000 + j));
  }
  const ResponseCalibration calibration = CalibrateProjectorResponse(flats, levels);
  std::cout << "calibrated gamma " << calibration.gamma << ", LUT rms residual "
            << calibration.rms_residual << "\n";
  EXPECT_NEAR(calibration.gamma, 2.2, 0.03);

  PatternSetOptions set;
  set.periods = {16, 1};
  set.steps = 3;
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  std::vector<cv::Mat> raw, compensated;
  for (size_t i = 0; i < patterns.size(); ++i) {
    raw.push_back(Shade(traced, patterns[i], {gamma, nullptr}, i));
    compensated.push_back(Shade(traced, patterns[i], {gamma, &calibration.response}, i));
  }
  GroundTruth truth = traced.truth;

  // Phase level: uncompensated, pre-distorted patterns, and post-correction of the raw phase.
  const std::vector<double> shifts = EqualPhaseShifts(3);
  const WrappedPhase raw_phase = ComputeWrappedPhase(std::span(raw).first(3), shifts);
  WrappedPhase post = raw_phase;
  post.phase = raw_phase.phase.clone();
  CorrectPhase(PhaseCorrectionLut(calibration.response, shifts), &post);
  const WrappedPhase pre_phase = ComputeWrappedPhase(std::span(compensated).first(3), shifts);
  const double noise =
      PhaseNoiseSigma(3, truth.noise_sigma_dn, cv::mean(truth.modulation, truth.lit_visible)[0]);
  const double raw_rms = WrappedPhaseRms(raw_phase, truth, traced.projector_width);
  const double post_rms = WrappedPhaseRms(post, truth, traced.projector_width);
  const double pre_rms = WrappedPhaseRms(pre_phase, truth, traced.projector_width);
  ProjectorResponse power_law;
  power_law.gamma = calibration.gamma;
  WrappedPhase post_power = raw_phase;
  post_power.phase = raw_phase.phase.clone();
  CorrectPhase(PhaseCorrectionLut(power_law, shifts), &post_power);
  const double post_power_rms = WrappedPhaseRms(post_power, truth, traced.projector_width);
  std::cout << "wrapped-phase rms: raw " << raw_rms << ", post-corrected " << post_rms
            << " (fitted power law: " << post_power_rms << "), pre-distorted " << pre_rms
            << " rad (noise law ~" << noise << ")\n";
  EXPECT_GT(raw_rms, 0.15);  // 0.29 rad peak ripple: 0.2 rad rms
  // DESIGN §4: compensation >= 10× smaller. Post-correction leaves the calibrated table's
  // own error (33 nodes interpolated from 17 levels) on top of the noise.
  EXPECT_LT(post_rms, 0.1 * raw_rms);
  EXPECT_LT(pre_rms, 1.5 * noise);

  const EvaluationReport e = Reconstruct(scene, patterns, compensated, truth);
  const EvaluationReport u = Reconstruct(scene, patterns, raw, truth);
  std::cout << "pre-distorted: " << e.BriefReport() << "\nuncompensated: rms " << u.rms_mm
            << " mm, rms/predicted " << u.rms_over_predicted << ", completeness " << u.completeness
            << "\n";
  EXPECT_LE(e.rms_over_predicted, 1.5);
  EXPECT_GE(e.completeness, 0.99);
  EXPECT_GT(u.rms_over_predicted, 3.0 * e.rms_over_predicted);
}

}  // namespace
}  // namespace fringe
