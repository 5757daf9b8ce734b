// Smoothing of finished scans: surface smoothers on a triangle mesh (they move the vertices,
// leave the topology and the attributes alone) and depth filters on the organized XYZ map
// (they move each point along its own camera ray, so a pixel stays that pixel).
//
//   SmoothOptions options;
//   options.method = SmoothMethod::kTaubin;
//   SmoothSummary summary = SmoothMesh(&mesh, options);
//
// References:
//   [Taubin 1995]      G. Taubin, "A signal processing approach to fair surface design",
//                      SIGGRAPH 1995.
//   [Vollmer 1999]     J. Vollmer, R. Mencl, H. Müller, "Improved Laplacian smoothing of noisy
//                      surface meshes", Eurographics 1999.
//   [Desbrun 1999]     M. Desbrun, M. Meyer, P. Schröder, A. Barr, "Implicit fairing of
//                      irregular meshes using diffusion and curvature flow", SIGGRAPH 1999.
//   [Meyer 2003]       M. Meyer, M. Desbrun, P. Schröder, A. Barr, "Discrete
//                      differential-geometry operators for triangulated 2-manifolds", 2003.
//   [Sun 2007]         X. Sun, P. Rosin, R. Martin, F. Langbein, "Fast and effective
//                      feature-preserving mesh denoising", IEEE TVCG 13(5), 2007.
//   [Fleishman 2003]   S. Fleishman, I. Drori, D. Cohen-Or, "Bilateral mesh denoising",
//                      SIGGRAPH 2003.
//   [Smith 1997]       S. Smith, J. Brady, "SUSAN — a new approach to low level image
//                      processing", IJCV 23(1), 1997.
#pragma once

#include "fringe/core/progress.h"
#include "fringe/mesh/surface_mesh.h"

#include <opencv2/core.hpp>

#include <string>
#include <string_view>
#include <vector>

namespace fringe {

enum class SmoothMethod {
  /// Umbrella operator, uniform weights: x ← x + λ (mean of the ring − x). Shrinks.
  kLaplacian,
  /// Laplacian step followed by the push-back of [Vollmer 1999] (α, β); keeps volume.
  kHc,
  /// Mean-curvature flow [Desbrun 1999], implicit Euler (I − λdt L) X' = X with the cotangent
  /// Laplace–Beltrami operator normalised by the mixed Voronoi area [Meyer 2003].
  kCurvatureFlow,
  /// λ|μ low-pass [Taubin 1995]: a λ step then a μ step per iteration; no shrink.
  kTaubin,
  /// Face normals replaced by the mean over their vertex-adjacent faces, then the vertices
  /// moved to fit them (vertex update of [Sun 2007]).
  kNormalMean,
  /// As kNormalMean with the vector median (the neighbour normal with the least sum of angles
  /// to the others) instead of the mean: keeps creases.
  kNormalMedian,
  /// Two-step fairing of [Sun 2007]: normals filtered with weights (n_i·n_j − T)² where
  /// n_i·n_j > T, then the same vertex update.
  kFairing,
  /// Bilateral mesh denoising [Fleishman 2003]: each vertex moves along its normal by the
  /// bilateral mean of its neighbours' offsets within 2σ_c.
  kBilateral,
  /// Organized map: mean depth over the (2r+1)² window of valid pixels.
  kDepthMean,
  /// Organized map: median depth over the same window.
  kDepthMedian,
  /// Organized map: SUSAN noise filter [Smith 1997] on the depth.
  kSusan,
};

/// "laplacian", "hc", "curvature-flow", "taubin", "normal-mean", "normal-median", "fairing",
/// "bilateral", "depth-mean", "depth-median", "susan".
std::string_view SmoothMethodName(SmoothMethod method);
/// The method named `name`; throws InvalidArgumentError
/// `unknown smoothing method "<name>" (expected one of laplacian, hc, …)`.
SmoothMethod ParseSmoothMethod(std::string_view name);
/// Every method, in table order.
std::vector<SmoothMethod> AllSmoothMethods();
/// True for the methods on the organized map (depth-mean, depth-median, susan).
bool IsDepthMapMethod(SmoothMethod method);

/// IsValid checks every field whatever the method (each default is valid), except mu against
/// lambda, which only taubin uses.
///
/// Boundary vertices of a mesh (on an edge used by one triangle): with keep_boundary false,
/// laplacian, hc and taubin average a boundary vertex over its boundary neighbours only (the
/// polygon of the boundary is smoothed as a curve, so open scans do not curl inwards), and
/// curvature-flow moves it by the curve-shortening flow of the boundary polygon (weights
/// 1/|edge|, normalised by half the length of its two boundary edges); the normal-based
/// methods and bilateral move boundary vertices like the others (along normals, which does
/// not curl). With keep_boundary true every method leaves boundary vertices where they are.
struct SmoothOptions {
  SmoothMethod method = SmoothMethod::kTaubin;
  /// Passes, >= 1. Taubin: one pass = a λ step and a μ step. normal-*/fairing: one pass = one
  /// normal filter and `vertex_iterations` vertex updates. curvature-flow: implicit steps.
  int iterations = 10;
  /// laplacian and taubin step λ, (0, 1].
  double lambda = 0.5;
  /// taubin second step μ, < -lambda (the pass band k_PB = 1/λ + 1/μ is then > 0); checked
  /// only for taubin.
  double mu = -0.53;
  /// hc: weight of the original points in the push-back, [0, 1] (0 = the previous pass only).
  double hc_alpha = 0.0;
  /// hc: weight of a vertex's own difference against its neighbours' mean, [0, 1].
  double hc_beta = 0.5;
  /// curvature-flow: λ·dt per iteration, mm², >= 0; 0 = (mean edge length of the input)². The
  /// flow is dX/dt = ΔX = −2H n, so a sphere of radius R shrinks as R² = R0² − 4 t with
  /// t = iterations × flow_step_mm2.
  double flow_step_mm2 = 0.0;
  /// fairing: threshold T on n_i·n_j (cosine), [-1, 1); neighbours below it get no weight.
  double normal_threshold = 0.5;
  /// normal-mean, normal-median, fairing: vertex updates per normal filter pass, >= 1.
  int vertex_iterations = 5;
  /// bilateral: spatial σ_c, mm, >= 0; 0 = the mean edge length of the input. The
  /// neighbourhood is every vertex within 2σ_c reached through edges from the vertex.
  double sigma_c_mm = 0.0;
  /// bilateral: offset (range) σ_s, mm, >= 0; 0 = the median over the vertices of the standard
  /// deviation of the offsets in their neighbourhood, measured on the input (the "σ_s = std of
  /// the offsets" of [Fleishman 2003], the median standing in for its user-picked smooth patch).
  double sigma_s_mm = 0.0;
  /// depth-mean, depth-median, susan: window radius r (window (2r+1)²), pixels, [1, 50].
  int radius_px = 1;
  /// susan: depth similarity t (the brightness threshold of [Smith 1997]), mm, >= 0;
  /// 0 = 3 σ̂, σ̂ the map's depth noise estimated robustly from the second differences along
  /// rows (σ̂ = 1.4826 · median|z_{c−1}/2 − z_c + z_{c+1}/2| / √1.5), at least 1e-6 mm.
  double susan_t_mm = 0.0;
  /// susan: spatial σ of the window weights, pixels, > 0.
  double susan_sigma_px = 1.0;
  /// Leave boundary vertices of a mesh fixed (see above).
  bool keep_boundary = false;

  /// False, with the reason in `why` (optional), when a field is out of range, e.g.
  /// "iterations must be >= 1 (got 0)" or "mu must be < -lambda (got mu -0.4, lambda 0.5)".
  bool IsValid(std::string* why = nullptr) const;
};

struct SmoothSummary {
  int iterations = 0;                 ///< passes run.
  double mean_displacement_mm = 0.0;  ///< mean |x_out − x_in| over the vertices (valid pixels).
  double max_displacement_mm = 0.0;   ///< largest |x_out − x_in|.
  double time_ms = 0.0;               ///< wall time of the call.
};

/// Smooths the vertex positions of `mesh` (#V, mm) with a mesh method; triangles, colours,
/// quality, uvs, pixels and texture are untouched; normals, when the mesh had them, are
/// recomputed (area-weighted) at the end. Runs in parallel (oneTBB); neighbours are built once
/// per call. Throws InvalidArgumentError for invalid options (IsValid's message), a depth-map
/// method ("depth-mean is a depth-map method; use SmoothDepthMap"), a mesh without triangles
/// ("<method> smoothing needs triangles; this is a point cloud") or a mesh that fails
/// CheckMesh ("mesh: <reason>").
SmoothSummary SmoothMesh(SurfaceMesh* mesh,
                         const SmoothOptions& options,
                         const ProgressCallback& progress = {});

/// Filters the depth of the organized map `xyz` (H × W CV_32FC3, mm, camera frame) in place
/// with a depth-map method: each usable pixel p (valid != 0, finite, z > 0) moves along its ray
/// to p · z'/z, z' the filtered depth over the usable pixels of its window. Other pixels are
/// untouched and never read. valid  H × W CV_8UC1, nonzero = valid. Throws
/// InvalidArgumentError for invalid options, a mesh method ("taubin is a mesh method; use
/// SmoothMesh"), an empty or non-CV_32FC3 map, a non-CV_8UC1 mask or one of another size.
SmoothSummary SmoothDepthMap(cv::Mat* xyz,
                             const cv::Mat& valid,
                             const SmoothOptions& options,
                             const ProgressCallback& progress = {});

}  // namespace fringe
