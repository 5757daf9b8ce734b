#include "fringe/unwrap/order_growth.h"

#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <cmath>
#include <numbers>
#include <random>

namespace fringe {
namespace {

// True absolute phase of a tilted, curved surface: 0.6 rad/px along x like dense fringes.
double Truth(int y, int x, double step_at = 1e9, double step = 0.0) {
  return 0.6 * x + 0.15 * y + 3e-4 * (x - 50) * (x - 50) + (x > step_at ? step : 0.0);
}

struct Maps {
  cv::Mat_<float> wrapped, absolute;
  cv::Mat_<uint8_t> wrapped_valid, valid;
};

// Absolute phase known except in a band of columns [band0, band1), as after the confidence
// test; the wrapped phase (noise sigma) is known everywhere.
Maps MakeMaps(
    double sigma, int band0, int band1, double step_at, double step, std::mt19937_64* rng) {
  std::normal_distribution<double> noise(0.0, sigma);
  Maps m;
  m.wrapped.create(80, 100);
  m.absolute.create(80, 100);
  m.wrapped_valid.create(80, 100);
  m.valid.create(80, 100);
  for (int y = 0; y < 80; ++y) {
    for (int x = 0; x < 100; ++x) {
      const double phi = Truth(y, x, step_at, step) + noise(*rng);
      m.wrapped(y, x) = static_cast<float>(WrapAngle(phi));
      m.wrapped_valid(y, x) = 1;
      const bool known = x < band0 || x >= band1;
      m.valid(y, x) = known;
      m.absolute(y, x) = known ? static_cast<float>(phi) : NAN;
    }
  }
  return m;
}

TEST(OrderGrowthTest, FillsALowConfidenceBandExactly) {
  auto rng = testing::TestRng();
  // σ_φ = 0.1: prediction noise sqrt(6)·0.1 = 0.25 rad, well inside π and the 1 rad check.
  Maps m = MakeMaps(0.1, 40, 46, 1e9, 0.0, &rng);
  const long added = GrowFringeOrders(m.wrapped, m.wrapped_valid, &m.absolute, &m.valid);
  EXPECT_EQ(added, 80 * 6);
  long wrong = 0;
  for (int y = 0; y < 80; ++y)
    for (int x = 40; x < 46; ++x)
      wrong += std::abs(m.absolute(y, x) - Truth(y, x)) > std::numbers::pi ? 1 : 0;
  EXPECT_EQ(wrong, 0);
}

TEST(OrderGrowthTest, NeverInventsOrdersAcrossAStep) {
  auto rng = testing::TestRng();
  // Steps at least 1.3 rad away from multiples of 2π (closer ones are indistinguishable
  // from a smooth surface, see the header).
  for (const double step : {2.3, 4.5, 9.0, -11.0}) {
    // The band straddles a height step at x = 43: every grown pixel must be right.
    Maps m = MakeMaps(0.05, 40, 46, 43.0, step, &rng);
    GrowFringeOrders(m.wrapped, m.wrapped_valid, &m.absolute, &m.valid);
    for (int y = 0; y < 80; ++y)
      for (int x = 40; x < 46; ++x)
        if (m.valid(y, x)) {
          EXPECT_LT(std::abs(m.absolute(y, x) - Truth(y, x, 43.0, step)), std::numbers::pi)
              << "step " << step << " at " << x << "," << y;
        }
  }
}

TEST(OrderGrowthTest, RespectsLayersAndWrappedValidity) {
  auto rng = testing::TestRng();
  Maps m = MakeMaps(0.05, 30, 60, 1e9, 0.0, &rng);
  for (int y = 0; y < 80; ++y) m.wrapped_valid(y, 45) = 0;  // no phase: never grown
  OrderGrowthOptions options;
  options.max_layers = 3;
  GrowFringeOrders(m.wrapped, m.wrapped_valid, &m.absolute, &m.valid, options);
  for (int y = 0; y < 80; ++y) {
    EXPECT_EQ(m.valid(y, 45), 0);
    EXPECT_EQ(m.valid(y, 32), 1);  // within three rings of the left edge
    EXPECT_EQ(m.valid(y, 34), 0);  // beyond them
  }
}

TEST(OrderGrowthTest, TemporalEstimatesMustAgree) {
  auto rng = testing::TestRng();
  Maps m = MakeMaps(0.05, 40, 46, 1e9, 0.0, &rng);
  // Temporal estimates: right in even rows, one order off in odd rows, none in row 0.
  cv::Mat_<float> temporal(m.wrapped.size(), NAN);
  for (int y = 1; y < 80; ++y)
    for (int x = 40; x < 46; ++x)
      temporal(y, x) = static_cast<float>(Truth(y, x) + (y % 2 ? kTwoPi : 0.3));
  GrowFringeOrders(m.wrapped, m.wrapped_valid, &m.absolute, &m.valid, {}, &temporal);
  for (int x = 40; x < 46; ++x) {
    EXPECT_EQ(m.valid(0, x), 0);  // no estimate: stays out
    for (int y = 1; y < 80; y += 2) EXPECT_EQ(m.valid(y, x), 0) << x << "," << y;
  }
  // Even rows agree: the band's edge columns (two diagonal chains reach them) are grown.
  for (int y = 2; y < 78; y += 2) {
    EXPECT_EQ(m.valid(y, 40), 1) << y;
    EXPECT_EQ(m.valid(y, 45), 1) << y;
  }
}

// A band at the validity threshold: finest phase noise σ_φ = 0.25 rad (4-step, B ≈ 3 σ_I)
// and temporal estimates whose own decision noise is s = 2 rad (they are in the band because
// the confidence test rejected them), so about 12 % of them name a wrong order
// (erfc(π/(√2·s)) = 0.12). A grown order is wrong only if every direction's prediction and
// the temporal estimate fail together: a wrong k needs |d| > 2π - 1 rad in each direction,
// 8.6 σ of d (σ_d = sqrt(6)·σ_φ = 0.61 rad), so none may be wrong.
TEST(OrderGrowthTest, LowModulationBandWithNoisyTemporalEstimates) {
  auto rng = testing::TestRng();
  Maps m = MakeMaps(0.25, 40, 46, 1e9, 0.0, &rng);
  std::normal_distribution<double> temporal_noise(0.0, 2.0);
  std::vector<int> candidates;
  std::vector<float> estimates;
  long wrong_estimates = 0;
  for (int y = 0; y < 80; ++y) {
    for (int x = 40; x < 46; ++x) {
      // A temporal estimate is the wrapped phase plus the order its noisy decision picked.
      const double order =
          std::round((Truth(y, x) + temporal_noise(rng) - m.wrapped(y, x)) / kTwoPi);
      const double estimate = m.wrapped(y, x) + kTwoPi * order;
      wrong_estimates += std::abs(estimate - Truth(y, x)) > std::numbers::pi ? 1 : 0;
      candidates.push_back(y * 100 + x);
      estimates.push_back(static_cast<float>(estimate));
    }
  }
  const long added = GrowFringeOrders(m.wrapped, &candidates, &estimates, &m.absolute, &m.valid);
  long wrong = 0;
  for (int y = 0; y < 80; ++y)
    for (int x = 40; x < 46; ++x)
      if (m.valid(y, x)) wrong += std::abs(m.absolute(y, x) - Truth(y, x)) > std::numbers::pi;
  EXPECT_GT(wrong_estimates, 0);  // the check is exercised
  EXPECT_EQ(wrong, 0);
  // Each pixel passes the temporal check with P = 0.88 and each direction's 1-rad check with
  // P = 0.90: at least half of the band (480 pixels) must be grown.
  EXPECT_GE(added, 240);
}

// The list interface decides exactly as the mask interface, and hands back the candidates
// it did not add.
TEST(OrderGrowthTest, CandidateListEqualsMask) {
  auto rng = testing::TestRng();
  Maps m = MakeMaps(0.05, 40, 46, 1e9, 0.0, &rng);
  Maps l = m;
  l.absolute = m.absolute.clone();
  l.valid = m.valid.clone();
  cv::Mat_<float> temporal(m.wrapped.size(), NAN);
  std::vector<int> candidates;
  std::vector<float> estimates;
  for (int y = 0; y < 80; ++y) {
    for (int x = 40; x < 46; ++x) {
      temporal(y, x) = static_cast<float>(Truth(y, x) + (y % 2 ? kTwoPi : 0.3));
      candidates.push_back(y * 100 + x);
      estimates.push_back(temporal(y, x));
    }
  }
  const long by_mask =
      GrowFringeOrders(m.wrapped, m.wrapped_valid, &m.absolute, &m.valid, {}, &temporal);
  const long by_list = GrowFringeOrders(l.wrapped, &candidates, &estimates, &l.absolute, &l.valid);
  EXPECT_GT(by_mask, 0);
  EXPECT_EQ(by_list, by_mask);
  EXPECT_EQ(static_cast<long>(candidates.size()), 80 * 6 - by_list);
  EXPECT_EQ(estimates.size(), candidates.size());
  EXPECT_EQ(cv::countNonZero(m.valid != l.valid), 0);
  std::vector<int> outside = {80 * 100};
  EXPECT_THROW_MSG(GrowFringeOrders(l.wrapped, &outside, nullptr, &l.absolute, &l.valid),
                   InvalidArgumentError,
                   "candidate index 8000 outside the 100x80 map");
}

TEST(OrderGrowthTest, BadInputs) {
  cv::Mat_<float> w(4, 4, 0.0f), a(4, 5, 0.0f);
  cv::Mat_<uint8_t> wv(4, 4, uint8_t{1}), v(4, 5, uint8_t{1});
  EXPECT_THROW_MSG(GrowFringeOrders(w, wv, &a, &v), InvalidArgumentError, "map sizes differ");
  EXPECT_THROW_MSG(GrowFringeOrders(w, wv, nullptr, &v), InvalidArgumentError, "null map");
  cv::Mat_<float> a4(4, 4, 0.0f);
  cv::Mat_<uint8_t> v4(4, 4, uint8_t{1});
  OrderGrowthOptions options;
  options.min_predictions = 0;
  EXPECT_THROW_MSG(GrowFringeOrders(w, wv, &a4, &v4, options),
                   InvalidArgumentError,
                   "min_predictions must be in [1, 8]");
}

}  // namespace
}  // namespace fringe
