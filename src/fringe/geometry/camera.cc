#include "fringe/geometry/camera.h"

#include "fringe/core/error.h"
#include "fringe/geometry/distortion.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace fringe {
namespace internal {

Distortion::Distortion(const std::vector<double>& dist) {
  const size_t n = std::min<size_t>(dist.size(), 14);
  for (size_t i = 0; i < n; ++i) k_[i] = dist[i];
  for (double k : k_) identity_ = identity_ && k == 0.0;
  rational_ = k_[5] != 0.0 || k_[6] != 0.0 || k_[7] != 0.0;
  prism_ = k_[8] != 0.0 || k_[9] != 0.0 || k_[10] != 0.0 || k_[11] != 0.0;
  tilt_ = k_[12] != 0.0 || k_[13] != 0.0;
  if (tilt_) {
    // cv::computeTiltProjectionMatrix: rotation of the sensor by tauX about x, then tauY
    // about y, followed by the projection back onto the plane z = 1.
    const double ctx = std::cos(k_[12]), stx = std::sin(k_[12]);
    const double cty = std::cos(k_[13]), sty = std::sin(k_[13]);
    Eigen::Matrix3d rot_x;
    rot_x << 1, 0, 0, 0, ctx, stx, 0, -stx, ctx;
    Eigen::Matrix3d rot_y;
    rot_y << cty, 0, -sty, 0, 1, 0, sty, 0, cty;
    const Eigen::Matrix3d rot_xy = rot_y * rot_x;
    Eigen::Matrix3d proj_z;
    proj_z << rot_xy(2, 2), 0, -rot_xy(0, 2), 0, rot_xy(2, 2), -rot_xy(1, 2), 0, 0, 1;
    tilt_m_ = proj_z * rot_xy;
    tilt_inv_ = tilt_m_.inverse();
  }
}

bool Distortion::Newton(const Eigen::Vector2d& target, double tolerance, Eigen::Vector2d* p) const {
  constexpr int kMaxIterations = 50;
  Eigen::Matrix2d jacobian;
  Eigen::Vector2d residual = Apply((*p)(0), (*p)(1), &jacobian) - target;
  double error = residual.norm();
  for (int iteration = 0; iteration < kMaxIterations; ++iteration) {
    if (!std::isfinite(error)) return false;
    if (error <= tolerance) {
      // One more step removes the last rounding-level residual when it can.
      const double det = jacobian.determinant();
      if (det > 0.0) {
        const Eigen::Vector2d q = *p - jacobian.inverse() * residual;
        const double e = (Apply(q(0), q(1)) - target).norm();
        if (e < error) *p = q;
        return true;
      }
      return false;
    }
    const double det = jacobian.determinant();
    if (!(std::abs(det) > 1e-300) || !std::isfinite(det)) return false;
    const Eigen::Vector2d step = jacobian.inverse() * residual;
    // Backtracking: halve the step until the residual decreases.
    double lambda = 1.0;
    bool accepted = false;
    for (int halving = 0; halving < 30; ++halving, lambda *= 0.5) {
      const Eigen::Vector2d q = *p - lambda * step;
      Eigen::Matrix2d jq;
      const Eigen::Vector2d rq = Apply(q(0), q(1), &jq) - target;
      const double eq = rq.norm();
      if (eq < error) {
        *p = q;
        residual = rq;
        jacobian = jq;
        error = eq;
        accepted = true;
        break;
      }
    }
    if (!accepted) return error <= tolerance;
  }
  return error <= tolerance && jacobian.determinant() > 0.0;
}

Eigen::Vector2d Distortion::Invert(const Eigen::Vector2d& distorted) const {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (!distorted.allFinite()) return {nan, nan};
  if (identity_) return distorted;
  const double tolerance = 1e-12 * std::max(1.0, distorted.norm());
  // Undo the tilt homography exactly: the rest is solved iteratively.
  Eigen::Vector2d target0 = distorted;
  if (tilt_) {
    const Eigen::Vector3d h = tilt_inv_ * Eigen::Vector3d(distorted(0), distorted(1), 1.0);
    target0 = h.head<2>() / h(2);
  }
  Eigen::Vector2d p = target0;
  if (Newton(distorted, tolerance, &p)) return p;

  // OpenCV's fixed-point iteration (cv::undistortPoints) on the radial/tangential/prism part.
  double x = target0(0), y = target0(1);
  bool fixed_point_ok = true;
  for (int iteration = 0; iteration < 1000; ++iteration) {
    const double r2 = x * x + y * y;
    const double icdist = (1.0 + r2 * (k_[5] + r2 * (k_[6] + r2 * k_[7]))) /
                          (1.0 + r2 * (k_[0] + r2 * (k_[1] + r2 * k_[4])));
    if (!(icdist > 0.0) || !std::isfinite(icdist)) {
      fixed_point_ok = false;
      break;
    }
    const double dx = 2.0 * k_[2] * x * y + k_[3] * (r2 + 2.0 * x * x) + r2 * (k_[8] + r2 * k_[9]);
    const double dy =
        k_[2] * (r2 + 2.0 * y * y) + 2.0 * k_[3] * x * y + r2 * (k_[10] + r2 * k_[11]);
    const double nx = (target0(0) - dx) * icdist;
    const double ny = (target0(1) - dy) * icdist;
    const double change = std::abs(nx - x) + std::abs(ny - y);
    x = nx;
    y = ny;
    if (!(change > 1e-16)) break;
  }
  if (fixed_point_ok && std::isfinite(x) && std::isfinite(y)) {
    p = {x, y};
    if (Newton(distorted, tolerance, &p)) return p;
  }
  return {nan, nan};
}

}  // namespace internal

namespace {

const char* const kDistNames[14] = {
    "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4", "tx", "ty"};

template <typename T>
std::string Str(const T& value) {
  std::ostringstream s;
  s << value;
  return s.str();
}

}  // namespace

bool PinholeModel::IsValid(std::string* why) const {
  if (width <= 0) return Fail(why, "width must be > 0 (got " + Str(width) + ")");
  if (height <= 0) return Fail(why, "height must be > 0 (got " + Str(height) + ")");
  struct Entry {
    int r, c;
    const char* name;
    bool positive;
  };
  const Entry entries[] = {{0, 0, "fx", true},
                           {1, 1, "fy", true},
                           {0, 1, "skew", false},
                           {0, 2, "cx", false},
                           {1, 2, "cy", false}};
  for (const Entry& e : entries) {
    const double value = K(e.r, e.c);
    const std::string key = "K[" + Str(e.r) + "][" + Str(e.c) + "] (" + std::string(e.name) + ")";
    if (e.positive && !(std::isfinite(value) && value > 0.0)) {
      return Fail(why, key + " must be finite and > 0 (got " + Str(value) + ")");
    }
    if (!std::isfinite(value)) {
      return Fail(why, key + " must be finite (got " + Str(value) + ")");
    }
  }
  if (K(1, 0) != 0.0) return Fail(why, "K[1][0] must be 0 (got " + Str(K(1, 0)) + ")");
  if (K(2, 0) != 0.0 || K(2, 1) != 0.0 || K(2, 2) != 1.0) {
    return Fail(why,
                "K[2] must be [0, 0, 1] (got [" + Str(K(2, 0)) + ", " + Str(K(2, 1)) + ", " +
                    Str(K(2, 2)) + "])");
  }
  const size_t n = dist.size();
  if (n != 0 && n != 4 && n != 5 && n != 8 && n != 12 && n != 14) {
    return Fail(why, "dist: " + Str(n) + " terms (expected 0, 4, 5, 8, 12 or 14)");
  }
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(dist[i])) {
      return Fail(
          why,
          "dist[" + Str(i) + "] (" + kDistNames[i] + ") must be finite (got " + Str(dist[i]) + ")");
    }
  }
  if (n == 14 && (std::abs(dist[12]) >= M_PI / 2 || std::abs(dist[13]) >= M_PI / 2)) {
    return Fail(why,
                "dist[12..13] (tx, ty): tilt angles must be within (-pi/2, pi/2) rad (got " +
                    Str(dist[12]) + ", " + Str(dist[13]) + ")");
  }
  return true;
}

Eigen::Vector2d PinholeModel::Distort(const Eigen::Vector2d& normalized) const {
  return internal::Distortion(dist).Apply(normalized(0), normalized(1));
}

Eigen::Vector2d PinholeModel::Undistort(const Eigen::Vector2d& distorted_normalized) const {
  return internal::Distortion(dist).Invert(distorted_normalized);
}

Eigen::Vector2d PinholeModel::Project(const Eigen::Vector3d& point) const {
  const double inv_z = point(2) != 0.0 ? 1.0 / point(2) : 1.0;  // as cv::projectPoints
  const Eigen::Vector2d d = Distort({point(0) * inv_z, point(1) * inv_z});
  return {K(0, 0) * d(0) + K(0, 1) * d(1) + K(0, 2), K(1, 1) * d(1) + K(1, 2)};
}

Eigen::Vector3d PinholeModel::Ray(const Eigen::Vector2d& pixel) const {
  const double yd = (pixel(1) - K(1, 2)) / K(1, 1);
  const double xd = (pixel(0) - K(0, 2) - K(0, 1) * yd) / K(0, 0);
  const Eigen::Vector2d p = Undistort({xd, yd});
  return {p(0), p(1), 1.0};
}

bool PinholeModel::HasDistortion() const {
  return std::any_of(dist.begin(), dist.end(), [](double d) { return d != 0.0; });
}

bool Calibration::IsValid(std::string* why) const {
  std::string device_why;
  if (!camera.IsValid(&device_why)) return Fail(why, "camera: " + device_why);
  if (!projector.IsValid(&device_why)) return Fail(why, "projector: " + device_why);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      if (!std::isfinite(R(r, c))) {
        return Fail(why,
                    "R[" + Str(r) + "][" + Str(c) + "] must be finite (got " + Str(R(r, c)) + ")");
      }
    }
  }
  const double orthogonality = (R.transpose() * R - Eigen::Matrix3d::Identity()).norm();
  if (!(orthogonality < 1e-6)) {
    return Fail(why,
                "R: not a rotation (|R^T R - I| = " + Str(orthogonality) + ", expected < 1e-6)");
  }
  const double det = R.determinant();
  if (!(det > 0.0)) {
    return Fail(why, "R: det = " + Str(det) + ", expected +1 (a reflection)");
  }
  if (!T.allFinite()) {
    return Fail(why,
                "T must be finite (got " + Str(T(0)) + ", " + Str(T(1)) + ", " + Str(T(2)) + ")");
  }
  if (!(T.norm() > 0.0)) {
    return Fail(why, "T must be non-zero (got 0, 0, 0): a baseline is needed to triangulate");
  }
  return true;
}

Eigen::Vector3d Calibration::ProjectorCenterInCamera() const { return -R.transpose() * T; }

}  // namespace fringe
