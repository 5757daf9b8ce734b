// A synthetic labelled upper jaw for the ios/ tests and benchmarks, with exact ground truth:
// fourteen closed crowns (triaxial ellipsoids with cusps: icospheres whose vertices are pushed
// onto that surface) along a parabolic arch, standing in a gingiva band (a ridge swept along the
// arch), in the jaw frame of ios/evaluate.h (origin at the central incisors' incisal edges, +y
// anterior, +z occlusal, molars at y ≈ −40 mm), mm.
//
// Two arches made with the same generator nest: the vertices of MakeArch(level − 1, step,
// 2 · stride) are vertices of MakeArch(level, step, stride) (icosphere subdivision keeps its
// vertices, the gingiva grid keeps every other line), so a coarser arch is a resampling of a
// finer one whose points lie exactly on the finer one's surface.
#pragma once

#include "fringe/ios/evaluate.h"
#include "fringe/mesh/mesh_test_util.h"

#include <Eigen/Geometry>

#include <cmath>
#include <cstdint>
#include <functional>
#include <map>
#include <random>
#include <vector>

namespace fringe::ios_test {

/// Semi-axes of the teeth 1 (central incisor) … 7 (second molar), mm: mesio-distal (along the
/// arch), bucco-lingual, height. All three differ.
struct ToothShape {
  double mesiodistal, buccolingual, height;
};
inline constexpr ToothShape kToothShapes[7] = {{3.6, 2.9, 5.0},
                                               {2.9, 2.5, 4.4},
                                               {3.4, 4.0, 5.4},
                                               {3.2, 4.5, 3.9},
                                               {3.1, 4.4, 3.7},
                                               {4.6, 5.5, 3.5},
                                               {4.2, 5.2, 3.3}};

/// A cusp (or mamelon, cingulum, ridge) of a crown: a Gaussian bump of relative height
/// `height` on the ellipsoid's radius around the unit direction (x, y, z) of the tooth frame
/// (x along the arch towards +x, y outwards, z occlusal), of angular width 0.3 rad.
struct Cusp {
  double x, y, z, height;
};
/// The cusps of teeth 1 … 7 (unequal heights, so that no crown has a symmetry and a tooth
/// fitted alone pins its pose): incisal mamelons and a cingulum, a canine tip and ridge,
/// premolars' buccal and lingual cusps, molars' four.
inline std::vector<Cusp> CuspsOf(int tooth) {
  switch (tooth) {
    case 1:
    case 2:
      return {{-0.5, 0.0, 0.87, 0.10},
              {0.0, 0.0, 1.0, 0.14},
              {0.5, 0.0, 0.87, 0.08},
              {0.0, -0.7, 0.3, 0.22}};
    case 3:
      return {{0.1, 0.1, 0.99, 0.25}, {0.0, -0.6, 0.5, 0.15}};
    case 4:
    case 5:
      return {{0.0, 0.45, 0.89, 0.28}, {0.0, -0.45, 0.89, 0.18}};
    default:
      return {{0.4, 0.4, 0.82, 0.30},
              {-0.4, 0.4, 0.82, 0.24},
              {0.4, -0.4, 0.82, 0.27},
              {-0.4, -0.4, 0.82, 0.16}};
  }
}

/// The crown surface of tooth `tooth` (1–7) in its own frame at unit direction u: the ellipsoid
/// of kToothShapes with the radius raised by the cusps, mm.
inline Eigen::Vector3d CrownPoint(int tooth, const Eigen::Vector3d& u) {
  const ToothShape& shape = kToothShapes[tooth - 1];
  double r = 1.0;
  for (const Cusp& c : CuspsOf(tooth)) {
    const double d2 = (u - Eigen::Vector3d(c.x, c.y, c.z).normalized()).squaredNorm();
    r += c.height * std::exp(-d2 / (2.0 * 0.3 * 0.3));
  }
  return Eigen::Vector3d(shape.mesiodistal, shape.buccolingual, shape.height).cwiseProduct(r * u);
}

/// Its outward unit normal at u (central differences across the sphere of directions).
inline Eigen::Vector3d CrownNormal(int tooth, const Eigen::Vector3d& u) {
  const Eigen::Vector3d t1 = u.unitOrthogonal(), t2 = u.cross(t1);
  constexpr double h = 1e-5;
  const Eigen::Vector3d d1 =
      CrownPoint(tooth, (u + h * t1).normalized()) - CrownPoint(tooth, (u - h * t1).normalized());
  const Eigen::Vector3d d2 =
      CrownPoint(tooth, (u + h * t2).normalized()) - CrownPoint(tooth, (u - h * t2).normalized());
  return d1.cross(d2).normalized();
}

inline constexpr double kGapMm = 0.8;             ///< between neighbouring teeth, along the arch
inline constexpr double kArchK = 0.06;            ///< arch curve y = −k·x², mm⁻¹
inline constexpr double kGingivaHalfWidth = 7.0;  ///< across the arch, mm
inline constexpr double kGingivaEndMm = 58.0;     ///< arc length of the band from the midline

/// A point of the arch curve y = −k·x² at signed arc length s from the midline (s > 0: +x,
/// the patient's left on an upper jaw), its unit tangent (towards +x) and outward normal.
struct ArchFrame {
  Eigen::Vector3d point, tangent, outward;
};
inline ArchFrame ArchAt(double s) {
  // L(x) = (u·sqrt(1 + u²) + asinh u) / (4k), u = 2kx; Newton from x = s.
  const double target = std::abs(s);
  double x = target;
  for (int i = 0; i < 50; ++i) {
    const double u = 2.0 * kArchK * x;
    const double length = (u * std::sqrt(1.0 + u * u) + std::asinh(u)) / (4.0 * kArchK);
    const double step = (length - target) / std::sqrt(1.0 + u * u);
    x -= step;
    if (std::abs(step) < 1e-13) break;
  }
  x = std::copysign(x, s);
  ArchFrame f;
  f.point = Eigen::Vector3d(x, -kArchK * x * x, 0.0);
  f.tangent = Eigen::Vector3d(1.0, -2.0 * kArchK * x, 0.0).normalized();
  f.outward = Eigen::Vector3d(2.0 * kArchK * x, 1.0, 0.0).normalized();
  return f;
}

/// Height of the gingiva band at `w` mm across the arch (outward +): a ridge 4.5 mm below the
/// incisal edges, falling off to both sides.
inline double GingivaHeight(double w) { return -4.5 - 0.03 * w * w; }

/// The band's point at arc length s, w across.
inline Eigen::Vector3d GingivaPoint(double s, double w) {
  const ArchFrame f = ArchAt(s);
  return f.point + w * f.outward + GingivaHeight(w) * Eigen::Vector3d::UnitZ();
}

struct SyntheticArch {
  SurfaceMesh mesh;                      ///< teeth first (11 … 17, 21 … 27), then the gingiva
  std::vector<int> triangle_labels;      ///< #T FDI or 0
  std::vector<int> vertex_labels;        ///< #V FDI or 0
  std::vector<Eigen::Vector3f> normals;  ///< #V analytic unit outward normals
  std::map<int, Eigen::Vector3d> landmarks;      ///< FDI → the crown's top (on the surface)
  std::map<int, Eigen::Isometry3d> tooth_poses;  ///< FDI → jaw_from_tooth (centre, axes)

  DentalReference Reference() const { return {mesh, triangle_labels, landmarks}; }
};

/// Signed arc length of the centre of tooth `tooth` (1–7) in quadrant 2 (+x); quadrant 1 is
/// its mirror image.
inline double ToothArcPosition(int tooth) {
  double s = 0.0;
  for (int k = 1; k < tooth; ++k) s += 2.0 * kToothShapes[k - 1].mesiodistal + kGapMm;
  return s + 0.5 * kGapMm + kToothShapes[tooth - 1].mesiodistal;
}

/// The arch: teeth as icospheres of subdivision `tooth_level` (level 4: 2562 vertices, level 5:
/// 10242 per tooth), the gingiva as a grid of pitch `gingiva_step_mm` along and across the
/// arch of which every `gingiva_stride`-th line is kept.
inline SyntheticArch MakeArch(int tooth_level, double gingiva_step_mm, int gingiva_stride) {
  SyntheticArch arch;
  SurfaceMesh& mesh = arch.mesh;
  for (int quadrant : {1, 2}) {
    for (int tooth = 1; tooth <= 7; ++tooth) {
      const int fdi = 10 * quadrant + tooth;
      const ToothShape& shape = kToothShapes[tooth - 1];
      const double s = (quadrant == 2 ? 1.0 : -1.0) * ToothArcPosition(tooth);
      const ArchFrame f = ArchAt(s);
      Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
      pose.linear().col(0) = f.tangent;
      pose.linear().col(1) = f.outward;
      pose.linear().col(2) = Eigen::Vector3d::UnitZ();
      pose.translation() = f.point - shape.height * Eigen::Vector3d::UnitZ();
      arch.tooth_poses[fdi] = pose;
      arch.landmarks[fdi] = pose * CrownPoint(tooth, Eigen::Vector3d::UnitZ());  // crown top
      std::vector<Eigen::Vector3d> unit;
      const SurfaceMesh sphere =
          mesh_test::IcosphereMesh(1.0, tooth_level, Eigen::Vector3d::Zero(), &unit);
      const int offset = static_cast<int>(mesh.vertices.size());
      for (const Eigen::Vector3d& u : unit) {
        mesh.vertices.push_back((pose * CrownPoint(tooth, u)).cast<float>());
        arch.normals.push_back((pose.linear() * CrownNormal(tooth, u)).cast<float>());
        arch.vertex_labels.push_back(fdi);
      }
      for (const Eigen::Vector3i& t : sphere.triangles) {
        mesh.triangles.push_back(t + Eigen::Vector3i::Constant(offset));
        arch.triangle_labels.push_back(fdi);
      }
    }
  }
  // Gingiva: an odd number of lines each way, so that every other line keeps both ends.
  const auto lines = [&](double half) {
    int n = static_cast<int>(std::lround(2.0 * half / gingiva_step_mm));
    return n + 1;
  };
  const int ns = lines(kGingivaEndMm), nw = lines(kGingivaHalfWidth);
  const int offset = static_cast<int>(mesh.vertices.size());
  std::vector<int> is, js;
  for (int i = 0; i < ns; i += gingiva_stride) is.push_back(i);
  for (int j = 0; j < nw; j += gingiva_stride) js.push_back(j);
  for (int i : is) {
    for (int j : js) {
      const double s = -kGingivaEndMm + 2.0 * kGingivaEndMm * i / (ns - 1);
      const double w = -kGingivaHalfWidth + 2.0 * kGingivaHalfWidth * j / (nw - 1);
      mesh.vertices.push_back(GingivaPoint(s, w).cast<float>());
      constexpr double h = 1e-5;
      const Eigen::Vector3d ds = GingivaPoint(s + h, w) - GingivaPoint(s - h, w);
      const Eigen::Vector3d dw = GingivaPoint(s, w + h) - GingivaPoint(s, w - h);
      arch.normals.push_back(ds.cross(dw).normalized().cast<float>());
      arch.vertex_labels.push_back(0);
    }
  }
  const int mw = static_cast<int>(js.size());
  for (size_t a = 0; a + 1 < is.size(); ++a) {
    for (int b = 0; b + 1 < mw; ++b) {
      const int v = offset + static_cast<int>(a) * mw + b;
      // Counter-clockwise about +z: s runs along +x, w outwards (tangent × outward = +z).
      mesh.triangles.emplace_back(v, v + mw, v + mw + 1);
      mesh.triangles.emplace_back(v, v + mw + 1, v + 1);
      arch.triangle_labels.push_back(0);
      arch.triangle_labels.push_back(0);
    }
  }
  return arch;
}

/// Whether vertex v of `arch` is one a scanner could see: every gingiva vertex, and the tooth
/// vertices not below the gingiva band (the crowns are closed; their roots' part is inside).
inline std::vector<std::uint8_t> VisibleVertices(const SyntheticArch& arch) {
  std::vector<std::uint8_t> keep(arch.mesh.vertices.size(), 1);
  for (size_t v = 0; v < keep.size(); ++v) {
    const int fdi = arch.vertex_labels[v];
    if (fdi == 0) continue;
    const Eigen::Vector3d p = arch.mesh.vertices[v].cast<double>();
    // The arch coordinates (s, w) of p: s where p's projection onto the curve's tangent is 0.
    double s = (fdi / 10 == 2 ? 1.0 : -1.0) * ToothArcPosition(fdi % 10);
    for (int i = 0; i < 30; ++i) {
      const ArchFrame f = ArchAt(s);
      const double step = (p - f.point).head<2>().dot(f.tangent.head<2>());
      s += 0.7 * step;
      if (std::abs(step) < 1e-9) break;
    }
    const ArchFrame f = ArchAt(s);
    const double w = (p - f.point).head<2>().dot(f.outward.head<2>());
    keep[v] = std::abs(w) > kGingivaHalfWidth || p.z() >= GingivaHeight(w);
  }
  return keep;
}

/// What a synthetic scan adds to the exact surface.
struct ScanErrors {
  double sigma_mm = 0.0;       ///< Gaussian noise along the surface normal
  double tooth_bias_mm = 0.0;  ///< every tooth point moved outwards by this (inflated crowns)
  /// FDI → a displacement of that tooth's points (a tooth the scan puts elsewhere), mm.
  std::map<int, Eigen::Vector3d> tooth_shifts;
  /// Applied to every point after the rest (an arch distortion), jaw frame.
  std::function<Eigen::Vector3d(const Eigen::Vector3d&)> warp;
};

/// `arch`'s vertices with `errors` applied, then moved into the scan's own frame by
/// `scan_from_reference`; the same triangles. The noise comes from `rng`.
template <typename Rng>
SurfaceMesh MakeScan(const SyntheticArch& arch,
                     const ScanErrors& errors,
                     const Eigen::Isometry3d& scan_from_reference,
                     Rng& rng) {
  std::normal_distribution<double> gauss(0.0, 1.0);
  SurfaceMesh scan;
  scan.triangles = arch.mesh.triangles;
  scan.vertices.resize(arch.mesh.vertices.size());
  for (size_t v = 0; v < arch.mesh.vertices.size(); ++v) {
    const int label = arch.vertex_labels[v];
    Eigen::Vector3d p = arch.mesh.vertices[v].cast<double>();
    const double offset = errors.sigma_mm * gauss(rng) + (label != 0 ? errors.tooth_bias_mm : 0.0);
    p += offset * arch.normals[v].cast<double>();
    const auto shift = errors.tooth_shifts.find(label);
    if (shift != errors.tooth_shifts.end()) p += shift->second;
    if (errors.warp) p = errors.warp(p);
    scan.vertices[v] = (scan_from_reference * p).cast<float>();
  }
  return scan;
}

}  // namespace fringe::ios_test
