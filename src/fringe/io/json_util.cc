#include "fringe/io/json_util.h"

#include "fringe/core/error.h"
#include "fringe/io/file_util.h"

#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>

namespace fringe::io_internal {

using nlohmann::json;

namespace {

// Non-finite numbers are not JSON, but Python's json module writes NaN, Infinity and
// -Infinity, and an overflowing literal (1e999) reads as infinity elsewhere. Such tokens
// (outside strings) are replaced by a tagged string so that the key they belong to can be
// named in the error ("camera.K[0][0]: focal length must be finite and > 0 (got NaN)").
constexpr std::string_view kNonFiniteTag =
    "\x1b"
    "fringe-non-finite:";
// The tag as JSON text: a string whose first character is ESC (escaped as \u001b).
constexpr std::string_view kNonFiniteTagJson = "\\u001bfringe-non-finite:";

bool IsWordChar(char c) { return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_'; }

// Returns true and the rewritten text when `text` contains non-finite tokens.
bool ReplaceNonFiniteTokens(const std::string& text, std::string* out) {
  out->clear();
  out->reserve(text.size() + 64);
  bool replaced = false;
  bool in_string = false;
  for (std::size_t i = 0; i < text.size();) {
    const char c = text[i];
    if (in_string) {
      out->push_back(c);
      if (c == '\\' && i + 1 < text.size()) {
        out->push_back(text[i + 1]);
        i += 2;
        continue;
      }
      if (c == '"') in_string = false;
      ++i;
      continue;
    }
    if (c == '"') {
      in_string = true;
      out->push_back(c);
      ++i;
      continue;
    }
    const bool word_start = i == 0 || !IsWordChar(text[i - 1]);
    if (word_start &&
        (c == '-' || c == 'N' || c == 'I' || std::isdigit(static_cast<unsigned char>(c)))) {
      std::size_t end = i;
      while (end < text.size() &&
             (IsWordChar(text[end]) || text[end] == '-' || text[end] == '+' || text[end] == '.')) {
        ++end;
      }
      const std::string token = text.substr(i, end - i);
      std::string spelled;
      if (token == "NaN" || token == "-NaN") {
        spelled = "NaN";
      } else if (token == "Infinity" || token == "-Infinity") {
        spelled = token == "Infinity" ? "inf" : "-inf";
      } else if (c == '-' || std::isdigit(static_cast<unsigned char>(c))) {
        const double value = std::strtod(token.c_str(), nullptr);
        if (std::isinf(value)) spelled = value > 0 ? "inf" : "-inf";
      }
      if (!spelled.empty()) {
        *out += '"';
        *out += kNonFiniteTagJson;
        *out += spelled;
        *out += '"';
        replaced = true;
      } else {
        *out += token;
      }
      i = end;
      continue;
    }
    out->push_back(c);
    ++i;
  }
  return replaced;
}

std::string ParseErrorMessage(const json::exception& e) {
  // e.what() is "[json.exception.parse_error.101] parse error at line L, column C: ...".
  std::string what = e.what();
  if (const auto pos = what.find("] "); pos != std::string::npos) what = what.substr(pos + 2);
  return what;
}

}  // namespace

bool IsNonFiniteLiteral(const json& value, std::string* spelled) {
  if (!value.is_string()) return false;
  const std::string& s = value.get_ref<const std::string&>();
  if (s.rfind(kNonFiniteTag, 0) != 0) return false;
  if (spelled != nullptr) *spelled = s.substr(kNonFiniteTag.size());
  return true;
}

json ReadJsonFile(const std::filesystem::path& path) {
  const std::string file = path.string();
  const std::string text = ReadWholeFile(path, file, "a JSON file");
  try {
    return json::parse(text);
  } catch (const json::exception& e) {
    std::string rewritten;
    if (ReplaceNonFiniteTokens(text, &rewritten)) {
      try {
        return json::parse(rewritten);
      } catch (const json::exception&) {
        // Report the error of the original text below.
      }
    }
    if (const auto* parse_error = dynamic_cast<const json::parse_error*>(&e)) {
      FRINGE_THROW(FormatError) << file << ": invalid JSON (byte " << parse_error->byte
                                << "): " << ParseErrorMessage(e);
    }
    FRINGE_THROW(FormatError) << file << ": invalid JSON: " << ParseErrorMessage(e);
  }
}

void WriteJsonFile(const nlohmann::ordered_json& json_value,
                   const std::filesystem::path& path,
                   int indent) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) FRINGE_THROW(IoError) << path.string() << ": cannot open for writing";
  out << json_value.dump(indent) << '\n';
  out.close();
  if (!out) FRINGE_THROW(IoError) << path.string() << ": write failed";
}

std::string KeyName(const std::string& parent, std::string_view key) {
  if (!parent.empty() && parent.back() == ':') return parent + " " + std::string(key);
  return parent + "." + std::string(key);
}

std::string IndexName(const std::string& parent, std::size_t index) {
  return parent + "[" + std::to_string(index) + "]";
}

std::string Describe(const json& value) {
  switch (value.type()) {
    case json::value_t::null:
      return "null";
    case json::value_t::boolean:
      return value.get<bool>() ? "boolean true" : "boolean false";
    case json::value_t::string: {
      if (std::string spelled; IsNonFiniteLiteral(value, &spelled)) return "non-finite " + spelled;
      std::string s = value.get<std::string>();
      if (s.size() > 40) s = s.substr(0, 37) + "...";
      return "string \"" + s + "\"";
    }
    case json::value_t::number_integer:
    case json::value_t::number_unsigned:
    case json::value_t::number_float:
      return "number " + value.dump();
    case json::value_t::array:
      return "array of " + std::to_string(value.size());
    case json::value_t::object:
      return "object";
    default:
      return "binary";
  }
}

void ExpectObject(const json& value, const std::string& name) {
  if (!value.is_object())
    FRINGE_THROW(FormatError) << name << ": expected an object (got " << Describe(value) << ")";
}

void ExpectArray(const json& value, const std::string& name, long size) {
  if (!value.is_array()) {
    FRINGE_THROW(FormatError) << name << ": expected an array"
                              << (size >= 0 ? " of " + std::to_string(size) : std::string())
                              << " (got " << Describe(value) << ")";
  }
  if (size >= 0 && static_cast<long>(value.size()) != size) {
    FRINGE_THROW(FormatError) << name << ": expected an array of " << size << " (got "
                              << value.size() << " entries)";
  }
}

const json& Require(const json& object, std::string_view key, const std::string& parent) {
  const auto it = object.find(key);
  if (it == object.end())
    FRINGE_THROW(FormatError) << KeyName(parent, key) << ": missing required key";
  return *it;
}

const json* Find(const json& object, std::string_view key) {
  const auto it = object.find(key);
  return it == object.end() ? nullptr : &*it;
}

double AsFiniteNumber(const json& value, const std::string& name) {
  if (std::string spelled; IsNonFiniteLiteral(value, &spelled)) {
    FRINGE_THROW(FormatError) << name << ": must be finite (got " << spelled << ")";
  }
  if (!value.is_number()) {
    FRINGE_THROW(FormatError) << name << ": expected a number (got " << Describe(value) << ")";
  }
  const double x = value.get<double>();
  if (!std::isfinite(x)) FRINGE_THROW(FormatError) << name << ": must be finite (got " << x << ")";
  return x;
}

long AsInteger(const json& value, const std::string& name) {
  if (value.is_number_integer()) return value.get<long>();
  if (value.is_number_float()) {
    const double x = value.get<double>();
    if (std::isfinite(x) && x == std::floor(x) && std::fabs(x) < 9e15) {
      return static_cast<long>(x);
    }
  }
  FRINGE_THROW(FormatError) << name << ": expected an integer (got " << Describe(value) << ")";
}

int AsInt(const json& value, const std::string& name) {
  // AsInteger's long would wrap an unsigned literal above LONG_MAX: refuse those first.
  const bool huge =
      value.is_number_unsigned() && value.get<uint64_t>() > static_cast<uint64_t>(kMaxIntMagnitude);
  const long x = huge ? kMaxIntMagnitude + 1 : AsInteger(value, name);
  if (x < -kMaxIntMagnitude || x > kMaxIntMagnitude) {
    FRINGE_THROW(FormatError) << name << ": must be within [" << -kMaxIntMagnitude << ", "
                              << kMaxIntMagnitude << "] (got " << Describe(value) << ")";
  }
  return static_cast<int>(x);
}

uint64_t AsUInt64(const json& value, const std::string& name) {
  // The parser stores every literal >= 0 as unsigned; a json built in code may hold a signed one.
  if (value.is_number_unsigned()) return value.get<uint64_t>();
  if (value.is_number_integer() && value.get<int64_t>() >= 0) {
    return static_cast<uint64_t>(value.get<int64_t>());
  }
  FRINGE_THROW(FormatError) << name << ": expected an integer >= 0 (got " << Describe(value) << ")";
}

std::string AsString(const json& value, const std::string& name) {
  if (!value.is_string()) {
    FRINGE_THROW(FormatError) << name << ": expected a string (got " << Describe(value) << ")";
  }
  return value.get<std::string>();
}

bool AsBool(const json& value, const std::string& name) {
  if (!value.is_boolean()) {
    FRINGE_THROW(FormatError) << name << ": expected true or false (got " << Describe(value) << ")";
  }
  return value.get<bool>();
}

std::vector<double> AsNumbers(const json& value, const std::string& name) {
  ExpectArray(value, name);
  std::vector<double> out(value.size());
  for (std::size_t i = 0; i < value.size(); ++i)
    out[i] = AsFiniteNumber(value[i], IndexName(name, i));
  return out;
}

double FiniteNumberOr(const json& object,
                      std::string_view key,
                      const std::string& parent,
                      double fallback) {
  const json* value = Find(object, key);
  return value == nullptr ? fallback : AsFiniteNumber(*value, KeyName(parent, key));
}

void RejectNonFiniteLiterals(const json& value, const std::string& name) {
  if (std::string spelled; IsNonFiniteLiteral(value, &spelled)) {
    FRINGE_THROW(FormatError) << name << ": must be finite (got " << spelled << ")";
  }
  if (value.is_object()) {
    for (const auto& [key, member] : value.items())
      RejectNonFiniteLiterals(member, KeyName(name, key));
  } else if (value.is_array()) {
    for (std::size_t i = 0; i < value.size(); ++i)
      RejectNonFiniteLiterals(value[i], IndexName(name, i));
  }
}

Eigen::Matrix3d AsMatrix3(const json& value, const std::string& name) {
  ExpectArray(value, name, 3);
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r) {
    const std::string row_name = IndexName(name, r);
    ExpectArray(value[r], row_name, 3);
    for (int c = 0; c < 3; ++c) m(r, c) = AsFiniteNumber(value[r][c], IndexName(row_name, c));
  }
  return m;
}

Eigen::Vector3d AsVector3(const json& value, const std::string& name) {
  ExpectArray(value, name, 3);
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) v(i) = AsFiniteNumber(value[i], IndexName(name, i));
  return v;
}

double FiniteForJson(double value, const std::string& name) {
  if (!std::isfinite(value)) {
    FRINGE_THROW(InvalidArgumentError)
        << name << ": cannot write " << value << " (JSON holds finite numbers only)";
  }
  return value;
}

nlohmann::ordered_json MatrixToJson(const Eigen::Matrix3d& m, const std::string& name) {
  nlohmann::ordered_json rows = nlohmann::ordered_json::array();
  for (int r = 0; r < 3; ++r) {
    nlohmann::ordered_json row = nlohmann::ordered_json::array();
    for (int c = 0; c < 3; ++c) {
      row.push_back(FiniteForJson(m(r, c), IndexName(IndexName(name, r), c)));
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

nlohmann::ordered_json VectorToJson(const Eigen::Vector3d& v, const std::string& name) {
  nlohmann::ordered_json out = nlohmann::ordered_json::array();
  for (int i = 0; i < 3; ++i) out.push_back(FiniteForJson(v(i), IndexName(name, i)));
  return out;
}

}  // namespace fringe::io_internal
