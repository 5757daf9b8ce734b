#include "fringe/decode/decode_pass.h"

#include "fringe/core/error.h"

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <limits>
#include <utility>

namespace fringe {
namespace {

std::vector<double> AxisPeriods(const ScanPlan& plan, const AxisPlan& axis) {
  std::vector<double> periods;
  for (int g : axis.sinusoid_groups) periods.push_back(plan.sinusoids[g].periods);
  return periods;
}

int PositionIn(const std::vector<int>& list, int value) {
  return static_cast<int>(std::find(list.begin(), list.end(), value) - list.begin());
}

}  // namespace

ConfidenceSteps MakeConfidenceSteps(const ScanPlan& plan, const AxisPlan& axis) {
  ConfidenceSteps steps;
  if (axis.method == UnwrapMethod::kHierarchical) {
    // The chain runs coarse to fine by periods, whatever the order of the groups.
    std::vector<int> chain = axis.sinusoid_groups;
    std::stable_sort(chain.begin(), chain.end(), [&](int a, int b) {
      return plan.sinusoids[a].periods < plan.sinusoids[b].periods;
    });
    for (size_t i = 1; i < chain.size(); ++i) {
      const SinusoidGroup& c = plan.sinusoids[chain[i - 1]];
      const SinusoidGroup& f = plan.sinusoids[chain[i]];
      const double ratio = f.periods / c.periods;
      steps.coarse.push_back(chain[i - 1]);
      steps.fine.push_back(chain[i]);
      steps.coarse_weight.push_back(
          static_cast<float>(ratio * ratio * 2.0 / static_cast<double>(c.images.size())));
      steps.fine_weight.push_back(static_cast<float>(2.0 / static_cast<double>(f.images.size())));
    }
  } else {
    const SinusoidGroup& f = plan.sinusoids[axis.finest_group];
    steps.coarse.push_back(axis.finest_group);
    steps.fine.push_back(axis.finest_group);
    steps.coarse_weight.push_back(0.0f);
    steps.fine_weight.push_back(
        static_cast<float>(4.0 * 2.0 / static_cast<double>(f.images.size())));
  }
  return steps;
}

void ConfidenceStepRow(
    const float* bc, const float* bf, float wc, float wf, float limit, int cols, uint8_t* pass) {
  for (int x = 0; x < cols; ++x) {
    const float c2 = bc[x] * bc[x], f2 = bf[x] * bf[x];
    const bool within = wc * f2 + wf * c2 <= limit * c2 * f2;
    pass[x] &= static_cast<uint8_t>(within & (c2 > 0.0f) & (f2 > 0.0f));
  }
}

DecodePass::DecodePass(const ScanPlan& plan,
                       const AxisPlan& axis,
                       int frame_type,
                       cv::Size frame_size,
                       const PhaseShiftOptions& options,
                       const HierarchicalOptions& hierarchical)
    : unwrapper_(AxisPeriods(plan, axis), hierarchical), size_(frame_size) {
  FRINGE_CHECK(axis.method == UnwrapMethod::kHierarchical)
      << "DecodePass: the axis is not decoded hierarchically";
  for (int g : axis.sinusoid_groups) {
    const SinusoidGroup& group = plan.sinusoids[g];
    images_.push_back(group.images);
    fitters_.emplace_back(frame_type, frame_size, group.shifts, options);
  }
  finest_ = PositionIn(axis.sinusoid_groups, axis.finest_group);
  const ConfidenceSteps steps = MakeConfidenceSteps(plan, axis);
  for (size_t s = 0; s < steps.coarse.size(); ++s) {
    step_coarse_.push_back(PositionIn(axis.sinusoid_groups, steps.coarse[s]));
    step_fine_.push_back(PositionIn(axis.sinusoid_groups, steps.fine[s]));
  }
  step_coarse_weight_ = steps.coarse_weight;
  step_fine_weight_ = steps.fine_weight;
}

void DecodePass::Run(std::span<const cv::Mat> images,
                     float confidence_limit,
                     float candidate_min_b,
                     cv::Mat_<float>* absolute,
                     cv::Mat_<uint8_t>* valid,
                     cv::Mat_<float>* wrapped,
                     cv::Mat_<float>* modulation,
                     cv::Mat_<float>* texture,
                     DecodePassResult* result,
                     const RowsDone& rows_done) const {
  const int groups = static_cast<int>(fitters_.size());
  const int rows = size_.height, cols = size_.width;
  // Frame lists per group (headers only), checked once.
  std::vector<std::vector<cv::Mat>> frames(groups);
  for (int g = 0; g < groups; ++g) {
    for (int i : images_[g]) frames[g].push_back(images[i]);
    fitters_[g].CheckFrames(frames[g]);
  }
  for (cv::Mat_<float>* m : {absolute, wrapped, modulation, texture}) m->create(rows, cols);
  valid->create(rows, cols);

  // Per-thread row scratch: every group's phase, modulation, offset, valid and samples
  // (the finest group's phase and modulation go straight to the output maps), the order
  // margin and the confidence weight.
  struct Scratch {
    std::vector<float> phase, modulation, offset, margin;
    std::vector<uint8_t> valid, samples, pass;
    std::vector<PhaseShiftFitter::Scratch> fit;
    std::vector<long> valid_pixels;
    long low_confidence = 0;
    // Candidates by row block, merged in row order at the end.
    std::vector<std::pair<int, std::vector<std::pair<int, float>>>> blocks;
  };
  const bool test = confidence_limit > 0.0f;
  tbb::combinable<Scratch> scratch([&] {
    Scratch s;
    s.phase.resize(static_cast<size_t>(groups) * cols);
    s.modulation.resize(static_cast<size_t>(groups) * cols);
    s.offset.resize(static_cast<size_t>(groups) * cols);
    s.valid.resize(static_cast<size_t>(groups) * cols);
    s.samples.resize(static_cast<size_t>(groups) * cols);
    s.margin.resize(cols);
    s.pass.resize(cols);
    s.fit.resize(groups);
    s.valid_pixels.assign(groups, 0);
    return s;
  });
  const float nan = std::numeric_limits<float>::quiet_NaN();
  tbb::parallel_for(tbb::blocked_range<int>(0, rows, 8), [&](const tbb::blocked_range<int>& r) {
    Scratch& s = scratch.local();
    std::vector<std::pair<int, float>> block;
    std::vector<const float*> phases(groups);
    std::vector<const uint8_t*> valids(groups);
    std::vector<const float*> mods(groups);
    for (int y = r.begin(); y < r.end(); ++y) {
      for (int g = 0; g < groups; ++g) {
        const size_t at = static_cast<size_t>(g) * cols;
        const bool finest = g == finest_;
        const PhaseRow row{finest ? wrapped->ptr<float>(y) : s.phase.data() + at,
                           finest ? modulation->ptr<float>(y) : s.modulation.data() + at,
                           s.offset.data() + at,
                           s.valid.data() + at,
                           s.samples.data() + at};
        fitters_[g].FitRow(frames[g], y, row, &s.fit[g]);
        phases[g] = row.phase;
        valids[g] = row.valid;
        mods[g] = row.modulation;
        int count = 0;  // one row: fits in 32 bits, and the byte sum vectorises wider
        for (int x = 0; x < cols; ++x) count += row.valid[x];
        s.valid_pixels[g] += count;
      }
      float* phi = absolute->ptr<float>(y);
      uint8_t* ok = valid->ptr<uint8_t>(y);
      unwrapper_.UnwrapRow(phases, valids, cols, phi, s.margin.data(), ok);

      // Texture: A + B of the finest group.
      const float* a = s.offset.data() + static_cast<size_t>(finest_) * cols;
      const float* b = mods[finest_];
      float* tex = texture->ptr<float>(y);
      for (int x = 0; x < cols; ++x) tex[x] = a[x] + b[x];

      if (!test) continue;
      // Every step must pass s²/σ_I² <= limit.
      uint8_t* pass = s.pass.data();
      std::fill(pass, pass + cols, uint8_t{1});
      for (size_t k = 0; k < step_coarse_.size(); ++k) {
        ConfidenceStepRow(mods[step_coarse_[k]],
                          mods[step_fine_[k]],
                          step_coarse_weight_[k],
                          step_fine_weight_[k],
                          confidence_limit,
                          cols,
                          pass);
      }
      unsigned dropped = 0;  // any valid pixel failing? (an OR reduction vectorises)
      for (int x = 0; x < cols; ++x) dropped |= ok[x] & (pass[x] ^ 1u);
      if (dropped == 0) continue;
      for (int x = 0; x < cols; ++x) {
        if (ok[x] && !pass[x]) {
          ok[x] = 0;
          ++s.low_confidence;
          if (b[x] > candidate_min_b) block.emplace_back(y * cols + x, phi[x]);
          phi[x] = nan;
        }
      }
    }
    if (!block.empty()) s.blocks.emplace_back(r.begin(), std::move(block));
    if (rows_done) rows_done(r.begin(), r.end());
  });

  result->valid_pixels.assign(groups, 0);
  result->low_confidence_pixels = 0;
  result->candidates.clear();
  result->temporal.clear();
  std::vector<std::pair<int, std::vector<std::pair<int, float>>>> blocks;
  scratch.combine_each([&](Scratch& s) {
    for (int g = 0; g < groups; ++g) result->valid_pixels[g] += s.valid_pixels[g];
    result->low_confidence_pixels += s.low_confidence;
    for (auto& b : s.blocks) blocks.push_back(std::move(b));
  });
  std::sort(
      blocks.begin(), blocks.end(), [](const auto& p, const auto& q) { return p.first < q.first; });
  for (const auto& [row, list] : blocks) {
    for (const auto& [index, phase] : list) {
      result->candidates.push_back(index);
      result->temporal.push_back(phase);
    }
  }
}

}  // namespace fringe
