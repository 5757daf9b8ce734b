// `fringe simulate`: a virtual scan (fringe-scan/1 + ground truth) of a built-in or JSON scene.
#include "fringe/core/error.h"
#include "fringe/jobs/jobs.h"

#include <iostream>
#include <memory>
#include <string>

#include "cli_common.h"
#include "command.h"

namespace fringe::cli {
namespace {

class SimulateCommand : public Command {
 public:
  const char* name() const override { return "simulate"; }

  CLI::App* Add(CLI::App& app) override {
    CLI::App* sub =
        app.add_subcommand(name(), "render a virtual scan (fringe-scan/1 + ground truth)");
    sub->add_option("--scene", job_.scene, "built-in scene name or scene JSON file")
        ->capture_default_str();
    flags_.Add(sub);
    sub->add_option("--noise",
                    job_.noise_sigma_dn,
                    "Gaussian sensor noise sigma, grey levels (default: the scene's)");
    sub->add_option("--bit-depth",
                    job_.bit_depth,
                    "8 or 16 (default: the scene's); light levels keep their fraction of full "
                    "scale, --noise is in the output's grey levels")
        ->check(CLI::IsMember({0, 8, 16}));
    sub->add_option("--seed", job_.seed, "noise seed (default: the scene's)");
    sub->add_option("--camera-width",
                    job_.camera_width,
                    "rescale the scene's camera to this width (same field of view)");
    sub->add_flag("--list-scenes", list_scenes_, "list the built-in scenes and exit");
    sub->add_option("--spp", job_.samples_per_pixel, "camera samples per pixel (1, 4, 9, ...)");
    sub->add_option(
        "--noise-model", job_.noise_model, "gaussian or physical (shot + read + quantization)");
    sub->add_option("--projector-gamma", job_.projector_gamma, "projector response exponent");
    sub->add_option("--projector-sampling", job_.projector_sampling, "analytic or pixel-grid");
    sub->add_option(
        "--f-number", job_.f_number, "camera f-number (thin-lens defocus; with --focus-mm)");
    sub->add_option("--focus-mm", job_.focus_mm, "camera focus distance, mm");
    sub->add_option("--velocity", velocity_, "rigid motion per image, mm: x,y,z (conveyor)");
    sub->add_option(
        "--shift-errors", shift_errors_, "phase-shifter error per image, rad: e0,e1,...");
    sub->add_flag("--interreflection", job_.interreflection, "one diffuse bounce between objects");
    sub->add_option("--poses",
                    job_.poses,
                    "scene calibration-board: board poses (captures for `fringe calibrate`)")
        ->capture_default_str();
    sub->add_option("-o,--output", output_, "output folder (required unless --list-scenes)");
    return sub;
  }

  int Run(const CommandContext& context) override {
    if (list_scenes_) {
      for (const std::string& line : ListScenes()) std::cout << line << "\n";
      return 0;
    }
    if (output_.empty()) {
      FRINGE_THROW(InvalidArgumentError) << "simulate: -o/--output is required";
    }
    job_.set = flags_.ToOptions();
    if (!velocity_.empty()) job_.velocity_mm_per_frame = ParseNumberList(velocity_, "--velocity");
    if (!shift_errors_.empty()) {
      job_.shift_errors_rad = ParseNumberList(shift_errors_, "--shift-errors");
    }
    job_.output = output_;
    Print(RunSimulateJob(job_, context.progress), true);
    return 0;
  }

 private:
  SimulateJob job_;
  PatternFlags flags_;
  bool list_scenes_ = false;
  std::string velocity_;
  std::string shift_errors_;
  std::string output_;
};

}  // namespace

std::unique_ptr<Command> MakeSimulateCommand() { return std::make_unique<SimulateCommand>(); }

}  // namespace fringe::cli
