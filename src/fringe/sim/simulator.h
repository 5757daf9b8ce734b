// The virtual scanner: renders projector patterns as the camera sees them on an analytic
// scene, with exact ground truth (docs/simulation.md states the physics).
//
// The scene is static, so its geometry is traced once (TraceScene) and every pattern is shaded
// from the cached hits (ShadePattern), in parallel over rows. Noise is a pure function of
// (seed, image index, pixel): the images do not depend on thread scheduling.
#pragma once

#include "fringe/core/progress.h"
#include "fringe/io/ground_truth.h"
#include "fringe/pattern/pattern.h"
#include "fringe/sim/scene.h"

#include <opencv2/core.hpp>

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace fringe {

struct SimulationOptions {
  /// Cast a shadow ray from each surface point to the projector centre; false: every point
  /// that faces the projector inside its frustum is lit, even behind another object.
  bool shadows = true;
  /// Shadow rays start this far from the surface point (and stop this far before the
  /// projector centre), mm, > 0: keeps a surface from shadowing itself through rounding.
  double shadow_epsilon_mm = 1e-4;
  /// Projector points whose undistorted normalized coordinates lie further than this margin
  /// (fraction of the field's extent) outside the undistorted image border are dark, whatever
  /// the distortion polynomial maps them to (it folds back far outside the field), >= 0.
  double projector_field_margin = 0.1;

  bool IsValid(std::string* why) const;
};

/// A scene traced once from the camera: per-pixel radiometry that every pattern reuses.
struct TracedScene {
  GroundTruth truth;  ///< geometry, lit mask, modulation, projector_uv, objects.
  /// H×W, gain·albedo·ambient_dn of the surface seen, DN; 0 where the ray hits nothing.
  cv::Mat_<float> ambient_dn;
  /// H×W, gain·albedo·projector_dn·cosθ_p·falloff, DN for a white projector pixel (before the
  /// black level); 0 where the surface is not lit.
  cv::Mat_<float> projector_dn;
  /// H×W, projector pixel (u, v) in double precision; NaN where not lit.
  cv::Mat_<cv::Vec2d> projector_uv;
  int projector_width = 0;
  int projector_height = 0;
  double black_level = 0.0;
  double noise_sigma_dn = 0.0;  ///< Gaussian σ added before rounding, DN.
  int bit_depth = 8;
  uint64_t seed = 1;
};

/// Traces the camera's view of `scene`. Throws InvalidArgumentError when the scene or the
/// options are not valid.
TracedScene TraceScene(const Scene& scene,
                       const SimulationOptions& options = {},
                       const ProgressCallback& progress = {});

/// Shades `pattern` as image number `image_index` (selects the noise stream) into `image`,
/// which is (re)allocated as H×W CV_8UC1 or CV_16UC1 (the scene's bit depth) unless it already
/// is. Throws InvalidArgumentError when the pattern is not valid or image_index < 0.
void ShadePattern(const TracedScene& traced,
                  const PatternSpec& pattern,
                  int image_index,
                  cv::Mat* image);

struct Simulation {
  std::vector<cv::Mat> images;  ///< one per pattern, H×W CV_8UC1 or CV_16UC1.
  GroundTruth truth;
};

/// Renders each pattern as the camera sees it (image k uses noise stream k). Throws
/// InvalidArgumentError naming the pattern index when a pattern is not valid, or when the
/// scene or options are not valid.
Simulation Simulate(const Scene& scene,
                    std::span<const PatternSpec> patterns,
                    const SimulationOptions& options = {},
                    const ProgressCallback& progress = {});

/// Writes a fringe-scan/1 folder: img_000.png ... (one per pattern), scan.json,
/// calibration.json, scene.json and truth/ (WriteGroundTruth). Creates the folder. Throws
/// InvalidArgumentError when the image and pattern counts differ, IoError when a file cannot be
/// written.
void WriteSimulation(const Scene& scene,
                     std::span<const PatternSpec> patterns,
                     const Simulation& simulation,
                     const std::filesystem::path& folder);

/// File name of image `index` of a simulated scan: "img_000.png", "img_001.png", ...
std::string SimulationImageName(int index);

}  // namespace fringe
