#include "fringe/eval/fit.h"

#include "fringe/core/error.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <cmath>

namespace fringe {
namespace {

// Points whose covariance has an eigenvalue below this fraction of the largest one are taken as
// flat in that direction: a relative extent sqrt(1e-12) = 1e-6, far below any measurement yet
// well above the eigen solver's rounding (~1e-16 of the largest eigenvalue).
constexpr double kDegenerateEigenRatio = 1e-12;
// Gauss–Newton stops when the step is below this, in units of the points' RMS spread (times
// 1 + radius). Above the rounding floor of the normal equations on narrow caps (~1e-12 there);
// convergence is quadratic for exact points, so the last accepted step leaves far less.
constexpr double kStepTolerance = 1e-10;
constexpr int kMaxIterations = 100;
constexpr int kMaxStepHalvings = 40;

void CheckFinite(std::span<const Eigen::Vector3d> points, const char* function) {
  for (size_t i = 0; i < points.size(); ++i) {
    FRINGE_CHECK(points[i].allFinite())
        << function << ": point " << i << " (" << points[i].transpose() << ") is not finite";
  }
}

// Centroid and covariance (normalised by the point count) of the points.
void Moments(std::span<const Eigen::Vector3d> points,
             Eigen::Vector3d* mean,
             Eigen::Matrix3d* covariance) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points) sum += p;
  *mean = sum / static_cast<double>(points.size());
  Eigen::Matrix3d c = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : points) {
    const Eigen::Vector3d d = p - *mean;
    c.noalias() += d * d.transpose();
  }
  *covariance = c / static_cast<double>(points.size());
}

// Gradient of the radial residual |p - c| - r with respect to (c, r), for d = p - c.
Eigen::Vector4d RadialJacobian(const Eigen::Vector3d& d, double distance) {
  Eigen::Vector4d j;
  if (distance > 0.0) {
    j << -d / distance, -1.0;
  } else {
    j << 0.0, 0.0, 0.0, -1.0;
  }
  return j;
}

// Sum of squared radial residuals of normalised points q for centre c and radius r.
double SphereCost(std::span<const Eigen::Vector3d> q, const Eigen::Vector3d& c, double r) {
  double cost = 0.0;
  for (const Eigen::Vector3d& p : q) {
    const double e = (p - c).norm() - r;
    cost += e * e;
  }
  return cost;
}

}  // namespace

SphereFit FitSphere(std::span<const Eigen::Vector3d> points) {
  FRINGE_CHECK_GE(points.size(), size_t{4}) << "FitSphere: a sphere needs at least 4 points";
  CheckFinite(points, "FitSphere");

  // Centre and scale the points so every quantity below is of order 1.
  Eigen::Vector3d mean;
  Eigen::Matrix3d covariance;
  Moments(points, &mean, &covariance);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(covariance);
  const Eigen::Vector3d lambda = eigen.eigenvalues();  // ascending
  FRINGE_CHECK(lambda(0) > kDegenerateEigenRatio * lambda(2))
      << "FitSphere: the " << points.size()
      << " points are coplanar or collinear, so no unique sphere passes through them";
  const double scale = std::sqrt(covariance.trace());
  std::vector<Eigen::Vector3d> q(points.size());
  for (size_t i = 0; i < points.size(); ++i) q[i] = (points[i] - mean) / scale;

  // Algebraic fit: |q|² = 2 c·q + d with d = r² - |c|², linear in (c, d).
  Eigen::Matrix4d ata = Eigen::Matrix4d::Zero();
  Eigen::Vector4d atb = Eigen::Vector4d::Zero();
  for (const Eigen::Vector3d& p : q) {
    const Eigen::Vector4d a(2.0 * p.x(), 2.0 * p.y(), 2.0 * p.z(), 1.0);
    ata.noalias() += a * a.transpose();
    atb += a * p.squaredNorm();
  }
  const Eigen::Vector4d algebraic = ata.ldlt().solve(atb);
  Eigen::Vector3d c = algebraic.head<3>();
  double r2 = algebraic(3) + c.squaredNorm();
  double r = 0.0;
  if (std::isfinite(r2) && r2 > 0.0 && c.allFinite()) {
    r = std::sqrt(r2);
  } else {  // cannot happen for non-coplanar points, but keep Gauss–Newton well defined
    c.setZero();
    r = 1.0;
  }

  // Gauss–Newton on the geometric residuals e_i = |q_i - c| - r.
  SphereFit fit;
  fit.points = static_cast<int>(points.size());
  double cost = SphereCost(q, c, r);
  for (int iteration = 0; iteration < kMaxIterations; ++iteration) {
    Eigen::Matrix4d jtj = Eigen::Matrix4d::Zero();
    Eigen::Vector4d jte = Eigen::Vector4d::Zero();
    for (const Eigen::Vector3d& p : q) {
      const Eigen::Vector3d d = p - c;
      const double distance = d.norm();
      const Eigen::Vector4d j = RadialJacobian(d, distance);
      jtj.noalias() += j * j.transpose();
      jte += j * (distance - r);
    }
    const Eigen::Vector4d step = -jtj.ldlt().solve(jte);
    if (!step.allFinite()) break;
    const double step_norm = step.norm();
    // Accept the full step or the first halving that does not raise the cost.
    double t = 1.0;
    bool accepted = false;
    for (int h = 0; h < kMaxStepHalvings; ++h, t *= 0.5) {
      const Eigen::Vector3d c_new = c + t * step.head<3>();
      const double r_new = r + t * step(3);
      const double cost_new = SphereCost(q, c_new, r_new);
      if (cost_new <= cost) {
        c = c_new;
        r = r_new;
        cost = cost_new;
        accepted = true;
        break;
      }
    }
    if (step_norm <= kStepTolerance * (1.0 + std::abs(r))) {
      fit.converged = true;
      break;
    }
    if (!accepted) {
      // No descent along the Gauss–Newton direction: a minimum to rounding precision when the
      // step is already tiny.
      fit.converged = step_norm <= 1e-7 * (1.0 + std::abs(r));
      break;
    }
  }

  fit.center = mean + scale * c;
  fit.radius = scale * std::abs(r);
  double sum2 = 0.0;
  for (const Eigen::Vector3d& p : points) {
    const double e = (p - fit.center).norm() - fit.radius;
    sum2 += e * e;
  }
  fit.rms_mm = std::sqrt(sum2 / static_cast<double>(points.size()));
  // Covariance of (centre, radius) by the sandwich estimator (JᵀJ)⁻¹·(Σ e_i² j_i j_iᵀ)·(JᵀJ)⁻¹
  // ·n/(n - 4), J rows j_i = [-(p - c)ᵀ/|p - c|, -1], in centred coordinates (mm) for
  // conditioning. Unlike σ²·(JᵀJ)⁻¹ it holds when the noise differs from point to point, as
  // it does on a scanned sphere (low modulation towards the limb, where points have the most
  // leverage on the radius).
  Eigen::Matrix4d jtj = Eigen::Matrix4d::Zero();
  Eigen::Matrix4d meat = Eigen::Matrix4d::Zero();
  const Eigen::Vector3d c_mm = fit.center - mean;
  for (const Eigen::Vector3d& p : points) {
    const Eigen::Vector3d d = p - mean - c_mm;
    const double distance = d.norm();
    const Eigen::Vector4d j = RadialJacobian(d, distance);
    const double e = distance - fit.radius;
    jtj.noalias() += j * j.transpose();
    meat.noalias() += (e * e) * (j * j.transpose());
  }
  if (points.size() > 4) {
    const Eigen::Matrix4d inverse = jtj.inverse();
    const double n = static_cast<double>(points.size());
    if (inverse.allFinite()) fit.covariance = inverse * meat * inverse * (n / (n - 4.0));
  }
  return fit;
}

PlaneFit FitPlane(std::span<const Eigen::Vector3d> points) {
  FRINGE_CHECK_GE(points.size(), size_t{3}) << "FitPlane: a plane needs at least 3 points";
  CheckFinite(points, "FitPlane");

  Eigen::Vector3d mean;
  Eigen::Matrix3d covariance;
  Moments(points, &mean, &covariance);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(covariance);
  const Eigen::Vector3d lambda = eigen.eigenvalues();  // ascending
  FRINGE_CHECK(lambda(1) > kDegenerateEigenRatio * lambda(2))
      << "FitPlane: the " << points.size()
      << " points are collinear or coincident, so no unique plane passes through them";

  PlaneFit fit;
  fit.points = static_cast<int>(points.size());
  fit.point = mean;
  fit.normal = eigen.eigenvectors().col(0).normalized();
  if (fit.normal.dot(mean) > 0.0) fit.normal = -fit.normal;
  double sum2 = 0.0;
  for (const Eigen::Vector3d& p : points) {
    const double d = fit.normal.dot(p - mean);
    sum2 += d * d;
  }
  fit.rms_mm = std::sqrt(sum2 / static_cast<double>(points.size()));
  return fit;
}

}  // namespace fringe
