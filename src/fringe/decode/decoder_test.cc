// The one scan decoder on the virtual scanner: every pattern family gives the true projector
// coordinate with no fringe-order error and no calibration, and bad input names what is wrong.
#include "fringe/decode/decoder.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/pattern/pattern_set.h"
#include "fringe/sim/scene.h"
#include "fringe/sim/simulator.h"

#include <cmath>
#include <numbers>
#include <string>

namespace fringe {
namespace {

struct FamilyCase {
  std::string name;
  PatternSetOptions set;
  std::string scene = "demo";
  PhaseMethod method = PhaseMethod::kAuto;
  bool unknown_shifts = false;  ///< the manifest says "shift": null for every sinusoid.
};

std::ostream& operator<<(std::ostream& os, const FamilyCase& c) { return os << c.name; }

FamilyCase Family(std::string name,
                  std::vector<double> periods,
                  int steps,
                  int gray_bits = 0,
                  double marker_px = -1.0) {
  FamilyCase c;
  c.name = std::move(name);
  c.set.periods = std::move(periods);
  c.set.steps = steps;
  c.set.gray_bits = gray_bits;
  c.set.marker_px = marker_px;
  return c;
}

class DecoderFamilyTest : public ::testing::TestWithParam<FamilyCase> {};

// Against the simulator's true projector column u: a fringe-order error moves u by a whole
// period (W_p/periods px); the noise at σ = 1 DN moves it by ~0.05 px. So every decoded
// pixel must lie within a quarter period of the truth, and the decoder must cover >= 97 % of
// the lit, visible pixels (the rest: the dim terminator, the marker line, region borders).
TEST_P(DecoderFamilyTest, DecodesTheTrueProjectorColumnWithoutOrderErrors) {
  const FamilyCase& c = GetParam();
  Scene scene = WithCameraWidth(MakeBuiltInScene(c.scene), 480);
  scene.sensor.noise_sigma_dn = 1.0;
  std::vector<PatternSpec> patterns = MakePatternSet(c.set);
  const Simulation sim = Simulate(scene, patterns);
  if (c.unknown_shifts) {
    for (PatternSpec& p : patterns) {
      if (p.kind == PatternKind::kSinusoid) p.shift_known = false;  // "shift": null
    }
  }
  DecodeOptions options;
  options.phase.method = c.method;
  options.significant_bits = scene.sensor.bit_depth;  // as a scan.json's "bit_depth" says
  const cv::Size projector(scene.calibration.projector.width, scene.calibration.projector.height);
  const DecodedScan d = DecodeAbsolutePhase(sim.images, patterns, projector, options);

  const double periods = d.absolute.periods;
  const double scale = projector.width / (2.0 * std::numbers::pi * periods);
  const double quarter_period = 0.25 * projector.width / periods;
  long lit = 0, decoded = 0, wrong = 0, nan_valid = 0;
  for (int y = 0; y < d.absolute.phase.rows; ++y) {
    for (int x = 0; x < d.absolute.phase.cols; ++x) {
      if (d.absolute.valid(y, x)) {
        nan_valid += !std::isfinite(d.absolute.phase(y, x));
      } else {
        EXPECT_TRUE(std::isnan(d.absolute.phase(y, x)))
            << "NaN where invalid, at " << x << "," << y;
      }
      if (!sim.truth.lit_visible(y, x)) continue;
      ++lit;
      if (!d.absolute.valid(y, x)) continue;
      ++decoded;
      const double u = d.absolute.phase(y, x) * scale;
      wrong += std::abs(u - sim.truth.projector_uv(y, x)[0]) > quarter_period;
    }
  }
  std::cout << c.name << ": " << decoded << " of " << lit << " lit pixels, " << wrong
            << " order errors\n";
  EXPECT_EQ(nan_valid, 0);
  EXPECT_EQ(wrong, 0);
  EXPECT_GE(static_cast<double>(decoded) / lit, 0.97);
  EXPECT_GT(d.summary.noise_sigma, 0.0);
}

INSTANTIATE_TEST_SUITE_P(
    VirtualScanner,
    DecoderFamilyTest,
    ::testing::Values(
        Family("hierarchical_4step_1_8_64", {1, 8, 64}, 4),
        Family("gray_12step_32", {32}, 12, -1),
        // Spatial unwrapping cannot order across a height step of more than half
        // a fringe (the demo scene's blocks): the face is one smooth surface.
        [] {
          FamilyCase c = Family("spatial_marker_4step_32_face", {32}, 4, 0, 640.0);
          c.scene = "face";
          return c;
        }(),
        [] {
          FamilyCase c = Family("unknown_shifts_aia_5step_1_8_64", {1, 8, 64}, 5);
          c.unknown_shifts = true;
          return c;
        }()),
    [](const auto& info) { return info.param.name; });

// The Reconstructor decodes through the Decoder: the same absolute phase, bit for bit.
TEST(DecoderTest, ReconstructionPhaseIsTheDecodersPhase) {
  Scene scene = WithCameraWidth(MakeBuiltInScene("demo"), 320);
  scene.sensor.noise_sigma_dn = 2.0;
  PatternSetOptions set;
  set.periods = {1, 8, 64};
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  const Simulation sim = Simulate(scene, patterns);
  const cv::Size camera(scene.calibration.camera.width, scene.calibration.camera.height);
  const cv::Size projector(scene.calibration.projector.width, scene.calibration.projector.height);
  for (bool single_pass : {true, false}) {
    DecodeOptions options;
    options.single_pass = single_pass;
    const Decoder decoder(patterns, camera, projector, options);
    EXPECT_EQ(decoder.UsesSinglePass(8), single_pass);
    DecodedScan a, b;
    decoder.Decode(sim.images, &a);
    decoder.Decode(sim.images, &b);  // buffers reused: the same result
    EXPECT_EQ(cv::countNonZero(a.absolute.valid != b.absolute.valid), 0);
    cv::Mat diff = a.absolute.phase != b.absolute.phase;
    diff.setTo(0, a.absolute.valid == 0);  // NaN != NaN
    EXPECT_EQ(cv::countNonZero(diff), 0);
    EXPECT_GT(a.summary.grown_pixels + a.summary.low_confidence_pixels, 0);
  }
}

// A calibration knows its projector; the decoder alone may not. Gray code then still decodes
// (stripe centres without their half-pixel offset), a marker position cannot.
TEST(DecoderTest, WithoutAProjectorSizeGrayCodeDecodesAndAMarkerIsRefused) {
  Scene scene = WithCameraWidth(MakeBuiltInScene("plane"), 320);
  scene.sensor.noise_sigma_dn = 0.5;
  PatternSetOptions gray;
  gray.periods = {32};
  gray.steps = 8;
  gray.gray_bits = -1;
  const std::vector<PatternSpec> gray_patterns = MakePatternSet(gray);
  const Simulation gray_sim = Simulate(scene, gray_patterns);
  const cv::Size projector(scene.calibration.projector.width, scene.calibration.projector.height);
  const DecodedScan with = DecodeAbsolutePhase(gray_sim.images, gray_patterns, projector);
  const DecodedScan without = DecodeAbsolutePhase(gray_sim.images, gray_patterns, {0, 0});
  EXPECT_GT(cv::countNonZero(with.absolute.valid), 0);
  EXPECT_EQ(cv::countNonZero(with.absolute.valid != without.absolute.valid), 0);
  cv::Mat diff;
  cv::absdiff(with.absolute.phase, without.absolute.phase, diff);
  cv::patchNaNs(diff, 0.0);
  double worst = 0.0;
  cv::minMaxLoc(diff, nullptr, &worst);
  EXPECT_LE(worst, 1e-6);  // the same orders: Φ = φ + 2πm with the same φ and m

  PatternSetOptions marker;
  marker.periods = {32};
  marker.marker_px = 100.0;
  const std::vector<PatternSpec> marker_patterns = MakePatternSet(marker);
  const cv::Size camera(scene.calibration.camera.width, scene.calibration.camera.height);
  EXPECT_THROW_MSG(Decoder(marker_patterns, camera, {0, 0}),
                   InvalidArgumentError,
                   "a marker position needs the projector size");
}

// DESIGN §4 bad inputs, as the decoder sees them.
TEST(DecoderTest, BadInputNamesWhatIsWrong) {
  PatternSetOptions set;
  set.periods = {1, 8};
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  const cv::Size camera(64, 48), projector(320, 200);
  const Decoder decoder(patterns, camera, projector);
  DecodedScan out;
  std::vector<cv::Mat> images(patterns.size(), cv::Mat(camera, CV_8UC1, cv::Scalar(100)));
  EXPECT_THROW_MSG(decoder.Decode(std::span(images).first(3), &out),
                   InvalidArgumentError,
                   "number of images differs");
  std::vector<cv::Mat> wrong_size = images;
  wrong_size[2] = cv::Mat(cv::Size(32, 48), CV_8UC1, cv::Scalar(100));
  EXPECT_THROW_MSG(decoder.Decode(wrong_size, &out), InvalidArgumentError, "image 2: size 32x48");
  std::vector<cv::Mat> mixed = images;
  mixed[5] = cv::Mat(camera, CV_16UC1, cv::Scalar(100));
  EXPECT_THROW_MSG(decoder.Decode(mixed, &out), InvalidArgumentError, "image 5: bit depth");
  EXPECT_THROW_MSG(decoder.Decode(images, &out), InvalidArgumentError, "no pixel has fringe");
  DecodeOptions bad;
  bad.unwrap_confidence = -1.0;
  EXPECT_THROW_MSG(Decoder(patterns, camera, projector, bad),
                   InvalidArgumentError,
                   "unwrap_confidence must be finite and >= 0");
  PatternSetOptions two;
  two.periods = {8};
  two.steps = 2;
  EXPECT_THROW(Decoder(MakePatternSet(two), camera, projector), InvalidArgumentError);
}

}  // namespace
}  // namespace fringe
