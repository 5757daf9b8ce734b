// Quality-guided [quality]: Ghiglia & Pritt's path following, always the best pixel of the
// border next (a binary heap on the quality); each pixel is unwrapped from the neighbour that
// adds it to the border. Fast path on the shared field (UnwrapGuidedFast), reference on the
// padded grid (Grower); both decide every pixel alike (oracle test).
#include "fringe/unwrap/spatial/common_internal.h"

#include <queue>
#include <utility>
#include <vector>

namespace fringe::spatial_internal {
namespace {

// Reference: a heap of padded indices by their (padded) quality.
struct HeapQueue {
  const float* quality;  // padded
  std::priority_queue<std::pair<float, int>> heap;
  void Push(int i) { heap.emplace(quality[i], i); }
  bool Empty() const { return heap.empty(); }
  int Pop() {
    const int i = heap.top().second;
    heap.pop();
    return i;
  }
};

SpatialUnwrapResult QualityGuidedReference(const cv::Mat& wrapped,
                                           const cv::Mat& valid,
                                           const cv::Mat& quality,
                                           const SpatialUnwrapOptions& options) {
  SpatialUnwrapResult result;
  const Prepared p = PrepareRegions(wrapped, valid, options, &result);
  Grower g(p, nullptr);
  const cv::Mat_<float> q = GuidanceQuality(p, quality);
  const std::vector<float> padded = g.Padded(q, 0.0f);
  HeapQueue queue{padded.data(), {}};
  UnwrapGuided(BestPixels(result.labels, result.regions, q, nullptr), &queue, &g);
  g.CopyOut(&result.phase);
  result.valid = p.mask;
  return result;
}

// Fast path: the same heap over the field's quality (levels are not used).
struct FieldHeapQueue {
  const float* quality;  // padded
  std::priority_queue<std::pair<float, int>> heap;
  void Push(int i, int /*level*/) { heap.emplace(quality[i], i); }
  bool Empty() const { return heap.empty(); }
  int Pop() {
    const int i = heap.top().second;
    heap.pop();
    return i;
  }
};

struct BestFirstGrowth {
  Field* f;
  FieldHeapQueue queue;
  BestFirstGrowth(Field* field, const Levels& /*levels*/)
      : f(field), queue{field->quality.get(), {}} {}
  void Seed(int i) { SeedField(f, i, &queue); }
  long Grow() { return GrowField(f, &queue); }
};

SpatialUnwrapResult QualityGuidedFast(const cv::Mat& wrapped,
                                      const cv::Mat& valid,
                                      const cv::Mat& quality,
                                      const SpatialUnwrapOptions& options) {
  return UnwrapGuidedFast<BestFirstGrowth>(wrapped, valid, quality, options, /*levels=*/1);
}

}  // namespace

constinit const SpatialMethodRow kQualityGuidedMethod = {
    {SpatialMethod::kQualityGuided,
     "quality",
     "quality-guided path following (Ghiglia & Pritt 1998): best border pixel next, binary heap",
     "min_region_pixels, count_residues",
     /*uses_quality=*/true,
     &CheckedEntry<SpatialMethod::kQualityGuided, &QualityGuidedFast>},
    &QualityGuidedReference};

}  // namespace fringe::spatial_internal
