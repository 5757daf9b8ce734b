// The parts shared by the spatial unwrapping methods (common_internal.h), and the two public
// helpers SecondDifferenceReliability and DetectResidues.
#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/unwrap/spatial.h"
#include "fringe/unwrap/spatial/common_internal.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace fringe::spatial_internal {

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

void CheckUnwrap(const cv::Mat& wrapped,
                 const cv::Mat& valid,
                 const cv::Mat& quality,
                 const SpatialUnwrapOptions& options) {
  CheckInputs(wrapped, valid, quality, "UnwrapSpatial");
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "UnwrapSpatial: invalid options: " << why;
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
        phi[x] = ok ? WrapAngleFast(w[x]) : 0.0f;
      }
    }
  });
  return p;
}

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
        const float h = WrapAngleFast(c[xl] - v) - WrapAngleFast(v - c[xr]);
        const float vv = WrapAngleFast(u[x] - v) - WrapAngleFast(v - d[x]);
        const float d1 = WrapAngleFast(u[xl] - v) - WrapAngleFast(v - d[xr]);
        const float d2 = WrapAngleFast(u[xr] - v) - WrapAngleFast(v - d[xl]);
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
        const float s = WrapAngleFast(a[x + 1] - a[x]) + WrapAngleFast(b[x + 1] - a[x + 1]) +
                        WrapAngleFast(b[x] - b[x + 1]) + WrapAngleFast(a[x] - b[x]);
        const int ok = ma[x] & ma[x + 1] & mb[x] & mb[x + 1];
        const int charge = ok * static_cast<int>(std::nearbyint(s * kInvTwoPiF));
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

Prepared PrepareRegions(const cv::Mat& wrapped,
                        const cv::Mat& valid,
                        const SpatialUnwrapOptions& options,
                        SpatialUnwrapResult* result) {
  Prepared p = Prepare(wrapped, valid);
  if (options.count_residues) Residues(p, &result->residues);

  // Regions: 4-connected components; too small ones leave the mask.
  cv::Mat stats, centroids;
  const int components =
      cv::connectedComponentsWithStats(p.mask, result->labels, stats, centroids, 4, CV_32S);
  std::vector<int32_t> relabel(components, 0);
  for (int c = 1; c < components; ++c) {
    if (stats.at<int>(c, cv::CC_STAT_AREA) >= options.min_region_pixels) {
      relabel[c] = ++result->regions;
    }
  }
  if (result->regions != components - 1) {
    for (int i = 0; i < static_cast<int>(p.mask.total()); ++i) {
      int32_t& l = result->labels(i);
      l = relabel[l];
      if (l == 0) p.mask(i) = 0;
    }
  }

  result->phase = cv::Mat_<float>(wrapped.size(), kNaN);
  return p;
}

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

// ---------------------------------------------------------------------------------------------
// Fast guided paths: the field and its passes.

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
        v[x + 1] = ok ? WrapAngleFast(w[x]) : 0.0f;
        n += ok;
      }
      counts[py] = n;
    }
  });
  f->valid_pixels = 0;
  for (long n : counts) f->valid_pixels += n;
}

namespace {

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
  const float h = WrapAngleFast(c[x - 1] - v) - WrapAngleFast(v - c[x + 1]);
  const float vv = WrapAngleFast(u[x] - v) - WrapAngleFast(v - d[x]);
  const float d1 = WrapAngleFast(u[x - 1] - v) - WrapAngleFast(v - d[x + 1]);
  const float d2 = WrapAngleFast(u[x + 1] - v) - WrapAngleFast(v - d[x - 1]);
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
    const float s = WrapAngleFast(a[x + 1] - a[x]) + WrapAngleFast(b[x + 1] - a[x + 1]) +
                    WrapAngleFast(b[x] - b[x + 1]) + WrapAngleFast(a[x] - b[x]);
    const int ok = ma[x] & ma[x + 1] & mb[x] & mb[x + 1];
    n += (ok * static_cast<int>(std::nearbyint(s * kInvTwoPiF))) != 0;
  }
  return n;
}

}  // namespace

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

Levels FieldLevels(int levels, Field* f, bool per_row) {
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

// ---------------------------------------------------------------------------------------------
// Fast guided paths: the steps of UnwrapGuidedFast around the method's growth.

GuidedField PrepareGuidedField(const cv::Mat& wrapped,
                               const cv::Mat& valid,
                               const cv::Mat& quality,
                               const SpatialUnwrapOptions& options,
                               int levels) {
  GuidedField g;
  SpatialUnwrapResult& result = g.result;
  Field& f = g.field;
  FillField(wrapped, valid, &f);
  result.phase.create(f.rows, f.cols);
  result.valid.create(f.rows, f.cols);
  result.labels.create(f.rows, f.cols);
  g.min_region_pixels = options.min_region_pixels;
  g.labelled_first = options.min_region_pixels > 1;
  if (g.labelled_first) {
    if (options.count_residues) result.residues = FieldResidues(f);
    // Raw component numbers into result.labels; relabel[c] = region number of component c, 0
    // when it is too small.
    result.regions =
        LabelFieldRegions(f, g.min_region_pixels, &result.valid, &result.labels, &g.relabel);
    if (result.regions != static_cast<int>(g.relabel.size()) - 1) {
      DropUnkeptRegions(result.labels, g.relabel, &f);
    }
  }
  FieldQuality(
      quality, &f, options.count_residues && !g.labelled_first ? &result.residues : nullptr);
  g.levels = FieldLevels(levels, &f);
  return g;
}

SpatialUnwrapResult OneRegionResult(GuidedField* g, long grown) {
  SpatialUnwrapResult& result = g->result;
  const Field& f = g->field;
  const int rows = f.rows, cols = f.cols;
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
  return std::move(result);
}

std::vector<int> RemainingRegionSeeds(GuidedField* g) {
  SpatialUnwrapResult& result = g->result;
  const Field& f = g->field;
  const int rows = f.rows, cols = f.cols;
  int32_t first_component = -1;  // the component grown before labelling, if any
  if (!g->labelled_first) {
    result.regions =
        LabelFieldRegions(f, g->min_region_pixels, &result.valid, &result.labels, &g->relabel);
    const int best = g->levels.best;
    const int first = (best / f.stride - 1) * cols + best % f.stride - 1;  // image index
    first_component = result.labels(first);
  }
  const std::vector<int32_t>& relabel = g->relabel;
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
  std::vector<int> seeds;
  for (int c = 1; c < components; ++c) {
    if (c != first_component && relabel[c] > 0) seeds.push_back(best[c]);
  }
  return seeds;
}

SpatialUnwrapResult RegionsResult(GuidedField* g) {
  SpatialUnwrapResult& result = g->result;
  const Field& f = g->field;
  const std::vector<int32_t>& relabel = g->relabel;
  const int rows = f.rows, cols = f.cols;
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
  return std::move(result);
}

}  // namespace fringe::spatial_internal

namespace fringe {

using spatial_internal::CheckInputs;
using spatial_internal::Prepare;

cv::Mat_<float> SecondDifferenceReliability(const cv::Mat& wrapped, const cv::Mat& valid) {
  CheckInputs(wrapped, valid, cv::Mat(), "SecondDifferenceReliability");
  return spatial_internal::Reliability(Prepare(wrapped, valid));
}

cv::Mat_<int8_t> DetectResidues(const cv::Mat& wrapped, const cv::Mat& valid, long* count) {
  CheckInputs(wrapped, valid, cv::Mat(), "DetectResidues");
  return spatial_internal::Residues(Prepare(wrapped, valid), count);
}

}  // namespace fringe
