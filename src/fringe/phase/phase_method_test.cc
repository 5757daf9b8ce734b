// Closed forms, ratio-3, 2+1 and the dispatch: exactness, the noise law and the detuning law
// (DESIGN.md §4), and bad input.
#include "fringe/phase/phase_method.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/phase/phase_test_util.h"

#include <cmath>
#include <numbers>

namespace fringe {
namespace {

using testing::MakeFrames;
using testing::PhaseError;
using testing::PhaseErrorStats;

constexpr double kPi = std::numbers::pi;
constexpr int kRows = 96, kCols = 128;
// Noise-free float fringes: float32 sums and FastAtan2 (< 1e-6 rad) bound the error; 2e-5 rad
// leaves room for the rounding of B·cos at B = 100 (float ulp 8e-6 relative).
constexpr double kExact = 2e-5;

std::vector<double> Steps(int n, double step, double s0) {
  std::vector<double> s(n);
  for (int k = 0; k < n; ++k) s[k] = s0 + step * k;
  return s;
}

TEST(PhaseMethodTest, NamesRoundTrip) {
  for (PhaseMethod m : AllPhaseMethods()) EXPECT_EQ(ParsePhaseMethod(ToString(m)), m);
  EXPECT_STREQ(ToString(PhaseMethod::kHariharan5), "hariharan-5");
  EXPECT_STREQ(ToString(PhaseMethod::kTwoPlusOne), "2+1");
  EXPECT_THROW_MSG(ParsePhaseMethod("5-step"),
                   InvalidArgumentError,
                   "unknown phase method \"5-step\" (expected one of auto, least-squares");
}

struct ClosedCase {
  PhaseMethod method;
  int frames;
  double step;
};

TEST(PhaseMethodTest, ClosedFormsAreExactForAnyStartShift) {
  auto rng = testing::TestRng();
  for (const ClosedCase& c : {ClosedCase{PhaseMethod::kThreeStep, 3, 2 * kPi / 3},
                              ClosedCase{PhaseMethod::kFourStep, 4, kPi / 2},
                              ClosedCase{PhaseMethod::kHariharan5, 5, kPi / 2},
                              ClosedCase{PhaseMethod::kSixStep, 6, kPi / 3},
                              ClosedCase{PhaseMethod::kSevenStep, 7, kPi / 2}}) {
    for (double s0 : {0.0, 0.4, -2.0}) {
      const std::vector<double> shifts = Steps(c.frames, c.step, s0);
      const auto frames = MakeFrames(kRows, kCols, shifts, 120, 100, 0, &rng);
      WrappedPhase out;
      ComputeClosedFormPhase(frames, shifts, c.method, {}, &out);
      const PhaseErrorStats e = PhaseError(out);
      EXPECT_EQ(e.pixels, kRows * kCols) << ToString(c.method);
      EXPECT_LT(e.max, kExact) << ToString(c.method) << " s0 " << s0;
      EXPECT_NEAR(out.modulation(10, 10), 100.0, 1e-3) << ToString(c.method);
      EXPECT_NEAR(out.offset(10, 10), 120.0, 1e-3) << ToString(c.method);
    }
  }
}

TEST(PhaseMethodTest, RatioWithTableMatchesArctangentAndWithoutItHasHuangsError) {
  auto rng = testing::TestRng();
  const std::vector<double> shifts = Steps(3, 2 * kPi / 3, 0.3);
  const auto frames = MakeFrames(kRows, kCols, shifts, 120, 100, 0, &rng);
  WrappedPhase out;
  ComputeRatioPhase(frames, shifts, {}, 4096, &out);
  const PhaseErrorStats compensated = PhaseError(out);
  ComputeRatioPhase(frames, shifts, {}, 0, &out);
  const PhaseErrorStats linear = PhaseError(out);
  std::cout << "ratio-3 max error: table " << compensated.max << " rad, none " << linear.max
            << " rad\n";
  EXPECT_EQ(compensated.pixels, kRows * kCols);
  // Table of 4096: linear interpolation of e(r) (|e''| <= 0.5) errs < 0.5/8/4095² ≈ 4e-9;
  // float rounding of r dominates.
  EXPECT_LT(compensated.max, 1e-5);
  // Uncompensated: max |θ(r) − π/3·r| = 0.0195 rad (from θ(r) = π/6 + atan((2r − 1)/√3)).
  EXPECT_NEAR(linear.max, 0.0195, 0.0005);
}

TEST(PhaseMethodTest, TwoPlusOneIsExactWithAFlatAtTheMeanLevel) {
  auto rng = testing::TestRng();
  const std::vector<double> shifts = {0.2, 0.2 + kPi / 2};
  auto frames = MakeFrames(kRows, kCols, shifts, 120, 100, 0, &rng);
  frames.push_back(cv::Mat(kRows, kCols, CV_32FC1, cv::Scalar(120.0)));
  WrappedPhase out;
  ComputeTwoPlusOnePhase(frames, shifts, {}, 1.0, &out);
  EXPECT_LT(PhaseError(out).max, kExact);
  // A flat at level 1 with no ambient light is 2A: scale 0.5.
  frames[2] = cv::Mat(kRows, kCols, CV_32FC1, cv::Scalar(240.0));
  ComputeTwoPlusOnePhase(frames, shifts, {}, 0.5, &out);
  EXPECT_LT(PhaseError(out).max, kExact);
  EXPECT_NEAR(out.modulation(5, 5), 100.0, 1e-3);
  EXPECT_THROW_MSG(ComputeTwoPlusOnePhase(frames, std::vector<double>{0.0, kPi}, {}, 1.0, &out),
                   InvalidArgumentError,
                   "nearly) equal mod π");
}

// Noise law: σ_φ = sqrt(2/N)·σ_I/B. 128×192 pixels: the sample std has a relative spread of
// 1/sqrt(2·24576) = 0.45 %, so ±5 % is > 10 standard errors; the law itself is first order
// in σ_I/B = 0.02 (second-order terms ~ (σ/B)² = 4e-4).
TEST(PhaseMethodTest, NoiseLawHoldsWithinFivePercent) {
  auto rng = testing::TestRng();
  const double sigma = 1.0, b = 50.0;
  struct Case {
    int n;
    PhaseMethod method;
  };
  for (const Case& c : {Case{3, PhaseMethod::kLeastSquares},
                        Case{3, PhaseMethod::kThreeStep},
                        Case{3, PhaseMethod::kRatio3},
                        Case{4, PhaseMethod::kLeastSquares},
                        Case{4, PhaseMethod::kFourStep},
                        Case{5, PhaseMethod::kLeastSquares},
                        Case{8, PhaseMethod::kLeastSquares},
                        Case{12, PhaseMethod::kLeastSquares}}) {
    const std::vector<double> shifts = EqualPhaseShifts(c.n);
    const auto frames = MakeFrames(128, 192, shifts, 100, b, sigma, &rng);
    PhaseMethodOptions options;
    options.method = c.method;
    const PhaseRetrieval r = RetrievePhase(frames, shifts, options);
    const PhaseErrorStats e = PhaseError(r.phase);
    const double law = PhaseNoiseSigma(c.n, sigma, b);
    std::cout << "N=" << c.n << " " << ToString(c.method) << ": std " << e.std << " law " << law
              << " ratio " << e.std / law << "\n";
    EXPECT_NEAR(e.std / law, 1.0, 0.05) << c.n << " " << ToString(c.method);
  }
}

// Detuning law: shifts s_k = k·(2π/N + Δ) read as 2πk/N give a 2f ripple of amplitude
// Δ/(2 sin(2π/N)) for least squares; Schwider–Hariharan's is ≈ Δ²/4, the 7-frame window's
// is of higher order still. Noise-free; the ripple is half the peak-to-peak error.
TEST(PhaseMethodTest, DetuningLaw) {
  auto rng = testing::TestRng();
  const double delta = 0.02;
  auto ripple = [&](const std::vector<double>& actual,
                    const std::vector<double>& nominal,
                    PhaseMethod method) {
    const auto frames = MakeFrames(kRows, kCols, actual, 120, 100, 0, &rng);
    PhaseMethodOptions options;
    options.method = method;
    const PhaseRetrieval r = RetrievePhase(frames, nominal, options);
    double lo = 1e9, hi = -1e9;
    for (int y = 0; y < kRows; ++y) {
      for (int x = 0; x < kCols; ++x) {
        const double e =
            std::remainder(r.phase.phase(y, x) - testing::SceneTruePhase(y, x, kCols), 2 * kPi);
        lo = std::min(lo, e);
        hi = std::max(hi, e);
      }
    }
    return 0.5 * (hi - lo);
  };
  for (int n : {3, 4, 5, 6, 8}) {
    const double amplitude = ripple(
        Steps(n, 2 * kPi / n + delta, 0.0), Steps(n, 2 * kPi / n, 0.0), PhaseMethod::kLeastSquares);
    const double law = delta / (2 * std::sin(2 * kPi / n));
    std::cout << "detuning N=" << n << ": ripple " << amplitude << " law " << law << "\n";
    // The law is first order in Δ: the Δ² term is ~Δ·law = 2 % of it (1 % measured).
    EXPECT_NEAR(amplitude / law, 1.0, 0.03) << n;
  }
  // Schwider–Hariharan (centred frames, as the algorithm is derived).
  std::vector<double> actual(5), nominal(5);
  for (int k = 0; k < 5; ++k) {
    actual[k] = (k - 2) * (kPi / 2 + delta);
    nominal[k] = (k - 2) * kPi / 2;
  }
  const double hariharan = ripple(actual, nominal, PhaseMethod::kHariharan5);
  std::cout << "detuning hariharan-5: ripple " << hariharan << " law " << delta * delta / 4 << "\n";
  // Δ²/4 = 1e-4 rad; float evaluation adds < 2e-6.
  EXPECT_NEAR(hariharan / (delta * delta / 4), 1.0, 0.05);
  std::vector<double> actual7(7), nominal7(7);
  for (int k = 0; k < 7; ++k) {
    actual7[k] = (k - 3) * (kPi / 2 + delta);
    nominal7[k] = (k - 3) * kPi / 2;
  }
  const double seven = ripple(actual7, nominal7, PhaseMethod::kSevenStep);
  std::cout << "detuning 7-step: ripple " << seven << "\n";
  EXPECT_LT(seven, 0.1 * delta * delta / 4);  // 1e-8 in double; float rounding ~1e-6
}

TEST(PhaseMethodTest, AutoPicksClosedFormsUnknownAndLeastSquares) {
  EXPECT_EQ(ChoosePhaseMethod(Steps(3, 2 * kPi / 3, 1.0), 1e-6, true), PhaseMethod::kThreeStep);
  EXPECT_EQ(ChoosePhaseMethod(Steps(4, kPi / 2, 0.0), 1e-6, false), PhaseMethod::kFourStep);
  // With saturation handling on, least squares re-solves saturated pixels: it stays.
  EXPECT_EQ(ChoosePhaseMethod(Steps(4, kPi / 2, 0.0), 1e-6, true), PhaseMethod::kLeastSquares);
  EXPECT_EQ(ChoosePhaseMethod(Steps(5, kPi / 2, 0.0), 1e-6, false), PhaseMethod::kHariharan5);
  EXPECT_EQ(ChoosePhaseMethod(Steps(7, kPi / 2, 0.0), 1e-6, false), PhaseMethod::kSevenStep);
  EXPECT_EQ(ChoosePhaseMethod(Steps(5, 2 * kPi / 5, 0.0), 1e-6, false), PhaseMethod::kLeastSquares);
  EXPECT_EQ(ChoosePhaseMethod(Steps(4, kPi / 2 + 0.01, 0.0), 1e-6, false),
            PhaseMethod::kLeastSquares);
  const std::vector<double> unknown(4, kUnknownShift);
  EXPECT_EQ(ChoosePhaseMethod(unknown, 1e-6, false), PhaseMethod::kAia);
  EXPECT_THROW_MSG(ChoosePhaseMethod(std::vector<double>{0.0, kUnknownShift, 1.0}, 1e-6, false),
                   InvalidArgumentError,
                   "1 of 3 shifts unknown");

  auto rng = testing::TestRng();
  const auto frames = MakeFrames(kRows, kCols, Steps(3, 2 * kPi / 3, 0.0), 120, 100, 0, &rng);
  const PhaseRetrieval r = RetrievePhase(frames, Steps(3, 2 * kPi / 3, 0.0));
  EXPECT_EQ(r.method, PhaseMethod::kThreeStep);
  EXPECT_LT(PhaseError(r.phase).max, kExact);
  EXPECT_NE(r.message.find("3-step"), std::string::npos);
}

TEST(PhaseMethodTest, SaturatedPixelsAreInvalidInClosedForms) {
  auto rng = testing::TestRng();
  const std::vector<double> shifts = Steps(4, kPi / 2, 0.0);
  auto frames = MakeFrames(8, 8, shifts, 120, 100, 0, &rng);
  std::vector<cv::Mat> bytes;
  for (const cv::Mat& f : frames) {
    cv::Mat b;
    f.convertTo(b, CV_8U);
    bytes.push_back(b);
  }
  bytes[1].at<uint8_t>(3, 3) = 255;
  WrappedPhase out;
  ComputeClosedFormPhase(bytes, shifts, PhaseMethod::kFourStep, {}, &out);
  EXPECT_EQ(out.valid(3, 3), 0);
  EXPECT_TRUE(std::isnan(out.phase(3, 3)));
  EXPECT_EQ(out.valid(3, 4), 1);
}

TEST(PhaseMethodTest, BadInputIsNamed) {
  auto rng = testing::TestRng();
  const std::vector<double> shifts = Steps(4, kPi / 2, 0.0);
  const auto frames = MakeFrames(8, 8, shifts, 120, 100, 0, &rng);
  WrappedPhase out;
  EXPECT_THROW_MSG(
      ComputeClosedFormPhase(frames, Steps(4, 1.5, 0.0), PhaseMethod::kFourStep, {}, &out),
      InvalidArgumentError,
      "4-step: shift 1 = 1.5 rad, expected 1.5708");
  EXPECT_THROW_MSG(ComputeClosedFormPhase(frames, shifts, PhaseMethod::kThreeStep, {}, &out),
                   InvalidArgumentError,
                   "3-step: 4 frames, expected 3");
  EXPECT_THROW_MSG(ComputeClosedFormPhase(frames, shifts, PhaseMethod::kCarre, {}, &out),
                   InvalidArgumentError,
                   "carre is not a closed-form N-step method");
  std::vector<cv::Mat> mixed = frames;
  mixed[2] = cv::Mat(8, 9, CV_32FC1, cv::Scalar(0));
  EXPECT_THROW_MSG(
      RetrievePhase(mixed, shifts), InvalidArgumentError, "frame 2: size 9x8, expected 8x8");
  PhaseMethodOptions bad;
  bad.ratio_lut_size = 1;
  EXPECT_THROW_MSG(
      RetrievePhase(frames, shifts, bad), InvalidArgumentError, "options: ratio_lut_size = 1");
  PhaseMethodOptions ratio;
  ratio.method = PhaseMethod::kRatio3;
  EXPECT_THROW_MSG(RetrievePhase(frames, shifts, ratio), InvalidArgumentError, "ratio-3");
  PhaseMethodOptions two;
  two.method = PhaseMethod::kTwoPlusOne;
  EXPECT_THROW_MSG(
      RetrievePhase(frames, shifts, two), InvalidArgumentError, "2+1: 4 frames, expected 3");
}

// ---- Every row of the method table ---------------------------------------------------------

// Noise-free frames for one row, as its descriptor says: min_frames fringe frames (4 for the
// shift estimators) at the row's shift pattern, then its extra image.
struct RowInput {
  std::vector<cv::Mat> frames;
  std::vector<double> shifts;
};

RowInput MakeRowInput(const PhaseMethodInfo& m, std::mt19937_64* rng) {
  const int n = m.estimates_shifts ? std::max(m.min_frames, 4) : m.min_frames;
  RowInput in;
  std::vector<double> actual;
  for (int k = 0; k < n; ++k) {
    actual.push_back(m.step_rad > 0.0                    ? 0.3 + k * m.step_rad
                     : m.estimates_shifts                ? k * 1.3
                     : m.extra != PhaseExtraImage::kNone ? k * kPi / 2
                                                         : 2 * kPi * k / n);
  }
  in.frames = MakeFrames(kRows, kCols, actual, 120, 100, 0, rng);
  in.shifts = m.estimates_shifts ? std::vector<double>(n, kUnknownShift) : actual;
  if (m.extra == PhaseExtraImage::kMeanFlat) {
    in.frames.push_back(cv::Mat(kRows, kCols, CV_32FC1, cv::Scalar(120.0)));
    in.shifts.push_back(0.0);
  } else if (m.extra == PhaseExtraImage::kOrthogonalPartner) {
    // The same frequency along the other axis, same A and B.
    cv::Mat_<float> y_fringes(kRows, kCols);
    for (int y = 0; y < kRows; ++y) {
      for (int x = 0; x < kCols; ++x)
        y_fringes(y, x) = 120 + 100 * std::cos(2 * kPi * 16 * y / kCols);
    }
    in.frames.push_back(y_fringes);
  }
  if (!m.uses_shifts) in.shifts.clear();
  return in;
}

// Every method retrieves the closed-form fringes through RetrievePhase as its row describes
// them. Tolerances: kExact for the direct methods (float sums, FastAtan2); 1e-3 rad for the
// shift estimators (their shift estimates converge to ~1e-5 rad on noise-free frames, which
// the phase inherits); FTP: rms 0.01 rad 16 px from the border (the Tukey taper and the
// filter's attenuation of the bump's spectrum, as in fourier_test).
TEST(PhaseMethodTableTest, EveryRowRetrievesAnalyticFringes) {
  auto rng = testing::TestRng();
  ASSERT_EQ(PhaseMethods().size(), AllPhaseMethods().size());
  EXPECT_EQ(PhaseMethods().front().method, PhaseMethod::kAuto);
  for (const PhaseMethodInfo& m : PhaseMethods()) {
    SCOPED_TRACE(m.name);
    EXPECT_EQ(ParsePhaseMethod(m.name), m.method);
    EXPECT_EQ(&GetPhaseMethodInfo(m.method), &m);
    EXPECT_GT(std::string(m.summary).size(), 10u);
    EXPECT_GE(m.min_frames, 1);
    EXPECT_TRUE(m.max_frames == 0 || m.max_frames >= m.min_frames);
    if (m.method == PhaseMethod::kAuto) {
      EXPECT_EQ(m.retrieve, nullptr);
      continue;
    }
    ASSERT_NE(m.retrieve, nullptr);
    const RowInput in = MakeRowInput(m, &rng);
    PhaseMethodOptions options;
    options.method = m.method;
    const PhaseRetrieval r = RetrievePhase(in.frames, in.shifts, options);
    EXPECT_EQ(r.method, m.method);
    EXPECT_EQ(r.message.rfind(m.name, 0), 0u) << r.message;
    if (!m.uses_shifts) {
      const PhaseErrorStats e = PhaseError(r.phase, 16);
      EXPECT_LT(e.rms, 0.01);
    } else {
      const PhaseErrorStats e = PhaseError(r.phase);
      EXPECT_EQ(e.pixels, kRows * kCols);
      EXPECT_LT(e.max, m.estimates_shifts ? 1e-3 : kExact);
      EXPECT_NEAR(r.phase.modulation(10, 10), 100.0, m.estimates_shifts ? 0.1 : 1e-3);
    }
    // One frame fewer than the row needs is refused, naming the method.
    const int fringe_frames = m.estimates_shifts ? std::max(m.min_frames, 4) : m.min_frames;
    const int drop = fringe_frames - m.min_frames + 1;
    std::vector<cv::Mat> short_frames = in.frames;
    short_frames.erase(short_frames.begin(), short_frames.begin() + drop);
    std::vector<double> short_shifts = in.shifts;
    if (!short_shifts.empty()) {
      short_shifts.erase(short_shifts.begin(), short_shifts.begin() + drop);
    }
    EXPECT_THROW(RetrievePhase(short_frames, short_shifts, options), InvalidArgumentError);
  }
}

// The 6-step closed form (s0 + k·60°): exact, the noise law σ = sqrt(2/6)·σ_I/B, and auto picks
// it for six 60° steps when saturation is not checked (float frames).
TEST(PhaseMethodTest, SixStepIsExactAndHoldsTheNoiseLaw) {
  auto rng = testing::TestRng();
  const std::vector<double> shifts = Steps(6, kPi / 3, -0.7);
  WrappedPhase out;
  ComputeClosedFormPhase(
      MakeFrames(kRows, kCols, shifts, 120, 100, 0, &rng), shifts, PhaseMethod::kSixStep, {}, &out);
  EXPECT_LT(PhaseError(out).max, kExact);
  EXPECT_NEAR(out.offset(3, 3), 120.0, 1e-3);
  EXPECT_EQ(ChoosePhaseMethod(shifts, 1e-6, false), PhaseMethod::kSixStep);
  EXPECT_EQ(ChoosePhaseMethod(shifts, 1e-6, true), PhaseMethod::kLeastSquares);
  // Same sample-spread argument as NoiseLawHoldsWithinFivePercent.
  const double sigma = 1.0, b = 50.0;
  const auto noisy = MakeFrames(128, 192, shifts, 100, b, sigma, &rng);
  ComputeClosedFormPhase(noisy, shifts, PhaseMethod::kSixStep, {}, &out);
  EXPECT_NEAR(PhaseError(out).std / PhaseNoiseSigma(6, sigma, b), 1.0, 0.05);
  // Second and third harmonics (a gamma-like distortion) cancel, as for least squares at N = 6.
  const auto distorted = MakeFrames(kRows, kCols, shifts, 120, 100, 0, &rng, [](double c) {
    return c + 0.1 * c * c + 0.05 * c * c * c;
  });
  ComputeClosedFormPhase(distorted, shifts, PhaseMethod::kSixStep, {}, &out);
  EXPECT_LT(PhaseError(out).max, kExact);
}

}  // namespace
}  // namespace fringe
