// The `fringe` command line: one binary, one subcommand per job (see docs/cli.md).
// It parses flags into the pipeline's job structs and prints their summaries; errors become
// one line on stderr and exit code 2.
#include "fringe/core/error.h"
#include "fringe/core/progress.h"
#include "fringe/pipeline/jobs.h"
#include "fringe/pipeline/reference_plane_job.h"

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

namespace {

using fringe::Axis;

struct PatternFlags {
  std::string periods = "1,8,64";
  int steps = 4;
  std::string axis = "x";
  std::string gray = "none";
  bool inverted = false;
  bool flats = false;
  double marker = -1.0;

  void Add(CLI::App* app) {
    app->add_option("--periods", periods, "sinusoid frequencies, periods per projector width")
        ->capture_default_str();
    app->add_option("--steps", steps, "phase shifts per frequency (>= 3)")->capture_default_str();
    app->add_option("--axis", axis, "fringe axis: x (vertical fringes), y, or xy")
        ->check(CLI::IsMember({"x", "y", "xy"}))
        ->capture_default_str();
    app->add_option("--gray",
                    gray,
                    "Gray code: none, complementary (2^bits = 2 x finest periods) or a bit count")
        ->capture_default_str();
    app->add_flag("--gray-inverted", inverted, "follow each Gray image by its inverse");
    app->add_flag("--flats", flats, "append a white and a black image");
    app->add_option("--marker",
                    marker,
                    "append a marker line at this projector column (row for y), for spatial "
                    "unwrapping of a single frequency");
  }

  fringe::PatternSetOptions ToOptions() const {
    fringe::PatternSetOptions set;
    set.axes.clear();
    if (axis.find('x') != std::string::npos) set.axes.push_back(Axis::kX);
    if (axis.find('y') != std::string::npos) set.axes.push_back(Axis::kY);
    set.periods = fringe::ParsePeriodsList(periods, "--periods");
    set.steps = steps;
    if (gray == "none") {
      set.gray_bits = 0;
    } else if (gray == "complementary") {
      set.gray_bits = -1;
    } else {
      try {
        set.gray_bits = std::stoi(gray);
      } catch (const std::exception&) {
        FRINGE_THROW(fringe::InvalidArgumentError)
            << "--gray \"" << gray << "\": expected none, complementary or a number of bits";
      }
    }
    set.gray_inverted = inverted;
    set.flats = flats;
    set.marker_px = marker;
    return set;
  }
};

void Print(const nlohmann::json& report, bool json) {
  if (json) {
    std::cout << report.dump(2) << "\n";
  } else {
    std::cout << fringe::SummarizeReport(report);
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "fringe — fringe projection profilometry: patterns, virtual scanner, reconstruction, "
      "evaluation"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("fringe 0.1.0"));
  bool quiet = false;
  app.add_flag("-q,--quiet", quiet, "no progress bar");

  // patterns
  fringe::PatternsJob patterns_job;
  PatternFlags patterns_flags;
  std::string patterns_out;
  CLI::App* patterns = app.add_subcommand(
      "patterns", "write projector pattern PNGs and a scan.json template for the captures");
  patterns_flags.Add(patterns);
  patterns->add_option("--width", patterns_job.width, "projector width, pixels")
      ->capture_default_str();
  patterns->add_option("--height", patterns_job.height, "projector height, pixels")
      ->capture_default_str();
  patterns->add_option("--gamma", patterns_job.gamma, "pre-compensate a projector gamma")
      ->capture_default_str();
  patterns->add_option("-o,--output", patterns_out, "output folder")->required();

  // simulate
  fringe::SimulateJob simulate_job;
  PatternFlags simulate_flags;
  std::string simulate_out;
  CLI::App* simulate =
      app.add_subcommand("simulate", "render a virtual scan (fringe-scan/1 + ground truth)");
  simulate->add_option("--scene", simulate_job.scene, "built-in scene name or scene JSON file")
      ->capture_default_str();
  simulate_flags.Add(simulate);
  simulate->add_option("--noise",
                       simulate_job.noise_sigma_dn,
                       "Gaussian sensor noise sigma, grey levels (default: the scene's)");
  simulate
      ->add_option("--bit-depth",
                   simulate_job.bit_depth,
                   "8 or 16 (default: the scene's); light levels keep their fraction of full "
                   "scale, --noise is in the output's grey levels")
      ->check(CLI::IsMember({0, 8, 16}));
  simulate->add_option("--seed", simulate_job.seed, "noise seed (default: the scene's)");
  simulate->add_option("--camera-width",
                       simulate_job.camera_width,
                       "rescale the scene's camera to this width (same field of view)");
  bool list_scenes = false;
  std::string velocity, shift_errors;
  simulate->add_flag("--list-scenes", list_scenes, "list the built-in scenes and exit");
  simulate->add_option(
      "--spp", simulate_job.samples_per_pixel, "camera samples per pixel (1, 4, 9, ...)");
  simulate->add_option("--noise-model",
                       simulate_job.noise_model,
                       "gaussian or physical (shot + read + quantization)");
  simulate->add_option(
      "--projector-gamma", simulate_job.projector_gamma, "projector response exponent");
  simulate->add_option(
      "--projector-sampling", simulate_job.projector_sampling, "analytic or pixel-grid");
  simulate->add_option(
      "--f-number", simulate_job.f_number, "camera f-number (thin-lens defocus; with --focus-mm)");
  simulate->add_option("--focus-mm", simulate_job.focus_mm, "camera focus distance, mm");
  simulate->add_option("--velocity", velocity, "rigid motion per image, mm: x,y,z (conveyor)");
  simulate->add_option(
      "--shift-errors", shift_errors, "phase-shifter error per image, rad: e0,e1,...");
  simulate->add_flag(
      "--interreflection", simulate_job.interreflection, "one diffuse bounce between objects");
  simulate
      ->add_option("--poses",
                   simulate_job.poses,
                   "scene calibration-board: board poses (captures for `fringe calibrate`)")
      ->capture_default_str();
  simulate->add_option(
      "-o,--output", simulate_out, "output folder (required unless --list-scenes)");

  // reconstruct
  fringe::ReconstructJob reconstruct_job;
  std::string scan_path, cloud_path, xyz_path, report_path, calib_path, previews_path;
  std::string unwrap_name = "auto";
  bool ascii = false, majority_repair = false, no_normals = false, both_axes = false;
  CLI::App* reconstruct = app.add_subcommand("reconstruct", "scan.json in, metric point cloud out");
  reconstruct->add_option("scan", scan_path, "fringe-scan/1 manifest")
      ->required()
      ->check(CLI::ExistingFile);
  reconstruct->add_option("-o,--output", cloud_path, "PLY point cloud to write")->required();
  reconstruct->add_option("--xyz-map", xyz_path, "also write an organized XYZ map (TIFF)");
  reconstruct->add_option("--report", report_path, "also write a JSON report");
  reconstruct->add_option("--previews", previews_path, "also write PNG previews to this folder");
  reconstruct->add_option("--calibration", calib_path, "use this calibration, not the scan's");
  std::string phase_method = "auto";
  reconstruct
      ->add_option("--phase-method",
                   phase_method,
                   "phase retrieval: auto, least-squares, 3-step, 4-step, hariharan-5, 7-step, "
                   "carre, aia, ratio-3, 2+1, ftp, ftp-orthogonal (see docs/phase.md)")
      ->capture_default_str();
  std::string spatial_method = "reliability";
  reconstruct
      ->add_option("--spatial-method",
                   spatial_method,
                   "spatial unwrapping: scanline, flood, quality, multilevel, reliability, "
                   "goldstein, wls, tiled (see docs/unwrap.md)")
      ->capture_default_str();
  reconstruct
      ->add_option("--unwrap",
                   unwrap_name,
                   "unwrapping: auto, hierarchical, gray (temporal) or spatial (one frequency + "
                   "a marker image)")
      ->check(CLI::IsMember({"auto", "hierarchical", "gray", "spatial"}))
      ->capture_default_str();
  reconstruct
      ->add_option("--min-modulation",
                   reconstruct_job.options.min_modulation_8bit,
                   "fringe modulation threshold, 8-bit grey levels (scaled for 16-bit)")
      ->capture_default_str();
  reconstruct
      ->add_option("--unwrap-confidence",
                   reconstruct_job.options.unwrap_confidence,
                   "drop pixels whose fringe-order decision fails with probability above "
                   "erfc(this), from their modulation and the sensor noise (0 = keep all)")
      ->capture_default_str();
  reconstruct->add_option("--max-point-noise",
                          reconstruct_job.options.max_point_sigma_mm,
                          "drop points whose predicted depth noise exceeds this, mm (0 = keep)");
  reconstruct
      ->add_option("--max-gross-fraction",
                   reconstruct_job.options.max_gross_fraction,
                   "drop the noisiest points until the expected fraction of points more than "
                   "1 mm off is at most this (0 = keep)")
      ->capture_default_str();
  reconstruct->add_option("--noise-sigma",
                          reconstruct_job.options.noise_sigma,
                          "sensor noise per sample, grey levels (default: measured)");
  reconstruct
      ->add_option("--growth-layers",
                   reconstruct_job.options.growth.max_layers,
                   "pixel rings that undecided fringe orders may be grown from neighbours "
                   "(0 = off)")
      ->capture_default_str();
  reconstruct->add_flag("--majority-repair",
                        majority_repair,
                        "also repair contradicted fringe orders by neighbour majority vote");
  reconstruct->add_flag(
      "--both-axes", both_axes, "triangulate from projector column and row when both are coded");
  bool no_response = false;
  reconstruct->add_flag("--no-response-correction",
                        no_response,
                        "the patterns were pre-distorted: do not correct the phase for the "
                        "calibration's projector response");
  std::string reference_scan;
  reconstruct->add_option("--reference",
                          reference_scan,
                          "reference-plane calibrations: scan.json of the bare reference plane "
                          "(default: the calibration's reference_phase)");
  reconstruct
      ->add_option("--carrier",
                   reconstruct_job.carrier,
                   "reference-plane calibrations: carrier removal: reference, plane, slope, "
                   "polynomial (P-PMP) or spectrum (plane and polynomial fit the bare plane "
                   "around the object)")
      ->check(CLI::IsMember({"reference", "plane", "slope", "polynomial", "spectrum"}))
      ->capture_default_str();
  reconstruct
      ->add_option("--fringe-axis",
                   reconstruct_job.fringe_axis,
                   "reference-plane calibrations: the fringe-coding axis, x or y")
      ->check(CLI::IsMember({"x", "y"}))
      ->capture_default_str();
  reconstruct->add_flag("--ascii", ascii, "write ASCII PLY instead of binary");
  reconstruct->add_flag("--no-normals", no_normals, "leave normals out of the PLY");

  // evaluate
  fringe::EvaluateJob evaluate_job;
  std::string eval_cloud, eval_truth, eval_scan, eval_report, eval_png;
  CLI::App* evaluate = app.add_subcommand(
      "evaluate", "compare a reconstruction with the ground truth of a simulated scan");
  evaluate->add_option("cloud", eval_cloud, "PLY cloud or XYZ-map TIFF")
      ->required()
      ->check(CLI::ExistingFile);
  evaluate->add_option("--truth", eval_truth, "truth folder written by `fringe simulate`")
      ->required()
      ->check(CLI::ExistingDirectory);
  evaluate->add_option("--scan", eval_scan, "scan.json (default: beside the truth folder)");
  evaluate->add_option("--report", eval_report, "write the figures as JSON");
  evaluate->add_option("--error-png", eval_png, "write a false-colour error map");
  evaluate->add_option("--gross-mm", evaluate_job.gross_outlier_mm, "gross outlier distance")
      ->capture_default_str();

  // calibrate
  fringe::CalibrateJob calibrate_job;
  std::string calibrate_dir, calibrate_out, calibrate_report;
  CLI::App* calibrate = app.add_subcommand(
      "calibrate", "camera + projector calibration from board captures, with a report");
  calibrate
      ->add_option("captures", calibrate_dir, "folder with captures.json (docs/calibration.md)")
      ->required()
      ->check(CLI::ExistingDirectory);
  calibrate->add_option("-o,--output", calibrate_out, "fringe-calibration/1 to write")->required();
  calibrate->add_option("--report", calibrate_report, "report JSON (default: beside the output)");
  calibrate
      ->add_option("--refinement",
                   calibrate_job.refinement,
                   "corner refinement: subpix, point-symmetry or hilbert")
      ->capture_default_str();

  // calibrate-gamma
  fringe::CalibrateGammaJob gamma_job;
  std::string gamma_scan, gamma_calib, gamma_out;
  CLI::App* calibrate_gamma = app.add_subcommand(
      "calibrate-gamma", "projector response from captures of a flat target, into a calibration");
  calibrate_gamma->add_option("scan", gamma_scan, "scan.json of flat images or >= 8 fringes")
      ->required()
      ->check(CLI::ExistingFile);
  calibrate_gamma->add_option(
      "--calibration", gamma_calib, "calibration to extend (default: the scan's)");
  calibrate_gamma->add_option("-o,--output", gamma_out, "calibration JSON to write")->required();
  calibrate_gamma->add_option("--lut-size", gamma_job.lut_size, "response samples (0: power law)")
      ->capture_default_str();

  // calibrate-reference-plane
  fringe::CalibrateReferencePlaneJob rp_job;
  std::string rp_geometry, rp_reference, rp_inclined, rp_point, rp_normal, rp_out;
  std::string rp_method = "linear", rp_axis = "x";
  std::vector<std::string> rp_planes;
  CLI::App* calibrate_rp = app.add_subcommand(
      "calibrate-reference-plane",
      "phase-height calibration of a reference-plane scanner from captures of the reference "
      "plane and of planes at known heights (or one inclined plane)");
  calibrate_rp->footer(
      "Examples:\n"
      "  fringe calibrate-reference-plane --geometry rig.json --reference ref/scan.json \\\n"
      "      --plane 1:h1/scan.json --plane 2:h2/scan.json --plane 3:h3/scan.json \\\n"
      "      --method quadratic -o cal.json\n"
      "  fringe calibrate-reference-plane --geometry rig.json --reference ref/scan.json \\\n"
      "      --inclined tilt/scan.json --inclined-point 0,0,2 --inclined-normal 0.1,0,1 \\\n"
      "      --method inclined -o cal.json\n"
      "Then: fringe reconstruct object/scan.json --calibration cal.json -o cloud.ply");
  calibrate_rp
      ->add_option("--geometry",
                   rp_geometry,
                   "\"model\": \"reference-plane\" file: the camera, its pose above the plane, the "
                   "nominal illumination (docs/formats.md)")
      ->required()
      ->check(CLI::ExistingFile);
  calibrate_rp->add_option("--reference", rp_reference, "scan.json of the bare reference plane")
      ->required()
      ->check(CLI::ExistingFile);
  calibrate_rp->add_option("--plane",
                           rp_planes,
                           "HEIGHT:SCAN.json, a plane parallel to the reference at HEIGHT mm "
                           "towards the camera (repeat; the samples of linear/quadratic, checks "
                           "of the other methods)");
  calibrate_rp->add_option("--inclined", rp_inclined, "scan.json of one inclined plane")
      ->check(CLI::ExistingFile);
  calibrate_rp->add_option(
      "--inclined-point", rp_point, "a point of the inclined plane, x,y,z mm, plane frame");
  calibrate_rp->add_option(
      "--inclined-normal", rp_normal, "the inclined plane's normal nx,ny,nz, plane frame");
  calibrate_rp
      ->add_option("--method",
                   rp_method,
                   "linear (per pixel Z = K dPhi), quadratic (per pixel Z = a dPhi^2 + b dPhi + "
                   "c), inclined, inclined-quadratic (one inclined plane + calibrated camera), "
                   "geometry (the exact model of --geometry; stores the reference phase)")
      ->check(CLI::IsMember({"linear", "quadratic", "inclined", "inclined-quadratic", "geometry"}))
      ->capture_default_str();
  calibrate_rp->add_option("--axis", rp_axis, "fringe-coding axis of the scans: x or y")
      ->check(CLI::IsMember({"x", "y"}))
      ->capture_default_str();
  calibrate_rp
      ->add_option("--min-modulation",
                   rp_job.min_modulation_8bit,
                   "fringe modulation threshold, 8-bit grey levels (scaled for 16-bit)")
      ->capture_default_str();
  calibrate_rp
      ->add_option("--min-sensitivity",
                   rp_job.min_sensitivity_fraction,
                   "pixels whose height sensitivity dPhi/dh is below this fraction of the median "
                   "are not measured (near the camera ray parallel to the light)")
      ->check(CLI::Range(0.0, 0.99))
      ->capture_default_str();
  calibrate_rp
      ->add_option("-o,--output",
                   rp_out,
                   "fringe-calibration/1 to write (per-pixel maps and the reference phase as "
                   "float TIFFs beside it)")
      ->required();

  // demo
  fringe::DemoJob demo_job;
  std::string demo_out = "demo-out";
  PatternFlags demo_flags;
  CLI::App* demo = app.add_subcommand(
      "demo", "simulate the built-in scene, reconstruct and evaluate it into one folder");
  demo->add_option("-o,--output", demo_out, "output folder")->capture_default_str();
  demo->add_option("--noise", demo_job.noise_sigma_dn, "sensor noise sigma, grey levels")
      ->capture_default_str();
  demo_flags.Add(demo);

  bool json = false;
  for (CLI::App* sub : {patterns,
                        simulate,
                        reconstruct,
                        evaluate,
                        calibrate,
                        calibrate_gamma,
                        calibrate_rp,
                        demo}) {
    sub->add_flag("--json", json, "print the full JSON summary");
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }

  const fringe::ProgressCallback progress =
      quiet ? fringe::ProgressCallback{} : fringe::MakeTerminalProgressBar();
  try {
    if (*patterns) {
      patterns_job.set = patterns_flags.ToOptions();
      patterns_job.output = patterns_out;
      Print(fringe::RunPatternsJob(patterns_job), true);
    } else if (*simulate && list_scenes) {
      for (const std::string& line : fringe::ListScenes()) std::cout << line << "\n";
    } else if (*simulate) {
      if (simulate_out.empty()) {
        FRINGE_THROW(fringe::InvalidArgumentError) << "simulate: -o/--output is required";
      }
      simulate_job.set = simulate_flags.ToOptions();
      if (!velocity.empty())
        simulate_job.velocity_mm_per_frame = fringe::ParseNumberList(velocity, "--velocity");
      if (!shift_errors.empty()) {
        simulate_job.shift_errors_rad = fringe::ParseNumberList(shift_errors, "--shift-errors");
      }
      simulate_job.output = simulate_out;
      Print(fringe::RunSimulateJob(simulate_job, progress), true);
    } else if (*reconstruct) {
      reconstruct_job.scan = scan_path;
      reconstruct_job.cloud = cloud_path;
      reconstruct_job.xyz_map = xyz_path;
      reconstruct_job.report = report_path;
      reconstruct_job.previews = previews_path;
      reconstruct_job.calibration = calib_path;
      reconstruct_job.ply_format =
          ascii ? fringe::PlyFormat::kAscii : fringe::PlyFormat::kBinaryLittleEndian;
      reconstruct_job.normals = !no_normals;
      reconstruct_job.options.unwrap = fringe::ParseUnwrapMethod(unwrap_name);
      reconstruct_job.options.phase_method = fringe::ParsePhaseMethod(phase_method);
      reconstruct_job.options.correct_response = !no_response;
      reconstruct_job.options.spatial.method = fringe::ParseSpatialMethod(spatial_method);
      reconstruct_job.options.repair_fringe_orders = majority_repair;
      reconstruct_job.options.use_both_axes = both_axes;
      reconstruct_job.reference_scan = reference_scan;
      Print(fringe::RunReconstructJob(reconstruct_job, progress), json);
    } else if (*evaluate) {
      evaluate_job.cloud = eval_cloud;
      evaluate_job.truth = eval_truth;
      evaluate_job.scan = eval_scan;
      evaluate_job.report = eval_report;
      evaluate_job.error_png = eval_png;
      Print(fringe::RunEvaluateJob(evaluate_job, progress), json);
    } else if (*calibrate) {
      calibrate_job.captures = calibrate_dir;
      calibrate_job.output = calibrate_out;
      calibrate_job.report = calibrate_report;
      const nlohmann::json summary = fringe::RunCalibrateJob(calibrate_job, progress);
      if (json) {
        std::cout << summary.dump(2) << "\n";
      } else {
        std::cout << summary["summary"].get<std::string>();
        std::cout << "verdict " << summary["verdict"].get<std::string>() << "\n";
        for (const auto& reason : summary["reasons"])
          std::cout << "  " << reason.get<std::string>() << "\n";
      }
      if (summary["verdict"] == "bad") return 1;
    } else if (*calibrate_gamma) {
      gamma_job.scan = gamma_scan;
      gamma_job.calibration = gamma_calib;
      gamma_job.output = gamma_out;
      Print(fringe::RunCalibrateGammaJob(gamma_job, progress), true);
    } else if (*calibrate_rp) {
      rp_job.geometry = rp_geometry;
      rp_job.reference = rp_reference;
      rp_job.inclined = rp_inclined;
      rp_job.output = rp_out;
      rp_job.method = fringe::ParsePhaseHeightFit(rp_method);
      rp_job.axis = rp_axis == "y" ? Axis::kY : Axis::kX;
      for (const std::string& plane : rp_planes) {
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
          FRINGE_THROW(fringe::InvalidArgumentError)
              << "--plane \"" << plane << "\": expected HEIGHT_MM:SCAN.json, e.g. 2.5:h2/scan.json";
        }
        const std::string scan = plane.substr(colon + 1);
        if (!std::filesystem::exists(scan)) {
          FRINGE_THROW(fringe::IoError) << "--plane " << plane << ": " << scan << " not found";
        }
        rp_job.planes.emplace_back(height, scan);
      }
      auto vector3 = [](const std::string& text, const char* flag) {
        const std::vector<double> v = fringe::ParseNumberList(text, flag);
        if (v.size() != 3) {
          FRINGE_THROW(fringe::InvalidArgumentError)
              << flag << " \"" << text << "\": expected three numbers x,y,z";
        }
        return Eigen::Vector3d(v[0], v[1], v[2]);
      };
      if (!rp_point.empty()) rp_job.inclined_point = vector3(rp_point, "--inclined-point");
      if (!rp_normal.empty()) rp_job.inclined_normal = vector3(rp_normal, "--inclined-normal");
      const nlohmann::json summary = fringe::RunCalibrateReferencePlaneJob(rp_job, progress);
      if (json) {
        std::cout << summary.dump(2) << "\n";
      } else {
        std::cout << summary["summary"].get<std::string>();
      }
    } else if (*demo) {
      demo_job.output = demo_out;
      demo_job.set = demo_flags.ToOptions();
      const nlohmann::json report = fringe::RunDemoJob(demo_job, progress);
      Print(report, json);
      std::cout << "outputs      " << demo_out
                << "/ (cloud.ply, xyz.tiff, *.png previews, report.json, scan/)\n";
    }
  } catch (const fringe::Error& e) {
    std::fprintf(stderr, "fringe: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fringe: internal error: %s\n", e.what());
    return 3;
  }
  return 0;
}
