#include "fringe/unwrap/order_outliers.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"

#include <atomic>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

namespace fringe {

bool OrderOutlierOptions::IsValid(std::string* why) const {
  if (!(tolerance_rad > 0.0f && tolerance_rad < static_cast<float>(std::numbers::pi))) {
    if (why) *why = "tolerance_rad must be in (0, π)";
    return false;
  }
  return true;
}

long RemoveOrderOutliers(cv::Mat_<float>* phase,
                         cv::Mat_<uint8_t>* valid,
                         const OrderOutlierOptions& options) {
  FRINGE_CHECK(phase != nullptr && valid != nullptr) << "RemoveOrderOutliers: null map";
  FRINGE_CHECK(!phase->empty()) << "RemoveOrderOutliers: empty phase map";
  FRINGE_CHECK(phase->size() == valid->size())
      << "RemoveOrderOutliers: phase " << phase->cols << "x" << phase->rows << " but valid "
      << valid->cols << "x" << valid->rows;
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "RemoveOrderOutliers: " << why;

  const int rows = phase->rows, cols = phase->cols;
  // Decisions on a copy of the entry state; invalid pixels are NaN there, so a direction
  // with an invalid member yields NaN and is not usable.
  cv::Mat_<float> in(rows, cols);
  ParallelForRows(rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const float* p = (*phase)[y];
      const uint8_t* v = (*valid)[y];
      float* o = in[y];
      for (int x = 0; x < cols; ++x) o[x] = v[x] ? p[x] : std::numeric_limits<float>::quiet_NaN();
    }
  });
  static constexpr int kDirections[8][2] = {{-1, -1}, {-1, 0}, {-1, 1}, {0, -1},
                                            {0, 1},   {1, -1}, {1, 0},  {1, 1}};
  const float tolerance = options.tolerance_rad;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::atomic<long> removed{0};
  ParallelForRows(rows, [&](int y0, int y1) {
    std::vector<uint8_t> usable(cols), confirmed(cols);
    long local = 0;
    for (int y = y0; y < y1; ++y) {
      std::fill(usable.begin(), usable.end(), 0);
      std::fill(confirmed.begin(), confirmed.end(), 0);
      const float* c = in[y];
      for (const auto& d : kDirections) {
        const int y_1 = y + d[0], y_2 = y + 2 * d[0];
        if (y_2 < 0 || y_2 >= rows) continue;
        const float* r1 = in[y_1];
        const float* r2 = in[y_2];
        const int x_begin = std::max(0, -2 * d[1]);
        const int x_end = std::min(cols, cols - 2 * d[1]);
        for (int x = x_begin; x < x_end; ++x) {
          const float e = c[x] - (2.0f * r1[x + d[1]] - r2[x + 2 * d[1]]);
          const bool finite = e == e;  // NaN when any member is invalid
          usable[x] |= finite;
          confirmed[x] |= finite && std::abs(e) < tolerance;
        }
      }
      float* p = (*phase)[y];
      uint8_t* v = (*valid)[y];
      for (int x = 0; x < cols; ++x) {
        if (!v[x] || confirmed[x]) continue;
        if (usable[x] || options.drop_unverifiable) {
          v[x] = 0;
          p[x] = nan;
          ++local;
        }
      }
    }
    removed += local;
  });
  return removed.load();
}

}  // namespace fringe
