// Goldstein branch cuts [goldstein], Goldstein, Zebker & Werner (1988): residues of the 2×2
// loops are joined by branch cuts (growing boxes up to `max_box_size`, to the border or mask
// when unbalanced) and the phase is flood-filled without crossing a cut; cut pixels are filled
// last. Optional residue removal filter first (`residue_filter_size`): φ is smoothed as
// atan2(box(sin φ), box(cos φ)), which removes most noise-induced residues; the orders found
// are applied to the unfiltered φ. One implementation, on the reference grid (Grower).
#include "fringe/unwrap/spatial/common_internal.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <vector>

namespace fringe::spatial_internal {
namespace {

// Goldstein branch cuts (after Ghiglia & Pritt 1998, §4.2).
class BranchCuts {
 public:
  BranchCuts(const Prepared& p, const cv::Mat_<int8_t>& residues, int max_box)
      : p_(p), res_(residues), rows_(p.phi.rows), cols_(p.phi.cols), max_box_(max_box) {
    cut_.assign(p.phi.total(), 0);
    state_.assign(p.phi.total(), 0);
  }

  std::vector<uint8_t>& Run() {
    const int8_t* res = res_.ptr<int8_t>(0);
    for (int i = 0; i < rows_ * cols_; ++i) {
      if (res[i] == 0 || (state_[i] & kBalanced)) continue;
      Tree(i);
    }
    return cut_;
  }

 private:
  static constexpr uint8_t kActive = 1, kBalanced = 2;

  bool IsBorder(int y, int x) const {
    return y <= 0 || x <= 0 || y >= rows_ - 1 || x >= cols_ - 1 || !p_.mask(y, x);
  }

  void Tree(int start) {
    const int8_t* res = res_.ptr<int8_t>(0);
    std::vector<int>& list = list_;
    list.clear();
    list.push_back(start);
    state_[start] |= kActive | kBalanced;
    int charge = res[start];
    for (int box = 3; box <= max_box_ && charge != 0; box += 2) {
      const int half = box / 2;
      for (size_t k = 0; k < list.size() && charge != 0; ++k) {
        const int ay = list[k] / cols_, ax = list[k] % cols_;
        for (int y = ay - half; y <= ay + half && charge != 0; ++y) {
          for (int x = ax - half; x <= ax + half && charge != 0; ++x) {
            if (y < 0 || x < 0 || y >= rows_ || x >= cols_ || IsBorder(y, x)) {
              Line(ay, ax, std::clamp(y, 0, rows_ - 1), std::clamp(x, 0, cols_ - 1));
              charge = 0;
              break;
            }
            const int j = y * cols_ + x;
            if (res[j] != 0 && !(state_[j] & kActive)) {
              if (!(state_[j] & kBalanced)) charge += res[j];
              state_[j] |= kActive | kBalanced;
              list.push_back(j);
              Line(ay, ax, y, x);
            }
          }
        }
      }
    }
    if (charge != 0) CutToNearestBorder(start);
    for (int j : list) state_[j] &= static_cast<uint8_t>(~kActive);
  }

  void CutToNearestBorder(int i) {
    const int y0 = i / cols_, x0 = i % cols_;
    const int edge = std::min({y0, x0, rows_ - 1 - y0, cols_ - 1 - x0});
    for (int r = 1; r < edge; ++r) {
      for (int y = y0 - r; y <= y0 + r; ++y) {
        for (int x = x0 - r; x <= x0 + r; ++x) {
          if (std::max(std::abs(y - y0), std::abs(x - x0)) != r) continue;
          if (!p_.mask(y, x)) {
            Line(y0, x0, y, x);
            return;
          }
        }
      }
    }
    if (edge == y0) {
      Line(y0, x0, 0, x0);
    } else if (edge == x0) {
      Line(y0, x0, y0, 0);
    } else if (edge == rows_ - 1 - y0) {
      Line(y0, x0, rows_ - 1, x0);
    } else {
      Line(y0, x0, y0, cols_ - 1);
    }
  }

  // Marks the 8-connected pixel line between two pixels (inclusive) as cut.
  void Line(int y0, int x0, int y1, int x1) {
    const int steps = std::max(std::abs(y1 - y0), std::abs(x1 - x0));
    for (int s = 0; s <= steps; ++s) {
      const double t = steps == 0 ? 0.0 : static_cast<double>(s) / steps;
      const int y = static_cast<int>(std::lround(y0 + t * (y1 - y0)));
      const int x = static_cast<int>(std::lround(x0 + t * (x1 - x0)));
      cut_[y * cols_ + x] = 1;
    }
  }

  const Prepared& p_;
  const cv::Mat_<int8_t>& res_;
  int rows_, cols_, max_box_;
  std::vector<uint8_t> cut_, state_;
  std::vector<int> list_;
};

// Residue removal filter: φ_f = atan2(box(sin φ), box(cos φ)) over valid pixels.
Prepared FilterPhase(const Prepared& p, int size) {
  cv::Mat_<float> s(p.phi.size()), c(p.phi.size());
  for (int y = 0; y < s.rows; ++y) {
    for (int x = 0; x < s.cols; ++x) {
      const bool ok = p.mask(y, x) != 0;
      s(y, x) = ok ? std::sin(p.phi(y, x)) : 0.0f;
      c(y, x) = ok ? std::cos(p.phi(y, x)) : 0.0f;
    }
  }
  cv::boxFilter(s, s, -1, cv::Size(size, size), cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
  cv::boxFilter(c, c, -1, cv::Size(size, size), cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
  Prepared f;
  f.mask = p.mask;
  f.phi.create(p.phi.size());
  for (int y = 0; y < s.rows; ++y) {
    for (int x = 0; x < s.cols; ++x) {
      f.phi(y, x) = p.mask(y, x) ? std::atan2(s(y, x), c(y, x)) : 0.0f;
    }
  }
  return f;
}

void FollowBranchCuts(const Prepared& p,
                      const cv::Mat_<int32_t>& labels,
                      int regions,
                      const cv::Mat_<float>& quality,
                      const SpatialUnwrapOptions& options,
                      cv::Mat_<float>* psi,
                      SpatialUnwrapResult* result) {
  const Prepared filtered =
      options.residue_filter_size > 1 ? FilterPhase(p, options.residue_filter_size) : p;
  const cv::Mat_<int8_t> res = Residues(filtered, &result->filtered_residues);
  BranchCuts cuts(filtered, res, options.max_box_size);
  const std::vector<uint8_t>& cut = cuts.Run();
  Grower g(filtered, cut.data());
  const std::vector<int> seeds = BestPixels(labels, regions, quality, cut.data());
  std::vector<int> queue;
  for (size_t r = 1; r < seeds.size(); ++r) {
    if (seeds[r] < 0) continue;
    const int i = g.Pad(seeds[r]);
    g.Seed(i);
    queue.push_back(i);
  }
  g.Flood(&queue);
  // Cut pixels (and any piece enclosed by cuts) from their unwrapped neighbours; regions made
  // only of cut pixels from their best pixel.
  g.Reopen(filtered.mask);
  queue = g.Frontier();
  g.Flood(&queue);
  const std::vector<int> rest = BestPixels(labels, regions, quality, nullptr);
  for (size_t r = 1; r < rest.size(); ++r) {
    if (rest[r] < 0 || g.Done(g.Pad(rest[r]))) continue;
    queue.assign(1, g.Pad(rest[r]));
    g.Seed(queue[0]);
    g.Flood(&queue);
  }
  g.CopyOut(psi);
  result->cut_pixels = 0;
  for (size_t i = 0; i < cut.size(); ++i) result->cut_pixels += cut[i] && p.mask(i) ? 1 : 0;
  // Orders found on the filtered phase, applied to the unfiltered one.
  if (options.residue_filter_size > 1) {
    for (int i = 0; i < static_cast<int>(psi->total()); ++i) {
      if (!p.mask(i)) continue;
      const float phi = p.phi(i);
      (*psi)(i) = phi + kTwoPiF * std::nearbyint(((*psi)(i)-phi) * kInvTwoPiF);
    }
  }
}

SpatialUnwrapResult UnwrapGoldstein(const cv::Mat& wrapped,
                                    const cv::Mat& valid,
                                    const cv::Mat& quality,
                                    const SpatialUnwrapOptions& options) {
  SpatialUnwrapResult result;
  const Prepared p = PrepareRegions(wrapped, valid, options, &result);
  FollowBranchCuts(p,
                   result.labels,
                   result.regions,
                   GuidanceQuality(p, quality),
                   options,
                   &result.phase,
                   &result);
  result.valid = p.mask;
  return result;
}

}  // namespace

constinit const SpatialMethodRow kGoldsteinMethod = {
    {SpatialMethod::kGoldstein,
     "goldstein",
     "Goldstein branch cuts (1988): residues joined by cuts, flood fill around them; residue "
     "removal filter first",
     "residue_filter_size, max_box_size, min_region_pixels, count_residues",
     /*uses_quality=*/true,
     &CheckedEntry<SpatialMethod::kGoldstein, &UnwrapGoldstein>},
    &UnwrapGoldstein};

}  // namespace fringe::spatial_internal
