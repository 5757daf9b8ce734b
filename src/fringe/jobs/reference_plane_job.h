// Reference-plane scanners on the command line (docs/calibration.md §5, docs/cli.md):
//   `fringe calibrate-reference-plane`  phase-height calibration from captures of the reference
//                                       plane and of planes at known heights (per-pixel linear
//                                       or quadratic) or of one inclined plane, written as a
//                                       fringe-calibration/1 "reference-plane" file;
//   `fringe reconstruct` with such a file: absolute phase, carrier removal, height, points.
// The phase of every scan is decoded along the fringe-coding axis by the one scan decoder
// (decode/decoder.h), as for object scans and board captures: multi-frequency sinusoids, Gray
// code + phase, FTP and unknown shifts alike. (A marker line needs the projector size, which
// a reference-plane system does not have.)
#pragma once

#include "fringe/core/progress.h"
#include "fringe/decode/decoder.h"
#include "fringe/geometry/reference_plane.h"
#include "fringe/io/calibration_io.h"
#include "fringe/jobs/jobs.h"
#include "fringe/pattern/pattern.h"

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace fringe {

/// The absolute phase of one scan along one axis.
struct AxisPhase {
  cv::Mat_<float> phase;    ///< H×W, rad, of the finest sinusoid; NaN where invalid.
  cv::Mat_<uint8_t> valid;  ///< H×W 0/1.
  cv::Mat texture;          ///< the brightest flat image, else empty.
  double periods = 0.0;     ///< periods of the finest sinusoid along the axis.
  int bit_depth = 8;
  int images = 0;  ///< images of the scan.
};

/// Reads `manifest` (fringe-scan/1) and its images of `axis` (each must be camera_size) and
/// decodes the absolute phase along `axis` with the scan decoder (decode/decoder.h, no
/// projector size). Errors name the manifest and image: no sinusoid along the axis, sizes
/// differing from the calibration's camera, a set that cannot be decoded.
AxisPhase DecodeScanPhase(const std::filesystem::path& manifest,
                          const cv::Size& camera_size,
                          Axis axis,
                          const DecodeOptions& options,
                          const ProgressCallback& progress = {});

/// Phase-height calibration methods of `fringe calibrate-reference-plane`.
enum class PhaseHeightFit {
  kLinear,             ///< per pixel h = K·ΔΦ (>= 1 plane).
  kQuadratic,          ///< per pixel h = a·ΔΦ² + b·ΔΦ + c (>= 3 planes).
  kInclined,           ///< one inclined plane, ΔΦ = h·(p0 + p1·Q_x + p2·Q_y) (collimated).
  kInclinedQuadratic,  ///< the same + p3·h² (perspective).
  kGeometry,           ///< no fit: the geometry's exact model (stores the reference phase).
};
const char* ToString(PhaseHeightFit fit);  ///< "linear", "quadratic", "inclined", ...
PhaseHeightFit ParsePhaseHeightFit(const std::string& name);

/// `fringe calibrate-reference-plane`.
struct CalibrateReferencePlaneJob {
  /// "model": "reference-plane" file: the camera, its pose above the reference plane and the
  /// nominal illumination (used by the geometry method and for the inclined plane's heights).
  std::filesystem::path geometry;
  std::filesystem::path reference;  ///< scan.json of the bare reference plane (height 0).
  /// Planes parallel to the reference at known heights (mm, towards the camera), scan.json
  /// each: the samples of the per-pixel fits; with the other methods, checks of the result.
  std::vector<std::pair<double, std::filesystem::path>> planes;
  std::filesystem::path inclined;  ///< scan.json of one inclined plane (inclined methods).
  Eigen::Vector3d inclined_point = Eigen::Vector3d::Constant(NAN);  ///< a point of it, plane frame.
  Eigen::Vector3d inclined_normal = Eigen::Vector3d::Constant(NAN);  ///< its normal, plane frame.
  PhaseHeightFit method = PhaseHeightFit::kLinear;
  Axis axis = Axis::kX;              ///< the fringe-coding axis of the scans.
  double min_modulation_8bit = 3.0;  ///< validity threshold, 8-bit grey levels.
  /// Pixels whose height sensitivity |dΔΦ/dh| is below this fraction of the median are not
  /// measured (stored as phase_height.min_sensitivity_rad_per_mm), in [0, 1).
  double min_sensitivity_fraction = 0.25;
  std::filesystem::path output;  ///< the calibration JSON (TIFF maps beside it).
};
/// Writes job.output and returns a summary: per plane the RMS and max |height error| of the
/// fitted model (mm), the coverage, the fit's own figures.
nlohmann::json RunCalibrateReferencePlaneJob(const CalibrateReferencePlaneJob& job,
                                             const ProgressCallback& progress = {});

/// `fringe reconstruct` with a reference-plane calibration (RunReconstructJob dispatches here
/// when the calibration's model is "reference-plane"): decodes the scan, removes the carrier
/// (job.carrier), converts ΔΦ to height with the calibration's method and writes the points
/// in the camera frame (PLY, XYZ map) and a report.
nlohmann::json RunReferencePlaneReconstructJob(const ReconstructJob& job,
                                               const std::filesystem::path& calibration,
                                               const ProgressCallback& progress = {});

/// ΔΦ → camera-frame points with a reference-plane system: h by its method, then
/// P = Q + (h/C_z)·(C - Q) on each pixel's ray and X_cam = Rᵀ(P - C). `height` gets h (mm).
/// Pixels with a non-finite result or a point not in front of the camera are invalid.
void PointsFromReferencePlane(const ReferencePlaneSystem& system,
                              const cv::Mat_<float>& delta_phase,
                              const cv::Mat_<uint8_t>& valid,
                              cv::Mat_<cv::Vec3f>* xyz_camera,
                              cv::Mat_<float>* height,
                              cv::Mat_<uint8_t>* out_valid);

}  // namespace fringe
