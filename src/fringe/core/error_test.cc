#include "fringe/core/error.h"

#include "fringe/core/progress.h"
#include "fringe/core/test_util.h"

#include <vector>

namespace fringe {
namespace {

TEST(ErrorTest, CheckPassesSilently) {
  int evaluated = 0;
  FRINGE_CHECK(++evaluated == 1) << "never shown";
  EXPECT_EQ(evaluated, 1);  // the condition runs exactly once
}

TEST(ErrorTest, CheckMessageNamesContextAndCondition) {
  const int cols = 640;
  EXPECT_THROW_MSG(FRINGE_CHECK_EQ(cols, 1280) << "image 3 (img_003.png): width",
                   InvalidArgumentError,
                   "image 3 (img_003.png): width: expected cols == 1280 (640 vs 1280)");
}

TEST(ErrorTest, ThrowUsesRequestedType) {
  EXPECT_THROW_MSG(FRINGE_THROW(IoError) << "a.png: cannot open", IoError, "a.png: cannot open");
  EXPECT_THROW_MSG(FRINGE_CHECK_AS(FormatError, false) << "k", FormatError, "k: expected false");
}

TEST(ErrorTest, SafeInsideUnbracedIfElse) {
  bool else_taken = false;
  if (false)
    FRINGE_CHECK(false) << "unreachable";
  else
    else_taken = true;
  EXPECT_TRUE(else_taken);
}

TEST(ProgressTest, ReportsStartMonotonicFractionsAndEnd) {
  std::vector<double> seen;
  {
    Progress p([&](std::string_view, double f) { seen.push_back(f); }, "work", 1000);
    for (int i = 0; i < 1000; ++i) p.Advance();
  }
  ASSERT_GE(seen.size(), 3u);
  EXPECT_EQ(seen.front(), 0.0);
  EXPECT_EQ(seen.back(), 1.0);
  for (size_t i = 1; i < seen.size(); ++i) EXPECT_GE(seen[i], seen[i - 1]);
  EXPECT_LE(seen.size(), 102u);  // at most once per percent, plus start and end
}

}  // namespace
}  // namespace fringe
