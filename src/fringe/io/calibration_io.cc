#include "fringe/io/calibration_io.h"

#include "fringe/core/error.h"
#include "fringe/core/names.h"
#include "fringe/io/float_tiff.h"
#include "fringe/io/json_util.h"

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>

namespace fringe {
namespace {

using nlohmann::json;
using nlohmann::ordered_json;
using namespace io_internal;

constexpr std::string_view kFormat = "fringe-calibration/1";
/// Largest accepted |R^T R - I| (Frobenius norm): files hold 15-17 significant digits, so a
/// true rotation is orthonormal to ~1e-15; 1e-6 also admits rotations printed with 7 digits.
constexpr double kRotationTolerance = 1e-6;
constexpr std::array<std::size_t, 6> kDistortionCounts = {0, 4, 5, 8, 12, 14};
constexpr long kMaxImageSide = 1 << 16;

// Accepts "fringe-calibration/1" and later minor versions "fringe-calibration/1.<n>".
bool IsSupportedFormat(const std::string& format, std::string_view expected) {
  if (format == expected) return true;
  if (format.size() <= expected.size() + 1 || format.compare(0, expected.size(), expected) != 0 ||
      format[expected.size()] != '.') {
    return false;
  }
  return std::all_of(format.begin() + expected.size() + 1, format.end(), [](char c) {
    return c >= '0' && c <= '9';
  });
}

std::string FormatNumber(double x) {
  std::ostringstream s;
  s << x;
  return s.str();
}

double ReadFocalLength(const json& value, const std::string& name) {
  std::string got;
  if (value.is_number()) {
    const double f = value.get<double>();
    if (std::isfinite(f) && f > 0) return f;
    got = FormatNumber(f);
  } else if (!IsNonFiniteLiteral(value, &got)) {
    got = Describe(value);
  }
  FRINGE_THROW(FormatError) << name << ": focal length must be finite and > 0 (got " << got << ")";
}

long ReadImageSide(const json& object, std::string_view key, const std::string& parent) {
  const std::string name = KeyName(parent, key);
  const long side = AsInteger(Require(object, key, parent), name);
  if (side <= 0 || side > kMaxImageSide) {
    FRINGE_THROW(FormatError) << name
                              << ": must be a positive number of pixels (<= " << kMaxImageSide
                              << ") (got " << side << ")";
  }
  return side;
}

Eigen::Matrix3d ReadIntrinsics(const json& value, const std::string& name) {
  ExpectArray(value, name, 3);
  for (int r = 0; r < 3; ++r) ExpectArray(value[r], IndexName(name, r), 3);
  // Focal lengths first, for the most specific message.
  ReadFocalLength(value[0][0], IndexName(IndexName(name, 0), 0));
  ReadFocalLength(value[1][1], IndexName(IndexName(name, 1), 1));
  const Eigen::Matrix3d K = AsMatrix3(value, name);
  // The fixed entries are exact (calibration tools write 0 and 1), as PinholeModel requires.
  if (K(1, 0) != 0.0) {
    FRINGE_THROW(FormatError) << IndexName(IndexName(name, 1), 0) << ": must be 0 (got " << K(1, 0)
                              << ")";
  }
  if (K(2, 0) != 0.0 || K(2, 1) != 0.0 || K(2, 2) != 1.0) {
    FRINGE_THROW(FormatError) << IndexName(name, 2) << ": must be [0, 0, 1] (got [" << K(2, 0)
                              << ", " << K(2, 1) << ", " << K(2, 2) << "])";
  }
  return K;
}

std::vector<double> ReadDistortion(const json& value, const std::string& name) {
  ExpectArray(value, name);
  if (std::find(kDistortionCounts.begin(), kDistortionCounts.end(), value.size()) ==
      kDistortionCounts.end()) {
    FRINGE_THROW(FormatError) << name << ": " << value.size()
                              << " terms (expected 0, 4, 5, 8, 12 or 14)";
  }
  std::vector<double> dist(value.size());
  for (std::size_t i = 0; i < value.size(); ++i) {
    dist[i] = AsFiniteNumber(value[i], IndexName(name, i));
  }
  return dist;
}

PinholeModel ReadDevice(const json& root, std::string_view key, const std::string& top) {
  const std::string name = KeyName(top, key);
  const json& object = Require(root, key, top);
  ExpectObject(object, name);
  PinholeModel device;
  device.width = static_cast<int>(ReadImageSide(object, "width", name));
  device.height = static_cast<int>(ReadImageSide(object, "height", name));
  device.K = ReadIntrinsics(Require(object, "K", name), KeyName(name, "K"));
  device.dist = ReadDistortion(Require(object, "dist", name), KeyName(name, "dist"));
  std::string why;  // the model's remaining rules (e.g. tilt angles within ±π/2)
  if (!device.IsValid(&why)) FRINGE_THROW(FormatError) << name << ": " << why;
  return device;
}

Eigen::Matrix3d ReadRotation(const json& value, const std::string& name) {
  const Eigen::Matrix3d R = AsMatrix3(value, name);
  const double orthonormality = (R.transpose() * R - Eigen::Matrix3d::Identity()).norm();
  if (!(orthonormality <= kRotationTolerance)) {
    FRINGE_THROW(FormatError) << name << ": not a rotation (|R^T R - I| = " << orthonormality
                              << ", expected <= " << kRotationTolerance << ")";
  }
  const double det = R.determinant();
  if (!(det > 0)) {
    FRINGE_THROW(FormatError) << name << ": not a rotation (det R = " << det
                              << ": a reflection, expected det R = +1)";
  }
  return R;
}

ordered_json DeviceToJson(const PinholeModel& device, const std::string& name) {
  ordered_json out;
  out["width"] = device.width;
  out["height"] = device.height;
  out["K"] = MatrixToJson(device.K, name + ".K");
  ordered_json dist = ordered_json::array();
  for (std::size_t i = 0; i < device.dist.size(); ++i) {
    dist.push_back(FiniteForJson(device.dist[i], IndexName(name + ".dist", i)));
  }
  out["dist"] = std::move(dist);
  return out;
}

// "projector": {"response": {"gamma": g}} or {"response": {"lut": [r_0, ..., r_{n-1}]}}
// (ProjectorResponse); `name` is the response's own name.
ProjectorResponse ReadResponse(const json& object, const std::string& name) {
  ExpectObject(object, name);
  ProjectorResponse response;
  const json* gamma = Find(object, "gamma");
  const json* lut = Find(object, "lut");
  if ((gamma == nullptr) == (lut == nullptr)) {
    FRINGE_THROW(FormatError) << name << ": expected exactly one of \"gamma\" and \"lut\"";
  }
  if (gamma != nullptr) {
    response.gamma = AsFiniteNumber(*gamma, KeyName(name, "gamma"));
    if (!(response.gamma > 0.0)) {
      FRINGE_THROW(FormatError) << KeyName(name, "gamma") << ": must be > 0 (got " << response.gamma
                                << ")";
    }
    return response;
  }
  const std::string lut_name = KeyName(name, "lut");
  ExpectArray(*lut, lut_name);
  if (lut->size() < 2) {
    FRINGE_THROW(FormatError) << lut_name << ": " << lut->size()
                              << " entries (expected at least 2)";
  }
  for (std::size_t i = 0; i < lut->size(); ++i) {
    const double r = AsFiniteNumber((*lut)[i], IndexName(lut_name, i));
    if (r < 0.0 || r > 1.0 || (i > 0 && r < response.lut.back())) {
      FRINGE_THROW(FormatError) << IndexName(lut_name, i) << ": " << r
                                << " (expected non-decreasing values in [0, 1])";
    }
    response.lut.push_back(r);
  }
  return response;
}

ordered_json ResponseToJson(const ProjectorResponse& response) {
  const bool lut_ok =
      response.lut.empty() ||
      (response.lut.size() >= 2 && response.lut.front() >= 0.0 && response.lut.back() <= 1.0 &&
       std::is_sorted(response.lut.begin(), response.lut.end()));
  if (!(response.gamma > 0.0) || !lut_ok) {
    FRINGE_THROW(InvalidArgumentError)
        << "refusing to write an invalid calibration: projector.response: expected gamma > 0 "
           "and a lut of >= 2 non-decreasing values in [0, 1]";
  }
  ordered_json out;
  if (response.lut.empty()) {
    out["gamma"] = FiniteForJson(response.gamma, "projector.response.gamma");
  } else {
    ordered_json lut = ordered_json::array();
    for (std::size_t i = 0; i < response.lut.size(); ++i) {
      lut.push_back(FiniteForJson(response.lut[i], IndexName("projector.response.lut", i)));
    }
    out["lut"] = std::move(lut);
  }
  return out;
}

}  // namespace

namespace {

// The header every fringe-calibration/1 object shares: "format" and "units" (mm).
void CheckFormatAndUnits(const nlohmann::json& root, const std::string& top) {
  const std::string format = AsString(Require(root, "format", top), KeyName(top, "format"));
  if (!IsSupportedFormat(format, kFormat)) {
    FRINGE_THROW(FormatError) << KeyName(top, "format") << ": expected \"" << kFormat
                              << "\" (got \"" << format << "\")";
  }
  const std::string units = AsString(Require(root, "units", top), KeyName(top, "units"));
  if (units != "mm") {
    FRINGE_THROW(FormatError) << KeyName(top, "units") << ": unsupported units \"" << units
                              << "\" (expected \"mm\": lengths are millimetres)";
  }
}

}  // namespace

Calibration CalibrationFromJson(const nlohmann::json& root, const std::string& context) {
  const std::string top = context;
  const std::string name = context.ends_with(':') ? context.substr(0, context.size() - 1) : context;
  ExpectObject(root, name);

  CheckFormatAndUnits(root, top);
  ProjectorLens lens = ProjectorLens::kPinhole;
  if (const json* model = Find(root, "model")) {
    const std::string model_name = AsString(*model, KeyName(top, "model"));
    if (model_name == "telecentric-projector") {
      lens = ProjectorLens::kTelecentric;
    } else if (model_name == "reference-plane") {
      FRINGE_THROW(FormatError) << KeyName(top, "model")
                                << ": \"reference-plane\" is a reference-plane system, not a "
                                   "camera + projector calibration (read it with "
                                   "ReadReferencePlaneCalibration)";
    } else if (model_name != "pinhole") {
      FRINGE_THROW(FormatError) << KeyName(top, "model") << ": unsupported model \"" << model_name
                                << "\" (this version reads \"pinhole\", "
                                   "\"telecentric-projector\" and \"reference-plane\")";
    }
  }

  Calibration calibration;
  calibration.projector_lens = lens;
  calibration.camera = ReadDevice(root, "camera", top);
  calibration.projector = ReadDevice(root, "projector", top);
  if (const json* response = Find(Require(root, "projector", top), "response")) {
    calibration.projector_response =
        ReadResponse(*response, KeyName(KeyName(top, "projector"), "response"));
  }
  calibration.R = ReadRotation(Require(root, "R", top), KeyName(top, "R"));
  calibration.T = AsVector3(Require(root, "T", top), KeyName(top, "T"));
  if (calibration.T.norm() == 0.0) {
    FRINGE_THROW(FormatError) << KeyName(top, "T")
                              << ": zero baseline (camera and projector centres coincide; "
                                 "triangulation needs a baseline)";
  }
  std::string why;
  if (!calibration.IsValid(&why)) FRINGE_THROW(FormatError) << name << ": " << why;
  return calibration;
}

nlohmann::ordered_json CalibrationToJson(const Calibration& calibration) {
  std::string why;
  if (!calibration.IsValid(&why)) {
    FRINGE_THROW(InvalidArgumentError) << "refusing to write an invalid calibration: " << why;
  }
  ordered_json out;
  out["format"] = kFormat;
  out["units"] = "mm";
  if (calibration.projector_lens == ProjectorLens::kTelecentric) {
    out["model"] = "telecentric-projector";
  }
  out["camera"] = DeviceToJson(calibration.camera, "camera");
  out["projector"] = DeviceToJson(calibration.projector, "projector");
  if (calibration.projector_response) {
    out["projector"]["response"] = ResponseToJson(*calibration.projector_response);
  }
  out["R"] = MatrixToJson(calibration.R, "R");
  out["T"] = VectorToJson(calibration.T, "T");
  return out;
}

Calibration ReadCalibration(const std::filesystem::path& path) {
  return CalibrationFromJson(ReadJsonFile(path), path.string() + ":");
}

ReferencePlaneGeometry ReferencePlaneFromJson(const nlohmann::json& root,
                                              const std::string& context) {
  const std::string top = context;
  const std::string name = context.ends_with(':') ? context.substr(0, context.size() - 1) : context;
  ExpectObject(root, name);
  CheckFormatAndUnits(root, top);
  const std::string model = AsString(Require(root, "model", top), KeyName(top, "model"));
  if (model != "reference-plane") {
    FRINGE_THROW(FormatError) << KeyName(top, "model") << ": expected \"reference-plane\" (got \""
                              << model << "\")";
  }
  ReferencePlaneGeometry g;
  g.camera = ReadDevice(root, "camera", top);
  const std::string rp = KeyName(top, "reference_plane");
  const json& plane = Require(root, "reference_plane", top);
  ExpectObject(plane, rp);
  g.R = ReadRotation(Require(plane, "R", rp), KeyName(rp, "R"));
  g.camera_center = AsVector3(Require(plane, "camera_center", rp), KeyName(rp, "camera_center"));
  const std::string illumination =
      AsString(Require(plane, "illumination", rp), KeyName(rp, "illumination"));
  try {
    g.illumination = ParseIllumination(illumination);
  } catch (const InvalidArgumentError& e) {
    FRINGE_THROW(FormatError) << KeyName(rp, "illumination") << ": " << e.what();
  }
  if (g.illumination == Illumination::kPerspective) {
    g.projector_center =
        AsVector3(Require(plane, "projector_center", rp), KeyName(rp, "projector_center"));
  } else {
    g.light_direction =
        AsVector3(Require(plane, "light_direction", rp), KeyName(rp, "light_direction"));
  }
  g.fringe_frequency_per_mm = AsFiniteNumber(Require(plane, "fringe_frequency_per_mm", rp),
                                             KeyName(rp, "fringe_frequency_per_mm"));
  std::string why;
  if (!g.IsValid(&why)) FRINGE_THROW(FormatError) << rp << ": " << why;
  return g;
}

nlohmann::ordered_json ReferencePlaneToJson(const ReferencePlaneGeometry& g) {
  std::string why;
  if (!g.IsValid(&why)) {
    FRINGE_THROW(InvalidArgumentError)
        << "refusing to write an invalid reference-plane model: " << why;
  }
  ordered_json out;
  out["format"] = kFormat;
  out["units"] = "mm";
  out["model"] = "reference-plane";
  out["camera"] = DeviceToJson(g.camera, "camera");
  ordered_json plane;
  plane["R"] = MatrixToJson(g.R, "reference_plane.R");
  plane["camera_center"] = VectorToJson(g.camera_center, "reference_plane.camera_center");
  plane["illumination"] = ToString(g.illumination);
  if (g.illumination == Illumination::kPerspective) {
    plane["projector_center"] =
        VectorToJson(g.projector_center, "reference_plane.projector_center");
  } else {
    plane["light_direction"] = VectorToJson(g.light_direction, "reference_plane.light_direction");
  }
  plane["fringe_frequency_per_mm"] = g.fringe_frequency_per_mm;
  out["reference_plane"] = std::move(plane);
  return out;
}

ReferencePlaneGeometry ReadReferencePlaneCalibration(const std::filesystem::path& path) {
  return ReferencePlaneFromJson(ReadJsonFile(path), path.string() + ":");
}

void WriteReferencePlaneCalibration(const ReferencePlaneGeometry& geometry,
                                    const std::filesystem::path& path) {
  ordered_json out;
  try {
    out = ReferencePlaneToJson(geometry);
  } catch (const InvalidArgumentError& e) {
    throw InvalidArgumentError(path.string() + ": " + e.what());
  }
  WriteJsonFile(out, path);
}

void WriteCalibration(const Calibration& calibration, const std::filesystem::path& path) {
  ordered_json out;
  try {
    out = CalibrationToJson(calibration);
  } catch (const InvalidArgumentError& e) {
    throw InvalidArgumentError(path.string() + ": " + e.what());
  }
  WriteJsonFile(out, path);
}

std::string ReadCalibrationModel(const std::filesystem::path& path) {
  const json root = ReadJsonFile(path);
  const std::string top = path.string() + ":";
  ExpectObject(root, path.string());
  CheckFormatAndUnits(root, top);
  const json* model = Find(root, "model");
  return model == nullptr ? std::string("pinhole") : AsString(*model, KeyName(top, "model"));
}

namespace {

constexpr NamedValue<PhaseHeightMethod> kPhaseHeightMethodNames[] = {
    {PhaseHeightMethod::kGeometry, "geometry"},
    {PhaseHeightMethod::kPerPixel, "per-pixel"},
    {PhaseHeightMethod::kInclinedPlane, "inclined-plane"}};

}  // namespace

const char* ToString(PhaseHeightMethod method) { return NameOf(kPhaseHeightMethodNames, method); }

PhaseHeightMethod ParsePhaseHeightMethod(const std::string& name) {
  return ParseName(kPhaseHeightMethodNames, name, "phase-height method");
}

bool ReferencePlaneSystem::IsValid(std::string* why) const {
  std::string sub;
  if (!geometry.IsValid(&sub)) return Fail(why, "reference_plane: " + sub);
  const cv::Size size(geometry.camera.width, geometry.camera.height);
  if (!(fringe_periods >= 0 && std::isfinite(fringe_periods)))
    return Fail(why, "phase_height.fringe.periods: must be finite and >= 0");
  if (!reference_phase.empty() && reference_phase.size() != size)
    return Fail(why, "reference_phase: size differs from the camera's");
  if (method == PhaseHeightMethod::kPerPixel) {
    if (maps.degree != 1 && maps.degree != 2)
      return Fail(why, "phase_height.degree: must be 1 or 2");
    for (const cv::Mat_<float>* m : {&maps.a, &maps.b, &maps.c}) {
      if (m->size() != size)
        return Fail(why, "phase_height.maps: a, b, c must have the camera's size");
    }
  }
  if (method == PhaseHeightMethod::kInclinedPlane && !inclined.p.allFinite())
    return Fail(why, "phase_height.p: must be finite");
  if (method == PhaseHeightMethod::kInclinedPlane && !(inclined.p.head<3>().norm() > 0))
    return Fail(why, "phase_height.p: p0, p1, p2 all zero");
  return true;
}

ReferencePlaneSystem ReadReferencePlaneSystem(const std::filesystem::path& path) {
  const json root = ReadJsonFile(path);
  const std::string top = path.string() + ":";
  ReferencePlaneSystem sys;
  sys.geometry = ReferencePlaneFromJson(root, top);
  const cv::Size size(sys.geometry.camera.width, sys.geometry.camera.height);
  const std::filesystem::path folder = path.parent_path();
  auto read_map = [&](const json& value, const std::string& name) {
    const std::filesystem::path file = AsString(value, name);
    const std::filesystem::path full = file.is_absolute() ? file : folder / file;
    cv::Mat m = ReadFloatTiff(full, 1, name + " (a float32 TIFF map)");
    if (m.size() != size) {
      FRINGE_THROW(FormatError) << name << ": " << full.string() << " is " << m.cols << "x"
                                << m.rows << " (expected the camera's " << size.width << "x"
                                << size.height << ")";
    }
    return cv::Mat_<float>(m);
  };
  if (const json* ref = Find(root, "reference_phase")) {
    sys.reference_phase = read_map(*ref, KeyName(top, "reference_phase"));
  }
  const json* ph = Find(root, "phase_height");
  if (ph == nullptr) return sys;
  const std::string phn = KeyName(top, "phase_height");
  ExpectObject(*ph, phn);
  const std::string method_name = KeyName(phn, "method");
  try {
    sys.method = ParsePhaseHeightMethod(AsString(Require(*ph, "method", phn), method_name));
  } catch (const InvalidArgumentError& e) {
    FRINGE_THROW(FormatError) << method_name << ": " << e.what();
  }
  if (const json* fringe = Find(*ph, "fringe")) {
    const std::string fn = KeyName(phn, "fringe");
    ExpectObject(*fringe, fn);
    const std::string axis = AsString(Require(*fringe, "axis", fn), KeyName(fn, "axis"));
    if (axis != "x" && axis != "y") {
      FRINGE_THROW(FormatError) << KeyName(fn, "axis") << ": expected \"x\" or \"y\" (got \""
                                << axis << "\")";
    }
    sys.fringe_axis = axis == "x" ? Axis::kX : Axis::kY;
    sys.fringe_periods = AsFiniteNumber(Require(*fringe, "periods", fn), KeyName(fn, "periods"));
    if (!(sys.fringe_periods > 0)) {
      FRINGE_THROW(FormatError) << KeyName(fn, "periods") << ": must be > 0";
    }
  }
  if (const json* fit = Find(*ph, "fit")) sys.fit = *fit;
  if (const json* ms = Find(*ph, "min_sensitivity_rad_per_mm")) {
    sys.min_sensitivity_rad_per_mm =
        AsFiniteNumber(*ms, KeyName(phn, "min_sensitivity_rad_per_mm"));
    if (sys.min_sensitivity_rad_per_mm < 0) {
      FRINGE_THROW(FormatError) << KeyName(phn, "min_sensitivity_rad_per_mm") << ": must be >= 0";
    }
  }
  switch (sys.method) {
    case PhaseHeightMethod::kGeometry: {
      if (const json* hm = Find(*ph, "height_model")) {
        const std::string v = AsString(*hm, KeyName(phn, "height_model"));
        if (v != "exact" && v != "classical") {
          FRINGE_THROW(FormatError)
              << KeyName(phn, "height_model") << ": expected \"exact\" or \"classical\" (got \""
              << v << "\")";
        }
        sys.height_model = v == "exact" ? HeightModel::kExact : HeightModel::kClassical;
      }
      break;
    }
    case PhaseHeightMethod::kPerPixel: {
      sys.maps.degree =
          static_cast<int>(AsInteger(Require(*ph, "degree", phn), KeyName(phn, "degree")));
      if (sys.maps.degree != 1 && sys.maps.degree != 2) {
        FRINGE_THROW(FormatError) << KeyName(phn, "degree") << ": expected 1 or 2 (got "
                                  << sys.maps.degree << ")";
      }
      const std::string mn = KeyName(phn, "maps");
      const json& maps = Require(*ph, "maps", phn);
      ExpectObject(maps, mn);
      sys.maps.b = read_map(Require(maps, "b", mn), KeyName(mn, "b"));
      if (sys.maps.degree == 2) {
        sys.maps.a = read_map(Require(maps, "a", mn), KeyName(mn, "a"));
        sys.maps.c = read_map(Require(maps, "c", mn), KeyName(mn, "c"));
      } else {
        sys.maps.a = cv::Mat_<float>(size, 0.f);
        sys.maps.c = cv::Mat_<float>(size, 0.f);
      }
      break;
    }
    case PhaseHeightMethod::kInclinedPlane: {
      const std::string pn = KeyName(phn, "p");
      const json& p = Require(*ph, "p", phn);
      ExpectArray(p, pn, 4);
      for (int k = 0; k < 4; ++k) sys.inclined.p(k) = AsFiniteNumber(p[k], IndexName(pn, k));
      sys.inclined.quadratic = sys.inclined.p(3) != 0.0;
      break;
    }
  }
  std::string why;
  if (!sys.IsValid(&why)) FRINGE_THROW(FormatError) << top << " " << why;
  return sys;
}

void WriteReferencePlaneSystem(const ReferencePlaneSystem& sys, const std::filesystem::path& path) {
  std::string why;
  if (!sys.IsValid(&why)) {
    FRINGE_THROW(InvalidArgumentError)
        << path.string() << ": refusing to write an invalid reference-plane calibration: " << why;
  }
  ordered_json out = ReferencePlaneToJson(sys.geometry);
  const std::string stem = path.stem().string();
  const std::filesystem::path folder = path.parent_path();
  auto write_map = [&](const cv::Mat_<float>& m, const std::string& suffix) {
    const std::string name = stem + suffix;
    WriteFloatTiff(m, folder / name);
    return name;
  };
  ordered_json ph;
  ph["method"] = ToString(sys.method);
  if (sys.fringe_periods > 0) {
    ph["fringe"] = {{"axis", ToString(sys.fringe_axis)}, {"periods", sys.fringe_periods}};
  }
  switch (sys.method) {
    case PhaseHeightMethod::kGeometry:
      ph["height_model"] = sys.height_model == HeightModel::kExact ? "exact" : "classical";
      break;
    case PhaseHeightMethod::kPerPixel: {
      ph["degree"] = sys.maps.degree;
      ordered_json maps;
      if (sys.maps.degree == 2) maps["a"] = write_map(sys.maps.a, "_phase_height_a.tiff");
      maps["b"] = write_map(sys.maps.b, "_phase_height_b.tiff");
      if (sys.maps.degree == 2) maps["c"] = write_map(sys.maps.c, "_phase_height_c.tiff");
      ph["maps"] = std::move(maps);
      break;
    }
    case PhaseHeightMethod::kInclinedPlane:
      ph["p"] = {sys.inclined.p(0), sys.inclined.p(1), sys.inclined.p(2), sys.inclined.p(3)};
      break;
  }
  if (sys.min_sensitivity_rad_per_mm > 0)
    ph["min_sensitivity_rad_per_mm"] = sys.min_sensitivity_rad_per_mm;
  if (!sys.fit.empty()) ph["fit"] = sys.fit;
  out["phase_height"] = std::move(ph);
  if (!sys.reference_phase.empty()) {
    out["reference_phase"] = write_map(sys.reference_phase, "_reference_phase.tiff");
  }
  WriteJsonFile(out, path);
}

}  // namespace fringe
