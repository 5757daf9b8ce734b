// Quality maps: closed-form values, ordering on noisy vs clean phase, agreement with the
// reliability that the unwrap module computes, bad input.
#include "fringe/phase/quality_map.h"

#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/unwrap/spatial.h"

#include <cmath>
#include <numbers>
#include <random>

namespace fringe {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(QualityMapTest, ModulationAndModulationOverNoiseAreClosedForm) {
  QualityInputs in;
  in.modulation = cv::Mat_<float>(2, 3, 40.0f);
  in.offset = cv::Mat_<float>(2, 3, 100.0f);
  in.modulation.at<float>(0, 1) = NAN;
  in.valid = cv::Mat_<uint8_t>(2, 3, uint8_t{1});
  in.valid.at<uint8_t>(1, 2) = 0;
  const cv::Mat_<float> b = ComputeQualityMap(in);
  EXPECT_EQ(b(0, 0), 40.0f);
  EXPECT_EQ(b(0, 1), 0.0f);  // non-finite B
  EXPECT_EQ(b(1, 2), 0.0f);  // invalid
  QualityMapOptions options;
  options.kind = QualityMapKind::kModulationOverNoise;
  options.read_noise = 3.0;
  options.shot_gain = 0.16;  // σ_I² = 9 + 16 = 25
  const cv::Mat_<float> snr = ComputeQualityMap(in, options);
  EXPECT_FLOAT_EQ(snr(1, 0), 40.0f / 5.0f);
  EXPECT_EQ(snr(1, 2), 0.0f);
}

TEST(QualityMapTest, PhaseDerivativeVarianceIsOneOnARampAndLowerWhereNoisy) {
  const int rows = 40, cols = 60;
  cv::Mat_<float> phase(rows, cols);
  std::mt19937_64 rng = testing::TestRng();
  std::normal_distribution<double> noise(0.0, 0.5);
  for (int y = 0; y < rows; ++y)
    for (int x = 0; x < cols; ++x)
      phase(y, x) = static_cast<float>(WrapAngle(1.1 * x - 0.4 * y + (x >= 30 ? noise(rng) : 0)));
  QualityInputs in;
  in.phase = phase;
  QualityMapOptions options;
  options.kind = QualityMapKind::kPhaseDerivativeVariance;
  const cv::Mat_<float> q = ComputeQualityMap(in, options);
  // Constant wrapped differences have zero variance: quality 1 up to float rounding.
  EXPECT_NEAR(q(20, 10), 1.0f, 1e-5);
  double clean = 0, noisy = 0;
  for (int y = 2; y < rows - 2; ++y) {
    for (int x = 2; x < 26; ++x) clean += q(y, x);
    for (int x = 34; x < 58; ++x) noisy += q(y, x);
  }
  EXPECT_LT(noisy, 0.8 * clean);
}

TEST(QualityMapTest, SecondDifferenceAgreesWithTheUnwrapModule) {
  const int rows = 30, cols = 50;
  cv::Mat_<float> phase(rows, cols);
  cv::Mat_<uint8_t> valid(rows, cols, uint8_t{1});
  std::mt19937_64 rng = testing::TestRng();
  std::normal_distribution<double> noise(0.0, 0.3);
  for (int y = 0; y < rows; ++y)
    for (int x = 0; x < cols; ++x)
      phase(y, x) = static_cast<float>(WrapAngle(0.02 * x * x + 0.5 * y + noise(rng)));
  valid(cv::Rect(10, 10, 5, 5)).setTo(0);
  QualityInputs in;
  in.phase = phase;
  in.valid = valid;
  QualityMapOptions options;
  options.kind = QualityMapKind::kSecondDifference;
  const cv::Mat_<float> q = ComputeQualityMap(in, options);
  const cv::Mat_<float> r = SecondDifferenceReliability(phase, valid);
  double max_rel = 0.0;
  for (int i = 0; i < rows * cols; ++i) {
    max_rel = std::max(max_rel, std::abs(q(i) - r(i)) / std::max(1e-6, double{r(i)}));
  }
  EXPECT_LT(max_rel, 1e-5);  // same formula, float rounding only
  EXPECT_EQ(q(12, 12), 0.0f);
}

TEST(QualityMapTest, NamesRoundTrip) {
  for (QualityMapKind k : AllQualityMapKinds()) EXPECT_EQ(ParseQualityMapKind(ToString(k)), k);
  EXPECT_THROW_MSG(ParseQualityMapKind("best"),
                   InvalidArgumentError,
                   "unknown quality map \"best\" (expected one of modulation, snr, pdv, "
                   "second-difference)");
}

TEST(QualityMapTest, BadInputThrowsNamingTheInput) {
  QualityInputs in;
  EXPECT_THROW_MSG(ComputeQualityMap(in),
                   InvalidArgumentError,
                   "ComputeQualityMap: modulation is needed and empty");
  in.modulation = cv::Mat(4, 4, CV_64F);
  EXPECT_THROW_MSG(ComputeQualityMap(in), InvalidArgumentError, "modulation must be CV_32FC1");
  in.modulation = cv::Mat_<float>(4, 4, 1.0f);
  in.offset = cv::Mat_<float>(3, 4, 1.0f);
  QualityMapOptions options;
  options.kind = QualityMapKind::kModulationOverNoise;
  options.shot_gain = 1.0;
  EXPECT_THROW_MSG(ComputeQualityMap(in, options),
                   InvalidArgumentError,
                   "ComputeQualityMap: offset is 4x3, expected 4x4");
  in.valid = cv::Mat_<uint8_t>(2, 2);
  EXPECT_THROW_MSG(
      ComputeQualityMap(in), InvalidArgumentError, "valid must be CV_8UC1 of size 4x4");
  options = {};
  options.window = 4;
  EXPECT_THROW_MSG(ComputeQualityMap(in, options),
                   InvalidArgumentError,
                   "window = 4, expected an odd value >= 3");
  options = {};
  options.read_noise = 0.0;
  EXPECT_THROW_MSG(ComputeQualityMap(in, options), InvalidArgumentError, "not both 0");
  options = {};
  options.kind = QualityMapKind::kPhaseDerivativeVariance;
  EXPECT_THROW_MSG(ComputeQualityMap(in, options), InvalidArgumentError, "phase is needed");
}

}  // namespace
}  // namespace fringe
