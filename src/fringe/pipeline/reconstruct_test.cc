// End-to-end laws on the virtual scanner, the real capture, and bad input.
#include "fringe/pipeline/reconstruct.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/eval/evaluate.h"
#include "fringe/io/scan.h"
#include "fringe/pattern/pattern_set.h"
#include "fringe/sim/scene.h"
#include "fringe/sim/simulator.h"

#include <cmath>
#include <numbers>

namespace fringe {
namespace {

// A built-in scene with its camera scaled to `width` pixels (same field of view), so the
// tests keep a few 10^5 pixels: enough for the statistics below, fast on 2 cores.
Scene SmallScene(const std::string& name, int width, double sigma) {
  Scene scene = WithCameraWidth(MakeBuiltInScene(name), width);
  scene.sensor.noise_sigma_dn = sigma;
  return scene;
}

struct LawCase {
  std::string name;
  std::string scene;
  std::vector<double> periods;
  int steps;
  int gray_bits;
  double sigma;
};

std::ostream& operator<<(std::ostream& os, const LawCase& c) { return os << c.name; }

class NoiseLawTest : public ::testing::TestWithParam<LawCase> {};

// DESIGN.md §4: RMS / predicted <= 1.05, gross outliers <= 1e-5, completeness >= 99 %.
// The cases are those where the physics allows all three at once: with 3 steps at 16
// periods and σ = 2 DN, the along-ray noise itself (~0.2 mm) puts Gaussian tails beyond the
// 1 mm outlier limit, and on spheres alone the terminator holds ~1 % of the lit pixels at
// B < 2.5 σ; those cells are measured in bench/accuracy.py (docs/benchmarks.md) instead.
TEST_P(NoiseLawTest, ReconstructionMeetsThePhysicalLimit) {
  const LawCase& c = GetParam();
  const Scene scene = SmallScene(c.scene, 640, c.sigma);
  PatternSetOptions set;
  set.periods = c.periods;
  set.steps = c.steps;
  set.gray_bits = c.gray_bits;
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  const Simulation sim = Simulate(scene, patterns);

  const Reconstructor reconstructor(scene.calibration, patterns);
  Reconstruction r;
  reconstructor.Reconstruct(sim.images, &r);
  const cv::Mat_<float> predicted = PredictRangeSigma(
      reconstructor, sim.truth.xyz, sim.truth.modulation, sim.truth.noise_sigma_dn);
  const EvaluationReport e = Evaluate(r.xyz, r.valid, sim.truth, predicted);
  RecordProperty("rms_over_predicted", std::to_string(e.rms_over_predicted));
  std::cout << c.name << ": " << e.BriefReport() << "\n";

  // The RMS over ~2e5 pixels has a relative sampling spread of ~1/sqrt(2n) = 0.16 %, so
  // the 5 % margin of DESIGN §4 is all model error (non-linearity at low modulation).
  EXPECT_LE(e.rms_over_predicted, 1.05);
  EXPECT_GE(e.rms_over_predicted, 0.9);  // a much lower ratio means the bound is mis-predicted
  EXPECT_LE(e.gross_outlier_fraction, 1e-5);
  EXPECT_GE(e.completeness, 0.99);
  EXPECT_EQ(e.spurious_pixels, 0);
  // Reconstructions never contain NaN/Inf points.
  for (int y = 0; y < r.xyz.rows; ++y)
    for (int x = 0; x < r.xyz.cols; ++x)
      if (r.valid(y, x)) {
        const cv::Vec3f p = r.xyz(y, x);
        ASSERT_TRUE(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]));
      }
}

INSTANTIATE_TEST_SUITE_P(
    VirtualScanner,
    NoiseLawTest,
    ::testing::Values(LawCase{"demo_4step_1_8_64_sigma1", "demo", {1, 8, 64}, 4, 0, 1.0},
                      LawCase{"demo_4step_1_8_64_sigma2", "demo", {1, 8, 64}, 4, 0, 2.0},
                      LawCase{"demo_12step_32_gray_sigma1", "demo", {32}, 12, -1, 1.0},
                      LawCase{"plane_3step_16_1_sigma05", "plane", {16, 1}, 3, 0, 0.5},
                      LawCase{"plane_3step_16_1_sigma1", "plane", {16, 1}, 3, 0, 1.0}),
    [](const auto& info) { return info.param.name; });

// The single pass (decode_pass.h) and the stage-by-stage path compute the same thing: every
// point equal to float rounding (the same float operations in the same order; 1e-4 mm
// allows for a different order of the last additions), the same validity and counters.
// The gross-outlier budget: 3-step x {16, 1} at σ = 1 DN has ~0.1 mm noise and Gaussian
// tails beyond 1 mm at ~1e-3 of the points; with max_gross_fraction the noisiest points go
// first until the expected count is within the budget. Checked against the ground truth: the
// realised gross fraction meets DESIGN §4's 1e-5 (the budget is 5e-6 because the measured B
// is noisy, see reconstruct.h), RMS stays at the bound and only the dim points are dropped.
TEST(ReconstructTest, GrossOutlierBudgetDropsTheNoisiestPoints) {
  const Scene scene = SmallScene("demo", 640, 1.0);
  PatternSetOptions set;
  set.periods = {16, 1};
  set.steps = 3;
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  const Simulation sim = Simulate(scene, patterns);
  ReconstructOptions budget_options;
  budget_options.filters.max_gross_fraction = 5e-6;
  const Reconstructor plain(scene.calibration, patterns);
  const Reconstructor budget(scene.calibration, patterns, budget_options);
  Reconstruction a, b;
  plain.Reconstruct(sim.images, &a);
  budget.Reconstruct(sim.images, &b);
  const cv::Mat_<float> predicted =
      PredictRangeSigma(plain, sim.truth.xyz, sim.truth.modulation, sim.truth.noise_sigma_dn);
  const EvaluationReport ea = Evaluate(a.xyz, a.valid, sim.truth, predicted);
  const EvaluationReport eb = Evaluate(b.xyz, b.valid, sim.truth, predicted);
  std::cout << "no budget: " << ea.BriefReport() << "\nbudget 5e-6: " << eb.BriefReport() << " ("
            << b.summary.filters.budget_points << " dropped, " << b.summary.filters.expected_gross
            << " expected)\n";
  EXPECT_EQ(a.summary.filters.budget_points, 0);
  EXPECT_GT(ea.gross_outlier_fraction, 1e-5);  // the case needs the budget
  EXPECT_GT(b.summary.filters.budget_points, 0);
  EXPECT_LE(b.summary.filters.expected_gross, 5e-6 * static_cast<double>(b.summary.points) + 1e-9);
  EXPECT_LE(eb.gross_outlier_fraction, 1e-5);
  EXPECT_LE(eb.rms_over_predicted, 1.05);
  // The dropped points are the dim ones: the completeness loss is the price, not a collapse.
  EXPECT_GE(eb.completeness, 0.95);
  for (int y = 0; y < b.valid.rows; ++y)
    for (int x = 0; x < b.valid.cols; ++x)
      ASSERT_EQ(b.valid(y, x) != 0, std::isfinite(b.xyz(y, x)[2]));
  // Options are checked.
  ReconstructOptions bad;
  bad.filters.max_gross_fraction = 1.0;
  std::string why;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_NE(why.find("max_gross_fraction"), std::string::npos);
}

TEST(ReconstructTest, SinglePassEqualsStageByStage) {
  const Scene scene = SmallScene("demo", 480, 2.0);  // σ = 2: low-confidence and grown pixels
  PatternSetOptions set;
  set.periods = {1, 8, 64};
  set.steps = 4;
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  const Simulation sim = Simulate(scene, patterns);
  ReconstructOptions staged_options;
  staged_options.decode.single_pass = false;
  Reconstruction fused, staged;
  Reconstructor(scene.calibration, patterns).Reconstruct(sim.images, &fused);
  Reconstructor(scene.calibration, patterns, staged_options).Reconstruct(sim.images, &staged);
  EXPECT_TRUE(fused.decoded.groups.empty());
  EXPECT_EQ(staged.decoded.groups.size(), 3u);
  EXPECT_GT(fused.decoded.summary.low_confidence_pixels, 0);
  EXPECT_GT(fused.decoded.summary.grown_pixels, 0);
  EXPECT_EQ(fused.decoded.summary.low_confidence_pixels,
            staged.decoded.summary.low_confidence_pixels);
  EXPECT_EQ(fused.decoded.summary.grown_pixels, staged.decoded.summary.grown_pixels);
  EXPECT_EQ(fused.decoded.summary.order_outliers, staged.decoded.summary.order_outliers);
  EXPECT_EQ(fused.summary.points, staged.summary.points);
  EXPECT_DOUBLE_EQ(fused.decoded.summary.noise_sigma, staged.decoded.summary.noise_sigma);
  EXPECT_EQ(cv::countNonZero(fused.valid != staged.valid), 0);
  double max_diff = 0.0;
  long finite_mismatch = 0;  // the single pass triangulates in the pass and revises after
  for (int y = 0; y < fused.xyz.rows; ++y)
    for (int x = 0; x < fused.xyz.cols; ++x) {
      finite_mismatch += (fused.valid(y, x) != 0) != std::isfinite(fused.xyz(y, x)[2]);
      if (fused.valid(y, x)) {
        max_diff = std::max(max_diff, cv::norm(fused.xyz(y, x) - staged.xyz(y, x)));
      }
    }
  EXPECT_EQ(finite_mismatch, 0);
  EXPECT_LE(max_diff, 1e-4);
  for (const auto& [a, b] : {std::pair{&fused.decoded.wrapped, &staged.decoded.wrapped},
                             std::pair{&fused.decoded.modulation, &staged.decoded.modulation},
                             std::pair{&fused.decoded.texture, &staged.decoded.texture}}) {
    cv::Mat diff;
    cv::absdiff(*a, *b, diff);
    cv::patchNaNs(diff, 0.0);
    double worst = 0.0;
    cv::minMaxLoc(diff, nullptr, &worst);
    EXPECT_LE(worst, 1e-4);
  }
}

// A workspace kept across frames (as the studio and the bindings keep one) gives each frame
// exactly the result of a fresh reconstruction; the summaries name the path each stage took.
TEST(ReconstructTest, AWorkspaceReusedAcrossFramesChangesNoResult) {
  PatternSetOptions set;
  set.periods = {1, 8, 64};
  set.steps = 4;
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  const Scene first_scene = SmallScene("demo", 320, 1.0);
  Scene second_scene = SmallScene("sphere", 320, 2.0);
  second_scene.calibration = first_scene.calibration;  // one scanner, two objects
  const Simulation first = Simulate(first_scene, patterns);
  const Simulation second = Simulate(second_scene, patterns);
  for (const bool repair : {false, true}) {
    SCOPED_TRACE(repair ? "staged (majority repair)" : "fused");
    ReconstructOptions options;
    options.decode.repair_fringe_orders = repair;  // the repair takes the staged path
    const Reconstructor reconstructor(first_scene.calibration, patterns, options);
    EXPECT_EQ(reconstructor.UsesFusedPath(8), !repair);
    ReconstructionWorkspace workspace;
    Reconstruction frame;
    for (const Simulation* sim : {&first, &second, &first}) {
      reconstructor.Reconstruct(sim->images, &workspace, &frame);
      Reconstruction fresh;
      reconstructor.Reconstruct(sim->images, &fresh);
      EXPECT_EQ(frame.summary.points, fresh.summary.points);
      EXPECT_EQ(frame.summary.points, cv::countNonZero(frame.valid));
      EXPECT_EQ(cv::countNonZero(frame.valid != fresh.valid), 0);
      long differ = 0;  // coordinates not bit-equal (NaN in both counts as equal)
      for (int y = 0; y < frame.xyz.rows; ++y) {
        for (int x = 0; x < frame.xyz.cols; ++x) {
          for (int c = 0; c < 3; ++c) {
            const float u = frame.xyz(y, x)[c], v = fresh.xyz(y, x)[c];
            differ += !(u == v || (std::isnan(u) && std::isnan(v)));
          }
        }
      }
      EXPECT_EQ(differ, 0);
      EXPECT_STREQ(frame.summary.triangulation.path, repair ? "rows" : "fused");
      EXPECT_EQ(frame.summary.triangulation.points, frame.summary.points);  // no point filter
      EXPECT_NE(BriefReport(frame).find(repair ? "triangulate (rows)" : "triangulate (fused)"),
                std::string::npos)
          << BriefReport(frame);
    }
  }
}

// DESIGN §4 / VDI/VDE 2634-2 on the virtual ball bar: the probing size error P_S of each
// sphere and the sphere-spacing error are zero within 3 standard uncertainties of their
// fits (no systematic error above the noise).
TEST(ReconstructTest, BallBarSizeAndSpacingErrorsAreZeroWithinTheirUncertainty) {
  const Scene scene = SmallScene("ball-bar", 640, 1.0);
  PatternSetOptions set;
  set.periods = {1, 8, 64};
  set.steps = 4;
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  const Simulation sim = Simulate(scene, patterns);
  const Reconstructor reconstructor(scene.calibration, patterns);
  Reconstruction r;
  reconstructor.Reconstruct(sim.images, &r);
  const EvaluationReport e = Evaluate(r.xyz, r.valid, sim.truth);
  std::cout << e.BriefReport();
  int spheres = 0;
  for (const ObjectFigures& o : e.objects) {
    if (o.kind != "sphere") continue;
    ++spheres;
    ASSERT_TRUE(std::isfinite(o.size_error_sigma_mm)) << o.name;
    EXPECT_GT(o.size_error_sigma_mm, 0.0);
    EXPECT_LE(std::abs(o.size_error_mm), 3.0 * o.size_error_sigma_mm) << o.name;
  }
  EXPECT_EQ(spheres, 2);
  ASSERT_EQ(e.sphere_spacing_errors.size(), 1u);
  ASSERT_EQ(e.sphere_spacing_sigmas_mm.size(), 1u);
  EXPECT_GT(e.sphere_spacing_sigmas_mm[0], 0.0);
  EXPECT_LE(std::abs(e.sphere_spacing_errors[0].second), 3.0 * e.sphere_spacing_sigmas_mm[0]);
}

// Issue target for spatial unwrapping end to end: a 4-step single-frequency scan plus one
// marker image of a smooth scene, reconstructed with default options (the plan picks spatial
// unwrapping and the marker by itself): completeness >= 99 %, gross <= 1e-4, RMS within
// 1.05x the noise bound (sampling spread of the RMS over >= 1e5 points is ~0.2 %).
TEST(ReconstructTest, SingleFrequencyWithMarkerChoosesSpatialUnwrapping) {
  for (const char* name : {"plane", "face"}) {
    const Scene scene = SmallScene(name, 640, 1.0);
    PatternSetOptions set;
    set.periods = {32};
    set.steps = 4;
    set.marker_px = 640;
    const std::vector<PatternSpec> patterns = MakePatternSet(set);  // 4 fringes + marker
    const Simulation sim = Simulate(scene, patterns);
    ReconstructOptions options;
    options.decode.significant_bits = scene.sensor.bit_depth;  // as a scan.json's "bit_depth" says
    const Reconstructor reconstructor(scene.calibration, patterns, options);
    EXPECT_EQ(reconstructor.plan().PrimaryAxis().method, UnwrapMethod::kSpatial) << name;
    Reconstruction r;
    reconstructor.Reconstruct(sim.images, &r);
    const cv::Mat_<float> predicted = PredictRangeSigma(
        reconstructor, sim.truth.xyz, sim.truth.modulation, sim.truth.noise_sigma_dn);
    const EvaluationReport e = Evaluate(r.xyz, r.valid, sim.truth, predicted);
    std::cout << name << ": " << e.BriefReport();
    EXPECT_GE(e.completeness, 0.99) << name;
    EXPECT_LE(e.gross_outlier_fraction, 1e-4) << name;
    EXPECT_LE(e.rms_over_predicted, 1.05) << name;
  }
}

// Fewer fringe images through the whole pipeline: FTP (one image) and 2+1 (two images + the
// mean level from the white and black flats), each unwrapped spatially and made absolute by
// a marker image. Their noise exceeds the 4-step bound the evaluation predicts by the
// methods' own noise gain (FTP's band-limited filter: ~1.4×, 2+1 with a (W+B)/2 flat:
// ~1.7×); 2.5× is the margin, with no gross outlier and nearly every lit pixel kept.
TEST(ReconstructTest, FourierAndTwoPlusOneReconstructWithAMarker) {
  const Scene scene = SmallScene("plane", 640, 1.0);
  PatternSetOptions set;
  set.periods = {64};
  set.steps = 4;
  set.marker_px = 640;
  set.flats = true;
  const std::vector<PatternSpec> all = MakePatternSet(set);  // 4 fringes, marker, white, black
  const Simulation sim = Simulate(scene, all);
  const cv::Mat_<float> predicted = [&] {
    const Reconstructor four(scene.calibration, all);
    return PredictRangeSigma(four, sim.truth.xyz, sim.truth.modulation, sim.truth.noise_sigma_dn);
  }();
  struct Case {
    PhaseMethod method;
    std::vector<int> images;
    double min_completeness;
  };
  for (const Case& c : {Case{PhaseMethod::kFtp, {0, 4}, 0.9},
                        Case{PhaseMethod::kTwoPlusOne, {0, 1, 4, 5, 6}, 0.99}}) {
    std::vector<PatternSpec> patterns;
    std::vector<cv::Mat> images;
    for (int i : c.images) {
      patterns.push_back(all[i]);
      images.push_back(sim.images[i]);
    }
    ReconstructOptions options;
    options.decode.phase.method = c.method;
    const Reconstructor reconstructor(scene.calibration, patterns, options);
    EXPECT_EQ(reconstructor.plan().PrimaryAxis().method, UnwrapMethod::kSpatial);
    Reconstruction r;
    reconstructor.Reconstruct(images, &r);
    const EvaluationReport e = Evaluate(r.xyz, r.valid, sim.truth, predicted);
    std::cout << ToString(c.method) << ": " << e.BriefReport();
    EXPECT_GE(e.completeness, c.min_completeness) << ToString(c.method);
    EXPECT_EQ(e.gross_outliers, 0) << ToString(c.method);
    EXPECT_LE(e.rms_over_predicted, 2.5) << ToString(c.method);
  }
  ReconstructOptions ftp;
  ftp.decode.phase.method = PhaseMethod::kFtpOrthogonal;
  EXPECT_THROW_MSG(Reconstructor(scene.calibration, std::vector<PatternSpec>{all[0], all[4]}, ftp),
                   InvalidArgumentError,
                   "needs exactly one image and one image of the same frequency along the other");
  ReconstructOptions two;
  two.decode.phase.method = PhaseMethod::kTwoPlusOne;
  const std::vector<PatternSpec> no_flats(all.begin(), all.begin() + 5);
  EXPECT_THROW_MSG(Reconstructor(scene.calibration, no_flats, two),
                   InvalidArgumentError,
                   "needs the fringes' mean level");
}

// DESIGN §4 harmonic law end to end: a projector of gamma 2.2 costs a 3-step scan 0.29 rad
// of phase (the unwrapping then fails wholesale); with the response in the calibration the
// pipeline corrects it back to the noise law. 1.7× leaves room for the correction's noise
// gain where the distorted fringe is flat (docs/phase.md: about 1.5× here).
TEST(ReconstructTest, CalibratedProjectorResponseIsCorrected) {
  Scene scene = SmallScene("plane", 640, 1.0);
  scene.projector.gamma = 2.2;
  PatternSetOptions set;
  set.periods = {1, 16};
  set.steps = 3;
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  const Simulation sim = Simulate(scene, patterns);
  Calibration calibration = scene.calibration;
  const Reconstructor plain(calibration, patterns);
  const cv::Mat_<float> predicted =
      PredictRangeSigma(plain, sim.truth.xyz, sim.truth.modulation, sim.truth.noise_sigma_dn);
  Reconstruction r;
  plain.Reconstruct(sim.images, &r);
  const EvaluationReport uncorrected = Evaluate(r.xyz, r.valid, sim.truth, predicted);
  calibration.projector_response = ProjectorResponse{2.2, {}};
  const Reconstructor corrected_reconstructor(calibration, patterns);
  corrected_reconstructor.Reconstruct(sim.images, &r);
  const EvaluationReport corrected = Evaluate(r.xyz, r.valid, sim.truth, predicted);
  std::cout << "uncorrected: " << uncorrected.BriefReport()
            << "corrected: " << corrected.BriefReport();
  EXPECT_GT(uncorrected.rms_over_predicted, 10.0);
  EXPECT_LE(corrected.rms_over_predicted, 1.7);
  EXPECT_GE(corrected.completeness, 0.99);
  EXPECT_NE(r.decoded.summary.phase_messages[0].find("response corrected"), std::string::npos);
}

// Orthogonal FTP: an x-fringe and a y-fringe image of the same frequency (plus the marker)
// decode the column; the y image removes the DC term (docs/phase.md).
TEST(ReconstructTest, OrthogonalFourierReconstructs) {
  const Scene scene = SmallScene("plane", 640, 1.0);
  const std::vector<PatternSpec> patterns = {PatternSpec::Sinusoid(Axis::kX, 64, 0.0),
                                             PatternSpec::Sinusoid(Axis::kY, 64, 0.0),
                                             PatternSpec::Marker(Axis::kX, 640)};
  const Simulation sim = Simulate(scene, patterns);
  ReconstructOptions options;
  options.decode.phase.method = PhaseMethod::kFtpOrthogonal;
  const Reconstructor reconstructor(scene.calibration, patterns, options);
  Reconstruction r;
  reconstructor.Reconstruct(sim.images, &r);
  const EvaluationReport e = Evaluate(r.xyz, r.valid, sim.truth);
  std::cout << "ftp-orthogonal: " << e.BriefReport();
  EXPECT_GE(e.completeness, 0.9);
  EXPECT_EQ(e.gross_outliers, 0);
  EXPECT_LE(e.rms_mm, 0.1);  // the 4-step bound here is 0.02 mm; FTP's filter costs ~1.5-2x
}

TEST(ReconstructTest, SixteenBitScanIsNotReducedToEightBits) {
  Scene scene = SmallScene("plane", 320, 0.0);
  scene.sensor.bit_depth = 16;
  scene.illumination.projector_dn *= 257.0;
  scene.illumination.ambient_dn *= 257.0;
  PatternSetOptions set;
  set.periods = {1, 16};
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  const Simulation sim = Simulate(scene, patterns);
  ASSERT_EQ(sim.images[0].depth(), CV_16U);
  const Reconstructor reconstructor(scene.calibration, patterns);
  Reconstruction r;
  reconstructor.Reconstruct(sim.images, &r);
  EXPECT_EQ(r.decoded.summary.bit_depth, 16);
  const EvaluationReport e = Evaluate(r.xyz, r.valid, sim.truth);
  // Noise-free 16-bit quantization (1/65535 of full scale) leaves ~1e-4 mm errors; 8-bit
  // would leave ~0.02 mm at this geometry.
  EXPECT_LT(e.rms_mm, 2e-3);
  EXPECT_GE(e.completeness, 0.99);
}

TEST(ReconstructTest, SaturatedAndUnlitPixelsAreMaskedNotWrong) {
  Scene scene = SmallScene("demo", 320, 1.0);
  scene.illumination.projector_dn = 600.0;  // far beyond 255: most lit pixels clip
  PatternSetOptions set;
  set.periods = {1, 8, 64};
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  const Simulation sim = Simulate(scene, patterns);
  const Reconstructor reconstructor(scene.calibration, patterns);
  Reconstruction r;
  reconstructor.Reconstruct(sim.images, &r);
  const EvaluationReport e = Evaluate(r.xyz, r.valid, sim.truth);
  // Whatever survives the saturation-aware fit is right: no spurious points in shadows and
  // no more gross outliers than the noise tails of the few low-modulation survivors allow.
  EXPECT_LE(e.gross_outlier_fraction, 1e-4);
  EXPECT_EQ(e.spurious_pixels, 0);
  EXPECT_GT(e.reconstructed_pixels, 0);
}

TEST(ReconstructTest, BadImagesNameTheImage) {
  const Scene scene = SmallScene("plane", 160, 1.0);
  PatternSetOptions set;
  set.periods = {1, 8};
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  Simulation sim = Simulate(scene, patterns);
  const Reconstructor reconstructor(scene.calibration, patterns);
  Reconstruction r;
  std::vector<cv::Mat> fewer(sim.images.begin(), sim.images.end() - 1);
  EXPECT_THROW_MSG(reconstructor.Reconstruct(fewer, &r),
                   InvalidArgumentError,
                   "number of images differs from the number of patterns");
  std::vector<cv::Mat> resized = sim.images;
  cv::Mat small(10, 10, CV_8UC1, cv::Scalar(0));
  resized[5] = small;
  EXPECT_THROW_MSG(reconstructor.Reconstruct(resized, &r),
                   InvalidArgumentError,
                   "image 5: size 10x10, expected 160x");
  std::vector<cv::Mat> deeper = sim.images;
  deeper[2].convertTo(deeper[2], CV_16U);
  EXPECT_THROW_MSG(reconstructor.Reconstruct(deeper, &r),
                   InvalidArgumentError,
                   "image 2: bit depth differs from image 0");
}

TEST(ReconstructTest, WrongFrameOrderIsReportedNotReconstructed) {
  const Scene scene = SmallScene("demo", 320, 1.0);
  PatternSetOptions set;
  set.periods = {1, 8, 64};
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  Simulation sim = Simulate(scene, patterns);
  std::swap(sim.images[9], sim.images[10]);  // two frames of the 64-period group
  const Reconstructor reconstructor(scene.calibration, patterns);
  Reconstruction r;
  EXPECT_THROW_MSG(reconstructor.Reconstruct(sim.images, &r),
                   InvalidArgumentError,
                   "do not fit their phase shifts");
}

TEST(ReconstructTest, BlankImagesAreReported) {
  const Scene scene = SmallScene("plane", 160, 1.0);
  PatternSetOptions set;
  set.periods = {1, 8};
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  std::vector<cv::Mat> blank(patterns.size(),
                             cv::Mat(scene.calibration.camera.height,
                                     scene.calibration.camera.width,
                                     CV_8UC1,
                                     cv::Scalar(20)));
  const Reconstructor reconstructor(scene.calibration, patterns);
  Reconstruction r;
  EXPECT_THROW_MSG(reconstructor.Reconstruct(blank, &r),
                   InvalidArgumentError,
                   "no pixel has fringe modulation above");
}

// The real capture: 12-step x 32 periods + complementary Gray code, no white/black images.
TEST(ReconstructRealCaptureTest, SlmasterMonoReconstructsDenseAndConsistent) {
  FRINGE_REQUIRE_SHARED_CAPTURE(capture, "slmaster-mono");
  const Scan scan = LoadScan(capture / "scan.json");
  const Reconstruction r = ReconstructScan(scan);
  EXPECT_GT(r.summary.points, 150000);  // the relief covers ~2e5 pixels
  long depth_ok = 0, jumps = 0, neighbours = 0;
  for (int y = 0; y < r.xyz.rows; ++y) {
    for (int x = 0; x < r.xyz.cols; ++x) {
      if (!r.valid(y, x)) continue;
      const cv::Vec3f p = r.xyz(y, x);
      ASSERT_TRUE(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]));
      if (p[2] > 650 && p[2] < 800) ++depth_ok;
      // Neighbours on the relief (the background at ~1.4 m is 4x noisier: z² law).
      if (p[2] < 800 && x + 1 < r.xyz.cols && r.valid(y, x + 1) && r.xyz(y, x + 1)[2] < 800) {
        ++neighbours;
        if (std::abs(r.xyz(y, x + 1)[2] - p[2]) > 10.0f) ++jumps;
      }
    }
  }
  // ~0.5 % of the points lie on a background surface at the left image border (~1.4 m).
  EXPECT_GT(static_cast<double>(depth_ok) / r.summary.points, 0.99);
  // This rig resolves ~2 mm of depth per projector pixel (730 mm away, 108 mm baseline), so
  // its depth noise is ~0.5 mm; a fringe-order error moves a point by a whole period
  // (60 projector pixels, > 50 mm). Neighbours more than 10 mm apart (20 sigma of the noise)
  // are order errors or true edges, and must be rare on a plaster relief.
  EXPECT_LT(static_cast<double>(jumps) / neighbours, 1e-3);
  // Gray-code / phase order consistency: Φ - Φ_c spans ±π/2 over a half-period stripe (plus
  // noise and the Gray/phase misalignment); an order error would put it near ±2π.
  long consistent = 0, total = 0;
  const double periods = 32.0, stripes = 64.0, width = scan.calibration.projector.width;
  for (int y = 0; y < r.xyz.rows; ++y) {
    for (int x = 0; x < r.xyz.cols; ++x) {
      if (!r.valid(y, x) || !r.decoded.gray.valid(y, x)) continue;
      const double uc = (r.decoded.gray.stripe(y, x) + 0.5) * width / stripes - 0.5;
      const double phic = 2.0 * std::numbers::pi * periods * uc / width;
      ++total;
      if (std::abs(r.decoded.unwrapped(y, x) - phic) < 0.75 * std::numbers::pi) ++consistent;
    }
  }
  ASSERT_GT(total, 0);
  EXPECT_GT(static_cast<double>(consistent) / total, 0.999);
}

}  // namespace
}  // namespace fringe
