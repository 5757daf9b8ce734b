// `fringe patterns`: projector pattern PNGs and a scan.json template for the captures.
#include "fringe/jobs/jobs.h"

#include <memory>
#include <string>

#include "cli_common.h"
#include "command.h"

namespace fringe::cli {
namespace {

class PatternsCommand : public Command {
 public:
  const char* name() const override { return "patterns"; }

  CLI::App* Add(CLI::App& app) override {
    CLI::App* sub = app.add_subcommand(
        name(), "write projector pattern PNGs and a scan.json template for the captures");
    flags_.Add(sub);
    sub->add_option("--width", job_.width, "projector width, pixels")->capture_default_str();
    sub->add_option("--height", job_.height, "projector height, pixels")->capture_default_str();
    sub->add_option("--gamma", job_.gamma, "pre-compensate a projector gamma")
        ->capture_default_str();
    sub->add_option("-o,--output", output_, "output folder")->required();
    return sub;
  }

  int Run(const CommandContext& /*context*/) override {
    job_.set = flags_.ToOptions();
    job_.output = output_;
    Print(RunPatternsJob(job_), true);
    return 0;
  }

 private:
  PatternsJob job_;
  PatternFlags flags_;
  std::string output_;
};

}  // namespace

std::unique_ptr<Command> MakePatternsCommand() { return std::make_unique<PatternsCommand>(); }

}  // namespace fringe::cli
