#include "fringe/mesh/outliers.h"

#include "fringe/core/error.h"
#include "fringe/mesh/mesh_test_util.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <random>

namespace fringe {
namespace {

using ::testing::ThrowsMessage;

SurfaceMesh Line(std::initializer_list<float> xs) {
  SurfaceMesh cloud;
  for (float x : xs) cloud.vertices.emplace_back(x, 0.0f, 0.0f);
  return cloud;
}

std::vector<std::uint8_t> Inliers(const SurfaceMesh& cloud, const OutlierOptions& options) {
  return FindInliers(cloud, options);
}

TEST(OutlierTest, CloudTestsFollowOpenThreeDsDefinitions) {
  // Statistical with k = 2: the point counts as its own nearest neighbour, so the mean
  // distances of 0, 1, 3, 3.2, 10 are 0.5, 0.5, 0.1, 0.1, 3.4 (mean 0.92): a tiny std ratio
  // keeps the first four.
  OutlierOptions statistical;
  statistical.k = 2;
  statistical.std_ratio = 1e-9;
  EXPECT_EQ(Inliers(Line({0, 1, 3, 3.2f, 10}), statistical),
            (std::vector<std::uint8_t>{1, 1, 1, 1, 0}));
  // Radius 1.5 with 2 neighbours required: only the middle point of 0, 1, 2 has two others.
  OutlierOptions radius;
  radius.method = OutlierMethod::kRadius;
  radius.radius_mm = 1.5;
  radius.min_neighbours = 2;
  EXPECT_EQ(Inliers(Line({0, 1, 2, 10}), radius), (std::vector<std::uint8_t>{0, 1, 0, 0}));
  radius.min_neighbours = 1;
  EXPECT_EQ(Inliers(Line({0, 1, 2, 10}), radius), (std::vector<std::uint8_t>{1, 1, 1, 0}));
  // Range: box and depth window.
  OutlierOptions range;
  range.method = OutlierMethod::kRange;
  range.box = Eigen::AlignedBox3f(Eigen::Vector3f(-1, -1, -1), Eigen::Vector3f(2.5f, 1, 1));
  EXPECT_EQ(Inliers(Line({0, 1, 3, -2}), range), (std::vector<std::uint8_t>{1, 1, 0, 0}));
  SurfaceMesh depths;
  depths.vertices = {{0, 0, 100}, {0, 0, 200}, {0, 0, 300}};
  range.box.setEmpty();
  range.min_depth_mm = 150;
  range.max_depth_mm = 250;
  EXPECT_EQ(Inliers(depths, range), (std::vector<std::uint8_t>{0, 1, 0}));
}

// A noisy plane scan at 300 mm with outliers displaced along their rays by 2..20 mm:
// what the statistical and radius tests are tuned for.
struct NoisyScan {
  OrganizedMap map;
  cv::Mat is_outlier;  // CV_8UC1
  long outliers = 0;
};
NoisyScan MakeNoisyScan(double fraction, unsigned seed) {
  constexpr int kW = 320, kH = 240;
  NoisyScan scan;
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.0f, 0.02f);  // 20 µm depth noise
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  scan.map = mesh_test::MapOf(kW, kH, 800.0f, [&](float, float) { return 300.0f + noise(rng); });
  scan.is_outlier = cv::Mat(kH, kW, CV_8UC1, cv::Scalar(0));
  for (int r = 0; r < kH; ++r) {
    for (int c = 0; c < kW; ++c) {
      if (u(rng) >= fraction) continue;
      cv::Vec3f& p = scan.map.xyz.at<cv::Vec3f>(r, c);
      const float offset = (2.0f + 18.0f * u(rng)) * (u(rng) < 0.5f ? -1.0f : 1.0f);
      p *= (p[2] + offset) / p[2];
      scan.is_outlier.at<std::uint8_t>(r, c) = 1;
      ++scan.outliers;
    }
  }
  return scan;
}

struct Score {
  double recall = 0;         // outliers removed / outliers
  double false_removal = 0;  // true points removed / true points
};
Score ScoreOf(const cv::Mat& inlier, const cv::Mat& is_outlier) {
  long found = 0, outliers = 0, wrong = 0, good = 0;
  for (int r = 0; r < inlier.rows; ++r) {
    for (int c = 0; c < inlier.cols; ++c) {
      const bool out = is_outlier.at<std::uint8_t>(r, c) != 0;
      const bool removed = inlier.at<std::uint8_t>(r, c) == 0;
      outliers += out;
      found += out && removed;
      good += !out;
      wrong += !out && removed;
    }
  }
  return {outliers > 0 ? static_cast<double>(found) / outliers : 1.0,
          static_cast<double>(wrong) / good};
}

// The targets at the documented settings: recall >= 99 %, false removal <= 0.1 %,
// for 1 % and 0.1 % outliers, with the tree (cloud) and the pixel-window (organized) tests.
// Statistical k = 20, std = 0.5: a true point's mean distance to its 20 nearest (itself
// included) is ~0.6 mm with a spread under 1 %; the outliers (mean distance 2..20 mm) are
// what makes the global std (≈ sqrt(fraction) × 11 mm), so mean + 2 std would reach 3 mm at
// 1 % and miss the nearest outliers; 0.5 std keeps the threshold under 1.5 mm at 1 %.
// Radius 1.5 mm with 8 neighbours: a true point has ~45 within 1.5 mm (4 footprints),
// an outlier 2 mm off has none.
class OutlierTargetTest : public ::testing::TestWithParam<double> {};

TEST_P(OutlierTargetTest, RecallAndFalseRemovalMeetTheTargets) {
  const NoisyScan scan = MakeNoisyScan(GetParam(), static_cast<unsigned>(GetParam() * 1e6));
  ASSERT_GT(scan.outliers, 0);
  OutlierOptions statistical;
  statistical.k = 20;
  statistical.std_ratio = 0.5;
  OutlierOptions radius;
  radius.method = OutlierMethod::kRadius;
  radius.radius_mm = 1.5;
  radius.min_neighbours = 8;
  for (const OutlierOptions& options : {statistical, radius}) {
    SCOPED_TRACE(std::string(OutlierMethodName(options.method)));
    OutlierSummary summary;
    const cv::Mat organized = FindOrganizedInliers(scan.map, options, &summary);
    const Score o = ScoreOf(organized, scan.is_outlier);
    EXPECT_GE(o.recall, 0.99);
    EXPECT_LE(o.false_removal, 0.001);

    const SurfaceMesh cloud = OrganizedMapToCloud(scan.map);
    const std::vector<std::uint8_t> tree = FindInliers(cloud, options);
    cv::Mat tree_map(scan.map.xyz.size(), CV_8UC1, cv::Scalar(0));
    for (std::size_t v = 0; v < cloud.VertexCount(); ++v) {
      tree_map.at<std::uint8_t>(cloud.pixels[v].y(), cloud.pixels[v].x()) = tree[v];
    }
    const Score t = ScoreOf(tree_map, scan.is_outlier);
    EXPECT_GE(t.recall, 0.99);
    EXPECT_LE(t.false_removal, 0.001);
    // The two agree on all but a handful of points.
    EXPECT_LE(cv::countNonZero(tree_map != organized), 0.001 * cloud.VertexCount());
  }
}
INSTANTIATE_TEST_SUITE_P(Fractions, OutlierTargetTest, ::testing::Values(0.01, 0.001));

TEST(OutlierTest, RemovingFromAMapClearsValidityAndXyz) {
  NoisyScan scan = MakeNoisyScan(0.01, 7);
  OutlierSummary summary;
  RemoveOrganizedOutliers(&scan.map, {}, &summary);
  EXPECT_GT(summary.removed, 0);
  EXPECT_EQ(cv::countNonZero(scan.map.valid), summary.tested - summary.removed);
  EXPECT_GT(summary.threshold_mm, 0.0);
  for (int r = 0; r < scan.map.xyz.rows; ++r) {
    for (int c = 0; c < scan.map.xyz.cols; ++c) {
      if (scan.map.valid.at<std::uint8_t>(r, c) == 0) {
        ASSERT_TRUE(std::isnan(scan.map.xyz.at<cv::Vec3f>(r, c)[2]));
      }
    }
  }
}

TEST(OutlierTest, BadOptionsAndInputsNameTheProblem) {
  const SurfaceMesh cloud = Line({0, 1, 2});
  OutlierOptions options;
  options.k = 1;
  EXPECT_THAT(
      [&] { FindInliers(cloud, options); },
      ThrowsMessage<InvalidArgumentError>("outlier removal: statistical: k must be >= 2, got 1"));
  options = {};
  options.method = OutlierMethod::kRadius;
  EXPECT_THAT([&] { FindInliers(cloud, options); },
              ThrowsMessage<InvalidArgumentError>(
                  "outlier removal: radius: radius_mm must be > 0, got 0.000000"));
  options = {};
  options.window_px = 9;
  EXPECT_THAT(
      [&] { FindInliers(cloud, options); },
      ThrowsMessage<InvalidArgumentError>("outlier removal: window_px must be in [0, 8], got 9"));
  EXPECT_THAT([&] { FindInliers(SurfaceMesh{}, OutlierOptions{}); },
              ThrowsMessage<InvalidArgumentError>("outlier removal: no vertices"));
  SurfaceMesh nan_cloud = Line({0, NAN});
  EXPECT_THAT([&] { FindInliers(nan_cloud, OutlierOptions{}); },
              ThrowsMessage<InvalidArgumentError>(
                  ::testing::StartsWith("outlier removal: vertices[1] is not finite")));
  EXPECT_THAT([] { ParseOutlierMethod("gauss"); },
              ThrowsMessage<InvalidArgumentError>(
                  "unknown outlier method \"gauss\" (expected one of range, statistical, radius)"));
}

}  // namespace
}  // namespace fringe
