#include "fringe/pattern/pattern_set.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

namespace fringe {
namespace {

TEST(PatternSetTest, SinusoidsThenGrayPerAxisThenFlats) {
  PatternSetOptions options;
  options.axes = {Axis::kX, Axis::kY};
  options.periods = {1, 16};
  options.steps = 3;
  options.gray_bits = -1;  // complementary to 16 periods: 5 bits
  options.gray_inverted = true;
  options.flats = true;
  const std::vector<PatternSpec> set = MakePatternSet(options);
  ASSERT_EQ(set.size(), 2u * (2 * 3 + 2 * 5) + 2);
  EXPECT_EQ(set[0].kind, PatternKind::kSinusoid);
  EXPECT_EQ(set[0].periods, 1);
  EXPECT_EQ(set[3].periods, 16);
  EXPECT_EQ(set[6].kind, PatternKind::kGray);
  EXPECT_EQ(set[6].bits, 5);
  EXPECT_FALSE(set[6].inverted);
  EXPECT_TRUE(set[7].inverted);
  EXPECT_EQ(set[16].axis, Axis::kY);
  EXPECT_EQ(set[32].kind, PatternKind::kFlat);
  EXPECT_EQ(set[32].level, 1.0);
  EXPECT_EQ(set[33].level, 0.0);
  for (const PatternSpec& p : set) {
    std::string why;
    EXPECT_TRUE(p.IsValid(&why)) << why;
  }
}

TEST(PatternSetTest, BadOptionsAndLists) {
  PatternSetOptions options;
  options.steps = 2;
  EXPECT_THROW_MSG(MakePatternSet(options), InvalidArgumentError, "steps: at least 3 phase shifts");
  options = {};
  options.periods = {};
  EXPECT_THROW_MSG(MakePatternSet(options), InvalidArgumentError, "periods");
  options = {};
  options.gray_bits = -1;
  options.periods = {1, 12};  // 2·12 is not a power of two
  EXPECT_THROW(MakePatternSet(options), InvalidArgumentError);
  EXPECT_EQ(ParsePeriodsList("1,8,64", "--periods"), (std::vector<double>{1, 8, 64}));
  EXPECT_EQ(ParsePeriodsList("0.5,6.5", "--periods"), (std::vector<double>{0.5, 6.5}));
  EXPECT_THROW_MSG(ParsePeriodsList("1,x", "--periods"),
                   InvalidArgumentError,
                   "--periods: \"x\" is not a number");
  EXPECT_EQ(ParseNumberList("0.1,-2,0", "--velocity"), (std::vector<double>{0.1, -2, 0}));
  EXPECT_THROW_MSG(ParseNumberList("1,,2", "--velocity"), InvalidArgumentError, "not a number");
  EXPECT_THROW_MSG(ParsePeriodsList("1,-2", "--periods"), InvalidArgumentError, "\"-2\"");
  EXPECT_THROW_MSG(ParsePeriodsList("8,", "--periods"), InvalidArgumentError, "empty entry");
  EXPECT_THROW_MSG(ParsePeriodsList("", "--periods"), InvalidArgumentError, "empty list");
}

}  // namespace
}  // namespace fringe
