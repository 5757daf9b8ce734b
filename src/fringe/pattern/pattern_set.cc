#include "fringe/pattern/pattern_set.h"

#include "fringe/core/error.h"

#include <cmath>
#include <sstream>

namespace fringe {

bool PatternSetOptions::IsValid(std::string* why) const {
  if (axes.empty()) return Fail(why, "axes: at least one axis is needed");
  if (periods.empty()) return Fail(why, "periods: at least one frequency is needed");
  for (double p : periods) {
    if (!(p > 0.0) || !std::isfinite(p)) return Fail(why, "periods: each must be finite and > 0");
  }
  if (steps < 3) return Fail(why, "steps: at least 3 phase shifts per frequency are needed");
  if (gray_bits < -1 || gray_bits > 24) return Fail(why, "gray_bits: expected -1, 0 or 1..24");
  if (!std::isfinite(marker_px)) return Fail(why, "marker_px: must be finite (< 0 = no marker)");
  return true;
}

std::vector<PatternSpec> MakePatternSet(const PatternSetOptions& options) {
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "pattern set: " << why;
  std::vector<PatternSpec> patterns;
  for (Axis axis : options.axes) {
    const auto sinusoids = MakeSinusoidSet(axis, options.periods, options.steps);
    patterns.insert(patterns.end(), sinusoids.begin(), sinusoids.end());
    if (options.gray_bits != 0) {
      double finest = 0.0;
      for (double p : options.periods) finest = std::max(finest, p);
      const int bits = options.gray_bits == -1 ? ComplementaryGrayBits(finest) : options.gray_bits;
      const auto gray = MakeGrayCodeSet(axis, bits, options.gray_inverted);
      patterns.insert(patterns.end(), gray.begin(), gray.end());
    }
    if (options.marker_px >= 0.0) patterns.push_back(PatternSpec::Marker(axis, options.marker_px));
  }
  if (options.flats) {
    patterns.push_back(PatternSpec::Flat(1.0));
    patterns.push_back(PatternSpec::Flat(0.0));
  }
  return patterns;
}

std::vector<double> ParseNumberList(const std::string& text, const std::string& what) {
  FRINGE_CHECK(text.empty() || (text.back() != ',' && text.front() != ','))
      << what << ": empty entry in \"" << text << "\"";
  std::vector<double> values;
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) {
    size_t used = 0;
    double value = 0.0;
    try {
      value = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    FRINGE_CHECK(used > 0 && used == item.size() && std::isfinite(value))
        << what << ": \"" << item << "\" is not a number (in \"" << text << "\")";
    values.push_back(value);
  }
  FRINGE_CHECK(!values.empty()) << what << ": empty list";
  return values;
}

std::vector<double> ParsePeriodsList(const std::string& text, const std::string& what) {
  const std::vector<double> values = ParseNumberList(text, what);
  for (double value : values) {
    FRINGE_CHECK(value > 0.0) << what << ": \"" << value << "\" is not a positive number (in \""
                              << text << "\")";
  }
  return values;
}

}  // namespace fringe
