// The epipolar geometry of one camera pixel in the projector, and the part of its epipolar
// curve where Triangulator can invert the projector distortion (not installed API).
//
// Projector coordinates in projector pixels with centres at integers, t the projector's
// undistorted normalized coordinate along the encoded axis (x for columns, y for rows).
#pragma once

#include "fringe/geometry/camera.h"
#include "fringe/geometry/distortion.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

namespace fringe::triangulation_internal {

/// Iterations after which SolveBracketed returns its last t.
constexpr int kNewtonMaxIterations = 60;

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

/// The projector image, in the encoded coordinate f and the other one g (projector px).
struct ImageBounds {
  double f_lo, f_hi, g_lo, g_hi;
};

/// The usable part [d_a, d_b] of an epipolar curve over t in [t_a, t_b]: the longest run
/// inside the projector image where f increases and the distortion is unfolded. Sampled at
/// kDomainSamples points (epipolar_domain.cc); the ends are solved exactly where the curve leaves
/// the image (bisected where it folds), and a curve that only clips a corner between two samples is
/// found by maximising its distance inside there. False when there is no such part.
bool FindDomain(const EpipolarCurve& curve,
                const ImageBounds& b,
                double t_a,
                double t_b,
                double* d_a,
                double* d_b);

/// The unfolded region of a projector distortion in undistorted normalized coordinates:
/// the bounding box of the undistorted image border (walking in from the border where the
/// inverse does not exist), with a margin.
struct UnfoldedBox {
  Eigen::Vector2d lo, hi;
};
UnfoldedBox FindUnfoldedBox(const PinholeModel& proj, const internal::Distortion& proj_dist);

}  // namespace fringe::triangulation_internal
