#include "fringe/sim/mesh.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/sim/scene_test_util.h"
#include "fringe/sim/simulator.h"
#include "fringe/sim/tracer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <random>

namespace fringe {
namespace {

using testing::Sci;
using testing::SmallCalibration;
using testing::TestSphere;

// A unit cube [-0.5, 0.5]³ written by hand in `format` (stl, obj or ply, ASCII): 12 triangles.
void WriteCube(const std::filesystem::path& path, const std::string& format) {
  const float v[8][3] = {{-0.5f, -0.5f, -0.5f},
                         {0.5f, -0.5f, -0.5f},
                         {0.5f, 0.5f, -0.5f},
                         {-0.5f, 0.5f, -0.5f},
                         {-0.5f, -0.5f, 0.5f},
                         {0.5f, -0.5f, 0.5f},
                         {0.5f, 0.5f, 0.5f},
                         {-0.5f, 0.5f, 0.5f}};
  // Counter-clockwise seen from outside.
  const int f[12][3] = {{0, 2, 1},
                        {0, 3, 2},
                        {4, 5, 6},
                        {4, 6, 7},
                        {0, 1, 5},
                        {0, 5, 4},
                        {2, 3, 7},
                        {2, 7, 6},
                        {1, 2, 6},
                        {1, 6, 5},
                        {0, 4, 7},
                        {0, 7, 3}};
  std::ofstream out(path);
  if (format == "obj") {
    for (const auto& p : v) out << "v " << p[0] << " " << p[1] << " " << p[2] << "\n";
    for (const auto& t : f) out << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
  } else if (format == "ply") {
    out << "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\n"
           "property float z\nelement face 12\nproperty list uchar int vertex_indices\n"
           "end_header\n";
    for (const auto& p : v) out << p[0] << " " << p[1] << " " << p[2] << "\n";
    for (const auto& t : f) out << "3 " << t[0] << " " << t[1] << " " << t[2] << "\n";
  } else {
    out << "solid cube\n";
    for (const auto& t : f) {
      out << " facet normal 0 0 0\n  outer loop\n";
      for (int k = 0; k < 3; ++k) {
        out << "   vertex " << v[t[k]][0] << " " << v[t[k]][1] << " " << v[t[k]][2] << "\n";
      }
      out << "  endloop\n endfacet\n";
    }
    out << "endsolid cube\n";
  }
}

TEST(ReadMesh, ReadsStlObjAndPlyCubes) {
  const auto dir = testing::TempDir();
  for (const std::string format : {"stl", "obj", "ply"}) {
    SCOPED_TRACE(format);
    const auto path = dir / ("cube." + format);
    WriteCube(path, format);
    const TriangleMesh mesh = ReadMesh(path);
    EXPECT_EQ(mesh.triangles.size(), 12u);
    std::string why;
    EXPECT_TRUE(mesh.IsValid(&why)) << why;
    const Eigen::AlignedBox3d box = mesh.Bounds();
    EXPECT_LT((box.min() + Eigen::Vector3d::Constant(0.5)).norm(), 1e-6);
    EXPECT_LT((box.max() - Eigen::Vector3d::Constant(0.5)).norm(), 1e-6);
    EXPECT_EQ(mesh.normals.size(), mesh.vertices.size());
  }
}

TEST(ReadMesh, BadFilesThrowNamingTheFile) {
  const auto dir = testing::TempDir();
  EXPECT_THROW_MSG(ReadMesh(dir / "missing.stl"), IoError, "missing.stl: cannot open mesh file");
  { std::ofstream(dir / "junk.obj") << "this is not a mesh\n"; }
  EXPECT_THROW(ReadMesh(dir / "junk.obj"), FormatError);
  TriangleMesh bad;
  bad.vertices = {Eigen::Vector3f::Zero(), Eigen::Vector3f::UnitX()};
  bad.triangles = {Eigen::Vector3i(0, 1, 2)};
  std::string why;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_EQ(why, "triangles[0]: index 2 outside [0, 2) vertices");
}

TEST(WriteMeshPly, RoundTripsThroughAssimp) {
  const TriangleMesh sphere = MakeSphereMesh(3.0, 500);
  const auto path = testing::TempDir() / "sphere.ply";
  WriteMeshPly(sphere, path);
  const TriangleMesh back = ReadMesh(path);
  EXPECT_EQ(back.triangles.size(), sphere.triangles.size());
  EXPECT_LT((back.Bounds().max() - sphere.Bounds().max()).norm(), 1e-6);
}

TEST(MakeSphereMesh, HasTheRequestedSizeAndLiesOnTheSphere) {
  for (int n : {8, 1000, 100000}) {
    const TriangleMesh m = MakeSphereMesh(2.5, n);
    EXPECT_GE(static_cast<int>(m.triangles.size()), n);
    EXPECT_LT(static_cast<int>(m.triangles.size()), 2 * n + 64);
    for (const Eigen::Vector3f& v : m.vertices) ASSERT_NEAR(v.norm(), 2.5f, 1e-5f);
  }
}

// Embree + double refinement against the closed form: a mesh sphere's hits lie on its
// triangles (the chord error of the tessellation bounds their distance to the sphere), and
// a flat height field's hits equal the analytic plane's to float rounding.
TEST(SceneTracer, MeshHitsMatchTheAnalyticSurfaces) {
  const double r = 20.0;
  Primitive mesh_sphere;
  mesh_sphere.kind = PrimitiveKind::kMesh;
  mesh_sphere.name = "mesh_sphere";
  mesh_sphere.mesh = std::make_shared<TriangleMesh>(MakeSphereMesh(r, 20000));
  mesh_sphere.center = Eigen::Vector3d(0, 0, 300);
  const SceneTracer tracer(std::vector<Primitive>{mesh_sphere});
  EXPECT_GE(tracer.triangle_count(), 20000);
  // Chord (sagitta) error of a UV sphere with `rings` bands: r·(1 − cos(π/(2·rings)))·~2.
  const int rings = 71;  // 4·71·70 = 19880 < 20000 <= 4·72·71
  const double sagitta = r * (1.0 - std::cos(std::numbers::pi / rings));
  std::mt19937_64 rng = testing::TestRng();
  std::uniform_real_distribution<double> offset(-0.06, 0.06);
  double max_radial = 0.0, max_normal_deg = 0.0;
  int hits = 0;
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d d(offset(rng), offset(rng), 1.0);
    RayHit hit;
    if (!tracer.Intersect(Eigen::Vector3d::Zero(), d, 0.0, 1e9, &hit)) continue;
    ++hits;
    max_radial = std::max(max_radial, std::abs((hit.point - mesh_sphere.center).norm() - r));
    const Eigen::Vector3d exact = (hit.point - mesh_sphere.center).normalized();
    max_normal_deg =
        std::max(max_normal_deg, std::acos(std::min(1.0, exact.dot(hit.normal))) * 180 / M_PI);
    // The brute-force path agrees with Embree.
    if (i % 50 == 0) {
      RayHit brute;
      ASSERT_TRUE(IntersectRay(mesh_sphere, Eigen::Vector3d::Zero(), d, 0.0, 1e9, &brute));
      EXPECT_NEAR(brute.t, hit.t, 1e-9 * hit.t);
    }
  }
  EXPECT_GT(hits, 100);
  EXPECT_LE(max_radial, sagitta);
  EXPECT_LT(max_normal_deg, 1.0);  // interpolated normals: well below a facet's 2.5°
  RecordProperty("max_radial_mm", Sci(max_radial));

  Primitive sheet;
  sheet.kind = PrimitiveKind::kMesh;
  sheet.name = "sheet";
  sheet.mesh = std::make_shared<TriangleMesh>(
      MakeHeightFieldMesh([](double, double) { return 0.0; }, -100, 100, -100, 100, 11, 11));
  sheet.center = Eigen::Vector3d(0, 0, 250);
  const SceneTracer flat(std::vector<Primitive>{sheet});
  double max_err = 0.0;
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3d d(offset(rng), offset(rng), 1.0);
    RayHit hit;
    ASSERT_TRUE(flat.Intersect(Eigen::Vector3d::Zero(), d, 0.0, 1e9, &hit));
    max_err = std::max(max_err, (hit.point - 250.0 * d).norm());
    EXPECT_NEAR(hit.normal.z(), -1.0, 1e-12);
    EXPECT_TRUE(flat.Occluded(Eigen::Vector3d::Zero(), d, 0.0, 1e9));
    EXPECT_FALSE(flat.Occluded(Eigen::Vector3d::Zero(), d, 0.0, 240.0));
  }
  EXPECT_LT(max_err, 1e-9);  // refined in double on the (exact in float) vertices
}

TEST(SceneTracer, MixesPrimitivesAndMeshesNearestFirst) {
  Primitive mesh_sphere;
  mesh_sphere.kind = PrimitiveKind::kMesh;
  mesh_sphere.name = "front";
  mesh_sphere.mesh = std::make_shared<TriangleMesh>(MakeSphereMesh(10.0, 2000));
  mesh_sphere.center = Eigen::Vector3d(0, 0, 200);
  const std::vector<Primitive> objects = {TestSphere(Eigen::Vector3d(0, 0, 300), 10.0),
                                          mesh_sphere};
  const SceneTracer tracer(objects);
  RayHit hit;
  ASSERT_TRUE(tracer.Intersect(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 0, 1e9, &hit));
  EXPECT_EQ(hit.object, 1);
  EXPECT_NEAR(hit.t, 190.0, 1e-3);
  ASSERT_TRUE(tracer.Intersect(Eigen::Vector3d(0, 0, 250), Eigen::Vector3d::UnitZ(), 0, 1e9, &hit));
  EXPECT_EQ(hit.object, 0);
  EXPECT_NEAR(hit.t, 40.0, 1e-9);
}

// The simulator renders a mesh like the primitive it approximates: the truth of a finely
// tessellated sphere is within the sagitta of the analytic sphere's.
TEST(Simulate, MeshSphereTruthMatchesTheAnalyticSphere) {
  Scene analytic;
  analytic.calibration = SmallCalibration();
  analytic.objects.push_back(TestSphere(Eigen::Vector3d(0, 0, 300), 30.0));
  analytic.sensor.noise_sigma_dn = 0.0;
  Scene meshed = analytic;
  Primitive& m = meshed.objects[0];
  m.kind = PrimitiveKind::kMesh;
  m.mesh = std::make_shared<TriangleMesh>(MakeSphereMesh(30.0, 200000));
  const std::vector<PatternSpec> flat = {PatternSpec::Flat(1.0)};
  const Simulation a = Simulate(analytic, flat);
  const Simulation b = Simulate(meshed, flat);
  double max_dz = 0.0;
  int both = 0, differ = 0;
  for (int y = 0; y < a.truth.xyz.rows; ++y) {
    for (int x = 0; x < a.truth.xyz.cols; ++x) {
      const bool ha = a.truth.visible(y, x), hb = b.truth.visible(y, x);
      if (ha != hb) ++differ;
      if (!ha || !hb) continue;
      ++both;
      max_dz = std::max(max_dz,
                        static_cast<double>(std::abs(a.truth.xyz(y, x)[2] - b.truth.xyz(y, x)[2])));
    }
  }
  EXPECT_GT(both, 1000);
  EXPECT_LT(differ, 0.01 * both);  // the silhouette differs by a sagitta, a few pixels
  // Sagitta of 224 rings on r = 30: 30·(1 − cos(π/224)) = 3e-3 mm; seen obliquely near the
  // rim a ray runs further before meeting the chord: allow 20×.
  EXPECT_LT(max_dz, 0.06);
  EXPECT_EQ(b.truth.objects[0].kind, "mesh");
  RecordProperty("max_dz_mm", Sci(max_dz));
}

TEST(FaceAndTooth, HeightFunctionsAreSmoothAndBounded) {
  double max_face = 0.0, max_tooth = 0.0, max_step = 0.0;
  for (double y = -120; y <= 120; y += 0.5) {
    for (double x = -90; x <= 90; x += 0.5) {
      const double h = FaceHeightMm(x, y);
      max_face = std::max(max_face, h);
      max_step = std::max(max_step, std::abs(FaceHeightMm(x + 0.5, y) - h));
      EXPECT_GE(h, -1e-9);
    }
  }
  EXPECT_GT(max_face, 60.0);
  EXPECT_LT(max_face, 90.0);
  EXPECT_LT(max_step, 2.0);  // no jump: slopes stay finite (< 4 mm/mm) at 0.5 mm spacing
  for (double y = -8; y <= 8; y += 0.1) {
    for (double x = -8; x <= 8; x += 0.1) max_tooth = std::max(max_tooth, ToothHeightMm(x, y));
  }
  EXPECT_GT(max_tooth, 6.0);
  EXPECT_LT(max_tooth, 8.5);
  EXPECT_EQ(ToothHeightMm(7.0, 0.0), 0.0);
}

}  // namespace
}  // namespace fringe
