#include "fringe/geometry/triangulation.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/geometry/distortion.h"
#include "fringe/geometry/epipolar_domain_internal.h"
#include "fringe/geometry/triangulation_kernels_internal.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

namespace fringe {
namespace {

using triangulation_internal::EpipolarCurve;
using triangulation_internal::EpipolarLine;
using triangulation_internal::FastDepthDispatch;
using triangulation_internal::FindDomain;
using triangulation_internal::FindUnfoldedBox;
using triangulation_internal::ImageBounds;
using triangulation_internal::KernelFor;
using triangulation_internal::ModelOf;
using triangulation_internal::RowArgs;
using triangulation_internal::RowKernelFn;
using triangulation_internal::SolveBracketed;
using triangulation_internal::SolveConstants;
using triangulation_internal::StepModel;
using triangulation_internal::UnfoldedBox;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();
/// Run-time Newton solutions stop at this |u_d(t) - u| (projector px).
constexpr double kNewtonTolerancePx = 1e-9;
/// Points closer than this to the projector's plane z = 0 (mm) are treated as behind it.
constexpr double kMinProjectorDepthMm = 1e-6;
/// Number of leading planes of the table before the coefficients.
constexpr int kRayX = 0, kRayY = 1, kMid = 2, kInvHalf = 3, kCoeff0 = 4;

template <typename T>
std::string Str(const T& value) {
  std::ostringstream s;
  s << value;
  return s.str();
}

}  // namespace

bool TriangulatorOptions::IsValid(std::string* why) const {
  if (!(std::isfinite(min_depth_mm) && min_depth_mm > 0.0)) {
    return Fail(why, "min_depth_mm must be finite and > 0 (got " + Str(min_depth_mm) + ")");
  }
  if (!(std::isfinite(max_depth_mm) && max_depth_mm > min_depth_mm)) {
    return Fail(why,
                "max_depth_mm must be finite and > min_depth_mm (got " + Str(max_depth_mm) +
                    " vs " + Str(min_depth_mm) + ")");
  }
  if (polynomial_degree < 3 || polynomial_degree > 15) {
    return Fail(why, "polynomial_degree must be in [3, 15] (got " + Str(polynomial_degree) + ")");
  }
  if (!(std::isfinite(tolerance_px) && tolerance_px > 0.0)) {
    return Fail(why, "tolerance_px must be finite and > 0 (got " + Str(tolerance_px) + ")");
  }
  return true;
}

Triangulator::Triangulator(const Calibration& calibration,
                           ProjectorCoordinate coordinate,
                           const TriangulatorOptions& options)
    : calibration_(calibration), coordinate_(coordinate), options_(options) {
  std::string why;
  FRINGE_CHECK(calibration_.IsValid(&why)) << "calibration: " << why;
  FRINGE_CHECK(options_.IsValid(&why)) << "TriangulatorOptions: " << why;
  width_ = calibration_.camera.width;
  height_ = calibration_.camera.height;
  planes_ = kCoeff0 + options_.polynomial_degree + 1;
  Precompute();
}

void Triangulator::Precompute() {
  const PinholeModel& cam = calibration_.camera;
  const PinholeModel& proj = calibration_.projector;
  const bool column = coordinate_ == ProjectorCoordinate::kColumn;
  const int ci = column ? 0 : 1;  // index of the encoded coordinate
  const int oi = 1 - ci;
  const internal::Distortion cam_dist(cam.dist);
  const internal::Distortion proj_dist(proj.dist);
  const SolveConstants k(calibration_, column, proj_dist, options_);
  const StepModel step_model = options_.newton_step ? ModelOf(proj) : StepModel::kNone;
  const Eigen::Vector3d& T = calibration_.T;
  const int degree = options_.polynomial_degree;
  const double c_p = k.c_p, inv_f_p = k.inv_f_p;
  const double f_size = column ? proj.width : proj.height;  // encoded axis extent, px
  const double g_size = column ? proj.height : proj.width;
  const ImageBounds bounds{-0.5, f_size - 0.5, -0.5, g_size - 0.5};

  // The unfolded region of the projector distortion, which bounds every pixel's domain.
  const UnfoldedBox box = FindUnfoldedBox(proj, proj_dist);

  const size_t plane_size = static_cast<size_t>(width_) * height_;
  table_.assign(plane_size * planes_, kNaNf);
  std::vector<std::vector<NewtonPixel>> newton_by_row(height_);
  std::vector<long> fast_by_row(height_, 0), unusable_by_row(height_, 0);
  // Largest checked error of the fast path per row, with and without the Newton step: a row
  // whose fast pixels all meet the tolerance without the step skips it at run time.
  std::vector<double> max_error_by_row(height_, 0.0), max_plain_error_by_row(height_, 0.0);

  const double cfx = cam.K(0, 0), cfy = cam.K(1, 1), cs = cam.K(0, 1);
  const double ccx = cam.K(0, 2), ccy = cam.K(1, 2);
  const double zmin = options_.min_depth_mm, zmax = options_.max_depth_mm;

  std::vector<double> lobatto(degree + 1);  // Chebyshev–Lobatto nodes on [-1, 1]
  for (int j = 0; j <= degree; ++j) lobatto[j] = std::cos(M_PI * j / degree);

  auto precompute_rows = [&](int row_begin, int row_end) {
    std::vector<double> nodes_t(degree + 1), nodes_s(degree + 1), dd(degree + 1);
    std::vector<double> mono(degree + 1);
    for (int y = row_begin; y < row_end; ++y) {
      const double ray_y_linear = (y - ccy) / cfy;
      const double ray_x0 = (-ccx - cs * ray_y_linear) / cfx;
      for (int x = 0; x < width_; ++x) {
        const size_t index = static_cast<size_t>(y) * width_ + x;
        auto plane = [&](int k) -> float& { return table_[k * plane_size + index]; };
        auto unusable = [&]() {
          plane(kMid) = kNaNf;
          ++unusable_by_row[y];
        };
        // 1. Camera ray, stored as a float correction to the linear pixel model.
        const double lx = x * (1.0 / cfx) + ray_x0;
        const Eigen::Vector2d ray = cam_dist.Invert({lx, ray_y_linear});
        if (!ray.allFinite()) {
          unusable();
          continue;
        }
        const float ex = static_cast<float>(ray(0) - lx);
        const float ey = static_cast<float>(ray(1) - ray_y_linear);
        plane(kRayX) = ex;
        plane(kRayY) = ey;
        const double rx = x * (1.0 / cfx) + ray_x0 + ex;
        const double ry = ray_y_linear + ey;
        const double ac = k.rc[0] * rx + k.rc[1] * ry + k.rc[2];
        const double ao = k.ro[0] * rx + k.ro[1] * ry + k.ro[2];
        const double az = k.rz[0] * rx + k.rz[1] * ry + k.rz[2];

        // 2. Depth interval in front of the projector, and t over it.
        double z_lo = zmin, z_hi = zmax;
        if (az > 0) {
          z_lo = std::max(z_lo, (kMinProjectorDepthMm - T(2)) / az);
        } else if (az < 0) {
          z_hi = std::min(z_hi, (kMinProjectorDepthMm - T(2)) / az);
        } else if (T(2) < kMinProjectorDepthMm) {
          z_hi = -1;
        }
        if (!(z_lo < z_hi)) {
          unusable();
          continue;
        }
        auto t_of_z = [&](double z) { return (z * ac + k.tc) / (z * az + k.tz); };
        double t_a = t_of_z(z_lo), t_b = t_of_z(z_hi);
        if (t_a > t_b) std::swap(t_a, t_b);
        // Epipolar line in the projector's normalized plane: o = alpha + beta·t.
        const Eigen::Vector3d a(ac, ao, az);
        const Eigen::Vector3d tco(k.tc, k.to, k.tz);
        const double line_o = k.tz * ac - k.tc * az;
        if (!(std::abs(line_o) > 1e-12 * tco.norm() * a.norm())) {  // t constant on the line
          unusable();
          continue;
        }
        double alpha, beta;
        EpipolarLine(k, ac, ao, az, &alpha, &beta);
        // 3. Clip to the unfolded box.
        t_a = std::max(t_a, box.lo(ci));
        t_b = std::min(t_b, box.hi(ci));
        if (beta != 0.0) {
          double w0 = (box.lo(oi) - alpha) / beta, w1 = (box.hi(oi) - alpha) / beta;
          if (w0 > w1) std::swap(w0, w1);
          t_a = std::max(t_a, w0);
          t_b = std::min(t_b, w1);
        } else if (alpha < box.lo(oi) || alpha > box.hi(oi)) {
          t_b = t_a - 1;
        }
        if (!(t_a < t_b)) {
          unusable();
          continue;
        }
        // 4. The usable run: inside the image, f increasing, unfolded.
        const EpipolarCurve curve(proj_dist, proj, column, alpha, beta);
        double d_a, d_b;
        if (!FindDomain(curve, bounds, t_a, t_b, &d_a, &d_b)) {
          unusable();
          continue;
        }

        // 5. Domain in u and its float mapping s = (u - m)·h.
        const double u_a = curve.F(d_a), u_b = curve.F(d_b);
        const float m = static_cast<float>(0.5 * (u_a + u_b));
        const double half = 0.5 * (u_b - u_a);
        float h = static_cast<float>(1.0 / half);
        if (1.0 / h > half) h = std::nextafter(h, std::numeric_limits<float>::infinity());
        plane(kMid) = m;
        plane(kInvHalf) = h;

        // 6. Interpolate delta(s) = t - (u - c_p)/f_p at Chebyshev–Lobatto nodes in t.
        const double tm = 0.5 * (d_a + d_b), th = 0.5 * (d_b - d_a);
        auto s_of = [&](double u) { return (u - static_cast<double>(m)) * static_cast<double>(h); };
        for (int j = 0; j <= degree; ++j) {
          const double t = tm - th * lobatto[j];
          const double u = curve.F(t);
          nodes_t[j] = t;
          nodes_s[j] = s_of(u);
          dd[j] = t - (u - c_p) * inv_f_p;
        }
        bool fit_ok = true;
        for (int j = 1; j <= degree && fit_ok; ++j) {
          for (int i = degree; i >= j; --i) {
            const double ds = nodes_s[i] - nodes_s[i - j];
            if (!(ds > 0)) fit_ok = false;
            dd[i] = (dd[i] - dd[i - 1]) / ds;
          }
        }
        float coeff[16];
        if (fit_ok) {
          // Newton form -> monomials of s.
          std::fill(mono.begin(), mono.end(), 0.0);
          mono[0] = dd[degree];
          for (int j = degree - 1; j >= 0; --j) {
            // mono = mono·(s - s_j) + dd[j]
            for (int i = degree; i >= 1; --i) mono[i] = mono[i - 1] - nodes_s[j] * mono[i];
            mono[0] = -nodes_s[j] * mono[0] + dd[j];
          }
          for (int i = 0; i <= degree; ++i) coeff[i] = static_cast<float>(mono[i]);
          // 7. Check |u_d(result) - u| at the nodes and midway between them (where the
          // interpolation error peaks), with the float coefficients exactly as the run-time
          // kernel evaluates them.
          double max_error = 0.0, max_plain_error = 0.0;
          for (int j = 0; j < degree && fit_ok; ++j) {
            for (int q = (j == 0 ? 0 : 1); q <= 2; ++q) {
              const double t = nodes_t[j] + (nodes_t[j + 1] - nodes_t[j]) * q / 2.0;
              const EpipolarCurve::Sample sm = curve.Eval(t);
              const double s = s_of(sm.f);
              double p = coeff[degree];
              for (int i = degree - 1; i >= 0; --i) p = p * s + static_cast<double>(coeff[i]);
              // t of the fast path's depth, exactly as the kernel computes it (with the
              // step when allowed, and without it).
              auto error_of = [&](StepModel model) {
                const double z = FastDepthDispatch(model, k, sm.f, p, ac, ao, az);
                const double t_result = (z * ac + k.tc) / (z * az + k.tz);
                return std::abs(t_result - t) * sm.df_dt;
              };
              const double error = error_of(step_model);
              const double plain_error =
                  step_model == StepModel::kNone ? error : error_of(StepModel::kNone);
              if (!(sm.df_dt > 0) || !(error <= options_.tolerance_px)) fit_ok = false;
              max_error = std::max(max_error, error);
              // NaN (a failed plain solve) must count as a miss: max keeps the NaN out.
              max_plain_error = plain_error <= max_plain_error
                                    ? max_plain_error
                                    : (std::isnan(plain_error) ? kInf : plain_error);
            }
          }
          if (fit_ok) {
            max_error_by_row[y] = std::max(max_error_by_row[y], max_error);
            max_plain_error_by_row[y] = std::max(max_plain_error_by_row[y], max_plain_error);
          }
        }
        if (fit_ok) {
          for (int i = 0; i <= degree; ++i) plane(kCoeff0 + i) = coeff[i];
          ++fast_by_row[y];
        } else {
          for (int i = 0; i <= degree; ++i) plane(kCoeff0 + i) = kNaNf;
          newton_by_row[y].push_back({x, d_a, d_b, alpha, beta});
        }
      }
    }
  };
  ParallelForRows(height_, precompute_rows, 4);

  newton_row_start_.assign(height_ + 1, 0);
  newton_.clear();
  row_steps_.assign(height_, 0);
  summary_ = TriangulatorSummary{};
  summary_.pixels = static_cast<long>(plane_size);
  for (int y = 0; y < height_; ++y) {
    newton_row_start_[y] = static_cast<int>(newton_.size());
    newton_.insert(newton_.end(), newton_by_row[y].begin(), newton_by_row[y].end());
    summary_.polynomial_pixels += fast_by_row[y];
    summary_.unusable_pixels += unusable_by_row[y];
    const bool step =
        step_model != StepModel::kNone && !(max_plain_error_by_row[y] <= options_.tolerance_px);
    row_steps_[y] = step ? 1 : 0;
    summary_.step_rows += step ? 1 : 0;
    summary_.max_fit_error_px =
        std::max(summary_.max_fit_error_px, step ? max_error_by_row[y] : max_plain_error_by_row[y]);
  }
  newton_row_start_[height_] = static_cast<int>(newton_.size());
  summary_.newton_pixels = static_cast<long>(newton_.size());
  summary_.table_bytes = table_.size() * sizeof(float) + newton_.size() * sizeof(NewtonPixel) +
                         newton_row_start_.size() * sizeof(int);
}

void Triangulator::Triangulate(const cv::Mat_<float>& projector_coord,
                               const cv::Mat_<uint8_t>& valid_in,
                               cv::Mat_<cv::Vec3f>* xyz,
                               cv::Mat_<uint8_t>* valid_out) const {
  FRINGE_CHECK(xyz != nullptr) << "Triangulate: xyz";
  FRINGE_CHECK(projector_coord.rows == height_ && projector_coord.cols == width_)
      << "Triangulate: projector_coord is " << projector_coord.cols << "x" << projector_coord.rows
      << ", the camera " << width_ << "x" << height_;
  FRINGE_CHECK(valid_in.empty() || (valid_in.rows == height_ && valid_in.cols == width_))
      << "Triangulate: valid_in is " << valid_in.cols << "x" << valid_in.rows << ", the camera "
      << width_ << "x" << height_;
  xyz->create(height_, width_);
  if (valid_out != nullptr) valid_out->create(height_, width_);
  ParallelForRows(height_, [&](int row_begin, int row_end) {
    TriangulateRows(projector_coord, valid_in, row_begin, row_end, xyz, valid_out);
  });
}

PointMap Triangulator::Triangulate(const cv::Mat_<float>& projector_coord,
                                   const cv::Mat_<uint8_t>& valid_in) const {
  PointMap map;
  Triangulate(projector_coord, valid_in, &map.xyz, &map.valid);
  return map;
}

void Triangulator::TriangulateRows(const cv::Mat_<float>& projector_coord,
                                   const cv::Mat_<uint8_t>& valid_in,
                                   int row_begin,
                                   int row_end,
                                   cv::Mat_<cv::Vec3f>* xyz,
                                   cv::Mat_<uint8_t>* valid_out) const {
  TriangulateRows(row_begin, row_end, [&](int y) {
    return TriangulationRow{projector_coord.ptr<float>(y),
                            valid_in.empty() ? nullptr : valid_in.ptr<uint8_t>(y),
                            reinterpret_cast<float*>(xyz->ptr<cv::Vec3f>(y)),
                            valid_out != nullptr ? valid_out->ptr<uint8_t>(y) : nullptr};
  });
}

/// What every run-time call needs once: the projector model and the row kernels.
struct Triangulator::RunContext {
  internal::Distortion proj_dist;
  SolveConstants k;  // points to proj_dist
  RowKernelFn step_kernel, plain_kernel;
  double ray_dx;

  explicit RunContext(const Triangulator& t)
      : proj_dist(t.calibration_.projector.dist),
        k(t.calibration_, t.coordinate_ == ProjectorCoordinate::kColumn, proj_dist, t.options_) {
    const StepModel step_model =
        t.options_.newton_step ? ModelOf(t.calibration_.projector) : StepModel::kNone;
    step_kernel = KernelFor(t.options_.polynomial_degree, step_model);
    plain_kernel = KernelFor(t.options_.polynomial_degree, StepModel::kNone);
    ray_dx = 1.0 / t.calibration_.camera.K(0, 0);
  }
  RunContext(const RunContext&) = delete;
  RunContext& operator=(const RunContext&) = delete;
};

void Triangulator::TriangulateSpan(
    const RunContext& context, int y, int x0, int x1, const TriangulationRow& row) const {
  const PinholeModel& cam = calibration_.camera;
  const SolveConstants& k = context.k;
  const size_t plane_size = static_cast<size_t>(width_) * height_;
  const size_t offset = static_cast<size_t>(y) * width_ + x0;
  RowArgs args{};
  args.width = x1 - x0;
  args.ray_dx = context.ray_dx;
  args.in = row.coord;
  args.valid_in = row.valid_in;
  args.ray_x = table_.data() + kRayX * plane_size + offset;
  args.ray_y = table_.data() + kRayY * plane_size + offset;
  args.mid = table_.data() + kMid * plane_size + offset;
  args.inv_half = table_.data() + kInvHalf * plane_size + offset;
  for (int i = 0; i <= options_.polynomial_degree; ++i) {
    args.coeff[i] = table_.data() + (kCoeff0 + i) * plane_size + offset;
  }
  args.out = row.xyz;
  args.valid_out = row.valid_out;
  args.ray_y_linear = (y - cam.K(1, 2)) / cam.K(1, 1);
  // The linear ray model of column x0 (the kernel counts columns from the span's start).
  args.ray_x0 = (-cam.K(0, 2) - cam.K(0, 1) * args.ray_y_linear) / cam.K(0, 0) + x0 * args.ray_dx;
  (row_steps_[y] != 0 ? context.step_kernel : context.plain_kernel)(k, args);

  // Pixels whose fast path missed the tolerance: bracketed Newton on the full model.
  const auto first = newton_.begin() + newton_row_start_[y];
  const auto last = newton_.begin() + newton_row_start_[y + 1];
  const auto from =
      std::lower_bound(first, last, x0, [](const NewtonPixel& p, int x) { return p.x < x; });
  const bool column = coordinate_ == ProjectorCoordinate::kColumn;
  for (auto it = from; it != last && it->x < x1; ++it) {
    const NewtonPixel& np = *it;
    const int x = np.x - x0;  // position in the span
    const double u = args.in[x];
    const double s = (u - static_cast<double>(args.mid[x])) * static_cast<double>(args.inv_half[x]);
    bool ok = std::abs(s) <= 1.0 && (args.valid_in == nullptr || args.valid_in[x] != 0);
    double z = kNaN;
    const double rx = x * args.ray_dx + args.ray_x0 + static_cast<double>(args.ray_x[x]);
    const double ry = args.ray_y_linear + static_cast<double>(args.ray_y[x]);
    if (ok) {
      const EpipolarCurve curve(
          context.proj_dist, calibration_.projector, column, np.alpha, np.beta);
      auto h = [&](double t) {
        const EpipolarCurve::Sample sm = curve.Eval(t);
        return std::make_pair(sm.f - u, sm.df_dt);
      };
      const double ha = h(np.t_lo).first, hb = h(np.t_hi).first;
      double t;
      if ((ha < 0) != (hb < 0)) {
        t = SolveBracketed(h, np.t_lo, np.t_hi, kNewtonTolerancePx);
      } else {
        t = std::abs(ha) < std::abs(hb) ? np.t_lo : np.t_hi;  // u at the domain edge
      }
      const double ac = k.rc[0] * rx + k.rc[1] * ry + k.rc[2];
      const double az = k.rz[0] * rx + k.rz[1] * ry + k.rz[2];
      z = (k.tc - t * k.tz) / (t * az - ac);
      ok = z >= k.min_depth && z <= k.max_depth;
    }
    const double zz = ok ? z : kNaN;
    args.out[3 * x + 0] = static_cast<float>(zz * rx);
    args.out[3 * x + 1] = static_cast<float>(zz * ry);
    args.out[3 * x + 2] = static_cast<float>(zz);
    if (args.valid_out != nullptr) args.valid_out[x] = ok ? 1 : 0;
  }
}

void Triangulator::TriangulateRows(int row_begin,
                                   int row_end,
                                   const std::function<TriangulationRow(int y)>& rows) const {
  const RunContext context(*this);
  for (int y = row_begin; y < row_end; ++y) TriangulateSpan(context, y, 0, width_, rows(y));
}

void Triangulator::TriangulatePixels(std::span<const int> indices,
                                     std::span<const float> coords,
                                     cv::Mat_<cv::Vec3f>* xyz,
                                     cv::Mat_<uint8_t>* valid_out) const {
  FRINGE_CHECK(xyz != nullptr && xyz->rows == height_ && xyz->cols == width_)
      << "TriangulatePixels: xyz must be " << width_ << "x" << height_;
  FRINGE_CHECK(valid_out == nullptr || (valid_out->rows == height_ && valid_out->cols == width_))
      << "TriangulatePixels: valid_out must be " << width_ << "x" << height_;
  FRINGE_CHECK(indices.size() == coords.size())
      << "TriangulatePixels: " << indices.size() << " indices but " << coords.size()
      << " coordinates";
  const long pixels = static_cast<long>(width_) * height_;
  for (const int index : indices) {
    FRINGE_CHECK(index >= 0 && index < pixels)
        << "TriangulatePixels: pixel index " << index << " outside the " << width_ << "x" << height_
        << " camera";
  }
  ParallelForRows(
      static_cast<int>(indices.size()),
      [&](int begin, int end) {
        const RunContext context(*this);
        for (int i = begin; i < end; ++i) {
          const int y = indices[i] / width_, x = indices[i] % width_;
          uint8_t* valid = valid_out != nullptr ? valid_out->ptr<uint8_t>(y) + x : nullptr;
          TriangulateSpan(context,
                          y,
                          x,
                          x + 1,
                          {&coords[i], nullptr, reinterpret_cast<float*>(&(*xyz)(y, x)), valid});
        }
      },
      256);
}

cv::Mat_<float> Triangulator::RangeDerivative(const cv::Mat_<cv::Vec3f>& xyz) const {
  FRINGE_CHECK(xyz.rows == height_ && xyz.cols == width_)
      << "RangeDerivative: xyz is " << xyz.cols << "x" << xyz.rows << ", the camera " << width_
      << "x" << height_;
  const PinholeModel& proj = calibration_.projector;
  const bool column = coordinate_ == ProjectorCoordinate::kColumn;
  const Eigen::Matrix3d& R = calibration_.R;
  const Eigen::Vector3d& T = calibration_.T;
  const internal::Distortion proj_dist(proj.dist);
  // Gradient of the encoded pixel coordinate w.r.t. the distorted normalized point.
  const Eigen::RowVector2d grad_d = column ? Eigen::RowVector2d(proj.K(0, 0), proj.K(0, 1))
                                           : Eigen::RowVector2d(0.0, proj.K(1, 1));
  cv::Mat_<float> out(height_, width_);
  ParallelForRows(height_, [&](int row_begin, int row_end) {
    for (int y = row_begin; y < row_end; ++y) {
      const cv::Vec3f* in = xyz.ptr<cv::Vec3f>(y);
      float* o = out.ptr<float>(y);
      for (int x = 0; x < width_; ++x) {
        const Eigen::Vector3d p(in[x][0], in[x][1], in[x][2]);
        const double range = p.norm();
        if (!p.allFinite() || !(range > 0)) {
          o[x] = kNaNf;
          continue;
        }
        const Eigen::Vector3d xp = R * p + T;
        const double iz = 1.0 / xp(2);
        const double xn = xp(0) * iz, yn = xp(1) * iz;
        Eigen::Matrix2d j;
        proj_dist.Apply(xn, yn, &j);
        Eigen::Matrix<double, 2, 3> dn;
        dn << iz, 0, -xn * iz, 0, iz, -yn * iz;
        const double du_dr = grad_d * j * dn * (R * (p / range));
        o[x] = du_dr != 0 ? static_cast<float>(1.0 / du_dr) : kNaNf;
      }
    }
  });
  return out;
}

void TriangulateColumnRow(const Calibration& calibration,
                          const cv::Mat_<float>& u,
                          const cv::Mat_<float>& v,
                          const cv::Mat_<uint8_t>& valid_in,
                          cv::Mat_<cv::Vec3f>* xyz,
                          cv::Mat_<uint8_t>* valid_out,
                          const TriangulatorOptions& options) {
  std::string why;
  FRINGE_CHECK(calibration.IsValid(&why)) << "calibration: " << why;
  FRINGE_CHECK(options.IsValid(&why)) << "TriangulatorOptions: " << why;
  FRINGE_CHECK(xyz != nullptr) << "TriangulateColumnRow: xyz";
  const int height = calibration.camera.height, width = calibration.camera.width;
  FRINGE_CHECK(u.rows == height && u.cols == width)
      << "TriangulateColumnRow: u is " << u.cols << "x" << u.rows << ", the camera " << width << "x"
      << height;
  FRINGE_CHECK(v.rows == height && v.cols == width)
      << "TriangulateColumnRow: v is " << v.cols << "x" << v.rows << ", the camera " << width << "x"
      << height;
  FRINGE_CHECK(valid_in.empty() || (valid_in.rows == height && valid_in.cols == width))
      << "TriangulateColumnRow: valid_in is " << valid_in.cols << "x" << valid_in.rows
      << ", the camera " << width << "x" << height;
  xyz->create(height, width);
  if (valid_out != nullptr) valid_out->create(height, width);
  const PinholeModel& cam = calibration.camera;
  const PinholeModel& proj = calibration.projector;
  const internal::Distortion cam_dist(cam.dist), proj_dist(proj.dist);
  const Eigen::Matrix3d Rt = calibration.R.transpose();
  const Eigen::Vector3d centre = calibration.ProjectorCenterInCamera();
  ParallelForRows(height, [&](int row_begin, int row_end) {
    for (int y = row_begin; y < row_end; ++y) {
      const float* pu = u.ptr<float>(y);
      const float* pv = v.ptr<float>(y);
      const uint8_t* pm = valid_in.empty() ? nullptr : valid_in.ptr<uint8_t>(y);
      cv::Vec3f* out = xyz->ptr<cv::Vec3f>(y);
      uint8_t* vo = valid_out != nullptr ? valid_out->ptr<uint8_t>(y) : nullptr;
      for (int x = 0; x < width; ++x) {
        bool ok = (pm == nullptr || pm[x] != 0) && pu[x] >= -0.5 && pu[x] <= proj.width - 0.5 &&
                  pv[x] >= -0.5 && pv[x] <= proj.height - 0.5;
        Eigen::Vector3d point(kNaN, kNaN, kNaN);
        if (ok) {
          const double cyd = (y - cam.K(1, 2)) / cam.K(1, 1);
          const double cxd = (x - cam.K(0, 2) - cam.K(0, 1) * cyd) / cam.K(0, 0);
          const Eigen::Vector2d cr = cam_dist.Invert({cxd, cyd});
          const double pyd = (pv[x] - proj.K(1, 2)) / proj.K(1, 1);
          const double pxd = (pu[x] - proj.K(0, 2) - proj.K(0, 1) * pyd) / proj.K(0, 0);
          const Eigen::Vector2d pr = proj_dist.Invert({pxd, pyd});
          const Eigen::Vector3d r(cr(0), cr(1), 1.0);
          const Eigen::Vector3d d = Rt * Eigen::Vector3d(pr(0), pr(1), 1.0);
          // min |s·r - (centre + t·d)|²: normal equations of [r, -d]·(s, t) = centre.
          const double a = r.dot(r), b = r.dot(d), c = d.dot(d);
          const double rc = r.dot(centre), dc = d.dot(centre);
          const double det = a * c - b * b;
          ok = std::isfinite(det) && det > 1e-12 * a * c;
          if (ok) {
            const double s = (c * rc - b * dc) / det;
            const double t = (b * rc - a * dc) / det;
            point = 0.5 * (s * r + centre + t * d);
            // t is the depth in the projector frame (d has projector z = 1).
            ok = s > 0 && t > kMinProjectorDepthMm && point(2) >= options.min_depth_mm &&
                 point(2) <= options.max_depth_mm;
          }
        }
        if (!ok) point.setConstant(kNaN);
        out[x] = cv::Vec3f(static_cast<float>(point(0)),
                           static_cast<float>(point(1)),
                           static_cast<float>(point(2)));
        if (vo != nullptr) vo[x] = ok ? 1 : 0;
      }
    }
  });
}

}  // namespace fringe
