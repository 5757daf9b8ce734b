#include "fringe/eval/evaluate.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/eval/fit.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <sstream>

namespace fringe {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string SizeText(const cv::Size& size) {
  return std::to_string(size.width) + "x" + std::to_string(size.height);
}

// Checks the shapes and types shared by Evaluate and ErrorMap; messages name both sizes.
void CheckInputs(const char* function,
                 const cv::Mat& xyz,
                 const cv::Mat& valid,
                 const GroundTruth& truth,
                 const cv::Mat& predicted_sigma_mm) {
  FRINGE_CHECK(!xyz.empty()) << function << ": the reconstruction xyz map is empty";
  FRINGE_CHECK(xyz.type() == CV_32FC3)
      << function << ": xyz must be CV_32FC3 (mm), got " << cv::typeToString(xyz.type());
  const cv::Size size = xyz.size();
  FRINGE_CHECK(truth.xyz.size() == size)
      << function << ": reconstruction xyz is " << SizeText(size)
      << " (width x height) but truth.xyz is " << SizeText(truth.xyz.size());
  FRINGE_CHECK(truth.lit_visible.size() == size)
      << function << ": reconstruction xyz is " << SizeText(size)
      << " (width x height) but truth.lit_visible is " << SizeText(truth.lit_visible.size());
  if (!truth.objects.empty()) {
    FRINGE_CHECK(truth.object_id.size() == size)
        << function << ": reconstruction xyz is " << SizeText(size)
        << " (width x height) but truth.object_id is " << SizeText(truth.object_id.size())
        << " (needed for the " << truth.objects.size() << " truth objects)";
  }
  if (!valid.empty()) {
    FRINGE_CHECK(valid.type() == CV_8UC1)
        << function << ": valid must be CV_8UC1, got " << cv::typeToString(valid.type());
    FRINGE_CHECK(valid.size() == size)
        << function << ": reconstruction xyz is " << SizeText(size)
        << " (width x height) but valid is " << SizeText(valid.size());
  }
  if (!predicted_sigma_mm.empty()) {
    FRINGE_CHECK(predicted_sigma_mm.type() == CV_32FC1)
        << function << ": predicted_sigma_mm must be CV_32FC1, got "
        << cv::typeToString(predicted_sigma_mm.type());
    FRINGE_CHECK(predicted_sigma_mm.size() == size)
        << function << ": reconstruction xyz is " << SizeText(size)
        << " (width x height) but predicted_sigma_mm is " << SizeText(predicted_sigma_mm.size());
  }
}

inline bool IsFinite(const cv::Vec3f& p) {
  return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
}

inline double RangeOf(const cv::Vec3f& p) {
  const double x = p[0], y = p[1], z = p[2];
  return std::sqrt(x * x + y * y + z * z);
}

// Row pointers of the per-pixel inputs; `valid` null = every finite pixel is valid.
struct RowView {
  const cv::Vec3f* xyz;
  const uint8_t* valid;
  const cv::Vec3f* truth_xyz;
  const uint8_t* lit;

  bool ReconstructionValid(int x) const {
    return (valid == nullptr || valid[x] != 0) && IsFinite(xyz[x]);
  }
  bool TruthValid(int x) const { return lit[x] != 0 && IsFinite(truth_xyz[x]); }
  double Error(int x) const { return RangeOf(xyz[x]) - RangeOf(truth_xyz[x]); }
};

RowView Row(const cv::Mat& xyz, const cv::Mat& valid, const GroundTruth& truth, int y) {
  return RowView{xyz.ptr<cv::Vec3f>(y),
                 valid.empty() ? nullptr : valid.ptr<uint8_t>(y),
                 truth.xyz.ptr<cv::Vec3f>(y),
                 truth.lit_visible.ptr<uint8_t>(y)};
}

// Pixel counts and error sums of one image row.
struct Accumulator {
  long lit = 0;
  long reconstructed = 0;
  long spurious = 0;
  long gross = 0;
  long predicted = 0;
  double sum_e = 0.0;
  double sum_e2 = 0.0;
  double sum_abs = 0.0;
  double max_abs = 0.0;
  double sum_sigma2 = 0.0;
  double sum_e2_predicted = 0.0;

  void Add(const Accumulator& o) {
    lit += o.lit;
    reconstructed += o.reconstructed;
    spurious += o.spurious;
    gross += o.gross;
    predicted += o.predicted;
    sum_e += o.sum_e;
    sum_e2 += o.sum_e2;
    sum_abs += o.sum_abs;
    max_abs = std::max(max_abs, o.max_abs);
    sum_sigma2 += o.sum_sigma2;
    sum_e2_predicted += o.sum_e2_predicted;
  }
};

// The points kept after dropping floor(fraction·N) with the largest |residual|; all
// of them when that would leave fewer than `min_kept`.
std::vector<Eigen::Vector3d> DropLargest(const std::vector<Eigen::Vector3d>& points,
                                         const std::vector<double>& residuals,
                                         double fraction,
                                         size_t min_kept) {
  const size_t n = points.size();
  const size_t drop = static_cast<size_t>(std::floor(fraction * static_cast<double>(n)));
  if (drop == 0 || n - drop < min_kept) return points;
  const size_t keep = n - drop;
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), size_t{0});
  std::nth_element(
      order.begin(),
      order.begin() + static_cast<std::ptrdiff_t>(keep),
      order.end(),
      [&](size_t a, size_t b) { return std::abs(residuals[a]) < std::abs(residuals[b]); });
  std::vector<Eigen::Vector3d> kept(keep);
  for (size_t i = 0; i < keep; ++i) kept[i] = points[order[i]];
  return kept;
}

double Range(const std::vector<double>& values) {
  const auto [lo, hi] = std::minmax_element(values.begin(), values.end());
  return *hi - *lo;
}

void SphereFigures(const TruthObject& object,
                   const std::vector<Eigen::Vector3d>& points,
                   const EvaluationOptions& options,
                   ObjectFigures* figures) {
  figures->nominal_radius_mm = object.radius;
  if (points.size() < 4) return;
  try {
    const SphereFit first = FitSphere(points);
    std::vector<double> residuals(points.size());
    for (size_t i = 0; i < points.size(); ++i) {
      residuals[i] = (points[i] - first.center).norm() - first.radius;
    }
    const std::vector<Eigen::Vector3d> kept =
        DropLargest(points, residuals, options.form_drop_fraction, 4);
    const SphereFit fit = kept.size() == points.size() ? first : FitSphere(kept);
    residuals.resize(kept.size());
    for (size_t i = 0; i < kept.size(); ++i) {
      residuals[i] = (kept[i] - fit.center).norm() - fit.radius;
    }
    figures->fitted_radius_mm = fit.radius;
    figures->size_error_mm = 2.0 * (fit.radius - object.radius);
    figures->size_error_sigma_mm = 2.0 * fit.radius_sigma_mm();
    figures->center_covariance = fit.covariance.topLeftCorner<3, 3>();
    figures->form_error_mm = Range(residuals);
    figures->fitted_center = fit.center;
    figures->center_error_mm = (fit.center - object.center).norm();
    figures->fit_converged = fit.converged;
    figures->fit_rms_mm = fit.rms_mm;
    figures->fit_points = fit.points;
  } catch (const InvalidArgumentError&) {
    // Degenerate points (coplanar): the figures stay NaN.
  }
}

void PlaneFigures(const TruthObject& object,
                  const std::vector<Eigen::Vector3d>& points,
                  const EvaluationOptions& options,
                  ObjectFigures* figures) {
  if (points.size() < 3) return;
  try {
    const PlaneFit first = FitPlane(points);
    std::vector<double> residuals(points.size());
    for (size_t i = 0; i < points.size(); ++i) {
      residuals[i] = first.normal.dot(points[i] - first.point);
    }
    const std::vector<Eigen::Vector3d> kept =
        DropLargest(points, residuals, options.form_drop_fraction, 3);
    const PlaneFit fit = kept.size() == points.size() ? first : FitPlane(kept);
    residuals.resize(kept.size());
    for (size_t i = 0; i < kept.size(); ++i) residuals[i] = fit.normal.dot(kept[i] - fit.point);
    figures->flatness_mm = Range(residuals);
    figures->fitted_normal = fit.normal;
    if (object.normal.norm() > 0.0) {
      const Eigen::Vector3d nominal = object.normal.normalized();
      figures->normal_error_rad =
          std::atan2(fit.normal.cross(nominal).norm(), std::abs(fit.normal.dot(nominal)));
    }
    figures->fit_rms_mm = fit.rms_mm;
    figures->fit_points = fit.points;
  } catch (const InvalidArgumentError&) {
    // Degenerate points (collinear): the figures stay NaN.
  }
}

nlohmann::json Number(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}

nlohmann::json Vector(const Eigen::Vector3d& v) {
  return nlohmann::json::array({Number(v.x()), Number(v.y()), Number(v.z())});
}

// A figure for the terminal: 4 significant digits, "n/a" for NaN.
std::string Text(double value) {
  if (!std::isfinite(value)) return "n/a";
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.4g", value);
  return buffer;
}

}  // namespace

bool EvaluationOptions::IsValid(std::string* why) const {
  if (!(std::isfinite(gross_outlier_mm) && gross_outlier_mm > 0.0)) {
    return Fail(why,
                "gross_outlier_mm must be finite and > 0, got " + std::to_string(gross_outlier_mm));
  }
  if (!(form_drop_fraction >= 0.0 && form_drop_fraction < 0.5)) {
    return Fail(
        why, "form_drop_fraction must be in [0, 0.5), got " + std::to_string(form_drop_fraction));
  }
  return true;
}

EvaluationReport Evaluate(const cv::Mat& xyz,
                          const cv::Mat& valid,
                          const GroundTruth& truth,
                          const cv::Mat& predicted_sigma_mm,
                          const EvaluationOptions& options) {
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "Evaluate: EvaluationOptions: " << why;
  CheckInputs("Evaluate", xyz, valid, truth, predicted_sigma_mm);

  const int rows = xyz.rows;
  const int cols = xyz.cols;
  const double gross_mm = options.gross_outlier_mm;
  std::vector<Accumulator> row_sums(static_cast<size_t>(rows));
  ParallelForRows(rows, [&](int row_begin, int row_end) {
    for (int y = row_begin; y < row_end; ++y) {
      const RowView row = Row(xyz, valid, truth, y);
      const float* sigma = predicted_sigma_mm.empty() ? nullptr : predicted_sigma_mm.ptr<float>(y);
      Accumulator a;
      for (int x = 0; x < cols; ++x) {
        const bool truth_valid = row.TruthValid(x);
        a.lit += truth_valid;
        if (!row.ReconstructionValid(x)) continue;
        if (!truth_valid) {
          ++a.spurious;
          continue;
        }
        ++a.reconstructed;
        const double e = row.Error(x);
        const double abs_e = std::abs(e);
        a.sum_e += e;
        a.sum_e2 += e * e;
        a.sum_abs += abs_e;
        a.max_abs = std::max(a.max_abs, abs_e);
        a.gross += abs_e > gross_mm;
        if (sigma != nullptr && std::isfinite(sigma[x])) {
          const double s = sigma[x];
          ++a.predicted;
          a.sum_sigma2 += s * s;
          a.sum_e2_predicted += e * e;
        }
      }
      row_sums[static_cast<size_t>(y)] = a;
    }
  });
  Accumulator total;
  for (const Accumulator& a : row_sums) total.Add(a);  // fixed order: deterministic sums

  EvaluationReport report;
  report.lit_visible_pixels = total.lit;
  report.reconstructed_pixels = total.reconstructed;
  report.spurious_pixels = total.spurious;
  if (total.lit > 0) {
    report.completeness = static_cast<double>(total.reconstructed) / static_cast<double>(total.lit);
  }
  if (total.reconstructed > 0) {
    const double n = static_cast<double>(total.reconstructed);
    report.rms_mm = std::sqrt(total.sum_e2 / n);
    report.bias_mm = total.sum_e / n;
    report.mean_abs_mm = total.sum_abs / n;
    report.max_abs_mm = total.max_abs;
  }
  report.gross_outlier_threshold_mm = gross_mm;
  report.gross_outliers = total.gross + total.spurious;
  if (total.reconstructed + total.spurious > 0) {
    report.gross_outlier_fraction = static_cast<double>(report.gross_outliers) /
                                    static_cast<double>(total.reconstructed + total.spurious);
  }
  report.predicted_pixels = total.predicted;
  if (total.predicted > 0) {
    const double n = static_cast<double>(total.predicted);
    report.predicted_rms_mm = std::sqrt(total.sum_sigma2 / n);
    report.rms_over_predicted = std::sqrt(total.sum_e2_predicted / n) / report.predicted_rms_mm;
  }

  // Per-object points (one serial pass; object ids beyond the object list are ignored).
  const size_t object_count = truth.objects.size();
  if (object_count > 0) {
    std::vector<std::vector<Eigen::Vector3d>> object_points(object_count);
    std::vector<double> object_sum_e2(object_count, 0.0);
    std::vector<long> object_compared(object_count, 0);
    for (int y = 0; y < rows; ++y) {
      const RowView row = Row(xyz, valid, truth, y);
      const uint16_t* id = truth.object_id.ptr<uint16_t>(y);
      for (int x = 0; x < cols; ++x) {
        if (id[x] == 0 || id[x] > object_count || !row.ReconstructionValid(x)) continue;
        const size_t i = id[x] - 1u;
        const cv::Vec3f& p = row.xyz[x];
        object_points[i].emplace_back(p[0], p[1], p[2]);
        if (row.TruthValid(x)) {
          const double e = row.Error(x);
          object_sum_e2[i] += e * e;
          ++object_compared[i];
        }
      }
    }
    report.objects.resize(object_count);
    for (size_t i = 0; i < object_count; ++i) {
      const TruthObject& object = truth.objects[i];
      ObjectFigures& figures = report.objects[i];
      figures.name = object.name;
      figures.kind = object.kind;
      figures.points = static_cast<int>(object_points[i].size());
      if (object_compared[i] > 0) {
        figures.rms_mm = std::sqrt(object_sum_e2[i] / static_cast<double>(object_compared[i]));
      }
      if (object.kind == "sphere") {
        SphereFigures(object, object_points[i], options, &figures);
      } else if (object.kind == "plane") {
        PlaneFigures(object, object_points[i], options, &figures);
      }
    }
    for (size_t i = 0; i < object_count; ++i) {
      if (truth.objects[i].kind != "sphere") continue;
      for (size_t j = i + 1; j < object_count; ++j) {
        if (truth.objects[j].kind != "sphere") continue;
        const double nominal = (truth.objects[i].center - truth.objects[j].center).norm();
        const double fitted =
            (report.objects[i].fitted_center - report.objects[j].fitted_center).norm();
        report.sphere_spacing_errors.emplace_back(
            truth.objects[i].name + "-" + truth.objects[j].name,
            std::isfinite(fitted) ? fitted - nominal : kNaN);
        const Eigen::Vector3d u =
            (report.objects[i].fitted_center - report.objects[j].fitted_center).normalized();
        const double variance =
            u.dot((report.objects[i].center_covariance + report.objects[j].center_covariance) * u);
        report.sphere_spacing_sigmas_mm.push_back(
            std::isfinite(fitted) && variance >= 0.0 ? std::sqrt(variance) : kNaN);
      }
    }
  }
  return report;
}

cv::Mat_<float> ErrorMap(const cv::Mat& xyz, const cv::Mat& valid, const GroundTruth& truth) {
  CheckInputs("ErrorMap", xyz, valid, truth, cv::Mat());
  cv::Mat_<float> error(xyz.rows, xyz.cols);
  const int cols = xyz.cols;
  ParallelForRows(xyz.rows, [&](int row_begin, int row_end) {
    for (int y = row_begin; y < row_end; ++y) {
      const RowView row = Row(xyz, valid, truth, y);
      float* out = error.ptr<float>(y);
      for (int x = 0; x < cols; ++x) {
        out[x] = row.ReconstructionValid(x) && row.TruthValid(x)
                     ? static_cast<float>(row.Error(x))
                     : std::numeric_limits<float>::quiet_NaN();
      }
    }
  });
  return error;
}

cv::Mat_<cv::Vec3f> OrganizeCloud(std::span<const cv::Vec3f> points, const PinholeModel& camera) {
  std::string why;
  FRINGE_CHECK(camera.IsValid(&why)) << "OrganizeCloud: camera: " << why;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cv::Mat_<cv::Vec3f> organized(camera.height, camera.width, cv::Vec3f(nan, nan, nan));
  cv::Mat_<double> best_range2(
      camera.height, camera.width, std::numeric_limits<double>::infinity());
  for (const cv::Vec3f& p : points) {
    if (!IsFinite(p) || !(p[2] > 0.0f)) continue;
    const Eigen::Vector3d point(p[0], p[1], p[2]);
    const Eigen::Vector2d pixel = camera.Project(point);
    const double u = std::floor(pixel.x() + 0.5);
    const double v = std::floor(pixel.y() + 0.5);
    if (!(u >= 0.0 && u < camera.width && v >= 0.0 && v < camera.height)) continue;
    const int x = static_cast<int>(u);
    const int y = static_cast<int>(v);
    const double range2 = point.squaredNorm();
    if (range2 < best_range2(y, x)) {
      best_range2(y, x) = range2;
      organized(y, x) = p;
    }
  }
  return organized;
}

nlohmann::json EvaluationReport::ToJson() const {
  nlohmann::json j;
  j["format"] = "fringe-evaluation/1";
  j["lit_visible_pixels"] = lit_visible_pixels;
  j["reconstructed_pixels"] = reconstructed_pixels;
  j["spurious_pixels"] = spurious_pixels;
  j["completeness"] = Number(completeness);
  j["rms_mm"] = Number(rms_mm);
  j["bias_mm"] = Number(bias_mm);
  j["mean_abs_mm"] = Number(mean_abs_mm);
  j["max_abs_mm"] = Number(max_abs_mm);
  j["gross_outlier_threshold_mm"] = Number(gross_outlier_threshold_mm);
  j["gross_outliers"] = gross_outliers;
  j["gross_outlier_fraction"] = Number(gross_outlier_fraction);
  j["predicted_pixels"] = predicted_pixels;
  j["predicted_rms_mm"] = Number(predicted_rms_mm);
  j["rms_over_predicted"] = Number(rms_over_predicted);
  nlohmann::json objects_json = nlohmann::json::array();
  for (const ObjectFigures& o : objects) {
    nlohmann::json oj;
    oj["name"] = o.name;
    oj["kind"] = o.kind;
    oj["points"] = o.points;
    oj["rms_mm"] = Number(o.rms_mm);
    if (o.kind == "sphere") {
      oj["nominal_radius_mm"] = Number(o.nominal_radius_mm);
      oj["fitted_radius_mm"] = Number(o.fitted_radius_mm);
      oj["size_error_mm"] = Number(o.size_error_mm);
      oj["size_error_sigma_mm"] = Number(o.size_error_sigma_mm);
      oj["form_error_mm"] = Number(o.form_error_mm);
      oj["fitted_center_mm"] = Vector(o.fitted_center);
      oj["center_error_mm"] = Number(o.center_error_mm);
      oj["fit_converged"] = o.fit_converged;
    }
    if (o.kind == "plane") {
      oj["flatness_mm"] = Number(o.flatness_mm);
      oj["fitted_normal"] = Vector(o.fitted_normal);
      oj["normal_error_rad"] = Number(o.normal_error_rad);
    }
    if (o.kind == "sphere" || o.kind == "plane") {
      oj["fit_rms_mm"] = Number(o.fit_rms_mm);
      oj["fit_points"] = o.fit_points;
    }
    objects_json.push_back(std::move(oj));
  }
  j["objects"] = std::move(objects_json);
  nlohmann::json spacing = nlohmann::json::array();
  for (size_t i = 0; i < sphere_spacing_errors.size(); ++i) {
    const auto& [pair, error_mm] = sphere_spacing_errors[i];
    const double sigma = i < sphere_spacing_sigmas_mm.size() ? sphere_spacing_sigmas_mm[i] : kNaN;
    spacing.push_back(
        {{"pair", pair}, {"error_mm", Number(error_mm)}, {"sigma_mm", Number(sigma)}});
  }
  j["sphere_spacing_errors"] = std::move(spacing);
  return j;
}

std::string EvaluationReport::BriefReport() const {
  std::ostringstream s;
  s << "completeness " << Text(100.0 * completeness) << " % (" << reconstructed_pixels << " of "
    << lit_visible_pixels << " lit visible pixels), " << spurious_pixels << " spurious pixels\n";
  s << "along-ray error: rms_mm " << Text(rms_mm) << ", bias_mm " << Text(bias_mm)
    << ", mean_abs_mm " << Text(mean_abs_mm) << ", max_abs_mm " << Text(max_abs_mm) << "\n";
  s << "gross outliers (> " << Text(gross_outlier_threshold_mm)
    << " mm, spurious included): " << gross_outliers << " (fraction "
    << Text(gross_outlier_fraction) << ")\n";
  if (predicted_pixels > 0) {
    s << "predicted_rms_mm " << Text(predicted_rms_mm) << ", rms_over_predicted "
      << Text(rms_over_predicted) << "\n";
  }
  for (const ObjectFigures& o : objects) {
    s << o.name << " (" << o.kind << ", " << o.points << " points): rms_mm " << Text(o.rms_mm);
    if (o.kind == "sphere") {
      s << ", P_S size_error_mm " << Text(o.size_error_mm) << " (sigma "
        << Text(o.size_error_sigma_mm) << "), P_F form_error_mm " << Text(o.form_error_mm)
        << ", center_error_mm " << Text(o.center_error_mm);
    } else if (o.kind == "plane") {
      s << ", F flatness_mm " << Text(o.flatness_mm);
    }
    s << "\n";
  }
  for (size_t i = 0; i < sphere_spacing_errors.size(); ++i) {
    const auto& [pair, error_mm] = sphere_spacing_errors[i];
    s << "sphere spacing " << pair << ": error_mm " << Text(error_mm);
    if (i < sphere_spacing_sigmas_mm.size()) {
      s << " (sigma " << Text(sphere_spacing_sigmas_mm[i]) << ")";
    }
    s << "\n";
  }
  return s.str();
}

}  // namespace fringe
