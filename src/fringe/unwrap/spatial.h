// Spatial phase unwrapping: the absolute phase of one wrapped phase map, up to one multiple of
// 2π per connected region, from the continuity of the phase between neighbouring pixels.
//
// Every method works on the 4-neighbour graph of the valid pixels: each 4-connected region of
// the mask (a "region", labelled 1..n) is unwrapped on its own and nothing propagates through
// an invalid pixel. Within a region the unwrapped phase ψ is congruent to the wrapped phase φ
// (ψ = φ + 2πk, k integer, for every method, the least-squares one included after its
// congruence step), so ψ is exact wherever the method decided the right order k. The offset
// of a region (one 2πk for all its pixels) is arbitrary: spatial continuity cannot know it.
// Make the phase absolute with a projected marker or a reference phase map (marker.h).
//
// Methods (SpatialMethod, CLI names in brackets; SpatialMethods() is the table of them, each
// row defined beside its code in fringe/unwrap/spatial/<method>.cc):
//   scanline [scanline]     raster order, each pixel from its left (else upper) neighbour;
//                           pixels raster order cannot reach are filled breadth-first.
//   flood fill [flood]      breadth-first from the region's best pixel, ignores quality.
//   quality-guided [quality] Ghiglia & Pritt path following: always the best pixel of the
//                           border next (binary heap on the quality).
//   multilevel quality-guided [multilevel] after Zhang, Li & Yau (2007): the quality is
//                           quantised into `quality_levels` levels that halve towards the
//                           worst pixels (the best half, the next quarter, ..., the worst
//                           2^-(levels-1)); the border is a bucket queue with one FIFO per
//                           level, so pixels of the best non-empty level go first and inside
//                           a level in FIFO order. A pixel is unwrapped when it leaves the
//                           border, to the order its unwrapped neighbours vote for, each
//                           weighted by its quality (ties: the best neighbour's).
//                           O(pixels); the real-time member of the family.
//   reliability sorting [reliability] Herráez et al. (2002): edges sorted by increasing
//                           D²_i + D²_j (squared second differences of their two pixels, see
//                           SecondDifferenceReliability; ties in raster order), merged in that
//                           order into groups (non-continuous path; union-find with 2π
//                           offsets). Exact: the largest edge of each 2×2 loop, which the merge
//                           would reject, is dropped before an exact radix sort. Uses only its
//                           own reliability, not `quality`.
//   tiled multilevel [tiled] the multilevel growth on bands of `band_rows` rows at once (in
//                           parallel), each over its rows plus an overlap of
//                           max(8, band_rows/16) rows on either side; the bands' pieces
//                           (4-connected components of the mask within a band) are joined by
//                           integer 2π offsets, voted by the pixels two bands share (weighted
//                           by quality), in order of decreasing vote weight (union-find over
//                           the pieces). Seams sit within a quarter band of their nominal rows,
//                           away from low-quality rows. Where two bands disagree on a shared
//                           pixel the map is unwrapped by multilevel instead (same result as
//                           multilevel, at the cost of both). Regions, labels and masks as
//                           every method; independent of the thread count.
//   Goldstein branch cuts [goldstein] Goldstein, Zebker & Werner (1988): residues of the 2×2
//                           loops are joined by branch cuts (growing boxes, to the border or
//                           mask when unbalanced) and the phase is flood-filled without
//                           crossing a cut; cut pixels are filled last. Optional residue
//                           removal filter first (`residue_filter_size`): φ is smoothed as
//                           atan2(box(sin φ), box(cos φ)), which removes most noise-induced
//                           residues; the orders found are applied to the unfiltered φ.
//   weighted least squares [wls] Ghiglia & Romero (1994): minimises Σ w (∇ψ - wrap(∇φ))² by
//                           preconditioned conjugate gradients with the unweighted DCT
//                           (Neumann) Poisson solver as the preconditioner; edge weight =
//                           min of the two pixels' squared normalised quality (0 across the
//                           mask). The smooth solution is then made congruent to φ.
//
// Quality (`quality`, larger = better, CV_32F, optional): guides quality-guided, multilevel,
// flood fill (seed) and least squares (weights). Without one the second-difference
// reliability of Herráez et al. is used (SecondDifferenceReliability). Quality maps from
// modulation, modulation/σ and phase-derivative variance are in fringe/phase/quality_map.h.
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace fringe {

enum class SpatialMethod {
  kScanline,
  kFloodFill,
  kQualityGuided,
  kMultilevelQualityGuided,
  kReliabilitySorting,
  kGoldstein,
  kWeightedLeastSquares,
  kTiledMultilevel,
};

/// CLI name: "scanline", "flood", "quality", "multilevel", "reliability", "goldstein", "wls",
/// "tiled" (SpatialMethodInfo::name); "unknown" for a value that is not a SpatialMethod.
const char* ToString(SpatialMethod method);
/// Inverse of ToString. Throws InvalidArgumentError listing the names for an unknown one.
SpatialMethod ParseSpatialMethod(const std::string& name);
/// Every method, in enum order (the methods of SpatialMethods()).
std::vector<SpatialMethod> AllSpatialMethods();

struct SpatialUnwrapOptions {
  /// Default: reliability sorting, the most robust fast method in docs/unwrap.md.
  SpatialMethod method = SpatialMethod::kReliabilitySorting;
  /// Multilevel quality-guided: number of quantised quality levels, in [1, 256]; level l < L-1
  /// holds the quality ranks [1 - 2^-l, 1 - 2^-(l+1)), the last the worst 2^-(L-1). Default 8.
  int quality_levels = 8;
  /// Tiled multilevel: nominal height of its bands, >= 1; the map is cut into
  /// max(1, rows / band_rows) bands. quality_levels <= 253 for this method. Default 128.
  int band_rows = 128;
  /// Regions with fewer pixels than this are left invalid (too small to trust), >= 1.
  /// Default 1 (keep all).
  int min_region_pixels = 1;
  /// Goldstein: side of the box filter of the residue removal filter, odd, 1 = off. Default 3.
  int residue_filter_size = 3;
  /// Goldstein: largest side of the search box for a residue's partners, odd, >= 3.
  /// An unbalanced tree is then cut to the nearest border. Default 31.
  int max_box_size = 31;
  /// Least squares: conjugate-gradient iterations at most, >= 1. Default 50.
  int max_iterations = 50;
  /// Least squares: stop when ‖r‖ <= tolerance·‖r₀‖, in (0, 1). Default 1e-3.
  double tolerance = 1e-3;
  /// Count the input's residues into SpatialUnwrapResult::residues (fused into the quality
  /// pass of flood fill, quality-guided and multilevel; a parallel pass of its own for the
  /// others); false leaves it 0. Default true.
  bool count_residues = true;

  bool IsValid(std::string* why) const;
};

struct SpatialUnwrapResult {
  /// H×W, unwrapped phase ψ (radians, ψ = φ + 2πk); NaN where invalid.
  cv::Mat_<float> phase;
  /// H×W, 1 = unwrapped (valid input, finite φ, in a region of >= min_region_pixels).
  cv::Mat_<uint8_t> valid;
  /// H×W, region label 1..regions of each valid pixel (4-connected components of valid),
  /// 0 elsewhere. One 2π offset per region is arbitrary.
  cv::Mat_<int32_t> labels;
  int regions = 0;
  /// Residues (2×2 loops of valid pixels whose wrapped differences sum to ±2π) of the input,
  /// before any filter.
  long residues = 0;
  /// Goldstein: residues left after the residue removal filter; pixels on branch cuts.
  long filtered_residues = 0;
  long cut_pixels = 0;
  /// Least squares: iterations run and the final relative residual ‖r‖/‖r₀‖.
  int iterations = 0;
  double relative_residual = 0.0;
};

/// Unwraps `wrapped` (H×W CV_32FC1, radians; any real value is re-wrapped; NaN allowed) over
/// `valid` (H×W CV_8UC1, non-zero = usable; empty = every finite pixel) with `quality`
/// (H×W CV_32FC1, larger = better, non-finite = worst; empty = second-difference
/// reliability). Throws InvalidArgumentError on an empty map, wrong types, size mismatches
/// (naming both sizes) or invalid options. Runs GetSpatialMethodInfo(options.method).unwrap.
SpatialUnwrapResult UnwrapSpatial(const cv::Mat& wrapped,
                                  const cv::Mat& valid,
                                  const cv::Mat& quality,
                                  const SpatialUnwrapOptions& options = {});

/// One row of the method table: what the CLI, help texts, benchmarks and tests know of a
/// method. Each method's row is defined in its own file (fringe/unwrap/spatial/<method>.cc).
struct SpatialMethodInfo {
  SpatialMethod method;
  /// CLI name (ToString, ParseSpatialMethod), e.g. "multilevel".
  const char* name;
  /// One line for help texts.
  const char* summary;
  /// The SpatialUnwrapOptions fields the method reads, comma-separated, e.g.
  /// "quality_levels, min_region_pixels, count_residues".
  const char* options;
  /// Whether the method reads the caller's `quality` map (false: it ignores it).
  bool uses_quality;
  /// UnwrapSpatial for this method (options.method is ignored): the same checks and errors.
  SpatialUnwrapResult (*unwrap)(const cv::Mat& wrapped,
                                const cv::Mat& valid,
                                const cv::Mat& quality,
                                const SpatialUnwrapOptions& options);
};

/// Every method's row, in enum order (row i describes SpatialMethod i).
std::span<const SpatialMethodInfo> SpatialMethods();
/// The row of `method`. Throws InvalidArgumentError for a value that is not a SpatialMethod.
const SpatialMethodInfo& GetSpatialMethodInfo(SpatialMethod method);

/// Second-difference reliability of Herráez et al. (2002): R = 1/D with
/// D² = H² + V² + D₁² + D₂², H = W(φ(x-1) - φ) - W(φ - φ(x+1)) and likewise vertically and on
/// both diagonals (W = wrap to (-π, π]). H×W CV_32FC1. A second difference counts only where
/// its three pixels are valid and finite; a pixel with c < 4 of them (image border, next to
/// the mask) gets D² = 1e4·(1 + 4·(their sum of squares)/c), so it ranks below every interior
/// pixel (interior D² < 4·(2π)²) as in Herráez et al.'s code, yet in order among its kind;
/// 0 where none or the pixel itself is invalid; D = 0 gives 1e6. Parallel over rows. Throws as
/// UnwrapSpatial.
cv::Mat_<float> SecondDifferenceReliability(const cv::Mat& wrapped, const cv::Mat& valid);

/// Residues of `wrapped` over `valid` (as UnwrapSpatial): H×W CV_8SC1 charge (+1, -1, 0) of
/// the 2×2 loop whose top-left pixel is (y, x) (last row and column 0); loops with an invalid
/// or non-finite corner count 0. `count` (may be null) gets the number of non-zero charges.
cv::Mat_<int8_t> DetectResidues(const cv::Mat& wrapped, const cv::Mat& valid, long* count);

}  // namespace fringe
