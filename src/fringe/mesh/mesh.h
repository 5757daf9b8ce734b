// From point map to finished surface: clouds and meshes of a scan (docs/mesh.md). One
// include for the whole module: organized triangulation, outlier removal, smoothing, mesh
// operations, sections and mesh files. Built on Open3D, which no public header includes.
#pragma once

#include "fringe/mesh/mesh_io.h"
#include "fringe/mesh/operations.h"
#include "fringe/mesh/organized.h"
#include "fringe/mesh/outliers.h"
#include "fringe/mesh/section.h"
#include "fringe/mesh/smooth.h"
#include "fringe/mesh/surface_mesh.h"
#include "fringe/mesh/topology.h"
