#include "fringe/sim/scene.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/io/calibration_io.h"
#include "fringe/sim/scene_test_util.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <numbers>
#include <random>
#include <sstream>

namespace fringe {
namespace {

using testing::Sci;
using testing::SmallCalibration;
using testing::TestBox;
using testing::TestPlane;
using testing::TestSphere;

constexpr double kInf = std::numeric_limits<double>::infinity();

// Ray parameters are computed from O(500 mm) quantities in double precision: a few ulps of
// 500 mm is ~1e-13 mm. 1e-9 mm leaves four orders of margin and still catches any wrong root.
constexpr double kRayTolMm = 1e-9;

Eigen::Matrix3d RandomRotation(std::mt19937_64& rng) {
  std::normal_distribution<double> n;
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  return q.normalized().toRotationMatrix();
}

TEST(IntersectRay, SphereMatchesClosedFormRoots) {
  auto rng = testing::TestRng();
  std::uniform_real_distribution<double> jitter(-60.0, 60.0);
  const Primitive sphere = TestSphere(Eigen::Vector3d(10, -20, 400), 50.0);
  int hits = 0, misses = 0;
  double max_err = 0.0;
  for (int i = 0; i < 2000; ++i) {
    // Unit rays from the origin toward points around the sphere: t² - 2 t (d·c) + |c|² - r² = 0.
    const Eigen::Vector3d target = sphere.center + Eigen::Vector3d(jitter(rng), jitter(rng), 0);
    const Eigen::Vector3d d = target.normalized();
    const double b = d.dot(sphere.center);
    const double disc = b * b - (sphere.center.squaredNorm() - sphere.radius * sphere.radius);
    RayHit hit;
    const bool found = IntersectRay(sphere, Eigen::Vector3d::Zero(), d, 0.0, kInf, &hit);
    if (disc < 0) {
      EXPECT_FALSE(found) << "ray " << i;
      ++misses;
      continue;
    }
    ASSERT_TRUE(found) << "ray " << i;
    ++hits;
    const double t = b - std::sqrt(disc);
    max_err = std::max(max_err, std::abs(hit.t - t));
    EXPECT_NEAR(hit.t, t, kRayTolMm);
    EXPECT_NEAR((hit.point - sphere.center).norm(), sphere.radius, kRayTolMm);
    EXPECT_NEAR((hit.normal - (hit.point - sphere.center) / sphere.radius).norm(), 0.0, 1e-12);
  }
  EXPECT_GT(hits, 500);
  EXPECT_GT(misses, 100);
  RecordProperty("max_t_error_mm", Sci(max_err));
}

TEST(IntersectRay, SphereFromInsideHitsTheFarRootAndTminSkipsTheNearOne) {
  const Primitive sphere = TestSphere(Eigen::Vector3d(0, 0, 100), 10.0);
  RayHit hit;
  ASSERT_TRUE(IntersectRay(sphere, sphere.center, Eigen::Vector3d(0, 0, 2), 0.0, kInf, &hit));
  EXPECT_NEAR(hit.t, 5.0, kRayTolMm);  // direction of length 2: 10 mm = t 5.
  ASSERT_TRUE(
      IntersectRay(sphere, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 95.0, kInf, &hit));
  EXPECT_NEAR(hit.t, 110.0, kRayTolMm);
  EXPECT_FALSE(
      IntersectRay(sphere, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 0.0, 80.0, &hit));
  EXPECT_FALSE(
      IntersectRay(sphere, Eigen::Vector3d::Zero(), -Eigen::Vector3d::UnitZ(), 0.0, kInf, &hit));
}

TEST(IntersectRay, PlaneMatchesClosedForm) {
  auto rng = testing::TestRng();
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, -0.1, -1.0).normalized();
  const Primitive plane = TestPlane(Eigen::Vector3d(5, 5, 500), 3.0 * n);  // any length
  double max_err = 0.0;
  std::uniform_real_distribution<double> slope(-0.5, 0.5);
  for (int i = 0; i < 1000; ++i) {
    // Rays within ±26° of the optical axis: all hit the plane in front (n·d < 0).
    const Eigen::Vector3d d = Eigen::Vector3d(slope(rng), slope(rng), 1.0).normalized();
    RayHit hit;
    ASSERT_TRUE(IntersectRay(plane, Eigen::Vector3d::Zero(), d, 0.0, kInf, &hit));
    const double t = n.dot(plane.center) / n.dot(d);
    max_err = std::max(max_err, std::abs(hit.t - t));
    EXPECT_NEAR(hit.t, t, kRayTolMm * 10);  // t up to ~2500 mm at grazing rays.
    EXPECT_NEAR(n.dot(hit.point - plane.center), 0.0, kRayTolMm);
    EXPECT_NEAR((hit.normal - n).norm(), 0.0, 1e-15);
  }
  RecordProperty("max_t_error_mm", Sci(max_err));
  RayHit hit;
  // Parallel to the plane and pointing away: no hit.
  EXPECT_FALSE(IntersectRay(plane, Eigen::Vector3d::Zero(), n.unitOrthogonal(), 0.0, kInf, &hit));
  EXPECT_FALSE(IntersectRay(plane, Eigen::Vector3d::Zero(), n, 0.0, kInf, &hit));
}

TEST(IntersectRay, FinitePlaneIsASquareAroundItsCenter) {
  Primitive plane = TestPlane(Eigen::Vector3d(0, 0, 100), Eigen::Vector3d(0, 0, -1));
  plane.half_size = 10.0;
  Eigen::Vector3d e1, e2;
  plane.PlaneAxes(&e1, &e2);
  EXPECT_NEAR((e1 - Eigen::Vector3d::UnitX()).norm(), 0.0, 1e-15);
  EXPECT_NEAR(std::abs(e2.dot(Eigen::Vector3d::UnitY())), 1.0, 1e-15);
  RayHit hit;
  const Eigen::Vector3d from(0, 0, 0);
  EXPECT_TRUE(IntersectRay(plane, from, Eigen::Vector3d(9.9, 9.9, 100), 0.0, kInf, &hit));
  EXPECT_FALSE(IntersectRay(plane, from, Eigen::Vector3d(10.1, 0, 100), 0.0, kInf, &hit));
  EXPECT_FALSE(IntersectRay(plane, from, Eigen::Vector3d(0, -10.1, 100), 0.0, kInf, &hit));
}

// Oracle for an oriented box: march along the ray to the first inside sample, then bisect.
double MarchToBox(const Primitive& box, const Eigen::Vector3d& d, double step) {
  auto inside = [&](double t) {
    const Eigen::Vector3d xb = box.rotation.transpose() * (t * d - box.center);
    return (xb.array().abs() <= 0.5 * box.size.array()).all();
  };
  for (double t = 0.0; t < 2000.0; t += step) {
    if (inside(t)) {
      double lo = t - step, hi = t;
      for (int k = 0; k < 60; ++k) {
        const double mid = 0.5 * (lo + hi);
        (inside(mid) ? hi : lo) = mid;
      }
      return hi;
    }
  }
  return -1.0;
}

TEST(IntersectRay, OrientedBoxMatchesMarchingOracle) {
  auto rng = testing::TestRng();
  std::uniform_real_distribution<double> jitter(-30.0, 30.0);
  int hits = 0;
  double max_err = 0.0;
  for (int i = 0; i < 300; ++i) {
    const Primitive box =
        TestBox(Eigen::Vector3d(0, 0, 400), Eigen::Vector3d(60, 30, 45), RandomRotation(rng));
    const Eigen::Vector3d d =
        (box.center + Eigen::Vector3d(jitter(rng), jitter(rng), jitter(rng))).normalized();
    RayHit hit;
    const bool found = IntersectRay(box, Eigen::Vector3d::Zero(), d, 0.0, kInf, &hit);
    // 0.05 mm marching steps can step over a corner clipped by less than that; such rays are
    // rare and only checked when the oracle sees them.
    const double t_oracle = MarchToBox(box, d, 0.05);
    if (t_oracle < 0) continue;
    ASSERT_TRUE(found) << "ray " << i;
    ++hits;
    max_err = std::max(max_err, std::abs(hit.t - t_oracle));
    // 60 bisections of a 0.05 mm bracket: ~1e-14 mm; rounding in the oracle's inside test
    // dominates (~1e-12 mm).
    EXPECT_NEAR(hit.t, t_oracle, 1e-9) << "ray " << i;
    // Outward face normal: one of ±R columns, and the hit lies on that face.
    const Eigen::Vector3d nb = box.rotation.transpose() * hit.normal;
    const Eigen::Vector3d xb = box.rotation.transpose() * (hit.point - box.center);
    int axis;
    EXPECT_NEAR(nb.cwiseAbs().maxCoeff(&axis), 1.0, 1e-12);
    EXPECT_NEAR(xb[axis] * nb[axis], 0.5 * box.size[axis], 1e-9);
    EXPECT_LT(hit.normal.dot(d), 0.0);
  }
  EXPECT_GT(hits, 100);
  RecordProperty("max_t_error_mm", Sci(max_err));
}

TEST(IntersectRay, AxisAlignedBoxFaces) {
  const Primitive box =
      TestBox(Eigen::Vector3d(0, 0, 100), Eigen::Vector3d(20, 10, 30), Eigen::Matrix3d::Identity());
  RayHit hit;
  ASSERT_TRUE(
      IntersectRay(box, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 0.0, kInf, &hit));
  EXPECT_NEAR(hit.t, 85.0, kRayTolMm);
  EXPECT_EQ(hit.normal, Eigen::Vector3d(0, 0, -1));
  // From inside: the exit face.
  ASSERT_TRUE(IntersectRay(box, box.center, Eigen::Vector3d::UnitX(), 0.0, kInf, &hit));
  EXPECT_NEAR(hit.t, 10.0, kRayTolMm);
  EXPECT_EQ(hit.normal, Eigen::Vector3d(1, 0, 0));
  // Parallel to a slab, outside it.
  EXPECT_FALSE(
      IntersectRay(box, Eigen::Vector3d(0, 6, 0), Eigen::Vector3d::UnitZ(), 0.0, kInf, &hit));
}

TEST(IntersectScene, ReturnsTheNearestObjectAndShadowRaysSeeAny) {
  const std::vector<Primitive> objects = {
      TestPlane(Eigen::Vector3d(0, 0, 500), Eigen::Vector3d(0, 0, -1)),
      TestSphere(Eigen::Vector3d(0, 0, 400), 20.0),
      TestSphere(Eigen::Vector3d(0, 0, 300), 10.0)};
  RayHit hit;
  ASSERT_TRUE(
      IntersectScene(objects, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 0.0, kInf, &hit));
  EXPECT_EQ(hit.object, 2);
  EXPECT_NEAR(hit.t, 290.0, kRayTolMm);
  ASSERT_TRUE(IntersectScene(
      objects, Eigen::Vector3d(0, 15, 0), Eigen::Vector3d::UnitZ(), 0.0, kInf, &hit));
  EXPECT_EQ(hit.object, 1);
  ASSERT_TRUE(IntersectScene(
      objects, Eigen::Vector3d(0, 25, 0), Eigen::Vector3d::UnitZ(), 0.0, kInf, &hit));
  EXPECT_EQ(hit.object, 0);
  EXPECT_TRUE(
      AnyIntersection(objects, Eigen::Vector3d(0, 0, 450), -Eigen::Vector3d::UnitZ(), 0.0, 1000.0));
  EXPECT_FALSE(
      AnyIntersection(objects, Eigen::Vector3d(0, 0, 450), -Eigen::Vector3d::UnitZ(), 0.0, 20.0));
}

// ---- Validity -----------------------------------------------------------------------------

Scene ValidScene() {
  Scene scene;
  scene.calibration = SmallCalibration();
  scene.objects.push_back(TestPlane(Eigen::Vector3d(0, 0, 300), Eigen::Vector3d(0, 0, -1)));
  scene.objects.push_back(TestSphere(Eigen::Vector3d(0, 0, 250), 20.0));
  scene.objects.push_back(
      TestBox(Eigen::Vector3d(30, 0, 260),
              Eigen::Vector3d(10, 20, 30),
              Eigen::Matrix3d(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()))));
  return scene;
}

TEST(Scene, IsValidNamesTheBadField) {
  std::string why;
  EXPECT_TRUE(ValidScene().IsValid(&why)) << why;

  Scene s = ValidScene();
  s.objects[1].radius = -5.0;
  EXPECT_FALSE(s.IsValid(&why));
  EXPECT_EQ(why, "objects[1] (sphere): radius: must be finite and > 0 (got -5)");

  s = ValidScene();
  s.objects[0].center.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(s.IsValid(&why));
  EXPECT_NE(why.find("objects[0] (plane): center: must be finite"), std::string::npos) << why;

  s = ValidScene();
  s.objects[0].normal.setZero();
  EXPECT_FALSE(s.IsValid(&why));
  EXPECT_NE(why.find("objects[0] (plane): normal"), std::string::npos) << why;

  s = ValidScene();
  s.objects[2].rotation(0, 0) = 2.0;
  EXPECT_FALSE(s.IsValid(&why));
  EXPECT_NE(why.find("objects[2] (box): rotation: not a proper rotation"), std::string::npos)
      << why;

  s = ValidScene();
  s.objects[2].size.y() = 0.0;
  EXPECT_FALSE(s.IsValid(&why));
  EXPECT_NE(why.find("objects[2] (box): size"), std::string::npos) << why;

  s = ValidScene();
  s.objects[1].albedo = 1.5;
  EXPECT_FALSE(s.IsValid(&why));
  EXPECT_NE(why.find("albedo: must be in [0, 1] (got 1.5)"), std::string::npos) << why;

  s = ValidScene();
  s.sensor.bit_depth = 14;
  EXPECT_FALSE(s.IsValid(&why));
  EXPECT_EQ(why, "sensor.bit_depth: must be 8, 10, 12 or 16 (got 14)");

  s = ValidScene();
  s.illumination.black_level = 1.0;
  EXPECT_FALSE(s.IsValid(&why));
  EXPECT_NE(why.find("illumination.black_level"), std::string::npos) << why;

  s = ValidScene();
  s.objects.clear();
  EXPECT_FALSE(s.IsValid(&why));
  EXPECT_NE(why.find("no object"), std::string::npos) << why;

  s = ValidScene();
  s.calibration.T.setZero();
  EXPECT_FALSE(s.IsValid(&why));
  EXPECT_EQ(why.rfind("calibration: ", 0), 0u) << why;
}

// ---- JSON ---------------------------------------------------------------------------------

void ExpectSameScene(const Scene& a, const Scene& b) {
  EXPECT_EQ(a.calibration.camera.K, b.calibration.camera.K);
  EXPECT_EQ(a.calibration.camera.dist, b.calibration.camera.dist);
  EXPECT_EQ(a.calibration.camera.width, b.calibration.camera.width);
  EXPECT_EQ(a.calibration.camera.height, b.calibration.camera.height);
  EXPECT_EQ(a.calibration.projector.K, b.calibration.projector.K);
  EXPECT_EQ(a.calibration.projector.dist, b.calibration.projector.dist);
  EXPECT_EQ(a.calibration.projector.width, b.calibration.projector.width);
  EXPECT_EQ(a.calibration.projector.height, b.calibration.projector.height);
  EXPECT_EQ(a.calibration.R, b.calibration.R);
  EXPECT_EQ(a.calibration.T, b.calibration.T);
  ASSERT_EQ(a.objects.size(), b.objects.size());
  for (size_t i = 0; i < a.objects.size(); ++i) {
    const Primitive &p = a.objects[i], &q = b.objects[i];
    EXPECT_EQ(p.name, q.name);
    EXPECT_EQ(p.kind, q.kind);
    EXPECT_EQ(p.center, q.center);
    EXPECT_EQ(p.albedo, q.albedo);
    if (p.kind == PrimitiveKind::kSphere) {
      EXPECT_EQ(p.radius, q.radius);
    }
    if (p.kind == PrimitiveKind::kPlane) {
      EXPECT_EQ(p.normal, q.normal);
      EXPECT_EQ(p.half_size, q.half_size);
    }
    if (p.kind == PrimitiveKind::kBox) {
      EXPECT_EQ(p.size, q.size);
      EXPECT_EQ(p.rotation, q.rotation);
    }
  }
  EXPECT_EQ(a.illumination.projector_dn, b.illumination.projector_dn);
  EXPECT_EQ(a.illumination.ambient_dn, b.illumination.ambient_dn);
  EXPECT_EQ(a.illumination.black_level, b.illumination.black_level);
  EXPECT_EQ(a.illumination.inverse_square_falloff, b.illumination.inverse_square_falloff);
  EXPECT_EQ(a.illumination.reference_distance_mm, b.illumination.reference_distance_mm);
  EXPECT_EQ(a.sensor.bit_depth, b.sensor.bit_depth);
  EXPECT_EQ(a.sensor.noise_sigma_dn, b.sensor.noise_sigma_dn);
  EXPECT_EQ(a.sensor.gain, b.sensor.gain);
  EXPECT_EQ(a.sensor.seed, b.sensor.seed);
}

TEST(SceneJson, RoundTripIsExact) {
  const auto dir = testing::TempDir();
  for (const std::string& name : BuiltInSceneNames()) {
    Scene scene = MakeBuiltInScene(name);
    scene.illumination.inverse_square_falloff = false;
    scene.illumination.reference_distance_mm = 512.25;
    scene.sensor.bit_depth = 16;
    scene.sensor.noise_sigma_dn = 12.5;
    scene.sensor.gain = 1.5;
    scene.sensor.seed = 0xfedcba9876543210ULL;
    const auto path = dir / (name + ".json");
    WriteSceneJson(scene, path);
    SCOPED_TRACE(name);
    ExpectSameScene(scene, ReadSceneJson(path));
  }
  Scene scene = ValidScene();
  scene.objects[0].half_size = 40.0;
  WriteSceneJson(scene, dir / "small.json");
  ExpectSameScene(scene, ReadSceneJson(dir / "small.json"));
}

void WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path) << text;
}

// A minimal valid document with `objects` and optional extra top-level members.
std::string SceneText(const std::string& objects, const std::string& extra = "") {
  return R"({"format": "fringe-scene/1", "calibration": {
    "camera": {"width": 160, "height": 120, "K": [[200,0,79.5],[0,200,59.5],[0,0,1]], "dist": []},
    "projector": {"width": 160, "height": 100, "K": [[130,0,79.5],[0,130,49.5],[0,0,1]]},
    "R": [[1,0,0],[0,1,0],[0,0,1]], "T": [-60, 0, 0]},
  "objects": )" +
         objects + extra + "}";
}

TEST(SceneJson, MinimalDocumentUsesDefaults) {
  const auto path = testing::TempDir() / "scene.json";
  WriteText(path, SceneText(R"([{"kind": "sphere", "center": [0, 0, 300], "radius": 20}])"));
  const Scene scene = ReadSceneJson(path);
  ASSERT_EQ(scene.objects.size(), 1u);
  EXPECT_EQ(scene.objects[0].name, "sphere_0");
  EXPECT_EQ(scene.objects[0].albedo, 0.8);
  EXPECT_EQ(scene.sensor.bit_depth, 8);
  EXPECT_EQ(scene.illumination.projector_dn, 200.0);
  EXPECT_EQ(scene.calibration.T, Eigen::Vector3d(-60, 0, 0));
}

TEST(SceneJson, CalibrationMayBeAFileBesideTheScene) {
  const auto dir = testing::TempDir();
  WriteCalibration(SmallCalibration(), dir / "calibration.json");
  WriteText(dir / "scene.json",
            R"({"format": "fringe-scene/1", "calibration": "calibration.json",
                "objects": [{"kind": "plane", "center": [0, 0, 300], "normal": [0, 0, -1]}]})");
  const Scene scene = ReadSceneJson(dir / "scene.json");
  EXPECT_LT((scene.calibration.T - SmallCalibration().T).norm(), 1e-12);
}

TEST(SceneJson, BadDocumentsGiveExactErrors) {
  const auto dir = testing::TempDir();
  const auto path = dir / "scene.json";
  struct Case {
    std::string text;
    std::string message;
  };
  const std::vector<Case> cases = {
      {SceneText(R"([{"kind": "cone", "center": [0, 0, 300]}])"),
       "scene.json: objects[0].kind: unknown kind \"cone\" (expected one of plane, sphere, box, "
       "mesh)"},
      {SceneText(R"([{"kind": "sphere", "center": [0, 0, 300], "radius": 20}])",
                 R"(, "sensor": {"noise_model": "pink"})"),
       "scene.json: sensor.noise_model: unknown noise model \"pink\" (expected one of gaussian, "
       "physical)"},
      {SceneText(R"([{"kind": "sphere", "center": [0, 0, 300], "radius": 20}])",
                 R"(, "projector": {"sampling": "dots"})"),
       "scene.json: projector.sampling: unknown pattern sampling \"dots\" (expected one of "
       "analytic, pixel-grid)"},
      {SceneText(R"([{"kind": "plane", "center": [0,0,300], "normal": [0,0,-1]},
                     {"kind": "sphere", "center": [0, 0, 300], "radius": -5}])"),
       "scene.json: objects[1].radius: must be finite and > 0 (got -5)"},
      {SceneText(R"([{"kind": "sphere", "center": [0, null, 300], "radius": 5}])"),
       "scene.json: objects[0].center[1]: expected a number (got null)"},
      {SceneText(R"([{"kind": "sphere", "center": [0, 0, 300], "radius": "NaN"}])"),
       "scene.json: objects[0].radius: expected a number (got string \"NaN\")"},
      {SceneText(R"([{"kind": "sphere", "center": [0, 0, 300], "radius": NaN}])"),
       "scene.json: objects[0].radius: must be finite (got NaN)"},
      {SceneText(R"([{"kind": "sphere", "center": [0, -Infinity, 300], "radius": 5}])"),
       "scene.json: objects[0].center[1]: must be finite (got -inf)"},
      {SceneText(R"([{"kind": "sphere", "name": NaN, "center": [0, 0, 300], "radius": 5}])"),
       "scene.json: objects[0].name: must be finite (got NaN)"},
      {SceneText(R"([{"kind": "sphere", "center": [0, 0, 300]}])"),
       "scene.json: objects[0].radius: missing required key"},
      {SceneText(R"([{"center": [0, 0, 300], "radius": 5}])"),
       "scene.json: objects[0].kind: missing required key"},
      {SceneText(R"([{"kind": "box", "center": [0, 0, 300], "size": [1, 2]}])"),
       "scene.json: objects[0].size: expected an array of 3 (got 2 entries)"},
      {SceneText(R"([{"kind": "box", "center": [0,0,300], "size": [1,2,3],
                      "rotation": [[1,0,0],[0,1,0],[0,0,-1]]}])"),
       "scene.json: objects[0].rotation: not a proper rotation"},
      {SceneText(R"([])"), "scene.json: objects: the scene has no object"},
      {SceneText(R"([{"kind": "sphere", "center": [0, 0, 300], "radius": 5}])",
                 R"(, "sensor": {"bit_depth": 14})"),
       "scene.json: sensor.bit_depth: must be 8, 10, 12 or 16 (got 14)"},
      {SceneText(R"([{"kind": "sphere", "center": [0, 0, 300], "radius": 5}])",
                 R"(, "illumination": {"black_level": -0.1})"),
       "scene.json: illumination.black_level: must be in [0, 1) (got -0.1)"},
      {SceneText(R"([{"kind": "sphere", "center": [0, 0, 300], "radius": 5}])",
                 R"(, "camera": {"samples_per_pixel": 3000000000})"),
       "scene.json: camera.samples_per_pixel: must be within [-1000000000, 1000000000] (got "
       "number 3000000000)"},
      {SceneText(R"([{"kind": "sphere", "center": [0, 0, 300], "radius": 5}])",
                 R"(, "sensor": {"seed": -1})"),
       "scene.json: sensor.seed: expected an integer >= 0 (got number -1)"},
      {SceneText(R"([{"kind": "sphere", "center": [0, 0, 300], "radius": 5}])",
                 R"(, "sensor": {"seed": 5.0})"),
       "scene.json: sensor.seed: expected an integer >= 0 (got number 5.0)"},
      {R"({"format": "fringe-scene/1", "objects": []})",
       "scene.json: calibration: missing required key"},
      {R"({"format": "fringe-scene/9"})",
       "scene.json: format: unsupported format \"fringe-scene/9\" (expected fringe-scene/1)"},
      {R"({"format": "fringe-scene/1", "calibration": {"camera": {"width": 160}}})",
       "scene.json: calibration.camera.height: missing required key"},
      {R"({"format": "fringe-scene/1", "calibration": {"camera": {"width": 160, "height": 120,
          "K": [[-200,0,79.5],[0,200,59.5],[0,0,1]]}, "projector": {"width": 160, "height": 100,
          "K": [[130,0,79.5],[0,130,49.5],[0,0,1]]}, "R": [[1,0,0],[0,1,0],[0,0,1]],
          "T": [-60, 0, 0]}, "objects": []})",
       "scene.json: calibration: "},
      {R"({"format": "fringe-scene/1", "calibration": )",
       "scene.json: invalid JSON (byte 45): parse error at line 1, column 45"},
      // Refused even under a key the reader ignores, as a syntax error was before.
      {R"({"format": "fringe-scene/1", "x": 1e999})", "scene.json: x: must be finite (got inf)"},
      {"[1, 2]", "scene.json: expected an object (got array of 2)"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    SCOPED_TRACE("case " + std::to_string(i));
    WriteText(path, cases[i].text);
    EXPECT_THROW_MSG(ReadSceneJson(path), FormatError, cases[i].message);
  }
  EXPECT_THROW_MSG(ReadSceneJson(dir / "missing.json"), IoError, "missing.json: does not exist");
}

TEST(SceneJson, WritingAnInvalidSceneThrows) {
  Scene scene = ValidScene();
  scene.objects[1].radius = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW_MSG(WriteSceneJson(scene, testing::TempDir() / "bad.json"),
                   InvalidArgumentError,
                   "objects[1] (sphere): radius: must be finite and > 0 (got nan)");
}

// ---- Built-in scenes ----------------------------------------------------------------------

TEST(BuiltInScene, AllAreValidWithTheDocumentedGeometry) {
  for (const std::string name : {"demo", "sphere", "plane", "ball-bar"}) {
    SCOPED_TRACE(name);
    const Scene scene = MakeBuiltInScene(name);
    std::string why;
    EXPECT_TRUE(scene.IsValid(&why)) << why;
    EXPECT_EQ(scene.calibration.camera.width, 1280);
    EXPECT_EQ(scene.calibration.camera.height, 1024);
    EXPECT_EQ(scene.calibration.projector.width, 1280);
    EXPECT_EQ(scene.calibration.projector.height, 800);
    const Eigen::Vector3d cp = scene.calibration.ProjectorCenterInCamera();
    EXPECT_NEAR(cp.norm(), 110.0, 1e-9);
    // Triangulation angle at the scene centre.
    const Eigen::Vector3d c = scene.Center();
    const double angle_deg =
        std::acos(c.normalized().dot((c - cp).normalized())) * 180.0 / std::numbers::pi;
    EXPECT_GT(angle_deg, 15.0);
    EXPECT_LT(angle_deg, 20.0);
    for (const Primitive& p : scene.objects) {
      EXPECT_GE(p.center.z(), 300.0);
      EXPECT_LE(p.center.z(), 400.0);
    }
  }
  const Scene bar = MakeBuiltInScene("ball-bar");
  EXPECT_NEAR((bar.objects[0].center - bar.objects[1].center).norm(), 120.0, 1e-9);
}

TEST(BuiltInScene, UnknownNameListsTheNames) {
  EXPECT_THROW_MSG(MakeBuiltInScene("teapot"),
                   InvalidArgumentError,
                   "unknown built-in scene \"teapot\" (expected one of: demo, sphere, plane, "
                   "ball-bar, jig, half-sphere, half-sphere-collimated, vdi-sphere, vdi-ball-bar, "
                   "vdi-plate, tooth, "
                   "face, steps, tooth-360, head-360)");
}

}  // namespace
}  // namespace fringe
