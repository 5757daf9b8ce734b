// fringe-scan/1 manifests and the scans they describe (docs/formats.md).
#pragma once

#include "fringe/core/progress.h"
#include "fringe/geometry/camera.h"
#include "fringe/pattern/pattern.h"

#include <opencv2/core.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace fringe {

/// One image of a scan and the pattern it shows.
struct ScanImage {
  std::filesystem::path file;  ///< as written in the manifest (relative to it, or absolute).
  PatternSpec pattern;
};

/// The content of a scan.json.
struct ScanManifest {
  std::filesystem::path calibration;  ///< as written; empty when the manifest has none.
  /// "bit_depth": significant bits of the camera values (e.g. 12 for a 12-bit sensor stored
  /// in 16-bit PNGs), 8..16; 0 when absent (the files' own depth). Must not exceed the
  /// files' depth (LoadScan checks).
  int bit_depth = 0;
  std::vector<ScanImage> images;
};

/// Reads and validates a fringe-scan/1 manifest. Throws IoError (unreadable file) or
/// FormatError naming the file and key, e.g. "scan.json: images[3].pattern.kind: unknown kind
/// \"dots\" (expected sinusoid, gray, flat or marker)".
ScanManifest ReadScanManifest(const std::filesystem::path& path);

/// Writes a fringe-scan/1 manifest (pretty-printed JSON).
void WriteScanManifest(const ScanManifest& manifest, const std::filesystem::path& path);

/// A loaded scan: manifest, calibration and images, all checked for consistency.
struct Scan {
  std::filesystem::path manifest_path;
  ScanManifest manifest;
  Calibration calibration;
  std::vector<cv::Mat> images;  ///< CV_8UC1 or CV_16UC1, all the same size and depth.
  int bit_depth = 8;            ///< 8 or 16: the files' depth.
  /// Significant bits of the values: manifest.bit_depth, else bit_depth. Full scale is
  /// 2^significant_bits - 1.
  int significant_bits = 8;
};

/// Loads a scan.json, its calibration and every image. Checks: every file exists and is a
/// PNG/TIFF/BMP image; all images share size and bit depth; the image size equals the
/// calibration's camera size; each pattern is valid. Colour images are converted to grey
/// (noted in the log); 16-bit stays 16-bit. Errors name the file and image index.
/// `calibration_override` (non-empty) replaces the manifest's calibration file; it is used
/// as given (relative to the working directory), while the manifest's own paths resolve
/// against the manifest's folder. Without either, FormatError. Images are decoded in
/// parallel; `progress` gets stage "load images" (0 first, 1 last; calls may come from
/// worker threads). Missing files are IoError, everything else FormatError.
Scan LoadScan(const std::filesystem::path& manifest_path,
              const std::filesystem::path& calibration_override = {},
              const ProgressCallback& progress = {});

/// Reads one camera image as CV_8UC1 or CV_16UC1. Throws IoError when missing, FormatError
/// when not a decodable image or of an unsupported depth.
cv::Mat ReadCameraImage(const std::filesystem::path& path);

}  // namespace fringe
