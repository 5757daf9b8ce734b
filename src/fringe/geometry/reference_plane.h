// Reference-plane phase-to-height models (docs/calibration.md derives every formula).
//
// Frame: the reference plane is z = 0 with z pointing up towards the camera and x along the
// direction the fringes code (the baseline), millimetres. Fringes on the reference plane are
// linear in x: Φ_ref(Q) = 2π·f0·Q_x + φ0. A camera pixel sees the reference point Q on the
// plane and, on an object, the point P = Q + s·(C - Q) on the same ray (C the camera centre),
// at height h = s·C_z. The phase at P is that of the reference point X' where the fringe
// surface through P meets the plane, so ΔΦ = Φ(P) - Φ_ref(Q) = 2π·f0·(X'(P) - Q_x) = 2π·f0·ΔX:
//   perspective (projector centre S):  X' = S_x + (P_x - S_x)·S_z/(S_z - P_z)
//       ⇒ s = ΔX·S_z / ((C_x - Q_x)·S_z + C_z·(Q_x - S_x + ΔX))
//   collimated (light direction d, d_z < 0):  X' = P_x - P_z·d_x/d_z
//       ⇒ s = ΔX / (C_x - Q_x - C_z·d_x/d_z)
// The four system cases are {camera axis along the plane normal (aligned) or not} ×
// {perspective or collimated illumination}; the formulas above are exact in all four. The
// classical models drop the pixel dependence: perspective h = L·ΔX/(ΔX - D) (exact only when
// S_z = C_z) and collimated h = ΔX/tanθ, tanθ = -d_x/d_z, whose relative error
// (C_x - Q_x)/(C_z·tanθ) grows linearly across the field: the tilt of the uncorrected
// collimated model.
#pragma once

#include "fringe/geometry/camera.h"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace fringe {

enum class Illumination { kPerspective, kCollimated };
const char* ToString(Illumination illumination);  ///< "perspective", "collimated".
Illumination ParseIllumination(const std::string& name);

/// The four system cases of a reference-plane scanner.
enum class ReferencePlaneCase {
  kAlignedPerspective = 1,  ///< Case 1: camera axis along the plane normal, projector centre.
  kAlignedCollimated = 2,   ///< Case 2: aligned camera, collimated (telecentric) grating.
  kTiltedPerspective = 3,   ///< Case 3: camera axis inclined, projector centre.
  kTiltedCollimated = 4,    ///< Case 4: camera axis inclined, collimated grating.
};

/// Geometry of a reference-plane system (frame above).
struct ReferencePlaneGeometry {
  /// Camera intrinsics (width, height, K, distortion) as PinholeModel.
  PinholeModel camera;
  /// plane_from_camera rotation: X_plane = R·X_cam + camera_center.
  Eigen::Matrix3d R = Eigen::Vector3d(1, -1, -1).asDiagonal();
  Eigen::Vector3d camera_center = Eigen::Vector3d(0, 0, 200);  ///< C, mm, C_z > 0.
  Illumination illumination = Illumination::kPerspective;
  Eigen::Vector3d projector_center = Eigen::Vector3d(30, 0, 200);  ///< S (perspective), S_z > 0.
  /// d (collimated): direction the light travels, d_z < 0, d_x != 0.
  Eigen::Vector3d light_direction = Eigen::Vector3d(-0.15, 0, -1);
  double fringe_frequency_per_mm = 1.0;  ///< f0 on the reference plane, periods per mm, > 0.

  bool IsValid(std::string* why) const;
  /// Case 1-4: the camera is aligned when its axis is within `aligned_tolerance_deg` of -z.
  ReferencePlaneCase Case(double aligned_tolerance_deg = 0.01) const;
  /// Reference point Q (x, y on z = 0, mm) of a pixel; NaN when its ray misses the plane.
  Eigen::Vector2d ReferencePoint(const Eigen::Vector2d& pixel) const;
  /// Phase 2π·f0·X'(P) of a 3-D point P (plane frame) minus 2π·f0·0: the forward model.
  double PhaseOfPoint(const Eigen::Vector3d& point) const;
};

/// Which phase-to-height formula.
enum class HeightModel {
  kExact,      ///< the per-case model above (corrects the collimated tilt).
  kClassical,  ///< h = L·ΔX/(ΔX - D) (perspective) or ΔX/tanθ (collimated).
};

struct ReferencePlaneHeight {
  cv::Mat_<float> height;   ///< H×W, mm above the reference plane; NaN where invalid.
  cv::Mat_<cv::Vec3f> xyz;  ///< H×W, plane frame, mm; NaN where invalid.
  cv::Mat_<uint8_t> valid;  ///< H×W 0/1.
};

/// Reference points of every camera pixel: H×W CV_32FC2 (Q_x, Q_y mm); NaN where the ray
/// misses the plane (parallel or behind the camera).
cv::Mat_<cv::Vec2f> ReferencePlanePoints(const ReferencePlaneGeometry& geometry);

/// Height and point of every pixel from ΔΦ = Φ_object - Φ_reference (H×W radians, NaN =
/// invalid; `valid` 0/1 or empty). Invalid where the formula's denominator vanishes or the
/// point falls behind the camera. Throws InvalidArgumentError on an invalid geometry or sizes.
ReferencePlaneHeight HeightFromPhase(const ReferencePlaneGeometry& geometry,
                                     const cv::Mat_<float>& delta_phase,
                                     const cv::Mat_<uint8_t>& valid = {},
                                     HeightModel model = HeightModel::kExact);
/// Per-frame form: `reference_points` from ReferencePlanePoints(geometry) computed once;
/// writes into `out`'s buffers (allocated only when sized wrong), no other allocation.
void HeightFromPhase(const ReferencePlaneGeometry& geometry,
                     const cv::Mat_<cv::Vec2f>& reference_points,
                     const cv::Mat_<float>& delta_phase,
                     const cv::Mat_<uint8_t>& valid,
                     HeightModel model,
                     ReferencePlaneHeight* out);

// ---- Phase-height calibration from planes ---------------------------------------------------

/// Per-pixel phase-height polynomial h = a·ΔΦ² + b·ΔΦ + c (linear: a = c = 0, h = K·ΔΦ, K = b).
struct PhaseHeightMaps {
  int degree = 1;           ///< 1 (Z = K·ΔΦ) or 2 (quadratic).
  cv::Mat_<float> a, b, c;  ///< H×W each; NaN where not fitted.
};

/// Fits the per-pixel polynomial from ΔΦ maps of flat planes at known heights (heights_mm[i]
/// for delta_phases[i], H×W, NaN = invalid): least squares per pixel over the planes valid there
/// (degree 1 needs >= 1 plane with ΔΦ != 0, degree 2 >= 3 planes). InvalidArgumentError on
/// sizes, counts or degree.
PhaseHeightMaps FitPhaseHeight(std::span<const cv::Mat_<float>> delta_phases,
                               std::span<const double> heights_mm,
                               int degree);
/// h of every pixel (H×W mm, NaN where the map or ΔΦ is NaN).
cv::Mat_<float> ApplyPhaseHeight(const PhaseHeightMaps& maps, const cv::Mat_<float>& delta_phase);

/// One inclined plane, linear phase-to-height: ΔΦ = h·(p0 + p1·Q_x + p2·Q_y) [+ p3·h²]. The
/// collimated case is exactly linear (p3 = 0); perspective adds the h² term. The plane's height
/// at each pixel comes from a calibrated camera (InclinedPlaneHeights).
struct InclinedPlaneFit {
  Eigen::Vector4d p = Eigen::Vector4d::Zero();  ///< p0, p1 (1/mm), p2 (1/mm), p3 (1/mm).
  bool quadratic = false;
  long pixels = 0;
  double rms_rad = NAN;  ///< fit residual.
};

/// Heights above the reference plane (H×W mm) of the plane through `point` with `normal`
/// (plane frame) at every pixel of the calibrated camera; NaN where the ray misses it.
cv::Mat_<float> InclinedPlaneHeights(const ReferencePlaneGeometry& geometry,
                                     const Eigen::Vector3d& point,
                                     const Eigen::Vector3d& normal);

/// Least-squares fit over the pixels where all inputs are finite (and `valid`, if given).
/// InvalidArgumentError on size mismatch or fewer than 10 pixels.
InclinedPlaneFit FitInclinedPlane(const cv::Mat_<float>& delta_phase,
                                  const cv::Mat_<float>& plane_height_mm,
                                  const cv::Mat_<cv::Vec2f>& reference_points,
                                  bool quadratic = false,
                                  const cv::Mat_<uint8_t>& valid = {});
/// h from ΔΦ with a fit (the root of p3·h² + g·h - ΔΦ = 0 nearest 0, g = p0 + p1·Q_x + p2·Q_y).
cv::Mat_<float> ApplyInclinedPlane(const InclinedPlaneFit& fit,
                                   const cv::Mat_<float>& delta_phase,
                                   const cv::Mat_<cv::Vec2f>& reference_points);

// ---- Carrier removal ------------------------------------------------------------------------

enum class CarrierRemoval {
  kReferenceSubtraction,  ///< ΔΦ = Φ - Φ_ref (a measured reference-plane phase).
  kPlaneFit,       ///< Φ minus the plane a + b·x + c·y fitted (least squares) over fit_mask.
  kAverageSlope,   ///< Φ minus the mean phase slope along x and y (and the mean).
  kSpectrumShift,  ///< e^{iΦ} shifted to DC by the spectrum peak (FFT, sub-bin), wrapped.
  kPolynomial,     ///< P-PMP: Φ minus a second-order polynomial in (x, y) fitted over fit_mask.
};
const char* ToString(CarrierRemoval method);
CarrierRemoval ParseCarrierRemoval(const std::string& name);

/// ΔΦ (H×W radians, NaN where invalid) from the object phase `phase` (absolute/unwrapped for
/// every method but kSpectrumShift, which takes any, wrapped or not, and returns wrapped ΔΦ).
/// `reference` is needed by kReferenceSubtraction; `fit_mask` (0/1, empty = every finite pixel)
/// selects the carrier-only pixels the fits use (e.g. the bare reference plane around an
/// object). InvalidArgumentError on a missing reference, size mismatch, or too few pixels.
cv::Mat_<float> RemoveCarrier(const cv::Mat_<float>& phase,
                              CarrierRemoval method,
                              const cv::Mat_<float>& reference = {},
                              const cv::Mat_<uint8_t>& fit_mask = {});

}  // namespace fringe
