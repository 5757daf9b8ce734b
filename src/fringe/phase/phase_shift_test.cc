#include "fringe/phase/phase_shift.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/phase/fast_atan2.h"

#include <Eigen/Dense>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

namespace fringe {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

// Width 300 spans two 256-pixel blocks of the kernel with a partial one; 70 rows give
// several parallel row ranges.
constexpr int kCols = 300;
constexpr int kRows = 70;

// Phase error on noise-free float fringes. FastAtan2 contributes at most 1e-6 rad; the
// float rounding of the samples and of the N-term sums adds at most about
// N·2^-24·Σ_k|m_k|·max I / B ≈ 12·6e-8·2·200/80 = 4e-6 rad in the worst case for
// these fringes (A = 120, B = 80, N <= 12; Σ_k|m_k| <= 2 for the a and b rows). Observed
// maxima are below 1.5e-6.
constexpr double kExactPhaseTolerance = 5e-6;
// Modulation and offset on the same fringes: the same float rounding, in grey levels.
constexpr double kExactIntensityTolerance = 4e-4;

// a wrapped into [−π, π).
double WrapAngle(double a) { return a - 2 * kPi * std::floor((a + kPi) / (2 * kPi)); }
double PhaseError(double estimate, double truth) { return std::abs(WrapAngle(estimate - truth)); }

// A smooth test phase that sweeps several times through the full circle.
double TruePhase(int x, int y) {
  return WrapAngle(0.071 * x + 0.043 * y + 0.4 * std::sin(0.05 * y));
}

// Frames I_k = A + B cos(phi + s_k) (+ noise) of the given depth; integer depths are rounded
// and clipped to their range, float frames are clipped at `float_clip` (when > 0). Noise
// needs `rng`.
struct Scene {
  int rows = kRows;
  int cols = kCols;
  std::function<double(int, int)> offset = [](int, int) { return 120.0; };
  std::function<double(int, int)> modulation = [](int, int) { return 80.0; };
  std::function<double(int, int)> phase = TruePhase;
  double noise_sigma = 0.0;
  double float_clip = 0.0;
};

double Sample(const Scene& scene, int x, int y, double shift) {
  return scene.offset(x, y) + scene.modulation(x, y) * std::cos(scene.phase(x, y) + shift);
}

std::vector<cv::Mat> MakeFrames(const Scene& scene,
                                const std::vector<double>& shifts,
                                int depth,
                                std::mt19937_64* rng = nullptr) {
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<cv::Mat> frames;
  for (double shift : shifts) {
    cv::Mat frame(scene.rows, scene.cols, CV_MAKETYPE(depth, 1));
    for (int y = 0; y < scene.rows; ++y) {
      for (int x = 0; x < scene.cols; ++x) {
        double v = Sample(scene, x, y, shift);
        if (scene.noise_sigma > 0 && rng != nullptr) v += scene.noise_sigma * noise(*rng);
        if (depth == CV_8U) {
          frame.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(v);
        } else if (depth == CV_16U) {
          frame.at<uint16_t>(y, x) = cv::saturate_cast<uint16_t>(v);
        } else {
          if (scene.float_clip > 0) v = std::min(v, scene.float_clip);
          frame.at<float>(y, x) = static_cast<float>(v);
        }
      }
    }
    frames.push_back(frame);
  }
  return frames;
}

// Double-precision reference: least squares on the samples with keep[k], and the reciprocal
// (Frobenius) condition number of that design matrix.
struct Reference {
  double phase = kNan;
  double modulation = 0;
  double offset = 0;
  double rcond = 0;
};
Reference SolveReference(const std::vector<double>& values,
                         const std::vector<double>& shifts,
                         const std::vector<bool>& keep) {
  int kept = 0;
  for (bool k : keep) kept += k;
  Reference ref;
  if (kept < 3) return ref;
  // Normal equations in double; σ² of the design matrix are the normal matrix's eigenvalues.
  Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  for (size_t k = 0; k < values.size(); ++k) {
    if (!keep[k]) continue;
    const Eigen::Vector3d x(1.0, std::cos(shifts[k]), -std::sin(shifts[k]));
    normal += x * x.transpose();
    rhs += x * values[k];
  }
  // Reciprocal Frobenius condition number 1/sqrt(tr(N)·tr(N⁻¹)), as the options define it.
  ref.rcond = 1.0 / std::sqrt(normal.trace() * normal.inverse().trace());
  const Eigen::Vector3d p = normal.ldlt().solve(rhs);
  ref.offset = p(0);
  ref.modulation = std::hypot(p(1), p(2));
  ref.phase = std::atan2(p(2), p(1));
  return ref;
}

struct Stats {
  double max = 0;
  double sum_sq = 0;
  long count = 0;
  void Add(double e) {
    max = std::max(max, e);
    sum_sq += e * e;
    ++count;
  }
  double Rms() const { return count ? std::sqrt(sum_sq / count) : 0.0; }
};

// Max and RMS phase error against the scene over the valid mask; expects every pixel valid.
Stats CheckExact(const Scene& scene, const WrappedPhase& out, double phase_tolerance) {
  Stats stats;
  for (int y = 0; y < scene.rows; ++y) {
    for (int x = 0; x < scene.cols; ++x) {
      EXPECT_EQ(out.valid(y, x), 1) << "x " << x << " y " << y;
      const double e = PhaseError(out.phase(y, x), scene.phase(x, y));
      stats.Add(e);
      EXPECT_LE(e, phase_tolerance) << "x " << x << " y " << y;
      EXPECT_NEAR(out.modulation(y, x), scene.modulation(x, y), kExactIntensityTolerance);
      EXPECT_NEAR(out.offset(y, x), scene.offset(x, y), kExactIntensityTolerance);
      if (::testing::Test::HasFailure()) return stats;
    }
  }
  return stats;
}

TEST(PhaseShiftTest, ExactRecoveryEqualSteps) {
  const Scene scene;
  for (int steps : {3, 4, 5, 8, 12}) {
    const std::vector<double> shifts = EqualPhaseShifts(steps);
    const WrappedPhase out = ComputeWrappedPhase(MakeFrames(scene, shifts, CV_32F), shifts);
    ASSERT_EQ(out.phase.size(), cv::Size(kCols, kRows));
    const Stats stats = CheckExact(scene, out, kExactPhaseTolerance);
    EXPECT_EQ(cv::countNonZero(out.samples != steps), 0);
    std::printf("N=%2d equal steps: phase error max %.2e rad, RMS %.2e rad\n",
                steps,
                stats.max,
                stats.Rms());
  }
}

TEST(PhaseShiftTest, ExactRecoveryNonUniformKnownShifts) {
  const Scene scene;
  const std::vector<std::vector<double>> sets = {
      {0.1, 1.3, 2.0},            // 3 unequal steps
      {0.0, 0.4, 1.9, 2.5, 4.1},  // 5 irregular
      {-3.0, 7.0, 0.5, 2.2},      // beyond [0, 2pi), unsorted
      {0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0},
  };
  for (const std::vector<double>& shifts : sets) {
    const WrappedPhase out = ComputeWrappedPhase(MakeFrames(scene, shifts, CV_32F), shifts);
    const Stats stats = CheckExact(scene, out, kExactPhaseTolerance);
    std::printf("N=%zu non-uniform: phase error max %.2e rad, RMS %.2e rad\n",
                shifts.size(),
                stats.max,
                stats.Rms());
  }
  // Random shift sets; the tolerance scales with the set's noise gain (a poorly spread set
  // amplifies the float rounding the way it amplifies noise).
  std::mt19937_64 rng = testing::TestRng();
  std::uniform_real_distribution<double> angle(-kPi, kPi);
  for (int trial = 0; trial < 10; ++trial) {
    std::vector<double> shifts(3 + trial % 6);
    for (double& s : shifts) s = angle(rng);
    const Reference ref = SolveReference(
        std::vector<double>(shifts.size(), 0.0), shifts, std::vector<bool>(shifts.size(), true));
    if (ref.rcond < 0.05) continue;  // badly spread draw
    const WrappedPhase out = ComputeWrappedPhase(MakeFrames(scene, shifts, CV_32F), shifts);
    CheckExact(scene, out, kExactPhaseTolerance * 0.3 / ref.rcond + kFastAtan2MaxError);
  }
}

TEST(PhaseShiftTest, NoiseLawMatchesSqrtTwoOverN) {
  // σ_φ = sqrt(2/N)·σ_I/B. With 256×256 = 65536 independent pixels the relative standard
  // error of a measured standard deviation is 1/sqrt(2·65536) = 0.28 %, so ±5 % is more than
  // 17 standard errors; the law is first order in σ_I/B and the neglected terms are
  // O(σ_φ²) ≈ 1e-3 relative here (σ_φ <= 0.03 rad). Float input: no quantisation noise.
  constexpr double kLawTolerance = 0.05;
  Scene scene;
  scene.rows = scene.cols = 256;
  scene.offset = [](int, int) { return 128.0; };
  scene.modulation = [](int, int) { return 60.0; };
  scene.noise_sigma = 1.5;
  std::mt19937_64 rng = testing::TestRng();
  for (int steps : {3, 4, 5, 8, 12}) {
    const std::vector<double> shifts = EqualPhaseShifts(steps);
    const WrappedPhase out = ComputeWrappedPhase(MakeFrames(scene, shifts, CV_32F, &rng), shifts);
    double sum = 0, sum_sq = 0;
    long n = 0;
    for (int y = 0; y < scene.rows; ++y) {
      for (int x = 0; x < scene.cols; ++x) {
        ASSERT_EQ(out.valid(y, x), 1);
        const double d = WrapAngle(out.phase(y, x) - scene.phase(x, y));
        sum += d;
        sum_sq += d * d;
        ++n;
      }
    }
    const double mean = sum / n;
    const double measured = std::sqrt(sum_sq / n - mean * mean);
    const double predicted = PhaseNoiseSigma(steps, scene.noise_sigma, 60.0);
    std::printf("N=%2d noise: measured %.5f rad, predicted %.5f rad, ratio %.4f\n",
                steps,
                measured,
                predicted,
                measured / predicted);
    EXPECT_NEAR(measured / predicted, 1.0, kLawTolerance) << "N " << steps;
    EXPECT_LE(std::abs(mean), 5 * predicted / std::sqrt(n)) << "unbiased, N " << steps;
  }
}

TEST(PhaseShiftTest, PhaseNoiseSigmaValuesAndErrors) {
  EXPECT_DOUBLE_EQ(PhaseNoiseSigma(4, 2.0, 100.0), std::sqrt(0.5) * 0.02);
  EXPECT_DOUBLE_EQ(PhaseNoiseSigma(8, 0.0, 10.0), 0.0);
  EXPECT_THROW_MSG(PhaseNoiseSigma(2, 1, 1), InvalidArgumentError, "steps = 2, expected >= 3");
  EXPECT_THROW_MSG(PhaseNoiseSigma(4, -1, 1), InvalidArgumentError, "sigma_intensity = -1");
  EXPECT_THROW_MSG(PhaseNoiseSigma(4, 1, 0),
                   InvalidArgumentError,
                   "modulation = 0, expected a finite value > 0");
  EXPECT_THROW_MSG(PhaseNoiseSigma(4, 1, kNan), InvalidArgumentError, "modulation = nan");
  EXPECT_THROW_MSG(EqualPhaseShifts(0), InvalidArgumentError, "steps = 0, expected >= 1");
}

// Clipped scene: the offset rises along x so that 0..N samples per pixel hit the ceiling
// (A − B > ceiling at the right edge: all clipped).
Scene ClippedScene(double ceiling) {
  Scene scene;
  scene.offset = [ceiling](int x, int) { return ceiling - 90.0 + 200.0 * x / kCols; };
  scene.modulation = [](int, int) { return 80.0; };
  scene.float_clip = ceiling;
  return scene;
}

TEST(PhaseShiftTest, SaturatedSamplesAreDroppedAndPhaseStaysExact) {
  const Scene scene = ClippedScene(255.0);
  PhaseShiftOptions options;
  options.saturation_level = 255.0f;  // float input: no automatic ceiling
  for (int steps : {4, 5, 8, 12}) {
    const std::vector<double> shifts = EqualPhaseShifts(steps);
    const std::vector<cv::Mat> frames = MakeFrames(scene, shifts, CV_32F);
    const WrappedPhase out = ComputeWrappedPhase(frames, shifts, options);
    PhaseShiftOptions no_saturation = options;
    no_saturation.saturation_level = 0.0f;
    const WrappedPhase naive = ComputeWrappedPhase(frames, shifts, no_saturation);
    Stats solved, naive_error;
    long unsolvable = 0;
    for (int y = 0; y < kRows; ++y) {
      for (int x = 0; x < kCols; ++x) {
        std::vector<double> values(steps);
        std::vector<bool> keep(steps);
        int clipped = 0;
        for (int k = 0; k < steps; ++k) {
          values[k] = frames[k].at<float>(y, x);
          keep[k] = values[k] < 255.0;
          clipped += !keep[k];
        }
        ASSERT_EQ(out.samples(y, x), steps - clipped) << "x " << x << " y " << y;
        const Reference ref = SolveReference(values, shifts, keep);
        if (steps - clipped >= 3 && ref.rcond >= options.min_reciprocal_condition) {
          ASSERT_EQ(out.valid(y, x), 1) << "x " << x << " y " << y << " clipped " << clipped;
          // Float rounding of the samples amplified by the subset's noise gain (about
          // 0.2/rcond, see the options; 0.3 for margin).
          const double tolerance = kFastAtan2MaxError + kExactPhaseTolerance * 0.3 / ref.rcond;
          const double e = PhaseError(out.phase(y, x), scene.phase(x, y));
          ASSERT_LE(e, tolerance) << "x " << x << " y " << y << " clipped " << clipped;
          solved.Add(e);
          ASSERT_NEAR(out.modulation(y, x), 80.0, 1e-2 * 0.3 / ref.rcond);
          if (clipped > 0) naive_error.Add(PhaseError(naive.phase(y, x), scene.phase(x, y)));
        } else {
          ++unsolvable;
          ASSERT_EQ(out.valid(y, x), 0) << "x " << x << " y " << y << " clipped " << clipped;
          ASSERT_TRUE(std::isnan(out.phase(y, x)));
          ASSERT_EQ(out.modulation(y, x), 0.0f);
          double mean = 0;
          for (double v : values) mean += v / steps;
          ASSERT_NEAR(out.offset(y, x), mean, 1e-3);
        }
      }
    }
    std::printf(
        "N=%2d clipped: %ld pixels solved, phase error max %.2e RMS %.2e rad; %ld unsolvable; "
        "without dropping: max %.3f rad\n",
        steps,
        solved.count,
        solved.max,
        solved.Rms(),
        unsolvable,
        naive_error.max);
    EXPECT_GT(naive_error.count, 1000) << "the scene must clip some solvable pixels";
    EXPECT_GT(unsolvable, 100) << "the scene must clip some pixels beyond repair";
    EXPECT_GT(naive_error.max, 0.05) << "clipping matters when samples are not dropped";
  }
}

TEST(PhaseShiftTest, IllConditionedSubsetAfterDroppingIsInvalid) {
  // Shifts {0, 0.05, 0.1, 2.1, 4.2} are fine together, but without the last two the three
  // left are nearly equal (reciprocal condition ~1e-3 < 0.01).
  const std::vector<double> shifts = {0.0, 0.05, 0.1, 2.1, 4.2};
  const Scene scene;  // samples 40..200
  std::vector<cv::Mat> frames = MakeFrames(scene, shifts, CV_32F);
  const cv::Rect both(10, 10, 30, 20), one(100, 10, 30, 20);
  frames[3](both).setTo(255.0);
  frames[4](both).setTo(300.0);
  frames[4](one).setTo(255.0);
  PhaseShiftOptions options;
  options.saturation_level = 255.0f;
  const WrappedPhase out = ComputeWrappedPhase(frames, shifts, options);
  for (int y = both.y; y < both.y + both.height; ++y) {
    for (int x = both.x; x < both.x + both.width; ++x) {
      ASSERT_EQ(out.samples(y, x), 3);
      ASSERT_EQ(out.valid(y, x), 0);
      ASSERT_TRUE(std::isnan(out.phase(y, x)));
      ASSERT_EQ(out.modulation(y, x), 0.0f);
    }
  }
  const Reference four =
      SolveReference(std::vector<double>(5, 0.0), shifts, {true, true, true, true, false});
  ASSERT_GE(four.rcond, options.min_reciprocal_condition);
  for (int y = one.y; y < one.y + one.height; ++y) {
    for (int x = one.x; x < one.x + one.width; ++x) {
      ASSERT_EQ(out.samples(y, x), 4);
      ASSERT_EQ(out.valid(y, x), 1);
      ASSERT_LE(PhaseError(out.phase(y, x), scene.phase(x, y)),
                kFastAtan2MaxError + kExactPhaseTolerance * 0.3 / four.rcond);
    }
  }
}

TEST(PhaseShiftTest, RepeatedShiftsLeftAloneAreInvalid) {
  // Three frames at one shift (repeated for averaging) plus two more: if the two others
  // saturate, the three left are one shift seen three times, a rank-1 system. Shift 1 rad:
  // its cosine and sine are inexact, so rounding noise must not pass for rank.
  const std::vector<double> shifts = {1.0, 1.0, 1.0, 1.0 + 2 * kPi / 3, 1.0 + 4 * kPi / 3};
  const Scene scene;
  std::vector<cv::Mat> frames = MakeFrames(scene, shifts, CV_8U);
  const cv::Rect region(50, 20, 100, 30);
  frames[3](region).setTo(255);
  frames[4](region).setTo(255);
  const WrappedPhase out = ComputeWrappedPhase(frames, shifts);
  EXPECT_EQ(cv::countNonZero(out.valid(region)), 0);
  EXPECT_EQ(cv::countNonZero(out.samples(region) != 3), 0);
  EXPECT_EQ(cv::countNonZero(out.valid), kRows * kCols - region.area());
}

TEST(PhaseShiftTest, EightBitCeilingIsDroppedAutomatically) {
  // 8-bit frames (rounded, clipped at 255 by saturate_cast). The kernel must agree with a
  // double least-squares solve on the same unsaturated quantised samples: float rounding of
  // values <= 255 only, amplified by the subset's noise gain.
  Scene scene;
  scene.offset = [](int x, int) { return 150.0 + 110.0 * x / kCols; };
  scene.modulation = [](int, int) { return 70.0; };
  const std::vector<double> shifts = EqualPhaseShifts(4);
  const std::vector<cv::Mat> frames = MakeFrames(scene, shifts, CV_8U);
  const WrappedPhase out = ComputeWrappedPhase(frames, shifts);
  long dropped_pixels = 0, invalid = 0;
  for (int y = 0; y < kRows; ++y) {
    for (int x = 0; x < kCols; ++x) {
      std::vector<double> values(4);
      std::vector<bool> keep(4);
      int clipped = 0;
      for (int k = 0; k < 4; ++k) {
        values[k] = frames[k].at<uint8_t>(y, x);
        keep[k] = values[k] < 255;
        clipped += !keep[k];
      }
      ASSERT_EQ(out.samples(y, x), 4 - clipped);
      if (clipped <= 1) {
        const Reference ref = SolveReference(values, shifts, keep);
        ASSERT_EQ(out.valid(y, x), 1);
        ASSERT_LE(PhaseError(out.phase(y, x), ref.phase), 2e-6) << "x " << x << " y " << y;
        dropped_pixels += clipped;
      } else {
        ASSERT_EQ(out.valid(y, x), 0) << "too few samples left, x " << x << " y " << y;
        ASSERT_TRUE(std::isnan(out.phase(y, x)));
        ++invalid;
      }
    }
  }
  EXPECT_GT(dropped_pixels, 1000);
  EXPECT_GT(invalid, 1000);
}

TEST(PhaseShiftTest, SaturationLevelOptionAndMinSamples) {
  const std::vector<double> shifts = EqualPhaseShifts(5);
  Scene scene;  // values 40..200: nothing at 255
  const std::vector<cv::Mat> frames = MakeFrames(scene, shifts, CV_8U);
  PhaseShiftOptions options;
  options.saturation_level = 180.5f;  // integer input: samples >= 181 are dropped
  const WrappedPhase out = ComputeWrappedPhase(frames, shifts, options);
  options.min_samples = 5;
  const WrappedPhase strict = ComputeWrappedPhase(frames, shifts, options);
  long partial = 0;
  for (int y = 0; y < kRows; ++y) {
    for (int x = 0; x < kCols; ++x) {
      int kept = 0;
      for (int k = 0; k < 5; ++k) kept += frames[k].at<uint8_t>(y, x) < 181;
      ASSERT_EQ(out.samples(y, x), kept);
      ASSERT_EQ(strict.samples(y, x), kept);
      ASSERT_EQ(strict.valid(y, x), kept == 5 ? 1 : 0);
      partial += kept < 5;
    }
  }
  EXPECT_GT(partial, 1000);
}

TEST(PhaseShiftTest, SixteenBitInputKeepsItsPrecision) {
  Scene scene;
  scene.offset = [](int, int) { return 30000.0; };
  scene.modulation = [](int, int) { return 20000.0; };
  const std::vector<double> shifts = EqualPhaseShifts(4);
  const WrappedPhase out = ComputeWrappedPhase(MakeFrames(scene, shifts, CV_16U), shifts);
  // Rounding to integers is ±0.5 per sample; through the a, b rows (Σ|m_k| <= 2·(2/4)·sqrt2)
  // that is < 1.5 grey levels on a and b, i.e. < 1e-4 rad at B = 20000. At 8 bits the same
  // fringe would carry ~1/B8 = 1/78 rad of quantisation error.
  Stats stats;
  for (int y = 0; y < kRows; ++y) {
    for (int x = 0; x < kCols; ++x) {
      ASSERT_EQ(out.valid(y, x), 1);
      stats.Add(PhaseError(out.phase(y, x), scene.phase(x, y)));
      ASSERT_NEAR(out.modulation(y, x), 20000.0, 2.0);
      ASSERT_NEAR(out.offset(y, x), 30000.0, 2.0);
    }
  }
  std::printf("16-bit: phase error max %.2e rad, RMS %.2e rad\n", stats.max, stats.Rms());
  EXPECT_LE(stats.max, 1e-4);

  // The automatic ceiling of 16-bit input is 65535, not 255.
  scene.offset = [](int x, int) { return 40000.0 + 20000.0 * x / kCols; };
  scene.modulation = [](int, int) { return 15000.0; };
  const std::vector<cv::Mat> frames = MakeFrames(scene, shifts, CV_16U);
  const WrappedPhase clipped = ComputeWrappedPhase(frames, shifts);
  long dropped = 0;
  for (int y = 0; y < kRows; ++y) {
    for (int x = 0; x < kCols; ++x) {
      int kept = 0;
      for (int k = 0; k < 4; ++k) kept += frames[k].at<uint16_t>(y, x) < 65535;
      ASSERT_EQ(clipped.samples(y, x), kept);
      dropped += 4 - kept;
    }
  }
  EXPECT_GT(dropped, 1000);
}

TEST(PhaseShiftTest, NanOnlyAndAlwaysWhereInvalid) {
  // Low-modulation bands, saturated bands, noise and (float) NaN/Inf samples.
  for (int depth : {CV_8U, CV_32F}) {
    Scene scene;
    scene.modulation = [](int x, int) { return (x / 20) % 3 == 0 ? 1.0 : 90.0; };
    scene.offset = [](int, int y) { return 100.0 + 3.0 * y; };
    scene.noise_sigma = 2.0;
    scene.float_clip = 255.0;
    std::mt19937_64 rng = testing::TestRng();
    const std::vector<double> shifts = EqualPhaseShifts(6);
    std::vector<cv::Mat> frames = MakeFrames(scene, shifts, depth, &rng);
    if (depth == CV_32F) {
      frames[2].at<float>(5, 7) = std::numeric_limits<float>::quiet_NaN();
      frames[4].at<float>(6, 8) = std::numeric_limits<float>::infinity();
      frames[0].at<float>(9, 9) = -std::numeric_limits<float>::infinity();
    }
    PhaseShiftOptions options;
    options.saturation_level = 255.0f;
    const WrappedPhase out = ComputeWrappedPhase(frames, shifts, options);
    long valid = 0, invalid = 0;
    for (int y = 0; y < kRows; ++y) {
      for (int x = 0; x < kCols; ++x) {
        const float phase = out.phase(y, x);
        ASSERT_LE(out.valid(y, x), 1);
        if (out.valid(y, x)) {
          ++valid;
          ASSERT_TRUE(std::isfinite(phase)) << "x " << x << " y " << y;
          ASSERT_GT(phase, -std::numbers::pi_v<float>);
          ASSERT_LE(phase, std::numbers::pi_v<float>);
          ASSERT_GT(out.modulation(y, x), options.min_modulation);
        } else {
          ++invalid;
          ASSERT_TRUE(std::isnan(phase)) << "x " << x << " y " << y;
        }
      }
    }
    if (depth == CV_32F) {
      EXPECT_EQ(out.valid(5, 7), 0);
      EXPECT_EQ(out.valid(6, 8), 0);
      EXPECT_EQ(out.valid(9, 9), 0);
    }
    EXPECT_GT(valid, 5000);
    EXPECT_GT(invalid, 5000);
  }
}

TEST(PhaseShiftTest, ModulationThresholdDecidesValidity) {
  Scene scene;
  scene.modulation = [](int x, int) { return x < kCols / 2 ? 1.5 : 2.5; };
  const std::vector<double> shifts = EqualPhaseShifts(4);
  const WrappedPhase out = ComputeWrappedPhase(MakeFrames(scene, shifts, CV_32F), shifts);
  for (int y = 0; y < kRows; ++y) {
    for (int x = 0; x < kCols; ++x) {
      ASSERT_EQ(out.valid(y, x), x < kCols / 2 ? 0 : 1) << "x " << x;      // default threshold 2
      ASSERT_NEAR(out.modulation(y, x), x < kCols / 2 ? 1.5 : 2.5, 1e-4);  // estimate kept
    }
  }
}

TEST(PhaseShiftTest, ReusesOutputBuffersAndReadsRegionsOfInterest) {
  const Scene scene;
  const std::vector<double> shifts = EqualPhaseShifts(4);
  const std::vector<cv::Mat> frames = MakeFrames(scene, shifts, CV_8U);
  WrappedPhase out;
  ComputeWrappedPhase(frames, shifts, {}, &out);
  const void* phase_data = out.phase.data;
  const void* valid_data = out.valid.data;
  ComputeWrappedPhase(frames, shifts, {}, &out);
  EXPECT_EQ(out.phase.data, phase_data);
  EXPECT_EQ(out.valid.data, valid_data);

  // Non-continuous views (a region of interest) give the same result as compact copies.
  const cv::Rect roi(13, 7, 250, 40);
  std::vector<cv::Mat> views, copies;
  for (const cv::Mat& f : frames) {
    views.push_back(f(roi));
    copies.push_back(f(roi).clone());
  }
  ASSERT_FALSE(views[0].isContinuous());
  const WrappedPhase a = ComputeWrappedPhase(views, shifts);
  const WrappedPhase b = ComputeWrappedPhase(copies, shifts);
  EXPECT_EQ(cv::norm(a.phase, b.phase, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a.phase, out.phase(roi), cv::NORM_INF), 0.0);
}

TEST(PhaseShiftTest, OutputsSwitchedOffAreReleasedAndTheRestUnchanged) {
  Scene scene;  // clipped at the right: the saturated path writes its outputs too
  scene.offset = [](int x, int) { return 100.0 + 160.0 * x / kCols; };
  const std::vector<double> shifts = EqualPhaseShifts(5);
  const std::vector<cv::Mat> frames = MakeFrames(scene, shifts, CV_8U);
  const WrappedPhase full = ComputeWrappedPhase(frames, shifts);
  ASSERT_GT(cv::countNonZero(full.samples != 5), 1000);
  PhaseShiftOptions lean;
  lean.output_modulation = false;
  lean.output_offset = false;
  lean.output_samples = false;
  WrappedPhase out = ComputeWrappedPhase(frames, shifts);  // buffers present before
  ComputeWrappedPhase(frames, shifts, lean, &out);
  EXPECT_TRUE(out.modulation.empty());
  EXPECT_TRUE(out.offset.empty());
  EXPECT_TRUE(out.samples.empty());
  EXPECT_EQ(cv::norm(out.valid, full.valid, cv::NORM_INF), 0.0);
  // NaN != NaN, so compare the phase through a NaN-to-zero copy and the masks above.
  cv::Mat a = out.phase.clone(), b = full.phase.clone();
  a.setTo(0, out.valid == 0);
  b.setTo(0, full.valid == 0);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
}

TEST(PhaseShiftTest, BadInputsThrowWithMessage) {
  const std::vector<double> shifts4 = EqualPhaseShifts(4);
  auto frames_of = [](int n, int rows, int cols, int type) {
    std::vector<cv::Mat> frames;
    for (int k = 0; k < n; ++k) frames.push_back(cv::Mat(rows, cols, type, cv::Scalar(k * 10)));
    return frames;
  };
  std::vector<cv::Mat> frames = frames_of(4, 1024, 1280, CV_8UC1);

  EXPECT_THROW_MSG(ComputeWrappedPhase(std::span(frames).first(2), std::span(shifts4).first(2)),
                   InvalidArgumentError,
                   "ComputeWrappedPhase: 2 frames, expected at least 3");
  EXPECT_THROW_MSG(ComputeWrappedPhase({}, {}), InvalidArgumentError, "0 frames");

  std::vector<cv::Mat> bad = frames;
  bad[3] = cv::Mat(480, 640, CV_8UC1, cv::Scalar(0));
  EXPECT_THROW_MSG(ComputeWrappedPhase(bad, shifts4),
                   InvalidArgumentError,
                   "frame 3: size 640x480, expected 1280x1024");

  bad = frames;
  bad[2] = cv::Mat(1024, 1280, CV_16UC1, cv::Scalar(0));
  EXPECT_THROW_MSG(ComputeWrappedPhase(bad, shifts4),
                   InvalidArgumentError,
                   "frame 2: type CV_16UC1, expected CV_8UC1 like frame 0");

  bad = frames_of(4, 8, 8, CV_8UC3);
  EXPECT_THROW_MSG(ComputeWrappedPhase(bad, shifts4),
                   InvalidArgumentError,
                   "frame 0: type CV_8UC3, expected CV_8UC1, CV_16UC1 or CV_32FC1");
  bad = frames_of(4, 8, 8, CV_64FC1);
  EXPECT_THROW_MSG(
      ComputeWrappedPhase(bad, shifts4), InvalidArgumentError, "frame 0: type CV_64FC1, expected");

  bad = frames;
  bad[1] = cv::Mat();
  EXPECT_THROW_MSG(ComputeWrappedPhase(bad, shifts4), InvalidArgumentError, "frame 1: empty image");

  EXPECT_THROW_MSG(ComputeWrappedPhase(frames, std::span(shifts4).first(3)),
                   InvalidArgumentError,
                   "3 shifts for 4 frames, expected one shift per frame");

  std::vector<double> shifts = shifts4;
  shifts[1] = kNan;
  EXPECT_THROW_MSG(ComputeWrappedPhase(frames, shifts),
                   InvalidArgumentError,
                   "shift 1 = nan, expected a finite value (radians)");
  shifts[1] = std::numeric_limits<double>::infinity();
  EXPECT_THROW_MSG(ComputeWrappedPhase(frames, shifts), InvalidArgumentError, "shift 1 = inf");

  for (const std::vector<double>& degenerate : {std::vector<double>{1.0, 1.0, 1.0, 1.0},
                                                std::vector<double>{0.0, 2 * kPi, 4 * kPi, 0.0},
                                                std::vector<double>{0.0, 0.05, 0.1, 0.15}}) {
    EXPECT_THROW_MSG(ComputeWrappedPhase(frames, degenerate),
                     InvalidArgumentError,
                     "ComputeWrappedPhase: degenerate shifts: reciprocal condition number");
  }

  PhaseShiftOptions options;
  options.min_samples = 5;
  EXPECT_THROW_MSG(ComputeWrappedPhase(frames, shifts4, options),
                   InvalidArgumentError,
                   "options.min_samples = 5 exceeds the 4 frames");
  options.min_samples = 2;
  EXPECT_THROW_MSG(ComputeWrappedPhase(frames, shifts4, options),
                   InvalidArgumentError,
                   "ComputeWrappedPhase: options: min_samples = 2, expected 3 <= min_samples");

  EXPECT_THROW_MSG(
      ComputeWrappedPhase(frames, shifts4, {}, nullptr), InvalidArgumentError, "out is null");

  std::vector<cv::Mat> many = frames_of(256, 2, 2, CV_8UC1);
  EXPECT_THROW_MSG(ComputeWrappedPhase(many, EqualPhaseShifts(256)),
                   InvalidArgumentError,
                   "256 frames, expected at most 255");
}

TEST(PhaseShiftTest, OptionsIsValidSaysWhy) {
  struct Case {
    PhaseShiftOptions options;
    const char* message;
  };
  std::vector<Case> cases(6);
  cases[0].options.min_modulation = -1.0f;
  cases[0].message = "min_modulation = -1, expected a finite value >= 0";
  cases[1].options.min_modulation = std::numeric_limits<float>::quiet_NaN();
  cases[1].message = "min_modulation = nan";
  cases[2].options.saturation_level = std::numeric_limits<float>::quiet_NaN();
  cases[2].message = "saturation_level = nan, expected a finite value";
  cases[3].options.min_samples = 256;
  cases[3].message = "min_samples = 256, expected 3 <= min_samples <= 255";
  cases[4].options.min_reciprocal_condition = 0.0;
  cases[4].message = "min_reciprocal_condition = 0, expected a value in (0, 1]";
  cases[5].options.min_reciprocal_condition = 1.5;
  cases[5].message = "min_reciprocal_condition = 1.5";
  const std::vector<double> shifts = EqualPhaseShifts(3);
  std::vector<cv::Mat> frames(3, cv::Mat(4, 4, CV_8UC1, cv::Scalar(1)));
  for (const Case& c : cases) {
    std::string why;
    EXPECT_FALSE(c.options.IsValid(&why));
    EXPECT_NE(why.find(c.message), std::string::npos) << why;
    EXPECT_FALSE(c.options.IsValid(nullptr));
    EXPECT_THROW_MSG(
        ComputeWrappedPhase(frames, shifts, c.options), InvalidArgumentError, c.message);
  }
  std::string why;
  EXPECT_TRUE(PhaseShiftOptions{}.IsValid(&why));
  EXPECT_TRUE(why.empty());
}

}  // namespace
}  // namespace fringe

namespace fringe {
namespace {

// The row-by-row fitter is ComputeWrappedPhase's kernel: bit-identical results, saturated
// pixels included, and the frame checks of ComputeWrappedPhase.
TEST(PhaseShiftFitterTest, RowsEqualComputeWrappedPhase) {
  Scene scene;
  scene.offset = [](int x, int) { return 150.0 + 110.0 * x / kCols; };  // clips at 255
  scene.modulation = [](int, int) { return 70.0; };
  const std::vector<double> shifts = EqualPhaseShifts(4);
  const std::vector<cv::Mat> frames = MakeFrames(scene, shifts, CV_8U);
  const WrappedPhase whole = ComputeWrappedPhase(frames, shifts);
  const PhaseShiftFitter fitter(CV_8UC1, frames[0].size(), shifts);
  fitter.CheckFrames(frames);
  EXPECT_EQ(fitter.steps(), 4);
  PhaseShiftFitter::Scratch scratch;
  std::vector<float> phase(kCols), modulation(kCols), offset(kCols);
  std::vector<uint8_t> valid(kCols), samples(kCols);
  long saturated = 0;
  for (int y = 0; y < kRows; ++y) {
    fitter.FitRow(frames,
                  y,
                  {phase.data(), modulation.data(), offset.data(), valid.data(), samples.data()},
                  &scratch);
    for (int x = 0; x < kCols; ++x) {
      ASSERT_EQ(valid[x], whole.valid(y, x));
      ASSERT_EQ(samples[x], whole.samples(y, x));
      saturated += samples[x] < 4;
      if (valid[x]) {
        ASSERT_EQ(phase[x], whole.phase(y, x));
      }
      ASSERT_EQ(modulation[x], whole.modulation(y, x));
      ASSERT_EQ(offset[x], whole.offset(y, x));
    }
  }
  EXPECT_GT(saturated, 1000);  // the re-solve path ran
}

TEST(PhaseShiftFitterTest, BadFramesAndShiftsAreNamed) {
  const std::vector<double> shifts = EqualPhaseShifts(4);
  EXPECT_THROW_MSG(
      PhaseShiftFitter(CV_8UC3, cv::Size(8, 8), shifts), InvalidArgumentError, "frame type");
  EXPECT_THROW_MSG(
      PhaseShiftFitter(CV_8UC1, cv::Size(0, 8), shifts), InvalidArgumentError, "frame size 0x8");
  EXPECT_THROW_MSG(PhaseShiftFitter(CV_8UC1, cv::Size(8, 8), std::vector<double>(4, 0.5)),
                   InvalidArgumentError,
                   "degenerate shifts");
  const PhaseShiftFitter fitter(CV_8UC1, cv::Size(8, 8), shifts);
  std::vector<cv::Mat> frames(4, cv::Mat(8, 8, CV_8UC1, cv::Scalar(0)));
  EXPECT_THROW_MSG(
      fitter.CheckFrames(std::span(frames).first(3)), InvalidArgumentError, "3 frames, expected 4");
  frames[2] = cv::Mat(8, 9, CV_8UC1, cv::Scalar(0));
  EXPECT_THROW_MSG(fitter.CheckFrames(frames), InvalidArgumentError, "frame 2: size 9x8");
  frames[2] = cv::Mat(8, 8, CV_16UC1, cv::Scalar(0));
  EXPECT_THROW_MSG(fitter.CheckFrames(frames), InvalidArgumentError, "frame 2: type");
}

}  // namespace
}  // namespace fringe
