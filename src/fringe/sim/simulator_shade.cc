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

template <typename T>
void ShadeRows(const TracedScene& traced,
               const PatternSpec& pattern,
               const cv::Mat_<float>& emission,
               int image_index,
               int row_begin,
               int row_end,
               cv::Mat* image) {
  const int width = traced.ambient_dn.cols;
  const SensorModel sensor(traced.sensor);
  const double max_dn = sensor.max_dn;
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
  for (int y = row_begin; y < row_end; ++y) {
    const float* ambient = traced.ambient_dn.ptr<float>(y);
    const float* white = traced.sample_white.data() + static_cast<size_t>(y) * width * spp;
    T* out = image->ptr<T>(y);
    const uint64_t key = RowKey(traced.seed, image_index, y);
    double g[2] = {0.0, 0.0};
    for (int x = 0; x < width; ++x) {
      double value = ambient[x];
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
        }
      } else {
        const cv::Vec2d* uv = traced.sample_uv.data() + (static_cast<size_t>(y) * width + x) * spp;
        for (int s = 0; s < spp; ++s) {
          const float w = white[x * spp + s];
          if (w > 0.0f) {
            double p = PatternValue(pattern, uv[s][0], uv[s][1], wp, hp);
            if (gamma != 1.0) p = std::pow(p, gamma);
            value += w * (black + white_fraction * p);
          }
        }
      }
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
      value = std::clamp(value, 0.0, max_dn);
      out[x] = static_cast<T>(value);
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
  const int type = traced.bit_depth == 8 ? CV_8UC1 : CV_16UC1;
  image->create(traced.ambient_dn.rows, traced.ambient_dn.cols, type);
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
  ParallelForRows(traced.ambient_dn.rows, [&](int row_begin, int row_end) {
    if (type == CV_8UC1) {
      ShadeRows<uint8_t>(traced, pattern, emission, image_index, row_begin, row_end, image);
    } else {
      ShadeRows<uint16_t>(traced, pattern, emission, image_index, row_begin, row_end, image);
    }
  });
}

}  // namespace fringe
