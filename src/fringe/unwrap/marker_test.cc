// Marker localisation and absolute phase per region, on closed-form images.
#include "fringe/unwrap/marker.h"

#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <cmath>
#include <numbers>
#include <random>

namespace fringe {
namespace {

constexpr double kPi = std::numbers::pi;

// Value of a 2-px marker line centred on `u_m` at continuous projector column u: the fraction
// of the pixel footprint [u - 0.5, u + 0.5] covered by [u_m - 1, u_m + 1] (pattern.h).
double MarkerValue(double u, double u_m) {
  const double lo = std::max(u - 0.5, u_m - kMarkerWidthPx / 2);
  const double hi = std::min(u + 0.5, u_m + kMarkerWidthPx / 2);
  return std::clamp(hi - lo, 0.0, 1.0);
}

// A camera that sees projector column u = scale·x + shear·y + u0 (so the line is slanted) with
// offset A, modulation B varying like an albedo; `periods` fringes over `projector_width`.
struct Synthetic {
  cv::Mat_<float> truth, wrapped, offset, modulation, marker;
  double marker_phase = 0.0;
};

Synthetic MakeSynthetic(int rows, int cols, double u_m, double sigma_dn, std::mt19937_64* rng) {
  const double projector_width = 800.0, periods = 40.0, scale = 1.3, shear = 0.05, u0 = 10.0;
  Synthetic s;
  s.truth.create(rows, cols);
  s.wrapped.create(rows, cols);
  s.offset.create(rows, cols);
  s.modulation.create(rows, cols);
  s.marker.create(rows, cols);
  std::normal_distribution<double> noise(0.0, sigma_dn);
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      const double u = scale * x + shear * y + u0;
      const double albedo = 0.6 + 0.4 * std::sin(0.05 * x + 0.03 * y);
      const double ambient = 20 * albedo, projector = 180 * albedo;
      s.truth(y, x) = static_cast<float>(2 * kPi * periods * u / projector_width);
      s.wrapped(y, x) = static_cast<float>(WrapAngle(s.truth(y, x)));
      s.offset(y, x) = static_cast<float>(ambient + projector / 2);
      s.modulation(y, x) = static_cast<float>(projector / 2);
      s.marker(y, x) = static_cast<float>(ambient + projector * MarkerValue(u, u_m) + noise(*rng));
    }
  }
  s.marker_phase = 2 * kPi * periods * u_m / projector_width;
  return s;
}

TEST(MarkerTest, LocatesTheLineToSubPixelOnEveryRow) {
  std::mt19937_64 rng = testing::TestRng();
  const double u_m = 300.3;
  const Synthetic s = MakeSynthetic(60, 300, u_m, 0.0, &rng);
  const std::vector<MarkerSighting> found =
      LocateMarker(s.marker, s.offset, s.modulation, cv::Mat(), MarkerSearch::kAlongRows);
  ASSERT_EQ(found.size(), 60u);
  double max_error = 0.0, sum2 = 0.0;
  for (const MarkerSighting& p : found) {
    const double x_true = (u_m - 0.05 * p.y - 10.0) / 1.3;
    max_error = std::max(max_error, std::abs(p.x - x_true));
    sum2 += (p.x - x_true) * (p.x - x_true);
  }
  std::cout << "max " << max_error << " px, rms " << std::sqrt(sum2 / found.size()) << " px\n";
  // A centroid of a sampled trapezoid (2-px line, camera pitch 1.3 projector px) is biased by
  // the sampling phase; 0.25 camera px bounds it (measured 0.16) and is far below the half
  // fringe period (~7.7 camera px here) that the order decision tolerates.
  EXPECT_LT(max_error, 0.25);
}

TEST(MarkerTest, AbsolutePhasePerRegionAndUndecidedRegionsInvalid) {
  std::mt19937_64 rng = testing::TestRng();
  const Synthetic s = MakeSynthetic(60, 300, 300.3, 2.0, &rng);
  // The line (u = 300.3) is seen at x ≈ 221..223; an invalid band at x = 240..242 splits the
  // map into a left region that sees it and a right one that does not.
  cv::Mat_<uint8_t> valid(60, 300, uint8_t{1});
  valid.colRange(240, 243).setTo(0);
  const SpatialUnwrapResult relative = UnwrapSpatial(s.wrapped, valid, cv::Mat(), {});
  ASSERT_EQ(relative.regions, 2);
  const std::vector<MarkerSighting> found =
      LocateMarker(s.marker, s.offset, s.modulation, valid, MarkerSearch::kAlongRows);
  const AbsolutePhaseResult a =
      AbsoluteFromMarker(relative, found, MarkerSearch::kAlongRows, s.marker_phase);
  EXPECT_EQ(a.decided_regions, 1);
  const int left = relative.labels(0, 0), right = relative.labels(0, 299);
  EXPECT_EQ(a.votes[left], 60);
  EXPECT_EQ(a.agreeing[left], 60);
  EXPECT_EQ(a.votes[right], 0);
  double max_error = 0.0;
  for (int y = 0; y < 60; ++y) {
    for (int x = 0; x < 300; ++x) {
      if (relative.labels(y, x) == left) {
        ASSERT_TRUE(a.valid(y, x));
        max_error =
            std::max(max_error, std::abs(static_cast<double>(a.phase(y, x)) - s.truth(y, x)));
      } else {
        EXPECT_FALSE(a.valid(y, x));
        EXPECT_TRUE(std::isnan(a.phase(y, x)));
      }
    }
  }
  // Noise-free wrapped phase: ψ + 2πk equals the truth to float rounding at |Φ| <= 40 rad.
  EXPECT_LT(max_error, 1e-4);
}

TEST(MarkerTest, ColumnSearchForAMarkerAlongY) {
  std::mt19937_64 rng = testing::TestRng();
  Synthetic s = MakeSynthetic(60, 300, 300.3, 0.0, &rng);
  // Transpose everything: the line now runs along x and is found per column.
  for (cv::Mat_<float>* m : {&s.truth, &s.wrapped, &s.offset, &s.modulation, &s.marker}) {
    cv::Mat t;
    cv::transpose(*m, t);
    *m = t;
  }
  const SpatialUnwrapResult relative = UnwrapSpatial(s.wrapped, cv::Mat(), cv::Mat(), {});
  const std::vector<MarkerSighting> found =
      LocateMarker(s.marker, s.offset, s.modulation, cv::Mat(), MarkerSearch::kAlongColumns);
  ASSERT_EQ(found.size(), 60u);
  const AbsolutePhaseResult a =
      AbsoluteFromMarker(relative, found, MarkerSearch::kAlongColumns, s.marker_phase);
  ASSERT_EQ(a.decided_regions, 1);
  EXPECT_NEAR(a.phase(30, 100), s.truth(30, 100), 1e-4);
}

TEST(MarkerTest, ReferencePhaseGivesTheOrderDespiteDepthVariation) {
  std::mt19937_64 rng = testing::TestRng();
  const Synthetic s = MakeSynthetic(40, 80, 60.0, 0.0, &rng);
  // Reference = truth + a bump of up to 2.5 rad over a quarter of the pixels (an object
  // standing on the reference plane): those vote wrong, the majority does not.
  cv::Mat_<float> reference = s.truth.clone();
  reference(cv::Rect(0, 0, 40, 20)) += 2.5f;
  const SpatialUnwrapResult relative = UnwrapSpatial(s.wrapped, cv::Mat(), cv::Mat(), {});
  const AbsolutePhaseResult a = AbsoluteFromReference(relative, reference);
  ASSERT_EQ(a.decided_regions, 1);
  EXPECT_NEAR(a.phase(39, 79), s.truth(39, 79), 1e-4);
  EXPECT_EQ(a.votes[1], 40 * 80);
}

TEST(MarkerTest, BadInputThrowsNamingTheProblem) {
  const cv::Mat_<float> f(4, 5, 1.0f);
  EXPECT_THROW_MSG(LocateMarker(cv::Mat(4, 5, CV_64F), f, f, cv::Mat(), MarkerSearch::kAlongRows),
                   InvalidArgumentError,
                   "marker image must be CV_8UC1, CV_16UC1 or CV_32FC1");
  EXPECT_THROW_MSG(LocateMarker(cv::Mat_<float>(5, 4), f, f, cv::Mat(), MarkerSearch::kAlongRows),
                   InvalidArgumentError,
                   "LocateMarker: marker image is 4x5, offset 5x4, modulation 5x4");
  MarkerOptions options;
  options.min_agreement = 0.5;
  EXPECT_THROW_MSG(LocateMarker(f, f, f, cv::Mat(), MarkerSearch::kAlongRows, options),
                   InvalidArgumentError,
                   "min_agreement = 0.5, expected 0.5 < min_agreement <= 1");
  const SpatialUnwrapResult relative = UnwrapSpatial(f, cv::Mat(), cv::Mat(), {});
  EXPECT_THROW_MSG(AbsoluteFromMarker(relative, {}, MarkerSearch::kAlongRows, NAN),
                   InvalidArgumentError,
                   "marker phase nan, expected a finite value");
  EXPECT_THROW_MSG(AbsoluteFromReference(relative, cv::Mat_<float>(2, 2)),
                   InvalidArgumentError,
                   "reference phase is 2x2, unwrapped phase 5x4");
  EXPECT_THROW_MSG(AbsoluteFromMarker(SpatialUnwrapResult{}, {}, MarkerSearch::kAlongRows, 0.0),
                   InvalidArgumentError,
                   "AbsoluteFromMarker: empty unwrapped phase");
}

}  // namespace
}  // namespace fringe
