// fringe-calibration/1 reading and writing (docs/formats.md).
#pragma once

#include "fringe/geometry/camera.h"
#include "fringe/geometry/reference_plane.h"
#include "fringe/pattern/pattern.h"

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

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

/// The "model" of a fringe-calibration/1 file: "pinhole" (also when the key is absent),
/// "telecentric-projector" or "reference-plane" (unchecked beyond the format line; the
/// readers validate). IoError / FormatError naming the file.
std::string ReadCalibrationModel(const std::filesystem::path& path);

/// How a reference-plane system turns ΔΦ into height ("phase_height.method").
enum class PhaseHeightMethod {
  kGeometry,  ///< "geometry": HeightFromPhase with the geometry (exact or classical).
  kPerPixel,  ///< "per-pixel": h = a·ΔΦ² + b·ΔΦ + c per pixel (FitPhaseHeight).
  kInclinedPlane,  ///< "inclined-plane": ΔΦ = h·(p0 + p1·Q_x + p2·Q_y) + p3·h² (FitInclinedPlane).
};
const char* ToString(PhaseHeightMethod method);
/// InvalidArgumentError naming the accepted names.
PhaseHeightMethod ParsePhaseHeightMethod(const std::string& name);

/// A reference-plane system with its phase-height calibration (docs/formats.md): the geometry,
/// the method and its coefficients, the fringe ΔΦ refers to, and optionally the measured
/// reference-plane phase. Per-pixel maps and the reference phase are float32 TIFFs next to
/// the JSON.
struct ReferencePlaneSystem {
  ReferencePlaneGeometry geometry;
  PhaseHeightMethod method = PhaseHeightMethod::kGeometry;
  HeightModel height_model = HeightModel::kExact;  ///< kGeometry only.
  PhaseHeightMaps maps;                            ///< kPerPixel: camera-size a, b, c.
  InclinedPlaneFit inclined;                       ///< kInclinedPlane.
  /// The fringe whose absolute phase ΔΦ is measured in (the finest sinusoid of the scans):
  /// a scan with other periods has its ΔΦ scaled by fringe_periods / its periods.
  Axis fringe_axis = Axis::kX;
  double fringe_periods = 0.0;  ///< > 0 when known; 0: any (no scaling).
  /// Pixels whose height sensitivity |dΔΦ/dh| is below this are not measured (rad/mm; 0 =
  /// all): near the camera ray parallel to the light, ΔΦ hardly changes with height and the
  /// phase noise is amplified without bound. "phase_height.min_sensitivity_rad_per_mm".
  double min_sensitivity_rad_per_mm = 0.0;
  /// Φ_ref, camera size, rad, NaN = invalid; empty when the file stores none.
  cv::Mat_<float> reference_phase;
  /// Figures of the fit, stored and read back as "phase_height.fit" (free-form).
  nlohmann::ordered_json fit = nlohmann::ordered_json::object();

  bool IsValid(std::string* why) const;
};

/// Reads a "model": "reference-plane" file with its optional "phase_height" and
/// "reference_phase" (absent: method geometry, exact; no reference phase) and the TIFFs they
/// name (relative to the file). Errors name the file and key, or the TIFF.
ReferencePlaneSystem ReadReferencePlaneSystem(const std::filesystem::path& path);
/// Writes the JSON and beside it <stem>_reference_phase.tiff and, for per-pixel maps,
/// <stem>_phase_height_a.tiff, _b.tiff, _c.tiff. InvalidArgumentError (writing nothing) when
/// invalid; IoError when a file cannot be written.
void WriteReferencePlaneSystem(const ReferencePlaneSystem& system,
                               const std::filesystem::path& path);

}  // namespace fringe
