#include "fringe/geometry/reference_plane.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/phase/phase_shift.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <complex>
#include <cstdlib>
#include <span>

namespace fringe {
namespace {

// The dissertation's simulation set-up: 512×512, f = 973 px, L = 200 mm, D = 30 mm, a
// half-sphere of r = 4 mm on the reference plane.
constexpr int kSize = 512;
constexpr double kFocalPx = 973.0;
constexpr double kL = 200.0;
constexpr double kD = 30.0;
constexpr double kRadius = 4.0;
constexpr double kPeriodMm = 0.5;

ReferencePlaneGeometry Geometry(ReferencePlaneCase c) {
  ReferencePlaneGeometry g;
  g.camera.width = g.camera.height = kSize;
  g.camera.K << kFocalPx, 0, (kSize - 1) / 2.0, 0, kFocalPx, (kSize - 1) / 2.0, 0, 0, 1;
  g.camera_center = {0, 0, kL};
  const bool tilted =
      c == ReferencePlaneCase::kTiltedPerspective || c == ReferencePlaneCase::kTiltedCollimated;
  // Tilted: the camera looks 10° off the normal, towards +x, away from the light (looking
  // towards -x would bring the rays close to parallel with the collimated light).
  const Eigen::Matrix3d down = Eigen::Vector3d(1, -1, -1).asDiagonal();
  g.R =
      tilted
          ? Eigen::Matrix3d(Eigen::AngleAxisd(-10.0 * M_PI / 180, Eigen::Vector3d::UnitY()) * down)
          : down;
  const bool collimated =
      c == ReferencePlaneCase::kAlignedCollimated || c == ReferencePlaneCase::kTiltedCollimated;
  g.illumination = collimated ? Illumination::kCollimated : Illumination::kPerspective;
  g.projector_center = {kD, 0, kL};
  g.light_direction = Eigen::Vector3d(-kD, 0, -kL).normalized();  // same angle as S at the origin
  g.fringe_frequency_per_mm = 1.0 / kPeriodMm;
  return g;
}

struct Synthetic {
  cv::Mat_<float> delta_true;                            // exact ΔΦ
  cv::Mat_<float> height_true;                           // mm
  cv::Mat_<uint8_t> valid;                               // lit and not shadowed
  cv::Mat_<uint8_t> on_object;                           // pixel sees the half-sphere
  std::vector<cv::Mat> object_images, reference_images;  // fine period, then 8× coarser
};

constexpr double kCoarseRatio = 8.0;  // second fringe set: 8× the period, resolves the orders

// Ray–sphere (first hit with z >= 0), shadow test towards the light; 4-step 8-bit images.
Synthetic Render(const ReferencePlaneGeometry& g, const Eigen::Vector3d& centre) {
  Synthetic s;
  s.delta_true = cv::Mat_<float>(kSize, kSize, NAN);
  s.height_true = cv::Mat_<float>(kSize, kSize, 0.f);
  s.valid = cv::Mat_<uint8_t>(kSize, kSize, uint8_t{0});
  s.on_object = cv::Mat_<uint8_t>(kSize, kSize, uint8_t{0});
  cv::Mat_<double> phi_obj(kSize, kSize), phi_ref(kSize, kSize);
  auto hit_sphere = [&](const Eigen::Vector3d& o, const Eigen::Vector3d& d, double* t) {
    const Eigen::Vector3d oc = o - centre;
    const double b = oc.dot(d), c = oc.squaredNorm() - kRadius * kRadius, a = d.squaredNorm();
    const double disc = b * b - a * c;
    if (disc < 0) return false;
    const double t0 = (-b - std::sqrt(disc)) / a;
    const double t1 = (-b + std::sqrt(disc)) / a;
    for (double tt : {t0, t1}) {
      if (tt > 1e-9 && (o + tt * d).z() >= 0) {
        *t = tt;
        return true;
      }
    }
    return false;
  };
  for (int y = 0; y < kSize; ++y) {
    for (int x = 0; x < kSize; ++x) {
      const Eigen::Vector3d dir = g.R * g.camera.Ray(Eigen::Vector2d(x, y));
      const Eigen::Vector3d& c = g.camera_center;
      const Eigen::Vector3d q = c + (-c.z() / dir.z()) * dir;
      double t;
      Eigen::Vector3d p = q;
      bool object = false;
      if (hit_sphere(c, dir, &t)) {
        p = c + t * dir;
        object = true;
      }
      const Eigen::Vector3d to_light = g.illumination == Illumination::kPerspective
                                           ? Eigen::Vector3d(g.projector_center - p)
                                           : Eigen::Vector3d(-g.light_direction);
      bool lit = true;
      if (object && (p - centre).dot(to_light) <= 0) lit = false;  // self-shadow
      double ts;
      if (lit && hit_sphere(p + 1e-7 * to_light.normalized(), to_light, &ts)) lit = false;
      phi_obj(y, x) = g.PhaseOfPoint(p);
      phi_ref(y, x) = g.PhaseOfPoint(q);
      s.height_true(y, x) = static_cast<float>(p.z());
      s.on_object(y, x) = object ? 1 : 0;
      s.valid(y, x) = lit ? 1 : 0;
      if (lit) s.delta_true(y, x) = static_cast<float>(phi_obj(y, x) - phi_ref(y, x));
    }
  }
  for (double ratio : {1.0, kCoarseRatio}) {
    for (int k = 0; k < 4; ++k) {
      cv::Mat_<uint8_t> io(kSize, kSize), ir(kSize, kSize);
      for (int y = 0; y < kSize; ++y) {
        for (int x = 0; x < kSize; ++x) {
          // Full-range fringes, 8-bit quantisation; shadowed pixels see ambient only.
          io(y, x) = s.valid(y, x)
                         ? cv::saturate_cast<uint8_t>(
                               127.5 + 127 * std::cos(phi_obj(y, x) / ratio + k * M_PI / 2))
                         : uint8_t{10};
          ir(y, x) = cv::saturate_cast<uint8_t>(
              127.5 + 127 * std::cos(phi_ref(y, x) / ratio + k * M_PI / 2));
        }
      }
      s.object_images.push_back(io);
      s.reference_images.push_back(ir);
    }
  }
  return s;
}

// ΔΦ by reference subtraction of the 4-step phases of both periods; the coarse ΔΦ (|ΔΦ| < π
// over the half-sphere) fixes the fringe order of the fine one (temporal unwrapping of ΔΦ).
cv::Mat_<float> MeasuredDelta(const Synthetic& s) {
  const std::vector<double> shifts = EqualPhaseShifts(4);
  auto delta = [&](int first) {
    const std::span<const cv::Mat> obj(s.object_images.data() + first, 4);
    const std::span<const cv::Mat> ref(s.reference_images.data() + first, 4);
    const WrappedPhase po = ComputeWrappedPhase(obj, shifts);
    const WrappedPhase pr = ComputeWrappedPhase(ref, shifts);
    cv::Mat_<float> d = RemoveCarrier(po.phase, CarrierRemoval::kReferenceSubtraction, pr.phase);
    for (auto& v : d) v = std::isfinite(v) ? static_cast<float>(std::remainder(v, 2 * M_PI)) : v;
    return d;
  };
  const cv::Mat_<float> fine = delta(0);
  const cv::Mat_<float> coarse = delta(4);
  cv::Mat_<float> out(fine.size(), NAN);
  for (int y = 0; y < out.rows; ++y) {
    for (int x = 0; x < out.cols; ++x) {
      if (!s.valid(y, x)) continue;
      const double k = std::round((kCoarseRatio * coarse(y, x) - fine(y, x)) / (2 * M_PI));
      out(y, x) = static_cast<float>(fine(y, x) + 2 * M_PI * k);
    }
  }
  return out;
}

struct Errors {
  double rms = 0, max = 0;
  long n = 0;
};

Errors HeightErrors(const cv::Mat_<float>& h, const Synthetic& s) {
  Errors e;
  double sum = 0;
  for (int y = 0; y < kSize; ++y) {
    for (int x = 0; x < kSize; ++x) {
      if (!s.on_object(y, x) || !s.valid(y, x) || !std::isfinite(h(y, x))) continue;
      const double d = h(y, x) - s.height_true(y, x);
      sum += d * d;
      e.max = std::max(e.max, std::abs(d));
      ++e.n;
    }
  }
  e.rms = std::sqrt(sum / std::max(1L, e.n));
  return e;
}

Eigen::Vector3d SphereCentre(const ReferencePlaneGeometry& g) {
  const Eigen::Vector2d q = g.ReferencePoint({(kSize - 1) / 2.0, (kSize - 1) / 2.0});
  return {q.x(), q.y(), 0.0};
}

class CasesTest : public ::testing::TestWithParam<ReferencePlaneCase> {};

TEST_P(CasesTest, HalfSphereRmsWithTheExactModel) {
  const ReferencePlaneGeometry g = Geometry(GetParam());
  ASSERT_EQ(g.Case(), GetParam());
  const Synthetic s = Render(g, SphereCentre(g));
  const cv::Mat_<float> delta = MeasuredDelta(s);
  const Errors exact = HeightErrors(HeightFromPhase(g, delta).height, s);
  const Errors classical =
      HeightErrors(HeightFromPhase(g, delta, {}, HeightModel::kClassical).height, s);
  // The exact model on the exact phase: the formula itself (no quantisation).
  const Errors formula = HeightErrors(HeightFromPhase(g, s.delta_true).height, s);
  std::printf(
      "case %d: exact model RMS %.5f mm (max %.4f, %ld px), classical RMS %.5f mm "
      "(max %.4f); formula alone %.2e mm\n",
      static_cast<int>(GetParam()),
      exact.rms,
      exact.max,
      exact.n,
      classical.rms,
      classical.max,
      formula.rms);
  EXPECT_GT(exact.n, 1000);
  // The formula is exact: only float rounding remains.
  EXPECT_LE(formula.rms, 1e-4);
  // Issue target: 0.001-0.002 mm RMS on the half-sphere with 4-step 8-bit fringes.
  EXPECT_LE(exact.rms, 0.002);
}

INSTANTIATE_TEST_SUITE_P(ReferencePlane,
                         CasesTest,
                         ::testing::Values(ReferencePlaneCase::kAlignedPerspective,
                                           ReferencePlaneCase::kAlignedCollimated,
                                           ReferencePlaneCase::kTiltedPerspective,
                                           ReferencePlaneCase::kTiltedCollimated));

TEST(ReferencePlaneTest, ClassicalCollimatedModelTilts) {
  const ReferencePlaneGeometry g = Geometry(ReferencePlaneCase::kAlignedCollimated);
  const Synthetic s = Render(g, SphereCentre(g));
  const cv::Mat_<float> h = HeightFromPhase(g, s.delta_true, {}, HeightModel::kClassical).height;
  // Relative error of the classical model is -Q_x/(L·tanθ) = -Q_x/D: a tilt along x.
  double left = 0, right = 0;
  int nl = 0, nr = 0;
  for (int y = 0; y < kSize; ++y) {
    for (int x = 0; x < kSize; ++x) {
      if (!s.on_object(y, x) || !s.valid(y, x)) continue;
      const double e = h(y, x) - s.height_true(y, x);
      if (x < kSize / 2) {
        left += e;
        ++nl;
      } else {
        right += e;
        ++nr;
      }
    }
  }
  std::printf("classical collimated: mean error left half %.4f mm, right half %.4f mm\n",
              left / nl,
              right / nr);
  // Tilt: the two halves err by tenths of a mm with opposite signs (the relative error is
  // -Q_x/D, negative where Q_x > 0... with the camera's image x = -plane x... i.e. it changes
  // sign across the centre).
  EXPECT_GT(std::abs(left / nl), 0.05);
  EXPECT_GT(std::abs(right / nr), 0.05);
  EXPECT_LT((left / nl) * (right / nr), 0.0);
  if (const char* dir = std::getenv("FRINGE_FIGURE_DIR")) {
    // Figure: error of the classical (uncorrected) model, ±0.5 mm -> blue..red.
    cv::Mat_<uint8_t> grey(kSize, kSize, uint8_t{128});
    for (int y = 0; y < kSize; ++y) {
      for (int x = 0; x < kSize; ++x) {
        if (!s.valid(y, x)) continue;
        const double e = h(y, x) - s.height_true(y, x);
        grey(y, x) = cv::saturate_cast<uint8_t>(128 + 255 * e);
      }
    }
    cv::Mat colour;
    cv::applyColorMap(grey, colour, cv::COLORMAP_JET);
    const cv::Rect roi(kSize / 2 - 40, kSize / 2 - 40, 80, 80);
    cv::Mat big;
    cv::resize(colour(roi), big, cv::Size(320, 320), 0, 0, cv::INTER_NEAREST);
    cv::imwrite(std::string(dir) + "/collimated_tilt.png", big);
  }
}

TEST(ReferencePlaneTest, PerPixelFitsAndInclinedPlaneAgree) {
  for (ReferencePlaneCase c :
       {ReferencePlaneCase::kAlignedCollimated, ReferencePlaneCase::kAlignedPerspective}) {
    const ReferencePlaneGeometry g = Geometry(c);
    const cv::Mat_<cv::Vec2f> q = ReferencePlanePoints(g);
    // ΔΦ of flat planes at known heights (the forward model).
    auto plane_delta = [&](const cv::Mat_<float>& heights) {
      cv::Mat_<float> d(kSize, kSize);
      for (int y = 0; y < kSize; ++y) {
        for (int x = 0; x < kSize; ++x) {
          const Eigen::Vector3d dir = g.R * g.camera.Ray(Eigen::Vector2d(x, y));
          const Eigen::Vector3d qq(q(y, x)[0], q(y, x)[1], 0);
          const double h = heights(y, x);
          const Eigen::Vector3d p = g.camera_center + ((h - g.camera_center.z()) / dir.z()) * dir;
          d(y, x) = static_cast<float>(g.PhaseOfPoint(p) - g.PhaseOfPoint(qq));
        }
      }
      return d;
    };
    std::vector<cv::Mat_<float>> deltas;
    std::vector<double> heights;
    for (double h = 0.5; h <= 4.01; h += 0.5) {
      deltas.push_back(plane_delta(cv::Mat_<float>(kSize, kSize, static_cast<float>(h))));
      heights.push_back(h);
    }
    const PhaseHeightMaps lin = FitPhaseHeight(deltas, heights, 1);
    const PhaseHeightMaps quad = FitPhaseHeight(deltas, heights, 2);
    // One inclined plane through the depth range: z = 2 + 0.035·x (0..4 mm over the view).
    const Eigen::Vector3d point(0, 0, 2), normal(-0.035, 0, 1);
    const cv::Mat_<float> incl_h = InclinedPlaneHeights(g, point, normal);
    const cv::Mat_<float> incl_d = plane_delta(incl_h);
    const InclinedPlaneFit fit = FitInclinedPlane(incl_d, incl_h, q, /*quadratic=*/true);
    double max_lin = 0, max_quad = 0, max_incl_vs_multi = 0;
    for (size_t i = 0; i < deltas.size(); ++i) {
      const cv::Mat_<float> hl = ApplyPhaseHeight(lin, deltas[i]);
      const cv::Mat_<float> hq = ApplyPhaseHeight(quad, deltas[i]);
      const cv::Mat_<float> hi = ApplyInclinedPlane(fit, deltas[i], q);
      for (int y = 0; y < kSize; y += 4) {
        for (int x = 0; x < kSize; x += 4) {
          max_lin = std::max(max_lin, std::abs(hl(y, x) - heights[i]));
          max_quad = std::max(max_quad, std::abs(hq(y, x) - heights[i]));
          max_incl_vs_multi =
              std::max(max_incl_vs_multi, static_cast<double>(std::abs(hi(y, x) - hq(y, x))));
        }
      }
    }
    std::printf(
        "case %d: multi-plane max error linear K %.5f mm, quadratic %.6f mm; inclined "
        "plane vs multi-plane max %.5f mm over 0.5-4 mm\n",
        static_cast<int>(c),
        max_lin,
        max_quad,
        max_incl_vs_multi);
    // Collimated aligned: h = K·ΔΦ exactly; perspective: the quadratic carries the curvature.
    // (float ΔΦ of up to 50 rad limits it to ~1e-6 relative).
    if (c == ReferencePlaneCase::kAlignedCollimated) EXPECT_LE(max_lin, 1e-3);
    EXPECT_LE(max_quad, 1e-3);
    // Issue target: the inclined-plane calibration matches the multi-plane fit within 0.1 mm.
    EXPECT_LE(max_incl_vs_multi, 0.1);
  }
}

TEST(CarrierRemovalTest, AllMethodsRemoveALinearCarrier) {
  const int w = 128, h = 96;
  cv::Mat_<float> phase(h, w), reference(h, w), bump(h, w);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const double carrier = 0.7 * x + 0.2 * y + 1.0;
      const double r2 = (x - 64.0) * (x - 64.0) + (y - 48.0) * (y - 48.0);
      bump(y, x) = static_cast<float>(r2 < 400 ? 0.5 * (1 - r2 / 400) : 0.0);
      reference(y, x) = static_cast<float>(carrier);
      phase(y, x) = static_cast<float>(carrier + bump(y, x));
    }
  }
  cv::Mat_<uint8_t> flat(h, w, uint8_t{1});
  cv::circle(flat, {64, 48}, 21, cv::Scalar(0), cv::FILLED);
  for (CarrierRemoval m : {CarrierRemoval::kReferenceSubtraction,
                           CarrierRemoval::kPlaneFit,
                           CarrierRemoval::kAverageSlope,
                           CarrierRemoval::kSpectrumShift,
                           CarrierRemoval::kPolynomial}) {
    const cv::Mat_<float> d = RemoveCarrier(phase, m, reference, flat);
    // Compare up to a constant (the methods differ in the offset they leave) and modulo 2π
    // (the spectrum shift returns wrapped values): circular mean of the difference.
    std::complex<double> mean = 0;
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x)
        mean += std::polar(1.0, static_cast<double>(d(y, x) - bump(y, x)));
    }
    const double offset = std::arg(mean);
    double max_err = 0;
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        max_err =
            std::max(max_err, std::abs(std::remainder(d(y, x) - offset - bump(y, x), 2 * M_PI)));
      }
    }
    std::printf("carrier removal %s: max error %.2e rad\n", ToString(m), max_err);
    EXPECT_LE(max_err, 1e-3) << ToString(m);
  }
  EXPECT_THROW_MSG(RemoveCarrier(phase, CarrierRemoval::kReferenceSubtraction),
                   InvalidArgumentError,
                   "needs a reference phase");
  EXPECT_THROW_MSG(ParseCarrierRemoval("magic"), InvalidArgumentError, "unknown carrier removal");
}

TEST(ReferencePlaneTest, InvalidGeometrySaysWhy) {
  ReferencePlaneGeometry g = Geometry(ReferencePlaneCase::kAlignedPerspective);
  g.camera_center.z() = -1;
  std::string why;
  EXPECT_FALSE(g.IsValid(&why));
  EXPECT_NE(why.find("camera_center"), std::string::npos);
  EXPECT_THROW_MSG(HeightFromPhase(g, cv::Mat_<float>(kSize, kSize, 0.f)),
                   InvalidArgumentError,
                   "camera_center");
  g = Geometry(ReferencePlaneCase::kAlignedPerspective);
  EXPECT_THROW_MSG(HeightFromPhase(g, cv::Mat_<float>(10, 10, 0.f)),
                   InvalidArgumentError,
                   "expected the camera size");
  EXPECT_THROW_MSG(FitPhaseHeight(std::vector<cv::Mat_<float>>(2), std::vector<double>(2), 2),
                   InvalidArgumentError,
                   "number of planes");
}

}  // namespace
}  // namespace fringe
