// Camera + projector calibration from board captures (docs/calibration.md):
//   camera     Zhang's method (cv::calibrateCamera) on the board features of the white image;
//   projector  each feature mapped into projector pixels by a local homography from camera
//              pixels to the decoded projector coordinates (u, v) around it (Moreno & Taubin
//              2012), then Zhang's method as for a camera;
//   stereo     cv::stereoCalibrate refining both devices and proj_from_cam jointly;
//   shifts     the actual phase shift of every fringe frame (EstimatePhaseShifts) on the board;
// with a report (per-view and per-device RMS, uncertainties, residual maps, a verdict).
#pragma once

#include "fringe/calib/board.h"
#include "fringe/calib/board_capture.h"
#include "fringe/core/progress.h"
#include "fringe/decode/decoder.h"
#include "fringe/geometry/camera.h"
#include "fringe/pattern/pattern.h"
#include "fringe/phase/phase_shift.h"

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include <cmath>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace fringe {

/// Projector coordinates of every camera pixel decoded from a fringe sequence.
struct ProjectorCoordinates {
  cv::Mat_<float> u;           ///< H×W projector column, px; NaN where invalid (or no x fringes).
  cv::Mat_<float> v;           ///< H×W projector row, px; NaN where invalid (or no y fringes).
  cv::Mat_<uint8_t> valid;     ///< H×W, 1 where every decoded axis is valid.
  cv::Mat white;               ///< the flat image with the highest level (empty when none).
  cv::Mat_<float> modulation;  ///< H×W, B of the finest x (else y) frequency, input units.
};

/// Decodes a fringe sequence into projector coordinates through the one scan decoder
/// (decode/decoder.h DecodeAbsolutePhase, every decodable axis): any pattern family the
/// reconstruction accepts (multi-frequency sinusoids, Gray code + phase, one frequency +
/// marker, unknown shifts), then u = Φ·W_p/(2π·periods) and v likewise. Throws
/// InvalidArgumentError when the images and patterns differ in count, the projector size is
/// not positive, or nothing can be decoded (naming what is missing).
ProjectorCoordinates DecodeProjectorCoordinates(std::span<const cv::Mat> images,
                                                std::span<const PatternSpec> patterns,
                                                int projector_width,
                                                int projector_height,
                                                const DecodeOptions& options = {});

/// Maps camera-image features into projector pixels: per feature, the homography from camera
/// pixels to (u, v) fitted (cv::findHomography, least squares) over the valid pixels of the
/// (2·half_window + 1)² window centred on it, applied to the feature. Features with fewer than
/// `min_pixels` valid pixels (or a non-finite result) get NaN.
std::vector<cv::Point2f> MapFeaturesToProjector(const ProjectorCoordinates& coords,
                                                std::span<const cv::Point2f> features,
                                                int half_window,
                                                int min_pixels);

struct CalibrationOptions {
  BoardDetectionOptions detection;
  DecodeOptions decode;
  /// Half size of the local homography windows, px; 0 = auto (half the feature spacing in the
  /// image, clamped to [5, 40]).
  int homography_half_px = 0;
  /// Fewest valid pixels in a homography window, >= 8.
  int min_homography_pixels = 40;
  /// Distortion terms estimated: k1 k2 p1 p2 [k3]. fix_k3 keeps k3 = 0 (advisable unless the
  /// lens is wide-angle).
  bool fix_k3 = true;
  /// stereoCalibrate refines both devices' intrinsics with R, T (else intrinsics fixed).
  bool stereo_refine_intrinsics = true;
  /// Estimate the actual phase shift of every frame of the finest fringe group of each axis on
  /// the board (EstimatePhaseShifts).
  bool estimate_phase_shifts = true;
  int min_views = 3;          ///< fewer usable views: verdict "bad", no calibration.
  int recommended_views = 6;  ///< fewer: verdict "warning".
  /// A view whose camera or projector RMS exceeds this after the first pass is excluded and
  /// the calibration redone, px.
  double max_view_rms_px = 1.0;
  /// A device or stereo RMS above this makes the verdict "bad", px.
  double max_rms_px = 0.5;
  /// Largest angle between any two board normals below this: degenerate poses ("bad"), deg.
  double min_tilt_spread_deg = 10.0;
  /// Relative focal-length std above this: verdict "warning".
  double max_focal_rel_std = 0.005;

  bool IsValid(std::string* why) const;
};

/// What one pose contributed.
struct ViewReport {
  std::string name;
  bool corners_found = false;
  bool used = false;              ///< in the final calibration.
  std::string reason;             ///< why not used / what is wrong ("" when fine).
  int camera_features = 0;        ///< features found in the camera image.
  int projector_features = 0;     ///< of them, mapped into the projector.
  double camera_rms_px = NAN;     ///< final model, camera image.
  double projector_rms_px = NAN;  ///< final model, projector image.
  double tilt_deg = NAN;          ///< board normal vs camera axis.
};

/// One device's intrinsics, their standard deviations and residuals.
struct DeviceReport {
  std::string name;                    ///< "camera" or "projector".
  double rms_px = NAN;                 ///< of its own Zhang calibration.
  double stereo_rms_px = NAN;          ///< of the final (stereo) model over the used views.
  std::vector<double> std_intrinsics;  ///< σ of fx, fy, cx, cy, k1, k2, p1, p2, k3 (px, -).
  /// Residuals of the final model: per used view, detected - reprojected (px).
  std::vector<std::vector<cv::Point2f>> points, residuals;
};

struct CalibrationReport {
  std::string verdict = "bad";       ///< "good", "warning" or "bad".
  std::vector<std::string> reasons;  ///< one line each, what to do.
  std::vector<ViewReport> views;
  DeviceReport camera, projector;
  double stereo_rms_px = NAN;    ///< cv::stereoCalibrate RMS over both devices.
  double baseline_mm = NAN;      ///< |T|.
  double baseline_std_mm = NAN;  ///< σ of |T| from the spread of per-view estimates / sqrt(n).
  double tilt_spread_deg = NAN;  ///< largest angle between two used board normals.
  /// Per fringe group ("x 64"), estimated shifts (rad, first frame = 0) averaged over poses.
  std::vector<std::pair<std::string, std::vector<double>>> phase_shifts;
  std::vector<std::pair<std::string, std::vector<double>>> nominal_shifts;

  /// "fringe-calibration-report/1" JSON (residual maps named when written).
  nlohmann::ordered_json ToJson() const;
  /// A few lines for the terminal.
  std::string BriefReport() const;
};

struct SystemCalibration {
  bool usable = false;      ///< calibration holds a valid result (verdict may still be bad).
  Calibration calibration;  ///< proj_from_cam R, T; camera and projector intrinsics.
  std::vector<BoardPose> cam_from_board;  ///< per used view.
  CalibrationReport report;
};

/// Calibrates camera, projector and their pose from a loaded capture set (projector size from
/// its captures.json). Never throws for bad data (views without corners, too few views,
/// degenerate poses): those are the report's verdict; InvalidArgumentError for invalid options.
SystemCalibration CalibrateSystem(const BoardCaptureSet& captures,
                                  const CalibrationOptions& options = {},
                                  const ProgressCallback& progress = {});

/// LoadBoardCaptures + CalibrateSystem.
SystemCalibration CalibrateFolder(const std::filesystem::path& folder,
                                  const CalibrationOptions& options = {},
                                  const ProgressCallback& progress = {});

/// Writes `json_path` (the report JSON) and beside it <stem>_camera.png and
/// <stem>_projector.png: residual vectors of every used feature drawn ×`gain` over the device
/// image (one colour per view). IoError when a file cannot be written.
void WriteCalibrationReport(const SystemCalibration& result,
                            const std::filesystem::path& json_path,
                            double gain = 100.0);

}  // namespace fringe
