// Projector response: the harmonic law of DESIGN.md §4, its compensation (pre-distortion and
// phase post-correction, >= 10× smaller), calibration from flat and fringe captures.
#include "fringe/phase/gamma.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <cmath>
#include <complex>
#include <numbers>
#include <random>

namespace fringe {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kSamples = 4096;  // one fringe period sampled densely along a row

ProjectorResponse Gamma(double g) {
  ProjectorResponse r;
  r.gamma = g;
  return r;
}

// N frames of one row: pattern v = 0.5 + 0.5 cos(Φ + s_k), Φ = 2πx/kSamples, through
// `pattern` (e.g. a pre-distortion) and the projector response, camera 20 + 200·r, float.
std::vector<cv::Mat> OnePeriod(int n,
                               const ProjectorResponse& response,
                               const std::function<double(double)>& pattern = {}) {
  std::vector<cv::Mat> frames;
  for (int k = 0; k < n; ++k) {
    cv::Mat_<float> f(1, kSamples);
    for (int x = 0; x < kSamples; ++x) {
      double v = 0.5 + 0.5 * std::cos(2 * kPi * x / kSamples + 2 * kPi * k / n);
      if (pattern) v = pattern(v);
      f(0, x) = static_cast<float>(20.0 + 200.0 * ApplyResponse(response, v));
    }
    frames.push_back(f);
  }
  return frames;
}

std::vector<double> PhaseErrors(const WrappedPhase& p) {
  std::vector<double> e(kSamples);
  for (int x = 0; x < kSamples; ++x) {
    e[x] = std::remainder(p.phase(0, x) - 2 * kPi * x / kSamples, 2 * kPi);
  }
  return e;
}

double PeakAbs(const std::vector<double>& e) {
  double m = 0;
  for (double v : e) m = std::max(m, std::abs(v));
  return m;
}

// Index of the strongest harmonic (1..kSamples/2) of e over one fringe period.
int DominantHarmonic(const std::vector<double>& e) {
  int best = 0;
  double best_power = -1;
  for (int h = 1; h < 40; ++h) {
    std::complex<double> sum = 0;
    for (int x = 0; x < kSamples; ++x) sum += e[x] * std::polar(1.0, -2 * kPi * h * x / kSamples);
    if (std::norm(sum) > best_power) best_power = std::norm(sum), best = h;
  }
  return best;
}

struct HarmonicCase {
  int n;
  double table_rad;  // DESIGN.md §4
};

// Harmonic law: gamma 2.2, full-range fringe: peak error 0.29 rad (N=3), 10.6 mrad (4),
// 1.3 mrad (5), 0.30 mrad (6), 0.04 mrad (8), within 10 %; ripple at N·f (harmonics k ≡ ±1 mod
// N beat with the shift to N·f). Compensated by pre-distortion or by the post-correction LUT:
// >= 10× smaller.
TEST(GammaTest, HarmonicLawAndItsCompensation) {
  const ProjectorResponse response = Gamma(2.2);
  for (const HarmonicCase& c : {HarmonicCase{3, 0.29},
                                HarmonicCase{4, 10.6e-3},
                                HarmonicCase{5, 1.3e-3},
                                HarmonicCase{6, 0.30e-3},
                                HarmonicCase{8, 0.04e-3}}) {
    const std::vector<double> shifts = EqualPhaseShifts(c.n);
    const WrappedPhase raw = ComputeWrappedPhase(OnePeriod(c.n, response), shifts);
    const std::vector<double> e = PhaseErrors(raw);
    const double peak = PeakAbs(e);
    const PhaseCorrectionLut lut(response, shifts);
    // Post-correction of the measured phase.
    WrappedPhase corrected = raw;
    corrected.phase = raw.phase.clone();
    CorrectPhase(lut, &corrected);
    const double post = PeakAbs(PhaseErrors(corrected));
    // Pre-distorted (float) patterns: the projector shows r⁻¹(v).
    const WrappedPhase pre = ComputeWrappedPhase(
        OnePeriod(c.n, response, [&](double v) { return InvertResponse(response, v); }), shifts);
    const double pre_peak = PeakAbs(PhaseErrors(pre));
    std::cout << "N=" << c.n << ": peak " << peak << " rad (table " << c.table_rad << ", lut "
              << lut.peak_error_rad() << "), ripple harmonic " << DominantHarmonic(e)
              << ", post-corrected " << post << ", pre-distorted " << pre_peak << "\n";
    EXPECT_NEAR(peak / c.table_rad, 1.0, 0.10) << c.n;
    EXPECT_NEAR(lut.peak_error_rad() / c.table_rad, 1.0, 0.10) << c.n;
    EXPECT_EQ(DominantHarmonic(e), c.n) << c.n;
    EXPECT_LE(post, 0.1 * peak) << c.n;
    EXPECT_LE(pre_peak, 0.1 * peak) << c.n;
  }
}

TEST(GammaTest, ResponseAppliesAndInverts) {
  ProjectorResponse lut;
  for (int i = 0; i <= 16; ++i) lut.lut.push_back(std::pow(i / 16.0, 2.0));
  for (const ProjectorResponse& r : {Gamma(2.2), lut}) {
    for (double v = 0.0; v <= 1.0; v += 0.01) {
      EXPECT_NEAR(InvertResponse(r, ApplyResponse(r, v)), v, 1e-9);
    }
  }
  EXPECT_NEAR(ApplyResponse(lut, 0.5), 0.25, 1e-12);
  EXPECT_NEAR(ApplyResponse(Gamma(2.2), 0.5), std::pow(0.5, 2.2), 1e-15);
  cv::Mat_<float> pattern(1, 3);
  pattern << 0.0f, 0.25f, 1.0f;
  const cv::Mat_<float> pre = PreDistortPattern(pattern, Gamma(2.0));
  EXPECT_NEAR(pre(0, 1), 0.5f, 1e-5);
  std::string why;
  EXPECT_FALSE(IsValidResponse(Gamma(0.0), &why));
  EXPECT_NE(why.find("gamma = 0"), std::string::npos);
  ProjectorResponse bad;
  bad.lut = {0.0, 0.6, 0.5, 1.0};
  EXPECT_THROW_MSG(ApplyResponse(bad, 0.3), InvalidArgumentError, "lut[2] = 0.5 < lut[1]");
  bad.lut = {0.1, 1.0};
  EXPECT_THROW_MSG(InvertResponse(bad, 0.3), InvalidArgumentError, "expected 0 to 1");
}

// Flat captures of a target with per-pixel ambient a and gain g, gamma 2.2, σ = 1 DN, 8-bit.
TEST(GammaTest, CalibratesFromFlatLevels) {
  auto rng = testing::TestRng();
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<double> levels;
  for (int j = 0; j <= 16; ++j) levels.push_back(j / 16.0);
  std::vector<cv::Mat> frames;
  for (double v : levels) {
    cv::Mat_<uint8_t> f(64, 80);
    for (int y = 0; y < f.rows; ++y) {
      for (int x = 0; x < f.cols; ++x) {
        const double a = 10 + 0.1 * x, g = 180 + 0.3 * y;
        f(y, x) = cv::saturate_cast<uint8_t>(a + g * std::pow(v, 2.2) + noise(rng));
      }
    }
    frames.push_back(f);
  }
  ResponseCalibrationOptions options;
  options.stride = 1;
  const ResponseCalibration c = CalibrateProjectorResponse(frames, levels, options);
  std::cout << "flat levels: gamma " << c.gamma << ", rms " << c.rms_residual << ", gamma rms "
            << c.gamma_rms_residual << ", " << c.pixels << " pixels\n";
  // Medians over 5120 pixels: σ ≈ 1.25·1/190/sqrt(5120) = 1e-4 per level; γ to ~0.5 %.
  EXPECT_NEAR(c.gamma, 2.2, 0.02);
  ASSERT_EQ(c.response.lut.size(), 33u);
  double worst = 0;
  for (int i = 0; i < 33; ++i) {
    worst = std::max(worst, std::abs(c.response.lut[i] - std::pow(i / 32.0, 2.2)));
  }
  EXPECT_LT(worst, 0.005);  // cubic between 17 levels of a smooth curve, plus the noise
  EXPECT_TRUE(IsValidResponse(c.response, nullptr));
  EXPECT_THROW_MSG(
      CalibrateProjectorResponse(std::span(frames).first(3), std::span(levels).first(3), options),
      InvalidArgumentError,
      "levels must include 0 and 1");
  EXPECT_THROW_MSG(CalibrateProjectorResponse(frames, std::span(levels).first(4), options),
                   InvalidArgumentError,
                   "4 levels for 17 frames");
}

TEST(GammaTest, CalibratesFromPhaseShiftedFringes) {
  auto rng = testing::TestRng();
  std::normal_distribution<double> noise(0.0, 1.0);
  const int n = 12;
  const std::vector<double> shifts = EqualPhaseShifts(n);
  std::vector<cv::Mat> frames;
  for (int k = 0; k < n; ++k) {
    cv::Mat_<uint8_t> f(64, 160);
    for (int y = 0; y < f.rows; ++y) {
      for (int x = 0; x < f.cols; ++x) {
        const double v = 0.5 + 0.5 * std::cos(2 * kPi * x / 20.0 + 0.01 * y + shifts[k]);
        f(y, x) = cv::saturate_cast<uint8_t>(12 + (200 - 0.2 * y) * std::pow(v, 2.2) + noise(rng));
      }
    }
    frames.push_back(f);
  }
  ResponseCalibrationOptions options;
  options.stride = 2;
  const ResponseCalibration c = CalibrateProjectorResponseFromFringes(frames, shifts, options);
  std::cout << "fringes: gamma " << c.gamma << ", rms " << c.rms_residual << ", " << c.pixels
            << " pixels\n";
  EXPECT_NEAR(c.gamma, 2.2, 0.02);
  double worst = 0;
  for (int i = 0; i < 33; ++i) {
    worst = std::max(worst, std::abs(c.response.lut[i] - std::pow(i / 32.0, 2.2)));
  }
  EXPECT_LT(worst, 0.01);
  EXPECT_THROW_MSG(
      CalibrateProjectorResponseFromFringes(std::span(frames).first(4), std::span(shifts).first(4)),
      InvalidArgumentError,
      "4 frames, expected at least 8");
}

TEST(GammaTest, CorrectionLutRejectsBadInput) {
  EXPECT_THROW_MSG(PhaseCorrectionLut(Gamma(2.2), EqualPhaseShifts(4), 8),
                   InvalidArgumentError,
                   "size = 8, expected >= 16");
  EXPECT_THROW_MSG(PhaseCorrectionLut(Gamma(2.2), std::vector<double>{0, 1}),
                   InvalidArgumentError,
                   "2 shifts, expected at least 3");
  EXPECT_THROW_MSG(PhaseCorrectionLut(Gamma(-1), EqualPhaseShifts(4)),
                   InvalidArgumentError,
                   "response: gamma = -1");
}

}  // namespace
}  // namespace fringe
