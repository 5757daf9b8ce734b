// The phase method table and the dispatch through it. The methods themselves live one per file
// in phase/methods/ (each file defines its row); this file lists the rows, resolves auto and
// runs the chosen row.
#include "fringe/phase/phase_method.h"

#include "fringe/core/error.h"
#include "fringe/phase/methods/methods_internal.h"
#include "fringe/phase/phase_internal.h"

#include <array>
#include <cmath>
#include <numbers>
#include <sstream>

namespace fringe {
namespace {

using phase_internal::CheckFrames;
using phase_internal::SaturationLevel;

constexpr double kPi = std::numbers::pi;

}  // namespace

// The rows, each defined in its method's file under methods/.
namespace phase_internal {
extern const PhaseMethodInfo kLeastSquaresMethod;   // least_squares.cc
extern const PhaseMethodInfo kThreeStepMethod;      // closed_form.cc
extern const PhaseMethodInfo kFourStepMethod;       // closed_form.cc
extern const PhaseMethodInfo kHariharan5Method;     // closed_form.cc
extern const PhaseMethodInfo kSixStepMethod;        // closed_form.cc
extern const PhaseMethodInfo kSevenStepMethod;      // closed_form.cc
extern const PhaseMethodInfo kCarreMethod;          // carre.cc
extern const PhaseMethodInfo kAiaMethod;            // aia.cc
extern const PhaseMethodInfo kRatio3Method;         // ratio3.cc
extern const PhaseMethodInfo kTwoPlusOneMethod;     // two_plus_one.cc
extern const PhaseMethodInfo kFtpMethod;            // ftp.cc
extern const PhaseMethodInfo kFtpOrthogonalMethod;  // ftp.cc
}  // namespace phase_internal

namespace {

const PhaseMethodInfo kAutoMethod = {
    .method = PhaseMethod::kAuto,
    .name = "auto",
    .summary = "a closed form when the shifts match one, aia when unknown, else least-squares",
    .min_frames = 3,
    .estimates_shifts = true,
    .corrects_response = true,
    .options = "closed_form_tolerance_rad, aia",
};

// The table, in PhaseMethod order (one line per method; the rows are in phase/methods/).
const std::array<const PhaseMethodInfo*, 13> kMethods = {&kAutoMethod,
                                                         &phase_internal::kLeastSquaresMethod,
                                                         &phase_internal::kThreeStepMethod,
                                                         &phase_internal::kFourStepMethod,
                                                         &phase_internal::kHariharan5Method,
                                                         &phase_internal::kSixStepMethod,
                                                         &phase_internal::kSevenStepMethod,
                                                         &phase_internal::kCarreMethod,
                                                         &phase_internal::kAiaMethod,
                                                         &phase_internal::kRatio3Method,
                                                         &phase_internal::kTwoPlusOneMethod,
                                                         &phase_internal::kFtpMethod,
                                                         &phase_internal::kFtpOrthogonalMethod};

// The rows by value, for span access (copied once, on first use).
const std::vector<PhaseMethodInfo>& Rows() {
  static const std::vector<PhaseMethodInfo> rows = [] {
    std::vector<PhaseMethodInfo> r;
    for (const PhaseMethodInfo* m : kMethods) r.push_back(*m);
    return r;
  }();
  return rows;
}

std::string ShiftList(std::span<const double> shifts) {
  std::ostringstream s;
  s.precision(4);
  for (size_t k = 0; k < shifts.size(); ++k) {
    s << (k ? ", " : "") << shifts[k] * 180.0 / kPi;
  }
  return s.str();
}

}  // namespace

std::span<const PhaseMethodInfo> PhaseMethods() { return Rows(); }

const PhaseMethodInfo& GetPhaseMethodInfo(PhaseMethod method) {
  for (const PhaseMethodInfo& m : Rows()) {
    if (m.method == method) return m;
  }
  FRINGE_THROW(InvalidArgumentError)
      << "phase method " << static_cast<int>(method) << " is not in the method table";
}

const char* ToString(PhaseMethod method) {
  for (const PhaseMethodInfo& m : Rows()) {
    if (m.method == method) return m.name;
  }
  return "unknown";
}

PhaseMethod ParsePhaseMethod(std::string_view name) {
  for (const PhaseMethodInfo& m : Rows()) {
    if (name == m.name) return m.method;
  }
  std::ostringstream list;
  for (const PhaseMethodInfo& m : Rows()) list << (&m == Rows().data() ? "" : ", ") << m.name;
  FRINGE_THROW(InvalidArgumentError)
      << "unknown phase method \"" << name << "\" (expected one of " << list.str() << ")";
}

std::vector<PhaseMethod> AllPhaseMethods() {
  std::vector<PhaseMethod> all;
  for (const PhaseMethodInfo& m : Rows()) all.push_back(m.method);
  return all;
}

bool PhaseMethodOptions::IsValid(std::string* why) const {
  std::ostringstream s;
  std::string inner;
  if (!phase.IsValid(&inner)) {
    s << "phase: " << inner;
  } else if (!(closed_form_tolerance_rad >= 0.0 && closed_form_tolerance_rad < 0.5)) {
    s << "closed_form_tolerance_rad = " << closed_form_tolerance_rad << ", expected [0, 0.5)";
  } else if (!aia.IsValid(&inner)) {
    s << "aia: " << inner;
  } else if (!carre.IsValid(&inner)) {
    s << "carre: " << inner;
  } else if (ratio_lut_size < 0 || ratio_lut_size == 1 || ratio_lut_size > (1 << 20)) {
    s << "ratio_lut_size = " << ratio_lut_size << ", expected 0 or 2 .. 2^20";
  } else if (!(std::isfinite(flat_offset_scale) && flat_offset_scale > 0.0)) {
    s << "flat_offset_scale = " << flat_offset_scale << ", expected a finite value > 0";
  } else if (!ftp.IsValid(&inner)) {
    s << "ftp: " << inner;
  } else {
    return true;
  }
  if (why != nullptr) *why = s.str();
  return false;
}

PhaseMethod ChoosePhaseMethod(std::span<const double> shifts,
                              double tolerance_rad,
                              bool saturation_checked) {
  size_t unknown = 0;
  for (size_t k = 0; k < shifts.size(); ++k) {
    if (std::isnan(shifts[k])) {
      ++unknown;
    } else if (!std::isfinite(shifts[k])) {
      FRINGE_THROW(InvalidArgumentError) << "phase method auto: shift " << k << " = " << shifts[k]
                                         << ", expected a finite value or unknown (NaN)";
    }
  }
  if (unknown == shifts.size() && !shifts.empty()) return PhaseMethod::kAia;
  if (unknown > 0) {
    FRINGE_THROW(InvalidArgumentError)
        << "phase method auto: " << unknown << " of " << shifts.size()
        << " shifts unknown; expected all known or all unknown";
  }
  for (const PhaseMethodInfo& m : Rows()) {
    if (!m.auto_candidate || static_cast<int>(shifts.size()) != m.min_frames) continue;
    if (saturation_checked && m.min_frames > 3) continue;
    if (phase_internal::PatternDeviation(shifts, m.step_rad) <= tolerance_rad) return m.method;
  }
  return PhaseMethod::kLeastSquares;
}

void RetrievePhase(std::span<const cv::Mat> frames,
                   std::span<const double> shifts,
                   const PhaseMethodOptions& options,
                   PhaseRetrieval* out) {
  FRINGE_CHECK(out != nullptr) << "RetrievePhase: out is null";
  std::string why;
  if (!options.IsValid(&why)) {
    FRINGE_THROW(InvalidArgumentError) << "RetrievePhase: options: " << why;
  }
  PhaseMethod method = options.method;
  if (method == PhaseMethod::kAuto) {
    if (frames.size() == 1) {
      method = PhaseMethod::kFtp;
    } else {
      const double level =
          frames.empty() ? 0.0 : SaturationLevel(frames[0].type(), options.phase.saturation_level);
      method = ChoosePhaseMethod(shifts, options.closed_form_tolerance_rad, level > 0.0);
    }
  }
  const PhaseMethodInfo& info = GetPhaseMethodInfo(method);
  out->method = method;
  out->iterations = 0;
  out->converged = true;
  out->shifts.assign(shifts.begin(), shifts.end());
  out->message = info.name;
  info.retrieve(frames, shifts, options, out);
  if (!out->shifts.empty()) out->message += "; shifts [" + ShiftList(out->shifts) + "]°";
}

PhaseRetrieval RetrievePhase(std::span<const cv::Mat> frames,
                             std::span<const double> shifts,
                             const PhaseMethodOptions& options) {
  PhaseRetrieval out;
  RetrievePhase(frames, shifts, options, &out);
  return out;
}

}  // namespace fringe
