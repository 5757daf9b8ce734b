// Gray-code decoding and Gray code + phase unwrapping.
//
// Gray code (DESIGN.md §2): stripe s = floor((u + 0.5)·2^bits / W_p) of projector coordinate u
// over the projector extent W_p, code g = s ^ (s >> 1); image `bit` b (0 = most significant)
// shows (g >> (bits-1-b)) & 1, optionally inverted. With 2^bits = 2·periods the stripes are
// half a fringe period wide: the complementary Gray code of a `periods`-period sinusoid.
#pragma once

#include "fringe/unwrap/temporal.h"

#include <opencv2/core.hpp>

#include <cstdint>
#include <span>
#include <string>

namespace fringe {

/// Options of DecodeGrayCode and UnwrapWithGrayCode.
struct GrayCodeOptions {
  /// Decoding: a bit is valid when |I - I_inv| (or |I - threshold|) is at least this, in input
  /// grey levels (8-bit: 0..255, 16-bit: 0..65535, float: the images' units). Default 5 suits
  /// 8-bit images; scale it for 16-bit ones. Must be finite and >= 0.
  float min_contrast = 5.0f;
  /// Decoding: a pixel stays valid with up to this many bits below min_contrast (they keep
  /// their thresholded value). Adjacent Gray codes differ in one bit, so a single ambiguous
  /// bit — a pixel on a stripe edge — can only move the stripe to its neighbour, which
  /// complementary Gray code + phase unwrapping tolerates. 0 = every bit must be clear.
  /// In [0, 24]. Default 1.
  int max_ambiguous_bits = 1;
  /// Unwrapping: pixels whose order margin (distance of (Φ_c - φ)/2π from the nearest .5,
  /// 0..0.5) is below this are marked invalid. 0 (default) keeps every pixel. Must be in
  /// [0, 0.5).
  float min_order_margin = 0.0f;

  /// On failure returns false and says why in `why` (may be null).
  bool IsValid(std::string* why) const;
};

/// Decoded Gray-code stripe indices.
struct GrayCodeDecode {
  cv::Mat_<int32_t> stripe;  ///< H×W, stripe index s in [0, 2^bits) (Gray code converted to
                             ///< binary); -1 where invalid.
  cv::Mat_<uint8_t> valid;   ///< H×W, 1 = every bit had enough contrast.
  int bits = 0;              ///< number of bits decoded (0 = unknown, not checked).
};

/// Decodes `bits` = bit_images.size() Gray-code images (most significant first).
///
/// Each bit: with `inverted_images` (same count, image i the complement of bit image i):
/// bit = I > I_inv, valid when |I - I_inv| >= min_contrast; without (empty span): against
/// `threshold` (H×W CV_32FC1, same units as the images, e.g. (white + black)/2 or the sinusoid
/// offset A): bit = I > threshold, valid when |I - threshold| >= min_contrast. `threshold` is
/// ignored when inverted images are given. Images are single-channel CV_8U, CV_16U or CV_32F,
/// all of one depth and size; a NaN pixel (float input) is invalid. stripe = Gray-to-binary
/// of the bits.
///
/// Throws InvalidArgumentError (naming the image index) for: no bit images, more than 24
/// bits, empty images, a size, depth or channel mismatch, an inverted image count different
/// from the bit count, an empty or wrongly typed/sized threshold without inverted images,
/// invalid options.
GrayCodeDecode DecodeGrayCode(std::span<const cv::Mat> bit_images,
                              std::span<const cv::Mat> inverted_images,
                              const cv::Mat& threshold,
                              const GrayCodeOptions& options = {});

/// As above, writing into caller-owned buffers (reallocated only when their size differs).
void DecodeGrayCode(std::span<const cv::Mat> bit_images,
                    std::span<const cv::Mat> inverted_images,
                    const cv::Mat& threshold,
                    const GrayCodeOptions& options,
                    GrayCodeDecode* out);

/// Absolute phase from a wrapped phase and Gray-code stripes of `bits` bits along the same
/// projector axis of `projector_extent` pixels (W_p for x, H_p for y).
///
/// Stripe s is W_p/2^bits wide with centre u_c = (s + 0.5)·W_p/2^bits - 0.5, whose phase is
/// Φ_c = 2π·periods·u_c/W_p; the order is m = round((Φ_c - φ)/2π) and Φ = φ + 2πm. This is
/// correct while |Φ - Φ_c| < π, i.e. for any stripe no wider than one period; the
/// complementary code 2^bits = 2·periods tolerates a Gray boundary misaligned with the fringes
/// by up to a quarter period. A pixel is valid when both inputs are valid there, its stripe is
/// in [0, 2^bits) and its order margin reaches `min_order_margin`.
///
/// Throws InvalidArgumentError for: bits outside [1, 24], projector_extent <= 0, periods not
/// finite or <= 0, 2^bits < periods (stripes wider than a period), code.bits set and != bits,
/// empty or differently sized maps, invalid options.
UnwrappedPhase UnwrapWithGrayCode(const WrappedLevel& wrapped,
                                  const GrayCodeDecode& code,
                                  int bits,
                                  int projector_extent,
                                  const GrayCodeOptions& options = {});

/// As above, writing into caller-owned buffers. `out` must not alias any input.
void UnwrapWithGrayCode(const WrappedLevel& wrapped,
                        const GrayCodeDecode& code,
                        int bits,
                        int projector_extent,
                        const GrayCodeOptions& options,
                        UnwrappedPhase* out);

}  // namespace fringe
