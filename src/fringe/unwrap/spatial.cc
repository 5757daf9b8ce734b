#include "fringe/unwrap/spatial.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <numbers>
#include <queue>
#include <sstream>
#include <utility>

namespace fringe {
namespace {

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

// Quality levels 0 (best) .. levels-1 from equal-count quantiles of the valid pixels' quality.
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
  std::vector<float> thresholds;  // descending: level l holds q in [t_l, t_{l-1}).
  if (!sample.empty()) {
    std::sort(sample.begin(), sample.end(), std::greater<float>());
    for (int l = 1; l < levels; ++l) {
      thresholds.push_back(sample[std::min(sample.size() - 1, sample.size() * l / levels)]);
    }
  }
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
  struct Node {
    int32_t parent;
    int32_t offset;
  };
  std::vector<Node> node(n, Node{-1, 0});
  auto find = [&](int i, int* to_root) {
    int root = i, sum = 0;
    while (node[root].parent >= 0) {
      sum += node[root].offset;
      root = node[root].parent;
    }
    int cur = i, rem = sum;
    while (cur != root) {
      Node& c = node[cur];
      const int next = c.parent;
      const int o = c.offset;
      c.parent = root;
      c.offset = rem;
      rem -= o;
      cur = next;
    }
    *to_root = sum;
    return root;
  };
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
          SpatialMethod::kWeightedLeastSquares};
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
      BucketQueue queue(levels.data(), options.quality_levels, p.mask.total());
      UnwrapGuided(BestPixels(result.labels, result.regions, q, nullptr), &queue, &g);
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
  }
  result.valid = p.mask;
  return result;
}

cv::Mat_<float> SecondDifferenceReliability(const cv::Mat& wrapped, const cv::Mat& valid) {
  CheckInputs(wrapped, valid, cv::Mat(), "SecondDifferenceReliability");
  return Reliability(Prepare(wrapped, valid));
}

cv::Mat_<int8_t> DetectResidues(const cv::Mat& wrapped, const cv::Mat& valid, long* count) {
  CheckInputs(wrapped, valid, cv::Mat(), "DetectResidues");
  return Residues(Prepare(wrapped, valid), count);
}

}  // namespace fringe
