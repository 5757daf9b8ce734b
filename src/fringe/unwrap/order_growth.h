// Spatial extension of an absolute phase map into pixels whose temporal decision was too
// noisy to trust.
//
// Temporal unwrapping of a pixel decides its fringe order from the coarse levels, whose
// noise is amplified by the frequency ratio (DESIGN §4): at low modulation it fails often.
// The finest wrapped phase of the same pixel is R times less noisy, and a smooth surface
// predicts the pixel's absolute phase from its already-unwrapped neighbours. For a candidate
// pixel p (finest wrapped phase valid, absolute phase not), each direction δ with p+δ and
// p+2δ unwrapped gives the linear prediction 2Φ(p+δ) - Φ(p+2δ) and the order
// k = round((prediction - φ(p))/2π). When at least `min_predictions` directions exist, all
// of them agree on k, and each lies within `tolerance_rad` of φ(p) + 2πk, p gets that order.
// Layers grow one pixel ring at a time (double-buffered, so thread count does not matter),
// at most `max_layers` rings. A pixel reached only from across a height step h gets a
// prediction off by h: it is rejected unless h lies within the tolerance of a multiple of 2π
// (a step of ~2π looks like a smooth continuation to any spatial method).
#pragma once

#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace fringe {

struct OrderGrowthOptions {
  int max_layers = 8;          ///< rings grown, >= 0 (0 = off). Default 8.
  int min_predictions = 2;     ///< agreeing linear predictions needed, in [1, 8]. Default 2.
  float tolerance_rad = 1.0f;  ///< |φ + 2πk - prediction| allowed, in (0, π). Default 1.0.
  bool IsValid(std::string* why) const;
};

/// Extends `absolute` (H×W rad) and `valid` in place into pixels where
/// `wrapped_valid` is set, using `wrapped` (H×W rad in (-π, π], the finest level of the same
/// absolute phase). Returns the number of pixels added. Throws InvalidArgumentError on
/// size mismatches, null pointers or invalid options.
///
/// `temporal` (optional, H×W rad, NaN = none): the candidates' own temporal estimates of the
/// absolute phase, too noisy to trust alone. When given, a candidate is accepted only where
/// the spatial order and its temporal estimate agree (|Φ - temporal| < π): two independent
/// decisions must fail together for an error, and candidates without an estimate stay out.
long GrowFringeOrders(const cv::Mat_<float>& wrapped,
                      const cv::Mat_<uint8_t>& wrapped_valid,
                      cv::Mat_<float>* absolute,
                      cv::Mat_<uint8_t>* valid,
                      const OrderGrowthOptions& options = {},
                      const cv::Mat_<float>* temporal = nullptr);

/// As above for callers that already hold the candidates as a list: `candidates` are flat
/// indices y·W + x of pixels with a valid wrapped phase and no absolute phase, `temporal`
/// (optional, same length) their temporal estimates (NaN = none). Both lists are consumed:
/// on return they hold the candidates that were not added. Throws InvalidArgumentError on
/// size mismatches, an index outside the map, null pointers or invalid options.
long GrowFringeOrders(const cv::Mat_<float>& wrapped,
                      std::vector<int>* candidates,
                      std::vector<float>* temporal,
                      cv::Mat_<float>* absolute,
                      cv::Mat_<uint8_t>* valid,
                      const OrderGrowthOptions& options = {});

}  // namespace fringe
