#include "fringe/mesh/topology.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdint>
#include <numeric>

namespace fringe {
namespace {

struct HalfEdgeKey {
  std::uint64_t key;  // (min vertex << 32) | max vertex
  int triangle;
  int corner;
};

std::uint64_t EdgeKey(int a, int b) {
  const auto lo = static_cast<std::uint64_t>(std::min(a, b));
  const auto hi = static_cast<std::uint64_t>(std::max(a, b));
  return (lo << 32) | hi;
}

// CSR from (row, value) pairs: counts, prefix sum, fill.
template <typename Emit>
void BuildCsr(std::size_t rows,
              std::size_t entries,
              const Emit& emit,
              std::vector<int>* offsets,
              std::vector<int>* indices) {
  offsets->assign(rows + 1, 0);
  emit([&](int row, int) { ++(*offsets)[static_cast<std::size_t>(row) + 1]; });
  std::partial_sum(offsets->begin(), offsets->end(), offsets->begin());
  indices->assign(entries, 0);
  std::vector<int> cursor(offsets->begin(), offsets->end() - 1);
  emit([&](int row, int value) { (*indices)[static_cast<std::size_t>(cursor[row]++)] = value; });
}

}  // namespace

VertexNeighbours BuildVertexNeighbours(const SurfaceMesh& mesh) {
  VertexNeighbours out;
  const std::size_t n = mesh.vertices.size();
  BuildCsr(
      n,
      mesh.triangles.size() * 6,
      [&](const auto& add) {
        for (const Eigen::Vector3i& f : mesh.triangles) {
          for (int i = 0; i < 3; ++i) {
            add(f(i), f((i + 1) % 3));
            add(f((i + 1) % 3), f(i));
          }
        }
      },
      &out.offsets,
      &out.indices);
  // Sort and deduplicate each row in place (rows in parallel), then compact.
  std::vector<int> unique_count(n + 1, 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t v = range.begin(); v != range.end(); ++v) {
                        auto begin = out.indices.begin() + out.offsets[v];
                        auto end = out.indices.begin() + out.offsets[v + 1];
                        std::sort(begin, end);
                        unique_count[v + 1] = static_cast<int>(std::unique(begin, end) - begin);
                      }
                    });
  std::vector<int> offsets(n + 1, 0);
  std::partial_sum(unique_count.begin(), unique_count.end(), offsets.begin());
  std::vector<int> indices(static_cast<std::size_t>(offsets[n]));
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t v = range.begin(); v != range.end(); ++v) {
                        std::copy_n(out.indices.begin() + out.offsets[v],
                                    offsets[v + 1] - offsets[v],
                                    indices.begin() + offsets[v]);
                      }
                    });
  out.indices = std::move(indices);
  out.offsets = std::move(offsets);
  return out;
}

VertexFaces BuildVertexFaces(const SurfaceMesh& mesh) {
  VertexFaces out;
  BuildCsr(
      mesh.vertices.size(),
      mesh.triangles.size() * 3,
      [&](const auto& add) {
        for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
          for (int i = 0; i < 3; ++i) add(mesh.triangles[t](i), static_cast<int>(t));
        }
      },
      &out.offsets,
      &out.indices);
  return out;
}

EdgeTopology BuildEdgeTopology(const SurfaceMesh& mesh) {
  std::vector<HalfEdgeKey> half(mesh.triangles.size() * 3);
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Eigen::Vector3i& f = mesh.triangles[t];
    for (int i = 0; i < 3; ++i) {
      half[t * 3 + i] = {EdgeKey(f(i), f((i + 1) % 3)), static_cast<int>(t), i};
    }
  }
  std::sort(half.begin(), half.end(), [](const HalfEdgeKey& a, const HalfEdgeKey& b) {
    return a.key != b.key ? a.key < b.key : a.triangle < b.triangle;
  });
  EdgeTopology out;
  out.triangle_edges.resize(mesh.triangles.size());
  for (std::size_t i = 0; i < half.size();) {
    std::size_t j = i;
    const int edge = static_cast<int>(out.edges.size());
    std::array<int, 2> faces = {-1, -1};
    while (j < half.size() && half[j].key == half[i].key) {
      out.triangle_edges[half[j].triangle][half[j].corner] = edge;
      if (j - i < 2) faces[j - i] = half[j].triangle;
      ++j;
    }
    out.edges.emplace_back(static_cast<int>(half[i].key >> 32),
                           static_cast<int>(half[i].key & 0xffffffffu));
    out.face_count.push_back(static_cast<int>(j - i));
    out.edge_faces.push_back(faces);
    i = j;
  }
  return out;
}

std::vector<std::array<int, 3>> TriangleNeighbours(const SurfaceMesh& mesh,
                                                   const EdgeTopology& topology) {
  std::vector<std::array<int, 3>> out(mesh.triangles.size(), {-1, -1, -1});
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    for (int i = 0; i < 3; ++i) {
      const std::array<int, 2>& faces = topology.edge_faces[topology.triangle_edges[t][i]];
      out[t][i] = faces[0] == static_cast<int>(t) ? faces[1] : faces[0];
    }
  }
  return out;
}

std::vector<std::vector<int>> BoundaryLoops(const SurfaceMesh& mesh, const EdgeTopology& topology) {
  // Boundary half-edges in the triangle's own direction (a -> b); the interior is on the left
  // of a -> b seen from the normal side, so following them walks the loop with the mesh on
  // the left.
  const std::size_t n = mesh.vertices.size();
  std::vector<int> next(n, -1);
  std::vector<int> out_degree(n, 0);
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    for (int i = 0; i < 3; ++i) {
      if (topology.face_count[topology.triangle_edges[t][i]] != 1) continue;
      const int a = mesh.triangles[t](i);
      const int b = mesh.triangles[t]((i + 1) % 3);
      next[a] = b;
      ++out_degree[a];
    }
  }
  std::vector<std::uint8_t> visited(n, 0);
  std::vector<std::vector<int>> loops;
  for (std::size_t start = 0; start < n; ++start) {
    if (next[start] < 0 || visited[start] != 0) continue;
    std::vector<int> loop;
    int v = static_cast<int>(start);
    bool closed = false;
    while (v >= 0 && visited[v] == 0) {
      if (out_degree[v] != 1) break;  // a non-manifold boundary vertex: not a simple loop
      visited[v] = 1;
      loop.push_back(v);
      v = next[v];
      if (v == static_cast<int>(start)) {
        closed = true;
        break;
      }
    }
    if (closed && loop.size() >= 3) loops.push_back(std::move(loop));
  }
  return loops;
}

TopologySummary SummarizeTopology(const SurfaceMesh& mesh) {
  const EdgeTopology topology = BuildEdgeTopology(mesh);
  TopologySummary summary;
  summary.edges = static_cast<long>(topology.edges.size());
  for (int count : topology.face_count) {
    if (count == 1) ++summary.boundary_edges;
    if (count > 2) ++summary.non_manifold_edges;
  }
  summary.boundary_loops = static_cast<long>(BoundaryLoops(mesh, topology).size());
  return summary;
}

}  // namespace fringe
