#include "fringe/sim/simulator.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/io/calibration_io.h"
#include "fringe/io/scan.h"

#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <sstream>

namespace fringe {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr double kNaNd = std::numeric_limits<double>::quiet_NaN();

// ---- Counter-based Gaussian noise ---------------------------------------------------------
//
// Each (seed, image, row) has a key hashed from the three; pixels 2j and 2j+1 of the row take
// the two normals of Marsaglia's polar method fed by SplitMix64 hashes of (key, j, attempt).
// So every pixel's noise is a pure function of (seed, image, row, column).

constexpr uint64_t kGolden = 0x9e3779b97f4a7c15ULL;

inline uint64_t Mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

inline uint64_t RowKey(uint64_t seed, int image_index, int row) {
  return Mix64(Mix64(Mix64(seed) + static_cast<uint64_t>(image_index) * kGolden) +
               static_cast<uint64_t>(row));
}

// Two independent N(0, 1) for pair `pair` of a row stream (Marsaglia's polar method): the
// k-th attempt draws (a, b) uniform in (-1, 1)² from the 64-bit hash of (stream, pair, k),
// accepted when 0 < s = a² + b² < 1 (probability π/4), then g = (a, b)·sqrt(-2 ln s / s).
// 32 bits per uniform; the attempt count depends only on the counter, not on scheduling.
inline void PolarGaussianPair(uint64_t row_key, uint64_t pair, double* g0, double* g1) {
  constexpr double kTwoPow31Inv = 1.0 / 2147483648.0;
  const uint64_t pair_key = Mix64(row_key + (pair + 1) * kGolden);
  for (uint64_t attempt = 0;; ++attempt) {
    const uint64_t h = attempt == 0 ? pair_key : Mix64(pair_key + attempt * kGolden);
    const double a = (static_cast<double>(h >> 32) + 0.5) * kTwoPow31Inv - 1.0;
    const double b = (static_cast<double>(h & 0xffffffffULL) + 0.5) * kTwoPow31Inv - 1.0;
    const double s = a * a + b * b;
    if (s < 1.0 && s > 0.0) {
      const double m = std::sqrt(-2.0 * std::log(s) / s);
      *g0 = a * m;
      *g1 = b * m;
      return;
    }
  }
}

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
  return o;
}

template <typename T>
void ShadeRows(const TracedScene& traced,
               const PatternSpec& pattern,
               int image_index,
               int row_begin,
               int row_end,
               cv::Mat* image) {
  const int width = traced.ambient_dn.cols;
  const double max_dn = traced.bit_depth == 8 ? 255.0 : 65535.0;
  const double sigma = traced.noise_sigma_dn;
  const double black = traced.black_level;
  const double white_fraction = 1.0 - black;
  const int wp = traced.projector_width, hp = traced.projector_height;
  for (int y = row_begin; y < row_end; ++y) {
    const float* ambient = traced.ambient_dn.ptr<float>(y);
    const float* projector = traced.projector_dn.ptr<float>(y);
    const cv::Vec2d* uv = traced.projector_uv.ptr<cv::Vec2d>(y);
    T* out = image->ptr<T>(y);
    const uint64_t key = RowKey(traced.seed, image_index, y);
    double g[2] = {0.0, 0.0};
    for (int x = 0; x < width; ++x) {
      if (sigma > 0.0 && (x & 1) == 0) {
        PolarGaussianPair(key, static_cast<uint64_t>(x / 2), &g[0], &g[1]);
      }
      double value = ambient[x];
      if (projector[x] > 0.0f) {
        const double p = PatternValue(pattern, uv[x][0], uv[x][1], wp, hp);
        value += projector[x] * (black + white_fraction * p);
      }
      value += sigma * g[x & 1];
      value = std::nearbyint(value);
      value = std::clamp(value, 0.0, max_dn);
      out[x] = static_cast<T>(value);
    }
  }
}

}  // namespace

bool SimulationOptions::IsValid(std::string* why) const {
  std::ostringstream s;
  if (!(std::isfinite(shadow_epsilon_mm) && shadow_epsilon_mm > 0.0)) {
    s << "shadow_epsilon_mm: must be finite and > 0 (got " << shadow_epsilon_mm << ")";
  } else if (!(std::isfinite(projector_field_margin) && projector_field_margin >= 0.0)) {
    s << "projector_field_margin: must be finite and >= 0 (got " << projector_field_margin << ")";
  } else {
    return true;
  }
  if (why != nullptr) *why = s.str();
  return false;
}

TracedScene TraceScene(const Scene& scene,
                       const SimulationOptions& options,
                       const ProgressCallback& progress) {
  std::string why;
  FRINGE_CHECK(scene.IsValid(&why)) << "scene: " << why;
  FRINGE_CHECK(options.IsValid(&why)) << "simulation options: " << why;

  const Calibration& calib = scene.calibration;
  const PinholeModel& camera = calib.camera;
  const PinholeModel& projector = calib.projector;
  const int width = camera.width, height = camera.height;
  const IlluminationOptions& light = scene.illumination;
  const SensorOptions& sensor = scene.sensor;

  TracedScene traced;
  traced.projector_width = projector.width;
  traced.projector_height = projector.height;
  traced.black_level = light.black_level;
  traced.noise_sigma_dn = sensor.noise_sigma_dn;
  traced.bit_depth = sensor.bit_depth;
  traced.seed = sensor.seed;
  traced.ambient_dn.create(height, width);
  traced.projector_dn.create(height, width);
  traced.projector_uv.create(height, width);

  GroundTruth& truth = traced.truth;
  truth.xyz.create(height, width);
  truth.lit_visible.create(height, width);
  truth.object_id.create(height, width);
  truth.normal.create(height, width);
  truth.modulation.create(height, width);
  truth.projector_uv.create(height, width);
  // Quantization to integers adds a uniform error of variance 1/12 DN² (valid for σ ≳ 0.3 DN
  // or intensities that vary across pixels).
  truth.noise_sigma_dn = std::sqrt(sensor.noise_sigma_dn * sensor.noise_sigma_dn + 1.0 / 12.0);
  for (const Primitive& p : scene.objects) truth.objects.push_back(ToTruthObject(p));

  const Eigen::Vector3d projector_center = calib.ProjectorCenterInCamera();
  const double d_ref = scene.ReferenceDistanceMm();
  const FieldBounds field = ProjectorField(projector, options.projector_field_margin);
  const double u_max = projector.width - 0.5, v_max = projector.height - 0.5;
  const std::span<const Primitive> objects(scene.objects);

  Progress trace_progress(progress, "simulate: trace", height);
  ParallelForRows(
      height,
      [&](int row_begin, int row_end) {
        for (int y = row_begin; y < row_end; ++y) {
          float* ambient_row = traced.ambient_dn.ptr<float>(y);
          float* projector_row = traced.projector_dn.ptr<float>(y);
          cv::Vec2d* uv_row = traced.projector_uv.ptr<cv::Vec2d>(y);
          cv::Vec3f* xyz_row = truth.xyz.ptr<cv::Vec3f>(y);
          uint8_t* lit_row = truth.lit_visible.ptr<uint8_t>(y);
          uint16_t* id_row = truth.object_id.ptr<uint16_t>(y);
          cv::Vec3f* normal_row = truth.normal.ptr<cv::Vec3f>(y);
          float* modulation_row = truth.modulation.ptr<float>(y);
          cv::Vec2f* truth_uv_row = truth.projector_uv.ptr<cv::Vec2f>(y);
          for (int x = 0; x < width; ++x) {
            ambient_row[x] = 0.0f;
            projector_row[x] = 0.0f;
            uv_row[x] = cv::Vec2d(kNaNd, kNaNd);
            lit_row[x] = 0;
            modulation_row[x] = 0.0f;
            truth_uv_row[x] = cv::Vec2f(kNaN, kNaN);

            const Eigen::Vector3d ray = camera.Ray(Eigen::Vector2d(x, y));
            RayHit hit;
            if (!IntersectScene(objects,
                                Eigen::Vector3d::Zero(),
                                ray,
                                0.0,
                                std::numeric_limits<double>::infinity(),
                                &hit)) {
              xyz_row[x] = cv::Vec3f(kNaN, kNaN, kNaN);
              normal_row[x] = cv::Vec3f(kNaN, kNaN, kNaN);
              id_row[x] = 0;
              continue;
            }
            const Primitive& object = scene.objects[hit.object];
            Eigen::Vector3d n = hit.normal;
            // Planes are two-sided thin sheets: the side the camera sees.
            if (object.kind == PrimitiveKind::kPlane && n.dot(ray) > 0.0) n = -n;
            const Eigen::Vector3d& X = hit.point;
            xyz_row[x] = cv::Vec3f(X.x(), X.y(), X.z());
            normal_row[x] = cv::Vec3f(n.x(), n.y(), n.z());
            id_row[x] = static_cast<uint16_t>(hit.object + 1);
            const double reflect = sensor.gain * object.albedo;
            ambient_row[x] = static_cast<float>(reflect * light.ambient_dn);

            // Lit: the surface faces the camera and the projector, lies in the projector's frustum
            // and nothing blocks the segment to the projector centre.
            if (!(n.dot(ray) < 0.0)) continue;
            const Eigen::Vector3d to_projector = projector_center - X;
            const double distance = to_projector.norm();
            const double cos_p = n.dot(to_projector) / distance;
            if (!(cos_p > 0.0)) continue;
            const Eigen::Vector3d Xp = calib.R * X + calib.T;
            if (!(Xp.z() > 0.0)) continue;
            if (!field.Contains(Xp.x() / Xp.z(), Xp.y() / Xp.z())) continue;
            const Eigen::Vector2d uv = projector.Project(Xp);
            if (!(uv.x() >= -0.5 && uv.x() <= u_max && uv.y() >= -0.5 && uv.y() <= v_max)) continue;
            if (options.shadows) {
              const double t_eps = options.shadow_epsilon_mm / distance;
              if (AnyIntersection(objects, X, to_projector, t_eps, 1.0 - t_eps)) continue;
            }
            const double falloff =
                light.inverse_square_falloff ? (d_ref / distance) * (d_ref / distance) : 1.0;
            const double white = reflect * light.projector_dn * cos_p * falloff;
            projector_row[x] = static_cast<float>(white);
            uv_row[x] = cv::Vec2d(uv.x(), uv.y());
            truth_uv_row[x] = cv::Vec2f(uv.x(), uv.y());
            modulation_row[x] = static_cast<float>(0.5 * white * (1.0 - light.black_level));
            lit_row[x] = 1;
          }
        }
        trace_progress.Advance(row_end - row_begin);
      },
      /*min_rows=*/4);
  return traced;
}

void ShadePattern(const TracedScene& traced,
                  const PatternSpec& pattern,
                  int image_index,
                  cv::Mat* image) {
  std::string why;
  FRINGE_CHECK(pattern.IsValid(&why)) << "pattern " << image_index << ": " << why;
  FRINGE_CHECK_GE(image_index, 0) << "image index";
  FRINGE_CHECK(image != nullptr) << "output image";
  const int type = traced.bit_depth == 8 ? CV_8UC1 : CV_16UC1;
  image->create(traced.ambient_dn.rows, traced.ambient_dn.cols, type);
  ParallelForRows(traced.ambient_dn.rows, [&](int row_begin, int row_end) {
    if (type == CV_8UC1) {
      ShadeRows<uint8_t>(traced, pattern, image_index, row_begin, row_end, image);
    } else {
      ShadeRows<uint16_t>(traced, pattern, image_index, row_begin, row_end, image);
    }
  });
}

Simulation Simulate(const Scene& scene,
                    std::span<const PatternSpec> patterns,
                    const SimulationOptions& options,
                    const ProgressCallback& progress) {
  std::string why;
  for (size_t k = 0; k < patterns.size(); ++k) {
    FRINGE_CHECK(patterns[k].IsValid(&why)) << "pattern " << k << ": " << why;
  }
  TracedScene traced = TraceScene(scene, options, progress);
  Simulation simulation;
  simulation.images.resize(patterns.size());
  {
    Progress render_progress(progress, "simulate: render", static_cast<long>(patterns.size()));
    for (size_t k = 0; k < patterns.size(); ++k) {
      ShadePattern(traced, patterns[k], static_cast<int>(k), &simulation.images[k]);
      render_progress.Advance();
    }
  }
  simulation.truth = std::move(traced.truth);
  return simulation;
}

std::string SimulationImageName(int index) {
  char name[32];
  std::snprintf(name, sizeof(name), "img_%03d.png", index);
  return name;
}

void WriteSimulation(const Scene& scene,
                     std::span<const PatternSpec> patterns,
                     const Simulation& simulation,
                     const std::filesystem::path& folder) {
  FRINGE_CHECK_EQ(simulation.images.size(), patterns.size())
      << folder.string() << ": one image per pattern";
  std::error_code error;
  std::filesystem::create_directories(folder / "truth", error);
  if (error) {
    FRINGE_THROW(IoError) << folder.string() << ": cannot create folder (" << error.message()
                          << ")";
  }
  ScanManifest manifest;
  manifest.calibration = "calibration.json";
  for (size_t k = 0; k < patterns.size(); ++k) {
    const std::string name = SimulationImageName(static_cast<int>(k));
    const std::filesystem::path path = folder / name;
    bool ok = false;
    try {
      ok = cv::imwrite(path.string(), simulation.images[k]);
    } catch (const cv::Exception& e) {
      FRINGE_THROW(IoError) << path.string() << ": cannot write image " << k << " (" << e.what()
                            << ")";
    }
    if (!ok) FRINGE_THROW(IoError) << path.string() << ": cannot write image " << k;
    manifest.images.push_back(ScanImage{name, patterns[k]});
  }
  WriteScanManifest(manifest, folder / "scan.json");
  WriteCalibration(scene.calibration, folder / "calibration.json");
  WriteGroundTruth(simulation.truth, folder / "truth");
  WriteSceneJson(scene, folder / "scene.json");
}

}  // namespace fringe
