// Our side of bench/unwrap_peers.py: unwraps stacks of raw float32 maps with the spatial
// methods and times them in-process, and renders virtual-scanner wrapped phases with their true
// absolute phase. Raw files are little-endian, row-major, count × rows × cols, no header.
//
//   unwrap_tool unwrap   --input w.f32 --mask m.u8 --rows H --cols W --count N
//                        --methods reliability,multilevel,... --output PREFIX [--repeat R]
//                        [--quality q.f32] [--band-rows B]
//       writes PREFIX_<method>.f32 (NaN = invalid) and prints one JSON line per method and map:
//       {"method": ..., "index": i, "ms": median wall time of R runs, "cpu_ms": median process
//       CPU time (all threads), "residues": n, "regions": n}. --band-rows: band height of
//       the tiled method (SpatialUnwrapOptions::band_rows).
//   unwrap_tool simulate --scene NAME --width W --periods P --steps N --sigma DN --seeds S
//                        --output PREFIX
//       writes PREFIX_wrapped.f32, PREFIX_mask.u8, PREFIX_truth.f32 (absolute phase
//       2π·periods·u/W_p from the exact projector column; NaN where unlit), PREFIX_modulation.f32
//       and prints {"rows": H, "cols": W, "count": S}.
#include "fringe/core/error.h"
#include "fringe/pattern/pattern.h"
#include "fringe/phase/phase_shift.h"
#include "fringe/sim/scene.h"
#include "fringe/sim/simulator.h"
#include "fringe/unwrap/spatial.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iostream>
#include <map>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

namespace fringe {
namespace {

std::map<std::string, std::string> ParseFlags(int argc, char** argv) {
  std::map<std::string, std::string> flags;
  for (int i = 2; i + 1 < argc; i += 2) {
    std::string key = argv[i];
    FRINGE_CHECK(key.rfind("--", 0) == 0) << "expected --flag value, got " << key;
    flags[key.substr(2)] = argv[i + 1];
  }
  return flags;
}

std::string Get(const std::map<std::string, std::string>& flags,
                const std::string& key,
                const std::string& fallback = "") {
  const auto it = flags.find(key);
  if (it != flags.end()) return it->second;
  FRINGE_CHECK(!fallback.empty()) << "missing --" << key;
  return fallback;
}

template <typename T>
std::vector<T> ReadRaw(const std::string& path, size_t count) {
  std::ifstream in(path, std::ios::binary);
  if (!in) FRINGE_THROW(IoError) << path << ": cannot open";
  std::vector<T> data(count);
  in.read(reinterpret_cast<char*>(data.data()), static_cast<std::streamsize>(count * sizeof(T)));
  if (in.gcount() != static_cast<std::streamsize>(count * sizeof(T))) {
    FRINGE_THROW(FormatError) << path << ": expected " << count * sizeof(T) << " bytes";
  }
  return data;
}

void WriteRaw(const std::string& path, const void* data, size_t bytes, std::ofstream* out) {
  if (!out->is_open()) {
    out->open(path, std::ios::binary);
    if (!*out) FRINGE_THROW(IoError) << path << ": cannot write";
  }
  out->write(static_cast<const char*>(data), static_cast<std::streamsize>(bytes));
}

int Unwrap(const std::map<std::string, std::string>& flags) {
  const int rows = std::stoi(Get(flags, "rows")), cols = std::stoi(Get(flags, "cols"));
  const int count = std::stoi(Get(flags, "count"));
  const int repeat = std::stoi(Get(flags, "repeat", "1"));
  const size_t n = static_cast<size_t>(rows) * cols;
  std::vector<float> wrapped = ReadRaw<float>(Get(flags, "input"), n * count);
  std::vector<uint8_t> mask = ReadRaw<uint8_t>(Get(flags, "mask"), n * count);
  std::vector<float> quality;
  if (flags.count("quality")) quality = ReadRaw<float>(flags.at("quality"), n * count);
  std::vector<SpatialMethod> methods;
  std::stringstream list(Get(flags, "methods"));
  for (std::string name; std::getline(list, name, ',');)
    methods.push_back(ParseSpatialMethod(name));
  const std::string prefix = Get(flags, "output");
  for (SpatialMethod method : methods) {
    SpatialUnwrapOptions options;
    options.method = method;
    if (flags.count("band-rows")) options.band_rows = std::stoi(flags.at("band-rows"));
    std::ofstream out;
    for (int i = 0; i < count; ++i) {
      const cv::Mat w(rows, cols, CV_32F, wrapped.data() + i * n);
      const cv::Mat m(rows, cols, CV_8U, mask.data() + i * n);
      const cv::Mat q =
          quality.empty() ? cv::Mat() : cv::Mat(rows, cols, CV_32F, quality.data() + i * n);
      std::vector<double> ms, cpu_ms;
      SpatialUnwrapResult r;
      for (int k = 0; k < repeat; ++k) {
        const auto t0 = std::chrono::steady_clock::now();
        const std::clock_t c0 = std::clock();
        r = UnwrapSpatial(w, m, q, options);
        cpu_ms.push_back(1e3 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
        ms.push_back(
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                .count());
      }
      std::sort(ms.begin(), ms.end());
      std::sort(cpu_ms.begin(), cpu_ms.end());
      WriteRaw(
          prefix + "_" + ToString(method) + ".f32", r.phase.ptr<float>(0), n * sizeof(float), &out);
      std::printf(
          "{\"method\": \"%s\", \"index\": %d, \"ms\": %.4f, \"cpu_ms\": %.4f, "
          "\"residues\": %ld, \"regions\": %d}\n",
          ToString(method),
          i,
          ms[ms.size() / 2],
          cpu_ms[cpu_ms.size() / 2],
          r.residues,
          r.regions);
    }
  }
  return 0;
}

int SimulateScenes(const std::map<std::string, std::string>& flags) {
  Scene scene = MakeBuiltInScene(Get(flags, "scene"));
  scene = WithCameraWidth(scene, std::stoi(Get(flags, "width", "640")));
  scene.sensor.noise_sigma_dn = std::stod(Get(flags, "sigma", "2"));
  const double periods = std::stod(Get(flags, "periods", "32"));
  const int steps = std::stoi(Get(flags, "steps", "4"));
  const int seeds = std::stoi(Get(flags, "seeds", "1"));
  const std::string prefix = Get(flags, "output");
  const std::vector<double> shifts = EqualPhaseShifts(steps);
  std::vector<PatternSpec> patterns;
  for (double s : shifts) patterns.push_back(PatternSpec::Sinusoid(Axis::kX, periods, s));
  TracedScene traced = TraceScene(scene);
  const int rows = traced.ambient_dn.rows, cols = traced.ambient_dn.cols;
  const size_t n = static_cast<size_t>(rows) * cols;
  std::ofstream wrapped_out, mask_out, truth_out, modulation_out;
  cv::Mat_<float> truth(rows, cols, std::numeric_limits<float>::quiet_NaN());
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      if (!traced.truth.lit_visible(y, x)) continue;
      truth(y, x) = static_cast<float>(2 * std::numbers::pi * periods *
                                       traced.projector_uv(y, x)[0] / traced.projector_width);
    }
  }
  for (int s = 0; s < seeds; ++s) {
    traced.seed = 1000 + s;
    std::vector<cv::Mat> images(steps);
    for (int k = 0; k < steps; ++k) ShadePattern(traced, patterns[k], k, &images[k]);
    const WrappedPhase w = ComputeWrappedPhase(images, shifts);
    cv::Mat_<float> phase = w.phase.clone();
    WriteRaw(prefix + "_wrapped.f32", phase.ptr<float>(0), n * sizeof(float), &wrapped_out);
    WriteRaw(prefix + "_mask.u8", w.valid.ptr<uint8_t>(0), n, &mask_out);
    WriteRaw(prefix + "_truth.f32", truth.ptr<float>(0), n * sizeof(float), &truth_out);
    WriteRaw(
        prefix + "_modulation.f32", w.modulation.ptr<float>(0), n * sizeof(float), &modulation_out);
  }
  std::printf("{\"rows\": %d, \"cols\": %d, \"count\": %d}\n", rows, cols, seeds);
  return 0;
}

}  // namespace
}  // namespace fringe

int main(int argc, char** argv) {
  try {
    const std::string mode = argc > 1 ? argv[1] : "";
    const auto flags = fringe::ParseFlags(argc, argv);
    if (mode == "unwrap") return fringe::Unwrap(flags);
    if (mode == "simulate") return fringe::SimulateScenes(flags);
    std::cerr << "usage: unwrap_tool unwrap|simulate --flag value ... (see the file header)\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "unwrap_tool: " << e.what() << "\n";
    return 2;
  }
}
