#include "fringe/merge/tsdf.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/core/timing.h"
#include "fringe/merge/merge_internal.h"
#include "fringe/mesh/open3d_internal.h"

#include <open3d/pipelines/integration/ScalableTSDFVolume.h>
#include <open3d/pipelines/integration/UniformTSDFVolume.h>
#include <tbb/combinable.h>
#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <unordered_map>
#include <utility>

namespace fringe {
namespace {

using Clock = std::chrono::steady_clock;

bool FiniteAtLeast(double value, double low) { return std::isfinite(value) && value >= low; }

// Block indices are packed into 64-bit keys, 21 bits per axis (±2^20 blocks).
constexpr int kKeyBits = 21;
constexpr std::int64_t kKeyOffset = std::int64_t{1} << (kKeyBits - 1);
constexpr std::uint64_t kKeyMask = (std::uint64_t{1} << kKeyBits) - 1;
constexpr std::uint64_t kEmptyKey = ~std::uint64_t{0};

bool InKeyRange(const Eigen::Vector3i& b) {
  return (b.array() >= -kKeyOffset).all() && (b.array() < kKeyOffset).all();
}

std::uint64_t PackKey(const Eigen::Vector3i& b) {
  return (static_cast<std::uint64_t>(b.x() + kKeyOffset) << (2 * kKeyBits)) |
         (static_cast<std::uint64_t>(b.y() + kKeyOffset) << kKeyBits) |
         static_cast<std::uint64_t>(b.z() + kKeyOffset);
}

Eigen::Vector3i UnpackKey(std::uint64_t key) {
  return {
      static_cast<int>(static_cast<std::int64_t>((key >> (2 * kKeyBits)) & kKeyMask) - kKeyOffset),
      static_cast<int>(static_cast<std::int64_t>((key >> kKeyBits) & kKeyMask) - kKeyOffset),
      static_cast<int>(static_cast<std::int64_t>(key & kKeyMask) - kKeyOffset)};
}

// An open-addressing set of block keys (linear probing), one per thread while allocating:
// neighbouring pixels touch the same few blocks, so most inserts hit an existing key.
class KeySet {
 public:
  KeySet() : slots_(1024, kEmptyKey), mask_(1023) {}
  void Insert(std::uint64_t key) {
    if (key == last_) return;
    last_ = key;
    std::size_t i = Hash(key);
    while (slots_[i] != kEmptyKey) {
      if (slots_[i] == key) return;
      i = (i + 1) & mask_;
    }
    slots_[i] = key;
    if (++count_ * 2 > slots_.size()) Grow();
  }
  template <typename F>
  void ForEach(F&& f) const {
    for (std::uint64_t k : slots_) {
      if (k != kEmptyKey) f(k);
    }
  }
  std::size_t size() const { return count_; }

 private:
  std::size_t Hash(std::uint64_t key) const {
    return static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ull) >> 20) & mask_;
  }
  void Grow() {
    std::vector<std::uint64_t> old(slots_.size() * 2, kEmptyKey);
    old.swap(slots_);
    mask_ = slots_.size() - 1;
    for (std::uint64_t k : old) {
      if (k == kEmptyKey) continue;
      std::size_t i = Hash(k);
      while (slots_[i] != kEmptyKey) i = (i + 1) & mask_;
      slots_[i] = k;
    }
  }
  std::vector<std::uint64_t> slots_;
  std::size_t mask_;
  std::size_t count_ = 0;
  std::uint64_t last_ = kEmptyKey;
};

double Median(std::vector<float>* values) {
  if (values->empty()) return 0.0;
  auto mid = values->begin() + static_cast<std::ptrdiff_t>(values->size() / 2);
  std::nth_element(values->begin(), mid, values->end());
  return *mid;
}

// Medians over the mergeable pixels of some views (every 4th row and column): the pixel
// footprint Z / f and σ_r.
struct ViewStatistics {
  double footprint_mm = 0.0;
  double sigma_mm = 0.0;  // 0: no view has a sigma map.
};

ViewStatistics MeasureViews(std::span<const MergeView> views) {
  constexpr int kStride = 4;
  std::vector<float> footprints;
  std::vector<float> sigmas;
  for (const MergeView& view : views) {
    const cv::Mat usable = merge_internal::MergeablePixels(view);
    const double focal = std::sqrt(view.camera.K(0, 0) * view.camera.K(1, 1));
    for (int r = 0; r < usable.rows; r += kStride) {
      const std::uint8_t* u = usable.ptr<std::uint8_t>(r);
      const cv::Vec3f* xyz = view.map.xyz.ptr<cv::Vec3f>(r);
      for (int c = 0; c < usable.cols; c += kStride) {
        if (!u[c]) continue;
        footprints.push_back(static_cast<float>(std::abs(xyz[c][2]) / focal));
        if (!view.sigma.empty()) sigmas.push_back(view.sigma.at<float>(r, c));
      }
    }
  }
  return {Median(&footprints), Median(&sigmas)};
}

TsdfOptions Resolve(const TsdfOptions& options, const ViewStatistics& stats) {
  TsdfOptions resolved = options;
  if (resolved.voxel_mm == 0.0) {
    resolved.voxel_mm = std::max(stats.footprint_mm, 2.0 * stats.sigma_mm);
  }
  if (resolved.truncation_mm == 0.0) {
    resolved.truncation_mm = std::max(4.0 * resolved.voxel_mm, 5.0 * stats.sigma_mm);
  }
  if (resolved.reference_sigma_mm == 0.0) resolved.reference_sigma_mm = stats.sigma_mm;
  return resolved;
}

void CheckOptions(const TsdfOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "merge: " << why;
}

// Camera projection in float, as PinholeModel::Project for every model but the tilted one
// (which goes through PinholeModel::Project itself).
struct Projector {
  float fx, fy, cx, cy, skew;
  float k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0, k4 = 0, k5 = 0, k6 = 0;
  float s1 = 0, s2 = 0, s3 = 0, s4 = 0;
  bool tilted = false;
  // Largest x² + y² (undistorted normalised) of the image's border rays, with a margin:
  // beyond it a strongly distorted model can fold back into the image.
  float max_r2 = std::numeric_limits<float>::infinity();

  explicit Projector(const PinholeModel& camera) {
    fx = static_cast<float>(camera.K(0, 0));
    fy = static_cast<float>(camera.K(1, 1));
    cx = static_cast<float>(camera.K(0, 2));
    cy = static_cast<float>(camera.K(1, 2));
    skew = static_cast<float>(camera.K(0, 1));
    const std::vector<double>& d = camera.dist;
    const auto at = [&](std::size_t i) { return i < d.size() ? static_cast<float>(d[i]) : 0.0f; };
    k1 = at(0), k2 = at(1), p1 = at(2), p2 = at(3), k3 = at(4), k4 = at(5), k5 = at(6), k6 = at(7);
    s1 = at(8), s2 = at(9), s3 = at(10), s4 = at(11);
    tilted = at(12) != 0.0f || at(13) != 0.0f;
    if (camera.HasDistortion()) {
      double r2 = 0.0;
      const auto border = [&](double c, double r) {
        const Eigen::Vector3d ray = camera.Ray({c, r});
        if (ray.allFinite()) r2 = std::max(r2, ray.head<2>().squaredNorm());
      };
      for (int c = 0; c < camera.width; ++c) border(c, 0), border(c, camera.height - 1);
      for (int r = 0; r < camera.height; ++r) border(0, r), border(camera.width - 1, r);
      max_r2 = static_cast<float>(r2 * 1.1);
    }
  }
};

// What a pixel gives a voxel, packed so that a bilinear read loads two cache lines and
// interpolates all of it in one vector operation: range |X − C| (mm; NaN where the pixel is
// not mergeable), weight (σ_ref / σ_r)² (1 without a sigma map), |cos θ| between ray and
// surface normal (1 with normal_distance off), and 0.
using PixelSample = Eigen::Array4f;

// One view, prepared for integration.
struct PreparedView {
  int width = 0, height = 0;
  std::vector<PixelSample, Eigen::aligned_allocator<PixelSample>> samples;  // H×W, row-major.
  std::vector<Eigen::Array3f> rgb;  // H×W RGB in [0, 255], or empty.
  Eigen::Matrix3f view_from_world_rotation;
  Eigen::Vector3f view_from_world_translation;
  Eigen::Vector3f viewpoint;  // C, view frame.
  float inv_focal = 1.0f;     // 1 / sqrt(fx fy): pixel footprint per mm of range.
  const PinholeModel* camera = nullptr;
  float Range(int r, int c) const { return samples[static_cast<std::size_t>(r) * width + c][0]; }
};

// Smallest |cos θ| the along-ray distance is scaled by (θ = 84°): beyond it the normal of a
// grazing pixel is itself too uncertain to trust more.
constexpr float kMinCosine = 0.1f;

// |cos θ| between the ray through pixel (r, c) and the surface normal there: the map's normal,
// or the cross product of the central (else one-sided) differences of the neighbouring points;
// 1 where neither exists.
float RayCosine(const MergeView& view, const cv::Mat& usable, int r, int c) {
  const cv::Mat& xyz = view.map.xyz;
  const auto point = [&](int rr, int cc) {
    const cv::Vec3f& p = xyz.at<cv::Vec3f>(rr, cc);
    return Eigen::Vector3f(p[0], p[1], p[2]);
  };
  const auto ok = [&](int rr, int cc) {
    return rr >= 0 && cc >= 0 && rr < xyz.rows && cc < xyz.cols && usable.at<std::uint8_t>(rr, cc);
  };
  const Eigen::Vector3f x = point(r, c);
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();
  if (!view.map.normals.empty()) {
    const cv::Vec3f& n = view.map.normals.at<cv::Vec3f>(r, c);
    normal = Eigen::Vector3f(n[0], n[1], n[2]);
  } else {
    const auto difference = [&](int dr, int dc) -> Eigen::Vector3f {
      const bool ahead = ok(r + dr, c + dc), behind = ok(r - dr, c - dc);
      if (ahead && behind) return point(r + dr, c + dc) - point(r - dr, c - dc);
      if (ahead) return point(r + dr, c + dc) - x;
      if (behind) return x - point(r - dr, c - dc);
      return Eigen::Vector3f::Zero();
    };
    normal = difference(0, 1).cross(difference(1, 0));
  }
  const Eigen::Vector3f ray = x - view.view.viewpoint;
  const float scale = normal.norm() * ray.norm();
  if (!(scale > 0.0f) || !std::isfinite(scale)) return 1.0f;
  return std::max(std::abs(normal.dot(ray)) / scale, kMinCosine);
}

PreparedView PrepareView(const MergeView& view,
                         double reference_sigma_mm,
                         bool colors,
                         bool normal_distance) {
  PreparedView p;
  p.width = view.map.xyz.cols;
  p.height = view.map.xyz.rows;
  p.camera = &view.camera;
  const Eigen::Isometry3d view_from_world = view.world_from_view.inverse();
  p.view_from_world_rotation = view_from_world.linear().cast<float>();
  p.view_from_world_translation = view_from_world.translation().cast<float>();
  p.viewpoint = view.view.viewpoint;
  p.inv_focal = static_cast<float>(1.0 / std::sqrt(view.camera.K(0, 0) * view.camera.K(1, 1)));
  const cv::Mat usable = merge_internal::MergeablePixels(view);
  const std::size_t pixels = static_cast<std::size_t>(p.width) * p.height;
  p.samples.resize(pixels);
  const bool weighted = !view.sigma.empty() && reference_sigma_mm > 0.0;
  const bool textured = colors && !view.map.texture.empty();
  if (textured) p.rgb.resize(pixels);
  const float reference = static_cast<float>(reference_sigma_mm);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  ParallelForRows(p.height, [&](int begin, int end) {
    for (int r = begin; r < end; ++r) {
      const std::uint8_t* u = usable.ptr<std::uint8_t>(r);
      const cv::Vec3f* xyz = view.map.xyz.ptr<cv::Vec3f>(r);
      const float* sigma = weighted ? view.sigma.ptr<float>(r) : nullptr;
      PixelSample* out = p.samples.data() + static_cast<std::size_t>(r) * p.width;
      for (int c = 0; c < p.width; ++c) {
        if (!u[c]) {
          out[c] = PixelSample(nan, 0.0f, 1.0f, 0.0f);
          continue;
        }
        const Eigen::Vector3f x(xyz[c][0], xyz[c][1], xyz[c][2]);
        const float ratio = weighted ? reference / sigma[c] : 1.0f;
        out[c] = PixelSample((x - p.viewpoint).norm(),
                             ratio * ratio,
                             normal_distance ? RayCosine(view, usable, r, c) : 1.0f,
                             0.0f);
      }
      if (textured) {
        Eigen::Array3f* rgb = p.rgb.data() + static_cast<std::size_t>(r) * p.width;
        for (int c = 0; c < p.width; ++c) {
          rgb[c] = merge_internal::TexelRgb(view.map.texture, r, c).array();
        }
      }
    }
  });
  return p;
}

// What a voxel reads from the view at its projection.
struct Reading {
  PixelSample sample;  // range, weight, cosine, 0.
  Eigen::Array3f rgb = Eigen::Array3f::Zero();
};

// The view's range at pixel position (u, v) (see TsdfSampling). False where not observed.
// Bilinear sampling does not fall back to the nearest pixel next to a hole or a silhouette:
// there the range changes by up to footprint / cos θ per pixel, and a half-pixel offset put
// vertices of the noise-free test sphere 0.13 mm off (0.005 mm without the fallback).
// Neighbouring pixels of one surface differ in range by footprint · tan θ (θ between ray and
// normal), diagonal ones by √2 times that; bilinear reading accepts up to θ = 80° (the edge
// test of mesh/organized.h: 1 / cos 80° ≈ 5.8 footprints) and treats larger steps as depth
// edges. A surface steeper than that in one view is read from the others.
const float kMaxSpreadFootprints =
    static_cast<float>(std::sqrt(2.0) * std::tan(80.0 * M_PI / 180.0));

inline bool Read(const PreparedView& p,
                 float u,
                 float v,
                 bool bilinear,
                 bool colored,
                 float truncation,
                 Reading* out) {
  if (!(u >= -0.5f && v >= -0.5f && u < p.width - 0.5f && v < p.height - 0.5f)) return false;
  if (bilinear) {
    const float x0f = std::floor(u);
    const float y0f = std::floor(v);
    const int x0 = static_cast<int>(x0f);
    const int y0 = static_cast<int>(y0f);
    if (!(x0 >= 0 && y0 >= 0 && x0 + 1 < p.width && y0 + 1 < p.height)) return false;
    const std::size_t i = static_cast<std::size_t>(y0) * p.width + x0;
    const PixelSample& s00 = p.samples[i];
    const PixelSample& s01 = p.samples[i + 1];
    const PixelSample& s10 = p.samples[i + p.width];
    const PixelSample& s11 = p.samples[i + p.width + 1];
    const float r00 = s00[0], r01 = s01[0], r10 = s10[0], r11 = s11[0];
    const float lo = std::min(std::min(r00, r01), std::min(r10, r11));
    const float hi = std::max(std::max(r00, r01), std::max(r10, r11));
    // A neighbour that is not usable (NaN) makes the sum NaN, and the read fails.
    const float sum = r00 + r01 + r10 + r11;
    if (!(sum == sum && hi - lo < std::max(truncation, kMaxSpreadFootprints * lo * p.inv_focal))) {
      return false;
    }
    const float ax = u - x0f, ay = v - y0f;
    const float w00 = (1 - ax) * (1 - ay), w01 = ax * (1 - ay);
    const float w10 = (1 - ax) * ay, w11 = ax * ay;
    out->sample = w00 * s00 + w01 * s01 + w10 * s10 + w11 * s11;
    if (colored) {
      out->rgb = w00 * p.rgb[i] + w01 * p.rgb[i + 1] + w10 * p.rgb[i + p.width] +
                 w11 * p.rgb[i + p.width + 1];
    }
    return true;
  }
  const std::size_t i =
      static_cast<std::size_t>(v + 0.5f) * p.width + static_cast<std::size_t>(u + 0.5f);
  out->sample = p.samples[i];
  if (!(out->sample[0] == out->sample[0])) return false;
  if (colored) out->rgb = p.rgb[i];
  return true;
}

}  // namespace

const char* ToString(TsdfSampling sampling) {
  switch (sampling) {
    case TsdfSampling::kNearest:
      return "nearest";
    case TsdfSampling::kBilinear:
      return "bilinear";
  }
  return "?";
}

TsdfSampling ParseTsdfSampling(std::string_view name) {
  for (TsdfSampling s : {TsdfSampling::kNearest, TsdfSampling::kBilinear}) {
    if (name == ToString(s)) return s;
  }
  FRINGE_THROW(InvalidArgumentError)
      << "unknown TSDF sampling \"" << name << "\" (expected one of nearest, bilinear)";
}

bool TsdfOptions::IsValid(std::string* why) const {
  const auto number = [](double v) {
    char buffer[32];
    std::snprintf(buffer, sizeof(buffer), "%g", v);
    return std::string(buffer);
  };
  if (!FiniteAtLeast(voxel_mm, 0.0)) {
    return Fail(why, "voxel_mm must be >= 0 and finite, got " + number(voxel_mm));
  }
  if (!FiniteAtLeast(truncation_mm, 0.0)) {
    return Fail(why, "truncation_mm must be >= 0 and finite, got " + number(truncation_mm));
  }
  if (truncation_mm > 0.0 && voxel_mm > 0.0 && truncation_mm < voxel_mm) {
    return Fail(why,
                "truncation_mm (" + number(truncation_mm) + ") must be >= voxel_mm (" +
                    number(voxel_mm) + ")");
  }
  if (!FiniteAtLeast(reference_sigma_mm, 0.0)) {
    return Fail(why,
                "reference_sigma_mm must be >= 0 and finite, got " + number(reference_sigma_mm));
  }
  if (!FiniteAtLeast(min_weight, 0.0)) {
    return Fail(why, "min_weight must be >= 0 and finite, got " + number(min_weight));
  }
  if (block_resolution < 4 || block_resolution > 64) {
    return Fail(why,
                "block_resolution must be in [4, 64], got " + std::to_string(block_resolution));
  }
  if (max_voxels < 1)
    return Fail(why, "max_voxels must be >= 1, got " + std::to_string(max_voxels));
  return true;
}

std::string TsdfReport::BriefReport() const {
  double mean_ms = 0.0;
  for (double ms : integrate_ms) mean_ms += ms;
  if (!integrate_ms.empty()) mean_ms /= static_cast<double>(integrate_ms.size());
  char buffer[320];
  std::snprintf(buffer,
                sizeof(buffer),
                "TSDF: %d views, voxel %.3g mm, truncation %.3g mm, %ld blocks (%.3g M voxels), "
                "integrate %.0f ms/view, extract %.0f ms, %ld vertices, %ld triangles",
                views,
                voxel_mm,
                truncation_mm,
                blocks,
                static_cast<double>(voxels) * 1e-6,
                mean_ms,
                extract_ms,
                vertices,
                triangles);
  return buffer;
}

TsdfOptions ResolveTsdfOptions(std::span<const MergeView> views, const TsdfOptions& options) {
  CheckOptions(options);
  if (views.empty()) FRINGE_THROW(InvalidArgumentError) << "merge: no views";
  for (std::size_t i = 0; i < views.size(); ++i) {
    CheckMergeView(views[i], static_cast<int>(i), /*needs_camera=*/true);
  }
  return Resolve(options, MeasureViews(views));
}

// ---------------------------------------------------------------------------------------------
// The volume

struct TsdfVolume::Impl {
  TsdfOptions given;
  TsdfOptions options;
  bool resolved = false;
  int resolution = 16;
  int block_voxels = 4096;
  std::unordered_map<std::uint64_t, int> slot_of_key;
  std::vector<Eigen::Vector3i> block_of_slot;
  // Voxel i of slot s at [s · block_voxels + i], i = (x · R + y) · R + z (Open3D's order).
  std::vector<float> tsdf;
  std::vector<float> weight;
  std::vector<float> color;  // 4 per voxel: R, G, B in [0, 255] and their weight; or empty.
  TsdfReport report;

  explicit Impl(const TsdfOptions& o) : given(o), options(o) {
    resolution = o.block_resolution;
    block_voxels = resolution * resolution * resolution;
  }

  double BlockLength() const { return options.voxel_mm * resolution; }

  void Integrate(const MergeView& view, bool remove);
  std::vector<int> AllocateBlocks(const MergeView& view, const PreparedView& prepared);
  long IntegrateBlock(const PreparedView& prepared,
                      const Projector& projector,
                      int slot,
                      bool remove);
};

std::vector<int> TsdfVolume::Impl::AllocateBlocks(const MergeView& view,
                                                  const PreparedView& prepared) {
  const float voxel = static_cast<float>(options.voxel_mm);
  const float truncation = static_cast<float>(options.truncation_mm);
  const float inv_block = static_cast<float>(1.0 / BlockLength());
  const Eigen::Matrix3f rotation = view.world_from_view.linear().cast<float>();
  const Eigen::Vector3f translation = view.world_from_view.translation().cast<float>();
  const int samples = static_cast<int>(std::ceil(2.0f * truncation / voxel)) + 1;
  const float step = 2.0f * truncation / static_cast<float>(samples - 1);
  tbb::enumerable_thread_specific<KeySet> sets;
  std::atomic<bool> out_of_range{false};
  ParallelForRows(prepared.height, [&](int begin, int end) {
    KeySet& set = sets.local();
    for (int r = begin; r < end; ++r) {
      const cv::Vec3f* xyz = view.map.xyz.ptr<cv::Vec3f>(r);
      for (int c = 0; c < prepared.width; ++c) {
        const float range = prepared.Range(r, c);
        if (!(range == range)) continue;
        const Eigen::Vector3f x(xyz[c][0], xyz[c][1], xyz[c][2]);
        const Eigen::Vector3f direction = (x - prepared.viewpoint) / range;
        // The ray segment in the world frame: C_w + s · d_w, s over [r − t, r + t].
        const Eigen::Vector3f origin = rotation * prepared.viewpoint + translation;
        const Eigen::Vector3f direction_world = rotation * direction;
        for (int k = 0; k < samples; ++k) {
          const float s = range - truncation + step * static_cast<float>(k);
          if (s <= 0.0f) continue;
          const Eigen::Vector3f p = (origin + s * direction_world) * inv_block;
          const Eigen::Vector3i b(static_cast<int>(std::floor(p.x())),
                                  static_cast<int>(std::floor(p.y())),
                                  static_cast<int>(std::floor(p.z())));
          if (!InKeyRange(b)) {
            out_of_range = true;
            continue;
          }
          set.Insert(PackKey(b));
        }
      }
    }
  });
  if (out_of_range) {
    FRINGE_THROW(InvalidArgumentError)
        << "merge: view " << report.views << " reaches further than 2^20 blocks ("
        << BlockLength() * static_cast<double>(kKeyOffset)
        << " mm) from the world origin; use a larger voxel_mm (now " << options.voxel_mm
        << " mm) or move the world origin near the object";
  }
  std::vector<std::uint64_t> keys;
  for (const KeySet& set : sets) set.ForEach([&](std::uint64_t k) { keys.push_back(k); });
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());

  long new_blocks = 0;
  for (std::uint64_t k : keys) new_blocks += slot_of_key.count(k) == 0;
  const long needed = (static_cast<long>(block_of_slot.size()) + new_blocks) * block_voxels;
  if (needed > options.max_voxels) {
    char buffer[64];
    std::snprintf(buffer,
                  sizeof(buffer),
                  "%.3g M voxels (max_voxels = %.3g M)",
                  static_cast<double>(needed) * 1e-6,
                  static_cast<double>(options.max_voxels) * 1e-6);
    FRINGE_THROW(InvalidArgumentError)
        << "merge: the volume would need " << buffer << "; use a larger voxel_mm (now "
        << options.voxel_mm << " mm) or raise max_voxels";
  }

  std::vector<int> touched;
  touched.reserve(keys.size());
  for (std::uint64_t k : keys) {
    auto [it, inserted] = slot_of_key.emplace(k, static_cast<int>(block_of_slot.size()));
    if (inserted) block_of_slot.push_back(UnpackKey(k));
    touched.push_back(it->second);
  }
  const std::size_t total = block_of_slot.size() * static_cast<std::size_t>(block_voxels);
  tsdf.resize(total, 0.0f);
  weight.resize(total, 0.0f);
  if (!color.empty() || (options.colors && !prepared.rgb.empty())) color.resize(4 * total, 0.0f);
  return touched;
}

long TsdfVolume::Impl::IntegrateBlock(const PreparedView& p,
                                      const Projector& projector,
                                      int slot,
                                      bool remove) {
  const int n = resolution;
  const float voxel = static_cast<float>(options.voxel_mm);
  const float truncation = static_cast<float>(options.truncation_mm);
  const float inv_truncation = 1.0f / truncation;
  const bool bilinear = options.sampling == TsdfSampling::kBilinear;
  const bool colored = !p.rgb.empty() && !color.empty();
  const Eigen::Vector3i first = block_of_slot[slot] * n;
  const std::size_t offset = static_cast<std::size_t>(slot) * block_voxels;
  float* const block_tsdf = tsdf.data() + offset;
  float* const block_weight = weight.data() + offset;
  float* const block_color = colored ? color.data() + 4 * offset : nullptr;
  const Eigen::Matrix3f& rotation = p.view_from_world_rotation;
  const Eigen::Vector3f step = rotation.col(2) * voxel;
  const Eigen::Vector3f c = p.viewpoint;
  // Per row of voxels along z: pixel position and distance to C (vectorisable), then the
  // reads and updates.
  std::array<float, 64> us, vs, ds;
  long updated = 0;
  for (int x = 0; x < n; ++x) {
    for (int y = 0; y < n; ++y) {
      const Eigen::Vector3d centre_world =
          (Eigen::Vector3d(first.x() + x, first.y() + y, first.z()) +
           Eigen::Vector3d::Constant(0.5)) *
          options.voxel_mm;
      const Eigen::Vector3f q0 =
          rotation * centre_world.cast<float>() + p.view_from_world_translation;
      if (projector.tilted) {
        for (int z = 0; z < n; ++z) {
          const Eigen::Vector3f q = q0 + static_cast<float>(z) * step;
          const Eigen::Vector2d pixel = p.camera->Project(q.cast<double>());
          const bool ok =
              q.z() > 0.0f && (q.x() * q.x() + q.y() * q.y()) < projector.max_r2 * q.z() * q.z();
          us[z] = ok ? static_cast<float>(pixel.x()) : -1.0f;
          vs[z] = static_cast<float>(pixel.y());
          ds[z] = (q - c).norm();
        }
      } else {
        for (int z = 0; z < n; ++z) {
          const float fz = static_cast<float>(z);
          const float qx = q0.x() + fz * step.x();
          const float qy = q0.y() + fz * step.y();
          const float qz = q0.z() + fz * step.z();
          const float inv_z = 1.0f / qz;
          const float xn = qx * inv_z, yn = qy * inv_z;
          const float r2 = xn * xn + yn * yn;
          const float r4 = r2 * r2;
          const float r6 = r4 * r2;
          const float radial = (1.0f + projector.k1 * r2 + projector.k2 * r4 + projector.k3 * r6) /
                               (1.0f + projector.k4 * r2 + projector.k5 * r4 + projector.k6 * r6);
          const float xd = xn * radial + 2.0f * projector.p1 * xn * yn +
                           projector.p2 * (r2 + 2.0f * xn * xn) + projector.s1 * r2 +
                           projector.s2 * r4;
          const float yd = yn * radial + projector.p1 * (r2 + 2.0f * yn * yn) +
                           2.0f * projector.p2 * xn * yn + projector.s3 * r2 + projector.s4 * r4;
          const bool ok = qz > 0.0f && r2 < projector.max_r2;
          us[z] = ok ? projector.fx * xd + projector.skew * yd + projector.cx : -1.0f;
          vs[z] = projector.fy * yd + projector.cy;
          const float dx = qx - c.x(), dy = qy - c.y(), dz = qz - c.z();
          ds[z] = std::sqrt(dx * dx + dy * dy + dz * dz);
        }
      }
      const int row = (x * n + y) * n;
      for (int z = 0; z < n; ++z) {
        Reading reading;
        if (!Read(p, us[z], vs[z], bilinear, colored, truncation, &reading)) continue;
        const float range = reading.sample[0], observation_weight = reading.sample[1];
        // Hidden when more than the truncation behind the surface along the ray (not along the
        // normal: a grazing ray's chord through a thin or curved object is short).
        const float along_ray = range - ds[z];
        if (along_ray < -truncation || !(observation_weight > 0.0f)) continue;
        const float sdf = along_ray * reading.sample[2];
        const float value = std::min(sdf * inv_truncation, 1.0f);
        const int i = row + z;
        const float w_old = block_weight[i];
        // Removal subtracts the same observation from the weighted mean (exact up to rounding);
        // a voxel left with no weight (to rounding) is unobserved again.
        const float w_obs = remove ? -observation_weight : observation_weight;
        const float w_new = w_old + w_obs;
        if (remove && !(w_new > 1e-4f * observation_weight)) {
          block_tsdf[i] = 0.0f;
          block_weight[i] = 0.0f;
          if (colored) std::fill_n(block_color + 4 * i, 4, 0.0f);
          ++updated;
          continue;
        }
        block_tsdf[i] = (block_tsdf[i] * w_old + value * w_obs) / w_new;
        block_weight[i] = w_new;
        if (colored) {
          float* voxel_color = block_color + 4 * i;
          const float cw_new = voxel_color[3] + w_obs;
          const float a = voxel_color[3] / cw_new, b = w_obs / cw_new;
          for (int k = 0; k < 3; ++k) voxel_color[k] = a * voxel_color[k] + b * reading.rgb[k];
          voxel_color[3] = cw_new;
        }
        ++updated;
      }
    }
  }
  return updated;
}

void TsdfVolume::Impl::Integrate(const MergeView& view, bool remove) {
  const auto start = Clock::now();
  CheckMergeView(view, report.views, /*needs_camera=*/true);
  if (remove && !resolved) {
    FRINGE_THROW(InvalidArgumentError) << "merge: no view has been integrated, none can be removed";
  }
  TsdfOptions next = options;
  if (!resolved) {
    const ViewStatistics stats = MeasureViews(std::span<const MergeView>(&view, 1));
    next = Resolve(options, stats);
  } else if (next.reference_sigma_mm == 0.0 && !view.sigma.empty()) {
    next.reference_sigma_mm = MeasureViews(std::span<const MergeView>(&view, 1)).sigma_mm;
  }
  if (!(next.voxel_mm > 0.0 && next.truncation_mm >= next.voxel_mm)) {
    FRINGE_THROW(InvalidArgumentError)
        << "merge: view " << report.views << ": cannot choose the voxel size (median footprint "
        << next.voxel_mm << " mm); set voxel_mm";
  }
  const TsdfOptions before = options;
  options = next;
  try {
    const PreparedView prepared =
        PrepareView(view, options.reference_sigma_mm, options.colors, options.normal_distance);
    const std::vector<int> touched = AllocateBlocks(view, prepared);
    const Projector projector(view.camera);
    tbb::combinable<long> updated;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, touched.size()),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        long count = 0;
                        for (std::size_t b = range.begin(); b != range.end(); ++b) {
                          count += IntegrateBlock(prepared, projector, touched[b], remove);
                        }
                        updated.local() += count;
                      });
    resolved = true;
    report.voxel_mm = options.voxel_mm;
    report.truncation_mm = options.truncation_mm;
    report.reference_sigma_mm = options.reference_sigma_mm;
    report.blocks = static_cast<long>(block_of_slot.size());
    report.voxels = report.blocks * block_voxels;
    if (remove) {
      report.views -= 1;
      if (!report.updated_voxels.empty()) report.updated_voxels.pop_back();
      if (!report.integrate_ms.empty()) report.integrate_ms.pop_back();
    } else {
      report.views += 1;
      report.updated_voxels.push_back(updated.combine(std::plus<long>()));
      report.integrate_ms.push_back(MillisecondsSince(start));
    }
  } catch (...) {
    options = before;  // AllocateBlocks throws before it changes the volume.
    throw;
  }
}

TsdfVolume::TsdfVolume(const TsdfOptions& options) {
  CheckOptions(options);
  impl_ = std::make_unique<Impl>(options);
}
TsdfVolume::~TsdfVolume() = default;
TsdfVolume::TsdfVolume(TsdfVolume&&) noexcept = default;
TsdfVolume& TsdfVolume::operator=(TsdfVolume&&) noexcept = default;

void TsdfVolume::Integrate(const MergeView& view) { impl_->Integrate(view, /*remove=*/false); }
void TsdfVolume::Remove(const MergeView& view) { impl_->Integrate(view, /*remove=*/true); }

const TsdfOptions& TsdfVolume::Options() const { return impl_->options; }
const TsdfReport& TsdfVolume::Report() const { return impl_->report; }
int TsdfVolume::ViewCount() const { return impl_->report.views; }

void TsdfVolume::Reset() { impl_ = std::make_unique<Impl>(impl_->given); }

bool TsdfVolume::Sample(const Eigen::Vector3d& point_world, double* sdf_mm, double* weight) const {
  const Impl& v = *impl_;
  if (!v.resolved || !point_world.allFinite()) return false;
  const Eigen::Vector3d g = (point_world / v.options.voxel_mm).array().floor();
  if (!(g.array().abs() < 1e9).all()) return false;
  const Eigen::Vector3i voxel = g.cast<int>();
  const int n = v.resolution;
  const Eigen::Vector3i block(static_cast<int>(std::floor(voxel.x() / static_cast<double>(n))),
                              static_cast<int>(std::floor(voxel.y() / static_cast<double>(n))),
                              static_cast<int>(std::floor(voxel.z() / static_cast<double>(n))));
  if (!InKeyRange(block)) return false;
  const auto it = v.slot_of_key.find(PackKey(block));
  if (it == v.slot_of_key.end()) return false;
  const Eigen::Vector3i local = voxel - block * n;
  const std::size_t i = static_cast<std::size_t>(it->second) * v.block_voxels +
                        (local.x() * n + local.y()) * n + local.z();
  if (!(v.weight[i] > 0.0f)) return false;
  if (sdf_mm) *sdf_mm = v.tsdf[i] * v.options.truncation_mm;
  if (weight) *weight = v.weight[i];
  return true;
}

SurfaceMesh TsdfVolume::ExtractMesh(TsdfReport* report) const {
  namespace o3d = open3d::pipelines::integration;
  const auto start = Clock::now();
  const Impl& v = *impl_;
  if (!v.resolved) {
    FRINGE_THROW(InvalidArgumentError) << "merge: the volume holds no surface (no view integrated)";
  }
  const bool colored = !v.color.empty();
  const o3d::TSDFVolumeColorType color_type =
      colored ? o3d::TSDFVolumeColorType::RGB8 : o3d::TSDFVolumeColorType::NoColor;
  const double voxel = v.options.voxel_mm;
  const double block_length = v.BlockLength();
  const float min_weight = static_cast<float>(v.options.min_weight);
  const int slots = static_cast<int>(v.block_of_slot.size());

  // Which blocks can hold surface: marching cubes rooted in block b reach into b + {0, 1}³, so
  // b is needed as a root when the observed voxels of those blocks have both signs, and as a
  // neighbour when a root below it is needed. Only those are copied into Open3D's units
  // (48 bytes a voxel), in parallel, then handed to one ScalableTSDFVolume in slot order (so
  // the output does not depend on the threads).
  constexpr std::uint8_t kPositive = 1, kNegative = 2;
  std::vector<std::uint8_t> signs(slots, 0);
  tbb::combinable<long> observed;
  tbb::parallel_for(0, slots, [&](int s) {
    const std::size_t offset = static_cast<std::size_t>(s) * v.block_voxels;
    const float* w = v.weight.data() + offset;
    const float* t = v.tsdf.data() + offset;
    long count = 0;
    std::uint8_t flags = 0;
    for (int i = 0; i < v.block_voxels; ++i) {
      if (!(w[i] > 0.0f && w[i] >= min_weight)) continue;
      ++count;
      flags |= t[i] < 0.0f ? kNegative : kPositive;
    }
    signs[s] = flags;
    observed.local() += count;
  });
  const auto slot_at = [&](const Eigen::Vector3i& b) {
    if (!InKeyRange(b)) return -1;
    const auto it = v.slot_of_key.find(PackKey(b));
    return it == v.slot_of_key.end() ? -1 : it->second;
  };
  std::vector<std::uint8_t> root(slots, 0), copy(slots, 0);
  tbb::parallel_for(0, slots, [&](int s) {
    std::uint8_t flags = 0;
    for (int k = 0; k < 8; ++k) {
      const int n = slot_at(v.block_of_slot[s] + Eigen::Vector3i(k & 1, (k >> 1) & 1, k >> 2));
      if (n >= 0) flags |= signs[n];
    }
    root[s] = flags == (kPositive | kNegative);
  });
  tbb::parallel_for(0, slots, [&](int s) {
    if (signs[s] == 0) return;
    for (int k = 0; k < 8 && !copy[s]; ++k) {
      const int n = slot_at(v.block_of_slot[s] - Eigen::Vector3i(k & 1, (k >> 1) & 1, k >> 2));
      copy[s] = n >= 0 && root[n];
    }
  });
  std::vector<std::shared_ptr<o3d::UniformTSDFVolume>> units(slots);
  tbb::parallel_for(0, slots, [&](int s) {
    if (!copy[s]) return;
    const std::size_t offset = static_cast<std::size_t>(s) * v.block_voxels;
    const float* w = v.weight.data() + offset;
    const float* t = v.tsdf.data() + offset;
    auto unit =
        std::make_shared<o3d::UniformTSDFVolume>(block_length,
                                                 v.resolution,
                                                 v.options.truncation_mm,
                                                 color_type,
                                                 v.block_of_slot[s].cast<double>() * block_length);
    for (int i = 0; i < v.block_voxels; ++i) {
      open3d::geometry::TSDFVoxel& out = unit->voxels_[i];
      const bool keep = w[i] > 0.0f && w[i] >= min_weight;
      out.tsdf_ = t[i];
      out.weight_ = keep ? w[i] : 0.0f;
      if (colored) {
        const float* c = v.color.data() + 4 * (offset + i);
        out.color_ = Eigen::Vector3d(c[0], c[1], c[2]);
      }
    }
    units[s] = std::move(unit);
  });
  o3d::ScalableTSDFVolume volume(voxel, v.options.truncation_mm, color_type, v.resolution);
  for (int s = 0; s < slots; ++s) {
    if (!units[s]) continue;
    o3d::ScalableTSDFVolume::VolumeUnit& unit = volume.volume_units_[v.block_of_slot[s]];
    unit.volume_ = std::move(units[s]);
    unit.index_ = v.block_of_slot[s];
  }
  const std::shared_ptr<open3d::geometry::TriangleMesh> o3d_mesh = volume.ExtractTriangleMesh();
  volume.volume_units_.clear();
  SurfaceMesh mesh = mesh_internal::FromOpen3DMesh(*o3d_mesh);
  if (mesh.VertexCount() == 0 || mesh.TriangleCount() == 0) {
    FRINGE_THROW(InvalidArgumentError)
        << "merge: the volume holds no surface (no pair of neighbouring voxels with weight >= "
           "min_weight brackets a zero crossing)";
  }
  // Open3D's triangles face the positive side (outside, free space) already.
  ComputeVertexNormals(&mesh);
  if (!colored) mesh.colors.clear();

  TsdfReport out = v.report;
  out.observed_voxels = observed.combine(std::plus<long>());
  out.vertices = static_cast<long>(mesh.VertexCount());
  out.triangles = static_cast<long>(mesh.TriangleCount());
  out.extract_ms = MillisecondsSince(start);
  if (report) *report = std::move(out);
  return mesh;
}

SurfaceMesh MergeTsdf(std::span<const MergeView> views,
                      const TsdfOptions& options,
                      TsdfReport* report,
                      const ProgressCallback& progress) {
  const TsdfOptions resolved = ResolveTsdfOptions(views, options);
  TsdfVolume volume(resolved);
  {
    Progress integration(progress, "TSDF integration", static_cast<long>(views.size()));
    for (const MergeView& view : views) {
      volume.Integrate(view);
      integration.Advance();
    }
  }
  Progress extraction(progress, "TSDF extraction", 1);
  SurfaceMesh mesh = volume.ExtractMesh(report);
  extraction.Advance();
  return mesh;
}

}  // namespace fringe
