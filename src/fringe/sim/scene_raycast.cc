// Ray casting against the objects of a scene in closed form (double precision); meshes by
// brute force over their triangles (SceneTracer, tracer.h, is the fast path for meshes).
#include "fringe/sim/scene.h"

#include <Eigen/Geometry>

#include <cmath>
#include <limits>
#include <utility>

namespace fringe {

void Primitive::PlaneAxes(Eigen::Vector3d* e1, Eigen::Vector3d* e2) const {
  const Eigen::Vector3d n = normal.normalized();
  Eigen::Vector3d a = Eigen::Vector3d::UnitX() - n.x() * n;
  if (a.norm() < 1e-3) a = Eigen::Vector3d::UnitY() - n.y() * n;
  *e1 = a.normalized();
  *e2 = n.cross(*e1);
}

bool IntersectRay(const Primitive& p,
                  const Eigen::Vector3d& origin,
                  const Eigen::Vector3d& direction,
                  double t_min,
                  double t_max,
                  RayHit* hit) {
  switch (p.kind) {
    case PrimitiveKind::kPlane: {
      // n·(o + t d - c) = 0.
      const Eigen::Vector3d n = p.normal.normalized();
      const double denom = n.dot(direction);
      if (denom == 0.0) return false;
      const double t = n.dot(p.center - origin) / denom;
      if (!(t > t_min && t < t_max)) return false;
      const Eigen::Vector3d x = origin + t * direction;
      if (p.half_size > 0.0) {
        Eigen::Vector3d e1, e2;
        p.PlaneAxes(&e1, &e2);
        const Eigen::Vector3d r = x - p.center;
        if (std::abs(r.dot(e1)) > p.half_size || std::abs(r.dot(e2)) > p.half_size) return false;
      }
      hit->t = t;
      hit->point = x;
      hit->normal = n;
      return true;
    }
    case PrimitiveKind::kSphere: {
      // |o + t d - c|² = r²: a t² + 2 b t + c0 = 0, roots (-b ± sqrt(b² - a c0)) / a.
      const Eigen::Vector3d oc = origin - p.center;
      const double a = direction.squaredNorm();
      const double b = oc.dot(direction);
      const double c0 = oc.squaredNorm() - p.radius * p.radius;
      const double disc = b * b - a * c0;
      if (!(disc >= 0.0) || a == 0.0) return false;
      const double s = std::sqrt(disc);
      // Numerically stable roots: q = -(b + sign(b)·s); t1 = q / a, t2 = c0 / q.
      const double q = -(b + std::copysign(s, b));
      double t0 = q / a;
      double t1 = q != 0.0 ? c0 / q : t0;
      if (t0 > t1) std::swap(t0, t1);
      double t = t0;
      if (!(t > t_min)) t = t1;
      if (!(t > t_min && t < t_max)) return false;
      hit->t = t;
      hit->point = origin + t * direction;
      hit->normal = (hit->point - p.center) / p.radius;
      hit->normal.normalize();
      return true;
    }
    case PrimitiveKind::kBox: {
      // Slab test in the box frame: X_box = R^T (X - c).
      const Eigen::Vector3d o = p.rotation.transpose() * (origin - p.center);
      const Eigen::Vector3d d = p.rotation.transpose() * direction;
      const Eigen::Vector3d h = 0.5 * p.size;
      double t_near = -std::numeric_limits<double>::infinity();
      double t_far = std::numeric_limits<double>::infinity();
      int axis_near = -1, axis_far = -1;
      for (int k = 0; k < 3; ++k) {
        if (d[k] == 0.0) {
          if (o[k] < -h[k] || o[k] > h[k]) return false;
          continue;
        }
        double ta = (-h[k] - o[k]) / d[k];
        double tb = (h[k] - o[k]) / d[k];
        if (ta > tb) std::swap(ta, tb);
        if (ta > t_near) {
          t_near = ta;
          axis_near = k;
        }
        if (tb < t_far) {
          t_far = tb;
          axis_far = k;
        }
      }
      if (!(t_near <= t_far)) return false;
      double t = t_near;
      int axis = axis_near;
      if (!(t > t_min)) {
        t = t_far;
        axis = axis_far;
      }
      if (!(t > t_min && t < t_max) || axis < 0) return false;
      const Eigen::Vector3d xb = o + t * d;
      Eigen::Vector3d nb = Eigen::Vector3d::Zero();
      nb[axis] = xb[axis] > 0.0 ? 1.0 : -1.0;
      hit->t = t;
      hit->point = origin + t * direction;
      hit->normal = p.rotation * nb;
      return true;
    }
    case PrimitiveKind::kMesh: {
      // Brute force in the object frame (Möller–Trumbore); SceneTracer uses Embree instead.
      if (!p.mesh) return false;
      const Eigen::Vector3d o = p.rotation.transpose() * (origin - p.center) / p.scale;
      const Eigen::Vector3d d = p.rotation.transpose() * direction / p.scale;
      const TriangleMesh& m = *p.mesh;
      bool any = false;
      double best = t_max;
      for (size_t i = 0; i < m.triangles.size(); ++i) {
        const Eigen::Vector3d a = m.vertices[m.triangles[i][0]].cast<double>();
        const Eigen::Vector3d e1 = m.vertices[m.triangles[i][1]].cast<double>() - a;
        const Eigen::Vector3d e2 = m.vertices[m.triangles[i][2]].cast<double>() - a;
        const Eigen::Vector3d q = d.cross(e2);
        const double det = e1.dot(q);
        if (det == 0.0) continue;
        const double inv = 1.0 / det;
        const Eigen::Vector3d sv = o - a;
        const double b1 = sv.dot(q) * inv;
        if (b1 < 0.0 || b1 > 1.0) continue;
        const Eigen::Vector3d r = sv.cross(e1);
        const double b2 = d.dot(r) * inv;
        if (b2 < 0.0 || b1 + b2 > 1.0) continue;
        const double t = e2.dot(r) * inv;
        if (!(t > t_min && t < best)) continue;
        best = t;
        any = true;
        hit->t = t;
        hit->point = origin + t * direction;
        hit->normal = (p.rotation * e1.cross(e2)).normalized();
        hit->triangle = static_cast<int>(i);
      }
      return any;
    }
  }
  return false;
}

bool IntersectScene(std::span<const Primitive> objects,
                    const Eigen::Vector3d& origin,
                    const Eigen::Vector3d& direction,
                    double t_min,
                    double t_max,
                    RayHit* hit) {
  bool any = false;
  RayHit candidate;
  for (size_t i = 0; i < objects.size(); ++i) {
    if (IntersectRay(objects[i], origin, direction, t_min, t_max, &candidate)) {
      t_max = candidate.t;
      candidate.object = static_cast<int>(i);
      *hit = candidate;
      any = true;
    }
  }
  return any;
}

bool AnyIntersection(std::span<const Primitive> objects,
                     const Eigen::Vector3d& origin,
                     const Eigen::Vector3d& direction,
                     double t_min,
                     double t_max) {
  RayHit candidate;
  for (const Primitive& p : objects) {
    if (IntersectRay(p, origin, direction, t_min, t_max, &candidate)) return true;
  }
  return false;
}

}  // namespace fringe
