// Float32 TIFF maps shared by the XYZ-map and ground-truth files.
//
// OpenCV 4.6 treats 3-channel images as BGR and stores them as RGB, so a map is handed to it
// with its channels reversed: on disk the samples of a pixel are in the map's own order
// (x, y, z), which is what other TIFF readers (tifffile, ImageJ, GDAL) show. Files are
// written uncompressed: OpenCV 4.6's default TIFF compression for 3-channel float32 images
// (LZW with a floating-point predictor) does not round-trip (values and NaN are lost), and
// measurement noise leaves little for lossless compression to gain anyway.
#pragma once

#include <opencv2/core.hpp>

#include <filesystem>
#include <string>

namespace fringe::io_internal {

/// Writes a CV_32FC1, CV_32FC2 or CV_32FC3 map as an uncompressed float32 TIFF. A 2-channel
/// map is stored with a third, zero channel (TIFF writers of OpenCV take 1, 3 or 4
/// channels). Throws InvalidArgumentError for other types, IoError when writing fails.
void WriteFloatTiff(const cv::Mat& map, const std::filesystem::path& path);

/// Reads a float32 TIFF as a map of `channels` channels (1, 2 or 3; 2 reads the first two
/// channels of a 3-channel file). Throws IoError when missing or unreadable, FormatError
/// when not a float32 TIFF of the expected channel count; `what` describes the map in
/// messages ("an XYZ map").
cv::Mat ReadFloatTiff(const std::filesystem::path& path, int channels, const std::string& what);

}  // namespace fringe::io_internal
