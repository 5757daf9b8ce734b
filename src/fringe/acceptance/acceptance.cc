#include "fringe/acceptance/acceptance.h"

#include "fringe/core/error.h"
#include "fringe/eval/evaluate.h"
#include "fringe/sim/multiview.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <sstream>

namespace fringe {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

nlohmann::json Number(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}

nlohmann::json Vector(const Eigen::Vector3d& v) {
  return nlohmann::json::array({Number(v.x()), Number(v.y()), Number(v.z())});
}

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// max over the finite values; NaN when `value` is NaN and so far nothing, a NaN figure of a
// position turns the summary's figure NaN (it is not the worst of what was measured).
void TakeMax(double value, double* worst, bool* any_nan) {
  if (!std::isfinite(value)) {
    *any_nan = true;
    return;
  }
  if (std::isnan(*worst) || value > *worst) *worst = value;
}

const char* FigureName(ArtefactKind kind) {
  switch (kind) {
    case ArtefactKind::kSphere:
      return "P_S";
    case ArtefactKind::kBallBar:
      return "SD";
    case ArtefactKind::kPlane:
      return "F";
  }
  return "?";
}

nlohmann::json VerdictJson(const char* figure, const Verdict& v) {
  return {{"figure", figure},
          {"value_mm", Number(v.value)},
          {"mpe_mm", Number(v.limit_mm)},
          {"verdict", v.Text()}};
}

std::string Text(double value_mm) {
  if (!std::isfinite(value_mm)) return "n/a";
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.4f", value_mm);
  return buffer;
}

// The reconstruction options for the rig's images: a 10- or 12-bit sensor writes 16-bit
// images whose full scale is 2^bits - 1 (as a scan manifest's significant_bits tells the CLI).
ReconstructOptions ForSensor(ReconstructOptions options, const SensorOptions& sensor) {
  if (options.decode.significant_bits == 0 && sensor.bit_depth > 8) {
    options.decode.significant_bits = sensor.bit_depth;
  }
  return options;
}

// The rig's optics, sensor and light with the artefact at `position` as its only objects, seen
// from cam_from_world; noise seed `seed`, or no noise with options.noise off.
Scene ArtefactScene(const Scene& rig,
                    const ArtefactPosition& position,
                    const Eigen::Isometry3d& cam_from_world,
                    uint64_t seed,
                    const AcceptanceOptions& options) {
  Scene scene;
  scene.calibration = rig.calibration;
  scene.illumination = rig.illumination;
  scene.sensor = rig.sensor;
  scene.camera = rig.camera;
  scene.projector = rig.projector;
  scene.objects = position.Primitives(options.protocol.albedo);
  scene = PosedScene(scene, cam_from_world);
  scene.sensor.seed = seed;
  if (!options.noise) {
    scene.sensor.noise_model = NoiseModel::kGaussian;
    scene.sensor.noise_sigma_dn = 0.0;
  }
  return scene;
}

}  // namespace

bool AcceptanceOptions::IsValid(std::string* why) const {
  std::string inner;
  if (!volume.IsValid(&inner)) return Fail(why, "volume: " + inner);
  if (!protocol.IsValid(&inner)) return Fail(why, "protocol: " + inner);
  if (!figures.IsValid(&inner)) return Fail(why, "figures: " + inner);
  if (!mpe.IsValid(&inner)) return Fail(why, "mpe: " + inner);
  if (!patterns.IsValid(&inner)) return Fail(why, "patterns: " + inner);
  if (!reconstruction.IsValid(&inner)) return Fail(why, "reconstruction: " + inner);
  if (camera_width != 0 && camera_width < 8) {
    return Fail(why, "camera_width must be 0 or >= 8, got " + std::to_string(camera_width));
  }
  return true;
}

void JudgePositions(const MaximumPermissibleErrors& mpe, AcceptanceResult* result) {
  AcceptanceSummary summary;
  bool nan_size = false, nan_form = false, nan_spacing = false, nan_flatness = false;
  bool nan_truth = false;
  bool has[3] = {false, false, false};
  for (PositionResult& r : result->positions) {
    const ArtefactPosition& p = r.position;
    const double length = p.CharacteristicLengthMm();
    has[static_cast<int>(p.kind)] = true;
    r.form = Verdict{};
    switch (p.kind) {
      case ArtefactKind::kSphere:
        r.main = Judge(r.measured.size_mm, mpe.size, length);
        r.form = Judge(r.measured.form_mm, mpe.form, length);
        TakeMax(std::abs(r.measured.size_mm), &summary.max_abs_size_mm, &nan_size);
        TakeMax(r.measured.form_mm, &summary.max_form_mm, &nan_form);
        TakeMax(std::abs(r.truth.size_mm), &summary.max_abs_truth_size_mm, &nan_truth);
        break;
      case ArtefactKind::kBallBar:
        r.main = Judge(r.measured.spacing_mm, mpe.spacing, length);
        TakeMax(std::abs(r.measured.spacing_mm), &summary.max_abs_spacing_mm, &nan_spacing);
        TakeMax(std::abs(r.truth.spacing_mm), &summary.max_abs_truth_spacing_mm, &nan_truth);
        break;
      case ArtefactKind::kPlane:
        r.main = Judge(r.measured.flatness_mm, mpe.flatness, length);
        TakeMax(r.measured.flatness_mm, &summary.max_flatness_mm, &nan_flatness);
        break;
    }
    r.pass = r.main.pass && r.form.pass;
    summary.failed_positions += !r.pass;
  }
  // A position without a fit makes the worst figure unknown.
  if (nan_size) summary.max_abs_size_mm = kNaN;
  if (nan_form) summary.max_form_mm = kNaN;
  if (nan_spacing) summary.max_abs_spacing_mm = kNaN;
  if (nan_flatness) summary.max_flatness_mm = kNaN;
  summary.any_mpe = (has[0] && (mpe.size.Given() || mpe.form.Given())) ||
                    (has[1] && mpe.spacing.Given()) || (has[2] && mpe.flatness.Given());
  summary.pass = summary.failed_positions == 0;
  result->summary = summary;
  result->mpe = mpe;
}

Scene AcceptanceScene(const Scene& rig,
                      const MeasuringVolume& volume,
                      const ArtefactPosition& position,
                      int position_index,
                      const AcceptanceOptions& options) {
  Scene scene = ArtefactScene(rig,
                              position,
                              Eigen::Isometry3d::Identity(),
                              options.seed + static_cast<uint64_t>(position_index),
                              options);
  // One light level for every position: the falloff's reference at the volume's centre.
  if (scene.illumination.reference_distance_mm == 0.0) {
    scene.illumination.reference_distance_mm =
        (rig.calibration.ProjectorCenterInCamera() - volume.Center()).norm();
  }
  return scene;
}

AcceptanceResult RunAcceptance(const Scene& rig,
                               const AcceptanceOptions& options,
                               const ProgressCallback& progress,
                               const PositionObserver& observer) {
  const auto start = std::chrono::steady_clock::now();
  std::string why;
  if (!options.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "acceptance: " << why;
  if (!rig.calibration.IsValid(&why))
    FRINGE_THROW(InvalidArgumentError) << "acceptance: rig calibration: " << why;
  AcceptanceResult result;
  // The volume and positions in mm from the rig's own calibration: a resampled camera
  // changes the pixels, not where the artefacts stand.
  result.volume = ComputeMeasuringVolume(rig.calibration, options.volume);
  const std::vector<ArtefactPosition> positions = MakeProtocol(result.volume, options.protocol);
  const Scene render_rig =
      options.camera_width > 0 ? WithCameraWidth(rig, options.camera_width) : rig;
  const std::vector<PatternSpec> patterns = MakePatternSet(options.patterns);
  const Reconstructor reconstructor(
      render_rig.calibration, patterns, ForSensor(options.reconstruction, render_rig.sensor));
  ReconstructionWorkspace workspace;
  Reconstruction reconstruction;
  Progress bar(progress, "acceptance", static_cast<long>(positions.size()));

  for (size_t i = 0; i < positions.size(); ++i) {
    const auto position_start = std::chrono::steady_clock::now();
    PositionResult r;
    r.position = positions[i];
    const Scene scene =
        AcceptanceScene(render_rig, result.volume, positions[i], static_cast<int>(i), options);
    if (!scene.IsValid(&why))
      FRINGE_THROW(InvalidArgumentError) << "acceptance: " << r.position.Label() << ": " << why;
    const Simulation simulation = Simulate(scene, patterns);
    reconstructor.Reconstruct(simulation.images, &workspace, &reconstruction);

    // The measurement sees the points only; the truth's points of the same pixels give the
    // truth figures.
    std::vector<Eigen::Vector3d> points;
    std::vector<Eigen::Vector3d> exact;
    points.reserve(static_cast<size_t>(reconstruction.summary.points));
    exact.reserve(points.capacity());
    for (int y = 0; y < reconstruction.xyz.rows; ++y) {
      for (int x = 0; x < reconstruction.xyz.cols; ++x) {
        if (!reconstruction.valid(y, x)) continue;
        const cv::Vec3f& p = reconstruction.xyz(y, x);
        const cv::Vec3f& t = simulation.truth.xyz(y, x);
        points.emplace_back(p[0], p[1], p[2]);
        exact.emplace_back(t[0], t[1], t[2]);  // NaN where the truth has no surface
      }
    }
    r.measured = MeasureArtefact(r.position, points, options.figures);
    const std::vector<int> chosen = SegmentArtefact(r.position, points, options.figures);
    std::vector<Eigen::Vector3d> exact_chosen;
    exact_chosen.reserve(chosen.size());
    for (int k : chosen) {
      if (exact[static_cast<size_t>(k)].allFinite()) exact_chosen.push_back(exact[k]);
    }
    r.truth = MeasureArtefact(r.position, exact_chosen, options.figures);
    r.points = reconstruction.summary.points;
    const EvaluationReport evaluation =
        Evaluate(reconstruction.xyz, reconstruction.valid, simulation.truth);
    r.rms_mm = evaluation.rms_mm;
    r.completeness = evaluation.completeness;
    r.seconds = Seconds(position_start);
    result.positions.push_back(r);
    if (observer) {
      observer(PositionData{scene, simulation, reconstruction, result.positions.back()});
    }
    bar.Advance();
  }
  JudgePositions(options.mpe, &result);
  result.seconds = Seconds(start);
  return result;
}

std::vector<View> ScanFromPoses(const Scene& rig,
                                const ArtefactPosition& position,
                                std::span<const Eigen::Isometry3d> world_from_scanner,
                                const AcceptanceOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "scan from poses: " << why;
  const Scene render_rig =
      options.camera_width > 0 ? WithCameraWidth(rig, options.camera_width) : rig;
  const std::vector<PatternSpec> patterns = MakePatternSet(options.patterns);
  const Reconstructor reconstructor(
      render_rig.calibration, patterns, ForSensor(options.reconstruction, render_rig.sensor));
  ReconstructionWorkspace workspace;
  Reconstruction reconstruction;
  std::vector<View> views;
  for (size_t k = 0; k < world_from_scanner.size(); ++k) {
    // Light as in Part 2 by default: the falloff's reference at the artefact's distance (the
    // posed scene's centre, Scene::ReferenceDistanceMm).
    const Scene scene = ArtefactScene(
        render_rig, position, world_from_scanner[k].inverse(), options.seed + k, options);
    if (!scene.IsValid(&why)) {
      FRINGE_THROW(InvalidArgumentError) << "scan from poses: view " << k << ": " << why;
    }
    const Simulation simulation = Simulate(scene, patterns);
    reconstructor.Reconstruct(simulation.images, &workspace, &reconstruction);
    View view;
    reconstruction.xyz.copyTo(view.xyz);
    view.world_from_view = world_from_scanner[k];
    view.camera = render_rig.calibration.camera;
    if (simulation.truth.noise_sigma_dn > 0.0) {
      view.sigma_mm = PredictRangeSigma(reconstructor,
                                        reconstruction.xyz,
                                        simulation.truth.modulation,
                                        simulation.truth.noise_sigma_dn);
    }
    views.push_back(std::move(view));
  }
  return views;
}

std::vector<Eigen::Isometry3d> PosesAround(const Eigen::Vector3d& center,
                                           double distance_mm,
                                           int count,
                                           double elevation_deg) {
  std::vector<Eigen::Isometry3d> poses;
  const double elevation = elevation_deg * std::numbers::pi / 180.0;
  for (int k = 0; k < count; ++k) {
    const double azimuth = 2.0 * std::numbers::pi * k / count;
    const Eigen::Vector3d eye =
        center + distance_mm * Eigen::Vector3d(std::cos(elevation) * std::sin(azimuth),
                                               -std::sin(elevation),
                                               -std::cos(elevation) * std::cos(azimuth));
    const Eigen::Vector3d z = (center - eye).normalized();
    const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized();
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear().col(0) = x;
    pose.linear().col(1) = z.cross(x);
    pose.linear().col(2) = z;
    pose.translation() = eye;
    poses.push_back(pose);
  }
  return poses;
}

std::vector<Eigen::Vector3d> ConcatenateViews(std::span<const View> views) {
  std::vector<Eigen::Vector3d> points;
  for (const View& view : views) {
    for (int y = 0; y < view.xyz.rows; ++y) {
      for (int x = 0; x < view.xyz.cols; ++x) {
        const cv::Vec3f& p = view.xyz(y, x);
        const Eigen::Vector3d q(p[0], p[1], p[2]);
        if (q.allFinite()) points.push_back(view.world_from_view * q);
      }
    }
  }
  return points;
}

AcceptanceResult EvaluateMergedViews(std::span<const MultiViewPosition> positions,
                                     const MergeFunction& merge,
                                     const MeasuringVolume& volume,
                                     const FigureOptions& figures,
                                     const MaximumPermissibleErrors& mpe) {
  const auto start = std::chrono::steady_clock::now();
  std::string why;
  if (!merge) FRINGE_THROW(InvalidArgumentError) << "merged views: no merge function given";
  if (!figures.IsValid(&why))
    FRINGE_THROW(InvalidArgumentError) << "merged views: FigureOptions: " << why;
  if (!mpe.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "merged views: mpe: " << why;
  AcceptanceResult result;
  result.part = "VDI/VDE 2634-3 (merged views)";
  result.volume = volume;
  for (const MultiViewPosition& p : positions) {
    if (p.views.empty())
      FRINGE_THROW(InvalidArgumentError) << "merged views: " << p.position.Label() << ": no views";
    const auto position_start = std::chrono::steady_clock::now();
    PositionResult r;
    r.position = p.position;
    const std::vector<Eigen::Vector3d> points = merge(p.views);
    r.measured = MeasureArtefact(p.position, points, figures);
    r.points = static_cast<long>(points.size());
    r.seconds = Seconds(position_start);
    result.positions.push_back(std::move(r));
  }
  JudgePositions(mpe, &result);
  result.seconds = Seconds(start);
  return result;
}

nlohmann::json AcceptanceResult::ToJson() const {
  nlohmann::json j;
  j["format"] = "fringe-acceptance/1";
  j["guideline"] = part;
  j["volume"] = {{"min_mm", Vector(volume.min)},
                 {"max_mm", Vector(volume.max)},
                 {"size_mm", Vector(volume.Size())},
                 {"diagonal_mm", volume.Diagonal()},
                 {"working_distance_mm", volume.working_distance_mm}};
  j["mpe_mm"] = mpe.ToJson();
  nlohmann::json rows = nlohmann::json::array();
  for (const PositionResult& r : positions) {
    const ArtefactPosition& p = r.position;
    nlohmann::json centers = nlohmann::json::array();
    for (const Eigen::Vector3d& c : p.centers) centers.push_back(Vector(c));
    nlohmann::json row = {{"label", p.Label()},
                          {"kind", ToString(p.kind)},
                          {"number", p.number},
                          {"description", p.description},
                          {"centers_mm", centers},
                          {"characteristic_length_mm", p.CharacteristicLengthMm()},
                          {"measured", r.measured.ToJson()},
                          {"truth", r.truth.ToJson()},
                          {"points", r.points},
                          {"rms_mm", Number(r.rms_mm)},
                          {"completeness", Number(r.completeness)},
                          {"verdict", VerdictJson(FigureName(p.kind), r.main)},
                          {"pass", r.pass},
                          {"seconds", r.seconds}};
    if (p.kind == ArtefactKind::kSphere) row["form_verdict"] = VerdictJson("P_F", r.form);
    if (p.kind != ArtefactKind::kPlane) row["diameter_mm"] = p.diameter_mm;
    if (p.kind == ArtefactKind::kBallBar) row["length_mm"] = p.length_mm;
    if (p.kind == ArtefactKind::kPlane) {
      row["length_mm"] = p.length_mm;
      row["width_mm"] = p.width_mm;
      row["thickness_mm"] = p.thickness_mm;
      row["normal"] = Vector(p.normal);
      row["length_axis"] = Vector(p.length_axis);
    }
    rows.push_back(std::move(row));
  }
  j["positions"] = std::move(rows);
  j["summary"] = {{"max_abs_P_S_mm", Number(summary.max_abs_size_mm)},
                  {"max_P_F_mm", Number(summary.max_form_mm)},
                  {"max_abs_SD_mm", Number(summary.max_abs_spacing_mm)},
                  {"max_F_mm", Number(summary.max_flatness_mm)},
                  {"truth_max_abs_P_S_mm", Number(summary.max_abs_truth_size_mm)},
                  {"truth_max_abs_SD_mm", Number(summary.max_abs_truth_spacing_mm)},
                  {"failed_positions", summary.failed_positions},
                  {"verdict", !summary.any_mpe ? "no-mpe" : (summary.pass ? "pass" : "fail")}};
  j["seconds"] = seconds;
  return j;
}

std::string AcceptanceResult::BriefReport() const {
  std::ostringstream s;
  char line[256];
  const Eigen::Vector3d size = volume.Size();
  std::snprintf(line,
                sizeof(line),
                "%s: measuring volume %.1f x %.1f x %.1f mm (L0 %.1f mm) at %.1f mm\n",
                part.c_str(),
                size.x(),
                size.y(),
                size.z(),
                volume.Diagonal(),
                volume.working_distance_mm);
  s << line;
  std::snprintf(line,
                sizeof(line),
                "%-12s %-4s %10s %10s %10s %8s %8s\n",
                "position",
                "fig",
                "value mm",
                "MPE mm",
                "truth mm",
                "points",
                "verdict");
  s << line;
  for (const PositionResult& r : positions) {
    const ArtefactPosition& p = r.position;
    const double value = r.measured.Main(p.kind);
    const double truth = r.truth.Main(p.kind);
    std::snprintf(line,
                  sizeof(line),
                  "%-12s %-4s %10s %10s %10s %8ld %8s\n",
                  p.Label().c_str(),
                  FigureName(p.kind),
                  Text(value).c_str(),
                  Text(r.main.limit_mm).c_str(),
                  Text(truth).c_str(),
                  r.points,
                  r.main.Text());
    s << line;
    if (p.kind == ArtefactKind::kSphere) {
      std::snprintf(line,
                    sizeof(line),
                    "%-12s %-4s %10s %10s %10s %8s %8s\n",
                    "",
                    "P_F",
                    Text(r.measured.form_mm).c_str(),
                    Text(r.form.limit_mm).c_str(),
                    Text(r.truth.form_mm).c_str(),
                    "",
                    r.form.Text());
      s << line;
    }
  }
  s << "worst: |P_S| " << Text(summary.max_abs_size_mm) << " mm, P_F " << Text(summary.max_form_mm)
    << " mm, |SD| " << Text(summary.max_abs_spacing_mm) << " mm, F "
    << Text(summary.max_flatness_mm) << " mm\n";
  s << "MPE: P_F " << mpe.form.ToString() << ", P_S " << mpe.size.ToString() << ", SD "
    << mpe.spacing.ToString() << ", F " << mpe.flatness.ToString() << " (mm)\n";
  s << "verdict: "
    << (!summary.any_mpe
            ? "no MPE given"
            : (summary.pass ? "PASS"
                            : "FAIL (" + std::to_string(summary.failed_positions) + " positions)"))
    << "\n";
  return s.str();
}

}  // namespace fringe
