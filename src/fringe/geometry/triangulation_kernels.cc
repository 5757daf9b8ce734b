// The per-frame row kernels of Triangulator: every (polynomial degree, step model)
// instantiation of the vectorised fast path, chosen at run time by KernelFor.
#include "fringe/geometry/triangulation_kernels_internal.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>

namespace fringe::triangulation_internal {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();

/// c[kDegree][x]·s^kDegree + ... + c[0][x] by Horner's rule, unrolled at compile time.
template <int kDegree, int... I>
inline double HornerImpl(const float* const* c, int x, double s, std::integer_sequence<int, I...>) {
  double p = c[kDegree][x];
  ((p = p * s + static_cast<double>(c[kDegree - 1 - I][x])), ...);
  return p;
}
template <int kDegree>
inline double Horner(const float* const* c, int x, double s) {
  return HornerImpl<kDegree>(c, x, s, std::make_integer_sequence<int, kDegree>{});
}

/// Pixels per chunk of the per-frame kernels (stack buffers).
constexpr int kChunkPixels = 256;

/// Per-frame fast path over pixels [begin, end) of one row: s = (u - m)·h,
/// t = (u - c_p)/f_p + P(s) [+ Newton step], z = (T_c - t·T_z)/(t·a_z - a_c) with a = R·r,
/// xyz = z·r. Branch-free, and the outputs are restrict so that it vectorises without
/// run-time alias checks (GCC allows only 10).
template <int kDegree, StepModel kModel>
void ChunkKernel(const SolveConstants& k,
                 const RowArgs& a,
                 const float* __restrict coord,  // coordinates of [begin, end)
                 int begin,
                 int end,
                 float* __restrict out,         // xyz of [begin, end)
                 uint8_t* __restrict ok_out) {  // validity of [begin, end)
  const float* c[kDegree + 1];
  for (int i = 0; i <= kDegree; ++i) c[i] = a.coeff[i] + begin;
  const float* const ray_x = a.ray_x + begin;
  const float* const ray_y = a.ray_y + begin;
  const float* const mid = a.mid + begin;
  const float* const inv_half = a.inv_half + begin;
  const double ray_dx = a.ray_dx, ray_x0 = a.ray_x0 + begin * a.ray_dx;
  const double ray_y_linear = a.ray_y_linear;
  const int n = end - begin;
  // Two passes (the polynomial, then the rest): one loop with all streams does not vectorise
  // for high degrees.
  double poly[kChunkPixels], s_abs[kChunkPixels];
  for (int i = 0; i < n; ++i) {
    const double s = (static_cast<double>(coord[i]) - static_cast<double>(mid[i])) *
                     static_cast<double>(inv_half[i]);
    poly[i] = Horner<kDegree>(c, i, s);
    s_abs[i] = std::abs(s);
  }
  for (int i = 0; i < n; ++i) {
    const double u = coord[i];
    const double p = poly[i];
    const double rx = i * ray_dx + ray_x0 + static_cast<double>(ray_x[i]);
    const double ry = ray_y_linear + static_cast<double>(ray_y[i]);
    const double ac = k.rc[0] * rx + k.rc[1] * ry + k.rc[2];
    const double ao = k.ro[0] * rx + k.ro[1] * ry + k.ro[2];
    const double az = k.rz[0] * rx + k.rz[1] * ry + k.rz[2];
    const double z = FastDepth<kModel>(k, u, p, ac, ao, az);
    const bool ok = (s_abs[i] <= 1.0) & (z >= k.min_depth) & (z <= k.max_depth);
    const double zz = z + (ok ? 0.0 : kNaN);  // (a select of constants vectorises)
    out[3 * i + 0] = static_cast<float>(zz * rx);
    out[3 * i + 1] = static_cast<float>(zz * ry);
    out[3 * i + 2] = static_cast<float>(zz);
    ok_out[i] = ok;
  }
}

/// One row in chunks: the input mask becomes NaN coordinates first (byte and double lanes in
/// one loop keep GCC from vectorising), the validity goes through a stack buffer.
template <int kDegree, StepModel kModel>
void RowKernel(const SolveConstants& constants, const RowArgs& a) {
  constexpr int kChunk = kChunkPixels;
  const SolveConstants k = constants;  // a local copy: no aliasing with the output rows
  uint8_t ok_buffer[kChunk];
  float masked[kChunk];
  for (int begin = 0; begin < a.width; begin += kChunk) {
    const int end = std::min(a.width, begin + kChunk);
    const float* coord = a.in + begin;
    if (a.valid_in != nullptr) {
      for (int x = begin; x < end; ++x) {
        masked[x - begin] = a.in[x] + (a.valid_in[x] != 0 ? 0.0f : kNaNf);
      }
      coord = masked;
    }
    ChunkKernel<kDegree, kModel>(k, a, coord, begin, end, a.out + 3 * begin, ok_buffer);
    if (a.valid_out != nullptr) {
      std::copy(ok_buffer, ok_buffer + (end - begin), a.valid_out + begin);
    }
  }
}

template <int kDegree>
RowKernelFn PickKernel(StepModel model) {
  switch (model) {
    case StepModel::kNone:
      return &RowKernel<kDegree, StepModel::kNone>;
    case StepModel::kBrown:
      return &RowKernel<kDegree, StepModel::kBrown>;
    default:
      return &RowKernel<kDegree, StepModel::kFull>;
  }
}

}  // namespace

RowKernelFn KernelFor(int degree, StepModel model) {
  switch (degree) {
    case 3:
      return PickKernel<3>(model);
    case 4:
      return PickKernel<4>(model);
    case 5:
      return PickKernel<5>(model);
    case 6:
      return PickKernel<6>(model);
    case 7:
      return PickKernel<7>(model);
    case 8:
      return PickKernel<8>(model);
    case 9:
      return PickKernel<9>(model);
    case 10:
      return PickKernel<10>(model);
    case 11:
      return PickKernel<11>(model);
    case 12:
      return PickKernel<12>(model);
    case 13:
      return PickKernel<13>(model);
    case 14:
      return PickKernel<14>(model);
    default:
      return PickKernel<15>(model);
  }
}

}  // namespace fringe::triangulation_internal
