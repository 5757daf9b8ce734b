// Tracing the camera's view of a scene once (TraceScene, TraceSceneFrame): camera rays with
// their sub-pixel and lens samples, the projector's view of each surface point (field, shadow
// ray, falloff, BRDF), and the pattern-independent radiometric cache every pattern is shaded
// from (simulator_shade.cc).
#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/sim/simulator.h"
#include "fringe/sim/simulator_internal.h"
#include "fringe/sim/tracer.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <numbers>

namespace fringe {
namespace {

using namespace sim_internal;

constexpr double kNaNd = std::numeric_limits<double>::quiet_NaN();

// Bounds of the projector's field in undistorted normalized coordinates, from its border
// pixels, widened by `margin` of the extent on each side.
struct FieldBounds {
  double x_min, x_max, y_min, y_max;
  bool Contains(double x, double y) const {
    return x >= x_min && x <= x_max && y >= y_min && y <= y_max;
  }
};

FieldBounds ProjectorField(const PinholeModel& projector, double margin) {
  FieldBounds b{std::numeric_limits<double>::infinity(),
                -std::numeric_limits<double>::infinity(),
                std::numeric_limits<double>::infinity(),
                -std::numeric_limits<double>::infinity()};
  const double w = projector.width - 0.5, h = projector.height - 0.5;
  constexpr int kSamples = 64;
  auto add = [&](double u, double v) {
    const Eigen::Vector3d r = projector.Ray(Eigen::Vector2d(u, v));
    b.x_min = std::min(b.x_min, r.x());
    b.x_max = std::max(b.x_max, r.x());
    b.y_min = std::min(b.y_min, r.y());
    b.y_max = std::max(b.y_max, r.y());
  };
  for (int i = 0; i <= kSamples; ++i) {
    const double s = static_cast<double>(i) / kSamples;
    add(-0.5 + s * (w + 0.5), -0.5);
    add(-0.5 + s * (w + 0.5), h);
    add(-0.5, -0.5 + s * (h + 0.5));
    add(w, -0.5 + s * (h + 0.5));
  }
  const double dx = margin * (b.x_max - b.x_min), dy = margin * (b.y_max - b.y_min);
  b.x_min -= dx;
  b.x_max += dx;
  b.y_min -= dy;
  b.y_max += dy;
  return b;
}

TruthObject ToTruthObject(const Primitive& p) {
  TruthObject o;
  o.name = p.name;
  o.kind = ToString(p.kind);
  o.center = p.center;
  o.radius = p.kind == PrimitiveKind::kSphere ? p.radius : 0.0;
  o.normal = p.kind == PrimitiveKind::kPlane ? Eigen::Vector3d(p.normal.normalized())
                                             : Eigen::Vector3d::UnitZ();
  o.size = p.kind == PrimitiveKind::kBox ? p.size : Eigen::Vector3d::Zero();
  if (p.kind == PrimitiveKind::kMesh && p.mesh) {
    o.size = (p.scale * p.mesh->Bounds().sizes()).cwiseMax(1e-9);
  }
  return o;
}

// Standard normal CDF.
inline double Phi(double z) { return 0.5 * std::erfc(-z * 0.70710678118654752440); }

// Concentric map of (a, b) in [0, 1)² onto the unit disc (Shirley–Chiu): strata stay compact.
Eigen::Vector2d ConcentricDisk(double a, double b) {
  const double x = 2.0 * a - 1.0, y = 2.0 * b - 1.0;
  if (x == 0.0 && y == 0.0) return Eigen::Vector2d::Zero();
  constexpr double kQuarterPi = std::numbers::pi / 4.0;
  if (std::abs(x) > std::abs(y)) {
    const double t = kQuarterPi * y / x;
    return Eigen::Vector2d(x * std::cos(t), x * std::sin(t));
  }
  const double t = std::numbers::pi / 2.0 - kQuarterPi * x / y;
  return Eigen::Vector2d(y * std::cos(t), y * std::sin(t));
}

// Separable weights along one projector axis: emitters of width `aperture` px centred on the
// integer pixels, seen through a Gaussian of σ = sigma px centred at `coord`:
// w_i = (Φ((coord − i + a/2)/σ) − Φ((coord − i − a/2)/σ))/a (mean over a pixel = its value).
void AxisTaps(double coord,
              double sigma,
              double aperture,
              int extent,
              int16_t* first,
              uint8_t* count,
              float* weights) {
  constexpr int kMax = ProjectorTaps::kMaxTaps;
  sigma = std::max(sigma, 1e-6);
  const double half = 0.5 * aperture + 3.0 * sigma;
  int lo = static_cast<int>(std::ceil(coord - half));
  int hi = static_cast<int>(std::floor(coord + half));
  if (hi - lo + 1 > kMax) {
    lo = static_cast<int>(std::floor(coord + 0.5)) - (kMax - 1) / 2;
    hi = lo + kMax - 1;
  }
  lo = std::max(lo, 0);
  hi = std::min(hi, extent - 1);
  if (hi < lo) {
    *first = 0;
    *count = 0;
    return;
  }
  *first = static_cast<int16_t>(lo);
  *count = static_cast<uint8_t>(hi - lo + 1);
  const double inv_sigma = 1.0 / sigma, inv_a = 1.0 / aperture;
  for (int i = lo; i <= hi; ++i) {
    const double d = coord - i;
    weights[i - lo] = static_cast<float>(
        (Phi((d + 0.5 * aperture) * inv_sigma) - Phi((d - 0.5 * aperture) * inv_sigma)) * inv_a);
  }
}

// How the projector sees camera-frame points.
struct ProjectorView {
  const Calibration* calib = nullptr;
  const ProjectorOptions* options = nullptr;
  FieldBounds field{};
  Eigen::Vector3d center = Eigen::Vector3d::Zero();    // perspective: centre, camera frame
  Eigen::Vector3d to_light = Eigen::Vector3d::Zero();  // collimated: unit, towards the source
  double u_max = 0.0, v_max = 0.0;

  bool collimated() const { return calib->projector_lens == ProjectorLens::kTelecentric; }

  // Projector pixel of X (camera frame); false outside its field.
  bool Pixel(const Eigen::Vector3d& X, Eigen::Vector2d* uv, Eigen::Vector3d* Xp) const {
    *Xp = calib->R * X + calib->T;
    if (collimated()) {
      const Eigen::Matrix3d& k = calib->projector.K;
      *uv = Eigen::Vector2d(k(0, 0) * Xp->x() + k(0, 1) * Xp->y() + k(0, 2),
                            k(1, 1) * Xp->y() + k(1, 2));
    } else {
      if (!(Xp->z() > 0.0)) return false;
      if (!field.Contains(Xp->x() / Xp->z(), Xp->y() / Xp->z())) return false;
      *uv = calib->projector.Project(*Xp);
    }
    return uv->x() >= -0.5 && uv->x() <= u_max && uv->y() >= -0.5 && uv->y() <= v_max;
  }
};

// Everything of one frame's trace that the per-pixel code reads.
struct FrameContext {
  const Scene* scene = nullptr;
  const SceneTracer* tracer = nullptr;
  const SimulationOptions* options = nullptr;
  ProjectorView view;
  Eigen::Isometry3d cam_from_scene = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d scene_from_cam = Eigen::Isometry3d::Identity();
  double d_ref = 0.0;
  double light_scale = 1.0;  // gain·exposure
};

// Direct projector light at a surface point: X, n in the camera frame (n facing the viewer).
struct Light {
  bool in_field = false;  // faces the projector inside its field (before the shadow test)
  bool lit = false;
  double cos_p = 0.0, falloff = 1.0;
  Eigen::Vector3d to_light = Eigen::Vector3d::Zero();  // unit
  Eigen::Vector2d uv = Eigen::Vector2d::Zero();
  Eigen::Vector3d Xp = Eigen::Vector3d::Zero();
};

Light Illuminate(const FrameContext& f, const Eigen::Vector3d& X, const Eigen::Vector3d& n) {
  Light light;
  const ProjectorView& view = f.view;
  Eigen::Vector3d to_projector;
  double distance = std::numeric_limits<double>::infinity();
  if (view.collimated()) {
    to_projector = view.to_light;
  } else {
    to_projector = view.center - X;
    distance = to_projector.norm();
  }
  const double cos_p = view.collimated() ? n.dot(to_projector) : n.dot(to_projector) / distance;
  if (!(cos_p > 0.0)) return light;
  if (!view.Pixel(X, &light.uv, &light.Xp)) return light;
  light.in_field = true;
  light.cos_p = cos_p;
  light.to_light = view.collimated() ? to_projector : Eigen::Vector3d(to_projector / distance);
  if (f.options->shadows) {
    const Eigen::Vector3d Xs = f.scene_from_cam * X;
    const Eigen::Vector3d ds = f.scene_from_cam.linear() * to_projector;
    const double eps = f.options->shadow_epsilon_mm;
    const bool blocked =
        view.collimated() ? f.tracer->Occluded(Xs, ds, eps, std::numeric_limits<double>::infinity())
                          : f.tracer->Occluded(Xs, ds, eps / distance, 1.0 - eps / distance);
    if (blocked) return light;
  }
  const IlluminationOptions& il = f.scene->illumination;
  if (!view.collimated() && il.inverse_square_falloff) {
    light.falloff = (f.d_ref / distance) * (f.d_ref / distance);
  }
  light.lit = true;
  return light;
}

// A hit seen from the camera frame.
struct SurfacePoint {
  bool hit = false;
  bool front = false;  // the side seen faces the ray (two-sided sheets always do)
  Eigen::Vector3d X = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::Zero();
  int object = -1;
  double albedo = 0.0;
};

SurfacePoint Cast(const FrameContext& f,
                  const Eigen::Vector3d& origin,
                  const Eigen::Vector3d& dir) {
  SurfacePoint sp;
  RayHit hit;
  const Eigen::Vector3d os = f.scene_from_cam * origin;
  const Eigen::Vector3d ds = f.scene_from_cam.linear() * dir;
  if (!f.tracer->Intersect(os, ds, 0.0, std::numeric_limits<double>::infinity(), &hit)) return sp;
  sp.hit = true;
  sp.object = hit.object;
  const Primitive& object = f.scene->objects[hit.object];
  sp.X = f.cam_from_scene * hit.point;
  sp.n = f.cam_from_scene.linear() * hit.normal;
  // Planes and meshes are two-sided sheets: the side the camera sees.
  if ((object.kind == PrimitiveKind::kPlane || object.kind == PrimitiveKind::kMesh) &&
      sp.n.dot(dir) > 0.0) {
    sp.n = -sp.n;
  }
  sp.front = sp.n.dot(dir) < 0.0;
  sp.albedo = AlbedoAt(object, hit);
  return sp;
}

// BRDF·π factor towards `to_viewer` (unit) for light from `to_light`: albedo + normalised
// Blinn–Phong lobe.
double Reflectance(const Primitive& object,
                   double albedo,
                   const Eigen::Vector3d& n,
                   const Eigen::Vector3d& to_light,
                   const Eigen::Vector3d& to_viewer) {
  if (!(object.specular > 0.0)) return albedo;
  const Eigen::Vector3d h = (to_light + to_viewer).normalized();
  const double nh = std::max(0.0, n.dot(h));
  return albedo + object.specular * (object.shininess + 8.0) / 8.0 * std::pow(nh, object.shininess);
}

// Footprint of a camera ray (origin o, direction d) on the tangent plane at X, n, mapped to the
// projector: the projector-pixel offsets for direction steps dd (one camera pixel / n).
Eigen::Vector2d FootprintStep(const FrameContext& f,
                              const Eigen::Vector3d& o,
                              const Eigen::Vector3d& d,
                              const Eigen::Vector3d& step,
                              const Eigen::Vector3d& X,
                              const Eigen::Vector3d& n,
                              const Eigen::Vector2d& uv) {
  const Eigen::Vector3d d2 = d + step;
  const double denom = n.dot(d2);
  if (denom == 0.0) return Eigen::Vector2d::Zero();
  const Eigen::Vector3d X2 = o + d2 * (n.dot(X - o) / denom);
  Eigen::Vector3d Xp;
  Eigen::Vector2d uv2;
  const Eigen::Vector3d Xp2 = f.view.calib->R * X2 + f.view.calib->T;
  if (f.view.collimated()) {
    f.view.Pixel(X2, &uv2, &Xp);
  } else {
    if (!(Xp2.z() > 0.0)) return Eigen::Vector2d::Zero();
    uv2 = f.view.calib->projector.Project(Xp2);
  }
  const Eigen::Vector2d du = uv2 - uv;
  return du.allFinite() ? du : Eigen::Vector2d::Zero();
}

}  // namespace

TracedScene TraceScene(const Scene& scene,
                       const SimulationOptions& options,
                       const ProgressCallback& progress) {
  std::string why;
  FRINGE_CHECK(scene.IsValid(&why)) << "scene: " << why;
  FRINGE_CHECK(options.IsValid(&why)) << "simulation options: " << why;
  const SceneTracer tracer(scene.objects);
  return TraceSceneFrame(scene, tracer, 0, options, progress);
}

TracedScene TraceSceneFrame(const Scene& scene,
                            const SceneTracer& tracer,
                            int frame,
                            const SimulationOptions& options,
                            const ProgressCallback& progress) {
  std::string why;
  FRINGE_CHECK(scene.IsValid(&why)) << "scene: " << why;
  FRINGE_CHECK(options.IsValid(&why)) << "simulation options: " << why;
  FRINGE_CHECK_GE(frame, 0) << "frame";

  const Calibration& calib = scene.calibration;
  const PinholeModel& camera = calib.camera;
  const PinholeModel& projector = calib.projector;
  const int width = camera.width, height = camera.height;
  const IlluminationOptions& light = scene.illumination;
  const SensorOptions& sensor = scene.sensor;
  const CameraOptions& optics = scene.camera;
  const ProjectorOptions& popt = scene.projector;
  const bool grid = popt.sampling == PatternSampling::kPixelGrid;
  const int n_sub = static_cast<int>(std::lround(std::sqrt(optics.samples_per_pixel)));
  const int camera_samples = optics.samples_per_pixel;
  const int indirect_samples = light.interreflection ? light.interreflection_samples : 0;
  const int spp = camera_samples + indirect_samples;
  const bool lens = optics.f_number > 0.0;
  const bool centre_only = camera_samples == 1 && !lens;
  if (grid) {
    FRINGE_CHECK(projector.width <= 32767 && projector.height <= 32767)
        << "projector " << projector.width << "x" << projector.height
        << ": pixel-grid sampling supports up to 32767 pixels per axis";
  }

  TracedScene traced;
  traced.projector_width = projector.width;
  traced.projector_height = projector.height;
  traced.black_level = light.black_level;
  traced.noise_sigma_dn = sensor.noise_sigma_dn;
  traced.bit_depth = sensor.bit_depth;
  traced.seed = sensor.seed;
  traced.sensor = sensor;
  traced.projector = popt;
  traced.samples_per_pixel = spp;
  traced.ambient_dn.create(height, width);
  traced.projector_dn.create(height, width);
  traced.projector_uv.create(height, width);
  const size_t total = static_cast<size_t>(width) * height * spp;
  traced.sample_white.assign(total, 0.0f);
  // Sub-surface scattering: the diffuse part of each sample and the per-pixel surface map.
  TracedSubsurface& subsurface = traced.subsurface;
  for (const Primitive& p : scene.objects) {
    const bool scatters = p.subsurface_fraction > 0.0 && p.subsurface_sigma_mm > 0.0;
    subsurface.fraction.push_back(scatters ? static_cast<float>(p.subsurface_fraction) : 0.0f);
    subsurface.sigma_mm.push_back(scatters ? static_cast<float>(p.subsurface_sigma_mm) : 0.0f);
    subsurface.active = subsurface.active || scatters;
  }
  if (subsurface.active) {
    subsurface.sample_diffuse.assign(total, 0.0f);
    subsurface.object.create(height, width);
    subsurface.x.create(height, width);
    subsurface.y.create(height, width);
    subsurface.z.create(height, width);
    subsurface.area_mm2.create(height, width);
    subsurface.pitch_rad.create(height, width);
  } else {
    subsurface.fraction.clear();
    subsurface.sigma_mm.clear();
  }
  if (grid) {
    traced.sample_taps.assign(total, ProjectorTaps{});
  } else {
    traced.sample_uv.assign(total, cv::Vec2d(kNaNd, kNaNd));
  }

  GroundTruth& truth = traced.truth;
  truth.xyz.create(height, width);
  truth.lit_visible.create(height, width);
  truth.object_id.create(height, width);
  truth.normal.create(height, width);
  truth.modulation.create(height, width);
  truth.projector_uv.create(height, width);
  truth.visible.create(height, width);
  truth.shadow.create(height, width);
  for (const Primitive& p : scene.objects) truth.objects.push_back(ToTruthObject(p));

  FrameContext f;
  f.scene = &scene;
  f.tracer = &tracer;
  f.options = &options;
  f.view.calib = &calib;
  f.view.options = &popt;
  f.view.field = ProjectorField(projector, options.projector_field_margin);
  f.view.center = calib.ProjectorCenterInCamera();
  f.view.to_light = -(calib.R.transpose() * Eigen::Vector3d::UnitZ());
  f.view.u_max = projector.width - 0.5;
  f.view.v_max = projector.height - 0.5;
  f.cam_from_scene = scene.frames.Pose(frame);
  f.scene_from_cam = f.cam_from_scene.inverse();
  f.d_ref = scene.ReferenceDistanceMm();
  f.light_scale = sensor.gain * sensor.exposure;

  // Camera rays of the pixel corners' grid (x, y in [0, W] × [0, H]) for the footprints.
  cv::Mat_<cv::Vec3d> rays(height + 1, width + 1);
  ParallelForRows(height + 1, [&](int r0, int r1) {
    for (int y = r0; y < r1; ++y) {
      for (int x = 0; x <= width; ++x) {
        const Eigen::Vector3d d = camera.Ray(Eigen::Vector2d(x, y));
        rays(y, x) = cv::Vec3d(d.x(), d.y(), d.z());
      }
    }
  });
  const double aperture_radius_mm =
      lens ? 0.5 * camera.K(0, 0) * optics.pixel_pitch_um * 1e-3 / optics.f_number : 0.0;
  const double emitter = std::sqrt(popt.fill_factor);
  const double fx_p = projector.K(0, 0);
  const uint64_t sample_seed = Mix64(sensor.seed ^ 0x5ca1ab1e0ddba11ULL);
  double lit_level_sum = 0.0;
  long lit_count = 0;
  std::mutex level_mutex;

  // Pattern-independent part of one sample: its white DN and its projector coordinate/taps.
  // `diffuse`: the albedo part of `white` (what scatters under the surface).
  auto store_sample = [&](size_t index,
                          const Light& lt,
                          double white,
                          double diffuse,
                          const Eigen::Vector2d& du_dx,
                          const Eigen::Vector2d& du_dy,
                          double footprint_scale) {
    traced.sample_white[index] = static_cast<float>(white);
    if (subsurface.active) subsurface.sample_diffuse[index] = static_cast<float>(diffuse);
    if (!grid) {
      traced.sample_uv[index] = cv::Vec2d(lt.uv.x(), lt.uv.y());
      return;
    }
    const double c = f.view.collimated() ? 0.0 : popt.BlurDiameterPx(fx_p, lt.Xp.z());
    const double base = popt.blur_px * popt.blur_px + c * c / 16.0;
    const double fs2 = optics.integrate_pixel_area ? footprint_scale * footprint_scale / 12.0 : 0.0;
    const double su = std::sqrt(base + fs2 * (du_dx.x() * du_dx.x() + du_dy.x() * du_dy.x()));
    const double sv = std::sqrt(base + fs2 * (du_dx.y() * du_dx.y() + du_dy.y() * du_dy.y()));
    ProjectorTaps& taps = traced.sample_taps[index];
    AxisTaps(lt.uv.x(), su, emitter, projector.width, &taps.u0, &taps.nu, taps.wu);
    AxisTaps(lt.uv.y(), sv, emitter, projector.height, &taps.v0, &taps.nv, taps.wv);
    taps.sum_u = taps.sum_v = 0.0f;
    for (int i = 0; i < taps.nu; ++i) taps.sum_u += taps.wu[i];
    for (int j = 0; j < taps.nv; ++j) taps.sum_v += taps.wv[j];
  };

  Progress trace_progress(progress, "simulate: trace", height);
  ParallelForRows(
      height,
      [&](int row_begin, int row_end) {
        std::vector<int> lens_order(camera_samples);
        double level_sum = 0.0;
        long level_count = 0;
        for (int y = row_begin; y < row_end; ++y) {
          float* ambient_row = traced.ambient_dn.ptr<float>(y);
          float* projector_row = traced.projector_dn.ptr<float>(y);
          cv::Vec2d* uv_row = traced.projector_uv.ptr<cv::Vec2d>(y);
          cv::Vec3f* xyz_row = truth.xyz.ptr<cv::Vec3f>(y);
          uint8_t* lit_row = truth.lit_visible.ptr<uint8_t>(y);
          uint8_t* visible_row = truth.visible.ptr<uint8_t>(y);
          uint8_t* shadow_row = truth.shadow.ptr<uint8_t>(y);
          uint16_t* id_row = truth.object_id.ptr<uint16_t>(y);
          cv::Vec3f* normal_row = truth.normal.ptr<cv::Vec3f>(y);
          float* modulation_row = truth.modulation.ptr<float>(y);
          cv::Vec2f* truth_uv_row = truth.projector_uv.ptr<cv::Vec2f>(y);
          for (int x = 0; x < width; ++x) {
            ambient_row[x] = 0.0f;
            projector_row[x] = 0.0f;
            uv_row[x] = cv::Vec2d(kNaNd, kNaNd);
            lit_row[x] = 0;
            visible_row[x] = 0;
            shadow_row[x] = 0;
            modulation_row[x] = 0.0f;
            truth_uv_row[x] = cv::Vec2f(kNaN, kNaN);
            xyz_row[x] = cv::Vec3f(kNaN, kNaN, kNaN);
            normal_row[x] = cv::Vec3f(kNaN, kNaN, kNaN);
            id_row[x] = 0;
            if (subsurface.active) {
              subsurface.object(y, x) = -1;
              subsurface.x(y, x) = subsurface.y(y, x) = subsurface.z(y, x) = 0.0f;
              subsurface.area_mm2(y, x) = 0.0f;
              subsurface.pitch_rad(y, x) = 0.0f;
            }
            const size_t first = (static_cast<size_t>(y) * width + x) * spp;

            const cv::Vec3d& r00 = rays(y, x);
            const Eigen::Vector3d ray(r00[0], r00[1], r00[2]);
            const Eigen::Vector3d step_x =
                Eigen::Vector3d(rays(y, x + 1)[0], rays(y, x + 1)[1], rays(y, x + 1)[2]) - ray;
            const Eigen::Vector3d step_y =
                Eigen::Vector3d(rays(y + 1, x)[0], rays(y + 1, x)[1], rays(y + 1, x)[2]) - ray;

            // Centre ray: the ground truth (and the only sample of a pinhole 1-spp camera).
            const SurfacePoint c = Cast(f, Eigen::Vector3d::Zero(), ray);
            Light centre_light;
            if (c.hit && subsurface.active && subsurface.fraction[c.object] > 0.0f) {
              // The surface steps a, b of one pixel along x and y on the tangent plane (first
              // order in the ray steps; |n·d| clamped at 0.02 so that grazing pixels keep a
              // finite, large footprint).
              const double t = c.X.norm();
              const Eigen::Vector3d d = c.X / t;
              double nd = c.n.dot(d);
              nd = nd < 0.0 ? std::min(nd, -0.02) : std::max(nd, 0.02);
              const Eigen::Vector3d delta_x = (ray + step_x).normalized() - d;
              const Eigen::Vector3d delta_y = (ray + step_y).normalized() - d;
              auto surface_step = [&](const Eigen::Vector3d& delta) {
                return Eigen::Vector3d(t * (delta - d * (c.n.dot(delta) / nd)));
              };
              const Eigen::Vector3d a = surface_step(delta_x), b = surface_step(delta_y);
              subsurface.pitch_rad(y, x) =
                  static_cast<float>(std::min(delta_x.norm(), delta_y.norm()));
              subsurface.object(y, x) = c.object;
              subsurface.x(y, x) = static_cast<float>(c.X.x());
              subsurface.y(y, x) = static_cast<float>(c.X.y());
              subsurface.z(y, x) = static_cast<float>(c.X.z());
              subsurface.area_mm2(y, x) = static_cast<float>(a.cross(b).norm());
            }
            if (c.hit) {
              const Primitive& object = scene.objects[c.object];
              xyz_row[x] = cv::Vec3f(c.X.x(), c.X.y(), c.X.z());
              normal_row[x] = cv::Vec3f(c.n.x(), c.n.y(), c.n.z());
              id_row[x] = static_cast<uint16_t>(c.object + 1);
              visible_row[x] = 1;
              if (c.front) {
                centre_light = Illuminate(f, c.X, c.n);
                shadow_row[x] = centre_light.in_field && !centre_light.lit;
              }
              if (centre_light.lit) {
                const Eigen::Vector3d to_viewer = -ray.normalized();
                const double white =
                    f.light_scale * light.projector_dn * centre_light.cos_p * centre_light.falloff *
                    Reflectance(object, c.albedo, c.n, centre_light.to_light, to_viewer);
                projector_row[x] = static_cast<float>(white);
                uv_row[x] = cv::Vec2d(centre_light.uv.x(), centre_light.uv.y());
                truth_uv_row[x] = cv::Vec2f(centre_light.uv.x(), centre_light.uv.y());
                modulation_row[x] = static_cast<float>(0.5 * white * (1.0 - light.black_level));
                lit_row[x] = 1;
                level_sum += f.light_scale * c.albedo * light.ambient_dn +
                             0.5 * white * (1.0 + light.black_level);
                ++level_count;
              }
              if (centre_only) {
                ambient_row[x] = static_cast<float>(f.light_scale * c.albedo * light.ambient_dn);
                if (centre_light.lit) {
                  const Eigen::Vector2d dx = FootprintStep(
                      f, Eigen::Vector3d::Zero(), ray, step_x, c.X, c.n, centre_light.uv);
                  const Eigen::Vector2d dy = FootprintStep(
                      f, Eigen::Vector3d::Zero(), ray, step_y, c.X, c.n, centre_light.uv);
                  const double diffuse = f.light_scale * light.projector_dn * centre_light.cos_p *
                                         centre_light.falloff * c.albedo;
                  store_sample(first, centre_light, projector_row[x], diffuse, dx, dy, 1.0);
                }
              }
            }

            if (!centre_only) {
              // n × n sub-pixel grid; jittered lens strata in a per-pixel random order.
              const uint64_t pixel_key =
                  Mix64(sample_seed + (static_cast<uint64_t>(y) * width + x) * kGolden);
              for (int s = 0; s < camera_samples; ++s) lens_order[s] = s;
              for (int s = camera_samples - 1; s > 0; --s) {
                const int j = static_cast<int>(Uniform(Mix64(pixel_key + 977 * s)) * (s + 1));
                std::swap(lens_order[s], lens_order[std::min(j, s)]);
              }
              double ambient_sum = 0.0;
              for (int s = 0; s < camera_samples; ++s) {
                const uint64_t h = Mix64(pixel_key + (s + 1) * 0x2545f4914f6cdd1dULL);
                // Sub-pixel positions on the regular n × n midpoint grid (their centroid is
                // the pixel centre: jitter would move each pixel's mean position at random,
                // a spurious phase noise of ~1/(n²·√12) px).
                const double ox = ((s % n_sub) + 0.5) / n_sub - 0.5;
                const double oy = ((s / n_sub) + 0.5) / n_sub - 0.5;
                Eigen::Vector3d dir = camera.Ray(Eigen::Vector2d(x + ox, y + oy));
                if (!dir.allFinite()) continue;
                Eigen::Vector3d origin = Eigen::Vector3d::Zero();
                Eigen::Vector3d sx = step_x / n_sub, sy = step_y / n_sub;
                if (lens) {
                  const int l = lens_order[s];
                  const Eigen::Vector2d disk =
                      ConcentricDisk(((l % n_sub) + Uniform(Mix64(h + 3))) / n_sub,
                                     ((l / n_sub) + Uniform(Mix64(h + 4))) / n_sub);
                  origin = Eigen::Vector3d(
                      aperture_radius_mm * disk.x(), aperture_radius_mm * disk.y(), 0.0);
                  // Through the point of the focus plane the pinhole ray reaches.
                  const double zf = optics.focus_distance_mm;
                  dir = dir * (zf / dir.z()) - origin;
                  sx *= zf;
                  sy *= zf;
                }
                const SurfacePoint sp = Cast(f, origin, dir);
                if (!sp.hit) continue;
                ambient_sum += f.light_scale * sp.albedo * light.ambient_dn;
                if (!sp.front) continue;
                const Light lt = Illuminate(f, sp.X, sp.n);
                if (!lt.lit) continue;
                const Primitive& object = scene.objects[sp.object];
                const Eigen::Vector3d to_viewer = (origin - sp.X).normalized();
                const double white = f.light_scale * light.projector_dn * lt.cos_p * lt.falloff *
                                     Reflectance(object, sp.albedo, sp.n, lt.to_light, to_viewer) /
                                     camera_samples;
                const Eigen::Vector2d dx = FootprintStep(f, origin, dir, sx, sp.X, sp.n, lt.uv);
                const Eigen::Vector2d dy = FootprintStep(f, origin, dir, sy, sp.X, sp.n, lt.uv);
                // Only light on the object the pixel's centre ray sees scatters over it.
                const double diffuse = sp.object == c.object
                                           ? f.light_scale * light.projector_dn * lt.cos_p *
                                                 lt.falloff * sp.albedo / camera_samples
                                           : 0.0;
                store_sample(first + s, lt, white, diffuse, dx, dy, 1.0);
              }
              ambient_row[x] = static_cast<float>(ambient_sum / camera_samples);
            }

            // One-bounce interreflection from the centre point: cosine-weighted directions
            // about n; each secondary point Y lit by the projector adds
            // gain·exposure·ρ_X·ρ_Y·projector_dn·cos θ_pY·falloff_Y / M.
            if (indirect_samples > 0 && c.hit && c.front) {
              const Eigen::Vector3d& n = c.n;
              const Eigen::Vector3d a =
                  std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
              const Eigen::Vector3d t1 = n.cross(a).normalized(), t2 = n.cross(t1);
              const uint64_t key =
                  Mix64(sample_seed ^ ((static_cast<uint64_t>(y) * width + x) * 31 + 7));
              const int m_sub = std::max(1, static_cast<int>(std::sqrt(indirect_samples)));
              for (int s = 0; s < indirect_samples; ++s) {
                const uint64_t h = Mix64(key + (s + 1) * kGolden);
                const double u1 = ((s % m_sub) + Uniform(Mix64(h + 1))) / m_sub;
                const double u2 = std::fmod(((s / m_sub) + Uniform(Mix64(h + 2))) / m_sub, 1.0);
                const Eigen::Vector2d disk = ConcentricDisk(u1, u2);
                const double z = std::sqrt(std::max(0.0, 1.0 - disk.squaredNorm()));
                const Eigen::Vector3d dir = disk.x() * t1 + disk.y() * t2 + z * n;
                const Eigen::Vector3d origin = c.X + options.shadow_epsilon_mm * n;
                const SurfacePoint sp = Cast(f, origin, dir);
                if (!sp.hit || !sp.front) continue;
                const Light lt = Illuminate(f, sp.X, sp.n);
                if (!lt.lit) continue;
                const double white = f.light_scale * c.albedo * sp.albedo * light.projector_dn *
                                     lt.cos_p * lt.falloff / indirect_samples;
                store_sample(first + camera_samples + s,
                             lt,
                             white,
                             white,
                             Eigen::Vector2d(1.0, 0.0),
                             Eigen::Vector2d(0.0, 1.0),
                             1.0);
              }
            }
          }
        }
        {
          std::lock_guard<std::mutex> lock(level_mutex);
          lit_level_sum += level_sum;
          lit_count += level_count;
        }
        trace_progress.Advance(row_end - row_begin);
      },
      /*min_rows=*/4);

  // Effective noise σ of one sample: Gaussian: sqrt(σ² + 1/12); physical: at the mean level of
  // the lit pixels, sqrt(K·level + (K·σ_read)² + 1/12).
  if (sensor.noise_model == NoiseModel::kGaussian) {
    truth.noise_sigma_dn = std::sqrt(sensor.noise_sigma_dn * sensor.noise_sigma_dn + 1.0 / 12.0);
  } else {
    const double k = SensorModel(sensor).k;  // DN per electron
    const double level = lit_count > 0 ? lit_level_sum / lit_count : 0.0;
    truth.noise_sigma_dn =
        std::sqrt(k * level + k * k * sensor.read_noise_e * sensor.read_noise_e + 1.0 / 12.0);
  }
  return traced;
}

}  // namespace fringe
