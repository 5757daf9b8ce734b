#include "fringe/merge/points.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/merge/merge_test_util.h"
#include "fringe/mesh/topology.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

namespace fringe {
namespace {

using merge_test::ErrorToSphere;
using merge_test::SphereError;
using merge_test::SphereScene;
using merge_test::ViewSettings;

const SphereScene kScene;  // as in tsdf_test.cc: R = 25 mm, eight views from 120 mm.

std::vector<MergeView> Views(const ViewSettings& settings = {}) {
  auto rng = testing::TestRng();
  return merge_test::SphereViews(kScene, settings, &rng);
}

// Depth 6 over the samples' bounding cube (50 mm · 1.1): finest cells of 0.86 mm; stride 3
// keeps several samples per cell on the head-on parts (pixel footprint 0.33 mm) and the test
// fast.
constexpr int kDepth = 6;
const double kCell = 1.1 * 2.0 * kScene.radius_mm / (1 << kDepth);
PoissonMergeOptions FastOptions() {
  PoissonMergeOptions options;
  options.stride = 3;
  options.poisson.depth = kDepth;
  // One thread: Open3D's OpenMP threads spin, and on a loaded machine (CTest -j, other jobs)
  // that made each reconstruction 3-5× slower than on one.
  options.poisson.threads = 1;
  return options;
}

TEST(MergeViewPoints, SamplesAreTheViewsPointsInTheWorldFrameFacingTheirViews) {
  ViewSettings settings;
  settings.normals = true;
  const std::vector<MergeView> views = Views(settings);
  PoissonMergeOptions options;
  options.stride = 3;
  PoissonMergeReport report;
  const SurfaceMesh points = MergeViewPoints(views, options, &report);
  long expected = 0;
  for (const MergeView& view : views) {
    const cv::Mat usable = UsablePixels(view.map);
    for (int r = 0; r < usable.rows; r += 3) {
      for (int c = 0; c < usable.cols; c += 3) expected += usable.at<std::uint8_t>(r, c) != 0;
    }
  }
  EXPECT_EQ(report.points, expected);
  EXPECT_EQ(static_cast<long>(points.VertexCount()), expected);
  ASSERT_EQ(points.normals.size(), points.VertexCount());
  // Exact hits moved by exact poses: on the sphere to float rounding (1e-5 of 120 mm), and
  // the exact normals point outwards.
  EXPECT_LT(ErrorToSphere(kScene, points.vertices).max_mm, 1e-4);
  for (std::size_t v = 0; v < points.VertexCount(); ++v) {
    ASSERT_GT(points.normals[v].dot(points.vertices[v].normalized()), 0.999f) << v;
  }
  EXPECT_EQ(report.views_with_estimated_normals, 0);
}

TEST(MergePoisson, SphereFromExactNormalsIsWatertightColouredAndOnTheSurface) {
  ViewSettings settings;
  settings.normals = true;
  settings.texture = true;
  PoissonMergeOptions options = FastOptions();
  options.poisson.trim_density_quantile = 0.0;
  PoissonMergeReport report;
  const SurfaceMesh mesh = MergePoisson(Views(settings), options, &report);
  const SphereError e = ErrorToSphere(kScene, mesh.vertices);
  // Poisson's indicator is smoothed over about one finest cell and its iso-surface placed by
  // interpolation inside the cells: errors of a small fraction of a cell on a smooth surface.
  // Measured: RMS 0.006 cells, max 0.025 cells; tolerances 3-4× that.
  EXPECT_LT(e.rms_mm, 0.02 * kCell) << report.BriefReport();
  EXPECT_LT(e.max_mm, 0.1 * kCell) << report.BriefReport();
  EXPECT_TRUE(SummarizeTopology(mesh).closed());
  long inward = 0;
  for (std::size_t v = 0; v < mesh.VertexCount(); ++v) {
    inward += mesh.normals[v].dot(mesh.vertices[v].normalized()) < 0.9f;
  }
  EXPECT_EQ(inward, 0);
  EXPECT_EQ(report.vertices, static_cast<long>(mesh.VertexCount()));
  EXPECT_EQ(report.trimmed_vertices, 0);
  RecordProperty("rms_over_cell", std::to_string(e.rms_mm / kCell));
  RecordProperty("max_over_cell", std::to_string(e.max_mm / kCell));
  // Open3D's Poisson interpolates the samples' colours onto the surface over about a cell:
  // the field changes by 4 DN/mm, so by 3.4 DN over a cell (0.86 mm), plus the 8-bit
  // rounding. Measured: 2.7 DN on average.
  ASSERT_EQ(mesh.colors.size(), mesh.VertexCount());
  double sum = 0.0;
  for (std::size_t v = 0; v < mesh.VertexCount(); ++v) {
    const Eigen::Vector3d expected =
        merge_test::SurfaceColor(kScene, mesh.vertices[v].cast<double>());
    sum += (mesh.colors[v].cast<double>() - expected).cwiseAbs().maxCoeff();
  }
  EXPECT_LT(sum / mesh.VertexCount(), 4.0);
  RecordProperty("mean_colour_error_dn", std::to_string(sum / mesh.VertexCount()));
}

TEST(MergePoisson, EstimatedNormalsFaceTheViewsAndGiveTheSameSurface) {
  PoissonMergeReport report;
  const SurfaceMesh mesh = MergePoisson(Views(), FastOptions(), &report);
  EXPECT_EQ(report.views_with_estimated_normals, 8);
  EXPECT_TRUE(mesh.colors.empty());
  const SphereError e = ErrorToSphere(kScene, mesh.vertices);
  // k-NN normals of exact points on a sphere of R = 25 mm tilt by well under a degree, and
  // were turned towards the cameras, so the surface is the one from exact normals (above).
  EXPECT_LT(e.rms_mm, 0.02 * kCell);
  EXPECT_LT(e.max_mm, 0.1 * kCell);
  long inward = 0;
  for (std::size_t v = 0; v < mesh.VertexCount(); ++v) {
    inward += mesh.normals[v].dot(mesh.vertices[v].normalized()) < 0.9f;
  }
  EXPECT_EQ(inward, 0);
  // The default trimming (2 % lowest density) removed vertices.
  EXPECT_GT(report.trimmed_vertices, 0);
}

TEST(MergePoisson, NoisyViewsAverage) {
  constexpr double kSigma = 0.05;
  ViewSettings settings;
  settings.noise_sigma_mm = kSigma;
  const SphereError e =
      ErrorToSphere(kScene, MergePoisson(Views(settings), FastOptions()).vertices);
  // Poisson fits a smooth indicator to many samples per finest cell (several per view, from
  // several views), so the surface averages their noise: RMS below the per-sample σ.
  // Measured: 0.31 σ.
  EXPECT_LT(e.rms_mm, 0.5 * kSigma);
  RecordProperty("rms_over_sigma", std::to_string(e.rms_mm / kSigma));
}

TEST(MergeViewPoints, ColoursOnlyWhenAskedAndEveryViewHasATexture) {
  ViewSettings settings;
  settings.texture = true;
  std::vector<MergeView> views = Views(settings);
  EXPECT_FALSE(MergeViewPoints(views, {}).colors.empty());
  PoissonMergeOptions options;
  options.colors = false;
  EXPECT_TRUE(MergeViewPoints(views, options).colors.empty());
  views[3].map.texture.release();
  EXPECT_TRUE(MergeViewPoints(views, {}).colors.empty());
}

TEST(MergePoissonErrors, ClearMessages) {
  const std::vector<MergeView> good = Views();
  const auto merge = [](std::vector<MergeView> views, PoissonMergeOptions options = {}) {
    return testing::ErrorMessage([&] { MergePoisson(views, options); });
  };
  EXPECT_EQ(merge({}), "merge: no views");
  {
    std::vector<MergeView> views = good;
    views[2].map.valid = cv::Mat(240, 320, CV_8UC1, cv::Scalar(0));
    EXPECT_EQ(merge(views), "merge: view 2 has no valid points");
  }
  {
    std::vector<MergeView> views = good;
    views[1].sigma = cv::Mat(240, 320, CV_8UC1, cv::Scalar(1));
    EXPECT_EQ(merge(views),
              "merge: view 1: sigma must be 240×320 CV_32FC1 like the map, got 240×320 CV_8UC1");
  }
  {
    std::vector<MergeView> views = good;
    views[4].world_from_view.matrix()(0, 0) = std::numeric_limits<double>::infinity();
    EXPECT_EQ(merge(views), "merge: view 4: world_from_view is not finite");
  }
  {
    // The Poisson merge needs no camera: a camera of another size is not an error.
    std::vector<MergeView> views = good;
    for (MergeView& view : views) view.camera = PinholeModel{};
    EXPECT_EQ(testing::ErrorMessage([&] { MergeViewPoints(views, {}); }),
              "(no InvalidArgumentError)");
  }
  PoissonMergeOptions options;
  options.stride = 0;
  EXPECT_EQ(merge(good, options), "merge: stride must be in [1, 64], got 0");
  options = {};
  options.normal_neighbours = 2;
  EXPECT_EQ(merge(good, options), "merge: normal_neighbours must be >= 3, got 2");
  options = {};
  options.poisson.depth = 0;
  EXPECT_EQ(merge(good, options), "merge: poisson: depth must be in [1, 16], got 0");
}

}  // namespace
}  // namespace fringe
