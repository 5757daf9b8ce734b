#include "fringe/pipeline/reconstruct.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/io/scan.h"
#include "fringe/phase/noise_estimate.h"

#include <atomic>
#include <chrono>
#include <cmath>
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

// Temporal unwrapping decides each fringe order by rounding a noisy phase difference; with
// Gaussian noise of standard deviation s it fails with probability erfc(π/(√2·s)) (DESIGN
// §4). Pixels whose s, predicted from their own modulation B and the sensor noise σ_I by the
// noise law σ_φ = sqrt(2/N)·σ_I/B, exceeds π/(√2·confidence) are marked invalid.
//   hierarchical step coarse c -> fine f, ratio R:  s² = R²·σ_φc² + σ_φf²
//   Gray code + phase (margin π/2 instead of π):     s² = 4·σ_φf²
long ApplyUnwrapConfidence(const ScanPlan& plan,
                           const AxisPlan& axis,
                           const std::vector<WrappedPhase>& groups,
                           double sigma_intensity,
                           double confidence,
                           UnwrappedPhase* result,
                           cv::Mat_<uint8_t>* removed_mask,
                           cv::Mat_<float>* removed_phase) {
  removed_mask->create(result->phase.size());
  removed_mask->setTo(0);
  removed_phase->create(result->phase.size());
  removed_phase->setTo(std::numeric_limits<float>::quiet_NaN());
  if (!(confidence > 0.0) || !(sigma_intensity > 0.0)) return 0;
  const double max_s = std::numbers::pi / (std::sqrt(2.0) * confidence);
  // Per step: the groups and the weights of their 1/B² in s²/σ_I².
  std::vector<int> coarse, fine;
  std::vector<double> wc, wf;
  if (axis.method == UnwrapMethod::kHierarchical) {
    for (size_t i = 1; i < axis.sinusoid_groups.size(); ++i) {
      const SinusoidGroup& c = plan.sinusoids[axis.sinusoid_groups[i - 1]];
      const SinusoidGroup& f = plan.sinusoids[axis.sinusoid_groups[i]];
      const double ratio = f.periods / c.periods;
      coarse.push_back(axis.sinusoid_groups[i - 1]);
      fine.push_back(axis.sinusoid_groups[i]);
      wc.push_back(ratio * ratio * 2.0 / static_cast<double>(c.images.size()));
      wf.push_back(2.0 / static_cast<double>(f.images.size()));
    }
  } else {
    const SinusoidGroup& f = plan.sinusoids[axis.finest_group];
    coarse.push_back(axis.finest_group);
    fine.push_back(axis.finest_group);
    wc.push_back(0.0);
    wf.push_back(4.0 * 2.0 / static_cast<double>(f.images.size()));
  }
  const float limit = static_cast<float>(max_s * max_s / (sigma_intensity * sigma_intensity));
  std::atomic<long> removed{0};
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const int cols = result->phase.cols;
  ParallelForRows(result->phase.rows, [&](int y0, int y1) {
    std::vector<float> v(cols);
    long local = 0;
    for (int y = y0; y < y1; ++y) {
      uint8_t* valid = result->valid[y];
      float* phase = result->phase[y];
      uint8_t* removed_row = (*removed_mask)[y];
      float* removed_value = (*removed_phase)[y];
      std::fill(v.begin(), v.end(), 0.0f);
      // v = max over steps of s²/σ_I²; B = 0 gives inf, NaN fails the test below.
      for (size_t s = 0; s < coarse.size(); ++s) {
        const float* bc = groups[coarse[s]].modulation[y];
        const float* bf = groups[fine[s]].modulation[y];
        const float c = static_cast<float>(wc[s]), f = static_cast<float>(wf[s]);
        for (int x = 0; x < cols; ++x) {
          const float step = c / (bc[x] * bc[x]) + f / (bf[x] * bf[x]);
          v[x] = step > v[x] ? step : v[x];
        }
      }
      for (int x = 0; x < cols; ++x) {
        if (valid[x] && !(v[x] <= limit)) {
          valid[x] = 0;
          removed_value[x] = phase[x];
          phase[x] = nan;
          removed_row[x] = 1;
          ++local;
        }
      }
    }
    removed += local;
  });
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
  if (!(unwrap_confidence >= 0.0) || !std::isfinite(unwrap_confidence)) {
    return fail("unwrap_confidence must be finite and >= 0");
  }
  std::string inner;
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
  plan_ = PlanScan(patterns_, options_.unwrap);
  const ProjectorCoordinate coordinate = plan_.PrimaryAxis().axis == Axis::kX
                                             ? ProjectorCoordinate::kColumn
                                             : ProjectorCoordinate::kRow;
  if (options_.economical_triangulation && options_.triangulation.polynomial_degree > 3) {
    TriangulatorOptions small = options_.triangulation;
    small.polynomial_degree = 3;
    triangulator_ = std::make_unique<Triangulator>(calibration_, coordinate, small);
    if (triangulator_->summary().newton_pixels > 0) triangulator_.reset();
  }
  if (!triangulator_) {
    triangulator_ =
        std::make_unique<Triangulator>(calibration_, coordinate, options_.triangulation);
  }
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

  // Phase of every sinusoid group any axis uses.
  PhaseShiftOptions phase_options = options_.phase;
  const double full_scale = out->bit_depth == 16 ? 65535.0 : 255.0;
  phase_options.min_modulation =
      static_cast<float>(options_.min_modulation_8bit * full_scale / 255.0);
  phase_options.output_samples = false;  // not used downstream: saves a map write per group
  out->groups.resize(plan_.sinusoids.size());
  auto t = Clock::now();
  // Sensor noise: from the fit residuals of the groups with N >= 4 (pooled), else from the
  // phase roughness of the finest group.
  double variance_sum = 0.0;
  long variance_pixels = 0;
  for (const AxisPlan& axis : plan_.axes) {
    for (int g : axis.sinusoid_groups) {
      const SinusoidGroup& group = plan_.sinusoids[g];
      const std::vector<cv::Mat> frames = Gather(images, group.images);
      ComputeWrappedPhase(frames, group.shifts, phase_options, &out->groups[g]);
      if (cv::countNonZero(out->groups[g].valid) == 0) {
        FRINGE_THROW(InvalidArgumentError)
            << "sinusoid " << ToString(group.axis) << " periods=" << group.periods
            << ": no pixel has fringe modulation above " << phase_options.min_modulation
            << " grey levels (projector off, lens covered, or the images are not fringes?)";
      }
      if (group.images.size() >= 4) {
        const double saturation = phase_options.saturation_level < 0.0f
                                      ? full_scale
                                      : static_cast<double>(phase_options.saturation_level);
        const FitResiduals residuals = MeasureFitResiduals(
            frames, group.shifts, out->groups[g], 4.0 * phase_options.min_modulation, saturation);
        CheckFrameOrder(group, residuals);
        if (residuals.pixels > 0) {
          variance_sum += residuals.sigma_intensity * residuals.sigma_intensity * residuals.pixels;
          variance_pixels += residuals.pixels;
        }
      }
    }
  }
  if (options_.noise_sigma > 0.0) {
    out->noise_sigma = options_.noise_sigma;
  } else if (variance_pixels > 0) {
    out->noise_sigma = std::sqrt(variance_sum / static_cast<double>(variance_pixels));
  } else {
    const AxisPlan& axis = plan_.PrimaryAxis();
    out->noise_sigma = EstimateNoiseFromPhaseRoughness(
        out->groups[axis.finest_group],
        static_cast<int>(plan_.sinusoids[axis.finest_group].images.size()));
  }
  out->times.phase_ms = MsSince(t);
  bar.Advance();

  // Temporal unwrapping per axis, then the spatial consistency pass.
  t = Clock::now();
  double repair_ms = 0.0;
  for (size_t a = 0; a < plan_.axes.size(); ++a) {
    const AxisPlan& axis = plan_.axes[a];
    if (a > 0 && !options_.use_both_axes) break;
    UnwrappedPhase* result = a == 0 ? &out->absolute : &out->absolute_secondary;
    if (axis.method == UnwrapMethod::kHierarchical) {
      std::vector<WrappedLevel> levels;
      for (int g : axis.sinusoid_groups) {
        levels.push_back({out->groups[g].phase, out->groups[g].valid, plan_.sinusoids[g].periods});
      }
      UnwrapHierarchical(levels, options_.hierarchical, result);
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
          std::max(options_.gray.min_contrast * full_scale / 255.0, 2.5 * out->noise_sigma));
      out->gray = DecodeGrayCode(bits, inverted, threshold, gray_options);
      const WrappedLevel level{
          finest.phase, finest.valid, plan_.sinusoids[axis.finest_group].periods};
      *result = UnwrapWithGrayCode(
          level, out->gray, gray.bits, Extent(calibration_, axis.axis), gray_options);
    }
    cv::Mat_<uint8_t> low_confidence;
    cv::Mat_<float> low_confidence_phase;
    out->low_confidence_pixels = ApplyUnwrapConfidence(plan_,
                                                       axis,
                                                       out->groups,
                                                       out->noise_sigma,
                                                       options_.unwrap_confidence,
                                                       result,
                                                       &low_confidence,
                                                       &low_confidence_phase);
    // Spatial consistency. Pixels that no neighbour direction confirms are dropped (after an
    // optional majority-vote repair); then the pixels dropped by the confidence test take the
    // order a smooth surface predicts from their unwrapped neighbours, where that prediction
    // is unambiguous and agrees with their own temporal estimate (order_growth.h).
    const auto r = Clock::now();
    long contradicted = 0;
    const long unconfirmed = FindOrderOutliers(
        &result->phase, result->valid, &out->unconfirmed, options_.outliers, &contradicted);
    out->repair = {};
    if (options_.repair_fringe_orders && contradicted > 0) {
      out->repair = RepairFringeOrders(&result->phase, &result->valid, options_.consistency);
      out->order_outliers =
          FindOrderOutliers(&result->phase, result->valid, &out->unconfirmed, options_.outliers);
    } else {
      out->order_outliers = unconfirmed;
    }
    if (options_.remove_order_outliers && out->order_outliers > 0) {
      InvalidatePixels(out->unconfirmed, &result->phase, &result->valid);
    } else {
      out->order_outliers = 0;
    }
    out->grown_pixels = 0;
    if (options_.growth.max_layers > 0) {
      // Candidates need a fringe well above noise: for pure noise B is Rayleigh with scale
      // s = sqrt(2/N)·σ_I and P(B > 5 s) = exp(-12.5) = 4e-6, so shadows stay out; and at
      // least 3x the validity threshold, since grown pixels keep the noise of their own B.
      const WrappedPhase& finest = out->groups[axis.finest_group];
      const double steps = static_cast<double>(plan_.sinusoids[axis.finest_group].images.size());
      const float min_b = static_cast<float>(std::max(
          5.0 * std::sqrt(2.0 / steps) * out->noise_sigma, 3.0 * phase_options.min_modulation));
      // Only the pixels dropped by the confidence test, each checked against its own
      // temporal estimate (see GrowFringeOrders): contradicted pixels stay dropped.
      cv::Mat_<uint8_t> candidates = (finest.modulation > min_b) & low_confidence;
      out->grown_pixels = GrowFringeOrders(finest.phase,
                                           candidates,
                                           &result->phase,
                                           &result->valid,
                                           options_.growth,
                                           &low_confidence_phase);
    }
    repair_ms += MsSince(r);
  }
  out->times.repair_ms = repair_ms;
  out->times.unwrap_ms = MsSince(t) - repair_ms;
  bar.Advance();

  // Geometry.
  t = Clock::now();
  const AxisPlan& primary = plan_.PrimaryAxis();
  PhaseToProjector(out->absolute.phase,
                   Extent(calibration_, primary.axis),
                   out->absolute.periods,
                   &out->projector_coord);
  if (options_.use_both_axes && plan_.axes.size() > 1) {
    cv::Mat_<float> secondary;
    PhaseToProjector(out->absolute_secondary.phase,
                     Extent(calibration_, plan_.axes[1].axis),
                     out->absolute_secondary.periods,
                     &secondary);
    cv::Mat_<uint8_t> both;
    cv::bitwise_and(out->absolute.valid, out->absolute_secondary.valid, both);
    const bool x_first = primary.axis == Axis::kX;
    TriangulateColumnRow(calibration_,
                         x_first ? out->projector_coord : secondary,
                         x_first ? secondary : out->projector_coord,
                         both,
                         &out->xyz,
                         &out->valid);
  } else {
    triangulator_->Triangulate(out->projector_coord, out->absolute.valid, &out->xyz, &out->valid);
  }
  if (options_.max_point_sigma_mm > 0.0) {
    // σ_r = |dr/du|·σ_u, σ_u = (extent/periods)·sqrt(2/N)·σ_I/(2π·B) with the measured B.
    const cv::Mat_<float> sigma = PredictRangeSigma(
        *this, out->xyz, out->groups[primary.finest_group].modulation, out->noise_sigma);
    const float limit = static_cast<float>(options_.max_point_sigma_mm);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    long dropped = 0;
    for (int y = 0; y < out->xyz.rows; ++y) {
      for (int x = 0; x < out->xyz.cols; ++x) {
        if (out->valid(y, x) && !(sigma(y, x) <= limit)) {
          out->valid(y, x) = 0;
          out->xyz(y, x) = cv::Vec3f(nan, nan, nan);
          ++dropped;
        }
      }
    }
    out->noisy_points = dropped;
  }
  out->times.triangulate_ms = MsSince(t);
  bar.Advance();

  const WrappedPhase& finest = out->groups[primary.finest_group];
  out->wrapped = finest.phase;
  out->unwrapped = out->absolute.phase;
  out->modulation = finest.modulation;
  cv::add(finest.offset, finest.modulation, out->texture);
  out->points = cv::countNonZero(out->valid);
  out->times.total_ms = MsSince(start);
  bar.Advance();
}

Reconstruction ReconstructScan(const Scan& scan,
                               const ReconstructOptions& options,
                               const ProgressCallback& progress) {
  std::vector<PatternSpec> patterns;
  patterns.reserve(scan.manifest.images.size());
  for (const ScanImage& image : scan.manifest.images) patterns.push_back(image.pattern);
  Reconstructor reconstructor(scan.calibration, patterns, options);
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
