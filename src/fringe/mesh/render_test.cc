#include "fringe/mesh/render.h"

#include "fringe/core/error.h"
#include "fringe/mesh/mesh_test_util.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace fringe {
namespace {

using mesh_test::IcosphereMesh;
using ::testing::ThrowsMessage;

// A sphere coloured by its x coordinate (±10 mm, range 10 mm): panel 0 (seen from −z, x to
// the right) is blue on the left, white in the middle and red on the right; panel 2 (turned
// 180°) the other way round; the background stays white.
TEST(RenderTest, DeviationViewsShowTheValuesWhereTheyAre) {
  const SurfaceMesh sphere = IcosphereMesh(10.0, 4);
  std::vector<float> values;
  for (const Eigen::Vector3f& v : sphere.vertices) values.push_back(v.x());
  DeviationRenderOptions options;
  options.range_mm = 10.0;
  options.panel_px = 200;
  const cv::Mat image = RenderDeviationViews(sphere, values, options);
  ASSERT_EQ(image.type(), CV_8UC3);
  EXPECT_EQ(image.rows, 200);
  EXPECT_EQ(image.cols, 4 * 200 + 140);
  const auto red = [&](int x, int y) {
    const cv::Vec3b c = image.at<cv::Vec3b>(y, x);
    return c[2] > c[0] + 40;
  };
  const auto blue = [&](int x, int y) {
    const cv::Vec3b c = image.at<cv::Vec3b>(y, x);
    return c[0] > c[2] + 40;
  };
  // The sphere fills 95 % of each panel: x = 40 and 160 are at ∓0.63 of its radius.
  EXPECT_TRUE(blue(40, 100));         // panel 0, left
  EXPECT_TRUE(red(160, 100));         // panel 0, right
  EXPECT_TRUE(red(400 + 40, 100));    // panel 2, left
  EXPECT_TRUE(blue(400 + 160, 100));  // panel 2, right
  EXPECT_EQ(image.at<cv::Vec3b>(2, 2), cv::Vec3b(255, 255, 255));
  EXPECT_THAT([&] { RenderDeviationViews(sphere, std::span(values).first(3), options); },
              ThrowsMessage<InvalidArgumentError>(
                  "render: 3 values for " + std::to_string(sphere.vertices.size()) + " vertices"));
  options.panel_px = 10;
  EXPECT_THAT([&] { RenderDeviationViews(sphere, values, options); },
              ThrowsMessage<InvalidArgumentError>("render: panel_px must be >= 64, got 10"));
}

}  // namespace
}  // namespace fringe
