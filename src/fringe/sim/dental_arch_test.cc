#include "fringe/sim/dental_arch.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/sim/scene.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <unordered_map>

namespace fringe {
namespace {

using testing::ErrorMessage;

// Most laws do not depend on the mesh density: they run on arches at 0.15 mm (≈ 4× fewer
// triangles than the default) to keep the suite fast.
constexpr double kTestResolutionMm = 0.15;

DentalArchOptions Options(Jaw jaw, double resolution = kTestResolutionMm) {
  DentalArchOptions o;
  o.jaw = jaw;
  o.resolution_mm = resolution;
  return o;
}

DentalArchOptions Exact(Jaw jaw, double resolution = kTestResolutionMm) {
  DentalArchOptions o = Options(jaw, resolution);
  o.size_variation = 0.0;
  o.position_variation_mm = 0.0;
  o.rotation_variation_deg = 0.0;
  return o;
}

const DentalArch& Arch(Jaw jaw) {
  static const DentalArch upper = MakeDentalArch(Options(Jaw::kUpper));
  static const DentalArch lower = MakeDentalArch(Options(Jaw::kLower));
  return jaw == Jaw::kUpper ? upper : lower;
}

const DentalArch& ExactArch(Jaw jaw) {
  static const DentalArch upper = MakeDentalArch(Exact(Jaw::kUpper));
  static const DentalArch lower = MakeDentalArch(Exact(Jaw::kLower));
  return jaw == Jaw::kUpper ? upper : lower;
}

int Position(int fdi) { return fdi % 10; }

std::vector<Eigen::Vector3d> InToothFrame(const DentalTooth& tooth) {
  const Eigen::Isometry3d tooth_from_jaw = tooth.jaw_from_tooth.inverse();
  std::vector<Eigen::Vector3d> out;
  for (const Eigen::Vector3f& v : tooth.mesh.vertices)
    out.push_back(tooth_from_jaw * v.cast<double>());
  return out;
}

// The closest point of triangle abc to p (Ericson, Real-Time Collision Detection 5.1.5).
Eigen::Vector3d ClosestOnTriangle(const Eigen::Vector3d& p,
                                  const Eigen::Vector3d& a,
                                  const Eigen::Vector3d& b,
                                  const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + d1 / (d1 - d3) * ab;
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + d2 / (d2 - d6) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
  }
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

// Triangles of a mesh bucketed on a uniform grid (cell `cell` mm) by their bounding boxes.
class TriangleGrid {
 public:
  TriangleGrid(const TriangleMesh& mesh, double cell) : mesh_(mesh), cell_(cell) {
    for (size_t t = 0; t < mesh.triangles.size(); ++t) {
      Eigen::AlignedBox3d box;
      for (int k = 0; k < 3; ++k) box.extend(mesh.vertices[mesh.triangles[t][k]].cast<double>());
      const Eigen::Vector3i lo = Cell(box.min()), hi = Cell(box.max());
      for (int i = lo.x(); i <= hi.x(); ++i)
        for (int j = lo.y(); j <= hi.y(); ++j)
          for (int k = lo.z(); k <= hi.z(); ++k)
            cells_[Key(i, j, k)].push_back(static_cast<int>(t));
    }
  }
  // Signed distance from p to the mesh (negative inside, sign from the nearest triangle's
  // normal), or +inf when no triangle lies within one cell of p.
  double SignedDistance(const Eigen::Vector3d& p) const {
    const Eigen::Vector3i c = Cell(p);
    double best = std::numeric_limits<double>::infinity(), sign = 1.0;
    for (int i = c.x() - 1; i <= c.x() + 1; ++i)
      for (int j = c.y() - 1; j <= c.y() + 1; ++j)
        for (int k = c.z() - 1; k <= c.z() + 1; ++k) {
          const auto it = cells_.find(Key(i, j, k));
          if (it == cells_.end()) continue;
          for (int t : it->second) {
            const Eigen::Vector3d a = V(t, 0), b = V(t, 1), cc = V(t, 2);
            const Eigen::Vector3d q = ClosestOnTriangle(p, a, b, cc);
            const double d = (p - q).norm();
            if (d < best) {
              best = d;
              sign = (p - q).dot((b - a).cross(cc - a)) < 0.0 ? -1.0 : 1.0;
            }
          }
        }
    return sign * best;
  }

 private:
  Eigen::Vector3d V(int t, int k) const {
    return mesh_.vertices[mesh_.triangles[t][k]].cast<double>();
  }
  Eigen::Vector3i Cell(const Eigen::Vector3d& p) const {
    return (p / cell_).array().floor().cast<int>();
  }
  static int64_t Key(int i, int j, int k) {
    return (static_cast<int64_t>(i + 100000) * 200000 + (j + 100000)) * 200000 + (k + 100000);
  }
  const TriangleMesh& mesh_;
  double cell_;
  std::unordered_map<int64_t, std::vector<int>> cells_;
};

// The smallest signed distance between two meshes near their contact: over the vertices of
// each within a cell of the other.
double ContactGap(const TriangleMesh& a, const TriangleMesh& b) {
  constexpr double kCell = 0.5;
  const TriangleGrid grid_a(a, kCell), grid_b(b, kCell);
  double gap = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3f& v : a.vertices)
    gap = std::min(gap, grid_b.SignedDistance(v.cast<double>()));
  for (const Eigen::Vector3f& v : b.vertices)
    gap = std::min(gap, grid_a.SignedDistance(v.cast<double>()));
  return gap;
}

// Vertical ray casting: the highest (or lowest) z of `meshes` over (x, y), NaN when none.
class HeightField {
 public:
  HeightField(const std::vector<TriangleMesh>& meshes, bool highest) : highest_(highest) {
    for (const TriangleMesh& m : meshes) {
      for (const Eigen::Vector3i& t : m.triangles) {
        Tri tri;
        for (int k = 0; k < 3; ++k) tri.v[k] = m.vertices[t[k]].cast<double>();
        const int id = static_cast<int>(tris_.size());
        tris_.push_back(tri);
        Eigen::AlignedBox2d box;
        for (int k = 0; k < 3; ++k) box.extend(tri.v[k].head<2>());
        for (int i = Cell(box.min().x()); i <= Cell(box.max().x()); ++i)
          for (int j = Cell(box.min().y()); j <= Cell(box.max().y()); ++j)
            cells_[Key(i, j)].push_back(id);
      }
    }
  }
  double At(double x, double y) const {
    const auto it = cells_.find(Key(Cell(x), Cell(y)));
    double best = std::numeric_limits<double>::quiet_NaN();
    if (it == cells_.end()) return best;
    for (int id : it->second) {
      const Tri& t = tris_[id];
      const Eigen::Vector3d &a = t.v[0], &b = t.v[1], &c = t.v[2];
      const double det = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
      if (std::abs(det) < 1e-14) continue;
      const double l1 = ((x - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (y - a.y())) / det;
      const double l2 = ((b.x() - a.x()) * (y - a.y()) - (x - a.x()) * (b.y() - a.y())) / det;
      if (l1 < 0 || l2 < 0 || l1 + l2 > 1) continue;
      const double z = a.z() + l1 * (b.z() - a.z()) + l2 * (c.z() - a.z());
      if (std::isnan(best) || (highest_ ? z > best : z < best)) best = z;
    }
    return best;
  }

 private:
  struct Tri {
    Eigen::Vector3d v[3];
  };
  static int Cell(double x) { return static_cast<int>(std::floor(x / 0.5)); }
  static int64_t Key(int i, int j) {
    return static_cast<int64_t>(i + 100000) * 200000 + (j + 100000);
  }
  bool highest_;
  std::vector<Tri> tris_;
  std::unordered_map<int64_t, std::vector<int>> cells_;
};

TriangleMesh Transformed(const TriangleMesh& mesh, const Eigen::Isometry3d& t) {
  TriangleMesh out = mesh;
  for (Eigen::Vector3f& v : out.vertices) v = (t * v.cast<double>()).cast<float>();
  return out;
}

// Each directed edge appears once; closed: its reverse appears too.
void ExpectOrientedManifold(const TriangleMesh& mesh, bool closed, const std::string& what) {
  std::map<std::pair<int, int>, int> directed;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) ++directed[{t[k], t[(k + 1) % 3]}];
  }
  int repeated = 0, open = 0;
  for (const auto& [edge, count] : directed) {
    if (count != 1) ++repeated;
    if (!directed.count({edge.second, edge.first})) ++open;
  }
  EXPECT_EQ(repeated, 0) << what << ": directed edges used twice (inconsistent orientation)";
  if (closed) {
    EXPECT_EQ(open, 0) << what << ": edges with one triangle (not closed)";
  }
}

// Smallest triangle area (mm²) and angle (degrees).
std::pair<double, double> TriangleQuality(const TriangleMesh& mesh) {
  double area = std::numeric_limits<double>::infinity(), angle = 180.0;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3d p[3] = {mesh.vertices[t[0]].cast<double>(),
                                  mesh.vertices[t[1]].cast<double>(),
                                  mesh.vertices[t[2]].cast<double>()};
    area = std::min(area, 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).norm());
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d u = (p[(k + 1) % 3] - p[k]).normalized(),
                            w = (p[(k + 2) % 3] - p[k]).normalized();
      angle =
          std::min(angle, std::acos(std::clamp(u.dot(w), -1.0, 1.0)) * 180.0 / std::numbers::pi);
    }
  }
  return {area, angle};
}

double SignedVolume(const TriangleMesh& mesh) {
  double volume = 0.0;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    volume += mesh.vertices[t[0]].cast<double>().dot(
                  mesh.vertices[t[1]].cast<double>().cross(mesh.vertices[t[2]].cast<double>())) /
              6.0;
  }
  return volume;
}

TEST(DentalArch, JawNamesRoundTrip) {
  EXPECT_EQ(JawName(Jaw::kUpper), "upper");
  EXPECT_EQ(JawName(Jaw::kLower), "lower");
  EXPECT_EQ(ParseJaw("upper"), Jaw::kUpper);
  EXPECT_EQ(ParseJaw("lower"), Jaw::kLower);
  EXPECT_EQ(ErrorMessage([] { ParseJaw("middle"); }),
            "unknown jaw \"middle\" (expected upper or lower)");
}

TEST(DentalArch, FourteenTeethInArchOrderWithTheirKinds) {
  const std::vector<int> upper = {17, 16, 15, 14, 13, 12, 11, 21, 22, 23, 24, 25, 26, 27};
  const std::vector<int> lower = {47, 46, 45, 44, 43, 42, 41, 31, 32, 33, 34, 35, 36, 37};
  EXPECT_EQ(JawTeeth(Jaw::kUpper), upper);
  EXPECT_EQ(JawTeeth(Jaw::kLower), lower);
  const char* kinds[7] = {"central incisor",
                          "lateral incisor",
                          "canine",
                          "first premolar",
                          "second premolar",
                          "first molar",
                          "second molar"};
  for (Jaw jaw : {Jaw::kUpper, Jaw::kLower}) {
    const DentalArch& arch = Arch(jaw);
    EXPECT_EQ(arch.jaw, jaw);
    ASSERT_EQ(arch.teeth.size(), 14u);
    for (size_t i = 0; i < 14; ++i) {
      const DentalTooth& t = arch.teeth[i];
      EXPECT_EQ(t.fdi, JawTeeth(jaw)[i]);
      EXPECT_EQ(t.kind, kinds[Position(t.fdi) - 1]) << t.fdi;
      EXPECT_EQ(ToothKindName(t.fdi), t.kind);
      EXPECT_FALSE(t.prepared);
    }
  }
  EXPECT_EQ(ErrorMessage([] { NominalCrownSize(18); }),
            "tooth 18: not a generated tooth (11-17, 21-27, 31-37, 41-47)");
}

TEST(DentalArch, ToothTableIsTheTextbookOne) {
  // The table of the header (Wheeler): mesio-distal, bucco-lingual, height.
  const std::map<int, CrownSize> expected = {{11, {8.5, 7.0, 10.5}},
                                             {12, {6.5, 6.0, 9.0}},
                                             {13, {7.5, 8.0, 10.0}},
                                             {14, {7.0, 9.0, 8.5}},
                                             {15, {6.5, 9.0, 7.5}},
                                             {16, {10.0, 11.0, 7.5}},
                                             {17, {9.0, 11.0, 7.0}},
                                             {31, {5.0, 6.0, 9.0}},
                                             {32, {5.5, 6.0, 9.5}},
                                             {33, {7.0, 7.5, 11.0}},
                                             {34, {7.0, 7.5, 8.5}},
                                             {35, {7.0, 8.0, 8.0}},
                                             {36, {11.0, 10.5, 7.5}},
                                             {37, {10.5, 10.0, 7.0}}};
  for (const auto& [fdi, size] : expected) {
    for (int mirror : {fdi, fdi + 10}) {
      const CrownSize s = NominalCrownSize(mirror);
      EXPECT_EQ(s.mesio_distal_mm, size.mesio_distal_mm) << mirror;
      EXPECT_EQ(s.bucco_lingual_mm, size.bucco_lingual_mm) << mirror;
      EXPECT_EQ(s.height_mm, size.height_mm) << mirror;
    }
  }
}

TEST(DentalArch, CrownExtentsMatchTheTableWithoutVariation) {
  // The crowns' widest contours and highest point are smooth maxima sampled by rings
  // ≤ 0.08 mm apart: the sampled extents fall short of the exact ones by ≪ 0.01 mm; the
  // float vertices add 1e-6. 0.02 mm is a tenth of the dimensional tolerance of a crown.
  constexpr double kToleranceMm = 0.02;
  for (Jaw jaw : {Jaw::kUpper, Jaw::kLower}) {
    const DentalArch arch = MakeDentalArch(Exact(jaw, 0.08));
    for (const DentalTooth& t : arch.teeth) {
      const CrownSize nominal = NominalCrownSize(t.fdi);
      EXPECT_EQ(t.size.mesio_distal_mm, nominal.mesio_distal_mm);
      Eigen::AlignedBox3d box;
      for (const Eigen::Vector3d& p : InToothFrame(t)) box.extend(p);
      EXPECT_NEAR(box.sizes().x(), nominal.mesio_distal_mm, kToleranceMm)
          << t.fdi << " mesio-distal";
      EXPECT_NEAR(box.sizes().y(), nominal.bucco_lingual_mm, kToleranceMm)
          << t.fdi << " bucco-lingual";
      EXPECT_NEAR(box.max().z(), nominal.height_mm, kToleranceMm) << t.fdi << " height";
    }
  }
}

TEST(DentalArch, CrownExtentsFollowTheDrawnSizes) {
  // With variation each crown has its own size (drawn with σ = 4 %, clipped at 3σ) and the
  // mesh has exactly that size (0.02 mm as above; 0.15 mm rings fall ≤ 0.005 mm short).
  constexpr double kToleranceMm = 0.02;
  for (Jaw jaw : {Jaw::kUpper, Jaw::kLower}) {
    int differs = 0;
    for (const DentalTooth& t : Arch(jaw).teeth) {
      const CrownSize nominal = NominalCrownSize(t.fdi);
      const double ratio = t.size.mesio_distal_mm / nominal.mesio_distal_mm;
      EXPECT_LE(std::abs(ratio - 1.0), 3.0 * 0.04 + 1e-12) << t.fdi;
      if (std::abs(ratio - 1.0) > 1e-3) ++differs;
      Eigen::AlignedBox3d box;
      for (const Eigen::Vector3d& p : InToothFrame(t)) box.extend(p);
      EXPECT_NEAR(box.sizes().x(), t.size.mesio_distal_mm, kToleranceMm) << t.fdi;
      EXPECT_NEAR(box.sizes().y(), t.size.bucco_lingual_mm, kToleranceMm) << t.fdi;
      EXPECT_NEAR(box.max().z(), t.size.height_mm, kToleranceMm) << t.fdi;
    }
    EXPECT_GE(differs, 10) << "the sizes vary";
  }
}

TEST(DentalArch, CuspCountsPerKindAndTipsOnTheCrown) {
  // Tips lie on the exact surface; the mesh is within its chord sagitta of it:
  // (0.15 mm)² / (8 · 0.5 mm radius) ≈ 0.006 mm. 0.02 mm allows for the float vertices.
  constexpr double kOnSurfaceMm = 0.02;
  for (Jaw jaw : {Jaw::kUpper, Jaw::kLower}) {
    for (const DentalTooth& t : Arch(jaw).teeth) {
      const int p = Position(t.fdi);
      size_t expected = 1;
      if (p == 4 || p == 5) expected = 2;
      if (p >= 6) expected = (jaw == Jaw::kLower && p == 6) ? 5 : 4;
      EXPECT_EQ(t.cusp_tips.size(), expected) << t.fdi;
      const std::vector<Eigen::Vector3d> local = InToothFrame(t);
      const Eigen::Isometry3d tooth_from_jaw = t.jaw_from_tooth.inverse();
      for (const Eigen::Vector3d& tip : t.cusp_tips) {
        double nearest = std::numeric_limits<double>::infinity();
        for (const Eigen::Vector3i& tri : t.mesh.triangles) {
          const Eigen::Vector3d q = ClosestOnTriangle(tip,
                                                      t.mesh.vertices[tri[0]].cast<double>(),
                                                      t.mesh.vertices[tri[1]].cast<double>(),
                                                      t.mesh.vertices[tri[2]].cast<double>());
          nearest = std::min(nearest, (tip - q).norm());
        }
        EXPECT_LE(nearest, kOnSurfaceMm) << t.fdi;
        // Cusp tips are in the occlusal part of the crown: within 3 mm of its top.
        EXPECT_GE((tooth_from_jaw * tip).z(), t.size.height_mm - 3.0) << t.fdi;
      }
      EXPECT_EQ(t.reference_point, t.cusp_tips.front()) << t.fdi;
    }
  }
}

TEST(DentalArch, NeighboursTouchAtTheirContacts) {
  // Placement puts the crowns contact_gap_mm = 0.02 mm apart (convex hulls of 0.25 mm
  // samples, which lie ≤ 0.003 mm inside the surface): the measured mesh-to-mesh gap is in
  // [0, 0.1] mm (the specification), and no crown enters its neighbour by more than
  // 0.005 mm (sampling of the two surfaces).
  for (Jaw jaw : {Jaw::kUpper, Jaw::kLower}) {
    const DentalArch& arch = Arch(jaw);
    double worst = 0.0;
    for (size_t i = 0; i + 1 < arch.teeth.size(); ++i) {
      const double gap = ContactGap(arch.teeth[i].mesh, arch.teeth[i + 1].mesh);
      EXPECT_LE(gap, 0.1) << arch.teeth[i].fdi << "-" << arch.teeth[i + 1].fdi;
      EXPECT_GE(gap, -0.005) << arch.teeth[i].fdi << "-" << arch.teeth[i + 1].fdi;
      worst = std::max(worst, gap);
    }
    RecordProperty(std::string(JawName(jaw)) + "_largest_contact_gap_mm", std::to_string(worst));
  }
}

TEST(DentalArch, MeshesAreValidClosedAndOutward) {
  for (Jaw jaw : {Jaw::kUpper, Jaw::kLower}) {
    const DentalArch& arch = Arch(jaw);
    for (const DentalTooth& t : arch.teeth) {
      std::string why;
      EXPECT_TRUE(t.mesh.IsValid(&why)) << t.fdi << ": " << why;
      EXPECT_EQ(t.mesh.normals.size(), t.mesh.vertices.size());
      ExpectOrientedManifold(t.mesh, true, "tooth " + std::to_string(t.fdi));
      // Counter-clockwise seen from outside: a positive enclosed volume (a crown is
      // ≈ 150-700 mm³).
      EXPECT_GT(SignedVolume(t.mesh), 100.0) << t.fdi;
      // No degenerate triangle: the ring stitching keeps angles above 2° (the thin incisal
      // edge's cap is the worst) and areas ≫ 0.
      const auto [area, angle] = TriangleQuality(t.mesh);
      EXPECT_GT(area, 1e-4) << t.fdi;
      EXPECT_GT(angle, 2.0) << t.fdi;
    }
    std::string why;
    EXPECT_TRUE(arch.gingiva.IsValid(&why)) << why;
    EXPECT_EQ(arch.gingiva.normals.size(), arch.gingiva.vertices.size());
    ExpectOrientedManifold(arch.gingiva, false, "gingiva");
    const auto [area, angle] = TriangleQuality(arch.gingiva);
    EXPECT_GT(area, 1e-4);
    EXPECT_GT(angle, 1.0);
    // Facing the mouth: at its highest point (a papilla) and, upper, at the palate's deepest.
    auto highest = std::max_element(arch.gingiva.vertices.begin(),
                                    arch.gingiva.vertices.end(),
                                    [](const auto& a, const auto& b) { return a.z() < b.z(); });
    EXPECT_GT(arch.gingiva.normals[highest - arch.gingiva.vertices.begin()].z(), 0.9);
    if (jaw == Jaw::kUpper) {
      // The palate's vault: its deepest point between the molars on the midline, 17 mm
      // (palate_depth_mm) from the occlusal plane, facing the mouth.
      size_t deepest = 0;
      float z = 0.0f;
      for (size_t i = 0; i < arch.gingiva.vertices.size(); ++i) {
        const Eigen::Vector3f& v = arch.gingiva.vertices[i];
        if (std::abs(v.x()) < 3.0f && v.y() < -15.0f && v.y() > -35.0f && v.z() < z) {
          z = v.z();
          deepest = i;
        }
      }
      EXPECT_NEAR(z, -17.0, 1e-4);
      EXPECT_GT(arch.gingiva.normals[deepest].z(), 0.99);
    }
  }
}

TEST(DentalArch, HeightOfContourAboveTheGumLineHidesTheCervix) {
  // The widest buccal and lingual contours lie above the gingival margin (0.8 mm above the
  // cervical line), and the cervical band (0-0.3 mm) is at least 0.2 mm narrower: an
  // undercut. A ray straight down the tooth axis onto a cervical vertex first meets the
  // crown above 1 mm.
  for (Jaw jaw : {Jaw::kUpper, Jaw::kLower}) {
    for (const DentalTooth& t : ExactArch(jaw).teeth) {
      const std::vector<Eigen::Vector3d> local = InToothFrame(t);
      double buccal = 0, buccal_z = 0, lingual = 0, lingual_z = 0, cervical_b = 0, cervical_l = 0;
      for (const Eigen::Vector3d& p : local) {
        if (p.y() > buccal) buccal = p.y(), buccal_z = p.z();
        if (-p.y() > lingual) lingual = -p.y(), lingual_z = p.z();
        if (p.z() >= 0.0 && p.z() <= 0.3) {
          cervical_b = std::max(cervical_b, p.y());
          cervical_l = std::max(cervical_l, -p.y());
        }
      }
      EXPECT_GT(buccal_z, 1.0) << t.fdi;
      EXPECT_GT(lingual_z, 1.0) << t.fdi;
      EXPECT_GT(buccal - cervical_b, 0.2) << t.fdi;
      EXPECT_GT(lingual - cervical_l, 0.2) << t.fdi;
      // Rays from above onto 24 cervical vertices.
      TriangleMesh mesh = t.mesh;
      mesh.vertices.clear();
      for (const Eigen::Vector3d& p : local) mesh.vertices.push_back(p.cast<float>());
      const HeightField top({mesh}, true);
      std::vector<Eigen::Vector3d> cervical;
      for (const Eigen::Vector3d& p : local) {
        if (p.z() >= 0.0 && p.z() <= 0.3) cervical.push_back(p);
      }
      ASSERT_GE(cervical.size(), 24u) << t.fdi;
      for (size_t k = 0; k < 24; ++k) {
        const Eigen::Vector3d& p = cervical[k * cervical.size() / 24];
        EXPECT_GT(top.At(p.x(), p.y()), 1.0) << t.fdi;
      }
    }
  }
}

TEST(DentalArch, ArchFormHasRealisticWidthAndDepth) {
  // Intermolar width between the first molars' mesio-buccal cusp tips: ≈ 50-55 mm upper,
  // 45-50 mm lower; depth from the incisal point to the line through the second molars'
  // distal surfaces ≈ 40-45 mm (upper deeper); the upper arch is the larger one.
  const DentalArch& upper = ExactArch(Jaw::kUpper);
  const DentalArch& lower = ExactArch(Jaw::kLower);
  const double upper_width =
      (upper.Find(16)->reference_point - upper.Find(26)->reference_point).norm();
  const double lower_width =
      (lower.Find(46)->reference_point - lower.Find(36)->reference_point).norm();
  EXPECT_GE(upper_width, 50.0);
  EXPECT_LE(upper_width, 55.0);
  EXPECT_GE(lower_width, 45.0);
  EXPECT_LE(lower_width, 50.0);
  for (const DentalArch* arch : {&upper, &lower}) {
    double back = 0.0;
    for (const DentalTooth& t : arch->teeth) {
      for (const Eigen::Vector3f& v : t.mesh.vertices)
        back = std::min(back, static_cast<double>(v.y()));
    }
    EXPECT_GE(-back, 40.0) << JawName(arch->jaw);
    EXPECT_LE(-back, 46.0) << JawName(arch->jaw);
    // The origin is the midpoint of the central incisors' incisal edges.
    const int a = arch->jaw == Jaw::kUpper ? 11 : 41, b = arch->jaw == Jaw::kUpper ? 21 : 31;
    EXPECT_LT((0.5 * (arch->Find(a)->reference_point + arch->Find(b)->reference_point)).norm(),
              1e-9);
    // Second molars near y = −40 mm, incisors in front, crowns pointing +z.
    EXPECT_NEAR(arch->teeth.front().center.y(), -38.0, 4.0);
    for (const DentalTooth& t : arch->teeth)
      EXPECT_GT(t.jaw_from_tooth.linear()(2, 2), 0.9) << t.fdi;
  }
  EXPECT_GT(upper_width, lower_width + 3.0);
}

TEST(DentalArch, ArchCurveFollowsTheCrowns) {
  for (Jaw jaw : {Jaw::kUpper, Jaw::kLower}) {
    const DentalArch& arch = Arch(jaw);
    ASSERT_GT(arch.arch_curve.size(), 100u);
    for (size_t i = 1; i < arch.arch_curve.size(); ++i) {
      EXPECT_NEAR((arch.arch_curve[i] - arch.arch_curve[i - 1]).norm(), 0.5, 0.1);
    }
    // From the right second molar to the left one, within 2.5 mm (xy) of every crown
    // centre: the curve runs over the occlusal surfaces, the centres lie at half the crown
    // height, ≤ 5.3 mm · sin 20° = 1.8 mm apart on the most inclined crown (17° + draws).
    constexpr double kNearMm = 2.5;
    EXPECT_LT((arch.arch_curve.front() - arch.teeth.front().center).head<2>().norm(), kNearMm);
    EXPECT_LT((arch.arch_curve.back() - arch.teeth.back().center).head<2>().norm(), kNearMm);
    for (const DentalTooth& t : arch.teeth) {
      double nearest = std::numeric_limits<double>::infinity();
      for (const Eigen::Vector3d& p : arch.arch_curve)
        nearest = std::min(nearest, (p - t.center).head<2>().norm());
      EXPECT_LT(nearest, kNearMm) << t.fdi;
    }
  }
}

TEST(DentalArch, SameSeedIsBitIdenticalOtherSeedDiffers) {
  const DentalArchOptions options = Options(Jaw::kLower, 0.3);
  const DentalArch a = MakeDentalArch(options);
  const DentalArch b = MakeDentalArch(options);
  DentalArchOptions other_options = options;
  other_options.seed = 2;
  const DentalArch c = MakeDentalArch(other_options);
  const TriangleMesh ma = a.Combined(), mb = b.Combined(), mc = c.Combined();
  ASSERT_EQ(ma.vertices.size(), mb.vertices.size());
  ASSERT_EQ(ma.triangles, mb.triangles);
  EXPECT_EQ(
      std::memcmp(
          ma.vertices.data(), mb.vertices.data(), ma.vertices.size() * sizeof(ma.vertices[0])),
      0);
  EXPECT_EQ(a.arch_curve, b.arch_curve);
  // Another seed moves every tooth: some crown centre by more than 0.1 mm.
  double moved = 0.0;
  for (size_t i = 0; i < a.teeth.size(); ++i)
    moved = std::max(moved, (a.teeth[i].center - c.teeth[i].center).norm());
  EXPECT_GT(moved, 0.1);
}

TEST(DentalArch, MissingTeethLeaveAGapOverTheGingiva) {
  DentalArchOptions options = Options(Jaw::kUpper);
  options.missing = {16, 21};
  const DentalArch arch = MakeDentalArch(options);
  const DentalArch& full = Arch(Jaw::kUpper);
  ASSERT_EQ(arch.teeth.size(), 12u);
  EXPECT_EQ(arch.Find(16), nullptr);
  EXPECT_EQ(arch.Find(21), nullptr);
  // The others keep their places exactly (the missing teeth draw their variation too).
  for (const DentalTooth& t : arch.teeth) {
    EXPECT_EQ(t.center, full.Find(t.fdi)->center) << t.fdi;
    EXPECT_EQ(t.mesh.vertices, full.Find(t.fdi)->mesh.vertices) << t.fdi;
  }
  // Where a tooth is missing the gingiva's ridge runs through the gap, below where that
  // crown stood.
  for (int fdi : {16, 21}) {
    const DentalTooth& gone = *full.Find(fdi);
    const Eigen::Vector3d cervical = gone.jaw_from_tooth.translation();
    double top = -std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3f& v : arch.gingiva.vertices) {
      if ((v.cast<double>() - gone.center).head<2>().norm() < 1.0)
        top = std::max(top, static_cast<double>(v.z()));
    }
    EXPECT_TRUE(std::isfinite(top)) << fdi;
    EXPECT_LT(top, cervical.z() + 0.5) << fdi;
    EXPECT_GT(top, cervical.z() - 3.0) << fdi;
  }
}

// The half-width along the tooth's x axis of each ring of its mesh (the rings lie at one
// height each in the tooth frame), keyed by the height in 0.01 mm.
std::map<long, double> RingHalfWidths(const DentalTooth& tooth) {
  std::map<long, double> half_width;
  for (const Eigen::Vector3d& p : InToothFrame(tooth)) {
    double& w = half_width[std::lround(p.z() * 100.0)];
    w = std::max(w, std::abs(p.x()));
  }
  return half_width;
}

double Interpolate(const std::map<long, double>& rings, double z) {
  const auto hi = rings.lower_bound(std::lround(z * 100.0));
  const auto lo = std::prev(hi);
  const double f = (z * 100.0 - lo->first) / (hi->first - lo->first);
  return (1.0 - f) * lo->second + f * hi->second;
}

TEST(DentalArch, PreparationIsATaperedStumpBelowTheCrown) {
  DentalArchOptions options = Options(Jaw::kUpper);
  options.preparations = {16, 11};
  const DentalArch arch = MakeDentalArch(options);
  const DentalArch& full = Arch(Jaw::kUpper);
  for (int fdi : {16, 11}) {
    const DentalTooth& prep = *arch.Find(fdi);
    const DentalTooth& crown = *full.Find(fdi);
    EXPECT_TRUE(prep.prepared);
    EXPECT_TRUE(prep.cusp_tips.empty());
    ExpectOrientedManifold(prep.mesh, true, "preparation");
    EXPECT_GT(SignedVolume(prep.mesh), 50.0);
    EXPECT_EQ(prep.jaw_from_tooth.matrix(), crown.jaw_from_tooth.matrix());
    const std::vector<Eigen::Vector3d> local = InToothFrame(prep);
    double top = -1e9;
    for (const Eigen::Vector3d& p : local) top = std::max(top, p.z());
    // Occlusal reduction 3 mm (incisal 2 mm), exact at the stump's top centre.
    const double reduction = fdi == 16 ? 3.0 : 2.0;
    EXPECT_NEAR(top, crown.size.height_mm - reduction, 0.01) << fdi;
    EXPECT_NEAR((prep.jaw_from_tooth.inverse() * prep.reference_point).z(), top, 0.01);
    // The axial wall (from margin + chamfer = 2 mm to the rounded top) tapers 6° per side:
    // the least-squares slope of the rings' half-widths over height is tan 6° = 0.105 within
    // 0.005 (float heights).
    const std::map<long, double> stump = RingHalfWidths(prep), natural = RingHalfWidths(crown);
    double sz = 0, sw = 0, szz = 0, szw = 0, n = 0;
    for (const auto& [key, w] : stump) {
      const double z = key / 100.0;
      if (z < 2.1 || z > top - 0.9) continue;
      sz += z, sw += w, szz += z * z, szw += z * w, n += 1;
    }
    ASSERT_GE(n, 4) << fdi;
    const double slope = (n * szw - sz * sw) / (n * szz - sz * sz);
    EXPECT_NEAR(-slope, std::tan(6.0 * std::numbers::pi / 180.0), 0.005) << fdi;
    // The margin is free: the gingiva under the stump stays 0.5 mm below it (the margin lies
    // 1 mm above the cervical line, the tooth frame's z = 0).
    const Eigen::Vector3d margin = prep.jaw_from_tooth * Eigen::Vector3d(0.0, 0.0, 1.0);
    double gum = -std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3f& v : arch.gingiva.vertices) {
      if ((v.cast<double>() - prep.center).head<2>().norm() < 1.5)
        gum = std::max(gum, static_cast<double>(v.z()));
    }
    EXPECT_LT(gum, margin.z() - 0.3) << fdi;
    // The chamfer: the axial wall starts 1 mm inside the natural crown's contour at the margin
    // (1 mm above the cervical line). 0.01 mm: the natural crown's rings interpolated over
    // 0.15 mm and the fit.
    const double wall_at_2mm = (sw + slope * (2.0 * n - sz)) / n;
    EXPECT_NEAR(Interpolate(natural, 1.0) - wall_at_2mm, 1.0, 0.01) << fdi;
  }
}

TEST(DentalArch, OcclusionSeatsTheUpperArchOverTheLower) {
  const DentalArch& upper = Arch(Jaw::kUpper);
  const DentalArch& lower = Arch(Jaw::kLower);
  const Eigen::Isometry3d lower_from_upper = OcclusionPose(upper, lower);
  // Turned 180° about y.
  EXPECT_TRUE(
      lower_from_upper.linear().isApprox(Eigen::Vector3d(-1, 1, -1).asDiagonal().toDenseMatrix()));
  std::vector<TriangleMesh> upper_crowns, lower_crowns;
  for (const DentalTooth& t : upper.teeth)
    upper_crowns.push_back(Transformed(t.mesh, lower_from_upper));
  for (const DentalTooth& t : lower.teeth) lower_crowns.push_back(t.mesh);
  const HeightField lower_top(lower_crowns, true), upper_bottom(upper_crowns, false);
  // Penetration: how far a vertex of one arch lies beyond the other's surface, measured
  // along z (the crowns are height fields from their occlusal side). The pose makes the
  // surfaces touch on a 0.1 mm grid; between grid points and at 0.15 mm vertices they can
  // overlap by ≈ slope × 0.07 mm ≈ 0.1 mm; the specification allows 0.3 mm.
  double penetration = -std::numeric_limits<double>::infinity();
  for (const TriangleMesh& m : upper_crowns) {
    for (const Eigen::Vector3f& v : m.vertices) {
      const double l = lower_top.At(v.x(), v.y());
      if (!std::isnan(l)) penetration = std::max(penetration, l - v.z());
    }
  }
  for (const TriangleMesh& m : lower_crowns) {
    for (const Eigen::Vector3f& v : m.vertices) {
      const double u = upper_bottom.At(v.x(), v.y());
      if (!std::isnan(u)) penetration = std::max(penetration, v.z() - u);
    }
  }
  EXPECT_LE(penetration, 0.3);
  // ... and they do touch (closest vertical clearance ≥ −0.1 mm: in contact).
  EXPECT_GE(penetration, -0.1);
  RecordProperty("occlusion_max_penetration_mm", std::to_string(penetration));
  // Upper buccal cusps outside the lower ones (upper buccal overjet: ≥ 1 mm in x), Class I
  // molars (the upper mesio-buccal cusp over the lower buccal groove, within 0.01 mm: set
  // by the pose).
  const std::vector<std::pair<int, int>> posterior = {
      {14, 44}, {15, 45}, {16, 46}, {17, 47}, {24, 34}, {25, 35}, {26, 36}, {27, 37}};
  for (const auto& [u, l] : posterior) {
    const Eigen::Vector3d up = lower_from_upper * upper.Find(u)->reference_point;
    const Eigen::Vector3d low = lower.Find(l)->reference_point;
    EXPECT_GT(std::abs(up.x()), std::abs(low.x()) + 1.0) << u << " over " << l;
  }
  double class_i = 0.0;
  for (const auto& [u, l] : {std::pair{16, 46}, std::pair{26, 36}}) {
    const DentalTooth& lm = *lower.Find(l);
    class_i += (lower_from_upper * upper.Find(u)->cusp_tips[0]).y() -
               0.5 * (lm.cusp_tips[0].y() + lm.cusp_tips[1].y());
  }
  EXPECT_NEAR(class_i, 0.0, 0.01);
  // Incisors: the upper incisal edges 2-4.5 mm in front of the lower ones (a clinical
  // overjet of ≈ 1-3.5 mm to the lower labial face, ≈ 1 mm thick there) and 1-3.5 mm below
  // them (overbite ≈ 2 mm).
  for (const auto& [u, l] : {std::pair{11, 41}, std::pair{21, 31}}) {
    const Eigen::Vector3d up = lower_from_upper * upper.Find(u)->reference_point;
    const Eigen::Vector3d low = lower.Find(l)->reference_point;
    EXPECT_GE(up.y() - low.y(), 2.0) << u;
    EXPECT_LE(up.y() - low.y(), 4.5) << u;
    EXPECT_GE(low.z() - up.z(), 1.0) << u;
    EXPECT_LE(low.z() - up.z(), 3.5) << u;
  }
  EXPECT_EQ(ErrorMessage([&] { OcclusionPose(lower, upper); }),
            "OcclusionPose: the first arch is a lower jaw (expected upper)");
  EXPECT_EQ(ErrorMessage([&] { OcclusionPose(upper, upper); }),
            "OcclusionPose: the second arch is an upper jaw (expected lower)");
}

TEST(DentalArch, OcclusionWithoutFirstMolarsKeepsTheOverjet) {
  // Without first molars the pose falls back on the incisal overjet the Class I relation
  // gives the nominal arches (3.3 mm edge to edge), and still seats the arches without
  // penetration (0.3 mm, as above).
  DentalArchOptions options = Options(Jaw::kUpper, 0.3);
  options.missing = {16};
  options.preparations = {26};
  const DentalArch upper = MakeDentalArch(options);
  const DentalArch lower = MakeDentalArch(Options(Jaw::kLower, 0.3));
  const Eigen::Isometry3d lower_from_upper = OcclusionPose(upper, lower);
  EXPECT_DOUBLE_EQ(lower_from_upper.translation().y(), 3.3);
  std::vector<TriangleMesh> lower_crowns;
  for (const DentalTooth& t : lower.teeth) lower_crowns.push_back(t.mesh);
  const HeightField lower_top(lower_crowns, true);
  double penetration = -std::numeric_limits<double>::infinity();
  for (const DentalTooth& t : upper.teeth) {
    for (const Eigen::Vector3f& v : Transformed(t.mesh, lower_from_upper).vertices) {
      const double l = lower_top.At(v.x(), v.y());
      if (!std::isnan(l)) penetration = std::max(penetration, l - v.z());
    }
  }
  EXPECT_LE(penetration, 0.3);
  EXPECT_GE(penetration, -0.15);
  // With all first molars the nominal arches give that overjet within 0.3 mm.
  const Eigen::Isometry3d nominal = OcclusionPose(ExactArch(Jaw::kUpper), ExactArch(Jaw::kLower));
  EXPECT_NEAR(nominal.translation().y(), 3.3, 0.3);
}

TEST(DentalArch, CombinedLabelsEveryTriangle) {
  const DentalArch& arch = Arch(Jaw::kUpper);
  std::vector<int> labels;
  const TriangleMesh all = arch.Combined(&labels);
  ASSERT_EQ(labels.size(), all.triangles.size());
  size_t triangles = arch.gingiva.triangles.size(), vertices = arch.gingiva.vertices.size();
  for (const DentalTooth& t : arch.teeth) {
    triangles += t.mesh.triangles.size();
    vertices += t.mesh.vertices.size();
    EXPECT_EQ(static_cast<size_t>(std::count(labels.begin(), labels.end(), t.fdi)),
              t.mesh.triangles.size())
        << t.fdi;
  }
  EXPECT_EQ(all.triangles.size(), triangles);
  EXPECT_EQ(all.vertices.size(), vertices);
  EXPECT_EQ(all.normals.size(), vertices);
  EXPECT_EQ(static_cast<size_t>(std::count(labels.begin(), labels.end(), 0)),
            arch.gingiva.triangles.size());
  std::string why;
  EXPECT_TRUE(all.IsValid(&why)) << why;
}

TEST(DentalArch, DefaultJawSizeAndTime) {
  // At the default 0.08 mm a jaw is 0.3-1.5 M triangles; generation takes well under 2 s on
  // one core (10 s here for a loaded machine).
  for (Jaw jaw : {Jaw::kUpper, Jaw::kLower}) {
    DentalArchOptions options;
    options.jaw = jaw;
    const auto start = std::chrono::steady_clock::now();
    const DentalArch arch = MakeDentalArch(options);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    size_t triangles = arch.gingiva.triangles.size();
    for (const DentalTooth& t : arch.teeth) triangles += t.mesh.triangles.size();
    EXPECT_GE(triangles, 300000u);
    EXPECT_LE(triangles, 1500000u);
    EXPECT_LT(seconds, 10.0);
    RecordProperty(std::string(JawName(jaw)) + "_triangles", std::to_string(triangles));
    RecordProperty(std::string(JawName(jaw)) + "_seconds", std::to_string(seconds));
  }
}

TEST(DentalArch, InvalidOptionsNameTheField) {
  auto message = [](DentalArchOptions o) { return ErrorMessage([&] { MakeDentalArch(o); }); };
  DentalArchOptions o;
  o.missing = {19};
  EXPECT_EQ(message(o),
            "dental arch options: missing: 19 is not a tooth of the upper jaw (11-17, 21-27)");
  o.missing = {18};
  EXPECT_EQ(message(o),
            "dental arch options: missing: 18 is not a tooth of the upper jaw (11-17, 21-27)");
  o = {};
  o.jaw = Jaw::kLower;
  o.preparations = {16};
  EXPECT_EQ(message(o),
            "dental arch options: preparations: 16 is not a tooth of the lower jaw (31-37, 41-47)");
  o = {};
  o.missing = {16, 16};
  EXPECT_EQ(message(o), "dental arch options: missing: 16 is listed twice");
  o = {};
  o.missing = {16};
  o.preparations = {16};
  EXPECT_EQ(message(o), "dental arch options: preparations: 16 is missing");
  o = {};
  o.size_variation = 0.3;
  EXPECT_EQ(message(o), "dental arch options: size_variation: must be in [0, 0.3) (got 0.3)");
  o = {};
  o.position_variation_mm = -0.1;
  EXPECT_EQ(message(o),
            "dental arch options: position_variation_mm: must be in [0, 0.5] (got -0.1)");
  o = {};
  o.resolution_mm = 0.0;
  EXPECT_EQ(message(o), "dental arch options: resolution_mm: must be in [0.02, 1] (got 0)");
  o = {};
  o.contact_gap_mm = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(message(o), "dental arch options: contact_gap_mm: must be in [0, 0.1] (got nan)");
  std::string why;
  EXPECT_TRUE(DentalArchOptions{}.IsValid(&why)) << why;

  DentalOptics optics;
  optics.enamel_albedo = 1.5;
  EXPECT_FALSE(optics.IsValid(&why));
  EXPECT_EQ(why, "enamel_albedo: must be in [0, 1] (got 1.5)");
  Scene scene;
  EXPECT_EQ(ErrorMessage([&] {
              AddDentalArch(Arch(Jaw::kLower), Eigen::Isometry3d::Identity(), optics, &scene);
            }),
            "dental optics: enamel_albedo: must be in [0, 1] (got 1.5)");
}

TEST(DentalArch, SceneHoldsOneObjectPerToothAndTheGingiva) {
  Scene scene = MakeBuiltInScene("tooth");
  scene.objects.clear();
  const DentalArch& arch = Arch(Jaw::kLower);
  // The arch 40 mm in front of the camera, its occlusal side (+z) facing the camera (−z).
  Eigen::Isometry3d camera_from_jaw = Eigen::Isometry3d::Identity();
  camera_from_jaw.linear() =
      Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX()).toRotationMatrix();
  camera_from_jaw.translation() = Eigen::Vector3d(0.0, 20.0, 40.0);
  DentalOptics optics;
  optics.enamel_subsurface_fraction = 0.3;
  AddDentalArch(arch, camera_from_jaw, optics, &scene);
  ASSERT_EQ(scene.objects.size(), arch.teeth.size() + 1);
  for (size_t i = 0; i < arch.teeth.size(); ++i) {
    const Primitive& p = scene.objects[i];
    EXPECT_EQ(p.name, "tooth_" + std::to_string(arch.teeth[i].fdi));
    EXPECT_EQ(p.kind, PrimitiveKind::kMesh);
    EXPECT_EQ(p.mesh->triangles.size(), arch.teeth[i].mesh.triangles.size());
    EXPECT_EQ(p.center, camera_from_jaw.translation());
    EXPECT_TRUE(p.rotation.isApprox(camera_from_jaw.linear()));
    EXPECT_EQ(p.albedo, optics.enamel_albedo);
    EXPECT_EQ(p.specular, optics.enamel_specular);
    EXPECT_EQ(p.subsurface_fraction, 0.3);
    EXPECT_EQ(p.subsurface_sigma_mm, optics.enamel_subsurface_sigma_mm);
  }
  const Primitive& gingiva = scene.objects.back();
  EXPECT_EQ(gingiva.name, "gingiva");
  EXPECT_GT(scene.objects.front().albedo, gingiva.albedo);  // enamel brighter than gingiva
  EXPECT_GT(scene.objects.front().specular, gingiva.specular);
  std::string why;
  EXPECT_TRUE(scene.IsValid(&why)) << why;
}

}  // namespace
}  // namespace fringe
