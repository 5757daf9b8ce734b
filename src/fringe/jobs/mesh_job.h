// `fringe mesh`: an XYZ map, a cloud or a mesh in; the steps the user lists, in that order;
// a mesh (or cloud) file out. The library form of the command, for the studio and Python.
#pragma once

#include "fringe/core/progress.h"
#include "fringe/mesh/mesh_io.h"
#include "fringe/mesh/organized.h"
#include "fringe/mesh/surface_mesh.h"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace fringe {

/// The kinds of step, each with its CLI option (--outliers, --triangulate, ...).
enum class MeshStepKind {
  kOutliers,     ///< statistical | radius | range
  kTriangulate,  ///< organized (XYZ maps only)
  kSmooth,       ///< every method of smooth.h
  kDecimate,     ///< quadric
  kSubdivide,    ///< loop | midpoint
  kNormals,      ///< recompute (meshes) or estimate (clouds)
  kPoisson,      ///< screened Poisson from oriented points
  kComponents,   ///< remove small connected components
  kFillHoles,    ///< fill holes up to a perimeter
  kTransform,    ///< rigid transform and scale
  kSection,      ///< cut with a plane: CSV + SVG polylines
};
/// "outliers", "triangulate", "smooth", ... (the CLI option without "--").
std::string_view MeshStepName(MeshStepKind kind);
MeshStepKind ParseMeshStepKind(std::string_view name);

/// One step: its kind and its spec "method:key=value,key=value" (method and parameters both
/// optional where the step has a default, e.g. "taubin", "iterations=5", "").
struct MeshStep {
  MeshStepKind kind;
  std::string spec;
};

/// A step spec split into its method and parameters (values as text, in order).
struct StepSpec {
  std::string method;
  std::vector<std::pair<std::string, std::string>> parameters;
};
/// Parses "method:key=value,..." (a first token holding '=' is a parameter, not a method).
/// Throws InvalidArgumentError "--<step> <spec>: <problem>" on an empty key, a missing '=',
/// or a parameter given twice.
StepSpec ParseStepSpec(MeshStepKind kind, const std::string& spec);

/// What a mesh job reads: an organized XYZ map (.tif/.tiff: 3-channel float32 of
/// `fringe reconstruct --xyz-map`) or a PLY/OBJ/STL cloud or mesh.
struct MeshJob {
  std::filesystem::path input;
  /// For an XYZ map: the camera image to colour the vertices and texture the OBJ (PNG, TIFF,
  /// 8- or 16-bit grey or colour, the map's size); empty: none.
  std::filesystem::path texture;
  std::vector<MeshStep> steps;
  std::filesystem::path output;  ///< .ply, .obj or .stl.
  MeshWriteOptions write;
  /// XYZ-map input: write the points without triangulating when no step needed a mesh.
  bool cloud_only = false;
  /// XYZ-map input: the camera's position or direction in the map's frame (default: a
  /// perspective camera at the origin, the frame `fringe reconstruct` writes).
  ViewModel view;
  /// Where --section writes <prefix>_<n>.csv and .svg; empty: beside the output,
  /// "<output stem>_section".
  std::filesystem::path section_prefix;
  std::filesystem::path report;  ///< JSON; empty: none.
};

/// Runs the steps and writes the output; returns the report (input, each step with its
/// parameters, counts and time, output). Throws fringe::Error subclasses naming the file or
/// the step on bad input (see docs/mesh.md).
nlohmann::json RunMeshJob(const MeshJob& job, const ProgressCallback& progress = {});

/// How RunMeshSteps runs the chain.
struct MeshStepsOptions {
  /// XYZ-map input: return the points without triangulating when no step needed a mesh.
  bool cloud_only = false;
  /// The map's viewing geometry, for the triangulations (explicit ones without dx/dy/dz or
  /// vx/vy/vz, and the automatic one).
  ViewModel view;
  /// --section writes <prefix>_<n>.csv and .svg.
  std::filesystem::path section_prefix = "section";
};

/// The same chain on data in memory (`fringe reconstruct --mesh`, the studio): `map` is
/// used when `mesh` has no vertices. `step_reports` (optional) receives one JSON object per
/// step run (automatic triangulations included).
SurfaceMesh RunMeshSteps(OrganizedMap map,
                         SurfaceMesh mesh,
                         const std::vector<MeshStep>& steps,
                         const MeshStepsOptions& options,
                         nlohmann::json* step_reports,
                         const ProgressCallback& progress = {});

/// `fringe reconstruct --mesh`: the point map of a scan through `steps` into `path`; returns
/// the mesh report (as RunMeshJob's "steps" and "output").
nlohmann::json WriteScanMesh(const OrganizedMap& map,
                             const std::vector<MeshStep>& steps,
                             const ViewModel& view,
                             const std::filesystem::path& path,
                             const MeshWriteOptions& write,
                             const ProgressCallback& progress = {});

/// The help text of each step's option: methods, parameters with defaults, an example.
std::string MeshStepHelp(MeshStepKind kind);

}  // namespace fringe
