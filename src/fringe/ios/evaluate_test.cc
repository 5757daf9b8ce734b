#include "fringe/ios/evaluate.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/ios/arch_test_util.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>

namespace fringe {
namespace {

using ios_test::MakeArch;
using ios_test::MakeScan;
using ios_test::ScanErrors;
using ios_test::SyntheticArch;
using testing::ErrorMessage;
using testing::TestRng;

// The reference: teeth at icosphere level 5 (10242 vertices each), gingiva at 0.2 mm pitch;
// 186 K vertices, 374 K triangles. The scans: level 4 and every other gingiva line, 47 K
// vertices, each a vertex of the reference, so the noise-free scan lies exactly on it.
const SyntheticArch& ReferenceArch() {
  static const SyntheticArch arch = MakeArch(5, 0.2, 1);
  return arch;
}
const SyntheticArch& ScanArch() {
  static const SyntheticArch arch = MakeArch(4, 0.2, 2);
  return arch;
}

// A scan pose far from the identity (the scanner's own frame): 20° about a tilted axis, 30 mm.
Eigen::Isometry3d ScanFromReference() {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::AngleAxisd(20.0 * M_PI / 180.0, Eigen::Vector3d(1, 2, 3).normalized())
                      .toRotationMatrix();
  pose.translation() = Eigen::Vector3d(12.0, -20.0, 19.0);
  return pose;
}

// The initial pose a landmark alignment would give: the truth off by 0.4° and 0.25 mm (≈0.5
// mm at the molars), inside the best fit's 1 mm gate.
Eigen::Isometry3d InitialGuess(const Eigen::Isometry3d& reference_from_scan) {
  Eigen::Isometry3d error = Eigen::Isometry3d::Identity();
  error.linear() = Eigen::AngleAxisd(0.4 * M_PI / 180.0, Eigen::Vector3d(-2, 1, 1).normalized())
                       .toRotationMatrix();
  error.translation() = Eigen::Vector3d(0.15, -0.1, 0.17);
  return error * reference_from_scan;
}

double RotationErrorRad(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle();
}

// Largest displacement the pose error causes on the arch (within 60 mm of the origin), mm.
double PoseErrorMm(const Eigen::Isometry3d& estimate, const Eigen::Isometry3d& truth) {
  const Eigen::Isometry3d e = estimate * truth.inverse();
  return (e.translation()).norm() + 60.0 * RotationErrorRad(estimate, truth);
}

// A noise-free resampling of the reference, moved far away: the best fit recovers the pose to
// float rounding and every deviation is zero to the reference's float coordinates.
TEST(DentalTruenessTest, AnExactResamplingHasZeroDeviationAndItsPoseIsRecovered) {
  auto rng = TestRng();
  const SurfaceMesh scan = MakeScan(ScanArch(), {}, ScanFromReference(), rng);
  const Eigen::Isometry3d truth = ScanFromReference().inverse();
  const DentalEvaluation e =
      EvaluateTrueness(scan, ReferenceArch().Reference(), InitialGuess(truth));
  EXPECT_LT(PoseErrorMm(e.reference_from_scan, truth), 2e-5);
  EXPECT_EQ(e.points, static_cast<long>(scan.vertices.size()));
  EXPECT_EQ(e.excluded, 0);
  EXPECT_LT(e.max_abs_mm, 2e-5);  // float coordinates at ~50 mm: ulp 4e-6 mm
  EXPECT_TRUE(e.best_fit.reliable) << e.best_fit.message;
  EXPECT_EQ(e.teeth.size(), 14u);
  // Every vertex is labelled with its own part (a vertex lies on its own surface; where a
  // tooth pierces the gingiva a few lie on both).
  long same = 0;
  for (size_t v = 0; v < scan.vertices.size(); ++v)
    same += e.labels[v] == ScanArch().vertex_labels[v];
  EXPECT_GT(same, 0.995 * scan.vertices.size());
  for (const CrossArchDistance& d : e.cross_arch) EXPECT_NEAR(d.error_mm, 0.0, 1e-4);
}

// Gaussian noise σ along the normals: RMS = σ, mean 0, (P90 − P10)/2 = 1.2816 σ (the normal
// distribution's 90th percentile). With the crowns inflated by a bias b on top: each tooth's
// RMS = sqrt(σ² + b²), mean = b, and the spread (P90 − P10)/2 stays 1.2816 σ; the whole scan's
// mean is b times the teeth's share of the points. Closed crowns make an inflation invisible
// to the best fit (the normals of a closed surface sum to zero, so no rigid motion absorbs
// it), which is why it shows in full. Tolerances: 47 K points give the RMS to 0.3 % and the
// spread to 0.5 % (1σ), a tooth's 2562 points 1.4 % and 2 %; the limits are about 4σ.
TEST(DentalTruenessTest, NoiseAndBiasLawsHold) {
  constexpr double kSigma = 0.010, kBias = 0.015;
  const Eigen::Isometry3d truth = ScanFromReference().inverse();
  for (double bias : {0.0, kBias}) {
    SCOPED_TRACE("bias " + std::to_string(bias));
    auto rng = TestRng();
    ScanErrors errors;
    errors.sigma_mm = kSigma;
    errors.tooth_bias_mm = bias;
    const SurfaceMesh scan = MakeScan(ScanArch(), errors, ScanFromReference(), rng);
    const DentalEvaluation e =
        EvaluateTrueness(scan, ReferenceArch().Reference(), InitialGuess(truth));
    // The pose: 47 K points at σ = 10 µm pin it to ~0.1 µm; 1 µm allows for the pairs at the
    // seams of teeth and gingiva. The inflation is invisible to the fit only as far as the
    // pairs it keeps are spread evenly over each crown; those it drops (at the seams, by the
    // curvature and normal tests) let it take up a little: 0.25 b at most.
    EXPECT_LT(PoseErrorMm(e.reference_from_scan, truth), 1e-3 + 0.25 * bias);
    std::cout << "pose error " << 1000.0 * PoseErrorMm(e.reference_from_scan, truth) << " um\n";
    EXPECT_EQ(e.excluded, 0);
    long tooth_points = 0;
    for (const ToothTrueness& t : e.teeth) {
      SCOPED_TRACE("tooth " + std::to_string(t.fdi));
      tooth_points += t.points;
      EXPECT_NEAR(t.rms_mm, std::hypot(kSigma, bias), 0.06 * std::hypot(kSigma, bias));
      EXPECT_NEAR(t.mean_mm, bias, 0.1 * kSigma);  // σ/sqrt(2562) = 0.02 σ
      EXPECT_NEAR(t.range_mm, 1.2816 * kSigma, 0.08 * 1.2816 * kSigma);
    }
    const double share = static_cast<double>(tooth_points) / e.points;
    EXPECT_NEAR(e.mean_mm, share * bias, 0.02 * kSigma + 0.03 * bias);
    EXPECT_NEAR(e.rms_mm, std::sqrt(kSigma * kSigma + share * bias * bias), 0.015 * e.rms_mm);
    if (bias == 0.0) {
      EXPECT_NEAR(e.range_mm, 1.2816 * kSigma, 0.02 * 1.2816 * kSigma);
      EXPECT_NEAR(e.p95_abs_mm, 1.96 * kSigma, 0.03 * 1.96 * kSigma);
    }
    std::cout << e.BriefReport() << "\n";
  }
}

// Points the reference does not have (here 300 specks 1–3 mm above the crowns) are excluded,
// counted, NaN and labelled −1; the figures of the rest are those of the noise alone.
TEST(DentalTruenessTest, OutliersAreExcludedAndCounted) {
  constexpr double kSigma = 0.010;
  auto rng = TestRng();
  ScanErrors errors;
  errors.sigma_mm = kSigma;
  SurfaceMesh scan = MakeScan(ScanArch(), errors, Eigen::Isometry3d::Identity(), rng);
  const size_t surface_vertices = scan.vertices.size();
  std::uniform_int_distribution<size_t> pick(0, surface_vertices - 1);
  std::uniform_real_distribution<double> height(1.0, 3.0);
  while (scan.vertices.size() < surface_vertices + 300) {
    const size_t v = pick(rng);
    if (ScanArch().vertex_labels[v] == 0 || ScanArch().normals[v].z() < 0.8) continue;
    scan.vertices.push_back(scan.vertices[v] + Eigen::Vector3f(0, 0, height(rng)));
  }
  const DentalEvaluation e =
      EvaluateTrueness(scan, ReferenceArch().Reference(), Eigen::Isometry3d::Identity());
  EXPECT_EQ(e.excluded, 300);
  EXPECT_EQ(e.points, static_cast<long>(surface_vertices));
  for (size_t v = surface_vertices; v < scan.vertices.size(); ++v) {
    EXPECT_TRUE(std::isnan(e.distances_mm[v]));
    EXPECT_EQ(e.labels[v], -1);
  }
  EXPECT_NEAR(e.rms_mm, kSigma, 0.015 * kSigma);
  EXPECT_LT(PoseErrorMm(e.reference_from_scan, Eigen::Isometry3d::Identity()), 1e-3);
}

// Cross-arch distances: tooth 16 displaced by 20 µm away from 26 (a scan whose arch is too
// wide there) gives a 16–26 error of +20 µm, the other pairs none, wherever the scan lies and
// however the best fit spreads the misfit. Each error is known to its own σ (the local fits'
// covariances; CrossArchSigmaIsTheScatterOfRepeatedScans checks it): at σ = 5 µm noise and
// ~2500 points per tooth, about 1 µm for a labelled tooth; the limits are 4σ.
TEST(DentalTruenessTest, CrossArchErrorIsTheDisplacementOfOneTooth) {
  constexpr double kShift = 0.020;
  auto rng = TestRng();
  const SyntheticArch& reference = ReferenceArch();
  const Eigen::Vector3d away =
      (reference.landmarks.at(16) - reference.landmarks.at(26)).normalized();
  ScanErrors errors;
  errors.sigma_mm = 0.005;
  errors.tooth_shifts[16] = kShift * away;
  const SurfaceMesh scan = MakeScan(ScanArch(), errors, ScanFromReference(), rng);
  const Eigen::Isometry3d truth = ScanFromReference().inverse();
  const DentalEvaluation e = EvaluateTrueness(scan, reference.Reference(), InitialGuess(truth));
  // The default pairs of an upper jaw: first molars, canines, central incisors.
  ASSERT_EQ(e.cross_arch.size(), 3u);
  EXPECT_EQ(std::pair(e.cross_arch[0].a, e.cross_arch[0].b), std::pair(16, 26));
  EXPECT_EQ(std::pair(e.cross_arch[1].a, e.cross_arch[1].b), std::pair(13, 23));
  EXPECT_EQ(std::pair(e.cross_arch[2].a, e.cross_arch[2].b), std::pair(11, 21));
  for (const CrossArchDistance& d : e.cross_arch) {
    SCOPED_TRACE(std::to_string(d.a) + "-" + std::to_string(d.b));
    EXPECT_DOUBLE_EQ(d.reference_mm,
                     (reference.landmarks.at(d.a) - reference.landmarks.at(d.b)).norm());
    EXPECT_DOUBLE_EQ(d.error_mm, d.scan_mm - d.reference_mm);
    EXPECT_LT(d.sigma_mm, 0.0015);
    EXPECT_NEAR(d.error_mm, d.a == 16 ? kShift : 0.0, 4.0 * d.sigma_mm);
  }
  EXPECT_TRUE(e.message.empty()) << e.message;
  std::cout << e.BriefReport() << "\n";

  // Without labels, a region of 5 mm about each landmark (the crown above its widest part)
  // gives the same; a dome of a crown pins the rotation less (σ up to ~3 µm here).
  DentalReference unlabelled = reference.Reference();
  unlabelled.triangle_labels.clear();
  DentalEvaluationOptions options;
  options.tooth_fit_radius_mm = 5.0;
  options.cross_arch_pairs = {{16, 26}, {13, 23}};
  const DentalEvaluation r = EvaluateTrueness(scan, unlabelled, InitialGuess(truth), options);
  ASSERT_EQ(r.cross_arch.size(), 2u);
  for (const CrossArchDistance& d : r.cross_arch) {
    SCOPED_TRACE(std::to_string(d.a) + "-" + std::to_string(d.b));
    EXPECT_LT(d.sigma_mm, 0.004);
    EXPECT_NEAR(d.error_mm, d.a == 16 ? kShift : 0.0, 4.0 * d.sigma_mm);
  }
  EXPECT_TRUE(r.teeth.empty());
  EXPECT_TRUE(std::isnan(r.coverage));
  std::cout << r.BriefReport() << "\n";
}

// A tooth the scan missed: its cross-arch figures are NaN ("n/a" in the report) and the
// message says why; the other pairs and the trueness figures are unaffected.
TEST(DentalTruenessTest, AToothTheScanMissedHasNoCrossArchFigure) {
  auto rng = TestRng();
  ScanErrors errors;
  errors.sigma_mm = 0.005;
  const SurfaceMesh full = MakeScan(ScanArch(), errors, Eigen::Isometry3d::Identity(), rng);
  std::vector<std::uint8_t> keep(full.vertices.size());
  for (size_t v = 0; v < keep.size(); ++v) keep[v] = ScanArch().vertex_labels[v] != 26;
  const DentalEvaluation e = EvaluateTrueness(
      SelectVertices(full, keep), ReferenceArch().Reference(), Eigen::Isometry3d::Identity());
  ASSERT_EQ(e.cross_arch.size(), 3u);
  EXPECT_TRUE(std::isnan(e.cross_arch[0].scan_mm));
  EXPECT_TRUE(std::isnan(e.cross_arch[0].error_mm));
  EXPECT_TRUE(std::isnan(e.cross_arch[0].sigma_mm));
  EXPECT_TRUE(std::isfinite(e.cross_arch[1].error_mm));
  EXPECT_THAT(e.message, ::testing::HasSubstr("tooth 26: 0 scan points, too few for its fit"));
  EXPECT_THAT(e.BriefReport(), ::testing::HasSubstr("16\u201326 n/a"));
  EXPECT_EQ(e.teeth.size(), 13u);
  EXPECT_NEAR(e.rms_mm, 0.005, 0.0002);
}

// The σ each cross-arch error comes with is the scatter of that error over repeated scans:
// six noisy scans (σ = 10 µm) of the exact arch, three pairs each: the RMS of error/σ over
// the 18 is 1 within the chi-square interval of 18 samples (95 %: 0.67–1.31), widened to
// 0.6–1.5.
TEST(DentalTruenessTest, CrossArchSigmaIsTheScatterOfRepeatedScans) {
  auto rng = TestRng();
  ScanErrors errors;
  errors.sigma_mm = 0.010;
  DentalEvaluationOptions options;
  options.coverage_reach_mm = 1e-3;  // coverage is not what this test is about
  double sum2 = 0.0;
  int n = 0;
  for (int k = 0; k < 6; ++k) {
    const SurfaceMesh scan = MakeScan(ScanArch(), errors, Eigen::Isometry3d::Identity(), rng);
    const DentalEvaluation e =
        EvaluateTrueness(scan, ReferenceArch().Reference(), Eigen::Isometry3d::Identity(), options);
    for (const CrossArchDistance& d : e.cross_arch) {
      sum2 += (d.error_mm / d.sigma_mm) * (d.error_mm / d.sigma_mm);
      ++n;
    }
  }
  ASSERT_EQ(n, 18);
  const double ratio = std::sqrt(sum2 / n);
  EXPECT_GT(ratio, 0.6);
  EXPECT_LT(ratio, 1.5);
  std::cout << "RMS of error / sigma over " << n << " cross-arch distances: " << ratio << "\n";
}

// Coverage: a complete scan covers the teeth; one without the top 3 mm of tooth 11's crown
// misses that cap's area, less the rim the reach bridges: between the cap's share of the
// tooth area and the share of the cap above z = −2 mm + reach.
TEST(DentalTruenessTest, CoverageIsTheToothAreaTheScanReaches) {
  auto rng = TestRng();
  ScanErrors errors;
  errors.sigma_mm = 0.005;
  const SurfaceMesh full = MakeScan(ScanArch(), errors, Eigen::Isometry3d::Identity(), rng);
  const DentalReference reference = ReferenceArch().Reference();
  const DentalEvaluation e = EvaluateTrueness(full, reference, Eigen::Isometry3d::Identity());
  EXPECT_GT(e.coverage, 0.999);
  EXPECT_GT(e.coverage_reach_mm, 0.0);

  std::vector<std::uint8_t> keep(full.vertices.size(), 1);
  for (size_t v = 0; v < keep.size(); ++v) {
    keep[v] = !(ScanArch().vertex_labels[v] == 11 && ScanArch().mesh.vertices[v].z() > -2.0f);
  }
  const SurfaceMesh holed = SelectVertices(full, keep);
  DentalEvaluationOptions options;
  options.coverage_reach_mm = 0.3;  // above the scan's 0.17 mm farthest centroid gap, for σ
  const DentalEvaluation h =
      EvaluateTrueness(holed, reference, Eigen::Isometry3d::Identity(), options);
  double teeth = 0.0, cap = 0.0, inner_cap = 0.0;
  const SurfaceMesh& mesh = reference.mesh;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    if (reference.triangle_labels[t] == 0) continue;
    const Eigen::Vector3i& f = mesh.triangles[t];
    const Eigen::Vector3f a = mesh.vertices[f(0)], b = mesh.vertices[f(1)], c = mesh.vertices[f(2)];
    const double area = 0.5 * (b - a).cross(c - a).norm();
    const float z = (a.z() + b.z() + c.z()) / 3.0f;
    teeth += area;
    if (reference.triangle_labels[t] == 11 && z > -2.0f) cap += area;
    if (reference.triangle_labels[t] == 11 && z > -2.0f + 0.3f) inner_cap += area;
  }
  EXPECT_GE(h.coverage, 1.0 - cap / teeth - 1e-3);
  EXPECT_LE(h.coverage, 1.0 - inner_cap / teeth);
  EXPECT_DOUBLE_EQ(h.coverage_reach_mm, 0.3);
  std::cout << "coverage: complete " << e.coverage << " (reach " << e.coverage_reach_mm
            << " mm), without the cap " << h.coverage << " (bounds " << 1.0 - cap / teeth << " to "
            << 1.0 - inner_cap / teeth << ")\n";
}

// Precision: two (three) scans with independent noise σ at the same sampling differ point for
// point by σ·sqrt(2): RMS = 1.414 σ, (P90 − P10)/2 = 1.2816 · 1.414 σ. 47 K points per pair: 0.3
// % (1σ); the closest point on a noisy surface lies a little nearer than the one straight
// across, hence a one-sided allowance below.
TEST(DentalPrecisionTest, RepeatedScansDifferBySigmaTimesSqrt2) {
  constexpr double kSigma = 0.010;
  auto rng = TestRng();
  ScanErrors errors;
  errors.sigma_mm = kSigma;
  std::vector<SurfaceMesh> scans;
  std::vector<Eigen::Isometry3d> poses;
  for (int k = 0; k < 3; ++k) {
    Eigen::Isometry3d scan_from_reference = Eigen::Isometry3d::Identity();
    scan_from_reference.linear() =
        Eigen::AngleAxisd(0.1 * k, Eigen::Vector3d(0, 1, 1).normalized()).toRotationMatrix();
    scan_from_reference.translation() = Eigen::Vector3d(3.0 * k, 0.0, -k);
    scans.push_back(MakeScan(ScanArch(), errors, scan_from_reference, rng));
    poses.push_back(k == 1 ? InitialGuess(scan_from_reference.inverse())
                           : scan_from_reference.inverse());
  }
  const DentalPrecision p = EvaluatePrecision(scans, poses);
  ASSERT_EQ(p.pairs.size(), 3u);
  EXPECT_EQ(std::get<0>(p.pairs[2]), 1);
  EXPECT_EQ(std::get<1>(p.pairs[2]), 2);
  for (const auto& [i, j, rms] : p.pairs) {
    EXPECT_NEAR(rms, std::sqrt(2.0) * kSigma, 0.03 * std::sqrt(2.0) * kSigma) << i << "-" << j;
  }
  EXPECT_NEAR(
      p.mean_range_mm, 1.2816 * std::sqrt(2.0) * kSigma, 0.04 * 1.2816 * std::sqrt(2.0) * kSigma);
  EXPECT_GE(p.max_rms_mm, p.mean_rms_mm);
  for (long excluded : p.pair_excluded) EXPECT_EQ(excluded, 0);
  std::cout << p.BriefReport() << "\n";
}

TEST(DentalEvaluationTest, BadInputsAreErrors) {
  const SyntheticArch arch = MakeArch(2, 1.0, 1);
  const DentalReference reference = arch.Reference();
  const SurfaceMesh scan = arch.mesh;
  const Eigen::Isometry3d id = Eigen::Isometry3d::Identity();
  EXPECT_EQ(ErrorMessage([&] { EvaluateTrueness(SurfaceMesh{}, reference, id); }),
            "dental evaluation: the scan has no vertices");
  DentalReference bad = reference;
  bad.triangle_labels.pop_back();
  EXPECT_EQ(ErrorMessage([&] { EvaluateTrueness(scan, bad, id); }),
            "dental evaluation: reference: triangle_labels: " +
                std::to_string(reference.triangle_labels.size() - 1) + " entries for " +
                std::to_string(reference.mesh.triangles.size()) + " triangles");
  bad = reference;
  bad.triangle_labels[3] = 19;
  EXPECT_EQ(ErrorMessage([&] { EvaluateTrueness(scan, bad, id); }),
            "dental evaluation: reference: triangle_labels[3]: 19 is not an FDI tooth number or 0");
  bad = reference;
  bad.landmarks[16] = Eigen::Vector3d(NAN, 0, 0);
  EXPECT_EQ(ErrorMessage([&] { EvaluateTrueness(scan, bad, id); }),
            "dental evaluation: reference: landmarks[16] is not finite");
  bad = reference;
  bad.mesh.triangles.clear();
  bad.triangle_labels.clear();
  EXPECT_EQ(ErrorMessage([&] { EvaluateTrueness(scan, bad, id); }),
            "dental evaluation: reference: mesh has no triangles");
  DentalEvaluationOptions options;
  options.cross_arch_pairs = {{16, 28}};
  EXPECT_EQ(ErrorMessage([&] { EvaluateTrueness(scan, reference, id, options); }),
            "dental evaluation: cross_arch_pairs[0]: tooth 28 has no triangles in the reference");
  options.cross_arch_pairs = {{16, 26}, {13, 19}};
  EXPECT_EQ(ErrorMessage([&] { EvaluateTrueness(scan, reference, id, options); }),
            "dental evaluation: options: cross_arch_pairs[1]: 19 is not an FDI tooth number");
  options.cross_arch_pairs = {{16, 16}};
  EXPECT_EQ(ErrorMessage([&] { EvaluateTrueness(scan, reference, id, options); }),
            "dental evaluation: options: cross_arch_pairs[0]: a tooth paired with itself (16)");
  bad = reference;
  bad.landmarks.erase(26);
  options.cross_arch_pairs = {{16, 26}};
  EXPECT_EQ(ErrorMessage([&] { EvaluateTrueness(scan, bad, id, options); }),
            "dental evaluation: cross_arch_pairs[0]: tooth 26 has no landmark");
  bad = reference;
  bad.triangle_labels.clear();
  EXPECT_EQ(ErrorMessage([&] { EvaluateTrueness(scan, bad, id, options); }),
            "dental evaluation: cross_arch_pairs need triangle_labels or tooth_fit_radius_mm > 0");
  options = {};
  options.max_distance_mm = -1.0;
  EXPECT_EQ(ErrorMessage([&] { EvaluateTrueness(scan, reference, id, options); }),
            "dental evaluation: options: max_distance_mm must be > 0, got -1");
  options = {};
  options.alignment.max_correspondence_mm = 0.0;
  EXPECT_EQ(
      ErrorMessage([&] { EvaluateTrueness(scan, reference, id, options); }),
      "dental evaluation: options: alignment.max_correspondence_mm must be > 0, got 0.000000");
  Eigen::Isometry3d nan = id;
  nan.translation().x() = NAN;
  EXPECT_EQ(ErrorMessage([&] { EvaluateTrueness(scan, reference, nan); }),
            "dental evaluation: initial_reference_from_scan is not finite");
  // Nothing within the gate at the initial pose, and nothing within max_distance_mm after it.
  Eigen::Isometry3d far = id;
  far.translation().z() = 50.0;
  EXPECT_THAT(
      ErrorMessage([&] { EvaluateTrueness(scan, reference, far); }),
      ::testing::StartsWith("dental evaluation: best fit: registration: no overlap: 0 of "));
  // A noisy scan (σ = 50 µm) and an exclusion distance no deviation meets.
  auto rng = TestRng();
  ScanErrors errors;
  errors.sigma_mm = 0.05;
  const SurfaceMesh noisy = MakeScan(arch, errors, id, rng);
  options = {};
  options.max_distance_mm = 1e-9;
  EXPECT_EQ(ErrorMessage([&] { EvaluateTrueness(noisy, reference, id, options); }),
            "dental evaluation: no overlap: none of the " + std::to_string(noisy.vertices.size()) +
                " scan points lies within 1e-09 mm of the reference after the best fit");

  const std::vector<SurfaceMesh> one = {scan};
  const std::vector<Eigen::Isometry3d> one_pose = {id};
  EXPECT_EQ(ErrorMessage([&] { EvaluatePrecision(one, one_pose); }),
            "dental precision: 1 scan; at least 2 repeated scans are needed");
  const std::vector<SurfaceMesh> two = {scan, scan};
  EXPECT_EQ(ErrorMessage([&] { EvaluatePrecision(two, one_pose); }),
            "dental precision: 2 scans but 1 initial poses");
  std::vector<SurfaceMesh> cloud = two;
  cloud[1].triangles.clear();
  const std::vector<Eigen::Isometry3d> two_poses = {id, id};
  EXPECT_EQ(ErrorMessage([&] { EvaluatePrecision(cloud, two_poses); }),
            "dental precision: scan 1: no triangles (each scan is the surface others are measured "
            "against)");

  ArchDeviationPicture picture;
  const std::vector<float> values(scan.vertices.size(), 0.0f);
  EXPECT_EQ(ErrorMessage([&] { RenderArchDeviation(scan, std::span(values).first(5), picture); }),
            "arch picture: 5 deviations for " + std::to_string(scan.vertices.size()) + " vertices");
  picture.tolerance_mm = 0.1;
  EXPECT_EQ(ErrorMessage([&] { RenderArchDeviation(scan, values, picture); }),
            "arch picture: tolerance_mm must be in [0, range_mm), got 0.1");
}

// The published kind of map: a scan (the parts a scanner sees) whose arch is 0.1 % too wide
// across (x) with noise σ = 5 µm and tooth 26 sitting 30 µm high. The picture: the occlusal panel,
// four half-arch side panels, the colour bar; written to $FRINGE_FIGURE_DIR/deviation.png when that
// is set.
TEST(DentalPictureTest, DeviationMapShowsTheArchSeenFromTheOcclusalSide) {
  auto rng = TestRng();
  ScanErrors errors;
  errors.sigma_mm = 0.005;
  errors.tooth_shifts[26] = Eigen::Vector3d(0, 0, 0.030);
  errors.warp = [](const Eigen::Vector3d& p) {
    return Eigen::Vector3d(p.x() * 1.001, p.y(), p.z());
  };
  // What a scanner sees: the crowns above the gingiva, the gingiva; the same of the reference.
  const std::vector<std::uint8_t> visible = ios_test::VisibleVertices(ScanArch());
  const SurfaceMesh scan =
      SelectVertices(MakeScan(ScanArch(), errors, ScanFromReference(), rng), visible);
  std::vector<int> vertex_labels;
  std::vector<float> normal_z;
  for (size_t v = 0; v < visible.size(); ++v) {
    if (!visible[v]) continue;
    vertex_labels.push_back(ScanArch().vertex_labels[v]);
    normal_z.push_back(ScanArch().normals[v].z());
  }
  const std::vector<std::uint8_t> seen = ios_test::VisibleVertices(ReferenceArch());
  DentalReference reference = ReferenceArch().Reference();
  reference.mesh = SelectVertices(reference.mesh, seen);
  reference.triangle_labels.clear();
  for (size_t t = 0; t < ReferenceArch().mesh.triangles.size(); ++t) {
    const Eigen::Vector3i& f = ReferenceArch().mesh.triangles[t];
    if (seen[f(0)] && seen[f(1)] && seen[f(2)]) {
      reference.triangle_labels.push_back(ReferenceArch().triangle_labels[t]);
    }
  }
  ASSERT_EQ(reference.triangle_labels.size(), reference.mesh.triangles.size());
  const Eigen::Isometry3d truth = ScanFromReference().inverse();
  const DentalEvaluation e = EvaluateTrueness(scan, reference, InitialGuess(truth));
  EXPECT_GT(e.coverage, 0.99);
  SurfaceMesh moved = scan;
  TransformMesh(&moved, e.reference_from_scan);
  ArchDeviationPicture picture;
  picture.title =
      "Synthetic upper arch, 0.1 % too wide, tooth 26 30 \u00b5m too high, noise 5 "
      "\u00b5m \u2014 " +
      e.BriefReport();
  const cv::Mat image = RenderArchDeviation(moved, e.distances_mm, picture);
  ASSERT_EQ(image.type(), CV_8UC3);
  EXPECT_EQ(image.cols, picture.panel_px + 170);
  EXPECT_GT(image.rows, picture.panel_px);
  // The occlusal panel: tooth 26 (+x, patient's left on an upper jaw, so right on screen) is
  // warm where its top is; the background white.
  EXPECT_EQ(image.at<cv::Vec3b>(5, 5), cv::Vec3b(255, 255, 255));
  if (const char* dir = std::getenv("FRINGE_FIGURE_DIR")) {
    std::filesystem::create_directories(dir);
    ASSERT_TRUE(cv::imwrite(std::string(dir) + "/deviation.png", image));
  }
  // Tooth 26 is lifted by 30 µm: the vertices on its top (normal within 25° of +z) deviate by
  // about that (less what the best fit spreads over the arch), those of 16 by little.
  const auto top_mean = [&](int fdi) {
    double sum = 0.0;
    long n = 0;
    for (size_t v = 0; v < scan.vertices.size(); ++v) {
      if (vertex_labels[v] == fdi && normal_z[v] > 0.9f) {
        sum += e.distances_mm[v], ++n;
      }
    }
    return sum / n;
  };
  EXPECT_GT(top_mean(26), 0.020);
  EXPECT_LT(std::abs(top_mean(16)), 0.010);
}

}  // namespace
}  // namespace fringe
