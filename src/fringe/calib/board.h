// Calibration boards: description (fringe-board/1), model points and detection in a camera
// image (docs/calibration.md).
//
// Board frame: origin at the first feature (inner corner or circle centre), x along the
// columns, y along the rows, z = 0 on the board surface, z into the board (away from a camera
// that sees its printed side), millimetres.
#pragma once

#include <opencv2/core.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace fringe {

enum class BoardKind {
  kCheckerboard,  ///< squares of alternating albedo; features are the inner corners.
  kCircleGrid,    ///< dark circles on a light board, symmetric grid; features are centres.
};

/// "checkerboard", "circle-grid".
const char* ToString(BoardKind kind);
/// Inverse of ToString; throws InvalidArgumentError listing the names.
BoardKind ParseBoardKind(const std::string& name);

/// What a calibration board looks like.
struct BoardSpec {
  BoardKind kind = BoardKind::kCheckerboard;
  /// Features per row (inner corners of a checkerboard: squares per row - 1), >= 2.
  int cols = 9;
  /// Features per column, >= 2. cols != rows avoids the 90° labelling ambiguity.
  int rows = 6;
  double pitch_mm = 11.0;  ///< distance between neighbouring features, mm, > 0.
  /// Circle grid: circle diameter, mm, in (0, pitch_mm). 0 = pitch_mm / 2.
  double circle_diameter_mm = 0.0;
  /// White border around the pattern (beyond the outer squares / circles), mm, >= 0.
  double margin_mm = 11.0;
  double light_albedo = 0.85;  ///< reflectance of the light parts, (0, 1] (rendering only).
  double dark_albedo = 0.25;   ///< reflectance of squares / circles, [0, light) (rendering).

  bool IsValid(std::string* why) const;
  /// Number of features, cols·rows.
  int FeatureCount() const { return cols * rows; }
  /// Model points (x, y, 0) in board mm, row by row (the order detection returns).
  std::vector<cv::Point3f> ObjectPoints() const;
  /// Board extent in board coordinates (x0, y0, x1, y1), mm: pattern plus margin.
  cv::Vec4d Extent() const;
  /// Reflectance at board point (x, y) mm; 0 outside Extent() (the board is not there).
  double Albedo(double x_mm, double y_mm) const;
};

/// Reads / writes fringe-board/1 ({"format": "fringe-board/1", "kind": "checkerboard",
/// "cols": 9, "rows": 6, "pitch_mm": 11, ...}). Read throws IoError or FormatError naming the
/// file and key.
BoardSpec ReadBoardJson(const std::filesystem::path& path);
void WriteBoardJson(const BoardSpec& board, const std::filesystem::path& path);

/// How the corners of a checkerboard are refined after detection.
enum class CornerRefinement {
  kSubPix,         ///< cv::cornerSubPix (gradient orthogonality) only.
  kPointSymmetry,  ///< cornerSubPix, then the point-symmetry fit (docs/calibration.md).
  kHilbert,        ///< cornerSubPix, then the zero of the 2-D Hilbert (Riesz) transform.
};
const char* ToString(CornerRefinement refinement);
CornerRefinement ParseCornerRefinement(const std::string& name);

struct BoardDetectionOptions {
  CornerRefinement refinement = CornerRefinement::kPointSymmetry;
  /// Half size of the refinement windows, px; 0 = auto (0.3 × the feature spacing in the
  /// image, clamped to [3, 15]).
  int window_half_px = 0;
  /// Point symmetry: also fit a multiplicative illumination gradient across the window (the
  /// light of a projector or lamp falls off across the board; unmodelled it biases corners).
  bool illumination_gradient = true;
  /// Point symmetry / Hilbert: σ of a Gaussian applied to the image before the refinement, px
  /// (0 = none). A sharply focused corner spans about one pixel, and the interpolated image
  /// is then not shift invariant (the estimate locks towards pixel positions); a
  /// point-symmetric low-pass keeps the symmetry centre and removes that bias.
  double prefilter_sigma_px = 1.5;
  bool IsValid(std::string* why) const;
};

/// Features of a board found in one image.
struct BoardDetection {
  bool found = false;
  std::vector<cv::Point2f> points;  ///< cols·rows pixels, row by row; empty when not found.
  std::string message;              ///< why not found ("corners not found (9x6 expected)").
};

/// Detects `board` in `image` (CV_8UC1 or CV_16UC1; 16-bit is scaled to 8-bit for the
/// detector only, refinement runs on the original values): checkerboards by
/// cv::findChessboardCorners + refinement, circle grids by cv::findCirclesGrid (symmetric).
/// Not found is a result, not an error; InvalidArgumentError on a bad image type or options.
BoardDetection DetectBoard(const cv::Mat& image,
                           const BoardSpec& board,
                           const BoardDetectionOptions& options = {});

/// Point-symmetry refinement of checkerboard corners: around a corner c, an ideal corner
/// image (blurred by any point-symmetric PSF) satisfies I(c + d) = I(c - d); Gauss–Newton on
/// the bilinearly interpolated image minimises sum_d w(d)·(I(c + d) - I(c - d))² over the
/// (2h+1)² window with a Gaussian weight w of σ = h/2. With `illumination_gradient` the
/// residual is I(c + d) - I(c - d) - (g·d)(I(c + d) + I(c - d)) with a fitted gradient g
/// (1/px): a multiplicative light gradient then leaves the corner unbiased. `image`
/// CV_8UC1/CV_16UC1/CV_32FC1; corners updated in place; a corner that would move by more than
/// h/2 or leave the image is left unchanged. Returns the number of corners moved.
int RefineCornersPointSymmetry(const cv::Mat& image,
                               int window_half_px,
                               std::vector<cv::Point2f>* corners,
                               bool illumination_gradient = true);

/// 2-D Hilbert-transform refinement of checkerboard corners: the Riesz transform (the 2-D
/// Hilbert transform, kernel d/(2π|d|³)) of an image that is point-symmetric about c (a
/// checkerboard corner under any point-symmetric blur) vanishes at c in both components, since
/// the kernel is odd. Per corner, Newton iterations drive the windowed Riesz response
///   R(c) = Σ_d g(d)·d/|d|³·(I(c + d) - I(c - d))    (half window, Gaussian g of σ = h/2)
/// to zero, with its Jacobian from the interpolated image gradients. Same inputs and rules as
/// RefineCornersPointSymmetry.
int RefineCornersHilbert(const cv::Mat& image,
                         int window_half_px,
                         std::vector<cv::Point2f>* corners);

}  // namespace fringe
