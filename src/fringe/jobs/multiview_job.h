// `fringe merge` and `fringe scan-360`: many views of one object into one model. The views
// are registered on a pose graph (register/multiview.h) and fused (merge/: TSDF or Poisson);
// scan-360 first takes them on the virtual scanner (sim/multiview.h: a turntable or a list
// of scanner poses) and states the model's accuracy against the ground truth.
#pragma once

#include "fringe/core/progress.h"
#include "fringe/merge/points.h"
#include "fringe/merge/tsdf.h"
#include "fringe/pattern/pattern_set.h"
#include "fringe/pipeline/reconstruct.h"
#include "fringe/register/multiview.h"

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace fringe {

enum class MergeMethod {
  kTsdf,     ///< "tsdf": fusion weighted by each pixel's predicted noise (merge/tsdf.h).
  kPoisson,  ///< "poisson": screened Poisson over the views' oriented points (merge/points.h).
};
std::string_view MergeMethodName(MergeMethod method);
/// Throws InvalidArgumentError `unknown merge method "x" (expected one of tsdf, poisson)`.
MergeMethod ParseMergeMethod(std::string_view name);

/// A fringe-poses/1 file: one pose per view, world_from_view (x_world = pose · x_view).
struct ViewPoses {
  std::vector<std::string> names;  ///< the views' names (their files), or empty strings.
  std::vector<Eigen::Isometry3d> world_from_view;
};
/// {"format": "fringe-poses/1", "views": [{"name": ..., "world_from_view": 4×4 rows}, ...]}.
/// Throws IoError when unreadable, FormatError naming the file and entry otherwise (a matrix
/// that is not 4×4 of finite numbers, or whose rotation is not orthonormal to 1e-6).
ViewPoses ReadPosesJson(const std::filesystem::path& path);
/// Writes the file (with `extra` keys merged into the top level). Throws IoError.
void WritePosesJson(const ViewPoses& poses,
                    const std::filesystem::path& path,
                    const nlohmann::json& extra = nlohmann::json::object());

/// How the views are registered and merged: shared by merge and scan-360.
struct MultiviewMergeOptions {
  bool register_views = true;  ///< refine the initial poses on the pose graph.
  /// The registration. Left at 0, registration.voxel_mm is 2 × the median pixel footprint
  /// and registration.icp.max_correspondence_mm is 8 × that voxel (refined coarse to fine).
  MultiviewOptions registration;
  MergeMethod method = MergeMethod::kTsdf;
  TsdfOptions tsdf;
  PoissonMergeOptions poisson;
  MultiviewMergeOptions();  ///< filtered ICP, refinement_stages 4, voxel and gate automatic.
};

/// `fringe merge VIEW... [--poses poses.json] -o model.ply`.
struct MergeJob {
  /// A scan (scan.json or its folder: reconstructed here, its noise predicted) or an XYZ map
  /// (.tif/.tiff, with `calibration` for its camera; no noise prediction).
  std::vector<std::filesystem::path> views;
  std::filesystem::path calibration;  ///< for XYZ maps; overrides a scan's own when given.
  /// fringe-poses/1 with one pose per view (the start of the registration, or final with
  /// register_views = false); empty: every view starts at the identity (a hand-held sequence
  /// with small motion), which views from different scanners cannot do.
  std::filesystem::path poses;
  MultiviewMergeOptions merge;
  ReconstructOptions reconstruct;
  std::filesystem::path output;     ///< .ply/.obj/.stl model.
  std::filesystem::path poses_out;  ///< fringe-poses/1 of the registered poses; empty: none.
  std::filesystem::path report;     ///< JSON; empty: none.
};
/// Returns the report: views, registration (edges with fitness, RMS, covariance, confidence),
/// merge report, model size.
nlohmann::json RunMergeJob(const MergeJob& job, const ProgressCallback& progress = {});

/// `fringe scan-360 --scene NAME --views N -o DIR`: simulate, reconstruct, register, merge and
/// evaluate a multi-view scan on the virtual scanner.
struct Scan360Job {
  std::string scene = "tooth-360";  ///< built-in name or scene JSON (closed objects are best).
  int views = 12;                   ///< turntable views (>= 2).
  double angle_error_deg = 1.0;     ///< σ of each turntable angle's error.
  double step_deg = 0.0;            ///< 0: 360 / views.
  /// fringe-poses/1 of scanner poses (world_from_view = world_from_camera) instead of the
  /// turntable; reported to the registration with these errors (σ, degrees and mm per axis).
  std::filesystem::path scanner_poses;
  double pose_error_deg = 0.5;
  double pose_error_mm = 0.5;
  uint64_t seed = 1;      ///< angle / pose errors, and the views' noise (seed + view).
  PatternSetOptions set;  ///< the projected sequence (default: 3 frequencies × 4 steps).
  int camera_width = 0;   ///< > 0: rescale the scene's camera to this width (faster).
  MultiviewMergeOptions merge;
  ReconstructOptions reconstruct;
  std::filesystem::path output;  ///< folder; created.
};
/// Writes DIR/view_NNN/ (a fringe-scan/1 folder with truth/, pose.json: true and nominal
/// pose, xyz.tiff), DIR/poses.json (registered), DIR/truth_poses.json, DIR/model.ply,
/// DIR/truth.ply (the ground-truth surface in the world frame), DIR/deviation.png and
/// DIR/report.json (per-view pose errors before and after registration, ring closure, the
/// model's signed distances to the truth, coverage, the single-view noise figures, timings).
nlohmann::json RunScan360Job(const Scan360Job& job, const ProgressCallback& progress = {});

}  // namespace fringe
