// Multi-view scans on the virtual scanner: the scene seen from many scanner poses, as a
// turntable turns the object (by nominal angles with a configurable angle error) or as the
// scanner is moved along a list of poses. Each view is an ordinary scene (the objects moved
// into that view's camera frame), so it simulates and reconstructs like any other scan.
//
// Frames: the world frame is the scene's own (the camera frame of the unmoved scene, mm);
// view k's camera sees world point x at cam_from_world_k · x; world_from_view_k is its inverse.
#pragma once

#include "fringe/sim/scene.h"

#include <Eigen/Geometry>

#include <cstdint>
#include <string>
#include <vector>

namespace fringe {

/// `scene` with every object moved rigidly by `cam_from_world` (centres, plane normals,
/// orientations): what the camera sees from the pose world_from_camera = cam_from_world⁻¹.
/// The calibration, optics and noise are unchanged; frames (per-image motion) too.
Scene PosedScene(const Scene& scene, const Eigen::Isometry3d& cam_from_world);

struct TurntableOptions {
  int views = 12;          ///< >= 2.
  double start_deg = 0.0;  ///< angle of view 0.
  double step_deg = 0.0;   ///< between views; 0 = 360/views (a full turn).
  /// σ of the Gaussian error of each actual angle about its nominal one, degrees, >= 0 (view
  /// 0 included); drawn from `seed`.
  double angle_error_deg = 0.0;
  /// The turntable axis (camera frame, any length > 0); zero: the camera's up (−y) tilted
  /// kTurntableElevationDeg towards the camera, (0, −cos e, −sin e).
  Eigen::Vector3d axis = Eigen::Vector3d::Zero();
  /// A point of the axis, mm; NaN: the scene's Center().
  Eigen::Vector3d center = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  uint64_t seed = 1;
  bool IsValid(std::string* why) const;
};

/// The poses of a multi-view scan: true (how the views were taken) and nominal (what the
/// turntable or tracker reports: the start of the registration).
struct MultiviewPoses {
  std::vector<Eigen::Isometry3d> world_from_view;          ///< true.
  std::vector<Eigen::Isometry3d> nominal_world_from_view;  ///< reported.
  std::vector<double> angles_deg;                          ///< turntable: actual angles.
  std::vector<double> nominal_angles_deg;                  ///< turntable: nominal angles.
};

/// View k turns the object by angle_k about the axis: cam_from_world_k = rotation about the
/// axis through `center`. Throws InvalidArgumentError for invalid options.
MultiviewPoses TurntablePoses(const Scene& scene, const TurntableOptions& options);

/// A free pose list: the scanner at world_from_camera[k] (true), reported with an error of
/// σ = rotation_error_deg about a random axis and translation_error_mm per axis (seeded).
/// Throws InvalidArgumentError for fewer than 2 poses or non-rigid ones.
MultiviewPoses ScannerPoses(const std::vector<Eigen::Isometry3d>& world_from_camera,
                            double rotation_error_deg = 0.0,
                            double translation_error_mm = 0.0,
                            uint64_t seed = 1);

}  // namespace fringe
