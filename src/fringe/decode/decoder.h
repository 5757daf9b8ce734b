// A scan's images → absolute phase per projector axis, without any calibration.
//
//   images ──plan──▶ sinusoid groups, Gray codes, markers, flats (scan_plan.h)
//          ──phase──▶ wrapped phase, modulation, offset per group (phase_method.h)
//          ──noise──▶ σ_I from the fit residuals (and the frame-order check)
//          ──unwrap──▶ absolute phase Φ of each axis' finest group (hierarchical, Gray code,
//                      spatial + marker), the unwrapping-confidence test
//          ──order checks──▶ unconfirmed fringe orders dropped, low-confidence pixels grown
//
// The Reconstructor (pipeline/reconstruct.h), camera + projector calibration
// (calib/calibrate.h) and the reference-plane models (jobs/reference_plane_job.h) all decode
// through this one decoder, so every pattern family the reconstruction accepts (multi-frequency
// sinusoids, Gray code, one frequency + marker, FTP, 2+1, unknown shifts) works for each.
#pragma once

#include "fringe/core/progress.h"
#include "fringe/decode/decode_pass.h"
#include "fringe/decode/scan_plan.h"
#include "fringe/pattern/pattern.h"
#include "fringe/phase/gamma.h"
#include "fringe/phase/phase_method.h"
#include "fringe/phase/phase_shift.h"
#include "fringe/unwrap/gray_code.h"
#include "fringe/unwrap/marker.h"
#include "fringe/unwrap/order_consistency.h"
#include "fringe/unwrap/order_growth.h"
#include "fringe/unwrap/order_outliers.h"
#include "fringe/unwrap/spatial.h"
#include "fringe/unwrap/temporal.h"

#include <opencv2/core.hpp>

#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace fringe {

/// Options of decoding a scan into absolute phase; ReconstructOptions embeds them whole.
struct DecodeOptions {
  UnwrapMethod unwrap = UnwrapMethod::kAuto;  ///< temporal unwrapping; auto = from patterns.
  /// Fringe modulation B below this marks a pixel invalid, in 8-bit grey levels; scaled by
  /// (2^bits - 1)/255 for other bit depths. Overrides phase.phase.min_modulation. >= 0.
  double min_modulation_8bit = 3.0;
  /// Significant bits of 16-bit images (e.g. 12 for a 12-bit sensor in 16-bit files): sets
  /// the full scale 2^bits - 1 that scales min_modulation_8bit and the Gray-code contrast, and
  /// the automatic saturation level. 0: the files' depth; else 8..16.
  int significant_bits = 0;
  /// How each sinusoid group's phase is retrieved, with every method's own options
  /// (phase_method.h); method auto = least squares for known shifts (a closed form where it
  /// is the same estimate), AIA or Carré for unknown ones. phase.phase.min_modulation is set
  /// from min_modulation_8bit.
  PhaseMethodOptions phase;
  /// When a projector response is given to the decoder (the calibration's "projector":
  /// {"response": ...}, from `fringe calibrate-gamma`), correct each group's phase for its
  /// harmonic error (for patterns projected without pre-distortion). false: patterns were
  /// pre-distorted.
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
  /// probability erfc(unwrap_confidence) is too high to trust. 0 disables the test. >= 0.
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
  /// Growth candidates (pixels dropped by the confidence test) need a finest modulation above
  /// this multiple of the validity threshold (and above 5·sqrt(2/N)·σ_I, which keeps pure
  /// noise out), since grown pixels keep the noise of their own B; >= 1. Default 3.
  double growth_min_modulation_factor = 3.0;
  /// Use the noise limits alone for growth candidates (5·sqrt(2/N)·σ_I, multiple 1) and the
  /// Gray-code contrast (2.5 σ_I, no floor): for a caller that drops the noisy points this
  /// adds afterwards (the reconstruction's gross-outlier budget sets it).
  bool noise_limited_thresholds = false;
  /// Decode every decodable axis; false: the primary axis only (x when decodable, else y).
  bool all_axes = false;
  /// Spatial unwrapping (UnwrapMethod::kSpatial): method and options (unwrap/spatial.h).
  SpatialUnwrapOptions spatial;
  MarkerOptions marker;  ///< locating the marker line and deciding each region's order.
  /// Decode a hierarchical primary axis in one pass over the rows (decode_pass.h: every stage
  /// while a row is in cache; the same result) where the method allows it (least squares,
  /// known shifts, no response correction, one axis). false: stage by stage, keeping every
  /// group's full maps in DecodedScan::groups (for inspection; slower).
  bool single_pass = true;

  bool IsValid(std::string* why) const;
};

/// Wall time of the decoding stages, milliseconds. The single pass counts phase and
/// hierarchical unwrapping as phase_ms.
struct DecodeTimes {
  double phase_ms = 0, unwrap_ms = 0, repair_ms = 0;
};

/// What the decoding stages of one frame report (the maps are in DecodedScan).
struct DecodeSummary {
  // Stage phase.
  /// Per sinusoid group of the plan: the phase method that ran and its (estimated) shifts,
  /// e.g. "aia 7 iterations; shifts [0, 89.6, 180.3, 270.1]°"; empty for groups not decoded.
  std::vector<std::string> phase_messages;
  double noise_sigma = 0.0;  ///< σ_I used for validity (measured or given), input units.
  int bit_depth = 8;         ///< of the images: 8 or 16.
  bool single_pass = false;  ///< decoded by the single pass (decode_pass.h).
  // Stage unwrap.
  long low_confidence_pixels = 0;  ///< invalidated by the unwrapping-confidence test.
  long marker_sightings = 0;       ///< marker line points found (spatial).
  int spatial_regions = 0;         ///< connected regions unwrapped (spatial).
  int decided_regions = 0;         ///< of them, made absolute by the marker.
  // Stage order checks.
  OrderConsistencySummary repair;  ///< the optional majority-vote repair.
  long order_outliers = 0;         ///< invalidated as unconfirmed fringe orders.
  long grown_pixels = 0;           ///< fringe orders taken from neighbours.
  DecodeTimes times;
};

/// What the decoder produced: the maps, and the stages' summary. Buffers are reused when the
/// same object decodes the next frame.
struct DecodedScan {
  cv::Mat_<float> wrapped;     ///< H×W, wrapped phase of the primary axis' finest group, rad.
  cv::Mat_<float> unwrapped;   ///< H×W, = absolute.phase (Φ of the primary axis), rad.
  cv::Mat_<float> modulation;  ///< H×W, B of the primary axis' finest group, input units.
  cv::Mat_<float> texture;     ///< H×W, A + B of that group (white-lit brightness).
  /// Per sinusoid group of the plan, as full maps, when decoded stage by stage (Gray code,
  /// both axes, ...); empty when the single pass decoded a hierarchical scan.
  std::vector<WrappedPhase> groups;
  UnwrappedPhase absolute;            ///< of the primary axis; phase NaN where invalid.
  UnwrappedPhase absolute_secondary;  ///< of the second axis when decoded (all_axes).
  GrayCodeDecode gray;                ///< when the Gray-code method ran.
  SpatialUnwrapResult spatial;        ///< when spatial unwrapping ran (relative phase).
  /// Flat indices y·W + x of the fringe orders no neighbour confirmed (after the optional
  /// repair), ascending; of the last decoded axis.
  std::vector<int> unconfirmed;
  DecodeSummary summary;
};

/// A decoder for one pattern sequence: plans the decoding once, then decodes frame after
/// frame (a class because the plan and the single-pass fitters pay for themselves).
class Decoder {
 public:
  /// `camera_size`: the images' size. `projector_size`: the projector the patterns were made
  /// for (Gray-code stripe centres, marker positions); a zero size is allowed when the scan
  /// has no marker (Gray-code stripe centres are then taken without their half-pixel offset,
  /// which only moves the rounding margin). `response`: the projector's response, corrected
  /// when options.correct_response. Throws InvalidArgumentError for invalid options or
  /// patterns that cannot be decoded (see PlanScan), naming what is missing.
  Decoder(std::span<const PatternSpec> patterns,
          cv::Size camera_size,
          cv::Size projector_size,
          const DecodeOptions& options = {},
          const std::optional<ProjectorResponse>& response = std::nullopt);
  ~Decoder();
  Decoder(Decoder&&) noexcept;
  Decoder& operator=(Decoder&&) noexcept;

  /// What a fused consumer of the single pass gets: `rows_done` is called with each block of
  /// rows whose absolute.phase and absolute.valid are final, from worker threads (see
  /// DecodePass::Run), and `revised` receives the flat indices of the primary axis whose
  /// result the fringe-order checks may have changed afterwards (growth candidates, then the
  /// unconfirmed pixels; possibly repeated).
  struct RowConsumer {
    DecodePass::RowsDone rows_done;
    std::vector<int>* revised = nullptr;
  };

  /// images: one per pattern, in pattern order, CV_8UC1 or CV_16UC1, camera size. Reuses
  /// `out`'s buffers. Throws InvalidArgumentError on a count, size or depth mismatch (naming
  /// the image), when a group has no modulated pixel, or for a wrong frame order.
  void Decode(std::span<const cv::Mat> images,
              DecodedScan* out,
              const ProgressCallback& progress = {}) const;
  /// As above; a non-empty `consumer` (only when UsesSinglePass()) triangulates while decoding.
  void Decode(std::span<const cv::Mat> images,
              DecodedScan* out,
              const RowConsumer& consumer,
              Progress* progress) const;

  const ScanPlan& plan() const { return plan_; }
  const DecodeOptions& options() const { return options_; }
  /// Whether images of this depth (8 or 16) are decoded by the single pass.
  bool UsesSinglePass(int bit_depth) const;
  /// Full scale of the values of `file_bit_depth`-bit images: 2^bits - 1 with the
  /// significant bits.
  double FullScale(int file_bit_depth) const;
  /// The phase options for images of that depth (thresholds scaled to the full scale).
  PhaseShiftOptions PhaseOptionsFor(int bit_depth) const;
  /// Projector extent (width for x, height for y) of an axis; 0 when not given.
  int Extent(Axis axis) const;

 private:
  // The stages of Decode (decoder.cc): phase (stage by stage; the single pass fuses phase and
  // hierarchical unwrapping), unwrap, order checks.
  void PhaseStage(std::span<const cv::Mat> images,
                  const std::vector<int>& decoded_groups,
                  const PhaseShiftOptions& phase_options,
                  DecodedScan* out,
                  std::vector<std::vector<double>>* shifts) const;
  void UnwrapStage(std::span<const cv::Mat> images,
                   const AxisPlan& axis,
                   float limit,
                   float candidate_min_modulation,
                   double full_scale,
                   UnwrappedPhase* result,
                   std::vector<int>* candidates,
                   std::vector<float>* temporal,
                   DecodedScan* out) const;
  float CandidateMinModulation(const AxisPlan& axis,
                               double noise_sigma,
                               float min_modulation) const;
  void UnwrapWithMarker(std::span<const cv::Mat> images,
                        const AxisPlan& axis,
                        DecodedScan* out,
                        UnwrappedPhase* result) const;
  void CheckFringeOrders(const cv::Mat_<float>& wrapped,
                         UnwrappedPhase* result,
                         std::vector<int>* candidates,
                         std::vector<float>* temporal,
                         DecodedScan* out) const;
  double MinModulationFactor() const {
    return options_.noise_limited_thresholds ? 1.0 : options_.growth_min_modulation_factor;
  }
  double GrayContrastFloor() const {
    return options_.noise_limited_thresholds ? 0.0 : options_.gray.min_contrast;
  }

  std::vector<PatternSpec> patterns_;
  cv::Size camera_size_, projector_size_;
  DecodeOptions options_;
  std::optional<ProjectorResponse> response_;
  ScanPlan plan_;
  int mean_flat_image_ = -1;  ///< 2+1: a flat image at level 0.5, or -1.
  /// ftp-orthogonal: per sinusoid group, the image of the other axis paired with it.
  std::vector<int> orthogonal_partner_;
  /// Single-pass decoders for 8- and 16-bit images (hierarchical primary axis only).
  std::unique_ptr<DecodePass> decode_8bit_, decode_16bit_;
};

/// One-shot decoding: plans, decodes and returns the absolute phase of the scan (every
/// decodable axis when options.all_axes). See Decoder.
DecodedScan DecodeAbsolutePhase(std::span<const cv::Mat> images,
                                std::span<const PatternSpec> patterns,
                                cv::Size projector_size,
                                const DecodeOptions& options = {},
                                const std::optional<ProjectorResponse>& response = std::nullopt);

/// The index of the flat image of the highest level among `patterns`, or -1 (the texture of
/// a scan that has a white image).
int BrightestFlatImage(std::span<const PatternSpec> patterns);

}  // namespace fringe
