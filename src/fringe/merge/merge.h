// Merging registered views into one surface (include this for the whole module):
//   tsdf.h    TSDF fusion weighted by each pixel's predicted noise, marching cubes; TsdfVolume
//             to fuse as views arrive
//   points.h  screened Poisson over the views' oriented points
//   view.h    MergeView, the input of both
#pragma once

#include "fringe/merge/points.h"
#include "fringe/merge/tsdf.h"
#include "fringe/merge/view.h"
