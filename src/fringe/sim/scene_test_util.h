// Small scenes for the sim tests (not installed).
#pragma once

#include "fringe/sim/scene.h"

#include <Eigen/Geometry>

#include <iomanip>
#include <sstream>
#include <string>

namespace fringe::testing {

/// A number with 4 significant digits, for failure messages.
inline std::string Sci(double v) {
  std::ostringstream s;
  s << std::setprecision(4) << v;
  return s.str();
}

/// A 160×120 camera (f = 200 px, mild distortion) and a 160×100 projector (f = 130 px, mild
/// distortion) 60 mm to its right, aimed at `aim` (camera frame, mm).
inline Calibration SmallCalibration(const Eigen::Vector3d& aim = Eigen::Vector3d(0, 0, 300)) {
  Calibration c;
  c.camera.width = 160;
  c.camera.height = 120;
  c.camera.K << 200.0, 0.0, 79.5, 0.0, 200.0, 59.5, 0.0, 0.0, 1.0;
  c.camera.dist = {-0.02, 0.005, 0.0002, -0.0001, 0.0};
  c.projector.width = 160;
  c.projector.height = 100;
  c.projector.K << 130.0, 0.0, 79.5, 0.0, 130.0, 49.5, 0.0, 0.0, 1.0;
  c.projector.dist = {-0.01, 0.002, 0.0, 0.0, 0.0};
  const Eigen::Vector3d center(60.0, 0.0, 0.0);
  const Eigen::Vector3d z = (aim - center).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  c.R.row(0) = x;
  c.R.row(1) = y;
  c.R.row(2) = z;
  c.T = -c.R * center;
  return c;
}

inline Primitive TestPlane(const Eigen::Vector3d& point, const Eigen::Vector3d& normal) {
  Primitive p;
  p.name = "plane";
  p.kind = PrimitiveKind::kPlane;
  p.center = point;
  p.normal = normal;
  return p;
}

inline Primitive TestSphere(const Eigen::Vector3d& center, double radius) {
  Primitive p;
  p.name = "sphere";
  p.kind = PrimitiveKind::kSphere;
  p.center = center;
  p.radius = radius;
  return p;
}

inline Primitive TestBox(const Eigen::Vector3d& center,
                         const Eigen::Vector3d& size,
                         const Eigen::Matrix3d& rotation) {
  Primitive p;
  p.name = "box";
  p.kind = PrimitiveKind::kBox;
  p.center = center;
  p.size = size;
  p.rotation = rotation;
  return p;
}

/// A slightly tilted plane at ≈ 300 mm filling the small camera's view, fully lit.
inline Scene SmallPlaneScene() {
  Scene scene;
  scene.calibration = SmallCalibration();
  scene.objects.push_back(
      TestPlane(Eigen::Vector3d(0, 0, 300), Eigen::Vector3d(0.1, -0.05, -1.0).normalized()));
  return scene;
}

}  // namespace fringe::testing
