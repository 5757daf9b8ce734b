#include "fringe/register/pairwise.h"

#include "fringe/core/error.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace fringe {
namespace {

using ::testing::HasSubstr;
using ::testing::ThrowsMessage;

// A bumpy surface z = 100 + 3 sin(x/7) cos(y/5) + 0.02 x y (mm): curved in every direction, so
// the overlap pins all six degrees of freedom.
double Height(double x, double y) {
  return 100.0 + 3.0 * std::sin(x / 7.0) * std::cos(y / 5.0) + 0.02 * x * y;
}
Eigen::Vector3d Normal(double x, double y) {
  const double hx = 3.0 / 7.0 * std::cos(x / 7.0) * std::cos(y / 5.0) + 0.02 * y;
  const double hy = -3.0 / 5.0 * std::sin(x / 7.0) * std::sin(y / 5.0) + 0.02 * x;
  return Eigen::Vector3d(-hx, -hy, 1.0).normalized();
}

// A texture painted on the surface: grey stripes that vary in both directions.
Rgb8 Colour(double x, double y) {
  const auto v = static_cast<uint8_t>(128.0 + 100.0 * std::sin(x / 1.3) * std::cos(y / 1.7));
  return Rgb8(v, v, v);
}

// The surface sampled on a grid of pitch h over [x0, x0 + w] × [y0, y0 + w], offset by
// (dx, dy) of a pitch, with exact normals, optional noise along z; then moved by `pose`.
SurfaceMesh Sample(double x0,
                   double y0,
                   double w,
                   double h,
                   double offset,
                   const Eigen::Isometry3d& pose,
                   double sigma = 0.0,
                   unsigned seed = 1) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma > 0.0 ? sigma : 1.0);
  SurfaceMesh cloud;
  for (double y = y0 + offset * h; y <= y0 + w; y += h) {
    for (double x = x0 + offset * h; x <= x0 + w; x += h) {
      const double z = Height(x, y) + (sigma > 0.0 ? noise(rng) : 0.0);
      cloud.vertices.push_back((pose * Eigen::Vector3d(x, y, z)).cast<float>());
      cloud.normals.push_back((pose.linear() * Normal(x, y)).cast<float>());
      cloud.colors.push_back(Colour(x, y));
    }
  }
  return cloud;
}

Eigen::Isometry3d Pose(double rx_deg, double ry_deg, double rz_deg, Eigen::Vector3d t) {
  const double d = M_PI / 180.0;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = (Eigen::AngleAxisd(rz_deg * d, Eigen::Vector3d::UnitZ()) *
                   Eigen::AngleAxisd(ry_deg * d, Eigen::Vector3d::UnitY()) *
                   Eigen::AngleAxisd(rx_deg * d, Eigen::Vector3d::UnitX()))
                      .toRotationMatrix();
  pose.translation() = t;
  return pose;
}

double AngleDeg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() * 180.0 / M_PI;
}

// The source view is the target's frame moved by `truth⁻¹`: registration must find `truth`.
const Eigen::Isometry3d kTruth = Pose(2.0, -1.5, 3.0, Eigen::Vector3d(1.2, -0.8, 0.5));

// Point-to-point pairs each point with its nearest, so on two identical grids it can lock
// onto a neighbouring grid point (a shift by one 0.4 mm pitch costs almost nothing on this
// gentle surface): it starts well within half a pitch (0.05°, 0.05 mm). Point-to-plane
// slides along the surface and starts from the identity, 4° and 1.5 mm away.
TEST(IcpTest, IdenticalSamplingIsRecoveredExactly) {
  const SurfaceMesh target = Sample(-20, -20, 40, 0.4, 0.0, Eigen::Isometry3d::Identity());
  const SurfaceMesh source = Sample(-20, -20, 40, 0.4, 0.0, kTruth.inverse());
  for (IcpMethod method :
       {IcpMethod::kPointToPoint, IcpMethod::kPointToPlane, IcpMethod::kFiltered}) {
    IcpOptions options;
    options.method = method;
    options.max_iterations = 500;
    const Eigen::Isometry3d init =
        method == IcpMethod::kPointToPoint
            ? Pose(0.05, 0.0, 0.0, Eigen::Vector3d(0.05, 0.0, 0.0)) * kTruth
            : Eigen::Isometry3d::Identity();
    const Registration r = RegisterIcp(source, target, init, options);
    SCOPED_TRACE(std::string(IcpMethodName(method)));
    // Float vertices: 1e-5 mm is a few ulps at 100 mm.
    EXPECT_LT(AngleDeg(r.target_from_source, kTruth), 1e-5);
    EXPECT_LT((r.target_from_source.translation() - kTruth.translation()).norm(), 1e-4);
    EXPECT_TRUE(r.reliable) << r.message;
    EXPECT_GT(r.fitness, 0.9);
  }
}

// Noise-free views sampled on different grids (half a pitch apart, as two scans are): the
// point-to-plane registration adds no bias beyond the chord error of the 0.4 mm sampling.
TEST(IcpTest, DifferentSamplingAddsNoBias) {
  const SurfaceMesh target = Sample(-20, -20, 40, 0.4, 0.0, Eigen::Isometry3d::Identity());
  const SurfaceMesh source = Sample(-15, -15, 35, 0.4, 0.5, kTruth.inverse());
  for (IcpMethod method : {IcpMethod::kPointToPlane, IcpMethod::kFiltered, IcpMethod::kColored}) {
    IcpOptions options;
    options.method = method;
    options.max_iterations = 200;
    const Registration r = RegisterIcp(source, target, Eigen::Isometry3d::Identity(), options);
    const double angle = AngleDeg(r.target_from_source, kTruth);
    const double shift = (r.target_from_source.translation() - kTruth.translation()).norm();
    std::printf("different sampling, %s: %.2e deg, %.2e mm, rmse %.2e mm\n",
                std::string(IcpMethodName(method)).c_str(),
                angle,
                shift,
                r.inlier_rmse_mm);
    SCOPED_TRACE(std::string(IcpMethodName(method)));
    // Geometric methods: the chord error of the sampling only. Coloured ICP also fits the
    // colour of a linearly interpolated texture sampled at 0.4 mm, whose error is the same
    // order as the chord error here.
    const double tolerance = method == IcpMethod::kColored ? 5e-3 : 1e-3;
    EXPECT_LT(angle, tolerance);
    EXPECT_LT(shift, tolerance);
    EXPECT_TRUE(r.reliable) << r.message;
  }
}

// A plane slides on itself under geometric ICP: the texture pins it. The plane z = 100 with
// the striped texture, the source shifted 0.6 mm in x and 0.4 mm in y.
TEST(IcpTest, ColoredIcpPinsAPlaneByItsTexture) {
  const auto plane = [](double offset_x, double offset_y) {
    SurfaceMesh cloud;
    for (double y = -15; y <= 15; y += 0.25) {
      for (double x = -15; x <= 15; x += 0.25) {
        cloud.vertices.emplace_back(static_cast<float>(x), static_cast<float>(y), 100.0f);
        cloud.normals.emplace_back(0.0f, 0.0f, -1.0f);
        cloud.colors.push_back(Colour(x + offset_x, y + offset_y));
      }
    }
    return cloud;
  };
  const SurfaceMesh target = plane(0.0, 0.0);
  // Source point (x, y) shows the target's colour at (x + 0.6, y + 0.4): truth moves by that.
  const SurfaceMesh source = plane(0.6, 0.4);
  IcpOptions options;
  options.max_iterations = 100;
  options.max_correspondence_mm = 1.0;
  const Registration geometric =
      RegisterIcp(source, target, Eigen::Isometry3d::Identity(), options);
  EXPECT_FALSE(geometric.reliable);  // the plane does not pin x, y and the rotation about z
  options.method = IcpMethod::kColored;
  const Registration colored = RegisterIcp(source, target, Eigen::Isometry3d::Identity(), options);
  const Eigen::Vector3d t = colored.target_from_source.translation();
  std::printf("coloured ICP on a textured plane: t = (%.4f, %.4f, %.4f) mm\n", t.x(), t.y(), t.z());
  // The texture's stripes are 1.3-1.7 mm wide: a tenth of that is a clear lock.
  EXPECT_NEAR(t.x(), 0.6, 0.02);
  EXPECT_NEAR(t.y(), 0.4, 0.02);
  SurfaceMesh grey = source;
  grey.colors.clear();
  EXPECT_THAT([&] { RegisterIcp(grey, target, Eigen::Isometry3d::Identity(), options); },
              ThrowsMessage<InvalidArgumentError>(
                  "registration: coloured ICP needs colours on both views (the source has none)"));
}

// With noise on the source (σ = 0.02 mm, 20 seeds) against an exact target (a reference
// model), the reported covariance describes the observed errors: the mean of eᵀ C⁻¹ e over
// the seeds (χ² with 6 degrees of freedom: mean 6, and the 20-seed mean spreads by ~0.8)
// lies in [3, 12]. (With a target as noisy as the source the errors come out ~2.6× the
// predicted σ: the covariance treats the target as exact, see pairwise.h.)
TEST(IcpTest, CovarianceMatchesTheObservedErrors) {
  double sum = 0.0;
  const int seeds = 20;
  for (int s = 0; s < seeds; ++s) {
    const SurfaceMesh target = Sample(-20, -20, 40, 0.5, 0.0, Eigen::Isometry3d::Identity());
    const SurfaceMesh source = Sample(-15, -15, 35, 0.5, 0.5, kTruth.inverse(), 0.02, 200 + s);
    IcpOptions options;
    options.max_iterations = 100;
    const Registration r = RegisterIcp(source, target, Eigen::Isometry3d::Identity(), options);
    // The error as a small correction about the target origin: truth = δ · estimate.
    const Eigen::Isometry3d delta = kTruth * r.target_from_source.inverse();
    Eigen::Matrix<double, 6, 1> e;
    const Eigen::AngleAxisd aa(delta.linear());
    e << aa.angle() * aa.axis(), delta.translation();
    sum += e.dot(r.covariance.ldlt().solve(e));
  }
  const double mean = sum / seeds;
  std::printf("mean normalised squared pose error: %.2f (χ² 6 dof: 6)\n", mean);
  EXPECT_GT(mean, 3.0);
  EXPECT_LT(mean, 12.0);
}

TEST(IcpTest, RobustKernelIgnoresGrossOutliers) {
  const SurfaceMesh target = Sample(-20, -20, 40, 0.4, 0.0, Eigen::Isometry3d::Identity());
  SurfaceMesh source = Sample(-15, -15, 35, 0.4, 0.5, kTruth.inverse());
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (Eigen::Vector3f& v : source.vertices) {
    if (u(rng) < 0.05f) v.z() += 0.8f;  // 5 % off the surface by 0.8 mm, within the gate
  }
  IcpOptions options;
  options.max_iterations = 200;
  options.refinement_stages = 0;  // the cut gate would leave the outliers out too
  const Registration plain = RegisterIcp(source, target, Eigen::Isometry3d::Identity(), options);
  options.kernel = RobustKernel::kTukey;
  options.kernel_scale_mm = 0.1;
  const Registration robust = RegisterIcp(source, target, Eigen::Isometry3d::Identity(), options);
  const double plain_shift = (plain.target_from_source.translation() - kTruth.translation()).norm();
  const double robust_shift =
      (robust.target_from_source.translation() - kTruth.translation()).norm();
  std::printf("5 %% outliers: L2 %.4f mm, Tukey %.6f mm\n", plain_shift, robust_shift);
  EXPECT_GT(plain_shift, 0.01);    // least squares is pulled by the outliers
  EXPECT_LT(robust_shift, 0.002);  // Tukey gives them no weight
  // The filtered variant's adaptive gate (3 robust σ of the residuals) drops them too, and so
  // does the coarse-to-fine cut of the gate.
  options.kernel = RobustKernel::kNone;
  options.refinement_stages = 3;
  const Registration staged = RegisterIcp(source, target, Eigen::Isometry3d::Identity(), options);
  EXPECT_LT((staged.target_from_source.translation() - kTruth.translation()).norm(), 0.002);
  options.method = IcpMethod::kFiltered;
  const Registration filtered = RegisterIcp(source, target, Eigen::Isometry3d::Identity(), options);
  const double filtered_shift =
      (filtered.target_from_source.translation() - kTruth.translation()).norm();
  std::printf(
      "5 %% outliers: filtered %.6f mm in %d iterations\n", filtered_shift, filtered.iterations);
  EXPECT_LT(filtered_shift, 0.002);
  EXPECT_TRUE(filtered.converged);
}

// The filtered variant's point tests: a crease (a roof ridge) has high surface variation at
// its points, which are left out; pairs whose normals disagree by more than the limit never
// form (the source's normals flipped: no pair, so the registration says so).
TEST(IcpTest, FilteredIcpRejectsCreasePointsAndIncompatibleNormals) {
  SurfaceMesh roof;
  for (double y = -10; y <= 10; y += 0.5) {
    for (double x = -10; x <= 10; x += 0.5) {
      const double z = 100.0 + std::abs(x) + 0.01 * y * y;
      roof.vertices.emplace_back(
          static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
      roof.normals.push_back(
          Eigen::Vector3d(x > 0 ? 1.0 : -1.0, 0.02 * y, -1.0).normalized().cast<float>());
    }
  }
  IcpOptions options;
  options.method = IcpMethod::kFiltered;
  const Registration r = RegisterIcp(roof, roof, Eigen::Isometry3d::Identity(), options);
  const long points = static_cast<long>(roof.vertices.size());
  // A 90° ridge: its column x = 0 and the two on each side, whose 20 neighbours (~1.2 mm)
  // straddle it, have a surface variation above 0.05 (about 3 of the 41 columns go); the
  // faces, planar, are kept.
  std::printf("crease: %ld of %ld points selected\n", r.selected_points, points);
  EXPECT_LE(r.selected_points, points - 2 * 41);
  EXPECT_GE(r.selected_points, points - 5 * 41);
  SurfaceMesh flipped = roof;
  for (Eigen::Vector3f& n : flipped.normals) n = -n;
  const Registration none = RegisterIcp(flipped, roof, Eigen::Isometry3d::Identity(), options);
  EXPECT_FALSE(none.reliable);
  EXPECT_EQ(none.correspondences, 0);
}

TEST(IcpTest, NoOverlapAndBadOptionsAreErrors) {
  const SurfaceMesh target = Sample(-20, -20, 40, 0.5, 0.0, Eigen::Isometry3d::Identity());
  const SurfaceMesh far = Sample(-20, -20, 40, 0.5, 0.0, Pose(0, 0, 0, Eigen::Vector3d(200, 0, 0)));
  EXPECT_THAT([&] { RegisterIcp(far, target, Eigen::Isometry3d::Identity()); },
              ThrowsMessage<InvalidArgumentError>(HasSubstr("registration: no overlap: 0 of ")));
  IcpOptions options;
  options.max_correspondence_mm = 0.0;
  EXPECT_THAT([&] { RegisterIcp(target, target, Eigen::Isometry3d::Identity(), options); },
              ThrowsMessage<InvalidArgumentError>(
                  "registration: max_correspondence_mm must be > 0, got 0.000000"));
  EXPECT_THAT([&] { RegisterIcp(SurfaceMesh{}, target, Eigen::Isometry3d::Identity()); },
              ThrowsMessage<InvalidArgumentError>("registration source: no vertices"));
  EXPECT_THAT([] { ParseIcpMethod("plane"); },
              ThrowsMessage<InvalidArgumentError>(
                  "unknown ICP method \"plane\" (expected one of point-to-point, point-to-plane, "
                  "colored, filtered)"));
  // Little overlap: flagged, not silent.
  const SurfaceMesh edge = Sample(19, -20, 40, 0.5, 0.0, Eigen::Isometry3d::Identity());
  const Registration r = RegisterIcp(edge, target, Eigen::Isometry3d::Identity());
  EXPECT_FALSE(r.reliable);
  EXPECT_THAT(r.message, HasSubstr("low fitness"));
}

TEST(LandmarkTest, RecoversThePoseAndRejectsDegenerateSets) {
  const std::vector<Eigen::Vector3d> source = {{0, 0, 0}, {10, 0, 0}, {0, 10, 0}, {3, 4, 12}};
  std::vector<Eigen::Vector3d> target;
  for (const Eigen::Vector3d& p : source) target.push_back(kTruth * p);
  double rms = 1.0;
  const Eigen::Isometry3d pose = AlignLandmarks(source, target, &rms);
  EXPECT_LT(AngleDeg(pose, kTruth), 1e-9);
  EXPECT_LT((pose.translation() - kTruth.translation()).norm(), 1e-9);
  EXPECT_LT(rms, 1e-9);
  const std::vector<Eigen::Vector3d> two(source.begin(), source.begin() + 2);
  EXPECT_THAT([&] { AlignLandmarks(two, two); },
              ThrowsMessage<InvalidArgumentError>(
                  "landmarks: 2 pairs; at least 3 non-collinear ones are needed"));
  const std::vector<Eigen::Vector3d> line = {{0, 0, 0}, {1, 1, 1}, {2, 2, 2}, {5, 5, 5}};
  EXPECT_THAT([&] { AlignLandmarks(line, target); },
              ThrowsMessage<InvalidArgumentError>(HasSubstr("the source points are collinear")));
  EXPECT_THAT([&] { AlignLandmarks(source, two); },
              ThrowsMessage<InvalidArgumentError>(
                  "landmarks: 4 source and 2 target points (one pair each)"));
}

}  // namespace
}  // namespace fringe
