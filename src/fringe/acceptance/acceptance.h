// The VDI/VDE 2634-2 acceptance test on the virtual scanner (Part 2: one view), and the same
// figures on merged multi-view data (the entry point of Part 3).
//
// Part 2: for a rig (a scene's calibration, sensor, optics and illumination) the measuring
// volume and the protocol positions are made (volume.h, protocol.h); for each position the
// artefact alone is rendered with its own noise seed, reconstructed by the engine, and
// measured from the points alone (figures.h). Beside each measured figure the same figure is
// computed on the simulator's exact surface points of the same pixels ("truth figures"): they
// show what the segmentation and the fits contribute on their own (≈ 0).
#pragma once

#include "fringe/acceptance/figures.h"
#include "fringe/acceptance/protocol.h"
#include "fringe/acceptance/volume.h"
#include "fringe/core/progress.h"
#include "fringe/pattern/pattern_set.h"
#include "fringe/pipeline/reconstruct.h"
#include "fringe/sim/scene.h"
#include "fringe/sim/simulator.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

namespace fringe {

struct AcceptanceOptions {
  MeasuringVolumeOptions volume;
  ProtocolOptions protocol;
  FigureOptions figures;
  MaximumPermissibleErrors mpe;  ///< default: none given (figures reported, no verdict).
  /// The projected sequence. Default 4-step × {1, 8, 64} along x.
  PatternSetOptions patterns;
  /// The engine's options; decode.significant_bits 0 becomes the rig's sensor bit depth.
  ReconstructOptions reconstruction;
  /// Position i (0-based over all kinds) renders with sensor seed `seed + i`.
  uint64_t seed = 1;
  /// false: the sensor adds no noise (Gaussian model, σ = 0; quantization stays), so the
  /// figures show the scanner's deterministic error alone.
  bool noise = true;
  /// > 0: the rig's camera resampled to this width (WithCameraWidth), >= 8; 0 = its own.
  int camera_width = 0;

  /// Every sub-option valid, camera_width 0 or >= 8. On failure returns false and says why,
  /// naming the option ("mpe: P_S: a must be finite and >= 0 (got -0.01)").
  bool IsValid(std::string* why) const;
};

/// One position's outcome.
struct PositionResult {
  ArtefactPosition position;
  PositionFigures measured;  ///< from the reconstructed points alone.
  /// The same segmentation and fits on the exact surface points of the pixels the
  /// segmentation chose (NaN figures for Part 3, which has no truth).
  PositionFigures truth;
  long points = 0;                        ///< valid points of the reconstruction (whole image).
  double rms_mm = PositionFigures::kNaN;  ///< along-ray RMS error of those against the truth.
  double completeness = PositionFigures::kNaN;  ///< reconstructed / lit visible pixels.
  /// The position's main figure (P_S, SD or F) against its MPE; spheres also P_F (`form`).
  Verdict main;
  Verdict form;
  bool pass = true;      ///< every given MPE of this position met.
  double seconds = 0.0;  ///< simulation + reconstruction + figures.
};

/// The worst of each figure over the positions and the verdicts.
struct AcceptanceSummary {
  static constexpr double kNaN = PositionFigures::kNaN;
  double max_abs_size_mm = kNaN;     ///< max |P_S| over the sphere positions.
  double max_form_mm = kNaN;         ///< max P_F.
  double max_abs_spacing_mm = kNaN;  ///< max |SD| over the ball-bar positions.
  double max_flatness_mm = kNaN;     ///< max F over the plane positions.
  /// Worst |P_S| and |SD| of the truth figures: what the evaluation itself contributes.
  double max_abs_truth_size_mm = kNaN, max_abs_truth_spacing_mm = kNaN;
  int failed_positions = 0;
  /// Figures with an MPE and positions, all met. A figure without positions or without an
  /// MPE does not count; a position whose figure is NaN (no fit) fails.
  bool pass = true;
  bool any_mpe = false;  ///< at least one MPE was given (else `pass` says nothing).
};

struct AcceptanceResult {
  std::string part = "VDI/VDE 2634-2";  ///< or "VDI/VDE 2634-3 (merged views)".
  MeasuringVolume volume;
  std::vector<PositionResult> positions;
  AcceptanceSummary summary;
  MaximumPermissibleErrors mpe;
  double seconds = 0.0;

  /// "format": "fringe-acceptance/1": volume, MPE, every position, summary; NaN -> null.
  nlohmann::json ToJson() const;
  /// A table for the terminal: one row per position, then the worst figures and the verdict.
  std::string BriefReport() const;
};

/// Fills each position's verdicts and pass, and the summary, from the figures and `mpe`.
void JudgePositions(const MaximumPermissibleErrors& mpe, AcceptanceResult* result);

/// What RunAcceptance hands to an observer after each position (pictures, logs): the scene it
/// rendered, the simulation (images and truth) and the reconstruction. Valid during the call.
struct PositionData {
  const Scene& scene;
  const Simulation& simulation;
  const Reconstruction& reconstruction;
  const PositionResult& result;
};
using PositionObserver = std::function<void(const PositionData&)>;

/// Runs the Part 2 test on `rig` (its objects are ignored; its calibration, illumination,
/// sensor, camera and projector options are used; a falloff reference distance of 0 becomes
/// the distance from the projector to the volume's centre, so every position is lit alike).
/// Progress: one stage "acceptance" advancing per position. Throws InvalidArgumentError for
/// invalid options or rig, an empty measuring volume, or an artefact that does not fit.
AcceptanceResult RunAcceptance(const Scene& rig,
                               const AcceptanceOptions& options = {},
                               const ProgressCallback& progress = {},
                               const PositionObserver& observer = {});

/// The scene RunAcceptance renders for `position`: `rig` with the artefact's objects and the
/// sensor seed / noise of `options`.
Scene AcceptanceScene(const Scene& rig,
                      const MeasuringVolume& volume,
                      const ArtefactPosition& position,
                      int position_index,
                      const AcceptanceOptions& options);

// --- Part 3: merged views ------------------------------------------------------------------

/// One view of a multi-view measurement: a reconstructed point map in the scanner's frame and
/// the pose that maps it into the world frame of the artefact positions.
struct View {
  cv::Mat_<cv::Vec3f> xyz;  ///< H×W, mm, view (camera) frame; NaN = no point.
  Eigen::Isometry3d world_from_view = Eigen::Isometry3d::Identity();
  /// The camera that took the map (projective merges, e.g. TSDF fusion, need it); may be
  /// left default for merges that use the points only.
  PinholeModel camera;
  /// H×W CV_32FC1 predicted along-ray noise σ_r, mm (PredictRangeSigma), or empty.
  cv::Mat_<float> sigma_mm;
};

/// Merges views into one world-frame cloud (#P, mm). A registration/merging module supplies
/// its own; ConcatenateViews is the simplest (the known poses, no fusion).
using MergeFunction = std::function<std::vector<Eigen::Vector3d>(std::span<const View> views)>;

/// Every finite point of every view, mapped by its world_from_view, in view order.
std::vector<Eigen::Vector3d> ConcatenateViews(std::span<const View> views);

/// One artefact position measured from several views (positions in the world frame).
struct MultiViewPosition {
  ArtefactPosition position;
  std::vector<View> views;
};

/// Scans an artefact with the scanner at each of `world_from_scanner` (the camera's pose in
/// the world frame of `position`): the artefact is moved into each camera frame (sim's
/// PosedScene), rendered with the rig (seed + view index) and reconstructed; each view is its
/// point map, its pose, the camera and the predicted noise of its points. Options as RunAcceptance
/// (volume, protocol and MPE unused). Throws InvalidArgumentError for an invalid rig or options.
std::vector<View> ScanFromPoses(const Scene& rig,
                                const ArtefactPosition& position,
                                std::span<const Eigen::Isometry3d> world_from_scanner,
                                const AcceptanceOptions& options = {});

/// `count` scanner poses on a circle about `center` (world frame): each camera `distance_mm`
/// from it, looking at it, `elevation_deg` above the x-z plane (towards -y), azimuths
/// 360°/count apart starting on -z.
std::vector<Eigen::Isometry3d> PosesAround(const Eigen::Vector3d& center,
                                           double distance_mm,
                                           int count,
                                           double elevation_deg = 20.0);

/// The Part 2 figures on merged data: for each position its views are merged by `merge` and
/// measured as MeasureArtefact does, then judged against `mpe`. `volume` is reported only.
/// Throws InvalidArgumentError when a position has no views, `merge` is empty, or the options
/// are invalid.
AcceptanceResult EvaluateMergedViews(std::span<const MultiViewPosition> positions,
                                     const MergeFunction& merge,
                                     const MeasuringVolume& volume,
                                     const FigureOptions& figures = {},
                                     const MaximumPermissibleErrors& mpe = {});

}  // namespace fringe
