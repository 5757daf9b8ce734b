#include "fringe/phase/gamma.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/phase/phase_internal.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

namespace fringe {
namespace {

using phase_internal::CheckFrames;
using phase_internal::SaturationLevel;
using phase_internal::WrapAngle;

constexpr double kPi = std::numbers::pi;

void CheckResponse(const char* who, const ProjectorResponse& response) {
  std::string why;
  if (!IsValidResponse(response, &why)) {
    FRINGE_THROW(InvalidArgumentError) << who << ": response: " << why;
  }
}

double Sample(const cv::Mat& m, int y, int x) {
  switch (m.depth()) {
    case CV_8U:
      return m.at<uint8_t>(y, x);
    case CV_16U:
      return m.at<uint16_t>(y, x);
    default:
      return m.at<float>(y, x);
  }
}

// Minimum of a unimodal f on [lo, hi] by golden-section search (60 steps: ~1e-12 of the span).
template <typename F>
double GoldenSection(F f, double lo, double hi) {
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  double a = lo, b = hi;
  double c = b - g * (b - a), d = a + g * (b - a);
  double fc = f(c), fd = f(d);
  for (int i = 0; i < 60; ++i) {
    if (fc < fd) {
      b = d;
      d = c;
      fd = fc;
      c = b - g * (b - a);
      fc = f(c);
    } else {
      a = c;
      c = d;
      fc = fd;
      d = a + g * (b - a);
      fd = f(d);
    }
  }
  return 0.5 * (a + b);
}

// Monotone piecewise-cubic (Fritsch–Carlson) interpolation of (x_i, y_i), x increasing and y
// non-decreasing, at `at`.
double MonotoneCubic(const std::vector<double>& x, const std::vector<double>& y, double at) {
  const int n = static_cast<int>(x.size());
  if (at <= x.front()) return y.front();
  if (at >= x.back()) return y.back();
  std::vector<double> delta(n - 1), m(n);
  for (int i = 0; i + 1 < n; ++i) delta[i] = (y[i + 1] - y[i]) / (x[i + 1] - x[i]);
  m[0] = delta[0];
  m[n - 1] = delta[n - 2];
  for (int i = 1; i + 1 < n; ++i) {
    m[i] = delta[i - 1] * delta[i] <= 0.0 ? 0.0 : 0.5 * (delta[i - 1] + delta[i]);
  }
  for (int i = 0; i + 1 < n; ++i) {
    if (delta[i] == 0.0) {
      m[i] = m[i + 1] = 0.0;
      continue;
    }
    const double a = m[i] / delta[i], b = m[i + 1] / delta[i];
    const double s = a * a + b * b;
    if (s > 9.0) {
      const double t = 3.0 / std::sqrt(s);
      m[i] = t * a * delta[i];
      m[i + 1] = t * b * delta[i];
    }
  }
  const int i = static_cast<int>(std::upper_bound(x.begin(), x.end(), at) - x.begin()) - 1;
  const double h = x[i + 1] - x[i], t = (at - x[i]) / h;
  const double t2 = t * t, t3 = t2 * t;
  return (2 * t3 - 3 * t2 + 1) * y[i] + (t3 - 2 * t2 + t) * h * m[i] +
         (-2 * t3 + 3 * t2) * y[i + 1] + (t3 - t2) * h * m[i + 1];
}

// Sum of squared residuals of r_j ≈ v_j^γ.
double PowerLawSsr(const std::vector<double>& v, const std::vector<double>& r, double gamma) {
  double ssr = 0.0;
  for (size_t j = 0; j < v.size(); ++j) {
    const double e = r[j] - std::pow(v[j], gamma);
    ssr += e * e;
  }
  return ssr;
}

// lut made a valid response table: scaled to [0, 1] from its ends, then non-decreasing.
void NormaliseLut(std::vector<double>* lut) {
  const double lo = lut->front(), hi = lut->back();
  for (double& v : *lut) v = std::clamp((v - lo) / (hi - lo), 0.0, 1.0);
  for (size_t i = 1; i < lut->size(); ++i) (*lut)[i] = std::max((*lut)[i], (*lut)[i - 1]);
  lut->front() = 0.0;
  lut->back() = 1.0;
}

void CheckCalibrationOptions(const ResponseCalibrationOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) {
    FRINGE_THROW(InvalidArgumentError) << "CalibrateProjectorResponse: options: " << why;
  }
}

}  // namespace

bool IsValidResponse(const ProjectorResponse& response, std::string* why) {
  std::ostringstream s;
  if (!(std::isfinite(response.gamma) && response.gamma > 0.0)) {
    s << "gamma = " << response.gamma << ", expected a finite value > 0";
  } else if (response.lut.size() == 1) {
    s << "lut: 1 entry, expected none or at least 2";
  } else if (!response.lut.empty() && (std::abs(response.lut.front()) > 1e-9 ||
                                       std::abs(response.lut.back() - 1.0) > 1e-9)) {
    s << "lut: runs from " << response.lut.front() << " to " << response.lut.back()
      << ", expected 0 to 1";
  } else {
    for (size_t i = 1; i < response.lut.size(); ++i) {
      if (!(response.lut[i] >= response.lut[i - 1])) {
        s << "lut[" << i << "] = " << response.lut[i] << " < lut[" << i - 1
          << "], expected non-decreasing values";
        break;
      }
    }
    if (s.str().empty()) return true;
  }
  if (why != nullptr) *why = s.str();
  return false;
}

double ApplyResponse(const ProjectorResponse& response, double value) {
  CheckResponse("ApplyResponse", response);
  const double v = std::clamp(value, 0.0, 1.0);
  if (response.lut.empty()) return std::pow(v, response.gamma);
  const int n = static_cast<int>(response.lut.size());
  const double t = v * (n - 1);
  const int i = std::min(static_cast<int>(t), n - 2);
  return response.lut[i] + (t - i) * (response.lut[i + 1] - response.lut[i]);
}

double InvertResponse(const ProjectorResponse& response, double brightness) {
  CheckResponse("InvertResponse", response);
  const double y = std::clamp(brightness, 0.0, 1.0);
  if (response.lut.empty()) return std::pow(y, 1.0 / response.gamma);
  const std::vector<double>& lut = response.lut;
  const int n = static_cast<int>(lut.size());
  // First entry >= y; the segment before it holds the answer.
  const int j = static_cast<int>(std::lower_bound(lut.begin(), lut.end(), y) - lut.begin());
  if (j == 0) return 0.0;
  if (j >= n) return 1.0;
  const double span = lut[j] - lut[j - 1];
  const double f = span > 0.0 ? (y - lut[j - 1]) / span : 0.0;
  return (j - 1 + f) / (n - 1);
}

cv::Mat_<float> PreDistortPattern(const cv::Mat_<float>& pattern,
                                  const ProjectorResponse& response) {
  CheckResponse("PreDistortPattern", response);
  // A 4097-entry inverse table: exact at its nodes, linear between (error < 1e-6 for γ <= 3
  // except within 1e-3 of 0, where v^(1/γ) is steep and the 8-bit projector rounds anyway).
  constexpr int kTable = 4097;
  std::vector<float> inverse(kTable);
  for (int i = 0; i < kTable; ++i) {
    inverse[i] =
        static_cast<float>(InvertResponse(response, static_cast<double>(i) / (kTable - 1)));
  }
  cv::Mat_<float> out(pattern.size());
  ParallelForRows(pattern.rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const float* src = pattern[y];
      float* dst = out[y];
      for (int x = 0; x < pattern.cols; ++x) {
        const float t = std::clamp(src[x], 0.0f, 1.0f) * (kTable - 1);
        const int i = std::min(static_cast<int>(t), kTable - 2);
        dst[x] = inverse[i] + (t - i) * (inverse[i + 1] - inverse[i]);
      }
    }
  });
  return out;
}

bool ResponseCalibrationOptions::IsValid(std::string* why) const {
  std::ostringstream s;
  if (lut_size < 0 || lut_size == 1 || lut_size > 65536) {
    s << "lut_size = " << lut_size << ", expected 0 or 2 .. 65536";
  } else if (stride < 1) {
    s << "stride = " << stride << ", expected >= 1";
  } else if (!(std::isfinite(min_contrast) && min_contrast > 0.0)) {
    s << "min_contrast = " << min_contrast << ", expected a finite value > 0";
  } else if (!std::isfinite(saturation_level)) {
    s << "saturation_level = " << saturation_level << ", expected a finite value";
  } else {
    return true;
  }
  if (why != nullptr) *why = s.str();
  return false;
}

ResponseCalibration CalibrateProjectorResponse(std::span<const cv::Mat> frames,
                                               std::span<const double> levels,
                                               const ResponseCalibrationOptions& options) {
  const std::string who = "CalibrateProjectorResponse";
  CheckCalibrationOptions(options);
  CheckFrames(who, frames, -1, 3);
  const int n = static_cast<int>(frames.size());
  if (static_cast<int>(levels.size()) != n) {
    FRINGE_THROW(InvalidArgumentError) << who << ": " << levels.size() << " levels for " << n
                                       << " frames, expected one level per frame";
  }
  int dark = -1, white = -1;
  for (int j = 0; j < n; ++j) {
    if (!(levels[j] >= 0.0 && levels[j] <= 1.0)) {
      FRINGE_THROW(InvalidArgumentError)
          << who << ": level " << j << " = " << levels[j] << ", expected a value in [0, 1]";
    }
    if (levels[j] == 0.0 && dark < 0) dark = j;
    if (levels[j] == 1.0 && white < 0) white = j;
  }
  if (dark < 0 || white < 0) {
    FRINGE_THROW(InvalidArgumentError) << who
                                       << ": levels must include 0 and 1 (the black and "
                                          "white frames normalise the response)";
  }
  std::vector<double> distinct(levels.begin(), levels.end());
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  if (distinct.size() < 3) {
    FRINGE_THROW(InvalidArgumentError)
        << who << ": " << distinct.size() << " distinct levels, expected at least 3";
  }
  const double level = SaturationLevel(frames[0].type(), options.saturation_level);
  // Per distinct level, the normalised brightness of every usable pixel.
  std::vector<std::vector<double>> samples(distinct.size());
  long pixels = 0;
  for (int y = 0; y < frames[0].rows; y += options.stride) {
    for (int x = 0; x < frames[0].cols; x += options.stride) {
      const double i0 = Sample(frames[dark], y, x), i1 = Sample(frames[white], y, x);
      if (!(i1 - i0 >= options.min_contrast)) continue;
      bool saturated = false;
      for (int j = 0; j < n; ++j) saturated |= level > 0.0 && Sample(frames[j], y, x) >= level;
      if (saturated) continue;
      ++pixels;
      for (int j = 0; j < n; ++j) {
        const size_t d =
            std::lower_bound(distinct.begin(), distinct.end(), levels[j]) - distinct.begin();
        samples[d].push_back((Sample(frames[j], y, x) - i0) / (i1 - i0));
      }
    }
  }
  if (pixels == 0) {
    FRINGE_THROW(InvalidArgumentError)
        << who << ": no pixel with white − black >= " << options.min_contrast << " (unlit target?)";
  }
  std::vector<double> curve(distinct.size());
  for (size_t d = 0; d < distinct.size(); ++d) {
    std::vector<double>& s = samples[d];
    const auto mid = s.begin() + static_cast<long>(s.size() / 2);
    std::nth_element(s.begin(), mid, s.end());
    curve[d] = *mid;
  }
  for (size_t d = 1; d < curve.size(); ++d) curve[d] = std::max(curve[d], curve[d - 1]);

  ResponseCalibration result;
  result.pixels = pixels;
  result.gamma =
      std::exp(GoldenSection([&](double lg) { return PowerLawSsr(distinct, curve, std::exp(lg)); },
                             std::log(0.2),
                             std::log(5.0)));
  result.gamma_rms_residual =
      std::sqrt(PowerLawSsr(distinct, curve, result.gamma) / static_cast<double>(curve.size()));
  result.response.gamma = result.gamma;
  if (options.lut_size >= 2) {
    result.response.lut.resize(options.lut_size);
    for (int i = 0; i < options.lut_size; ++i) {
      result.response.lut[i] =
          MonotoneCubic(distinct, curve, static_cast<double>(i) / (options.lut_size - 1));
    }
    NormaliseLut(&result.response.lut);
  }
  double ssr = 0.0;
  for (size_t d = 0; d < distinct.size(); ++d) {
    const double e = curve[d] - ApplyResponse(result.response, distinct[d]);
    ssr += e * e;
  }
  result.rms_residual = std::sqrt(ssr / static_cast<double>(curve.size()));
  return result;
}

ResponseCalibration CalibrateProjectorResponseFromFringes(
    std::span<const cv::Mat> frames,
    std::span<const double> shifts,
    const ResponseCalibrationOptions& options) {
  const std::string who = "CalibrateProjectorResponseFromFringes";
  CheckCalibrationOptions(options);
  CheckFrames(who, frames, -1, 8);
  const int n = static_cast<int>(frames.size());
  PhaseShiftOptions fit;
  fit.saturation_level = options.saturation_level;
  fit.min_modulation = static_cast<float>(0.25 * options.min_contrast);
  const WrappedPhase phase = ComputeWrappedPhase(frames, shifts, fit);
  // Samples (v_k, I_k) of the usable pixels, pixel-major.
  std::vector<double> v, intensity;
  for (int y = 0; y < frames[0].rows; y += options.stride) {
    for (int x = 0; x < frames[0].cols; x += options.stride) {
      if (!phase.valid(y, x) || phase.samples(y, x) != n) continue;
      if (!(2.0 * phase.modulation(y, x) >= options.min_contrast)) continue;
      for (int k = 0; k < n; ++k) {
        v.push_back(0.5 + 0.5 * std::cos(phase.phase(y, x) + shifts[k]));
        intensity.push_back(Sample(frames[k], y, x));
      }
    }
  }
  const long pixels = static_cast<long>(v.size()) / n;
  if (pixels == 0) {
    FRINGE_THROW(InvalidArgumentError)
        << who << ": no pixel with fringe contrast >= " << options.min_contrast;
  }
  // Per pixel the linear fit I = a + g·v^γ; returns the total SSR and, optionally, (a, g).
  auto fit_all = [&](double gamma, std::vector<double>* a, std::vector<double>* g) {
    double ssr = 0.0;
    for (long p = 0; p < pixels; ++p) {
      double s1 = 0, sx = 0, sxx = 0, sy = 0, sxy = 0, syy = 0;
      for (int k = 0; k < n; ++k) {
        const double xv = std::pow(v[p * n + k], gamma), yv = intensity[p * n + k];
        s1 += 1;
        sx += xv;
        sxx += xv * xv;
        sy += yv;
        sxy += xv * yv;
        syy += yv * yv;
      }
      const double det = s1 * sxx - sx * sx;
      const double gain = det > 0 ? (s1 * sxy - sx * sy) / det : 0.0;
      const double off = (sy - gain * sx) / s1;
      ssr += std::max(0.0, syy - off * sy - gain * sxy);
      if (a != nullptr) {
        a->push_back(off);
        g->push_back(gain);
      }
    }
    return ssr;
  };
  ResponseCalibration result;
  result.pixels = pixels;
  result.gamma =
      std::exp(GoldenSection([&](double lg) { return fit_all(std::exp(lg), nullptr, nullptr); },
                             std::log(0.2),
                             std::log(5.0)));
  std::vector<double> a, g;
  fit_all(result.gamma, &a, &g);
  // The LUT node values by local linear regression of the normalised samples with tent
  // weights (a plain weighted mean would be biased at the ends, where the samples lie on one
  // side of the node only).
  const int size = std::max(options.lut_size, 2);
  struct Moments {
    double w = 0, wd = 0, wdd = 0, wr = 0, wrd = 0;
  };
  std::vector<Moments> moments(size);
  double ssr_gamma = 0.0;
  long count = 0;
  const double h = 1.0 / (size - 1);
  for (long p = 0; p < pixels; ++p) {
    if (!(g[p] > 0.0)) continue;
    for (int k = 0; k < n; ++k) {
      const double r = (intensity[p * n + k] - a[p]) / g[p];
      const double t = v[p * n + k] * (size - 1);
      const int i = std::min(static_cast<int>(t), size - 2);
      const double f = t - i;
      for (int node = i; node <= i + 1; ++node) {
        const double w = node == i ? 1 - f : f;
        const double d = v[p * n + k] - node * h;
        Moments& m = moments[node];
        m.w += w;
        m.wd += w * d;
        m.wdd += w * d * d;
        m.wr += w * r;
        m.wrd += w * r * d;
      }
      const double e = r - std::pow(v[p * n + k], result.gamma);
      ssr_gamma += e * e;
      ++count;
    }
  }
  result.gamma_rms_residual = std::sqrt(ssr_gamma / std::max<long>(count, 1));
  result.response.gamma = result.gamma;
  if (options.lut_size >= 2) {
    std::vector<double> lut(size, std::numeric_limits<double>::quiet_NaN());
    for (int i = 0; i < size; ++i) {
      const Moments& m = moments[i];
      const double det = m.w * m.wdd - m.wd * m.wd;
      if (m.w > 1e-3 * n && det > 1e-12 * m.w * m.w * h * h) {
        lut[i] = (m.wdd * m.wr - m.wd * m.wrd) / det;
      }
    }
    // Empty nodes (none for a full-range sinusoid, whose values crowd the ends) take the
    // power law.
    for (int i = 0; i < size; ++i) {
      if (!std::isfinite(lut[i]))
        lut[i] = std::pow(static_cast<double>(i) / (size - 1), result.gamma);
    }
    NormaliseLut(&lut);
    result.response.lut = lut;
  }
  double ssr = 0.0;
  for (long p = 0; p < pixels; ++p) {
    if (!(g[p] > 0.0)) continue;
    for (int k = 0; k < n; ++k) {
      const double e =
          (intensity[p * n + k] - a[p]) / g[p] - ApplyResponse(result.response, v[p * n + k]);
      ssr += e * e;
    }
  }
  result.rms_residual = std::sqrt(ssr / std::max<long>(count, 1));
  return result;
}

PhaseCorrectionLut::PhaseCorrectionLut(const ProjectorResponse& response,
                                       std::span<const double> shifts,
                                       int size) {
  CheckResponse("PhaseCorrectionLut", response);
  const int n = static_cast<int>(shifts.size());
  if (n < 3) {
    FRINGE_THROW(InvalidArgumentError)
        << "PhaseCorrectionLut: " << n << " shifts, expected at least 3";
  }
  if (size < 16) {
    FRINGE_THROW(InvalidArgumentError)
        << "PhaseCorrectionLut: size = " << size << ", expected >= 16";
  }
  // Least squares through the 3×3 normal equations (double): p = (XᵀX)⁻¹ Σ_k x_k I_k with
  // x_k = [1, cos s_k, −sin s_k].
  std::vector<Eigen::Vector3d> rows(n);
  Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
  for (int k = 0; k < n; ++k) {
    if (!std::isfinite(shifts[k])) {
      FRINGE_THROW(InvalidArgumentError)
          << "PhaseCorrectionLut: shift " << k << " = " << shifts[k] << ", expected a finite value";
    }
    rows[k] = Eigen::Vector3d(1.0, std::cos(shifts[k]), -std::sin(shifts[k]));
    normal += rows[k] * rows[k].transpose();
  }
  if (!(std::abs(normal.determinant()) > 1e-9)) {
    FRINGE_THROW(InvalidArgumentError) << "PhaseCorrectionLut: degenerate shifts";
  }
  const Eigen::Matrix3d normal_inverse = normal.inverse();
  // Measured (unwrapped, increasing) phase at `size` true phases.
  std::vector<double> truth(size + 1), measured(size + 1);
  for (int i = 0; i <= size; ++i) {
    truth[i] = -kPi + 2.0 * kPi * i / size;
    Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
    for (int k = 0; k < n; ++k) {
      rhs += rows[k] * ApplyResponse(response, 0.5 + 0.5 * std::cos(truth[i] + shifts[k]));
    }
    const Eigen::Vector3d p = normal_inverse * rhs;
    const double m = std::atan2(p(2), p(1));
    const double previous = i == 0 ? truth[0] : measured[i - 1];
    measured[i] = previous + WrapAngle(m - previous);
    if (i > 0 && !(measured[i] > measured[i - 1])) {
      FRINGE_THROW(InvalidArgumentError)
          << "PhaseCorrectionLut: the measured phase is not monotone in the true phase at "
          << truth[i] << " rad (response too far from linear for these shifts)";
    }
    peak_error_rad_ = std::max(peak_error_rad_, std::abs(WrapAngle(m - truth[i])));
  }
  // Invert at equally spaced measured phases (one turn starting at measured[0]).
  correction_.resize(size + 1);
  for (int j = 0; j <= size; ++j) {
    double m = -kPi + 2.0 * kPi * j / size;
    while (m < measured[0]) m += 2.0 * kPi;
    while (m >= measured[0] + 2.0 * kPi) m -= 2.0 * kPi;
    const int i = std::clamp(
        static_cast<int>(std::upper_bound(measured.begin(), measured.end(), m) - measured.begin()) -
            1,
        0,
        size - 1);
    const double f = (m - measured[i]) / (measured[i + 1] - measured[i]);
    const double t = truth[i] + f * (truth[i + 1] - truth[i]);
    correction_[j] = static_cast<float>(WrapAngle(t - m));
  }
}

float PhaseCorrectionLut::Correct(float measured) const {
  constexpr float kPiF = static_cast<float>(kPi);
  if (!(measured == measured)) return measured;  // NaN
  const int size = static_cast<int>(correction_.size()) - 1;
  float m = measured;
  m = m > kPiF ? m - 2 * kPiF : m;
  m = m < -kPiF ? m + 2 * kPiF : m;
  const float t = (m + kPiF) * (size / (2 * kPiF));
  const int i = std::clamp(static_cast<int>(t), 0, size - 1);
  const float f = t - static_cast<float>(i);
  float r = measured + correction_[i] + f * (correction_[i + 1] - correction_[i]);
  r = r > kPiF ? r - 2 * kPiF : r;
  r = r <= -kPiF ? r + 2 * kPiF : r;
  return r;
}

void CorrectPhase(const PhaseCorrectionLut& lut, WrappedPhase* phase) {
  FRINGE_CHECK(phase != nullptr) << "CorrectPhase: phase is null";
  ParallelForRows(phase->phase.rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      float* p = phase->phase[y];
      const uint8_t* valid = phase->valid[y];
      for (int x = 0; x < phase->phase.cols; ++x) {
        if (valid[x]) p[x] = lut.Correct(p[x]);
      }
    }
  });
}

}  // namespace fringe
