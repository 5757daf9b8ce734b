// Synthetic views of an analytic sphere for the merge tests and benchmarks: pinhole cameras
// (optionally distorted) on a ring around the sphere and above and below it, each pixel's map
// point the exact ray–sphere hit, optionally moved along its ray by Gaussian noise.
#pragma once

#include "fringe/merge/view.h"

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cmath>
#include <random>
#include <vector>

namespace fringe::merge_test {

struct SphereScene {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  ///< world frame, mm.
  double radius_mm = 25.0;
  double distance_mm = 120.0;  ///< camera centre to sphere centre.
  int width = 320;
  int height = 240;
  double focal_px = 300.0;
  std::vector<double> dist;  ///< the cameras' distortion (OpenCV order), or none.
  int ring_views = 6;        ///< on the equator, evenly spaced.
  bool top_and_bottom = true;
};

inline PinholeModel SceneCamera(const SphereScene& scene) {
  PinholeModel camera;
  camera.width = scene.width;
  camera.height = scene.height;
  camera.K << scene.focal_px, 0, 0.5 * (scene.width - 1), 0, scene.focal_px,
      0.5 * (scene.height - 1), 0, 0, 1;
  camera.dist = scene.dist;
  return camera;
}

/// A camera at `position` (world) looking at `target`: OpenCV axes, x right, y down.
inline Eigen::Isometry3d LookAt(const Eigen::Vector3d& position, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - position).normalized();
  Eigen::Vector3d up(0, 0, 1);
  if (std::abs(z.dot(up)) > 0.99) up = Eigen::Vector3d(0, 1, 0);
  const Eigen::Vector3d x = up.cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() << x, y, z;
  pose.translation() = position;
  return pose;
}

/// The world-frame camera centres of the scene's views, in view order.
inline std::vector<Eigen::Vector3d> ViewPositions(const SphereScene& scene) {
  std::vector<Eigen::Vector3d> positions;
  for (int i = 0; i < scene.ring_views; ++i) {
    const double a = 2.0 * M_PI * i / scene.ring_views;
    positions.push_back(scene.centre +
                        scene.distance_mm * Eigen::Vector3d(std::cos(a), std::sin(a), 0.0));
  }
  if (scene.top_and_bottom) {
    positions.push_back(scene.centre + Eigen::Vector3d(0, 0, scene.distance_mm));
    positions.push_back(scene.centre - Eigen::Vector3d(0, 0, scene.distance_mm));
  }
  return positions;
}

/// Colour of the texture at a world point: a smooth field, RGB = 128 + 100 · (p − centre) / R.
inline Eigen::Vector3d SurfaceColor(const SphereScene& scene, const Eigen::Vector3d& p) {
  return Eigen::Vector3d::Constant(128.0) + 100.0 * (p - scene.centre) / scene.radius_mm;
}

struct ViewSettings {
  double noise_sigma_mm = 0.0;  ///< Gaussian noise along each ray, mm.
  bool sigma_map = false;       ///< fill MergeView::sigma with noise_sigma_mm.
  bool texture = false;         ///< CV_8UC3 BGR texture of SurfaceColor.
  bool normals = false;         ///< exact normals in the map.
};

/// The view of the sphere from camera pose `world_from_view`.
inline MergeView SphereView(const SphereScene& scene,
                            const Eigen::Isometry3d& world_from_view,
                            const ViewSettings& settings,
                            std::mt19937_64* rng) {
  MergeView view;
  view.camera = SceneCamera(scene);
  view.world_from_view = world_from_view;
  const Eigen::Vector3d centre = world_from_view.inverse() * scene.centre;
  const int w = scene.width, h = scene.height;
  view.map.xyz.create(h, w, CV_32FC3);
  view.map.valid.create(h, w, CV_8UC1);
  if (settings.texture) view.map.texture = cv::Mat(h, w, CV_8UC3, cv::Scalar::all(0));
  if (settings.normals) view.map.normals.create(h, w, CV_32FC3);
  if (settings.sigma_map) {
    view.sigma = cv::Mat(h, w, CV_32FC1, cv::Scalar(settings.noise_sigma_mm));
  }
  std::normal_distribution<double> noise(0.0, 1.0);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int r = 0; r < h; ++r) {
    for (int c = 0; c < w; ++c) {
      const Eigen::Vector3d ray = view.camera.Ray({double(c), double(r)}).normalized();
      const double b = ray.dot(centre);
      const double disc = b * b - (centre.squaredNorm() - scene.radius_mm * scene.radius_mm);
      if (!(disc >= 0.0)) {
        view.map.xyz.at<cv::Vec3f>(r, c) = cv::Vec3f(nan, nan, nan);
        view.map.valid.at<std::uint8_t>(r, c) = 0;
        if (settings.normals) view.map.normals.at<cv::Vec3f>(r, c) = cv::Vec3f(nan, nan, nan);
        continue;
      }
      const double t = b - std::sqrt(disc);
      const Eigen::Vector3d exact = t * ray;
      const Eigen::Vector3d p =
          (t + (settings.noise_sigma_mm > 0.0 ? settings.noise_sigma_mm * noise(*rng) : 0.0)) * ray;
      view.map.xyz.at<cv::Vec3f>(r, c) = cv::Vec3f(p.x(), p.y(), p.z());
      view.map.valid.at<std::uint8_t>(r, c) = 1;
      if (settings.normals) {
        const Eigen::Vector3d n = (exact - centre).normalized();
        view.map.normals.at<cv::Vec3f>(r, c) = cv::Vec3f(n.x(), n.y(), n.z());
      }
      if (settings.texture) {
        const Eigen::Vector3d rgb = SurfaceColor(scene, world_from_view * exact);
        view.map.texture.at<cv::Vec3b>(r, c) = cv::Vec3b(cv::saturate_cast<std::uint8_t>(rgb.z()),
                                                         cv::saturate_cast<std::uint8_t>(rgb.y()),
                                                         cv::saturate_cast<std::uint8_t>(rgb.x()));
      }
    }
  }
  return view;
}

/// Every view of the scene.
inline std::vector<MergeView> SphereViews(const SphereScene& scene,
                                          const ViewSettings& settings,
                                          std::mt19937_64* rng) {
  std::vector<MergeView> views;
  for (const Eigen::Vector3d& position : ViewPositions(scene)) {
    views.push_back(SphereView(scene, LookAt(position, scene.centre), settings, rng));
  }
  return views;
}

/// A benchmark scene in one camera's frame (the world frame): a sphere of radius R (mm)
/// centred at (0, 0, z_sphere) in front of the plane z = z_plane + slope · x that fills the
/// rest of the image. Every pixel is valid; the sphere's silhouette is a depth edge.
struct PlaneAndSphere {
  int width = 1280;
  int height = 1024;
  double focal_px = 2400.0;
  double radius_mm = 60.0;
  double sphere_z_mm = 400.0;
  double plane_z_mm = 480.0;
  double plane_slope = 0.1;
};

inline MergeView PlaneAndSphereView(const PlaneAndSphere& scene) {
  MergeView view;
  view.camera.width = scene.width;
  view.camera.height = scene.height;
  view.camera.K << scene.focal_px, 0, 0.5 * (scene.width - 1), 0, scene.focal_px,
      0.5 * (scene.height - 1), 0, 0, 1;
  view.map.xyz.create(scene.height, scene.width, CV_32FC3);
  const Eigen::Vector3d centre(0, 0, scene.sphere_z_mm);
  for (int r = 0; r < scene.height; ++r) {
    for (int c = 0; c < scene.width; ++c) {
      const Eigen::Vector3d ray = view.camera.Ray({double(c), double(r)});  // (x, y, 1)
      const Eigen::Vector3d d = ray.normalized();
      const double b = d.dot(centre);
      const double disc = b * b - (centre.squaredNorm() - scene.radius_mm * scene.radius_mm);
      Eigen::Vector3d p;
      if (disc >= 0.0) {
        p = (b - std::sqrt(disc)) * d;
      } else {
        p = scene.plane_z_mm / (1.0 - scene.plane_slope * ray.x()) * ray;
      }
      view.map.xyz.at<cv::Vec3f>(r, c) = cv::Vec3f(p.x(), p.y(), p.z());
    }
  }
  return view;
}

/// Distances of mesh vertices to the sphere: RMS and max of |‖v − c‖ − R|.
struct SphereError {
  double rms_mm = 0.0;
  double max_mm = 0.0;
  long count = 0;
};

template <typename Vertices>
SphereError ErrorToSphere(const SphereScene& scene, const Vertices& vertices) {
  SphereError e;
  double sum2 = 0.0;
  for (const auto& v : vertices) {
    const double d = std::abs((v.template cast<double>() - scene.centre).norm() - scene.radius_mm);
    sum2 += d * d;
    e.max_mm = std::max(e.max_mm, d);
    ++e.count;
  }
  if (e.count > 0) e.rms_mm = std::sqrt(sum2 / e.count);
  return e;
}

}  // namespace fringe::merge_test
