#include "fringe/sim/multiview.h"

#include "fringe/core/error.h"

#include <cmath>
#include <numbers>
#include <random>

namespace fringe {
namespace {

constexpr double kDegree = std::numbers::pi / 180.0;

}  // namespace

Scene PosedScene(const Scene& scene, const Eigen::Isometry3d& cam_from_world) {
  Scene posed = scene;
  const Eigen::Matrix3d r = cam_from_world.linear();
  for (Primitive& p : posed.objects) {
    p.center = cam_from_world * p.center;
    p.normal = r * p.normal;
    p.rotation = r * p.rotation;
  }
  return posed;
}

bool TurntableOptions::IsValid(std::string* why) const {
  if (views < 2) return Fail(why, "turntable.views must be >= 2, got " + std::to_string(views));
  if (!std::isfinite(start_deg) || !std::isfinite(step_deg)) {
    return Fail(why, "turntable.start_deg and step_deg must be finite");
  }
  if (!(angle_error_deg >= 0.0) || !std::isfinite(angle_error_deg)) {
    return Fail(why,
                "turntable.angle_error_deg must be >= 0, got " + std::to_string(angle_error_deg));
  }
  if (!axis.allFinite()) return Fail(why, "turntable.axis must be finite");
  if (center.hasNaN() ? !center.array().isNaN().all() : !center.allFinite()) {
    return Fail(why, "turntable.center must be finite (or NaN for the scene's centre)");
  }
  return true;
}

MultiviewPoses TurntablePoses(const Scene& scene, const TurntableOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << why;
  const double e = kTurntableElevationDeg * kDegree;
  const Eigen::Vector3d axis = options.axis.norm() > 0.0
                                   ? Eigen::Vector3d(options.axis.normalized())
                                   : Eigen::Vector3d(0.0, -std::cos(e), -std::sin(e));
  const Eigen::Vector3d center = options.center.hasNaN() ? scene.Center() : options.center;
  const double step = options.step_deg != 0.0 ? options.step_deg : 360.0 / options.views;
  std::mt19937_64 rng(options.seed);
  std::normal_distribution<double> error(0.0, 1.0);
  MultiviewPoses poses;
  const auto world_from_view = [&](double angle_deg) {
    Eigen::Isometry3d cam_from_world = Eigen::Isometry3d::Identity();
    cam_from_world.linear() = Eigen::AngleAxisd(angle_deg * kDegree, axis).toRotationMatrix();
    cam_from_world.translation() = center - cam_from_world.linear() * center;
    return cam_from_world.inverse();
  };
  for (int k = 0; k < options.views; ++k) {
    const double nominal = options.start_deg + step * k;
    const double actual = nominal + options.angle_error_deg * error(rng);
    poses.nominal_angles_deg.push_back(nominal);
    poses.angles_deg.push_back(actual);
    poses.nominal_world_from_view.push_back(world_from_view(nominal));
    poses.world_from_view.push_back(world_from_view(actual));
  }
  return poses;
}

MultiviewPoses ScannerPoses(const std::vector<Eigen::Isometry3d>& world_from_camera,
                            double rotation_error_deg,
                            double translation_error_mm,
                            uint64_t seed) {
  if (world_from_camera.size() < 2) {
    FRINGE_THROW(InvalidArgumentError)
        << "scanner poses: " << world_from_camera.size() << " poses; at least 2";
  }
  if (!(rotation_error_deg >= 0.0) || !(translation_error_mm >= 0.0)) {
    FRINGE_THROW(InvalidArgumentError) << "scanner poses: pose errors must be >= 0";
  }
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  MultiviewPoses poses;
  for (size_t k = 0; k < world_from_camera.size(); ++k) {
    const Eigen::Isometry3d& pose = world_from_camera[k];
    const Eigen::Matrix3d r = pose.linear();
    if (!pose.matrix().allFinite() || !(r.transpose() * r).isIdentity(1e-6) ||
        !(r.determinant() > 0.0)) {
      FRINGE_THROW(InvalidArgumentError) << "scanner poses[" << k << "]: not a rigid motion";
    }
    Eigen::Isometry3d error = Eigen::Isometry3d::Identity();
    const Eigen::Vector3d axis(g(rng), g(rng), g(rng));
    error.linear() = Eigen::AngleAxisd(rotation_error_deg * g(rng) * kDegree, axis.normalized())
                         .toRotationMatrix();
    error.translation() = translation_error_mm * Eigen::Vector3d(g(rng), g(rng), g(rng));
    poses.world_from_view.push_back(pose);
    poses.nominal_world_from_view.push_back(pose * error);
  }
  return poses;
}

}  // namespace fringe
