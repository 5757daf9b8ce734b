#include "fringe/register/multiview.h"

#include "fringe/core/error.h"
#include "fringe/core/timing.h"
#include "fringe/mesh/open3d_internal.h"

#include <open3d/geometry/KDTreeSearchParam.h>
#include <open3d/pipelines/registration/GlobalOptimization.h>
#include <open3d/pipelines/registration/PoseGraph.h>
#include <open3d/pipelines/registration/Registration.h>
#include <open3d/utility/Logging.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <numeric>
#include <sstream>

namespace fringe {
namespace {

namespace reg = open3d::pipelines::registration;

// Union-find over the views, for the connectivity check.
int Root(std::vector<int>* parent, int i) {
  while ((*parent)[i] != i) i = (*parent)[i] = (*parent)[(*parent)[i]];
  return i;
}

}  // namespace

bool MultiviewOptions::IsValid(std::string* why) const {
  const auto fail = [&](const std::string& message) {
    if (why != nullptr) *why = message;
    return false;
  };
  std::string icp_why;
  if (!icp.IsValid(&icp_why)) return fail("icp." + icp_why);
  if (!(voxel_mm >= 0.0) || !std::isfinite(voxel_mm)) {
    return fail("voxel_mm must be >= 0, got " + std::to_string(voxel_mm));
  }
  if (!(min_overlap > 0.0 && min_overlap <= 1.0)) {
    return fail("min_overlap must be in (0, 1], got " + std::to_string(min_overlap));
  }
  if (!(edge_prune_threshold >= 0.0 && edge_prune_threshold <= 1.0)) {
    return fail("edge_prune_threshold must be in [0, 1], got " +
                std::to_string(edge_prune_threshold));
  }
  if (!(preference_loop_closure > 0.0) || !std::isfinite(preference_loop_closure)) {
    return fail("preference_loop_closure must be > 0, got " +
                std::to_string(preference_loop_closure));
  }
  if (reference_view < 0) {
    return fail("reference_view must be >= 0, got " + std::to_string(reference_view));
  }
  return true;
}

double RotationDifferenceDeg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  const Eigen::Matrix3d r = a.linear().transpose() * b.linear();
  const double c = std::clamp(0.5 * (r.trace() - 1.0), -1.0, 1.0);
  return std::acos(c) * 180.0 / M_PI;
}

double TranslationDifferenceMm(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.inverse() * b).translation().norm();
}

MultiviewRegistration RegisterMultiview(std::span<const SurfaceMesh> views,
                                        std::span<const Eigen::Isometry3d> initial,
                                        const MultiviewOptions& options,
                                        const ProgressCallback& progress) {
  std::string why;
  if (!options.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "multiview: " << why;
  const int n = static_cast<int>(views.size());
  if (n < 2) FRINGE_THROW(InvalidArgumentError) << "multiview: " << n << " views; at least 2";
  if (initial.size() != views.size()) {
    FRINGE_THROW(InvalidArgumentError) << "multiview: " << initial.size() << " poses for " << n
                                       << " views (one initial pose per view)";
  }
  if (options.reference_view >= n) {
    FRINGE_THROW(InvalidArgumentError)
        << "multiview: reference_view " << options.reference_view << " >= " << n << " views";
  }
  for (int i = 0; i < n; ++i) {
    if (views[i].vertices.empty()) {
      FRINGE_THROW(InvalidArgumentError) << "multiview: view " << i << " is empty";
    }
    if (!initial[i].matrix().allFinite()) {
      FRINGE_THROW(InvalidArgumentError)
          << "multiview: the initial pose of view " << i << " is not finite";
    }
    CheckMesh(views[i], "multiview view " + std::to_string(i));
  }

  const auto start = std::chrono::steady_clock::now();
  // Downsampled clouds with normals (oriented as the views' own when they have them).
  std::vector<SurfaceMesh> clouds(n);
  {
    Progress prepare(progress, "multiview: prepare", n);
    for (int i = 0; i < n; ++i) {
      open3d::geometry::PointCloud cloud = mesh_internal::ToOpen3DCloud(views[i]);
      if (options.voxel_mm > 0.0) cloud = *cloud.VoxelDownSample(options.voxel_mm);
      if (!cloud.HasNormals()) {
        cloud.EstimateNormals(open3d::geometry::KDTreeSearchParamKNN(30));
        cloud.OrientNormalsTowardsCameraLocation(Eigen::Vector3d::Zero());
      }
      clouds[i] = mesh_internal::FromOpen3DCloud(cloud);
      prepare.Advance();
    }
  }
  std::vector<open3d::geometry::PointCloud> o3d(n);
  for (int i = 0; i < n; ++i) o3d[i] = mesh_internal::ToOpen3DCloud(clouds[i]);

  // Candidate pairs: consecutive views, and every pair overlapping enough at the initial poses.
  struct Candidate {
    int source, target;
    bool loop;
  };
  std::vector<Candidate> candidates;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const bool consecutive = options.sequential && j == i + 1;
      const Eigen::Matrix4d t = (initial[i].inverse() * initial[j]).matrix();
      const bool small_to_large = o3d[j].points_.size() <= o3d[i].points_.size();
      const double overlap =
          small_to_large
              ? reg::EvaluateRegistration(o3d[j], o3d[i], options.icp.max_correspondence_mm, t)
                    .fitness_
              : reg::EvaluateRegistration(
                    o3d[i], o3d[j], options.icp.max_correspondence_mm, Eigen::Matrix4d(t.inverse()))
                    .fitness_;
      if (consecutive || overlap >= options.min_overlap) {
        // Edge j → i for a consecutive pair: odometry runs i+1 → i ... the ring edge last → 0.
        candidates.push_back({j, i, !consecutive});
      }
    }
  }

  MultiviewRegistration out;
  out.candidate_pairs = static_cast<long>(candidates.size());
  {
    Progress pairwise(progress, "multiview: pairwise ICP", static_cast<long>(candidates.size()));
    for (const Candidate& c : candidates) {
      ViewEdge edge;
      edge.source = c.source;
      edge.target = c.target;
      edge.loop_closure = c.loop;
      const Eigen::Isometry3d init = initial[c.target].inverse() * initial[c.source];
      try {
        edge.registration = RegisterIcp(clouds[c.source], clouds[c.target], init, options.icp);
      } catch (const InvalidArgumentError& e) {
        if (!c.loop) {
          FRINGE_THROW(InvalidArgumentError)
              << "multiview: views " << c.source << " and " << c.target << ": " << e.what();
        }
        pairwise.Advance();
        continue;
      }
      // A loop closure must keep its overlap at the final gate: pairs that overlap only at
      // grazing angles (views 90° apart round a head) slide, and one such edge drags a view.
      if (c.loop && edge.registration.fitness < options.min_overlap) {
        pairwise.Advance();
        continue;
      }
      if (!edge.registration.reliable) {
        if (!c.loop) {
          FRINGE_THROW(InvalidArgumentError) << "multiview: views " << c.source << " and "
                                             << c.target << ": " << edge.registration.message;
        }
        pairwise.Advance();
        continue;
      }
      out.edges.push_back(edge);
      pairwise.Advance();
    }
  }
  out.pairwise_ms = MillisecondsSince(start);

  // Connectivity of the reliable edges.
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  for (const ViewEdge& e : out.edges) parent[Root(&parent, e.source)] = Root(&parent, e.target);
  std::ostringstream lonely;
  int lonely_count = 0;
  const int reference_root = Root(&parent, options.reference_view);
  for (int i = 0; i < n; ++i) {
    if (Root(&parent, i) != reference_root) lonely << (lonely_count++ > 0 ? ", " : "") << i;
  }
  if (lonely_count > 0) {
    FRINGE_THROW(InvalidArgumentError)
        << "multiview: view" << (lonely_count > 1 ? "s " : " ") << lonely.str()
        << (lonely_count > 1 ? " are" : " is") << " not connected to view "
        << options.reference_view << " by any reliable registration";
  }

  // Ring closure before the optimisation: the odometry chain 0 ← 1 ← … ← n−1, closed by the
  // measured edge n−1 → 0.
  const ViewEdge* ring = nullptr;
  for (const ViewEdge& e : out.edges) {
    if (e.loop_closure && e.source == n - 1 && e.target == 0) ring = &e;
  }
  if (ring != nullptr && options.sequential) {
    Eigen::Isometry3d chain = Eigen::Isometry3d::Identity();  // view 0 ← view k
    for (int k = 1; k < n; ++k) {
      for (const ViewEdge& e : out.edges) {
        if (!e.loop_closure && e.source == k && e.target == k - 1) {
          chain = chain * e.registration.target_from_source;
        }
      }
    }
    out.ring_closure_deg = RotationDifferenceDeg(chain, ring->registration.target_from_source);
    out.ring_closure_mm =
        (chain.inverse() * ring->registration.target_from_source).translation().norm();
  }

  // The pose graph: node i = world_from_view i; edge (s, t) = target_from_source.
  const auto optimise_start = std::chrono::steady_clock::now();
  reg::PoseGraph graph;
  for (int i = 0; i < n; ++i) graph.nodes_.emplace_back(initial[i].matrix());
  for (const ViewEdge& e : out.edges) {
    const Eigen::Matrix4d t = e.registration.target_from_source.matrix();
    // The edge's own JᵀJ (point-to-plane residuals for every method but point-to-point): a
    // pair of views that slides along a direction (a head turning about its axis seen from
    // views 90° apart) informs the graph little along it. Open3D's
    // GetInformationMatrixFromPointClouds counts point-to-point residuals and weighs every
    // direction alike.
    const Eigen::Matrix6d information = e.registration.information;
    graph.edges_.emplace_back(e.source, e.target, t, information, e.loop_closure, 1.0);
  }
  {
    // Open3D reports each iteration at the info level.
    const auto verbosity = open3d::utility::GetVerbosityLevel();
    open3d::utility::SetVerbosityLevel(open3d::utility::VerbosityLevel::Error);
    Progress optimise(progress, "multiview: pose graph", 1);
    reg::GlobalOptimization(graph,
                            reg::GlobalOptimizationLevenbergMarquardt(),
                            reg::GlobalOptimizationConvergenceCriteria(),
                            reg::GlobalOptimizationOption(options.icp.max_correspondence_mm,
                                                          options.edge_prune_threshold,
                                                          options.preference_loop_closure,
                                                          options.reference_view));
    optimise.Advance();
    open3d::utility::SetVerbosityLevel(verbosity);
  }
  out.optimization_ms = MillisecondsSince(optimise_start);

  // Open3D keeps the reference node where it started; copy the poses back.
  out.world_from_view.resize(n);
  for (int i = 0; i < n; ++i) out.world_from_view[i].matrix() = graph.nodes_[i].pose_;
  // Pruned edges are gone from the graph; the kept ones carry their confidence.
  for (ViewEdge& e : out.edges) {
    e.pruned = true;
    for (const reg::PoseGraphEdge& g : graph.edges_) {
      if (g.source_node_id_ == e.source && g.target_node_id_ == e.target) {
        e.pruned = false;
        e.confidence = g.confidence_;
      }
    }
    if (e.pruned) e.confidence = 0.0;
    const Eigen::Isometry3d optimised =
        out.world_from_view[e.target].inverse() * out.world_from_view[e.source];
    e.residual_deg = RotationDifferenceDeg(e.registration.target_from_source, optimised);
    e.residual_mm = (e.registration.target_from_source.inverse() * optimised).translation().norm();
  }
  return out;
}

}  // namespace fringe
