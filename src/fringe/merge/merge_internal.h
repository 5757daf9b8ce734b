// Helpers shared by the merging steps (not installed).
#pragma once

#include "fringe/merge/view.h"
#include "fringe/mesh/surface_mesh.h"

#include <opencv2/core.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace fringe::merge_internal {

/// The texel at (row, col) of a texture (CV_8UC1 grey, CV_8UC3 BGR, CV_32FC1 grey in
/// [0, 255]) as RGB in [0, 255].
inline Eigen::Vector3f TexelRgb(const cv::Mat& texture, int row, int col) {
  switch (texture.type()) {
    case CV_8UC1: {
      const float g = texture.at<std::uint8_t>(row, col);
      return {g, g, g};
    }
    case CV_8UC3: {
      const cv::Vec3b& bgr = texture.at<cv::Vec3b>(row, col);
      return {static_cast<float>(bgr[2]), static_cast<float>(bgr[1]), static_cast<float>(bgr[0])};
    }
    default: {
      float g = texture.at<float>(row, col);
      g = std::isfinite(g) ? std::clamp(g, 0.0f, 255.0f) : 0.0f;
      return {g, g, g};
    }
  }
}

inline Rgb8 ToRgb8(const Eigen::Vector3f& rgb) {
  Rgb8 out;
  for (int i = 0; i < 3; ++i) {
    out[i] = static_cast<std::uint8_t>(std::lround(std::clamp(rgb[i], 0.0f, 255.0f)));
  }
  return out;
}

/// The pixels a merge reads: usable (UsablePixels) and, when the view has a sigma map, with a
/// finite σ > 0. H×W CV_8UC1 0/1. The view must have passed CheckMergeView's map checks.
cv::Mat MergeablePixels(const MergeView& view);

}  // namespace fringe::merge_internal
