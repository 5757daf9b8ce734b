#include "fringe/geometry/epipolar_domain_internal.h"

#include <array>
#include <limits>
#include <utility>

namespace fringe::triangulation_internal {
namespace {

/// Samples along each pixel's epipolar curve that locate the usable part of it.
constexpr int kDomainSamples = 16;
/// How far (projector px) an epipolar curve may bow beyond the chord between two domain
/// samples (1/15 of its length apart): bounds the search for corners clipped between samples.
constexpr double kCornerSlackPx = 2.0;
/// Slack of the projector image bounds when locating a pixel's domain (projector px).
constexpr double kBoundSlackPx = 1e-6;

}  // namespace

bool FindDomain(const EpipolarCurve& curve,
                const ImageBounds& b,
                double t_a,
                double t_b,
                double* d_a,
                double* d_b) {
  using Sample = EpipolarCurve::Sample;
  // (The bounds allow kBoundSlackPx so that a bound solved to 1e-10 px counts as in.)
  auto good = [&](const Sample& s) {
    return s.f >= b.f_lo - kBoundSlackPx && s.f <= b.f_hi + kBoundSlackPx &&
           s.g >= b.g_lo - kBoundSlackPx && s.g <= b.g_hi + kBoundSlackPx && s.df_dt > 0 &&
           s.det > 0;
  };
  // Distance (projector px) inside the image; negative outside.
  auto inside = [&](const Sample& s) {
    return std::min(std::min(s.f - b.f_lo, b.f_hi - s.f), std::min(s.g - b.g_lo, b.g_hi - s.g));
  };
  std::array<Sample, kDomainSamples> samples;
  std::array<double, kDomainSamples> sample_t;
  for (int i = 0; i < kDomainSamples; ++i) {
    sample_t[i] = t_a + (t_b - t_a) * i / (kDomainSamples - 1);
    samples[i] = curve.Eval(sample_t[i]);
  }
  int best_begin = 0, best_len = 0;
  for (int i = 0; i < kDomainSamples;) {
    if (!good(samples[i])) {
      ++i;
      continue;
    }
    int j = i;
    while (j < kDomainSamples && good(samples[j])) ++j;
    if (j - i > best_len) {
      best_len = j - i;
      best_begin = i;
    }
    i = j;
  }

  double seed_t = 0;  // a good point between samples when none of them is good
  int seed_lo = -1;   // ... between samples seed_lo and seed_lo + 1
  if (best_len == 0) {
    // The curve may still clip a corner of the image between two samples. The four margins
    // are nearly linear between samples: a clip is possible only where their positive parts
    // (with kCornerSlackPx for the curvature) overlap. There, maximise the distance inside
    // (golden section: unimodal over one interval).
    for (int i = 0; i + 1 < kDomainSamples && seed_lo < 0; ++i) {
      const Sample &s0 = samples[i], &s1 = samples[i + 1];
      const double m0[4] = {s0.f - b.f_lo, b.f_hi - s0.f, s0.g - b.g_lo, b.g_hi - s0.g};
      const double m1[4] = {s1.f - b.f_lo, b.f_hi - s1.f, s1.g - b.g_lo, b.g_hi - s1.g};
      double lam_lo = 0.0, lam_hi = 1.0;  // where every margin may be positive
      for (int m = 0; m < 4; ++m) {
        const double a0 = m0[m] + kCornerSlackPx, a1 = m1[m] + kCornerSlackPx;
        if (a0 < 0 && a1 < 0) {
          lam_hi = -1.0;
        } else if (a0 < 0) {
          lam_lo = std::max(lam_lo, a0 / (a0 - a1));
        } else if (a1 < 0) {
          lam_hi = std::min(lam_hi, a0 / (a0 - a1));
        }
      }
      if (!(lam_lo <= lam_hi) || !(s0.det > 0 && s1.det > 0)) continue;
      double lo_t = sample_t[i], hi_t = sample_t[i + 1];
      constexpr double kGolden = 0.6180339887498949;
      for (int iteration = 0; iteration < 40; ++iteration) {
        const double t1 = hi_t - kGolden * (hi_t - lo_t), t2 = lo_t + kGolden * (hi_t - lo_t);
        if (inside(curve.Eval(t1)) < inside(curve.Eval(t2))) {
          lo_t = t1;
        } else {
          hi_t = t2;
        }
      }
      seed_t = 0.5 * (lo_t + hi_t);
      if (good(curve.Eval(seed_t))) seed_lo = i;
    }
    if (seed_lo < 0) return false;
  }

  // The end between the good point tg and the bad sample bad_i.
  auto refine = [&](double tg, int bad_i) {
    const double tb = sample_t[bad_i];
    const Sample& sb = samples[bad_i];
    const bool f_out = sb.f < b.f_lo || sb.f > b.f_hi;
    const bool g_out = sb.g < b.g_lo || sb.g > b.g_hi;
    if (sb.df_dt > 0 && sb.det > 0 && (f_out || g_out)) {
      // Image bounds are crossed: solve for each exactly (Newton in the bracket) and keep the
      // first crossing from the good side.
      double best = tb;
      bool found = false;
      for (const bool use_f : {true, false}) {
        if (use_f ? !f_out : !g_out) continue;
        const double value = use_f ? sb.f : sb.g;
        const double bound =
            use_f ? (value < b.f_lo ? b.f_lo : b.f_hi) : (value < b.g_lo ? b.g_lo : b.g_hi);
        auto h = [&](double t) {
          const Sample sm = curve.Eval(t);
          return use_f ? std::make_pair(sm.f - bound, sm.df_dt)
                       : std::make_pair(sm.g - bound, sm.dg_dt);
        };
        const double t = SolveBracketed(h, tg, tb, 1e-10);
        if (std::abs(t - tg) <= std::abs(best - tg) && good(curve.Eval(t))) {
          best = t;
          found = true;
        }
      }
      if (found) return best;
    }
    // Otherwise (a fold, or the exit did not solve) bisect on the predicate, keeping the good
    // side.
    double lo_t = tg, hi_t = tb;
    for (int i = 0; i < 50; ++i) {
      const double mid = 0.5 * (lo_t + hi_t);
      if (good(curve.Eval(mid))) {
        lo_t = mid;
      } else {
        hi_t = mid;
      }
    }
    return lo_t;
  };
  if (seed_lo >= 0) {
    *d_a = refine(seed_t, seed_lo);  // bad samples on both sides of the seed
    *d_b = refine(seed_t, seed_lo + 1);
  } else {
    *d_a = sample_t[best_begin];
    *d_b = sample_t[best_begin + best_len - 1];
    if (best_begin > 0) *d_a = refine(*d_a, best_begin - 1);
    if (best_begin + best_len < kDomainSamples) *d_b = refine(*d_b, best_begin + best_len);
  }
  return *d_a < *d_b;
}

UnfoldedBox FindUnfoldedBox(const PinholeModel& proj, const internal::Distortion& proj_dist) {
  Eigen::Vector2d box_lo(std::numeric_limits<double>::infinity(),
                         std::numeric_limits<double>::infinity());
  Eigen::Vector2d box_hi = -box_lo;
  const double pyd = (proj.height * 0.5 - proj.K(1, 2)) / proj.K(1, 1);
  const double pxd = (proj.width * 0.5 - proj.K(0, 2) - proj.K(0, 1) * pyd) / proj.K(0, 0);
  const Eigen::Vector2d centre_d(pxd, pyd);
  auto normalized = [&](double u, double v) {
    const double yd = (v - proj.K(1, 2)) / proj.K(1, 1);
    return Eigen::Vector2d((u - proj.K(0, 2) - proj.K(0, 1) * yd) / proj.K(0, 0), yd);
  };
  auto add = [&](const Eigen::Vector2d& d) {
    Eigen::Vector2d p = proj_dist.Invert(d);
    if (!p.allFinite()) {
      // Bisect along the segment from the centre for the last invertible point.
      double lo = 0.0, hi = 1.0;
      for (int i = 0; i < 40; ++i) {
        const double mid = 0.5 * (lo + hi);
        if (proj_dist.Invert(centre_d + mid * (d - centre_d)).allFinite())
          lo = mid;
        else
          hi = mid;
      }
      p = proj_dist.Invert(centre_d + lo * (d - centre_d));
      if (!p.allFinite()) return;
    }
    box_lo = box_lo.cwiseMin(p);
    box_hi = box_hi.cwiseMax(p);
  };
  const int steps = 256;
  for (int i = 0; i <= steps; ++i) {
    const double a = static_cast<double>(i) / steps;
    const double u = -0.5 + a * proj.width, v = -0.5 + a * proj.height;
    add(normalized(u, -0.5));
    add(normalized(u, proj.height - 0.5));
    add(normalized(-0.5, v));
    add(normalized(proj.width - 0.5, v));
  }
  const Eigen::Vector2d margin = 0.02 * (box_hi - box_lo);
  box_lo -= margin;
  box_hi += margin;
  return {box_lo, box_hi};
}

}  // namespace fringe::triangulation_internal
