// Volumetric fusion of organized point maps: a truncated signed distance function (TSDF,
// Curless & Levoy 1996, "A volumetric method for building complex models from range
// images") on a sparse grid of voxel blocks (Nießner et al. 2013, "Real-time 3D
// reconstruction at scale using voxel hashing"), then marching cubes (Lorensen & Cline 1987).
//
// Frames and units: every view's map is in its own (camera) frame and is moved into the world
// frame by its `world_from_view`; the volume and the returned mesh are in the world frame, mm.
//
// The weighted integration is written here, the extraction is Open3D's
// (ScalableTSDFVolume::ExtractTriangleMesh over voxels filled by this code). Open3D's own
// integration cannot serve: it takes a pinhole depth image without lens distortion (a scan's
// map is measured through a distorted lens, and resampling it onto an ideal pinhole grid
// blurs depth edges), and it gives every observation the weight 1, where a fringe scan
// predicts each pixel's noise (pipeline/reconstruct.h PredictRangeSigma) and the
// maximum-likelihood fusion weights each observation by 1/σ².
//
// Integration of a view (projective TSDF):
//  1. every voxel block (block_resolution³ voxels) that the ray of a usable pixel crosses
//     within ±truncation of its point is allocated (sampled every voxel along the ray);
//  2. the centre v of each voxel of those blocks is moved into the view frame and projected
//     with the view's camera (PinholeModel, distortion included); the pixel's range
//     r = |X_pixel − C| (C = view.viewpoint) is read there (TsdfSampling: bilinearly between
//     four usable neighbours whose ranges differ by less than the truncation, or from the
//     nearest pixel); where nothing can be read the voxel is not observed by the view;
//  3. the distance along the ray is r − |v − C| (positive in front of the surface, in free
//     space); a voxel more than the truncation behind the surface along the ray is hidden and
//     not updated; otherwise sdf = (r − |v − C|) · |cos θ| (θ between the ray and the
//     pixel's surface normal; TsdfOptions::normal_distance) and
//     tsdf = min(sdf / truncation, 1) enters the running weighted mean
//       T ← (W·T + w·tsdf) / (W + w),  W ← W + w,  w = (σ_ref / σ_r)²
//     with σ_r the pixel's predicted noise (1 when the view has no sigma map). Colours are
//     averaged with the same weights (only over the views that have a texture).
// With equal σ the mean of n observations of the zero crossing has variance σ²/n; with
// unequal σ inverse-variance weights give the least variance, 1 / Σ 1/σ_i² (the
// maximum-likelihood estimate for Gaussian noise along the rays).
#pragma once

#include "fringe/core/progress.h"
#include "fringe/merge/view.h"
#include "fringe/mesh/surface_mesh.h"

#include <Eigen/Core>

#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace fringe {

/// How a voxel reads the view's range at its projection.
enum class TsdfSampling {
  kNearest,   ///< "nearest": the nearest pixel.
  kBilinear,  ///< "bilinear": between the four neighbours when all are usable and within the
              ///< truncation of each other (no interpolation across a depth edge); elsewhere
              ///< (the last half pixel at holes, silhouettes, depth edges) not observed.
};

struct TsdfOptions {
  /// Edge of a voxel, mm; >= 0. 0 = automatic (ResolveTsdfOptions): the median pixel
  /// footprint on the surface (Z / f of the usable pixels, the spacing of neighbouring samples
  /// on a surface seen head-on; finer voxels only resample the same samples), and not below
  /// 2 · the median σ_r (finer voxels would resolve the noise, not the surface).
  double voxel_mm = 0.0;
  /// Truncation distance of the signed distance, mm; >= 0, and when set at least voxel_mm
  /// (marching cubes needs the distance on both sides of the surface). 0 = automatic:
  /// max(4 · voxel_mm, 5 · median σ_r). 5 σ keeps all but 6e-7 of the noisy samples of a
  /// surface inside the band, so the noise is averaged and not clipped; 4 voxels keep at least
  /// one voxel on each side of the surface for rays up to 75° from the normal, where the
  /// distance along the ray is 1 / cos θ times the distance to the surface.
  double truncation_mm = 0.0;
  /// σ_ref of the weight w = (σ_ref / σ_r)², mm; >= 0. Scales every weight alike (so only
  /// min_weight depends on it). 0 = the median σ_r of the views' sigma maps (of the first
  /// view that has one, for a TsdfVolume), so that an observation of median noise weighs 1.
  double reference_sigma_mm = 0.0;
  /// Voxels whose summed weight is below this are treated as unobserved by the extraction, so
  /// the surface ends there; >= 0, default 0 (every observed voxel). In units of observations
  /// at σ_ref: 2 keeps only surface seen about twice.
  double min_weight = 0.0;
  TsdfSampling sampling = TsdfSampling::kBilinear;
  /// true (default): the distance along the ray is scaled by |cos θ| of the pixel's surface
  /// (θ between ray and normal: the map's normals, else from its neighbouring points; at
  /// least cos 84°), so every view measures about the same distance to the surface, the one
  /// along its normal. false: the plain distance along the ray (Curless & Levoy, Open3D), which
  /// a grazing view overstates by 1 / cos θ: its clamped +1 in front of the surface and its
  /// missing values behind it pull the fused zero crossing outwards where head-on and
  /// grazing views meet (max 0.13 mm on the test sphere at voxel 0.33 mm, against 0.022 mm).
  bool normal_distance = true;
  /// Average the views' textures into vertex colours (views without a texture add none).
  bool colors = true;
  /// Voxels along each edge of a block, the unit of allocation; [4, 64], default 16.
  int block_resolution = 16;
  /// Most voxels the volume may allocate; >= 1, default 1e8. Integrating keeps 8 bytes per
  /// voxel (24 with colours), extracting copies them into Open3D's 48-byte voxels for a while:
  /// about 7 GB at the default. A view that would exceed it throws before allocating.
  long max_voxels = 100'000'000;
  /// Messages: "voxel_mm must be >= 0 and finite, got -1", "truncation_mm must be >= 0 and
  /// finite, got -1", "truncation_mm (0.1) must be >= voxel_mm (0.5)", "reference_sigma_mm
  /// must be >= 0 and finite, got -1", "min_weight must be >= 0 and finite, got -1",
  /// "block_resolution must be in [4, 64], got 2", "max_voxels must be >= 1, got 0".
  bool IsValid(std::string* why) const;
};

/// "nearest" or "bilinear"; and back (throws InvalidArgumentError `unknown TSDF sampling "x"
/// (expected one of nearest, bilinear)`).
const char* ToString(TsdfSampling sampling);
TsdfSampling ParseTsdfSampling(std::string_view name);

/// What a fusion did. Sizes count the whole volume so far.
struct TsdfReport {
  double voxel_mm = 0.0;             ///< as used (after automatic choice).
  double truncation_mm = 0.0;        ///< as used.
  double reference_sigma_mm = 0.0;   ///< as used; 0 = no view had a sigma map (weights 1).
  int views = 0;                     ///< integrated.
  long blocks = 0;                   ///< allocated.
  long voxels = 0;                   ///< allocated (blocks · block_resolution³).
  std::vector<double> integrate_ms;  ///< per view, allocation included.
  std::vector<long> updated_voxels;  ///< per view: voxels that took an observation.
  // Filled by the extraction:
  long observed_voxels = 0;  ///< with weight > 0 and >= min_weight.
  double extract_ms = 0.0;   ///< copy into Open3D, marching cubes, conversion, normals.
  long vertices = 0;
  long triangles = 0;
  /// One line: "TSDF: 8 views, voxel 0.32 mm, truncation 1.3 mm, 612 blocks (2.5 M voxels),
  /// integrate 41 ms/view, extract 830 ms, 81234 vertices, 162464 triangles".
  std::string BriefReport() const;
};

/// The automatic choices of `options` (voxel_mm, truncation_mm, reference_sigma_mm where 0)
/// made from `views`, the rest unchanged. Throws InvalidArgumentError like MergeTsdf.
TsdfOptions ResolveTsdfOptions(std::span<const MergeView> views, const TsdfOptions& options);

/// A TSDF volume that takes views one at a time (a studio or an intraoral scanner fusing as it
/// scans). Options left automatic are chosen from the first view integrated. Not thread-safe;
/// Integrate runs its own work in parallel (oneTBB).
class TsdfVolume {
 public:
  /// Throws InvalidArgumentError "merge: <why>" for invalid options.
  explicit TsdfVolume(const TsdfOptions& options = {});
  ~TsdfVolume();
  TsdfVolume(TsdfVolume&&) noexcept;
  TsdfVolume& operator=(TsdfVolume&&) noexcept;
  TsdfVolume(const TsdfVolume&) = delete;
  TsdfVolume& operator=(const TsdfVolume&) = delete;

  /// Fuses one view (see the top of this file). Throws InvalidArgumentError as CheckMergeView
  /// does (the view's index is the number of views integrated before it), and "merge: the
  /// volume would need 123 M voxels (max_voxels = 100 M); use a larger voxel_mm (now 0.05 mm)
  /// or raise max_voxels" before allocating anything; on a throw the volume is unchanged.
  void Integrate(const MergeView& view);

  /// Takes back a view integrated before (the same map, sigma, camera and pose): its weighted
  /// observations are subtracted from every voxel it updated, so the volume is as if it had
  /// never been integrated (to float rounding; voxels only it observed become unobserved). A
  /// view that was never integrated corrupts the volume. Throws like Integrate, and
  /// "merge: no view has been integrated, none can be removed".
  void Remove(const MergeView& view);

  /// The surface: marching cubes over the voxels with weight > 0 and >= min_weight (Open3D
  /// ScalableTSDFVolume::ExtractTriangleMesh: vertices linearly interpolated on the cube edges
  /// where the tsdf changes sign, cubes with an unobserved corner skipped). World frame, mm;
  /// triangles counter-clockwise seen from outside (free space), unit vertex normals (from
  /// the triangles) pointing outside, colours when colours were fused. The surface is open
  /// where the views saw no more. Throws InvalidArgumentError "merge: the volume holds no
  /// surface (...)" when nothing was integrated or no voxel pair brackets a surface.
  /// `report` (optional) gets Report() with the extraction fields filled.
  SurfaceMesh ExtractMesh(TsdfReport* report = nullptr) const;

  /// The fused signed distance at `point_world` (mm; world frame) from the voxel whose centre
  /// is nearest: sdf in mm (tsdf · truncation, positive outside) and its weight. False where no
  /// view observed that voxel.
  bool Sample(const Eigen::Vector3d& point_world, double* sdf_mm, double* weight) const;

  /// The options in use: automatic values filled once the first view is integrated.
  const TsdfOptions& Options() const;
  /// Sizes, per-view timings; extraction fields are those of the last ExtractMesh(report).
  const TsdfReport& Report() const;
  int ViewCount() const;
  /// Drops every voxel and view; the options return to those given to the constructor.
  void Reset();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Fuses `views` into one surface (world frame, mm; see TsdfVolume::ExtractMesh): checks every
/// view, resolves the automatic options over all of them (ResolveTsdfOptions), integrates the
/// views in order and extracts. `report` (optional) gets the sizes and timings; `progress`
/// the stages "TSDF integration" (per view) and "TSDF extraction".
/// Throws InvalidArgumentError "merge: no views", "merge: <option message>" for invalid
/// options, those of CheckMergeView and TsdfVolume.
SurfaceMesh MergeTsdf(std::span<const MergeView> views,
                      const TsdfOptions& options = {},
                      TsdfReport* report = nullptr,
                      const ProgressCallback& progress = {});

}  // namespace fringe
