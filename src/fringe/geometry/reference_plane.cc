#include "fringe/geometry/reference_plane.h"

#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/core/names.h"
#include "fringe/core/parallel.h"

#include <Eigen/Dense>
#include <opencv2/core.hpp>

#include <cmath>
#include <complex>
#include <limits>
#include <sstream>

namespace fringe {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

void CheckSameSize(const cv::Mat& a, const cv::Mat& b, const char* what) {
  FRINGE_CHECK(b.empty() || a.size() == b.size())
      << what << ": size " << b.cols << "x" << b.rows << ", expected " << a.cols << "x" << a.rows;
}

bool Usable(const cv::Mat_<float>& phase, const cv::Mat_<uint8_t>& mask, int y, int x) {
  return std::isfinite(phase(y, x)) && (mask.empty() || mask(y, x) != 0);
}

// Least squares of phase over the masked pixels on the given monomials of normalised (x, y).
cv::Mat_<float> SubtractPolynomial(const cv::Mat_<float>& phase,
                                   const cv::Mat_<uint8_t>& mask,
                                   int degree) {
  const int terms = degree == 1 ? 3 : 6;
  const double sx = 2.0 / std::max(1, phase.cols - 1);
  const double sy = 2.0 / std::max(1, phase.rows - 1);
  auto basis = [&](int x, int y, double* b) {
    const double u = x * sx - 1.0, v = y * sy - 1.0;
    b[0] = 1;
    b[1] = u;
    b[2] = v;
    if (degree == 2) {
      b[3] = u * u;
      b[4] = u * v;
      b[5] = v * v;
    }
  };
  Eigen::MatrixXd ata = Eigen::MatrixXd::Zero(terms, terms);
  Eigen::VectorXd atb = Eigen::VectorXd::Zero(terms);
  long n = 0;
  double b[6];
  for (int y = 0; y < phase.rows; ++y) {
    for (int x = 0; x < phase.cols; ++x) {
      if (!Usable(phase, mask, y, x)) continue;
      basis(x, y, b);
      const Eigen::Map<Eigen::VectorXd> row(b, terms);
      ata += row * row.transpose();
      atb += row * phase(y, x);
      ++n;
    }
  }
  FRINGE_CHECK_GE(n, 3L * terms) << "carrier fit: too few usable pixels";
  const Eigen::VectorXd coef = ata.ldlt().solve(atb);
  cv::Mat_<float> out(phase.size());
  for (int y = 0; y < phase.rows; ++y) {
    for (int x = 0; x < phase.cols; ++x) {
      basis(x, y, b);
      const Eigen::Map<Eigen::VectorXd> row(b, terms);
      out(y, x) = static_cast<float>(phase(y, x) - row.dot(coef));
    }
  }
  return out;
}

}  // namespace

namespace {

constexpr NamedValue<Illumination> kIlluminationNames[] = {
    {Illumination::kPerspective, "perspective"}, {Illumination::kCollimated, "collimated"}};
constexpr NamedValue<CarrierRemoval> kCarrierRemovalNames[] = {
    {CarrierRemoval::kReferenceSubtraction, "reference"},
    {CarrierRemoval::kPlaneFit, "plane"},
    {CarrierRemoval::kAverageSlope, "slope"},
    {CarrierRemoval::kSpectrumShift, "spectrum"},
    {CarrierRemoval::kPolynomial, "polynomial"}};

}  // namespace

const char* ToString(Illumination illumination) { return NameOf(kIlluminationNames, illumination); }

Illumination ParseIllumination(const std::string& name) {
  return ParseName(kIlluminationNames, name, "illumination");
}

const char* ToString(CarrierRemoval method) { return NameOf(kCarrierRemovalNames, method); }

CarrierRemoval ParseCarrierRemoval(const std::string& name) {
  return ParseName(kCarrierRemovalNames, name, "carrier removal");
}

bool ReferencePlaneGeometry::IsValid(std::string* why) const {
  std::string sub;
  if (!camera.IsValid(&sub)) return Fail(why, "camera: " + sub);
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 || R.determinant() < 0) {
    return Fail(why, "R: not a rotation");
  }
  if (!(camera_center.allFinite() && camera_center.z() > 0)) {
    return Fail(why, "camera_center: must be finite with z > 0 (above the reference plane)");
  }
  if (illumination == Illumination::kPerspective &&
      !(projector_center.allFinite() && projector_center.z() > 0)) {
    return Fail(why, "projector_center: must be finite with z > 0");
  }
  if (illumination == Illumination::kCollimated &&
      !(light_direction.allFinite() && light_direction.z() < 0 && light_direction.x() != 0)) {
    return Fail(why, "light_direction: must be finite with z < 0 (towards the plane) and x != 0");
  }
  if (!(std::isfinite(fringe_frequency_per_mm) && fringe_frequency_per_mm > 0)) {
    return Fail(why, "fringe_frequency_per_mm: must be finite and > 0");
  }
  return true;
}

ReferencePlaneCase ReferencePlaneGeometry::Case(double aligned_tolerance_deg) const {
  const Eigen::Vector3d axis = R * Eigen::Vector3d::UnitZ();
  const double angle = std::acos(std::clamp(-axis.z(), -1.0, 1.0)) * 180.0 / M_PI;
  const bool aligned = angle <= aligned_tolerance_deg;
  if (illumination == Illumination::kPerspective) {
    return aligned ? ReferencePlaneCase::kAlignedPerspective
                   : ReferencePlaneCase::kTiltedPerspective;
  }
  return aligned ? ReferencePlaneCase::kAlignedCollimated : ReferencePlaneCase::kTiltedCollimated;
}

Eigen::Vector2d ReferencePlaneGeometry::ReferencePoint(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector3d dir = R * camera.Ray(pixel);
  const double t = -camera_center.z() / dir.z();
  if (!std::isfinite(t) || !(t > 0)) return Eigen::Vector2d::Constant(NAN);
  return (camera_center + t * dir).head<2>();
}

double ReferencePlaneGeometry::PhaseOfPoint(const Eigen::Vector3d& p) const {
  double x_ref;
  if (illumination == Illumination::kPerspective) {
    const Eigen::Vector3d& s = projector_center;
    x_ref = s.x() + (p.x() - s.x()) * s.z() / (s.z() - p.z());
  } else {
    x_ref = p.x() - p.z() * light_direction.x() / light_direction.z();
  }
  return kTwoPi * fringe_frequency_per_mm * x_ref;
}

cv::Mat_<cv::Vec2f> ReferencePlanePoints(const ReferencePlaneGeometry& g) {
  std::string why;
  FRINGE_CHECK(g.IsValid(&why)) << "reference-plane geometry: " << why;
  cv::Mat_<cv::Vec2f> q(g.camera.height, g.camera.width);
  ParallelForRows(q.rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      for (int x = 0; x < q.cols; ++x) {
        const Eigen::Vector2d p = g.ReferencePoint({x, y});
        q(y, x) = cv::Vec2f(static_cast<float>(p.x()), static_cast<float>(p.y()));
      }
    }
  });
  return q;
}

void HeightFromPhase(const ReferencePlaneGeometry& g,
                     const cv::Mat_<cv::Vec2f>& q,
                     const cv::Mat_<float>& delta_phase,
                     const cv::Mat_<uint8_t>& valid,
                     HeightModel model,
                     ReferencePlaneHeight* out_ptr) {
  FRINGE_CHECK(out_ptr != nullptr) << "HeightFromPhase: out";
  std::string why;
  FRINGE_CHECK(g.IsValid(&why)) << "reference-plane geometry: " << why;
  FRINGE_CHECK(delta_phase.rows == g.camera.height && delta_phase.cols == g.camera.width)
      << "delta_phase: size " << delta_phase.cols << "x" << delta_phase.rows
      << ", expected the camera size " << g.camera.width << "x" << g.camera.height;
  CheckSameSize(delta_phase, valid, "valid");
  FRINGE_CHECK(q.size() == delta_phase.size())
      << "reference_points: size " << q.cols << "x" << q.rows << ", expected " << delta_phase.cols
      << "x" << delta_phase.rows;
  ReferencePlaneHeight& out = *out_ptr;
  if (out.height.size() != delta_phase.size()) out.height.create(delta_phase.size());
  if (out.xyz.size() != delta_phase.size()) out.xyz.create(delta_phase.size());
  if (out.valid.size() != delta_phase.size()) out.valid.create(delta_phase.size());
  const Eigen::Vector3d& c = g.camera_center;
  const Eigen::Vector3d& s = g.projector_center;
  const Eigen::Vector3d& d = g.light_direction;
  const double inv_k = 1.0 / (kTwoPi * g.fringe_frequency_per_mm);
  const bool perspective = g.illumination == Illumination::kPerspective;
  ParallelForRows(delta_phase.rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      for (int x = 0; x < delta_phase.cols; ++x) {
        const float dphi = delta_phase(y, x);
        const cv::Vec2f qv = q(y, x);
        out.height(y, x) = kNaN;
        out.xyz(y, x) = cv::Vec3f(kNaN, kNaN, kNaN);
        out.valid(y, x) = 0;
        if (!std::isfinite(dphi) || !std::isfinite(qv[0]) || (!valid.empty() && !valid(y, x))) {
          continue;
        }
        const double dx = dphi * inv_k;
        const double qx = qv[0];
        double den;
        double num;
        if (perspective) {
          num = dx * s.z();
          den = model == HeightModel::kExact
                    ? (c.x() - qx) * s.z() + c.z() * (qx - s.x() + dx)
                    : c.z() * (dx - (s.x() - c.x()));  // classical: S_z = C_z, no pixel term
          if (model == HeightModel::kClassical) num = dx * c.z();
        } else {
          num = dx;
          den = model == HeightModel::kExact ? c.x() - qx - c.z() * d.x() / d.z()
                                             : -c.z() * d.x() / d.z();
        }
        const double t = num / den;  // s of the ray parameterisation P = Q + s (C - Q)
        if (!std::isfinite(t) || t >= 1.0) continue;
        const Eigen::Vector3d qq(qx, qv[1], 0.0);
        const Eigen::Vector3d p = qq + t * (c - qq);
        out.height(y, x) = static_cast<float>(p.z());
        out.xyz(y, x) = cv::Vec3f(
            static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
        out.valid(y, x) = 1;
      }
    }
  });
}

ReferencePlaneHeight HeightFromPhase(const ReferencePlaneGeometry& g,
                                     const cv::Mat_<float>& delta_phase,
                                     const cv::Mat_<uint8_t>& valid,
                                     HeightModel model) {
  std::string why;
  FRINGE_CHECK(g.IsValid(&why)) << "reference-plane geometry: " << why;
  FRINGE_CHECK(delta_phase.rows == g.camera.height && delta_phase.cols == g.camera.width)
      << "delta_phase: size " << delta_phase.cols << "x" << delta_phase.rows
      << ", expected the camera size " << g.camera.width << "x" << g.camera.height;
  ReferencePlaneHeight out;
  HeightFromPhase(g, ReferencePlanePoints(g), delta_phase, valid, model, &out);
  return out;
}

PhaseHeightMaps FitPhaseHeight(std::span<const cv::Mat_<float>> delta_phases,
                               std::span<const double> heights_mm,
                               int degree) {
  FRINGE_CHECK(degree == 1 || degree == 2)
      << "phase-height degree " << degree << " (expected 1 or 2)";
  FRINGE_CHECK_EQ(delta_phases.size(), heights_mm.size()) << "phase-height: planes and heights";
  FRINGE_CHECK_GE(delta_phases.size(), degree == 1 ? 1u : 3u)
      << "phase-height: number of planes for degree " << degree;
  const cv::Size size = delta_phases[0].size();
  for (size_t i = 0; i < delta_phases.size(); ++i) {
    FRINGE_CHECK(delta_phases[i].size() == size) << "phase-height: plane " << i << " size differs";
    FRINGE_CHECK(std::isfinite(heights_mm[i])) << "phase-height: height " << i << " not finite";
  }
  PhaseHeightMaps m;
  m.degree = degree;
  m.a = cv::Mat_<float>(size, degree == 2 ? kNaN : 0.f);
  m.b = cv::Mat_<float>(size, kNaN);
  m.c = cv::Mat_<float>(size, degree == 2 ? kNaN : 0.f);
  ParallelForRows(size.height, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      for (int x = 0; x < size.width; ++x) {
        if (degree == 1) {
          double sxy = 0, sxx = 0;
          for (size_t i = 0; i < delta_phases.size(); ++i) {
            const double p = delta_phases[i](y, x);
            if (!std::isfinite(p)) continue;
            sxy += p * heights_mm[i];
            sxx += p * p;
          }
          if (sxx > 0) m.b(y, x) = static_cast<float>(sxy / sxx);
        } else {
          Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
          Eigen::Vector3d atb = Eigen::Vector3d::Zero();
          int n = 0;
          for (size_t i = 0; i < delta_phases.size(); ++i) {
            const double p = delta_phases[i](y, x);
            if (!std::isfinite(p)) continue;
            const Eigen::Vector3d row(p * p, p, 1.0);
            ata += row * row.transpose();
            atb += row * heights_mm[i];
            ++n;
          }
          if (n < 3) continue;
          Eigen::FullPivLU<Eigen::Matrix3d> lu(ata);
          if (lu.rank() < 3) continue;
          const Eigen::Vector3d coef = lu.solve(atb);
          m.a(y, x) = static_cast<float>(coef(0));
          m.b(y, x) = static_cast<float>(coef(1));
          m.c(y, x) = static_cast<float>(coef(2));
        }
      }
    }
  });
  return m;
}

cv::Mat_<float> ApplyPhaseHeight(const PhaseHeightMaps& m, const cv::Mat_<float>& dphi) {
  FRINGE_CHECK(m.b.size() == dphi.size()) << "phase-height maps and delta_phase differ in size";
  cv::Mat_<float> h(dphi.size());
  for (int y = 0; y < dphi.rows; ++y) {
    for (int x = 0; x < dphi.cols; ++x) {
      const float p = dphi(y, x);
      h(y, x) = (m.a(y, x) * p + m.b(y, x)) * p + m.c(y, x);  // NaN propagates
    }
  }
  return h;
}

cv::Mat_<float> InclinedPlaneHeights(const ReferencePlaneGeometry& g,
                                     const Eigen::Vector3d& point,
                                     const Eigen::Vector3d& normal) {
  std::string why;
  FRINGE_CHECK(g.IsValid(&why)) << "reference-plane geometry: " << why;
  FRINGE_CHECK(normal.allFinite() && normal.norm() > 0) << "inclined plane: normal";
  cv::Mat_<float> h(g.camera.height, g.camera.width, kNaN);
  const Eigen::Vector3d n = normal.normalized();
  ParallelForRows(h.rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      for (int x = 0; x < h.cols; ++x) {
        const Eigen::Vector3d dir = g.R * g.camera.Ray(Eigen::Vector2d(x, y));
        const double den = n.dot(dir);
        const double t = n.dot(point - g.camera_center) / den;
        if (std::isfinite(t) && t > 0)
          h(y, x) = static_cast<float>((g.camera_center + t * dir).z());
      }
    }
  });
  return h;
}

InclinedPlaneFit FitInclinedPlane(const cv::Mat_<float>& dphi,
                                  const cv::Mat_<float>& height,
                                  const cv::Mat_<cv::Vec2f>& q,
                                  bool quadratic,
                                  const cv::Mat_<uint8_t>& valid) {
  CheckSameSize(dphi, height, "inclined plane heights");
  CheckSameSize(dphi, q, "reference points");
  CheckSameSize(dphi, valid, "valid");
  FRINGE_CHECK(!height.empty() && !q.empty())
      << "inclined plane: heights and reference points needed";
  const int terms = quadratic ? 4 : 3;
  Eigen::Matrix4d ata = Eigen::Matrix4d::Zero();
  Eigen::Vector4d atb = Eigen::Vector4d::Zero();
  long n = 0;
  for (int y = 0; y < dphi.rows; ++y) {
    for (int x = 0; x < dphi.cols; ++x) {
      const double p = dphi(y, x), h = height(y, x);
      const cv::Vec2f qq = q(y, x);
      if (!std::isfinite(p) || !std::isfinite(h) || !std::isfinite(qq[0]) ||
          (!valid.empty() && !valid(y, x))) {
        continue;
      }
      const Eigen::Vector4d row(h, h * qq[0], h * qq[1], quadratic ? h * h : 0.0);
      ata += row * row.transpose();
      atb += row * p;
      ++n;
    }
  }
  FRINGE_CHECK_GE(n, 10L) << "inclined plane: usable pixels";
  InclinedPlaneFit fit;
  fit.quadratic = quadratic;
  fit.pixels = n;
  fit.p.head(terms) = ata.topLeftCorner(terms, terms).ldlt().solve(atb.head(terms));
  double sse = 0;
  for (int y = 0; y < dphi.rows; ++y) {
    for (int x = 0; x < dphi.cols; ++x) {
      const double p = dphi(y, x), h = height(y, x);
      const cv::Vec2f qq = q(y, x);
      if (!std::isfinite(p) || !std::isfinite(h) || !std::isfinite(qq[0]) ||
          (!valid.empty() && !valid(y, x))) {
        continue;
      }
      const double model = h * (fit.p(0) + fit.p(1) * qq[0] + fit.p(2) * qq[1]) + fit.p(3) * h * h;
      sse += (p - model) * (p - model);
    }
  }
  fit.rms_rad = std::sqrt(sse / n);
  return fit;
}

cv::Mat_<float> ApplyInclinedPlane(const InclinedPlaneFit& fit,
                                   const cv::Mat_<float>& dphi,
                                   const cv::Mat_<cv::Vec2f>& q) {
  CheckSameSize(dphi, q, "reference points");
  cv::Mat_<float> h(dphi.size(), kNaN);
  for (int y = 0; y < dphi.rows; ++y) {
    for (int x = 0; x < dphi.cols; ++x) {
      const double p = dphi(y, x);
      const cv::Vec2f qq = q(y, x);
      if (!std::isfinite(p) || !std::isfinite(qq[0])) continue;
      const double g = fit.p(0) + fit.p(1) * qq[0] + fit.p(2) * qq[1];
      double value;
      if (fit.p(3) == 0.0) {
        value = p / g;
      } else {
        // p3 h² + g h - p = 0, the root nearest 0 (stable form).
        const double disc = g * g + 4 * fit.p(3) * p;
        if (disc < 0) continue;
        value = 2 * p / (g + std::copysign(std::sqrt(disc), g));
      }
      h(y, x) = static_cast<float>(value);
    }
  }
  return h;
}

cv::Mat_<float> RemoveCarrier(const cv::Mat_<float>& phase,
                              CarrierRemoval method,
                              const cv::Mat_<float>& reference,
                              const cv::Mat_<uint8_t>& fit_mask) {
  FRINGE_CHECK(!phase.empty()) << "carrier removal: empty phase";
  CheckSameSize(phase, reference, "carrier removal: reference");
  CheckSameSize(phase, fit_mask, "carrier removal: fit_mask");
  switch (method) {
    case CarrierRemoval::kReferenceSubtraction: {
      FRINGE_CHECK(!reference.empty()) << "carrier removal \"reference\": needs a reference phase";
      cv::Mat_<float> out = phase - reference;
      return out;
    }
    case CarrierRemoval::kPlaneFit:
      return SubtractPolynomial(phase, fit_mask, 1);
    case CarrierRemoval::kPolynomial:
      return SubtractPolynomial(phase, fit_mask, 2);
    case CarrierRemoval::kAverageSlope: {
      double gx = 0, gy = 0, mean = 0;
      long nx = 0, ny = 0, n = 0;
      for (int y = 0; y < phase.rows; ++y) {
        for (int x = 0; x < phase.cols; ++x) {
          if (!Usable(phase, fit_mask, y, x)) continue;
          if (x + 1 < phase.cols && Usable(phase, fit_mask, y, x + 1)) {
            gx += phase(y, x + 1) - phase(y, x);
            ++nx;
          }
          if (y + 1 < phase.rows && Usable(phase, fit_mask, y + 1, x)) {
            gy += phase(y + 1, x) - phase(y, x);
            ++ny;
          }
        }
      }
      FRINGE_CHECK(nx > 0 && ny > 0) << "carrier removal \"slope\": too few usable pixels";
      gx /= nx;
      gy /= ny;
      cv::Mat_<float> out(phase.size());
      for (int y = 0; y < phase.rows; ++y) {
        for (int x = 0; x < phase.cols; ++x) {
          out(y, x) = static_cast<float>(phase(y, x) - gx * x - gy * y);
          if (Usable(phase, fit_mask, y, x)) {
            mean += out(y, x);
            ++n;
          }
        }
      }
      out -= static_cast<float>(mean / n);
      return out;
    }
    case CarrierRemoval::kSpectrumShift: {
      // e^{iΦ} (0 where invalid), its spectrum peak (parabolic sub-bin refinement), and
      // e^{iΦ}·e^{-i 2π (fx x/W + fy y/H)} (the shift of the spectrum to DC) wrapped.
      cv::Mat planes[2] = {cv::Mat_<float>(phase.size(), 0.f), cv::Mat_<float>(phase.size(), 0.f)};
      for (int y = 0; y < phase.rows; ++y) {
        for (int x = 0; x < phase.cols; ++x) {
          if (!Usable(phase, fit_mask, y, x)) continue;
          planes[0].at<float>(y, x) = std::cos(phase(y, x));
          planes[1].at<float>(y, x) = std::sin(phase(y, x));
        }
      }
      cv::Mat complex, spectrum;
      cv::merge(planes, 2, complex);
      cv::dft(complex, spectrum, cv::DFT_COMPLEX_OUTPUT);
      cv::Mat mag;
      std::vector<cv::Mat> sp(2);
      cv::split(spectrum, sp);
      cv::magnitude(sp[0], sp[1], mag);
      cv::Point peak;
      cv::minMaxLoc(mag, nullptr, nullptr, nullptr, &peak);
      auto at = [&](int y, int x) {
        return mag.at<float>((y + mag.rows) % mag.rows, (x + mag.cols) % mag.cols);
      };
      auto refine = [](double l, double c, double r) {
        const double den = l - 2 * c + r;
        return den != 0 ? 0.5 * (l - r) / den : 0.0;
      };
      double fx =
          peak.x + refine(at(peak.y, peak.x - 1), at(peak.y, peak.x), at(peak.y, peak.x + 1));
      double fy =
          peak.y + refine(at(peak.y - 1, peak.x), at(peak.y, peak.x), at(peak.y + 1, peak.x));
      if (fx > mag.cols / 2.0) fx -= mag.cols;
      if (fy > mag.rows / 2.0) fy -= mag.rows;
      // The peak of a finite record is only located to ~0.1 bin; the residual carrier is then
      // measured as the mean wrapped phase difference between neighbours of the demodulated
      // phase over the fit pixels and removed too.
      double kx = kTwoPi * fx / phase.cols;
      double ky = kTwoPi * fy / phase.rows;
      for (int pass = 0; pass < 2; ++pass) {
        double gx = 0, gy = 0;
        long nx = 0, ny = 0;
        for (int y = 0; y < phase.rows; ++y) {
          for (int x = 0; x < phase.cols; ++x) {
            if (!Usable(phase, fit_mask, y, x)) continue;
            if (x + 1 < phase.cols && Usable(phase, fit_mask, y, x + 1)) {
              gx += std::remainder(phase(y, x + 1) - phase(y, x) - kx, kTwoPi);
              ++nx;
            }
            if (y + 1 < phase.rows && Usable(phase, fit_mask, y + 1, x)) {
              gy += std::remainder(phase(y + 1, x) - phase(y, x) - ky, kTwoPi);
              ++ny;
            }
          }
        }
        if (nx > 0) kx += gx / nx;
        if (ny > 0) ky += gy / ny;
      }
      cv::Mat_<float> out(phase.size(), kNaN);
      for (int y = 0; y < phase.rows; ++y) {
        for (int x = 0; x < phase.cols; ++x) {
          if (!std::isfinite(phase(y, x))) continue;
          const double v = phase(y, x) - kx * x - ky * y;
          out(y, x) = static_cast<float>(std::remainder(v, kTwoPi));
        }
      }
      return out;
    }
  }
  FRINGE_THROW(InvalidArgumentError) << "carrier removal: unknown method";
}

}  // namespace fringe
