// Plane sections, written here: Open3D 0.16 has no plane slicing of meshes.
#include "fringe/mesh/section.h"

#include "fringe/core/error.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>

namespace fringe {
namespace {

std::string FormatVector(const Eigen::Vector3d& p) {
  std::ostringstream s;
  s << "(" << p.x() << ", " << p.y() << ", " << p.z() << ")";
  return s.str();
}

// The unit normal of a checked plane.
Eigen::Vector3d CheckPlane(const SectionPlane& plane) {
  if (!plane.point.allFinite()) {
    FRINGE_THROW(InvalidArgumentError)
        << "section plane: point must be finite, got " << FormatVector(plane.point);
  }
  const double length = plane.normal.norm();
  if (!plane.normal.allFinite() || !(length > 0.0) || !std::isfinite(length)) {
    FRINGE_THROW(InvalidArgumentError)
        << "section plane: normal must be non-zero and finite, got " << FormatVector(plane.normal);
  }
  return plane.normal / length;
}

std::uint64_t EdgeKey(int a, int b) {
  const auto lo = static_cast<std::uint64_t>(std::min(a, b));
  const auto hi = static_cast<std::uint64_t>(std::max(a, b));
  return (lo << 32) | hi;
}

// One end of a segment: the crossing on mesh edge `key`.
struct SegmentEnd {
  std::uint64_t key;
  int segment;
  int end;  // 0 = start, 1 = end
};

std::string Fixed(double value, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  std::string s(buffer);
  if (s[0] == '-' && s.find_first_not_of("-0.") == std::string::npos) s.erase(0, 1);  // no "-0.00"
  return s;
}

}  // namespace

void SectionPlaneBasis(const SectionPlane& plane, Eigen::Vector3d* u, Eigen::Vector3d* v) {
  const Eigen::Vector3d n = CheckPlane(plane);
  const Eigen::Vector3d reference =
      std::abs(n.x()) > 0.9 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitX();
  *u = (reference - reference.dot(n) * n).normalized();
  *v = n.cross(*u);
}

std::vector<SectionPolyline> SectionMesh(const SurfaceMesh& mesh, const SectionPlane& plane) {
  const Eigen::Vector3d n = CheckPlane(plane);
  CheckMesh(mesh, "section");
  if (!mesh.HasTriangles()) return {};

  // Signed distances; above = s >= 0 (on the plane counts as above). Distances within
  // rounding of 0 (1e-12 of the vertex's distance from the plane point; how a dot product
  // rounds depends on the compiler's use of fused multiply-adds) are 0: the vertex is on it.
  std::vector<double> s(mesh.VertexCount());
  tbb::parallel_for(std::size_t{0}, s.size(), [&](std::size_t i) {
    const Eigen::Vector3d d = mesh.vertices[i].cast<double>() - plane.point;
    const double distance = n.dot(d);
    s[i] = std::abs(distance) <= 1e-12 * d.lpNorm<1>() ? 0.0 : distance;
  });
  const auto above = [&](int i) { return s[static_cast<std::size_t>(i)] >= 0.0; };

  // One segment per crossing triangle, from the crossing of its edge that goes above -> below
  // (in corner order) to that of the edge that goes below -> above: n × N_t.
  std::vector<SegmentEnd> ends;
  for (const Eigen::Vector3i& f : mesh.triangles) {
    const bool a0 = above(f(0)), a1 = above(f(1)), a2 = above(f(2));
    if (a0 == a1 && a1 == a2) continue;
    const int segment = static_cast<int>(ends.size() / 2);
    std::uint64_t down = 0, up = 0;
    for (int i = 0; i < 3; ++i) {
      const int a = f(i), b = f((i + 1) % 3);
      if (above(a) && !above(b)) down = EdgeKey(a, b);
      if (!above(a) && above(b)) up = EdgeKey(a, b);
    }
    ends.push_back({down, segment, 0});
    ends.push_back({up, segment, 1});
  }
  if (ends.empty()) return {};
  const std::size_t segments = ends.size() / 2;

  // Nodes = crossed mesh edges; a node's segments are a run of the sorted ends.
  std::sort(ends.begin(), ends.end(), [](const SegmentEnd& x, const SegmentEnd& y) {
    return x.key != y.key ? x.key < y.key : x.segment < y.segment;
  });
  std::vector<int> node_offsets;
  std::vector<Eigen::Vector3d> node_points;
  std::vector<std::array<int, 2>> segment_nodes(segments);
  for (std::size_t i = 0; i < ends.size();) {
    const int node = static_cast<int>(node_points.size());
    node_offsets.push_back(static_cast<int>(i));
    const int lo = static_cast<int>(ends[i].key >> 32);
    const int hi = static_cast<int>(ends[i].key & 0xffffffffu);
    const int a = above(lo) ? lo : hi;  // the endpoint above (or on) the plane
    const int b = a == lo ? hi : lo;
    const Eigen::Vector3d pa = mesh.vertices[a].cast<double>();
    const Eigen::Vector3d pb = mesh.vertices[b].cast<double>();
    const double t = s[a] / (s[a] - s[b]);  // s[a] >= 0 > s[b]: t in [0, 1)
    node_points.push_back(pa + t * (pb - pa));
    std::size_t j = i;
    for (; j < ends.size() && ends[j].key == ends[i].key; ++j) {
      segment_nodes[ends[j].segment][ends[j].end] = node;
    }
    i = j;
  }
  node_offsets.push_back(static_cast<int>(ends.size()));
  const auto degree = [&](int node) { return node_offsets[node + 1] - node_offsets[node]; };

  std::vector<std::uint8_t> used(segments, 0);
  std::vector<SectionPolyline> polylines;
  std::vector<int> chain;
  const auto walk = [&](int start, int first) {
    chain.assign(1, start);
    bool closed = false;
    int node = start, segment = first;
    while (true) {
      used[segment] = 1;
      const int other =
          segment_nodes[segment][0] == node ? segment_nodes[segment][1] : segment_nodes[segment][0];
      if (other == start) {
        closed = true;
        break;
      }
      chain.push_back(other);
      if (degree(other) != 2) break;
      int next = -1;
      for (int k = node_offsets[other]; k < node_offsets[other + 1]; ++k) {
        if (ends[k].segment != segment) next = ends[k].segment;
      }
      if (next < 0 || used[next] != 0) break;
      node = other;
      segment = next;
    }
    if (segment_nodes[first][0] != start) std::reverse(chain.begin(), chain.end());
    SectionPolyline polyline;
    polyline.closed = closed;
    for (int c : chain) {
      const Eigen::Vector3d& p = node_points[c];
      if (polyline.points.empty() || polyline.points.back() != p) polyline.points.push_back(p);
    }
    if (closed && polyline.points.size() > 1 && polyline.points.front() == polyline.points.back()) {
      polyline.points.pop_back();
    }
    if (polyline.closed && polyline.points.size() < 3) polyline.closed = false;
    if (polyline.points.size() >= 2) polylines.push_back(std::move(polyline));
  };
  // Open chains first, from their ends (and the branch points at non-manifold edges) ...
  for (int node = 0; node < static_cast<int>(node_points.size()); ++node) {
    if (degree(node) == 2) continue;
    for (int k = node_offsets[node]; k < node_offsets[node + 1]; ++k) {
      if (used[ends[k].segment] == 0) walk(node, ends[k].segment);
    }
  }
  // ... then the cycles, each from the start of its first unused segment.
  for (std::size_t segment = 0; segment < segments; ++segment) {
    if (used[segment] == 0) walk(segment_nodes[segment][0], static_cast<int>(segment));
  }
  return polylines;
}

void WriteSectionCsv(const std::vector<SectionPolyline>& polylines,
                     const SectionPlane& plane,
                     const std::filesystem::path& path) {
  Eigen::Vector3d u, v;
  SectionPlaneBasis(plane, &u, &v);
  std::ofstream out(path);
  if (!out) FRINGE_THROW(IoError) << path.string() << ": cannot open for writing";
  out << "polyline,index,x_mm,y_mm,z_mm,u_mm,v_mm\n";
  for (std::size_t l = 0; l < polylines.size(); ++l) {
    const SectionPolyline& polyline = polylines[l];
    const std::size_t rows = polyline.points.size() + (polyline.closed ? 1 : 0);
    for (std::size_t i = 0; i < rows; ++i) {
      const Eigen::Vector3d& p = polyline.points[i % polyline.points.size()];
      const Eigen::Vector3d d = p - plane.point;
      out << l << ',' << i << ',' << Fixed(p.x(), 6) << ',' << Fixed(p.y(), 6) << ','
          << Fixed(p.z(), 6) << ',' << Fixed(d.dot(u), 6) << ',' << Fixed(d.dot(v), 6) << '\n';
    }
  }
  out.flush();
  if (!out) FRINGE_THROW(IoError) << path.string() << ": cannot write section CSV";
}

void WriteSectionSvg(const std::vector<SectionPolyline>& polylines,
                     const SectionPlane& plane,
                     const std::filesystem::path& path) {
  Eigen::Vector3d u, v;
  SectionPlaneBasis(plane, &u, &v);
  // Page coordinates, mm: X = u, Y = −v (SVG's y grows downwards).
  std::vector<std::vector<Eigen::Vector2d>> page(polylines.size());
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (std::size_t l = 0; l < polylines.size(); ++l) {
    for (const Eigen::Vector3d& p : polylines[l].points) {
      const Eigen::Vector3d d = p - plane.point;
      const Eigen::Vector2d q(d.dot(u), -d.dot(v));
      page[l].push_back(q);
      x0 = std::min(x0, q.x());
      x1 = std::max(x1, q.x());
      y0 = std::min(y0, q.y());
      y1 = std::max(y1, q.y());
    }
  }
  if (!(x0 <= x1)) x0 = y0 = -20.0, x1 = y1 = 20.0;  // nothing to draw
  constexpr double kGrid = 10.0;
  const double gx0 = std::floor(x0 / kGrid) * kGrid;
  const double gx1 = std::max(std::ceil(x1 / kGrid) * kGrid, gx0 + kGrid);
  const double gy0 = std::floor(y0 / kGrid) * kGrid;
  const double gy1 = std::max(std::ceil(y1 / kGrid) * kGrid, gy0 + kGrid);
  // Margins: left for the v labels, bottom for the u labels and the scale bar.
  const double left = 14.0, right = 6.0, top = 6.0, bottom = 18.0;
  const double vx = gx0 - left, vy = gy0 - top;
  const double width = gx1 - gx0 + left + right, height = gy1 - gy0 + top + bottom;

  std::ofstream out(path);
  if (!out) FRINGE_THROW(IoError) << path.string() << ": cannot open for writing";
  const auto f = [](double value) { return Fixed(value, 4); };
  out << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      << "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"" << f(width)
      << "mm\" height=\"" << f(height) << "mm\" viewBox=\"" << f(vx) << ' ' << f(vy) << ' '
      << f(width) << ' ' << f(height) << "\">\n"
      << "<title>Section</title>\n"
      << "<desc>Plane through " << FormatVector(plane.point) << " mm with normal "
      << FormatVector(plane.normal) << "; drawn in its basis u = " << FormatVector(u)
      << ", v = " << FormatVector(v) << " (v up), mm, true scale; grid 10 mm.</desc>\n"
      << "<rect x=\"" << f(vx) << "\" y=\"" << f(vy) << "\" width=\"" << f(width) << "\" height=\""
      << f(height) << "\" fill=\"white\"/>\n";
  // Grid, labels at every grid line.
  out << "<g stroke=\"#d0d0d0\" stroke-width=\"0.1\">\n";
  for (double x = gx0; x <= gx1 + 1e-9; x += kGrid) {
    out << "<line x1=\"" << f(x) << "\" y1=\"" << f(gy0) << "\" x2=\"" << f(x) << "\" y2=\""
        << f(gy1) << "\"/>\n";
  }
  for (double y = gy0; y <= gy1 + 1e-9; y += kGrid) {
    out << "<line x1=\"" << f(gx0) << "\" y1=\"" << f(y) << "\" x2=\"" << f(gx1) << "\" y2=\""
        << f(y) << "\"/>\n";
  }
  out << "</g>\n<g stroke=\"#808080\" stroke-width=\"0.15\">\n";
  if (gy0 <= 0.0 && 0.0 <= gy1) {
    out << "<line x1=\"" << f(gx0) << "\" y1=\"0\" x2=\"" << f(gx1) << "\" y2=\"0\"/>\n";
  }
  if (gx0 <= 0.0 && 0.0 <= gx1) {
    out << "<line x1=\"0\" y1=\"" << f(gy0) << "\" x2=\"0\" y2=\"" << f(gy1) << "\"/>\n";
  }
  out << "</g>\n<g font-family=\"sans-serif\" font-size=\"2.5\" fill=\"#404040\">\n";
  for (double x = gx0; x <= gx1 + 1e-9; x += kGrid) {
    out << "<text x=\"" << f(x) << "\" y=\"" << f(gy1 + 3.5) << "\" text-anchor=\"middle\">"
        << Fixed(x, 0) << "</text>\n";
  }
  for (double y = gy0; y <= gy1 + 1e-9; y += kGrid) {
    out << "<text x=\"" << f(gx0 - 1.5) << "\" y=\"" << f(y + 0.9) << "\" text-anchor=\"end\">"
        << Fixed(-y, 0) << "</text>\n";
  }
  const double mid_x = 0.5 * (gx0 + gx1), mid_y = 0.5 * (gy0 + gy1);
  out << "<text x=\"" << f(mid_x) << "\" y=\"" << f(gy1 + 7.5)
      << "\" text-anchor=\"middle\">u (mm)</text>\n"
      << "<text x=\"" << f(gx0 - 10.0) << "\" y=\"" << f(mid_y)
      << "\" text-anchor=\"middle\" transform=\"rotate(-90 " << f(gx0 - 10.0) << ' ' << f(mid_y)
      << ")\">v (mm)</text>\n";
  // Scale bar: 10 mm with end ticks.
  const double bar_y = gy1 + 13.0;
  out << "<text x=\"" << f(gx0 + kGrid + 2.0) << "\" y=\"" << f(bar_y + 0.9)
      << "\">10 mm</text>\n</g>\n"
      << "<g stroke=\"black\" stroke-width=\"0.4\">\n"
      << "<line x1=\"" << f(gx0) << "\" y1=\"" << f(bar_y) << "\" x2=\"" << f(gx0 + kGrid)
      << "\" y2=\"" << f(bar_y) << "\"/>\n"
      << "<line x1=\"" << f(gx0) << "\" y1=\"" << f(bar_y - 1.0) << "\" x2=\"" << f(gx0)
      << "\" y2=\"" << f(bar_y + 1.0) << "\"/>\n"
      << "<line x1=\"" << f(gx0 + kGrid) << "\" y1=\"" << f(bar_y - 1.0) << "\" x2=\""
      << f(gx0 + kGrid) << "\" y2=\"" << f(bar_y + 1.0) << "\"/>\n</g>\n";
  // The section.
  static constexpr const char* kColours[] = {"#c0392b", "#2471a3", "#229954", "#7d3c98", "#d68910"};
  for (std::size_t l = 0; l < page.size(); ++l) {
    out << "<path fill=\"none\" stroke=\"" << kColours[l % 5]
        << "\" stroke-width=\"0.25\" stroke-linejoin=\"round\" d=\"";
    for (std::size_t i = 0; i < page[l].size(); ++i) {
      out << (i == 0 ? "M" : " L") << f(page[l][i].x()) << ' ' << f(page[l][i].y());
    }
    if (polylines[l].closed) out << " Z";
    out << "\"/>\n";
  }
  out << "</svg>\n";
  out.flush();
  if (!out) FRINGE_THROW(IoError) << path.string() << ": cannot write section SVG";
}

}  // namespace fringe
