// The VDI/VDE 2634-2 figures of one artefact position from measured points alone (no ground
// truth): the artefact's points are cut out geometrically around its nominal (calibrated)
// pose, and the fits of eval/ give the figures:
//   P_F  probing error form: range of the radial residuals of the least-squares sphere;
//   P_S  probing error size: fitted - calibrated diameter;
//   SD   sphere-spacing error: distance of the two fitted centres - calibrated distance;
//   F    flatness measurement error: range of the signed distances from the fitted plane;
// each form figure after dropping form_drop_fraction (0.3 %) of the points with the largest
// residual and refitting (eval/evaluate.h, EvaluationOptions).
//
// Maximum permissible errors are `a + L/K` (mm) with L the artefact's characteristic length
// (ArtefactPosition::CharacteristicLengthMm); K = infinity gives a constant MPE.
#pragma once

#include "fringe/acceptance/protocol.h"
#include "fringe/eval/evaluate.h"

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <limits>
#include <span>
#include <string>
#include <vector>

namespace fringe {

struct FigureOptions {
  /// Sphere: the points within this multiple of the nominal radius from the nominal centre
  /// are the sphere's, (1, 3]. Default 1.25: room for a placement a quarter radius off.
  double sphere_search_factor = 1.25;
  /// Plate: the points within this distance of the nominal front-face plane are the plate's,
  /// mm, >= 0; 0 (default) = 2 % of the plate length (2.1 mm for the built-in rig).
  double plane_search_mm = 0.0;
  /// Plate: a band of this fraction of the width along each edge of the front face is left
  /// out (the edges and the sides behind them), [0, 0.5). Default 0.05.
  double plane_edge_margin_fraction = 0.05;
  /// form_drop_fraction (the guideline's 0.3 %) and the fit settings, reused whole.
  EvaluationOptions evaluation;

  /// Each option in its range, evaluation valid. On failure returns false and says why.
  bool IsValid(std::string* why) const;
};

/// The figures of one position; those that do not apply to its kind are NaN.
struct PositionFigures {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

  int points = 0;             ///< points segmented as the artefact's (all spheres together).
  double form_mm = kNaN;      ///< sphere: P_F.
  double size_mm = kNaN;      ///< sphere: P_S.
  double spacing_mm = kNaN;   ///< ball bar: SD.
  double flatness_mm = kNaN;  ///< plane: F.
  /// Standard uncertainty of P_S or SD from the fits' covariances (eval's sigmas), mm.
  double sigma_mm = kNaN;
  double fit_rms_mm = kNaN;  ///< RMS residual of the (last) fit, mm.
  /// Per sphere (1 or 2): fitted centre, fitted diameter and that sphere's P_F / P_S; the
  /// ball bar's spheres are reported here but only SD enters its verdict.
  std::vector<Eigen::Vector3d> fitted_centers;
  std::vector<double> sphere_form_mm, sphere_size_mm;
  Eigen::Vector3d fitted_normal = Eigen::Vector3d::Constant(kNaN);  ///< plane.

  /// The figure of the position's kind: P_S (sphere), SD (ball bar), F (plane).
  double Main(ArtefactKind kind) const;
  nlohmann::json ToJson() const;
};

/// Indices of the `points` (#P, mm, frame of the position) that belong to the artefact at
/// `position`, by the rules of FigureOptions. Non-finite points are skipped.
std::vector<int> SegmentArtefact(const ArtefactPosition& position,
                                 std::span<const Eigen::Vector3d> points,
                                 const FigureOptions& options = {});

/// The figures of `position` from `points` (#P, mm, same frame), segmented by SegmentArtefact:
/// the calibrated artefact stands in for the ground truth of eval's Evaluate, whose sphere
/// and plane figures (with the 0.3 % drop rule) are used as they are. Too few points for a
/// fit (4 per sphere, 3 for a plane) leave the figures NaN. Throws InvalidArgumentError for
/// invalid options.
PositionFigures MeasureArtefact(const ArtefactPosition& position,
                                std::span<const Eigen::Vector3d> points,
                                const FigureOptions& options = {});

/// A maximum permissible error a + L/K, mm.
struct MpeLimit {
  double a_mm = std::numeric_limits<double>::quiet_NaN();  ///< NaN = not given.
  double k = std::numeric_limits<double>::infinity();      ///< > 0; infinity = constant.

  bool Given() const { return std::isfinite(a_mm); }
  /// a + L/K for the characteristic length L, mm (NaN when not given).
  double At(double length_mm) const;
  /// "0.05" or "0.03 + L/5000" (mm); "-" when not given.
  std::string ToString() const;
  nlohmann::json ToJson() const;
};

/// Parses "0.05", "0.03+L/5000" or "0.03 + L / 5000" (mm; spaces free). Throws
/// InvalidArgumentError naming `what`: "--mpe-sd: expected A or A+L/K with A >= 0 and K > 0
/// (mm), got \"x\"".
MpeLimit ParseMpeLimit(const std::string& text, const std::string& what);
/// From JSON: a number (a), a string as ParseMpeLimit, or {"a": A, "K": K}; null = not given.
MpeLimit MpeLimitFromJson(const nlohmann::json& json, const std::string& what);

/// The maximum permissible errors of the acceptance test; any of them may be absent.
struct MaximumPermissibleErrors {
  MpeLimit form;      ///< P_F.
  MpeLimit size;      ///< |P_S|.
  MpeLimit spacing;   ///< |SD|.
  MpeLimit flatness;  ///< F.

  /// Every given limit with a finite a >= 0 and K > 0 (K may be infinite). On failure returns
  /// false and says why, naming the figure ("P_S: a must be finite and >= 0 (got -0.01)").
  bool IsValid(std::string* why) const;
  nlohmann::json ToJson() const;
  /// The "mpe_mm" object: {"P_F": 0.05, "SD": "0.03 + L/5000", ...}; missing keys = not given.
  /// Throws InvalidArgumentError naming the key for an unknown key or a bad value.
  static MaximumPermissibleErrors FromJson(const nlohmann::json& json);
};

/// A figure against its limit: "pass", "fail", or "no-mpe" when none is given; a NaN figure
/// (no fit) fails when a limit is given.
struct Verdict {
  double value = std::numeric_limits<double>::quiet_NaN();  ///< |P_S|, P_F, |SD| or F, mm.
  double limit_mm = std::numeric_limits<double>::quiet_NaN();
  bool given = false;
  bool pass = true;
  const char* Text() const { return !given ? "no-mpe" : (pass ? "pass" : "fail"); }
};
/// `value` (its magnitude is compared) against `limit` at `length_mm`.
Verdict Judge(double value, const MpeLimit& limit, double length_mm);

}  // namespace fringe
