// Whole-file reading and folder creation shared by the io readers and writers (and the jobs).
#pragma once

#include <filesystem>
#include <string>

namespace fringe::io_internal {

/// The bytes of a file. Throws IoError "<label>: does not exist" / "is a folder, expected
/// <what>" / "cannot open for reading" / "read error".
std::string ReadWholeFile(const std::filesystem::path& path,
                          const std::string& label,
                          const char* what = "a file");

/// Creates `folder` and its parents when missing. Throws IoError "<folder>: cannot create
/// folder (<reason>)".
void CreateFolder(const std::filesystem::path& folder);

/// Creates the folder `path` will be written into, when it has one.
void CreateParentFolder(const std::filesystem::path& path);

}  // namespace fringe::io_internal
