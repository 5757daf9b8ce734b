// The scene types: their validity (every IsValid names the field), the enum names, and what
// is derived from them (Scene::Center, the reference distance, WithCameraWidth, the hand-held
// trajectory). Reading and writing scene files: scene_json.cc; the built-in scenes:
// scene_catalogue.cc; ray casting: scene_raycast.cc.
#include "fringe/sim/scene.h"

#include "fringe/core/error.h"
#include "fringe/core/names.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <sstream>

namespace fringe {
namespace {

std::string Num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

std::string VecStr(const Eigen::Vector3d& v) {
  std::ostringstream s;
  s << "[" << v.x() << ", " << v.y() << ", " << v.z() << "]";
  return s.str();
}

bool IsRotation(const Eigen::Matrix3d& r, double* deviation) {
  *deviation = (r.transpose() * r - Eigen::Matrix3d::Identity()).norm();
  return r.allFinite() && *deviation < 1e-6 && r.determinant() > 0.0;
}

// Blur-circle diameter, pixels, of a thin lens (f-number N, focus depth z_f, pixel pitch p, focal
// length fx in pixels) at depth z: A·fx·|z − z_f|/(z·z_f) with the aperture A = fx·p/N; 0
// without an aperture (N = 0).
double ThinLensBlurPx(
    double f_number, double pixel_pitch_um, double focus_distance_mm, double fx_px, double z_mm) {
  if (!(f_number > 0.0)) return 0.0;
  const double aperture_mm = fx_px * pixel_pitch_um * 1e-3 / f_number;
  return aperture_mm * fx_px * std::abs(z_mm - focus_distance_mm) / (z_mm * focus_distance_mm);
}

}  // namespace

// ---- Primitive, options and scene validity ------------------------------------------------

namespace {

constexpr NamedValue<PrimitiveKind> kPrimitiveKindNames[] = {{PrimitiveKind::kPlane, "plane"},
                                                             {PrimitiveKind::kSphere, "sphere"},
                                                             {PrimitiveKind::kBox, "box"},
                                                             {PrimitiveKind::kMesh, "mesh"}};
constexpr NamedValue<NoiseModel> kNoiseModelNames[] = {{NoiseModel::kGaussian, "gaussian"},
                                                       {NoiseModel::kPhysical, "physical"}};
constexpr NamedValue<PatternSampling> kPatternSamplingNames[] = {
    {PatternSampling::kAnalytic, "analytic"}, {PatternSampling::kPixelGrid, "pixel-grid"}};

}  // namespace

const char* ToString(PrimitiveKind kind) { return NameOf(kPrimitiveKindNames, kind); }

PrimitiveKind ParsePrimitiveKind(const std::string& name) {
  return ParseName(kPrimitiveKindNames, name, "kind");
}

bool Primitive::IsValid(std::string* why) const {
  if (!center.allFinite()) return Fail(why, "center: must be finite (got " + VecStr(center) + ")");
  if (!(std::isfinite(albedo) && albedo >= 0.0 && albedo <= 1.0)) {
    return Fail(why, "albedo: must be in [0, 1] (got " + Num(albedo) + ")");
  }
  if (!(std::isfinite(specular) && specular >= 0.0)) {
    return Fail(why, "specular: must be finite and >= 0 (got " + Num(specular) + ")");
  }
  if (!(std::isfinite(shininess) && shininess > 0.0)) {
    return Fail(why, "shininess: must be finite and > 0 (got " + Num(shininess) + ")");
  }
  if (!(subsurface_fraction >= 0.0 && subsurface_fraction <= 1.0)) {
    return Fail(why,
                "subsurface_fraction: must be in [0, 1] (got " + Num(subsurface_fraction) + ")");
  }
  if (!(std::isfinite(subsurface_sigma_mm) && subsurface_sigma_mm >= 0.0)) {
    return Fail(
        why, "subsurface_sigma_mm: must be finite and >= 0 (got " + Num(subsurface_sigma_mm) + ")");
  }
  if (texture) {
    if (texture->empty() || texture->type() != CV_32FC1) {
      return Fail(why, "texture: must be a non-empty CV_32FC1 image");
    }
    if (!(std::isfinite(texture_size_mm) && texture_size_mm > 0.0)) {
      return Fail(why,
                  "texture_size_mm: must be finite and > 0 (got " + Num(texture_size_mm) + ")");
    }
  }
  double rotation_deviation = 0.0;
  if ((kind == PrimitiveKind::kMesh || kind == PrimitiveKind::kSphere) &&
      !IsRotation(rotation, &rotation_deviation)) {
    return Fail(why,
                "rotation: not a proper rotation (|R^T R - I| = " + Num(rotation_deviation) +
                    ", det = " + Num(rotation.determinant()) + ")");
  }
  switch (kind) {
    case PrimitiveKind::kPlane:
      if (!normal.allFinite() || !(normal.norm() > 0.0)) {
        return Fail(why, "normal: must be finite and non-zero (got " + VecStr(normal) + ")");
      }
      if (!(std::isfinite(half_size) && half_size >= 0.0)) {
        return Fail(why, "half_size: must be finite and >= 0 (got " + Num(half_size) + ")");
      }
      return true;
    case PrimitiveKind::kSphere:
      if (!(std::isfinite(radius) && radius > 0.0)) {
        return Fail(why, "radius: must be finite and > 0 (got " + Num(radius) + ")");
      }
      return true;
    case PrimitiveKind::kBox: {
      if (!size.allFinite() || !(size.minCoeff() > 0.0)) {
        return Fail(why, "size: must be finite and > 0 (got " + VecStr(size) + ")");
      }
      double deviation = 0.0;
      if (!IsRotation(rotation, &deviation)) {
        return Fail(why,
                    "rotation: not a proper rotation (|R^T R - I| = " + Num(deviation) +
                        ", det = " + Num(rotation.determinant()) + ")");
      }
      return true;
    }
    case PrimitiveKind::kMesh: {
      if (!mesh) return Fail(why, "mesh: no triangles loaded");
      std::string reason;
      if (!mesh->IsValid(&reason)) return Fail(why, "mesh: " + reason);
      if (!(std::isfinite(scale) && scale > 0.0)) {
        return Fail(why, "scale: must be finite and > 0 (got " + Num(scale) + ")");
      }
      return true;
    }
  }
  return Fail(why, "kind: unknown");
}

bool SensorOptions::IsValid(std::string* why) const {
  if (bit_depth != 8 && bit_depth != 10 && bit_depth != 12 && bit_depth != 16) {
    return Fail(
        why, "sensor.bit_depth: must be 8, 10, 12 or 16 (got " + std::to_string(bit_depth) + ")");
  }
  if (!(std::isfinite(full_well_e) && full_well_e > 0.0)) {
    return Fail(why, "sensor.full_well_e: must be finite and > 0 (got " + Num(full_well_e) + ")");
  }
  if (!(std::isfinite(read_noise_e) && read_noise_e >= 0.0)) {
    return Fail(why,
                "sensor.read_noise_e: must be finite and >= 0 (got " + Num(read_noise_e) + ")");
  }
  if (!(std::isfinite(exposure) && exposure > 0.0)) {
    return Fail(why, "sensor.exposure: must be finite and > 0 (got " + Num(exposure) + ")");
  }
  if (!(std::isfinite(response_gamma) && response_gamma > 0.0)) {
    return Fail(why,
                "sensor.response_gamma: must be finite and > 0 (got " + Num(response_gamma) + ")");
  }
  if (!(std::isfinite(noise_sigma_dn) && noise_sigma_dn >= 0.0)) {
    return Fail(why,
                "sensor.noise_sigma_dn: must be finite and >= 0 (got " + Num(noise_sigma_dn) + ")");
  }
  if (!(std::isfinite(gain) && gain > 0.0)) {
    return Fail(why, "sensor.gain: must be finite and > 0 (got " + Num(gain) + ")");
  }
  return true;
}

double SensorOptions::MaxDn() const { return std::ldexp(1.0, bit_depth) - 1.0; }

const char* ToString(NoiseModel model) { return NameOf(kNoiseModelNames, model); }

NoiseModel ParseNoiseModel(const std::string& name) {
  return ParseName(kNoiseModelNames, name, "noise model");
}

const char* ToString(PatternSampling sampling) { return NameOf(kPatternSamplingNames, sampling); }

PatternSampling ParsePatternSampling(const std::string& name) {
  return ParseName(kPatternSamplingNames, name, "pattern sampling");
}

bool CameraOptions::IsValid(std::string* why) const {
  const int n = static_cast<int>(std::lround(std::sqrt(std::max(samples_per_pixel, 0))));
  if (samples_per_pixel < 1 || n * n != samples_per_pixel || samples_per_pixel > 1024) {
    return Fail(why,
                "camera.samples_per_pixel: must be a square 1, 4, 9, ... <= 1024 (got " +
                    std::to_string(samples_per_pixel) + ")");
  }
  if (!(std::isfinite(f_number) && f_number >= 0.0)) {
    return Fail(why, "camera.f_number: must be finite and >= 0 (got " + Num(f_number) + ")");
  }
  if (f_number > 0.0 && !(std::isfinite(focus_distance_mm) && focus_distance_mm > 0.0)) {
    return Fail(why,
                "camera.focus_distance_mm: must be finite and > 0 with an f-number (got " +
                    Num(focus_distance_mm) + ")");
  }
  if (!(std::isfinite(pixel_pitch_um) && pixel_pitch_um > 0.0)) {
    return Fail(why,
                "camera.pixel_pitch_um: must be finite and > 0 (got " + Num(pixel_pitch_um) + ")");
  }
  return true;
}

double CameraOptions::BlurDiameterPx(double fx_px, double z_mm) const {
  return ThinLensBlurPx(f_number, pixel_pitch_um, focus_distance_mm, fx_px, z_mm);
}

bool ProjectorOptions::IsValid(std::string* why) const {
  if (pattern_bits != 8 && pattern_bits != 16) {
    return Fail(
        why, "projector.pattern_bits: must be 8 or 16 (got " + std::to_string(pattern_bits) + ")");
  }
  if (!(std::isfinite(fill_factor) && fill_factor > 0.0 && fill_factor <= 1.0)) {
    return Fail(why, "projector.fill_factor: must be in (0, 1] (got " + Num(fill_factor) + ")");
  }
  if (!(std::isfinite(gamma) && gamma > 0.0)) {
    return Fail(why, "projector.gamma: must be finite and > 0 (got " + Num(gamma) + ")");
  }
  if (!(std::isfinite(blur_px) && blur_px >= 0.0)) {
    return Fail(why, "projector.blur_px: must be finite and >= 0 (got " + Num(blur_px) + ")");
  }
  if (!(std::isfinite(f_number) && f_number >= 0.0)) {
    return Fail(why, "projector.f_number: must be finite and >= 0 (got " + Num(f_number) + ")");
  }
  if (f_number > 0.0 && !(std::isfinite(focus_distance_mm) && focus_distance_mm > 0.0)) {
    return Fail(why,
                "projector.focus_distance_mm: must be finite and > 0 with an f-number (got " +
                    Num(focus_distance_mm) + ")");
  }
  if (!(std::isfinite(pixel_pitch_um) && pixel_pitch_um > 0.0)) {
    return Fail(
        why, "projector.pixel_pitch_um: must be finite and > 0 (got " + Num(pixel_pitch_um) + ")");
  }
  if (sampling == PatternSampling::kAnalytic &&
      (fill_factor != 1.0 || blur_px > 0.0 || f_number > 0.0)) {
    return Fail(why,
                "projector.sampling: fill_factor, blur_px and f_number need \"pixel-grid\" "
                "sampling (got \"analytic\")");
  }
  return true;
}

double ProjectorOptions::BlurDiameterPx(double fx_px, double z_mm) const {
  return ThinLensBlurPx(f_number, pixel_pitch_um, focus_distance_mm, fx_px, z_mm);
}

bool FrameOptions::IsStatic() const {
  if (!poses.empty()) {
    for (const Eigen::Isometry3d& p : poses) {
      if (!p.isApprox(poses.front(), 0.0)) return false;
    }
    return true;
  }
  return velocity_mm_per_frame.isZero(0.0);
}

Eigen::Isometry3d FrameOptions::Pose(int frame) const {
  if (!poses.empty()) {
    FRINGE_CHECK(frame >= 0 && frame < static_cast<int>(poses.size()))
        << "frames.poses: no pose for frame " << frame << " (" << poses.size() << " given)";
    return poses[frame];
  }
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = static_cast<double>(frame) * velocity_mm_per_frame;
  return pose;
}

bool FrameOptions::IsValid(std::string* why) const {
  if (!velocity_mm_per_frame.allFinite()) {
    return Fail(why, "frames.velocity_mm_per_frame: must be finite");
  }
  for (size_t i = 0; i < poses.size(); ++i) {
    double deviation = 0.0;
    if (!poses[i].translation().allFinite() || !IsRotation(poses[i].linear(), &deviation)) {
      return Fail(why,
                  "frames.poses[" + std::to_string(i) + "]: not a rigid motion (rotation " +
                      "deviation " + Num(deviation) + ")");
    }
  }
  for (size_t i = 0; i < shift_errors_rad.size(); ++i) {
    if (!std::isfinite(shift_errors_rad[i])) {
      return Fail(why, "frames.shift_errors_rad[" + std::to_string(i) + "]: must be finite");
    }
  }
  return true;
}

std::vector<Eigen::Isometry3d> MakeHandheldTrajectory(int frames,
                                                      double translation_mm,
                                                      double rotation_deg,
                                                      const Eigen::Vector3d& pivot,
                                                      uint64_t seed) {
  FRINGE_CHECK_GE(frames, 1) << "hand-held trajectory frames";
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> phase(0.0, 2.0 * std::numbers::pi);
  // Per axis: sum of sinusoids with periods of 23, 11 and 5 frames (tremor and drift), each
  // started at a random phase, normalised so that |offset| <= amplitude and frame 0 = 0.
  double ph[6][3];
  for (auto& axis : ph) {
    for (double& p : axis) p = phase(rng);
  }
  constexpr double kPeriods[3] = {23.0, 11.0, 5.0};
  constexpr double kWeights[3] = {0.6, 0.3, 0.1};
  auto wave = [&](int axis, int k) {
    double v = 0.0;
    for (int j = 0; j < 3; ++j) {
      v += kWeights[j] * (std::sin(2.0 * std::numbers::pi * k / kPeriods[j] + ph[axis][j]) -
                          std::sin(ph[axis][j]));
    }
    return 0.5 * v;
  };
  std::vector<Eigen::Isometry3d> poses;
  for (int k = 0; k < frames; ++k) {
    const Eigen::Vector3d t(wave(0, k), wave(1, k), wave(2, k));
    const Eigen::Vector3d r(wave(3, k), wave(4, k), wave(5, k));
    const double angle = r.norm() * rotation_deg * std::numbers::pi / 180.0;
    Eigen::Matrix3d rot = Eigen::Matrix3d::Identity();
    if (angle > 0.0) rot = Eigen::AngleAxisd(angle, r.normalized()).toRotationMatrix();
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = rot;
    pose.translation() = pivot - rot * pivot + translation_mm * t;
    poses.push_back(pose);
  }
  return poses;
}

bool IlluminationOptions::IsValid(std::string* why) const {
  if (!(std::isfinite(projector_dn) && projector_dn >= 0.0)) {
    return Fail(
        why, "illumination.projector_dn: must be finite and >= 0 (got " + Num(projector_dn) + ")");
  }
  if (!(std::isfinite(ambient_dn) && ambient_dn >= 0.0)) {
    return Fail(why,
                "illumination.ambient_dn: must be finite and >= 0 (got " + Num(ambient_dn) + ")");
  }
  if (!(std::isfinite(black_level) && black_level >= 0.0 && black_level < 1.0)) {
    return Fail(why, "illumination.black_level: must be in [0, 1) (got " + Num(black_level) + ")");
  }
  if (!(std::isfinite(reference_distance_mm) && reference_distance_mm >= 0.0)) {
    return Fail(why,
                "illumination.reference_distance_mm: must be finite and >= 0 (got " +
                    Num(reference_distance_mm) + ")");
  }
  if (interreflection_samples < 1) {
    return Fail(why,
                "illumination.interreflection_samples: must be >= 1 (got " +
                    std::to_string(interreflection_samples) + ")");
  }
  return true;
}

bool Scene::IsValid(std::string* why) const {
  std::string reason;
  if (!calibration.IsValid(&reason)) return Fail(why, "calibration: " + reason);
  if (objects.empty()) return Fail(why, "objects: the scene has no object");
  for (size_t i = 0; i < objects.size(); ++i) {
    if (!objects[i].IsValid(&reason)) {
      return Fail(why, "objects[" + std::to_string(i) + "] (" + objects[i].name + "): " + reason);
    }
  }
  if (!illumination.IsValid(why)) return false;
  if (!sensor.IsValid(why)) return false;
  if (!camera.IsValid(why)) return false;
  if (!projector.IsValid(why)) return false;
  if (!frames.IsValid(why)) return false;
  return true;
}

Eigen::Vector3d Scene::Center() const {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const Primitive& p : objects) sum += p.center;
  return objects.empty() ? sum : Eigen::Vector3d(sum / static_cast<double>(objects.size()));
}

double Scene::ReferenceDistanceMm() const {
  if (illumination.reference_distance_mm > 0.0) return illumination.reference_distance_mm;
  return (Center() - calibration.ProjectorCenterInCamera()).norm();
}

Scene WithCameraWidth(const Scene& scene, int width) {
  const PinholeModel& camera = scene.calibration.camera;
  FRINGE_CHECK_GE(width, 8) << "camera width";
  FRINGE_CHECK_GT(camera.width, 0) << "camera width of the scene";
  const double s = static_cast<double>(width) / camera.width;
  const int height = static_cast<int>(std::lround(camera.height * s));
  FRINGE_CHECK_GE(height, 8) << "camera height for width " << width;
  Scene out = scene;
  PinholeModel& c = out.calibration.camera;
  c.width = width;
  c.height = height;
  c.K(0, 0) *= s;
  c.K(0, 1) *= s;
  c.K(1, 1) *= s;
  c.K(0, 2) = (c.K(0, 2) + 0.5) * s - 0.5;
  c.K(1, 2) = (c.K(1, 2) + 0.5) * s - 0.5;
  return out;
}

}  // namespace fringe
