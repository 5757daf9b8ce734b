// The reconstruction engine: images + calibration in, metric point map out.
//
//   images ──decode──▶ absolute phase Φ of the primary axis (decode/decoder.h: phase,
//                      unwrapping, fringe-order checks; no calibration needed)
//          ──geometry──▶ projector coordinate u = Φ·W_p/(2π·periods) ──▶ xyz (camera, mm)
//          ──point filters──▶ predicted-noise limit, gross-outlier budget
//
// A hierarchical scan is decoded in a single pass over the rows, each block of rows
// triangulated while it is in cache; the fringe-order checks then revise only the pixels
// they change.
#pragma once

#include "fringe/core/progress.h"
#include "fringe/decode/decoder.h"
#include "fringe/geometry/camera.h"
#include "fringe/geometry/telecentric.h"
#include "fringe/geometry/triangulation.h"

#include <opencv2/core.hpp>

#include <atomic>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace fringe {

struct Scan;

/// Stage point filters: drop points by their predicted noise (off by default).
struct PointFilterOptions {
  /// > 0: drop points whose predicted along-ray noise σ_r (noise law with the measured B and
  /// σ_I, exact triangulation derivative) exceeds this, mm. 0 (default): keep them; their
  /// noise is what the law predicts, but at grazing illumination it can exceed a scanner's
  /// outlier limit.
  double max_point_sigma_mm = 0.0;
  /// > 0: the gross-outlier budget. With Gaussian errors of the predicted σ_r (as for
  /// max_point_sigma_mm, with the measured B), a point is more than `gross_mm` off with
  /// probability erfc(gross_mm/(√2·σ_r)); points are dropped in order of decreasing σ_r until
  /// the expected fraction of such points among those kept is at most this: the fewest drops
  /// that meet it (grazing, dim pixels go first). With a budget, the growth candidates and the
  /// Gray-code contrast use their noise limits alone (5·sqrt(2/N)·σ_I and 2.5 σ_I, see
  /// DecodeOptions::noise_limited_thresholds), since the budget drops the noisy points they
  /// add. DESIGN §4 asks for 1e-5 at 1 mm on the virtual scanner; pass about half of it
  /// (5e-6): the measured B is noisy, and the points kept near the cut are those whose B came
  /// out high (there the gross count is 1.5-2x the estimate). A scanner whose ordinary noise
  /// is a fair fraction of gross_mm loses most of its points: 0 (default) keeps every point.
  /// Ignored for a telecentric projector and without a σ_I (FTP, 2+1).
  double max_gross_fraction = 0.0;
  double gross_mm = 1.0;  ///< the distance of max_gross_fraction, mm; > 0. Default 1.

  bool IsValid(std::string* why) const;
};

/// Options of the whole reconstruction, one member per stage, each composed whole.
struct ReconstructOptions {
  /// Stages phase, unwrap and order checks: images → absolute phase (decode/decoder.h).
  /// decode.all_axes: with both axes decoded, triangulate from column and row by least
  /// squares (slower) instead of from the column alone. decode.noise_limited_thresholds is
  /// set when filters.max_gross_fraction > 0 (see there).
  DecodeOptions decode;
  /// Stage triangulate.
  TriangulatorOptions triangulation;
  /// When most camera rows need the Newton step after the triangulation.polynomial_degree
  /// guess (a strongly distorted projector), try a degree-3 guess before the step and keep it
  /// when every pixel still meets the tolerance without the run-time Newton fallback (a 20 %
  /// smaller per-pixel table). Mild projectors need no step at the default degree, which is
  /// cheaper still (Horner + one division per pixel).
  bool economical_triangulation = true;
  /// Stage point filters.
  PointFilterOptions filters;

  bool IsValid(std::string* why) const;
};

/// Wall time of each stage of one reconstruction, milliseconds.
/// The single pass (decode_pass.h) counts phase and hierarchical unwrapping as phase_ms; the
/// fused path counts the triangulation of its row blocks there too.
struct StageTimes {
  double phase_ms = 0, unwrap_ms = 0, repair_ms = 0, triangulate_ms = 0, filter_ms = 0,
         total_ms = 0;
};

/// Stage triangulate: how the points were made.
struct TriangulationSummary {
  /// "fused" (row blocks triangulated in the single pass, then the revised pixels), "rows"
  /// (after decoding), "telecentric" or "column-row" (both axes, least squares).
  const char* path = "";
  long points = 0;          ///< valid points it made (before the point filters).
  long revised_pixels = 0;  ///< fused: pixels triangulated again after the order checks.
};

/// Stage point filters: what they dropped.
struct PointFilterSummary {
  long noisy_points = 0;        ///< dropped by max_point_sigma_mm.
  long budget_points = 0;       ///< dropped by max_gross_fraction.
  double expected_gross = 0.0;  ///< expected points > gross_mm off among those kept.
};

/// What the stages after decoding report (decoding's own summary is in decoded.summary).
struct ReconstructionSummary {
  TriangulationSummary triangulation;
  PointFilterSummary filters;
  StageTimes times;
  long points = 0;  ///< valid 3D points of the result.
};

/// Result of a reconstruction: the decoded maps and their summary, the points, and the
/// summary of the later stages. Reusing the object for the next frame reuses its maps.
struct Reconstruction {
  DecodedScan decoded;      ///< absolute phase, modulation, texture; decoded.summary.
  cv::Mat_<cv::Vec3f> xyz;  ///< H×W, mm, camera frame; NaN where invalid.
  cv::Mat_<uint8_t> valid;  ///< H×W, 1 = a 3D point.
  ReconstructionSummary summary;
};

/// One line per stage: method, σ_I, unwrapping counts, points, dropped points and times.
std::string BriefReport(const Reconstruction& reconstruction);

/// The scratch buffers of the stages (row coordinates per thread, revised pixels, coordinate
/// maps), kept between frames: a studio or a binding that reconstructs frame after frame
/// passes the same workspace each time. Not thread-safe: one workspace per concurrent call.
class ReconstructionWorkspace {
 public:
  ReconstructionWorkspace();
  ~ReconstructionWorkspace();
  ReconstructionWorkspace(ReconstructionWorkspace&&) noexcept;
  ReconstructionWorkspace& operator=(ReconstructionWorkspace&&) noexcept;

 private:
  friend class Reconstructor;
  struct Buffers;
  std::unique_ptr<Buffers> buffers_;
};

/// A scanner for one calibration and one pattern sequence: plans the decoding and
/// precomputes the geometry once, then reconstructs frame after frame.
class Reconstructor {
 public:
  /// Throws InvalidArgumentError for an invalid calibration or options, or patterns that
  /// cannot be decoded (see PlanScan).
  Reconstructor(const Calibration& calibration,
                std::span<const PatternSpec> patterns,
                const ReconstructOptions& options = {});
  ~Reconstructor();
  Reconstructor(Reconstructor&&) noexcept;
  Reconstructor& operator=(Reconstructor&&) noexcept;

  /// images: one per pattern, in pattern order, CV_8UC1 or CV_16UC1, camera size. Reuses
  /// `out`'s maps and `workspace`'s buffers. Runs the stages phase → unwrap → order checks →
  /// triangulate → point filters, fused into the single pass where it applies (see
  /// UsesFusedPath). Throws InvalidArgumentError on a count, size or depth mismatch, naming
  /// the image.
  void Reconstruct(std::span<const cv::Mat> images,
                   ReconstructionWorkspace* workspace,
                   Reconstruction* out,
                   const ProgressCallback& progress = {}) const;
  /// As above with a workspace of its own (allocated per call).
  void Reconstruct(std::span<const cv::Mat> images,
                   Reconstruction* out,
                   const ProgressCallback& progress = {}) const;

  /// Whether images of this depth (8 or 16) take the fused path: decoded by the single pass
  /// with each block of rows triangulated while in cache.
  bool UsesFusedPath(int bit_depth) const;

  const ScanPlan& plan() const { return decoder_.plan(); }
  const Decoder& decoder() const { return decoder_; }
  const Calibration& calibration() const { return calibration_; }
  /// The pinhole-projector triangulator. Throws InvalidArgumentError for a telecentric
  /// projector (which has its own, see telecentric.h).
  const Triangulator& triangulator() const;
  /// Projector extent (width for x, height for y) along the primary axis, pixels.
  int primary_extent() const;

 private:
  // The stages after decoding (reconstruct.cc).
  void ReconstructFused(std::span<const cv::Mat> images,
                        ReconstructionWorkspace::Buffers* buffers,
                        Reconstruction* out,
                        Progress* progress) const;
  void TriangulateStage(ReconstructionWorkspace::Buffers* buffers, Reconstruction* out) const;
  void FilterPointsStage(Reconstruction* out) const;
  /// Drops the points of largest predicted noise while the expected fraction of gross
  /// outliers exceeds options.filters.max_gross_fraction (see reconstruct.cc).
  void DropForGrossBudget(Reconstruction* out) const;
  /// Triangulates rows [y0, y1) of the primary axis' absolute phase; returns their points.
  long TriangulateRows(int y0,
                       int y1,
                       ReconstructionWorkspace::Buffers* buffers,
                       Reconstruction* out) const;

  Calibration calibration_;
  ReconstructOptions options_;
  Decoder decoder_;
  std::unique_ptr<Triangulator> triangulator_;
  std::unique_ptr<TelecentricTriangulator> telecentric_;  ///< projector_lens kTelecentric.
  float coordinate_scale_ = 0.0f;  ///< projector coordinate per radian of the primary axis.
};

/// Loads nothing: reconstructs an already loaded scan (see io/scan.h LoadScan).
Reconstruction ReconstructScan(const Scan& scan,
                               const ReconstructOptions& options = {},
                               const ProgressCallback& progress = {});

/// Noise law of DESIGN.md §4 mapped to range: per pixel the predicted standard deviation of
/// the along-ray error, σ_r = |dr/du|·σ_u with σ_u = (extent/periods)·sqrt(2/N)·σ_I/(2π·B).
/// `modulation` is B in the images' units (the true B for simulated scans); pixels without a
/// finite xyz or with B <= 0 get NaN.
cv::Mat_<float> PredictRangeSigma(const Reconstructor& reconstructor,
                                  const cv::Mat_<cv::Vec3f>& xyz,
                                  const cv::Mat_<float>& modulation,
                                  double sigma_intensity);

}  // namespace fringe
