// Laws every spatial method must keep (property suite over all methods), plus the parts of
// each: residues, reliability, regions, bad input.
#include "fringe/unwrap/spatial.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <cmath>
#include <map>
#include <numbers>
#include <random>

namespace fringe {
namespace {

constexpr double kPi = std::numbers::pi;

double Wrap(double x) { return x - 2 * kPi * std::nearbyint(x / (2 * kPi)); }

// MATLAB's peaks surface scaled to `amplitude` radians over a rows×cols grid: smooth, with
// steep slopes (up to ~1.2 rad/px at amplitude 60 on 128×128) and both signs of curvature.
cv::Mat_<float> Peaks(int rows, int cols, double amplitude) {
  cv::Mat_<float> out(rows, cols);
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      const double u = 6.0 * x / (cols - 1) - 3.0, v = 6.0 * y / (rows - 1) - 3.0;
      const double z = 3 * (1 - u) * (1 - u) * std::exp(-u * u - (v + 1) * (v + 1)) -
                       10 * (u / 5 - u * u * u - std::pow(v, 5)) * std::exp(-u * u - v * v) -
                       std::exp(-(u + 1) * (u + 1) - v * v) / 3;
      out(y, x) = static_cast<float>(amplitude * z / 8.0);
    }
  }
  return out;
}

cv::Mat_<float> WrapMap(const cv::Mat_<float>& truth, double noise_rad, std::mt19937_64* rng) {
  std::normal_distribution<double> noise(0.0, noise_rad);
  cv::Mat_<float> w(truth.size());
  for (int i = 0; i < static_cast<int>(truth.total()); ++i) {
    w(i) = static_cast<float>(Wrap(truth(i) + (noise_rad > 0 ? noise(*rng) : 0.0)));
  }
  return w;
}

// Fraction of valid pixels of each region equal to truth + 2πk_region (k the region's most
// common order), over all regions; also checks ψ ≡ φ (mod 2π) and NaN outside the mask.
struct Score {
  double correct = 0.0;
  double max_congruence_error = 0.0;
  long valid = 0;
  bool nan_outside = true;
};

Score ScoreResult(const SpatialUnwrapResult& r,
                  const cv::Mat_<float>& truth,
                  const cv::Mat_<float>& wrapped) {
  Score s;
  std::vector<std::map<long, long>> orders(r.regions + 1);
  for (int i = 0; i < static_cast<int>(truth.total()); ++i) {
    if (!r.valid(i)) {
      s.nan_outside = s.nan_outside && std::isnan(r.phase(i));
      continue;
    }
    ++s.valid;
    ++orders[r.labels(i)][std::lround((r.phase(i) - truth(i)) / (2 * kPi))];
    s.max_congruence_error = std::max(s.max_congruence_error,
                                      std::abs(Wrap(static_cast<double>(r.phase(i)) - wrapped(i))));
  }
  long good = 0;
  for (int l = 1; l <= r.regions; ++l) {
    long best = 0;
    for (const auto& [k, n] : orders[l]) best = std::max(best, n);
    good += best;
  }
  s.correct = s.valid > 0 ? static_cast<double>(good) / s.valid : 0.0;
  return s;
}

// ψ is φ plus a multiple of 2π computed in float: |ψ - φ - 2πk| stays within a few ulp of the
// largest |ψ| (~60 rad here: ulp 4e-6), so 1e-4 rad is a safe bound.
constexpr double kCongruenceTolerance = 1e-4;

class EveryMethod : public ::testing::TestWithParam<SpatialMethod> {};

TEST_P(EveryMethod, NoiseFreeSmoothSurfaceIsExact) {
  const cv::Mat_<float> truth = Peaks(96, 128, 25.0);
  std::mt19937_64 rng = testing::TestRng();
  const cv::Mat_<float> wrapped = WrapMap(truth, 0.0, &rng);
  SpatialUnwrapOptions options;
  options.method = GetParam();
  // The residue removal filter is for noise: on slopes near 1 rad/px with curvature, the 3×3
  // average itself creates a few residues (4 here) whose cuts misplace ~5 pixels.
  options.residue_filter_size = 1;
  const SpatialUnwrapResult r = UnwrapSpatial(wrapped, cv::Mat(), cv::Mat(), options);
  const Score s = ScoreResult(r, truth, wrapped);
  EXPECT_EQ(r.regions, 1);
  EXPECT_EQ(r.residues, 0);
  EXPECT_EQ(s.valid, 96 * 128);
  EXPECT_EQ(s.correct, 1.0);
  EXPECT_LE(s.max_congruence_error, kCongruenceTolerance);
}

TEST_P(EveryMethod, IslandsAreUnwrappedOnTheirOwnAndNothingCrossesTheMask) {
  // Two halves of one ramp separated by an invalid column band; the right half's truth jumps by
  // 0.9·2π + π/2 across the band (not a multiple of 2π): any propagation through the band
  // would still give a consistent region, so the test checks per-region exactness and that the
  // band's pixels (garbage phase) are invalid and NaN.
  const int rows = 40, cols = 60;
  cv::Mat_<float> truth(rows, cols), wrapped(rows, cols);
  cv::Mat_<uint8_t> valid(rows, cols, uint8_t{1});
  std::mt19937_64 rng = testing::TestRng();
  std::uniform_real_distribution<double> garbage(-kPi, kPi);
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      truth(y, x) = static_cast<float>(0.5 * x + 0.3 * y + (x >= 30 ? 0.9 * 2 * kPi + kPi / 2 : 0));
      wrapped(y, x) = static_cast<float>(Wrap(truth(y, x)));
      if (x >= 27 && x < 30) {
        valid(y, x) = 0;
        wrapped(y, x) = static_cast<float>(garbage(rng));
      }
    }
  }
  wrapped(5, 5) = std::numeric_limits<float>::quiet_NaN();  // a NaN inside a region: invalid
  SpatialUnwrapOptions options;
  options.method = GetParam();
  const SpatialUnwrapResult r = UnwrapSpatial(wrapped, valid, cv::Mat(), options);
  EXPECT_EQ(r.regions, 2);
  EXPECT_EQ(r.valid(5, 5), 0);
  EXPECT_EQ(r.labels(5, 5), 0);
  EXPECT_NE(r.labels(0, 0), r.labels(0, cols - 1));
  const Score s = ScoreResult(r, truth, wrapped);
  EXPECT_EQ(s.valid, rows * cols - rows * 3 - 1);
  EXPECT_TRUE(s.nan_outside);
  EXPECT_EQ(s.correct, 1.0);
  EXPECT_LE(s.max_congruence_error, kCongruenceTolerance);
}

TEST_P(EveryMethod, ModerateNoiseKeepsCongruenceAndMostPixels) {
  // σ = 0.3 rad on a gentle surface (max slope ~0.5 rad/px): the wrapped differences stay well
  // inside ±π except in rare 3σ+ tails, so every method except the path-blind scanline and
  // flood fill (which spread each residue's error along their paths) gets >= 99 % right.
  const cv::Mat_<float> truth = Peaks(96, 128, 20.0);
  std::mt19937_64 rng = testing::TestRng();
  const cv::Mat_<float> wrapped = WrapMap(truth, 0.3, &rng);
  SpatialUnwrapOptions options;
  options.method = GetParam();
  const SpatialUnwrapResult r = UnwrapSpatial(wrapped, cv::Mat(), cv::Mat(), options);
  const Score s = ScoreResult(r, truth, wrapped);
  std::cout << ToString(GetParam()) << ": correct " << s.correct << ", residues " << r.residues
            << "\n";
  EXPECT_LE(s.max_congruence_error, kCongruenceTolerance);
  const bool path_blind =
      GetParam() == SpatialMethod::kScanline || GetParam() == SpatialMethod::kFloodFill;
  EXPECT_GE(s.correct, path_blind ? 0.5 : 0.99);
}

TEST_P(EveryMethod, DegenerateShapesUnwrapAlongTheirOnlyAxis) {
  for (const cv::Size size : {cv::Size(1, 1), cv::Size(9, 1), cv::Size(1, 9), cv::Size(2, 3)}) {
    cv::Mat_<float> truth(size), wrapped(size);
    for (int i = 0; i < size.area(); ++i) {
      truth(i) = static_cast<float>(1.3 * i);
      wrapped(i) = static_cast<float>(Wrap(truth(i)));
    }
    SpatialUnwrapOptions options;
    options.method = GetParam();
    options.residue_filter_size = 1;
    const SpatialUnwrapResult r = UnwrapSpatial(wrapped, cv::Mat(), cv::Mat(), options);
    EXPECT_EQ(r.regions, 1) << size;
    if (size.width == 1 || size.height == 1) {
      EXPECT_EQ(ScoreResult(r, truth, wrapped).correct, 1.0) << size;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Spatial,
                         EveryMethod,
                         ::testing::ValuesIn(AllSpatialMethods()),
                         [](const auto& info) { return std::string(ToString(info.param)); });

TEST(SpatialTest, NamesRoundTripAndUnknownNamesListTheChoices) {
  for (SpatialMethod m : AllSpatialMethods()) EXPECT_EQ(ParseSpatialMethod(ToString(m)), m);
  EXPECT_THROW_MSG(ParseSpatialMethod("fastest"),
                   InvalidArgumentError,
                   "unknown spatial unwrapping method \"fastest\" (expected one of scanline, "
                   "flood, quality, multilevel, reliability, goldstein, wls)");
}

TEST(SpatialTest, VortexHasExactlyOneResidue) {
  // φ = atan2(y - 10.5, x - 10.5): one loop (the one around the centre) sums to 2π.
  cv::Mat_<float> w(21, 21);
  for (int y = 0; y < 21; ++y)
    for (int x = 0; x < 21; ++x) w(y, x) = static_cast<float>(std::atan2(y - 9.5, x - 9.5));
  long count = 0;
  const cv::Mat_<int8_t> res = DetectResidues(w, cv::Mat(), &count);
  EXPECT_EQ(count, 1);
  EXPECT_EQ(std::abs(res(9, 9)), 1);
  const SpatialUnwrapResult r = UnwrapSpatial(w, cv::Mat(), cv::Mat(), {});
  EXPECT_EQ(r.residues, 1);
}

TEST(SpatialTest, GoldsteinFilterRemovesNoiseResiduesAndCutsBalanceTheRest) {
  const cv::Mat_<float> truth = Peaks(96, 128, 20.0);
  std::mt19937_64 rng = testing::TestRng();
  const cv::Mat_<float> wrapped = WrapMap(truth, 0.6, &rng);
  SpatialUnwrapOptions options;
  options.method = SpatialMethod::kGoldstein;
  const SpatialUnwrapResult r = UnwrapSpatial(wrapped, cv::Mat(), cv::Mat(), options);
  std::cout << "residues " << r.residues << " -> " << r.filtered_residues << " after filter, "
            << r.cut_pixels << " cut pixels\n";
  EXPECT_GT(r.residues, 20);                       // σ = 0.6 rad makes plenty (~1 % of the loops)
  EXPECT_LT(r.filtered_residues, r.residues / 2);  // measured 70 -> 22
  EXPECT_GT(ScoreResult(r, truth, wrapped).correct, 0.97);
}

TEST(SpatialTest, ReliabilityOfARampIsMaximalAndFallsWithCurvature) {
  cv::Mat_<float> ramp(8, 8), bowl(8, 8);
  for (int y = 0; y < 8; ++y) {
    for (int x = 0; x < 8; ++x) {
      ramp(y, x) = static_cast<float>(Wrap(1.3 * x - 0.7 * y));
      bowl(y, x) = static_cast<float>(Wrap(0.1 * (x * x)));
    }
  }
  const cv::Mat_<float> r = SecondDifferenceReliability(ramp, cv::Mat());
  EXPECT_GT(r(4, 4), 1e3);  // second differences vanish up to float rounding of 2π wraps
  // Top row: only its horizontal second difference exists; such pixels rank below every
  // interior pixel (D² penalised by 1e4): 1/sqrt(1e4·(1 + 4·0)) = 0.01.
  EXPECT_NEAR(r(0, 4), 0.01f, 1e-4);
  EXPECT_EQ(r(0, 0), 0.0f);  // corner: no second difference has its three pixels
  // Bowl 0.1 x²: H = 0.2, V = 0, D₁ = D₂ = 0.2: D = sqrt(3·0.04) at an interior pixel.
  const cv::Mat_<float> b = SecondDifferenceReliability(bowl, cv::Mat());
  EXPECT_NEAR(b(4, 4), 1.0 / std::sqrt(0.12), 1e-3);
}

TEST(SpatialTest, SmallRegionsAreDroppedOnRequest) {
  cv::Mat_<float> w(20, 20, 0.0f);
  cv::Mat_<uint8_t> valid(20, 20, uint8_t{0});
  valid(cv::Rect(0, 0, 10, 10)).setTo(1);  // 100 px
  valid(cv::Rect(15, 15, 2, 2)).setTo(1);  // 4 px
  SpatialUnwrapOptions options;
  options.min_region_pixels = 5;
  const SpatialUnwrapResult r = UnwrapSpatial(w, valid, cv::Mat(), options);
  EXPECT_EQ(r.regions, 1);
  EXPECT_EQ(r.valid(15, 15), 0);
  EXPECT_TRUE(std::isnan(r.phase(15, 15)));
  EXPECT_EQ(cv::countNonZero(r.valid), 100);
}

TEST(SpatialTest, QualityGuidesAroundAScratch) {
  // A scratch (garbage phase) down the upper two thirds of one column: quality-guided
  // unwrapping with a quality map that marks it worst goes around its end and gets every other
  // pixel right; raster scanline crosses it on every row it spans.
  const int rows = 30, cols = 40;
  cv::Mat_<float> truth(rows, cols), quality(rows, cols, 1.0f);
  for (int y = 0; y < rows; ++y)
    for (int x = 0; x < cols; ++x) truth(y, x) = static_cast<float>(0.8 * x + 0.1 * y);
  std::mt19937_64 rng = testing::TestRng();
  cv::Mat_<float> wrapped = WrapMap(truth, 0.0, &rng);
  for (int y = 0; y < 20; ++y) {
    wrapped(y, 20) = static_cast<float>(Wrap(truth(y, 20) + kPi));  // as wrong as can be
    quality(y, 20) = 0.0f;
  }
  auto wrong = [&](SpatialMethod method) {
    SpatialUnwrapOptions options;
    options.method = method;
    const SpatialUnwrapResult r = UnwrapSpatial(wrapped, cv::Mat(), quality, options);
    const double k0 = std::nearbyint((r.phase(0, 0) - truth(0, 0)) / (2 * kPi));
    long n = 0;
    for (int y = 0; y < rows; ++y)
      for (int x = 0; x < cols; ++x)
        if (!(x == 20 && y < 20) && std::nearbyint((r.phase(y, x) - truth(y, x)) / (2 * kPi)) != k0)
          ++n;
    return n;
  };
  EXPECT_EQ(wrong(SpatialMethod::kQualityGuided), 0);
  EXPECT_EQ(wrong(SpatialMethod::kMultilevelQualityGuided), 0);
  EXPECT_GT(wrong(SpatialMethod::kScanline), 0);
}

TEST(SpatialTest, BadInputThrowsNamingTheProblem) {
  const cv::Mat_<float> w(4, 5, 0.0f);
  EXPECT_THROW_MSG(UnwrapSpatial(cv::Mat(), cv::Mat(), cv::Mat(), {}),
                   InvalidArgumentError,
                   "UnwrapSpatial: empty wrapped phase");
  EXPECT_THROW_MSG(UnwrapSpatial(cv::Mat(4, 5, CV_64F), cv::Mat(), cv::Mat(), {}),
                   InvalidArgumentError,
                   "wrapped phase must be CV_32FC1");
  EXPECT_THROW_MSG(UnwrapSpatial(w, cv::Mat(5, 4, CV_8U), cv::Mat(), {}),
                   InvalidArgumentError,
                   "valid mask is 4x5, wrapped phase 5x4");
  EXPECT_THROW_MSG(UnwrapSpatial(w, cv::Mat(4, 5, CV_32F), cv::Mat(), {}),
                   InvalidArgumentError,
                   "valid mask must be CV_8UC1");
  EXPECT_THROW_MSG(UnwrapSpatial(w, cv::Mat(), cv::Mat(3, 5, CV_32F), {}),
                   InvalidArgumentError,
                   "quality is 5x3, wrapped phase 5x4");
  SpatialUnwrapOptions options;
  options.quality_levels = 0;
  EXPECT_THROW_MSG(UnwrapSpatial(w, cv::Mat(), cv::Mat(), options),
                   InvalidArgumentError,
                   "quality_levels = 0, expected 1 <= quality_levels <= 256");
  options = {};
  options.residue_filter_size = 4;
  EXPECT_THROW_MSG(UnwrapSpatial(w, cv::Mat(), cv::Mat(), options),
                   InvalidArgumentError,
                   "residue_filter_size = 4, expected an odd value >= 1");
  options = {};
  options.tolerance = 0.0;
  EXPECT_THROW_MSG(UnwrapSpatial(w, cv::Mat(), cv::Mat(), options),
                   InvalidArgumentError,
                   "tolerance = 0, expected 0 < tolerance < 1");
  options = {};
  options.method = static_cast<SpatialMethod>(99);
  std::string why;
  EXPECT_FALSE(options.IsValid(&why));
  EXPECT_EQ(why, "method = 99 is not a SpatialMethod");
}

TEST(SpatialTest, EmptyMaskGivesNoRegions) {
  const SpatialUnwrapResult r = UnwrapSpatial(
      cv::Mat_<float>(6, 6, 0.0f), cv::Mat_<uint8_t>(6, 6, uint8_t{0}), cv::Mat(), {});
  EXPECT_EQ(r.regions, 0);
  EXPECT_EQ(cv::countNonZero(r.valid), 0);
}

}  // namespace
}  // namespace fringe
