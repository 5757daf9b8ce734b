#include "fringe/mesh/smooth.h"

#include "fringe/core/error.h"
#include "fringe/core/names.h"

#include <cmath>
#include <sstream>

namespace fringe {
namespace {

constexpr NamedValue<SmoothMethod> kSmoothMethodNames[] = {
    {SmoothMethod::kLaplacian, "laplacian"},
    {SmoothMethod::kHc, "hc"},
    {SmoothMethod::kCurvatureFlow, "curvature-flow"},
    {SmoothMethod::kTaubin, "taubin"},
    {SmoothMethod::kNormalMean, "normal-mean"},
    {SmoothMethod::kNormalMedian, "normal-median"},
    {SmoothMethod::kFairing, "fairing"},
    {SmoothMethod::kBilateral, "bilateral"},
    {SmoothMethod::kDepthMean, "depth-mean"},
    {SmoothMethod::kDepthMedian, "depth-median"},
    {SmoothMethod::kSusan, "susan"},
};

// "<name> must be <range> (got <value>)".
bool OutOfRange(std::string* why, const char* name, const char* range, double value) {
  std::ostringstream s;
  s << name << " must be " << range << " (got " << value << ")";
  return Fail(why, s.str());
}

}  // namespace

std::string_view SmoothMethodName(SmoothMethod method) {
  return NameOf(kSmoothMethodNames, method);
}

SmoothMethod ParseSmoothMethod(std::string_view name) {
  return ParseName(kSmoothMethodNames, name, "smoothing method");
}

std::vector<SmoothMethod> AllSmoothMethods() { return AllValues(kSmoothMethodNames); }

bool IsDepthMapMethod(SmoothMethod method) {
  return method == SmoothMethod::kDepthMean || method == SmoothMethod::kDepthMedian ||
         method == SmoothMethod::kSusan;
}

bool SmoothOptions::IsValid(std::string* why) const {
  // Written as !(in range) so that NaN fails too.
  if (std::string_view(NameOf(kSmoothMethodNames, method)) == "unknown") {
    return Fail(why,
                "method is not a SmoothMethod (" + std::to_string(static_cast<int>(method)) + ")");
  }
  if (!(iterations >= 1)) return OutOfRange(why, "iterations", ">= 1", iterations);
  if (!(lambda > 0.0 && lambda <= 1.0)) return OutOfRange(why, "lambda", "in (0, 1]", lambda);
  if (method == SmoothMethod::kTaubin && !(mu < -lambda)) {
    std::ostringstream s;
    s << "mu must be < -lambda (got mu " << mu << ", lambda " << lambda << ")";
    return Fail(why, s.str());
  }
  if (!(hc_alpha >= 0.0 && hc_alpha <= 1.0)) {
    return OutOfRange(why, "hc_alpha", "in [0, 1]", hc_alpha);
  }
  if (!(hc_beta >= 0.0 && hc_beta <= 1.0)) return OutOfRange(why, "hc_beta", "in [0, 1]", hc_beta);
  if (!(flow_step_mm2 >= 0.0 && std::isfinite(flow_step_mm2))) {
    return OutOfRange(why, "flow_step_mm2", "finite and >= 0", flow_step_mm2);
  }
  if (!(normal_threshold >= -1.0 && normal_threshold < 1.0)) {
    return OutOfRange(why, "normal_threshold", "in [-1, 1)", normal_threshold);
  }
  if (!(vertex_iterations >= 1)) {
    return OutOfRange(why, "vertex_iterations", ">= 1", vertex_iterations);
  }
  if (!(sigma_c_mm >= 0.0 && std::isfinite(sigma_c_mm))) {
    return OutOfRange(why, "sigma_c_mm", "finite and >= 0", sigma_c_mm);
  }
  if (!(sigma_s_mm >= 0.0 && std::isfinite(sigma_s_mm))) {
    return OutOfRange(why, "sigma_s_mm", "finite and >= 0", sigma_s_mm);
  }
  if (!(radius_px >= 1 && radius_px <= 50)) {
    return OutOfRange(why, "radius_px", "in [1, 50]", radius_px);
  }
  if (!(susan_t_mm >= 0.0 && std::isfinite(susan_t_mm))) {
    return OutOfRange(why, "susan_t_mm", "finite and >= 0", susan_t_mm);
  }
  if (!(susan_sigma_px > 0.0 && std::isfinite(susan_sigma_px))) {
    return OutOfRange(why, "susan_sigma_px", "finite and > 0", susan_sigma_px);
  }
  return true;
}

}  // namespace fringe
