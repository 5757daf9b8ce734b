// fringe-calibration/1 reading and writing (docs/formats.md).
#pragma once

#include "fringe/geometry/camera.h"
#include "fringe/geometry/reference_plane.h"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>

namespace fringe {

/// Reads and validates a fringe-calibration/1 file. Errors name the file and key and what was
/// expected: "calibration.json: camera.K[0][0]: focal length must be finite and > 0 (got -5)",
/// "calibration.json: R: not a rotation (|R^T R - I| = 0.3)".
Calibration ReadCalibration(const std::filesystem::path& path);

/// Writes a fringe-calibration/1 file (numbers with round-trip precision, so ReadCalibration
/// gives back exactly the same values). Throws InvalidArgumentError, writing nothing, when
/// `calibration.IsValid` fails; IoError when the file cannot be written.
void WriteCalibration(const Calibration& calibration, const std::filesystem::path& path);

/// The checks of ReadCalibration on a JSON object already parsed (e.g. a calibration embedded
/// in another file). `context` names the object in messages and keys are appended to it:
/// "calibration.json:" gives "calibration.json: camera.K[0][0]", "scene.json: calibration"
/// gives "scene.json: calibration.camera.K[0][0]". Throws FormatError.
Calibration CalibrationFromJson(const nlohmann::json& json, const std::string& context);
/// The JSON object WriteCalibration writes. Throws InvalidArgumentError when invalid.
nlohmann::ordered_json CalibrationToJson(const Calibration& calibration);

/// A reference-plane system: fringe-calibration/1 with "model": "reference-plane", the camera
/// and a "reference_plane" object (docs/formats.md). Errors name the file and key as
/// ReadCalibration does; ReadCalibration itself rejects this model with a hint.
ReferencePlaneGeometry ReadReferencePlaneCalibration(const std::filesystem::path& path);
/// Throws InvalidArgumentError (writing nothing) when the geometry is invalid.
void WriteReferencePlaneCalibration(const ReferencePlaneGeometry& geometry,
                                    const std::filesystem::path& path);
ReferencePlaneGeometry ReferencePlaneFromJson(const nlohmann::json& json,
                                              const std::string& context);
nlohmann::ordered_json ReferencePlaneToJson(const ReferencePlaneGeometry& geometry);

}  // namespace fringe
