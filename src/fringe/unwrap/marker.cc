#include "fringe/unwrap/marker.h"

#include "fringe/core/angles.h"
#include "fringe/core/error.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <unordered_map>

namespace fringe {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

void CheckRelative(const SpatialUnwrapResult& relative, const char* function) {
  FRINGE_CHECK(!relative.phase.empty()) << function << ": empty unwrapped phase";
  FRINGE_CHECK(relative.valid.size() == relative.phase.size() &&
               relative.labels.size() == relative.phase.size())
      << function << ": unwrapped phase, valid and labels differ in size";
  FRINGE_CHECK_GE(relative.regions, 0) << function << ": regions";
}

void CheckOptions(const MarkerOptions& options, const char* function) {
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << function << ": invalid options: " << why;
}

// Per-region vote counts; decides and applies the orders.
class Votes {
 public:
  explicit Votes(int regions) : counts_(regions + 1) {}
  void Add(int region, int order) { ++counts_[region][order]; }

  AbsolutePhaseResult Apply(const SpatialUnwrapResult& relative,
                            const MarkerOptions& options) const {
    AbsolutePhaseResult out;
    const int regions = relative.regions;
    out.order.assign(regions + 1, 0);
    out.votes.assign(regions + 1, 0);
    out.agreeing.assign(regions + 1, 0);
    std::vector<uint8_t> decided(regions + 1, 0);
    for (int r = 1; r <= regions; ++r) {
      int best = 0, best_count = 0, total = 0;
      for (const auto& [order, count] : counts_[r]) {
        total += count;
        if (count > best_count || (count == best_count && order < best)) {
          best = order;
          best_count = count;
        }
      }
      out.order[r] = best;
      out.votes[r] = total;
      out.agreeing[r] = best_count;
      if (total >= options.min_votes && best_count >= options.min_agreement * total) {
        decided[r] = 1;
        ++out.decided_regions;
      }
    }
    out.phase = cv::Mat_<float>(relative.phase.size(), kNaN);
    out.valid = cv::Mat_<uint8_t>(relative.phase.size(), uint8_t{0});
    for (int y = 0; y < out.phase.rows; ++y) {
      const float* psi = relative.phase[y];
      const uint8_t* v = relative.valid[y];
      const int32_t* l = relative.labels[y];
      float* phi = out.phase[y];
      uint8_t* ok = out.valid[y];
      for (int x = 0; x < out.phase.cols; ++x) {
        if (!v[x] || l[x] <= 0 || l[x] > regions || !decided[l[x]]) continue;
        phi[x] = static_cast<float>(psi[x] + kTwoPi * out.order[l[x]]);
        ok[x] = 1;
      }
    }
    return out;
  }

 private:
  std::vector<std::unordered_map<int, int>> counts_;
};

}  // namespace

bool MarkerOptions::IsValid(std::string* why) const {
  std::ostringstream s;
  if (!(min_response > 0.0f && min_response < 1.0f)) {
    s << "min_response = " << min_response << ", expected 0 < min_response < 1";
  } else if (max_width_px < 1) {
    s << "max_width_px = " << max_width_px << ", expected >= 1";
  } else if (min_votes < 1) {
    s << "min_votes = " << min_votes << ", expected >= 1";
  } else if (!(min_agreement > 0.5 && min_agreement <= 1.0)) {
    s << "min_agreement = " << min_agreement << ", expected 0.5 < min_agreement <= 1";
  } else {
    return true;
  }
  if (why != nullptr) *why = s.str();
  return false;
}

std::vector<MarkerSighting> LocateMarker(const cv::Mat& marker_image,
                                         const cv::Mat& offset,
                                         const cv::Mat& modulation,
                                         const cv::Mat& valid,
                                         MarkerSearch search,
                                         const MarkerOptions& options) {
  CheckOptions(options, "LocateMarker");
  FRINGE_CHECK(!marker_image.empty()) << "LocateMarker: empty marker image";
  FRINGE_CHECK(marker_image.channels() == 1 &&
               (marker_image.depth() == CV_8U || marker_image.depth() == CV_16U ||
                marker_image.depth() == CV_32F))
      << "LocateMarker: marker image must be CV_8UC1, CV_16UC1 or CV_32FC1 (got type "
      << marker_image.type() << ")";
  FRINGE_CHECK(offset.type() == CV_32FC1 && modulation.type() == CV_32FC1)
      << "LocateMarker: offset and modulation must be CV_32FC1";
  FRINGE_CHECK(offset.size() == marker_image.size() && modulation.size() == marker_image.size())
      << "LocateMarker: marker image is " << marker_image.cols << "x" << marker_image.rows
      << ", offset " << offset.cols << "x" << offset.rows << ", modulation " << modulation.cols
      << "x" << modulation.rows;
  if (!valid.empty()) {
    FRINGE_CHECK(valid.type() == CV_8UC1 && valid.size() == marker_image.size())
        << "LocateMarker: valid mask must be CV_8UC1 of the marker image's size";
  }
  cv::Mat image, a, b, v;
  marker_image.convertTo(image, CV_32F);
  a = offset;
  b = modulation;
  v = valid;
  if (search == MarkerSearch::kAlongColumns) {
    cv::transpose(image, image);
    cv::transpose(offset, a);
    cv::transpose(modulation, b);
    if (!valid.empty()) cv::transpose(valid, v);
  }
  std::vector<MarkerSighting> sightings;
  std::vector<float> r(image.cols);
  std::vector<uint8_t> ok(image.cols);
  for (int y = 0; y < image.rows; ++y) {
    const float* in = image.ptr<float>(y);
    const float* ar = a.ptr<float>(y);
    const float* br = b.ptr<float>(y);
    const uint8_t* vr = v.empty() ? nullptr : v.ptr<uint8_t>(y);
    for (int x = 0; x < image.cols; ++x) {
      ok[x] = br[x] > 0.0f && std::isfinite(ar[x]) && (vr == nullptr || vr[x] != 0);
      r[x] = ok[x] ? (in[x] - ar[x] + br[x]) / (2.0f * br[x]) : 0.0f;
    }
    for (int x = 0; x < image.cols;) {
      if (!(ok[x] && r[x] >= options.min_response)) {
        ++x;
        continue;
      }
      int end = x;
      while (end < image.cols && ok[end] && r[end] >= options.min_response) ++end;
      if (end - x <= options.max_width_px) {
        double sum = 0.0, moment = 0.0;
        for (int i = std::max(0, x - 1); i < std::min(image.cols, end + 1); ++i) {
          if (!ok[i]) continue;
          const double w = std::max(0.0f, r[i]);
          sum += w;
          moment += w * i;
        }
        const float c = static_cast<float>(moment / sum);
        sightings.push_back(search == MarkerSearch::kAlongRows
                                ? MarkerSighting(c, static_cast<float>(y))
                                : MarkerSighting(static_cast<float>(y), c));
      }
      x = end;
    }
  }
  return sightings;
}

AbsolutePhaseResult AbsoluteFromMarker(const SpatialUnwrapResult& relative,
                                       std::span<const MarkerSighting> sightings,
                                       MarkerSearch search,
                                       double marker_phase_rad,
                                       const MarkerOptions& options) {
  CheckRelative(relative, "AbsoluteFromMarker");
  CheckOptions(options, "AbsoluteFromMarker");
  FRINGE_CHECK(std::isfinite(marker_phase_rad))
      << "AbsoluteFromMarker: marker phase " << marker_phase_rad << ", expected a finite value";
  const int rows = relative.phase.rows, cols = relative.phase.cols;
  Votes votes(relative.regions);
  auto usable = [&](int y, int x) {
    return y >= 0 && x >= 0 && y < rows && x < cols && relative.valid(y, x) &&
           relative.labels(y, x) > 0;
  };
  for (const MarkerSighting& s : sightings) {
    if (!(std::isfinite(s.x) && std::isfinite(s.y))) continue;
    // ψ interpolated along the search direction between the two pixels around the sighting.
    const bool rows_search = search == MarkerSearch::kAlongRows;
    const double along = rows_search ? s.x : s.y;
    const int across = static_cast<int>(std::lround(rows_search ? s.y : s.x));
    const int i0 = static_cast<int>(std::floor(along));
    const double t = along - i0;
    auto at = [&](int i, int* y, int* x) {
      *y = rows_search ? across : i;
      *x = rows_search ? i : across;
    };
    int y0, x0, y1, x1;
    at(i0, &y0, &x0);
    at(i0 + 1, &y1, &x1);
    const bool ok0 = usable(y0, x0), ok1 = usable(y1, x1);
    double psi;
    int label;
    if (ok0 && ok1 && relative.labels(y0, x0) == relative.labels(y1, x1)) {
      psi = (1.0 - t) * relative.phase(y0, x0) + t * relative.phase(y1, x1);
      label = relative.labels(y0, x0);
    } else if (ok0 && (t < 0.5 || !ok1)) {
      psi = relative.phase(y0, x0);
      label = relative.labels(y0, x0);
    } else if (ok1) {
      psi = relative.phase(y1, x1);
      label = relative.labels(y1, x1);
    } else {
      continue;
    }
    if (label > relative.regions) continue;
    votes.Add(label, static_cast<int>(std::lround((marker_phase_rad - psi) / kTwoPi)));
  }
  return votes.Apply(relative, options);
}

AbsolutePhaseResult AbsoluteFromReference(const SpatialUnwrapResult& relative,
                                          const cv::Mat& reference_phase,
                                          const MarkerOptions& options) {
  CheckRelative(relative, "AbsoluteFromReference");
  CheckOptions(options, "AbsoluteFromReference");
  FRINGE_CHECK(reference_phase.type() == CV_32FC1)
      << "AbsoluteFromReference: reference phase must be CV_32FC1 (got type "
      << reference_phase.type() << ")";
  FRINGE_CHECK(reference_phase.size() == relative.phase.size())
      << "AbsoluteFromReference: reference phase is " << reference_phase.cols << "x"
      << reference_phase.rows << ", unwrapped phase " << relative.phase.cols << "x"
      << relative.phase.rows;
  Votes votes(relative.regions);
  for (int y = 0; y < relative.phase.rows; ++y) {
    const float* psi = relative.phase[y];
    const float* ref = reference_phase.ptr<float>(y);
    const uint8_t* v = relative.valid[y];
    const int32_t* l = relative.labels[y];
    for (int x = 0; x < relative.phase.cols; ++x) {
      if (!v[x] || l[x] <= 0 || l[x] > relative.regions || !std::isfinite(ref[x])) continue;
      votes.Add(l[x], static_cast<int>(std::lround((ref[x] - psi[x]) / kTwoPi)));
    }
  }
  return votes.Apply(relative, options);
}

}  // namespace fringe
