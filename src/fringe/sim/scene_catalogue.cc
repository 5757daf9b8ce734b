// The built-in scenes (docs/simulation.md lists them): the four bench-top originals with the
// analytic projector and Gaussian noise, and the physically based ones added after them.
#include "fringe/core/error.h"
#include "fringe/sim/mesh.h"
#include "fringe/sim/scene.h"

#include <Eigen/Geometry>

#include <cmath>
#include <memory>
#include <numbers>

namespace fringe {
namespace {

Primitive MakeSphere(const std::string& name, const Eigen::Vector3d& center, double radius) {
  Primitive p;
  p.name = name;
  p.kind = PrimitiveKind::kSphere;
  p.center = center;
  p.radius = radius;
  return p;
}

Primitive MakePlane(const std::string& name,
                    const Eigen::Vector3d& point,
                    const Eigen::Vector3d& normal) {
  Primitive p;
  p.name = name;
  p.kind = PrimitiveKind::kPlane;
  p.center = point;
  p.normal = normal.normalized();
  return p;
}

// A square rod of side `side` from sphere centre a to b (its ends end inside the spheres).
Primitive MakeRod(const std::string& name,
                  const Eigen::Vector3d& a,
                  const Eigen::Vector3d& b,
                  double side) {
  Primitive p;
  p.name = name;
  p.kind = PrimitiveKind::kBox;
  p.center = 0.5 * (a + b);
  const Eigen::Vector3d x = (b - a).normalized();
  const Eigen::Vector3d y = (-Eigen::Vector3d::UnitZ()).cross(x).normalized();
  const Eigen::Vector3d z = x.cross(y);
  p.rotation.col(0) = x;
  p.rotation.col(1) = y;
  p.rotation.col(2) = z;
  p.size = Eigen::Vector3d((b - a).norm(), side, side);
  return p;
}

void AddBallBar(const Eigen::Vector3d& a,
                const Eigen::Vector3d& b,
                double radius,
                std::vector<Primitive>* objects) {
  objects->push_back(MakeSphere("ball_bar_a", a, radius));
  objects->push_back(MakeSphere("ball_bar_b", b, radius));
  objects->push_back(MakeRod("ball_bar_rod", a, b, 6.0));
}

// A camera at the origin and a projector at `projector_center` aimed at `aim`, both without
// skew; `dist` may be empty.
Calibration AimedCalibration(int cam_w,
                             int cam_h,
                             double cam_f,
                             std::vector<double> cam_dist,
                             int proj_w,
                             int proj_h,
                             double proj_f,
                             std::vector<double> proj_dist,
                             const Eigen::Vector3d& projector_center,
                             const Eigen::Vector3d& aim) {
  Calibration c;
  c.camera.width = cam_w;
  c.camera.height = cam_h;
  c.camera.K << cam_f, 0.0, (cam_w - 1) / 2.0, 0.0, cam_f, (cam_h - 1) / 2.0, 0.0, 0.0, 1.0;
  c.camera.dist = std::move(cam_dist);
  c.projector.width = proj_w;
  c.projector.height = proj_h;
  c.projector.K << proj_f, 0.0, (proj_w - 1) / 2.0, 0.0, proj_f, (proj_h - 1) / 2.0, 0.0, 0.0, 1.0;
  c.projector.dist = std::move(proj_dist);
  const Eigen::Vector3d z = (aim - projector_center).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  c.R.row(0) = x;
  c.R.row(1) = y;
  c.R.row(2) = z;
  c.T = -c.R * projector_center;
  return c;
}

// The set-up of the bench-top scenes: 1280×1024 camera (f = 2600 px) and 1280×800 projector
// (f = 1900 px), both with mild distortion, the projector `baseline_mm` (110) to the right of
// the camera with its optical axis through `aim_point`: an inspection head with a ~170 x 140 mm
// field at 350 mm and a ~17° triangulation angle.
Calibration BuiltInCalibration(const Eigen::Vector3d& aim_point, double baseline_mm = 110.0) {
  return AimedCalibration(1280,
                          1024,
                          2600.0,
                          {-0.05, 0.02, 0.0005, -0.0003, 0.0},
                          1280,
                          800,
                          1900.0,
                          {-0.03, 0.01, 0.0002, 0.0001, 0.0},
                          Eigen::Vector3d(baseline_mm, 0.0, 0.0),
                          aim_point);
}

// The intraoral probe: 640×480 camera (f = 1000 px), 640×400 projector (f = 700 px), both
// with some barrel distortion, the projector `baseline_mm` beside the camera aimed at
// `aim_point`.
Calibration IntraoralCalibration(double baseline_mm, const Eigen::Vector3d& aim_point) {
  return AimedCalibration(640,
                          480,
                          1000.0,
                          {-0.08, 0.03, 0.0, 0.0, 0.0},
                          640,
                          400,
                          700.0,
                          {-0.04, 0.01, 0.0, 0.0, 0.0},
                          Eigen::Vector3d(baseline_mm, 0.0, 0.0),
                          aim_point);
}

Primitive MakeBox(const std::string& name,
                  const Eigen::Vector3d& center,
                  const Eigen::Vector3d& size,
                  const Eigen::Matrix3d& rotation = Eigen::Matrix3d::Identity()) {
  Primitive p;
  p.name = name;
  p.kind = PrimitiveKind::kBox;
  p.center = center;
  p.size = size;
  p.rotation = rotation;
  return p;
}

Primitive MakeMeshObject(const std::string& name,
                         std::shared_ptr<const TriangleMesh> mesh,
                         const Eigen::Vector3d& center) {
  Primitive p;
  p.name = name;
  p.kind = PrimitiveKind::kMesh;
  p.mesh = std::move(mesh);
  p.center = center;
  return p;
}

// The physically based defaults of the newer built-in scenes: the projector image sampled
// on its pixel grid (8-bit, 92 % fill factor, 0.5 px lens blur) and a 12-bit camera with shot
// + read noise.
void PhysicalDefaults(Scene* scene) {
  scene->projector.sampling = PatternSampling::kPixelGrid;
  scene->projector.pattern_bits = 8;
  scene->projector.fill_factor = 0.92;
  scene->projector.blur_px = 0.5;
  scene->sensor.bit_depth = 12;
  scene->sensor.noise_model = NoiseModel::kPhysical;
  scene->sensor.full_well_e = 20000.0;
  scene->sensor.read_noise_e = 8.0;
  scene->illumination.projector_dn = 3000.0;  // ≈ 73 % of 4095 at white on albedo 1
  scene->illumination.ambient_dn = 100.0;
}

// The scenes added after the first four; false for an unknown name.
bool MakeExtendedScene(const std::string& name, Scene* scene) {
  const Eigen::Vector3d toward_camera(0.0, 0.0, -1.0);
  if (name == "jig") {
    // A close-range set-up (≈ 59 × 47 mm field at 120 mm, 35 mm baseline ≈ 16°).
    scene->calibration = AimedCalibration(1280,
                                          1024,
                                          2600.0,
                                          {-0.05, 0.02, 0.0, 0.0, 0.0},
                                          1280,
                                          800,
                                          1900.0,
                                          {-0.03, 0.01, 0.0, 0.0, 0.0},
                                          Eigen::Vector3d(35.0, 0.0, 0.0),
                                          Eigen::Vector3d(0.0, 0.0, 120.0));
    PhysicalDefaults(scene);
    scene->objects.push_back(MakePlane("plate", Eigen::Vector3d(0.0, 0.0, 135.0), toward_camera));
    // The cube turned 30° about y and 20° about x so that three faces are seen.
    const Eigen::Matrix3d r =
        (Eigen::AngleAxisd(20.0 * std::numbers::pi / 180.0, Eigen::Vector3d::UnitX()) *
         Eigen::AngleAxisd(30.0 * std::numbers::pi / 180.0, Eigen::Vector3d::UnitY()))
            .toRotationMatrix();
    scene->objects.push_back(
        MakeBox("cube", Eigen::Vector3d(-11.0, 0.0, 120.0), Eigen::Vector3d(15.0, 15.0, 15.0), r));
    scene->objects.push_back(MakeSphere("ball", Eigen::Vector3d(12.0, 2.0, 122.0), 5.0));
    return true;
  }
  if (name == "half-sphere") {
    // Intraoral paper: 512 × 512 camera, f = 973 px, reference plane at L = 200 mm, projector
    // D = 30 mm beside the camera, aimed at the sphere.
    scene->calibration = AimedCalibration(512,
                                          512,
                                          973.0,
                                          {},
                                          1024,
                                          768,
                                          1400.0,
                                          {},
                                          Eigen::Vector3d(30.0, 0.0, 0.0),
                                          Eigen::Vector3d(0.0, 0.0, 200.0));
    scene->projector.sampling = PatternSampling::kPixelGrid;
    scene->projector.pattern_bits = 16;
    scene->projector.blur_px = 0.5;
    // The paper's simulation evaluates the fringe at each pixel centre: point samples.
    scene->camera.integrate_pixel_area = false;
    scene->sensor.bit_depth = 16;
    scene->sensor.noise_sigma_dn = 0.0;
    scene->illumination.projector_dn = 40000.0;
    scene->illumination.ambient_dn = 2000.0;
    scene->illumination.black_level = 0.0;
    scene->illumination.inverse_square_falloff = false;
    scene->objects.push_back(MakePlane("plane", Eigen::Vector3d(0.0, 0.0, 200.0), toward_camera));
    scene->objects.push_back(MakeSphere("half_sphere", Eigen::Vector3d(0.0, 0.0, 200.0), 4.0));
    return true;
  }
  if (name == "half-sphere-collimated") {
    // The same camera, object and light levels, lit by a grating behind a collimator: a
    // telecentric projector (8.53 px/mm, 120 × 90 mm field) whose light arrives at
    // atan(30/200) = 8.5° from the optical axis, from the +x side.
    MakeExtendedScene("half-sphere", scene);
    scene->calibration.projector_lens = ProjectorLens::kTelecentric;
    const double m = 1024.0 / 120.0;
    scene->calibration.projector.K << m, 0.0, 511.5, 0.0, m, 383.5, 0.0, 0.0, 1.0;
    // Origin of the projector frame on its axis at 200 mm depth: X_p = R·(X − C).
    const Eigen::Vector3d c(0.0, 0.0, 200.0);
    scene->calibration.T = -scene->calibration.R * c;
    scene->illumination.inverse_square_falloff = true;  // the default (half-sphere turns it off)
    return true;
  }
  if (name == "vdi-sphere" || name == "vdi-ball-bar" || name == "vdi-plate") {
    scene->calibration = BuiltInCalibration(Eigen::Vector3d(0.0, 0.0, 350.0));
    PhysicalDefaults(scene);
    if (name == "vdi-sphere") {
      scene->objects.push_back(MakeSphere("sphere", Eigen::Vector3d(10.0, -5.0, 350.0), 15.0));
    } else if (name == "vdi-ball-bar") {
      const Eigen::Vector3d mid(0.0, 0.0, 350.0);
      const Eigen::Vector3d half = 75.0 * Eigen::Vector3d(150.0, 70.0, -30.0).normalized();
      scene->objects.push_back(MakeSphere("ball_bar_a", mid - half, 12.5));
      scene->objects.push_back(MakeSphere("ball_bar_b", mid + half, 12.5));
      scene->objects.push_back(MakeRod("ball_bar_rod", mid - half, mid + half, 8.0));
    } else {
      const Eigen::Matrix3d r =
          (Eigen::AngleAxisd(8.0 * std::numbers::pi / 180.0, Eigen::Vector3d::UnitY()) *
           Eigen::AngleAxisd(-5.0 * std::numbers::pi / 180.0, Eigen::Vector3d::UnitX()))
              .toRotationMatrix();
      scene->objects.push_back(
          MakeBox("plate", Eigen::Vector3d(0.0, 0.0, 350.0), Eigen::Vector3d(160.0, 50.0, 8.0), r));
    }
    return true;
  }
  if (name == "tooth") {
    // Intraoral working distance: ≈ 16 × 12 mm field at 25 mm, projector 6 mm beside.
    scene->calibration = IntraoralCalibration(6.0, Eigen::Vector3d(0.0, 0.0, 25.0));
    PhysicalDefaults(scene);
    scene->illumination.reference_distance_mm = 25.0;
    auto mesh = std::make_shared<TriangleMesh>(
        MakeHeightFieldMesh(ToothHeightMm, -10.0, 10.0, -9.0, 9.0, 321, 289));
    Primitive tooth = MakeMeshObject("tooth", mesh, Eigen::Vector3d(0.0, 0.0, 28.0));
    tooth.albedo = 0.7;
    tooth.specular = 0.05;  // enamel: a weak, broad gloss
    tooth.shininess = 30.0;
    scene->objects.push_back(tooth);
    return true;
  }
  if (name == "face") {
    scene->calibration = BuiltInCalibration(Eigen::Vector3d(0.0, 0.0, 530.0), 150.0);
    PhysicalDefaults(scene);
    scene->illumination.reference_distance_mm = 540.0;
    auto mesh = std::make_shared<TriangleMesh>(
        MakeHeightFieldMesh(FaceHeightMm, -140.0, 140.0, -115.0, 115.0, 561, 461));
    scene->objects.push_back(MakeMeshObject("face", mesh, Eigen::Vector3d(0.0, 0.0, 560.0)));
    return true;
  }
  if (name == "tooth-360" || name == "head-360") {
    // Closed objects for multi-view scanning (sim/multiview.h): the object's up (its +y)
    // along the default turntable axis, tilted kTurntableElevationDeg towards the camera,
    // and its front (−z) facing the camera.
    const double e = kTurntableElevationDeg * std::numbers::pi / 180.0;
    const Eigen::Matrix3d upright =
        Eigen::AngleAxisd(e, Eigen::Vector3d::UnitX()).toRotationMatrix() *
        Eigen::Vector3d(-1.0, -1.0, 1.0).asDiagonal();
    const bool tooth = name == "tooth-360";
    const Eigen::Vector3d centre(0.0, 0.0, tooth ? 36.0 : 620.0);
    if (tooth) {
      // The intraoral rig of "tooth" aimed further out: ≈ 23 × 17 mm at 36 mm.
      scene->calibration = IntraoralCalibration(8.0, centre);
    } else {
      // The "face" rig aimed at the head: ≈ 300 × 240 mm at 620 mm.
      scene->calibration = BuiltInCalibration(centre, 170.0);
    }
    PhysicalDefaults(scene);
    scene->illumination.reference_distance_mm = centre.z();
    auto mesh = std::make_shared<TriangleMesh>(tooth ? MakeRadialMesh(MolarRadiusMm, 200000)
                                                     : MakeRadialMesh(HeadRadiusMm, 400000));
    Primitive object = MakeMeshObject(tooth ? "molar" : "head", mesh, centre);
    object.rotation = upright;
    if (tooth) {
      object.albedo = 0.7;
      object.specular = 0.05;
      object.shininess = 30.0;
    }
    scene->objects.push_back(object);
    return true;
  }
  if (name == "steps") {
    scene->calibration = BuiltInCalibration(Eigen::Vector3d(0.0, 0.0, 345.0));
    PhysicalDefaults(scene);
    scene->objects.push_back(MakePlane("floor", Eigen::Vector3d(0.0, 0.0, 350.0), toward_camera));
    const double heights[4] = {2.0, 5.0, 10.0, 20.0};
    for (int i = 0; i < 4; ++i) {
      const double h = heights[i];
      scene->objects.push_back(MakeBox("step_" + std::to_string(static_cast<int>(h)) + "mm",
                                       Eigen::Vector3d(-52.5 + 35.0 * i, 0.0, 350.0 - h / 2.0),
                                       Eigen::Vector3d(30.0, 100.0, h)));
    }
    return true;
  }
  return false;
}

}  // namespace

std::vector<std::string> BuiltInSceneNames() {
  return {"demo",
          "sphere",
          "plane",
          "ball-bar",
          "jig",
          "half-sphere",
          "half-sphere-collimated",
          "vdi-sphere",
          "vdi-ball-bar",
          "vdi-plate",
          "tooth",
          "face",
          "steps",
          "tooth-360",
          "head-360"};
}

std::vector<std::string> BuiltInSceneDescriptions() {
  return {
      "demo: floor plane, sphere r 30 mm and a ball bar at 330-400 mm (1280x1024, analytic "
      "pattern, Gaussian noise)",
      "sphere: one sphere r 30 mm at 350 mm on an empty background",
      "plane: an infinite plane at 350 mm tilted ~10 deg",
      "ball-bar: two spheres r 12 mm, centres 120 mm apart, joined by a rod",
      "jig: calibration jig, 15x15x15 mm cube and a 10 mm ball before a plate at 120 mm",
      "half-sphere: half-sphere r 4 mm on a plane, 512x512 camera, f 973 px, L 200 mm, "
      "D 30 mm (intraoral paper), noise-free 16-bit, point-sampled pixels",
      "half-sphere-collimated: the same with a telecentric (grating + collimator) projector "
      "at 8.5 deg incidence",
      "vdi-sphere: VDI/VDE 2634-2 probing sphere, diameter 30 mm, at 350 mm",
      "vdi-ball-bar: VDI/VDE 2634-2 ball bar, spheres diameter 25 mm, centres 150 mm apart",
      "vdi-plate: VDI/VDE 2634-2 flatness plate 160 x 50 x 8 mm, tilted",
      "tooth: tooth-like crown mesh (10 x 11 x 7 mm) at 20-28 mm, 640x480 camera, "
      "physical sensor",
      "face: face-like freeform mesh (150 x 200 mm head) at 480-560 mm, 1280x1024 camera",
      "steps: four blocks 2, 5, 10, 20 mm high on a plane at 350 mm (height discontinuities)",
      "tooth-360: closed molar (11 x 14 x 10 mm, crown with four cusps) at 36 mm for turntable "
      "scans, 640x480 camera",
      "head-360: closed head (140 x 180 x 170 mm, face, ears) at 620 mm for turntable scans, "
      "1280x1024 camera"};
}

Scene MakeBuiltInScene(const std::string& name) {
  Scene scene;
  if (name == "demo") {
    scene.calibration = BuiltInCalibration(Eigen::Vector3d(0.0, 0.0, 370.0));
    scene.objects.push_back(
        MakePlane("floor", Eigen::Vector3d(0.0, 0.0, 400.0), Eigen::Vector3d(0.0, 0.0, -1.0)));
    scene.objects.push_back(MakeSphere("sphere", Eigen::Vector3d(-35.0, 10.0, 370.0), 30.0));
    AddBallBar(Eigen::Vector3d(25.0, -40.0, 345.0),
               Eigen::Vector3d(60.0, 35.0, 330.0),
               10.0,
               &scene.objects);
  } else if (name == "sphere") {
    scene.calibration = BuiltInCalibration(Eigen::Vector3d(0.0, 0.0, 350.0));
    scene.objects.push_back(MakeSphere("sphere", Eigen::Vector3d(0.0, 0.0, 350.0), 30.0));
  } else if (name == "plane") {
    scene.calibration = BuiltInCalibration(Eigen::Vector3d(0.0, 0.0, 350.0));
    scene.objects.push_back(MakePlane(
        "plane", Eigen::Vector3d(0.0, 0.0, 350.0), Eigen::Vector3d(0.1, -0.15, -1.0).normalized()));
  } else if (name == "ball-bar") {
    scene.calibration = BuiltInCalibration(Eigen::Vector3d(0.0, 0.0, 350.0));
    // Centres exactly 120 mm apart along a direction tilted in depth.
    const Eigen::Vector3d mid(0.0, 0.0, 350.0);
    const Eigen::Vector3d half = 60.0 * Eigen::Vector3d(180.0, 80.0, -40.0).normalized();
    AddBallBar(mid - half, mid + half, 12.0, &scene.objects);
  } else if (MakeExtendedScene(name, &scene)) {
  } else {
    std::string names;
    for (const std::string& n : BuiltInSceneNames()) names += (names.empty() ? "" : ", ") + n;
    FRINGE_THROW(InvalidArgumentError)
        << "unknown built-in scene \"" << name << "\" (expected one of: " << names << ")";
  }
  return scene;
}

}  // namespace fringe
