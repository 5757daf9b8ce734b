// The intraoral scanner on the virtual scanner: the probe (a small camera and a micro-DLP or
// a collimated grating with a piezo phase shifter, the field, working distance and depth of
// field of a real intraoral scanner) and the hand that moves it along the arch (scan passes,
// sweep speed, tremor, motion during the capture of one patch).
//
// Frames: the jaw frame is the one of sim/dental_arch.h (origin between the central incisors,
// +y anterior, +z occlusal). A pose cam_from_jaw maps jaw points into the probe camera frame
// (DESIGN.md §2 axes: the camera looks along its +z).
#pragma once

#include "fringe/sim/scene.h"

#include <Eigen/Geometry>

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace fringe {

/// How the probe projects its fringes.
enum class ProbeProjector {
  kDlp,      ///< a perspective micro-DLP beside the camera (any pattern, exact shifts).
  kGrating,  ///< a grating behind a collimator (telecentric), shifted by a piezo.
};
std::string_view ProbeProjectorName(ProbeProjector projector);  ///< "dlp", "grating".
/// Throws InvalidArgumentError `unknown probe projector "x" (expected dlp or grating)`.
ProbeProjector ParseProbeProjector(std::string_view name);

struct IntraoralProbeOptions {
  ProbeProjector projector = ProbeProjector::kDlp;
  int camera_width = 480;  ///< pixels, >= 64; the height is 3/4 of it.
  /// Width of the field at the distance of best focus, mm (> 0): ≈ 15 × 11 mm.
  double field_width_mm = 15.0;
  /// Optical path inside the probe, from the camera centre to its window, mm (>= 0).
  double standoff_mm = 10.0;
  /// Depth of field in front of the window, mm (> 0): the probe works from 0 to this.
  double depth_of_field_mm = 20.0;
  /// Blur-circle diameter at the ends of the depth of field, camera pixels (> 0); the
  /// f-number follows from it, focus in the middle of the depth of field.
  double max_defocus_px = 2.0;
  double pixel_pitch_um = 3.0;  ///< camera pixel pitch, µm, > 0.
  /// Projector centre beside the camera along +x, mm (> 0): ≈ 12° triangulation at focus.
  double baseline_mm = 4.5;
  /// Camera frame rate, frames per second (> 0): a patch of N images takes N / fps.
  double camera_fps = 1200.0;
  /// Grating only: the piezo's relative gain error (actual step = nominal·(1 + gain_error))
  /// and its non-linearity (+ nonlinearity·nominal²/π, rad), and the σ of each step's random
  /// error, rad (>= 0): the shift errors of the piezo phase shifter.
  double piezo_gain_error = 0.03;
  double piezo_nonlinearity = 0.02;
  double piezo_jitter_rad = 0.01;
  bool IsValid(std::string* why) const;

  int CameraHeight() const { return camera_width * 3 / 4; }
  /// Depth (camera z) of the window and of best focus, mm.
  double WindowDepthMm() const { return standoff_mm; }
  double FocusDepthMm() const { return standoff_mm + 0.5 * depth_of_field_mm; }
};

/// A scene with the probe's calibration, optics, sensor and illumination and no objects:
/// 4:3 camera with Brown distortion, focus at FocusDepthMm() with the f-number that keeps the
/// blur within max_defocus_px over the depth of field; a 640 × 400 micro-DLP aimed at the
/// focus point, or a telecentric grating field lit from the projector side; 12-bit sensor with
/// shot and read noise. Throws InvalidArgumentError for invalid options.
Scene MakeProbeScene(const IntraoralProbeOptions& options);

/// The piezo's error of each image's shift (actual − nominal, rad) for a sequence of
/// `nominal_shifts_rad` (rad, per image), drawn from `seed`: the gain and non-linear terms of
/// the options plus the jitter. A DLP probe has none (all zero).
std::vector<double> PiezoShiftErrors(const IntraoralProbeOptions& options,
                                     const std::vector<double>& nominal_shifts_rad,
                                     uint64_t seed);

/// One sweep of the probe along the arch.
enum class ScanPass {
  kOcclusal,  ///< looking down onto the crowns along −z.
  kBuccal,    ///< from the cheek side, tilted `tilt_deg` from the occlusal view.
  kLingual,   ///< from the tongue (palate) side, tilted likewise.
  kBite,      ///< buccal view of both jaws in occlusion (the bite scan).
};
std::string_view ScanPassName(ScanPass pass);  ///< "occlusal", "buccal", "lingual", "bite".
/// Throws InvalidArgumentError `unknown scan pass "x" (expected occlusal, buccal, lingual or
/// bite)`.
ScanPass ParseScanPass(std::string_view name);

struct ScanPathOptions {
  /// The passes in order; the probe turns from one to the next over `turn_s` while it keeps
  /// capturing. Default: the manufacturers' occlusal → buccal → lingual.
  std::vector<ScanPass> passes = {ScanPass::kOcclusal, ScanPass::kBuccal, ScanPass::kLingual};
  double speed_mm_s = 15.0;     ///< sweep speed along the arch, > 0.
  double patches_per_s = 10.0;  ///< patches captured (and stitched) per second, > 0.
  double tilt_deg = 50.0;       ///< buccal / lingual / bite view angle from occlusal, [0, 85].
  double turn_s = 2.0;          ///< time to turn between passes, >= 0.
  /// Hand tremor: σ of the smooth random wobble of the probe (about its focus point), mm and
  /// degrees (>= 0), with energy at 1–10 Hz (physiological tremor and slow drift).
  double tremor_mm = 0.05;
  double tremor_deg = 0.3;
  /// Distance of the probe's focus point from the surface it looks at, mm: 0 = the surface at
  /// the distance of best focus.
  double focus_offset_mm = 0.0;
  /// The part of the arch polyline swept (fractions of its length from the right end, [0, 1]).
  double start_fraction = 0.0;
  double end_fraction = 1.0;
  uint64_t seed = 1;
  bool IsValid(std::string* why) const;
};

/// The probe poses of one patch: one per image (the motion during its capture).
struct PatchCapture {
  int index = 0;
  ScanPass pass = ScanPass::kOcclusal;
  double time_s = 0.0;                          ///< start of the patch's first image.
  std::vector<Eigen::Isometry3d> cam_from_jaw;  ///< per image, true.
  /// The pose at the middle of the patch's capture (what a patch's reconstruction shows).
  Eigen::Isometry3d middle_cam_from_jaw = Eigen::Isometry3d::Identity();
};

/// The patches of a scan along `arch_curve` (jaw frame, right → left, >= 2 points, > 1 mm
/// long) for a probe and an image count per patch: each pass sweeps the curve (occlusal
/// right → left, buccal back, lingual right → left again, alternating), the probe aimed at the
/// crowns' mid-height on the buccal / lingual side, its long image side across the arch. The
/// inside of the arch is where the curve's centroid is. Throws InvalidArgumentError for
/// invalid options, a short curve or images < 1.
std::vector<PatchCapture> MakeScanPath(const std::vector<Eigen::Vector3d>& arch_curve,
                                       const IntraoralProbeOptions& probe,
                                       const ScanPathOptions& path,
                                       int images_per_patch);

/// Simulated scanning time of `patches` (the last patch's end), seconds.
double ScanDurationS(const std::vector<PatchCapture>& patches, const IntraoralProbeOptions& probe);

}  // namespace fringe
