// Pairwise rigid registration of two views (clouds or meshes in their own frames, mm):
// point-to-point and point-to-plane ICP with robust kernels (Open3D's ICP), each result with
// its fitness, inlier RMS and the covariance of the pose; and alignment from landmark pairs
// (Umeyama 1991).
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
};
std::string_view IcpMethodName(IcpMethod method);
/// Throws InvalidArgumentError `unknown ICP method "x" (expected one of point-to-point,
/// point-to-plane)`.
IcpMethod ParseIcpMethod(std::string_view name);

enum class RobustKernel {
  kNone,    ///< "none": least squares.
  kHuber,   ///< "huber"
  kCauchy,  ///< "cauchy"
  kTukey,   ///< "tukey": residuals beyond kernel_scale_mm get no weight.
};
std::string_view RobustKernelName(RobustKernel kernel);
RobustKernel ParseRobustKernel(std::string_view name);

struct IcpOptions {
  IcpMethod method = IcpMethod::kPointToPlane;
  /// Pairs further apart than this are not correspondences, mm; > 0. Set it to a few times
  /// the expected misalignment after the initial pose (and above the noise).
  double max_correspondence_mm = 2.0;
  int max_iterations = 60;         ///< >= 1.
  double relative_fitness = 1e-9;  ///< Open3D's convergence tests, >= 0.
  double relative_rmse = 1e-9;
  RobustKernel kernel = RobustKernel::kNone;
  double kernel_scale_mm = 0.1;  ///< the kernel's k, mm; > 0 (used when kernel != none).
  /// Below this fitness (correspondences / source points) the result is flagged unreliable
  /// (`Registration::reliable`, message); [0, 1].
  double min_fitness = 0.2;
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
  bool reliable = false;  ///< fitness >= min_fitness and a well-conditioned covariance.
  std::string message;    ///< why not reliable; empty when it is.
};

/// ICP of `source` onto `target` from `init` (target_from_source). Point-to-plane uses the
/// target's normals, estimating them (k = 30 nearest) when it has none. Throws
/// InvalidArgumentError on invalid options or meshes, and "registration: no overlap: N of M
/// source points lie within max_correspondence_mm of the target at the initial pose" when
/// fewer than 6 correspondences remain.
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
