// Comparison of a reconstruction with the ground truth of a simulated scan: completeness,
// along-ray error statistics against the predicted noise, gross outliers, and VDI/VDE 2634-2
// style figures on the scene's analytic objects (probing error size P_S and form P_F on spheres,
// sphere-spacing error, flatness F on planes).
//
// Error convention: the error of a pixel is the signed distance along its camera ray,
// e = |X| - |X_true| (mm, positive = reconstructed point farther from the camera), over the
// pixels valid in both the reconstruction and the truth.
#pragma once

#include "fringe/geometry/camera.h"
#include "fringe/io/ground_truth.h"

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include <limits>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace fringe {

struct EvaluationOptions {
  /// |e| above this (mm) makes a pixel a gross outlier (DESIGN.md §4: 1 mm off the surface).
  double gross_outlier_mm = 1.0;
  /// Fraction of an object's points with the largest |residual| left out of the form figures
  /// (P_F, F) and of the refit that gives them: VDI/VDE 2634-2 allows 0.3 %. In [0, 0.5).
  double form_drop_fraction = 0.003;

  /// gross_outlier_mm finite and > 0, form_drop_fraction in [0, 0.5). On failure returns false
  /// and says why (naming the option).
  bool IsValid(std::string* why) const;
};

/// Figures of one analytic object of the truth; fields that do not apply to its kind are NaN.
struct ObjectFigures {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

  std::string name;      ///< TruthObject::name.
  std::string kind;      ///< "sphere", "plane", "box" (or whatever the truth says).
  int points = 0;        ///< valid reconstruction pixels whose truth object_id is this object.
  double rms_mm = kNaN;  ///< RMS along-ray error over those of them valid in the truth too.

  // Sphere (fit after dropping form_drop_fraction of the points with the largest |residual|).
  double nominal_radius_mm = kNaN;
  double fitted_radius_mm = kNaN;
  double size_error_mm = kNaN;  ///< P_S = fitted diameter - nominal diameter.
  /// Standard uncertainty of P_S from the fit (2·σ_r, fit covariance): |P_S| within 3 of
  /// these is zero within the noise.
  double size_error_sigma_mm = kNaN;
  double form_error_mm = kNaN;  ///< P_F = range (max - min) of the kept radial residuals.
  Eigen::Vector3d fitted_center = Eigen::Vector3d::Constant(kNaN);  ///< mm, camera frame.
  double center_error_mm = kNaN;  ///< |fitted centre - nominal centre|.
  /// Covariance of the fitted centre, mm² (NaN when not fitted).
  Eigen::Matrix3d center_covariance = Eigen::Matrix3d::Constant(kNaN);
  bool fit_converged = false;  ///< the sphere fit converged (spheres only).

  // Plane (fit after dropping form_drop_fraction of the points with the largest |distance|).
  double flatness_mm = kNaN;  ///< F = range (max - min) of the kept signed plane distances.
  Eigen::Vector3d fitted_normal = Eigen::Vector3d::Constant(kNaN);  ///< unit, towards camera.
  double normal_error_rad = kNaN;  ///< angle between the fitted and nominal normal lines.

  // Sphere and plane.
  double fit_rms_mm = kNaN;  ///< RMS residual of the final (refitted) sphere or plane.
  int fit_points = 0;        ///< points in the final fit (points minus those dropped).
};

struct EvaluationReport {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

  long lit_visible_pixels = 0;    ///< truth pixels lit and visible with a finite truth point.
  long reconstructed_pixels = 0;  ///< of them, valid in the reconstruction.
  long spurious_pixels = 0;       ///< valid in the reconstruction where the truth has no lit
                                  ///< visible surface.
  double completeness = kNaN;     ///< reconstructed_pixels / lit_visible_pixels.

  // Along-ray error e = |X| - |X_true| over the reconstructed pixels (NaN when there are none).
  double rms_mm = kNaN;       ///< sqrt(mean e²) over every such pixel, outliers included.
  double bias_mm = kNaN;      ///< mean e.
  double mean_abs_mm = kNaN;  ///< mean |e|.
  double max_abs_mm = kNaN;   ///< max |e|.

  double gross_outlier_threshold_mm = 1.0;  ///< EvaluationOptions::gross_outlier_mm used.
  long gross_outliers = 0;  ///< reconstructed pixels with |e| > threshold, plus spurious pixels.
  double gross_outlier_fraction = kNaN;  ///< gross_outliers / (reconstructed + spurious pixels),
                                         ///< i.e. of all points the reconstruction output.

  // With a predicted σ map: over the reconstructed pixels whose σ is finite (the others are left
  // out of both), predicted_rms_mm = sqrt(mean σ²), rms_over_predicted = sqrt(mean e²) / it.
  long predicted_pixels = 0;
  double predicted_rms_mm = kNaN;
  double rms_over_predicted = kNaN;

  std::vector<ObjectFigures> objects;  ///< one per TruthObject, in the truth's order.
  /// For each pair (i < j) of spheres, "name_i-name_j" and the sphere-spacing error (mm):
  /// fitted centre distance - nominal centre distance (NaN when either fit failed).
  std::vector<std::pair<std::string, double>> sphere_spacing_errors;
  /// Standard uncertainty of each spacing error from the two fits' centre covariances
  /// (sqrt(uᵀ(Σ_i + Σ_j)u), u the unit vector between the centres), same order.
  std::vector<double> sphere_spacing_sigmas_mm;

  /// Every figure under a key carrying its unit ("rms_mm", "completeness", ...); NaN -> null.
  /// Format tag "fringe-evaluation/1".
  nlohmann::json ToJson() const;
  /// A few human-readable lines for the terminal.
  std::string BriefReport() const;
};

/// Compares a reconstruction with `truth` (DESIGN.md §4 figures).
///   xyz                 H×W CV_32FC3, mm, camera frame; a pixel with a non-finite coordinate is
///                       invalid.
///   valid               H×W CV_8UC1, non-zero = valid; empty = every finite pixel is valid.
///   truth               xyz and lit_visible H×W; object_id H×W (may be empty only when
///                       truth.objects is empty). Other maps are not used.
///   predicted_sigma_mm  H×W CV_32FC1, predicted std of the along-ray error per pixel, mm;
///                       empty = no prediction.
/// Per-object figures use the points of the pixels valid in the reconstruction whose truth
/// object_id is i+1. An object with too few or degenerate points gets NaN figures.
/// Throws InvalidArgumentError on a wrong type, a size mismatch (naming both sizes) or invalid
/// options.
EvaluationReport Evaluate(const cv::Mat& xyz,
                          const cv::Mat& valid,
                          const GroundTruth& truth,
                          const cv::Mat& predicted_sigma_mm = {},
                          const EvaluationOptions& options = {});

/// Per-pixel signed along-ray error |X| - |X_true| (H×W, mm) for pictures; NaN where the pixel
/// is not valid in both the reconstruction and the truth. Inputs and errors as Evaluate.
cv::Mat_<float> ErrorMap(const cv::Mat& xyz, const cv::Mat& valid, const GroundTruth& truth);

/// Re-organizes an unorganized cloud (#P, mm, camera frame) onto the camera grid: each finite
/// point with Z > 0 goes to pixel round(camera.Project(point)); where several land on one pixel
/// the nearest to the camera centre is kept. Pixels that get no point are NaN. Returns
/// camera.height × camera.width. Throws InvalidArgumentError when the camera is not valid.
cv::Mat_<cv::Vec3f> OrganizeCloud(std::span<const cv::Vec3f> points, const PinholeModel& camera);

}  // namespace fringe
