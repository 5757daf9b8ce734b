// The positions of the VDI/VDE 2634-2 acceptance test in a measuring volume: the probing
// sphere, the ball bar and the flatness plate, each as the scene objects the virtual scanner
// renders.
//
// What the guideline asks (VDI/VDE 2634 Part 2, 2012), with L0 the volume's body diagonal:
//   probing sphere   diameter 0.1-0.2·L0, measured at >= 10 positions spread over the volume
//                    (form P_F and size P_S);
//   ball bar         two spheres whose centre distance is >= 0.3·L0, in 7 positions: the 4
//                    body diagonals and 3 further directions (sphere-spacing error SD);
//   plane            a flat plate whose length is >= 0.5·L0, in 6 positions (flatness F).
// The guideline's figures show the three further ball-bar directions and the six plate poses
// as sketches; the ones used here are stated at ProtocolOptions and in docs/acceptance.md.
#pragma once

#include "fringe/acceptance/volume.h"
#include "fringe/sim/scene.h"

#include <Eigen/Core>

#include <string>
#include <vector>

namespace fringe {

enum class ArtefactKind { kSphere, kBallBar, kPlane };
/// "sphere", "ball-bar" or "plane".
const char* ToString(ArtefactKind kind);

struct ProtocolOptions {
  /// Probing-sphere positions, [0, 100]. Default 10 (the guideline's minimum). Position 1 is
  /// the volume's centre, 2-9 its 8 corners (inset so the sphere stays inside), the rest a
  /// Halton sequence (bases 2, 3, 5) over the inset box.
  int sphere_positions = 10;
  /// Ball-bar positions, [0, 7]. Default 7: body diagonals 1-4 (from the near corners
  /// (-x, -y), (+x, -y), (-x, +y), (+x, +y) to the opposite far corner), then the diagonals of
  /// the three central sections: 5 in the mid-depth x-y section (from (-x, -y) to (+x, +y)),
  /// 6 in the x-z section (y = centre, from (-x, near) to (+x, far)), 7 in the y-z section
  /// (x = centre, from (-y, near) to (+y, far)). All pass through the volume's centre.
  int ball_bar_positions = 7;
  /// Plate positions, [0, 6]. Default 6: 1 facing the camera at mid depth with its length
  /// along x, 2 the same along y, 3-4 along the two diagonals of the x-z section, 5-6 along
  /// the two diagonals of the y-z section (the plate tilted through the volume's depth).
  int plane_positions = 6;

  /// Probing-sphere diameter / L0, [0.1, 0.2] (the guideline's range). Default 0.15.
  double sphere_diameter_fraction = 0.15;
  /// Ball-bar centre distance / L0, [0.3, 1]. Default 0.4 (the guideline asks >= 0.3; 0.4 still
  /// fits the y-z section of a volume as deep as half its height).
  double ball_bar_length_fraction = 0.4;
  /// Diameter of each ball-bar sphere / L0, (0, 0.2]. Default 0.1.
  double ball_bar_sphere_diameter_fraction = 0.1;
  /// Plate length / L0, [0.5, 1] (the guideline asks >= 0.5). Default 0.5.
  double plane_length_fraction = 0.5;
  /// Plate width / plate length, (0, 1]. Default 0.3.
  double plane_width_fraction = 0.3;
  /// Plate thickness / plate length, (0, 0.5]. Default 0.05.
  double plane_thickness_fraction = 0.05;
  /// Diffuse reflectance of the artefacts (matte, coated for optical measurement), (0, 1].
  double albedo = 0.8;

  /// Every count and fraction in its range and at least one position. On failure returns
  /// false and says why, naming the option ("sphere_positions, ball_bar_positions,
  /// plane_positions: all 0, at least one position is needed").
  bool IsValid(std::string* why) const;
};

/// One placement of an artefact in the volume, mm, in the frame of the volume (the camera
/// frame for a single-view test; the world frame for a multi-view one).
struct ArtefactPosition {
  ArtefactKind kind = ArtefactKind::kSphere;
  int number = 1;           ///< 1-based within its kind, the guideline's position number.
  std::string description;  ///< e.g. "body diagonal 2: (+x, -y, near) to (-x, +y, far)".
  /// Sphere: one centre; ball bar: the two sphere centres; plane: the centre of its front face.
  std::vector<Eigen::Vector3d> centers;
  double diameter_mm = 0.0;   ///< sphere and ball bar: the (calibrated) sphere diameter.
  double length_mm = 0.0;     ///< ball bar: calibrated centre distance; plane: plate length.
  double width_mm = 0.0;      ///< plane: plate width.
  double thickness_mm = 0.0;  ///< plane: plate thickness (behind the front face).
  Eigen::Vector3d normal = -Eigen::Vector3d::UnitZ();      ///< plane: front-face normal, unit.
  Eigen::Vector3d length_axis = Eigen::Vector3d::UnitX();  ///< plane: along its length, unit.

  /// Ball bar: unit direction from the first sphere centre to the second.
  Eigen::Vector3d Direction() const;
  /// The length that MPE formulas `a + L/K` use: sphere diameter, ball-bar length, plate length.
  double CharacteristicLengthMm() const;
  /// "sphere 3", "ball-bar 5", "plane 2".
  std::string Label() const;
  /// The artefact as scene objects: a sphere; two free spheres (no bar between them, whose
  /// points a real test would cut away); a box whose front face is the plate's.
  std::vector<Primitive> Primitives(double albedo = 0.8) const;
  /// The measured surface inside `volume`: each sphere whole, the plate's front face.
  bool InsideVolume(const MeasuringVolume& volume) const;
};

/// The positions of `options` in `volume`, spheres first, then ball bar, then plane. Throws
/// InvalidArgumentError for invalid options and when an artefact does not fit, naming it:
/// "ball-bar 7: does not fit in the 155 x 124 x 70 mm measuring volume (lower
/// ball_bar_length_fraction)".
std::vector<ArtefactPosition> MakeProtocol(const MeasuringVolume& volume,
                                           const ProtocolOptions& options = {});

}  // namespace fringe
