#include "fringe/unwrap/spatial.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/unwrap/spatial_reference.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <numbers>
#include <queue>
#include <sstream>
#include <tuple>
#include <utility>

namespace fringe {
namespace {

/// A union-find node of the reliability merge: parent (-1 at a root) and the 2π order offset
/// from the node to its parent.
struct OffsetNode {
  int32_t parent;
  int32_t offset;
};

/// Root of node i, compressing its path; *to_root = the order offset from i to the root.
int FindWithOffset(OffsetNode* node, int i, int* to_root) {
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

constexpr float kPi = std::numbers::pi_v<float>;
constexpr float kTwoPi = 2.0f * std::numbers::pi_v<float>;
constexpr float kInvTwoPi = 1.0f / kTwoPi;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kMaxReliability = 1e6f;
constexpr float kBorderPenalty = 1e4f;

inline float Wrap(float x) { return x - kTwoPi * std::nearbyint(x * kInvTwoPi); }

bool Fail(std::string* why, const std::string& message) {
  if (why != nullptr) *why = message;
  return false;
}

// The wrapped phase re-wrapped to (-π, π] and the mask of usable pixels (valid and finite).
struct Prepared {
  cv::Mat_<float> phi;     // H×W, wrapped; 0 where invalid.
  cv::Mat_<uint8_t> mask;  // H×W, 0/1.
};

void CheckInputs(const cv::Mat& wrapped,
                 const cv::Mat& valid,
                 const cv::Mat& quality,
                 const char* function) {
  FRINGE_CHECK(!wrapped.empty()) << function << ": empty wrapped phase";
  FRINGE_CHECK(wrapped.type() == CV_32FC1)
      << function << ": wrapped phase must be CV_32FC1 (got type " << wrapped.type() << ")";
  if (!valid.empty()) {
    FRINGE_CHECK(valid.type() == CV_8UC1)
        << function << ": valid mask must be CV_8UC1 (got type " << valid.type() << ")";
    FRINGE_CHECK(valid.size() == wrapped.size())
        << function << ": valid mask is " << valid.cols << "x" << valid.rows << ", wrapped phase "
        << wrapped.cols << "x" << wrapped.rows;
  }
  if (!quality.empty()) {
    FRINGE_CHECK(quality.type() == CV_32FC1)
        << function << ": quality must be CV_32FC1 (got type " << quality.type() << ")";
    FRINGE_CHECK(quality.size() == wrapped.size())
        << function << ": quality is " << quality.cols << "x" << quality.rows << ", wrapped phase "
        << wrapped.cols << "x" << wrapped.rows;
  }
}

Prepared Prepare(const cv::Mat& wrapped, const cv::Mat& valid) {
  Prepared p;
  p.phi.create(wrapped.size());
  p.mask.create(wrapped.size());
  ParallelForRows(wrapped.rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const float* w = wrapped.ptr<float>(y);
      const uint8_t* v = valid.empty() ? nullptr : valid.ptr<uint8_t>(y);
      float* phi = p.phi[y];
      uint8_t* m = p.mask[y];
      for (int x = 0; x < wrapped.cols; ++x) {
        const bool ok = std::isfinite(w[x]) && (v == nullptr || v[x] != 0);
        m[x] = ok ? 1 : 0;
        phi[x] = ok ? Wrap(w[x]) : 0.0f;
      }
    }
  });
  return p;
}

// D² = H² + V² + D₁² + D₂² of Herráez et al. per pixel; a pixel with only c < 4 of them (their
// three pixels valid) gets kBorderPenalty·(1 + 4·(their sum)/c), ranking it after every interior
// pixel as Herráez et al.'s code does (their partial sum is too noisy to compete) but still
// ordered among its kind; +inf where the pixel is invalid or has none.
cv::Mat_<float> SquaredSecondDifferences(const Prepared& p) {
  const int rows = p.phi.rows, cols = p.phi.cols;
  cv::Mat_<float> r(rows, cols);
  // Branch-free over x (each second difference weighted by its 0/1 validity) so the loop
  // vectorises; rows outside the image read a row of zeros with validity 0.
  const std::vector<float> zero_phi(cols, 0.0f);
  const std::vector<uint8_t> zero_mask(cols, 0);
  constexpr float kInf = std::numeric_limits<float>::infinity();
  ParallelForRows(rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const float* c = p.phi[y];
      const uint8_t* mc = p.mask[y];
      const float* u = y > 0 ? p.phi[y - 1] : zero_phi.data();
      const float* d = y + 1 < rows ? p.phi[y + 1] : zero_phi.data();
      const uint8_t* mu = y > 0 ? p.mask[y - 1] : zero_mask.data();
      const uint8_t* md = y + 1 < rows ? p.mask[y + 1] : zero_mask.data();
      float* out = r[y];
      auto pixel = [&](int x, int xl, int xr, float edge) {
        // xl, xr: left/right columns (clamped); edge = 0 when one of them is outside.
        const float v = c[x];
        const float h = Wrap(c[xl] - v) - Wrap(v - c[xr]);
        const float vv = Wrap(u[x] - v) - Wrap(v - d[x]);
        const float d1 = Wrap(u[xl] - v) - Wrap(v - d[xr]);
        const float d2 = Wrap(u[xr] - v) - Wrap(v - d[xl]);
        const float wh = edge * mc[xl] * mc[xr];
        const float wv = static_cast<float>(mu[x] * md[x]);
        const float w1 = edge * mu[xl] * md[xr];
        const float w2 = edge * mu[xr] * md[xl];
        const float count = wh + wv + w1 + w2;
        const float sum = wh * h * h + wv * vv * vv + w1 * d1 * d1 + w2 * d2 * d2;
        // Pixels at the border or next to the mask (fewer than 4 second differences): after
        // every interior pixel (interior D² < 4·(2π)² < 158), ranked by their partial D².
        const float partial = kBorderPenalty * (1.0f + sum * 4.0f / std::max(count, 1.0f));
        return !mc[x] || count == 0.0f ? kInf : (count > 3.5f ? sum : partial);
      };
      if (cols == 1) {
        out[0] = pixel(0, 0, 0, 0.0f);
        continue;
      }
      out[0] = pixel(0, 0, 1, 0.0f);
      for (int x = 1; x + 1 < cols; ++x) out[x] = pixel(x, x - 1, x + 1, 1.0f);
      out[cols - 1] = pixel(cols - 1, cols - 2, cols - 1, 0.0f);
    }
  });
  return r;
}

// R = 1/D (0 where D² is +inf, kMaxReliability where D = 0).
cv::Mat_<float> Reliability(const Prepared& p) {
  cv::Mat_<float> r = SquaredSecondDifferences(p);
  constexpr float kMinD2 = 1.0f / (kMaxReliability * kMaxReliability);
  ParallelForRows(r.rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      float* row = r[y];
      for (int x = 0; x < r.cols; ++x) {
        const float d2 = row[x];
        row[x] = d2 == std::numeric_limits<float>::infinity()
                     ? 0.0f
                     : (d2 > kMinD2 ? 1.0f / std::sqrt(d2) : kMaxReliability);
      }
    }
  });
  return r;
}

cv::Mat_<int8_t> Residues(const Prepared& p, long* count) {
  const int rows = p.phi.rows, cols = p.phi.cols;
  cv::Mat_<int8_t> res(rows, cols, int8_t{0});
  std::vector<long> counts(rows, 0);
  ParallelForRows(rows - 1, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const float* a = p.phi[y];
      const float* b = p.phi[y + 1];
      const uint8_t* ma = p.mask[y];
      const uint8_t* mb = p.mask[y + 1];
      int8_t* out = res[y];
      int n = 0;
      for (int x = 0; x + 1 < cols; ++x) {  // branch-free: vectorises
        const float s = Wrap(a[x + 1] - a[x]) + Wrap(b[x + 1] - a[x + 1]) + Wrap(b[x] - b[x + 1]) +
                        Wrap(a[x] - b[x]);
        const int ok = ma[x] & ma[x + 1] & mb[x] & mb[x + 1];
        const int charge = ok * static_cast<int>(std::nearbyint(s * kInvTwoPi));
        out[x] = static_cast<int8_t>(charge);
        n += charge != 0;
      }
      counts[y] = n;
    }
  });
  if (count != nullptr) {
    *count = 0;
    for (long n : counts) *count += n;
  }
  return res;
}

// Quality used for guidance: the caller's map (non-finite = worst) or the reliability.
cv::Mat_<float> GuidanceQuality(const Prepared& p, const cv::Mat& quality) {
  if (quality.empty()) return Reliability(p);
  cv::Mat_<float> q(quality.size());
  const float worst = -std::numeric_limits<float>::max();
  for (int y = 0; y < q.rows; ++y) {
    const float* in = quality.ptr<float>(y);
    float* out = q[y];
    for (int x = 0; x < q.cols; ++x) out[x] = std::isfinite(in[x]) ? in[x] : worst;
  }
  return q;
}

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
    psi[to] = phi_to + kTwoPi * std::nearbyint((psi[from] - phi_to) * kInvTwoPi);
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

// Per region (label 1..n) the pixel of highest quality (first in raster order on ties), among
// pixels not `blocked`; -1 when none. Image indices.
std::vector<int> BestPixels(const cv::Mat_<int32_t>& labels,
                            int regions,
                            const cv::Mat_<float>& quality,
                            const uint8_t* blocked) {
  std::vector<int> best(regions + 1, -1);
  std::vector<float> best_q(regions + 1, -std::numeric_limits<float>::infinity());
  const int32_t* l = labels.ptr<int32_t>(0);
  const float* q = quality.ptr<float>(0);
  for (int i = 0; i < static_cast<int>(labels.total()); ++i) {
    if (l[i] == 0 || (blocked != nullptr && blocked[i])) continue;
    if (best[l[i]] < 0 || q[i] > best_q[l[i]]) {
      best[l[i]] = i;
      best_q[l[i]] = q[i];
    }
  }
  return best;
}

void UnwrapScanline(const Prepared& p, const cv::Mat_<int32_t>& labels, int regions, Grower* g) {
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

// Path following from each region's best pixel (image indices); `Queue` orders the border.
// As in Ghiglia & Pritt's quality-guided algorithm, a pixel is unwrapped from the neighbour that
// adds it to the border; the queue decides whose neighbours are added next. (Unwrapping it
// instead when it leaves the border, from its best unwrapped neighbour, was measured to change
// nothing on the benchmark's noise cells and costs ~20 % more.)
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
template <typename Weight>
float VotedOrder(float phi, const float* psi, int count, Weight&& weight) {
  float order[4];
  bool agree = true;
  for (int c = 0; c < count; ++c) {
    order[c] = std::nearbyint((psi[c] - phi) * kInvTwoPi);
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

// Multilevel: a pixel joins the border (is queued) when a neighbour leaves it, and is unwrapped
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
      g->psi[i] = g->phi[i] + kTwoPi * VotedOrder(g->phi[i], psi, count, [&](int c) {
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

struct FifoQueue {
  std::vector<int> items;
  size_t head = 0;
  void Push(int i) { items.push_back(i); }
  bool Empty() const { return head == items.size(); }
  int Pop() { return items[head++]; }
};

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

// Level thresholds from a sample of the valid pixels' quality (sorted here, best first):
// descending, level l holds q in [t_l, t_{l-1}). The levels halve towards the worst pixels:
// level l < levels - 1 holds the quantiles [1 - 2^-l, 1 - 2^-(l+1)) of the ranking, the last
// level the worst 2^-(levels-1). Path-following errors start only next to unreliable pixels,
// so the order is resolved where they are; among the best half, any order is as good (levels
// of equal counts, the original scheme of Zhang et al., put all of the worst eighth in one
// FIFO and let its scan order cross steps and noise; docs/unwrap.md).
std::vector<float> LevelThresholds(std::vector<float>* sample, int levels) {
  std::vector<float> thresholds;
  if (sample->empty()) return thresholds;
  std::sort(sample->begin(), sample->end(), std::greater<float>());
  for (int l = 1; l < levels; ++l) {
    const double rank = 1.0 - std::ldexp(1.0, -l);
    thresholds.push_back(
        (*sample)[std::min(sample->size() - 1, static_cast<size_t>(rank * sample->size()))]);
  }
  return thresholds;
}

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
        const int t = -static_cast<int>(std::nearbyint((phi[i + 1] - phi[i]) * kInvTwoPi));
        keys.push_back(key_of(rel[i] + rel[i + 1]));
        ids.push_back(8u * i + static_cast<uint32_t>(t + 1));
      }
      if (y + 1 < rows && m[i + cols]) {
        const int t = -static_cast<int>(std::nearbyint((phi[i + cols] - phi[i]) * kInvTwoPi));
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
    out[i] = phi[i] + kTwoPi * static_cast<float>(k);
  }
}

// ---------------------------------------------------------------------------------------------
// Fast paths of the guided methods (flood fill, quality-guided, multilevel) and of reliability
// sorting. Same decisions as the reference implementations above, pixel for pixel (oracle tests
// in spatial_test.cc), with fewer and fused passes:
//  * the guided methods work on one padded grid holding φ (0 where invalid) that each pixel
//    overwrites with ψ when it is unwrapped, and one state byte (its quality level while open,
//    kClosed otherwise; multilevel also kQueued and kDone); the maps (wrap + mask; guidance
//    quality + residues; levels + seed) are three parallel passes and the output one more;
//  * their regions are labelled by the growth itself: the best valid pixel of the image is the
//    best of its own region, so it seeds that region; when the growth has reached every valid
//    pixel there is one region and no labelling pass. Otherwise the remaining regions are
//    labelled (cv::connectedComponentsWithStats) and seeded from their best pixels. Regions are
//    independent (nothing crosses the mask, the queues pop per region in the same order
//    whatever else they hold), so the result does not depend on this order;
//  * the border queue of the multilevel method is one array cut into one FIFO per level (the
//    level counts are known before the growth);
//  * reliability sorting drops the largest edge of every 2×2 loop (exact, see there; the
//    residues are counted on the same loops), builds the other edges in parallel, sorts
//    (key, edge) pairs packed in 64 bits by a parallel LSD radix sort, prefetches the
//    union-find nodes of the edges ahead and labels the regions from the union-find roots
//    (which are the 4-connected components).

constexpr uint8_t kClosed = 255;  // state byte: invalid, padding or already unwrapped.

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

// Pass 1: φ re-wrapped (0 where invalid) and the mask, padded; counts the valid pixels.
void FillField(const cv::Mat& wrapped, const cv::Mat& valid, Field* f) {
  f->rows = wrapped.rows;
  f->cols = wrapped.cols;
  f->stride = wrapped.cols + 2;
  f->value.reset(new float[f->size()]);
  f->mask.reset(new uint8_t[f->size()]);
  f->state.reset(new uint8_t[f->size()]);
  f->quality.reset(new float[f->size()]);
  std::vector<long> counts(f->rows + 2, 0);
  ParallelForRows(f->rows + 2, [&](int py0, int py1) {
    for (int py = py0; py < py1; ++py) {
      float* v = &f->value[static_cast<size_t>(py) * f->stride];
      uint8_t* m = &f->mask[static_cast<size_t>(py) * f->stride];
      const int y = py - 1;
      if (y < 0 || y >= f->rows) {
        std::fill_n(v, f->stride, 0.0f);
        std::fill_n(m, f->stride, uint8_t{0});
        continue;
      }
      const float* w = wrapped.ptr<float>(y);
      const uint8_t* in = valid.empty() ? nullptr : valid.ptr<uint8_t>(y);
      v[0] = v[f->stride - 1] = 0.0f;
      m[0] = m[f->stride - 1] = 0;
      long n = 0;
      for (int x = 0; x < f->cols; ++x) {
        const bool ok = std::isfinite(w[x]) && (in == nullptr || in[x] != 0);
        m[x + 1] = ok ? 1 : 0;
        v[x + 1] = ok ? Wrap(w[x]) : 0.0f;
        n += ok;
      }
      counts[py] = n;
    }
  });
  f->valid_pixels = 0;
  for (long n : counts) f->valid_pixels += n;
}

// D² of one interior pixel of a padded grid (c, u, d: its row and the rows above and below;
// mc, mu, md: their masks), as SquaredSecondDifferences: the padding's zero mask plays the role
// of the image border.
inline float PaddedD2(const float* c,
                      const float* u,
                      const float* d,
                      const uint8_t* mc,
                      const uint8_t* mu,
                      const uint8_t* md,
                      int x) {
  constexpr float kInf = std::numeric_limits<float>::infinity();
  const float v = c[x];
  const float h = Wrap(c[x - 1] - v) - Wrap(v - c[x + 1]);
  const float vv = Wrap(u[x] - v) - Wrap(v - d[x]);
  const float d1 = Wrap(u[x - 1] - v) - Wrap(v - d[x + 1]);
  const float d2 = Wrap(u[x + 1] - v) - Wrap(v - d[x - 1]);
  const float wh = static_cast<float>(mc[x - 1] * mc[x + 1]);
  const float wv = static_cast<float>(mu[x] * md[x]);
  const float w1 = static_cast<float>(mu[x - 1] * md[x + 1]);
  const float w2 = static_cast<float>(mu[x + 1] * md[x - 1]);
  const float count = wh + wv + w1 + w2;
  const float sum = wh * h * h + wv * vv * vv + w1 * d1 * d1 + w2 * d2 * d2;
  const float partial = kBorderPenalty * (1.0f + sum * 4.0f / std::max(count, 1.0f));
  return !mc[x] || count == 0.0f ? kInf : (count > 3.5f ? sum : partial);
}

inline float ReliabilityOfD2(float d2) {
  constexpr float kMinD2 = 1.0f / (kMaxReliability * kMaxReliability);
  return d2 == std::numeric_limits<float>::infinity()
             ? 0.0f
             : (d2 > kMinD2 ? 1.0f / std::sqrt(d2) : kMaxReliability);
}

// Residues of the loops whose top-left corner is in row y (as Residues); the padding (mask 0)
// closes the last row and column.
int RowResidues(const Field& f, int y) {
  const size_t row = static_cast<size_t>(f.Pad(y, 0));
  const float* a = &f.value[row];
  const float* b = a + f.stride;
  const uint8_t* ma = &f.mask[row];
  const uint8_t* mb = ma + f.stride;
  int n = 0;
  for (int x = 0; x < f.cols; ++x) {
    const float s = Wrap(a[x + 1] - a[x]) + Wrap(b[x + 1] - a[x + 1]) + Wrap(b[x] - b[x + 1]) +
                    Wrap(a[x] - b[x]);
    const int ok = ma[x] & ma[x + 1] & mb[x] & mb[x + 1];
    n += (ok * static_cast<int>(std::nearbyint(s * kInvTwoPi))) != 0;
  }
  return n;
}

// Pass 2: the guidance quality (the caller's, non-finite = worst, or the reliability 1/D) into
// f->quality, and the residue count when `residues` is not null.
void FieldQuality(const cv::Mat& quality, Field* f, long* residues) {
  const int rows = f->rows, cols = f->cols, stride = f->stride;
  std::vector<long> counts(rows, 0);
  const float worst = -std::numeric_limits<float>::max();
  ParallelForRows(rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const size_t row = static_cast<size_t>(f->Pad(y, 0));
      const float* c = &f->value[row];
      const uint8_t* mc = &f->mask[row];
      float* q = &f->quality[row];
      if (quality.empty()) {
        const float* u = c - stride;
        const float* d = c + stride;
        const uint8_t* mu = mc - stride;
        const uint8_t* md = mc + stride;
        for (int x = 0; x < cols; ++x) q[x] = ReliabilityOfD2(PaddedD2(c, u, d, mc, mu, md, x));
      } else {
        const float* in = quality.ptr<float>(y);
        for (int x = 0; x < cols; ++x) q[x] = std::isfinite(in[x]) ? in[x] : worst;
      }
      if (residues != nullptr) counts[y] = RowResidues(*f, y);
    }
  });
  if (residues != nullptr) {
    *residues = 0;
    for (long n : counts) *residues += n;
  }
}

long FieldResidues(const Field& f) {
  std::vector<long> counts(f.rows, 0);
  ParallelForRows(f.rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) counts[y] = RowResidues(f, y);
  });
  long total = 0;
  for (long n : counts) total += n;
  return total;
}

// Pass 3: the level of every valid pixel (as QuantiseQuality: equal-count quantiles of a
// strided sample), the state bytes, the pixels per level and the best valid pixel (highest
// quality, first in raster order on ties; padded index, -1 when none).
struct Levels {
  std::vector<long> count;  // pixels per level
  int best = -1;
  // Only when asked for (per_row): pixels per level of every row (rows × levels) and the best
  // valid pixel of every row (padded index, -1 when none).
  std::vector<int32_t> row_count;
  std::vector<int> row_best;
};

Levels FieldLevels(int levels, Field* f, bool per_row = false) {
  const int rows = f->rows, cols = f->cols;
  const long total = static_cast<long>(rows) * cols;
  const long stride = std::max(1L, total / 8192);
  std::vector<float> sample;
  sample.reserve(total / stride + 1);
  for (long i = 0; i < total; i += stride) {
    const int pi = f->Pad(static_cast<int>(i / cols), static_cast<int>(i % cols));
    if (f->mask[pi]) sample.push_back(f->quality[pi]);
  }
  const std::vector<float> thresholds = LevelThresholds(&sample, levels);
  Levels out;
  out.count.assign(levels, 0);
  if (per_row) {
    out.row_count.assign(static_cast<size_t>(rows) * levels, 0);
    out.row_best.assign(rows, -1);
  }
  float best_q = 0.0f;
  std::mutex merge;
  ParallelForRows(rows, [&](int y0, int y1) {
    // Locals: the byte stores below may alias anything, so captured references (cols, the
    // thresholds) would be reloaded on every pixel and keep the loops scalar.
    const int n = cols, nl = levels;
    const float* t = thresholds.data();
    const int nt = static_cast<int>(thresholds.size());
    std::array<long, 256> count{};  // per level
    int best = -1;
    float bq = 0.0f;
    std::vector<uint8_t> level_row(n);
    uint8_t* level = level_row.data();
    constexpr float kNone = -std::numeric_limits<float>::infinity();  // below any quality
    for (int y = y0; y < y1; ++y) {
      const size_t row = static_cast<size_t>(f->Pad(y, 0));
      const float* q = &f->quality[row];
      const uint8_t* m = &f->mask[row];
      uint8_t* s = &f->state[row];
      std::fill_n(level, n, uint8_t{0});
      for (int k = 0; k < nt; ++k) {
        const float tk = t[k];
        for (int x = 0; x < n; ++x) level[x] += q[x] < tk ? 1 : 0;
      }
      for (int x = 0; x < n; ++x) s[x] = m[x] ? level[x] : kClosed;
      // Pixels per level: one vectorised count per level (a histogram's increments of one bin
      // wait on each other); a histogram for many levels.
      std::array<int32_t, 256> rc{};
      if (nl <= 16) {
        for (int l = 0; l < nl; ++l) {
          int32_t c = 0;
          for (int x = 0; x < n; ++x) c += s[x] == l ? 1 : 0;
          rc[l] = c;
        }
      } else {
        for (int x = 0; x < n; ++x) ++rc[s[x]];
      }
      for (int l = 0; l < nl; ++l) count[l] += rc[l];
      if (per_row) std::copy_n(rc.begin(), nl, &out.row_count[static_cast<size_t>(y) * nl]);
      // Best valid pixel of the row (first on ties): its maximum (vectorised), then where.
      // (16 independent lanes: a float max reduction is otherwise kept in order, scalar.)
      float lane[16];
      std::fill_n(lane, 16, kNone);
      int x16 = 0;
      for (; x16 + 16 <= n; x16 += 16) {
        for (int j = 0; j < 16; ++j) {
          const float v = m[x16 + j] ? q[x16 + j] : kNone;
          lane[j] = lane[j] > v ? lane[j] : v;
        }
      }
      for (; x16 < n; ++x16) {
        const float v = m[x16] ? q[x16] : kNone;
        lane[0] = lane[0] > v ? lane[0] : v;
      }
      float row_max = kNone;
      for (int j = 0; j < 16; ++j) row_max = std::max(row_max, lane[j]);
      if (row_max != kNone && (per_row || best < 0 || row_max > bq)) {
        int x = 0;
        while (!(m[x] && q[x] == row_max)) ++x;
        if (per_row) out.row_best[y] = static_cast<int>(row) + x;
        if (best < 0 || row_max > bq) {
          best = static_cast<int>(row) + x;
          bq = row_max;
        }
      }
    }
    std::lock_guard<std::mutex> lock(merge);
    for (int l = 0; l < levels; ++l) out.count[l] += count[l];
    if (best >= 0 && (out.best < 0 || bq > best_q || (bq == best_q && best < out.best))) {
      out.best = best;
      best_q = bq;
    }
  });
  // Padding rows and columns: closed.
  const int stride_f = f->stride;
  std::fill_n(&f->state[0], stride_f, kClosed);
  std::fill_n(&f->state[static_cast<size_t>(rows + 1) * stride_f], stride_f, kClosed);
  for (int py = 1; py <= rows; ++py) {
    f->state[static_cast<size_t>(py) * stride_f] = kClosed;
    f->state[static_cast<size_t>(py) * stride_f + stride_f - 1] = kClosed;
  }
  return out;
}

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
      v[j] = phi + kTwoPi * std::nearbyint((from - phi) * kInvTwoPi);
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

// Multilevel (as UnwrapGuidedDeferred): a pixel is pushed (kQueued) when a neighbour is popped,
// and unwrapped when it is popped itself, by the vote of its unwrapped neighbours (VotedOrder).
constexpr uint8_t kQueued = 253, kDone = 254;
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
      v[i] = phi + kTwoPi * VotedOrder(phi, psi, count, [&](int c) { return q[from[c]]; });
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

// Labels the 4-connected components of the field's mask into `labels` (`mask_image` receives
// the unpadded 0/1 mask); relabel[c] = region number (1, 2, ...) of component c when it has at
// least `min_pixels` pixels, else 0. Returns the number of regions kept.
int LabelFieldRegions(const Field& f,
                      int min_pixels,
                      cv::Mat_<uint8_t>* mask_image,
                      cv::Mat_<int32_t>* labels,
                      std::vector<int32_t>* relabel) {
  ParallelForRows(f.rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) std::copy_n(&f.mask[f.Pad(y, 0)], f.cols, (*mask_image)[y]);
  });
  cv::Mat stats, centroids;
  const int components =
      cv::connectedComponentsWithStats(*mask_image, *labels, stats, centroids, 4, CV_32S);
  relabel->assign(components, 0);
  int regions = 0;
  for (int c = 1; c < components; ++c) {
    if (stats.at<int>(c, cv::CC_STAT_AREA) >= min_pixels) (*relabel)[c] = ++regions;
  }
  return regions;
}

// Clears the field's mask on the components LabelFieldRegions did not keep.
void DropUnkeptRegions(const cv::Mat_<int32_t>& labels,
                       const std::vector<int32_t>& relabel,
                       Field* f) {
  ParallelForRows(f->rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const int32_t* l = labels[y];
      uint8_t* m = &f->mask[f->Pad(y, 0)];
      for (int x = 0; x < f->cols; ++x) m[x] = relabel[l[x]] > 0 ? m[x] : 0;
    }
  });
}

// Flood fill, quality-guided and multilevel on the fast path.
SpatialUnwrapResult UnwrapGuidedFast(const cv::Mat& wrapped,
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
  // Labels the 4-connected components of the mask into result.labels (raw component numbers);
  // relabel[c] = region number of component c, 0 when it is too small.
  std::vector<int32_t> relabel;
  auto label = [&]() {
    result.regions =
        LabelFieldRegions(f, options.min_region_pixels, &result.valid, &result.labels, &relabel);
  };
  // Regions too small to keep leave the mask before anything is computed from it (as in the
  // reference path: they are not neighbours in the second differences), which needs the labels
  // first; otherwise the growth finds the regions.
  const bool labelled_first = options.min_region_pixels > 1;
  if (labelled_first) {
    if (options.count_residues) result.residues = FieldResidues(f);
    label();
    if (result.regions != static_cast<int>(relabel.size()) - 1) {
      DropUnkeptRegions(result.labels, relabel, &f);
    }
  }
  FieldQuality(quality, &f, options.count_residues && !labelled_first ? &result.residues : nullptr);
  const int levels =
      options.method == SpatialMethod::kMultilevelQualityGuided ? options.quality_levels : 1;
  const Levels lv = FieldLevels(levels, &f);

  std::unique_ptr<LevelQueue> fifo;
  std::unique_ptr<FieldHeapQueue> heap;
  if (options.method == SpatialMethod::kQualityGuided) {
    heap.reset(new FieldHeapQueue{f.quality.get(), {}});
  } else {
    fifo.reset(new LevelQueue(lv.count));
  }
  const bool deferred = options.method == SpatialMethod::kMultilevelQualityGuided;
  auto seed = [&](int i) {
    if (heap) {
      SeedField(&f, i, heap.get());
    } else {
      SeedField(&f, i, fifo.get(), deferred ? kDone : kClosed);
    }
  };
  auto grow = [&]() {
    if (deferred) return GrowFieldDeferred(&f, fifo.get());
    return heap ? GrowField(&f, heap.get()) : GrowField(&f, fifo.get());
  };

  int32_t first_component = -1;  // the component grown before labelling, if any
  if (!labelled_first) {
    long grown = 0;
    if (lv.best >= 0) {
      seed(lv.best);
      grown = 1 + grow();
    }
    if (grown == f.valid_pixels) {
      // One region (or none): labels = mask.
      result.regions = grown > 0 ? 1 : 0;
      ParallelForRows(rows, [&](int y0, int y1) {
        for (int y = y0; y < y1; ++y) {
          const size_t row = static_cast<size_t>(f.Pad(y, 0));
          const float* v = &f.value[row];
          const uint8_t* m = &f.mask[row];
          float* out = result.phase[y];
          uint8_t* ok = result.valid[y];
          int32_t* l = result.labels[y];
          for (int x = 0; x < cols; ++x) {
            out[x] = m[x] ? v[x] : kNaN;
            ok[x] = m[x];
            l[x] = m[x];
          }
        }
      });
      return result;
    }
    // Several regions: label them; the rest are seeded from their best pixels below.
    label();
    const int first = (lv.best / f.stride - 1) * cols + lv.best % f.stride - 1;  // image index
    first_component = result.labels(first);
  }
  const int components = static_cast<int>(relabel.size());
  std::vector<int> best(components, -1);
  std::vector<float> best_q(components, 0.0f);
  for (int y = 0; y < rows; ++y) {
    const int32_t* l = result.labels[y];
    const int row = f.Pad(y, 0);
    const float* q = &f.quality[row];
    for (int x = 0; x < cols; ++x) {
      const int32_t c = l[x];
      if (c == 0) continue;
      if (best[c] < 0 || q[x] > best_q[c]) {
        best[c] = row + x;
        best_q[c] = q[x];
      }
    }
  }
  for (int c = 1; c < components; ++c) {
    if (c != first_component && relabel[c] > 0) seed(best[c]);
  }
  grow();
  ParallelForRows(rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const float* v = &f.value[f.Pad(y, 0)];
      float* out = result.phase[y];
      uint8_t* ok = result.valid[y];
      int32_t* l = result.labels[y];
      for (int x = 0; x < cols; ++x) {
        l[x] = relabel[l[x]];
        ok[x] = l[x] > 0 ? 1 : 0;
        out[x] = ok[x] ? v[x] : kNaN;
      }
    }
  });
  return result;
}

// ---------------------------------------------------------------------------------------------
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
          static_cast<int>(std::nearbyint((va[x] - vb[x]) * kInvTwoPi))};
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

SpatialUnwrapResult UnwrapTiledFast(const cv::Mat& wrapped,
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
  if (!consistent) {
    SpatialUnwrapOptions multilevel = options;
    multilevel.method = SpatialMethod::kMultilevelQualityGuided;
    return UnwrapGuidedFast(wrapped, valid, quality, multilevel);
  }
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
        const float shift = kTwoPi * static_cast<float>(order[p]);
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
          out[x] = order[p] != 0 ? v[x] + kTwoPi * static_cast<float>(order[p]) : v[x];
          ok[x] = 1;
          l[x] = region[p];
        }
      }
    }
  });
  return result;
}

// Herráez et al. 2002 on the fast path: the same edge order (increasing D²_i + D²_j, ties in
// raster order), the same union-find decisions.
SpatialUnwrapResult UnwrapReliabilityFast(const cv::Mat& wrapped,
                                          const cv::Mat& valid,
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
    const int t = -static_cast<int>(std::nearbyint((phi[j] - phi[i]) * kInvTwoPi));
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
          const float sum =
              Wrap(a[1] - a[0]) + Wrap(b[1] - a[1]) + Wrap(b[0] - b[1]) + Wrap(a[0] - b[0]);
          charges += static_cast<int>(std::nearbyint(sum * kInvTwoPi)) != 0;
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
        out[x] = phi[i] + kTwoPi * static_cast<float>(k);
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

void UnwrapGoldstein(const Prepared& p,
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
      (*psi)(i) = phi + kTwoPi * std::nearbyint(((*psi)(i)-phi) * kInvTwoPi);
    }
  }
}

// Ghiglia & Romero 1994: weighted least squares by PCG, DCT Poisson preconditioner.
void UnwrapLeastSquares(const Prepared& p,
                        const cv::Mat& quality,
                        const SpatialUnwrapOptions& options,
                        cv::Mat_<float>* psi,
                        SpatialUnwrapResult* result) {
  const int rows = p.phi.rows, cols = p.phi.cols;
  // cv::dct handles even sizes only: pad with zero-weight pixels.
  const int pr = rows + (rows & 1), pc = cols + (cols & 1);
  cv::Mat_<float> w(pr, pc, 0.0f);
  if (quality.empty()) {
    for (int y = 0; y < rows; ++y)
      for (int x = 0; x < cols; ++x) w(y, x) = p.mask(y, x) ? 1.0f : 0.0f;
  } else {
    // Normalised by the 99th percentile of the valid pixels' quality, clamped to [0, 1].
    std::vector<float> q;
    for (int y = 0; y < rows; ++y)
      for (int x = 0; x < cols; ++x)
        if (p.mask(y, x) && std::isfinite(quality.at<float>(y, x)))
          q.push_back(quality.at<float>(y, x));
    float scale = 1.0f;
    if (!q.empty()) {
      auto it = q.begin() + static_cast<long>(0.99 * (q.size() - 1));
      std::nth_element(q.begin(), it, q.end());
      scale = *it > 0.0f ? 1.0f / *it : 1.0f;
    }
    for (int y = 0; y < rows; ++y) {
      for (int x = 0; x < cols; ++x) {
        const float v = quality.at<float>(y, x);
        w(y, x) = p.mask(y, x) && std::isfinite(v) ? std::clamp(v * scale, 0.0f, 1.0f) : 0.0f;
      }
    }
  }
  // Edge weights (min of the squared pixel weights) and wrapped gradients.
  cv::Mat_<float> wx(pr, pc, 0.0f), wy(pr, pc, 0.0f), gx(pr, pc, 0.0f), gy(pr, pc, 0.0f);
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      if (x + 1 < cols) {
        wx(y, x) = std::min(w(y, x) * w(y, x), w(y, x + 1) * w(y, x + 1));
        gx(y, x) = Wrap(p.phi(y, x + 1) - p.phi(y, x));
      }
      if (y + 1 < rows) {
        wy(y, x) = std::min(w(y, x) * w(y, x), w(y + 1, x) * w(y + 1, x));
        gy(y, x) = Wrap(p.phi(y + 1, x) - p.phi(y, x));
      }
    }
  }
  // A(v) = -div(w ∇v) (positive semi-definite); b = -div(w g).
  auto apply = [&](const cv::Mat_<float>& v, cv::Mat_<float>* out) {
    ParallelForRows(pr, [&](int y0, int y1) {
      for (int y = y0; y < y1; ++y) {
        for (int x = 0; x < pc; ++x) {
          const float c = v(y, x);
          float s = 0.0f;
          if (x + 1 < pc) s += wx(y, x) * (v(y, x + 1) - c);
          if (x > 0) s -= wx(y, x - 1) * (c - v(y, x - 1));
          if (y + 1 < pr) s += wy(y, x) * (v(y + 1, x) - c);
          if (y > 0) s -= wy(y - 1, x) * (c - v(y - 1, x));
          (*out)(y, x) = -s;
        }
      }
    });
  };
  cv::Mat_<float> b(pr, pc);
  for (int y = 0; y < pr; ++y) {
    for (int x = 0; x < pc; ++x) {
      float s = wx(y, x) * gx(y, x) + wy(y, x) * gy(y, x);
      if (x > 0) s -= wx(y, x - 1) * gx(y, x - 1);
      if (y > 0) s -= wy(y - 1, x) * gy(y - 1, x);
      b(y, x) = -s;
    }
  }
  // Preconditioner: the unweighted Neumann Laplacian, diagonal in the DCT-II basis with
  // eigenvalues 4 - 2cos(πi/H) - 2cos(πj/W).
  cv::Mat_<float> inv_eigen(pr, pc);
  for (int i = 0; i < pr; ++i) {
    for (int j = 0; j < pc; ++j) {
      const double e = 4.0 - 2.0 * std::cos(std::numbers::pi * i / pr) -
                       2.0 * std::cos(std::numbers::pi * j / pc);
      inv_eigen(i, j) = (i == 0 && j == 0) ? 0.0f : static_cast<float>(1.0 / e);
    }
  }
  cv::Mat_<float> spectrum;
  auto precondition = [&](const cv::Mat_<float>& r, cv::Mat_<float>* z) {
    cv::dct(r, spectrum);
    cv::multiply(spectrum, inv_eigen, spectrum);
    cv::dct(spectrum, *z, cv::DCT_INVERSE);
  };
  cv::Mat_<float> x(pr, pc, 0.0f), r = b.clone(), z(pr, pc), d(pr, pc), ad(pr, pc);
  const double r0 = cv::norm(r);
  result->iterations = 0;
  result->relative_residual = 0.0;
  if (r0 > 0.0) {
    double rho_prev = 0.0;
    for (int k = 0; k < options.max_iterations; ++k) {
      precondition(r, &z);
      const double rho = r.dot(z);
      if (k == 0) {
        z.copyTo(d);
      } else {
        cv::scaleAdd(d, rho / rho_prev, z, d);  // d = z + β d
      }
      rho_prev = rho;
      apply(d, &ad);
      const double dad = d.dot(ad);
      if (!(dad > 0.0)) break;
      const double alpha = rho / dad;
      cv::scaleAdd(d, alpha, x, x);
      cv::scaleAdd(ad, -alpha, r, r);
      result->iterations = k + 1;
      result->relative_residual = cv::norm(r) / r0;
      if (result->relative_residual <= options.tolerance) break;
    }
  }
  // Congruence: the order nearest the smooth least-squares solution.
  for (int y = 0; y < rows; ++y) {
    for (int xx = 0; xx < cols; ++xx) {
      if (!p.mask(y, xx)) continue;
      const float phi = p.phi(y, xx);
      (*psi)(y, xx) = phi + kTwoPi * std::nearbyint((x(y, xx) - phi) * kInvTwoPi);
    }
  }
}

}  // namespace

const char* ToString(SpatialMethod method) {
  switch (method) {
    case SpatialMethod::kScanline:
      return "scanline";
    case SpatialMethod::kFloodFill:
      return "flood";
    case SpatialMethod::kQualityGuided:
      return "quality";
    case SpatialMethod::kMultilevelQualityGuided:
      return "multilevel";
    case SpatialMethod::kReliabilitySorting:
      return "reliability";
    case SpatialMethod::kGoldstein:
      return "goldstein";
    case SpatialMethod::kWeightedLeastSquares:
      return "wls";
    case SpatialMethod::kTiledMultilevel:
      return "tiled";
  }
  return "unknown";
}

std::vector<SpatialMethod> AllSpatialMethods() {
  return {SpatialMethod::kScanline,
          SpatialMethod::kFloodFill,
          SpatialMethod::kQualityGuided,
          SpatialMethod::kMultilevelQualityGuided,
          SpatialMethod::kReliabilitySorting,
          SpatialMethod::kGoldstein,
          SpatialMethod::kWeightedLeastSquares,
          SpatialMethod::kTiledMultilevel};
}

SpatialMethod ParseSpatialMethod(const std::string& name) {
  std::ostringstream names;
  for (SpatialMethod m : AllSpatialMethods()) {
    if (name == ToString(m)) return m;
    names << (names.tellp() > 0 ? ", " : "") << ToString(m);
  }
  FRINGE_THROW(InvalidArgumentError) << "unknown spatial unwrapping method \"" << name
                                     << "\" (expected one of " << names.str() << ")";
}

bool SpatialUnwrapOptions::IsValid(std::string* why) const {
  std::ostringstream s;
  if (quality_levels < 1 || quality_levels > 256) {
    s << "quality_levels = " << quality_levels << ", expected 1 <= quality_levels <= 256";
  } else if (method == SpatialMethod::kTiledMultilevel && quality_levels > kQueued) {
    s << "quality_levels = " << quality_levels << ", expected <= " << int{kQueued} << " for tiled";
  } else if (band_rows < 1) {
    s << "band_rows = " << band_rows << ", expected >= 1";
  } else if (min_region_pixels < 1) {
    s << "min_region_pixels = " << min_region_pixels << ", expected >= 1";
  } else if (residue_filter_size < 1 || residue_filter_size % 2 == 0) {
    s << "residue_filter_size = " << residue_filter_size << ", expected an odd value >= 1";
  } else if (max_box_size < 3 || max_box_size % 2 == 0) {
    s << "max_box_size = " << max_box_size << ", expected an odd value >= 3";
  } else if (max_iterations < 1) {
    s << "max_iterations = " << max_iterations << ", expected >= 1";
  } else if (!(tolerance > 0.0 && tolerance < 1.0)) {
    s << "tolerance = " << tolerance << ", expected 0 < tolerance < 1";
  } else {
    bool known = false;
    for (SpatialMethod m : AllSpatialMethods()) known = known || m == method;
    if (known) return true;
    s << "method = " << static_cast<int>(method) << " is not a SpatialMethod";
  }
  return Fail(why, s.str());
}

SpatialUnwrapResult UnwrapSpatial(const cv::Mat& wrapped,
                                  const cv::Mat& valid,
                                  const cv::Mat& quality,
                                  const SpatialUnwrapOptions& options) {
  CheckInputs(wrapped, valid, quality, "UnwrapSpatial");
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "UnwrapSpatial: invalid options: " << why;
  switch (options.method) {
    case SpatialMethod::kReliabilitySorting:
      return UnwrapReliabilityFast(wrapped, valid, options);
    case SpatialMethod::kFloodFill:
    case SpatialMethod::kQualityGuided:
      return UnwrapGuidedFast(wrapped, valid, quality, options);
    case SpatialMethod::kMultilevelQualityGuided:
      // States 253..255 of the state byte are taken; more levels take the reference path.
      if (options.quality_levels <= kQueued) {
        return UnwrapGuidedFast(wrapped, valid, quality, options);
      }
      break;
    case SpatialMethod::kTiledMultilevel:
      return UnwrapTiledFast(wrapped, valid, quality, options);
    default:
      break;
  }
  return internal::UnwrapSpatialReference(wrapped, valid, quality, options);
}

namespace internal {

SpatialUnwrapResult UnwrapSpatialReference(const cv::Mat& wrapped,
                                           const cv::Mat& valid,
                                           const cv::Mat& quality,
                                           const SpatialUnwrapOptions& options) {
  CheckInputs(wrapped, valid, quality, "UnwrapSpatial");
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "UnwrapSpatial: invalid options: " << why;
  // Tiled multilevel has one implementation (tested against multilevel, spatial_test.cc).
  if (options.method == SpatialMethod::kTiledMultilevel) {
    return UnwrapTiledFast(wrapped, valid, quality, options);
  }
  SpatialUnwrapResult result;
  Prepared p = Prepare(wrapped, valid);
  if (options.count_residues) Residues(p, &result.residues);

  // Regions: 4-connected components; too small ones leave the mask.
  cv::Mat stats, centroids;
  const int components =
      cv::connectedComponentsWithStats(p.mask, result.labels, stats, centroids, 4, CV_32S);
  std::vector<int32_t> relabel(components, 0);
  for (int c = 1; c < components; ++c) {
    if (stats.at<int>(c, cv::CC_STAT_AREA) >= options.min_region_pixels) {
      relabel[c] = ++result.regions;
    }
  }
  if (result.regions != components - 1) {
    for (int i = 0; i < static_cast<int>(p.mask.total()); ++i) {
      int32_t& l = result.labels(i);
      l = relabel[l];
      if (l == 0) p.mask(i) = 0;
    }
  }

  result.phase = cv::Mat_<float>(wrapped.size(), kNaN);
  switch (options.method) {
    case SpatialMethod::kScanline: {
      Grower g(p, nullptr);
      UnwrapScanline(p, result.labels, result.regions, &g);
      g.CopyOut(&result.phase);
      break;
    }
    case SpatialMethod::kFloodFill: {
      Grower g(p, nullptr);
      FifoQueue queue;
      queue.items.reserve(p.mask.total());
      const cv::Mat_<float> q = GuidanceQuality(p, quality);
      UnwrapGuided(BestPixels(result.labels, result.regions, q, nullptr), &queue, &g);
      g.CopyOut(&result.phase);
      break;
    }
    case SpatialMethod::kQualityGuided: {
      Grower g(p, nullptr);
      const cv::Mat_<float> q = GuidanceQuality(p, quality);
      const std::vector<float> padded = g.Padded(q, 0.0f);
      HeapQueue queue{padded.data(), {}};
      UnwrapGuided(BestPixels(result.labels, result.regions, q, nullptr), &queue, &g);
      g.CopyOut(&result.phase);
      break;
    }
    case SpatialMethod::kMultilevelQualityGuided: {
      Grower g(p, nullptr);
      const cv::Mat_<float> q = GuidanceQuality(p, quality);
      const std::vector<uint8_t> levels =
          g.Padded(QuantiseQuality(q, p.mask, options.quality_levels), uint8_t{0});
      const std::vector<float> padded_q = g.Padded(q, 0.0f);
      BucketQueue queue(levels.data(), options.quality_levels, p.mask.total());
      UnwrapGuidedDeferred(
          BestPixels(result.labels, result.regions, q, nullptr), padded_q.data(), &queue, &g);
      g.CopyOut(&result.phase);
      break;
    }
    case SpatialMethod::kReliabilitySorting:
      UnwrapReliability(p, &result.phase);
      break;
    case SpatialMethod::kGoldstein:
      UnwrapGoldstein(p,
                      result.labels,
                      result.regions,
                      GuidanceQuality(p, quality),
                      options,
                      &result.phase,
                      &result);
      break;
    case SpatialMethod::kWeightedLeastSquares:
      UnwrapLeastSquares(p, quality, options, &result.phase, &result);
      break;
    case SpatialMethod::kTiledMultilevel:
      break;  // returned above
  }
  result.valid = p.mask;
  return result;
}

}  // namespace internal

cv::Mat_<float> SecondDifferenceReliability(const cv::Mat& wrapped, const cv::Mat& valid) {
  CheckInputs(wrapped, valid, cv::Mat(), "SecondDifferenceReliability");
  return Reliability(Prepare(wrapped, valid));
}

cv::Mat_<int8_t> DetectResidues(const cv::Mat& wrapped, const cv::Mat& valid, long* count) {
  CheckInputs(wrapped, valid, cv::Mat(), "DetectResidues");
  return Residues(Prepare(wrapped, valid), count);
}

}  // namespace fringe
