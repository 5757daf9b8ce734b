#include "fringe/jobs/register_job.h"

#include "fringe/core/error.h"
#include "fringe/io/json_util.h"
#include "fringe/io/ply.h"
#include "fringe/jobs/jobs_internal.h"
#include "fringe/mesh/mesh_io.h"
#include "fringe/mesh/organized.h"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <sstream>
#include <vector>

namespace fringe {
namespace fs = std::filesystem;
namespace {

// A view: a mesh or cloud file, or an XYZ map's usable points.
SurfaceMesh ReadView(const fs::path& path) {
  std::string extension = path.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(), [](unsigned char c) {
    return static_cast<char>(std::tolower(c));
  });
  if (extension == ".tif" || extension == ".tiff") {
    OrganizedMap map;
    map.xyz = ReadXyzMap(path);
    SurfaceMesh cloud = OrganizedMapToCloud(map);
    if (cloud.VertexCount() == 0) {
      FRINGE_THROW(FormatError) << path.string() << ": the XYZ map has no finite point";
    }
    return cloud;
  }
  return ReadSurfaceMesh(path);
}

void ReadLandmarks(const fs::path& path,
                   std::vector<Eigen::Vector3d>* source,
                   std::vector<Eigen::Vector3d>* target) {
  std::ifstream in(path);
  if (!in) FRINGE_THROW(IoError) << path.string() << ": cannot open the landmarks";
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (line.find_first_not_of(" \t\r") == std::string::npos || line[0] == '#') continue;
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream fields(line);
    double v[6];
    int count = 0;
    while (count < 6 && fields >> v[count]) ++count;
    if (count != 6) {
      if (number == 1 && source->empty()) continue;  // a header line
      FRINGE_THROW(FormatError) << path.string() << ": line " << number
                                << ": expected 6 numbers sx,sy,sz,tx,ty,tz";
    }
    source->emplace_back(v[0], v[1], v[2]);
    target->emplace_back(v[3], v[4], v[5]);
  }
}

}  // namespace

Eigen::Isometry3d ReadPoseJson(const fs::path& path) {
  const nlohmann::json j = io_internal::ReadJsonFile(path);
  const nlohmann::json* m = nullptr;
  if (j.contains("target_from_source"))
    m = &j["target_from_source"];
  else if (j.contains("matrix"))
    m = &j["matrix"];
  if (m == nullptr || !m->is_array() || m->size() != 4) {
    FRINGE_THROW(FormatError) << path.string()
                              << ": expected \"target_from_source\" (or \"matrix\"): 4 rows of 4";
  }
  return jobs_internal::RigidPoseFromJson(
      *m,
      path.string() + ": " + (j.contains("target_from_source") ? "target_from_source" : "matrix"));
}

nlohmann::json RunRegisterJob(const RegisterJob& job, const ProgressCallback& progress) {
  if (job.output.empty()) FRINGE_THROW(InvalidArgumentError) << "register: no output file given";
  if (progress) progress("reading views", 0.0);
  const SurfaceMesh source = ReadView(job.source);
  const SurfaceMesh target = ReadView(job.target);
  if (progress) progress("reading views", 1.0);
  Eigen::Isometry3d init =
      job.init.empty() ? Eigen::Isometry3d::Identity() : ReadPoseJson(job.init);
  nlohmann::json report = {{"format", "fringe-pose/1"},
                           {"source", job.source.string()},
                           {"target", job.target.string()}};
  if (!job.landmarks.empty()) {
    std::vector<Eigen::Vector3d> from, to;
    ReadLandmarks(job.landmarks, &from, &to);
    double rms = 0.0;
    try {
      init = AlignLandmarks(from, to, &rms);
    } catch (const InvalidArgumentError& e) {
      throw InvalidArgumentError(job.landmarks.string() + ": " + e.what());
    }
    report["landmarks"] = from.size();
    report["landmark_rms_mm"] = rms;
  }
  if (job.global_search && (!job.init.empty() || !job.landmarks.empty())) {
    FRINGE_THROW(InvalidArgumentError) << "register: --global searches without a start; drop "
                                       << "--init / --landmarks";
  }
  if (job.icp) {
    if (progress) progress(job.global_search ? "global registration" : "ICP", 0.0);
    Registration r;
    if (job.global_search) {
      GlobalRegistrationOptions global = job.global;
      global.icp = job.options;
      r = RegisterGlobal(source, target, global);
      report["voxel_mm"] = global.voxel_mm;
    } else {
      r = RegisterIcp(source, target, init, job.options);
    }
    if (progress) progress(job.global_search ? "global registration" : "ICP", 1.0);
    report["search"] = job.global_search ? "global (FPFH + RANSAC), then ICP" : "ICP";
    report["method"] = IcpMethodName(job.options.method);
    report["kernel"] = RobustKernelName(job.options.kernel);
    report["target_from_source"] = jobs_internal::MatrixJson(r.target_from_source.matrix());
    report["fitness"] = r.fitness;
    report["inlier_rmse_mm"] = r.inlier_rmse_mm;
    report["correspondences"] = r.correspondences;
    report["covariance"] = jobs_internal::MatrixJson(r.covariance);
    report["reliable"] = r.reliable;
    report["message"] = r.message;
  } else {
    if (job.landmarks.empty()) {
      FRINGE_THROW(InvalidArgumentError) << "register: --no-icp needs --landmarks";
    }
    report["method"] = "landmarks";
    report["target_from_source"] = jobs_internal::MatrixJson(init.matrix());
    report["reliable"] = true;
    report["message"] = "";
  }
  jobs_internal::WriteReport(report, job.output);
  return report;
}

}  // namespace fringe
