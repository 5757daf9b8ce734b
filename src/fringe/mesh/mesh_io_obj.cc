// Wavefront OBJ with its MTL material file (the formats as MeshLab, Blender and
// tinyobjloader, which Open3D uses, read them).

#include "fringe/core/error.h"
#include "fringe/mesh/mesh_io_internal.h"

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <unordered_map>

namespace fringe::mesh_internal {
namespace {

constexpr const char* kMaterialName = "material_0";

// Lines of a text file with their numbers; '#' comments and trailing '\r' removed.
class LineReader {
 public:
  explicit LineReader(std::string_view bytes) : bytes_(bytes) {}

  bool Next(std::string_view* line) {
    if (pos_ >= bytes_.size()) return false;
    std::size_t end = bytes_.find('\n', pos_);
    if (end == std::string_view::npos) end = bytes_.size();
    *line = bytes_.substr(pos_, end - pos_);
    pos_ = end + 1;
    ++number_;
    const std::size_t hash = line->find('#');
    if (hash != std::string_view::npos) *line = line->substr(0, hash);
    if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
    return true;
  }
  int number() const { return number_; }

 private:
  std::string_view bytes_;
  std::size_t pos_ = 0;
  int number_ = 0;
};

void SplitWords(std::string_view line, std::vector<std::string_view>* words) {
  words->clear();
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    const std::size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
    if (i > start) words->push_back(line.substr(start, i - start));
  }
}

// The rest of `line` after its first word, trimmed (a file name may hold spaces).
std::string_view RestOfLine(std::string_view line, std::string_view first_word) {
  std::string_view rest = line.substr(line.find(first_word) + first_word.size());
  while (!rest.empty() && (rest.front() == ' ' || rest.front() == '\t')) rest.remove_prefix(1);
  while (!rest.empty() && (rest.back() == ' ' || rest.back() == '\t')) rest.remove_suffix(1);
  return rest;
}

// One face corner: 0-based indices into the v, vt and vn lists; -1 = not given.
struct Corner {
  int v = -1;
  int vt = -1;
  int vn = -1;
};

class ObjParser {
 public:
  explicit ObjParser(const std::string& file) : file_(file) {}

  [[noreturn]] void Bad(const std::string& why) const {
    FRINGE_THROW(FormatError) << file_ << ": line " << line_ << ": " << why;
  }

  template <typename T>
  T Number(std::string_view word) const {
    T value{};
    if (!ParseNumber(word.data(), word.data() + word.size(), &value)) {
      Bad("not a number: \"" + std::string(word.substr(0, 32)) + "\"");
    }
    return value;
  }

  // A 1-based or negative (relative) OBJ index into a list of `count` entries, 0-based.
  int Index(std::string_view word, std::size_t count, const char* what) const {
    const int index = Number<int>(word);
    const long long resolved = index < 0 ? static_cast<long long>(count) + index : index - 1LL;
    if (index == 0 || resolved < 0 || resolved >= static_cast<long long>(count)) {
      Bad(std::string(what) + " index " + std::to_string(index) + " out of range (" +
          std::to_string(count) + " defined so far)");
    }
    return static_cast<int>(resolved);
  }

  Corner ParseCorner(std::string_view word) const {
    Corner corner;
    const std::size_t slash1 = word.find('/');
    corner.v = Index(word.substr(0, slash1), positions.size(), "vertex");
    if (slash1 == std::string_view::npos) return corner;
    const std::string_view rest = word.substr(slash1 + 1);
    const std::size_t slash2 = rest.find('/');
    const std::string_view vt = rest.substr(0, slash2);
    if (!vt.empty()) corner.vt = Index(vt, uvs.size(), "texture coordinate");
    if (slash2 != std::string_view::npos) {
      corner.vn = Index(rest.substr(slash2 + 1), normals.size(), "normal");
    }
    return corner;
  }

  void ParseLine(std::string_view line, int number, const std::vector<std::string_view>& words) {
    line_ = number;
    const std::string_view keyword = words[0];
    if (keyword == "v") {
      if (words.size() != 4 && words.size() != 5 && words.size() != 7) {
        Bad("expected \"v x y z [w]\" or \"v x y z r g b\"");
      }
      positions.emplace_back(
          Number<float>(words[1]), Number<float>(words[2]), Number<float>(words[3]));
      if (words.size() == 7) {
        Rgb8 color;
        for (int c = 0; c < 3; ++c) {
          // MeshLab's extension: r g b in 0..1.
          const double value = Number<double>(words[4 + c]) * 255.0;
          color(c) = !(value > 0.0)   ? 0
                     : value >= 255.0 ? 255
                                      : static_cast<std::uint8_t>(std::lround(value));
        }
        colors.push_back(color);
      }
    } else if (keyword == "vt") {
      if (words.size() < 2 || words.size() > 4) Bad("expected \"vt u [v [w]]\"");
      // The file's v grows upwards, SurfaceMesh's downwards. 1 − v in double is exact for
      // every float v of magnitude >= 2^-29 (and 0), so a written file reads back bit-exact.
      const double v = words.size() >= 3 ? Number<double>(words[2]) : 0.0;
      uvs.emplace_back(Number<float>(words[1]), static_cast<float>(1.0 - v));
    } else if (keyword == "vn") {
      if (words.size() != 4) Bad("expected \"vn x y z\"");
      normals.emplace_back(
          Number<float>(words[1]), Number<float>(words[2]), Number<float>(words[3]));
    } else if (keyword == "f") {
      if (words.size() < 4) Bad("a face needs at least 3 vertices");
      const Corner first = ParseCorner(words[1]);
      Corner previous = ParseCorner(words[2]);
      for (std::size_t k = 3; k < words.size(); ++k) {  // fan triangulation
        const Corner next = ParseCorner(words[k]);
        corners.push_back({first, previous, next});
        previous = next;
      }
    } else if (keyword == "mtllib") {
      if (words.size() < 2) Bad("expected \"mtllib <file>\"");
      libraries.emplace_back(RestOfLine(line, keyword));
    }
    // Anything else (o, g, s, usemtl, l, p, curves) does not change a SurfaceMesh.
  }

  std::vector<Eigen::Vector3f> positions;
  std::vector<Rgb8> colors;
  std::vector<Eigen::Vector2f> uvs;  // image convention already
  std::vector<Eigen::Vector3f> normals;
  std::vector<std::array<Corner, 3>> corners;  // per triangle
  std::vector<std::string> libraries;

 private:
  const std::string& file_;
  int line_ = 0;
};

// The first map_Kd of the material libraries, or empty. Throws FormatError naming a missing
// library.
std::filesystem::path FindTexture(const std::vector<std::string>& libraries,
                                  const std::filesystem::path& folder,
                                  const std::string& file) {
  std::vector<std::string_view> words;
  for (const std::string& library : libraries) {
    const std::filesystem::path mtl = folder / library;
    std::error_code ec;
    if (!std::filesystem::is_regular_file(mtl, ec)) {
      FRINGE_THROW(FormatError) << file << ": material library \"" << mtl.string()
                                << "\" does not exist";
    }
    const FileBytes bytes = ReadFileBytes(mtl);
    LineReader lines(bytes.view());
    std::string_view line;
    while (lines.Next(&line)) {
      SplitWords(line, &words);
      if (words.size() < 2 || words[0] != "map_Kd") continue;
      // Options (-s 1 1 1, -clamp on, ...) come before the name: then take the last word;
      // otherwise the whole rest of the line, which may hold spaces.
      bool options = false;
      for (std::size_t k = 1; k < words.size(); ++k) options = options || words[k][0] == '-';
      return folder /
             (options ? std::string(words.back()) : std::string(RestOfLine(line, words[0])));
    }
  }
  return {};
}

}  // namespace

SurfaceMesh ReadObjMesh(std::string_view bytes,
                        const std::filesystem::path& path,
                        const std::string& file) {
  ObjParser parser(file);
  LineReader lines(bytes);
  std::string_view line;
  std::vector<std::string_view> words;
  while (lines.Next(&line)) {
    SplitWords(line, &words);
    if (!words.empty()) parser.ParseLine(line, lines.number(), words);
  }
  if (parser.positions.empty()) FRINGE_THROW(FormatError) << file << ": no vertices";
  if (parser.positions.size() > static_cast<std::size_t>(std::numeric_limits<int>::max() / 2)) {
    FRINGE_THROW(FormatError) << file << ": " << parser.positions.size()
                              << " vertices are too many";
  }

  SurfaceMesh mesh;
  const std::filesystem::path texture_path =
      FindTexture(parser.libraries, path.parent_path(), file);
  if (!texture_path.empty()) mesh.texture = ReadTexture(texture_path, file);

  const std::size_t count = parser.positions.size();
  mesh.vertices = std::move(parser.positions);
  // Colours only when every v line has them.
  if (parser.colors.size() == count) mesh.colors = std::move(parser.colors);

  if (parser.corners.empty()) {
    // A point cloud: vn and vt lines, when one per v line, belong to the v lines in order.
    if (parser.normals.size() == count) mesh.normals = std::move(parser.normals);
    if (parser.uvs.size() == count && !mesh.texture.empty()) mesh.uvs = std::move(parser.uvs);
    return mesh;
  }

  bool any_uv = false;
  bool any_normal = false;
  for (const auto& triangle : parser.corners) {
    for (const Corner& c : triangle) {
      any_uv = any_uv || c.vt >= 0;
      any_normal = any_normal || c.vn >= 0;
    }
  }
  const bool keep_uvs = any_uv && !mesh.texture.empty();
  if (keep_uvs) mesh.uvs.assign(count, Eigen::Vector2f::Zero());
  if (any_normal) mesh.normals.assign(count, Eigen::Vector3f::Zero());

  // A v line is claimed by the first texture coordinate a corner pairs it with; a corner
  // pairing it with another one gets a copy of the vertex (a seam of the texture atlas).
  constexpr int kUnclaimed = -2;
  std::vector<int> claimed(count, kUnclaimed);
  std::vector<std::uint8_t> has_normal(any_normal ? count : 0, 0);
  std::unordered_map<std::uint64_t, int> copies;
  auto vertex_of = [&](const Corner& c) {
    const int vt = keep_uvs ? c.vt : -1;
    int index = c.v;
    if (claimed[c.v] == kUnclaimed) {
      claimed[c.v] = vt;
      if (vt >= 0) mesh.uvs[index] = parser.uvs[vt];
    } else if (claimed[c.v] != vt) {
      const std::uint64_t key =
          (static_cast<std::uint64_t>(c.v) << 32) | static_cast<std::uint32_t>(vt);
      const auto [it, inserted] = copies.try_emplace(key, static_cast<int>(mesh.vertices.size()));
      index = it->second;
      if (inserted) {
        mesh.vertices.push_back(mesh.vertices[c.v]);
        if (!mesh.colors.empty()) mesh.colors.push_back(mesh.colors[c.v]);
        if (keep_uvs) mesh.uvs.push_back(vt >= 0 ? parser.uvs[vt] : Eigen::Vector2f::Zero());
        if (any_normal) {
          mesh.normals.emplace_back(Eigen::Vector3f::Zero());
          has_normal.push_back(0);
        }
      }
    }
    if (any_normal && c.vn >= 0 && has_normal[index] == 0) {
      mesh.normals[index] = parser.normals[c.vn];
      has_normal[index] = 1;
    }
    return index;
  };
  mesh.triangles.reserve(parser.corners.size());
  for (const auto& triangle : parser.corners) {
    const int a = vertex_of(triangle[0]);
    const int b = vertex_of(triangle[1]);
    const int c = vertex_of(triangle[2]);
    mesh.triangles.emplace_back(a, b, c);
  }
  return mesh;
}

void WriteObjMesh(const SurfaceMesh& mesh,
                  const std::filesystem::path& path,
                  const MeshWriteOptions& options) {
  const bool normals = options.normals && !mesh.normals.empty();
  const bool colors = options.colors && !mesh.colors.empty();
  const bool uvs = options.texture && !mesh.uvs.empty();
  const std::filesystem::path mtl_path = Beside(path, ".mtl");
  const std::filesystem::path texture_path = Beside(path, ".png");

  OutputFile out(path);
  std::string header = "# generated by fringe\n";
  if (uvs) header += "mtllib " + mtl_path.filename().string() + "\n";
  out.Write(header);
  WriteLines(&out, mesh.vertices.size(), [&](std::size_t i, std::string* text) {
    *text += 'v';
    for (int c = 0; c < 3; ++c) {
      *text += ' ';
      AppendNumber(text, mesh.vertices[i](c));
    }
    if (colors) {
      for (int c = 0; c < 3; ++c) {
        *text += ' ';
        AppendNumber(text, static_cast<float>(mesh.colors[i](c)) / 255.0f);
      }
    }
    *text += '\n';
  });
  if (uvs) {
    WriteLines(&out, mesh.uvs.size(), [&](std::size_t i, std::string* text) {
      // OBJ's v grows upwards; 1 − v in double is exact (see the reader).
      *text += "vt ";
      AppendNumber(text, mesh.uvs[i].x());
      *text += ' ';
      AppendNumber(text, 1.0 - static_cast<double>(mesh.uvs[i].y()));
      *text += '\n';
    });
  }
  if (normals) {
    WriteLines(&out, mesh.normals.size(), [&](std::size_t i, std::string* text) {
      *text += "vn";
      for (int c = 0; c < 3; ++c) {
        *text += ' ';
        AppendNumber(text, mesh.normals[i](c));
      }
      *text += '\n';
    });
  }
  if (uvs) out.Write(std::string("usemtl ") + kMaterialName + "\n");
  WriteLines(&out, mesh.triangles.size(), [&](std::size_t t, std::string* text) {
    *text += 'f';
    for (int c = 0; c < 3; ++c) {
      // Every attribute is per vertex: the v, vt and vn indices are the same.
      const int index = mesh.triangles[t](c) + 1;
      *text += ' ';
      AppendNumber(text, index);
      if (uvs || normals) *text += '/';
      if (uvs) AppendNumber(text, index);
      if (normals) {
        *text += '/';
        AppendNumber(text, index);
      }
    }
    *text += '\n';
  });
  out.Close();

  if (uvs) {
    OutputFile mtl(mtl_path);
    mtl.Write(std::string("# generated by fringe\nnewmtl ") + kMaterialName +
              "\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nd 1\nillum 1\nmap_Kd " +
              texture_path.filename().string() + "\n");
    mtl.Close();
    WriteTexture(mesh.texture, texture_path);
  }
}

}  // namespace fringe::mesh_internal
