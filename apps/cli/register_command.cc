// `fringe register`: the pose of one view in another's frame, by ICP from an initial pose or
// from landmark pairs.
#include "fringe/jobs/register_job.h"

#include <memory>
#include <string>

#include "cli_common.h"
#include "command.h"

namespace fringe::cli {
namespace {

class RegisterCommand : public Command {
 public:
  const char* name() const override { return "register"; }

  CLI::App* Add(CLI::App& app) override {
    CLI::App* sub = app.add_subcommand(
        name(),
        "the pose of SOURCE in TARGET's frame (x_target = pose · x_source). Example: fringe "
        "register left.ply right.ply -o pose.json --landmarks pairs.csv");
    sub->add_option("source", source_, "the view to move: .ply/.obj/.stl, or an XYZ map (.tiff)")
        ->required()
        ->check(CLI::ExistingFile);
    sub->add_option("target", target_, "the view it is registered to")
        ->required()
        ->check(CLI::ExistingFile);
    sub->add_option("-o,--output", output_, "fringe-pose/1 JSON to write")->required();
    sub->add_option("--init",
                    init_,
                    "starting pose: a fringe-pose/1 JSON (default: identity). Example: --init "
                    "turntable_30deg.json")
        ->check(CLI::ExistingFile);
    sub->add_option("--landmarks",
                    landmarks_,
                    "CSV of ≥ 3 point pairs sx,sy,sz,tx,ty,tz (mm): their alignment is the "
                    "starting pose. Example: --landmarks pairs.csv")
        ->check(CLI::ExistingFile);
    sub->add_flag("--no-icp", no_icp_, "with --landmarks: the landmark alignment alone");
    sub->add_flag("--global",
                  job_.global_search,
                  "no initial pose: FPFH features matched by RANSAC, then ICP. Example: "
                  "--global --voxel 1");
    sub->add_option("--voxel",
                    job_.global.voxel_mm,
                    "--global: the voxel the features are computed on, mm (about 1/50 of the "
                    "object)")
        ->capture_default_str();
    sub->add_option("--method",
                    method_,
                    "point-to-plane (default), point-to-point, colored (needs colours on both) or "
                    "filtered (curvature and normal tests, quadric residuals)")
        ->check(CLI::IsMember({"point-to-plane", "point-to-point", "colored", "filtered"}))
        ->capture_default_str();
    sub->add_option("--max-distance",
                    job_.options.max_correspondence_mm,
                    "correspondences further apart are ignored, mm (a few times the expected "
                    "misalignment). Example: --max-distance 1")
        ->capture_default_str();
    sub->add_option("--kernel", kernel_, "robust kernel: none, huber, cauchy or tukey")
        ->check(CLI::IsMember({"none", "huber", "cauchy", "tukey"}))
        ->capture_default_str();
    sub->add_option("--kernel-scale",
                    job_.options.kernel_scale_mm,
                    "the robust kernel's scale, mm (about 3× the noise)")
        ->capture_default_str();
    sub->add_option("--iterations", job_.options.max_iterations, "ICP iterations at most")
        ->capture_default_str();
    return sub;
  }

  int Run(const CommandContext& context) override {
    job_.source = source_;
    job_.target = target_;
    job_.output = output_;
    job_.init = init_;
    job_.landmarks = landmarks_;
    job_.icp = !no_icp_;
    job_.options.method = ParseIcpMethod(method_);
    job_.options.kernel = ParseRobustKernel(kernel_);
    Print(RunRegisterJob(job_, context.progress), context.json);
    return 0;
  }

 private:
  RegisterJob job_;
  std::string source_, target_, output_, init_, landmarks_;
  std::string method_ = "point-to-plane";
  std::string kernel_ = "none";
  bool no_icp_ = false;
};

}  // namespace

std::unique_ptr<Command> MakeRegisterCommand() { return std::make_unique<RegisterCommand>(); }

}  // namespace fringe::cli
