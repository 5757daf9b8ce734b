// Fourier-transform profilometry: one frame (ComputeFtpPhase), or an x-fringe frame with its
// orthogonal partner that cancels the zero order (ComputeOrthogonalFtpPhase); fourier.cc.
#include "fringe/phase/fourier.h"
#include "fringe/phase/methods/methods_internal.h"
#include "fringe/phase/phase_internal.h"
#include "fringe/phase/phase_method.h"

#include <sstream>

namespace fringe {
namespace {

void AppendCarrier(const FtpResult& r, PhaseRetrieval* out) {
  std::ostringstream detail;
  detail << " carrier (" << r.carrier_cycles.x << ", " << r.carrier_cycles.y << ") cycles";
  out->message += detail.str();
  out->shifts.clear();
}

void RetrieveFtp(std::span<const cv::Mat> frames,
                 std::span<const double> shifts,
                 const PhaseMethodOptions& options,
                 PhaseRetrieval* out) {
  phase_internal::CheckFrames("ftp", frames, 1);
  AppendCarrier(ComputeFtpPhase(frames[0], options.phase, options.ftp, &out->phase), out);
}

void RetrieveOrthogonalFtp(std::span<const cv::Mat> frames,
                           std::span<const double> shifts,
                           const PhaseMethodOptions& options,
                           PhaseRetrieval* out) {
  phase_internal::CheckFrames("ftp-orthogonal", frames, 2);
  AppendCarrier(
      ComputeOrthogonalFtpPhase(frames[0], frames[1], options.phase, options.ftp, &out->phase),
      out);
}

}  // namespace

namespace phase_internal {

extern const PhaseMethodInfo kFtpMethod = {
    .method = PhaseMethod::kFtp,
    .name = "ftp",
    .summary = "1 frame, Fourier-transform profilometry (carrier found in the spectrum)",
    .min_frames = 1,
    .max_frames = 1,
    .uses_shifts = false,
    .options = "ftp",
    .retrieve = RetrieveFtp,
};

extern const PhaseMethodInfo kFtpOrthogonalMethod = {
    .method = PhaseMethod::kFtpOrthogonal,
    .name = "ftp-orthogonal",
    .summary = "1 frame + the same frequency along the other axis: FTP without the zero order",
    .min_frames = 1,
    .max_frames = 1,
    .extra = PhaseExtraImage::kOrthogonalPartner,
    .uses_shifts = false,
    .options = "ftp",
    .retrieve = RetrieveOrthogonalFtp,
};

}  // namespace phase_internal
}  // namespace fringe
