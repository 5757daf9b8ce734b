#include "fringe/io/preview.h"

#include "fringe/core/error.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

namespace fringe {

cv::Mat ColorizeMap(const cv::Mat& map, const cv::Mat& valid, double lo, double hi) {
  FRINGE_CHECK(map.channels() == 1 && !map.empty()) << "ColorizeMap: expected a 1-channel map";
  cv::Mat_<float> values;
  map.convertTo(values, CV_32F);
  FRINGE_CHECK(valid.empty() || valid.size() == map.size()) << "ColorizeMap: mask size differs";
  auto usable = [&](int y, int x) {
    return std::isfinite(values(y, x)) && (valid.empty() || valid.at<uint8_t>(y, x) != 0);
  };
  if (!(lo < hi)) {
    std::vector<float> finite;
    finite.reserve(values.total());
    for (int y = 0; y < values.rows; ++y)
      for (int x = 0; x < values.cols; ++x)
        if (usable(y, x)) finite.push_back(values(y, x));
    if (finite.empty()) {
      lo = 0.0, hi = 1.0;
    } else {
      auto at = [&](double q) {
        const size_t k = static_cast<size_t>(q * static_cast<double>(finite.size() - 1));
        std::nth_element(finite.begin(), finite.begin() + k, finite.end());
        return static_cast<double>(finite[k]);
      };
      lo = at(0.005);
      hi = at(0.995);
      if (!(lo < hi)) hi = lo + 1.0;
    }
  }
  cv::Mat_<uint8_t> scaled(values.size(), uint8_t{0});
  const double scale = 255.0 / (hi - lo);
  for (int y = 0; y < values.rows; ++y)
    for (int x = 0; x < values.cols; ++x)
      if (usable(y, x))
        scaled(y, x) =
            cv::saturate_cast<uint8_t>((std::clamp<double>(values(y, x), lo, hi) - lo) * scale);
  cv::Mat colour;
  cv::applyColorMap(scaled, colour, cv::COLORMAP_TURBO);
  for (int y = 0; y < values.rows; ++y)
    for (int x = 0; x < values.cols; ++x)
      if (!usable(y, x)) colour.at<cv::Vec3b>(y, x) = cv::Vec3b(40, 40, 40);
  return colour;
}

void WriteMapPng(const std::filesystem::path& path,
                 const cv::Mat& map,
                 const cv::Mat& valid,
                 double lo,
                 double hi) {
  const cv::Mat colour = ColorizeMap(map, valid, lo, hi);
  bool ok = false;
  try {
    ok = cv::imwrite(path.string(), colour);
  } catch (const cv::Exception& e) {
    FRINGE_THROW(IoError) << path.string() << ": cannot write PNG (" << e.what() << ")";
  }
  FRINGE_CHECK_AS(IoError, ok) << path.string() << ": cannot write PNG";
}

}  // namespace fringe
