#include "fringe/unwrap/order_growth.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"

#include <atomic>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

namespace fringe {

bool OrderGrowthOptions::IsValid(std::string* why) const {
  auto fail = [&](const char* message) {
    if (why) *why = message;
    return false;
  };
  if (max_layers < 0) return fail("max_layers must be >= 0");
  if (min_predictions < 1 || min_predictions > 8) return fail("min_predictions must be in [1, 8]");
  if (!(tolerance_rad > 0.0f && tolerance_rad < static_cast<float>(std::numbers::pi))) {
    return fail("tolerance_rad must be in (0, π)");
  }
  return true;
}

long GrowFringeOrders(const cv::Mat_<float>& wrapped,
                      const cv::Mat_<uint8_t>& wrapped_valid,
                      cv::Mat_<float>* absolute,
                      cv::Mat_<uint8_t>* valid,
                      const OrderGrowthOptions& options) {
  FRINGE_CHECK(absolute != nullptr && valid != nullptr) << "GrowFringeOrders: null map";
  FRINGE_CHECK(!wrapped.empty()) << "GrowFringeOrders: empty wrapped phase";
  FRINGE_CHECK(wrapped.size() == wrapped_valid.size() && wrapped.size() == absolute->size() &&
               wrapped.size() == valid->size())
      << "GrowFringeOrders: map sizes differ (wrapped " << wrapped.cols << "x" << wrapped.rows
      << ", absolute " << absolute->cols << "x" << absolute->rows << ")";
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "GrowFringeOrders: " << why;

  static constexpr int kDirections[8][2] = {{-1, -1}, {-1, 0}, {-1, 1}, {0, -1},
                                            {0, 1},   {1, -1}, {1, 0},  {1, 1}};
  constexpr float kTwoPi = static_cast<float>(2.0 * std::numbers::pi);
  const int rows = wrapped.rows, cols = wrapped.cols;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int y = 0; y < rows; ++y) {  // invalid pixels carry NaN (predictions through them fail)
    float* a = (*absolute)[y];
    const uint8_t* v = (*valid)[y];
    for (int x = 0; x < cols; ++x) a[x] = v[x] ? a[x] : nan;
  }
  cv::Mat_<float> next = absolute->clone();
  long added_total = 0;
  for (int layer = 0; layer < options.max_layers; ++layer) {
    std::atomic<long> added{0};
    ParallelForRows(rows, [&](int y0, int y1) {
      long local = 0;
      for (int y = y0; y < y1; ++y) {
        const float* a = (*absolute)[y];
        const float* w = wrapped[y];
        const uint8_t* wv = wrapped_valid[y];
        float* out = next[y];
        for (int x = 0; x < cols; ++x) {
          if (a[x] == a[x] || !wv[x]) continue;  // already absolute, or no wrapped phase
          int count = 0;
          float order = 0.0f;
          bool agree = true;
          float predictions[8];
          for (const auto& d : kDirections) {
            const int y2 = y + 2 * d[0], x2 = x + 2 * d[1];
            if (y2 < 0 || y2 >= rows || x2 < 0 || x2 >= cols) continue;
            const float p = 2.0f * (*absolute)(y + d[0], x + d[1]) - (*absolute)(y2, x2);
            if (p != p) continue;
            const float k = std::nearbyint((p - w[x]) / kTwoPi);
            if (count > 0 && k != order) agree = false;
            order = k;
            predictions[count++] = p;
          }
          if (!agree || count < options.min_predictions) continue;
          const float phi = w[x] + kTwoPi * order;
          bool close = true;
          for (int i = 0; i < count; ++i) close &= std::abs(phi - predictions[i]) < options.tolerance_rad;
          if (!close) continue;
          out[x] = phi;
          ++local;
        }
      }
      added += local;
    });
    if (added.load() == 0) break;
    added_total += added.load();
    next.copyTo(*absolute);
  }
  for (int y = 0; y < rows; ++y) {
    const float* a = (*absolute)[y];
    uint8_t* v = (*valid)[y];
    for (int x = 0; x < cols; ++x) v[x] = a[x] == a[x] ? 1 : 0;
  }
  return added_total;
}

}  // namespace fringe
