// Weighted least squares [wls], Ghiglia & Romero (1994): minimises Σ w (∇ψ - wrap(∇φ))² by
// preconditioned conjugate gradients (`max_iterations`, `tolerance`) with the unweighted DCT
// (Neumann) Poisson solver as the preconditioner; edge weight = min of the two pixels' squared
// normalised quality (0 across the mask). The smooth solution is then made congruent to φ.
// One implementation.
#include "fringe/unwrap/spatial/common_internal.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

namespace fringe::spatial_internal {
namespace {

// Ghiglia & Romero 1994: weighted least squares by PCG, DCT Poisson preconditioner.
void SolveLeastSquares(const Prepared& p,
                       const cv::Mat& quality,
                       const SpatialUnwrapOptions& options,
                       cv::Mat_<float>* psi,
                       SpatialUnwrapResult* result) {
  const int rows = p.phi.rows, cols = p.phi.cols;
  // cv::dct handles even sizes only: pad with zero-weight pixels.
  const int pr = rows + (rows & 1), pc = cols + (cols & 1);
  cv::Mat_<float> w(pr, pc, 0.0f);
  if (quality.empty()) {
    for (int y = 0; y < rows; ++y)
      for (int x = 0; x < cols; ++x) w(y, x) = p.mask(y, x) ? 1.0f : 0.0f;
  } else {
    // Normalised by the 99th percentile of the valid pixels' quality, clamped to [0, 1].
    std::vector<float> q;
    for (int y = 0; y < rows; ++y)
      for (int x = 0; x < cols; ++x)
        if (p.mask(y, x) && std::isfinite(quality.at<float>(y, x)))
          q.push_back(quality.at<float>(y, x));
    float scale = 1.0f;
    if (!q.empty()) {
      auto it = q.begin() + static_cast<long>(0.99 * (q.size() - 1));
      std::nth_element(q.begin(), it, q.end());
      scale = *it > 0.0f ? 1.0f / *it : 1.0f;
    }
    for (int y = 0; y < rows; ++y) {
      for (int x = 0; x < cols; ++x) {
        const float v = quality.at<float>(y, x);
        w(y, x) = p.mask(y, x) && std::isfinite(v) ? std::clamp(v * scale, 0.0f, 1.0f) : 0.0f;
      }
    }
  }
  // Edge weights (min of the squared pixel weights) and wrapped gradients.
  cv::Mat_<float> wx(pr, pc, 0.0f), wy(pr, pc, 0.0f), gx(pr, pc, 0.0f), gy(pr, pc, 0.0f);
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      if (x + 1 < cols) {
        wx(y, x) = std::min(w(y, x) * w(y, x), w(y, x + 1) * w(y, x + 1));
        gx(y, x) = WrapAngleFast(p.phi(y, x + 1) - p.phi(y, x));
      }
      if (y + 1 < rows) {
        wy(y, x) = std::min(w(y, x) * w(y, x), w(y + 1, x) * w(y + 1, x));
        gy(y, x) = WrapAngleFast(p.phi(y + 1, x) - p.phi(y, x));
      }
    }
  }
  // A(v) = -div(w ∇v) (positive semi-definite); b = -div(w g).
  auto apply = [&](const cv::Mat_<float>& v, cv::Mat_<float>* out) {
    ParallelForRows(pr, [&](int y0, int y1) {
      for (int y = y0; y < y1; ++y) {
        for (int x = 0; x < pc; ++x) {
          const float c = v(y, x);
          float s = 0.0f;
          if (x + 1 < pc) s += wx(y, x) * (v(y, x + 1) - c);
          if (x > 0) s -= wx(y, x - 1) * (c - v(y, x - 1));
          if (y + 1 < pr) s += wy(y, x) * (v(y + 1, x) - c);
          if (y > 0) s -= wy(y - 1, x) * (c - v(y - 1, x));
          (*out)(y, x) = -s;
        }
      }
    });
  };
  cv::Mat_<float> b(pr, pc);
  for (int y = 0; y < pr; ++y) {
    for (int x = 0; x < pc; ++x) {
      float s = wx(y, x) * gx(y, x) + wy(y, x) * gy(y, x);
      if (x > 0) s -= wx(y, x - 1) * gx(y, x - 1);
      if (y > 0) s -= wy(y - 1, x) * gy(y - 1, x);
      b(y, x) = -s;
    }
  }
  // Preconditioner: the unweighted Neumann Laplacian, diagonal in the DCT-II basis with
  // eigenvalues 4 - 2cos(πi/H) - 2cos(πj/W).
  cv::Mat_<float> inv_eigen(pr, pc);
  for (int i = 0; i < pr; ++i) {
    for (int j = 0; j < pc; ++j) {
      const double e = 4.0 - 2.0 * std::cos(std::numbers::pi * i / pr) -
                       2.0 * std::cos(std::numbers::pi * j / pc);
      inv_eigen(i, j) = (i == 0 && j == 0) ? 0.0f : static_cast<float>(1.0 / e);
    }
  }
  cv::Mat_<float> spectrum;
  auto precondition = [&](const cv::Mat_<float>& r, cv::Mat_<float>* z) {
    cv::dct(r, spectrum);
    cv::multiply(spectrum, inv_eigen, spectrum);
    cv::dct(spectrum, *z, cv::DCT_INVERSE);
  };
  cv::Mat_<float> x(pr, pc, 0.0f), r = b.clone(), z(pr, pc), d(pr, pc), ad(pr, pc);
  const double r0 = cv::norm(r);
  result->iterations = 0;
  result->relative_residual = 0.0;
  if (r0 > 0.0) {
    double rho_prev = 0.0;
    for (int k = 0; k < options.max_iterations; ++k) {
      precondition(r, &z);
      const double rho = r.dot(z);
      if (k == 0) {
        z.copyTo(d);
      } else {
        cv::scaleAdd(d, rho / rho_prev, z, d);  // d = z + β d
      }
      rho_prev = rho;
      apply(d, &ad);
      const double dad = d.dot(ad);
      if (!(dad > 0.0)) break;
      const double alpha = rho / dad;
      cv::scaleAdd(d, alpha, x, x);
      cv::scaleAdd(ad, -alpha, r, r);
      result->iterations = k + 1;
      result->relative_residual = cv::norm(r) / r0;
      if (result->relative_residual <= options.tolerance) break;
    }
  }
  // Congruence: the order nearest the smooth least-squares solution.
  for (int y = 0; y < rows; ++y) {
    for (int xx = 0; xx < cols; ++xx) {
      if (!p.mask(y, xx)) continue;
      const float phi = p.phi(y, xx);
      (*psi)(y, xx) = phi + kTwoPiF * std::nearbyint((x(y, xx) - phi) * kInvTwoPiF);
    }
  }
}

SpatialUnwrapResult UnwrapLeastSquares(const cv::Mat& wrapped,
                                       const cv::Mat& valid,
                                       const cv::Mat& quality,
                                       const SpatialUnwrapOptions& options) {
  SpatialUnwrapResult result;
  const Prepared p = PrepareRegions(wrapped, valid, options, &result);
  SolveLeastSquares(p, quality, options, &result.phase, &result);
  result.valid = p.mask;
  return result;
}

}  // namespace

constinit const SpatialMethodRow kLeastSquaresMethod = {
    {SpatialMethod::kWeightedLeastSquares,
     "wls",
     "weighted least squares (Ghiglia & Romero 1994): PCG with a DCT Poisson preconditioner, then "
     "made congruent",
     "max_iterations, tolerance, min_region_pixels, count_residues",
     /*uses_quality=*/true,
     &CheckedEntry<SpatialMethod::kWeightedLeastSquares, &UnwrapLeastSquares>},
    &UnwrapLeastSquares};

}  // namespace fringe::spatial_internal
