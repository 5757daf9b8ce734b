// `fringe calibrate-gamma`: the projector response from captures of a flat target, written
// into a calibration.
#include "fringe/jobs/jobs.h"

#include <memory>
#include <string>

#include "cli_common.h"
#include "command.h"

namespace fringe::cli {
namespace {

class CalibrateGammaCommand : public Command {
 public:
  const char* name() const override { return "calibrate-gamma"; }

  CLI::App* Add(CLI::App& app) override {
    CLI::App* sub = app.add_subcommand(
        name(), "projector response from captures of a flat target, into a calibration");
    sub->add_option("scan", scan_, "scan.json of flat images or >= 8 fringes")
        ->required()
        ->check(CLI::ExistingFile);
    sub->add_option("--calibration", calibration_, "calibration to extend (default: the scan's)");
    sub->add_option("-o,--output", output_, "calibration JSON to write")->required();
    sub->add_option("--lut-size", job_.lut_size, "response samples (0: power law)")
        ->capture_default_str();
    return sub;
  }

  int Run(const CommandContext& context) override {
    job_.scan = scan_;
    job_.calibration = calibration_;
    job_.output = output_;
    Print(RunCalibrateGammaJob(job_, context.progress), true);
    return 0;
  }

 private:
  CalibrateGammaJob job_;
  std::string scan_, calibration_, output_;
};

}  // namespace

std::unique_ptr<Command> MakeCalibrateGammaCommand() {
  return std::make_unique<CalibrateGammaCommand>();
}

}  // namespace fringe::cli
