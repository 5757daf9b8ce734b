// PatternSpec <-> JSON, as the "pattern" objects of a fringe-scan/1 manifest
// (docs/formats.md):
//   {"kind": "sinusoid", "axis": "x", "periods": 64, "shift": 0.0}
//   {"kind": "gray", "axis": "x", "bit": 0, "bits": 7, "inverted": false}
//   {"kind": "flat", "level": 1.0}
// Unknown keys are ignored (later minor versions may add some); unknown kinds are errors.
#pragma once

#include "fringe/pattern/pattern.h"

#include <nlohmann/json.hpp>

#include <string>

namespace fringe {

/// The JSON object of `spec`: only the keys of its kind, "kind" first. Throws
/// InvalidArgumentError when a number is not finite (JSON cannot hold it).
nlohmann::ordered_json ToOrderedJson(const PatternSpec& spec);
/// Same content as ToOrderedJson (keys sorted, as nlohmann::json stores them).
nlohmann::json ToJson(const PatternSpec& spec);

/// Parses and validates a pattern object. `context` names the object in messages and keys
/// are appended to it: with context "scan.json: images[3].pattern" a bad kind reads
/// "scan.json: images[3].pattern.kind: unknown kind \"dots\" (expected sinusoid, gray, flat or
/// marker)". Required keys: sinusoid axis, periods (finite, > 0), shift (finite, radians); gray
/// axis, bit, bits (integers, 1 <= bits <= 24, 0 <= bit < bits); optional: gray inverted (default
/// false), flat level (in [0, 1], default 1). Throws FormatError.
PatternSpec PatternFromJson(const nlohmann::json& json, const std::string& context);

}  // namespace fringe
