// Carré and AIA: exactness for unknown shifts, recovery of piezo-like shifts, bad input.
#include "fringe/phase/unknown_shifts.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/phase/phase_method.h"
#include "fringe/phase/phase_test_util.h"

#include <cmath>
#include <numbers>

namespace fringe {
namespace {

using testing::MakeFrames;
using testing::PhaseError;

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

// DESIGN §4: Carré is exact for any equal unknown step. In double precision the only error is
// rounding: 1e-9 rad is ~10^6 ulps of margin, yet far below any algorithmic residue.
TEST(CarreTest, ExactForAnyEqualStepInDouble) {
  for (double step_deg : {60.0, 90.0, 120.0}) {
    const double alpha = 0.5 * step_deg * kDeg;
    double worst_phase = 0.0, worst_step = 0.0;
    for (int i = 0; i < 3600; ++i) {
      const double phi = -kPi + 2 * kPi * (i + 0.5) / 3600;  // phase of frame 0
      double frame[4];
      for (int k = 0; k < 4; ++k) frame[k] = 120.0 + 80.0 * std::cos(phi + 2 * alpha * k);
      double half = 0.0;
      const double centre = CarrePixel(frame[0], frame[1], frame[2], frame[3], &half);
      worst_phase =
          std::max(worst_phase, std::abs(std::remainder(centre - (phi + 3 * alpha), 2 * kPi)));
      // α is determined wherever sin φ_c is not tiny (there the ratio is 0/0-like).
      if (std::abs(std::sin(phi + 3 * alpha)) > 0.1) {
        worst_step = std::max(worst_step, std::abs(half - alpha));
      }
    }
    std::cout << "Carre 2α=" << step_deg << "°: max phase error " << worst_phase
              << " rad, max α error " << worst_step << " rad\n";
    EXPECT_LT(worst_phase, 1e-9) << step_deg;
    EXPECT_LT(worst_step, 1e-9) << step_deg;
  }
}

TEST(CarreTest, ImagesGiveTheStepAndThePhaseOfFrameZero) {
  auto rng = testing::TestRng();
  for (double step_deg : {60.0, 90.0, 120.0}) {
    const double step = step_deg * kDeg;
    const std::vector<double> shifts = {0.0, step, 2 * step, 3 * step};
    const auto frames = MakeFrames(96, 128, shifts, 120, 80, 0, &rng);
    WrappedPhase out;
    const CarreResult r = ComputeCarrePhase(frames, {}, {}, &out);
    EXPECT_NEAR(r.step_rad, step, 1e-5) << step_deg;
    // Float images and output: rounding of ~1e-7 relative, amplified by 1/sin²α cos α.
    EXPECT_LT(PhaseError(out).max, 2e-5) << step_deg;
    EXPECT_NEAR(out.modulation(7, 7), 80.0, 1e-2) << step_deg;
  }
}

// The seeds' piezo shifter: positions 5, 11, 17, 25 µm at 15°/µm are 0°, 90°, 180°, 300°
// where a linear drive would give 0°, 90°, 180°, 270° (the nominal values that start the
// iteration).
std::vector<double> PiezoShifts() {
  std::vector<double> s;
  for (double um : {5.0, 11.0, 17.0, 25.0}) s.push_back((um - 5.0) * 15.0 * kDeg);
  return s;
}

std::vector<cv::Mat> ToBytes(const std::vector<cv::Mat>& frames) {
  std::vector<cv::Mat> out;
  for (const cv::Mat& f : frames) {
    cv::Mat b;
    f.convertTo(b, CV_8U);  // rounds: quantisation adds 1/12 DN² to the noise
    out.push_back(b);
  }
  return out;
}

TEST(AiaTest, RecoversPiezoShiftsWithinHalfADegreeAtOneDn) {
  auto rng = testing::TestRng();
  const std::vector<double> truth = PiezoShifts();
  const auto frames = ToBytes(MakeFrames(240, 320, truth, 120, 90, 1.0, &rng));
  const std::vector<double> nominal = {0.0, 90 * kDeg, 180 * kDeg, 270 * kDeg};
  WrappedPhase out;
  const AiaResult r = ComputeAiaPhase(frames, nominal, {}, {}, &out);
  ASSERT_EQ(r.shifts.size(), 4u);
  EXPECT_TRUE(r.converged);
  double worst = 0.0;
  for (int k = 0; k < 4; ++k) {
    worst = std::max(worst, std::abs(std::remainder(r.shifts[k] - truth[k], 2 * kPi)));
  }
  std::cout << "AIA: shifts " << r.shifts[1] / kDeg << ", " << r.shifts[2] / kDeg << ", "
            << r.shifts[3] / kDeg << "° in " << r.iterations << " iterations, max error "
            << worst / kDeg << "°\n";
  EXPECT_LT(worst, 0.5 * kDeg);
  // The phase with the estimated shifts is at the noise level of those shifts.
  const double noise = PhaseNoiseSigma(4, std::sqrt(1.0 + 1.0 / 12), 90);
  const testing::PhaseErrorStats e = PhaseError(out);
  EXPECT_LT(e.rms, 1.3 * noise);  // non-equal shifts raise the noise gain ~10 %
  // Started from the nominal shifts the result keeps their sign; without a start (equal
  // steps) too.
  const AiaResult blind = ComputeAiaPhase(frames, {}, {}, {}, &out);
  EXPECT_NEAR(std::remainder(blind.shifts[3] - truth[3], 2 * kPi), 0.0, 0.5 * kDeg);
}

TEST(AiaTest, ThroughRetrievePhaseWithUnknownShifts) {
  auto rng = testing::TestRng();
  const std::vector<double> truth = {0.0, 1.2, 2.9, 4.1, 5.3};
  const auto frames = MakeFrames(96, 128, truth, 120, 90, 0.0, &rng);
  const std::vector<double> unknown(5, kUnknownShift);
  const PhaseRetrieval r = RetrievePhase(frames, unknown);
  EXPECT_EQ(r.method, PhaseMethod::kAia);
  ASSERT_EQ(r.shifts.size(), 5u);
  for (int k = 0; k < 5; ++k) EXPECT_NEAR(r.shifts[k], truth[k], 1e-4) << k;
  EXPECT_LT(PhaseError(r.phase).max, 2e-4);
  EXPECT_NE(r.message.find("aia"), std::string::npos);
  PhaseMethodOptions carre;
  carre.method = PhaseMethod::kCarre;
  const std::vector<double> equal = {0.0, 1.3, 2.6, 3.9};
  const PhaseRetrieval c = RetrievePhase(
      MakeFrames(96, 128, equal, 120, 90, 0.0, &rng), std::vector<double>(4, kUnknownShift), carre);
  EXPECT_NEAR(c.shifts[3], 3.9, 1e-4);
}

TEST(UnknownShiftsTest, BadInputIsNamed) {
  WrappedPhase out;
  const std::vector<cv::Mat> blank(4, cv::Mat(16, 16, CV_8UC1, cv::Scalar(100)));
  EXPECT_THROW_MSG(ComputeCarrePhase(blank, {}, {}, &out),
                   InvalidArgumentError,
                   "carre: no pixel determines the step");
  EXPECT_THROW_MSG(ComputeCarrePhase(std::span(blank).first(3), {}, {}, &out),
                   InvalidArgumentError,
                   "carre: 3 frames, expected 4");
  EXPECT_THROW_MSG(ComputeAiaPhase(blank, {}, {}, {}, &out),
                   InvalidArgumentError,
                   "aia: only 0 pixels with modulation");
  EXPECT_THROW_MSG(ComputeAiaPhase(std::span(blank).first(2), {}, {}, {}, &out),
                   InvalidArgumentError,
                   "aia: 2 frames, expected at least 3");
  EXPECT_THROW_MSG(ComputeAiaPhase(blank, std::vector<double>{0, 1}, {}, {}, &out),
                   InvalidArgumentError,
                   "aia: 2 initial shifts for 4 frames");
  AiaOptions bad;
  bad.stride = 0;
  EXPECT_THROW_MSG(
      ComputeAiaPhase(blank, {}, {}, bad, &out), InvalidArgumentError, "aia: options: stride = 0");
}

}  // namespace
}  // namespace fringe
