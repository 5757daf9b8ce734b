// Spatial consistency of fringe orders: repairs isolated 2π errors of an absolute phase map.
//
// Pixel-wise temporal unwrapping decides each fringe order alone (see temporal.h, whose
// failure rate follows the temporal unwrapping law of DESIGN.md §4). Its errors are isolated
// pixels moved by a multiple of 2π; a smooth surface is locally close to a plane, so such a
// pixel stands out against its neighbours by that multiple.
//
// Test per valid pixel p, over the point-symmetric pairs (n, m) = (p+δ, p-δ) of a (2r+1)×(2r+1)
// window where both members are valid: with d_n = Φ(n) - Φ(p), d_m = Φ(m) - Φ(p), the pair
// supports the correction Φ(p) += 2π·k when round(d_n/2π) = round(d_m/2π) = k and the second
// difference s = d_n + d_m is within the tolerance of 4π·k. s is free of any local slope (0 on
// a plane, whatever its tilt); a pixel alone off by -2π·k gives s = 4π·k, while pairs holding
// another wrong pixel disagree (s ≈ ±2π) and support nothing. When at least `min_agreement`
// of the usable pairs support one k != 0, p is moved by 2π·k.
//
// Why genuine surfaces survive: a straight height step is a half-plane, which holds at most
// one member of a point-symmetric pair unless it holds p itself, so a pair across a step has
// members that round differently (for heights h > π) or s = ±h (h < π): it never supports a
// k != 0. At a convex corner, or on a feature thinner than the window, both members may lie
// across (s = 2h): that supports a false k only for heights within tolerance/2 of a multiple
// of 2π. Slopes cancel in s; they only have to keep |d| < π over the window (about
// π/(r·sqrt(2)) rad/pixel along a diagonal, π/r along an axis). Curvature (s ≈ δᵀ·Hessian·δ)
// and noise (σ_s = sqrt(6)·σ_Φ) count against the tolerance. Errors closer than r pixels to a
// genuine step are usually left unrepaired.
//
// Passes are double-buffered (every decision of a pass reads the map as the pass found it),
// so the result does not depend on the thread count. Only pixels whose window changed are
// re-examined in later passes.
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <string>

namespace fringe {

/// Options of RepairFringeOrders.
struct OrderConsistencyOptions {
  /// Half-size r of the (2r+1)×(2r+1) window, pixels; in [1, 7]. 2 (default) gives 12 pairs.
  int window_radius = 2;
  /// A pair supports order correction k when its second difference is within this of -4πk,
  /// radians; in (0, 2π). It must exceed about 4·sqrt(6)·σ_Φ (phase noise) plus the curvature
  /// term over the window. Heights within half of it of a multiple of 2π can be mistaken for
  /// order errors at convex corners of a step. Default 1.5.
  float pair_tolerance_rad = 1.5f;
  /// Fraction of the usable pairs that must support the same k != 0 to move a pixel; in
  /// (0.5, 1]. Default 0.6.
  float min_agreement = 0.6f;
  /// Fewer usable pairs than this: the pixel is neither repaired nor invalidated; >= 1.
  /// Default 2 (a pixel on the image border keeps the pairs along the border).
  int min_pairs = 2;
  /// Upper bound on the number of repair passes; >= 1. Default 10.
  int max_iterations = 10;
  /// After repair, a pixel where fewer than this fraction of the usable pairs support k = 0
  /// (its neighbourhood is inconsistent in a way no integer fixes) is invalidated; in [0, 1].
  /// 0 (default) disables it. Pixels along genuine steps taller than the tolerance have low
  /// consistency too: enable it only for surfaces without such steps.
  float min_consistency = 0.0f;

  /// On failure returns false and says why in `why` (may be null).
  bool IsValid(std::string* why) const;
};

/// What RepairFringeOrders did.
struct OrderConsistencySummary {
  /// Order corrections applied (a pixel moved in two passes counts twice).
  long pixels_changed = 0;
  /// Pixels set invalid: inconsistent ones, and valid ones with a non-finite phase.
  long pixels_invalidated = 0;
  /// Repair passes run (the last one changed nothing unless max_iterations capped them).
  int iterations = 0;
};

/// Repairs isolated fringe-order errors of an absolute phase map in place (see the file
/// comment for the test). `phase` H×W radians, `valid` H×W 0/1. On return, invalid pixels are
/// NaN in `phase` and 0 in `valid` (valid pixels with a non-finite phase become invalid).
///
/// Throws InvalidArgumentError for: null pointers, empty maps, a size mismatch, invalid
/// options.
OrderConsistencySummary RepairFringeOrders(cv::Mat_<float>* phase,
                                           cv::Mat_<uint8_t>* valid,
                                           const OrderConsistencyOptions& options = {});

}  // namespace fringe
