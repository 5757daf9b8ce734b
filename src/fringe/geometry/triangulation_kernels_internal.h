// The per-pixel solve of Triangulator, shared by its precomputation checks
// (triangulation.cc) and its per-frame row kernels (triangulation_kernels.cc), so that both
// compute exactly the same thing (not installed API).
#pragma once

#include "fringe/geometry/camera.h"
#include "fringe/geometry/distortion.h"
#include "fringe/geometry/triangulation.h"

#include <Eigen/Dense>

#include <cstddef>
#include <cstdint>

namespace fringe::triangulation_internal {

/// The Newton step of the fast path: none, the branch-free one of the Brown model (<= 5
/// terms), or the general one on the full projector model.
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
inline StepModel ModelOf(const PinholeModel& projector) {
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
inline double FastDepthDispatch(StepModel model,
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

/// One camera row of the fast path: RowKernel<degree, model> of triangulation_kernels.cc.
using RowKernelFn = void (*)(const SolveConstants&, const RowArgs&);

/// The row kernel for a polynomial degree in [3, 15] and a step model.
RowKernelFn KernelFor(int degree, StepModel model);

}  // namespace fringe::triangulation_internal
