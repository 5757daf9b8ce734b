#include "fringe/unwrap/temporal.h"

#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/core/parallel.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <sstream>
#include <vector>

namespace fringe {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Coarsest level of one row: Φ_0 = φ_0 mod 2π into [cut_low, cut_low + 2π); margin 0.5.
// `valid` may be null (finite phases are valid).
void CoarseRow(const float* __restrict phi,
               const uint8_t* __restrict valid,
               float cut_low,
               int n,
               float* __restrict phi_out,
               float* __restrict margin,
               uint8_t* __restrict ok) {
  for (int x = 0; x < n; ++x) {
    const float p = phi[x];
    phi_out[x] = p - kTwoPiF * std::floor((p - cut_low) * kInvTwoPiF);
    margin[x] = 0.5f;
  }
  if (valid == nullptr) {
    for (int x = 0; x < n; ++x) ok[x] = std::fabs(phi[x]) < 3.0e38f ? 1 : 0;
  } else {
    for (int x = 0; x < n; ++x) ok[x] = valid[x] != 0 ? 1 : 0;
  }
}

// One finer level of one row: k = round((Φ_prev·ratio - φ)/2π), Φ = φ + 2πk.
void FineRow(const float* __restrict phi,
             const uint8_t* __restrict valid,
             float ratio,
             int n,
             float* __restrict phi_out,
             float* __restrict margin,
             uint8_t* __restrict ok) {
  for (int x = 0; x < n; ++x) {
    const float t = (phi_out[x] * ratio - phi[x]) * kInvTwoPiF;
    const float k = std::rint(t);
    margin[x] = std::min(margin[x], 0.5f - std::fabs(t - k));
    phi_out[x] = phi[x] + kTwoPiF * k;
  }
  if (valid != nullptr) {
    for (int x = 0; x < n; ++x) ok[x] &= valid[x] != 0 ? 1 : 0;
  }
}

// NaN anywhere in the chain makes Φ NaN, which fails the finiteness test.
void FinishRow(float min_margin,
               int n,
               float* __restrict phi_out,
               float* __restrict margin,
               uint8_t* __restrict ok) {
  for (int x = 0; x < n; ++x) {
    const bool good = ok[x] != 0 && std::fabs(phi_out[x]) < 3.0e38f && margin[x] >= min_margin;
    ok[x] = good ? 1 : 0;
    phi_out[x] = good ? phi_out[x] : kNaN;
    margin[x] = good ? margin[x] : kNaN;
  }
}

}  // namespace

bool HierarchicalOptions::IsValid(std::string* why) const {
  if (!std::isnan(coarse_cut_rad) && !std::isfinite(coarse_cut_rad)) {
    return Fail(why, "coarse_cut_rad must be NaN (automatic) or finite");
  }
  if (!(min_order_margin >= 0.0f && min_order_margin < 0.5f)) {
    std::ostringstream s;
    s << "min_order_margin must be in [0, 0.5), got " << min_order_margin;
    return Fail(why, s.str());
  }
  return true;
}

UnwrappedPhase UnwrapHierarchical(std::span<const WrappedLevel> levels,
                                  const HierarchicalOptions& options) {
  UnwrappedPhase out;
  UnwrapHierarchical(levels, options, &out);
  return out;
}

HierarchicalUnwrapper::HierarchicalUnwrapper(std::span<const double> periods,
                                             const HierarchicalOptions& options) {
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "UnwrapHierarchical: options: " << why;
  FRINGE_CHECK(!periods.empty()) << "UnwrapHierarchical: no levels given";
  for (size_t i = 0; i < periods.size(); ++i) {
    FRINGE_CHECK(std::isfinite(periods[i]) && periods[i] > 0.0)
        << "UnwrapHierarchical: level " << i << ": periods must be finite and > 0, got "
        << periods[i];
  }
  // Coarse to fine; ties are caller mistakes (the same level twice).
  order_.resize(periods.size());
  std::iota(order_.begin(), order_.end(), size_t{0});
  std::stable_sort(
      order_.begin(), order_.end(), [&](size_t a, size_t b) { return periods[a] < periods[b]; });
  for (size_t j = 1; j < order_.size(); ++j) {
    FRINGE_CHECK(periods[order_[j]] != periods[order_[j - 1]])
        << "UnwrapHierarchical: levels " << order_[j - 1] << " and " << order_[j]
        << " both have periods " << periods[order_[j]];
  }
  const double coarsest = periods[order_[0]];
  FRINGE_CHECK(coarsest <= 1.0)
      << "UnwrapHierarchical: level " << order_[0] << " (periods " << coarsest
      << ") is the coarsest level; it must have periods <= 1 to be absolute without ambiguity";
  const double cut = std::isnan(options.coarse_cut_rad) ? std::numbers::pi * (1.0 + coarsest)
                                                        : options.coarse_cut_rad;
  cut_low_ = static_cast<float>(cut - 2.0 * std::numbers::pi);
  // ratio_[j]: p_j / p_{j-1} along the sorted chain.
  ratio_.assign(order_.size(), 1.0f);
  for (size_t j = 1; j < order_.size(); ++j) {
    ratio_[j] = static_cast<float>(periods[order_[j]] / periods[order_[j - 1]]);
  }
  min_margin_ = options.min_order_margin;
  finest_periods_ = periods[order_.back()];
}

void HierarchicalUnwrapper::UnwrapRow(std::span<const float* const> phases,
                                      std::span<const uint8_t* const> valid,
                                      int cols,
                                      float* phase_out,
                                      float* margin,
                                      uint8_t* valid_out) const {
  const size_t first = order_[0];
  CoarseRow(phases[first], valid[first], cut_low_, cols, phase_out, margin, valid_out);
  for (size_t j = 1; j < order_.size(); ++j) {
    const size_t i = order_[j];
    FineRow(phases[i], valid[i], ratio_[j], cols, phase_out, margin, valid_out);
  }
  FinishRow(min_margin_, cols, phase_out, margin, valid_out);
}

void UnwrapHierarchical(std::span<const WrappedLevel> levels,
                        const HierarchicalOptions& options,
                        UnwrappedPhase* out) {
  FRINGE_CHECK(out != nullptr) << "UnwrapHierarchical: output";
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "UnwrapHierarchical: options: " << why;
  FRINGE_CHECK(!levels.empty()) << "UnwrapHierarchical: no levels given";
  const cv::Size size = levels[0].phase.size();
  std::vector<double> periods;
  for (size_t i = 0; i < levels.size(); ++i) {
    const WrappedLevel& level = levels[i];
    FRINGE_CHECK(!level.phase.empty()) << "UnwrapHierarchical: level " << i << ": empty phase map";
    FRINGE_CHECK(level.phase.size() == size)
        << "UnwrapHierarchical: level " << i << ": phase map is " << level.phase.cols << "x"
        << level.phase.rows << ", level 0 is " << size.width << "x" << size.height;
    FRINGE_CHECK(level.valid.empty() || level.valid.size() == size)
        << "UnwrapHierarchical: level " << i << ": valid mask is " << level.valid.cols << "x"
        << level.valid.rows << ", its phase map is " << size.width << "x" << size.height;
    periods.push_back(level.periods);
  }
  const HierarchicalUnwrapper unwrapper(periods, options);
  out->phase.create(size);
  out->valid.create(size);
  out->order_margin.create(size);
  out->periods = unwrapper.finest_periods();
  const int cols = size.width;
  ParallelForRows(size.height, [&](int row_begin, int row_end) {
    std::vector<const float*> phases(levels.size());
    std::vector<const uint8_t*> valid(levels.size());
    for (int y = row_begin; y < row_end; ++y) {
      for (size_t i = 0; i < levels.size(); ++i) {
        phases[i] = levels[i].phase.ptr<float>(y);
        valid[i] = levels[i].valid.empty() ? nullptr : levels[i].valid.ptr<uint8_t>(y);
      }
      unwrapper.UnwrapRow(phases,
                          valid,
                          cols,
                          out->phase.ptr<float>(y),
                          out->order_margin.ptr<float>(y),
                          out->valid.ptr<uint8_t>(y));
    }
  });
}

}  // namespace fringe
