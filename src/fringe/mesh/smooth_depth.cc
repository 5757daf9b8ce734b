// The depth filters of smooth.h on the organized XYZ map. The filters work on the depth map z
// (double-buffered across iterations); the points move along their rays once at the end,
// p' = p · z'/z, which is the same as moving them every iteration since the ray is fixed.
#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/mesh/smooth.h"

#include <opencv2/core.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace fringe {
namespace {

constexpr float kNoDepth = std::numeric_limits<float>::quiet_NaN();

// Median of values[0, count) (mean of the two middle ones for an even count); reorders them.
float MedianOf(float* values, int count) {
  const int half = count / 2;
  std::nth_element(values, values + half, values + count);
  const float upper = values[half];
  if (count % 2 == 1) return upper;
  const float lower = *std::max_element(values, values + half);
  return 0.5f * (lower + upper);
}

// σ̂ of the depth noise: 1.4826 · median |z_c − (z_{c−1} + z_{c+1}) / 2| / √1.5 over the row
// triples of usable pixels (the second difference cancels planes and is robust to steps);
// 0 when there is no such triple.
double EstimateDepthNoise(const cv::Mat& z) {
  std::vector<float> residuals;
  residuals.reserve(static_cast<std::size_t>(z.total()));
  for (int r = 0; r < z.rows; ++r) {
    const float* row = z.ptr<float>(r);
    for (int c = 1; c + 1 < z.cols; ++c) {
      const float e = row[c] - 0.5f * (row[c - 1] + row[c + 1]);
      if (std::isfinite(e)) residuals.push_back(std::abs(e));
    }
  }
  if (residuals.empty()) return 0.0;
  const double median = MedianOf(residuals.data(), static_cast<int>(residuals.size()));
  return 1.4826 * median / std::sqrt(1.5);
}

}  // namespace

SmoothSummary SmoothDepthMap(cv::Mat* xyz,
                             const cv::Mat& valid,
                             const SmoothOptions& options,
                             const ProgressCallback& progress_callback) {
  const auto start = std::chrono::steady_clock::now();
  FRINGE_CHECK(xyz != nullptr) << "SmoothDepthMap: xyz";
  std::string why;
  if (!options.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "smoothing options: " << why;
  const std::string_view name = SmoothMethodName(options.method);
  if (!IsDepthMapMethod(options.method)) {
    FRINGE_THROW(InvalidArgumentError) << name << " is a mesh method; use SmoothMesh";
  }
  if (xyz->empty()) FRINGE_THROW(InvalidArgumentError) << "xyz: empty map";
  if (xyz->type() != CV_32FC3) {
    FRINGE_THROW(InvalidArgumentError)
        << "xyz: expected CV_32FC3, got " << cv::typeToString(xyz->type());
  }
  if (valid.type() != CV_8UC1) {
    FRINGE_THROW(InvalidArgumentError)
        << "valid: expected CV_8UC1, got " << cv::typeToString(valid.type());
  }
  if (valid.size() != xyz->size()) {
    FRINGE_THROW(InvalidArgumentError) << "valid: " << valid.cols << "x" << valid.rows << " for a "
                                       << xyz->cols << "x" << xyz->rows << " map";
  }

  const int rows = xyz->rows;
  const int cols = xyz->cols;
  // Depth of the usable pixels (valid, finite, z > 0); NaN elsewhere, so no filter reads them.
  cv::Mat z0(rows, cols, CV_32F);
  ParallelForRows(rows, [&](int r0, int r1) {
    for (int r = r0; r < r1; ++r) {
      const cv::Vec3f* p = xyz->ptr<cv::Vec3f>(r);
      const std::uint8_t* ok = valid.ptr<std::uint8_t>(r);
      float* out = z0.ptr<float>(r);
      for (int c = 0; c < cols; ++c) {
        const bool usable = ok[c] != 0 && std::isfinite(p[c][0]) && std::isfinite(p[c][1]) &&
                            std::isfinite(p[c][2]) && p[c][2] > 0.0f;
        out[c] = usable ? p[c][2] : kNoDepth;
      }
    }
  });

  const int radius = options.radius_px;
  const int side = 2 * radius + 1;
  double susan_t = options.susan_t_mm;
  if (options.method == SmoothMethod::kSusan && susan_t <= 0.0) {
    susan_t = std::max(3.0 * EstimateDepthNoise(z0), 1e-6);
  }
  const float inv_t2 = static_cast<float>(1.0 / (susan_t * susan_t));
  std::vector<float> spatial(static_cast<std::size_t>(side * side));
  for (int dy = -radius; dy <= radius; ++dy) {
    for (int dx = -radius; dx <= radius; ++dx) {
      spatial[(dy + radius) * side + dx + radius] = static_cast<float>(
          std::exp(-(dx * dx + dy * dy) / (2.0 * options.susan_sigma_px * options.susan_sigma_px)));
    }
  }

  cv::Mat z = z0.clone();
  cv::Mat next(rows, cols, CV_32F);
  Progress progress(progress_callback, "smoothing (" + std::string(name) + ")", options.iterations);
  for (int it = 0; it < options.iterations; ++it) {
    ParallelForRows(rows, [&](int r0, int r1) {
      std::vector<float> window(static_cast<std::size_t>(side * side));  // per row block
      for (int r = r0; r < r1; ++r) {
        const float* centre_row = z.ptr<float>(r);
        float* out = next.ptr<float>(r);
        for (int c = 0; c < cols; ++c) {
          const float zc = centre_row[c];
          out[c] = zc;
          if (!std::isfinite(zc)) continue;
          const int y0 = std::max(r - radius, 0), y1 = std::min(r + radius, rows - 1);
          const int x0 = std::max(c - radius, 0), x1 = std::min(c + radius, cols - 1);
          if (options.method == SmoothMethod::kDepthMean) {
            double sum = 0.0;
            int count = 0;
            for (int y = y0; y <= y1; ++y) {
              const float* row = z.ptr<float>(y);
              for (int x = x0; x <= x1; ++x) {
                if (std::isfinite(row[x])) {
                  sum += row[x];
                  ++count;
                }
              }
            }
            out[c] = static_cast<float>(sum / count);
          } else if (options.method == SmoothMethod::kDepthMedian) {
            int count = 0;
            for (int y = y0; y <= y1; ++y) {
              const float* row = z.ptr<float>(y);
              for (int x = x0; x <= x1; ++x) {
                if (std::isfinite(row[x])) window[count++] = row[x];
              }
            }
            out[c] = MedianOf(window.data(), count);
          } else {  // SUSAN: centre excluded; an isolated pixel takes its neighbours' median
            // The depth similarity is measured against the local slope, not against zc alone:
            // on a tilted surface the neighbours differ by the slope times their offset, which
            // would otherwise dwarf t and leave only the neighbour nearest in depth (an
            // offset of up to a slope step). The slope is the minmod of the one-sided
            // differences, so it stays flat at a step and the step stays sharp.
            const auto minmod = [&](float below, float above) {
              const float a = above - zc, b = zc - below;
              if (!std::isfinite(a) || !std::isfinite(b) || a * b <= 0.0f) return 0.0f;
              return std::abs(a) < std::abs(b) ? a : b;
            };
            const float gx =
                c > 0 && c + 1 < cols ? minmod(centre_row[c - 1], centre_row[c + 1]) : 0.0f;
            const float gy = r > 0 && r + 1 < rows
                                 ? minmod(z.ptr<float>(r - 1)[c], z.ptr<float>(r + 1)[c])
                                 : 0.0f;
            double sum = 0.0, weights = 0.0;
            int count = 0;
            for (int y = y0; y <= y1; ++y) {
              const float* row = z.ptr<float>(y);
              const float* w_row = spatial.data() + (y - r + radius) * side + radius;
              for (int x = x0; x <= x1; ++x) {
                if (!std::isfinite(row[x]) || (y == r && x == c)) continue;
                const float level = row[x] - gx * static_cast<float>(x - c) -
                                    gy * static_cast<float>(y - r);  // on the centre's plane
                const double dz = level - zc;
                const double w = w_row[x - c] * std::exp(-dz * dz * inv_t2);
                sum += w * level;
                weights += w;
                window[count++] = level;
              }
            }
            if (weights > 0.0) {
              out[c] = static_cast<float>(sum / weights);
            } else if (count > 0) {
              out[c] = MedianOf(window.data(), count);
            }
          }
        }
      }
    });
    cv::swap(z, next);
    progress.Advance();
  }

  // Move the points along their rays and sum the displacements.
  std::vector<double> row_sum(static_cast<std::size_t>(rows), 0.0);
  std::vector<double> row_max(static_cast<std::size_t>(rows), 0.0);
  std::vector<long> row_count(static_cast<std::size_t>(rows), 0);
  ParallelForRows(rows, [&](int r0, int r1) {
    for (int r = r0; r < r1; ++r) {
      cv::Vec3f* p = xyz->ptr<cv::Vec3f>(r);
      const float* before = z0.ptr<float>(r);
      const float* after = z.ptr<float>(r);
      for (int c = 0; c < cols; ++c) {
        if (!std::isfinite(before[c])) continue;
        const cv::Vec3f moved = p[c] * (after[c] / before[c]);
        const double d = cv::norm(moved - p[c]);
        p[c] = moved;
        row_sum[r] += d;
        row_max[r] = std::max(row_max[r], d);
        ++row_count[r];
      }
    }
  });
  SmoothSummary summary;
  summary.iterations = options.iterations;
  double sum = 0.0;
  long count = 0;
  for (int r = 0; r < rows; ++r) {
    sum += row_sum[r];
    count += row_count[r];
    summary.max_displacement_mm = std::max(summary.max_displacement_mm, row_max[r]);
  }
  summary.mean_displacement_mm = count > 0 ? sum / static_cast<double>(count) : 0.0;
  summary.time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace fringe
