#include "fringe/unwrap/gray_code.h"

#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

namespace fringe {
namespace {

constexpr double kPi = std::numbers::pi;
// Noise-free unwrapping must be exact up to float rounding (Φ <= 2π·16 ≈ 100 rad, float
// spacing 8e-6 rad); a wrong order would be off by >= 2π.
constexpr double kExactTolRad = 1e-4;
constexpr float kBright = 200.0f, kDark = 40.0f;  // 8-bit grey levels of a lit / dark stripe

// The DESIGN.md §2 Gray code, written out independently of the library: stripe
// s = floor((u + 0.5)·2^bits / W_p), g = s ^ (s >> 1), image b shows bit (bits-1-b) of g.
int Stripe(double u, int extent, int bits) {
  const int s = static_cast<int>(std::floor((u + 0.5) * (1 << bits) / extent));
  return std::clamp(s, 0, (1 << bits) - 1);
}
int GrayBit(double u, int extent, int bits, int b) {
  const int s = Stripe(u, extent, bits);
  const int g = s ^ (s >> 1);
  return (g >> (bits - 1 - b)) & 1;
}

// Camera images of the Gray code: camera pixel (x, y) sees projector column u = x + offset
// (the camera is as wide as the projector). `offset_px` shifts the Gray code against the
// sinusoid, as a misaligned projector or a blurred boundary would.
struct GraySet {
  std::vector<cv::Mat> bits;
  std::vector<cv::Mat> inverted;
  cv::Mat threshold;  // CV_32F, (bright + dark)/2
};
GraySet RenderGray(
    int extent, int rows, int bits, double offset_px = 0.0, int depth = CV_8U, float scale = 1.0f) {
  GraySet set;
  for (int b = 0; b < bits; ++b) {
    cv::Mat_<float> img(rows, extent), inv(rows, extent);
    for (int y = 0; y < rows; ++y) {
      for (int x = 0; x < extent; ++x) {
        const int bit = GrayBit(x + offset_px, extent, bits, b);
        img(y, x) = scale * (bit ? kBright : kDark);
        inv(y, x) = scale * (bit ? kDark : kBright);
      }
    }
    cv::Mat img_d, inv_d;
    img.convertTo(img_d, depth);
    inv.convertTo(inv_d, depth);
    set.bits.push_back(img_d);
    set.inverted.push_back(inv_d);
  }
  set.threshold = cv::Mat(rows, extent, CV_32F, cv::Scalar(scale * (kBright + kDark) / 2));
  return set;
}

WrappedLevel Wrapped(int extent, int rows, double periods) {
  WrappedLevel level;
  level.periods = periods;
  level.phase.create(rows, extent);
  level.valid = cv::Mat_<uint8_t>(rows, extent, uint8_t{1});
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < extent; ++x) {
      level.phase(y, x) = static_cast<float>(WrapAngle(2.0 * kPi * periods * x / extent));
    }
  }
  return level;
}

struct Stats {
  double max = 0.0, rms = 0.0;
  long wrong = 0, valid = 0;
};
Stats Compare(const UnwrappedPhase& out, int extent) {
  Stats st;
  double sum2 = 0.0;
  for (int y = 0; y < out.phase.rows; ++y) {
    for (int x = 0; x < out.phase.cols; ++x) {
      if (!out.valid(y, x)) continue;
      const double e = std::fabs(out.phase(y, x) - 2.0 * kPi * out.periods * x / extent);
      st.max = std::max(st.max, e);
      sum2 += e * e;
      st.wrong += e > kPi ? 1 : 0;
      ++st.valid;
    }
  }
  st.rms = st.valid ? std::sqrt(sum2 / st.valid) : 0.0;
  return st;
}

void ExpectNanExactlyWhereInvalid(const UnwrappedPhase& out) {
  long bad = 0;
  for (int y = 0; y < out.phase.rows; ++y) {
    for (int x = 0; x < out.phase.cols; ++x) {
      const bool valid = out.valid(y, x) != 0;
      bad += valid != std::isfinite(out.phase(y, x)) ? 1 : 0;
      bad += valid != std::isfinite(out.order_margin(y, x)) ? 1 : 0;
    }
  }
  EXPECT_EQ(bad, 0);
}

TEST(DecodeGrayCode, ThresholdAndInvertedDecodeEveryStripe) {
  constexpr int kExtent = 1024, kRows = 4, kBits = 7;
  for (int depth : {CV_8U, CV_16U, CV_32F}) {
    const float scale = depth == CV_16U ? 256.0f : 1.0f;
    const GraySet set = RenderGray(kExtent, kRows, kBits, 0.0, depth, scale);
    GrayCodeOptions options;
    options.min_contrast = 5.0f * scale;
    const GrayCodeDecode with_threshold = DecodeGrayCode(set.bits, {}, set.threshold, options);
    const GrayCodeDecode with_inverted = DecodeGrayCode(set.bits, set.inverted, cv::Mat(), options);
    EXPECT_EQ(with_threshold.bits, kBits);
    long wrong = 0;
    for (int y = 0; y < kRows; ++y) {
      for (int x = 0; x < kExtent; ++x) {
        const int truth = Stripe(x, kExtent, kBits);
        wrong += with_threshold.stripe(y, x) != truth ? 1 : 0;
        wrong += with_inverted.stripe(y, x) != truth ? 1 : 0;
      }
    }
    EXPECT_EQ(wrong, 0) << "depth " << depth;
    EXPECT_EQ(cv::countNonZero(with_threshold.valid), kExtent * kRows);
    EXPECT_EQ(cv::countNonZero(with_inverted.valid), kExtent * kRows);
  }
}

TEST(DecodeGrayCode, LowContrastAndNaNPixelsAreInvalid) {
  constexpr int kExtent = 256, kRows = 4, kBits = 5;
  GraySet set = RenderGray(kExtent, kRows, kBits, 0.0, CV_32F);
  // Pixel (1, 10): bit 2 and its inverse differ by 4 < min_contrast = 5 (both near the
  // threshold too). Pixel (2, 20): NaN in bit 0. Pixel (3, 30): contrast exactly 5: valid.
  set.bits[2].at<float>(1, 10) = 122.0f;
  set.inverted[2].at<float>(1, 10) = 118.0f;
  set.bits[0].at<float>(2, 20) = std::numeric_limits<float>::quiet_NaN();
  set.bits[4].at<float>(3, 30) = 125.0f;
  set.inverted[4].at<float>(3, 30) = 120.0f;
  set.threshold.at<float>(3, 30) = 120.0f;
  // Pixel (0, 40): two ambiguous bits (1 and 3).
  for (int b : {1, 3}) {
    set.bits[b].at<float>(0, 40) = 121.0f;
    set.inverted[b].at<float>(0, 40) = 119.0f;
    set.threshold.at<float>(0, 40) = 120.0f;
  }
  GrayCodeOptions strict;
  strict.max_ambiguous_bits = 0;
  for (bool inverted : {false, true}) {
    const GrayCodeDecode code = inverted ? DecodeGrayCode(set.bits, set.inverted, cv::Mat(), strict)
                                         : DecodeGrayCode(set.bits, {}, set.threshold, strict);
    EXPECT_EQ(code.valid(1, 10), 0);
    EXPECT_EQ(code.stripe(1, 10), -1);
    EXPECT_EQ(code.valid(2, 20), 0);
    EXPECT_EQ(code.valid(3, 30), 1);
    EXPECT_EQ(code.valid(0, 40), 0);
    EXPECT_EQ(cv::countNonZero(code.valid), kExtent * kRows - 3) << "inverted " << inverted;
  }
  // Default: one ambiguous bit is tolerated (it can only move the stripe to a neighbour);
  // two are not; NaN never is.
  for (bool inverted : {false, true}) {
    const GrayCodeDecode code = inverted ? DecodeGrayCode(set.bits, set.inverted, cv::Mat())
                                         : DecodeGrayCode(set.bits, {}, set.threshold);
    EXPECT_EQ(code.valid(1, 10), 1);
    EXPECT_EQ(code.valid(2, 20), 0);
    EXPECT_EQ(code.valid(0, 40), 0);
    EXPECT_EQ(cv::countNonZero(code.valid), kExtent * kRows - 2) << "inverted " << inverted;
  }
}

// Complementary Gray code (2^bits = 2·periods): 16 periods of 60 px over 960 projector
// columns, 32 stripes of 30 px.
constexpr int kExtent = 960, kRows = 3, kPeriods = 16, kBits = 5;

TEST(UnwrapWithGrayCode, ComplementaryCodeUnwrapsExactly) {
  const GraySet set = RenderGray(kExtent, kRows, kBits);
  const GrayCodeDecode code = DecodeGrayCode(set.bits, set.inverted, cv::Mat());
  const WrappedLevel wrapped = Wrapped(kExtent, kRows, kPeriods);
  const UnwrappedPhase out = UnwrapWithGrayCode(wrapped, code, kBits, kExtent);
  const Stats st = Compare(out, kExtent);
  std::cout << "  max error " << st.max << " rad, RMS " << st.rms << " rad\n";
  EXPECT_EQ(st.valid, kExtent * kRows);
  EXPECT_EQ(st.wrong, 0);
  EXPECT_LE(st.max, kExactTolRad);
  EXPECT_EQ(out.periods, kPeriods);
  // Pixel centres lie at most 14.5 px (0.2417 period) from their stripe centre.
  double min_margin = 0;
  cv::minMaxLoc(out.order_margin, &min_margin);
  EXPECT_NEAR(min_margin, 0.5 - 14.5 / 60.0, 1e-4);
  ExpectNanExactlyWhereInvalid(out);
}

// Stripe centres are half a stripe (a quarter period, 15 px) from the nearest order change,
// so a Gray boundary shifted against the fringes by up to 15 px still gives the right order
// at every pixel centre (14.5 + 15 < 30 px = half a period); 16 px does not.
TEST(UnwrapWithGrayCode, ToleratesUpToAQuarterPeriodMisalignment) {
  const WrappedLevel wrapped = Wrapped(kExtent, kRows, kPeriods);
  for (double offset : {-15.0, -3.0, 3.0, 15.0}) {
    const GraySet set = RenderGray(kExtent, kRows, kBits, offset);
    const GrayCodeDecode code = DecodeGrayCode(set.bits, {}, set.threshold);
    const UnwrappedPhase out = UnwrapWithGrayCode(wrapped, code, kBits, kExtent);
    const Stats st = Compare(out, kExtent);
    // Columns whose shifted code falls off the projector clamp to the first/last stripe, which
    // is still the right one.
    EXPECT_EQ(st.valid, kExtent * kRows) << "offset " << offset << " px";
    EXPECT_EQ(st.wrong, 0) << "offset " << offset << " px";
    EXPECT_LE(st.max, kExactTolRad) << "offset " << offset << " px";
    double min_margin = 0;
    cv::minMaxLoc(out.order_margin, &min_margin);
    EXPECT_NEAR(min_margin, 0.5 - (14.5 + std::fabs(offset)) / 60.0, 1e-4);
  }
  for (double offset : {-16.0, 16.0}) {
    const GraySet set = RenderGray(kExtent, kRows, kBits, offset);
    const GrayCodeDecode code = DecodeGrayCode(set.bits, {}, set.threshold);
    const Stats st = Compare(UnwrapWithGrayCode(wrapped, code, kBits, kExtent), kExtent);
    EXPECT_GT(st.wrong, 0) << "offset " << offset << " px is beyond the quarter period";
  }
}

TEST(UnwrapWithGrayCode, StripeAsWideAsAPeriodWorksWhenAligned) {
  const int bits = 4;  // 16 stripes for 16 periods
  const GraySet set = RenderGray(kExtent, kRows, bits);
  const GrayCodeDecode code = DecodeGrayCode(set.bits, set.inverted, cv::Mat());
  const UnwrappedPhase out =
      UnwrapWithGrayCode(Wrapped(kExtent, kRows, kPeriods), code, bits, kExtent);
  const Stats st = Compare(out, kExtent);
  EXPECT_EQ(st.wrong, 0);
  EXPECT_LE(st.max, kExactTolRad);
}

TEST(UnwrapWithGrayCode, InvalidInputsAndMarginGiveNaN) {
  const GraySet set = RenderGray(kExtent, kRows, kBits);
  GrayCodeDecode code = DecodeGrayCode(set.bits, set.inverted, cv::Mat());
  WrappedLevel wrapped = Wrapped(kExtent, kRows, kPeriods);
  wrapped.valid(0, 5) = 0;
  code.valid(1, 6) = 0;
  code.stripe(2, 7) = 1 << kBits;  // out of range
  const UnwrappedPhase out = UnwrapWithGrayCode(wrapped, code, kBits, kExtent);
  EXPECT_EQ(out.valid(0, 5), 0);
  EXPECT_EQ(out.valid(1, 6), 0);
  EXPECT_EQ(out.valid(2, 7), 0);
  EXPECT_EQ(cv::countNonZero(out.valid), kExtent * kRows - 3);
  ExpectNanExactlyWhereInvalid(out);
  // Margins range over [0.2583, 0.5]: a threshold of 0.3 rejects pixels near stripe edges.
  GrayCodeOptions options;
  options.min_order_margin = 0.3f;
  const UnwrappedPhase strict = UnwrapWithGrayCode(wrapped, code, kBits, kExtent, options);
  EXPECT_LT(cv::countNonZero(strict.valid), cv::countNonZero(out.valid));
  EXPECT_GT(cv::countNonZero(strict.valid), 0);
  ExpectNanExactlyWhereInvalid(strict);
}

TEST(UnwrapWithGrayCode, CallerOwnedBuffersAreReused) {
  const GraySet set = RenderGray(kExtent, kRows, kBits);
  GrayCodeDecode code;
  DecodeGrayCode(set.bits, set.inverted, cv::Mat(), {}, &code);
  const uchar* stripe_data = code.stripe.data;
  DecodeGrayCode(set.bits, set.inverted, cv::Mat(), {}, &code);
  EXPECT_EQ(code.stripe.data, stripe_data);
  UnwrappedPhase out;
  UnwrapWithGrayCode(Wrapped(kExtent, kRows, kPeriods), code, kBits, kExtent, {}, &out);
  const uchar* phase_data = out.phase.data;
  UnwrapWithGrayCode(Wrapped(kExtent, kRows, kPeriods), code, kBits, kExtent, {}, &out);
  EXPECT_EQ(out.phase.data, phase_data);
  EXPECT_EQ(Compare(out, kExtent).wrong, 0);
}

TEST(DecodeGrayCode, BadInputsThrow) {
  const GraySet set = RenderGray(64, 2, 3);
  const std::span<const cv::Mat> none;
  EXPECT_THROW_MSG(
      DecodeGrayCode(none, none, set.threshold), InvalidArgumentError, "no Gray-code bit images");
  EXPECT_THROW_MSG(
      DecodeGrayCode(set.bits, std::span<const cv::Mat>(set.inverted).first(2), cv::Mat()),
      InvalidArgumentError,
      "2 inverted images for 3 bit images");
  EXPECT_THROW_MSG(DecodeGrayCode(set.bits, none, cv::Mat()),
                   InvalidArgumentError,
                   "no inverted images, so a threshold map is needed but it is empty");
  {
    cv::Mat bad_threshold;
    set.threshold.convertTo(bad_threshold, CV_8U);
    EXPECT_THROW_MSG(DecodeGrayCode(set.bits, none, bad_threshold),
                     InvalidArgumentError,
                     "threshold map must be CV_32FC1");
    EXPECT_THROW_MSG(DecodeGrayCode(set.bits, none, set.threshold.colRange(0, 10)),
                     InvalidArgumentError,
                     "threshold map is 10x2, bit images are 64x2");
  }
  {
    std::vector<cv::Mat> bits = set.bits;
    bits[2] = cv::Mat(2, 63, CV_8U, cv::Scalar(0));
    EXPECT_THROW_MSG(DecodeGrayCode(bits, none, set.threshold),
                     InvalidArgumentError,
                     "bit image 2 is 63x2, bit image 0 is 64x2");
    bits[2] = cv::Mat(2, 64, CV_16U, cv::Scalar(0));
    EXPECT_THROW_MSG(DecodeGrayCode(bits, none, set.threshold),
                     InvalidArgumentError,
                     "bit image 2 has depth CV_16U, bit image 0 has CV_8U");
    bits[2] = cv::Mat(2, 64, CV_8UC3, cv::Scalar(0));
    EXPECT_THROW_MSG(DecodeGrayCode(bits, none, set.threshold),
                     InvalidArgumentError,
                     "bit image 2 has 3 channels, expected 1");
    bits[2] = cv::Mat();
    EXPECT_THROW_MSG(
        DecodeGrayCode(bits, none, set.threshold), InvalidArgumentError, "bit image 2 is empty");
  }
  {
    std::vector<cv::Mat> inverted = set.inverted;
    inverted[1] = cv::Mat(3, 64, CV_8U, cv::Scalar(0));
    EXPECT_THROW_MSG(DecodeGrayCode(set.bits, inverted, cv::Mat()),
                     InvalidArgumentError,
                     "inverted image 1 is 64x3, bit image 0 is 64x2");
  }
  {
    std::vector<cv::Mat> bits(3, cv::Mat(2, 64, CV_64F, cv::Scalar(0)));
    EXPECT_THROW_MSG(DecodeGrayCode(bits, none, set.threshold),
                     InvalidArgumentError,
                     "bit image 0 has depth CV_64F, expected CV_8U, CV_16U or CV_32F");
  }
  {
    std::vector<cv::Mat> bits(25, set.bits[0]);
    EXPECT_THROW_MSG(
        DecodeGrayCode(bits, none, set.threshold), InvalidArgumentError, "number of bit images");
  }
  {
    GrayCodeOptions options;
    options.min_contrast = -1.0f;
    EXPECT_THROW_MSG(DecodeGrayCode(set.bits, set.inverted, cv::Mat(), options),
                     InvalidArgumentError,
                     "min_contrast must be finite and >= 0, got -1");
  }
}

TEST(UnwrapWithGrayCode, BadInputsThrow) {
  const GraySet set = RenderGray(kExtent, kRows, kBits);
  const GrayCodeDecode code = DecodeGrayCode(set.bits, set.inverted, cv::Mat());
  const WrappedLevel wrapped = Wrapped(kExtent, kRows, kPeriods);
  EXPECT_THROW_MSG(UnwrapWithGrayCode(wrapped, code, 3, kExtent),
                   InvalidArgumentError,
                   "3 bits give 8 stripes for 16 periods: a stripe is wider than a period");
  EXPECT_THROW_MSG(UnwrapWithGrayCode(wrapped, code, 0, kExtent),
                   InvalidArgumentError,
                   "bits must be in [1, 24], got 0");
  EXPECT_THROW_MSG(UnwrapWithGrayCode(wrapped, code, kBits, 0),
                   InvalidArgumentError,
                   "projector_extent (pixels)");
  EXPECT_THROW_MSG(UnwrapWithGrayCode(wrapped, code, 6, kExtent),
                   InvalidArgumentError,
                   "the code was decoded with 5 bits, not 6");
  {
    WrappedLevel negative = wrapped;
    negative.periods = -16;
    EXPECT_THROW_MSG(UnwrapWithGrayCode(negative, code, kBits, kExtent),
                     InvalidArgumentError,
                     "periods must be finite and > 0, got -16");
  }
  {
    WrappedLevel small = Wrapped(kExtent - 1, kRows, kPeriods);
    EXPECT_THROW_MSG(UnwrapWithGrayCode(small, code, kBits, kExtent),
                     InvalidArgumentError,
                     "stripe map is 960x3, phase map is 959x3");
    WrappedLevel empty;
    empty.periods = kPeriods;
    EXPECT_THROW_MSG(
        UnwrapWithGrayCode(empty, code, kBits, kExtent), InvalidArgumentError, "empty phase map");
    WrappedLevel bad_mask = wrapped;
    bad_mask.valid = cv::Mat_<uint8_t>(1, 1, uint8_t{1});
    EXPECT_THROW_MSG(UnwrapWithGrayCode(bad_mask, code, kBits, kExtent),
                     InvalidArgumentError,
                     "valid mask is 1x1");
  }
  {
    GrayCodeOptions options;
    options.min_order_margin = 0.6f;
    EXPECT_THROW_MSG(UnwrapWithGrayCode(wrapped, code, kBits, kExtent, options),
                     InvalidArgumentError,
                     "min_order_margin must be in [0, 0.5)");
  }
}

}  // namespace
}  // namespace fringe
