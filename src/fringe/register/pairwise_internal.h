// Shared pieces of the pairwise registrations (not installed).
#pragma once

#include "fringe/register/pairwise.h"

#include <open3d/geometry/PointCloud.h>

#include <memory>
#include <vector>

namespace fringe::register_internal {

/// One correspondence of the final pose: source point index, target point index.
struct Pair {
  int source = 0;
  int target = 0;
};

/// Covariance, fitness message and reliability of a pose from its final pairs (see
/// Registration::covariance): point-to-plane residuals when `plane`, else point-to-point.
/// `median_mm` (optional): the median pair distance, for the next stage's gate.
void FinishRegistration(const open3d::geometry::PointCloud& source,
                        const open3d::geometry::PointCloud& target,
                        const std::vector<Pair>& pairs,
                        bool plane,
                        const IcpOptions& options,
                        Registration* out,
                        double* median_mm = nullptr);

/// What the stages of one filtered registration share (filtered_icp.cc).
struct FilteredIcpState;
struct FilteredIcpStateDeleter {
  void operator()(FilteredIcpState* state) const;
};
using FilteredIcpStatePtr = std::unique_ptr<FilteredIcpState, FilteredIcpStateDeleter>;

/// IcpMethod::kFiltered (filtered_icp.cc). `state` is built by the first stage of a
/// registration (empty pointer) and reused by its later stages. `target` has normals;
/// `target_oriented`: they came with the view (consistently oriented), not estimated.
Registration RegisterFilteredIcp(const SurfaceMesh& source_mesh,
                                 const open3d::geometry::PointCloud& source,
                                 const open3d::geometry::PointCloud& target,
                                 bool target_oriented,
                                 const Eigen::Isometry3d& init,
                                 const IcpOptions& options,
                                 double* median_mm,
                                 FilteredIcpStatePtr* state);

}  // namespace fringe::register_internal
