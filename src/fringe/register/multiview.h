// Multi-view registration: every pair of views that overlap at the initial poses is
// registered by ICP, and the poses of all views are then adjusted together on the pose graph
// (Open3D's global optimisation: Levenberg–Marquardt over the edges, with a line process on
// the loop closures that down-weights or prunes the inconsistent ones; Choi, Zhou & Koltun
// 2015), so that a ring of views closes without the drift of chained pairwise poses.
#pragma once

#include "fringe/core/progress.h"
#include "fringe/mesh/surface_mesh.h"
#include "fringe/register/pairwise.h"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <span>
#include <string>
#include <vector>

namespace fringe {

struct MultiviewOptions {
  /// Registration of each pair (IcpOptions; max_correspondence_mm also gates the overlap
  /// test and the pose graph's line process).
  IcpOptions icp;
  /// Views are voxel-downsampled to this size before the pairwise steps, mm; 0 = not at all.
  /// Point-to-plane ICP stays sub-voxel accurate; the cost falls with the voxel's square.
  double voxel_mm = 0.0;
  /// A pair (i, j) that is not consecutive becomes a loop-closure edge when at least this
  /// fraction of the smaller view lies within max_correspondence_mm of the other at the
  /// initial poses, and its ICP is reliable and keeps a fitness of at least this at its final
  /// (narrowest) gate; in (0, 1].
  double min_overlap = 0.3;
  /// Consecutive views (i, i + 1) form the odometry chain whatever their overlap (their
  /// registration must be reliable). false: every pair is judged by min_overlap alone.
  bool sequential = true;
  /// Loop closures whose line-process confidence falls below this are pruned, [0, 1].
  double edge_prune_threshold = 0.25;
  /// Weight of the loop closures against the odometry in the line process, > 0.
  double preference_loop_closure = 1.0;
  /// The view whose pose is kept fixed (its initial pose), [0, views).
  int reference_view = 0;
  bool IsValid(std::string* why) const;
};

/// One edge of the pose graph: the ICP of view `source` onto view `target`.
struct ViewEdge {
  int source = 0;
  int target = 0;
  bool loop_closure = false;  ///< not an odometry (consecutive) edge.
  Registration registration;  ///< target_from_source as measured, fitness, RMS, covariance.
  /// Line-process confidence after the optimisation (1 for odometry), and whether it was
  /// pruned.
  double confidence = 1.0;
  bool pruned = false;
  /// Disagreement between the measured relative pose and that of the optimised poses:
  /// rotation (degrees) and translation (mm) of measured⁻¹ · (world_from_target⁻¹ ·
  /// world_from_source).
  double residual_deg = 0.0;
  double residual_mm = 0.0;
};

struct MultiviewRegistration {
  /// Optimised pose of each view; the reference view keeps its initial pose.
  std::vector<Eigen::Isometry3d> world_from_view;
  std::vector<ViewEdge> edges;
  /// Cycle error of the odometry chain closed by the edge (last view → first), before the
  /// optimisation: rotation (degrees) and translation (mm, at the first view's origin) of the
  /// product of the measured poses around the ring; NaN when the ring edge is absent. After
  /// the optimisation the product is the identity by construction: its residual is the ring
  /// edge's residual_deg / residual_mm.
  double ring_closure_deg = std::numeric_limits<double>::quiet_NaN();
  double ring_closure_mm = std::numeric_limits<double>::quiet_NaN();
  long candidate_pairs = 0;  ///< pairs tried by ICP.
  double pairwise_ms = 0.0;
  double optimization_ms = 0.0;
};

/// Registers `views` (each in its own camera frame, mm: normals it lacks are estimated and
/// turned towards the frame's origin) starting from `initial_world_from_view`
/// (e.g. the turntable's nominal angles or a tracker's poses). Throws InvalidArgumentError for
/// fewer than 2 views, a pose count that differs from the view count, non-finite poses,
/// "multiview: view 3 is empty", an unreliable odometry edge ("multiview: views 4 and 5:
/// <reason>") and views that no reliable edge connects to the reference ("multiview: views 7,
/// 8 are not connected to view 0 by any reliable registration").
MultiviewRegistration RegisterMultiview(std::span<const SurfaceMesh> views,
                                        std::span<const Eigen::Isometry3d> initial_world_from_view,
                                        const MultiviewOptions& options = {},
                                        const ProgressCallback& progress = {});

/// Rotation angle (degrees) and translation length (mm) of a.inverse() · b.
double RotationDifferenceDeg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b);
double TranslationDifferenceMm(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b);

}  // namespace fringe
