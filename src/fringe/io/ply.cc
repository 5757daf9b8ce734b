#include "fringe/io/ply.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/io/file_util.h"
#include "fringe/io/float_tiff.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>

namespace fringe {
namespace {

// ---------------------------------------------------------------------------------------------
// Organized map -> cloud.

std::string TypeText(const cv::Mat& m) {
  return m.empty() ? std::string("empty") : cv::typeToString(m.type());
}

void CheckAttributeMap(const cv::Mat& map,
                       const cv::Size& size,
                       std::initializer_list<int> types,
                       const char* name,
                       const char* expected) {
  if (map.empty()) return;
  if (std::find(types.begin(), types.end(), map.type()) == types.end()) {
    FRINGE_THROW(InvalidArgumentError) << "PointCloudFromMap: " << name << " must be " << expected
                                       << " (got " << TypeText(map) << ")";
  }
  if (map.size() != size) {
    FRINGE_THROW(InvalidArgumentError)
        << "PointCloudFromMap: " << name << " is " << map.cols << "x" << map.rows << ", expected "
        << size.width << "x" << size.height << " like xyz";
  }
}

inline bool IsFinitePoint(const cv::Vec3f& p) {
  return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
}

inline uchar TextureByte(float v) {
  if (!(v > 0.0f)) return 0;  // also NaN
  if (v >= 255.0f) return 255;
  return static_cast<uchar>(v + 0.5f);
}

// ---------------------------------------------------------------------------------------------
// PLY writing.

template <typename T>
T ToLittleEndian(T value) {
  if constexpr (std::endian::native == std::endian::little) {
    return value;
  } else {
    unsigned char bytes[sizeof(T)];
    std::memcpy(bytes, &value, sizeof(T));
    std::reverse(bytes, bytes + sizeof(T));
    std::memcpy(&value, bytes, sizeof(T));
    return value;
  }
}

void AppendFloat(std::string* out, float value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out->append(buffer, result.ptr);
}

void AppendInt(std::string* out, int value) {
  char buffer[16];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out->append(buffer, result.ptr);
}

// ---------------------------------------------------------------------------------------------
// PLY reading.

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
  PlyType type = PlyType::kFloat32;
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;  // list length type
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;
  bool HasLists() const {
    return std::any_of(
        properties.begin(), properties.end(), [](const PlyProperty& p) { return p.is_list; });
  }
  /// Bytes per item of an element without lists.
  std::size_t FixedStride() const {
    std::size_t stride = 0;
    for (const PlyProperty& p : properties) stride += TypeSize(p.type);
    return stride;
  }
  /// Fewest bytes a binary item can take (lists empty).
  std::size_t MinBinaryItemSize() const {
    std::size_t size = 0;
    for (const PlyProperty& p : properties) size += TypeSize(p.is_list ? p.count_type : p.type);
    return size;
  }
};

enum class PlyEncoding { kAscii, kBinaryLittleEndian, kBinaryBigEndian };

struct PlyHeader {
  PlyEncoding encoding = PlyEncoding::kAscii;
  std::vector<PlyElement> elements;
  std::size_t data_offset = 0;  // first byte after "end_header\n"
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

PlyHeader ParsePlyHeader(const std::string& data, const std::string& file) {
  PlyHeader header;
  std::size_t pos = 0;
  int line_number = 0;
  bool seen_format = false;
  auto next_line = [&](std::string_view* line) {
    if (pos >= data.size()) return false;
    std::size_t end = data.find('\n', pos);
    const bool terminated = end != std::string::npos;
    if (!terminated) end = data.size();
    *line = std::string_view(data).substr(pos, end - pos);
    if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
    if (!terminated && *line != "end_header") {
      FRINGE_THROW(FormatError) << file << ": truncated PLY header (no end_header line)";
    }
    pos = std::min(end + 1, data.size());
    ++line_number;
    return true;
  };
  std::string_view line;
  if (!next_line(&line) || line != "ply") {
    FRINGE_THROW(FormatError) << file << ": not a PLY file (the first line is not \"ply\")";
  }
  while (true) {
    if (!next_line(&line)) {
      FRINGE_THROW(FormatError) << file << ": truncated PLY header (no end_header line)";
    }
    const std::vector<std::string_view> words = SplitWords(line);
    if (words.empty()) continue;
    const std::string_view keyword = words[0];
    auto bad_line = [&](const char* why) {
      FRINGE_THROW(FormatError) << file << ": PLY header line " << line_number << " (\"" << line
                                << "\"): " << why;
    };
    if (keyword == "end_header") {
      break;
    } else if (keyword == "comment" || keyword == "obj_info") {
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
      const auto result =
          std::from_chars(words[2].data(), words[2].data() + words[2].size(), element.count);
      if (result.ec != std::errc() || result.ptr != words[2].data() + words[2].size()) {
        bad_line("the count is not a non-negative integer");
      }
      header.elements.push_back(std::move(element));
    } else if (keyword == "property") {
      if (header.elements.empty()) bad_line("property before any element");
      PlyProperty property;
      if (words.size() >= 2 && words[1] == "list") {
        if (words.size() != 5) bad_line("expected \"property list <count type> <type> <name>\"");
        const auto count_type = ParsePlyType(words[2]);
        const auto item_type = ParsePlyType(words[3]);
        if (!count_type || !item_type) bad_line("unknown property type");
        if (IsFloatType(*count_type)) bad_line("a list count must have an integer type");
        property.is_list = true;
        property.count_type = *count_type;
        property.type = *item_type;
        property.name = std::string(words[4]);
      } else {
        if (words.size() != 3) bad_line("expected \"property <type> <name>\"");
        const auto type = ParsePlyType(words[1]);
        if (!type) bad_line("unknown property type");
        property.type = *type;
        property.name = std::string(words[2]);
      }
      header.elements.back().properties.push_back(std::move(property));
    } else {
      bad_line("unknown keyword");
    }
  }
  if (!seen_format) FRINGE_THROW(FormatError) << file << ": PLY header has no format line";
  header.data_offset = pos;
  return header;
}

template <typename T>
double Load(const unsigned char* bytes) {
  T value;
  std::memcpy(&value, bytes, sizeof(T));
  return static_cast<double>(value);
}

// One binary value of `type` at `data`; `swap` when the file's byte order is not the host's.
inline double DecodeBinary(const char* data, PlyType type, bool swap) {
  unsigned char bytes[8] = {};
  const std::size_t size = TypeSize(type);
  for (std::size_t i = 0; i < size; ++i) {
    bytes[i] = static_cast<unsigned char>(data[swap ? size - 1 - i : i]);
  }
  switch (type) {
    case PlyType::kInt8:
      return static_cast<double>(static_cast<std::int8_t>(bytes[0]));
    case PlyType::kUint8:
      return static_cast<double>(bytes[0]);
    case PlyType::kInt16:
      return Load<std::int16_t>(bytes);
    case PlyType::kUint16:
      return Load<std::uint16_t>(bytes);
    case PlyType::kInt32:
      return Load<std::int32_t>(bytes);
    case PlyType::kUint32:
      return Load<std::uint32_t>(bytes);
    case PlyType::kFloat32:
      return Load<float>(bytes);
    case PlyType::kFloat64:
      return Load<double>(bytes);
  }
  return 0.0;
}

// Sequential reader of the data section, binary or ASCII, with bounds checks.
class PlyDataReader {
 public:
  PlyDataReader(const std::string& data,
                std::size_t offset,
                PlyEncoding encoding,
                const std::string& file)
      : data_(data), pos_(offset), encoding_(encoding), file_(file) {}

  std::size_t Remaining() const { return data_.size() - pos_; }
  const char* Position() const { return data_.data() + pos_; }
  void Skip(std::size_t bytes) { pos_ += bytes; }

  /// Reads one value of `type`; `where` names the item for messages.
  double Read(PlyType type, const std::string_view element, std::uint64_t index) {
    if (encoding_ == PlyEncoding::kAscii) return ReadAscii(element, index);
    const std::size_t size = TypeSize(type);
    if (pos_ + size > data_.size()) Truncated(element, index);
    const char* bytes = data_.data() + pos_;
    pos_ += size;
    return DecodeBinary(bytes,
                        type,
                        (encoding_ == PlyEncoding::kBinaryLittleEndian) !=
                            (std::endian::native == std::endian::little));
  }

  [[noreturn]] void Truncated(std::string_view element, std::uint64_t index) const {
    std::ostringstream message;
    message << file_ << ": truncated PLY: the data ends inside " << element << " " << index;
    throw FormatError(message.str());
  }

 private:
  double ReadAscii(std::string_view element, std::uint64_t index) {
    while (pos_ < data_.size() && std::isspace(static_cast<unsigned char>(data_[pos_]))) ++pos_;
    if (pos_ >= data_.size()) Truncated(element, index);
    std::size_t end = pos_;
    while (end < data_.size() && !std::isspace(static_cast<unsigned char>(data_[end]))) ++end;
    double value = 0.0;
    const char* first = data_.data() + pos_;
    const char* last = data_.data() + end;
    if (*first == '+') ++first;  // from_chars does not take a leading '+'
    const auto result = std::from_chars(first, last, value);
    if (result.ec != std::errc() || result.ptr != last) {
      FRINGE_THROW(FormatError) << file_ << ": PLY " << element << " " << index
                                << ": not a number: \""
                                << std::string_view(data_.data() + pos_,
                                                    std::min<std::size_t>(end - pos_, 32))
                                << "\"";
    }
    pos_ = end;
    return value;
  }

  const std::string& data_;
  std::size_t pos_;
  PlyEncoding encoding_;
  const std::string& file_;
};

int FindProperty(const PlyElement& element, std::initializer_list<std::string_view> names) {
  for (std::string_view name : names) {
    for (std::size_t i = 0; i < element.properties.size(); ++i) {
      if (!element.properties[i].is_list && element.properties[i].name == name) {
        return static_cast<int>(i);
      }
    }
  }
  return -1;
}

uchar ColorByte(double value, PlyType type) {
  // Integer colours are 0..255; float colours are taken as 0..1 (as some tools write them).
  const double v = IsFloatType(type) ? value * 255.0 : value;
  if (!(v > 0.0)) return 0;
  if (v >= 255.0) return 255;
  return static_cast<uchar>(std::lround(v));
}

}  // namespace

PointCloud PointCloudFromMap(const cv::Mat& xyz,
                             const cv::Mat& valid,
                             const cv::Mat& texture,
                             const cv::Mat& normals,
                             const cv::Mat& quality) {
  if (xyz.empty() || xyz.type() != CV_32FC3) {
    FRINGE_THROW(InvalidArgumentError)
        << "PointCloudFromMap: xyz must be a non-empty CV_32FC3 map (got " << TypeText(xyz) << ")";
  }
  const cv::Size size = xyz.size();
  CheckAttributeMap(valid, size, {CV_8UC1}, "valid", "CV_8UC1");
  CheckAttributeMap(
      texture, size, {CV_8UC1, CV_8UC3, CV_32FC1}, "texture", "CV_8UC1, CV_8UC3 (BGR) or CV_32FC1");
  CheckAttributeMap(normals, size, {CV_32FC3}, "normals", "CV_32FC3");
  CheckAttributeMap(quality, size, {CV_32FC1}, "quality", "CV_32FC1");

  const int rows = size.height;
  const int cols = size.width;
  // Pass 1: points per row; pass 2: fill at the row's prefix offset.
  std::vector<std::size_t> offsets(static_cast<std::size_t>(rows) + 1, 0);
  ParallelForRows(rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const cv::Vec3f* p = xyz.ptr<cv::Vec3f>(y);
      const uchar* v = valid.empty() ? nullptr : valid.ptr<uchar>(y);
      std::size_t n = 0;
      for (int x = 0; x < cols; ++x) n += (v == nullptr || v[x] != 0) && IsFinitePoint(p[x]);
      offsets[static_cast<std::size_t>(y) + 1] = n;
    }
  });
  for (int y = 0; y < rows; ++y) offsets[y + 1] += offsets[y];
  const std::size_t count = offsets[rows];

  PointCloud cloud;
  cloud.points.resize(count);
  if (!texture.empty()) cloud.colors.resize(count);
  if (!normals.empty()) cloud.normals.resize(count);
  if (!quality.empty()) cloud.quality.resize(count);
  ParallelForRows(rows, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const cv::Vec3f* p = xyz.ptr<cv::Vec3f>(y);
      const uchar* v = valid.empty() ? nullptr : valid.ptr<uchar>(y);
      std::size_t k = offsets[y];
      for (int x = 0; x < cols; ++x) {
        if ((v != nullptr && v[x] == 0) || !IsFinitePoint(p[x])) continue;
        cloud.points[k] = p[x];
        if (!texture.empty()) {
          switch (texture.type()) {
            case CV_8UC1: {
              const uchar g = texture.ptr<uchar>(y)[x];
              cloud.colors[k] = cv::Vec3b(g, g, g);
              break;
            }
            case CV_8UC3: {
              const cv::Vec3b bgr = texture.ptr<cv::Vec3b>(y)[x];
              cloud.colors[k] = cv::Vec3b(bgr[2], bgr[1], bgr[0]);
              break;
            }
            default: {
              const uchar g = TextureByte(texture.ptr<float>(y)[x]);
              cloud.colors[k] = cv::Vec3b(g, g, g);
              break;
            }
          }
        }
        if (!normals.empty()) cloud.normals[k] = normals.ptr<cv::Vec3f>(y)[x];
        if (!quality.empty()) cloud.quality[k] = quality.ptr<float>(y)[x];
        ++k;
      }
    }
  });
  return cloud;
}

void WritePly(const PointCloud& cloud, const std::filesystem::path& path, PlyFormat format) {
  const std::string file = path.string();
  const std::size_t count = cloud.points.size();
  auto check_size = [&](std::size_t size, const char* name) {
    if (size != 0 && size != count) {
      FRINGE_THROW(InvalidArgumentError)
          << file << ": " << name << " has " << size << " entries, expected 0 or " << count
          << " (one per point)";
    }
  };
  check_size(cloud.colors.size(), "colors");
  check_size(cloud.normals.size(), "normals");
  check_size(cloud.quality.size(), "quality");
  for (std::size_t i = 0; i < count; ++i) {
    if (!IsFinitePoint(cloud.points[i])) {
      FRINGE_THROW(InvalidArgumentError)
          << file << ": points[" << i << "] = (" << cloud.points[i][0] << ", " << cloud.points[i][1]
          << ", " << cloud.points[i][2]
          << ") is not finite (drop invalid points first, e.g. with PointCloudFromMap)";
    }
  }
  const bool has_colors = !cloud.colors.empty() && count > 0;
  const bool has_normals = !cloud.normals.empty() && count > 0;
  const bool has_quality = !cloud.quality.empty() && count > 0;

  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) FRINGE_THROW(IoError) << file << ": cannot open for writing";

  std::string header = "ply\n";
  header +=
      format == PlyFormat::kAscii ? "format ascii 1.0\n" : "format binary_little_endian 1.0\n";
  header += "comment generated by fringe\n";
  header += "element vertex " + std::to_string(count) + "\n";
  header += "property float x\nproperty float y\nproperty float z\n";
  if (has_colors) header += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (has_normals) header += "property float nx\nproperty float ny\nproperty float nz\n";
  if (has_quality) header += "property float quality\n";
  header += "end_header\n";
  out.write(header.data(), static_cast<std::streamsize>(header.size()));

  constexpr std::size_t kChunk = 1 << 16;  // points per buffered write
  std::string buffer;
  if (format == PlyFormat::kBinaryLittleEndian) {
    const std::size_t stride =
        12 + (has_colors ? 3 : 0) + (has_normals ? 12 : 0) + (has_quality ? 4 : 0);
    for (std::size_t begin = 0; begin < count; begin += kChunk) {
      const std::size_t end = std::min(count, begin + kChunk);
      buffer.resize((end - begin) * stride);
      char* w = buffer.data();
      auto put_float = [&w](float value) {
        value = ToLittleEndian(value);
        std::memcpy(w, &value, 4);
        w += 4;
      };
      for (std::size_t i = begin; i < end; ++i) {
        for (int c = 0; c < 3; ++c) put_float(cloud.points[i][c]);
        if (has_colors) {
          std::memcpy(w, &cloud.colors[i][0], 3);
          w += 3;
        }
        if (has_normals) {
          for (int c = 0; c < 3; ++c) put_float(cloud.normals[i][c]);
        }
        if (has_quality) put_float(cloud.quality[i]);
      }
      out.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    }
  } else {
    for (std::size_t begin = 0; begin < count; begin += kChunk) {
      const std::size_t end = std::min(count, begin + kChunk);
      buffer.clear();
      for (std::size_t i = begin; i < end; ++i) {
        for (int c = 0; c < 3; ++c) {
          if (c > 0) buffer += ' ';
          AppendFloat(&buffer, cloud.points[i][c]);
        }
        if (has_colors) {
          for (int c = 0; c < 3; ++c) {
            buffer += ' ';
            AppendInt(&buffer, cloud.colors[i][c]);
          }
        }
        if (has_normals) {
          for (int c = 0; c < 3; ++c) {
            buffer += ' ';
            AppendFloat(&buffer, cloud.normals[i][c]);
          }
        }
        if (has_quality) {
          buffer += ' ';
          AppendFloat(&buffer, cloud.quality[i]);
        }
        buffer += '\n';
      }
      out.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    }
  }
  out.close();
  if (!out) FRINGE_THROW(IoError) << file << ": write failed (disk full?)";
}

PointCloud ReadPly(const std::filesystem::path& path) {
  const std::string file = path.string();
  const std::string data = io_internal::ReadWholeFile(path, file, "a PLY file");

  const PlyHeader header = ParsePlyHeader(data, file);
  const auto vertex_it = std::find_if(header.elements.begin(),
                                      header.elements.end(),
                                      [](const PlyElement& e) { return e.name == "vertex"; });
  if (vertex_it == header.elements.end()) {
    FRINGE_THROW(FormatError) << file << ": PLY has no vertex element";
  }
  const PlyElement& vertex = *vertex_it;
  const int ix = FindProperty(vertex, {"x"});
  const int iy = FindProperty(vertex, {"y"});
  const int iz = FindProperty(vertex, {"z"});
  if (ix < 0 || iy < 0 || iz < 0) {
    FRINGE_THROW(FormatError) << file << ": PLY vertex element lacks x, y or z";
  }
  const int ir = FindProperty(vertex, {"red", "diffuse_red", "r"});
  const int ig = FindProperty(vertex, {"green", "diffuse_green", "g"});
  const int ib = FindProperty(vertex, {"blue", "diffuse_blue", "b"});
  const int inx = FindProperty(vertex, {"nx"});
  const int iny = FindProperty(vertex, {"ny"});
  const int inz = FindProperty(vertex, {"nz"});
  const int iq = FindProperty(vertex, {"quality", "scalar_quality"});
  const bool has_colors = ir >= 0 && ig >= 0 && ib >= 0;
  const bool has_normals = inx >= 0 && iny >= 0 && inz >= 0;
  const bool has_quality = iq >= 0;

  PlyDataReader reader(data, header.data_offset, header.encoding, file);
  const bool binary = header.encoding != PlyEncoding::kAscii;
  PointCloud cloud;
  std::vector<double> values;
  for (const PlyElement& element : header.elements) {
    // Refuse counts the remaining bytes cannot hold before allocating anything.
    // An ASCII item holds at least one value and a separator (the last may lack it).
    const std::size_t min_item = binary ? element.MinBinaryItemSize() : 2;
    const std::size_t available = binary ? reader.Remaining() : reader.Remaining() + 1;
    if (!element.properties.empty() && element.count > available / min_item) {
      FRINGE_THROW(FormatError) << file << ": truncated PLY: " << element.count << " "
                                << element.name << " items need at least "
                                << element.count * min_item << " bytes, " << reader.Remaining()
                                << " remain";
    }
    const bool is_vertex = &element == &vertex;
    if (!is_vertex && binary && !element.HasLists()) {
      reader.Skip(element.count * element.FixedStride());
      continue;
    }
    if (is_vertex) {
      cloud.points.resize(element.count);
      if (has_colors) cloud.colors.resize(element.count);
      if (has_normals) cloud.normals.resize(element.count);
      if (has_quality) cloud.quality.resize(element.count);
    }
    if (is_vertex && binary && !element.HasLists()) {
      // Fixed-size records: decode the wanted properties at their offsets.
      const std::size_t stride = element.FixedStride();
      if (element.count * stride > reader.Remaining()) {
        FRINGE_THROW(FormatError) << file << ": truncated PLY: " << element.count
                                  << " vertices need " << element.count * stride << " bytes, "
                                  << reader.Remaining() << " remain ("
                                  << reader.Remaining() / stride << " complete vertices)";
      }
      std::vector<std::size_t> offsets(element.properties.size(), 0);
      for (std::size_t p = 1; p < offsets.size(); ++p) {
        offsets[p] = offsets[p - 1] + TypeSize(element.properties[p - 1].type);
      }
      const bool swap = (header.encoding == PlyEncoding::kBinaryLittleEndian) !=
                        (std::endian::native == std::endian::little);
      const char* base = reader.Position();
      auto value = [&](const char* record, int p) {
        return DecodeBinary(record + offsets[p], element.properties[p].type, swap);
      };
      for (std::uint64_t n = 0; n < element.count; ++n) {
        const char* record = base + n * stride;
        cloud.points[n] = cv::Vec3f(static_cast<float>(value(record, ix)),
                                    static_cast<float>(value(record, iy)),
                                    static_cast<float>(value(record, iz)));
        if (has_colors) {
          cloud.colors[n] = cv::Vec3b(ColorByte(value(record, ir), vertex.properties[ir].type),
                                      ColorByte(value(record, ig), vertex.properties[ig].type),
                                      ColorByte(value(record, ib), vertex.properties[ib].type));
        }
        if (has_normals) {
          cloud.normals[n] = cv::Vec3f(static_cast<float>(value(record, inx)),
                                       static_cast<float>(value(record, iny)),
                                       static_cast<float>(value(record, inz)));
        }
        if (has_quality) cloud.quality[n] = static_cast<float>(value(record, iq));
      }
      break;
    }
    values.resize(element.properties.size());
    for (std::uint64_t n = 0; n < element.count; ++n) {
      for (std::size_t p = 0; p < element.properties.size(); ++p) {
        const PlyProperty& property = element.properties[p];
        if (property.is_list) {
          const double length = reader.Read(property.count_type, element.name, n);
          if (length < 0) {
            FRINGE_THROW(FormatError)
                << file << ": PLY " << element.name << " " << n << ": negative list length";
          }
          for (long k = 0; k < static_cast<long>(length); ++k) {
            reader.Read(property.type, element.name, n);
          }
          values[p] = 0.0;
        } else {
          values[p] = reader.Read(property.type, element.name, n);
        }
      }
      if (!is_vertex) continue;
      cloud.points[n] = cv::Vec3f(static_cast<float>(values[ix]),
                                  static_cast<float>(values[iy]),
                                  static_cast<float>(values[iz]));
      if (has_colors) {
        cloud.colors[n] = cv::Vec3b(ColorByte(values[ir], vertex.properties[ir].type),
                                    ColorByte(values[ig], vertex.properties[ig].type),
                                    ColorByte(values[ib], vertex.properties[ib].type));
      }
      if (has_normals) {
        cloud.normals[n] = cv::Vec3f(static_cast<float>(values[inx]),
                                     static_cast<float>(values[iny]),
                                     static_cast<float>(values[inz]));
      }
      if (has_quality) cloud.quality[n] = static_cast<float>(values[iq]);
    }
    if (is_vertex) break;  // faces and other trailing elements are not needed
  }
  return cloud;
}

void WriteXyzMap(const cv::Mat& xyz, const std::filesystem::path& path) {
  if (xyz.empty() || xyz.type() != CV_32FC3) {
    FRINGE_THROW(InvalidArgumentError)
        << path.string() << ": an XYZ map must be a non-empty CV_32FC3 map (got " << TypeText(xyz)
        << ")";
  }
  io_internal::WriteFloatTiff(xyz, path);
}

cv::Mat ReadXyzMap(const std::filesystem::path& path) {
  return io_internal::ReadFloatTiff(path, 3, "an XYZ map");
}

}  // namespace fringe
