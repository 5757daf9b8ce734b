#include "fringe/pattern/pattern.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <cmath>
#include <numbers>
#include <vector>

namespace fringe {
namespace {

constexpr double kPi = std::numbers::pi;
// RenderPattern stores float32: its values in [0, 1] carry at most half an ulp of 1,
// 2^-24 ~ 6e-8, of rounding; 1e-7 covers that plus the double cos of the reference.
constexpr double kFloatTolerance = 1e-7;

TEST(PatternTest, SinusoidValueAtPixelCentres) {
  const int width = 1280, height = 800;
  const PatternSpec spec = PatternSpec::Sinusoid(Axis::kX, 64, 0.7);
  for (int u = 0; u < width; u += 37) {
    const double expected = 0.5 + 0.5 * std::cos(2 * kPi * 64 * u / width + 0.7);
    EXPECT_DOUBLE_EQ(PatternValue(spec, u, 123, width, height), expected) << "u " << u;
  }
  // Pixel 0 is a pixel centre: a zero-shift sinusoid peaks there.
  EXPECT_DOUBLE_EQ(PatternValue(PatternSpec::Sinusoid(Axis::kX, 3, 0), 0, 0, width, height), 1);
  // Along y the row and the projector height matter, the column does not.
  const PatternSpec vertical = PatternSpec::Sinusoid(Axis::kY, 10, -1.0);
  for (int v = 0; v < height; v += 41) {
    const double expected = 0.5 + 0.5 * std::cos(2 * kPi * 10 * v / height - 1.0);
    EXPECT_DOUBLE_EQ(PatternValue(vertical, 17, v, width, height), expected);
    EXPECT_DOUBLE_EQ(PatternValue(vertical, 900, v, width, height), expected);
  }
}

TEST(PatternTest, RenderedSinusoidMatchesValueEverywhere) {
  const int width = 96, height = 64;
  for (Axis axis : {Axis::kX, Axis::kY}) {
    const PatternSpec spec = PatternSpec::Sinusoid(axis, 5.5, 2.0);
    const cv::Mat_<float> image = RenderPattern(spec, width, height);
    ASSERT_EQ(image.cols, width);
    ASSERT_EQ(image.rows, height);
    double max_error = 0.0;
    for (int v = 0; v < height; ++v) {
      for (int u = 0; u < width; ++u) {
        max_error =
            std::max(max_error, std::abs(image(v, u) - PatternValue(spec, u, v, width, height)));
      }
    }
    EXPECT_LE(max_error, kFloatTolerance) << ToString(axis);
  }
}

// Reference implementation of the DESIGN.md §2 Gray code, written out independently.
int ReferenceGrayBit(int u, int width, int bits, int bit) {
  const int stripe =
      std::min((1 << bits) - 1, static_cast<int>(std::floor((u + 0.5) * (1 << bits) / width)));
  const int code = stripe ^ (stripe >> 1);
  return (code >> (bits - 1 - bit)) & 1;
}

TEST(PatternTest, GrayStripeAndCodeFollowFormula) {
  const int width = 1000;  // not a multiple of 2^bits: stripes of unequal pixel counts
  const int bits = 7;
  for (int u = 0; u < width; ++u) {
    const int expected = static_cast<int>(std::floor((u + 0.5) * 128 / width));
    ASSERT_EQ(GrayStripe(u, width, bits), expected) << "u " << u;
  }
  EXPECT_EQ(GrayStripe(-0.5, width, bits), 0);
  EXPECT_EQ(GrayStripe(-20, width, bits), 0);            // clamped below
  EXPECT_EQ(GrayStripe(width - 0.5, width, bits), 127);  // right edge clamped into range
  EXPECT_EQ(GrayStripe(5000, width, bits), 127);

  for (const bool inverted : {false, true}) {
    for (int b = 0; b < bits; ++b) {
      const PatternSpec spec = PatternSpec::Gray(Axis::kX, b, bits, inverted);
      const cv::Mat_<float> image = RenderPattern(spec, width, 3);
      for (int u = 0; u < width; ++u) {
        const int bit_value = ReferenceGrayBit(u, width, bits, b);
        const double expected = inverted ? 1 - bit_value : bit_value;
        ASSERT_EQ(PatternValue(spec, u, 1, width, 3), expected) << "bit " << b << " u " << u;
        ASSERT_EQ(image(2, u), expected) << "bit " << b << " u " << u;
      }
    }
  }
}

TEST(PatternTest, GrayCodeDecodesToStripeAndNeighboursDifferByOneBit) {
  const int height = 768, bits = 8;  // along y this time
  const std::vector<PatternSpec> set = MakeGrayCodeSet(Axis::kY, bits, false);
  int previous_code = -1;
  for (int v = 0; v < height; ++v) {
    int code = 0;
    for (const PatternSpec& spec : set) {
      code = (code << 1) | static_cast<int>(PatternValue(spec, 5, v, 10, height));
    }
    int stripe = 0;  // Gray to binary
    for (int g = code; g != 0; g >>= 1) stripe ^= g;
    ASSERT_EQ(stripe, GrayStripe(v, height, bits)) << "v " << v;
    if (previous_code >= 0 && code != previous_code) {
      EXPECT_EQ(__builtin_popcount(code ^ previous_code), 1) << "v " << v;
    }
    previous_code = code;
  }
}

TEST(PatternTest, ComplementaryGrayCodeSplitsEachPeriodInHalves) {
  // With 2^bits = 2·periods each sinusoid period holds two stripes: stripe s lies in period
  // s >> 1, and its parity tells the half period. At integer pixel centres this is exact when
  // the stripe width W/2^bits is a whole number of pixels (10 px here).
  const int width = 1280;
  const double periods = 64;
  const int bits = ComplementaryGrayBits(periods);
  ASSERT_EQ(bits, 7);
  ASSERT_EQ(1 << bits, 2 * periods);
  for (int u = 0; u < width; ++u) {
    // Phase/(2pi) = periods·u/W, in exact integer arithmetic: period index and whether the
    // wrapped phase is in [pi, 2pi).
    const int cycles_num = static_cast<int>(periods) * u;
    const int period = cycles_num / width;
    const int second_half = 2 * (cycles_num % width) >= width ? 1 : 0;
    const int stripe = GrayStripe(u, width, bits);
    ASSERT_EQ(stripe >> 1, period) << "u " << u;
    ASSERT_EQ(stripe & 1, second_half) << "u " << u;
  }
}

TEST(PatternTest, ComplementaryGrayBitsValuesAndErrors) {
  EXPECT_EQ(ComplementaryGrayBits(1), 1);
  EXPECT_EQ(ComplementaryGrayBits(16), 5);
  EXPECT_EQ(ComplementaryGrayBits(1024), 11);
  EXPECT_THROW_MSG(
      ComplementaryGrayBits(48), InvalidArgumentError, "2*periods = 96 is not a power of two");
  EXPECT_THROW_MSG(ComplementaryGrayBits(2.5), InvalidArgumentError, "not a power of two");
  EXPECT_THROW_MSG(
      ComplementaryGrayBits(0.5), InvalidArgumentError, "expected a finite value >= 1");
  EXPECT_THROW_MSG(ComplementaryGrayBits(-4), InvalidArgumentError, "periods = -4");
  EXPECT_THROW_MSG(ComplementaryGrayBits(std::nan("")), InvalidArgumentError, "periods = nan");
  EXPECT_THROW_MSG(ComplementaryGrayBits(std::ldexp(1.0, 30)),
                   InvalidArgumentError,
                   "needs 31 bits, at most 24 supported");
}

TEST(PatternTest, SinusoidSetIsFrequencyMajorWithEqualShifts) {
  const std::vector<double> periods = {1, 8, 64};
  const std::vector<PatternSpec> set = MakeSinusoidSet(Axis::kY, periods, 4);
  ASSERT_EQ(set.size(), 12u);
  for (int f = 0; f < 3; ++f) {
    for (int k = 0; k < 4; ++k) {
      const PatternSpec& spec = set[f * 4 + k];
      EXPECT_EQ(spec.kind, PatternKind::kSinusoid);
      EXPECT_EQ(spec.axis, Axis::kY);
      EXPECT_EQ(spec.periods, periods[f]);
      EXPECT_DOUBLE_EQ(spec.shift, 2 * kPi * k / 4);
    }
  }
  EXPECT_THROW_MSG(MakeSinusoidSet(Axis::kX, std::vector<double>{}, 4),
                   InvalidArgumentError,
                   "no periods given");
  EXPECT_THROW_MSG(
      MakeSinusoidSet(Axis::kX, periods, 0), InvalidArgumentError, "steps = 0, expected >= 1");
  EXPECT_THROW_MSG(MakeSinusoidSet(Axis::kX, std::vector<double>{8, 0}, 3),
                   InvalidArgumentError,
                   "periods[1]: periods = 0, expected a finite value > 0");
}

TEST(PatternTest, GrayCodeSetOrdering) {
  const std::vector<PatternSpec> plain = MakeGrayCodeSet(Axis::kX, 5, false);
  ASSERT_EQ(plain.size(), 5u);
  for (int b = 0; b < 5; ++b) {
    EXPECT_EQ(plain[b].kind, PatternKind::kGray);
    EXPECT_EQ(plain[b].bit, b);
    EXPECT_EQ(plain[b].bits, 5);
    EXPECT_FALSE(plain[b].inverted);
  }
  const std::vector<PatternSpec> paired = MakeGrayCodeSet(Axis::kY, 3, true);
  ASSERT_EQ(paired.size(), 6u);
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(paired[i].axis, Axis::kY);
    EXPECT_EQ(paired[i].bit, i / 2);
    EXPECT_EQ(paired[i].inverted, i % 2 == 1);
  }
  EXPECT_THROW_MSG(MakeGrayCodeSet(Axis::kX, 0, false),
                   InvalidArgumentError,
                   "bits = 0, expected 1 <= bits <= 24");
  EXPECT_THROW_MSG(MakeGrayCodeSet(Axis::kX, 25, true), InvalidArgumentError, "bits = 25");
}

TEST(PatternTest, RenderPattern8AppliesGammaPreCompensation) {
  const int width = 256;
  const PatternSpec spec = PatternSpec::Sinusoid(Axis::kX, 3, 0.3);
  const cv::Mat_<float> linear = RenderPattern(spec, width, 2);
  for (const double gamma : {1.0, 2.2, 0.8}) {
    const cv::Mat_<uint8_t> image = RenderPattern8(spec, width, 2, gamma);
    for (int u = 0; u < width; ++u) {
      const double value = PatternValue(spec, u, 0, width, 2);
      const long expected = std::lround(255 * std::pow(value, 1 / gamma));
      ASSERT_EQ(image(1, u), expected) << "gamma " << gamma << " u " << u;
    }
    // The law: a projector with response out = in^gamma turns the compensated image back
    // into the linear sinusoid, up to 8-bit rounding of the compensated value.
    double max_error = 0;
    for (int u = 0; u < width; ++u) {
      const double projected = std::pow(image(0, u) / 255.0, gamma);
      max_error = std::max(max_error, std::abs(projected - linear(0, u)));
    }
    // Half a grey level (0.5/255) times the largest slope of x^gamma over the levels that
    // occur: gamma for gamma >= 1; for gamma < 1 the slope blows up near 0, where the
    // sinusoid's minimum 0.5 - 0.5·1 = 0 sits, so bound by the first level's jump instead.
    const double bound = gamma >= 1 ? 0.5 / 255 * gamma : std::pow(1 / 255.0, gamma);
    EXPECT_LE(max_error, bound) << "gamma " << gamma;
  }
  const cv::Mat_<uint8_t> white = RenderPattern8(PatternSpec::Flat(1.0), 4, 4, 2.2);
  EXPECT_EQ(cv::countNonZero(white != 255), 0);
  const cv::Mat_<uint8_t> grey = RenderPattern8(PatternSpec::Flat(0.5), 4, 4, 2.2);
  EXPECT_EQ(grey(3, 3), std::lround(255 * std::pow(0.5, 1 / 2.2)));  // 186
  EXPECT_THROW_MSG(RenderPattern8(spec, 4, 4, 0.0),
                   InvalidArgumentError,
                   "gamma = 0, expected a finite value > 0");
  EXPECT_THROW_MSG(RenderPattern8(spec, 4, 4, std::nan("")), InvalidArgumentError, "gamma = nan");
}

TEST(PatternTest, FlatPatternIsConstant) {
  const cv::Mat_<float> image = RenderPattern(PatternSpec::Flat(0.25), 7, 5);
  EXPECT_EQ(cv::countNonZero(image != 0.25f), 0);
  EXPECT_EQ(PatternValue(PatternSpec::Flat(0.0), 3, 3, 7, 5), 0.0);
}

TEST(PatternTest, IsValidRejectsBadFieldsWithMessage) {
  struct Case {
    PatternSpec spec;
    const char* message;
  };
  PatternSpec bad_axis = PatternSpec::Sinusoid(Axis::kX, 4, 0);
  bad_axis.axis = static_cast<Axis>(7);
  const std::vector<Case> cases = {
      {PatternSpec::Sinusoid(Axis::kX, 0, 0), "periods = 0, expected a finite value > 0"},
      {PatternSpec::Sinusoid(Axis::kX, -2, 0), "periods = -2"},
      {PatternSpec::Sinusoid(Axis::kX, INFINITY, 0), "periods = inf"},
      {PatternSpec::Sinusoid(Axis::kY, 4, std::nan("")), "shift = nan, expected a finite value"},
      {PatternSpec::Gray(Axis::kX, 0, 0), "bits = 0, expected 1 <= bits <= 24"},
      {PatternSpec::Gray(Axis::kX, 0, 25), "bits = 25"},
      {PatternSpec::Gray(Axis::kX, 7, 7), "bit = 7, expected 0 <= bit < bits = 7"},
      {PatternSpec::Gray(Axis::kX, -1, 7), "bit = -1"},
      {PatternSpec::Flat(1.5), "level = 1.5, expected a value in [0, 1]"},
      {PatternSpec::Flat(-0.1), "level = -0.1"},
      {PatternSpec::Flat(std::nan("")), "level = nan"},
      {bad_axis, "axis is neither x nor y"},
  };
  for (const Case& c : cases) {
    std::string why;
    EXPECT_FALSE(c.spec.IsValid(&why)) << c.message;
    EXPECT_NE(why.find(c.message), std::string::npos) << "why: " << why;
    EXPECT_FALSE(c.spec.IsValid(nullptr));
    EXPECT_THROW_MSG(RenderPattern(c.spec, 8, 8), InvalidArgumentError, c.message);
  }
  std::string why = "untouched";
  EXPECT_TRUE(PatternSpec::Sinusoid(Axis::kX, 0.5, -3).IsValid(&why));
  EXPECT_TRUE(PatternSpec::Gray(Axis::kY, 23, 24, true).IsValid(&why));
  EXPECT_TRUE(PatternSpec::Flat(0).IsValid(&why));
  EXPECT_EQ(why, "untouched");
}

TEST(PatternTest, RenderAndValueRejectBadSizes) {
  const PatternSpec spec = PatternSpec::Sinusoid(Axis::kX, 4, 0);
  EXPECT_THROW_MSG(RenderPattern(spec, 0, 8),
                   InvalidArgumentError,
                   "RenderPattern: projector size 0x8, expected positive width and height");
  EXPECT_THROW_MSG(RenderPattern8(spec, 8, -1, 1.0), InvalidArgumentError, "size 8x-1");
  EXPECT_THROW_MSG(PatternValue(spec, 1, 1, 0, 0), InvalidArgumentError, "size 0x0");
  EXPECT_THROW_MSG(GrayStripe(1, 0, 3), InvalidArgumentError, "extent = 0, expected > 0");
  EXPECT_THROW_MSG(GrayStripe(1, 8, 0), InvalidArgumentError, "bits = 0");
  EXPECT_THROW_MSG(GrayStripe(NAN, 8, 3), InvalidArgumentError, "coordinate nan");
  EXPECT_TRUE(std::isnan(PatternValue(spec, NAN, 1, 8, 8)));  // no value off the projector grid
}

TEST(PatternTest, DescribeAndToString) {
  EXPECT_EQ(PatternSpec::Sinusoid(Axis::kX, 64, 1.5708).Describe(),
            "sinusoid x periods=64 shift=1.5708");
  EXPECT_EQ(PatternSpec::Gray(Axis::kY, 2, 7, true).Describe(), "gray y bit=2 bits=7 inverted");
  EXPECT_EQ(PatternSpec::Gray(Axis::kX, 0, 7).Describe(), "gray x bit=0 bits=7");
  EXPECT_EQ(PatternSpec::Flat(0.5).Describe(), "flat level=0.5");
  EXPECT_STREQ(ToString(PatternKind::kGray), "gray");
  EXPECT_STREQ(ToString(Axis::kY), "y");
}

TEST(PatternTest, MarkerIsATwoPixelLineOfPixelFootprintCoverage) {
  // Centred on a pixel centre: that pixel fully lit, its neighbours half, the rest dark; the
  // line's light (sum over columns) is its width, and its centroid is the position.
  const cv::Mat_<float> m = RenderPattern(PatternSpec::Marker(Axis::kX, 640), 1280, 4);
  EXPECT_EQ(m(2, 640), 1.0f);
  EXPECT_EQ(m(2, 639), 0.5f);
  EXPECT_EQ(m(2, 641), 0.5f);
  EXPECT_EQ(m(2, 638), 0.0f);
  EXPECT_EQ(cv::sum(m.row(0))[0], kMarkerLineWidthPx);
  const PatternSpec off = PatternSpec::Marker(Axis::kY, 10.3);
  double sum = 0.0, moment = 0.0;
  for (int v = 0; v < 20; ++v) {
    const double value = PatternValue(off, 3.0, v, 16, 20);
    sum += value;
    moment += value * v;
  }
  EXPECT_NEAR(sum, kMarkerLineWidthPx, 1e-12);
  EXPECT_NEAR(moment / sum, 10.3, 1e-12);  // a box integrated over pixels keeps its centroid
  EXPECT_EQ(off.Describe(), "marker y position=10.3");
  EXPECT_STREQ(ToString(PatternKind::kMarker), "marker");
  std::string why;
  EXPECT_FALSE(PatternSpec::Marker(Axis::kX, NAN).IsValid(&why));
  EXPECT_EQ(why, "position = nan, expected a finite value");
}

}  // namespace
}  // namespace fringe
