#include "fringe/mesh/operations.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/mesh/mesh_test_util.h"
#include "fringe/mesh/topology.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <numeric>
#include <random>
#include <set>

namespace fringe {
namespace {

// The shared icosphere (mesh_test_util.h). #T = 20 · 4^level.
SurfaceMesh Icosphere(double radius, int level) { return mesh_test::IcosphereMesh(radius, level); }

SurfaceMesh Grid(int n, float spacing = 1.0f, Eigen::Vector3f origin = Eigen::Vector3f::Zero()) {
  return mesh_test::GridMesh(n, spacing, origin);
}

// Appends `part` to `mesh` (vertices renumbered).
void Append(const SurfaceMesh& part, SurfaceMesh* mesh) {
  const int offset = static_cast<int>(mesh->vertices.size());
  mesh->vertices.insert(mesh->vertices.end(), part.vertices.begin(), part.vertices.end());
  for (const Eigen::Vector3i& f : part.triangles) {
    mesh->triangles.push_back(f + Eigen::Vector3i::Constant(offset));
  }
}

// N points on a sphere along the Fibonacci spiral (nearly uniform), with exact unit normals.
SurfaceMesh FibonacciSphere(int n, double radius, const Eigen::Vector3d& centre) {
  SurfaceMesh cloud;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / n;
    const double r = std::sqrt(1.0 - z * z);
    const Eigen::Vector3d d(r * std::cos(golden * i), r * std::sin(golden * i), z);
    cloud.vertices.push_back((centre + radius * d).cast<float>());
    cloud.normals.push_back(d.cast<float>());
  }
  return cloud;
}

// Distance from p to triangle abc (Ericson, Real-Time Collision Detection, 5.1.5).
double PointTriangleDistance(const Eigen::Vector3d& p,
                             const Eigen::Vector3d& a,
                             const Eigen::Vector3d& b,
                             const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return ap.norm();
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return bp.norm();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return (p - (a + d1 / (d1 - d3) * ab)).norm();
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return cp.norm();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return (p - (a + d2 / (d2 - d6) * ac)).norm();
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    return (p - (b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b))).norm();
  }
  const double denom = 1.0 / (va + vb + vc);
  return (p - (a + ab * (vb * denom) + ac * (vc * denom))).norm();
}

struct DistanceStats {
  double rms = 0.0, max = 0.0;
};

// One-sided distances from the vertices of `from` to the surface of `to`, brute force (small
// meshes only).
DistanceStats VertexToSurface(const SurfaceMesh& from, const SurfaceMesh& to) {
  DistanceStats stats;
  double sum = 0.0;
  for (const Eigen::Vector3f& pf : from.vertices) {
    const Eigen::Vector3d p = pf.cast<double>();
    double best = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3i& f : to.triangles) {
      best = std::min(best,
                      PointTriangleDistance(p,
                                            to.vertices[f(0)].cast<double>(),
                                            to.vertices[f(1)].cast<double>(),
                                            to.vertices[f(2)].cast<double>()));
    }
    sum += best * best;
    stats.max = std::max(stats.max, best);
  }
  stats.rms = std::sqrt(sum / static_cast<double>(from.vertices.size()));
  return stats;
}

// Sagitta of a chord of angle theta on a sphere of radius r.
double Sagitta(double r, double theta) { return r * (1.0 - std::cos(theta / 2.0)); }

// Whether no directed edge is used twice: every shared edge is traversed in opposite
// directions by its two triangles (consistent orientation).
bool ConsistentlyOriented(const SurfaceMesh& mesh) {
  std::set<std::pair<int, int>> directed;
  for (const Eigen::Vector3i& f : mesh.triangles) {
    for (int i = 0; i < 3; ++i) {
      if (!directed.insert({f(i), f((i + 1) % 3)}).second) return false;
    }
  }
  return true;
}

template <typename Options>
std::string Why(const Options& options) {
  std::string why;
  EXPECT_FALSE(options.IsValid(&why));
  return why;
}

// ---------------------------------------------------------------------------------------------

TEST(DecimateTest, InvalidOptionsSayWhy) {
  DecimateOptions o;
  EXPECT_EQ(Why(o), "set target_triangles or max_error (both are 0)");
  o.target_triangles = -1;
  EXPECT_EQ(Why(o), "target_triangles must be >= 0, got -1");
  o = {};
  o.max_error = -1;
  EXPECT_EQ(Why(o), "max_error must be >= 0 and finite, got -1");
  o = {};
  o.target_triangles = 10;
  o.boundary_weight = 0;
  EXPECT_EQ(Why(o), "boundary_weight must be > 0 and finite, got 0");
  EXPECT_THROW_MSG(DecimateMesh(Icosphere(1, 1), o),
                   InvalidArgumentError,
                   "decimation options: boundary_weight must be > 0 and finite, got 0");
  o.boundary_weight = 1;
  SurfaceMesh cloud;
  cloud.vertices = {{0, 0, 0}};
  EXPECT_THROW_MSG(DecimateMesh(cloud, o),
                   InvalidArgumentError,
                   "decimation: needs triangles (a point cloud has none)");
}

// Error law: decimating an icosphere of radius R to budgets of 50 %, 10 % and 1 % keeps the
// triangle count within the budget, and the one-sided distance of the full mesh's vertices
// (on the sphere) to the decimated surface grows as the budget falls while staying of the
// order of the chord error of a sphere tessellated evenly with that many triangles.
TEST(DecimateTest, ErrorGrowsAsTheBudgetFallsAndStaysNearTheChordError) {
  constexpr double kRadius = 10.0;
  SurfaceMesh sphere = Icosphere(kRadius, 4);  // 5120 triangles
  for (const Eigen::Vector3f& p : sphere.vertices) {
    sphere.normals.push_back(p.normalized());
    sphere.colors.push_back(Rgb8(200, 100, 50));
  }
  sphere.quality.assign(sphere.VertexCount(), 1.0f);
  const long full = static_cast<long>(sphere.TriangleCount());
  double previous_rms = 0.0, previous_max = 0.0;
  std::cout << "budget  triangles  rms_mm    hausdorff_mm  chord_bound_mm\n";
  for (const double budget : {0.5, 0.1, 0.01}) {
    DecimateOptions options;
    options.target_triangles = std::lround(budget * full);
    const SurfaceMesh decimated = DecimateMesh(sphere, options);
    ASSERT_TRUE(decimated.IsValid());
    EXPECT_LE(static_cast<long>(decimated.TriangleCount()), options.target_triangles);
    // Each collapse on a closed mesh removes two triangles: the budget is met to within 2.
    EXPECT_GE(static_cast<long>(decimated.TriangleCount()), options.target_triangles - 2);
    EXPECT_TRUE(SummarizeTopology(decimated).closed()) << budget;
    // Normals and colours carried (unit, still radial to within the facet angle), quality
    // dropped.
    ASSERT_EQ(decimated.normals.size(), decimated.VertexCount());
    ASSERT_EQ(decimated.colors.size(), decimated.VertexCount());
    EXPECT_TRUE(decimated.quality.empty());
    for (std::size_t v = 0; v < decimated.VertexCount(); ++v) {
      EXPECT_NEAR(decimated.normals[v].norm(), 1.0f, 1e-5f);
      EXPECT_GT(decimated.normals[v].dot(decimated.vertices[v].normalized()), 0.9f);
      EXPECT_EQ(decimated.colors[v], Rgb8(200, 100, 50));
    }
    const DistanceStats error = VertexToSurface(sphere, decimated);
    // An even tessellation with T triangles: area 4πR²/T each, equilateral edge
    // a = sqrt(4 · area / √3), edge angle a / R; its chord error R(1 − cos(θ/2)).
    const double area = 4.0 * M_PI * kRadius * kRadius / decimated.TriangleCount();
    const double theta = std::sqrt(4.0 * area / std::sqrt(3.0)) / kRadius;
    const double bound = Sagitta(kRadius, theta);
    std::printf("%5.0f%%  %9zu  %.6f  %.6f      %.6f\n",
                100 * budget,
                decimated.TriangleCount(),
                error.rms,
                error.max,
                bound);
    EXPECT_GT(error.rms, previous_rms);
    EXPECT_GT(error.max, previous_max);
    // The RMS stays below the even tessellation's chord error (quadric placement and uneven
    // triangles cost less than the worst point of every facet); the worst point, at the
    // centre of the largest facet, within twice it.
    EXPECT_LT(error.rms, bound);
    EXPECT_LT(error.max, 2.0 * bound);
    previous_rms = error.rms;
    previous_max = error.max;
  }
}

// A collapse inside a flat region costs exactly 0 and one on a sphere never does: with a
// tiny max_error a flat grid facing the camera loses most of its triangles and stays flat
// with its area, while a sphere keeps all of them. More error allowed, fewer triangles.
TEST(DecimateTest, MaxErrorStopsAtTheFirstCostlyCollapse) {
  // 100 mm in front of the camera, as a scan is (see DecimateOptions::boundary_weight).
  const SurfaceMesh grid = Grid(21, 0.5f, {-20, 10, 100});
  DecimateOptions tiny;
  tiny.max_error = 1e-12;
  const SurfaceMesh flat = DecimateMesh(grid, tiny);
  EXPECT_LT(flat.TriangleCount(), grid.TriangleCount() / 4);
  for (const Eigen::Vector3f& p : flat.vertices) EXPECT_NEAR(p.z(), 100.0f, 1e-5f);
  EXPECT_NEAR(SurfaceArea(flat), SurfaceArea(grid), 1e-6 * SurfaceArea(grid));

  const SurfaceMesh sphere = Icosphere(10.0, 3);
  EXPECT_EQ(DecimateMesh(sphere, tiny).TriangleCount(), sphere.TriangleCount());
  std::size_t previous = sphere.TriangleCount();
  for (const double max_error : {1e-4, 1e-3, 1e-2, 1e-1}) {
    DecimateOptions options;
    options.max_error = max_error;
    const std::size_t count = DecimateMesh(sphere, options).TriangleCount();
    EXPECT_LE(count, previous) << max_error;
    previous = count;
  }
  EXPECT_LT(previous, sphere.TriangleCount() / 2);
}

// ---------------------------------------------------------------------------------------------

TEST(SubdivideTest, NamesRoundTrip) {
  for (const SubdivisionScheme scheme : AllSubdivisionSchemes()) {
    EXPECT_EQ(ParseSubdivisionScheme(ToString(scheme)), scheme);
  }
  EXPECT_STREQ(ToString(SubdivisionScheme::kLoop), "loop");
  EXPECT_THROW_MSG(ParseSubdivisionScheme("butterfly"),
                   InvalidArgumentError,
                   "unknown subdivision scheme \"butterfly\" (expected one of loop, midpoint)");
  EXPECT_THROW_MSG(SubdivideMesh(Icosphere(1, 0), SubdivisionScheme::kLoop, 9),
                   InvalidArgumentError,
                   "subdivision: iterations must be in [0, 8], got 9");
  EXPECT_THROW_MSG(SubdivideMesh(Icosphere(1, 0), SubdivisionScheme::kLoop, -1),
                   InvalidArgumentError,
                   "subdivision: iterations must be in [0, 8], got -1");
}

// Loop on a closed icosahedron inscribed in a sphere of radius R: every iteration gives
// V + E vertices and 4T triangles, closed and consistently oriented. The new vertices are
// convex combinations of old ones, so they stay inside the sphere (the convex hull); the
// first iteration cuts the spread of the radii from the icosahedron's 1 − 0.795 = 20.5 % of
// R to a few per cent (Loop's limit surface of an icosahedron is round but not a sphere), and
// the vertices converge to the limit surface: each iteration moves the extreme radii by at
// most half as much as the one before (measured: a quarter).
TEST(SubdivideTest, LoopMultipliesCountsAndConvergesToItsLimitSurface) {
  constexpr double kRadius = 10.0;
  SurfaceMesh mesh = Icosphere(kRadius, 0);
  const double inradius = kRadius * 0.7946544722917661;  // of the regular icosahedron
  double previous_lo = inradius, previous_hi = kRadius;
  double previous_step = std::numeric_limits<double>::infinity();
  for (int iteration = 1; iteration <= 4; ++iteration) {
    const long v = static_cast<long>(mesh.VertexCount());
    const long e = SummarizeTopology(mesh).edges;
    const long t = static_cast<long>(mesh.TriangleCount());
    mesh = SubdivideMesh(mesh, SubdivisionScheme::kLoop, 1);
    EXPECT_EQ(static_cast<long>(mesh.VertexCount()), v + e);
    EXPECT_EQ(static_cast<long>(mesh.TriangleCount()), 4 * t);
    EXPECT_TRUE(SummarizeTopology(mesh).closed());
    EXPECT_TRUE(ConsistentlyOriented(mesh));
    double lo = std::numeric_limits<double>::infinity(), hi = 0.0;
    for (const Eigen::Vector3f& p : mesh.vertices) {
      lo = std::min(lo, static_cast<double>(p.norm()));
      hi = std::max(hi, static_cast<double>(p.norm()));
    }
    EXPECT_LE(hi, kRadius * (1 + 1e-6));
    const double spread = (hi - lo) / hi;
    const double step = std::max(std::abs(hi - previous_hi), std::abs(lo - previous_lo));
    std::printf("loop iteration %d: radius in [%.4f, %.4f] mm, spread %.4f, step %.4f mm\n",
                iteration,
                lo,
                hi,
                spread,
                step);
    EXPECT_LT(spread, 0.05);
    if (iteration > 1) {
      EXPECT_LT(step, 0.5 * previous_step);
    }
    previous_lo = lo;
    previous_hi = hi;
    previous_step = step;
  }
  // Several iterations in one call equal one at a time.
  const SurfaceMesh twice = SubdivideMesh(Icosphere(kRadius, 0), SubdivisionScheme::kLoop, 2);
  EXPECT_EQ(twice.TriangleCount(), 320u);
}

// Midpoint subdivision keeps the surface: every new vertex lies on an original face (to
// float rounding, 1e-6 of R), the area is unchanged, normals are carried.
TEST(SubdivideTest, MidpointKeepsVerticesOnTheOriginalFaces) {
  constexpr double kRadius = 10.0;
  SurfaceMesh mesh = Icosphere(kRadius, 1);
  ComputeVertexNormals(&mesh);
  const SurfaceMesh fine = SubdivideMesh(mesh, SubdivisionScheme::kMidpoint, 2);
  EXPECT_EQ(fine.TriangleCount(), 16 * mesh.TriangleCount());
  EXPECT_NEAR(SurfaceArea(fine), SurfaceArea(mesh), 1e-5 * SurfaceArea(mesh));
  const DistanceStats off = VertexToSurface(fine, mesh);
  EXPECT_LT(off.max, 1e-6 * kRadius);
  ASSERT_EQ(fine.normals.size(), fine.VertexCount());
  for (const Eigen::Vector3f& n : fine.normals) EXPECT_NEAR(n.norm(), 1.0f, 1e-5f);
  EXPECT_TRUE(SummarizeTopology(fine).closed());
  EXPECT_EQ(SubdivideMesh(mesh, SubdivisionScheme::kMidpoint, 0).TriangleCount(),
            mesh.TriangleCount());
}

// ---------------------------------------------------------------------------------------------

// Normals of points on a plane and on a sphere, seen from a camera at the origin: within 1°
// of the true normal (PCA of 30 near neighbours of a smooth, densely sampled surface: the
// curvature bias on the sphere is about (neighbourhood radius / R)² ≪ 1°) and facing the
// viewpoint.
TEST(EstimateCloudNormalsTest, PlaneAndSphereNormalsWithinOneDegreeFacingTheViewpoint) {
  const double kMaxAngle = 1.0 * M_PI / 180.0;
  // A tilted plane 100 mm in front of the camera, randomly sampled.
  std::mt19937_64 rng = testing::TestRng();
  std::uniform_real_distribution<double> uniform(-20.0, 20.0);
  const Eigen::Vector3d plane_normal = Eigen::Vector3d(0.3, -0.2, 1.0).normalized();
  const Eigen::Vector3d e1 = plane_normal.unitOrthogonal(), e2 = plane_normal.cross(e1);
  SurfaceMesh plane;
  for (int i = 0; i < 5000; ++i) {
    plane.vertices.push_back(
        (Eigen::Vector3d(0, 0, 100) + uniform(rng) * e1 + uniform(rng) * e2).cast<float>());
  }
  EstimateCloudNormals(&plane);
  ASSERT_EQ(plane.normals.size(), plane.VertexCount());
  for (std::size_t v = 0; v < plane.VertexCount(); ++v) {
    const Eigen::Vector3d n = plane.normals[v].cast<double>();
    EXPECT_NEAR(n.norm(), 1.0, 1e-6);
    EXPECT_LT(std::acos(std::min(1.0, std::abs(n.dot(plane_normal)))), kMaxAngle);
    EXPECT_GT(n.dot(-plane.vertices[v].cast<double>()), 0.0);  // towards the origin
  }

  // A sphere of radius 20 mm centred 100 mm ahead, seen from a viewpoint beside it.
  const Eigen::Vector3d centre(0, 0, 100);
  SurfaceMesh sphere = FibonacciSphere(20000, 20.0, centre);
  const std::vector<Eigen::Vector3f> truth = sphere.normals;
  sphere.normals.clear();
  const Eigen::Vector3f viewpoint(50, 0, 0);
  EstimateCloudNormals(&sphere, 30, viewpoint);
  double worst = 0.0;
  for (std::size_t v = 0; v < sphere.VertexCount(); ++v) {
    const Eigen::Vector3d n = sphere.normals[v].cast<double>();
    worst = std::max(worst, std::acos(std::min(1.0, std::abs(n.dot(truth[v].cast<double>())))));
    EXPECT_GE(n.dot((viewpoint - sphere.vertices[v]).cast<double>()), 0.0);
  }
  std::printf("sphere normals: worst angle %.4f deg\n", worst * 180.0 / M_PI);
  EXPECT_LT(worst, kMaxAngle);

  EXPECT_THROW_MSG(EstimateCloudNormals(&sphere, 2),
                   InvalidArgumentError,
                   "normal estimation: k_neighbours must be >= 3, got 2");
  SurfaceMesh two;
  two.vertices = {{0, 0, 0}, {1, 0, 0}};
  EXPECT_THROW_MSG(EstimateCloudNormals(&two),
                   InvalidArgumentError,
                   "normal estimation: needs at least 3 vertices, got 2");
}

// ---------------------------------------------------------------------------------------------

TEST(PoissonTest, InvalidOptionsAndUnorientedPointsSayWhy) {
  PoissonOptions o;
  o.depth = 0;
  EXPECT_EQ(Why(o), "depth must be in [1, 16], got 0");
  o = {};
  o.scale = 0.5f;
  EXPECT_EQ(Why(o), "scale must be in [1, 4], got 0.5");
  o = {};
  o.trim_density_quantile = 1.0;
  EXPECT_EQ(Why(o), "trim_density_quantile must be in [0, 1), got 1");
  o = {};
  o.threads = -1;
  EXPECT_EQ(Why(o), "threads must be >= 0, got -1");
  SurfaceMesh cloud = FibonacciSphere(100, 1.0, Eigen::Vector3d::Zero());
  EXPECT_THROW_MSG(ReconstructPoisson(cloud, o),
                   InvalidArgumentError,
                   "Poisson options: threads must be >= 0, got -1");
  cloud.normals.clear();
  try {
    ReconstructPoisson(cloud, {});
    FAIL() << "no throw";
  } catch (const InvalidArgumentError& e) {
    EXPECT_STREQ(e.what(),
                 "Poisson reconstruction needs oriented points (normals); estimate them first");
  }
}

// Screened Poisson from exact oriented samples of a sphere of radius R at depth 8: untrimmed,
// a watertight surface facing outwards whose vertex radii have an RMS error below a tenth of
// the finest cell: the screening term pins the indicator's iso-surface to the samples, so
// what remains is the iso-vertex placement inside a cell, a small fraction of it for a
// surface this smooth (measured: 0.014 cell).
TEST(PoissonTest, SphereFromOrientedPointsIsWatertightWithinAFractionOfACell) {
  constexpr double kRadius = 10.0;
  const Eigen::Vector3d centre(5, -3, 80);
  const SurfaceMesh cloud = FibonacciSphere(20000, kRadius, centre);
  PoissonOptions options;
  options.depth = 8;
  options.threads = 1;
  options.trim_density_quantile = 0.0;
  const PoissonResult result = ReconstructPoisson(cloud, options);
  const SurfaceMesh& mesh = result.mesh;
  ASSERT_TRUE(mesh.IsValid());
  EXPECT_EQ(result.trimmed_vertices, 0);
  EXPECT_EQ(result.densities.size(), mesh.VertexCount());
  const TopologySummary topology = SummarizeTopology(mesh);
  EXPECT_TRUE(topology.closed()) << topology.boundary_edges << " boundary, "
                                 << topology.non_manifold_edges << " non-manifold edges";
  EXPECT_TRUE(ConsistentlyOriented(mesh));
  // Cell size: the samples' bounding cube (2R) times scale, over 2^depth.
  const double cell = 2.0 * kRadius * options.scale / std::pow(2.0, options.depth);
  double sum = 0.0, worst = 0.0;
  for (const Eigen::Vector3f& p : mesh.vertices) {
    const double error = (p.cast<double>() - centre).norm() - kRadius;
    sum += error * error;
    worst = std::max(worst, std::abs(error));
  }
  const double rms = std::sqrt(sum / mesh.VertexCount());
  std::printf(
      "Poisson depth 8: %zu vertices, %zu triangles, cell %.4f mm, radius error RMS "
      "%.5f mm (%.3f cell), max %.5f mm\n",
      mesh.VertexCount(),
      mesh.TriangleCount(),
      cell,
      rms,
      rms / cell,
      worst);
  EXPECT_LT(rms, 0.1 * cell);
  // Faces outwards: normals and triangles.
  ASSERT_EQ(mesh.normals.size(), mesh.VertexCount());
  // (Marching cubes leaves a few triangles of zero area where an iso-vertex falls on a cell
  // corner; they have no direction to check.)
  const std::vector<Eigen::Vector3f> faces = ComputeFaceNormals(mesh);
  long zero_area = 0;
  for (std::size_t t = 0; t < mesh.TriangleCount(); ++t) {
    const Eigen::Vector3i& f = mesh.triangles[t];
    const Eigen::Vector3f radial = (mesh.vertices[f(0)] - centre.cast<float>()).normalized();
    if (faces[t].isZero()) {
      ++zero_area;
      continue;
    }
    ASSERT_GT(faces[t].dot(radial), 0.0f) << t;
  }
  for (std::size_t v = 0; v < mesh.VertexCount(); ++v) {
    EXPECT_GT(mesh.normals[v].dot((mesh.vertices[v] - centre.cast<float>()).normalized()), 0.9f);
  }
  std::printf("%ld triangles of zero area\n", zero_area);
  EXPECT_LT(zero_area, static_cast<long>(mesh.TriangleCount()) / 100);
}

// Trimming removes the vertices of lowest density: exactly those below the quantile, and,
// where a cap of the sphere had no samples, nearly all of them from the cap that Poisson
// had to invent.
TEST(PoissonTest, TrimmingRemovesTheLowDensityVerticesWhereThereWereNoSamples) {
  constexpr double kRadius = 10.0;
  const SurfaceMesh full = FibonacciSphere(8000, kRadius, Eigen::Vector3d::Zero());
  // No samples above 60° latitude (z > R sin 60°): a cap of 6.7 % of the area.
  const float cap_z = static_cast<float>(kRadius * std::sin(M_PI / 3.0));
  SurfaceMesh cloud;
  for (std::size_t v = 0; v < full.VertexCount(); ++v) {
    if (full.vertices[v].z() > cap_z) continue;
    cloud.vertices.push_back(full.vertices[v]);
    cloud.normals.push_back(full.normals[v]);
  }
  PoissonOptions options;
  options.depth = 7;
  options.threads = 1;
  options.trim_density_quantile = 0.0;
  const PoissonResult whole = ReconstructPoisson(cloud, options);
  options.trim_density_quantile = 0.05;
  const PoissonResult trimmed = ReconstructPoisson(cloud, options);
  ASSERT_EQ(whole.mesh.VertexCount(), trimmed.mesh.VertexCount() + trimmed.trimmed_vertices);
  const long n = static_cast<long>(whole.mesh.VertexCount());
  std::vector<double> sorted = whole.densities;
  std::sort(sorted.begin(), sorted.end());
  const double threshold = sorted[static_cast<std::size_t>(std::floor(0.05 * (n - 1)))];
  const long below =
      std::count_if(sorted.begin(), sorted.end(), [&](double d) { return d < threshold; });
  EXPECT_EQ(trimmed.trimmed_vertices, below);
  EXPECT_LE(trimmed.trimmed_vertices, std::lround(0.05 * n));
  EXPECT_GT(trimmed.trimmed_vertices, 0);
  for (double d : trimmed.densities) EXPECT_GE(d, threshold);
  // Where the removed ones were: count the whole mesh's low-density vertices in the cap
  // (with a margin of one sample spacing, 0.4 mm, at its edge).
  long in_cap = 0;
  for (long v = 0; v < n; ++v) {
    if (whole.densities[v] < threshold && whole.mesh.vertices[v].z() > cap_z - 0.4f) ++in_cap;
  }
  std::printf("trimmed %ld of %ld vertices, %.1f %% of them in the unsampled cap\n",
              trimmed.trimmed_vertices,
              n,
              100.0 * in_cap / trimmed.trimmed_vertices);
  EXPECT_GT(in_cap, 0.9 * trimmed.trimmed_vertices);
}

// ---------------------------------------------------------------------------------------------

TEST(ComponentsTest, InvalidOptionsSayWhy) {
  ComponentFilterOptions o;
  o.min_triangles = -1;
  EXPECT_EQ(Why(o), "min_triangles must be >= 0, got -1");
  o = {};
  o.min_area_mm2 = -1;
  EXPECT_EQ(Why(o), "min_area_mm2 must be >= 0 and finite, got -1");
  EXPECT_THROW_MSG(RemoveSmallComponents(Grid(3), o),
                   InvalidArgumentError,
                   "component filter options: min_area_mm2 must be >= 0 and finite, got -1");
}

// A 20 × 20-cell grid (800 triangles) and three islands of 2, 8 and 18 triangles (areas 1,
// 4 and 9 mm²) far from it: the counts removed are exact.
TEST(ComponentsTest, RemovesExactlyTheSmallIslands) {
  SurfaceMesh mesh = Grid(21);
  Append(Grid(2, 1.0f, {100, 0, 0}), &mesh);
  Append(Grid(3, 1.0f, {0, 100, 0}), &mesh);
  Append(Grid(4, 1.0f, {100, 100, 0}), &mesh);
  mesh.quality.resize(mesh.VertexCount());
  std::iota(mesh.quality.begin(), mesh.quality.end(), 0.0f);
  mesh.vertices.emplace_back(500, 500, 500);  // an isolated vertex
  mesh.quality.push_back(-1.0f);

  ComponentFilterOptions options;
  options.min_triangles = 10;
  ComponentSummary summary;
  SurfaceMesh kept = RemoveSmallComponents(mesh, options, &summary);
  EXPECT_EQ(summary.components, 4);
  EXPECT_EQ(summary.removed_components, 2);
  EXPECT_EQ(summary.removed_triangles, 10);
  EXPECT_EQ(kept.TriangleCount(), 800u + 18u);
  EXPECT_EQ(kept.VertexCount(), 441u + 16u);
  ASSERT_EQ(kept.quality.size(), kept.VertexCount());
  EXPECT_EQ(kept.quality.back(), 441.0f + 4.0f + 9.0f + 15.0f);  // last vertex of the 18-island

  options = {};
  options.min_area_mm2 = 2.0;
  kept = RemoveSmallComponents(mesh, options, &summary);
  EXPECT_EQ(summary.removed_components, 1);
  EXPECT_EQ(summary.removed_triangles, 2);

  options.largest_only = true;
  kept = RemoveSmallComponents(mesh, options, &summary);
  EXPECT_EQ(summary.removed_components, 3);
  EXPECT_EQ(summary.removed_triangles, 28);
  EXPECT_EQ(kept.TriangleCount(), 800u);
  EXPECT_EQ(kept.VertexCount(), 441u);
  EXPECT_NEAR(SurfaceArea(kept), 400.0, 1e-9);

  // Triangles touching only at a vertex are separate components.
  SurfaceMesh bowtie;
  bowtie.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}, {0, -1, 0}};
  bowtie.triangles = {{0, 1, 2}, {0, 3, 4}};
  RemoveSmallComponents(bowtie, {}, &summary);
  EXPECT_EQ(summary.components, 2);
  EXPECT_EQ(summary.removed_components, 0);
}

// ---------------------------------------------------------------------------------------------

// Removes from an n × n vertex grid the triangles of the cells [c0, c0 + w) × [r0, r0 + h) of
// each rectangle (c0, r0, w, h).
void CutHoles(int n, const std::vector<Eigen::Vector4i>& rectangles, SurfaceMesh* mesh) {
  std::vector<std::uint8_t> keep(mesh->TriangleCount(), 1);
  for (const Eigen::Vector4i& rect : rectangles) {
    for (int r = rect(1); r < rect(1) + rect(3); ++r) {
      for (int c = rect(0); c < rect(0) + rect(2); ++c) {
        const int cell = r * (n - 1) + c;
        keep[2 * cell] = keep[2 * cell + 1] = 0;
      }
    }
  }
  std::vector<Eigen::Vector3i> triangles;
  for (std::size_t t = 0; t < keep.size(); ++t) {
    if (keep[t] != 0) triangles.push_back(mesh->triangles[t]);
  }
  mesh->triangles = std::move(triangles);
}

// For every added triangle (index >= first_new), its face normal and those of the triangles
// across its edges agree (positive dot product).
void ExpectNormalsAgreeWithNeighbours(const SurfaceMesh& mesh, std::size_t first_new) {
  const EdgeTopology topology = BuildEdgeTopology(mesh);
  const std::vector<std::array<int, 3>> neighbours = TriangleNeighbours(mesh, topology);
  const std::vector<Eigen::Vector3f> normals = ComputeFaceNormals(mesh);
  for (std::size_t t = first_new; t < mesh.TriangleCount(); ++t) {
    for (int i = 0; i < 3; ++i) {
      const int other = neighbours[t][i];
      if (other >= 0) {
        EXPECT_GT(normals[t].dot(normals[other]), 0.0f) << t << " / " << other;
      }
    }
  }
}

TEST(FillHolesTest, InvalidOptionsAndNonManifoldMeshesSayWhy) {
  HoleFillOptions o;
  EXPECT_EQ(Why(o), "max_perimeter_mm must be > 0 and finite, got 0");
  SurfaceMesh grid = Grid(3);
  EXPECT_THROW_MSG(FillHoles(&grid, o),
                   InvalidArgumentError,
                   "hole filling options: max_perimeter_mm must be > 0 and finite, got 0");
  o.max_perimeter_mm = 10;
  SurfaceMesh fin = Grid(2);  // triangles (0, 1, 3), (0, 3, 2): add a fin on edge 0–3
  fin.vertices.emplace_back(0.5f, 0.5f, 1.0f);
  fin.triangles.emplace_back(0, 3, 4);
  try {
    FillHoles(&fin, o);
    FAIL() << "no throw";
  } catch (const InvalidArgumentError& e) {
    EXPECT_STREQ(e.what(),
                 "hole filling needs an edge-manifold mesh: 1 edges are used by more than two "
                 "triangles");
  }
}

// A 30 × 30-cell grid (unit cells) with holes of perimeter 4 (1 × 1 cells), 10 (2 × 3) and
// 20 (5 × 5) and its outer border (120): a limit of 12 fills the first two with exactly
// their area (planar, so the patch tiles the hole), oriented like the grid, and leaves the
// others.
TEST(FillHolesTest, FillsThePlanarHolesUpToThePerimeterWithTheirArea) {
  constexpr int kN = 31;
  SurfaceMesh mesh = Grid(kN);
  CutHoles(kN, {{4, 4, 1, 1}, {10, 10, 2, 3}, {18, 18, 5, 5}}, &mesh);
  ComputeVertexNormals(&mesh);
  const double area = SurfaceArea(mesh);
  const std::size_t before = mesh.TriangleCount();
  EXPECT_EQ(SummarizeTopology(mesh).boundary_loops, 4);

  HoleFillOptions options;
  options.max_perimeter_mm = 12.0;
  const HoleFillSummary summary = FillHoles(&mesh, options);
  EXPECT_EQ(summary.holes, 4);
  EXPECT_EQ(summary.filled, 2);
  // A loop of k vertices closes with k − 2 triangles: 4 − 2 + 10 − 2.
  EXPECT_EQ(summary.added_triangles, 10);
  EXPECT_EQ(mesh.TriangleCount(), before + 10);
  EXPECT_NEAR(summary.largest_unfilled_perimeter_mm, 120.0, 1e-9);
  EXPECT_TRUE(mesh.IsValid());
  EXPECT_EQ(SummarizeTopology(mesh).boundary_loops, 2);
  EXPECT_EQ(SummarizeTopology(mesh).non_manifold_edges, 0);
  EXPECT_NEAR(SurfaceArea(mesh) - area, 7.0, 1e-6 * 7.0);
  EXPECT_TRUE(ConsistentlyOriented(mesh));
  const std::vector<Eigen::Vector3f> normals = ComputeFaceNormals(mesh);
  for (std::size_t t = before; t < mesh.TriangleCount(); ++t) {
    EXPECT_NEAR(normals[t].z(), 1.0f, 1e-6f) << t;  // no sliver of zero area either
  }
  ExpectNormalsAgreeWithNeighbours(mesh, before);
}

// A closed sphere with a cap cut away (a ring-shaped boundary of a few dozen vertices)
// becomes closed again, consistently oriented, its area back to within the cap's curvature.
TEST(FillHolesTest, ASphereWithAHoleBecomesClosed) {
  constexpr double kRadius = 10.0;
  SurfaceMesh sphere = Icosphere(kRadius, 3);
  const double full_area = SurfaceArea(sphere);
  std::vector<std::uint8_t> keep(sphere.TriangleCount(), 1);
  for (std::size_t t = 0; t < keep.size(); ++t) {
    const Eigen::Vector3i& f = sphere.triangles[t];
    const float z = (sphere.vertices[f(0)] + sphere.vertices[f(1)] + sphere.vertices[f(2)]).z() / 3;
    if (z > 0.8 * kRadius) keep[t] = 0;
  }
  SurfaceMesh mesh = SelectTriangles(sphere, keep);
  ASSERT_EQ(SummarizeTopology(mesh).boundary_loops, 1);
  const std::size_t before = mesh.TriangleCount();
  HoleFillOptions options;
  options.max_perimeter_mm = 2.0 * M_PI * kRadius;
  const HoleFillSummary summary = FillHoles(&mesh, options);
  EXPECT_EQ(summary.holes, 1);
  EXPECT_EQ(summary.filled, 1);
  EXPECT_EQ(summary.largest_unfilled_perimeter_mm, 0.0);
  EXPECT_TRUE(SummarizeTopology(mesh).closed());
  EXPECT_TRUE(ConsistentlyOriented(mesh));
  ExpectNormalsAgreeWithNeighbours(mesh, before);
  // The flat patch is a little smaller than the cap it replaces.
  EXPECT_LT(SurfaceArea(mesh), full_area);
  EXPECT_GT(SurfaceArea(mesh), 0.97 * full_area);
}

}  // namespace
}  // namespace fringe
