#include "fringe/unwrap/order_growth.h"

#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/core/parallel.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <atomic>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

namespace fringe {

bool OrderGrowthOptions::IsValid(std::string* why) const {
  if (max_layers < 0) return Fail(why, "max_layers must be >= 0");
  if (min_predictions < 1 || min_predictions > 8)
    return Fail(why, "min_predictions must be in [1, 8]");
  if (!(tolerance_rad > 0.0f && tolerance_rad < static_cast<float>(std::numbers::pi))) {
    return Fail(why, "tolerance_rad must be in (0, π)");
  }
  return true;
}

long GrowFringeOrders(const cv::Mat_<float>& wrapped,
                      const cv::Mat_<uint8_t>& wrapped_valid,
                      cv::Mat_<float>* absolute,
                      cv::Mat_<uint8_t>* valid,
                      const OrderGrowthOptions& options,
                      const cv::Mat_<float>* temporal) {
  FRINGE_CHECK(absolute != nullptr && valid != nullptr) << "GrowFringeOrders: null map";
  FRINGE_CHECK(!wrapped.empty()) << "GrowFringeOrders: empty wrapped phase";
  FRINGE_CHECK(wrapped.size() == wrapped_valid.size() && wrapped.size() == absolute->size() &&
               wrapped.size() == valid->size())
      << "GrowFringeOrders: map sizes differ (wrapped " << wrapped.cols << "x" << wrapped.rows
      << ", absolute " << absolute->cols << "x" << absolute->rows << ")";
  FRINGE_CHECK(temporal == nullptr || temporal->size() == wrapped.size())
      << "GrowFringeOrders: map sizes differ (temporal " << temporal->cols << "x" << temporal->rows
      << ")";
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "GrowFringeOrders: " << why;

  // Candidates (usually a few % of the pixels) as a list.
  std::vector<int> candidates;
  std::vector<float> estimates;
  for (int y = 0; y < wrapped.rows; ++y) {
    const uint8_t* v = (*valid)[y];
    const uint8_t* wv = wrapped_valid[y];
    for (int x = 0; x < wrapped.cols; ++x) {
      if (!v[x] && wv[x]) {
        candidates.push_back(y * wrapped.cols + x);
        if (temporal) estimates.push_back((*temporal)(y, x));
      }
    }
  }
  return GrowFringeOrders(
      wrapped, &candidates, temporal ? &estimates : nullptr, absolute, valid, options);
}

long GrowFringeOrders(const cv::Mat_<float>& wrapped,
                      std::vector<int>* candidate_list,
                      std::vector<float>* temporal_list,
                      cv::Mat_<float>* absolute,
                      cv::Mat_<uint8_t>* valid,
                      const OrderGrowthOptions& options) {
  FRINGE_CHECK(absolute != nullptr && valid != nullptr && candidate_list != nullptr)
      << "GrowFringeOrders: null map";
  FRINGE_CHECK(wrapped.size() == absolute->size() && wrapped.size() == valid->size())
      << "GrowFringeOrders: map sizes differ (wrapped " << wrapped.cols << "x" << wrapped.rows
      << ", absolute " << absolute->cols << "x" << absolute->rows << ")";
  FRINGE_CHECK(temporal_list == nullptr || temporal_list->size() == candidate_list->size())
      << "GrowFringeOrders: " << temporal_list->size() << " temporal estimates for "
      << candidate_list->size() << " candidates";
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "GrowFringeOrders: " << why;
  const long total = static_cast<long>(wrapped.total());
  for (int index : *candidate_list) {
    FRINGE_CHECK(index >= 0 && index < total)
        << "GrowFringeOrders: candidate index " << index << " outside the " << wrapped.cols << "x"
        << wrapped.rows << " map";
  }

  static constexpr int kDirections[8][2] = {
      {-1, -1}, {-1, 0}, {-1, 1}, {0, -1}, {0, 1}, {1, -1}, {1, 0}, {1, 1}};
  const int rows = wrapped.rows, cols = wrapped.cols;
  // Each layer decides every candidate on the map as it was before the layer, then applies
  // the decisions.
  std::vector<int>& candidates = *candidate_list;
  const bool with_temporal = temporal_list != nullptr;
  std::vector<float> decided(candidates.size());
  long added_total = 0;
  for (int layer = 0; layer < options.max_layers && !candidates.empty(); ++layer) {
    const int n = static_cast<int>(candidates.size());
    tbb::parallel_for(tbb::blocked_range<int>(0, n, 256), [&](const tbb::blocked_range<int>& r) {
      for (int i = r.begin(); i < r.end(); ++i) {
        const int y = candidates[i] / cols, x = candidates[i] % cols;
        const float phi_wrapped = wrapped(y, x);
        int count = 0;
        float order = 0.0f;
        bool agree = true;
        float predictions[8];
        for (const auto& d : kDirections) {
          const int y1 = y + d[0], x1 = x + d[1], y2 = y + 2 * d[0], x2 = x + 2 * d[1];
          if (y2 < 0 || y2 >= rows || x2 < 0 || x2 >= cols) continue;
          if (!(*valid)(y1, x1) || !(*valid)(y2, x2)) continue;
          const float p = 2.0f * (*absolute)(y1, x1) - (*absolute)(y2, x2);
          const float k = std::nearbyint((p - phi_wrapped) / kTwoPiF);
          if (count > 0 && k != order) agree = false;
          order = k;
          predictions[count++] = p;
        }
        float result = std::numeric_limits<float>::quiet_NaN();
        if (agree && count >= options.min_predictions) {
          const float phi = phi_wrapped + kTwoPiF * order;
          bool close = true;
          for (int j = 0; j < count; ++j)
            close &= std::abs(phi - predictions[j]) < options.tolerance_rad;
          const bool agrees_with_temporal =
              !with_temporal ||
              std::abs(phi - (*temporal_list)[i]) < static_cast<float>(std::numbers::pi);
          if (close && agrees_with_temporal) result = phi;
        }
        decided[i] = result;
      }
    });
    // Apply, and keep the undecided candidates for the next ring.
    int kept = 0;
    long added = 0;
    for (int i = 0; i < n; ++i) {
      if (decided[i] == decided[i]) {
        const int y = candidates[i] / cols, x = candidates[i] % cols;
        (*absolute)(y, x) = decided[i];
        (*valid)(y, x) = 1;
        ++added;
      } else {
        if (with_temporal) (*temporal_list)[kept] = (*temporal_list)[i];
        candidates[kept++] = candidates[i];
      }
    }
    candidates.resize(kept);
    if (with_temporal) temporal_list->resize(kept);
    added_total += added;
    if (added == 0) break;
  }
  return added_total;
}

}  // namespace fringe
