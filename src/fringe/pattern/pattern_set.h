// Pattern sequences as users ask for them: N-step sinusoids at several frequencies, Gray
// code, flat images, along one or both projector axes.
#pragma once

#include "fringe/pattern/pattern.h"

#include <string>
#include <vector>

namespace fringe {

struct PatternSetOptions {
  std::vector<Axis> axes = {Axis::kX};       ///< x = vertical fringes (coded by column).
  std::vector<double> periods = {1, 8, 64};  ///< sinusoid frequencies, periods per width.
  int steps = 4;                             ///< phase shifts per frequency, 2π/steps apart.
  /// Gray-code bits: 0 = none, -1 = the complementary Gray code of the finest frequency
  /// (2^bits = 2·periods), > 0 = that many bits.
  int gray_bits = 0;
  bool gray_inverted = false;  ///< each Gray image followed by its inverse.
  bool flats = false;          ///< append a white and a black image.
  /// >= 0: after each axis's patterns, a marker line at this projector column (axis x) or row
  /// (axis y), pixels, which makes a spatially unwrapped single frequency absolute. < 0: none.
  double marker_px = -1.0;

  bool IsValid(std::string* why) const;
};

/// The sequence: per axis, sinusoids frequency by frequency, then Gray code; flats last.
/// Throws InvalidArgumentError when the options are invalid.
std::vector<PatternSpec> MakePatternSet(const PatternSetOptions& options);

/// Parses a comma-separated list of positive numbers ("1,8,64"); throws InvalidArgumentError
/// naming `what` on a bad entry.
std::vector<double> ParsePeriodsList(const std::string& text, const std::string& what);
/// "a,b,c" -> finite numbers of any sign (e.g. a velocity). Throws InvalidArgumentError
/// naming `what` for an empty list or entry, or an entry that is not a number.
std::vector<double> ParseNumberList(const std::string& text, const std::string& what);

}  // namespace fringe
