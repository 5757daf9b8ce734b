#include "fringe/jobs/multiview_job.h"

#include "fringe/core/error.h"
#include "fringe/core/names.h"
#include "fringe/core/timing.h"
#include "fringe/io/calibration_io.h"
#include "fringe/io/json_util.h"
#include "fringe/io/ply.h"
#include "fringe/io/scan.h"
#include "fringe/jobs/jobs_internal.h"
#include "fringe/mesh/distance.h"
#include "fringe/mesh/mesh_io.h"
#include "fringe/mesh/organized.h"
#include "fringe/mesh/render.h"
#include "fringe/sim/mesh.h"
#include "fringe/sim/multiview.h"
#include "fringe/sim/simulator.h"

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <optional>
#include <sstream>

namespace fringe {
namespace fs = std::filesystem;
namespace {

constexpr NamedValue<MergeMethod> kMergeMethodNames[] = {
    {MergeMethod::kTsdf, "tsdf"},
    {MergeMethod::kPoisson, "poisson"},
};

double Median(std::vector<double> values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  auto middle = values.begin() + values.size() / 2;
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

// One view ready for registration and merging.
struct PreparedView {
  std::string name;
  MergeView merge;      // camera frame map, σ, camera
  SurfaceMesh cloud;    // the map's points with normals (camera frame), for registration
  double footprint_mm;  // median pixel footprint Z / f on the surface
  double median_sigma_mm = std::numeric_limits<double>::quiet_NaN();
};

double MedianFootprint(const cv::Mat& xyz, const PinholeModel& camera) {
  std::vector<double> z;
  for (int y = 0; y < xyz.rows; y += 4) {
    for (int x = 0; x < xyz.cols; x += 4) {
      const cv::Vec3f p = xyz.at<cv::Vec3f>(y, x);
      if (std::isfinite(p[2])) z.push_back(std::sqrt(p.dot(p)));
    }
  }
  return Median(z) / camera.K(0, 0);
}

PreparedView PrepareMap(std::string name,
                        OrganizedMap map,
                        cv::Mat sigma,
                        const PinholeModel& camera) {
  PreparedView view;
  view.name = std::move(name);
  view.merge.map = std::move(map);
  view.merge.sigma = std::move(sigma);
  view.merge.camera = camera;
  view.footprint_mm = MedianFootprint(view.merge.map.xyz, camera);
  SurfaceMesh mesh = TriangulateOrganizedMap(view.merge.map);
  view.cloud.vertices = std::move(mesh.vertices);
  view.cloud.normals = std::move(mesh.normals);
  view.cloud.colors = std::move(mesh.colors);
  if (!view.merge.sigma.empty()) {
    std::vector<double> s;
    for (int y = 0; y < view.merge.sigma.rows; y += 4) {
      for (int x = 0; x < view.merge.sigma.cols; x += 4) {
        const float v = view.merge.sigma.at<float>(y, x);
        if (std::isfinite(v) && v > 0.0f) s.push_back(v);
      }
    }
    view.median_sigma_mm = Median(s);
  }
  return view;
}

// A reconstruction as a view: texture scaled to 8 bits, σ_r predicted (pinhole projectors).
PreparedView PrepareReconstruction(std::string name,
                                   const Reconstructor& reconstructor,
                                   const Reconstruction& r,
                                   int significant_bits) {
  cv::Mat texture8;
  r.decoded.texture.convertTo(texture8, CV_8U, 255.0 / (std::ldexp(1.0, significant_bits) - 1.0));
  OrganizedMap map{r.xyz.clone(), r.valid.clone(), texture8, {}, r.decoded.modulation.clone()};
  cv::Mat sigma;
  if (reconstructor.calibration().projector_lens == ProjectorLens::kPinhole &&
      r.decoded.summary.noise_sigma > 0.0) {
    sigma = PredictRangeSigma(
        reconstructor, r.xyz, r.decoded.modulation, r.decoded.summary.noise_sigma);
  }
  return PrepareMap(
      std::move(name), std::move(map), std::move(sigma), reconstructor.calibration().camera);
}

bool IsXyzMap(const fs::path& path) {
  std::string extension = path.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(), [](unsigned char c) {
    return static_cast<char>(std::tolower(c));
  });
  return extension == ".tif" || extension == ".tiff";
}

// The registration's automatic voxel and gate from the views' pixel footprint.
MultiviewOptions ResolveRegistration(const MultiviewOptions& given,
                                     const std::vector<PreparedView>& views) {
  MultiviewOptions options = given;
  std::vector<double> footprints;
  for (const PreparedView& v : views) {
    if (std::isfinite(v.footprint_mm)) footprints.push_back(v.footprint_mm);
  }
  const double footprint = Median(footprints);
  if (options.voxel_mm == 0.0 && std::isfinite(footprint)) options.voxel_mm = 2.0 * footprint;
  if (options.icp.max_correspondence_mm == 0.0) {
    options.icp.max_correspondence_mm = 8.0 * std::max(options.voxel_mm, 1e-3);
  }
  return options;
}

struct MergeOutcome {
  MultiviewRegistration registration;
  SurfaceMesh model;
  nlohmann::json report;
};

MergeOutcome RegisterAndMerge(std::vector<PreparedView>& views,
                              const std::vector<Eigen::Isometry3d>& initial,
                              const MultiviewMergeOptions& options,
                              const ProgressCallback& progress) {
  MergeOutcome out;
  std::vector<Eigen::Isometry3d> poses = initial;
  if (options.register_views) {
    const MultiviewOptions registration = ResolveRegistration(options.registration, views);
    std::vector<SurfaceMesh> clouds;
    clouds.reserve(views.size());
    for (const PreparedView& v : views) clouds.push_back(v.cloud);
    out.registration = RegisterMultiview(clouds, initial, registration, progress);
    poses = out.registration.world_from_view;
    nlohmann::json edges = nlohmann::json::array();
    for (const ViewEdge& e : out.registration.edges) {
      edges.push_back({{"source", e.source},
                       {"target", e.target},
                       {"loop_closure", e.loop_closure},
                       {"fitness", e.registration.fitness},
                       {"inlier_rmse_mm", e.registration.inlier_rmse_mm},
                       {"correspondences", e.registration.correspondences},
                       {"iterations", e.registration.iterations},
                       {"covariance", jobs_internal::MatrixJson(e.registration.covariance)},
                       {"confidence", e.confidence},
                       {"pruned", e.pruned},
                       {"residual_deg", e.residual_deg},
                       {"residual_mm", e.residual_mm}});
    }
    out.report["registration"] = {{"method", IcpMethodName(registration.icp.method)},
                                  {"voxel_mm", registration.voxel_mm},
                                  {"max_correspondence_mm", registration.icp.max_correspondence_mm},
                                  {"candidate_pairs", out.registration.candidate_pairs},
                                  {"edges", edges},
                                  {"ring_closure_before_deg", out.registration.ring_closure_deg},
                                  {"ring_closure_before_mm", out.registration.ring_closure_mm},
                                  {"pairwise_ms", out.registration.pairwise_ms},
                                  {"optimization_ms", out.registration.optimization_ms}};
  }
  std::vector<MergeView> merge(views.size());
  for (size_t k = 0; k < views.size(); ++k) {
    merge[k] = views[k].merge;  // shallow: the cv::Mat headers share the maps
    merge[k].world_from_view = poses[k];
  }
  if (options.method == MergeMethod::kTsdf) {
    TsdfReport report;
    out.model = MergeTsdf(merge, options.tsdf, &report, progress);
    double integrate = 0.0;
    for (double ms : report.integrate_ms) integrate += ms;
    out.report["merge"] = {{"method", "tsdf"},
                           {"voxel_mm", report.voxel_mm},
                           {"truncation_mm", report.truncation_mm},
                           {"reference_sigma_mm", report.reference_sigma_mm},
                           {"blocks", report.blocks},
                           {"voxels", report.voxels},
                           {"integrate_ms_per_view", integrate / std::max(1, report.views)},
                           {"extract_ms", report.extract_ms},
                           {"summary", report.BriefReport()}};
  } else {
    PoissonMergeReport report;
    out.model = MergePoisson(merge, options.poisson, &report, progress);
    out.report["merge"] = {{"method", "poisson"},
                           {"points", report.points},
                           {"points_ms", report.points_ms},
                           {"poisson_ms", report.poisson_ms},
                           {"summary", report.BriefReport()}};
  }
  out.report["model"] = {{"vertices", out.model.vertices.size()},
                         {"triangles", out.model.triangles.size()}};
  return out;
}

ViewPoses PosesOf(const std::vector<PreparedView>& views,
                  const std::vector<Eigen::Isometry3d>& poses) {
  ViewPoses out;
  for (size_t k = 0; k < views.size(); ++k) out.names.push_back(views[k].name);
  out.world_from_view = poses;
  return out;
}

// The ground-truth surface of a scene in its world frame: its meshes and spheres (planes and
// boxes have no closed surface of their own here and are left out).
SurfaceMesh TruthSurface(const Scene& scene) {
  SurfaceMesh truth;
  for (const Primitive& p : scene.objects) {
    TriangleMesh sphere;
    const TriangleMesh* mesh = nullptr;
    Eigen::Matrix3d linear = p.rotation;
    if (p.kind == PrimitiveKind::kMesh) {
      mesh = p.mesh.get();
      linear *= p.scale;
    } else if (p.kind == PrimitiveKind::kSphere) {
      sphere = MakeSphereMesh(p.radius, 200000);
      mesh = &sphere;
      linear = Eigen::Matrix3d::Identity();
    } else {
      continue;
    }
    const int base = static_cast<int>(truth.vertices.size());
    const Eigen::Matrix3d normal_map = p.rotation;
    for (size_t i = 0; i < mesh->vertices.size(); ++i) {
      truth.vertices.push_back(
          (p.center + linear * mesh->vertices[i].cast<double>()).cast<float>());
      if (mesh->normals.size() == mesh->vertices.size()) {
        truth.normals.push_back(
            (normal_map * mesh->normals[i].cast<double>()).normalized().cast<float>());
      }
    }
    for (const Eigen::Vector3i& t : mesh->triangles) truth.triangles.push_back(t.array() + base);
  }
  if (truth.normals.size() != truth.vertices.size()) ComputeVertexNormals(&truth);
  return truth;
}

// RMS displacement of a view's points between two poses, over every 16th point.
double PoseErrorMm(const SurfaceMesh& cloud,
                   const Eigen::Isometry3d& a,
                   const Eigen::Isometry3d& b) {
  double sum2 = 0.0;
  long n = 0;
  for (size_t i = 0; i < cloud.vertices.size(); i += 16) {
    const Eigen::Vector3d x = cloud.vertices[i].cast<double>();
    sum2 += (a * x - b * x).squaredNorm();
    ++n;
  }
  return n > 0 ? std::sqrt(sum2 / n) : 0.0;
}

nlohmann::json DistanceJson(const DistanceSummary& s) {
  return {{"points", s.count},
          {"mean_mm", s.mean_mm},
          {"rms_mm", s.rms_mm},
          {"std_mm", s.std_mm},
          {"p95_abs_mm", s.p95_abs_mm},
          {"max_abs_mm", s.max_abs_mm}};
}

}  // namespace

std::string_view MergeMethodName(MergeMethod method) { return NameOf(kMergeMethodNames, method); }
MergeMethod ParseMergeMethod(std::string_view name) {
  return ParseName(kMergeMethodNames, name, "merge method");
}

MultiviewMergeOptions::MultiviewMergeOptions() {
  registration.icp.method = IcpMethod::kFiltered;
  registration.icp.refinement_stages = 4;
  registration.icp.max_correspondence_mm = 0.0;  // automatic (see the header)
}

ViewPoses ReadPosesJson(const fs::path& path) {
  const nlohmann::json root = io_internal::ReadJsonFile(path);
  const std::string file = path.string();
  const auto* views = root.is_object() && root.contains("views") ? &root["views"] : nullptr;
  if (views == nullptr || !views->is_array()) {
    FRINGE_THROW(FormatError) << file
                              << ": expected {\"format\": \"fringe-poses/1\", \"views\": [...]}";
  }
  ViewPoses poses;
  for (size_t k = 0; k < views->size(); ++k) {
    const nlohmann::json& v = (*views)[k];
    const std::string where = file + ": views[" + std::to_string(k) + "]";
    if (!v.is_object() || !v.contains("world_from_view")) {
      FRINGE_THROW(FormatError) << where << ".world_from_view: expected 4 rows of 4 numbers";
    }
    const Eigen::Isometry3d pose =
        jobs_internal::RigidPoseFromJson(v["world_from_view"], where + ".world_from_view");
    poses.names.push_back(v.contains("name") && v["name"].is_string() ? v["name"].get<std::string>()
                                                                      : "");
    poses.world_from_view.push_back(pose);
  }
  return poses;
}

void WritePosesJson(const ViewPoses& poses, const fs::path& path, const nlohmann::json& extra) {
  nlohmann::json views = nlohmann::json::array();
  for (size_t k = 0; k < poses.world_from_view.size(); ++k) {
    views.push_back(
        {{"name", k < poses.names.size() ? poses.names[k] : ""},
         {"world_from_view", jobs_internal::MatrixJson(poses.world_from_view[k].matrix())}});
  }
  nlohmann::json root = {{"format", "fringe-poses/1"}, {"views", views}};
  for (auto it = extra.begin(); it != extra.end(); ++it) root[it.key()] = it.value();
  jobs_internal::WriteReport(root, path);
}

nlohmann::json RunMergeJob(const MergeJob& job, const ProgressCallback& progress) {
  const auto start = std::chrono::steady_clock::now();
  if (job.views.empty()) FRINGE_THROW(InvalidArgumentError) << "merge: no views given";
  if (job.output.empty()) FRINGE_THROW(InvalidArgumentError) << "merge: an output model is needed";
  std::vector<PreparedView> views;
  std::vector<Calibration> calibrations;
  std::optional<Calibration> given;
  if (!job.calibration.empty()) given = ReadCalibration(job.calibration);
  {
    Progress reading(progress, "merge: read views", static_cast<long>(job.views.size()));
    for (const fs::path& path : job.views) {
      const std::string name = path.string();
      if (IsXyzMap(path)) {
        if (!given) {
          FRINGE_THROW(InvalidArgumentError)
              << "merge: " << name << " is an XYZ map: give --calibration for its camera";
        }
        OrganizedMap map;
        map.xyz = ReadXyzMap(path);
        const PinholeModel& camera = given->camera;
        if (map.xyz.cols != camera.width || map.xyz.rows != camera.height) {
          FRINGE_THROW(InvalidArgumentError)
              << "merge: " << name << " is " << map.xyz.cols << "×" << map.xyz.rows
              << " but the calibration's camera is " << camera.width << "×" << camera.height;
        }
        calibrations.push_back(*given);
        views.push_back(PrepareMap(name, std::move(map), {}, camera));
      } else {
        const fs::path manifest = fs::is_directory(path) ? path / "scan.json" : path;
        const Scan scan = LoadScan(manifest, job.calibration);
        std::vector<PatternSpec> patterns;
        for (const ScanImage& image : scan.manifest.images) patterns.push_back(image.pattern);
        ReconstructOptions options = job.reconstruct;
        if (options.decode.significant_bits == 0)
          options.decode.significant_bits = scan.significant_bits;
        const Reconstructor reconstructor(scan.calibration, patterns, options);
        Reconstruction r;
        reconstructor.Reconstruct(scan.images, &r);
        calibrations.push_back(scan.calibration);
        views.push_back(PrepareReconstruction(name, reconstructor, r, scan.significant_bits));
      }
      if (views.back().cloud.vertices.empty()) {
        FRINGE_THROW(InvalidArgumentError)
            << "merge: view " << views.size() - 1 << " (" << name << ") has no valid points";
      }
      reading.Advance();
    }
  }
  std::vector<Eigen::Isometry3d> initial(views.size(), Eigen::Isometry3d::Identity());
  if (!job.poses.empty()) {
    const ViewPoses poses = ReadPosesJson(job.poses);
    if (poses.world_from_view.size() != views.size()) {
      FRINGE_THROW(InvalidArgumentError)
          << "merge: " << job.poses.string() << " has " << poses.world_from_view.size()
          << " poses for " << views.size() << " views";
    }
    initial = poses.world_from_view;
  } else {
    // Without poses all views start together: that only works for one scanner moved a little.
    for (size_t k = 1; k < views.size(); ++k) {
      const PinholeModel& a = calibrations[0].camera;
      const PinholeModel& b = calibrations[k].camera;
      if (a.width != b.width || a.height != b.height || !a.K.isApprox(b.K, 1e-9)) {
        FRINGE_THROW(InvalidArgumentError)
            << "merge: views 0 and " << k << " come from different scanners (camera " << a.width
            << "×" << a.height << ", fx " << a.K(0, 0) << " vs " << b.width << "×" << b.height
            << ", fx " << b.K(0, 0) << "); give their poses with --poses";
      }
    }
    if (!job.merge.register_views) {
      FRINGE_THROW(InvalidArgumentError)
          << "merge: --no-register needs --poses (without poses the views must be registered)";
    }
  }
  MergeOutcome outcome = RegisterAndMerge(views, initial, job.merge, progress);
  WriteSurfaceMesh(outcome.model, job.output);
  const std::vector<Eigen::Isometry3d> final_poses =
      job.merge.register_views ? outcome.registration.world_from_view : initial;
  if (!job.poses_out.empty()) WritePosesJson(PosesOf(views, final_poses), job.poses_out);
  nlohmann::json report = outcome.report;
  report["format"] = "fringe-merge/1";
  report["views"] = views.size();
  report["model"]["file"] = job.output.string();
  report["total_ms"] = MillisecondsSince(start);
  jobs_internal::WriteReport(report, job.report);
  return report;
}

nlohmann::json RunScan360Job(const Scan360Job& job, const ProgressCallback& progress) {
  const auto start = std::chrono::steady_clock::now();
  if (job.output.empty())
    FRINGE_THROW(InvalidArgumentError) << "scan-360: an output folder is needed";
  Scene scene = jobs_internal::LoadScene(job.scene);
  if (job.camera_width > 0) scene = WithCameraWidth(scene, job.camera_width);
  std::string why;
  FRINGE_CHECK(scene.IsValid(&why)) << "scene \"" << job.scene << "\": " << why;

  // The true and reported poses; view 0 fixes the world frame (turntable angles are relative).
  MultiviewPoses poses;
  std::string rig;
  if (!job.scanner_poses.empty()) {
    poses = ScannerPoses(ReadPosesJson(job.scanner_poses).world_from_view,
                         job.pose_error_deg,
                         job.pose_error_mm,
                         job.seed);
    rig = "scanner poses " + job.scanner_poses.string();
  } else {
    TurntableOptions turntable;
    turntable.views = job.views;
    turntable.step_deg = job.step_deg;
    turntable.angle_error_deg = job.angle_error_deg;
    turntable.seed = job.seed;
    poses = TurntablePoses(scene, turntable);
    rig = "turntable";
  }
  const int n = static_cast<int>(poses.world_from_view.size());
  const Eigen::Isometry3d gauge =
      poses.world_from_view[0] * poses.nominal_world_from_view[0].inverse();
  for (Eigen::Isometry3d& p : poses.nominal_world_from_view) p = gauge * p;

  fs::create_directories(job.output);
  const std::vector<PatternSpec> patterns = MakePatternSet(job.set);
  ReconstructOptions options = job.reconstruct;
  if (options.decode.significant_bits == 0)
    options.decode.significant_bits = scene.sensor.bit_depth;
  const Reconstructor reconstructor(scene.calibration, patterns, options);

  std::vector<PreparedView> views;
  views.reserve(n);
  double simulate_ms = 0.0, reconstruct_ms = 0.0;
  {
    Progress scanning(progress, "scan-360: simulate and reconstruct views", n);
    Reconstruction r;
    ReconstructionWorkspace workspace;
    for (int k = 0; k < n; ++k) {
      char name[32];
      std::snprintf(name, sizeof(name), "view_%03d", k);
      const fs::path folder = job.output / name;
      auto t0 = std::chrono::steady_clock::now();
      Scene posed = PosedScene(scene, poses.world_from_view[k].inverse());
      posed.sensor.seed = scene.sensor.seed + job.seed * 1000 + static_cast<uint64_t>(k);
      const Simulation simulation = Simulate(posed, patterns);
      WriteSimulation(posed, patterns, simulation, folder);
      simulate_ms += MillisecondsSince(t0);
      nlohmann::json pose = {
          {"format", "fringe-view-pose/1"},
          {"world_from_view", jobs_internal::MatrixJson(poses.world_from_view[k].matrix())},
          {"nominal_world_from_view",
           jobs_internal::MatrixJson(poses.nominal_world_from_view[k].matrix())}};
      if (!poses.angles_deg.empty()) {
        pose["angle_deg"] = poses.angles_deg[k];
        pose["nominal_angle_deg"] = poses.nominal_angles_deg[k];
      }
      jobs_internal::WriteReport(pose, folder / "pose.json");
      t0 = std::chrono::steady_clock::now();
      reconstructor.Reconstruct(simulation.images, &workspace, &r);
      reconstruct_ms += MillisecondsSince(t0);
      WriteXyzMap(r.xyz, folder / "xyz.tiff");
      views.push_back(PrepareReconstruction(name, reconstructor, r, scene.sensor.bit_depth));
      if (views.back().cloud.vertices.empty()) {
        FRINGE_THROW(InvalidArgumentError)
            << "scan-360: view " << k << " sees nothing of the scene";
      }
      scanning.Advance();
    }
  }

  MergeOutcome outcome =
      RegisterAndMerge(views, poses.nominal_world_from_view, job.merge, progress);
  const std::vector<Eigen::Isometry3d>& estimated = job.merge.register_views
                                                        ? outcome.registration.world_from_view
                                                        : poses.nominal_world_from_view;
  WriteSurfaceMesh(outcome.model, job.output / "model.ply");
  WritePosesJson(PosesOf(views, estimated), job.output / "poses.json");
  WritePosesJson(PosesOf(views, poses.world_from_view), job.output / "truth_poses.json");

  // Evaluation against the truth.
  Progress evaluating(progress, "scan-360: evaluate", 3);
  const SurfaceMesh truth = TruthSurface(scene);
  nlohmann::json report = outcome.report;
  report["format"] = "fringe-scan-360/1";
  report["scene"] = job.scene;
  report["rig"] = rig;
  report["views"] = n;
  report["camera"] = {{"width", scene.calibration.camera.width},
                      {"height", scene.calibration.camera.height}};
  nlohmann::json per_view = nlohmann::json::array();
  double worst_before = 0.0, worst_after = 0.0;
  for (int k = 0; k < n; ++k) {
    const double before_mm =
        PoseErrorMm(views[k].cloud, poses.nominal_world_from_view[k], poses.world_from_view[k]);
    const double after_mm = PoseErrorMm(views[k].cloud, estimated[k], poses.world_from_view[k]);
    worst_before = std::max(worst_before, before_mm);
    worst_after = std::max(worst_after, after_mm);
    per_view.push_back(
        {{"view", views[k].name},
         {"points", views[k].cloud.vertices.size()},
         {"median_sigma_mm", views[k].median_sigma_mm},
         {"nominal_error_deg",
          RotationDifferenceDeg(poses.nominal_world_from_view[k], poses.world_from_view[k])},
         {"nominal_error_mm", before_mm},
         {"error_deg", RotationDifferenceDeg(estimated[k], poses.world_from_view[k])},
         {"error_mm", after_mm}});
  }
  // Closure: the last view relative to the first, estimated against true.
  const Eigen::Isometry3d true_last =
      poses.world_from_view[0].inverse() * poses.world_from_view[n - 1];
  const Eigen::Isometry3d est_last = estimated[0].inverse() * estimated[n - 1];
  report["poses"] = {{"per_view", per_view},
                     {"worst_nominal_error_mm", worst_before},
                     {"worst_error_mm", worst_after},
                     {"closure_after_deg", RotationDifferenceDeg(est_last, true_last)},
                     {"closure_after_mm", PoseErrorMm(views[n - 1].cloud, est_last, true_last)}};
  evaluating.Advance();
  nlohmann::json accuracy;
  if (!truth.triangles.empty()) {
    WriteSurfaceMesh(truth, job.output / "truth.ply");
    const std::vector<float> distances = SignedDistancesToMesh(outcome.model.vertices, truth);
    const DistanceSummary model = SummarizeDistances(distances);
    // Coverage: truth vertices within reach of the model (3 voxels, or 5 single-view σ).
    std::vector<double> sigmas;
    for (const PreparedView& v : views) {
      if (std::isfinite(v.median_sigma_mm)) sigmas.push_back(v.median_sigma_mm);
    }
    const double single_sigma = Median(sigmas);
    const double voxel = outcome.report["merge"].value("voxel_mm", 0.0);
    const double reach =
        std::max(3.0 * voxel, std::isfinite(single_sigma) ? 5.0 * single_sigma : 0.0);
    const std::vector<float> back = SignedDistancesToMesh(truth.vertices, outcome.model);
    long covered = 0;
    for (float d : back) covered += std::abs(d) <= reach ? 1 : 0;
    // One view's own error: view 0's points at their true pose against the truth.
    std::vector<Eigen::Vector3f> view0;
    for (const Eigen::Vector3f& v : views[0].cloud.vertices) {
      view0.push_back((poses.world_from_view[0] * v.cast<double>()).cast<float>());
    }
    const DistanceSummary single = SummarizeDistances(SignedDistancesToMesh(view0, truth));
    accuracy = {{"model_to_truth", DistanceJson(model)},
                {"coverage", static_cast<double>(covered) / std::max<size_t>(back.size(), 1)},
                {"coverage_reach_mm", reach},
                {"single_view_predicted_sigma_mm", single_sigma},
                {"single_view_0_to_truth", DistanceJson(single)},
                {"summary", model.BriefReport()}};
    evaluating.Advance();
    DeviationRenderOptions render;
    const double e = kTurntableElevationDeg * M_PI / 180.0;
    render.up = Eigen::Vector3d(0.0, -std::cos(e), -std::sin(e));
    render.front = -Eigen::Vector3d::UnitZ();
    render.range_mm = std::max(3.0 * model.rms_mm, 1e-3);
    char title[256];
    std::snprintf(title,
                  sizeof(title),
                  "%s, %d views: model - truth, RMS %.1f um (one view: %.1f um, predicted %.1f um)",
                  job.scene.c_str(),
                  n,
                  1000.0 * model.rms_mm,
                  1000.0 * single.rms_mm,
                  1000.0 * single_sigma);
    render.title = title;
    const cv::Mat picture = RenderDeviationViews(outcome.model, distances, render);
    FRINGE_CHECK_AS(IoError, cv::imwrite((job.output / "deviation.png").string(), picture))
        << (job.output / "deviation.png").string() << ": cannot write PNG";
  }
  evaluating.Advance();
  report["accuracy"] = accuracy;
  report["times"] = {{"simulate_ms", simulate_ms},
                     {"reconstruct_ms", reconstruct_ms},
                     {"total_ms", MillisecondsSince(start)}};
  jobs_internal::WriteReport(report, job.output / "report.json");
  return report;
}

}  // namespace fringe
