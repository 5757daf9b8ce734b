// Wrapped phase, modulation and offset from N phase-shifted fringe images by least squares.
//
// Each camera pixel sees I_k = A + B cos(φ + s_k) for known shifts s_k (radians), k < N,
// N >= 3. Written as I_k = A + a cos(s_k) − b sin(s_k) with a = B cos φ, b = B sin φ, the
// model is linear in (A, a, b): the least-squares solution is p = M·I with the 3×N
// pseudo-inverse M = (XᵀX)⁻¹Xᵀ of the design matrix X (rows [1, cos s_k, −sin s_k]),
// the same for every pixel; then φ = atan2(b, a), B = sqrt(a² + b²). For white noise of
// std σ_I and N equally spaced shifts this is the maximum-likelihood estimator with
// σ_φ = sqrt(2/N)·σ_I/B (DESIGN.md §4, PhaseNoiseSigma).
//
// Saturated samples (at the sensor ceiling) break the model; pixels with any are solved
// again from the normal equations of their unsaturated samples alone (vectorised, closed-form
// 3×3 inverse), and are invalid when too few remain or those are ill-conditioned.
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace fringe {

/// Wrapped phase from N frames I_k = A + B cos(phi + shift_k), least squares (any known
/// shifts, N >= 3).
struct PhaseShiftOptions {
  /// B below this (input units) marks a pixel invalid.
  float min_modulation = 2.0f;
  /// Samples >= this are dropped; < 0: auto = max of the depth (255 / 65535), 0 = off.
  /// For CV_32F input auto means off.
  float saturation_level = -1.0f;
  /// Fewer usable samples -> invalid. In [3, 255].
  int min_samples = 3;
  /// Smallest accepted reciprocal condition number 1/(‖X‖_F·‖X⁺‖_F) (Frobenius norm) of the
  /// design matrix X with rows [1, cos s_k, −sin s_k], over all frames and, per pixel, over
  /// the samples kept after dropping saturated ones. It is 0.316 for any N equal steps; the
  /// noise gain on a and b grows roughly as 0.2/rcond (0.82 for 3 equal steps). 0.01 rejects
  /// e.g. three shifts spread over 0.4 rad (rcond 0.0047) but keeps three adjacent steps of
  /// twelve (0.033). In (0, 1].
  double min_reciprocal_condition = 0.01;
  /// Outputs to fill besides phase and valid. Those switched off are released (left empty),
  /// which saves their memory traffic, e.g. for the coarse frequencies of a scan whose
  /// modulation and offset nobody reads.
  bool output_modulation = true;
  bool output_offset = true;
  bool output_samples = true;

  bool IsValid(std::string* why) const;
};

struct WrappedPhase {
  cv::Mat_<float> phase;       ///< H×W, radians in (−π, π]; NaN where invalid.
  cv::Mat_<float> modulation;  ///< H×W, B in input units; 0 where not solvable.
  /// H×W, A in input units; where not solvable (too few unsaturated samples or an
  /// ill-conditioned subset) the mean of all N samples.
  cv::Mat_<float> offset;
  cv::Mat_<uint8_t> valid;    ///< H×W, 1 = usable: B > min_modulation, B finite, enough samples.
  cv::Mat_<uint8_t> samples;  ///< H×W, number of samples used per pixel (N minus saturated).
};

/// Wrapped phase of `frames` (N images, all CV_8UC1, all CV_16UC1 or all CV_32FC1, same
/// size, 3 <= N <= 255) taken at `shifts` (N finite values, radians). Runs in parallel over
/// rows. Throws InvalidArgumentError naming the frame or shift on bad input, invalid options,
/// or a shift set whose design matrix is ill-conditioned (e.g. all shifts equal mod 2π).
WrappedPhase ComputeWrappedPhase(std::span<const cv::Mat> frames,
                                 std::span<const double> shifts,
                                 const PhaseShiftOptions& options = {});

/// As above, writing into `out`; reuses its buffers when they already have the frame size
/// (no allocation then) and releases those the options switch off. `out` must not share
/// memory with `frames`.
void ComputeWrappedPhase(std::span<const cv::Mat> frames,
                         std::span<const double> shifts,
                         const PhaseShiftOptions& options,
                         WrappedPhase* out);

/// One image row of the outputs of ComputeWrappedPhase: `cols` elements each, none null
/// (point an unwanted output at a scratch row).
struct PhaseRow {
  float* phase;
  float* modulation;
  float* offset;
  uint8_t* valid;
  uint8_t* samples;
};

/// The fit of ComputeWrappedPhase prepared once for one shift set, frame type and size, for
/// callers that walk an image row by row inside their own parallel loop (to keep every
/// intermediate of a reconstruction in cache). Results are identical to ComputeWrappedPhase.
/// Copies share the (immutable) plan; the const members may run concurrently.
class PhaseShiftFitter {
 public:
  /// Per-thread scratch (the re-solve of saturated pixels), reused across calls.
  class Scratch {
   public:
    Scratch();
    ~Scratch();
    Scratch(Scratch&&) noexcept;
    Scratch& operator=(Scratch&&) noexcept;

   private:
    friend class PhaseShiftFitter;
    struct Block;
    std::unique_ptr<Block> block_;
  };

  /// Throws InvalidArgumentError as ComputeWrappedPhase does for bad shifts or options, and
  /// for a frame type other than CV_8UC1/CV_16UC1/CV_32FC1 or an empty size.
  PhaseShiftFitter(int frame_type,
                   cv::Size frame_size,
                   std::span<const double> shifts,
                   const PhaseShiftOptions& options = {});

  /// Throws InvalidArgumentError (naming the frame) unless `frames` are one per shift, of the
  /// type and size given at construction. FitRow assumes frames that passed.
  void CheckFrames(std::span<const cv::Mat> frames) const;
  /// Row y of the fit of `frames` into `out`. No allocation after a scratch's first
  /// saturated pixel.
  void FitRow(std::span<const cv::Mat> frames, int y, const PhaseRow& out, Scratch* scratch) const;

  int steps() const;
  int cols() const;

 private:
  struct Impl;
  std::shared_ptr<const Impl> impl_;
};

/// The N equally spaced shifts 2πk/N, k < N (what MakeSinusoidSet projects). N >= 1.
std::vector<double> EqualPhaseShifts(int steps);

/// Noise law (DESIGN §4): sigma_phi = sqrt(2/N)·sigma_I/B (radians) for N equally spaced
/// shifts, white intensity noise sigma_intensity and modulation B (same units).
/// Throws InvalidArgumentError unless steps >= 3, sigma_intensity >= 0, modulation > 0.
double PhaseNoiseSigma(int steps, double sigma_intensity, double modulation);

}  // namespace fringe
