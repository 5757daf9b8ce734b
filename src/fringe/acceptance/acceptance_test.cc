#include "fringe/acceptance/acceptance.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/eval/evaluate.h"
#include "fringe/sim/scene.h"

#include <Eigen/Geometry>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <numbers>

namespace fringe {
namespace {

using ::testing::HasSubstr;

// Figures on float32 points relative to the artefact (figures_test.cc): 2e-5 mm.
constexpr double kFloatTolMm = 2e-5;
// The simulator's exact surface points are float32 maps at ~350 mm, whose spacing is
// 2^-24·512 mm = 3.05e-5 mm: the range of residuals (P_F, F) of exact points spans up to about
// one such step, and a fit of thousands of them moves by far less. 1e-4 mm = three steps.
constexpr double kTruthTolMm = 1e-4;

// A small run: the built-in VDI rig's camera at 320 px (f = 650 px), one position of each
// kind beside a second sphere.
AcceptanceOptions SmallRun() {
  AcceptanceOptions options;
  options.camera_width = 320;
  options.protocol.sphere_positions = 2;
  options.protocol.ball_bar_positions = 1;
  options.protocol.plane_positions = 1;
  return options;
}

TEST(Acceptance, NoiseFreeRunShowsOnlyTheDeterministicError) {
  // Without sensor noise what is left is the scanner's deterministic error, mostly the 8-bit
  // projector image: its quantization error, uniform with σ = 1/(255·√12) of full scale on a
  // sinusoid of amplitude 0.5, acts on the phase as noise would (DESIGN.md §4):
  // σ_φ = sqrt(2/N)·σ/0.5, σ_u = (W_p/periods)·σ_φ/(2π), σ_z = z²·σ_u/(f_p·b).
  const Scene rig = MakeBuiltInScene("vdi-sphere");
  const double sigma_pattern = 1.0 / (255.0 * std::sqrt(12.0));
  const double sigma_phase = std::sqrt(2.0 / 4.0) * sigma_pattern / 0.5;
  const double sigma_u = (1280.0 / 64.0) * sigma_phase / (2.0 * std::numbers::pi);
  const double sigma_z = 350.0 * 350.0 * sigma_u / (1900.0 * 110.0);  // ≈ 3.0 um
  // The figures must stay within what an error of that size can make: |P_S|, |SD| <= 2·σ_z
  // (a uniform radial offset of 1·σ_z changes a diameter by 2·σ_z; measured 0.2-0.8·σ_z),
  // P_F, F <= 8·σ_z (the range of ~10^4-10^5 Gaussian-like values is ±4.3σ; measured
  // 4-5·σ_z). 640 px with one sample per pixel: a 320 px camera's footprint and supersampled
  // pixels on the silhouette (mixed pixels) add tens of micrometres on spheres, a real
  // effect of coarse pixels that this law does not cover.
  AcceptanceOptions options = SmallRun();
  options.camera_width = 640;
  options.noise = false;
  std::vector<EvaluationReport> by_truth;  // eval's figures, segmented by the truth's ids
  const auto observer = [&](const PositionData& data) {
    by_truth.push_back(
        Evaluate(data.reconstruction.xyz, data.reconstruction.valid, data.simulation.truth));
  };
  const AcceptanceResult result = RunAcceptance(rig, options, {}, observer);
  ASSERT_EQ(result.positions.size(), 4u);
  for (size_t i = 0; i < result.positions.size(); ++i) {
    const PositionResult& r = result.positions[i];
    const EvaluationReport& truth_ids = by_truth[i];
    SCOPED_TRACE(r.position.Label());
    EXPECT_GT(r.measured.points, 2000);
    // The engine sees the 12-bit images as 12-bit (significant bits from the rig's sensor):
    // all lit pixels but the spheres' terminator band (~1 %) decode.
    EXPECT_GT(r.completeness, 0.98);
    switch (r.position.kind) {
      case ArtefactKind::kSphere:
        EXPECT_LE(std::abs(r.measured.size_mm), 2.0 * sigma_z);
        EXPECT_LE(r.measured.form_mm, 8.0 * sigma_z);
        // The geometric segmentation finds what the truth's object ids give, so the figures
        // agree with eval's (differences: points beyond 1.25 r, none here): 1e-4 mm.
        EXPECT_NEAR(r.measured.size_mm, truth_ids.objects[0].size_error_mm, kTruthTolMm);
        EXPECT_NEAR(r.measured.form_mm, truth_ids.objects[0].form_error_mm, kTruthTolMm);
        // The evaluation alone adds nothing: the same fits on the exact surface points.
        EXPECT_NEAR(r.truth.size_mm, 0.0, kTruthTolMm);
        EXPECT_NEAR(r.truth.form_mm, 0.0, kTruthTolMm);
        break;
      case ArtefactKind::kBallBar:
        EXPECT_LE(std::abs(r.measured.spacing_mm), 2.0 * sigma_z);
        EXPECT_NEAR(r.measured.spacing_mm, truth_ids.sphere_spacing_errors[0].second, kTruthTolMm);
        EXPECT_NEAR(r.truth.spacing_mm, 0.0, kTruthTolMm);
        break;
      case ArtefactKind::kPlane:
        // The plate fills the law's conditions: its along-ray RMS is σ_z within 25 %.
        EXPECT_NEAR(r.rms_mm, sigma_z, 0.25 * sigma_z);
        EXPECT_LE(r.measured.flatness_mm, 8.0 * sigma_z);
        EXPECT_NEAR(r.truth.flatness_mm, 0.0, kTruthTolMm);
        break;
    }
  }
}

TEST(Acceptance, NoiseRaisesTheFormFiguresAndSeedsReplay) {
  // With the rig's shot and read noise the form figures grow beyond the noise-free ones
  // (a range of thousands of noisy residuals is several σ wide), and the same seed gives the
  // same figures bit for bit (the simulator's noise is a pure function of seed and pixel).
  AcceptanceOptions options = SmallRun();
  options.protocol.ball_bar_positions = 0;
  options.protocol.plane_positions = 0;
  options.protocol.sphere_positions = 1;
  const Scene rig = MakeBuiltInScene("vdi-sphere");
  const AcceptanceResult noisy = RunAcceptance(rig, options);
  const AcceptanceResult again = RunAcceptance(rig, options);
  options.noise = false;
  const AcceptanceResult clean = RunAcceptance(rig, options);
  EXPECT_GT(noisy.positions[0].measured.form_mm, clean.positions[0].measured.form_mm);
  EXPECT_EQ(noisy.positions[0].measured.form_mm, again.positions[0].measured.form_mm);
  EXPECT_EQ(noisy.positions[0].measured.size_mm, again.positions[0].measured.size_mm);
}

TEST(Acceptance, VerdictsFollowTheMpes) {
  AcceptanceResult result;
  const auto add = [&](ArtefactKind kind, double main, double form) {
    PositionResult r;
    r.position.kind = kind;
    r.position.diameter_mm = 30.0;
    r.position.length_mm = 100.0;
    r.measured.size_mm = kind == ArtefactKind::kSphere ? main : NAN;
    r.measured.form_mm = kind == ArtefactKind::kSphere ? form : NAN;
    r.measured.spacing_mm = kind == ArtefactKind::kBallBar ? main : NAN;
    r.measured.flatness_mm = kind == ArtefactKind::kPlane ? main : NAN;
    result.positions.push_back(r);
  };
  add(ArtefactKind::kSphere, -0.004, 0.010);
  add(ArtefactKind::kSphere, 0.002, 0.012);
  add(ArtefactKind::kBallBar, -0.006, NAN);
  add(ArtefactKind::kPlane, 0.020, NAN);

  JudgePositions({}, &result);  // no MPE: figures, no verdict
  EXPECT_DOUBLE_EQ(result.summary.max_abs_size_mm, 0.004);
  EXPECT_DOUBLE_EQ(result.summary.max_form_mm, 0.012);
  EXPECT_DOUBLE_EQ(result.summary.max_abs_spacing_mm, 0.006);
  EXPECT_DOUBLE_EQ(result.summary.max_flatness_mm, 0.020);
  EXPECT_FALSE(result.summary.any_mpe);
  EXPECT_TRUE(result.summary.pass);

  MaximumPermissibleErrors mpe;
  mpe.size = ParseMpeLimit("0.005", "P_S");
  mpe.form = ParseMpeLimit("0.011", "P_F");            // sphere 2 fails on form alone
  mpe.spacing = ParseMpeLimit("0.001+L/20000", "SD");  // 0.006 at L = 100 mm: met at equality
  mpe.flatness = ParseMpeLimit("0.019", "F");          // the plate fails
  JudgePositions(mpe, &result);
  EXPECT_TRUE(result.positions[0].pass);
  EXPECT_FALSE(result.positions[1].pass);
  EXPECT_TRUE(result.positions[1].main.pass);
  EXPECT_FALSE(result.positions[1].form.pass);
  EXPECT_TRUE(result.positions[2].pass);
  EXPECT_DOUBLE_EQ(result.positions[2].main.limit_mm, 0.006);
  EXPECT_FALSE(result.positions[3].pass);
  EXPECT_EQ(result.summary.failed_positions, 2);
  EXPECT_FALSE(result.summary.pass);
  EXPECT_TRUE(result.summary.any_mpe);
  EXPECT_EQ(result.ToJson()["summary"]["verdict"], "fail");

  // A position without a fit fails a given MPE and leaves the worst figure unknown.
  result.positions[0].measured.size_mm = NAN;
  JudgePositions(mpe, &result);
  EXPECT_FALSE(result.positions[0].pass);
  EXPECT_TRUE(std::isnan(result.summary.max_abs_size_mm));
}

TEST(Acceptance, BadInputsAreNamed) {
  const Scene rig = MakeBuiltInScene("vdi-sphere");
  AcceptanceOptions options = SmallRun();
  options.mpe.size.a_mm = -0.01;
  EXPECT_EQ(testing::ErrorMessage([&] { RunAcceptance(rig, options); }),
            "acceptance: mpe: P_S: a must be finite and >= 0 (got -0.01)");
  options = SmallRun();
  options.protocol.sphere_positions = 0;
  options.protocol.ball_bar_positions = 0;
  options.protocol.plane_positions = 0;
  EXPECT_EQ(testing::ErrorMessage([&] { RunAcceptance(rig, options); }),
            "acceptance: protocol: sphere_positions, ball_bar_positions, plane_positions: all "
            "0, at least one position is needed");
  // A projector turned away from the camera's field: no measuring volume.
  Scene away = rig;
  away.calibration.R =
      Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitY()).toRotationMatrix() *
      away.calibration.R;
  EXPECT_EQ(testing::ErrorMessage([&] { RunAcceptance(away, SmallRun()); }),
            "measuring volume is empty: the optical axes of camera and projector do not cross "
            "in front of the camera (give near_mm and far_mm)");
  options = SmallRun();
  options.camera_width = 4;
  EXPECT_EQ(testing::ErrorMessage([&] { RunAcceptance(rig, options); }),
            "acceptance: camera_width must be 0 or >= 8, got 4");
}

// --- Part 3 ------------------------------------------------------------------------------

// A view of the exact sphere from a camera at `eye` looking at the centre: the visible cap's
// points (a Fibonacci lattice) in the view's frame, as a #P×1 map, and its world_from_view.
View SphereView(const Eigen::Vector3d& center, double radius, const Eigen::Vector3d& eye) {
  const Eigen::Vector3d z = (center - eye).normalized();
  const Eigen::Vector3d x = z.unitOrthogonal();
  Eigen::Matrix3d rotation;
  rotation << x, z.cross(x), z;  // columns: view axes in the world
  View view;
  view.world_from_view = Eigen::Isometry3d::Identity();
  view.world_from_view.linear() = rotation;
  view.world_from_view.translation() = eye;
  std::vector<cv::Vec3f> points;
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  const int n = 4000;
  for (int i = 0; i < n; ++i) {
    const double zz = 1.0 - 2.0 * (i + 0.5) / n;
    const double r = std::sqrt(1.0 - zz * zz);
    const Eigen::Vector3d d(r * std::cos(golden * i), r * std::sin(golden * i), zz);
    const Eigen::Vector3d p = center + radius * d;
    if (d.dot(eye - p) <= 0.0) continue;  // faces away from this view
    const Eigen::Vector3d q = view.world_from_view.inverse() * p;
    points.emplace_back(
        static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z()));
  }
  view.xyz = cv::Mat_<cv::Vec3f>(points, true);
  return view;
}

MultiViewPosition SphereAllRound(const Eigen::Vector3d& center, double diameter) {
  MultiViewPosition p;
  p.position.kind = ArtefactKind::kSphere;
  p.position.centers = {center};
  p.position.diameter_mm = diameter;
  for (int k = 0; k < 4; ++k) {
    const double a = k * std::numbers::pi / 2.0;
    p.views.push_back(SphereView(
        center, 0.5 * diameter, center + 300.0 * Eigen::Vector3d(std::sin(a), 0.3, std::cos(a))));
  }
  return p;
}

TEST(MergedViews, ConcatenatedExactViewsGiveZeroFigures) {
  const Eigen::Vector3d center(0.0, 0.0, 0.0);
  const std::vector<MultiViewPosition> positions = {SphereAllRound(center, 30.0)};
  const AcceptanceResult result =
      EvaluateMergedViews(positions, ConcatenateViews, MeasuringVolume{});
  ASSERT_EQ(result.positions.size(), 1u);
  const PositionResult& r = result.positions[0];
  // float32 view coordinates at 300 mm from the eye: ~2e-5 mm rounding per point; the fit
  // averages thousands of them, the range of residuals sees their extremes: 1e-4 mm.
  EXPECT_NEAR(r.measured.size_mm, 0.0, kFloatTolMm);
  EXPECT_LT(r.measured.form_mm, 1e-4);
  EXPECT_GT(r.measured.points, 3000);  // the four caps overlap: more points than the sphere
  EXPECT_EQ(result.part, "VDI/VDE 2634-3 (merged views)");
}

TEST(MergedViews, APoseErrorShowsInTheFormAndTheMergeFunctionIsUsed) {
  const Eigen::Vector3d center(5.0, -3.0, 10.0);
  std::vector<MultiViewPosition> positions = {SphereAllRound(center, 30.0)};
  // One view registered 0.05 mm off along x: the merged surface is two offset caps, so the
  // form error grows to about the offset and the size stays within it.
  positions[0].views[1].world_from_view.translation().x() += 0.05;
  const AcceptanceResult shifted =
      EvaluateMergedViews(positions, ConcatenateViews, MeasuringVolume{});
  EXPECT_GT(shifted.positions[0].measured.form_mm, 0.04);
  EXPECT_LT(shifted.positions[0].measured.form_mm, 0.11);
  EXPECT_LT(std::abs(shifted.positions[0].measured.size_mm), 0.05);

  int calls = 0;
  const MergeFunction first_view_only = [&](std::span<const View> views) {
    ++calls;
    return ConcatenateViews(views.first(1));
  };
  const AcceptanceResult one = EvaluateMergedViews(positions, first_view_only, MeasuringVolume{});
  EXPECT_EQ(calls, 1);
  EXPECT_LT(one.positions[0].measured.points, shifted.positions[0].measured.points / 2);
  EXPECT_NEAR(one.positions[0].measured.size_mm, 0.0, kFloatTolMm);

  std::vector<MultiViewPosition> empty = positions;
  empty[0].views.clear();
  EXPECT_EQ(testing::ErrorMessage(
                [&] { EvaluateMergedViews(empty, ConcatenateViews, MeasuringVolume{}); }),
            "merged views: sphere 1: no views");
  EXPECT_EQ(testing::ErrorMessage(
                [&] { EvaluateMergedViews(positions, MergeFunction{}, MeasuringVolume{}); }),
            "merged views: no merge function given");
}

TEST(MergedViews, ScannerMovedAroundASphereMergesToTheSingleViewAccuracy) {
  // The built-in rig (640 px, noise-free) scans a 30 mm sphere from three poses 120° apart;
  // the views merged with their known poses cover far more of the sphere than one view and
  // keep its accuracy: the figures of the merged surface stay within the noise-free
  // single-view bounds of NoiseFreeRunShowsOnlyTheDeterministicError (|P_S| <= 2·σ_z,
  // P_F <= 8·σ_z, σ_z ≈ 3 um the projector quantization's depth error), where a pose error
  // would split the caps (previous test).
  AcceptanceOptions options;
  options.camera_width = 640;
  options.noise = false;
  MultiViewPosition p;
  p.position.kind = ArtefactKind::kSphere;
  p.position.centers = {Eigen::Vector3d(0.0, 0.0, 0.0)};
  p.position.diameter_mm = 30.0;
  const std::vector<Eigen::Isometry3d> poses = PosesAround(p.position.centers[0], 350.0, 3);
  p.views = ScanFromPoses(MakeBuiltInScene("vdi-sphere"), p.position, poses, options);
  ASSERT_EQ(p.views.size(), 3u);
  const std::vector<MultiViewPosition> positions = {p};
  const AcceptanceResult merged =
      EvaluateMergedViews(positions, ConcatenateViews, MeasuringVolume{});
  const AcceptanceResult single = EvaluateMergedViews(
      positions,
      [](std::span<const View> views) { return ConcatenateViews(views.first(1)); },
      MeasuringVolume{});
  const PositionFigures& m = merged.positions[0].measured;
  EXPECT_GT(m.points, 2.5 * single.positions[0].measured.points);
  constexpr double kSigmaZMm = 0.003;  // σ_z of the projector's 8-bit quantization (above)
  EXPECT_LE(std::abs(m.size_mm), 2.0 * kSigmaZMm);
  EXPECT_LE(m.form_mm, 8.0 * kSigmaZMm);
  EXPECT_NEAR((m.fitted_centers[0] - p.position.centers[0]).norm(), 0.0, kSigmaZMm);
}

}  // namespace
}  // namespace fringe
