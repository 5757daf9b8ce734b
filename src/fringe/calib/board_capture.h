// Board capture folders (docs/calibration.md): per pose a fringe-scan/1 set showing a
// calibration board under flat white light and under fringes along both projector axes; and a
// self-contained renderer of such folders for a known camera + projector (ground truth).
//
//   DIR/captures.json           {"format": "fringe-board-captures/1", "board": "board.json",
//                                "projector": {"width": 1280, "height": 800}}
//   DIR/board.json              fringe-board/1
//   DIR/pose_000/scan.json      fringe-scan/1 (a flat white image, sinusoids along x and y)
//   DIR/pose_000/img_000.png …
//   DIR/calibration_true.json   (synthetic only) the calibration the images were rendered with
//   DIR/poses_true.json         (synthetic only) cam_from_board of every pose
#pragma once

#include "fringe/calib/board.h"
#include "fringe/core/progress.h"
#include "fringe/geometry/camera.h"
#include "fringe/pattern/pattern.h"
#include "fringe/pattern/pattern_set.h"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace fringe {

/// Rigid pose of the board: X_cam = R·X_board + T (mm).
struct BoardPose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d T = Eigen::Vector3d::Zero();
};

/// One pose of a capture folder: its images and what each shows.
struct BoardCapture {
  std::string name;                   ///< folder name, e.g. "pose_003".
  std::vector<cv::Mat> images;        ///< CV_8UC1 or CV_16UC1, camera size.
  std::vector<PatternSpec> patterns;  ///< one per image.
};

/// A loaded capture folder.
struct BoardCaptureSet {
  BoardSpec board;
  int projector_width = 0;   ///< projector pixels (the fringes' W_p).
  int projector_height = 0;  ///< projector pixels (H_p).
  std::vector<BoardCapture> poses;
};

/// Loads DIR/captures.json, the board file it names and every DIR/<sub>/scan.json (sub-folders in
/// name order). Throws IoError / FormatError naming the file (no captures.json, no pose folder,
/// unreadable image, sizes differing between poses).
BoardCaptureSet LoadBoardCaptures(const std::filesystem::path& folder,
                                  const ProgressCallback& progress = {});

/// Settings of the synthetic board captures.
struct BoardCaptureOptions {
  BoardSpec board;  ///< default: 9×6 inner corners, 11 mm.
  /// Number of poses, >= 1. 24 (two rounds of the 12 tilt axes): with 12 the ball bar's
  /// spacing error from the calibration alone was 1-6 um (3 seeds), with 24 1-3 um.
  int poses = 24;
  /// Fringes: default 4-step × {1, 8, 64} periods along x and y (flats are always added).
  PatternSetOptions patterns = DefaultPatterns();
  double projector_dn = 200.0;  ///< DN of a white projector pixel on albedo 1, normal incidence.
  double ambient_dn = 10.0;     ///< DN of ambient light on albedo 1.
  double black_level = 0.02;    ///< projector output for pattern value 0, fraction of white.
  double noise_sigma_dn = 1.0;  ///< Gaussian noise σ added before rounding, DN, >= 0.
  /// Albedo sub-samples per pixel and axis (box filter), 1..32, in pixels an edge crosses. A
  /// regular grid of s places an edge to 1/s px, so a straight edge is off by up to 1/(2s) px
  /// along its length: 8 gave corner errors up to 0.1 px, 32 keeps them at 0.016 px.
  int supersampling = 32;
  int bit_depth = 8;  ///< 8 or 16 (16: DN scaled by 257).
  uint64_t seed = 1;
  /// Largest board tilt from fronto-parallel, degrees, (0, 80).
  double max_tilt_deg = 30.0;

  static PatternSetOptions DefaultPatterns();
  bool IsValid(std::string* why) const;
};

/// `count` board poses seen fully by both devices (all features and the board border inside
/// the camera and the projector image, 3 % margin), tilted up to max_tilt_deg about varied
/// axes, centred near the point closest to both optical axes. Throws InvalidArgumentError when
/// no distance up to 5× the start fits the board in both views.
std::vector<BoardPose> MakeBoardPoses(const Calibration& calibration,
                                      const BoardCaptureOptions& options);

/// Renders one pose: for each pattern (and a flat white image first), the camera image of
/// the board lit by the projector. At every pixel corner the undistorted camera ray meets the
/// board plane, giving board coordinates, the projector pixel (PinholeModel::Project, its
/// distortion included) and the light projector_dn·cosθ_p; inside a pixel these are bilinear
/// (smooth maps; error far below 1e-4 px). The albedo is box-filtered over supersampling²
/// sub-samples; the pattern (PatternValue) is evaluated at the albedo-weighted mean projector
/// coordinate of the pixel. image = ā·ambient + light·ā·(black + (1 - black)·P) + noise,
/// rounded.
BoardCapture RenderBoardCapture(const Calibration& calibration,
                                const BoardPose& pose,
                                const BoardCaptureOptions& options,
                                int pose_index);

/// The options.poses poses of MakeBoardPoses rendered in memory, as LoadBoardCaptures would
/// return them from the folder SimulateBoardCaptures writes (the camera rays traced once).
BoardCaptureSet RenderBoardCaptureSet(const Calibration& calibration,
                                      const BoardCaptureOptions& options);

/// Renders options.poses poses and writes the folder (layout above), with the true
/// calibration and poses beside it. Creates the folder; IoError when a file cannot be written.
void SimulateBoardCaptures(const Calibration& calibration,
                           const BoardCaptureOptions& options,
                           const std::filesystem::path& folder,
                           const ProgressCallback& progress = {});

/// Writes / reads poses_true.json ({"format": "fringe-board-poses/1", "poses": [{"R":…,"T":…}]}).
void WriteBoardPoses(const std::vector<BoardPose>& poses, const std::filesystem::path& path);
std::vector<BoardPose> ReadBoardPoses(const std::filesystem::path& path);

}  // namespace fringe
