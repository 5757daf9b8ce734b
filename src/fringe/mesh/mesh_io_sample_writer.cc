// Writes a small textured sample mesh in every format WriteSurfaceMesh knows, for
// mesh_io_open3d_test.py to read back with Open3D:
//   mesh_io_sample_writer <folder>
// writes sample_binary.ply, sample_ascii.ply (+ .png), sample.obj (+ .mtl, .png),
// sample_binary.stl and sample_ascii.stl.
//
// The sample (mesh_io_open3d_test.py computes the same values): a 20 × 20 vertex grid, vertex
// (row r, column c) at x = 2c − 19, y = 2r − 19, z = 50 + 0.01 (x² + y²) mm; unit normal
// (−0.02 x, −0.02 y, 1) / |…|; colour RGB (12 r, 12 c, 200); uv ((c + 0.5) / 20,
// (r + 0.5) / 20) into a 20 × 20 texture whose pixel (r, c) has the vertex colour; two
// triangles (a, a + 1, a + 21), (a, a + 21, a + 20) per cell, a = 20 r + c, facing +z.

#include "fringe/core/error.h"
#include "fringe/mesh/mesh_io.h"

#include <cmath>
#include <cstdio>
#include <filesystem>

namespace {

fringe::SurfaceMesh SampleMesh() {
  constexpr int kSize = 20;
  fringe::SurfaceMesh mesh;
  mesh.texture.create(kSize, kSize, CV_8UC3);
  for (int r = 0; r < kSize; ++r) {
    for (int c = 0; c < kSize; ++c) {
      const float x = 2.0f * c - 19.0f;
      const float y = 2.0f * r - 19.0f;
      mesh.vertices.emplace_back(x, y, 50.0f + 0.01f * (x * x + y * y));
      mesh.normals.push_back(Eigen::Vector3f(-0.02f * x, -0.02f * y, 1.0f).normalized());
      const fringe::Rgb8 rgb(12 * r, 12 * c, 200);
      mesh.colors.push_back(rgb);
      mesh.uvs.emplace_back((c + 0.5f) / kSize, (r + 0.5f) / kSize);
      mesh.texture.at<cv::Vec3b>(r, c) = cv::Vec3b(rgb(2), rgb(1), rgb(0));  // BGR
    }
  }
  for (int r = 0; r + 1 < kSize; ++r) {
    for (int c = 0; c + 1 < kSize; ++c) {
      const int a = r * kSize + c;
      mesh.triangles.emplace_back(a, a + 1, a + kSize + 1);
      mesh.triangles.emplace_back(a, a + kSize + 1, a + kSize);
    }
  }
  return mesh;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s <folder>\n", argv[0]);
    return 2;
  }
  try {
    const std::filesystem::path folder = argv[1];
    std::filesystem::create_directories(folder);
    const fringe::SurfaceMesh mesh = SampleMesh();
    fringe::MeshWriteOptions binary;
    fringe::MeshWriteOptions ascii;
    ascii.ascii = true;
    fringe::WriteSurfaceMesh(mesh, folder / "sample_binary.ply", binary);
    fringe::WriteSurfaceMesh(mesh, folder / "sample_ascii.ply", ascii);
    fringe::WriteSurfaceMesh(mesh, folder / "sample.obj");
    fringe::WriteSurfaceMesh(mesh, folder / "sample_binary.stl", binary);
    fringe::WriteSurfaceMesh(mesh, folder / "sample_ascii.stl", ascii);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  return 0;
}
