#include "fringe/phase/quality_map.h"

#include "fringe/core/angles.h"
#include "fringe/core/error.h"
#include "fringe/core/names.h"
#include "fringe/core/parallel.h"

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <numbers>
#include <sstream>

namespace fringe {
namespace {

const cv::Mat& Need(const cv::Mat& m, const char* name, const cv::Size& size) {
  FRINGE_CHECK(!m.empty()) << "ComputeQualityMap: " << name << " is needed and empty";
  FRINGE_CHECK(m.type() == CV_32FC1)
      << "ComputeQualityMap: " << name << " must be CV_32FC1 (got type " << m.type() << ")";
  FRINGE_CHECK(size.width == 0 || m.size() == size)
      << "ComputeQualityMap: " << name << " is " << m.cols << "x" << m.rows << ", expected "
      << size.width << "x" << size.height;
  return m;
}

// 1 where `valid` (or everything when empty) and every needed map is finite.
cv::Mat_<uint8_t> Mask(const cv::Mat& valid,
                       std::initializer_list<const cv::Mat*> maps,
                       const cv::Size& size) {
  cv::Mat_<uint8_t> mask(size, uint8_t{1});
  if (!valid.empty()) {
    FRINGE_CHECK(valid.type() == CV_8UC1 && valid.size() == size)
        << "ComputeQualityMap: valid must be CV_8UC1 of size " << size.width << "x" << size.height;
    mask.setTo(0, valid == 0);
  }
  for (const cv::Mat* m : maps) {
    for (int y = 0; y < size.height; ++y) {
      const float* r = m->ptr<float>(y);
      uint8_t* o = mask[y];
      for (int x = 0; x < size.width; ++x) o[x] &= std::isfinite(r[x]) ? 1 : 0;
    }
  }
  return mask;
}

cv::Mat_<float> PhaseDerivativeVariance(const cv::Mat& phase,
                                        const cv::Mat_<uint8_t>& mask,
                                        int window) {
  const int rows = phase.rows, cols = phase.cols;
  // Wrapped differences to the right / down neighbour (0 and weight 0 where a pixel is
  // invalid), their squares and counts, box-summed over the window.
  cv::Mat_<float> dx(rows, cols, 0.0f), dy(rows, cols, 0.0f), wx(rows, cols, 0.0f),
      wy(rows, cols, 0.0f);
  for (int y = 0; y < rows; ++y) {
    const float* p = phase.ptr<float>(y);
    const float* pd = y + 1 < rows ? phase.ptr<float>(y + 1) : nullptr;
    for (int x = 0; x < cols; ++x) {
      if (!mask(y, x)) continue;
      if (x + 1 < cols && mask(y, x + 1)) {
        dx(y, x) = WrapAngleFast(p[x + 1] - p[x]);
        wx(y, x) = 1.0f;
      }
      if (pd != nullptr && mask(y + 1, x)) {
        dy(y, x) = WrapAngleFast(pd[x] - p[x]);
        wy(y, x) = 1.0f;
      }
    }
  }
  const cv::Size k(window, window);
  auto box = [&](const cv::Mat& in) {
    cv::Mat out;
    cv::boxFilter(in, out, CV_32F, k, cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
    return cv::Mat_<float>(out);
  };
  const cv::Mat_<float> sx = box(dx), sy = box(dy), nx = box(wx), ny = box(wy);
  const cv::Mat_<float> qx = box(dx.mul(dx)), qy = box(dy.mul(dy));
  cv::Mat_<float> out(rows, cols, 0.0f);
  const float inv_k2 = 1.0f / (window * window);
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      if (!mask(y, x)) continue;
      // Σ(d - mean)² = Σd² - (Σd)²/n.
      const float vx = nx(y, x) > 0 ? std::max(0.0f, qx(y, x) - sx(y, x) * sx(y, x) / nx(y, x)) : 0;
      const float vy = ny(y, x) > 0 ? std::max(0.0f, qy(y, x) - sy(y, x) * sy(y, x) / ny(y, x)) : 0;
      out(y, x) = 1.0f / (1.0f + (std::sqrt(vx) + std::sqrt(vy)) * inv_k2);
    }
  }
  return out;
}

cv::Mat_<float> SecondDifference(const cv::Mat& phase, const cv::Mat_<uint8_t>& mask) {
  // Same definition as fringe::SecondDifferenceReliability (unwrap module, which the phase
  // module does not depend on); quality_map_test checks that both agree.
  const int rows = phase.rows, cols = phase.cols;
  cv::Mat_<float> out(rows, cols, 0.0f);
  ParallelForRows(rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      for (int x = 0; x < cols; ++x) {
        if (!mask(y, x)) continue;
        const float c = WrapAngleFast(phase.at<float>(y, x));
        float sum = 0.0f;
        int count = 0;
        auto ok = [&](int yy, int xx) {
          return yy >= 0 && xx >= 0 && yy < rows && xx < cols && mask(yy, xx);
        };
        auto add = [&](int ya, int xa, int yb, int xb) {
          if (!ok(ya, xa) || !ok(yb, xb)) return;
          const float d = WrapAngleFast(WrapAngleFast(phase.at<float>(ya, xa)) - c) -
                          WrapAngleFast(c - WrapAngleFast(phase.at<float>(yb, xb)));
          sum += d * d;
          ++count;
        };
        add(y, x - 1, y, x + 1);
        add(y - 1, x, y + 1, x);
        add(y - 1, x - 1, y + 1, x + 1);
        add(y - 1, x + 1, y + 1, x - 1);
        if (count == 0) continue;
        const float d2 = count == 4 ? sum : 1e4f * (1.0f + sum * 4.0f / count);
        out(y, x) = d2 > 1e-12f ? 1.0f / std::sqrt(d2) : 1e6f;
      }
    }
  });
  return out;
}

}  // namespace

namespace {

constexpr NamedValue<QualityMapKind> kQualityMapNames[] = {
    {QualityMapKind::kModulation, "modulation"},
    {QualityMapKind::kModulationOverNoise, "snr"},
    {QualityMapKind::kPhaseDerivativeVariance, "pdv"},
    {QualityMapKind::kSecondDifference, "second-difference"}};

}  // namespace

const char* ToString(QualityMapKind kind) { return NameOf(kQualityMapNames, kind); }

std::vector<QualityMapKind> AllQualityMapKinds() { return AllValues(kQualityMapNames); }

QualityMapKind ParseQualityMapKind(const std::string& name) {
  return ParseName(kQualityMapNames, name, "quality map");
}

bool QualityMapOptions::IsValid(std::string* why) const {
  std::ostringstream s;
  if (window < 3 || window % 2 == 0) {
    s << "window = " << window << ", expected an odd value >= 3";
  } else if (!(read_noise >= 0.0 && shot_gain >= 0.0 && std::isfinite(read_noise) &&
               std::isfinite(shot_gain)) ||
             (read_noise == 0.0 && shot_gain == 0.0)) {
    s << "read_noise = " << read_noise << ", shot_gain = " << shot_gain
      << ", expected finite values >= 0, not both 0";
  } else {
    return true;
  }
  if (why != nullptr) *why = s.str();
  return false;
}

cv::Mat_<float> ComputeQualityMap(const QualityInputs& in, const QualityMapOptions& options) {
  std::string why;
  FRINGE_CHECK(options.IsValid(&why)) << "ComputeQualityMap: invalid options: " << why;
  switch (options.kind) {
    case QualityMapKind::kModulation:
    case QualityMapKind::kModulationOverNoise: {
      const cv::Mat& b = Need(in.modulation, "modulation", {});
      const bool shot =
          options.kind == QualityMapKind::kModulationOverNoise && options.shot_gain > 0;
      const cv::Mat& a = shot ? Need(in.offset, "offset", b.size()) : b;
      const cv::Mat_<uint8_t> mask = Mask(in.valid, {&b, &a}, b.size());
      cv::Mat_<float> out(b.size(), 0.0f);
      const float read2 = static_cast<float>(options.read_noise * options.read_noise);
      const float gain = static_cast<float>(options.shot_gain);
      const bool over_noise = options.kind == QualityMapKind::kModulationOverNoise;
      ParallelForRows(b.rows, [&](int y0, int y1) {
        for (int y = y0; y < y1; ++y) {
          const float* br = b.ptr<float>(y);
          const float* ar = a.ptr<float>(y);
          for (int x = 0; x < b.cols; ++x) {
            if (!mask(y, x)) continue;
            const float q = std::max(0.0f, br[x]);
            out(y, x) = over_noise ? q / std::sqrt(read2 + gain * std::max(0.0f, ar[x])) : q;
          }
        }
      });
      return out;
    }
    case QualityMapKind::kPhaseDerivativeVariance: {
      const cv::Mat& p = Need(in.phase, "phase", {});
      return PhaseDerivativeVariance(p, Mask(in.valid, {&p}, p.size()), options.window);
    }
    case QualityMapKind::kSecondDifference: {
      const cv::Mat& p = Need(in.phase, "phase", {});
      return SecondDifference(p, Mask(in.valid, {&p}, p.size()));
    }
  }
  FRINGE_THROW(InvalidArgumentError) << "ComputeQualityMap: unknown kind";
}

}  // namespace fringe
