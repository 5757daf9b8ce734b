// Real-time stitching of intraoral patches: each reconstructed patch is pre-aligned (from the
// motion of the previous patches, or from an external pose source such as a tracker), refined
// by point-to-plane ICP against the growing model and fused into a TSDF; a patch that cannot
// be registered is rejected with its reason and the scan goes on (re-localising against the
// model when tracking was lost); the last patch can be removed; at the end the loops are
// closed on a pose graph and the model is fused again with the corrected poses.
//
// The model, for registration, is its keyframes: the patches that moved far enough from every
// earlier keyframe, kept as organized maps. A patch is registered against the keyframes nearest
// its predicted pose by projective association (each sample is projected into a keyframe's
// camera and paired with the point that keyframe saw at that pixel, point-to-plane), which
// needs no search structure and costs O(samples) per iteration however large the model grows.
//
// Frames: the model (world) frame is the camera frame of the first accepted patch; a pose
// world_from_patch maps the patch's camera-frame points into it.
#pragma once

#include "fringe/core/progress.h"
#include "fringe/geometry/camera.h"
#include "fringe/merge/tsdf.h"
#include "fringe/mesh/organized.h"
#include "fringe/mesh/surface_mesh.h"

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace fringe {

struct StitchOptions {
  int sample_step = 5;                 ///< every k-th pixel (both axes) is an ICP sample, >= 1.
  double max_correspondence_mm = 1.5;  ///< the first iteration's gate, > 0.
  double min_gate_mm = 0.04;           ///< the gate shrinks to max(3 robust σ, this), > 0.
  int max_iterations = 15;             ///< >= 1.
  double max_normal_angle_deg = 35.0;  ///< pairs whose normals differ more are refused, (0, 90].
  /// A patch is accepted when at least this fraction of its samples found a partner, (0, 1].
  double min_overlap = 0.3;
  /// ... and the robust σ of its point-to-plane residuals (1.4826 · median |r|) is at most
  /// this, mm (> 0). Robust: a patch whose gingiva or grazing walls are noisy still fits by
  /// its good part; a misregistered one does not.
  double max_residual_sigma_mm = 0.04;
  /// ... and the pose is constrained: the smallest eigenvalue of the normalised JᵀJ (unit
  /// rotation at the patch radius, unit translation) is at least this fraction of the largest,
  /// (0, 1). A flat or cylindrical patch fails it ("too little shape").
  double min_constraint = 2e-3;
  int min_points = 500;      ///< valid pixels a patch needs, >= 6.
  int target_keyframes = 3;  ///< keyframes nearest the prediction used as target, >= 1.
  /// A patch becomes a keyframe when its camera centre is this far from every keyframe's, or
  /// its view direction this many degrees (> 0).
  double keyframe_distance_mm = 1.2;
  double keyframe_angle_deg = 12.0;
  /// Tracking is lost when ICP from the prediction fails; the patch is then tried from up to
  /// this many other starts (0 = no re-localisation): the last pose moved 1, 2 and 3 mm
  /// sideways in 8 directions, then the keyframes' poses, the most recent first.
  int relocalization_attempts = 48;
  /// Loop closure: keyframe pairs that look at points within this distance of each other
  /// (the centroids of what they see) and whose view directions are within this angle are
  /// registered against each other (> 0).
  double loop_distance_mm = 6.0;
  double loop_angle_deg = 70.0;
  bool fuse = true;  ///< fuse patches into the TSDF as they come (false: only at the end).
  /// The TSDF fuses each patch averaged over fuse_binning² pixels (on the matching coarser
  /// camera), [1, 8]: with the probe's ≈ 30 µm pixels and a 60 µm voxel, 2 loses no detail,
  /// halves the noise and quarters the per-pixel work.
  int fuse_binning = 2;
  TsdfOptions tsdf;  ///< default: voxel 0.06 mm, truncation 0.18 mm, 8³ blocks, no colours.
  StitchOptions();
  bool IsValid(std::string* why) const;
};

/// What became of one patch.
struct PatchStatus {
  int index = 0;  ///< in the order given to AddPatch.
  bool accepted = false;
  std::string reason;  ///< why it was rejected; empty when accepted.
  Eigen::Isometry3d world_from_patch = Eigen::Isometry3d::Identity();  ///< accepted: the pose.
  Eigen::Isometry3d predicted = Eigen::Isometry3d::Identity();         ///< the ICP's start.
  bool relocalized = false;  ///< tracking was lost and found again from a keyframe's pose.
  bool keyframe = false;
  int iterations = 0;
  long points = 0;                 ///< valid pixels.
  long samples = 0;                ///< ICP samples.
  long correspondences = 0;        ///< at the last iteration.
  double overlap = 0.0;            ///< correspondences / samples.
  double rms_mm = 0.0;             ///< point-to-plane RMS at the last iteration.
  double residual_sigma_mm = 0.0;  ///< its robust σ (1.4826 · median |r|).
  double constraint = 0.0;         ///< smallest / largest eigenvalue of the normalised JᵀJ.
  double register_ms = 0.0;
  double fuse_ms = 0.0;
};

struct LoopClosureReport {
  int keyframes = 0;
  int odometry_edges = 0;
  int loop_edges = 0;              ///< reliable keyframe pairs that are not consecutive.
  int pruned_edges = 0;            ///< loop closures the pose graph's line process rejected.
  double max_correction_mm = 0.0;  ///< largest move of a keyframe's centre by the optimisation.
  double register_ms = 0.0;
  double optimize_ms = 0.0;
  double refuse_ms = 0.0;
};

class Stitcher {
 public:
  /// `camera`: the probe camera of every patch map (W×H like the maps). Throws
  /// InvalidArgumentError "stitch: <why>" for invalid options or camera.
  explicit Stitcher(const PinholeModel& camera, const StitchOptions& options = {});
  ~Stitcher();
  Stitcher(Stitcher&&) noexcept;
  Stitcher& operator=(Stitcher&&) noexcept;

  /// Registers and fuses one patch: `map` in the camera frame (W×H CV_32FC3), `sigma` its
  /// predicted along-ray noise (merge/view.h; may be empty), `prior` an external estimate of
  /// world_from_patch (a tracker's; otherwise the motion of the last two patches is continued).
  /// Never throws for a patch that cannot be registered: the status says why. Throws
  /// InvalidArgumentError for a map of the wrong size or type.
  PatchStatus AddPatch(const OrganizedMap& map,
                       const cv::Mat& sigma = {},
                       const std::optional<Eigen::Isometry3d>& prior = std::nullopt);

  /// Drops the last accepted patch: its TSDF contribution is removed exactly (weights
  /// subtracted), its keyframe forgotten, the motion model reset. Throws InvalidArgumentError
  /// "stitch: no patch to remove" when none is accepted.
  void RemoveLastPatch();

  /// Registers every pair of overlapping keyframes, optimises the keyframe poses on a pose
  /// graph (Open3D global optimisation, odometry + loop closures weighted by their JᵀJ),
  /// moves every patch with its keyframe and fuses the TSDF again. Throws InvalidArgumentError
  /// "stitch: no patch accepted" when there is nothing to close.
  LoopClosureReport CloseLoops(const ProgressCallback& progress = {});

  /// The fused model (world frame). Throws like TsdfVolume::ExtractMesh.
  SurfaceMesh ExtractModel(TsdfReport* report = nullptr) const;

  const std::vector<PatchStatus>& History() const;  ///< every patch given, in order.
  int AcceptedCount() const;
  /// world_from_patch of the accepted patches (after CloseLoops: the corrected poses), with
  /// their indices into History().
  std::vector<Eigen::Isometry3d> AcceptedPoses(std::vector<int>* indices = nullptr) const;
  const StitchOptions& Options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fringe
