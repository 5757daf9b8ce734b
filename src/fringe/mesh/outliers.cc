#include "fringe/mesh/outliers.h"

#include "fringe/core/error.h"
#include "fringe/core/names.h"
#include "fringe/core/timing.h"
#include "fringe/mesh/open3d_internal.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>

namespace fringe {
namespace {

constexpr NamedValue<OutlierMethod> kOutlierMethodNames[] = {
    {OutlierMethod::kRange, "range"},
    {OutlierMethod::kStatistical, "statistical"},
    {OutlierMethod::kRadius, "radius"},
};

constexpr int kMaxWindowPx = 8;

bool InRange(const Eigen::Vector3f& p, const OutlierOptions& options) {
  if (!options.box.isEmpty() && !options.box.contains(p)) return false;
  return p.z() >= options.min_depth_mm && p.z() <= options.max_depth_mm;
}

// Median spacing between horizontally adjacent usable pixels, sampled every 4th row.
double MedianPixelSpacing(const cv::Mat& xyz, const cv::Mat& usable) {
  std::vector<float> spacing;
  for (int r = 0; r < xyz.rows; r += 4) {
    const auto* p = xyz.ptr<cv::Vec3f>(r);
    const auto* u = usable.ptr<std::uint8_t>(r);
    for (int c = 0; c + 1 < xyz.cols; c += 2) {
      if (u[c] != 0 && u[c + 1] != 0)
        spacing.push_back(static_cast<float>(cv::norm(p[c + 1] - p[c])));
    }
  }
  if (spacing.empty()) return 0.0;
  auto mid = spacing.begin() + static_cast<std::ptrdiff_t>(spacing.size() / 2);
  std::nth_element(spacing.begin(), mid, spacing.end());
  return *mid;
}

int WindowFor(const OutlierOptions& options, const cv::Mat& xyz, const cv::Mat& usable) {
  if (options.window_px > 0) return options.window_px;
  if (options.method == OutlierMethod::kStatistical) {
    int w = 1;
    while ((2 * w + 1) * (2 * w + 1) < 2 * options.k && w < kMaxWindowPx) ++w;
    return w;
  }
  const double spacing = MedianPixelSpacing(xyz, usable);
  if (!(spacing > 0.0)) return 1;
  return std::clamp(static_cast<int>(std::ceil(options.radius_mm / spacing)), 1, kMaxWindowPx);
}

// The smallest angle between the camera rays (from the origin) of horizontally or
// vertically adjacent usable pixels: the 0.1 % quantile of a sample, times 0.9; 0 when the
// map gives none (then the ring search looks at every ring).
double SmallestRayAngle(const cv::Mat& xyz, const cv::Mat& usable) {
  std::vector<double> angles;
  for (int r = 0; r + 1 < xyz.rows; r += 3) {
    const auto* p = xyz.ptr<cv::Vec3f>(r);
    const auto* q = xyz.ptr<cv::Vec3f>(r + 1);
    const auto* u = usable.ptr<std::uint8_t>(r);
    const auto* v = usable.ptr<std::uint8_t>(r + 1);
    for (int c = 0; c + 1 < xyz.cols; c += 3) {
      const Eigen::Vector3d a(p[c][0], p[c][1], p[c][2]);
      if (u[c] != 0 && u[c + 1] != 0) {
        const Eigen::Vector3d b(p[c + 1][0], p[c + 1][1], p[c + 1][2]);
        angles.push_back(std::atan2(a.cross(b).norm(), a.dot(b)));
      }
      if (u[c] != 0 && v[c] != 0) {
        const Eigen::Vector3d b(q[c][0], q[c][1], q[c][2]);
        angles.push_back(std::atan2(a.cross(b).norm(), a.dot(b)));
      }
    }
  }
  if (angles.size() < 100) return 0.0;
  auto at = angles.begin() + static_cast<std::ptrdiff_t>(angles.size() / 1000);
  std::nth_element(angles.begin(), at, angles.end());
  return 0.9 * *at;
}

// Mean distance of pixel (r, c) to its k nearest (itself included, at 0; `others` = k − 1)
// among the usable pixels within kMaxWindowPx rings, stopping once no further ring can hold
// a closer one (see FindOrganizedInliers). `best` is scratch.
template <std::size_t N>
float RingMeanDistance(const cv::Mat& xyz,
                       const cv::Mat& usable,
                       int r,
                       int c,
                       int others,
                       double alpha_min,
                       std::array<float, N>* best) {
  const cv::Vec3f centre = xyz.at<cv::Vec3f>(r, c);
  const double range = cv::norm(centre);
  int found = 0;
  const auto offer = [&](int rr, int cc) {
    if (rr < 0 || cc < 0 || rr >= xyz.rows || cc >= xyz.cols) return;
    if (usable.at<std::uint8_t>(rr, cc) == 0) return;
    const cv::Vec3f d = xyz.at<cv::Vec3f>(rr, cc) - centre;
    const float dist2 = d.dot(d);
    if (found == others && dist2 >= (*best)[static_cast<std::size_t>(others - 1)]) return;
    int i = found < others ? found++ : others - 1;  // insertion into the sorted prefix
    while (i > 0 && (*best)[static_cast<std::size_t>(i - 1)] > dist2) {
      (*best)[static_cast<std::size_t>(i)] = (*best)[static_cast<std::size_t>(i - 1)];
      --i;
    }
    (*best)[static_cast<std::size_t>(i)] = dist2;
  };
  for (int ring = 1; ring <= kMaxWindowPx; ++ring) {
    for (int cc = c - ring; cc <= c + ring; ++cc) {
      offer(r - ring, cc);
      offer(r + ring, cc);
    }
    for (int rr = r - ring + 1; rr <= r + ring - 1; ++rr) {
      offer(rr, c - ring);
      offer(rr, c + ring);
    }
    if (found == others && alpha_min > 0.0) {
      const double reach = range * std::sin(std::min((ring + 1) * alpha_min, M_PI / 2));
      if ((*best)[static_cast<std::size_t>(others - 1)] < reach * reach) break;
    }
  }
  if (found == 0) return 0.0f;  // no neighbour at all: mean 0, removed as Open3D does
  float sum = 0.0f;
  for (int i = 0; i < found; ++i) sum += std::sqrt((*best)[static_cast<std::size_t>(i)]);
  return sum / static_cast<float>(found + 1);
}

}  // namespace

std::string_view OutlierMethodName(OutlierMethod method) {
  return NameOf(kOutlierMethodNames, method);
}

OutlierMethod ParseOutlierMethod(std::string_view name) {
  return ParseName(kOutlierMethodNames, name, "outlier method");
}

bool OutlierOptions::IsValid(std::string* why) const {
  const auto fail = [&](const std::string& message) {
    if (why != nullptr) *why = message;
    return false;
  };
  switch (method) {
    case OutlierMethod::kRange:
      if (std::isnan(min_depth_mm) || std::isnan(max_depth_mm) || !(min_depth_mm <= max_depth_mm)) {
        return fail("range: min_depth_mm must be <= max_depth_mm");
      }
      break;
    case OutlierMethod::kStatistical:
      if (k < 2) return fail("statistical: k must be >= 2, got " + std::to_string(k));
      if (!(std_ratio > 0.0) || !std::isfinite(std_ratio)) {
        return fail("statistical: std must be > 0, got " + std::to_string(std_ratio));
      }
      break;
    case OutlierMethod::kRadius:
      if (min_neighbours < 1) {
        return fail("radius: min_neighbours must be >= 1, got " + std::to_string(min_neighbours));
      }
      if (!(radius_mm > 0.0) || !std::isfinite(radius_mm)) {
        return fail("radius: radius_mm must be > 0, got " + std::to_string(radius_mm));
      }
      break;
  }
  if (window_px < 0 || window_px > kMaxWindowPx) {
    return fail("window_px must be in [0, " + std::to_string(kMaxWindowPx) + "], got " +
                std::to_string(window_px));
  }
  return true;
}

std::vector<std::uint8_t> FindInliers(const SurfaceMesh& cloud,
                                      const OutlierOptions& options,
                                      OutlierSummary* summary) {
  const auto start = std::chrono::steady_clock::now();
  CheckMesh(cloud, "outlier removal");
  std::string why;
  if (!(options.IsValid(&why))) FRINGE_THROW(InvalidArgumentError) << "outlier removal: " << why;
  const std::size_t n = cloud.vertices.size();
  std::vector<std::uint8_t> inlier(n, 0);
  if (options.method == OutlierMethod::kRange) {
    tbb::parallel_for(
        std::size_t{0}, n, [&](std::size_t v) { inlier[v] = InRange(cloud.vertices[v], options); });
  } else {
    const open3d::geometry::PointCloud points = mesh_internal::ToOpen3DCloud(cloud);
    const auto kept =
        options.method == OutlierMethod::kStatistical
            ? std::get<1>(points.RemoveStatisticalOutliers(static_cast<std::size_t>(options.k),
                                                           options.std_ratio))
            : std::get<1>(points.RemoveRadiusOutliers(
                  static_cast<std::size_t>(options.min_neighbours), options.radius_mm));
    for (std::size_t v : kept) inlier[v] = 1;
  }
  if (summary != nullptr) {
    summary->tested = static_cast<long>(n);
    summary->removed =
        static_cast<long>(n) - static_cast<long>(std::count(inlier.begin(), inlier.end(), 1));
    summary->threshold_mm = std::nan("");
    summary->time_ms = MillisecondsSince(start);
  }
  return inlier;
}

SurfaceMesh RemoveOutliers(const SurfaceMesh& cloud,
                           const OutlierOptions& options,
                           OutlierSummary* summary) {
  return SelectVertices(cloud, FindInliers(cloud, options, summary));
}

cv::Mat FindOrganizedInliers(const OrganizedMap& map,
                             const OutlierOptions& options,
                             OutlierSummary* summary) {
  const auto start = std::chrono::steady_clock::now();
  CheckOrganizedMap(map, "outlier removal");
  std::string why;
  if (!(options.IsValid(&why))) FRINGE_THROW(InvalidArgumentError) << "outlier removal: " << why;
  const cv::Mat usable = UsablePixels(map);
  const int rows = map.xyz.rows;
  const int cols = map.xyz.cols;
  cv::Mat inlier(rows, cols, CV_8UC1, cv::Scalar(0));
  double threshold = std::nan("");

  if (options.method == OutlierMethod::kRange) {
    tbb::parallel_for(0, rows, [&](int r) {
      const auto* p = map.xyz.ptr<cv::Vec3f>(r);
      const auto* u = usable.ptr<std::uint8_t>(r);
      auto* out = inlier.ptr<std::uint8_t>(r);
      for (int c = 0; c < cols; ++c) {
        out[c] = u[c] != 0 && InRange(Eigen::Vector3f(p[c][0], p[c][1], p[c][2]), options);
      }
    });
  } else {
    const bool statistical = options.method == OutlierMethod::kStatistical;
    const bool ring_search = statistical && options.window_px == 0;
    const int w = ring_search ? kMaxWindowPx : WindowFor(options, map.xyz, usable);
    // Ring search (automatic window, statistical): the rings of Chebyshev radius 1, 2, ... are
    // searched until the k − 1 nearest found so far are closer than anything the next ring
    // can hold: a pixel ρ rings away lies on a ray at least ρ·α_min from the centre's
    // (α_min: the smallest angle between adjacent pixels' rays, measured on the map), hence
    // at least |p|·sin(ρ·α_min) from p. So the k nearest are exact (up to 8 rings), as a k-d
    // tree finds them, and a surface facing the camera stops after ring 1.
    const double alpha_min = ring_search ? SmallestRayAngle(map.xyz, usable) : 0.0;
    const float radius2 = static_cast<float>(options.radius_mm * options.radius_mm);
    const int others = options.k - 1;  // the point itself is one of its k nearest
    cv::Mat mean_distance(rows, cols, CV_32FC1, cv::Scalar(0));
    tbb::parallel_for(
        tbb::blocked_range<int>(0, rows, 4), [&](const tbb::blocked_range<int>& range) {
          std::array<float, (2 * kMaxWindowPx + 1) * (2 * kMaxWindowPx + 1)> d2;
          for (int r = range.begin(); r != range.end(); ++r) {
            const auto* p = map.xyz.ptr<cv::Vec3f>(r);
            const auto* u = usable.ptr<std::uint8_t>(r);
            auto* mean = mean_distance.ptr<float>(r);
            auto* out = inlier.ptr<std::uint8_t>(r);
            const int r0 = std::max(r - w, 0);
            const int r1 = std::min(r + w, rows - 1);
            for (int c = 0; c < cols; ++c) {
              if (u[c] == 0) continue;
              const cv::Vec3f centre = p[c];
              if (ring_search) {
                mean[c] = RingMeanDistance(map.xyz, usable, r, c, others, alpha_min, &d2);
                continue;
              }
              const int c0 = std::max(c - w, 0);
              const int c1 = std::min(c + w, cols - 1);
              int count = 0;
              int within = 0;
              for (int rr = r0; rr <= r1; ++rr) {
                const auto* q = map.xyz.ptr<cv::Vec3f>(rr);
                const auto* uq = usable.ptr<std::uint8_t>(rr);
                for (int cc = c0; cc <= c1; ++cc) {
                  if (uq[cc] == 0 || (rr == r && cc == c)) continue;
                  const cv::Vec3f d = q[cc] - centre;
                  const float dist2 = d.dot(d);
                  d2[static_cast<std::size_t>(count++)] = dist2;
                  within += dist2 <= radius2;
                }
              }
              if (!statistical) {
                out[c] = within >= options.min_neighbours;
                continue;
              }
              if (count == 0) continue;  // no neighbour at all: mean 0, removed as Open3D does
              const int take = std::min(others, count);
              std::nth_element(d2.begin(), d2.begin() + (take - 1), d2.begin() + count);
              float sum = 0.0f;
              for (int i = 0; i < take; ++i) sum += std::sqrt(d2[static_cast<std::size_t>(i)]);
              mean[c] = sum / static_cast<float>(take + 1);
            }
          }
        });
    if (statistical) {
      struct Moments {
        double n = 0, sum = 0, sum2 = 0;
      };
      const Moments m = tbb::parallel_reduce(
          tbb::blocked_range<int>(0, rows),
          Moments{},
          [&](const tbb::blocked_range<int>& range, Moments acc) {
            for (int r = range.begin(); r != range.end(); ++r) {
              const auto* mean = mean_distance.ptr<float>(r);
              for (int c = 0; c < cols; ++c) {
                if (mean[c] > 0.0f) {
                  acc.n += 1;
                  acc.sum += mean[c];
                  acc.sum2 += static_cast<double>(mean[c]) * mean[c];
                }
              }
            }
            return acc;
          },
          [](Moments a, const Moments& b) {
            a.n += b.n;
            a.sum += b.sum;
            a.sum2 += b.sum2;
            return a;
          });
      if (m.n > 1) {
        const double mu = m.sum / m.n;
        const double variance = std::max((m.sum2 - m.n * mu * mu) / (m.n - 1), 0.0);  // Bessel
        threshold = mu + options.std_ratio * std::sqrt(variance);
        tbb::parallel_for(0, rows, [&](int r) {
          const auto* mean = mean_distance.ptr<float>(r);
          auto* out = inlier.ptr<std::uint8_t>(r);
          for (int c = 0; c < cols; ++c) out[c] = mean[c] > 0.0f && mean[c] < threshold;
        });
      }
    }
  }
  if (summary != nullptr) {
    summary->tested = cv::countNonZero(usable);
    summary->removed = summary->tested - cv::countNonZero(inlier);
    summary->threshold_mm = threshold;
    summary->time_ms = MillisecondsSince(start);
  }
  return inlier;
}

void RemoveOrganizedOutliers(OrganizedMap* map,
                             const OutlierOptions& options,
                             OutlierSummary* summary) {
  const cv::Mat inlier = FindOrganizedInliers(*map, options, summary);
  if (map->valid.empty()) map->valid = UsablePixels(*map);
  const cv::Vec3f nan(std::nanf(""), std::nanf(""), std::nanf(""));
  tbb::parallel_for(0, map->xyz.rows, [&](int r) {
    const auto* in = inlier.ptr<std::uint8_t>(r);
    auto* valid = map->valid.ptr<std::uint8_t>(r);
    auto* p = map->xyz.ptr<cv::Vec3f>(r);
    for (int c = 0; c < map->xyz.cols; ++c) {
      if (valid[c] != 0 && in[c] == 0) {
        valid[c] = 0;
        p[c] = nan;
      }
    }
  });
}

}  // namespace fringe
