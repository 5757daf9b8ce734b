// Helpers shared by several `fringe` commands: the pattern flags, printing a job's summary,
// joining method names for help texts.
#pragma once

#include "fringe/pattern/pattern_set.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace fringe::cli {

/// The flags that describe a pattern sequence (patterns, simulate, demo).
struct PatternFlags {
  std::string periods = "1,8,64";
  int steps = 4;
  std::string axis = "x";
  std::string gray = "none";
  bool inverted = false;
  bool flats = false;
  double marker = -1.0;

  /// Adds --periods, --steps, --axis, --gray, --gray-inverted, --flats and --marker to `app`.
  void Add(CLI::App* app);
  /// The parsed flags as options; throws InvalidArgumentError on bad --periods or --gray.
  PatternSetOptions ToOptions() const;
};

/// Prints `report` as indented JSON when `json`, else as the few lines of SummarizeReport.
void Print(const nlohmann::json& report, bool json);

/// "a, b, c"; with `last_separator` " or ": "a, b or c".
std::string JoinNames(const std::vector<std::string>& names,
                      const std::string& last_separator = ", ");

}  // namespace fringe::cli
