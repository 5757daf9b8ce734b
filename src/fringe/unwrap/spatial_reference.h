// The reference implementation of UnwrapSpatial (spatial.h): the straightforward form of every
// method (regions labelled first, one padded grid per map, a vector per quality level,
// union-find in a serial loop). UnwrapSpatial takes fused, parallel fast paths for flood fill,
// quality-guided, multilevel and reliability sorting that must decide every pixel as this one
// does; the tests compare the two (spatial_test.cc). Not for production use: slower.
#pragma once

#include "fringe/unwrap/spatial.h"

namespace fringe::internal {

/// As UnwrapSpatial, always on the reference path.
SpatialUnwrapResult UnwrapSpatialReference(const cv::Mat& wrapped,
                                           const cv::Mat& valid,
                                           const cv::Mat& quality,
                                           const SpatialUnwrapOptions& options = {});

}  // namespace fringe::internal
