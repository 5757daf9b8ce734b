#include "fringe/mesh/organized.h"

#include "fringe/core/error.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <memory>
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
  std::uint8_t keep = 0;     // bit t: triangle t of the cell is kept
  std::uint8_t corners = 0;  // bit i: corner i is a vertex of a kept triangle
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

struct FullCellCounts {
  long candidates = 0, edge = 0, oblique = 0, kept = 0, facing = 0;
};

// The cells of one row whose four pixels are usable: the same tests as the general loop of
// TriangulateOrganizedMap (footprint from the four grid edges across the ray of pixel 0,
// split along the shorter diagonal, edge and obliquity tests), written without branches on
// the data so that the compiler can run it across several cells at once. top / bottom: the
// two pixel rows as x, y, z floats.
FullCellCounts ClassifyFullCells(const float* top,
                                 const float* bottom,
                                 const std::uint8_t* u_top,
                                 const std::uint8_t* u_bottom,
                                 int cell_cols,
                                 float max_edge2_factor,
                                 float min_cos2,
                                 bool test_obliquity,
                                 bool parallel,
                                 const Eigen::Vector3f& view_direction,
                                 const Eigen::Vector3f& viewpoint,
                                 Cell* cells) {
  long candidates = 0, edge = 0, oblique = 0, kept = 0, facing = 0;
  const float cos2 = test_obliquity ? min_cos2 : -1.0f;
  const float perspective = parallel ? 0.0f : 1.0f;
  const float direction_x = parallel ? view_direction.x() : 0.0f;
  const float direction_y = parallel ? view_direction.y() : 0.0f;
  const float direction_z = parallel ? view_direction.z() : 0.0f;
  for (int c = 0; c < cell_cols; ++c) {
    const bool full = (u_top[c] & u_top[c + 1] & u_bottom[c] & u_bottom[c + 1]) != 0;
    const float* p0 = top + 3 * c;
    const float* p1 = top + 3 * (c + 1);
    const float* p2 = bottom + 3 * c;
    const float* p3 = bottom + 3 * (c + 1);
    // Edge vectors: 01, 23, 02, 13 (grid), 03, 12 (diagonals, from 0 and from 1).
    const float e01x = p1[0] - p0[0], e01y = p1[1] - p0[1], e01z = p1[2] - p0[2];
    const float e23x = p3[0] - p2[0], e23y = p3[1] - p2[1], e23z = p3[2] - p2[2];
    const float e02x = p2[0] - p0[0], e02y = p2[1] - p0[1], e02z = p2[2] - p0[2];
    const float e13x = p3[0] - p1[0], e13y = p3[1] - p1[1], e13z = p3[2] - p1[2];
    const float e03x = p3[0] - p0[0], e03y = p3[1] - p0[1], e03z = p3[2] - p0[2];
    const float e12x = p2[0] - p1[0], e12y = p2[1] - p1[1], e12z = p2[2] - p1[2];
    // The ray: a blend, not a branch (`perspective` is 1 or 0 for the whole loop).
    const float rx = perspective * (p0[0] - viewpoint.x()) + direction_x;
    const float ry = perspective * (p0[1] - viewpoint.y()) + direction_y;
    const float rz = perspective * (p0[2] - viewpoint.z()) + direction_z;
    const float inv_r2 = 1.0f / (rx * rx + ry * ry + rz * rz);
    const float l01 = e01x * e01x + e01y * e01y + e01z * e01z;
    const float l23 = e23x * e23x + e23y * e23y + e23z * e23z;
    const float l02 = e02x * e02x + e02y * e02y + e02z * e02z;
    const float l13 = e13x * e13x + e13y * e13y + e13z * e13z;
    const float l03 = e03x * e03x + e03y * e03y + e03z * e03z;
    const float l12 = e12x * e12x + e12y * e12y + e12z * e12z;
    const float a01 = e01x * rx + e01y * ry + e01z * rz;
    const float a23 = e23x * rx + e23y * ry + e23z * rz;
    const float a02 = e02x * rx + e02y * ry + e02z * rz;
    const float a13 = e13x * rx + e13y * ry + e13z * rz;
    const float footprint2 = std::min(std::min(l01 - a01 * a01 * inv_r2, l23 - a23 * a23 * inv_r2),
                                      std::min(l02 - a02 * a02 * inv_r2, l13 - a13 * a13 * inv_r2));
    const float max_edge2 = max_edge2_factor * footprint2;
    const bool diagonal03 = l03 <= l12;
    // Triangle 0: (0, 2, 3) or (0, 2, 1); triangle 1: (0, 3, 1) or (1, 2, 3).
    const float t0_edge =
        diagonal03 ? std::max(std::max(l02, l23), l03) : std::max(std::max(l02, l12), l01);
    const float t1_edge =
        diagonal03 ? std::max(std::max(l03, l13), l01) : std::max(std::max(l12, l23), l13);
    // Normals: (b − a) × (c − a). T0: 02 × 03 or 02 × 01; T1: 03 × 01 or 12 × 13.
    const float t0bx = e02x, t0by = e02y, t0bz = e02z;
    const float t0cx = diagonal03 ? e03x : e01x, t0cy = diagonal03 ? e03y : e01y,
                t0cz = diagonal03 ? e03z : e01z;
    const float t1bx = diagonal03 ? e03x : e12x, t1by = diagonal03 ? e03y : e12y,
                t1bz = diagonal03 ? e03z : e12z;
    const float t1cx = diagonal03 ? e01x : e13x, t1cy = diagonal03 ? e01y : e13y,
                t1cz = diagonal03 ? e01z : e13z;
    const float n0x = t0by * t0cz - t0bz * t0cy, n0y = t0bz * t0cx - t0bx * t0cz,
                n0z = t0bx * t0cy - t0by * t0cx;
    const float n1x = t1by * t1cz - t1bz * t1cy, n1y = t1bz * t1cx - t1bx * t1cz,
                n1z = t1bx * t1cy - t1by * t1cx;
    const float along0 = n0x * rx + n0y * ry + n0z * rz;
    const float along1 = n1x * rx + n1y * ry + n1z * rz;
    const float norm0 = n0x * n0x + n0y * n0y + n0z * n0z;
    const float norm1 = n1x * n1x + n1y * n1y + n1z * n1z;
    // Bitwise & on the tests (no short-circuit: no branches).
    const int f = full ? 1 : 0;
    const int edge0 = t0_edge > max_edge2 ? 1 : 0, edge1 = t1_edge > max_edge2 ? 1 : 0;
    const int oblique0 = (1 - edge0) & (along0 * along0 * inv_r2 < cos2 * norm0 ? 1 : 0);
    const int oblique1 = (1 - edge1) & (along1 * along1 * inv_r2 < cos2 * norm1 ? 1 : 0);
    const int keep0 = f & (1 - edge0) & (1 - oblique0);
    const int keep1 = f & (1 - edge1) & (1 - oblique1);
    // Corners of the kept triangles: T0 = {0, 2, 3} or {0, 2, 1}; T1 = {0, 3, 1} or {1, 2, 3}.
    const int corners0 = diagonal03 ? 0b1101 : 0b0111;
    const int corners1 = diagonal03 ? 0b1011 : 0b1110;
    const int keep = keep0 | (keep1 << 1);
    // Unconditional stores (cells start zeroed, and the general loop fills the others).
    cells[c].kind = static_cast<std::uint8_t>(f * (diagonal03 ? kDiagonal03 : kDiagonal12));
    cells[c].keep = static_cast<std::uint8_t>(keep);
    cells[c].corners = static_cast<std::uint8_t>((keep0 * corners0) | (keep1 * corners1));
    candidates += 2 * f;
    edge += f * (edge0 + edge1);
    oblique += f * (oblique0 + oblique1);
    kept += keep0 + keep1;
    facing += (keep0 & (along0 < 0.0f ? 1 : 0)) + (keep1 & (along1 < 0.0f ? 1 : 0));
  }
  return {candidates, edge, oblique, kept, facing};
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
  cv::Mat usable;
  UsablePixels(map, &usable);
  return usable;
}

void UsablePixels(const OrganizedMap& map, cv::Mat* out) {
  out->create(map.xyz.size(), CV_8UC1);
  cv::Mat& usable = *out;
  tbb::parallel_for(0, map.xyz.rows, [&](int r) {
    const auto* p = map.xyz.ptr<cv::Vec3f>(r);
    const std::uint8_t* v = map.valid.empty() ? nullptr : map.valid.ptr<std::uint8_t>(r);
    auto* out = usable.ptr<std::uint8_t>(r);
    for (int c = 0; c < map.xyz.cols; ++c) {
      out[c] = (v == nullptr || v[c] != 0) && std::isfinite(p[c][0]) && std::isfinite(p[c][1]) &&
               std::isfinite(p[c][2]);
    }
  });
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

struct OrganizedTriangulationWorkspace::Buffers {
  std::vector<Cell> cells;
  cv::Mat usable;
  cv::Mat index;
  std::vector<long> row_vertices;
  std::vector<long> row_triangles;
};

OrganizedTriangulationWorkspace::OrganizedTriangulationWorkspace()
    : buffers_(std::make_unique<Buffers>()) {}
OrganizedTriangulationWorkspace::~OrganizedTriangulationWorkspace() = default;

SurfaceMesh TriangulateOrganizedMap(const OrganizedMap& map,
                                    const OrganizedTriangulationOptions& options,
                                    OrganizedTriangulationSummary* summary) {
  SurfaceMesh mesh;
  OrganizedTriangulationWorkspace workspace;
  TriangulateOrganizedMap(map, options, &mesh, &workspace, summary);
  return mesh;
}

void TriangulateOrganizedMap(const OrganizedMap& map,
                             const OrganizedTriangulationOptions& options,
                             SurfaceMesh* mesh_out,
                             OrganizedTriangulationWorkspace* workspace,
                             OrganizedTriangulationSummary* summary) {
  FRINGE_CHECK(mesh_out != nullptr && workspace != nullptr) << "TriangulateOrganizedMap: outputs";
  OrganizedTriangulationWorkspace::Buffers& buffers = *workspace->buffers_;
  SurfaceMesh& mesh = *mesh_out;
  const auto start = std::chrono::steady_clock::now();
  CheckOrganizedMap(map, "organized triangulation");
  std::string why;
  if (!(options.IsValid(&why)))
    FRINGE_THROW(InvalidArgumentError) << "organized triangulation: " << why;

  const int rows = map.xyz.rows;
  const int cols = map.xyz.cols;
  UsablePixels(map, &buffers.usable);
  const cv::Mat& usable = buffers.usable;
  const double max_edge2_factor = options.max_edge_footprints * options.max_edge_footprints;
  const double cos_max = std::cos(options.max_obliquity_deg * M_PI / 180.0);
  const float min_cos2 = static_cast<float>(cos_max * cos_max);
  const bool test_obliquity = options.max_obliquity_deg < 90.0;
  const float max_jump = static_cast<float>(options.max_depth_jump_mm);
  const bool parallel = options.view.direction.squaredNorm() > 0.0f;
  const Eigen::Vector3f view_direction = options.view.direction;
  const Eigen::Vector3f viewpoint = options.view.viewpoint;

  // Pass 1: classify and test every cell (row r covers pixel rows r and r+1).
  const int cell_rows = std::max(rows - 1, 0);
  const int cell_cols = std::max(cols - 1, 0);
  std::vector<Cell>& cells = buffers.cells;
  const bool gather_normals = options.normals && map.normals.empty();
  // Cells with four usable pixels (nearly all) take the branch-free row loop; the depth-jump
  // test, when on, and cells with three usable pixels take the general one below.
  const bool fast = max_jump == 0.0f;
  // The fast loop writes every cell of its rows; otherwise the general loop needs them zeroed.
  if (fast) {
    cells.resize(static_cast<std::size_t>(cell_rows) * cell_cols);
  } else {
    cells.assign(static_cast<std::size_t>(cell_rows) * cell_cols, Cell{});
  }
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
          if (fast) {
            const FullCellCounts counts =
                ClassifyFullCells(reinterpret_cast<const float*>(p_top),
                                  reinterpret_cast<const float*>(p_bottom),
                                  u_top,
                                  u_bottom,
                                  cell_cols,
                                  static_cast<float>(max_edge2_factor),
                                  min_cos2,
                                  test_obliquity,
                                  parallel,
                                  view_direction,
                                  viewpoint,
                                  cell_row);
            n_candidates += counts.candidates;
            n_edge += counts.edge;
            n_oblique += counts.oblique;
            n_kept += counts.kept;
            n_facing += counts.facing;
          }
          for (int c = 0; c < cell_cols; ++c) {
            const std::array<bool, 4> ok = {
                u_top[c] != 0, u_top[c + 1] != 0, u_bottom[c] != 0, u_bottom[c + 1] != 0};
            const int count = ok[0] + ok[1] + ok[2] + ok[3];
            if (count < 3 || (fast && count == 4)) continue;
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
            // The cell's footprint: the smallest spacing across the ray of its grid edges,
            // |d|² − (d·r)²/|r|², with r the (unnormalised) ray to one usable corner for all
            // four (the rays of a cell's pixels are a pixel angle apart: negligible here).
            const int first = ok[0] ? 0 : 1;
            const Eigen::Vector3f cell_ray =
                parallel ? view_direction : Eigen::Vector3f(p[first] - viewpoint);
            const float inv_ray2 = 1.0f / cell_ray.squaredNorm();
            float footprint2 = std::numeric_limits<float>::infinity();
            static constexpr std::array<std::array<int, 2>, 4> kGridEdges = {
                {{0, 1}, {2, 3}, {0, 2}, {1, 3}}};
            for (const auto& e : kGridEdges) {
              if (!ok[e[0]] || !ok[e[1]]) continue;
              const Eigen::Vector3f d = p[e[1]] - p[e[0]];
              const float along = d.dot(cell_ray);
              footprint2 = std::min(footprint2, d.squaredNorm() - along * along * inv_ray2);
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
              // cos² of the angle to the cell's ray, without roots.
              const Eigen::Vector3f& ray = cell_ray;
              const float along = normal.dot(ray);
              if (test_obliquity && along * along * inv_ray2 < min_cos2 * normal.squaredNorm()) {
                ++n_oblique;
                continue;
              }
              if (max_jump > 0.0f) {
                const Eigen::Vector3f unit = ray.normalized();
                const Eigen::Vector3f origin = parallel ? Eigen::Vector3f::Zero() : viewpoint;
                const float da = (a - origin).dot(unit);
                const float db = (b - origin).dot(unit);
                const float dq = (q - origin).dot(unit);
                if (std::max({da, db, dq}) - std::min({da, db, dq}) > max_jump) {
                  ++n_jump;
                  continue;
                }
              }
              cell.keep |= static_cast<std::uint8_t>(1 << t);
              cell.corners |= static_cast<std::uint8_t>(1 << k[0] | 1 << k[1] | 1 << k[2]);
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
  buffers.index.create(rows, cols, CV_32SC1);  // every entry written by pass 2
  cv::Mat& index = buffers.index;
  std::vector<long>& row_vertices = buffers.row_vertices;
  std::vector<long>& row_triangles = buffers.row_triangles;
  row_vertices.assign(static_cast<std::size_t>(rows) + 1, 0);
  row_triangles.assign(static_cast<std::size_t>(cell_rows) + 1, 0);
  const auto cell_at = [&](int r, int c) -> const Cell& {
    return cells[static_cast<std::size_t>(r) * cell_cols + c];
  };
  // A pixel is a vertex when a kept triangle of one of its (up to) four cells uses it: the
  // corner bits of the cells above-left, above, left and here, rows missing at the border
  // read as an all-zero row. Branch-free over the interior columns.
  const std::vector<Cell> no_cells(static_cast<std::size_t>(std::max(cell_cols, 1)));
  const std::uint8_t isolated = options.keep_isolated_vertices ? 1 : 0;
  tbb::parallel_for(0, rows, [&](int r) {
    const auto* u = usable.ptr<std::uint8_t>(r);
    auto* idx = index.ptr<int>(r);
    const Cell* above =
        r > 0 ? &cells[static_cast<std::size_t>(r - 1) * cell_cols] : no_cells.data();
    const Cell* here =
        r < cell_rows ? &cells[static_cast<std::size_t>(r) * cell_cols] : no_cells.data();
    const auto used_at = [&](int c) -> int {
      int bits = 0;
      if (c > 0) bits |= (above[c - 1].corners >> 3) | (here[c - 1].corners >> 1);
      if (c < cell_cols) bits |= (above[c].corners >> 2) | here[c].corners;
      return (bits & 1) | isolated;
    };
    long count = 0;
    if (cols > 0) {
      const int first = u[0] != 0 ? used_at(0) : 0;
      idx[0] = first - 1;  // 0 = marked (numbered in pass 3), -1 = not a vertex
      count += first;
    }
    for (int c = 1; c < cell_cols; ++c) {
      const int bits = (above[c - 1].corners >> 3) | (here[c - 1].corners >> 1) |
                       (above[c].corners >> 2) | here[c].corners;
      const int used = u[c] != 0 ? ((bits & 1) | isolated) : 0;
      idx[c] = used - 1;
      count += used;
    }
    if (cols > 1) {
      const int last = u[cols - 1] != 0 ? used_at(cols - 1) : 0;
      idx[cols - 1] = last - 1;
      count += last;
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
  const std::size_t n = static_cast<std::size_t>(row_vertices.back());
  const bool has_texture = !map.texture.empty();
  const bool has_quality = !map.quality.empty();
  const bool has_map_normals = options.normals && !map.normals.empty();
  // resize keeps the capacity of a reused mesh: no new pages for a stream of frames.
  mesh.vertices.resize(n);
  mesh.pixels.resize(n);
  mesh.colors.clear();
  mesh.uvs.clear();
  mesh.quality.clear();
  mesh.normals.clear();
  mesh.texture.release();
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

  // Pass 4: triangles, and (when the mesh makes its own normals) each triangle's
  // (b − a) × (c − a) added to its corners: area-weighted vertex normals as
  // ComputeVertexNormals gives. Cell row r touches pixel rows r and r + 1 only, so the even
  // cell rows run in parallel, then the odd ones: no two threads add to one vertex.
  mesh.triangles.resize(static_cast<std::size_t>(row_triangles.back()));
  const bool own_normals = gather_normals && row_triangles.back() > 0;
  if (own_normals) mesh.normals.assign(n, Eigen::Vector3f::Zero());
  for (int parity = 0; parity < 2; ++parity) {
    tbb::parallel_for(0, (cell_rows - parity + 1) / 2, [&](int half) {
      const int r = 2 * half + parity;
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
          const Eigen::Vector3i tri(corner[k[0]], corner[k[1]], corner[k[2]]);
          mesh.triangles[next++] = flip ? Eigen::Vector3i(tri(0), tri(2), tri(1)) : tri;
          if (!own_normals) continue;
          const Eigen::Vector3f& a = mesh.vertices[static_cast<std::size_t>(tri(0))];
          const Eigen::Vector3f normal =
              (mesh.vertices[static_cast<std::size_t>(tri(1))] - a)
                  .cross(mesh.vertices[static_cast<std::size_t>(tri(2))] - a);
          for (int i = 0; i < 3; ++i) mesh.normals[static_cast<std::size_t>(tri(i))] += normal;
        }
      }
    });
  }
  if (options.normals && mesh.HasTriangles() && has_map_normals && !normals_finite) {
    ComputeVertexNormals(&mesh);  // the map's normals have holes: all from the triangles
  } else if (own_normals) {
    const float sign = flip ? -1.0f : 1.0f;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 8192),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        for (std::size_t v = range.begin(); v != range.end(); ++v) {
                          const float length = mesh.normals[v].norm();
                          mesh.normals[v] = length > 0.0f
                                                ? Eigen::Vector3f(sign * mesh.normals[v] / length)
                                                : Eigen::Vector3f::Zero();
                        }
                      });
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
