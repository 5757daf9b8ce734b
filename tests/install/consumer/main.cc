// Decodes closed-form fringes with the installed engine: 4-step x {1, 8, 64} periods along x
// on a 64×48 camera that sees projector column u = 20·x + 10 of a 1280-pixel projector. The
// absolute phase must be Φ = 2π·64·u/1280 at every pixel (no noise: within 1e-3 rad).
#include "fringe/decode/decoder.h"
#include "fringe/pipeline/reconstruct.h"

#include <cmath>
#include <cstdio>
#include <numbers>
#include <vector>

int main() {
  using namespace fringe;
  const int width = 64, height = 48, projector_width = 1280;
  std::vector<PatternSpec> patterns;
  std::vector<cv::Mat> images;
  for (double periods : {1.0, 8.0, 64.0}) {
    for (int k = 0; k < 4; ++k) {
      const double shift = 2.0 * std::numbers::pi * k / 4.0;
      patterns.push_back(PatternSpec::Sinusoid(Axis::kX, periods, shift));
      cv::Mat_<uint8_t> image(height, width);
      for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
          const double u = 20.0 * x + 10.0;
          const double phi = 2.0 * std::numbers::pi * periods * u / projector_width;
          image(y, x) = static_cast<uint8_t>(std::lround(128.0 + 100.0 * std::cos(phi + shift)));
        }
      }
      images.push_back(image);
    }
  }
  const DecodedScan decoded = DecodeAbsolutePhase(images, patterns, cv::Size(projector_width, 800));
  long good = 0;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const double truth = 2.0 * std::numbers::pi * 64.0 * (20.0 * x + 10.0) / projector_width;
      good += decoded.absolute.valid(y, x) && std::abs(decoded.absolute.phase(y, x) - truth) < 1e-3;
    }
  }
  std::printf("decoded %ld of %d pixels to within 1e-3 rad\n", good, width * height);
  // The engine's options compose the decoder's whole.
  ReconstructOptions options;
  options.decode.phase.method = PhaseMethod::kLeastSquares;
  std::string why;
  if (!options.IsValid(&why)) {
    std::printf("options: %s\n", why.c_str());
    return 1;
  }
  return good == width * height ? 0 : 1;
}
