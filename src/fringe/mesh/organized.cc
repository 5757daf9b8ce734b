#include "fringe/mesh/organized.h"

#include "fringe/core/error.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <numeric>

namespace fringe {
namespace {

// How a 2×2 cell is cut. Corners: 0 = (r, c), 1 = (r, c+1), 2 = (r+1, c), 3 = (r+1, c+1).
// Every triangle below winds the same way in pixel space, so the whole mesh is consistently
// oriented; TriangulateOrganizedMap flips all of them at once when they face away from the
// viewpoint.
enum CellKind : std::uint8_t {
  kNoCell = 0,
  kMissing0 = 1,    // one triangle (1, 2, 3)
  kMissing1 = 2,    // one triangle (0, 2, 3)
  kMissing2 = 3,    // one triangle (0, 3, 1)
  kMissing3 = 4,    // one triangle (0, 2, 1)
  kDiagonal03 = 5,  // (0, 2, 3) and (0, 3, 1)
  kDiagonal12 = 6,  // (0, 2, 1) and (1, 2, 3)
};

struct Cell {
  std::uint8_t kind = kNoCell;
  std::uint8_t keep = 0;  // bit t: triangle t of the cell is kept
};

// The corners of triangle t (0 or 1) of a cell kind; returns false when it has no such one.
bool CellTriangle(std::uint8_t kind, int t, std::array<int, 3>* corners) {
  static constexpr std::array<std::array<std::array<int, 3>, 2>, 7> kTable = {{
      {{{-1, -1, -1}, {-1, -1, -1}}},
      {{{1, 2, 3}, {-1, -1, -1}}},
      {{{0, 2, 3}, {-1, -1, -1}}},
      {{{0, 3, 1}, {-1, -1, -1}}},
      {{{0, 2, 1}, {-1, -1, -1}}},
      {{{0, 2, 3}, {0, 3, 1}}},
      {{{0, 2, 1}, {1, 2, 3}}},
  }};
  *corners = kTable[kind][t];
  return (*corners)[0] >= 0;
}

bool CellUsesCorner(const Cell& cell, int corner) {
  for (int t = 0; t < 2; ++t) {
    std::array<int, 3> corners;
    if ((cell.keep >> t & 1) == 0 || !CellTriangle(cell.kind, t, &corners)) continue;
    if (corners[0] == corner || corners[1] == corner || corners[2] == corner) return true;
  }
  return false;
}

int KeptTriangles(const Cell& cell) { return (cell.keep & 1) + (cell.keep >> 1 & 1); }

Rgb8 TextureColor(const cv::Mat& texture, int r, int c) {
  switch (texture.type()) {
    case CV_8UC1: {
      const std::uint8_t g = texture.at<std::uint8_t>(r, c);
      return {g, g, g};
    }
    case CV_8UC3: {
      const cv::Vec3b bgr = texture.at<cv::Vec3b>(r, c);
      return {bgr[2], bgr[1], bgr[0]};
    }
    default: {
      const float g = texture.at<float>(r, c);
      const auto v = static_cast<std::uint8_t>(
          std::isfinite(g) ? std::lround(std::clamp(g, 0.0f, 255.0f)) : 0);
      return {v, v, v};
    }
  }
}

cv::Mat EightBitTexture(const cv::Mat& texture) {
  if (texture.empty() || texture.depth() == CV_8U) return texture.clone();
  cv::Mat grey;
  cv::Mat clean = texture.clone();
  cv::patchNaNs(clean, 0.0);
  clean.convertTo(grey, CV_8U);  // rounds and saturates to [0, 255]
  return grey;
}

}  // namespace

void CheckOrganizedMap(const OrganizedMap& map, std::string_view what) {
  if (!(!map.xyz.empty())) FRINGE_THROW(InvalidArgumentError) << what << ": empty XYZ map";
  if (!(map.xyz.type() == CV_32FC3))
    FRINGE_THROW(InvalidArgumentError)
        << what << ": the XYZ map must be 3-channel float32 (CV_32FC3), got type "
        << map.xyz.type();
  const cv::Size size = map.xyz.size();
  const auto check = [&](const cv::Mat& m, const char* name, std::initializer_list<int> types) {
    if (m.empty()) return;
    if (!(m.size() == size))
      FRINGE_THROW(InvalidArgumentError)
          << what << ": the " << name << " map is " << m.cols << "x" << m.rows << ", the XYZ map "
          << size.width << "x" << size.height;
    if (!(std::find(types.begin(), types.end(), m.type()) != types.end()))
      FRINGE_THROW(InvalidArgumentError)
          << what << ": the " << name << " map has OpenCV type " << m.type();
  };
  check(map.valid, "validity", {CV_8UC1});
  check(map.texture, "texture", {CV_8UC1, CV_8UC3, CV_32FC1});
  check(map.normals, "normal", {CV_32FC3});
  check(map.quality, "quality", {CV_32FC1});
}

cv::Mat UsablePixels(const OrganizedMap& map) {
  cv::Mat usable(map.xyz.size(), CV_8UC1);
  tbb::parallel_for(0, map.xyz.rows, [&](int r) {
    const auto* p = map.xyz.ptr<cv::Vec3f>(r);
    const std::uint8_t* v = map.valid.empty() ? nullptr : map.valid.ptr<std::uint8_t>(r);
    auto* out = usable.ptr<std::uint8_t>(r);
    for (int c = 0; c < map.xyz.cols; ++c) {
      out[c] = (v == nullptr || v[c] != 0) && std::isfinite(p[c][0]) && std::isfinite(p[c][1]) &&
               std::isfinite(p[c][2]);
    }
  });
  return usable;
}

bool OrganizedTriangulationOptions::IsValid(std::string* why) const {
  const auto fail = [&](const std::string& message) {
    if (why != nullptr) *why = message;
    return false;
  };
  if (!(max_edge_footprints > 1.0)) {
    return fail("max_edge_footprints must be > 1 (a cell's diagonal is 1.41 footprints), got " +
                std::to_string(max_edge_footprints));
  }
  if (!(max_obliquity_deg > 0.0 && max_obliquity_deg <= 90.0)) {
    return fail("max_obliquity_deg must be in (0, 90], got " + std::to_string(max_obliquity_deg));
  }
  if (!(max_depth_jump_mm >= 0.0) || !std::isfinite(max_depth_jump_mm)) {
    return fail("max_depth_jump_mm must be >= 0 (0 = off), got " +
                std::to_string(max_depth_jump_mm));
  }
  if (!view.viewpoint.allFinite() || !view.direction.allFinite()) {
    return fail("view: viewpoint and direction must be finite");
  }
  return true;
}

SurfaceMesh TriangulateOrganizedMap(const OrganizedMap& map,
                                    const OrganizedTriangulationOptions& options,
                                    OrganizedTriangulationSummary* summary) {
  const auto start = std::chrono::steady_clock::now();
  CheckOrganizedMap(map, "organized triangulation");
  std::string why;
  if (!(options.IsValid(&why)))
    FRINGE_THROW(InvalidArgumentError) << "organized triangulation: " << why;

  const int rows = map.xyz.rows;
  const int cols = map.xyz.cols;
  const cv::Mat usable = UsablePixels(map);
  const double max_edge2_factor = options.max_edge_footprints * options.max_edge_footprints;
  const float min_cos = static_cast<float>(std::cos(options.max_obliquity_deg * M_PI / 180.0));
  const bool test_obliquity = options.max_obliquity_deg < 90.0;
  const float max_jump = static_cast<float>(options.max_depth_jump_mm);
  const ViewModel view = options.view;

  // Pass 1: classify and test every cell (row r covers pixel rows r and r+1).
  const int cell_rows = std::max(rows - 1, 0);
  const int cell_cols = std::max(cols - 1, 0);
  std::vector<Cell> cells(static_cast<std::size_t>(cell_rows) * cell_cols);
  std::atomic<long> candidates{0}, rejected_edge{0}, rejected_obliquity{0}, rejected_jump{0},
      facing{0}, kept_total{0};
  tbb::parallel_for(
      tbb::blocked_range<int>(0, cell_rows, 8), [&](const tbb::blocked_range<int>& range) {
        long n_candidates = 0, n_edge = 0, n_oblique = 0, n_jump = 0, n_facing = 0, n_kept = 0;
        for (int r = range.begin(); r != range.end(); ++r) {
          const auto* p_top = map.xyz.ptr<cv::Vec3f>(r);
          const auto* p_bottom = map.xyz.ptr<cv::Vec3f>(r + 1);
          const auto* u_top = usable.ptr<std::uint8_t>(r);
          const auto* u_bottom = usable.ptr<std::uint8_t>(r + 1);
          Cell* cell_row = cells.data() + static_cast<std::size_t>(r) * cell_cols;
          for (int c = 0; c < cell_cols; ++c) {
            const std::array<bool, 4> ok = {
                u_top[c] != 0, u_top[c + 1] != 0, u_bottom[c] != 0, u_bottom[c + 1] != 0};
            const int count = ok[0] + ok[1] + ok[2] + ok[3];
            if (count < 3) continue;
            const std::array<Eigen::Vector3f, 4> p = {
                Eigen::Vector3f(p_top[c][0], p_top[c][1], p_top[c][2]),
                Eigen::Vector3f(p_top[c + 1][0], p_top[c + 1][1], p_top[c + 1][2]),
                Eigen::Vector3f(p_bottom[c][0], p_bottom[c][1], p_bottom[c][2]),
                Eigen::Vector3f(p_bottom[c + 1][0], p_bottom[c + 1][1], p_bottom[c + 1][2])};
            Cell& cell = cell_row[c];
            if (count == 3) {
              cell.kind = static_cast<std::uint8_t>(kMissing0 + (!ok[0]   ? 0
                                                                 : !ok[1] ? 1
                                                                 : !ok[2] ? 2
                                                                          : 3));
            } else {
              cell.kind = (p[0] - p[3]).squaredNorm() <= (p[1] - p[2]).squaredNorm() ? kDiagonal03
                                                                                     : kDiagonal12;
            }
            // The cell's footprint: the smallest spacing across the ray of its grid edges.
            float footprint2 = std::numeric_limits<float>::infinity();
            static constexpr std::array<std::array<int, 2>, 4> kGridEdges = {
                {{0, 1}, {2, 3}, {0, 2}, {1, 3}}};
            for (const auto& e : kGridEdges) {
              if (!ok[e[0]] || !ok[e[1]]) continue;
              const Eigen::Vector3f d = p[e[1]] - p[e[0]];
              const Eigen::Vector3f ray = view.RayTo(0.5f * (p[e[0]] + p[e[1]]));
              footprint2 = std::min(footprint2, (d - d.dot(ray) * ray).squaredNorm());
            }
            const float max_edge2 = static_cast<float>(max_edge2_factor) * footprint2;
            for (int t = 0; t < 2; ++t) {
              std::array<int, 3> k;
              if (!CellTriangle(cell.kind, t, &k)) continue;
              ++n_candidates;
              const Eigen::Vector3f& a = p[k[0]];
              const Eigen::Vector3f& b = p[k[1]];
              const Eigen::Vector3f& q = p[k[2]];
              if ((b - a).squaredNorm() > max_edge2 || (q - b).squaredNorm() > max_edge2 ||
                  (a - q).squaredNorm() > max_edge2) {
                ++n_edge;
                continue;
              }
              const Eigen::Vector3f normal = (b - a).cross(q - a);
              const Eigen::Vector3f centroid = (a + b + q) / 3.0f;
              const Eigen::Vector3f ray = view.RayTo(centroid);
              const float along = normal.dot(ray);
              if (test_obliquity && std::abs(along) < min_cos * normal.norm()) {
                ++n_oblique;
                continue;
              }
              if (max_jump > 0.0f) {
                const Eigen::Vector3f origin =
                    view.direction.squaredNorm() > 0.0f ? Eigen::Vector3f::Zero() : view.viewpoint;
                const float da = (a - origin).dot(ray);
                const float db = (b - origin).dot(ray);
                const float dq = (q - origin).dot(ray);
                if (std::max({da, db, dq}) - std::min({da, db, dq}) > max_jump) {
                  ++n_jump;
                  continue;
                }
              }
              cell.keep |= static_cast<std::uint8_t>(1 << t);
              ++n_kept;
              n_facing += along < 0.0f;
            }
          }
        }
        candidates += n_candidates;
        rejected_edge += n_edge;
        rejected_obliquity += n_oblique;
        rejected_jump += n_jump;
        facing += n_facing;
        kept_total += n_kept;
      });
  // Pixel-space winding faces the viewpoint for most triangles, or it is flipped for all.
  const bool flip = 2 * facing.load() < kept_total.load();

  // Pass 2: which pixels become vertices, counted per row.
  cv::Mat index(rows, cols, CV_32SC1, cv::Scalar(-1));
  std::vector<long> row_vertices(static_cast<std::size_t>(rows) + 1, 0);
  std::vector<long> row_triangles(static_cast<std::size_t>(cell_rows) + 1, 0);
  const auto cell_at = [&](int r, int c) -> const Cell& {
    return cells[static_cast<std::size_t>(r) * cell_cols + c];
  };
  tbb::parallel_for(0, rows, [&](int r) {
    const auto* u = usable.ptr<std::uint8_t>(r);
    auto* idx = index.ptr<int>(r);
    long count = 0;
    for (int c = 0; c < cols; ++c) {
      if (u[c] == 0) continue;
      bool used = options.keep_isolated_vertices;
      if (!used && r > 0 && c > 0) used = CellUsesCorner(cell_at(r - 1, c - 1), 3);
      if (!used && r > 0 && c < cell_cols) used = CellUsesCorner(cell_at(r - 1, c), 2);
      if (!used && r < cell_rows && c > 0) used = CellUsesCorner(cell_at(r, c - 1), 1);
      if (!used && r < cell_rows && c < cell_cols) used = CellUsesCorner(cell_at(r, c), 0);
      if (used) {
        idx[c] = 0;  // marked; numbered in pass 3
        ++count;
      }
    }
    row_vertices[static_cast<std::size_t>(r) + 1] = count;
    if (r < cell_rows) {
      long triangles = 0;
      for (int c = 0; c < cell_cols; ++c) triangles += KeptTriangles(cell_at(r, c));
      row_triangles[static_cast<std::size_t>(r) + 1] = triangles;
    }
  });
  std::partial_sum(row_vertices.begin(), row_vertices.end(), row_vertices.begin());
  std::partial_sum(row_triangles.begin(), row_triangles.end(), row_triangles.begin());

  // Pass 3: vertices and their attributes.
  SurfaceMesh mesh;
  const std::size_t n = static_cast<std::size_t>(row_vertices.back());
  const bool has_texture = !map.texture.empty();
  const bool has_quality = !map.quality.empty();
  const bool has_map_normals = options.normals && !map.normals.empty();
  mesh.vertices.resize(n);
  mesh.pixels.resize(n);
  if (has_texture) {
    mesh.colors.resize(n);
    mesh.uvs.resize(n);
    mesh.texture = EightBitTexture(map.texture);
  }
  if (has_quality) mesh.quality.resize(n);
  if (has_map_normals) mesh.normals.resize(n);
  std::atomic<bool> normals_finite{true};
  tbb::parallel_for(0, rows, [&](int r) {
    auto* idx = index.ptr<int>(r);
    const auto* p = map.xyz.ptr<cv::Vec3f>(r);
    long next = row_vertices[static_cast<std::size_t>(r)];
    for (int c = 0; c < cols; ++c) {
      if (idx[c] < 0) continue;
      const auto v = static_cast<std::size_t>(next);
      idx[c] = static_cast<int>(next++);
      mesh.vertices[v] = Eigen::Vector3f(p[c][0], p[c][1], p[c][2]);
      mesh.pixels[v] = Eigen::Vector2i(c, r);
      if (has_texture) {
        mesh.colors[v] = TextureColor(map.texture, r, c);
        mesh.uvs[v] = Eigen::Vector2f((static_cast<float>(c) + 0.5f) / static_cast<float>(cols),
                                      (static_cast<float>(r) + 0.5f) / static_cast<float>(rows));
      }
      if (has_quality) mesh.quality[v] = map.quality.at<float>(r, c);
      if (has_map_normals) {
        const cv::Vec3f nv = map.normals.at<cv::Vec3f>(r, c);
        mesh.normals[v] = Eigen::Vector3f(nv[0], nv[1], nv[2]);
        if (!mesh.normals[v].allFinite()) normals_finite = false;
      }
    }
  });

  // Pass 4: triangles.
  mesh.triangles.resize(static_cast<std::size_t>(row_triangles.back()));
  tbb::parallel_for(0, cell_rows, [&](int r) {
    const int* top = index.ptr<int>(r);
    const int* bottom = index.ptr<int>(r + 1);
    std::size_t next = static_cast<std::size_t>(row_triangles[static_cast<std::size_t>(r)]);
    for (int c = 0; c < cell_cols; ++c) {
      const Cell& cell = cell_at(r, c);
      if (cell.keep == 0) continue;
      const std::array<int, 4> corner = {top[c], top[c + 1], bottom[c], bottom[c + 1]};
      for (int t = 0; t < 2; ++t) {
        std::array<int, 3> k;
        if ((cell.keep >> t & 1) == 0 || !CellTriangle(cell.kind, t, &k)) continue;
        mesh.triangles[next++] = flip ? Eigen::Vector3i(corner[k[0]], corner[k[2]], corner[k[1]])
                                      : Eigen::Vector3i(corner[k[0]], corner[k[1]], corner[k[2]]);
      }
    }
  });
  if (options.normals && mesh.HasTriangles() && (!has_map_normals || !normals_finite)) {
    ComputeVertexNormals(&mesh);
  }

  if (summary != nullptr) {
    summary->usable_pixels = static_cast<long>(cv::countNonZero(usable));
    summary->candidate_triangles = candidates;
    summary->triangles = static_cast<long>(mesh.triangles.size());
    summary->rejected_edge = rejected_edge;
    summary->rejected_obliquity = rejected_obliquity;
    summary->rejected_depth_jump = rejected_jump;
    summary->time_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  }
  return mesh;
}

SurfaceMesh OrganizedMapToCloud(const OrganizedMap& map) {
  OrganizedTriangulationOptions options;
  options.keep_isolated_vertices = true;
  options.normals = true;
  // Every usable pixel is a vertex; the triangles only serve the normals.
  SurfaceMesh mesh = TriangulateOrganizedMap(map, options);
  mesh.triangles.clear();
  return mesh;
}

}  // namespace fringe
