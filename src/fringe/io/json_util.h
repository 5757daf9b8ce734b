// Checked access to JSON values for the io formats: every failure throws FormatError whose
// message names the file and key and what was expected, e.g.
// "calibration.json: camera.width: expected an integer (got string \"1280\")".
//
// A value's name is its parent's name plus the key: a top-level parent is the file name
// followed by ':' ("scan.json:"), so its children are "scan.json: images"; deeper names are
// joined with '.' and '[i]' ("scan.json: images[3].pattern.kind").
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace fringe::io_internal {

/// Reads and parses a JSON file. IoError when it cannot be read; FormatError with the
/// parser's line, column and byte position on a syntax error.
nlohmann::json ReadJsonFile(const std::filesystem::path& path);

/// True when `value` stands for a non-finite number of the file (NaN, Infinity, -Infinity
/// as Python writes them, or a literal that overflows a double); `spelled` gets "NaN",
/// "inf" or "-inf". ReadJsonFile turns such tokens into tagged strings so that errors can
/// name the key they belong to.
bool IsNonFiniteLiteral(const nlohmann::json& value, std::string* spelled);

/// Writes `json` pretty-printed (`indent` spaces) with a trailing newline; IoError naming the
/// path on failure (the folder must exist: see CreateParentFolder in file_util.h). A nlohmann::json
/// (sorted keys) converts implicitly, keeping its order.
void WriteJsonFile(const nlohmann::ordered_json& json,
                   const std::filesystem::path& path,
                   int indent = 1);

/// Name of `key` inside the value named `parent` ("f.json:" + "R" -> "f.json: R",
/// "f.json: camera" + "K" -> "f.json: camera.K").
std::string KeyName(const std::string& parent, std::string_view key);
/// Name of element `index` of the array named `parent` ("f.json: T" -> "f.json: T[2]").
std::string IndexName(const std::string& parent, std::size_t index);

/// Short description of a value for messages: `string "abc"`, `number 1.5`, `array of 3`.
std::string Describe(const nlohmann::json& value);

/// Throws unless `value` (named `name`) is an object / an array (of `size` entries when
/// size >= 0).
void ExpectObject(const nlohmann::json& value, const std::string& name);
void ExpectArray(const nlohmann::json& value, const std::string& name, long size = -1);

/// The member `key` of the object named `parent`; throws "<name>: missing required key".
const nlohmann::json& Require(const nlohmann::json& object,
                              std::string_view key,
                              const std::string& parent);
/// The member `key`, or nullptr when absent.
const nlohmann::json* Find(const nlohmann::json& object, std::string_view key);

/// A finite number (JSON integer or float).
double AsFiniteNumber(const nlohmann::json& value, const std::string& name);
/// An integer; a float with an integral value is accepted.
long AsInteger(const nlohmann::json& value, const std::string& name);
/// Largest magnitude AsInt accepts: an int with room for sums and products of a few fields.
inline constexpr long kMaxIntMagnitude = 1'000'000'000;
/// An integer for an `int` field: AsInteger within ±kMaxIntMagnitude, else
/// "<name>: must be within [-1000000000, 1000000000] (got number 3000000000)".
int AsInt(const nlohmann::json& value, const std::string& name);
/// A JSON integer >= 0 with all 64 bits (a random seed); "<name>: expected an integer >= 0
/// (got number -1)". A float (5.0) is refused: a double cannot hold every 64-bit value.
uint64_t AsUInt64(const nlohmann::json& value, const std::string& name);
std::string AsString(const nlohmann::json& value, const std::string& name);
bool AsBool(const nlohmann::json& value, const std::string& name);

/// An array of finite numbers, any length.
std::vector<double> AsNumbers(const nlohmann::json& value, const std::string& name);

/// The finite number at `key` of the object named `parent`, or `fallback` when the key is
/// absent (for optional keys with a documented default).
double FiniteNumberOr(const nlohmann::json& object,
                      std::string_view key,
                      const std::string& parent,
                      double fallback);

/// Throws "<name>: must be finite (got NaN)", naming the first non-finite literal (see
/// IsNonFiniteLiteral) anywhere inside `value` (named `name`), object keys in sorted order.
/// For documents that refuse NaN and infinity even under keys their reader ignores.
void RejectNonFiniteLiterals(const nlohmann::json& value, const std::string& name);

/// A 3×3 matrix written row by row as [[a, b, c], [d, e, f], [g, h, i]], all finite.
Eigen::Matrix3d AsMatrix3(const nlohmann::json& value, const std::string& name);
/// A 3-vector [x, y, z], all finite.
Eigen::Vector3d AsVector3(const nlohmann::json& value, const std::string& name);

/// JSON for a matrix (row by row) or a vector; throws InvalidArgumentError naming `name`
/// when an entry is not finite (JSON cannot represent NaN or infinity).
nlohmann::ordered_json MatrixToJson(const Eigen::Matrix3d& m, const std::string& name);
nlohmann::ordered_json VectorToJson(const Eigen::Vector3d& v, const std::string& name);
/// Returns `value` when finite, else throws InvalidArgumentError naming `name`.
double FiniteForJson(double value, const std::string& name);

}  // namespace fringe::io_internal
