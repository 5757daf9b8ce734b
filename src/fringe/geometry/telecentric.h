// Triangulation with a telecentric (orthographic, collimated-fringe) projector.
//
// The projector maps a camera-frame point X to X_p = R·X + T and then orthographically to
// u = m_x·X_p,x + c_x (column) or v = m_y·X_p,y + c_y (row) (Calibration::projector_lens =
// kTelecentric; projector.K holds m and c). A measured column u therefore fixes the plane
// m_x·(r_1·X + T_x) + c_x = u of the camera frame (r_1 the first row of R); the camera ray
// X = z·r (r = (x, y, 1), undistorted) meets it at
//   z = (u - c_x - m_x·T_x) / (m_x·r_1·r),
// exact, one division per pixel (rows: r_2, T_y, m_y, c_y).
#pragma once

#include "fringe/geometry/camera.h"
#include "fringe/geometry/triangulation.h"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <cstdint>
#include <vector>

namespace fringe {

/// Projector pixel (u, v) of a camera-frame point under the telecentric model (any depth).
Eigen::Vector2d ProjectTelecentric(const Calibration& calibration, const Eigen::Vector3d& point);

/// Checks a telecentric calibration: camera valid, projector_lens == kTelecentric, positive
/// finite m_x, m_y, zero skew, empty projector.dist, R a rotation. `why` may be null.
bool IsValidTelecentric(const Calibration& calibration, std::string* why);

/// Per camera pixel precomputed ray and plane coefficients; const members may run
/// concurrently.
class TelecentricTriangulator {
 public:
  /// Throws InvalidArgumentError when IsValidTelecentric fails or the options are invalid.
  TelecentricTriangulator(const Calibration& calibration,
                          ProjectorCoordinate coordinate,
                          const TriangulatorOptions& options = {});

  /// xyz (H×W CV_32FC3, mm, camera frame) from the projector coordinate of each pixel
  /// (H×W float, projector px, NaN = invalid; valid_in H×W 0/1 or empty). Invalid (NaN, 0)
  /// where the ray is parallel to the plane, the depth leaves the options' range or the
  /// coordinate leaves the projector. Writes into caller-owned buffers (allocated when sized
  /// wrong); valid_out may be null. InvalidArgumentError on wrong input sizes.
  void Triangulate(const cv::Mat_<float>& projector_coord,
                   const cv::Mat_<uint8_t>& valid_in,
                   cv::Mat_<cv::Vec3f>* xyz,
                   cv::Mat_<uint8_t>* valid_out) const;
  PointMap Triangulate(const cv::Mat_<float>& projector_coord,
                       const cv::Mat_<uint8_t>& valid_in = cv::Mat_<uint8_t>()) const;

  const Calibration& calibration() const { return calibration_; }

 private:
  Calibration calibration_;
  ProjectorCoordinate coordinate_;
  TriangulatorOptions options_;
  int width_ = 0, height_ = 0;
  std::vector<float> table_;  ///< per pixel: ray x, ray y, 1/(m·r_c·r) (NaN: parallel).
  double offset_ = 0;         ///< c + m·T_c.
  int extent_ = 0;            ///< projector width (columns) or height (rows).
};

}  // namespace fringe
