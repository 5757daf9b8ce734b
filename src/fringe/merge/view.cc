#include "fringe/merge/view.h"

#include "fringe/core/error.h"
#include "fringe/merge/merge_internal.h"

#include <cmath>
#include <string>

namespace fringe {
namespace {

std::string SizeAndType(const cv::Mat& m) {
  static const char* const kDepths[] = {"8U", "8S", "16U", "16S", "32S", "32F", "64F", "16F"};
  return std::to_string(m.rows) + "×" + std::to_string(m.cols) + " CV_" + kDepths[m.depth()] + "C" +
         std::to_string(m.channels());
}

}  // namespace

namespace merge_internal {

cv::Mat MergeablePixels(const MergeView& view) {
  cv::Mat usable = UsablePixels(view.map);
  if (view.sigma.empty()) return usable;
  for (int r = 0; r < usable.rows; ++r) {
    std::uint8_t* u = usable.ptr<std::uint8_t>(r);
    const float* s = view.sigma.ptr<float>(r);
    for (int c = 0; c < usable.cols; ++c) {
      if (!(std::isfinite(s[c]) && s[c] > 0.0f)) u[c] = 0;
    }
  }
  return usable;
}

}  // namespace merge_internal

void CheckMergeView(const MergeView& view, int index, bool needs_camera) {
  const std::string what = "merge: view " + std::to_string(index);
  CheckOrganizedMap(view.map, what);
  const cv::Mat& xyz = view.map.xyz;
  if (!view.sigma.empty() && (view.sigma.type() != CV_32FC1 || view.sigma.size() != xyz.size())) {
    FRINGE_THROW(InvalidArgumentError) << what << ": sigma must be " << xyz.rows << "×" << xyz.cols
                                       << " CV_32FC1 like the map, got " << SizeAndType(view.sigma);
  }
  if (!view.world_from_view.matrix().allFinite()) {
    FRINGE_THROW(InvalidArgumentError) << what << ": world_from_view is not finite";
  }
  const Eigen::Matrix3d rotation = view.world_from_view.linear();
  const double orthogonality =
      (rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).norm();
  const Eigen::RowVector4d last_row = view.world_from_view.matrix().row(3);
  if (orthogonality > 1e-6 || rotation.determinant() <= 0.0 ||
      (last_row - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 0.0) {
    FRINGE_THROW(InvalidArgumentError)
        << what
        << ": world_from_view is not a rotation and translation (|RᵀR − I| = " << orthogonality
        << ", det R = " << rotation.determinant() << ")";
  }
  if (!view.view.viewpoint.allFinite() || !view.view.direction.allFinite()) {
    FRINGE_THROW(InvalidArgumentError) << what << ": view.viewpoint is not finite";
  }
  if (view.view.direction.squaredNorm() > 0.0f) {
    FRINGE_THROW(InvalidArgumentError)
        << what << ": telecentric views (view.direction) are not supported";
  }
  if (needs_camera) {
    std::string why;
    if (!view.camera.IsValid(&why))
      FRINGE_THROW(InvalidArgumentError) << what << ": camera: " << why;
    if (view.camera.width != xyz.cols || view.camera.height != xyz.rows) {
      FRINGE_THROW(InvalidArgumentError)
          << what << ": camera is " << view.camera.width << "×" << view.camera.height
          << " px but the map is " << xyz.cols << "×" << xyz.rows;
    }
  }
  if (cv::countNonZero(merge_internal::MergeablePixels(view)) == 0) {
    FRINGE_THROW(InvalidArgumentError) << what << " has no valid points";
  }
}

}  // namespace fringe
