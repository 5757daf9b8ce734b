#include "fringe/mesh/mesh_io.h"

#include "fringe/core/error.h"
#include "fringe/mesh/mesh_io_internal.h"

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cctype>
#include <utility>

#if defined(__unix__) || defined(__APPLE__)
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#define FRINGE_MESH_IO_MMAP 1
#ifndef MAP_POPULATE
#define MAP_POPULATE 0
#endif
#else
#define FRINGE_MESH_IO_MMAP 0
#endif

namespace fringe {
namespace mesh_internal {

FileBytes::FileBytes(FileBytes&& other) noexcept
    : data_(std::exchange(other.data_, nullptr)),
      size_(std::exchange(other.size_, 0)),
      mapped_(std::exchange(other.mapped_, false)) {}

FileBytes& FileBytes::operator=(FileBytes&& other) noexcept {
  if (this != &other) {
    this->~FileBytes();
    data_ = std::exchange(other.data_, nullptr);
    size_ = std::exchange(other.size_, 0);
    mapped_ = std::exchange(other.mapped_, false);
  }
  return *this;
}

FileBytes::~FileBytes() {
#if FRINGE_MESH_IO_MMAP
  if (mapped_) {
    ::munmap(const_cast<char*>(data_), size_);
    return;
  }
#endif
  delete[] data_;
}

FileBytes ReadFileBytes(const std::filesystem::path& path) {
  const std::string file = path.string();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) FRINGE_THROW(IoError) << file << ": does not exist";
  if (std::filesystem::is_directory(path, ec)) {
    FRINGE_THROW(IoError) << file << ": is a folder, expected a mesh file";
  }
  FileBytes bytes;
#if FRINGE_MESH_IO_MMAP
  const int fd = ::open(file.c_str(), O_RDONLY);
  if (fd < 0) FRINGE_THROW(IoError) << file << ": cannot open for reading";
  struct stat status;
  if (::fstat(fd, &status) == 0 && status.st_size > 0) {
    void* data = ::mmap(nullptr,
                        static_cast<std::size_t>(status.st_size),
                        PROT_READ,
                        MAP_PRIVATE | MAP_POPULATE,
                        fd,
                        0);
    if (data != MAP_FAILED) {
      bytes.data_ = static_cast<const char*>(data);
      bytes.size_ = static_cast<std::size_t>(status.st_size);
      bytes.mapped_ = true;
    }
  }
  ::close(fd);
  if (bytes.mapped_) return bytes;
    // Not mappable (empty, a pipe, ...): read it.
#endif
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) FRINGE_THROW(IoError) << file << ": cannot open for reading";
  const std::streamoff size = in.tellg();
  if (size < 0) FRINGE_THROW(IoError) << file << ": cannot determine the file size";
  if (size == 0) return bytes;
  auto* data = new char[static_cast<std::size_t>(size)];  // not zero-filled
  bytes.data_ = data;
  bytes.size_ = static_cast<std::size_t>(size);
  in.seekg(0);
  if (!in.read(data, size)) FRINGE_THROW(IoError) << file << ": read error";
  return bytes;
}

OutputFile::OutputFile(const std::filesystem::path& path)
    : file_(path.string()), out_(path, std::ios::binary | std::ios::trunc) {
  if (!out_) FRINGE_THROW(IoError) << file_ << ": cannot open for writing";
}

void OutputFile::Write(std::string_view bytes) {
  out_.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out_) FRINGE_THROW(IoError) << file_ << ": write failed (disk full?)";
}

void OutputFile::Close() {
  out_.close();
  if (!out_) FRINGE_THROW(IoError) << file_ << ": write failed (disk full?)";
}

void WriteTexture(const cv::Mat& texture, const std::filesystem::path& path) {
  bool written = false;
  try {
    written = cv::imwrite(path.string(), texture);
  } catch (const cv::Exception& e) {
    FRINGE_THROW(IoError) << path.string() << ": cannot write the texture image (" << e.what()
                          << ")";
  }
  if (!written) FRINGE_THROW(IoError) << path.string() << ": cannot write the texture image";
}

cv::Mat ReadTexture(const std::filesystem::path& path, const std::string& owner) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    FRINGE_THROW(FormatError) << owner << ": texture \"" << path.string() << "\" does not exist";
  }
  cv::Mat image = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  if (image.empty()) {
    FRINGE_THROW(FormatError) << owner << ": texture \"" << path.string()
                              << "\" cannot be read as an image";
  }
  if (image.depth() == CV_16U) {
    image.convertTo(image, CV_8U, 1.0 / 257.0);
  } else if (image.depth() != CV_8U) {
    FRINGE_THROW(FormatError) << owner << ": texture \"" << path.string()
                              << "\" is not an 8- or 16-bit image";
  }
  if (image.channels() == 2 || image.channels() == 4) {
    // Drop alpha: grey + alpha -> grey, BGRA -> BGR.
    const int keep = image.channels() == 2 ? 1 : 3;
    cv::Mat kept(image.size(), CV_8UC(keep));
    const int from_to[] = {0, 0, 1, 1, 2, 2};
    cv::mixChannels(&image, 1, &kept, 1, from_to, static_cast<std::size_t>(keep));
    image = kept;
  }
  return image;
}

std::filesystem::path Beside(const std::filesystem::path& path, const char* extension) {
  std::filesystem::path beside = path;
  beside.replace_extension(extension);
  return beside;
}

void CheckReadMesh(const SurfaceMesh& mesh, const std::string& file) {
  std::string why;
  if (!mesh.IsValid(&why)) FRINGE_THROW(FormatError) << file << ": " << why;
}

}  // namespace mesh_internal

MeshFileFormat MeshFileFormatFromPath(const std::filesystem::path& path) {
  std::string extension = path.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(), [](unsigned char c) {
    return static_cast<char>(std::tolower(c));
  });
  if (extension == ".ply") return MeshFileFormat::kPly;
  if (extension == ".obj") return MeshFileFormat::kObj;
  if (extension == ".stl") return MeshFileFormat::kStl;
  FRINGE_THROW(InvalidArgumentError)
      << path.string() << ": unknown mesh format \"" << path.extension().string()
      << "\" (expected .ply, .obj or .stl)";
}

bool MeshWriteOptions::IsValid(std::string* why) const { return true; }

void WriteSurfaceMesh(const SurfaceMesh& mesh,
                      const std::filesystem::path& path,
                      const MeshWriteOptions& options) {
  const MeshFileFormat format = MeshFileFormatFromPath(path);
  CheckMesh(mesh, path.string());
  switch (format) {
    case MeshFileFormat::kPly:
      mesh_internal::WritePlyMesh(mesh, path, options);
      return;
    case MeshFileFormat::kObj:
      mesh_internal::WriteObjMesh(mesh, path, options);
      return;
    case MeshFileFormat::kStl:
      mesh_internal::WriteStlMesh(mesh, path, options);
      return;
  }
}

SurfaceMesh ReadSurfaceMesh(const std::filesystem::path& path) {
  const MeshFileFormat format = MeshFileFormatFromPath(path);
  const std::string file = path.string();
  const mesh_internal::FileBytes file_bytes = mesh_internal::ReadFileBytes(path);
  const std::string_view bytes = file_bytes.view();
  if (bytes.empty()) FRINGE_THROW(FormatError) << file << ": no vertices";
  SurfaceMesh mesh;
  switch (format) {
    case MeshFileFormat::kPly:
      mesh = mesh_internal::ReadPlyMesh(bytes, path, file);
      break;
    case MeshFileFormat::kObj:
      mesh = mesh_internal::ReadObjMesh(bytes, path, file);
      break;
    case MeshFileFormat::kStl:
      mesh = mesh_internal::ReadStlMesh(bytes, file);
      break;
  }
  mesh_internal::CheckReadMesh(mesh, file);
  return mesh;
}

}  // namespace fringe
