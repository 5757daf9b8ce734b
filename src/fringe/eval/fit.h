// Least-squares geometric fits of spheres and planes to measured points, the primitives of the
// VDI/VDE 2634-2 acceptance figures (probing error form/size, sphere spacing, flatness).
#pragma once

#include <Eigen/Core>

#include <cmath>
#include <limits>
#include <span>

namespace fringe {

/// A sphere fitted by minimising the sum of squared geometric (radial) distances.
struct SphereFit {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< mm, frame of the input points.
  double radius = 0.0;                               ///< mm.
  double rms_mm = 0.0;     ///< RMS of the radial residuals |p - center| - radius.
  int points = 0;          ///< number of input points.
  bool converged = false;  ///< Gauss–Newton met its step tolerance within its iteration cap.
  /// Covariance of (centre x, y, z, radius), mm², for independent residuals of any (also
  /// point-to-point varying) variance: the sandwich estimator (JᵀJ)⁻¹(Σ e²jjᵀ)(JᵀJ)⁻¹·n/(n-4);
  /// NaN with <= 4 points.
  Eigen::Matrix4d covariance = Eigen::Matrix4d::Constant(std::numeric_limits<double>::quiet_NaN());
  double radius_sigma_mm() const { return std::sqrt(covariance(3, 3)); }
};

/// Sphere through `points` (#P, mm): the algebraic fit |p|² = 2 c·p + (r² - |c|²) (linear least
/// squares on centred, scaled coordinates) starts Gauss–Newton on the geometric residuals
/// |p_i - c| - r, with step halving when the cost rises. Works on partial caps (a 60° cap
/// converges). Throws InvalidArgumentError when there are fewer than 4 points, a point is not
/// finite, or the points are coplanar (no unique sphere).
SphereFit FitSphere(std::span<const Eigen::Vector3d> points);

/// A plane fitted by total least squares (orthogonal distances).
struct PlaneFit {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();    ///< centroid of the points, mm.
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< unit; oriented towards the origin
                                                      ///< (the camera centre): normal·point <= 0.
  double rms_mm = 0.0;  ///< RMS of the signed distances normal·(p - point).
  int points = 0;       ///< number of input points.
};

/// Plane through `points` (#P, mm): the centroid and the eigenvector of the smallest eigenvalue
/// of the points' covariance. Throws InvalidArgumentError when there are fewer than 3 points, a
/// point is not finite, or the points are collinear or coincident (no unique plane).
PlaneFit FitPlane(std::span<const Eigen::Vector3d> points);

}  // namespace fringe
