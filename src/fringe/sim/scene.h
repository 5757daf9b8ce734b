// Scenes of the virtual scanner: a calibrated camera + projector, analytic primitives
// (planes, spheres, oriented boxes) and triangle meshes, each with a pose, albedo (constant
// or textured) and an optional specular lobe; camera optics, projector model, illumination,
// sensor and per-frame motion (docs/simulation.md).
//
// Everything is in the camera frame, millimetres (DESIGN.md §2). Primitives are intersected
// in closed form in double precision; meshes through Embree, refined in double.
#pragma once

#include "fringe/geometry/camera.h"
#include "fringe/sim/mesh.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace fringe {

enum class PrimitiveKind { kPlane, kSphere, kBox, kMesh };

/// "plane", "sphere", "box" or "mesh".
const char* ToString(PrimitiveKind kind);
/// Inverse of ToString. Throws InvalidArgumentError `unknown kind "x" (expected one of plane,
/// ...)`.
PrimitiveKind ParsePrimitiveKind(const std::string& name);

/// An opaque object: an analytic primitive or a triangle mesh. Only the fields of its `kind`
/// are meaningful, except the surface fields (albedo, texture, specular) shared by all.
struct Primitive {
  std::string name;  ///< e.g. "sphere_a"; free text.
  PrimitiveKind kind = PrimitiveKind::kSphere;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();    ///< mm. Sphere/box centre; plane point
                                                       ///< (centre of its square when finite).
  double radius = 0.0;                                 ///< sphere: mm, > 0.
  Eigen::Vector3d normal = -Eigen::Vector3d::UnitZ();  ///< plane: normal (any length > 0).
  double half_size = 0.0;  ///< plane: half side of a square extent, mm; 0 = infinite plane.
  Eigen::Vector3d size = Eigen::Vector3d::Zero();  ///< box: edge lengths along its axes, mm.
  /// box, mesh: world_from_object rotation (sphere: orientation of its texture).
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  double albedo = 0.8;  ///< diffuse reflectance in [0, 1].

  /// mesh: the triangles in the object frame; world point = center + rotation·(scale·v).
  std::shared_ptr<const TriangleMesh> mesh;
  /// mesh: the file `mesh` was read from (kept for WriteSceneJson); empty for a generated mesh.
  std::filesystem::path mesh_file;
  double scale = 1.0;  ///< mesh: object units → mm, > 0.

  /// Optional albedo texture: CV_32FC1 in [0, 1], multiplies `albedo`. Meshes with uvs use
  /// them (v down the image); other objects use a planar map of the object frame's (x, y)
  /// (plane: its axes e1, e2) over a square of `texture_size_mm`, centred, repeated.
  std::shared_ptr<const cv::Mat> texture;
  std::filesystem::path texture_file;  ///< where `texture` came from; empty when generated.
  double texture_size_mm = 10.0;       ///< planar map: side of one texture tile, mm, > 0.

  /// Normalised Blinn–Phong lobe: the BRDF is (albedo + specular·(m + 8)/8·(n·h)^m)/π, with
  /// h the half vector between the directions to the projector and to the camera,
  /// m = shininess. specular >= 0; 0 = Lambertian.
  double specular = 0.0;
  double shininess = 50.0;  ///< Blinn–Phong exponent m, > 0.

  /// Sub-surface scattering of the projected light (enamel, skin, wax): a fraction
  /// `subsurface_fraction` in [0, 1] of the diffusely reflected projector light leaves the
  /// surface spread by a Gaussian of σ = `subsurface_sigma_mm` (>= 0) over the surface, the
  /// rest where it entered. A fringe of period p on the surface keeps the modulation
  /// (1 − f) + f·exp(−2π²σ²/p²). 0 = an opaque surface.
  double subsurface_fraction = 0.0;
  double subsurface_sigma_mm = 0.0;

  /// Geometry finite and in range (radius > 0, |normal| > 0, size > 0, proper rotation,
  /// half_size >= 0, albedo in [0, 1], a valid mesh, scale > 0, specular >= 0,
  /// shininess > 0, texture CV_32FC1, subsurface_fraction in [0, 1], subsurface_sigma_mm
  /// finite and >= 0). On failure returns false and says why, naming the field (e.g.
  /// "radius: must be finite and > 0 (got -5)").
  bool IsValid(std::string* why) const;

  /// Plane: the two in-plane unit axes (e1, e2) that bound its square extent. e1 is the
  /// camera x axis projected onto the plane (the y axis when x is nearly normal to it),
  /// e2 = n × e1 with n the unit normal.
  void PlaneAxes(Eigen::Vector3d* e1, Eigen::Vector3d* e2) const;
};

enum class NoiseModel {
  kGaussian,  ///< additive Gaussian σ = noise_sigma_dn, then rounding (signal independent).
  kPhysical,  ///< shot noise (Poisson, full well) + read noise (electrons) + quantization.
};
/// "gaussian" or "physical".
const char* ToString(NoiseModel model);
/// Throws InvalidArgumentError listing the names.
NoiseModel ParseNoiseModel(const std::string& name);

/// The camera sensor: exposure, gain, noise, bit depth, response.
struct SensorOptions {
  /// 8, 10, 12 or 16; output DN range [0, 2^bit_depth − 1]; 8 → CV_8UC1, others CV_16UC1.
  int bit_depth = 8;
  NoiseModel noise_model = NoiseModel::kGaussian;
  double noise_sigma_dn = 1.0;  ///< gaussian: additive σ, output DN, >= 0.
  /// physical: electrons at which a pixel saturates (at gain 1 the full well is full scale,
  /// 2^bit_depth − 1 DN), > 0. The conversion factor is K = gain·(2^bits − 1)/full_well_e DN
  /// per electron.
  double full_well_e = 10000.0;
  double read_noise_e = 5.0;  ///< physical: read noise σ, electrons, >= 0.
  double gain = 1.0;          ///< multiplies every radiometric term, > 0.
  double exposure = 1.0;      ///< relative exposure time: multiplies all light, > 0.
  /// Response curve applied to the noisy linear signal before quantization:
  /// DN = max·(DN_linear/max)^response_gamma, > 0; 1 = linear.
  double response_gamma = 1.0;
  uint64_t seed = 1;  ///< noise seed; same seed, same images.

  bool IsValid(std::string* why) const;
  /// 2^bit_depth − 1.
  double MaxDn() const;
};

/// Camera optics beyond the pinhole model of the calibration.
struct CameraOptions {
  /// Samples per pixel, n² (1, 4, 9, 16, ...): the n × n midpoint grid over the pixel area
  /// (box pixel, 100 % fill factor), each with its own jittered lens position (stratified,
  /// randomly paired) when f_number > 0.
  int samples_per_pixel = 1;
  /// Pixel-grid projector: each sample integrates the projector image over its share of the
  /// pixel's footprint (the pixel area mapped through the local tangent plane, as a Gaussian
  /// of the same variance). false: point samples (the centre ray of each sample only).
  bool integrate_pixel_area = true;
  /// Thin-lens depth of field: f-number N > 0 enables it, 0 = pinhole (all in focus). The
  /// aperture diameter is A = f/N with f = fx·pixel_pitch.
  double f_number = 0.0;
  double focus_distance_mm = 0.0;  ///< depth z of the plane in focus, > 0 when f_number > 0.
  double pixel_pitch_um = 5.0;     ///< sensor pixel pitch, µm, > 0.

  bool IsValid(std::string* why) const;
  /// Blur-circle diameter, pixels, of a point at depth z: A·fx·|z − z_f|/(z·z_f); 0 for a
  /// pinhole.
  double BlurDiameterPx(double fx_px, double z_mm) const;
};

enum class PatternSampling {
  kAnalytic,   ///< PatternValue at the continuous projector coordinate (band-unlimited).
  kPixelGrid,  ///< the quantized projector image on its pixel grid, integrated (see docs).
};
const char* ToString(PatternSampling sampling);  ///< "analytic" or "pixel-grid".
PatternSampling ParsePatternSampling(const std::string& name);

/// The projector beyond the calibration's geometry. Its lens is the calibration's:
/// perspective (pinhole + distortion) or, with Calibration::projector_lens = kTelecentric,
/// collimated (orthographic u = m_x·X_p + c_x, v = m_y·Y_p + c_y, light along the projector's
/// +z axis, no falloff; the incidence angle is set by R).
struct ProjectorOptions {
  PatternSampling sampling = PatternSampling::kAnalytic;
  int pattern_bits = 8;      ///< pixel grid: the projector image is 8- or 16-bit.
  double fill_factor = 1.0;  ///< pixel grid: emitting fraction of a pixel's area, (0, 1].
  double gamma = 1.0;        ///< emitted light ∝ value^gamma (value after quantization), > 0.
  double blur_px = 0.0;      ///< pixel grid: Gaussian σ of the lens PSF, projector pixels, >= 0.
  /// pixel grid: thin-lens defocus like CameraOptions (0 = always in focus); the blur is
  /// modelled as a Gaussian of the same variance as the blur disc (σ = c/4).
  double f_number = 0.0;
  double focus_distance_mm = 0.0;  ///< depth (projector frame) in focus, > 0 with f_number.
  double pixel_pitch_um = 7.6;     ///< projector pixel pitch, µm, > 0.

  bool IsValid(std::string* why) const;
  /// Blur-circle diameter, projector pixels, at projector-frame depth z (0 without defocus;
  /// the simulator uses 0 for a telecentric projector).
  double BlurDiameterPx(double fx_px, double z_mm) const;
};

/// What changes from one image to the next (image k of a sequence is frame k).
struct FrameOptions {
  /// Conveyor: in frame k the whole scene is translated by k·velocity (camera frame).
  Eigen::Vector3d velocity_mm_per_frame = Eigen::Vector3d::Zero();
  /// Hand-held or general motion: cam_from_scene of frame k (overrides the velocity); when
  /// non-empty it must have one pose per image.
  std::vector<Eigen::Isometry3d> poses;
  /// Phase-shifter error: image k's sinusoid is projected with shift + shift_errors_rad[k]
  /// (actual − nominal, e.g. a piezo's non-linear steps); missing entries are 0.
  std::vector<double> shift_errors_rad;

  /// True when no pose changes (the geometry is traced once for all images).
  bool IsStatic() const;
  /// cam_from_scene of frame k.
  Eigen::Isometry3d Pose(int frame) const;
  bool IsValid(std::string* why) const;
};

/// A smooth hand-held trajectory: frame k is rotated by up to `rotation_deg` and translated by
/// up to `translation_mm` (sums of three sinusoids per axis with random phases drawn from
/// `seed`), about `pivot` (camera frame, mm). Frame 0 is the identity.
std::vector<Eigen::Isometry3d> MakeHandheldTrajectory(int frames,
                                                      double translation_mm,
                                                      double rotation_deg,
                                                      const Eigen::Vector3d& pivot,
                                                      uint64_t seed);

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
  /// One-bounce interreflection: light from the projector reflected diffusely once by another
  /// surface before reaching the surface seen (`interreflection_samples` cosine-weighted
  /// directions per pixel, cached like the direct light). Off by default.
  bool interreflection = false;
  int interreflection_samples = 16;  ///< > 0.

  bool IsValid(std::string* why) const;
};

/// A static scene seen by a calibrated camera + projector.
struct Scene {
  Calibration calibration;
  std::vector<Primitive> objects;
  IlluminationOptions illumination;
  SensorOptions sensor;
  CameraOptions camera;
  ProjectorOptions projector;
  FrameOptions frames;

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

/// Reads a fringe-scene/1 JSON file (docs/simulation.md) and validates it; mesh and texture
/// files are read relative to it. Throws IoError when unreadable, FormatError naming the file
/// and key otherwise, e.g.
/// "scene.json: objects[2].kind: unknown kind \"cone\" (expected plane, sphere, box or mesh)".
Scene ReadSceneJson(const std::filesystem::path& path);

/// Writes a fringe-scene/1 file with the calibration inline. Generated meshes and textures
/// (no file of their own) are written beside it as <object name>.ply / <name>_texture.tiff.
/// Throws InvalidArgumentError when the scene is not valid, IoError when a file cannot be
/// written.
void WriteSceneJson(const Scene& scene, const std::filesystem::path& path);

/// The names MakeBuiltInScene knows: "demo", "sphere", "plane", "ball-bar", "jig",
/// "half-sphere", "half-sphere-collimated", "vdi-sphere", "vdi-ball-bar", "vdi-plate",
/// "tooth", "face", "steps", "tooth-360", "head-360".
std::vector<std::string> BuiltInSceneNames();

/// The tilt of the closed objects of "tooth-360" and "head-360" and of the default turntable
/// axis (sim/multiview.h) towards the camera, degrees: the camera sees their tops at this
/// elevation.
inline constexpr double kTurntableElevationDeg = 20.0;

/// One line per built-in scene: "name: description" (for `--list-scenes`).
std::vector<std::string> BuiltInSceneDescriptions();

/// A ready-made scene (docs/simulation.md lists them). The first four share one set-up:
/// 1280×1024 camera (f = 2600 px, mild distortion), 1280×800 projector
/// (f = 1900 px, mild distortion), baseline 110 mm along x, ≈ 16-17° triangulation angle, objects
/// at 330-400 mm. "demo": a sphere resting on a plane plus a ball bar; "sphere": one sphere;
/// "plane": a tilted plane filling the view; "ball-bar": two spheres 120 mm apart joined by a
/// thin rod. The others are described by BuiltInSceneDescriptions(). Throws
/// InvalidArgumentError listing the names for an unknown name.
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
  int triangle = -1;                                 ///< mesh: triangle index; -1 for primitives.
  /// Texture coordinates of the point: mesh uvs, or the planar map of the object frame's
  /// (x, y) in texture tiles (see Primitive::texture); NaN when the mesh has no uvs.
  Eigen::Vector2d texcoord = Eigen::Vector2d::Zero();
};

/// Nearest intersection of the ray origin + t·direction, t in (t_min, t_max), with one
/// primitive (closed-form: plane, sphere quadratic, slab test for the oriented box; a mesh by
/// brute force over its triangles in double — SceneTracer is the fast path).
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
