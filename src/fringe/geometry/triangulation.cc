#include "fringe/geometry/triangulation.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/geometry/distortion.h"

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

namespace fringe {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();
/// Samples along each pixel's epipolar curve that locate the usable part of it.
constexpr int kDomainSamples = 16;
/// Run-time Newton solutions stop at this |u_d(t) - u| (projector px).
constexpr double kNewtonTolerancePx = 1e-9;
constexpr int kNewtonMaxIterations = 60;
/// How far (projector px) an epipolar curve may bow beyond the chord between two domain
/// samples (1/15 of its length apart): bounds the search for corners clipped between samples.
constexpr double kCornerSlackPx = 2.0;
/// Slack of the projector image bounds when locating a pixel's domain (projector px).
constexpr double kBoundSlackPx = 1e-6;
/// Points closer than this to the projector's plane z = 0 (mm) are treated as behind it.
constexpr double kMinProjectorDepthMm = 1e-6;
/// Number of leading planes of the table before the coefficients.
constexpr int kRayX = 0, kRayY = 1, kMid = 2, kInvHalf = 3, kCoeff0 = 4;

bool Fail(std::string* why, const std::string& message) {
  if (why != nullptr) *why = message;
  return false;
}

template <typename T>
std::string Str(const T& value) {
  std::ostringstream s;
  s << value;
  return s.str();
}

/// The projector's distorted coordinate along one camera pixel's epipolar line, as a function
/// of t, the projector's undistorted normalized coordinate along the encoded axis (x for
/// columns, y for rows); the other normalized coordinate is alpha + beta·t.
class EpipolarCurve {
 public:
  struct Sample {
    double f;      ///< encoded distorted pixel coordinate (u_d for columns, v_d for rows).
    double g;      ///< the other distorted pixel coordinate.
    double df_dt;  ///< d f / d t, projector px per normalized unit.
    double dg_dt;
    double det;  ///< det of the distortion Jacobian (> 0 on the unfolded branch).
  };

  EpipolarCurve(const internal::Distortion& distortion,
                const PinholeModel& projector,
                bool column,
                double alpha,
                double beta)
      : distortion_(distortion),
        fx_(projector.K(0, 0)),
        fy_(projector.K(1, 1)),
        skew_(projector.K(0, 1)),
        cx_(projector.K(0, 2)),
        cy_(projector.K(1, 2)),
        column_(column),
        alpha_(alpha),
        beta_(beta) {}

  Sample Eval(double t) const {
    const double w = alpha_ + beta_ * t;
    Eigen::Matrix2d j;
    const Eigen::Vector2d d = column_ ? distortion_.Apply(t, w, &j) : distortion_.Apply(w, t, &j);
    const double u = fx_ * d(0) + skew_ * d(1) + cx_;
    const double v = fy_ * d(1) + cy_;
    // d(xd, yd)/dt along the line.
    const double dxd = column_ ? j(0, 0) + beta_ * j(0, 1) : beta_ * j(0, 0) + j(0, 1);
    const double dyd = column_ ? j(1, 0) + beta_ * j(1, 1) : beta_ * j(1, 0) + j(1, 1);
    const double du = fx_ * dxd + skew_ * dyd;
    const double dv = fy_ * dyd;
    const double det = j.determinant();
    return column_ ? Sample{u, v, du, dv, det} : Sample{v, u, dv, du, det};
  }

  double F(double t) const {
    const double w = alpha_ + beta_ * t;
    const Eigen::Vector2d d = column_ ? distortion_.Apply(t, w) : distortion_.Apply(w, t);
    return column_ ? fx_ * d(0) + skew_ * d(1) + cx_ : fy_ * d(1) + cy_;
  }

 private:
  const internal::Distortion& distortion_;
  double fx_, fy_, skew_, cx_, cy_;
  bool column_;
  double alpha_, beta_;
};

/// Solves h(t) = 0 for h = (f or g)(t) - target on [a, b] where h(a), h(b) have opposite
/// signs: Newton steps that stay inside the bracket, bisection otherwise.
template <typename H>
double SolveBracketed(const H& h, double a, double b, double tolerance) {
  double ha = h(a).first;
  double t = 0.5 * (a + b);
  for (int iteration = 0; iteration < kNewtonMaxIterations; ++iteration) {
    const auto [value, slope] = h(t);
    if (std::abs(value) <= tolerance) return t;
    if ((value < 0) == (ha < 0)) {
      a = t;
      ha = value;
    } else {
      b = t;
    }
    double next = t - value / slope;
    if (!(next > std::min(a, b) && next < std::max(a, b))) next = 0.5 * (a + b);
    if (next == t || a == b) return t;
    t = next;
  }
  return t;
}

enum class StepModel { kNone, kBrown, kFull };

/// Constants of the per-pixel solve, shared by the precomputation checks and the per-frame
/// kernels so both compute exactly the same thing. Coordinates are ordered (c, o, z): c the
/// encoded axis (x for columns, y for rows), o the other one.
struct SolveConstants {
  bool column;
  double c_p, inv_f_p;          // t_linear = (u - c_p)·inv_f_p
  double fx, fy, skew, cx, cy;  // projector intrinsics
  double k1, k2, k3, p1, p2;    // projector distortion when it is Brown (<= 5 terms)
  const internal::Distortion* distortion;
  double rc[3], ro[3], rz[3];  // rows c, o, z of R
  double tc, to, tz;           // T in (c, o, z)
  double min_depth, max_depth;
  double is_col, is_row;  // 1/0 for columns, 0/1 for rows
  double gx, gy, g0;      // encoded pixel coordinate = gx·xd + gy·yd + g0

  SolveConstants(const Calibration& calibration,
                 bool is_column,
                 const internal::Distortion& dist,
                 const TriangulatorOptions& options)
      : column(is_column), distortion(&dist) {
    const PinholeModel& proj = calibration.projector;
    fx = proj.K(0, 0), fy = proj.K(1, 1), skew = proj.K(0, 1), cx = proj.K(0, 2), cy = proj.K(1, 2);
    c_p = column ? cx : cy;
    inv_f_p = 1.0 / (column ? fx : fy);
    const auto term = [&](size_t i) { return i < proj.dist.size() ? proj.dist[i] : 0.0; };
    k1 = term(0), k2 = term(1), p1 = term(2), p2 = term(3), k3 = term(4);
    const int ci = column ? 0 : 1, oi = 1 - ci;
    for (int j = 0; j < 3; ++j) {
      rc[j] = calibration.R(ci, j);
      ro[j] = calibration.R(oi, j);
      rz[j] = calibration.R(2, j);
    }
    tc = calibration.T(ci), to = calibration.T(oi), tz = calibration.T(2);
    min_depth = options.min_depth_mm;
    max_depth = options.max_depth_mm;
    is_col = column ? 1.0 : 0.0;
    is_row = 1.0 - is_col;
    gx = column ? fx : 0.0;
    gy = column ? skew : fy;
    g0 = column ? cx : cy;
  }
};

/// The distortion model class of a projector: Brown (k1 k2 p1 p2 k3) gets a dedicated
/// branch-free step, anything richer the general one.
StepModel ModelOf(const PinholeModel& projector) {
  for (size_t i = 5; i < projector.dist.size(); ++i) {
    if (projector.dist[i] != 0.0) return StepModel::kFull;
  }
  return StepModel::kBrown;
}

/// The epipolar line of the camera ray with a = R·r in the projector's normalized plane,
/// o = alpha + beta·c: the line T × a through the epipole T and the vanishing point a.
inline void EpipolarLine(
    const SolveConstants& k, double ac, double ao, double az, double* alpha, double* beta) {
  const double lc = k.to * az - k.tz * ao;
  const double lo = k.tz * ac - k.tc * az;
  const double l2 = k.tc * ao - k.to * ac;
  const double inv = -1.0 / lo;
  *alpha = l2 * inv;
  *beta = lc * inv;
}

/// The residual e = f(t) - u and slope f'(t) of the full projector model along the line at
/// t (one Newton step is t - e/f'). Written without selects on `column` (blends with the 0/1
/// constants of SolveConstants) so that the row kernels vectorise.
template <StepModel kModel>
inline void Residual(const SolveConstants& k,
                     double t,
                     double u,
                     double alpha,
                     double beta,
                     double* e,
                     double* slope) {
  // (x, y) = column ? (t, alpha + beta·t) : (alpha + beta·t, t); (xp, yp) = d(x, y)/dt.
  const double xp = k.is_col + k.is_row * beta, yp = k.is_col * beta + k.is_row;
  const double x = k.is_row * alpha + xp * t, y = k.is_col * alpha + yp * t;
  double xd, yd, dxd, dyd;
  if constexpr (kModel == StepModel::kBrown) {
    const double r2 = x * x + y * y;
    const double g = 1.0 + r2 * (k.k1 + r2 * (k.k2 + r2 * k.k3));
    const double gp = k.k1 + r2 * (2.0 * k.k2 + 3.0 * k.k3 * r2);
    const double dr2 = 2.0 * (x * xp + y * yp);
    const double xy = x * y, dxy = xp * y + x * yp;
    xd = x * g + 2.0 * k.p1 * xy + k.p2 * (r2 + 2.0 * x * x);
    yd = y * g + k.p1 * (r2 + 2.0 * y * y) + 2.0 * k.p2 * xy;
    dxd = xp * g + x * gp * dr2 + 2.0 * k.p1 * dxy + k.p2 * (dr2 + 4.0 * x * xp);
    dyd = yp * g + y * gp * dr2 + k.p1 * (dr2 + 4.0 * y * yp) + 2.0 * k.p2 * dxy;
  } else {
    Eigen::Matrix2d j;
    const Eigen::Vector2d d = k.distortion->Apply(x, y, &j);
    xd = d(0), yd = d(1);
    dxd = j(0, 0) * xp + j(0, 1) * yp;
    dyd = j(1, 0) * xp + j(1, 1) * yp;
  }
  // f = gx·xd + gy·yd + g0: the column fx·xd + skew·yd + cx or the row fy·yd + cy.
  *e = k.gx * xd + k.gy * yd + k.g0 - u;
  *slope = k.gx * dxd + k.gy * dyd;
}

/// Depth z of the fast path from the polynomial value `poly` at u and a = R·r: the guess
/// t0 = (u - c_p)/f_p + poly, optionally refined by one Newton step t = t0 - e/f', and
/// z = (T_c - t·T_z) / (t·a_z - a_c), the step folded into that one division.
template <StepModel kModel>
inline double FastDepth(
    const SolveConstants& k, double u, double poly, double ac, double ao, double az) {
  const double t0 = (u - k.c_p) * k.inv_f_p + poly;
  const double num = k.tc - t0 * k.tz, den = t0 * az - ac;
  if constexpr (kModel == StepModel::kNone) {
    return num / den;
  } else {
    double alpha, beta, e, slope;
    EpipolarLine(k, ac, ao, az, &alpha, &beta);
    Residual<kModel>(k, t0, u, alpha, beta, &e, &slope);
    return (num * slope + e * k.tz) / (den * slope - e * az);
  }
}

/// FastDepth with the model chosen at run time (precomputation checks).
double FastDepthDispatch(StepModel model,
                         const SolveConstants& k,
                         double u,
                         double poly,
                         double ac,
                         double ao,
                         double az) {
  switch (model) {
    case StepModel::kNone:
      return FastDepth<StepModel::kNone>(k, u, poly, ac, ao, az);
    case StepModel::kBrown:
      return FastDepth<StepModel::kBrown>(k, u, poly, ac, ao, az);
    default:
      return FastDepth<StepModel::kFull>(k, u, poly, ac, ao, az);
  }
}

/// Pointers and constants of one row of the per-frame kernel.
struct RowArgs {
  const float* in;
  const uint8_t* valid_in;  // null: all valid
  const float* ray_x;
  const float* ray_y;
  const float* mid;
  const float* inv_half;
  const float* coeff[16];
  float* out;          // 3 floats per pixel
  uint8_t* valid_out;  // may be null
  int width;
  double ray_x0, ray_dx, ray_y_linear;  // ray = (x·ray_dx + ray_x0, ray_y_linear) + table
};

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

using RowKernelFn = void (*)(const SolveConstants&, const RowArgs&);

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

/// The projector image, in the encoded coordinate f and the other one g (projector px).
struct ImageBounds {
  double f_lo, f_hi, g_lo, g_hi;
};

/// The usable part [d_a, d_b] of an epipolar curve over t in [t_a, t_b]: the longest run
/// inside the projector image where f increases and the distortion is unfolded. Sampled at
/// kDomainSamples points; the ends are solved exactly where the curve leaves the image
/// (bisected where it folds), and a curve that only clips a corner between two samples is
/// found by maximising its distance inside there. False when there is no such part.
bool FindDomain(const EpipolarCurve& curve,
                const ImageBounds& b,
                double t_a,
                double t_b,
                double* d_a,
                double* d_b) {
  using Sample = EpipolarCurve::Sample;
  // (The bounds allow kBoundSlackPx so that a bound solved to 1e-10 px counts as in.)
  auto good = [&](const Sample& s) {
    return s.f >= b.f_lo - kBoundSlackPx && s.f <= b.f_hi + kBoundSlackPx &&
           s.g >= b.g_lo - kBoundSlackPx && s.g <= b.g_hi + kBoundSlackPx && s.df_dt > 0 &&
           s.det > 0;
  };
  // Distance (projector px) inside the image; negative outside.
  auto inside = [&](const Sample& s) {
    return std::min(std::min(s.f - b.f_lo, b.f_hi - s.f), std::min(s.g - b.g_lo, b.g_hi - s.g));
  };
  std::array<Sample, kDomainSamples> samples;
  std::array<double, kDomainSamples> sample_t;
  for (int i = 0; i < kDomainSamples; ++i) {
    sample_t[i] = t_a + (t_b - t_a) * i / (kDomainSamples - 1);
    samples[i] = curve.Eval(sample_t[i]);
  }
  int best_begin = 0, best_len = 0;
  for (int i = 0; i < kDomainSamples;) {
    if (!good(samples[i])) {
      ++i;
      continue;
    }
    int j = i;
    while (j < kDomainSamples && good(samples[j])) ++j;
    if (j - i > best_len) {
      best_len = j - i;
      best_begin = i;
    }
    i = j;
  }

  double seed_t = 0;  // a good point between samples when none of them is good
  int seed_lo = -1;   // ... between samples seed_lo and seed_lo + 1
  if (best_len == 0) {
    // The curve may still clip a corner of the image between two samples. The four margins
    // are nearly linear between samples: a clip is possible only where their positive parts
    // (with kCornerSlackPx for the curvature) overlap. There, maximise the distance inside
    // (golden section: unimodal over one interval).
    for (int i = 0; i + 1 < kDomainSamples && seed_lo < 0; ++i) {
      const Sample &s0 = samples[i], &s1 = samples[i + 1];
      const double m0[4] = {s0.f - b.f_lo, b.f_hi - s0.f, s0.g - b.g_lo, b.g_hi - s0.g};
      const double m1[4] = {s1.f - b.f_lo, b.f_hi - s1.f, s1.g - b.g_lo, b.g_hi - s1.g};
      double lam_lo = 0.0, lam_hi = 1.0;  // where every margin may be positive
      for (int m = 0; m < 4; ++m) {
        const double a0 = m0[m] + kCornerSlackPx, a1 = m1[m] + kCornerSlackPx;
        if (a0 < 0 && a1 < 0) {
          lam_hi = -1.0;
        } else if (a0 < 0) {
          lam_lo = std::max(lam_lo, a0 / (a0 - a1));
        } else if (a1 < 0) {
          lam_hi = std::min(lam_hi, a0 / (a0 - a1));
        }
      }
      if (!(lam_lo <= lam_hi) || !(s0.det > 0 && s1.det > 0)) continue;
      double lo_t = sample_t[i], hi_t = sample_t[i + 1];
      constexpr double kGolden = 0.6180339887498949;
      for (int iteration = 0; iteration < 40; ++iteration) {
        const double t1 = hi_t - kGolden * (hi_t - lo_t), t2 = lo_t + kGolden * (hi_t - lo_t);
        if (inside(curve.Eval(t1)) < inside(curve.Eval(t2))) {
          lo_t = t1;
        } else {
          hi_t = t2;
        }
      }
      seed_t = 0.5 * (lo_t + hi_t);
      if (good(curve.Eval(seed_t))) seed_lo = i;
    }
    if (seed_lo < 0) return false;
  }

  // The end between the good point tg and the bad sample bad_i.
  auto refine = [&](double tg, int bad_i) {
    const double tb = sample_t[bad_i];
    const Sample& sb = samples[bad_i];
    const bool f_out = sb.f < b.f_lo || sb.f > b.f_hi;
    const bool g_out = sb.g < b.g_lo || sb.g > b.g_hi;
    if (sb.df_dt > 0 && sb.det > 0 && (f_out || g_out)) {
      // Image bounds are crossed: solve for each exactly (Newton in the bracket) and keep the
      // first crossing from the good side.
      double best = tb;
      bool found = false;
      for (const bool use_f : {true, false}) {
        if (use_f ? !f_out : !g_out) continue;
        const double value = use_f ? sb.f : sb.g;
        const double bound =
            use_f ? (value < b.f_lo ? b.f_lo : b.f_hi) : (value < b.g_lo ? b.g_lo : b.g_hi);
        auto h = [&](double t) {
          const Sample sm = curve.Eval(t);
          return use_f ? std::make_pair(sm.f - bound, sm.df_dt)
                       : std::make_pair(sm.g - bound, sm.dg_dt);
        };
        const double t = SolveBracketed(h, tg, tb, 1e-10);
        if (std::abs(t - tg) <= std::abs(best - tg) && good(curve.Eval(t))) {
          best = t;
          found = true;
        }
      }
      if (found) return best;
    }
    // Otherwise (a fold, or the exit did not solve) bisect on the predicate, keeping the good
    // side.
    double lo_t = tg, hi_t = tb;
    for (int i = 0; i < 50; ++i) {
      const double mid = 0.5 * (lo_t + hi_t);
      if (good(curve.Eval(mid))) {
        lo_t = mid;
      } else {
        hi_t = mid;
      }
    }
    return lo_t;
  };
  if (seed_lo >= 0) {
    *d_a = refine(seed_t, seed_lo);  // bad samples on both sides of the seed
    *d_b = refine(seed_t, seed_lo + 1);
  } else {
    *d_a = sample_t[best_begin];
    *d_b = sample_t[best_begin + best_len - 1];
    if (best_begin > 0) *d_a = refine(*d_a, best_begin - 1);
    if (best_begin + best_len < kDomainSamples) *d_b = refine(*d_b, best_begin + best_len);
  }
  return *d_a < *d_b;
}

}  // namespace

bool TriangulatorOptions::IsValid(std::string* why) const {
  if (!(std::isfinite(min_depth_mm) && min_depth_mm > 0.0)) {
    return Fail(why, "min_depth_mm must be finite and > 0 (got " + Str(min_depth_mm) + ")");
  }
  if (!(std::isfinite(max_depth_mm) && max_depth_mm > min_depth_mm)) {
    return Fail(why,
                "max_depth_mm must be finite and > min_depth_mm (got " + Str(max_depth_mm) +
                    " vs " + Str(min_depth_mm) + ")");
  }
  if (polynomial_degree < 3 || polynomial_degree > 15) {
    return Fail(why, "polynomial_degree must be in [3, 15] (got " + Str(polynomial_degree) + ")");
  }
  if (!(std::isfinite(tolerance_px) && tolerance_px > 0.0)) {
    return Fail(why, "tolerance_px must be finite and > 0 (got " + Str(tolerance_px) + ")");
  }
  return true;
}

Triangulator::Triangulator(const Calibration& calibration,
                           ProjectorCoordinate coordinate,
                           const TriangulatorOptions& options)
    : calibration_(calibration), coordinate_(coordinate), options_(options) {
  std::string why;
  FRINGE_CHECK(calibration_.IsValid(&why)) << "calibration: " << why;
  FRINGE_CHECK(options_.IsValid(&why)) << "TriangulatorOptions: " << why;
  width_ = calibration_.camera.width;
  height_ = calibration_.camera.height;
  planes_ = kCoeff0 + options_.polynomial_degree + 1;
  Precompute();
}

void Triangulator::Precompute() {
  const PinholeModel& cam = calibration_.camera;
  const PinholeModel& proj = calibration_.projector;
  const bool column = coordinate_ == ProjectorCoordinate::kColumn;
  const int ci = column ? 0 : 1;  // index of the encoded coordinate
  const int oi = 1 - ci;
  const internal::Distortion cam_dist(cam.dist);
  const internal::Distortion proj_dist(proj.dist);
  const SolveConstants k(calibration_, column, proj_dist, options_);
  const StepModel step_model = options_.newton_step ? ModelOf(proj) : StepModel::kNone;
  const Eigen::Vector3d& T = calibration_.T;
  const int degree = options_.polynomial_degree;
  const double c_p = k.c_p, inv_f_p = k.inv_f_p;
  const double f_size = column ? proj.width : proj.height;  // encoded axis extent, px
  const double g_size = column ? proj.height : proj.width;
  const ImageBounds bounds{-0.5, f_size - 0.5, -0.5, g_size - 0.5};

  // The unfolded region of the projector distortion: the bounding box of the undistorted
  // image border (walking in from the border where the inverse does not exist), with a margin.
  Eigen::Vector2d box_lo(std::numeric_limits<double>::infinity(),
                         std::numeric_limits<double>::infinity());
  Eigen::Vector2d box_hi = -box_lo;
  {
    const double pyd = (proj.height * 0.5 - proj.K(1, 2)) / proj.K(1, 1);
    const double pxd = (proj.width * 0.5 - proj.K(0, 2) - proj.K(0, 1) * pyd) / proj.K(0, 0);
    const Eigen::Vector2d centre_d(pxd, pyd);
    auto normalized = [&](double u, double v) {
      const double yd = (v - proj.K(1, 2)) / proj.K(1, 1);
      return Eigen::Vector2d((u - proj.K(0, 2) - proj.K(0, 1) * yd) / proj.K(0, 0), yd);
    };
    auto add = [&](const Eigen::Vector2d& d) {
      Eigen::Vector2d p = proj_dist.Invert(d);
      if (!p.allFinite()) {
        // Bisect along the segment from the centre for the last invertible point.
        double lo = 0.0, hi = 1.0;
        for (int i = 0; i < 40; ++i) {
          const double mid = 0.5 * (lo + hi);
          if (proj_dist.Invert(centre_d + mid * (d - centre_d)).allFinite())
            lo = mid;
          else
            hi = mid;
        }
        p = proj_dist.Invert(centre_d + lo * (d - centre_d));
        if (!p.allFinite()) return;
      }
      box_lo = box_lo.cwiseMin(p);
      box_hi = box_hi.cwiseMax(p);
    };
    const int steps = 256;
    for (int i = 0; i <= steps; ++i) {
      const double a = static_cast<double>(i) / steps;
      const double u = -0.5 + a * proj.width, v = -0.5 + a * proj.height;
      add(normalized(u, -0.5));
      add(normalized(u, proj.height - 0.5));
      add(normalized(-0.5, v));
      add(normalized(proj.width - 0.5, v));
    }
    const Eigen::Vector2d margin = 0.02 * (box_hi - box_lo);
    box_lo -= margin;
    box_hi += margin;
  }

  const size_t plane_size = static_cast<size_t>(width_) * height_;
  table_.assign(plane_size * planes_, kNaNf);
  std::vector<std::vector<NewtonPixel>> newton_by_row(height_);
  std::vector<long> fast_by_row(height_, 0), unusable_by_row(height_, 0);
  // Largest checked error of the fast path per row, with and without the Newton step: a row
  // whose fast pixels all meet the tolerance without the step skips it at run time.
  std::vector<double> max_error_by_row(height_, 0.0), max_plain_error_by_row(height_, 0.0);

  const double cfx = cam.K(0, 0), cfy = cam.K(1, 1), cs = cam.K(0, 1);
  const double ccx = cam.K(0, 2), ccy = cam.K(1, 2);
  const double zmin = options_.min_depth_mm, zmax = options_.max_depth_mm;

  std::vector<double> lobatto(degree + 1);  // Chebyshev–Lobatto nodes on [-1, 1]
  for (int j = 0; j <= degree; ++j) lobatto[j] = std::cos(M_PI * j / degree);

  auto precompute_rows = [&](int row_begin, int row_end) {
    std::vector<double> nodes_t(degree + 1), nodes_s(degree + 1), dd(degree + 1);
    std::vector<double> mono(degree + 1);
    for (int y = row_begin; y < row_end; ++y) {
      const double ray_y_linear = (y - ccy) / cfy;
      const double ray_x0 = (-ccx - cs * ray_y_linear) / cfx;
      for (int x = 0; x < width_; ++x) {
        const size_t index = static_cast<size_t>(y) * width_ + x;
        auto plane = [&](int k) -> float& { return table_[k * plane_size + index]; };
        auto unusable = [&]() {
          plane(kMid) = kNaNf;
          ++unusable_by_row[y];
        };
        // 1. Camera ray, stored as a float correction to the linear pixel model.
        const double lx = x * (1.0 / cfx) + ray_x0;
        const Eigen::Vector2d ray = cam_dist.Invert({lx, ray_y_linear});
        if (!ray.allFinite()) {
          unusable();
          continue;
        }
        const float ex = static_cast<float>(ray(0) - lx);
        const float ey = static_cast<float>(ray(1) - ray_y_linear);
        plane(kRayX) = ex;
        plane(kRayY) = ey;
        const double rx = x * (1.0 / cfx) + ray_x0 + ex;
        const double ry = ray_y_linear + ey;
        const double ac = k.rc[0] * rx + k.rc[1] * ry + k.rc[2];
        const double ao = k.ro[0] * rx + k.ro[1] * ry + k.ro[2];
        const double az = k.rz[0] * rx + k.rz[1] * ry + k.rz[2];

        // 2. Depth interval in front of the projector, and t over it.
        double z_lo = zmin, z_hi = zmax;
        if (az > 0) {
          z_lo = std::max(z_lo, (kMinProjectorDepthMm - T(2)) / az);
        } else if (az < 0) {
          z_hi = std::min(z_hi, (kMinProjectorDepthMm - T(2)) / az);
        } else if (T(2) < kMinProjectorDepthMm) {
          z_hi = -1;
        }
        if (!(z_lo < z_hi)) {
          unusable();
          continue;
        }
        auto t_of_z = [&](double z) { return (z * ac + k.tc) / (z * az + k.tz); };
        double t_a = t_of_z(z_lo), t_b = t_of_z(z_hi);
        if (t_a > t_b) std::swap(t_a, t_b);
        // Epipolar line in the projector's normalized plane: o = alpha + beta·t.
        const Eigen::Vector3d a(ac, ao, az);
        const Eigen::Vector3d tco(k.tc, k.to, k.tz);
        const double line_o = k.tz * ac - k.tc * az;
        if (!(std::abs(line_o) > 1e-12 * tco.norm() * a.norm())) {  // t constant on the line
          unusable();
          continue;
        }
        double alpha, beta;
        EpipolarLine(k, ac, ao, az, &alpha, &beta);
        // 3. Clip to the unfolded box.
        t_a = std::max(t_a, box_lo(ci));
        t_b = std::min(t_b, box_hi(ci));
        if (beta != 0.0) {
          double w0 = (box_lo(oi) - alpha) / beta, w1 = (box_hi(oi) - alpha) / beta;
          if (w0 > w1) std::swap(w0, w1);
          t_a = std::max(t_a, w0);
          t_b = std::min(t_b, w1);
        } else if (alpha < box_lo(oi) || alpha > box_hi(oi)) {
          t_b = t_a - 1;
        }
        if (!(t_a < t_b)) {
          unusable();
          continue;
        }
        // 4. The usable run: inside the image, f increasing, unfolded.
        const EpipolarCurve curve(proj_dist, proj, column, alpha, beta);
        double d_a, d_b;
        if (!FindDomain(curve, bounds, t_a, t_b, &d_a, &d_b)) {
          unusable();
          continue;
        }

        // 5. Domain in u and its float mapping s = (u - m)·h.
        const double u_a = curve.F(d_a), u_b = curve.F(d_b);
        const float m = static_cast<float>(0.5 * (u_a + u_b));
        const double half = 0.5 * (u_b - u_a);
        float h = static_cast<float>(1.0 / half);
        if (1.0 / h > half) h = std::nextafter(h, std::numeric_limits<float>::infinity());
        plane(kMid) = m;
        plane(kInvHalf) = h;

        // 6. Interpolate delta(s) = t - (u - c_p)/f_p at Chebyshev–Lobatto nodes in t.
        const double tm = 0.5 * (d_a + d_b), th = 0.5 * (d_b - d_a);
        auto s_of = [&](double u) { return (u - static_cast<double>(m)) * static_cast<double>(h); };
        for (int j = 0; j <= degree; ++j) {
          const double t = tm - th * lobatto[j];
          const double u = curve.F(t);
          nodes_t[j] = t;
          nodes_s[j] = s_of(u);
          dd[j] = t - (u - c_p) * inv_f_p;
        }
        bool fit_ok = true;
        for (int j = 1; j <= degree && fit_ok; ++j) {
          for (int i = degree; i >= j; --i) {
            const double ds = nodes_s[i] - nodes_s[i - j];
            if (!(ds > 0)) fit_ok = false;
            dd[i] = (dd[i] - dd[i - 1]) / ds;
          }
        }
        float coeff[16];
        if (fit_ok) {
          // Newton form -> monomials of s.
          std::fill(mono.begin(), mono.end(), 0.0);
          mono[0] = dd[degree];
          for (int j = degree - 1; j >= 0; --j) {
            // mono = mono·(s - s_j) + dd[j]
            for (int i = degree; i >= 1; --i) mono[i] = mono[i - 1] - nodes_s[j] * mono[i];
            mono[0] = -nodes_s[j] * mono[0] + dd[j];
          }
          for (int i = 0; i <= degree; ++i) coeff[i] = static_cast<float>(mono[i]);
          // 7. Check |u_d(result) - u| at the nodes and midway between them (where the
          // interpolation error peaks), with the float coefficients exactly as the run-time
          // kernel evaluates them.
          double max_error = 0.0, max_plain_error = 0.0;
          for (int j = 0; j < degree && fit_ok; ++j) {
            for (int q = (j == 0 ? 0 : 1); q <= 2; ++q) {
              const double t = nodes_t[j] + (nodes_t[j + 1] - nodes_t[j]) * q / 2.0;
              const EpipolarCurve::Sample sm = curve.Eval(t);
              const double s = s_of(sm.f);
              double p = coeff[degree];
              for (int i = degree - 1; i >= 0; --i) p = p * s + static_cast<double>(coeff[i]);
              // t of the fast path's depth, exactly as the kernel computes it (with the
              // step when allowed, and without it).
              auto error_of = [&](StepModel model) {
                const double z = FastDepthDispatch(model, k, sm.f, p, ac, ao, az);
                const double t_result = (z * ac + k.tc) / (z * az + k.tz);
                return std::abs(t_result - t) * sm.df_dt;
              };
              const double error = error_of(step_model);
              const double plain_error =
                  step_model == StepModel::kNone ? error : error_of(StepModel::kNone);
              if (!(sm.df_dt > 0) || !(error <= options_.tolerance_px)) fit_ok = false;
              max_error = std::max(max_error, error);
              // NaN (a failed plain solve) must count as a miss: max keeps the NaN out.
              max_plain_error = plain_error <= max_plain_error
                                    ? max_plain_error
                                    : (std::isnan(plain_error) ? kInf : plain_error);
            }
          }
          if (fit_ok) {
            max_error_by_row[y] = std::max(max_error_by_row[y], max_error);
            max_plain_error_by_row[y] = std::max(max_plain_error_by_row[y], max_plain_error);
          }
        }
        if (fit_ok) {
          for (int i = 0; i <= degree; ++i) plane(kCoeff0 + i) = coeff[i];
          ++fast_by_row[y];
        } else {
          for (int i = 0; i <= degree; ++i) plane(kCoeff0 + i) = kNaNf;
          newton_by_row[y].push_back({x, d_a, d_b, alpha, beta});
        }
      }
    }
  };
  ParallelForRows(height_, precompute_rows, 4);

  newton_row_start_.assign(height_ + 1, 0);
  newton_.clear();
  row_steps_.assign(height_, 0);
  summary_ = TriangulatorSummary{};
  summary_.pixels = static_cast<long>(plane_size);
  for (int y = 0; y < height_; ++y) {
    newton_row_start_[y] = static_cast<int>(newton_.size());
    newton_.insert(newton_.end(), newton_by_row[y].begin(), newton_by_row[y].end());
    summary_.polynomial_pixels += fast_by_row[y];
    summary_.unusable_pixels += unusable_by_row[y];
    const bool step =
        step_model != StepModel::kNone && !(max_plain_error_by_row[y] <= options_.tolerance_px);
    row_steps_[y] = step ? 1 : 0;
    summary_.step_rows += step ? 1 : 0;
    summary_.max_fit_error_px =
        std::max(summary_.max_fit_error_px, step ? max_error_by_row[y] : max_plain_error_by_row[y]);
  }
  newton_row_start_[height_] = static_cast<int>(newton_.size());
  summary_.newton_pixels = static_cast<long>(newton_.size());
  summary_.table_bytes = table_.size() * sizeof(float) + newton_.size() * sizeof(NewtonPixel) +
                         newton_row_start_.size() * sizeof(int);
}

void Triangulator::Triangulate(const cv::Mat_<float>& projector_coord,
                               const cv::Mat_<uint8_t>& valid_in,
                               cv::Mat_<cv::Vec3f>* xyz,
                               cv::Mat_<uint8_t>* valid_out) const {
  FRINGE_CHECK(xyz != nullptr) << "Triangulate: xyz";
  FRINGE_CHECK(projector_coord.rows == height_ && projector_coord.cols == width_)
      << "Triangulate: projector_coord is " << projector_coord.cols << "x" << projector_coord.rows
      << ", the camera " << width_ << "x" << height_;
  FRINGE_CHECK(valid_in.empty() || (valid_in.rows == height_ && valid_in.cols == width_))
      << "Triangulate: valid_in is " << valid_in.cols << "x" << valid_in.rows << ", the camera "
      << width_ << "x" << height_;
  xyz->create(height_, width_);
  if (valid_out != nullptr) valid_out->create(height_, width_);
  ParallelForRows(height_, [&](int row_begin, int row_end) {
    TriangulateRows(projector_coord, valid_in, row_begin, row_end, xyz, valid_out);
  });
}

PointMap Triangulator::Triangulate(const cv::Mat_<float>& projector_coord,
                                   const cv::Mat_<uint8_t>& valid_in) const {
  PointMap map;
  Triangulate(projector_coord, valid_in, &map.xyz, &map.valid);
  return map;
}

void Triangulator::TriangulateRows(const cv::Mat_<float>& projector_coord,
                                   const cv::Mat_<uint8_t>& valid_in,
                                   int row_begin,
                                   int row_end,
                                   cv::Mat_<cv::Vec3f>* xyz,
                                   cv::Mat_<uint8_t>* valid_out) const {
  TriangulateRows(row_begin, row_end, [&](int y) {
    return TriangulationRow{projector_coord.ptr<float>(y),
                            valid_in.empty() ? nullptr : valid_in.ptr<uint8_t>(y),
                            reinterpret_cast<float*>(xyz->ptr<cv::Vec3f>(y)),
                            valid_out != nullptr ? valid_out->ptr<uint8_t>(y) : nullptr};
  });
}

/// What every run-time call needs once: the projector model and the row kernels.
struct Triangulator::RunContext {
  internal::Distortion proj_dist;
  SolveConstants k;  // points to proj_dist
  RowKernelFn step_kernel, plain_kernel;
  double ray_dx;

  explicit RunContext(const Triangulator& t)
      : proj_dist(t.calibration_.projector.dist),
        k(t.calibration_, t.coordinate_ == ProjectorCoordinate::kColumn, proj_dist, t.options_) {
    const StepModel step_model =
        t.options_.newton_step ? ModelOf(t.calibration_.projector) : StepModel::kNone;
    step_kernel = KernelFor(t.options_.polynomial_degree, step_model);
    plain_kernel = KernelFor(t.options_.polynomial_degree, StepModel::kNone);
    ray_dx = 1.0 / t.calibration_.camera.K(0, 0);
  }
  RunContext(const RunContext&) = delete;
  RunContext& operator=(const RunContext&) = delete;
};

void Triangulator::TriangulateSpan(
    const RunContext& context, int y, int x0, int x1, const TriangulationRow& row) const {
  const PinholeModel& cam = calibration_.camera;
  const SolveConstants& k = context.k;
  const size_t plane_size = static_cast<size_t>(width_) * height_;
  const size_t offset = static_cast<size_t>(y) * width_ + x0;
  RowArgs args{};
  args.width = x1 - x0;
  args.ray_dx = context.ray_dx;
  args.in = row.coord;
  args.valid_in = row.valid_in;
  args.ray_x = table_.data() + kRayX * plane_size + offset;
  args.ray_y = table_.data() + kRayY * plane_size + offset;
  args.mid = table_.data() + kMid * plane_size + offset;
  args.inv_half = table_.data() + kInvHalf * plane_size + offset;
  for (int i = 0; i <= options_.polynomial_degree; ++i) {
    args.coeff[i] = table_.data() + (kCoeff0 + i) * plane_size + offset;
  }
  args.out = row.xyz;
  args.valid_out = row.valid_out;
  args.ray_y_linear = (y - cam.K(1, 2)) / cam.K(1, 1);
  // The linear ray model of column x0 (the kernel counts columns from the span's start).
  args.ray_x0 = (-cam.K(0, 2) - cam.K(0, 1) * args.ray_y_linear) / cam.K(0, 0) + x0 * args.ray_dx;
  (row_steps_[y] != 0 ? context.step_kernel : context.plain_kernel)(k, args);

  // Pixels whose fast path missed the tolerance: bracketed Newton on the full model.
  const auto first = newton_.begin() + newton_row_start_[y];
  const auto last = newton_.begin() + newton_row_start_[y + 1];
  const auto from =
      std::lower_bound(first, last, x0, [](const NewtonPixel& p, int x) { return p.x < x; });
  const bool column = coordinate_ == ProjectorCoordinate::kColumn;
  for (auto it = from; it != last && it->x < x1; ++it) {
    const NewtonPixel& np = *it;
    const int x = np.x - x0;  // position in the span
    const double u = args.in[x];
    const double s = (u - static_cast<double>(args.mid[x])) * static_cast<double>(args.inv_half[x]);
    bool ok = std::abs(s) <= 1.0 && (args.valid_in == nullptr || args.valid_in[x] != 0);
    double z = kNaN;
    const double rx = x * args.ray_dx + args.ray_x0 + static_cast<double>(args.ray_x[x]);
    const double ry = args.ray_y_linear + static_cast<double>(args.ray_y[x]);
    if (ok) {
      const EpipolarCurve curve(
          context.proj_dist, calibration_.projector, column, np.alpha, np.beta);
      auto h = [&](double t) {
        const EpipolarCurve::Sample sm = curve.Eval(t);
        return std::make_pair(sm.f - u, sm.df_dt);
      };
      const double ha = h(np.t_lo).first, hb = h(np.t_hi).first;
      double t;
      if ((ha < 0) != (hb < 0)) {
        t = SolveBracketed(h, np.t_lo, np.t_hi, kNewtonTolerancePx);
      } else {
        t = std::abs(ha) < std::abs(hb) ? np.t_lo : np.t_hi;  // u at the domain edge
      }
      const double ac = k.rc[0] * rx + k.rc[1] * ry + k.rc[2];
      const double az = k.rz[0] * rx + k.rz[1] * ry + k.rz[2];
      z = (k.tc - t * k.tz) / (t * az - ac);
      ok = z >= k.min_depth && z <= k.max_depth;
    }
    const double zz = ok ? z : kNaN;
    args.out[3 * x + 0] = static_cast<float>(zz * rx);
    args.out[3 * x + 1] = static_cast<float>(zz * ry);
    args.out[3 * x + 2] = static_cast<float>(zz);
    if (args.valid_out != nullptr) args.valid_out[x] = ok ? 1 : 0;
  }
}

void Triangulator::TriangulateRows(int row_begin,
                                   int row_end,
                                   const std::function<TriangulationRow(int y)>& rows) const {
  const RunContext context(*this);
  for (int y = row_begin; y < row_end; ++y) TriangulateSpan(context, y, 0, width_, rows(y));
}

void Triangulator::TriangulatePixels(std::span<const int> indices,
                                     std::span<const float> coords,
                                     cv::Mat_<cv::Vec3f>* xyz,
                                     cv::Mat_<uint8_t>* valid_out) const {
  FRINGE_CHECK(xyz != nullptr && xyz->rows == height_ && xyz->cols == width_)
      << "TriangulatePixels: xyz must be " << width_ << "x" << height_;
  FRINGE_CHECK(valid_out == nullptr || (valid_out->rows == height_ && valid_out->cols == width_))
      << "TriangulatePixels: valid_out must be " << width_ << "x" << height_;
  FRINGE_CHECK(indices.size() == coords.size())
      << "TriangulatePixels: " << indices.size() << " indices but " << coords.size()
      << " coordinates";
  const long pixels = static_cast<long>(width_) * height_;
  for (const int index : indices) {
    FRINGE_CHECK(index >= 0 && index < pixels)
        << "TriangulatePixels: pixel index " << index << " outside the " << width_ << "x" << height_
        << " camera";
  }
  ParallelForRows(
      static_cast<int>(indices.size()),
      [&](int begin, int end) {
        const RunContext context(*this);
        for (int i = begin; i < end; ++i) {
          const int y = indices[i] / width_, x = indices[i] % width_;
          uint8_t* valid = valid_out != nullptr ? valid_out->ptr<uint8_t>(y) + x : nullptr;
          TriangulateSpan(context,
                          y,
                          x,
                          x + 1,
                          {&coords[i], nullptr, reinterpret_cast<float*>(&(*xyz)(y, x)), valid});
        }
      },
      256);
}

cv::Mat_<float> Triangulator::RangeDerivative(const cv::Mat_<cv::Vec3f>& xyz) const {
  FRINGE_CHECK(xyz.rows == height_ && xyz.cols == width_)
      << "RangeDerivative: xyz is " << xyz.cols << "x" << xyz.rows << ", the camera " << width_
      << "x" << height_;
  const PinholeModel& proj = calibration_.projector;
  const bool column = coordinate_ == ProjectorCoordinate::kColumn;
  const Eigen::Matrix3d& R = calibration_.R;
  const Eigen::Vector3d& T = calibration_.T;
  const internal::Distortion proj_dist(proj.dist);
  // Gradient of the encoded pixel coordinate w.r.t. the distorted normalized point.
  const Eigen::RowVector2d grad_d = column ? Eigen::RowVector2d(proj.K(0, 0), proj.K(0, 1))
                                           : Eigen::RowVector2d(0.0, proj.K(1, 1));
  cv::Mat_<float> out(height_, width_);
  ParallelForRows(height_, [&](int row_begin, int row_end) {
    for (int y = row_begin; y < row_end; ++y) {
      const cv::Vec3f* in = xyz.ptr<cv::Vec3f>(y);
      float* o = out.ptr<float>(y);
      for (int x = 0; x < width_; ++x) {
        const Eigen::Vector3d p(in[x][0], in[x][1], in[x][2]);
        const double range = p.norm();
        if (!p.allFinite() || !(range > 0)) {
          o[x] = kNaNf;
          continue;
        }
        const Eigen::Vector3d xp = R * p + T;
        const double iz = 1.0 / xp(2);
        const double xn = xp(0) * iz, yn = xp(1) * iz;
        Eigen::Matrix2d j;
        proj_dist.Apply(xn, yn, &j);
        Eigen::Matrix<double, 2, 3> dn;
        dn << iz, 0, -xn * iz, 0, iz, -yn * iz;
        const double du_dr = grad_d * j * dn * (R * (p / range));
        o[x] = du_dr != 0 ? static_cast<float>(1.0 / du_dr) : kNaNf;
      }
    }
  });
  return out;
}

void TriangulateColumnRow(const Calibration& calibration,
                          const cv::Mat_<float>& u,
                          const cv::Mat_<float>& v,
                          const cv::Mat_<uint8_t>& valid_in,
                          cv::Mat_<cv::Vec3f>* xyz,
                          cv::Mat_<uint8_t>* valid_out,
                          const TriangulatorOptions& options) {
  std::string why;
  FRINGE_CHECK(calibration.IsValid(&why)) << "calibration: " << why;
  FRINGE_CHECK(options.IsValid(&why)) << "TriangulatorOptions: " << why;
  FRINGE_CHECK(xyz != nullptr) << "TriangulateColumnRow: xyz";
  const int height = calibration.camera.height, width = calibration.camera.width;
  FRINGE_CHECK(u.rows == height && u.cols == width)
      << "TriangulateColumnRow: u is " << u.cols << "x" << u.rows << ", the camera " << width << "x"
      << height;
  FRINGE_CHECK(v.rows == height && v.cols == width)
      << "TriangulateColumnRow: v is " << v.cols << "x" << v.rows << ", the camera " << width << "x"
      << height;
  FRINGE_CHECK(valid_in.empty() || (valid_in.rows == height && valid_in.cols == width))
      << "TriangulateColumnRow: valid_in is " << valid_in.cols << "x" << valid_in.rows
      << ", the camera " << width << "x" << height;
  xyz->create(height, width);
  if (valid_out != nullptr) valid_out->create(height, width);
  const PinholeModel& cam = calibration.camera;
  const PinholeModel& proj = calibration.projector;
  const internal::Distortion cam_dist(cam.dist), proj_dist(proj.dist);
  const Eigen::Matrix3d Rt = calibration.R.transpose();
  const Eigen::Vector3d centre = calibration.ProjectorCenterInCamera();
  ParallelForRows(height, [&](int row_begin, int row_end) {
    for (int y = row_begin; y < row_end; ++y) {
      const float* pu = u.ptr<float>(y);
      const float* pv = v.ptr<float>(y);
      const uint8_t* pm = valid_in.empty() ? nullptr : valid_in.ptr<uint8_t>(y);
      cv::Vec3f* out = xyz->ptr<cv::Vec3f>(y);
      uint8_t* vo = valid_out != nullptr ? valid_out->ptr<uint8_t>(y) : nullptr;
      for (int x = 0; x < width; ++x) {
        bool ok = (pm == nullptr || pm[x] != 0) && pu[x] >= -0.5 && pu[x] <= proj.width - 0.5 &&
                  pv[x] >= -0.5 && pv[x] <= proj.height - 0.5;
        Eigen::Vector3d point(kNaN, kNaN, kNaN);
        if (ok) {
          const double cyd = (y - cam.K(1, 2)) / cam.K(1, 1);
          const double cxd = (x - cam.K(0, 2) - cam.K(0, 1) * cyd) / cam.K(0, 0);
          const Eigen::Vector2d cr = cam_dist.Invert({cxd, cyd});
          const double pyd = (pv[x] - proj.K(1, 2)) / proj.K(1, 1);
          const double pxd = (pu[x] - proj.K(0, 2) - proj.K(0, 1) * pyd) / proj.K(0, 0);
          const Eigen::Vector2d pr = proj_dist.Invert({pxd, pyd});
          const Eigen::Vector3d r(cr(0), cr(1), 1.0);
          const Eigen::Vector3d d = Rt * Eigen::Vector3d(pr(0), pr(1), 1.0);
          // min |s·r - (centre + t·d)|²: normal equations of [r, -d]·(s, t) = centre.
          const double a = r.dot(r), b = r.dot(d), c = d.dot(d);
          const double rc = r.dot(centre), dc = d.dot(centre);
          const double det = a * c - b * b;
          ok = std::isfinite(det) && det > 1e-12 * a * c;
          if (ok) {
            const double s = (c * rc - b * dc) / det;
            const double t = (b * rc - a * dc) / det;
            point = 0.5 * (s * r + centre + t * d);
            // t is the depth in the projector frame (d has projector z = 1).
            ok = s > 0 && t > kMinProjectorDepthMm && point(2) >= options.min_depth_mm &&
                 point(2) <= options.max_depth_mm;
          }
        }
        if (!ok) point.setConstant(kNaN);
        out[x] = cv::Vec3f(static_cast<float>(point(0)),
                           static_cast<float>(point(1)),
                           static_cast<float>(point(2)));
        if (vo != nullptr) vo[x] = ok ? 1 : 0;
      }
    }
  });
}

}  // namespace fringe
