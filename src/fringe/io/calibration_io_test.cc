#include "fringe/io/calibration_io.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/io/json_util.h"

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <limits>
#include <vector>

namespace fringe {
namespace {

using nlohmann::json;

// A plausible camera + projector pair (values like the slmaster-mono calibration).
Calibration MakeCalibration() {
  Calibration c;
  c.camera.width = 1280;
  c.camera.height = 1024;
  c.camera.K << 1754.1123627841946, 0.25, 645.384741542759,  //
      0, 1752.9027557721547, 529.4902280989559,              //
      0, 0, 1;
  c.camera.dist = {-0.07116843005138582,
                   -0.18504732992084422,
                   0.00023178169769376712,
                   0.0005540765476375295,
                   1.8431788041215542};
  c.projector.width = 1920;
  c.projector.height = 1080;
  c.projector.K << 2496.6331464214777, 0, 990.3216733040263,  //
      0, 2495.8149904072193, 547.0095947242822,               //
      0, 0, 1;
  c.projector.dist = {-0.04, -0.66, -0.0007, 0.001, 3.45, 0.01, -0.02, 0.03};
  c.R = Eigen::AngleAxisd(0.0898, Eigen::Vector3d(0.05, 1.0, 0.1).normalized()).toRotationMatrix();
  c.T = Eigen::Vector3d(-108.18012009065924, -5.156730311323322, -15.731733622707548);
  return c;
}

std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

// A valid calibration.json as JSON, for tests to break one key at a time.
json ValidJson(const std::filesystem::path& dir) {
  const auto path = dir / "valid.json";
  WriteCalibration(MakeCalibration(), path);
  return json::parse(ReadText(path));
}

void ExpectSameDevice(const PinholeModel& a, const PinholeModel& b) {
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  EXPECT_EQ(a.K, b.K);  // exact: JSON numbers are written with round-trip precision
  EXPECT_EQ(a.dist, b.dist);
}

TEST(CalibrationIoTest, RoundTripsExactly) {
  const auto dir = testing::TempDir();
  const Calibration c = MakeCalibration();
  WriteCalibration(c, dir / "calibration.json");
  const Calibration back = ReadCalibration(dir / "calibration.json");
  ExpectSameDevice(back.camera, c.camera);
  ExpectSameDevice(back.projector, c.projector);
  EXPECT_EQ(back.R, c.R);
  EXPECT_EQ(back.T, c.T);
  const std::string text = ReadText(dir / "calibration.json");
  EXPECT_NE(text.find("\"format\": \"fringe-calibration/1\""), std::string::npos);
  EXPECT_NE(text.find("\"units\": \"mm\""), std::string::npos);
}

TEST(CalibrationIoTest, EveryLegalDistortionCountRoundTrips) {
  const auto dir = testing::TempDir();
  for (int count : {0, 4, 5, 8, 12, 14}) {
    Calibration c = MakeCalibration();
    c.projector.dist.assign(count, 0.0);
    for (int i = 0; i < count; ++i) c.projector.dist[i] = 0.001 * (i + 1);
    WriteCalibration(c, dir / "calibration.json");
    EXPECT_EQ(ReadCalibration(dir / "calibration.json").projector.dist, c.projector.dist)
        << count << " terms";
  }
}

TEST(CalibrationIoRealCaptureTest, ReadsTheRealCalibration) {
  FRINGE_REQUIRE_SHARED_CAPTURE(capture, "slmaster-mono");
  const Calibration c = ReadCalibration(capture / "calibration.json");
  EXPECT_EQ(c.camera.width, 1280);
  EXPECT_EQ(c.camera.height, 1024);
  EXPECT_EQ(c.projector.width, 1920);
  EXPECT_EQ(c.projector.height, 1024);
  EXPECT_EQ(c.camera.K(0, 0), 1754.1123627841946);
  EXPECT_EQ(c.camera.dist.size(), 5u);
  EXPECT_EQ(c.T(0), -108.18012009065924);
  EXPECT_NEAR(c.R.determinant(), 1.0, 1e-12);  // a rotation printed with 16 digits
}

TEST(CalibrationIoTest, IgnoresUnknownKeysAndAcceptsLaterMinorVersions) {
  const auto dir = testing::TempDir();
  json j = ValidJson(dir);
  j["format"] = "fringe-calibration/1.3";
  j["comment"] = "added by a later version";
  j["camera"]["serial"] = "A123";
  j["model"] = "pinhole";
  WriteText(dir / "calibration.json", j.dump());
  EXPECT_EQ(ReadCalibration(dir / "calibration.json").camera.width, 1280);
}

TEST(CalibrationIoTest, EmbeddedObjectsAreNamedByTheirContext) {
  const auto dir = testing::TempDir();
  json j = ValidJson(dir);
  const Calibration c = CalibrationFromJson(j, "scene.json: calibration");
  EXPECT_EQ(c.T, MakeCalibration().T);
  EXPECT_EQ(CalibrationToJson(c).dump(), CalibrationToJson(MakeCalibration()).dump());
  j["camera"]["K"][0][0] = -5;
  EXPECT_THROW_MSG(CalibrationFromJson(j, "scene.json: calibration"),
                   FormatError,
                   "scene.json: calibration.camera.K[0][0]: focal length must be finite and > 0 "
                   "(got -5)");
}

TEST(CalibrationIoTest, MissingFileIsAnIoError) {
  const auto dir = testing::TempDir();
  EXPECT_THROW_MSG(
      ReadCalibration(dir / "calibration.json"), IoError, "calibration.json: does not exist");
}

TEST(CalibrationIoTest, SyntaxErrorNamesFileAndPosition) {
  const auto dir = testing::TempDir();
  WriteText(dir / "calibration.json",
            "{\n \"format\": \"fringe-calibration/1\",\n \"units\" \"mm\"\n}");
  EXPECT_THROW_MSG(ReadCalibration(dir / "calibration.json"),
                   FormatError,
                   "calibration.json: invalid JSON (byte ");
  EXPECT_THROW_MSG(ReadCalibration(dir / "calibration.json"), FormatError, "line 3, column");
}

// Writes `j` as calibration.json in `dir` and expects ReadCalibration to throw FormatError
// containing `message`.
void ExpectBad(const std::filesystem::path& dir,
               const std::string& text,
               const std::string& message) {
  WriteText(dir / "calibration.json", text);
  EXPECT_THROW_MSG(ReadCalibration(dir / "calibration.json"), FormatError, message);
}

TEST(CalibrationIoTest, WrongFormatOrUnitsOrModel) {
  const auto dir = testing::TempDir();
  json j = ValidJson(dir);
  j["format"] = "fringe-calibration/2";
  ExpectBad(dir,
            j.dump(),
            "calibration.json: format: expected \"fringe-calibration/1\" (got "
            "\"fringe-calibration/2\")");
  j = ValidJson(dir);
  j["units"] = "m";
  ExpectBad(dir, j.dump(), "calibration.json: units: unsupported units \"m\" (expected \"mm\"");
  j = ValidJson(dir);
  j["model"] = "telecentric";
  ExpectBad(dir, j.dump(), "calibration.json: model: unsupported model \"telecentric\"");
  ExpectBad(dir, "[1, 2, 3]", "calibration.json: expected an object (got array of 3)");
}

TEST(CalibrationIoTest, MissingKeysAndWrongTypesAreNamed) {
  const auto dir = testing::TempDir();
  json j = ValidJson(dir);
  j["camera"].erase("K");
  ExpectBad(dir, j.dump(), "calibration.json: camera.K: missing required key");
  j = ValidJson(dir);
  j.erase("units");
  ExpectBad(dir, j.dump(), "calibration.json: units: missing required key");
  j = ValidJson(dir);
  j["camera"]["width"] = "1280";
  ExpectBad(
      dir, j.dump(), "calibration.json: camera.width: expected an integer (got string \"1280\")");
  j = ValidJson(dir);
  j["camera"]["height"] = 0;
  ExpectBad(dir, j.dump(), "calibration.json: camera.height: must be a positive number of pixels");
  j = ValidJson(dir);
  j["T"] = json::array({1, 2});
  ExpectBad(dir, j.dump(), "calibration.json: T: expected an array of 3 (got 2 entries)");
  j = ValidJson(dir);
  j["projector"]["K"][0] = json::array({2496.0, 0.0});
  ExpectBad(dir, j.dump(), "calibration.json: projector.K[0]: expected an array of 3");
}

TEST(CalibrationIoTest, BadFocalLengthsAreNamed) {
  const auto dir = testing::TempDir();
  json j = ValidJson(dir);
  j["camera"]["K"][0][0] = -5;
  ExpectBad(dir,
            j.dump(),
            "calibration.json: camera.K[0][0]: focal length must be finite and > 0 (got -5)");
  j = ValidJson(dir);
  j["projector"]["K"][1][1] = 0;
  ExpectBad(dir,
            j.dump(),
            "calibration.json: projector.K[1][1]: focal length must be finite and > 0 (got 0)");
  j = ValidJson(dir);
  j["camera"]["K"][0][0] = nullptr;  // what nlohmann::json writes for NaN
  ExpectBad(dir,
            j.dump(),
            "calibration.json: camera.K[0][0]: focal length must be finite and > 0 (got null)");

  // NaN and Infinity are not JSON, but Python's json module writes them: still named.
  j = ValidJson(dir);
  j["camera"]["K"][0][0] = 123456.5;
  std::string text = j.dump();
  const auto at = text.find("123456.5");
  ExpectBad(dir,
            std::string(text).replace(at, 8, "NaN"),
            "calibration.json: camera.K[0][0]: focal length must be finite and > 0 (got NaN)");
  ExpectBad(dir,
            std::string(text).replace(at, 8, "Infinity"),
            "calibration.json: camera.K[0][0]: focal length must be finite and > 0 (got inf)");
  ExpectBad(dir,
            std::string(text).replace(at, 8, "-Infinity"),
            "calibration.json: camera.K[0][0]: focal length must be finite and > 0 (got -inf)");
  ExpectBad(dir,
            std::string(text).replace(at, 8, "1e999"),
            "calibration.json: camera.K[0][0]: focal length must be finite and > 0 (got inf)");
}

TEST(CalibrationIoTest, NonFiniteEntriesElsewhereAreNamed) {
  const auto dir = testing::TempDir();
  json j = ValidJson(dir);
  j["camera"]["dist"][1] = 123456.5;
  std::string text = j.dump();
  ExpectBad(dir,
            text.replace(text.find("123456.5"), 8, "NaN"),
            "calibration.json: camera.dist[1]: must be finite (got NaN)");
  j = ValidJson(dir);
  j["T"][2] = 123456.5;
  text = j.dump();
  ExpectBad(dir,
            text.replace(text.find("123456.5"), 8, "-Infinity"),
            "calibration.json: T[2]: must be finite (got -inf)");
  // A NaN-looking word inside a string is left alone.
  j = ValidJson(dir);
  j["note"] = "NaN Infinity 1e999";
  WriteText(dir / "calibration.json", j.dump());
  EXPECT_EQ(ReadCalibration(dir / "calibration.json").camera.width, 1280);
}

// ---- The shared getters of io/json_util.h (every reader's wording) ------------------------

TEST(JsonUtilTest, AsIntAcceptsIntegersWithinTheIntRange) {
  using io_internal::AsInt;
  EXPECT_EQ(AsInt(json(160), "f.json: width"), 160);
  EXPECT_EQ(AsInt(json(160.0), "f.json: width"), 160);
  EXPECT_EQ(AsInt(json(-1000000000), "f.json: width"), -1000000000);
  EXPECT_EQ(AsInt(json(1000000000), "f.json: width"), 1000000000);
  EXPECT_THROW_MSG(AsInt(json(1000000001), "f.json: width"),
                   FormatError,
                   "f.json: width: must be within [-1000000000, 1000000000] (got number "
                   "1000000001)");
  EXPECT_THROW_MSG(AsInt(json(-3000000000L), "f.json: width"),
                   FormatError,
                   "f.json: width: must be within [-1000000000, 1000000000] (got number "
                   "-3000000000)");
  // Above LONG_MAX: as a long it would wrap to -1.
  EXPECT_THROW_MSG(AsInt(json(std::numeric_limits<uint64_t>::max()), "f.json: width"),
                   FormatError,
                   "f.json: width: must be within [-1000000000, 1000000000] (got number "
                   "18446744073709551615)");
  EXPECT_THROW_MSG(AsInt(json(1.5), "f.json: width"),
                   FormatError,
                   "f.json: width: expected an integer (got number 1.5)");
  EXPECT_THROW_MSG(AsInt(json("160"), "f.json: width"),
                   FormatError,
                   "f.json: width: expected an integer (got string \"160\")");
}

TEST(JsonUtilTest, AsUInt64KeepsAll64BitsAndRefusesNegativesAndFloats) {
  using io_internal::AsUInt64;
  EXPECT_EQ(AsUInt64(json(0), "f.json: seed"), 0u);
  EXPECT_EQ(AsUInt64(json(0xfedcba9876543210ULL), "f.json: seed"), 0xfedcba9876543210ULL);
  EXPECT_EQ(AsUInt64(json::parse("18446744073709551615"), "f.json: seed"),
            std::numeric_limits<uint64_t>::max());
  EXPECT_THROW_MSG(AsUInt64(json(-1), "f.json: seed"),
                   FormatError,
                   "f.json: seed: expected an integer >= 0 (got number -1)");
  EXPECT_THROW_MSG(AsUInt64(json(5.0), "f.json: seed"),
                   FormatError,
                   "f.json: seed: expected an integer >= 0 (got number 5.0)");
  EXPECT_THROW_MSG(AsUInt64(json("5"), "f.json: seed"),
                   FormatError,
                   "f.json: seed: expected an integer >= 0 (got string \"5\")");
}

TEST(JsonUtilTest, AsNumbersReadsFiniteNumbersOfAnyCount) {
  using io_internal::AsNumbers;
  EXPECT_EQ(AsNumbers(json::array(), "f.json: d"), std::vector<double>{});
  EXPECT_EQ(AsNumbers(json::parse("[1, 2.5, -3]"), "f.json: d"),
            (std::vector<double>{1.0, 2.5, -3.0}));
  EXPECT_THROW_MSG(AsNumbers(json::object(), "f.json: d"),
                   FormatError,
                   "f.json: d: expected an array (got object)");
  EXPECT_THROW_MSG(AsNumbers(json::parse("[1, null]"), "f.json: d"),
                   FormatError,
                   "f.json: d[1]: expected a number (got null)");
}

TEST(JsonUtilTest, FiniteNumberOrFallsBackOnlyWhenTheKeyIsAbsent) {
  using io_internal::FiniteNumberOr;
  const json object = json::parse(R"({"gain": 2.5, "zero": 0, "bad": null})");
  EXPECT_EQ(FiniteNumberOr(object, "gain", "f.json:", 1.0), 2.5);
  EXPECT_EQ(FiniteNumberOr(object, "zero", "f.json:", 1.0), 0.0);
  EXPECT_EQ(FiniteNumberOr(object, "absent", "f.json:", 1.0), 1.0);
  EXPECT_THROW_MSG(FiniteNumberOr(object, "bad", "f.json:", 1.0),
                   FormatError,
                   "f.json: bad: expected a number (got null)");
}

TEST(JsonUtilTest, RejectNonFiniteLiteralsNamesTheFirstOneAnywhere) {
  using io_internal::ReadJsonFile;
  using io_internal::RejectNonFiniteLiterals;
  const auto path = testing::TempDir() / "f.json";
  WriteText(path, R"({"z": 1e999, "a": {"b": [1, NaN]}, "note": "NaN Infinity"})");
  EXPECT_THROW_MSG(RejectNonFiniteLiterals(ReadJsonFile(path), path.string() + ":"),
                   FormatError,
                   "f.json: a.b[1]: must be finite (got NaN)");
  WriteText(path, R"({"a": [{"b": 2}, {"c": -Infinity}]})");
  EXPECT_THROW_MSG(RejectNonFiniteLiterals(ReadJsonFile(path), path.string() + ":"),
                   FormatError,
                   "f.json: a[1].c: must be finite (got -inf)");
  // Words inside strings are text, not numbers.
  WriteText(path, R"({"a": [1, 2.5], "note": "NaN Infinity 1e999"})");
  EXPECT_NO_THROW(RejectNonFiniteLiterals(ReadJsonFile(path), path.string() + ":"));
}

TEST(CalibrationIoTest, IntrinsicsMustBeUpperTriangularWithUnitCorner) {
  const auto dir = testing::TempDir();
  json j = ValidJson(dir);
  j["camera"]["K"][2] = json::array({0, 0, 2});
  ExpectBad(dir, j.dump(), "calibration.json: camera.K[2]: must be [0, 0, 1] (got [0, 0, 2])");
  j = ValidJson(dir);
  j["camera"]["K"][1][0] = 0.5;
  ExpectBad(dir, j.dump(), "calibration.json: camera.K[1][0]: must be 0 (got 0.5)");
}

TEST(CalibrationIoTest, WrongDistortionCountIsNamed) {
  const auto dir = testing::TempDir();
  json j = ValidJson(dir);
  j["projector"]["dist"] = json::array({0.1, 0.2, 0.3, 0.4, 0.5, 0.6});
  ExpectBad(
      dir, j.dump(), "calibration.json: projector.dist: 6 terms (expected 0, 4, 5, 8, 12 or 14)");
  j["projector"]["dist"] = json::array({0.1});
  ExpectBad(
      dir, j.dump(), "calibration.json: projector.dist: 1 terms (expected 0, 4, 5, 8, 12 or 14)");
}

TEST(CalibrationIoTest, ModelRulesAreNamedWithTheDevice) {
  const auto dir = testing::TempDir();
  json j = ValidJson(dir);
  std::vector<double> dist(14, 0.0);
  dist[12] = 2.0;  // a tilt angle beyond pi/2
  j["projector"]["dist"] = dist;
  ExpectBad(dir, j.dump(), "calibration.json: projector: dist[12..13]");
}

TEST(CalibrationIoTest, RotationMustBeProper) {
  const auto dir = testing::TempDir();
  json j = ValidJson(dir);
  j["R"] = json::parse("[[1, 0, 0], [0, 1, 0], [0, 0, 0]]");  // singular
  ExpectBad(dir, j.dump(), "calibration.json: R: not a rotation (|R^T R - I| = 1,");
  j["R"] = json::parse("[[1.2, 0, 0], [0, 1, 0], [0, 0, 1]]");  // scaled: |R^T R - I| = 0.44
  ExpectBad(dir, j.dump(), "calibration.json: R: not a rotation (|R^T R - I| = 0.44");
  j["R"] = json::parse("[[1, 0, 0], [0, 1, 0], [0, 0, -1]]");  // a reflection
  ExpectBad(dir, j.dump(), "calibration.json: R: not a rotation (det R = -1: a reflection");
}

TEST(CalibrationIoTest, ZeroBaselineIsRejected) {
  const auto dir = testing::TempDir();
  json j = ValidJson(dir);
  j["T"] = json::array({0, 0, 0});
  ExpectBad(dir, j.dump(), "calibration.json: T: zero baseline");
}

TEST(CalibrationIoTest, ProjectorResponseRoundTripsAndIsOptional) {
  const auto dir = testing::TempDir();
  EXPECT_FALSE(
      ReadCalibration((WriteCalibration(MakeCalibration(), dir / "a.json"), dir / "a.json"))
          .projector_response.has_value());
  Calibration c = MakeCalibration();
  c.projector_response = ProjectorResponse{};
  c.projector_response->gamma = 2.2;
  WriteCalibration(c, dir / "gamma.json");
  EXPECT_NE(ReadText(dir / "gamma.json").find("\"response\": {\n   \"gamma\": 2.2"),
            std::string::npos);
  Calibration back = ReadCalibration(dir / "gamma.json");
  ASSERT_TRUE(back.projector_response.has_value());
  EXPECT_EQ(back.projector_response->gamma, 2.2);
  EXPECT_TRUE(back.projector_response->lut.empty());
  c.projector_response->lut = {0.0, 0.1234567890123, 0.5, 1.0};
  WriteCalibration(c, dir / "lut.json");
  back = ReadCalibration(dir / "lut.json");
  ASSERT_TRUE(back.projector_response.has_value());
  EXPECT_EQ(back.projector_response->lut, c.projector_response->lut);  // round-trip precision
  c.projector_response->lut.clear();
  c.projector_response->gamma = -1.0;
  EXPECT_THROW_MSG(WriteCalibration(c, dir / "bad.json"),
                   InvalidArgumentError,
                   "projector.response: expected gamma > 0");
}

TEST(CalibrationIoTest, BadProjectorResponsesAreNamed) {
  const auto dir = testing::TempDir();
  json j = ValidJson(dir);
  j["projector"]["response"] = {{"gamma", -2}};
  ExpectBad(dir, j.dump(), "calibration.json: projector.response.gamma: must be > 0 (got -2)");
  j["projector"]["response"] = json::object();
  ExpectBad(dir, j.dump(), "projector.response: expected exactly one of \"gamma\" and \"lut\"");
  j["projector"]["response"] = {{"lut", {0.0}}};
  ExpectBad(dir, j.dump(), "projector.response.lut: 1 entries (expected at least 2)");
  j["projector"]["response"] = {{"lut", {0.0, 0.6, 0.5, 1.0}}};
  ExpectBad(
      dir, j.dump(), "projector.response.lut[2]: 0.5 (expected non-decreasing values in [0, 1])");
  j["projector"]["response"] = 2.2;
  ExpectBad(dir, j.dump(), "projector.response");
}

TEST(CalibrationIoTest, WritingAnInvalidCalibrationThrows) {
  const auto dir = testing::TempDir();
  Calibration c = MakeCalibration();
  c.camera.K(0, 0) = -5;
  EXPECT_THROW_MSG(WriteCalibration(c, dir / "calibration.json"),
                   InvalidArgumentError,
                   "refusing to write an invalid calibration");
  EXPECT_FALSE(std::filesystem::exists(dir / "calibration.json"));
  EXPECT_THROW_MSG(WriteCalibration(MakeCalibration(), dir / "no_such_folder" / "c.json"),
                   IoError,
                   "cannot open for writing");
}

TEST(CalibrationIoTest, ReferencePlaneSystemsRoundTripWithTheirMaps) {
  const auto dir = testing::TempDir();
  ReferencePlaneSystem sys;
  sys.geometry.camera.width = 8;
  sys.geometry.camera.height = 6;
  sys.geometry.camera.K << 10, 0, 3.5, 0, 10, 2.5, 0, 0, 1;
  sys.method = PhaseHeightMethod::kPerPixel;
  sys.maps.degree = 2;
  cv::Mat_<float> ramp(6, 8);
  for (int y = 0; y < 6; ++y)
    for (int x = 0; x < 8; ++x) ramp(y, x) = 0.25f * x - 0.5f * y + 1e-3f;
  sys.maps.a = ramp * 0.01;
  sys.maps.b = ramp + 2.f;
  sys.maps.c = ramp * -0.1;
  sys.maps.b(1, 2) = NAN;  // not calibrated there
  sys.reference_phase = ramp * 7.f;
  sys.fringe_periods = 64;
  sys.min_sensitivity_rad_per_mm = 0.125;
  sys.fit["planes"] = nlohmann::ordered_json::array();
  WriteReferencePlaneSystem(sys, dir / "cal.json");
  EXPECT_TRUE(std::filesystem::exists(dir / "cal_phase_height_a.tiff"));
  EXPECT_TRUE(std::filesystem::exists(dir / "cal_reference_phase.tiff"));
  EXPECT_EQ(ReadCalibrationModel(dir / "cal.json"), "reference-plane");
  const ReferencePlaneSystem back = ReadReferencePlaneSystem(dir / "cal.json");
  EXPECT_EQ(back.method, PhaseHeightMethod::kPerPixel);
  EXPECT_EQ(back.maps.degree, 2);
  EXPECT_EQ(back.fringe_periods, 64);
  EXPECT_EQ(back.min_sensitivity_rad_per_mm, 0.125);
  for (const auto& [a, b] : {std::pair{&sys.maps.a, &back.maps.a},
                             std::pair{&sys.maps.b, &back.maps.b},
                             std::pair{&sys.maps.c, &back.maps.c},
                             std::pair{&sys.reference_phase, &back.reference_phase}}) {
    ASSERT_EQ(a->size(), b->size());
    for (int y = 0; y < 6; ++y) {
      for (int x = 0; x < 8; ++x) {
        if (std::isnan((*a)(y, x))) {
          EXPECT_TRUE(std::isnan((*b)(y, x)));
        } else {
          EXPECT_EQ((*a)(y, x), (*b)(y, x));  // float32 TIFFs are lossless
        }
      }
    }
  }
  // Inclined-plane coefficients and the geometry method.
  sys.method = PhaseHeightMethod::kInclinedPlane;
  sys.inclined.p << 0.5, 1e-3, -2e-4, 0.0;
  WriteReferencePlaneSystem(sys, dir / "inclined.json");
  EXPECT_EQ(ReadReferencePlaneSystem(dir / "inclined.json").inclined.p, sys.inclined.p);
  // The geometry-only file (no phase_height) reads as the exact model.
  WriteReferencePlaneCalibration(sys.geometry, dir / "geometry.json");
  EXPECT_EQ(ReadReferencePlaneSystem(dir / "geometry.json").method, PhaseHeightMethod::kGeometry);
  EXPECT_EQ(ReadCalibrationModel(dir / "geometry.json"), "reference-plane");
}

TEST(CalibrationIoTest, ReferencePlaneSystemErrorsNameKeyAndFile) {
  const auto dir = testing::TempDir();
  ReferencePlaneSystem sys;
  sys.geometry.camera.width = 4;
  sys.geometry.camera.height = 3;
  sys.geometry.camera.K << 10, 0, 1.5, 0, 10, 1, 0, 0, 1;
  sys.method = PhaseHeightMethod::kPerPixel;
  sys.maps.degree = 1;
  sys.maps.a = cv::Mat_<float>(3, 4, 0.f);
  sys.maps.b = cv::Mat_<float>(3, 4, 1.f);
  sys.maps.c = cv::Mat_<float>(3, 4, 0.f);
  WriteReferencePlaneSystem(sys, dir / "cal.json");
  std::filesystem::remove(dir / "cal_phase_height_b.tiff");
  EXPECT_THROW_MSG(ReadReferencePlaneSystem(dir / "cal.json"), IoError, "cal_phase_height_b.tiff");
  nlohmann::json j = nlohmann::json::parse(std::ifstream(dir / "cal.json"));
  j["phase_height"]["method"] = "magic";
  std::ofstream(dir / "bad.json") << j.dump();
  EXPECT_THROW_MSG(ReadReferencePlaneSystem(dir / "bad.json"), FormatError, "phase_height.method");
  sys.maps.b = cv::Mat_<float>(2, 2, 1.f);  // wrong size
  EXPECT_THROW_MSG(
      WriteReferencePlaneSystem(sys, dir / "never.json"), InvalidArgumentError, "camera's size");
  EXPECT_FALSE(std::filesystem::exists(dir / "never.json"));
}

}  // namespace
}  // namespace fringe
