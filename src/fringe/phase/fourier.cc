#include "fringe/phase/fourier.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/phase/fast_atan2.h"
#include "fringe/phase/phase_internal.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <numbers>
#include <sstream>
#include <vector>

namespace fringe {
namespace {

using phase_internal::AllocateOutputs;
using phase_internal::CheckFrames;
using phase_internal::CheckOptions;

constexpr double kPi = std::numbers::pi;

// Tukey weights along one side of n samples: 1 in the middle, 0.5 − 0.5 cos rising over the
// first and last `taper` samples.
std::vector<float> Tukey(int n, double fraction) {
  std::vector<float> w(n, 1.0f);
  const int taper = static_cast<int>(std::floor(fraction * n));
  for (int i = 0; i < taper; ++i) {
    const float v = static_cast<float>(0.5 - 0.5 * std::cos(kPi * (i + 0.5) / taper));
    w[i] = v;
    w[n - 1 - i] = v;
  }
  return w;
}

// (frame − mean(frame))·window, zero-padded to `padded`, CV_32FC1.
cv::Mat WindowedInput(const cv::Mat& frame,
                      const std::vector<float>& wx,
                      const std::vector<float>& wy,
                      cv::Size padded) {
  cv::Mat f;
  frame.convertTo(f, CV_32F);
  const float mean = static_cast<float>(cv::mean(f)[0]);
  cv::Mat input = cv::Mat::zeros(padded, CV_32FC1);
  ParallelForRows(f.rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const float* src = f.ptr<float>(y);
      float* dst = input.ptr<float>(y);
      for (int x = 0; x < f.cols; ++x) dst[x] = (src[x] - mean) * wx[x] * wy[y];
    }
  });
  return input;
}

// Signed bin index of DFT position i of n (0, 1, .., n/2, −(n/2 − 1), .., −1).
int SignedBin(int i, int n) { return i <= n / 2 ? i : i - n; }

// The strongest bin of `spectrum` (CV_32FC2, full complex) with k_axis > 0 (sign per
// options) outside the DC disc.
cv::Point FindCarrier(const cv::Mat& spectrum, const FtpOptions& o) {
  const int rows = spectrum.rows, cols = spectrum.cols;
  const double sign = o.phase_increases ? 1.0 : -1.0;
  double best = -1.0;
  cv::Point peak(0, 0);
  for (int y = 0; y < rows; ++y) {
    const cv::Vec2f* row = spectrum.ptr<cv::Vec2f>(y);
    const int ky = SignedBin(y, rows);
    for (int x = 0; x < cols; ++x) {
      const int kx = SignedBin(x, cols);
      const double along = sign * (o.carrier_along_x ? kx : ky);
      const double across = o.carrier_along_x ? ky : kx;
      if (along <= 0.0 || along < std::abs(across)) continue;  // within 45° of the axis
      if (kx * kx + ky * ky <= o.dc_exclusion_bins * o.dc_exclusion_bins) continue;
      const double power = row[x][0] * row[x][0] + row[x][1] * row[x][1];
      if (power > best) {
        best = power;
        peak = cv::Point(kx, ky);
      }
    }
  }
  if (!(best > 0.0)) {
    FRINGE_THROW(InvalidArgumentError) << "ftp: no carrier found (a blank image?)";
  }
  return peak;
}

// Multiplies `spectrum` by the raised-cosine band-pass of radius `radius` bins around `peak`.
void ApplyBandPass(cv::Point peak, double radius, double taper, cv::Mat* spectrum) {
  const int rows = spectrum->rows, cols = spectrum->cols;
  const double inner = (1.0 - taper) * radius;
  ParallelForRows(rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      cv::Vec2f* row = spectrum->ptr<cv::Vec2f>(y);
      const double dy = SignedBin(y, rows) - peak.y;
      for (int x = 0; x < cols; ++x) {
        const double dx = SignedBin(x, cols) - peak.x;
        const double d = std::sqrt(dx * dx + dy * dy);
        float g = 0.0f;
        if (d <= inner) {
          g = 1.0f;
        } else if (d < radius) {
          const double c = std::cos(0.5 * kPi * (d - inner) / (radius - inner));
          g = static_cast<float>(c * c);
        }
        row[x] *= g;
      }
    }
  });
}

FtpResult RunFtp(const cv::Mat& frame,
                 const cv::Mat* orthogonal,
                 const PhaseShiftOptions& phase_options,
                 const FtpOptions& options,
                 WrappedPhase* out) {
  const cv::Size size = frame.size();
  const cv::Size padded(cv::getOptimalDFTSize(size.width), cv::getOptimalDFTSize(size.height));
  const std::vector<float> wx = Tukey(size.width, options.taper_fraction);
  const std::vector<float> wy = Tukey(size.height, options.taper_fraction);
  cv::Mat input = WindowedInput(frame, wx, wy, padded);
  if (orthogonal != nullptr) input -= WindowedInput(*orthogonal, wx, wy, padded);
  cv::Mat spectrum;
  cv::dft(input, spectrum, cv::DFT_COMPLEX_OUTPUT);
  const cv::Point peak = FindCarrier(spectrum, options);
  const double k = std::hypot(peak.x, peak.y);
  const double radius =
      (orthogonal ? options.orthogonal_radius_fraction : options.filter_radius_fraction) * k;
  ApplyBandPass(peak, radius, options.filter_taper, &spectrum);
  cv::Mat lobe;
  cv::dft(spectrum, lobe, cv::DFT_INVERSE | cv::DFT_SCALE | cv::DFT_COMPLEX_OUTPUT);

  AllocateOutputs(size, phase_options, out);
  constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
  const float min_weight = static_cast<float>(options.min_window_weight);
  ParallelForRows(size.height, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const cv::Vec2f* z = lobe.ptr<cv::Vec2f>(y);
      float* phase = out->phase.ptr<float>(y);
      uint8_t* valid = out->valid.ptr<uint8_t>(y);
      float* modulation = phase_options.output_modulation ? out->modulation.ptr<float>(y) : nullptr;
      float* offset = phase_options.output_offset ? out->offset.ptr<float>(y) : nullptr;
      for (int x = 0; x < size.width; ++x) {
        const float w = wx[x] * wy[y];
        const float re = z[x][0], im = z[x][1];
        const float phi = FastAtan2(im, re);
        const float b = 2.0f * std::sqrt(re * re + im * im) / std::max(w, 1e-6f);
        const bool ok = (b > phase_options.min_modulation) & (b <= FLT_MAX) & (w >= min_weight);
        phase[x] = ok ? phi : kNan;
        valid[x] = ok;
        if (modulation != nullptr) modulation[x] = b;
        if (offset != nullptr) {
          double v = 0.0;
          switch (frame.depth()) {
            case CV_8U:
              v = frame.at<uint8_t>(y, x);
              break;
            case CV_16U:
              v = frame.at<uint16_t>(y, x);
              break;
            default:
              v = frame.at<float>(y, x);
          }
          offset[x] = static_cast<float>(v - b * std::cos(phi));
        }
      }
      if (phase_options.output_samples) std::fill_n(out->samples.ptr<uint8_t>(y), size.width, 1);
    }
  });
  FtpResult result;
  result.carrier_bins = cv::Point2d(peak.x, peak.y);
  result.carrier_cycles = cv::Point2d(peak.x * static_cast<double>(size.width) / padded.width,
                                      peak.y * static_cast<double>(size.height) / padded.height);
  result.padded_size = padded;
  return result;
}

}  // namespace

bool FtpOptions::IsValid(std::string* why) const {
  std::ostringstream s;
  if (!(taper_fraction >= 0.0 && taper_fraction <= 0.5)) {
    s << "taper_fraction = " << taper_fraction << ", expected [0, 0.5]";
  } else if (dc_exclusion_bins < 1) {
    s << "dc_exclusion_bins = " << dc_exclusion_bins << ", expected >= 1";
  } else if (!(filter_radius_fraction > 0.0 && filter_radius_fraction <= 1.0)) {
    s << "filter_radius_fraction = " << filter_radius_fraction << ", expected (0, 1]";
  } else if (!(orthogonal_radius_fraction > 0.0 && orthogonal_radius_fraction <= 1.4)) {
    s << "orthogonal_radius_fraction = " << orthogonal_radius_fraction << ", expected (0, 1.4]";
  } else if (!(filter_taper >= 0.0 && filter_taper <= 1.0)) {
    s << "filter_taper = " << filter_taper << ", expected [0, 1]";
  } else if (!(min_window_weight > 0.0 && min_window_weight <= 1.0)) {
    s << "min_window_weight = " << min_window_weight << ", expected (0, 1]";
  } else {
    return true;
  }
  if (why != nullptr) *why = s.str();
  return false;
}

FtpResult ComputeFtpPhase(const cv::Mat& frame,
                          const PhaseShiftOptions& phase_options,
                          const FtpOptions& options,
                          WrappedPhase* out) {
  FRINGE_CHECK(out != nullptr) << "ftp: out is null";
  CheckOptions("ftp", phase_options);
  std::string why;
  if (!options.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "ftp: options: " << why;
  CheckFrames("ftp", std::span<const cv::Mat>(&frame, 1), 1);
  return RunFtp(frame, nullptr, phase_options, options, out);
}

FtpResult ComputeOrthogonalFtpPhase(const cv::Mat& frame,
                                    const cv::Mat& orthogonal,
                                    const PhaseShiftOptions& phase_options,
                                    const FtpOptions& options,
                                    WrappedPhase* out) {
  FRINGE_CHECK(out != nullptr) << "ftp-orthogonal: out is null";
  CheckOptions("ftp-orthogonal", phase_options);
  std::string why;
  if (!options.IsValid(&why)) {
    FRINGE_THROW(InvalidArgumentError) << "ftp-orthogonal: options: " << why;
  }
  const cv::Mat both[2] = {frame, orthogonal};
  CheckFrames("ftp-orthogonal", both, 2);
  return RunFtp(frame, &orthogonal, phase_options, options, out);
}

}  // namespace fringe
