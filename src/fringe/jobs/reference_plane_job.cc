#include "fringe/jobs/reference_plane_job.h"

#include "fringe/core/error.h"
#include "fringe/core/names.h"
#include "fringe/core/parallel.h"
#include "fringe/decode/decoder.h"
#include "fringe/geometry/normals.h"
#include "fringe/geometry/triangulation.h"
#include "fringe/io/file_util.h"
#include "fringe/io/ply.h"
#include "fringe/io/scan.h"
#include "fringe/jobs/jobs_internal.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

namespace fringe {
namespace fs = std::filesystem;
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

fs::path Resolve(const fs::path& file, const fs::path& manifest) {
  return file.is_absolute() ? file : manifest.parent_path() / file;
}

// RMS and max |a - b| over the pixels where both are finite.
struct Residual {
  double rms = NAN, max_abs = NAN;
  long pixels = 0;
};
Residual Compare(const cv::Mat_<float>& a, double b) {
  Residual r;
  double s = 0, m = 0;
  for (int y = 0; y < a.rows; ++y) {
    for (int x = 0; x < a.cols; ++x) {
      const double d = a(y, x) - b;
      if (!std::isfinite(d)) continue;
      s += d * d;
      m = std::max(m, std::abs(d));
      ++r.pixels;
    }
  }
  if (r.pixels > 0) {
    r.rms = std::sqrt(s / r.pixels);
    r.max_abs = m;
  }
  return r;
}
Residual Compare(const cv::Mat_<float>& a, const cv::Mat_<float>& b) {
  cv::Mat_<float> d = a - b;
  return Compare(d, 0.0);
}

// Height of every pixel from ΔΦ (NaN where invalid) with the system's method.
cv::Mat_<float> Sensitivity(const ReferencePlaneSystem& sys, const cv::Mat_<cv::Vec2f>& q);

cv::Mat_<float> ModelHeight(const ReferencePlaneSystem& sys,
                            const cv::Mat_<cv::Vec2f>& q,
                            const cv::Mat_<float>& dphi,
                            const cv::Mat_<uint8_t>& valid) {
  switch (sys.method) {
    case PhaseHeightMethod::kGeometry:
      return HeightFromPhase(sys.geometry, dphi, valid, sys.height_model).height;
    case PhaseHeightMethod::kPerPixel:
      return ApplyPhaseHeight(sys.maps, dphi);
    case PhaseHeightMethod::kInclinedPlane:
      return ApplyInclinedPlane(sys.inclined, dphi, q);
  }
  return {};
}

// Height by the model, NaN where the sensitivity is below the calibration's minimum.
cv::Mat_<float> HeightOf(const ReferencePlaneSystem& sys,
                         const cv::Mat_<cv::Vec2f>& q,
                         const cv::Mat_<float>& dphi,
                         const cv::Mat_<uint8_t>& valid) {
  cv::Mat_<float> h = ModelHeight(sys, q, dphi, valid);
  if (sys.min_sensitivity_rad_per_mm > 0) {
    const cv::Mat_<float> s = Sensitivity(sys, q);
    for (int y = 0; y < h.rows; ++y)
      for (int x = 0; x < h.cols; ++x)
        if (!(s(y, x) >= sys.min_sensitivity_rad_per_mm)) h(y, x) = kNaN;
  }
  return h;
}

// |dΔΦ/dh| of every pixel at the reference plane, rad/mm (NaN where the model has none).
cv::Mat_<float> Sensitivity(const ReferencePlaneSystem& sys, const cv::Mat_<cv::Vec2f>& q) {
  cv::Mat_<float> s(q.size(), kNaN);
  if (sys.method == PhaseHeightMethod::kGeometry) {
    // Numerically: the height of a small ΔΦ.
    constexpr float kStep = 1e-2f;
    const cv::Mat_<float> h = HeightFromPhase(sys.geometry,
                                              cv::Mat_<float>(q.size(), kStep),
                                              cv::Mat_<uint8_t>(q.size(), uint8_t{1}),
                                              sys.height_model)
                                  .height;
    for (int y = 0; y < s.rows; ++y)
      for (int x = 0; x < s.cols; ++x) s(y, x) = std::abs(kStep / h(y, x));
    return s;
  }
  for (int y = 0; y < s.rows; ++y) {
    for (int x = 0; x < s.cols; ++x) {
      if (sys.method == PhaseHeightMethod::kPerPixel) {
        s(y, x) = 1.0f / std::abs(sys.maps.b(y, x));  // dh/dΔΦ at ΔΦ = 0 is b
      } else {
        const cv::Vec2f qq = q(y, x);
        const Eigen::Vector4d& p = sys.inclined.p;
        s(y, x) = static_cast<float>(std::abs(p(0) + p(1) * qq[0] + p(2) * qq[1]));
      }
    }
  }
  return s;
}

double Median(const cv::Mat_<float>& m) {
  std::vector<float> v;
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x)
      if (std::isfinite(m(y, x))) v.push_back(m(y, x));
  if (v.empty()) return NAN;
  auto mid = v.begin() + v.size() / 2;
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// ΔΦ = Φ - Φ_ref, NaN where either is invalid.
cv::Mat_<float> Subtract(const cv::Mat_<float>& phase, const cv::Mat_<float>& reference) {
  return RemoveCarrier(phase, CarrierRemoval::kReferenceSubtraction, reference);
}

// Carrier removal by a fit over the pixels of the bare reference plane, found robustly: fit
// over every valid pixel, keep those within 3 robust σ (1.4826·MAD) of the fit's median,
// refit; three rounds. The object (raised off the plane) drops out of the fit.
cv::Mat_<float> RobustFitCarrier(const cv::Mat_<float>& phase,
                                 CarrierRemoval method,
                                 const cv::Mat_<uint8_t>& valid) {
  cv::Mat_<uint8_t> mask = valid.clone();
  cv::Mat_<float> dphi;
  for (int round = 0; round < 4; ++round) {
    dphi = RemoveCarrier(phase, method, {}, mask);
    if (round == 3) break;
    std::vector<float> values;
    for (int y = 0; y < dphi.rows; ++y) {
      for (int x = 0; x < dphi.cols; ++x) {
        if (mask(y, x) && std::isfinite(dphi(y, x))) values.push_back(dphi(y, x));
      }
    }
    if (values.size() < 100) break;
    auto mid = values.begin() + values.size() / 2;
    std::nth_element(values.begin(), mid, values.end());
    const float median = *mid;
    for (float& v : values) v = std::abs(v - median);
    std::nth_element(values.begin(), mid, values.end());
    // Floor: the phase noise of a good scan is ~1 mrad; never cut tighter than 5 mrad.
    const float limit = std::max(3.0f * 1.4826f * *mid, 5e-3f);
    long kept = 0;
    for (int y = 0; y < dphi.rows; ++y) {
      for (int x = 0; x < dphi.cols; ++x) {
        const bool keep = valid(y, x) && std::abs(dphi(y, x) - median) <= limit;
        mask(y, x) = keep ? 1 : 0;
        kept += keep;
      }
    }
    FRINGE_CHECK(kept >= 100) << "carrier " << ToString(method)
                              << ": fewer than 100 pixels of bare reference plane found";
  }
  return dphi;
}

}  // namespace

AxisPhase DecodeScanPhase(const fs::path& manifest_path,
                          const cv::Size& camera_size,
                          Axis axis,
                          const DecodeOptions& options,
                          const ProgressCallback& progress) {
  const ScanManifest manifest = ReadScanManifest(manifest_path);
  std::vector<cv::Mat> images;
  std::vector<PatternSpec> patterns;
  AxisPhase out;
  out.images = static_cast<int>(manifest.images.size());
  for (size_t i = 0; i < manifest.images.size(); ++i) {
    const ScanImage& entry = manifest.images[i];
    // The images of the fringe-coding axis (sinusoids, Gray code, marker) and the flats.
    const bool flat = entry.pattern.kind == PatternKind::kFlat;
    const bool sinusoid =
        entry.pattern.kind == PatternKind::kSinusoid && entry.pattern.axis == axis;
    if (!flat && entry.pattern.axis != axis) continue;
    const fs::path file = Resolve(entry.file, manifest_path);
    cv::Mat image = ReadCameraImage(file);
    if (image.size() != camera_size) {
      FRINGE_THROW(FormatError) << manifest_path.string() << ": images[" << i << "] ("
                                << file.string() << ") is " << image.cols << "x" << image.rows
                                << ", expected the calibration's camera size " << camera_size.width
                                << "x" << camera_size.height;
    }
    if (!images.empty() && image.depth() != images.front().depth()) {
      FRINGE_THROW(FormatError) << manifest_path.string() << ": images[" << i << "] ("
                                << file.string() << ") differs in bit depth from the first";
    }
    if (sinusoid) out.periods = std::max(out.periods, entry.pattern.periods);
    images.push_back(std::move(image));
    patterns.push_back(entry.pattern);
    if (progress) progress("load images", static_cast<double>(i + 1) / manifest.images.size());
  }
  FRINGE_CHECK_AS(FormatError, out.periods > 0)
      << manifest_path.string() << ": no sinusoid along " << ToString(axis)
      << " (reference-plane scans need fringes along the fringe-coding axis)";
  out.bit_depth = images.front().depth() == CV_16U ? 16 : 8;
  const int white = BrightestFlatImage(patterns);
  if (white >= 0) out.texture = images[white];
  DecodedScan decoded;
  try {
    // The phase alone: no projector size (a scan with a marker line is refused, naming it).
    decoded = DecodeAbsolutePhase(images, patterns, cv::Size(0, 0), options);
  } catch (const Error& e) {
    FRINGE_THROW(FormatError) << manifest_path.string() << ": " << e.what();
  }
  out.periods = decoded.absolute.periods;
  const cv::Mat_<float>& phase = decoded.absolute.phase;  // NaN where invalid
  const cv::Mat_<float>& c = phase;
  // A last guard against a fringe order off by one (a height error of a whole fringe) that
  // the decoder's order checks let through: keep a pixel only when at least half of its
  // valid 8-neighbours (and at least two) agree with it to within π.
  out.phase = cv::Mat_<float>(c.size(), kNaN);
  out.valid = cv::Mat_<uint8_t>(c.size(), uint8_t{0});
  ParallelForRows(c.rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      for (int x = 0; x < c.cols; ++x) {
        const float p = phase(y, x);
        if (!std::isfinite(p)) continue;
        int valid = 0, agree = 0;
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dx = -1; dx <= 1; ++dx) {
            if ((dx == 0 && dy == 0) || y + dy < 0 || y + dy >= c.rows || x + dx < 0 ||
                x + dx >= c.cols) {
              continue;
            }
            const float q = phase(y + dy, x + dx);
            if (!std::isfinite(q)) continue;
            ++valid;
            agree += std::abs(q - p) < static_cast<float>(M_PI) ? 1 : 0;
          }
        }
        if (agree >= 2 && 2 * agree >= valid) {
          out.phase(y, x) = p;
          out.valid(y, x) = 1;
        }
      }
    }
  });
  return out;
}

namespace {

constexpr NamedValue<PhaseHeightFit> kPhaseHeightFitNames[] = {
    {PhaseHeightFit::kLinear, "linear"},
    {PhaseHeightFit::kQuadratic, "quadratic"},
    {PhaseHeightFit::kInclined, "inclined"},
    {PhaseHeightFit::kInclinedQuadratic, "inclined-quadratic"},
    {PhaseHeightFit::kGeometry, "geometry"}};

}  // namespace

const char* ToString(PhaseHeightFit fit) { return NameOf(kPhaseHeightFitNames, fit); }

PhaseHeightFit ParsePhaseHeightFit(const std::string& name) {
  return ParseName(kPhaseHeightFitNames, name, "phase-height fit (--method)");
}

void PointsFromReferencePlane(const ReferencePlaneSystem& sys,
                              const cv::Mat_<float>& dphi,
                              const cv::Mat_<uint8_t>& valid,
                              cv::Mat_<cv::Vec3f>* xyz,
                              cv::Mat_<float>* height,
                              cv::Mat_<uint8_t>* out_valid) {
  const ReferencePlaneGeometry& g = sys.geometry;
  const cv::Mat_<cv::Vec2f> q = ReferencePlanePoints(g);
  FRINGE_CHECK(dphi.size() == q.size()) << "delta phase " << dphi.cols << "x" << dphi.rows
                                        << " vs camera " << q.cols << "x" << q.rows;
  *height = HeightOf(sys, q, dphi, valid);
  xyz->create(dphi.size());
  out_valid->create(dphi.size());
  const Eigen::Matrix3d rt = g.R.transpose();
  const Eigen::Vector3d c = g.camera_center;
  ParallelForRows(dphi.rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      for (int x = 0; x < dphi.cols; ++x) {
        const double h = (*height)(y, x);
        const cv::Vec2f qq = q(y, x);
        const double s = h / c.z();
        const bool ok =
            (valid.empty() || valid(y, x)) && std::isfinite(h) && std::isfinite(qq[0]) && s < 1.0;
        if (!ok) {
          (*xyz)(y, x) = cv::Vec3f(kNaN, kNaN, kNaN);
          (*height)(y, x) = kNaN;
          (*out_valid)(y, x) = 0;
          continue;
        }
        const Eigen::Vector3d qv(qq[0], qq[1], 0.0);
        const Eigen::Vector3d p = qv + s * (c - qv);
        const Eigen::Vector3d cam = rt * (p - c);
        (*xyz)(y, x) = cv::Vec3f(
            static_cast<float>(cam.x()), static_cast<float>(cam.y()), static_cast<float>(cam.z()));
        (*out_valid)(y, x) = 1;
      }
    }
  });
}

nlohmann::json RunCalibrateReferencePlaneJob(const CalibrateReferencePlaneJob& job,
                                             const ProgressCallback& progress) {
  FRINGE_CHECK(!job.output.empty()) << "calibrate-reference-plane: -o/--output is required";
  FRINGE_CHECK(!job.geometry.empty())
      << "calibrate-reference-plane: --geometry (a \"reference-plane\" file with the camera and "
         "its pose above the plane) is required";
  FRINGE_CHECK(!job.reference.empty())
      << "calibrate-reference-plane: --reference (scan.json of the bare reference plane) is "
         "required";
  ReferencePlaneSystem sys;
  sys.geometry = ReadReferencePlaneCalibration(job.geometry);
  sys.fringe_axis = job.axis;
  const cv::Size size(sys.geometry.camera.width, sys.geometry.camera.height);
  DecodeOptions decode;
  decode.min_modulation_8bit = job.min_modulation_8bit;
  const bool inclined =
      job.method == PhaseHeightFit::kInclined || job.method == PhaseHeightFit::kInclinedQuadratic;
  if (job.method == PhaseHeightFit::kLinear) {
    FRINGE_CHECK(!job.planes.empty())
        << "calibrate-reference-plane: method linear needs at least 1 --plane HEIGHT:SCAN";
  }
  if (job.method == PhaseHeightFit::kQuadratic) {
    FRINGE_CHECK(job.planes.size() >= 3)
        << "calibrate-reference-plane: method quadratic needs at least 3 --plane HEIGHT:SCAN "
           "(got "
        << job.planes.size() << ")";
  }
  if (inclined) {
    FRINGE_CHECK(!job.inclined.empty())
        << "calibrate-reference-plane: method " << ToString(job.method)
        << " needs --inclined SCAN with --inclined-point and --inclined-normal";
    FRINGE_CHECK(job.inclined_point.allFinite() && job.inclined_normal.allFinite() &&
                 job.inclined_normal.norm() > 0)
        << "calibrate-reference-plane: --inclined-point x,y,z and --inclined-normal nx,ny,nz "
           "(plane frame, mm) are required with --inclined";
  }
  for (const auto& [h, path] : job.planes) {
    FRINGE_CHECK(std::isfinite(h) && h != 0.0)
        << "--plane " << h << ":" << path.string() << ": the height must be finite and non-zero";
  }

  auto stage = [&](const std::string& what, int i, int n) {
    if (progress) progress(what, static_cast<double>(i) / std::max(1, n));
  };
  const int total = 1 + static_cast<int>(job.planes.size()) + (inclined ? 1 : 0);
  int done = 0;
  stage("decode calibration scans", done, total);
  const AxisPhase ref = DecodeScanPhase(job.reference, size, job.axis, decode);
  stage("decode calibration scans", ++done, total);
  sys.fringe_periods = ref.periods;
  sys.reference_phase = ref.phase;

  std::vector<cv::Mat_<float>> dphis;
  std::vector<double> heights;
  for (const auto& [h, path] : job.planes) {
    const AxisPhase p = DecodeScanPhase(path, size, job.axis, decode);
    FRINGE_CHECK_AS(FormatError, p.periods == ref.periods)
        << path.string() << ": finest fringe " << p.periods << " periods, the reference scan's "
        << ref.periods << " (calibration scans must share the patterns)";
    dphis.push_back(Subtract(p.phase, ref.phase));
    heights.push_back(h);
    stage("decode calibration scans", ++done, total);
  }
  const cv::Mat_<cv::Vec2f> q = ReferencePlanePoints(sys.geometry);
  nlohmann::ordered_json fit = nlohmann::ordered_json::object();
  fit["method"] = ToString(job.method);
  switch (job.method) {
    case PhaseHeightFit::kLinear:
    case PhaseHeightFit::kQuadratic: {
      sys.method = PhaseHeightMethod::kPerPixel;
      sys.maps = FitPhaseHeight(dphis, heights, job.method == PhaseHeightFit::kLinear ? 1 : 2);
      long fitted = 0;
      for (int y = 0; y < size.height; ++y)
        for (int x = 0; x < size.width; ++x) fitted += std::isfinite(sys.maps.b(y, x)) ? 1 : 0;
      fit["coverage"] = static_cast<double>(fitted) / size.area();
      break;
    }
    case PhaseHeightFit::kInclined:
    case PhaseHeightFit::kInclinedQuadratic: {
      sys.method = PhaseHeightMethod::kInclinedPlane;
      const AxisPhase p = DecodeScanPhase(job.inclined, size, job.axis, decode);
      FRINGE_CHECK_AS(FormatError, p.periods == ref.periods)
          << job.inclined.string() << ": finest fringe " << p.periods
          << " periods, the reference scan's " << ref.periods;
      stage("decode calibration scans", ++done, total);
      const cv::Mat_<float> dphi = Subtract(p.phase, ref.phase);
      const cv::Mat_<float> h =
          InclinedPlaneHeights(sys.geometry, job.inclined_point, job.inclined_normal);
      sys.inclined =
          FitInclinedPlane(dphi, h, q, job.method == PhaseHeightFit::kInclinedQuadratic, p.valid);
      const Residual r = Compare(ApplyInclinedPlane(sys.inclined, dphi, q), h);
      fit["pixels"] = sys.inclined.pixels;
      fit["rms_rad"] = sys.inclined.rms_rad;
      fit["inclined_rms_mm"] = r.rms;
      fit["inclined_max_abs_mm"] = r.max_abs;
      double hmin = 1e300, hmax = -1e300;
      for (int y = 0; y < h.rows; ++y) {
        for (int x = 0; x < h.cols; ++x) {
          if (!p.valid(y, x) || !std::isfinite(h(y, x))) continue;
          hmin = std::min<double>(hmin, h(y, x));
          hmax = std::max<double>(hmax, h(y, x));
        }
      }
      fit["inclined_height_range_mm"] = {hmin, hmax};
      break;
    }
    case PhaseHeightFit::kGeometry:
      sys.method = PhaseHeightMethod::kGeometry;
      break;
  }
  // Pixels where ΔΦ hardly changes with height amplify the phase noise without bound.
  const double median_sensitivity = Median(Sensitivity(sys, q));
  sys.min_sensitivity_rad_per_mm = job.min_sensitivity_fraction * median_sensitivity;
  fit["median_sensitivity_rad_per_mm"] = median_sensitivity;
  // Every plane checks the result (for per-pixel fits these are the fit residuals).
  nlohmann::ordered_json planes = nlohmann::ordered_json::array();
  double worst_rms = 0;
  for (size_t i = 0; i < dphis.size(); ++i) {
    cv::Mat_<uint8_t> valid = cv::Mat_<uint8_t>(size, uint8_t{1});
    const Residual r = Compare(HeightOf(sys, q, dphis[i], valid), heights[i]);
    planes.push_back({{"scan", job.planes[i].second.string()},
                      {"height_mm", heights[i]},
                      {"pixels", r.pixels},
                      {"rms_mm", r.rms},
                      {"max_abs_mm", r.max_abs}});
    if (std::isfinite(r.rms)) worst_rms = std::max(worst_rms, r.rms);
  }
  fit["planes"] = planes;
  sys.fit = fit;
  WriteReferencePlaneSystem(sys, job.output);
  stage("decode calibration scans", total, total);

  nlohmann::json summary = {{"format", "fringe-reference-plane-calibration/1"},
                            {"output", job.output.string()},
                            {"method", ToString(job.method)},
                            {"fringe", {{"axis", ToString(job.axis)}, {"periods", ref.periods}}},
                            {"fit", nlohmann::json::parse(fit.dump())}};
  std::ostringstream s;
  s << "reference-plane calibration (" << ToString(job.method) << ", " << ToString(job.axis) << " "
    << ref.periods << " periods) -> " << job.output.string() << "\n";
  if (fit.contains("coverage"))
    s << "  coverage     " << 100.0 * fit["coverage"].get<double>() << " % of the pixels\n";
  s << "  sensitivity  median " << median_sensitivity << " rad/mm; pixels below "
    << sys.min_sensitivity_rad_per_mm << " rad/mm are not measured\n";
  if (fit.contains("inclined_rms_mm"))
    s << "  inclined     " << sys.inclined.pixels << " px, rms "
      << 1000.0 * fit["inclined_rms_mm"].get<double>() << " um\n";
  for (const auto& p : planes) {
    s << "  plane " << p["height_mm"].get<double>() << " mm: rms "
      << 1000.0 * p["rms_mm"].get<double>() << " um, max " << 1000.0 * p["max_abs_mm"].get<double>()
      << " um over " << p["pixels"].get<long>() << " px\n";
  }
  summary["summary"] = s.str();
  summary["worst_plane_rms_mm"] = worst_rms;
  return summary;
}

nlohmann::json RunReferencePlaneReconstructJob(const ReconstructJob& job,
                                               const fs::path& calibration,
                                               const ProgressCallback& progress) {
  const auto start = std::chrono::steady_clock::now();
  const ReferencePlaneSystem sys = ReadReferencePlaneSystem(calibration);
  const cv::Size size(sys.geometry.camera.width, sys.geometry.camera.height);
  FRINGE_CHECK(job.fringe_axis == "x" || job.fringe_axis == "y")
      << "--fringe-axis \"" << job.fringe_axis << "\": expected x or y";
  const Axis axis = job.fringe_axis == "x" ? Axis::kX : Axis::kY;
  if (sys.fringe_periods > 0) {
    FRINGE_CHECK(axis == sys.fringe_axis)
        << calibration.string() << ": calibrated for fringes along " << ToString(sys.fringe_axis)
        << ", the reconstruction asks for " << job.fringe_axis;
  }
  CarrierRemoval carrier;
  try {
    carrier = ParseCarrierRemoval(job.carrier);
  } catch (const Error& e) {
    FRINGE_THROW(InvalidArgumentError) << "--carrier: " << e.what();
  }
  const AxisPhase scan = DecodeScanPhase(job.scan, size, axis, job.options.decode, progress);
  const auto decoded = std::chrono::steady_clock::now();

  cv::Mat_<float> dphi;
  std::string reference_source;
  if (carrier == CarrierRemoval::kReferenceSubtraction) {
    cv::Mat_<float> ref;
    if (!job.reference_scan.empty()) {
      const AxisPhase r = DecodeScanPhase(job.reference_scan, size, axis, job.options.decode);
      FRINGE_CHECK_AS(FormatError, r.periods == scan.periods)
          << job.reference_scan.string() << ": finest fringe " << r.periods
          << " periods, the scan's " << scan.periods;
      ref = r.phase;
      reference_source = job.reference_scan.string();
    } else {
      FRINGE_CHECK_AS(FormatError, !sys.reference_phase.empty())
          << calibration.string()
          << ": no \"reference_phase\" for carrier removal by reference subtraction (give "
             "--reference SCAN.json of the bare reference plane, or --carrier plane|slope|"
             "polynomial|spectrum)";
      FRINGE_CHECK_AS(FormatError, sys.fringe_periods == 0 || sys.fringe_periods == scan.periods)
          << job.scan.string() << ": finest fringe " << scan.periods
          << " periods, but the calibration's reference phase is of " << sys.fringe_periods
          << " periods (give --reference SCAN.json captured with the scan's patterns)";
      ref = sys.reference_phase;
      reference_source = calibration.string() + " reference_phase";
    }
    dphi = Subtract(scan.phase, ref);
  } else if (carrier == CarrierRemoval::kPlaneFit || carrier == CarrierRemoval::kPolynomial) {
    dphi = RobustFitCarrier(scan.phase, carrier, scan.valid);
  } else {
    dphi = RemoveCarrier(scan.phase, carrier);
  }
  // ΔΦ in the calibration's fringe: scaled by the ratio of the periods.
  if (sys.fringe_periods > 0 && scan.periods != sys.fringe_periods) {
    dphi *= sys.fringe_periods / scan.periods;
  }
  cv::Mat_<cv::Vec3f> xyz;
  cv::Mat_<float> height;
  cv::Mat_<uint8_t> valid;
  PointsFromReferencePlane(sys, dphi, scan.valid, &xyz, &height, &valid);
  const long points = cv::countNonZero(valid);
  FRINGE_CHECK_AS(FormatError, points > 0)
      << job.scan.string() << ": no valid point (no fringe modulation above "
      << job.options.decode.min_modulation_8bit
      << " grey levels, or ΔΦ outside the calibrated model)";
  const auto computed = std::chrono::steady_clock::now();

  cv::Mat texture8;
  cv::Mat_<cv::Vec3f> normals;
  if (!job.cloud.empty() || !job.mesh.empty()) {
    if (!scan.texture.empty()) {
      scan.texture.convertTo(texture8, CV_8U, scan.bit_depth == 16 ? 1.0 / 257.0 : 1.0);
    }
    if (job.normals) normals = ComputeMapNormals(xyz);
  }
  if (!job.cloud.empty()) {
    const PointCloud cloud = PointCloudFromMap(xyz, valid, texture8, normals, cv::Mat());
    io_internal::CreateParentFolder(job.cloud);
    WritePly(cloud, job.cloud, job.ply_format);
  }
  nlohmann::json mesh_report;
  if (!job.mesh.empty()) {
    MeshWriteOptions write;
    write.ascii = job.ply_format == PlyFormat::kAscii;
    write.normals = job.normals;
    mesh_report = WriteScanMesh(OrganizedMap{xyz, valid, texture8, normals, cv::Mat()},
                                job.mesh_steps,
                                ViewModel{},  // the points are in the camera frame
                                job.mesh,
                                write,
                                progress);
  }
  if (!job.xyz_map.empty()) {
    io_internal::CreateParentFolder(job.xyz_map);
    WriteXyzMap(xyz, job.xyz_map);
  }
  double hmin = 1e300, hmax = -1e300, hsum = 0;
  for (int y = 0; y < height.rows; ++y) {
    for (int x = 0; x < height.cols; ++x) {
      if (!valid(y, x)) continue;
      hmin = std::min<double>(hmin, height(y, x));
      hmax = std::max<double>(hmax, height(y, x));
      hsum += height(y, x);
    }
  }
  using ms = std::chrono::duration<double, std::milli>;
  std::ostringstream decoding;
  decoding << ToString(axis) << ": hierarchical, finest " << scan.periods << " periods; carrier "
           << ToString(carrier) << "; " << ToString(sys.method) << " phase-height model";
  nlohmann::json report = {
      {"format", "fringe-report/1"},
      {"scan", job.scan.string()},
      {"images", scan.images},
      {"camera", {{"width", size.width}, {"height", size.height}}},
      {"bit_depth", scan.bit_depth},
      {"model", "reference-plane"},
      {"decoding", decoding.str()},
      {"phase_height", ToString(sys.method)},
      {"carrier", ToString(carrier)},
      {"points", points},
      {"valid_fraction", static_cast<double>(points) / size.area()},
      {"height", {{"min_mm", hmin}, {"max_mm", hmax}, {"mean_mm", hsum / points}}},
      {"times",
       {{"decode_ms", ms(decoded - start).count()},
        {"height_ms", ms(computed - decoded).count()},
        {"total_ms", ms(computed - start).count()}}},
      {"wall_ms", ms(std::chrono::steady_clock::now() - start).count()},
  };
  if (!reference_source.empty()) report["reference"] = reference_source;
  if (!job.cloud.empty()) report["cloud"] = job.cloud.string();
  if (!job.xyz_map.empty()) report["xyz_map"] = job.xyz_map.string();
  if (!job.mesh.empty()) report["mesh"] = mesh_report;
  jobs_internal::WriteReport(report, job.report);
  return report;
}

}  // namespace fringe
