#include "fringe/unwrap/order_consistency.h"

#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/core/parallel.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>
#include <numbers>
#include <sstream>
#include <vector>

namespace fringe {
namespace {

constexpr float kFourPi = static_cast<float>(4.0 * std::numbers::pi);
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr int kMaxRadius = 7;
// Orders beyond this are not considered (float rint of larger values is not meaningful here).
constexpr float kMaxOrder = 1.0e6f;

struct Offset {
  int dx;
  int dy;
};

// One member of each point-symmetric pair of the window: dy > 0, or dy == 0 and dx > 0.
std::vector<Offset> HalfWindow(int radius) {
  std::vector<Offset> offsets;
  for (int dy = 0; dy <= radius; ++dy) {
    for (int dx = -radius; dx <= radius; ++dx) {
      if (dy == 0 && dx <= 0) continue;
      offsets.push_back({dx, dy});
    }
  }
  return offsets;
}

// Makes a row satisfy valid <=> finite phase (invalid pixels NaN); returns the number of
// pixels marked valid whose phase was not finite.
int SanitizeRow(int n, float* __restrict phase, uint8_t* __restrict valid) {
  int non_finite = 0;
  for (int x = 0; x < n; ++x) {
    const bool finite = std::fabs(phase[x]) < 3.0e38f;
    const bool marked = valid[x] != 0;
    non_finite += (marked & !finite) ? 1 : 0;
    valid[x] = (marked & finite) ? 1 : 0;
    phase[x] = (marked & finite) ? phase[x] : kNaN;
  }
  return non_finite;
}

// Pair counts of one pair offset over columns [x_begin, x_end) of a row: `pn` and `pm` point
// at the members' rows already shifted by +dx and -dx. Branch-free (vectorisable).
void CountPairsRow(const float* __restrict p,
                   const float* __restrict pn,
                   const float* __restrict pm,
                   int x_begin,
                   int x_end,
                   float tol,
                   float* __restrict total,
                   float* __restrict zero) {
  for (int x = x_begin; x < x_end; ++x) {
    const float dn = pn[x] - p[x];
    const float dm = pm[x] - p[x];
    const float s = dn + dm;
    const bool usable = s == s;
    // round(t) == 0 <=> |t| <= 0.5 (ties round to even): the test Decide makes, exactly.
    const bool supports_zero = (std::fabs(dn * kInvTwoPiF) <= 0.5f) &
                               (std::fabs(dm * kInvTwoPiF) <= 0.5f) & (std::fabs(s) <= tol);
    total[x] += usable ? 1.0f : 0.0f;
    zero[x] += supports_zero ? 1.0f : 0.0f;
  }
}

// A pixel's correction: Φ(p) += 2π·order.
struct Correction {
  int x;
  int y;
  int order;
};

// Repair passes over one map. Pass 1 counts, for every pixel, the usable pairs and the pairs
// supporting order 0 (vectorised over rows) and runs the full test only where those counts
// leave room for a majority of another order. Later passes look only at pixels whose window
// holds a pixel corrected in the pass before: every corrected pixel in the window changes one
// pair of the pixel, so the stored zero-support count minus the number of such pixels is a
// lower bound; the full test runs only where that bound leaves room for another order (and at
// the corrected pixels themselves). Pairs never become usable or unusable (corrections keep
// phases finite), so the usable-pair counts stay exact.
class Repairer {
 public:
  Repairer(cv::Mat_<float>* phase, const OrderConsistencyOptions& options)
      : phase_(*phase),
        options_(options),
        offsets_(HalfWindow(options.window_radius)),
        rows_(phase->rows),
        cols_(phase->cols),
        total_(phase->size()),
        zero_(phase->size()),
        hits_(phase->size(), uint8_t{0}),
        dirty_rows_(phase->rows, 0) {}

  // Counts for every pixel of row y the usable pairs (`total`) and the pairs supporting order 0
  // (`zero`), one pair offset at a time over the whole row. NaN marks invalid pixels, so a
  // pair is usable when its second difference is not NaN.
  void CountRow(int y, float* total, float* zero) const {
    std::fill(total, total + cols_, 0.0f);
    std::fill(zero, zero + cols_, 0.0f);
    const float* p = phase_.ptr<float>(y);
    const float tol = options_.pair_tolerance_rad;
    for (const Offset& o : offsets_) {
      const int yn = y + o.dy;
      const int ym = y - o.dy;
      if (yn >= rows_ || ym < 0) continue;
      const int adx = std::abs(o.dx);
      CountPairsRow(p,
                    phase_.ptr<float>(yn) + o.dx,
                    phase_.ptr<float>(ym) - o.dx,
                    adx,
                    cols_ - adx,
                    tol,
                    total,
                    zero);
    }
  }

  // Whether counts (or a lower bound of `zero`) leave room for a majority of an order != 0:
  // supports of different orders are disjoint, so any k != 0 has at most total - zero.
  bool Suspicious(float total, float zero) const {
    return total >= static_cast<float>(options_.min_pairs) &&
           total - zero >= options_.min_agreement * total;
  }

  // The full test at one pixel on the current map: returns the order k != 0 supported by at
  // least min_agreement of the usable pairs, or 0; `zero` gets the pairs supporting 0.
  int Decide(int x, int y, std::vector<int>* scratch, int* zero) const {
    *zero = 0;
    const float p = phase_(y, x);
    if (!(p == p)) return 0;
    const float tol = options_.pair_tolerance_rad;
    scratch->clear();
    int total = 0;
    for (const Offset& o : offsets_) {
      const int yn = y + o.dy, ym = y - o.dy, xn = x + o.dx, xm = x - o.dx;
      if (yn >= rows_ || ym < 0 || xn < 0 || xn >= cols_ || xm < 0 || xm >= cols_) continue;
      const float dn = phase_(yn, xn) - p;
      const float dm = phase_(ym, xm) - p;
      const float s = dn + dm;
      if (!(s == s)) continue;
      ++total;
      const float kn = std::rint(dn * kInvTwoPiF);
      const float km = std::rint(dm * kInvTwoPiF);
      if (kn != km || std::fabs(kn) > kMaxOrder || std::fabs(s - kFourPi * kn) > tol) continue;
      if (kn == 0.0f) {
        ++*zero;
      } else {
        scratch->push_back(static_cast<int>(kn));
      }
    }
    if (total < options_.min_pairs || scratch->empty()) return 0;
    // Boyer-Moore majority candidate, then its support.
    int candidate = 0, balance = 0;
    for (int k : *scratch) {
      if (balance == 0) candidate = k;
      balance += k == candidate ? 1 : -1;
    }
    const auto support = std::count(scratch->begin(), scratch->end(), candidate);
    return static_cast<float>(support) >= options_.min_agreement * static_cast<float>(total)
               ? candidate
               : 0;
  }

  // Pass 1 over every pixel; stores the pair counts.
  void DecideAll(std::vector<Correction>* corrections) {
    std::mutex mutex;
    ParallelForRows(rows_, [&](int row_begin, int row_end) {
      std::vector<float> total(cols_), zero(cols_);
      std::vector<int> scratch;
      scratch.reserve(offsets_.size());
      std::vector<Correction> local;
      for (int y = row_begin; y < row_end; ++y) {
        CountRow(y, total.data(), zero.data());
        uint8_t* total_row = total_.ptr<uint8_t>(y);
        uint8_t* zero_row = zero_.ptr<uint8_t>(y);
        for (int x = 0; x < cols_; ++x) {
          total_row[x] = static_cast<uint8_t>(total[x]);
          zero_row[x] = static_cast<uint8_t>(zero[x]);
        }
        for (int x = 0; x < cols_; ++x) {
          if (!Suspicious(total[x], zero[x])) continue;
          int exact_zero = 0;
          const int k = Decide(x, y, &scratch, &exact_zero);
          if (k != 0) local.push_back({x, y, k});
        }
      }
      if (!local.empty()) {
        std::lock_guard<std::mutex> lock(mutex);
        corrections->insert(corrections->end(), local.begin(), local.end());
      }
    });
  }

  // Later passes: only the pixels whose window changed (see the class comment).
  void DecideChanged(std::vector<Correction>* corrections) {
    std::mutex mutex;
    ParallelForRows(rows_, [&](int row_begin, int row_end) {
      std::vector<int> scratch;
      scratch.reserve(offsets_.size());
      std::vector<Correction> local;
      for (int y = row_begin; y < row_end; ++y) {
        if (dirty_rows_[y] == 0) continue;
        dirty_rows_[y] = 0;
        uint8_t* hits = hits_.ptr<uint8_t>(y);
        const uint8_t* total = total_.ptr<uint8_t>(y);
        uint8_t* zero = zero_.ptr<uint8_t>(y);
        for (int x = 0; x < cols_; ++x) {
          if (hits[x] == 0) continue;
          const int bound = hits[x] == kSelf ? 0 : std::max(0, zero[x] - hits[x]);
          hits[x] = 0;
          zero[x] = static_cast<uint8_t>(bound);
          if (!Suspicious(total[x], static_cast<float>(bound))) continue;
          int exact_zero = 0;
          const int k = Decide(x, y, &scratch, &exact_zero);
          zero[x] = static_cast<uint8_t>(exact_zero);
          if (k != 0) local.push_back({x, y, k});
        }
      }
      if (!local.empty()) {
        std::lock_guard<std::mutex> lock(mutex);
        corrections->insert(corrections->end(), local.begin(), local.end());
      }
    });
  }

  // Applies the corrections (all decided on the map before them) and records, for every pixel
  // of their windows, how many of its pairs changed.
  void Apply(const std::vector<Correction>& corrections) {
    const int r = options_.window_radius;
    for (const Correction& c : corrections) {
      phase_(c.y, c.x) += kTwoPiF * static_cast<float>(c.order);
      const int y0 = std::max(0, c.y - r), y1 = std::min(rows_ - 1, c.y + r);
      const int x0 = std::max(0, c.x - r), x1 = std::min(cols_ - 1, c.x + r);
      for (int y = y0; y <= y1; ++y) {
        dirty_rows_[y] = 1;
        uint8_t* hits = hits_.ptr<uint8_t>(y);
        for (int x = x0; x <= x1; ++x) {
          hits[x] = hits[x] >= kSelf - 1 ? hits[x] : static_cast<uint8_t>(hits[x] + 1);
        }
      }
    }
    for (const Correction& c : corrections) hits_(c.y, c.x) = kSelf;
  }

  // Valid pixels where fewer than `min_consistency` of the usable pairs support order 0.
  void FindInconsistent(std::vector<Correction>* inconsistent) const {
    std::mutex mutex;
    const float min_consistency = options_.min_consistency;
    ParallelForRows(rows_, [&](int row_begin, int row_end) {
      std::vector<float> total(cols_), zero(cols_);
      std::vector<Correction> local;
      for (int y = row_begin; y < row_end; ++y) {
        CountRow(y, total.data(), zero.data());
        const float* p = phase_.ptr<float>(y);
        for (int x = 0; x < cols_; ++x) {
          if (p[x] == p[x] && total[x] >= static_cast<float>(options_.min_pairs) &&
              zero[x] < min_consistency * total[x]) {
            local.push_back({x, y, 0});
          }
        }
      }
      if (!local.empty()) {
        std::lock_guard<std::mutex> lock(mutex);
        inconsistent->insert(inconsistent->end(), local.begin(), local.end());
      }
    });
  }

 private:
  // hits_ value of a pixel that was itself corrected: all its pairs changed.
  static constexpr uint8_t kSelf = 255;

  cv::Mat_<float>& phase_;
  const OrderConsistencyOptions& options_;
  const std::vector<Offset> offsets_;
  const int rows_;
  const int cols_;
  cv::Mat_<uint8_t> total_;          // usable pairs per pixel (exact)
  cv::Mat_<uint8_t> zero_;           // pairs supporting order 0 (exact or a lower bound)
  cv::Mat_<uint8_t> hits_;           // corrected pixels in the window since the last pass
  std::vector<uint8_t> dirty_rows_;  // rows with a non-zero hits_ entry
};

}  // namespace

bool OrderConsistencyOptions::IsValid(std::string* why) const {
  std::ostringstream s;
  if (window_radius < 1 || window_radius > kMaxRadius) {
    s << "window_radius must be in [1, " << kMaxRadius << "], got " << window_radius;
  } else if (!(pair_tolerance_rad > 0.0f && pair_tolerance_rad < kTwoPiF)) {
    s << "pair_tolerance_rad must be in (0, 2π), got " << pair_tolerance_rad;
  } else if (!(min_agreement > 0.5f && min_agreement <= 1.0f)) {
    s << "min_agreement must be in (0.5, 1], got " << min_agreement;
  } else if (min_pairs < 1) {
    s << "min_pairs must be >= 1, got " << min_pairs;
  } else if (max_iterations < 1) {
    s << "max_iterations must be >= 1, got " << max_iterations;
  } else if (!(min_consistency >= 0.0f && min_consistency <= 1.0f)) {
    s << "min_consistency must be in [0, 1], got " << min_consistency;
  } else {
    return true;
  }
  return Fail(why, s.str());
}

OrderConsistencySummary RepairFringeOrders(cv::Mat_<float>* phase,
                                           cv::Mat_<uint8_t>* valid,
                                           const OrderConsistencyOptions& options) {
  FRINGE_CHECK(phase != nullptr && valid != nullptr)
      << "RepairFringeOrders: phase and valid maps must not be null";
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "RepairFringeOrders: options: " << why;
  FRINGE_CHECK(!phase->empty()) << "RepairFringeOrders: empty phase map";
  FRINGE_CHECK(valid->size() == phase->size())
      << "RepairFringeOrders: valid mask is " << valid->cols << "x" << valid->rows
      << ", phase map is " << phase->cols << "x" << phase->rows;

  OrderConsistencySummary summary;
  // Invariant from here on: valid <=> finite phase; invalid pixels are NaN.
  std::atomic<long> non_finite{0};
  ParallelForRows(phase->rows, [&](int row_begin, int row_end) {
    long local = 0;
    for (int y = row_begin; y < row_end; ++y) {
      local += SanitizeRow(phase->cols, phase->ptr<float>(y), valid->ptr<uint8_t>(y));
    }
    non_finite += local;
  });
  summary.pixels_invalidated = non_finite.load();

  Repairer repairer(phase, options);
  std::vector<Correction> corrections;
  for (int pass = 0; pass < options.max_iterations; ++pass) {
    corrections.clear();
    if (pass == 0) {
      repairer.DecideAll(&corrections);
    } else {
      repairer.DecideChanged(&corrections);
    }
    ++summary.iterations;
    if (corrections.empty()) break;
    repairer.Apply(corrections);
    summary.pixels_changed += static_cast<long>(corrections.size());
  }

  if (options.min_consistency > 0.0f) {
    std::vector<Correction> inconsistent;
    repairer.FindInconsistent(&inconsistent);
    for (const Correction& c : inconsistent) {
      (*phase)(c.y, c.x) = kNaN;
      (*valid)(c.y, c.x) = 0;
    }
    summary.pixels_invalidated += static_cast<long>(inconsistent.size());
  }
  return summary;
}

}  // namespace fringe
