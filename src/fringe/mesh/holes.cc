// Hole filling by ear clipping of boundary loops.
//
// Written here rather than taken from Open3D: the legacy open3d::geometry::TriangleMesh of
// 0.16 has no hole filling. Debian's 0.16.1 build does link VTK 9.1 and exports the tensor
// open3d::t::geometry::TriangleMesh::FillHoles (vtkFillHolesFilter), but that limits holes by
// the radius of their bounding sphere, not by their perimeter, reports nothing about which
// holes it closed, leaves the orientation of the new cells to VTK and needs a round trip
// through the tensor mesh; the loops here come from topology.h, which the rest of mesh/
// shares.
#include "fringe/core/error.h"
#include "fringe/mesh/operations.h"
#include "fringe/mesh/topology.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <unordered_set>

namespace fringe {
namespace {

std::uint64_t EdgeKey(int a, int b) {
  const auto lo = static_cast<std::uint64_t>(std::min(a, b));
  const auto hi = static_cast<std::uint64_t>(std::max(a, b));
  return (lo << 32) | hi;
}

double Cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

// Ear clipping of the polygon `polygon` (vertex indices, counter-clockwise about its Newell
// normal), appending triangles (prev, i, next) in the polygon's own order to `out`.
// `edges` holds the mesh's edges; the new diagonals are added to it.
void TriangulateLoop(const SurfaceMesh& mesh,
                     const std::vector<int>& polygon,
                     std::unordered_set<std::uint64_t>* edges,
                     std::vector<Eigen::Vector3i>* out) {
  const int n = static_cast<int>(polygon.size());
  // Best-fit plane: the Newell normal (the polygon's vector area, its sign set by the order)
  // through the centroid.
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (int v : polygon) centroid += mesh.vertices[v].cast<double>();
  centroid /= n;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d a = mesh.vertices[polygon[i]].cast<double>() - centroid;
    const Eigen::Vector3d b = mesh.vertices[polygon[(i + 1) % n]].cast<double>() - centroid;
    normal += a.cross(b);
  }
  if (normal.norm() == 0.0) normal = Eigen::Vector3d::UnitZ();  // degenerate: any plane
  normal.normalize();
  const Eigen::Vector3d u = normal.unitOrthogonal();
  const Eigen::Vector3d v = normal.cross(u);
  std::vector<Eigen::Vector2d> q(static_cast<std::size_t>(n));
  double extent = 0.0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p = mesh.vertices[polygon[i]].cast<double>() - centroid;
    q[i] = {p.dot(u), p.dot(v)};
    extent = std::max(extent, q[i].norm());
  }
  const double eps = 1e-12 * std::max(extent * extent, std::numeric_limits<double>::min());

  std::vector<int> prev(static_cast<std::size_t>(n)), next(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    prev[i] = (i + n - 1) % n;
    next[i] = (i + 1) % n;
  }
  int start = 0;
  for (int remaining = n; remaining > 3; --remaining) {
    // Ranks: 0 = an ear whose diagonal is new, 1 = an ear whose diagonal already is a mesh
    // edge, 2 = a convex vertex with another vertex in its triangle, 3 = a reflex vertex
    // (the last two only when the projection is not a simple polygon). Within a rank the
    // smallest angle first: cutting the sharpest corner leaves the best-shaped triangles.
    int best = -1, best_rank = 4;
    double best_angle = std::numeric_limits<double>::infinity();
    int i = start;
    do {
      const Eigen::Vector2d& a = q[prev[i]];
      const Eigen::Vector2d& b = q[i];
      const Eigen::Vector2d& c = q[next[i]];
      const double turn = Cross2(b - a, c - b);
      const double angle = std::atan2(std::abs(Cross2(a - b, c - b)), (a - b).dot(c - b));
      int rank;
      if (turn <= eps) {
        rank = 3;
      } else {
        bool empty = true;
        for (int j = next[next[i]]; j != prev[i]; j = next[j]) {
          const Eigen::Vector2d& p = q[j];
          if (Cross2(b - a, p - a) >= -eps && Cross2(c - b, p - b) >= -eps &&
              Cross2(a - c, p - c) >= -eps) {
            empty = false;
            break;
          }
        }
        rank = !empty ? 2 : edges->count(EdgeKey(polygon[prev[i]], polygon[next[i]])) ? 1 : 0;
      }
      const double key = rank == 3 ? 2.0 * M_PI - angle : angle;  // reflex: widest first
      if (rank < best_rank || (rank == best_rank && key < best_angle)) {
        best = i;
        best_rank = rank;
        best_angle = key;
      }
      i = next[i];
    } while (i != start);
    out->emplace_back(polygon[prev[best]], polygon[best], polygon[next[best]]);
    edges->insert(EdgeKey(polygon[prev[best]], polygon[next[best]]));
    next[prev[best]] = next[best];
    prev[next[best]] = prev[best];
    start = next[best];
  }
  out->emplace_back(polygon[prev[start]], polygon[start], polygon[next[start]]);
}

}  // namespace

bool HoleFillOptions::IsValid(std::string* why) const {
  if (!(std::isfinite(max_perimeter_mm) && max_perimeter_mm > 0.0)) {
    std::ostringstream s;
    s << "max_perimeter_mm must be > 0 and finite, got " << max_perimeter_mm;
    return Fail(why, s.str());
  }
  return true;
}

HoleFillSummary FillHoles(SurfaceMesh* mesh, const HoleFillOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) {
    FRINGE_THROW(InvalidArgumentError) << "hole filling options: " << why;
  }
  CheckMesh(*mesh, "hole filling");
  FRINGE_CHECK(mesh->HasTriangles()) << "hole filling: needs triangles (a point cloud has none)";
  const EdgeTopology topology = BuildEdgeTopology(*mesh);
  const long non_manifold = std::count_if(
      topology.face_count.begin(), topology.face_count.end(), [](int count) { return count > 2; });
  if (non_manifold > 0) {
    FRINGE_THROW(InvalidArgumentError)
        << "hole filling needs an edge-manifold mesh: " << non_manifold
        << " edges are used by more than two triangles";
  }
  const std::vector<std::vector<int>> loops = BoundaryLoops(*mesh, topology);
  HoleFillSummary summary;
  summary.holes = static_cast<long>(loops.size());
  std::unordered_set<std::uint64_t> edges;
  edges.reserve(topology.edges.size() * 2);
  for (const Eigen::Vector2i& e : topology.edges) edges.insert(EdgeKey(e(0), e(1)));
  std::vector<Eigen::Vector3i> added;
  std::vector<int> polygon;
  for (const std::vector<int>& loop : loops) {
    double perimeter = 0.0;
    for (std::size_t i = 0; i < loop.size(); ++i) {
      perimeter += (mesh->vertices[loop[(i + 1) % loop.size()]] - mesh->vertices[loop[i]])
                       .cast<double>()
                       .norm();
    }
    if (perimeter > options.max_perimeter_mm) {
      summary.largest_unfilled_perimeter_mm =
          std::max(summary.largest_unfilled_perimeter_mm, perimeter);
      continue;
    }
    // The loop runs with the mesh on its left (a -> b as in the triangles beside it); the
    // patch must use each edge the other way, b -> a, so it is the loop reversed.
    polygon.assign(loop.rbegin(), loop.rend());
    TriangulateLoop(*mesh, polygon, &edges, &added);
    ++summary.filled;
  }
  summary.added_triangles = static_cast<long>(added.size());
  mesh->triangles.insert(mesh->triangles.end(), added.begin(), added.end());
  return summary;
}

}  // namespace fringe
