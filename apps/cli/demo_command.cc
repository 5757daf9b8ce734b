// `fringe demo`: simulate the built-in scene, reconstruct and evaluate it into one folder.
#include "fringe/jobs/jobs.h"

#include <iostream>
#include <memory>
#include <string>

#include "cli_common.h"
#include "command.h"

namespace fringe::cli {
namespace {

class DemoCommand : public Command {
 public:
  const char* name() const override { return "demo"; }

  CLI::App* Add(CLI::App& app) override {
    CLI::App* sub = app.add_subcommand(
        name(), "simulate the built-in scene, reconstruct and evaluate it into one folder");
    sub->add_option("-o,--output", output_, "output folder")->capture_default_str();
    sub->add_option("--noise", job_.noise_sigma_dn, "sensor noise sigma, grey levels")
        ->capture_default_str();
    flags_.Add(sub);
    return sub;
  }

  int Run(const CommandContext& context) override {
    job_.output = output_;
    job_.set = flags_.ToOptions();
    Print(RunDemoJob(job_, context.progress), context.json);
    std::cout << "outputs      " << output_
              << "/ (cloud.ply, xyz.tiff, *.png previews, report.json, scan/)\n";
    return 0;
  }

 private:
  DemoJob job_;
  std::string output_ = "demo-out";
  PatternFlags flags_;
};

}  // namespace

std::unique_ptr<Command> MakeDemoCommand() { return std::make_unique<DemoCommand>(); }

}  // namespace fringe::cli
