#include "fringe/io/scan.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/io/calibration_io.h"

#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <fstream>
#include <iterator>
#include <numbers>

namespace fringe {
namespace {

constexpr int kWidth = 64;
constexpr int kHeight = 48;

Calibration MakeCalibration(int width = kWidth, int height = kHeight) {
  Calibration c;
  c.camera.width = width;
  c.camera.height = height;
  c.camera.K << 80, 0, (width - 1) / 2.0, 0, 80, (height - 1) / 2.0, 0, 0, 1;
  c.projector.width = 128;
  c.projector.height = 64;
  c.projector.K << 150, 0, 63.5, 0, 150, 31.5, 0, 0, 1;
  c.R = Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitY()).toRotationMatrix();
  c.T = Eigen::Vector3d(-50, 0, 2);
  return c;
}

PatternSpec Sinusoid(double shift) {
  PatternSpec p;
  p.kind = PatternKind::kSinusoid;
  p.axis = Axis::kX;
  p.periods = 8;
  p.shift = shift;
  return p;
}

PatternSpec Gray(int bit, int bits) {
  PatternSpec p;
  p.kind = PatternKind::kGray;
  p.bit = bit;
  p.bits = bits;
  return p;
}

// An image whose pixels differ from image to image: value = (x + 3y + 17k) mod `modulus`.
cv::Mat TestImage(int k, int depth, int width = kWidth, int height = kHeight) {
  const int modulus = depth == CV_16U ? 65536 : 256;
  const int scale = depth == CV_16U ? 257 : 1;  // 16-bit values above 255
  cv::Mat image(height, width, depth);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const int v = ((x + 3 * y + 17 * k) * scale) % modulus;
      if (depth == CV_16U) {
        image.at<uint16_t>(y, x) = static_cast<uint16_t>(v);
      } else {
        image.at<uchar>(y, x) = static_cast<uchar>(v);
      }
    }
  }
  return image;
}

// Writes a scan folder: calibration.json, `count` images named img_00k.<ext>, scan.json.
ScanManifest WriteScanFolder(const std::filesystem::path& dir,
                             int count = 4,
                             int depth = CV_8U,
                             const std::string& ext = "png") {
  WriteCalibration(MakeCalibration(), dir / "calibration.json");
  ScanManifest manifest;
  manifest.calibration = "calibration.json";
  for (int k = 0; k < count; ++k) {
    const std::string name = "img_00" + std::to_string(k) + "." + ext;
    EXPECT_TRUE(cv::imwrite((dir / name).string(), TestImage(k, depth)));
    ScanImage image;
    image.file = name;
    image.pattern = k + 1 < count ? Sinusoid(2 * std::numbers::pi * k / (count - 1)) : Gray(0, 4);
    manifest.images.push_back(image);
  }
  WriteScanManifest(manifest, dir / "scan.json");
  return manifest;
}

void WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void ExpectSameImage(const cv::Mat& a, const cv::Mat& b) {
  ASSERT_EQ(a.type(), b.type());
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
}

TEST(ScanManifestTest, RoundTripsExactly) {
  const auto dir = testing::TempDir();
  ScanManifest manifest;
  manifest.calibration = "cal/calibration.json";
  const PatternSpec patterns[] = {
      Sinusoid(-std::numbers::pi), Sinusoid(1.0471975511965974), Gray(2, 7), PatternSpec{}};
  for (int k = 0; k < 4; ++k) {
    manifest.images.push_back({"sub/img_" + std::to_string(k) + ".png", patterns[k]});
  }
  manifest.images[2].pattern.inverted = true;
  manifest.images[3].pattern.level = 0.5;
  WriteScanManifest(manifest, dir / "scan.json");
  const ScanManifest back = ReadScanManifest(dir / "scan.json");
  EXPECT_EQ(back.calibration, manifest.calibration);
  ASSERT_EQ(back.images.size(), manifest.images.size());
  for (size_t k = 0; k < manifest.images.size(); ++k) {
    const PatternSpec& a = manifest.images[k].pattern;
    const PatternSpec& b = back.images[k].pattern;
    EXPECT_EQ(back.images[k].file, manifest.images[k].file);
    EXPECT_EQ(b.kind, a.kind);
    if (a.kind == PatternKind::kSinusoid) {
      EXPECT_EQ(b.axis, a.axis);
      EXPECT_EQ(b.periods, a.periods);
      EXPECT_EQ(b.shift, a.shift);
    } else if (a.kind == PatternKind::kGray) {
      EXPECT_EQ(b.bit, a.bit);
      EXPECT_EQ(b.bits, a.bits);
      EXPECT_EQ(b.inverted, a.inverted);
    } else {
      EXPECT_EQ(b.level, a.level);
    }
  }
  const std::string text = ReadText(dir / "scan.json");
  EXPECT_NE(text.find("\"format\": \"fringe-scan/1\""), std::string::npos);
}

TEST(ScanManifestTest, CalibrationIsOptionalInTheManifest) {
  const auto dir = testing::TempDir();
  WriteText(dir / "scan.json", R"({"format": "fringe-scan/1", "images": [
      {"file": "a.png", "pattern": {"kind": "flat"}}]})");
  const ScanManifest m = ReadScanManifest(dir / "scan.json");
  EXPECT_TRUE(m.calibration.empty());
  ASSERT_EQ(m.images.size(), 1u);
  EXPECT_EQ(m.images[0].pattern.level, 1.0);
}

TEST(ScanManifestTest, UnknownKeysAreIgnoredAndMinorVersionsAccepted) {
  const auto dir = testing::TempDir();
  WriteText(dir / "scan.json", R"({"format": "fringe-scan/1.2", "camera_serial": "X",
      "images": [{"file": "a.png", "exposure_us": 800,
                  "pattern": {"kind": "flat", "level": 0.0, "note": "black"}}]})");
  const ScanManifest m = ReadScanManifest(dir / "scan.json");
  EXPECT_EQ(m.images[0].pattern.level, 0.0);
}

TEST(LoadScanTest, Loads8BitPngs) {
  const auto dir = testing::TempDir();
  WriteScanFolder(dir, 4, CV_8U, "png");
  std::vector<std::pair<std::string, double>> reports;
  const Scan scan = LoadScan(dir / "scan.json", {}, [&](std::string_view stage, double f) {
    reports.emplace_back(std::string(stage), f);
  });
  EXPECT_EQ(scan.bit_depth, 8);
  ASSERT_EQ(scan.images.size(), 4u);
  for (int k = 0; k < 4; ++k) ExpectSameImage(scan.images[k], TestImage(k, CV_8U));
  EXPECT_EQ(scan.calibration.camera.width, kWidth);
  EXPECT_EQ(scan.manifest.images[3].pattern.kind, PatternKind::kGray);
  // Progress: a start, an end, fractions in [0, 1].
  ASSERT_GE(reports.size(), 2u);
  EXPECT_EQ(reports.front().first, "load images");
  EXPECT_EQ(reports.front().second, 0.0);
  EXPECT_EQ(reports.back().second, 1.0);
  for (const auto& [stage, f] : reports) {
    EXPECT_GE(f, 0.0);
    EXPECT_LE(f, 1.0);
  }
}

TEST(LoadScanTest, SixteenBitPngAndTiffStaySixteenBit) {
  for (const std::string ext : {"png", "tiff"}) {
    const auto dir = testing::TempDir();
    WriteScanFolder(dir, 3, CV_16U, ext);
    const Scan scan = LoadScan(dir / "scan.json");
    EXPECT_EQ(scan.bit_depth, 16) << ext;
    ASSERT_EQ(scan.images.size(), 3u);
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(scan.images[k].type(), CV_16UC1) << ext;
      ExpectSameImage(scan.images[k], TestImage(k, CV_16U));
    }
    double max_value = 0;
    cv::minMaxLoc(scan.images[0], nullptr, &max_value);
    EXPECT_GT(max_value, 255.0) << ext;  // not squeezed into 8 bits
  }
}

TEST(LoadScanTest, EightBitBmpAndTiffLoad) {
  for (const std::string ext : {"bmp", "tiff"}) {
    const auto dir = testing::TempDir();
    WriteScanFolder(dir, 2, CV_8U, ext);
    const Scan scan = LoadScan(dir / "scan.json");
    EXPECT_EQ(scan.bit_depth, 8) << ext;
    ExpectSameImage(scan.images[1], TestImage(1, CV_8U));
  }
}

TEST(LoadScanTest, ColourImagesBecomeGreyAtTheirDepth) {
  const auto dir = testing::TempDir();
  WriteScanFolder(dir, 2, CV_8U, "png");
  // Image 1 becomes a BGR colour image of constant (10, 20, 30), 8-bit.
  cv::imwrite((dir / "img_001.png").string(),
              cv::Mat(kHeight, kWidth, CV_8UC3, cv::Scalar(10, 20, 30)));
  const Scan scan = LoadScan(dir / "scan.json");
  ASSERT_EQ(scan.images[1].type(), CV_8UC1);
  // OpenCV grey: 0.114 B + 0.587 G + 0.299 R = 22.33 -> 22.
  EXPECT_EQ(scan.images[1].at<uchar>(5, 7), 22);

  // 16-bit colour (with alpha) stays 16-bit.
  const auto dir16 = testing::TempDir() / "sixteen";
  std::filesystem::create_directories(dir16);
  WriteScanFolder(dir16, 2, CV_16U, "png");
  cv::imwrite((dir16 / "img_000.png").string(),
              cv::Mat(kHeight, kWidth, CV_16UC4, cv::Scalar(1000, 2000, 3000, 65535)));
  const Scan scan16 = LoadScan(dir16 / "scan.json");
  ASSERT_EQ(scan16.images[0].type(), CV_16UC1);
  EXPECT_NEAR(scan16.images[0].at<uint16_t>(0, 0),
              0.114 * 1000 + 0.587 * 2000 + 0.299 * 3000,
              1.0);  // rounding of the fixed-point conversion
}

TEST(LoadScanTest, PathsResolveAgainstTheManifestFolder) {
  const auto dir = testing::TempDir();
  std::filesystem::create_directories(dir / "scan" / "images");
  std::filesystem::create_directories(dir / "cal");
  WriteCalibration(MakeCalibration(), dir / "cal" / "calibration.json");
  ScanManifest manifest;
  manifest.calibration = "../cal/calibration.json";
  cv::imwrite((dir / "scan" / "images" / "a.png").string(), TestImage(0, CV_8U));
  cv::imwrite((dir / "abs.png").string(), TestImage(1, CV_8U));
  manifest.images.push_back({"images/a.png", Sinusoid(0)});
  manifest.images.push_back({dir / "abs.png", Sinusoid(1)});  // absolute stays absolute
  WriteScanManifest(manifest, dir / "scan" / "scan.json");
  // From another working directory, with a relative manifest path.
  const auto cwd = std::filesystem::current_path();
  std::filesystem::current_path(dir);
  Scan scan;
  EXPECT_NO_THROW(scan = LoadScan(std::filesystem::path("scan") / "scan.json"));
  std::filesystem::current_path(cwd);
  ASSERT_EQ(scan.images.size(), 2u);
  ExpectSameImage(scan.images[0], TestImage(0, CV_8U));
  ExpectSameImage(scan.images[1], TestImage(1, CV_8U));
}

TEST(LoadScanTest, CalibrationOverrideReplacesTheManifestsFile) {
  const auto dir = testing::TempDir();
  WriteScanFolder(dir, 2);
  std::filesystem::remove(dir / "calibration.json");
  Calibration other = MakeCalibration();
  other.projector.width = 256;
  WriteCalibration(other, dir / "other.json");
  const Scan scan = LoadScan(dir / "scan.json", dir / "other.json");
  EXPECT_EQ(scan.calibration.projector.width, 256);
}

TEST(LoadScanRealCaptureTest, LoadsTheRealSlmasterScan) {
  FRINGE_REQUIRE_SHARED_CAPTURE(capture, "slmaster-mono");
  const Scan scan = LoadScan(capture / "scan.json");
  ASSERT_EQ(scan.images.size(), 18u);
  EXPECT_EQ(scan.bit_depth, 8);
  for (const cv::Mat& image : scan.images) {
    EXPECT_EQ(image.type(), CV_8UC1);
    EXPECT_EQ(image.cols, 1280);
    EXPECT_EQ(image.rows, 1024);
  }
  for (int i = 0; i < 12; ++i) {
    const PatternSpec& p = scan.manifest.images[i].pattern;
    EXPECT_EQ(p.kind, PatternKind::kSinusoid);
    EXPECT_EQ(p.periods, 32);
    // shift = -π + 2πi/12 as the file states it (printed with 16-17 digits).
    EXPECT_NEAR(p.shift, -std::numbers::pi + 2 * std::numbers::pi * i / 12, 1e-15);
  }
  for (int b = 0; b < 6; ++b) {
    const PatternSpec& p = scan.manifest.images[12 + b].pattern;
    EXPECT_EQ(p.kind, PatternKind::kGray);
    EXPECT_EQ(p.bit, b);
    EXPECT_EQ(p.bits, 6);
    EXPECT_FALSE(p.inverted);
  }
  EXPECT_EQ(scan.calibration.projector.width, 1920);
  // Real fringes: the images are neither blank nor identical.
  EXPECT_GT(cv::norm(scan.images[0], scan.images[6], cv::NORM_L1), 0.0);
}

// ---------------------------------------------------------------------------------------------
// Bad inputs (DESIGN.md §4): each names the file, key or image and what was expected.

TEST(LoadScanErrorsTest, MissingManifest) {
  const auto dir = testing::TempDir();
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"), IoError, "scan.json: does not exist");
}

TEST(LoadScanErrorsTest, JsonSyntaxErrorNamesPosition) {
  const auto dir = testing::TempDir();
  WriteText(dir / "scan.json", "{\"format\": \"fringe-scan/1\",\n \"images\": [\n {\"file\": }]}");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"), FormatError, "scan.json: invalid JSON (byte");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"), FormatError, "line 3, column 11");
}

TEST(LoadScanErrorsTest, WrongFormatString) {
  const auto dir = testing::TempDir();
  WriteText(dir / "scan.json", R"({"format": "fringe-scan/2", "images": []})");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "scan.json: format: expected \"fringe-scan/1\" (got \"fringe-scan/2\")");
  WriteText(dir / "scan.json", R"({"images": []})");
  EXPECT_THROW_MSG(
      LoadScan(dir / "scan.json"), FormatError, "scan.json: format: missing required key");
}

TEST(LoadScanErrorsTest, UnknownKindNamesImageIndexAndFile) {
  const auto dir = testing::TempDir();
  WriteText(dir / "scan.json", R"({"format": "fringe-scan/1", "images": [
      {"file": "a.png", "pattern": {"kind": "flat"}},
      {"file": "b.png", "pattern": {"kind": "dots"}}]})");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "scan.json: images[1].pattern.kind: unknown kind \"dots\" (expected sinusoid, "
                   "gray, flat or marker) for image file \"b.png\"");
}

TEST(LoadScanErrorsTest, MissingKeys) {
  const auto dir = testing::TempDir();
  WriteText(dir / "scan.json", R"({"format": "fringe-scan/1"})");
  EXPECT_THROW_MSG(
      LoadScan(dir / "scan.json"), FormatError, "scan.json: images: missing required key");
  WriteText(dir / "scan.json", R"({"format": "fringe-scan/1", "images": [
      {"file": "a.png", "pattern": {"kind": "sinusoid", "axis": "x", "shift": 0}}]})");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "scan.json: images[0].pattern.periods: missing required key");
  WriteText(dir / "scan.json", R"({"format": "fringe-scan/1", "images": [
      {"pattern": {"kind": "flat"}}]})");
  EXPECT_THROW_MSG(
      LoadScan(dir / "scan.json"), FormatError, "scan.json: images[0].file: missing required key");
  WriteText(dir / "scan.json", R"({"format": "fringe-scan/1", "images": []})");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "scan.json: images: empty (expected at least one image)");
}

TEST(LoadScanErrorsTest, WrongTypes) {
  const auto dir = testing::TempDir();
  WriteText(dir / "scan.json", R"({"format": "fringe-scan/1", "images": [
      {"file": 3, "pattern": {"kind": "flat"}}]})");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "scan.json: images[0].file: expected a string (got number 3)");
  WriteText(dir / "scan.json", R"({"format": "fringe-scan/1", "images": {"file": "a.png"}})");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "scan.json: images: expected an array (got object)");
  WriteText(dir / "scan.json", R"({"format": "fringe-scan/1", "images": [
      {"file": "a.png", "pattern": {"kind": "gray", "axis": "x", "bit": "0", "bits": 4}}]})");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "scan.json: images[0].pattern.bit: expected an integer (got string \"0\")");
}

TEST(LoadScanErrorsTest, GrayBitAtLeastBitsAndNonPositivePeriods) {
  const auto dir = testing::TempDir();
  WriteText(dir / "scan.json", R"({"format": "fringe-scan/1", "images": [
      {"file": "a.png", "pattern": {"kind": "gray", "axis": "x", "bit": 4, "bits": 4}}]})");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "scan.json: images[0].pattern.bit: must be in [0, bits) = [0, 4) (got 4");
  WriteText(dir / "scan.json", R"({"format": "fringe-scan/1", "images": [
      {"file": "a.png", "pattern": {"kind": "sinusoid", "axis": "x", "periods": 0, "shift": 0}}]})");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "scan.json: images[0].pattern.periods: must be > 0 (got 0)");
  WriteText(dir / "scan.json", R"({"format": "fringe-scan/1", "images": [
      {"file": "a.png", "pattern": {"kind": "sinusoid", "axis": "x", "periods": -2, "shift": 0}}]})");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "scan.json: images[0].pattern.periods: must be > 0 (got -2)");
}

TEST(LoadScanErrorsTest, MissingImageFile) {
  const auto dir = testing::TempDir();
  WriteScanFolder(dir, 4);
  std::filesystem::remove(dir / "img_002.png");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   IoError,
                   "scan.json: images[2].file: \"img_002.png\" does not exist");
}

TEST(LoadScanErrorsTest, MissingOrUnnamedCalibration) {
  const auto dir = testing::TempDir();
  WriteScanFolder(dir, 2);
  std::filesystem::remove(dir / "calibration.json");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   IoError,
                   "scan.json: calibration: \"calibration.json\" does not exist");
  EXPECT_THROW_MSG(
      LoadScan(dir / "scan.json", dir / "nope.json"), IoError, "nope.json: does not exist");
  WriteText(dir / "scan.json", R"({"format": "fringe-scan/1", "images": [
      {"file": "img_000.png", "pattern": {"kind": "flat"}}]})");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "scan.json: calibration: missing (the manifest names no calibration file");
}

TEST(LoadScanErrorsTest, MismatchedImageSizes) {
  const auto dir = testing::TempDir();
  WriteScanFolder(dir, 3);
  cv::imwrite((dir / "img_001.png").string(), TestImage(1, CV_8U, 32, 24));
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "scan.json: images[1] (img_001.png): size 32x24, expected 64x48");
}

TEST(LoadScanErrorsTest, ImageSizeDiffersFromCalibrationCamera) {
  const auto dir = testing::TempDir();
  WriteScanFolder(dir, 2);
  WriteCalibration(MakeCalibration(1280, 1024), dir / "calibration.json");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "scan.json: images[0] (img_000.png): size 64x48, expected 1280x1024 (the "
                   "camera size of ");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"), FormatError, "calibration.json)");
}

// "bit_depth": significant bits, 8..16, at most the files' depth; round trip.
TEST(LoadScanErrorsTest, SignificantBits) {
  const auto dir = testing::TempDir();
  WriteText(dir / "scan.json", R"({"format": "fringe-scan/1", "bit_depth": 20, "images": [
      {"file": "a.png", "pattern": {"kind": "flat"}}]})");
  EXPECT_THROW_MSG(ReadScanManifest(dir / "scan.json"),
                   FormatError,
                   "scan.json: bit_depth: 20 significant bits, expected 8 to 16");
  WriteScanFolder(dir, 5);
  ScanManifest manifest = ReadScanManifest(dir / "scan.json");
  EXPECT_EQ(manifest.bit_depth, 0);
  EXPECT_EQ(LoadScan(dir / "scan.json").significant_bits, 8);
  manifest.bit_depth = 12;
  WriteScanManifest(manifest, dir / "scan.json");
  EXPECT_EQ(ReadScanManifest(dir / "scan.json").bit_depth, 12);
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "bit_depth: 12 significant bits, but the images are 8-bit");
}

TEST(LoadScanErrorsTest, MismatchedBitDepths) {
  const auto dir = testing::TempDir();
  WriteScanFolder(dir, 5);
  cv::imwrite((dir / "img_004.png").string(), TestImage(4, CV_16U));
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "scan.json: images[4] (img_004.png): 16-bit, expected 8-bit like images[0] "
                   "(img_000.png)");
}

TEST(LoadScanErrorsTest, TruncatedPng) {
  const auto dir = testing::TempDir();
  WriteScanFolder(dir, 3);
  const std::string png = ReadText(dir / "img_001.png");
  WriteText(dir / "img_001.png", png.substr(0, png.size() / 2));
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "scan.json: images[1] (img_001.png): not a decodable PNG/TIFF/BMP image (PNG "
                   "signature, but the data is truncated or corrupt)");
}

TEST(LoadScanErrorsTest, TextFileNamedPng) {
  const auto dir = testing::TempDir();
  WriteScanFolder(dir, 3);
  WriteText(dir / "img_002.png", "this is not an image\n");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "scan.json: images[2] (img_002.png): not a decodable PNG/TIFF/BMP image");
  WriteText(dir / "img_002.png", "");
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "images[2] (img_002.png): not a decodable PNG/TIFF/BMP image (empty file)");
}

TEST(LoadScanErrorsTest, FloatImagesAreRejected) {
  const auto dir = testing::TempDir();
  WriteScanFolder(dir, 2, CV_8U, "tiff");
  cv::imwrite((dir / "img_001.tiff").string(), cv::Mat(kHeight, kWidth, CV_32FC1, cv::Scalar(0.5)));
  EXPECT_THROW_MSG(LoadScan(dir / "scan.json"),
                   FormatError,
                   "images[1] (img_001.tiff): 32-bit float pixels (expected 8- or 16-bit "
                   "unsigned integers)");
}

TEST(ReadCameraImageTest, ReadsAndRejects) {
  const auto dir = testing::TempDir();
  cv::imwrite((dir / "a.png").string(), TestImage(0, CV_16U));
  const cv::Mat a = ReadCameraImage(dir / "a.png");
  EXPECT_EQ(a.type(), CV_16UC1);
  ExpectSameImage(a, TestImage(0, CV_16U));
  EXPECT_THROW_MSG(ReadCameraImage(dir / "missing.png"), IoError, "missing.png: does not exist");
  EXPECT_THROW_MSG(ReadCameraImage(dir), IoError, "is a folder, expected an image file");
  WriteText(dir / "b.tiff", "II*\0garbage");
  EXPECT_THROW_MSG(
      ReadCameraImage(dir / "b.tiff"), FormatError, "b.tiff: not a decodable PNG/TIFF/BMP image");
}

}  // namespace
}  // namespace fringe
