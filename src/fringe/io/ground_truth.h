// Ground truth written beside a simulated scan (folder `truth/`), read by evaluation
// (docs/formats.md, "Ground-truth folder").
//
// Files in the folder: truth.json ("format": "fringe-truth/1", width, height,
// noise_sigma_dn, "files" naming the maps present, "objects"), xyz.tiff (CV_32FC3, mm,
// camera frame, NaN where no surface), mask.png (8-bit, 255 = lit and visible),
// object_id.png (16-bit, 0 = none, i+1 = objects[i]), normal.tiff (CV_32FC3),
// modulation.tiff (CV_32FC1, true fringe amplitude B in DN), projector_uv.tiff (projector
// pixel seen by each camera pixel, NaN where none; stored as 3 samples u, v, 0 because
// OpenCV writes 1-, 3- or 4-channel TIFFs only), visible.png (8-bit, 255 = a surface is
// seen), shadow.png (8-bit, 255 = seen, facing the projector inside its field, but shadowed),
// phase.tiff (CV_32FC1, true absolute phase 2π·phase_periods·u/W_p (axis x) of lit pixels,
// NaN elsewhere; truth.json keeps phase_periods and phase_axis). Float TIFFs are
// uncompressed, samples in the map's channel order. Only xyz is required: an empty map is not
// written and reads back empty.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace fringe {

/// An analytic object of the scene with its nominal dimensions (mm, camera frame).
struct TruthObject {
  std::string name;  ///< e.g. "sphere_a".
  std::string kind;  ///< "plane", "sphere", "box" or "mesh" (centre = its position, size = its
                     ///< bounding box).
  Eigen::Vector3d center = Eigen::Vector3d::Zero();   ///< sphere/box centre, plane point.
  double radius = 0.0;                                ///< sphere.
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< plane.
  Eigen::Vector3d size = Eigen::Vector3d::Zero();     ///< box edge lengths.
};

struct GroundTruth {
  cv::Mat_<cv::Vec3f> xyz;           ///< H×W, mm; NaN where the ray hits nothing.
  cv::Mat_<uint8_t> lit_visible;     ///< H×W, 1 = surface visible to the camera and lit.
  cv::Mat_<uint16_t> object_id;      ///< H×W, 0 = none, i+1 = objects[i].
  cv::Mat_<cv::Vec3f> normal;        ///< H×W, unit, camera frame.
  cv::Mat_<float> modulation;        ///< H×W, true B of the sinusoid patterns, DN.
  cv::Mat_<cv::Vec2f> projector_uv;  ///< H×W, projector pixel (u, v); NaN where none.
  cv::Mat_<uint8_t> visible;         ///< H×W, 1 = the camera ray hits a surface.
  cv::Mat_<uint8_t> shadow;      ///< H×W, 1 = visible, would be lit, but a shadow ray is blocked.
  cv::Mat_<float> phase;         ///< H×W, true absolute phase, rad; NaN where not lit.
  double phase_periods = 0.0;    ///< periods of the sinusoid `phase` refers to (0 = none).
  std::string phase_axis = "x";  ///< "x" (phase from u, W_p) or "y" (from v, H_p).
  double noise_sigma_dn = 0.0;   ///< effective per-sample noise σ (Gaussian + quantization), DN.
  std::vector<TruthObject> objects;
};

/// Writes the folder (created when missing). Throws InvalidArgumentError when xyz is empty,
/// a map's size differs from xyz, an object kind is unknown or a number is not finite;
/// IoError when a file cannot be written.
void WriteGroundTruth(const GroundTruth& truth, const std::filesystem::path& folder);
/// Throws IoError / FormatError naming the file when something is missing or inconsistent
/// (a listed map missing, a size other than truth.json's, a wrong pixel type, an object id
/// beyond the object list, a sphere without radius).
GroundTruth ReadGroundTruth(const std::filesystem::path& folder);

}  // namespace fringe
