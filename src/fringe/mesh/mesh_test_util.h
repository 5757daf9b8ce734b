// Synthetic organized maps for the mesh tests: a pinhole camera (focal length f px, principal
// point at the image centre) looking along +z at an analytic surface.
#pragma once

#include "fringe/mesh/organized.h"

#include <opencv2/core.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <random>
#include <utility>
#include <vector>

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

/// An icosphere of radius R about `centre`: the icosahedron (outward, counter-clockwise) with
/// its edges split at their midpoints `level` times and every vertex pushed onto the sphere.
/// #T = 20 · 4^level; level 4: 2562 vertices, edges ≈ 0.066 R. `unit` (optional) receives
/// the unit directions of the vertices, in vertex order.
inline SurfaceMesh IcosphereMesh(double radius,
                                 int level,
                                 const Eigen::Vector3d& centre = Eigen::Vector3d::Zero(),
                                 std::vector<Eigen::Vector3d>* unit = nullptr) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v = {{-1, t, 0},
                                    {1, t, 0},
                                    {-1, -t, 0},
                                    {1, -t, 0},
                                    {0, -1, t},
                                    {0, 1, t},
                                    {0, -1, -t},
                                    {0, 1, -t},
                                    {t, 0, -1},
                                    {t, 0, 1},
                                    {-t, 0, -1},
                                    {-t, 0, 1}};
  std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                    {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                    {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                    {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (Eigen::Vector3d& p : v) p.normalize();
  for (int l = 0; l < level; ++l) {
    std::map<std::pair<int, int>, int> midpoints;
    const auto midpoint = [&](int a, int b) {
      const std::pair<int, int> key(std::min(a, b), std::max(a, b));
      const auto it = midpoints.find(key);
      if (it != midpoints.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return midpoints[key] = static_cast<int>(v.size()) - 1;
    };
    std::vector<Eigen::Vector3i> next;
    for (const Eigen::Vector3i& g : f) {
      const int ab = midpoint(g(0), g(1)), bc = midpoint(g(1), g(2)), ca = midpoint(g(2), g(0));
      next.emplace_back(g(0), ab, ca);
      next.emplace_back(g(1), bc, ab);
      next.emplace_back(g(2), ca, bc);
      next.emplace_back(ab, bc, ca);
    }
    f = std::move(next);
  }
  SurfaceMesh mesh;
  for (const Eigen::Vector3d& p : v) mesh.vertices.push_back((centre + radius * p).cast<float>());
  mesh.triangles = f;
  if (unit != nullptr) *unit = v;
  return mesh;
}

/// An n × n vertex grid of pitch `spacing` in the plane z = 0 from `origin`, two triangles
/// per cell, counter-clockwise about +z.
inline SurfaceMesh GridMesh(int n,
                            float spacing = 1.0f,
                            const Eigen::Vector3f& origin = Eigen::Vector3f::Zero()) {
  SurfaceMesh mesh;
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) {
      mesh.vertices.push_back(
          origin + spacing * Eigen::Vector3f(static_cast<float>(c), static_cast<float>(r), 0.0f));
    }
  }
  for (int r = 0; r + 1 < n; ++r) {
    for (int c = 0; c + 1 < n; ++c) {
      const int a = r * n + c;
      mesh.triangles.emplace_back(a, a + 1, a + n + 1);
      mesh.triangles.emplace_back(a, a + n + 1, a + n);
    }
  }
  return mesh;
}

}  // namespace fringe::mesh_test
