#include "fringe/mesh/render.h"

#include "fringe/core/error.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace fringe {
namespace {

// Diverging scale: t in [−1, 1] → blue (−1), white (0), red (+1); BGR.
cv::Vec3f Diverging(float t) {
  t = std::clamp(t, -1.0f, 1.0f);
  const cv::Vec3f white(245, 245, 245), red(40, 40, 200), blue(190, 80, 30);
  return t >= 0.0f ? white + t * (red - white) : white + (-t) * (blue - white);
}

std::string Label(double mm, double range) {
  char text[32];
  if (range < 0.1) {
    std::snprintf(text, sizeof(text), "%+.1f um", mm * 1000.0);
  } else {
    std::snprintf(text, sizeof(text), "%+.2f mm", mm);
  }
  return text;
}

}  // namespace

bool DeviationRenderOptions::IsValid(std::string* why) const {
  if (panel_px < 64) return Fail(why, "panel_px must be >= 64, got " + std::to_string(panel_px));
  if (azimuths_deg.empty()) return Fail(why, "azimuths_deg: at least one panel");
  if (!(up.norm() > 0.0) || !(front.norm() > 0.0) ||
      up.cross(front).norm() < 1e-6 * up.norm() * front.norm()) {
    return Fail(why, "up and front must be non-zero and not parallel");
  }
  if (!(range_mm >= 0.0) || !std::isfinite(range_mm)) {
    return Fail(why, "range_mm must be >= 0, got " + std::to_string(range_mm));
  }
  return true;
}

cv::Mat RenderDeviationViews(const SurfaceMesh& mesh,
                             std::span<const float> values,
                             const DeviationRenderOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "render: " << why;
  CheckMesh(mesh, "render");
  if (mesh.triangles.empty()) FRINGE_THROW(InvalidArgumentError) << "render: no triangles";
  if (values.size() != mesh.vertices.size()) {
    FRINGE_THROW(InvalidArgumentError)
        << "render: " << values.size() << " values for " << mesh.vertices.size() << " vertices";
  }
  double range = options.range_mm;
  if (range == 0.0) {
    double sum2 = 0.0;
    long n = 0;
    for (float v : values) {
      if (std::isfinite(v)) sum2 += static_cast<double>(v) * v, ++n;
    }
    range = std::max(1e-3, n > 0 ? 3.0 * std::sqrt(sum2 / n) : 1e-3);
  }
  Eigen::AlignedBox3f box;
  for (const Eigen::Vector3f& v : mesh.vertices) box.extend(v);
  const Eigen::Vector3f centre = box.center();
  float radius = 1e-6f;
  for (const Eigen::Vector3f& v : mesh.vertices) radius = std::max(radius, (v - centre).norm());

  // Screen frame of the viewer: z along the view (towards the object), y down, x = y × z.
  const Eigen::Vector3f up = options.up.normalized().cast<float>();
  const Eigen::Vector3f z = (-options.front).normalized().cast<float>();
  const Eigen::Vector3f y = -(up - up.dot(z) * z).normalized();
  const Eigen::Vector3f x = y.cross(z);

  const int p = options.panel_px;
  const int title_px = options.title.empty() ? 0 : 34;
  const int bar_px = 140;
  const int panels = static_cast<int>(options.azimuths_deg.size());
  cv::Mat image(p + title_px, p * panels + bar_px, CV_8UC3, cv::Scalar(255, 255, 255));
  const float scale = 0.5f * static_cast<float>(p) * 0.95f / radius;
  std::vector<Eigen::Vector3f> screen(mesh.vertices.size());
  cv::Mat_<float> depth(p, p);
  for (int panel = 0; panel < panels; ++panel) {
    const Eigen::Matrix3f turn =
        Eigen::AngleAxisf(static_cast<float>(options.azimuths_deg[panel] * M_PI / 180.0), up)
            .toRotationMatrix();
    for (size_t i = 0; i < mesh.vertices.size(); ++i) {
      const Eigen::Vector3f q = turn * (mesh.vertices[i] - centre);
      screen[i] =
          Eigen::Vector3f(0.5f * p + scale * x.dot(q), 0.5f * p + scale * y.dot(q), z.dot(q));
    }
    depth.setTo(std::numeric_limits<float>::infinity());
    cv::Mat roi = image(cv::Rect(panel * p, title_px, p, p));
    for (const Eigen::Vector3i& t : mesh.triangles) {
      const Eigen::Vector3f& a = screen[t(0)];
      const Eigen::Vector3f& b = screen[t(1)];
      const Eigen::Vector3f& c = screen[t(2)];
      const float area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
      if (std::abs(area) < 1e-12f) continue;
      // Lambert shading with the face normal (two-sided: open scans are seen from behind).
      const Eigen::Vector3f n = (turn * (mesh.vertices[t(1)] - mesh.vertices[t(0)]))
                                    .cross(turn * (mesh.vertices[t(2)] - mesh.vertices[t(0)]))
                                    .normalized();
      const float shade = 0.35f + 0.65f * std::abs(n.dot(z));
      const int x0 = std::max(0, static_cast<int>(std::floor(std::min({a.x(), b.x(), c.x()}))));
      const int x1 = std::min(p - 1, static_cast<int>(std::ceil(std::max({a.x(), b.x(), c.x()}))));
      const int y0 = std::max(0, static_cast<int>(std::floor(std::min({a.y(), b.y(), c.y()}))));
      const int y1 = std::min(p - 1, static_cast<int>(std::ceil(std::max({a.y(), b.y(), c.y()}))));
      for (int py = y0; py <= y1; ++py) {
        for (int px = x0; px <= x1; ++px) {
          const float sx = px + 0.5f, sy = py + 0.5f;
          const float w0 = ((b.x() - sx) * (c.y() - sy) - (b.y() - sy) * (c.x() - sx)) / area;
          const float w1 = ((c.x() - sx) * (a.y() - sy) - (c.y() - sy) * (a.x() - sx)) / area;
          const float w2 = 1.0f - w0 - w1;
          if (w0 < 0.0f || w1 < 0.0f || w2 < 0.0f) continue;
          const float d = w0 * a.z() + w1 * b.z() + w2 * c.z();
          if (d >= depth(py, px)) continue;
          depth(py, px) = d;
          const float v = w0 * values[t(0)] + w1 * values[t(1)] + w2 * values[t(2)];
          const cv::Vec3f colour = std::isfinite(v) ? Diverging(static_cast<float>(v / range))
                                                    : cv::Vec3f(150, 150, 150);
          roi.at<cv::Vec3b>(py, px) = cv::Vec3b(cv::saturate_cast<uint8_t>(colour[0] * shade),
                                                cv::saturate_cast<uint8_t>(colour[1] * shade),
                                                cv::saturate_cast<uint8_t>(colour[2] * shade));
        }
      }
    }
    char angle[32];
    std::snprintf(angle, sizeof(angle), "%.0f deg", options.azimuths_deg[panel]);
    cv::putText(roi,
                angle,
                cv::Point(8, p - 10),
                cv::FONT_HERSHEY_SIMPLEX,
                0.5,
                cv::Scalar(90, 90, 90),
                1,
                cv::LINE_AA);
  }
  // Colour bar.
  const int bx = p * panels + 18, by = title_px + 20, bh = p - 40, bw = 22;
  for (int i = 0; i < bh; ++i) {
    const float t = 1.0f - 2.0f * static_cast<float>(i) / static_cast<float>(bh - 1);
    const cv::Vec3f c = Diverging(t);
    cv::line(image, {bx, by + i}, {bx + bw, by + i}, cv::Scalar(c[0], c[1], c[2]));
  }
  cv::rectangle(image, {bx, by}, {bx + bw, by + bh}, cv::Scalar(80, 80, 80));
  for (int k = 0; k <= 4; ++k) {
    const double value = range * (1.0 - 0.5 * k);
    const int ty = by + static_cast<int>((bh - 1) * 0.25 * k);
    cv::line(image, {bx + bw, ty}, {bx + bw + 4, ty}, cv::Scalar(80, 80, 80));
    cv::putText(image,
                Label(value, range),
                {bx + bw + 6, ty + 4},
                cv::FONT_HERSHEY_SIMPLEX,
                0.38,
                cv::Scalar(40, 40, 40),
                1,
                cv::LINE_AA);
  }
  if (!options.title.empty()) {
    cv::putText(image,
                options.title,
                {10, 23},
                cv::FONT_HERSHEY_SIMPLEX,
                0.6,
                cv::Scalar(30, 30, 30),
                1,
                cv::LINE_AA);
  }
  return image;
}

}  // namespace fringe
