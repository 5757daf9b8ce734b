// Trueness and precision of intraoral scans, measured the way dental studies measure
// intraoral scanners (ISO 5725 terms, as in Ender & Mehl 2013 and the studies after it):
//
// - trueness: the scan best-fit aligned onto a reference model of the jaw (a lab scan or a
//   CAD model), then the signed distance of every scan point to the reference's surface:
//   RMS, mean, (P90 − P10)/2, per tooth, and cross-arch distances between teeth;
// - precision: repeated scans of the same jaw best-fit aligned to each other, pair by pair,
//   and the RMS of the deviations of one onto the other's surface;
// - the colour deviation map those studies publish (RenderArchDeviation).
//
// Jaw frame (that of the references this module is used with): origin between the central
// incisors' incisal edges, +y anterior (molars at y ≈ −40 mm), +z occlusal (out of the crowns),
// x = y × z; mm. Teeth carry FDI numbers: 11–18, 21–28 upper, 31–38, 41–48 lower (51–85
// deciduous). On an upper jaw +x is the patient's left, on a lower jaw the patient's right.
#pragma once

#include "fringe/mesh/surface_mesh.h"
#include "fringe/register/pairwise.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <map>
#include <span>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace fringe {

/// True for an FDI tooth number: quadrant 1–4 with tooth 1–8 (permanent) or quadrant 5–8 with
/// tooth 1–5 (deciduous).
bool IsFdiToothNumber(int fdi);

/// A reference model of a jaw: the surface and, per triangle, a label (the FDI tooth number,
/// 0 = gingiva/palate), and per tooth a reference point (landmark) for cross-arch distances.
struct DentalReference {
  SurfaceMesh mesh;  ///< reference (jaw) frame, mm; with triangles. Vertex normals optional.
  /// #T labels: an FDI tooth number or 0 (gingiva, palate); empty: no per-tooth figures, no
  /// coverage, and cross-arch distances only with tooth_fit_radius_mm > 0.
  std::vector<int> triangle_labels;
  /// FDI number → a point on (or near) that tooth of the reference, mm, e.g. a cusp tip or the
  /// incisal edge's midpoint.
  std::map<int, Eigen::Vector3d> landmarks;
  /// A valid mesh with triangles; labels empty or one per triangle, each 0 or an FDI number;
  /// landmark keys FDI numbers and their points finite. Messages: "mesh: no vertices", "mesh
  /// has no triangles", "triangle_labels: 10 entries for 12 triangles", "triangle_labels[3]:
  /// 19 is not an FDI tooth number or 0", "landmarks: 19 is not an FDI tooth number",
  /// "landmarks[16] is not finite".
  bool IsValid(std::string* why = nullptr) const;
};

/// The best-fit alignment dental studies use (the "best fit" of inspection software): filtered
/// point-to-plane ICP onto the reference's vertices with their normals, coarse to fine (a 1 mm
/// gate, then three stages each cutting it towards 3 × the median pair distance), robust
/// (pairs beyond 3 robust σ of the residuals, or whose normals differ by more than 30°, are
/// trimmed), point-to-quadric residuals so that the reference's curvature between its
/// vertices biases nothing. Start it within about 0.5 mm / 1° (a landmark alignment, or the
/// scanner's own frame for a model scanned in a fixture).
inline IcpOptions DentalAlignmentDefaults() {
  IcpOptions icp;
  icp.method = IcpMethod::kFiltered;
  icp.max_correspondence_mm = 1.0;
  icp.max_iterations = 60;
  icp.refinement_stages = 3;
  icp.min_fitness = 0.2;
  icp.filtered.quadric = true;
  icp.filtered.rejection_sigmas = 3.0;
  icp.filtered.max_normal_angle_deg = 30.0;
  return icp;
}

struct DentalEvaluationOptions {
  /// Best fit of the scan onto the reference (and of one scan onto another for precision).
  IcpOptions alignment = DentalAlignmentDefaults();
  /// Scan points the best fit uses: every k-th vertex so that at most this many remain
  /// (0 = all). 100 000 points pin a jaw's pose to ~0.1 µm at 20 µm noise, far below what is
  /// measured; the deviations are then computed for every vertex. >= 0.
  long max_alignment_points = 100000;
  /// Scan points farther than this from the reference after alignment are excluded (reported
  /// as `excluded`): parts the reference does not have (cheek, tongue, a longer gingiva),
  /// and gross outliers. mm, > 0.
  double max_distance_mm = 0.5;
  /// Tooth pairs (FDI numbers) for cross-arch distances, e.g. {16, 26} and {13, 23}; empty =
  /// across the arch between the teeth of quadrants 1 and 2 (4 and 3): first molars (or
  /// second molars, or second premolars when those are missing), canines and central
  /// incisors, each where the reference labels both teeth and has both landmarks.
  std::vector<std::pair<int, int>> cross_arch_pairs;
  /// Region of each cross-arch tooth's local fit: 0 = the tooth itself (the reference
  /// triangles with its label, the scan points whose closest triangle has it); > 0 = the
  /// reference triangles with a vertex and the scan points within this radius of the
  /// landmark, whatever their labels (needed when the reference has no labels). mm, >= 0.
  double tooth_fit_radius_mm = 0.0;
  /// A local fit needs at least this many scan points; a tooth with fewer gets NaN figures
  /// (the scan missed it) and a note in `message`. >= 6.
  long min_tooth_fit_points = 100;
  /// A reference tooth triangle counts as covered when a used scan point lies within this of
  /// its centroid, mm; 0 = automatic: 2 × the scan's median edge length (median
  /// nearest-neighbour spacing for a point cloud) + the 95th percentile of |deviation|, i.e.
  /// the farthest a surface point can be from the nearest sample of a complete scan of that
  /// sampling, with room for irregular sampling and the scan's own deviation. >= 0.
  double coverage_reach_mm = 0.0;
  /// Messages quote the field: "max_distance_mm must be > 0, got -1", "alignment.<why>",
  /// "cross_arch_pairs[1]: 19 is not an FDI tooth number", "cross_arch_pairs[0]: a tooth
  /// paired with itself (16)", "tooth_fit_radius_mm must be >= 0, got -1",
  /// "max_alignment_points must be >= 0, got -1", "min_tooth_fit_points must be >= 6, got 2",
  /// "coverage_reach_mm must be >= 0, got -1".
  bool IsValid(std::string* why = nullptr) const;
};

/// Trueness of one tooth: the scan points whose closest reference triangle carries its label.
struct ToothTrueness {
  int fdi = 0;
  long points = 0;
  double rms_mm = 0.0;
  double mean_mm = 0.0;   ///< signed: + = the scan lies outside the reference (too big).
  double range_mm = 0.0;  ///< (P90 − P10)/2.
};

/// A distance between the landmarks of two teeth, on the reference and as the scan has it.
/// Rigid-invariant: after the global best fit each tooth's scan points are fitted again, alone,
/// onto that tooth of the reference (ICP restricted to the tooth: its labelled triangles and
/// scan points, or the tooth_fit_radius_mm region), giving C_i (reference tooth ← scan tooth,
/// both in the reference frame). The scan's version of the landmark p_i is q_i = C_i⁻¹·p_i —
/// the point of the scan that lies where p_i lies on the reference tooth. scan_mm =
/// |q_a − q_b|, reference_mm = |p_a − p_b|, error_mm = scan_mm − reference_mm: + = the scan's
/// arch is wider between those teeth. Neither the global fit's pose nor how the arch's
/// deformation is spread by it changes the figure; a tooth's own shape error (a uniformly
/// inflated crown) does not either.
struct CrossArchDistance {
  int a = 0, b = 0;
  double reference_mm = 0.0;
  double scan_mm = 0.0;   ///< NaN when a tooth had too few scan points for its fit.
  double error_mm = 0.0;  ///< scan_mm − reference_mm (NaN likewise).
  /// Standard deviation of error_mm that the scan's noise causes through the two local fits
  /// (their pose covariances σ²(JᵀJ)⁻¹, register/pairwise.h, carried to the landmarks): what
  /// a repeated scan of the same quality would scatter by. Rounded crowns with few features
  /// pin a tooth's rotation less, and a landmark far from the fitted points has a long lever.
  /// NaN with the error.
  double sigma_mm = 0.0;
};

/// What EvaluateTrueness found. Deviations are signed distances (mesh/distance.h) of the scan's
/// vertices, moved by the best fit, to the reference surface: + outside (the side the
/// reference's triangles face), − inside.
struct DentalEvaluation {
  Eigen::Isometry3d reference_from_scan = Eigen::Isometry3d::Identity();  ///< the best fit
  Registration best_fit;         ///< the ICP's own summary (fitness, covariance, reliable, message)
  long points = 0;               ///< scan vertices used: within max_distance_mm after the fit
  long excluded = 0;             ///< scan vertices beyond max_distance_mm
  double max_distance_mm = 0.0;  ///< the exclusion distance used (the options')
  double rms_mm = 0.0;           ///< RMS of the used deviations: the trueness figure of the studies
  double mean_mm = 0.0;          ///< signed mean
  double range_mm = 0.0;  ///< (P90 − P10)/2: the spread without the tails (1.2816 σ if Gaussian)
  double p95_abs_mm = 0.0;
  double max_abs_mm = 0.0;
  std::vector<float> distances_mm;  ///< #V of the scan, signed; NaN where excluded
  /// #V: the reference label of each vertex's closest triangle (0 when the reference has no
  /// labels); −1 where excluded.
  std::vector<int> labels;
  std::vector<ToothTrueness> teeth;  ///< teeth (label != 0) with used points, ascending FDI
  std::vector<CrossArchDistance> cross_arch;
  /// Area fraction of the reference's tooth triangles (label != 0) with a used scan point
  /// within `coverage_reach_mm` (DentalEvaluationOptions) of their centroid; NaN without
  /// labels.
  double coverage = 0.0;
  double coverage_reach_mm = 0.0;  ///< the reach used (the automatic one when 0 was asked)
  /// Empty, or why a figure may mislead: an unreliable best fit, teeth left without a fit.
  std::string message;
  /// One line: "trueness RMS 12.3 µm, (P90−P10)/2 10.1 µm, mean +1.2 µm, |d| 95 % 24.9 µm,
  /// max 61.0 µm; 48213 points, 12 beyond 500 µm; tooth coverage 99.2 %; cross-arch 16–26
  /// +8.1 ± 0.9 µm, 13–23 −3.0 ± 1.1 µm" (± the error's σ; "n/a" for a tooth without a fit).
  std::string BriefReport() const;
};

/// Trueness of `scan` (a mesh or point cloud in its own frame, mm) against `reference`, from
/// `initial_reference_from_scan` (x_reference = pose · x_scan; see DentalAlignmentDefaults for
/// how close it must be). Throws InvalidArgumentError, message "dental evaluation: …": for
/// invalid options ("options: <IsValid message>") or reference ("reference: <IsValid
/// message>"), "the scan has no vertices", "scan: <SurfaceMesh::IsValid message>",
/// "initial_reference_from_scan is not finite", "cross_arch_pairs[0]: tooth 28 has no
/// triangles in the reference", "cross_arch_pairs[0]: tooth 28 has no landmark",
/// "cross_arch_pairs need triangle_labels or tooth_fit_radius_mm > 0", "best fit:
/// registration: no overlap: …" (nothing within the gate at the initial pose), and "no
/// overlap: none of the 1000 scan points lies within 0.5 mm of the reference after the best
/// fit".
DentalEvaluation EvaluateTrueness(const SurfaceMesh& scan,
                                  const DentalReference& reference,
                                  const Eigen::Isometry3d& initial_reference_from_scan,
                                  const DentalEvaluationOptions& options = {});

/// Precision as dental studies measure it: every pair of repeated scans best-fit aligned to
/// each other, RMS of the signed deviations (scan i onto scan j's surface, i < j).
struct DentalPrecision {
  std::vector<std::tuple<int, int, double>> pairs;  ///< i, j, RMS mm, in order (0,1), (0,2), …
  std::vector<double> pair_range_mm;                ///< (P90 − P10)/2 of each pair, same order
  std::vector<long> pair_excluded;  ///< scan i's vertices beyond max_distance_mm, same order
  double mean_rms_mm = 0.0;
  double max_rms_mm = 0.0;
  double mean_range_mm = 0.0;
  /// "precision 3 pairs: RMS mean 14.1 µm, max 14.3 µm, (P90−P10)/2 mean 11.4 µm".
  std::string BriefReport() const;
};

/// Precision of repeated scans of one jaw. `scans` (each in its own frame, mm; every one with
/// triangles, as each is the surface another is measured against) and their initial poses in
/// a common frame (x_common = pose · x_scan, within the alignment's reach of the truth). The
/// pair (i, j) aligns scan i onto scan j from pose_j⁻¹·pose_i with options.alignment and
/// measures scan i's vertices to scan j's surface; max_distance_mm excludes as for trueness;
/// the cross-arch, coverage and tooth options are not used. Throws InvalidArgumentError,
/// message "dental precision: …": "1 scan; at least 2 repeated scans are needed", "3 scans
/// but 2 initial poses", "scan 1: no triangles (each scan is the surface others are measured
/// against)", "scan 0: <SurfaceMesh::IsValid message>", "initial pose 1 is not finite",
/// "options: …", "scans 0 and 1: best fit: registration: no overlap: …", "scans 0 and 1: no
/// overlap after the best fit".
DentalPrecision EvaluatePrecision(std::span<const SurfaceMesh> scans,
                                  std::span<const Eigen::Isometry3d> initial_common_from_scan,
                                  const DentalEvaluationOptions& options = {});

/// The colour deviation map dental studies publish.
struct ArchDeviationPicture {
  /// Width of the occlusal panel, px, >= 200; its height follows the arch's shape, the side
  /// panels are half as wide, the colour bar adds 170 px at the right.
  int panel_px = 900;
  double range_mm = 0.05;      ///< ends of the colour scale (red +, blue −), > 0.
  double tolerance_mm = 0.01;  ///< green within ±tolerance, [0, range_mm).
  /// The jaw frame's occlusal and anterior directions (not parallel): the occlusal panel is
  /// seen from the occlusal side with anterior up.
  Eigen::Vector3d occlusal = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d anterior = Eigen::Vector3d::UnitY();
  /// Names the sides: on an upper jaw +x = anterior × occlusal is the patient's left, on a
  /// lower one the right.
  bool upper_jaw = true;
  std::string title;  ///< a line above the panels (e.g. BriefReport()); empty: none.
  /// Below the occlusal panel, four panels of each half arch (split by the plane through the
  /// midline): buccal (seen from outside) and lingual (seen from inside), occlusal side up.
  bool buccal_panels = true;
  bool IsValid(std::string* why = nullptr) const;
};

/// The scan (already in the reference frame: moved by reference_from_scan) coloured by its
/// signed deviations (#V, mm; NaN grey: excluded) with the tolerance palette (mesh/render.h),
/// orthographic, all panels of one row at one scale, a colour bar labelled in µm and the
/// tolerance, the title; H×W CV_8UC3 BGR, for cv::imwrite. Throws InvalidArgumentError
/// "arch picture: …" for invalid options, a scan without triangles, or a value count that
/// differs from the vertex count.
cv::Mat RenderArchDeviation(const SurfaceMesh& scan_in_reference_frame,
                            std::span<const float> distances_mm,
                            const ArchDeviationPicture& picture = {});

}  // namespace fringe
