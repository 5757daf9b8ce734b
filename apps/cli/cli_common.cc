// Helpers shared by several `fringe` commands (see cli_common.h).
#include "cli_common.h"

#include "fringe/core/error.h"
#include "fringe/jobs/jobs.h"

#include <exception>
#include <iostream>

namespace fringe::cli {

void PatternFlags::Add(CLI::App* app) {
  app->add_option("--periods", periods, "sinusoid frequencies, periods per projector width")
      ->capture_default_str();
  app->add_option("--steps", steps, "phase shifts per frequency (>= 3)")->capture_default_str();
  app->add_option("--axis", axis, "fringe axis: x (vertical fringes), y, or xy")
      ->check(CLI::IsMember({"x", "y", "xy"}))
      ->capture_default_str();
  app->add_option("--gray",
                  gray,
                  "Gray code: none, complementary (2^bits = 2 x finest periods) or a bit count")
      ->capture_default_str();
  app->add_flag("--gray-inverted", inverted, "follow each Gray image by its inverse");
  app->add_flag("--flats", flats, "append a white and a black image");
  app->add_option("--marker",
                  marker,
                  "append a marker line at this projector column (row for y), for spatial "
                  "unwrapping of a single frequency");
}

PatternSetOptions PatternFlags::ToOptions() const {
  PatternSetOptions set;
  set.axes.clear();
  if (axis.find('x') != std::string::npos) set.axes.push_back(Axis::kX);
  if (axis.find('y') != std::string::npos) set.axes.push_back(Axis::kY);
  set.periods = ParsePeriodsList(periods, "--periods");
  set.steps = steps;
  if (gray == "none") {
    set.gray_bits = 0;
  } else if (gray == "complementary") {
    set.gray_bits = -1;
  } else {
    try {
      set.gray_bits = std::stoi(gray);
    } catch (const std::exception&) {
      FRINGE_THROW(InvalidArgumentError)
          << "--gray \"" << gray << "\": expected none, complementary or a number of bits";
    }
  }
  set.gray_inverted = inverted;
  set.flats = flats;
  set.marker_px = marker;
  return set;
}

void Print(const nlohmann::json& report, bool json) {
  if (json) {
    std::cout << report.dump(2) << "\n";
  } else {
    std::cout << SummarizeReport(report);
  }
}

std::string JoinNames(const std::vector<std::string>& names, const std::string& last_separator) {
  std::string joined;
  for (size_t i = 0; i < names.size(); ++i) {
    if (i > 0) joined += i + 1 == names.size() ? last_separator : ", ";
    joined += names[i];
  }
  return joined;
}

}  // namespace fringe::cli
