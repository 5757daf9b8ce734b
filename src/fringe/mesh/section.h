// Planar sections of a mesh: the polylines where a plane cuts it, as CSV and as a true-scale
// SVG drawing, for profile measurements (a tooth's cross-section, a step height).
#pragma once

#include "fringe/mesh/surface_mesh.h"

#include <Eigen/Core>

#include <filesystem>
#include <vector>

namespace fringe {

/// The plane {x : normal · (x − point) = 0}, mesh frame, mm. `normal` need not be unit; a zero
/// or non-finite normal, or a non-finite point, makes every function here throw
/// InvalidArgumentError "section plane: normal must be non-zero and finite, got (0, 0, 0)"
/// (or "... point must be finite, got (nan, 0, 0)").
///
/// The plane's own 2D basis (u, v), used by the CSV and SVG writers: with n = normal/|normal|,
/// u is the camera x axis projected onto the plane and normalised (the y axis instead when
/// |n · x| > 0.9), v = n × u, so that (u, v, n) is right-handed; coordinates are measured
/// from `point`. Examples: normal +z → u = +x, v = +y; normal +y → u = +x, v = −z;
/// normal +x → u = +y, v = +z.
struct SectionPlane {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitY();
};

/// One connected piece of a section.
struct SectionPolyline {
  std::vector<Eigen::Vector3d> points;  ///< mm, mesh frame; a closed one lists each point once.
  bool closed = false;                  ///< the last point joins the first.
};

/// The plane's 2D basis (u, v) as described at SectionPlane (unit vectors, mesh frame).
/// Throws like SectionMesh on a bad plane.
void SectionPlaneBasis(const SectionPlane& plane, Eigen::Vector3d* u, Eigen::Vector3d* v);

/// Cuts the mesh with the plane. Vertex i is above when s_i = n · (x_i − point) >= 0 (a vertex
/// on the plane counts as above; |s_i| <= 1e-12 |x_i − point|₁, rounding, counts as on it)
/// and below otherwise; every triangle with vertices on
/// both sides gives one segment between the crossings of its two crossing edges (the crossing
/// of edge a–b, a above, is a + s_a / (s_a − s_b) · (b − a): exactly a when a is on the plane).
/// Segments are joined through the mesh edges they share — exact topology, no distance
/// tolerance — into polylines, closed where the chain returns to its start; they break at
/// non-manifold edges (shared by more than two crossing triangles). Repeated consecutive
/// points (where the cut runs through a vertex on the plane) are merged.
/// Direction: each segment runs along n × N_t (N_t its triangle's normal), so the section of
/// a closed, outward-oriented mesh runs counter-clockwise about the plane normal (positive
/// area in (u, v)). Open polylines of consistently oriented meshes follow the same rule.
/// No crossing gives no polylines. Throws InvalidArgumentError on a bad plane or an invalid
/// mesh (a point cloud gives no polylines).
std::vector<SectionPolyline> SectionMesh(const SurfaceMesh& mesh, const SectionPlane& plane);

/// Writes the polylines as CSV: a header line "polyline,index,x_mm,y_mm,z_mm,u_mm,v_mm", then
/// one row per point: polyline number (from 0), point index within it (from 0), the point in
/// the mesh frame and in the plane's (u, v) basis (SectionPlane), mm, 6 decimals (nm).
/// A closed polyline repeats its first point as its last row, so that drawing the rows of a
/// polyline in order draws it closed. Throws IoError when the file cannot be written,
/// InvalidArgumentError on a bad plane.
void WriteSectionCsv(const std::vector<SectionPolyline>& polylines,
                     const SectionPlane& plane,
                     const std::filesystem::path& path);

/// Writes the polylines as an SVG drawing in the plane's (u, v) basis at true scale: the
/// viewBox is in mm and the width/height attributes carry "mm", so printing at 100 % and
/// Inkscape's measure tool give millimetres. v points up the page (SVG y = −v). One <path> per
/// polyline (closed ones end in Z; the only <path> elements in the file), a 10-mm grid of
/// <line>s aligned to multiples of 10 mm in (u, v), the u and v axes through the plane point,
/// axis labels "u (mm)" / "v (mm)" with the grid values, a 10-mm scale bar, and the plane in
/// a <desc>. Opens in browsers and Inkscape. No polylines: an empty 40 × 40 mm drawing.
/// Throws IoError when the file cannot be written, InvalidArgumentError on a bad plane.
void WriteSectionSvg(const std::vector<SectionPolyline>& polylines,
                     const SectionPlane& plane,
                     const std::filesystem::path& path);

}  // namespace fringe
