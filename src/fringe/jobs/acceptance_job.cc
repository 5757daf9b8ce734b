// `fringe acceptance`: runs the acceptance test (acceptance/acceptance.h) and writes its report:
// the JSON, an HTML page with a table per figure, and pictures drawn with OpenCV.
#include "fringe/jobs/acceptance_job.h"

#include "fringe/core/error.h"
#include "fringe/io/calibration_io.h"
#include "fringe/io/file_util.h"
#include "fringe/io/json_util.h"
#include "fringe/jobs/jobs_internal.h"
#include "fringe/merge/tsdf.h"
#include "fringe/sim/scene.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <optional>
#include <sstream>

namespace fringe {
namespace fs = std::filesystem;
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// --- the rig ---------------------------------------------------------------------------------

struct Rig {
  Scene scene;
  std::string source;            ///< "built-in scene vdi-sphere", "scene file x.json", ...
  nlohmann::json mpe = nullptr;  ///< the file's "mpe_mm", if any.
};

Rig LoadRig(const std::string& scanner) {
  Rig rig;
  for (const std::string& name : BuiltInSceneNames()) {
    if (name == scanner) {
      rig.scene = MakeBuiltInScene(name);
      rig.source = "built-in scene " + name;
      return rig;
    }
  }
  if (!(fs::exists(scanner)))
    FRINGE_THROW(InvalidArgumentError)
        << "--scanner \"" << scanner
        << "\": neither a built-in scene nor an existing rig file (fringe-scene/1 or "
           "fringe-calibration/1 JSON)";
  const nlohmann::json json = io_internal::ReadJsonFile(scanner);
  if (json.is_object() && json.contains("mpe_mm")) rig.mpe = json["mpe_mm"];
  const std::string format =
      json.is_object() && json.contains("format") && json["format"].is_string()
          ? json["format"].get<std::string>()
          : "";
  if (format == "fringe-calibration/1") {
    rig.scene = MakeBuiltInScene("vdi-sphere");  // its sensor, optics and illumination
    rig.scene.calibration = ReadCalibration(scanner);
    rig.source = "calibration file " + scanner + " (sensor and light of vdi-sphere)";
  } else {
    rig.scene = ReadSceneJson(scanner);
    rig.source = "scene file " + scanner;
  }
  return rig;
}

nlohmann::json RigJson(const Rig& rig, const MeasuringVolume& volume) {
  const Calibration& c = rig.scene.calibration;
  const Eigen::Vector3d projector = c.ProjectorCenterInCamera();
  const Eigen::Vector3d centre = volume.Center();
  const double angle =
      std::acos(std::clamp(centre.normalized().dot((centre - projector).normalized()), -1.0, 1.0));
  return {{"source", rig.source},
          {"camera",
           {{"width", c.camera.width}, {"height", c.camera.height}, {"fx_px", c.camera.K(0, 0)}}},
          {"projector",
           {{"width", c.projector.width},
            {"height", c.projector.height},
            {"fx", c.projector.K(0, 0)},
            {"lens", c.projector_lens == ProjectorLens::kTelecentric ? "telecentric" : "pinhole"}}},
          {"baseline_mm", projector.norm()},
          {"triangulation_angle_deg", angle * 180.0 / std::numbers::pi},
          {"sensor",
           {{"bit_depth", rig.scene.sensor.bit_depth},
            {"noise_model", ToString(rig.scene.sensor.noise_model)},
            {"noise_sigma_dn", rig.scene.sensor.noise_sigma_dn}}},
          {"projector_sampling", ToString(rig.scene.projector.sampling)}};
}

// --- Part 3 ------------------------------------------------------------------------------------

// The views fused by merge/'s TSDF with their known poses; the surface's vertices.
std::vector<Eigen::Vector3d> MergeByTsdf(std::span<const View> views) {
  std::vector<MergeView> merge_views;
  for (const View& view : views) {
    MergeView m;
    m.map.xyz = view.xyz;
    m.camera = view.camera;
    m.world_from_view = view.world_from_view;
    if (!view.sigma_mm.empty()) m.sigma = view.sigma_mm;
    merge_views.push_back(std::move(m));
  }
  const SurfaceMesh mesh = MergeTsdf(merge_views);
  std::vector<Eigen::Vector3d> points;
  points.reserve(mesh.vertices.size());
  for (const Eigen::Vector3f& v : mesh.vertices) points.push_back(v.cast<double>());
  return points;
}

// Part 3 on the sphere and ball-bar positions of `part2`: each scanned from `views` poses
// around it and fused.
AcceptanceResult RunMergedViews(const Scene& rig,
                                const AcceptanceResult& part2,
                                const AcceptanceOptions& options,
                                int views,
                                const ProgressCallback& progress) {
  std::vector<MultiViewPosition> positions;
  for (const PositionResult& r : part2.positions) {
    if (r.position.kind != ArtefactKind::kPlane) positions.push_back({r.position, {}});
  }
  Progress bar(progress, "acceptance part 3", static_cast<long>(positions.size()));
  const double distance = part2.volume.Center().norm();
  for (size_t i = 0; i < positions.size(); ++i) {
    const ArtefactPosition& p = positions[i].position;
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& c : p.centers) centre += c / static_cast<double>(p.centers.size());
    AcceptanceOptions view_options = options;
    view_options.seed = options.seed + 1000 * (i + 1);  // streams apart from Part 2's
    positions[i].views = ScanFromPoses(rig, p, PosesAround(centre, distance, views), view_options);
    bar.Advance();
  }
  return EvaluateMergedViews(positions, MergeByTsdf, part2.volume, options.figures, options.mpe);
}

// --- pictures ----------------------------------------------------------------------------------

const cv::Scalar kWhite(255, 255, 255), kBlack(0, 0, 0), kGrey(150, 150, 150),
    kLight(225, 225, 225);
const cv::Scalar kPass(40, 150, 40), kFail(40, 40, 210), kNoMpe(170, 90, 20), kOrange(0, 140, 255);

cv::Scalar VerdictColour(const Verdict& v) { return !v.given ? kNoMpe : (v.pass ? kPass : kFail); }

void Label(cv::Mat& image,
           const std::string& text,
           cv::Point at,
           double scale = 0.45,
           const cv::Scalar& colour = kBlack,
           int thickness = 1) {
  cv::putText(image, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, thickness, cv::LINE_AA);
}

std::string Fixed(double value, int digits = 1) {
  if (!std::isfinite(value)) return "n/a";
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.*f", digits, value);
  return buffer;
}

void WritePng(const fs::path& path, const cv::Mat& image) {
  if (!(cv::imwrite(path.string(), image)))
    FRINGE_THROW(IoError) << path.string() << ": cannot write";
}

// A view of the volume from above (axis 0 = x) or from the side (axis 0 = y), depth down.
struct Panel {
  cv::Rect area;
  int axis = 0;  // 0: x, 1: y
  double lo_h = 0, lo_z = 0, px_per_mm = 1;

  cv::Point At(const Eigen::Vector3d& p) const {
    return cv::Point(area.x + static_cast<int>(std::lround((p[axis] - lo_h) * px_per_mm)),
                     area.y + static_cast<int>(std::lround((p.z() - lo_z) * px_per_mm)));
  }
  int Length(double mm) const { return std::max(1, static_cast<int>(std::lround(mm * px_per_mm))); }
};

// The field edges of a device in a panel: lines from its centre along its image border rays.
void DrawField(cv::Mat& image,
               const Panel& panel,
               const Eigen::Vector3d& origin,
               const Eigen::Vector3d& ray_a,
               const Eigen::Vector3d& ray_b,
               double z_far,
               const cv::Scalar& colour) {
  for (const Eigen::Vector3d& ray : {ray_a, ray_b}) {
    if (!(ray.z() > 1e-9)) continue;
    const double t = (z_far - origin.z()) / ray.z();
    cv::line(image, panel.At(origin), panel.At(origin + t * ray), colour, 1, cv::LINE_AA);
  }
}

// Draws the artefact; returns where its number goes and its colour.
std::pair<cv::Point, cv::Scalar> DrawArtefact(cv::Mat& image,
                                              const Panel& panel,
                                              const PositionResult& r) {
  const ArtefactPosition& p = r.position;
  // The verdict that decides the position: its main figure's, or P_F's when only that fails.
  const cv::Scalar colour = VerdictColour(!r.main.pass || r.form.pass ? r.main : r.form);
  cv::Point label_at;
  if (p.kind == ArtefactKind::kPlane) {
    const Eigen::Vector3d w = p.normal.cross(p.length_axis).normalized();
    std::vector<cv::Point> corners;
    for (int i : {0, 1, 3, 2}) {
      corners.push_back(panel.At(p.centers[0] +
                                 ((i & 1) ? 0.5 : -0.5) * p.length_mm * p.length_axis +
                                 ((i & 2) ? 0.5 : -0.5) * p.width_mm * w));
    }
    cv::polylines(image, corners, true, colour, 2, cv::LINE_AA);
    label_at = panel.At(p.centers[0] + 0.5 * p.length_mm * p.length_axis);
  } else {
    for (const Eigen::Vector3d& c : p.centers) {
      cv::circle(image, panel.At(c), panel.Length(0.5 * p.diameter_mm), colour, 2, cv::LINE_AA);
    }
    if (p.centers.size() == 2) {
      cv::line(image, panel.At(p.centers[0]), panel.At(p.centers[1]), colour, 1, cv::LINE_AA);
    }
    label_at = panel.At(p.centers.back()) + cv::Point(panel.Length(0.5 * p.diameter_mm) + 2, 0);
  }
  return {label_at, colour};
}

// Top and side views of the volume, the fields of camera and projector, and the positions of
// one artefact kind coloured by their verdicts.
cv::Mat VolumePicture(const AcceptanceResult& result,
                      const Calibration& calibration,
                      ArtefactKind kind) {
  const MeasuringVolume& v = result.volume;
  const Eigen::Vector3d size = v.Size();
  const double margin = 0.25 * size.maxCoeff();
  const int width = 1100, top = 80;
  const double range_z = size.z() + 2 * margin;
  const double panel_w = 0.5 * width - 40;
  const double px =
      std::min(panel_w / (std::max(size.x(), size.y()) + 2 * margin), 420.0 / range_z);
  const int height = top + static_cast<int>(range_z * px) + 24;
  cv::Mat image(height, width, CV_8UC3, kWhite);
  const PinholeModel& cam = calibration.camera;
  const Eigen::Vector3d projector = calibration.ProjectorCenterInCamera();
  for (int axis = 0; axis < 2; ++axis) {
    Panel panel;
    panel.axis = axis;
    panel.px_per_mm = px;
    panel.area = cv::Rect(axis == 0 ? 20 : width / 2 + 20,
                          top,
                          static_cast<int>(panel_w),
                          static_cast<int>(range_z * px));
    const double centre_h = v.Center()[axis];
    panel.lo_h = centre_h - 0.5 * panel.area.width / px;
    panel.lo_z = v.min.z() - margin;
    cv::rectangle(image, panel.area, kLight, cv::FILLED);
    cv::Mat roi = image(panel.area);
    cv::Mat canvas(image.size(), image.type(), kWhite);
    // Fields, clipped to the panel by drawing on a canvas and copying the panel area.
    image.copyTo(canvas);
    const double z_far = v.max.z() + margin;
    const Eigen::Vector3d cam_a =
        axis == 0 ? cam.Ray({0.0, cam.K(1, 2)}) : cam.Ray({cam.K(0, 2), 0.0});
    const Eigen::Vector3d cam_b = axis == 0 ? cam.Ray({cam.width - 1.0, cam.K(1, 2)})
                                            : cam.Ray({cam.K(0, 2), cam.height - 1.0});
    DrawField(canvas, panel, Eigen::Vector3d::Zero(), cam_a, cam_b, z_far, kGrey);
    if (calibration.projector_lens == ProjectorLens::kPinhole) {
      const PinholeModel& pr = calibration.projector;
      const Eigen::Matrix3d to_cam = calibration.R.transpose();
      const Eigen::Vector3d a =
          to_cam * (axis == 0 ? pr.Ray({0.0, pr.K(1, 2)}) : pr.Ray({pr.K(0, 2), 0.0}));
      const Eigen::Vector3d b = to_cam * (axis == 0 ? pr.Ray({pr.width - 1.0, pr.K(1, 2)})
                                                    : pr.Ray({pr.K(0, 2), pr.height - 1.0}));
      DrawField(canvas, panel, projector, a, b, z_far, kOrange);
    }
    const cv::Point a = panel.At(v.min), b = panel.At(v.max);
    cv::rectangle(canvas, a, b, kBlack, 1, cv::LINE_AA);
    // Numbers of positions that coincide in this view (e.g. corners behind each other) share
    // one label: "2,4".
    std::vector<std::pair<cv::Point, std::string>> labels;
    std::vector<cv::Scalar> label_colours;
    for (const PositionResult& r : result.positions) {
      if (r.position.kind != kind) continue;
      const auto [at, colour] = DrawArtefact(canvas, panel, r);
      bool merged = false;
      for (auto& [where, text] : labels) {
        if (cv::norm(where - at) < 6.0) {
          text += "," + std::to_string(r.position.number);
          merged = true;
        }
      }
      if (!merged) {
        labels.emplace_back(at, std::to_string(r.position.number));
        label_colours.push_back(colour);
      }
    }
    for (size_t i = 0; i < labels.size(); ++i) {
      Label(canvas, labels[i].second, labels[i].first + cv::Point(3, 4), 0.45, label_colours[i]);
    }
    canvas(panel.area).copyTo(roi);
    cv::rectangle(image, panel.area, kGrey, 1);
    const std::string h = axis == 0 ? "x" : "y";
    Label(image,
          axis == 0 ? "top view: x (right) against depth z (down)"
                    : "side view: y (right) against depth z (down)",
          cv::Point(panel.area.x, top - 12),
          0.5);
    Label(image,
          "z " + Fixed(v.min.z(), 0) + " mm",
          cv::Point(panel.area.x + 4, a.y - 4),
          0.4,
          kGrey);
    Label(image,
          "z " + Fixed(v.max.z(), 0) + " mm",
          cv::Point(panel.area.x + 4, b.y + 14),
          0.4,
          kGrey);
    Label(
        image, Fixed(size[axis], 0) + " mm", cv::Point((a.x + b.x) / 2 - 20, b.y + 14), 0.4, kGrey);
  }
  Label(image,
        std::string("measuring volume ") + Fixed(size.x(), 0) + " x " + Fixed(size.y(), 0) + " x " +
            Fixed(size.z(), 0) + " mm (L0 " + Fixed(v.Diagonal(), 0) + " mm), " + ToString(kind) +
            " positions",
        cv::Point(20, 24),
        0.55);
  Label(image,
        "green: pass, red: fail, blue: no MPE given; grey: camera field, orange: projector field",
        cv::Point(20, 46),
        0.45);
  return image;
}

struct FigureSeries {
  std::string name;  // "P_S"
  bool is_signed = true;
  std::vector<std::string> labels;
  std::vector<double> values, truth, limits;  // mm
  std::vector<Verdict> verdicts;
};

FigureSeries Series(const AcceptanceResult& result, const std::string& name) {
  FigureSeries s;
  s.name = name;
  s.is_signed = name == "P_S" || name == "SD";
  for (const PositionResult& r : result.positions) {
    const ArtefactKind kind = r.position.kind;
    if (name == "P_S" && kind == ArtefactKind::kSphere) {
      s.values.push_back(r.measured.size_mm), s.truth.push_back(r.truth.size_mm);
      s.verdicts.push_back(r.main);
    } else if (name == "P_F" && kind == ArtefactKind::kSphere) {
      s.values.push_back(r.measured.form_mm), s.truth.push_back(r.truth.form_mm);
      s.verdicts.push_back(r.form);
    } else if (name == "SD" && kind == ArtefactKind::kBallBar) {
      s.values.push_back(r.measured.spacing_mm), s.truth.push_back(r.truth.spacing_mm);
      s.verdicts.push_back(r.main);
    } else if (name == "F" && kind == ArtefactKind::kPlane) {
      s.values.push_back(r.measured.flatness_mm), s.truth.push_back(r.truth.flatness_mm);
      s.verdicts.push_back(r.main);
    } else {
      continue;
    }
    s.labels.push_back(std::to_string(r.position.number));
    s.limits.push_back(s.verdicts.back().limit_mm);
  }
  return s;
}

// Bars of a figure per position (µm), the MPE as a red line (±MPE for the signed figures),
// the truth figure as a black tick.
cv::Mat BarChart(const FigureSeries& s, const std::string& title) {
  const int width = 820, height = 400, left = 80, right = 20, top = 50, bottom = 50;
  cv::Mat image(height, width, CV_8UC3, kWhite);
  double hi = 0.0, lo = 0.0;
  for (size_t i = 0; i < s.values.size(); ++i) {
    for (double v : {s.values[i], s.truth[i], s.limits[i]}) {
      if (!std::isfinite(v)) continue;
      hi = std::max(hi, s.is_signed ? std::abs(v) : v);
      lo = std::min(lo, v);
    }
  }
  if (s.is_signed) lo = -hi;
  if (hi - lo <= 0.0) hi = lo + 1e-3;
  const double span = (hi - lo) * 1.15;
  lo = s.is_signed ? -0.5 * span : 0.0;
  hi = lo + span;
  const auto y_of = [&](double mm) {
    return top + static_cast<int>(std::lround((hi - mm) / (hi - lo) * (height - top - bottom)));
  };
  // Ticks in µm at a round step.
  const double step_um = [&] {
    const double raw = (hi - lo) * 1000.0 / 5.0;
    const double p = std::pow(10.0, std::floor(std::log10(raw)));
    for (double m : {1.0, 2.0, 5.0, 10.0}) {
      if (m * p >= raw) return m * p;
    }
    return 10.0 * p;
  }();
  for (double t = std::ceil(lo * 1000.0 / step_um) * step_um; t <= hi * 1000.0 + 1e-9;
       t += step_um) {
    const int y = y_of(t / 1000.0);
    cv::line(image, {left, y}, {width - right, y}, kLight, 1);
    Label(image, Fixed(t, step_um < 1.0 ? 2 : (step_um < 10.0 ? 1 : 0)), {8, y + 4}, 0.4);
  }
  cv::line(image, {left, y_of(0.0)}, {width - right, y_of(0.0)}, kGrey, 1);
  const int n = static_cast<int>(s.values.size());
  const double slot = static_cast<double>(width - left - right) / std::max(n, 1);
  for (int i = 0; i < n; ++i) {
    const int x0 = left + static_cast<int>(i * slot + 0.2 * slot);
    const int x1 = left + static_cast<int>((i + 1) * slot - 0.2 * slot);
    if (std::isfinite(s.values[i])) {
      cv::rectangle(image,
                    cv::Point(x0, y_of(0.0)),
                    cv::Point(x1, y_of(s.values[i])),
                    VerdictColour(s.verdicts[i]),
                    cv::FILLED);
    } else {
      Label(image, "no fit", {x0, y_of(0.0) - 6}, 0.4, kFail);
    }
    if (std::isfinite(s.truth[i])) {
      const int y = y_of(s.truth[i]);
      cv::line(image, {x0 - 4, y}, {x1 + 4, y}, kBlack, 2);
    }
    if (std::isfinite(s.limits[i])) {
      const int xa = left + static_cast<int>(i * slot),
                xb = left + static_cast<int>((i + 1) * slot);
      cv::line(image, {xa, y_of(s.limits[i])}, {xb, y_of(s.limits[i])}, kFail, 2);
      if (s.is_signed)
        cv::line(image, {xa, y_of(-s.limits[i])}, {xb, y_of(-s.limits[i])}, kFail, 2);
    }
    Label(image, s.labels[i], {(x0 + x1) / 2 - 4, height - bottom + 18}, 0.45);
  }
  Label(image, title, {left, 28}, 0.55);
  Label(image, "um", {8, top - 12}, 0.4);
  Label(image,
        "position (bars: measured, black tick: same fit on the exact surface, red: MPE)",
        {left, height - 12},
        0.42);
  return image;
}

// Radial residuals (µm) of the worst sphere's points about its fitted sphere, on the image
// crop around it, with a colour bar.
cv::Mat ResidualPicture(const cv::Mat_<cv::Vec3f>& xyz,
                        const cv::Mat_<uint8_t>& valid,
                        const ArtefactPosition& position,
                        const PositionFigures& figures,
                        const FigureOptions& options,
                        const std::string& title) {
  const Eigen::Vector3d centre = figures.fitted_centers[0];
  const double radius = 0.5 * (position.diameter_mm + figures.size_mm);
  const double search = options.sphere_search_factor * 0.5 * position.diameter_mm;
  cv::Mat_<float> residual(xyz.size(), NAN);
  int x0 = xyz.cols, y0 = xyz.rows, x1 = -1, y1 = -1;
  for (int y = 0; y < xyz.rows; ++y) {
    for (int x = 0; x < xyz.cols; ++x) {
      if (!valid(y, x)) continue;
      const Eigen::Vector3d p(xyz(y, x)[0], xyz(y, x)[1], xyz(y, x)[2]);
      if ((p - position.centers[0]).norm() > search) continue;
      residual(y, x) = static_cast<float>(((p - centre).norm() - radius) * 1000.0);
      x0 = std::min(x0, x), y0 = std::min(y0, y), x1 = std::max(x1, x), y1 = std::max(y1, y);
    }
  }
  const int width = 640, height = 560;
  cv::Mat image(height, width, CV_8UC3, kWhite);
  Label(image, title, {16, 26}, 0.5);
  if (x1 < x0) return image;
  const double limit_um = std::max(0.5 * figures.form_mm * 1000.0, 1e-3);
  const cv::Rect crop(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
  cv::Mat_<uint8_t> level(crop.size(), uint8_t{0});
  cv::Mat_<uint8_t> has(crop.size(), uint8_t{0});
  for (int y = 0; y < crop.height; ++y) {
    for (int x = 0; x < crop.width; ++x) {
      const float r = residual(y + y0, x + x0);
      if (!std::isfinite(r)) continue;
      const double f = std::clamp(0.5 + 0.5 * r / limit_um, 0.0, 1.0);
      level(y, x) = static_cast<uint8_t>(std::lround(f * 255.0));
      has(y, x) = 1;
    }
  }
  cv::Mat coloured;
  cv::applyColorMap(level, coloured, cv::COLORMAP_JET);
  coloured.setTo(kWhite, has == 0);
  const double scale = std::min(440.0 / crop.width, 440.0 / crop.height);
  cv::Mat big;
  cv::resize(coloured, big, cv::Size(), scale, scale, cv::INTER_NEAREST);
  big.copyTo(image(cv::Rect(16, 50, big.cols, big.rows)));
  // Colour bar.
  const int bar_x = 500, bar_y = 60, bar_h = 400;
  for (int i = 0; i < bar_h; ++i) {
    cv::Mat_<uint8_t> one(1, 1, static_cast<uint8_t>(255 - i * 255 / (bar_h - 1)));
    cv::Mat c;
    cv::applyColorMap(one, c, cv::COLORMAP_JET);
    const cv::Vec3b v = c.at<cv::Vec3b>(0, 0);
    cv::line(image, {bar_x, bar_y + i}, {bar_x + 24, bar_y + i}, cv::Scalar(v[0], v[1], v[2]));
  }
  Label(image, "+" + Fixed(limit_um, 1) + " um", {bar_x + 30, bar_y + 8}, 0.45);
  Label(image, "0", {bar_x + 30, bar_y + bar_h / 2 + 4}, 0.45);
  Label(image, "-" + Fixed(limit_um, 1) + " um", {bar_x + 30, bar_y + bar_h}, 0.45);
  Label(image, "radial residual, measured - fitted sphere (camera view)", {16, height - 16}, 0.45);
  return image;
}

// --- HTML ----------------------------------------------------------------------------------

std::string Escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (c == '<')
      out += "&lt;";
    else if (c == '>')
      out += "&gt;";
    else if (c == '&')
      out += "&amp;";
    else
      out += c;
  }
  return out;
}

std::string Um(double mm) { return Fixed(mm * 1000.0, 2); }

void FigureTable(std::ostringstream& h,
                 const AcceptanceResult& result,
                 const FigureSeries& s,
                 const std::string& heading,
                 const MpeLimit& mpe,
                 const std::string& picture) {
  if (s.values.empty()) return;
  h << "<h2>" << Escape(heading) << "</h2>\n<p>MPE: " << Escape(mpe.ToString())
    << (mpe.Given() ? " mm" : " (none given)") << "</p>\n";
  h << "<table><tr><th>position</th><th>where</th><th>" << s.name
    << " (µm)</th><th>MPE (µm)</th><th>exact surface "
       "(µm)</th><th>points</th><th>verdict</th></tr>\n";
  size_t k = 0;
  for (const PositionResult& r : result.positions) {
    const bool match = (s.name == "P_S" || s.name == "P_F")
                           ? r.position.kind == ArtefactKind::kSphere
                       : s.name == "SD" ? r.position.kind == ArtefactKind::kBallBar
                                        : r.position.kind == ArtefactKind::kPlane;
    if (!match) continue;
    const Verdict& v = s.verdicts[k];
    h << "<tr><td>" << Escape(r.position.Label()) << "</td><td>" << Escape(r.position.description)
      << "</td><td class=num>" << Um(s.values[k]) << "</td><td class=num>" << Um(v.limit_mm)
      << "</td><td class=num>" << Um(s.truth[k]) << "</td><td class=num>" << r.measured.points
      << "</td><td class=" << v.Text() << ">" << v.Text() << "</td></tr>\n";
    ++k;
  }
  h << "</table>\n";
  if (!picture.empty()) h << "<p><img src=\"" << picture << "\" alt=\"" << s.name << "\"></p>\n";
}

std::string Html(const AcceptanceResult& result,
                 const nlohmann::json& report,
                 const std::vector<std::string>& pictures) {
  const auto has = [&](const std::string& name) {
    return std::find(pictures.begin(), pictures.end(), name) != pictures.end() ? name
                                                                               : std::string();
  };
  std::ostringstream h;
  const nlohmann::json& rig = report["rig"];
  const nlohmann::json& summary = report["summary"];
  const std::string verdict = summary["verdict"].get<std::string>();
  h << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\">"
       "<title>VDI/VDE 2634-2 acceptance test</title>\n<style>"
       "body{font-family:sans-serif;max-width:1150px;margin:2em auto;color:#222}"
       "table{border-collapse:collapse;margin:0.5em 0}"
       "td,th{border:1px solid #bbb;padding:3px 8px}th{background:#eee}"
       "td.num{text-align:right;font-family:monospace}"
       ".pass{background:#c8ecc8}.fail{background:#f6c0c0}.no-mpe{background:#dde6f6}"
       ".big{font-size:1.4em;padding:4px 12px}img{max-width:100%;border:1px solid #ddd}"
       "</style></head><body>\n";
  h << "<h1>Acceptance test after VDI/VDE 2634 Part 2 (virtual scanner)</h1>\n";
  h << "<p class=\"big " << verdict << "\">verdict: <b>" << verdict << "</b> ("
    << summary["failed_positions"].get<int>() << " of " << result.positions.size()
    << " positions fail)</p>\n";
  h << "<h2>Rig and test</h2>\n<table>";
  const auto row = [&](const std::string& k, const std::string& v) {
    h << "<tr><th>" << Escape(k) << "</th><td>" << Escape(v) << "</td></tr>";
  };
  row("rig", rig["source"].get<std::string>());
  row("camera",
      std::to_string(rig["camera"]["width"].get<int>()) + " x " +
          std::to_string(rig["camera"]["height"].get<int>()) + " px, f " +
          Fixed(rig["camera"]["fx_px"].get<double>(), 0) + " px");
  row("projector",
      std::to_string(rig["projector"]["width"].get<int>()) + " x " +
          std::to_string(rig["projector"]["height"].get<int>()) + " px, " +
          rig["projector"]["lens"].get<std::string>() + ", " +
          rig["projector_sampling"].get<std::string>() + " pattern sampling");
  row("baseline, triangulation angle",
      Fixed(rig["baseline_mm"].get<double>(), 1) + " mm, " +
          Fixed(rig["triangulation_angle_deg"].get<double>(), 1) + " deg at the volume's centre");
  row("sensor",
      std::to_string(rig["sensor"]["bit_depth"].get<int>()) + "-bit, " +
          rig["sensor"]["noise_model"].get<std::string>() + " noise" +
          (report["options"]["noise"].get<bool>() ? "" : " (turned off for this run)"));
  row("patterns", report["options"]["patterns"].get<std::string>());
  row("measuring volume",
      Fixed(result.volume.Size().x(), 1) + " x " + Fixed(result.volume.Size().y(), 1) + " x " +
          Fixed(result.volume.Size().z(), 1) + " mm, z " + Fixed(result.volume.min.z(), 1) +
          " to " + Fixed(result.volume.max.z(), 1) + " mm, body diagonal L0 " +
          Fixed(result.volume.Diagonal(), 1) + " mm");
  row("seed", std::to_string(report["options"]["seed"].get<uint64_t>()));
  row("run time", Fixed(result.seconds, 1) + " s");
  h << "</table>\n";
  h << "<h2>Summary</h2>\n<table><tr><th>figure</th><th>worst (µm)</th><th>MPE (mm)</th></tr>";
  h << "<tr><td>probing error form P_F (max)</td><td class=num>" << Um(result.summary.max_form_mm)
    << "</td><td>" << result.mpe.form.ToString() << "</td></tr>";
  h << "<tr><td>probing error size P_S (max |.|)</td><td class=num>"
    << Um(result.summary.max_abs_size_mm) << "</td><td>" << result.mpe.size.ToString()
    << "</td></tr>";
  h << "<tr><td>sphere-spacing error SD (max |.|)</td><td class=num>"
    << Um(result.summary.max_abs_spacing_mm) << "</td><td>" << result.mpe.spacing.ToString()
    << "</td></tr>";
  h << "<tr><td>flatness measurement error F (max)</td><td class=num>"
    << Um(result.summary.max_flatness_mm) << "</td><td>" << result.mpe.flatness.ToString()
    << "</td></tr></table>\n";
  h << "<p>Each figure is computed from the reconstructed points alone: the artefact's points "
       "are those near its nominal pose; the fit drops the 0.3 % of points with the largest "
       "residuals (VDI/VDE 2634-2). The column <i>exact surface</i> repeats the same fit on "
       "the simulator's exact surface points of the same pixels: it is what the evaluation "
       "itself contributes.</p>\n";
  FigureTable(h,
              result,
              Series(result, "P_F"),
              "Probing error form P_F (sphere)",
              result.mpe.form,
              has("figure_P_F.png"));
  FigureTable(h,
              result,
              Series(result, "P_S"),
              "Probing error size P_S (sphere)",
              result.mpe.size,
              has("figure_P_S.png"));
  if (!has("residuals_worst_sphere.png").empty()) {
    h << "<p><img src=\"residuals_worst_sphere.png\" alt=\"residuals\"></p>\n";
  }
  if (!has("volume_sphere.png").empty())
    h << "<p><img src=\"volume_sphere.png\" alt=\"volume\"></p>\n";
  FigureTable(h,
              result,
              Series(result, "SD"),
              "Sphere-spacing error SD (ball bar)",
              result.mpe.spacing,
              has("figure_SD.png"));
  if (!has("volume_ball-bar.png").empty()) {
    h << "<p><img src=\"volume_ball-bar.png\" alt=\"volume\"></p>\n";
  }
  FigureTable(h,
              result,
              Series(result, "F"),
              "Flatness measurement error F (plate)",
              result.mpe.flatness,
              has("figure_F.png"));
  if (!has("volume_plane.png").empty())
    h << "<p><img src=\"volume_plane.png\" alt=\"volume\"></p>\n";
  if (report.contains("part3")) {
    const nlohmann::json& p3 = report["part3"];
    h << "<h2>Part 3: merged views (VDI/VDE 2634-3)</h2>\n<p>Each sphere and ball-bar position "
         "scanned from "
      << p3["views_per_position"].get<int>()
      << " scanner poses around it, fused with the known "
         "poses by "
      << Escape(p3["merge"].get<std::string>()) << "; the figures on the fused surface's vertices. "
      << "Verdict: <b class=\"" << p3["summary"]["verdict"].get<std::string>() << "\">"
      << p3["summary"]["verdict"].get<std::string>() << "</b></p>\n";
    h << "<table><tr><th>position</th><th>figure</th><th>value (µm)</th><th>MPE (µm)</th>"
         "<th>P_F (µm)</th><th>points</th><th>verdict</th></tr>\n";
    for (const nlohmann::json& row : p3["positions"]) {
      const nlohmann::json& v = row["verdict"];
      const auto um = [](const nlohmann::json& x) {
        return x.is_number() ? Fixed(x.get<double>() * 1000.0, 2) : std::string("n/a");
      };
      const std::string verdict_text =
          row["pass"].get<bool>() ? v["verdict"].get<std::string>() : std::string("fail");
      h << "<tr><td>" << Escape(row["label"].get<std::string>()) << "</td><td>"
        << v["figure"].get<std::string>() << "</td><td class=num>" << um(v["value_mm"])
        << "</td><td class=num>" << um(v["mpe_mm"]) << "</td><td class=num>"
        << um(row["measured"]["P_F_mm"]) << "</td><td class=num>"
        << row["measured"]["points"].get<int>() << "</td><td class=" << verdict_text << ">"
        << verdict_text << "</td></tr>\n";
    }
    h << "</table>\n";
  }
  h << "<p>acceptance.json holds every figure. Reproduce: <code>"
    << Escape(report["command"].get<std::string>()) << "</code></p>\n</body></html>\n";
  return h.str();
}

std::string PatternText(const PatternSetOptions& set) {
  std::ostringstream s;
  s << set.steps << "-step x {";
  for (size_t i = 0; i < set.periods.size(); ++i) s << (i ? ", " : "") << set.periods[i];
  s << "} periods";
  if (set.gray_bits != 0) s << " + Gray code";
  return s.str();
}

}  // namespace

nlohmann::json RunAcceptanceJob(const AcceptanceJob& job, const ProgressCallback& progress) {
  if (job.output.empty())
    FRINGE_THROW(InvalidArgumentError) << "acceptance: an output folder is needed";
  if (job.merged_views < 0 || job.merged_views == 1) {
    FRINGE_THROW(InvalidArgumentError)
        << "acceptance: merged_views must be 0 (Part 2 only) or >= 2, got " << job.merged_views;
  }
  const Rig rig = LoadRig(job.scanner);
  AcceptanceOptions options = job.options;
  if (!rig.mpe.is_null()) {
    const MaximumPermissibleErrors from_file = MaximumPermissibleErrors::FromJson(rig.mpe);
    if (!options.mpe.form.Given()) options.mpe.form = from_file.form;
    if (!options.mpe.size.Given()) options.mpe.size = from_file.size;
    if (!options.mpe.spacing.Given()) options.mpe.spacing = from_file.spacing;
    if (!options.mpe.flatness.Given()) options.mpe.flatness = from_file.flatness;
  }

  // The worst sphere (largest |P_S|) keeps its point map for the residual picture.
  cv::Mat_<cv::Vec3f> worst_xyz;
  cv::Mat_<uint8_t> worst_valid;
  const PositionResult* worst = nullptr;
  PositionResult worst_copy;
  const PositionObserver observer = [&](const PositionData& data) {
    if (!job.pictures || data.result.position.kind != ArtefactKind::kSphere) return;
    const double size = std::abs(data.result.measured.size_mm);
    if (!std::isfinite(size)) return;
    if (worst != nullptr && !(size > std::abs(worst_copy.measured.size_mm))) return;
    data.reconstruction.xyz.copyTo(worst_xyz);
    data.reconstruction.valid.copyTo(worst_valid);
    worst_copy = data.result;
    worst = &worst_copy;
  };
  const AcceptanceResult result = RunAcceptance(rig.scene, options, progress, observer);
  std::optional<AcceptanceResult> part3;
  if (job.merged_views > 0) {
    part3 = RunMergedViews(rig.scene, result, options, job.merged_views, progress);
  }

  io_internal::CreateFolder(job.output);
  nlohmann::json report = result.ToJson();
  report["scanner"] = job.scanner;
  report["rig"] = RigJson(rig, result.volume);
  std::ostringstream command;
  command << "fringe acceptance --scanner " << job.scanner << " -o " << job.output.string()
          << " --seed " << options.seed;
  if (!options.noise) command << " --noise-free";
  if (job.merged_views > 0) command << " --merged-views " << job.merged_views;
  if (options.camera_width > 0) command << " --camera-width " << options.camera_width;
  command << " --positions " << options.protocol.sphere_positions;
  if (options.protocol.ball_bar_positions != 7) {
    command << " --ball-bar-positions " << options.protocol.ball_bar_positions;
  }
  if (options.protocol.plane_positions != 6) {
    command << " --plane-positions " << options.protocol.plane_positions;
  }
  const std::pair<const char*, const MpeLimit*> flags[] = {{"--mpe-pf", &options.mpe.form},
                                                           {"--mpe-ps", &options.mpe.size},
                                                           {"--mpe-sd", &options.mpe.spacing},
                                                           {"--mpe-f", &options.mpe.flatness}};
  for (const auto& [flag, limit] : flags) {
    if (limit->Given()) {
      std::string text = limit->ToString();
      text.erase(std::remove(text.begin(), text.end(), ' '), text.end());
      command << " " << flag << " " << text;
    }
  }
  report["command"] = command.str();
  report["options"] = {{"seed", options.seed},
                       {"noise", options.noise},
                       {"camera_width", options.camera_width},
                       {"patterns", PatternText(options.patterns)},
                       {"sphere_positions", options.protocol.sphere_positions},
                       {"ball_bar_positions", options.protocol.ball_bar_positions},
                       {"plane_positions", options.protocol.plane_positions},
                       {"form_drop_fraction", options.figures.evaluation.form_drop_fraction}};

  std::vector<std::string> pictures;
  if (job.pictures) {
    const auto write = [&](const std::string& name, const cv::Mat& image) {
      WritePng(job.output / name, image);
      pictures.push_back(name);
    };
    for (ArtefactKind kind :
         {ArtefactKind::kSphere, ArtefactKind::kBallBar, ArtefactKind::kPlane}) {
      const bool any = std::any_of(
          result.positions.begin(), result.positions.end(), [&](const PositionResult& r) {
            return r.position.kind == kind;
          });
      if (any) {
        write(std::string("volume_") + ToString(kind) + ".png",
              VolumePicture(result, rig.scene.calibration, kind));
      }
    }
    const std::pair<const char*, const char*> figures[] = {
        {"P_F", "probing error form P_F per sphere position (um)"},
        {"P_S", "probing error size P_S per sphere position (um)"},
        {"SD", "sphere-spacing error SD per ball-bar position (um)"},
        {"F", "flatness measurement error F per plate position (um)"}};
    for (const auto& [name, title] : figures) {
      const FigureSeries series = Series(result, name);
      if (!series.values.empty())
        write(std::string("figure_") + name + ".png", BarChart(series, title));
    }
    if (worst != nullptr) {
      write("residuals_worst_sphere.png",
            ResidualPicture(worst_xyz,
                            worst_valid,
                            worst_copy.position,
                            worst_copy.measured,
                            options.figures,
                            "worst sphere: " + worst_copy.position.Label() + ", P_S " +
                                Fixed(worst_copy.measured.size_mm * 1000.0, 2) + " um, P_F " +
                                Fixed(worst_copy.measured.form_mm * 1000.0, 2) + " um"));
    }
  }
  report["pictures"] = pictures;
  report["brief"] = result.BriefReport();
  if (part3) {
    report["part3"] = part3->ToJson();
    report["part3"]["views_per_position"] = job.merged_views;
    report["part3"]["merge"] =
        "merge/ TSDF (MergeTsdf, automatic voxel and truncation), known poses";
    report["brief"] = report["brief"].get<std::string>() + part3->BriefReport();
  }
  jobs_internal::WriteReport(report, job.output / "acceptance.json");
  std::ofstream html(job.output / "acceptance.html");
  html << Html(result, report, pictures);
  if (!html) FRINGE_THROW(IoError) << (job.output / "acceptance.html").string() << ": cannot write";
  return report;
}

std::string SummarizeAcceptance(const nlohmann::json& report) {
  return report.value("brief", std::string());
}

}  // namespace fringe
