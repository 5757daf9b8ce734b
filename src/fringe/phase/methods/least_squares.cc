// Least squares over any N >= 3 known shifts: the general phase-shifting method
// (ComputeWrappedPhase in phase_shift.cc), which re-solves saturated pixels from their
// unsaturated samples.
#include "fringe/phase/methods/methods_internal.h"
#include "fringe/phase/phase_method.h"
#include "fringe/phase/phase_shift.h"

namespace fringe {
namespace {

void RetrieveLeastSquares(std::span<const cv::Mat> frames,
                          std::span<const double> shifts,
                          const PhaseMethodOptions& options,
                          PhaseRetrieval* out) {
  ComputeWrappedPhase(frames, shifts, options.phase, &out->phase);
}

}  // namespace

namespace phase_internal {

extern const PhaseMethodInfo kLeastSquaresMethod = {
    .method = PhaseMethod::kLeastSquares,
    .name = "least-squares",
    .summary = "any N >= 3 known shifts; re-solves saturated pixels from the others",
    .min_frames = 3,
    .corrects_response = true,
    .retrieve = RetrieveLeastSquares,
};

}  // namespace phase_internal
}  // namespace fringe
