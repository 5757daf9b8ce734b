#include "fringe/merge/tsdf.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/merge/merge_test_util.h"
#include "fringe/mesh/topology.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace fringe {
namespace {

using merge_test::ErrorToSphere;
using merge_test::SphereError;
using merge_test::SphereScene;
using merge_test::SphereViews;
using merge_test::ViewSettings;

// The default scene: a sphere of radius 25 mm seen from 120 mm by six cameras on its equator
// and one above and one below (320×240 px, f = 300 px), so every point of it is seen by at
// least two views. The automatic voxel is the median pixel footprint, about 0.33 mm.
const SphereScene kScene;

std::vector<MergeView> Views(const ViewSettings& settings = {}, const SphereScene& scene = kScene) {
  auto rng = testing::TestRng();
  return SphereViews(scene, settings, &rng);
}

// Vertices of `mesh` whose direction from the sphere centre lies within `max_angle_deg` of
// `axis`.
std::vector<Eigen::Vector3f> VerticesNear(const SurfaceMesh& mesh,
                                          const Eigen::Vector3d& axis,
                                          double max_angle_deg) {
  std::vector<Eigen::Vector3f> out;
  const double min_cos = std::cos(max_angle_deg * M_PI / 180.0);
  for (const Eigen::Vector3f& v : mesh.vertices) {
    if ((v.cast<double>() - kScene.centre).normalized().dot(axis.normalized()) >= min_cos) {
      out.push_back(v);
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Accuracy and topology on the noise-free sphere

TEST(MergeTsdf, AutomaticVoxelIsTheMedianPixelFootprint) {
  const std::vector<MergeView> views = Views();
  const TsdfOptions resolved = ResolveTsdfOptions(views, {});
  // The visible caps lie 95 to 120 mm from the cameras; their median depth over the pixels is
  // about 100 mm: a footprint of 100 / 300 = 0.33 mm. No sigma maps: truncation = 4 voxels.
  EXPECT_NEAR(resolved.voxel_mm, 0.333, 0.02);
  EXPECT_DOUBLE_EQ(resolved.truncation_mm, 4.0 * resolved.voxel_mm);
  EXPECT_EQ(resolved.reference_sigma_mm, 0.0);
}

TEST(MergeTsdf, NoiseFreeSphereWithinInterpolationError) {
  const std::vector<MergeView> views = Views();
  TsdfReport report;
  const SurfaceMesh mesh = MergeTsdf(views, {}, &report);
  ASSERT_TRUE(mesh.IsValid());
  const SphereError e = ErrorToSphere(kScene, mesh.vertices);
  const double h = report.voxel_mm;
  // Every error left is second order in the sample spacing: marching cubes interpolates the
  // distance linearly along cube edges (h² / (8R) = 0.0017 h on this sphere) and the range is
  // bilinear between pixels, which errs more on steep parts of a view, where the range curves
  // fast (up to 80° from the ray, the steepest a view is read at). Measured: RMS 0.011 h,
  // max 0.067 h. Tolerances about 2× that: a first-order error (a half-voxel or half-pixel
  // offset, a wrong sign, an ignored distortion) is 10-100× larger.
  EXPECT_LT(e.rms_mm, 0.02 * h) << report.BriefReport();
  EXPECT_LT(e.max_mm, 0.12 * h) << report.BriefReport();
  RecordProperty("rms_over_voxel", std::to_string(e.rms_mm / h));
  RecordProperty("max_over_voxel", std::to_string(e.max_mm / h));
  EXPECT_EQ(report.views, 8);
  EXPECT_EQ(report.vertices, static_cast<long>(mesh.VertexCount()));
  EXPECT_EQ(report.voxels, report.blocks * 16 * 16 * 16);
  EXPECT_EQ(report.integrate_ms.size(), 8u);
  EXPECT_GT(report.observed_voxels, 0);
}

TEST(MergeTsdf, RingWithTopAndBottomGivesClosedOutwardSurface) {
  const SurfaceMesh mesh = MergeTsdf(Views(), {});
  const TopologySummary topology = SummarizeTopology(mesh);
  EXPECT_TRUE(topology.closed()) << topology.boundary_edges << " boundary, "
                                 << topology.non_manifold_edges << " non-manifold edges";
  // Normals and triangle winding point away from the centre (into free space).
  long inward_normals = 0;
  for (std::size_t v = 0; v < mesh.VertexCount(); ++v) {
    inward_normals += mesh.normals[v].dot(mesh.vertices[v].normalized()) < 0.9f;
  }
  EXPECT_EQ(inward_normals, 0);
  // Faces: every triangle of non-negligible area faces outwards. Marching cubes makes slivers
  // where the surface passes within rounding of a voxel centre; their normals are rounding
  // noise, so only triangles above 1e-6 h² count (the typical triangle is ~0.2 h²).
  const double h = ResolveTsdfOptions(Views(), {}).voxel_mm;
  long inward_faces = 0, slivers = 0;
  for (const Eigen::Vector3i& f : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[f[0]].cast<double>();
    const Eigen::Vector3d cross =
        (mesh.vertices[f[1]].cast<double>() - a).cross(mesh.vertices[f[2]].cast<double>() - a);
    if (0.5 * cross.norm() < 1e-6 * h * h) {
      ++slivers;
      continue;
    }
    inward_faces += cross.dot(a) < 0.0;
  }
  EXPECT_EQ(inward_faces, 0);
  EXPECT_LT(slivers, static_cast<long>(mesh.TriangleCount()) / 1000);
  // Closed and outward: the enclosed volume is the sphere's (divergence theorem), to the
  // second-order chord error of triangles of edge ~h: 1 - 4V/(4/3 π R³) ~ h² / (4 R²).
  double volume = 0.0;
  for (const Eigen::Vector3i& f : mesh.triangles) {
    volume += mesh.vertices[f[0]].cast<double>().dot(
                  mesh.vertices[f[1]].cast<double>().cross(mesh.vertices[f[2]].cast<double>())) /
              6.0;
  }
  const double sphere = 4.0 / 3.0 * M_PI * std::pow(kScene.radius_mm, 3);
  EXPECT_NEAR(volume / sphere, 1.0, 1e-3);
}

TEST(MergeTsdf, RingOnlyLeavesThePolesOpen) {
  SphereScene scene = kScene;
  scene.top_and_bottom = false;
  const SurfaceMesh mesh = MergeTsdf(Views({}, scene), {});
  const EdgeTopology edges = BuildEdgeTopology(mesh);
  // The equatorial cameras see up to 78° of latitude (acos(R / distance)), ever more
  // obliquely; the surface ends, ragged, between that and where the views between two
  // cameras become too steep to read (measured: no boundary below 53.5°), closed below.
  long boundary = 0;
  double lowest = 90.0;
  for (std::size_t e = 0; e < edges.edges.size(); ++e) {
    if (edges.face_count[e] != 1) continue;
    ++boundary;
    const Eigen::Vector3f& v = mesh.vertices[edges.edges[e][0]];
    lowest = std::min(lowest, std::asin(std::abs(v.z()) / v.norm()) * 180.0 / M_PI);
  }
  EXPECT_GT(boundary, 0);
  EXPECT_GT(lowest, 45.0);
  float max_abs_z = 0.0f;
  for (const Eigen::Vector3f& v : mesh.vertices) max_abs_z = std::max(max_abs_z, std::abs(v.z()));
  EXPECT_LT(max_abs_z, kScene.radius_mm * std::sin(78.5 * M_PI / 180.0));
  RecordProperty("lowest_boundary_latitude_deg", std::to_string(lowest));
}

TEST(MergeTsdf, DistortedCamerasAreProjectedWithTheirDistortion) {
  SphereScene scene = kScene;
  scene.dist = {-0.25, 0.08, 0.001, -0.0005, 0.0};
  const std::vector<MergeView> views = Views({}, scene);
  TsdfReport report;
  const SphereError e = ErrorToSphere(scene, MergeTsdf(views, {}, &report).vertices);
  // The same second-order bounds as without distortion (NoiseFreeSphere...).
  EXPECT_LT(e.rms_mm, 0.02 * report.voxel_mm);
  EXPECT_LT(e.max_mm, 0.12 * report.voxel_mm);
  // Projecting through the pinhole alone misplaces the voxels by the distortion (k1 r² is up
  // to 7 px at this sphere's rim): the surface comes out far worse.
  std::vector<MergeView> undistorted = views;
  for (MergeView& view : undistorted) view.camera.dist.clear();
  const SphereError wrong = ErrorToSphere(scene, MergeTsdf(undistorted, {}).vertices);
  EXPECT_GT(wrong.rms_mm, 10.0 * e.rms_mm);
}

TEST(MergeTsdf, RationalThinPrismAndTiltedModelsAreProjectedExactly) {
  // The 8- and 12-term models go through the inline projection, the 14-term (tilted sensor)
  // through PinholeModel::Project: all must meet the noise-free bounds. The coefficients
  // move the sphere's rim pixels by about a pixel each (k4: 0.3 r², s1: 0.05 r², τx: 0.05
  // rad), so a wrong sign or term misplaces the voxels by a footprint and fails the bounds.
  const std::vector<std::vector<double>> models = {
      {-0.2, 0.05, 0.001, -0.0005, 0.01, 0.3, -0.1, 0.05},
      {-0.2, 0.05, 0.001, -0.0005, 0.01, 0.3, -0.1, 0.05, 0.05, -0.02, 0.04, 0.02},
      {-0.2, 0.05, 0.001, -0.0005, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.05, -0.03}};
  for (const std::vector<double>& dist : models) {
    SphereScene scene = kScene;
    scene.dist = dist;
    TsdfReport report;
    const SphereError e = ErrorToSphere(scene, MergeTsdf(Views({}, scene), {}, &report).vertices);
    EXPECT_LT(e.rms_mm, 0.02 * report.voxel_mm) << dist.size() << " terms";
    EXPECT_LT(e.max_mm, 0.12 * report.voxel_mm) << dist.size() << " terms";
  }
}

TEST(MergeTsdf, NormalDistanceBeatsDistanceAlongTheRay) {
  const std::vector<MergeView> views = Views();
  TsdfOptions along_ray;
  along_ray.normal_distance = false;
  const SphereError plain = ErrorToSphere(kScene, MergeTsdf(views, along_ray).vertices);
  const SphereError scaled = ErrorToSphere(kScene, MergeTsdf(views, {}).vertices);
  // Along the ray a grazing view overstates the distance by 1 / cos θ and its clamped +1 in
  // front of the surface biases the fused crossing outwards where head-on and grazing views
  // meet; scaled by cos θ all views agree to first order.
  EXPECT_GT(plain.max_mm, 3.0 * scaled.max_mm);
  RecordProperty("along_ray_max_mm", std::to_string(plain.max_mm));
  RecordProperty("along_ray_rms_mm", std::to_string(plain.rms_mm));
  RecordProperty("normal_max_mm", std::to_string(scaled.max_mm));
  RecordProperty("normal_rms_mm", std::to_string(scaled.rms_mm));
}

TEST(MergeTsdf, NearestSamplingStaysWithinHalfAFootprint) {
  TsdfOptions options;
  options.sampling = TsdfSampling::kNearest;
  TsdfReport report;
  const SphereError e = ErrorToSphere(kScene, MergeTsdf(Views(), options, &report).vertices);
  // The nearest pixel's ray is up to half a pixel off the voxel's: on a surface tilted by θ the
  // range differs by up to (footprint / 2) · tan θ, i.e. (footprint / 2) · sin θ along the
  // normal: below half a footprint ≈ half a voxel. Offsets uniform over ±half a pixel give an
  // RMS of footprint / √12 · sin θ, below 0.29 h. Measured: max 0.44 h, RMS 0.13 h.
  EXPECT_LT(e.max_mm, 0.5 * report.voxel_mm);
  EXPECT_LT(e.rms_mm, 0.2 * report.voxel_mm);
  RecordProperty("rms_over_voxel", std::to_string(e.rms_mm / report.voxel_mm));
  RecordProperty("max_over_voxel", std::to_string(e.max_mm / report.voxel_mm));
}

// ---------------------------------------------------------------------------------------------
// Noise and weights

TEST(MergeTsdf, OverlappingNoisyViewsAverageBelowTheSingleViewNoise) {
  constexpr double kSigma = 0.05;  // mm along each ray, independent per pixel.
  ViewSettings settings;
  settings.noise_sigma_mm = kSigma;
  settings.sigma_map = true;
  const std::vector<MergeView> views = Views(settings);
  TsdfReport report;
  const SphereError merged = ErrorToSphere(kScene, MergeTsdf(views, {}, &report).vertices);
  // One view alone, through the same fusion: its cap near the view axis.
  const std::vector<MergeView> one(views.begin(), views.begin() + 1);
  const SurfaceMesh single_mesh = MergeTsdf(one, {});
  const SphereError single =
      ErrorToSphere(kScene, VerticesNear(single_mesh, Eigen::Vector3d(1, 0, 0), 30.0));
  const SphereError merged_cap =
      ErrorToSphere(kScene, VerticesNear(MergeTsdf(views, {}), Eigen::Vector3d(1, 0, 0), 30.0));
  // The law: the fused zero crossing is a weighted mean of independent observations, the
  // bilinear readings of several pixels from each of n views, so its variance is σ_n² times a
  // factor below 1 (Σ of the squared interpolation weights) divided by the number of views
  // that see it. Hence (a) the merged RMS is below the single-view σ, and (b) where a second
  // view adds equal-weight observations (the cap at view 0's axis is also seen by the two
  // ring neighbours at 60°, and nearly head-on only by view 0) the RMS drops below the view's
  // own by at least 1/√2. Measured: merged RMS 0.29 σ, single view cap 0.57 σ, merged cap
  // 0.29 σ.
  EXPECT_LT(merged.rms_mm, 0.5 * kSigma) << report.BriefReport();
  EXPECT_LT(single.rms_mm, kSigma);
  EXPECT_LT(merged_cap.rms_mm, 0.75 * single.rms_mm);  // 1/√2 = 0.71, and 5 %.
  RecordProperty("merged_rms_over_sigma", std::to_string(merged.rms_mm / kSigma));
  RecordProperty("single_cap_rms_over_sigma", std::to_string(single.rms_mm / kSigma));
  RecordProperty("merged_cap_rms_over_sigma", std::to_string(merged_cap.rms_mm / kSigma));
}

TEST(MergeTsdf, InverseVarianceWeightsSuppressANoisyView) {
  // Every view has σ = 0.02 mm except view 0 (on +x) with 10× that.
  auto rng = testing::TestRng();
  std::vector<MergeView> weighted;
  const std::vector<Eigen::Vector3d> positions = merge_test::ViewPositions(kScene);
  for (std::size_t i = 0; i < positions.size(); ++i) {
    ViewSettings settings;
    settings.noise_sigma_mm = i == 0 ? 0.2 : 0.02;
    settings.sigma_map = true;
    weighted.push_back(merge_test::SphereView(
        kScene, merge_test::LookAt(positions[i], kScene.centre), settings, &rng));
  }
  std::vector<MergeView> uniform = weighted;
  for (MergeView& view : uniform) view.sigma.release();
  TsdfOptions options;
  options.voxel_mm = 0.333;  // the same grid for both, whatever the medians of σ.
  options.truncation_mm = 1.333;
  const Eigen::Vector3d axis(1, 0, 0);
  const SphereError with =
      ErrorToSphere(kScene, VerticesNear(MergeTsdf(weighted, options), axis, 40));
  const SphereError without =
      ErrorToSphere(kScene, VerticesNear(MergeTsdf(uniform, options), axis, 40));
  // The law: the inverse-variance weighted mean of observations with variances σ_i² has the
  // least variance, 1 / Σ σ_i⁻², here ≈ the good views' alone, while equal weights give
  // Σ σ_i² / n², dominated by the noisy view (for two views (0.2² + 0.02²) / 4: 0.1 mm RMS
  // against 0.02 mm). Weight 0.01 against 1 + 1 of the good neighbours moves the fused value
  // by < 1 % of view 0's error, so the result is that of the good views alone. Measured near
  // view 0's axis: weighted 0.0082 mm, good views alone 0.0082 mm, equal weights 0.044 mm.
  const std::vector<MergeView> good_only(weighted.begin() + 1, weighted.end());
  const SphereError excluded =
      ErrorToSphere(kScene, VerticesNear(MergeTsdf(good_only, options), axis, 40));
  EXPECT_LT(with.rms_mm, 0.5 * without.rms_mm);
  EXPECT_NEAR(with.rms_mm, excluded.rms_mm, 0.1 * excluded.rms_mm);
  RecordProperty("weighted_rms_mm", std::to_string(with.rms_mm));
  RecordProperty("good_views_rms_mm", std::to_string(excluded.rms_mm));
  RecordProperty("equal_weights_rms_mm", std::to_string(without.rms_mm));
}

// ---------------------------------------------------------------------------------------------
// Colours

TEST(MergeTsdf, TextureColoursAreCarriedToTheVertices) {
  ViewSettings settings;
  settings.texture = true;
  const SurfaceMesh mesh = MergeTsdf(Views(settings), {});
  ASSERT_EQ(mesh.colors.size(), mesh.VertexCount());
  // The texture is the smooth field 128 + 100 (p − c) / R, 4 DN/mm: interpolation over a
  // pixel footprint and a voxel (0.33 mm) moves it by < 1.5 DN, the 8-bit texture and output
  // each round by 0.5 DN.
  double max_error = 0.0, sum_error = 0.0;
  for (std::size_t v = 0; v < mesh.VertexCount(); ++v) {
    const Eigen::Vector3d expected =
        merge_test::SurfaceColor(kScene, mesh.vertices[v].cast<double>());
    const double error = (mesh.colors[v].cast<double>() - expected).cwiseAbs().maxCoeff();
    max_error = std::max(max_error, error);
    sum_error += error;
  }
  EXPECT_LT(max_error, 3.0);
  EXPECT_LT(sum_error / mesh.VertexCount(), 1.0);
  RecordProperty("max_colour_error_dn", std::to_string(max_error));
  RecordProperty("mean_colour_error_dn", std::to_string(sum_error / mesh.VertexCount()));
}

TEST(MergeTsdf, GreyTexturesGiveGreyColoursAndColoursCanBeOff) {
  std::vector<MergeView> views = Views();
  for (MergeView& view : views) view.map.texture = cv::Mat(view.map.xyz.size(), CV_32FC1, 77.0f);
  const SurfaceMesh grey = MergeTsdf(views, {});
  ASSERT_EQ(grey.colors.size(), grey.VertexCount());
  for (const Rgb8& c : grey.colors) ASSERT_EQ(c, Rgb8(77, 77, 77));
  TsdfOptions options;
  options.colors = false;
  EXPECT_TRUE(MergeTsdf(views, options).colors.empty());
  EXPECT_TRUE(MergeTsdf(Views(), {}).colors.empty());  // no texture, no colours.
}

TEST(MergeTsdf, ProgressReportsIntegrationPerViewThenExtraction) {
  std::vector<std::pair<std::string, double>> calls;
  MergeTsdf(Views(), {}, nullptr, [&](std::string_view stage, double fraction) {
    calls.emplace_back(std::string(stage), fraction);
  });
  ASSERT_FALSE(calls.empty());
  EXPECT_EQ(calls.front(), std::make_pair(std::string("TSDF integration"), 0.0));
  EXPECT_EQ(calls.back(), std::make_pair(std::string("TSDF extraction"), 1.0));
  long integration_steps = 0;
  for (const auto& [stage, fraction] : calls) {
    integration_steps += stage == "TSDF integration" && fraction > 0.0 && fraction < 1.0;
  }
  EXPECT_EQ(integration_steps, 7);  // views 1..7 of 8; the 8th is the final 1.0.
}

// ---------------------------------------------------------------------------------------------
// The streaming volume

TEST(TsdfVolume, ViewsOneAtATimeGiveTheBatchResult) {
  const std::vector<MergeView> views = Views();
  const TsdfOptions resolved = ResolveTsdfOptions(views, {});
  TsdfVolume volume(resolved);
  for (const MergeView& view : views) volume.Integrate(view);
  EXPECT_EQ(volume.ViewCount(), 8);
  const SurfaceMesh streamed = volume.ExtractMesh();
  const SurfaceMesh batch = MergeTsdf(views, {});
  ASSERT_EQ(streamed.VertexCount(), batch.VertexCount());
  EXPECT_EQ(streamed.vertices, batch.vertices);
  EXPECT_EQ(streamed.triangles, batch.triangles);
}

TEST(TsdfVolume, RemovingAViewGivesTheVolumeWithoutIt) {
  const std::vector<MergeView> views = Views();
  const TsdfOptions resolved = ResolveTsdfOptions(views, {});
  TsdfVolume without(resolved), removed(resolved);
  for (int k = 0; k < 7; ++k) without.Integrate(views[k]);
  for (const MergeView& view : views) removed.Integrate(view);
  removed.Remove(views[7]);
  EXPECT_EQ(removed.ViewCount(), 7);
  // The weighted means are subtracted again: every voxel as without the view to float
  // rounding (|Δtsdf| of a few 1e-7 relative; far below a voxel in position).
  const double h = resolved.voxel_mm;
  long compared = 0;
  for (double x = -kScene.radius_mm - 1.0; x <= kScene.radius_mm + 1.0; x += h) {
    const Eigen::Vector3d p(x, 0.3 * h, 0.7 * h);
    double a = 0.0, wa = 0.0, b = 0.0, wb = 0.0;
    const bool seen_a = without.Sample(p, &a, &wa);
    const bool seen_b = removed.Sample(p, &b, &wb);
    ASSERT_EQ(seen_a, seen_b) << p.transpose();
    if (!seen_a) continue;
    EXPECT_NEAR(a, b, 1e-5) << p.transpose();
    EXPECT_NEAR(wa, wb, 1e-4 * wa) << p.transpose();
    ++compared;
  }
  EXPECT_GT(compared, 10);
  const SurfaceMesh a = without.ExtractMesh(), b = removed.ExtractMesh();
  EXPECT_EQ(a.VertexCount(), b.VertexCount());
  TsdfVolume empty(resolved);
  EXPECT_EQ(testing::ErrorMessage([&] { empty.Remove(views[0]); }),
            "merge: no view has been integrated, none can be removed");
}

TEST(TsdfVolume, AutomaticOptionsComeFromTheFirstView) {
  const std::vector<MergeView> views = Views();
  TsdfVolume volume;
  EXPECT_EQ(volume.Options().voxel_mm, 0.0);
  volume.Integrate(views[0]);
  const TsdfOptions first = ResolveTsdfOptions(std::span<const MergeView>(views.data(), 1), {});
  EXPECT_EQ(volume.Options().voxel_mm, first.voxel_mm);
  EXPECT_EQ(volume.Report().voxel_mm, first.voxel_mm);
  volume.Reset();
  EXPECT_EQ(volume.ViewCount(), 0);
  EXPECT_EQ(volume.Options().voxel_mm, 0.0);
}

TEST(TsdfVolume, SampleGivesTheDistanceToTheSurface) {
  const std::vector<MergeView> views = Views();
  TsdfVolume volume(ResolveTsdfOptions(views, {}));
  for (const MergeView& view : views) volume.Integrate(view);
  const double h = volume.Options().voxel_mm;
  // Voxel centres along the ray of view 0 (the +x axis): their distance to the sphere is
  // d = x − R. View 0 sees them head-on and measures d; the views at 60° measure the distance
  // to the tangent plane at the point their ray hits, which on a convex surface is shorter
  // than d, so the fused value has the sign of d, vanishes with it and is up to ~15 % short
  // at 1 mm (measured 13 %).
  long sampled = 0;
  for (double x = kScene.radius_mm - 1.0; x <= kScene.radius_mm + 1.0; x += h) {
    const Eigen::Vector3d centre((std::floor(x / h) + 0.5) * h, 0.5 * h, 0.5 * h);
    double sdf = 0.0, weight = 0.0;
    ASSERT_TRUE(volume.Sample(centre, &sdf, &weight)) << centre.transpose();
    EXPECT_GT(weight, 0.0);
    const double d = centre.norm() - kScene.radius_mm;
    EXPECT_NEAR(sdf, d, 0.005 + 0.2 * std::abs(d)) << centre.transpose();
    EXPECT_GT(sdf * d, 0.0) << centre.transpose();
    ++sampled;
  }
  EXPECT_GE(sampled, 5);
  double sdf = 0.0;
  EXPECT_FALSE(volume.Sample(Eigen::Vector3d(0, 0, 0), &sdf, nullptr));  // far inside.
}

TEST(TsdfVolume, MinWeightDropsSurfaceSeenByFewViews) {
  const std::vector<MergeView> views = Views();
  TsdfOptions options = ResolveTsdfOptions(views, {});
  TsdfVolume volume(options);
  for (const MergeView& view : views) volume.Integrate(view);
  TsdfReport all, some;
  const SurfaceMesh full = volume.ExtractMesh(&all);
  options.min_weight = 3.0;  // three observations at σ_ref (weights are 1 here).
  TsdfVolume strict(options);
  for (const MergeView& view : views) strict.Integrate(view);
  const SurfaceMesh part = strict.ExtractMesh(&some);
  EXPECT_LT(some.observed_voxels, all.observed_voxels);
  EXPECT_LT(part.VertexCount(), full.VertexCount());
  EXPECT_GT(SummarizeTopology(part).boundary_edges, 0);
}

TEST(TsdfVolume, MemoryCapThrowsBeforeChangingTheVolume) {
  const std::vector<MergeView> views = Views();
  TsdfOptions options = ResolveTsdfOptions(views, {});
  long after_one = 0;
  {
    TsdfVolume probe(options);
    probe.Integrate(views[0]);
    after_one = probe.Report().voxels;
  }
  options.max_voxels = after_one;
  TsdfVolume volume(options);
  volume.Integrate(views[0]);
  const std::string message = testing::ErrorMessage([&] { volume.Integrate(views[3]); });
  EXPECT_EQ(message.rfind("merge: the volume would need ", 0), 0u) << message;
  EXPECT_NE(message.find(" M voxels (max_voxels = "), std::string::npos) << message;
  char suffix[96];
  std::snprintf(suffix,
                sizeof(suffix),
                "; use a larger voxel_mm (now %g mm) or raise max_voxels",
                options.voxel_mm);
  EXPECT_NE(message.find(suffix), std::string::npos) << message;
  EXPECT_EQ(volume.ViewCount(), 1);
  EXPECT_EQ(volume.Report().voxels, after_one);
  EXPECT_GT(volume.ExtractMesh().VertexCount(), 0u);
}

// ---------------------------------------------------------------------------------------------
// Errors

TEST(MergeTsdfErrors, ViewsAndOptionsAreCheckedWithClearMessages) {
  const std::vector<MergeView> good = Views();
  const auto merge = [](std::vector<MergeView> views, TsdfOptions options = {}) {
    return testing::ErrorMessage([&] { MergeTsdf(views, options); });
  };
  EXPECT_EQ(merge({}), "merge: no views");
  {
    std::vector<MergeView> views = good;
    views[2].map.valid = cv::Mat(240, 320, CV_8UC1, cv::Scalar(0));  // new data: Mats share it.
    EXPECT_EQ(merge(views), "merge: view 2 has no valid points");
  }
  {
    std::vector<MergeView> views = good;
    views[1].sigma = cv::Mat(120, 160, CV_32FC1, 0.1f);
    EXPECT_EQ(merge(views),
              "merge: view 1: sigma must be 240×320 CV_32FC1 like the map, got 120×160 CV_32FC1");
    views[1].sigma = cv::Mat(240, 320, CV_64FC1, 0.1);
    EXPECT_EQ(merge(views),
              "merge: view 1: sigma must be 240×320 CV_32FC1 like the map, got 240×320 CV_64FC1");
    views[1].sigma = cv::Mat(240, 320, CV_32FC1, 0.0f);  // no pixel with a usable σ.
    EXPECT_EQ(merge(views), "merge: view 1 has no valid points");
  }
  {
    std::vector<MergeView> views = good;
    views[3].world_from_view.translation().x() = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(merge(views), "merge: view 3: world_from_view is not finite");
    views[3] = good[3];
    views[3].world_from_view.linear() *= 2.0;
    EXPECT_EQ(merge(views),
              "merge: view 3: world_from_view is not a rotation and translation (|RᵀR − I| = "
              "5.19615, det R = 8)");
  }
  {
    std::vector<MergeView> views = good;
    views[0].camera.width = 640;
    views[0].camera.height = 480;
    EXPECT_EQ(merge(views), "merge: view 0: camera is 640×480 px but the map is 320×240");
    views[0] = good[0];
    views[0].camera.K(0, 0) = -5.0;
    std::string why;
    ASSERT_FALSE(views[0].camera.IsValid(&why));
    EXPECT_EQ(merge(views), "merge: view 0: camera: " + why);
    views[0] = good[0];
    views[0].view.direction = Eigen::Vector3f(0, 0, 1);
    EXPECT_EQ(merge(views), "merge: view 0: telecentric views (view.direction) are not supported");
    views[0] = good[0];
    views[0].map.xyz = cv::Mat(240, 320, CV_32FC1, 1.0f);
    EXPECT_EQ(merge(views).rfind("merge: view 0: ", 0), 0u);
  }
  const auto option = [&](auto set) {
    TsdfOptions options;
    set(options);
    return merge(good, options);
  };
  EXPECT_EQ(option([](TsdfOptions& o) { o.voxel_mm = -1; }),
            "merge: voxel_mm must be >= 0 and finite, got -1");
  EXPECT_EQ(option([](TsdfOptions& o) { o.truncation_mm = NAN; }),
            "merge: truncation_mm must be >= 0 and finite, got nan");
  EXPECT_EQ(option([](TsdfOptions& o) { o.voxel_mm = 0.5, o.truncation_mm = 0.1; }),
            "merge: truncation_mm (0.1) must be >= voxel_mm (0.5)");
  EXPECT_EQ(option([](TsdfOptions& o) { o.reference_sigma_mm = -1; }),
            "merge: reference_sigma_mm must be >= 0 and finite, got -1");
  EXPECT_EQ(option([](TsdfOptions& o) { o.min_weight = -1; }),
            "merge: min_weight must be >= 0 and finite, got -1");
  EXPECT_EQ(option([](TsdfOptions& o) { o.block_resolution = 2; }),
            "merge: block_resolution must be in [4, 64], got 2");
  EXPECT_EQ(option([](TsdfOptions& o) { o.max_voxels = 0; }),
            "merge: max_voxels must be >= 1, got 0");
  EXPECT_EQ(testing::ErrorMessage([] { TsdfVolume volume(TsdfOptions{.voxel_mm = -1}); }),
            "merge: voxel_mm must be >= 0 and finite, got -1");
  EXPECT_EQ(testing::ErrorMessage([] { TsdfVolume().ExtractMesh(); }),
            "merge: the volume holds no surface (no view integrated)");
}

TEST(MergeTsdfErrors, TooSmallAVoxelHitsTheMemoryCap) {
  TsdfOptions options;
  options.voxel_mm = 0.01;  // 2500 voxels across the sphere.
  options.max_voxels = 10'000'000;
  const std::string message = testing::ErrorMessage([&] { MergeTsdf(Views(), options); });
  EXPECT_EQ(message.rfind("merge: the volume would need ", 0), 0u) << message;
  EXPECT_NE(message.find("(max_voxels = 10 M); use a larger voxel_mm (now 0.01 mm) or raise "
                         "max_voxels"),
            std::string::npos)
      << message;
}

TEST(MergeTsdfErrors, SamplingNames) {
  EXPECT_EQ(ParseTsdfSampling("nearest"), TsdfSampling::kNearest);
  EXPECT_EQ(ParseTsdfSampling(ToString(TsdfSampling::kBilinear)), TsdfSampling::kBilinear);
  EXPECT_EQ(testing::ErrorMessage([] { ParseTsdfSampling("cubic"); }),
            "unknown TSDF sampling \"cubic\" (expected one of nearest, bilinear)");
}

}  // namespace
}  // namespace fringe
