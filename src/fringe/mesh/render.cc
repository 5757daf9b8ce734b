#include "fringe/mesh/render.h"

#include "fringe/core/error.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace fringe {
namespace {

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

// Diverging scale: t in [−1, 1] → blue (−1), white (0), red (+1); BGR.
cv::Vec3f Diverging(float t) {
  t = std::clamp(t, -1.0f, 1.0f);
  const cv::Vec3f white(245, 245, 245), red(40, 40, 200), blue(190, 80, 30);
  return t >= 0.0f ? white + t * (red - white) : white + (-t) * (blue - white);
}

// Piecewise-linear colour along stops (position in [0, 1], BGR).
cv::Vec3f Ramp(float t, std::initializer_list<std::pair<float, cv::Vec3f>> stops) {
  t = std::clamp(t, 0.0f, 1.0f);
  auto previous = *stops.begin();
  for (const auto& stop : stops) {
    if (t <= stop.first) {
      const float span = stop.first - previous.first;
      const float w = span > 0.0f ? (t - previous.first) / span : 1.0f;
      return previous.second + w * (stop.second - previous.second);
    }
    previous = stop;
  }
  return previous.second;
}

// kTolerance: green within ±tolerance; beyond it yellow → orange → red (+) and cyan → blue →
// dark blue (−) at `fraction` = (|v| − tolerance) / (range − tolerance), saturating.
cv::Vec3f Tolerance(double value, double range, double tolerance) {
  const cv::Vec3f green(60, 190, 20);
  if (std::abs(value) <= tolerance) return green;
  const float fraction = static_cast<float>((std::abs(value) - tolerance) / (range - tolerance));
  if (value > 0.0) {
    return Ramp(fraction,
                {{0.0f, cv::Vec3f(40, 235, 215)},   // yellow-green
                 {0.33f, cv::Vec3f(0, 220, 255)},   // yellow
                 {0.66f, cv::Vec3f(0, 130, 255)},   // orange
                 {1.0f, cv::Vec3f(20, 20, 200)}});  // red
  }
  return Ramp(fraction,
              {{0.0f, cv::Vec3f(200, 230, 60)},   // cyan-green
               {0.33f, cv::Vec3f(240, 220, 0)},   // cyan
               {0.66f, cv::Vec3f(230, 110, 0)},   // blue
               {1.0f, cv::Vec3f(140, 20, 10)}});  // dark blue
}

std::string Label(double mm, double range) {
  char text[32];
  if (std::abs(mm) < 1e-12) mm = 0.0;
  if (range < 0.1) {
    std::snprintf(text, sizeof(text), "%+.1f \u00b5m", mm * 1000.0);
    if (mm == 0.0) std::snprintf(text, sizeof(text), "0 \u00b5m");
  } else {
    std::snprintf(text, sizeof(text), "%+.2f mm", mm);
    if (mm == 0.0) std::snprintf(text, sizeof(text), "0 mm");
  }
  return text;
}

double FontScale(double height_px) {
  static const double unit = [] {
    int baseline = 0;
    return static_cast<double>(cv::getTextSize("H", kFont, 1.0, 1, &baseline).height);
  }();
  return height_px / unit;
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

bool DeviationColorScale::IsValid(std::string* why) const {
  if (!(range_mm > 0.0) || !std::isfinite(range_mm)) {
    return Fail(why, "range_mm must be > 0, got " + std::to_string(range_mm));
  }
  if (!(tolerance_mm >= 0.0 && tolerance_mm < range_mm)) {
    return Fail(why, "tolerance_mm must be in [0, range_mm), got " + std::to_string(tolerance_mm));
  }
  return true;
}

cv::Vec3b DeviationColorScale::Color(double value_mm) const {
  if (!std::isfinite(value_mm)) return {150, 150, 150};
  const cv::Vec3f c = palette == DeviationPalette::kDiverging
                          ? Diverging(static_cast<float>(value_mm / range_mm))
                          : Tolerance(value_mm, range_mm, tolerance_mm);
  return {cv::saturate_cast<uint8_t>(c[0]),
          cv::saturate_cast<uint8_t>(c[1]),
          cv::saturate_cast<uint8_t>(c[2])};
}

void DrawDeviationView(const SurfaceMesh& mesh,
                       std::span<const float> values,
                       const DeviationColorScale& scale,
                       const DeviationView& view,
                       cv::Mat* image,
                       std::span<const std::uint8_t> draw) {
  std::string why;
  if (!scale.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "render: " << why;
  CheckMesh(mesh, "render");
  if (values.size() != mesh.vertices.size()) {
    FRINGE_THROW(InvalidArgumentError)
        << "render: " << values.size() << " values for " << mesh.vertices.size() << " vertices";
  }
  if (!draw.empty() && draw.size() != mesh.triangles.size()) {
    FRINGE_THROW(InvalidArgumentError)
        << "render: " << draw.size() << " draw flags for " << mesh.triangles.size() << " triangles";
  }
  if (!(view.front.norm() > 0.0) || !(view.up.norm() > 0.0) ||
      view.up.cross(view.front).norm() < 1e-6 * view.up.norm() * view.front.norm() ||
      !view.centre.allFinite() || !(view.px_per_mm > 0.0) || !std::isfinite(view.px_per_mm)) {
    FRINGE_THROW(InvalidArgumentError)
        << "render: the view needs non-parallel front and up, a finite centre and px_per_mm > 0";
  }
  if (image == nullptr || image->type() != CV_8UC3) {
    FRINGE_THROW(InvalidArgumentError) << "render: the image must be CV_8UC3";
  }
  // Screen frame of the viewer: z along the view (towards the object), y down, x = y × z.
  const Eigen::Vector3f z = (-view.front).normalized().cast<float>();
  const Eigen::Vector3f up = view.up.normalized().cast<float>();
  const Eigen::Vector3f y = -(up - up.dot(z) * z).normalized();
  const Eigen::Vector3f x = y.cross(z);
  const Eigen::Vector3f centre = view.centre.cast<float>();
  const float s = static_cast<float>(view.px_per_mm);
  const int w = image->cols, h = image->rows;
  std::vector<Eigen::Vector3f> screen(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3f q = mesh.vertices[i] - centre;
    screen[i] = Eigen::Vector3f(0.5f * w + s * x.dot(q), 0.5f * h + s * y.dot(q), z.dot(q));
  }
  cv::Mat_<float> depth(h, w, std::numeric_limits<float>::infinity());
  for (size_t k = 0; k < mesh.triangles.size(); ++k) {
    if (!draw.empty() && draw[k] == 0) continue;
    const Eigen::Vector3i& t = mesh.triangles[k];
    const Eigen::Vector3f& a = screen[t(0)];
    const Eigen::Vector3f& b = screen[t(1)];
    const Eigen::Vector3f& c = screen[t(2)];
    const float area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
    if (std::abs(area) < 1e-12f) continue;
    // Lambert shading with the face normal (two-sided: open scans are seen from behind).
    const Eigen::Vector3f n = (mesh.vertices[t(1)] - mesh.vertices[t(0)])
                                  .cross(mesh.vertices[t(2)] - mesh.vertices[t(0)])
                                  .normalized();
    const float shade = 0.35f + 0.65f * std::abs(n.dot(z));
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min({a.x(), b.x(), c.x()}))));
    const int x1 = std::min(w - 1, static_cast<int>(std::ceil(std::max({a.x(), b.x(), c.x()}))));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min({a.y(), b.y(), c.y()}))));
    const int y1 = std::min(h - 1, static_cast<int>(std::ceil(std::max({a.y(), b.y(), c.y()}))));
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
        const cv::Vec3b colour = scale.Color(v);
        image->at<cv::Vec3b>(py, px) = cv::Vec3b(cv::saturate_cast<uint8_t>(colour[0] * shade),
                                                 cv::saturate_cast<uint8_t>(colour[1] * shade),
                                                 cv::saturate_cast<uint8_t>(colour[2] * shade));
      }
    }
  }
}

void DrawDeviationColorBar(const DeviationColorScale& scale, cv::Mat* image, const cv::Rect& bar) {
  std::string why;
  if (!scale.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "render: " << why;
  const int bx = bar.x, by = bar.y, bw = bar.width, bh = bar.height;
  const double range = scale.range_mm;
  const auto row_of = [&](double value) {
    return by + static_cast<int>(std::lround((bh - 1) * 0.5 * (1.0 - value / range)));
  };
  for (int i = 0; i < bh; ++i) {
    const double value = range * (1.0 - 2.0 * static_cast<double>(i) / static_cast<double>(bh - 1));
    const cv::Vec3b c = scale.Color(value);
    cv::line(*image, {bx, by + i}, {bx + bw, by + i}, cv::Scalar(c[0], c[1], c[2]));
  }
  cv::rectangle(*image, {bx, by}, {bx + bw, by + bh}, cv::Scalar(80, 80, 80));
  std::vector<double> ticks = {range, 0.5 * range, 0.0, -0.5 * range, -range};
  if (scale.palette == DeviationPalette::kTolerance && scale.tolerance_mm > 0.0) {
    // ±tolerance replaces ±range/2 when the two labels would overlap.
    const double gap_px = (bh - 1) * 0.5 * std::abs(0.5 * range - scale.tolerance_mm) / range;
    if (gap_px < 14.0) ticks = {range, 0.0, -range};
    ticks.push_back(scale.tolerance_mm);
    ticks.push_back(-scale.tolerance_mm);
    // 0 sits inside the green band; drop it when the band is too narrow for three labels.
    if ((bh - 1) * 0.5 * scale.tolerance_mm / range < 14.0) std::erase(ticks, 0.0);
  }
  const double height = std::clamp(bh / 36.0, 8.0, 11.0);
  for (double value : ticks) {
    const int ty = row_of(value);
    cv::line(*image, {bx + bw, ty}, {bx + bw + 5, ty}, cv::Scalar(80, 80, 80));
    DrawText(image,
             Label(value, range),
             {bx + bw + 8, ty + static_cast<int>(height / 2)},
             height,
             cv::Scalar(40, 40, 40));
  }
}

namespace {

// Walks `text` as DrawText draws it, drawing when `image` is not null; returns the width, px.
int WalkText(cv::Mat* image,
             std::string_view text,
             const cv::Point& origin,
             double height_px,
             const cv::Scalar& color,
             int thickness) {
  const double font_scale = FontScale(height_px);
  cv::Point at = origin;
  std::string run;
  int baseline = 0;
  const auto flush = [&] {
    if (run.empty()) return;
    if (image != nullptr) {
      cv::putText(*image, run, at, kFont, font_scale, color, thickness, cv::LINE_AA);
    }
    at.x += cv::getTextSize(run, kFont, font_scale, thickness, &baseline).width;
    run.clear();
  };
  for (size_t i = 0; i < text.size();) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c < 0x80) {
      run += static_cast<char>(c);
      ++i;
      continue;
    }
    // One UTF-8 sequence: its length from the lead byte, its code point.
    const int length = c >= 0xF0 ? 4 : c >= 0xE0 ? 3 : c >= 0xC0 ? 2 : 1;
    char32_t code = length == 4 ? c & 0x07 : length == 3 ? c & 0x0F : c & 0x1F;
    for (int k = 1; k < length && i + k < text.size(); ++k) {
      code = (code << 6) | (static_cast<unsigned char>(text[i + k]) & 0x3F);
    }
    i += length;
    switch (code) {
      case U'\u2212':  // minus
      case U'\u2013':  // en dash
      case U'\u2014':  // em dash
        run += '-';
        break;
      case U'\u00b1':
        run += "+/-";
        break;
      case U'\u00b7':
        run += '.';
        break;
      case U'\u00b5':  // micro: a u with a descender on its left stem
      case U'\u03bc': {
        flush();
        const cv::Size u = cv::getTextSize("u", kFont, font_scale, thickness, &baseline);
        if (image != nullptr) {
          const int stem = at.x + std::max(1, static_cast<int>(std::lround(0.22 * u.width)));
          cv::putText(*image, "u", at, kFont, font_scale, color, thickness, cv::LINE_AA);
          cv::line(*image,
                   {stem, at.y - u.height / 2},
                   {stem, at.y + static_cast<int>(std::lround(0.4 * height_px))},
                   color,
                   thickness,
                   cv::LINE_AA);
        }
        at.x += u.width;
        break;
      }
      case U'\u00b0': {  // degree: a small raised circle
        flush();
        const int r = std::max(1, static_cast<int>(std::lround(0.16 * height_px)));
        if (image != nullptr) {
          cv::circle(*image,
                     {at.x + r + 1, at.y - static_cast<int>(height_px) + r},
                     r,
                     color,
                     thickness,
                     cv::LINE_AA);
        }
        at.x += 2 * r + 3;
        break;
      }
      default:
        run += '?';
    }
  }
  flush();
  return at.x - origin.x;
}

}  // namespace

void DrawText(cv::Mat* image,
              std::string_view text,
              const cv::Point& origin,
              double height_px,
              const cv::Scalar& color,
              int thickness) {
  WalkText(image, text, origin, height_px, color, thickness);
}

int TextWidth(std::string_view text, double height_px, int thickness) {
  return WalkText(nullptr, text, {0, 0}, height_px, {}, thickness);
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
  DeviationColorScale scale;
  scale.range_mm = range;
  Eigen::AlignedBox3f box;
  for (const Eigen::Vector3f& v : mesh.vertices) box.extend(v);
  const Eigen::Vector3f centre = box.center();
  float radius = 1e-6f;
  for (const Eigen::Vector3f& v : mesh.vertices) radius = std::max(radius, (v - centre).norm());

  const int p = options.panel_px;
  const int title_px = options.title.empty() ? 0 : 34;
  const int bar_px = 140;
  const int panels = static_cast<int>(options.azimuths_deg.size());
  cv::Mat image(p + title_px, p * panels + bar_px, CV_8UC3, cv::Scalar(255, 255, 255));
  DeviationView view;
  view.up = options.up;
  view.centre = centre.cast<double>();
  view.px_per_mm = 0.5 * p * 0.95 / radius;
  for (int panel = 0; panel < panels; ++panel) {
    // The mesh turned about `up` and seen from `front` = the mesh seen from `front` turned back.
    const Eigen::Matrix3d turn =
        Eigen::AngleAxisd(options.azimuths_deg[panel] * M_PI / 180.0, options.up.normalized())
            .toRotationMatrix();
    view.front = turn.transpose() * options.front;
    cv::Mat roi = image(cv::Rect(panel * p, title_px, p, p));
    DrawDeviationView(mesh, values, scale, view, &roi);
    char angle[32];
    std::snprintf(angle, sizeof(angle), "%.0f\u00b0", options.azimuths_deg[panel]);
    DrawText(&roi, angle, cv::Point(8, p - 10), 10.0, cv::Scalar(90, 90, 90));
  }
  DrawDeviationColorBar(scale, &image, cv::Rect(p * panels + 18, title_px + 20, 22, p - 40));
  if (!options.title.empty()) DrawText(&image, options.title, {10, 23}, 13.0, {30, 30, 30});
  return image;
}

}  // namespace fringe
