// Ray casting against a whole scene: analytic primitives in closed form (double precision)
// and triangle meshes through an Embree BVH, the mesh hit refined in double on its triangle.
#pragma once

#include "fringe/sim/scene.h"

#include <Eigen/Core>

#include <memory>
#include <span>
#include <vector>

namespace fringe {

/// Built once per scene; Intersect and Occluded are thread-safe and allocation-free.
class SceneTracer {
 public:
  /// Builds the BVH of the mesh objects (world-space vertices: center + rotation·scale·v).
  /// Throws InvalidArgumentError when an object is not valid, Error when Embree fails.
  explicit SceneTracer(std::span<const Primitive> objects);
  ~SceneTracer();
  SceneTracer(const SceneTracer&) = delete;
  SceneTracer& operator=(const SceneTracer&) = delete;

  /// Nearest hit for t in (t_min, t_max) over every object; `hit->normal` is the outward
  /// (mesh: interpolated vertex) normal, `hit->object` the object index. Returns false when
  /// there is none.
  bool Intersect(const Eigen::Vector3d& origin,
                 const Eigen::Vector3d& direction,
                 double t_min,
                 double t_max,
                 RayHit* hit) const;
  /// True when any object intersects the ray for t in (t_min, t_max).
  bool Occluded(const Eigen::Vector3d& origin,
                const Eigen::Vector3d& direction,
                double t_min,
                double t_max) const;

  long triangle_count() const { return triangle_count_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  long triangle_count_ = 0;
};

/// Texture coordinates of a primitive's point (planar map of the object frame, in tiles).
Eigen::Vector2d PlanarTexcoord(const Primitive& primitive, const Eigen::Vector3d& point);

/// Albedo at a hit: albedo·texture(texcoord) (bilinear, repeated), or albedo without texture.
double AlbedoAt(const Primitive& primitive, const RayHit& hit);

}  // namespace fringe
