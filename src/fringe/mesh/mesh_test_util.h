// Synthetic organized maps for the mesh tests: a pinhole camera (focal length f px, principal
// point at the image centre) looking along +z at an analytic surface.
#pragma once

#include "fringe/mesh/organized.h"

#include <opencv2/core.hpp>

#include <cmath>
#include <functional>
#include <random>

namespace fringe::mesh_test {

/// The camera ray of pixel (c, r): ((c − cx)/f, (r − cy)/f, 1).
inline Eigen::Vector3f Ray(int c, int r, int width, int height, float focal_px) {
  return {(static_cast<float>(c) - 0.5f * (width - 1)) / focal_px,
          (static_cast<float>(r) - 0.5f * (height - 1)) / focal_px,
          1.0f};
}

/// Map of the surface z = depth(x_ray, y_ray) seen along each ray: depth gives the z of the
/// ray's hit from the ray's normalised coordinates (x/z, y/z). NaN depth = invalid.
inline OrganizedMap MapOf(int width,
                          int height,
                          float focal_px,
                          const std::function<float(float, float)>& depth_of_ray) {
  OrganizedMap map;
  map.xyz.create(height, width, CV_32FC3);
  map.valid.create(height, width, CV_8UC1);
  for (int r = 0; r < height; ++r) {
    for (int c = 0; c < width; ++c) {
      const Eigen::Vector3f ray = Ray(c, r, width, height, focal_px);
      const float z = depth_of_ray(ray.x(), ray.y());
      const Eigen::Vector3f p = z * ray;
      map.xyz.at<cv::Vec3f>(r, c) =
          std::isfinite(z) ? cv::Vec3f(p.x(), p.y(), p.z()) : cv::Vec3f(NAN, NAN, NAN);
      map.valid.at<std::uint8_t>(r, c) = std::isfinite(z);
    }
  }
  return map;
}

/// Depth of the plane through (0, 0, z0) whose normal is tilted by `tilt_rad` about the
/// y axis, along the ray (x, y, 1).
inline std::function<float(float, float)> TiltedPlane(float z0, double tilt_rad) {
  const float t = static_cast<float>(std::tan(tilt_rad));
  return [z0, t](float x, float) { return z0 / (1.0f - t * x); };
}

}  // namespace fringe::mesh_test
