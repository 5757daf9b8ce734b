// Flood fill [flood]: breadth-first from each region's best pixel (the quality picks the seed
// only). The fast path grows on the shared field (UnwrapGuidedFast) with one FIFO; the
// reference on the padded grid (Grower); both decide every pixel alike (oracle test).
#include "fringe/unwrap/spatial/common_internal.h"

#include <vector>

namespace fringe::spatial_internal {
namespace {

// Reference: a FIFO of padded indices.
struct FifoQueue {
  std::vector<int> items;
  size_t head = 0;
  void Push(int i) { items.push_back(i); }
  bool Empty() const { return head == items.size(); }
  int Pop() { return items[head++]; }
};

SpatialUnwrapResult FloodFillReference(const cv::Mat& wrapped,
                                       const cv::Mat& valid,
                                       const cv::Mat& quality,
                                       const SpatialUnwrapOptions& options) {
  SpatialUnwrapResult result;
  const Prepared p = PrepareRegions(wrapped, valid, options, &result);
  Grower g(p, nullptr);
  FifoQueue queue;
  queue.items.reserve(p.mask.total());
  const cv::Mat_<float> q = GuidanceQuality(p, quality);
  UnwrapGuided(BestPixels(result.labels, result.regions, q, nullptr), &queue, &g);
  g.CopyOut(&result.phase);
  result.valid = p.mask;
  return result;
}

// Fast path: one level, so the level queue is one FIFO; each pixel unwrapped from the
// neighbour that queues it.
struct BreadthFirstGrowth {
  Field* f;
  LevelQueue queue;
  BreadthFirstGrowth(Field* field, const Levels& levels) : f(field), queue(levels.count) {}
  void Seed(int i) { SeedField(f, i, &queue); }
  long Grow() { return GrowField(f, &queue); }
};

SpatialUnwrapResult FloodFillFast(const cv::Mat& wrapped,
                                  const cv::Mat& valid,
                                  const cv::Mat& quality,
                                  const SpatialUnwrapOptions& options) {
  return UnwrapGuidedFast<BreadthFirstGrowth>(wrapped, valid, quality, options, /*levels=*/1);
}

}  // namespace

constinit const SpatialMethodRow kFloodFillMethod = {
    {SpatialMethod::kFloodFill,
     "flood",
     "breadth-first from each region's best pixel (quality picks the seed only)",
     "min_region_pixels, count_residues",
     /*uses_quality=*/true,
     &CheckedEntry<SpatialMethod::kFloodFill, &FloodFillFast>},
    &FloodFillReference};

}  // namespace fringe::spatial_internal
