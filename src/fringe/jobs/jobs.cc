#include "fringe/jobs/jobs.h"

#include "fringe/calib/board_capture.h"
#include "fringe/calib/calibrate.h"
#include "fringe/core/error.h"
#include "fringe/eval/evaluate.h"
#include "fringe/geometry/normals.h"
#include "fringe/geometry/triangulation.h"
#include "fringe/io/calibration_io.h"
#include "fringe/io/file_util.h"
#include "fringe/io/ground_truth.h"
#include "fringe/io/pattern_json.h"
#include "fringe/io/preview.h"
#include "fringe/io/scan.h"
#include "fringe/jobs/jobs_internal.h"
#include "fringe/jobs/reference_plane_job.h"
#include "fringe/phase/gamma.h"
#include "fringe/sim/scene.h"
#include "fringe/sim/simulator.h"

#include <opencv2/imgcodecs.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace fringe {
namespace fs = std::filesystem;
namespace {

void CheckAxisAndOutput(const fs::path& output, const char* job) {
  FRINGE_CHECK(!output.empty()) << job << ": an output folder is needed";
}

}  // namespace

Scene jobs_internal::LoadScene(const std::string& name) {
  for (const std::string& builtin : BuiltInSceneNames()) {
    if (builtin == name) return MakeBuiltInScene(name);
  }
  if (fs::exists(name)) return ReadSceneJson(name);
  std::ostringstream names;
  for (const std::string& builtin : BuiltInSceneNames()) names << " " << builtin;
  FRINGE_THROW(InvalidArgumentError) << "scene \"" << name << "\": neither a built-in scene ("
                                     << names.str() << " ) nor an existing scene JSON file";
}

namespace {

nlohmann::json TimesJson(const StageTimes& t) {
  return {{"phase_ms", t.phase_ms},
          {"unwrap_ms", t.unwrap_ms},
          {"repair_ms", t.repair_ms},
          {"triangulate_ms", t.triangulate_ms},
          {"filter_ms", t.filter_ms},
          {"total_ms", t.total_ms}};
}

// Depth statistics of the valid points.
nlohmann::json DepthJson(const Reconstruction& r) {
  double lo = INFINITY, hi = -INFINITY, sum = 0.0;
  long n = 0;
  for (int y = 0; y < r.xyz.rows; ++y) {
    for (int x = 0; x < r.xyz.cols; ++x) {
      if (!r.valid(y, x)) continue;
      const double z = r.xyz(y, x)[2];
      lo = std::min(lo, z), hi = std::max(hi, z), sum += z, ++n;
    }
  }
  if (n == 0) return {{"points", 0}};
  return {{"min_mm", lo}, {"max_mm", hi}, {"mean_mm", sum / n}};
}

void WritePreviews(const Reconstruction& r, const fs::path& folder) {
  io_internal::CreateFolder(folder);
  WriteMapPng(folder / "wrapped_phase.png", r.decoded.wrapped, {}, -M_PI, M_PI);
  WriteMapPng(folder / "unwrapped_phase.png", r.decoded.unwrapped, r.decoded.absolute.valid);
  WriteMapPng(folder / "modulation.png", r.decoded.modulation);
  std::vector<cv::Mat> channels;
  cv::split(r.xyz, channels);
  WriteMapPng(folder / "depth.png", channels[2], r.valid);
}

}  // namespace

nlohmann::json RunPatternsJob(const PatternsJob& job) {
  CheckAxisAndOutput(job.output, "patterns");
  FRINGE_CHECK(job.width > 0 && job.height > 0) << "patterns: projector size must be positive";
  FRINGE_CHECK(job.gamma > 0.0 && std::isfinite(job.gamma)) << "patterns: gamma must be > 0";
  const std::vector<PatternSpec> patterns = MakePatternSet(job.set);
  io_internal::CreateFolder(job.output);
  ScanManifest manifest;
  manifest.calibration = "calibration.json";
  for (size_t i = 0; i < patterns.size(); ++i) {
    char name[64];
    std::snprintf(name, sizeof(name), "pattern_%03zu.png", i);
    const cv::Mat image = RenderPattern8(patterns[i], job.width, job.height, job.gamma);
    FRINGE_CHECK_AS(IoError, cv::imwrite((job.output / name).string(), image))
        << (job.output / name).string() << ": cannot write";
    std::snprintf(name, sizeof(name), "capture_%03zu.png", i);
    manifest.images.push_back({name, patterns[i]});
  }
  WriteScanManifest(manifest, job.output / "scan.json");
  return {{"patterns", patterns.size()},
          {"projector", {{"width", job.width}, {"height", job.height}}},
          {"output", job.output.string()}};
}

// `fringe simulate --scene calibration-board`: board captures of the built-in rig for
// `fringe calibrate`, with the true calibration beside them.
nlohmann::json SimulateBoardJob(const SimulateJob& job, const ProgressCallback& progress) {
  Calibration rig = MakeBuiltInScene("sphere").calibration;
  if (job.camera_width > 0)
    rig = WithCameraWidth(MakeBuiltInScene("sphere"), job.camera_width).calibration;
  BoardCaptureOptions options;
  options.poses = job.poses;
  if (job.noise_sigma_dn >= 0.0) options.noise_sigma_dn = job.noise_sigma_dn;
  if (job.bit_depth != 0) options.bit_depth = job.bit_depth;
  if (job.seed >= 0) options.seed = static_cast<uint64_t>(job.seed);
  SimulateBoardCaptures(rig, options, job.output, progress);
  return {{"scene", job.scene},
          {"poses", options.poses},
          {"board",
           {{"inner_corners", {options.board.cols, options.board.rows}},
            {"pitch_mm", options.board.pitch_mm}}},
          {"camera", {{"width", rig.camera.width}, {"height", rig.camera.height}}},
          {"noise_sigma_dn", options.noise_sigma_dn},
          {"captures", (job.output / "captures.json").string()},
          {"true_calibration", (job.output / "calibration_true.json").string()}};
}

std::vector<std::string> ListScenes() {
  std::vector<std::string> lines = BuiltInSceneDescriptions();  // "name: description"
  lines.push_back(
      "calibration-board: checkerboard captures of the built-in rig for `fringe calibrate` "
      "(--poses N)");
  return lines;
}

nlohmann::json RunSimulateJob(const SimulateJob& job, const ProgressCallback& progress) {
  CheckAxisAndOutput(job.output, "simulate");
  if (job.scene == "calibration-board") return SimulateBoardJob(job, progress);
  Scene scene = jobs_internal::LoadScene(job.scene);
  if (job.noise_sigma_dn >= 0.0) scene.sensor.noise_sigma_dn = job.noise_sigma_dn;
  if (job.bit_depth != 0 && job.bit_depth != scene.sensor.bit_depth) {
    // The scene's light levels are in its own grey levels: keep the same exposure (fraction
    // of full scale) at the new depth. --noise is in the output's grey levels.
    const double scale =
        (std::ldexp(1.0, job.bit_depth) - 1.0) / (std::ldexp(1.0, scene.sensor.bit_depth) - 1.0);
    scene.illumination.projector_dn *= scale;
    scene.illumination.ambient_dn *= scale;
    if (job.noise_sigma_dn < 0.0) scene.sensor.noise_sigma_dn *= scale;
    scene.sensor.bit_depth = job.bit_depth;
  }
  if (job.seed >= 0) scene.sensor.seed = static_cast<uint64_t>(job.seed);
  if (job.camera_width > 0) scene = WithCameraWidth(scene, job.camera_width);
  if (job.samples_per_pixel > 0) scene.camera.samples_per_pixel = job.samples_per_pixel;
  if (!job.noise_model.empty()) scene.sensor.noise_model = ParseNoiseModel(job.noise_model);
  if (job.noise_sigma_dn >= 0.0 && job.noise_model.empty()) {
    scene.sensor.noise_model = NoiseModel::kGaussian;  // --noise asks for Gaussian noise
  }
  if (job.projector_gamma > 0.0) scene.projector.gamma = job.projector_gamma;
  if (!job.projector_sampling.empty()) {
    scene.projector.sampling = ParsePatternSampling(job.projector_sampling);
  }
  if (job.f_number > 0.0) {
    scene.camera.f_number = job.f_number;
    scene.camera.focus_distance_mm = job.focus_mm;
  }
  if (!job.velocity_mm_per_frame.empty()) {
    FRINGE_CHECK_EQ(job.velocity_mm_per_frame.size(), 3u)
        << "--velocity: expected x,y,z in mm per image";
    scene.frames.velocity_mm_per_frame = Eigen::Vector3d(
        job.velocity_mm_per_frame[0], job.velocity_mm_per_frame[1], job.velocity_mm_per_frame[2]);
  }
  if (!job.shift_errors_rad.empty()) scene.frames.shift_errors_rad = job.shift_errors_rad;
  if (job.interreflection) scene.illumination.interreflection = true;
  std::string why;
  FRINGE_CHECK(scene.IsValid(&why)) << "scene \"" << job.scene << "\": " << why;
  const std::vector<PatternSpec> patterns = MakePatternSet(job.set);
  const Simulation simulation = Simulate(scene, patterns, {}, progress);
  WriteSimulation(scene, patterns, simulation, job.output);
  return {
      {"scene", job.scene},
      {"images", patterns.size()},
      {"camera",
       {{"width", scene.calibration.camera.width}, {"height", scene.calibration.camera.height}}},
      {"noise_sigma_dn", scene.sensor.noise_sigma_dn},
      {"bit_depth", scene.sensor.bit_depth},
      {"lit_visible_pixels", cv::countNonZero(simulation.truth.lit_visible)},
      {"scan", (job.output / "scan.json").string()}};
}

// Per sinusoid group: its frequency and how its phase was retrieved (with estimated shifts).
nlohmann::json PhaseJson(const ScanPlan& plan, const Reconstruction& r) {
  nlohmann::json groups = nlohmann::json::array();
  for (size_t g = 0; g < plan.sinusoids.size(); ++g) {
    if (g >= r.decoded.summary.phase_messages.size() || r.decoded.summary.phase_messages[g].empty())
      continue;
    groups.push_back({{"axis", ToString(plan.sinusoids[g].axis)},
                      {"periods", plan.sinusoids[g].periods},
                      {"method", r.decoded.summary.phase_messages[g]}});
  }
  return groups;
}

nlohmann::json RunReconstructJob(const ReconstructJob& job, const ProgressCallback& progress) {
  const auto start = std::chrono::steady_clock::now();
  {
    // A reference-plane system has its own phase-to-height chain.
    fs::path calibration = job.calibration;
    if (calibration.empty()) {
      const ScanManifest manifest = ReadScanManifest(job.scan);
      if (!manifest.calibration.empty()) {
        calibration = manifest.calibration.is_absolute()
                          ? manifest.calibration
                          : job.scan.parent_path() / manifest.calibration;
      }
    }
    if (!calibration.empty() && fs::exists(calibration) &&
        ReadCalibrationModel(calibration) == "reference-plane") {
      return RunReferencePlaneReconstructJob(job, calibration, progress);
    }
  }
  const Scan scan = LoadScan(job.scan, job.calibration, progress);
  std::vector<PatternSpec> patterns;
  for (const ScanImage& image : scan.manifest.images) patterns.push_back(image.pattern);
  ReconstructOptions options = job.options;
  if (options.decode.significant_bits == 0) {
    options.decode.significant_bits = scan.significant_bits;
  }
  const Reconstructor reconstructor(scan.calibration, patterns, options);
  Reconstruction r;
  reconstructor.Reconstruct(scan.images, &r, progress);

  cv::Mat_<cv::Vec3f> normals;
  cv::Mat texture8;
  if (!job.cloud.empty() || !job.mesh.empty()) {
    if (job.normals) normals = ComputeMapNormals(r.xyz);
    const double full_scale = r.decoded.summary.bit_depth == 16 ? 65535.0 : 255.0;
    r.decoded.texture.convertTo(texture8, CV_8U, 255.0 / full_scale);
  }
  if (!job.cloud.empty()) {
    const PointCloud cloud =
        PointCloudFromMap(r.xyz, r.valid, texture8, normals, r.decoded.modulation);
    io_internal::CreateParentFolder(job.cloud);
    WritePly(cloud, job.cloud, job.ply_format);
  }
  nlohmann::json mesh_report;
  if (!job.mesh.empty()) {
    OrganizedMap map{r.xyz, r.valid, texture8, normals, r.decoded.modulation};
    MeshWriteOptions write;
    write.ascii = job.ply_format == PlyFormat::kAscii;
    write.normals = job.normals;
    mesh_report = WriteScanMesh(map, job.mesh_steps, ViewModel{}, job.mesh, write, progress);
  }
  if (!job.xyz_map.empty()) {
    io_internal::CreateParentFolder(job.xyz_map);
    WriteXyzMap(r.xyz, job.xyz_map);
  }
  if (!job.previews.empty()) WritePreviews(r, job.previews);

  const long pixels = static_cast<long>(r.valid.total());
  nlohmann::json report = {
      {"format", "fringe-report/1"},
      {"scan", job.scan.string()},
      {"images", scan.images.size()},
      {"camera",
       {{"width", scan.calibration.camera.width}, {"height", scan.calibration.camera.height}}},
      {"bit_depth", r.decoded.summary.bit_depth},
      {"decoding", reconstructor.plan().Describe()},
      {"points", r.summary.points},
      {"valid_fraction", pixels ? static_cast<double>(r.summary.points) / pixels : 0.0},
      {"fringe_order_repair",
       {{"pixels_changed", r.decoded.summary.repair.pixels_changed},
        {"pixels_invalidated", r.decoded.summary.repair.pixels_invalidated},
        {"iterations", r.decoded.summary.repair.iterations}}},
      {"noise_sigma", r.decoded.summary.noise_sigma},
      {"phase", PhaseJson(reconstructor.plan(), r)},
      {"low_confidence_pixels", r.decoded.summary.low_confidence_pixels},
      {"spatial",
       {{"regions", r.decoded.summary.spatial_regions},
        {"decided_regions", r.decoded.summary.decided_regions},
        {"marker_sightings", r.decoded.summary.marker_sightings}}},
      {"order_outliers", r.decoded.summary.order_outliers},
      {"grown_pixels", r.decoded.summary.grown_pixels},
      {"triangulation",
       {{"path", r.summary.triangulation.path},
        {"revised_pixels", r.summary.triangulation.revised_pixels}}},
      {"noisy_points", r.summary.filters.noisy_points},
      {"budget_points", r.summary.filters.budget_points},
      {"expected_gross", r.summary.filters.expected_gross},
      {"depth", DepthJson(r)},
      {"times", TimesJson(r.summary.times)},
      {"wall_ms",
       std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count()},
  };
  if (!job.cloud.empty()) report["cloud"] = job.cloud.string();
  if (!job.xyz_map.empty()) report["xyz_map"] = job.xyz_map.string();
  if (!job.mesh.empty()) report["mesh"] = mesh_report;
  jobs_internal::WriteReport(report, job.report);
  return report;
}

nlohmann::json RunEvaluateJob(const EvaluateJob& job, const ProgressCallback& progress) {
  const GroundTruth truth = ReadGroundTruth(job.truth);
  const fs::path scan_path = job.scan.empty() ? job.truth.parent_path() / "scan.json" : job.scan;
  const Scan scan = LoadScan(scan_path, {}, progress);
  std::vector<PatternSpec> patterns;
  for (const ScanImage& image : scan.manifest.images) patterns.push_back(image.pattern);
  const Reconstructor reconstructor(scan.calibration, patterns);

  cv::Mat_<cv::Vec3f> xyz;
  const std::string ext = job.cloud.extension().string();
  if (ext == ".tif" || ext == ".tiff" || ext == ".TIF" || ext == ".TIFF") {
    xyz = ReadXyzMap(job.cloud);
  } else {
    const PointCloud cloud = ReadPly(job.cloud);
    xyz = OrganizeCloud(cloud.points, scan.calibration.camera);
  }
  FRINGE_CHECK(xyz.size() == truth.xyz.size())
      << job.cloud.string() << ": map size " << xyz.cols << "x" << xyz.rows
      << " differs from the ground truth's " << truth.xyz.cols << "x" << truth.xyz.rows;
  // The noise prediction needs the pinhole triangulator's range derivative; a telecentric
  // projector has none yet: its figures come without the prediction.
  cv::Mat_<float> predicted;
  if (scan.calibration.projector_lens == ProjectorLens::kPinhole) {
    predicted = PredictRangeSigma(reconstructor, truth.xyz, truth.modulation, truth.noise_sigma_dn);
  }
  EvaluationOptions options;
  options.gross_outlier_mm = job.gross_outlier_mm;
  const EvaluationReport evaluation = Evaluate(xyz, {}, truth, predicted, options);
  nlohmann::json report = evaluation.ToJson();
  report["format"] = "fringe-evaluation/1";
  report["cloud"] = job.cloud.string();
  report["truth"] = job.truth.string();
  report["noise_sigma_dn"] = truth.noise_sigma_dn;
  report["decoding"] = reconstructor.plan().Describe();
  if (!job.error_png.empty()) {
    const cv::Mat_<float> error = ErrorMap(xyz, {}, truth);
    const double limit = std::isfinite(evaluation.predicted_rms_mm)
                             ? 4.0 * evaluation.predicted_rms_mm
                             : 4.0 * evaluation.rms_mm;
    WriteMapPng(job.error_png, error, {}, -limit, limit);
  }
  jobs_internal::WriteReport(report, job.report);
  return report;
}

nlohmann::json RunDemoJob(const DemoJob& job, const ProgressCallback& progress) {
  CheckAxisAndOutput(job.output, "demo");
  SimulateJob simulate;
  simulate.scene = "demo";
  simulate.set = job.set;
  simulate.noise_sigma_dn = job.noise_sigma_dn;
  simulate.output = job.output / "scan";
  const nlohmann::json simulated = RunSimulateJob(simulate, progress);

  ReconstructJob reconstruct;
  reconstruct.scan = job.output / "scan" / "scan.json";
  reconstruct.cloud = job.output / "cloud.ply";
  reconstruct.xyz_map = job.output / "xyz.tiff";
  reconstruct.report = job.output / "reconstruction.json";
  reconstruct.previews = job.output;
  const nlohmann::json reconstructed = RunReconstructJob(reconstruct, progress);

  EvaluateJob evaluate;
  evaluate.cloud = reconstruct.xyz_map;
  evaluate.truth = job.output / "scan" / "truth";
  evaluate.error_png = job.output / "error.png";
  const nlohmann::json evaluated = RunEvaluateJob(evaluate, progress);

  nlohmann::json report = {{"format", "fringe-demo/1"},
                           {"simulation", simulated},
                           {"reconstruction", reconstructed},
                           {"evaluation", evaluated}};
  jobs_internal::WriteReport(report, job.output / "report.json");
  return report;
}

nlohmann::json RunCalibrateGammaJob(const CalibrateGammaJob& job,
                                    const ProgressCallback& progress) {
  const Scan scan = LoadScan(job.scan, job.calibration, progress);
  // Flat images of a flat target at several levels, else the largest group of sinusoids.
  std::vector<cv::Mat> flats, fringes;
  std::vector<double> levels, shifts;
  for (size_t i = 0; i < scan.images.size(); ++i) {
    const PatternSpec& p = scan.manifest.images[i].pattern;
    if (p.kind == PatternKind::kFlat) {
      flats.push_back(scan.images[i]);
      levels.push_back(p.level);
    }
  }
  ResponseCalibrationOptions options;
  options.lut_size = job.lut_size;
  ResponseCalibration result;
  std::string source;
  if (flats.size() >= 3) {
    result = CalibrateProjectorResponse(flats, levels, options);
    source = std::to_string(flats.size()) + " flat images";
  } else {
    std::vector<PatternSpec> patterns;
    for (const ScanImage& image : scan.manifest.images) patterns.push_back(image.pattern);
    const ScanPlan plan = PlanScan(patterns);
    const SinusoidGroup* best = nullptr;
    for (const SinusoidGroup& g : plan.sinusoids) {
      if (g.ShiftsKnown() && (best == nullptr || g.images.size() > best->images.size())) best = &g;
    }
    FRINGE_CHECK(best != nullptr && best->images.size() >= 8)
        << job.scan.string()
        << ": calibrate-gamma needs >= 3 flat images (levels including 0 and 1) or >= 8 "
           "phase-shifted sinusoids with known shifts of a flat target";
    for (int i : best->images) fringes.push_back(scan.images[i]);
    result = CalibrateProjectorResponseFromFringes(fringes, best->shifts, options);
    source = std::to_string(fringes.size()) + " phase-shifted fringes";
  }
  Calibration calibration = scan.calibration;
  calibration.projector_response = result.response;
  WriteCalibration(calibration, job.output);
  return {{"format", "fringe-gamma/1"},
          {"scan", job.scan.string()},
          {"from", source},
          {"gamma", result.gamma},
          {"lut_size", result.response.lut.size()},
          {"rms_residual", result.rms_residual},
          {"gamma_rms_residual", result.gamma_rms_residual},
          {"pixels", result.pixels},
          {"calibration", job.output.string()}};
}

nlohmann::json RunCalibrateJob(const CalibrateJob& job, const ProgressCallback& progress) {
  CalibrationOptions options;
  options.detection.refinement = ParseCornerRefinement(job.refinement);
  const SystemCalibration result = CalibrateFolder(job.captures, options, progress);
  const std::filesystem::path report_path =
      job.report.empty() ? job.output.parent_path() / "calibration_report.json" : job.report;
  WriteCalibrationReport(result, report_path);
  if (result.usable) WriteCalibration(result.calibration, job.output);
  nlohmann::json summary = {{"format", "fringe-calibrate/1"},
                            {"captures", job.captures.string()},
                            {"verdict", result.report.verdict},
                            {"reasons", result.report.reasons},
                            {"report", report_path.string()},
                            {"summary", result.report.BriefReport()}};
  if (result.usable) summary["calibration"] = job.output.string();
  return summary;
}

std::string SummarizeReport(const nlohmann::json& report) {
  std::ostringstream s;
  auto line = [&](const nlohmann::json& r) {
    if (r.contains("decoding") && !r.contains("rms_mm")) {
      s << "decoding     " << r["decoding"].get<std::string>() << "\n";
    }
    if (r.contains("points")) {
      s << "points       " << r["points"].get<long>();
      if (r.contains("times")) s << " in " << r["times"]["total_ms"].get<double>() << " ms";
      s << "\n";
    }
    if (r.contains("rms_mm")) {
      s << "accuracy     rms " << r["rms_mm"].get<double>() * 1000.0 << " um";
      if (r.contains("rms_over_predicted") && r["rms_over_predicted"].is_number()) {
        s << " = " << r["rms_over_predicted"].get<double>() << " x the noise-law bound";
      }
      s << "\n";
      if (r.contains("completeness"))
        s << "completeness " << 100.0 * r["completeness"].get<double>() << " %\n";
      if (r.contains("gross_outliers"))
        s << "outliers     " << r["gross_outliers"].get<long>() << " points > "
          << r.value("gross_outlier_mm", 1.0) << " mm\n";
    }
  };
  // Mesh output (fringe mesh, reconstruct --mesh) and poses (fringe register).
  const auto mesh_line = [&](const nlohmann::json& r) {
    if (r.contains("steps") && r["steps"].is_array()) {
      for (const nlohmann::json& step : r["steps"]) {
        s << "step         " << step.value("step", "") << " " << step.value("spec", "") << ": "
          << step.value("vertices", 0L) << " vertices, " << step.value("triangles", 0L)
          << " triangles, " << step.value("ms", 0.0) << " ms\n";
      }
    }
    if (r.contains("output") && r["output"].is_object()) {
      const nlohmann::json& o = r["output"];
      s << "mesh         " << o.value("file", "") << ": " << o.value("vertices", 0L)
        << " vertices, " << o.value("triangles", 0L) << " triangles"
        << (o.value("closed", false) ? ", closed" : "") << "\n";
    }
  };
  if (report.value("format", "") == "fringe-pose/1") {
    const nlohmann::json& m = report["target_from_source"];
    s << "pose         t = (" << m[0][3].get<double>() << ", " << m[1][3].get<double>() << ", "
      << m[2][3].get<double>() << ") mm, method " << report.value("method", "") << "\n";
    if (report.contains("fitness")) {
      s << "fit          fitness " << report["fitness"].get<double>() << ", inlier rms "
        << report["inlier_rmse_mm"].get<double>() * 1000.0 << " um\n";
    }
    if (!report.value("reliable", true))
      s << "warning      " << report.value("message", "") << "\n";
    return s.str();
  }
  const std::string format = report.value("format", "");
  if (format == "fringe-merge/1" || format == "fringe-scan-360/1") {
    s << "views        " << report.value("views", 0) << "\n";
    if (report.contains("registration")) {
      const nlohmann::json& g = report["registration"];
      long loops = 0, pruned = 0;
      for (const nlohmann::json& e : g["edges"]) {
        loops += e.value("loop_closure", false) ? 1 : 0;
        pruned += e.value("pruned", false) ? 1 : 0;
      }
      s << "registration " << g["edges"].size() << " edges (" << loops << " loop closures, "
        << pruned << " pruned), " << g.value("method", "") << " ICP";
      if (g["ring_closure_before_deg"].is_number() &&
          std::isfinite(g["ring_closure_before_deg"].get<double>())) {
        s << ", ring closure before the pose graph " << g["ring_closure_before_deg"].get<double>()
          << " deg";
      }
      s << "\n";
    }
    if (report.contains("poses")) {
      const nlohmann::json& p = report["poses"];
      s << "pose errors  worst " << p["worst_nominal_error_mm"].get<double>() * 1000.0
        << " um as reported, " << p["worst_error_mm"].get<double>() * 1000.0
        << " um registered; closure " << p["closure_after_deg"].get<double>() << " deg\n";
    }
    if (report.contains("merge"))
      s << "merge        " << report["merge"].value("summary", "") << "\n";
    if (report.contains("accuracy") && report["accuracy"].is_object() &&
        report["accuracy"].contains("model_to_truth")) {
      const nlohmann::json& a = report["accuracy"];
      s << "accuracy     model to truth: " << a.value("summary", "") << "\n";
      s << "             one view: rms "
        << a["single_view_0_to_truth"]["rms_mm"].get<double>() * 1000.0 << " um (predicted sigma "
        << a["single_view_predicted_sigma_mm"].get<double>() * 1000.0 << " um); coverage "
        << 100.0 * a["coverage"].get<double>() << " %\n";
    }
    return s.str();
  }
  if (report.contains("reconstruction")) {
    line(report["reconstruction"]);
    line(report["evaluation"]);
  } else {
    line(report);
    if (report.value("format", "") == "fringe-mesh-report/1") mesh_line(report);
    if (report.contains("mesh")) mesh_line(report["mesh"]);
  }
  return s.str();
}

}  // namespace fringe
