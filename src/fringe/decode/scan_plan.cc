#include "fringe/decode/scan_plan.h"

#include "fringe/core/error.h"
#include "fringe/core/names.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace fringe {

namespace {

constexpr NamedValue<UnwrapMethod> kUnwrapMethodNames[] = {
    {UnwrapMethod::kAuto, "auto"},
    {UnwrapMethod::kHierarchical, "hierarchical"},
    {UnwrapMethod::kGrayCode, "gray"},
    {UnwrapMethod::kSpatial, "spatial"}};

}  // namespace

const char* ToString(UnwrapMethod method) { return NameOf(kUnwrapMethodNames, method); }

UnwrapMethod ParseUnwrapMethod(const std::string& name) {
  return ParseName(kUnwrapMethodNames, name, "unwrap method");
}

namespace {

// Periods that differ by less than this are one frequency (pattern files store decimals).
constexpr double kSamePeriodsTolerance = 1e-9;

std::string ImageList(const std::vector<int>& images) {
  std::ostringstream s;
  for (size_t i = 0; i < images.size(); ++i) s << (i ? ", " : "") << images[i];
  return s.str();
}

std::optional<AxisPlan> PlanAxis(const ScanPlan& plan,
                                 Axis axis,
                                 UnwrapMethod method,
                                 std::string* why) {
  AxisPlan result;
  result.axis = axis;
  double coarsest = INFINITY;
  for (size_t g = 0; g < plan.sinusoids.size(); ++g) {
    const SinusoidGroup& group = plan.sinusoids[g];
    if (group.axis != axis) continue;
    result.sinusoid_groups.push_back(static_cast<int>(g));
    if (result.finest_group < 0 || group.periods > plan.sinusoids[result.finest_group].periods) {
      result.finest_group = static_cast<int>(g);
    }
    coarsest = std::min(coarsest, group.periods);
  }
  if (result.finest_group < 0) return std::nullopt;
  const double finest = plan.sinusoids[result.finest_group].periods;

  int gray = -1;
  for (size_t g = 0; g < plan.grays.size(); ++g) {
    // A Gray code decodes the finest sinusoid when its stripes are no wider than a period.
    if (plan.grays[g].axis == axis && std::ldexp(1.0, plan.grays[g].bits) >= finest - 1e-9) {
      if (gray < 0 || plan.grays[g].bits > plan.grays[gray].bits) gray = static_cast<int>(g);
    }
  }
  const bool hierarchical_ok = coarsest <= 1.0 + kSamePeriodsTolerance;
  std::ostringstream need;
  need << "axis " << ToString(axis) << ": " << finest
       << "-period sinusoid needs a sinusoid of at most 1 period or a Gray code of >= "
       << static_cast<int>(std::ceil(std::log2(std::max(finest, 1.0))))
       << " bits for temporal unwrapping";

  int marker = -1;
  for (size_t m = 0; m < plan.markers.size(); ++m) {
    if (plan.markers[m].axis == axis && marker < 0) marker = static_cast<int>(m);
  }
  if (method == UnwrapMethod::kAuto) {
    method = hierarchical_ok ? UnwrapMethod::kHierarchical
             : gray >= 0     ? UnwrapMethod::kGrayCode
             : marker >= 0   ? UnwrapMethod::kSpatial
                             : UnwrapMethod::kGrayCode;
  }
  if (method == UnwrapMethod::kSpatial) {
    // One frequency unwrapped spatially, made absolute by the marker line of the axis.
    if (marker < 0) {
      *why = "axis " + std::string(ToString(axis)) +
             ": spatial unwrapping needs a marker image on this axis ({\"kind\": \"marker\", "
             "\"axis\": \"" +
             ToString(axis) + "\", \"u\": column}) to make the phase absolute";
      return std::nullopt;
    }
    result.method = UnwrapMethod::kSpatial;
    result.marker = marker;
    result.sinusoid_groups = {result.finest_group};
    return result;
  }
  if (method == UnwrapMethod::kHierarchical) {
    if (!hierarchical_ok) {
      *why = need.str() + " (hierarchical unwrapping asked for, no sinusoid of <= 1 period)";
      return std::nullopt;
    }
    result.method = UnwrapMethod::kHierarchical;
    std::sort(result.sinusoid_groups.begin(), result.sinusoid_groups.end(), [&](int a, int b) {
      return plan.sinusoids[a].periods < plan.sinusoids[b].periods;
    });
    return result;
  }
  if (gray < 0) {
    *why = need.str();
    return std::nullopt;
  }
  result.method = UnwrapMethod::kGrayCode;
  result.gray_group = gray;
  result.sinusoid_groups = {result.finest_group};
  return result;
}

}  // namespace

bool SinusoidGroup::ShiftsKnown() const {
  return std::all_of(shifts.begin(), shifts.end(), [](double s) { return std::isfinite(s); });
}

ScanPlan PlanScan(std::span<const PatternSpec> patterns,
                  UnwrapMethod method,
                  int min_group_images) {
  ScanPlan plan;
  for (size_t i = 0; i < patterns.size(); ++i) {
    const PatternSpec& p = patterns[i];
    std::string why;
    FRINGE_CHECK(p.IsValid(&why)) << "image " << i << ": " << why;
    const int index = static_cast<int>(i);
    switch (p.kind) {
      case PatternKind::kSinusoid: {
        auto it = std::find_if(plan.sinusoids.begin(), plan.sinusoids.end(), [&](const auto& g) {
          return g.axis == p.axis && std::abs(g.periods - p.periods) <= kSamePeriodsTolerance;
        });
        if (it == plan.sinusoids.end()) {
          plan.sinusoids.push_back({p.axis, p.periods, {}, {}});
          it = plan.sinusoids.end() - 1;
        }
        it->images.push_back(index);
        // "shift": null in the manifest: unknown, estimated by the phase method.
        it->shifts.push_back(p.shift_known ? p.shift : std::numeric_limits<double>::quiet_NaN());
        break;
      }
      case PatternKind::kGray: {
        auto it = std::find_if(plan.grays.begin(), plan.grays.end(), [&](const auto& g) {
          return g.axis == p.axis && g.bits == p.bits;
        });
        if (it == plan.grays.end()) {
          GrayGroup group;
          group.axis = p.axis;
          group.bits = p.bits;
          group.images.assign(p.bits, -1);
          plan.grays.push_back(group);
          it = plan.grays.end() - 1;
        }
        if (p.inverted) {
          if (it->inverted_images.empty()) it->inverted_images.assign(p.bits, -1);
          FRINGE_CHECK_EQ(it->inverted_images[p.bit], -1)
              << "image " << i << ": inverted Gray bit " << p.bit << " of axis " << ToString(p.axis)
              << " already given by image " << it->inverted_images[p.bit];
          it->inverted_images[p.bit] = index;
        } else {
          FRINGE_CHECK_EQ(it->images[p.bit], -1)
              << "image " << i << ": Gray bit " << p.bit << " of axis " << ToString(p.axis)
              << " already given by image " << it->images[p.bit];
          it->images[p.bit] = index;
        }
        break;
      }
      case PatternKind::kFlat:
        if (p.level >= 1.0 && plan.white_image < 0) plan.white_image = index;
        if (p.level <= 0.0 && plan.black_image < 0) plan.black_image = index;
        break;
      case PatternKind::kMarker:
        plan.markers.push_back({p.axis, index, p.position});
        break;
    }
  }
  for (const SinusoidGroup& g : plan.sinusoids) {
    FRINGE_CHECK_GE(static_cast<int>(g.images.size()), min_group_images)
        << "sinusoid " << ToString(g.axis) << " periods=" << g.periods << " (images "
        << ImageList(g.images) << "): at least " << min_group_images
        << (min_group_images == 1 ? " image is" : " phase shifts are") << " needed"
        << (min_group_images >= 3 ? " (or --phase-method ftp / 2+1 for fewer images)" : "");
  }
  for (const GrayGroup& g : plan.grays) {
    for (int b = 0; b < g.bits; ++b) {
      FRINGE_CHECK_GE(g.images[b], 0) << "Gray code axis " << ToString(g.axis) << " with " << g.bits
                                      << " bits: bit " << b << " has no image";
      if (!g.inverted_images.empty()) {
        FRINGE_CHECK_GE(g.inverted_images[b], 0)
            << "Gray code axis " << ToString(g.axis) << " with " << g.bits
            << " bits: inverted images given for some bits but not for bit " << b;
      }
    }
  }
  FRINGE_CHECK(!plan.sinusoids.empty())
      << "the scan has no sinusoid images: phase-shifted sinusoids are needed to reconstruct";

  std::string why_x, why_y;
  if (auto x = PlanAxis(plan, Axis::kX, method, &why_x)) plan.axes.push_back(*x);
  if (auto y = PlanAxis(plan, Axis::kY, method, &why_y)) plan.axes.push_back(*y);
  if (plan.axes.empty()) {
    FRINGE_THROW(InvalidArgumentError) << (why_x.empty() ? why_y : why_x);
  }
  return plan;
}

std::string ScanPlan::Describe() const {
  std::ostringstream s;
  for (size_t a = 0; a < axes.size(); ++a) {
    const AxisPlan& axis = axes[a];
    if (a) s << "; ";
    s << ToString(axis.axis) << ": " << ToString(axis.method) << " over ";
    for (size_t i = 0; i < axis.sinusoid_groups.size(); ++i) {
      const SinusoidGroup& g = sinusoids[axis.sinusoid_groups[i]];
      s << (i ? ", " : "") << g.images.size() << "-step x " << g.periods;
    }
    s << " periods";
    if (axis.method == UnwrapMethod::kSpatial) {
      s << " + marker at " << (axis.axis == Axis::kX ? "u = " : "v = ")
        << markers[axis.marker].position;
    }
    if (axis.method == UnwrapMethod::kGrayCode) {
      const GrayGroup& g = grays[axis.gray_group];
      s << " + " << g.bits << "-bit Gray code"
        << (g.inverted_images.empty() ? "" : " with inverted images");
    }
  }
  return s.str();
}

}  // namespace fringe
