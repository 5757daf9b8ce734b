// Last line of defence against fringe-order errors: drops valid pixels that no neighbour
// direction confirms.
//
// For each of the 8 directions δ where p+δ and p+2δ are valid, the linear extrapolation
// 2Φ(p+δ) - Φ(p+2δ) predicts Φ(p) up to the local curvature and noise (σ = sqrt(6)·σ_Φ).
// A direction confirms p when |Φ(p) - prediction| < tolerance. A pixel with at least one usable
// direction and none confirming it is a fringe-order error the repair pass could not fix (it
// sits at the edge of the valid region, or in a small cluster) and is invalidated; so is a
// pixel without any usable direction (an island smaller than three pixels in every direction,
// which nothing can check). Pixels on one side of a genuine height step keep the directions
// into their own side, so steps survive.
#pragma once

#include <opencv2/core.hpp>

#include <span>
#include <string>
#include <vector>

namespace fringe {

struct OrderOutlierOptions {
  /// |Φ(p) - extrapolation| below this confirms p, radians; in (0, π). Must exceed about
  /// 4·sqrt(6)·σ_Φ plus the curvature over two pixels. Default 1.5.
  float tolerance_rad = 1.5f;
  /// Invalidate pixels that have no usable direction at all. Default true.
  bool drop_unverifiable = true;
  bool IsValid(std::string* why) const;
};

/// Marks in `unconfirmed` (H×W, 1 = would be removed) the valid pixels RemoveOrderOutliers
/// would invalidate, and returns how many; sets NaN wherever valid = 0 but changes nothing
/// else. A clean map (0) needs neither repair nor removal.
/// `contradicted` (optional) receives how many of them have a usable direction (all of which
/// disagree): only those can be fringe-order errors worth repairing; the others are merely
/// unverifiable.
long FindOrderOutliers(cv::Mat_<float>* phase,
                       const cv::Mat_<uint8_t>& valid,
                       cv::Mat_<uint8_t>* unconfirmed,
                       const OrderOutlierOptions& options = {},
                       long* contradicted = nullptr);

/// As FindOrderOutliers for a map that is already NaN wherever valid = 0 (as the temporal
/// unwrappers return it; nothing is written to it), listing the unconfirmed pixels as flat
/// indices y·W + x in ascending order instead of a mask. Returns how many.
long ListOrderOutliers(const cv::Mat_<float>& phase,
                       const cv::Mat_<uint8_t>& valid,
                       std::vector<int>* unconfirmed,
                       const OrderOutlierOptions& options = {},
                       long* contradicted = nullptr);

/// Sets phase = NaN and valid = 0 at the flat indices (continuous H×W maps).
void InvalidatePixels(std::span<const int> indices,
                      cv::Mat_<float>* phase,
                      cv::Mat_<uint8_t>* valid);

/// Sets phase = NaN and valid = 0 where `mask` is non-zero (all three H×W).
void InvalidatePixels(const cv::Mat_<uint8_t>& mask,
                      cv::Mat_<float>* phase,
                      cv::Mat_<uint8_t>* valid);

/// Invalidates (NaN, valid = 0) the unconfirmed pixels of an absolute phase map in place (and
/// sets NaN wherever valid = 0);
/// returns how many. `phase` H×W radians, `valid` H×W 0/1. Deterministic (decisions read
/// the map as it was on entry). Throws InvalidArgumentError for null/empty/mismatched maps
/// or invalid options.
long RemoveOrderOutliers(cv::Mat_<float>* phase,
                         cv::Mat_<uint8_t>* valid,
                         const OrderOutlierOptions& options = {});

}  // namespace fringe
