// The end-to-end scanner: images + calibration in, metric point map out.
//
//   images ──phase──▶ wrapped phase, modulation, offset (per sinusoid group)
//          ──unwrap──▶ absolute phase of the finest group (hierarchical or Gray code)
//          ──repair──▶ isolated fringe-order errors fixed by spatial consistency
//          ──geometry──▶ projector coordinate ──▶ xyz (camera frame, mm)
#pragma once

#include "fringe/core/progress.h"
#include "fringe/geometry/camera.h"
#include "fringe/geometry/telecentric.h"
#include "fringe/geometry/triangulation.h"
#include "fringe/phase/phase_method.h"
#include "fringe/phase/phase_shift.h"
#include "fringe/pipeline/scan_plan.h"
#include "fringe/unwrap/gray_code.h"
#include "fringe/unwrap/marker.h"
#include "fringe/unwrap/order_consistency.h"
#include "fringe/unwrap/order_growth.h"
#include "fringe/unwrap/order_outliers.h"
#include "fringe/unwrap/spatial.h"
#include "fringe/unwrap/temporal.h"

#include <opencv2/core.hpp>

#include <atomic>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace fringe {

struct Scan;
class DecodePass;

/// Options of the whole reconstruction; every stage's options are composed here.
struct ReconstructOptions {
  UnwrapMethod unwrap = UnwrapMethod::kAuto;  ///< temporal unwrapping; auto = from patterns.
  /// Fringe modulation B below this marks a pixel invalid, in 8-bit grey levels; scaled by
  /// (2^bits - 1)/255 for other bit depths. Overrides phase.min_modulation.
  double min_modulation_8bit = 3.0;
  /// Significant bits of 16-bit images (e.g. 12 for a 12-bit sensor in 16-bit files): sets
  /// the full scale 2^bits - 1 that scales min_modulation_8bit and the Gray-code contrast, and
  /// the automatic saturation level. 0: the files' depth. ReconstructScan takes it from the
  /// manifest's "bit_depth".
  int significant_bits = 0;
  PhaseShiftOptions phase;  ///< min_modulation is set from min_modulation_8bit.
  /// How each sinusoid group's phase is retrieved (phase_method.h); auto = least squares for
  /// known shifts (a closed form where it is the same estimate), AIA or Carré for unknown ones.
  PhaseMethod phase_method = PhaseMethod::kAuto;
  AiaOptions aia;      ///< for PhaseMethod::kAia (and auto with unknown shifts).
  CarreOptions carre;  ///< for PhaseMethod::kCarre.
  /// When the calibration has a projector response ("projector": {"response": ...}, from
  /// `fringe calibrate-gamma`), correct each group's phase for its harmonic error (for
  /// patterns projected without pre-distortion). false: patterns were pre-distorted.
  bool correct_response = true;
  HierarchicalOptions hierarchical;
  /// min_contrast is a floor in 8-bit grey levels (scaled for 16-bit); the contrast used is
  /// at least 2.5 σ_I.
  GrayCodeOptions gray;
  /// Sensor noise σ_I per sample, input units; <= 0: measured from the scan (fit residuals
  /// when a frequency has >= 4 shifts, else phase roughness).
  double noise_sigma = 0.0;
  /// Pixels whose temporal-unwrapping decision noise s (from their modulation and σ_I by the
  /// noise law) exceeds π/(√2·unwrap_confidence) are invalid: their pixel-wise failure
  /// probability erfc(unwrap_confidence) is too high to trust. 0 disables the test.
  double unwrap_confidence = 2.0;
  /// Give the pixels dropped by the confidence test their fringe order from unwrapped
  /// neighbours when a smooth surface predicts it unambiguously (see order_growth.h).
  OrderGrowthOptions growth;
  /// Also run the majority-vote repair (order_consistency.h) when some pixels contradict
  /// every neighbour direction, before dropping them; off by default (growth re-decides
  /// them more cheaply).
  bool repair_fringe_orders = false;
  OrderConsistencyOptions consistency;
  bool remove_order_outliers = true;  ///< drop pixels no neighbour direction confirms.
  OrderOutlierOptions outliers;
  TriangulatorOptions triangulation;
  /// When most camera rows need the Newton step after the triangulation.polynomial_degree
  /// guess (a strongly distorted projector), try a degree-3 guess before the step and keep it
  /// when every pixel still meets the tolerance without the run-time Newton fallback (a 20 %
  /// smaller per-pixel table). Mild projectors need no step at the default degree, which is
  /// cheaper still (Horner + one division per pixel).
  bool economical_triangulation = true;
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
  /// growth_min_modulation_factor and gray), since the budget drops the noisy points they
  /// add. DESIGN §4 asks for 1e-5 at 1 mm on the virtual scanner; pass about half of it
  /// (5e-6): the measured B is noisy, and the points kept near the cut are those whose B came
  /// out high (there the gross count is 1.5-2x the estimate). A scanner whose ordinary noise
  /// is a fair fraction of gross_mm loses most of its points: 0 (default) keeps every point.
  /// Ignored for a telecentric projector and without a σ_I (FTP, 2+1).
  double max_gross_fraction = 0.0;
  double gross_mm = 1.0;  ///< the distance of max_gross_fraction, mm; > 0. Default 1.
  /// Without a gross budget, growth candidates (pixels dropped by the confidence test) need a
  /// finest modulation above this multiple of the validity threshold (and above
  /// 5·sqrt(2/N)·σ_I, which keeps pure noise out), since grown pixels keep the noise of their
  /// own B; >= 1. With max_gross_fraction > 0 the multiple is 1. Default 3.
  double growth_min_modulation_factor = 3.0;
  /// With both axes decoded, triangulate from column and row by least squares (slower)
  /// instead of from the column alone.
  bool use_both_axes = false;
  /// Spatial unwrapping (UnwrapMethod::kSpatial): method and options (unwrap/spatial.h).
  SpatialUnwrapOptions spatial;
  MarkerOptions marker;  ///< locating the marker line and deciding each region's order.
  /// Decode a hierarchical scan in one pass over the rows (decode_pass.h: every stage while a
  /// row is in cache; the same result). false: stage by stage, keeping every group's full
  /// maps in Reconstruction::groups (for inspection; slower).
  bool single_pass = true;

  bool IsValid(std::string* why) const;
};

/// Wall time of each stage of one reconstruction, milliseconds.
/// The single pass (decode_pass.h) counts phase and hierarchical unwrapping as phase_ms.
struct StageTimes {
  double phase_ms = 0, unwrap_ms = 0, repair_ms = 0, triangulate_ms = 0, total_ms = 0;
};

/// Result of a reconstruction; also holds the buffers reused by the next frame.
struct Reconstruction {
  cv::Mat_<cv::Vec3f> xyz;     ///< H×W, mm, camera frame; NaN where invalid.
  cv::Mat_<uint8_t> valid;     ///< H×W, 1 = a 3D point.
  cv::Mat_<float> wrapped;     ///< H×W, wrapped phase of the finest group, rad.
  cv::Mat_<float> unwrapped;   ///< H×W, absolute phase of the finest group, rad.
  cv::Mat_<float> modulation;  ///< H×W, B of the finest group, input units.
  cv::Mat_<float> texture;     ///< H×W, A + B of the finest group (white-lit brightness).
  /// Per sinusoid group of the plan: the phase method that ran and its (estimated) shifts,
  /// e.g. "aia: shifts 0, 89.6, 180.3, 270.1 deg, 7 iterations".
  std::vector<std::string> phase_messages;
  /// Per sinusoid group of the plan, as full maps, when decoded stage by stage (Gray code,
  /// both axes); empty when the single pass decoded a hierarchical scan (decode_pass.h).
  std::vector<WrappedPhase> groups;
  UnwrappedPhase absolute;            ///< of the primary axis.
  UnwrappedPhase absolute_secondary;  ///< of the second axis when decoded.
  GrayCodeDecode gray;                ///< when the Gray-code method ran.
  SpatialUnwrapResult spatial;        ///< when spatial unwrapping ran (relative phase).
  long marker_sightings = 0;          ///< marker line points found (spatial).
  int spatial_regions = 0;            ///< connected regions unwrapped (spatial).
  int decided_regions = 0;            ///< of them, made absolute by the marker.
  /// Flat indices y·W + x of the fringe orders no neighbour confirmed (after the optional
  /// repair), ascending.
  std::vector<int> unconfirmed;
  OrderConsistencySummary repair;
  double noise_sigma = 0.0;        ///< σ_I used for validity (measured or given), input units.
  long low_confidence_pixels = 0;  ///< invalidated by the unwrapping-confidence test.
  long order_outliers = 0;         ///< invalidated as unconfirmed fringe orders.
  long grown_pixels = 0;           ///< fringe orders taken from neighbours.
  long noisy_points = 0;           ///< dropped by max_point_sigma_mm.
  long budget_points = 0;          ///< dropped by max_gross_fraction.
  double expected_gross = 0.0;     ///< expected points > gross_mm off among those kept.
  StageTimes times;
  long points = 0;
  int bit_depth = 8;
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
  /// `out`'s buffers. Throws InvalidArgumentError on a count, size or depth mismatch, naming
  /// the image.
  void Reconstruct(std::span<const cv::Mat> images,
                   Reconstruction* out,
                   const ProgressCallback& progress = {}) const;

  const ScanPlan& plan() const { return plan_; }
  const Calibration& calibration() const { return calibration_; }
  /// The pinhole-projector triangulator. Throws InvalidArgumentError for a telecentric
  /// projector (which has its own, see telecentric.h).
  const Triangulator& triangulator() const;
  /// Projector extent (width for x, height for y) along the primary axis, pixels.
  int primary_extent() const;

 private:
  PhaseShiftOptions PhaseOptionsFor(int bit_depth) const;
  double FullScale(int file_bit_depth) const;
  void UnwrapWithMarker(std::span<const cv::Mat> images,
                        const AxisPlan& axis,
                        Reconstruction* out,
                        UnwrappedPhase* result) const;
  /// The multiple of the validity threshold growth candidates need, and the Gray-code
  /// contrast floor (8-bit grey levels): the options', or 1 and 0 with a gross budget.
  double MinModulationFactor() const {
    return options_.max_gross_fraction > 0.0 ? 1.0 : options_.growth_min_modulation_factor;
  }
  double GrayContrastFloor() const {
    return options_.max_gross_fraction > 0.0 ? 0.0 : options_.gray.min_contrast;
  }
  /// Drops the points of largest predicted noise while the expected fraction of gross
  /// outliers exceeds options.max_gross_fraction (see reconstruct.cc).
  void DropForGrossBudget(const cv::Mat_<float>& modulation,
                          Reconstruction* out,
                          std::atomic<long>* points) const;
  void CheckFringeOrders(const cv::Mat_<float>& wrapped,
                         UnwrappedPhase* result,
                         std::vector<int>* candidates,
                         std::vector<float>* temporal,
                         Reconstruction* out) const;

  Calibration calibration_;
  std::vector<PatternSpec> patterns_;
  ReconstructOptions options_;
  ScanPlan plan_;
  std::unique_ptr<Triangulator> triangulator_;
  std::unique_ptr<TelecentricTriangulator> telecentric_;  ///< projector_lens kTelecentric.
  int mean_flat_image_ = -1;  ///< 2+1: a flat image at level 0.5, or -1.
  /// ftp-orthogonal: per sinusoid group, the image of the other axis paired with it.
  std::vector<int> orthogonal_partner_;
  /// Single-pass decoders for 8- and 16-bit images (hierarchical primary axis only).
  std::unique_ptr<DecodePass> decode_8bit_, decode_16bit_;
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
