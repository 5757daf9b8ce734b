#include "fringe/io/scan.h"

#include "fringe/core/error.h"
#include "fringe/io/calibration_io.h"
#include "fringe/io/file_util.h"
#include "fringe/io/json_util.h"
#include "fringe/io/pattern_json.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <exception>

namespace fringe {
namespace {

using nlohmann::json;
using nlohmann::ordered_json;
using namespace io_internal;

constexpr std::string_view kFormat = "fringe-scan/1";

bool IsSupportedFormat(const std::string& format) {
  if (format == kFormat) return true;
  // Later minor versions "fringe-scan/1.<n>" only add keys.
  if (format.size() <= kFormat.size() + 1 || format.compare(0, kFormat.size(), kFormat) != 0 ||
      format[kFormat.size()] != '.') {
    return false;
  }
  return std::all_of(format.begin() + kFormat.size() + 1, format.end(), [](char c) {
    return c >= '0' && c <= '9';
  });
}

std::filesystem::path Resolve(const std::filesystem::path& folder,
                              const std::filesystem::path& file) {
  return file.is_absolute() ? file : folder / file;
}

const char* DepthName(int depth) {
  switch (depth) {
    case CV_8U:
      return "8-bit";
    case CV_8S:
      return "8-bit signed";
    case CV_16U:
      return "16-bit";
    case CV_16S:
      return "16-bit signed";
    case CV_32S:
      return "32-bit integer";
    case CV_32F:
      return "32-bit float";
    case CV_64F:
      return "64-bit float";
    default:
      return "unknown-depth";
  }
}

// What the first bytes of a file say it is, for messages about undecodable files.
std::string SniffImageType(const std::string& bytes) {
  auto starts_with = [&](std::string_view magic) { return bytes.starts_with(magic); };
  if (starts_with("\x89PNG\r\n\x1a\n")) return "PNG";
  if (starts_with(std::string_view("II*\0", 4)) || starts_with(std::string_view("MM\0*", 4))) {
    return "TIFF";
  }
  if (starts_with("BM")) return "BMP";
  return "";
}

struct DecodedImage {
  cv::Mat image;          // CV_8UC1 or CV_16UC1.
  int file_channels = 1;  // channels stored in the file (3, 4: converted to grey).
};

// Reads one camera image; `label` names it in messages ("scan.json: images[4] (a.png)").
DecodedImage DecodeCameraImage(const std::filesystem::path& path, const std::string& label) {
  const std::string bytes = ReadWholeFile(path, label, "an image file");
  if (bytes.empty()) {
    FRINGE_THROW(FormatError) << label << ": not a decodable PNG/TIFF/BMP image (empty file)";
  }

  cv::Mat raw;
  try {
    raw = cv::imdecode(
        cv::Mat(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data())),
        cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    raw.release();
  }
  if (raw.empty()) {
    const std::string type = SniffImageType(bytes);
    if (!type.empty()) {
      FRINGE_THROW(FormatError) << label << ": not a decodable PNG/TIFF/BMP image (" << type
                                << " signature, but the data is truncated or corrupt)";
    }
    FRINGE_THROW(FormatError) << label
                              << ": not a decodable PNG/TIFF/BMP image (unknown file signature)";
  }
  if (raw.depth() != CV_8U && raw.depth() != CV_16U) {
    FRINGE_THROW(FormatError) << label << ": " << DepthName(raw.depth())
                              << " pixels (expected 8- or 16-bit unsigned integers)";
  }
  DecodedImage out;
  out.file_channels = raw.channels();
  switch (raw.channels()) {
    case 1:
      out.image = raw;
      break;
    case 3:  // OpenCV decodes colour as BGR(A); the conversion keeps the depth.
      cv::cvtColor(raw, out.image, cv::COLOR_BGR2GRAY);
      break;
    case 4:
      cv::cvtColor(raw, out.image, cv::COLOR_BGRA2GRAY);
      break;
    default:
      FRINGE_THROW(FormatError) << label << ": " << raw.channels()
                                << " channels (expected 1 grey, 3 colour or 4 colour+alpha)";
  }
  return out;
}

std::string SizeText(const cv::Size& size) {
  return std::to_string(size.width) + "x" + std::to_string(size.height);
}

}  // namespace

ScanManifest ReadScanManifest(const std::filesystem::path& path) {
  const json root = ReadJsonFile(path);
  const std::string file = path.string();
  const std::string top = file + ":";
  ExpectObject(root, file);

  const std::string format_name = KeyName(top, "format");
  const std::string format = AsString(Require(root, "format", top), format_name);
  if (!IsSupportedFormat(format)) {
    FRINGE_THROW(FormatError) << format_name << ": expected \"" << kFormat << "\" (got \"" << format
                              << "\")";
  }

  ScanManifest manifest;
  if (const json* calibration = Find(root, "calibration")) {
    const std::string name = KeyName(top, "calibration");
    const std::string value = AsString(*calibration, name);
    if (value.empty()) FRINGE_THROW(FormatError) << name << ": empty path";
    manifest.calibration = value;
  }

  if (const json* bits = Find(root, "bit_depth")) {
    const std::string name = KeyName(top, "bit_depth");
    const long value = AsInteger(*bits, name);
    if (value < 8 || value > 16) {
      FRINGE_THROW(FormatError) << name << ": " << value
                                << " significant bits, expected 8 to 16 (or no key)";
    }
    manifest.bit_depth = static_cast<int>(value);
  }

  const std::string images_name = KeyName(top, "images");
  const json& images = Require(root, "images", top);
  ExpectArray(images, images_name);
  if (images.empty()) {
    FRINGE_THROW(FormatError) << images_name << ": empty (expected at least one image)";
  }
  manifest.images.reserve(images.size());
  for (std::size_t i = 0; i < images.size(); ++i) {
    const std::string name = IndexName(images_name, i);
    const json& entry = images[i];
    ExpectObject(entry, name);
    const std::string file_name = KeyName(name, "file");
    const std::string image_file = AsString(Require(entry, "file", name), file_name);
    if (image_file.empty()) FRINGE_THROW(FormatError) << file_name << ": empty path";
    ScanImage image;
    image.file = image_file;
    try {
      image.pattern = PatternFromJson(Require(entry, "pattern", name), KeyName(name, "pattern"));
    } catch (const FormatError& e) {
      throw FormatError(std::string(e.what()) + " for image file \"" + image_file + "\"");
    }
    manifest.images.push_back(std::move(image));
  }
  return manifest;
}

void WriteScanManifest(const ScanManifest& manifest, const std::filesystem::path& path) {
  ordered_json out;
  out["format"] = kFormat;
  if (!manifest.calibration.empty()) out["calibration"] = manifest.calibration.generic_string();
  if (manifest.bit_depth > 0) out["bit_depth"] = manifest.bit_depth;
  ordered_json images = ordered_json::array();
  for (std::size_t i = 0; i < manifest.images.size(); ++i) {
    const ScanImage& image = manifest.images[i];
    if (image.file.empty()) {
      FRINGE_THROW(InvalidArgumentError)
          << path.string() << ": images[" << i << "].file: empty path";
    }
    std::string why;
    if (!image.pattern.IsValid(&why)) {
      FRINGE_THROW(InvalidArgumentError)
          << path.string() << ": images[" << i << "].pattern: " << why;
    }
    ordered_json entry;
    entry["file"] = image.file.generic_string();
    entry["pattern"] = ToOrderedJson(image.pattern);
    images.push_back(std::move(entry));
  }
  out["images"] = std::move(images);
  WriteJsonFile(out, path);
}

cv::Mat ReadCameraImage(const std::filesystem::path& path) {
  DecodedImage decoded = DecodeCameraImage(path, path.string());
  if (decoded.file_channels != 1) {
    spdlog::info(
        "{}: {}-channel colour image converted to grey", path.string(), decoded.file_channels);
  }
  return decoded.image;
}

Scan LoadScan(const std::filesystem::path& manifest_path,
              const std::filesystem::path& calibration_override,
              const ProgressCallback& progress) {
  Scan scan;
  scan.manifest_path = manifest_path;
  scan.manifest = ReadScanManifest(manifest_path);
  const std::string file = manifest_path.string();
  const std::string top = file + ":";
  const std::filesystem::path folder = manifest_path.parent_path();
  std::error_code ec;

  std::filesystem::path calibration_path;
  if (!calibration_override.empty()) {
    calibration_path = calibration_override;
  } else if (!scan.manifest.calibration.empty()) {
    calibration_path = Resolve(folder, scan.manifest.calibration);
    if (!std::filesystem::exists(calibration_path, ec)) {
      FRINGE_THROW(IoError) << KeyName(top, "calibration") << ": \""
                            << scan.manifest.calibration.string()
                            << "\" does not exist (looked for " << calibration_path.string() << ")";
    }
  } else {
    FRINGE_THROW(FormatError) << KeyName(top, "calibration")
                              << ": missing (the manifest names no calibration file and none "
                                 "was given)";
  }
  scan.calibration = ReadCalibration(calibration_path);

  // Every file must exist before any is decoded, so a missing one fails at once.
  const std::size_t count = scan.manifest.images.size();
  std::vector<std::filesystem::path> paths(count);
  std::vector<std::string> labels(count);
  for (std::size_t i = 0; i < count; ++i) {
    const std::filesystem::path& written = scan.manifest.images[i].file;
    paths[i] = Resolve(folder, written);
    labels[i] = IndexName(KeyName(top, "images"), i) + " (" + written.string() + ")";
    if (!std::filesystem::exists(paths[i], ec)) {
      FRINGE_THROW(IoError) << IndexName(KeyName(top, "images"), i) << ".file: \""
                            << written.string() << "\" does not exist (looked for "
                            << paths[i].string() << ")";
    }
  }

  // Decode in parallel; report the first failure in manifest order.
  std::vector<DecodedImage> decoded(count);
  std::vector<std::exception_ptr> errors(count);
  {
    Progress report(progress, "load images", static_cast<long>(count));
    tbb::parallel_for(std::size_t{0}, count, [&](std::size_t i) {
      try {
        decoded[i] = DecodeCameraImage(paths[i], labels[i]);
      } catch (...) {
        errors[i] = std::current_exception();
      }
      report.Advance();
    });
  }
  for (const std::exception_ptr& error : errors) {
    if (error) std::rethrow_exception(error);
  }

  const cv::Size camera_size(scan.calibration.camera.width, scan.calibration.camera.height);
  const int depth = decoded[0].image.depth();
  int converted = 0;
  for (std::size_t i = 0; i < count; ++i) {
    const cv::Mat& image = decoded[i].image;
    if (image.size() != camera_size) {
      FRINGE_THROW(FormatError) << labels[i] << ": size " << SizeText(image.size()) << ", expected "
                                << SizeText(camera_size) << " (the camera size of "
                                << calibration_path.string() << ")";
    }
    if (image.depth() != depth) {
      FRINGE_THROW(FormatError) << labels[i] << ": " << DepthName(image.depth()) << ", expected "
                                << DepthName(depth) << " like images[0] ("
                                << scan.manifest.images[0].file.string() << ")";
    }
    if (decoded[i].file_channels != 1) ++converted;
  }
  if (converted > 0) {
    spdlog::info(
        "{}: {} of {} images were colour and were converted to grey", file, converted, count);
  }
  scan.images.reserve(count);
  for (DecodedImage& image : decoded) scan.images.push_back(std::move(image.image));
  scan.bit_depth = depth == CV_16U ? 16 : 8;
  if (scan.manifest.bit_depth > scan.bit_depth) {
    FRINGE_THROW(FormatError) << KeyName(top, "bit_depth") << ": " << scan.manifest.bit_depth
                              << " significant bits, but the images are " << scan.bit_depth
                              << "-bit";
  }
  scan.significant_bits = scan.manifest.bit_depth > 0 ? scan.manifest.bit_depth : scan.bit_depth;
  return scan;
}

}  // namespace fringe
