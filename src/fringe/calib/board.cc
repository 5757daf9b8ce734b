#include "fringe/calib/board.h"

#include "fringe/core/error.h"
#include "fringe/core/names.h"
#include "fringe/io/json_util.h"

#include <Eigen/Dense>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>

namespace fringe {
namespace {

using namespace io_internal;
constexpr std::string_view kBoardFormat = "fringe-board/1";

// Bilinear sample of a float image; false outside [0, W-1] × [0, H-1].
bool Sample(const cv::Mat_<float>& img, double x, double y, double* value) {
  if (!(x >= 0 && y >= 0 && x <= img.cols - 1 && y <= img.rows - 1)) return false;
  const int x0 = std::min(static_cast<int>(x), img.cols - 2);
  const int y0 = std::min(static_cast<int>(y), img.rows - 2);
  const double fx = x - x0;
  const double fy = y - y0;
  const float* r0 = img[y0];
  const float* r1 = img[y0 + 1];
  *value =
      (1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x0 + 1]) + fy * ((1 - fx) * r1[x0] + fx * r1[x0 + 1]);
  return true;
}

int AutoWindow(const std::vector<cv::Point2f>& points, int cols) {
  double spacing = 1e9;
  for (size_t i = 0; i + 1 < points.size(); ++i) {
    if ((i + 1) % cols == 0) continue;
    spacing = std::min(spacing, static_cast<double>(cv::norm(points[i + 1] - points[i])));
  }
  return std::clamp(static_cast<int>(std::lround(0.3 * spacing)), 3, 15);
}

}  // namespace

namespace {

constexpr NamedValue<BoardKind> kBoardKindNames[] = {{BoardKind::kCheckerboard, "checkerboard"},
                                                     {BoardKind::kCircleGrid, "circle-grid"}};
constexpr NamedValue<CornerRefinement> kCornerRefinementNames[] = {
    {CornerRefinement::kSubPix, "subpix"},
    {CornerRefinement::kPointSymmetry, "point-symmetry"},
    {CornerRefinement::kHilbert, "hilbert"}};

}  // namespace

const char* ToString(BoardKind kind) { return NameOf(kBoardKindNames, kind); }

BoardKind ParseBoardKind(const std::string& name) {
  return ParseName(kBoardKindNames, name, "board kind");
}

const char* ToString(CornerRefinement refinement) {
  return NameOf(kCornerRefinementNames, refinement);
}

CornerRefinement ParseCornerRefinement(const std::string& name) {
  return ParseName(kCornerRefinementNames, name, "corner refinement");
}

bool BoardSpec::IsValid(std::string* why) const {
  std::ostringstream s;
  if (cols < 2 || rows < 2 || cols > 1000 || rows > 1000) {
    s << "cols, rows: must be in [2, 1000] (got " << cols << "x" << rows << ")";
    return Fail(why, s.str());
  }
  if (!(std::isfinite(pitch_mm) && pitch_mm > 0)) {
    s << "pitch_mm: must be finite and > 0 (got " << pitch_mm << ")";
    return Fail(why, s.str());
  }
  if (!(std::isfinite(circle_diameter_mm) && circle_diameter_mm >= 0 &&
        circle_diameter_mm < pitch_mm)) {
    s << "circle_diameter_mm: must be in [0, pitch_mm) (got " << circle_diameter_mm << ")";
    return Fail(why, s.str());
  }
  if (!(std::isfinite(margin_mm) && margin_mm >= 0)) {
    s << "margin_mm: must be finite and >= 0 (got " << margin_mm << ")";
    return Fail(why, s.str());
  }
  if (!(light_albedo > 0 && light_albedo <= 1 && dark_albedo >= 0 && dark_albedo < light_albedo)) {
    s << "albedo: expected 0 <= dark_albedo < light_albedo <= 1 (got " << dark_albedo << ", "
      << light_albedo << ")";
    return Fail(why, s.str());
  }
  return true;
}

std::vector<cv::Point3f> BoardSpec::ObjectPoints() const {
  std::vector<cv::Point3f> points;
  points.reserve(FeatureCount());
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      points.emplace_back(static_cast<float>(c * pitch_mm), static_cast<float>(r * pitch_mm), 0.f);
    }
  }
  return points;
}

cv::Vec4d BoardSpec::Extent() const {
  // Checkerboard squares reach one pitch beyond the outer corners; circles half a pitch.
  const double pattern = kind == BoardKind::kCheckerboard ? pitch_mm : 0.5 * pitch_mm;
  const double e = pattern + margin_mm;
  return {-e, -e, (cols - 1) * pitch_mm + e, (rows - 1) * pitch_mm + e};
}

double BoardSpec::Albedo(double x, double y) const {
  const cv::Vec4d e = Extent();
  if (x < e[0] || y < e[1] || x > e[2] || y > e[3]) return 0.0;
  if (kind == BoardKind::kCheckerboard) {
    const double a = std::floor(x / pitch_mm) + 1;  // square column, 0..cols inside
    const double b = std::floor(y / pitch_mm) + 1;
    if (a < 0 || b < 0 || a > cols || b > rows) return light_albedo;
    return (static_cast<long>(a + b) % 2 == 0) ? dark_albedo : light_albedo;
  }
  const double d = circle_diameter_mm > 0 ? circle_diameter_mm : 0.5 * pitch_mm;
  const double c = std::clamp(std::round(x / pitch_mm), 0.0, cols - 1.0);
  const double r = std::clamp(std::round(y / pitch_mm), 0.0, rows - 1.0);
  const double dx = x - c * pitch_mm;
  const double dy = y - r * pitch_mm;
  return dx * dx + dy * dy <= 0.25 * d * d ? dark_albedo : light_albedo;
}

BoardSpec ReadBoardJson(const std::filesystem::path& path) {
  const nlohmann::json root = ReadJsonFile(path);
  const std::string top = path.string() + ":";
  ExpectObject(root, path.string());
  const std::string format = AsString(Require(root, "format", top), KeyName(top, "format"));
  if (format != kBoardFormat) {
    FRINGE_THROW(FormatError) << KeyName(top, "format") << ": expected \"" << kBoardFormat
                              << "\" (got \"" << format << "\")";
  }
  BoardSpec board;
  const std::string kind = AsString(Require(root, "kind", top), KeyName(top, "kind"));
  try {
    board.kind = ParseBoardKind(kind);
  } catch (const InvalidArgumentError& e) {
    FRINGE_THROW(FormatError) << KeyName(top, "kind") << ": " << e.what();
  }
  board.cols = static_cast<int>(AsInteger(Require(root, "cols", top), KeyName(top, "cols")));
  board.rows = static_cast<int>(AsInteger(Require(root, "rows", top), KeyName(top, "rows")));
  board.pitch_mm = AsFiniteNumber(Require(root, "pitch_mm", top), KeyName(top, "pitch_mm"));
  if (const auto* v = Find(root, "circle_diameter_mm")) {
    board.circle_diameter_mm = AsFiniteNumber(*v, KeyName(top, "circle_diameter_mm"));
  }
  if (const auto* v = Find(root, "margin_mm")) {
    board.margin_mm = AsFiniteNumber(*v, KeyName(top, "margin_mm"));
  }
  if (const auto* v = Find(root, "light_albedo")) {
    board.light_albedo = AsFiniteNumber(*v, KeyName(top, "light_albedo"));
  }
  if (const auto* v = Find(root, "dark_albedo")) {
    board.dark_albedo = AsFiniteNumber(*v, KeyName(top, "dark_albedo"));
  }
  std::string why;
  if (!board.IsValid(&why)) FRINGE_THROW(FormatError) << path.string() << ": " << why;
  return board;
}

void WriteBoardJson(const BoardSpec& board, const std::filesystem::path& path) {
  std::string why;
  FRINGE_CHECK(board.IsValid(&why)) << path.string() << ": invalid board: " << why;
  nlohmann::ordered_json out;
  out["format"] = kBoardFormat;
  out["kind"] = ToString(board.kind);
  out["cols"] = board.cols;
  out["rows"] = board.rows;
  out["pitch_mm"] = board.pitch_mm;
  if (board.kind == BoardKind::kCircleGrid) out["circle_diameter_mm"] = board.circle_diameter_mm;
  out["margin_mm"] = board.margin_mm;
  out["light_albedo"] = board.light_albedo;
  out["dark_albedo"] = board.dark_albedo;
  WriteJsonFile(out, path);
}

bool BoardDetectionOptions::IsValid(std::string* why) const {
  if (!(prefilter_sigma_px >= 0 && prefilter_sigma_px <= 10)) {
    if (why != nullptr) *why = "prefilter_sigma_px: must be in [0, 10]";
    return false;
  }
  if (window_half_px < 0 || window_half_px > 50) {
    if (why != nullptr) {
      *why = "window_half_px: must be in [0, 50] (got " + std::to_string(window_half_px) + ")";
    }
    return false;
  }
  return true;
}

namespace {

// Shared Newton/Gauss–Newton loop over the half window of pairs (d, -d). kSymmetry minimises
// Σ w (I(c+d) - I(c-d))²; kRiesz solves Σ w d/|d|³ (I(c+d) - I(c-d)) = 0.
enum class SymmetryFit { kLeastSquares, kRiesz };

int RefineSymmetric(const cv::Mat& image,
                    int window_half_px,
                    SymmetryFit fit,
                    bool gradient,
                    std::vector<cv::Point2f>* corners) {
  FRINGE_CHECK(corners != nullptr);
  FRINGE_CHECK(window_half_px >= 2) << "corner refinement window half size " << window_half_px;
  cv::Mat_<float> img;
  image.convertTo(img, CV_32F);
  cv::Mat_<float> gx, gy;
  cv::Sobel(img, gx, CV_32F, 1, 0, 1, 0.5);  // central difference (I(x+1) - I(x-1)) / 2
  cv::Sobel(img, gy, CV_32F, 0, 1, 1, 0.5);
  const int h = window_half_px;
  const double sigma = 0.5 * h;
  int moved = 0;
  for (cv::Point2f& corner : *corners) {
    Eigen::Vector2d c(corner.x, corner.y);
    const Eigen::Vector2d c0 = c;
    Eigen::Vector2d g = Eigen::Vector2d::Zero();  // relative illumination gradient, 1/px
    bool ok = true;
    for (int iter = 0; iter < 20 && ok; ++iter) {
      // Least squares: unknowns (c, g), g the relative illumination gradient across the
      // window (light falling off, vignetting): a multiplicative gradient makes the pair
      // I(c±d) = ā(c±d)·L·(1 ± g·d), so r = I(c+d) - I(c-d) - (g·d)(I(c+d) + I(c-d)) vanishes
      // at the true corner for a point-symmetric albedo whatever the gradient. Without g the
      // gradient biases the corner by a fraction of its relative change across the window.
      Eigen::Matrix4d jtj = Eigen::Matrix4d::Zero();
      Eigen::Vector4d jtr = Eigen::Vector4d::Zero();
      Eigen::Matrix2d kj = Eigen::Matrix2d::Zero();
      Eigen::Vector2d kr = Eigen::Vector2d::Zero();
      // Half of the symmetric window suffices: the pair (d, -d) appears once.
      for (int dy = 0; dy <= h && ok; ++dy) {
        for (int dx = -h; dx <= h; ++dx) {
          if (dy == 0 && dx <= 0) continue;
          double a, b, gax, gay, gbx, gby;
          if (!Sample(img, c.x() + dx, c.y() + dy, &a) ||
              !Sample(img, c.x() - dx, c.y() - dy, &b) ||
              !Sample(gx, c.x() + dx, c.y() + dy, &gax) ||
              !Sample(gy, c.x() + dx, c.y() + dy, &gay) ||
              !Sample(gx, c.x() - dx, c.y() - dy, &gbx) ||
              !Sample(gy, c.x() - dx, c.y() - dy, &gby)) {
            ok = false;
            break;
          }
          const double w = std::exp(-(dx * dx + dy * dy) / (2 * sigma * sigma));
          if (fit == SymmetryFit::kLeastSquares) {
            const double gd = g.x() * dx + g.y() * dy;
            const double r = a - b - gd * (a + b);
            Eigen::Vector4d j;
            j << (1 - gd) * gax - (1 + gd) * gbx, (1 - gd) * gay - (1 + gd) * gby, -dx * (a + b),
                -dy * (a + b);
            jtj += w * j * j.transpose();
            jtr += w * j * r;
          } else {
            // Riesz kernel d/|d|³ (odd): response R = Σ k (a - b), Jacobian Σ k jᵀ.
            const Eigen::Vector2d j(gax - gbx, gay - gby);
            const double r2 = dx * dx + dy * dy;
            const Eigen::Vector2d k = w * Eigen::Vector2d(dx, dy) / (r2 * std::sqrt(r2));
            kj += k * j.transpose();
            kr += k * (a - b);
          }
        }
      }
      Eigen::Vector2d step;
      if (fit == SymmetryFit::kLeastSquares) {
        Eigen::LDLT<Eigen::Matrix4d> ldlt(jtj);
        if (!ok || ldlt.info() != Eigen::Success ||
            !(jtj.topLeftCorner<2, 2>().determinant() > 1e-12)) {
          ok = false;
          break;
        }
        Eigen::Vector4d delta = Eigen::Vector4d::Zero();
        if (gradient) {
          delta = -ldlt.solve(jtr);
        } else {
          delta.head<2>() = -jtj.topLeftCorner<2, 2>().ldlt().solve(jtr.head<2>());
        }
        if (!delta.allFinite()) {
          ok = false;
          break;
        }
        step = delta.head<2>();
        g += delta.tail<2>();
      } else {
        if (!ok || std::abs(kj.determinant()) < 1e-12) {
          ok = false;
          break;
        }
        step = -kj.partialPivLu().solve(kr);
      }
      c += step;
      if ((c - c0).norm() > 0.5 * h) ok = false;
      if (step.norm() < 1e-4) break;
    }
    if (ok) {
      corner = cv::Point2f(static_cast<float>(c.x()), static_cast<float>(c.y()));
      ++moved;
    }
  }
  return moved;
}

}  // namespace

int RefineCornersPointSymmetry(const cv::Mat& image,
                               int window_half_px,
                               std::vector<cv::Point2f>* corners,
                               bool illumination_gradient) {
  return RefineSymmetric(
      image, window_half_px, SymmetryFit::kLeastSquares, illumination_gradient, corners);
}

int RefineCornersHilbert(const cv::Mat& image,
                         int window_half_px,
                         std::vector<cv::Point2f>* corners) {
  return RefineSymmetric(image, window_half_px, SymmetryFit::kRiesz, false, corners);
}

BoardDetection DetectBoard(const cv::Mat& image,
                           const BoardSpec& board,
                           const BoardDetectionOptions& options) {
  std::string why;
  FRINGE_CHECK(board.IsValid(&why)) << "board: " << why;
  FRINGE_CHECK(options.IsValid(&why)) << "board detection options: " << why;
  FRINGE_CHECK(!image.empty() && image.channels() == 1 &&
               (image.depth() == CV_8U || image.depth() == CV_16U))
      << "board image: expected a non-empty CV_8UC1 or CV_16UC1 image (got type " << image.type()
      << ")";
  cv::Mat gray8;
  if (image.depth() == CV_16U) {
    double max_value = 0;
    cv::minMaxLoc(image, nullptr, &max_value);
    image.convertTo(gray8, CV_8U, max_value > 0 ? 255.0 / max_value : 1.0);
  } else {
    gray8 = image;
  }
  BoardDetection result;
  const cv::Size size(board.cols, board.rows);
  std::vector<cv::Point2f> points;
  if (board.kind == BoardKind::kCheckerboard) {
    const bool found = cv::findChessboardCorners(
        gray8, size, points, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
    if (!found || static_cast<int>(points.size()) != board.FeatureCount()) {
      result.message = "corners not found (" + std::to_string(board.cols) + "x" +
                       std::to_string(board.rows) + " inner corners expected)";
      return result;
    }
    const int h =
        options.window_half_px > 0 ? options.window_half_px : AutoWindow(points, board.cols);
    cv::Mat_<float> img32;
    image.convertTo(img32, CV_32F);
    cv::cornerSubPix(img32,
                     points,
                     cv::Size(h, h),
                     cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-4));
    cv::Mat_<float> smooth = img32;
    if (options.prefilter_sigma_px > 0 && options.refinement != CornerRefinement::kSubPix) {
      cv::GaussianBlur(img32, smooth, cv::Size(), options.prefilter_sigma_px);
    }
    if (options.refinement == CornerRefinement::kPointSymmetry) {
      RefineCornersPointSymmetry(smooth, h, &points, options.illumination_gradient);
    } else if (options.refinement == CornerRefinement::kHilbert) {
      RefineCornersHilbert(smooth, h, &points);
    }
  } else {
    const bool found = cv::findCirclesGrid(gray8, size, points, cv::CALIB_CB_SYMMETRIC_GRID);
    if (!found || static_cast<int>(points.size()) != board.FeatureCount()) {
      result.message = "circles not found (" + std::to_string(board.cols) + "x" +
                       std::to_string(board.rows) + " grid expected)";
      return result;
    }
  }
  result.found = true;
  result.points = std::move(points);
  return result;
}

}  // namespace fringe
