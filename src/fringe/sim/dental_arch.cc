#include "fringe/sim/dental_arch.h"

#include "fringe/core/error.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <numbers>
#include <random>
#include <sstream>

namespace fringe {
namespace {

constexpr double kPi = std::numbers::pi;

double Square(double x) { return x * x; }
double Radians(double deg) { return deg * kPi / 180.0; }
double SmoothStep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}
std::string Num(double v) { return FormatNumber(v); }

// ---------------------------------------------------------------------------------------
// The teeth: kinds, textbook sizes, how each sits in the arch.

enum class Kind { kCentral, kLateral, kCanine, kPremolar1, kPremolar2, kMolar1, kMolar2 };

constexpr const char* kKindNames[7] = {"central incisor",
                                       "lateral incisor",
                                       "canine",
                                       "first premolar",
                                       "second premolar",
                                       "first molar",
                                       "second molar"};

// Wheeler's Dental Anatomy, crown mesio-distal / bucco-lingual widths and cervico-incisal
// (cervico-occlusal) heights, mm; index = FDI position − 1.
constexpr CrownSize kUpperSizes[7] = {{8.5, 7.0, 10.5},
                                      {6.5, 6.0, 9.0},
                                      {7.5, 8.0, 10.0},
                                      {7.0, 9.0, 8.5},
                                      {6.5, 9.0, 7.5},
                                      {10.0, 11.0, 7.5},
                                      {9.0, 11.0, 7.0}};
constexpr CrownSize kLowerSizes[7] = {{5.0, 6.0, 9.0},
                                      {5.5, 6.0, 9.5},
                                      {7.0, 7.5, 11.0},
                                      {7.0, 7.5, 8.5},
                                      {7.0, 8.0, 8.0},
                                      {11.0, 10.5, 7.5},
                                      {10.5, 10.0, 7.0}};

// How a tooth stands in the arch: crown inclination (buccal/labial positive) and mesial
// crown tip, degrees, and the height of its reference point (incisal edge, cusp tip) above
// the occlusal plane, mm (the curve of Spee and its upper counterpart).
struct Setting {
  double torque_deg;
  double tip_deg;
  double height_mm;
};
constexpr Setting kUpperSettings[7] = {{15.0, 3.0, 0.0},
                                       {11.0, 5.0, -0.6},
                                       {3.0, 6.0, 0.0},
                                       {-2.0, 2.0, -0.6},
                                       {-2.0, 2.0, -0.8},
                                       {-4.0, 3.0, -0.8},
                                       {-5.0, 2.0, -1.3}};
constexpr Setting kLowerSettings[7] = {{6.0, 1.0, 0.0},
                                       {5.0, 1.0, 0.0},
                                       {0.0, 3.0, 0.3},
                                       {-3.0, 1.0, -0.5},
                                       {-4.0, 1.0, -0.8},
                                       {-5.0, 1.0, -0.7},
                                       {-7.0, 0.0, -0.6}};

// The arch form of the tooth centres (cervical-line centres), a beta function (Braun et
// al. 1998): y = D·((1 − (2x/W)²)^0.8 − 1), its apex at the origin.
struct ArchForm {
  double width_mm;
  double depth_mm;
};
constexpr ArchForm kUpperArch = {69.0, 58.5};
constexpr ArchForm kLowerArch = {76.0, 73.5};

// The upper incisal edges' lead over the lower ones (y, edge to edge) in Class I occlusion of
// the nominal arches, mm: a clinical overjet of ≈ 2.5 mm to the lower labial faces.
constexpr double kIncisalOverjetMm = 3.3;

bool IsGeneratedTooth(int fdi) {
  const int quadrant = fdi / 10, position = fdi % 10;
  return quadrant >= 1 && quadrant <= 4 && position >= 1 && position <= 7;
}

Jaw JawOfTooth(int fdi) { return fdi / 10 <= 2 ? Jaw::kUpper : Jaw::kLower; }

void CheckTooth(int fdi) {
  if (!IsGeneratedTooth(fdi)) {
    FRINGE_THROW(InvalidArgumentError)
        << "tooth " << fdi << ": not a generated tooth (11-17, 21-27, 31-37, 41-47)";
  }
}

const char* JawRange(Jaw jaw) { return jaw == Jaw::kUpper ? "11-17, 21-27" : "31-37, 41-47"; }

// Standard normal draws, clipped at ±3, from mt19937_64 and Box–Muller (not the standard
// library's distributions, whose algorithms differ between implementations).
class NormalSource {
 public:
  explicit NormalSource(uint64_t seed) : engine_(seed) {}
  double Next() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = (static_cast<double>(engine_() >> 11) + 1.0) * 0x1.0p-53;  // (0, 1]
    const double u2 = static_cast<double>(engine_() >> 11) * 0x1.0p-53;          // [0, 1)
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = std::clamp(r * std::sin(2.0 * kPi * u2), -3.0, 3.0);
    has_spare_ = true;
    return std::clamp(r * std::cos(2.0 * kPi * u2), -3.0, 3.0);
  }

 private:
  std::mt19937_64 engine_;
  bool has_spare_ = false;
  double spare_ = 0.0;
};

// ---------------------------------------------------------------------------------------
// Closed surfaces made of rings.

// Stitches ring `a` to ring `b` (closed loops of vertex indices with parameters in [0, 1)
// ascending from 0): the triangles of the band between them, na + nb of them, each
// (a, a', b) or (a, b', b) so that, with the parameter increasing counter-clockwise seen
// from the side b lies towards, they face outward when a is below b.
void StitchRings(const std::vector<int>& a,
                 const std::vector<double>& pa,
                 const std::vector<int>& b,
                 const std::vector<double>& pb,
                 std::vector<Eigen::Vector3i>* triangles) {
  const size_t na = a.size(), nb = b.size();
  size_t i = 0, j = 0;
  while (i < na || j < nb) {
    const double next_a = i + 1 < na ? pa[i + 1] : 1.0;
    const double next_b = j + 1 < nb ? pb[j + 1] : 1.0;
    const bool advance_a = j == nb || (i < na && next_a <= next_b);
    if (advance_a) {
      triangles->emplace_back(a[i % na], a[(i + 1) % na], b[j % nb]);
      ++i;
    } else {
      triangles->emplace_back(a[i % na], b[(j + 1) % nb], b[j % nb]);
      ++j;
    }
  }
}

using SurfaceFunction = std::function<Eigen::Vector3d(double theta, double t)>;

// A closed surface through rings: position(θ, t) with θ ∈ [0, 1) around (counter-clockwise
// seen from +z) and t ∈ [0, 1] from the bottom pole (t = 0) to the top pole (t = 1), each a
// single point. Rings are ≈ spacing(t) apart along the meridians, their vertices ≈
// spacing(t) apart along each ring (at least 6), and consecutive rings are stitched by the
// normalised arc length along them. Counter-clockwise seen from outside.
TriangleMesh MakeRingSurface(const SurfaceFunction& position,
                             const std::function<double(double)>& spacing) {
  // Mean meridian length over a few angles, in units of the local spacing.
  constexpr int kAngles = 32, kSteps = 800;
  std::vector<double> length_units(kSteps + 1, 0.0);
  {
    std::vector<Eigen::Vector3d> previous(kAngles);
    for (int i = 0; i < kAngles; ++i) previous[i] = position(static_cast<double>(i) / kAngles, 0.0);
    for (int k = 1; k <= kSteps; ++k) {
      const double t = static_cast<double>(k) / kSteps;
      double sum = 0.0;
      for (int i = 0; i < kAngles; ++i) {
        const Eigen::Vector3d p = position(static_cast<double>(i) / kAngles, t);
        sum += (p - previous[i]).norm();
        previous[i] = p;
      }
      const double mid = (k - 0.5) / kSteps;
      length_units[k] = length_units[k - 1] + sum / kAngles / spacing(mid);
    }
  }
  const int rings = std::max(2, static_cast<int>(std::lround(length_units.back())));
  std::vector<double> ring_t;
  for (int r = 1, k = 1; r < rings; ++r) {
    const double target = length_units.back() * r / rings;
    while (k < kSteps && length_units[k] < target) ++k;
    const double f = (target - length_units[k - 1]) / (length_units[k] - length_units[k - 1]);
    ring_t.push_back((k - 1 + std::clamp(f, 0.0, 1.0)) / kSteps);
  }

  TriangleMesh mesh;
  mesh.vertices.push_back(position(0.0, 0.0).cast<float>());
  std::vector<std::vector<int>> ring_index(ring_t.size());
  std::vector<std::vector<double>> ring_param(ring_t.size());
  constexpr int kFine = 256;
  std::vector<Eigen::Vector3d> fine(kFine + 1);
  std::vector<double> arc(kFine + 1);
  for (size_t r = 0; r < ring_t.size(); ++r) {
    const double t = ring_t[r];
    for (int i = 0; i <= kFine; ++i) fine[i] = position(static_cast<double>(i) / kFine, t);
    arc[0] = 0.0;
    for (int i = 1; i <= kFine; ++i) arc[i] = arc[i - 1] + (fine[i] - fine[i - 1]).norm();
    const int n = std::max(6, static_cast<int>(std::lround(arc[kFine] / spacing(t))));
    for (int m = 0, i = 1; m < n; ++m) {
      const double target = arc[kFine] * m / n;
      while (i < kFine && arc[i] < target) ++i;
      const double span = arc[i] - arc[i - 1];
      const double f = span > 0.0 ? std::clamp((target - arc[i - 1]) / span, 0.0, 1.0) : 0.0;
      const double theta = m == 0 ? 0.0 : (i - 1 + f) / kFine;
      ring_index[r].push_back(static_cast<int>(mesh.vertices.size()));
      ring_param[r].push_back(static_cast<double>(m) / n);
      mesh.vertices.push_back(position(theta, t).cast<float>());
    }
  }
  const int top = static_cast<int>(mesh.vertices.size());
  mesh.vertices.push_back(position(0.0, 1.0).cast<float>());

  const std::vector<int>& first = ring_index.front();
  for (size_t m = 0; m < first.size(); ++m) {
    mesh.triangles.emplace_back(0, first[(m + 1) % first.size()], first[m]);
  }
  for (size_t r = 0; r + 1 < ring_index.size(); ++r) {
    StitchRings(
        ring_index[r], ring_param[r], ring_index[r + 1], ring_param[r + 1], &mesh.triangles);
  }
  const std::vector<int>& last = ring_index.back();
  for (size_t m = 0; m < last.size(); ++m) {
    mesh.triangles.emplace_back(top, last[m], last[(m + 1) % last.size()]);
  }
  return mesh;
}

// ---------------------------------------------------------------------------------------
// Crown shapes, in tooth coordinates (u mesial, v buccal, w along the long axis from the
// cervical line; right-handed as coordinates).

// Half-width of the cross-sections along one direction as a function of the height w:
// rising from `cervical`·max at the cervical line to max at the height of contour (a
// parabola, continued below into the root, at least 0.3·max), then converging to `rim`·max
// at the top of the axial wall: 1 − τ^1.6 (`straight` = 1; convex, meeting the occlusal
// table's slope) or cos² (`straight` = 0; vertical at the top), or a blend.
struct Profile {
  double max_mm = 1.0;
  double cervical = 0.9;
  double contour = 0.4;  ///< height of contour, fraction of the wall height.
  double rim = 0.7;
  double straight = 0.0;

  double Eval(double w, double wall_top) const {
    const double hc = contour * wall_top;
    double s;
    if (w <= hc) {
      s = std::max(0.3, 1.0 - (1.0 - cervical) * Square((hc - w) / hc));
    } else {
      const double tau = std::min(1.0, (w - hc) / (wall_top - hc));
      const double c = std::cos(0.5 * kPi * tau);
      s = rim + (1.0 - rim) * ((1.0 - straight) * c * c + straight * (1.0 - std::pow(tau, 1.6)));
    }
    return max_mm * s;
  }
};

// A cusp of the occlusal surface: centre (normalised coordinates of the occlusal table,
// u mesial, v buccal, each in [−1, 1]), height, widths, and the exponent of its
// generalised Gaussian exp(−d^power) (2 rounded, lower pointed).
struct Cusp {
  double u, v;
  double height_mm;
  double su, sv;
  double power;
};
// A fissure: a groove along a segment (normalised coordinates), Gaussian cross-section.
struct Groove {
  double u0, v0, u1, v1;
  double depth_mm;
  double width_mm;
};

struct CrownShape {
  Kind kind = Kind::kMolar1;
  double height_mm = 7.5;  ///< cervical line → highest point.
  double exponent = 2.5;   ///< superellipse exponent of the cross-sections.
  Profile md, buccal, lingual;
  double fossa = 0.0;        ///< lingual fossa depth, fraction of the lingual half-width.
  double dome_mm = 0.6;      ///< height of the rounded occlusal table over the wall top.
  double dome_power = 5.0;   ///< q(ρ) = 1 − ρ^p: the shoulder's shape.
  std::vector<Cusp> cusps;   ///< in the order of DentalTooth::cusp_tips.
  std::vector<Cusp> ridges;  ///< marginal ridges (bumps that are not cusps).
  std::vector<Groove> grooves;
  int reference_cusp = 0;  ///< index into cusps; incisors: none.
  double root_mm = 1.5;    ///< buried root stump below the cervical line.
  double root_dome_mm = 0.6;
  double wall_top = 5.0;  ///< top of the axial wall, derived from height_mm.
  // A crown preparation instead of the crown.
  bool prepared = false;
  double margin_mm = 1.0;
  double chamfer_mm = 1.0;
  double taper = std::tan(Radians(6.0));
  double stump_top_mm = 4.0;
  double stump_dome_mm = 0.8;

  double RimA() const { return md.max_mm * md.rim; }
  double RimB(double v_sign) const {
    return v_sign >= 0.0 ? buccal.max_mm * buccal.rim : lingual.max_mm * lingual.rim;
  }
};

bool IsIncisor(Kind k) { return k == Kind::kCentral || k == Kind::kLateral; }
bool IsAnterior(Kind k) { return IsIncisor(k) || k == Kind::kCanine; }

double SuperCos(double angle, double e) {
  const double c = std::cos(angle);
  return std::copysign(std::pow(std::abs(c), e), c);
}
double SuperSin(double angle, double e) {
  const double s = std::sin(angle);
  return std::copysign(std::pow(std::abs(s), e), s);
}

// The lingual fossa's weight at height fraction h of the wall: 0 below 0.3 and above 0.95.
double FossaWindow(double h) {
  if (h <= 0.3 || h >= 0.95) return 0.0;
  return Square(std::sin(kPi * (h - 0.3) / 0.65));
}

// The cross-section outline at height w, angle in radians (0 mesial, π/2 buccal).
Eigen::Vector2d Outline(const CrownShape& c, double angle, double w) {
  const double e = 2.0 / c.exponent;
  const double cs = SuperCos(angle, e), sn = SuperSin(angle, e);
  const double a = c.md.Eval(w, c.wall_top);
  if (sn >= 0.0) return {a * cs, c.buccal.Eval(w, c.wall_top) * sn};
  const double k = 1.0 - cs * cs;
  const double fossa = c.fossa * FossaWindow(w / c.wall_top) * k * k;
  return {a * cs, c.lingual.Eval(w, c.wall_top) * sn * (1.0 - fossa)};
}

double SegmentDistance(const Eigen::Vector2d& p,
                       const Eigen::Vector2d& a,
                       const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - a - t * ab).norm();
}

// Normalised occlusal-table coordinates → tooth (u, v), mm.
Eigen::Vector2d TableToMm(const CrownShape& c, double un, double vn) {
  return {un * c.RimA(), vn * c.RimB(vn)};
}

// Height of the occlusal surface above the wall top at normalised (un, vn): the rounded
// table q(ρ)·(dome + ridge + cusps − grooves), 0 on and outside the rim (ρ >= 1).
double TableHeight(const CrownShape& c, double un, double vn) {
  const double rho = std::pow(
      std::pow(std::abs(un), c.exponent) + std::pow(std::abs(vn), c.exponent), 1.0 / c.exponent);
  if (rho >= 1.0) return 0.0;
  const double q = 1.0 - std::pow(rho, c.dome_power);
  double f = c.dome_mm;
  for (const std::vector<Cusp>* bumps : {&c.cusps, &c.ridges}) {
    for (const Cusp& k : *bumps) {
      const double d2 = Square((un - k.u) / k.su) + Square((vn - k.v) / k.sv);
      f += k.height_mm * std::exp(-std::pow(d2, 0.5 * k.power));
    }
  }
  if (!c.grooves.empty()) {
    const Eigen::Vector2d p = TableToMm(c, un, vn);
    for (const Groove& g : c.grooves) {
      const double d =
          SegmentDistance(p, TableToMm(c, g.u0, g.v0), TableToMm(c, g.u1, g.v1)) / g.width_mm;
      f -= g.depth_mm * std::exp(-0.5 * d * d);
    }
  }
  return q * std::max(f, 0.0);
}

// Hill-climbs TableHeight from `start` (normalised), at most `reach` away from it; `fixed_u`
// keeps un.
Eigen::Vector2d ClimbTable(const CrownShape& c, Eigen::Vector2d x, double reach, bool fixed_u) {
  const Eigen::Vector2d start = x;
  double best = TableHeight(c, x.x(), x.y());
  const Eigen::Vector2d steps[4] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
  for (double h = 0.05; h > 1e-6;) {
    bool improved = false;
    for (int k = fixed_u ? 2 : 0; k < 4; ++k) {
      const Eigen::Vector2d y = x + h * steps[k];
      if ((y - start).norm() > reach) continue;
      const double v = TableHeight(c, y.x(), y.y());
      if (v > best) {
        best = v;
        x = y;
        improved = true;
        break;
      }
    }
    if (!improved) h *= 0.5;
  }
  return x;
}

// The crown shape of a tooth of `kind` with crown dimensions `size`; sets wall_top so that
// the highest point is at size.height_mm.
CrownShape MakeCrownShape(Jaw jaw, Kind kind, const CrownSize& size) {
  CrownShape c;
  c.kind = kind;
  c.height_mm = size.height_mm;
  const double a = 0.5 * size.mesio_distal_mm, b = 0.5 * size.bucco_lingual_mm;
  const bool upper = jaw == Jaw::kUpper;
  auto profile = [](double max, double cervical, double contour, double rim, double straight) {
    Profile p;
    p.max_mm = max;
    p.cervical = cervical;
    p.contour = contour;
    p.rim = rim;
    p.straight = straight;
    return p;
  };
  switch (kind) {
    case Kind::kCentral:
    case Kind::kLateral:
      // Shovel-shaped: a labial face converging to a thin incisal edge, a lingual fossa
      // between marginal ridges above the cingulum; contact areas in the incisal third.
      c.exponent = upper ? 2.4 : 2.3;
      // Rounded incisal angles: the mesio-distal width converges over the incisal fifth.
      c.md = profile(a,
                     upper ? (kind == Kind::kCentral ? 0.82 : 0.77) : 0.7,
                     0.75,
                     upper ? (kind == Kind::kCentral ? 0.84 : 0.8) : 0.9,
                     1.0);
      c.buccal = profile(b, 0.88, 0.22, upper ? 0.15 : 0.13, 1.0);
      c.lingual = profile(b, 0.85, 0.2, upper ? 0.1 : 0.17, 0.6);
      c.fossa = upper ? 0.35 : 0.15;
      c.dome_mm = 0.35;
      c.dome_power = 4.0;
      break;
    case Kind::kCanine:
      // One pointed cusp, its mesial and distal cusp ridges sloping to the contact areas.
      c.exponent = 2.2;
      c.md = profile(a, 0.73, 0.7, 0.85, 1.0);
      c.buccal = profile(b, 0.9, 0.28, 0.5, 1.0);
      c.lingual = profile(b, 0.85, 0.22, upper ? 0.4 : 0.35, 1.0);
      c.fossa = upper ? 0.2 : 0.1;
      c.dome_mm = 0.5;
      c.dome_power = 4.0;
      c.cusps = {{0.05, 0.15, 2.6, 0.8, 0.9, 1.4}};
      break;
    case Kind::kPremolar1:
    case Kind::kPremolar2: {
      // A buccal and a lingual cusp with a mesio-distal fissure between them.
      c.exponent = 2.3;
      c.md = profile(a, 0.72, 0.72, 0.85, 1.0);
      c.buccal = profile(b, 0.9, 0.3, 0.62, 1.0);
      c.lingual = profile(b, 0.9, 0.5, upper ? 0.6 : 0.5, 1.0);
      c.dome_mm = 0.4;
      c.dome_power = 6.0;
      c.ridges = {{0.75, 0.0, 0.9, 0.14, 0.5, 2.0}, {-0.75, 0.0, 0.9, 0.14, 0.5, 2.0}};
      const bool first = kind == Kind::kPremolar1;
      if (upper) {
        c.cusps = {{0.0, 0.5, 2.1, 0.5, 0.4, 1.8}, {0.05, -0.5, first ? 1.6 : 2.0, 0.45, 0.4, 1.8}};
        c.grooves = {{-0.65, 0.0, 0.65, 0.0, 0.4, 0.18}};
      } else if (first) {
        c.cusps = {{0.0, 0.35, 2.4, 0.55, 0.45, 1.8}, {0.0, -0.55, 0.8, 0.35, 0.3, 1.8}};
        c.grooves = {{-0.5, -0.1, 0.5, -0.1, 0.3, 0.18}};
      } else {
        c.cusps = {{0.0, 0.45, 2.0, 0.5, 0.4, 1.8}, {0.0, -0.5, 1.6, 0.45, 0.4, 1.8}};
        c.grooves = {{-0.65, 0.0, 0.65, 0.0, 0.4, 0.18}};
      }
      break;
    }
    case Kind::kMolar1:
    case Kind::kMolar2: {
      // Four cusps (upper; lower second) or five (lower first) around a central fossa,
      // fissures between them; contact areas at the occlusal third.
      c.exponent = 2.7;
      c.md = profile(a, 0.78, 0.8, 0.88, 1.0);
      c.buccal = profile(b, 0.92, 0.25, upper ? 0.7 : 0.65, 1.0);
      c.lingual = profile(b, 0.9, 0.45, upper ? 0.7 : 0.72, 1.0);
      c.dome_mm = 0.4;
      c.dome_power = 6.0;
      c.ridges = {{0.8, 0.0, 1.0, 0.12, 0.45, 2.0}, {-0.8, 0.0, 1.0, 0.12, 0.45, 2.0}};
      const bool first = kind == Kind::kMolar1;
      if (upper) {
        c.cusps = {{0.45, 0.5, 2.0, 0.33, 0.36, 1.8},
                   {-0.45, 0.5, 1.8, 0.33, 0.36, 1.8},
                   {0.4, -0.42, 2.1, 0.4, 0.4, 1.8},
                   {-0.5, -0.5, first ? 1.4 : 1.0, 0.3, 0.32, 1.8}};
        c.grooves = {{0.62, 0.0, -0.62, -0.05, 0.4, 0.18},
                     {0.0, 0.0, 0.0, 0.8, 0.35, 0.16},
                     {-0.15, -0.1, -0.12, -0.85, 0.35, 0.16}};
      } else if (first) {
        c.cusps = {{0.55, 0.45, 1.7, 0.3, 0.34, 1.8},
                   {0.0, 0.5, 1.65, 0.3, 0.34, 1.8},
                   {-0.6, 0.35, 1.3, 0.25, 0.3, 1.8},
                   {0.5, -0.5, 2.1, 0.32, 0.34, 1.8},
                   {-0.35, -0.5, 2.0, 0.32, 0.34, 1.8}};
        c.grooves = {{0.7, 0.0, -0.7, 0.0, 0.4, 0.18},
                     {0.27, 0.02, 0.3, 0.85, 0.35, 0.16},
                     {-0.32, 0.05, -0.36, 0.8, 0.3, 0.16},
                     {0.08, 0.0, 0.08, -0.85, 0.35, 0.16}};
      } else {
        c.cusps = {{0.45, 0.48, 1.7, 0.33, 0.36, 1.8},
                   {-0.45, 0.48, 1.6, 0.33, 0.36, 1.8},
                   {0.45, -0.5, 2.0, 0.33, 0.36, 1.8},
                   {-0.45, -0.5, 1.9, 0.33, 0.36, 1.8}};
        c.grooves = {{0.65, 0.0, -0.65, 0.0, 0.4, 0.18},
                     {0.0, 0.0, 0.0, 0.85, 0.35, 0.16},
                     {0.0, 0.0, 0.0, -0.85, 0.35, 0.16}};
      }
      break;
    }
  }
  // The wall top: the highest point of the occlusal table lands at height_mm.
  double best = 0.0;
  Eigen::Vector2d best_at = Eigen::Vector2d::Zero();
  constexpr int kGrid = 60;
  for (int i = -kGrid; i <= kGrid; ++i) {
    for (int j = -kGrid; j <= kGrid; ++j) {
      const double h =
          TableHeight(c, static_cast<double>(i) / kGrid, static_cast<double>(j) / kGrid);
      if (h > best) {
        best = h;
        best_at = Eigen::Vector2d(i, j) / kGrid;
      }
    }
  }
  best_at = ClimbTable(c, best_at, 0.1, false);
  c.wall_top = c.height_mm - TableHeight(c, best_at.x(), best_at.y());
  return c;
}

// A point of the crown surface (tooth coordinates): θ ∈ [0, 1) around, t ∈ [0, 1] from the
// bottom of the root stump (0) up the axial wall to the centre of the occlusal table (1).
Eigen::Vector3d CrownPoint(const CrownShape& c, double theta, double t) {
  const double angle = 2.0 * kPi * theta;
  const double bottom = -c.root_mm;
  constexpr double kBottomEnd = 0.12, kWallEnd = 0.6;
  if (t <= kBottomEnd) {
    const double tau = 0.5 * kPi * t / kBottomEnd;
    const Eigen::Vector2d o = std::sin(tau) * Outline(c, angle, bottom);
    return {o.x(), o.y(), bottom - c.root_dome_mm * std::cos(tau)};
  }
  if (t <= kWallEnd) {
    const double w = bottom + (c.wall_top - bottom) * (t - kBottomEnd) / (kWallEnd - kBottomEnd);
    const Eigen::Vector2d o = Outline(c, angle, w);
    return {o.x(), o.y(), w};
  }
  const double rho = std::sin(0.5 * kPi * (1.0 - t) / (1.0 - kWallEnd));
  const double e = 2.0 / c.exponent;
  const double un = rho * SuperCos(angle, e), vn = rho * SuperSin(angle, e);
  const Eigen::Vector2d o = TableToMm(c, un, vn);
  return {o.x(), o.y(), c.wall_top + TableHeight(c, un, vn)};
}

// The preparation's cross-section inset by d from the crown's outline at the margin.
Eigen::Vector2d StumpOutline(const CrownShape& c, double angle, double d) {
  const double e = 2.0 / c.exponent;
  const double cs = SuperCos(angle, e), sn = SuperSin(angle, e);
  const double m = c.margin_mm;
  const double a = c.md.Eval(m, c.wall_top) - d;
  const double b = sn >= 0.0 ? c.buccal.Eval(m, c.wall_top) - d : c.lingual.Eval(m, c.wall_top) - d;
  return {a * cs, b * sn};
}

// A point of a crown preparation: the original root and cervical wall up to the margin, a
// chamfer (a quarter circle of radius chamfer_mm curving inward and up), the axial wall
// tapered inward, a rounded flat top at stump_top_mm.
Eigen::Vector3d StumpPoint(const CrownShape& c, double theta, double t) {
  const double angle = 2.0 * kPi * theta;
  const double bottom = -c.root_mm;
  constexpr double kBottomEnd = 0.1, kWallEnd = 0.3, kChamferEnd = 0.42, kAxialEnd = 0.7;
  const double wall_top = c.stump_top_mm - c.stump_dome_mm;
  const double axial_start = c.margin_mm + c.chamfer_mm;
  const double top_inset = c.chamfer_mm + c.taper * (wall_top - axial_start);
  if (t <= kBottomEnd) {
    const double tau = 0.5 * kPi * t / kBottomEnd;
    const Eigen::Vector2d o = std::sin(tau) * Outline(c, angle, bottom);
    return {o.x(), o.y(), bottom - c.root_dome_mm * std::cos(tau)};
  }
  if (t <= kWallEnd) {
    const double w = bottom + (c.margin_mm - bottom) * (t - kBottomEnd) / (kWallEnd - kBottomEnd);
    const Eigen::Vector2d o = Outline(c, angle, w);
    return {o.x(), o.y(), w};
  }
  if (t <= kChamferEnd) {
    const double alpha = 0.5 * kPi * (t - kWallEnd) / (kChamferEnd - kWallEnd);
    const Eigen::Vector2d o = StumpOutline(c, angle, c.chamfer_mm * std::sin(alpha));
    return {o.x(), o.y(), c.margin_mm + c.chamfer_mm * (1.0 - std::cos(alpha))};
  }
  if (t <= kAxialEnd) {
    const double w =
        axial_start + (wall_top - axial_start) * (t - kChamferEnd) / (kAxialEnd - kChamferEnd);
    const Eigen::Vector2d o = StumpOutline(c, angle, c.chamfer_mm + c.taper * (w - axial_start));
    return {o.x(), o.y(), w};
  }
  const double tau = 0.5 * kPi * (1.0 - t) / (1.0 - kAxialEnd);
  const double rho = std::sin(tau);
  const Eigen::Vector2d o = rho * StumpOutline(c, angle, top_inset);
  return {o.x(), o.y(), wall_top + c.stump_dome_mm * std::sqrt(1.0 - std::pow(rho, 4.0))};
}

// The crown (or preparation) mesh in tooth coordinates at edge length `spacing` (3× on the
// buried root stump).
TriangleMesh MakeCrownMesh(const CrownShape& c, double spacing) {
  const double bottom = -c.root_mm;
  if (c.prepared) {
    auto position = [&c](double theta, double t) { return StumpPoint(c, theta, t); };
    auto local = [&c, spacing, bottom](double t) {
      if (t <= 0.1) return 3.0 * spacing;
      if (t >= 0.3) return spacing;
      const double w = bottom + (c.margin_mm - bottom) * (t - 0.1) / 0.2;
      return spacing * (1.0 + 2.0 * SmoothStep(-w));
    };
    return MakeRingSurface(position, local);
  }
  auto position = [&c](double theta, double t) { return CrownPoint(c, theta, t); };
  auto local = [&c, spacing, bottom](double t) {
    if (t <= 0.12) return 3.0 * spacing;
    if (t >= 0.6) return spacing;
    const double w = bottom + (c.wall_top - bottom) * (t - 0.12) / 0.48;
    return spacing * (1.0 + 2.0 * SmoothStep(-w));
  };
  return MakeRingSurface(position, local);
}

// ---------------------------------------------------------------------------------------
// The arch.

// The beta-function arch form as an arc-length parametrised curve in the xy plane: s = 0 at
// the apex, s > 0 towards +x; straight along its end tangents beyond the ends.
class ArchCurve {
 public:
  explicit ArchCurve(const ArchForm& form) {
    constexpr int kSamples = 8001;
    const double half = 0.5 * form.width_mm;
    for (int i = 0; i < kSamples; ++i) {
      const double phi = -0.5 * kPi + kPi * i / (kSamples - 1);
      const double x = half * std::sin(phi);
      const double r = std::max(0.0, 1.0 - Square(x / half));
      points_.emplace_back(x, form.depth_mm * (std::pow(r, 0.8) - 1.0));
    }
    s_.resize(kSamples);
    s_[0] = 0.0;
    for (int i = 1; i < kSamples; ++i) s_[i] = s_[i - 1] + (points_[i] - points_[i - 1]).norm();
    const double mid = s_[kSamples / 2];
    for (double& s : s_) s -= mid;
    for (int i = 0; i < kSamples; ++i) {
      const int a = std::max(0, i - 1), b = std::min(kSamples - 1, i + 1);
      tangents_.push_back((points_[b] - points_[a]).normalized());
    }
  }
  Eigen::Vector3d Point(double s) const {
    const auto [i, f] = Locate(s);
    Eigen::Vector2d p;
    if (s < s_.front()) {
      p = points_.front() + (s - s_.front()) * tangents_.front();
    } else if (s > s_.back()) {
      p = points_.back() + (s - s_.back()) * tangents_.back();
    } else {
      p = (1.0 - f) * points_[i] + f * points_[i + 1];
    }
    return Eigen::Vector3d(p.x(), p.y(), 0.0) - offset_;
  }
  /// Unit tangent towards increasing s.
  Eigen::Vector3d Tangent(double s) const {
    const auto [i, f] = Locate(s);
    const Eigen::Vector2d t = ((1.0 - f) * tangents_[i] + f * tangents_[i + 1]).normalized();
    return {t.x(), t.y(), 0.0};
  }
  /// Unit normal in the xy plane, pointing out of the arch (buccal): z × tangent.
  Eigen::Vector3d Normal(double s) const { return Eigen::Vector3d::UnitZ().cross(Tangent(s)); }
  void Shift(const Eigen::Vector3d& offset) { offset_ += offset; }

 private:
  std::pair<size_t, double> Locate(double s) const {
    if (s <= s_.front()) return {0, 0.0};
    if (s >= s_.back()) return {s_.size() - 2, 1.0};
    const size_t i = std::upper_bound(s_.begin(), s_.end(), s) - s_.begin() - 1;
    return {i, (s - s_[i]) / (s_[i + 1] - s_[i])};
  }
  std::vector<Eigen::Vector2d> points_;
  std::vector<Eigen::Vector2d> tangents_;
  std::vector<double> s_;
  Eigen::Vector3d offset_ = Eigen::Vector3d::Zero();
};

// One of the 14 places of an arch, with or without its tooth.
struct Slot {
  int fdi = 0;
  Kind kind = Kind::kCentral;
  int side = 1;  ///< sign of s on this side of the arch.
  bool present = true;
  bool prepared = false;
  double margin_mm = 0.0;  ///< prepared: the margin's height above the cervical line.
  CrownSize size;
  CrownShape shape;  ///< the natural crown (placement, landmarks).
  // Draws.
  double buccal_offset_mm = 0.0, vertical_offset_mm = 0.0;
  double rotation_rad = 0.0, torque_rad = 0.0, tip_rad = 0.0;
  Setting setting{};
  // Landmarks, tooth coordinates.
  std::vector<Eigen::Vector3d> tips;
  Eigen::Vector3d reference = Eigen::Vector3d::Zero();
  Eigen::Vector3d occlusal_centre = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> mesial_points, distal_points;  ///< coarse, above the cervical line.
  // Pose: jaw = linear·(u, v, w) + position.
  double s = 0.0;
  Eigen::Matrix3d linear = Eigen::Matrix3d::Identity();
  Eigen::Vector3d position = Eigen::Vector3d::Zero();

  Eigen::Vector3d ToJaw(const Eigen::Vector3d& local) const { return linear * local + position; }
};

// Places `slot` at arch parameter s: its orientation from the arch tangent, the drawn
// rotations and offsets, its reference point at the arch's height for its position.
void PoseSlot(const ArchCurve& curve, double s, Slot* slot) {
  slot->s = s;
  const Eigen::Vector3d tangent = curve.Tangent(s), normal = curve.Normal(s);
  Eigen::Matrix3d base;
  base.col(0) = -slot->side * tangent;  // mesial: towards the midline
  base.col(1) = normal;
  base.col(2) = Eigen::Vector3d::UnitZ();
  const double torque = Radians(slot->setting.torque_deg) + slot->torque_rad;
  const double tip = Radians(slot->setting.tip_deg) + slot->tip_rad;
  const Eigen::Matrix3d local = (Eigen::AngleAxisd(slot->rotation_rad, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(-torque, Eigen::Vector3d::UnitX()) *
                                 Eigen::AngleAxisd(tip, Eigen::Vector3d::UnitY()))
                                    .toRotationMatrix();
  slot->linear = base * local;
  Eigen::Vector3d p = curve.Point(s) + slot->buccal_offset_mm * normal;
  const double reference_z = (slot->linear * slot->reference).z();
  p.z() = slot->setting.height_mm + slot->vertical_offset_mm - reference_z;
  slot->position = p;
}

// max over directions d near d0 of [min_b b·d − max_a a·d]: the distance between the
// convex hulls of the two point sets (negative: their penetration depth).
double HullGap(const std::vector<Eigen::Vector3d>& a,
               const std::vector<Eigen::Vector3d>& b,
               const Eigen::Vector3d& d0) {
  const Eigen::Vector3d e1 = d0.unitOrthogonal(), e2 = d0.cross(e1);
  auto separation = [&](double alpha, double beta) {
    const Eigen::Vector3d d = (d0 + alpha * e1 + beta * e2).normalized();
    double max_a = -std::numeric_limits<double>::infinity();
    double min_b = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& p : a) max_a = std::max(max_a, p.dot(d));
    for (const Eigen::Vector3d& q : b) min_b = std::min(min_b, q.dot(d));
    return min_b - max_a;
  };
  double alpha = 0.0, beta = 0.0, best = separation(0.0, 0.0);
  const double steps[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
  for (double h = 0.2; h > 1e-4;) {
    bool improved = false;
    for (const auto& step : steps) {
      const double v = separation(alpha + h * step[0], beta + h * step[1]);
      if (v > best) {
        best = v;
        alpha += h * step[0];
        beta += h * step[1];
        improved = true;
        break;
      }
    }
    if (!improved) h *= 0.5;
  }
  return best;
}

std::vector<Eigen::Vector3d> ToJaw(const Slot& slot, const std::vector<Eigen::Vector3d>& local) {
  std::vector<Eigen::Vector3d> out;
  out.reserve(local.size());
  for (const Eigen::Vector3d& p : local) out.push_back(slot.ToJaw(p));
  return out;
}

Eigen::Vector3d CrownCentre(const Slot& slot) {
  return slot.ToJaw(Eigen::Vector3d(0.0, 0.0, 0.5 * slot.size.height_mm));
}

// Moves `slot` along the arch (from s0) until the hull gap between its mesial side and the
// facing points of its placed neighbour, `fixed`, is `gap`.
void PlaceAgainst(const ArchCurve& curve,
                  const std::vector<Eigen::Vector3d>& fixed,
                  const Eigen::Vector3d& fixed_centre,
                  double gap,
                  double s0,
                  Slot* slot) {
  double s = s0;
  for (int iteration = 0; iteration < 12; ++iteration) {
    PoseSlot(curve, s, slot);
    const std::vector<Eigen::Vector3d> own = ToJaw(*slot, slot->mesial_points);
    const Eigen::Vector3d d0 = (CrownCentre(*slot) - fixed_centre).normalized();
    const double error = gap - HullGap(fixed, own, d0);
    s += slot->side * error;
    if (std::abs(error) < 1e-5) break;
  }
  PoseSlot(curve, s, slot);
}

// Landmarks and contact samples of a slot's natural crown.
void PrepareSlot(Slot* slot) {
  const CrownShape& c = slot->shape;
  auto table_point = [&c](const Eigen::Vector2d& n) {
    const Eigen::Vector2d o = TableToMm(c, n.x(), n.y());
    return Eigen::Vector3d(o.x(), o.y(), c.wall_top + TableHeight(c, n.x(), n.y()));
  };
  slot->tips.clear();
  if (IsIncisor(c.kind)) {
    slot->tips.push_back(table_point(ClimbTable(c, Eigen::Vector2d::Zero(), 0.5, true)));
    slot->reference = slot->tips.front();
  } else {
    for (const Cusp& k : c.cusps) {
      slot->tips.push_back(table_point(ClimbTable(c, Eigen::Vector2d(k.u, k.v), 0.25, false)));
    }
    slot->reference = slot->tips[c.reference_cusp];
  }
  slot->occlusal_centre = table_point(Eigen::Vector2d::Zero());
  // Contact samples: the crown at 0.25 mm, above the cervical line, each half.
  const TriangleMesh coarse = MakeCrownMesh(c, 0.25);
  slot->mesial_points.clear();
  slot->distal_points.clear();
  const double a = c.md.max_mm;
  for (const Eigen::Vector3f& v : coarse.vertices) {
    if (v.z() < 0.0) continue;
    if (v.x() > 0.3 * a) slot->mesial_points.push_back(v.cast<double>());
    if (v.x() < -0.3 * a) slot->distal_points.push_back(v.cast<double>());
  }
}

// ---------------------------------------------------------------------------------------
// The gingiva.

constexpr double kGingivaThicknessMm = 1.0;  // beyond the crown's cervical contour
constexpr double kMarginAboveCervicalMm = 0.8;
constexpr double kPreparationClearanceMm = 0.5;  // gingiva below a preparation's margin
constexpr double kVestibuleDepthMm = 9.0;        // base of the ridge below the cervical line
constexpr double kRidgeExponent = 4.0;
constexpr double kRidgeEndMm = 3.5;        // ridge beyond the last tooth slot
constexpr double kPalateJunction = -0.62;  // ψ/(π/2) where the upper ridge meets the palate

struct RidgeSection {
  double buccal_mm;   ///< extent along the arch normal, buccal.
  double lingual_mm;  ///< extent, lingual.
  double crest_z;
  double base_z;
  double papilla_mm = 0.0;  ///< interdental papilla over the crest, fading down the sides.
};

class Ridge {
 public:
  Ridge(const ArchCurve& curve, const std::vector<Slot>& slots) : curve_(curve), slots_(slots) {
    for (const Slot& slot : slots) {
      const double lo = slot.s - 0.5 * slot.size.mesio_distal_mm;
      const double hi = slot.s + 0.5 * slot.size.mesio_distal_mm;
      s_min_ = std::min(s_min_, lo);
      s_max_ = std::max(s_max_, hi);
    }
    // Papillae between neighbouring teeth that are both present.
    for (size_t i = 0; i + 1 < slots.size(); ++i) {
      const Slot& a = slots[i];
      const Slot& b = slots[i + 1];
      if (!a.present || !b.present || a.prepared || b.prepared) continue;
      const double end_a = a.s + (a.s < b.s ? 1.0 : -1.0) * 0.5 * a.size.mesio_distal_mm;
      const double end_b = b.s + (b.s < a.s ? 1.0 : -1.0) * 0.5 * b.size.mesio_distal_mm;
      const bool anterior = IsAnterior(a.kind) && IsAnterior(b.kind);
      papillae_.push_back({0.5 * (end_a + end_b), anterior ? 2.2 : 1.6});
    }
  }
  double SMin() const { return s_min_ - kRidgeEndMm; }
  double SMax() const { return s_max_ + kRidgeEndMm; }

  RidgeSection Section(double s) const {
    double weight = 0.0, cervical = 0.0, buccal = 0.0, lingual = 0.0, crest = 0.0;
    for (const Slot& slot : slots_) {
      const double w = std::exp(-Square((s - slot.s) / (0.45 * slot.size.mesio_distal_mm)));
      if (w < 1e-12) continue;
      const CrownShape& c = slot.shape;
      const double level = kMarginAboveCervicalMm;
      const double bb =
          slot.present ? c.buccal.Eval(level, c.wall_top) : c.buccal.Eval(0.0, c.wall_top) - 0.5;
      const double bl =
          slot.present ? c.lingual.Eval(level, c.wall_top) : c.lingual.Eval(0.0, c.wall_top) - 0.5;
      const double cej = slot.position.z();
      const double extent = slot.buccal_offset_mm + bb + kGingivaThicknessMm;
      double top;
      if (!slot.present) {
        top = cej - 0.5;  // the edentulous ridge
      } else if (slot.prepared) {
        top = cej + slot.margin_mm - kPreparationClearanceMm;  // the margin stays free
      } else {
        // The crest such that the ridge meets the crown's buccal contour at the margin
        // height: z(o) = base + (crest − base)·(1 − (o/E)^n)^(1/n).
        const double ratio = std::clamp((slot.buccal_offset_mm + bb) / extent, 0.0, 0.99);
        const double frac = std::pow(1.0 - std::pow(ratio, kRidgeExponent), 1.0 / kRidgeExponent);
        const double base = cej - kVestibuleDepthMm;
        top = base + (cej + kMarginAboveCervicalMm - base) / frac;
      }
      weight += w;
      cervical += w * cej;
      buccal += w * extent;
      lingual += w * (-slot.buccal_offset_mm + bl + kGingivaThicknessMm);
      crest += w * top;
    }
    if (weight <= 0.0) {  // far beyond the ends: the nearest slot
      const Slot& slot = std::abs(s - slots_.front().s) < std::abs(s - slots_.back().s)
                             ? slots_.front()
                             : slots_.back();
      return Section(slot.s);
    }
    cervical /= weight;
    buccal /= weight;
    lingual /= weight;
    RidgeSection r;
    r.base_z = cervical - kVestibuleDepthMm;
    r.crest_z = crest / weight;
    for (const auto& [at, height] : papillae_) {
      r.papilla_mm += height * std::exp(-Square((s - at) / 1.0));
    }
    r.buccal_mm = buccal;
    r.lingual_mm = lingual;
    // Beyond the last teeth the ridge rounds off, lower and narrower.
    const double beyond = std::max(s_min_ - s, s - s_max_);
    if (beyond > 0.0) {
      const double f = 1.0 - SmoothStep(beyond / kRidgeEndMm);
      r.crest_z = r.base_z + (r.crest_z - r.base_z) * (0.35 + 0.65 * f);
      r.buccal_mm *= 0.75 + 0.25 * f;
      r.lingual_mm *= 0.75 + 0.25 * f;
    }
    return r;
  }

  // The ridge surface at arch parameter s and profile angle ψ ∈ [−π/2 (lingual base),
  // π/2 (buccal base)].
  Eigen::Vector3d Point(double s, const RidgeSection& r, double psi) const {
    const double e = 2.0 / kRidgeExponent;
    const double sn = SuperSin(psi, e), cs = std::pow(std::abs(std::cos(psi)), e);
    const double o = sn >= 0.0 ? r.buccal_mm * sn : r.lingual_mm * sn;
    Eigen::Vector3d p = curve_.Point(s) + o * curve_.Normal(s);
    p.z() = r.base_z + (r.crest_z - r.base_z) * cs + r.papilla_mm * Square(Square(cs));
    return p;
  }

 private:
  const ArchCurve& curve_;
  const std::vector<Slot>& slots_;
  double s_min_ = std::numeric_limits<double>::infinity();
  double s_max_ = -std::numeric_limits<double>::infinity();
  std::vector<std::pair<double, double>> papillae_;
};

// Profile angles from psi0 to π/2 at ≈ `spacing` along a typical ridge profile.
std::vector<double> ProfileAngles(double psi0, double spacing) {
  RidgeSection typical{5.5, 5.5, 0.0, -10.0, 0.0};
  const double e = 2.0 / kRidgeExponent;
  auto point = [&](double psi) {
    const double sn = SuperSin(psi, e), cs = std::pow(std::abs(std::cos(psi)), e);
    return Eigen::Vector2d(5.5 * sn, typical.base_z + 10.0 * cs);
  };
  constexpr int kFine = 2000;
  std::vector<double> arc(kFine + 1, 0.0);
  for (int i = 1; i <= kFine; ++i) {
    const double p0 = psi0 + (0.5 * kPi - psi0) * (i - 1) / kFine;
    const double p1 = psi0 + (0.5 * kPi - psi0) * i / kFine;
    arc[i] = arc[i - 1] + (point(p1) - point(p0)).norm();
  }
  const int n = std::max(4, static_cast<int>(std::lround(arc.back() / spacing)));
  std::vector<double> angles;
  for (int m = 0, i = 1; m <= n; ++m) {
    const double target = arc.back() * m / n;
    while (i < kFine && arc[i] < target) ++i;
    const double f = std::clamp((target - arc[i - 1]) / (arc[i] - arc[i - 1]), 0.0, 1.0);
    angles.push_back(psi0 + (0.5 * kPi - psi0) * (i - 1 + f) / kFine);
  }
  angles.front() = psi0;
  angles.back() = 0.5 * kPi;
  return angles;
}

using LoopFunction = std::function<Eigen::Vector3d(double p, double r)>;

// Fills the closed loop `outer` (vertex indices, parameters `param` ascending from 0 in
// [0, 1)) with rings shrinking to a centre: point(p, r) is the surface at loop parameter p
// and r from 1 (the loop) to 0 (the centre), the rings ≈ `spacing` apart (at least 6
// vertices) and stitched as in MakeRingSurface. The triangles face `outward` at the centre.
void FillLoop(const std::vector<int>& outer,
              const std::vector<double>& param,
              const LoopFunction& point,
              double spacing,
              const Eigen::Vector3d& outward,
              TriangleMesh* mesh) {
  double ray = 0.0;
  for (int k = 0; k < 64; ++k) {
    const double p = (k + 0.5) / 64.0;
    Eigen::Vector3d previous = point(p, 0.0);
    for (int i = 1; i <= 50; ++i) {
      const Eigen::Vector3d q = point(p, i / 50.0);
      ray += (q - previous).norm();
      previous = q;
    }
  }
  ray /= 64.0;
  const int rings = std::max(2, static_cast<int>(std::lround(ray / spacing)));
  const size_t first_triangle = mesh->triangles.size();
  std::vector<int> ring = outer;
  std::vector<double> ring_param = param;
  for (int k = 1; k < rings; ++k) {
    const double r = 1.0 - static_cast<double>(k) / rings;
    double perimeter = 0.0;
    Eigen::Vector3d previous = point(0.0, r);
    for (int i = 1; i <= 256; ++i) {
      const Eigen::Vector3d q = point(i / 256.0, r);
      perimeter += (q - previous).norm();
      previous = q;
    }
    const int n = std::max(6, static_cast<int>(std::lround(perimeter / spacing)));
    std::vector<int> inner;
    std::vector<double> inner_param;
    for (int m = 0; m < n; ++m) {
      const double p = static_cast<double>(m) / n;
      inner.push_back(static_cast<int>(mesh->vertices.size()));
      inner_param.push_back(p);
      mesh->vertices.push_back(point(p, r).cast<float>());
    }
    StitchRings(ring, ring_param, inner, inner_param, &mesh->triangles);
    ring = std::move(inner);
    ring_param = std::move(inner_param);
  }
  const int c = static_cast<int>(mesh->vertices.size());
  mesh->vertices.push_back(point(0.0, 0.0).cast<float>());
  for (size_t m = 0; m < ring.size(); ++m) {
    mesh->triangles.emplace_back(c, ring[m], ring[(m + 1) % ring.size()]);
  }
  const Eigen::Vector3i& t = mesh->triangles.back();
  const Eigen::Vector3d n =
      (mesh->vertices[t[1]] - mesh->vertices[t[0]])
          .cast<double>()
          .cross((mesh->vertices[t[2]] - mesh->vertices[t[0]]).cast<double>());
  if (n.dot(outward) < 0.0) {
    for (size_t i = first_triangle; i < mesh->triangles.size(); ++i) {
      std::swap(mesh->triangles[i][1], mesh->triangles[i][2]);
    }
  }
}

// Parameters of a closed polyline: its normalised arc length (in xy when `planar`) at each
// vertex, and a function interpolating it at a parameter.
struct LoopParameters {
  std::vector<Eigen::Vector3d> points;
  std::vector<double> arc;  ///< #points + 1, the last the total length.
  std::vector<double> Params() const {
    std::vector<double> p(points.size());
    for (size_t i = 0; i < points.size(); ++i) p[i] = arc[i] / arc.back();
    return p;
  }
  Eigen::Vector3d At(double p) const {
    const size_t n = points.size();
    const double target = p * arc.back();
    const size_t i =
        std::min<size_t>(n - 1, std::upper_bound(arc.begin(), arc.end(), target) - arc.begin() - 1);
    const double f = (target - arc[i]) / std::max(1e-12, arc[i + 1] - arc[i]);
    return (1.0 - f) * points[i] + f * points[(i + 1) % n];
  }
};

LoopParameters MakeLoopParameters(std::vector<Eigen::Vector3d> points, bool planar) {
  LoopParameters loop;
  loop.points = std::move(points);
  const size_t n = loop.points.size();
  loop.arc.assign(n + 1, 0.0);
  for (size_t i = 1; i <= n; ++i) {
    const Eigen::Vector3d d = loop.points[i % n] - loop.points[i - 1];
    loop.arc[i] = loop.arc[i - 1] + (planar ? d.head<2>().norm() : d.norm());
  }
  return loop;
}

// Closes the end of the ridge: the cross-section `profile` (vertex indices, base to base or
// junction to base) and the straight chord back along its base (new vertices, the open
// edge), filled with rings, facing along `outward`.
void CapRidgeEnd(const std::vector<int>& profile,
                 const Eigen::Vector3d& outward,
                 double spacing,
                 TriangleMesh* mesh) {
  std::vector<int> loop = profile;
  std::vector<Eigen::Vector3d> points;
  for (int v : profile) points.push_back(mesh->vertices[v].cast<double>());
  const Eigen::Vector3d a = points.back(), b = points.front();
  const int n = std::max(2, static_cast<int>(std::lround((b - a).norm() / spacing)));
  for (int k = 1; k < n; ++k) {
    points.push_back(a + (b - a) * k / n);
    loop.push_back(static_cast<int>(mesh->vertices.size()));
    mesh->vertices.push_back(points.back().cast<float>());
  }
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points) centre += p;
  centre /= static_cast<double>(points.size());
  const LoopParameters params = MakeLoopParameters(points, false);
  FillLoop(
      loop,
      params.Params(),
      [&](double p, double r) { return Eigen::Vector3d(centre + r * (params.At(p) - centre)); },
      spacing,
      outward,
      mesh);
}

// The palate: a vault over the region bounded by the ridge's lingual junction (`junction`,
// vertex indices in arch order) and a straight posterior border back to its start, meshed in
// rings around a centre at depth `vault_z`, its outer ring sharing the junction's vertices.
void AddPalate(const std::vector<int>& junction,
               double vault_z,
               double spacing,
               TriangleMesh* mesh) {
  // The vault: at the junction its height, falling to vault_z over kPalateWallMm from it
  // (z = vault + (z_j − vault)·(1 − sin(πd/2w)), d the distance in xy), flat beyond; z_j is
  // the junction's height smoothed along it (±4 mm), so that the papillae stay on the ridge.
  constexpr double kPalateWallMm = 10.0;
  const size_t nj = junction.size();
  std::vector<Eigen::Vector3d> line(nj);
  for (size_t i = 0; i < nj; ++i) line[i] = mesh->vertices[junction[i]].cast<double>();
  std::vector<double> along(nj, 0.0), smooth_z(nj);
  for (size_t i = 1; i < nj; ++i)
    along[i] = along[i - 1] + (line[i] - line[i - 1]).head<2>().norm();
  for (size_t i = 0; i < nj; ++i) {
    double sum = 0.0, weight = 0.0;
    for (size_t k = 0; k < nj; ++k) {
      const double w = std::exp(-Square((along[k] - along[i]) / 4.0));
      sum += w * line[k].z();
      weight += w;
    }
    smooth_z[i] = sum / weight;
  }
  auto vault_height = [&](const Eigen::Vector2d& xy) {
    double best = std::numeric_limits<double>::infinity(), z = vault_z;
    for (size_t i = 0; i + 1 < nj; ++i) {
      const Eigen::Vector2d a = line[i].head<2>(), ab = line[i + 1].head<2>() - a;
      const double f = std::clamp((xy - a).dot(ab) / std::max(1e-12, ab.squaredNorm()), 0.0, 1.0);
      const double d = (xy - a - f * ab).squaredNorm();
      if (d < best) {
        best = d;
        z = (1.0 - f) * smooth_z[i] + f * smooth_z[i + 1];
      }
    }
    const double t = std::min(1.0, std::sqrt(best) / kPalateWallMm);
    return vault_z + (z - vault_z) * (1.0 - std::sin(0.5 * kPi * t));
  };
  // The boundary polygon: the junction, then the posterior border (new vertices).
  std::vector<Eigen::Vector3d> boundary = line;
  std::vector<int> boundary_index = junction;
  const Eigen::Vector3d back_a = boundary.back(), back_b = boundary.front();
  const int back_n =
      std::max(2, static_cast<int>(std::lround((back_b - back_a).head<2>().norm() / spacing)));
  for (int k = 1; k < back_n; ++k) {
    const Eigen::Vector2d xy = (back_a + (back_b - back_a) * k / back_n).head<2>();
    boundary.emplace_back(xy.x(), xy.y(), vault_height(xy));
    boundary_index.push_back(static_cast<int>(mesh->vertices.size()));
    mesh->vertices.push_back(boundary.back().cast<float>());
  }
  const LoopParameters loop = MakeLoopParameters(boundary, true);
  // The centre of the rings: midway between the front of the junction and the posterior
  // border.
  double y_front = -std::numeric_limits<double>::infinity(), x_mean = 0.0;
  for (const Eigen::Vector3d& p : boundary) {
    y_front = std::max(y_front, p.y());
    x_mean += p.x();
  }
  x_mean /= static_cast<double>(boundary.size());
  const Eigen::Vector2d centre(x_mean, 0.5 * (y_front + 0.5 * (back_a.y() + back_b.y())));
  FillLoop(
      boundary_index,
      loop.Params(),
      [&](double p, double r) {
        const Eigen::Vector2d xy = centre + r * (loop.At(p).head<2>() - centre);
        return Eigen::Vector3d(xy.x(), xy.y(), vault_height(xy));
      },
      spacing,
      Eigen::Vector3d::UnitZ(),
      mesh);
}

TriangleMesh MakeGingiva(const ArchCurve& curve,
                         const std::vector<Slot>& slots,
                         bool palate,
                         double palate_depth_mm,
                         double spacing) {
  const Ridge ridge(curve, slots);
  const double psi0 = palate ? kPalateJunction * 0.5 * kPi : -0.5 * kPi;
  const std::vector<double> angles = ProfileAngles(psi0, spacing);
  const double s0 = ridge.SMin(), s1 = ridge.SMax();
  const int ns = std::max(2, static_cast<int>(std::lround((s1 - s0) / spacing)) + 1);
  const int np = static_cast<int>(angles.size());
  TriangleMesh mesh;
  mesh.vertices.reserve(static_cast<size_t>(ns) * np);
  for (int i = 0; i < ns; ++i) {
    const double s = s0 + (s1 - s0) * i / (ns - 1);
    const RidgeSection r = ridge.Section(s);
    for (double psi : angles) mesh.vertices.push_back(ridge.Point(s, r, psi).cast<float>());
  }
  auto index = [np](int i, int j) { return i * np + j; };
  // With s along the tangent and ψ from lingual to buccal, (∂s × ∂ψ) faces out of the ridge.
  for (int i = 0; i + 1 < ns; ++i) {
    for (int j = 0; j + 1 < np; ++j) {
      mesh.triangles.emplace_back(index(i, j), index(i + 1, j), index(i, j + 1));
      mesh.triangles.emplace_back(index(i + 1, j), index(i + 1, j + 1), index(i, j + 1));
    }
  }
  std::vector<int> start(np), end(np);
  for (int j = 0; j < np; ++j) {
    start[j] = index(0, j);
    end[j] = index(ns - 1, j);
  }
  CapRidgeEnd(start, -curve.Tangent(s0), spacing, &mesh);
  CapRidgeEnd(end, curve.Tangent(s1), spacing, &mesh);
  if (palate) {
    std::vector<int> junction(ns);
    for (int i = 0; i < ns; ++i) junction[i] = index(i, 0);
    AddPalate(junction, -palate_depth_mm, spacing, &mesh);
  }
  mesh.ComputeVertexNormals();
  return mesh;
}

// Turns the natural crown `shape` of `slot` into its preparation: margin, chamfer (at most
// 35 % of the smallest half-width there), taper and stump height (the crown height less the
// reduction, 2/3 of it for incisors and canines), keeping at least 0.4 mm of half-width at
// the top and 0.5 mm of axial wall.
void Prepare(const DentalArchOptions& options, const Slot& slot, CrownShape* shape) {
  shape->prepared = true;
  shape->margin_mm = slot.margin_mm;
  const double m = shape->margin_mm;
  const double smallest = std::min({shape->md.Eval(m, shape->wall_top),
                                    shape->buccal.Eval(m, shape->wall_top),
                                    shape->lingual.Eval(m, shape->wall_top)});
  shape->chamfer_mm = std::min(options.preparation_chamfer_mm, 0.35 * smallest);
  shape->taper = std::tan(Radians(options.preparation_taper_deg));
  const double reduction = IsAnterior(slot.kind) ? options.preparation_reduction_mm * 2.0 / 3.0
                                                 : options.preparation_reduction_mm;
  const double axial_start = shape->margin_mm + shape->chamfer_mm;
  const double max_wall = shape->taper > 0.0 ? (smallest - 0.4 - shape->chamfer_mm) / shape->taper
                                             : std::numeric_limits<double>::infinity();
  const double top =
      std::min(shape->height_mm - reduction, axial_start + max_wall + shape->stump_dome_mm);
  shape->stump_top_mm = std::max(top, axial_start + 0.5 + shape->stump_dome_mm);
}

// Catmull–Rom spline through `points`, resampled every ≈ `spacing` mm.
std::vector<Eigen::Vector3d> SmoothPolyline(const std::vector<Eigen::Vector3d>& points,
                                            double spacing) {
  std::vector<Eigen::Vector3d> dense;
  const int n = static_cast<int>(points.size());
  for (int i = 0; i + 1 < n; ++i) {
    const Eigen::Vector3d& p0 = points[std::max(0, i - 1)];
    const Eigen::Vector3d& p1 = points[i];
    const Eigen::Vector3d& p2 = points[i + 1];
    const Eigen::Vector3d& p3 = points[std::min(n - 1, i + 2)];
    for (int k = 0; k < 64; ++k) {
      const double t = k / 64.0, t2 = t * t, t3 = t2 * t;
      dense.push_back(0.5 *
                      ((2.0 * p1) + (-p0 + p2) * t + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * t2 +
                       (-p0 + 3.0 * p1 - 3.0 * p2 + p3) * t3));
    }
  }
  dense.push_back(points.back());
  std::vector<double> arc(dense.size(), 0.0);
  for (size_t i = 1; i < dense.size(); ++i) arc[i] = arc[i - 1] + (dense[i] - dense[i - 1]).norm();
  const int m = std::max(1, static_cast<int>(std::lround(arc.back() / spacing)));
  std::vector<Eigen::Vector3d> out;
  for (int k = 0, i = 1; k <= m; ++k) {
    const double target = arc.back() * k / m;
    while (i + 1 < static_cast<int>(dense.size()) && arc[i] < target) ++i;
    const double f =
        std::clamp((target - arc[i - 1]) / std::max(1e-12, arc[i] - arc[i - 1]), 0.0, 1.0);
    out.push_back((1.0 - f) * dense[i - 1] + f * dense[i]);
  }
  return out;
}

}  // namespace

// ---------------------------------------------------------------------------------------

std::string_view JawName(Jaw jaw) { return jaw == Jaw::kUpper ? "upper" : "lower"; }

Jaw ParseJaw(std::string_view name) {
  if (name == "upper") return Jaw::kUpper;
  if (name == "lower") return Jaw::kLower;
  FRINGE_THROW(InvalidArgumentError) << "unknown jaw \"" << name << "\" (expected upper or lower)";
}

std::vector<int> JawTeeth(Jaw jaw) {
  const int right = jaw == Jaw::kUpper ? 10 : 40, left = jaw == Jaw::kUpper ? 20 : 30;
  std::vector<int> teeth;
  for (int p = 7; p >= 1; --p) teeth.push_back(right + p);
  for (int p = 1; p <= 7; ++p) teeth.push_back(left + p);
  return teeth;
}

bool IsToothOf(Jaw jaw, int fdi) { return IsGeneratedTooth(fdi) && JawOfTooth(fdi) == jaw; }

CrownSize NominalCrownSize(int fdi) {
  CheckTooth(fdi);
  return (JawOfTooth(fdi) == Jaw::kUpper ? kUpperSizes : kLowerSizes)[fdi % 10 - 1];
}

std::string_view ToothKindName(int fdi) {
  CheckTooth(fdi);
  return kKindNames[fdi % 10 - 1];
}

bool DentalArchOptions::IsValid(std::string* why) const {
  auto range = [why](const char* name, double value, double lo, double hi, bool open_hi) {
    const bool ok = value >= lo && (open_hi ? value < hi : value <= hi);
    if (ok) return true;
    return Fail(why,
                std::string(name) + ": must be in [" + Num(lo) + ", " + Num(hi) +
                    (open_hi ? ")" : "]") + " (got " + Num(value) + ")");
  };
  if (!range("size_variation", size_variation, 0.0, 0.3, true)) return false;
  if (!range("position_variation_mm", position_variation_mm, 0.0, 0.5, false)) return false;
  if (!range("rotation_variation_deg", rotation_variation_deg, 0.0, 10.0, false)) return false;
  if (!range("preparation_taper_deg", preparation_taper_deg, 0.0, 20.0, false)) return false;
  if (!range("preparation_chamfer_mm", preparation_chamfer_mm, 0.2, 2.0, false)) return false;
  if (!range("preparation_margin_mm", preparation_margin_mm, 0.0, 3.0, false)) return false;
  if (!range("preparation_reduction_mm", preparation_reduction_mm, 1.0, 5.0, false)) return false;
  if (!range("palate_depth_mm", palate_depth_mm, 8.0, 30.0, false)) return false;
  if (!range("contact_gap_mm", contact_gap_mm, 0.0, 0.1, false)) return false;
  if (!range("resolution_mm", resolution_mm, 0.02, 1.0, false)) return false;
  if (!range("gingiva_resolution_mm", gingiva_resolution_mm, 0.02, 2.0, false)) return false;
  auto teeth = [this, why](const char* name, const std::vector<int>& list) {
    for (size_t i = 0; i < list.size(); ++i) {
      if (!IsToothOf(jaw, list[i])) {
        return Fail(why,
                    std::string(name) + ": " + std::to_string(list[i]) + " is not a tooth of the " +
                        std::string(JawName(jaw)) + " jaw (" + JawRange(jaw) + ")");
      }
      if (std::find(list.begin(), list.begin() + i, list[i]) != list.begin() + i) {
        return Fail(why, std::string(name) + ": " + std::to_string(list[i]) + " is listed twice");
      }
    }
    return true;
  };
  if (!teeth("missing", missing) || !teeth("preparations", preparations)) return false;
  for (int fdi : preparations) {
    if (std::find(missing.begin(), missing.end(), fdi) != missing.end()) {
      return Fail(why, "preparations: " + std::to_string(fdi) + " is missing");
    }
  }
  return true;
}

const DentalTooth* DentalArch::Find(int fdi) const {
  for (const DentalTooth& tooth : teeth) {
    if (tooth.fdi == fdi) return &tooth;
  }
  return nullptr;
}

TriangleMesh DentalArch::Combined(std::vector<int>* triangle_labels) const {
  TriangleMesh out;
  if (triangle_labels) triangle_labels->clear();
  auto append = [&](const TriangleMesh& mesh, int label) {
    const int base = static_cast<int>(out.vertices.size());
    out.vertices.insert(out.vertices.end(), mesh.vertices.begin(), mesh.vertices.end());
    out.normals.insert(out.normals.end(), mesh.normals.begin(), mesh.normals.end());
    for (const Eigen::Vector3i& t : mesh.triangles)
      out.triangles.push_back(t + Eigen::Vector3i::Constant(base));
    if (triangle_labels)
      triangle_labels->insert(triangle_labels->end(), mesh.triangles.size(), label);
  };
  for (const DentalTooth& tooth : teeth) append(tooth.mesh, tooth.fdi);
  append(gingiva, 0);
  if (out.normals.size() != out.vertices.size()) out.ComputeVertexNormals();
  return out;
}

DentalArch MakeDentalArch(const DentalArchOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "dental arch options: " << why;
  const Jaw jaw = options.jaw;
  const bool upper = jaw == Jaw::kUpper;
  // s > 0 towards +x: the patient's right for the lower jaw, the left for the upper.
  const int right_side = upper ? -1 : 1;
  ArchCurve curve(upper ? kUpperArch : kLowerArch);

  // The 14 slots in arch order, with all their draws (missing teeth draw too, so that the
  // others do not change).
  NormalSource normal(options.seed);
  std::vector<Slot> slots;
  for (int fdi : JawTeeth(jaw)) {
    Slot slot;
    slot.fdi = fdi;
    const int position = fdi % 10;
    slot.kind = static_cast<Kind>(position - 1);
    const bool right = fdi / 10 == 1 || fdi / 10 == 4;
    slot.side = right ? right_side : -right_side;
    slot.present =
        std::find(options.missing.begin(), options.missing.end(), fdi) == options.missing.end();
    const CrownSize nominal = NominalCrownSize(fdi);
    slot.size.mesio_distal_mm =
        nominal.mesio_distal_mm * (1.0 + options.size_variation * normal.Next());
    slot.size.bucco_lingual_mm =
        nominal.bucco_lingual_mm * (1.0 + options.size_variation * normal.Next());
    slot.size.height_mm = nominal.height_mm * (1.0 + options.size_variation * normal.Next());
    slot.buccal_offset_mm = options.position_variation_mm * normal.Next();
    slot.vertical_offset_mm = options.position_variation_mm * normal.Next();
    slot.rotation_rad = Radians(options.rotation_variation_deg * normal.Next());
    slot.torque_rad = Radians(options.rotation_variation_deg * normal.Next());
    slot.tip_rad = Radians(options.rotation_variation_deg * normal.Next());
    slot.setting = (upper ? kUpperSettings : kLowerSettings)[position - 1];
    slot.shape = MakeCrownShape(jaw, slot.kind, slot.size);
    slot.prepared = std::find(options.preparations.begin(), options.preparations.end(), fdi) !=
                    options.preparations.end();
    slot.margin_mm = std::min(options.preparation_margin_mm, 0.25 * slot.shape.wall_top);
    slots.push_back(std::move(slot));
  }
  tbb::parallel_for(size_t{0}, slots.size(), [&](size_t i) { PrepareSlot(&slots[i]); });

  // Placement from the midline outwards, each tooth in contact with its mesial neighbour.
  auto slot_of = [&slots](int side_sign, int position) -> Slot& {
    for (Slot& slot : slots) {
      if (slot.side == side_sign && slot.fdi % 10 == position) return slot;
    }
    return slots.front();
  };
  const double gap = options.contact_gap_mm;
  {
    Slot& first = slot_of(right_side, 1);
    double s = right_side * 0.5 * (first.size.mesio_distal_mm + gap);
    for (int iteration = 0; iteration < 12; ++iteration) {
      PoseSlot(curve, s, &first);
      double nearest = std::numeric_limits<double>::infinity();
      for (const Eigen::Vector3d& p : first.mesial_points) {
        nearest = std::min(nearest, right_side * first.ToJaw(p).x());
      }
      const double error = 0.5 * gap - nearest;
      s += right_side * error;
      if (std::abs(error) < 1e-5) break;
    }
    PoseSlot(curve, s, &first);
    Slot& other = slot_of(-right_side, 1);
    PlaceAgainst(curve,
                 ToJaw(first, first.mesial_points),
                 CrownCentre(first),
                 gap,
                 -right_side * 0.5 * (other.size.mesio_distal_mm + gap),
                 &other);
  }
  for (int side : {right_side, -right_side}) {
    for (int position = 2; position <= 7; ++position) {
      const Slot& neighbour = slot_of(side, position - 1);
      Slot& slot = slot_of(side, position);
      const double s0 =
          neighbour.s + side * 0.5 * (neighbour.size.mesio_distal_mm + slot.size.mesio_distal_mm);
      PlaceAgainst(
          curve, ToJaw(neighbour, neighbour.distal_points), CrownCentre(neighbour), gap, s0, &slot);
    }
  }
  // The origin: the midpoint between the central incisors' incisal edges.
  const Eigen::Vector3d origin = 0.5 * (slot_of(1, 1).ToJaw(slot_of(1, 1).reference) +
                                        slot_of(-1, 1).ToJaw(slot_of(-1, 1).reference));
  curve.Shift(origin);
  for (Slot& slot : slots) slot.position -= origin;

  DentalArch arch;
  arch.jaw = jaw;
  std::vector<DentalTooth> teeth(slots.size());
  tbb::parallel_for(size_t{0}, slots.size(), [&](size_t i) {
    const Slot& slot = slots[i];
    if (!slot.present) return;
    DentalTooth& tooth = teeth[i];
    tooth.fdi = slot.fdi;
    tooth.kind = kKindNames[static_cast<int>(slot.kind)];
    tooth.size = slot.size;
    CrownShape shape = slot.shape;
    tooth.prepared = slot.prepared;
    if (tooth.prepared) Prepare(options, slot, &shape);
    TriangleMesh local = MakeCrownMesh(shape, options.resolution_mm);
    const bool mirrored = slot.linear.determinant() < 0.0;
    for (Eigen::Vector3f& v : local.vertices) v = slot.ToJaw(v.cast<double>()).cast<float>();
    if (mirrored) {
      for (Eigen::Vector3i& t : local.triangles) std::swap(t[1], t[2]);
    }
    local.ComputeVertexNormals();
    tooth.mesh = std::move(local);
    // The tooth frame: the local axes with x = y × z (u flipped where the slot mirrors).
    Eigen::Matrix3d rotation = slot.linear;
    if (mirrored) rotation.col(0) = -rotation.col(0);
    tooth.jaw_from_tooth.linear() = rotation;
    tooth.jaw_from_tooth.translation() = slot.position;
    if (tooth.prepared) {
      tooth.center = slot.ToJaw(Eigen::Vector3d(0.0, 0.0, 0.5 * shape.stump_top_mm));
      tooth.reference_point = slot.ToJaw(Eigen::Vector3d(0.0, 0.0, shape.stump_top_mm));
    } else {
      tooth.center = slot.ToJaw(Eigen::Vector3d(0.0, 0.0, 0.5 * slot.size.height_mm));
      for (const Eigen::Vector3d& tip : slot.tips) tooth.cusp_tips.push_back(slot.ToJaw(tip));
      tooth.reference_point = slot.ToJaw(slot.reference);
    }
  });
  for (size_t i = 0; i < slots.size(); ++i) {
    if (slots[i].present) arch.teeth.push_back(std::move(teeth[i]));
  }
  arch.gingiva = MakeGingiva(curve,
                             slots,
                             upper && options.palate,
                             options.palate_depth_mm,
                             options.gingiva_resolution_mm);
  std::vector<Eigen::Vector3d> centres;
  for (const Slot& slot : slots) centres.push_back(slot.ToJaw(slot.occlusal_centre));
  arch.arch_curve = SmoothPolyline(centres, 0.5);
  return arch;
}

bool DentalOptics::IsValid(std::string* why) const {
  auto unit = [why](const char* name, double v) {
    return (v >= 0.0 && v <= 1.0) ||
           Fail(why, std::string(name) + ": must be in [0, 1] (got " + Num(v) + ")");
  };
  auto non_negative = [why](const char* name, double v) {
    return (v >= 0.0 && std::isfinite(v)) ||
           Fail(why, std::string(name) + ": must be finite and >= 0 (got " + Num(v) + ")");
  };
  auto positive = [why](const char* name, double v) {
    return (v > 0.0 && std::isfinite(v)) ||
           Fail(why, std::string(name) + ": must be finite and > 0 (got " + Num(v) + ")");
  };
  return unit("enamel_albedo", enamel_albedo) && non_negative("enamel_specular", enamel_specular) &&
         positive("enamel_shininess", enamel_shininess) &&
         unit("enamel_subsurface_fraction", enamel_subsurface_fraction) &&
         non_negative("enamel_subsurface_sigma_mm", enamel_subsurface_sigma_mm) &&
         unit("gingiva_albedo", gingiva_albedo) &&
         non_negative("gingiva_specular", gingiva_specular) &&
         positive("gingiva_shininess", gingiva_shininess) &&
         unit("gingiva_subsurface_fraction", gingiva_subsurface_fraction) &&
         non_negative("gingiva_subsurface_sigma_mm", gingiva_subsurface_sigma_mm);
}

void AddDentalArch(const DentalArch& arch,
                   const Eigen::Isometry3d& scene_from_jaw,
                   const DentalOptics& optics,
                   Scene* scene) {
  FRINGE_CHECK(scene != nullptr) << "AddDentalArch: scene";
  std::string why;
  if (!optics.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "dental optics: " << why;
  auto object = [&](const std::string& name, const TriangleMesh& mesh) {
    Primitive p;
    p.name = name;
    p.kind = PrimitiveKind::kMesh;
    p.mesh = std::make_shared<const TriangleMesh>(mesh);
    p.center = scene_from_jaw.translation();
    p.rotation = scene_from_jaw.linear();
    return p;
  };
  for (const DentalTooth& tooth : arch.teeth) {
    Primitive p = object("tooth_" + std::to_string(tooth.fdi), tooth.mesh);
    p.albedo = optics.enamel_albedo;
    p.specular = optics.enamel_specular;
    p.shininess = optics.enamel_shininess;
    p.subsurface_fraction = optics.enamel_subsurface_fraction;
    p.subsurface_sigma_mm = optics.enamel_subsurface_sigma_mm;
    scene->objects.push_back(std::move(p));
  }
  Primitive g = object("gingiva", arch.gingiva);
  g.albedo = optics.gingiva_albedo;
  g.specular = optics.gingiva_specular;
  g.shininess = optics.gingiva_shininess;
  g.subsurface_fraction = optics.gingiva_subsurface_fraction;
  g.subsurface_sigma_mm = optics.gingiva_subsurface_sigma_mm;
  scene->objects.push_back(std::move(g));
}

namespace {

// Heights of the crowns on a grid in the xy plane: the highest (or lowest) surface point
// over each cell centre.
struct HeightGrid {
  double x0 = 0.0, y0 = 0.0, cell = 0.1;
  int nx = 0, ny = 0;
  std::vector<float> z;  ///< NaN where no crown covers the cell.

  void Rasterize(const TriangleMesh& mesh, const Eigen::Isometry3d& transform, bool highest) {
    std::vector<Eigen::Vector3d> v(mesh.vertices.size());
    for (size_t i = 0; i < v.size(); ++i) v[i] = transform * mesh.vertices[i].cast<double>();
    for (const Eigen::Vector3i& t : mesh.triangles) {
      const Eigen::Vector3d &a = v[t[0]], &b = v[t[1]], &c = v[t[2]];
      const double det = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
      if (std::abs(det) < 1e-14) continue;
      const int i0 = std::max(
          0, static_cast<int>(std::ceil((std::min({a.x(), b.x(), c.x()}) - x0) / cell - 0.5)));
      const int i1 = std::min(
          nx - 1,
          static_cast<int>(std::floor((std::max({a.x(), b.x(), c.x()}) - x0) / cell - 0.5)));
      const int j0 = std::max(
          0, static_cast<int>(std::ceil((std::min({a.y(), b.y(), c.y()}) - y0) / cell - 0.5)));
      const int j1 = std::min(
          ny - 1,
          static_cast<int>(std::floor((std::max({a.y(), b.y(), c.y()}) - y0) / cell - 0.5)));
      for (int j = j0; j <= j1; ++j) {
        const double y = y0 + (j + 0.5) * cell;
        for (int i = i0; i <= i1; ++i) {
          const double x = x0 + (i + 0.5) * cell;
          const double l1 = ((x - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (y - a.y())) / det;
          const double l2 = ((b.x() - a.x()) * (y - a.y()) - (x - a.x()) * (b.y() - a.y())) / det;
          if (l1 < -1e-9 || l2 < -1e-9 || l1 + l2 > 1.0 + 1e-9) continue;
          const float h = static_cast<float>(a.z() + l1 * (b.z() - a.z()) + l2 * (c.z() - a.z()));
          float& cellz = z[static_cast<size_t>(j) * nx + i];
          if (std::isnan(cellz) || (highest ? h > cellz : h < cellz)) cellz = h;
        }
      }
    }
  }
};

}  // namespace

Eigen::Isometry3d OcclusionPose(const DentalArch& upper, const DentalArch& lower) {
  if (upper.jaw != Jaw::kUpper) {
    FRINGE_THROW(InvalidArgumentError)
        << "OcclusionPose: the first arch is a lower jaw (expected upper)";
  }
  if (lower.jaw != Jaw::kLower) {
    FRINGE_THROW(InvalidArgumentError)
        << "OcclusionPose: the second arch is an upper jaw (expected lower)";
  }
  if (upper.teeth.empty() || lower.teeth.empty()) {
    FRINGE_THROW(InvalidArgumentError)
        << "OcclusionPose: the " << (upper.teeth.empty() ? "upper" : "lower")
        << " arch has no tooth";
  }
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::Vector3d(-1.0, 1.0, -1.0).asDiagonal();  // 180° about y
  // Antero-posterior: Class I molars, the upper mesio-buccal cusp over the lower buccal
  // groove (between its mesio-buccal and disto-buccal cusps), averaged over the sides that
  // have both natural first molars; else the incisal overjet that relation gives the nominal
  // arches.
  double shift_y = 0.0;
  int relations = 0;
  for (const auto& [u, l] : {std::pair{16, 46}, std::pair{26, 36}}) {
    const DentalTooth* up = upper.Find(u);
    const DentalTooth* low = lower.Find(l);
    if (up == nullptr || low == nullptr || up->cusp_tips.empty() || low->cusp_tips.empty())
      continue;
    shift_y +=
        0.5 * (low->cusp_tips[0].y() + low->cusp_tips[1].y()) - (pose * up->cusp_tips[0]).y();
    ++relations;
  }
  pose.translation().y() = relations > 0 ? shift_y / relations : kIncisalOverjetMm;
  // Vertical: lowered onto the lower crowns until the first contact.
  HeightGrid lower_top, upper_bottom;
  Eigen::AlignedBox3d box;
  for (const DentalTooth& t : lower.teeth) box.extend(t.mesh.Bounds());
  for (const DentalTooth& t : upper.teeth) {
    const Eigen::AlignedBox3d b = t.mesh.Bounds();
    for (int k = 0; k < 8; ++k)
      box.extend(pose * b.corner(static_cast<Eigen::AlignedBox3d::CornerType>(k)));
  }
  for (HeightGrid* g : {&lower_top, &upper_bottom}) {
    g->x0 = box.min().x() - 1.0;
    g->y0 = box.min().y() - 1.0;
    g->nx = static_cast<int>(std::ceil((box.max().x() - box.min().x() + 2.0) / g->cell));
    g->ny = static_cast<int>(std::ceil((box.max().y() - box.min().y() + 2.0) / g->cell));
    g->z.assign(static_cast<size_t>(g->nx) * g->ny, std::numeric_limits<float>::quiet_NaN());
  }
  for (const DentalTooth& t : lower.teeth)
    lower_top.Rasterize(t.mesh, Eigen::Isometry3d::Identity(), true);
  for (const DentalTooth& t : upper.teeth) upper_bottom.Rasterize(t.mesh, pose, false);
  double lift = -std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < lower_top.z.size(); ++i) {
    if (std::isnan(lower_top.z[i]) || std::isnan(upper_bottom.z[i])) continue;
    lift = std::max(lift, static_cast<double>(lower_top.z[i] - upper_bottom.z[i]));
  }
  pose.translation().z() = std::isfinite(lift) ? lift : 0.0;
  return pose;
}

}  // namespace fringe
