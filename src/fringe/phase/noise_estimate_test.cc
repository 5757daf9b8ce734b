#include "fringe/phase/noise_estimate.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <cmath>
#include <numbers>
#include <random>

namespace fringe {
namespace {

// Closed-form fringes I_k = A + B cos(phi + s_k) + noise over a tilted phase ramp, float.
std::vector<cv::Mat> Fringes(
    int steps, double b, double sigma, std::mt19937_64* rng, std::vector<double>* shifts) {
  std::normal_distribution<double> noise(0.0, sigma);
  shifts->clear();
  std::vector<cv::Mat> frames;
  for (int k = 0; k < steps; ++k) {
    const double s = 2.0 * std::numbers::pi * k / steps;
    shifts->push_back(s);
    cv::Mat_<float> f(256, 256);
    for (int y = 0; y < f.rows; ++y)
      for (int x = 0; x < f.cols; ++x)
        f(y, x) = static_cast<float>(100.0 + b * std::cos(0.3 * x + 0.05 * y + s) + noise(*rng));
    frames.push_back(f);
  }
  return frames;
}

TEST(NoiseEstimateTest, FitResidualsRecoverSigma) {
  auto rng = testing::TestRng();
  for (const int steps : {4, 8, 12}) {
    std::vector<double> shifts;
    const auto frames = Fringes(steps, 50.0, 2.0, &rng, &shifts);
    const WrappedPhase phase = ComputeWrappedPhase(frames, shifts);
    const FitResiduals r = MeasureFitResiduals(frames, shifts, phase, 10.0, 0.0, 4);
    // 4096 pixels x (N - 3) >= 1 degrees of freedom: the relative standard error of the
    // estimate is <= 1/sqrt(2·4096) = 1.1 %; 5 % is > 4 standard errors.
    EXPECT_NEAR(r.sigma_intensity, 2.0, 0.1) << steps << " steps";
    EXPECT_EQ(r.pixels, 64 * 64);
    // Noise alone: RMS residual / B ≈ σ·sqrt((N-3)/N)/B, far below the frame-order limit.
    EXPECT_LT(r.median_residual_over_modulation, 0.1);
  }
}

TEST(NoiseEstimateTest, SwappedFramesGiveLargeResiduals) {
  auto rng = testing::TestRng();
  std::vector<double> shifts;
  auto frames = Fringes(4, 50.0, 1.0, &rng, &shifts);
  std::swap(frames[1], frames[2]);
  const WrappedPhase phase = ComputeWrappedPhase(frames, shifts);
  const FitResiduals r = MeasureFitResiduals(frames, shifts, phase, 5.0, 0.0);
  EXPECT_GT(r.median_residual_over_modulation, 0.25);
}

TEST(NoiseEstimateTest, ThreeStepsHaveNoResidualButRoughnessWorks) {
  auto rng = testing::TestRng();
  std::vector<double> shifts;
  const auto frames = Fringes(3, 50.0, 2.0, &rng, &shifts);
  const WrappedPhase phase = ComputeWrappedPhase(frames, shifts);
  EXPECT_TRUE(std::isnan(MeasureFitResiduals(frames, shifts, phase, 5.0, 0.0).sigma_intensity));
  // The plane's phase has no curvature: the second difference is noise only. The median of
  // ~32K samples has a relative standard error of ~1 %; allow 6 %.
  EXPECT_NEAR(EstimateNoiseFromPhaseRoughness(phase, 3), 2.0, 0.12);
}

TEST(NoiseEstimateTest, SaturatedPixelsAreSkippedAndBadInputsThrow) {
  auto rng = testing::TestRng();
  std::vector<double> shifts;
  const auto frames = Fringes(4, 50.0, 1.0, &rng, &shifts);
  const WrappedPhase phase = ComputeWrappedPhase(frames, shifts);
  // A ceiling below the brightest samples removes those pixels from the estimate.
  const FitResiduals all = MeasureFitResiduals(frames, shifts, phase, 5.0, 0.0);
  const FitResiduals clipped = MeasureFitResiduals(frames, shifts, phase, 5.0, 140.0);
  EXPECT_LT(clipped.pixels, all.pixels);
  std::vector<double> fewer(shifts.begin(), shifts.end() - 1);
  EXPECT_THROW_MSG(MeasureFitResiduals(frames, fewer, phase, 5.0, 0.0),
                   InvalidArgumentError,
                   "frames and shifts");
  EXPECT_THROW_MSG(EstimateNoiseFromPhaseRoughness(phase, 2), InvalidArgumentError, "steps");
}

}  // namespace
}  // namespace fringe
