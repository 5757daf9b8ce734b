// Laws every spatial method must keep (property suite over all methods), plus the parts of
// each: residues, reliability, regions, bad input.
#include "fringe/unwrap/spatial.h"

#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/unwrap/spatial_reference.h"

#include <tbb/global_control.h>

#include <cmath>
#include <cstring>
#include <map>
#include <numbers>
#include <random>
#include <set>
#include <span>
#include <sstream>
#include <string>

namespace fringe {
namespace {

constexpr double kPi = std::numbers::pi;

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
    w(i) = static_cast<float>(WrapAngle(truth(i) + (noise_rad > 0 ? noise(*rng) : 0.0)));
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
    s.max_congruence_error = std::max(
        s.max_congruence_error, std::abs(WrapAngle(static_cast<double>(r.phase(i)) - wrapped(i))));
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

// A tilted ramp with a step of `height` rad along the half-line from the centre (an angular
// ramp theta·height/2π): the step ends in the middle of the map, where paths can go round it.
cv::Mat_<float> StepEndMap(int size, double height) {
  cv::Mat_<float> truth(size, size);
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const double theta = std::atan2(y - size / 2 + 0.5, x - size / 2 + 0.5);
      truth(y, x) = static_cast<float>(0.3 * x + 0.2 * y + height * (theta + kPi) / (2 * kPi));
    }
  }
  return truth;
}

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
      wrapped(y, x) = static_cast<float>(WrapAngle(truth(y, x)));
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
      wrapped(i) = static_cast<float>(WrapAngle(truth(i)));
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

bool SameBits(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && a.isContinuous() && b.isContinuous() &&
         std::memcmp(a.data, b.data, a.total() * a.elemSize()) == 0;
}

TEST_P(EveryMethod, TableRowDescribesTheMethodAndItsEntryPointUnwrapsExactly) {
  const SpatialMethodInfo& info = GetSpatialMethodInfo(GetParam());
  EXPECT_EQ(info.method, GetParam());
  ASSERT_NE(info.name, nullptr);
  EXPECT_STREQ(ToString(GetParam()), info.name);
  EXPECT_EQ(ParseSpatialMethod(info.name), GetParam());
  ASSERT_NE(info.summary, nullptr);
  EXPECT_GT(std::strlen(info.summary), 0u);
  // Options: a comma-separated list of SpatialUnwrapOptions fields (every method reads the
  // region size and the residue switch).
  ASSERT_NE(info.options, nullptr);
  const std::set<std::string> fields = {"quality_levels",
                                        "band_rows",
                                        "min_region_pixels",
                                        "residue_filter_size",
                                        "max_box_size",
                                        "max_iterations",
                                        "tolerance",
                                        "count_residues"};
  std::set<std::string> read;
  std::stringstream list(info.options);
  for (std::string field; std::getline(list, field, ',');) {
    field.erase(0, field.find_first_not_of(' '));
    EXPECT_TRUE(fields.count(field)) << info.name << ": \"" << field << "\" is not an option";
    read.insert(field);
  }
  EXPECT_TRUE(read.count("min_region_pixels")) << info.name;
  EXPECT_TRUE(read.count("count_residues")) << info.name;
  ASSERT_NE(info.unwrap, nullptr);

  // The entry point is UnwrapSpatial for its method, whatever options.method says.
  const cv::Mat_<float> truth = Peaks(96, 128, 25.0);
  std::mt19937_64 rng = testing::TestRng();
  const cv::Mat_<float> wrapped = WrapMap(truth, 0.0, &rng);
  SpatialUnwrapOptions options;
  options.residue_filter_size = 1;  // as in NoiseFreeSmoothSurfaceIsExact
  options.method = GetParam() == SpatialMethod::kScanline ? SpatialMethod::kWeightedLeastSquares
                                                          : SpatialMethod::kScanline;
  const SpatialUnwrapResult r = info.unwrap(wrapped, cv::Mat(), cv::Mat(), options);
  const Score s = ScoreResult(r, truth, wrapped);
  EXPECT_EQ(r.regions, 1);
  EXPECT_EQ(s.valid, 96 * 128);
  EXPECT_EQ(s.correct, 1.0);
  EXPECT_LE(s.max_congruence_error, kCongruenceTolerance);
  options.method = GetParam();
  const SpatialUnwrapResult u = UnwrapSpatial(wrapped, cv::Mat(), cv::Mat(), options);
  EXPECT_TRUE(SameBits(r.phase, u.phase));
  EXPECT_TRUE(SameBits(r.labels, u.labels));
  // Its checks are UnwrapSpatial's, for its own method.
  options.quality_levels = 0;
  EXPECT_THROW_MSG(info.unwrap(wrapped, cv::Mat(), cv::Mat(), options),
                   InvalidArgumentError,
                   "UnwrapSpatial: invalid options: quality_levels = 0");
  EXPECT_THROW_MSG(info.unwrap(cv::Mat(), cv::Mat(), cv::Mat(), {}),
                   InvalidArgumentError,
                   "UnwrapSpatial: empty wrapped phase");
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
                   "flood, quality, multilevel, reliability, goldstein, wls, tiled)");
}

TEST(SpatialTest, MethodTableHasOneRowPerMethodInEnumOrder) {
  const std::span<const SpatialMethodInfo> methods = SpatialMethods();
  ASSERT_EQ(methods.size(), static_cast<size_t>(SpatialMethod::kTiledMultilevel) + 1);
  std::set<std::string> names;
  for (size_t i = 0; i < methods.size(); ++i) {
    EXPECT_EQ(methods[i].method, static_cast<SpatialMethod>(i));
    EXPECT_EQ(&GetSpatialMethodInfo(methods[i].method), &methods[i]);
    EXPECT_TRUE(names.insert(methods[i].name).second) << methods[i].name;
  }
  EXPECT_EQ(AllSpatialMethods().size(), methods.size());
  EXPECT_STREQ(ToString(static_cast<SpatialMethod>(99)), "unknown");
  EXPECT_THROW_MSG(GetSpatialMethodInfo(static_cast<SpatialMethod>(99)),
                   InvalidArgumentError,
                   "GetSpatialMethodInfo: method = 99 is not a SpatialMethod");
  SpatialUnwrapOptions options;
  options.method = static_cast<SpatialMethod>(99);
  EXPECT_THROW_MSG(UnwrapSpatial(cv::Mat_<float>(4, 5, 0.0f), cv::Mat(), cv::Mat(), options),
                   InvalidArgumentError,
                   "UnwrapSpatial: invalid options: method = 99 is not a SpatialMethod");
  EXPECT_THROW_MSG(UnwrapSpatial(cv::Mat(), cv::Mat(), cv::Mat(), options),
                   InvalidArgumentError,
                   "UnwrapSpatial: empty wrapped phase");
}

TEST(SpatialTest, MethodsWhoseRowSaysTheyIgnoreQualityGiveTheSameBitsWithOne) {
  const cv::Mat_<float> truth = Peaks(96, 128, 20.0);
  std::mt19937_64 rng = testing::TestRng();
  const cv::Mat_<float> wrapped = WrapMap(truth, 0.6, &rng);
  cv::Mat_<float> quality(wrapped.size());
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int i = 0; i < static_cast<int>(quality.total()); ++i) quality(i) = u(rng);
  int ignoring = 0;
  for (const SpatialMethodInfo& info : SpatialMethods()) {
    if (info.uses_quality) continue;
    ++ignoring;
    SpatialUnwrapOptions options;
    options.method = info.method;
    const SpatialUnwrapResult with = UnwrapSpatial(wrapped, cv::Mat(), quality, options);
    const SpatialUnwrapResult without = UnwrapSpatial(wrapped, cv::Mat(), cv::Mat(), options);
    EXPECT_TRUE(SameBits(with.phase, without.phase)) << info.name;
    EXPECT_TRUE(SameBits(with.labels, without.labels)) << info.name;
  }
  EXPECT_EQ(ignoring, 2);  // scanline and reliability sorting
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
      ramp(y, x) = static_cast<float>(WrapAngle(1.3 * x - 0.7 * y));
      bowl(y, x) = static_cast<float>(WrapAngle(0.1 * (x * x)));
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
    wrapped(y, 20) = static_cast<float>(WrapAngle(truth(y, 20) + kPi));  // as wrong as can be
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
  options.band_rows = 0;
  EXPECT_THROW_MSG(UnwrapSpatial(w, cv::Mat(), cv::Mat(), options),
                   InvalidArgumentError,
                   "band_rows = 0, expected >= 1");
  options = {};
  options.method = SpatialMethod::kTiledMultilevel;
  options.quality_levels = 254;
  EXPECT_THROW_MSG(UnwrapSpatial(w, cv::Mat(), cv::Mat(), options),
                   InvalidArgumentError,
                   "quality_levels = 254, expected <= 253 for tiled");
  options = {};
  options.method = static_cast<SpatialMethod>(99);
  std::string why;
  EXPECT_FALSE(options.IsValid(&why));
  EXPECT_EQ(why, "method = 99 is not a SpatialMethod");
}

TEST(SpatialTest, MultilevelGoesAroundTheEndOfAStep) {
  // A ramp with a step of 1.5π (then 3π) along the left half of the middle row that ends at the
  // centre (bench/unwrap_peers.py's step cell): the wrapped phase is continuous everywhere but
  // across the step, so a path around its end gets every pixel right and one across it gets
  // pixels wrong. Pixels beside the step are the least reliable; multilevel decides each from
  // the quality-weighted vote of its unwrapped neighbours, i.e. from its reliable side (the
  // first neighbour to reach it, the earlier rule, lost 1-2 pixels per noisy map here). Noise
  // σ = 0.2 rad still moves the two residues of the step's end by a pixel now and then, which
  // costs any path the kStepEndPixels pixels touching them: reliability sorting (Herráez et
  // al., the benchmark's peer) loses as many; multilevel must lose no more than it in total.
  constexpr int kSize = 64, kMaps = 6;
  constexpr long kStepEndPixels = 2;
  std::mt19937_64 rng = testing::TestRng();
  for (const double height : {1.5 * kPi, 3.0 * kPi}) {
    long multilevel_total = 0, reliability_total = 0;
    for (int map = 0; map < kMaps; ++map) {
      const cv::Mat_<float> truth = StepEndMap(kSize, height);
      const cv::Mat_<float> wrapped = WrapMap(truth, 0.2, &rng);
      auto wrong = [&](SpatialMethod method) {
        SpatialUnwrapOptions options;
        options.method = method;
        const Score score =
            ScoreResult(UnwrapSpatial(wrapped, cv::Mat(), cv::Mat(), options), truth, wrapped);
        EXPECT_LE(score.max_congruence_error, kCongruenceTolerance);
        return std::lround((1.0 - score.correct) * kSize * kSize);
      };
      const long multilevel = wrong(SpatialMethod::kMultilevelQualityGuided);
      EXPECT_LE(multilevel, kStepEndPixels) << "step " << height / kPi << "π, map " << map;
      multilevel_total += multilevel;
      reliability_total += wrong(SpatialMethod::kReliabilitySorting);
    }
    std::cout << "step " << height / kPi << "π: " << multilevel_total
              << " wrong pixels (multilevel), " << reliability_total << " (reliability) in "
              << kMaps << " maps\n";
    EXPECT_LE(multilevel_total, reliability_total) << "step " << height / kPi << "π";
  }
}

// Oracle: the fast paths of UnwrapSpatial (flood, quality, multilevel, reliability) against the
// reference implementation, on random maps with holes, islands, speckle (many tiny regions),
// NaNs, a caller's quality with non-finite values, and the options that change the paths.
// Both decide the same orders from the same float arithmetic, so the outputs must be equal
// bit for bit (NaN where invalid in both), as must the labels, regions and residue counts.
struct OracleCase {
  cv::Mat_<float> wrapped, quality;
  cv::Mat_<uint8_t> valid;
};

OracleCase RandomCase(int rows, int cols, double noise_rad, bool speckle, std::mt19937_64* rng) {
  OracleCase c;
  const cv::Mat_<float> truth = Peaks(rows, cols, 30.0);
  c.wrapped = WrapMap(truth, noise_rad, rng);
  c.valid = cv::Mat_<uint8_t>(rows, cols, uint8_t{1});
  // Holes (discs of radius 2..9) and an island (a disc inside a cut-out ring of radius 11..13).
  std::uniform_int_distribution<int> ry(0, rows - 1), rx(0, cols - 1), rr(2, 9);
  auto ring = [&](int cx, int cy, double r0, double r1) {
    for (int y = 0; y < rows; ++y)
      for (int x = 0; x < cols; ++x)
        if (const double r = std::hypot(x - cx, y - cy); r >= r0 && r <= r1) c.valid(y, x) = 0;
  };
  for (int k = 0; k < 6; ++k) {
    const int cx = rx(*rng), cy = ry(*rng);
    ring(cx, cy, 0.0, rr(*rng));
  }
  ring(cols / 3, rows / 2, 11.0, 13.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < rows * cols; ++i) {
    if (speckle && u(*rng) < 0.3) c.valid(i) = 0;
    if (u(*rng) < 0.002) c.wrapped(i) = std::numeric_limits<float>::quiet_NaN();
  }
  c.quality.create(rows, cols);
  for (int i = 0; i < rows * cols; ++i) {
    const double v = u(*rng);
    // Coarse values (ties between pixels) and a few non-finite ones.
    c.quality(i) = v < 0.01 ? std::numeric_limits<float>::infinity()
                            : static_cast<float>(std::floor(v * 16.0));
  }
  return c;
}

TEST(SpatialTest, FastPathsDecideEveryPixelAsTheReference) {
  std::mt19937_64 rng = testing::TestRng();
  int cases = 0;
  for (const double noise : {0.0, 0.4, 1.0}) {
    for (const bool speckle : {false, true}) {
      for (const cv::Size size : {cv::Size(67, 41), cv::Size(1, 30), cv::Size(130, 97)}) {
        const OracleCase c = RandomCase(size.height, size.width, noise, speckle, &rng);
        for (const SpatialMethod method : {SpatialMethod::kFloodFill,
                                           SpatialMethod::kQualityGuided,
                                           SpatialMethod::kMultilevelQualityGuided,
                                           SpatialMethod::kReliabilitySorting}) {
          for (const bool with_quality : {false, true}) {
            for (const int min_region : {1, 15}) {
              SpatialUnwrapOptions options;
              options.method = method;
              options.min_region_pixels = min_region;
              options.quality_levels = with_quality ? 5 : 8;
              const cv::Mat q = with_quality ? cv::Mat(c.quality) : cv::Mat();
              const SpatialUnwrapResult fast = UnwrapSpatial(c.wrapped, c.valid, q, options);
              const SpatialUnwrapResult ref =
                  internal::UnwrapSpatialReference(c.wrapped, c.valid, q, options);
              const std::string what =
                  std::string(ToString(method)) + " noise " + std::to_string(noise) +
                  (speckle ? " speckle" : "") + (with_quality ? " quality" : "") + " min " +
                  std::to_string(min_region) + " size " + std::to_string(size.width) + "x" +
                  std::to_string(size.height);
              EXPECT_TRUE(SameBits(fast.phase, ref.phase)) << what;
              EXPECT_TRUE(SameBits(fast.valid, ref.valid)) << what;
              EXPECT_TRUE(SameBits(fast.labels, ref.labels)) << what;
              EXPECT_EQ(fast.regions, ref.regions) << what;
              EXPECT_EQ(fast.residues, ref.residues) << what;
              ++cases;
            }
          }
        }
      }
    }
  }
  EXPECT_EQ(cases, 3 * 2 * 3 * 4 * 2 * 2);
}

// Tiled multilevel against multilevel on the oracle's random maps (holes, an island, speckle,
// NaNs, a caller's quality with ties and non-finite values, min_region_pixels > 1).
TEST(SpatialTest, TiledWithOneBandIsMultilevelBitForBit) {
  // One band (band_rows >= rows): one growth per region from its best pixel, as multilevel's,
  // and no seam: the same decisions, bit for bit.
  std::mt19937_64 rng = testing::TestRng();
  for (const double noise : {0.0, 0.4, 1.0}) {
    for (const bool speckle : {false, true}) {
      for (const cv::Size size : {cv::Size(67, 41), cv::Size(1, 30), cv::Size(130, 97)}) {
        const OracleCase c = RandomCase(size.height, size.width, noise, speckle, &rng);
        for (const bool with_quality : {false, true}) {
          for (const int min_region : {1, 15}) {
            SpatialUnwrapOptions options;
            options.method = SpatialMethod::kMultilevelQualityGuided;
            options.min_region_pixels = min_region;
            options.quality_levels = with_quality ? 5 : 8;
            const cv::Mat q = with_quality ? cv::Mat(c.quality) : cv::Mat();
            const SpatialUnwrapResult multilevel = UnwrapSpatial(c.wrapped, c.valid, q, options);
            options.method = SpatialMethod::kTiledMultilevel;
            options.band_rows = size.height;
            const SpatialUnwrapResult tiled = UnwrapSpatial(c.wrapped, c.valid, q, options);
            const std::string what =
                "noise " + std::to_string(noise) + (speckle ? " speckle" : "") +
                (with_quality ? " quality" : "") + " min " + std::to_string(min_region) + " size " +
                std::to_string(size.width) + "x" + std::to_string(size.height);
            EXPECT_TRUE(SameBits(tiled.phase, multilevel.phase)) << what;
            EXPECT_TRUE(SameBits(tiled.valid, multilevel.valid)) << what;
            EXPECT_TRUE(SameBits(tiled.labels, multilevel.labels)) << what;
            EXPECT_EQ(tiled.regions, multilevel.regions) << what;
            EXPECT_EQ(tiled.residues, multilevel.residues) << what;
          }
        }
      }
    }
  }
}

// Wrong pixels of an unwrapped map against the truth, one offset per region (its most common
// order), and the largest congruence error.
long WrongPixels(const SpatialUnwrapResult& r,
                 const cv::Mat_<float>& truth,
                 const cv::Mat_<float>& wrapped,
                 double* congruence) {
  const Score s = ScoreResult(r, truth, wrapped);
  *congruence = std::max(*congruence, s.max_congruence_error);
  return std::lround((1.0 - s.correct) * static_cast<double>(s.valid));
}

TEST(SpatialTest, TiledKeepsTheRegionsAndIsAsRobustAsMultilevel) {
  // Bands of 24..64 rows: every map has 1..3 seams crossing the holes, the island's ring and
  // (with speckle) hundreds of tiny regions, so regions are split into many pieces that only
  // the seam joins reconnect. Laws, with the default quality and with the caller's: the
  // regions, labels and mask are multilevel's exactly (the 4-connected components, numbered in
  // raster order: nothing crosses an invalid pixel); ψ ≡ φ; NaN outside the mask; noise-free
  // maps are exact. Robustness, with the default quality (the second-difference reliability;
  // the caller's quality here is random, unrelated to the noise, and misleads both methods:
  // multilevel loses up to 2878 pixels of a map with it at 0.4 rad): over all maps of a noise
  // level, tiled gets at most kSlack more pixels wrong than multilevel (measured: 0 and 0
  // at 0 rad, 101 and 100 at 0.4 rad; at 1.0 rad, where ~10 % of the loops are residues, the
  // bands disagree in the rows they share and tiled falls back to multilevel: equal).
  constexpr double kSlack = 0.001;  // of the valid pixels
  std::mt19937_64 rng = testing::TestRng();
  for (const double noise : {0.0, 0.4, 1.0}) {
    long multilevel_wrong = 0, tiled_wrong = 0, valid = 0;
    double congruence = 0.0;
    for (int map = 0; map < 6; ++map) {
      for (const bool speckle : {false, true}) {
        const cv::Size size = map % 2 == 0 ? cv::Size(130, 97) : cv::Size(160, 128);
        const cv::Mat_<float> truth = Peaks(size.height, size.width, 30.0);
        const OracleCase c = RandomCase(size.height, size.width, noise, speckle, &rng);
        for (const bool with_quality : {false, true}) {
          SpatialUnwrapOptions options;
          options.method = SpatialMethod::kMultilevelQualityGuided;
          const cv::Mat q = with_quality ? cv::Mat(c.quality) : cv::Mat();
          const SpatialUnwrapResult multilevel = UnwrapSpatial(c.wrapped, c.valid, q, options);
          options.method = SpatialMethod::kTiledMultilevel;
          options.band_rows = 24 + 8 * map;
          const SpatialUnwrapResult tiled = UnwrapSpatial(c.wrapped, c.valid, q, options);
          const std::string what = "noise " + std::to_string(noise) + " map " +
                                   std::to_string(map) + (speckle ? " speckle" : "") +
                                   (with_quality ? " quality" : "");
          EXPECT_TRUE(SameBits(tiled.valid, multilevel.valid)) << what;
          EXPECT_TRUE(SameBits(tiled.labels, multilevel.labels)) << what;
          EXPECT_EQ(tiled.regions, multilevel.regions) << what;
          EXPECT_EQ(tiled.residues, multilevel.residues) << what;
          for (int i = 0; i < static_cast<int>(tiled.phase.total()); ++i) {
            if (!tiled.valid(i)) {
              EXPECT_TRUE(std::isnan(tiled.phase(i))) << what;
            }
          }
          const long m = WrongPixels(multilevel, truth, c.wrapped, &congruence);
          const long t = WrongPixels(tiled, truth, c.wrapped, &congruence);
          if (noise == 0.0) {
            EXPECT_EQ(m, 0) << what;
            EXPECT_EQ(t, 0) << what;
          }
          if (!with_quality) {
            multilevel_wrong += m;
            tiled_wrong += t;
            valid += cv::countNonZero(tiled.valid);
          }
        }
      }
    }
    std::cout << "noise " << noise << ": wrong pixels multilevel " << multilevel_wrong << ", tiled "
              << tiled_wrong << " of " << valid << "\n";
    EXPECT_LE(congruence, kCongruenceTolerance);
    EXPECT_LE(tiled_wrong, multilevel_wrong + std::lround(kSlack * valid)) << "noise " << noise;
  }
}

TEST(SpatialTest, TiledSeamsAvoidAStep) {
  // The step of MultilevelGoesAroundTheEndOfAStep lies between rows 31 and 32 of a 64×64 map:
  // with bands of 32 rows the nominal seam is the step itself, whose left half (the step) and
  // right half (continuous) vote for different offsets. The seam moves to a row of higher
  // quality (the step's rows are the least reliable) and the map is unwrapped as by
  // multilevel: at most kStepEndPixels wrong per map (the pixels touching the step's end).
  constexpr int kSize = 64, kMaps = 6;
  constexpr long kStepEndPixels = 2;
  std::mt19937_64 rng = testing::TestRng();
  for (const double height : {1.5 * kPi, 3.0 * kPi}) {
    for (int map = 0; map < kMaps; ++map) {
      const cv::Mat_<float> truth = StepEndMap(kSize, height);
      const cv::Mat_<float> wrapped = WrapMap(truth, 0.2, &rng);
      SpatialUnwrapOptions options;
      options.method = SpatialMethod::kTiledMultilevel;
      options.band_rows = kSize / 2;
      double congruence = 0.0;
      const long wrong = WrongPixels(
          UnwrapSpatial(wrapped, cv::Mat(), cv::Mat(), options), truth, wrapped, &congruence);
      EXPECT_LE(wrong, kStepEndPixels) << "step " << height / kPi << "π, map " << map;
      EXPECT_LE(congruence, kCongruenceTolerance);
    }
  }
}

TEST(SpatialTest, TiledFallsBackToMultilevelWhereTheBandsDisagree) {
  // At 1.0 rad of noise (~10 % of the loops are residues) neighbouring bands unwrap some pixels
  // they share differently: the map is then unwrapped by multilevel, bit for bit. A noise-free
  // map with holes has no disagreement: tiled's own result, exact.
  std::mt19937_64 rng = testing::TestRng();
  const OracleCase noisy = RandomCase(160, 130, 1.0, false, &rng);
  SpatialUnwrapOptions options;
  options.method = SpatialMethod::kMultilevelQualityGuided;
  const SpatialUnwrapResult multilevel =
      UnwrapSpatial(noisy.wrapped, noisy.valid, cv::Mat(), options);
  options.method = SpatialMethod::kTiledMultilevel;
  options.band_rows = 32;
  const SpatialUnwrapResult tiled = UnwrapSpatial(noisy.wrapped, noisy.valid, cv::Mat(), options);
  EXPECT_TRUE(SameBits(tiled.phase, multilevel.phase));
  EXPECT_TRUE(SameBits(tiled.labels, multilevel.labels));
}

TEST(SpatialTest, TiledDoesNotDependOnTheThreadCount) {
  // The bands depend on the map and band_rows only; each band is grown by one thread and the
  // joins are made serially: one thread or all give the same bits.
  std::mt19937_64 rng = testing::TestRng();
  const OracleCase c = RandomCase(256, 200, 0.3, false, &rng);
  SpatialUnwrapOptions options;
  options.method = SpatialMethod::kTiledMultilevel;
  options.band_rows = 16;
  const SpatialUnwrapResult all = UnwrapSpatial(c.wrapped, c.valid, cv::Mat(), options);
  SpatialUnwrapResult one;
  {
    tbb::global_control serial(tbb::global_control::max_allowed_parallelism, 1);
    one = UnwrapSpatial(c.wrapped, c.valid, cv::Mat(), options);
  }
  EXPECT_TRUE(SameBits(all.phase, one.phase));
  EXPECT_TRUE(SameBits(all.labels, one.labels));
  EXPECT_EQ(all.regions, one.regions);
}

TEST(SpatialTest, EmptyMaskGivesNoRegions) {
  const SpatialUnwrapResult r = UnwrapSpatial(
      cv::Mat_<float>(6, 6, 0.0f), cv::Mat_<uint8_t>(6, 6, uint8_t{0}), cv::Mat(), {});
  EXPECT_EQ(r.regions, 0);
  EXPECT_EQ(cv::countNonZero(r.valid), 0);
}

}  // namespace
}  // namespace fringe
