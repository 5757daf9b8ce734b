// `fringe register`: the pose of one view in another's frame (ICP from an initial pose, from
// landmark pairs, or both), written as a fringe-pose/1 JSON.
#pragma once

#include "fringe/core/progress.h"
#include "fringe/register/global.h"
#include "fringe/register/pairwise.h"

#include <nlohmann/json.hpp>

#include <filesystem>

namespace fringe {

struct RegisterJob {
  std::filesystem::path source;  ///< .ply/.obj/.stl cloud or mesh, or an XYZ map (.tif/.tiff).
  std::filesystem::path target;
  std::filesystem::path init;  ///< fringe-pose/1 JSON: the starting pose; empty: identity.
  /// CSV of landmark pairs, one per line "sx,sy,sz,tx,ty,tz" (mm; a header line allowed):
  /// their Umeyama alignment is the starting pose (it replaces `init`).
  std::filesystem::path landmarks;
  bool icp = true;  ///< false: landmarks only.
  /// No initial pose: FPFH + RANSAC on voxels of `global.voxel_mm`, then ICP (`options`).
  bool global_search = false;
  GlobalRegistrationOptions global;
  IcpOptions options;
  std::filesystem::path output;  ///< fringe-pose/1 JSON to write.
};

/// Runs the registration and writes `output`; returns the pose JSON:
/// {"format": "fringe-pose/1", "target_from_source": 4×4 rows, "method", "fitness",
///  "inlier_rmse_mm", "correspondences", "covariance": 6×6 (ωx, ωy, ωz rad; tx, ty, tz mm),
///  "reliable", "message", "landmark_rms_mm" (with landmarks)}.
nlohmann::json RunRegisterJob(const RegisterJob& job, const ProgressCallback& progress = {});

/// Reads the target_from_source of a fringe-pose/1 file (or a bare {"matrix": 4×4}). Throws
/// IoError / FormatError naming the file.
Eigen::Isometry3d ReadPoseJson(const std::filesystem::path& path);

}  // namespace fringe
