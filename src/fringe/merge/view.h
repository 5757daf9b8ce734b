// One view of a multi-view scan, as the merging steps (TSDF fusion, Poisson) read it: the
// organized map in the view's own (camera) frame, its predicted noise, its pose in the world
// frame and the camera that took it.
#pragma once

#include "fringe/geometry/camera.h"
#include "fringe/mesh/organized.h"

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <string>

namespace fringe {

/// One view to fuse. The map is in the view frame, which is the camera frame of `camera`
/// (DESIGN.md §2: mm, OpenCV axes); `world_from_view` moves it into the common world frame
/// the merged surface is returned in: X_world = world_from_view · X_view.
struct MergeView {
  OrganizedMap map;  ///< H×W; xyz in mm, view frame, NaN = invalid.
  /// H×W CV_32FC1 predicted along-ray noise σ_r of each pixel, mm (pipeline/reconstruct.h
  /// PredictRangeSigma); empty = the same σ everywhere. A pixel whose σ is not finite and > 0
  /// is left out (treated as invalid).
  cv::Mat sigma;
  Eigen::Isometry3d world_from_view = Eigen::Isometry3d::Identity();  ///< rigid, mm.
  /// The camera of the map, W×H like it (with distortion): the TSDF projects voxels into the
  /// view with it. Not used by the Poisson merge.
  PinholeModel camera;
  /// Where the view looks from, in the view frame: the camera centre (the origin, default).
  /// Signed distances are measured along the rays from `view.viewpoint`; estimated normals are
  /// turned towards it. Telecentric views (`view.direction` non-zero) are not supported.
  ViewModel view;
};

/// Throws InvalidArgumentError "merge: view <index>: <problem>" (index 0-based, as given to
/// the merge) when the view cannot be merged: an invalid map ("merge: view 1: xyz: ..."), no
/// usable pixel ("merge: view 2 has no valid points"), a sigma map of the wrong size or type
/// ("merge: view 1: sigma must be 240×320 CV_32FC1 like the map, got 240×320 CV_8UC1"), a
/// pose that is not finite ("merge: view 1: world_from_view is not finite") or not rigid
/// ("merge: view 1: world_from_view is not a rotation and translation (|RᵀR − I| = 0.2)"), a
/// telecentric view ("merge: view 1: telecentric views (view.direction) are not supported").
/// With `needs_camera` also an invalid camera ("merge: view 1: camera: <why>") or one of
/// another size than the map ("merge: view 1: camera is 640×480 px but the map is 320×240").
void CheckMergeView(const MergeView& view, int index, bool needs_camera);

}  // namespace fringe
