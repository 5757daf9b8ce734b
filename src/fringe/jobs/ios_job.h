// `fringe ios`: the intraoral scanner's workflow on the virtual scanner. A session folder holds
// a patient record and, per jaw, the scan (the stitched model, its patches' poses and what
// became of each patch, a report); a simulated session also keeps the ground truth it was
// scanned from, in truth/, named as such. `scan` simulates the sweep of the probe along one
// jaw, reconstructing, registering and fusing patch after patch.
#pragma once

#include "fringe/core/progress.h"
#include "fringe/ios/stitch.h"
#include "fringe/pattern/pattern_set.h"
#include "fringe/pipeline/reconstruct.h"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace fringe {

/// Who the session belongs to.
struct PatientRecord {
  std::string chart_number;  ///< required by `ios scan` when the session is new.
  std::string name;
  std::string notes;
  std::vector<int> teeth;  ///< selected teeth (FDI), e.g. for a preparation; may be empty.
};

struct IosScanJob {
  std::filesystem::path session;  ///< folder; created, or added to (the other jaw).
  std::string jaw = "upper";      ///< upper or lower.
  uint64_t seed = 1;              ///< the arch's variation (and, by default, the hand and noise).
  /// The hand's tremor and the sensor noise; 0 = `seed`. Repeated scans of one arch differ
  /// only in it (precision).
  uint64_t hand_seed = 0;
  std::vector<int> missing;       ///< FDI numbers left out of the generated arch.
  std::vector<int> preparations;  ///< FDI numbers prepared for a crown.
  /// A user's typodont (STL/OBJ/PLY, jaw frame: +z occlusal, +y anterior, mm) instead of the
  /// generated arch; it has no tooth labels (no per-tooth figures).
  std::filesystem::path typodont;
  double enamel_subsurface = 0.0;  ///< sub-surface scattering fraction on enamel, [0, 1].
  double enamel_subsurface_sigma_mm = 0.1;
  std::string probe = "dlp";  ///< dlp or grating (collimated, piezo shifter errors).
  int camera_width = 480;     ///< probe camera width, px (4:3).
  double speed_mm_s = 15.0;   ///< sweep speed.
  double patches_per_s = 10.0;
  double tilt_deg = 50.0;  ///< buccal / lingual tilt.
  double tremor_mm = 0.05;
  double tremor_deg = 0.3;
  std::vector<std::string> passes = {"occlusal", "buccal", "lingual"};
  /// The part of the arch swept, fractions of its length from the patient's right end.
  double start_fraction = 0.0;
  double end_fraction = 1.0;
  PatternSetOptions set;  ///< default 3 frequencies (1, 8, 48) × 4 steps.
  /// Error sources, each switchable (the error budget): motion during a patch's capture,
  /// sensor noise, registration drift (false: patches placed at their true poses).
  bool motion = true;
  bool noise = true;
  bool register_patches = true;
  bool close_loops = true;
  /// An external pose source: the tracker's pose of each patch with this error (σ, degrees and
  /// mm) is the ICP's start instead of the motion model; < 0: none.
  double tracker_error_deg = -1.0;
  double tracker_error_mm = 0.0;
  StitchOptions stitch;
  ReconstructOptions reconstruct;
  /// Also keep every patch's images as a fringe-scan/1 folder with its ground truth
  /// (<jaw>/scans/patch_NNNN/): for reprocessing with other options (large: ≈ 2 MB a patch).
  bool keep_images = false;
  PatientRecord patient;  ///< written when the session is new (or given again).
  IosScanJob();
};

/// Simulates, reconstructs, stitches and evaluates one jaw's scan into `job.session`:
/// session.json (fringe-ios-session/1), <jaw>/model.stl and .ply, <jaw>/patches.json,
/// <jaw>/report.json, <jaw>/deviation.png, truth/<jaw>_truth.stl (+ labels). Returns the
/// report. Throws InvalidArgumentError for bad options, "ios: the upper jaw has only 3 accepted
/// patches (needs 10)" when too few patches registered, and IoError / FormatError for a broken
/// session folder.
nlohmann::json RunIosScanJob(const IosScanJob& job, const ProgressCallback& progress = {});

/// Removes the last `count` accepted patches of a jaw's scan and fuses the model again from
/// the rest (the patches' maps are kept in <jaw>/patches/). Throws InvalidArgumentError when
/// the jaw has fewer patches.
nlohmann::json RunIosRemoveLastJob(const std::filesystem::path& session,
                                   const std::string& jaw,
                                   int count,
                                   const ProgressCallback& progress = {});

/// Precision as the dental studies measure it: the same jaw's models from several sessions
/// (repeated scans), every pair best-fit aligned, RMS of the deviations. Simulated sessions
/// start the fit from their truth poses, others from a feature match. Throws
/// InvalidArgumentError for fewer than 2 sessions or a session without that jaw.
nlohmann::json RunIosPrecisionJob(const std::vector<std::filesystem::path>& sessions,
                                  const std::string& jaw,
                                  const ProgressCallback& progress = {});

/// The session's contents as JSON (patient, jaws, figures): `fringe ios show`. Throws
/// IoError / FormatError "session.json: ..." for a broken session.
nlohmann::json ReadIosSession(const std::filesystem::path& session);

}  // namespace fringe
