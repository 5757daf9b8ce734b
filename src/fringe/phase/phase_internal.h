// Helpers shared by the phase methods (not installed API).
#pragma once

#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/phase/fast_atan2.h"
#include "fringe/phase/phase_shift.h"

#include <opencv2/core.hpp>

#include <cfloat>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <span>
#include <string>

namespace fringe::phase_internal {

/// Throws InvalidArgumentError "<who>: ..." unless `frames` holds `count` (or >= min_count when
/// count < 0) non-empty 2-D images of one size, all CV_8UC1, CV_16UC1 or CV_32FC1.
inline void CheckFrames(const std::string& who,
                        std::span<const cv::Mat> frames,
                        int count,
                        int min_count = 1) {
  const int n = static_cast<int>(frames.size());
  if (count >= 0 && n != count) {
    FRINGE_THROW(InvalidArgumentError) << who << ": " << n << " frames, expected " << count;
  }
  if (count < 0 && n < min_count) {
    FRINGE_THROW(InvalidArgumentError)
        << who << ": " << n << " frames, expected at least " << min_count;
  }
  for (int k = 0; k < n; ++k) {
    const cv::Mat& f = frames[k];
    if (f.empty() || f.dims != 2) {
      FRINGE_THROW(InvalidArgumentError) << who << ": frame " << k << ": empty or not 2-D";
    }
    if (f.type() != CV_8UC1 && f.type() != CV_16UC1 && f.type() != CV_32FC1) {
      FRINGE_THROW(InvalidArgumentError)
          << who << ": frame " << k << ": type " << cv::typeToString(f.type())
          << ", expected CV_8UC1, CV_16UC1 or CV_32FC1";
    }
    if (f.type() != frames[0].type()) {
      FRINGE_THROW(InvalidArgumentError)
          << who << ": frame " << k << ": type " << cv::typeToString(f.type()) << ", expected "
          << cv::typeToString(frames[0].type()) << " like frame 0";
    }
    if (f.size() != frames[0].size()) {
      FRINGE_THROW(InvalidArgumentError)
          << who << ": frame " << k << ": size " << f.cols << "x" << f.rows << ", expected "
          << frames[0].cols << "x" << frames[0].rows << " like frame 0";
    }
  }
}

inline void CheckOptions(const std::string& who, const PhaseShiftOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) {
    FRINGE_THROW(InvalidArgumentError) << who << ": options: " << why;
  }
}

/// Saturation ceiling in input units for frames of `type`, or 0 when off (the rule of
/// PhaseShiftOptions::saturation_level).
inline double SaturationLevel(int type, double option_level) {
  const int depth = CV_MAT_DEPTH(type);
  const double depth_max = depth == CV_8U ? 255.0 : depth == CV_16U ? 65535.0 : 0.0;
  double level = option_level < 0.0 ? depth_max : option_level;
  if (depth != CV_32F) level = std::ceil(level);
  if (depth != CV_32F && level > depth_max) level = 0.0;  // unreachable: off
  return level;
}

/// Creates phase and valid, and modulation/offset/samples as the options ask (releases the
/// others).
inline void AllocateOutputs(cv::Size size, const PhaseShiftOptions& options, WrappedPhase* out) {
  out->phase.create(size);
  out->valid.create(size);
  auto create_or_release = [&](bool wanted, auto* mat) {
    if (wanted) {
      mat->create(size);
    } else {
      mat->release();
    }
  };
  create_or_release(options.output_modulation, &out->modulation);
  create_or_release(options.output_offset, &out->offset);
  create_or_release(options.output_samples, &out->samples);
}

/// Pixels per block of the row kernels (their float buffers stay in L1).
inline constexpr int kBlock = 256;

/// The common end of the per-pixel kernels over one block: from a = B cos Φ and b = B sin Φ,
/// phase = FastAtan2(b, a) where valid (B > min_modulation, finite, top < level) else NaN,
/// modulation = B, valid 0/1. Out of line so that it vectorises.
[[gnu::noinline]] inline void FinishBlock(int len,
                                          const float* __restrict a,
                                          const float* __restrict b,
                                          const float* __restrict top,
                                          float min_modulation,
                                          float level,
                                          float* __restrict phase,
                                          float* __restrict modulation,
                                          uint8_t* __restrict valid) {
  constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
  for (int i = 0; i < len; ++i) {
    const float modulus = std::sqrt(a[i] * a[i] + b[i] * b[i]);
    const float phi = FastAtan2(b[i], a[i]);
    const bool ok = (modulus > min_modulation) & (modulus <= FLT_MAX) & (top[i] < level);
    phase[i] = ok ? phi : kNan;
    modulation[i] = modulus;
    valid[i] = ok;
  }
}

using fringe::WrapAngle;  // core/angles.h

/// Calls `f(T{})` with T the pixel type of `depth` (CV_8U: uint8_t, CV_16U: uint16_t, else
/// float): one place for the per-depth dispatch of the row kernels.
template <typename F>
void DispatchDepth(int depth, F&& f) {
  switch (depth) {
    case CV_8U:
      f(uint8_t{});
      break;
    case CV_16U:
      f(uint16_t{});
      break;
    default:
      f(float{});
      break;
  }
}

}  // namespace fringe::phase_internal
