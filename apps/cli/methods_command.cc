// `fringe methods`: the phase retrieval and spatial unwrapping method tables, one line per
// method (what --phase-method and --spatial-method accept, and what each needs).
#include "fringe/phase/phase_method.h"
#include "fringe/unwrap/spatial.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <numbers>
#include <string>

#include "command.h"

namespace fringe::cli {
namespace {

std::string FramesText(const PhaseMethodInfo& m) {
  std::string frames = std::to_string(m.min_frames);
  if (m.max_frames == 0) frames += "+";
  if (m.max_frames > m.min_frames) frames += "-" + std::to_string(m.max_frames);
  switch (m.extra) {
    case PhaseExtraImage::kNone:
      break;
    case PhaseExtraImage::kMeanFlat:
      frames += " + flat";
      break;
    case PhaseExtraImage::kOrthogonalPartner:
      frames += " + orthogonal";
      break;
  }
  return frames;
}

std::string ShiftsText(const PhaseMethodInfo& m) {
  if (!m.uses_shifts) return "none";
  if (m.step_rad > 0.0) {
    char step[32];
    std::snprintf(step, sizeof step, "s0+k*%.0fdeg", m.step_rad * 180.0 / std::numbers::pi);
    return step;
  }
  return m.estimates_shifts ? "unknown ok" : "any known";
}

class MethodsCommand : public Command {
 public:
  const char* name() const override { return "methods"; }

  CLI::App* Add(CLI::App& app) override {
    return app.add_subcommand(name(),
                              "list the phase retrieval and spatial unwrapping methods (the "
                              "names --phase-method and --spatial-method accept)");
  }

  int Run(const CommandContext& context) override {
    if (context.json) {
      nlohmann::ordered_json out = {{"phase_methods", nlohmann::ordered_json::array()},
                                    {"spatial_methods", nlohmann::ordered_json::array()}};
      for (const PhaseMethodInfo& m : PhaseMethods()) {
        out["phase_methods"].push_back({{"name", m.name},
                                        {"frames", FramesText(m)},
                                        {"shifts", ShiftsText(m)},
                                        {"options", m.options},
                                        {"summary", m.summary}});
      }
      for (const SpatialMethodInfo& m : SpatialMethods()) {
        out["spatial_methods"].push_back({{"name", m.name},
                                          {"uses_quality", m.uses_quality},
                                          {"options", m.options},
                                          {"summary", m.summary}});
      }
      std::cout << out.dump(2) << "\n";
      return 0;
    }
    std::printf("phase methods (--phase-method)\n");
    std::printf("  %-15s %-16s %-14s %s\n", "name", "frames", "shifts", "summary");
    for (const PhaseMethodInfo& m : PhaseMethods()) {
      std::printf("  %-15s %-16s %-14s %s%s%s\n",
                  m.name,
                  FramesText(m).c_str(),
                  ShiftsText(m).c_str(),
                  m.summary,
                  *m.options ? "; options: " : "",
                  m.options);
    }
    std::printf("\nspatial unwrapping methods (--spatial-method, with --unwrap spatial)\n");
    std::printf("  %-12s %-8s %s\n", "name", "quality", "summary");
    for (const SpatialMethodInfo& m : SpatialMethods()) {
      std::printf("  %-12s %-8s %s%s%s\n",
                  m.name,
                  m.uses_quality ? "yes" : "no",
                  m.summary,
                  *m.options ? "; options: " : "",
                  m.options);
    }
    return 0;
  }
};

}  // namespace

std::unique_ptr<Command> MakeMethodsCommand() { return std::make_unique<MethodsCommand>(); }

}  // namespace fringe::cli
