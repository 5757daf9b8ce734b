// Names of enum values for files, the CLI and messages: one table per enum, one way to print
// and parse it.
//
//   constexpr NamedValue<Axis> kAxisNames[] = {{Axis::kX, "x"}, {Axis::kY, "y"}};
//   const char* ToString(Axis a) { return NameOf(kAxisNames, a); }
//   Axis ParseAxis(std::string_view s) { return ParseName(kAxisNames, s, "axis"); }
//
// ParseName throws InvalidArgumentError `unknown axis "z" (expected one of x, y)`.
#pragma once

#include "fringe/core/error.h"

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace fringe {

template <typename E>
struct NamedValue {
  E value;
  const char* name;
};

/// The name of `value` in `table`; "unknown" when the table lacks it.
template <typename E, size_t N>
const char* NameOf(const NamedValue<E> (&table)[N], E value) {
  for (const NamedValue<E>& entry : table) {
    if (entry.value == value) return entry.name;
  }
  return "unknown";
}

/// The names of `table`, in order, joined by ", ".
template <typename E, size_t N>
std::string NameList(const NamedValue<E> (&table)[N]) {
  std::string list;
  for (size_t i = 0; i < N; ++i) {
    if (i > 0) list += ", ";
    list += table[i].name;
  }
  return list;
}

/// The value of `table` named `name`. Throws InvalidArgumentError
/// `unknown <what> "<name>" (expected one of <names>)` when none is.
template <typename E, size_t N>
E ParseName(const NamedValue<E> (&table)[N], std::string_view name, std::string_view what) {
  for (const NamedValue<E>& entry : table) {
    if (name == entry.name) return entry.value;
  }
  FRINGE_THROW(InvalidArgumentError)
      << "unknown " << what << " \"" << name << "\" (expected one of " << NameList(table) << ")";
}

/// Every value of `table`, in order.
template <typename E, size_t N>
std::vector<E> AllValues(const NamedValue<E> (&table)[N]) {
  std::vector<E> all;
  all.reserve(N);
  for (const NamedValue<E>& entry : table) all.push_back(entry.value);
  return all;
}

}  // namespace fringe
