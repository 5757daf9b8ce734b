#include "fringe/ios/evaluate.h"

#include "fringe/core/error.h"
#include "fringe/mesh/distance.h"
#include "fringe/mesh/render.h"

#include <open3d/geometry/KDTreeFlann.h>
#include <open3d/geometry/PointCloud.h>
#include <opencv2/imgproc.hpp>
#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>
#include <sstream>

namespace fringe {
namespace {

constexpr char kTrueness[] = "dental evaluation";
constexpr char kPrecision[] = "dental precision";

std::string Number(double value) {
  std::ostringstream s;
  s << value;
  return s.str();
}

// "+8.1" / "−3.0" (U+2212) with `decimals` decimals.
std::string Signed(double value, int decimals) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.*f", decimals, std::abs(value));
  const bool zero = std::string(text).find_first_not_of("0.") == std::string::npos;
  return std::string(zero ? "\u00b1" : value < 0.0 ? "\u2212" : "+") + text;
}

std::string Micrometres(double mm, int decimals = 1) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.*f \u00b5m", decimals, mm * 1000.0);
  return text;
}

// The q-quantile of `values` (linear between order statistics, q in [0, 1]); reorders them.
double Quantile(std::vector<float>* values, double q) {
  std::vector<float>& v = *values;
  if (v.empty()) return NAN;
  const double h = q * static_cast<double>(v.size() - 1);
  const size_t k = static_cast<size_t>(std::floor(h));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  const double low = v[k];
  if (k + 1 >= v.size()) return low;
  const double high = *std::min_element(v.begin() + static_cast<long>(k) + 1, v.end());
  return low + (h - static_cast<double>(k)) * (high - low);
}

struct Statistics {
  long count = 0;
  double rms = 0.0, mean = 0.0, range = 0.0, p95_abs = 0.0, max_abs = 0.0;
};

// Figures of finite deviations (mm); `values` is reordered.
Statistics Summarize(std::vector<float>* values) {
  Statistics s;
  s.count = static_cast<long>(values->size());
  if (values->empty()) return s;
  double sum = 0.0, sum2 = 0.0;
  for (float v : *values) sum += v, sum2 += static_cast<double>(v) * v;
  const double n = static_cast<double>(values->size());
  s.mean = sum / n;
  s.rms = std::sqrt(sum2 / n);
  const double p10 = Quantile(values, 0.10), p90 = Quantile(values, 0.90);
  s.range = 0.5 * (p90 - p10);
  for (float& v : *values) v = std::abs(v);
  s.p95_abs = Quantile(values, 0.95);
  s.max_abs = *std::max_element(values->begin(), values->end());
  return s;
}

// Unit vertex normals: the mesh's own, else area-weighted ones of its triangles (zero for a
// vertex in no triangle), else none (a bare cloud: the ICP estimates them).
std::vector<Eigen::Vector3f> VertexNormals(const SurfaceMesh& mesh) {
  if (mesh.normals.size() == mesh.vertices.size()) return mesh.normals;
  if (mesh.triangles.empty()) return {};
  SurfaceMesh shape;
  shape.vertices = mesh.vertices;
  shape.triangles = mesh.triangles;
  ComputeVertexNormals(&shape);
  return std::move(shape.normals);
}

// A point cloud of the vertices `index` of `vertices` (all when `index` is empty) moved by
// `pose`, with their normals when there are any.
SurfaceMesh Cloud(std::span<const Eigen::Vector3f> vertices,
                  std::span<const Eigen::Vector3f> normals,
                  std::span<const int> index,
                  const Eigen::Isometry3d& pose = Eigen::Isometry3d::Identity()) {
  SurfaceMesh cloud;
  const Eigen::Isometry3f p = pose.cast<float>();
  const Eigen::Matrix3f r = p.linear();
  const size_t n = index.empty() ? vertices.size() : index.size();
  cloud.vertices.resize(n);
  if (!normals.empty()) cloud.normals.resize(n);
  for (size_t k = 0; k < n; ++k) {
    const size_t i = index.empty() ? k : static_cast<size_t>(index[k]);
    cloud.vertices[k] = p * vertices[i];
    if (!normals.empty()) cloud.normals[k] = r * normals[i];
  }
  return cloud;
}

// Every k-th vertex, k chosen so that at most `max_points` remain (0: all).
std::vector<int> EvenSubsample(size_t n, long max_points) {
  const size_t stride =
      max_points <= 0 ? 1
                      : std::max<size_t>(1, (n + max_points - 1) / static_cast<size_t>(max_points));
  std::vector<int> index;
  index.reserve(n / stride + 1);
  for (size_t i = 0; i < n; i += stride) index.push_back(static_cast<int>(i));
  return index;
}

std::vector<Eigen::Vector3f> Moved(std::span<const Eigen::Vector3f> vertices,
                                   const Eigen::Isometry3d& pose) {
  const Eigen::Isometry3f p = pose.cast<float>();
  std::vector<Eigen::Vector3f> out(vertices.size());
  for (size_t i = 0; i < vertices.size(); ++i) out[i] = p * vertices[i];
  return out;
}

// The median edge length of the scan's triangles (up to ~300 000 edges, evenly chosen), or
// for a cloud the median distance of up to 20 000 points to their nearest neighbour.
double MedianSpacing(const SurfaceMesh& scan, std::span<const Eigen::Vector3f> used) {
  std::vector<float> lengths;
  if (!scan.triangles.empty()) {
    const size_t stride = std::max<size_t>(1, scan.triangles.size() / 100000);
    for (size_t t = 0; t < scan.triangles.size(); t += stride) {
      const Eigen::Vector3i& f = scan.triangles[t];
      for (int e = 0; e < 3; ++e) {
        lengths.push_back((scan.vertices[f(e)] - scan.vertices[f((e + 1) % 3)]).norm());
      }
    }
  } else if (used.size() >= 2) {
    open3d::geometry::PointCloud cloud;
    cloud.points_.reserve(used.size());
    for (const Eigen::Vector3f& p : used) cloud.points_.push_back(p.cast<double>());
    const open3d::geometry::KDTreeFlann tree(cloud);
    const size_t stride = std::max<size_t>(1, used.size() / 20000);
    std::vector<int> index(2);
    std::vector<double> distance2(2);
    for (size_t i = 0; i < used.size(); i += stride) {
      if (tree.SearchKNN(cloud.points_[i], 2, index, distance2) == 2) {
        lengths.push_back(static_cast<float>(std::sqrt(distance2[1])));
      }
    }
  }
  return lengths.empty() ? 0.0 : Quantile(&lengths, 0.5);
}

// Area fraction of the reference's tooth triangles whose centroid has one of `used` within
// `reach`.
double ToothCoverage(const DentalReference& reference,
                     std::span<const Eigen::Vector3f> used,
                     double reach) {
  if (used.empty()) return 0.0;
  open3d::geometry::PointCloud cloud;
  cloud.points_.reserve(used.size());
  for (const Eigen::Vector3f& p : used) cloud.points_.push_back(p.cast<double>());
  const open3d::geometry::KDTreeFlann tree(cloud);
  const SurfaceMesh& mesh = reference.mesh;
  struct Areas {
    double total = 0.0, covered = 0.0;
  };
  tbb::combinable<Areas> partial;
  const double reach2 = reach * reach;
  tbb::parallel_for(
      tbb::blocked_range<size_t>(0, mesh.triangles.size(), 4096),
      [&](const tbb::blocked_range<size_t>& r) {
        Areas& local = partial.local();
        std::vector<int> index(1);
        std::vector<double> distance2(1);
        for (size_t t = r.begin(); t < r.end(); ++t) {
          if (reference.triangle_labels[t] == 0) continue;
          const Eigen::Vector3i& f = mesh.triangles[t];
          const Eigen::Vector3d a = mesh.vertices[f(0)].cast<double>();
          const Eigen::Vector3d b = mesh.vertices[f(1)].cast<double>();
          const Eigen::Vector3d c = mesh.vertices[f(2)].cast<double>();
          const double area = 0.5 * (b - a).cross(c - a).norm();
          local.total += area;
          const Eigen::Vector3d centroid = (a + b + c) / 3.0;
          if (tree.SearchKNN(centroid, 1, index, distance2) == 1 && distance2[0] <= reach2) {
            local.covered += area;
          }
        }
      });
  Areas total;
  partial.combine_each([&](const Areas& a) {
    total.total += a.total;
    total.covered += a.covered;
  });
  return total.total > 0.0 ? total.covered / total.total : NAN;
}

// The default cross-arch pairs among the teeth `known`: per jaw (quadrants 1|2 and 4|3) the
// first molars (else second molars, else second premolars), the canines, the central incisors.
std::vector<std::pair<int, int>> DefaultPairs(const std::set<int>& known) {
  std::vector<std::pair<int, int>> pairs;
  const auto has = [&](int q1, int q2, int tooth) {
    return known.count(10 * q1 + tooth) && known.count(10 * q2 + tooth);
  };
  for (const auto& [q1, q2] : {std::pair{1, 2}, std::pair{4, 3}}) {
    for (int molar : {6, 7, 5}) {
      if (has(q1, q2, molar)) {
        pairs.emplace_back(10 * q1 + molar, 10 * q2 + molar);
        break;
      }
    }
    for (int tooth : {3, 1}) {
      if (has(q1, q2, tooth)) pairs.emplace_back(10 * q1 + tooth, 10 * q2 + tooth);
    }
  }
  return pairs;
}

struct ScanPoint {
  Eigen::Vector3d q = Eigen::Vector3d::Constant(NAN);
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Constant(NAN);  ///< of q, mm²
};

// The scan's version of tooth `fdi`'s landmark: q = C⁻¹·p with C the fit of the tooth's scan
// points onto the reference tooth (both in the reference frame), and q's covariance from the
// fit's: C = exp(δ)·C₀ with δ = (ω, t) moves q by −(ω × p + t) = [p]ₓ·ω − t to first order.
// NaN and a note in `message` when the scan has too few points there or the fit fails.
ScanPoint ScanLandmark(int fdi,
                       const DentalReference& reference,
                       const std::vector<Eigen::Vector3f>& reference_normals,
                       const std::vector<Eigen::Vector3f>& moved,
                       const std::vector<Eigen::Vector3f>& moved_normals,
                       const std::vector<int>& labels,
                       const DentalEvaluationOptions& options,
                       std::string* message) {
  const Eigen::Vector3d p = reference.landmarks.at(fdi);
  const SurfaceMesh& mesh = reference.mesh;
  const double radius = options.tooth_fit_radius_mm;
  const double radius2 = radius * radius;
  // The reference region: the tooth's triangles, or those with a vertex near the landmark.
  std::vector<std::uint8_t> keep_vertex(mesh.vertices.size(), 0);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Eigen::Vector3i& f = mesh.triangles[t];
    bool keep = false;
    if (radius > 0.0) {
      for (int k = 0; k < 3; ++k) {
        keep = keep || (mesh.vertices[f(k)].cast<double>() - p).squaredNorm() <= radius2;
      }
    } else {
      keep = reference.triangle_labels[t] == fdi;
    }
    if (keep) keep_vertex[f(0)] = keep_vertex[f(1)] = keep_vertex[f(2)] = 1;
  }
  std::vector<int> target_index;
  for (size_t v = 0; v < keep_vertex.size(); ++v) {
    if (keep_vertex[v]) target_index.push_back(static_cast<int>(v));
  }
  // The scan's points of that region (used ones only).
  std::vector<int> source_index;
  for (size_t i = 0; i < moved.size(); ++i) {
    if (labels[i] < 0) continue;
    const bool in =
        radius > 0.0 ? (moved[i].cast<double>() - p).squaredNorm() <= radius2 : labels[i] == fdi;
    if (in) source_index.push_back(static_cast<int>(i));
  }
  const auto note = [&](const std::string& text) {
    if (!message->empty()) *message += "; ";
    *message += text;
  };
  if (static_cast<long>(source_index.size()) < options.min_tooth_fit_points) {
    note("tooth " + std::to_string(fdi) + ": " + std::to_string(source_index.size()) +
         " scan points, too few for its fit (min_tooth_fit_points " +
         std::to_string(options.min_tooth_fit_points) + ")");
    return {};
  }
  const SurfaceMesh source = Cloud(moved, moved_normals, source_index);
  const SurfaceMesh target = Cloud(mesh.vertices, reference_normals, target_index);
  IcpOptions local = options.alignment;
  local.max_correspondence_mm = std::min(local.max_correspondence_mm, options.max_distance_mm);
  try {
    const Registration fit = RegisterIcp(source, target, Eigen::Isometry3d::Identity(), local);
    if (!fit.reliable) note("tooth " + std::to_string(fdi) + " fit: " + fit.message);
    ScanPoint out;
    out.q = fit.target_from_source.inverse() * p;
    Eigen::Matrix<double, 3, 6> j;
    j << 0, -p.z(), p.y(), -1, 0, 0,  //
        p.z(), 0, -p.x(), 0, -1, 0,   //
        -p.y(), p.x(), 0, 0, 0, -1;
    out.covariance = j * fit.covariance * j.transpose();
    return out;
  } catch (const InvalidArgumentError& e) {
    note("tooth " + std::to_string(fdi) + " fit: " + e.what());
    return {};
  }
}

}  // namespace

bool IsFdiToothNumber(int fdi) {
  const int quadrant = fdi / 10, tooth = fdi % 10;
  if (quadrant >= 1 && quadrant <= 4) return tooth >= 1 && tooth <= 8;
  if (quadrant >= 5 && quadrant <= 8) return tooth >= 1 && tooth <= 5;
  return false;
}

bool DentalReference::IsValid(std::string* why) const {
  std::string mesh_why;
  if (!mesh.IsValid(&mesh_why)) return Fail(why, "mesh: " + mesh_why);
  if (mesh.triangles.empty()) return Fail(why, "mesh has no triangles");
  if (!triangle_labels.empty() && triangle_labels.size() != mesh.triangles.size()) {
    return Fail(why,
                "triangle_labels: " + std::to_string(triangle_labels.size()) + " entries for " +
                    std::to_string(mesh.triangles.size()) + " triangles");
  }
  for (size_t t = 0; t < triangle_labels.size(); ++t) {
    if (triangle_labels[t] != 0 && !IsFdiToothNumber(triangle_labels[t])) {
      return Fail(why,
                  "triangle_labels[" + std::to_string(t) + "]: " +
                      std::to_string(triangle_labels[t]) + " is not an FDI tooth number or 0");
    }
  }
  for (const auto& [fdi, point] : landmarks) {
    if (!IsFdiToothNumber(fdi)) {
      return Fail(why, "landmarks: " + std::to_string(fdi) + " is not an FDI tooth number");
    }
    if (!point.allFinite()) {
      return Fail(why, "landmarks[" + std::to_string(fdi) + "] is not finite");
    }
  }
  return true;
}

bool DentalEvaluationOptions::IsValid(std::string* why) const {
  std::string icp_why;
  if (!alignment.IsValid(&icp_why)) return Fail(why, "alignment." + icp_why);
  if (max_alignment_points < 0) {
    return Fail(why, "max_alignment_points must be >= 0, got " + Number(max_alignment_points));
  }
  if (!(max_distance_mm > 0.0) || !std::isfinite(max_distance_mm)) {
    return Fail(why, "max_distance_mm must be > 0, got " + Number(max_distance_mm));
  }
  for (size_t k = 0; k < cross_arch_pairs.size(); ++k) {
    const auto [a, b] = cross_arch_pairs[k];
    const std::string field = "cross_arch_pairs[" + std::to_string(k) + "]: ";
    for (int fdi : {a, b}) {
      if (!IsFdiToothNumber(fdi)) {
        return Fail(why, field + std::to_string(fdi) + " is not an FDI tooth number");
      }
    }
    if (a == b) return Fail(why, field + "a tooth paired with itself (" + std::to_string(a) + ")");
  }
  if (!(tooth_fit_radius_mm >= 0.0) || !std::isfinite(tooth_fit_radius_mm)) {
    return Fail(why, "tooth_fit_radius_mm must be >= 0, got " + Number(tooth_fit_radius_mm));
  }
  if (min_tooth_fit_points < 6) {
    return Fail(why, "min_tooth_fit_points must be >= 6, got " + Number(min_tooth_fit_points));
  }
  if (!(coverage_reach_mm >= 0.0) || !std::isfinite(coverage_reach_mm)) {
    return Fail(why, "coverage_reach_mm must be >= 0, got " + Number(coverage_reach_mm));
  }
  return true;
}

DentalEvaluation EvaluateTrueness(const SurfaceMesh& scan,
                                  const DentalReference& reference,
                                  const Eigen::Isometry3d& initial_reference_from_scan,
                                  const DentalEvaluationOptions& options) {
  std::string why;
  if (!options.IsValid(&why))
    FRINGE_THROW(InvalidArgumentError) << kTrueness << ": options: " << why;
  if (!reference.IsValid(&why)) {
    FRINGE_THROW(InvalidArgumentError) << kTrueness << ": reference: " << why;
  }
  if (scan.vertices.empty())
    FRINGE_THROW(InvalidArgumentError) << kTrueness << ": the scan has no vertices";
  if (!scan.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << kTrueness << ": scan: " << why;
  if (!initial_reference_from_scan.matrix().allFinite()) {
    FRINGE_THROW(InvalidArgumentError)
        << kTrueness << ": initial_reference_from_scan is not finite";
  }
  const bool labelled = !reference.triangle_labels.empty();
  std::set<int> labels_present;
  for (int label : reference.triangle_labels) {
    if (label != 0) labels_present.insert(label);
  }
  if (!options.cross_arch_pairs.empty() && !labelled && options.tooth_fit_radius_mm == 0.0) {
    FRINGE_THROW(InvalidArgumentError)
        << kTrueness << ": cross_arch_pairs need triangle_labels or tooth_fit_radius_mm > 0";
  }
  for (size_t k = 0; k < options.cross_arch_pairs.size(); ++k) {
    for (int fdi : {options.cross_arch_pairs[k].first, options.cross_arch_pairs[k].second}) {
      if (options.tooth_fit_radius_mm == 0.0 && !labels_present.count(fdi)) {
        FRINGE_THROW(InvalidArgumentError) << kTrueness << ": cross_arch_pairs[" << k << "]: tooth "
                                           << fdi << " has no triangles in the reference";
      }
      if (!reference.landmarks.count(fdi)) {
        FRINGE_THROW(InvalidArgumentError)
            << kTrueness << ": cross_arch_pairs[" << k << "]: tooth " << fdi << " has no landmark";
      }
    }
  }

  DentalEvaluation out;
  out.max_distance_mm = options.max_distance_mm;
  // Best fit on an even subsample, onto the reference's vertices with their normals.
  const std::vector<Eigen::Vector3f> reference_normals = VertexNormals(reference.mesh);
  const std::vector<Eigen::Vector3f> scan_normals = VertexNormals(scan);
  {
    const SurfaceMesh target = Cloud(reference.mesh.vertices, reference_normals, {});
    const std::vector<int> subsample =
        EvenSubsample(scan.vertices.size(), options.max_alignment_points);
    const SurfaceMesh source = Cloud(scan.vertices, scan_normals, subsample);
    try {
      out.best_fit = RegisterIcp(source, target, initial_reference_from_scan, options.alignment);
    } catch (const InvalidArgumentError& e) {
      FRINGE_THROW(InvalidArgumentError) << kTrueness << ": best fit: " << e.what();
    }
    out.reference_from_scan = out.best_fit.target_from_source;
    if (!out.best_fit.reliable) out.message = "best fit: " + out.best_fit.message;
  }

  // Deviations of every vertex, and the label of its closest reference triangle.
  const std::vector<Eigen::Vector3f> moved = Moved(scan.vertices, out.reference_from_scan);
  std::vector<int> closest;
  SignedDistancesToMesh(moved, reference.mesh, &out.distances_mm, &closest);
  out.labels.assign(moved.size(), -1);
  std::vector<float> used_distances;
  std::vector<Eigen::Vector3f> used_points;
  std::map<int, std::vector<float>> per_tooth;
  used_distances.reserve(moved.size());
  for (size_t i = 0; i < moved.size(); ++i) {
    const float d = out.distances_mm[i];
    if (!(std::abs(d) <= options.max_distance_mm) || closest[i] < 0) {
      out.distances_mm[i] = NAN;
      ++out.excluded;
      continue;
    }
    out.labels[i] = labelled ? reference.triangle_labels[closest[i]] : 0;
    used_distances.push_back(d);
    used_points.push_back(moved[i]);
    if (out.labels[i] != 0) per_tooth[out.labels[i]].push_back(d);
  }
  if (used_distances.empty()) {
    FRINGE_THROW(InvalidArgumentError)
        << kTrueness << ": no overlap: none of the " << moved.size() << " scan points lies within "
        << options.max_distance_mm << " mm of the reference after the best fit";
  }
  const Statistics all = Summarize(&used_distances);
  out.points = all.count;
  out.rms_mm = all.rms;
  out.mean_mm = all.mean;
  out.range_mm = all.range;
  out.p95_abs_mm = all.p95_abs;
  out.max_abs_mm = all.max_abs;
  for (auto& [fdi, values] : per_tooth) {
    const Statistics s = Summarize(&values);
    out.teeth.push_back({fdi, s.count, s.rms, s.mean, s.range});
  }

  // Cross-arch distances, each tooth fitted once.
  std::vector<std::pair<int, int>> pairs = options.cross_arch_pairs;
  if (pairs.empty() && (labelled || options.tooth_fit_radius_mm > 0.0)) {
    std::set<int> known;
    for (const auto& [fdi, point] : reference.landmarks) {
      if (options.tooth_fit_radius_mm > 0.0 || labels_present.count(fdi)) known.insert(fdi);
    }
    pairs = DefaultPairs(known);
  }
  if (!pairs.empty()) {
    const Eigen::Matrix3f rotation = out.reference_from_scan.linear().cast<float>();
    std::vector<Eigen::Vector3f> moved_normals(scan_normals.size());
    for (size_t i = 0; i < scan_normals.size(); ++i) moved_normals[i] = rotation * scan_normals[i];
    std::map<int, ScanPoint> scan_landmarks;
    for (const auto& [a, b] : pairs) {
      for (int fdi : {a, b}) {
        if (scan_landmarks.count(fdi)) continue;
        scan_landmarks[fdi] = ScanLandmark(fdi,
                                           reference,
                                           reference_normals,
                                           moved,
                                           moved_normals,
                                           out.labels,
                                           options,
                                           &out.message);
      }
      CrossArchDistance d;
      d.a = a;
      d.b = b;
      d.reference_mm = (reference.landmarks.at(a) - reference.landmarks.at(b)).norm();
      const ScanPoint& qa = scan_landmarks[a];
      const ScanPoint& qb = scan_landmarks[b];
      d.scan_mm = (qa.q - qb.q).norm();
      d.error_mm = d.scan_mm - d.reference_mm;
      const Eigen::Vector3d u = (qa.q - qb.q).normalized();
      const double variance = u.dot((qa.covariance + qb.covariance) * u);
      d.sigma_mm = std::isfinite(variance) ? std::sqrt(std::max(0.0, variance)) : NAN;
      out.cross_arch.push_back(d);
    }
  }

  // Coverage of the reference's teeth.
  out.coverage_reach_mm = options.coverage_reach_mm > 0.0
                              ? options.coverage_reach_mm
                              : 2.0 * MedianSpacing(scan, used_points) + out.p95_abs_mm;
  out.coverage = labelled && !labels_present.empty()
                     ? ToothCoverage(reference, used_points, out.coverage_reach_mm)
                     : NAN;
  return out;
}

std::string DentalEvaluation::BriefReport() const {
  std::ostringstream s;
  s << "trueness RMS " << Micrometres(rms_mm) << ", (P90\u2212P10)/2 " << Micrometres(range_mm)
    << ", mean " << Signed(mean_mm * 1000.0, 1) << " \u00b5m, |d| 95 % " << Micrometres(p95_abs_mm)
    << ", max " << Micrometres(max_abs_mm) << "; " << points << " points, " << excluded
    << " beyond " << Micrometres(max_distance_mm, 0);
  if (std::isfinite(coverage)) {
    char text[32];
    std::snprintf(text, sizeof(text), "%.1f %%", 100.0 * coverage);
    s << "; tooth coverage " << text;
  }
  for (size_t k = 0; k < cross_arch.size(); ++k) {
    const CrossArchDistance& d = cross_arch[k];
    s << (k == 0 ? "; cross-arch " : ", ") << d.a << "\u2013" << d.b << " ";
    if (std::isfinite(d.error_mm)) {
      char sigma[32];
      std::snprintf(sigma, sizeof(sigma), "%.1f", d.sigma_mm * 1000.0);
      s << Signed(d.error_mm * 1000.0, 1) << " \u00b1 " << sigma << " \u00b5m";
    } else {
      s << "n/a";
    }
  }
  return s.str();
}

DentalPrecision EvaluatePrecision(std::span<const SurfaceMesh> scans,
                                  std::span<const Eigen::Isometry3d> initial_common_from_scan,
                                  const DentalEvaluationOptions& options) {
  std::string why;
  if (!options.IsValid(&why))
    FRINGE_THROW(InvalidArgumentError) << kPrecision << ": options: " << why;
  if (scans.size() < 2) {
    FRINGE_THROW(InvalidArgumentError)
        << kPrecision << ": " << scans.size() << " scan" << (scans.size() == 1 ? "" : "s")
        << "; at least 2 repeated scans are needed";
  }
  if (initial_common_from_scan.size() != scans.size()) {
    FRINGE_THROW(InvalidArgumentError) << kPrecision << ": " << scans.size() << " scans but "
                                       << initial_common_from_scan.size() << " initial poses";
  }
  for (size_t i = 0; i < scans.size(); ++i) {
    if (!scans[i].IsValid(&why)) {
      FRINGE_THROW(InvalidArgumentError) << kPrecision << ": scan " << i << ": " << why;
    }
    if (scans[i].triangles.empty()) {
      FRINGE_THROW(InvalidArgumentError)
          << kPrecision << ": scan " << i
          << ": no triangles (each scan is the surface others are measured against)";
    }
    if (!initial_common_from_scan[i].matrix().allFinite()) {
      FRINGE_THROW(InvalidArgumentError)
          << kPrecision << ": initial pose " << i << " is not finite";
    }
  }
  std::vector<std::vector<Eigen::Vector3f>> normals(scans.size());
  for (size_t i = 0; i < scans.size(); ++i) normals[i] = VertexNormals(scans[i]);

  DentalPrecision out;
  for (size_t i = 0; i < scans.size(); ++i) {
    const std::vector<int> subsample =
        EvenSubsample(scans[i].vertices.size(), options.max_alignment_points);
    const SurfaceMesh source = Cloud(scans[i].vertices, normals[i], subsample);
    for (size_t j = i + 1; j < scans.size(); ++j) {
      const SurfaceMesh target = Cloud(scans[j].vertices, normals[j], {});
      const Eigen::Isometry3d init =
          initial_common_from_scan[j].inverse() * initial_common_from_scan[i];
      Registration fit;
      try {
        fit = RegisterIcp(source, target, init, options.alignment);
      } catch (const InvalidArgumentError& e) {
        FRINGE_THROW(InvalidArgumentError)
            << kPrecision << ": scans " << i << " and " << j << ": best fit: " << e.what();
      }
      const std::vector<float> d =
          SignedDistancesToMesh(Moved(scans[i].vertices, fit.target_from_source), scans[j]);
      std::vector<float> used;
      used.reserve(d.size());
      for (float v : d) {
        if (std::abs(v) <= options.max_distance_mm) used.push_back(v);
      }
      if (used.empty()) {
        FRINGE_THROW(InvalidArgumentError)
            << kPrecision << ": scans " << i << " and " << j << ": no overlap after the best fit";
      }
      const long excluded = static_cast<long>(d.size() - used.size());
      const Statistics s = Summarize(&used);
      out.pairs.emplace_back(static_cast<int>(i), static_cast<int>(j), s.rms);
      out.pair_range_mm.push_back(s.range);
      out.pair_excluded.push_back(excluded);
    }
  }
  for (size_t k = 0; k < out.pairs.size(); ++k) {
    const double rms = std::get<2>(out.pairs[k]);
    out.mean_rms_mm += rms / static_cast<double>(out.pairs.size());
    out.max_rms_mm = std::max(out.max_rms_mm, rms);
    out.mean_range_mm += out.pair_range_mm[k] / static_cast<double>(out.pairs.size());
  }
  return out;
}

std::string DentalPrecision::BriefReport() const {
  std::ostringstream s;
  s << "precision " << pairs.size() << " pair" << (pairs.size() == 1 ? "" : "s") << ": RMS mean "
    << Micrometres(mean_rms_mm) << ", max " << Micrometres(max_rms_mm) << ", (P90\u2212P10)/2 mean "
    << Micrometres(mean_range_mm);
  return s.str();
}

bool ArchDeviationPicture::IsValid(std::string* why) const {
  if (panel_px < 200) return Fail(why, "panel_px must be >= 200, got " + std::to_string(panel_px));
  if (!(range_mm > 0.0) || !std::isfinite(range_mm)) {
    return Fail(why, "range_mm must be > 0, got " + Number(range_mm));
  }
  if (!(tolerance_mm >= 0.0 && tolerance_mm < range_mm)) {
    return Fail(why, "tolerance_mm must be in [0, range_mm), got " + Number(tolerance_mm));
  }
  if (!occlusal.allFinite() || !anterior.allFinite() || !(occlusal.norm() > 0.0) ||
      !(anterior.norm() > 0.0) ||
      occlusal.normalized().cross(anterior.normalized()).norm() < 1e-6) {
    return Fail(why, "occlusal and anterior must be finite, non-zero and not parallel");
  }
  return true;
}

cv::Mat RenderArchDeviation(const SurfaceMesh& scan,
                            std::span<const float> distances_mm,
                            const ArchDeviationPicture& picture) {
  std::string why;
  if (!picture.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "arch picture: " << why;
  if (!scan.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "arch picture: scan: " << why;
  if (scan.triangles.empty())
    FRINGE_THROW(InvalidArgumentError) << "arch picture: the scan has no triangles";
  if (distances_mm.size() != scan.vertices.size()) {
    FRINGE_THROW(InvalidArgumentError) << "arch picture: " << distances_mm.size()
                                       << " deviations for " << scan.vertices.size() << " vertices";
  }
  // Jaw axes: occlusal z, anterior y (made orthogonal to z), x = y × z.
  const Eigen::Vector3d z = picture.occlusal.normalized();
  const Eigen::Vector3d y = (picture.anterior - picture.anterior.dot(z) * z).normalized();
  const Eigen::Vector3d x = y.cross(z);
  // Extents of the triangles' vertices along the jaw axes.
  Eigen::Vector3d low = Eigen::Vector3d::Constant(HUGE_VAL), high = -low;
  for (const Eigen::Vector3i& t : scan.triangles) {
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d v = scan.vertices[t(k)].cast<double>();
      const Eigen::Vector3d jaw(x.dot(v), y.dot(v), z.dot(v));
      low = low.cwiseMin(jaw);
      high = high.cwiseMax(jaw);
    }
  }
  const Eigen::Vector3d extent = (high - low).cwiseMax(1e-3);
  const Eigen::Vector3d mid = 0.5 * (low + high);
  const Eigen::Vector3d centre = mid.x() * x + mid.y() * y + mid.z() * z;

  DeviationColorScale scale;
  scale.palette = DeviationPalette::kTolerance;
  scale.range_mm = picture.range_mm;
  scale.tolerance_mm = picture.tolerance_mm;

  const int p = picture.panel_px;
  const int bar_px = 170;
  // The title, wrapped at spaces to the picture's width.
  const double title_height = std::clamp(p / 60.0, 11.0, 16.0);
  std::vector<std::string> title_lines;
  {
    std::istringstream words(picture.title);
    std::string word, line;
    while (words >> word) {
      const std::string longer = line.empty() ? word : line + " " + word;
      if (!line.empty() && TextWidth(longer, title_height) > p + bar_px - 24) {
        title_lines.push_back(line);
        line = word;
      } else {
        line = longer;
      }
    }
    if (!line.empty()) title_lines.push_back(line);
  }
  const int title_line_px = static_cast<int>(std::lround(1.9 * title_height));
  const int title_px =
      title_lines.empty() ? 0 : static_cast<int>(title_lines.size()) * title_line_px + 16;
  const double occlusal_scale = 0.9 * p / std::max(extent.x(), extent.y());
  const int occlusal_h = static_cast<int>(std::ceil(occlusal_scale * extent.y() + 0.1 * p)) + 30;
  const int side_w = p / 2;
  const double side_scale = 0.9 * side_w / extent.y();
  const int side_h =
      picture.buccal_panels ? static_cast<int>(std::ceil(side_scale * extent.z())) + 60 : 0;
  cv::Mat image(title_px + occlusal_h + 2 * side_h, p + bar_px, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Scalar text_colour(60, 60, 60), rule_colour(215, 215, 215);
  const double label_px = std::clamp(p / 75.0, 9.0, 14.0);

  DeviationView view;
  view.centre = centre;
  view.front = z;  // seen from the occlusal side, anterior up: +x to the right
  view.up = y;
  view.px_per_mm = occlusal_scale;
  cv::Mat occlusal = image(cv::Rect(0, title_px, p, occlusal_h - 30));
  DrawDeviationView(scan, distances_mm, scale, view, &occlusal);
  DrawText(&image, "occlusal", {12, title_px + occlusal_h - 14}, label_px, text_colour);

  if (picture.buccal_panels) {
    // Halves of the arch by the plane through the midline; +x is the patient's left on an
    // upper jaw. Row 1 buccal (seen from outside), row 2 lingual (from inside); the +x half on
    // the right, as in the occlusal panel.
    const std::string plus_side = picture.upper_jaw ? "left" : "right";
    const std::string minus_side = picture.upper_jaw ? "right" : "left";
    std::vector<std::uint8_t> plus(scan.triangles.size()), minus(scan.triangles.size());
    for (size_t t = 0; t < scan.triangles.size(); ++t) {
      const Eigen::Vector3i& f = scan.triangles[t];
      const double cx = x.dot(
          (scan.vertices[f(0)] + scan.vertices[f(1)] + scan.vertices[f(2)]).cast<double>() / 3.0);
      plus[t] = cx >= mid.x();
      minus[t] = cx < mid.x();
    }
    struct Side {
      int row, column;
      const std::vector<std::uint8_t>* half;
      Eigen::Vector3d front;
      std::string label;
    };
    const Side sides[] = {{0, 0, &minus, -x, minus_side + " buccal"},
                          {0, 1, &plus, x, plus_side + " buccal"},
                          {1, 0, &minus, x, minus_side + " lingual"},
                          {1, 1, &plus, -x, plus_side + " lingual"}};
    for (const Side& side : sides) {
      DeviationView v;
      v.centre = centre;
      v.front = side.front;
      v.up = z;
      v.px_per_mm = side_scale;
      const int top = title_px + occlusal_h + side.row * side_h;
      cv::Mat roi = image(cv::Rect(side.column * side_w, top + 6, side_w, side_h - 36));
      DrawDeviationView(scan, distances_mm, scale, v, &roi, *side.half);
      DrawText(&image,
               side.label,
               {side.column * side_w + 12, top + side_h - 14},
               label_px,
               text_colour);
    }
    cv::line(image, {0, title_px + occlusal_h}, {p, title_px + occlusal_h}, rule_colour);
    cv::line(image, {side_w, title_px + occlusal_h}, {side_w, image.rows}, rule_colour);
  }

  // Colour bar beside the occlusal panel, and what grey and green mean.
  const int bar_h = std::max(120, std::min(occlusal_h - 120, 520));
  const int bar_y = title_px + 30;
  DrawDeviationColorBar(scale, &image, cv::Rect(p + 22, bar_y, 26, bar_h));
  DrawText(&image, "deviation", {p + 16, bar_y - 12}, label_px, text_colour);
  char tolerance[64];
  std::snprintf(
      tolerance, sizeof(tolerance), "green: \u00b1%.0f \u00b5m", picture.tolerance_mm * 1000.0);
  DrawText(&image, tolerance, {p + 16, bar_y + bar_h + 28}, label_px * 0.85, text_colour);
  DrawText(&image, "grey: excluded", {p + 16, bar_y + bar_h + 48}, label_px * 0.85, text_colour);
  for (size_t k = 0; k < title_lines.size(); ++k) {
    DrawText(&image,
             title_lines[k],
             {12, 10 + static_cast<int>(k + 1) * title_line_px - title_line_px / 4},
             title_height,
             {30, 30, 30});
  }
  return image;
}

}  // namespace fringe
