// Our side of bench/merge_peers.py: builds the benchmark view of merge_benchmark.cc (a
// 1280×1024 sphere in front of a tilted plane), writes it as a depth image for Open3D, fuses it
// with our TSDF `repeat` times (a fresh volume each time) and prints the timings and the
// accuracy of the mesh as JSON.
//
//   merge_tool <out_dir> [repeat=5] [threads=0 (all)]
// writes <out_dir>/depth.tiff (float32 z, mm; 0 = none) and <out_dir>/scene.json.
#include "fringe/merge/merge.h"
#include "fringe/merge/merge_test_util.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

namespace {

using fringe::merge_test::PlaneAndSphere;

// Distance of a vertex to the nearer of the scene's two surfaces, mm.
double SceneError(const PlaneAndSphere& s, const Eigen::Vector3d& v) {
  const double sphere = std::abs((v - Eigen::Vector3d(0, 0, s.sphere_z_mm)).norm() - s.radius_mm);
  const double plane =
      std::abs(v.z() - s.plane_z_mm - s.plane_slope * v.x()) / std::hypot(1.0, s.plane_slope);
  return std::min(sphere, plane);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::cerr << "usage: merge_tool <out_dir> [repeat=5] [threads=0]\n";
    return 2;
  }
  const std::filesystem::path out = argv[1];
  const int repeat = argc > 2 ? std::stoi(argv[2]) : 5;
  const int threads = argc > 3 ? std::stoi(argv[3]) : 0;
  std::unique_ptr<tbb::global_control> control;
  if (threads > 0) {
    control = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                    threads);
  }
  std::filesystem::create_directories(out);
  const PlaneAndSphere scene;
  const fringe::MergeView view = fringe::merge_test::PlaneAndSphereView(scene);
  std::vector<cv::Mat> channels;
  cv::split(view.map.xyz, channels);
  cv::imwrite((out / "depth.tiff").string(), channels[2]);

  const fringe::TsdfOptions options =
      fringe::ResolveTsdfOptions(std::span<const fringe::MergeView>(&view, 1), {});
  nlohmann::json result;
  result["voxel_mm"] = options.voxel_mm;
  result["truncation_mm"] = options.truncation_mm;
  std::vector<double> integrate_ms, extract_ms;
  fringe::SurfaceMesh mesh;
  fringe::TsdfReport report;
  for (int i = 0; i < repeat; ++i) {
    fringe::TsdfVolume volume(options);
    volume.Integrate(view);
    integrate_ms.push_back(volume.Report().integrate_ms.at(0));
    const auto start = std::chrono::steady_clock::now();
    mesh = volume.ExtractMesh(&report);
    extract_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
            .count());
  }
  double sum2 = 0.0, max_error = 0.0;
  for (const Eigen::Vector3f& v : mesh.vertices) {
    const double e = SceneError(scene, v.cast<double>());
    sum2 += e * e;
    max_error = std::max(max_error, e);
  }
  result["integrate_ms"] = integrate_ms;
  result["extract_ms"] = extract_ms;
  result["blocks"] = report.blocks;
  result["vertices"] = mesh.VertexCount();
  result["triangles"] = mesh.TriangleCount();
  result["rms_mm"] = std::sqrt(sum2 / std::max<std::size_t>(1, mesh.VertexCount()));
  result["max_mm"] = max_error;
  nlohmann::json scene_json = {{"width", scene.width},
                               {"height", scene.height},
                               {"fx", view.camera.K(0, 0)},
                               {"fy", view.camera.K(1, 1)},
                               {"cx", view.camera.K(0, 2)},
                               {"cy", view.camera.K(1, 2)},
                               {"radius_mm", scene.radius_mm},
                               {"sphere_z_mm", scene.sphere_z_mm},
                               {"plane_z_mm", scene.plane_z_mm},
                               {"plane_slope", scene.plane_slope},
                               {"voxel_mm", options.voxel_mm},
                               {"truncation_mm", options.truncation_mm}};
  std::ofstream(out / "scene.json") << scene_json.dump(2) << "\n";
  std::cout << result.dump() << "\n";
  return 0;
}
