// Parts shared by the spatial unwrapping methods (spatial.h), one file per method beside this
// one (not installed API):
//  * the checks of UnwrapSpatial, the method rows (SpatialMethodRow, one per method file) and
//    the checked entry point every row hands out;
//  * the reference form of every path: the wrapped phase and mask (Prepared), the
//    second-difference reliability, residues, the regions, and the padded grid of the
//    path-following methods (Grower);
//  * the fast guided paths (flood fill, quality-guided, multilevel, tiled): one padded grid that
//    holds φ and then ψ (Field), the quality levels, the level queue, the growth rules and the
//    driver that seeds and labels the regions (UnwrapGuidedFast);
//  * the union-find with 2π offsets of reliability sorting.
// Hot helpers are inline here so that every method's file can inline them as the single file
// before it did.
#pragma once

#include "fringe/core/angles.h"
#include "fringe/core/parallel.h"
#include "fringe/unwrap/spatial.h"

#include <opencv2/core.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <numbers>
#include <vector>

namespace fringe::spatial_internal {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kMaxReliability = 1e6f;
constexpr float kBorderPenalty = 1e4f;

// ---------------------------------------------------------------------------------------------
// Checks and method rows.

/// UnwrapSpatial's entry point signature (also of the reference paths).
using SpatialUnwrapFn = SpatialUnwrapResult (*)(const cv::Mat& wrapped,
                                                const cv::Mat& valid,
                                                const cv::Mat& quality,
                                                const SpatialUnwrapOptions& options);

/// A method as its file defines it: the public row (SpatialMethods()) and its reference
/// implementation (spatial_reference.h: the straightforward form the fast path must match, or
/// the method's only implementation), which expects checked inputs and options.
struct SpatialMethodRow {
  SpatialMethodInfo info;
  SpatialUnwrapFn reference;
};

/// The rows, one per method file; spatial.cc lists them in enum order.
extern const SpatialMethodRow kScanlineMethod;
extern const SpatialMethodRow kFloodFillMethod;
extern const SpatialMethodRow kQualityGuidedMethod;
extern const SpatialMethodRow kMultilevelMethod;
extern const SpatialMethodRow kReliabilityMethod;
extern const SpatialMethodRow kGoldsteinMethod;
extern const SpatialMethodRow kLeastSquaresMethod;
extern const SpatialMethodRow kTiledMethod;

/// Throws InvalidArgumentError "<function>: ..." on an empty map, wrong types or size
/// mismatches (naming both sizes).
void CheckInputs(const cv::Mat& wrapped,
                 const cv::Mat& valid,
                 const cv::Mat& quality,
                 const char* function);

/// UnwrapSpatial's checks: the inputs (CheckInputs), then the options
/// ("UnwrapSpatial: invalid options: <why>").
void CheckUnwrap(const cv::Mat& wrapped,
                 const cv::Mat& valid,
                 const cv::Mat& quality,
                 const SpatialUnwrapOptions& options);

/// A row's entry point: UnwrapSpatial's checks with options.method = kMethod, then `kImpl`.
template <SpatialMethod kMethod, SpatialUnwrapFn kImpl>
SpatialUnwrapResult CheckedEntry(const cv::Mat& wrapped,
                                 const cv::Mat& valid,
                                 const cv::Mat& quality,
                                 const SpatialUnwrapOptions& options) {
  SpatialUnwrapOptions checked = options;
  checked.method = kMethod;
  CheckUnwrap(wrapped, valid, quality, checked);
  return kImpl(wrapped, valid, quality, checked);
}

// ---------------------------------------------------------------------------------------------
// Reference form: wrapped phase, reliability, residues, regions.

/// The wrapped phase re-wrapped to (-π, π] and the mask of usable pixels (valid and finite).
struct Prepared {
  cv::Mat_<float> phi;     // H×W, wrapped; 0 where invalid.
  cv::Mat_<uint8_t> mask;  // H×W, 0/1.
};

Prepared Prepare(const cv::Mat& wrapped, const cv::Mat& valid);

/// D² = H² + V² + D₁² + D₂² of Herráez et al. per pixel; a pixel with only c < 4 of them (their
/// three pixels valid) gets kBorderPenalty·(1 + 4·(their sum)/c), ranking it after every
/// interior pixel as Herráez et al.'s code does (their partial sum is too noisy to compete) but
/// still ordered among its kind; +inf where the pixel is invalid or has none.
cv::Mat_<float> SquaredSecondDifferences(const Prepared& p);

/// R = 1/D (0 where D² is +inf, kMaxReliability where D = 0).
cv::Mat_<float> Reliability(const Prepared& p);

/// Charges of the 2×2 loops (DetectResidues); `count` (may be null) gets the non-zero ones.
cv::Mat_<int8_t> Residues(const Prepared& p, long* count);

/// Quality used for guidance: the caller's map (non-finite = worst) or the reliability.
cv::Mat_<float> GuidanceQuality(const Prepared& p, const cv::Mat& quality);

/// The start of the reference paths (and of scanline, Goldstein and least squares): φ and the
/// mask (Prepare), the residue count when asked for, the regions into result->labels and
/// result->regions (4-connected components of the mask; those under min_region_pixels leave
/// the mask and the labels) and result->phase = NaN everywhere. The caller sets result->valid
/// to the returned mask at the end.
Prepared PrepareRegions(const cv::Mat& wrapped,
                        const cv::Mat& valid,
                        const SpatialUnwrapOptions& options,
                        SpatialUnwrapResult* result);

/// Per region (label 1..n) the pixel of highest quality (first in raster order on ties), among
/// pixels not `blocked`; -1 when none. Image indices.
std::vector<int> BestPixels(const cv::Mat_<int32_t>& labels,
                            int regions,
                            const cv::Mat_<float>& quality,
                            const uint8_t* blocked);

/// Level thresholds from a sample of the valid pixels' quality (sorted here, best first):
/// descending, level l holds q in [t_l, t_{l-1}). The levels halve towards the worst pixels:
/// level l < levels - 1 holds the quantiles [1 - 2^-l, 1 - 2^-(l+1)) of the ranking, the last
/// level the worst 2^-(levels-1). Path-following errors start only next to unreliable pixels,
/// so the order is resolved where they are; among the best half, any order is as good (levels
/// of equal counts, the original scheme of Zhang et al., put all of the worst eighth in one
/// FIFO and let its scan order cross steps and noise; docs/unwrap.md).
std::vector<float> LevelThresholds(std::vector<float>* sample, int levels);

// Shared state of the path-following methods on a grid padded by one invalid pixel on every
// side, so that the 4 neighbours of padded index i are i ± 1 and i ± stride without bounds
// checks. open = valid, not yet unwrapped and not blocked (a branch cut).
struct Grower {
  int rows, cols, stride;
  // Padded; ψ NaN until unwrapped. Raw arrays, filled in parallel below (std::vector would
  // first zero them serially: ~15 MB of stores per megapixel).
  std::unique_ptr<float[]> phi, psi;
  std::unique_ptr<uint8_t[]> open;

  Grower(const Prepared& p, const uint8_t* blocked)
      : rows(p.phi.rows),
        cols(p.phi.cols),
        stride(p.phi.cols + 2),
        phi(new float[static_cast<size_t>(rows + 2) * stride]),
        psi(new float[static_cast<size_t>(rows + 2) * stride]),
        open(new uint8_t[static_cast<size_t>(rows + 2) * stride]) {
    // Padded rows -1 .. rows (py = y + 1 in 0 .. rows + 1).
    ParallelForRows(rows + 2, [&](int py0, int py1) {
      for (int py = py0; py < py1; ++py) {
        float* dst = &phi[static_cast<size_t>(py) * stride];
        float* out = &psi[static_cast<size_t>(py) * stride];
        uint8_t* o = &open[static_cast<size_t>(py) * stride];
        std::fill_n(out, stride, kNaN);
        const int y = py - 1;
        if (y < 0 || y >= rows) {
          std::fill_n(dst, stride, 0.0f);
          std::fill_n(o, stride, uint8_t{0});
          continue;
        }
        const float* ph = p.phi[y];
        const uint8_t* m = p.mask[y];
        const uint8_t* b = blocked == nullptr ? nullptr : blocked + static_cast<size_t>(y) * cols;
        dst[0] = dst[stride - 1] = 0.0f;
        o[0] = o[stride - 1] = 0;
        for (int x = 0; x < cols; ++x) {
          dst[x + 1] = ph[x];
          o[x + 1] = m[x] && (b == nullptr || !b[x]);
        }
      }
    });
  }
  size_t size() const { return static_cast<size_t>(rows + 2) * stride; }
  int Pad(int y, int x) const { return (y + 1) * stride + x + 1; }
  int Pad(int i) const { return Pad(i / cols, i % cols); }
  bool Done(int i) const { return psi[i] == psi[i]; }

  // ψ of `to` from its unwrapped neighbour `from`: the value congruent to φ(to) nearest ψ(from).
  void UnwrapFrom(int from, int to) {
    const float phi_to = phi[to];
    psi[to] = phi_to + kTwoPiF * std::nearbyint((psi[from] - phi_to) * kInvTwoPiF);
    open[to] = 0;
  }
  void Seed(int i) {
    psi[i] = phi[i];
    open[i] = 0;
  }
  template <typename F>
  void ForOpenNeighbours(int i, F&& f) {
    if (open[i - 1]) f(i - 1);
    if (open[i + 1]) f(i + 1);
    if (open[i - stride]) f(i - stride);
    if (open[i + stride]) f(i + stride);
  }
  // Breadth-first from the pixels in `queue` (already unwrapped).
  void Flood(std::vector<int>* queue) {
    for (size_t head = 0; head < queue->size(); ++head) {
      const int i = (*queue)[head];
      ForOpenNeighbours(i, [&](int j) {
        UnwrapFrom(i, j);
        queue->push_back(j);
      });
    }
  }
  // Every unwrapped pixel with an open neighbour (to resume a fill).
  std::vector<int> Frontier() {
    std::vector<int> queue;
    for (int y = 0; y < rows; ++y) {
      for (int i = Pad(y, 0), end = Pad(y, cols); i < end; ++i) {
        if (Done(i) && (open[i - 1] || open[i + 1] || open[i - stride] || open[i + stride])) {
          queue.push_back(i);
        }
      }
    }
    return queue;
  }
  // Re-opens the valid pixels not yet unwrapped (after a blocked fill).
  void Reopen(const cv::Mat_<uint8_t>& mask) {
    for (int y = 0; y < rows; ++y) {
      const uint8_t* m = mask[y];
      for (int x = 0; x < cols; ++x) {
        const int i = Pad(y, x);
        open[i] = m[x] && !Done(i);
      }
    }
  }
  void CopyOut(cv::Mat_<float>* out) const {
    ParallelForRows(rows, [&](int y0, int y1) {
      for (int y = y0; y < y1; ++y) std::copy_n(&psi[Pad(y, 0)], cols, (*out)[y]);
    });
  }
  // A padded copy of an image-sized map (0 in the border).
  template <typename T>
  std::vector<T> Padded(const cv::Mat_<T>& m, T border) const {
    std::vector<T> out(size(), border);
    for (int y = 0; y < rows; ++y) std::copy_n(m[y], cols, &out[Pad(y, 0)]);
    return out;
  }
};

// Path following from each region's best pixel (image indices); `Queue` orders the border.
// As in Ghiglia & Pritt's quality-guided algorithm, a pixel is unwrapped from the neighbour that
// adds it to the border; the queue decides whose neighbours are added next. (Unwrapping it
// instead when it leaves the border, from its best unwrapped neighbour, was measured to change
// nothing on the benchmark's noise cells and costs ~20 % more.) Reference form of flood fill
// (FIFO) and quality-guided (heap).
template <typename Queue>
void UnwrapGuided(const std::vector<int>& seeds, Queue* queue, Grower* g) {
  for (size_t r = 1; r < seeds.size(); ++r) {
    if (seeds[r] < 0) continue;
    const int i = g->Pad(seeds[r]);
    g->Seed(i);
    queue->Push(i);
  }
  while (!queue->Empty()) {
    const int i = queue->Pop();
    g->ForOpenNeighbours(i, [&](int j) {
      g->UnwrapFrom(i, j);
      queue->Push(j);
    });
  }
}

// The 2π order k of a pixel of wrapped phase φ from its `count` (1..4) unwrapped neighbours ψ_c
// with quality w_c (in the order left, right, up, down): each neighbour proposes the k that
// brings φ + 2πk nearest ψ_c; the k whose proposers have the largest total quality (negative
// qualities count 0) wins, ties going to the k of the best single neighbour (highest quality,
// first on ties). Where the neighbours agree — everywhere but next to a residue or a step —
// this is the k of any of them.
// `weight(c)` gives w_c; it is called only where the neighbours disagree.
// Always inlined: it runs once per pixel in the growth loops, and as a template with external
// linkage GCC no longer inlines it by itself (it did while all of it had internal linkage in
// one file; out of line, multilevel took ~20 % longer).
template <typename Weight>
[[gnu::always_inline]] inline float VotedOrder(float phi,
                                               const float* psi,
                                               int count,
                                               Weight&& weight) {
  float order[4];
  bool agree = true;
  for (int c = 0; c < count; ++c) {
    order[c] = std::nearbyint((psi[c] - phi) * kInvTwoPiF);
    agree = agree && order[c] == order[0];
  }
  if (agree) return order[0];
  float w[4], clamped[4];
  int best = 0;
  for (int c = 0; c < count; ++c) {
    w[c] = weight(c);
    clamped[c] = std::max(w[c], 0.0f);
    if (w[c] > w[best]) best = c;
  }
  float k = order[best], k_weight = -1.0f;
  for (int a = 0; a < count; ++a) {
    float sum = 0.0f;
    for (int b = 0; b < count; ++b) sum += order[b] == order[a] ? clamped[b] : 0.0f;
    if (sum > k_weight || (sum == k_weight && order[a] == order[best])) {
      k_weight = sum;
      k = order[a];
    }
  }
  return k;
}

// ---------------------------------------------------------------------------------------------
// Fast paths of the guided methods (flood fill, quality-guided, multilevel, tiled). Same
// decisions as the reference implementations, pixel for pixel (oracle tests in
// spatial_test.cc), with fewer and fused passes:
//  * one padded grid holding φ (0 where invalid) that each pixel overwrites with ψ when it is
//    unwrapped, and one state byte (its quality level while open, kClosed otherwise; multilevel
//    also kQueued and kDone); the maps (wrap + mask; guidance quality + residues; levels +
//    seed) are three parallel passes and the output one more;
//  * their regions are labelled by the growth itself: the best valid pixel of the image is the
//    best of its own region, so it seeds that region; when the growth has reached every valid
//    pixel there is one region and no labelling pass. Otherwise the remaining regions are
//    labelled (cv::connectedComponentsWithStats) and seeded from their best pixels. Regions are
//    independent (nothing crosses the mask, the queues pop per region in the same order
//    whatever else they hold), so the result does not depend on this order;
//  * the border queue of the multilevel method is one array cut into one FIFO per level (the
//    level counts are known before the growth).

constexpr uint8_t kClosed = 255;  // state byte: invalid, padding or already unwrapped.
// Multilevel: a pixel is kQueued once on the border, kDone once unwrapped. Levels use the
// states below kQueued (at most 253 levels on the fast paths).
constexpr uint8_t kQueued = 253, kDone = 254;

struct Field {
  int rows = 0, cols = 0, stride = 0;
  std::unique_ptr<float[]> value;    // padded: φ (0 where invalid), then ψ in place.
  std::unique_ptr<uint8_t[]> mask;   // padded: 1 = valid (padding 0).
  std::unique_ptr<uint8_t[]> state;  // padded: level while open, kClosed otherwise.
  std::unique_ptr<float[]> quality;  // padded guidance quality (interior only).
  long valid_pixels = 0;
  size_t size() const { return static_cast<size_t>(rows + 2) * stride; }
  int Pad(int y, int x) const { return (y + 1) * stride + x + 1; }
};

/// Pass 1: φ re-wrapped (0 where invalid) and the mask, padded; counts the valid pixels.
void FillField(const cv::Mat& wrapped, const cv::Mat& valid, Field* f);

/// Pass 2: the guidance quality (the caller's, non-finite = worst, or the reliability 1/D) into
/// f->quality, and the residue count when `residues` is not null.
void FieldQuality(const cv::Mat& quality, Field* f, long* residues);

/// The residue count of the field (as Residues).
long FieldResidues(const Field& f);

/// Pass 3 (FieldLevels): the level of every valid pixel (LevelThresholds of a strided sample),
/// the state bytes, the pixels per level and the best valid pixel (highest quality, first in
/// raster order on ties; padded index, -1 when none).
struct Levels {
  std::vector<long> count;  // pixels per level
  int best = -1;
  // Only when asked for (per_row): pixels per level of every row (rows × levels) and the best
  // valid pixel of every row (padded index, -1 when none).
  std::vector<int32_t> row_count;
  std::vector<int> row_best;
};

Levels FieldLevels(int levels, Field* f, bool per_row = false);

/// Labels the 4-connected components of the field's mask into `labels` (`mask_image` receives
/// the unpadded 0/1 mask); relabel[c] = region number (1, 2, ...) of component c when it has at
/// least `min_pixels` pixels, else 0. Returns the number of regions kept.
int LabelFieldRegions(const Field& f,
                      int min_pixels,
                      cv::Mat_<uint8_t>* mask_image,
                      cv::Mat_<int32_t>* labels,
                      std::vector<int32_t>* relabel);

/// Clears the field's mask on the components LabelFieldRegions did not keep.
void DropUnkeptRegions(const cv::Mat_<int32_t>& labels,
                       const std::vector<int32_t>& relabel,
                       Field* f);

// One FIFO per level in one array (level l owns count[l] slots); pops the best non-empty level.
struct LevelQueue {
  std::unique_ptr<int[]> items;
  std::vector<long> head, tail;
  int current = 0;
  long size = 0;
  explicit LevelQueue(const std::vector<long>& count) : head(count.size()), tail(count.size()) {
    long total = 0;
    for (size_t l = 0; l < count.size(); ++l) {
      head[l] = tail[l] = total;
      total += count[l];
    }
    items.reset(new int[std::max(1L, total)]);
  }
  void Push(int i, int level) {
    items[tail[level]++] = i;
    current = std::min(current, level);
    ++size;
  }
  bool Empty() const { return size == 0; }
  int Pop() {
    while (head[current] == tail[current]) ++current;
    --size;
    return items[head[current]++];
  }
  /// The item `ahead` places behind the next one of the current level, or -1 (a hint only).
  int Ahead(long ahead) const {
    const long at = head[current] + ahead;
    return at < tail[current] ? items[at] : -1;
  }
};

// Path following from the seeds already pushed (and closed): each open neighbour of a popped
// pixel is unwrapped from it and pushed at its level. Returns the pixels unwrapped.
// The state bytes are written through a type that is not a character type, so that the
// compiler need not assume each store may change the queue's indices.
enum class StateByte : uint8_t {};

template <typename Queue>
long GrowField(Field* f, Queue* queue) {
  float* v = f->value.get();
  StateByte* s = reinterpret_cast<StateByte*>(f->state.get());
  const int stride = f->stride;
  long n = 0;
  while (!queue->Empty()) {
    const int i = queue->Pop();
    const float from = v[i];
    auto visit = [&](int j) {
      const uint8_t level = static_cast<uint8_t>(s[j]);
      if (level == kClosed) return;
      const float phi = v[j];
      v[j] = phi + kTwoPiF * std::nearbyint((from - phi) * kInvTwoPiF);
      s[j] = StateByte{kClosed};
      queue->Push(j, level);
      ++n;
    };
    visit(i - 1);
    visit(i + 1);
    visit(i - stride);
    visit(i + stride);
  }
  return n;
}

// Multilevel (the fast form of its reference growth, multilevel.cc): a pixel is pushed
// (kQueued) when a neighbour is popped, and unwrapped when it is popped itself, by the vote of
// its unwrapped neighbours (VotedOrder).
constexpr long kGrowAhead = 12;

// `quality` (padded like f; null: f's own) is read for the vote weights.
template <typename Queue>
long GrowFieldDeferred(Field* f, Queue* queue, const float* quality = nullptr) {
  float* v = f->value.get();
  StateByte* s = reinterpret_cast<StateByte*>(f->state.get());
  const float* q = quality != nullptr ? quality : f->quality.get();
  const int stride = f->stride;
  long n = 0;
  while (!queue->Empty()) {
    const int i = queue->Pop();
    // The pixels popped soon are scattered over the image when the quality is noisy: fetch
    // their neighbourhoods ahead (the state and phase rows above, at and below them).
    if (const int next = queue->Ahead(kGrowAhead); next >= 0) {
      for (const int j : {next - stride, next, next + stride}) {
        __builtin_prefetch(&s[j]);
        __builtin_prefetch(&v[j]);
      }
    }
    const int nb[4] = {i - 1, i + 1, i - stride, i + stride};
    uint8_t st[4];
    for (int k = 0; k < 4; ++k) st[k] = static_cast<uint8_t>(s[nb[k]]);
    if (static_cast<uint8_t>(s[i]) != kDone) {
      float psi[4];
      int from[4], count = 0;
      for (int k = 0; k < 4; ++k) {
        if (st[k] != kDone) continue;
        psi[count] = v[nb[k]];
        from[count++] = nb[k];
      }
      const float phi = v[i];
      v[i] = phi + kTwoPiF * VotedOrder(phi, psi, count, [&](int c) { return q[from[c]]; });
      s[i] = StateByte{kDone};
      ++n;
    }
    for (int k = 0; k < 4; ++k) {
      if (st[k] >= kQueued) continue;
      s[nb[k]] = StateByte{kQueued};
      queue->Push(nb[k], st[k]);
    }
  }
  return n;
}

template <typename Queue>
void SeedField(Field* f, int i, Queue* queue, uint8_t closed = kClosed) {
  const int level = f->state[i];
  f->state[i] = closed;
  queue->Push(i, level);
}

/// A guided fast path between its steps (UnwrapGuidedFast).
struct GuidedField {
  SpatialUnwrapResult result;  // phase, valid and labels allocated; labels once labelled
  Field field;                 // after the three passes
  Levels levels;
  bool labelled_first = false;   // regions too small to keep left the mask before the passes
  std::vector<int32_t> relabel;  // component -> region (LabelFieldRegions), once labelled
  int min_region_pixels = 1;
};

/// The three passes of a guided fast path with `levels` quality levels. Regions too small to
/// keep leave the mask before anything is computed from it (as in the reference path: they are
/// not neighbours in the second differences), which needs the labels first; otherwise the
/// growth finds the regions.
GuidedField PrepareGuidedField(const cv::Mat& wrapped,
                               const cv::Mat& valid,
                               const cv::Mat& quality,
                               const SpatialUnwrapOptions& options,
                               int levels);

/// The result when the growth from the best pixel reached every valid pixel: one region (or
/// none), labels = mask.
SpatialUnwrapResult OneRegionResult(GuidedField* g, long grown);

/// The seeds of the regions still to grow (padded indices, in label order): the best pixel
/// (highest quality, first in raster order on ties) of every kept component but the one grown
/// from the image's best pixel. Labels the regions first unless they are.
std::vector<int> RemainingRegionSeeds(GuidedField* g);

/// The result of a growth over several regions: ψ, the mask and the region labels.
SpatialUnwrapResult RegionsResult(GuidedField* g);

/// Flood fill, quality-guided and multilevel on the fast path. `Growth(Field*, const Levels&)`
/// holds the method's border queue: Seed(i) closes padded pixel i and queues it, Grow() grows
/// from the queued pixels and returns the pixels it unwrapped.
template <typename Growth>
SpatialUnwrapResult UnwrapGuidedFast(const cv::Mat& wrapped,
                                     const cv::Mat& valid,
                                     const cv::Mat& quality,
                                     const SpatialUnwrapOptions& options,
                                     int levels) {
  GuidedField g = PrepareGuidedField(wrapped, valid, quality, options, levels);
  Growth growth(&g.field, g.levels);
  if (!g.labelled_first) {
    long grown = 0;
    if (g.levels.best >= 0) {
      growth.Seed(g.levels.best);
      grown = 1 + growth.Grow();
    }
    if (grown == g.field.valid_pixels) return OneRegionResult(&g, grown);
  }
  // Several regions (or labelled first): the rest are seeded from their best pixels.
  for (const int i : RemainingRegionSeeds(&g)) growth.Seed(i);
  growth.Grow();
  return RegionsResult(&g);
}

/// Multilevel on the fast path (multilevel.cc; needs quality_levels <= kQueued), for tiled's
/// fallback. Inputs and options as checked by UnwrapSpatial.
SpatialUnwrapResult UnwrapMultilevelFast(const cv::Mat& wrapped,
                                         const cv::Mat& valid,
                                         const cv::Mat& quality,
                                         const SpatialUnwrapOptions& options);

// ---------------------------------------------------------------------------------------------
// Union-find with 2π offsets (reliability sorting).

/// A union-find node of the reliability merge: parent (-1 at a root) and the 2π order offset
/// from the node to its parent.
struct OffsetNode {
  int32_t parent;
  int32_t offset;
};

/// Root of node i, compressing its path; *to_root = the order offset from i to the root.
inline int FindWithOffset(OffsetNode* node, int i, int* to_root) {
  int root = i, sum = 0;
  while (node[root].parent >= 0) {
    sum += node[root].offset;
    root = node[root].parent;
  }
  int cur = i, rem = sum;
  while (cur != root) {
    OffsetNode& c = node[cur];
    const int next = c.parent;
    const int o = c.offset;
    c.parent = root;
    c.offset = rem;
    rem -= o;
    cur = next;
  }
  *to_root = sum;
  return root;
}

}  // namespace fringe::spatial_internal
