// `fringe acceptance`: the VDI/VDE 2634-2 acceptance test of a rig on the virtual scanner, with
// a report folder (exit code 1 when an MPE is given and the rig fails it).
#include "fringe/jobs/acceptance_job.h"

#include <iostream>
#include <memory>
#include <string>

#include "cli_common.h"
#include "command.h"

namespace fringe::cli {
namespace {

class AcceptanceCommand : public Command {
 public:
  const char* name() const override { return "acceptance"; }

  CLI::App* Add(CLI::App& app) override {
    CLI::App* sub = app.add_subcommand(
        name(),
        "VDI/VDE 2634-2 acceptance test on the virtual scanner: probing sphere, ball bar and "
        "plate positions in the rig's measuring volume, P_F, P_S, SD and F against MPEs. "
        "Example: fringe acceptance --scanner vdi-sphere -o report/ --mpe-ps 0.01 --mpe-sd "
        "0.01+L/10000");
    sub->add_option("--scanner",
                    job_.scanner,
                    "the rig: a built-in scene (vdi-sphere), a fringe-scene/1 JSON or a "
                    "fringe-calibration/1 JSON; a top-level \"mpe_mm\" object in the file gives "
                    "MPEs")
        ->required();
    sub->add_option(
           "-o,--output", output_, "report folder (acceptance.json, acceptance.html, PNGs)")
        ->required();
    sub->add_option("--seed", seed_, "noise seed of the first position (position i: seed + i)")
        ->capture_default_str();
    sub->add_flag("--noise-free", noise_free_, "no sensor noise: the deterministic error alone");
    sub->add_option("--positions",
                    job_.options.protocol.sphere_positions,
                    "probing-sphere positions (the guideline asks >= 10)")
        ->capture_default_str();
    sub->add_option("--ball-bar-positions",
                    job_.options.protocol.ball_bar_positions,
                    "ball-bar positions, 0-7 (the guideline's 7)")
        ->capture_default_str();
    sub->add_option("--plane-positions",
                    job_.options.protocol.plane_positions,
                    "plate positions, 0-6 (the guideline's 6)")
        ->capture_default_str();
    sub->add_option("--mpe-pf", mpe_pf_, "MPE of P_F, mm: A or A+L/K (L = sphere diameter)");
    sub->add_option("--mpe-ps", mpe_ps_, "MPE of |P_S|, mm: A or A+L/K (L = sphere diameter)");
    sub->add_option("--mpe-sd", mpe_sd_, "MPE of |SD|, mm: A or A+L/K (L = ball-bar length)");
    sub->add_option("--mpe-f", mpe_f_, "MPE of F, mm: A or A+L/K (L = plate length)");
    sub->add_option("--camera-width",
                    job_.options.camera_width,
                    "render with the camera resampled to this width, px (0 = the rig's own); "
                    "the volume and positions stay in mm")
        ->capture_default_str();
    sub->add_option(
           "--near", job_.options.volume.near_mm, "measuring volume near depth, mm (0 = automatic)")
        ->capture_default_str();
    sub->add_option(
           "--far", job_.options.volume.far_mm, "measuring volume far depth, mm (0 = automatic)")
        ->capture_default_str();
    sub->add_flag("--no-pictures", no_pictures_, "no PNG pictures");
    sub->add_option("--merged-views",
                    job_.merged_views,
                    "also Part 3 (VDI/VDE 2634-3): each sphere and ball-bar position scanned "
                    "from N poses around it, fused by TSDF with the known poses (0 = Part 2 "
                    "only). Example: --merged-views 4")
        ->capture_default_str();
    pattern_flags_.Add(sub);
    return sub;
  }

  int Run(const CommandContext& context) override {
    job_.output = output_;
    job_.options.seed = seed_;
    job_.options.noise = !noise_free_;
    job_.options.patterns = pattern_flags_.ToOptions();
    job_.pictures = !no_pictures_;
    if (!mpe_pf_.empty()) job_.options.mpe.form = ParseMpeLimit(mpe_pf_, "--mpe-pf");
    if (!mpe_ps_.empty()) job_.options.mpe.size = ParseMpeLimit(mpe_ps_, "--mpe-ps");
    if (!mpe_sd_.empty()) job_.options.mpe.spacing = ParseMpeLimit(mpe_sd_, "--mpe-sd");
    if (!mpe_f_.empty()) job_.options.mpe.flatness = ParseMpeLimit(mpe_f_, "--mpe-f");
    const nlohmann::json report = RunAcceptanceJob(job_, context.progress);
    if (context.json) {
      std::cout << report.dump(2) << "\n";
    } else {
      std::cout << SummarizeAcceptance(report) << "report " << output_ << "/acceptance.html\n";
    }
    return report["summary"]["verdict"] == "fail" ? 1 : 0;
  }

 private:
  AcceptanceJob job_;
  std::string output_;
  uint64_t seed_ = 1;
  bool noise_free_ = false, no_pictures_ = false;
  std::string mpe_pf_, mpe_ps_, mpe_sd_, mpe_f_;
  PatternFlags pattern_flags_;
};

}  // namespace

std::unique_ptr<Command> MakeAcceptanceCommand() { return std::make_unique<AcceptanceCommand>(); }

}  // namespace fringe::cli
