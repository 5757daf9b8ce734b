// fringe-calibration/1 reading and writing (docs/formats.md).
#pragma once

#include "fringe/geometry/camera.h"

#include <filesystem>

namespace fringe {

/// Reads and validates a fringe-calibration/1 file. Errors name the file and key and what was
/// expected: "calibration.json: camera.K[0][0]: focal length must be finite and > 0 (got -5)",
/// "calibration.json: R: not a rotation (|R^T R - I| = 0.3)".
Calibration ReadCalibration(const std::filesystem::path& path);

/// Writes a fringe-calibration/1 file.
void WriteCalibration(const Calibration& calibration, const std::filesystem::path& path);

}  // namespace fringe
