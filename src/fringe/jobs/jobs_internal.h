// What the job files share (not installed).
#pragma once

#include "fringe/io/file_util.h"
#include "fringe/io/json_util.h"
#include "fringe/sim/scene.h"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>

namespace fringe::jobs_internal {

/// Writes a job's JSON report (2-space indent) to `path`, creating its folder; nothing when
/// `path` is empty. IoError naming the path on failure.
inline void WriteReport(const nlohmann::json& report, const std::filesystem::path& path) {
  if (path.empty()) return;
  io_internal::CreateParentFolder(path);
  io_internal::WriteJsonFile(report, path, 2);
}

/// A built-in scene by name or a fringe-scene/1 file. Throws InvalidArgumentError naming the
/// built-in scenes when it is neither.
Scene LoadScene(const std::string& name);

}  // namespace fringe::jobs_internal
