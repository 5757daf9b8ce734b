// The method table of spatial unwrapping and everything read from it: names, parsing, option
// checks and the dispatch of UnwrapSpatial and of its reference path. Each method's row and
// code are in its own file beside this one.
#include "fringe/unwrap/spatial.h"

#include "fringe/core/error.h"
#include "fringe/unwrap/spatial/common_internal.h"
#include "fringe/unwrap/spatial_reference.h"

#include <array>
#include <iterator>
#include <sstream>

namespace fringe {
namespace {

using spatial_internal::SpatialMethodRow;

// One line per method, in enum order (row i is SpatialMethod i; spatial_test.cc checks it).
constexpr const SpatialMethodRow* kRows[] = {
    &spatial_internal::kScanlineMethod,
    &spatial_internal::kFloodFillMethod,
    &spatial_internal::kQualityGuidedMethod,
    &spatial_internal::kMultilevelMethod,
    &spatial_internal::kReliabilityMethod,
    &spatial_internal::kGoldsteinMethod,
    &spatial_internal::kLeastSquaresMethod,
    &spatial_internal::kTiledMethod,
};

const SpatialMethodRow* FindRow(SpatialMethod method) {
  for (const SpatialMethodRow* row : kRows) {
    if (row->info.method == method) return row;
  }
  return nullptr;
}

}  // namespace

std::span<const SpatialMethodInfo> SpatialMethods() {
  // Copied on first use (the rows are constant-initialised in their files, so this is safe
  // from other files' static initialisers too).
  static const std::array<SpatialMethodInfo, std::size(kRows)> methods = [] {
    std::array<SpatialMethodInfo, std::size(kRows)> out{};
    for (size_t i = 0; i < out.size(); ++i) out[i] = kRows[i]->info;
    return out;
  }();
  return methods;
}

const SpatialMethodInfo& GetSpatialMethodInfo(SpatialMethod method) {
  for (const SpatialMethodInfo& info : SpatialMethods()) {
    if (info.method == method) return info;
  }
  FRINGE_THROW(InvalidArgumentError)
      << "GetSpatialMethodInfo: method = " << static_cast<int>(method) << " is not a SpatialMethod";
}

const char* ToString(SpatialMethod method) {
  const SpatialMethodRow* row = FindRow(method);
  return row != nullptr ? row->info.name : "unknown";
}

std::vector<SpatialMethod> AllSpatialMethods() {
  std::vector<SpatialMethod> methods;
  for (const SpatialMethodInfo& info : SpatialMethods()) methods.push_back(info.method);
  return methods;
}

SpatialMethod ParseSpatialMethod(const std::string& name) {
  std::ostringstream names;
  for (const SpatialMethodInfo& info : SpatialMethods()) {
    if (name == info.name) return info.method;
    names << (names.tellp() > 0 ? ", " : "") << info.name;
  }
  FRINGE_THROW(InvalidArgumentError) << "unknown spatial unwrapping method \"" << name
                                     << "\" (expected one of " << names.str() << ")";
}

bool SpatialUnwrapOptions::IsValid(std::string* why) const {
  using spatial_internal::kQueued;
  std::ostringstream s;
  if (quality_levels < 1 || quality_levels > 256) {
    s << "quality_levels = " << quality_levels << ", expected 1 <= quality_levels <= 256";
  } else if (method == SpatialMethod::kTiledMultilevel && quality_levels > kQueued) {
    s << "quality_levels = " << quality_levels << ", expected <= " << int{kQueued} << " for tiled";
  } else if (band_rows < 1) {
    s << "band_rows = " << band_rows << ", expected >= 1";
  } else if (min_region_pixels < 1) {
    s << "min_region_pixels = " << min_region_pixels << ", expected >= 1";
  } else if (residue_filter_size < 1 || residue_filter_size % 2 == 0) {
    s << "residue_filter_size = " << residue_filter_size << ", expected an odd value >= 1";
  } else if (max_box_size < 3 || max_box_size % 2 == 0) {
    s << "max_box_size = " << max_box_size << ", expected an odd value >= 3";
  } else if (max_iterations < 1) {
    s << "max_iterations = " << max_iterations << ", expected >= 1";
  } else if (!(tolerance > 0.0 && tolerance < 1.0)) {
    s << "tolerance = " << tolerance << ", expected 0 < tolerance < 1";
  } else {
    if (FindRow(method) != nullptr) return true;
    s << "method = " << static_cast<int>(method) << " is not a SpatialMethod";
  }
  return Fail(why, s.str());
}

SpatialUnwrapResult UnwrapSpatial(const cv::Mat& wrapped,
                                  const cv::Mat& valid,
                                  const cv::Mat& quality,
                                  const SpatialUnwrapOptions& options) {
  // The row's entry point checks the inputs and options; for a value that is not a method the
  // same checks throw (the inputs first, then the method, as for any invalid option).
  if (FindRow(options.method) == nullptr)
    spatial_internal::CheckUnwrap(wrapped, valid, quality, options);
  return GetSpatialMethodInfo(options.method).unwrap(wrapped, valid, quality, options);
}

namespace internal {

SpatialUnwrapResult UnwrapSpatialReference(const cv::Mat& wrapped,
                                           const cv::Mat& valid,
                                           const cv::Mat& quality,
                                           const SpatialUnwrapOptions& options) {
  spatial_internal::CheckUnwrap(wrapped, valid, quality, options);
  return FindRow(options.method)->reference(wrapped, valid, quality, options);
}

}  // namespace internal
}  // namespace fringe
