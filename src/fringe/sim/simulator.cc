// The scan driver: Simulate traces a static scene once (or a moving one per image) and shades
// every pattern, then adds the ground-truth phase; WriteSimulation writes the fringe-scan/1
// folder. Tracing: simulator_trace.cc; shading: simulator_shade.cc; noise:
// simulator_internal.h.
#include "fringe/sim/simulator.h"

#include "fringe/core/error.h"
#include "fringe/io/calibration_io.h"
#include "fringe/io/scan.h"
#include "fringe/sim/simulator_internal.h"
#include "fringe/sim/tracer.h"

#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <sstream>

namespace fringe {

bool SimulationOptions::IsValid(std::string* why) const {
  std::ostringstream s;
  if (!(std::isfinite(shadow_epsilon_mm) && shadow_epsilon_mm > 0.0)) {
    s << "shadow_epsilon_mm: must be finite and > 0 (got " << shadow_epsilon_mm << ")";
  } else if (!(std::isfinite(projector_field_margin) && projector_field_margin >= 0.0)) {
    s << "projector_field_margin: must be finite and >= 0 (got " << projector_field_margin << ")";
  } else {
    return true;
  }
  if (why != nullptr) *why = s.str();
  return false;
}

namespace {

using sim_internal::kNaN;

// Pattern k as projected in frame k: with the phase-shifter error of the frame.
PatternSpec ProjectedPattern(const Scene& scene, const PatternSpec& pattern, size_t k) {
  PatternSpec p = pattern;
  if (p.kind == PatternKind::kSinusoid && k < scene.frames.shift_errors_rad.size()) {
    p.shift += scene.frames.shift_errors_rad[k];
  }
  return p;
}

// The absolute phase of the finest sinusoid at the lit pixels of `truth`.
void AddTruthPhase(std::span<const PatternSpec> patterns,
                   int projector_width,
                   int projector_height,
                   GroundTruth* truth) {
  const PatternSpec* finest = nullptr;
  for (const PatternSpec& p : patterns) {
    if (p.kind == PatternKind::kSinusoid && (finest == nullptr || p.periods > finest->periods)) {
      finest = &p;
    }
  }
  if (finest == nullptr) return;
  truth->phase_periods = finest->periods;
  const bool x_axis = finest->axis == Axis::kX;
  // One character assigned, not a literal: GCC 12 warns about a false overlap (-Wrestrict)
  // when the literal assignment is inlined into Simulate.
  truth->phase_axis.assign(1, x_axis ? 'x' : 'y');
  const double scale =
      2.0 * std::numbers::pi * finest->periods / (x_axis ? projector_width : projector_height);
  truth->phase.create(truth->xyz.size());
  for (int y = 0; y < truth->xyz.rows; ++y) {
    for (int x = 0; x < truth->xyz.cols; ++x) {
      const cv::Vec2f uv = truth->projector_uv(y, x);
      truth->phase(y, x) =
          truth->lit_visible(y, x) ? static_cast<float>(scale * (x_axis ? uv[0] : uv[1])) : kNaN;
    }
  }
}

}  // namespace

namespace {

// The patterns, scene and options valid, and a pose per image for a moving scene.
void CheckSimulationInputs(const Scene& scene,
                           std::span<const PatternSpec> patterns,
                           const SimulationOptions& options) {
  std::string why;
  for (size_t k = 0; k < patterns.size(); ++k) {
    FRINGE_CHECK(patterns[k].IsValid(&why)) << "pattern " << k << ": " << why;
  }
  FRINGE_CHECK(scene.IsValid(&why)) << "scene: " << why;
  FRINGE_CHECK(options.IsValid(&why)) << "simulation options: " << why;
  if (!scene.frames.poses.empty()) {
    FRINGE_CHECK_GE(scene.frames.poses.size(), patterns.size())
        << "frames.poses: one pose per image needed";
  }
}

// Simulate with the inputs checked and the tracer built.
Simulation SimulateChecked(const Scene& scene,
                           std::span<const PatternSpec> patterns,
                           const SceneTracer& tracer,
                           const SimulationOptions& options,
                           const ProgressCallback& progress) {
  Simulation simulation;
  simulation.images.resize(patterns.size());
  if (scene.frames.IsStatic()) {
    TracedScene traced = TraceSceneFrame(scene, tracer, 0, options, progress);
    std::vector<PatternSpec> projected;
    projected.reserve(patterns.size());
    for (size_t k = 0; k < patterns.size(); ++k) {
      projected.push_back(ProjectedPattern(scene, patterns[k], k));
    }
    ShadePatterns(traced, projected, 0, &simulation.images, progress);
    simulation.truth = std::move(traced.truth);
  } else {
    Progress render_progress(
        progress, "simulate: trace and render", static_cast<long>(patterns.size()));
    for (size_t k = 0; k < patterns.size(); ++k) {
      TracedScene traced = TraceSceneFrame(scene, tracer, static_cast<int>(k), options);
      ShadePattern(traced,
                   ProjectedPattern(scene, patterns[k], k),
                   static_cast<int>(k),
                   &simulation.images[k]);
      if (k == 0) simulation.truth = std::move(traced.truth);
      render_progress.Advance();
    }
    if (patterns.empty()) simulation.truth = TraceSceneFrame(scene, tracer, 0, options).truth;
  }
  AddTruthPhase(patterns,
                scene.calibration.projector.width,
                scene.calibration.projector.height,
                &simulation.truth);
  return simulation;
}

}  // namespace

Simulation Simulate(const Scene& scene,
                    std::span<const PatternSpec> patterns,
                    const SimulationOptions& options,
                    const ProgressCallback& progress) {
  CheckSimulationInputs(scene, patterns, options);
  const SceneTracer tracer(scene.objects);
  return SimulateChecked(scene, patterns, tracer, options, progress);
}

Simulation Simulate(const Scene& scene,
                    std::span<const PatternSpec> patterns,
                    const SceneTracer& tracer,
                    const SimulationOptions& options,
                    const ProgressCallback& progress) {
  CheckSimulationInputs(scene, patterns, options);
  return SimulateChecked(scene, patterns, tracer, options, progress);
}

std::string SimulationImageName(int index) {
  char name[32];
  std::snprintf(name, sizeof(name), "img_%03d.png", index);
  return name;
}

void WriteSimulation(const Scene& scene,
                     std::span<const PatternSpec> patterns,
                     const Simulation& simulation,
                     const std::filesystem::path& folder) {
  FRINGE_CHECK_EQ(simulation.images.size(), patterns.size())
      << folder.string() << ": one image per pattern";
  std::error_code error;
  std::filesystem::create_directories(folder / "truth", error);
  if (error) {
    FRINGE_THROW(IoError) << folder.string() << ": cannot create folder (" << error.message()
                          << ")";
  }
  ScanManifest manifest;
  manifest.calibration = "calibration.json";
  if (scene.sensor.bit_depth != 8 && scene.sensor.bit_depth != 16) {
    manifest.bit_depth = scene.sensor.bit_depth;  // e.g. 12 bits in 16-bit PNGs
  }
  for (size_t k = 0; k < patterns.size(); ++k) {
    const std::string name = SimulationImageName(static_cast<int>(k));
    const std::filesystem::path path = folder / name;
    bool ok = false;
    try {
      ok = cv::imwrite(path.string(), simulation.images[k]);
    } catch (const cv::Exception& e) {
      FRINGE_THROW(IoError) << path.string() << ": cannot write image " << k << " (" << e.what()
                            << ")";
    }
    if (!ok) FRINGE_THROW(IoError) << path.string() << ": cannot write image " << k;
    manifest.images.push_back(ScanImage{name, patterns[k]});
  }
  WriteScanManifest(manifest, folder / "scan.json");
  WriteCalibration(scene.calibration, folder / "calibration.json");
  WriteGroundTruth(simulation.truth, folder / "truth");
  WriteSceneJson(scene, folder / "scene.json");
}

}  // namespace fringe
