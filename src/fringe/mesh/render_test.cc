#include "fringe/mesh/render.h"

#include "fringe/core/error.h"
#include "fringe/mesh/mesh_test_util.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <cstdlib>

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
  if (const char* dir = std::getenv("FRINGE_FIGURE_DIR")) {
    cv::imwrite(std::string(dir) + "/deviation_views.png", image);
  }
  EXPECT_THAT([&] { RenderDeviationViews(sphere, std::span(values).first(3), options); },
              ThrowsMessage<InvalidArgumentError>(
                  "render: 3 values for " + std::to_string(sphere.vertices.size()) + " vertices"));
  options.panel_px = 10;
  EXPECT_THAT([&] { RenderDeviationViews(sphere, values, options); },
              ThrowsMessage<InvalidArgumentError>("render: panel_px must be >= 64, got 10"));
}

// The tolerance palette: green inside ±tolerance, warm colours above, cold below, the end
// colours beyond ±range, grey for NaN.
TEST(RenderTest, TolerancePaletteIsGreenWithinToleranceWarmAboveColdBelow) {
  DeviationColorScale scale;
  scale.palette = DeviationPalette::kTolerance;
  scale.range_mm = 0.05;
  scale.tolerance_mm = 0.01;
  const auto green = [](const cv::Vec3b& c) { return c[1] > c[0] + 60 && c[1] > c[2] + 60; };
  EXPECT_TRUE(green(scale.Color(0.0)));
  EXPECT_TRUE(green(scale.Color(0.0099)));
  EXPECT_TRUE(green(scale.Color(-0.0099)));
  EXPECT_FALSE(green(scale.Color(0.02)));
  const cv::Vec3b red = scale.Color(0.05), blue = scale.Color(-0.05);
  EXPECT_GT(red[2], red[0] + 100);
  EXPECT_GT(blue[0], blue[2] + 100);
  EXPECT_EQ(scale.Color(0.5), red);  // saturates
  EXPECT_EQ(scale.Color(NAN), cv::Vec3b(150, 150, 150));
  std::string why;
  scale.tolerance_mm = 0.05;
  EXPECT_FALSE(scale.IsValid(&why));
  EXPECT_EQ(why, "tolerance_mm must be in [0, range_mm), got 0.050000");
}

// One view with a draw mask: only the triangles of the sphere's x > 0 half are drawn, so the
// left half of the region keeps its background; the view centre maps to the region's centre.
TEST(RenderTest, DeviationViewDrawsOnlyTheSelectedTriangles) {
  const SurfaceMesh sphere = IcosphereMesh(10.0, 4);
  const std::vector<float> values(sphere.vertices.size(), 0.0f);
  std::vector<std::uint8_t> draw;
  for (const Eigen::Vector3i& t : sphere.triangles) {
    draw.push_back(
        sphere.vertices[t(0)].x() + sphere.vertices[t(1)].x() + sphere.vertices[t(2)].x() > 0.0f);
  }
  cv::Mat image(120, 200, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::Mat roi = image(cv::Rect(40, 10, 100, 100));
  DeviationView view;  // from −z, −y up: +x to the right
  view.px_per_mm = 4.0;
  DeviationColorScale scale;
  scale.range_mm = 1.0;
  DrawDeviationView(sphere, values, scale, view, &roi, draw);
  EXPECT_NE(image.at<cv::Vec3b>(60, 90 + 20), cv::Vec3b(255, 255, 255));  // x = +5 mm
  EXPECT_EQ(image.at<cv::Vec3b>(60, 90 - 20), cv::Vec3b(255, 255, 255));  // x = −5 mm
  EXPECT_EQ(image.at<cv::Vec3b>(60, 20), cv::Vec3b(255, 255, 255));       // outside the ROI
  EXPECT_THAT(
      [&] { DrawDeviationView(sphere, values, scale, view, &roi, std::span(draw).first(2)); },
      ThrowsMessage<InvalidArgumentError>("render: 2 draw flags for " +
                                          std::to_string(sphere.triangles.size()) + " triangles"));
}

}  // namespace
}  // namespace fringe
