// Projector patterns: sinusoids, Gray code and flat images, as DESIGN.md §2 defines them.
//
// A pattern value is in [0, 1]. A sinusoid with `periods` periods across the projector width
// W_p along x is P(u) = 0.5 + 0.5 cos(2π·periods·u/W_p + shift), u = projector column with
// pixel centres at integers (rows v and H_p along y). Gray code: stripe s = floor((u + 0.5)·
// 2^bits / W_p), code g = s ^ (s >> 1); image `bit` b (0 = most significant) shows
// (g >> (bits-1-b)) & 1, inverted when `inverted`. With 2^bits = 2·periods the Gray code is
// the complementary Gray code of a `periods`-period sinusoid.
#pragma once

#include <opencv2/core.hpp>

#include <span>
#include <string>
#include <vector>

namespace fringe {

enum class PatternKind { kSinusoid, kGray, kFlat, kMarker };

/// Width of a marker line, projector pixels (the line covers [position - 1, position + 1]).
inline constexpr double kMarkerLineWidthPx = 2.0;
enum class Axis { kX, kY };

/// What one projector image shows. Only the fields of its `kind` are meaningful.
struct PatternSpec {
  PatternKind kind = PatternKind::kFlat;
  Axis axis = Axis::kX;  ///< sinusoid, gray: direction the value varies along.
  double periods = 1.0;  ///< sinusoid: periods across the projector width (or height).
  double shift = 0.0;    ///< sinusoid: phase shift, radians.
  /// sinusoid: false when the shift is unknown to the reconstruction (a piezo shifter, a
  /// manifest with "shift": null): methods that estimate the shifts (Carré, AIA) then apply.
  /// `shift` still drives rendering (the simulator projects it) but is not written out.
  bool shift_known = true;
  int bit = 0;            ///< gray: 0 = most significant bit.
  int bits = 1;           ///< gray: number of bits; 2^bits stripes across the projector.
  bool inverted = false;  ///< gray: shows the complement of the bit.
  double level = 1.0;     ///< flat: value in [0, 1].
  /// marker: centre of a bright line kMarkerLineWidthPx wide, projector column u (axis x) or
  /// row v (axis y); each projector pixel shows the fraction of its footprint
  /// [c - 0.5, c + 0.5] the line covers (1 inside, 0 off the line). Finite.
  double position = 0.0;

  static PatternSpec Sinusoid(Axis axis, double periods, double shift);
  static PatternSpec Gray(Axis axis, int bit, int bits, bool inverted = false);
  static PatternSpec Flat(double level);
  static PatternSpec Marker(Axis axis, double position);

  /// Checks the fields of its kind (periods > 0 and finite, 0 <= bit < bits <= 24, level in
  /// [0, 1], marker position finite); on failure returns false and says why.
  bool IsValid(std::string* why) const;
  /// One-line description, e.g. "sinusoid x periods=64 shift=1.5708".
  std::string Describe() const;
};

const char* ToString(PatternKind kind);
const char* ToString(Axis axis);

/// Gray-code stripe index of projector coordinate `coord` (column for x, row for y) over
/// `extent` pixels: floor((coord + 0.5)·2^bits / extent), clamped to [0, 2^bits).
int GrayStripe(double coord, int extent, int bits);

/// Value in [0, 1] of `spec` at projector pixel coordinates (u, v) (continuous; pixel
/// centres at integers) for a projector of width × height pixels.
double PatternValue(const PatternSpec& spec, double u, double v, int width, int height);

/// The pattern as a width × height float image in [0, 1].
cv::Mat_<float> RenderPattern(const PatternSpec& spec, int width, int height);

/// The pattern as an 8-bit image, value·255 rounded, after gamma pre-compensation:
/// out = round(255·value^(1/gamma)) (gamma = 1: none).
cv::Mat_<uint8_t> RenderPattern8(const PatternSpec& spec,
                                 int width,
                                 int height,
                                 double gamma = 1.0);

/// `steps` equally shifted sinusoids (shift_k = 2πk/steps) for each entry of `periods`,
/// frequency by frequency in the order given.
std::vector<PatternSpec> MakeSinusoidSet(Axis axis, std::span<const double> periods, int steps);

/// The `bits` Gray-code images, most significant first; with `with_inverted`, each followed
/// by its inverted image.
std::vector<PatternSpec> MakeGrayCodeSet(Axis axis, int bits, bool with_inverted);

/// Number of bits of the complementary Gray code of a `periods`-period sinusoid:
/// 2^bits = 2·periods. Throws InvalidArgumentError when 2·periods is not a power of two.
int ComplementaryGrayBits(double periods);

}  // namespace fringe
