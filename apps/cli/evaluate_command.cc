// `fringe evaluate`: a reconstruction compared with the ground truth of a simulated scan.
#include "fringe/jobs/jobs.h"

#include <memory>
#include <string>

#include "cli_common.h"
#include "command.h"

namespace fringe::cli {
namespace {

class EvaluateCommand : public Command {
 public:
  const char* name() const override { return "evaluate"; }

  CLI::App* Add(CLI::App& app) override {
    CLI::App* sub = app.add_subcommand(
        name(), "compare a reconstruction with the ground truth of a simulated scan");
    sub->add_option("cloud", cloud_, "PLY cloud or XYZ-map TIFF")
        ->required()
        ->check(CLI::ExistingFile);
    sub->add_option("--truth", truth_, "truth folder written by `fringe simulate`")
        ->required()
        ->check(CLI::ExistingDirectory);
    sub->add_option("--scan", scan_, "scan.json (default: beside the truth folder)");
    sub->add_option("--report", report_, "write the figures as JSON");
    sub->add_option("--error-png", error_png_, "write a false-colour error map");
    sub->add_option("--gross-mm", job_.gross_outlier_mm, "gross outlier distance")
        ->capture_default_str();
    return sub;
  }

  int Run(const CommandContext& context) override {
    job_.cloud = cloud_;
    job_.truth = truth_;
    job_.scan = scan_;
    job_.report = report_;
    job_.error_png = error_png_;
    Print(RunEvaluateJob(job_, context.progress), context.json);
    return 0;
  }

 private:
  EvaluateJob job_;
  std::string cloud_, truth_, scan_, report_, error_png_;
};

}  // namespace

std::unique_ptr<Command> MakeEvaluateCommand() { return std::make_unique<EvaluateCommand>(); }

}  // namespace fringe::cli
