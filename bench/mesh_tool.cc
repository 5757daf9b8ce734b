// Our side of bench/mesh_peers.py: times the mesh kernels in-process on one XYZ map and
// writes what Open3D's Python then runs on (the same cloud and mesh) and our results to
// compare with.
//
//   mesh_tool --xyz xyz.tiff --output DIR [--repeat 5] [--radius-mm R] [--neighbours 8]
//             [--k 20] [--std 2]
//
// Writes DIR/cloud.ply (the usable pixels, row-major), DIR/mesh.ply (the organized
// triangulation), DIR/inliers_<test>.u8 (one byte per cloud point, 1 = kept) for the
// organized and k-d tree versions of the statistical and radius tests, DIR/taubin.ply (our
// Taubin result), and prints one JSON line per kernel: {"kernel", "ms" (median wall time),
// "cpu_ms", "points", ...}.
#include "fringe/core/error.h"
#include "fringe/io/ply.h"
#include "fringe/mesh/mesh_io.h"
#include "fringe/mesh/organized.h"
#include "fringe/mesh/outliers.h"
#include "fringe/mesh/smooth.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <string>
#include <vector>

namespace fringe {
namespace {

namespace fs = std::filesystem;

std::map<std::string, std::string> ParseFlags(int argc, char** argv) {
  std::map<std::string, std::string> flags;
  for (int i = 1; i + 1 < argc; i += 2) {
    std::string key = argv[i];
    if (key.rfind("--", 0) != 0)
      FRINGE_THROW(InvalidArgumentError) << "expected --flag, got " << key;
    flags[key.substr(2)] = argv[i + 1];
  }
  return flags;
}

struct Timing {
  double ms = 0.0;
  double cpu_ms = 0.0;
};

// Median wall and process-CPU time of `repeat` runs (after one warm-up run).
Timing Time(int repeat, const std::function<void()>& work) {
  work();
  std::vector<double> wall, cpu;
  for (int i = 0; i < repeat; ++i) {
    const auto w0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();
    work();
    cpu.push_back(1000.0 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
    wall.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - w0).count());
  }
  std::sort(wall.begin(), wall.end());
  std::sort(cpu.begin(), cpu.end());
  return {wall[wall.size() / 2], cpu[cpu.size() / 2]};
}

void WriteMask(const std::vector<std::uint8_t>& mask, const fs::path& path) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(mask.data()), static_cast<std::streamsize>(mask.size()));
  if (!out) FRINGE_THROW(IoError) << path.string() << ": cannot write";
}

// The organized inlier map in cloud order (the cloud's pixels).
std::vector<std::uint8_t> InCloudOrder(const cv::Mat& inlier, const SurfaceMesh& cloud) {
  std::vector<std::uint8_t> out(cloud.VertexCount());
  for (std::size_t v = 0; v < out.size(); ++v) {
    out[v] = inlier.at<std::uint8_t>(cloud.pixels[v].y(), cloud.pixels[v].x());
  }
  return out;
}

void Print(const std::string& kernel, const Timing& t, nlohmann::json extra) {
  extra["kernel"] = kernel;
  extra["ms"] = t.ms;
  extra["cpu_ms"] = t.cpu_ms;
  std::cout << extra.dump() << std::endl;
}

int Main(int argc, char** argv) {
  const std::map<std::string, std::string> flags = ParseFlags(argc, argv);
  const auto flag = [&](const std::string& key, const std::string& fallback) {
    const auto it = flags.find(key);
    return it == flags.end() ? fallback : it->second;
  };
  const fs::path output = flag("output", "");
  if (!flags.count("xyz") || output.empty()) {
    FRINGE_THROW(InvalidArgumentError)
        << "usage: mesh_tool --xyz xyz.tiff --output DIR [--repeat N]";
  }
  fs::create_directories(output);
  const int repeat = std::stoi(flag("repeat", "5"));
  OrganizedMap map;
  map.xyz = ReadXyzMap(flags.at("xyz"));
  map.valid = UsablePixels(map);
  const SurfaceMesh cloud = OrganizedMapToCloud(map);
  WriteSurfaceMesh(cloud, output / "cloud.ply");

  // (Each Time() runs before its Print's counts are read: the arguments of one call are not
  // sequenced, so the timing is a statement of its own.)
  SurfaceMesh mesh;
  OrganizedTriangulationSummary tri;
  const Timing triangulation = Time(repeat, [&] { mesh = TriangulateOrganizedMap(map, {}, &tri); });
  Print("organized-triangulation",
        triangulation,
        {{"points", cloud.VertexCount()},
         {"pixels", map.xyz.total()},
         {"triangles", mesh.TriangleCount()}});
  // The streaming form (the mesh and its scratch reused frame after frame, as a live view
  // does): no fresh pages to fault in.
  {
    SurfaceMesh reused;
    OrganizedTriangulationWorkspace workspace;
    const Timing streaming =
        Time(repeat, [&] { TriangulateOrganizedMap(map, {}, &reused, &workspace, &tri); });
    Print("organized-triangulation-reused", streaming, {{"triangles", reused.TriangleCount()}});
  }

  WriteSurfaceMesh(mesh, output / "mesh.ply");

  OutlierOptions statistical;
  statistical.k = std::stoi(flag("k", "20"));
  statistical.std_ratio = std::stod(flag("std", "2"));
  statistical.window_px = std::stoi(flag("window", "0"));
  OutlierOptions radius;
  radius.method = OutlierMethod::kRadius;
  radius.radius_mm = std::stod(flag("radius-mm", "1"));
  radius.min_neighbours = std::stoi(flag("neighbours", "8"));
  for (const auto& [name, options] : {std::pair{std::string("statistical"), statistical},
                                      std::pair{std::string("radius"), radius}}) {
    cv::Mat inlier;
    OutlierSummary summary;
    const Timing organized =
        Time(repeat, [&] { inlier = FindOrganizedInliers(map, options, &summary); });
    Print("organized-" + name,
          organized,
          {{"points", cloud.VertexCount()}, {"removed", summary.removed}});
    WriteMask(InCloudOrder(inlier, cloud), output / ("inliers_organized_" + name + ".u8"));
    std::vector<std::uint8_t> tree;
    const Timing kdtree =
        Time(std::max(1, repeat / 5), [&] { tree = FindInliers(cloud, options, &summary); });
    Print(
        "kdtree-" + name, kdtree, {{"points", cloud.VertexCount()}, {"removed", summary.removed}});
    WriteMask(tree, output / ("inliers_kdtree_" + name + ".u8"));
  }

  SmoothOptions taubin;
  taubin.method = SmoothMethod::kTaubin;
  taubin.iterations = 10;
  SurfaceMesh smoothed;
  // The copy of the input is part of each run (both sides start from the unsmoothed mesh).
  const Timing smoothing = Time(repeat, [&] {
    smoothed = mesh;
    SmoothMesh(&smoothed, taubin);
  });
  Print("taubin-10",
        smoothing,
        {{"vertices", mesh.VertexCount()}, {"triangles", mesh.TriangleCount()}});
  WriteSurfaceMesh(smoothed, output / "taubin.ply");
  return 0;
}

}  // namespace
}  // namespace fringe

int main(int argc, char** argv) {
  try {
    return fringe::Main(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "mesh_tool: " << e.what() << std::endl;
    return 2;
  }
}
