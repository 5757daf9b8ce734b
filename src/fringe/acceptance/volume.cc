#include "fringe/acceptance/volume.h"

#include "fringe/core/error.h"

#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>

namespace fringe {
namespace {

// The pixel of `point` (device frame) when it projects inside the image `margin_px` from the
// border on the unfolded branch of the distortion (the ray of the pixel points back at it).
bool InsidePinholeImage(const PinholeModel& device, const Eigen::Vector3d& point, double margin) {
  if (!(point.z() > 0.0)) return false;
  const Eigen::Vector2d pixel = device.Project(point);
  if (!(pixel.x() >= margin && pixel.x() <= device.width - 1 - margin && pixel.y() >= margin &&
        pixel.y() <= device.height - 1 - margin)) {
    return false;
  }
  if (!device.HasDistortion()) return true;
  const Eigen::Vector3d ray = device.Ray(pixel);
  const Eigen::Vector2d normalized = point.head<2>() / point.z();
  return (ray.head<2>() - normalized).norm() <= 1e-6 * (1.0 + normalized.norm());
}

std::string PointText(const Eigen::Vector3d& p) {
  char buffer[96];
  std::snprintf(buffer, sizeof(buffer), "(%.4g, %.4g, %.4g)", p.x(), p.y(), p.z());
  return buffer;
}

// Where the camera's and the projector's optical axes pass closest: the midpoint of their
// common perpendicular. False when the axes are parallel or cross behind a device.
bool AxesCrossing(const Calibration& calibration, Eigen::Vector3d* crossing) {
  const PinholeModel& camera = calibration.camera;
  const Eigen::Vector3d a =
      camera.Ray(Eigen::Vector2d(camera.K(0, 2), camera.K(1, 2))).normalized();
  const Eigen::Vector3d c = calibration.ProjectorCenterInCamera();
  Eigen::Vector3d axis_p = Eigen::Vector3d::UnitZ();
  if (calibration.projector_lens == ProjectorLens::kPinhole) {
    const PinholeModel& projector = calibration.projector;
    axis_p = projector.Ray(Eigen::Vector2d(projector.K(0, 2), projector.K(1, 2)));
  }
  const Eigen::Vector3d b = (calibration.R.transpose() * axis_p).normalized();
  if (!a.allFinite() || !b.allFinite()) return false;
  const double d = a.dot(b);
  const double denominator = 1.0 - d * d;
  if (denominator < 1e-10) return false;
  const double s = (c.dot(a) - d * c.dot(b)) / denominator;
  const double t = s * d - c.dot(b);
  if (!(s > 0.0)) return false;
  if (calibration.projector_lens == ProjectorLens::kPinhole && !(t > 0.0)) return false;
  *crossing = 0.5 * (s * a + c + t * b);
  return crossing->z() > 0.0;
}

}  // namespace

bool MeasuringVolumeOptions::IsValid(std::string* why) const {
  const bool automatic = near_mm == 0.0 && far_mm == 0.0;
  if (!automatic &&
      !(std::isfinite(near_mm) && std::isfinite(far_mm) && near_mm > 0.0 && far_mm > near_mm)) {
    return Fail(why,
                "near_mm, far_mm: expected both 0 (automatic) or 0 < near_mm < far_mm, got " +
                    std::to_string(near_mm) + " and " + std::to_string(far_mm));
  }
  if (!(depth_fraction > 0.0 && depth_fraction <= 2.0)) {
    return Fail(why, "depth_fraction must be in (0, 2], got " + std::to_string(depth_fraction));
  }
  if (!(std::isfinite(border_margin_px) && border_margin_px >= 0.0)) {
    return Fail(
        why, "border_margin_px must be finite and >= 0, got " + std::to_string(border_margin_px));
  }
  return true;
}

Eigen::Vector3d MeasuringVolume::Corner(int i) const {
  return Eigen::Vector3d(
      (i & 1) ? max.x() : min.x(), (i & 2) ? max.y() : min.y(), (i & 4) ? max.z() : min.z());
}

Eigen::Vector3d MeasuringVolume::BodyDiagonal(int i) const {
  return (Corner(7 - i) - Corner(i)).normalized();
}

bool MeasuringVolume::Contains(const Eigen::Vector3d& point, double margin_mm) const {
  return (point.array() >= min.array() - margin_mm).all() &&
         (point.array() <= max.array() + margin_mm).all();
}

bool InsideBothFields(const Calibration& calibration,
                      const Eigen::Vector3d& point,
                      double margin_px) {
  if (!InsidePinholeImage(calibration.camera, point, margin_px)) return false;
  const Eigen::Vector3d in_projector = calibration.R * point + calibration.T;
  if (calibration.projector_lens == ProjectorLens::kPinhole) {
    return InsidePinholeImage(calibration.projector, in_projector, margin_px);
  }
  const PinholeModel& p = calibration.projector;
  const double u = p.K(0, 0) * in_projector.x() + p.K(0, 2);
  const double v = p.K(1, 1) * in_projector.y() + p.K(1, 2);
  return u >= margin_px && u <= p.width - 1 - margin_px && v >= margin_px &&
         v <= p.height - 1 - margin_px;
}

MeasuringVolume ComputeMeasuringVolume(const Calibration& calibration,
                                       const MeasuringVolumeOptions& options) {
  std::string why;
  if (!calibration.IsValid(&why))
    FRINGE_THROW(InvalidArgumentError) << "measuring volume: calibration: " << why;
  if (!options.IsValid(&why))
    FRINGE_THROW(InvalidArgumentError) << "measuring volume: MeasuringVolumeOptions: " << why;
  const PinholeModel& camera = calibration.camera;
  const double extent_x = camera.width / camera.K(0, 0);   // field width per mm of depth
  const double extent_y = camera.height / camera.K(1, 1);  // field height per mm of depth

  MeasuringVolume volume;
  double near_mm = options.near_mm;
  double far_mm = options.far_mm;
  if (near_mm == 0.0 && far_mm == 0.0) {
    Eigen::Vector3d crossing;
    if (!AxesCrossing(calibration, &crossing))
      FRINGE_THROW(InvalidArgumentError)
          << "measuring volume is empty: the optical axes of camera and projector do not cross "
             "in front of the camera (give near_mm and far_mm)";
    volume.working_distance_mm = crossing.z();
    const double depth = options.depth_fraction * std::min(extent_x, extent_y) * crossing.z();
    near_mm = crossing.z() - 0.5 * depth;
    far_mm = crossing.z() + 0.5 * depth;
    if (!(near_mm > 0.0))
      FRINGE_THROW(InvalidArgumentError)
          << "measuring volume is empty: the depth range reaches behind "
             "the camera (near "
          << near_mm << " mm; lower depth_fraction)";
  } else {
    volume.working_distance_mm = 0.5 * (near_mm + far_mm);
  }

  // The box of scale s: half sizes s·extent/2 about the principal ray at mid depth.
  const double mid = 0.5 * (near_mm + far_mm);
  const Eigen::Vector3d principal = camera.Ray(Eigen::Vector2d(camera.K(0, 2), camera.K(1, 2)));
  const Eigen::Vector2d center_xy = mid * principal.head<2>();
  const auto box = [&](double s) {
    MeasuringVolume b = volume;
    const Eigen::Vector2d half(0.5 * s * extent_x, 0.5 * s * extent_y);
    b.min << center_xy - half, near_mm;
    b.max << center_xy + half, far_mm;
    return b;
  };
  const auto fits = [&](double s) {
    const MeasuringVolume b = box(s);
    constexpr int kSamples = 17;  // per edge, ends included
    for (int i = 0; i < 8; ++i) {
      for (int axis = 0; axis < 3; ++axis) {
        if (i & (1 << axis)) continue;  // each edge once, from its lower corner
        const Eigen::Vector3d from = b.Corner(i);
        const Eigen::Vector3d to = b.Corner(i | (1 << axis));
        for (int k = 0; k < kSamples; ++k) {
          const double f = static_cast<double>(k) / (kSamples - 1);
          if (!InsideBothFields(calibration, from + f * (to - from), options.border_margin_px)) {
            return false;
          }
        }
      }
    }
    return true;
  };
  if (!fits(0.0))
    FRINGE_THROW(InvalidArgumentError)
        << "measuring volume is empty: the centre of the depth range "
        << PointText(Eigen::Vector3d(center_xy.x(), center_xy.y(), mid))
        << " mm is outside the camera's or the projector's field";
  double lo = 0.0;
  double hi = 2.0 * far_mm;  // twice the camera's own field at the far face: never fits
  while (hi - lo > 1e-4 * hi) {
    const double s = 0.5 * (lo + hi);
    (fits(s) ? lo : hi) = s;
  }
  if (!(lo > 0.0))
    FRINGE_THROW(InvalidArgumentError)
        << "measuring volume is empty: the camera's and the projector's fields "
           "share no box between "
        << near_mm << " and " << far_mm << " mm";
  return box(lo);
}

}  // namespace fringe
