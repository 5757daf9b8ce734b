// `fringe acceptance`: the VDI/VDE 2634-2 acceptance test of a rig on the virtual scanner,
// with a report folder (acceptance.json, acceptance.html and PNG pictures).
#pragma once

#include "fringe/acceptance/acceptance.h"
#include "fringe/core/progress.h"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>

namespace fringe {

struct AcceptanceJob {
  /// The rig: a built-in scene name ("vdi-sphere"), a fringe-scene/1 JSON (its calibration,
  /// sensor, optics and illumination; its objects are ignored) or a fringe-calibration/1 JSON
  /// (with the sensor, optics and illumination of the built-in VDI scenes). A top-level
  /// "mpe_mm" object in the file ({"P_F": 0.02, "SD": "0.03+L/5000", ...}) gives the MPEs
  /// that options.mpe does not.
  std::string scanner = "vdi-sphere";
  std::filesystem::path output;  ///< report folder; created.
  AcceptanceOptions options;
  bool pictures = true;  ///< write the PNG pictures (and show them in the HTML).
  /// > 0: also the Part 3 figures (VDI/VDE 2634-3): every sphere and ball-bar position scanned
  /// from this many scanner poses around it (PosesAround at the volume's distance, 20° above),
  /// the views fused with their known poses by merge/'s TSDF (MergeTsdf, automatic voxel) and
  /// the figures measured on the fused surface's vertices. 0 (default): Part 2 only.
  int merged_views = 0;
};

/// Runs the test and writes output/acceptance.json ("fringe-acceptance/1": the volume, every
/// position with its figures and verdicts, the summary, the rig and the options),
/// output/acceptance.html and, with `pictures`, volume_<kind>.png, figure_<figure>.png and
/// residuals_worst_sphere.png; with merged_views also the "part3" object (the same layout).
/// Returns the JSON. Throws InvalidArgumentError for an unknown
/// scanner, invalid options or an empty measuring volume; IoError when a file cannot be
/// written.
nlohmann::json RunAcceptanceJob(const AcceptanceJob& job, const ProgressCallback& progress = {});

/// The terminal summary of an acceptance JSON: one row per position, worst figures, verdict.
std::string SummarizeAcceptance(const nlohmann::json& report);

}  // namespace fringe
