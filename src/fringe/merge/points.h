// Merging views through their points: every view's usable pixels (optionally subsampled)
// moved into the world frame with normals facing the view that saw them, then screened Poisson
// reconstruction (mesh/operations.h ReconstructPoisson) over all of them, trimmed where the
// samples are sparse. The alternative to TSDF fusion (merge/tsdf.h) when the views' cameras
// are unknown or their noise is not predicted: it needs no camera model and fills small holes
// with a smooth, watertight surface (untrimmed), but weights every sample alike.
#pragma once

#include "fringe/core/progress.h"
#include "fringe/merge/view.h"
#include "fringe/mesh/operations.h"
#include "fringe/mesh/surface_mesh.h"

#include <span>
#include <string>
#include <vector>

namespace fringe {

struct PoissonMergeOptions {
  /// The reconstruction itself (octree depth, scale, density trimming, threads), whole.
  PoissonOptions poisson;
  /// Takes every stride-th pixel of every stride-th row of each map; [1, 64], default 1.
  /// Poisson at depth d resolves cells of (bounding cube side) / 2^d: samples much denser than
  /// that only cost time.
  int stride = 1;
  /// Neighbours for the normals of a map without normals (EstimateCloudNormals, per view in
  /// its own frame, then turned towards view.viewpoint); >= 3, default 30.
  int normal_neighbours = 30;
  /// Carry the maps' textures onto the surface as vertex colours (when every view has one).
  bool colors = true;
  /// Messages: "stride must be in [1, 64], got 0", "normal_neighbours must be >= 3, got 2",
  /// and PoissonOptions' ("poisson: depth must be in [1, 16], got 0").
  bool IsValid(std::string* why) const;
};

struct PoissonMergeReport {
  std::vector<long> points_per_view;  ///< samples taken from each view.
  long points = 0;                    ///< all samples.
  int views_with_estimated_normals = 0;
  double points_ms = 0.0;   ///< gathering, normals, transforms.
  double poisson_ms = 0.0;  ///< reconstruction and trimming.
  long vertices = 0;
  long triangles = 0;
  long trimmed_vertices = 0;
  /// One line: "Poisson: 8 views, 412345 points, depth 9, 123456 vertices, 246904 triangles
  /// (1234 trimmed), points 80 ms, Poisson 5200 ms".
  std::string BriefReport() const;
};

/// The samples MergePoisson reconstructs from: for each view the mergeable pixels (usable, and
/// with a finite σ > 0 where a sigma map is given) at the options' stride, in the world frame,
/// with unit normals (the map's, else estimated) facing the view's viewpoint, colours from the
/// texture when options.colors and every view has one. Vertices in view order, row-major within
/// a view. Throws InvalidArgumentError like MergePoisson.
SurfaceMesh MergeViewPoints(std::span<const MergeView> views,
                            const PoissonMergeOptions& options = {},
                            PoissonMergeReport* report = nullptr);

/// One surface from `views` by screened Poisson reconstruction of MergeViewPoints (world frame,
/// mm; vertex normals, and colours when carried). With trim_density_quantile 0 the surface is
/// watertight; trimming opens it where the samples are sparse. The views' cameras are not used.
/// `progress` gets the stages "Poisson points" (per view) and "Poisson reconstruction".
/// Throws InvalidArgumentError "merge: no views", "merge: <option message>", those of
/// CheckMergeView, and ReconstructPoisson's.
SurfaceMesh MergePoisson(std::span<const MergeView> views,
                         const PoissonMergeOptions& options = {},
                         PoissonMergeReport* report = nullptr,
                         const ProgressCallback& progress = {});

}  // namespace fringe
