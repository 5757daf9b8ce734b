#include "fringe/acceptance/figures.h"

#include "fringe/core/error.h"
#include "fringe/io/ground_truth.h"

#include <opencv2/core.hpp>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace fringe {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

nlohmann::json Number(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}

// Nominal sphere of the artefact each segmented point belongs to (0 or 1): the nearest centre.
int NearestSphere(const ArtefactPosition& position, const Eigen::Vector3d& p) {
  int best = 0;
  for (size_t i = 1; i < position.centers.size(); ++i) {
    if ((p - position.centers[i]).squaredNorm() < (p - position.centers[best]).squaredNorm()) {
      best = static_cast<int>(i);
    }
  }
  return best;
}

}  // namespace

bool FigureOptions::IsValid(std::string* why) const {
  if (!(sphere_search_factor > 1.0 && sphere_search_factor <= 3.0)) {
    return Fail(
        why, "sphere_search_factor must be in (1, 3], got " + std::to_string(sphere_search_factor));
  }
  if (!(std::isfinite(plane_search_mm) && plane_search_mm >= 0.0)) {
    return Fail(why,
                "plane_search_mm must be finite and >= 0, got " + std::to_string(plane_search_mm));
  }
  if (!(plane_edge_margin_fraction >= 0.0 && plane_edge_margin_fraction < 0.5)) {
    return Fail(why,
                "plane_edge_margin_fraction must be in [0, 0.5), got " +
                    std::to_string(plane_edge_margin_fraction));
  }
  return evaluation.IsValid(why);
}

double PositionFigures::Main(ArtefactKind kind) const {
  switch (kind) {
    case ArtefactKind::kSphere:
      return size_mm;
    case ArtefactKind::kBallBar:
      return spacing_mm;
    case ArtefactKind::kPlane:
      return flatness_mm;
  }
  return kNaN;
}

nlohmann::json PositionFigures::ToJson() const {
  nlohmann::json j = {{"points", points},
                      {"P_F_mm", Number(form_mm)},
                      {"P_S_mm", Number(size_mm)},
                      {"SD_mm", Number(spacing_mm)},
                      {"F_mm", Number(flatness_mm)},
                      {"sigma_mm", Number(sigma_mm)},
                      {"fit_rms_mm", Number(fit_rms_mm)}};
  if (!fitted_centers.empty()) {
    nlohmann::json spheres = nlohmann::json::array();
    for (size_t i = 0; i < fitted_centers.size(); ++i) {
      const Eigen::Vector3d& c = fitted_centers[i];
      spheres.push_back({{"fitted_center_mm", {Number(c.x()), Number(c.y()), Number(c.z())}},
                         {"P_F_mm", Number(sphere_form_mm[i])},
                         {"P_S_mm", Number(sphere_size_mm[i])}});
    }
    j["spheres"] = std::move(spheres);
  }
  if (fitted_normal.allFinite()) {
    j["fitted_normal"] = {fitted_normal.x(), fitted_normal.y(), fitted_normal.z()};
  }
  return j;
}

std::vector<int> SegmentArtefact(const ArtefactPosition& position,
                                 std::span<const Eigen::Vector3d> points,
                                 const FigureOptions& options) {
  std::vector<int> indices;
  if (position.kind == ArtefactKind::kPlane) {
    const Eigen::Vector3d& c = position.centers[0];
    const Eigen::Vector3d u = position.length_axis;
    const Eigen::Vector3d w = position.normal.cross(u).normalized();
    const double slab =
        options.plane_search_mm > 0.0 ? options.plane_search_mm : 0.02 * position.length_mm;
    const double margin = options.plane_edge_margin_fraction * position.width_mm;
    const double half_u = 0.5 * position.length_mm - margin;
    const double half_w = 0.5 * position.width_mm - margin;
    for (size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector3d d = points[i] - c;
      if (!d.allFinite()) continue;
      if (std::abs(d.dot(position.normal)) <= slab && std::abs(d.dot(u)) <= half_u &&
          std::abs(d.dot(w)) <= half_w) {
        indices.push_back(static_cast<int>(i));
      }
    }
    return indices;
  }
  const double search = options.sphere_search_factor * 0.5 * position.diameter_mm;
  for (size_t i = 0; i < points.size(); ++i) {
    if (!points[i].allFinite()) continue;
    const int s = NearestSphere(position, points[i]);
    if ((points[i] - position.centers[s]).norm() <= search) indices.push_back(static_cast<int>(i));
  }
  return indices;
}

PositionFigures MeasureArtefact(const ArtefactPosition& position,
                                std::span<const Eigen::Vector3d> points,
                                const FigureOptions& options) {
  std::string why;
  if (!options.IsValid(&why))
    FRINGE_THROW(InvalidArgumentError) << "acceptance figures: FigureOptions: " << why;
  const std::vector<int> indices = SegmentArtefact(position, points, options);
  PositionFigures figures;
  figures.points = static_cast<int>(indices.size());

  // The calibrated artefact as the "truth" of Evaluate: the segmented points as a #P×1 map
  // whose object ids are the segmentation. Coordinates relative to the artefact's first
  // centre keep float32 (Evaluate's point type) at 1e-7 of the artefact's size.
  const Eigen::Vector3d origin = position.centers[0];
  const int n = figures.points;
  GroundTruth truth;
  cv::Mat_<cv::Vec3f> xyz(std::max(n, 1), 1, cv::Vec3f(NAN, NAN, NAN));
  truth.object_id = cv::Mat_<uint16_t>::zeros(xyz.size());
  truth.lit_visible = cv::Mat_<uint8_t>::ones(xyz.size());
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector3d p = points[static_cast<size_t>(indices[k])] - origin;
    xyz(k, 0) =
        cv::Vec3f(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
    truth.object_id(k, 0) =
        position.kind == ArtefactKind::kPlane
            ? 1
            : static_cast<uint16_t>(1 + NearestSphere(position, points[indices[k]]));
  }
  truth.xyz = xyz;
  if (position.kind == ArtefactKind::kPlane) {
    TruthObject plate;
    plate.name = "plate";
    plate.kind = "plane";
    plate.center = Eigen::Vector3d::Zero();
    plate.normal = position.normal;
    truth.objects.push_back(plate);
  } else {
    for (size_t i = 0; i < position.centers.size(); ++i) {
      TruthObject sphere;
      sphere.name = "sphere_" + std::to_string(i + 1);
      sphere.kind = "sphere";
      sphere.center = position.centers[i] - origin;
      sphere.radius = 0.5 * position.diameter_mm;
      truth.objects.push_back(sphere);
    }
  }
  if (n == 0) {
    if (position.kind != ArtefactKind::kPlane) {
      figures.fitted_centers.assign(position.centers.size(), Eigen::Vector3d::Constant(kNaN));
      figures.sphere_form_mm.assign(position.centers.size(), kNaN);
      figures.sphere_size_mm.assign(position.centers.size(), kNaN);
    }
    return figures;
  }
  const EvaluationReport report = Evaluate(xyz, {}, truth, {}, options.evaluation);

  if (position.kind == ArtefactKind::kPlane) {
    const ObjectFigures& plate = report.objects[0];
    figures.flatness_mm = plate.flatness_mm;
    figures.fit_rms_mm = plate.fit_rms_mm;
    figures.fitted_normal = plate.fitted_normal;
    return figures;
  }
  for (const ObjectFigures& sphere : report.objects) {
    figures.fitted_centers.push_back(sphere.fitted_center + origin);
    figures.sphere_form_mm.push_back(sphere.form_error_mm);
    figures.sphere_size_mm.push_back(sphere.size_error_mm);
    figures.fit_rms_mm = sphere.fit_rms_mm;
  }
  if (position.kind == ArtefactKind::kSphere) {
    figures.form_mm = report.objects[0].form_error_mm;
    figures.size_mm = report.objects[0].size_error_mm;
    figures.sigma_mm = report.objects[0].size_error_sigma_mm;
  } else if (!report.sphere_spacing_errors.empty()) {
    // Evaluate's nominal distance is that of the nominal centres, i.e. the calibrated length.
    figures.spacing_mm = report.sphere_spacing_errors[0].second;
    figures.sigma_mm = report.sphere_spacing_sigmas_mm[0];
  }
  return figures;
}

double MpeLimit::At(double length_mm) const {
  if (!Given()) return kNaN;
  return std::isinf(k) ? a_mm : a_mm + length_mm / k;
}

std::string MpeLimit::ToString() const {
  if (!Given()) return "-";
  char buffer[64];
  if (std::isinf(k)) {
    std::snprintf(buffer, sizeof(buffer), "%g", a_mm);
  } else {
    std::snprintf(buffer, sizeof(buffer), "%g + L/%g", a_mm, k);
  }
  return buffer;
}

nlohmann::json MpeLimit::ToJson() const {
  if (!Given()) return nullptr;
  if (std::isinf(k)) return a_mm;
  return {{"a", a_mm}, {"K", k}};
}

MpeLimit ParseMpeLimit(const std::string& text, const std::string& what) {
  std::string s;
  for (char c : text) {
    if (!std::isspace(static_cast<unsigned char>(c))) s += c;
  }
  const auto fail = [&]() {
    FRINGE_THROW(InvalidArgumentError)
        << what << ": expected A or A+L/K with A >= 0 and K > 0 (mm), got \"" << text << "\"";
  };
  const auto number = [&](const std::string& part) {
    char* end = nullptr;
    const double v = std::strtod(part.c_str(), &end);
    if (part.empty() || end != part.c_str() + part.size() || !std::isfinite(v)) fail();
    return v;
  };
  MpeLimit limit;
  const size_t plus = s.find("+L/");
  if (plus == std::string::npos) {
    limit.a_mm = number(s);
  } else {
    limit.a_mm = number(s.substr(0, plus));
    limit.k = number(s.substr(plus + 3));
  }
  if (!(limit.a_mm >= 0.0 && limit.k > 0.0)) fail();
  return limit;
}

MpeLimit MpeLimitFromJson(const nlohmann::json& json, const std::string& what) {
  MpeLimit limit;
  if (json.is_null()) return limit;
  if (json.is_number()) {
    limit.a_mm = json.get<double>();
  } else if (json.is_string()) {
    return ParseMpeLimit(json.get<std::string>(), what);
  } else if (json.is_object() && json.contains("a") && json["a"].is_number()) {
    limit.a_mm = json["a"].get<double>();
    if (json.contains("K")) {
      if (!(json["K"].is_number()))
        FRINGE_THROW(InvalidArgumentError) << what << ".K: expected a number";
      limit.k = json["K"].get<double>();
    }
  } else {
    FRINGE_THROW(InvalidArgumentError)
        << what << ": expected a number, \"A+L/K\" or {\"a\": A, \"K\": K} (mm)";
  }
  if (!(std::isfinite(limit.a_mm) && limit.a_mm >= 0.0 && limit.k > 0.0))
    FRINGE_THROW(InvalidArgumentError)
        << what << ": expected A >= 0 and K > 0 (mm), got a = " << limit.a_mm
        << ", K = " << limit.k;
  return limit;
}

bool MaximumPermissibleErrors::IsValid(std::string* why) const {
  const std::pair<const char*, const MpeLimit*> limits[] = {
      {"P_F", &form}, {"P_S", &size}, {"SD", &spacing}, {"F", &flatness}};
  for (const auto& [name, limit] : limits) {
    if (std::isnan(limit->a_mm)) continue;
    if (!(std::isfinite(limit->a_mm) && limit->a_mm >= 0.0)) {
      char buffer[96];
      std::snprintf(
          buffer, sizeof(buffer), "%s: a must be finite and >= 0 (got %g)", name, limit->a_mm);
      return Fail(why, buffer);
    }
    if (!(limit->k > 0.0)) {
      char buffer[96];
      std::snprintf(buffer, sizeof(buffer), "%s: K must be > 0 (got %g)", name, limit->k);
      return Fail(why, buffer);
    }
  }
  return true;
}

nlohmann::json MaximumPermissibleErrors::ToJson() const {
  return {{"P_F", form.ToJson()},
          {"P_S", size.ToJson()},
          {"SD", spacing.ToJson()},
          {"F", flatness.ToJson()}};
}

MaximumPermissibleErrors MaximumPermissibleErrors::FromJson(const nlohmann::json& json) {
  if (!json.is_object())
    FRINGE_THROW(InvalidArgumentError) << "mpe_mm: expected an object with P_F, P_S, SD, F";
  MaximumPermissibleErrors mpe;
  for (const auto& [key, value] : json.items()) {
    const std::string what = "mpe_mm." + key;
    if (key == "P_F") {
      mpe.form = MpeLimitFromJson(value, what);
    } else if (key == "P_S") {
      mpe.size = MpeLimitFromJson(value, what);
    } else if (key == "SD") {
      mpe.spacing = MpeLimitFromJson(value, what);
    } else if (key == "F") {
      mpe.flatness = MpeLimitFromJson(value, what);
    } else {
      FRINGE_THROW(InvalidArgumentError) << what << ": unknown key (expected P_F, P_S, SD or F)";
    }
  }
  return mpe;
}

Verdict Judge(double value, const MpeLimit& limit, double length_mm) {
  Verdict verdict;
  verdict.value = std::abs(value);
  verdict.given = limit.Given();
  verdict.limit_mm = limit.At(length_mm);
  verdict.pass = !verdict.given || (std::isfinite(value) && verdict.value <= verdict.limit_mm);
  return verdict;
}

}  // namespace fringe
