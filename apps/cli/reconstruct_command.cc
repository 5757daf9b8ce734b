// `fringe reconstruct`: scan.json in, metric point cloud (and XYZ map, report, previews) out.
#include "fringe/core/error.h"
#include "fringe/decode/scan_plan.h"
#include "fringe/jobs/jobs.h"
#include "fringe/phase/phase_method.h"
#include "fringe/unwrap/spatial.h"

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "cli_common.h"
#include "command.h"

namespace fringe::cli {
namespace {

constexpr std::array<UnwrapMethod, 4> kUnwrapMethods = {UnwrapMethod::kAuto,
                                                        UnwrapMethod::kHierarchical,
                                                        UnwrapMethod::kGrayCode,
                                                        UnwrapMethod::kSpatial};

// The phase retrieval methods of the method table ("auto" is its first row).
std::vector<std::string> PhaseMethodNames() {
  std::vector<std::string> names;
  for (const PhaseMethodInfo& method : PhaseMethods()) names.emplace_back(method.name);
  return names;
}

// The spatial unwrapping methods of their method table.
std::vector<std::string> SpatialMethodNames() {
  std::vector<std::string> names;
  for (const SpatialMethodInfo& method : SpatialMethods()) names.emplace_back(method.name);
  return names;
}

std::vector<std::string> UnwrapMethodNames() {
  std::vector<std::string> names;
  for (UnwrapMethod method : kUnwrapMethods) names.emplace_back(ToString(method));
  return names;
}

// What the --unwrap help says after a method's name.
const char* UnwrapMethodNote(UnwrapMethod method) {
  switch (method) {
    case UnwrapMethod::kAuto:
    case UnwrapMethod::kHierarchical:
      return "";
    case UnwrapMethod::kGrayCode:
      return " (temporal)";
    case UnwrapMethod::kSpatial:
      return " (one frequency + a marker image)";
  }
  return "";
}

std::string UnwrapMethodHelp() {
  std::vector<std::string> items;
  for (UnwrapMethod method : kUnwrapMethods) {
    items.push_back(ToString(method) + std::string(UnwrapMethodNote(method)));
  }
  return "unwrapping: " + JoinNames(items, " or ");
}

class ReconstructCommand : public Command {
 public:
  const char* name() const override { return "reconstruct"; }

  CLI::App* Add(CLI::App& app) override {
    CLI::App* sub = app.add_subcommand(name(), "scan.json in, metric point cloud out");
    sub->add_option("scan", scan_, "fringe-scan/1 manifest")->required()->check(CLI::ExistingFile);
    sub->add_option("-o,--output", cloud_, "PLY point cloud to write");
    sub->add_option("--mesh",
                    mesh_,
                    "also write a mesh of the point map (organized triangulation, texture and "
                    "normals): .ply, .obj or .stl; `fringe mesh` does more. Example: --mesh "
                    "scan.ply");
    sub->add_option("--xyz-map", xyz_map_, "also write an organized XYZ map (TIFF)");
    sub->add_option("--report", report_, "also write a JSON report");
    sub->add_option("--previews", previews_, "also write PNG previews to this folder");
    sub->add_option("--calibration", calibration_, "use this calibration, not the scan's");
    sub->add_option("--phase-method",
                    phase_method_,
                    "phase retrieval: " + JoinNames(PhaseMethodNames()) + " (see docs/phase.md)")
        ->capture_default_str();
    sub->add_option(
           "--spatial-method",
           spatial_method_,
           "spatial unwrapping: " + JoinNames(SpatialMethodNames()) + " (see docs/unwrap.md)")
        ->capture_default_str();
    sub->add_option("--unwrap", unwrap_, UnwrapMethodHelp())
        ->check(CLI::IsMember(UnwrapMethodNames()))
        ->capture_default_str();
    sub->add_option("--min-modulation",
                    job_.options.decode.min_modulation_8bit,
                    "fringe modulation threshold, 8-bit grey levels (scaled for 16-bit)")
        ->capture_default_str();
    sub->add_option("--unwrap-confidence",
                    job_.options.decode.unwrap_confidence,
                    "drop pixels whose fringe-order decision fails with probability above "
                    "erfc(this), from their modulation and the sensor noise (0 = keep all)")
        ->capture_default_str();
    sub->add_option("--max-point-noise",
                    job_.options.filters.max_point_sigma_mm,
                    "drop points whose predicted depth noise exceeds this, mm (0 = keep)");
    sub->add_option("--max-gross-fraction",
                    job_.options.filters.max_gross_fraction,
                    "drop the noisiest points until the expected fraction of points more than "
                    "1 mm off is at most this (0 = keep)")
        ->capture_default_str();
    sub->add_option("--noise-sigma",
                    job_.options.decode.noise_sigma,
                    "sensor noise per sample, grey levels (default: measured)");
    sub->add_option("--growth-layers",
                    job_.options.decode.growth.max_layers,
                    "pixel rings that undecided fringe orders may be grown from neighbours "
                    "(0 = off)")
        ->capture_default_str();
    sub->add_flag("--majority-repair",
                  majority_repair_,
                  "also repair contradicted fringe orders by neighbour majority vote");
    sub->add_flag(
        "--both-axes", both_axes_, "triangulate from projector column and row when both are coded");
    sub->add_flag("--no-response-correction",
                  no_response_correction_,
                  "the patterns were pre-distorted: do not correct the phase for the "
                  "calibration's projector response");
    sub->add_option("--reference",
                    reference_scan_,
                    "reference-plane calibrations: scan.json of the bare reference plane "
                    "(default: the calibration's reference_phase)");
    sub->add_option("--carrier",
                    job_.carrier,
                    "reference-plane calibrations: carrier removal: reference, plane, slope, "
                    "polynomial (P-PMP) or spectrum (plane and polynomial fit the bare plane "
                    "around the object)")
        ->check(CLI::IsMember({"reference", "plane", "slope", "polynomial", "spectrum"}))
        ->capture_default_str();
    sub->add_option("--fringe-axis",
                    job_.fringe_axis,
                    "reference-plane calibrations: the fringe-coding axis, x or y")
        ->check(CLI::IsMember({"x", "y"}))
        ->capture_default_str();
    sub->add_flag("--ascii", ascii_, "write ASCII PLY instead of binary");
    sub->add_flag("--no-normals", no_normals_, "leave normals out of the PLY");
    return sub;
  }

  int Run(const CommandContext& context) override {
    job_.scan = scan_;
    job_.cloud = cloud_;
    job_.xyz_map = xyz_map_;
    job_.mesh = mesh_;
    if (cloud_.empty() && mesh_.empty() && xyz_map_.empty()) {
      throw InvalidArgumentError(
          "reconstruct: nothing to write: give -o/--output (cloud), "
          "--mesh or --xyz-map");
    }
    job_.report = report_;
    job_.previews = previews_;
    job_.calibration = calibration_;
    job_.ply_format = ascii_ ? PlyFormat::kAscii : PlyFormat::kBinaryLittleEndian;
    job_.normals = !no_normals_;
    job_.options.decode.unwrap = ParseUnwrapMethod(unwrap_);
    job_.options.decode.phase.method = ParsePhaseMethod(phase_method_);
    job_.options.decode.correct_response = !no_response_correction_;
    job_.options.decode.spatial.method = ParseSpatialMethod(spatial_method_);
    job_.options.decode.repair_fringe_orders = majority_repair_;
    job_.options.decode.all_axes = both_axes_;
    job_.reference_scan = reference_scan_;
    Print(RunReconstructJob(job_, context.progress), context.json);
    return 0;
  }

 private:
  ReconstructJob job_;
  std::string scan_, cloud_, mesh_, xyz_map_, report_, previews_, calibration_, reference_scan_;
  std::string phase_method_ = "auto";
  std::string spatial_method_ = "reliability";
  std::string unwrap_ = "auto";
  bool majority_repair_ = false;
  bool both_axes_ = false;
  bool no_response_correction_ = false;
  bool ascii_ = false;
  bool no_normals_ = false;
};

}  // namespace

std::unique_ptr<Command> MakeReconstructCommand() { return std::make_unique<ReconstructCommand>(); }

}  // namespace fringe::cli
