// Scanline [scanline]: raster order, each pixel from its left (else upper) neighbour; pixels
// raster order cannot reach (behind the mask) are filled breadth-first from the unwrapped ones.
// One implementation, on the reference grid (Grower).
#include "fringe/unwrap/spatial/common_internal.h"

#include <vector>

namespace fringe::spatial_internal {
namespace {

void FollowScanlines(const Prepared& p, const cv::Mat_<int32_t>& labels, int regions, Grower* g) {
  std::vector<uint8_t> seeded(regions + 1, 0);
  bool pending = false;
  for (int y = 0; y < g->rows; ++y) {
    const uint8_t* m = p.mask[y];
    const int32_t* l = labels[y];
    for (int x = 0; x < g->cols; ++x) {
      if (!m[x]) continue;
      const int i = g->Pad(y, x);
      if (g->Done(i - 1)) {
        g->UnwrapFrom(i - 1, i);
      } else if (g->Done(i - g->stride)) {
        g->UnwrapFrom(i - g->stride, i);
      } else if (!seeded[l[x]]) {
        seeded[l[x]] = 1;
        g->Seed(i);
      } else {
        pending = true;
      }
    }
  }
  if (pending) {
    std::vector<int> queue = g->Frontier();
    g->Flood(&queue);
  }
}

SpatialUnwrapResult UnwrapScanline(const cv::Mat& wrapped,
                                   const cv::Mat& valid,
                                   const cv::Mat& /*quality*/,
                                   const SpatialUnwrapOptions& options) {
  SpatialUnwrapResult result;
  const Prepared p = PrepareRegions(wrapped, valid, options, &result);
  Grower g(p, nullptr);
  FollowScanlines(p, result.labels, result.regions, &g);
  g.CopyOut(&result.phase);
  result.valid = p.mask;
  return result;
}

}  // namespace

constinit const SpatialMethodRow kScanlineMethod = {
    {SpatialMethod::kScanline,
     "scanline",
     "raster order, each pixel from its left (else upper) neighbour; the rest breadth-first",
     "min_region_pixels, count_residues",
     /*uses_quality=*/false,
     &CheckedEntry<SpatialMethod::kScanline, &UnwrapScanline>},
    &UnwrapScanline};

}  // namespace fringe::spatial_internal
