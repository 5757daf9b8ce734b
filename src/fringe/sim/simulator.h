// The virtual scanner: renders projector patterns as the camera sees them on a scene of
// primitives and meshes, with exact ground truth (docs/simulation.md states the physics).
//
// A static scene's geometry is traced once (TraceScene): every camera sample's hit, its
// projector coordinate and the pattern-independent radiometric weights are cached, and every
// pattern is shaded from them (ShadePattern), in parallel over rows. A moving scene
// (Scene::frames) is traced once per image on the same BVH. Noise is a pure function of
// (seed, image index, pixel): the images do not depend on thread scheduling.
#pragma once

#include "fringe/core/progress.h"
#include "fringe/io/ground_truth.h"
#include "fringe/pattern/pattern.h"
#include "fringe/sim/scene.h"
#include "fringe/sim/tracer.h"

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

/// Separable projector-pixel weights of one camera sample (pixel-grid sampling): the sample
/// receives Σ_i Σ_j wu[i]·wv[j]·E(u0 + i, v0 + j) of the projector's emission image E.
struct ProjectorTaps {
  static constexpr int kMaxTaps = 6;
  int16_t u0 = 0, v0 = 0;
  uint8_t nu = 0, nv = 0;
  float wu[kMaxTaps] = {}, wv[kMaxTaps] = {};
  float sum_u = 0.0f, sum_v = 0.0f;  ///< Σ wu, Σ wv (for patterns that vary along one axis).
};

/// Sub-surface scattering of a traced scene (Primitive::subsurface_fraction and
/// subsurface_sigma_mm; docs/simulation.md, "Sub-surface scattering"): what the shading needs to
/// spread each scattering object's diffuse projector light over its own pixels. Empty
/// (`active` false, no maps) when no object has both a fraction and a σ > 0: such a scene is
/// shaded by the opaque path alone, and its images are bit for bit those of an opaque scene.
struct TracedSubsurface {
  bool active = false;
  /// Per sample (the layout of TracedScene::sample_white): the diffuse (albedo) part of
  /// sample_white, DN for a white projector pixel — the light that enters and scatters. The
  /// specular lobe and ambient light do not scatter.
  std::vector<float> sample_diffuse;
  /// H×W: index of the scattering object the pixel's centre ray sees; -1 where the ray sees
  /// none (nothing, or an object that does not scatter).
  cv::Mat_<int32_t> object;
  /// H×W each: the surface point of the centre ray, mm, camera frame (the 3D distances of the
  /// kernel); 0 where `object` is -1.
  cv::Mat_<float> x, y, z;
  /// H×W: the surface area the pixel sees (its footprint on the tangent plane, |a × b|), mm².
  cv::Mat_<float> area_mm2;
  /// H×W: the angle between the centre rays of neighbouring pixels, radians (the smaller of the
  /// x and y neighbours): any surface point within r of the pixel's point X lies within
  /// r/((|X| − r)·pitch) pixels of it in the image, whatever the surface does there.
  cv::Mat_<float> pitch_rad;
  /// Per object: its subsurface_fraction and subsurface_sigma_mm, both 0 for one that does not
  /// scatter.
  std::vector<float> fraction, sigma_mm;
};

/// A scene traced once from the camera: per-pixel radiometry that every pattern reuses.
struct TracedScene {
  GroundTruth truth;  ///< geometry, lit mask, modulation, projector_uv, objects.
  /// H×W, gain·exposure·albedo·ambient_dn of the surface seen (mean over the pixel's samples),
  /// DN; 0 where the ray hits nothing.
  cv::Mat_<float> ambient_dn;
  /// H×W, gain·exposure·projector_dn·cosθ_p·falloff·(albedo + specular lobe) of the centre
  /// ray, DN for a white projector pixel (before the black level); 0 where it is not lit.
  cv::Mat_<float> projector_dn;
  /// H×W, projector pixel (u, v) in double precision; NaN where not lit.
  cv::Mat_<cv::Vec2d> projector_uv;
  int projector_width = 0;
  int projector_height = 0;
  double black_level = 0.0;
  double noise_sigma_dn = 0.0;  ///< Gaussian σ added before rounding, DN.
  int bit_depth = 8;
  uint64_t seed = 1;

  /// Shading samples per pixel: the camera's samples_per_pixel, plus the interreflection
  /// samples when enabled. Sample s of pixel (x, y) is entry (y·W + x)·samples_per_pixel + s.
  int samples_per_pixel = 1;
  /// Per sample: DN it receives from a white projector pixel (its share of the pixel, the
  /// BRDF, cos θ_p, falloff, gain and exposure included); 0 where it receives no light.
  std::vector<float> sample_white;
  std::vector<cv::Vec2d> sample_uv;        ///< analytic sampling: projector (u, v) per sample.
  std::vector<ProjectorTaps> sample_taps;  ///< pixel-grid sampling: weights per sample.
  SensorOptions sensor;                    ///< the scene's sensor (noise model, depth, ...).
  ProjectorOptions projector;              ///< the scene's projector options.
  TracedSubsurface subsurface;             ///< sub-surface scattering (inactive: opaque).
};

/// The light a projector pixel emits for `pattern`, as the pixel-grid model sees it: the
/// pattern rendered at the projector's pixel centres, quantized to `options.pattern_bits`,
/// then black + (1 − black)·q^gamma. width × height, CV_32FC1.
cv::Mat_<float> ProjectorEmission(const PatternSpec& pattern,
                                  const ProjectorOptions& options,
                                  double black_level,
                                  int width,
                                  int height);

/// Traces the camera's view of `scene` in the pose of frame 0 (Scene::frames). Throws
/// InvalidArgumentError when the scene or the options are not valid.
TracedScene TraceScene(const Scene& scene,
                       const SimulationOptions& options = {},
                       const ProgressCallback& progress = {});

class SceneTracer;
/// Traces frame `frame` of `scene` with a tracer built for scene.objects (reuse it across
/// frames of a moving scene).
TracedScene TraceSceneFrame(const Scene& scene,
                            const SceneTracer& tracer,
                            int frame,
                            const SimulationOptions& options = {},
                            const ProgressCallback& progress = {});

/// Shades `pattern` as image number `image_index` (selects the noise stream) into `image`,
/// which is (re)allocated as H×W CV_8UC1 or CV_16UC1 (the scene's bit depth) unless it already
/// is. Throws InvalidArgumentError when the pattern is not valid or image_index < 0.
void ShadePattern(const TracedScene& traced,
                  const PatternSpec& pattern,
                  int image_index,
                  cv::Mat* image);

/// Shades patterns[k] as image first_index + k into (*images)[k] (resized to the pattern
/// count): the images ShadePattern gives one by one, bit for bit, but with sub-surface
/// scattering the kernel weights are computed once per batch of up to 15 patterns instead of
/// once per image. `progress` advances once per image. Throws like ShadePattern (naming the
/// pattern's image index).
void ShadePatterns(const TracedScene& traced,
                   std::span<const PatternSpec> patterns,
                   int first_index,
                   std::vector<cv::Mat>* images,
                   const ProgressCallback& progress = {});

struct Simulation {
  std::vector<cv::Mat> images;  ///< one per pattern, H×W CV_8UC1 or CV_16UC1.
  GroundTruth truth;
};

/// Renders each pattern as the camera sees it (image k uses noise stream k, frame k's pose
/// and shift error). The ground truth is that of frame 0; its `phase` is the absolute phase of
/// the sinusoid with the most periods (none when there is no sinusoid). Throws
/// InvalidArgumentError naming the pattern index when a pattern is not valid, when the scene
/// or options are not valid, or when frames.poses has fewer poses than patterns.
Simulation Simulate(const Scene& scene,
                    std::span<const PatternSpec> patterns,
                    const SimulationOptions& options = {},
                    const ProgressCallback& progress = {});

/// The same with a tracer built beforehand from `scene.objects` (SceneTracer(scene.objects)):
/// a sequence of captures of one scene from moving poses (a hand-held probe's patches) builds
/// the acceleration structure once. `tracer` must have been built from objects identical to
/// `scene.objects`.
Simulation Simulate(const Scene& scene,
                    std::span<const PatternSpec> patterns,
                    const SceneTracer& tracer,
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
