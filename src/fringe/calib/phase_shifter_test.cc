#include "fringe/calib/phase_shifter.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/phase/phase_shift.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace fringe {
namespace {

// Fringes with ~6 periods across 160 px and a tilt, A = 120, B = 80, 8-bit with noise σ.
std::vector<cv::Mat> Frames(const std::vector<double>& shifts, double sigma, std::mt19937_64* rng) {
  std::normal_distribution<double> noise(0.0, sigma);
  std::vector<cv::Mat> frames;
  for (double s : shifts) {
    cv::Mat_<uint8_t> f(120, 160);
    for (int y = 0; y < f.rows; ++y) {
      for (int x = 0; x < f.cols; ++x) {
        const double phi = 2 * M_PI * (x / 27.0 + y / 90.0) + 0.001 * x * x;
        f(y, x) = cv::saturate_cast<uint8_t>(120 + 80 * std::cos(phi + s) + noise(*rng));
      }
    }
    frames.push_back(f);
  }
  return frames;
}

TEST(EstimatePhaseShiftsTest, RecoversDetunedShifts) {
  auto rng = testing::TestRng();
  // A phase shifter running 6 % slow with a 0.05 rad error on the last step.
  const std::vector<double> actual = {0.0, 1.4765, 2.9531, 4.4796};
  const std::vector<cv::Mat> frames = Frames(actual, 1.0, &rng);
  const std::vector<double> nominal = EqualPhaseShifts(4);
  const PhaseShiftEstimate est = EstimatePhaseShifts(frames, nominal);
  ASSERT_TRUE(est.converged) << est.message;
  double max_err = 0;
  for (size_t k = 0; k < actual.size(); ++k) {
    max_err = std::max(max_err, std::abs(est.shifts[k] - actual[k]));
  }
  std::printf("shift estimate: max error %.2e rad after %d iterations (%ld px, residual %.2f DN)\n",
              max_err,
              est.iterations,
              est.pixels,
              est.rms_residual);
  // σ_I = 1 DN (plus 8-bit rounding) over 19200 pixels at B = 80: each per-frame fit has a
  // shift σ of ~sqrt(2)/(80·sqrt(19200)) = 1e-4 rad; 2e-3 leaves room for the coupling through φ.
  EXPECT_LE(max_err, 2e-3);
  EXPECT_NEAR(est.rms_residual, std::sqrt(1.0 + 1.0 / 12), 0.3);  // noise + rounding
}

TEST(EstimatePhaseShiftsTest, TooFewFringesIsReported) {
  // A flat phase over the region: the per-frame model cannot separate shift and offset.
  std::vector<cv::Mat> frames;
  for (int k = 0; k < 4; ++k) {
    frames.push_back(cv::Mat(40, 40, CV_8UC1, cv::Scalar(120 + 60 * std::cos(k * M_PI / 2))));
  }
  const PhaseShiftEstimate est = EstimatePhaseShifts(frames, EqualPhaseShifts(4));
  EXPECT_FALSE(est.converged);
  EXPECT_NE(est.message.find("phase not spread"), std::string::npos);
}

TEST(EstimatePhaseShiftsTest, BadInputThrows) {
  std::vector<cv::Mat> frames(2, cv::Mat(8, 8, CV_8UC1, cv::Scalar(0)));
  EXPECT_THROW_MSG(
      EstimatePhaseShifts(frames, std::vector<double>(2)), InvalidArgumentError, "frames");
  frames.resize(3, frames[0]);
  EXPECT_THROW_MSG(
      EstimatePhaseShifts(frames, std::vector<double>(4)), InvalidArgumentError, "shifts");
  PhaseShiftEstimationOptions o;
  o.max_iterations = 0;
  EXPECT_THROW_MSG(EstimatePhaseShifts(frames, std::vector<double>(3), {}, o),
                   InvalidArgumentError,
                   "max_iterations");
}

}  // namespace
}  // namespace fringe
