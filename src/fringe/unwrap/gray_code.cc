#include "fringe/unwrap/gray_code.h"

#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/core/parallel.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <type_traits>
#include <vector>

namespace fringe {
namespace {

constexpr int kMaxBits = 24;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// stripe = -1 where not ok.
void InvalidateStripes(const uint8_t* __restrict ok, int n, int32_t* __restrict stripe) {
  for (int x = 0; x < n; ++x) stripe[x] = ok[x] != 0 ? stripe[x] : -1;
}

const char* DepthName(int depth) {
  switch (depth) {
    case CV_8U:
      return "CV_8U";
    case CV_8S:
      return "CV_8S";
    case CV_16U:
      return "CV_16U";
    case CV_16S:
      return "CV_16S";
    case CV_32S:
      return "CV_32S";
    case CV_32F:
      return "CV_32F";
    case CV_64F:
      return "CV_64F";
    default:
      return "unknown depth";
  }
}

// Adds one bit to the running stripes of a row: Gray bit g = diff > 0 with diff = I - I_inv
// (or I - threshold), binary bit = previous binary bit XOR g. `ambiguous` counts the bits with
// |diff| < min_contrast; a NaN sample adds kNanBit so the pixel can never be valid.
template <typename T, typename R>
void AccumulateBitRow(const T* __restrict image,
                      const R* __restrict reference,
                      float min_contrast,
                      int n,
                      int32_t* __restrict stripe,
                      uint8_t* __restrict ambiguous) {
  for (int x = 0; x < n; ++x) {
    const float diff = static_cast<float>(image[x]) - static_cast<float>(reference[x]);
    const int32_t g = diff > 0.0f ? 1 : 0;
    const int32_t s = stripe[x];
    stripe[x] = (s << 1) | ((s & 1) ^ g);
    ambiguous[x] += std::fabs(diff) >= min_contrast ? 0 : 1;  // NaN counts as ambiguous
  }
  if constexpr (std::is_floating_point_v<T> || std::is_floating_point_v<R>) {
    constexpr uint8_t kNanBit = 64;  // a NaN sample makes the pixel invalid outright
    for (int x = 0; x < n; ++x) {
      const float diff = static_cast<float>(image[x]) - static_cast<float>(reference[x]);
      if (diff != diff) ambiguous[x] |= kNanBit;
    }
  }
}

template <typename T>
void DecodeRows(std::span<const cv::Mat> bit_images,
                std::span<const cv::Mat> inverted_images,
                const cv::Mat& threshold,
                float min_contrast,
                int max_ambiguous_bits,
                GrayCodeDecode* out) {
  const int cols = out->stripe.cols;
  const bool with_inverted = !inverted_images.empty();
  ParallelForRows(out->stripe.rows, [&](int row_begin, int row_end) {
    for (int y = row_begin; y < row_end; ++y) {
      int32_t* stripe = out->stripe.ptr<int32_t>(y);
      uint8_t* ok = out->valid.ptr<uint8_t>(y);
      std::fill(stripe, stripe + cols, 0);
      std::fill(ok, ok + cols, uint8_t{0});  // counts ambiguous bits first
      for (size_t b = 0; b < bit_images.size(); ++b) {
        const T* image = bit_images[b].ptr<T>(y);
        if (with_inverted) {
          AccumulateBitRow(image, inverted_images[b].ptr<T>(y), min_contrast, cols, stripe, ok);
        } else {
          AccumulateBitRow(image, threshold.ptr<float>(y), min_contrast, cols, stripe, ok);
        }
      }
      // Adjacent Gray codes differ in one bit, so one ambiguous bit (a pixel on a stripe
      // edge) moves the stripe by at most one, which Gray code + phase tolerates.
      for (int x = 0; x < cols; ++x) ok[x] = ok[x] <= max_ambiguous_bits ? 1 : 0;
      InvalidateStripes(ok, cols, stripe);
    }
  });
}

// One row of Gray code + phase unwrapping: t = (Φ_c - φ)/2π in cycles with
// Φ_c/2π = stripe_cycles·s + offset_cycles; m = round(t), Φ = φ + 2πm. Null masks = all valid.
void GrayUnwrapRow(const float* __restrict phi,
                   const uint8_t* __restrict phase_valid,
                   const int32_t* __restrict stripe,
                   const uint8_t* __restrict code_valid,
                   float stripe_cycles,
                   float offset_cycles,
                   int32_t max_stripe,
                   float min_margin,
                   int n,
                   float* __restrict phi_out,
                   float* __restrict margin,
                   uint8_t* __restrict ok) {
  for (int x = 0; x < n; ++x) {
    const float t =
        (stripe_cycles * static_cast<float>(stripe[x]) + offset_cycles) - phi[x] * kInvTwoPiF;
    const float m = std::rint(t);
    const float mg = 0.5f - std::fabs(t - m);
    const float unwrapped = phi[x] + kTwoPiF * m;
    // Bitwise & keeps the loop branch-free (vectorisable).
    const bool good = (stripe[x] >= 0) & (stripe[x] <= max_stripe) & (mg >= min_margin) &
                      (std::fabs(unwrapped) < 3.0e38f);
    ok[x] = good ? 1 : 0;
    phi_out[x] = good ? unwrapped : kNaN;
    margin[x] = good ? mg : kNaN;
  }
  // Masks in separate passes keep the main loop free of null checks.
  if (phase_valid != nullptr || code_valid != nullptr) {
    for (int x = 0; x < n; ++x) {
      const bool good = ok[x] != 0 && (phase_valid == nullptr || phase_valid[x] != 0) &&
                        (code_valid == nullptr || code_valid[x] != 0);
      ok[x] = good ? 1 : 0;
      phi_out[x] = good ? phi_out[x] : kNaN;
      margin[x] = good ? margin[x] : kNaN;
    }
  }
}

}  // namespace

bool GrayCodeOptions::IsValid(std::string* why) const {
  if (!(std::isfinite(min_contrast) && min_contrast >= 0.0f)) {
    std::ostringstream s;
    s << "min_contrast must be finite and >= 0, got " << min_contrast;
    return Fail(why, s.str());
  }
  if (!(min_order_margin >= 0.0f && min_order_margin < 0.5f)) {
    std::ostringstream s;
    s << "min_order_margin must be in [0, 0.5), got " << min_order_margin;
    return Fail(why, s.str());
  }
  if (max_ambiguous_bits < 0 || max_ambiguous_bits > 24) {
    return Fail(why,
                "max_ambiguous_bits must be in [0, 24], got " + std::to_string(max_ambiguous_bits));
  }
  return true;
}

GrayCodeDecode DecodeGrayCode(std::span<const cv::Mat> bit_images,
                              std::span<const cv::Mat> inverted_images,
                              const cv::Mat& threshold,
                              const GrayCodeOptions& options) {
  GrayCodeDecode out;
  DecodeGrayCode(bit_images, inverted_images, threshold, options, &out);
  return out;
}

void DecodeGrayCode(std::span<const cv::Mat> bit_images,
                    std::span<const cv::Mat> inverted_images,
                    const cv::Mat& threshold,
                    const GrayCodeOptions& options,
                    GrayCodeDecode* out) {
  FRINGE_CHECK(out != nullptr) << "DecodeGrayCode: output";
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "DecodeGrayCode: options: " << why;
  FRINGE_CHECK(!bit_images.empty()) << "DecodeGrayCode: no Gray-code bit images given";
  FRINGE_CHECK_LE(bit_images.size(), static_cast<size_t>(kMaxBits))
      << "DecodeGrayCode: number of bit images";
  FRINGE_CHECK(inverted_images.empty() || inverted_images.size() == bit_images.size())
      << "DecodeGrayCode: " << inverted_images.size() << " inverted images for "
      << bit_images.size() << " bit images (give none or one per bit)";
  FRINGE_CHECK(!bit_images[0].empty()) << "DecodeGrayCode: bit image 0 is empty";
  const cv::Size size = bit_images[0].size();
  const int depth = bit_images[0].depth();
  FRINGE_CHECK(depth == CV_8U || depth == CV_16U || depth == CV_32F)
      << "DecodeGrayCode: bit image 0 has depth " << DepthName(depth)
      << ", expected CV_8U, CV_16U or CV_32F";
  auto check_image = [&](const cv::Mat& image, const char* what, size_t i) {
    FRINGE_CHECK(!image.empty()) << "DecodeGrayCode: " << what << " image " << i << " is empty";
    FRINGE_CHECK(image.channels() == 1) << "DecodeGrayCode: " << what << " image " << i << " has "
                                        << image.channels() << " channels, expected 1";
    FRINGE_CHECK(image.size() == size)
        << "DecodeGrayCode: " << what << " image " << i << " is " << image.cols << "x" << image.rows
        << ", bit image 0 is " << size.width << "x" << size.height;
    FRINGE_CHECK(image.depth() == depth)
        << "DecodeGrayCode: " << what << " image " << i << " has depth " << DepthName(image.depth())
        << ", bit image 0 has " << DepthName(depth);
  };
  for (size_t i = 0; i < bit_images.size(); ++i) check_image(bit_images[i], "bit", i);
  for (size_t i = 0; i < inverted_images.size(); ++i) {
    check_image(inverted_images[i], "inverted", i);
  }
  if (inverted_images.empty()) {
    FRINGE_CHECK(!threshold.empty())
        << "DecodeGrayCode: no inverted images, so a threshold map is needed but it is empty";
    FRINGE_CHECK(threshold.type() == CV_32FC1)
        << "DecodeGrayCode: threshold map must be CV_32FC1 (got type " << threshold.type() << ")";
    FRINGE_CHECK(threshold.size() == size)
        << "DecodeGrayCode: threshold map is " << threshold.cols << "x" << threshold.rows
        << ", bit images are " << size.width << "x" << size.height;
  }

  out->stripe.create(size);
  out->valid.create(size);
  out->bits = static_cast<int>(bit_images.size());
  switch (depth) {
    case CV_8U:
      DecodeRows<uint8_t>(bit_images,
                          inverted_images,
                          threshold,
                          options.min_contrast,
                          options.max_ambiguous_bits,
                          out);
      break;
    case CV_16U:
      DecodeRows<uint16_t>(bit_images,
                           inverted_images,
                           threshold,
                           options.min_contrast,
                           options.max_ambiguous_bits,
                           out);
      break;
    default:
      DecodeRows<float>(bit_images,
                        inverted_images,
                        threshold,
                        options.min_contrast,
                        options.max_ambiguous_bits,
                        out);
      break;
  }
}

UnwrappedPhase UnwrapWithGrayCode(const WrappedLevel& wrapped,
                                  const GrayCodeDecode& code,
                                  int bits,
                                  int projector_extent,
                                  const GrayCodeOptions& options) {
  UnwrappedPhase out;
  UnwrapWithGrayCode(wrapped, code, bits, projector_extent, options, &out);
  return out;
}

void UnwrapWithGrayCode(const WrappedLevel& wrapped,
                        const GrayCodeDecode& code,
                        int bits,
                        int projector_extent,
                        const GrayCodeOptions& options,
                        UnwrappedPhase* out) {
  FRINGE_CHECK(out != nullptr) << "UnwrapWithGrayCode: output";
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "UnwrapWithGrayCode: options: " << why;
  FRINGE_CHECK(bits >= 1 && bits <= kMaxBits)
      << "UnwrapWithGrayCode: bits must be in [1, " << kMaxBits << "], got " << bits;
  FRINGE_CHECK_GT(projector_extent, 0) << "UnwrapWithGrayCode: projector_extent (pixels)";
  FRINGE_CHECK(std::isfinite(wrapped.periods) && wrapped.periods > 0.0)
      << "UnwrapWithGrayCode: periods must be finite and > 0, got " << wrapped.periods;
  const double stripes = std::ldexp(1.0, bits);
  FRINGE_CHECK(stripes >= wrapped.periods)
      << "UnwrapWithGrayCode: " << bits << " bits give " << stripes << " stripes for "
      << wrapped.periods << " periods: a stripe is wider than a period, expected 2^bits >= periods";
  FRINGE_CHECK(code.bits == 0 || code.bits == bits)
      << "UnwrapWithGrayCode: the code was decoded with " << code.bits << " bits, not " << bits;
  FRINGE_CHECK(!wrapped.phase.empty()) << "UnwrapWithGrayCode: empty phase map";
  const cv::Size size = wrapped.phase.size();
  FRINGE_CHECK(wrapped.valid.empty() || wrapped.valid.size() == size)
      << "UnwrapWithGrayCode: valid mask is " << wrapped.valid.cols << "x" << wrapped.valid.rows
      << ", phase map is " << size.width << "x" << size.height;
  FRINGE_CHECK(code.stripe.size() == size)
      << "UnwrapWithGrayCode: stripe map is " << code.stripe.cols << "x" << code.stripe.rows
      << ", phase map is " << size.width << "x" << size.height;
  FRINGE_CHECK(code.valid.empty() || code.valid.size() == size)
      << "UnwrapWithGrayCode: code valid mask is " << code.valid.cols << "x" << code.valid.rows
      << ", phase map is " << size.width << "x" << size.height;

  // Φ_c(s) = 2π·periods·((s + 0.5)/2^bits - 0.5/W_p) = a·s + c0; in cycles: t = (Φ_c - φ)/2π.
  const double a_cycles = wrapped.periods / stripes;
  const double c0_cycles = wrapped.periods * (0.5 / stripes - 0.5 / projector_extent);
  const float stripe_cycles = static_cast<float>(a_cycles);
  const float offset_cycles = static_cast<float>(c0_cycles);
  const int32_t max_stripe = static_cast<int32_t>(stripes) - 1;
  const float min_margin = options.min_order_margin;

  out->phase.create(size);
  out->valid.create(size);
  out->order_margin.create(size);
  out->periods = wrapped.periods;
  const int cols = size.width;

  ParallelForRows(size.height, [&](int row_begin, int row_end) {
    for (int y = row_begin; y < row_end; ++y) {
      GrayUnwrapRow(wrapped.phase.ptr<float>(y),
                    wrapped.valid.empty() ? nullptr : wrapped.valid.ptr<uint8_t>(y),
                    code.stripe.ptr<int32_t>(y),
                    code.valid.empty() ? nullptr : code.valid.ptr<uint8_t>(y),
                    stripe_cycles,
                    offset_cycles,
                    max_stripe,
                    min_margin,
                    cols,
                    out->phase.ptr<float>(y),
                    out->order_margin.ptr<float>(y),
                    out->valid.ptr<uint8_t>(y));
    }
  });
}

}  // namespace fringe
