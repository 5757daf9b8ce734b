// Scenes of the virtual scanner: a calibrated camera + projector, analytic primitives
// (planes, spheres, oriented boxes), illumination and sensor settings (docs/simulation.md).
//
// Everything is in the camera frame, millimetres (DESIGN.md §2). Ray casting is analytic and
// in double precision.
#pragma once

#include "fringe/geometry/camera.h"

#include <Eigen/Core>

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace fringe {

enum class PrimitiveKind { kPlane, kSphere, kBox };

/// "plane", "sphere" or "box".
const char* ToString(PrimitiveKind kind);

/// An analytic, opaque, Lambertian object. Only the fields of its `kind` are meaningful.
struct Primitive {
  std::string name;  ///< e.g. "sphere_a"; free text.
  PrimitiveKind kind = PrimitiveKind::kSphere;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();    ///< mm. Sphere/box centre; plane point
                                                       ///< (centre of its square when finite).
  double radius = 0.0;                                 ///< sphere: mm, > 0.
  Eigen::Vector3d normal = -Eigen::Vector3d::UnitZ();  ///< plane: normal (any length > 0).
  double half_size = 0.0;  ///< plane: half side of a square extent, mm; 0 = infinite plane.
  Eigen::Vector3d size = Eigen::Vector3d::Zero();  ///< box: edge lengths along its axes, mm.
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  ///< box: world_from_box rotation.
  double albedo = 0.8;                                     ///< diffuse reflectance in [0, 1].

  /// Geometry finite and in range (radius > 0, |normal| > 0, size > 0, proper rotation,
  /// half_size >= 0, albedo in [0, 1]). On failure returns false and says why, naming the
  /// field (e.g. "radius: must be finite and > 0 (got -5)").
  bool IsValid(std::string* why) const;

  /// Plane: the two in-plane unit axes (e1, e2) that bound its square extent. e1 is the
  /// camera x axis projected onto the plane (the y axis when x is nearly normal to it),
  /// e2 = n × e1 with n the unit normal.
  void PlaneAxes(Eigen::Vector3d* e1, Eigen::Vector3d* e2) const;
};

/// The camera sensor: noise, gain, bit depth.
struct SensorOptions {
  int bit_depth = 8;            ///< 8 or 16; output DN range [0, 2^bit_depth - 1].
  double noise_sigma_dn = 1.0;  ///< Gaussian read noise σ, output DN, >= 0.
  double gain = 1.0;            ///< multiplies every radiometric term, > 0.
  uint64_t seed = 1;            ///< noise seed; same seed, same images.

  bool IsValid(std::string* why) const;
};

/// Projector and ambient light.
struct IlluminationOptions {
  /// Camera DN of a white projector pixel on an albedo-1 surface facing the projector at the
  /// reference distance (gain 1), >= 0.
  double projector_dn = 200.0;
  double ambient_dn = 10.0;   ///< DN of ambient light on an albedo-1 surface (gain 1), >= 0.
  double black_level = 0.02;  ///< projector output for pattern value 0, fraction of white, [0, 1).
  bool inverse_square_falloff = true;  ///< scale projector light by (d_ref / distance)².
  /// d_ref, mm, >= 0; 0 = distance from the projector centre to the scene centre (the mean of
  /// the objects' centres).
  double reference_distance_mm = 0.0;

  bool IsValid(std::string* why) const;
};

/// A static scene seen by a calibrated camera + projector.
struct Scene {
  Calibration calibration;
  std::vector<Primitive> objects;
  IlluminationOptions illumination;
  SensorOptions sensor;

  /// Valid calibration, at least one object, every object, the illumination and the sensor
  /// valid. On failure returns false and says why, naming the key, e.g.
  /// "objects[1] (ball): radius: must be finite and > 0 (got -5)".
  bool IsValid(std::string* why) const;

  /// Mean of the objects' centres, mm, camera frame.
  Eigen::Vector3d Center() const;
  /// d_ref of the inverse-square falloff: illumination.reference_distance_mm, or when 0 the
  /// distance from the projector centre to Center(), mm.
  double ReferenceDistanceMm() const;
};

/// Reads a fringe-scene/1 JSON file (docs/simulation.md) and validates it. Throws IoError
/// when unreadable, FormatError naming the file and key otherwise, e.g.
/// "scene.json: objects[2].kind: unknown kind \"cone\" (expected plane, sphere or box)".
Scene ReadSceneJson(const std::filesystem::path& path);

/// Writes a fringe-scene/1 file with the calibration inline. Throws InvalidArgumentError when
/// the scene is not valid, IoError when the file cannot be written.
void WriteSceneJson(const Scene& scene, const std::filesystem::path& path);

/// The names MakeBuiltInScene knows: "demo", "sphere", "plane", "ball-bar".
std::vector<std::string> BuiltInSceneNames();

/// A ready-made scene: 1280×1024 camera (f = 1500 px, mild distortion), 1280×800 projector
/// (f = 1050 px, mild distortion), baseline 150 mm along x, ≈ 16-17° triangulation angle, objects
/// at 400-600 mm. "demo": a sphere resting on a plane plus a ball bar; "sphere": one sphere;
/// "plane": a tilted plane filling the view; "ball-bar": two spheres 200 mm apart joined by a
/// thin rod. Throws InvalidArgumentError listing the names for an unknown name.
Scene MakeBuiltInScene(const std::string& name);

/// `scene` with its camera resampled to `width` pixels across the same field of view:
/// scale s = width / camera.width, height = round(camera.height·s), fx, fy ×= s,
/// c = (c + 0.5)·s - 0.5 (pixel centres at integers); distortion (normalized) unchanged.
/// Throws InvalidArgumentError when width < 8 or the height would be < 8.
Scene WithCameraWidth(const Scene& scene, int width);

/// A ray hit: ray parameter, point, outward unit normal, index of the object hit.
struct RayHit {
  double t = 0.0;                                    ///< origin + t·direction = point.
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   ///< mm.
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  ///< unit; plane: its normal as given
                                                     ///< (normalized), sphere/box: outward.
  int object = -1;                                   ///< index into the object list.
};

/// Nearest intersection of the ray origin + t·direction, t in (t_min, t_max), with one
/// primitive (closed-form: plane, sphere quadratic, slab test for the oriented box).
/// `direction` need not be unit (t is in its units). Returns false when there is none;
/// `hit->object` is left unchanged.
bool IntersectRay(const Primitive& primitive,
                  const Eigen::Vector3d& origin,
                  const Eigen::Vector3d& direction,
                  double t_min,
                  double t_max,
                  RayHit* hit);

/// Nearest intersection with all `objects`, t in (t_min, t_max); `hit->object` = index.
bool IntersectScene(std::span<const Primitive> objects,
                    const Eigen::Vector3d& origin,
                    const Eigen::Vector3d& direction,
                    double t_min,
                    double t_max,
                    RayHit* hit);

/// True when any object intersects the ray for t in (t_min, t_max) (shadow rays).
bool AnyIntersection(std::span<const Primitive> objects,
                     const Eigen::Vector3d& origin,
                     const Eigen::Vector3d& direction,
                     double t_min,
                     double t_max);

}  // namespace fringe
