// Dental arches for the intraoral scanner: the 14 crowns of an upper or a lower jaw placed
// along a realistic arch form, the gingiva (and the palate) around them, seeded variation,
// missing teeth and crown preparations; the optical properties of the mouth; the two jaws in
// occlusion (docs/simulation.md, "Dental arches").
//
// Jaw frame (mm): origin at the midpoint between the central incisors' incisal-edge
// mid-points; +y anterior (the incisors at y ≈ 0, the second molars at y ≈ −40); +z
// occlusal, out of the crowns towards the opposing jaw (the crowns of BOTH jaws point +z in
// their own frames); x = y × z, which is the patient's right for the lower jaw and the
// patient's left for the upper jaw. OcclusionPose turns the upper jaw over onto the lower.
//
// Tooth frame (DentalTooth::jaw_from_tooth): origin at the centre of the crown's cervical
// line (the cemento-enamel junction), +z along the long axis towards the incisal edge or
// cusps, +y buccal (labial), x = y × z; the crown's mesio-distal width lies along x, its
// bucco-lingual width along y, its height along z from 0.
//
// Teeth are numbered FDI: quadrant 1 upper right, 2 upper left, 3 lower left, 4 lower right;
// within a quadrant 1 central incisor … 7 second molar from the midline. Third molars
// (x8) are never generated.
#pragma once

#include "fringe/sim/mesh.h"
#include "fringe/sim/scene.h"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace fringe {

enum class Jaw { kUpper, kLower };

/// "upper" or "lower".
std::string_view JawName(Jaw jaw);
/// Inverse of JawName. Throws InvalidArgumentError `unknown jaw "x" (expected upper or lower)`.
Jaw ParseJaw(std::string_view name);

/// The 14 FDI numbers of `jaw` in arch order, from the patient's right second molar to the
/// left one: upper 17 … 11, 21 … 27; lower 47 … 41, 31 … 37.
std::vector<int> JawTeeth(Jaw jaw);
/// True when `fdi` is one of the 14 generated teeth of `jaw`.
bool IsToothOf(Jaw jaw, int fdi);

/// Crown dimensions, mm.
struct CrownSize {
  double mesio_distal_mm = 0.0;   ///< widest, at the contact areas.
  double bucco_lingual_mm = 0.0;  ///< widest, at the buccal and lingual heights of contour.
  double height_mm = 0.0;         ///< cervical line → incisal edge or highest cusp tip.
};

/// The textbook crown size of a generated tooth (Wheeler's dental anatomy): upper central
/// incisor 8.5 / 7.0 / 10.5 (mesio-distal / bucco-lingual / height), lateral 6.5 / 6.0 / 9.0,
/// canine 7.5 / 8.0 / 10.0, first premolar 7.0 / 9.0 / 8.5, second 6.5 / 9.0 / 7.5, first molar
/// 10.0 / 11.0 / 7.5, second 9.0 / 11.0 / 7.0; lower 5.0 / 6.0 / 9.0, 5.5 / 6.0 / 9.5,
/// 7.0 / 7.5 / 11.0, 7.0 / 7.5 / 8.5, 7.0 / 8.0 / 8.0, 11.0 / 10.5 / 7.5, 10.5 / 10.0 / 7.0.
/// Throws InvalidArgumentError for a number that is not one of the 28 generated teeth.
CrownSize NominalCrownSize(int fdi);

/// "central incisor", "lateral incisor", "canine", "first premolar", "second premolar",
/// "first molar" or "second molar". Throws InvalidArgumentError like NominalCrownSize.
std::string_view ToothKindName(int fdi);

/// How MakeDentalArch builds an arch. Every random choice is drawn from `seed`.
struct DentalArchOptions {
  Jaw jaw = Jaw::kUpper;
  uint64_t seed = 1;  ///< same seed (and options), bit-identical arch.
  /// Relative σ of each tooth's three crown dimensions about NominalCrownSize, in [0, 0.3);
  /// draws are clipped at ±3σ.
  double size_variation = 0.04;
  /// σ of each tooth's placement off the ideal arch, buccal-lingual and vertical, mm, in
  /// [0, 0.5] (along the arch the teeth stay in contact).
  double position_variation_mm = 0.15;
  /// σ of each tooth's small rotations about its long axis, its mesio-distal axis (torque)
  /// and its bucco-lingual axis (tip), degrees, in [0, 10].
  double rotation_variation_deg = 2.0;
  /// Teeth left out (FDI numbers of `jaw`, e.g. 16): a gap over the edentulous ridge; their
  /// neighbours keep their places.
  std::vector<int> missing;
  /// Teeth turned into crown preparations (FDI numbers of `jaw`, not missing): a stump
  /// tapered by `preparation_taper_deg` per side above a chamfer margin
  /// `preparation_chamfer_mm` deep, `preparation_margin_mm` above the cervical line, its top
  /// `preparation_reduction_mm` below the original crown height (incisors and canines
  /// 2/3 of it).
  std::vector<int> preparations;
  double preparation_taper_deg = 6.0;     ///< in [0, 20].
  double preparation_chamfer_mm = 1.0;    ///< in [0.2, 2]; at most 35 % of the half-width.
  double preparation_margin_mm = 1.0;     ///< above the cervical line, in [0, 3].
  double preparation_reduction_mm = 3.0;  ///< in [1, 5]; ≈ 1.5–2 mm below the fossae.
  /// Upper jaw: close the arch with a palate vault joining the lingual gingiva (ignored for
  /// the lower jaw, whose gingiva is open lingually).
  bool palate = true;
  /// Depth of the palate vault: from the occlusal plane (z = 0) to its deepest point, mm, in
  /// [8, 30].
  double palate_depth_mm = 17.0;
  /// Neighbouring crowns are placed this far apart at their contact areas, mm, in [0, 0.1].
  double contact_gap_mm = 0.02;
  /// Target edge length of the crown meshes, mm, in [0.02, 1] (the buried root stump uses
  /// 3×): ≈ 1.0–1.15 M triangles for a jaw at 0.08 mm, ∝ 1/resolution².
  double resolution_mm = 0.08;
  /// Target edge length of the gingiva and palate, mm, in [0.02, 2] (a smooth surface).
  double gingiva_resolution_mm = 0.25;

  /// All fields in range, teeth of `jaw`, each listed once, no preparation of a missing
  /// tooth. On failure returns false and says why, naming the field, e.g.
  /// "missing: 19 is not a tooth of the upper jaw (11-17, 21-27)",
  /// "preparations: 26 is listed twice", "preparations: 26 is missing",
  /// "size_variation: must be in [0, 0.3) (got 0.5)".
  bool IsValid(std::string* why) const;
};

struct DentalTooth {
  int fdi = 0;
  /// "central incisor", "lateral incisor", "canine", "first premolar", "second premolar",
  /// "first molar" or "second molar".
  std::string kind;
  bool prepared = false;  ///< a crown preparation (stump) instead of the crown.
  /// Jaw frame, closed (every edge shared by two triangles), counter-clockwise seen from
  /// outside, vertex normals. The crown and a root stump 2 mm deep below its cervical line;
  /// the lower part is buried in the gingiva.
  TriangleMesh mesh;
  Eigen::Isometry3d jaw_from_tooth = Eigen::Isometry3d::Identity();  ///< see the header.
  CrownSize size;  ///< this tooth's crown (drawn about the nominal size; before preparation).
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< crown centre, jaw frame, mm.
  /// Jaw frame, on the surface: incisors the incisal-edge mid-point; canine its cusp; premolars
  /// buccal, lingual; molars mesio-buccal, disto-buccal, (lower first molar: distal,)
  /// mesio-lingual, disto-lingual. Empty for a preparation.
  std::vector<Eigen::Vector3d> cusp_tips;
  /// The landmark for cross-arch distances, jaw frame: molars and premolars the
  /// mesio-buccal (buccal) cusp tip, canines the cusp tip, incisors the incisal-edge mid-point;
  /// a preparation the centre of its top.
  Eigen::Vector3d reference_point = Eigen::Vector3d::Zero();
};

struct DentalArch {
  Jaw jaw = Jaw::kUpper;
  /// The teeth present, in arch order from the patient's right second molar to the left one.
  std::vector<DentalTooth> teeth;
  /// The gingiva: a rounded ridge along the arch that the crowns emerge from, open at its
  /// base (and behind the palate); for the upper jaw with a palate, the vault between the
  /// lingual sides. Jaw frame, vertex normals, facing the mouth.
  TriangleMesh gingiva;
  /// A polyline along the occlusal centre line of the crowns (gaps included), from the
  /// right second molar to the left one, ≈ 0.5 mm spacing, jaw frame (scan paths follow it).
  std::vector<Eigen::Vector3d> arch_curve;

  /// The tooth numbered `fdi`, or nullptr when it is missing.
  const DentalTooth* Find(int fdi) const;
  /// All surfaces as one mesh (the teeth in order, then the gingiva) with, when
  /// `triangle_labels` is not null, one label per triangle: the FDI number, 0 = gingiva.
  TriangleMesh Combined(std::vector<int>* triangle_labels = nullptr) const;
};

/// Generates an arch (jaw frame). Throws InvalidArgumentError for invalid options.
DentalArch MakeDentalArch(const DentalArchOptions& options = {});

/// Optical properties of the mouth that matter for an intraoral scanner (Primitive's
/// surface model, scene.h): enamel is bright and glossy and scatters light below its
/// surface; the gingiva is darker, redder and matte.
struct DentalOptics {
  double enamel_albedo = 0.85;               ///< in [0, 1].
  double enamel_specular = 0.25;             ///< >= 0.
  double enamel_shininess = 80.0;            ///< > 0.
  double enamel_subsurface_fraction = 0.0;   ///< in [0, 1] (0 = opaque).
  double enamel_subsurface_sigma_mm = 0.1;   ///< >= 0.
  double gingiva_albedo = 0.45;              ///< in [0, 1].
  double gingiva_specular = 0.08;            ///< >= 0.
  double gingiva_shininess = 20.0;           ///< > 0.
  double gingiva_subsurface_fraction = 0.0;  ///< in [0, 1].
  double gingiva_subsurface_sigma_mm = 0.3;  ///< >= 0.
  /// Every field in range; names the field on failure ("enamel_albedo: must be in [0, 1]
  /// (got 1.5)").
  bool IsValid(std::string* why) const;
};

/// Appends the arch to `scene`: one mesh object per tooth, named "tooth_16" …, in arch
/// order, then the gingiva ("gingiva"), each placed by scene_from_jaw (scene frame = camera
/// frame) with the enamel or gingiva properties of `optics`. The meshes are copied. Throws
/// InvalidArgumentError for invalid optics or a null scene.
void AddDentalArch(const DentalArch& arch,
                   const Eigen::Isometry3d& scene_from_jaw,
                   const DentalOptics& optics,
                   Scene* scene);

/// The pose of the upper jaw in the lower jaw's frame (lower_from_upper) in centric
/// occlusion: the upper jaw turned 180° about y over the lower, midlines aligned (x = 0),
/// Class I molars (the upper first molars' mesio-buccal cusp tips over the lower first
/// molars' buccal grooves, averaged over the sides with both natural first molars; without
/// any, the upper incisal edges 3.3 mm in front of the lower ones, what Class I gives the
/// nominal arches), then lowered along z onto the lower crowns until they touch (tested on a
/// 0.1 mm grid, no penetration there). The upper buccal cusps then lie outside the lower
/// ones, the molars interdigitate and the incisors overlap ≈ 2 mm horizontally and
/// vertically. Throws InvalidArgumentError unless `upper` is an upper and `lower` a lower
/// jaw, or when either has no tooth.
Eigen::Isometry3d OcclusionPose(const DentalArch& upper, const DentalArch& lower);

}  // namespace fringe
