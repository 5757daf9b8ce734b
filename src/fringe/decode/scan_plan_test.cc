#include "fringe/decode/scan_plan.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/pattern/pattern_set.h"

#include <algorithm>
#include <cmath>
#include <random>

namespace fringe {
namespace {

std::vector<PatternSpec> Set(std::vector<double> periods,
                             int steps,
                             int gray_bits = 0,
                             bool inverted = false,
                             bool flats = false) {
  PatternSetOptions options;
  options.periods = std::move(periods);
  options.steps = steps;
  options.gray_bits = gray_bits;
  options.gray_inverted = inverted;
  options.flats = flats;
  return MakePatternSet(options);
}

TEST(ScanPlanTest, HierarchicalFromMultiFrequency) {
  const ScanPlan plan = PlanScan(Set({1, 8, 64}, 4));
  ASSERT_EQ(plan.axes.size(), 1u);
  EXPECT_EQ(plan.axes[0].method, UnwrapMethod::kHierarchical);
  ASSERT_EQ(plan.sinusoids.size(), 3u);
  EXPECT_EQ(plan.sinusoids[plan.axes[0].finest_group].periods, 64);
  EXPECT_EQ(plan.Describe(), "x: hierarchical over 4-step x 1, 4-step x 8, 4-step x 64 periods");
}

TEST(ScanPlanTest, AnyImageOrderGivesTheSameGroups) {
  std::vector<PatternSpec> patterns = Set({16, 1}, 3);
  std::mt19937_64 rng = testing::TestRng();
  std::shuffle(patterns.begin(), patterns.end(), rng);
  const ScanPlan plan = PlanScan(patterns);
  ASSERT_EQ(plan.axes.size(), 1u);
  const AxisPlan& axis = plan.axes[0];
  EXPECT_EQ(axis.method, UnwrapMethod::kHierarchical);
  ASSERT_EQ(axis.sinusoid_groups.size(), 2u);
  // Coarse to fine, whatever the file order.
  EXPECT_EQ(plan.sinusoids[axis.sinusoid_groups[0]].periods, 1);
  EXPECT_EQ(plan.sinusoids[axis.sinusoid_groups[1]].periods, 16);
  for (const SinusoidGroup& g : plan.sinusoids) {
    for (size_t k = 0; k < g.images.size(); ++k) {
      EXPECT_EQ(patterns[g.images[k]].shift, g.shifts[k]);
      EXPECT_EQ(patterns[g.images[k]].periods, g.periods);
    }
  }
}

TEST(ScanPlanTest, GrayCodeWhenNoCoarseSinusoid) {
  const ScanPlan plan = PlanScan(Set({32}, 12, -1));
  ASSERT_EQ(plan.axes.size(), 1u);
  EXPECT_EQ(plan.axes[0].method, UnwrapMethod::kGrayCode);
  ASSERT_GE(plan.axes[0].gray_group, 0);
  EXPECT_EQ(plan.grays[plan.axes[0].gray_group].bits, 6);
  EXPECT_TRUE(plan.grays[0].inverted_images.empty());
}

TEST(ScanPlanTest, InvertedGrayAndFlatsAreFound) {
  const ScanPlan plan = PlanScan(Set({16}, 4, 5, true, true));
  ASSERT_EQ(plan.grays.size(), 1u);
  EXPECT_EQ(plan.grays[0].inverted_images.size(), 5u);
  EXPECT_GE(plan.white_image, 0);
  EXPECT_GE(plan.black_image, 0);
}

TEST(ScanPlanTest, MethodCanBeForced) {
  // Both are possible: 1 period present and a Gray code.
  const std::vector<PatternSpec> patterns = Set({1, 16}, 4, -1);
  EXPECT_EQ(PlanScan(patterns).axes[0].method, UnwrapMethod::kHierarchical);
  EXPECT_EQ(PlanScan(patterns, UnwrapMethod::kGrayCode).axes[0].method, UnwrapMethod::kGrayCode);
  EXPECT_THROW_MSG(PlanScan(Set({32}, 4, -1), UnwrapMethod::kHierarchical),
                   InvalidArgumentError,
                   "hierarchical unwrapping asked for");
}

TEST(ScanPlanTest, BothAxes) {
  PatternSetOptions options;
  options.axes = {Axis::kY, Axis::kX};
  options.periods = {1, 8};
  const ScanPlan plan = PlanScan(MakePatternSet(options));
  ASSERT_EQ(plan.axes.size(), 2u);
  EXPECT_EQ(plan.PrimaryAxis().axis, Axis::kX);  // the column is preferred
}

TEST(ScanPlanTest, BadPatternSetsNameWhatIsMissing) {
  EXPECT_THROW_MSG(PlanScan(Set({64}, 4)),
                   InvalidArgumentError,
                   "axis x: 64-period sinusoid needs a sinusoid of at most 1 period or a Gray "
                   "code of >= 6 bits");
  std::vector<PatternSpec> two = {PatternSpec::Sinusoid(Axis::kX, 1, 0),
                                  PatternSpec::Sinusoid(Axis::kX, 1, 2)};
  EXPECT_THROW_MSG(PlanScan(two),
                   InvalidArgumentError,
                   "sinusoid x periods=1 (images 0, 1): at least 3 phase shifts are needed");
  std::vector<PatternSpec> missing_bit = Set({8}, 4, 4);
  missing_bit.pop_back();
  EXPECT_THROW_MSG(PlanScan(missing_bit), InvalidArgumentError, "bit 3 has no image");
  std::vector<PatternSpec> duplicate = Set({8}, 4, 4);
  duplicate.push_back(duplicate.back());
  EXPECT_THROW_MSG(PlanScan(duplicate), InvalidArgumentError, "already given by image");
  EXPECT_THROW_MSG(PlanScan(std::vector<PatternSpec>{PatternSpec::Flat(1)}),
                   InvalidArgumentError,
                   "no sinusoid images");
  EXPECT_THROW_MSG(
      ParseUnwrapMethod("planar"),
      InvalidArgumentError,
      "unknown unwrap method \"planar\" (expected one of auto, hierarchical, gray, spatial)");
}

// One frequency with a marker image: auto picks spatial unwrapping; without the marker the
// error says what is missing; unknown shifts are planned as NaN.
TEST(ScanPlanTest, SingleFrequencyWithMarkerIsSpatial) {
  std::vector<PatternSpec> patterns = Set({16}, 4, 0);
  const std::vector<PatternSpec> no_marker = patterns;
  patterns.push_back(PatternSpec::Marker(Axis::kX, 640));
  const ScanPlan plan = PlanScan(patterns);
  ASSERT_EQ(plan.axes.size(), 1u);
  EXPECT_EQ(plan.axes[0].method, UnwrapMethod::kSpatial);
  ASSERT_EQ(plan.markers.size(), 1u);
  EXPECT_EQ(plan.markers[plan.axes[0].marker].image, 4);
  EXPECT_EQ(plan.markers[0].position, 640);
  EXPECT_NE(plan.Describe().find("spatial over 4-step x 16 periods + marker at u = 640"),
            std::string::npos);
  EXPECT_THROW_MSG(PlanScan(no_marker, UnwrapMethod::kSpatial),
                   InvalidArgumentError,
                   "spatial unwrapping needs a marker image on this axis");
  std::vector<PatternSpec> unknown = Set({1, 8}, 4, 0);
  for (PatternSpec& p : unknown) p.shift_known = false;
  const ScanPlan piezo = PlanScan(unknown);
  EXPECT_FALSE(piezo.sinusoids[0].ShiftsKnown());
  EXPECT_TRUE(std::isnan(piezo.sinusoids[0].shifts[1]));
}

TEST(ScanPlanTest, GrayCodeCoarserThanThePeriodIsRejected) {
  // 3 bits = 8 stripes cannot number 32 periods.
  EXPECT_THROW_MSG(PlanScan(Set({32}, 4, 3)), InvalidArgumentError, "Gray code of >= 5 bits");
}

}  // namespace
}  // namespace fringe
