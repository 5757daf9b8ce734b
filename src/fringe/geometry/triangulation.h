// Phase to coordinates for a fully calibrated camera + projector: each camera pixel sees one
// projector column (or row), which fixes the point on the pixel's viewing ray.
//
// Frames and units (DESIGN.md §2): camera frame, mm; projector coordinates in projector
// pixels with centres at integers (u = column, v = row), both lens distortions exact.
#pragma once

#include "fringe/geometry/camera.h"

#include <opencv2/core.hpp>

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

namespace fringe {

/// Which projector coordinate the fringes encode: the column u (fringes along x, the usual
/// choice with a horizontal baseline) or the row v (fringes along y, vertical baseline).
enum class ProjectorCoordinate { kColumn, kRow };

/// Options of Triangulator (and of TriangulateColumnRow for the depth range).
struct TriangulatorOptions {
  /// Points with camera depth z (mm) below this are invalid.
  double min_depth_mm = 1.0;
  /// Points with camera depth z (mm) above this are invalid.
  double max_depth_mm = 1e5;
  /// Degree of the per-pixel polynomial that inverts the projector distortion along the
  /// pixel's epipolar curve, 3 to 15. Memory: 4 + degree + 1 floats per camera pixel. With
  /// newton_step the polynomial is only the first guess (5 leaves <= 1.3e-5 px everywhere on
  /// a projector with k3 = 3.5); without, strong distortion needs 12 to 15 (the fit error
  /// falls by only ~3× per degree on such projectors).
  int polynomial_degree = 5;
  /// Allow one Newton step on the full projector model after the polynomial guess (about 50
  /// more operations and one division per pixel; vectorised for <= 5 distortion terms) on the
  /// camera rows that need it: a row whose pixels all meet tolerance_px with the polynomial
  /// alone skips the step (summary().step_rows counts the others). The error after the step
  /// is ~the square of the guess error in normalized units (~1e-8 px from a 0.1 px guess), so
  /// the result is exact for any distortion; off, the per-frame work is Horner + one division
  /// everywhere and the degree must carry all the accuracy.
  bool newton_step = true;
  /// Largest |u_d(result) - u| (projector pixels) the fast path may leave, checked at
  /// construction at the 2·degree + 1 interpolation nodes and midpoints along each pixel's
  /// curve (where the interpolation error peaks); pixels that miss it are solved by bracketed
  /// Newton iterations on the full model at run time instead.
  double tolerance_px = 1e-4;

  bool IsValid(std::string* why) const;
};

/// What the precomputation found (for reports and benchmarks).
struct TriangulatorSummary {
  long pixels = 0;              ///< camera pixels (H·W).
  long polynomial_pixels = 0;   ///< solved by the polynomial (fast path).
  long newton_pixels = 0;       ///< fit missed tolerance_px: solved by Newton at run time.
  long unusable_pixels = 0;     ///< ray never meets the projector image within the depth range.
  long step_rows = 0;           ///< camera rows whose fast path takes the Newton step.
  double max_fit_error_px = 0;  ///< largest checked |u_d(result) - u| on the fast path.
  size_t table_bytes = 0;       ///< memory of the per-pixel tables.
};

/// An organized point map: the named result of Triangulator::Triangulate.
struct PointMap {
  cv::Mat_<cv::Vec3f> xyz;  ///< H×W CV_32FC3, mm, camera frame; NaN where invalid.
  cv::Mat_<uint8_t> valid;  ///< H×W, 1 = point valid.
};

/// Camera + projector triangulation with everything that does not change between frames
/// precomputed per camera pixel.
///
/// The point z·r on the undistorted camera ray r = (x, y, 1) of a pixel maps to the
/// projector's undistorted normalized point t = (z·(Rr)_c + T_c) / (z·(Rr)_z + T_z), c = x for
/// columns, y for rows, which moves along the pixel's epipolar line; the measured distorted
/// projector coordinate u_d is a smooth monotonic function of t there. Per pixel, the inverse
/// t(u_d) is interpolated (Chebyshev–Lobatto nodes) by a polynomial over the part of the
/// epipolar curve inside the projector image, in front of it and within the depth range,
/// where the map is monotonic (the unfolded branch of the distortion, found by sampling the
/// curve and solving its exits from the image exactly). At run time, per pixel:
///   t0 = (u_d - c_p)/f_p + P((u_d - m)·h)            (Horner, degree 5 by default)
///   [one Newton step t = t0 - (u_d(t0) - u_d)/u_d'(t0) on the full projector model, on the
///    rows where the polynomial alone misses tolerance_px]
///   z = (T_c - t·T_z) / (t·(Rr)_z - (Rr)_c),  xyz = z·r   (the step folded into this division)
/// vectorised, parallel over rows, without allocation. Tables: (4 + degree + 1) floats per
/// camera pixel (40 bytes by default).
///
/// Exactness: |u_d(xyz) - u_d| <= tolerance_px (1e-4 projector px) at every construction check
/// (the largest found is summary().max_fit_error_px: 1.2e-5 px with the step on a projector
/// with k3 = 3.46, 7e-5 px without it on the mild one of the built-in scenes); pixels whose
/// fast path misses it are solved by bracketed Newton
/// iterations on the full model to 1e-9 px. The range error is then at most
/// |dr/du|·tolerance_px (see RangeDerivative), plus float rounding of the input and output.
/// The const members may run concurrently on one Triangulator.
class Triangulator {
 public:
  /// Precomputes per camera pixel everything that does not change between frames (camera
  /// rays, the epipolar relation to the projector, the inverse of the projector distortion
  /// along each pixel's epipolar curve). Throws InvalidArgumentError on an invalid calibration
  /// or options.
  Triangulator(const Calibration& calibration,
               ProjectorCoordinate coordinate,
               const TriangulatorOptions& options = {});

  /// xyz (H×W CV_32FC3, mm, camera frame) of each camera pixel from the projector coordinate
  /// it sees (`projector_coord` H×W float, projector pixels, NaN = invalid; `valid_in` H×W
  /// 0/1, or empty for all valid). Pixels where the triangulation fails (ray parallel to the
  /// projector plane, depth outside the range, coordinate outside the projector) get NaN and
  /// valid 0. Writes into caller-owned buffers (allocates only when sized wrong); `valid_out`
  /// may be null. Throws InvalidArgumentError when the inputs are not H×W of the camera.
  void Triangulate(const cv::Mat_<float>& projector_coord,
                   const cv::Mat_<uint8_t>& valid_in,
                   cv::Mat_<cv::Vec3f>* xyz,
                   cv::Mat_<uint8_t>* valid_out) const;
  /// As above, returning new buffers.
  PointMap Triangulate(const cv::Mat_<float>& projector_coord,
                       const cv::Mat_<uint8_t>& valid_in = cv::Mat_<uint8_t>()) const;

  /// One camera row of Triangulate's inputs and outputs (`coord` W floats, projector
  /// pixels, NaN = invalid; `valid_in` W bytes or null = all valid; `xyz` 3·W floats;
  /// `valid_out` W bytes or null).
  struct TriangulationRow {
    const float* coord;
    const uint8_t* valid_in;
    float* xyz;
    uint8_t* valid_out;
  };
  /// Rows [row_begin, row_end) of Triangulate, serially, for callers with their own parallel
  /// loop that keep a row's inputs in cache: `rows(y)` gives row y's buffers.
  void TriangulateRows(int row_begin,
                       int row_end,
                       const std::function<TriangulationRow(int y)>& rows) const;

  /// Only the listed pixels (indices y·W + x; `coords[i]` is pixel indices[i]'s projector
  /// coordinate, NaN = invalid) into maps already sized H×W (`valid_out` may be null): what
  /// Triangulate writes there for those pixels, for callers that revise a few pixels after a
  /// full pass. Throws InvalidArgumentError on wrong sizes or an index outside the camera.
  void TriangulatePixels(std::span<const int> indices,
                         std::span<const float> coords,
                         cv::Mat_<cv::Vec3f>* xyz,
                         cv::Mat_<uint8_t>* valid_out) const;

  /// d(range along the camera ray)/d(projector coordinate), mm per projector pixel, per
  /// camera pixel at the given xyz (H×W CV_32FC3, mm, camera frame), signed; NaN where xyz is
  /// NaN. For the noise law: sigma_range = |dr/du|·sigma_u.
  cv::Mat_<float> RangeDerivative(const cv::Mat_<cv::Vec3f>& xyz) const;

  const Calibration& calibration() const { return calibration_; }
  ProjectorCoordinate coordinate() const { return coordinate_; }
  const TriangulatorOptions& options() const { return options_; }
  const TriangulatorSummary& summary() const { return summary_; }

 private:
  struct NewtonPixel {
    int x;               ///< column of the camera pixel.
    double t_lo, t_hi;   ///< bracket of t (projector undistorted normalized coordinate).
    double alpha, beta;  ///< epipolar line: other coordinate = alpha + beta·t.
  };

  struct RunContext;  // the projector model and kernels of one run-time call

  void Precompute();
  /// Columns [x0, x1) of camera row y; the pointers of `row` address column x0.
  void TriangulateSpan(
      const RunContext& context, int y, int x0, int x1, const TriangulationRow& row) const;
  void TriangulateRows(const cv::Mat_<float>& projector_coord,
                       const cv::Mat_<uint8_t>& valid_in,
                       int row_begin,
                       int row_end,
                       cv::Mat_<cv::Vec3f>* xyz,
                       cv::Mat_<uint8_t>* valid_out) const;

  Calibration calibration_;
  ProjectorCoordinate coordinate_;
  TriangulatorOptions options_;
  TriangulatorSummary summary_;
  int width_ = 0;
  int height_ = 0;
  int planes_ = 0;
  /// planes_ planes of H×W floats: ray correction x, y (ray = linear pixel model + it),
  /// domain centre m and inverse half-width h (projector px), polynomial coefficients c0..cD
  /// (monomials of s = (u_d - m)·h, s in [-1, 1]). m = NaN marks an unusable pixel.
  std::vector<float> table_;
  /// Pixels solved by Newton at run time, by row: row y owns
  /// newton_[newton_row_start_[y] .. newton_row_start_[y + 1]).
  std::vector<NewtonPixel> newton_;
  std::vector<int> newton_row_start_;
  /// Per camera row: 1 = the fast path takes the Newton step (the polynomial alone misses
  /// tolerance_px somewhere in the row), 0 = Horner + one division.
  std::vector<uint8_t> row_steps_;
};

/// Both projector coordinates known (u columns, v rows; H×W float projector pixels, NaN =
/// invalid; `valid_in` H×W 0/1 or empty): the point closest to the camera ray and the
/// projector ray (projector pixel undistorted exactly) in the least-squares sense, the
/// midpoint of their common perpendicular. Invalid (NaN, valid 0) where a ray cannot be
/// undistorted, the rays are parallel, the point is behind either device, outside the depth
/// range of `options` or (u, v) outside the projector. Slow path (iterative undistortion per
/// pixel), parallel over rows. Throws InvalidArgumentError on an invalid calibration or sizes.
void TriangulateColumnRow(const Calibration& calibration,
                          const cv::Mat_<float>& u,
                          const cv::Mat_<float>& v,
                          const cv::Mat_<uint8_t>& valid_in,
                          cv::Mat_<cv::Vec3f>* xyz,
                          cv::Mat_<uint8_t>* valid_out,
                          const TriangulatorOptions& options = {});

}  // namespace fringe
