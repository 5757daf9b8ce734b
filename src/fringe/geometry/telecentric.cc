#include "fringe/geometry/telecentric.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"

#include <Eigen/LU>

#include <cmath>
#include <limits>
#include <sstream>

namespace fringe {

Eigen::Vector2d ProjectTelecentric(const Calibration& c, const Eigen::Vector3d& point) {
  const Eigen::Vector3d p = c.R * point + c.T;
  return {c.projector.K(0, 0) * p.x() + c.projector.K(0, 2),
          c.projector.K(1, 1) * p.y() + c.projector.K(1, 2)};
}

bool IsValidTelecentric(const Calibration& c, std::string* why) {
  std::string sub;
  if (c.projector_lens != ProjectorLens::kTelecentric) {
    return Fail(why, "projector_lens: expected telecentric");
  }
  if (!c.camera.IsValid(&sub)) return Fail(why, "camera: " + sub);
  const Eigen::Matrix3d& K = c.projector.K;
  if (!(std::isfinite(K(0, 0)) && K(0, 0) > 0 && std::isfinite(K(1, 1)) && K(1, 1) > 0)) {
    return Fail(why, "projector.K: magnifications m_x, m_y (px/mm) must be finite and > 0");
  }
  if (K(0, 1) != 0 || K(1, 0) != 0 || !std::isfinite(K(0, 2)) || !std::isfinite(K(1, 2))) {
    return Fail(why, "projector.K: expected [[m_x, 0, c_x], [0, m_y, c_y], [0, 0, 1]]");
  }
  if (!c.projector.dist.empty()) {
    return Fail(why, "projector.dist: a telecentric projector has no distortion terms here");
  }
  if (c.projector.width <= 0 || c.projector.height <= 0)
    return Fail(why, "projector: size must be > 0");
  if ((c.R.transpose() * c.R - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
      c.R.determinant() <= 0) {
    return Fail(why, "R: not a rotation");
  }
  if (!c.T.allFinite()) return Fail(why, "T: must be finite");
  return true;
}

TelecentricTriangulator::TelecentricTriangulator(const Calibration& calibration,
                                                 ProjectorCoordinate coordinate,
                                                 const TriangulatorOptions& options)
    : calibration_(calibration), coordinate_(coordinate), options_(options) {
  std::string why;
  FRINGE_CHECK(IsValidTelecentric(calibration, &why)) << "telecentric calibration: " << why;
  FRINGE_CHECK(options.IsValid(&why)) << "triangulator options: " << why;
  width_ = calibration.camera.width;
  height_ = calibration.camera.height;
  const int c = coordinate == ProjectorCoordinate::kColumn ? 0 : 1;
  const double m = calibration.projector.K(c, c);
  offset_ = calibration.projector.K(c, 2) + m * calibration.T(c);
  extent_ = c == 0 ? calibration.projector.width : calibration.projector.height;
  const Eigen::Vector3d row = m * calibration.R.row(c).transpose();
  table_.assign(static_cast<size_t>(width_) * height_ * 3, std::numeric_limits<float>::quiet_NaN());
  ParallelForRows(height_, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      for (int x = 0; x < width_; ++x) {
        const Eigen::Vector3d r = calibration_.camera.Ray(Eigen::Vector2d(x, y));
        float* t = &table_[(static_cast<size_t>(y) * width_ + x) * 3];
        const double a = row.dot(r);
        if (!r.allFinite() || std::abs(a) < 1e-12) continue;
        t[0] = static_cast<float>(r.x());
        t[1] = static_cast<float>(r.y());
        t[2] = static_cast<float>(1.0 / a);
      }
    }
  });
}

void TelecentricTriangulator::Triangulate(const cv::Mat_<float>& coord,
                                          const cv::Mat_<uint8_t>& valid_in,
                                          cv::Mat_<cv::Vec3f>* xyz,
                                          cv::Mat_<uint8_t>* valid_out) const {
  FRINGE_CHECK(xyz != nullptr) << "telecentric triangulation: xyz";
  FRINGE_CHECK(coord.rows == height_ && coord.cols == width_)
      << "telecentric triangulation: projector_coord " << coord.cols << "x" << coord.rows
      << ", expected the camera size " << width_ << "x" << height_;
  FRINGE_CHECK(valid_in.empty() || valid_in.size() == coord.size())
      << "telecentric triangulation: valid_in size differs";
  if (xyz->rows != height_ || xyz->cols != width_) xyz->create(height_, width_);
  if (valid_out != nullptr && (valid_out->rows != height_ || valid_out->cols != width_)) {
    valid_out->create(height_, width_);
  }
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float lo = -0.5f, hi = extent_ - 0.5f;
  const float zmin = static_cast<float>(options_.min_depth_mm);
  const float zmax = static_cast<float>(options_.max_depth_mm);
  const float off = static_cast<float>(offset_);
  ParallelForRows(height_, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const float* u = coord[y];
      const uint8_t* vin = valid_in.empty() ? nullptr : valid_in[y];
      const float* t = &table_[static_cast<size_t>(y) * width_ * 3];
      cv::Vec3f* out = (*xyz)[y];
      uint8_t* vo = valid_out != nullptr ? (*valid_out)[y] : nullptr;
      for (int x = 0; x < width_; ++x) {
        const float z = (u[x] - off) * t[3 * x + 2];
        const bool ok = (vin == nullptr || vin[x] != 0) && u[x] >= lo && u[x] <= hi && z >= zmin &&
                        z <= zmax;  // NaN fails every comparison
        out[x] = ok ? cv::Vec3f(z * t[3 * x], z * t[3 * x + 1], z) : cv::Vec3f(nan, nan, nan);
        if (vo != nullptr) vo[x] = ok ? 1 : 0;
      }
    }
  });
}

PointMap TelecentricTriangulator::Triangulate(const cv::Mat_<float>& coord,
                                              const cv::Mat_<uint8_t>& valid_in) const {
  PointMap map;
  Triangulate(coord, valid_in, &map.xyz, &map.valid);
  return map;
}

}  // namespace fringe
