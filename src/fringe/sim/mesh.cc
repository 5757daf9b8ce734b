#include "fringe/sim/mesh.h"

#include "fringe/core/error.h"

#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <assimp/Importer.hpp>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <numbers>

namespace fringe {
namespace {

// Smooth window: 1 at r <= r0, 0 at r >= r1, raised cosine between (C¹).
double Window(double r, double r0, double r1) {
  if (r <= r0) return 1.0;
  if (r >= r1) return 0.0;
  return 0.5 * (1.0 + std::cos(std::numbers::pi * (r - r0) / (r1 - r0)));
}

double Bump(double x, double y, double cx, double cy, double sx, double sy) {
  const double dx = (x - cx) / sx, dy = (y - cy) / sy;
  return std::exp(-(dx * dx + dy * dy));
}

}  // namespace

bool TriangleMesh::IsValid(std::string* why) const {
  if (triangles.empty()) return Fail(why, "triangles: the mesh has no triangle");
  for (size_t i = 0; i < vertices.size(); ++i) {
    if (!vertices[i].allFinite()) {
      return Fail(why, "vertices[" + std::to_string(i) + "]: must be finite");
    }
  }
  const int n = static_cast<int>(vertices.size());
  for (size_t i = 0; i < triangles.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      const int v = triangles[i][k];
      if (v < 0 || v >= n) {
        return Fail(why,
                    "triangles[" + std::to_string(i) + "]: index " + std::to_string(v) +
                        " outside [0, " + std::to_string(n) + ") vertices");
      }
    }
  }
  if (!normals.empty() && normals.size() != vertices.size()) {
    return Fail(why,
                "normals: " + std::to_string(normals.size()) + " for " +
                    std::to_string(vertices.size()) + " vertices (expected none or one each)");
  }
  if (!uvs.empty() && uvs.size() != vertices.size()) {
    return Fail(why,
                "uvs: " + std::to_string(uvs.size()) + " for " + std::to_string(vertices.size()) +
                    " vertices (expected none or one each)");
  }
  return true;
}

void TriangleMesh::ComputeVertexNormals() {
  std::vector<Eigen::Vector3d> sum(vertices.size(), Eigen::Vector3d::Zero());
  for (const Eigen::Vector3i& t : triangles) {
    const Eigen::Vector3d a = vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = vertices[t[1]].cast<double>();
    const Eigen::Vector3d c = vertices[t[2]].cast<double>();
    const Eigen::Vector3d n = (b - a).cross(c - a);  // length = 2·area: area weighting.
    for (int k = 0; k < 3; ++k) sum[t[k]] += n;
  }
  normals.resize(vertices.size());
  for (size_t i = 0; i < sum.size(); ++i) {
    const double len = sum[i].norm();
    normals[i] = len > 0.0 ? Eigen::Vector3f((sum[i] / len).cast<float>())
                           : Eigen::Vector3f(0.0f, 0.0f, -1.0f);
  }
}

Eigen::AlignedBox3d TriangleMesh::Bounds() const {
  Eigen::AlignedBox3d box;
  for (const Eigen::Vector3f& v : vertices) box.extend(v.cast<double>());
  return box;
}

TriangleMesh ReadMesh(const std::filesystem::path& path) {
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) FRINGE_THROW(IoError) << path.string() << ": cannot open mesh file";
  }
  Assimp::Importer importer;
  const aiScene* scene =
      importer.ReadFile(path.string(),
                        aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                            aiProcess_PreTransformVertices | aiProcess_SortByPType);
  if (scene == nullptr) {
    FRINGE_THROW(FormatError) << path.string() << ": not a readable mesh ("
                              << importer.GetErrorString() << ")";
  }
  TriangleMesh mesh;
  bool all_normals = true, all_uvs = true;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* in = scene->mMeshes[m];
    if (!(in->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
    all_normals = all_normals && in->HasNormals();
    all_uvs = all_uvs && in->HasTextureCoords(0);
  }
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* in = scene->mMeshes[m];
    if (!(in->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
    const int base = static_cast<int>(mesh.vertices.size());
    for (unsigned i = 0; i < in->mNumVertices; ++i) {
      const aiVector3D& v = in->mVertices[i];
      mesh.vertices.emplace_back(v.x, v.y, v.z);
      if (all_normals) {
        const aiVector3D& n = in->mNormals[i];
        mesh.normals.push_back(Eigen::Vector3f(n.x, n.y, n.z).normalized());
      }
      if (all_uvs) {
        const aiVector3D& t = in->mTextureCoords[0][i];
        mesh.uvs.emplace_back(t.x, t.y);
      }
    }
    for (unsigned f = 0; f < in->mNumFaces; ++f) {
      const aiFace& face = in->mFaces[f];
      if (face.mNumIndices != 3) continue;
      mesh.triangles.emplace_back(base + static_cast<int>(face.mIndices[0]),
                                  base + static_cast<int>(face.mIndices[1]),
                                  base + static_cast<int>(face.mIndices[2]));
    }
  }
  if (mesh.triangles.empty()) {
    FRINGE_THROW(FormatError) << path.string() << ": the file holds no triangle";
  }
  if (!all_normals || mesh.normals.size() != mesh.vertices.size()) mesh.ComputeVertexNormals();
  if (!all_uvs) mesh.uvs.clear();
  std::string why;
  if (!mesh.IsValid(&why)) FRINGE_THROW(FormatError) << path.string() << ": " << why;
  return mesh;
}

void WriteMeshPly(const TriangleMesh& mesh, const std::filesystem::path& path) {
  std::ofstream out(path, std::ios::binary);
  if (!out) FRINGE_THROW(IoError) << path.string() << ": cannot write mesh";
  const bool normals = mesh.normals.size() == mesh.vertices.size();
  out << "ply\nformat binary_little_endian 1.0\nelement vertex " << mesh.vertices.size()
      << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (normals) out << "property float nx\nproperty float ny\nproperty float nz\n";
  out << "element face " << mesh.triangles.size()
      << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    out.write(reinterpret_cast<const char*>(mesh.vertices[i].data()), 12);
    if (normals) out.write(reinterpret_cast<const char*>(mesh.normals[i].data()), 12);
  }
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const uint8_t three = 3;
    out.write(reinterpret_cast<const char*>(&three), 1);
    const int32_t idx[3] = {t[0], t[1], t[2]};
    out.write(reinterpret_cast<const char*>(idx), 12);
  }
  if (!out) FRINGE_THROW(IoError) << path.string() << ": error while writing mesh";
}

TriangleMesh MakeSphereMesh(double radius_mm, int min_triangles) {
  FRINGE_CHECK(std::isfinite(radius_mm) && radius_mm > 0.0) << "sphere mesh radius";
  FRINGE_CHECK_GE(min_triangles, 8) << "sphere mesh triangles";
  // A UV sphere of `rings` latitude bands and 2·rings longitude segments has
  // 2·rings·2·(rings − 1) triangles (two caps of fans, quads elsewhere).
  int rings = 2;
  while (4 * rings * (rings - 1) < min_triangles) ++rings;
  const int segments = 2 * rings;
  TriangleMesh mesh;
  mesh.vertices.emplace_back(0.0f, 0.0f, static_cast<float>(-radius_mm));  // pole −z
  for (int r = 1; r < rings; ++r) {
    const double theta = std::numbers::pi * r / rings;
    for (int s = 0; s < segments; ++s) {
      const double phi = 2.0 * std::numbers::pi * s / segments;
      mesh.vertices.emplace_back(static_cast<float>(radius_mm * std::sin(theta) * std::cos(phi)),
                                 static_cast<float>(radius_mm * std::sin(theta) * std::sin(phi)),
                                 static_cast<float>(-radius_mm * std::cos(theta)));
    }
  }
  mesh.vertices.emplace_back(0.0f, 0.0f, static_cast<float>(radius_mm));  // pole +z
  const int last = static_cast<int>(mesh.vertices.size()) - 1;
  auto ring = [&](int r, int s) { return 1 + (r - 1) * segments + (s % segments); };
  for (int s = 0; s < segments; ++s) mesh.triangles.emplace_back(0, ring(1, s + 1), ring(1, s));
  for (int r = 1; r + 1 < rings; ++r) {
    for (int s = 0; s < segments; ++s) {
      mesh.triangles.emplace_back(ring(r, s), ring(r, s + 1), ring(r + 1, s + 1));
      mesh.triangles.emplace_back(ring(r, s), ring(r + 1, s + 1), ring(r + 1, s));
    }
  }
  for (int s = 0; s < segments; ++s) {
    mesh.triangles.emplace_back(last, ring(rings - 1, s), ring(rings - 1, s + 1));
  }
  // Exact normals of the sphere at the vertices.
  for (const Eigen::Vector3f& v : mesh.vertices) mesh.normals.push_back(v.normalized());
  return mesh;
}

TriangleMesh MakeRadialMesh(const std::function<double(const Eigen::Vector3d&)>& radius_mm,
                            int min_triangles) {
  TriangleMesh mesh = MakeSphereMesh(1.0, min_triangles);
  for (Eigen::Vector3f& v : mesh.vertices) {
    const Eigen::Vector3d d = v.cast<double>().normalized();
    const double r = radius_mm(d);
    if (!std::isfinite(r) || !(r > 0.0)) {
      FRINGE_THROW(InvalidArgumentError)
          << "radial mesh: radius " << r << " at direction (" << d.x() << ", " << d.y() << ", "
          << d.z() << "); expected finite and > 0";
    }
    v = (r * d).cast<float>();
  }
  mesh.ComputeVertexNormals();
  return mesh;
}

namespace {

// exp(−|p − c|²/(2 s²)) on the unit sphere's directions, for smooth bumps.
double Bump(const Eigen::Vector3d& d, const Eigen::Vector3d& centre, double width) {
  return std::exp(-(d - centre.normalized()).squaredNorm() / (2.0 * width * width));
}

}  // namespace

double MolarRadiusMm(const Eigen::Vector3d& d) {
  // An ellipsoid 5.5 × 7 × 5 mm (semi-axes x, y, z), the root (y < 0) tapered.
  const double taper = d.y() < 0.0 ? 1.0 - 0.35 * d.y() * d.y() : 1.0;
  const double ex = 5.5 * taper, ey = 7.0, ez = 5.0 * taper;
  double r = 1.0 / std::sqrt(d.x() * d.x() / (ex * ex) + d.y() * d.y() / (ey * ey) +
                             d.z() * d.z() / (ez * ez));
  // Crown (y > 0): four cusps, a mesio-distal fissure between them, a waist (the
  // cemento-enamel junction) below the crown's widest part.
  const double cusps = Bump(d, {0.45, 1.0, 0.4}, 0.22) + Bump(d, {-0.45, 1.0, 0.4}, 0.22) +
                       0.9 * Bump(d, {0.45, 1.0, -0.4}, 0.22) +
                       0.8 * Bump(d, {-0.45, 1.0, -0.4}, 0.22);
  const double fissure = Bump(d, {0.0, 1.0, 0.0}, 0.12) + 0.6 * Bump(d, {0.0, 1.0, 0.35}, 0.1) +
                         0.6 * Bump(d, {0.0, 1.0, -0.35}, 0.1);
  r += 1.0 * cusps - 0.9 * fissure;
  r -= 0.5 * std::exp(-std::pow((d.y() + 0.05) / 0.12, 2.0));  // the waist
  return r;
}

double HeadRadiusMm(const Eigen::Vector3d& d) {
  const double ex = 70.0, ey = 90.0, ez = 85.0;
  double r = 1.0 / std::sqrt(d.x() * d.x() / (ex * ex) + d.y() * d.y() / (ey * ey) +
                             d.z() * d.z() / (ez * ez));
  // The face looks towards −z; y is up.
  r += 22.0 * Bump(d, {0.0, -0.05, -1.0}, 0.09);  // nose
  r += 8.0 * Bump(d, {0.0, -0.25, -1.0}, 0.08);   // tip of the upper lip
  r += 6.0 * Bump(d, {0.0, -0.55, -1.0}, 0.12);   // chin
  r += 5.0 * Bump(d, {0.3, 0.25, -1.0}, 0.10) + 5.0 * Bump(d, {-0.3, 0.25, -1.0}, 0.10);  // brows
  r -= 7.0 * Bump(d, {0.3, 0.12, -1.0}, 0.08) + 7.0 * Bump(d, {-0.3, 0.12, -1.0}, 0.08);  // eyes
  r += 6.0 * Bump(d, {0.55, -0.15, -1.0}, 0.15) + 6.0 * Bump(d, {-0.55, -0.15, -1.0}, 0.15);
  r += 12.0 * Bump(d, {1.0, 0.0, 0.1}, 0.1) + 12.0 * Bump(d, {-1.0, 0.0, 0.1}, 0.1);  // ears
  return r;
}

TriangleMesh MakeHeightFieldMesh(const std::function<double(double, double)>& height_mm,
                                 double x0,
                                 double x1,
                                 double y0,
                                 double y1,
                                 int nx,
                                 int ny) {
  FRINGE_CHECK(nx >= 2 && ny >= 2)
      << "height field grid " << nx << "x" << ny << " (expected >= 2x2)";
  FRINGE_CHECK(x1 > x0 && y1 > y0) << "height field range";
  TriangleMesh mesh;
  mesh.vertices.reserve(static_cast<size_t>(nx) * ny);
  mesh.uvs.reserve(static_cast<size_t>(nx) * ny);
  for (int j = 0; j < ny; ++j) {
    const double y = y0 + (y1 - y0) * j / (ny - 1);
    for (int i = 0; i < nx; ++i) {
      const double x = x0 + (x1 - x0) * i / (nx - 1);
      mesh.vertices.emplace_back(
          static_cast<float>(x), static_cast<float>(y), static_cast<float>(-height_mm(x, y)));
      mesh.uvs.emplace_back(static_cast<float>(i) / (nx - 1), static_cast<float>(j) / (ny - 1));
    }
  }
  // With x right and y down, (b − a) × (c − a) for a = (i, j), b = (i, j + 1), c = (i + 1, j)
  // points to −z: the triangles face a camera looking along +z.
  mesh.triangles.reserve(2 * static_cast<size_t>(nx - 1) * (ny - 1));
  for (int j = 0; j + 1 < ny; ++j) {
    for (int i = 0; i + 1 < nx; ++i) {
      const int a = j * nx + i, b = a + nx, c = a + 1, d = b + 1;
      mesh.triangles.emplace_back(a, b, c);
      mesh.triangles.emplace_back(c, b, d);
    }
  }
  mesh.ComputeVertexNormals();
  return mesh;
}

double FaceHeightMm(double x, double y) {
  // Head: a dome over an ellipse of half axes 75 × 100 mm, (1 − r²)^1.5 profile (C¹ at the
  // rim), 55 mm deep; features fade with (1 − r²)² so they vanish at the rim.
  const double r2 = (x / 75.0) * (x / 75.0) + (y / 100.0) * (y / 100.0);
  if (r2 >= 1.0) return 0.0;
  const double base = 55.0 * std::pow(1.0 - r2, 1.5);
  const double ax = std::abs(x);
  double features = 0.0;
  features += 20.0 * Bump(x, y, 0.0, 8.0, 10.0, 22.0);    // nose
  features += 4.0 * Bump(x, y, 0.0, 24.0, 14.0, 6.0);     // nose tip / nostrils
  features -= 9.0 * Bump(ax, y, 30.0, -20.0, 13.0, 9.0);  // eye sockets
  features += 4.0 * Bump(ax, y, 30.0, -34.0, 18.0, 5.0);  // brows
  features += 6.0 * Bump(ax, y, 40.0, 12.0, 20.0, 18.0);  // cheeks
  features += 4.0 * Bump(x, y, 0.0, 44.0, 18.0, 4.0);     // upper lip
  features += 3.0 * Bump(x, y, 0.0, 53.0, 16.0, 4.0);     // lower lip
  features -= 2.0 * Bump(x, y, 0.0, 48.5, 20.0, 1.8);     // mouth line
  features += 5.0 * Bump(x, y, 0.0, 74.0, 20.0, 10.0);    // chin
  return base + features * (1.0 - r2) * (1.0 - r2);
}

double ToothHeightMm(double x, double y) {
  // Crown footprint: a superellipse of half axes 5 × 5.5 mm (exponent 4); vertical-ish walls
  // from rho = 0.82 to 1 (raised cosine), a 7 mm tall body, four cusps and a fissure.
  const double qx = std::pow(std::abs(x) / 5.0, 4.0), qy = std::pow(std::abs(y) / 5.5, 4.0);
  const double rho = std::pow(qx + qy, 0.25);
  const double w = Window(rho, 0.82, 1.0);
  if (w <= 0.0) return 0.0;
  double top = 6.0;
  top += 1.4 * (Bump(x, y, -2.3, -2.5, 1.9, 1.9) + Bump(x, y, 2.3, -2.5, 1.9, 1.9) +
                Bump(x, y, -2.3, 2.6, 1.9, 1.9) + Bump(x, y, 2.3, 2.6, 1.9, 1.9));
  top -= 0.8 * Bump(x, y, 0.0, 0.0, 0.7, 4.0);  // mesio-distal fissure
  top -= 0.5 * Bump(x, y, 0.0, 0.0, 4.0, 0.7);  // bucco-lingual groove
  return top * w;
}

}  // namespace fringe
