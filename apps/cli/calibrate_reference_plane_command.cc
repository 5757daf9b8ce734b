// `fringe calibrate-reference-plane`: phase-height calibration of a reference-plane scanner
// from captures of the reference plane and of planes at known heights (or one inclined plane).
#include "fringe/core/error.h"
#include "fringe/jobs/reference_plane_job.h"

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <cmath>
#include <exception>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "command.h"

namespace fringe::cli {
namespace {

// --plane HEIGHT:SCAN.json → (height mm, scan); throws on a bad height or a missing scan.
std::pair<double, std::filesystem::path> ParsePlane(const std::string& plane) {
  const size_t colon = plane.find(':');
  double height = NAN;
  if (colon != std::string::npos) {
    try {
      size_t used = 0;
      height = std::stod(plane.substr(0, colon), &used);
      if (used != colon) height = NAN;
    } catch (const std::exception&) {
    }
  }
  if (!std::isfinite(height) || colon + 1 >= plane.size()) {
    FRINGE_THROW(InvalidArgumentError)
        << "--plane \"" << plane << "\": expected HEIGHT_MM:SCAN.json, e.g. 2.5:h2/scan.json";
  }
  const std::string scan = plane.substr(colon + 1);
  if (!std::filesystem::exists(scan)) {
    FRINGE_THROW(IoError) << "--plane " << plane << ": " << scan << " not found";
  }
  return {height, scan};
}

// "x,y,z" → a 3-vector; throws naming `flag` unless there are exactly three numbers.
Eigen::Vector3d ParseVector3(const std::string& text, const char* flag) {
  const std::vector<double> v = ParseNumberList(text, flag);
  if (v.size() != 3) {
    FRINGE_THROW(InvalidArgumentError)
        << flag << " \"" << text << "\": expected three numbers x,y,z";
  }
  return Eigen::Vector3d(v[0], v[1], v[2]);
}

class CalibrateReferencePlaneCommand : public Command {
 public:
  const char* name() const override { return "calibrate-reference-plane"; }

  CLI::App* Add(CLI::App& app) override {
    CLI::App* sub = app.add_subcommand(
        name(),
        "phase-height calibration of a reference-plane scanner from captures of the reference "
        "plane and of planes at known heights (or one inclined plane)");
    sub->footer(
        "Examples:\n"
        "  fringe calibrate-reference-plane --geometry rig.json --reference ref/scan.json \\\n"
        "      --plane 1:h1/scan.json --plane 2:h2/scan.json --plane 3:h3/scan.json \\\n"
        "      --method quadratic -o cal.json\n"
        "  fringe calibrate-reference-plane --geometry rig.json --reference ref/scan.json \\\n"
        "      --inclined tilt/scan.json --inclined-point 0,0,2 --inclined-normal 0.1,0,1 \\\n"
        "      --method inclined -o cal.json\n"
        "Then: fringe reconstruct object/scan.json --calibration cal.json -o cloud.ply");
    sub->add_option("--geometry",
                    geometry_,
                    "\"model\": \"reference-plane\" file: the camera, its pose above the plane, "
                    "the nominal illumination (docs/formats.md)")
        ->required()
        ->check(CLI::ExistingFile);
    sub->add_option("--reference", reference_, "scan.json of the bare reference plane")
        ->required()
        ->check(CLI::ExistingFile);
    sub->add_option("--plane",
                    planes_,
                    "HEIGHT:SCAN.json, a plane parallel to the reference at HEIGHT mm "
                    "towards the camera (repeat; the samples of linear/quadratic, checks "
                    "of the other methods)");
    sub->add_option("--inclined", inclined_, "scan.json of one inclined plane")
        ->check(CLI::ExistingFile);
    sub->add_option("--inclined-point",
                    inclined_point_,
                    "a point of the inclined plane, x,y,z mm, plane frame");
    sub->add_option(
        "--inclined-normal", inclined_normal_, "the inclined plane's normal nx,ny,nz, plane frame");
    sub->add_option("--method",
                    method_,
                    "linear (per pixel Z = K dPhi), quadratic (per pixel Z = a dPhi^2 + b dPhi + "
                    "c), inclined, inclined-quadratic (one inclined plane + calibrated camera), "
                    "geometry (the exact model of --geometry; stores the reference phase)")
        ->check(
            CLI::IsMember({"linear", "quadratic", "inclined", "inclined-quadratic", "geometry"}))
        ->capture_default_str();
    sub->add_option("--axis", axis_, "fringe-coding axis of the scans: x or y")
        ->check(CLI::IsMember({"x", "y"}))
        ->capture_default_str();
    sub->add_option("--min-modulation",
                    job_.min_modulation_8bit,
                    "fringe modulation threshold, 8-bit grey levels (scaled for 16-bit)")
        ->capture_default_str();
    sub->add_option("--min-sensitivity",
                    job_.min_sensitivity_fraction,
                    "pixels whose height sensitivity dPhi/dh is below this fraction of the "
                    "median are not measured (near the camera ray parallel to the light)")
        ->check(CLI::Range(0.0, 0.99))
        ->capture_default_str();
    sub->add_option("-o,--output",
                    output_,
                    "fringe-calibration/1 to write (per-pixel maps and the reference phase as "
                    "float TIFFs beside it)")
        ->required();
    return sub;
  }

  int Run(const CommandContext& context) override {
    job_.geometry = geometry_;
    job_.reference = reference_;
    job_.inclined = inclined_;
    job_.output = output_;
    job_.method = ParsePhaseHeightFit(method_);
    job_.axis = axis_ == "y" ? Axis::kY : Axis::kX;
    for (const std::string& plane : planes_) job_.planes.push_back(ParsePlane(plane));
    if (!inclined_point_.empty()) {
      job_.inclined_point = ParseVector3(inclined_point_, "--inclined-point");
    }
    if (!inclined_normal_.empty()) {
      job_.inclined_normal = ParseVector3(inclined_normal_, "--inclined-normal");
    }
    const nlohmann::json summary = RunCalibrateReferencePlaneJob(job_, context.progress);
    if (context.json) {
      std::cout << summary.dump(2) << "\n";
    } else {
      std::cout << summary["summary"].get<std::string>();
    }
    return 0;
  }

 private:
  CalibrateReferencePlaneJob job_;
  std::string geometry_, reference_, inclined_, inclined_point_, inclined_normal_, output_;
  std::string method_ = "linear";
  std::string axis_ = "x";
  std::vector<std::string> planes_;
};

}  // namespace

std::unique_ptr<Command> MakeCalibrateReferencePlaneCommand() {
  return std::make_unique<CalibrateReferencePlaneCommand>();
}

}  // namespace fringe::cli
