#include "fringe/calib/board_capture.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/io/calibration_io.h"
#include "fringe/io/json_util.h"
#include "fringe/io/scan.h"

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>

namespace fringe {
namespace {

using namespace io_internal;
namespace fs = std::filesystem;

std::string PoseName(int i) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "pose_%03d", i);
  return buf;
}

std::string ImageName(int i) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "img_%03d.png", i);
  return buf;
}

// Undistorted camera rays (x, y, 1) at the pixel corners: (H+1) × (W+1), corner (i, j) at
// pixel coordinates (j - 0.5, i - 0.5). Inside a pixel every smooth quantity (board point,
// projector coordinate) is bilinear between its corners to far below 1e-4 px.
std::vector<Eigen::Vector3d> CornerRays(const PinholeModel& camera) {
  const int w = camera.width + 1;
  const int h = camera.height + 1;
  std::vector<Eigen::Vector3d> rays(static_cast<size_t>(w) * h);
  ParallelForRows(h, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      for (int x = 0; x < w; ++x)
        rays[static_cast<size_t>(y) * w + x] = camera.Ray({x - 0.5, y - 0.5});
    }
  });
  return rays;
}

// The point closest to both optical axes (camera z axis, projector z axis), camera frame.
Eigen::Vector3d RigCentre(const Calibration& c) {
  const Eigen::Vector3d p0 = Eigen::Vector3d::Zero();
  const Eigen::Vector3d d0 = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d p1 = c.ProjectorCenterInCamera();
  const Eigen::Vector3d d1 = c.R.transpose() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d w = p0 - p1;
  const double a = d0.dot(d0), b = d0.dot(d1), cc = d1.dot(d1), d = d0.dot(w), e = d1.dot(w);
  const double den = a * cc - b * b;
  if (std::abs(den) < 1e-12) return {0, 0, 400};
  const double s = (b * e - cc * d) / den;
  const double t = (a * e - b * d) / den;
  Eigen::Vector3d m = 0.5 * ((p0 + s * d0) + (p1 + t * d1));
  if (!(m.z() > 10)) m = {0, 0, 400};
  return m;
}

uint64_t SplitMix64(uint64_t* state) {
  uint64_t z = (*state += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

bool InsideImage(const PinholeModel& dev, const Eigen::Vector3d& p, double margin) {
  if (!(p.z() > 0)) return false;
  const Eigen::Vector2d uv = dev.Project(p);
  const double mx = margin * dev.width;
  const double my = margin * dev.height;
  return uv.x() > mx && uv.y() > my && uv.x() < dev.width - 1 - mx && uv.y() < dev.height - 1 - my;
}

bool Visible(const Calibration& c, const BoardSpec& board, const BoardPose& pose) {
  const cv::Vec4d e = board.Extent();
  std::vector<Eigen::Vector3d> pts;
  const int n = 6;
  for (int i = 0; i <= n; ++i) {
    const double f = static_cast<double>(i) / n;
    pts.emplace_back(e[0] + f * (e[2] - e[0]), e[1], 0);
    pts.emplace_back(e[0] + f * (e[2] - e[0]), e[3], 0);
    pts.emplace_back(e[0], e[1] + f * (e[3] - e[1]), 0);
    pts.emplace_back(e[2], e[1] + f * (e[3] - e[1]), 0);
  }
  for (const auto& pb : pts) {
    const Eigen::Vector3d pc = pose.R * pb + pose.T;
    if (!InsideImage(c.camera, pc, 0.03)) return false;
    if (!InsideImage(c.projector, c.R * pc + c.T, 0.03)) return false;
  }
  return true;
}

}  // namespace

PatternSetOptions BoardCaptureOptions::DefaultPatterns() {
  PatternSetOptions p;
  p.axes = {Axis::kX, Axis::kY};
  p.periods = {1, 8, 64};
  p.steps = 4;
  p.flats = false;
  return p;
}

bool BoardCaptureOptions::IsValid(std::string* why) const {
  std::string sub;
  if (!board.IsValid(&sub)) return Fail(why, "board: " + sub);
  if (!patterns.IsValid(&sub)) return Fail(why, "patterns: " + sub);
  if (poses < 1 || poses > 1000)
    return Fail(why, "poses: must be in [1, 1000] (got " + std::to_string(poses) + ")");
  if (!(projector_dn > 0 && std::isfinite(projector_dn)))
    return Fail(why, "projector_dn: must be > 0");
  if (!(ambient_dn >= 0 && std::isfinite(ambient_dn))) return Fail(why, "ambient_dn: must be >= 0");
  if (!(black_level >= 0 && black_level < 1)) return Fail(why, "black_level: must be in [0, 1)");
  if (!(noise_sigma_dn >= 0 && std::isfinite(noise_sigma_dn)))
    return Fail(why, "noise_sigma_dn: must be >= 0");
  if (supersampling < 1 || supersampling > 32)
    return Fail(why,
                "supersampling: must be in [1, 32] (got " + std::to_string(supersampling) + ")");
  if (bit_depth != 8 && bit_depth != 16)
    return Fail(why, "bit_depth: must be 8 or 16 (got " + std::to_string(bit_depth) + ")");
  if (!(max_tilt_deg > 0 && max_tilt_deg < 80))
    return Fail(why, "max_tilt_deg: must be in (0, 80)");
  return true;
}

std::vector<BoardPose> MakeBoardPoses(const Calibration& calibration,
                                      const BoardCaptureOptions& options) {
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "board capture options: " << why;
  FRINGE_CHECK(calibration.IsValid(&why)) << "calibration: " << why;
  // Tilt directions (axis angle in the board plane) and amounts, as fractions of the largest
  // tilt; a spread of axes is what makes Zhang's method well-conditioned.
  static const double kTable[][3] = {
      {0, 0.0, 0},     {0, 1.0, 5},    {180, 1.0, -5},  {90, 1.0, 0},   {270, 1.0, 10},
      {45, 1.0, 0},    {135, 1.0, -8}, {225, 1.0, 8},   {315, 1.0, 0},  {20, 0.6, 15},
      {110, 0.6, -15}, {200, 0.6, 20}, {290, 0.6, -20}, {70, 0.8, 30},  {160, 0.8, -30},
      {250, 0.8, 4},   {340, 0.8, -4}, {0, 0.4, 45},    {90, 0.4, -45}, {180, 0.4, 60}};
  constexpr int kTableSize = sizeof(kTable) / sizeof(kTable[0]);
  const Eigen::Vector3d centre = RigCentre(calibration);
  const std::vector<cv::Point3f> features = options.board.ObjectPoints();
  const cv::Vec4d e = options.board.Extent();
  const Eigen::Vector3d board_centre(0.5 * (e[0] + e[2]), 0.5 * (e[1] + e[3]), 0);
  std::vector<BoardPose> poses;
  for (int i = 0; i < options.poses; ++i) {
    const double* row = kTable[i % kTableSize];
    const double round = static_cast<double>(i / kTableSize);
    const double axis_deg = row[0] + 13.0 * round;
    const double tilt = row[1] * options.max_tilt_deg * (round > 0 ? 0.85 : 1.0) * M_PI / 180.0;
    const double spin = row[2] * M_PI / 180.0;
    const Eigen::Vector3d axis(
        std::cos(axis_deg * M_PI / 180.0), std::sin(axis_deg * M_PI / 180.0), 0);
    const Eigen::Matrix3d R =
        (Eigen::AngleAxisd(tilt, axis) * Eigen::AngleAxisd(spin, Eigen::Vector3d::UnitZ()))
            .toRotationMatrix();
    BoardPose pose;
    pose.R = R;
    bool ok = false;
    for (double scale = 1.0; scale <= 5.0 && !ok; scale *= 1.05) {
      pose.T = scale * centre - R * board_centre;
      ok = Visible(calibration, options.board, pose);
    }
    FRINGE_CHECK(ok) << "board pose " << i
                     << ": the board does not fit in both the camera and the projector image at "
                        "any distance up to 5x the rig centre (board too large?)";
    poses.push_back(pose);
  }
  return poses;
}

BoardCapture RenderBoardCaptureWithRays(const Calibration& c,
                                        const BoardPose& pose,
                                        const BoardCaptureOptions& o,
                                        int pose_index,
                                        const std::vector<Eigen::Vector3d>& rays) {
  const int w = c.camera.width;
  const int h = c.camera.height;
  const int gw = w + 1;
  const size_t gn = static_cast<size_t>(gw) * (h + 1);
  // At the pixel corners: board coordinates (mm), projector coordinates, white-light DN per
  // unit albedo (projector_dn·cosθ_p; 0 = not lit).
  std::vector<Eigen::Vector2d> board_xy(gn, Eigen::Vector2d::Constant(NAN));
  std::vector<Eigen::Vector2d> proj_uv(gn, Eigen::Vector2d::Constant(NAN));
  std::vector<double> light(gn, 0.0);
  const Eigen::Vector3d normal = pose.R.col(2);
  const Eigen::Vector3d proj_centre = c.ProjectorCenterInCamera();
  const double nt = normal.dot(pose.T);
  const PinholeModel& p = c.projector;
  ParallelForRows(h + 1, [&](int y0, int y1) {
    for (size_t i = static_cast<size_t>(y0) * gw; i < static_cast<size_t>(y1) * gw; ++i) {
      const Eigen::Vector3d& r = rays[i];
      const double den = normal.dot(r);
      if (!std::isfinite(den) || std::abs(den) < 1e-12) continue;
      const double t = nt / den;
      if (!(t > 0)) continue;
      const Eigen::Vector3d X = t * r;
      const Eigen::Vector3d b = pose.R.transpose() * (X - pose.T);
      board_xy[i] = b.head<2>();
      const Eigen::Vector3d xp = c.R * X + c.T;
      if (!(xp.z() > 0)) continue;
      // Far outside the field the distortion polynomial folds back: keep such points dark.
      const double ux = p.K(0, 0) * xp.x() / xp.z() + p.K(0, 2);
      const double vy = p.K(1, 1) * xp.y() / xp.z() + p.K(1, 2);
      if (ux < -0.1 * p.width || ux > 1.1 * p.width || vy < -0.1 * p.height ||
          vy > 1.1 * p.height) {
        continue;
      }
      const Eigen::Vector2d uv = p.Project(xp);
      if (!(uv.x() >= -0.5 && uv.y() >= -0.5 && uv.x() <= p.width - 0.5 &&
            uv.y() <= p.height - 0.5)) {
        continue;
      }
      proj_uv[i] = uv;
      light[i] = o.projector_dn * std::abs(normal.dot((proj_centre - X).normalized()));
    }
  });
  // Per pixel: mean albedo (ambient term), mean lit albedo·light and the lit-albedo-weighted
  // projector coordinate (the fringe varies slowly across one pixel: evaluating the pattern at
  // the weighted mean coordinate errs by ~P''·var(u)/2, < 1e-3 DN here).
  const size_t n = static_cast<size_t>(w) * h;
  std::vector<float> mean_albedo(n, 0.f), lit(n, 0.f);
  std::vector<double> mu(n, 0.0), mv(n, 0.0);
  const int s_edge = o.supersampling;
  ParallelForRows(h, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      for (int x = 0; x < w; ++x) {
        const size_t i00 = static_cast<size_t>(y) * gw + x;
        const size_t c4[4] = {i00, i00 + 1, i00 + gw, i00 + gw + 1};
        bool board_ok = true, lit_ok = true;
        for (size_t k : c4) {
          board_ok = board_ok && std::isfinite(board_xy[k].x());
          lit_ok = lit_ok && light[k] > 0;
        }
        if (!board_ok) continue;
        double sum_a = 0, sum_au = 0, sum_av = 0;
        // Sub-sample only pixels that an albedo edge may cross (corner albedos differ); the
        // smallest board feature spans many pixels, so the others are uniform.
        const double a00 = o.board.Albedo(board_xy[c4[0]].x(), board_xy[c4[0]].y());
        bool uniform = true;
        for (int k = 1; k < 4; ++k) {
          uniform = uniform && o.board.Albedo(board_xy[c4[k]].x(), board_xy[c4[k]].y()) == a00;
        }
        const int s = uniform ? 1 : s_edge;
        const double inv_s = 1.0 / s;
        for (int sy = 0; sy < s; ++sy) {
          const double fy = (sy + 0.5) * inv_s;
          for (int sx = 0; sx < s; ++sx) {
            const double fx = (sx + 0.5) * inv_s;
            const double w00 = (1 - fx) * (1 - fy), w10 = fx * (1 - fy), w01 = (1 - fx) * fy,
                         w11 = fx * fy;
            const Eigen::Vector2d b = w00 * board_xy[c4[0]] + w10 * board_xy[c4[1]] +
                                      w01 * board_xy[c4[2]] + w11 * board_xy[c4[3]];
            const double a = o.board.Albedo(b.x(), b.y());
            sum_a += a;
            if (lit_ok && a > 0) {
              const Eigen::Vector2d uv = w00 * proj_uv[c4[0]] + w10 * proj_uv[c4[1]] +
                                         w01 * proj_uv[c4[2]] + w11 * proj_uv[c4[3]];
              sum_au += a * uv.x();
              sum_av += a * uv.y();
            }
          }
        }
        const size_t i = static_cast<size_t>(y) * w + x;
        mean_albedo[i] = static_cast<float>(sum_a * inv_s * inv_s);
        if (lit_ok && sum_a > 0) {
          const double l = 0.25 * (light[c4[0]] + light[c4[1]] + light[c4[2]] + light[c4[3]]);
          lit[i] = static_cast<float>(l * sum_a * inv_s * inv_s);
          mu[i] = sum_au / sum_a;
          mv[i] = sum_av / sum_a;
        }
      }
    }
  });

  BoardCapture capture;
  capture.name = PoseName(pose_index);
  capture.patterns.push_back(PatternSpec::Flat(1.0));
  for (const PatternSpec& spec : MakePatternSet(o.patterns)) capture.patterns.push_back(spec);
  const double scale = o.bit_depth == 16 ? 257.0 : 1.0;
  const double max_value = o.bit_depth == 16 ? 65535.0 : 255.0;
  for (size_t k = 0; k < capture.patterns.size(); ++k) {
    const PatternSpec& spec = capture.patterns[k];
    cv::Mat image(h, w, o.bit_depth == 16 ? CV_16UC1 : CV_8UC1);
    ParallelForRows(h, [&](int y0, int y1) {
      for (int y = y0; y < y1; ++y) {
        // Noise: a pure function of (seed, pose, image, row); Box–Muller on SplitMix64
        // (two normals per log/sqrt/sincos: the std distributions cost 3× more here).
        uint64_t state = o.seed * 1000003ULL + static_cast<uint64_t>(pose_index) * 7919ULL +
                         k * 104729ULL + static_cast<uint64_t>(y) * 15485863ULL;
        double spare = 0;
        bool has_spare = false;
        auto normal = [&]() {
          if (has_spare) {
            has_spare = false;
            return spare;
          }
          const double u1 = (static_cast<double>(SplitMix64(&state) >> 11) + 0.5) * 0x1.0p-53;
          const double u2 = static_cast<double>(SplitMix64(&state) >> 11) * 0x1.0p-53;
          const double r = std::sqrt(-2.0 * std::log(u1));
          spare = r * std::sin(2 * M_PI * u2);
          has_spare = true;
          return r * std::cos(2 * M_PI * u2);
        };
        for (int x = 0; x < w; ++x) {
          const size_t i = static_cast<size_t>(y) * w + x;
          double dn = mean_albedo[i] * o.ambient_dn;
          if (lit[i] > 0) {
            const double pattern = PatternValue(spec, mu[i], mv[i], p.width, p.height);
            dn += lit[i] * (o.black_level + (1.0 - o.black_level) * pattern);
          }
          if (o.noise_sigma_dn > 0) dn += o.noise_sigma_dn * normal();
          dn = std::clamp(std::round(dn * scale), 0.0, max_value);
          if (o.bit_depth == 16) {
            image.ptr<uint16_t>(y)[x] = static_cast<uint16_t>(dn);
          } else {
            image.ptr<uint8_t>(y)[x] = static_cast<uint8_t>(dn);
          }
        }
      }
    });
    capture.images.push_back(image);
  }
  return capture;
}

BoardCapture RenderBoardCapture(const Calibration& calibration,
                                const BoardPose& pose,
                                const BoardCaptureOptions& options,
                                int pose_index) {
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "board capture options: " << why;
  FRINGE_CHECK(calibration.IsValid(&why)) << "calibration: " << why;
  return RenderBoardCaptureWithRays(
      calibration, pose, options, pose_index, CornerRays(calibration.camera));
}

BoardCaptureSet RenderBoardCaptureSet(const Calibration& calibration,
                                      const BoardCaptureOptions& options) {
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "board capture options: " << why;
  FRINGE_CHECK(calibration.IsValid(&why)) << "calibration: " << why;
  BoardCaptureSet set;
  set.board = options.board;
  set.projector_width = calibration.projector.width;
  set.projector_height = calibration.projector.height;
  const std::vector<BoardPose> poses = MakeBoardPoses(calibration, options);
  const auto rays = CornerRays(calibration.camera);
  for (size_t i = 0; i < poses.size(); ++i) {
    set.poses.push_back(
        RenderBoardCaptureWithRays(calibration, poses[i], options, static_cast<int>(i), rays));
  }
  return set;
}

void WriteBoardPoses(const std::vector<BoardPose>& poses, const fs::path& path) {
  nlohmann::ordered_json out;
  out["format"] = "fringe-board-poses/1";
  out["frame"] = "X_cam = R X_board + T, mm";
  nlohmann::ordered_json list = nlohmann::ordered_json::array();
  for (size_t i = 0; i < poses.size(); ++i) {
    nlohmann::ordered_json p;
    p["name"] = PoseName(static_cast<int>(i));
    p["R"] = MatrixToJson(poses[i].R, "poses[" + std::to_string(i) + "].R");
    p["T"] = VectorToJson(poses[i].T, "poses[" + std::to_string(i) + "].T");
    list.push_back(p);
  }
  out["poses"] = list;
  WriteJsonFile(out, path);
}

std::vector<BoardPose> ReadBoardPoses(const fs::path& path) {
  const nlohmann::json root = ReadJsonFile(path);
  const std::string top = path.string() + ":";
  const nlohmann::json& list = Require(root, "poses", top);
  ExpectArray(list, KeyName(top, "poses"));
  std::vector<BoardPose> poses;
  for (size_t i = 0; i < list.size(); ++i) {
    const std::string name = IndexName(KeyName(top, "poses"), i);
    BoardPose p;
    p.R = AsMatrix3(Require(list[i], "R", name), KeyName(name, "R"));
    p.T = AsVector3(Require(list[i], "T", name), KeyName(name, "T"));
    poses.push_back(p);
  }
  return poses;
}

void SimulateBoardCaptures(const Calibration& calibration,
                           const BoardCaptureOptions& options,
                           const fs::path& folder,
                           const ProgressCallback& progress) {
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "board capture options: " << why;
  FRINGE_CHECK(calibration.IsValid(&why)) << "calibration: " << why;
  const std::vector<BoardPose> poses = MakeBoardPoses(calibration, options);
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (ec) FRINGE_THROW(IoError) << folder.string() << ": cannot create folder: " << ec.message();
  WriteBoardJson(options.board, folder / "board.json");
  {
    nlohmann::ordered_json captures;
    captures["format"] = "fringe-board-captures/1";
    captures["board"] = "board.json";
    captures["projector"] = {{"width", calibration.projector.width},
                             {"height", calibration.projector.height}};
    WriteJsonFile(captures, folder / "captures.json");
  }
  WriteCalibration(calibration, folder / "calibration_true.json");
  WriteBoardPoses(poses, folder / "poses_true.json");
  const std::vector<Eigen::Vector3d> rays = CornerRays(calibration.camera);
  for (size_t i = 0; i < poses.size(); ++i) {
    if (progress) progress("render board poses", static_cast<double>(i) / poses.size());
    const BoardCapture capture =
        RenderBoardCaptureWithRays(calibration, poses[i], options, static_cast<int>(i), rays);
    const fs::path dir = folder / capture.name;
    fs::create_directories(dir, ec);
    if (ec) FRINGE_THROW(IoError) << dir.string() << ": cannot create folder: " << ec.message();
    ScanManifest manifest;
    for (size_t k = 0; k < capture.images.size(); ++k) {
      const std::string file = ImageName(static_cast<int>(k));
      if (!cv::imwrite((dir / file).string(), capture.images[k])) {
        FRINGE_THROW(IoError) << (dir / file).string() << ": cannot write image";
      }
      manifest.images.push_back({file, capture.patterns[k]});
    }
    WriteScanManifest(manifest, dir / "scan.json");
  }
  if (progress) progress("render board poses", 1.0);
}

BoardCaptureSet LoadBoardCaptures(const fs::path& folder, const ProgressCallback& progress) {
  const fs::path captures_path = folder / "captures.json";
  if (!fs::exists(captures_path)) {
    FRINGE_THROW(IoError) << captures_path.string()
                          << ": missing (a board capture folder needs captures.json, see "
                             "docs/calibration.md)";
  }
  const nlohmann::json root = ReadJsonFile(captures_path);
  const std::string top = captures_path.string() + ":";
  ExpectObject(root, captures_path.string());
  const std::string format = AsString(Require(root, "format", top), KeyName(top, "format"));
  if (format != "fringe-board-captures/1") {
    FRINGE_THROW(FormatError) << KeyName(top, "format")
                              << ": expected \"fringe-board-captures/1\" (got \"" << format
                              << "\")";
  }
  BoardCaptureSet set;
  const fs::path board_file = AsString(Require(root, "board", top), KeyName(top, "board"));
  set.board = ReadBoardJson(board_file.is_absolute() ? board_file : folder / board_file);
  const nlohmann::json& projector = Require(root, "projector", top);
  const std::string pname = KeyName(top, "projector");
  set.projector_width =
      static_cast<int>(AsInteger(Require(projector, "width", pname), KeyName(pname, "width")));
  set.projector_height =
      static_cast<int>(AsInteger(Require(projector, "height", pname), KeyName(pname, "height")));
  if (set.projector_width <= 0 || set.projector_height <= 0) {
    FRINGE_THROW(FormatError) << pname << ": width and height must be > 0 (got "
                              << set.projector_width << "x" << set.projector_height << ")";
  }
  std::vector<fs::path> dirs;
  for (const auto& entry : fs::directory_iterator(folder)) {
    if (entry.is_directory() && fs::exists(entry.path() / "scan.json"))
      dirs.push_back(entry.path());
  }
  std::sort(dirs.begin(), dirs.end());
  if (dirs.empty()) {
    FRINGE_THROW(IoError) << folder.string()
                          << ": no pose folders (expected sub-folders holding scan.json)";
  }
  cv::Size size;
  for (size_t i = 0; i < dirs.size(); ++i) {
    if (progress) progress("load board poses", static_cast<double>(i) / dirs.size());
    const fs::path manifest_path = dirs[i] / "scan.json";
    const ScanManifest manifest = ReadScanManifest(manifest_path);
    BoardCapture capture;
    capture.name = dirs[i].filename().string();
    for (size_t k = 0; k < manifest.images.size(); ++k) {
      const fs::path file = manifest.images[k].file.is_absolute()
                                ? manifest.images[k].file
                                : dirs[i] / manifest.images[k].file;
      cv::Mat image = ReadCameraImage(file);
      if (size.area() == 0) size = image.size();
      if (image.size() != size ||
          (!capture.images.empty() && image.depth() != capture.images.front().depth())) {
        FRINGE_THROW(FormatError) << manifest_path.string() << ": images[" << k << "] ("
                                  << file.filename().string() << "): size " << image.cols << "x"
                                  << image.rows << " or depth differs from the first image ("
                                  << size.width << "x" << size.height << ")";
      }
      capture.images.push_back(std::move(image));
      capture.patterns.push_back(manifest.images[k].pattern);
    }
    set.poses.push_back(std::move(capture));
  }
  if (progress) progress("load board poses", 1.0);
  return set;
}

}  // namespace fringe
