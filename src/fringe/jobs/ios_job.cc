#include "fringe/jobs/ios_job.h"

#include "fringe/core/error.h"
#include "fringe/core/timing.h"
#include "fringe/io/calibration_io.h"
#include "fringe/ios/evaluate.h"
#include "fringe/jobs/jobs_internal.h"
#include "fringe/merge/view.h"
#include "fringe/mesh/mesh_io.h"
#include "fringe/register/global.h"
#include "fringe/register/multiview.h"
#include "fringe/sim/dental_arch.h"
#include "fringe/sim/intraoral.h"
#include "fringe/sim/mesh.h"
#include "fringe/sim/simulator.h"

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <random>

namespace fringe {
namespace fs = std::filesystem;
namespace {

constexpr int kMinPatches = 10;

nlohmann::json ReadJsonFile(const fs::path& path) {
  std::ifstream in(path);
  if (!in) FRINGE_THROW(IoError) << path.string() << ": cannot open";
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    FRINGE_THROW(FormatError) << path.string() << ": not JSON (" << e.what() << ")";
  }
}

SurfaceMesh ToSurface(const TriangleMesh& mesh) {
  SurfaceMesh s;
  s.vertices = mesh.vertices;
  s.triangles = mesh.triangles;
  s.normals = mesh.normals;
  return s;
}

// Depth in µm as a 16-bit PNG (0 = none): xyz = z · Ray(pixel) on the camera's rays.
void WriteDepth(const cv::Mat& xyz, const fs::path& path) {
  cv::Mat depth(xyz.size(), CV_16UC1, cv::Scalar(0));
  for (int r = 0; r < xyz.rows; ++r) {
    for (int c = 0; c < xyz.cols; ++c) {
      const float z = xyz.at<cv::Vec3f>(r, c)[2];
      if (z == z && z > 0.0f && z < 65.0f)
        depth.at<uint16_t>(r, c) = static_cast<uint16_t>(std::lround(z * 1000.0f));
    }
  }
  FRINGE_CHECK_AS(IoError, cv::imwrite(path.string(), depth))
      << path.string() << ": cannot write PNG";
}

cv::Mat ReadDepth(const fs::path& path, const PinholeModel& camera) {
  const cv::Mat depth = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  if (depth.empty()) FRINGE_THROW(IoError) << path.string() << ": cannot read the patch map";
  if (depth.type() != CV_16UC1 || depth.cols != camera.width || depth.rows != camera.height) {
    FRINGE_THROW(FormatError) << path.string() << ": a patch map must be a " << camera.width << "×"
                              << camera.height << " 16-bit depth PNG";
  }
  cv::Mat xyz(depth.size(), CV_32FC3, cv::Scalar::all(std::numeric_limits<float>::quiet_NaN()));
  for (int r = 0; r < depth.rows; ++r) {
    for (int c = 0; c < depth.cols; ++c) {
      const uint16_t d = depth.at<uint16_t>(r, c);
      if (d == 0) continue;
      const Eigen::Vector3d p = (d * 1e-3) * camera.Ray(Eigen::Vector2d(c, r));
      xyz.at<cv::Vec3f>(r, c) = cv::Vec3f(p.x(), p.y(), p.z());
    }
  }
  return xyz;
}

Eigen::Isometry3d RandomPoseError(std::mt19937_64& rng, double deg, double mm) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector3d axis(n(rng), n(rng), n(rng));
  Eigen::Isometry3d e = Eigen::Isometry3d::Identity();
  e.linear() = Eigen::AngleAxisd(deg * M_PI / 180.0 * n(rng), axis.normalized()).toRotationMatrix();
  e.translation() = mm * Eigen::Vector3d(n(rng), n(rng), n(rng));
  return e;
}

// cam_from_jaw halfway through the last `steps` images of the patch (the finest frequency of a
// hierarchical set).
Eigen::Isometry3d ReconstructedPose(const PatchCapture& capture, int steps) {
  const int n = static_cast<int>(capture.cam_from_jaw.size());
  const double middle = n - 0.5 * (std::min(steps, n) + 1);
  const int a = std::clamp(static_cast<int>(std::floor(middle)), 0, n - 1);
  const int b = std::min(a + 1, n - 1);
  const double t = middle - a;
  const Eigen::Isometry3d& pa = capture.cam_from_jaw[a];
  const Eigen::Isometry3d& pb = capture.cam_from_jaw[b];
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() =
      Eigen::Quaterniond(pa.linear()).slerp(t, Eigen::Quaterniond(pb.linear())).toRotationMatrix();
  pose.translation() = (1.0 - t) * pa.translation() + t * pb.translation();
  return pose;
}

nlohmann::json EvaluationJson(const DentalEvaluation& e) {
  nlohmann::json teeth = nlohmann::json::array();
  for (const ToothTrueness& t : e.teeth) {
    teeth.push_back({{"fdi", t.fdi},
                     {"points", t.points},
                     {"rms_um", 1000.0 * t.rms_mm},
                     {"mean_um", 1000.0 * t.mean_mm},
                     {"range_um", 1000.0 * t.range_mm}});
  }
  nlohmann::json cross = nlohmann::json::array();
  for (const CrossArchDistance& c : e.cross_arch) {
    cross.push_back({{"a", c.a},
                     {"b", c.b},
                     {"reference_mm", c.reference_mm},
                     {"scan_mm", c.scan_mm},
                     {"error_um", 1000.0 * c.error_mm},
                     {"sigma_um", 1000.0 * c.sigma_mm}});
  }
  return {{"rms_um", 1000.0 * e.rms_mm},
          {"mean_um", 1000.0 * e.mean_mm},
          {"range_um", 1000.0 * e.range_mm},
          {"p95_abs_um", 1000.0 * e.p95_abs_mm},
          {"points", e.points},
          {"excluded", e.excluded},
          {"coverage", e.coverage},
          {"teeth", teeth},
          {"cross_arch", cross},
          {"summary", e.BriefReport()}};
}

}  // namespace

IosScanJob::IosScanJob() { set.periods = {1, 8, 48}; }

nlohmann::json RunIosScanJob(const IosScanJob& job, const ProgressCallback& progress) {
  const auto start = std::chrono::steady_clock::now();
  if (job.session.empty()) FRINGE_THROW(InvalidArgumentError) << "ios: a session folder is needed";
  const Jaw jaw = ParseJaw(job.jaw);
  const std::string jaw_name(JawName(jaw));

  // The session: new, or the other jaw added to it.
  const fs::path session_file = job.session / "session.json";
  nlohmann::json session;
  if (fs::exists(session_file)) {
    session = ReadJsonFile(session_file);
    if (session.value("format", "") != "fringe-ios-session/1") {
      FRINGE_THROW(FormatError) << session_file.string()
                                << ": format: expected \"fringe-ios-session/1\"";
    }
  } else {
    if (job.patient.chart_number.empty()) {
      FRINGE_THROW(InvalidArgumentError)
          << "ios: a new session needs the patient's chart number (--chart)";
    }
    session = {{"format", "fringe-ios-session/1"}, {"jaws", nlohmann::json::object()}};
  }
  if (!job.patient.chart_number.empty()) {
    session["patient"] = {{"chart_number", job.patient.chart_number},
                          {"name", job.patient.name},
                          {"notes", job.patient.notes},
                          {"teeth", job.patient.teeth}};
  }

  // The mouth: a generated arch (or the user's typodont) in the jaw frame.
  DentalArchOptions arch_options;
  arch_options.jaw = jaw;
  arch_options.seed = job.seed;
  arch_options.missing = job.missing;
  arch_options.preparations = job.preparations;
  Scene scene;
  IntraoralProbeOptions probe;
  probe.projector = ParseProbeProjector(job.probe);
  probe.camera_width = job.camera_width;
  scene = MakeProbeScene(probe);
  if (!job.noise) {
    scene.sensor.noise_model = NoiseModel::kGaussian;
    scene.sensor.noise_sigma_dn = 0.0;
  }
  DentalReference reference;
  std::vector<Eigen::Vector3d> curve;
  if (job.typodont.empty()) {
    const DentalArch arch = MakeDentalArch(arch_options);
    DentalOptics optics;
    optics.enamel_subsurface_fraction = job.enamel_subsurface;
    optics.enamel_subsurface_sigma_mm = job.enamel_subsurface_sigma_mm;
    AddDentalArch(arch, Eigen::Isometry3d::Identity(), optics, &scene);
    std::vector<int> labels;
    reference.mesh = ToSurface(arch.Combined(&labels));
    reference.triangle_labels = labels;
    for (const DentalTooth& t : arch.teeth) reference.landmarks[t.fdi] = t.reference_point;
    curve = arch.arch_curve;
  } else {
    auto mesh = std::make_shared<TriangleMesh>(ReadMesh(job.typodont));
    Primitive p;
    p.name = "typodont";
    p.kind = PrimitiveKind::kMesh;
    p.mesh = mesh;
    p.mesh_file = job.typodont;
    p.albedo = 0.8;
    p.specular = 0.2;
    p.shininess = 60.0;
    scene.objects.push_back(p);
    reference.mesh = ToSurface(*mesh);
    // The occlusal line: the top of the mesh per slice along x, as a curve.
    const Eigen::AlignedBox3d box = mesh->Bounds();
    const int slices = 40;
    std::vector<Eigen::Vector3d> top(slices, Eigen::Vector3d::Constant(NAN));
    for (const Eigen::Vector3f& v : mesh->vertices) {
      const int i =
          std::clamp(static_cast<int>((v.x() - box.min().x()) / (box.sizes().x() + 1e-9) * slices),
                     0,
                     slices - 1);
      if (!(top[i].z() >= v.z())) top[i] = v.cast<double>();
    }
    for (const Eigen::Vector3d& t : top) {
      if (t.allFinite()) curve.push_back(t);
    }
  }
  std::string why;
  if (!scene.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "ios: scene: " << why;

  ScanPathOptions path;
  path.passes.clear();
  for (const std::string& p : job.passes) path.passes.push_back(ParseScanPass(p));
  path.speed_mm_s = job.speed_mm_s;
  path.patches_per_s = job.patches_per_s;
  path.tilt_deg = job.tilt_deg;
  path.tremor_mm = job.tremor_mm;
  path.tremor_deg = job.tremor_deg;
  const uint64_t hand_seed = job.hand_seed != 0 ? job.hand_seed : job.seed;
  path.seed = hand_seed;
  path.start_fraction = job.start_fraction;
  path.end_fraction = job.end_fraction;
  const std::vector<PatternSpec> patterns = MakePatternSet(job.set);
  const std::vector<PatchCapture> captures =
      MakeScanPath(curve, probe, path, static_cast<int>(patterns.size()));
  std::vector<double> nominal_shifts;
  for (const PatternSpec& p : patterns) nominal_shifts.push_back(p.shift);

  ReconstructOptions options = job.reconstruct;
  if (options.decode.significant_bits == 0)
    options.decode.significant_bits = scene.sensor.bit_depth;
  const Reconstructor reconstructor(scene.calibration, patterns, options);
  const PinholeModel& camera = scene.calibration.camera;
  Stitcher stitcher(camera, job.stitch);
  const SceneTracer tracer(scene.objects);  // the mouth is built once; the probe moves

  const fs::path jaw_dir = job.session / jaw_name;
  fs::create_directories(jaw_dir / "patches");
  fs::create_directories(job.session / "truth");
  Reconstruction r;
  ReconstructionWorkspace workspace;
  std::mt19937_64 tracker_rng(hand_seed * 7919 + 3);
  double simulate_ms = 0.0, reconstruct_ms = 0.0, register_ms = 0.0, fuse_ms = 0.0;
  std::vector<double> per_patch_ms;
  nlohmann::json patches = nlohmann::json::array();
  std::vector<Eigen::Isometry3d> true_world_from_patch;  // world = first accepted patch's camera
  std::optional<Eigen::Isometry3d> jaw_from_world;
  {
    Progress scanning(
        progress, "ios: scan the " + jaw_name + " jaw", static_cast<long>(captures.size()));
    for (const PatchCapture& capture : captures) {
      auto t0 = std::chrono::steady_clock::now();
      Scene posed = scene;
      if (job.motion) {
        posed.frames.poses = capture.cam_from_jaw;
      } else {
        posed.frames.poses.assign(capture.cam_from_jaw.size(), capture.middle_cam_from_jaw);
      }
      posed.frames.shift_errors_rad =
          PiezoShiftErrors(probe, nominal_shifts, hand_seed * 100003 + capture.index);
      posed.sensor.seed = hand_seed * 1000003 + static_cast<uint64_t>(capture.index);
      const Simulation simulation = Simulate(posed, patterns, tracer);
      if (job.keep_images) {
        char folder[32];
        std::snprintf(folder, sizeof(folder), "patch_%04d", capture.index);
        WriteSimulation(posed, patterns, simulation, jaw_dir / "scans" / folder);
      }
      simulate_ms += MillisecondsSince(t0);

      t0 = std::chrono::steady_clock::now();
      reconstructor.Reconstruct(simulation.images, &workspace, &r);
      cv::Mat sigma;
      if (scene.calibration.projector_lens == ProjectorLens::kPinhole &&
          r.decoded.summary.noise_sigma > 0.0) {
        sigma = PredictRangeSigma(
            reconstructor, r.xyz, r.decoded.modulation, r.decoded.summary.noise_sigma);
      }
      const double rec_ms = MillisecondsSince(t0);
      reconstruct_ms += rec_ms;

      OrganizedMap map;
      map.xyz = r.xyz;
      map.valid = r.valid;
      std::optional<Eigen::Isometry3d> prior;
      // The pose the reconstruction shows: the finest frequency's images fix each point's
      // phase (the coarser ones only pick its fringe order), so it is the probe's pose in the
      // middle of those images, not of the whole patch.
      const Eigen::Isometry3d true_jaw_from_cam =
          job.motion ? ReconstructedPose(capture, job.set.steps).inverse()
                     : capture.middle_cam_from_jaw.inverse();
      if (jaw_from_world && job.tracker_error_deg >= 0.0) {
        prior = jaw_from_world->inverse() * true_jaw_from_cam *
                RandomPoseError(tracker_rng, job.tracker_error_deg, job.tracker_error_mm);
      }
      if (!job.register_patches && jaw_from_world)
        prior = jaw_from_world->inverse() * true_jaw_from_cam;
      PatchStatus status = stitcher.AddPatch(map, sigma, prior);
      if (status.accepted && !jaw_from_world) jaw_from_world = true_jaw_from_cam;
      register_ms += status.register_ms;
      fuse_ms += status.fuse_ms;
      per_patch_ms.push_back(rec_ms + status.register_ms + status.fuse_ms);
      char name[32];
      std::snprintf(name, sizeof(name), "patch_%04d", capture.index);
      if (status.accepted) WriteDepth(r.xyz, jaw_dir / "patches" / (std::string(name) + ".png"));
      nlohmann::json p = {
          {"patch", name},
          {"pass", ScanPassName(capture.pass)},
          {"time_s", capture.time_s},
          {"accepted", status.accepted},
          {"reason", status.reason},
          {"relocalized", status.relocalized},
          {"keyframe", status.keyframe},
          {"points", status.points},
          {"overlap", status.overlap},
          {"rms_um", 1000.0 * status.rms_mm},
          {"residual_sigma_um", 1000.0 * status.residual_sigma_mm},
          {"iterations", status.iterations},
          {"reconstruct_ms", rec_ms},
          {"register_ms", status.register_ms},
          {"fuse_ms", status.fuse_ms},
          {"true_world_from_patch",
           jobs_internal::MatrixJson((jaw_from_world ? jaw_from_world->inverse() * true_jaw_from_cam
                                                     : Eigen::Isometry3d::Identity())
                                         .matrix())}};
      patches.push_back(p);
      true_world_from_patch.push_back(jaw_from_world ? jaw_from_world->inverse() * true_jaw_from_cam
                                                     : Eigen::Isometry3d::Identity());
      scanning.Advance();
    }
  }
  const int accepted = stitcher.AcceptedCount();
  if (accepted < kMinPatches) {
    // What became of each patch is kept for the user; the message names the commonest reason.
    jobs_internal::WriteReport({{"format", "fringe-ios-patches/1"}, {"patches", patches}},
                               jaw_dir / "patches.json");
    std::map<std::string, int> reasons;
    for (const PatchStatus& s : stitcher.History()) {
      if (!s.accepted) reasons[s.reason.substr(0, s.reason.find(':'))] += 1;
    }
    std::string commonest;
    int most = 0;
    for (const auto& [reason, count] : reasons) {
      if (count > most) most = count, commonest = reason;
    }
    FRINGE_THROW(InvalidArgumentError)
        << "ios: the " << jaw_name << " jaw has only " << accepted << " accepted patches (needs "
        << kMinPatches << ")"
        << (most > 0 ? "; " + std::to_string(most) + " rejected: " + commonest : "") << " (see "
        << (jaw_dir / "patches.json").string() << ")";
  }
  nlohmann::json loops;
  if (job.register_patches && job.close_loops) {
    const LoopClosureReport l = stitcher.CloseLoops(progress);
    loops = {{"keyframes", l.keyframes},
             {"odometry_edges", l.odometry_edges},
             {"loop_edges", l.loop_edges},
             {"pruned_edges", l.pruned_edges},
             {"max_correction_mm", l.max_correction_mm},
             {"register_ms", l.register_ms},
             {"optimize_ms", l.optimize_ms},
             {"refuse_ms", l.refuse_ms}};
  }
  std::vector<int> indices;
  std::vector<Eigen::Isometry3d> poses = stitcher.AcceptedPoses(&indices);
  TsdfReport tsdf_report;
  SurfaceMesh model;
  if (!job.register_patches) {
    // Every patch at its true pose (no drift): fused again from the stored maps.
    TsdfVolume volume(job.stitch.tsdf);
    for (size_t i = 0; i < indices.size(); ++i) {
      char name[32];
      std::snprintf(name, sizeof(name), "patch_%04d", captures[indices[i]].index);
      MergeView view;
      view.map.xyz = ReadDepth(jaw_dir / "patches" / (std::string(name) + ".png"), camera);
      view.world_from_view = true_world_from_patch[indices[i]];
      view.camera = camera;
      volume.Integrate(view);
      poses[i] = view.world_from_view;
    }
    model = volume.ExtractMesh(&tsdf_report);
  } else {
    model = stitcher.ExtractModel(&tsdf_report);
  }
  WriteSurfaceMesh(model, jaw_dir / "model.ply");
  WriteSurfaceMesh(model, jaw_dir / "model.stl");
  nlohmann::json pose_list = nlohmann::json::array();
  for (size_t i = 0; i < indices.size(); ++i) {
    pose_list.push_back({{"patch", patches[indices[i]]["patch"]},
                         {"world_from_patch", jobs_internal::MatrixJson(poses[i].matrix())}});
  }
  jobs_internal::WriteReport({{"format", "fringe-ios-patches/1"},
                              {"camera", jobs_internal::MatrixJson(camera.K)},
                              {"calibration", "calibration.json"},
                              {"patches", patches},
                              {"accepted", pose_list}},
                             jaw_dir / "patches.json");
  WriteCalibration(scene.calibration, jaw_dir / "calibration.json");

  // Evaluation against the truth (a simulated session keeps it in truth/).
  nlohmann::json evaluation;
  if (jaw_from_world) {
    Progress evaluating(progress, "ios: evaluate", 1);
    const fs::path truth_file = job.session / "truth" / (jaw_name + "_truth.stl");
    WriteSurfaceMesh(reference.mesh, truth_file);
    nlohmann::json labels = {{"format", "fringe-ios-truth/1"},
                             {"mesh", truth_file.filename().string()},
                             {"frame", "jaw"},
                             {"triangle_labels", reference.triangle_labels}};
    nlohmann::json landmarks = nlohmann::json::object();
    for (const auto& [fdi, p] : reference.landmarks)
      landmarks[std::to_string(fdi)] = {p.x(), p.y(), p.z()};
    labels["landmarks"] = landmarks;
    labels["jaw_from_model"] = jobs_internal::MatrixJson(jaw_from_world->matrix());
    jobs_internal::WriteReport(labels, job.session / "truth" / (jaw_name + "_truth.json"));
    const DentalEvaluation e = EvaluateTrueness(model, reference, *jaw_from_world);
    evaluation = EvaluationJson(e);
    // The deviation map, the model in the reference frame.
    SurfaceMesh aligned = model;
    for (Eigen::Vector3f& v : aligned.vertices)
      v = (e.reference_from_scan * v.cast<double>()).cast<float>();
    for (Eigen::Vector3f& n : aligned.normals)
      n = (e.reference_from_scan.linear() * n.cast<double>()).cast<float>();
    ArchDeviationPicture picture;
    picture.upper_jaw = jaw == Jaw::kUpper;
    picture.title = jaw_name + " jaw, arch seed " + std::to_string(job.seed) + ", " +
                    std::to_string(accepted) + " patches: " + e.BriefReport();
    const cv::Mat image = RenderArchDeviation(aligned, e.distances_mm, picture);
    FRINGE_CHECK_AS(IoError, cv::imwrite((jaw_dir / "deviation.png").string(), image))
        << (jaw_dir / "deviation.png").string() << ": cannot write PNG";
    evaluating.Advance();
  }

  std::vector<double> sorted = per_patch_ms;
  std::sort(sorted.begin(), sorted.end());
  const double median_ms = sorted.empty() ? 0.0 : sorted[sorted.size() / 2];
  const int n = static_cast<int>(captures.size());
  nlohmann::json rejected = nlohmann::json::array();
  for (const PatchStatus& s : stitcher.History()) {
    if (!s.accepted)
      rejected.push_back({{"patch", patches[s.index]["patch"]}, {"reason", s.reason}});
  }
  nlohmann::json report = {{"format", "fringe-ios-scan/1"},
                           {"jaw", jaw_name},
                           {"seed", job.seed},
                           {"hand_seed", hand_seed},
                           {"probe", job.probe},
                           {"camera", {{"width", camera.width}, {"height", camera.height}}},
                           {"images_per_patch", patterns.size()},
                           {"patches", n},
                           {"accepted", accepted},
                           {"rejected", rejected},
                           {"scan_duration_s", ScanDurationS(captures, probe)},
                           {"error_sources",
                            {{"motion", job.motion},
                             {"noise", job.noise},
                             {"registration", job.register_patches},
                             {"loop_closure", job.close_loops}}},
                           {"loop_closure", loops},
                           {"model",
                            {{"file", (jaw_dir / "model.stl").string()},
                             {"vertices", model.vertices.size()},
                             {"triangles", model.triangles.size()},
                             {"voxel_mm", tsdf_report.voxel_mm}}},
                           {"trueness", evaluation},
                           {"times",
                            {{"simulate_ms", simulate_ms},
                             {"reconstruct_ms_per_patch", reconstruct_ms / n},
                             {"register_ms_per_patch", register_ms / n},
                             {"fuse_ms_per_patch", fuse_ms / n},
                             {"median_patch_ms", median_ms},
                             {"total_ms", MillisecondsSince(start)}}}};
  jobs_internal::WriteReport(report, jaw_dir / "report.json");
  session["jaws"][jaw_name] = {{"seed", job.seed},
                               {"model", jaw_name + "/model.stl"},
                               {"report", jaw_name + "/report.json"},
                               {"patches", jaw_name + "/patches.json"},
                               {"accepted", accepted},
                               {"simulated", true},
                               {"missing", job.missing},
                               {"preparations", job.preparations},
                               {"truth", "truth/" + jaw_name + "_truth.stl"}};
  jobs_internal::WriteReport(session, session_file);
  return report;
}

nlohmann::json RunIosPrecisionJob(const std::vector<fs::path>& sessions,
                                  const std::string& jaw,
                                  const ProgressCallback& progress) {
  ParseJaw(jaw);
  if (sessions.size() < 2) {
    FRINGE_THROW(InvalidArgumentError)
        << "ios: precision needs at least 2 sessions (got " << sessions.size() << ")";
  }
  std::vector<SurfaceMesh> models;
  std::vector<Eigen::Isometry3d> initial;
  Progress reading(
      progress, "ios: read the " + jaw + " models", static_cast<long>(sessions.size()));
  for (const fs::path& folder : sessions) {
    const nlohmann::json session = ReadIosSession(folder);
    if (!session["jaws"].contains(jaw)) {
      FRINGE_THROW(InvalidArgumentError)
          << "ios: " << folder.string() << " has no " << jaw << " jaw scan";
    }
    models.push_back(ReadSurfaceMesh(folder / session["jaws"][jaw]["model"].get<std::string>()));
    const fs::path truth = folder / "truth" / (jaw + "_truth.json");
    if (fs::exists(truth)) {
      initial.push_back(jobs_internal::RigidPoseFromJson(ReadJsonFile(truth).at("jaw_from_model"),
                                                         truth.string()));
    } else if (models.size() == 1) {
      initial.push_back(Eigen::Isometry3d::Identity());
    } else {
      GlobalRegistrationOptions global;
      global.voxel_mm = 0.5;
      initial.push_back(initial[0] *
                        RegisterGlobal(models.back(), models[0], global).target_from_source);
    }
    reading.Advance();
  }
  const DentalPrecision p = EvaluatePrecision(models, initial);
  nlohmann::json pairs = nlohmann::json::array();
  for (const auto& [i, j, rms] : p.pairs) {
    pairs.push_back(
        {{"a", sessions[i].string()}, {"b", sessions[j].string()}, {"rms_um", 1000.0 * rms}});
  }
  return {{"format", "fringe-ios-precision/1"},
          {"jaw", jaw},
          {"scans", sessions.size()},
          {"pairs", pairs},
          {"mean_rms_um", 1000.0 * p.mean_rms_mm},
          {"max_rms_um", 1000.0 * p.max_rms_mm},
          {"mean_range_um", 1000.0 * p.mean_range_mm}};
}

nlohmann::json ReadIosSession(const fs::path& folder) {
  const fs::path file = folder / "session.json";
  if (!fs::exists(file)) {
    FRINGE_THROW(IoError) << folder.string() << ": not an ios session (no session.json)";
  }
  nlohmann::json session = ReadJsonFile(file);
  if (session.value("format", "") != "fringe-ios-session/1") {
    FRINGE_THROW(FormatError) << file.string() << ": format: expected \"fringe-ios-session/1\"";
  }
  if (!session.contains("jaws") || !session["jaws"].is_object()) {
    FRINGE_THROW(FormatError) << file.string() << ": jaws: missing";
  }
  for (auto& [name, jaw] : session["jaws"].items()) {
    for (const char* key : {"model", "patches", "report"}) {
      if (!jaw.contains(key) || !fs::exists(folder / jaw[key].get<std::string>())) {
        FRINGE_THROW(FormatError) << file.string() << ": jaws." << name << "." << key << ": "
                                  << (jaw.contains(key)
                                          ? (folder / jaw[key].get<std::string>()).string() +
                                                " is missing"
                                          : std::string("missing"));
      }
    }
  }
  return session;
}

nlohmann::json RunIosRemoveLastJob(const fs::path& folder,
                                   const std::string& jaw_name,
                                   int count,
                                   const ProgressCallback& progress) {
  nlohmann::json session = ReadIosSession(folder);
  ParseJaw(jaw_name);
  if (!session["jaws"].contains(jaw_name)) {
    FRINGE_THROW(InvalidArgumentError) << "ios: the session has no " << jaw_name << " jaw scan";
  }
  const fs::path jaw_dir = folder / jaw_name;
  nlohmann::json patches = ReadJsonFile(jaw_dir / "patches.json");
  const Calibration calibration = ReadCalibration(jaw_dir / "calibration.json");
  nlohmann::json& accepted = patches["accepted"];
  const int n = static_cast<int>(accepted.size());
  if (count < 1 || count > n - kMinPatches) {
    FRINGE_THROW(InvalidArgumentError)
        << "ios: cannot remove " << count << " of the " << n << " accepted patches of the "
        << jaw_name << " jaw (at least " << kMinPatches << " must remain)";
  }
  nlohmann::json removed = nlohmann::json::array();
  for (int i = 0; i < count; ++i) {
    const std::string name = accepted.back()["patch"];
    removed.push_back(name);
    for (auto& p : patches["patches"]) {
      if (p["patch"] == name) {
        p["accepted"] = false;
        p["reason"] = "removed";
      }
    }
    fs::remove(jaw_dir / "patches" / (name + ".png"));
    accepted.erase(accepted.size() - 1);
  }
  StitchOptions stitch;
  TsdfVolume volume(stitch.tsdf);
  {
    Progress fusing(
        progress, "ios: fuse the " + jaw_name + " jaw again", static_cast<long>(accepted.size()));
    for (const auto& a : accepted) {
      MergeView view;
      view.map.xyz = ReadDepth(jaw_dir / "patches" / (a["patch"].get<std::string>() + ".png"),
                               calibration.camera);
      view.world_from_view =
          jobs_internal::RigidPoseFromJson(a["world_from_patch"], "patches.json");
      view.camera = calibration.camera;
      volume.Integrate(view);
      fusing.Advance();
    }
  }
  const SurfaceMesh model = volume.ExtractMesh();
  WriteSurfaceMesh(model, jaw_dir / "model.ply");
  WriteSurfaceMesh(model, jaw_dir / "model.stl");
  jobs_internal::WriteReport(patches, jaw_dir / "patches.json");
  session["jaws"][jaw_name]["accepted"] = accepted.size();
  jobs_internal::WriteReport(session, folder / "session.json");
  return {{"jaw", jaw_name},
          {"removed", removed},
          {"accepted", accepted.size()},
          {"model", {{"vertices", model.vertices.size()}, {"triangles", model.triangles.size()}}}};
}

}  // namespace fringe
