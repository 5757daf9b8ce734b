// STL, binary and ASCII (3D Systems' StereoLithography Interface Specification, 1989).

#include "fringe/core/error.h"
#include "fringe/mesh/mesh_io_internal.h"

#include <array>
#include <cctype>
#include <cstdint>
#include <limits>

namespace fringe::mesh_internal {
namespace {

constexpr std::size_t kBinaryHeader = 84;    // 80 bytes of text + uint32 triangle count
constexpr std::size_t kBinaryTriangle = 50;  // normal, 3 vertices (float32), uint16 attribute

bool StartsWithSolid(std::string_view bytes) {
  std::size_t i = 0;
  while (i < bytes.size() && std::isspace(static_cast<unsigned char>(bytes[i]))) ++i;
  return bytes.compare(i, 5, "solid") == 0;
}

// A little-endian 4-byte value.
template <typename T>
T LoadLittleEndian(const char* bytes) {
  static_assert(sizeof(T) == 4);
  char little[4];
  std::memcpy(little, bytes, 4);
  if constexpr (std::endian::native != std::endian::little) std::reverse(little, little + 4);
  T value;
  std::memcpy(&value, little, 4);
  return value;
}

// 3 · #T corner positions of a binary STL.
std::vector<Eigen::Vector3f> ReadBinaryCorners(std::string_view bytes,
                                               std::uint64_t count,
                                               const std::string& file) {
  const std::uint64_t complete = (bytes.size() - kBinaryHeader) / kBinaryTriangle;
  if (complete < count) {
    FRINGE_THROW(FormatError) << file << ": truncated at triangle " << complete << " of " << count;
  }
  std::vector<Eigen::Vector3f> corners(3 * count);
  const char* base = bytes.data() + kBinaryHeader;
  tbb::parallel_for(std::uint64_t{0}, count, [&](std::uint64_t t) {
    const char* record = base + t * kBinaryTriangle + 12;  // skip the stored normal
    for (int k = 0; k < 3; ++k) {
      for (int c = 0; c < 3; ++c)
        corners[3 * t + k](c) = LoadLittleEndian<float>(record + 12 * k + 4 * c);
    }
  });
  return corners;
}

std::vector<Eigen::Vector3f> ReadAsciiCorners(std::string_view bytes, const std::string& file) {
  enum class State { kOutside, kSolid, kFacet, kLoop };
  State state = State::kOutside;
  std::vector<Eigen::Vector3f> corners;
  std::vector<std::string_view> words;
  int loop_vertices = 0;
  int line_number = 0;
  std::size_t pos = 0;
  auto bad = [&](const std::string& why) {
    FRINGE_THROW(FormatError) << file << ": line " << line_number << ": " << why;
  };
  while (pos < bytes.size()) {
    std::size_t end = bytes.find('\n', pos);
    if (end == std::string_view::npos) end = bytes.size();
    const std::string_view line = bytes.substr(pos, end - pos);
    pos = end + 1;
    ++line_number;
    words.clear();
    for (std::size_t i = 0; i < line.size();) {
      while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
      const std::size_t start = i;
      while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i]))) ++i;
      if (i > start) words.push_back(line.substr(start, i - start));
    }
    if (words.empty()) continue;
    const std::string_view keyword = words[0];
    switch (state) {
      case State::kOutside:
        if (keyword != "solid") bad("expected \"solid\"");
        state = State::kSolid;
        break;
      case State::kSolid:
        if (keyword == "endsolid") {
          state = State::kOutside;
        } else if (keyword == "facet") {
          state = State::kFacet;
        } else {
          bad("expected \"facet normal nx ny nz\" or \"endsolid\"");
        }
        break;
      case State::kFacet:
        if (keyword == "outer") {
          state = State::kLoop;
          loop_vertices = 0;
        } else if (keyword == "endfacet") {
          state = State::kSolid;
        } else {
          bad("expected \"outer loop\" or \"endfacet\"");
        }
        break;
      case State::kLoop:
        if (keyword == "vertex") {
          if (words.size() != 4) bad("expected \"vertex x y z\"");
          Eigen::Vector3f p;
          for (int c = 0; c < 3; ++c) {
            const std::string_view word = words[1 + c];
            if (!ParseNumber(word.data(), word.data() + word.size(), &p(c))) {
              bad("not a number: \"" + std::string(word.substr(0, 32)) + "\"");
            }
          }
          if (++loop_vertices > 3) bad("a facet with more than 3 vertices");
          corners.push_back(p);
        } else if (keyword == "endloop") {
          if (loop_vertices != 3) {
            bad("a facet with " + std::to_string(loop_vertices) + " vertices (expected 3)");
          }
          state = State::kFacet;
        } else {
          bad("expected \"vertex x y z\" or \"endloop\"");
        }
        break;
    }
  }
  if (state == State::kFacet || state == State::kLoop) {
    FRINGE_THROW(FormatError) << file << ": truncated at triangle " << corners.size() / 3
                              << " (the file ends inside a facet)";
  }
  return corners;
}

// Welds exactly equal corner positions (+0 and −0 alike) into vertices numbered in order of
// first appearance; drops the triangles that welding leaves with a repeated vertex. An
// open-addressing hash table of first corners (load <= 1/2) is sequential but deterministic,
// and read a 2.4 M-triangle STL in 1.0 s where a parallel sort on two cores took 2.5 s.
SurfaceMesh Weld(const std::vector<Eigen::Vector3f>& corners) {
  const std::size_t n = corners.size();
  std::vector<std::array<std::uint32_t, 3>> bits(n);
  tbb::parallel_for(std::size_t{0}, n, [&](std::size_t i) {
    for (int c = 0; c < 3; ++c) {
      const float value = corners[i](c) + 0.0f;  // −0 + 0 = +0
      std::memcpy(&bits[i][c], &value, 4);
    }
  });
  std::size_t slots = 16;
  while (slots < 2 * n) slots *= 2;
  const std::size_t mask = slots - 1;
  constexpr std::uint32_t kEmpty = 0xffffffffu;
  std::vector<std::uint32_t> table(slots, kEmpty);  // the vertex in that slot
  std::vector<std::uint32_t> first_corner;          // per vertex
  first_corner.reserve(n);
  std::vector<int> index(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::array<std::uint32_t, 3>& key = bits[i];
    // 64-bit mix of the 96 key bits (the multipliers of xxHash's PRIME64_1 and _2).
    std::uint64_t h = (static_cast<std::uint64_t>(key[0]) << 32 | key[1]) * 0x9E3779B185EBCA87ull;
    h ^= (h >> 29) ^ (key[2] * 0xC2B2AE3D27D4EB4Full);
    h ^= h >> 32;
    std::size_t slot = h & mask;
    while (true) {
      const std::uint32_t vertex = table[slot];
      if (vertex == kEmpty) {
        table[slot] = static_cast<std::uint32_t>(first_corner.size());
        index[i] = static_cast<int>(first_corner.size());
        first_corner.push_back(static_cast<std::uint32_t>(i));
        break;
      }
      if (bits[first_corner[vertex]] == key) {
        index[i] = static_cast<int>(vertex);
        break;
      }
      slot = (slot + 1) & mask;
    }
  }
  SurfaceMesh mesh;
  mesh.vertices.resize(first_corner.size());
  for (std::size_t v = 0; v < first_corner.size(); ++v) mesh.vertices[v] = corners[first_corner[v]];
  mesh.triangles.reserve(n / 3);
  for (std::size_t t = 0; t < n / 3; ++t) {
    const Eigen::Vector3i f(index[3 * t], index[3 * t + 1], index[3 * t + 2]);
    if (f(0) != f(1) && f(1) != f(2) && f(0) != f(2)) mesh.triangles.push_back(f);
  }
  return mesh;
}

}  // namespace

SurfaceMesh ReadStlMesh(std::string_view bytes, const std::string& file) {
  std::vector<Eigen::Vector3f> corners;
  std::uint64_t count = 0;
  if (bytes.size() >= kBinaryHeader) {
    count = LoadLittleEndian<std::uint32_t>(bytes.data() + 80);
  }
  const bool binary_size =
      bytes.size() >= kBinaryHeader && bytes.size() == kBinaryHeader + kBinaryTriangle * count;
  if (!binary_size && StartsWithSolid(bytes)) {
    corners = ReadAsciiCorners(bytes, file);
  } else if (bytes.size() < kBinaryHeader) {
    FRINGE_THROW(FormatError) << file
                              << ": not an STL file (no \"solid\" line, and shorter than the "
                                 "84-byte binary header)";
  } else {
    // Bytes after the last triangle (some writers pad) are ignored.
    corners = ReadBinaryCorners(bytes, count, file);
  }
  if (corners.empty()) FRINGE_THROW(FormatError) << file << ": no vertices";
  if (corners.size() > static_cast<std::size_t>(std::numeric_limits<int>::max())) {
    FRINGE_THROW(FormatError) << file << ": " << corners.size() / 3 << " triangles are too many";
  }
  return Weld(corners);
}

void WriteStlMesh(const SurfaceMesh& mesh,
                  const std::filesystem::path& path,
                  const MeshWriteOptions& options) {
  if (!mesh.HasTriangles()) {
    FRINGE_THROW(InvalidArgumentError)
        << path.string()
        << ": STL holds triangles; this mesh has none (write .ply for a point cloud)";
  }
  const std::vector<Eigen::Vector3f> normals = ComputeFaceNormals(mesh);
  const std::size_t count = mesh.triangles.size();
  if (count > std::numeric_limits<std::uint32_t>::max()) {
    FRINGE_THROW(InvalidArgumentError)
        << path.string() << ": " << count << " triangles are more than binary STL can count";
  }
  OutputFile out(path);
  if (options.ascii) {
    out.Write("solid fringe\n");
    WriteLines(&out, count, [&](std::size_t t, std::string* text) {
      *text += "facet normal";
      for (int c = 0; c < 3; ++c) {
        *text += ' ';
        AppendNumber(text, normals[t](c));
      }
      *text += "\n  outer loop\n";
      for (int k = 0; k < 3; ++k) {
        *text += "    vertex";
        for (int c = 0; c < 3; ++c) {
          *text += ' ';
          AppendNumber(text, mesh.vertices[mesh.triangles[t](k)](c));
        }
        *text += '\n';
      }
      *text += "  endloop\nendfacet\n";
    });
    out.Write("endsolid fringe\n");
  } else {
    std::string header(kBinaryHeader, '\0');
    std::memcpy(header.data(), "fringe", 6);  // must not start with "solid"
    PutLittleEndian(header.data() + 80, static_cast<std::uint32_t>(count));
    out.Write(header);
    WriteRecords(&out, count, kBinaryTriangle, [&](std::size_t t, char* w) {
      for (int c = 0; c < 3; ++c) PutLittleEndian(w + 4 * c, normals[t](c));
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3f& p = mesh.vertices[mesh.triangles[t](k)];
        for (int c = 0; c < 3; ++c) PutLittleEndian(w + 12 + 12 * k + 4 * c, p(c));
      }
      w[48] = 0;
      w[49] = 0;
    });
  }
  out.Close();
}

}  // namespace fringe::mesh_internal
