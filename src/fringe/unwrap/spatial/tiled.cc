// Tiled multilevel [tiled]: the multilevel growth (GrowFieldDeferred) on bands of `band_rows`
// rows at once (in parallel), each over its rows plus an overlap of max(8, band_rows/16) rows on
// either side; the bands' pieces are joined by integer 2π offsets voted by the pixels two bands
// share; multilevel's result (UnwrapMultilevelFast) where two bands disagree. One
// implementation, also on the reference path (tested against multilevel, spatial_test.cc).
#include "fringe/unwrap/spatial/common_internal.h"

#include <opencv2/imgproc.hpp>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <map>
#include <tuple>
#include <utility>
#include <vector>

namespace fringe::spatial_internal {
namespace {

// Tiled multilevel: the map is cut into bands of whole rows; each band is grown by the
// multilevel growth on its own (the bands in parallel: the growth is one serial walk per
// band), over its rows and an overlap with its neighbours, then the pieces — the 4-connected
// components of the mask inside one band's rows — are joined by integer 2π offsets: every
// valid pixel two bands share votes, weighted by its quality, for the offset between its two
// pieces; each pair of pieces takes the offset of the largest total weight, and the joins are
// made in order of decreasing weight, with a union-find over the pieces. The groups are the
// 4-connected components of the mask: nothing crosses an invalid pixel. A map whose bands
// disagree anywhere (a second offset voted between two pieces, a join contradicting earlier
// ones) is unwrapped by multilevel instead.

// First row of every band, then `rows`. There are max(1, rows / band_rows) bands; each seam
// (the boundary between rows s - 1 and s) is placed within a quarter of a band of its nominal
// place where the least summed quality Σ_x max(0, min(q(s' - 1, x), q(s', x))) of the row
// boundaries s' within an eighth of a band of it is largest (the nearest such on ties). A
// seam then keeps away from steps, noise and the mask, whose pixels have low quality: a step
// along the seam, or a thin strip between the seam and a step, would be unwrapped in its band
// from the wrong side of the step (measured on bench/unwrap_peers.py's step cells).
std::vector<int> BandStarts(const Field& f, int band_rows) {
  const int rows = f.rows, cols = f.cols;
  const int bands = std::max(1, rows / band_rows);
  std::vector<int> start(bands + 1, 0);
  start[bands] = rows;
  const double spacing = static_cast<double>(rows) / bands;
  const int window = static_cast<int>(spacing / 4.0),
            half = std::max(1, static_cast<int>(spacing / 8.0));
  tbb::parallel_for(1, bands, [&](int b) {
    const int nominal = static_cast<int>(std::lround(b * spacing));
    // Summed quality of the row boundaries s' in [first, last] (clamped to [1, rows - 1]).
    const int first = std::max(1, nominal - window - half),
              last = std::min(rows - 1, nominal + window + half);
    std::vector<float> boundary(last - first + 1);
    const int n = cols;
    for (int sb = first; sb <= last; ++sb) {
      const size_t above = static_cast<size_t>(f.Pad(sb - 1, 0)), below = above + f.stride;
      const float* qa = &f.quality[above];
      const float* qb = &f.quality[below];
      const uint8_t* ma = &f.mask[above];
      const uint8_t* mb = &f.mask[below];
      float lane[16] = {};  // independent partial sums: the loop vectorises
      int x = 0;
      for (; x + 16 <= n; x += 16) {
        for (int j = 0; j < 16; ++j) {
          lane[j] +=
              (ma[x + j] & mb[x + j]) ? std::max(0.0f, std::min(qa[x + j], qb[x + j])) : 0.0f;
        }
      }
      for (; x < n; ++x) lane[0] += (ma[x] & mb[x]) ? std::max(0.0f, std::min(qa[x], qb[x])) : 0.0f;
      float sum = 0.0f;
      for (int j = 0; j < 16; ++j) sum += lane[j];
      boundary[sb - first] = sum;
    }
    int best = nominal;
    float best_score = -1.0f;
    for (int d = 0; d <= 2 * window; ++d) {
      const int sb = nominal + (d % 2 == 0 ? d / 2 : -(d + 1) / 2);  // nominal, -1, +1, -2, ...
      if (sb < 1 || sb > rows - 1) continue;
      float score = std::numeric_limits<float>::infinity();
      for (int o = std::max(first, sb - half); o <= std::min(last, sb + half); ++o) {
        score = std::min(score, boundary[o - first]);
      }
      if (score > best_score) {
        best_score = score;
        best = sb;
      }
    }
    start[b] = best;
  });
  return start;
}

// One band: image rows [y0, y1) kept, grown over [r0, r1) = the band and `overlap` rows on
// either side (clamped to the image), in a private padded copy of those rows: the overlap
// gives the growth context beyond its seams (a step near a seam would otherwise leave a thin
// strip between them that the band can reach only across the step), and the two bands' values
// of the same pixels vote for the offset between their pieces.
struct Band {
  int y0 = 0, y1 = 0, r0 = 0, r1 = 0;
  Field grid;           // rows [r0, r1), padded like the image's grid: value and state
  const uint8_t* mask;  // the image's mask and quality at grid index 0
  const float* quality;
  int pieces = 0;            // 4-connected components of the mask in [r0, r1)
  cv::Mat_<int32_t> labels;  // (r1 - r0) × cols, pieces 1..n; empty when one piece
  int Piece(int y, int x) const { return labels.empty() ? 1 : labels(y - r0, x); }
};

// Multilevel growth of the band from its best pixel; when that does not reach every valid
// pixel of the band, its pieces are labelled and the others seeded from their best pixels
// (highest quality, first in raster order on ties).
void GrowBand(const Field& f, const Levels& lv, int levels, Band* band) {
  const int r0 = band->r0, r1 = band->r1, stride = f.stride;
  Field& g = band->grid;
  g.rows = r1 - r0;
  g.cols = f.cols;
  g.stride = stride;
  // Rows r0 - 1 .. r1 of the image's grid (padded rows r0 .. r1 + 1); the first and last are
  // this grid's padding: closed. Mask and quality are read in place.
  const size_t from = static_cast<size_t>(r0) * stride, count = g.size();
  g.value.reset(new float[count]);
  g.state.reset(new uint8_t[count]);
  std::copy_n(&f.value[from], count, g.value.get());
  std::copy_n(&f.state[from], count, g.state.get());
  std::fill_n(g.state.get(), stride, kClosed);
  std::fill_n(&g.state[count - stride], stride, kClosed);
  band->mask = &f.mask[from];
  band->quality = &f.quality[from];
  const float* q = band->quality;

  std::vector<long> per_level(levels, 0);
  long valid = 0;
  int best = -1;  // padded index in g
  for (int y = r0; y < r1; ++y) {
    for (int l = 0; l < levels; ++l) {
      const long n = lv.row_count[static_cast<size_t>(y) * levels + l];
      per_level[l] += n;
      valid += n;
    }
    const int b = lv.row_best[y] < 0 ? -1 : lv.row_best[y] - r0 * stride;
    if (b >= 0 && (best < 0 || q[b] > q[best])) best = b;
  }
  if (best < 0) return;
  LevelQueue queue(per_level);
  SeedField(&g, best, &queue, kDone);
  band->pieces = 1;
  if (1 + GrowFieldDeferred(&g, &queue, q) == valid) return;
  const cv::Mat mask(g.rows, g.cols, CV_8U, const_cast<uint8_t*>(&band->mask[g.Pad(0, 0)]), stride);
  band->labels.create(g.rows, g.cols);
  const int components = cv::connectedComponents(mask, band->labels, 4, CV_32S);
  const int first = band->labels(best / stride - 1, best % stride - 1);
  std::vector<int> seed(components, -1);
  for (int y = 0; y < g.rows; ++y) {
    const int32_t* l = band->labels[y];
    const int row = g.Pad(y, 0);
    for (int x = 0; x < g.cols; ++x) {
      const int32_t c = l[x];
      if (c != 0 && (seed[c] < 0 || q[row + x] > q[seed[c]])) seed[c] = row + x;
    }
  }
  for (int c = 1; c < components; ++c) {
    if (c != first) SeedField(&g, seed[c], &queue, kDone);
  }
  GrowFieldDeferred(&g, &queue, q);
  band->pieces = components - 1;
}

// The 2π offset k voted for by the pixels two pieces share (a of the band above, b of the band
// below: piece b is raised by 2π·k to join a), with the total weight and number of voters.
struct SeamVote {
  int a, b, k;
  double weight;
  long count;
};

// Votes of the rows two consecutive bands share, one entry per (a, b, k), in (a, b, k) order.
std::vector<SeamVote> SeamVotes(const Band& upper,
                                const Band& lower,
                                int base_upper,
                                int base_lower) {
  std::map<std::tuple<int, int, int>, std::pair<double, long>> sums;
  std::tuple<int, int, int> last{-1, -1, 0};
  double weight = 0.0;
  long count = 0;
  auto flush = [&]() {
    if (count == 0) return;
    auto& s = sums[last];
    s.first += weight;
    s.second += count;
    weight = 0.0;
    count = 0;
  };
  const Field& g = lower.grid;
  for (int y = lower.r0; y < upper.r1; ++y) {
    const size_t row = static_cast<size_t>(g.Pad(y - lower.r0, 0));
    const uint8_t* m = &lower.mask[row];
    const float* q = &lower.quality[row];
    const float* vb = &g.value[row];
    const float* va = &upper.grid.value[upper.grid.Pad(y - upper.r0, 0)];
    for (int x = 0; x < g.cols; ++x) {
      if (!m[x]) continue;
      const std::tuple<int, int, int> key{
          base_upper + upper.Piece(y, x) - 1,
          base_lower + lower.Piece(y, x) - 1,
          static_cast<int>(std::nearbyint((va[x] - vb[x]) * kInvTwoPiF))};
      if (key != last) {
        flush();
        last = key;
      }
      weight += std::max(0.0f, q[x]);
      ++count;
    }
  }
  flush();
  std::vector<SeamVote> out;
  out.reserve(sums.size());
  for (const auto& [key, s] : sums) {
    out.push_back({std::get<0>(key), std::get<1>(key), std::get<2>(key), s.first, s.second});
  }
  return out;
}

SpatialUnwrapResult UnwrapTiled(const cv::Mat& wrapped,
                                const cv::Mat& valid,
                                const cv::Mat& quality,
                                const SpatialUnwrapOptions& options) {
  SpatialUnwrapResult result;
  Field f;
  FillField(wrapped, valid, &f);
  const int rows = f.rows, cols = f.cols;
  result.phase.create(rows, cols);
  result.valid.create(rows, cols);
  result.labels.create(rows, cols);
  // Regions too small to keep leave the mask first (as in multilevel).
  const bool labelled_first = options.min_region_pixels > 1;
  if (labelled_first) {
    if (options.count_residues) result.residues = FieldResidues(f);
    std::vector<int32_t> relabel;
    const int kept =
        LabelFieldRegions(f, options.min_region_pixels, &result.valid, &result.labels, &relabel);
    if (kept != static_cast<int>(relabel.size()) - 1) DropUnkeptRegions(result.labels, relabel, &f);
  }
  FieldQuality(quality, &f, options.count_residues && !labelled_first ? &result.residues : nullptr);
  const int levels = options.quality_levels;
  const Levels lv = FieldLevels(levels, &f, /*per_row=*/true);
  const std::vector<int> start = BandStarts(f, options.band_rows);
  const int bands = static_cast<int>(start.size()) - 1;
  const int overlap = bands > 1 ? std::max(8, options.band_rows / 16) : 0;
  std::vector<Band> band(bands);
  tbb::parallel_for(0, bands, [&](int b) {
    Band& d = band[b];
    d.y0 = start[b];
    d.y1 = start[b + 1];
    d.r0 = std::max(0, d.y0 - overlap);
    d.r1 = std::min(rows, d.y1 + overlap);
    GrowBand(f, lv, levels, &d);
  });

  // Pieces: band b's are base[b] .. base[b] + pieces - 1 (label l -> base[b] + l - 1).
  std::vector<int> base(bands + 1, 0);
  for (int b = 0; b < bands; ++b) base[b + 1] = base[b] + band[b].pieces;
  const int pieces = base[bands];
  std::vector<std::vector<SeamVote>> seam_votes(bands);
  tbb::parallel_for(1, bands, [&](int b) {
    seam_votes[b] = SeamVotes(band[b - 1], band[b], base[b - 1], base[b]);
  });
  // Per (a, b) the k of the largest weight (then count, then the smaller |k|, then the
  // smaller k); the joins in order of decreasing weight.
  auto better = [](const SeamVote& u, const SeamVote& v) {
    if (u.weight != v.weight) return u.weight > v.weight;
    if (u.count != v.count) return u.count > v.count;
    if (std::abs(u.k) != std::abs(v.k)) return std::abs(u.k) < std::abs(v.k);
    return u.k < v.k;
  };
  std::vector<SeamVote> joins;
  bool consistent = true;  // every shared pixel agrees with the offsets of the joins
  for (int b = 1; b < bands; ++b) {
    const size_t seam_first = joins.size();
    for (const SeamVote& v : seam_votes[b]) {
      if (joins.size() > seam_first && joins.back().a == v.a && joins.back().b == v.b) {
        consistent = false;
        if (better(v, joins.back())) joins.back() = v;
      } else {
        joins.push_back(v);
      }
    }
  }
  std::sort(joins.begin(), joins.end(), [](const SeamVote& u, const SeamVote& v) {
    if (u.weight != v.weight) return u.weight > v.weight;
    if (u.count != v.count) return u.count > v.count;
    return std::tie(u.a, u.b) < std::tie(v.a, v.b);
  });
  // Union-find over the pieces: parent (-1 at a root) and the order offset to the parent.
  std::vector<int> parent(pieces, -1), offset(pieces, 0), size(pieces, 1);
  auto find = [&](int p, int* k) {
    int total = 0;
    while (parent[p] >= 0) {
      total += offset[p];
      p = parent[p];
    }
    *k = total;
    return p;
  };
  for (const SeamVote& j : joins) {
    int ka = 0, kb = 0;
    const int ra = find(j.a, &ka), rb = find(j.b, &kb);
    if (ra == rb) {
      consistent = consistent && kb - ka == j.k;
      continue;
    }
    // k(b) - k(a) = j.k with k(p) = k(root) + (p's offset to its root).
    const int rb_minus_ra = j.k + ka - kb;
    if (size[ra] >= size[rb]) {
      parent[rb] = ra;
      offset[rb] = rb_minus_ra;
      size[ra] += size[rb];
    } else {
      parent[ra] = rb;
      offset[ra] = -rb_minus_ra;
      size[rb] += size[ra];
    }
  }
  // A band that unwrapped part of its pixels differently from its neighbour (a piece reached
  // only across a discontinuity or noise near a seam: the bands lack each other's context
  // there) shows it in the rows they share. Such a map is unwrapped by multilevel instead.
  if (!consistent) return UnwrapMultilevelFast(wrapped, valid, quality, options);
  // Regions numbered in the order of the first kept pixel of each (as connected-component
  // labelling numbers them): the first row of a region's first band holding one of its pixels
  // is scanned in raster order, so regions are numbered as they are met in a raster scan.
  std::vector<int32_t> region(pieces, 0), root_region(pieces, 0);
  std::vector<int> order(pieces, 0);
  std::vector<int> root(pieces, 0);
  for (int p = 0; p < pieces; ++p) root[p] = find(p, &order[p]);
  for (int b = 0; b < bands; ++b) {
    const Band& d = band[b];
    for (int y = d.y0; y < d.y1; ++y) {
      const uint8_t* m = &f.mask[f.Pad(y, 0)];
      for (int x = 0; x < cols; ++x) {
        if (!m[x]) continue;
        const int p = base[b] + d.Piece(y, x) - 1;
        if (region[p] != 0) continue;
        if (root_region[root[p]] == 0) root_region[root[p]] = ++result.regions;
        region[p] = root_region[root[p]];
        if (d.labels.empty()) break;  // one piece: the rest of the band is in it
      }
      if (d.labels.empty() && d.pieces > 0 && region[base[b]] != 0) break;
    }
  }
  ParallelForRows(rows, [&](int y0, int y1) {
    int b = static_cast<int>(std::upper_bound(start.begin(), start.end(), y0) - start.begin()) - 1;
    for (int y = y0; y < y1; ++y) {
      while (y >= start[b + 1]) ++b;
      const Band& d = band[b];
      const size_t row = static_cast<size_t>(d.grid.Pad(y - d.r0, 0));
      const float* v = &d.grid.value[row];
      const uint8_t* m = &f.mask[f.Pad(y, 0)];
      float* out = result.phase[y];
      uint8_t* ok = result.valid[y];
      int32_t* l = result.labels[y];
      if (d.pieces == 0) {
        std::fill_n(out, cols, kNaN);
        std::fill_n(ok, cols, uint8_t{0});
        std::fill_n(l, cols, 0);
      } else if (d.labels.empty()) {
        const int p = base[b];
        const int32_t r = region[p];
        const float shift = kTwoPiF * static_cast<float>(order[p]);
        for (int x = 0; x < cols; ++x) {
          out[x] = m[x] ? (shift != 0.0f ? v[x] + shift : v[x]) : kNaN;
          ok[x] = m[x];
          l[x] = m[x] ? r : 0;
        }
      } else {
        const int32_t* pl = d.labels[y - d.r0];
        for (int x = 0; x < cols; ++x) {
          if (!m[x]) {
            out[x] = kNaN;
            ok[x] = 0;
            l[x] = 0;
            continue;
          }
          const int p = base[b] + pl[x] - 1;
          out[x] = order[p] != 0 ? v[x] + kTwoPiF * static_cast<float>(order[p]) : v[x];
          ok[x] = 1;
          l[x] = region[p];
        }
      }
    }
  });
  return result;
}

}  // namespace

constinit const SpatialMethodRow kTiledMethod = {
    {SpatialMethod::kTiledMultilevel,
     "tiled",
     "multilevel on bands of band_rows rows in parallel, joined by voted 2pi offsets; multilevel "
     "where the bands disagree",
     "quality_levels, band_rows, min_region_pixels, count_residues",
     /*uses_quality=*/true,
     &CheckedEntry<SpatialMethod::kTiledMultilevel, &UnwrapTiled>},
    &UnwrapTiled};

}  // namespace fringe::spatial_internal
