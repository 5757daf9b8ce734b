// The OpenCV lens distortion model with every term made explicit, shared by PinholeModel and
// the triangulation kernels (not part of the public API: use PinholeModel).
//
// Undistorted normalized (x, y) -> distorted normalized (xd, yd), exactly as cv::projectPoints:
//   r2 = x² + y²,  g = (1 + k1 r2 + k2 r2² + k3 r2³) / (1 + k4 r2 + k5 r2² + k6 r2³)
//   xd0 = x g + 2 p1 x y + p2 (r2 + 2 x²) + s1 r2 + s2 r2²
//   yd0 = y g + p1 (r2 + 2 y²) + 2 p2 x y + s3 r2 + s4 r2²
//   (xd, yd, 1) ~ M(tx, ty) · (xd0, yd0, 1)       (sensor tilt, a homography)
// with dist = k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tx ty]]]] (tilt angles in radians).
#pragma once

#include <Eigen/Core>

#include <vector>

namespace fringe::internal {

class Distortion {
 public:
  /// `dist` in OpenCV order with 0, 4, 5, 8, 12 or 14 terms (not checked here: see
  /// PinholeModel::IsValid); missing terms are zero.
  explicit Distortion(const std::vector<double>& dist);

  /// True when every term is zero (Apply is the identity).
  bool IsIdentity() const { return identity_; }

  /// Distorted normalized coordinates of undistorted normalized (x, y). When `jacobian` is
  /// not null it receives d(xd, yd)/d(x, y).
  Eigen::Vector2d Apply(double x, double y, Eigen::Matrix2d* jacobian = nullptr) const {
    if (identity_) {
      if (jacobian != nullptr) jacobian->setIdentity();
      return {x, y};
    }
    const double r2 = x * x + y * y;
    const double num = 1.0 + r2 * (k_[0] + r2 * (k_[1] + r2 * k_[4]));
    double g = num;
    double dg_dr2 = k_[0] + r2 * (2.0 * k_[1] + r2 * 3.0 * k_[4]);
    if (rational_) {
      const double den = 1.0 + r2 * (k_[5] + r2 * (k_[6] + r2 * k_[7]));
      const double dden = k_[5] + r2 * (2.0 * k_[6] + r2 * 3.0 * k_[7]);
      const double inv_den = 1.0 / den;
      g = num * inv_den;
      dg_dr2 = (dg_dr2 - g * dden) * inv_den;
    }
    const double xy2 = 2.0 * x * y;
    double xd = x * g + k_[2] * xy2 + k_[3] * (r2 + 2.0 * x * x);
    double yd = y * g + k_[2] * (r2 + 2.0 * y * y) + k_[3] * xy2;
    double prism_x = 0.0;  // d(prism x term)/d(r2)
    double prism_y = 0.0;
    if (prism_) {
      xd += r2 * (k_[8] + r2 * k_[9]);
      yd += r2 * (k_[10] + r2 * k_[11]);
      prism_x = k_[8] + 2.0 * r2 * k_[9];
      prism_y = k_[10] + 2.0 * r2 * k_[11];
    }
    Eigen::Matrix2d j;
    if (jacobian != nullptr) {
      // d(r2)/dx = 2x, d(r2)/dy = 2y.
      const double gx = 2.0 * x * dg_dr2;
      const double gy = 2.0 * y * dg_dr2;
      j(0, 0) = g + x * gx + 2.0 * k_[2] * y + 6.0 * k_[3] * x + 2.0 * x * prism_x;
      j(0, 1) = x * gy + 2.0 * k_[2] * x + 2.0 * k_[3] * y + 2.0 * y * prism_x;
      j(1, 0) = y * gx + 2.0 * k_[2] * x + 2.0 * k_[3] * y + 2.0 * x * prism_y;
      j(1, 1) = g + y * gy + 6.0 * k_[2] * y + 2.0 * k_[3] * x + 2.0 * y * prism_y;
    }
    if (tilt_) {
      const double hx = tilt_m_(0, 0) * xd + tilt_m_(0, 1) * yd + tilt_m_(0, 2);
      const double hy = tilt_m_(1, 0) * xd + tilt_m_(1, 1) * yd + tilt_m_(1, 2);
      const double hz = tilt_m_(2, 0) * xd + tilt_m_(2, 1) * yd + tilt_m_(2, 2);
      const double inv_hz = hz != 0.0 ? 1.0 / hz : 1.0;  // as cv::projectPoints
      const double ox = hx * inv_hz;
      const double oy = hy * inv_hz;
      if (jacobian != nullptr) {
        Eigen::Matrix2d h;  // d(ox, oy)/d(xd, yd)
        h(0, 0) = (tilt_m_(0, 0) - ox * tilt_m_(2, 0)) * inv_hz;
        h(0, 1) = (tilt_m_(0, 1) - ox * tilt_m_(2, 1)) * inv_hz;
        h(1, 0) = (tilt_m_(1, 0) - oy * tilt_m_(2, 0)) * inv_hz;
        h(1, 1) = (tilt_m_(1, 1) - oy * tilt_m_(2, 1)) * inv_hz;
        *jacobian = h * j;
      }
      return {ox, oy};
    }
    if (jacobian != nullptr) *jacobian = j;
    return {xd, yd};
  }

  /// Inverse of Apply on its principal branch: damped Newton with the analytic Jacobian from
  /// the tilt-corrected point, falling back to OpenCV's fixed-point iteration, polished by
  /// Newton. Returns NaN when no solution with |Apply(result) - distorted| <=
  /// 1e-12·max(1, |distorted|) and det(Jacobian) > 0 (the unfolded branch) is found.
  Eigen::Vector2d Invert(const Eigen::Vector2d& distorted) const;

 private:
  bool Newton(const Eigen::Vector2d& target, double tolerance, Eigen::Vector2d* p) const;

  double k_[14] = {};
  bool identity_ = true;
  bool rational_ = false;
  bool prism_ = false;
  bool tilt_ = false;
  Eigen::Matrix3d tilt_m_ = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d tilt_inv_ = Eigen::Matrix3d::Identity();
};

}  // namespace fringe::internal
