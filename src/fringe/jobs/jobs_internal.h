// What the job files share (not installed).
#pragma once

#include "fringe/core/error.h"
#include "fringe/io/file_util.h"
#include "fringe/io/json_util.h"
#include "fringe/sim/scene.h"

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <string>

namespace fringe::jobs_internal {

/// Writes a job's JSON report (2-space indent) to `path`, creating its folder; nothing when
/// `path` is empty. IoError naming the path on failure.
inline void WriteReport(const nlohmann::json& report, const std::filesystem::path& path) {
  if (path.empty()) return;
  io_internal::CreateParentFolder(path);
  io_internal::WriteJsonFile(report, path, 2);
}

/// A matrix as JSON rows: [[m00, m01, ...], ...].
inline nlohmann::json MatrixJson(const Eigen::MatrixXd& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    rows.push_back(row);
  }
  return rows;
}

/// A rigid pose from 4 JSON rows of 4 numbers (a fringe-pose/1 or fringe-poses/1 matrix).
/// Throws FormatError "<where>: expected 4 rows of 4 numbers", "<where>[r][c]: expected a
/// finite number" or "<where>: not a rigid motion (the 3×3 part is not a rotation)".
inline Eigen::Isometry3d RigidPoseFromJson(const nlohmann::json& rows, const std::string& where) {
  if (!rows.is_array() || rows.size() != 4) {
    FRINGE_THROW(FormatError) << where << ": expected 4 rows of 4 numbers";
  }
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r) {
    if (!rows[r].is_array() || rows[r].size() != 4) {
      FRINGE_THROW(FormatError) << where << ": expected 4 rows of 4 numbers";
    }
    for (int c = 0; c < 4; ++c) {
      const nlohmann::json& v = rows[r][c];
      if (!v.is_number() || !std::isfinite(v.get<double>())) {
        FRINGE_THROW(FormatError) << where << "[" << r << "][" << c
                                  << "]: expected a finite number";
      }
      m(r, c) = v.get<double>();
    }
  }
  const Eigen::Matrix3d rotation = m.topLeftCorner<3, 3>();
  if ((rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
      !(rotation.determinant() > 0.0) || !m.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1))) {
    FRINGE_THROW(FormatError) << where << ": not a rigid motion (the 3×3 part is not a rotation)";
  }
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.matrix() = m;
  return pose;
}

/// A built-in scene by name or a fringe-scene/1 file. Throws InvalidArgumentError naming the
/// built-in scenes when it is neither.
Scene LoadScene(const std::string& name);

}  // namespace fringe::jobs_internal
