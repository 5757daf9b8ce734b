#include "fringe/unwrap/order_outliers.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"

#include <algorithm>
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

namespace {

// The decisions of one row on a map that is NaN wherever it is invalid: drop[x] = 1 for the
// valid pixels no direction confirms. `best` is a W-float scratch row.
void DecideRow(const cv::Mat_<float>& phase,
               const cv::Mat_<uint8_t>& valid,
               int y,
               const OrderOutlierOptions& options,
               float* best,
               uint8_t* drop,
               long* dropped,
               long* contradicted) {
  static constexpr int kDirections[8][2] = {
      {-1, -1}, {-1, 0}, {-1, 1}, {0, -1}, {0, 1}, {1, -1}, {1, 0}, {1, 1}};
  const int rows = phase.rows, cols = phase.cols;
  const float tolerance = options.tolerance_rad;
  const float inf = std::numeric_limits<float>::infinity();
  const float* c = phase[y];
  const uint8_t* v = valid[y];
  // best[x]: smallest |Φ(p) - extrapolation| over the usable directions (inf: none). A pixel
  // is decided as soon as one direction confirms it, so each block of the row stops trying
  // directions once all its valid pixels are confirmed (on a smooth surface after one or two):
  // the decisions are those of trying all eight.
  constexpr int kBlock = 128;
  for (int x0 = 0; x0 < cols; x0 += kBlock) {
    const int x1 = std::min(cols, x0 + kBlock);
    std::fill(best + x0, best + x1, inf);
    for (const auto& d : kDirections) {
      const int y_2 = y + 2 * d[0];
      if (y_2 < 0 || y_2 >= rows) continue;
      const float* r1 = phase[y + d[0]] + d[1];
      const float* r2 = phase[y_2] + 2 * d[1];
      const int x_begin = std::max(x0, -2 * d[1]);
      const int x_end = std::min(x1, cols - 2 * d[1]);
      for (int x = x_begin; x < x_end; ++x) {
        const float e = std::abs(c[x] - (2.0f * r1[x] - r2[x]));
        best[x] = e < best[x] ? e : best[x];  // NaN compares false: unusable directions drop out
      }
      unsigned open = 0;  // valid pixels not confirmed yet (an OR reduction vectorises)
      for (int x = x0; x < x1; ++x) open |= v[x] & static_cast<unsigned>(!(best[x] < tolerance));
      if (open == 0) break;
    }
  }
  long local = 0, local_contradicted = 0;
  for (int x = 0; x < cols; ++x) {
    const bool usable = best[x] < inf;
    const bool out = v[x] && !(best[x] < tolerance) && (usable || options.drop_unverifiable);
    drop[x] = out ? 1 : 0;
    local += out ? 1 : 0;
    local_contradicted += out && usable ? 1 : 0;
  }
  *dropped += local;
  *contradicted += local_contradicted;
}

}  // namespace

long FindOrderOutliers(cv::Mat_<float>* phase,
                       const cv::Mat_<uint8_t>& valid_map,
                       cv::Mat_<uint8_t>* unconfirmed,
                       const OrderOutlierOptions& options,
                       long* contradicted) {
  const cv::Mat_<uint8_t>* valid = &valid_map;
  FRINGE_CHECK(unconfirmed != nullptr) << "FindOrderOutliers: null output mask";
  FRINGE_CHECK(phase != nullptr) << "order outliers: null map";
  FRINGE_CHECK(!phase->empty()) << "order outliers: empty phase map";
  FRINGE_CHECK(phase->size() == valid->size())
      << "order outliers: phase " << phase->cols << "x" << phase->rows << " but valid "
      << valid->cols << "x" << valid->rows;
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "order outliers: " << why;

  const int rows = phase->rows, cols = phase->cols;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  // Pass 1: invalid pixels carry NaN, so a direction with an invalid member yields NaN.
  ParallelForRows(rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      float* p = (*phase)[y];
      const uint8_t* v = (*valid)[y];
      for (int x = 0; x < cols; ++x) {
        if (!v[x] && p[x] == p[x]) p[x] = nan;  // writes only where needed: usually nowhere
      }
    }
  });
  // Pass 2: decisions on the map as it is now (read only), into a removal mask.
  cv::Mat_<uint8_t>& remove = *unconfirmed;
  remove.create(rows, cols);
  std::atomic<long> removed{0}, disagreeing{0};
  ParallelForRows(rows, [&](int y0, int y1) {
    std::vector<float> best(cols);
    long local = 0, local_disagreeing = 0;
    for (int y = y0; y < y1; ++y) {
      DecideRow(*phase, *valid, y, options, best.data(), remove[y], &local, &local_disagreeing);
    }
    removed += local;
    disagreeing += local_disagreeing;
  });
  if (contradicted) *contradicted = disagreeing.load();
  return removed.load();
}

long ListOrderOutliers(const cv::Mat_<float>& phase,
                       const cv::Mat_<uint8_t>& valid,
                       std::vector<int>* unconfirmed,
                       const OrderOutlierOptions& options,
                       long* contradicted) {
  FRINGE_CHECK(unconfirmed != nullptr) << "ListOrderOutliers: null output list";
  FRINGE_CHECK(!phase.empty()) << "order outliers: empty phase map";
  FRINGE_CHECK(phase.size() == valid.size())
      << "order outliers: phase " << phase.cols << "x" << phase.rows << " but valid " << valid.cols
      << "x" << valid.rows;
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "order outliers: " << why;
  const int rows = phase.rows, cols = phase.cols;
  // Per row, the flat indices of its unconfirmed pixels (rows in order when merged).
  std::vector<std::vector<int>> found(rows);
  std::atomic<long> disagreeing{0};
  ParallelForRows(rows, [&](int y0, int y1) {
    std::vector<float> best(cols);
    std::vector<uint8_t> drop(cols);
    long local = 0, local_disagreeing = 0;
    for (int y = y0; y < y1; ++y) {
      const long before = local;
      DecideRow(phase, valid, y, options, best.data(), drop.data(), &local, &local_disagreeing);
      if (local == before) continue;
      for (int x = 0; x < cols; ++x) {
        if (drop[x]) found[y].push_back(y * cols + x);
      }
    }
    disagreeing += local_disagreeing;
  });
  unconfirmed->clear();
  for (const std::vector<int>& row : found) {
    unconfirmed->insert(unconfirmed->end(), row.begin(), row.end());
  }
  if (contradicted) *contradicted = disagreeing.load();
  return static_cast<long>(unconfirmed->size());
}

void InvalidatePixels(std::span<const int> indices,
                      cv::Mat_<float>* phase,
                      cv::Mat_<uint8_t>* valid) {
  FRINGE_CHECK(phase != nullptr && valid != nullptr) << "InvalidatePixels: null map";
  FRINGE_CHECK(phase->size() == valid->size()) << "InvalidatePixels: map sizes differ";
  const long total = static_cast<long>(phase->total());
  float* p = phase->ptr<float>();
  uint8_t* v = valid->ptr<uint8_t>();
  FRINGE_CHECK(phase->isContinuous() && valid->isContinuous())
      << "InvalidatePixels: maps must be continuous";
  for (int i : indices) {
    FRINGE_CHECK(i >= 0 && i < total) << "InvalidatePixels: index " << i << " outside the map";
    p[i] = std::numeric_limits<float>::quiet_NaN();
    v[i] = 0;
  }
}

long RemoveOrderOutliers(cv::Mat_<float>* phase,
                         cv::Mat_<uint8_t>* valid,
                         const OrderOutlierOptions& options) {
  FRINGE_CHECK(phase != nullptr && valid != nullptr) << "RemoveOrderOutliers: null map";
  cv::Mat_<uint8_t> remove;
  const long removed = FindOrderOutliers(phase, *valid, &remove, options);
  if (removed > 0) InvalidatePixels(remove, phase, valid);
  return removed;
}
void InvalidatePixels(const cv::Mat_<uint8_t>& mask,
                      cv::Mat_<float>* phase,
                      cv::Mat_<uint8_t>* valid) {
  FRINGE_CHECK(phase != nullptr && valid != nullptr) << "InvalidatePixels: null map";
  FRINGE_CHECK(mask.size() == phase->size() && mask.size() == valid->size())
      << "InvalidatePixels: map sizes differ";
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const int cols = phase->cols;
  ParallelForRows(phase->rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      float* p = (*phase)[y];
      uint8_t* v = (*valid)[y];
      const uint8_t* r = mask[y];
      for (int x = 0; x < cols; ++x) {
        if (r[x]) v[x] = 0, p[x] = nan;
      }
    }
  });
}

}  // namespace fringe
