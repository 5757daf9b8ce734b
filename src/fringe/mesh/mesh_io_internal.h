// Pieces shared by the PLY, OBJ and STL readers and writers (mesh_io_*.cc).
#pragma once

#include "fringe/mesh/mesh_io.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <charconv>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

namespace fringe::mesh_internal {

/// The bytes of a whole file. On POSIX systems the file is mapped (read-only, pages loaded
/// up front) rather than copied: no copy, no zero-filled buffer, and far fewer page faults,
/// which made reading a 68 MB PLY 15× faster than std::ifstream::read into a buffer.
class FileBytes {
 public:
  FileBytes() = default;
  FileBytes(const FileBytes&) = delete;
  FileBytes& operator=(const FileBytes&) = delete;
  FileBytes(FileBytes&& other) noexcept;
  FileBytes& operator=(FileBytes&& other) noexcept;
  ~FileBytes();

  std::string_view view() const { return {data_, size_}; }

 private:
  friend FileBytes ReadFileBytes(const std::filesystem::path& path);
  const char* data_ = nullptr;
  std::size_t size_ = 0;
  bool mapped_ = false;  // munmap, else delete[]
};

/// Reads the file at `path`. Throws IoError "<path>: does not exist" / "is a folder,
/// expected a mesh file" / "cannot open for reading" / "read error".
FileBytes ReadFileBytes(const std::filesystem::path& path);

/// A binary output file that names itself in its errors. Throws IoError "<path>: cannot
/// open for writing" on construction, "<path>: write failed (disk full?)" from Write/Close.
class OutputFile {
 public:
  explicit OutputFile(const std::filesystem::path& path);
  void Write(std::string_view bytes);
  void Close();

 private:
  std::string file_;
  std::ofstream out_;
};

/// Writes `count` fixed-size records of `stride` bytes each; fill(i, record) writes record i
/// and runs in parallel. Written in chunks so that the buffer stays small.
template <typename Fill>
void WriteRecords(OutputFile* out, std::size_t count, std::size_t stride, Fill&& fill) {
  constexpr std::size_t kChunk = std::size_t{1} << 18;
  std::string buffer;
  for (std::size_t begin = 0; begin < count; begin += kChunk) {
    const std::size_t end = std::min(count, begin + kChunk);
    buffer.resize((end - begin) * stride);
    char* base = buffer.data();
    tbb::parallel_for(tbb::blocked_range<std::size_t>(begin, end, 4096),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        for (std::size_t i = range.begin(); i != range.end(); ++i) {
                          fill(i, base + (i - begin) * stride);
                        }
                      });
    out->Write(buffer);
  }
}

/// Writes `count` text items; line(i, text) appends item i to `text` and runs in parallel
/// over blocks of items, which are written in order.
template <typename Line>
void WriteLines(OutputFile* out, std::size_t count, Line&& line) {
  constexpr std::size_t kBlock = 8192;
  constexpr std::size_t kBlocksPerRound = 32;
  std::vector<std::string> texts(kBlocksPerRound);
  for (std::size_t begin = 0; begin < count; begin += kBlock * kBlocksPerRound) {
    const std::size_t blocks = std::min(kBlocksPerRound, (count - begin + kBlock - 1) / kBlock);
    tbb::parallel_for(std::size_t{0}, blocks, [&](std::size_t b) {
      std::string& text = texts[b];
      text.clear();
      const std::size_t first = begin + b * kBlock;
      const std::size_t last = std::min(count, first + kBlock);
      for (std::size_t i = first; i < last; ++i) line(i, &text);
    });
    for (std::size_t b = 0; b < blocks; ++b) out->Write(texts[b]);
  }
}

/// Stores `value` little-endian at `bytes` (binary PLY and STL are little-endian).
template <typename T>
inline void PutLittleEndian(char* bytes, T value) {
  std::memcpy(bytes, &value, sizeof(T));
  if constexpr (std::endian::native != std::endian::little) std::reverse(bytes, bytes + sizeof(T));
}

/// The shortest text that reads back to the same value (std::to_chars).
inline void AppendNumber(std::string* out, float value) {
  char buffer[32];
  out->append(buffer, std::to_chars(buffer, buffer + sizeof(buffer), value).ptr);
}
inline void AppendNumber(std::string* out, double value) {
  char buffer[32];
  out->append(buffer, std::to_chars(buffer, buffer + sizeof(buffer), value).ptr);
}
inline void AppendNumber(std::string* out, int value) {
  char buffer[16];
  out->append(buffer, std::to_chars(buffer, buffer + sizeof(buffer), value).ptr);
}

/// Parses all of [first, last) as a number (a leading '+' allowed); false when it is not one.
template <typename T>
bool ParseNumber(const char* first, const char* last, T* value) {
  if (first != last && *first == '+') ++first;
  const auto result = std::from_chars(first, last, *value);
  return result.ec == std::errc() && result.ptr == last && first != last;
}

/// Writes `texture` (CV_8UC1 or CV_8UC3 BGR) as a PNG. Throws IoError naming the file.
void WriteTexture(const cv::Mat& texture, const std::filesystem::path& path);
/// Reads a texture image as CV_8UC1 or CV_8UC3 BGR (alpha dropped, 16-bit scaled to 8).
/// `owner` is the mesh file that names it. Throws FormatError "<owner>: texture \"<path>\"
/// does not exist" / "... cannot be read as an image".
cv::Mat ReadTexture(const std::filesystem::path& path, const std::string& owner);

/// The file beside `path` with the same stem and extension `extension` (".png").
std::filesystem::path Beside(const std::filesystem::path& path, const char* extension);

/// Throws FormatError "<file>: <why>" when the mesh read from `file` is not valid.
void CheckReadMesh(const SurfaceMesh& mesh, const std::string& file);

// One reader and writer per format; `bytes` is the whole file, `file` its name for errors.
SurfaceMesh ReadPlyMesh(std::string_view bytes,
                        const std::filesystem::path& path,
                        const std::string& file);
SurfaceMesh ReadObjMesh(std::string_view bytes,
                        const std::filesystem::path& path,
                        const std::string& file);
SurfaceMesh ReadStlMesh(std::string_view bytes, const std::string& file);
void WritePlyMesh(const SurfaceMesh& mesh,
                  const std::filesystem::path& path,
                  const MeshWriteOptions& options);
void WriteObjMesh(const SurfaceMesh& mesh,
                  const std::filesystem::path& path,
                  const MeshWriteOptions& options);
void WriteStlMesh(const SurfaceMesh& mesh,
                  const std::filesystem::path& path,
                  const MeshWriteOptions& options);

}  // namespace fringe::mesh_internal
