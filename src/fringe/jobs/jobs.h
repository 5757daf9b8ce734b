// The jobs behind the `fringe` subcommands, as library calls a GUI or Python can host:
// each takes an options struct, writes its files and returns a JSON summary.
#pragma once

#include "fringe/core/progress.h"
#include "fringe/io/ply.h"
#include "fringe/jobs/mesh_job.h"
#include "fringe/pattern/pattern_set.h"
#include "fringe/pipeline/reconstruct.h"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>

namespace fringe {

/// `fringe patterns`: projector images plus a scan.json template naming the captures.
struct PatternsJob {
  PatternSetOptions set;
  int width = 1280;  ///< projector pixels.
  int height = 800;
  double gamma = 1.0;            ///< pre-compensation of the projector's response (1 = none).
  std::filesystem::path output;  ///< folder; created.
};
nlohmann::json RunPatternsJob(const PatternsJob& job);

/// `fringe simulate`: a virtual scan of a built-in scene or a scene JSON.
struct SimulateJob {
  std::string scene = "demo";  ///< built-in name or path to a scene JSON.
  PatternSetOptions set;
  double noise_sigma_dn = -1.0;  ///< < 0: the scene's own.
  int bit_depth = 0;             ///< 0: the scene's own; else 8 or 16.
  long seed = -1;                ///< < 0: the scene's own.
  int camera_width = 0;          ///< > 0: rescale the scene's camera to this width.
  int poses = 24;                ///< scene "calibration-board": board poses to capture.
  // Overrides of the scene's optics and sensor (unset: the scene's own).
  int samples_per_pixel = 0;       ///< camera supersampling (a square: 1, 4, 9, ...).
  std::string noise_model;         ///< "gaussian" or "physical".
  double projector_gamma = 0.0;    ///< > 0: the projector's response exponent.
  std::string projector_sampling;  ///< "analytic" or "pixel-grid".
  double f_number = 0.0;           ///< > 0: camera thin-lens defocus with focus_mm.
  double focus_mm = 0.0;
  std::vector<double> velocity_mm_per_frame;  ///< 3 values: rigid motion per image (conveyor).
  std::vector<double> shift_errors_rad;       ///< per image: phase-shifter error.
  bool interreflection = false;               ///< one diffuse bounce.
  std::filesystem::path output;
};
nlohmann::json RunSimulateJob(const SimulateJob& job, const ProgressCallback& progress = {});
/// The built-in scenes, one line each: "name: description".
std::vector<std::string> ListScenes();

/// `fringe reconstruct`: scan.json in, cloud (and optional XYZ map, report) out.
struct ReconstructJob {
  std::filesystem::path scan;
  std::filesystem::path calibration;  ///< empty: the manifest's.
  std::filesystem::path cloud;        ///< PLY; empty: none.
  PlyFormat ply_format = PlyFormat::kBinaryLittleEndian;
  bool normals = true;             ///< write normals into the PLY.
  std::filesystem::path xyz_map;   ///< 3-channel float32 TIFF; empty: none.
  std::filesystem::path report;    ///< JSON; empty: none.
  std::filesystem::path previews;  ///< folder for PNG previews; empty: none.
  /// Mesh of the point map (organized triangulation, texture and normals carried along):
  /// .ply, .obj or .stl; empty: none. `mesh_steps` run first (mesh_job.h), in order.
  std::filesystem::path mesh;
  std::vector<MeshStep> mesh_steps;
  ReconstructOptions options;
  // Reference-plane calibrations ("model": "reference-plane") only:
  /// scan.json of the bare reference plane; empty: the calibration's "reference_phase".
  std::filesystem::path reference_scan;
  /// Carrier removal: reference, plane, slope, polynomial (P-PMP) or spectrum
  /// (geometry/reference_plane.h RemoveCarrier); the fits exclude the object robustly.
  std::string carrier = "reference";
  std::string fringe_axis = "x";  ///< the fringe-coding axis of the scan: x or y.
};
/// Returns the report (also written to job.report when set). A calibration whose model is
/// "reference-plane" is reconstructed by RunReferencePlaneReconstructJob
/// (reference_plane_job.h).
nlohmann::json RunReconstructJob(const ReconstructJob& job, const ProgressCallback& progress = {});

/// `fringe evaluate`: a reconstruction against the ground truth of a simulated scan.
struct EvaluateJob {
  std::filesystem::path cloud;   ///< PLY or XYZ-map TIFF.
  std::filesystem::path truth;   ///< truth folder written by `fringe simulate`.
  std::filesystem::path scan;    ///< scan.json for the noise prediction; empty: truth/../scan.json.
  std::filesystem::path report;  ///< JSON; empty: none.
  std::filesystem::path error_png;  ///< false-colour error map; empty: none.
  double gross_outlier_mm = 1.0;
};
nlohmann::json RunEvaluateJob(const EvaluateJob& job, const ProgressCallback& progress = {});

/// `fringe demo`: simulate the built-in scene, reconstruct, evaluate; everything in `output`.
struct DemoJob {
  std::filesystem::path output = "demo-out";
  PatternSetOptions set;  ///< default 4-step x {1, 8, 64}.
  double noise_sigma_dn = 1.0;
};
nlohmann::json RunDemoJob(const DemoJob& job, const ProgressCallback& progress = {});

/// `fringe calibrate-gamma`: the projector's response from captures of a flat target (flat
/// images at >= 3 levels including 0 and 1, or >= 8 phase-shifted full-range sinusoids),
/// written into a copy of the calibration ("projector": {"response": ...}).
struct CalibrateGammaJob {
  std::filesystem::path scan;         ///< scan.json of the captures.
  std::filesystem::path calibration;  ///< empty: the manifest's.
  std::filesystem::path output;       ///< calibration JSON to write.
  int lut_size = 33;                  ///< response samples (0: a pure power law).
};
nlohmann::json RunCalibrateGammaJob(const CalibrateGammaJob& job,
                                    const ProgressCallback& progress = {});

/// `fringe calibrate`: camera, projector and their pose from a folder of board captures
/// (docs/calibration.md), with a report (JSON + residual PNGs) and a verdict.
struct CalibrateJob {
  std::filesystem::path captures;  ///< folder with captures.json.
  std::filesystem::path output;    ///< fringe-calibration/1 to write (only when usable).
  std::filesystem::path report;    ///< empty: calibration_report.json beside the output.
  std::string refinement =
      "point-symmetry";  ///< corner refinement: subpix, point-symmetry, hilbert.
};
/// The summary; its "verdict" is "good", "warning" or "bad" (with "reasons").
nlohmann::json RunCalibrateJob(const CalibrateJob& job, const ProgressCallback& progress = {});

/// A few lines summarising a job's JSON for the terminal.
std::string SummarizeReport(const nlohmann::json& report);

}  // namespace fringe
