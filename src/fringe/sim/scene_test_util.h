// Small scenes for the sim tests (not installed).
#pragma once

#include "fringe/pattern/pattern.h"
#include "fringe/sim/scene.h"

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cmath>
#include <iomanip>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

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

/// The DN of pixel (x, y) of an 8- or 16-bit image.
inline double PixelDn(const cv::Mat& image, int x, int y) {
  return image.depth() == CV_8U ? image.at<uint8_t>(y, x) : image.at<uint16_t>(y, x);
}

/// A narrow-field camera (f = 2000 px, 160 × 120) and an 800 × 600 projector (f = 2000 px) 60 mm
/// to its right aimed at (0, 0, 300): camera pixel ≈ projector pixel ≈ 0.15 mm at 300 mm.
inline Calibration NarrowCalibration(int proj_w = 800, int proj_h = 600, double proj_f = 2000.0) {
  Calibration c;
  c.camera.width = 160;
  c.camera.height = 120;
  c.camera.K << 2000.0, 0.0, 79.5, 0.0, 2000.0, 59.5, 0.0, 0.0, 1.0;
  c.projector.width = proj_w;
  c.projector.height = proj_h;
  c.projector.K << proj_f, 0.0, (proj_w - 1) / 2.0, 0.0, proj_f, (proj_h - 1) / 2.0, 0.0, 0.0, 1.0;
  const Eigen::Vector3d center(60.0, 0.0, 0.0), aim(0.0, 0.0, 300.0);
  const Eigen::Vector3d z = (aim - center).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized();
  c.R.row(0) = x;
  c.R.row(1) = z.cross(x);
  c.R.row(2) = z;
  c.T = -c.R * center;
  return c;
}

/// A plane facing the camera at z = 300 mm, noise-free 16-bit, no ambient, no black level.
inline Scene FrontalPlaneScene() {
  Scene scene;
  scene.calibration = NarrowCalibration();
  scene.objects.push_back(TestPlane(Eigen::Vector3d(0, 0, 300), Eigen::Vector3d(0, 0, -1)));
  scene.sensor.bit_depth = 16;
  scene.sensor.noise_sigma_dn = 0.0;
  scene.illumination.projector_dn = 40000.0;
  scene.illumination.ambient_dn = 0.0;
  scene.illumination.black_level = 0.0;
  scene.illumination.inverse_square_falloff = false;
  return scene;
}

/// N-step least squares (nominal shifts 2πk/N): wrapped phase and modulation B per pixel.
struct Fit {
  cv::Mat_<float> phase, modulation;
};
inline Fit FitNStep(const std::vector<cv::Mat>& images, int n) {
  Fit fit;
  fit.phase.create(images[0].size());
  fit.modulation.create(images[0].size());
  for (int y = 0; y < images[0].rows; ++y) {
    for (int x = 0; x < images[0].cols; ++x) {
      double s = 0.0, c = 0.0;
      for (int k = 0; k < n; ++k) {
        const double i = PixelDn(images[k], x, y), d = 2.0 * std::numbers::pi * k / n;
        s += i * std::sin(d);
        c += i * std::cos(d);
      }
      fit.phase(y, x) = static_cast<float>(std::atan2(-s, c));
      fit.modulation(y, x) = static_cast<float>(2.0 / n * std::hypot(s, c));
    }
  }
  return fit;
}

/// An N-step sinusoid sequence of `periods` periods (shifts 2πk/N).
inline std::vector<PatternSpec> NStep(int n, double periods, Axis axis = Axis::kX) {
  return MakeSinusoidSet(axis, std::vector<double>{periods}, n);
}

/// Pixels away from the border (defocus and footprints reach beyond it).
inline bool Inner(const cv::Mat& m, int x, int y, int margin = 10) {
  return x >= margin && y >= margin && x < m.cols - margin && y < m.rows - margin;
}

}  // namespace fringe::testing
