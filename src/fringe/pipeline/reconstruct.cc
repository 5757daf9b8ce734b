#include "fringe/pipeline/reconstruct.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/io/scan.h"
#include "fringe/phase/gamma.h"
#include "fringe/phase/noise_estimate.h"
#include "fringe/pipeline/decode_pass.h"

#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>
#include <sstream>

namespace fringe {
namespace {

using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

int Extent(const Calibration& calibration, Axis axis) {
  return axis == Axis::kX ? calibration.projector.width : calibration.projector.height;
}

// Gathers the frames of one group as a contiguous list of Mat headers (no pixel copies).
std::vector<cv::Mat> Gather(std::span<const cv::Mat> images, const std::vector<int>& indices) {
  std::vector<cv::Mat> frames;
  frames.reserve(indices.size());
  for (int i : indices) frames.push_back(images[i]);
  return frames;
}

// Threshold for Gray-code bits without inverted images: the mean of the white and black
// images when present, else the offset A of the finest sinusoid (the same level for a
// linear projector).
void GrayThreshold(std::span<const cv::Mat> images,
                   const ScanPlan& plan,
                   const WrappedPhase& finest,
                   cv::Mat_<float>* threshold) {
  if (plan.white_image >= 0 && plan.black_image >= 0) {
    cv::Mat white, black;
    images[plan.white_image].convertTo(white, CV_32F);
    images[plan.black_image].convertTo(black, CV_32F);
    cv::addWeighted(white, 0.5, black, 0.5, 0.0, *threshold);
  } else {
    *threshold = finest.offset;
  }
}

// Φ·extent/(2π·periods): the projector coordinate an absolute phase stands for.
void PhaseToProjector(const cv::Mat_<float>& phase,
                      double extent,
                      double periods,
                      cv::Mat_<float>* coord) {
  coord->create(phase.size());
  const float scale = static_cast<float>(extent / (2.0 * std::numbers::pi * periods));
  ParallelForRows(phase.rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const float* in = phase[y];
      float* out = (*coord)[y];
      for (int x = 0; x < phase.cols; ++x) out[x] = in[x] * scale;
    }
  });
}

// Wrong frame order (or wrong shifts in the manifest) shows as a fit residual of the order of
// the modulation itself; noise alone leaves σ_I·sqrt((N-3)/N)/B, < 0.05 at B > 20 σ_I.
constexpr double kMaxMedianResidual = 0.25;

void CheckFrameOrder(const SinusoidGroup& group, const FitResiduals& residuals) {
  if (residuals.pixels < 16 || residuals.median_residual_over_modulation <= kMaxMedianResidual) {
    return;
  }
  std::ostringstream list;
  for (size_t k = 0; k < group.images.size(); ++k) list << (k ? ", " : "") << group.images[k];
  FRINGE_THROW(InvalidArgumentError)
      << "sinusoid " << ToString(group.axis) << " periods=" << group.periods << " (images "
      << list.str() << "): the images do not fit their phase shifts (median residual "
      << residuals.median_residual_over_modulation << " of the modulation, expected < "
      << kMaxMedianResidual << "): wrong frame order or wrong shifts in the manifest?";
}

// Sampled rows for the noise measurement: every kNoiseRowStride-th row of each image, as
// views (no copies); the phase is fitted on those (1/16 of the image) and the residuals taken
// at every 4th pixel of every 4th of them: ~5 k pixels of a 1.3 Mpixel image, as a 16×16 grid.
constexpr int kNoiseRowStride = 16;

std::vector<cv::Mat> SampledRows(std::span<const cv::Mat> images, const std::vector<int>& indices) {
  std::vector<cv::Mat> frames;
  frames.reserve(indices.size());
  for (int i : indices) {
    const cv::Mat& m = images[i];
    const int rows = (m.rows + kNoiseRowStride - 1) / kNoiseRowStride;
    frames.emplace_back(rows, m.cols, m.type(), m.data, m.step[0] * kNoiseRowStride);
  }
  return frames;
}

// Sensor noise σ_I from the sampled rows: the fit residuals of the groups with N >= 4
// (pooled, each also checked for a wrong frame order), else the phase roughness of the
// finest group. NaN when nothing qualified.
double MeasureNoise(std::span<const cv::Mat> images,
                    const ScanPlan& plan,
                    const std::vector<int>& groups,
                    const std::vector<std::vector<double>>& shifts,
                    int finest_group,
                    const PhaseShiftOptions& phase_options,
                    double full_scale) {
  double variance_sum = 0.0;
  long variance_pixels = 0;
  WrappedPhase sample;
  for (int g : groups) {
    const SinusoidGroup& group = plan.sinusoids[g];
    if (group.images.size() < 4 || shifts[g].empty()) continue;
    const std::vector<cv::Mat> frames = SampledRows(images, group.images);
    ComputeWrappedPhase(frames, shifts[g], phase_options, &sample);
    const double saturation = phase_options.saturation_level < 0.0f
                                  ? full_scale
                                  : static_cast<double>(phase_options.saturation_level);
    const FitResiduals residuals = MeasureFitResiduals(
        frames, shifts[g], sample, 4.0 * phase_options.min_modulation, saturation, 4);
    CheckFrameOrder(group, residuals);
    if (residuals.pixels > 0) {
      variance_sum += residuals.sigma_intensity * residuals.sigma_intensity * residuals.pixels;
      variance_pixels += residuals.pixels;
    }
  }
  if (variance_pixels > 0) return std::sqrt(variance_sum / static_cast<double>(variance_pixels));
  const SinusoidGroup& finest = plan.sinusoids[finest_group];
  if (shifts[finest_group].size() < 3 || finest.images.size() < 3) {
    return std::numeric_limits<double>::quiet_NaN();  // FTP, 2+1: no shifts to fit
  }
  const std::vector<cv::Mat> frames = SampledRows(images, finest.images);
  ComputeWrappedPhase(frames, shifts[finest_group], phase_options, &sample);
  return EstimateNoiseFromPhaseRoughness(sample, static_cast<int>(finest.images.size()), 4);
}

// Φ = NaN wherever valid = 0, which the fringe-order checks rely on.
void NanWhereInvalid(UnwrappedPhase* result) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  ParallelForRows(result->phase.rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      float* p = result->phase[y];
      const uint8_t* v = result->valid[y];
      for (int x = 0; x < result->phase.cols; ++x) p[x] = v[x] ? p[x] : nan;
    }
  });
}

void ThrowNoModulation(const SinusoidGroup& group, float min_modulation) {
  FRINGE_THROW(InvalidArgumentError)
      << "sinusoid " << ToString(group.axis) << " periods=" << group.periods
      << ": no pixel has fringe modulation above " << min_modulation
      << " grey levels (projector off, lens covered, or the images are not fringes?)";
}

// Temporal unwrapping decides each fringe order by rounding a noisy phase difference; with
// Gaussian noise of standard deviation s it fails with probability erfc(π/(√2·s)) (DESIGN
// §4). Pixels whose s, predicted from their own modulation B and the sensor noise σ_I by the
// noise law σ_φ = sqrt(2/N)·σ_I/B (see MakeConfidenceSteps), exceeds π/(√2·confidence) are
// invalid. Returns the limit on s²/σ_I², or 0 when the test is off.
float ConfidenceLimit(double sigma_intensity, double confidence) {
  if (!(confidence > 0.0) || !(sigma_intensity > 0.0)) return 0.0f;
  const double max_s = std::numbers::pi / (std::sqrt(2.0) * confidence);
  return static_cast<float>(max_s * max_s / (sigma_intensity * sigma_intensity));
}

// The confidence test on maps decoded stage by stage (Gray code, or both axes): invalidates
// the pixels above `limit` and lists those with finest B > min_b as growth candidates, with
// their temporal estimates. Returns how many it invalidated.
long ApplyUnwrapConfidence(const ScanPlan& plan,
                           const AxisPlan& axis,
                           const std::vector<WrappedPhase>& groups,
                           float limit,
                           float min_b,
                           UnwrappedPhase* result,
                           std::vector<int>* candidates,
                           std::vector<float>* temporal) {
  candidates->clear();
  temporal->clear();
  if (!(limit > 0.0f)) return 0;
  const ConfidenceSteps steps = MakeConfidenceSteps(plan, axis);
  const cv::Mat_<float>& finest_b = groups[axis.finest_group].modulation;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const int cols = result->phase.cols;
  // Per row block, in row order: (flat index, temporal phase) of the candidates.
  std::vector<std::vector<std::pair<int, float>>> found(result->phase.rows);
  std::atomic<long> removed{0};
  ParallelForRows(result->phase.rows, [&](int y0, int y1) {
    std::vector<uint8_t> pass(cols);
    long local = 0;
    for (int y = y0; y < y1; ++y) {
      uint8_t* valid = result->valid[y];
      float* phase = result->phase[y];
      std::fill(pass.begin(), pass.end(), uint8_t{1});
      for (size_t s = 0; s < steps.coarse.size(); ++s) {
        ConfidenceStepRow(groups[steps.coarse[s]].modulation[y],
                          groups[steps.fine[s]].modulation[y],
                          steps.coarse_weight[s],
                          steps.fine_weight[s],
                          limit,
                          cols,
                          pass.data());
      }
      const float* b = finest_b[y];
      for (int x = 0; x < cols; ++x) {
        if (valid[x] && !pass[x]) {
          if (b[x] > min_b) found[y].emplace_back(y * cols + x, phase[x]);
          valid[x] = 0;
          phase[x] = nan;
          ++local;
        }
      }
    }
    removed += local;
  });
  for (const auto& row : found) {
    for (const auto& [index, phase] : row) {
      candidates->push_back(index);
      temporal->push_back(phase);
    }
  }
  return removed.load();
}
}  // namespace

bool ReconstructOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& message) {
    if (why) *why = message;
    return false;
  };
  if (!(min_modulation_8bit >= 0.0) || !std::isfinite(min_modulation_8bit)) {
    return fail("min_modulation_8bit must be finite and >= 0");
  }
  if (!std::isfinite(noise_sigma)) return fail("noise_sigma must be finite");
  if (!(max_point_sigma_mm >= 0.0) || !std::isfinite(max_point_sigma_mm)) {
    return fail("max_point_sigma_mm must be finite and >= 0");
  }
  if (!(max_gross_fraction >= 0.0 && max_gross_fraction < 1.0)) {
    return fail("max_gross_fraction must be in [0, 1)");
  }
  if (!(gross_mm > 0.0) || !std::isfinite(gross_mm)) return fail("gross_mm must be finite and > 0");
  if (!(growth_min_modulation_factor >= 1.0) || !std::isfinite(growth_min_modulation_factor)) {
    return fail("growth_min_modulation_factor must be finite and >= 1");
  }
  if (!(unwrap_confidence >= 0.0) || !std::isfinite(unwrap_confidence)) {
    return fail("unwrap_confidence must be finite and >= 0");
  }
  std::string inner;
  if (significant_bits != 0 && (significant_bits < 8 || significant_bits > 16)) {
    return fail("significant_bits must be 0 (the files' depth) or 8..16");
  }
  if (!phase.IsValid(&inner)) return fail("phase: " + inner);
  if (!hierarchical.IsValid(&inner)) return fail("hierarchical: " + inner);
  if (!gray.IsValid(&inner)) return fail("gray: " + inner);
  if (!consistency.IsValid(&inner)) return fail("consistency: " + inner);
  if (!outliers.IsValid(&inner)) return fail("outliers: " + inner);
  if (!growth.IsValid(&inner)) return fail("growth: " + inner);
  if (!triangulation.IsValid(&inner)) return fail("triangulation: " + inner);
  return true;
}

Reconstructor::Reconstructor(const Calibration& calibration,
                             std::span<const PatternSpec> patterns,
                             const ReconstructOptions& options)
    : calibration_(calibration), patterns_(patterns.begin(), patterns.end()), options_(options) {
  std::string why;
  FRINGE_CHECK(options_.IsValid(&why)) << "reconstruction options: " << why;
  FRINGE_CHECK(calibration_.IsValid(&why)) << "calibration: " << why;
  const bool one_image = options_.phase_method == PhaseMethod::kFtp ||
                         options_.phase_method == PhaseMethod::kFtpOrthogonal;
  const int min_group_images = one_image                                           ? 1
                               : options_.phase_method == PhaseMethod::kTwoPlusOne ? 2
                                                                                   : 3;
  plan_ = PlanScan(patterns_, options_.unwrap, min_group_images);
  if (options_.phase_method == PhaseMethod::kFtpOrthogonal) {
    // Each one-image group is paired with the other axis's image of the same frequency.
    orthogonal_partner_.assign(plan_.sinusoids.size(), -1);
    for (size_t g = 0; g < plan_.sinusoids.size(); ++g) {
      for (size_t h = 0; h < plan_.sinusoids.size(); ++h) {
        const SinusoidGroup& a = plan_.sinusoids[g];
        const SinusoidGroup& b = plan_.sinusoids[h];
        if (a.axis != b.axis && std::abs(a.periods - b.periods) <= 1e-9 * a.periods &&
            a.images.size() == 1 && b.images.size() == 1) {
          orthogonal_partner_[g] = b.images[0];
        }
      }
      FRINGE_CHECK(orthogonal_partner_[g] >= 0)
          << "phase method ftp-orthogonal: sinusoid " << ToString(plan_.sinusoids[g].axis)
          << " periods=" << plan_.sinusoids[g].periods
          << " needs exactly one image and one image of the same frequency along the other axis";
    }
  }
  if (options_.phase_method == PhaseMethod::kTwoPlusOne) {
    for (size_t i = 0; i < patterns_.size(); ++i) {
      if (patterns_[i].kind == PatternKind::kFlat && std::abs(patterns_[i].level - 0.5) < 1e-9) {
        mean_flat_image_ = static_cast<int>(i);
        break;
      }
    }
    FRINGE_CHECK(mean_flat_image_ >= 0 || (plan_.white_image >= 0 && plan_.black_image >= 0))
        << "phase method 2+1 needs the fringes' mean level: a flat image at level 0.5, or a "
           "white and a black flat image";
  }
  const ProjectorCoordinate coordinate = plan_.PrimaryAxis().axis == Axis::kX
                                             ? ProjectorCoordinate::kColumn
                                             : ProjectorCoordinate::kRow;
  if (calibration_.projector_lens == ProjectorLens::kTelecentric) {
    // A collimated projector: each coordinate is a plane in space (geometry/telecentric.h).
    telecentric_ =
        std::make_unique<TelecentricTriangulator>(calibration_, coordinate, options_.triangulation);
  } else {
    triangulator_ =
        std::make_unique<Triangulator>(calibration_, coordinate, options_.triangulation);
    const TriangulatorSummary& s = triangulator_->summary();
    if (options_.economical_triangulation && options_.triangulation.newton_step &&
        options_.triangulation.polynomial_degree > 3 &&
        2 * s.step_rows > calibration_.camera.height) {
      // Most rows take the Newton step anyway: a degree-3 guess before it streams a 20 %
      // smaller table, if it needs no run-time Newton fallback.
      TriangulatorOptions small = options_.triangulation;
      small.polynomial_degree = 3;
      auto economical = std::make_unique<Triangulator>(calibration_, coordinate, small);
      if (economical->summary().newton_pixels == 0) triangulator_ = std::move(economical);
    }
  }
  // The single pass decodes a hierarchical primary axis when the other axis is not used.
  const AxisPlan& primary = plan_.PrimaryAxis();
  const bool known_shifts = std::all_of(primary.sinusoid_groups.begin(),
                                        primary.sinusoid_groups.end(),
                                        [&](int g) { return plan_.sinusoids[g].ShiftsKnown(); });
  const bool least_squares = options_.phase_method == PhaseMethod::kAuto ||
                             options_.phase_method == PhaseMethod::kLeastSquares;
  // A calibrated projector response is corrected per group after the fit (stage by stage).
  const bool response = calibration_.projector_response.has_value() && options_.correct_response;
  if (options_.single_pass && least_squares && known_shifts && !response &&
      primary.method == UnwrapMethod::kHierarchical &&
      !(options_.use_both_axes && plan_.axes.size() > 1)) {
    const cv::Size size(calibration_.camera.width, calibration_.camera.height);
    for (int depth : {8, 16}) {
      auto& pass = depth == 8 ? decode_8bit_ : decode_16bit_;
      pass = std::make_unique<DecodePass>(plan_,
                                          primary,
                                          depth == 8 ? CV_8UC1 : CV_16UC1,
                                          size,
                                          PhaseOptionsFor(depth),
                                          options_.hierarchical);
    }
  }
}

Reconstructor::~Reconstructor() = default;
Reconstructor::Reconstructor(Reconstructor&&) noexcept = default;
Reconstructor& Reconstructor::operator=(Reconstructor&&) noexcept = default;

double Reconstructor::FullScale(int file_bit_depth) const {
  const int bits = file_bit_depth == 16 && options_.significant_bits > 0
                       ? std::min(options_.significant_bits, 16)
                       : file_bit_depth;
  return std::ldexp(1.0, bits) - 1.0;
}

PhaseShiftOptions Reconstructor::PhaseOptionsFor(int bit_depth) const {
  PhaseShiftOptions phase_options = options_.phase;
  const double full_scale = FullScale(bit_depth);
  // Values of fewer significant bits than the files hold saturate at their own ceiling.
  if (phase_options.saturation_level < 0.0f && full_scale < (bit_depth == 16 ? 65535.0 : 255.0)) {
    phase_options.saturation_level = static_cast<float>(full_scale);
  }
  phase_options.min_modulation =
      static_cast<float>(options_.min_modulation_8bit * full_scale / 255.0);
  phase_options.output_samples = false;  // not used downstream: saves a map write per group
  return phase_options;
}

const Triangulator& Reconstructor::triangulator() const {
  FRINGE_CHECK(triangulator_ != nullptr)
      << "the calibration has a telecentric projector: no pinhole triangulator (range "
         "derivatives and noise predictions are not available for it)";
  return *triangulator_;
}

int Reconstructor::primary_extent() const { return Extent(calibration_, plan_.PrimaryAxis().axis); }

void Reconstructor::Reconstruct(std::span<const cv::Mat> images,
                                Reconstruction* out,
                                const ProgressCallback& progress) const {
  const auto start = Clock::now();
  FRINGE_CHECK_EQ(images.size(), patterns_.size())
      << "reconstruction: number of images differs from the number of patterns";
  const cv::Size size(calibration_.camera.width, calibration_.camera.height);
  for (size_t i = 0; i < images.size(); ++i) {
    FRINGE_CHECK(!images[i].empty()) << "image " << i << ": empty";
    FRINGE_CHECK(images[i].size() == size)
        << "image " << i << ": size " << images[i].cols << "x" << images[i].rows << ", expected "
        << size.width << "x" << size.height << " (the calibrated camera)";
    FRINGE_CHECK(images[i].type() == CV_8UC1 || images[i].type() == CV_16UC1)
        << "image " << i << ": expected 8- or 16-bit single-channel pixels";
    FRINGE_CHECK_EQ(images[i].depth(), images[0].depth())
        << "image " << i << ": bit depth differs from image 0";
  }
  out->bit_depth = images[0].depth() == CV_16U ? 16 : 8;
  Progress bar(progress, "reconstruct", 4);
  const PhaseShiftOptions phase_options = PhaseOptionsFor(out->bit_depth);
  const double full_scale = FullScale(out->bit_depth);
  const AxisPlan& primary = plan_.PrimaryAxis();
  const DecodePass* single_pass = out->bit_depth == 16 ? decode_16bit_.get() : decode_8bit_.get();
  const int decoded_axes = options_.use_both_axes ? static_cast<int>(plan_.axes.size()) : 1;

  auto t = Clock::now();
  std::vector<int> decoded_groups;
  for (int a = 0; a < decoded_axes; ++a) {
    for (int g : plan_.axes[a].sinusoid_groups) decoded_groups.push_back(g);
  }
  // Shifts per group: as planned, or as the phase method estimated them.
  std::vector<std::vector<double>> shifts(plan_.sinusoids.size());
  out->phase_messages.assign(plan_.sinusoids.size(), std::string());
  if (single_pass == nullptr) {
    // Stage by stage: the phase of every group the decoded axes use.
    out->groups.resize(plan_.sinusoids.size());
    PhaseMethodOptions method_options;
    method_options.method = options_.phase_method;
    method_options.phase = phase_options;
    method_options.aia = options_.aia;
    method_options.carre = options_.carre;
    PhaseRetrieval retrieval;
    // Unknown shifts are estimated on the finest group of each axis first (the estimators
    // need several fringes in view) and reused for its coarser groups with as many frames:
    // one phase shifter moves the same way for every pattern.
    std::vector<int> order = decoded_groups;
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
      return plan_.sinusoids[a].periods > plan_.sinusoids[b].periods;
    });
    std::vector<std::pair<Axis, std::vector<double>>> estimated;  // per axis, by frame count
    for (int g : order) {
      const SinusoidGroup& group = plan_.sinusoids[g];
      std::vector<double> group_shifts = group.shifts;
      PhaseMethodOptions group_options = method_options;
      if (!group.ShiftsKnown()) {
        for (const auto& [axis, known] : estimated) {
          if (axis == group.axis && known.size() == group_shifts.size()) {
            group_shifts = known;
            group_options.method = PhaseMethod::kLeastSquares;
            break;
          }
        }
      }
      retrieval.phase = std::move(out->groups[g]);  // reuse the buffers
      std::vector<cv::Mat> frames = Gather(images, group.images);
      if (group_options.method == PhaseMethod::kFtpOrthogonal) {
        frames.push_back(images[orthogonal_partner_[g]]);  // fringes at a right angle
      }
      if (group_options.method == PhaseMethod::kTwoPlusOne) {
        // The flat frame last, at the fringes' mean level: the 0.5 flat, else (white +
        // black)/2 in float (the fringes converted with it, so the types match).
        if (mean_flat_image_ >= 0) {
          frames.push_back(images[mean_flat_image_]);
        } else {
          for (cv::Mat& f : frames) f.convertTo(f, CV_32F);
          cv::Mat white, black, mean;
          images[plan_.white_image].convertTo(white, CV_32F);
          images[plan_.black_image].convertTo(black, CV_32F);
          cv::addWeighted(white, 0.5, black, 0.5, 0.0, mean);
          frames.push_back(mean);
        }
        group_shifts.push_back(0.0);
      }
      RetrievePhase(frames, group_shifts, group_options, &retrieval);
      if (options_.correct_response && calibration_.projector_response &&
          retrieval.shifts.size() >= 3 && group_options.method != PhaseMethod::kTwoPlusOne) {
        // The phase error of the projector's response for these shifts, inverted by table
        // (phase/gamma.h): the calibration's "projector": {"response": ...}.
        const PhaseCorrectionLut lut(*calibration_.projector_response, retrieval.shifts);
        CorrectPhase(lut, &retrieval.phase);
        retrieval.message +=
            "; response corrected (peak error " + std::to_string(lut.peak_error_rad()) + " rad)";
      }
      if (!group.ShiftsKnown() && group_options.method != PhaseMethod::kLeastSquares) {
        estimated.emplace_back(group.axis, retrieval.shifts);
      }
      out->groups[g] = std::move(retrieval.phase);
      shifts[g] = retrieval.shifts;
      out->phase_messages[g] = retrieval.message;
      if (cv::countNonZero(out->groups[g].valid) == 0) {
        ThrowNoModulation(group, phase_options.min_modulation);
      }
    }
  } else {
    for (int g : decoded_groups) {
      shifts[g] = plan_.sinusoids[g].shifts;
      out->phase_messages[g] = "least-squares (single pass)";
    }
  }
  // Sensor noise (and the frame-order check) from a sample of rows.
  const double measured = MeasureNoise(
      images, plan_, decoded_groups, shifts, primary.finest_group, phase_options, full_scale);
  out->noise_sigma = options_.noise_sigma > 0.0 ? options_.noise_sigma : measured;
  const float limit = ConfidenceLimit(out->noise_sigma, options_.unwrap_confidence);
  // Growth candidates need a fringe well above noise: for pure noise B is Rayleigh with scale
  // s = sqrt(2/N)·σ_I and P(B > 5 s) = exp(-12.5) = 4e-6, so shadows stay out; and at least
  // MinModulationFactor() × the validity threshold (grown pixels keep the noise of their own
  // B, unless a gross budget drops those that would be gross outliers).
  const double finest_steps =
      static_cast<double>(plan_.sinusoids[primary.finest_group].images.size());
  const float min_b =
      static_cast<float>(std::max(5.0 * std::sqrt(2.0 / finest_steps) * out->noise_sigma,
                                  MinModulationFactor() * phase_options.min_modulation));

  std::vector<int> candidates;
  std::vector<float> temporal;
  double unwrap_ms = 0.0;
  // Projector coordinate u = Φ·extent/(2π·periods) of the primary axis (the finest group's
  // periods; set again from the unwrapped map before a triangulation after the checks).
  float scale =
      static_cast<float>(Extent(calibration_, primary.axis) /
                         (2.0 * std::numbers::pi * plan_.sinusoids[primary.finest_group].periods));
  // Row blocks of Φ into the triangulation, straight from its row buffer (no full-frame
  // coordinate map); returns the block's valid points.
  tbb::enumerable_thread_specific<std::vector<float>> coord_rows(
      [&] { return std::vector<float>(size.width); });
  auto triangulate_rows = [&](int y0, int y1) {
    std::vector<float>& coord = coord_rows.local();
    triangulator_->TriangulateRows(y0, y1, [&](int y) {
      const float* phase = out->absolute.phase[y];
      for (int x = 0; x < size.width; ++x) coord[x] = phase[x] * scale;
      return Triangulator::TriangulationRow{coord.data(),
                                            out->absolute.valid[y],
                                            reinterpret_cast<float*>(out->xyz[y]),
                                            out->valid[y]};
    });
    long local = 0;
    for (int y = y0; y < y1; ++y) {
      const uint8_t* v = out->valid[y];
      for (int x = 0; x < size.width; ++x) local += v[x];
    }
    return local;
  };
  // The single pass triangulates each block of rows as soon as it is decoded (while Φ is in
  // cache, and the table streams while the fits compute); the fringe-order checks then
  // revise only the pixels they change. The majority-vote repair changes pixels anywhere:
  // with it, triangulation runs after the checks.
  const bool fused =
      single_pass != nullptr && triangulator_ && !telecentric_ && !options_.repair_fringe_orders;
  std::atomic<long> points{0};
  if (single_pass != nullptr) {
    // Phase, hierarchical unwrapping and the confidence test in one pass over the rows.
    DecodePassResult pass;
    if (fused) {
      out->xyz.create(size);
      out->valid.create(size);
    }
    single_pass->Run(
        images,
        limit,
        min_b,
        &out->absolute.phase,
        &out->absolute.valid,
        &out->wrapped,
        &out->modulation,
        &out->texture,
        &pass,
        fused ? DecodePass::RowsDone([&](int y0, int y1) { points += triangulate_rows(y0, y1); })
              : DecodePass::RowsDone());
    for (size_t i = 0; i < primary.sinusoid_groups.size(); ++i) {
      if (pass.valid_pixels[i] == 0) {
        ThrowNoModulation(plan_.sinusoids[primary.sinusoid_groups[i]],
                          phase_options.min_modulation);
      }
    }
    out->absolute.periods = plan_.sinusoids[primary.finest_group].periods;
    out->absolute.order_margin.release();
    out->groups.clear();
    out->low_confidence_pixels = pass.low_confidence_pixels;
    candidates = std::move(pass.candidates);
    temporal = std::move(pass.temporal);
  }
  out->times.phase_ms = MsSince(t);
  bar.Advance();

  // Temporal unwrapping per axis (stage by stage), then the spatial consistency pass.
  t = Clock::now();
  double repair_ms = 0.0;
  for (int a = 0; a < decoded_axes; ++a) {
    const AxisPlan& axis = plan_.axes[a];
    UnwrappedPhase* result = a == 0 ? &out->absolute : &out->absolute_secondary;
    if (single_pass == nullptr) {
      const auto u = Clock::now();
      if (axis.method == UnwrapMethod::kHierarchical) {
        std::vector<WrappedLevel> levels;
        for (int g : axis.sinusoid_groups) {
          levels.push_back(
              {out->groups[g].phase, out->groups[g].valid, plan_.sinusoids[g].periods});
        }
        UnwrapHierarchical(levels, options_.hierarchical, result);
      } else if (axis.method == UnwrapMethod::kSpatial) {
        UnwrapWithMarker(images, axis, out, result);
      } else {
        const GrayGroup& gray = plan_.grays[axis.gray_group];
        const WrappedPhase& finest = out->groups[axis.finest_group];
        cv::Mat_<float> threshold;
        if (gray.inverted_images.empty()) GrayThreshold(images, plan_, finest, &threshold);
        const std::vector<cv::Mat> bits = Gather(images, gray.images);
        const std::vector<cv::Mat> inverted = Gather(images, gray.inverted_images);
        // Bit decisions within 2.5 σ_I of the threshold are ambiguous (one per pixel is
        // tolerated, see GrayCodeOptions); the option is the floor in 8-bit grey levels.
        GrayCodeOptions gray_options = options_.gray;
        gray_options.min_contrast = static_cast<float>(
            std::max(GrayContrastFloor() * full_scale / 255.0, 2.5 * out->noise_sigma));
        out->gray = DecodeGrayCode(bits, inverted, threshold, gray_options);
        const WrappedLevel level{
            finest.phase, finest.valid, plan_.sinusoids[axis.finest_group].periods};
        *result = UnwrapWithGrayCode(
            level, out->gray, gray.bits, Extent(calibration_, axis.axis), gray_options);
      }
      const float axis_min_b =
          a == 0 ? min_b
                 : static_cast<float>(std::max(
                       5.0 *
                           std::sqrt(2.0 / static_cast<double>(
                                               plan_.sinusoids[axis.finest_group].images.size())) *
                           out->noise_sigma,
                       MinModulationFactor() * phase_options.min_modulation));
      // Spatial unwrapping decides no per-pixel order from noisy phases: no confidence test.
      if (axis.method != UnwrapMethod::kSpatial) {
        out->low_confidence_pixels = ApplyUnwrapConfidence(
            plan_, axis, out->groups, limit, axis_min_b, result, &candidates, &temporal);
      } else {
        out->low_confidence_pixels = 0;
        candidates.clear();
        temporal.clear();
      }
      unwrap_ms += MsSince(u);
    }
    if (single_pass == nullptr) NanWhereInvalid(result);  // the single pass guarantees it
    const auto r = Clock::now();
    const cv::Mat_<float>& wrapped =
        single_pass != nullptr ? out->wrapped : out->groups[axis.finest_group].phase;
    // The pixels the checks may change: the candidates (growth) and the unconfirmed pixels.
    std::vector<int> revised;
    if (fused) revised = candidates;
    CheckFringeOrders(wrapped, result, &candidates, &temporal, out);
    if (fused) {
      revised.insert(revised.end(), out->unconfirmed.begin(), out->unconfirmed.end());
      std::vector<float> coords(revised.size());
      long before = 0;
      for (size_t i = 0; i < revised.size(); ++i) {
        const int index = revised[i];
        before += out->valid(index / size.width, index % size.width);
        coords[i] = result->valid(index / size.width, index % size.width)
                        ? result->phase(index / size.width, index % size.width) * scale
                        : std::numeric_limits<float>::quiet_NaN();
      }
      triangulator_->TriangulatePixels(revised, coords, &out->xyz, &out->valid);
      long after = 0;
      for (const int index : revised) after += out->valid(index / size.width, index % size.width);
      points += after - before;
    }
    repair_ms += MsSince(r);
  }
  out->times.repair_ms = repair_ms;
  out->times.unwrap_ms = unwrap_ms;
  bar.Advance();

  // Geometry.
  t = Clock::now();
  if (!fused) {
    scale = static_cast<float>(Extent(calibration_, primary.axis) /
                               (2.0 * std::numbers::pi * out->absolute.periods));
  }
  if (fused) {
    // Triangulated in the single pass and revised after the checks.
  } else if (telecentric_) {
    cv::Mat_<float> coord;
    PhaseToProjector(
        out->absolute.phase, Extent(calibration_, primary.axis), out->absolute.periods, &coord);
    telecentric_->Triangulate(coord, out->absolute.valid, &out->xyz, &out->valid);
    points = cv::countNonZero(out->valid);
  } else if (options_.use_both_axes && plan_.axes.size() > 1) {
    cv::Mat_<float> coord, secondary;
    PhaseToProjector(
        out->absolute.phase, Extent(calibration_, primary.axis), out->absolute.periods, &coord);
    PhaseToProjector(out->absolute_secondary.phase,
                     Extent(calibration_, plan_.axes[1].axis),
                     out->absolute_secondary.periods,
                     &secondary);
    cv::Mat_<uint8_t> both;
    cv::bitwise_and(out->absolute.valid, out->absolute_secondary.valid, both);
    const bool x_first = primary.axis == Axis::kX;
    TriangulateColumnRow(calibration_,
                         x_first ? coord : secondary,
                         x_first ? secondary : coord,
                         both,
                         &out->xyz,
                         &out->valid);
    points = cv::countNonZero(out->valid);
  } else {
    out->xyz.create(size);
    out->valid.create(size);
    ParallelForRows(size.height, [&](int y0, int y1) { points += triangulate_rows(y0, y1); });
  }
  out->noisy_points = 0;
  if (options_.max_point_sigma_mm > 0.0) {
    // σ_r = |dr/du|·σ_u, σ_u = (extent/periods)·sqrt(2/N)·σ_I/(2π·B) with the measured B.
    const cv::Mat_<float>& modulation =
        single_pass != nullptr ? out->modulation : out->groups[primary.finest_group].modulation;
    const cv::Mat_<float> sigma = PredictRangeSigma(*this, out->xyz, modulation, out->noise_sigma);
    const float max_sigma = static_cast<float>(options_.max_point_sigma_mm);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    long dropped = 0;
    for (int y = 0; y < out->xyz.rows; ++y) {
      for (int x = 0; x < out->xyz.cols; ++x) {
        if (out->valid(y, x) && !(sigma(y, x) <= max_sigma)) {
          out->valid(y, x) = 0;
          out->xyz(y, x) = cv::Vec3f(nan, nan, nan);
          ++dropped;
        }
      }
    }
    out->noisy_points = dropped;
    points -= dropped;
  }
  out->budget_points = 0;
  out->expected_gross = 0.0;
  if (options_.max_gross_fraction > 0.0 && triangulator_ && out->noise_sigma > 0.0) {
    DropForGrossBudget(
        single_pass != nullptr ? out->modulation : out->groups[primary.finest_group].modulation,
        out,
        &points);
  }
  out->times.triangulate_ms = MsSince(t);
  bar.Advance();

  if (single_pass == nullptr) {
    const WrappedPhase& finest = out->groups[primary.finest_group];
    out->wrapped = finest.phase;
    out->modulation = finest.modulation;
    cv::add(finest.offset, finest.modulation, out->texture);
  }
  out->unwrapped = out->absolute.phase;
  out->points = points.load();
  out->times.total_ms = MsSince(start);
  bar.Advance();
}

// The gross-outlier budget (ReconstructOptions::max_gross_fraction). σ_r = |dr/du|·k/B with
// k = (extent/periods)·sqrt(2/N)·σ_I/(2π). |dr/du| depends on the camera ray and the range
// only, not on the surface, so it varies smoothly over the image: its maximum over a 16-pixel
// grid of the points, doubled, bounds it, and only points with B < 6·k·2·max|dr/du|/gross_mm
// can have σ_r > gross_mm/6 (a gross probability erfc(6/√2) = 2e-9 or more). Those few (the
// dim, grazing ones) get their exact σ_r; the riskiest are dropped first while the expected
// gross fraction exceeds the budget.
void Reconstructor::DropForGrossBudget(const cv::Mat_<float>& modulation,
                                       Reconstruction* out,
                                       std::atomic<long>* points) const {
  const SinusoidGroup& finest = plan_.sinusoids[plan_.PrimaryAxis().finest_group];
  const double k = primary_extent() / finest.periods / (2.0 * std::numbers::pi) *
                   std::sqrt(2.0 / static_cast<double>(finest.images.size())) * out->noise_sigma;
  const double gross = options_.gross_mm;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const int rows = out->xyz.rows, cols = out->xyz.cols;
  constexpr int kGrid = 16;
  cv::Mat_<cv::Vec3f> probe(out->xyz.size(), cv::Vec3f(nan, nan, nan));
  for (int y = 0; y < rows; y += kGrid) {
    for (int x = 0; x < cols; x += kGrid) {
      if (out->valid(y, x)) probe(y, x) = out->xyz(y, x);
    }
  }
  double max_derivative = 0.0;
  {
    const cv::Mat_<float> d = triangulator_->RangeDerivative(probe);
    for (int y = 0; y < rows; y += kGrid) {
      for (int x = 0; x < cols; x += kGrid) {
        if (std::isfinite(d(y, x)))
          max_derivative = std::max(max_derivative, std::abs(1.0 * d(y, x)));
      }
    }
  }
  if (!(max_derivative > 0.0)) return;
  const float b_screen = static_cast<float>(6.0 * k * 2.0 * max_derivative / gross);
  std::vector<int> dim;
  probe.setTo(cv::Vec3f(nan, nan, nan));
  for (int y = 0; y < rows; ++y) {
    const uint8_t* v = out->valid[y];
    const float* b = modulation[y];
    for (int x = 0; x < cols; ++x) {
      if (v[x] && b[x] < b_screen) {
        dim.push_back(y * cols + x);
        probe(y, x) = out->xyz(y, x);
      }
    }
  }
  if (dim.empty()) return;
  const cv::Mat_<float> d = triangulator_->RangeDerivative(probe);
  // (probability of a > gross_mm error, flat index) of the points that can be gross.
  std::vector<std::pair<double, int>> risky;
  double expected = 0.0;
  for (int index : dim) {
    const int y = index / cols, x = index % cols;
    const double sigma = std::abs(1.0 * d(y, x)) * k / modulation(y, x);
    if (!(sigma > gross / 6.0)) continue;
    risky.emplace_back(std::erfc(gross / (std::sqrt(2.0) * sigma)), index);
    expected += risky.back().first;
  }
  std::sort(risky.begin(), risky.end(), std::greater<>());
  long kept = points->load();
  size_t next = 0;
  while (next < risky.size() && expected > options_.max_gross_fraction * kept) {
    const int index = risky[next].second;
    out->valid(index / cols, index % cols) = 0;
    out->xyz(index / cols, index % cols) = cv::Vec3f(nan, nan, nan);
    expected -= risky[next].first;
    --kept;
    ++next;
  }
  out->budget_points = static_cast<long>(next);
  *points -= static_cast<long>(next);
  out->expected_gross = std::max(expected, 0.0);
}

// One frequency unwrapped spatially, each connected region made absolute by the marker line
// (unwrap/marker.h): the line at projector coordinate c has absolute phase 2π·periods·c/W.
void Reconstructor::UnwrapWithMarker(std::span<const cv::Mat> images,
                                     const AxisPlan& axis,
                                     Reconstruction* out,
                                     UnwrappedPhase* result) const {
  const WrappedPhase& finest = out->groups[axis.finest_group];
  const double periods = plan_.sinusoids[axis.finest_group].periods;
  const MarkerImage& marker = plan_.markers[axis.marker];
  out->spatial = UnwrapSpatial(finest.phase, finest.valid, cv::Mat(), options_.spatial);
  const MarkerSearch search =
      axis.axis == Axis::kX ? MarkerSearch::kAlongRows : MarkerSearch::kAlongColumns;
  const std::vector<MarkerSighting> sightings = LocateMarker(images[marker.image],
                                                             finest.offset,
                                                             finest.modulation,
                                                             finest.valid,
                                                             search,
                                                             options_.marker);
  const double marker_phase =
      2.0 * std::numbers::pi * periods * marker.position / Extent(calibration_, axis.axis);
  AbsolutePhaseResult absolute =
      AbsoluteFromMarker(out->spatial, sightings, search, marker_phase, options_.marker);
  out->marker_sightings = static_cast<long>(sightings.size());
  out->spatial_regions = out->spatial.regions;
  out->decided_regions = absolute.decided_regions;
  result->phase = absolute.phase;
  result->valid = absolute.valid;
  result->periods = periods;
  result->order_margin.release();
}

// Spatial consistency of one axis. Pixels that no neighbour direction confirms are dropped
// (after an optional majority-vote repair); then the pixels dropped by the confidence test
// take the order a smooth surface predicts from their unwrapped neighbours, where that
// prediction is unambiguous and agrees with their own temporal estimate (order_growth.h).
void Reconstructor::CheckFringeOrders(const cv::Mat_<float>& wrapped,
                                      UnwrappedPhase* result,
                                      std::vector<int>* candidates,
                                      std::vector<float>* temporal,
                                      Reconstruction* out) const {
  long contradicted = 0;
  const long unconfirmed = ListOrderOutliers(
      result->phase, result->valid, &out->unconfirmed, options_.outliers, &contradicted);
  out->repair = {};
  if (options_.repair_fringe_orders && contradicted > 0) {
    out->repair = RepairFringeOrders(&result->phase, &result->valid, options_.consistency);
    out->order_outliers =
        ListOrderOutliers(result->phase, result->valid, &out->unconfirmed, options_.outliers);
  } else {
    out->order_outliers = unconfirmed;
  }
  if (options_.remove_order_outliers && out->order_outliers > 0) {
    InvalidatePixels(out->unconfirmed, &result->phase, &result->valid);
  } else {
    out->order_outliers = 0;
  }
  out->grown_pixels = 0;
  if (options_.growth.max_layers > 0 && !candidates->empty()) {
    // Only the pixels dropped by the confidence test, each checked against its own temporal
    // estimate (see GrowFringeOrders): contradicted pixels stay dropped.
    out->grown_pixels = GrowFringeOrders(
        wrapped, candidates, temporal, &result->phase, &result->valid, options_.growth);
  }
}

Reconstruction ReconstructScan(const Scan& scan,
                               const ReconstructOptions& options,
                               const ProgressCallback& progress) {
  std::vector<PatternSpec> patterns;
  patterns.reserve(scan.manifest.images.size());
  for (const ScanImage& image : scan.manifest.images) patterns.push_back(image.pattern);
  ReconstructOptions scan_options = options;
  if (scan_options.significant_bits == 0) scan_options.significant_bits = scan.significant_bits;
  Reconstructor reconstructor(scan.calibration, patterns, scan_options);
  Reconstruction result;
  reconstructor.Reconstruct(scan.images, &result, progress);
  return result;
}

cv::Mat_<float> PredictRangeSigma(const Reconstructor& reconstructor,
                                  const cv::Mat_<cv::Vec3f>& xyz,
                                  const cv::Mat_<float>& modulation,
                                  double sigma_intensity) {
  FRINGE_CHECK(xyz.size() == modulation.size())
      << "PredictRangeSigma: xyz and modulation sizes differ";
  const ScanPlan& plan = reconstructor.plan();
  const SinusoidGroup& finest = plan.sinusoids[plan.PrimaryAxis().finest_group];
  const double steps = static_cast<double>(finest.images.size());
  // σ_u = (extent/periods)·σ_φ/(2π), σ_φ = sqrt(2/N)·σ_I/B.
  const double k = reconstructor.primary_extent() / finest.periods / (2.0 * std::numbers::pi) *
                   std::sqrt(2.0 / steps) * sigma_intensity;
  cv::Mat_<float> derivative = reconstructor.triangulator().RangeDerivative(xyz);
  cv::Mat_<float> sigma(xyz.size(), std::numeric_limits<float>::quiet_NaN());
  for (int y = 0; y < xyz.rows; ++y) {
    for (int x = 0; x < xyz.cols; ++x) {
      const float b = modulation(y, x);
      const float d = derivative(y, x);
      if (b > 0.0f && std::isfinite(d)) sigma(y, x) = static_cast<float>(std::abs(d) * k / b);
    }
  }
  return sigma;
}

}  // namespace fringe
