#include "fringe/sim/scene.h"

#include "fringe/core/error.h"
#include "fringe/io/calibration_io.h"

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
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
  in.Throw(path, "unknown kind \"" + kind + "\" (expected plane, sphere or box)");
}

Primitive ReadPrimitive(const JsonReader& in, const Json& j, int index) {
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
      if (auto it = j.find("rotation"); it != j.end()) {
        p.rotation = in.Mat3(*it, path + ".rotation");
      }
      break;
  }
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
  }
  return "unknown";
}

bool Primitive::IsValid(std::string* why) const {
  if (!center.allFinite()) return Fail(why, "center: must be finite (got " + VecStr(center) + ")");
  if (!(std::isfinite(albedo) && albedo >= 0.0 && albedo <= 1.0)) {
    return Fail(why, "albedo: must be in [0, 1] (got " + Num(albedo) + ")");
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
  if (bit_depth != 8 && bit_depth != 16) {
    return Fail(why, "sensor.bit_depth: must be 8 or 16 (got " + std::to_string(bit_depth) + ")");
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
    scene.objects.push_back(ReadPrimitive(in, objects[i], static_cast<int>(i)));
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
    std::string why;
    if (!s.IsValid(&why)) in.ThrowReason("", why);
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
  c["R"] = Mat3Json(scene.calibration.R);
  c["T"] = Vec3Json(scene.calibration.T);
  j["calibration"] = c;
  j["objects"] = Json::array();
  for (const Primitive& p : scene.objects) {
    Json o;
    o["name"] = p.name;
    o["kind"] = ToString(p.kind);
    o["center"] = Vec3Json(p.center);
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
    }
    o["albedo"] = p.albedo;
    j["objects"].push_back(o);
  }
  const IlluminationOptions& l = scene.illumination;
  j["illumination"] = {{"projector_dn", l.projector_dn},
                       {"ambient_dn", l.ambient_dn},
                       {"black_level", l.black_level},
                       {"inverse_square_falloff", l.inverse_square_falloff},
                       {"reference_distance_mm", l.reference_distance_mm}};
  const SensorOptions& s = scene.sensor;
  j["sensor"] = {{"bit_depth", s.bit_depth},
                 {"noise_sigma_dn", s.noise_sigma_dn},
                 {"gain", s.gain},
                 {"seed", s.seed}};
  std::ofstream file(path);
  if (!file) FRINGE_THROW(IoError) << path.string() << ": cannot write scene file";
  file << j.dump(2) << "\n";
  if (!file) FRINGE_THROW(IoError) << path.string() << ": error while writing scene file";
}

// ---- Built-in scenes ----------------------------------------------------------------------

std::vector<std::string> BuiltInSceneNames() { return {"demo", "sphere", "plane", "ball-bar"}; }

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
  } else {
    std::string names;
    for (const std::string& n : BuiltInSceneNames()) names += (names.empty() ? "" : ", ") + n;
    FRINGE_THROW(InvalidArgumentError)
        << "unknown built-in scene \"" << name << "\" (expected one of: " << names << ")";
  }
  return scene;
}

}  // namespace fringe
