#include "fringe/mesh/surface_mesh.h"

#include "fringe/core/error.h"
#include "fringe/mesh/mesh_test_util.h"
#include "fringe/mesh/topology.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

namespace fringe {
namespace {

using ::testing::HasSubstr;

// A regular tetrahedron, outward counter-clockwise: closed, 6 edges, 4 faces.
SurfaceMesh Tetrahedron() {
  SurfaceMesh mesh;
  mesh.vertices = {{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}};
  mesh.triangles = {{0, 1, 2}, {0, 3, 1}, {0, 2, 3}, {1, 3, 2}};
  return mesh;
}

SurfaceMesh Grid(int n) { return mesh_test::GridMesh(n); }

TEST(SurfaceMeshTest, ValidityNamesWhatIsWrong) {
  std::string why;
  SurfaceMesh empty;
  EXPECT_FALSE(empty.IsValid(&why));
  EXPECT_EQ(why, "no vertices");

  SurfaceMesh mesh = Tetrahedron();
  EXPECT_TRUE(mesh.IsValid(&why));
  mesh.triangles.emplace_back(0, 1, 12);
  EXPECT_FALSE(mesh.IsValid(&why));
  EXPECT_EQ(why, "triangles[4]: index 12 >= 4 vertices");

  mesh = Tetrahedron();
  mesh.triangles.emplace_back(2, 2, 1);
  EXPECT_FALSE(mesh.IsValid(&why));
  EXPECT_EQ(why, "triangles[4] is degenerate (vertex 2 twice)");

  mesh = Tetrahedron();
  mesh.vertices[2].x() = std::nanf("");
  EXPECT_FALSE(mesh.IsValid(&why));
  EXPECT_THAT(why, HasSubstr("vertices[2] is not finite"));

  mesh = Tetrahedron();
  mesh.colors.resize(3);
  EXPECT_FALSE(mesh.IsValid(&why));
  EXPECT_EQ(why, "colors: 3 entries for 4 vertices");
  try {
    CheckMesh(mesh, "tooth.ply");
    FAIL() << "no throw";
  } catch (const InvalidArgumentError& e) {
    EXPECT_STREQ(e.what(), "tooth.ply: colors: 3 entries for 4 vertices");
  }
}

TEST(SurfaceMeshTest, VertexNormalsOfATetrahedronPointOutwards) {
  SurfaceMesh mesh = Tetrahedron();
  ComputeVertexNormals(&mesh);
  ASSERT_EQ(mesh.normals.size(), 4u);
  for (int v = 0; v < 4; ++v) {
    // By symmetry the vertex normal is the direction of the vertex from the centroid.
    EXPECT_NEAR(mesh.normals[v].dot(mesh.vertices[v].normalized()), 1.0f, 1e-6f) << v;
  }
  for (const Eigen::Vector3f& n : ComputeFaceNormals(mesh)) EXPECT_NEAR(n.norm(), 1.0f, 1e-6f);
}

TEST(SurfaceMeshTest, SelectVerticesDropsTrianglesAndRenumbersAttributes) {
  SurfaceMesh mesh = Tetrahedron();
  mesh.quality = {10, 11, 12, 13};
  const SurfaceMesh kept = SelectVertices(mesh, {1, 0, 1, 1});
  ASSERT_EQ(kept.VertexCount(), 3u);
  ASSERT_EQ(kept.TriangleCount(), 1u);  // only (0, 2, 3) avoids vertex 1
  EXPECT_EQ(kept.triangles[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(kept.quality, (std::vector<float>{10, 12, 13}));
  EXPECT_TRUE(kept.IsValid());
  EXPECT_THROW(SelectVertices(mesh, {1, 1}), InvalidArgumentError);

  const SurfaceMesh one = SelectTriangles(mesh, {0, 0, 0, 1});
  EXPECT_EQ(one.VertexCount(), 3u);
  EXPECT_EQ(one.quality, (std::vector<float>{11, 12, 13}));
}

TEST(SurfaceMeshTest, TransformMovesVerticesAndRotatesNormals) {
  SurfaceMesh mesh = Tetrahedron();
  ComputeVertexNormals(&mesh);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  pose.translation() = Eigen::Vector3d(10, 20, 30);
  SurfaceMesh moved = mesh;
  TransformMesh(&moved, pose, 2.0);
  for (int v = 0; v < 4; ++v) {
    const Eigen::Vector3d expected = pose * (2.0 * mesh.vertices[v].cast<double>());
    EXPECT_LT((moved.vertices[v].cast<double>() - expected).norm(), 1e-5);
    EXPECT_NEAR(moved.normals[v].norm(), 1.0f, 1e-6f);
  }
  EXPECT_NEAR(SurfaceArea(moved), 4.0 * SurfaceArea(mesh), 1e-4);
  EXPECT_THROW(TransformMesh(&moved, pose, 0.0), InvalidArgumentError);
}

TEST(TopologyTest, ClosedTetrahedronAndOpenGrid) {
  const TopologySummary closed = SummarizeTopology(Tetrahedron());
  EXPECT_EQ(closed.edges, 6);
  EXPECT_EQ(closed.boundary_edges, 0);
  EXPECT_TRUE(closed.closed());

  const int n = 5;
  const SurfaceMesh grid = Grid(n);
  const EdgeTopology topology = BuildEdgeTopology(grid);
  // Edges of an n × n grid with one diagonal per cell: 2 n (n − 1) + (n − 1)².
  EXPECT_EQ(topology.edges.size(), static_cast<std::size_t>(2 * n * (n - 1) + (n - 1) * (n - 1)));
  const std::vector<std::vector<int>> loops = BoundaryLoops(grid, topology);
  ASSERT_EQ(loops.size(), 1u);
  EXPECT_EQ(loops[0].size(), static_cast<std::size_t>(4 * (n - 1)));
  // Counter-clockwise about +z (the normal side): positive signed area.
  double area2 = 0.0;
  for (std::size_t i = 0; i < loops[0].size(); ++i) {
    const Eigen::Vector3f& a = grid.vertices[loops[0][i]];
    const Eigen::Vector3f& b = grid.vertices[loops[0][(i + 1) % loops[0].size()]];
    area2 += a.x() * b.y() - b.x() * a.y();
  }
  EXPECT_NEAR(area2 / 2.0, (n - 1) * (n - 1), 1e-9);

  const VertexNeighbours ring = BuildVertexNeighbours(grid);
  EXPECT_EQ(ring.Of(2 * n + 2).size(), 6u);  // interior vertex of the regular grid
  EXPECT_EQ(ring.Of(0).size(), 3u);          // corner with the diagonal
  const VertexFaces faces = BuildVertexFaces(grid);
  EXPECT_EQ(faces.Of(2 * n + 2).size(), 6u);
  const auto across = TriangleNeighbours(grid, topology);
  int boundary_sides = 0;
  for (const auto& t : across) {
    for (int f : t) boundary_sides += f < 0;
  }
  EXPECT_EQ(boundary_sides, 4 * (n - 1));
}

}  // namespace
}  // namespace fringe
