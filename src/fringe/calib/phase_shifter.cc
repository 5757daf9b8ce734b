#include "fringe/calib/phase_shifter.h"

#include "fringe/core/error.h"
#include "fringe/phase/phase_shift.h"

#include <Eigen/Dense>

#include <cmath>
#include <complex>

namespace fringe {

bool PhaseShiftEstimationOptions::IsValid(std::string* why) const {
  if (max_iterations < 1) return Fail(why, "max_iterations: must be >= 1");
  if (!(tolerance_rad > 0)) return Fail(why, "tolerance_rad: must be > 0");
  if (!(min_modulation >= 0)) return Fail(why, "min_modulation: must be >= 0");
  if (!(max_phase_concentration > 0 && max_phase_concentration < 1)) {
    return Fail(why, "max_phase_concentration: must be in (0, 1)");
  }
  return true;
}

PhaseShiftEstimate EstimatePhaseShifts(std::span<const cv::Mat> frames,
                                       std::span<const double> initial_shifts,
                                       const cv::Mat_<uint8_t>& mask,
                                       const PhaseShiftEstimationOptions& options) {
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "phase shift estimation options: " << why;
  FRINGE_CHECK_GE(frames.size(), 3u) << "phase shift estimation: frames";
  FRINGE_CHECK_EQ(frames.size(), initial_shifts.size()) << "phase shift estimation: shifts";
  FRINGE_CHECK(mask.empty() || mask.size() == frames[0].size())
      << "phase shift estimation: mask size differs from the frames";
  const int n = static_cast<int>(frames.size());
  std::vector<cv::Mat_<float>> f(n);
  for (int k = 0; k < n; ++k) frames[k].convertTo(f[k], CV_32F);
  PhaseShiftEstimate out;
  out.shifts.assign(initial_shifts.begin(), initial_shifts.end());
  PhaseShiftOptions phase_options;
  phase_options.min_modulation = options.min_modulation;
  phase_options.saturation_level = 0.0f;
  phase_options.min_reciprocal_condition = 1e-4;
  for (int iter = 0; iter < options.max_iterations; ++iter) {
    out.iterations = iter + 1;
    const WrappedPhase wp = ComputeWrappedPhase(frames, out.shifts, phase_options);
    // Per-frame normal equations of I_k = a + b cos φ + c sin φ.
    std::vector<Eigen::Matrix3d> ata(n, Eigen::Matrix3d::Zero());
    std::vector<Eigen::Vector3d> atb(n, Eigen::Vector3d::Zero());
    std::complex<double> resultant = 0;
    long pixels = 0;
    for (int y = 0; y < wp.phase.rows; ++y) {
      const float* ph = wp.phase[y];
      const uint8_t* ok = wp.valid[y];
      const uint8_t* m = mask.empty() ? nullptr : mask[y];
      for (int x = 0; x < wp.phase.cols; ++x) {
        if (!ok[x] || (m != nullptr && !m[x])) continue;
        const double c = std::cos(ph[x]);
        const double s = std::sin(ph[x]);
        const Eigen::Vector3d row(1.0, c, s);
        const Eigen::Matrix3d rr = row * row.transpose();
        resultant += std::complex<double>(c, s);
        ++pixels;
        for (int k = 0; k < n; ++k) {
          ata[k] += rr;
          atb[k] += row * f[k](y, x);
        }
      }
    }
    out.pixels = pixels;
    if (pixels < 16 || std::abs(resultant) / pixels > options.max_phase_concentration) {
      out.converged = false;
      out.message = pixels < 16 ? "too few modulated pixels"
                                : "phase not spread over the region (too few fringes)";
      for (double& s : out.shifts) s = NAN;
      return out;
    }
    std::vector<double> next(n);
    std::vector<Eigen::Vector3d> coef(n);
    for (int k = 0; k < n; ++k) {
      coef[k] = ata[k].ldlt().solve(atb[k]);
      next[k] = std::atan2(-coef[k](2), coef[k](1));
    }
    // Refer to frame 0 and unwrap each shift next to its previous value.
    const double offset = next[0] - initial_shifts[0];
    double change = 0;
    for (int k = 0; k < n; ++k) {
      double s = next[k] - offset;
      s += 2 * M_PI * std::round((out.shifts[k] - s) / (2 * M_PI));
      change = std::max(change, std::abs(s - out.shifts[k]));
      out.shifts[k] = s;
    }
    // Residual of the per-frame model (cheap enough to do every iteration).
    double sse = 0;
    for (int k = 0; k < n; ++k) {
      const double e = atb[k].dot(coef[k]);  // sum(I·model) at the optimum
      double ii = 0;
      for (int y = 0; y < wp.phase.rows; ++y) {
        const uint8_t* ok = wp.valid[y];
        const uint8_t* m = mask.empty() ? nullptr : mask[y];
        const float* row = f[k][y];
        for (int x = 0; x < wp.phase.cols; ++x) {
          if (ok[x] && (m == nullptr || m[x])) ii += static_cast<double>(row[x]) * row[x];
        }
      }
      sse += std::max(0.0, ii - e);
    }
    out.rms_residual = std::sqrt(sse / (static_cast<double>(pixels) * n));
    if (change < options.tolerance_rad) {
      out.converged = true;
      break;
    }
  }
  if (!out.converged) out.message = "iteration cap reached";
  return out;
}

}  // namespace fringe
