#include "fringe/unwrap/order_outliers.h"

#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

namespace fringe {
namespace {

// A smooth absolute phase: a tilted, gently curved surface (0.6 rad/pixel along x, like
// dense fringes), with phase noise sigma.
cv::Mat_<float> SmoothPhase(int rows, int cols, double sigma, std::mt19937_64* rng) {
  std::normal_distribution<float> noise(0.0f, static_cast<float>(sigma));
  cv::Mat_<float> phase(rows, cols);
  for (int y = 0; y < rows; ++y)
    for (int x = 0; x < cols; ++x)
      phase(y, x) = 0.6f * x + 0.1f * y + 2e-4f * (x - 60) * (x - 60) + noise(*rng);
  return phase;
}

TEST(OrderOutliersTest, SmoothNoisySurfaceKeepsEveryPixel) {
  auto rng = testing::TestRng();
  // σ_Φ = 0.1 rad: the extrapolation error has σ = sqrt(6)·0.1 = 0.245, so 1.5 rad is 6σ;
  // a pixel loses all 8 directions with probability ~(2e-9)^8: none of 16384 may be lost.
  cv::Mat_<float> phase = SmoothPhase(128, 128, 0.1, &rng);
  cv::Mat_<uint8_t> valid(phase.size(), uint8_t{1});
  const cv::Mat_<float> before = phase.clone();
  EXPECT_EQ(RemoveOrderOutliers(&phase, &valid), 0);
  EXPECT_EQ(cv::countNonZero(valid), 128 * 128);
  EXPECT_EQ(cv::norm(phase, before, cv::NORM_INF), 0.0);
}

TEST(OrderOutliersTest, ErrorsAtTheEdgeOfTheValidRegionAreRemoved) {
  auto rng = testing::TestRng();
  cv::Mat_<float> phase = SmoothPhase(64, 64, 0.05, &rng);
  cv::Mat_<uint8_t> valid(phase.size(), uint8_t{1});
  // Invalid right half: pixels at x = 31 have only one-sided neighbours.
  for (int y = 0; y < 64; ++y)
    for (int x = 32; x < 64; ++x) valid(y, x) = 0, phase(y, x) = NAN;
  // Order errors: single pixels at the edge, a 2-pixel cluster, one deep inside.
  const std::vector<cv::Point> errors = {{31, 10}, {31, 40}, {30, 40}, {15, 20}, {0, 0}};
  for (const cv::Point& p : errors) phase(p) += kTwoPiF * (p.y % 2 ? 1 : -2);
  const long removed = RemoveOrderOutliers(&phase, &valid);
  EXPECT_EQ(removed, static_cast<long>(errors.size()));
  for (const cv::Point& p : errors) {
    EXPECT_EQ(valid(p), 0) << p;
    EXPECT_TRUE(std::isnan(phase(p))) << p;
  }
}

TEST(OrderOutliersTest, GenuineStepsSurvive) {
  auto rng = testing::TestRng();
  for (const float step : {2.3f, 5.0f, kTwoPiF, -9.0f}) {
    cv::Mat_<float> phase = SmoothPhase(64, 64, 0.05, &rng);
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 64; ++x)
        if (x > 20 + y / 3) phase(y, x) += step;  // a slanted step edge
    // A raised square (convex corners).
    for (int y = 40; y < 50; ++y)
      for (int x = 5; x < 15; ++x) phase(y, x) += step;
    cv::Mat_<uint8_t> valid(phase.size(), uint8_t{1});
    EXPECT_EQ(RemoveOrderOutliers(&phase, &valid), 0) << "step " << step;
  }
}

TEST(OrderOutliersTest, IslandsTooSmallToCheckAreDropped) {
  cv::Mat_<float> phase(20, 20, NAN);
  cv::Mat_<uint8_t> valid(phase.size(), uint8_t{0});
  phase(5, 5) = 1.0f, valid(5, 5) = 1;                                            // alone
  phase(10, 10) = 1.0f, phase(10, 11) = 1.6f, valid(10, 10) = valid(10, 11) = 1;  // a pair
  for (int x = 2; x < 6; ++x) phase(15, x) = 0.5f * x, valid(15, x) = 1;          // a 4-pixel line
  EXPECT_EQ(RemoveOrderOutliers(&phase, &valid), 3);
  EXPECT_EQ(cv::countNonZero(valid), 4);
  cv::Mat_<float> kept(20, 20, NAN);
  cv::Mat_<uint8_t> kept_valid(kept.size(), uint8_t{0});
  kept(5, 5) = 1.0f, kept_valid(5, 5) = 1;
  OrderOutlierOptions options;
  options.drop_unverifiable = false;
  EXPECT_EQ(RemoveOrderOutliers(&kept, &kept_valid, options), 0);
}

// The list interface decides exactly as the mask interface on a map that is NaN where
// invalid (errors, an unverifiable island, holes).
TEST(OrderOutliersTest, ListEqualsMask) {
  auto rng = testing::TestRng();
  cv::Mat_<float> phase = SmoothPhase(64, 80, 0.05, &rng);
  cv::Mat_<uint8_t> valid(phase.size(), uint8_t{1});
  for (int y = 10; y < 22; y += 3) phase(y, 0) += kTwoPiF;  // isolated order errors, edge
  for (int y = 30; y < 50; ++y)
    for (int x = 30; x < 50; ++x) valid(y, x) = 0;  // a hole with a 1-pixel island inside
  valid(40, 40) = 1;
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 80; ++x)
      if (!valid(y, x)) phase(y, x) = NAN;
  cv::Mat_<uint8_t> mask;
  long mask_contradicted = 0, list_contradicted = 0;
  const long by_mask = FindOrderOutliers(&phase, valid, &mask, {}, &mask_contradicted);
  std::vector<int> list;
  const long by_list = ListOrderOutliers(phase, valid, &list, {}, &list_contradicted);
  EXPECT_GE(by_mask, 5);  // the 4 edge errors and the island
  EXPECT_EQ(by_list, by_mask);
  EXPECT_EQ(list_contradicted, mask_contradicted);
  ASSERT_EQ(static_cast<long>(list.size()), by_list);
  for (int index : list) EXPECT_EQ(mask(index / 80, index % 80), 1);
  EXPECT_TRUE(std::is_sorted(list.begin(), list.end()));
  InvalidatePixels(list, &phase, &valid);
  EXPECT_EQ(valid(40, 40), 0);
  EXPECT_TRUE(std::isnan(phase(13, 0)));
  EXPECT_THROW_MSG(InvalidatePixels(std::vector<int>{64 * 80}, &phase, &valid),
                   InvalidArgumentError,
                   "index 5120 outside the map");
}

TEST(OrderOutliersTest, BadInputs) {
  cv::Mat_<float> phase(4, 4, 0.0f);
  cv::Mat_<uint8_t> valid(4, 5, uint8_t{1});
  EXPECT_THROW_MSG(
      RemoveOrderOutliers(&phase, &valid), InvalidArgumentError, "phase 4x4 but valid 5x4");
  EXPECT_THROW_MSG(RemoveOrderOutliers(nullptr, &valid), InvalidArgumentError, "null map");
  cv::Mat_<uint8_t> ok(4, 4, uint8_t{1});
  OrderOutlierOptions options;
  options.tolerance_rad = 4.0f;
  EXPECT_THROW_MSG(RemoveOrderOutliers(&phase, &ok, options),
                   InvalidArgumentError,
                   "tolerance_rad must be in (0, π)");
}

}  // namespace
}  // namespace fringe
