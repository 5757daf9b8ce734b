// Carré's method: 4 frames at an equal but unknown step (ComputeCarrePhase in
// unknown_shifts.cc, which estimates the step from the frames).
#include "fringe/phase/methods/methods_internal.h"
#include "fringe/phase/phase_method.h"
#include "fringe/phase/unknown_shifts.h"

#include <numbers>
#include <sstream>

namespace fringe {
namespace {

void RetrieveCarre(std::span<const cv::Mat> frames,
                   std::span<const double> shifts,
                   const PhaseMethodOptions& options,
                   PhaseRetrieval* out) {
  const CarreResult r = ComputeCarrePhase(frames, options.phase, options.carre, &out->phase);
  out->shifts = {0.0, r.step_rad, 2.0 * r.step_rad, 3.0 * r.step_rad};
  std::ostringstream detail;
  detail << " step " << r.step_rad * 180.0 / std::numbers::pi << "° from " << r.step_pixels
         << " pixels";
  out->message += detail.str();
}

}  // namespace

namespace phase_internal {

extern const PhaseMethodInfo kCarreMethod = {
    .method = PhaseMethod::kCarre,
    .name = "carre",
    .summary = "4 frames, an equal unknown step in (0°, 180°), estimated",
    .min_frames = 4,
    .max_frames = 4,
    .estimates_shifts = true,
    .corrects_response = true,
    .options = "carre",
    .retrieve = RetrieveCarre,
};

}  // namespace phase_internal
}  // namespace fringe
