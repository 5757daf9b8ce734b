#include "fringe/io/ground_truth.h"

#include "fringe/core/error.h"
#include "fringe/io/file_util.h"
#include "fringe/io/float_tiff.h"
#include "fringe/io/json_util.h"

#include <opencv2/imgcodecs.hpp>

#include <array>
#include <cmath>
#include <optional>

namespace fringe {
namespace {

using nlohmann::json;
using nlohmann::ordered_json;
using namespace io_internal;

constexpr std::string_view kFormat = "fringe-truth/1";
constexpr const char* kTruthFile = "truth.json";
constexpr std::array<std::string_view, 4> kObjectKinds = {"plane", "sphere", "box", "mesh"};

// Default file names of the maps (the "files" object of truth.json may name others).
constexpr const char* kXyzFile = "xyz.tiff";
constexpr const char* kMaskFile = "mask.png";
constexpr const char* kObjectIdFile = "object_id.png";
constexpr const char* kNormalFile = "normal.tiff";
constexpr const char* kModulationFile = "modulation.tiff";
constexpr const char* kProjectorUvFile = "projector_uv.tiff";
constexpr const char* kVisibleFile = "visible.png";
constexpr const char* kShadowFile = "shadow.png";
constexpr const char* kPhaseFile = "phase.tiff";

bool IsObjectKind(const std::string& kind) {
  for (std::string_view k : kObjectKinds) {
    if (kind == k) return true;
  }
  return false;
}

void CheckMapSize(const cv::Mat& map, const cv::Size& size, const char* name) {
  if (!map.empty() && map.size() != size) {
    FRINGE_THROW(InvalidArgumentError)
        << "WriteGroundTruth: " << name << " is " << map.cols << "x" << map.rows << ", expected "
        << size.width << "x" << size.height << " like xyz";
  }
}

void WritePng(const cv::Mat& image, const std::filesystem::path& path) {
  bool ok = false;
  try {
    ok = cv::imwrite(path.string(), image);
  } catch (const cv::Exception& e) {
    FRINGE_THROW(IoError) << path.string() << ": cannot write PNG: " << e.what();
  }
  if (!ok) FRINGE_THROW(IoError) << path.string() << ": cannot write PNG";
}

cv::Mat ReadPng(const std::filesystem::path& path, int type, const char* what) {
  const std::string file = path.string();
  const std::string bytes = ReadWholeFile(path, file, "a PNG file");
  cv::Mat image;
  try {
    if (!bytes.empty()) {
      image = cv::imdecode(
          cv::Mat(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data())),
          cv::IMREAD_UNCHANGED);
    }
  } catch (const cv::Exception&) {
    image.release();
  }
  if (image.empty()) {
    FRINGE_THROW(FormatError) << file << ": not a decodable PNG image (expected " << what << ")";
  }
  if (image.type() != type) {
    FRINGE_THROW(FormatError) << file << ": " << cv::typeToString(image.type())
                              << " image, expected " << cv::typeToString(type) << " (" << what
                              << ")";
  }
  return image;
}

void CheckReadSize(const cv::Mat& map,
                   const cv::Size& size,
                   const std::filesystem::path& path,
                   const std::string& truth_file) {
  if (map.size() != size) {
    FRINGE_THROW(FormatError) << path.string() << ": size " << map.cols << "x" << map.rows
                              << ", expected " << size.width << "x" << size.height
                              << " (width and height of " << truth_file << ")";
  }
}

TruthObject ObjectFromJson(const json& value, const std::string& name) {
  ExpectObject(value, name);
  TruthObject object;
  object.name = AsString(Require(value, "name", name), KeyName(name, "name"));
  object.kind = AsString(Require(value, "kind", name), KeyName(name, "kind"));
  if (!IsObjectKind(object.kind)) {
    FRINGE_THROW(FormatError) << KeyName(name, "kind") << ": unknown kind \"" << object.kind
                              << "\" (expected plane, sphere, box or mesh)";
  }
  object.center = AsVector3(Require(value, "center", name), KeyName(name, "center"));
  if (const json* radius = Find(value, "radius")) {
    object.radius = AsFiniteNumber(*radius, KeyName(name, "radius"));
  }
  if (const json* normal = Find(value, "normal")) {
    object.normal = AsVector3(*normal, KeyName(name, "normal"));
  }
  if (const json* size = Find(value, "size")) {
    object.size = AsVector3(*size, KeyName(name, "size"));
  }
  if (object.kind == "sphere" && !(object.radius > 0)) {
    FRINGE_THROW(FormatError) << KeyName(name, "radius") << ": a sphere needs a radius > 0 (got "
                              << object.radius << ")";
  }
  if (object.kind == "plane" && !(object.normal.norm() > 0)) {
    FRINGE_THROW(FormatError) << KeyName(name, "normal") << ": a plane needs a non-zero normal";
  }
  if ((object.kind == "box" || object.kind == "mesh") && !(object.size.minCoeff() > 0)) {
    FRINGE_THROW(FormatError) << KeyName(name, "size")
                              << ": a box needs three positive edge lengths";
  }
  return object;
}

}  // namespace

void WriteGroundTruth(const GroundTruth& truth, const std::filesystem::path& folder) {
  if (truth.xyz.empty()) {
    FRINGE_THROW(InvalidArgumentError) << "WriteGroundTruth: xyz is empty";
  }
  const cv::Size size = truth.xyz.size();
  CheckMapSize(truth.lit_visible, size, "lit_visible");
  CheckMapSize(truth.object_id, size, "object_id");
  CheckMapSize(truth.normal, size, "normal");
  CheckMapSize(truth.modulation, size, "modulation");
  CheckMapSize(truth.projector_uv, size, "projector_uv");
  CheckMapSize(truth.visible, size, "visible");
  CheckMapSize(truth.shadow, size, "shadow");
  CheckMapSize(truth.phase, size, "phase");
  if (truth.phase_axis != "x" && truth.phase_axis != "y") {
    FRINGE_THROW(InvalidArgumentError) << "WriteGroundTruth: phase_axis must be \"x\" or \"y\" "
                                       << "(got \"" << truth.phase_axis << "\")";
  }
  if (!(truth.phase_periods >= 0) || !std::isfinite(truth.phase_periods)) {
    FRINGE_THROW(InvalidArgumentError) << "WriteGroundTruth: phase_periods must be finite and "
                                       << ">= 0 (got " << truth.phase_periods << ")";
  }
  if (!(truth.noise_sigma_dn >= 0) || !std::isfinite(truth.noise_sigma_dn)) {
    FRINGE_THROW(InvalidArgumentError) << "WriteGroundTruth: noise_sigma_dn must be finite and "
                                       << ">= 0 (got " << truth.noise_sigma_dn << ")";
  }

  ordered_json out;
  out["format"] = kFormat;
  out["width"] = size.width;
  out["height"] = size.height;
  out["noise_sigma_dn"] = truth.noise_sigma_dn;
  if (!truth.phase.empty()) {
    out["phase_periods"] = truth.phase_periods;
    out["phase_axis"] = truth.phase_axis;
  }
  ordered_json objects = ordered_json::array();
  for (std::size_t i = 0; i < truth.objects.size(); ++i) {
    const TruthObject& object = truth.objects[i];
    const std::string name = "WriteGroundTruth: objects[" + std::to_string(i) + "]";
    if (!IsObjectKind(object.kind)) {
      FRINGE_THROW(InvalidArgumentError) << name << ".kind: unknown kind \"" << object.kind
                                         << "\" (expected plane, sphere, box or mesh)";
    }
    ordered_json entry;
    entry["name"] = object.name;
    entry["kind"] = object.kind;
    entry["center"] = VectorToJson(object.center, name + ".center");
    entry["radius"] = FiniteForJson(object.radius, name + ".radius");
    entry["normal"] = VectorToJson(object.normal, name + ".normal");
    entry["size"] = VectorToJson(object.size, name + ".size");
    objects.push_back(std::move(entry));
  }

  std::error_code ec;
  std::filesystem::create_directories(folder, ec);
  if (ec) FRINGE_THROW(IoError) << folder.string() << ": cannot create folder: " << ec.message();

  ordered_json files;
  files["xyz"] = kXyzFile;
  WriteFloatTiff(truth.xyz, folder / kXyzFile);
  if (!truth.lit_visible.empty()) {
    files["mask"] = kMaskFile;
    cv::Mat mask = cv::Mat(truth.lit_visible) != 0;  // 255 where lit and visible
    WritePng(mask, folder / kMaskFile);
  }
  if (!truth.object_id.empty()) {
    files["object_id"] = kObjectIdFile;
    WritePng(truth.object_id, folder / kObjectIdFile);
  }
  if (!truth.normal.empty()) {
    files["normal"] = kNormalFile;
    WriteFloatTiff(truth.normal, folder / kNormalFile);
  }
  if (!truth.modulation.empty()) {
    files["modulation"] = kModulationFile;
    WriteFloatTiff(truth.modulation, folder / kModulationFile);
  }
  if (!truth.projector_uv.empty()) {
    files["projector_uv"] = kProjectorUvFile;
    WriteFloatTiff(truth.projector_uv, folder / kProjectorUvFile);
  }
  if (!truth.visible.empty()) {
    files["visible"] = kVisibleFile;
    WritePng(cv::Mat(truth.visible) != 0, folder / kVisibleFile);
  }
  if (!truth.shadow.empty()) {
    files["shadow"] = kShadowFile;
    WritePng(cv::Mat(truth.shadow) != 0, folder / kShadowFile);
  }
  if (!truth.phase.empty()) {
    files["phase"] = kPhaseFile;
    WriteFloatTiff(truth.phase, folder / kPhaseFile);
  }
  out["files"] = std::move(files);
  out["objects"] = std::move(objects);
  WriteJsonFile(out, folder / kTruthFile);
}

GroundTruth ReadGroundTruth(const std::filesystem::path& folder) {
  const std::filesystem::path truth_path = folder / kTruthFile;
  const json root = ReadJsonFile(truth_path);
  const std::string file = truth_path.string();
  const std::string top = file + ":";
  ExpectObject(root, file);

  const std::string format = AsString(Require(root, "format", top), KeyName(top, "format"));
  if (format != kFormat && format.rfind(std::string(kFormat) + ".", 0) != 0) {
    FRINGE_THROW(FormatError) << KeyName(top, "format") << ": expected \"" << kFormat
                              << "\" (got \"" << format << "\")";
  }
  const long width = AsInteger(Require(root, "width", top), KeyName(top, "width"));
  const long height = AsInteger(Require(root, "height", top), KeyName(top, "height"));
  if (width <= 0 || height <= 0) {
    FRINGE_THROW(FormatError) << file << ": width and height must be positive (got " << width << "x"
                              << height << ")";
  }
  const cv::Size size(static_cast<int>(width), static_cast<int>(height));

  GroundTruth truth;
  truth.noise_sigma_dn =
      AsFiniteNumber(Require(root, "noise_sigma_dn", top), KeyName(top, "noise_sigma_dn"));
  if (truth.noise_sigma_dn < 0) {
    FRINGE_THROW(FormatError) << KeyName(top, "noise_sigma_dn") << ": must be >= 0 (got "
                              << truth.noise_sigma_dn << ")";
  }

  const std::string files_name = KeyName(top, "files");
  const json& files = Require(root, "files", top);
  ExpectObject(files, files_name);
  auto map_path = [&](std::string_view key) -> std::optional<std::filesystem::path> {
    const json* entry = Find(files, key);
    if (entry == nullptr) return std::nullopt;
    const std::filesystem::path name = AsString(*entry, KeyName(files_name, key));
    return name.is_absolute() ? name : folder / name;
  };

  const auto xyz_path = map_path("xyz");
  if (!xyz_path)
    FRINGE_THROW(FormatError) << KeyName(files_name, "xyz") << ": missing required key";
  truth.xyz = ReadFloatTiff(*xyz_path, 3, "the ground-truth XYZ map");
  CheckReadSize(truth.xyz, size, *xyz_path, file);
  if (const auto path = map_path("mask")) {
    const cv::Mat mask = ReadPng(*path, CV_8UC1, "the 8-bit lit-and-visible mask");
    CheckReadSize(mask, size, *path, file);
    cv::Mat binary = mask != 0;
    truth.lit_visible = binary / 255;
  }
  if (const auto path = map_path("object_id")) {
    truth.object_id = ReadPng(*path, CV_16UC1, "the 16-bit object id map");
    CheckReadSize(truth.object_id, size, *path, file);
  }
  if (const auto path = map_path("normal")) {
    truth.normal = ReadFloatTiff(*path, 3, "the normal map");
    CheckReadSize(truth.normal, size, *path, file);
  }
  if (const auto path = map_path("modulation")) {
    truth.modulation = ReadFloatTiff(*path, 1, "the modulation map");
    CheckReadSize(truth.modulation, size, *path, file);
  }
  if (const auto path = map_path("projector_uv")) {
    truth.projector_uv = ReadFloatTiff(*path, 2, "the projector (u, v) map");
    CheckReadSize(truth.projector_uv, size, *path, file);
  }
  auto read_mask = [&](std::string_view key, const char* what, cv::Mat_<uint8_t>* out) {
    if (const auto path = map_path(key)) {
      const cv::Mat mask = ReadPng(*path, CV_8UC1, what);
      CheckReadSize(mask, size, *path, file);
      cv::Mat binary = mask != 0;
      *out = binary / 255;
    }
  };
  read_mask("visible", "the 8-bit visibility mask", &truth.visible);
  read_mask("shadow", "the 8-bit shadow mask", &truth.shadow);
  if (const auto path = map_path("phase")) {
    truth.phase = ReadFloatTiff(*path, 1, "the absolute phase map");
    CheckReadSize(truth.phase, size, *path, file);
    if (const json* periods = Find(root, "phase_periods")) {
      truth.phase_periods = AsFiniteNumber(*periods, KeyName(top, "phase_periods"));
    }
    if (const json* axis = Find(root, "phase_axis")) {
      truth.phase_axis = AsString(*axis, KeyName(top, "phase_axis"));
      if (truth.phase_axis != "x" && truth.phase_axis != "y") {
        FRINGE_THROW(FormatError) << KeyName(top, "phase_axis")
                                  << ": expected \"x\" or \"y\" (got \"" << truth.phase_axis
                                  << "\")";
      }
    }
  }

  const std::string objects_name = KeyName(top, "objects");
  const json& objects = Require(root, "objects", top);
  ExpectArray(objects, objects_name);
  for (std::size_t i = 0; i < objects.size(); ++i) {
    truth.objects.push_back(ObjectFromJson(objects[i], IndexName(objects_name, i)));
  }
  if (!truth.object_id.empty()) {
    double max_id = 0;
    cv::minMaxLoc(truth.object_id, nullptr, &max_id);
    if (max_id > static_cast<double>(truth.objects.size())) {
      FRINGE_THROW(FormatError) << map_path("object_id")->string() << ": object id "
                                << static_cast<int>(max_id) << " but " << file << " lists "
                                << truth.objects.size() << " objects";
    }
  }
  return truth;
}

}  // namespace fringe
