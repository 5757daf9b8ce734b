// The advanced iterative algorithm (Wang & Han 2004): N >= 3 frames at unknown arbitrary shifts,
// phase and shifts estimated in turn (ComputeAiaPhase in unknown_shifts.cc).
#include "fringe/phase/methods/methods_internal.h"
#include "fringe/phase/phase_method.h"
#include "fringe/phase/unknown_shifts.h"

#include <cmath>
#include <string>
#include <vector>

namespace fringe {
namespace {

void RetrieveAia(std::span<const cv::Mat> frames,
                 std::span<const double> shifts,
                 const PhaseMethodOptions& options,
                 PhaseRetrieval* out) {
  // Known shifts (a manifest's nominal values) start the iteration; unknown: 2πk/N.
  std::vector<double> start;
  bool all_known = !shifts.empty();
  for (double s : shifts) all_known = all_known && std::isfinite(s);
  if (all_known) start.assign(shifts.begin(), shifts.end());
  const AiaResult r = ComputeAiaPhase(frames, start, options.phase, options.aia, &out->phase);
  out->shifts = r.shifts;
  out->iterations = r.iterations;
  out->converged = r.converged;
  out->message +=
      " " + std::to_string(r.iterations) + " iterations" + (r.converged ? "" : " (not converged)");
}

}  // namespace

namespace phase_internal {

extern const PhaseMethodInfo kAiaMethod = {
    .method = PhaseMethod::kAia,
    .name = "aia",
    .summary = "N >= 3 frames at unknown arbitrary shifts, estimated iteratively",
    .min_frames = 3,
    .estimates_shifts = true,
    .corrects_response = true,
    .options = "aia",
    .retrieve = RetrieveAia,
};

}  // namespace phase_internal
}  // namespace fringe
