// Whole-file reading shared by the io readers.
#pragma once

#include <filesystem>
#include <string>

namespace fringe::io_internal {

/// The bytes of a file. Throws IoError "<label>: does not exist" / "is a folder, expected
/// <what>" / "cannot open for reading" / "read error".
std::string ReadWholeFile(const std::filesystem::path& path,
                          const std::string& label,
                          const char* what = "a file");

}  // namespace fringe::io_internal
