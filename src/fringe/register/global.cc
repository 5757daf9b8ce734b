#include "fringe/register/global.h"

#include "fringe/core/error.h"
#include "fringe/mesh/open3d_internal.h"

#include <open3d/geometry/KDTreeSearchParam.h>
#include <open3d/pipelines/registration/CorrespondenceChecker.h>
#include <open3d/pipelines/registration/Feature.h>
#include <open3d/pipelines/registration/Registration.h>
#include <open3d/utility/Random.h>

#include <cmath>
#include <functional>
#include <vector>

namespace fringe {

namespace reg = open3d::pipelines::registration;

bool GlobalRegistrationOptions::IsValid(std::string* why) const {
  const auto fail = [&](const std::string& message) {
    if (why != nullptr) *why = message;
    return false;
  };
  if (!(voxel_mm > 0.0) || !std::isfinite(voxel_mm)) {
    return fail("voxel_mm must be > 0, got " + std::to_string(voxel_mm));
  }
  if (ransac_iterations < 1) {
    return fail("ransac_iterations must be >= 1, got " + std::to_string(ransac_iterations));
  }
  if (!(confidence > 0.0 && confidence < 1.0)) {
    return fail("confidence must be in (0, 1), got " + std::to_string(confidence));
  }
  std::string icp_why;
  if (!icp.IsValid(&icp_why)) return fail("icp: " + icp_why);
  return true;
}

Registration RegisterGlobal(const SurfaceMesh& source,
                            const SurfaceMesh& target,
                            const GlobalRegistrationOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "global registration: " << why;
  CheckMesh(source, "registration source");
  CheckMesh(target, "registration target");
  const double voxel = options.voxel_mm;
  const auto prepare = [&](const SurfaceMesh& view) {
    auto down = mesh_internal::ToOpen3DCloud(view).VoxelDownSample(voxel);
    down->EstimateNormals(open3d::geometry::KDTreeSearchParamHybrid(2.0 * voxel, 30));
    down->OrientNormalsTowardsCameraLocation();  // views in their camera frames face the origin
    return down;
  };
  const auto src = prepare(source);
  const auto dst = prepare(target);
  if (src->points_.size() < 10 || dst->points_.size() < 10) {
    FRINGE_THROW(InvalidArgumentError) << "global registration: fewer than 10 points after "
                                       << voxel << " mm voxels: choose a smaller voxel_mm";
  }
  const open3d::geometry::KDTreeSearchParamHybrid feature_search(5.0 * voxel, 100);
  const auto src_features = reg::ComputeFPFHFeature(*src, feature_search);
  const auto dst_features = reg::ComputeFPFHFeature(*dst, feature_search);
  const double gate = 1.5 * voxel;
  const reg::CorrespondenceCheckerBasedOnEdgeLength edges(0.9);
  const reg::CorrespondenceCheckerBasedOnDistance distance(gate);
  open3d::utility::random::Seed(options.seed);
  const reg::RegistrationResult ransac = reg::RegistrationRANSACBasedOnFeatureMatching(
      *src,
      *dst,
      *src_features,
      *dst_features,
      true,
      gate,
      reg::TransformationEstimationPointToPoint(false),
      3,
      {edges, distance},
      reg::RANSACConvergenceCriteria(options.ransac_iterations, options.confidence));
  if (ransac.correspondence_set_.size() < 6) {
    FRINGE_THROW(InvalidArgumentError)
        << "global registration: no consistent feature match: the views may not overlap";
  }
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.matrix() = ransac.transformation_;
  if (options.refine) {
    IcpOptions icp = options.icp;
    icp.max_correspondence_mm = std::max(icp.max_correspondence_mm, gate);
    return RegisterIcp(source, target, pose, icp);
  }
  Registration out;
  out.target_from_source = pose;
  out.fitness = ransac.fitness_;
  out.inlier_rmse_mm = ransac.inlier_rmse_;
  out.correspondences = static_cast<long>(ransac.correspondence_set_.size());
  out.reliable = ransac.fitness_ >= options.icp.min_fitness;
  if (!out.reliable) out.message = "low RANSAC fitness " + std::to_string(ransac.fitness_);
  return out;
}

}  // namespace fringe
