#include "fringe/io/preview.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <opencv2/imgcodecs.hpp>

namespace fringe {
namespace {

TEST(PreviewTest, ColoursValidPixelsAndGreysTheRest) {
  cv::Mat_<float> map(10, 20);
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 20; ++x) map(y, x) = static_cast<float>(x);
  map(0, 0) = NAN;
  cv::Mat_<uint8_t> valid(map.size(), uint8_t{1});
  valid(5, 5) = 0;
  const cv::Mat colour = ColorizeMap(map, valid, 0.0, 19.0);
  ASSERT_EQ(colour.type(), CV_8UC3);
  EXPECT_EQ(colour.at<cv::Vec3b>(0, 0), cv::Vec3b(40, 40, 40));  // NaN
  EXPECT_EQ(colour.at<cv::Vec3b>(5, 5), cv::Vec3b(40, 40, 40));  // masked
  // The two ends of the range get the two ends of the colour map, which differ.
  EXPECT_NE(colour.at<cv::Vec3b>(1, 0), colour.at<cv::Vec3b>(1, 19));
  // Same value, same colour.
  EXPECT_EQ(colour.at<cv::Vec3b>(1, 7), colour.at<cv::Vec3b>(9, 7));
}

TEST(PreviewTest, WritesAPngAndReportsUnwritablePaths) {
  const auto dir = testing::TempDir();
  cv::Mat_<float> map(8, 8, 1.0f);
  WriteMapPng(dir / "m.png", map);
  const cv::Mat back = cv::imread((dir / "m.png").string(), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(back.type(), CV_8UC3);
  EXPECT_EQ(back.size(), map.size());
  EXPECT_THROW_MSG(WriteMapPng(dir / "no_such_folder" / "m.png", map), IoError, "m.png");
  EXPECT_THROW_MSG(ColorizeMap(cv::Mat()), InvalidArgumentError, "1-channel map");
}

}  // namespace
}  // namespace fringe
