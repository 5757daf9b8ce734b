// `fringe calibrate`: camera + projector calibration from board captures, with a report and a
// verdict (exit code 1 when the verdict is "bad").
#include "fringe/jobs/jobs.h"

#include <nlohmann/json.hpp>

#include <iostream>
#include <memory>
#include <string>

#include "command.h"

namespace fringe::cli {
namespace {

class CalibrateCommand : public Command {
 public:
  const char* name() const override { return "calibrate"; }

  CLI::App* Add(CLI::App& app) override {
    CLI::App* sub = app.add_subcommand(
        name(), "camera + projector calibration from board captures, with a report");
    sub->add_option("captures", captures_, "folder with captures.json (docs/calibration.md)")
        ->required()
        ->check(CLI::ExistingDirectory);
    sub->add_option("-o,--output", output_, "fringe-calibration/1 to write")->required();
    sub->add_option("--report", report_, "report JSON (default: beside the output)");
    sub->add_option(
           "--refinement", job_.refinement, "corner refinement: subpix, point-symmetry or hilbert")
        ->capture_default_str();
    return sub;
  }

  int Run(const CommandContext& context) override {
    job_.captures = captures_;
    job_.output = output_;
    job_.report = report_;
    const nlohmann::json summary = RunCalibrateJob(job_, context.progress);
    if (context.json) {
      std::cout << summary.dump(2) << "\n";
    } else {
      std::cout << summary["summary"].get<std::string>();
      std::cout << "verdict " << summary["verdict"].get<std::string>() << "\n";
      for (const auto& reason : summary["reasons"])
        std::cout << "  " << reason.get<std::string>() << "\n";
    }
    return summary["verdict"] == "bad" ? 1 : 0;
  }

 private:
  CalibrateJob job_;
  std::string captures_, output_, report_;
};

}  // namespace

std::unique_ptr<Command> MakeCalibrateCommand() { return std::make_unique<CalibrateCommand>(); }

}  // namespace fringe::cli
