// IcpMethod::kFiltered: point-to-plane ICP on selected points and pairs.
//
// Written here rather than with Open3D's RegistrationICP because its correspondence step has
// no hook for per-point selection or per-pair tests: it pairs every source point with its
// nearest target point within a fixed gate. Open3D still supplies the k-d trees.
#include "fringe/mesh/topology.h"
#include "fringe/register/pairwise_internal.h"

#include <Eigen/Dense>
#include <open3d/geometry/KDTreeFlann.h>
#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <memory>

namespace fringe::register_internal {
namespace {

constexpr double kDegree = M_PI / 180.0;

// Per source point: its unit normal (oriented like the view's own normals when it has them)
// and surface variation λ₀/(λ₀ + λ₁ + λ₂) of its k nearest neighbours.
void SourceNormalsAndCurvature(const open3d::geometry::PointCloud& source,
                               int neighbors,
                               std::vector<Eigen::Vector3d>* normals,
                               std::vector<double>* curvature) {
  const open3d::geometry::KDTreeFlann tree(source);
  const size_t n = source.points_.size();
  normals->assign(n, Eigen::Vector3d::Zero());
  curvature->assign(n, 1.0);
  const int k = std::min<int>(neighbors, static_cast<int>(n));
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 1024),
                    [&](const tbb::blocked_range<size_t>& r) {
                      std::vector<int> index(k);
                      std::vector<double> distance2(k);
                      for (size_t i = r.begin(); i < r.end(); ++i) {
                        const int found = tree.SearchKNN(source.points_[i], k, index, distance2);
                        if (found < 3) continue;
                        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
                        for (int j = 0; j < found; ++j) mean += source.points_[index[j]];
                        mean /= found;
                        Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
                        for (int j = 0; j < found; ++j) {
                          const Eigen::Vector3d d = source.points_[index[j]] - mean;
                          covariance += d * d.transpose();
                        }
                        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen;
                        eigen.computeDirect(covariance);
                        const Eigen::Vector3d lambda = eigen.eigenvalues().cwiseMax(0.0);
                        const double sum = lambda.sum();
                        (*curvature)[i] = sum > 0.0 ? lambda(0) / sum : 1.0;
                        Eigen::Vector3d normal = eigen.eigenvectors().col(0);
                        if (source.HasNormals() && normal.dot(source.normals_[i]) < 0.0)
                          normal = -normal;
                        (*normals)[i] = normal;
                      }
                    });
}

// The target surface around one of its points q, as a height field over q's tangent plane
// through q: h(x, y) = c1·x + c2·y + c3·x² + c4·x·y + c5·y² (c0 = 0: a sample is on the surface
// its own quadric describes, so identical samplings register exactly), fitted to q's
// neighbours by least squares; (e1, e2, n) the tangent frame of q's normal.
struct LocalQuadric {
  Eigen::Vector3d e1, e2, n;
  Eigen::Matrix<double, 6, 1> c = Eigen::Matrix<double, 6, 1>::Zero();
};

LocalQuadric FitQuadric(const open3d::geometry::PointCloud& target,
                        const open3d::geometry::KDTreeFlann& tree,
                        int q,
                        int neighbors,
                        std::vector<int>* index,
                        std::vector<double>* distance2) {
  LocalQuadric quadric;
  const Eigen::Vector3d& origin = target.points_[q];
  quadric.n = target.normals_[q];
  quadric.e1 = quadric.n.unitOrthogonal();
  quadric.e2 = quadric.n.cross(quadric.e1);
  const int found = tree.SearchKNN(origin, neighbors, *index, *distance2);
  if (found < 10) return quadric;  // too few for a stable quadric: the tangent plane
  Eigen::Matrix<double, 5, 5> ata = Eigen::Matrix<double, 5, 5>::Zero();
  Eigen::Matrix<double, 5, 1> atb = Eigen::Matrix<double, 5, 1>::Zero();
  for (int j = 0; j < found; ++j) {
    const Eigen::Vector3d d = target.points_[(*index)[j]] - origin;
    const double x = quadric.e1.dot(d), y = quadric.e2.dot(d), z = quadric.n.dot(d);
    Eigen::Matrix<double, 5, 1> a;
    a << x, y, x * x, x * y, y * y;
    ata += a * a.transpose();
    atb += a * z;
  }
  const Eigen::LDLT<Eigen::Matrix<double, 5, 5>> ldlt(ata);
  const Eigen::Matrix<double, 5, 1> c = ldlt.solve(atb);
  if (ldlt.info() == Eigen::Success && c.allFinite() && ldlt.rcond() > 1e-12) {
    quadric.c.tail<5>() = c;
  }
  return quadric;
}

struct Normal6 {
  Eigen::Matrix<double, 6, 6> jtj = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> jtr = Eigen::Matrix<double, 6, 1>::Zero();
  double sum2 = 0.0;
  long count = 0;
};

}  // namespace

// What the stages of one registration share: the source points' normals and selection, the
// target's k-d tree and the quadrics fitted so far.
struct FilteredIcpState {
  std::vector<Eigen::Vector3d> normals;
  std::vector<int> selected;
  std::unique_ptr<open3d::geometry::KDTreeFlann> tree;
  std::vector<LocalQuadric> quadrics;
  std::vector<uint8_t> fitted;
};

void FilteredIcpStateDeleter::operator()(FilteredIcpState* state) const { delete state; }

namespace {

// The source points' curvature and border tests and the target's tree, once per registration.
FilteredIcpStatePtr MakeState(const SurfaceMesh& source_mesh,
                              const open3d::geometry::PointCloud& source,
                              const open3d::geometry::PointCloud& target,
                              const FilteredIcpOptions& f) {
  FilteredIcpStatePtr state(new FilteredIcpState);
  const size_t n = source.points_.size();
  std::vector<double> curvature;
  SourceNormalsAndCurvature(source, f.neighbors, &state->normals, &curvature);
  std::vector<uint8_t> border(n, 0);
  if (f.reject_border && !source_mesh.triangles.empty()) {
    const EdgeTopology topology = BuildEdgeTopology(source_mesh);
    for (size_t e = 0; e < topology.edges.size(); ++e) {
      if (topology.face_count[e] == 1) {
        border[topology.edges[e](0)] = 1;
        border[topology.edges[e](1)] = 1;
      }
    }
  }
  state->selected.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    if (curvature[i] <= f.max_curvature && border[i] == 0) {
      state->selected.push_back(static_cast<int>(i));
    }
  }
  state->tree = std::make_unique<open3d::geometry::KDTreeFlann>(target);
  state->quadrics.resize(f.quadric ? target.points_.size() : 0);
  state->fitted.assign(state->quadrics.size(), 0);
  return state;
}

}  // namespace

Registration RegisterFilteredIcp(const SurfaceMesh& source_mesh,
                                 const open3d::geometry::PointCloud& source,
                                 const open3d::geometry::PointCloud& target,
                                 bool target_oriented,
                                 const Eigen::Isometry3d& init,
                                 const IcpOptions& options,
                                 double* median_mm,
                                 FilteredIcpStatePtr* state) {
  const FilteredIcpOptions& f = options.filtered;
  const size_t n = source.points_.size();
  if (!*state) *state = MakeState(source_mesh, source, target, f);
  const std::vector<Eigen::Vector3d>& normals = (*state)->normals;
  const std::vector<int>& selected = (*state)->selected;
  const open3d::geometry::KDTreeFlann& tree = *(*state)->tree;
  std::vector<LocalQuadric>& quadrics = (*state)->quadrics;
  std::vector<uint8_t>& fitted = (*state)->fitted;
  // Signed normal comparison only when both views brought oriented normals.
  const bool oriented = target_oriented && source_mesh.normals.size() == n;
  const double min_cos = std::cos(f.max_normal_angle_deg * kDegree);

  std::vector<int> match(selected.size(), -1);
  std::vector<double> residual(selected.size(), 0.0);
  std::vector<Eigen::Vector3d> gradient(selected.size(), Eigen::Vector3d::Zero());
  // Quadrics of the target points that have been paired are fitted when first needed.
  std::vector<int> to_fit;
  std::vector<double> abs_residual;
  abs_residual.reserve(selected.size());
  Eigen::Isometry3d pose = init;
  Registration out;
  out.selected_points = static_cast<long>(selected.size());
  const double gate2 = options.max_correspondence_mm * options.max_correspondence_mm;

  // Pairs at `pose`: nearest target point within the gate whose normal is compatible; the
  // residual is the distance to the target's tangent plane, or with `quadric` to its local
  // quadric (first order in the height above it, exact for the quadric's own points).
  const auto find_pairs = [&] {
    const Eigen::Matrix3d rotation = pose.linear();
    const Eigen::Vector3d translation = pose.translation();
    tbb::parallel_for(tbb::blocked_range<size_t>(0, selected.size(), 1024),
                      [&](const tbb::blocked_range<size_t>& r) {
                        std::vector<int> index(1);
                        std::vector<double> distance2(1);
                        for (size_t s = r.begin(); s < r.end(); ++s) {
                          match[s] = -1;
                          const int i = selected[s];
                          const Eigen::Vector3d p = rotation * source.points_[i] + translation;
                          if (tree.SearchKNN(p, 1, index, distance2) < 1 || distance2[0] > gate2) {
                            continue;
                          }
                          const Eigen::Vector3d& nt = target.normals_[index[0]];
                          const double c = (rotation * normals[i]).dot(nt);
                          if ((oriented ? c : std::abs(c)) < min_cos) continue;
                          match[s] = index[0];
                        }
                      });
    if (f.quadric) {
      to_fit.clear();
      for (size_t s = 0; s < selected.size(); ++s) {
        if (match[s] >= 0 && fitted[match[s]] == 0) {
          fitted[match[s]] = 1;
          to_fit.push_back(match[s]);
        }
      }
      tbb::parallel_for(tbb::blocked_range<size_t>(0, to_fit.size(), 256),
                        [&](const tbb::blocked_range<size_t>& r) {
                          std::vector<int> index(f.neighbors);
                          std::vector<double> distance2(f.neighbors);
                          for (size_t k = r.begin(); k < r.end(); ++k) {
                            quadrics[to_fit[k]] = FitQuadric(
                                target, tree, to_fit[k], f.neighbors, &index, &distance2);
                          }
                        });
    }
    tbb::parallel_for(tbb::blocked_range<size_t>(0, selected.size(), 1024),
                      [&](const tbb::blocked_range<size_t>& r) {
                        for (size_t s = r.begin(); s < r.end(); ++s) {
                          if (match[s] < 0) continue;
                          const Eigen::Vector3d p =
                              rotation * source.points_[selected[s]] + translation;
                          const Eigen::Vector3d d = p - target.points_[match[s]];
                          if (!f.quadric) {
                            gradient[s] = target.normals_[match[s]];
                            residual[s] = gradient[s].dot(d);
                            continue;
                          }
                          const LocalQuadric& q = quadrics[match[s]];
                          const double x = q.e1.dot(d), y = q.e2.dot(d), z = q.n.dot(d);
                          const auto& c = q.c;
                          const double h = c(0) + c(1) * x + c(2) * y + c(3) * x * x +
                                           c(4) * x * y + c(5) * y * y;
                          const double hx = c(1) + 2.0 * c(3) * x + c(4) * y;
                          const double hy = c(2) + c(4) * x + 2.0 * c(5) * y;
                          const Eigen::Vector3d g = q.n - hx * q.e1 - hy * q.e2;
                          const double norm = g.norm();
                          gradient[s] = g / norm;
                          residual[s] = (z - h) / norm;
                        }
                      });
  };

  // Robust gate: residuals beyond rejection_sigmas robust σ are dropped (never below the
  // float rounding of the coordinates, so noise-free views keep their pairs).
  const auto residual_gate = [&] {
    if (f.rejection_sigmas == 0.0) return HUGE_VAL;
    abs_residual.clear();
    for (size_t s = 0; s < selected.size(); ++s) {
      if (match[s] >= 0) abs_residual.push_back(std::abs(residual[s]));
    }
    if (abs_residual.empty()) return HUGE_VAL;
    auto middle = abs_residual.begin() + abs_residual.size() / 2;
    std::nth_element(abs_residual.begin(), middle, abs_residual.end());
    return std::max(f.rejection_sigmas * 1.4826 * *middle, 1e-5);
  };

  // The residual gate is set once per stage, at its first pairs: re-estimating it every
  // iteration moves pairs in and out at its edge and keeps the steps from shrinking.
  double gate = HUGE_VAL;
  for (out.iterations = 0; out.iterations < options.max_iterations;) {
    find_pairs();
    if (out.iterations == 0) gate = residual_gate();
    const Eigen::Matrix3d rotation = pose.linear();
    const Eigen::Vector3d translation = pose.translation();
    tbb::combinable<Normal6> partial;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, selected.size(), 2048),
                      [&](const tbb::blocked_range<size_t>& r) {
                        Normal6& local = partial.local();
                        for (size_t s = r.begin(); s < r.end(); ++s) {
                          if (match[s] < 0 || std::abs(residual[s]) > gate) continue;
                          const Eigen::Vector3d p =
                              rotation * source.points_[selected[s]] + translation;
                          const Eigen::Vector3d& nt = gradient[s];
                          Eigen::Matrix<double, 6, 1> j;
                          j << p.cross(nt), nt;
                          local.jtj += j * j.transpose();
                          local.jtr += j * residual[s];
                          local.sum2 += residual[s] * residual[s];
                          ++local.count;
                        }
                      });
    Normal6 total;
    partial.combine_each([&](const Normal6& p) {
      total.jtj += p.jtj;
      total.jtr += p.jtr;
      total.sum2 += p.sum2;
      total.count += p.count;
    });
    ++out.iterations;
    const Eigen::Matrix<double, 6, 1> step = total.jtj.ldlt().solve(-total.jtr);
    if (!step.allFinite()) break;
    const Eigen::Vector3d omega = step.head<3>();
    Eigen::Isometry3d delta = Eigen::Isometry3d::Identity();
    if (omega.norm() > 0.0) {
      delta.linear() = Eigen::AngleAxisd(omega.norm(), omega.normalized()).toRotationMatrix();
    }
    delta.translation() = step.tail<3>();
    pose = delta * pose;
    // Converged when the step is below the step limits, or smaller than a tenth of the pose's
    // own standard deviation (σ²(JᵀJ)⁻¹: the pairs' nearest-neighbour switching moves the
    // solution by about that much from one iteration to the next, whatever the limits).
    const double sigma2 = total.sum2 / static_cast<double>(std::max<long>(total.count - 6, 1));
    const double mahalanobis2 = step.dot(total.jtj * step) / std::max(sigma2, 1e-300);
    if ((omega.norm() <= f.min_rotation_step_deg * kDegree &&
         step.tail<3>().norm() <= f.min_translation_step_mm) ||
        mahalanobis2 < 0.01) {
      out.converged = true;
      break;
    }
  }

  // The final pairs at the final pose.
  find_pairs();
  std::vector<Pair> pairs;
  pairs.reserve(selected.size());
  double sum2 = 0.0;
  for (size_t s = 0; s < selected.size(); ++s) {
    if (match[s] < 0 || std::abs(residual[s]) > gate) continue;
    pairs.push_back({selected[s], match[s]});
    sum2 += (pose * source.points_[selected[s]] - target.points_[match[s]]).squaredNorm();
  }
  out.target_from_source = pose;
  out.fitness = static_cast<double>(pairs.size()) / static_cast<double>(std::max<size_t>(n, 1));
  out.inlier_rmse_mm = pairs.empty() ? 0.0 : std::sqrt(sum2 / static_cast<double>(pairs.size()));
  if (pairs.size() < 6) {
    if (median_mm != nullptr) *median_mm = 0.0;
    out.reliable = false;
    out.message = "fewer than 6 pairs passed the curvature, normal and residual tests";
    out.correspondences = static_cast<long>(pairs.size());
    return out;
  }
  FinishRegistration(source, target, pairs, /*plane=*/true, options, &out, median_mm);
  return out;
}

}  // namespace fringe::register_internal
