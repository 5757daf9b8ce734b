// Whole-mesh operations on a finished scan: decimation, subdivision, normal estimation for
// clouds, screened Poisson reconstruction, removal of small components, hole filling.
//
// Units are millimetres; meshes are in whatever frame their vertices are (DESIGN.md: the
// camera frame for a scan). Open3D does the work where it does it well (decimation,
// subdivision, normals, Poisson, components); hole filling is written here.
//
// Attributes: normals and colours are carried through every operation (interpolated where
// vertices move or are created, then normalised). Quality, uvs, pixels and the texture are
// dropped by the operations that move or create vertices (DecimateMesh, SubdivideMesh,
// ReconstructPoisson); RemoveSmallComponents and FillHoles keep every attribute, since they
// only drop or add triangles.
#pragma once

#include "fringe/mesh/surface_mesh.h"

#include <Eigen/Core>

#include <string>
#include <string_view>
#include <vector>

namespace fringe {

// ---------------------------------------------------------------------------------------------
// Decimation

struct DecimateOptions {
  /// > 0: stop once the mesh has at most this many triangles (each collapse removes two, or
  /// one on a boundary, so the result can be one below). 0 = no triangle budget. >= 0.
  long target_triangles = 0;
  /// > 0: stop when the cheapest remaining collapse costs more than this. The cost is Open3D's
  /// area-weighted quadric: the sum, over the planes of the triangles around both vertices,
  /// of triangle area × squared distance of the new vertex to the plane, so mm⁴ (not a
  /// distance: a collapse on a flat region costs 0). 0 = no error limit. >= 0.
  /// At least one of target_triangles and max_error must be > 0.
  double max_error = 0.0;
  /// Weight of the planes through boundary edges that keep open borders in place; Open3D's
  /// boundary preservation weight. > 0, default 1. Open3D 0.16 builds each such plane
  /// through the edge and the point 2A · N_t (A, N_t: its triangle's area and normal) taken
  /// as a position, not the point edge + 2A · N_t: the plane is near-perpendicular, as meant,
  /// for a surface seen from afar from the frame origin (a scan in the camera frame), but
  /// nearly the surface's own plane for a surface through the origin, whose borders then
  /// slide inwards almost freely (a flat 10 × 10 mm grid with a corner at the origin lost
  /// 22 % of its area at max_error 1e-12 with weight 1, none with weight 1000).
  double boundary_weight = 1.0;
  /// Messages: "target_triangles must be >= 0, got -1", "max_error must be >= 0 and finite,
  /// got -1", "boundary_weight must be > 0 and finite, got 0", "set target_triangles or
  /// max_error (both are 0)".
  bool IsValid(std::string* why) const;
};

/// Quadric edge collapse (Garland & Heckbert 1997, "Surface simplification using quadric
/// error metrics"; Open3D SimplifyQuadricDecimation): repeatedly collapses the edge whose
/// optimal new vertex has the least quadric error, skipping collapses that would flip a
/// triangle. Normals and colours of a collapsed pair are averaged (normals re-normalised);
/// quality, uvs, pixels and the texture are dropped. Vertices no triangle uses are dropped.
/// Throws InvalidArgumentError on invalid options, an invalid mesh or one without triangles.
SurfaceMesh DecimateMesh(const SurfaceMesh& mesh, const DecimateOptions& options);

// ---------------------------------------------------------------------------------------------
// Subdivision

enum class SubdivisionScheme {
  kLoop,      ///< "loop": Loop 1987, "Smooth subdivision surfaces based on triangles"; smooths.
  kMidpoint,  ///< "midpoint": splits every edge at its midpoint; keeps the surface exactly.
};
/// "loop" or "midpoint".
const char* ToString(SubdivisionScheme scheme);
/// Inverse of ToString. Throws InvalidArgumentError `unknown subdivision scheme "x" (expected
/// one of loop, midpoint)`.
SubdivisionScheme ParseSubdivisionScheme(std::string_view name);
/// Every scheme, in declaration order.
std::vector<SubdivisionScheme> AllSubdivisionSchemes();

/// Splits every triangle into four, `iterations` times (Open3D SubdivideLoop /
/// SubdivideMidpoint): each iteration gives #V + #E vertices and 4 #T triangles. Normals and
/// colours are interpolated like the positions (normals re-normalised); quality, uvs, pixels
/// and the texture are dropped. iterations in [0, 8] (#T grows by 4^iterations; 0 returns a
/// copy). Throws InvalidArgumentError "subdivision: iterations must be in [0, 8], got 9", on
/// an invalid mesh or one without triangles.
SurfaceMesh SubdivideMesh(const SurfaceMesh& mesh, SubdivisionScheme scheme, int iterations);

// ---------------------------------------------------------------------------------------------
// Normals and Poisson reconstruction

/// Replaces the cloud's normals with ones estimated from its vertices (triangles, if any, are
/// ignored and kept): Open3D EstimateNormals, the least-variance direction of the covariance
/// of each vertex's k nearest neighbours (k-d tree k-NN search), each then flipped to face
/// `viewpoint` (n · (viewpoint − p) >= 0; Open3D OrientNormalsTowardsCameraLocation). The
/// default viewpoint, the origin, is the camera centre for a cloud in the camera frame.
/// k_neighbours >= 3. Throws InvalidArgumentError "normal estimation: k_neighbours must be
/// >= 3, got 2", "normal estimation: needs at least 3 vertices, got 2", or on an invalid
/// cloud.
void EstimateCloudNormals(SurfaceMesh* cloud,
                          int k_neighbours = 30,
                          const Eigen::Vector3f& viewpoint = Eigen::Vector3f::Zero());

struct PoissonOptions {
  /// Maximum depth of the octree: the finest cells are (scale × the samples' bounding-cube
  /// side) / 2^depth. [1, 16], default 9. The octree adapts to the samples, so this is an
  /// upper bound; every extra level costs about 4× time and memory.
  int depth = 9;
  /// Ratio of the side of the reconstruction cube to the side of the samples' bounding cube
  /// (Open3D's scale). > 1 leaves room around the samples. [1, 4], default 1.1.
  float scale = 1.1f;
  /// true: place the iso-vertices by linear interpolation of the indicator (Open3D's
  /// linear_fit); false: Kazhdan's default. Default false.
  bool linear_fit = false;
  /// Removes the vertices whose sample density is below this quantile of all the densities
  /// (and the triangles that use them): the surface Poisson invents far from any sample.
  /// [0, 1), default 0.02; 0 keeps the whole, watertight, surface.
  double trim_density_quantile = 0.02;
  /// Worker threads; 0 = all (Open3D's n_threads = -1). >= 0.
  int threads = 0;
  /// Messages: "depth must be in [1, 16], got 0", "scale must be in [1, 4], got 0.5",
  /// "trim_density_quantile must be in [0, 1), got 1", "threads must be >= 0, got -1".
  bool IsValid(std::string* why) const;
};

struct PoissonResult {
  /// The reconstructed surface, trimmed: vertices with normals (and colours when the samples
  /// had them), triangles facing the way the sample normals point.
  SurfaceMesh mesh;
  /// #V of `mesh`: Open3D's per-vertex density, the octree depth at which the vertex's samples
  /// live (higher = more samples nearby).
  std::vector<double> densities;
  /// Vertices removed by trim_density_quantile.
  long trimmed_vertices = 0;
};

/// Screened Poisson surface reconstruction (Kazhdan & Hoppe 2013, "Screened Poisson surface
/// reconstruction"; Open3D CreateFromPointCloudPoisson, Kazhdan's own code) from oriented
/// points: the vertices of `oriented_points` with their normals (triangles, if any, are
/// ignored; colours are interpolated onto the surface). Then trims low-density vertices
/// (PoissonOptions::trim_density_quantile): a vertex is removed when its density is below
/// the value at rank floor(q · (#V − 1)) of the sorted densities.
/// Throws InvalidArgumentError "Poisson reconstruction needs oriented points (normals);
/// estimate them first" when the input has no normals, on invalid options or input.
PoissonResult ReconstructPoisson(const SurfaceMesh& oriented_points, const PoissonOptions& options);

// ---------------------------------------------------------------------------------------------
// Connected components

struct ComponentFilterOptions {
  /// Removes components with fewer triangles than this. >= 0, default 0 (off).
  long min_triangles = 0;
  /// Removes components with less surface area than this, mm². >= 0, default 0 (off).
  double min_area_mm2 = 0.0;
  /// Keeps only the component with the most triangles (the first of equals, in the order of
  /// their lowest triangle index), after the two limits above. Default false.
  bool largest_only = false;
  /// Messages: "min_triangles must be >= 0, got -1", "min_area_mm2 must be >= 0 and finite,
  /// got -1".
  bool IsValid(std::string* why) const;
};

struct ComponentSummary {
  long components = 0;          ///< connected components of the input.
  long removed_components = 0;  ///< of them, removed.
  long removed_triangles = 0;
};

/// Splits the triangles into components connected over shared edges (Open3D
/// ClusterConnectedTriangles; triangles touching only at a vertex are separate) and removes
/// the components ComponentFilterOptions rejects, with the vertices no kept triangle uses
/// (isolated input vertices included); when every component is removed the result is empty
/// (no vertices, so not IsValid). Every attribute is kept. `summary` (optional) gets
/// the counts. Throws InvalidArgumentError on invalid options, an invalid mesh or one
/// without triangles.
SurfaceMesh RemoveSmallComponents(const SurfaceMesh& mesh,
                                  const ComponentFilterOptions& options,
                                  ComponentSummary* summary = nullptr);

// ---------------------------------------------------------------------------------------------
// Hole filling

struct HoleFillOptions {
  /// Fills the boundary loops whose perimeter (sum of their edge lengths) is at most this, mm.
  /// > 0, no default that fits every scan (0 is invalid). Note that the outer border of an
  /// open scan is a boundary loop too: keep this below its length.
  double max_perimeter_mm = 0.0;
  /// Message: "max_perimeter_mm must be > 0 and finite, got 0".
  bool IsValid(std::string* why) const;
};

struct HoleFillSummary {
  long holes = 0;   ///< closed boundary loops found (topology.h BoundaryLoops).
  long filled = 0;  ///< of them, filled.
  long added_triangles = 0;
  double largest_unfilled_perimeter_mm = 0.0;  ///< 0 when every loop was filled.
};

/// Closes every boundary loop (topology.h BoundaryLoops) whose perimeter is at most
/// options.max_perimeter_mm with triangles between the loop's own vertices (no new vertices,
/// so every attribute stays valid), oriented like the triangles around the hole. Each loop is
/// triangulated by ear clipping in its best-fit plane (the plane of its Newell normal through
/// its centroid): the ear with the smallest angle is cut first, ears whose new edge already
/// exists in the mesh last, so that the patch stays edge-manifold. A patch is a flat fill,
/// not a fair surface (Liepa 2003 refines and fairs after this step); a loop whose projection
/// onto its plane is not simple still gets closed, with folded triangles.
/// Loops through a non-manifold vertex are not found and not filled.
/// Throws InvalidArgumentError "hole filling needs an edge-manifold mesh: N edges are used by
/// more than two triangles", on invalid options, an invalid mesh or one without triangles.
HoleFillSummary FillHoles(SurfaceMesh* mesh, const HoleFillOptions& options);

}  // namespace fringe
