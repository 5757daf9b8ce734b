// Multilevel quality-guided [multilevel], after Zhang, Li & Yau (2007): the quality is
// quantised into `quality_levels` levels that halve towards the worst pixels (LevelThresholds);
// the border is a bucket queue with one FIFO per level, so pixels of the best non-empty level
// go first and inside a level in FIFO order. A pixel is unwrapped when it leaves the border, to
// the order its unwrapped neighbours vote for, each weighted by its quality (VotedOrder).
// O(pixels). Fast path on the shared field (UnwrapGuidedFast, GrowFieldDeferred) for up to
// kQueued levels, reference on the padded grid (Grower) beyond; both decide every pixel alike
// (oracle test). Tiled multilevel (tiled.cc) runs the same growth on bands.
#include "fringe/unwrap/spatial/common_internal.h"

#include <algorithm>
#include <vector>

namespace fringe::spatial_internal {
namespace {

// Reference: a pixel joins the border (is queued) when a neighbour leaves it, and is unwrapped
// when it leaves the border itself, from all its unwrapped neighbours by a vote weighted by
// their quality (VotedOrder) — not from whichever neighbour queued it first: by then more of
// its neighbours are known, and a pixel beside a step or a noisy patch takes its order from
// its reliable side. `quality` is padded.
template <typename Queue>
void UnwrapGuidedDeferred(const std::vector<int>& seeds,
                          const float* quality,
                          Queue* queue,
                          Grower* g) {
  for (size_t r = 1; r < seeds.size(); ++r) {
    if (seeds[r] < 0) continue;
    const int i = g->Pad(seeds[r]);
    g->Seed(i);
    queue->Push(i);
  }
  while (!queue->Empty()) {
    const int i = queue->Pop();
    if (!g->Done(i)) {
      float psi[4];
      int from[4], count = 0;
      for (const int j : {i - 1, i + 1, i - g->stride, i + g->stride}) {
        if (!g->Done(j)) continue;
        psi[count] = g->psi[j];
        from[count++] = j;
      }
      g->psi[i] = g->phi[i] + kTwoPiF * VotedOrder(g->phi[i], psi, count, [&](int c) {
                                return quality[from[c]];
                              });
      g->open[i] = 0;
    }
    for (const int j : {i - 1, i + 1, i - g->stride, i + g->stride}) {
      if (!g->open[j]) continue;
      g->open[j] = 0;  // queued
      queue->Push(j);
    }
  }
}

// One FIFO per quality level (0 = best); pops from the best non-empty level.
struct BucketQueue {
  const uint8_t* level;  // padded
  std::vector<std::vector<int>> buckets;
  std::vector<size_t> heads;
  int current = 0;
  size_t size = 0;
  BucketQueue(const uint8_t* levels, int count, size_t capacity)
      : level(levels), buckets(count), heads(count, 0) {
    for (auto& b : buckets) b.reserve(capacity / count + 1);
  }
  void Push(int i) {
    const int l = level[i];
    buckets[l].push_back(i);
    current = std::min(current, l);
    ++size;
  }
  bool Empty() const { return size == 0; }
  int Pop() {
    while (heads[current] == buckets[current].size()) ++current;
    --size;
    return buckets[current][heads[current]++];
  }
};

// Quality levels 0 (best) .. levels-1 (LevelThresholds) of every pixel.
cv::Mat_<uint8_t> QuantiseQuality(const cv::Mat_<float>& quality,
                                  const cv::Mat_<uint8_t>& mask,
                                  int levels) {
  // A strided sample of ~8k values fixes the quantiles to ~1 % of a level (8 levels); sorting
  // more costs milliseconds and changes nothing measurable.
  const long total = static_cast<long>(quality.total());
  const long stride = std::max(1L, total / 8192);
  std::vector<float> sample;
  sample.reserve(total / stride + 1);
  const float* q = quality.ptr<float>(0);
  const uint8_t* m = mask.ptr<uint8_t>(0);
  for (long i = 0; i < total; i += stride) {
    if (m[i]) sample.push_back(q[i]);
  }
  const std::vector<float> thresholds = LevelThresholds(&sample, levels);
  cv::Mat_<uint8_t> out(quality.size(), uint8_t{0});
  ParallelForRows(quality.rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const float* qr = quality[y];
      uint8_t* o = out[y];
      // Level = number of thresholds the quality falls below (vectorises over x).
      for (const float t : thresholds) {
        for (int x = 0; x < quality.cols; ++x) o[x] += qr[x] < t ? 1 : 0;
      }
    }
  });
  return out;
}

SpatialUnwrapResult MultilevelReference(const cv::Mat& wrapped,
                                        const cv::Mat& valid,
                                        const cv::Mat& quality,
                                        const SpatialUnwrapOptions& options) {
  SpatialUnwrapResult result;
  const Prepared p = PrepareRegions(wrapped, valid, options, &result);
  Grower g(p, nullptr);
  const cv::Mat_<float> q = GuidanceQuality(p, quality);
  const std::vector<uint8_t> levels =
      g.Padded(QuantiseQuality(q, p.mask, options.quality_levels), uint8_t{0});
  const std::vector<float> padded_q = g.Padded(q, 0.0f);
  BucketQueue queue(levels.data(), options.quality_levels, p.mask.total());
  UnwrapGuidedDeferred(
      BestPixels(result.labels, result.regions, q, nullptr), padded_q.data(), &queue, &g);
  g.CopyOut(&result.phase);
  result.valid = p.mask;
  return result;
}

// Fast path: the level queue and the deferred growth; seeds are unwrapped when seeded (kDone).
struct DeferredLevelGrowth {
  Field* f;
  LevelQueue queue;
  DeferredLevelGrowth(Field* field, const Levels& levels) : f(field), queue(levels.count) {}
  void Seed(int i) { SeedField(f, i, &queue, kDone); }
  long Grow() { return GrowFieldDeferred(f, &queue); }
};

SpatialUnwrapResult UnwrapMultilevel(const cv::Mat& wrapped,
                                     const cv::Mat& valid,
                                     const cv::Mat& quality,
                                     const SpatialUnwrapOptions& options) {
  // States 253..255 of the state byte are taken; more levels take the reference path.
  if (options.quality_levels <= kQueued) {
    return UnwrapMultilevelFast(wrapped, valid, quality, options);
  }
  return MultilevelReference(wrapped, valid, quality, options);
}

}  // namespace

SpatialUnwrapResult UnwrapMultilevelFast(const cv::Mat& wrapped,
                                         const cv::Mat& valid,
                                         const cv::Mat& quality,
                                         const SpatialUnwrapOptions& options) {
  return UnwrapGuidedFast<DeferredLevelGrowth>(
      wrapped, valid, quality, options, options.quality_levels);
}

constinit const SpatialMethodRow kMultilevelMethod = {
    {SpatialMethod::kMultilevelQualityGuided,
     "multilevel",
     "multilevel quality-guided (after Zhang, Li & Yau 2007): quality levels halving towards the "
     "worst, one FIFO per level, neighbour vote; O(pixels)",
     "quality_levels, min_region_pixels, count_residues",
     /*uses_quality=*/true,
     &CheckedEntry<SpatialMethod::kMultilevelQualityGuided, &UnwrapMultilevel>},
    &MultilevelReference};

}  // namespace fringe::spatial_internal
