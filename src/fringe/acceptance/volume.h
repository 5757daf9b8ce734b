// The measuring volume of a camera + projector rig (VDI/VDE 2634-2, section "measuring
// volume"): the box in which the acceptance artefacts are placed, and the body diagonals
// along which the ball bar is laid.
//
// The box is axis-aligned in the camera frame (mm, OpenCV axes, DESIGN.md §2): depth z from
// near_mm to far_mm, centred laterally on the camera's principal ray at mid depth, with the
// camera image's aspect ratio, as large as fits inside both the camera's and the projector's
// field of view (every point of the box is seen by the camera and lit by the projector when
// nothing occludes it).
#pragma once

#include "fringe/geometry/camera.h"

#include <Eigen/Core>

#include <array>
#include <string>

namespace fringe {

struct MeasuringVolumeOptions {
  /// Depth range of the volume, camera-frame z, mm. Both 0 (default): the working distance
  /// z_w (where the camera's and the projector's optical axes pass closest) ± half the
  /// depth `depth_fraction` gives. Otherwise 0 < near_mm < far_mm, both finite.
  double near_mm = 0.0;
  double far_mm = 0.0;
  /// Automatic depth of the volume as a fraction of the camera field's smaller lateral extent
  /// at the working distance, (0, 2]. Default 0.5 (≈ 70 mm for the built-in rig's 170 × 140 mm
  /// field at 350 mm). Unused when near_mm and far_mm are given.
  double depth_fraction = 0.5;
  /// The box keeps this far inside the camera's and the projector's image borders, pixels,
  /// >= 0. Default 8 (room for the phase filters and the pixel footprint at the border).
  double border_margin_px = 8.0;

  /// near_mm/far_mm both 0 or 0 < near < far (finite), depth_fraction in (0, 2],
  /// border_margin_px finite and >= 0. On failure returns false and says why, naming the option.
  bool IsValid(std::string* why) const;
};

/// An axis-aligned box in the camera frame, mm.
struct MeasuringVolume {
  Eigen::Vector3d min = Eigen::Vector3d::Zero();  ///< mm, camera frame.
  Eigen::Vector3d max = Eigen::Vector3d::Zero();  ///< mm, camera frame.
  /// Where the optical axes pass closest (or the middle of near..far when given), mm.
  double working_distance_mm = 0.0;

  Eigen::Vector3d Center() const { return 0.5 * (min + max); }
  Eigen::Vector3d Size() const { return max - min; }
  /// L0 of VDI/VDE 2634-2: the length of a body diagonal, mm.
  double Diagonal() const { return Size().norm(); }
  /// Corner i (0..7): bit 0 selects max.x, bit 1 max.y, bit 2 max.z.
  Eigen::Vector3d Corner(int i) const;
  /// Unit direction of body diagonal i (0..3), from corner i (near face, z = min.z) to its
  /// opposite corner 7 - i (far face).
  Eigen::Vector3d BodyDiagonal(int i) const;
  /// True when `point` lies in the box (its faces included), expanded by `margin_mm`.
  bool Contains(const Eigen::Vector3d& point, double margin_mm = 0.0) const;
};

/// True when `point` (camera frame, mm) lies in front of both devices and projects inside
/// the camera's and the projector's image, `margin_px` inside their borders (the projector may
/// be a pinhole or telecentric, Calibration::projector_lens).
bool InsideBothFields(const Calibration& calibration,
                      const Eigen::Vector3d& point,
                      double margin_px = 0.0);

/// The measuring volume of `calibration` (see the file comment). The lateral size is found by
/// bisection on the box's scale (to 1e-4 of it), testing points along its 12 edges (17 each,
/// so a distorted image border is followed). Throws InvalidArgumentError for an invalid
/// calibration or options and, with one line naming the cause, when the volume is empty:
/// "measuring volume is empty: the optical axes of camera and projector do not cross in front
/// of the camera (give near_mm and far_mm)" or "measuring volume is empty: the centre of the
/// depth range (0, 0, 350) mm is outside the camera's or the projector's field".
MeasuringVolume ComputeMeasuringVolume(const Calibration& calibration,
                                       const MeasuringVolumeOptions& options = {});

}  // namespace fringe
