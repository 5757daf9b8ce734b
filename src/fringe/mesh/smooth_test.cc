#include "fringe/mesh/smooth.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/mesh/mesh_test_util.h"
#include "fringe/mesh/topology.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <map>
#include <numbers>
#include <random>

namespace fringe {
namespace {

using HeightFn = std::function<double(double c, double r)>;

// ---------------------------------------------------------------------------------------------
// Fixtures.

// An n_cols × n_rows grid, vertex (c, r, height(c, r) + N(0, σ²)), pitch 1 mm, two triangles
// per cell split along the (+1, +1) diagonal: an interior vertex has the 6 neighbours
// (±1, 0), (0, ±1), ±(1, 1).
SurfaceMesh GridMesh(
    int n_cols, int n_rows, const HeightFn& height, double sigma, std::mt19937_64* rng) {
  std::normal_distribution<double> noise(0.0, sigma);
  SurfaceMesh mesh;
  for (int r = 0; r < n_rows; ++r) {
    for (int c = 0; c < n_cols; ++c) {
      const double z = height(c, r) + (sigma > 0.0 ? noise(*rng) : 0.0);
      mesh.vertices.emplace_back(c, r, static_cast<float>(z));
    }
  }
  for (int r = 0; r + 1 < n_rows; ++r) {
    for (int c = 0; c + 1 < n_cols; ++c) {
      const int a = r * n_cols + c;
      mesh.triangles.emplace_back(a, a + 1, a + n_cols + 1);
      mesh.triangles.emplace_back(a, a + n_cols + 1, a + n_cols);
    }
  }
  return mesh;
}

// The shared icosphere (mesh_test_util.h) of radius `radius` about the origin, each vertex
// with radial N(0, σ²) noise. Level 4: 2562 vertices, 5120 triangles, edges ≈ 0.066 R.
SurfaceMesh Icosphere(int level, double radius, double sigma, std::mt19937_64* rng) {
  std::vector<Eigen::Vector3d> unit;
  SurfaceMesh mesh = mesh_test::IcosphereMesh(1.0, level, Eigen::Vector3d::Zero(), &unit);
  std::normal_distribution<double> noise(0.0, sigma);
  for (std::size_t i = 0; i < unit.size(); ++i) {
    mesh.vertices[i] = (unit[i] * (radius + (sigma > 0.0 ? noise(*rng) : 0.0))).cast<float>();
  }
  return mesh;
}

double MeanRadius(const SurfaceMesh& mesh) {
  double sum = 0.0;
  for (const Eigen::Vector3f& p : mesh.vertices) sum += p.cast<double>().norm();
  return sum / static_cast<double>(mesh.vertices.size());
}

// Variance of z − height over the grid vertices at least `margin` from the border.
double InteriorVariance(
    const SurfaceMesh& mesh, int n_cols, int n_rows, int margin, const HeightFn& height) {
  double sum = 0.0, sum2 = 0.0;
  long count = 0;
  for (int r = margin; r < n_rows - margin; ++r) {
    for (int c = margin; c < n_cols - margin; ++c) {
      const double e = mesh.vertices[r * n_cols + c].z() - height(c, r);
      sum += e;
      sum2 += e * e;
      ++count;
    }
  }
  const double mean = sum / count;
  return sum2 / count - mean * mean;
}

// An organized map through a pinhole (f = 1000 px, centre of the image): pixel (c, r) holds the
// point at depth depth(c, r) + N(0, σ²) on its ray, so the noise lies along the ray.
struct DepthMap {
  cv::Mat xyz;
  cv::Mat valid;
};
constexpr double kFocalPx = 1000.0;

DepthMap MakeDepthMap(
    int cols, int rows, const HeightFn& depth, double sigma, std::mt19937_64* rng) {
  std::normal_distribution<double> noise(0.0, sigma);
  DepthMap map{cv::Mat(rows, cols, CV_32FC3), cv::Mat(rows, cols, CV_8UC1, cv::Scalar(1))};
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const double z = depth(c, r) + (sigma > 0.0 ? noise(*rng) : 0.0);
      map.xyz.at<cv::Vec3f>(r, c) = cv::Vec3f(static_cast<float>((c - cols / 2) / kFocalPx * z),
                                              static_cast<float>((r - rows / 2) / kFocalPx * z),
                                              static_cast<float>(z));
    }
  }
  return map;
}

double MapInteriorVariance(const cv::Mat& xyz, int margin, const HeightFn& depth) {
  double sum = 0.0, sum2 = 0.0;
  long count = 0;
  for (int r = margin; r < xyz.rows - margin; ++r) {
    for (int c = margin; c < xyz.cols - margin; ++c) {
      const double e = xyz.at<cv::Vec3f>(r, c)[2] - depth(c, r);
      sum += e;
      sum2 += e * e;
      ++count;
    }
  }
  const double mean = sum / count;
  return sum2 / count - mean * mean;
}

// Mean over the frequency square [0, 2π)² of f(ωx, ωy), by the periodic trapezoid rule on a
// 512² lattice: exact for trigonometric polynomials of degree < 512 (every transfer function
// power used here has degree ≤ 60).
double MeanOverFrequencies(const std::function<double(double, double)>& f) {
  constexpr int kN = 512;
  double sum = 0.0;
  for (int i = 0; i < kN; ++i) {
    for (int j = 0; j < kN; ++j) sum += f(2.0 * M_PI * i / kN, 2.0 * M_PI * j / kN);
  }
  return sum / (static_cast<double>(kN) * kN);
}

// The mean of the six grid neighbours as a filter: K(ω) = (cos ωx + cos ωy + cos(ωx + ωy)) / 3.
double RingMean(double wx, double wy) {
  return (std::cos(wx) + std::cos(wy) + std::cos(wx + wy)) / 3.0;
}

// 10–90 % rise, in columns, of a profile with a rising step (linear interpolation between
// samples; low and high levels from the outer quarters).
double RiseWidth(const std::vector<double>& profile) {
  const int n = static_cast<int>(profile.size());
  double low = 0.0, high = 0.0;
  for (int i = 0; i < n / 4; ++i) {
    low += profile[i] / (n / 4);
    high += profile[n - 1 - i] / (n / 4);
  }
  auto crossing = [&](double fraction) {
    const double level = low + fraction * (high - low);
    for (int i = 0; i + 1 < n; ++i) {
      if (profile[i] < level && profile[i + 1] >= level) {
        return i + (level - profile[i]) / (profile[i + 1] - profile[i]);
      }
    }
    return std::nan("");
  };
  return crossing(0.9) - crossing(0.1);
}

SmoothOptions WithMethod(SmoothMethod method) {
  SmoothOptions options;
  options.method = method;
  return options;
}

std::vector<SmoothMethod> MeshMethods() {
  std::vector<SmoothMethod> out;
  for (SmoothMethod m : AllSmoothMethods()) {
    if (!IsDepthMapMethod(m)) out.push_back(m);
  }
  return out;
}

std::vector<SmoothMethod> DepthMapMethods() {
  std::vector<SmoothMethod> out;
  for (SmoothMethod m : AllSmoothMethods()) {
    if (IsDepthMapMethod(m)) out.push_back(m);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Names.

TEST(SmoothNamesTest, EveryMethodRoundTripsThroughItsName) {
  EXPECT_EQ(AllSmoothMethods().size(), 11u);
  for (SmoothMethod m : AllSmoothMethods()) {
    EXPECT_EQ(ParseSmoothMethod(SmoothMethodName(m)), m) << SmoothMethodName(m);
  }
  EXPECT_EQ(SmoothMethodName(SmoothMethod::kCurvatureFlow), "curvature-flow");
  EXPECT_EQ(MeshMethods().size(), 8u);
  EXPECT_EQ(DepthMapMethods().size(), 3u);
  EXPECT_THROW_MSG(ParseSmoothMethod("gauss"),
                   InvalidArgumentError,
                   "unknown smoothing method \"gauss\" (expected one of laplacian, hc, "
                   "curvature-flow, taubin, normal-mean, normal-median, fairing, bilateral, "
                   "depth-mean, depth-median, susan)");
}

// ---------------------------------------------------------------------------------------------
// Noise laws on the grid mesh and the organized map.

// The sampling error of a variance from N samples of a smoothed field with autocorrelation ρ is
// ≈ sqrt(2 Σρ² / N). The strongest smoothing here (laplacian ×10, box r = 2 ×3) has a
// Gaussian-like kernel of variance s² ≤ 6 px², so Σρ² ≈ 2π s² ≤ 38; the multi-pass laws run on
// 600² grids (N ≈ 330 000): ≤ 1.5 %, and 4 % is ≥ 2.7 standard errors (one pass: Σρ² < 2).
constexpr double kNoiseLawTolerance = 0.04;

TEST(SmoothNoiseLawTest,
     LaplacianOneIterationScalesVarianceByOneMinusLambdaSquaredPlusLambdaSquaredOverM) {
  std::mt19937_64 rng = testing::TestRng();
  const HeightFn flat = [](double, double) { return 0.0; };
  const int n = 300;
  const double sigma = 0.1;
  for (double lambda : {0.5, 0.8}) {
    SurfaceMesh mesh = GridMesh(n, n, flat, sigma, &rng);
    const double before = InteriorVariance(mesh, n, n, 2, flat);
    SmoothOptions options = WithMethod(SmoothMethod::kLaplacian);
    options.iterations = 1;
    options.lambda = lambda;
    SmoothMesh(&mesh, options);
    const double ratio = InteriorVariance(mesh, n, n, 2, flat) / before;
    const double expected = (1 - lambda) * (1 - lambda) + lambda * lambda / 6.0;  // m = 6
    std::printf(
        "laplacian λ=%.1f, 1 iteration: variance ratio %.5f, law %.5f\n", lambda, ratio, expected);
    EXPECT_NEAR(ratio / expected, 1.0, kNoiseLawTolerance) << "lambda " << lambda;
  }
}

TEST(SmoothNoiseLawTest, LaplacianAndTaubinIterationsFollowTheirTransferFunctions) {
  std::mt19937_64 rng = testing::TestRng();
  const HeightFn flat = [](double, double) { return 0.0; };
  const int n = 600;
  const double sigma = 0.1;
  const int iterations = 10;
  for (SmoothMethod method : {SmoothMethod::kLaplacian, SmoothMethod::kTaubin}) {
    SmoothOptions options = WithMethod(method);
    options.iterations = iterations;
    const double lambda = options.lambda, mu = options.mu;
    const bool taubin = method == SmoothMethod::kTaubin;
    // The filter's footprint grows by one vertex per pass: measure beyond it.
    const int margin = (taubin ? 2 : 1) * iterations + 1;
    SurfaceMesh mesh = GridMesh(n, n, flat, sigma, &rng);
    const double before = InteriorVariance(mesh, n, n, margin, flat);
    SmoothMesh(&mesh, options);
    const double ratio = InteriorVariance(mesh, n, n, margin, flat) / before;
    const double expected = MeanOverFrequencies([&](double wx, double wy) {
      const double k = 1.0 - RingMean(wx, wy);
      const double h = (1.0 - lambda * k) * (taubin ? 1.0 - mu * k : 1.0);
      return std::pow(h, 2 * iterations);
    });
    std::printf("%s, %d iterations: variance ratio %.5f, transfer-function law %.5f\n",
                SmoothMethodName(method).data(),
                iterations,
                ratio,
                expected);
    EXPECT_NEAR(ratio / expected, 1.0, kNoiseLawTolerance) << SmoothMethodName(method);
  }
}

TEST(SmoothNoiseLawTest, DepthMeanScalesVarianceByOneOverWindowAndFollowsItsTransferFunction) {
  std::mt19937_64 rng = testing::TestRng();
  const HeightFn plane = [](double, double) { return 500.0; };
  const double sigma = 0.1;
  for (int radius : {1, 2}) {
    for (int iterations : {1, 3}) {
      DepthMap map = MakeDepthMap(600, 600, plane, sigma, &rng);
      const int margin = radius * iterations + 1;
      const double before = MapInteriorVariance(map.xyz, margin, plane);
      SmoothOptions options = WithMethod(SmoothMethod::kDepthMean);
      options.radius_px = radius;
      options.iterations = iterations;
      SmoothDepthMap(&map.xyz, map.valid, options);
      const double ratio = MapInteriorVariance(map.xyz, margin, plane) / before;
      // Box transfer D(ω) = (1 + 2 Σ_k cos kω) / (2r + 1) per axis; one pass gives 1/m.
      const double expected = MeanOverFrequencies([&](double wx, double wy) {
        auto box = [&](double w) {
          double s = 1.0;
          for (int k = 1; k <= radius; ++k) s += 2.0 * std::cos(k * w);
          return s / (2 * radius + 1);
        };
        return std::pow(box(wx) * box(wy), 2 * iterations);
      });
      if (iterations == 1) {
        const double m = (2.0 * radius + 1) * (2.0 * radius + 1);
        EXPECT_NEAR(expected * m, 1.0, 1e-9);
      }
      std::printf("depth-mean r=%d, %d iteration(s): variance ratio %.5f, law %.5f\n",
                  radius,
                  iterations,
                  ratio,
                  expected);
      EXPECT_NEAR(ratio / expected, 1.0, kNoiseLawTolerance)
          << "radius " << radius << ", iterations " << iterations;
    }
  }
}

// Variance of the median of m = 2k + 1 independent N(0, 1) samples, from the density of the
// middle order statistic m!/(k!)² Φ^k (1 − Φ)^k φ, Simpson's rule on [−6, 6].
double MedianVariance(int m) {
  const int k = (m - 1) / 2;
  const double log_c = std::lgamma(m + 1.0) - 2.0 * std::lgamma(k + 1.0);
  constexpr int kSteps = 4000;
  const double h = 12.0 / kSteps;
  double sum = 0.0;
  for (int i = 0; i <= kSteps; ++i) {
    const double x = -6.0 + i * h;
    const double cdf = 0.5 * std::erfc(-x / std::sqrt(2.0));
    const double log_f =
        log_c + k * std::log(cdf) + k * std::log1p(-cdf) - 0.5 * x * x - 0.5 * std::log(2.0 * M_PI);
    const double w = (i == 0 || i == kSteps) ? 1.0 : (i % 2 == 1 ? 4.0 : 2.0);
    sum += w * x * x * std::exp(log_f);
  }
  return sum * h / 3.0;
}

TEST(SmoothNoiseLawTest, DepthMedianScalesVarianceByPiOverTwoM) {
  std::mt19937_64 rng = testing::TestRng();
  const HeightFn plane = [](double, double) { return 500.0; };
  const double sigma = 0.1;
  for (int radius : {2, 3}) {
    const int m = (2 * radius + 1) * (2 * radius + 1);
    DepthMap map = MakeDepthMap(400, 400, plane, sigma, &rng);
    const double before = MapInteriorVariance(map.xyz, radius + 1, plane);
    SmoothOptions options = WithMethod(SmoothMethod::kDepthMedian);
    options.radius_px = radius;
    options.iterations = 1;
    SmoothDepthMap(&map.xyz, map.valid, options);
    const double ratio = MapInteriorVariance(map.xyz, radius + 1, plane) / before;
    const double asymptote = M_PI / (2.0 * m);
    const double exact = MedianVariance(m);
    std::printf("depth-median r=%d (m=%d): variance ratio %.5f, exact %.5f, π/(2m) %.5f\n",
                radius,
                m,
                ratio,
                exact,
                asymptote);
    // Medians of overlapping windows are correlated over (4r + 1)² pixels (Σρ² ≈ 22 for r =
    // 3): the sampling error is ≈ 2 %, so 6 % against the exact order-statistic variance. The
    // asymptote π/(2m) lies above the exact value by 1.7 % at m = 25 and 0.9 % at m = 49
    // (MedianVariance): 8 % against it.
    EXPECT_NEAR(ratio / exact, 1.0, 0.06) << "radius " << radius;
    EXPECT_NEAR(ratio / asymptote, 1.0, 0.08) << "radius " << radius;
  }
}

// ---------------------------------------------------------------------------------------------
// Shape laws on a sphere.

constexpr double kSphereRadius = 10.0;

TEST(SmoothShapeTest, LaplacianShrinksASphereAtTheUmbrellaRate) {
  std::mt19937_64 rng = testing::TestRng();
  SurfaceMesh sphere = Icosphere(4, kSphereRadius, 0.0, &rng);
  // To first order a vertex p with neighbours q_j (|p| = |q_j| = R) moves inwards by
  // λ mean_j |q_j − p|² / (2R) per pass (p·(q − p) = −|q − p|²/2): R_n = R0 (1 − λκ)^n,
  // κ = mean over vertices of mean_j |q_j − p|² / (2 R0²).
  const VertexNeighbours ring = BuildVertexNeighbours(sphere);
  double kappa = 0.0;
  for (int v = 0; v < static_cast<int>(sphere.VertexCount()); ++v) {
    double sum = 0.0;
    for (int j : ring.Of(v)) sum += (sphere.vertices[j] - sphere.vertices[v]).squaredNorm();
    kappa += sum / ring.Of(v).size() / (2.0 * kSphereRadius * kSphereRadius);
  }
  kappa /= static_cast<double>(sphere.VertexCount());
  SmoothOptions options = WithMethod(SmoothMethod::kLaplacian);
  const double r0 = MeanRadius(sphere);
  SmoothMesh(&sphere, options);
  const double shrink = r0 - MeanRadius(sphere);
  const double predicted = r0 * (1.0 - std::pow(1.0 - options.lambda * kappa, options.iterations));
  std::printf("laplacian, sphere R=10: shrink %.5f mm after %d iterations, first-order rate %.5f\n",
              shrink,
              options.iterations,
              predicted);
  // Second-order terms (tangential drift, λ²|t|²/2R) are below 1 % of the shrink here; the
  // valence-5 vertices' extra drift makes it ≈ 2 %: 5 %.
  EXPECT_NEAR(shrink / predicted, 1.0, 0.05);

  // On a noisy sphere the shrink is of the order of the noise or more.
  const double sigma = 0.1;
  SurfaceMesh noisy = Icosphere(4, kSphereRadius, sigma, &rng);
  const double noisy_r0 = MeanRadius(noisy);
  SmoothMesh(&noisy, options);
  std::printf("laplacian, noisy sphere: |ΔR| = %.5f mm = %.2f σ\n",
              std::abs(MeanRadius(noisy) - noisy_r0),
              std::abs(MeanRadius(noisy) - noisy_r0) / sigma);
  EXPECT_GT(noisy_r0 - MeanRadius(noisy), 0.8 * predicted);
  EXPECT_GT(noisy_r0 - MeanRadius(noisy), sigma);
}

// Taubin's λ|μ pass scales the sphere's low-frequency shape by (1 − λκ)(1 − μκ) ≈ 1 + 0.03 κ
// (κ ≈ 2.2e-3 at level 4): it grows by ≈ +0.0066 mm in 10 iterations, within 0.1 σ = 0.01 mm.
TEST(SmoothShapeTest, TaubinAndHcKeepTheRadiusOfANoisySphere) {
  std::mt19937_64 rng = testing::TestRng();
  const double sigma = 0.1;
  for (SmoothMethod method : {SmoothMethod::kTaubin, SmoothMethod::kHc}) {
    SurfaceMesh sphere = Icosphere(4, kSphereRadius, sigma, &rng);
    double before = 0.0;
    for (const Eigen::Vector3f& p : sphere.vertices) {
      before += std::pow(p.cast<double>().norm() - kSphereRadius, 2);
    }
    SmoothMesh(&sphere, WithMethod(method));
    double after = 0.0;
    for (const Eigen::Vector3f& p : sphere.vertices) {
      after += std::pow(p.cast<double>().norm() - kSphereRadius, 2);
    }
    const double delta = MeanRadius(sphere) - kSphereRadius;
    std::printf("%s, noisy sphere: ΔR = %+.5f mm = %+.3f σ, radial rms %.4f -> %.4f mm\n",
                SmoothMethodName(method).data(),
                delta,
                delta / sigma,
                std::sqrt(before / sphere.VertexCount()),
                std::sqrt(after / sphere.VertexCount()));
    EXPECT_LE(std::abs(delta), 0.1 * sigma) << SmoothMethodName(method);
    EXPECT_LT(after, 0.5 * before) << SmoothMethodName(method);  // and it did smooth
  }
}

TEST(SmoothShapeTest, CurvatureFlowShrinksASphereAsMeanCurvatureFlow) {
  std::mt19937_64 rng = testing::TestRng();
  SurfaceMesh sphere = Icosphere(4, kSphereRadius, 0.0, &rng);
  SmoothOptions options = WithMethod(SmoothMethod::kCurvatureFlow);
  options.flow_step_mm2 = 0.5;
  options.iterations = 10;
  SmoothMesh(&sphere, options);
  // dX/dt = ΔX = −(2/R) n: R² = R0² − 4t. Implicit Euler on a sphere, whose operator scales as
  // 1/R_k², gives R_{k+1} = R_k³ / (R_k² + 2 dt): the step the solver takes.
  const double t = options.iterations * options.flow_step_mm2;
  const double continuous = std::sqrt(kSphereRadius * kSphereRadius - 4.0 * t);
  double implicit = kSphereRadius;
  for (int k = 0; k < options.iterations; ++k) {
    implicit = std::pow(implicit, 3) / (implicit * implicit + 2.0 * options.flow_step_mm2);
  }
  const double measured = MeanRadius(sphere);
  std::printf("curvature-flow, t = %.1f mm²: R = %.5f mm; implicit Euler %.5f, R0² − 4t law %.5f\n",
              t,
              measured,
              implicit,
              continuous);
  // The cotangent operator on a level-4 icosphere (edges 0.066 R) is exact to O(h²/R²) ≈ 0.5 %
  // in curvature: R² − R0² is within 1 % of the implicit prediction.
  const double r0_2 = kSphereRadius * kSphereRadius;
  EXPECT_NEAR((r0_2 - measured * measured) / (r0_2 - implicit * implicit), 1.0, 0.01);
  // The implicit step itself differs from the continuous flow by O(dt/R²) ≈ 1 % per step.
  EXPECT_NEAR((r0_2 - measured * measured) / (4.0 * t), 1.0, 0.03);
  for (const Eigen::Vector3f& p : sphere.vertices) {
    ASSERT_NEAR(p.norm(), measured, 0.01 * measured);  // and it stays a sphere
  }
}

// ---------------------------------------------------------------------------------------------
// Edges.

constexpr double kStepMm = 2.0;
constexpr int kStepColumn = 40;
// A rise of more than 2 columns is a blurred step (the noise-free step rises in 0.8).
constexpr double kSharpRiseColumns = 2.0;

TEST(SmoothEdgeTest, MedianBilateralAndSusanKeepAStepLaplacianBlursIt) {
  std::mt19937_64 rng = testing::TestRng();
  const double sigma = 0.1;
  const int cols = 80, rows = 60, margin = 12;
  const HeightFn step = [](double c, double) { return c >= kStepColumn ? kStepMm : 0.0; };
  for (SmoothMethod method : {SmoothMethod::kBilateral, SmoothMethod::kLaplacian}) {
    SurfaceMesh mesh = GridMesh(cols, rows, step, sigma, &rng);
    SmoothMesh(&mesh, WithMethod(method));
    std::vector<double> profile(cols, 0.0);
    for (int r = margin; r < rows - margin; ++r) {
      for (int c = 0; c < cols; ++c) profile[c] += mesh.vertices[r * cols + c].z();
    }
    const double rise = RiseWidth(profile);
    std::printf(
        "%s on a 2 mm step: 10-90%% rise %.2f columns\n", SmoothMethodName(method).data(), rise);
    if (method == SmoothMethod::kLaplacian) {
      EXPECT_GT(rise, kSharpRiseColumns);
    } else {
      EXPECT_LE(rise, kSharpRiseColumns) << SmoothMethodName(method);
    }
  }
  const HeightFn depth_step = [&](double c, double r) { return 500.0 + step(c, r); };
  for (SmoothMethod method :
       {SmoothMethod::kDepthMedian, SmoothMethod::kSusan, SmoothMethod::kDepthMean}) {
    DepthMap map = MakeDepthMap(cols, rows, depth_step, sigma, &rng);
    SmoothDepthMap(&map.xyz, map.valid, WithMethod(method));
    std::vector<double> profile(cols, 0.0);
    for (int r = margin; r < rows - margin; ++r) {
      for (int c = 0; c < cols; ++c) profile[c] += map.xyz.at<cv::Vec3f>(r, c)[2];
    }
    const double rise = RiseWidth(profile);
    std::printf(
        "%s on a 2 mm step: 10-90%% rise %.2f pixels\n", SmoothMethodName(method).data(), rise);
    if (method == SmoothMethod::kDepthMean) {
      EXPECT_GT(rise, kSharpRiseColumns);  // the contrast: a plain mean blurs it
    } else {
      EXPECT_LE(rise, kSharpRiseColumns) << SmoothMethodName(method);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Property suites over every method.

// A tilted plane z = 0.2 x − 0.1 y + 5 and the signed distance of a point to it.
double TiltedPlane(double c, double r) { return 0.2 * c - 0.1 * r + 5.0; }
double PlaneDistance(const Eigen::Vector3f& p) {
  return (p.z() - TiltedPlane(p.x(), p.y())) / std::sqrt(1.0 + 0.04 + 0.01);
}

TEST(SmoothPropertyTest, EveryMeshMethodReducesNoiseOnAPlaneAndLeavesAnExactPlane) {
  std::mt19937_64 rng = testing::TestRng();
  const int n = 50, margin = 4;
  for (SmoothMethod method : MeshMethods()) {
    SCOPED_TRACE(SmoothMethodName(method).data());
    auto interior_rms = [&](const SurfaceMesh& mesh) {
      double sum2 = 0.0;
      long count = 0;
      for (int r = margin; r < n - margin; ++r) {
        for (int c = margin; c < n - margin; ++c) {
          sum2 += std::pow(PlaneDistance(mesh.vertices[r * n + c]), 2);
          ++count;
        }
      }
      return std::sqrt(sum2 / count);
    };
    SurfaceMesh noisy = GridMesh(n, n, TiltedPlane, 0.05, &rng);
    const double before = interior_rms(noisy);
    const SmoothSummary summary = SmoothMesh(&noisy, WithMethod(method));
    const double after = interior_rms(noisy);
    std::printf("%-14s noisy plane: rms %.4f -> %.4f mm (%.1f ms)\n",
                SmoothMethodName(method).data(),
                before,
                after,
                summary.time_ms);
    EXPECT_LT(after, 0.7 * before);
    EXPECT_EQ(summary.iterations, 10);
    EXPECT_GT(summary.mean_displacement_mm, 0.0);
    EXPECT_GE(summary.max_displacement_mm, summary.mean_displacement_mm);

    // A noise-free plane stays that plane (float rounding of coordinates ≤ 15 mm: ~1e-6 mm).
    SurfaceMesh exact = GridMesh(n, n, TiltedPlane, 0.0, &rng);
    SmoothMesh(&exact, WithMethod(method));
    double worst = 0.0;
    for (const Eigen::Vector3f& p : exact.vertices)
      worst = std::max(worst, std::abs(PlaneDistance(p)));
    EXPECT_LE(worst, 1e-5);
  }
}

TEST(SmoothPropertyTest, EveryDepthMapMethodReducesNoiseAndLeavesAnExactPlane) {
  std::mt19937_64 rng = testing::TestRng();
  const HeightFn plane = [](double, double) { return 500.0; };
  for (SmoothMethod method : DepthMapMethods()) {
    SCOPED_TRACE(SmoothMethodName(method).data());
    DepthMap noisy = MakeDepthMap(120, 100, plane, 0.1, &rng);
    const double before = MapInteriorVariance(noisy.xyz, 3, plane);
    const SmoothSummary summary = SmoothDepthMap(&noisy.xyz, noisy.valid, WithMethod(method));
    const double after = MapInteriorVariance(noisy.xyz, 3, plane);
    std::printf("%-14s noisy map: rms %.4f -> %.4f mm (%.1f ms)\n",
                SmoothMethodName(method).data(),
                std::sqrt(before),
                std::sqrt(after),
                summary.time_ms);
    EXPECT_LT(after, 0.5 * before);

    // Pixels stay on their rays: x/z and y/z unchanged.
    DepthMap reference = MakeDepthMap(120, 100, plane, 0.0, &rng);
    for (int r = 0; r < 100; r += 7) {
      for (int c = 0; c < 120; c += 7) {
        const cv::Vec3f p = noisy.xyz.at<cv::Vec3f>(r, c);
        const cv::Vec3f q = reference.xyz.at<cv::Vec3f>(r, c);
        ASSERT_NEAR(p[0] / p[2], q[0] / q[2], 1e-6);
        ASSERT_NEAR(p[1] / p[2], q[1] / q[2], 1e-6);
      }
    }

    // A noise-free fronto-parallel plane stays; an invalid pixel holding an outlier and a NaN
    // pixel are neither moved nor read.
    DepthMap exact = MakeDepthMap(60, 50, plane, 0.0, &rng);
    exact.xyz.at<cv::Vec3f>(20, 30) = cv::Vec3f(1, 2, 900);
    exact.valid.at<std::uint8_t>(20, 30) = 0;
    exact.xyz.at<cv::Vec3f>(10, 10) = cv::Vec3f(NAN, NAN, NAN);
    const cv::Mat before_exact = exact.xyz.clone();
    SmoothDepthMap(&exact.xyz, exact.valid, WithMethod(method));
    double worst = 0.0;
    for (int r = 0; r < 50; ++r) {
      for (int c = 0; c < 60; ++c) {
        if ((r == 20 && c == 30) || (r == 10 && c == 10)) continue;
        worst = std::max(
            worst, cv::norm(exact.xyz.at<cv::Vec3f>(r, c) - before_exact.at<cv::Vec3f>(r, c)));
      }
    }
    EXPECT_LE(worst, 1e-5);
    EXPECT_EQ(exact.xyz.at<cv::Vec3f>(20, 30), cv::Vec3f(1, 2, 900));
    EXPECT_TRUE(std::isnan(exact.xyz.at<cv::Vec3f>(10, 10)[2]));
  }
}

TEST(SmoothPropertyTest, KeepBoundaryLeavesBoundaryVerticesAndAttributesStay) {
  std::mt19937_64 rng = testing::TestRng();
  const int n = 20;
  for (SmoothMethod method : MeshMethods()) {
    SCOPED_TRACE(SmoothMethodName(method).data());
    SurfaceMesh mesh = GridMesh(n, n, TiltedPlane, 0.05, &rng);
    mesh.quality.assign(mesh.VertexCount(), 7.0f);
    mesh.colors.assign(mesh.VertexCount(), Rgb8(1, 2, 3));
    ComputeVertexNormals(&mesh);
    const SurfaceMesh before = mesh;
    SmoothOptions options = WithMethod(method);
    options.keep_boundary = true;
    SmoothMesh(&mesh, options);
    for (int r = 0; r < n; ++r) {
      for (int c = 0; c < n; ++c) {
        if (r != 0 && c != 0 && r != n - 1 && c != n - 1) continue;
        ASSERT_EQ(mesh.vertices[r * n + c], before.vertices[r * n + c]) << r << ", " << c;
      }
    }
    EXPECT_EQ(mesh.triangles, before.triangles);
    EXPECT_EQ(mesh.quality, before.quality);
    EXPECT_EQ(mesh.colors, before.colors);
    // Normals were recomputed from the smoothed vertices.
    SurfaceMesh recomputed = mesh;
    ComputeVertexNormals(&recomputed);
    EXPECT_EQ(mesh.normals, recomputed.normals);
    EXPECT_NE(mesh.normals, before.normals);
  }
}

TEST(SmoothPropertyTest, ProgressReportsEveryMethod) {
  std::mt19937_64 rng = testing::TestRng();
  for (SmoothMethod method : AllSmoothMethods()) {
    double last = -1.0;
    std::string stage;
    auto callback = [&](std::string_view s, double fraction) {
      stage = s;
      last = fraction;
    };
    if (IsDepthMapMethod(method)) {
      DepthMap map = MakeDepthMap(
          30, 20, [](double, double) { return 500.0; }, 0.1, &rng);
      SmoothDepthMap(&map.xyz, map.valid, WithMethod(method), callback);
    } else {
      SurfaceMesh mesh = GridMesh(10, 10, TiltedPlane, 0.05, &rng);
      SmoothMesh(&mesh, WithMethod(method), callback);
    }
    EXPECT_EQ(last, 1.0);
    EXPECT_EQ(stage, "smoothing (" + std::string(SmoothMethodName(method)) + ")");
  }
}

// ---------------------------------------------------------------------------------------------
// Bad input.

TEST(SmoothBadInputTest, EachInvalidOptionNamesItself) {
  struct Case {
    std::function<void(SmoothOptions*)> set;
    std::string message;
  };
  const std::vector<Case> cases = {
      {[](SmoothOptions* o) { o->iterations = 0; }, "iterations must be >= 1 (got 0)"},
      {[](SmoothOptions* o) { o->lambda = 0.0; }, "lambda must be in (0, 1] (got 0)"},
      {[](SmoothOptions* o) { o->lambda = 1.5; }, "lambda must be in (0, 1] (got 1.5)"},
      {[](SmoothOptions* o) { o->mu = -0.4; }, "mu must be < -lambda (got mu -0.4, lambda 0.5)"},
      {[](SmoothOptions* o) { o->hc_alpha = 1.5; }, "hc_alpha must be in [0, 1] (got 1.5)"},
      {[](SmoothOptions* o) { o->hc_beta = -0.1; }, "hc_beta must be in [0, 1] (got -0.1)"},
      {[](SmoothOptions* o) { o->flow_step_mm2 = -1.0; },
       "flow_step_mm2 must be finite and >= 0 (got -1)"},
      {[](SmoothOptions* o) { o->normal_threshold = 1.0; },
       "normal_threshold must be in [-1, 1) (got 1)"},
      {[](SmoothOptions* o) { o->vertex_iterations = 0; },
       "vertex_iterations must be >= 1 (got 0)"},
      {[](SmoothOptions* o) { o->sigma_c_mm = -1.0; },
       "sigma_c_mm must be finite and >= 0 (got -1)"},
      {[](SmoothOptions* o) { o->sigma_s_mm = NAN; },
       "sigma_s_mm must be finite and >= 0 (got nan)"},
      {[](SmoothOptions* o) { o->radius_px = 0; }, "radius_px must be in [1, 50] (got 0)"},
      {[](SmoothOptions* o) { o->susan_t_mm = -2.0; },
       "susan_t_mm must be finite and >= 0 (got -2)"},
      {[](SmoothOptions* o) { o->susan_sigma_px = 0.0; },
       "susan_sigma_px must be finite and > 0 (got 0)"},
  };
  std::mt19937_64 rng = testing::TestRng();
  SurfaceMesh mesh = GridMesh(5, 5, TiltedPlane, 0.0, &rng);
  DepthMap map = MakeDepthMap(
      5, 5, [](double, double) { return 500.0; }, 0.0, &rng);
  std::string why;
  EXPECT_TRUE(SmoothOptions().IsValid(&why)) << why;
  for (const Case& c : cases) {
    SmoothOptions options;
    c.set(&options);
    EXPECT_FALSE(options.IsValid(&why));
    EXPECT_EQ(why, c.message);
    EXPECT_THROW_MSG(
        SmoothMesh(&mesh, options), InvalidArgumentError, "smoothing options: " + c.message);
    options.method = SmoothMethod::kSusan;
    if (c.message.starts_with("mu ")) {
      EXPECT_TRUE(options.IsValid(&why)) << "mu is checked for taubin only: " << why;
      continue;
    }
    EXPECT_THROW_MSG(SmoothDepthMap(&map.xyz, map.valid, options),
                     InvalidArgumentError,
                     "smoothing options: " + c.message);
  }
}

TEST(SmoothBadInputTest, WrongGeometryForTheMethodIsRefused) {
  std::mt19937_64 rng = testing::TestRng();
  SurfaceMesh cloud = GridMesh(5, 5, TiltedPlane, 0.0, &rng);
  cloud.triangles.clear();
  EXPECT_THROW_MSG(SmoothMesh(&cloud, SmoothOptions()),
                   InvalidArgumentError,
                   "taubin smoothing needs triangles; this is a point cloud");
  SurfaceMesh mesh = GridMesh(5, 5, TiltedPlane, 0.0, &rng);
  EXPECT_THROW_MSG(SmoothMesh(&mesh, WithMethod(SmoothMethod::kDepthMedian)),
                   InvalidArgumentError,
                   "depth-median is a depth-map method; use SmoothDepthMap");
  SurfaceMesh empty;
  EXPECT_THROW_MSG(SmoothMesh(&empty, SmoothOptions()), InvalidArgumentError, "mesh: no vertices");
  mesh.triangles.emplace_back(0, 1, 99);
  EXPECT_THROW_MSG(SmoothMesh(&mesh, SmoothOptions()),
                   InvalidArgumentError,
                   "mesh: triangles[32]: index 99 >= 25 vertices");

  DepthMap map = MakeDepthMap(
      10, 8, [](double, double) { return 500.0; }, 0.0, &rng);
  EXPECT_THROW_MSG(SmoothDepthMap(&map.xyz, map.valid, WithMethod(SmoothMethod::kLaplacian)),
                   InvalidArgumentError,
                   "laplacian is a mesh method; use SmoothMesh");
  const SmoothOptions median = WithMethod(SmoothMethod::kDepthMedian);
  cv::Mat nothing;
  EXPECT_THROW_MSG(
      SmoothDepthMap(&nothing, map.valid, median), InvalidArgumentError, "xyz: empty map");
  cv::Mat depth_only(8, 10, CV_32FC1, cv::Scalar(500));
  EXPECT_THROW_MSG(SmoothDepthMap(&depth_only, map.valid, median),
                   InvalidArgumentError,
                   "xyz: expected CV_32FC3, got CV_32FC1");
  cv::Mat float_mask(8, 10, CV_32FC1, cv::Scalar(1));
  EXPECT_THROW_MSG(SmoothDepthMap(&map.xyz, float_mask, median),
                   InvalidArgumentError,
                   "valid: expected CV_8UC1, got CV_32FC1");
  cv::Mat small_mask(9, 10, CV_8UC1, cv::Scalar(1));
  EXPECT_THROW_MSG(SmoothDepthMap(&map.xyz, small_mask, median),
                   InvalidArgumentError,
                   "valid: 10x9 for a 10x8 map");
}

}  // namespace
}  // namespace fringe
