// Connectivity of a SurfaceMesh: vertex rings, edges with their faces, boundary loops,
// manifoldness. Built once per step in O(#T log #T) with flat arrays (CSR), so the
// smoothers and hole filling iterate without hash maps.
#pragma once

#include "fringe/mesh/surface_mesh.h"

#include <array>
#include <span>
#include <vector>

namespace fringe {

/// For each vertex the distinct vertices sharing an edge with it, ascending (CSR).
struct VertexNeighbours {
  std::vector<int> offsets;  ///< #V + 1; neighbours of v are indices[offsets[v], offsets[v+1]).
  std::vector<int> indices;
  std::span<const int> Of(int v) const {
    return {indices.data() + offsets[v], static_cast<std::size_t>(offsets[v + 1] - offsets[v])};
  }
};
VertexNeighbours BuildVertexNeighbours(const SurfaceMesh& mesh);

/// For each vertex the triangles that use it, ascending (CSR).
struct VertexFaces {
  std::vector<int> offsets;  ///< #V + 1.
  std::vector<int> indices;
  std::span<const int> Of(int v) const {
    return {indices.data() + offsets[v], static_cast<std::size_t>(offsets[v + 1] - offsets[v])};
  }
};
VertexFaces BuildVertexFaces(const SurfaceMesh& mesh);

/// The undirected edges of the triangles. Edge e joins edges[e](0) < edges[e](1); it is used by
/// face_count[e] triangles (1 = boundary, 2 = interior, > 2 = non-manifold).
/// triangle_edges[t][i] is the edge opposite corner i+2, i.e. from corner i to corner i+1.
/// edge_faces[e] holds the first two triangles on the edge (-1 where fewer).
struct EdgeTopology {
  std::vector<Eigen::Vector2i> edges;
  std::vector<int> face_count;
  std::vector<std::array<int, 3>> triangle_edges;
  std::vector<std::array<int, 2>> edge_faces;
};
EdgeTopology BuildEdgeTopology(const SurfaceMesh& mesh);

/// For each triangle the triangles across its three edges (triangle_edges order), -1 on a
/// boundary; on a non-manifold edge the first other triangle found.
std::vector<std::array<int, 3>> TriangleNeighbours(const SurfaceMesh& mesh,
                                                   const EdgeTopology& topology);

/// The closed boundary loops (vertex indices in order, each loop once, the order that keeps
/// the mesh's triangles on the left when seen from their normal side). Boundary edges that
/// do not close into a loop (at non-manifold vertices) are followed as far as they go and the
/// loop is dropped.
std::vector<std::vector<int>> BoundaryLoops(const SurfaceMesh& mesh, const EdgeTopology& topology);

/// Counts of what makes a mesh non-manifold or open.
struct TopologySummary {
  long edges = 0;
  long boundary_edges = 0;      ///< used by one triangle.
  long non_manifold_edges = 0;  ///< used by more than two triangles.
  long boundary_loops = 0;
  bool closed() const { return boundary_edges == 0 && non_manifold_edges == 0 && edges > 0; }
};
TopologySummary SummarizeTopology(const SurfaceMesh& mesh);

}  // namespace fringe
