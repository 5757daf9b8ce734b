#include "fringe/io/pattern_json.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <cmath>
#include <numbers>

namespace fringe {
namespace {

using nlohmann::json;

constexpr const char* kContext = "scan.json: images[3].pattern";

TEST(PatternJsonTest, SinusoidRoundTripsExactly) {
  PatternSpec spec;
  spec.kind = PatternKind::kSinusoid;
  spec.axis = Axis::kY;
  spec.periods = 64.5;
  spec.shift = -std::numbers::pi + 2 * std::numbers::pi * 5 / 12;  // not a short decimal
  const PatternSpec back = PatternFromJson(ToJson(spec), kContext);
  EXPECT_EQ(back.kind, PatternKind::kSinusoid);
  EXPECT_EQ(back.axis, Axis::kY);
  EXPECT_EQ(back.periods, spec.periods);
  EXPECT_EQ(back.shift, spec.shift);  // JSON numbers are written with round-trip precision
}

TEST(PatternJsonTest, GrayRoundTripsExactly) {
  PatternSpec spec;
  spec.kind = PatternKind::kGray;
  spec.axis = Axis::kX;
  spec.bit = 6;
  spec.bits = 7;
  spec.inverted = true;
  const PatternSpec back = PatternFromJson(ToJson(spec), kContext);
  EXPECT_EQ(back.kind, PatternKind::kGray);
  EXPECT_EQ(back.axis, Axis::kX);
  EXPECT_EQ(back.bit, 6);
  EXPECT_EQ(back.bits, 7);
  EXPECT_TRUE(back.inverted);
}

TEST(PatternJsonTest, FlatRoundTripsExactly) {
  PatternSpec spec;
  spec.kind = PatternKind::kFlat;
  spec.level = 0.25;
  const PatternSpec back = PatternFromJson(ToJson(spec), kContext);
  EXPECT_EQ(back.kind, PatternKind::kFlat);
  EXPECT_EQ(back.level, 0.25);
}

TEST(PatternJsonTest, WritesOnlyTheKeysOfTheKindKindFirst) {
  PatternSpec flat;
  flat.kind = PatternKind::kFlat;
  flat.level = 0.0;
  EXPECT_EQ(ToOrderedJson(flat).dump(), R"({"kind":"flat","level":0.0})");
  PatternSpec gray;
  gray.kind = PatternKind::kGray;
  gray.bit = 0;
  gray.bits = 7;
  EXPECT_EQ(ToOrderedJson(gray).dump(),
            R"({"kind":"gray","axis":"x","bit":0,"bits":7,"inverted":false})");
  PatternSpec sinusoid;
  sinusoid.kind = PatternKind::kSinusoid;
  sinusoid.periods = 64;
  EXPECT_EQ(ToOrderedJson(sinusoid).dump(),
            R"({"kind":"sinusoid","axis":"x","periods":64.0,"shift":0.0})");
}

TEST(PatternJsonTest, OptionalKeysTakeTheirDefaults) {
  const PatternSpec gray = PatternFromJson(
      json::parse(R"({"kind": "gray", "axis": "y", "bit": 1, "bits": 3})"), kContext);
  EXPECT_FALSE(gray.inverted);
  EXPECT_EQ(gray.axis, Axis::kY);
  const PatternSpec flat = PatternFromJson(json::parse(R"({"kind": "flat"})"), kContext);
  EXPECT_EQ(flat.level, 1.0);
}

TEST(PatternJsonTest, IgnoresUnknownKeysAndAcceptsIntegralFloats) {
  const PatternSpec spec = PatternFromJson(
      json::parse(R"({"kind": "gray", "axis": "x", "bit": 2.0, "bits": 4, "exposure_ms": 8})"),
      kContext);
  EXPECT_EQ(spec.bit, 2);
  EXPECT_EQ(spec.bits, 4);
}

TEST(PatternJsonTest, UnknownKindNamesTheKey) {
  EXPECT_THROW_MSG(PatternFromJson(json::parse(R"({"kind": "dots"})"), kContext),
                   FormatError,
                   "scan.json: images[3].pattern.kind: unknown kind \"dots\" (expected sinusoid, "
                   "gray, flat or marker)");
}

TEST(PatternJsonTest, MissingKeyIsNamed) {
  EXPECT_THROW_MSG(
      PatternFromJson(json::parse(R"({"kind": "sinusoid", "axis": "x", "shift": 0})"), kContext),
      FormatError,
      "scan.json: images[3].pattern.periods: missing required key");
  EXPECT_THROW_MSG(PatternFromJson(json::parse(R"({"axis": "x"})"), kContext),
                   FormatError,
                   "scan.json: images[3].pattern.kind: missing required key");
}

TEST(PatternJsonTest, WrongTypesAreNamed) {
  EXPECT_THROW_MSG(PatternFromJson(json::parse(R"({"kind": "sinusoid", "axis": "x", "periods": "64",
                                      "shift": 0})"),
                                   kContext),
                   FormatError,
                   "pattern.periods: expected a number (got string \"64\")");
  EXPECT_THROW_MSG(
      PatternFromJson(json::parse(R"({"kind": "gray", "axis": "x", "bit": 1.5, "bits": 4})"),
                      kContext),
      FormatError,
      "pattern.bit: expected an integer (got number 1.5)");
  EXPECT_THROW_MSG(PatternFromJson(json::parse(R"({"kind": "gray", "axis": "x", "bit": 1, "bits": 4,
                                      "inverted": 1})"),
                                   kContext),
                   FormatError,
                   "pattern.inverted: expected true or false (got number 1)");
  EXPECT_THROW_MSG(PatternFromJson(json::parse(R"([1, 2])"), kContext),
                   FormatError,
                   "scan.json: images[3].pattern: expected an object (got array of 2)");
}

TEST(PatternJsonTest, OutOfRangeValuesAreNamed) {
  EXPECT_THROW_MSG(PatternFromJson(json::parse(R"({"kind": "sinusoid", "axis": "x", "periods": 0,
                                      "shift": 0})"),
                                   kContext),
                   FormatError,
                   "pattern.periods: must be > 0 (got 0)");
  EXPECT_THROW_MSG(PatternFromJson(json::parse(R"({"kind": "sinusoid", "axis": "x", "periods": -8,
                                      "shift": 0})"),
                                   kContext),
                   FormatError,
                   "pattern.periods: must be > 0 (got -8)");
  EXPECT_THROW_MSG(
      PatternFromJson(json::parse(R"({"kind": "gray", "axis": "x", "bit": 7, "bits": 7})"),
                      kContext),
      FormatError,
      "pattern.bit: must be in [0, bits) = [0, 7) (got 7");
  EXPECT_THROW_MSG(
      PatternFromJson(json::parse(R"({"kind": "gray", "axis": "x", "bit": 0, "bits": 0})"),
                      kContext),
      FormatError,
      "pattern.bits: must be in [1, 24] (got 0)");
  EXPECT_THROW_MSG(PatternFromJson(json::parse(R"({"kind": "sinusoid", "axis": "z", "periods": 8,
                                      "shift": 0})"),
                                   kContext),
                   FormatError,
                   "pattern.axis: unknown axis \"z\" (expected \"x\" or \"y\")");
  EXPECT_THROW_MSG(PatternFromJson(json::parse(R"({"kind": "flat", "level": 1.5})"), kContext),
                   FormatError,
                   "pattern.level: must be in [0, 1] (got 1.5)");
}

TEST(PatternJsonTest, NullShiftMeansUnknownAndRoundTrips) {
  const PatternSpec spec = PatternFromJson(
      json::parse(R"({"kind": "sinusoid", "axis": "x", "periods": 8, "shift": null})"), kContext);
  EXPECT_EQ(spec.kind, PatternKind::kSinusoid);
  EXPECT_FALSE(spec.shift_known);
  EXPECT_EQ(spec.shift, 0.0);
  EXPECT_EQ(ToOrderedJson(spec).dump(),
            R"({"kind":"sinusoid","axis":"x","periods":8.0,"shift":null})");
  EXPECT_FALSE(PatternFromJson(ToJson(spec), kContext).shift_known);
  // A known shift stays known; a string is still an error.
  EXPECT_TRUE(PatternFromJson(json::parse(R"({"kind": "sinusoid", "axis": "x", "periods": 8,
                                             "shift": 1.5})"),
                              kContext)
                  .shift_known);
  EXPECT_THROW_MSG(PatternFromJson(json::parse(R"({"kind": "sinusoid", "axis": "x", "periods": 8,
                                      "shift": "a"})"),
                                   kContext),
                   FormatError,
                   "pattern.shift");
}

TEST(PatternJsonTest, NonFiniteValuesCannotBeWritten) {
  PatternSpec spec;
  spec.kind = PatternKind::kSinusoid;
  spec.periods = std::nan("");
  EXPECT_THROW_MSG(ToJson(spec), InvalidArgumentError, "pattern.periods: cannot write nan");
}

TEST(PatternJsonTest, MarkerRoundTripsWithItsAxisKey) {
  const PatternSpec x =
      PatternFromJson(json::parse(R"({"kind": "marker", "axis": "x", "u": 640})"), kContext);
  EXPECT_EQ(x.kind, PatternKind::kMarker);
  EXPECT_EQ(x.axis, Axis::kX);
  EXPECT_EQ(x.position, 640.0);
  EXPECT_EQ(ToOrderedJson(x).dump(), R"({"kind":"marker","axis":"x","u":640.0})");
  const PatternSpec y = PatternSpec::Marker(Axis::kY, 399.75);
  EXPECT_EQ(ToOrderedJson(y).dump(), R"({"kind":"marker","axis":"y","v":399.75})");
  const PatternSpec back = PatternFromJson(ToJson(y), kContext);
  EXPECT_EQ(back.axis, Axis::kY);
  EXPECT_EQ(back.position, 399.75);
}

TEST(PatternJsonTest, MarkerErrorsNameTheKey) {
  EXPECT_THROW_MSG(
      PatternFromJson(json::parse(R"({"kind": "marker", "axis": "x", "v": 3})"), kContext),
      FormatError,
      "scan.json: images[3].pattern.u: missing required key");
  EXPECT_THROW_MSG(
      PatternFromJson(json::parse(R"({"kind": "marker", "axis": "y", "v": "top"})"), kContext),
      FormatError,
      "scan.json: images[3].pattern.v");
  EXPECT_THROW_MSG(PatternFromJson(json::parse(R"({"kind": "marker", "u": 3})"), kContext),
                   FormatError,
                   "scan.json: images[3].pattern.axis: missing required key");
}

}  // namespace
}  // namespace fringe
