#include "fringe/pipeline/reconstruct.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/core/timing.h"
#include "fringe/io/scan.h"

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

int Extent(const Calibration& calibration, Axis axis) {
  return axis == Axis::kX ? calibration.projector.width : calibration.projector.height;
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

// The decode options with the validity of everything checked first, so that a caller's
// mistake is named as the reconstruction's: the options, then the calibration.
DecodeOptions CheckedDecodeOptions(const Calibration& calibration,
                                   const ReconstructOptions& options) {
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "reconstruction options: " << why;
  FRINGE_CHECK(calibration.IsValid(&why)) << "calibration: " << why;
  DecodeOptions decode = options.decode;
  if (options.filters.max_gross_fraction > 0.0) decode.noise_limited_thresholds = true;
  return decode;
}

}  // namespace

bool PointFilterOptions::IsValid(std::string* why) const {
  if (!(max_point_sigma_mm >= 0.0) || !std::isfinite(max_point_sigma_mm)) {
    return Fail(why, "max_point_sigma_mm must be finite and >= 0");
  }
  if (!(max_gross_fraction >= 0.0 && max_gross_fraction < 1.0)) {
    return Fail(why, "max_gross_fraction must be in [0, 1)");
  }
  if (!(gross_mm > 0.0) || !std::isfinite(gross_mm)) {
    return Fail(why, "gross_mm must be finite and > 0");
  }
  return true;
}

bool ReconstructOptions::IsValid(std::string* why) const {
  if (!filters.IsValid(why)) return false;  // its messages name the option already
  if (!decode.IsValid(why)) return false;
  std::string inner;
  if (!triangulation.IsValid(&inner)) return Fail(why, "triangulation: " + inner);
  return true;
}

struct ReconstructionWorkspace::Buffers {
  // Row coordinates u = Φ·scale per thread (the fused and row paths).
  tbb::enumerable_thread_specific<std::vector<float>> coord_rows;
  std::vector<int> revised;           // fused: pixels the order checks may have changed
  std::vector<float> revised_coords;  // their coordinates
  cv::Mat_<float> coord, secondary;   // full maps (telecentric, column-row)
  cv::Mat_<uint8_t> both;             // column-row: valid on both axes
};

ReconstructionWorkspace::ReconstructionWorkspace() : buffers_(std::make_unique<Buffers>()) {}
ReconstructionWorkspace::~ReconstructionWorkspace() = default;
ReconstructionWorkspace::ReconstructionWorkspace(ReconstructionWorkspace&&) noexcept = default;
ReconstructionWorkspace& ReconstructionWorkspace::operator=(ReconstructionWorkspace&&) noexcept =
    default;

Reconstructor::Reconstructor(const Calibration& calibration,
                             std::span<const PatternSpec> patterns,
                             const ReconstructOptions& options)
    : calibration_(calibration),
      options_(options),
      decoder_(patterns,
               cv::Size(calibration.camera.width, calibration.camera.height),
               cv::Size(calibration.projector.width, calibration.projector.height),
               CheckedDecodeOptions(calibration, options),
               calibration.projector_response) {
  const ScanPlan& plan = decoder_.plan();
  // Φ·extent/(2π·periods): the projector coordinate of the primary axis' absolute phase.
  coordinate_scale_ = static_cast<float>(
      primary_extent() /
      (2.0 * std::numbers::pi * plan.sinusoids[plan.PrimaryAxis().finest_group].periods));
  const ProjectorCoordinate coordinate = decoder_.plan().PrimaryAxis().axis == Axis::kX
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
}

Reconstructor::~Reconstructor() = default;
Reconstructor::Reconstructor(Reconstructor&&) noexcept = default;
Reconstructor& Reconstructor::operator=(Reconstructor&&) noexcept = default;

const Triangulator& Reconstructor::triangulator() const {
  FRINGE_CHECK(triangulator_ != nullptr)
      << "the calibration has a telecentric projector: no pinhole triangulator (range "
         "derivatives and noise predictions are not available for it)";
  return *triangulator_;
}

int Reconstructor::primary_extent() const {
  return Extent(calibration_, decoder_.plan().PrimaryAxis().axis);
}

bool Reconstructor::UsesFusedPath(int bit_depth) const {
  // The majority-vote repair changes pixels anywhere: with it, triangulation runs after the
  // order checks.
  return decoder_.UsesSinglePass(bit_depth) && triangulator_ && !telecentric_ &&
         !options_.decode.repair_fringe_orders;
}

void Reconstructor::Reconstruct(std::span<const cv::Mat> images,
                                Reconstruction* out,
                                const ProgressCallback& progress) const {
  ReconstructionWorkspace workspace;
  Reconstruct(images, &workspace, out, progress);
}

// The driver: the fused path or the staged one, then the point filters.
void Reconstructor::Reconstruct(std::span<const cv::Mat> images,
                                ReconstructionWorkspace* workspace,
                                Reconstruction* out,
                                const ProgressCallback& progress) const {
  FRINGE_CHECK(workspace != nullptr && out != nullptr) << "reconstruct: null workspace or result";
  const auto start = Clock::now();
  Progress bar(progress, "reconstruct", 4);
  ReconstructionWorkspace::Buffers* buffers = workspace->buffers_.get();
  // The images are checked by the decoder; their depth chooses the path.
  const int bit_depth = !images.empty() && images[0].depth() == CV_16U ? 16 : 8;
  out->summary = {};
  if (UsesFusedPath(bit_depth)) {
    ReconstructFused(images, buffers, out, &bar);
  } else {
    decoder_.Decode(images, &out->decoded, Decoder::RowConsumer{}, &bar);
    const auto t = Clock::now();
    TriangulateStage(buffers, out);
    out->summary.times.triangulate_ms = MillisecondsSince(t);
  }
  const DecodeTimes& decode_times = out->decoded.summary.times;
  out->summary.times.phase_ms = decode_times.phase_ms;
  out->summary.times.unwrap_ms = decode_times.unwrap_ms;
  out->summary.times.repair_ms = decode_times.repair_ms;
  bar.Advance();
  const auto f = Clock::now();
  out->summary.points = out->summary.triangulation.points;
  FilterPointsStage(out);
  out->summary.times.filter_ms = MillisecondsSince(f);
  out->summary.times.total_ms = MillisecondsSince(start);
  bar.Advance();
}

long Reconstructor::TriangulateRows(int y0,
                                    int y1,
                                    ReconstructionWorkspace::Buffers* buffers,
                                    Reconstruction* out) const {
  const int cols = calibration_.camera.width;
  // Projector coordinate u = Φ·scale of the primary axis, straight from the phase rows into
  // the triangulation (no full-frame coordinate map).
  const float scale = coordinate_scale_;
  std::vector<float>& coord = buffers->coord_rows.local();
  coord.resize(cols);
  const UnwrappedPhase& absolute = out->decoded.absolute;
  triangulator_->TriangulateRows(y0, y1, [&](int y) {
    const float* phase = absolute.phase[y];
    for (int x = 0; x < cols; ++x) coord[x] = phase[x] * scale;
    return Triangulator::TriangulationRow{
        coord.data(), absolute.valid[y], reinterpret_cast<float*>(out->xyz[y]), out->valid[y]};
  });
  long local = 0;
  for (int y = y0; y < y1; ++y) {
    const uint8_t* v = out->valid[y];
    for (int x = 0; x < cols; ++x) local += v[x];
  }
  return local;
}

// Phase, unwrap and triangulate in the single pass: each block of rows is triangulated as
// soon as it is decoded (while Φ is in cache, and the table streams while the fits compute);
// the fringe-order checks then revise only the pixels they change, which are triangulated
// again.
void Reconstructor::ReconstructFused(std::span<const cv::Mat> images,
                                     ReconstructionWorkspace::Buffers* buffers,
                                     Reconstruction* out,
                                     Progress* progress) const {
  const cv::Size size(calibration_.camera.width, calibration_.camera.height);
  out->xyz.create(size);
  out->valid.create(size);
  std::atomic<long> points{0};
  Decoder::RowConsumer consumer;
  consumer.rows_done = [&](int y0, int y1) { points += TriangulateRows(y0, y1, buffers, out); };
  consumer.revised = &buffers->revised;
  decoder_.Decode(images, &out->decoded, consumer, progress);

  const auto t = Clock::now();
  const float scale = coordinate_scale_;
  const std::vector<int>& revised = buffers->revised;
  std::vector<float>& coords = buffers->revised_coords;
  coords.resize(revised.size());
  const UnwrappedPhase& absolute = out->decoded.absolute;
  long before = 0;
  for (size_t i = 0; i < revised.size(); ++i) {
    const int y = revised[i] / size.width, x = revised[i] % size.width;
    before += out->valid(y, x);
    coords[i] = absolute.valid(y, x) ? absolute.phase(y, x) * scale
                                     : std::numeric_limits<float>::quiet_NaN();
  }
  triangulator_->TriangulatePixels(revised, coords, &out->xyz, &out->valid);
  long after = 0;
  for (const int index : revised) after += out->valid(index / size.width, index % size.width);
  points += after - before;
  out->summary.triangulation = {"fused", points.load(), static_cast<long>(revised.size())};
  out->summary.times.triangulate_ms = MillisecondsSince(t);
}

// Stage triangulate after decoding: the telecentric planes, column + row by least squares
// (both axes decoded), or the primary axis row block by row block.
void Reconstructor::TriangulateStage(ReconstructionWorkspace::Buffers* buffers,
                                     Reconstruction* out) const {
  const ScanPlan& plan = decoder_.plan();
  const AxisPlan& primary = plan.PrimaryAxis();
  const DecodedScan& decoded = out->decoded;
  const cv::Size size(calibration_.camera.width, calibration_.camera.height);
  TriangulationSummary& summary = out->summary.triangulation;
  if (telecentric_) {
    PhaseToProjector(decoded.absolute.phase,
                     Extent(calibration_, primary.axis),
                     decoded.absolute.periods,
                     &buffers->coord);
    telecentric_->Triangulate(buffers->coord, decoded.absolute.valid, &out->xyz, &out->valid);
    summary = {"telecentric", cv::countNonZero(out->valid), 0};
  } else if (options_.decode.all_axes && plan.axes.size() > 1) {
    PhaseToProjector(decoded.absolute.phase,
                     Extent(calibration_, primary.axis),
                     decoded.absolute.periods,
                     &buffers->coord);
    PhaseToProjector(decoded.absolute_secondary.phase,
                     Extent(calibration_, plan.axes[1].axis),
                     decoded.absolute_secondary.periods,
                     &buffers->secondary);
    cv::bitwise_and(decoded.absolute.valid, decoded.absolute_secondary.valid, buffers->both);
    const bool x_first = primary.axis == Axis::kX;
    TriangulateColumnRow(calibration_,
                         x_first ? buffers->coord : buffers->secondary,
                         x_first ? buffers->secondary : buffers->coord,
                         buffers->both,
                         &out->xyz,
                         &out->valid);
    summary = {"column-row", cv::countNonZero(out->valid), 0};
  } else {
    out->xyz.create(size);
    out->valid.create(size);
    std::atomic<long> points{0};
    ParallelForRows(size.height,
                    [&](int y0, int y1) { points += TriangulateRows(y0, y1, buffers, out); });
    summary = {"rows", points.load(), 0};
  }
}

// Stage point filters: the predicted-noise limit, then the gross-outlier budget.
void Reconstructor::FilterPointsStage(Reconstruction* out) const {
  const PointFilterOptions& options = options_.filters;
  PointFilterSummary& summary = out->summary.filters;
  const double noise_sigma = out->decoded.summary.noise_sigma;
  if (options.max_point_sigma_mm > 0.0) {
    // σ_r = |dr/du|·σ_u, σ_u = (extent/periods)·sqrt(2/N)·σ_I/(2π·B) with the measured B.
    const cv::Mat_<float> sigma =
        PredictRangeSigma(*this, out->xyz, out->decoded.modulation, noise_sigma);
    const float max_sigma = static_cast<float>(options.max_point_sigma_mm);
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
    summary.noisy_points = dropped;
    out->summary.points -= dropped;
  }
  if (options.max_gross_fraction > 0.0 && triangulator_ && noise_sigma > 0.0) {
    DropForGrossBudget(out);
  }
}

// The gross-outlier budget (PointFilterOptions::max_gross_fraction). σ_r = |dr/du|·k/B with
// k = (extent/periods)·sqrt(2/N)·σ_I/(2π). |dr/du| depends on the camera ray and the range
// only, not on the surface, so it varies smoothly over the image: its maximum over a 16-pixel
// grid of the points, doubled, bounds it, and only points with B < 6·k·2·max|dr/du|/gross_mm
// can have σ_r > gross_mm/6 (a gross probability erfc(6/√2) = 2e-9 or more). Those few (the
// dim, grazing ones) get their exact σ_r; the riskiest are dropped first while the expected
// gross fraction exceeds the budget.
void Reconstructor::DropForGrossBudget(Reconstruction* out) const {
  const cv::Mat_<float>& modulation = out->decoded.modulation;
  const ScanPlan& plan = decoder_.plan();
  const SinusoidGroup& finest = plan.sinusoids[plan.PrimaryAxis().finest_group];
  const double k = primary_extent() / finest.periods / (2.0 * std::numbers::pi) *
                   std::sqrt(2.0 / static_cast<double>(finest.images.size())) *
                   out->decoded.summary.noise_sigma;
  const double gross = options_.filters.gross_mm;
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
  long kept = out->summary.points;
  size_t next = 0;
  while (next < risky.size() && expected > options_.filters.max_gross_fraction * kept) {
    const int index = risky[next].second;
    out->valid(index / cols, index % cols) = 0;
    out->xyz(index / cols, index % cols) = cv::Vec3f(nan, nan, nan);
    expected -= risky[next].first;
    --kept;
    ++next;
  }
  out->summary.filters.budget_points = static_cast<long>(next);
  out->summary.points -= static_cast<long>(next);
  out->summary.filters.expected_gross = std::max(expected, 0.0);
}

std::string BriefReport(const Reconstruction& r) {
  const DecodeSummary& d = r.decoded.summary;
  const ReconstructionSummary& s = r.summary;
  std::ostringstream out;
  out.precision(4);
  out << "phase: " << (d.single_pass ? "single pass, " : "") << d.bit_depth << "-bit, sigma_I "
      << d.noise_sigma << ", " << s.times.phase_ms << " ms\n";
  for (const std::string& m : d.phase_messages) {
    if (!m.empty()) out << "  " << m << "\n";
  }
  out << "unwrap: " << d.low_confidence_pixels << " low-confidence pixels";
  if (d.spatial_regions > 0) {
    out << ", " << d.decided_regions << " of " << d.spatial_regions << " regions decided by "
        << d.marker_sightings << " marker points";
  }
  out << ", " << s.times.unwrap_ms << " ms\n";
  out << "order checks: " << d.order_outliers << " outliers dropped, " << d.grown_pixels
      << " grown, " << d.repair.pixels_changed << " repaired, " << s.times.repair_ms << " ms\n";
  out << "triangulate (" << s.triangulation.path << "): " << s.triangulation.points << " points";
  if (s.triangulation.revised_pixels > 0) {
    out << ", " << s.triangulation.revised_pixels << " revised";
  }
  out << ", " << s.times.triangulate_ms << " ms\n";
  out << "point filters: " << s.filters.noisy_points << " noisy, " << s.filters.budget_points
      << " for the gross budget (" << s.filters.expected_gross << " expected gross), "
      << s.times.filter_ms << " ms\n";
  out << "points: " << s.points << " in " << s.times.total_ms << " ms";
  return out.str();
}

Reconstruction ReconstructScan(const Scan& scan,
                               const ReconstructOptions& options,
                               const ProgressCallback& progress) {
  std::vector<PatternSpec> patterns;
  patterns.reserve(scan.manifest.images.size());
  for (const ScanImage& image : scan.manifest.images) patterns.push_back(image.pattern);
  ReconstructOptions scan_options = options;
  if (scan_options.decode.significant_bits == 0) {
    scan_options.decode.significant_bits = scan.significant_bits;
  }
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
