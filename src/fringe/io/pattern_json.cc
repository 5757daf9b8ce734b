#include "fringe/io/pattern_json.h"

#include "fringe/core/error.h"
#include "fringe/io/json_util.h"

namespace fringe {
namespace {

using nlohmann::json;
using namespace io_internal;

constexpr int kMaxGrayBits = 24;  // PatternSpec::IsValid's limit: 2^24 stripes.

Axis AxisFromJson(const json& object, const std::string& context) {
  const std::string name = KeyName(context, "axis");
  const std::string axis = AsString(Require(object, "axis", context), name);
  if (axis == "x") return Axis::kX;
  if (axis == "y") return Axis::kY;
  FRINGE_THROW(FormatError) << name << ": unknown axis \"" << axis
                            << "\" (expected \"x\" or \"y\")";
}

// The format's spellings (kept here rather than borrowed from ToString so that the file format
// cannot change when a description string does).
const char* KindName(PatternKind kind) {
  switch (kind) {
    case PatternKind::kSinusoid:
      return "sinusoid";
    case PatternKind::kGray:
      return "gray";
    case PatternKind::kFlat:
      return "flat";
    case PatternKind::kMarker:
      return "marker";
  }
  return "flat";
}

const char* AxisName(Axis axis) { return axis == Axis::kY ? "y" : "x"; }

}  // namespace

nlohmann::ordered_json ToOrderedJson(const PatternSpec& spec) {
  nlohmann::ordered_json out;
  out["kind"] = KindName(spec.kind);
  switch (spec.kind) {
    case PatternKind::kSinusoid:
      out["axis"] = AxisName(spec.axis);
      out["periods"] = FiniteForJson(spec.periods, "pattern.periods");
      if (spec.shift_known) {
        out["shift"] = FiniteForJson(spec.shift, "pattern.shift");
      } else {
        out["shift"] = nullptr;  // unknown: estimated from the images (Carré, AIA)
      }
      break;
    case PatternKind::kGray:
      out["axis"] = AxisName(spec.axis);
      out["bit"] = spec.bit;
      out["bits"] = spec.bits;
      out["inverted"] = spec.inverted;
      break;
    case PatternKind::kFlat:
      out["level"] = FiniteForJson(spec.level, "pattern.level");
      break;
    case PatternKind::kMarker:
      out["axis"] = AxisName(spec.axis);
      out[spec.axis == Axis::kY ? "v" : "u"] = FiniteForJson(spec.position, "pattern.position");
      break;
  }
  return out;
}

nlohmann::json ToJson(const PatternSpec& spec) {
  return nlohmann::json::parse(ToOrderedJson(spec).dump());
}

PatternSpec PatternFromJson(const nlohmann::json& object, const std::string& context) {
  ExpectObject(object, context);
  const std::string kind_name = KeyName(context, "kind");
  const std::string kind = AsString(Require(object, "kind", context), kind_name);
  PatternSpec spec;
  if (kind == "sinusoid") {
    spec.kind = PatternKind::kSinusoid;
    spec.axis = AxisFromJson(object, context);
    const std::string periods_name = KeyName(context, "periods");
    spec.periods = AsFiniteNumber(Require(object, "periods", context), periods_name);
    if (!(spec.periods > 0)) {
      FRINGE_THROW(FormatError) << periods_name << ": must be > 0 (got " << spec.periods << ")";
    }
    const json& shift = Require(object, "shift", context);
    if (shift.is_null()) {
      spec.shift = 0.0;  // unknown: estimated from the images (Carré, AIA)
      spec.shift_known = false;
    } else {
      spec.shift = AsFiniteNumber(shift, KeyName(context, "shift"));
    }
  } else if (kind == "gray") {
    spec.kind = PatternKind::kGray;
    spec.axis = AxisFromJson(object, context);
    const std::string bit_name = KeyName(context, "bit");
    const std::string bits_name = KeyName(context, "bits");
    const long bits = AsInteger(Require(object, "bits", context), bits_name);
    const long bit = AsInteger(Require(object, "bit", context), bit_name);
    if (bits < 1 || bits > kMaxGrayBits) {
      FRINGE_THROW(FormatError) << bits_name << ": must be in [1, " << kMaxGrayBits << "] (got "
                                << bits << ")";
    }
    if (bit < 0 || bit >= bits) {
      FRINGE_THROW(FormatError) << bit_name << ": must be in [0, bits) = [0, " << bits << ") (got "
                                << bit << "; bit 0 is the most significant)";
    }
    spec.bits = static_cast<int>(bits);
    spec.bit = static_cast<int>(bit);
    if (const json* inverted = Find(object, "inverted")) {
      spec.inverted = AsBool(*inverted, KeyName(context, "inverted"));
    }
  } else if (kind == "flat") {
    spec.kind = PatternKind::kFlat;
    if (const json* level = Find(object, "level")) {
      const std::string level_name = KeyName(context, "level");
      spec.level = AsFiniteNumber(*level, level_name);
      if (spec.level < 0.0 || spec.level > 1.0) {
        FRINGE_THROW(FormatError) << level_name << ": must be in [0, 1] (got " << spec.level << ")";
      }
    }
  } else if (kind == "marker") {
    // A line at projector column "u" (axis x) or row "v" (axis y).
    spec.kind = PatternKind::kMarker;
    spec.axis = AxisFromJson(object, context);
    const char* key = spec.axis == Axis::kY ? "v" : "u";
    spec.position = AsFiniteNumber(Require(object, key, context), KeyName(context, key));
  } else {
    FRINGE_THROW(FormatError) << kind_name << ": unknown kind \"" << kind
                              << "\" (expected sinusoid, gray, flat or marker)";
  }
  std::string why;
  if (!spec.IsValid(&why)) FRINGE_THROW(FormatError) << context << ": " << why;
  return spec;
}

}  // namespace fringe
