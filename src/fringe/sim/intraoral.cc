#include "fringe/sim/intraoral.h"

#include "fringe/core/error.h"
#include "fringe/core/names.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <sstream>

namespace fringe {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

constexpr NamedValue<ProbeProjector> kProjectorNames[] = {{ProbeProjector::kDlp, "dlp"},
                                                          {ProbeProjector::kGrating, "grating"}};
constexpr NamedValue<ScanPass> kPassNames[] = {{ScanPass::kOcclusal, "occlusal"},
                                               {ScanPass::kBuccal, "buccal"},
                                               {ScanPass::kLingual, "lingual"},
                                               {ScanPass::kBite, "bite"}};

std::string Num(double v) { return FormatNumber(v); }

bool Positive(double v) { return std::isfinite(v) && v > 0.0; }
bool NonNegative(double v) { return std::isfinite(v) && v >= 0.0; }

// Rows of R are the projector axes in the camera frame: z towards `aim` from `centre`.
Eigen::Matrix3d AimedRotation(const Eigen::Vector3d& centre, const Eigen::Vector3d& aim) {
  const Eigen::Vector3d z = (aim - centre).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r;
  r.row(0) = x;
  r.row(1) = y;
  r.row(2) = z;
  return r;
}

// Arc-length parametrised polyline.
class Polyline {
 public:
  explicit Polyline(const std::vector<Eigen::Vector3d>& points) : points_(points) {
    length_.push_back(0.0);
    for (size_t i = 1; i < points_.size(); ++i) {
      length_.push_back(length_.back() + (points_[i] - points_[i - 1]).norm());
    }
  }
  double Length() const { return length_.back(); }
  Eigen::Vector3d At(double s) const {
    s = std::clamp(s, 0.0, Length());
    const size_t i = Segment(s);
    const double span = length_[i + 1] - length_[i];
    const double a = span > 0.0 ? (s - length_[i]) / span : 0.0;
    return (1.0 - a) * points_[i] + a * points_[i + 1];
  }
  // Unit tangent, smoothed over ±1 mm so that polyline corners do not jerk the probe.
  Eigen::Vector3d Tangent(double s) const {
    const double h = std::min(1.0, 0.5 * Length());
    Eigen::Vector3d t = At(std::min(s + h, Length())) - At(std::max(s - h, 0.0));
    return t.normalized();
  }

 private:
  size_t Segment(double s) const {
    const auto it = std::upper_bound(length_.begin(), length_.end(), s);
    const size_t i = static_cast<size_t>(std::max<std::ptrdiff_t>(it - length_.begin() - 1, 0));
    return std::min(i, points_.size() - 2);
  }
  std::vector<Eigen::Vector3d> points_;
  std::vector<double> length_;
};

// A smooth random wobble in [−1, 1]-ish with unit RMS: three sinusoids per axis at 1.3, 4.1 and
// 8.7 Hz (slow drift, tremor) with random phases.
class Tremor {
 public:
  explicit Tremor(uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> phase(0.0, 2.0 * kPi);
    for (auto& axis : phase_) {
      for (double& p : axis) p = phase(rng);
    }
  }
  // Axis a (0–5) at time t: RMS 1 over time.
  double Value(int a, double t) const {
    constexpr double kHz[3] = {1.3, 4.1, 8.7};
    constexpr double kWeight[3] = {1.061, 0.778, 0.523};  // Σ w²/2 = 1
    double v = 0.0;
    for (int j = 0; j < 3; ++j) v += kWeight[j] * std::sin(2.0 * kPi * kHz[j] * t + phase_[a][j]);
    return v;
  }

 private:
  double phase_[6][3];
};

}  // namespace

std::string_view ProbeProjectorName(ProbeProjector projector) {
  return NameOf(kProjectorNames, projector);
}

ProbeProjector ParseProbeProjector(std::string_view name) {
  for (const auto& entry : kProjectorNames) {
    if (entry.name == name) return entry.value;
  }
  FRINGE_THROW(InvalidArgumentError)
      << "unknown probe projector \"" << name << "\" (expected dlp or grating)";
}

std::string_view ScanPassName(ScanPass pass) { return NameOf(kPassNames, pass); }

ScanPass ParseScanPass(std::string_view name) {
  for (const auto& entry : kPassNames) {
    if (entry.name == name) return entry.value;
  }
  FRINGE_THROW(InvalidArgumentError)
      << "unknown scan pass \"" << name << "\" (expected occlusal, buccal, lingual or bite)";
}

bool IntraoralProbeOptions::IsValid(std::string* why) const {
  if (camera_width < 64) {
    return Fail(why,
                "probe.camera_width: must be >= 64 (got " + std::to_string(camera_width) + ")");
  }
  const std::pair<const char*, double> positive[] = {{"field_width_mm", field_width_mm},
                                                     {"depth_of_field_mm", depth_of_field_mm},
                                                     {"max_defocus_px", max_defocus_px},
                                                     {"pixel_pitch_um", pixel_pitch_um},
                                                     {"baseline_mm", baseline_mm},
                                                     {"camera_fps", camera_fps}};
  for (const auto& [key, value] : positive) {
    if (!Positive(value)) {
      return Fail(
          why, std::string("probe.") + key + ": must be finite and > 0 (got " + Num(value) + ")");
    }
  }
  const std::pair<const char*, double> non_negative[] = {{"standoff_mm", standoff_mm},
                                                         {"piezo_jitter_rad", piezo_jitter_rad}};
  for (const auto& [key, value] : non_negative) {
    if (!NonNegative(value)) {
      return Fail(
          why, std::string("probe.") + key + ": must be finite and >= 0 (got " + Num(value) + ")");
    }
  }
  if (!(std::isfinite(piezo_gain_error) && std::abs(piezo_gain_error) < 0.5)) {
    return Fail(
        why, "probe.piezo_gain_error: must be in (-0.5, 0.5) (got " + Num(piezo_gain_error) + ")");
  }
  if (!(std::isfinite(piezo_nonlinearity) && std::abs(piezo_nonlinearity) < 0.5)) {
    return Fail(
        why,
        "probe.piezo_nonlinearity: must be in (-0.5, 0.5) (got " + Num(piezo_nonlinearity) + ")");
  }
  return true;
}

Scene MakeProbeScene(const IntraoralProbeOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << why;
  Scene scene;
  const int w = o.camera_width, h = o.CameraHeight();
  const double focus = o.FocusDepthMm();
  const double f = w * focus / o.field_width_mm;
  Calibration& c = scene.calibration;
  c.camera.width = w;
  c.camera.height = h;
  c.camera.K << f, 0.0, (w - 1) / 2.0, 0.0, f, (h - 1) / 2.0, 0.0, 0.0, 1.0;
  c.camera.dist = {-0.06, 0.02, 0.0, 0.0, 0.0};
  // The projector's field covers the camera's with a 30 % margin at the focus depth.
  const int pw = 640, ph = 400;
  c.projector.width = pw;
  c.projector.height = ph;
  const Eigen::Vector3d centre(o.baseline_mm, 0.0, 0.0), aim(0.0, 0.0, focus);
  const double projector_field_mm = 1.3 * o.field_width_mm;
  c.R = AimedRotation(centre, aim);
  if (o.projector == ProbeProjector::kDlp) {
    const double fp = pw * (aim - centre).norm() / projector_field_mm;
    c.projector.K << fp, 0.0, (pw - 1) / 2.0, 0.0, fp, (ph - 1) / 2.0, 0.0, 0.0, 1.0;
    c.projector.dist = {-0.03, 0.01, 0.0, 0.0, 0.0};
    c.T = -c.R * centre;
  } else {
    // Collimated: orthographic, m px per mm, its frame's origin on its axis at the focus point.
    c.projector_lens = ProjectorLens::kTelecentric;
    const double m = pw / projector_field_mm;
    c.projector.K << m, 0.0, (pw - 1) / 2.0, 0.0, m, (ph - 1) / 2.0, 0.0, 0.0, 1.0;
    c.T = -c.R * aim;
  }
  // Optics: the f-number that keeps the blur circle within max_defocus_px at the near end of
  // the depth of field (the worse end: blur ∝ |z − z_f| / z).
  scene.camera.pixel_pitch_um = o.pixel_pitch_um;
  scene.camera.focus_distance_mm = focus;
  const double near = std::max(o.standoff_mm, 0.1 * focus);
  const double far = o.standoff_mm + o.depth_of_field_mm;
  scene.camera.f_number = 1.0;
  const double b1 =
      std::max(scene.camera.BlurDiameterPx(f, near), scene.camera.BlurDiameterPx(f, far));
  scene.camera.f_number = std::max(1.0, b1 / o.max_defocus_px);
  scene.projector.sampling = PatternSampling::kPixelGrid;
  scene.projector.pattern_bits = 8;
  scene.projector.fill_factor = 0.92;
  scene.projector.blur_px = 0.6;
  scene.sensor.bit_depth = 12;
  scene.sensor.noise_model = NoiseModel::kPhysical;
  scene.sensor.full_well_e = 12000.0;  // small pixels
  scene.sensor.read_noise_e = 6.0;
  scene.illumination.projector_dn = 3000.0;
  scene.illumination.ambient_dn = 60.0;  // the operatory light, mostly kept out by the probe
  scene.illumination.black_level = 0.01;
  scene.illumination.reference_distance_mm = focus;
  return scene;
}

std::vector<double> PiezoShiftErrors(const IntraoralProbeOptions& o,
                                     const std::vector<double>& nominal_shifts_rad,
                                     uint64_t seed) {
  std::vector<double> errors(nominal_shifts_rad.size(), 0.0);
  if (o.projector != ProbeProjector::kGrating) return errors;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> jitter(0.0, 1.0);
  for (size_t k = 0; k < errors.size(); ++k) {
    const double s = nominal_shifts_rad[k];
    errors[k] = o.piezo_gain_error * s + o.piezo_nonlinearity * s * s / kPi +
                o.piezo_jitter_rad * jitter(rng);
  }
  return errors;
}

bool ScanPathOptions::IsValid(std::string* why) const {
  if (passes.empty()) return Fail(why, "path.passes: at least one pass is needed");
  if (!Positive(speed_mm_s)) {
    return Fail(why, "path.speed_mm_s: must be finite and > 0 (got " + Num(speed_mm_s) + ")");
  }
  if (!Positive(patches_per_s)) {
    return Fail(why, "path.patches_per_s: must be finite and > 0 (got " + Num(patches_per_s) + ")");
  }
  if (!(std::isfinite(tilt_deg) && tilt_deg >= 0.0 && tilt_deg <= 85.0)) {
    return Fail(why, "path.tilt_deg: must be in [0, 85] (got " + Num(tilt_deg) + ")");
  }
  const std::pair<const char*, double> non_negative[] = {
      {"turn_s", turn_s}, {"tremor_mm", tremor_mm}, {"tremor_deg", tremor_deg}};
  for (const auto& [key, value] : non_negative) {
    if (!NonNegative(value)) {
      return Fail(
          why, std::string("path.") + key + ": must be finite and >= 0 (got " + Num(value) + ")");
    }
  }
  if (!std::isfinite(focus_offset_mm)) return Fail(why, "path.focus_offset_mm: must be finite");
  if (!(start_fraction >= 0.0 && end_fraction <= 1.0 && start_fraction < end_fraction)) {
    return Fail(why,
                "path.start_fraction, end_fraction: need 0 <= start < end <= 1 (got " +
                    Num(start_fraction) + ", " + Num(end_fraction) + ")");
  }
  return true;
}

std::vector<PatchCapture> MakeScanPath(const std::vector<Eigen::Vector3d>& arch_curve,
                                       const IntraoralProbeOptions& probe,
                                       const ScanPathOptions& path,
                                       int images_per_patch) {
  std::string why;
  if (!probe.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << why;
  if (!path.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << why;
  if (images_per_patch < 1)
    FRINGE_THROW(InvalidArgumentError) << "scan path: images per patch must be >= 1";
  if (arch_curve.size() < 2)
    FRINGE_THROW(InvalidArgumentError) << "scan path: the arch curve needs at least 2 points";
  const Polyline curve(arch_curve);
  if (!(curve.Length() > 1.0))
    FRINGE_THROW(InvalidArgumentError)
        << "scan path: the arch curve is " << curve.Length() << " mm long (needs > 1 mm)";
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : arch_curve) centroid += p;
  centroid /= static_cast<double>(arch_curve.size());

  const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();  // occlusal
  const double focus = probe.FocusDepthMm() + path.focus_offset_mm;
  const double tilt = path.tilt_deg * kDeg;
  const double s0 = path.start_fraction * curve.Length();
  const double s1 = path.end_fraction * curve.Length();

  // jaw_from_cam of the nominal probe at arc length s on `pass`.
  auto nominal = [&](ScanPass pass, double s) {
    const Eigen::Vector3d p = curve.At(s);
    Eigen::Vector3d t = curve.Tangent(s);
    t = (t - t.dot(up) * up).normalized();
    Eigen::Vector3d out = t.cross(up).normalized();  // horizontal, perpendicular to the arch
    if (out.dot(p - centroid) < 0.0) out = -out;
    Eigen::Vector3d target = p, view = -up;
    if (pass == ScanPass::kBuccal || pass == ScanPass::kLingual) {
      const double side = pass == ScanPass::kBuccal ? 1.0 : -1.0;
      // The crown's side at mid-height: 3 mm below the occlusal line, 3.5 mm to the side.
      target = p - 3.0 * up + side * 3.5 * out;
      view = -(std::cos(tilt) * up + std::sin(tilt) * side * out);
    } else if (pass == ScanPass::kBite) {
      // Both jaws' buccal surfaces at the occlusal contact level, seen from the cheek.
      target = p + 4.0 * out;
      view = -(std::cos(tilt) * up + std::sin(tilt) * out);
    }
    view.normalize();
    Eigen::Vector3d y = t - t.dot(view) * view;  // the sweep along the image's short side
    y.normalize();
    const Eigen::Vector3d x = y.cross(view);
    Eigen::Isometry3d jaw_from_cam = Eigen::Isometry3d::Identity();
    jaw_from_cam.linear().col(0) = x;
    jaw_from_cam.linear().col(1) = y;
    jaw_from_cam.linear().col(2) = view;
    jaw_from_cam.translation() = target - focus * view;
    return jaw_from_cam;
  };

  // The timeline: each pass sweeps [s0, s1], alternating direction, with turns between.
  struct Segment {
    ScanPass pass;
    double t_begin, t_end;
    bool forward;
  };
  std::vector<Segment> segments;
  double t = 0.0;
  const double sweep_s = (s1 - s0) / path.speed_mm_s;
  for (size_t i = 0; i < path.passes.size(); ++i) {
    if (i > 0) t += path.turn_s;
    segments.push_back({path.passes[i], t, t + sweep_s, i % 2 == 0});
    t += sweep_s;
  }
  const double total_s = t;
  auto pose_at = [&](double time) {
    for (size_t i = 0; i < segments.size(); ++i) {
      const Segment& g = segments[i];
      if (time <= g.t_end || i + 1 == segments.size()) {
        if (time >= g.t_begin || i == 0) {
          const double a = std::clamp((time - g.t_begin) / std::max(sweep_s, 1e-9), 0.0, 1.0);
          return nominal(g.pass, g.forward ? s0 + a * (s1 - s0) : s1 - a * (s1 - s0));
        }
        // Turning from the previous pass's end to this one's start.
        const Segment& prev = segments[i - 1];
        const Eigen::Isometry3d from = nominal(prev.pass, prev.forward ? s1 : s0);
        const Eigen::Isometry3d to = nominal(g.pass, g.forward ? s0 : s1);
        const double a =
            std::clamp((time - prev.t_end) / std::max(g.t_begin - prev.t_end, 1e-9), 0.0, 1.0);
        const double smooth = a * a * (3.0 - 2.0 * a);
        // The probe rolls over the teeth: its rotation turns (slerp) while the point it is
        // focused on slides from one pass's start to the other's, so the surface in view moves
        // slowly even while the probe turns fast.
        Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
        pose.linear() = Eigen::Quaterniond(from.linear())
                            .slerp(smooth, Eigen::Quaterniond(to.linear()))
                            .toRotationMatrix();
        const Eigen::Vector3d ahead(0.0, 0.0, focus);
        const Eigen::Vector3d point = (1.0 - smooth) * (from * ahead) + smooth * (to * ahead);
        pose.translation() = point - pose.linear() * ahead;
        return pose;
      }
    }
    return nominal(segments.back().pass, s1);
  };
  auto pass_at = [&](double time) {
    for (const Segment& g : segments) {
      if (time <= g.t_end) return g.pass;
    }
    return segments.back().pass;
  };

  const Tremor tremor(path.seed);
  auto actual = [&](double time) {
    const Eigen::Isometry3d jaw_from_cam = pose_at(time);
    // Wobble about the focus point, in the camera frame.
    const Eigen::Vector3d r(tremor.Value(3, time), tremor.Value(4, time), tremor.Value(5, time));
    const Eigen::Vector3d d(tremor.Value(0, time), tremor.Value(1, time), tremor.Value(2, time));
    Eigen::Isometry3d wobble = Eigen::Isometry3d::Identity();
    const double angle = path.tremor_deg * kDeg * r.norm() / std::sqrt(3.0);
    if (angle > 0.0) wobble.linear() = Eigen::AngleAxisd(angle, r.normalized()).toRotationMatrix();
    const Eigen::Vector3d pivot(0.0, 0.0, focus);
    wobble.translation() = pivot - wobble.linear() * pivot + path.tremor_mm * d;
    return jaw_from_cam * wobble;
  };

  std::vector<PatchCapture> patches;
  const double frame_s = 1.0 / probe.camera_fps;
  const double patch_s = images_per_patch * frame_s;
  const double period_s = 1.0 / path.patches_per_s;
  if (!(patch_s <= period_s * (1.0 + 1e-9)))
    FRINGE_THROW(InvalidArgumentError)
        << "scan path: a patch of " << images_per_patch << " images takes " << patch_s * 1e3
        << " ms at " << probe.camera_fps << " fps, longer than the " << period_s * 1e3
        << " ms between patches (" << path.patches_per_s << " patches/s)";
  for (int k = 0;; ++k) {
    const double start = k * period_s;
    if (start + patch_s > total_s + 1e-9) break;
    PatchCapture patch;
    patch.index = k;
    patch.time_s = start;
    patch.pass = pass_at(start + 0.5 * patch_s);
    for (int i = 0; i < images_per_patch; ++i) {
      patch.cam_from_jaw.push_back(actual(start + i * frame_s).inverse());
    }
    patch.middle_cam_from_jaw = actual(start + 0.5 * (images_per_patch - 1) * frame_s).inverse();
    patches.push_back(std::move(patch));
  }
  if (patches.empty())
    FRINGE_THROW(InvalidArgumentError) << "scan path: the sweep is shorter than one patch";
  return patches;
}

double ScanDurationS(const std::vector<PatchCapture>& patches, const IntraoralProbeOptions& probe) {
  if (patches.empty()) return 0.0;
  return patches.back().time_s +
         static_cast<double>(patches.back().cam_from_jaw.size()) / probe.camera_fps;
}

}  // namespace fringe
