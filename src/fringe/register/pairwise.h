// Pairwise rigid registration of two views (clouds or meshes in their own frames, mm):
// point-to-point and point-to-plane ICP with robust kernels and coloured ICP (Open3D's), a
// filtered point-to-plane variant (curvature at each source point, rejection of irrelevant
// points, normal compatibility, step-size convergence), each result
// with its fitness, inlier RMS and the covariance of the pose; and alignment from landmark
// pairs (Umeyama 1991).
#pragma once

#include "fringe/mesh/surface_mesh.h"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <span>
#include <string>
#include <string_view>

namespace fringe {

enum class IcpMethod {
  kPointToPoint,  ///< "point-to-point": Besl & McKay 1992.
  kPointToPlane,  ///< "point-to-plane": Chen & Medioni 1992; needs target normals.
  /// "colored": Park, Zhou & Koltun 2017 (Open3D): point-to-plane plus the photometric error
  /// of the target's colour gradient; needs colours on both views.
  kColored,
  /// "filtered": point-to-plane on selected pairs (FilteredIcpOptions): source points whose
  /// local surface variation (curvature) is high or that lie on the view's border are
  /// rejected, pairs whose normals disagree or whose residual is an outlier of the robust
  /// residual spread are rejected; converges when a step moves less than the step limits.
  kFiltered,
};
std::string_view IcpMethodName(IcpMethod method);
/// Throws InvalidArgumentError `unknown ICP method "x" (expected one of point-to-point,
/// point-to-plane, colored, filtered)`.
IcpMethod ParseIcpMethod(std::string_view name);

enum class RobustKernel {
  kNone,    ///< "none": least squares.
  kHuber,   ///< "huber"
  kCauchy,  ///< "cauchy"
  kTukey,   ///< "tukey": residuals beyond kernel_scale_mm get no weight.
};
std::string_view RobustKernelName(RobustKernel kernel);
RobustKernel ParseRobustKernel(std::string_view name);

/// Selection of points and pairs of IcpMethod::kFiltered.
struct FilteredIcpOptions {
  /// Neighbours of each source point for its normal and curvature, >= 5.
  int neighbors = 20;
  /// Source points whose surface variation λ₀/(λ₀ + λ₁ + λ₂) of the neighbours' covariance
  /// exceeds this are rejected: edges, silhouettes and noise, where normals are unreliable and
  /// the nearest target point is rarely the same surface point. In (0, 1/3]; 1/3 keeps all.
  double max_curvature = 0.05;
  /// Reject source vertices on the boundary of the source mesh (the view's silhouette and
  /// holes: their correspondents lie beyond the other view's border). Ignored for clouds.
  bool reject_border = true;
  /// A pair is rejected when the (moved) source normal and the target normal differ by more
  /// than this, degrees in (0, 180].
  double max_normal_angle_deg = 30.0;
  /// Measure each residual to a quadric fitted to the paired target point's `neighbors`
  /// nearest points instead of to its tangent plane. On a curved surface the tangent plane at
  /// the nearest sample lies off the surface by κd²/2 at the pair's tangential offset d, which
  /// biases two differently sampled views of a convex object towards each other; the quadric
  /// removes that to third order (multiview_test).
  bool quadric = true;
  /// Pairs whose point-to-plane residual exceeds this many robust σ (1.4826·median |r|) of
  /// the current pairs are rejected (Zhang 1994's adaptive gate); 0 = off, else >= 1.
  double rejection_sigmas = 3.0;
  /// Converged when a step rotates less than this (degrees) and translates less than
  /// min_translation_step_mm (both >= 0; the defaults move a point 300 mm away by 2e-5 mm, a
  /// float ulp there), or when the step is below a tenth of the pose's own standard deviation
  /// (σ²(JᵀJ)⁻¹ of the current pairs: smaller steps are the jitter of nearest-neighbour pairs).
  double min_rotation_step_deg = 3e-6;
  double min_translation_step_mm = 1e-5;
  bool IsValid(std::string* why) const;
};

struct IcpOptions {
  IcpMethod method = IcpMethod::kPointToPlane;
  /// Pairs further apart than this are not correspondences, mm; > 0. Set it to a few times
  /// the expected misalignment after the initial pose (and above the noise).
  double max_correspondence_mm = 2.0;
  int max_iterations = 60;  ///< >= 1 (per stage).
  /// After converging, register again this many times with the gate cut to max(gate/3, 3 ×
  /// the median pair distance) (stopping when that no longer shrinks it by 10 %): the pairs
  /// at the border of the overlap bias a curved surface at a wide gate. >= 0.
  int refinement_stages = 3;
  double relative_fitness = 1e-9;  ///< Open3D's convergence tests, >= 0.
  double relative_rmse = 1e-9;
  RobustKernel kernel = RobustKernel::kNone;
  double kernel_scale_mm = 0.1;  ///< the kernel's k, mm; > 0 (used when kernel != none).
  /// Below this fitness (correspondences / source points) the result is flagged unreliable
  /// (`Registration::reliable`, message); [0, 1].
  double min_fitness = 0.2;
  /// kColored: weight of the geometric term against the photometric one (Open3D's
  /// lambda_geometric), in [0, 1]; colours are in [0, 1].
  double color_lambda_geometric = 0.968;
  FilteredIcpOptions filtered;  ///< kFiltered.
  bool IsValid(std::string* why) const;
};

/// A rigid pose estimate: x_target = target_from_source · x_source.
struct Registration {
  Eigen::Isometry3d target_from_source = Eigen::Isometry3d::Identity();
  double fitness = 0.0;         ///< source points with a correspondence / source points.
  double inlier_rmse_mm = 0.0;  ///< RMS distance of the correspondences (point-to-point).
  long correspondences = 0;
  /// Covariance of the pose's 6 parameters (ωx, ωy, ωz in rad, tx, ty, tz in mm) of a small
  /// correction δ·target_from_source about the target frame's origin: σ²(JᵀJ)⁻¹ from the
  /// final correspondences, σ² their residual variance (point-to-plane residuals for that
  /// method, per-coordinate ones for point-to-point). It treats the target as exact (a
  /// reference model or a merged one): consistent with the observed errors for a noisy
  /// source (pairwise_test), about 2.6× optimistic in σ when the target is as noisy.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  /// JᵀJ of the same residuals (covariance = σ²·information⁻¹): what the pairs pin down,
  /// direction by direction (a surface that slides along one direction has a small
  /// eigenvalue there); the pose graph weighs the edge with it.
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Zero();
  bool reliable = false;     ///< fitness >= min_fitness and a well-conditioned covariance.
  std::string message;       ///< why not reliable; empty when it is.
  int iterations = 0;        ///< kFiltered: iterations run, all stages (others: 0).
  bool converged = false;    ///< kFiltered: the step limits were met before max_iterations.
  long selected_points = 0;  ///< kFiltered: source points kept by the curvature/border tests.
};

/// ICP of `source` onto `target` from `init` (target_from_source). Point-to-plane, coloured
/// and filtered ICP use the target's normals, estimating them (k = 30 nearest) when it has
/// none. Throws InvalidArgumentError on invalid options or meshes, "registration: coloured
/// ICP needs colours on both views (the source has none)", and "registration: no overlap: N
/// of M source points lie within max_correspondence_mm of the target at the initial pose"
/// when fewer than 6 correspondences remain.
Registration RegisterIcp(const SurfaceMesh& source,
                         const SurfaceMesh& target,
                         const Eigen::Isometry3d& init,
                         const IcpOptions& options = {});

/// The rigid pose (no scale) taking source landmarks onto target ones in the least-squares
/// sense (Umeyama 1991, Eigen::umeyama). Throws InvalidArgumentError for fewer than 3 pairs,
/// unequal counts, non-finite points, or collinear source or target landmarks. `rms_mm`
/// (optional): the RMS residual of the landmarks after alignment.
Eigen::Isometry3d AlignLandmarks(std::span<const Eigen::Vector3d> source,
                                 std::span<const Eigen::Vector3d> target,
                                 double* rms_mm = nullptr);

}  // namespace fringe
