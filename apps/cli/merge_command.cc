// `fringe merge`: registered views fused into one model, and `fringe scan-360`: a multi-view
// scan taken, registered, merged and evaluated on the virtual scanner.
#include "fringe/jobs/multiview_job.h"

#include <memory>
#include <string>
#include <vector>

#include "cli_common.h"
#include "command.h"

namespace fringe::cli {
namespace {

// The registration and merging flags both commands share.
void AddMergeOptions(CLI::App* sub,
                     MultiviewMergeOptions* merge,
                     std::string* method,
                     std::string* icp,
                     bool* no_register) {
  sub->add_option(
         "--method", *method, "tsdf (default: weighted by each pixel's predicted noise) or poisson")
      ->check(CLI::IsMember({"tsdf", "poisson"}))
      ->capture_default_str();
  sub->add_option("--voxel",
                  merge->tsdf.voxel_mm,
                  "TSDF voxel, mm (default 0: the median pixel footprint, at least 2 σ)")
      ->capture_default_str();
  sub->add_option("--truncation",
                  merge->tsdf.truncation_mm,
                  "TSDF truncation, mm (default 0: max(4 voxels, 5 σ))")
      ->capture_default_str();
  sub->add_option("--min-weight",
                  merge->tsdf.min_weight,
                  "TSDF: voxels seen less than this (in observations of median noise) end the "
                  "surface")
      ->capture_default_str();
  sub->add_option("--poisson-depth", merge->poisson.poisson.depth, "Poisson octree depth")
      ->capture_default_str();
  sub->add_flag("--no-register",
                *no_register,
                "keep the given poses as they are (no pose-graph registration)");
  sub->add_option(
         "--icp", *icp, "pairwise ICP: filtered (default), point-to-plane, point-to-point, colored")
      ->check(CLI::IsMember({"filtered", "point-to-plane", "point-to-point", "colored"}))
      ->capture_default_str();
  sub->add_option("--register-voxel",
                  merge->registration.voxel_mm,
                  "registration voxel, mm (default 0: 2 × the median pixel footprint)")
      ->capture_default_str();
  sub->add_option("--max-distance",
                  merge->registration.icp.max_correspondence_mm,
                  "ICP gate at the start, mm (default 0: 8 registration voxels; refined coarse to "
                  "fine)")
      ->capture_default_str();
  sub->add_option("--min-overlap",
                  merge->registration.min_overlap,
                  "loop closures between views that overlap at least this much at their initial "
                  "poses")
      ->capture_default_str();
}

void ApplyMergeOptions(const std::string& method,
                       const std::string& icp,
                       bool no_register,
                       MultiviewMergeOptions* merge) {
  merge->method = ParseMergeMethod(method);
  merge->registration.icp.method = ParseIcpMethod(icp);
  merge->register_views = !no_register;
}

class MergeCommand : public Command {
 public:
  const char* name() const override { return "merge"; }

  CLI::App* Add(CLI::App& app) override {
    CLI::App* sub = app.add_subcommand(
        name(),
        "fuse several views of one object into one model (registered on a pose graph first). "
        "Example: fringe merge view_*/scan.json --poses turntable.json -o model.ply");
    sub->add_option("views",
                    views_,
                    "views: scan.json files or scan folders (reconstructed here), or XYZ maps "
                    "(.tiff, with --calibration)")
        ->required()
        ->check(CLI::ExistingPath);
    sub->add_option("-o,--output", job_.output, "the model: .ply, .obj or .stl")->required();
    sub->add_option("--poses",
                    job_.poses,
                    "fringe-poses/1 JSON, one world_from_view per view: where registration starts "
                    "(default: all at the identity, one scanner moved a little)")
        ->check(CLI::ExistingFile);
    sub->add_option("--calibration",
                    job_.calibration,
                    "calibration of the XYZ maps' camera (and override for scans)")
        ->check(CLI::ExistingFile);
    sub->add_option("--poses-out", job_.poses_out, "write the registered poses (fringe-poses/1)");
    sub->add_option("--report", job_.report, "write the JSON report");
    AddMergeOptions(sub, &job_.merge, &method_, &icp_, &no_register_);
    return sub;
  }

  int Run(const CommandContext& context) override {
    for (const std::string& v : views_) job_.views.emplace_back(v);
    ApplyMergeOptions(method_, icp_, no_register_, &job_.merge);
    Print(RunMergeJob(job_, context.progress), context.json);
    return 0;
  }

 private:
  MergeJob job_;
  std::vector<std::string> views_;
  std::string method_ = "tsdf", icp_ = "filtered";
  bool no_register_ = false;
};

class Scan360Command : public Command {
 public:
  const char* name() const override { return "scan-360"; }

  CLI::App* Add(CLI::App& app) override {
    CLI::App* sub = app.add_subcommand(
        name(),
        "a whole object on the virtual scanner: turntable (or scanner pose) views simulated, "
        "reconstructed, registered and merged, the model compared with the truth. Example: "
        "fringe scan-360 --scene tooth-360 --views 12 -o tooth360");
    sub->add_option(
           "--scene", job_.scene, "built-in scene (tooth-360, head-360, ...) or scene JSON")
        ->capture_default_str();
    sub->add_option("--views", job_.views, "turntable views (a full turn)")
        ->check(CLI::Range(2, 720))
        ->capture_default_str();
    sub->add_option("--angle-error",
                    job_.angle_error_deg,
                    "σ of each turntable angle's error, degrees (the registration corrects it)")
        ->check(CLI::NonNegativeNumber)
        ->capture_default_str();
    sub->add_option("--step", job_.step_deg, "turntable step, degrees (default 0: 360 / views)")
        ->capture_default_str();
    sub->add_option("--scanner-poses",
                    job_.scanner_poses,
                    "fringe-poses/1 of scanner poses (world_from_camera) instead of the turntable")
        ->check(CLI::ExistingFile);
    sub->add_option("--pose-error",
                    job_.pose_error_deg,
                    "--scanner-poses: σ of the reported rotation, degrees")
        ->capture_default_str();
    sub->add_option("--pose-error-mm",
                    job_.pose_error_mm,
                    "--scanner-poses: σ of the reported translation per axis, mm")
        ->capture_default_str();
    sub->add_option("--seed", job_.seed, "angle errors and noise")->capture_default_str();
    sub->add_option("--camera-width",
                    job_.camera_width,
                    "rescale the camera to this width (faster, coarser)")
        ->capture_default_str();
    sub->add_option("-o,--output", job_.output, "output folder")->required();
    AddMergeOptions(sub, &job_.merge, &method_, &icp_, &no_register_);
    return sub;
  }

  int Run(const CommandContext& context) override {
    ApplyMergeOptions(method_, icp_, no_register_, &job_.merge);
    Print(RunScan360Job(job_, context.progress), context.json);
    return 0;
  }

 private:
  Scan360Job job_;
  std::string method_ = "tsdf", icp_ = "filtered";
  bool no_register_ = false;
};

}  // namespace

std::unique_ptr<Command> MakeMergeCommand() { return std::make_unique<MergeCommand>(); }
std::unique_ptr<Command> MakeScan360Command() { return std::make_unique<Scan360Command>(); }

}  // namespace fringe::cli
