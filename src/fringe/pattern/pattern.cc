#include "fringe/pattern/pattern.h"

#include "fringe/core/error.h"
#include "fringe/core/names.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

namespace fringe {
namespace {

constexpr int kMaxGrayBits = 24;

void CheckSpec(const PatternSpec& spec, const char* function) {
  std::string why;
  if (!spec.IsValid(&why)) {
    FRINGE_THROW(InvalidArgumentError) << function << ": " << spec.Describe() << ": " << why;
  }
}

void CheckSize(int width, int height, const char* function) {
  if (width <= 0 || height <= 0) {
    FRINGE_THROW(InvalidArgumentError) << function << ": projector size " << width << "x" << height
                                       << ", expected positive width and height";
  }
}

// Value of a valid spec at coordinate `coord` along its axis (extent pixels along it).
double ProfileValue(const PatternSpec& spec, double coord, int extent) {
  switch (spec.kind) {
    case PatternKind::kSinusoid:
      return 0.5 +
             0.5 * std::cos(2.0 * std::numbers::pi * spec.periods * coord / extent + spec.shift);
    case PatternKind::kGray: {
      const int s = GrayStripe(coord, extent, spec.bits);
      const int g = s ^ (s >> 1);
      const int value = (g >> (spec.bits - 1 - spec.bit)) & 1;
      return spec.inverted ? 1.0 - value : static_cast<double>(value);
    }
    case PatternKind::kFlat:
      return spec.level;
    case PatternKind::kMarker: {
      // Fraction of the pixel footprint [coord - 0.5, coord + 0.5] inside the line.
      const double lo = std::max(coord - 0.5, spec.position - 0.5 * kMarkerLineWidthPx);
      const double hi = std::min(coord + 0.5, spec.position + 0.5 * kMarkerLineWidthPx);
      return std::clamp(hi - lo, 0.0, 1.0);
    }
  }
  return 0.0;
}

// The 1-D profile of a valid spec along its axis at the pixel centres 0..extent-1.
std::vector<double> Profile(const PatternSpec& spec, int extent) {
  std::vector<double> profile(extent);
  for (int i = 0; i < extent; ++i) profile[i] = ProfileValue(spec, i, extent);
  return profile;
}

// Fills a width x height image whose value depends only on the coordinate along `axis`.
template <typename T, typename Convert>
cv::Mat_<T> RenderProfile(const PatternSpec& spec, int width, int height, Convert convert) {
  const bool along_x = spec.kind == PatternKind::kFlat || spec.axis == Axis::kX;
  const std::vector<double> profile = Profile(spec, along_x ? width : height);
  cv::Mat_<T> image(height, width);
  for (int y = 0; y < height; ++y) {
    T* row = image.template ptr<T>(y);
    if (along_x) {
      for (int x = 0; x < width; ++x) row[x] = convert(profile[x]);
    } else {
      std::fill(row, row + width, convert(profile[y]));
    }
  }
  return image;
}

}  // namespace

PatternSpec PatternSpec::Sinusoid(Axis axis, double periods, double shift) {
  PatternSpec spec;
  spec.kind = PatternKind::kSinusoid;
  spec.axis = axis;
  spec.periods = periods;
  spec.shift = shift;
  return spec;
}

PatternSpec PatternSpec::Gray(Axis axis, int bit, int bits, bool inverted) {
  PatternSpec spec;
  spec.kind = PatternKind::kGray;
  spec.axis = axis;
  spec.bit = bit;
  spec.bits = bits;
  spec.inverted = inverted;
  return spec;
}

PatternSpec PatternSpec::Flat(double level) {
  PatternSpec spec;
  spec.kind = PatternKind::kFlat;
  spec.level = level;
  return spec;
}

PatternSpec PatternSpec::Marker(Axis axis, double position) {
  PatternSpec spec;
  spec.kind = PatternKind::kMarker;
  spec.axis = axis;
  spec.position = position;
  return spec;
}

bool PatternSpec::IsValid(std::string* why) const {
  if (axis != Axis::kX && axis != Axis::kY) return Fail(why, "axis is neither x nor y");
  switch (kind) {
    case PatternKind::kSinusoid:
      if (!(std::isfinite(periods) && periods > 0.0)) {
        std::ostringstream s;
        s << "periods = " << periods << ", expected a finite value > 0";
        return Fail(why, s.str());
      }
      if (!std::isfinite(shift)) {
        std::ostringstream s;
        s << "shift = " << shift << ", expected a finite value";
        return Fail(why, s.str());
      }
      return true;
    case PatternKind::kGray:
      if (bits < 1 || bits > kMaxGrayBits) {
        std::ostringstream s;
        s << "bits = " << bits << ", expected 1 <= bits <= " << kMaxGrayBits;
        return Fail(why, s.str());
      }
      if (bit < 0 || bit >= bits) {
        std::ostringstream s;
        s << "bit = " << bit << ", expected 0 <= bit < bits = " << bits;
        return Fail(why, s.str());
      }
      return true;
    case PatternKind::kFlat:
      if (!(level >= 0.0 && level <= 1.0)) {
        std::ostringstream s;
        s << "level = " << level << ", expected a value in [0, 1]";
        return Fail(why, s.str());
      }
      return true;
    case PatternKind::kMarker:
      if (!std::isfinite(position)) {
        std::ostringstream s;
        s << "position = " << position << ", expected a finite value";
        return Fail(why, s.str());
      }
      return true;
  }
  return Fail(why, "unknown pattern kind");
}

std::string PatternSpec::Describe() const {
  std::ostringstream s;
  s << ToString(kind);
  switch (kind) {
    case PatternKind::kSinusoid:
      s << " " << ToString(axis) << " periods=" << periods << " shift=" << shift;
      if (!shift_known) s << " (unknown)";
      break;
    case PatternKind::kGray:
      s << " " << ToString(axis) << " bit=" << bit << " bits=" << bits;
      if (inverted) s << " inverted";
      break;
    case PatternKind::kFlat:
      s << " level=" << level;
      break;
    case PatternKind::kMarker:
      s << " " << ToString(axis) << " position=" << position;
      break;
  }
  return s.str();
}

namespace {

constexpr NamedValue<PatternKind> kPatternKindNames[] = {{PatternKind::kSinusoid, "sinusoid"},
                                                         {PatternKind::kGray, "gray"},
                                                         {PatternKind::kFlat, "flat"},
                                                         {PatternKind::kMarker, "marker"}};
constexpr NamedValue<Axis> kAxisNames[] = {{Axis::kX, "x"}, {Axis::kY, "y"}};

}  // namespace

const char* ToString(PatternKind kind) { return NameOf(kPatternKindNames, kind); }

const char* ToString(Axis axis) { return NameOf(kAxisNames, axis); }

int GrayStripe(double coord, int extent, int bits) {
  if (extent <= 0) {
    FRINGE_THROW(InvalidArgumentError) << "GrayStripe: extent = " << extent << ", expected > 0";
  }
  if (bits < 1 || bits > kMaxGrayBits) {
    FRINGE_THROW(InvalidArgumentError)
        << "GrayStripe: bits = " << bits << ", expected 1 <= bits <= " << kMaxGrayBits;
  }
  if (!std::isfinite(coord)) {
    FRINGE_THROW(InvalidArgumentError)
        << "GrayStripe: coordinate " << coord << ", expected a finite value";
  }
  const int stripes = 1 << bits;
  const double s = std::floor((coord + 0.5) * stripes / extent);
  return static_cast<int>(std::clamp(s, 0.0, static_cast<double>(stripes - 1)));
}

double PatternValue(const PatternSpec& spec, double u, double v, int width, int height) {
  CheckSpec(spec, "PatternValue");
  CheckSize(width, height, "PatternValue");
  if (!std::isfinite(u) || !std::isfinite(v)) return std::numeric_limits<double>::quiet_NaN();
  if (spec.kind == PatternKind::kFlat) return spec.level;
  return spec.axis == Axis::kX ? ProfileValue(spec, u, width) : ProfileValue(spec, v, height);
}

cv::Mat_<float> RenderPattern(const PatternSpec& spec, int width, int height) {
  CheckSpec(spec, "RenderPattern");
  CheckSize(width, height, "RenderPattern");
  return RenderProfile<float>(
      spec, width, height, [](double value) { return static_cast<float>(value); });
}

cv::Mat_<uint8_t> RenderPattern8(const PatternSpec& spec, int width, int height, double gamma) {
  CheckSpec(spec, "RenderPattern8");
  CheckSize(width, height, "RenderPattern8");
  if (!(std::isfinite(gamma) && gamma > 0.0)) {
    FRINGE_THROW(InvalidArgumentError)
        << "RenderPattern8: gamma = " << gamma << ", expected a finite value > 0";
  }
  const double inverse_gamma = 1.0 / gamma;
  return RenderProfile<uint8_t>(spec, width, height, [inverse_gamma](double value) {
    const double compensated = std::pow(std::clamp(value, 0.0, 1.0), inverse_gamma);
    return static_cast<uint8_t>(std::lround(255.0 * compensated));
  });
}

std::vector<PatternSpec> MakeSinusoidSet(Axis axis, std::span<const double> periods, int steps) {
  if (periods.empty()) {
    FRINGE_THROW(InvalidArgumentError) << "MakeSinusoidSet: no periods given";
  }
  if (steps < 1) {
    FRINGE_THROW(InvalidArgumentError) << "MakeSinusoidSet: steps = " << steps << ", expected >= 1";
  }
  std::vector<PatternSpec> set;
  set.reserve(periods.size() * steps);
  for (size_t f = 0; f < periods.size(); ++f) {
    for (int k = 0; k < steps; ++k) {
      set.push_back(PatternSpec::Sinusoid(axis, periods[f], 2.0 * std::numbers::pi * k / steps));
      std::string why;
      if (!set.back().IsValid(&why)) {
        FRINGE_THROW(InvalidArgumentError) << "MakeSinusoidSet: periods[" << f << "]: " << why;
      }
    }
  }
  return set;
}

std::vector<PatternSpec> MakeGrayCodeSet(Axis axis, int bits, bool with_inverted) {
  if (bits < 1 || bits > kMaxGrayBits) {
    FRINGE_THROW(InvalidArgumentError)
        << "MakeGrayCodeSet: bits = " << bits << ", expected 1 <= bits <= " << kMaxGrayBits;
  }
  std::vector<PatternSpec> set;
  set.reserve(with_inverted ? 2 * bits : bits);
  for (int b = 0; b < bits; ++b) {
    set.push_back(PatternSpec::Gray(axis, b, bits, false));
    if (with_inverted) set.push_back(PatternSpec::Gray(axis, b, bits, true));
  }
  return set;
}

int ComplementaryGrayBits(double periods) {
  if (!(std::isfinite(periods) && periods >= 1.0)) {
    FRINGE_THROW(InvalidArgumentError)
        << "ComplementaryGrayBits: periods = " << periods << ", expected a finite value >= 1";
  }
  const double stripes = 2.0 * periods;
  int exponent = 0;
  const double mantissa = std::frexp(stripes, &exponent);  // stripes = mantissa * 2^exponent
  if (mantissa != 0.5) {
    FRINGE_THROW(InvalidArgumentError)
        << "ComplementaryGrayBits: 2*periods = " << stripes << " is not a power of two";
  }
  const int bits = exponent - 1;
  if (bits > kMaxGrayBits) {
    FRINGE_THROW(InvalidArgumentError)
        << "ComplementaryGrayBits: periods = " << periods << " needs " << bits << " bits, at most "
        << kMaxGrayBits << " supported";
  }
  return bits;
}

}  // namespace fringe
