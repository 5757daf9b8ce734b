// Shading a pattern from a traced scene (ShadePattern): the projector's emission (analytic or
// on its pixel grid), the light each camera sample receives, and the sensor (noise,
// saturation, response, quantization) of simulator_internal.h.
#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/sim/simulator.h"
#include "fringe/sim/simulator_internal.h"

#include <algorithm>
#include <cmath>

namespace fringe {
namespace {

using namespace sim_internal;

// The light of a projector pixel showing pattern value `value`: the value quantized to
// the projector image's bits, then black + (1 − black)·q^gamma.
struct Emitter {
  double levels, gamma, black_level;

  Emitter(const ProjectorOptions& options, double black)
      : levels(options.pattern_bits == 16 ? 65535.0 : 255.0),
        gamma(options.gamma),
        black_level(black) {}

  float operator()(double value) const {
    const double q = std::nearbyint(std::clamp(value, 0.0, 1.0) * levels) / levels;
    const double r = gamma == 1.0 ? q : std::pow(q, gamma);
    return static_cast<float>(black_level + (1.0 - black_level) * r);
  }
};

// The emission image, or for patterns along one axis the first `width` × `height` of it (one
// row or column), of a projector of full_width × full_height pixels.
cv::Mat_<float> ProjectorEmission(const PatternSpec& pattern,
                                  const ProjectorOptions& options,
                                  double black_level,
                                  int width,
                                  int height,
                                  int full_width,
                                  int full_height) {
  const Emitter emit(options, black_level);
  cv::Mat_<float> out(height, width);
  ParallelForRows(height, [&](int r0, int r1) {
    for (int v = r0; v < r1; ++v) {
      for (int u = 0; u < width; ++u) {
        out(v, u) = emit(PatternValue(pattern, u, v, full_width, full_height));
      }
    }
  });
  return out;
}

}  // namespace

cv::Mat_<float> ProjectorEmission(const PatternSpec& pattern,
                                  const ProjectorOptions& options,
                                  double black_level,
                                  int width,
                                  int height) {
  std::string why;
  FRINGE_CHECK(pattern.IsValid(&why)) << "pattern: " << why;
  FRINGE_CHECK(width > 0 && height > 0) << "projector size " << width << "x" << height;
  const Emitter emit(options, black_level);
  cv::Mat_<float> out(height, width);
  // Every kind but a future 2D one varies along its axis only: render one line.
  const bool one_d = pattern.kind == PatternKind::kSinusoid || pattern.kind == PatternKind::kGray ||
                     pattern.kind == PatternKind::kFlat || pattern.kind == PatternKind::kMarker;
  if (one_d && pattern.axis == Axis::kX) {
    for (int u = 0; u < width; ++u) out(0, u) = emit(PatternValue(pattern, u, 0.0, width, height));
    for (int v = 1; v < height; ++v) out.row(0).copyTo(out.row(v));
  } else if (one_d) {
    for (int v = 0; v < height; ++v) {
      out.row(v).setTo(emit(PatternValue(pattern, 0.0, v, width, height)));
    }
  } else {
    ParallelForRows(height, [&](int r0, int r1) {
      for (int v = r0; v < r1; ++v) {
        for (int u = 0; u < width; ++u)
          out(v, u) = emit(PatternValue(pattern, u, v, width, height));
      }
    });
  }
  return out;
}

namespace {

// The sensor of one image row: expected linear DN → output DN (noise, saturation, response,
// rounding). Called for x = 0, 1, 2, ... in order: pixels 2j and 2j + 1 share the Gaussian pair
// drawn at the even one.
struct RowSensor {
  const SensorModel& sensor;
  double sigma;
  uint64_t key;
  double g[2] = {0.0, 0.0};

  RowSensor(const SensorModel& model, double noise_sigma, uint64_t row_key)
      : sensor(model), sigma(noise_sigma), key(row_key) {}

  double operator()(double value, int x) {
    const double max_dn = sensor.max_dn;
    if (!sensor.physical) {
      if (sigma > 0.0 && (x & 1) == 0) {
        PolarGaussianPair(key, static_cast<uint64_t>(x / 2), &g[0], &g[1]);
      }
      value += sigma * g[x & 1];
    } else {
      // Electrons: Poisson(λ) clipped at the full well, plus read noise, back to DN with K.
      // From λ = 30 on, shot + read noise are one normal N(λ, λ + σ_read²) (the normal
      // approximation of the Poisson law; its skewness 1/√λ < 0.2 does not change the mean or
      // the variance), clipped at the full well; below, exact Poisson by inversion.
      if ((x & 1) == 0) PolarGaussianPair(key, static_cast<uint64_t>(x / 2), &g[0], &g[1]);
      const double lambda = std::max(value, 0.0) / sensor.k;
      double electrons;
      if (lambda < 30.0) {
        electrons = std::min(
            PoissonSmall(lambda, Uniform(Mix64(key ^ (static_cast<uint64_t>(x) * kGolden + 1)))),
            sensor.full_well);
        electrons += sensor.read_e * g[x & 1];
      } else {
        electrons = lambda + std::sqrt(lambda + sensor.read_e * sensor.read_e) * g[x & 1];
        electrons = std::min(electrons, sensor.full_well);
      }
      value = sensor.k * electrons;
    }
    if (sensor.response_gamma != 1.0) {
      value = max_dn * std::pow(std::clamp(value, 0.0, max_dn) / max_dn, sensor.response_gamma);
    }
    value = std::nearbyint(value);
    return std::clamp(value, 0.0, max_dn);
  }
};

// Where the scattering path puts one pattern's light (kScatter): instead of sensing it,
// `linear` (H×W, DN) receives the pixel's light less the part that leaves elsewhere, f·diffuse,
// and channel `channel` of `mass` ([pixel][channels]) the diffuse light times the pixel's
// area, the source term of the kernel (0 off the scattering objects).
struct ScatterTarget {
  cv::Mat_<double>* linear = nullptr;
  float* mass = nullptr;
  int channels = 0;
  int channel = 0;
};

template <typename T, bool kScatter>
void ShadeRows(const TracedScene& traced,
               const PatternSpec& pattern,
               const cv::Mat_<float>& emission,
               int image_index,
               int row_begin,
               int row_end,
               cv::Mat* image,
               const ScatterTarget& scatter) {
  const int width = traced.ambient_dn.cols;
  const SensorModel sensor(traced.sensor);
  const double sigma = traced.noise_sigma_dn;
  const double black = traced.black_level;
  const double white_fraction = 1.0 - black;
  const int wp = traced.projector_width, hp = traced.projector_height;
  const int spp = traced.samples_per_pixel;
  const bool grid = !traced.sample_taps.empty();
  const bool one_d = pattern.kind == PatternKind::kSinusoid || pattern.kind == PatternKind::kGray ||
                     pattern.kind == PatternKind::kMarker;
  const bool along_x =
      grid && (pattern.kind == PatternKind::kFlat || (one_d && pattern.axis == Axis::kX));
  const bool along_y = grid && !along_x && one_d;
  const float* erow = grid ? emission.ptr<float>(0) : nullptr;
  const double gamma = traced.projector.gamma;
  // along_y: the emission is one continuous H×1 column.
  const float* ecol = along_y ? emission.ptr<float>(0) : nullptr;
  const TracedSubsurface& subsurface = traced.subsurface;
  for (int y = row_begin; y < row_end; ++y) {
    const float* ambient = traced.ambient_dn.ptr<float>(y);
    const float* white = traced.sample_white.data() + static_cast<size_t>(y) * width * spp;
    const float* diffuse_white =
        kScatter ? subsurface.sample_diffuse.data() + static_cast<size_t>(y) * width * spp
                 : nullptr;
    T* out = kScatter ? nullptr : image->ptr<T>(y);
    RowSensor sense(sensor, sigma, RowKey(traced.seed, image_index, y));
    for (int x = 0; x < width; ++x) {
      double value = ambient[x];
      double diffuse = 0.0;  // kScatter: the part of `value` that enters the surface
      if (grid) {
        const ProjectorTaps* taps =
            traced.sample_taps.data() + (static_cast<size_t>(y) * width + x) * spp;
        for (int s = 0; s < spp; ++s) {
          const float w = white[x * spp + s];
          if (w == 0.0f) continue;
          const ProjectorTaps& t = taps[s];
          double acc = 0.0;
          if (along_x) {
            float a = 0.0f;
            const float* e = erow + t.u0;
            for (int i = 0; i < t.nu; ++i) a += t.wu[i] * e[i];
            acc = a * t.sum_v;
          } else if (along_y) {
            float b = 0.0f;
            const float* e = ecol + t.v0;
            for (int j = 0; j < t.nv; ++j) b += t.wv[j] * e[j];
            acc = b * t.sum_u;
          } else {
            for (int j = 0; j < t.nv; ++j) {
              const float* er = emission.ptr<float>(t.v0 + j);
              double a = 0.0;
              for (int i = 0; i < t.nu; ++i) a += t.wu[i] * er[t.u0 + i];
              acc += t.wv[j] * a;
            }
          }
          value += w * acc;
          if constexpr (kScatter) diffuse += diffuse_white[x * spp + s] * acc;
        }
      } else {
        const cv::Vec2d* uv = traced.sample_uv.data() + (static_cast<size_t>(y) * width + x) * spp;
        for (int s = 0; s < spp; ++s) {
          const float w = white[x * spp + s];
          if (w > 0.0f) {
            double p = PatternValue(pattern, uv[s][0], uv[s][1], wp, hp);
            if (gamma != 1.0) p = std::pow(p, gamma);
            if constexpr (kScatter) {
              const double e = black + white_fraction * p;
              value += w * e;
              diffuse += diffuse_white[x * spp + s] * e;
            } else {
              value += w * (black + white_fraction * p);
            }
          }
        }
      }
      if constexpr (kScatter) {
        const int object = subsurface.object(y, x);
        const size_t pixel = static_cast<size_t>(y) * width + x;
        if (object >= 0) {
          (*scatter.linear)(y, x) = value - subsurface.fraction[object] * diffuse;
          scatter.mass[pixel * scatter.channels + scatter.channel] =
              static_cast<float>(subsurface.area_mm2(y, x) * diffuse);
        } else {
          (*scatter.linear)(y, x) = value;
        }
      } else {
        out[x] = static_cast<T>(sense(value, x));
      }
    }
  }
}

// The sensor over rows of a linear image (the scattering path's last step).
template <typename T>
void SenseRows(const TracedScene& traced,
               const cv::Mat_<double>& linear,
               int image_index,
               int row_begin,
               int row_end,
               cv::Mat* image) {
  const SensorModel sensor(traced.sensor);
  for (int y = row_begin; y < row_end; ++y) {
    const double* in = linear.ptr<double>(y);
    T* out = image->ptr<T>(y);
    RowSensor sense(sensor, traced.noise_sigma_dn, RowKey(traced.seed, image_index, y));
    for (int x = 0; x < linear.cols; ++x) out[x] = static_cast<T>(sense(in[x], x));
  }
}

// The projector emission ShadeRows reads: the pixel-grid model's image (one line of it for
// patterns along one axis); empty for analytic sampling.
cv::Mat_<float> EmissionFor(const TracedScene& traced, const PatternSpec& pattern) {
  cv::Mat_<float> emission;
  if (!traced.sample_taps.empty()) {
    // Patterns that vary along one axis need one line of the emission image only.
    const bool one_d = pattern.kind == PatternKind::kSinusoid ||
                       pattern.kind == PatternKind::kGray || pattern.kind == PatternKind::kMarker ||
                       pattern.kind == PatternKind::kFlat;
    const bool along_y = one_d && pattern.kind != PatternKind::kFlat && pattern.axis == Axis::kY;
    emission = ProjectorEmission(pattern,
                                 traced.projector,
                                 traced.black_level,
                                 one_d && !along_y ? traced.projector_width : 1,
                                 !one_d || along_y ? traced.projector_height : 1,
                                 traced.projector_width,
                                 traced.projector_height);
  }
  return emission;
}

int ImageType(const TracedScene& traced) { return traced.bit_depth == 8 ? CV_8UC1 : CV_16UC1; }

// The scattering path: the patterns' light in batches of up to kMaxBatch, the kernel once per
// batch (simulator_subsurface.cc), then the sensor.
void ShadeScattering(const TracedScene& traced,
                     std::span<const PatternSpec> patterns,
                     int first_index,
                     std::span<cv::Mat> images,
                     Progress* progress) {
  constexpr int kMaxBatch = kSubsurfaceChannels - 1;  // one channel holds the area
  constexpr int channels = kSubsurfaceChannels;
  const int height = traced.ambient_dn.rows, width = traced.ambient_dn.cols;
  const size_t pixels = static_cast<size_t>(width) * height;
  const int type = ImageType(traced);
  const TracedSubsurface& subsurface = traced.subsurface;
  std::vector<cv::Mat_<double>> linear(std::min<size_t>(patterns.size(), kMaxBatch));
  std::vector<float> mass;
  for (size_t begin = 0; begin < patterns.size(); begin += kMaxBatch) {
    const int count = static_cast<int>(std::min<size_t>(kMaxBatch, patterns.size() - begin));
    mass.assign(pixels * channels, 0.0f);
    ParallelForRows(height, [&](int r0, int r1) {
      for (int y = r0; y < r1; ++y) {
        for (int x = 0; x < width; ++x) {
          mass[(static_cast<size_t>(y) * width + x) * channels + channels - 1] =
              subsurface.object(y, x) >= 0 ? subsurface.area_mm2(y, x) : 0.0f;
        }
      }
    });
    for (int k = 0; k < count; ++k) {
      const PatternSpec& pattern = patterns[begin + k];
      const cv::Mat_<float> emission = EmissionFor(traced, pattern);
      linear[k].create(height, width);
      const ScatterTarget target{&linear[k], mass.data(), channels, k};
      ParallelForRows(height, [&](int r0, int r1) {
        // The image type does not matter here (nothing is sensed).
        ShadeRows<uint8_t, true>(traced, pattern, emission, 0, r0, r1, nullptr, target);
      });
    }
    ScatterSubsurface(subsurface, mass.data(), std::span(linear.data(), count));
    for (int k = 0; k < count; ++k) {
      const int index = first_index + static_cast<int>(begin) + k;
      cv::Mat& image = images[begin + k];
      image.create(height, width, type);
      ParallelForRows(height, [&](int r0, int r1) {
        if (type == CV_8UC1) {
          SenseRows<uint8_t>(traced, linear[k], index, r0, r1, &image);
        } else {
          SenseRows<uint16_t>(traced, linear[k], index, r0, r1, &image);
        }
      });
      if (progress != nullptr) progress->Advance();
    }
  }
}

}  // namespace

void ShadePattern(const TracedScene& traced,
                  const PatternSpec& pattern,
                  int image_index,
                  cv::Mat* image) {
  std::string why;
  FRINGE_CHECK(pattern.IsValid(&why)) << "pattern " << image_index << ": " << why;
  FRINGE_CHECK_GE(image_index, 0) << "image index";
  FRINGE_CHECK(image != nullptr) << "output image";
  if (traced.subsurface.active) {
    ShadeScattering(traced, std::span(&pattern, 1), image_index, std::span(image, 1), nullptr);
    return;
  }
  const int type = ImageType(traced);
  image->create(traced.ambient_dn.rows, traced.ambient_dn.cols, type);
  const cv::Mat_<float> emission = EmissionFor(traced, pattern);
  ParallelForRows(traced.ambient_dn.rows, [&](int row_begin, int row_end) {
    if (type == CV_8UC1) {
      ShadeRows<uint8_t, false>(
          traced, pattern, emission, image_index, row_begin, row_end, image, ScatterTarget{});
    } else {
      ShadeRows<uint16_t, false>(
          traced, pattern, emission, image_index, row_begin, row_end, image, ScatterTarget{});
    }
  });
}

void ShadePatterns(const TracedScene& traced,
                   std::span<const PatternSpec> patterns,
                   int first_index,
                   std::vector<cv::Mat>* images,
                   const ProgressCallback& progress) {
  std::string why;
  FRINGE_CHECK_GE(first_index, 0) << "image index";
  FRINGE_CHECK(images != nullptr) << "output images";
  for (size_t k = 0; k < patterns.size(); ++k) {
    FRINGE_CHECK(patterns[k].IsValid(&why)) << "pattern " << first_index + k << ": " << why;
  }
  images->resize(patterns.size());
  Progress render_progress(progress, "simulate: render", static_cast<long>(patterns.size()));
  if (traced.subsurface.active) {
    ShadeScattering(traced, patterns, first_index, *images, &render_progress);
    return;
  }
  for (size_t k = 0; k < patterns.size(); ++k) {
    ShadePattern(traced, patterns[k], first_index + static_cast<int>(k), &(*images)[k]);
    render_progress.Advance();
  }
}

}  // namespace fringe
