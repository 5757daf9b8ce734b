#include "fringe/jobs/mesh_job.h"

#include "fringe/core/error.h"
#include "fringe/core/names.h"
#include "fringe/core/timing.h"
#include "fringe/io/ply.h"
#include "fringe/jobs/jobs_internal.h"
#include "fringe/mesh/operations.h"
#include "fringe/mesh/outliers.h"
#include "fringe/mesh/section.h"
#include "fringe/mesh/smooth.h"
#include "fringe/mesh/topology.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <map>
#include <set>

namespace fringe {
namespace fs = std::filesystem;
namespace {

constexpr NamedValue<MeshStepKind> kStepNames[] = {
    {MeshStepKind::kOutliers, "outliers"},
    {MeshStepKind::kTriangulate, "triangulate"},
    {MeshStepKind::kSmooth, "smooth"},
    {MeshStepKind::kDecimate, "decimate"},
    {MeshStepKind::kSubdivide, "subdivide"},
    {MeshStepKind::kNormals, "normals"},
    {MeshStepKind::kPoisson, "poisson"},
    {MeshStepKind::kComponents, "components"},
    {MeshStepKind::kFillHoles, "fill-holes"},
    {MeshStepKind::kTransform, "transform"},
    {MeshStepKind::kSection, "section"},
};

std::string StepLabel(MeshStepKind kind, const std::string& spec) {
  return "--" + std::string(MeshStepName(kind)) + (spec.empty() ? "" : " " + spec);
}

// The parameters of one step: typed getters with defaults; whatever the step did not ask
// for is an error naming the keys it knows.
class Params {
 public:
  Params(MeshStepKind kind, const std::string& spec, const StepSpec& parsed)
      : label_(StepLabel(kind, spec)), parsed_(parsed) {}

  double Double(const std::string& key, double fallback) {
    known_.push_back(key);
    const std::string* text = Find(key);
    if (text == nullptr) return fallback;
    double value = 0.0;
    const auto [end, error] = std::from_chars(text->data(), text->data() + text->size(), value);
    if (error != std::errc() || end != text->data() + text->size() || !std::isfinite(value)) {
      FRINGE_THROW(InvalidArgumentError)
          << label_ << ": " << key << "=" << *text << " is not a finite number";
    }
    return value;
  }
  int Int(const std::string& key, int fallback) {
    const double value = Double(key, fallback);
    if (value != std::floor(value) || std::abs(value) > 2e9) {
      FRINGE_THROW(InvalidArgumentError) << label_ << ": " << key << " must be an integer";
    }
    return static_cast<int>(value);
  }
  bool Flag(const std::string& key) {
    known_.push_back(key);
    const std::string* text = Find(key);
    if (text == nullptr) return false;
    if (*text == "1" || *text == "true" || *text == "yes" || text->empty()) return true;
    if (*text == "0" || *text == "false" || *text == "no") return false;
    FRINGE_THROW(InvalidArgumentError)
        << label_ << ": " << key << "=" << *text << " is not a flag (1/0, true/false)";
  }
  bool Has(const std::string& key) const { return Find(key) != nullptr; }
  const std::string& method() const { return parsed_.method; }
  const std::string& label() const { return label_; }

  /// Throws for a parameter the step did not read.
  void Finish() const {
    for (const auto& [key, value] : parsed_.parameters) {
      if (std::find(known_.begin(), known_.end(), key) != known_.end()) continue;
      std::string list;
      for (const std::string& k : known_) list += (list.empty() ? "" : ", ") + k;
      FRINGE_THROW(InvalidArgumentError)
          << label_ << ": unknown parameter \"" << key << "\" (expected "
          << (list.empty() ? "none" : "one of " + list) << ")";
    }
  }

 private:
  const std::string* Find(const std::string& key) const {
    for (const auto& [k, v] : parsed_.parameters) {
      if (k == key) return &v;
    }
    return nullptr;
  }
  std::string label_;
  StepSpec parsed_;
  std::vector<std::string> known_;
};

// The data between steps: an organized map until something needs triangles, then a mesh.
struct Work {
  bool organized = false;
  ViewModel view;
  OrganizedMap map;
  SurfaceMesh mesh;
};

OrganizedTriangulationOptions TriangulationOptions(Params* p, const ViewModel& view) {
  OrganizedTriangulationOptions options;
  options.view = view;
  options.max_edge_footprints = p->Double("edge", options.max_edge_footprints);
  options.max_obliquity_deg = p->Double("obliquity", options.max_obliquity_deg);
  options.max_depth_jump_mm = p->Double("jump", options.max_depth_jump_mm);
  const auto vector_of = [&](const char* x, const char* y, const char* z, Eigen::Vector3f* out) {
    if (!p->Has(x) && !p->Has(y) && !p->Has(z)) {
      p->Double(x, 0.0), p->Double(y, 0.0), p->Double(z, 0.0);  // known keys
      return false;
    }
    *out = Eigen::Vector3f(static_cast<float>(p->Double(x, 0.0)),
                           static_cast<float>(p->Double(y, 0.0)),
                           static_cast<float>(p->Double(z, 0.0)));
    return true;
  };
  Eigen::Vector3f v;
  if (vector_of("vx", "vy", "vz", &v)) {
    options.view.viewpoint = v;
    options.view.direction.setZero();
  }
  if (vector_of("dx", "dy", "dz", &v)) options.view.direction = v;
  options.keep_isolated_vertices = p->Flag("isolated");
  return options;
}

nlohmann::json Triangulate(Work* work, const OrganizedTriangulationOptions& options) {
  OrganizedTriangulationSummary summary;
  work->mesh = TriangulateOrganizedMap(work->map, options, &summary);
  work->organized = false;
  work->map = {};
  if (work->mesh.VertexCount() == 0) {
    FRINGE_THROW(InvalidArgumentError) << "triangulation: the XYZ map has no usable pixel";
  }
  return {{"usable_pixels", summary.usable_pixels},
          {"candidate_triangles", summary.candidate_triangles},
          {"rejected_edge", summary.rejected_edge},
          {"rejected_obliquity", summary.rejected_obliquity},
          {"rejected_depth_jump", summary.rejected_depth_jump}};
}

// Steps that need a mesh triangulate an organized map first, with the default criteria.
void NeedMesh(Work* work, nlohmann::json* reports) {
  if (!work->organized) return;
  const auto start = std::chrono::steady_clock::now();
  OrganizedTriangulationOptions options;
  options.view = work->view;
  nlohmann::json details = Triangulate(work, options);
  reports->push_back({{"step", "triangulate"},
                      {"spec", "organized (automatic, default criteria)"},
                      {"details", details},
                      {"vertices", work->mesh.VertexCount()},
                      {"triangles", work->mesh.TriangleCount()},
                      {"ms", MillisecondsSince(start)}});
}

void NeedTriangles(const Work& work, const Params& p) {
  if (!work.mesh.HasTriangles()) {
    FRINGE_THROW(InvalidArgumentError)
        << p.label() << ": needs a triangle mesh; the input is a point cloud (reconstruct one "
        << "with --poisson first)";
  }
}

nlohmann::json RunOutliers(Work* work, Params* p) {
  OutlierOptions options;
  options.method = ParseOutlierMethod(p->method().empty() ? "statistical" : p->method());
  switch (options.method) {
    case OutlierMethod::kStatistical:
      options.k = p->Int("k", options.k);
      options.std_ratio = p->Double("std", options.std_ratio);
      options.window_px = p->Int("window", options.window_px);
      break;
    case OutlierMethod::kRadius:
      options.radius_mm = p->Double("radius", options.radius_mm);
      options.min_neighbours = p->Int("neighbours", options.min_neighbours);
      options.window_px = p->Int("window", options.window_px);
      if (!p->Has("radius")) {
        FRINGE_THROW(InvalidArgumentError) << p->label() << ": radius=<mm> is required";
      }
      break;
    case OutlierMethod::kRange: {
      const double inf = std::numeric_limits<double>::infinity();
      const Eigen::Vector3f lo(static_cast<float>(p->Double("xmin", -inf)),
                               static_cast<float>(p->Double("ymin", -inf)),
                               static_cast<float>(p->Double("zmin", -inf)));
      const Eigen::Vector3f hi(static_cast<float>(p->Double("xmax", inf)),
                               static_cast<float>(p->Double("ymax", inf)),
                               static_cast<float>(p->Double("zmax", inf)));
      options.box = Eigen::AlignedBox3f(lo, hi);
      if (options.box.isEmpty()) {
        FRINGE_THROW(InvalidArgumentError) << p->label() << ": the range is empty (min > max)";
      }
      break;
    }
  }
  p->Finish();
  OutlierSummary summary;
  if (work->organized) {
    RemoveOrganizedOutliers(&work->map, options, &summary);
  } else {
    work->mesh = RemoveOutliers(work->mesh, options, &summary);
  }
  nlohmann::json details = {{"method", OutlierMethodName(options.method)},
                            {"search", work->organized ? "pixel window" : "k-d tree"},
                            {"tested", summary.tested},
                            {"removed", summary.removed}};
  if (std::isfinite(summary.threshold_mm)) details["threshold_mm"] = summary.threshold_mm;
  return details;
}

nlohmann::json RunSmooth(Work* work, Params* p, const ProgressCallback& progress) {
  SmoothOptions options;
  options.method = ParseSmoothMethod(p->method().empty() ? "taubin" : p->method());
  options.iterations = p->Int("iterations", options.iterations);
  switch (options.method) {
    case SmoothMethod::kLaplacian:
      options.lambda = p->Double("lambda", options.lambda);
      break;
    case SmoothMethod::kTaubin:
      options.lambda = p->Double("lambda", options.lambda);
      options.mu = p->Double("mu", options.mu);
      break;
    case SmoothMethod::kHc:
      options.hc_alpha = p->Double("alpha", options.hc_alpha);
      options.hc_beta = p->Double("beta", options.hc_beta);
      break;
    case SmoothMethod::kCurvatureFlow:
      options.flow_step_mm2 = p->Double("step", options.flow_step_mm2);
      break;
    case SmoothMethod::kFairing:
      options.normal_threshold = p->Double("threshold", options.normal_threshold);
      break;
    case SmoothMethod::kBilateral:
      options.sigma_c_mm = p->Double("sigma_c", options.sigma_c_mm);
      options.sigma_s_mm = p->Double("sigma_s", options.sigma_s_mm);
      break;
    case SmoothMethod::kSusan:
      options.susan_t_mm = p->Double("t", options.susan_t_mm);
      options.susan_sigma_px = p->Double("sigma_px", options.susan_sigma_px);
      options.radius_px = p->Int("radius", options.radius_px);
      break;
    case SmoothMethod::kDepthMean:
    case SmoothMethod::kDepthMedian:
      options.radius_px = p->Int("radius", options.radius_px);
      break;
    default:
      break;
  }
  if (!IsDepthMapMethod(options.method)) options.keep_boundary = p->Flag("keep_boundary");
  p->Finish();
  SmoothSummary summary;
  if (IsDepthMapMethod(options.method)) {
    if (!work->organized) {
      FRINGE_THROW(InvalidArgumentError)
          << p->label() << ": filters the depth of an XYZ map; the data is no longer one (give "
          << "it before any step that makes a mesh, with an XYZ-map input)";
    }
    if (work->map.valid.empty()) work->map.valid = UsablePixels(work->map);
    summary = SmoothDepthMap(&work->map.xyz, work->map.valid, options, progress);
  } else {
    summary = SmoothMesh(&work->mesh, options, progress);
  }
  return {{"method", SmoothMethodName(options.method)},
          {"iterations", summary.iterations},
          {"mean_displacement_mm", summary.mean_displacement_mm},
          {"max_displacement_mm", summary.max_displacement_mm}};
}

nlohmann::json RunDecimate(Work* work, Params* p) {
  if (!p->method().empty() && p->method() != "quadric") {
    FRINGE_THROW(InvalidArgumentError)
        << p->label() << ": unknown decimation method \"" << p->method() << "\" (expected quadric)";
  }
  DecimateOptions options;
  const long before = static_cast<long>(work->mesh.TriangleCount());
  options.target_triangles = p->Int("triangles", 0);
  const double ratio = p->Double("ratio", 0.0);
  options.max_error = p->Double("error", options.max_error);
  options.boundary_weight = p->Double("boundary_weight", options.boundary_weight);
  p->Finish();
  if (ratio != 0.0) {
    if (!(ratio > 0.0 && ratio < 1.0)) {
      FRINGE_THROW(InvalidArgumentError) << p->label() << ": ratio must be in (0, 1)";
    }
    options.target_triangles = std::max(1L, std::lround(ratio * static_cast<double>(before)));
  }
  if (options.target_triangles == 0 && options.max_error == 0.0) {
    FRINGE_THROW(InvalidArgumentError)
        << p->label() << ": give triangles=<count>, ratio=<fraction> or error=<mm⁴>";
  }
  work->mesh = DecimateMesh(work->mesh, options);
  return {{"target_triangles", options.target_triangles},
          {"max_error", options.max_error},
          {"triangles_before", before}};
}

nlohmann::json RunPoisson(Work* work, Params* p) {
  PoissonOptions options;
  options.depth = p->Int("depth", options.depth);
  options.scale = static_cast<float>(p->Double("scale", options.scale));
  options.linear_fit = p->Flag("linear");
  options.trim_density_quantile = p->Double("trim", options.trim_density_quantile);
  const int k = p->Int("k", 30);
  p->Finish();
  SurfaceMesh points;
  if (work->organized) {
    points = OrganizedMapToCloud(work->map);
    work->organized = false;
    work->map = {};
  } else {
    points = work->mesh;
    points.triangles.clear();
  }
  bool estimated = false;
  if (points.normals.empty()) {
    if (work->mesh.HasTriangles()) {
      ComputeVertexNormals(&work->mesh);
      points.normals = work->mesh.normals;
    } else {
      EstimateCloudNormals(&points, k);
      estimated = true;
    }
  }
  // Points without a normal (lone pixels of an organized map) cannot orient the surface.
  std::vector<std::uint8_t> oriented(points.VertexCount());
  for (std::size_t v = 0; v < oriented.size(); ++v)
    oriented[v] = points.normals[v].squaredNorm() > 0.5f;
  points = SelectVertices(points, oriented);
  const PoissonResult result = ReconstructPoisson(points, options);
  work->mesh = result.mesh;
  const TopologySummary topology = SummarizeTopology(work->mesh);
  return {{"depth", options.depth},
          {"points", points.VertexCount()},
          {"estimated_normals", estimated},
          {"trimmed_vertices", result.trimmed_vertices},
          {"closed", topology.closed()},
          {"boundary_loops", topology.boundary_loops}};
}

Eigen::Isometry3d PoseFromParams(Params* p) {
  const double deg = M_PI / 180.0;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = (Eigen::AngleAxisd(p->Double("rz", 0.0) * deg, Eigen::Vector3d::UnitZ()) *
                   Eigen::AngleAxisd(p->Double("ry", 0.0) * deg, Eigen::Vector3d::UnitY()) *
                   Eigen::AngleAxisd(p->Double("rx", 0.0) * deg, Eigen::Vector3d::UnitX()))
                      .toRotationMatrix();
  pose.translation() =
      Eigen::Vector3d(p->Double("tx", 0.0), p->Double("ty", 0.0), p->Double("tz", 0.0));
  return pose;
}

nlohmann::json RunSection(const Work& work, Params* p, const fs::path& prefix) {
  SectionPlane plane;
  const char* axes[] = {"x", "y", "z"};
  int axis_given = 0;
  for (int a = 0; a < 3; ++a) {
    if (p->Has(axes[a])) {
      ++axis_given;
      plane.normal = Eigen::Vector3d::Unit(a);
      plane.point = Eigen::Vector3d::Zero();
      plane.point(a) = p->Double(axes[a], 0.0);
    } else {
      p->Double(axes[a], 0.0);  // known key
    }
  }
  const bool general = p->Has("nx") || p->Has("ny") || p->Has("nz");
  const Eigen::Vector3d point(p->Double("px", 0.0), p->Double("py", 0.0), p->Double("pz", 0.0));
  const Eigen::Vector3d normal(p->Double("nx", 0.0), p->Double("ny", 0.0), p->Double("nz", 0.0));
  p->Finish();
  if (axis_given + (general ? 1 : 0) != 1) {
    FRINGE_THROW(InvalidArgumentError)
        << p->label() << ": give one plane: x=<mm>, y=<mm>, z=<mm>, or px,py,pz,nx,ny,nz";
  }
  if (general) {
    plane.point = point;
    plane.normal = normal;
  }
  const std::vector<SectionPolyline> polylines = SectionMesh(work.mesh, plane);
  fs::path csv = prefix;
  csv += ".csv";
  fs::path svg = prefix;
  svg += ".svg";
  io_internal::CreateParentFolder(csv);
  WriteSectionCsv(polylines, plane, csv);
  WriteSectionSvg(polylines, plane, svg);
  double length = 0.0;
  long closed = 0;
  for (const SectionPolyline& line : polylines) {
    closed += line.closed;
    for (std::size_t i = 1; i < line.points.size(); ++i) {
      length += (line.points[i] - line.points[i - 1]).norm();
    }
    if (line.closed && line.points.size() > 1)
      length += (line.points.front() - line.points.back()).norm();
  }
  return {{"polylines", polylines.size()},
          {"closed", closed},
          {"length_mm", length},
          {"csv", csv.string()},
          {"svg", svg.string()}};
}

cv::Mat ReadTexture(const fs::path& path, cv::Size size) {
  if (!fs::exists(path)) FRINGE_THROW(IoError) << path.string() << ": no such file";
  cv::Mat image = cv::imread(path.string(), cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
  if (image.empty()) FRINGE_THROW(FormatError) << path.string() << ": not a readable image";
  if (image.size() != size) {
    FRINGE_THROW(FormatError) << path.string() << ": the texture is " << image.cols << "x"
                              << image.rows << ", the XYZ map " << size.width << "x" << size.height;
  }
  if (image.channels() == 4) cv::cvtColor(image, image, cv::COLOR_BGRA2BGR);
  if (image.depth() == CV_16U)
    image.convertTo(image, CV_8U, 1.0 / 257.0);  // explicit: colours are 8-bit
  if (image.depth() != CV_8U) {
    FRINGE_THROW(FormatError) << path.string() << ": texture must be 8- or 16-bit";
  }
  return image;
}

// Writes the result (STL needs triangles) and describes it.
nlohmann::json WriteResult(const SurfaceMesh& result,
                           const fs::path& path,
                           const MeshWriteOptions& write,
                           const ProgressCallback& progress) {
  if (MeshFileFormatFromPath(path) == MeshFileFormat::kStl && !result.HasTriangles()) {
    FRINGE_THROW(InvalidArgumentError)
        << path.string() << ": STL holds triangles; the result is a point cloud (add "
        << "--poisson, or write .ply)";
  }
  const std::string stage = "writing " + path.filename().string();
  if (progress) progress(stage, 0.0);
  io_internal::CreateParentFolder(path);
  WriteSurfaceMesh(result, path, write);
  if (progress) progress(stage, 1.0);
  const TopologySummary topology =
      result.HasTriangles() ? SummarizeTopology(result) : TopologySummary{};
  return {{"file", path.string()},
          {"vertices", result.VertexCount()},
          {"triangles", result.TriangleCount()},
          {"area_mm2", SurfaceArea(result)},
          {"boundary_loops", topology.boundary_loops},
          {"closed", topology.closed()},
          {"non_manifold_edges", topology.non_manifold_edges}};
}

}  // namespace

std::string_view MeshStepName(MeshStepKind kind) { return NameOf(kStepNames, kind); }

MeshStepKind ParseMeshStepKind(std::string_view name) {
  return ParseName(kStepNames, name, "mesh step");
}

StepSpec ParseStepSpec(MeshStepKind kind, const std::string& spec) {
  const std::string label = StepLabel(kind, spec);
  StepSpec out;
  std::string rest = spec;
  // Only these steps choose a method; for the others a lone word is a flag parameter
  // ("--components largest", "--poisson linear").
  const bool has_methods = kind == MeshStepKind::kOutliers || kind == MeshStepKind::kTriangulate ||
                           kind == MeshStepKind::kSmooth || kind == MeshStepKind::kDecimate ||
                           kind == MeshStepKind::kSubdivide;
  const std::size_t colon = spec.find(':');
  const std::size_t first_equal = spec.find('=');
  if (colon != std::string::npos && (first_equal == std::string::npos || colon < first_equal)) {
    if (!has_methods) {
      FRINGE_THROW(InvalidArgumentError)
          << label << ": --" << MeshStepName(kind) << " has no methods, only key=value "
          << "parameters";
    }
    out.method = spec.substr(0, colon);
    rest = spec.substr(colon + 1);
  } else if (has_methods && first_equal == std::string::npos &&
             spec.find(',') == std::string::npos) {
    out.method = spec;
    rest.clear();
  }
  std::set<std::string> seen;
  std::size_t begin = 0;
  while (begin < rest.size()) {
    std::size_t end = rest.find(',', begin);
    if (end == std::string::npos) end = rest.size();
    const std::string item = rest.substr(begin, end - begin);
    begin = end + 1;
    if (item.empty()) continue;
    const std::size_t equal = item.find('=');
    const std::string key = item.substr(0, equal);
    const std::string value = equal == std::string::npos ? "" : item.substr(equal + 1);
    if (key.empty()) FRINGE_THROW(InvalidArgumentError) << label << ": empty parameter name";
    if (equal == std::string::npos && key != "largest" && key != "linear" &&
        key != "keep_boundary" && key != "isolated") {
      FRINGE_THROW(InvalidArgumentError) << label << ": \"" << item << "\" is not key=value";
    }
    if (!seen.insert(key).second) {
      FRINGE_THROW(InvalidArgumentError) << label << ": " << key << " given twice";
    }
    out.parameters.emplace_back(key, value);
  }
  return out;
}

SurfaceMesh RunMeshSteps(OrganizedMap map,
                         SurfaceMesh mesh,
                         const std::vector<MeshStep>& steps,
                         const MeshStepsOptions& run,
                         nlohmann::json* step_reports,
                         const ProgressCallback& progress) {
  Work work;
  work.view = run.view;
  work.organized = mesh.vertices.empty();
  if (work.organized) {
    CheckOrganizedMap(map, "mesh input");
    work.map = std::move(map);
  } else {
    CheckMesh(mesh, "mesh input");
    work.mesh = std::move(mesh);
  }
  nlohmann::json reports = nlohmann::json::array();
  int sections = 0;
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const MeshStep& step = steps[i];
    const std::string label = StepLabel(step.kind, step.spec);
    if (progress) progress(label, 0.0);
    Params p(step.kind, step.spec, ParseStepSpec(step.kind, step.spec));
    const auto start = std::chrono::steady_clock::now();
    nlohmann::json details;
    try {
      const bool wants_organized = step.kind == MeshStepKind::kOutliers ||
                                   step.kind == MeshStepKind::kPoisson ||
                                   step.kind == MeshStepKind::kTriangulate ||
                                   (step.kind == MeshStepKind::kSmooth && !p.method().empty() &&
                                    IsDepthMapMethod(ParseSmoothMethod(p.method())));
      if (!wants_organized) NeedMesh(&work, &reports);
      switch (step.kind) {
        case MeshStepKind::kOutliers:
          details = RunOutliers(&work, &p);
          break;
        case MeshStepKind::kTriangulate: {
          if (!p.method().empty() && p.method() != "organized") {
            FRINGE_THROW(InvalidArgumentError)
                << label << ": unknown triangulation \"" << p.method() << "\" (expected organized)";
          }
          const OrganizedTriangulationOptions options = TriangulationOptions(&p, work.view);
          p.Finish();
          if (!work.organized) {
            FRINGE_THROW(InvalidArgumentError)
                << label << ": triangulates an XYZ map; the data is already a mesh or cloud "
                << "(use --poisson for a cloud)";
          }
          details = Triangulate(&work, options);
          break;
        }
        case MeshStepKind::kSmooth:
          if (!work.organized) NeedTriangles(work, p);
          details = RunSmooth(&work, &p, progress);
          break;
        case MeshStepKind::kDecimate:
          NeedTriangles(work, p);
          details = RunDecimate(&work, &p);
          break;
        case MeshStepKind::kSubdivide: {
          NeedTriangles(work, p);
          const SubdivisionScheme scheme =
              ParseSubdivisionScheme(p.method().empty() ? "loop" : p.method());
          const int iterations = p.Int("iterations", 1);
          p.Finish();
          work.mesh = SubdivideMesh(work.mesh, scheme, iterations);
          details = {{"scheme", ToString(scheme)}, {"iterations", iterations}};
          break;
        }
        case MeshStepKind::kNormals: {
          const int k = p.Int("k", 30);
          p.Finish();
          if (work.mesh.HasTriangles()) {
            ComputeVertexNormals(&work.mesh);
            details = {{"normals", "area-weighted vertex normals"}};
          } else {
            EstimateCloudNormals(&work.mesh, k);
            details = {{"normals", "estimated from the nearest points, oriented to the camera"},
                       {"k", k}};
          }
          break;
        }
        case MeshStepKind::kPoisson:
          details = RunPoisson(&work, &p);
          break;
        case MeshStepKind::kComponents: {
          NeedTriangles(work, p);
          ComponentFilterOptions options;
          options.min_triangles = p.Int("min_triangles", 0);
          options.min_area_mm2 = p.Double("min_area", 0.0);
          options.largest_only = p.Flag("largest");
          p.Finish();
          if (options.min_triangles == 0 && options.min_area_mm2 == 0.0 && !options.largest_only) {
            FRINGE_THROW(InvalidArgumentError)
                << label << ": give min_triangles=<count>, min_area=<mm²> or largest";
          }
          ComponentSummary summary;
          work.mesh = RemoveSmallComponents(work.mesh, options, &summary);
          details = {{"components", summary.components},
                     {"removed_components", summary.removed_components},
                     {"removed_triangles", summary.removed_triangles}};
          break;
        }
        case MeshStepKind::kFillHoles: {
          NeedTriangles(work, p);
          HoleFillOptions options;
          options.max_perimeter_mm = p.Double("perimeter", 0.0);
          p.Finish();
          const HoleFillSummary summary = FillHoles(&work.mesh, options);
          details = {{"holes", summary.holes},
                     {"filled", summary.filled},
                     {"added_triangles", summary.added_triangles},
                     {"largest_unfilled_perimeter_mm", summary.largest_unfilled_perimeter_mm}};
          break;
        }
        case MeshStepKind::kTransform: {
          const Eigen::Isometry3d pose = PoseFromParams(&p);
          const double scale = p.Double("scale", 1.0);
          p.Finish();
          TransformMesh(&work.mesh, pose, scale);
          details = {{"matrix", {}}, {"scale", scale}};
          const Eigen::Matrix4d m = pose.matrix();
          for (int r = 0; r < 4; ++r)
            details["matrix"].push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
          break;
        }
        case MeshStepKind::kSection: {
          NeedTriangles(work, p);
          fs::path prefix = run.section_prefix;
          prefix += "_" + std::to_string(++sections);
          details = RunSection(work, &p, prefix);
          break;
        }
      }
    } catch (const InvalidArgumentError& e) {
      // Every message names its step.
      const std::string message = e.what();
      if (message.rfind("--", 0) == 0) throw;
      throw InvalidArgumentError(label + ": " + message);
    }
    const std::size_t vertices =
        work.organized ? static_cast<std::size_t>(cv::countNonZero(UsablePixels(work.map)))
                       : work.mesh.VertexCount();
    reports.push_back({{"step", MeshStepName(step.kind)},
                       {"spec", step.spec},
                       {"details", details},
                       {"vertices", vertices},
                       {"triangles", work.organized ? 0 : work.mesh.TriangleCount()},
                       {"ms", MillisecondsSince(start)}});
    if (!work.organized && work.mesh.VertexCount() == 0) {
      FRINGE_THROW(InvalidArgumentError) << label << ": removed every vertex";
    }
    if (progress) progress(label, 1.0);
  }
  if (work.organized) {
    if (run.cloud_only) {
      work.mesh = OrganizedMapToCloud(work.map);
      if (work.mesh.VertexCount() == 0) {
        FRINGE_THROW(InvalidArgumentError) << "mesh input: the XYZ map has no usable pixel";
      }
    } else {
      NeedMesh(&work, &reports);
    }
  }
  if (step_reports != nullptr) *step_reports = std::move(reports);
  return std::move(work.mesh);
}

nlohmann::json RunMeshJob(const MeshJob& job, const ProgressCallback& progress) {
  const auto start = std::chrono::steady_clock::now();
  if (job.output.empty()) FRINGE_THROW(InvalidArgumentError) << "mesh: no output file given";
  MeshFileFormatFromPath(job.output);  // an unknown extension fails before the work
  std::string extension = job.input.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(), [](unsigned char c) {
    return static_cast<char>(std::tolower(c));
  });
  OrganizedMap map;
  SurfaceMesh mesh;
  nlohmann::json input = {{"file", job.input.string()}};
  if (extension == ".tif" || extension == ".tiff") {
    map.xyz = ReadXyzMap(job.input);
    map.valid = UsablePixels(map);
    if (!job.texture.empty()) map.texture = ReadTexture(job.texture, map.xyz.size());
    input["kind"] = "xyz-map";
    input["width"] = map.xyz.cols;
    input["height"] = map.xyz.rows;
    input["usable_pixels"] = cv::countNonZero(map.valid);
    if (cv::countNonZero(map.valid) == 0) {
      FRINGE_THROW(FormatError) << job.input.string() << ": the XYZ map has no finite point";
    }
  } else {
    if (!job.texture.empty()) {
      FRINGE_THROW(InvalidArgumentError)
          << "--texture applies to an XYZ-map input, not " << job.input.string();
    }
    mesh = ReadSurfaceMesh(job.input);
    input["kind"] = mesh.HasTriangles() ? "mesh" : "cloud";
    input["vertices"] = mesh.VertexCount();
    input["triangles"] = mesh.TriangleCount();
  }
  MeshStepsOptions options;
  options.cloud_only = job.cloud_only;
  options.view = job.view;
  options.section_prefix = job.section_prefix;
  if (options.section_prefix.empty()) {
    options.section_prefix = job.output.parent_path() / (job.output.stem().string() + "_section");
  }
  nlohmann::json steps;
  const SurfaceMesh result =
      RunMeshSteps(std::move(map), std::move(mesh), job.steps, options, &steps, progress);
  nlohmann::json report = {{"format", "fringe-mesh-report/1"},
                           {"input", input},
                           {"steps", steps},
                           {"output", WriteResult(result, job.output, job.write, progress)},
                           {"ms", MillisecondsSince(start)}};
  jobs_internal::WriteReport(report, job.report);
  return report;
}

nlohmann::json WriteScanMesh(const OrganizedMap& map,
                             const std::vector<MeshStep>& steps,
                             const ViewModel& view,
                             const fs::path& path,
                             const MeshWriteOptions& write,
                             const ProgressCallback& progress) {
  MeshFileFormatFromPath(path);  // an unknown extension fails before the work
  MeshStepsOptions options;
  options.view = view;
  options.section_prefix = path.parent_path() / (path.stem().string() + "_section");
  nlohmann::json step_reports;
  const SurfaceMesh result = RunMeshSteps(map, {}, steps, options, &step_reports, progress);
  return {{"steps", step_reports}, {"output", WriteResult(result, path, write, progress)}};
}

std::string MeshStepHelp(MeshStepKind kind) {
  switch (kind) {
    case MeshStepKind::kOutliers:
      return "remove outliers: statistical:k=20,std=2[,window=px] (mean distance to the k "
             "nearest above mean + std·σ), radius:radius=MM[,neighbours=8] (fewer neighbours "
             "within MM), range:zmin=,zmax=,xmin=,... (a box); on an XYZ map the neighbours "
             "are pixel windows, else a k-d tree. Example: --outliers statistical:k=20,std=2";
    case MeshStepKind::kTriangulate:
      return "mesh an XYZ map, two triangles per pixel cell, dropping unreliable ones: "
             "organized:edge=6 (longest edge, pixel footprints),obliquity=80 (deg to the "
             "ray),jump=0 (mm, 0 = off)[,dx=,dy=,dz= parallel view][,isolated]. Automatic "
             "(defaults) before the first step that needs a mesh. Example: --triangulate "
             "organized:edge=4,obliquity=75";
    case MeshStepKind::kSmooth:
      return "smooth: laplacian:iterations=,lambda= | hc:alpha=,beta= | "
             "curvature-flow:step=MM2 | taubin:lambda=0.5,mu=-0.53 | normal-mean | "
             "normal-median | fairing:threshold=0.5 | bilateral:sigma_c=,sigma_s= | XYZ map "
             "before meshing: depth-mean:radius=PX | depth-median:radius=PX | "
             "susan:radius=,t=MM,sigma_px=; all take iterations=N. Example: --smooth "
             "taubin:iterations=10";
    case MeshStepKind::kDecimate:
      return "quadric edge-collapse decimation: quadric:triangles=N | ratio=F | error=MM4 "
             "(Open3D's area-weighted quadric error) [,boundary_weight=1]. Example: --decimate "
             "quadric:triangles=200000";
    case MeshStepKind::kSubdivide:
      return "subdivide: loop | midpoint, iterations=1 (each ×4 triangles). Example: "
             "--subdivide loop:iterations=1";
    case MeshStepKind::kNormals:
      return "recompute vertex normals (a mesh) or estimate them from the k nearest points "
             "(a cloud, k=30, oriented to the camera). Example: --normals k=30";
    case MeshStepKind::kPoisson:
      return "screened Poisson surface from the oriented points: depth=9 (octree),trim=0.02 "
             "(drop the lowest-density fraction of vertices),scale=1.1[,linear]. Example: "
             "--poisson depth=9,trim=0.05";
    case MeshStepKind::kComponents:
      return "remove small connected pieces: min_triangles=N | min_area=MM2 | largest. "
             "Example: --components min_triangles=500";
    case MeshStepKind::kFillHoles:
      return "fill holes whose rim is at most perimeter=MM long. Example: --fill-holes "
             "perimeter=10";
    case MeshStepKind::kTransform:
      return "move the mesh: rx=,ry=,rz= (deg, applied x, then y, then z), tx=,ty=,tz= (mm), "
             "scale=1 (applied first). Example: --transform rx=180,tz=300";
    case MeshStepKind::kSection:
      return "cut with a plane into polylines, written as <output>_section_<n>.csv and .svg: "
             "x=MM | y=MM | z=MM | px=,py=,pz=,nx=,ny=,nz=. Example: --section y=0";
  }
  return "";
}

}  // namespace fringe
