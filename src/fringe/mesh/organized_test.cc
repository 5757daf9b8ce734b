#include "fringe/mesh/organized.h"

#include "fringe/core/error.h"
#include "fringe/mesh/mesh_test_util.h"
#include "fringe/mesh/topology.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <random>

namespace fringe {
namespace {

using mesh_test::MapOf;
using mesh_test::TiltedPlane;

constexpr int kW = 64;
constexpr int kH = 48;
constexpr float kFocal = 800.0f;

TEST(OrganizedTriangulationTest, FullPlaneGivesTwoTrianglesPerCellFacingTheCamera) {
  const OrganizedMap map = MapOf(kW, kH, kFocal, TiltedPlane(300.0f, 0.3));
  OrganizedTriangulationSummary summary;
  const SurfaceMesh mesh = TriangulateOrganizedMap(map, {}, &summary);
  EXPECT_EQ(mesh.VertexCount(), static_cast<std::size_t>(kW * kH));
  EXPECT_EQ(mesh.TriangleCount(), static_cast<std::size_t>(2 * (kW - 1) * (kH - 1)));
  EXPECT_EQ(summary.rejected_edge + summary.rejected_obliquity + summary.rejected_depth_jump, 0);
  EXPECT_TRUE(mesh.IsValid());
  // Every face and vertex normal faces the camera at the origin.
  const std::vector<Eigen::Vector3f> faces = ComputeFaceNormals(mesh);
  for (std::size_t t = 0; t < faces.size(); ++t) {
    ASSERT_LT(faces[t].dot(mesh.vertices[mesh.triangles[t](0)]), 0.0f) << t;
  }
  ASSERT_EQ(mesh.normals.size(), mesh.VertexCount());
  const Eigen::Vector3f truth(
      static_cast<float>(std::sin(0.3)), 0.0f, -static_cast<float>(std::cos(0.3)));
  for (const Eigen::Vector3f& n : mesh.normals) ASSERT_GT(n.dot(truth), 0.99999f);
  // An open sheet: one boundary loop around the image.
  EXPECT_EQ(SummarizeTopology(mesh).boundary_loops, 1);
  EXPECT_EQ(SummarizeTopology(mesh).non_manifold_edges, 0);
}

TEST(OrganizedTriangulationTest, HolesStayHolesAndCarryPixelsTextureQuality) {
  OrganizedMap map = MapOf(kW, kH, kFocal, TiltedPlane(300.0f, 0.0));
  for (int r = 20; r < 26; ++r) {
    for (int c = 30; c < 40; ++c) map.valid.at<std::uint8_t>(r, c) = 0;
  }
  map.texture.create(kH, kW, CV_8UC3);
  map.quality.create(kH, kW, CV_32FC1);
  for (int r = 0; r < kH; ++r) {
    for (int c = 0; c < kW; ++c) {
      map.texture.at<cv::Vec3b>(r, c) = cv::Vec3b(static_cast<uchar>(c), static_cast<uchar>(r), 7);
      map.quality.at<float>(r, c) = static_cast<float>(r * 1000 + c);
    }
  }
  const SurfaceMesh mesh = TriangulateOrganizedMap(map);
  EXPECT_EQ(mesh.VertexCount(), static_cast<std::size_t>(kW * kH - 60));
  // Cells touching a missing pixel lose both triangles; the cells at the hole's corners keep
  // one (three usable pixels): (6+1)·(10+1) cells touch the hole, 4 of them by a corner.
  EXPECT_EQ(mesh.TriangleCount(),
            static_cast<std::size_t>(2 * (kW - 1) * (kH - 1) - 2 * 7 * 11 + 4));
  EXPECT_EQ(SummarizeTopology(mesh).boundary_loops, 2);
  for (std::size_t v = 0; v < mesh.VertexCount(); ++v) {
    const Eigen::Vector2i px = mesh.pixels[v];
    ASSERT_EQ(mesh.colors[v], Rgb8(7, static_cast<uchar>(px.y()), static_cast<uchar>(px.x())));
    ASSERT_EQ(mesh.quality[v], static_cast<float>(px.y() * 1000 + px.x()));
    ASSERT_FLOAT_EQ(mesh.uvs[v].x(), (px.x() + 0.5f) / kW);
    ASSERT_FLOAT_EQ(mesh.uvs[v].y(), (px.y() + 0.5f) / kH);
  }
  EXPECT_EQ(mesh.texture.type(), CV_8UC3);
}

TEST(OrganizedTriangulationTest, DepthJumpIsNotBridged) {
  // Two planes 20 mm apart, the step between columns 31 and 32: the 47 cells on the step are
  // cut by the edge test (an edge of ~20 mm against a footprint of ~0.4 mm).
  const OrganizedMap map =
      MapOf(kW, kH, kFocal, [](float x, float) { return x < 0.0f ? 300.0f : 320.0f; });
  OrganizedTriangulationSummary summary;
  const SurfaceMesh mesh = TriangulateOrganizedMap(map, {}, &summary);
  EXPECT_EQ(summary.rejected_edge, 2 * (kH - 1));
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const float z0 = mesh.vertices[t(0)].z();
    ASSERT_NEAR(mesh.vertices[t(1)].z(), z0, 1e-3f);
    ASSERT_NEAR(mesh.vertices[t(2)].z(), z0, 1e-3f);
  }
  // The depth-jump test alone does the same with the edge test opened up.
  OrganizedTriangulationOptions options;
  options.max_edge_footprints = 1e6;
  options.max_depth_jump_mm = 5.0;
  options.max_obliquity_deg = 90.0;
  TriangulateOrganizedMap(map, options, &summary);
  EXPECT_EQ(summary.rejected_edge, 0);
  EXPECT_EQ(summary.rejected_depth_jump, 2 * (kH - 1));
}

TEST(OrganizedTriangulationTest, ObliquityThresholdSeparatesGrazingFromSteepSurfaces) {
  OrganizedTriangulationOptions options;
  options.max_edge_footprints = 1e6;  // isolate the obliquity test
  options.max_obliquity_deg = 80.0;
  OrganizedTriangulationSummary summary;
  // A plane tilted 70° from facing the camera: every ray meets it at 70° ± the half field of
  // view (2.3°), below 80°: all kept.
  TriangulateOrganizedMap(
      MapOf(kW, kH, kFocal, TiltedPlane(300.0f, 70.0 * M_PI / 180.0)), options, &summary);
  EXPECT_EQ(summary.rejected_obliquity, 0);
  EXPECT_EQ(summary.triangles, 2 * (kW - 1) * (kH - 1));
  // Tilted 85°: 85° ± 2.3° > 80° everywhere: none kept.
  TriangulateOrganizedMap(
      MapOf(kW, kH, kFocal, TiltedPlane(300.0f, 85.0 * M_PI / 180.0)), options, &summary);
  EXPECT_EQ(summary.triangles, 0);
  EXPECT_EQ(summary.rejected_obliquity, 2 * (kW - 1) * (kH - 1));
}

TEST(OrganizedTriangulationTest, ParallelViewAndMirroredImagesStillFaceTheViewer) {
  // A reference-plane style frame: z up towards a camera far above, image rows going +y.
  OrganizedMap map;
  map.xyz.create(kH, kW, CV_32FC3);
  for (int r = 0; r < kH; ++r) {
    for (int c = 0; c < kW; ++c) {
      const float x = 0.1f * c, y = 0.1f * r;
      map.xyz.at<cv::Vec3f>(r, c) = cv::Vec3f(x, y, 2.0f * std::sin(x));
    }
  }
  OrganizedTriangulationOptions options;
  options.view.direction = Eigen::Vector3f(0, 0, -1);  // looking down
  const SurfaceMesh mesh = TriangulateOrganizedMap(map, options);
  EXPECT_EQ(mesh.TriangleCount(), static_cast<std::size_t>(2 * (kW - 1) * (kH - 1)));
  for (const Eigen::Vector3f& n : ComputeFaceNormals(mesh)) ASSERT_GT(n.z(), 0.0f);
}

TEST(OrganizedTriangulationTest, BadInputNamesTheProblem) {
  OrganizedMap map;
  EXPECT_THAT(
      [&] { TriangulateOrganizedMap(map); },
      ::testing::ThrowsMessage<InvalidArgumentError>("organized triangulation: empty XYZ map"));
  map.xyz = cv::Mat(4, 4, CV_32FC1, cv::Scalar(1));
  EXPECT_THAT(
      [&] { TriangulateOrganizedMap(map); },
      ::testing::ThrowsMessage<InvalidArgumentError>(
          "organized triangulation: the XYZ map must be 3-channel float32 (CV_32FC3), got type 5"));
  map.xyz = cv::Mat(4, 4, CV_32FC3, cv::Scalar(1, 1, 1));
  map.valid = cv::Mat(3, 4, CV_8UC1, cv::Scalar(1));
  EXPECT_THAT([&] { TriangulateOrganizedMap(map); },
              ::testing::ThrowsMessage<InvalidArgumentError>(
                  "organized triangulation: the validity map is 4x3, the XYZ map 4x4"));
  map.valid.release();
  OrganizedTriangulationOptions options;
  options.max_obliquity_deg = 95.0;
  EXPECT_THAT([&] { TriangulateOrganizedMap(map, options); },
              ::testing::ThrowsMessage<InvalidArgumentError>(
                  "organized triangulation: max_obliquity_deg must be in (0, 90], got 95.000000"));
  options = {};
  options.max_edge_footprints = 1.0;
  EXPECT_THAT([&] { TriangulateOrganizedMap(map, options); },
              ::testing::ThrowsMessage<InvalidArgumentError>(
                  ::testing::HasSubstr("max_edge_footprints must be > 1")));
  // All pixels invalid: an empty mesh, no throw.
  map.xyz.setTo(cv::Scalar(NAN, NAN, NAN));
  EXPECT_EQ(TriangulateOrganizedMap(map).VertexCount(), 0u);
}

// Oracle: the branch-free path for cells with four usable pixels gives the general path's
// mesh bit for bit (a depth-jump limit that never triggers sends every cell through the
// general one), on a map with noise, steps, grazing slopes and holes.
TEST(OrganizedTriangulationTest, FastPathEqualsGeneralPath) {
  std::mt19937 rng(17);
  std::normal_distribution<float> noise(0.0f, 0.05f);
  OrganizedMap map = MapOf(160, 120, kFocal, [&](float x, float y) {
    const float step = x > 0.05f ? 15.0f : 0.0f;                  // a depth jump
    const float slope = y > 0.04f ? 824.0f * (y - 0.04f) : 0.0f;  // a ramp at ~70°
    return 300.0f + step + slope + noise(rng);
  });
  for (int r = 40; r < 50; ++r) {
    for (int c = 60; c < 75; ++c) map.valid.at<std::uint8_t>(r, c) = (r + c) % 3 == 0;
  }
  OrganizedTriangulationOptions fast_options;
  fast_options.max_obliquity_deg = 60.0;  // the ramp fails this one, the step the edge test
  OrganizedTriangulationOptions general = fast_options;
  general.max_depth_jump_mm = 1e9;
  OrganizedTriangulationSummary fast_summary, general_summary;
  const SurfaceMesh fast = TriangulateOrganizedMap(map, fast_options, &fast_summary);
  const SurfaceMesh reference = TriangulateOrganizedMap(map, general, &general_summary);
  EXPECT_GT(fast_summary.rejected_edge, 0);
  EXPECT_GT(fast_summary.rejected_obliquity, 0);
  EXPECT_EQ(fast_summary.rejected_edge, general_summary.rejected_edge);
  EXPECT_EQ(fast_summary.rejected_obliquity, general_summary.rejected_obliquity);
  ASSERT_EQ(fast.triangles, reference.triangles);
  ASSERT_EQ(fast.vertices, reference.vertices);
  ASSERT_EQ(fast.normals.size(), reference.normals.size());
  for (std::size_t v = 0; v < fast.normals.size(); ++v) {
    ASSERT_EQ(fast.normals[v], reference.normals[v]) << v;
  }
}

TEST(OrganizedTriangulationTest, CloudKeepsEveryUsablePixel) {
  OrganizedMap map = MapOf(kW, kH, kFocal, TiltedPlane(300.0f, 0.0));
  map.valid.at<std::uint8_t>(5, 5) = 0;
  const SurfaceMesh cloud = OrganizedMapToCloud(map);
  EXPECT_EQ(cloud.VertexCount(), static_cast<std::size_t>(kW * kH - 1));
  EXPECT_FALSE(cloud.HasTriangles());
  EXPECT_EQ(cloud.normals.size(), cloud.VertexCount());
}

}  // namespace
}  // namespace fringe
