// PLY (Turk 1994; the format as Greg Turk's ply.c, MeshLab and Open3D's rply read it).

#include "fringe/core/error.h"
#include "fringe/mesh/mesh_io_internal.h"

#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>

namespace fringe::mesh_internal {
namespace {

// ---------------------------------------------------------------------------------------------
// Header.

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

std::optional<PlyType> ParsePlyType(std::string_view name) {
  if (name == "char" || name == "int8") return PlyType::kInt8;
  if (name == "uchar" || name == "uint8") return PlyType::kUint8;
  if (name == "short" || name == "int16") return PlyType::kInt16;
  if (name == "ushort" || name == "uint16") return PlyType::kUint16;
  if (name == "int" || name == "int32") return PlyType::kInt32;
  if (name == "uint" || name == "uint32") return PlyType::kUint32;
  if (name == "float" || name == "float32") return PlyType::kFloat32;
  if (name == "double" || name == "float64") return PlyType::kFloat64;
  return std::nullopt;
}

std::size_t TypeSize(PlyType type) {
  switch (type) {
    case PlyType::kInt8:
    case PlyType::kUint8:
      return 1;
    case PlyType::kInt16:
    case PlyType::kUint16:
      return 2;
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32:
      return 4;
    case PlyType::kFloat64:
      return 8;
  }
  return 1;
}

bool IsFloatType(PlyType type) { return type == PlyType::kFloat32 || type == PlyType::kFloat64; }

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;  // the value type (of the items, for a list)
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;  // the list length type
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;

  bool HasLists() const {
    for (const PlyProperty& p : properties) {
      if (p.is_list) return true;
    }
    return false;
  }
  // Bytes per binary item of an element without lists.
  std::size_t Stride() const {
    std::size_t stride = 0;
    for (const PlyProperty& p : properties) stride += TypeSize(p.type);
    return stride;
  }
  // Fewest bytes a binary item can take (every list empty).
  std::size_t MinBinarySize() const {
    std::size_t size = 0;
    for (const PlyProperty& p : properties) size += TypeSize(p.is_list ? p.count_type : p.type);
    return size;
  }
};

enum class PlyEncoding { kAscii, kBinaryLittleEndian, kBinaryBigEndian };

struct PlyHeader {
  PlyEncoding encoding = PlyEncoding::kAscii;
  std::vector<PlyElement> elements;
  std::string texture_file;     // "comment TextureFile <name>" (MeshLab), or empty
  std::size_t data_offset = 0;  // first byte after the end_header line
  int data_line = 1;            // line number of the first data line (ASCII)
};

std::vector<std::string_view> SplitWords(std::string_view line) {
  std::vector<std::string_view> words;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    const std::size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
    if (i > start) words.push_back(line.substr(start, i - start));
  }
  return words;
}

PlyHeader ParseHeader(std::string_view bytes, const std::string& file) {
  PlyHeader header;
  std::size_t pos = 0;
  int line_number = 0;
  auto next_line = [&](std::string_view* line) {
    if (pos >= bytes.size()) return false;
    std::size_t end = bytes.find('\n', pos);
    if (end == std::string_view::npos) end = bytes.size();
    *line = bytes.substr(pos, end - pos);
    if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
    pos = std::min(end + 1, bytes.size());
    ++line_number;
    return true;
  };
  std::string_view line;
  if (!next_line(&line) || line != "ply") {
    FRINGE_THROW(FormatError) << file << ": not a PLY file (the first line is not \"ply\")";
  }
  bool seen_format = false;
  while (true) {
    if (!next_line(&line)) {
      FRINGE_THROW(FormatError) << file << ": truncated PLY header (no end_header line)";
    }
    const std::vector<std::string_view> words = SplitWords(line);
    if (words.empty()) continue;
    auto bad_line = [&](const std::string& why) {
      FRINGE_THROW(FormatError) << file << ": line " << line_number << " (\"" << line
                                << "\"): " << why;
    };
    const std::string_view keyword = words[0];
    if (keyword == "end_header") {
      break;
    } else if (keyword == "comment") {
      if (words.size() >= 3 && words[1] == "TextureFile" && header.texture_file.empty()) {
        // The file name is the rest of the line (it may hold spaces).
        const std::size_t start = line.find(words[2]);
        std::string_view name = line.substr(start);
        while (!name.empty() && (name.back() == ' ' || name.back() == '\t')) name.remove_suffix(1);
        header.texture_file = std::string(name);
      }
    } else if (keyword == "obj_info") {
      continue;
    } else if (keyword == "format") {
      if (words.size() != 3) bad_line("expected \"format <encoding> 1.0\"");
      if (words[1] == "ascii") {
        header.encoding = PlyEncoding::kAscii;
      } else if (words[1] == "binary_little_endian") {
        header.encoding = PlyEncoding::kBinaryLittleEndian;
      } else if (words[1] == "binary_big_endian") {
        header.encoding = PlyEncoding::kBinaryBigEndian;
      } else {
        bad_line("unknown encoding (expected ascii, binary_little_endian or binary_big_endian)");
      }
      if (words[2] != "1.0") bad_line("unsupported version (expected 1.0)");
      seen_format = true;
    } else if (keyword == "element") {
      if (words.size() != 3) bad_line("expected \"element <name> <count>\"");
      PlyElement element;
      element.name = std::string(words[1]);
      if (!ParseNumber(words[2].data(), words[2].data() + words[2].size(), &element.count)) {
        bad_line("the count is not a non-negative integer");
      }
      header.elements.push_back(std::move(element));
    } else if (keyword == "property") {
      if (header.elements.empty()) bad_line("property before any element");
      PlyProperty property;
      auto type_of = [&](std::string_view name) {
        const std::optional<PlyType> type = ParsePlyType(name);
        if (!type) bad_line("unknown property type \"" + std::string(name) + "\"");
        return *type;
      };
      if (words.size() >= 2 && words[1] == "list") {
        if (words.size() != 5) bad_line("expected \"property list <count type> <type> <name>\"");
        property.is_list = true;
        property.count_type = type_of(words[2]);
        property.type = type_of(words[3]);
        if (IsFloatType(property.count_type)) bad_line("a list length must have an integer type");
        property.name = std::string(words[4]);
      } else {
        if (words.size() != 3) bad_line("expected \"property <type> <name>\"");
        property.type = type_of(words[1]);
        property.name = std::string(words[2]);
      }
      header.elements.back().properties.push_back(std::move(property));
    } else {
      bad_line("unknown keyword \"" + std::string(keyword) + "\"");
    }
  }
  if (!seen_format) FRINGE_THROW(FormatError) << file << ": the PLY header has no format line";
  header.data_offset = pos;
  header.data_line = line_number + 1;
  return header;
}

// ---------------------------------------------------------------------------------------------
// Data.

template <typename T>
inline T Load(const char* data, bool swap) {
  unsigned char bytes[sizeof(T)];
  std::memcpy(bytes, data, sizeof(T));
  if (swap) std::reverse(bytes, bytes + sizeof(T));
  T value;
  std::memcpy(&value, bytes, sizeof(T));
  return value;
}

// One binary value of `type` at `data`; `swap` when the file's byte order is not the host's.
inline double Decode(const char* data, PlyType type, bool swap) {
  switch (type) {
    case PlyType::kInt8:
      return static_cast<std::int8_t>(data[0]);
    case PlyType::kUint8:
      return static_cast<unsigned char>(data[0]);
    case PlyType::kInt16:
      return Load<std::int16_t>(data, swap);
    case PlyType::kUint16:
      return Load<std::uint16_t>(data, swap);
    case PlyType::kInt32:
      return Load<std::int32_t>(data, swap);
    case PlyType::kUint32:
      return Load<std::uint32_t>(data, swap);
    case PlyType::kFloat32:
      return Load<float>(data, swap);
    case PlyType::kFloat64:
      return Load<double>(data, swap);
  }
  return 0.0;
}

// Reads the data section item by item, binary or ASCII (one item per line), and names the
// item, and for ASCII the line, in its errors.
class PlySource {
 public:
  PlySource(std::string_view bytes, const PlyHeader& header, const std::string& file)
      : bytes_(bytes),
        pos_(header.data_offset),
        binary_(header.encoding != PlyEncoding::kAscii),
        swap_((header.encoding == PlyEncoding::kBinaryLittleEndian) !=
              (std::endian::native == std::endian::little)),
        line_number_(header.data_line - 1),
        file_(file) {}

  bool binary() const { return binary_; }
  bool swap() const { return swap_; }
  std::size_t Remaining() const { return bytes_.size() - pos_; }
  const char* Position() const { return bytes_.data() + pos_; }

  void BeginElement(const PlyElement& element) {
    element_ = &element;
    item_ = 0;
  }

  // Starts item `n` of the current element: for ASCII, its line (blank lines are skipped).
  void BeginItem(std::uint64_t n) {
    item_ = n;
    if (binary_) return;
    while (true) {
      if (pos_ >= bytes_.size()) Truncated();
      std::size_t end = bytes_.find('\n', pos_);
      if (end == std::string_view::npos) end = bytes_.size();
      line_begin_ = pos_;
      line_end_ = end;
      if (line_end_ > line_begin_ && bytes_[line_end_ - 1] == '\r') --line_end_;
      pos_ = std::min(end + 1, bytes_.size());
      ++line_number_;
      cursor_ = line_begin_;
      SkipBlanks();
      if (cursor_ < line_end_) return;
    }
  }

  // Checks that an ASCII line holds no values beyond the element's properties.
  void EndItem() {
    if (binary_) return;
    SkipBlanks();
    if (cursor_ < line_end_) {
      FRINGE_THROW(FormatError) << file_ << ": line " << line_number_ << ": " << element_->name
                                << " " << item_ << " has more values than its properties";
    }
  }

  // The next value of `type`.
  double Value(PlyType type) {
    if (binary_) {
      const std::size_t size = TypeSize(type);
      if (size > Remaining()) Truncated();
      const double value = Decode(bytes_.data() + pos_, type, swap_);
      pos_ += size;
      return value;
    }
    SkipBlanks();
    if (cursor_ >= line_end_) {
      FRINGE_THROW(FormatError) << file_ << ": line " << line_number_ << ": " << element_->name
                                << " " << item_ << " has too few values";
    }
    std::size_t end = cursor_;
    while (end < line_end_ && bytes_[end] != ' ' && bytes_[end] != '\t') ++end;
    const char* first = bytes_.data() + cursor_;
    const char* last = bytes_.data() + end;
    double value = 0.0;
    bool ok = false;
    if (type == PlyType::kFloat32) {
      // Parsed as float directly: a float's shortest text reads back to that float exactly
      // (through double it could round twice).
      float f = 0.0f;
      ok = ParseNumber(first, last, &f);
      value = f;
    } else {
      ok = ParseNumber(first, last, &value);
    }
    if (!ok) {
      FRINGE_THROW(FormatError) << file_ << ": line " << line_number_ << ": not a number: \""
                                << std::string_view(first, std::min<std::size_t>(last - first, 32))
                                << "\"";
    }
    cursor_ = end;
    return value;
  }

  // The next value of `type` as a list length: an integer in [0, 2^32).
  std::uint64_t ListLength(PlyType type) {
    const double length = Value(type);
    if (!(length >= 0.0 && length < 4294967296.0) || length != std::floor(length)) {
      std::string why = "bad list length ";
      AppendNumber(&why, length);
      Bad(why);
    }
    return static_cast<std::uint64_t>(length);
  }

  // Skips `count` values of `type`.
  void Skip(std::uint64_t count, PlyType type) {
    if (!binary_) {
      for (std::uint64_t k = 0; k < count; ++k) Value(type);
      return;
    }
    const std::uint64_t size = count * TypeSize(type);
    if (size > Remaining()) Truncated();
    pos_ += size;
  }

  // Skips `count` fixed-size binary items of `stride` bytes.
  void SkipItems(std::uint64_t count, std::size_t stride) {
    if (stride > 0 && count > Remaining() / stride) {
      item_ = Remaining() / stride;
      Truncated();
    }
    pos_ += count * stride;
  }

  [[noreturn]] void Truncated() const {
    FRINGE_THROW(FormatError) << file_ << ": truncated at " << element_->name << " " << item_
                              << " of " << element_->count;
  }

  [[noreturn]] void Bad(const std::string& why) const {
    if (binary_) {
      FRINGE_THROW(FormatError) << file_ << ": " << element_->name << " " << item_ << " of "
                                << element_->count << ": " << why;
    }
    FRINGE_THROW(FormatError) << file_ << ": line " << line_number_ << ": " << element_->name << " "
                              << item_ << " of " << element_->count << ": " << why;
  }

 private:
  void SkipBlanks() {
    while (cursor_ < line_end_ && (bytes_[cursor_] == ' ' || bytes_[cursor_] == '\t')) ++cursor_;
  }

  std::string_view bytes_;
  std::size_t pos_;
  bool binary_;
  bool swap_;
  int line_number_;
  const std::string& file_;
  const PlyElement* element_ = nullptr;
  std::uint64_t item_ = 0;
  std::size_t line_begin_ = 0, line_end_ = 0, cursor_ = 0;  // the current ASCII line
};

// Where a vertex property goes.
enum Slot { kX, kY, kZ, kNx, kNy, kNz, kRed, kGreen, kBlue, kQuality, kU, kV, kSlotCount };

int SlotOf(std::string_view name) {
  struct Name {
    const char* name;
    Slot slot;
  };
  static constexpr Name kNames[] = {
      {"x", kX},
      {"y", kY},
      {"z", kZ},
      {"nx", kNx},
      {"ny", kNy},
      {"nz", kNz},
      {"red", kRed},
      {"green", kGreen},
      {"blue", kBlue},
      {"diffuse_red", kRed},
      {"diffuse_green", kGreen},
      {"diffuse_blue", kBlue},
      {"quality", kQuality},
      {"scalar_quality", kQuality},
      {"texture_u", kU},
      {"texture_v", kV},
      {"s", kU},
      {"t", kV},
      {"u", kU},
      {"v", kV},
      {"texture_s", kU},
      {"texture_t", kV},
  };
  for (const Name& n : kNames) {
    if (name == n.name) return n.slot;
  }
  return -1;
}

inline std::uint8_t ColorByte(double value, bool is_float) {
  // Integer colours are 0..255; float colours 0..1 (as Open3D and others write them).
  const double v = is_float ? value * 255.0 : value;
  if (!(v > 0.0)) return 0;
  if (v >= 255.0) return 255;
  return static_cast<std::uint8_t>(std::lround(v));
}

// The vertex element's properties mapped to SurfaceMesh attributes.
struct VertexLayout {
  std::vector<int> slot_of_property;  // slot per property, -1 = skipped
  std::array<PlyType, kSlotCount> type{};
  std::array<bool, kSlotCount> present{};
  bool normals = false, colors = false, quality = false, uvs = false;

  VertexLayout(const PlyElement& vertex, const std::string& file) {
    for (const PlyProperty& p : vertex.properties) {
      const int slot = p.is_list ? -1 : SlotOf(p.name);
      if (slot >= 0 && present[slot]) {
        slot_of_property.push_back(-1);  // a repeated name: the first one counts
        continue;
      }
      slot_of_property.push_back(slot);
      if (slot >= 0) {
        present[slot] = true;
        type[slot] = p.type;
      }
    }
    if (!present[kX] || !present[kY] || !present[kZ]) {
      FRINGE_THROW(FormatError) << file << ": the vertex element has no x, y or z property";
    }
    normals = present[kNx] && present[kNy] && present[kNz];
    colors = present[kRed] && present[kGreen] && present[kBlue];
    quality = present[kQuality];
    uvs = present[kU] && present[kV];
  }

  void Resize(SurfaceMesh* mesh, std::size_t count) const {
    mesh->vertices.resize(count);
    if (normals) mesh->normals.resize(count);
    if (colors) mesh->colors.resize(count);
    if (quality) mesh->quality.resize(count);
    if (uvs) mesh->uvs.resize(count);
  }

  void Store(const double* values, std::size_t v, SurfaceMesh* mesh) const {
    mesh->vertices[v] = Eigen::Vector3f(static_cast<float>(values[kX]),
                                        static_cast<float>(values[kY]),
                                        static_cast<float>(values[kZ]));
    if (normals) {
      mesh->normals[v] = Eigen::Vector3f(static_cast<float>(values[kNx]),
                                         static_cast<float>(values[kNy]),
                                         static_cast<float>(values[kNz]));
    }
    if (colors) {
      mesh->colors[v] = Rgb8(ColorByte(values[kRed], IsFloatType(type[kRed])),
                             ColorByte(values[kGreen], IsFloatType(type[kGreen])),
                             ColorByte(values[kBlue], IsFloatType(type[kBlue])));
    }
    if (quality) mesh->quality[v] = static_cast<float>(values[kQuality]);
    if (uvs) {
      // Files store v upwards (OpenGL, MeshLab); SurfaceMesh downwards (image rows).
      mesh->uvs[v] =
          Eigen::Vector2f(static_cast<float>(values[kU]), 1.0f - static_cast<float>(values[kV]));
    }
  }
};

void ReadVertices(const PlyElement& element,
                  const VertexLayout& layout,
                  PlySource* source,
                  SurfaceMesh* mesh) {
  const std::size_t count = element.count;
  const std::size_t properties = element.properties.size();
  if (source->binary() && !element.HasLists()) {
    // Fixed-size records: check the size once, then decode in parallel.
    const std::size_t stride = element.Stride();
    if (stride > 0 && count > source->Remaining() / stride) source->SkipItems(count, stride);
    layout.Resize(mesh, count);
    std::vector<std::size_t> offsets(properties, 0);
    for (std::size_t p = 1; p < properties; ++p) {
      offsets[p] = offsets[p - 1] + TypeSize(element.properties[p - 1].type);
    }
    const char* base = source->Position();
    const bool swap = source->swap();
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, count, 4096),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        double values[kSlotCount] = {};
                        for (std::size_t v = range.begin(); v != range.end(); ++v) {
                          const char* record = base + v * stride;
                          for (std::size_t p = 0; p < properties; ++p) {
                            const int slot = layout.slot_of_property[p];
                            if (slot < 0) continue;
                            values[slot] =
                                Decode(record + offsets[p], element.properties[p].type, swap);
                          }
                          layout.Store(values, v, mesh);
                        }
                      });
    source->SkipItems(count, stride);
    return;
  }
  // ASCII, or binary with lists: item by item. Refuse counts the bytes left cannot hold
  // before allocating (an ASCII item takes at least two bytes, a value and a newline).
  const std::size_t min_size = source->binary() ? element.MinBinarySize() : 2;
  if (min_size > 0 && count > (source->Remaining() + 1) / min_size) {
    layout.Resize(mesh, (source->Remaining() + 1) / min_size);
  } else {
    layout.Resize(mesh, count);
  }
  double values[kSlotCount] = {};
  for (std::size_t v = 0; v < count; ++v) {
    source->BeginItem(v);
    for (std::size_t p = 0; p < properties; ++p) {
      const PlyProperty& property = element.properties[p];
      if (property.is_list) {
        source->Skip(source->ListLength(property.count_type), property.type);
      } else {
        const double value = source->Value(property.type);
        if (layout.slot_of_property[p] >= 0) values[layout.slot_of_property[p]] = value;
      }
    }
    source->EndItem();
    // More items than the bytes could hold would have hit the end of the data before.
    if (v >= mesh->vertices.size()) source->Truncated();
    layout.Store(values, v, mesh);
  }
}

// The common case, fast: binary faces that are all triangles with the index list as their
// only property, fixed 1 + 3 · index-size records decoded in parallel. Returns false, having
// read nothing, for anything else and for a bad index (ReadFaces then reads the faces one by
// one and names the bad one).
bool ReadTriangleRecords(const PlyElement& element,
                         std::size_t vertex_count,
                         PlySource* source,
                         SurfaceMesh* mesh) {
  if (!source->binary() || element.properties.size() != 1) return false;
  const PlyProperty& list = element.properties[0];
  const std::size_t count_size = TypeSize(list.count_type);
  const std::size_t index_size = TypeSize(list.type);
  const std::size_t stride = count_size + 3 * index_size;
  const std::size_t count = element.count;
  if (count > source->Remaining() / stride) return false;
  const char* base = source->Position();
  const bool swap = source->swap();
  if (count_size == 1) {  // uchar or char, as nearly every writer has it
    for (std::size_t f = 0; f < count; ++f) {
      if (base[f * stride] != 3) return false;
    }
  } else {
    for (std::size_t f = 0; f < count; ++f) {
      if (Decode(base + f * stride, list.count_type, swap) != 3.0) return false;
    }
  }
  mesh->triangles.resize(count);
  std::atomic<bool> bad_index = false;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, count, 8192),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t f = range.begin(); f != range.end(); ++f) {
                        const char* record = base + f * stride + count_size;
                        for (int k = 0; k < 3; ++k) {
                          const double index = Decode(record + k * index_size, list.type, swap);
                          if (!(index >= 0.0 && index < static_cast<double>(vertex_count))) {
                            bad_index = true;
                            return;
                          }
                          mesh->triangles[f](k) = static_cast<int>(index);
                        }
                      }
                    });
  if (bad_index) {
    mesh->triangles.clear();
    return false;
  }
  source->SkipItems(count, stride);
  return true;
}

void ReadFaces(const PlyElement& element,
               std::size_t vertex_count,
               PlySource* source,
               SurfaceMesh* mesh,
               const std::string& file) {
  int index_property = -1;
  for (std::size_t p = 0; p < element.properties.size(); ++p) {
    const PlyProperty& property = element.properties[p];
    if (property.is_list &&
        (property.name == "vertex_indices" || property.name == "vertex_index")) {
      index_property = static_cast<int>(p);
      break;
    }
  }
  if (index_property < 0) {
    FRINGE_THROW(FormatError) << file << ": the face element has no vertex_indices list";
  }
  if (IsFloatType(element.properties[index_property].type)) {
    FRINGE_THROW(FormatError) << file << ": the vertex_indices list has a float type";
  }
  if (ReadTriangleRecords(element, vertex_count, source, mesh)) return;
  const std::size_t min_size = source->binary() ? element.MinBinarySize() : 2;
  mesh->triangles.reserve(std::min<std::uint64_t>(
      element.count, (source->Remaining() + 1) / std::max<std::size_t>(min_size, 1)));
  std::vector<int> corners;
  for (std::uint64_t f = 0; f < element.count; ++f) {
    source->BeginItem(f);
    for (std::size_t p = 0; p < element.properties.size(); ++p) {
      const PlyProperty& property = element.properties[p];
      if (!property.is_list) {
        source->Skip(1, property.type);
        continue;
      }
      const std::uint64_t n = source->ListLength(property.count_type);
      if (static_cast<int>(p) != index_property) {
        source->Skip(n, property.type);
        continue;
      }
      corners.clear();
      for (std::uint64_t k = 0; k < n; ++k) {
        const double index = source->Value(property.type);
        if (!(index >= 0.0 && index < static_cast<double>(vertex_count))) {
          std::string why = "vertex index ";
          AppendNumber(&why, index);
          source->Bad(why + " out of range (" + std::to_string(vertex_count) + " vertices)");
        }
        corners.push_back(static_cast<int>(index));
      }
      if (corners.size() < 3) {
        source->Bad(std::to_string(corners.size()) + " vertices (a face needs at least 3)");
      }
      // Fan triangulation (exact for the convex polygons files hold).
      for (std::size_t k = 1; k + 1 < corners.size(); ++k) {
        mesh->triangles.emplace_back(corners[0], corners[k], corners[k + 1]);
      }
    }
    source->EndItem();
  }
}

}  // namespace

SurfaceMesh ReadPlyMesh(std::string_view bytes,
                        const std::filesystem::path& path,
                        const std::string& file) {
  const PlyHeader header = ParseHeader(bytes, file);
  const PlyElement* vertex = nullptr;
  const PlyElement* face = nullptr;
  for (const PlyElement& element : header.elements) {
    if (element.name == "vertex" && vertex == nullptr) vertex = &element;
    if (element.name == "face" && face == nullptr) face = &element;
  }
  if (vertex == nullptr || vertex->count == 0) FRINGE_THROW(FormatError) << file << ": no vertices";
  if (vertex->count > static_cast<std::uint64_t>(std::numeric_limits<int>::max())) {
    FRINGE_THROW(FormatError) << file << ": " << vertex->count << " vertices are too many";
  }
  const VertexLayout layout(*vertex, file);

  SurfaceMesh mesh;
  PlySource source(bytes, header, file);
  for (const PlyElement& element : header.elements) {
    source.BeginElement(element);
    if (&element == vertex) {
      ReadVertices(element, layout, &source, &mesh);
    } else if (&element == face) {
      ReadFaces(element, vertex->count, &source, &mesh, file);
    } else if (source.binary() && !element.HasLists()) {
      source.SkipItems(element.count, element.Stride());
    } else {
      for (std::uint64_t n = 0; n < element.count; ++n) {
        source.BeginItem(n);
        for (const PlyProperty& property : element.properties) {
          if (!property.is_list) {
            source.Skip(1, property.type);
            continue;
          }
          source.Skip(source.ListLength(property.count_type), property.type);
        }
        source.EndItem();
      }
    }
  }
  if (layout.uvs) {
    if (header.texture_file.empty()) {
      mesh.uvs.clear();  // uvs into no image: SurfaceMesh keeps none
    } else {
      mesh.texture = ReadTexture(path.parent_path() / header.texture_file, file);
    }
  }
  return mesh;
}

void WritePlyMesh(const SurfaceMesh& mesh,
                  const std::filesystem::path& path,
                  const MeshWriteOptions& options) {
  const std::size_t count = mesh.vertices.size();
  const bool normals = options.normals && !mesh.normals.empty();
  const bool colors = options.colors && !mesh.colors.empty();
  const bool quality = options.quality && !mesh.quality.empty();
  const bool uvs = options.texture && !mesh.uvs.empty();
  const std::filesystem::path texture_path = Beside(path, ".png");

  std::string header = "ply\n";
  header += options.ascii ? "format ascii 1.0\n" : "format binary_little_endian 1.0\n";
  header += "comment generated by fringe\n";
  if (uvs) header += "comment TextureFile " + texture_path.filename().string() + "\n";
  header += "element vertex " + std::to_string(count) + "\n";
  header += "property float x\nproperty float y\nproperty float z\n";
  if (normals) header += "property float nx\nproperty float ny\nproperty float nz\n";
  if (colors) header += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (quality) header += "property float quality\n";
  if (uvs) header += "property float texture_u\nproperty float texture_v\n";
  header += "element face " + std::to_string(mesh.triangles.size()) + "\n";
  header += "property list uchar int vertex_indices\n";
  header += "end_header\n";

  OutputFile out(path);
  out.Write(header);
  // Files store v upwards (OpenGL, MeshLab); SurfaceMesh downwards (image rows).
  auto file_v = [&](std::size_t i) { return 1.0f - mesh.uvs[i].y(); };
  if (options.ascii) {
    WriteLines(&out, count, [&](std::size_t i, std::string* text) {
      for (int c = 0; c < 3; ++c) {
        if (c > 0) *text += ' ';
        AppendNumber(text, mesh.vertices[i](c));
      }
      if (normals) {
        for (int c = 0; c < 3; ++c) {
          *text += ' ';
          AppendNumber(text, mesh.normals[i](c));
        }
      }
      if (colors) {
        for (int c = 0; c < 3; ++c) {
          *text += ' ';
          AppendNumber(text, static_cast<int>(mesh.colors[i](c)));
        }
      }
      if (quality) {
        *text += ' ';
        AppendNumber(text, mesh.quality[i]);
      }
      if (uvs) {
        *text += ' ';
        AppendNumber(text, mesh.uvs[i].x());
        *text += ' ';
        AppendNumber(text, file_v(i));
      }
      *text += '\n';
    });
    WriteLines(&out, mesh.triangles.size(), [&](std::size_t t, std::string* text) {
      *text += '3';
      for (int c = 0; c < 3; ++c) {
        *text += ' ';
        AppendNumber(text, mesh.triangles[t](c));
      }
      *text += '\n';
    });
  } else {
    const std::size_t stride =
        12 + (normals ? 12 : 0) + (colors ? 3 : 0) + (quality ? 4 : 0) + (uvs ? 8 : 0);
    WriteRecords(&out, count, stride, [&](std::size_t i, char* w) {
      for (int c = 0; c < 3; ++c, w += 4) PutLittleEndian(w, mesh.vertices[i](c));
      if (normals) {
        for (int c = 0; c < 3; ++c, w += 4) PutLittleEndian(w, mesh.normals[i](c));
      }
      if (colors) {
        std::memcpy(w, mesh.colors[i].data(), 3);
        w += 3;
      }
      if (quality) {
        PutLittleEndian(w, mesh.quality[i]);
        w += 4;
      }
      if (uvs) {
        PutLittleEndian(w, mesh.uvs[i].x());
        PutLittleEndian(w + 4, file_v(i));
      }
    });
    WriteRecords(&out, mesh.triangles.size(), 13, [&](std::size_t t, char* w) {
      w[0] = 3;
      for (int c = 0; c < 3; ++c) PutLittleEndian(w + 1 + 4 * c, mesh.triangles[t](c));
    });
  }
  out.Close();
  if (uvs) WriteTexture(mesh.texture, texture_path);
}

}  // namespace fringe::mesh_internal
