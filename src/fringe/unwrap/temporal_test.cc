#include "fringe/unwrap/temporal.h"

#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

namespace fringe {
namespace {

constexpr double kPi = std::numbers::pi;
// Noise-free unwrapping must be exact up to float rounding: Φ reaches 2π·64 ≈ 402 rad, whose
// float spacing is 3e-5 rad; any wrong order would be off by >= 2π.
constexpr double kExactTolRad = 1e-3;

// Projector column seen by camera pixel (x, y): u = x + a sub-pixel offset per row, so that
// u spans [0, W_p) with W_p = cols (the coarsest 1-period phase spans [0, 2π)).
double Column(int x, int y, int rows) { return x + 0.9 * y / std::max(1, rows - 1); }

WrappedLevel MakeLevel(
    double periods, int cols, int rows, double noise_rad = 0.0, std::mt19937_64* rng = nullptr) {
  WrappedLevel level;
  level.periods = periods;
  level.phase.create(rows, cols);
  level.valid.create(rows, cols);
  level.valid = 1;
  std::normal_distribution<double> noise(0.0, noise_rad > 0 ? noise_rad : 1.0);
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      double phi = 2.0 * kPi * periods * Column(x, y, rows) / cols;
      if (noise_rad > 0) phi += noise(*rng);
      level.phase(y, x) = static_cast<float>(WrapAngle(phi));
    }
  }
  return level;
}

struct ErrorStats {
  double max = 0.0;
  double rms = 0.0;
  long wrong_orders = 0;  // |error| > π
  long valid = 0;
};

ErrorStats CompareToTruth(const UnwrappedPhase& out, int cols, int rows) {
  ErrorStats stats;
  double sum2 = 0.0;
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      if (!out.valid(y, x)) continue;
      const double truth = 2.0 * kPi * out.periods * Column(x, y, rows) / cols;
      const double e = std::fabs(out.phase(y, x) - truth);
      stats.max = std::max(stats.max, e);
      sum2 += e * e;
      stats.wrong_orders += e > kPi ? 1 : 0;
      ++stats.valid;
    }
  }
  stats.rms = stats.valid > 0 ? std::sqrt(sum2 / stats.valid) : 0.0;
  return stats;
}

// NaN exactly where invalid, in the phase and the order margin.
void ExpectNanExactlyWhereInvalid(const UnwrappedPhase& out) {
  long bad = 0;
  for (int y = 0; y < out.phase.rows; ++y) {
    for (int x = 0; x < out.phase.cols; ++x) {
      const bool valid = out.valid(y, x) != 0;
      bad += valid != std::isfinite(out.phase(y, x)) ? 1 : 0;
      bad += valid != std::isfinite(out.order_margin(y, x)) ? 1 : 0;
    }
  }
  EXPECT_EQ(bad, 0) << "pixels where NaN and the valid mask disagree";
}

struct ExactCase {
  std::vector<double> periods;  // in the order given to UnwrapHierarchical
};

class ExactUnwrapTest : public ::testing::TestWithParam<ExactCase> {};

TEST_P(ExactUnwrapTest, ClosedFormPhasesUnwrapExactly) {
  constexpr int kCols = 1280, kRows = 16;
  std::vector<WrappedLevel> levels;
  for (double p : GetParam().periods) levels.push_back(MakeLevel(p, kCols, kRows));
  const UnwrappedPhase out = UnwrapHierarchical(levels);
  const double finest = *std::max_element(GetParam().periods.begin(), GetParam().periods.end());
  EXPECT_EQ(out.periods, finest);
  ASSERT_EQ(out.phase.size(), cv::Size(kCols, kRows));
  EXPECT_EQ(cv::countNonZero(out.valid), kCols * kRows);
  const ErrorStats stats = CompareToTruth(out, kCols, kRows);
  std::cout << "  max error " << stats.max << " rad, RMS " << stats.rms << " rad\n";
  EXPECT_EQ(stats.wrong_orders, 0);
  EXPECT_LE(stats.max, kExactTolRad);
  double min_margin = 1.0;
  cv::minMaxLoc(out.order_margin, &min_margin);
  // Noise-free: every rounding argument is an integer up to float rounding.
  EXPECT_GE(min_margin, 0.49);
  ExpectNanExactlyWhereInvalid(out);
}

INSTANTIATE_TEST_SUITE_P(LevelSets,
                         ExactUnwrapTest,
                         ::testing::Values(ExactCase{{64, 1, 8}},     // powers of 8, shuffled
                                           ExactCase{{16, 1}},        // two levels, ratio 16
                                           ExactCase{{4, 20, 1}},     // ratio 5: not a power
                                           ExactCase{{40, 1, 6.5}},   // non-integer ratios
                                           ExactCase{{0.9, 72, 9}}),  // sub-period coarsest
                         [](const auto& info) { return "Case" + std::to_string(info.index); });

// DESIGN.md §4 temporal unwrapping law: Gaussian noise σ on both levels of a two-level set
// with ratio R gives a pixel-wise failure probability erfc(π/(sqrt(2)·σ·sqrt(R² + 1))). For
// this set the law is exact (the order fails iff |R·n0 - n1| > π), so the failure count is
// Binomial(N, P): it must lie within 5 binomial standard deviations of N·P (a false alarm has
// probability < 1e-6; the seed is fixed anyway).
TEST(UnwrapHierarchicalLaw, FailureRateFollowsTemporalUnwrappingLaw) {
  struct Point {
    double sigma_rad;
    double ratio;
  };
  const Point points[] = {{0.05, 20.0}, {0.15, 8.0}, {0.45, 4.0}};
  constexpr int kCols = 1024, kRows = 1024;
  std::mt19937_64 rng = testing::TestRng();
  for (const Point& pt : points) {
    WrappedLevel coarse, fine;
    coarse.periods = 1.0;
    fine.periods = pt.ratio;
    coarse.phase.create(kRows, kCols);
    fine.phase.create(kRows, kCols);
    cv::Mat_<double> truth(kRows, kCols);
    // Coarse phases within π ± 1 rad: the 0/2π cut is > 4.7σ away even at σ = 0.45.
    std::uniform_real_distribution<double> phase0(kPi - 1.0, kPi + 1.0);
    std::normal_distribution<double> noise(0.0, pt.sigma_rad);
    for (int y = 0; y < kRows; ++y) {
      for (int x = 0; x < kCols; ++x) {
        const double phi0 = phase0(rng);
        truth(y, x) = pt.ratio * phi0;
        coarse.phase(y, x) = static_cast<float>(WrapAngle(phi0 + noise(rng)));
        fine.phase(y, x) = static_cast<float>(WrapAngle(pt.ratio * phi0 + noise(rng)));
      }
    }
    const WrappedLevel levels[] = {coarse, fine};
    const UnwrappedPhase out = UnwrapHierarchical(levels);
    long failures = 0;
    for (int y = 0; y < kRows; ++y) {
      for (int x = 0; x < kCols; ++x) {
        failures += std::fabs(out.phase(y, x) - truth(y, x)) > kPi ? 1 : 0;
      }
    }
    const double n = static_cast<double>(kCols) * kRows;
    const double p =
        std::erfc(kPi / (std::sqrt(2.0) * pt.sigma_rad * std::sqrt(pt.ratio * pt.ratio + 1.0)));
    const double expected = n * p;
    const double binomial_sd = std::sqrt(n * p * (1.0 - p));
    std::cout << "  sigma " << pt.sigma_rad << " R " << pt.ratio << ": failure rate "
              << failures / n << ", law " << p << " (" << failures << " vs " << expected << " +- "
              << binomial_sd << ")\n";
    EXPECT_NEAR(static_cast<double>(failures), expected, 5.0 * binomial_sd)
        << "sigma " << pt.sigma_rad << " R " << pt.ratio;
    EXPECT_EQ(cv::countNonZero(out.valid), kCols * kRows);
  }
}

TEST(UnwrapHierarchical, InvalidPixelsOfAnyLevelAreNaN) {
  constexpr int kCols = 256, kRows = 8;
  std::vector<WrappedLevel> levels = {
      MakeLevel(1, kCols, kRows), MakeLevel(8, kCols, kRows), MakeLevel(64, kCols, kRows)};
  levels[0].valid(1, 10) = 0;                                        // masked in the coarsest
  levels[1].phase(2, 20) = std::numeric_limits<float>::quiet_NaN();  // NaN, mask says valid
  levels[2].valid(3, 30) = 0;                                        // masked in the finest
  levels[1].valid.release();  // empty mask: finite phases are valid
  const UnwrappedPhase out = UnwrapHierarchical(levels);
  EXPECT_EQ(out.valid(1, 10), 0);
  EXPECT_EQ(out.valid(2, 20), 0);
  EXPECT_EQ(out.valid(3, 30), 0);
  EXPECT_EQ(cv::countNonZero(out.valid), kCols * kRows - 3);
  EXPECT_TRUE(std::isnan(out.phase(1, 10)));
  EXPECT_TRUE(std::isnan(out.order_margin(2, 20)));
  ExpectNanExactlyWhereInvalid(out);
  EXPECT_EQ(CompareToTruth(out, kCols, kRows).wrong_orders, 0);
}

TEST(UnwrapHierarchical, OrderMarginMeasuresTheWorstRoundingAndCanInvalidate) {
  constexpr int kCols = 256, kRows = 4;
  std::vector<WrappedLevel> levels = {MakeLevel(1, kCols, kRows), MakeLevel(16, kCols, kRows)};
  // Move the fine phase of one pixel by 0.8π: the rounding argument moves by 0.4 cycles.
  levels[1].phase(2, 100) = static_cast<float>(WrapAngle(levels[1].phase(2, 100) - 0.8 * kPi));
  const UnwrappedPhase out = UnwrapHierarchical(levels);
  EXPECT_NEAR(out.order_margin(2, 100), 0.1, 1e-4);  // float rounding of a 16-cycle argument
  EXPECT_GE(out.order_margin(2, 101), 0.49);
  HierarchicalOptions options;
  options.min_order_margin = 0.2f;
  const UnwrappedPhase strict = UnwrapHierarchical(levels, options);
  EXPECT_EQ(strict.valid(2, 100), 0);
  EXPECT_TRUE(std::isnan(strict.phase(2, 100)));
  EXPECT_EQ(cv::countNonZero(strict.valid), kCols * kRows - 1);
}

// A 1-period coarsest level has no unused phase range: with the automatic cut (2π) a pixel of
// projector column 0 whose noisy coarse phase is just below 0 reads as the last column. A cut
// just below 2π, or a coarsest level of slightly less than one period, avoids it.
TEST(UnwrapHierarchical, CoarseCutDecidesNoisyPixelsAtTheProjectorEdge) {
  WrappedLevel coarse, fine;
  coarse.periods = 1.0;
  fine.periods = 16.0;
  coarse.phase = cv::Mat_<float>(1, 1, -0.02f);  // true Φ_0 = 0, noise -0.02 rad
  fine.phase = cv::Mat_<float>(1, 1, 0.01f);     // true Φ = 0, noise +0.01 rad
  const WrappedLevel levels[] = {coarse, fine};
  const UnwrappedPhase automatic = UnwrapHierarchical(levels);
  EXPECT_NEAR(automatic.phase(0, 0), 0.01 + 2.0 * kPi * 16, 1e-3);  // read as the last column
  HierarchicalOptions options;
  options.coarse_cut_rad = 2.0 * kPi - 0.05;
  const UnwrappedPhase cut = UnwrapHierarchical(levels, options);
  EXPECT_NEAR(cut.phase(0, 0), 0.01, 1e-5);

  WrappedLevel guarded = coarse;  // 0.95 periods: automatic cut at π·1.95
  guarded.periods = 0.95;
  WrappedLevel guarded_fine = fine;
  guarded_fine.periods = 0.95 * 16;
  const WrappedLevel guarded_levels[] = {guarded, guarded_fine};
  EXPECT_NEAR(UnwrapHierarchical(guarded_levels).phase(0, 0), 0.01, 1e-5);
}

TEST(UnwrapHierarchical, SingleSubPeriodLevelIsAbsolute) {
  const WrappedLevel levels[] = {MakeLevel(1, 64, 2)};
  const UnwrappedPhase out = UnwrapHierarchical(levels);
  const ErrorStats stats = CompareToTruth(out, 64, 2);
  EXPECT_LE(stats.max, kExactTolRad);
  EXPECT_EQ(stats.valid, 128);
  EXPECT_EQ(out.order_margin(1, 1), 0.5f);
}

TEST(UnwrapHierarchical, CallerOwnedBuffersAreReusedAndMatch) {
  constexpr int kCols = 320, kRows = 24;
  std::mt19937_64 rng = testing::TestRng();
  std::vector<WrappedLevel> levels = {MakeLevel(1, kCols, kRows, 0.1, &rng),
                                      MakeLevel(8, kCols, kRows, 0.1, &rng),
                                      MakeLevel(64, kCols, kRows, 0.1, &rng)};
  UnwrappedPhase out;
  UnwrapHierarchical(levels, {}, &out);
  const uchar* phase_data = out.phase.data;
  const uchar* margin_data = out.order_margin.data;
  UnwrapHierarchical(levels, {}, &out);
  EXPECT_EQ(out.phase.data, phase_data);
  EXPECT_EQ(out.order_margin.data, margin_data);
  const UnwrappedPhase fresh = UnwrapHierarchical(levels);
  EXPECT_EQ(cv::norm(fresh.valid, out.valid, cv::NORM_INF), 0.0);
  cv::Mat diff = (fresh.phase != out.phase) & (fresh.valid != 0);
  EXPECT_EQ(cv::countNonZero(diff), 0);
}

// The row interface is the same chain: identical values, levels given in any order.
TEST(HierarchicalUnwrapper, RowsEqualUnwrapHierarchical) {
  constexpr int kCols = 320, kRows = 24;
  std::mt19937_64 rng = testing::TestRng();
  std::vector<WrappedLevel> levels = {MakeLevel(64, kCols, kRows, 0.1, &rng),
                                      MakeLevel(1, kCols, kRows, 0.1, &rng),
                                      MakeLevel(8, kCols, kRows, 0.1, &rng)};
  const UnwrappedPhase whole = UnwrapHierarchical(levels);
  const std::vector<double> periods = {64, 1, 8};
  const HierarchicalUnwrapper unwrapper(periods);
  EXPECT_EQ(unwrapper.finest_periods(), 64);
  std::vector<float> phase(kCols), margin(kCols);
  std::vector<uint8_t> valid(kCols);
  for (int y = 0; y < kRows; ++y) {
    const float* phases[] = {levels[0].phase[y], levels[1].phase[y], levels[2].phase[y]};
    const uint8_t* valids[] = {levels[0].valid[y], nullptr, levels[2].valid[y]};
    unwrapper.UnwrapRow(phases, valids, kCols, phase.data(), margin.data(), valid.data());
    for (int x = 0; x < kCols; ++x) {
      ASSERT_EQ(valid[x], whole.valid(y, x));
      if (valid[x]) {
        ASSERT_EQ(phase[x], whole.phase(y, x));
      }
    }
  }
  EXPECT_THROW_MSG(HierarchicalUnwrapper(std::vector<double>{8, 64}),
                   InvalidArgumentError,
                   "must have periods <= 1");
  EXPECT_THROW_MSG(HierarchicalUnwrapper(std::vector<double>{1, -2}),
                   InvalidArgumentError,
                   "level 1: periods must be finite and > 0");
}

TEST(UnwrapHierarchical, BadInputsThrow) {
  const WrappedLevel a = MakeLevel(1, 32, 4), b = MakeLevel(8, 32, 4);
  EXPECT_THROW_MSG(
      UnwrapHierarchical(std::span<const WrappedLevel>()), InvalidArgumentError, "no levels given");
  {
    const WrappedLevel levels[] = {a, MakeLevel(8, 31, 4)};
    EXPECT_THROW_MSG(UnwrapHierarchical(levels),
                     InvalidArgumentError,
                     "level 1: phase map is 31x4, level 0 is 32x4");
  }
  {
    WrappedLevel bad_mask = b;
    bad_mask.valid = cv::Mat_<uint8_t>(3, 32, uint8_t{1});
    const WrappedLevel levels[] = {a, bad_mask};
    EXPECT_THROW_MSG(UnwrapHierarchical(levels), InvalidArgumentError, "level 1: valid mask is");
  }
  {
    WrappedLevel empty = b;
    empty.phase.release();
    const WrappedLevel levels[] = {a, empty};
    EXPECT_THROW_MSG(UnwrapHierarchical(levels), InvalidArgumentError, "level 1: empty phase");
  }
  {
    const WrappedLevel levels[] = {MakeLevel(8, 32, 4), MakeLevel(64, 32, 4)};
    EXPECT_THROW_MSG(UnwrapHierarchical(levels),
                     InvalidArgumentError,
                     "level 0 (periods 8) is the coarsest level; it must have periods <= 1");
  }
  {
    WrappedLevel negative = b;
    negative.periods = -8;
    const WrappedLevel levels[] = {a, negative};
    EXPECT_THROW_MSG(UnwrapHierarchical(levels),
                     InvalidArgumentError,
                     "level 1: periods must be finite and > 0, got -8");
  }
  {
    WrappedLevel not_finite = b;
    not_finite.periods = std::numeric_limits<double>::infinity();
    const WrappedLevel levels[] = {a, not_finite};
    EXPECT_THROW_MSG(
        UnwrapHierarchical(levels), InvalidArgumentError, "level 1: periods must be finite");
  }
  {
    const WrappedLevel levels[] = {a, b, b};
    EXPECT_THROW_MSG(
        UnwrapHierarchical(levels), InvalidArgumentError, "levels 1 and 2 both have periods 8");
  }
  {
    const WrappedLevel levels[] = {a, b};
    HierarchicalOptions options;
    options.min_order_margin = 0.5f;
    EXPECT_THROW_MSG(UnwrapHierarchical(levels, options),
                     InvalidArgumentError,
                     "min_order_margin must be in [0, 0.5)");
    options = {};
    options.coarse_cut_rad = std::numeric_limits<double>::infinity();
    EXPECT_THROW_MSG(UnwrapHierarchical(levels, options),
                     InvalidArgumentError,
                     "coarse_cut_rad must be NaN (automatic) or finite");
    EXPECT_THROW_MSG(UnwrapHierarchical(levels, {}, nullptr), InvalidArgumentError, "output");
  }
}

TEST(HierarchicalOptions, DefaultsAreValid) {
  std::string why;
  EXPECT_TRUE(HierarchicalOptions{}.IsValid(&why)) << why;
  HierarchicalOptions bad;
  bad.min_order_margin = -0.1f;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_NE(why.find("min_order_margin"), std::string::npos);
  EXPECT_FALSE(bad.IsValid(nullptr));
}

}  // namespace
}  // namespace fringe
