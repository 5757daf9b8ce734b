// fringe-scene/1 reading and writing (docs/simulation.md). The checks and their wording are
// the shared ones of io/json_util.h; every message names the file and the key path
// ("scene.json: objects[2].kind: unknown kind ..."). Unlike calibration.json, a scene refuses
// NaN and infinity anywhere, also under keys it ignores.
#include "fringe/core/error.h"
#include "fringe/io/calibration_io.h"
#include "fringe/io/float_tiff.h"
#include "fringe/io/json_util.h"
#include "fringe/sim/scene.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cctype>

namespace fringe {
namespace {

using Json = nlohmann::json;
using io_internal::AsBool;
using io_internal::AsFiniteNumber;
using io_internal::AsInt;
using io_internal::AsMatrix3;
using io_internal::AsNumbers;
using io_internal::AsString;
using io_internal::AsUInt64;
using io_internal::AsVector3;
using io_internal::ExpectArray;
using io_internal::ExpectObject;
using io_internal::Find;
using io_internal::FiniteNumberOr;
using io_internal::IndexName;
using io_internal::KeyName;
using io_internal::Require;

constexpr const char* kSceneFormat = "fringe-scene/1";

[[noreturn]] void Throw(const std::string& name, const std::string& what) {
  FRINGE_THROW(FormatError) << name << ": " << what;
}

// Throws for a validity reason "key: what" (as the IsValid methods word them) of the value
// named `parent`; the key is appended to its name.
[[noreturn]] void ThrowReason(const std::string& parent, const std::string& why) {
  const size_t colon = why.find(": ");
  if (colon == std::string::npos) {
    Throw(KeyName(parent, parent.ends_with(':') ? "(document)" : ""), why);
  }
  Throw(KeyName(parent, why.substr(0, colon)), why.substr(colon + 2));
}

// The member `key` of `object` (named `parent`), read by `read` (e.g. AsFiniteNumber).
template <typename Read>
auto Required(const Json& object, std::string_view key, const std::string& parent, Read read) {
  return read(Require(object, key, parent), KeyName(parent, key));
}

PinholeModel ReadDevice(const Json& j, const std::string& name) {
  ExpectObject(j, name);
  PinholeModel d;
  d.width = Required(j, "width", name, AsInt);
  d.height = Required(j, "height", name, AsInt);
  d.K = Required(j, "K", name, AsMatrix3);
  if (const Json* dist = Find(j, "dist")) d.dist = AsNumbers(*dist, KeyName(name, "dist"));
  return d;
}

Json VectorJson(const Eigen::Vector3d& v, const std::string& name) {
  return Json(io_internal::VectorToJson(v, name));
}

Json MatrixJson(const Eigen::Matrix3d& m, const std::string& name) {
  return Json(io_internal::MatrixToJson(m, name));
}

Json DeviceJson(const PinholeModel& d, const std::string& name) {
  Json j;
  j["width"] = d.width;
  j["height"] = d.height;
  j["K"] = MatrixJson(d.K, KeyName(name, "K"));
  j["dist"] = d.dist;
  return j;
}

Calibration ReadCalibrationObject(const Json& j, const std::string& name) {
  ExpectObject(j, name);
  if (const Json* format = Find(j, "format")) {
    const std::string value = AsString(*format, KeyName(name, "format"));
    if (value != "fringe-calibration/1") {
      Throw(KeyName(name, "format"),
            "unsupported format \"" + value + "\" (expected fringe-calibration/1)");
    }
  }
  if (const Json* units = Find(j, "units")) {
    const std::string value = AsString(*units, KeyName(name, "units"));
    if (value != "mm") Throw(KeyName(name, "units"), "expected \"mm\" (got \"" + value + "\")");
  }
  Calibration c;
  if (const Json* model = Find(j, "model")) {
    const std::string value = AsString(*model, KeyName(name, "model"));
    if (value == "telecentric-projector") {
      c.projector_lens = ProjectorLens::kTelecentric;
    } else if (value != "pinhole") {
      Throw(KeyName(name, "model"),
            "unknown model \"" + value + "\" (expected pinhole or telecentric-projector)");
    }
  }
  c.camera = ReadDevice(Require(j, "camera", name), KeyName(name, "camera"));
  c.projector = ReadDevice(Require(j, "projector", name), KeyName(name, "projector"));
  c.R = Required(j, "R", name, AsMatrix3);
  c.T = Required(j, "T", name, AsVector3);
  return c;
}

// A name of the file parsed by `parse` (ParseNoiseModel, ...): its InvalidArgumentError
// becomes the file's FormatError, named by the key.
template <typename Parse>
auto ParseFileName(Parse parse, const std::string& value, const std::string& name) {
  try {
    return parse(value);
  } catch (const InvalidArgumentError& e) {
    Throw(name, e.what());
  }
}

PrimitiveKind ParseKind(const std::string& kind, const std::string& name) {
  return ParseFileName(ParsePrimitiveKind, kind, name);
}

std::filesystem::path Resolve(const std::filesystem::path& base, const std::string& name) {
  std::filesystem::path p = name;
  return p.is_relative() ? base / p : p;
}

// A texture image as CV_32FC1 in [0, 1]: 8/16-bit grey or colour (converted to grey), or a
// float TIFF used as is. Errors are named `key`.
std::shared_ptr<const cv::Mat> ReadTexture(const std::filesystem::path& path,
                                           const std::string& key) {
  const cv::Mat image = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  if (image.empty()) Throw(key, "cannot read texture image " + path.string());
  double scale = 1.0;
  if (image.depth() == CV_8U) {
    scale = 1.0 / 255.0;
  } else if (image.depth() == CV_16U) {
    scale = 1.0 / 65535.0;
  } else if (image.depth() != CV_32F) {
    Throw(key, "texture " + path.string() + ": expected an 8/16-bit or float image");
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
    Throw(key, "texture " + path.string() + ": expected 1, 3 or 4 channels");
  }
  return out;
}

// Object `index` of the array named `objects`; mesh and texture files are read relative to
// `base`.
Primitive ReadPrimitive(const Json& j,
                        int index,
                        const std::string& objects,
                        const std::filesystem::path& base) {
  const std::string name = IndexName(objects, index);
  ExpectObject(j, name);
  Primitive p;
  p.kind = ParseKind(Required(j, "kind", name, AsString), KeyName(name, "kind"));
  if (const Json* object_name = Find(j, "name")) {
    p.name = AsString(*object_name, KeyName(name, "name"));
  } else {
    p.name = std::string(ToString(p.kind)) + "_" + std::to_string(index);
  }
  p.center = Required(j, "center", name, AsVector3);
  p.albedo = FiniteNumberOr(j, "albedo", name, p.albedo);
  switch (p.kind) {
    case PrimitiveKind::kPlane:
      p.normal = Required(j, "normal", name, AsVector3);
      p.half_size = FiniteNumberOr(j, "half_size", name, 0.0);
      break;
    case PrimitiveKind::kSphere:
      p.radius = Required(j, "radius", name, AsFiniteNumber);
      break;
    case PrimitiveKind::kBox:
      p.size = Required(j, "size", name, AsVector3);
      break;
    case PrimitiveKind::kMesh: {
      const std::string file = Required(j, "file", name, AsString);
      p.mesh_file = file;
      try {
        p.mesh = std::make_shared<TriangleMesh>(ReadMesh(Resolve(base, file)));
      } catch (const Error& e) {
        Throw(KeyName(name, "file"), e.what());
      }
      p.scale = FiniteNumberOr(j, "scale", name, p.scale);
      break;
    }
  }
  if (const Json* rotation = Find(j, "rotation")) {
    p.rotation = AsMatrix3(*rotation, KeyName(name, "rotation"));
  }
  if (const Json* texture = Find(j, "texture")) {
    const std::string texture_name = KeyName(name, "texture");
    const Json& t = *texture;
    ExpectObject(t, texture_name);
    const std::string file = Required(t, "file", texture_name, AsString);
    p.texture_file = file;
    p.texture = ReadTexture(Resolve(base, file), KeyName(texture_name, "file"));
    p.texture_size_mm = FiniteNumberOr(t, "size_mm", texture_name, p.texture_size_mm);
  }
  p.specular = FiniteNumberOr(j, "specular", name, p.specular);
  p.shininess = FiniteNumberOr(j, "shininess", name, p.shininess);
  p.subsurface_fraction = FiniteNumberOr(j, "subsurface_fraction", name, p.subsurface_fraction);
  p.subsurface_sigma_mm = FiniteNumberOr(j, "subsurface_sigma_mm", name, p.subsurface_sigma_mm);
  std::string why;
  if (!p.IsValid(&why)) ThrowReason(name, why);
  return p;
}

// The optional top-level sections; `root` names the document ("scene.json:").

void ReadIllumination(const Json& o, const std::string& root, IlluminationOptions* l) {
  const std::string name = KeyName(root, "illumination");
  ExpectObject(o, name);
  l->projector_dn = FiniteNumberOr(o, "projector_dn", name, l->projector_dn);
  l->ambient_dn = FiniteNumberOr(o, "ambient_dn", name, l->ambient_dn);
  l->black_level = FiniteNumberOr(o, "black_level", name, l->black_level);
  if (const Json* f = Find(o, "inverse_square_falloff")) {
    l->inverse_square_falloff = AsBool(*f, KeyName(name, "inverse_square_falloff"));
  }
  l->reference_distance_mm =
      FiniteNumberOr(o, "reference_distance_mm", name, l->reference_distance_mm);
  if (const Json* f = Find(o, "interreflection")) {
    l->interreflection = AsBool(*f, KeyName(name, "interreflection"));
  }
  if (const Json* f = Find(o, "interreflection_samples")) {
    l->interreflection_samples = AsInt(*f, KeyName(name, "interreflection_samples"));
  }
  std::string why;
  if (!l->IsValid(&why)) ThrowReason(root, why);
}

void ReadSensor(const Json& o, const std::string& root, SensorOptions* s) {
  const std::string name = KeyName(root, "sensor");
  ExpectObject(o, name);
  if (const Json* f = Find(o, "bit_depth")) {
    s->bit_depth = AsInt(*f, KeyName(name, "bit_depth"));
  }
  s->noise_sigma_dn = FiniteNumberOr(o, "noise_sigma_dn", name, s->noise_sigma_dn);
  s->gain = FiniteNumberOr(o, "gain", name, s->gain);
  if (const Json* f = Find(o, "seed")) s->seed = AsUInt64(*f, KeyName(name, "seed"));
  if (const Json* f = Find(o, "noise_model")) {
    const std::string model = AsString(*f, KeyName(name, "noise_model"));
    s->noise_model = ParseFileName(ParseNoiseModel, model, KeyName(name, "noise_model"));
  }
  s->full_well_e = FiniteNumberOr(o, "full_well_e", name, s->full_well_e);
  s->read_noise_e = FiniteNumberOr(o, "read_noise_e", name, s->read_noise_e);
  s->exposure = FiniteNumberOr(o, "exposure", name, s->exposure);
  s->response_gamma = FiniteNumberOr(o, "response_gamma", name, s->response_gamma);
  std::string why;
  if (!s->IsValid(&why)) ThrowReason(root, why);
}

void ReadCamera(const Json& o, const std::string& root, CameraOptions* c) {
  const std::string name = KeyName(root, "camera");
  ExpectObject(o, name);
  if (const Json* f = Find(o, "samples_per_pixel")) {
    c->samples_per_pixel = AsInt(*f, KeyName(name, "samples_per_pixel"));
  }
  if (const Json* f = Find(o, "integrate_pixel_area")) {
    c->integrate_pixel_area = AsBool(*f, KeyName(name, "integrate_pixel_area"));
  }
  c->f_number = FiniteNumberOr(o, "f_number", name, c->f_number);
  c->focus_distance_mm = FiniteNumberOr(o, "focus_distance_mm", name, c->focus_distance_mm);
  c->pixel_pitch_um = FiniteNumberOr(o, "pixel_pitch_um", name, c->pixel_pitch_um);
  std::string why;
  if (!c->IsValid(&why)) ThrowReason(root, why);
}

void ReadProjector(const Json& o, const std::string& root, ProjectorOptions* p) {
  const std::string name = KeyName(root, "projector");
  ExpectObject(o, name);
  if (const Json* f = Find(o, "sampling")) {
    const std::string sampling = AsString(*f, KeyName(name, "sampling"));
    p->sampling = ParseFileName(ParsePatternSampling, sampling, KeyName(name, "sampling"));
  }
  if (const Json* f = Find(o, "pattern_bits")) {
    p->pattern_bits = AsInt(*f, KeyName(name, "pattern_bits"));
  }
  p->fill_factor = FiniteNumberOr(o, "fill_factor", name, p->fill_factor);
  p->gamma = FiniteNumberOr(o, "gamma", name, p->gamma);
  p->blur_px = FiniteNumberOr(o, "blur_px", name, p->blur_px);
  p->f_number = FiniteNumberOr(o, "f_number", name, p->f_number);
  p->focus_distance_mm = FiniteNumberOr(o, "focus_distance_mm", name, p->focus_distance_mm);
  p->pixel_pitch_um = FiniteNumberOr(o, "pixel_pitch_um", name, p->pixel_pitch_um);
  std::string why;
  if (!p->IsValid(&why)) ThrowReason(root, why);
}

void ReadFrames(const Json& o, const std::string& root, FrameOptions* f) {
  const std::string name = KeyName(root, "frames");
  ExpectObject(o, name);
  if (const Json* v = Find(o, "velocity_mm_per_frame")) {
    f->velocity_mm_per_frame = AsVector3(*v, KeyName(name, "velocity_mm_per_frame"));
  }
  if (const Json* v = Find(o, "shift_errors_rad")) {
    f->shift_errors_rad = AsNumbers(*v, KeyName(name, "shift_errors_rad"));
  }
  if (const Json* v = Find(o, "poses")) {
    const std::string poses = KeyName(name, "poses");
    ExpectArray(*v, poses);
    for (size_t k = 0; k < v->size(); ++k) {
      const std::string key = IndexName(poses, k);
      const Json& e = (*v)[k];
      ExpectObject(e, key);
      Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
      pose.linear() = Required(e, "R", key, AsMatrix3);
      pose.translation() = Required(e, "T", key, AsVector3);
      f->poses.push_back(pose);
    }
  }
  std::string why;
  if (!f->IsValid(&why)) ThrowReason(root, why);
}

}  // namespace

Scene ReadSceneJson(const std::filesystem::path& path) {
  const Json j = io_internal::ReadJsonFile(path);
  const std::string root = path.string() + ":";
  ExpectObject(j, path.string());
  io_internal::RejectNonFiniteLiterals(j, root);
  const std::string format = Required(j, "format", root, AsString);
  if (format != kSceneFormat) {
    Throw(KeyName(root, "format"),
          "unsupported format \"" + format + "\" (expected " + kSceneFormat + ")");
  }
  if (const Json* units = Find(j, "units")) {
    const std::string value = AsString(*units, KeyName(root, "units"));
    if (value != "mm") Throw(KeyName(root, "units"), "expected \"mm\" (got \"" + value + "\")");
  }

  Scene scene;
  const Json& calibration = Require(j, "calibration", root);
  if (calibration.is_string()) {
    std::filesystem::path calibration_path = calibration.get<std::string>();
    if (calibration_path.is_relative()) calibration_path = path.parent_path() / calibration_path;
    scene.calibration = ReadCalibration(calibration_path);
  } else {
    scene.calibration = ReadCalibrationObject(calibration, KeyName(root, "calibration"));
    std::string why;
    if (!scene.calibration.IsValid(&why)) Throw(KeyName(root, "calibration"), why);
  }

  const std::string objects_name = KeyName(root, "objects");
  const Json& objects = Require(j, "objects", root);
  ExpectArray(objects, objects_name);
  if (objects.empty()) Throw(objects_name, "the scene has no object");
  for (size_t i = 0; i < objects.size(); ++i) {
    scene.objects.push_back(
        ReadPrimitive(objects[i], static_cast<int>(i), objects_name, path.parent_path()));
  }

  if (const Json* o = Find(j, "illumination")) ReadIllumination(*o, root, &scene.illumination);
  if (const Json* o = Find(j, "sensor")) ReadSensor(*o, root, &scene.sensor);
  if (const Json* o = Find(j, "camera")) ReadCamera(*o, root, &scene.camera);
  if (const Json* o = Find(j, "projector")) ReadProjector(*o, root, &scene.projector);
  if (const Json* o = Find(j, "frames")) ReadFrames(*o, root, &scene.frames);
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
  c["camera"] = DeviceJson(scene.calibration.camera, "calibration.camera");
  c["projector"] = DeviceJson(scene.calibration.projector, "calibration.projector");
  if (scene.calibration.projector_lens == ProjectorLens::kTelecentric) {
    c["model"] = "telecentric-projector";
  }
  c["R"] = MatrixJson(scene.calibration.R, "calibration.R");
  c["T"] = VectorJson(scene.calibration.T, "calibration.T");
  j["calibration"] = c;
  j["objects"] = Json::array();
  for (size_t i = 0; i < scene.objects.size(); ++i) {
    const Primitive& p = scene.objects[i];
    const std::string name = IndexName("objects", i);
    Json o;
    o["name"] = p.name;
    o["kind"] = ToString(p.kind);
    o["center"] = VectorJson(p.center, name + ".center");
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
      o["rotation"] = MatrixJson(p.rotation, name + ".rotation");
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
    if (p.subsurface_fraction > 0.0 || p.subsurface_sigma_mm > 0.0) {
      o["subsurface_fraction"] = p.subsurface_fraction;
      o["subsurface_sigma_mm"] = p.subsurface_sigma_mm;
    }
    switch (p.kind) {
      case PrimitiveKind::kPlane:
        o["normal"] = VectorJson(p.normal, name + ".normal");
        o["half_size"] = p.half_size;
        break;
      case PrimitiveKind::kSphere:
        o["radius"] = p.radius;
        break;
      case PrimitiveKind::kBox:
        o["size"] = VectorJson(p.size, name + ".size");
        o["rotation"] = MatrixJson(p.rotation, name + ".rotation");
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
  frames["velocity_mm_per_frame"] =
      VectorJson(scene.frames.velocity_mm_per_frame, "frames.velocity_mm_per_frame");
  frames["shift_errors_rad"] = scene.frames.shift_errors_rad;
  frames["poses"] = Json::array();
  for (size_t k = 0; k < scene.frames.poses.size(); ++k) {
    const Eigen::Isometry3d& pose = scene.frames.poses[k];
    const std::string name = IndexName("frames.poses", k);
    frames["poses"].push_back({{"R", MatrixJson(pose.linear(), name + ".R")},
                               {"T", VectorJson(pose.translation(), name + ".T")}});
  }
  j["frames"] = frames;
  io_internal::WriteJsonFile(j, path, 2);
}

}  // namespace fringe
