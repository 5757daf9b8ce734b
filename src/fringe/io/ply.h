// Point clouds and their files: PLY (binary little-endian or ASCII) and organized XYZ maps.
#pragma once

#include <opencv2/core.hpp>

#include <filesystem>
#include <vector>

namespace fringe {

/// An unorganized point cloud; optional attributes are empty or have one entry per point.
struct PointCloud {
  std::vector<cv::Vec3f> points;   ///< #P, mm, camera frame.
  std::vector<cv::Vec3b> colors;   ///< #P or empty; RGB.
  std::vector<cv::Vec3f> normals;  ///< #P or empty; unit length.
  std::vector<float> quality;      ///< #P or empty; fringe modulation B.
};

/// The valid, finite points of an organized map, row-major. `texture` (CV_8UC1/CV_8UC3/
/// CV_32FC1 in [0,255], optional), `normals` (CV_32FC3, optional) and `quality` (CV_32FC1,
/// optional) add attributes. Pixels with a non-finite coordinate are skipped even if valid.
/// xyz  H×W CV_32FC3, mm;  valid  H×W CV_8UC1 (empty = all finite pixels).
PointCloud PointCloudFromMap(const cv::Mat& xyz, const cv::Mat& valid, const cv::Mat& texture = {},
                             const cv::Mat& normals = {}, const cv::Mat& quality = {});

enum class PlyFormat { kBinaryLittleEndian, kAscii };

/// Writes `float x y z`, then `uchar red green blue`, `float nx ny nz`, `float quality` when
/// present. Throws IoError when the file cannot be written, InvalidArgumentError when an
/// attribute's size differs from the point count.
void WritePly(const PointCloud& cloud, const std::filesystem::path& path,
              PlyFormat format = PlyFormat::kBinaryLittleEndian);

/// Reads a PLY written by WritePly or another tool (binary little/big endian or ASCII, vertex
/// element with float/double x y z, optional colours, normals, quality). Throws IoError or
/// FormatError naming the file and what was wrong.
PointCloud ReadPly(const std::filesystem::path& path);

/// Writes an organized XYZ map as a 3-channel float32 TIFF (NaN = invalid).
void WriteXyzMap(const cv::Mat& xyz, const std::filesystem::path& path);
/// Reads a 3-channel float32 TIFF written by WriteXyzMap. Throws IoError / FormatError.
cv::Mat ReadXyzMap(const std::filesystem::path& path);

}  // namespace fringe
