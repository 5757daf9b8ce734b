#include "fringe/mesh/section.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/mesh/mesh_test_util.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

namespace fringe {
namespace {

SurfaceMesh Icosphere(double radius, int level, const Eigen::Vector3d& centre = {0, 0, 0}) {
  return mesh_test::IcosphereMesh(radius, level, centre);
}

SurfaceMesh Grid(int n) { return mesh_test::GridMesh(n); }

double Length(const SectionPolyline& polyline) {
  double length = 0.0;
  for (std::size_t i = 1; i < polyline.points.size(); ++i) {
    length += (polyline.points[i] - polyline.points[i - 1]).norm();
  }
  if (polyline.closed) length += (polyline.points.front() - polyline.points.back()).norm();
  return length;
}

// The largest angle an edge of the mesh subtends at `centre`.
double MaxEdgeAngle(const SurfaceMesh& mesh, const Eigen::Vector3d& centre) {
  double worst = 0.0;
  for (const Eigen::Vector3i& f : mesh.triangles) {
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector3d a = mesh.vertices[f(i)].cast<double>() - centre;
      const Eigen::Vector3d b = mesh.vertices[f((i + 1) % 3)].cast<double>() - centre;
      worst = std::max(worst, std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)));
    }
  }
  return worst;
}

std::string ReadFile(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::size_t Count(const std::string& text, const std::string& what) {
  std::size_t count = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) {
    ++count;
  }
  return count;
}

// Whether the XML's elements nest properly (a minimal check: every <name ...> is closed by
// </name> or ends in />, comments and the declaration aside).
bool WellFormed(const std::string& xml) {
  std::vector<std::string> open;
  for (std::size_t at = xml.find('<'); at != std::string::npos; at = xml.find('<', at + 1)) {
    const std::size_t end = xml.find('>', at);
    if (end == std::string::npos) return false;
    const std::string tag = xml.substr(at + 1, end - at - 1);
    if (tag.empty() || tag[0] == '?' || tag[0] == '!') continue;
    if (tag[0] == '/') {
      if (open.empty() || open.back() != tag.substr(1)) return false;
      open.pop_back();
    } else if (tag.back() != '/') {
      open.push_back(tag.substr(0, tag.find_first_of(" \n")));
    }
  }
  return open.empty();
}

// ---------------------------------------------------------------------------------------------

TEST(SectionTest, BadPlanesSayWhy) {
  SectionPlane plane;
  plane.normal = Eigen::Vector3d::Zero();
  EXPECT_THROW_MSG(SectionMesh(Grid(3), plane),
                   InvalidArgumentError,
                   "section plane: normal must be non-zero and finite, got (0, 0, 0)");
  try {
    WriteSectionCsv({}, plane, testing::TempDir() / "a.csv");
    FAIL() << "no throw";
  } catch (const InvalidArgumentError& e) {
    EXPECT_STREQ(e.what(), "section plane: normal must be non-zero and finite, got (0, 0, 0)");
  }
  plane = {};
  plane.point.x() = std::nan("");
  EXPECT_THROW_MSG(SectionMesh(Grid(3), plane),
                   InvalidArgumentError,
                   "section plane: point must be finite, got (nan, 0, 0)");
  EXPECT_THROW_MSG(WriteSectionSvg({}, {}, testing::TempDir() / "no" / "such" / "a.svg"),
                   IoError,
                   "a.svg: cannot open for writing");
}

TEST(SectionTest, BasisIsRightHandedAsDocumented) {
  const auto basis = [](const Eigen::Vector3d& normal) {
    SectionPlane plane;
    plane.normal = normal;
    Eigen::Vector3d u, v;
    SectionPlaneBasis(plane, &u, &v);
    return std::make_pair(u, v);
  };
  EXPECT_EQ(basis({0, 0, 2}), std::make_pair(Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0)));
  EXPECT_EQ(basis({0, 1, 0}), std::make_pair(Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 0, -1)));
  EXPECT_EQ(basis({3, 0, 0}), std::make_pair(Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, 0, 1)));
  const Eigen::Vector3d n = Eigen::Vector3d(1, -2, 0.5).normalized();
  const auto [u, v] = basis(n * 7);
  EXPECT_NEAR(u.norm(), 1.0, 1e-12);
  EXPECT_NEAR(u.dot(n), 0.0, 1e-12);
  EXPECT_LT((u.cross(v) - n).norm(), 1e-12);
}

// A sphere of radius R cut at distance d from its centre: one closed polyline, every point on
// the plane, at a distance from the circle's centre between sqrt((R − δ)² − d²) and
// sqrt(R² − d²), δ = R(1 − cos(θ/2)) the chord error of the longest edge (angle θ): the
// points lie on mesh edges, whose chords dip below the sphere by at most δ. The loop runs
// counter-clockwise about the normal (positive area in (u, v)); its length is close to
// 2π sqrt(R² − d²).
TEST(SectionTest, SphereGivesOneClosedCircleWithinTheChordError) {
  constexpr double kRadius = 10.0, kDistance = 3.0;
  const Eigen::Vector3d centre(2, -1, 50);
  const SurfaceMesh sphere = Icosphere(kRadius, 4, centre);
  const double chord = kRadius * (1.0 - std::cos(MaxEdgeAngle(sphere, centre) / 2.0));
  for (const Eigen::Vector3d& normal :
       {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 2, 2), Eigen::Vector3d(-0.3, 0.1, 0.05)}) {
    const Eigen::Vector3d n = normal.normalized();
    SectionPlane plane;
    plane.normal = normal;  // not unit
    plane.point = centre + kDistance * n;
    const std::vector<SectionPolyline> section = SectionMesh(sphere, plane);
    ASSERT_EQ(section.size(), 1u);
    EXPECT_TRUE(section[0].closed);
    const Eigen::Vector3d circle_centre = centre + kDistance * n;
    const double outer = std::sqrt(kRadius * kRadius - kDistance * kDistance);
    const double inner = std::sqrt((kRadius - chord) * (kRadius - chord) - kDistance * kDistance);
    Eigen::Vector3d u, v;
    SectionPlaneBasis(plane, &u, &v);
    double area = 0.0;
    const std::vector<Eigen::Vector3d>& p = section[0].points;
    for (std::size_t i = 0; i < p.size(); ++i) {
      EXPECT_NEAR(n.dot(p[i] - plane.point), 0.0, 1e-9);
      const double r = (p[i] - circle_centre).norm();
      EXPECT_LE(r, outer + 1e-5);  // float vertices: 1e-6 relative of 50 mm
      EXPECT_GE(r, inner - 1e-5);
      const Eigen::Vector3d a = p[i] - plane.point, b = p[(i + 1) % p.size()] - plane.point;
      area += 0.5 * (a.dot(u) * b.dot(v) - b.dot(u) * a.dot(v));
    }
    EXPECT_GT(area, 0.0);
    EXPECT_NEAR(area, M_PI * outer * outer, 0.01 * M_PI * outer * outer);
    EXPECT_NEAR(Length(section[0]), 2.0 * M_PI * outer, 0.01 * 2.0 * M_PI * outer);
  }
  std::printf("sphere section: chord error bound %.5f mm\n", chord);

  // Two spheres: two loops. A plane missing both: none.
  SurfaceMesh two = sphere;
  const SurfaceMesh other = Icosphere(kRadius, 2, centre + Eigen::Vector3d(30, 0, 0));
  for (const Eigen::Vector3i& f : other.triangles) {
    two.triangles.push_back(f + Eigen::Vector3i::Constant(static_cast<int>(two.VertexCount())));
  }
  two.vertices.insert(two.vertices.end(), other.vertices.begin(), other.vertices.end());
  SectionPlane through;
  through.point = centre;
  through.normal = {0, 1, 0};
  EXPECT_EQ(SectionMesh(two, through).size(), 2u);
  through.point = centre + Eigen::Vector3d(0, kRadius + 0.1, 0);
  EXPECT_TRUE(SectionMesh(two, through).empty());
}

// A 20 × 20 mm grid in z = 0 cut by vertical planes: one open polyline with the length of the
// cut line, also when the plane runs exactly through a column of vertices (those count as
// above; the cut then follows the column, each vertex once).
TEST(SectionTest, PlanarGridGivesOneOpenLineOfKnownLength) {
  const SurfaceMesh grid = Grid(21);
  struct Case {
    Eigen::Vector3d point, normal;
    double length;
    std::size_t points;  // 0 = not checked
  };
  const Case cases[] = {
      {{7.5, 0, 0}, {1, 0, 0}, 20.0, 0},
      {{7.0, 0, 0}, {1, 0, 0}, 20.0, 21},   // through the vertices of column 7
      {{7.0, 0, 0}, {-1, 0, 0}, 20.0, 21},  // the same, from the other side
      {{10.3, 0, 0}, {1, 1, 0}, 10.3 * std::sqrt(2.0), 0},
      {{0, 0, 0}, {1, -1, 0}, 20.0 * std::sqrt(2.0), 21},  // along the diagonal edges
  };
  for (const Case& c : cases) {
    SectionPlane plane;
    plane.point = c.point;
    plane.normal = c.normal;
    const std::vector<SectionPolyline> section = SectionMesh(grid, plane);
    ASSERT_EQ(section.size(), 1u) << c.point.transpose() << " / " << c.normal.transpose();
    EXPECT_FALSE(section[0].closed);
    EXPECT_NEAR(Length(section[0]), c.length, 1e-9 * c.length) << c.point.transpose();
    if (c.points > 0) {
      EXPECT_EQ(section[0].points.size(), c.points) << c.normal.transpose();
    }
    for (std::size_t i = 1; i < section[0].points.size(); ++i) {
      EXPECT_NE(section[0].points[i], section[0].points[i - 1]);
    }
  }
  SectionPlane above;
  above.point = {0, 0, 1};
  above.normal = {0, 0, 1};
  EXPECT_TRUE(SectionMesh(grid, above).empty());
  SurfaceMesh cloud;
  cloud.vertices = {{0, 0, 0}, {1, 1, 1}};
  EXPECT_TRUE(SectionMesh(cloud, {}).empty());
}

// The CSV has a header and one row per point (closed polylines repeat their first point),
// its (u, v) columns are the points in the plane's basis; the SVG is well-formed XML in mm
// with one <path> per polyline.
TEST(SectionTest, CsvAndSvgParseBack) {
  constexpr double kRadius = 10.0;
  SurfaceMesh mesh = Icosphere(kRadius, 3);
  const SurfaceMesh grid = Grid(11);
  for (const Eigen::Vector3i& f : grid.triangles) {
    mesh.triangles.push_back(f + Eigen::Vector3i::Constant(static_cast<int>(mesh.VertexCount())));
  }
  for (const Eigen::Vector3f& p : grid.vertices)
    mesh.vertices.push_back(p + Eigen::Vector3f(20, 0, 0));
  SectionPlane plane;
  plane.point = {0, 4.5, 0};
  plane.normal = {0, 1, 0};
  const std::vector<SectionPolyline> section = SectionMesh(mesh, plane);
  ASSERT_EQ(section.size(), 2u);  // a circle of the sphere, a line across the grid
  EXPECT_NE(section[0].closed, section[1].closed);

  const std::filesystem::path dir = testing::TempDir();
  WriteSectionCsv(section, plane, dir / "section.csv");
  std::ifstream csv(dir / "section.csv");
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "polyline,index,x_mm,y_mm,z_mm,u_mm,v_mm");
  Eigen::Vector3d u, v;
  SectionPlaneBasis(plane, &u, &v);
  std::size_t rows = 0;
  while (std::getline(csv, line)) {
    std::istringstream s(line);
    std::string field;
    std::vector<double> values;
    while (std::getline(s, field, ',')) values.push_back(std::stod(field));
    ASSERT_EQ(values.size(), 7u) << line;
    const SectionPolyline& polyline = section[static_cast<std::size_t>(values[0])];
    const std::size_t index = static_cast<std::size_t>(values[1]);
    const Eigen::Vector3d& p = polyline.points[index % polyline.points.size()];
    const Eigen::Vector3d x(values[2], values[3], values[4]);
    EXPECT_LT((x - p).norm(), 1e-6);  // 6 decimals
    EXPECT_NEAR(values[5], (p - plane.point).dot(u), 1e-6);
    EXPECT_NEAR(values[6], (p - plane.point).dot(v), 1e-6);
    ++rows;
  }
  EXPECT_EQ(rows, section[0].points.size() + section[1].points.size() + 1);

  WriteSectionSvg(section, plane, dir / "section.svg");
  const std::string svg = ReadFile(dir / "section.svg");
  EXPECT_EQ(svg.rfind("<?xml", 0), 0u);
  EXPECT_TRUE(WellFormed(svg));
  EXPECT_EQ(Count(svg, "<svg"), 1u);
  EXPECT_EQ(Count(svg, "<path"), section.size());
  EXPECT_EQ(Count(svg, " Z\""), 1u);  // the closed one
  EXPECT_THAT(svg, ::testing::HasSubstr("mm\" height=\""));
  EXPECT_THAT(svg, ::testing::HasSubstr("viewBox=\""));
  EXPECT_THAT(svg, ::testing::HasSubstr(">10 mm</text>"));
  EXPECT_THAT(svg, ::testing::HasSubstr(">u (mm)</text>"));

  WriteSectionSvg({}, plane, dir / "empty.svg");
  const std::string empty = ReadFile(dir / "empty.svg");
  EXPECT_TRUE(WellFormed(empty));
  EXPECT_EQ(Count(empty, "<path"), 0u);
  EXPECT_THAT(empty, ::testing::HasSubstr("width=\"60.0000mm\""));  // 40 mm + margins
}

}  // namespace
}  // namespace fringe
