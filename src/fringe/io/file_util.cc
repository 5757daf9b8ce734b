#include "fringe/io/file_util.h"

#include "fringe/core/error.h"

#include <fstream>

namespace fringe::io_internal {

std::string ReadWholeFile(const std::filesystem::path& path,
                          const std::string& label,
                          const char* what) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) FRINGE_THROW(IoError) << label << ": does not exist";
  if (std::filesystem::is_directory(path, ec)) {
    FRINGE_THROW(IoError) << label << ": is a folder, expected " << what;
  }
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) FRINGE_THROW(IoError) << label << ": cannot open for reading";
  const std::streamoff size = in.tellg();
  if (size < 0) FRINGE_THROW(IoError) << label << ": cannot determine the file size";
  std::string bytes(static_cast<std::size_t>(size), '\0');
  in.seekg(0);
  if (size > 0 && !in.read(bytes.data(), size)) FRINGE_THROW(IoError) << label << ": read error";
  return bytes;
}

void CreateFolder(const std::filesystem::path& folder) {
  std::error_code error;
  std::filesystem::create_directories(folder, error);
  if (error || !std::filesystem::is_directory(folder)) {
    FRINGE_THROW(IoError) << folder.string() << ": cannot create folder (" << error.message()
                          << ")";
  }
}

void CreateParentFolder(const std::filesystem::path& path) {
  if (path.has_parent_path()) CreateFolder(path.parent_path());
}

}  // namespace fringe::io_internal
