#include "fringe/unwrap/order_consistency.h"

#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/unwrap/temporal.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>
#include <random>
#include <vector>

namespace fringe {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

using Surface = std::function<double(int x, int y)>;

// Φ = surface + Gaussian noise, all valid.
cv::Mat_<float> Sample(
    const Surface& surface, int cols, int rows, double noise_rad, std::mt19937_64* rng) {
  cv::Mat_<float> phase(rows, cols);
  std::normal_distribution<double> noise(0.0, noise_rad > 0 ? noise_rad : 1.0);
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      phase(y, x) = static_cast<float>(surface(x, y) + (noise_rad > 0 ? noise(*rng) : 0.0));
    }
  }
  return phase;
}

long CountDifferent(const cv::Mat_<float>& a, const cv::Mat_<float>& b) {
  long n = 0;
  for (int y = 0; y < a.rows; ++y) {
    for (int x = 0; x < a.cols; ++x) {
      const float u = a(y, x), v = b(y, x);
      n += (u == v || (std::isnan(u) && std::isnan(v))) ? 0 : 1;
    }
  }
  return n;
}

void ExpectNanExactlyWhereInvalid(const cv::Mat_<float>& phase, const cv::Mat_<uint8_t>& valid) {
  long bad = 0;
  for (int y = 0; y < phase.rows; ++y) {
    for (int x = 0; x < phase.cols; ++x) {
      bad += (valid(y, x) != 0) != std::isfinite(phase(y, x)) ? 1 : 0;
    }
  }
  EXPECT_EQ(bad, 0);
}

// The documented rule, written as plainly as possible: every pass examines every pixel
// against the map as it was at the start of the pass.
OrderConsistencySummary ReferenceRepair(cv::Mat_<float>* phase,
                                        cv::Mat_<uint8_t>* valid,
                                        const OrderConsistencyOptions& o) {
  const float two_pi = static_cast<float>(2.0 * kPi);
  const float four_pi = static_cast<float>(4.0 * kPi);
  const float inv_two_pi = static_cast<float>(0.5 / kPi);
  OrderConsistencySummary summary;
  for (int y = 0; y < phase->rows; ++y) {
    for (int x = 0; x < phase->cols; ++x) {
      if ((*valid)(y, x) && !std::isfinite((*phase)(y, x))) ++summary.pixels_invalidated;
      if (!(*valid)(y, x) || !std::isfinite((*phase)(y, x))) {
        (*valid)(y, x) = 0;
        (*phase)(y, x) = kNaN;
      }
    }
  }
  const int r = o.window_radius;
  // Returns the (usable pairs, pairs supporting 0, best k != 0, its support).
  auto examine = [&](const cv::Mat_<float>& map,
                     int x,
                     int y,
                     int* total,
                     int* zero,
                     int* best,
                     int* best_support) {
    *total = *zero = *best = *best_support = 0;
    std::vector<int> supported;
    const float p = map(y, x);
    for (int dy = 0; dy <= r; ++dy) {
      for (int dx = -r; dx <= r; ++dx) {
        if (dy == 0 && dx <= 0) continue;
        const int xn = x + dx, yn = y + dy, xm = x - dx, ym = y - dy;
        if (xn < 0 || xm < 0 || xn >= map.cols || xm >= map.cols || ym < 0 || yn >= map.rows) {
          continue;
        }
        const float dn = map(yn, xn) - p, dm = map(ym, xm) - p;
        if (std::isnan(dn) || std::isnan(dm)) continue;
        ++*total;
        const float kn = std::rint(dn * inv_two_pi), km = std::rint(dm * inv_two_pi);
        if (kn != km) continue;
        if (std::fabs((dn + dm) - four_pi * kn) > o.pair_tolerance_rad) continue;
        if (kn == 0) {
          ++*zero;
        } else {
          supported.push_back(static_cast<int>(kn));
        }
      }
    }
    for (int k : supported) {
      const int support = static_cast<int>(std::count(supported.begin(), supported.end(), k));
      if (support > *best_support) *best = k, *best_support = support;
    }
  };
  for (int pass = 0; pass < o.max_iterations; ++pass) {
    const cv::Mat_<float> before = phase->clone();
    long changed = 0;
    for (int y = 0; y < phase->rows; ++y) {
      for (int x = 0; x < phase->cols; ++x) {
        if (!(*valid)(y, x)) continue;
        int total, zero, best, support;
        examine(before, x, y, &total, &zero, &best, &support);
        if (total >= o.min_pairs && best != 0 &&
            static_cast<float>(support) >= o.min_agreement * static_cast<float>(total)) {
          (*phase)(y, x) += two_pi * static_cast<float>(best);
          ++changed;
        }
      }
    }
    ++summary.iterations;
    summary.pixels_changed += changed;
    if (changed == 0) break;
  }
  if (o.min_consistency > 0) {
    const cv::Mat_<float> before = phase->clone();
    for (int y = 0; y < phase->rows; ++y) {
      for (int x = 0; x < phase->cols; ++x) {
        if (!(*valid)(y, x)) continue;
        int total, zero, best, support;
        examine(before, x, y, &total, &zero, &best, &support);
        if (total >= o.min_pairs && zero < o.min_consistency * total) {
          (*phase)(y, x) = kNaN;
          (*valid)(y, x) = 0;
          ++summary.pixels_invalidated;
        }
      }
    }
  }
  return summary;
}

// DESIGN.md §4: "beat pixel-wise decisions by using spatial consistency of fringe orders".
// A two-level set with ratio 8 and σ = 0.15 rad fails pixel-wise at ~1e-2 (the law gives
// 9.4e-3); the repair must remove at least 90 % of those errors and create none.
TEST(RepairFringeOrders, ReducesTheTemporalFailureRateTenfold) {
  constexpr int kCols = 512, kRows = 512;
  constexpr double kRatio = 8.0, kSigma = 0.15;
  std::mt19937_64 rng = testing::TestRng();
  const Surface coarse = [](int x, int y) {
    return kPi + 0.8 * std::sin(2 * kPi * x / kCols) * std::cos(2 * kPi * y / kRows);
  };
  WrappedLevel levels[2];
  levels[0].periods = 1.0;
  levels[1].periods = kRatio;
  const cv::Mat_<float> phi0 = Sample(coarse, kCols, kRows, kSigma, &rng);
  const cv::Mat_<float> phi1 =
      Sample([&](int x, int y) { return kRatio * coarse(x, y); }, kCols, kRows, kSigma, &rng);
  levels[0].phase = phi0.clone();
  levels[1].phase = phi1.clone();
  for (int y = 0; y < kRows; ++y) {
    for (int x = 0; x < kCols; ++x) {
      levels[0].phase(y, x) = static_cast<float>(WrapAngle(phi0(y, x)));
      levels[1].phase(y, x) = static_cast<float>(WrapAngle(phi1(y, x)));
    }
  }
  UnwrappedPhase out = UnwrapHierarchical(levels);
  auto count_wrong = [&](const cv::Mat_<float>& phase, cv::Mat_<uint8_t>* wrong_mask) {
    long wrong = 0;
    for (int y = 0; y < kRows; ++y) {
      for (int x = 0; x < kCols; ++x) {
        const bool w = std::fabs(phase(y, x) - kRatio * coarse(x, y)) > kPi;
        if (wrong_mask) (*wrong_mask)(y, x) = w ? 1 : 0;
        wrong += w ? 1 : 0;
      }
    }
    return wrong;
  };
  cv::Mat_<uint8_t> wrong_before(kRows, kCols), wrong_after(kRows, kCols);
  const long before = count_wrong(out.phase, &wrong_before);
  const OrderConsistencySummary summary = RepairFringeOrders(&out.phase, &out.valid);
  const long after = count_wrong(out.phase, &wrong_after);
  const long damaged = cv::countNonZero(wrong_after & ~wrong_before);
  const double n = static_cast<double>(kCols) * kRows;
  std::cout << "  failure rate pixel-wise " << before / n << " (" << before << " px), after repair "
            << after / n << " (" << after << " px), reduction "
            << (after > 0 ? static_cast<double>(before) / after : INFINITY) << "x; "
            << summary.pixels_changed << " corrections in " << summary.iterations << " passes, "
            << damaged << " pixels damaged\n";
  EXPECT_GT(before / n, 5e-3);
  EXPECT_LT(before / n, 2e-2);
  EXPECT_LE(after * 10, before);
  EXPECT_EQ(damaged, 0);
  EXPECT_EQ(cv::countNonZero(out.valid), kCols * kRows);
  EXPECT_EQ(summary.pixels_invalidated, 0);
}

// Genuine height steps are not multiples of 2π and hold at most half of a point-symmetric
// window: phase steps of 2.3 and 5 rad along straight lines (vertical, diagonal) and the
// edges and corners of a raised square must come through unchanged.
TEST(RepairFringeOrders, LeavesGenuineStepsUnchanged) {
  constexpr int kCols = 200, kRows = 160;
  for (double step : {2.3, 5.0, -5.0}) {
    const std::vector<std::pair<const char*, Surface>> shapes = {
        {"vertical line", [=](int x, int y) { return 0.02 * x + (x >= 97 ? step : 0.0); }},
        {"diagonal line", [=](int x, int y) { return 0.01 * y + (2 * x + y >= 260 ? step : 0.0); }},
        {"raised square", [=](int x, int y) {
           return 0.01 * x - 0.02 * y + (x >= 60 && x < 140 && y >= 40 && y < 120 ? step : 0.0);
         }}};
    for (const auto& [name, surface] : shapes) {
      std::mt19937_64 rng = testing::TestRng();
      cv::Mat_<float> phase = Sample(surface, kCols, kRows, 0.05, &rng);
      const cv::Mat_<float> original = phase.clone();
      cv::Mat_<uint8_t> valid(kRows, kCols, uint8_t{1});
      const OrderConsistencySummary summary = RepairFringeOrders(&phase, &valid);
      EXPECT_EQ(summary.pixels_changed, 0) << name << ", step " << step;
      EXPECT_EQ(CountDifferent(phase, original), 0) << name << ", step " << step;
      EXPECT_EQ(cv::countNonZero(valid), kCols * kRows);
    }
  }
}

// Slopes cancel in the second difference: a steep, curved surface (up to 1 rad/pixel along
// x) is left alone, and isolated order errors on it are still found.
TEST(RepairFringeOrders, SteepSmoothSlopeIsUnchangedAndItsErrorsRepaired) {
  constexpr int kCols = 256, kRows = 128;
  const Surface surface = [](int x, int y) {
    return 0.6 * x + 0.3 * y + 0.4 * x * x / 512.0;  // dΦ/dx from 0.6 to 1.0 rad/px
  };
  std::mt19937_64 rng = testing::TestRng();
  cv::Mat_<float> phase = Sample(surface, kCols, kRows, 0.05, &rng);
  const cv::Mat_<float> original = phase.clone();
  cv::Mat_<uint8_t> valid(kRows, kCols, uint8_t{1});
  OrderConsistencySummary summary = RepairFringeOrders(&phase, &valid);
  EXPECT_EQ(summary.pixels_changed, 0);
  EXPECT_EQ(CountDifferent(phase, original), 0);

  // Isolated errors of ±1 and ±3 orders on a grid 7 px apart, including the image border.
  const float two_pi = static_cast<float>(2.0 * kPi);
  int injected = 0;
  for (int y = 0; y < kRows; y += 7) {
    for (int x = 0; x < kCols; x += 7) {
      const int k = (injected % 4 == 0)   ? 1
                    : (injected % 4 == 1) ? -1
                    : (injected % 4 == 2) ? 3
                                          : -3;
      phase(y, x) += two_pi * static_cast<float>(k);
      ++injected;
    }
  }
  summary = RepairFringeOrders(&phase, &valid);
  // Pixels with fewer than min_pairs = 2 usable pairs cannot be judged: the corner (0, 0)
  // (none) and (0, 126), one row from the bottom border (only the pair along the border).
  long unrepaired = 0;
  for (int y = 0; y < kRows; ++y) {
    for (int x = 0; x < kCols; ++x) {
      if (std::fabs(phase(y, x) - original(y, x)) > 1e-3) ++unrepaired;
    }
  }
  std::cout << "  injected " << injected << " errors, " << summary.pixels_changed
            << " corrections, " << unrepaired << " left\n";
  EXPECT_EQ(unrepaired, 2);
  EXPECT_GT(std::fabs(phase(0, 0) - original(0, 0)), 1.0);
  EXPECT_GT(std::fabs(phase(126, 0) - original(126, 0)), 1.0);
  EXPECT_EQ(summary.pixels_changed, injected - 2);
}

TEST(RepairFringeOrders, MatchesTheBruteForceRule) {
  constexpr int kCols = 160, kRows = 120;
  std::mt19937_64 rng = testing::TestRng();
  const Surface surface = [](int x, int y) {
    return 0.3 * x + 0.1 * y + 3.0 * std::sin(x / 15.0) * std::cos(y / 20.0);
  };
  cv::Mat_<float> phase = Sample(surface, kCols, kRows, 0.2, &rng);
  cv::Mat_<uint8_t> valid(kRows, kCols, uint8_t{1});
  // Clustered errors (3 % of pixels, half with a neighbour also wrong), an invalid disc and a
  // valid pixel with a NaN phase.
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const float two_pi = static_cast<float>(2.0 * kPi);
  for (int y = 0; y < kRows; ++y) {
    for (int x = 0; x < kCols; ++x) {
      if (uniform(rng) < 0.015) {
        const float k = uniform(rng) < 0.5 ? 1.0f : -2.0f;
        phase(y, x) += two_pi * k;
        if (x + 1 < kCols) phase(y, x + 1) += two_pi * k;
      }
      if (std::hypot(x - 100, y - 60) < 12) valid(y, x) = 0;
    }
  }
  phase(5, 5) = kNaN;
  for (float min_consistency : {0.0f, 0.4f}) {
    OrderConsistencyOptions options;
    options.min_consistency = min_consistency;
    cv::Mat_<float> fast = phase.clone(), reference = phase.clone();
    cv::Mat_<uint8_t> fast_valid = valid.clone(), reference_valid = valid.clone();
    const OrderConsistencySummary a = RepairFringeOrders(&fast, &fast_valid, options);
    const OrderConsistencySummary b = ReferenceRepair(&reference, &reference_valid, options);
    std::cout << "  " << a.pixels_changed << " corrections in " << a.iterations << " passes, "
              << a.pixels_invalidated << " invalidated\n";
    EXPECT_EQ(CountDifferent(fast, reference), 0);
    EXPECT_EQ(cv::countNonZero(fast_valid != reference_valid), 0);
    EXPECT_EQ(a.pixels_changed, b.pixels_changed);
    EXPECT_EQ(a.pixels_invalidated, b.pixels_invalidated);
    EXPECT_EQ(a.iterations, b.iterations);
    EXPECT_GT(a.iterations, 1);
    ExpectNanExactlyWhereInvalid(fast, fast_valid);
  }
}

TEST(RepairFringeOrders, ResultDoesNotDependOnTheThreadCount) {
  constexpr int kCols = 300, kRows = 200;
  std::mt19937_64 rng = testing::TestRng();
  cv::Mat_<float> phase = Sample([](int x, int y) { return 0.2 * x; }, kCols, kRows, 0.3, &rng);
  std::uniform_int_distribution<int> col(0, kCols - 1), row(0, kRows - 1);
  for (int i = 0; i < 3000; ++i) phase(row(rng), col(rng)) += static_cast<float>(2 * kPi);
  cv::Mat_<uint8_t> valid(kRows, kCols, uint8_t{1});
  cv::Mat_<float> parallel = phase.clone(), serial = phase.clone();
  cv::Mat_<uint8_t> parallel_valid = valid.clone(), serial_valid = valid.clone();
  RepairFringeOrders(&parallel, &parallel_valid);
  {
    tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
    RepairFringeOrders(&serial, &serial_valid);
  }
  EXPECT_EQ(CountDifferent(parallel, serial), 0);
  EXPECT_GT(CountDifferent(parallel, phase), 2000);
}

// A pixel off by π has no integer fix: min_consistency invalidates it (and nothing else on a
// smooth surface); a valid pixel with a non-finite phase is invalidated too.
TEST(RepairFringeOrders, InvalidatesInconsistentPixelsWhenAsked) {
  constexpr int kCols = 64, kRows = 64;
  std::mt19937_64 rng = testing::TestRng();
  cv::Mat_<float> phase = Sample([](int x, int y) { return 0.1 * x; }, kCols, kRows, 0.05, &rng);
  cv::Mat_<uint8_t> valid(kRows, kCols, uint8_t{1});
  phase(30, 30) += static_cast<float>(kPi);
  phase(10, 50) = std::numeric_limits<float>::infinity();
  valid(40, 20) = 0;  // finite phase but invalid: becomes NaN
  cv::Mat_<float> kept = phase.clone();
  cv::Mat_<uint8_t> kept_valid = valid.clone();
  OrderConsistencySummary summary = RepairFringeOrders(&kept, &kept_valid);
  EXPECT_EQ(summary.pixels_invalidated, 1);  // only the infinite one
  EXPECT_EQ(kept_valid(30, 30), 1);
  EXPECT_TRUE(std::isnan(kept(40, 20)));
  ExpectNanExactlyWhereInvalid(kept, kept_valid);

  OrderConsistencyOptions options;
  options.min_consistency = 0.5f;
  summary = RepairFringeOrders(&phase, &valid, options);
  EXPECT_EQ(summary.pixels_changed, 0);
  EXPECT_EQ(summary.pixels_invalidated, 2);
  EXPECT_EQ(valid(30, 30), 0);
  EXPECT_EQ(valid(10, 50), 0);
  EXPECT_EQ(cv::countNonZero(valid), kCols * kRows - 3);
  ExpectNanExactlyWhereInvalid(phase, valid);
}

TEST(RepairFringeOrders, BadInputsThrow) {
  cv::Mat_<float> phase(8, 8, 0.0f);
  cv::Mat_<uint8_t> valid(8, 8, uint8_t{1});
  EXPECT_THROW_MSG(RepairFringeOrders(nullptr, &valid), InvalidArgumentError, "must not be null");
  EXPECT_THROW_MSG(RepairFringeOrders(&phase, nullptr), InvalidArgumentError, "must not be null");
  cv::Mat_<float> empty;
  EXPECT_THROW_MSG(RepairFringeOrders(&empty, &valid), InvalidArgumentError, "empty phase map");
  cv::Mat_<uint8_t> small(8, 7, uint8_t{1});
  EXPECT_THROW_MSG(RepairFringeOrders(&phase, &small),
                   InvalidArgumentError,
                   "valid mask is 7x8, phase map is 8x8");
  struct BadOption {
    std::function<void(OrderConsistencyOptions*)> set;
    const char* message;
  };
  const BadOption bad[] = {
      {[](auto* o) { o->window_radius = 0; }, "window_radius must be in [1, 7], got 0"},
      {[](auto* o) { o->window_radius = 8; }, "window_radius must be in [1, 7], got 8"},
      {[](auto* o) { o->pair_tolerance_rad = 0; }, "pair_tolerance_rad must be in (0, 2π)"},
      {[](auto* o) { o->pair_tolerance_rad = 7; }, "pair_tolerance_rad must be in (0, 2π)"},
      {[](auto* o) { o->min_agreement = 0.5f; }, "min_agreement must be in (0.5, 1]"},
      {[](auto* o) { o->min_agreement = 1.1f; }, "min_agreement must be in (0.5, 1]"},
      {[](auto* o) { o->min_pairs = 0; }, "min_pairs must be >= 1, got 0"},
      {[](auto* o) { o->max_iterations = 0; }, "max_iterations must be >= 1, got 0"},
      {[](auto* o) { o->min_consistency = -0.1f; }, "min_consistency must be in [0, 1]"},
  };
  for (const BadOption& b : bad) {
    OrderConsistencyOptions options;
    b.set(&options);
    std::string why;
    EXPECT_FALSE(options.IsValid(&why));
    EXPECT_THROW_MSG(RepairFringeOrders(&phase, &valid, options), InvalidArgumentError, b.message);
  }
  std::string why;
  EXPECT_TRUE(OrderConsistencyOptions{}.IsValid(&why)) << why;
}

}  // namespace
}  // namespace fringe
