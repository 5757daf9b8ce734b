// Sub-surface scattering of the projected light (Primitive::subsurface_fraction f and
// subsurface_sigma_mm σ), the kernel of the shading's scattering path (simulator_shade.cc).
// For every pixel p that sees a scattering object:
//
//   I(p) = I_opaque(p) − f·D(p) + f·S(p),
//   S(p) = Σ_q G(|X_q − X_p|)·A_q·D_q / Σ_q G(|X_q − X_p|)·A_q,      G(r) = exp(−r²/(2σ²)),
//
// the sums over the pixels q that see the same object within 4σ of X_p (3D distance). D is the
// diffuse projector light a pixel receives (0 where it is shadowed: it still receives scattered
// light), X its centre ray's surface point, A its area on the surface (simulator_trace.cc). So
// the surface Gaussian is integrated on the camera's own sampling of the surface: the 3D
// distances carry foreshortening, curvature and depth steps, and the normalisation keeps the
// light on what the camera sees of the object (no light from or to other objects, none lost at
// the object's silhouette). Truncation at 4σ changes the transfer function by < 3.3e-4.
//
// Every pixel within reach is summed: the cost per pixel and batch is ≈ π(4σ/ℓ)² taps, ℓ the
// pixel's footprint across the ray (a 16-channel multiply-add and one exp each). A sparser
// lattice over a prefiltered image was tried and dropped: an image-space prefilter is only the
// surface Gaussian's share where the pixel grid's metric is constant over the kernel, and it
// was off by up to 15 % at the foot of the tooth's walls and 1.4 % on its cusps.
#include "fringe/core/parallel.h"
#include "fringe/sim/simulator_internal.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

namespace fringe::sim_internal {
namespace {

constexpr double kTruncationSigmas = 4.0;
// The weight loop runs whole vectors of this many lanes (reading past a row's last column).
constexpr int kLanes = 16;

// e^x for x <= 0 (clamped at −87), relative error < 3e-6. Written without a float → int
// conversion so that the weight loop vectorizes under IEEE trapping semantics.
inline float ExpNonPositive(float x) {
  x = x < -87.0f ? -87.0f : x;
  const float t = x * 1.44269504088896341f;  // x / ln 2
  constexpr float kRound = 12582912.0f;      // 1.5·2^23: adding it rounds to an integer
  const float shifted = t + kRound;
  const float n = shifted - kRound;
  const float l = (t - n) * 0.69314718055994531f;  // in [−ln2/2, ln2/2]
  float p = 1.0f / 720.0f;
  p = p * l + 1.0f / 120.0f;
  p = p * l + 1.0f / 24.0f;
  p = p * l + 1.0f / 6.0f;
  p = p * l + 0.5f;
  p = p * l + 1.0f;
  p = p * l + 1.0f;
  const int32_t ni = std::bit_cast<int32_t>(shifted) - std::bit_cast<int32_t>(kRound);
  return p * std::bit_cast<float>((ni + 127) << 23);
}

// The surface points and objects of the pixels, one padded row after the other (kLanes
// entries of padding per row and at the end, seeing no object), for the weight loop.
struct Points {
  int row = 0;  // entries per row
  std::vector<float> x, y, z;
  std::vector<int32_t> object;

  explicit Points(const TracedSubsurface& ss) {
    const int width = ss.object.cols, height = ss.object.rows;
    row = width + kLanes;
    const size_t entries = static_cast<size_t>(row) * height + kLanes;
    x.assign(entries, 0.0f);
    y.assign(entries, 0.0f);
    z.assign(entries, 0.0f);
    object.assign(entries, -1);
    ParallelForRows(height, [&](int r0, int r1) {
      for (int v = r0; v < r1; ++v) {
        const size_t first = static_cast<size_t>(v) * row;
        std::copy_n(ss.x.ptr<float>(v), width, x.data() + first);
        std::copy_n(ss.y.ptr<float>(v), width, y.data() + first);
        std::copy_n(ss.z.ptr<float>(v), width, z.data() + first);
        std::copy_n(ss.object.ptr<int32_t>(v), width, object.data() + first);
      }
    });
  }
};

// The kernel weights of n consecutive pixels of one row (from `first`): G of the 3D distance
// to p where the pixel sees `object` within the radius, else 0. Whole vectors: w receives up
// to kLanes − 1 more entries (unused).
void RowWeights(const Points& points,
                size_t first,
                int n,
                float px,
                float py,
                float pz,
                int32_t object,
                float inv_two_sigma2,
                float radius2,
                float* __restrict w) {
  const float* __restrict xs = points.x.data() + first;
  const float* __restrict ys = points.y.data() + first;
  const float* __restrict zs = points.z.data() + first;
  const int32_t* __restrict objects = points.object.data() + first;
  const int padded = (n + kLanes - 1) / kLanes * kLanes;
  for (int i = 0; i < padded; ++i) {
    const float dx = xs[i] - px, dy = ys[i] - py, dz = zs[i] - pz;
    const float d2 = dx * dx + dy * dy + dz * dz;
    const float g = ExpNonPositive(-d2 * inv_two_sigma2);
    w[i] = (objects[i] == object && d2 < radius2) ? g : 0.0f;
  }
}

// The radius, pixels, of the image disc that holds every surface point within `radius` mm of
// the point X of pixel (x, y): such a point is at least |X| − radius from the camera, where
// neighbouring rays are `pitch_rad` apart (the tangent plane would not do: the surface may turn
// within the kernel, e.g. from a steep wall seen at grazing incidence onto a flat floor). One
// pixel of rounding.
double ReachPx(const TracedSubsurface& ss, int x, int y, double radius) {
  const double px = ss.x(y, x), py = ss.y(y, x), pz = ss.z(y, x);
  const double distance = std::sqrt(px * px + py * py + pz * pz);
  const double near = std::max(distance - radius, 1e-3 * distance);
  return std::min(radius / (near * ss.pitch_rad(y, x)) + 1.0,
                  static_cast<double>(ss.object.cols + ss.object.rows));
}

// All channels of a pixel in one vector register (GCC/Clang vector extension).
typedef float Channels __attribute__((vector_size(sizeof(float) * kSubsurfaceChannels)));

void ScatterRows(const TracedSubsurface& ss,
                 const Points& points,
                 const float* mass,
                 std::span<cv::Mat_<double>> linear,
                 int row_begin,
                 int row_end) {
  constexpr int C = kSubsurfaceChannels;
  const int width = ss.object.cols, height = ss.object.rows;
  const int count = static_cast<int>(linear.size());
  std::vector<float> w(width + 2 * kLanes);  // per-range scratch
  for (int y = row_begin; y < row_end; ++y) {
    for (int x = 0; x < width; ++x) {
      const int32_t object = ss.object(y, x);
      if (object < 0) continue;
      const double sigma = ss.sigma_mm[object];
      const double radius = kTruncationSigmas * sigma;
      const float inv_two_sigma2 = static_cast<float>(0.5 / (sigma * sigma));
      const float radius2 = static_cast<float>(radius * radius);
      const float px = ss.x(y, x), py = ss.y(y, x), pz = ss.z(y, x);
      const double reach = ReachPx(ss, x, y, radius);
      const int jmax = static_cast<int>(reach);
      Channels acc[4] = {};
      for (int j = -jmax; j <= jmax; ++j) {
        const int yy = y + j;
        if (yy < 0 || yy >= height) continue;
        const int half = static_cast<int>(std::sqrt(std::max(reach * reach - j * j, 0.0)));
        const int x0 = std::max(x - half, 0), x1 = std::min(x + half, width - 1);
        const int n = x1 - x0 + 1;
        if (n <= 0) continue;
        RowWeights(points,
                   static_cast<size_t>(yy) * points.row + x0,
                   n,
                   px,
                   py,
                   pz,
                   object,
                   inv_two_sigma2,
                   radius2,
                   w.data());
        // Four independent sums: one would wait on each multiply-add's latency.
        const float* m = mass + (static_cast<size_t>(yy) * width + x0) * C;
        int i = 0;
        for (; i + 4 <= n; i += 4, m += 4 * C) {
          Channels v0, v1, v2, v3;
          std::memcpy(&v0, m, sizeof(v0));
          std::memcpy(&v1, m + C, sizeof(v1));
          std::memcpy(&v2, m + 2 * C, sizeof(v2));
          std::memcpy(&v3, m + 3 * C, sizeof(v3));
          acc[0] += w[i] * v0;
          acc[1] += w[i + 1] * v1;
          acc[2] += w[i + 2] * v2;
          acc[3] += w[i + 3] * v3;
        }
        for (; i < n; ++i, m += C) {
          Channels v;
          std::memcpy(&v, m, sizeof(v));
          acc[0] += w[i] * v;
        }
      }
      const Channels sum = (acc[0] + acc[1]) + (acc[2] + acc[3]);
      const float norm = sum[C - 1];  // >= the pixel's own area (weight 1)
      if (!(norm > 0.0f)) continue;
      const float scale = ss.fraction[object] / norm;
      for (int c = 0; c < count; ++c) linear[c](y, x) += scale * sum[c];
    }
  }
}

}  // namespace

void ScatterSubsurface(const TracedSubsurface& subsurface,
                       const float* mass,
                       std::span<cv::Mat_<double>> linear) {
  const Points points(subsurface);
  ParallelForRows(
      subsurface.object.rows,
      [&](int r0, int r1) { ScatterRows(subsurface, points, mass, linear, r0, r1); },
      /*min_rows=*/2);
}

}  // namespace fringe::sim_internal
