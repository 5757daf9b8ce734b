#include "fringe/register/pairwise.h"

#include "fringe/core/error.h"
#include "fringe/core/names.h"
#include "fringe/mesh/open3d_internal.h"
#include "fringe/register/pairwise_internal.h"

#include <Eigen/Dense>
#include <open3d/geometry/KDTreeSearchParam.h>
#include <open3d/pipelines/registration/ColoredICP.h>
#include <open3d/pipelines/registration/Registration.h>
#include <open3d/pipelines/registration/RobustKernel.h>
#include <open3d/pipelines/registration/TransformationEstimation.h>

#include <algorithm>
#include <cmath>
#include <memory>

namespace fringe {
namespace {

namespace reg = open3d::pipelines::registration;

constexpr NamedValue<IcpMethod> kIcpMethodNames[] = {
    {IcpMethod::kPointToPoint, "point-to-point"},
    {IcpMethod::kPointToPlane, "point-to-plane"},
    {IcpMethod::kColored, "colored"},
    {IcpMethod::kFiltered, "filtered"},
};
constexpr NamedValue<RobustKernel> kKernelNames[] = {
    {RobustKernel::kNone, "none"},
    {RobustKernel::kHuber, "huber"},
    {RobustKernel::kCauchy, "cauchy"},
    {RobustKernel::kTukey, "tukey"},
};

std::shared_ptr<reg::RobustKernel> MakeKernel(const IcpOptions& options) {
  switch (options.kernel) {
    case RobustKernel::kNone:
      return std::make_shared<reg::L2Loss>();
    case RobustKernel::kHuber:
      return std::make_shared<reg::HuberLoss>(options.kernel_scale_mm);
    case RobustKernel::kCauchy:
      return std::make_shared<reg::CauchyLoss>(options.kernel_scale_mm);
    case RobustKernel::kTukey:
      return std::make_shared<reg::TukeyLoss>(options.kernel_scale_mm);
  }
  return std::make_shared<reg::L2Loss>();
}

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

}  // namespace

std::string_view IcpMethodName(IcpMethod method) { return NameOf(kIcpMethodNames, method); }
IcpMethod ParseIcpMethod(std::string_view name) {
  return ParseName(kIcpMethodNames, name, "ICP method");
}
std::string_view RobustKernelName(RobustKernel kernel) { return NameOf(kKernelNames, kernel); }
RobustKernel ParseRobustKernel(std::string_view name) {
  return ParseName(kKernelNames, name, "robust kernel");
}

bool IcpOptions::IsValid(std::string* why) const {
  const auto fail = [&](const std::string& message) {
    if (why != nullptr) *why = message;
    return false;
  };
  if (!(max_correspondence_mm > 0.0) || !std::isfinite(max_correspondence_mm)) {
    return fail("max_correspondence_mm must be > 0, got " + std::to_string(max_correspondence_mm));
  }
  if (refinement_stages < 0) {
    return fail("refinement_stages must be >= 0, got " + std::to_string(refinement_stages));
  }
  if (max_iterations < 1)
    return fail("max_iterations must be >= 1, got " + std::to_string(max_iterations));
  if (!(relative_fitness >= 0.0) || !(relative_rmse >= 0.0)) {
    return fail("relative_fitness and relative_rmse must be >= 0");
  }
  if (kernel != RobustKernel::kNone &&
      (!(kernel_scale_mm > 0.0) || !std::isfinite(kernel_scale_mm))) {
    return fail("kernel_scale_mm must be > 0, got " + std::to_string(kernel_scale_mm));
  }
  if (!(min_fitness >= 0.0 && min_fitness <= 1.0)) {
    return fail("min_fitness must be in [0, 1], got " + std::to_string(min_fitness));
  }
  if (!(color_lambda_geometric >= 0.0 && color_lambda_geometric <= 1.0)) {
    return fail("color_lambda_geometric must be in [0, 1], got " +
                std::to_string(color_lambda_geometric));
  }
  std::string filtered_why;
  if (!filtered.IsValid(&filtered_why)) return fail("filtered." + filtered_why);
  return true;
}

bool FilteredIcpOptions::IsValid(std::string* why) const {
  const auto fail = [&](const std::string& message) {
    if (why != nullptr) *why = message;
    return false;
  };
  if (neighbors < 5) return fail("neighbors must be >= 5, got " + std::to_string(neighbors));
  if (!(max_curvature > 0.0 && max_curvature <= 1.0 / 3.0)) {
    return fail("max_curvature must be in (0, 1/3], got " + std::to_string(max_curvature));
  }
  if (!(max_normal_angle_deg > 0.0 && max_normal_angle_deg <= 180.0)) {
    return fail("max_normal_angle_deg must be in (0, 180], got " +
                std::to_string(max_normal_angle_deg));
  }
  if (!(rejection_sigmas == 0.0 || (rejection_sigmas >= 1.0 && std::isfinite(rejection_sigmas)))) {
    return fail("rejection_sigmas must be 0 (off) or >= 1, got " +
                std::to_string(rejection_sigmas));
  }
  if (!(min_rotation_step_deg >= 0.0) || !(min_translation_step_mm >= 0.0)) {
    return fail("min_rotation_step_deg and min_translation_step_mm must be >= 0");
  }
  return true;
}

namespace {

Registration RegisterStage(const SurfaceMesh& source,
                           const open3d::geometry::PointCloud& src,
                           const open3d::geometry::PointCloud& dst,
                           bool target_oriented,
                           const Eigen::Isometry3d& init,
                           const IcpOptions& options,
                           double* median_mm,
                           register_internal::FilteredIcpStatePtr* filtered) {
  const bool plane = options.method != IcpMethod::kPointToPoint;
  if (options.method == IcpMethod::kFiltered) {
    return register_internal::RegisterFilteredIcp(
        source, src, dst, target_oriented, init, options, median_mm, filtered);
  }
  const reg::ICPConvergenceCriteria criteria(
      options.relative_fitness, options.relative_rmse, options.max_iterations);
  reg::RegistrationResult result;
  switch (options.method) {
    case IcpMethod::kPointToPoint:
      result = reg::RegistrationICP(src,
                                    dst,
                                    options.max_correspondence_mm,
                                    init.matrix(),
                                    reg::TransformationEstimationPointToPoint(false),
                                    criteria);
      break;
    case IcpMethod::kPointToPlane:
      result = reg::RegistrationICP(src,
                                    dst,
                                    options.max_correspondence_mm,
                                    init.matrix(),
                                    reg::TransformationEstimationPointToPlane(MakeKernel(options)),
                                    criteria);
      break;
    case IcpMethod::kColored:
      result = reg::RegistrationColoredICP(src,
                                           dst,
                                           options.max_correspondence_mm,
                                           init.matrix(),
                                           reg::TransformationEstimationForColoredICP(
                                               options.color_lambda_geometric, MakeKernel(options)),
                                           criteria);
      break;
    case IcpMethod::kFiltered:
      break;
  }
  Registration out;
  out.target_from_source.matrix() = result.transformation_;
  out.fitness = result.fitness_;
  out.inlier_rmse_mm = result.inlier_rmse_;
  std::vector<register_internal::Pair> pairs;
  pairs.reserve(result.correspondence_set_.size());
  for (const Eigen::Vector2i& pair : result.correspondence_set_)
    pairs.push_back({pair(0), pair(1)});
  register_internal::FinishRegistration(src, dst, pairs, plane, options, &out, median_mm);
  return out;
}

}  // namespace

Registration RegisterIcp(const SurfaceMesh& source,
                         const SurfaceMesh& target,
                         const Eigen::Isometry3d& init,
                         const IcpOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "registration: " << why;
  CheckMesh(source, "registration source");
  CheckMesh(target, "registration target");
  if (!init.matrix().allFinite()) {
    FRINGE_THROW(InvalidArgumentError) << "registration: the initial pose is not finite";
  }
  const open3d::geometry::PointCloud src = mesh_internal::ToOpen3DCloud(source);
  open3d::geometry::PointCloud dst = mesh_internal::ToOpen3DCloud(target);
  const bool plane = options.method != IcpMethod::kPointToPoint;
  const bool target_oriented = dst.HasNormals();
  if (plane && !dst.HasNormals()) {
    dst.EstimateNormals(open3d::geometry::KDTreeSearchParamKNN(30));
  }
  if (options.method == IcpMethod::kColored && (!src.HasColors() || !dst.HasColors())) {
    FRINGE_THROW(InvalidArgumentError)
        << "registration: coloured ICP needs colours on both "
        << "views (the " << (src.HasColors() ? "target" : "source") << " has none)";
  }
  const reg::RegistrationResult start =
      reg::EvaluateRegistration(src, dst, options.max_correspondence_mm, init.matrix());
  if (start.correspondence_set_.size() < 6) {
    FRINGE_THROW(InvalidArgumentError)
        << "registration: no overlap: " << start.correspondence_set_.size() << " of "
        << src.points_.size() << " source points lie within " << options.max_correspondence_mm
        << " mm of the target at the initial pose";
  }
  // Coarse to fine: converge with the user's gate, then again with the gate cut towards the
  // residual spread. Pairs near the border of the overlap, whose nearest target point lies on
  // the other view's border, pull a curved surface by ~d²/(2R) at gate d; the cut removes
  // that bias (multiview_test: 0.06 mm → 1e-4 mm on a 20 mm radius with a 1.5 mm gate).
  IcpOptions stage = options;
  double median_mm = 0.0;
  register_internal::FilteredIcpStatePtr filtered;  // shared by the filtered stages
  Registration out =
      RegisterStage(source, src, dst, target_oriented, init, stage, &median_mm, &filtered);
  for (int k = 0; k < options.refinement_stages; ++k) {
    const double gate = std::max(stage.max_correspondence_mm / 3.0, 3.0 * median_mm);
    if (!(gate < 0.9 * stage.max_correspondence_mm) || out.correspondences < 6) break;
    stage.max_correspondence_mm = gate;
    Registration refined = RegisterStage(
        source, src, dst, target_oriented, out.target_from_source, stage, &median_mm, &filtered);
    if (refined.correspondences < 6) break;
    refined.iterations += out.iterations;
    out = std::move(refined);
  }
  return out;
}

namespace register_internal {

void FinishRegistration(const open3d::geometry::PointCloud& src,
                        const open3d::geometry::PointCloud& dst,
                        const std::vector<Pair>& pairs,
                        bool plane,
                        const IcpOptions& options,
                        Registration* out,
                        double* median_mm) {
  out->correspondences = static_cast<long>(pairs.size());
  if (median_mm != nullptr) {
    std::vector<double> distance;
    distance.reserve(pairs.size());
    for (const Pair& pair : pairs) {
      distance.push_back(
          (out->target_from_source * src.points_[pair.source] - dst.points_[pair.target]).norm());
    }
    *median_mm = 0.0;
    if (!distance.empty()) {
      auto middle = distance.begin() + distance.size() / 2;
      std::nth_element(distance.begin(), middle, distance.end());
      *median_mm = *middle;
    }
  }
  // Covariance from the final correspondences (Gauss–Newton at the solution).
  Eigen::Matrix<double, 6, 6> jtj = Eigen::Matrix<double, 6, 6>::Zero();
  double sum2 = 0.0;
  long residuals = 0;
  const Eigen::Matrix3d rotation = out->target_from_source.linear();
  const Eigen::Vector3d translation = out->target_from_source.translation();
  for (const Pair& pair : pairs) {
    const Eigen::Vector3d p = rotation * src.points_[pair.source] + translation;
    const Eigen::Vector3d& q = dst.points_[pair.target];
    if (plane) {
      const Eigen::Vector3d& n = dst.normals_[pair.target];
      Eigen::Matrix<double, 6, 1> j;
      j << p.cross(n), n;
      const double r = n.dot(p - q);
      jtj += j * j.transpose();
      sum2 += r * r;
      ++residuals;
    } else {
      Eigen::Matrix<double, 3, 6> j;
      j << -Skew(p), Eigen::Matrix3d::Identity();
      jtj += j.transpose() * j;
      sum2 += (p - q).squaredNorm();
      residuals += 3;
    }
  }
  const double sigma2 = sum2 / std::max<long>(residuals - 6, 1);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eigen(jtj);
  const double condition = eigen.eigenvalues()(0) / eigen.eigenvalues()(5);
  out->covariance = sigma2 * jtj.inverse();
  out->information = jtj;
  out->reliable = true;
  out->message.clear();
  if (out->fitness < options.min_fitness) {
    out->reliable = false;
    out->message = "low fitness " + std::to_string(out->fitness) + " < " +
                   std::to_string(options.min_fitness) + ": little overlap, check the views";
  } else if (!(condition > 1e-12)) {
    out->reliable = false;
    out->message =
        "the overlap does not constrain all six degrees of freedom (a plane, a "
        "sphere or a cylinder slides on itself)";
  }
}

}  // namespace register_internal

Eigen::Isometry3d AlignLandmarks(std::span<const Eigen::Vector3d> source,
                                 std::span<const Eigen::Vector3d> target,
                                 double* rms_mm) {
  if (source.size() != target.size()) {
    FRINGE_THROW(InvalidArgumentError) << "landmarks: " << source.size() << " source and "
                                       << target.size() << " target points (one pair each)";
  }
  if (source.size() < 3) {
    FRINGE_THROW(InvalidArgumentError)
        << "landmarks: " << source.size() << " pairs; at least 3 non-collinear ones are needed";
  }
  const Eigen::Index n = static_cast<Eigen::Index>(source.size());
  Eigen::Matrix3Xd src(3, n), dst(3, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!source[i].allFinite() || !target[i].allFinite()) {
      FRINGE_THROW(InvalidArgumentError) << "landmarks: pair " << i << " is not finite";
    }
    src.col(i) = source[i];
    dst.col(i) = target[i];
  }
  const auto check_spread = [](const Eigen::Matrix3Xd& points, const char* which) {
    const Eigen::Matrix3Xd centred = points.colwise() - points.rowwise().mean();
    const Eigen::JacobiSVD<Eigen::Matrix3Xd> svd(centred);
    const Eigen::Vector3d s = svd.singularValues();
    if (!(s(1) > 1e-6 * std::max(s(0), 1e-300))) {
      FRINGE_THROW(InvalidArgumentError)
          << "landmarks: the " << which << " points are collinear (or coincide): no rotation "
          << "about their line can be determined";
    }
  };
  check_spread(src, "source");
  check_spread(dst, "target");
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.matrix() = Eigen::umeyama(src, dst, false);
  if (rms_mm != nullptr) {
    double sum2 = 0.0;
    for (Eigen::Index i = 0; i < n; ++i) sum2 += (pose * src.col(i) - dst.col(i)).squaredNorm();
    *rms_mm = std::sqrt(sum2 / static_cast<double>(n));
  }
  return pose;
}

}  // namespace fringe
