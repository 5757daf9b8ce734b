#include "fringe/phase/fast_atan2.h"

#include "fringe/core/test_util.h"

#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

namespace fringe {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr float kPiF = std::numbers::pi_v<float>;

// Angular distance between a float result and the double reference (−π and π coincide).
double AngularError(float value, double reference) {
  double d = std::fmod(static_cast<double>(value) - reference, 2 * kPi);
  if (d > kPi) d -= 2 * kPi;
  if (d < -kPi) d += 2 * kPi;
  return std::abs(d);
}

struct ErrorStats {
  double max = 0;
  double sum_sq = 0;
  long count = 0;
  void Add(double e) {
    max = std::max(max, e);
    sum_sq += e * e;
    ++count;
  }
  double Rms() const { return std::sqrt(sum_sq / count); }
};

void Check(float y, float x, ErrorStats* stats) {
  const float r = FastAtan2(y, x);
  ASSERT_GT(r, -kPiF) << "y " << y << " x " << x;
  ASSERT_LE(r, kPiF) << "y " << y << " x " << x;
  const double e = AngularError(r, std::atan2(static_cast<double>(y), static_cast<double>(x)));
  ASSERT_LE(e, kFastAtan2MaxError) << "y " << y << " x " << x << " got " << r;
  stats->Add(e);
}

TEST(FastAtan2Test, DenseCartesianGridIncludingAxesAndZeros) {
  // x, y in [−1, 1] step 1/1000: both axes, the diagonals, and the zero point are on it.
  ErrorStats stats;
  for (int i = -1000; i <= 1000; ++i) {
    for (int j = -1000; j <= 1000; ++j) {
      Check(i / 1000.0f, j / 1000.0f, &stats);
      if (HasFatalFailure()) return;
    }
  }
  RecordProperty("max_error_rad", std::to_string(stats.max));
  std::printf("grid: max error %.3g rad, RMS %.3g rad over %ld points\n",
              stats.max,
              stats.Rms(),
              stats.count);
}

TEST(FastAtan2Test, DenseAnglesAtManyScales) {
  // 2^20 angles over the full circle (every branch of the range reduction, both sides of
  // each octant boundary) at radii from 1e-30 to 1e30: the result depends on y/x only.
  ErrorStats stats;
  const int kAngles = 1 << 20;
  for (const double radius : {1e-30, 1e-5, 1.0, 255.0, 65535.0, 1e30}) {
    for (int i = 0; i < kAngles; ++i) {
      const double angle = -kPi + 2 * kPi * (i + 0.5) / kAngles;
      Check(static_cast<float>(radius * std::sin(angle)),
            static_cast<float>(radius * std::cos(angle)),
            &stats);
      if (HasFatalFailure()) return;
    }
  }
  std::printf("angles: max error %.3g rad, RMS %.3g rad over %ld points\n",
              stats.max,
              stats.Rms(),
              stats.count);
}

TEST(FastAtan2Test, SpecialValuesAndSigns) {
  const float zero = 0.0f;
  EXPECT_EQ(FastAtan2(zero, 1.0f), 0.0f);
  EXPECT_EQ(FastAtan2(-zero, 1.0f), 0.0f);
  EXPECT_EQ(FastAtan2(zero, -1.0f), kPiF);  // +0 and −0 both give π, never −π
  EXPECT_EQ(FastAtan2(-zero, -1.0f), kPiF);
  EXPECT_EQ(FastAtan2(zero, zero), 0.0f);
  EXPECT_EQ(FastAtan2(-zero, -zero), 0.0f);
  EXPECT_EQ(FastAtan2(1.0f, zero), static_cast<float>(kPi / 2));
  EXPECT_EQ(FastAtan2(-1.0f, zero), static_cast<float>(-kPi / 2));
  EXPECT_NEAR(FastAtan2(1.0f, 1.0f), kPi / 4, kFastAtan2MaxError);
  EXPECT_NEAR(FastAtan2(-1.0f, -1.0f), -3 * kPi / 4, kFastAtan2MaxError);
  // Just below the negative x axis the true angle rounds to −π in float; the result stays π.
  const float r = FastAtan2(-1e-30f, -1.0f);
  EXPECT_EQ(r, kPiF);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  EXPECT_TRUE(std::isnan(FastAtan2(nan, 1.0f)));
  EXPECT_TRUE(std::isnan(FastAtan2(1.0f, nan)));
  EXPECT_TRUE(std::isnan(FastAtan2(nan, nan)));
  EXPECT_TRUE(std::isnan(FastAtan2(nan, 0.0f)));
}

TEST(FastAtan2Test, OddInYAndArrayFormMatchesScalar) {
  std::mt19937_64 rng = testing::TestRng();
  std::uniform_real_distribution<float> value(-300.0f, 300.0f);
  const int n = 1003;  // not a multiple of any vector width
  std::vector<float> y(n), x(n), out(n);
  for (int i = 0; i < n; ++i) {
    y[i] = value(rng);
    x[i] = value(rng);
  }
  FastAtan2(y.data(), x.data(), out.data(), n);
  for (int i = 0; i < n; ++i) {
    ASSERT_EQ(out[i], FastAtan2(y[i], x[i])) << i;  // vectorised loop = scalar, bit for bit
    ASSERT_EQ(FastAtan2(-y[i], x[i]), -out[i]) << i;
  }
  std::vector<float> in_place = y;  // out may alias y
  FastAtan2(in_place.data(), x.data(), in_place.data(), n);
  EXPECT_EQ(in_place, out);
}

}  // namespace
}  // namespace fringe
