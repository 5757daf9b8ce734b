#include "fringe/eval/fit.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

namespace fringe {
namespace {

// Exact points in double: the fits are solved in centred, scaled coordinates, so they should
// recover the parameters to a few hundred ulps of the 300 mm coordinates (~1e-13 mm); 1e-9 mm
// leaves a wide margin and is far below any measurement.
constexpr double kExactTolMm = 1e-9;
// Statistical checks accept 3 standard errors (a 0.27 % two-sided false-alarm rate per figure;
// the seed is fixed, so a pass replays).
constexpr double kStandardErrors = 3.0;

const Eigen::Vector3d kCenter(12.0, -20.0, 300.0);
constexpr double kRadius = 25.0;

// An orthonormal pair perpendicular to the unit vector a.
void Basis(const Eigen::Vector3d& a, Eigen::Vector3d* u, Eigen::Vector3d* v) {
  *u = a.unitOrthogonal();
  *v = a.cross(*u);
}

// Unit directions uniform in solid angle within `half_angle_rad` of `axis`.
std::vector<Eigen::Vector3d> CapDirections(const Eigen::Vector3d& axis,
                                           double half_angle_rad,
                                           int count,
                                           std::mt19937_64& rng) {
  Eigen::Vector3d u, v;
  const Eigen::Vector3d a = axis.normalized();
  Basis(a, &u, &v);
  std::uniform_real_distribution<double> cos_theta(std::cos(half_angle_rad), 1.0);
  std::uniform_real_distribution<double> phi(0.0, 2.0 * std::numbers::pi);
  std::vector<Eigen::Vector3d> directions(count);
  for (Eigen::Vector3d& d : directions) {
    const double c = cos_theta(rng);
    const double s = std::sqrt(std::max(0.0, 1.0 - c * c));
    const double p = phi(rng);
    d = c * a + s * (std::cos(p) * u + std::sin(p) * v);
  }
  return directions;
}

std::vector<Eigen::Vector3d> SpherePoints(const std::vector<Eigen::Vector3d>& directions,
                                          double sigma_mm,
                                          std::mt19937_64& rng) {
  std::normal_distribution<double> noise(0.0, sigma_mm);
  std::vector<Eigen::Vector3d> points;
  for (const Eigen::Vector3d& d : directions) {
    points.push_back(kCenter + (kRadius + (sigma_mm > 0 ? noise(rng) : 0.0)) * d);
  }
  return points;
}

// Standard errors of (centre x, y, z, radius) of the geometric LS fit under radial noise σ:
// the Gauss–Newton covariance σ² (JᵀJ)⁻¹ with rows J_i = [-u_iᵀ, -1] at the true sphere.
Eigen::Vector4d SphereStandardErrors(const std::vector<Eigen::Vector3d>& directions,
                                     double sigma_mm) {
  Eigen::Matrix4d jtj = Eigen::Matrix4d::Zero();
  for (const Eigen::Vector3d& d : directions) {
    Eigen::Vector4d j;
    j << -d, -1.0;
    jtj += j * j.transpose();
  }
  const Eigen::Matrix4d covariance = sigma_mm * sigma_mm * jtj.inverse();
  return covariance.diagonal().cwiseSqrt();
}

TEST(FitSphereTest, ExactFullSphere) {
  auto rng = testing::TestRng();
  const auto directions = CapDirections(Eigen::Vector3d::UnitZ(), std::numbers::pi, 500, rng);
  const SphereFit fit = FitSphere(SpherePoints(directions, 0.0, rng));
  EXPECT_TRUE(fit.converged);
  EXPECT_EQ(fit.points, 500);
  EXPECT_LT((fit.center - kCenter).norm(), kExactTolMm);
  EXPECT_NEAR(fit.radius, kRadius, kExactTolMm);
  EXPECT_LT(fit.rms_mm, kExactTolMm);
}

TEST(FitSphereTest, ExactSixtyDegreeCapConverges) {
  // A 60° cap (30° half-angle) facing the camera, as a scanner sees a sphere from one side.
  auto rng = testing::TestRng();
  const auto directions = CapDirections(-kCenter, std::numbers::pi / 6.0, 400, rng);
  const SphereFit fit = FitSphere(SpherePoints(directions, 0.0, rng));
  EXPECT_TRUE(fit.converged);
  EXPECT_LT((fit.center - kCenter).norm(), kExactTolMm);
  EXPECT_NEAR(fit.radius, kRadius, kExactTolMm);
  EXPECT_LT(fit.rms_mm, kExactTolMm);
}

TEST(FitSphereTest, MinimalFourPoints) {
  const std::vector<Eigen::Vector3d> points = {
      kCenter + kRadius * Eigen::Vector3d::UnitX(),
      kCenter + kRadius * Eigen::Vector3d::UnitY(),
      kCenter - kRadius * Eigen::Vector3d::UnitZ(),
      kCenter + kRadius * Eigen::Vector3d(1, 1, 1).normalized()};
  const SphereFit fit = FitSphere(points);
  EXPECT_TRUE(fit.converged);
  EXPECT_LT((fit.center - kCenter).norm(), kExactTolMm);
  EXPECT_NEAR(fit.radius, kRadius, kExactTolMm);
}

// Radial Gaussian noise σ on N points: the estimate is unbiased to first order with standard
// errors sqrt(diag(σ² (JᵀJ)⁻¹)); for a full sphere the radius SE is σ/sqrt(N) (Σu_i ≈ 0
// decouples it from the centre), a cap couples them and inflates it.
void CheckNoisyFit(const std::vector<Eigen::Vector3d>& directions,
                   double sigma_mm,
                   std::mt19937_64& rng) {
  const SphereFit fit = FitSphere(SpherePoints(directions, sigma_mm, rng));
  const Eigen::Vector4d se = SphereStandardErrors(directions, sigma_mm);
  EXPECT_TRUE(fit.converged);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(fit.center(k), kCenter(k), kStandardErrors * se(k)) << "centre axis " << k;
  }
  EXPECT_NEAR(fit.radius, kRadius, kStandardErrors * se(3));
  // The fit's own covariance estimates these standard errors: σ from the residuals (relative
  // spread 1/sqrt(2N) <= 1.6 %) and the Jacobian at the estimate instead of the truth.
  for (int k = 0; k < 4; ++k) {
    EXPECT_NEAR(std::sqrt(fit.covariance(k, k)), se(k), 0.05 * se(k)) << "parameter " << k;
  }
  EXPECT_DOUBLE_EQ(fit.radius_sigma_mm(), std::sqrt(fit.covariance(3, 3)));
  // RMS residual²·N/σ² is χ² with N-4 dof: mean σ²(N-4)/N, relative std of rms ≈ 1/sqrt(2N).
  const double n = static_cast<double>(directions.size());
  const double expected_rms = sigma_mm * std::sqrt((n - 4.0) / n);
  EXPECT_NEAR(fit.rms_mm, expected_rms, kStandardErrors * expected_rms / std::sqrt(2.0 * n));
  std::printf("N %d: radius error %.3g mm (SE %.3g), centre error %.3g mm, rms %.4g mm\n",
              fit.points,
              fit.radius - kRadius,
              se(3),
              (fit.center - kCenter).norm(),
              fit.rms_mm);
}

TEST(FitSphereTest, NoisyFullSphereWithinStandardErrors) {
  auto rng = testing::TestRng();
  const auto directions = CapDirections(Eigen::Vector3d::UnitZ(), std::numbers::pi, 2000, rng);
  const double sigma_mm = 0.01;
  EXPECT_NEAR(SphereStandardErrors(directions, sigma_mm)(3),
              sigma_mm / std::sqrt(2000.0),
              0.05 * sigma_mm / std::sqrt(2000.0))
      << "full-sphere radius SE should be σ/sqrt(N)";
  CheckNoisyFit(directions, sigma_mm, rng);
}

TEST(FitSphereTest, NoisySixtyDegreeCapWithinStandardErrors) {
  auto rng = testing::TestRng();
  const auto directions = CapDirections(-kCenter, std::numbers::pi / 6.0, 3000, rng);
  CheckNoisyFit(directions, 0.01, rng);
}

TEST(FitSphereTest, RejectsFewerThanFourPoints) {
  const std::vector<Eigen::Vector3d> points = {
      Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, 0, 1)};
  EXPECT_THROW_MSG(FitSphere(points), InvalidArgumentError, "at least 4 points");
  EXPECT_THROW_MSG(FitSphere({}), InvalidArgumentError, "(0 vs 4)");
}

TEST(FitSphereTest, RejectsCoplanarPoints) {
  std::vector<Eigen::Vector3d> circle;
  for (int i = 0; i < 20; ++i) {
    const double a = 2.0 * std::numbers::pi * i / 20.0;
    circle.push_back(kCenter + kRadius * Eigen::Vector3d(std::cos(a), std::sin(a), 0.0));
  }
  EXPECT_THROW_MSG(FitSphere(circle), InvalidArgumentError, "coplanar");
}

TEST(FitSphereTest, RejectsNonFinitePoints) {
  std::vector<Eigen::Vector3d> points = {Eigen::Vector3d(1, 0, 0),
                                         Eigen::Vector3d(0, 1, 0),
                                         Eigen::Vector3d(0, 0, 1),
                                         Eigen::Vector3d(-1, 0, 0)};
  points[2].y() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW_MSG(FitSphere(points), InvalidArgumentError, "FitSphere: point 2");
}

const Eigen::Vector3d kPlanePoint(5.0, -3.0, 400.0);
const Eigen::Vector3d kPlaneNormal = Eigen::Vector3d(0.2, -0.1, -1.0).normalized();

// Points on the plane, uniform in a 2a × 2b rectangle spanned by the in-plane axes u, v, with
// Gaussian noise σ along the normal.
std::vector<Eigen::Vector3d> PlanePoints(int count,
                                         double a_mm,
                                         double b_mm,
                                         double sigma_mm,
                                         std::mt19937_64& rng,
                                         Eigen::Vector3d* u,
                                         Eigen::Vector3d* v) {
  Basis(kPlaneNormal, u, v);
  std::uniform_real_distribution<double> su(-a_mm, a_mm), sv(-b_mm, b_mm);
  std::normal_distribution<double> noise(0.0, sigma_mm);
  std::vector<Eigen::Vector3d> points(count);
  for (Eigen::Vector3d& p : points) {
    p = kPlanePoint + su(rng) * *u + sv(rng) * *v +
        (sigma_mm > 0 ? noise(rng) : 0.0) * kPlaneNormal;
  }
  return points;
}

TEST(FitPlaneTest, ExactPlane) {
  auto rng = testing::TestRng();
  Eigen::Vector3d u, v;
  const auto points = PlanePoints(300, 40.0, 25.0, 0.0, rng, &u, &v);
  const PlaneFit fit = FitPlane(points);
  EXPECT_EQ(fit.points, 300);
  EXPECT_LT((fit.normal - kPlaneNormal).norm(), kExactTolMm / 100.0)
      << "normal (unitless) oriented towards the camera";
  EXPECT_LE(fit.normal.dot(fit.point), 0.0);
  EXPECT_LT(std::abs(kPlaneNormal.dot(fit.point - kPlanePoint)), kExactTolMm);
  EXPECT_LT(fit.rms_mm, kExactTolMm);
}

TEST(FitPlaneTest, NoisyPlaneWithinStandardErrors) {
  // TLS with N points of in-plane variance λ_u, λ_v and normal noise σ: the normal tilts about
  // v and u have SE σ/sqrt(N λ_u) and σ/sqrt(N λ_v); the offset along the normal σ/sqrt(N).
  auto rng = testing::TestRng();
  const int n = 4000;
  const double a = 40.0, b = 25.0, sigma_mm = 0.02;
  Eigen::Vector3d u, v;
  const auto points = PlanePoints(n, a, b, sigma_mm, rng, &u, &v);
  const PlaneFit fit = FitPlane(points);
  const double lambda_u = a * a / 3.0, lambda_v = b * b / 3.0;  // uniform on [-a, a]
  EXPECT_NEAR(fit.normal.dot(u), 0.0, kStandardErrors * sigma_mm / std::sqrt(n * lambda_u));
  EXPECT_NEAR(fit.normal.dot(v), 0.0, kStandardErrors * sigma_mm / std::sqrt(n * lambda_v));
  EXPECT_NEAR(
      kPlaneNormal.dot(fit.point - kPlanePoint), 0.0, kStandardErrors * sigma_mm / std::sqrt(n));
  const double expected_rms = sigma_mm * std::sqrt((n - 3.0) / n);
  EXPECT_NEAR(fit.rms_mm, expected_rms, kStandardErrors * expected_rms / std::sqrt(2.0 * n));
}

TEST(FitPlaneTest, RejectsFewerThanThreePoints) {
  const std::vector<Eigen::Vector3d> points = {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0)};
  EXPECT_THROW_MSG(FitPlane(points), InvalidArgumentError, "at least 3 points");
}

TEST(FitPlaneTest, RejectsCollinearAndCoincidentPoints) {
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 10; ++i) line.push_back(kPlanePoint + i * Eigen::Vector3d(1.0, 2.0, 0.5));
  EXPECT_THROW_MSG(FitPlane(line), InvalidArgumentError, "collinear");
  const std::vector<Eigen::Vector3d> same(5, kPlanePoint);
  EXPECT_THROW_MSG(FitPlane(same), InvalidArgumentError, "coincident");
}

TEST(FitPlaneTest, RejectsNonFinitePoints) {
  std::vector<Eigen::Vector3d> points = {
      Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, 0, 1)};
  points[1].z() = std::numeric_limits<double>::infinity();
  EXPECT_THROW_MSG(FitPlane(points), InvalidArgumentError, "FitPlane: point 1");
}

}  // namespace
}  // namespace fringe
