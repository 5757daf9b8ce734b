// False-colour PNG previews of per-pixel maps (phase, modulation, depth, error).
#pragma once

#include <opencv2/core.hpp>

#include <filesystem>

namespace fringe {

/// Colours a float map with the Turbo colour map over [lo, hi] (values outside are clamped);
/// pixels that are non-finite or 0 in `valid` (optional) are dark grey. When lo >= hi the
/// range is the 0.5–99.5 % percentiles of the valid finite values.
cv::Mat ColorizeMap(const cv::Mat& map, const cv::Mat& valid = {}, double lo = 0, double hi = 0);

/// ColorizeMap written as an 8-bit RGB PNG. Throws IoError when the file cannot be written.
void WriteMapPng(const std::filesystem::path& path,
                 const cv::Mat& map,
                 const cv::Mat& valid = {},
                 double lo = 0,
                 double hi = 0);

}  // namespace fringe
