// Pinhole + OpenCV (Brown–Conrady, rational, thin-prism, tilt) distortion camera and
// projector models, and the camera + projector calibration.
//
// Conventions (DESIGN.md §2): mm and radians, OpenCV axes, pixel centres at integers.
// proj_from_cam maps camera-frame points into the projector frame: X_proj = R·X_cam + T.
#pragma once

#include <Eigen/Core>

#include <optional>
#include <string>
#include <vector>

namespace fringe {

/// A pinhole device (camera or projector) with OpenCV distortion.
struct PinholeModel {
  int width = 0;                                    ///< pixels.
  int height = 0;                                   ///< pixels.
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();  ///< [[fx, s, cx], [0, fy, cy], [0, 0, 1]].
  std::vector<double> dist;                         ///< OpenCV order; 0, 4, 5, 8, 12 or 14 terms.

  /// Finite positive focal lengths, finite K, K(1,0) = 0, K(2,:) = (0,0,1), positive size, a
  /// legal number of finite distortion terms, tilt angles within (-pi/2, pi/2). On failure
  /// returns false and says why, naming the key: "K[0][0] (fx) must be finite and > 0 (got -5)",
  /// "dist: 6 terms (expected 0, 4, 5, 8, 12 or 14)". `why` may be null.
  bool IsValid(std::string* why) const;

  /// Distorted normalized coordinates of undistorted normalized (x, y) = (X/Z, Y/Z): radial
  /// (k1..k6), tangential, thin prism and tilt terms exactly as cv::projectPoints.
  Eigen::Vector2d Distort(const Eigen::Vector2d& normalized) const;
  /// Inverse of Distort, solved iteratively (Newton with the analytic Jacobian, falling back
  /// to OpenCV's fixed-point iteration) to |Distort(result) - distorted| < 1e-12 (relative to
  /// |distorted| beyond 1), on the unfolded branch (det of the Jacobian > 0). NaN where no such
  /// inverse exists (beyond a fold of a strong distortion) or the input is not finite.
  Eigen::Vector2d Undistort(const Eigen::Vector2d& distorted_normalized) const;
  /// Pixel of a point in this device's frame (Z > 0 expected): as cv::projectPoints, plus the
  /// skew K(0,1)·yd in the column (which cv::projectPoints ignores).
  Eigen::Vector2d Project(const Eigen::Vector3d& point) const;
  /// Undistorted viewing ray (x, y, 1) of a pixel, in this device's frame; NaN where the pixel
  /// cannot be undistorted.
  Eigen::Vector3d Ray(const Eigen::Vector2d& pixel) const;
  bool HasDistortion() const;
};

/// Projector intensity response: the normalised brightness r(v) in [0, 1] a camera sees for
/// pattern value v in [0, 1] (offset and gain removed). With `lut` empty r(v) = v^gamma;
/// otherwise r is piecewise linear through lut[i] = r(i/(n−1)), n >= 2, non-decreasing from
/// lut[0] = 0 to lut[n−1] = 1. Calibrated by fringe::CalibrateProjectorResponse
/// (fringe/phase/gamma.h), which also applies and inverts it.
struct ProjectorResponse {
  double gamma = 1.0;       ///< > 0; used when `lut` is empty.
  std::vector<double> lut;  ///< r at n equally spaced pattern values; empty: the power law.
};

/// Projector lens model: a pinhole (perspective fringes) or a telecentric lens (orthographic
/// projection: collimated fringes, "model": "telecentric-projector" in fringe-calibration/1).
enum class ProjectorLens { kPinhole, kTelecentric };

/// Camera + projector calibration (fringe-calibration/1).
struct Calibration {
  PinholeModel camera;
  PinholeModel projector;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< proj_from_cam rotation.
  Eigen::Vector3d T = Eigen::Vector3d::Zero();      ///< proj_from_cam translation, mm.
  /// kTelecentric: the projector is orthographic, projector.K = [[m_x, 0, c_x], [0, m_y, c_y],
  /// [0, 0, 1]] with m in px/mm, u = m_x·X_p + c_x, v = m_y·Y_p + c_y for X_p = R·X_cam + T,
  /// and projector.dist empty (see fringe/geometry/telecentric.h).
  ProjectorLens projector_lens = ProjectorLens::kPinhole;
  /// Projector intensity response ("projector": {"response": ...}); absent: not calibrated.
  std::optional<ProjectorResponse> projector_response;

  /// Both devices valid, R a proper rotation (|R^T R - I| < 1e-6, det R > 0), T finite and
  /// non-zero (a baseline is needed to triangulate). On failure returns false and says why:
  /// "camera: K[0][0] (fx) ...", "R: not a rotation (|R^T R - I| = 0.5, expected < 1e-6)",
  /// "R: det = -1, expected +1 (a reflection)", "T must be non-zero ...". `why` may be null.
  bool IsValid(std::string* why) const;
  /// Projector centre in the camera frame: -R^T T.
  Eigen::Vector3d ProjectorCenterInCamera() const;
};

}  // namespace fringe
