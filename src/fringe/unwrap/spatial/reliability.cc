// Reliability sorting [reliability], Herráez et al. (2002): edges sorted by increasing
// D²_i + D²_j (squared second differences of their two pixels, SquaredSecondDifferences; ties
// in raster order), merged in that order into groups (non-continuous path; union-find with 2π
// offsets, FindWithOffset). Uses only its own reliability, not `quality`.
// The fast path drops the largest edge of every 2×2 loop (exact, see there; the residues are
// counted on the same loops), builds the other edges in parallel, sorts (key, edge) pairs
// packed in 64 bits by a parallel LSD radix sort, prefetches the union-find nodes of the edges
// ahead and labels the regions from the union-find roots (which are the 4-connected
// components). Same edge order and union-find decisions as the reference (oracle test).
#include "fringe/unwrap/spatial/common_internal.h"

#include <opencv2/imgproc.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <array>
#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

namespace fringe::spatial_internal {
namespace {

// Herráez et al. 2002: edges by decreasing reliability, merged with union-find; each node keeps
// its 2π offset n relative to its parent (n_node - n_parent), path-compressed.
void UnwrapReliability(const Prepared& p, cv::Mat_<float>* psi) {
  const int rows = p.phi.rows, cols = p.phi.cols;
  const int n = rows * cols;
  // Edge order: increasing D²_i + D²_j, as in Herráez et al.'s code (and scikit-image): a sum
  // of 1/D would let one excellent pixel carry an edge to a noisy one.
  const cv::Mat_<float> r = SquaredSecondDifferences(p);
  const float* rel = r.ptr<float>(0);
  const float* phi = p.phi.ptr<float>(0);
  const uint8_t* m = p.mask.ptr<uint8_t>(0);

  // Edge = 8·pixel + 4·(0: right neighbour, 1: lower) + (t + 1), t = the order step n_j - n_i
  // in {-1, 0, 1} that brings the wrapped difference into (-π, π] (computed here, in raster
  // order, so that the merge loop reads no phase). Key = the bits of the D² sum (float >= 0,
  // +inf included: its bits order as unsigned integers), sorted ascending and stably (ties in
  // raster order) by an LSD radix sort — hand-written: the standard
  // library has no radix sort and std::stable_sort of 2·10⁶ edges costs several times more.
  // The order must be exact: keys quantised to 16 bits (bins of 0.8 %) changed the outcome of
  // the σ = 0.9 rad cell of bench/unwrap_peers.py by 1 % (0.823 vs 0.832 correct; the exact
  // order gives scikit-image's 0.832 to the pixel).
  std::vector<uint32_t> keys, ids;
  keys.reserve(2 * static_cast<size_t>(n));
  ids.reserve(2 * static_cast<size_t>(n));
  auto key_of = [](float s) {
    uint32_t bits;
    std::memcpy(&bits, &s, sizeof bits);
    return bits;
  };
  for (int y = 0; y < rows; ++y) {
    const int row = y * cols;
    for (int x = 0; x < cols; ++x) {
      const int i = row + x;
      if (!m[i]) continue;
      if (x + 1 < cols && m[i + 1]) {
        const int t = -static_cast<int>(std::nearbyint((phi[i + 1] - phi[i]) * kInvTwoPiF));
        keys.push_back(key_of(rel[i] + rel[i + 1]));
        ids.push_back(8u * i + static_cast<uint32_t>(t + 1));
      }
      if (y + 1 < rows && m[i + cols]) {
        const int t = -static_cast<int>(std::nearbyint((phi[i + cols] - phi[i]) * kInvTwoPiF));
        keys.push_back(key_of(rel[i] + rel[i + cols]));
        ids.push_back(8u * i + 4u + static_cast<uint32_t>(t + 1));
      }
    }
  }
  const size_t edges = keys.size();
  std::vector<uint32_t> sorted(edges);
  {
    // Three passes of 11-bit digits (bit 31, the sign, is 0): 2048 buckets keep every pass's
    // scattered writes within L2, which two passes of 65536 buckets do not.
    std::vector<uint32_t> keys2(edges), ids2(edges);
    std::array<uint32_t, 2049> start;
    for (int pass = 0; pass < 3; ++pass) {
      const int shift = 11 * pass;
      start.fill(0u);
      for (size_t e = 0; e < edges; ++e) ++start[((keys[e] >> shift) & 2047u) + 1u];
      for (int b = 0; b < 2048; ++b) start[b + 1] += start[b];
      if (pass < 2) {
        for (size_t e = 0; e < edges; ++e) {
          const uint32_t dst = start[(keys[e] >> shift) & 2047u]++;
          keys2[dst] = keys[e];
          ids2[dst] = ids[e];
        }
        keys.swap(keys2);
        ids.swap(ids2);
      } else {
        for (size_t e = 0; e < edges; ++e) sorted[start[(keys[e] >> shift) & 2047u]++] = ids[e];
      }
    }
  }
  std::vector<uint32_t>().swap(keys);
  std::vector<uint32_t>().swap(ids);

  // Node: parent index, or -(group size) at a root; offset n_node - n_parent (0 at a root).
  using Node = OffsetNode;
  std::vector<Node> node(n, Node{-1, 0});
  auto find = [&](int i, int* to_root) { return FindWithOffset(node.data(), i, to_root); };
  for (size_t e = 0; e < edges; ++e) {
    const uint32_t id = sorted[e];
    const int i = static_cast<int>(id >> 3);
    const int j = (id & 4u) ? i + cols : i + 1;
    const int t = static_cast<int>(id & 3u) - 1;
    int ai, aj;
    const int ri = find(i, &ai);
    const int rj = find(j, &aj);
    if (ri == rj) continue;
    // n_j - n_i = t  =>  n_rj - n_ri = t - a_j + a_i.
    const int rj_minus_ri = t - aj + ai;
    if (node[ri].parent <= node[rj].parent) {  // ri's group is at least as large
      node[ri].parent += node[rj].parent;
      node[rj] = Node{ri, rj_minus_ri};
    } else {
      node[rj].parent += node[ri].parent;
      node[ri] = Node{rj, -rj_minus_ri};
    }
  }
  float* out = psi->ptr<float>(0);
  for (int i = 0; i < n; ++i) {
    if (!m[i]) continue;
    int k;
    find(i, &k);
    out[i] = phi[i] + kTwoPiF * static_cast<float>(k);
  }
}

SpatialUnwrapResult ReliabilityReference(const cv::Mat& wrapped,
                                         const cv::Mat& valid,
                                         const cv::Mat& /*quality*/,
                                         const SpatialUnwrapOptions& options) {
  SpatialUnwrapResult result;
  const Prepared p = PrepareRegions(wrapped, valid, options, &result);
  UnwrapReliability(p, &result.phase);
  result.valid = p.mask;
  return result;
}

// Herráez et al. 2002 on the fast path: the same edge order (increasing D²_i + D²_j, ties in
// raster order), the same union-find decisions.
SpatialUnwrapResult ReliabilityFast(const cv::Mat& wrapped,
                                    const cv::Mat& valid,
                                    const cv::Mat& /*quality*/,
                                    const SpatialUnwrapOptions& options) {
  SpatialUnwrapResult result;
  Prepared p = Prepare(wrapped, valid);
  // Residues: counted with the loop filter below, unless small regions leave the mask first.
  const bool residues_first = options.count_residues && options.min_region_pixels > 1;
  if (residues_first) Residues(p, &result.residues);
  const int rows = p.phi.rows, cols = p.phi.cols;
  if (options.min_region_pixels > 1) {
    // Regions too small to keep leave the mask first (they are no neighbours in the second
    // differences); the union-find below then finds only the kept ones.
    cv::Mat labels, stats, centroids;
    cv::connectedComponentsWithStats(p.mask, labels, stats, centroids, 4, CV_32S);
    for (int i = 0; i < rows * cols; ++i) {
      const int c = labels.ptr<int32_t>(0)[i];
      if (c > 0 && stats.at<int>(c, cv::CC_STAT_AREA) < options.min_region_pixels) p.mask(i) = 0;
    }
  }
  const int n = rows * cols;
  const cv::Mat_<float> r = SquaredSecondDifferences(p);
  const float* rel = r.ptr<float>(0);
  const float* phi = p.phi.ptr<float>(0);
  const uint8_t* m = p.mask.ptr<uint8_t>(0);

  // Edges as 64-bit items (key << 32 | id), key = the bits of the D² sum (float >= 0: its
  // bits order as unsigned integers), id = 8·pixel + 4·(0: right, 1: down) + (t + 1) as in
  // UnwrapReliability. Items generated in raster order and sorted stably by key are in
  // (key, id) order: the reference's order.
  auto item_of = [&](int i, int dir) {
    const int j = dir ? i + cols : i + 1;
    const int t = -static_cast<int>(std::nearbyint((phi[j] - phi[i]) * kInvTwoPiF));
    const float sum = rel[i] + rel[j];
    uint32_t bits;
    std::memcpy(&bits, &sum, sizeof bits);
    return (static_cast<uint64_t>(bits) << 32) |
           (8u * static_cast<uint32_t>(i) + 4u * dir + static_cast<uint32_t>(t + 1));
  };
  // Filter (exact): the largest edge (in the (key, id) order) of every 2×2 loop of valid pixels
  // closes a cycle of smaller edges, so it is in no minimum spanning forest (cycle property;
  // the forest is unique under a total order) and Kruskal's merge would reject it. Only the
  // other edges go on (50–60 % of them, measured): the merge then makes the same unions in the same
  // order (a rejected edge changes no group). keep[2·i + dir]: the edge of pixel i to the
  // right (dir 0) or down (dir 1) goes on.
  std::unique_ptr<uint8_t[]> keep(new uint8_t[2 * static_cast<size_t>(n)]);
  // Loops: the largest edge of every 2x2 loop of valid pixels is in no minimum spanning forest.
  auto order_of = [&](int i, int dir) -> uint64_t {
    const float sum = rel[i] + rel[dir ? i + cols : i + 1];
    uint32_t bits;
    std::memcpy(&bits, &sum, sizeof bits);
    return (static_cast<uint64_t>(bits) << 32) | (8u * static_cast<uint32_t>(i) + 4u * dir);
  };
  // loop_max[i]: which edge of the loop with top-left pixel i is its largest (0 top, 1 bottom,
  // 2 left, 3 right), 4 when the loop is not whole.
  // The same loops' residues (as Residues) when asked for.
  std::unique_ptr<uint8_t[]> loop_max(new uint8_t[n]);
  const bool residues_here = options.count_residues && !residues_first;
  std::vector<long> row_residues(rows, 0);
  ParallelForRows(rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      long charges = 0;
      for (int i = y * cols, end = i + cols; i < end; ++i) {
        if (y + 1 >= rows || i + 1 >= end || !(m[i] & m[i + 1] & m[i + cols] & m[i + cols + 1])) {
          loop_max[i] = 4;
          continue;
        }
        const uint64_t e[4] = {
            order_of(i, 0), order_of(i + cols, 0), order_of(i, 1), order_of(i + 1, 1)};
        int k = 0;
        for (int c = 1; c < 4; ++c) k = e[c] > e[k] ? c : k;
        loop_max[i] = static_cast<uint8_t>(k);
        if (residues_here) {
          const float* a = phi + i;
          const float* b = a + cols;
          const float sum = WrapAngleFast(a[1] - a[0]) + WrapAngleFast(b[1] - a[1]) +
                            WrapAngleFast(b[0] - b[1]) + WrapAngleFast(a[0] - b[0]);
          charges += static_cast<int>(std::nearbyint(sum * kInvTwoPiF)) != 0;
        }
      }
      row_residues[y] = charges;
    }
  });
  if (residues_here) {
    result.residues = 0;
    for (long c : row_residues) result.residues += c;
  }
  ParallelForRows(rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      for (int i = y * cols, end = i + cols; i < end; ++i) {
        const bool right = i + 1 < end && m[i] && m[i + 1];
        const bool down = y + 1 < rows && m[i] && m[i + cols];
        keep[2 * static_cast<size_t>(i)] =
            right && !(y > 0 && loop_max[i - cols] == 1) && loop_max[i] != 0;
        keep[2 * static_cast<size_t>(i) + 1] =
            down && !(i > y * cols && loop_max[i - 1] == 3) && loop_max[i] != 2;
      }
    }
  });
  // The kept edges in raster order: per row, count, then fill.
  std::vector<size_t> row_start(rows + 1, 0);
  ParallelForRows(rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const uint8_t* k = &keep[2 * static_cast<size_t>(y) * cols];
      size_t c = 0;
      for (int x = 0; x < 2 * cols; ++x) c += k[x];
      row_start[y + 1] = c;
    }
  });
  for (int y = 0; y < rows; ++y) row_start[y + 1] += row_start[y];
  const size_t edges = row_start[rows];
  std::unique_ptr<uint64_t[]> items(new uint64_t[std::max<size_t>(edges, 1)]);
  std::unique_ptr<uint64_t[]> items2(new uint64_t[std::max<size_t>(edges, 1)]);
  ParallelForRows(rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      uint64_t* out = &items[row_start[y]];
      for (int i = y * cols, end = i + cols; i < end; ++i) {
        if (keep[2 * static_cast<size_t>(i)]) *out++ = item_of(i, 0);
        if (keep[2 * static_cast<size_t>(i) + 1]) *out++ = item_of(i, 1);
      }
    }
  });
  keep.reset();
  // LSD radix sort on the key's 31 bits (sign 0): 3 passes of 11-bit digits, each pass over
  // kBlocks fixed blocks in parallel (histogram, then a stable scatter from per-block offsets).
  std::unique_ptr<uint32_t[]> sorted(new uint32_t[std::max<size_t>(edges, 1)]);
  {
    constexpr int kBlocks = 4, kBuckets = 2048;
    std::vector<std::array<uint32_t, kBuckets>> hist(kBlocks);
    auto block = [&](int k) { return edges * k / kBlocks; };
    for (int pass = 0; pass < 3; ++pass) {
      const int shift = 32 + 11 * pass;
      const uint64_t* in = items.get();
      tbb::parallel_for(0, kBlocks, [&](int k) {
        std::array<uint32_t, kBuckets>& h = hist[k];
        h.fill(0u);
        for (size_t e = block(k), end = block(k + 1); e < end; ++e) ++h[(in[e] >> shift) & 2047u];
      });
      // Offsets: bucket-major, then block order (stable).
      uint32_t sum = 0;
      for (int b = 0; b < kBuckets; ++b) {
        for (int k = 0; k < kBlocks; ++k) {
          const uint32_t c = hist[k][b];
          hist[k][b] = sum;
          sum += c;
        }
      }
      uint64_t* out = items2.get();
      uint32_t* ids = sorted.get();
      tbb::parallel_for(0, kBlocks, [&](int k) {
        std::array<uint32_t, kBuckets>& h = hist[k];
        const size_t end = block(k + 1);
        if (pass < 2) {
          for (size_t e = block(k); e < end; ++e) out[h[(in[e] >> shift) & 2047u]++] = in[e];
        } else {
          for (size_t e = block(k); e < end; ++e) {
            ids[h[(in[e] >> shift) & 2047u]++] = static_cast<uint32_t>(in[e]);
          }
        }
      });
      items.swap(items2);
    }
  }
  items.reset();
  items2.reset();

  // Node: parent index, or -(group size) at a root; offset n_node - n_parent (0 at a root).
  using Node = OffsetNode;
  std::unique_ptr<Node[]> node(new Node[n]);
  tbb::parallel_for(tbb::blocked_range<int>(0, n, 1 << 16), [&](const tbb::blocked_range<int>& b) {
    std::fill(&node[b.begin()], &node[0] + b.end(), Node{-1, 0});
  });
  auto find = [&](int i, int* to_root) { return FindWithOffset(node.get(), i, to_root); };
  // The nodes of the edge kAhead places ahead are fetched while this one merges: the merge
  // order is random over the image, so the loop is otherwise bound by memory latency.
  constexpr size_t kAhead = 16;
  const uint32_t* ids = sorted.get();
  for (size_t e = 0; e < edges; ++e) {
    if (e + kAhead < edges) {
      const uint32_t ahead = ids[e + kAhead];
      const int ai = static_cast<int>(ahead >> 3);
      __builtin_prefetch(&node[ai], 1);
      __builtin_prefetch(&node[(ahead & 4u) ? ai + cols : ai + 1], 1);
    }
    if (e + kAhead / 2 < edges) {
      // Their parents, half-way: the nodes themselves should have arrived by now.
      const uint32_t ahead = ids[e + kAhead / 2];
      const int ai = static_cast<int>(ahead >> 3);
      const int aj = (ahead & 4u) ? ai + cols : ai + 1;
      if (node[ai].parent >= 0) __builtin_prefetch(&node[node[ai].parent], 1);
      if (node[aj].parent >= 0) __builtin_prefetch(&node[node[aj].parent], 1);
    }
    const uint32_t id = ids[e];
    const int i = static_cast<int>(id >> 3);
    const int j = (id & 4u) ? i + cols : i + 1;
    const int t = static_cast<int>(id & 3u) - 1;
    int ai, aj;
    const int ri = find(i, &ai);
    const int rj = find(j, &aj);
    if (ri == rj) continue;
    const int rj_minus_ri = t - aj + ai;
    if (node[ri].parent <= node[rj].parent) {
      node[ri].parent += node[rj].parent;
      node[rj] = Node{ri, rj_minus_ri};
    } else {
      node[rj].parent += node[ri].parent;
      node[ri] = Node{rj, -rj_minus_ri};
    }
  }
  sorted.reset();

  // ψ and the root of every valid pixel (read-only finds, in parallel), then the labels in
  // raster order of each region's first pixel (the order of cv::connectedComponents).
  result.phase.create(rows, cols);
  result.valid.create(rows, cols);
  result.labels.create(rows, cols);
  ParallelForRows(rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      float* out = result.phase[y];
      int32_t* l = result.labels[y];
      const int row = y * cols;
      for (int x = 0; x < cols; ++x) {
        const int i = row + x;
        if (!m[i]) {
          out[x] = kNaN;
          l[x] = -1;
          continue;
        }
        int root = i, k = 0;
        while (node[root].parent >= 0) {
          k += node[root].offset;
          root = node[root].parent;
        }
        out[x] = phi[i] + kTwoPiF * static_cast<float>(k);
        l[x] = root;
      }
    }
  });
  // Root -> label: node[root].offset (0 at roots) is free to hold it (+1, 0 = not yet seen).
  int32_t* labels = result.labels.ptr<int32_t>(0);
  float* out = result.phase.ptr<float>(0);
  uint8_t* ok = result.valid.ptr<uint8_t>(0);
  for (int i = 0; i < n; ++i) {
    const int32_t root = labels[i];
    if (root < 0) {
      labels[i] = 0;
      ok[i] = 0;
      continue;
    }
    Node& rn = node[root];
    if (rn.offset == 0) {
      rn.offset = -rn.parent >= options.min_region_pixels ? ++result.regions : -1;
    }
    if (rn.offset < 0) {
      labels[i] = 0;
      ok[i] = 0;
      out[i] = kNaN;
    } else {
      labels[i] = rn.offset;
      ok[i] = 1;
    }
  }
  return result;
}

}  // namespace

constinit const SpatialMethodRow kReliabilityMethod = {
    {SpatialMethod::kReliabilitySorting,
     "reliability",
     "reliability sorting (Herraez et al. 2002): edges by increasing second differences, merged by "
     "a union-find with 2pi offsets",
     "min_region_pixels, count_residues",
     /*uses_quality=*/false,
     &CheckedEntry<SpatialMethod::kReliabilitySorting, &ReliabilityFast>},
    &ReliabilityReference};

}  // namespace fringe::spatial_internal
