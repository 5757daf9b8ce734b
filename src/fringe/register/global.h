// Registration without an initial pose: FPFH features (Rusu et al. 2009) matched by RANSAC
// (Open3D's RegistrationRANSACBasedOnFeatureMatching) on voxel-downsampled views, refined by
// ICP (pairwise.h). For views whose poses are unknown (hand-held, a new turntable).
#pragma once

#include "fringe/register/pairwise.h"

namespace fringe {

struct GlobalRegistrationOptions {
  /// Voxel of the downsampled views the features are computed on, mm; > 0. Normals use
  /// 2 voxels, features 5 voxels, RANSAC inliers 1.5 voxels. About 1/50 of the object.
  double voxel_mm = 1.0;
  int ransac_iterations = 100000;  ///< >= 1.
  double confidence = 0.999;       ///< RANSAC stop, (0, 1).
  int seed = 1;                    ///< Open3D's RANSAC random seed (same seed, same result).
  bool refine = true;              ///< ICP on the full views from the RANSAC pose.
  IcpOptions icp;                  ///< the refinement (its gate is raised to 1.5 voxels).
  bool IsValid(std::string* why) const;
};

/// Pose of `source` in `target`'s frame from no initial guess. The result is RANSAC's
/// (fitness over the downsampled views) or, with `refine`, the ICP's with its covariance.
/// Throws InvalidArgumentError on invalid options or meshes, or when RANSAC finds no
/// consistent match ("global registration: no consistent feature match: the views may not
/// overlap").
Registration RegisterGlobal(const SurfaceMesh& source,
                            const SurfaceMesh& target,
                            const GlobalRegistrationOptions& options = {});

}  // namespace fringe
