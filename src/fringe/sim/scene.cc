#include "fringe/sim/scene.h"

#include "fringe/core/error.h"
#include "fringe/io/calibration_io.h"
#include "fringe/io/float_tiff.h"

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <numbers>
#include <random>
#include <sstream>

namespace fringe {
namespace {

using Json = nlohmann::json;

constexpr const char* kSceneFormat = "fringe-scene/1";

bool Fail(std::string* why, const std::string& message) {
  if (why != nullptr) *why = message;
  return false;
}

std::string Num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

std::string VecStr(const Eigen::Vector3d& v) {
  std::ostringstream s;
  s << "[" << v.x() << ", " << v.y() << ", " << v.z() << "]";
  return s.str();
}

bool IsRotation(const Eigen::Matrix3d& r, double* deviation) {
  *deviation = (r.transpose() * r - Eigen::Matrix3d::Identity()).norm();
  return r.allFinite() && *deviation < 1e-6 && r.determinant() > 0.0;
}

// ---- JSON reading with "file: key: what" messages ------------------------------------------

// Reads typed values from a parsed document; every error names the file and the key path.
class JsonReader {
 public:
  explicit JsonReader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void Throw(const std::string& key, const std::string& what) const {
    FRINGE_THROW(FormatError) << file_ << ": " << key << ": " << what;
  }

  // Throws for a validity reason "key: what" (as the IsValid methods word them), the key
  // prefixed with `prefix`.
  [[noreturn]] void ThrowReason(const std::string& prefix, const std::string& why) const {
    const size_t colon = why.find(": ");
    if (colon == std::string::npos) Throw(prefix.empty() ? "(document)" : prefix, why);
    Throw(prefix + why.substr(0, colon), why.substr(colon + 2));
  }

  static const char* TypeName(const Json& j) { return j.type_name(); }

  const Json& Get(const Json& object, const std::string& key, const std::string& path) const {
    auto it = object.find(key);
    if (it == object.end()) Throw(path, "missing");
    return *it;
  }

  const Json& Object(const Json& j, const std::string& path) const {
    if (!j.is_object()) Throw(path, std::string("expected an object (got ") + TypeName(j) + ")");
    return j;
  }

  double Number(const Json& j, const std::string& path) const {
    if (j.is_null()) {
      Throw(path, "expected a finite number (got null; NaN and infinity are not allowed)");
    }
    if (!j.is_number()) {
      Throw(path, std::string("expected a finite number (got ") + TypeName(j) + ")");
    }
    const double v = j.get<double>();
    if (!std::isfinite(v)) Throw(path, "expected a finite number (got " + Num(v) + ")");
    return v;
  }

  int Int(const Json& j, const std::string& path) const {
    const double v = Number(j, path);
    if (v != std::floor(v) || std::abs(v) > 1e9) {
      Throw(path, "expected an integer (got " + Num(v) + ")");
    }
    return static_cast<int>(v);
  }

  uint64_t UInt64(const Json& j, const std::string& path) const {
    if (j.is_number_unsigned()) return j.get<uint64_t>();
    if (j.is_number_integer()) Throw(path, "expected an integer >= 0 (got " + j.dump() + ")");
    Throw(path, std::string("expected an integer >= 0 (got ") + TypeName(j) + ")");
  }

  bool Bool(const Json& j, const std::string& path) const {
    if (!j.is_boolean())
      Throw(path, std::string("expected true or false (got ") + TypeName(j) + ")");
    return j.get<bool>();
  }

  std::string String(const Json& j, const std::string& path) const {
    if (!j.is_string()) Throw(path, std::string("expected a string (got ") + TypeName(j) + ")");
    return j.get<std::string>();
  }

  std::vector<double> Numbers(const Json& j, const std::string& path) const {
    if (!j.is_array()) Throw(path, std::string("expected an array (got ") + TypeName(j) + ")");
    std::vector<double> out;
    for (size_t i = 0; i < j.size(); ++i)
      out.push_back(Number(j[i], path + "[" + std::to_string(i) + "]"));
    return out;
  }

  Eigen::Vector3d Vec3(const Json& j, const std::string& path) const {
    if (!j.is_array() || j.size() != 3) {
      Throw(path,
            std::string("expected an array of 3 numbers (got ") +
                (j.is_array() ? std::to_string(j.size()) + " entries" : TypeName(j)) + ")");
    }
    const std::vector<double> v = Numbers(j, path);
    return Eigen::Vector3d(v[0], v[1], v[2]);
  }

  Eigen::Matrix3d Mat3(const Json& j, const std::string& path) const {
    if (!j.is_array() || j.size() != 3) {
      Throw(path,
            std::string("expected 3 rows of 3 numbers (got ") +
                (j.is_array() ? std::to_string(j.size()) + " rows" : TypeName(j)) + ")");
    }
    Eigen::Matrix3d m;
    for (int r = 0; r < 3; ++r) m.row(r) = Vec3(j[r], path + "[" + std::to_string(r) + "]");
    return m;
  }

  // Optional keys: return `fallback` when absent.
  double NumberOr(const Json& object,
                  const std::string& key,
                  const std::string& path,
                  double fallback) const {
    auto it = object.find(key);
    return it == object.end() ? fallback : Number(*it, path);
  }

  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

PinholeModel ReadDevice(const JsonReader& in, const Json& j, const std::string& path) {
  in.Object(j, path);
  PinholeModel d;
  d.width = in.Int(in.Get(j, "width", path + ".width"), path + ".width");
  d.height = in.Int(in.Get(j, "height", path + ".height"), path + ".height");
  d.K = in.Mat3(in.Get(j, "K", path + ".K"), path + ".K");
  if (auto it = j.find("dist"); it != j.end()) d.dist = in.Numbers(*it, path + ".dist");
  return d;
}

Json DeviceJson(const PinholeModel& d) {
  Json j;
  j["width"] = d.width;
  j["height"] = d.height;
  j["K"] = Json::array();
  for (int r = 0; r < 3; ++r) j["K"].push_back({d.K(r, 0), d.K(r, 1), d.K(r, 2)});
  j["dist"] = d.dist;
  return j;
}

Json Vec3Json(const Eigen::Vector3d& v) { return Json::array({v.x(), v.y(), v.z()}); }

Json Mat3Json(const Eigen::Matrix3d& m) {
  Json j = Json::array();
  for (int r = 0; r < 3; ++r) j.push_back({m(r, 0), m(r, 1), m(r, 2)});
  return j;
}

Calibration ReadCalibrationObject(const JsonReader& in, const Json& j) {
  in.Object(j, "calibration");
  if (auto it = j.find("format"); it != j.end()) {
    const std::string format = in.String(*it, "calibration.format");
    if (format != "fringe-calibration/1") {
      in.Throw("calibration.format",
               "unsupported format \"" + format + "\" (expected fringe-calibration/1)");
    }
  }
  if (auto it = j.find("units"); it != j.end()) {
    const std::string units = in.String(*it, "calibration.units");
    if (units != "mm") in.Throw("calibration.units", "expected \"mm\" (got \"" + units + "\")");
  }
  Calibration c;
  if (auto it = j.find("model"); it != j.end()) {
    const std::string model = in.String(*it, "calibration.model");
    if (model == "telecentric-projector") {
      c.projector_lens = ProjectorLens::kTelecentric;
    } else if (model != "pinhole") {
      in.Throw("calibration.model",
               "unknown model \"" + model + "\" (expected pinhole or telecentric-projector)");
    }
  }
  c.camera = ReadDevice(in, in.Get(j, "camera", "calibration.camera"), "calibration.camera");
  c.projector =
      ReadDevice(in, in.Get(j, "projector", "calibration.projector"), "calibration.projector");
  c.R = in.Mat3(in.Get(j, "R", "calibration.R"), "calibration.R");
  c.T = in.Vec3(in.Get(j, "T", "calibration.T"), "calibration.T");
  return c;
}

PrimitiveKind ParseKind(const JsonReader& in, const std::string& kind, const std::string& path) {
  if (kind == "plane") return PrimitiveKind::kPlane;
  if (kind == "sphere") return PrimitiveKind::kSphere;
  if (kind == "box") return PrimitiveKind::kBox;
  if (kind == "mesh") return PrimitiveKind::kMesh;
  in.Throw(path, "unknown kind \"" + kind + "\" (expected plane, sphere, box or mesh)");
}

std::filesystem::path Resolve(const std::filesystem::path& base, const std::string& name) {
  std::filesystem::path p = name;
  return p.is_relative() ? base / p : p;
}

// A texture image as CV_32FC1 in [0, 1]: 8/16-bit grey or colour (converted to grey), or a
// float TIFF used as is.
std::shared_ptr<const cv::Mat> ReadTexture(const std::filesystem::path& path,
                                           const JsonReader& in,
                                           const std::string& key) {
  const cv::Mat image = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  if (image.empty()) in.Throw(key, "cannot read texture image " + path.string());
  double scale = 1.0;
  if (image.depth() == CV_8U) {
    scale = 1.0 / 255.0;
  } else if (image.depth() == CV_16U) {
    scale = 1.0 / 65535.0;
  } else if (image.depth() != CV_32F) {
    in.Throw(key, "texture " + path.string() + ": expected an 8/16-bit or float image");
  }
  cv::Mat f;
  image.convertTo(f, CV_MAKETYPE(CV_32F, image.channels()), scale);
  auto out = std::make_shared<cv::Mat>();
  if (f.channels() >= 3) {
    // Rec. 601 luma of B, G, R (cv::cvtColor's weights; imgproc is not a dependency of sim).
    std::vector<cv::Mat> ch;
    cv::split(f, ch);
    *out = 0.114 * ch[0] + 0.587 * ch[1] + 0.299 * ch[2];
  } else if (f.channels() == 1) {
    *out = f;
  } else {
    in.Throw(key, "texture " + path.string() + ": expected 1, 3 or 4 channels");
  }
  return out;
}

Primitive ReadPrimitive(const JsonReader& in,
                        const Json& j,
                        int index,
                        const std::filesystem::path& base) {
  const std::string path = "objects[" + std::to_string(index) + "]";
  in.Object(j, path);
  Primitive p;
  p.kind =
      ParseKind(in, in.String(in.Get(j, "kind", path + ".kind"), path + ".kind"), path + ".kind");
  if (auto it = j.find("name"); it != j.end()) {
    p.name = in.String(*it, path + ".name");
  } else {
    p.name = std::string(ToString(p.kind)) + "_" + std::to_string(index);
  }
  p.center = in.Vec3(in.Get(j, "center", path + ".center"), path + ".center");
  p.albedo = in.NumberOr(j, "albedo", path + ".albedo", p.albedo);
  switch (p.kind) {
    case PrimitiveKind::kPlane:
      p.normal = in.Vec3(in.Get(j, "normal", path + ".normal"), path + ".normal");
      p.half_size = in.NumberOr(j, "half_size", path + ".half_size", 0.0);
      break;
    case PrimitiveKind::kSphere:
      p.radius = in.Number(in.Get(j, "radius", path + ".radius"), path + ".radius");
      break;
    case PrimitiveKind::kBox:
      p.size = in.Vec3(in.Get(j, "size", path + ".size"), path + ".size");
      break;
    case PrimitiveKind::kMesh: {
      const std::string file = in.String(in.Get(j, "file", path + ".file"), path + ".file");
      p.mesh_file = file;
      try {
        p.mesh = std::make_shared<TriangleMesh>(ReadMesh(Resolve(base, file)));
      } catch (const Error& e) {
        in.Throw(path + ".file", e.what());
      }
      p.scale = in.NumberOr(j, "scale", path + ".scale", p.scale);
      break;
    }
  }
  if (auto it = j.find("rotation"); it != j.end()) p.rotation = in.Mat3(*it, path + ".rotation");
  if (auto it = j.find("texture"); it != j.end()) {
    const Json& t = in.Object(*it, path + ".texture");
    const std::string file =
        in.String(in.Get(t, "file", path + ".texture.file"), path + ".texture.file");
    p.texture_file = file;
    p.texture = ReadTexture(Resolve(base, file), in, path + ".texture.file");
    p.texture_size_mm = in.NumberOr(t, "size_mm", path + ".texture.size_mm", p.texture_size_mm);
  }
  p.specular = in.NumberOr(j, "specular", path + ".specular", p.specular);
  p.shininess = in.NumberOr(j, "shininess", path + ".shininess", p.shininess);
  std::string why;
  if (!p.IsValid(&why)) in.ThrowReason(path + ".", why);
  return p;
}

// ---- Built-in scenes ----------------------------------------------------------------------

Calibration BuiltInCalibration(const Eigen::Vector3d& aim_point) {
  Calibration c;
  c.camera.width = 1280;
  c.camera.height = 1024;
  c.camera.K << 2600.0, 0.0, 639.5, 0.0, 2600.0, 511.5, 0.0, 0.0, 1.0;
  c.camera.dist = {-0.05, 0.02, 0.0005, -0.0003, 0.0};
  c.projector.width = 1280;
  c.projector.height = 800;
  c.projector.K << 1900.0, 0.0, 639.5, 0.0, 1900.0, 399.5, 0.0, 0.0, 1.0;
  c.projector.dist = {-0.03, 0.01, 0.0002, 0.0001, 0.0};
  // Projector 110 mm to the right of the camera, optical axis through `aim_point`: a bench-top
  // inspection head with a ~170 x 140 mm field at 350 mm and a ~17° triangulation angle.
  const Eigen::Vector3d projector_center(110.0, 0.0, 0.0);
  const Eigen::Vector3d z = (aim_point - projector_center).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  c.R.row(0) = x;
  c.R.row(1) = y;
  c.R.row(2) = z;
  c.T = -c.R * projector_center;
  return c;
}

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
    scene->calibration = AimedCalibration(640,
                                          480,
                                          1000.0,
                                          {-0.08, 0.03, 0.0, 0.0, 0.0},
                                          640,
                                          400,
                                          700.0,
                                          {-0.04, 0.01, 0.0, 0.0, 0.0},
                                          Eigen::Vector3d(6.0, 0.0, 0.0),
                                          Eigen::Vector3d(0.0, 0.0, 25.0));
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
    scene->calibration = AimedCalibration(1280,
                                          1024,
                                          2600.0,
                                          {-0.05, 0.02, 0.0005, -0.0003, 0.0},
                                          1280,
                                          800,
                                          1900.0,
                                          {-0.03, 0.01, 0.0002, 0.0001, 0.0},
                                          Eigen::Vector3d(150.0, 0.0, 0.0),
                                          Eigen::Vector3d(0.0, 0.0, 530.0));
    PhysicalDefaults(scene);
    scene->illumination.reference_distance_mm = 540.0;
    auto mesh = std::make_shared<TriangleMesh>(
        MakeHeightFieldMesh(FaceHeightMm, -140.0, 140.0, -115.0, 115.0, 561, 461));
    scene->objects.push_back(MakeMeshObject("face", mesh, Eigen::Vector3d(0.0, 0.0, 560.0)));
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

// ---- Primitive, options and scene validity ------------------------------------------------

const char* ToString(PrimitiveKind kind) {
  switch (kind) {
    case PrimitiveKind::kPlane:
      return "plane";
    case PrimitiveKind::kSphere:
      return "sphere";
    case PrimitiveKind::kBox:
      return "box";
    case PrimitiveKind::kMesh:
      return "mesh";
  }
  return "unknown";
}

bool Primitive::IsValid(std::string* why) const {
  if (!center.allFinite()) return Fail(why, "center: must be finite (got " + VecStr(center) + ")");
  if (!(std::isfinite(albedo) && albedo >= 0.0 && albedo <= 1.0)) {
    return Fail(why, "albedo: must be in [0, 1] (got " + Num(albedo) + ")");
  }
  if (!(std::isfinite(specular) && specular >= 0.0)) {
    return Fail(why, "specular: must be finite and >= 0 (got " + Num(specular) + ")");
  }
  if (!(std::isfinite(shininess) && shininess > 0.0)) {
    return Fail(why, "shininess: must be finite and > 0 (got " + Num(shininess) + ")");
  }
  if (texture) {
    if (texture->empty() || texture->type() != CV_32FC1) {
      return Fail(why, "texture: must be a non-empty CV_32FC1 image");
    }
    if (!(std::isfinite(texture_size_mm) && texture_size_mm > 0.0)) {
      return Fail(why,
                  "texture_size_mm: must be finite and > 0 (got " + Num(texture_size_mm) + ")");
    }
  }
  double rotation_deviation = 0.0;
  if ((kind == PrimitiveKind::kMesh || kind == PrimitiveKind::kSphere) &&
      !IsRotation(rotation, &rotation_deviation)) {
    return Fail(why,
                "rotation: not a proper rotation (|R^T R - I| = " + Num(rotation_deviation) +
                    ", det = " + Num(rotation.determinant()) + ")");
  }
  switch (kind) {
    case PrimitiveKind::kPlane:
      if (!normal.allFinite() || !(normal.norm() > 0.0)) {
        return Fail(why, "normal: must be finite and non-zero (got " + VecStr(normal) + ")");
      }
      if (!(std::isfinite(half_size) && half_size >= 0.0)) {
        return Fail(why, "half_size: must be finite and >= 0 (got " + Num(half_size) + ")");
      }
      return true;
    case PrimitiveKind::kSphere:
      if (!(std::isfinite(radius) && radius > 0.0)) {
        return Fail(why, "radius: must be finite and > 0 (got " + Num(radius) + ")");
      }
      return true;
    case PrimitiveKind::kBox: {
      if (!size.allFinite() || !(size.minCoeff() > 0.0)) {
        return Fail(why, "size: must be finite and > 0 (got " + VecStr(size) + ")");
      }
      double deviation = 0.0;
      if (!IsRotation(rotation, &deviation)) {
        return Fail(why,
                    "rotation: not a proper rotation (|R^T R - I| = " + Num(deviation) +
                        ", det = " + Num(rotation.determinant()) + ")");
      }
      return true;
    }
    case PrimitiveKind::kMesh: {
      if (!mesh) return Fail(why, "mesh: no triangles loaded");
      std::string reason;
      if (!mesh->IsValid(&reason)) return Fail(why, "mesh: " + reason);
      if (!(std::isfinite(scale) && scale > 0.0)) {
        return Fail(why, "scale: must be finite and > 0 (got " + Num(scale) + ")");
      }
      return true;
    }
  }
  return Fail(why, "kind: unknown");
}

void Primitive::PlaneAxes(Eigen::Vector3d* e1, Eigen::Vector3d* e2) const {
  const Eigen::Vector3d n = normal.normalized();
  Eigen::Vector3d a = Eigen::Vector3d::UnitX() - n.x() * n;
  if (a.norm() < 1e-3) a = Eigen::Vector3d::UnitY() - n.y() * n;
  *e1 = a.normalized();
  *e2 = n.cross(*e1);
}

bool SensorOptions::IsValid(std::string* why) const {
  if (bit_depth != 8 && bit_depth != 10 && bit_depth != 12 && bit_depth != 16) {
    return Fail(
        why, "sensor.bit_depth: must be 8, 10, 12 or 16 (got " + std::to_string(bit_depth) + ")");
  }
  if (!(std::isfinite(full_well_e) && full_well_e > 0.0)) {
    return Fail(why, "sensor.full_well_e: must be finite and > 0 (got " + Num(full_well_e) + ")");
  }
  if (!(std::isfinite(read_noise_e) && read_noise_e >= 0.0)) {
    return Fail(why,
                "sensor.read_noise_e: must be finite and >= 0 (got " + Num(read_noise_e) + ")");
  }
  if (!(std::isfinite(exposure) && exposure > 0.0)) {
    return Fail(why, "sensor.exposure: must be finite and > 0 (got " + Num(exposure) + ")");
  }
  if (!(std::isfinite(response_gamma) && response_gamma > 0.0)) {
    return Fail(why,
                "sensor.response_gamma: must be finite and > 0 (got " + Num(response_gamma) + ")");
  }
  if (!(std::isfinite(noise_sigma_dn) && noise_sigma_dn >= 0.0)) {
    return Fail(why,
                "sensor.noise_sigma_dn: must be finite and >= 0 (got " + Num(noise_sigma_dn) + ")");
  }
  if (!(std::isfinite(gain) && gain > 0.0)) {
    return Fail(why, "sensor.gain: must be finite and > 0 (got " + Num(gain) + ")");
  }
  return true;
}

double SensorOptions::MaxDn() const { return std::ldexp(1.0, bit_depth) - 1.0; }

const char* ToString(NoiseModel model) {
  return model == NoiseModel::kPhysical ? "physical" : "gaussian";
}

NoiseModel ParseNoiseModel(const std::string& name) {
  if (name == "gaussian") return NoiseModel::kGaussian;
  if (name == "physical") return NoiseModel::kPhysical;
  FRINGE_THROW(InvalidArgumentError)
      << "unknown noise model \"" << name << "\" (expected gaussian or physical)";
}

const char* ToString(PatternSampling sampling) {
  return sampling == PatternSampling::kPixelGrid ? "pixel-grid" : "analytic";
}

PatternSampling ParsePatternSampling(const std::string& name) {
  if (name == "analytic") return PatternSampling::kAnalytic;
  if (name == "pixel-grid") return PatternSampling::kPixelGrid;
  FRINGE_THROW(InvalidArgumentError)
      << "unknown pattern sampling \"" << name << "\" (expected analytic or pixel-grid)";
}

bool CameraOptions::IsValid(std::string* why) const {
  const int n = static_cast<int>(std::lround(std::sqrt(std::max(samples_per_pixel, 0))));
  if (samples_per_pixel < 1 || n * n != samples_per_pixel || samples_per_pixel > 1024) {
    return Fail(why,
                "camera.samples_per_pixel: must be a square 1, 4, 9, ... <= 1024 (got " +
                    std::to_string(samples_per_pixel) + ")");
  }
  if (!(std::isfinite(f_number) && f_number >= 0.0)) {
    return Fail(why, "camera.f_number: must be finite and >= 0 (got " + Num(f_number) + ")");
  }
  if (f_number > 0.0 && !(std::isfinite(focus_distance_mm) && focus_distance_mm > 0.0)) {
    return Fail(why,
                "camera.focus_distance_mm: must be finite and > 0 with an f-number (got " +
                    Num(focus_distance_mm) + ")");
  }
  if (!(std::isfinite(pixel_pitch_um) && pixel_pitch_um > 0.0)) {
    return Fail(why,
                "camera.pixel_pitch_um: must be finite and > 0 (got " + Num(pixel_pitch_um) + ")");
  }
  return true;
}

double CameraOptions::BlurDiameterPx(double fx_px, double z_mm) const {
  if (!(f_number > 0.0)) return 0.0;
  const double aperture_mm = fx_px * pixel_pitch_um * 1e-3 / f_number;
  return aperture_mm * fx_px * std::abs(z_mm - focus_distance_mm) / (z_mm * focus_distance_mm);
}

bool ProjectorOptions::IsValid(std::string* why) const {
  if (pattern_bits != 8 && pattern_bits != 16) {
    return Fail(
        why, "projector.pattern_bits: must be 8 or 16 (got " + std::to_string(pattern_bits) + ")");
  }
  if (!(std::isfinite(fill_factor) && fill_factor > 0.0 && fill_factor <= 1.0)) {
    return Fail(why, "projector.fill_factor: must be in (0, 1] (got " + Num(fill_factor) + ")");
  }
  if (!(std::isfinite(gamma) && gamma > 0.0)) {
    return Fail(why, "projector.gamma: must be finite and > 0 (got " + Num(gamma) + ")");
  }
  if (!(std::isfinite(blur_px) && blur_px >= 0.0)) {
    return Fail(why, "projector.blur_px: must be finite and >= 0 (got " + Num(blur_px) + ")");
  }
  if (!(std::isfinite(f_number) && f_number >= 0.0)) {
    return Fail(why, "projector.f_number: must be finite and >= 0 (got " + Num(f_number) + ")");
  }
  if (f_number > 0.0 && !(std::isfinite(focus_distance_mm) && focus_distance_mm > 0.0)) {
    return Fail(why,
                "projector.focus_distance_mm: must be finite and > 0 with an f-number (got " +
                    Num(focus_distance_mm) + ")");
  }
  if (!(std::isfinite(pixel_pitch_um) && pixel_pitch_um > 0.0)) {
    return Fail(
        why, "projector.pixel_pitch_um: must be finite and > 0 (got " + Num(pixel_pitch_um) + ")");
  }
  if (sampling == PatternSampling::kAnalytic &&
      (fill_factor != 1.0 || blur_px > 0.0 || f_number > 0.0)) {
    return Fail(why,
                "projector.sampling: fill_factor, blur_px and f_number need \"pixel-grid\" "
                "sampling (got \"analytic\")");
  }
  return true;
}

double ProjectorOptions::BlurDiameterPx(double fx_px, double z_mm) const {
  if (!(f_number > 0.0)) return 0.0;
  const double aperture_mm = fx_px * pixel_pitch_um * 1e-3 / f_number;
  return aperture_mm * fx_px * std::abs(z_mm - focus_distance_mm) / (z_mm * focus_distance_mm);
}

bool FrameOptions::IsStatic() const {
  if (!poses.empty()) {
    for (const Eigen::Isometry3d& p : poses) {
      if (!p.isApprox(poses.front(), 0.0)) return false;
    }
    return true;
  }
  return velocity_mm_per_frame.isZero(0.0);
}

Eigen::Isometry3d FrameOptions::Pose(int frame) const {
  if (!poses.empty()) {
    FRINGE_CHECK(frame >= 0 && frame < static_cast<int>(poses.size()))
        << "frames.poses: no pose for frame " << frame << " (" << poses.size() << " given)";
    return poses[frame];
  }
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = static_cast<double>(frame) * velocity_mm_per_frame;
  return pose;
}

bool FrameOptions::IsValid(std::string* why) const {
  if (!velocity_mm_per_frame.allFinite()) {
    return Fail(why, "frames.velocity_mm_per_frame: must be finite");
  }
  for (size_t i = 0; i < poses.size(); ++i) {
    double deviation = 0.0;
    if (!poses[i].translation().allFinite() || !IsRotation(poses[i].linear(), &deviation)) {
      return Fail(why,
                  "frames.poses[" + std::to_string(i) + "]: not a rigid motion (rotation " +
                      "deviation " + Num(deviation) + ")");
    }
  }
  for (size_t i = 0; i < shift_errors_rad.size(); ++i) {
    if (!std::isfinite(shift_errors_rad[i])) {
      return Fail(why, "frames.shift_errors_rad[" + std::to_string(i) + "]: must be finite");
    }
  }
  return true;
}

std::vector<Eigen::Isometry3d> MakeHandheldTrajectory(int frames,
                                                      double translation_mm,
                                                      double rotation_deg,
                                                      const Eigen::Vector3d& pivot,
                                                      uint64_t seed) {
  FRINGE_CHECK_GE(frames, 1) << "hand-held trajectory frames";
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> phase(0.0, 2.0 * std::numbers::pi);
  // Per axis: sum of sinusoids with periods of 23, 11 and 5 frames (tremor and drift), each
  // started at a random phase, normalised so that |offset| <= amplitude and frame 0 = 0.
  double ph[6][3];
  for (auto& axis : ph) {
    for (double& p : axis) p = phase(rng);
  }
  constexpr double kPeriods[3] = {23.0, 11.0, 5.0};
  constexpr double kWeights[3] = {0.6, 0.3, 0.1};
  auto wave = [&](int axis, int k) {
    double v = 0.0;
    for (int j = 0; j < 3; ++j) {
      v += kWeights[j] * (std::sin(2.0 * std::numbers::pi * k / kPeriods[j] + ph[axis][j]) -
                          std::sin(ph[axis][j]));
    }
    return 0.5 * v;
  };
  std::vector<Eigen::Isometry3d> poses;
  for (int k = 0; k < frames; ++k) {
    const Eigen::Vector3d t(wave(0, k), wave(1, k), wave(2, k));
    const Eigen::Vector3d r(wave(3, k), wave(4, k), wave(5, k));
    const double angle = r.norm() * rotation_deg * std::numbers::pi / 180.0;
    Eigen::Matrix3d rot = Eigen::Matrix3d::Identity();
    if (angle > 0.0) rot = Eigen::AngleAxisd(angle, r.normalized()).toRotationMatrix();
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = rot;
    pose.translation() = pivot - rot * pivot + translation_mm * t;
    poses.push_back(pose);
  }
  return poses;
}

bool IlluminationOptions::IsValid(std::string* why) const {
  if (!(std::isfinite(projector_dn) && projector_dn >= 0.0)) {
    return Fail(
        why, "illumination.projector_dn: must be finite and >= 0 (got " + Num(projector_dn) + ")");
  }
  if (!(std::isfinite(ambient_dn) && ambient_dn >= 0.0)) {
    return Fail(why,
                "illumination.ambient_dn: must be finite and >= 0 (got " + Num(ambient_dn) + ")");
  }
  if (!(std::isfinite(black_level) && black_level >= 0.0 && black_level < 1.0)) {
    return Fail(why, "illumination.black_level: must be in [0, 1) (got " + Num(black_level) + ")");
  }
  if (!(std::isfinite(reference_distance_mm) && reference_distance_mm >= 0.0)) {
    return Fail(why,
                "illumination.reference_distance_mm: must be finite and >= 0 (got " +
                    Num(reference_distance_mm) + ")");
  }
  if (interreflection_samples < 1) {
    return Fail(why,
                "illumination.interreflection_samples: must be >= 1 (got " +
                    std::to_string(interreflection_samples) + ")");
  }
  return true;
}

bool Scene::IsValid(std::string* why) const {
  std::string reason;
  if (!calibration.IsValid(&reason)) return Fail(why, "calibration: " + reason);
  if (objects.empty()) return Fail(why, "objects: the scene has no object");
  for (size_t i = 0; i < objects.size(); ++i) {
    if (!objects[i].IsValid(&reason)) {
      return Fail(why, "objects[" + std::to_string(i) + "] (" + objects[i].name + "): " + reason);
    }
  }
  if (!illumination.IsValid(why)) return false;
  if (!sensor.IsValid(why)) return false;
  if (!camera.IsValid(why)) return false;
  if (!projector.IsValid(why)) return false;
  if (!frames.IsValid(why)) return false;
  return true;
}

Eigen::Vector3d Scene::Center() const {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const Primitive& p : objects) sum += p.center;
  return objects.empty() ? sum : Eigen::Vector3d(sum / static_cast<double>(objects.size()));
}

double Scene::ReferenceDistanceMm() const {
  if (illumination.reference_distance_mm > 0.0) return illumination.reference_distance_mm;
  return (Center() - calibration.ProjectorCenterInCamera()).norm();
}

Scene WithCameraWidth(const Scene& scene, int width) {
  const PinholeModel& camera = scene.calibration.camera;
  FRINGE_CHECK_GE(width, 8) << "camera width";
  FRINGE_CHECK_GT(camera.width, 0) << "camera width of the scene";
  const double s = static_cast<double>(width) / camera.width;
  const int height = static_cast<int>(std::lround(camera.height * s));
  FRINGE_CHECK_GE(height, 8) << "camera height for width " << width;
  Scene out = scene;
  PinholeModel& c = out.calibration.camera;
  c.width = width;
  c.height = height;
  c.K(0, 0) *= s;
  c.K(0, 1) *= s;
  c.K(1, 1) *= s;
  c.K(0, 2) = (c.K(0, 2) + 0.5) * s - 0.5;
  c.K(1, 2) = (c.K(1, 2) + 0.5) * s - 0.5;
  return out;
}

// ---- Ray casting --------------------------------------------------------------------------

bool IntersectRay(const Primitive& p,
                  const Eigen::Vector3d& origin,
                  const Eigen::Vector3d& direction,
                  double t_min,
                  double t_max,
                  RayHit* hit) {
  switch (p.kind) {
    case PrimitiveKind::kPlane: {
      // n·(o + t d - c) = 0.
      const Eigen::Vector3d n = p.normal.normalized();
      const double denom = n.dot(direction);
      if (denom == 0.0) return false;
      const double t = n.dot(p.center - origin) / denom;
      if (!(t > t_min && t < t_max)) return false;
      const Eigen::Vector3d x = origin + t * direction;
      if (p.half_size > 0.0) {
        Eigen::Vector3d e1, e2;
        p.PlaneAxes(&e1, &e2);
        const Eigen::Vector3d r = x - p.center;
        if (std::abs(r.dot(e1)) > p.half_size || std::abs(r.dot(e2)) > p.half_size) return false;
      }
      hit->t = t;
      hit->point = x;
      hit->normal = n;
      return true;
    }
    case PrimitiveKind::kSphere: {
      // |o + t d - c|² = r²: a t² + 2 b t + c0 = 0, roots (-b ± sqrt(b² - a c0)) / a.
      const Eigen::Vector3d oc = origin - p.center;
      const double a = direction.squaredNorm();
      const double b = oc.dot(direction);
      const double c0 = oc.squaredNorm() - p.radius * p.radius;
      const double disc = b * b - a * c0;
      if (!(disc >= 0.0) || a == 0.0) return false;
      const double s = std::sqrt(disc);
      // Numerically stable roots: q = -(b + sign(b)·s); t1 = q / a, t2 = c0 / q.
      const double q = -(b + std::copysign(s, b));
      double t0 = q / a;
      double t1 = q != 0.0 ? c0 / q : t0;
      if (t0 > t1) std::swap(t0, t1);
      double t = t0;
      if (!(t > t_min)) t = t1;
      if (!(t > t_min && t < t_max)) return false;
      hit->t = t;
      hit->point = origin + t * direction;
      hit->normal = (hit->point - p.center) / p.radius;
      hit->normal.normalize();
      return true;
    }
    case PrimitiveKind::kBox: {
      // Slab test in the box frame: X_box = R^T (X - c).
      const Eigen::Vector3d o = p.rotation.transpose() * (origin - p.center);
      const Eigen::Vector3d d = p.rotation.transpose() * direction;
      const Eigen::Vector3d h = 0.5 * p.size;
      double t_near = -std::numeric_limits<double>::infinity();
      double t_far = std::numeric_limits<double>::infinity();
      int axis_near = -1, axis_far = -1;
      for (int k = 0; k < 3; ++k) {
        if (d[k] == 0.0) {
          if (o[k] < -h[k] || o[k] > h[k]) return false;
          continue;
        }
        double ta = (-h[k] - o[k]) / d[k];
        double tb = (h[k] - o[k]) / d[k];
        if (ta > tb) std::swap(ta, tb);
        if (ta > t_near) {
          t_near = ta;
          axis_near = k;
        }
        if (tb < t_far) {
          t_far = tb;
          axis_far = k;
        }
      }
      if (!(t_near <= t_far)) return false;
      double t = t_near;
      int axis = axis_near;
      if (!(t > t_min)) {
        t = t_far;
        axis = axis_far;
      }
      if (!(t > t_min && t < t_max) || axis < 0) return false;
      const Eigen::Vector3d xb = o + t * d;
      Eigen::Vector3d nb = Eigen::Vector3d::Zero();
      nb[axis] = xb[axis] > 0.0 ? 1.0 : -1.0;
      hit->t = t;
      hit->point = origin + t * direction;
      hit->normal = p.rotation * nb;
      return true;
    }
    case PrimitiveKind::kMesh: {
      // Brute force in the object frame (Möller–Trumbore); SceneTracer uses Embree instead.
      if (!p.mesh) return false;
      const Eigen::Vector3d o = p.rotation.transpose() * (origin - p.center) / p.scale;
      const Eigen::Vector3d d = p.rotation.transpose() * direction / p.scale;
      const TriangleMesh& m = *p.mesh;
      bool any = false;
      double best = t_max;
      for (size_t i = 0; i < m.triangles.size(); ++i) {
        const Eigen::Vector3d a = m.vertices[m.triangles[i][0]].cast<double>();
        const Eigen::Vector3d e1 = m.vertices[m.triangles[i][1]].cast<double>() - a;
        const Eigen::Vector3d e2 = m.vertices[m.triangles[i][2]].cast<double>() - a;
        const Eigen::Vector3d q = d.cross(e2);
        const double det = e1.dot(q);
        if (det == 0.0) continue;
        const double inv = 1.0 / det;
        const Eigen::Vector3d sv = o - a;
        const double b1 = sv.dot(q) * inv;
        if (b1 < 0.0 || b1 > 1.0) continue;
        const Eigen::Vector3d r = sv.cross(e1);
        const double b2 = d.dot(r) * inv;
        if (b2 < 0.0 || b1 + b2 > 1.0) continue;
        const double t = e2.dot(r) * inv;
        if (!(t > t_min && t < best)) continue;
        best = t;
        any = true;
        hit->t = t;
        hit->point = origin + t * direction;
        hit->normal = (p.rotation * e1.cross(e2)).normalized();
        hit->triangle = static_cast<int>(i);
      }
      return any;
    }
  }
  return false;
}

bool IntersectScene(std::span<const Primitive> objects,
                    const Eigen::Vector3d& origin,
                    const Eigen::Vector3d& direction,
                    double t_min,
                    double t_max,
                    RayHit* hit) {
  bool any = false;
  RayHit candidate;
  for (size_t i = 0; i < objects.size(); ++i) {
    if (IntersectRay(objects[i], origin, direction, t_min, t_max, &candidate)) {
      t_max = candidate.t;
      candidate.object = static_cast<int>(i);
      *hit = candidate;
      any = true;
    }
  }
  return any;
}

bool AnyIntersection(std::span<const Primitive> objects,
                     const Eigen::Vector3d& origin,
                     const Eigen::Vector3d& direction,
                     double t_min,
                     double t_max) {
  RayHit candidate;
  for (const Primitive& p : objects) {
    if (IntersectRay(p, origin, direction, t_min, t_max, &candidate)) return true;
  }
  return false;
}

// ---- JSON ---------------------------------------------------------------------------------

Scene ReadSceneJson(const std::filesystem::path& path) {
  std::ifstream file(path);
  if (!file) FRINGE_THROW(IoError) << path.string() << ": cannot open scene file";
  Json j;
  try {
    j = Json::parse(file);
  } catch (const Json::exception& e) {
    FRINGE_THROW(FormatError) << path.string() << ": not valid JSON (" << e.what() << ")";
  }
  const JsonReader in(path.string());
  in.Object(j, "(document)");
  const std::string format = in.String(in.Get(j, "format", "format"), "format");
  if (format != kSceneFormat) {
    in.Throw("format", "unsupported format \"" + format + "\" (expected " + kSceneFormat + ")");
  }
  if (auto it = j.find("units"); it != j.end()) {
    const std::string units = in.String(*it, "units");
    if (units != "mm") in.Throw("units", "expected \"mm\" (got \"" + units + "\")");
  }

  Scene scene;
  const Json& calibration = in.Get(j, "calibration", "calibration");
  if (calibration.is_string()) {
    std::filesystem::path calibration_path = calibration.get<std::string>();
    if (calibration_path.is_relative()) calibration_path = path.parent_path() / calibration_path;
    scene.calibration = ReadCalibration(calibration_path);
  } else {
    scene.calibration = ReadCalibrationObject(in, calibration);
    std::string why;
    if (!scene.calibration.IsValid(&why)) in.Throw("calibration", why);
  }

  const Json& objects = in.Get(j, "objects", "objects");
  if (!objects.is_array()) {
    in.Throw("objects", std::string("expected an array (got ") + objects.type_name() + ")");
  }
  if (objects.empty()) in.Throw("objects", "the scene has no object");
  for (size_t i = 0; i < objects.size(); ++i) {
    scene.objects.push_back(ReadPrimitive(in, objects[i], static_cast<int>(i), path.parent_path()));
  }

  if (auto it = j.find("illumination"); it != j.end()) {
    const Json& o = in.Object(*it, "illumination");
    IlluminationOptions& l = scene.illumination;
    l.projector_dn = in.NumberOr(o, "projector_dn", "illumination.projector_dn", l.projector_dn);
    l.ambient_dn = in.NumberOr(o, "ambient_dn", "illumination.ambient_dn", l.ambient_dn);
    l.black_level = in.NumberOr(o, "black_level", "illumination.black_level", l.black_level);
    if (auto f = o.find("inverse_square_falloff"); f != o.end()) {
      l.inverse_square_falloff = in.Bool(*f, "illumination.inverse_square_falloff");
    }
    l.reference_distance_mm = in.NumberOr(
        o, "reference_distance_mm", "illumination.reference_distance_mm", l.reference_distance_mm);
    if (auto f = o.find("interreflection"); f != o.end()) {
      l.interreflection = in.Bool(*f, "illumination.interreflection");
    }
    if (auto f = o.find("interreflection_samples"); f != o.end()) {
      l.interreflection_samples = in.Int(*f, "illumination.interreflection_samples");
    }
    std::string why;
    if (!l.IsValid(&why)) in.ThrowReason("", why);
  }
  if (auto it = j.find("sensor"); it != j.end()) {
    const Json& o = in.Object(*it, "sensor");
    SensorOptions& s = scene.sensor;
    if (auto f = o.find("bit_depth"); f != o.end()) s.bit_depth = in.Int(*f, "sensor.bit_depth");
    s.noise_sigma_dn = in.NumberOr(o, "noise_sigma_dn", "sensor.noise_sigma_dn", s.noise_sigma_dn);
    s.gain = in.NumberOr(o, "gain", "sensor.gain", s.gain);
    if (auto f = o.find("seed"); f != o.end()) s.seed = in.UInt64(*f, "sensor.seed");
    if (auto f = o.find("noise_model"); f != o.end()) {
      const std::string name = in.String(*f, "sensor.noise_model");
      if (name == "gaussian") {
        s.noise_model = NoiseModel::kGaussian;
      } else if (name == "physical") {
        s.noise_model = NoiseModel::kPhysical;
      } else {
        in.Throw("sensor.noise_model",
                 "unknown model \"" + name + "\" (expected gaussian or physical)");
      }
    }
    s.full_well_e = in.NumberOr(o, "full_well_e", "sensor.full_well_e", s.full_well_e);
    s.read_noise_e = in.NumberOr(o, "read_noise_e", "sensor.read_noise_e", s.read_noise_e);
    s.exposure = in.NumberOr(o, "exposure", "sensor.exposure", s.exposure);
    s.response_gamma = in.NumberOr(o, "response_gamma", "sensor.response_gamma", s.response_gamma);
    std::string why;
    if (!s.IsValid(&why)) in.ThrowReason("", why);
  }
  if (auto it = j.find("camera"); it != j.end()) {
    const Json& o = in.Object(*it, "camera");
    CameraOptions& c = scene.camera;
    if (auto f = o.find("samples_per_pixel"); f != o.end()) {
      c.samples_per_pixel = in.Int(*f, "camera.samples_per_pixel");
    }
    if (auto f = o.find("integrate_pixel_area"); f != o.end()) {
      c.integrate_pixel_area = in.Bool(*f, "camera.integrate_pixel_area");
    }
    c.f_number = in.NumberOr(o, "f_number", "camera.f_number", c.f_number);
    c.focus_distance_mm =
        in.NumberOr(o, "focus_distance_mm", "camera.focus_distance_mm", c.focus_distance_mm);
    c.pixel_pitch_um = in.NumberOr(o, "pixel_pitch_um", "camera.pixel_pitch_um", c.pixel_pitch_um);
    std::string why;
    if (!c.IsValid(&why)) in.ThrowReason("", why);
  }
  if (auto it = j.find("projector"); it != j.end()) {
    const Json& o = in.Object(*it, "projector");
    ProjectorOptions& p = scene.projector;
    if (auto f = o.find("sampling"); f != o.end()) {
      const std::string name = in.String(*f, "projector.sampling");
      if (name == "analytic") {
        p.sampling = PatternSampling::kAnalytic;
      } else if (name == "pixel-grid") {
        p.sampling = PatternSampling::kPixelGrid;
      } else {
        in.Throw("projector.sampling",
                 "unknown sampling \"" + name + "\" (expected analytic or pixel-grid)");
      }
    }
    if (auto f = o.find("pattern_bits"); f != o.end()) {
      p.pattern_bits = in.Int(*f, "projector.pattern_bits");
    }
    p.fill_factor = in.NumberOr(o, "fill_factor", "projector.fill_factor", p.fill_factor);
    p.gamma = in.NumberOr(o, "gamma", "projector.gamma", p.gamma);
    p.blur_px = in.NumberOr(o, "blur_px", "projector.blur_px", p.blur_px);
    p.f_number = in.NumberOr(o, "f_number", "projector.f_number", p.f_number);
    p.focus_distance_mm =
        in.NumberOr(o, "focus_distance_mm", "projector.focus_distance_mm", p.focus_distance_mm);
    p.pixel_pitch_um =
        in.NumberOr(o, "pixel_pitch_um", "projector.pixel_pitch_um", p.pixel_pitch_um);
    std::string why;
    if (!p.IsValid(&why)) in.ThrowReason("", why);
  }
  if (auto it = j.find("frames"); it != j.end()) {
    const Json& o = in.Object(*it, "frames");
    FrameOptions& f = scene.frames;
    if (auto v = o.find("velocity_mm_per_frame"); v != o.end()) {
      f.velocity_mm_per_frame = in.Vec3(*v, "frames.velocity_mm_per_frame");
    }
    if (auto v = o.find("shift_errors_rad"); v != o.end()) {
      f.shift_errors_rad = in.Numbers(*v, "frames.shift_errors_rad");
    }
    if (auto v = o.find("poses"); v != o.end()) {
      if (!v->is_array()) in.Throw("frames.poses", "expected an array of {R, T} objects");
      for (size_t k = 0; k < v->size(); ++k) {
        const std::string key = "frames.poses[" + std::to_string(k) + "]";
        const Json& e = in.Object((*v)[k], key);
        Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
        pose.linear() = in.Mat3(in.Get(e, "R", key + ".R"), key + ".R");
        pose.translation() = in.Vec3(in.Get(e, "T", key + ".T"), key + ".T");
        f.poses.push_back(pose);
      }
    }
    std::string why;
    if (!f.IsValid(&why)) in.ThrowReason("", why);
  }
  return scene;
}

void WriteSceneJson(const Scene& scene, const std::filesystem::path& path) {
  std::string why;
  FRINGE_CHECK(scene.IsValid(&why)) << path.string() << ": cannot write an invalid scene: " << why;
  Json j;
  j["format"] = kSceneFormat;
  j["units"] = "mm";
  Json c;
  c["format"] = "fringe-calibration/1";
  c["units"] = "mm";
  c["camera"] = DeviceJson(scene.calibration.camera);
  c["projector"] = DeviceJson(scene.calibration.projector);
  if (scene.calibration.projector_lens == ProjectorLens::kTelecentric) {
    c["model"] = "telecentric-projector";
  }
  c["R"] = Mat3Json(scene.calibration.R);
  c["T"] = Vec3Json(scene.calibration.T);
  j["calibration"] = c;
  j["objects"] = Json::array();
  for (size_t i = 0; i < scene.objects.size(); ++i) {
    const Primitive& p = scene.objects[i];
    Json o;
    o["name"] = p.name;
    o["kind"] = ToString(p.kind);
    o["center"] = Vec3Json(p.center);
    // A file-safe stem for generated meshes and textures.
    std::string stem = p.name.empty() ? "object_" + std::to_string(i) : p.name;
    for (char& ch : stem) {
      if (!std::isalnum(static_cast<unsigned char>(ch)) && ch != '-' && ch != '_') ch = '_';
    }
    if (p.kind == PrimitiveKind::kMesh) {
      std::filesystem::path file = p.mesh_file;
      if (file.empty()) {
        file = stem + ".ply";
        WriteMeshPly(*p.mesh, path.parent_path() / file);
      }
      o["file"] = file.string();
      o["scale"] = p.scale;
    }
    if (p.kind == PrimitiveKind::kMesh || p.kind == PrimitiveKind::kSphere) {
      o["rotation"] = Mat3Json(p.rotation);
    }
    if (p.texture) {
      std::filesystem::path file = p.texture_file;
      if (file.empty()) {
        file = stem + "_texture.tiff";
        io_internal::WriteFloatTiff(*p.texture, path.parent_path() / file);
      }
      o["texture"] = {{"file", file.string()}, {"size_mm", p.texture_size_mm}};
    }
    if (p.specular > 0.0) {
      o["specular"] = p.specular;
      o["shininess"] = p.shininess;
    }
    switch (p.kind) {
      case PrimitiveKind::kPlane:
        o["normal"] = Vec3Json(p.normal);
        o["half_size"] = p.half_size;
        break;
      case PrimitiveKind::kSphere:
        o["radius"] = p.radius;
        break;
      case PrimitiveKind::kBox:
        o["size"] = Vec3Json(p.size);
        o["rotation"] = Mat3Json(p.rotation);
        break;
      case PrimitiveKind::kMesh:
        break;
    }
    o["albedo"] = p.albedo;
    j["objects"].push_back(o);
  }
  const IlluminationOptions& l = scene.illumination;
  j["illumination"] = {{"projector_dn", l.projector_dn},
                       {"ambient_dn", l.ambient_dn},
                       {"black_level", l.black_level},
                       {"inverse_square_falloff", l.inverse_square_falloff},
                       {"reference_distance_mm", l.reference_distance_mm},
                       {"interreflection", l.interreflection},
                       {"interreflection_samples", l.interreflection_samples}};
  const SensorOptions& s = scene.sensor;
  j["sensor"] = {{"bit_depth", s.bit_depth},
                 {"noise_model", ToString(s.noise_model)},
                 {"noise_sigma_dn", s.noise_sigma_dn},
                 {"full_well_e", s.full_well_e},
                 {"read_noise_e", s.read_noise_e},
                 {"gain", s.gain},
                 {"exposure", s.exposure},
                 {"response_gamma", s.response_gamma},
                 {"seed", s.seed}};
  const CameraOptions& cam = scene.camera;
  j["camera"] = {{"samples_per_pixel", cam.samples_per_pixel},
                 {"integrate_pixel_area", cam.integrate_pixel_area},
                 {"f_number", cam.f_number},
                 {"focus_distance_mm", cam.focus_distance_mm},
                 {"pixel_pitch_um", cam.pixel_pitch_um}};
  const ProjectorOptions& pr = scene.projector;
  j["projector"] = {{"sampling", ToString(pr.sampling)},
                    {"pattern_bits", pr.pattern_bits},
                    {"fill_factor", pr.fill_factor},
                    {"gamma", pr.gamma},
                    {"blur_px", pr.blur_px},
                    {"f_number", pr.f_number},
                    {"focus_distance_mm", pr.focus_distance_mm},
                    {"pixel_pitch_um", pr.pixel_pitch_um}};
  Json frames;
  frames["velocity_mm_per_frame"] = Vec3Json(scene.frames.velocity_mm_per_frame);
  frames["shift_errors_rad"] = scene.frames.shift_errors_rad;
  frames["poses"] = Json::array();
  for (const Eigen::Isometry3d& pose : scene.frames.poses) {
    frames["poses"].push_back(
        {{"R", Mat3Json(pose.linear())}, {"T", Vec3Json(pose.translation())}});
  }
  j["frames"] = frames;
  std::ofstream file(path);
  if (!file) FRINGE_THROW(IoError) << path.string() << ": cannot write scene file";
  file << j.dump(2) << "\n";
  if (!file) FRINGE_THROW(IoError) << path.string() << ": error while writing scene file";
}

// ---- Built-in scenes ----------------------------------------------------------------------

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
          "steps"};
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
      "steps: four blocks 2, 5, 10, 20 mm high on a plane at 350 mm (height discontinuities)"};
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
