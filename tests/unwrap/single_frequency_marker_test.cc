// End to end: a 4-step single-frequency scan plus one marker image, spatially unwrapped and
// made absolute by the marker, reconstructs a smooth scene at the physical limit (DESIGN.md §4).
//
//   virtual scanner -> N-step phase -> quality (modulation) -> spatial unwrapping (per region)
//   -> marker located per row -> absolute phase per region -> projector column -> triangulation
//   -> comparison with the exact ground truth and the noise law.
#include "fringe/core/test_util.h"
#include "fringe/eval/evaluate.h"
#include "fringe/geometry/triangulation.h"
#include "fringe/pattern/pattern.h"
#include "fringe/phase/phase_shift.h"
#include "fringe/phase/quality_map.h"
#include "fringe/sim/scene.h"
#include "fringe/sim/simulator.h"
#include "fringe/unwrap/marker.h"
#include "fringe/unwrap/spatial.h"

#include <cmath>
#include <iostream>
#include <numbers>

namespace fringe {
namespace {

constexpr double kPi = std::numbers::pi;

struct Case {
  std::string name;
  std::string scene;
  double periods;
  double marker_u;
  double sigma_dn;
  SpatialMethod method;
};

std::ostream& operator<<(std::ostream& os, const Case& c) { return os << c.name; }

class SingleFrequencyMarker : public ::testing::TestWithParam<Case> {};

TEST_P(SingleFrequencyMarker, ReconstructsAtTheNoiseLimit) {
  const Case& c = GetParam();
  Scene scene = WithCameraWidth(MakeBuiltInScene(c.scene), 640);
  scene.sensor.noise_sigma_dn = c.sigma_dn;
  const int steps = 4;
  const std::vector<double> shifts = EqualPhaseShifts(steps);
  std::vector<PatternSpec> patterns;
  for (double s : shifts) patterns.push_back(PatternSpec::Sinusoid(Axis::kX, c.periods, s));
  patterns.push_back(PatternSpec::Marker(Axis::kX, c.marker_u));
  const Simulation sim = Simulate(scene, patterns);

  const std::vector<cv::Mat> fringes(sim.images.begin(), sim.images.begin() + steps);
  const WrappedPhase wrapped = ComputeWrappedPhase(fringes, shifts);
  QualityInputs inputs;
  inputs.modulation = wrapped.modulation;
  inputs.valid = wrapped.valid;
  const cv::Mat_<float> quality = ComputeQualityMap(inputs);

  SpatialUnwrapOptions unwrap;
  unwrap.method = c.method;
  const SpatialUnwrapResult relative = UnwrapSpatial(wrapped.phase, wrapped.valid, quality, unwrap);
  const std::vector<MarkerSighting> sightings = LocateMarker(sim.images[steps],
                                                             wrapped.offset,
                                                             wrapped.modulation,
                                                             wrapped.valid,
                                                             MarkerSearch::kAlongRows);
  const int projector_width = scene.calibration.projector.width;
  const double marker_phase = 2 * kPi * c.periods * c.marker_u / projector_width;
  const AbsolutePhaseResult absolute =
      AbsoluteFromMarker(relative, sightings, MarkerSearch::kAlongRows, marker_phase);
  std::cout << c.name << ": " << relative.regions << " regions, " << absolute.decided_regions
            << " decided, " << sightings.size() << " sightings, " << relative.residues
            << " residues\n";

  // u = Φ·W_p/(2π·periods).
  cv::Mat_<float> column = absolute.phase * (projector_width / (2 * kPi * c.periods));
  const Triangulator triangulator(scene.calibration, ProjectorCoordinate::kColumn);
  const PointMap points = triangulator.Triangulate(column, absolute.valid);

  // Noise law: σ_range = |dr/du|·(W_p/periods)/(2π)·sqrt(2/N)·σ_I/B at the true point and B.
  const double k =
      projector_width / c.periods / (2 * kPi) * std::sqrt(2.0 / steps) * sim.truth.noise_sigma_dn;
  const cv::Mat_<float> derivative = triangulator.RangeDerivative(sim.truth.xyz);
  cv::Mat_<float> predicted(derivative.size(), std::numeric_limits<float>::quiet_NaN());
  for (int y = 0; y < predicted.rows; ++y) {
    for (int x = 0; x < predicted.cols; ++x) {
      const float b = sim.truth.modulation(y, x);
      if (b > 0 && std::isfinite(derivative(y, x))) {
        predicted(y, x) = static_cast<float>(std::abs(derivative(y, x)) * k / b);
      }
    }
  }
  const EvaluationReport e = Evaluate(points.xyz, points.valid, sim.truth, predicted);
  std::cout << e.BriefReport() << "\n";

  // The figures: completeness >= 99 %, gross outliers <= 1e-4, RMS within 1.05 of the
  // noise bound. A single wrong region offset would put whole regions off by one fringe period
  // (several mm here): gross outliers catch it.
  EXPECT_GE(e.completeness, 0.99);
  EXPECT_LE(e.gross_outlier_fraction, 1e-4);
  EXPECT_LE(e.rms_over_predicted, 1.05);
  EXPECT_GE(e.rms_over_predicted, 0.9);  // far lower would mean a mis-predicted bound
  // Spurious points (valid where the truth sees no lit surface: a few silhouette pixels of the
  // face, whose camera footprint straddles the edge) are counted in the gross outliers above.
  EXPECT_LE(e.spurious_pixels, 1e-4 * e.reconstructed_pixels);
  for (int y = 0; y < points.xyz.rows; ++y) {
    for (int x = 0; x < points.xyz.cols; ++x) {
      if (!points.valid(y, x)) continue;
      const cv::Vec3f p = points.xyz(y, x);
      ASSERT_TRUE(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]));
    }
  }
}

INSTANTIATE_TEST_SUITE_P(VirtualScanner,
                         SingleFrequencyMarker,
                         ::testing::Values(Case{"plane_32_periods_multilevel",
                                                "plane",
                                                32,
                                                640,
                                                1.0,
                                                SpatialMethod::kMultilevelQualityGuided},
                                           Case{"plane_32_periods_reliability",
                                                "plane",
                                                32,
                                                640,
                                                2.0,
                                                SpatialMethod::kReliabilitySorting},
                                           Case{"face_16_periods_multilevel",
                                                "face",
                                                16,
                                                640,
                                                1.0,
                                                SpatialMethod::kMultilevelQualityGuided}),
                         [](const auto& info) { return info.param.name; });

}  // namespace
}  // namespace fringe
