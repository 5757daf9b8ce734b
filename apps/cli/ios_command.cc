// `fringe ios`: the intraoral scanner's workflow (scan a jaw into a session, remove the last
// patches, show a session) on the virtual scanner.
#include "fringe/core/error.h"
#include "fringe/jobs/ios_job.h"

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "cli_common.h"
#include "command.h"

namespace fringe::cli {
namespace {

class IosCommand : public Command {
 public:
  const char* name() const override { return "ios"; }

  CLI::App* Add(CLI::App& app) override {
    CLI::App* sub = app.add_subcommand(
        name(),
        "the intraoral scanner: a jaw scanned patch by patch into a session folder, stitched in "
        "real time and compared with the truth. Example: fringe ios scan --jaw upper --seed 1 "
        "--chart 1234 -o session/");
    sub->require_subcommand(1);

    scan_ = sub->add_subcommand(
        "scan",
        "simulate the probe sweeping one jaw (occlusal, buccal, lingual), reconstruct, register "
        "and fuse every patch, evaluate against the truth. Example: fringe ios scan --jaw lower "
        "--seed 2 --chart 1234 -o session/");
    scan_->add_option("-o,--session", session_, "session folder (created, or the other jaw added)")
        ->required();
    scan_->add_option("--jaw", job_.jaw, "upper or lower")
        ->check(CLI::IsMember({"upper", "lower"}))
        ->capture_default_str();
    scan_->add_option("--seed", job_.seed, "the arch's variation, the hand's tremor and the noise")
        ->capture_default_str();
    scan_->add_option("--hand-seed",
                      job_.hand_seed,
                      "the hand's tremor and the noise (default: --seed); repeated scans of one "
                      "arch differ only in it");
    scan_->add_option(
        "--chart", job_.patient.chart_number, "patient chart number (a new session needs it)");
    scan_->add_option("--name", job_.patient.name, "patient name");
    scan_->add_option("--notes", job_.patient.notes, "free notes");
    scan_->add_option(
        "--teeth", job_.patient.teeth, "selected teeth, FDI numbers (e.g. --teeth 16 26)");
    scan_->add_option(
        "--missing", job_.missing, "teeth absent from the generated arch, FDI numbers");
    scan_->add_option(
        "--preparations", job_.preparations, "teeth prepared for a crown, FDI numbers");
    scan_
        ->add_option("--typodont",
                     job_.typodont,
                     "your own jaw mesh (STL/OBJ/PLY, jaw frame: +z occlusal, +y anterior, mm) "
                     "instead of the generated arch")
        ->check(CLI::ExistingFile);
    scan_
        ->add_option(
            "--probe", job_.probe, "dlp (micro-DLP) or grating (collimated, piezo shifter)")
        ->check(CLI::IsMember({"dlp", "grating"}))
        ->capture_default_str();
    scan_->add_option("--camera-width", job_.camera_width, "probe camera width, px (4:3)")
        ->check(CLI::Range(64, 4096))
        ->capture_default_str();
    scan_->add_option("--speed", job_.speed_mm_s, "sweep speed, mm/s")->capture_default_str();
    scan_->add_option("--rate", job_.patches_per_s, "patches per second")->capture_default_str();
    scan_->add_option("--tilt", job_.tilt_deg, "buccal/lingual view angle from occlusal, degrees")
        ->capture_default_str();
    scan_->add_option("--tremor-mm", job_.tremor_mm, "hand tremor σ, mm")->capture_default_str();
    scan_->add_option("--tremor-deg", job_.tremor_deg, "hand tremor σ, degrees")
        ->capture_default_str();
    scan_->add_option("--passes", job_.passes, "sweeps in order: occlusal buccal lingual")
        ->capture_default_str();
    scan_->add_option("--segment",
                      segment_,
                      "sweep only this part of the arch: START,END as fractions of its length from "
                      "the patient's right end (e.g. 0,0.3: the right molars and premolars)");
    scan_
        ->add_option("--subsurface",
                     job_.enamel_subsurface,
                     "fraction of the light scattered under the enamel surface, [0, 1]")
        ->check(CLI::Range(0.0, 1.0))
        ->capture_default_str();
    scan_
        ->add_option("--subsurface-sigma",
                     job_.enamel_subsurface_sigma_mm,
                     "spread of the sub-surface scattering, mm")
        ->capture_default_str();
    scan_->add_option("--tracker-error",
                      tracker_,
                      "use an external tracker's pose per patch with this error: DEG,MM");
    scan_->add_flag("--keep-images",
                    job_.keep_images,
                    "keep every patch's images and ground truth as a fringe-scan/1 folder "
                    "(<jaw>/scans/patch_NNNN/, ≈ 2 MB a patch)");
    scan_->add_flag("--no-motion", no_motion_, "error budget: the probe still during each patch");
    scan_->add_flag("--no-noise", no_noise_, "error budget: no sensor noise");
    scan_->add_flag("--no-drift", no_drift_, "error budget: patches fused at their true poses");
    scan_->add_flag("--no-loop-closure", no_loops_, "skip the loop closure at the end");

    remove_ = sub->add_subcommand(
        "remove-last",
        "remove the last accepted patches of a jaw and fuse the model again. Example: fringe "
        "ios remove-last session/ --jaw upper --count 3");
    remove_->add_option("session", remove_session_, "session folder")
        ->required()
        ->check(CLI::ExistingDirectory);
    remove_->add_option("--jaw", remove_jaw_, "upper or lower")
        ->check(CLI::IsMember({"upper", "lower"}))
        ->capture_default_str();
    remove_->add_option("--count", remove_count_, "patches to remove")->capture_default_str();

    precision_ = sub->add_subcommand(
        "precision",
        "precision between repeated scans of one jaw: every pair of models best-fit aligned, RMS "
        "of the deviations. Example: fringe ios precision s1/ s2/ s3/ --jaw upper");
    precision_->add_option("sessions", precision_sessions_, "session folders")
        ->required()
        ->check(CLI::ExistingDirectory);
    precision_->add_option("--jaw", precision_jaw_, "upper or lower")
        ->check(CLI::IsMember({"upper", "lower"}))
        ->capture_default_str();

    show_ = sub->add_subcommand(
        "show", "print a session: patient, jaws, figures. Example: fringe ios show session/");
    show_->add_option("session", show_session_, "session folder")
        ->required()
        ->check(CLI::ExistingDirectory);
    // --json (added to `ios` by main.cc) may follow the action's own options.
    for (CLI::App* action : {scan_, remove_, precision_, show_}) action->fallthrough();
    return sub;
  }

  int Run(const CommandContext& context) override {
    if (scan_->parsed()) {
      job_.session = session_;
      job_.motion = !no_motion_;
      job_.noise = !no_noise_;
      job_.register_patches = !no_drift_;
      job_.close_loops = !no_loops_;
      if (!segment_.empty()) {
        char tail = 0;
        if (std::sscanf(
                segment_.c_str(), "%lf,%lf%c", &job_.start_fraction, &job_.end_fraction, &tail) !=
            2) {
          FRINGE_THROW(InvalidArgumentError)
              << "--segment: expected START,END, got \"" << segment_ << "\"";
        }
      }
      if (!tracker_.empty()) {
        double deg = 0.0, mm = 0.0;
        char tail = 0;
        if (std::sscanf(tracker_.c_str(), "%lf,%lf%c", &deg, &mm, &tail) != 2 || deg < 0.0 ||
            mm < 0.0) {
          FRINGE_THROW(InvalidArgumentError)
              << "--tracker-error: expected DEG,MM (two numbers >= 0), got \"" << tracker_ << "\"";
        }
        job_.tracker_error_deg = deg;
        job_.tracker_error_mm = mm;
      }
      Print(RunIosScanJob(job_, context.progress), context.json);
    } else if (remove_->parsed()) {
      Print(RunIosRemoveLastJob(remove_session_, remove_jaw_, remove_count_, context.progress),
            context.json);
    } else if (precision_->parsed()) {
      std::vector<std::filesystem::path> sessions(precision_sessions_.begin(),
                                                  precision_sessions_.end());
      Print(RunIosPrecisionJob(sessions, precision_jaw_, context.progress), context.json);
    } else if (show_->parsed()) {
      Print(ReadIosSession(show_session_), true);
    }
    return 0;
  }

 private:
  CLI::App* scan_ = nullptr;
  CLI::App* remove_ = nullptr;
  CLI::App* show_ = nullptr;
  CLI::App* precision_ = nullptr;
  std::vector<std::string> precision_sessions_;
  std::string precision_jaw_ = "upper";
  IosScanJob job_;
  std::string session_, tracker_, segment_;
  bool no_motion_ = false, no_noise_ = false, no_drift_ = false, no_loops_ = false;
  std::string remove_session_, remove_jaw_ = "upper", show_session_;
  int remove_count_ = 1;
};

}  // namespace

std::unique_ptr<Command> MakeIosCommand() { return std::make_unique<IosCommand>(); }

}  // namespace fringe::cli
