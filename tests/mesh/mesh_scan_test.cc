// The mesh module on virtual-scanner scans: the smoothers' noise and shape laws, edge
// sharpness, outlier recall, and a 360° Poisson surface, against the scenes' exact geometry.
#include "fringe/eval/fit.h"
#include "fringe/mesh/operations.h"
#include "fringe/mesh/organized.h"
#include "fringe/mesh/outliers.h"
#include "fringe/mesh/smooth.h"
#include "fringe/mesh/topology.h"
#include "fringe/pattern/pattern_set.h"
#include "fringe/pipeline/reconstruct.h"
#include "fringe/sim/scene.h"
#include "fringe/sim/simulator.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <string>

namespace fringe {
namespace {

struct ScanMap {
  OrganizedMap map;
  GroundTruth truth;
};

// A 4-step × {1, 8, 64} scan of a built-in scene at `width` pixels, Gaussian noise σ DN.
ScanMap ScanScene(Scene scene, int width, double sigma_dn, std::uint64_t seed = 1) {
  scene = WithCameraWidth(scene, width);
  scene.sensor.noise_sigma_dn = sigma_dn;
  scene.sensor.seed = seed;
  PatternSetOptions set;
  set.periods = {1, 8, 64};
  set.steps = 4;
  const std::vector<PatternSpec> patterns = MakePatternSet(set);
  const Simulation sim = Simulate(scene, patterns);
  const Reconstructor reconstructor(scene.calibration, patterns);
  Reconstruction r;
  reconstructor.Reconstruct(sim.images, &r);
  ScanMap out;
  out.map.xyz = r.xyz.clone();
  out.map.valid = r.valid.clone();
  out.truth = sim.truth;
  return out;
}

// Pixels at least `margin` pixels from any unusable pixel and on object `id` (0 = any).
cv::Mat Interior(const ScanMap& scan, int margin, int id) {
  cv::Mat usable = UsablePixels(scan.map);
  if (id > 0) usable &= (scan.truth.object_id == id);
  cv::Mat distance;
  cv::distanceTransform(usable, distance, cv::DIST_L2, 3);
  return distance > margin;
}

std::vector<Eigen::Vector3d> VerticesIn(const SurfaceMesh& mesh, const cv::Mat& mask) {
  std::vector<Eigen::Vector3d> points;
  for (std::size_t v = 0; v < mesh.VertexCount(); ++v) {
    const Eigen::Vector2i px = mesh.pixels[v];
    if (mask.at<std::uint8_t>(px.y(), px.x()) != 0)
      points.push_back(mesh.vertices[v].cast<double>());
  }
  return points;
}

std::vector<Eigen::Vector3d> MapPointsIn(const cv::Mat& xyz, const cv::Mat& mask) {
  std::vector<Eigen::Vector3d> points;
  for (int r = 0; r < xyz.rows; ++r) {
    for (int c = 0; c < xyz.cols; ++c) {
      if (mask.at<std::uint8_t>(r, c) == 0) continue;
      const cv::Vec3f p = xyz.at<cv::Vec3f>(r, c);
      points.emplace_back(p[0], p[1], p[2]);
    }
  }
  return points;
}

SmoothOptions Options(SmoothMethod method, int iterations) {
  SmoothOptions options;
  options.method = method;
  options.iterations = iterations;
  return options;
}

// Noise law on a plane scan at σ = 1 and 2 DN: one Laplacian iteration with weight λ on a
// vertex with m = 6 neighbours (the organized triangulation's interior) leaves the fraction
// sqrt((1 − λ)² + λ²/m) of white depth noise, a (2r+1)² depth mean 1/(2r+1), whatever the
// noise level. Tolerance 9 %: the plane fit's RMS over ~60 k interior points is good to ~1 %;
// the rest is the 8-bit quantization, whose phase error follows the fringe (20 px period) and
// is not white, so a 3×3 mean leaves more of it than 1/3 (0.36 of σ_z at 1 DN, 0.34 at 2 DN,
// where the noise dithers the quantization better).
class PlaneNoiseLawTest : public ::testing::TestWithParam<double> {};

TEST_P(PlaneNoiseLawTest, SmoothersReduceWhiteNoiseAsPredicted) {
  const ScanMap scan = ScanScene(MakeBuiltInScene("plane"), 400, GetParam());
  const cv::Mat interior = Interior(scan, 4, 0);
  const double sigma0 = FitPlane(MapPointsIn(scan.map.xyz, interior)).rms_mm;
  const SurfaceMesh mesh = TriangulateOrganizedMap(scan.map);
  std::printf("plane σ = %.0f DN: σ_z = %.5f mm\n", GetParam(), sigma0);
  // Laplacian, 1 iteration, λ = 0.5.
  {
    SurfaceMesh m = mesh;
    SmoothMesh(&m, Options(SmoothMethod::kLaplacian, 1));
    const double ratio = FitPlane(VerticesIn(m, interior)).rms_mm / sigma0;
    const double predicted = std::sqrt(0.25 + 0.25 / 6.0);
    std::printf("  laplacian ×1: %.4f (predicted %.4f)\n", ratio, predicted);
    EXPECT_NEAR(ratio, predicted, 0.09 * predicted);
  }
  // Depth mean 3×3.
  {
    OrganizedMap m = scan.map;
    m.xyz = scan.map.xyz.clone();
    SmoothOptions options = Options(SmoothMethod::kDepthMean, 1);
    options.radius_px = 1;
    SmoothDepthMap(&m.xyz, m.valid, options);
    const double ratio = FitPlane(MapPointsIn(m.xyz, interior)).rms_mm / sigma0;
    std::printf("  depth-mean 3x3: %.4f (predicted %.4f)\n", ratio, 1.0 / 3.0);
    EXPECT_NEAR(ratio, 1.0 / 3.0, 0.09 / 3.0);
  }
  // Every smoother reduces the noise (the figures of docs/benchmarks.md).
  for (const SmoothMethod method : {SmoothMethod::kLaplacian,
                                    SmoothMethod::kHc,
                                    SmoothMethod::kCurvatureFlow,
                                    SmoothMethod::kTaubin,
                                    SmoothMethod::kNormalMean,
                                    SmoothMethod::kNormalMedian,
                                    SmoothMethod::kFairing,
                                    SmoothMethod::kBilateral,
                                    SmoothMethod::kDepthMean,
                                    SmoothMethod::kDepthMedian,
                                    SmoothMethod::kSusan}) {
    double rms = 0.0;
    const SmoothOptions options = Options(method, 5);
    if (IsDepthMapMethod(method)) {
      cv::Mat xyz = scan.map.xyz.clone();
      SmoothDepthMap(&xyz, scan.map.valid, options);
      rms = FitPlane(MapPointsIn(xyz, interior)).rms_mm;
    } else {
      SurfaceMesh m = mesh;
      SmoothMesh(&m, options);
      rms = FitPlane(VerticesIn(m, interior)).rms_mm;
    }
    std::printf("  %-14s ×5: residual %.5f mm (%.3f of σ_z)\n",
                std::string(SmoothMethodName(method)).c_str(),
                rms,
                rms / sigma0);
    EXPECT_LT(rms, 0.9 * sigma0) << SmoothMethodName(method);
  }
}
INSTANTIATE_TEST_SUITE_P(Sigma, PlaneNoiseLawTest, ::testing::Values(1.0, 2.0));

// Shape: 10 iterations of Laplacian shrink a sphere (each step moves a vertex towards the
// centre of curvature by ~λ·h²/(4R), h the vertex spacing); Taubin and HC are designed not
// to: their radius change stays within 0.1 σ_z. Taubin's low-frequency gain is 1 − (λ + μ)k,
// so it grows the sphere by −(λ + μ)/λ = 6 % of what Laplacian shrinks it (a law, checked);
// both scale with h², hence the scanner's own resolution (1280 px): at a quarter of it the
// bias would be 16× larger for the same σ_z. ΔR is against the unsmoothed scan's own fit,
// over the cap away from its rim (the open boundary is a different question).
TEST(SphereShapeTest, TaubinAndHcKeepTheRadiusLaplacianShrinksIt) {
  for (const char* name : {"sphere", "vdi-ball-bar"}) {
    const Scene scene = MakeBuiltInScene(name);
    const ScanMap scan = ScanScene(scene, 1280, 1.0);
    const SurfaceMesh mesh = TriangulateOrganizedMap(scan.map);
    for (std::size_t object = 0; object < scene.objects.size(); ++object) {
      if (scene.objects[object].kind != PrimitiveKind::kSphere) continue;
      const cv::Mat interior = Interior(scan, 6, static_cast<int>(object) + 1);
      const Eigen::Vector3f centre = scene.objects[object].center.cast<float>();
      std::vector<std::size_t> inside;
      double sum2 = 0.0;
      for (std::size_t v = 0; v < mesh.VertexCount(); ++v) {
        if (interior.at<std::uint8_t>(mesh.pixels[v].y(), mesh.pixels[v].x()) == 0) continue;
        inside.push_back(v);
        const double e = (mesh.vertices[v] - centre).norm() - scene.objects[object].radius;
        sum2 += e * e;
      }
      ASSERT_GT(inside.size(), 500u);
      const double sigma_z = std::sqrt(sum2 / inside.size());  // radial RMS of the scan
      // ΔR: the mean radial displacement about the true centre (a fit of a cap's radius is
      // ill-conditioned where the cap is small or holed; this is not).
      std::map<SmoothMethod, double> delta;
      for (SmoothMethod method :
           {SmoothMethod::kLaplacian, SmoothMethod::kTaubin, SmoothMethod::kHc}) {
        SurfaceMesh m = mesh;
        SmoothMesh(&m, Options(method, 10));
        double sum = 0.0;
        for (std::size_t v : inside) {
          sum += (m.vertices[v] - centre).norm() - (mesh.vertices[v] - centre).norm();
        }
        delta[method] = sum / inside.size();
      }
      std::printf(
          "%s/%s: %zu vertices, σ_z %.5f mm; ΔR laplacian %+.5f, taubin %+.5f, hc %+.5f mm\n",
          name,
          scene.objects[object].name.c_str(),
          inside.size(),
          sigma_z,
          delta[SmoothMethod::kLaplacian],
          delta[SmoothMethod::kTaubin],
          delta[SmoothMethod::kHc]);
      EXPECT_LE(std::abs(delta[SmoothMethod::kTaubin]), 0.1 * sigma_z);
      EXPECT_LE(std::abs(delta[SmoothMethod::kHc]), 0.1 * sigma_z);
      EXPECT_LT(delta[SmoothMethod::kLaplacian], -0.1 * sigma_z);  // shrinks, measurably
      // Taubin's growth is 0.06 of Laplacian's shrink, to 25 % (the second-order terms).
      EXPECT_NEAR(delta[SmoothMethod::kTaubin] / -delta[SmoothMethod::kLaplacian], 0.06, 0.015);
    }
  }
}

// Edge sharpness on the `steps` scene: across the edge of the 2 mm step (bridged by the
// triangulation: 2 mm is under 6 footprints), the 10–90 % rise of the depth profile. Median,
// bilateral and SUSAN keep it within 2 pixels; 10 Laplacian iterations spread it wider.
// Pixels of rows [row0, row1) within ±6 of the edge (the next box's shadow starts 8 px away)
// whose depth lies between 10 % and 90 % of the step, median over the rows; unusable pixels
// (a lone one sits at the step's foot) are skipped.
double RiseWidthPx(const cv::Mat& z,
                   const cv::Mat& usable,
                   int edge_col,
                   int row0,
                   int row1,
                   double z_floor,
                   double z_top) {
  std::vector<double> widths;
  for (int r = row0; r < row1; ++r) {
    int inside = 0;
    int used = 0;
    for (int c = edge_col - 6; c <= edge_col + 6; ++c) {
      if (usable.at<std::uint8_t>(r, c) == 0) continue;
      ++used;
      const double f = (z_floor - z.at<float>(r, c)) / (z_floor - z_top);
      inside += f > 0.1 && f < 0.9;
    }
    if (used >= 10) widths.push_back(inside);
  }
  if (widths.empty()) return NAN;
  std::nth_element(widths.begin(), widths.begin() + widths.size() / 2, widths.end());
  return widths[widths.size() / 2];
}

TEST(StepEdgeTest, EdgePreservingSmoothersKeepTheStepWithinTwoPixels) {
  // The scan leaves a one-pixel gap at the foot of each step (the decoder drops the pixel
  // that straddles it), which disconnects both sides and would make every smoother look
  // sharp. So the smoothers run on the scene's exact surface seen by the same camera (the
  // simulator's truth map, the step wall's sliver included), with white depth noise along
  // each ray of the scan's own σ_z.
  const ScanMap measured = ScanScene(MakeBuiltInScene("steps"), 480, 1.0);
  ScanMap scan = measured;
  {
    std::vector<Eigen::Vector3d> floor;
    for (int r = 0; r < measured.truth.xyz.rows; r += 2) {
      for (int c = 0; c < measured.truth.xyz.cols; c += 2) {
        const cv::Vec3f p = measured.map.xyz.at<cv::Vec3f>(r, c);
        if (measured.truth.object_id(r, c) == 1 && std::isfinite(p[2]))
          floor.emplace_back(p[0], p[1], p[2]);
      }
    }
    const double sigma_z = FitPlane(floor).rms_mm;
    std::mt19937 rng(3);
    std::normal_distribution<float> noise(0.0f, static_cast<float>(sigma_z));
    scan.map.xyz = cv::Mat(measured.truth.xyz.size(), CV_32FC3);
    scan.map.valid = cv::Mat(measured.truth.xyz.size(), CV_8UC1, cv::Scalar(0));
    for (int r = 0; r < scan.map.xyz.rows; ++r) {
      for (int c = 0; c < scan.map.xyz.cols; ++c) {
        const cv::Vec3f p = measured.truth.xyz(r, c);
        const bool ok = measured.truth.visible(r, c) != 0 && std::isfinite(p[2]);
        scan.map.xyz.at<cv::Vec3f>(r, c) = ok ? p * ((p[2] + noise(rng)) / p[2]) : p;
        scan.map.valid.at<std::uint8_t>(r, c) = ok;
      }
    }
    std::printf("steps: σ_z %.4f mm (scan's floor)\n", sigma_z);
  }
  // The 2 mm box (object 2) meets the floor (object 1) at its right edge (the left one lies
  // in the projector's shadow): the column where the truth changes object along the middle
  // row.
  const int mid = scan.truth.object_id.rows / 2;
  int edge = -1;
  for (int c = 1; c < scan.truth.object_id.cols; ++c) {
    if (scan.truth.object_id(mid, c - 1) == 2 && scan.truth.object_id(mid, c) == 1) {
      edge = c;
      break;
    }
  }
  ASSERT_GT(edge, 6);
  ASSERT_LT(edge, scan.truth.object_id.cols - 7);
  const cv::Mat usable = UsablePixels(scan.map);
  const int row0 = mid - 40, row1 = mid + 40;

  const double z_floor = 350.0, z_top = 348.0;
  const auto width_of_map = [&](const cv::Mat& xyz) {
    std::vector<cv::Mat> channels;
    cv::split(xyz, channels);
    return RiseWidthPx(channels[2], usable, edge, row0, row1, z_floor, z_top);
  };
  const auto width_of_mesh = [&](const SurfaceMesh& m) {
    cv::Mat xyz = scan.map.xyz.clone();
    for (std::size_t v = 0; v < m.VertexCount(); ++v) {
      const Eigen::Vector3f& p = m.vertices[v];
      xyz.at<cv::Vec3f>(m.pixels[v].y(), m.pixels[v].x()) = cv::Vec3f(p.x(), p.y(), p.z());
    }
    return width_of_map(xyz);
  };
  const SurfaceMesh mesh = TriangulateOrganizedMap(scan.map);
  const double raw = width_of_map(scan.map.xyz);
  std::map<std::string, double> width;
  for (SmoothMethod method :
       {SmoothMethod::kLaplacian, SmoothMethod::kBilateral, SmoothMethod::kTaubin}) {
    SurfaceMesh m = mesh;
    SmoothMesh(&m, Options(method, 10));
    width[SmoothMethodName(method).data()] = width_of_mesh(m);
  }
  for (SmoothMethod method :
       {SmoothMethod::kDepthMedian, SmoothMethod::kSusan, SmoothMethod::kDepthMean}) {
    cv::Mat xyz = scan.map.xyz.clone();
    SmoothDepthMap(&xyz, scan.map.valid, Options(method, 10));
    width[SmoothMethodName(method).data()] = width_of_map(xyz);
  }
  std::printf("2 mm step, 10-90 %% rise: raw %.0f px", raw);
  for (const auto& [name, w] : width) std::printf(", %s %.0f", name.c_str(), w);
  std::printf(" px\n");
  EXPECT_LE(raw, 2.0);
  EXPECT_LE(width["depth-median"], 2.0);
  EXPECT_LE(width["bilateral"], 2.0);
  EXPECT_LE(width["susan"], 2.0);
  EXPECT_GT(width["laplacian"], 2.0);
}

// Outliers injected into virtual scans (each moved along its ray by 2..20 mm, as a wrong
// fringe order would) of the demo scene (sphere on a plane, ball bar, 330–400 mm) and the
// face (560 mm), at the documented settings (docs/mesh.md): recall >= 99 % and false removal
// <= 0.1 %, on the pixel windows and on the k-d tree alike.
//  - statistical (Open3D's test, k = 4): the threshold mean + std_ratio·σ is inflated by the
//    outliers themselves (σ² ≈ σ²_true + f·d²_out), so std_ratio must follow the outlier
//    fraction f: 1 at 1 %, 3 at 0.1 % (k = 8 removes 0.10–0.13 % true points there: the
//    oblique parts' wider spacing weighs more in a larger neighbourhood);
//  - radius 1.5 mm (≈ 3.5 pixel footprints at 350 mm for this 400 px camera) with 2
//    neighbours: a wrong point 2 mm off the surface has none, a true one has ~25.
// Both fail on a lone sphere's rim (tested for in docs, not here): beyond ~75° obliquity
// the true points are as sparse as the outliers, and a point moved along a grazing ray stays
// near the surface.
TEST(ScanOutlierTest, InjectedOutliersAreFoundAtTheDocumentedSettings) {
  for (const char* name : {"demo", "face"}) {
    const ScanMap clean = ScanScene(MakeBuiltInScene(name), 400, 1.0);
    const cv::Mat usable = UsablePixels(clean.map);
    for (double fraction : {0.01, 0.001}) {
      ScanMap scan = clean;
      scan.map.xyz = clean.map.xyz.clone();
      cv::Mat is_outlier(usable.size(), CV_8UC1, cv::Scalar(0));
      std::mt19937 rng(5);
      std::uniform_real_distribution<float> u(0.0f, 1.0f);
      for (int r = 0; r < usable.rows; ++r) {
        for (int c = 0; c < usable.cols; ++c) {
          if (usable.at<std::uint8_t>(r, c) == 0 || u(rng) >= fraction) continue;
          cv::Vec3f& p = scan.map.xyz.at<cv::Vec3f>(r, c);
          const float offset = (2.0f + 18.0f * u(rng)) * (u(rng) < 0.5f ? -1.0f : 1.0f);
          p *= (p[2] + offset) / p[2];
          is_outlier.at<std::uint8_t>(r, c) = 1;
        }
      }
      OutlierOptions statistical;
      statistical.k = 4;
      statistical.std_ratio = fraction > 0.005 ? 1.0 : 3.0;
      OutlierOptions radius;
      radius.method = OutlierMethod::kRadius;
      radius.radius_mm = 1.5;
      radius.min_neighbours = 2;
      for (const OutlierOptions& options : {statistical, radius}) {
        const cv::Mat inlier = FindOrganizedInliers(scan.map, options);
        const SurfaceMesh cloud = OrganizedMapToCloud(scan.map);
        const std::vector<std::uint8_t> tree = FindInliers(cloud, options);
        long outliers = 0, found = 0, found_tree = 0, good = 0, wrong = 0, wrong_tree = 0;
        for (std::size_t v = 0; v < cloud.VertexCount(); ++v) {
          const int r = cloud.pixels[v].y(), c = cloud.pixels[v].x();
          const bool out = is_outlier.at<std::uint8_t>(r, c) != 0;
          const bool removed = inlier.at<std::uint8_t>(r, c) == 0;
          outliers += out;
          good += !out;
          found += out && removed;
          wrong += !out && removed;
          found_tree += out && tree[v] == 0;
          wrong_tree += !out && tree[v] == 0;
        }
        std::printf(
            "%s, %.1f %% outliers (%ld), %s: recall %.4f / %.4f (window / tree), false "
            "removal %.5f / %.5f\n",
            name,
            100 * fraction,
            outliers,
            std::string(OutlierMethodName(options.method)).c_str(),
            double(found) / outliers,
            double(found_tree) / outliers,
            double(wrong) / good,
            double(wrong_tree) / good);
        EXPECT_GE(double(found) / outliers, 0.99);
        EXPECT_GE(double(found_tree) / outliers, 0.99);
        EXPECT_LE(double(wrong) / good, 0.001);
        EXPECT_LE(double(wrong_tree) / good, 0.001);
      }
    }
  }
}

// Poisson on a 360° sphere scan: the sphere scene scanned from 14 directions (a sphere
// turned about its centre shows the camera the same cap, so each view is the one scan with
// its own noise seed, turned back by the known rotation), merged, meshed by screened Poisson
// at depth 8: a closed surface whose radius error is a small fraction of the octree cell
// (60 mm · 1.1 / 2⁸ ≈ 0.26 mm).
TEST(PoissonSphereTest, ThreeSixtyScanGivesAClosedSphere) {
  const Scene scene = MakeBuiltInScene("sphere");
  const Eigen::Vector3f centre = scene.objects[0].center.cast<float>();
  const double radius = scene.objects[0].radius;
  std::vector<Eigen::Vector3f> directions;
  for (int a = 0; a < 3; ++a) {
    for (int s : {-1, 1}) directions.push_back(s * Eigen::Vector3f::Unit(a));
  }
  for (int x : {-1, 1}) {
    for (int y : {-1, 1}) {
      for (int z : {-1, 1}) directions.push_back(Eigen::Vector3f(x, y, z).normalized());
    }
  }
  SurfaceMesh merged;
  for (std::size_t i = 0; i < directions.size(); ++i) {
    const ScanMap scan = ScanScene(scene, 320, 1.0, 100 + i);
    SurfaceMesh cloud = OrganizedMapToCloud(scan.map);
    // The cap faces the camera (−z from the centre); turn it to face `directions[i]`.
    const Eigen::Matrix3f turn =
        Eigen::Quaternionf::FromTwoVectors(-Eigen::Vector3f::UnitZ(), directions[i])
            .toRotationMatrix();
    for (std::size_t v = 0; v < cloud.VertexCount(); ++v) {
      if (cloud.normals[v].squaredNorm() < 0.5f) continue;  // lone pixels carry no normal
      merged.vertices.push_back(turn * (cloud.vertices[v] - centre) + centre);
      merged.normals.push_back(turn * cloud.normals[v]);
    }
  }
  PoissonOptions options;
  options.depth = 8;
  options.trim_density_quantile = 0.0;
  const PoissonResult result = ReconstructPoisson(merged, options);
  double sum2 = 0.0;
  for (const Eigen::Vector3f& v : result.mesh.vertices) {
    const double e = (v - centre).norm() - radius;
    sum2 += e * e;
  }
  const double rms = std::sqrt(sum2 / result.mesh.VertexCount());
  const TopologySummary topology = SummarizeTopology(result.mesh);
  std::printf("Poisson 360° sphere: %zu points in, %zu vertices, radius RMS %.4f mm, closed %d\n",
              merged.VertexCount(),
              result.mesh.VertexCount(),
              rms,
              topology.closed());
  EXPECT_TRUE(topology.closed());
  EXPECT_LT(rms, 0.05);  // a fifth of the octree cell
}

}  // namespace
}  // namespace fringe
