#include "fringe/calib/calibrate.h"

#include "fringe/calib/phase_shifter.h"
#include "fringe/core/error.h"
#include "fringe/core/parallel.h"

#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

namespace fringe {
namespace {

namespace fs = std::filesystem;
constexpr double kRadToDeg = 180.0 / M_PI;

// A sinusoid group's name in the report: "<axis> <periods>", e.g. "x 32".
std::string GroupName(const SinusoidGroup& group) {
  std::ostringstream s;
  s << ToString(group.axis) << " " << group.periods;
  return s.str();
}

double Rms(const std::vector<cv::Point2f>& r) {
  if (r.empty()) return NAN;
  double s = 0;
  for (const auto& p : r) s += p.x * p.x + p.y * p.y;
  return std::sqrt(s / r.size());
}

Eigen::Matrix3d RotationOf(const cv::Mat& rvec) {
  cv::Mat r;
  cv::Rodrigues(rvec, r);
  Eigen::Matrix3d R;
  cv::cv2eigen(r, R);
  return R;
}

Eigen::Vector3d VectorOf(const cv::Mat& t) {
  cv::Mat td;
  t.convertTo(td, CV_64F);
  return {td.at<double>(0), td.at<double>(1), td.at<double>(2)};
}

PinholeModel DeviceFrom(const cv::Mat& K, const cv::Mat& D, int width, int height) {
  PinholeModel d;
  d.width = width;
  d.height = height;
  cv::cv2eigen(K, d.K);
  d.K(1, 0) = d.K(2, 0) = d.K(2, 1) = 0.0;
  d.K(2, 2) = 1.0;
  d.dist.clear();
  for (int i = 0; i < 5; ++i)
    d.dist.push_back(D.total() > static_cast<size_t>(i) ? D.at<double>(i) : 0.0);
  return d;
}

// Per view, the features whose projector point is finite.
struct ViewData {
  std::vector<cv::Point3f> object;     // all features
  std::vector<cv::Point2f> camera;     // all features
  std::vector<cv::Point2f> projector;  // NaN where unmapped
  std::vector<int> mapped;             // indices with finite projector points
};

}  // namespace

ProjectorCoordinates DecodeProjectorCoordinates(std::span<const cv::Mat> images,
                                                std::span<const PatternSpec> patterns,
                                                int projector_width,
                                                int projector_height,
                                                const DecodeOptions& options) {
  FRINGE_CHECK_EQ(images.size(), patterns.size()) << "decode: images and patterns";
  FRINGE_CHECK(projector_width > 0 && projector_height > 0)
      << "decode: projector size " << projector_width << "x" << projector_height;
  FRINGE_CHECK(!images.empty()) << "decode: no images";
  DecodeOptions all_axes = options;
  all_axes.all_axes = true;  // a board's features map to (u, v): both axes
  const cv::Size projector(projector_width, projector_height);
  const Decoder decoder(patterns, images[0].size(), projector, all_axes);
  DecodedScan decoded;
  decoder.Decode(images, &decoded);
  ProjectorCoordinates out;
  const int white = BrightestFlatImage(patterns);
  if (white >= 0) out.white = images[white];
  const cv::Size size = images[0].size();
  out.u = cv::Mat_<float>(size, NAN);
  out.v = cv::Mat_<float>(size, NAN);
  out.valid = cv::Mat_<uint8_t>(size, uint8_t{1});
  out.modulation = decoded.modulation;
  const ScanPlan& plan = decoder.plan();
  for (size_t a = 0; a < plan.axes.size() && a < 2; ++a) {
    const UnwrappedPhase& abs = a == 0 ? decoded.absolute : decoded.absolute_secondary;
    const Axis axis = plan.axes[a].axis;
    const double k = decoder.Extent(axis) / (2 * M_PI * abs.periods);
    cv::Mat_<float>& coord = axis == Axis::kX ? out.u : out.v;
    ParallelForRows(size.height, [&](int y0, int y1) {
      for (int y = y0; y < y1; ++y) {
        const float* ph = abs.phase[y];
        const uint8_t* ok = abs.valid[y];
        float* c = coord[y];
        uint8_t* valid = out.valid[y];
        for (int x = 0; x < size.width; ++x) {
          if (ok[x]) {
            c[x] = static_cast<float>(ph[x] * k);
          } else {
            valid[x] = 0;
          }
        }
      }
    });
  }
  return out;
}

std::vector<cv::Point2f> MapFeaturesToProjector(const ProjectorCoordinates& coords,
                                                std::span<const cv::Point2f> features,
                                                int half_window,
                                                int min_pixels) {
  FRINGE_CHECK(half_window >= 1) << "homography half window " << half_window;
  FRINGE_CHECK(min_pixels >= 8) << "homography min pixels " << min_pixels;
  const bool has_u = !coords.u.empty();
  const bool has_v = !coords.v.empty();
  FRINGE_CHECK(has_u && has_v) << "projector mapping needs both u and v";
  std::vector<cv::Point2f> out(features.size(), cv::Point2f(NAN, NAN));
  const int w = coords.u.cols;
  const int h = coords.u.rows;
  std::vector<cv::Point2f> src, dst;
  for (size_t i = 0; i < features.size(); ++i) {
    const cv::Point2f f = features[i];
    const int cx = static_cast<int>(std::lround(f.x));
    const int cy = static_cast<int>(std::lround(f.y));
    src.clear();
    dst.clear();
    for (int y = std::max(0, cy - half_window); y <= std::min(h - 1, cy + half_window); ++y) {
      for (int x = std::max(0, cx - half_window); x <= std::min(w - 1, cx + half_window); ++x) {
        if (!coords.valid(y, x)) continue;
        const float u = coords.u(y, x);
        const float v = coords.v(y, x);
        if (!std::isfinite(u) || !std::isfinite(v)) continue;
        // Centred coordinates keep the DLT well conditioned.
        src.emplace_back(static_cast<float>(x - f.x), static_cast<float>(y - f.y));
        dst.emplace_back(u, v);
      }
    }
    if (static_cast<int>(src.size()) < min_pixels) continue;
    const cv::Mat H = cv::findHomography(src, dst, 0);
    if (H.empty()) continue;
    // The feature is the origin of the centred coordinates.
    const double z = H.at<double>(2, 2);
    const double u = H.at<double>(0, 2) / z;
    const double v = H.at<double>(1, 2) / z;
    if (std::isfinite(u) && std::isfinite(v))
      out[i] = cv::Point2f(static_cast<float>(u), static_cast<float>(v));
  }
  return out;
}

bool CalibrationOptions::IsValid(std::string* why) const {
  std::string sub;
  if (!detection.IsValid(&sub)) return Fail(why, "detection: " + sub);
  if (!decode.IsValid(&sub)) return Fail(why, "decode: " + sub);
  if (homography_half_px < 0 || homography_half_px > 200)
    return Fail(why, "homography_half_px: must be in [0, 200]");
  if (min_homography_pixels < 8) return Fail(why, "min_homography_pixels: must be >= 8");
  if (min_views < 3) return Fail(why, "min_views: must be >= 3 (Zhang's method needs 3 views)");
  if (recommended_views < min_views) return Fail(why, "recommended_views: must be >= min_views");
  if (!(max_view_rms_px > 0) || !(max_rms_px > 0))
    return Fail(why, "max_view_rms_px, max_rms_px: must be > 0");
  if (!(min_tilt_spread_deg >= 0 && min_tilt_spread_deg < 90))
    return Fail(why, "min_tilt_spread_deg: must be in [0, 90)");
  if (!(max_focal_rel_std > 0)) return Fail(why, "max_focal_rel_std: must be > 0");
  return true;
}

SystemCalibration CalibrateSystem(const BoardCaptureSet& captures,
                                  const CalibrationOptions& options,
                                  const ProgressCallback& progress) {
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "calibration options: " << why;
  FRINGE_CHECK(captures.board.IsValid(&why)) << "board: " << why;
  FRINGE_CHECK(captures.projector_width > 0 && captures.projector_height > 0)
      << "captures: projector size " << captures.projector_width << "x" << captures.projector_height
      << " (expected > 0)";
  SystemCalibration result;
  CalibrationReport& report = result.report;
  const int n_views = static_cast<int>(captures.poses.size());
  const std::vector<cv::Point3f> object = captures.board.ObjectPoints();
  std::vector<ViewData> data(n_views);
  std::vector<bool> has_camera(n_views, false), has_projector(n_views, false);
  cv::Size camera_size;
  std::map<std::string, std::vector<std::vector<double>>> shift_sums;
  std::map<std::string, std::vector<double>> nominal;

  for (int i = 0; i < n_views; ++i) {
    if (progress) progress("detect and decode", static_cast<double>(i) / std::max(1, n_views));
    const BoardCapture& cap = captures.poses[i];
    ViewReport view;
    view.name = cap.name;
    ProjectorCoordinates coords;
    try {
      coords = DecodeProjectorCoordinates(cap.images,
                                          cap.patterns,
                                          captures.projector_width,
                                          captures.projector_height,
                                          options.decode);
    } catch (const Error& e) {
      view.reason = std::string("fringes not decoded: ") + e.what();
      report.views.push_back(view);
      continue;
    }
    if (coords.white.empty()) {
      view.reason = "no flat white image (a flat pattern) to detect the board in";
      report.views.push_back(view);
      continue;
    }
    if (camera_size.area() == 0) camera_size = coords.white.size();
    const BoardDetection det = DetectBoard(coords.white, captures.board, options.detection);
    if (!det.found) {
      view.reason = det.message;
      report.views.push_back(view);
      continue;
    }
    view.corners_found = true;
    view.camera_features = static_cast<int>(det.points.size());
    has_camera[i] = true;
    ViewData& d = data[i];
    d.object = object;
    d.camera = det.points;
    double spacing = 1e9;
    for (size_t k = 0; k + 1 < det.points.size(); ++k) {
      if ((k + 1) % captures.board.cols == 0) continue;
      spacing = std::min(spacing, static_cast<double>(cv::norm(det.points[k + 1] - det.points[k])));
    }
    const int half = options.homography_half_px > 0
                         ? options.homography_half_px
                         : std::clamp(static_cast<int>(std::lround(0.5 * spacing)), 5, 40);
    if (coords.u.empty() || coords.v.empty() || cv::countNonZero(coords.valid) == 0) {
      view.reason = "projector coordinates need fringes along both x and y";
    } else {
      d.projector = MapFeaturesToProjector(coords, d.camera, half, options.min_homography_pixels);
      for (size_t k = 0; k < d.projector.size(); ++k) {
        if (std::isfinite(d.projector[k].x)) d.mapped.push_back(static_cast<int>(k));
      }
      view.projector_features = static_cast<int>(d.mapped.size());
      if (2 * d.mapped.size() >= d.camera.size() && d.mapped.size() >= 6) {
        has_projector[i] = true;
      } else {
        view.reason = "fringes decoded around only " + std::to_string(d.mapped.size()) + " of " +
                      std::to_string(d.camera.size()) +
                      " features (board not lit, too dark or out of focus)";
      }
    }
    if (options.estimate_phase_shifts) {
      // Board region: the convex hull of the outer features.
      cv::Mat_<uint8_t> mask(camera_size, uint8_t{0});
      std::vector<cv::Point> hull;
      std::vector<cv::Point> pts;
      for (const auto& p : det.points) pts.emplace_back(cvRound(p.x), cvRound(p.y));
      cv::convexHull(pts, hull);
      cv::fillConvexPoly(mask, hull, cv::Scalar(1));
      // Only the finest group of each axis: coarser ones put too few fringes on the board
      // to make the per-frame shifts identifiable. Frames are cropped to the board.
      const cv::Rect roi =
          cv::boundingRect(hull) & cv::Rect(0, 0, camera_size.width, camera_size.height);
      const ScanPlan plan = PlanScan(cap.patterns, options.decode.unwrap);
      for (const AxisPlan& axis : plan.axes) {
        const SinusoidGroup& g = plan.sinusoids[axis.finest_group];
        if (g.images.size() < 3 || !g.ShiftsKnown()) continue;
        std::vector<cv::Mat> cropped;
        for (int image : g.images) cropped.push_back(cap.images[image](roi));
        PhaseShiftEstimationOptions po;
        po.min_modulation =
            static_cast<float>(options.decode.min_modulation_8bit *
                               (cap.images[g.images[0]].depth() == CV_16U ? 257.0 : 1.0));
        const PhaseShiftEstimate est = EstimatePhaseShifts(cropped, g.shifts, mask(roi), po);
        if (!est.converged) continue;
        shift_sums[GroupName(g)].push_back(est.shifts);
        nominal[GroupName(g)] = g.shifts;
      }
    }
    report.views.push_back(view);
  }
  for (const auto& [name, list] : shift_sums) {
    std::vector<double> mean(list.front().size(), 0.0);
    for (const auto& s : list) {
      for (size_t k = 0; k < s.size(); ++k) mean[k] += s[k] / list.size();
    }
    report.phase_shifts.emplace_back(name, mean);
    report.nominal_shifts.emplace_back(name, nominal[name]);
  }

  auto finish_bad = [&](const std::string& reason) {
    report.verdict = "bad";
    report.reasons.push_back(reason);
    return result;
  };
  const int W = camera_size.width, H = camera_size.height;
  const cv::Size projector_size(captures.projector_width, captures.projector_height);
  int flags = options.fix_k3 ? cv::CALIB_FIX_K3 : 0;
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-12);

  // Two passes: the second without the views whose RMS exceeded max_view_rms_px.
  std::vector<bool> use(n_views);
  for (int i = 0; i < n_views; ++i) use[i] = has_camera[i] && has_projector[i];
  cv::Mat Kc, Dc, Kp, Dp;
  std::vector<cv::Mat> rc, tc, rp, tp;
  cv::Mat std_c, std_p, std_ec, std_ep, err_c, err_p;
  std::vector<int> used;
  for (int pass = 0; pass < 2; ++pass) {
    used.clear();
    for (int i = 0; i < n_views; ++i) {
      if (use[i]) used.push_back(i);
    }
    if (static_cast<int>(used.size()) < options.min_views) {
      std::ostringstream s;
      s << "too few views: " << used.size() << " usable of " << n_views << " (at least "
        << options.min_views << " needed, " << options.recommended_views
        << " or more recommended); see the per-view reasons";
      return finish_bad(s.str());
    }
    std::vector<std::vector<cv::Point3f>> obj_c, obj_p;
    std::vector<std::vector<cv::Point2f>> img_c, img_p;
    for (int i : used) {
      obj_c.push_back(data[i].object);
      img_c.push_back(data[i].camera);
      std::vector<cv::Point3f> o;
      std::vector<cv::Point2f> p;
      for (int k : data[i].mapped) {
        o.push_back(data[i].object[k]);
        p.push_back(data[i].projector[k]);
      }
      obj_p.push_back(o);
      img_p.push_back(p);
    }
    Kc = cv::Mat();
    Dc = cv::Mat();
    Kp = cv::Mat();
    Dp = cv::Mat();
    try {
      report.camera.rms_px = cv::calibrateCamera(
          obj_c, img_c, camera_size, Kc, Dc, rc, tc, std_c, std_ec, err_c, flags, criteria);
      report.projector.rms_px = cv::calibrateCamera(
          obj_p, img_p, projector_size, Kp, Dp, rp, tp, std_p, std_ep, err_p, flags, criteria);
    } catch (const cv::Exception& e) {
      return finish_bad(std::string("Zhang calibration failed (degenerate poses?): ") + e.what());
    }
    if (pass == 1) break;
    bool dropped = false;
    for (size_t j = 0; j < used.size(); ++j) {
      const double ec = err_c.at<double>(static_cast<int>(j));
      const double ep = err_p.at<double>(static_cast<int>(j));
      if (ec > options.max_view_rms_px || ep > options.max_view_rms_px) {
        std::ostringstream s;
        s << "excluded: RMS camera " << ec << " px, projector " << ep << " px (limit "
          << options.max_view_rms_px << "): blur, motion or a wrong detection";
        report.views[used[j]].reason = s.str();
        use[used[j]] = false;
        dropped = true;
      }
    }
    if (!dropped) break;
  }

  // Stereo refinement on the mapped features.
  std::vector<std::vector<cv::Point3f>> obj_s;
  std::vector<std::vector<cv::Point2f>> img_sc, img_sp;
  for (int i : used) {
    std::vector<cv::Point3f> o;
    std::vector<cv::Point2f> c, p;
    for (int k : data[i].mapped) {
      o.push_back(data[i].object[k]);
      c.push_back(data[i].camera[k]);
      p.push_back(data[i].projector[k]);
    }
    obj_s.push_back(o);
    img_sc.push_back(c);
    img_sp.push_back(p);
  }
  cv::Mat R, T, E, F, per_view_stereo;
  try {
    const int stereo_flags =
        flags | (options.stereo_refine_intrinsics ? cv::CALIB_USE_INTRINSIC_GUESS
                                                  : cv::CALIB_FIX_INTRINSIC);
    report.stereo_rms_px = cv::stereoCalibrate(obj_s,
                                               img_sc,
                                               img_sp,
                                               Kc,
                                               Dc,
                                               Kp,
                                               Dp,
                                               camera_size,
                                               R,
                                               T,
                                               E,
                                               F,
                                               per_view_stereo,
                                               stereo_flags,
                                               criteria);
  } catch (const cv::Exception& e) {
    return finish_bad(std::string("stereo calibration failed: ") + e.what());
  }

  Calibration& cal = result.calibration;
  cal.camera = DeviceFrom(Kc, Dc, W, H);
  cal.projector = DeviceFrom(Kp, Dp, projector_size.width, projector_size.height);
  cv::cv2eigen(R, cal.R);
  cal.T = VectorOf(T);
  result.usable = cal.IsValid(&why);
  if (!result.usable) return finish_bad("the estimated calibration is not valid: " + why);
  report.baseline_mm = cal.T.norm();

  // Uncertainties of the intrinsics (of each device's own Zhang calibration).
  for (int k = 0; k < 9; ++k) {
    report.camera.std_intrinsics.push_back(std_c.at<double>(k));
    report.projector.std_intrinsics.push_back(std_p.at<double>(k));
  }
  report.camera.name = "camera";
  report.projector.name = "projector";

  // Final residuals: camera pose by PnP with the final camera model, projector pose through R, T.
  std::vector<cv::Point2f> all_c, all_p;
  std::vector<Eigen::Vector3d> normals;
  std::vector<double> baselines;
  for (size_t j = 0; j < used.size(); ++j) {
    const int i = used[j];
    cv::Mat rvec = rc[j].clone(), tvec = tc[j].clone();
    cv::solvePnP(data[i].object, data[i].camera, Kc, Dc, rvec, tvec, true);
    BoardPose pose;
    pose.R = RotationOf(rvec);
    pose.T = VectorOf(tvec);
    result.cam_from_board.push_back(pose);
    std::vector<cv::Point2f> proj_c;
    cv::projectPoints(data[i].object, rvec, tvec, Kc, Dc, proj_c);
    std::vector<cv::Point2f> res_c(proj_c.size());
    for (size_t k = 0; k < proj_c.size(); ++k) res_c[k] = data[i].camera[k] - proj_c[k];
    cv::Mat Rp_cv, rvec_p, tvec_p;
    const Eigen::Matrix3d Rpb = cal.R * pose.R;
    const Eigen::Vector3d tpb = cal.R * pose.T + cal.T;
    cv::eigen2cv(Rpb, Rp_cv);
    cv::Rodrigues(Rp_cv, rvec_p);
    tvec_p = (cv::Mat_<double>(3, 1) << tpb.x(), tpb.y(), tpb.z());
    std::vector<cv::Point3f> o;
    std::vector<cv::Point2f> pts_p;
    for (int k : data[i].mapped) {
      o.push_back(data[i].object[k]);
      pts_p.push_back(data[i].projector[k]);
    }
    std::vector<cv::Point2f> proj_p;
    cv::projectPoints(o, rvec_p, tvec_p, Kp, Dp, proj_p);
    std::vector<cv::Point2f> res_p(proj_p.size());
    for (size_t k = 0; k < proj_p.size(); ++k) res_p[k] = pts_p[k] - proj_p[k];
    ViewReport& view = report.views[i];
    view.used = true;
    view.camera_rms_px = Rms(res_c);
    view.projector_rms_px = Rms(res_p);
    const Eigen::Vector3d n = pose.R.col(2);
    view.tilt_deg = std::acos(std::min(1.0, std::abs(n.z()))) * kRadToDeg;
    normals.push_back(n);
    report.camera.points.push_back(data[i].camera);
    report.camera.residuals.push_back(res_c);
    report.projector.points.push_back(pts_p);
    report.projector.residuals.push_back(res_p);
    all_c.insert(all_c.end(), res_c.begin(), res_c.end());
    all_p.insert(all_p.end(), res_p.begin(), res_p.end());
    // Per-view proj_from_cam from the two independent Zhang poses (for the baseline spread).
    const Eigen::Matrix3d Rc = RotationOf(rc[j]), Rp = RotationOf(rp[j]);
    const Eigen::Matrix3d Ri = Rp * Rc.transpose();
    baselines.push_back((VectorOf(tp[j]) - Ri * VectorOf(tc[j])).norm());
  }
  report.camera.stereo_rms_px = Rms(all_c);
  report.projector.stereo_rms_px = Rms(all_p);
  if (baselines.size() >= 2) {
    double mean = 0, var = 0;
    for (double b : baselines) mean += b / baselines.size();
    for (double b : baselines) var += (b - mean) * (b - mean) / (baselines.size() - 1);
    report.baseline_std_mm = std::sqrt(var / baselines.size());
  }
  double spread = 0;
  for (size_t a = 0; a < normals.size(); ++a) {
    for (size_t b = a + 1; b < normals.size(); ++b) {
      spread =
          std::max(spread, std::acos(std::clamp(std::abs(normals[a].dot(normals[b])), 0.0, 1.0)));
    }
  }
  report.tilt_spread_deg = spread * kRadToDeg;

  // Verdict.
  report.verdict = "good";
  auto warn = [&](const std::string& r) {
    if (report.verdict == "good") report.verdict = "warning";
    report.reasons.push_back(r);
  };
  auto bad = [&](const std::string& r) {
    report.verdict = "bad";
    report.reasons.push_back(r);
  };
  std::ostringstream s;
  if (report.tilt_spread_deg < options.min_tilt_spread_deg) {
    s.str("");
    s << "degenerate poses: the board normals of all views lie within " << report.tilt_spread_deg
      << " deg of each other (need >= " << options.min_tilt_spread_deg
      << "); tilt the board by 20-40 deg about different axes";
    bad(s.str());
  }
  for (const auto& [name, rms] : {std::pair{"camera", report.camera.stereo_rms_px},
                                  std::pair{"projector", report.projector.stereo_rms_px}}) {
    if (!(rms <= options.max_rms_px)) {
      s.str("");
      s << name << " reprojection RMS " << rms << " px exceeds " << options.max_rms_px
        << " px: check the board description (pitch, rows, cols), focus and the fringe decoding";
      bad(s.str());
    }
  }
  if (static_cast<int>(used.size()) < options.recommended_views) {
    s.str("");
    s << "only " << used.size() << " usable views (" << options.recommended_views
      << " or more recommended for stable distortion estimates)";
    warn(s.str());
  }
  for (const auto& [name, dev, f] :
       {std::tuple{"camera", &report.camera, cal.camera.K(0, 0)},
        std::tuple{"projector", &report.projector, cal.projector.K(0, 0)}}) {
    const double rel = dev->std_intrinsics[0] / f;
    if (!(rel <= options.max_focal_rel_std)) {
      s.str("");
      s << name << " focal length poorly constrained (sigma " << 100 * rel
        << " %): add views with stronger tilts";
      warn(s.str());
    }
  }
  int unused = 0;
  for (const ViewReport& v : report.views) unused += v.used ? 0 : 1;
  if (unused > 0) {
    s.str("");
    s << unused << " of " << n_views << " views not used (see views[].reason)";
    warn(s.str());
  }
  if (progress) progress("detect and decode", 1.0);
  return result;
}

SystemCalibration CalibrateFolder(const fs::path& folder,
                                  const CalibrationOptions& options,
                                  const ProgressCallback& progress) {
  return CalibrateSystem(LoadBoardCaptures(folder, progress), options, progress);
}

}  // namespace fringe
