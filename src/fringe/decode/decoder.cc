#include "fringe/decode/decoder.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/core/timing.h"
#include "fringe/phase/noise_estimate.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

namespace fringe {
namespace {

using Clock = std::chrono::steady_clock;

// Without a projector size, Gray-code stripe centres are computed on an extent this large:
// the half-pixel offset of the centres vanishes (it moves the rounding margin only).
constexpr int kUnknownProjectorExtent = 1 << 20;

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

bool DecodeOptions::IsValid(std::string* why) const {
  if (!(min_modulation_8bit >= 0.0) || !std::isfinite(min_modulation_8bit)) {
    return Fail(why, "min_modulation_8bit must be finite and >= 0");
  }
  if (!std::isfinite(noise_sigma)) return Fail(why, "noise_sigma must be finite");
  if (!(growth_min_modulation_factor >= 1.0) || !std::isfinite(growth_min_modulation_factor)) {
    return Fail(why, "growth_min_modulation_factor must be finite and >= 1");
  }
  if (!(unwrap_confidence >= 0.0) || !std::isfinite(unwrap_confidence)) {
    return Fail(why, "unwrap_confidence must be finite and >= 0");
  }
  if (significant_bits != 0 && (significant_bits < 8 || significant_bits > 16)) {
    return Fail(why, "significant_bits must be 0 (the files' depth) or 8..16");
  }
  std::string inner;
  if (!phase.IsValid(&inner)) return Fail(why, "phase: " + inner);
  if (!hierarchical.IsValid(&inner)) return Fail(why, "hierarchical: " + inner);
  if (!gray.IsValid(&inner)) return Fail(why, "gray: " + inner);
  if (!consistency.IsValid(&inner)) return Fail(why, "consistency: " + inner);
  if (!outliers.IsValid(&inner)) return Fail(why, "outliers: " + inner);
  if (!growth.IsValid(&inner)) return Fail(why, "growth: " + inner);
  return true;
}

Decoder::Decoder(std::span<const PatternSpec> patterns,
                 cv::Size camera_size,
                 cv::Size projector_size,
                 const DecodeOptions& options,
                 const std::optional<ProjectorResponse>& response)
    : patterns_(patterns.begin(), patterns.end()),
      camera_size_(camera_size),
      projector_size_(projector_size),
      options_(options),
      response_(response) {
  std::string why;
  FRINGE_CHECK(options_.IsValid(&why)) << "decode options: " << why;
  FRINGE_CHECK(camera_size_.width > 0 && camera_size_.height > 0)
      << "decode: camera size " << camera_size_.width << "x" << camera_size_.height;
  FRINGE_CHECK(projector_size_.width >= 0 && projector_size_.height >= 0)
      << "decode: projector size " << projector_size_.width << "x" << projector_size_.height;
  const PhaseMethod method = options_.phase.method;
  const PhaseMethodInfo& info = GetPhaseMethodInfo(method);
  plan_ = PlanScan(patterns_, options_.unwrap, info.min_frames);
  for (const AxisPlan& axis : plan_.axes) {
    FRINGE_CHECK(axis.method != UnwrapMethod::kSpatial || Extent(axis.axis) > 0)
        << "decode: axis " << ToString(axis.axis)
        << ": a marker position needs the projector size the patterns were made for";
  }
  if (info.extra == PhaseExtraImage::kOrthogonalPartner) {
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
          << "phase method " << info.name << ": sinusoid " << ToString(plan_.sinusoids[g].axis)
          << " periods=" << plan_.sinusoids[g].periods
          << " needs exactly one image and one image of the same frequency along the other axis";
    }
  }
  if (info.extra == PhaseExtraImage::kMeanFlat) {
    for (size_t i = 0; i < patterns_.size(); ++i) {
      if (patterns_[i].kind == PatternKind::kFlat && std::abs(patterns_[i].level - 0.5) < 1e-9) {
        mean_flat_image_ = static_cast<int>(i);
        break;
      }
    }
    FRINGE_CHECK(mean_flat_image_ >= 0 || (plan_.white_image >= 0 && plan_.black_image >= 0))
        << "phase method " << info.name
        << " needs the fringes' mean level: a flat image at level 0.5, or a "
           "white and a black flat image";
  }
  // The single pass decodes a hierarchical primary axis when the other axis is not used.
  const AxisPlan& primary = plan_.PrimaryAxis();
  const bool known_shifts = std::all_of(primary.sinusoid_groups.begin(),
                                        primary.sinusoid_groups.end(),
                                        [&](int g) { return plan_.sinusoids[g].ShiftsKnown(); });
  const bool least_squares = method == PhaseMethod::kAuto || method == PhaseMethod::kLeastSquares;
  // A projector response is corrected per group after the fit (stage by stage).
  const bool correct = response_.has_value() && options_.correct_response;
  if (options_.single_pass && least_squares && known_shifts && !correct &&
      primary.method == UnwrapMethod::kHierarchical &&
      !(options_.all_axes && plan_.axes.size() > 1)) {
    for (int depth : {8, 16}) {
      auto& pass = depth == 8 ? decode_8bit_ : decode_16bit_;
      pass = std::make_unique<DecodePass>(plan_,
                                          primary,
                                          depth == 8 ? CV_8UC1 : CV_16UC1,
                                          camera_size_,
                                          PhaseOptionsFor(depth),
                                          options_.hierarchical);
    }
  }
}

Decoder::~Decoder() = default;
Decoder::Decoder(Decoder&&) noexcept = default;
Decoder& Decoder::operator=(Decoder&&) noexcept = default;

bool Decoder::UsesSinglePass(int bit_depth) const {
  return (bit_depth == 16 ? decode_16bit_ : decode_8bit_) != nullptr;
}

int Decoder::Extent(Axis axis) const {
  return axis == Axis::kX ? projector_size_.width : projector_size_.height;
}

double Decoder::FullScale(int file_bit_depth) const {
  const int bits = file_bit_depth == 16 && options_.significant_bits > 0
                       ? std::min(options_.significant_bits, 16)
                       : file_bit_depth;
  return std::ldexp(1.0, bits) - 1.0;
}

PhaseShiftOptions Decoder::PhaseOptionsFor(int bit_depth) const {
  PhaseShiftOptions phase_options = options_.phase.phase;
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

void Decoder::Decode(std::span<const cv::Mat> images,
                     DecodedScan* out,
                     const ProgressCallback& progress) const {
  Progress bar(progress, "decode", 2);
  Decode(images, out, RowConsumer{}, &bar);
}

void Decoder::Decode(std::span<const cv::Mat> images,
                     DecodedScan* out,
                     const RowConsumer& consumer,
                     Progress* progress) const {
  FRINGE_CHECK_EQ(images.size(), patterns_.size())
      << "decode: number of images differs from the number of patterns";
  const cv::Size size = camera_size_;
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
  out->summary.bit_depth = images[0].depth() == CV_16U ? 16 : 8;
  const PhaseShiftOptions phase_options = PhaseOptionsFor(out->summary.bit_depth);
  const double full_scale = FullScale(out->summary.bit_depth);
  const AxisPlan& primary = plan_.PrimaryAxis();
  const DecodePass* single_pass =
      out->summary.bit_depth == 16 ? decode_16bit_.get() : decode_8bit_.get();
  out->summary.single_pass = single_pass != nullptr;
  FRINGE_CHECK(single_pass != nullptr || (!consumer.rows_done && consumer.revised == nullptr))
      << "decode: a row consumer needs the single pass";
  const int decoded_axes = options_.all_axes ? static_cast<int>(plan_.axes.size()) : 1;

  auto t = Clock::now();
  std::vector<int> decoded_groups;
  for (int a = 0; a < decoded_axes; ++a) {
    for (int g : plan_.axes[a].sinusoid_groups) decoded_groups.push_back(g);
  }
  // Shifts per group: as planned, or as the phase method estimated them.
  std::vector<std::vector<double>> shifts(plan_.sinusoids.size());
  out->summary.phase_messages.assign(plan_.sinusoids.size(), std::string());
  if (single_pass == nullptr) {
    PhaseStage(images, decoded_groups, phase_options, out, &shifts);
  } else {
    for (int g : decoded_groups) {
      shifts[g] = plan_.sinusoids[g].shifts;
      out->summary.phase_messages[g] = "least-squares (single pass)";
    }
  }
  // Sensor noise (and the frame-order check) from a sample of rows.
  const double measured = MeasureNoise(
      images, plan_, decoded_groups, shifts, primary.finest_group, phase_options, full_scale);
  out->summary.noise_sigma = options_.noise_sigma > 0.0 ? options_.noise_sigma : measured;
  const float limit = ConfidenceLimit(out->summary.noise_sigma, options_.unwrap_confidence);
  auto candidate_min_b = [&](const AxisPlan& axis) {
    return CandidateMinModulation(axis, out->summary.noise_sigma, phase_options.min_modulation);
  };

  std::vector<int> candidates;
  std::vector<float> temporal;
  if (single_pass != nullptr) {
    // Phase, hierarchical unwrapping and the confidence test in one pass over the rows.
    DecodePassResult pass;
    single_pass->Run(images,
                     limit,
                     candidate_min_b(primary),
                     &out->absolute.phase,
                     &out->absolute.valid,
                     &out->wrapped,
                     &out->modulation,
                     &out->texture,
                     &pass,
                     consumer.rows_done);
    for (size_t i = 0; i < primary.sinusoid_groups.size(); ++i) {
      if (pass.valid_pixels[i] == 0) {
        ThrowNoModulation(plan_.sinusoids[primary.sinusoid_groups[i]],
                          phase_options.min_modulation);
      }
    }
    out->absolute.periods = plan_.sinusoids[primary.finest_group].periods;
    out->absolute.order_margin.release();
    out->groups.clear();
    out->summary.low_confidence_pixels = pass.low_confidence_pixels;
    candidates = std::move(pass.candidates);
    temporal = std::move(pass.temporal);
  }
  out->summary.times.phase_ms = MillisecondsSince(t);
  if (progress) progress->Advance();

  // Temporal unwrapping per axis (stage by stage), then the spatial consistency pass.
  double unwrap_ms = 0.0, repair_ms = 0.0;
  for (int a = 0; a < decoded_axes; ++a) {
    const AxisPlan& axis = plan_.axes[a];
    UnwrappedPhase* result = a == 0 ? &out->absolute : &out->absolute_secondary;
    if (single_pass == nullptr) {
      const auto u = Clock::now();
      UnwrapStage(images,
                  axis,
                  limit,
                  candidate_min_b(axis),
                  full_scale,
                  result,
                  &candidates,
                  &temporal,
                  out);
      unwrap_ms += MillisecondsSince(u);
      NanWhereInvalid(result);  // the single pass guarantees it
    }
    const auto r = Clock::now();
    const cv::Mat_<float>& wrapped =
        single_pass != nullptr ? out->wrapped : out->groups[axis.finest_group].phase;
    // The pixels the checks may change: the candidates (growth) and the unconfirmed pixels.
    if (consumer.revised != nullptr) *consumer.revised = candidates;
    CheckFringeOrders(wrapped, result, &candidates, &temporal, out);
    if (consumer.revised != nullptr) {
      consumer.revised->insert(
          consumer.revised->end(), out->unconfirmed.begin(), out->unconfirmed.end());
    }
    repair_ms += MillisecondsSince(r);
  }
  out->summary.times.repair_ms = repair_ms;
  out->summary.times.unwrap_ms = unwrap_ms;
  if (single_pass == nullptr) {
    const WrappedPhase& finest = out->groups[primary.finest_group];
    out->wrapped = finest.phase;
    out->modulation = finest.modulation;
    cv::add(finest.offset, finest.modulation, out->texture);
  }
  out->unwrapped = out->absolute.phase;
  if (progress) progress->Advance();
}

// Stage phase, stage by stage: the wrapped phase of every group the decoded axes use, by the
// method table's row for options.phase.method (with its extra images); `shifts` gets each
// group's shifts as used or estimated.
void Decoder::PhaseStage(std::span<const cv::Mat> images,
                         const std::vector<int>& decoded_groups,
                         const PhaseShiftOptions& phase_options,
                         DecodedScan* out,
                         std::vector<std::vector<double>>* shifts_out) const {
  std::vector<std::vector<double>>& shifts = *shifts_out;
  out->groups.resize(plan_.sinusoids.size());
  PhaseMethodOptions method_options = options_.phase;
  method_options.phase = phase_options;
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
    const PhaseMethodInfo& group_method = GetPhaseMethodInfo(group_options.method);
    std::vector<cv::Mat> frames = Gather(images, group.images);
    if (group_method.extra == PhaseExtraImage::kOrthogonalPartner) {
      frames.push_back(images[orthogonal_partner_[g]]);  // fringes at a right angle
    }
    if (group_method.extra == PhaseExtraImage::kMeanFlat) {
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
    if (options_.correct_response && response_ && retrieval.shifts.size() >= 3 &&
        group_method.corrects_response) {
      // The phase error of the projector's response for these shifts, inverted by table
      // (phase/gamma.h): the calibration's "projector": {"response": ...}.
      const PhaseCorrectionLut lut(*response_, retrieval.shifts);
      CorrectPhase(lut, &retrieval.phase);
      retrieval.message +=
          "; response corrected (peak error " + std::to_string(lut.peak_error_rad()) + " rad)";
    }
    // The shifts the method that ran (auto resolved) estimated, for the coarser groups.
    if (!group.ShiftsKnown() && GetPhaseMethodInfo(retrieval.method).estimates_shifts) {
      estimated.emplace_back(group.axis, retrieval.shifts);
    }
    out->groups[g] = std::move(retrieval.phase);
    shifts[g] = retrieval.shifts;
    out->summary.phase_messages[g] = retrieval.message;
    if (cv::countNonZero(out->groups[g].valid) == 0) {
      ThrowNoModulation(group, phase_options.min_modulation);
    }
  }
}

// Growth candidates need a fringe well above noise: for pure noise B is Rayleigh with scale
// s = sqrt(2/N)·σ_I and P(B > 5 s) = exp(-12.5) = 4e-6, so shadows stay out; and at least
// MinModulationFactor() × the validity threshold (grown pixels keep the noise of their own
// B, unless the caller drops those that would be gross outliers).
float Decoder::CandidateMinModulation(const AxisPlan& axis,
                                      double noise_sigma,
                                      float min_modulation) const {
  const double steps = static_cast<double>(plan_.sinusoids[axis.finest_group].images.size());
  return static_cast<float>(
      std::max(5.0 * std::sqrt(2.0 / steps) * noise_sigma, MinModulationFactor() * min_modulation));
}

// Stage unwrap, stage by stage, of one axis: hierarchical, spatial + marker or Gray code by
// the plan, then the unwrapping-confidence test (its dropped pixels become the growth
// candidates, with their temporal estimates).
void Decoder::UnwrapStage(std::span<const cv::Mat> images,
                          const AxisPlan& axis,
                          float limit,
                          float candidate_min_modulation,
                          double full_scale,
                          UnwrappedPhase* result,
                          std::vector<int>* candidates_out,
                          std::vector<float>* temporal_out,
                          DecodedScan* out) const {
  std::vector<int>& candidates = *candidates_out;
  std::vector<float>& temporal = *temporal_out;
  if (axis.method == UnwrapMethod::kHierarchical) {
    std::vector<WrappedLevel> levels;
    for (int g : axis.sinusoid_groups) {
      levels.push_back({out->groups[g].phase, out->groups[g].valid, plan_.sinusoids[g].periods});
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
        std::max(GrayContrastFloor() * full_scale / 255.0, 2.5 * out->summary.noise_sigma));
    out->gray = DecodeGrayCode(bits, inverted, threshold, gray_options);
    const WrappedLevel level{
        finest.phase, finest.valid, plan_.sinusoids[axis.finest_group].periods};
    const int extent = Extent(axis.axis) > 0 ? Extent(axis.axis) : kUnknownProjectorExtent;
    *result = UnwrapWithGrayCode(level, out->gray, gray.bits, extent, gray_options);
  }
  // Spatial unwrapping decides no per-pixel order from noisy phases: no confidence test.
  if (axis.method != UnwrapMethod::kSpatial) {
    out->summary.low_confidence_pixels = ApplyUnwrapConfidence(
        plan_, axis, out->groups, limit, candidate_min_modulation, result, &candidates, &temporal);
  } else {
    out->summary.low_confidence_pixels = 0;
    candidates.clear();
    temporal.clear();
  }
}

// One frequency unwrapped spatially, each connected region made absolute by the marker line
// (unwrap/marker.h): the line at projector coordinate c has absolute phase 2π·periods·c/W.
void Decoder::UnwrapWithMarker(std::span<const cv::Mat> images,
                               const AxisPlan& axis,
                               DecodedScan* out,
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
      2.0 * std::numbers::pi * periods * marker.position / Extent(axis.axis);
  AbsolutePhaseResult absolute =
      AbsoluteFromMarker(out->spatial, sightings, search, marker_phase, options_.marker);
  out->summary.marker_sightings = static_cast<long>(sightings.size());
  out->summary.spatial_regions = out->spatial.regions;
  out->summary.decided_regions = absolute.decided_regions;
  result->phase = absolute.phase;
  result->valid = absolute.valid;
  result->periods = periods;
  result->order_margin.release();
}

// Spatial consistency of one axis. Pixels that no neighbour direction confirms are dropped
// (after an optional majority-vote repair); then the pixels dropped by the confidence test
// take the order a smooth surface predicts from their unwrapped neighbours, where that
// prediction is unambiguous and agrees with their own temporal estimate (order_growth.h).
void Decoder::CheckFringeOrders(const cv::Mat_<float>& wrapped,
                                UnwrappedPhase* result,
                                std::vector<int>* candidates,
                                std::vector<float>* temporal,
                                DecodedScan* out) const {
  long contradicted = 0;
  const long unconfirmed = ListOrderOutliers(
      result->phase, result->valid, &out->unconfirmed, options_.outliers, &contradicted);
  out->summary.repair = {};
  if (options_.repair_fringe_orders && contradicted > 0) {
    out->summary.repair = RepairFringeOrders(&result->phase, &result->valid, options_.consistency);
    out->summary.order_outliers =
        ListOrderOutliers(result->phase, result->valid, &out->unconfirmed, options_.outliers);
  } else {
    out->summary.order_outliers = unconfirmed;
  }
  if (options_.remove_order_outliers && out->summary.order_outliers > 0) {
    InvalidatePixels(out->unconfirmed, &result->phase, &result->valid);
  } else {
    out->summary.order_outliers = 0;
  }
  out->summary.grown_pixels = 0;
  if (options_.growth.max_layers > 0 && !candidates->empty()) {
    // Only the pixels dropped by the confidence test, each checked against its own temporal
    // estimate (see GrowFringeOrders): contradicted pixels stay dropped.
    out->summary.grown_pixels = GrowFringeOrders(
        wrapped, candidates, temporal, &result->phase, &result->valid, options_.growth);
  }
}

DecodedScan DecodeAbsolutePhase(std::span<const cv::Mat> images,
                                std::span<const PatternSpec> patterns,
                                cv::Size projector_size,
                                const DecodeOptions& options,
                                const std::optional<ProjectorResponse>& response) {
  FRINGE_CHECK(!images.empty()) << "decode: no images";
  const Decoder decoder(patterns, images[0].size(), projector_size, options, response);
  DecodedScan out;
  decoder.Decode(images, &out);
  return out;
}

int BrightestFlatImage(std::span<const PatternSpec> patterns) {
  int best = -1;
  for (size_t i = 0; i < patterns.size(); ++i) {
    if (patterns[i].kind == PatternKind::kFlat &&
        (best < 0 || patterns[i].level > patterns[best].level)) {
      best = static_cast<int>(i);
    }
  }
  return best;
}

}  // namespace fringe
