// The synthetic scanner and the scenes of the triangulation and normals tests (not installed).
#pragma once

#include "fringe/core/parallel.h"
#include "fringe/geometry/camera.h"

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cmath>
#include <functional>
#include <limits>

namespace fringe::testing {

inline Eigen::Matrix3d RotationAbout(const Eigen::Vector3d& axis, double degrees) {
  return Eigen::AngleAxisd(degrees * M_PI / 180.0, axis.normalized()).toRotationMatrix();
}

// The synthetic scanner: camera 1280×1024, f = 1400, strong barrel distortion with tangential
// terms and k3; projector 1280×800, f = 1600, pincushion with tangential terms and k3, 150 mm to
// the right of the camera (3 mm down, 5 mm back) and turned 15° about y towards the camera
// axis, which it crosses at 560 mm.
inline Calibration SyntheticColumnCalibration() {
  Calibration c;
  c.camera.width = 1280;
  c.camera.height = 1024;
  c.camera.K << 1400.0, 0.0, 641.3, 0.0, 1400.5, 509.8, 0.0, 0.0, 1.0;
  c.camera.dist = {-0.28, 0.14, 1.2e-3, -9e-4, -0.05};
  c.projector.width = 1280;
  c.projector.height = 800;
  c.projector.K << 1600.0, 0.0, 637.2, 0.0, 1601.0, 402.5, 0.0, 0.0, 1.0;
  c.projector.dist = {0.16, -0.32, -1.1e-3, 8e-4, 0.45};
  const Eigen::Matrix3d cam_from_proj = RotationAbout(Eigen::Vector3d::UnitY(), -15.0);
  const Eigen::Vector3d centre(150.0, 3.0, -5.0);
  c.R = cam_from_proj.transpose();
  c.T = -c.R * centre;
  return c;
}

// The same scanner with a camera of 1/factor the resolution (faster tests).
inline Calibration Downscaled(Calibration c, int factor) {
  c.camera.width /= factor;
  c.camera.height /= factor;
  for (int col = 0; col < 3; ++col) c.camera.K(0, col) /= factor;
  for (int col = 0; col < 3; ++col) c.camera.K(1, col) /= factor;
  c.camera.K(0, 2) += 0.5 / factor - 0.5;  // pixel centres at integers
  c.camera.K(1, 2) += 0.5 / factor - 0.5;
  return c;
}

// A surface as the depth z at which the camera ray (x, y, 1) meets it (NaN: missed).
using Scene = std::function<double(const Eigen::Vector3d& ray)>;

inline Scene Plane(const Eigen::Vector3d& normal, const Eigen::Vector3d& through) {
  const Eigen::Vector3d n = normal.normalized();
  return [n, d = n.dot(through)](const Eigen::Vector3d& ray) { return d / n.dot(ray); };
}

inline Scene Sphere(const Eigen::Vector3d& centre, double radius) {
  return [centre, radius](const Eigen::Vector3d& ray) {
    const double a = ray.squaredNorm(), b = ray.dot(centre);
    const double disc = b * b - a * (centre.squaredNorm() - radius * radius);
    return disc >= 0 ? (b - std::sqrt(disc)) / a : std::numeric_limits<double>::quiet_NaN();
  };
}

// Exact camera rays of every pixel (by PinholeModel, checked against OpenCV in camera_test).
inline cv::Mat_<cv::Vec3d> CameraRays(const PinholeModel& camera) {
  cv::Mat_<cv::Vec3d> rays(camera.height, camera.width);
  ParallelForRows(camera.height, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y)
      for (int x = 0; x < camera.width; ++x) {
        const Eigen::Vector3d r = camera.Ray({double(x), double(y)});
        rays(y, x) = cv::Vec3d(r(0), r(1), r(2));
      }
  });
  return rays;
}

inline Eigen::Vector3d E(const cv::Vec3d& v) { return {v[0], v[1], v[2]}; }
inline Eigen::Vector3d E(const cv::Vec3f& v) { return {v[0], v[1], v[2]}; }

}  // namespace fringe::testing
