#include "fringe/geometry/normals.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace fringe {
namespace {

constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();

}  // namespace

void ComputeMapNormals(const cv::Mat_<cv::Vec3f>& xyz, cv::Mat_<cv::Vec3f>* normals) {
  FRINGE_CHECK(normals != nullptr) << "ComputeMapNormals: normals";
  FRINGE_CHECK(normals->data == nullptr || normals->data != xyz.data)
      << "ComputeMapNormals: normals must not share xyz's buffer";
  const int height = xyz.rows, width = xyz.cols;
  normals->create(height, width);
  const cv::Vec3f nan3(kNaNf, kNaNf, kNaNf);
  if (height < 3 || width < 3) {
    normals->setTo(nan3);
    return;
  }
  ParallelForRows(height, [&](int row_begin, int row_end) {
    for (int y = row_begin; y < row_end; ++y) {
      cv::Vec3f* out = normals->ptr<cv::Vec3f>(y);
      if (y == 0 || y == height - 1) {
        std::fill(out, out + width, nan3);
        continue;
      }
      out[0] = out[width - 1] = nan3;
      const cv::Vec3f* up = xyz.ptr<cv::Vec3f>(y - 1);
      const cv::Vec3f* mid = xyz.ptr<cv::Vec3f>(y);
      const cv::Vec3f* down = xyz.ptr<cv::Vec3f>(y + 1);
      for (int x = 1; x < width - 1; ++x) {
        const float ax = mid[x + 1][0] - mid[x - 1][0], ay = mid[x + 1][1] - mid[x - 1][1],
                    az = mid[x + 1][2] - mid[x - 1][2];
        const float bx = down[x][0] - up[x][0], by = down[x][1] - up[x][1],
                    bz = down[x][2] - up[x][2];
        float nx = ay * bz - az * by, ny = az * bx - ax * bz, nz = ax * by - ay * bx;
        const float norm2 = nx * nx + ny * ny + nz * nz;
        // NaN neighbours propagate into n and fail the test; so does a vanishing product.
        const bool ok = norm2 > 0.0f && norm2 < std::numeric_limits<float>::infinity() &&
                        std::isfinite(mid[x][2]);
        const float toward = nx * mid[x][0] + ny * mid[x][1] + nz * mid[x][2];
        const float scale = (toward > 0.0f ? -1.0f : 1.0f) / std::sqrt(norm2);
        nx *= scale, ny *= scale, nz *= scale;
        out[x] = ok ? cv::Vec3f(nx, ny, nz) : nan3;
      }
    }
  });
}

cv::Mat_<cv::Vec3f> ComputeMapNormals(const cv::Mat_<cv::Vec3f>& xyz) {
  cv::Mat_<cv::Vec3f> normals;
  ComputeMapNormals(xyz, &normals);
  return normals;
}

}  // namespace fringe
