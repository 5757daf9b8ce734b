// `fringe mesh`: an XYZ map, a PLY cloud or a mesh in; the processing steps in the order
// given on the command line; a PLY, OBJ or STL out.
#include "fringe/jobs/mesh_job.h"

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "cli_common.h"
#include "command.h"

namespace fringe::cli {
namespace {

constexpr MeshStepKind kStepKinds[] = {
    MeshStepKind::kOutliers,
    MeshStepKind::kTriangulate,
    MeshStepKind::kSmooth,
    MeshStepKind::kDecimate,
    MeshStepKind::kSubdivide,
    MeshStepKind::kNormals,
    MeshStepKind::kPoisson,
    MeshStepKind::kComponents,
    MeshStepKind::kFillHoles,
    MeshStepKind::kTransform,
    MeshStepKind::kSection,
};

class MeshCommand : public Command {
 public:
  const char* name() const override { return "mesh"; }

  CLI::App* Add(CLI::App& app) override {
    CLI::App* sub = app.add_subcommand(
        name(),
        "XYZ map, cloud or mesh in; outlier removal, smoothing, decimation, ... in the order "
        "given; mesh out. Example: fringe mesh scan/xyz.tiff -o tooth.stl --outliers "
        "statistical:k=20,std=2 --smooth taubin:iterations=10 --decimate "
        "quadric:triangles=200000");
    sub_ = sub;
    sub->add_option("input",
                    job_.input,
                    "an XYZ map (.tif/.tiff, from reconstruct --xyz-map), or a .ply/.obj/.stl "
                    "cloud or mesh")
        ->required()
        ->check(CLI::ExistingFile);
    sub->add_option("-o,--output", output_, "the result: .ply, .obj (+ .mtl and texture) or .stl")
        ->required();
    sub->add_option("--texture",
                    texture_,
                    "XYZ-map input: the camera image that colours the vertices and textures "
                    "the OBJ (the map's size). Example: --texture scan/img_020.png");
    sub->add_option("--report", report_, "also write a JSON report of every step");
    sub->add_flag("--ascii", ascii_, "ASCII PLY/STL instead of binary");
    sub->add_flag("--no-normals", no_normals_, "leave vertex normals out of the file");
    sub->add_flag("--cloud",
                  cloud_only_,
                  "XYZ-map input: write the points without triangulating (unless a step needs "
                  "a mesh)");
    for (MeshStepKind kind : kStepKinds) {
      const std::string flag = "--" + std::string(MeshStepName(kind));
      CLI::Option* option = sub->add_option(flag, specs_[kind], MeshStepHelp(kind));
      option->type_size(1)->expected(0, 1)->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
      option->allow_extra_args(false);
      options_[option] = kind;
    }
    sub->footer(
        "Steps run in the order given and may repeat; an XYZ map is meshed by its pixel grid "
        "(organized triangulation) before the first step that needs a mesh. Each step takes "
        "METHOD:key=value,... (see docs/mesh.md).");
    return sub;
  }

  int Run(const CommandContext& context) override {
    job_.output = output_;
    job_.texture = texture_;
    job_.report = report_;
    job_.cloud_only = cloud_only_;
    job_.write.ascii = ascii_;
    job_.write.normals = !no_normals_;
    // CLI11 keeps every occurrence in order; parse_order() says which option came when.
    std::map<MeshStepKind, std::size_t> next;
    for (const CLI::Option* option : sub_->parse_order()) {
      const auto it = options_.find(option);
      if (it == options_.end()) continue;
      const std::vector<std::string>& values = specs_[it->second];
      const std::size_t index = next[it->second]++;
      job_.steps.push_back({it->second, index < values.size() ? values[index] : std::string()});
    }
    Print(RunMeshJob(job_, context.progress), context.json);
    return 0;
  }

 private:
  CLI::App* sub_ = nullptr;
  MeshJob job_;
  std::string output_, texture_, report_;
  bool ascii_ = false, no_normals_ = false, cloud_only_ = false;
  std::map<MeshStepKind, std::vector<std::string>> specs_;
  std::map<const CLI::Option*, MeshStepKind> options_;
};

}  // namespace

std::unique_ptr<Command> MakeMeshCommand() { return std::make_unique<MeshCommand>(); }

}  // namespace fringe::cli
