// CalibrationReport serialisation and residual maps.
#include "fringe/calib/calibrate.h"
#include "fringe/core/error.h"
#include "fringe/io/json_util.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <sstream>

namespace fringe {
namespace {

nlohmann::ordered_json Num(double x) {
  return std::isfinite(x) ? nlohmann::ordered_json(x) : nlohmann::ordered_json(nullptr);
}

nlohmann::ordered_json DeviceJson(const DeviceReport& d) {
  static const char* kNames[] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
  nlohmann::ordered_json j;
  j["zhang_rms_px"] = Num(d.rms_px);
  j["rms_px"] = Num(d.stereo_rms_px);
  nlohmann::ordered_json s;
  for (size_t k = 0; k < d.std_intrinsics.size() && k < 9; ++k)
    s[kNames[k]] = Num(d.std_intrinsics[k]);
  j["std"] = s;
  return j;
}

bool DrawResiduals(
    const DeviceReport& d, int width, int height, double gain, const std::filesystem::path& path) {
  const double scale = std::min(1.0, 1024.0 / std::max(width, height));
  cv::Mat canvas(static_cast<int>(std::lround(height * scale)),
                 static_cast<int>(std::lround(width * scale)),
                 CV_8UC3,
                 cv::Scalar(255, 255, 255));
  cv::rectangle(
      canvas, cv::Point(0, 0), cv::Point(canvas.cols - 1, canvas.rows - 1), cv::Scalar(0, 0, 0));
  for (size_t v = 0; v < d.points.size(); ++v) {
    cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(static_cast<int>(v * 37 % 180), 220, 200));
    cv::Mat bgr;
    cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
    const cv::Vec3b c = bgr.at<cv::Vec3b>(0, 0);
    const cv::Scalar colour(c[0], c[1], c[2]);
    for (size_t k = 0; k < d.points[v].size(); ++k) {
      const cv::Point2f p = d.points[v][k] * scale;
      const cv::Point2f q = p + d.residuals[v][k] * (gain * scale);
      cv::circle(canvas, p, 1, colour, cv::FILLED, cv::LINE_AA);
      cv::line(canvas, p, q, colour, 1, cv::LINE_AA);
    }
  }
  std::ostringstream s;
  s << d.name << ": residuals x" << gain << ", RMS " << d.stereo_rms_px << " px";
  cv::putText(canvas,
              s.str(),
              cv::Point(8, 20),
              cv::FONT_HERSHEY_SIMPLEX,
              0.5,
              cv::Scalar(0, 0, 0),
              1,
              cv::LINE_AA);
  return cv::imwrite(path.string(), canvas);
}

}  // namespace

nlohmann::ordered_json CalibrationReport::ToJson() const {
  nlohmann::ordered_json j;
  j["format"] = "fringe-calibration-report/1";
  j["verdict"] = verdict;
  j["reasons"] = reasons;
  j["camera"] = DeviceJson(camera);
  j["projector"] = DeviceJson(projector);
  j["stereo_rms_px"] = Num(stereo_rms_px);
  j["baseline_mm"] = Num(baseline_mm);
  j["baseline_std_mm"] = Num(baseline_std_mm);
  j["tilt_spread_deg"] = Num(tilt_spread_deg);
  nlohmann::ordered_json views_json = nlohmann::ordered_json::array();
  for (const ViewReport& v : views) {
    nlohmann::ordered_json o;
    o["name"] = v.name;
    o["corners_found"] = v.corners_found;
    o["used"] = v.used;
    o["reason"] = v.reason;
    o["camera_features"] = v.camera_features;
    o["projector_features"] = v.projector_features;
    o["camera_rms_px"] = Num(v.camera_rms_px);
    o["projector_rms_px"] = Num(v.projector_rms_px);
    o["tilt_deg"] = Num(v.tilt_deg);
    views_json.push_back(o);
  }
  j["views"] = views_json;
  nlohmann::ordered_json shifts = nlohmann::ordered_json::array();
  for (size_t g = 0; g < phase_shifts.size(); ++g) {
    nlohmann::ordered_json o;
    o["group"] = phase_shifts[g].first;
    o["nominal_rad"] = nominal_shifts[g].second;
    o["estimated_rad"] = phase_shifts[g].second;
    shifts.push_back(o);
  }
  j["phase_shifts"] = shifts;
  return j;
}

std::string CalibrationReport::BriefReport() const {
  std::ostringstream s;
  s << "calibration: " << verdict << "\n";
  int used = 0;
  for (const auto& v : views) used += v.used ? 1 : 0;
  s << "  views used " << used << " of " << views.size() << "\n";
  s << "  RMS camera " << camera.stereo_rms_px << " px, projector " << projector.stereo_rms_px
    << " px, stereo " << stereo_rms_px << " px\n";
  s << "  baseline " << baseline_mm << " mm (sigma " << baseline_std_mm << " mm), tilt spread "
    << tilt_spread_deg << " deg\n";
  for (const auto& v : views) {
    if (!v.reason.empty()) s << "  " << v.name << ": " << v.reason << "\n";
  }
  for (const auto& r : reasons) s << "  " << r << "\n";
  return s.str();
}

void WriteCalibrationReport(const SystemCalibration& result,
                            const std::filesystem::path& json_path,
                            double gain) {
  nlohmann::ordered_json j = result.report.ToJson();
  const std::filesystem::path dir = json_path.parent_path();
  const std::string stem = json_path.stem().string();
  if (result.usable) {
    const std::filesystem::path cam = dir / (stem + "_camera.png");
    const std::filesystem::path proj = dir / (stem + "_projector.png");
    if (!DrawResiduals(result.report.camera,
                       result.calibration.camera.width,
                       result.calibration.camera.height,
                       gain,
                       cam)) {
      FRINGE_THROW(IoError) << cam.string() << ": cannot write image";
    }
    if (!DrawResiduals(result.report.projector,
                       result.calibration.projector.width,
                       result.calibration.projector.height,
                       gain,
                       proj)) {
      FRINGE_THROW(IoError) << proj.string() << ": cannot write image";
    }
    j["residual_maps"] = {cam.filename().string(), proj.filename().string()};
    j["residual_gain"] = gain;
  }
  io_internal::WriteJsonFile(j, json_path);
}

}  // namespace fringe
