// The per-frame decoding of a hierarchical scan in a single pass over the image.
//
// A scan of G sinusoid groups decoded stage by stage writes and re-reads full-frame maps
// between every stage (phase, modulation, offset and validity of each group; absolute phase;
// confidence masks): about 20·G bytes per pixel of memory traffic on top of the images. Here
// each row goes through every stage while it is in cache:
//
//   images ──fit (each group)──▶ φ_g, B_g ──hierarchical──▶ Φ ──confidence──▶ valid / candidate
//
// and only what later stages or the user read is written: Φ, the finest φ and B, the texture
// A + B and the validity, plus the list of pixels the confidence test dropped (the
// candidates of fringe-order growth) with their temporal estimates. The results are the same
// as the stage-by-stage path.
#pragma once

#include "fringe/decode/scan_plan.h"
#include "fringe/phase/phase_shift.h"
#include "fringe/unwrap/temporal.h"

#include <opencv2/core.hpp>

#include <functional>
#include <span>
#include <vector>

namespace fringe {

/// The weights of the unwrapping-confidence test of one axis: per decision step the groups
/// whose modulations enter it and the weights of their 1/B² in s²/σ_I² (see
/// ApplyUnwrapConfidence in reconstruct.cc):
///   hierarchical step coarse c -> fine f, ratio R:  s² = R²·σ_φc² + σ_φf²
///   Gray code + phase (margin π/2 instead of π):     s² = 4·σ_φf²
/// with σ_φ² = (2/N)·σ_I²/B².
struct ConfidenceSteps {
  std::vector<int> coarse, fine;  ///< indices into ScanPlan::sinusoids.
  std::vector<float> coarse_weight, fine_weight;
};
ConfidenceSteps MakeConfidenceSteps(const ScanPlan& plan, const AxisPlan& axis);

/// One step of the confidence test on a row of `cols` pixels: pass[x] &= (wc/Bc² + wf/Bf² <=
/// limit), evaluated without division as wc·Bf² + wf·Bc² <= limit·Bc²·Bf²; B = 0 and NaN
/// fail. `bc`, `bf`: the step's coarse and fine modulations.
void ConfidenceStepRow(
    const float* bc, const float* bf, float wc, float wf, float limit, int cols, uint8_t* pass);

/// What the single pass produced besides the maps of Reconstruction.
struct DecodePassResult {
  std::vector<long> valid_pixels;  ///< per group of the axis (in AxisPlan order): phase valid.
  long low_confidence_pixels = 0;  ///< dropped by the confidence test.
  /// Pixels dropped by the confidence test whose finest modulation exceeds the candidate
  /// threshold: flat indices y·W + x, ascending, and their temporal absolute phases.
  std::vector<int> candidates;
  std::vector<float> temporal;
};

/// Decoder of the primary axis of a hierarchical plan. Built once per Reconstructor.
class DecodePass {
 public:
  /// `axis` must be a hierarchical axis of `plan`; `options` as the reconstruction passes
  /// them to ComputeWrappedPhase (min_modulation in input units of `frame_type`).
  DecodePass(const ScanPlan& plan,
             const AxisPlan& axis,
             int frame_type,
             cv::Size frame_size,
             const PhaseShiftOptions& options,
             const HierarchicalOptions& hierarchical);

  /// One pass over `images` (the whole scan, CV type as constructed). Writes H×W maps:
  /// `absolute` (Φ of the finest group, NaN where invalid), `valid`, `wrapped` and
  /// `modulation` of the finest group, `texture` = A + B of the finest group. Pixels whose
  /// confidence weight v = max over steps of Σ w/B² exceeds `confidence_limit` (s²/σ_I² at the
  /// limit; <= 0 disables the test) are invalid; those with finest B > `candidate_min_b` become
  /// candidates. Buffers are reused when sized right. `rows_done` (optional) is called with
  /// each block of rows [row_begin, row_end) as soon as its `absolute` and `valid` rows are
  /// final, from the pass's worker threads (disjoint blocks, concurrently), so that a
  /// consumer (the triangulation) reads them while they are in cache.
  using RowsDone = std::function<void(int row_begin, int row_end)>;
  void Run(std::span<const cv::Mat> images,
           float confidence_limit,
           float candidate_min_b,
           cv::Mat_<float>* absolute,
           cv::Mat_<uint8_t>* valid,
           cv::Mat_<float>* wrapped,
           cv::Mat_<float>* modulation,
           cv::Mat_<float>* texture,
           DecodePassResult* result,
           const RowsDone& rows_done = {}) const;

 private:
  std::vector<std::vector<int>> images_;  ///< per group of the axis: its image indices.
  std::vector<PhaseShiftFitter> fitters_;
  HierarchicalUnwrapper unwrapper_;
  int finest_ = 0;  ///< position of the finest group in the axis' list.
  /// Per step of the confidence test: positions in the axis' group list and weights.
  std::vector<int> step_coarse_, step_fine_;
  std::vector<float> step_coarse_weight_, step_fine_weight_;
  cv::Size size_;
};

}  // namespace fringe
