// Fourier-transform profilometry: carrier detection, accuracy away from the borders, the
// orthogonal variant's immunity to the zero order, bad input.
#include "fringe/phase/fourier.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/phase/phase_method.h"
#include "fringe/phase/phase_test_util.h"

#include <cmath>
#include <numbers>

namespace fringe {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kRows = 256, kCols = 320;
constexpr double kPeriods = 40.0;  // carrier cycles across the width

// Φ of an x-fringe (column-coded) frame: carrier + smooth object phase, rad.
double PhaseX(int y, int x) {
  return 2 * kPi * kPeriods * x / kCols +
         1.5 * std::exp(-(std::pow(x - 160.0, 2) + std::pow(y - 128.0, 2)) / 3000.0);
}
// Φ of the orthogonal (row-coded) frame.
double PhaseY(int y, int x) { return 2 * kPi * kPeriods * y / kCols + 0.3 * std::sin(0.01 * x); }

// A + B cos Φ with a textured offset A (albedo stripes at `texture_cycles` across the width).
cv::Mat Frame(bool along_x, double texture_cycles, double texture_amplitude) {
  cv::Mat_<float> f(kRows, kCols);
  for (int y = 0; y < kRows; ++y) {
    for (int x = 0; x < kCols; ++x) {
      const double a = 120 + texture_amplitude * std::cos(2 * kPi * texture_cycles * x / kCols);
      f(y, x) = static_cast<float>(a + 80 * std::cos(along_x ? PhaseX(y, x) : PhaseY(y, x)));
    }
  }
  return f;
}

// RMS and max error of the x-fringe phase over the pixels `margin` from the border.
testing::PhaseErrorStats ErrorX(const WrappedPhase& p, int margin) {
  testing::PhaseErrorStats s;
  double sum2 = 0;
  for (int y = margin; y < kRows - margin; ++y) {
    for (int x = margin; x < kCols - margin; ++x) {
      if (!p.valid(y, x)) continue;
      const double e = std::remainder(p.phase(y, x) - PhaseX(y, x), 2 * kPi);
      sum2 += e * e;
      s.max = std::max(s.max, std::abs(e));
      ++s.pixels;
    }
  }
  s.rms = std::sqrt(sum2 / std::max<long>(s.pixels, 1));
  return s;
}

TEST(FtpTest, FindsTheCarrierAndTheObjectPhase) {
  WrappedPhase out;
  const FtpResult r = ComputeFtpPhase(Frame(true, 0, 0), {}, {}, &out);
  EXPECT_NEAR(r.carrier_cycles.x, kPeriods, 1.0);
  EXPECT_NEAR(r.carrier_cycles.y, 0.0, 1.0);
  const testing::PhaseErrorStats e = ErrorX(out, 32);  // the Tukey taper is 32 px wide
  std::cout << "ftp: interior rms " << e.rms << " max " << e.max << " rad\n";
  // Band-limited object phase well inside R = 20 cycles: the error is the filter's small
  // attenuation of the bump's spectrum tails (measured 5e-5 rms).
  EXPECT_LT(e.rms, 0.01);
  EXPECT_LT(e.max, 0.05);
  EXPECT_NEAR(out.modulation(128, 160), 80.0, 2.0);
}

TEST(FtpTest, OrthogonalPatternRemovesTheZeroOrder) {
  // Albedo stripes at 25 cycles: 15 cycles from the carrier, inside the single-image filter
  // (R = 20) so they leak in; the orthogonal difference cancels A and with it the stripes.
  const cv::Mat x = Frame(true, 25, 40), y = Frame(false, 25, 40);
  WrappedPhase single, orthogonal;
  ComputeFtpPhase(x, {}, {}, &single);
  const FtpResult r = ComputeOrthogonalFtpPhase(x, y, {}, {}, &orthogonal);
  const testing::PhaseErrorStats es = ErrorX(single, 32), eo = ErrorX(orthogonal, 32);
  std::cout << "textured: single rms " << es.rms << ", orthogonal rms " << eo.rms << " rad\n";
  EXPECT_NEAR(r.carrier_cycles.x, kPeriods, 1.0);
  EXPECT_LT(eo.rms, 0.01);
  EXPECT_LT(eo.rms, 0.25 * es.rms);
  // Through the dispatch.
  PhaseMethodOptions options;
  options.method = PhaseMethod::kFtpOrthogonal;
  const std::vector<cv::Mat> frames = {x, y};
  const PhaseRetrieval d = RetrievePhase(frames, {}, options);
  EXPECT_LT(ErrorX(d.phase, 32).rms, 0.01);
  EXPECT_TRUE(d.shifts.empty());
}

TEST(FtpTest, BadInputIsNamed) {
  WrappedPhase out;
  EXPECT_THROW_MSG(ComputeFtpPhase(cv::Mat(32, 32, CV_8UC1, cv::Scalar(50)), {}, {}, &out),
                   InvalidArgumentError,
                   "ftp: no carrier found");
  EXPECT_THROW_MSG(
      ComputeFtpPhase(cv::Mat(), {}, {}, &out), InvalidArgumentError, "ftp: frame 0: empty");
  FtpOptions bad;
  bad.filter_radius_fraction = 0;
  EXPECT_THROW_MSG(ComputeFtpPhase(Frame(true, 0, 0), {}, bad, &out),
                   InvalidArgumentError,
                   "ftp: options: filter_radius_fraction = 0");
  EXPECT_THROW_MSG(
      ComputeOrthogonalFtpPhase(Frame(true, 0, 0), cv::Mat(8, 8, CV_32FC1), {}, {}, &out),
      InvalidArgumentError,
      "ftp-orthogonal: frame 1: size 8x8");
  PhaseMethodOptions ftp;
  ftp.method = PhaseMethod::kFtp;
  const std::vector<cv::Mat> two = {Frame(true, 0, 0), Frame(true, 0, 0)};
  EXPECT_THROW_MSG(RetrievePhase(two, {}, ftp), InvalidArgumentError, "ftp: 2 frames, expected 1");
}

}  // namespace
}  // namespace fringe
