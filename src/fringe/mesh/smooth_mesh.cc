// The mesh smoothers of smooth.h. Written here rather than taken from Open3D: Open3D 0.16's
// FilterSmoothLaplacian/Taubin use inverse-distance weights on an unordered_set adjacency and
// run serially, and it has none of hc, curvature flow, the normal filters or bilateral. Every
// pass reads one position buffer and writes the other (Jacobi order, so the result does not
// depend on the thread count).
#include "fringe/core/error.h"
#include "fringe/mesh/smooth.h"
#include "fringe/mesh/topology.h"

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/Sparse>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <string>

namespace fringe {
namespace {

using Vec3 = Eigen::Vector3f;
using Positions = std::vector<Vec3>;

constexpr std::size_t kGrain = 2048;

template <typename Body>
void ForEachIndex(std::size_t count, const Body& body) {
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, count, kGrain),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t i = range.begin(); i != range.end(); ++i) {
                        body(static_cast<int>(i));
                      }
                    });
}

// Connectivity shared by the methods, built once per call.
struct Connectivity {
  VertexNeighbours neighbours;
  VertexFaces faces;
  /// Per entry of neighbours.indices: how many triangles use that edge (1 = boundary).
  std::vector<int> edge_faces;
  /// Per vertex: on at least one boundary edge.
  std::vector<std::uint8_t> boundary;
  /// Per vertex: the size of the ring the umbrella operators average over (all neighbours of
  /// an interior vertex, the boundary neighbours of a boundary vertex, none for a fixed one).
  std::vector<int> ring_size;

  /// Calls fn(j) for each vertex j of the ring of v.
  template <typename Fn>
  void ForEachInRing(int v, const Fn& fn) const {
    const int begin = neighbours.offsets[v], end = neighbours.offsets[v + 1];
    if (!boundary[v]) {
      for (int e = begin; e < end; ++e) fn(neighbours.indices[e]);
    } else if (ring_size[v] > 0) {
      for (int e = begin; e < end; ++e) {
        if (edge_faces[e] == 1) fn(neighbours.indices[e]);
      }
    }
  }
  /// Position of neighbour `j` of `v` in neighbours.indices.
  int EntryOf(int v, int j) const {
    const int* begin = neighbours.indices.data() + neighbours.offsets[v];
    const int* end = neighbours.indices.data() + neighbours.offsets[v + 1];
    return static_cast<int>(std::lower_bound(begin, end, j) - neighbours.indices.data());
  }
};

// `with_faces`: also build the vertex → triangle CSR (the cotangent, normal and bilateral
// methods use it; the umbrella operators do not).
Connectivity BuildConnectivity(const SurfaceMesh& mesh, bool keep_boundary, bool with_faces) {
  Connectivity c;
  c.neighbours = BuildVertexNeighbours(mesh);
  if (with_faces) c.faces = BuildVertexFaces(mesh);
  const int n = static_cast<int>(mesh.vertices.size());
  c.edge_faces.assign(c.neighbours.indices.size(), 0);
  c.boundary.assign(static_cast<std::size_t>(n), 0);
  // Each triangle counts itself on both directions of its three edges; rows are shared
  // between triangles, hence the atomic increments.
  ForEachIndex(mesh.triangles.size(), [&](int f) {
    const Eigen::Vector3i& t = mesh.triangles[f];
    for (int i = 0; i < 3; ++i) {
      const int a = t(i), b = t((i + 1) % 3);
      std::atomic_ref<int>(c.edge_faces[c.EntryOf(a, b)]).fetch_add(1, std::memory_order_relaxed);
      std::atomic_ref<int>(c.edge_faces[c.EntryOf(b, a)]).fetch_add(1, std::memory_order_relaxed);
    }
  });
  c.ring_size.assign(static_cast<std::size_t>(n), 0);
  ForEachIndex(n, [&](int v) {
    const int begin = c.neighbours.offsets[v], end = c.neighbours.offsets[v + 1];
    int boundary_edges = 0;
    for (int e = begin; e < end; ++e) boundary_edges += c.edge_faces[e] == 1 ? 1 : 0;
    c.boundary[v] = boundary_edges > 0 ? 1 : 0;
    c.ring_size[v] = boundary_edges == 0 ? end - begin : (keep_boundary ? 0 : boundary_edges);
  });
  return c;
}

double MeanEdgeLength(const Connectivity& c, const Positions& x) {
  double sum = 0.0;
  long count = 0;
  for (int v = 0; v + 1 < static_cast<int>(c.neighbours.offsets.size()); ++v) {
    for (int j : c.neighbours.Of(v)) {
      if (j <= v) continue;
      sum += (x[j] - x[v]).norm();
      ++count;
    }
  }
  return count > 0 ? sum / static_cast<double>(count) : 0.0;
}

bool Fixed(const Connectivity& c, const SmoothOptions& options, int v) {
  return options.keep_boundary && c.boundary[v];
}

// ---------------------------------------------------------------------------------------------
// Umbrella operators: laplacian, taubin, hc.

// out = in + factor (mean of the ring − in); vertices with an empty ring stay.
void UmbrellaStep(const Connectivity& c, const Positions& in, float factor, Positions* out) {
  ForEachIndex(in.size(), [&](int v) {
    const int size = c.ring_size[v];
    if (size == 0) {
      (*out)[v] = in[v];
      return;
    }
    const Vec3 centre = in[v];
    Vec3 sum = Vec3::Zero();
    c.ForEachInRing(v, [&](int j) { sum += in[j] - centre; });
    (*out)[v] = centre + (factor / static_cast<float>(size)) * sum;
  });
}

void RunUmbrella(const Connectivity& c,
                 const SmoothOptions& options,
                 Progress* progress,
                 Positions* x) {
  Positions other(x->size());
  for (int it = 0; it < options.iterations; ++it) {
    UmbrellaStep(c, *x, static_cast<float>(options.lambda), &other);
    x->swap(other);
    if (options.method == SmoothMethod::kTaubin) {
      UmbrellaStep(c, *x, static_cast<float>(options.mu), &other);
      x->swap(other);
    }
    progress->Advance();
  }
}

// [Vollmer 1999], figure 3: p = mean of the ring of q; b = p − (α o + (1 − α) q);
// p −= β b + (1 − β) mean of b over the ring.
void RunHc(const Connectivity& c, const SmoothOptions& options, Progress* progress, Positions* x) {
  const Positions original = *x;
  Positions p(x->size());
  Positions b(x->size());
  const float alpha = static_cast<float>(options.hc_alpha);
  const float beta = static_cast<float>(options.hc_beta);
  for (int it = 0; it < options.iterations; ++it) {
    const Positions& q = *x;
    UmbrellaStep(c, q, 1.0f, &p);
    ForEachIndex(q.size(), [&](int v) {
      b[v] = c.ring_size[v] == 0 ? Vec3::Zero()
                                 : Vec3(p[v] - (alpha * original[v] + (1.0f - alpha) * q[v]));
    });
    ForEachIndex(q.size(), [&](int v) {
      if (c.ring_size[v] == 0) return;
      Vec3 mean = Vec3::Zero();
      c.ForEachInRing(v, [&](int j) { mean += b[j]; });
      mean /= static_cast<float>(c.ring_size[v]);
      p[v] -= beta * b[v] + (1.0f - beta) * mean;
    });
    x->swap(p);
    progress->Advance();
  }
}

// ---------------------------------------------------------------------------------------------
// Curvature flow [Desbrun 1999]: (M − dt C) D = dt C X, X' = X + D, where C holds the
// cotangent weights ½(cot α + cot β) and M the mixed Voronoi areas [Meyer 2003], so that
// M⁻¹C X ≈ ΔX = −2H n. Boundary rows: the curve-shortening flow of the boundary polygon
// (weights 1/|e|, mass ½ Σ|e|) or, with keep_boundary, identity rows.

void RunCurvatureFlow(const SurfaceMesh& mesh,
                      const Connectivity& c,
                      const SmoothOptions& options,
                      Progress* progress,
                      Positions* x) {
  const int n = static_cast<int>(x->size());
  using Matrix = Eigen::SparseMatrix<double, Eigen::RowMajor>;
  Matrix a(n, n);
  {
    std::vector<Eigen::Triplet<double>> pattern;
    pattern.reserve(c.neighbours.indices.size() + static_cast<std::size_t>(n));
    for (int v = 0; v < n; ++v) {
      pattern.emplace_back(v, v, 0.0);
      for (int j : c.neighbours.Of(v)) pattern.emplace_back(v, j, 0.0);
    }
    a.setFromTriplets(pattern.begin(), pattern.end());
    a.makeCompressed();
  }
  const double dt =
      options.flow_step_mm2 > 0.0 ? options.flow_step_mm2 : std::pow(MeanEdgeLength(c, *x), 2.0);
  std::vector<double> weight(c.neighbours.indices.size());
  std::array<Eigen::VectorXd, 3> rhs, step;  // per coordinate
  for (int k = 0; k < 3; ++k) {
    rhs[k].resize(n);
    step[k] = Eigen::VectorXd::Zero(n);
  }
  Eigen::BiCGSTAB<Matrix> solver;
  solver.setTolerance(1e-8);  // relative, on the step D (not on X)

  for (int it = 0; it < options.iterations; ++it) {
    const Positions& p = *x;
    ForEachIndex(n, [&](int v) {
      const int begin = c.neighbours.offsets[v];
      const int end = c.neighbours.offsets[v + 1];
      std::fill(weight.begin() + begin, weight.begin() + end, 0.0);
      double mass = 0.0;
      if (c.boundary[v]) {
        if (!options.keep_boundary) {
          for (int e = begin; e < end; ++e) {
            if (c.edge_faces[e] != 1) continue;
            const double length = (p[c.neighbours.indices[e]] - p[v]).cast<double>().norm();
            if (length <= 0.0) continue;
            weight[e] = 1.0 / length;
            mass += 0.5 * length;
          }
        }
      } else {
        const Eigen::Vector3d pv = p[v].cast<double>();
        for (int f : c.faces.Of(v)) {
          const Eigen::Vector3i& t = mesh.triangles[f];
          const int k = t(0) == v ? 0 : (t(1) == v ? 1 : 2);
          const int ia = t((k + 1) % 3);
          const int ib = t((k + 2) % 3);
          const Eigen::Vector3d pa = p[ia].cast<double>();
          const Eigen::Vector3d pb = p[ib].cast<double>();
          const double twice_area = (pa - pv).cross(pb - pv).norm();
          if (!(twice_area > 0.0)) continue;
          const double dot_v = (pa - pv).dot(pb - pv);
          const double dot_a = (pv - pa).dot(pb - pa);
          const double dot_b = (pv - pb).dot(pa - pb);
          const double cot_a = dot_a / twice_area;  // opposite edge v–b
          const double cot_b = dot_b / twice_area;  // opposite edge v–a
          weight[c.EntryOf(v, ib)] += 0.5 * cot_a;
          weight[c.EntryOf(v, ia)] += 0.5 * cot_b;
          if (dot_v >= 0.0 && dot_a >= 0.0 && dot_b >= 0.0) {
            mass += ((pb - pv).squaredNorm() * cot_a + (pa - pv).squaredNorm() * cot_b) / 8.0;
          } else {
            mass += twice_area / (dot_v < 0.0 ? 4.0 : 8.0);
          }
        }
      }
      // Row v of the pattern: the diagonal and the neighbours, ascending.
      const int row = a.outerIndexPtr()[v];
      const int row_end = a.outerIndexPtr()[v + 1];
      double* values = a.valuePtr();
      const int* columns = a.innerIndexPtr();
      Eigen::Vector3d laplacian = Eigen::Vector3d::Zero();
      double diagonal = mass;
      int e = begin;
      for (int q = row; q < row_end; ++q) {
        if (columns[q] == v) continue;
        values[q] = -dt * weight[e];
        diagonal += dt * weight[e];
        laplacian += weight[e] * (p[columns[q]] - p[v]).cast<double>();
        ++e;
      }
      const bool moves = mass > 0.0;
      for (int q = row; q < row_end; ++q) {
        if (columns[q] == v) {
          values[q] = moves ? diagonal : 1.0;
        } else if (!moves) {
          values[q] = 0.0;
        }
      }
      for (int k = 0; k < 3; ++k) rhs[k](v) = moves ? dt * laplacian(k) : 0.0;
    });
    solver.compute(a);
    // The previous step warm-starts this one: the flow changes slowly between steps.
    for (int k = 0; k < 3; ++k) {
      step[k] = solver.solveWithGuess(rhs[k], step[k]);
    }
    ForEachIndex(n, [&](int v) {
      (*x)[v] += Eigen::Vector3d(step[0](v), step[1](v), step[2](v)).cast<float>();
    });
    progress->Advance();
  }
}

// ---------------------------------------------------------------------------------------------
// Normal filtering and the vertex update of [Sun 2007].

std::vector<Vec3> FaceNormals(const SurfaceMesh& mesh, const Positions& x) {
  std::vector<Vec3> normals(mesh.triangles.size());
  ForEachIndex(mesh.triangles.size(), [&](int f) {
    const Eigen::Vector3i& t = mesh.triangles[f];
    const Vec3 n = (x[t(1)] - x[t(0)]).cross(x[t(2)] - x[t(0)]);
    const float length = n.norm();
    normals[f] = length > 0.0f ? Vec3(n / length) : Vec3::Zero();
  });
  return normals;
}

// Calls fn(g) once for each triangle g sharing a vertex with triangle f (f included).
template <typename Fn>
void ForEachAdjacentFace(const SurfaceMesh& mesh, const VertexFaces& faces, int f, const Fn& fn) {
  const Eigen::Vector3i& t = mesh.triangles[f];
  for (int corner = 0; corner < 3; ++corner) {
    for (int g : faces.Of(t(corner))) {
      const Eigen::Vector3i& u = mesh.triangles[g];
      bool seen = false;  // met through an earlier corner of f
      for (int earlier = 0; earlier < corner; ++earlier) {
        seen = seen || u(0) == t(earlier) || u(1) == t(earlier) || u(2) == t(earlier);
      }
      if (!seen) fn(g);
    }
  }
}

float Angle(const Vec3& a, const Vec3& b) { return std::acos(std::clamp(a.dot(b), -1.0f, 1.0f)); }

void FilterNormals(const SurfaceMesh& mesh,
                   const Connectivity& c,
                   const SmoothOptions& options,
                   const std::vector<Vec3>& in,
                   std::vector<Vec3>* out) {
  const float threshold = static_cast<float>(options.normal_threshold);
  ForEachIndex(in.size(), [&](int f) {
    const Vec3& own = in[f];
    if (own.isZero()) {
      (*out)[f] = own;
      return;
    }
    if (options.method == SmoothMethod::kNormalMedian) {
      // Vector median: the candidate with the least sum of angles to all the others. Up to
      // kMaxCandidates (13 on a regular grid) each pair's angle is computed once, on the stack.
      constexpr int kMaxCandidates = 64;
      Vec3 candidates[kMaxCandidates];
      float cost[kMaxCandidates];
      int count = 0;
      bool overflow = false;
      ForEachAdjacentFace(mesh, c.faces, f, [&](int g) {
        if (in[g].isZero()) return;
        if (count == kMaxCandidates) {
          overflow = true;
          return;
        }
        candidates[count] = in[g];
        cost[count++] = 0.0f;
      });
      if (!overflow) {
        for (int i = 0; i < count; ++i) {
          for (int j = i + 1; j < count; ++j) {
            const float angle = Angle(candidates[i], candidates[j]);
            cost[i] += angle;
            cost[j] += angle;
          }
        }
        (*out)[f] = candidates[std::min_element(cost, cost + count) - cost];
        return;
      }
      float best_cost = std::numeric_limits<float>::infinity();
      Vec3 best = own;
      ForEachAdjacentFace(mesh, c.faces, f, [&](int g) {
        if (in[g].isZero()) return;
        float sum = 0.0f;
        ForEachAdjacentFace(mesh, c.faces, f, [&](int h) {
          if (!in[h].isZero()) sum += Angle(in[g], in[h]);
        });
        if (sum < best_cost) {
          best_cost = sum;
          best = in[g];
        }
      });
      (*out)[f] = best;
      return;
    }
    Vec3 sum = Vec3::Zero();
    ForEachAdjacentFace(mesh, c.faces, f, [&](int g) {
      if (options.method == SmoothMethod::kNormalMean) {
        sum += in[g];
      } else {  // fairing
        const float d = own.dot(in[g]) - threshold;
        if (d > 0.0f) sum += d * d * in[g];
      }
    });
    const float length = sum.norm();
    (*out)[f] = length > 0.0f ? Vec3(sum / length) : own;
  });
}

// x_i += 1/|F_i| Σ_f n_f (n_f · (c_f − x_i)) over the faces of i with a normal.
void VertexUpdate(const SurfaceMesh& mesh,
                  const Connectivity& c,
                  const SmoothOptions& options,
                  const std::vector<Vec3>& normals,
                  const Positions& in,
                  Positions* out) {
  ForEachIndex(in.size(), [&](int v) {
    Vec3 sum = Vec3::Zero();
    int count = 0;
    if (!Fixed(c, options, v)) {
      for (int f : c.faces.Of(v)) {
        const Vec3& n = normals[f];
        if (n.isZero()) continue;
        const Eigen::Vector3i& t = mesh.triangles[f];
        const Vec3 centroid_offset =
            ((in[t(0)] - in[v]) + (in[t(1)] - in[v]) + (in[t(2)] - in[v])) / 3.0f;
        sum += n * n.dot(centroid_offset);
        ++count;
      }
    }
    (*out)[v] = count > 0 ? Vec3(in[v] + sum / static_cast<float>(count)) : in[v];
  });
}

void RunNormalFilter(const SurfaceMesh& mesh,
                     const Connectivity& c,
                     const SmoothOptions& options,
                     Progress* progress,
                     Positions* x) {
  std::vector<Vec3> filtered(mesh.triangles.size());
  Positions other(x->size());
  for (int it = 0; it < options.iterations; ++it) {
    FilterNormals(mesh, c, options, FaceNormals(mesh, *x), &filtered);
    for (int k = 0; k < options.vertex_iterations; ++k) {
      VertexUpdate(mesh, c, options, filtered, *x, &other);
      x->swap(other);
    }
    progress->Advance();
  }
}

// ---------------------------------------------------------------------------------------------
// Bilateral mesh denoising [Fleishman 2003].

// Area-weighted unit vertex normals of `x` (zero where no face has area).
void VertexNormals(const SurfaceMesh& mesh,
                   const Connectivity& c,
                   const Positions& x,
                   std::vector<Vec3>* normals) {
  ForEachIndex(x.size(), [&](int v) {
    Vec3 sum = Vec3::Zero();
    for (int f : c.faces.Of(v)) {
      const Eigen::Vector3i& t = mesh.triangles[f];
      sum += (x[t(1)] - x[t(0)]).cross(x[t(2)] - x[t(0)]);
    }
    const float length = sum.norm();
    (*normals)[v] = length > 0.0f ? Vec3(sum / length) : Vec3::Zero();
  });
}

// Per-thread scratch of the ring growth: a visit stamp per vertex and the queue.
struct RingScratch {
  std::vector<std::int64_t> stamp;
  std::vector<int> queue;
};

// Calls fn(j) for every vertex j ≠ v within `radius` of v reached from v through edges
// between such vertices. `stamp_value` must be unique to (v, pass).
template <typename Fn>
void ForEachNearbyVertex(const Connectivity& c,
                         const Positions& x,
                         int v,
                         float radius,
                         std::int64_t stamp_value,
                         RingScratch* scratch,
                         const Fn& fn) {
  const float radius2 = radius * radius;
  scratch->queue.clear();
  scratch->queue.push_back(v);
  scratch->stamp[v] = stamp_value;
  for (std::size_t head = 0; head < scratch->queue.size(); ++head) {
    for (int j : c.neighbours.Of(scratch->queue[head])) {
      if (scratch->stamp[j] == stamp_value) continue;
      scratch->stamp[j] = stamp_value;
      if ((x[j] - x[v]).squaredNorm() >= radius2) continue;
      scratch->queue.push_back(j);
      fn(j);
    }
  }
}

void RunBilateral(const SurfaceMesh& mesh,
                  const Connectivity& c,
                  const SmoothOptions& options,
                  Progress* progress,
                  Positions* x) {
  const std::size_t n = x->size();
  tbb::enumerable_thread_specific<RingScratch> scratch([n] {
    RingScratch s;
    s.stamp.assign(n, -1);
    s.queue.reserve(256);
    return s;
  });
  std::vector<Vec3> normals(n);
  Positions other(n);
  const float sigma_c =
      static_cast<float>(options.sigma_c_mm > 0.0 ? options.sigma_c_mm : MeanEdgeLength(c, *x));
  const float radius = 2.0f * sigma_c;
  std::int64_t pass = 0;
  auto stamp = [&](int v) { return pass * static_cast<std::int64_t>(n) + v; };

  VertexNormals(mesh, c, *x, &normals);
  float sigma_s = static_cast<float>(options.sigma_s_mm);
  if (sigma_s <= 0.0f) {
    std::vector<float> spread(n, -1.0f);
    ForEachIndex(n, [&](int v) {
      double sum = 0.0, sum2 = 0.0;
      int count = 0;
      ForEachNearbyVertex(c, *x, v, radius, stamp(v), &scratch.local(), [&](int j) {
        const double h = normals[v].dot((*x)[v] - (*x)[j]);
        sum += h;
        sum2 += h * h;
        ++count;
      });
      if (count >= 2) {
        const double mean = sum / count;
        spread[v] = static_cast<float>(std::sqrt(std::max(0.0, sum2 / count - mean * mean)));
      }
    });
    ++pass;
    spread.erase(std::remove(spread.begin(), spread.end(), -1.0f), spread.end());
    if (!spread.empty()) {
      std::nth_element(spread.begin(), spread.begin() + spread.size() / 2, spread.end());
      sigma_s = spread[spread.size() / 2];
    }
    sigma_s = std::max(sigma_s, 1e-6f);
  }
  const float inv_2sc2 = 1.0f / (2.0f * sigma_c * sigma_c);
  const float inv_2ss2 = 1.0f / (2.0f * sigma_s * sigma_s);

  for (int it = 0; it < options.iterations; ++it) {
    if (it > 0) VertexNormals(mesh, c, *x, &normals);
    ForEachIndex(n, [&](int v) {
      const Vec3& normal = normals[v];
      other[v] = (*x)[v];
      if (Fixed(c, options, v) || normal.isZero()) return;
      float sum = 0.0f, normalizer = 0.0f;
      ForEachNearbyVertex(c, *x, v, radius, stamp(v), &scratch.local(), [&](int j) {
        const Vec3 d = (*x)[v] - (*x)[j];
        const float h = normal.dot(d);
        const float w = std::exp(-d.squaredNorm() * inv_2sc2 - h * h * inv_2ss2);
        sum += w * h;
        normalizer += w;
      });
      if (normalizer > 0.0f) other[v] -= normal * (sum / normalizer);
    });
    ++pass;
    x->swap(other);
    progress->Advance();
  }
}

}  // namespace

SmoothSummary SmoothMesh(SurfaceMesh* mesh,
                         const SmoothOptions& options,
                         const ProgressCallback& progress_callback) {
  const auto start = std::chrono::steady_clock::now();
  FRINGE_CHECK(mesh != nullptr) << "SmoothMesh: mesh";
  std::string why;
  if (!options.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "smoothing options: " << why;
  const std::string_view name = SmoothMethodName(options.method);
  if (IsDepthMapMethod(options.method)) {
    FRINGE_THROW(InvalidArgumentError) << name << " is a depth-map method; use SmoothDepthMap";
  }
  CheckMesh(*mesh, "mesh");
  if (!mesh->HasTriangles()) {
    FRINGE_THROW(InvalidArgumentError)
        << name << " smoothing needs triangles; this is a point cloud";
  }

  const bool umbrella = options.method == SmoothMethod::kLaplacian ||
                        options.method == SmoothMethod::kTaubin ||
                        options.method == SmoothMethod::kHc;
  const Connectivity c = BuildConnectivity(*mesh, options.keep_boundary, !umbrella);
  Positions x = mesh->vertices;
  Progress progress(progress_callback, "smoothing (" + std::string(name) + ")", options.iterations);
  switch (options.method) {
    case SmoothMethod::kLaplacian:
    case SmoothMethod::kTaubin:
      RunUmbrella(c, options, &progress, &x);
      break;
    case SmoothMethod::kHc:
      RunHc(c, options, &progress, &x);
      break;
    case SmoothMethod::kCurvatureFlow:
      RunCurvatureFlow(*mesh, c, options, &progress, &x);
      break;
    case SmoothMethod::kNormalMean:
    case SmoothMethod::kNormalMedian:
    case SmoothMethod::kFairing:
      RunNormalFilter(*mesh, c, options, &progress, &x);
      break;
    case SmoothMethod::kBilateral:
      RunBilateral(*mesh, c, options, &progress, &x);
      break;
    default:
      break;  // depth-map methods were refused above
  }

  SmoothSummary summary;
  summary.iterations = options.iterations;
  double sum = 0.0;
  for (std::size_t v = 0; v < x.size(); ++v) {
    const double d = (x[v] - mesh->vertices[v]).cast<double>().norm();
    sum += d;
    summary.max_displacement_mm = std::max(summary.max_displacement_mm, d);
  }
  summary.mean_displacement_mm = sum / static_cast<double>(x.size());
  mesh->vertices = std::move(x);
  if (!mesh->normals.empty()) ComputeVertexNormals(mesh);
  summary.time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace fringe
