// Surface normals of an organized point map (a camera-pixel grid of points, such as
// Triangulator::Triangulate's xyz).
//
// Frames and units (DESIGN.md §2): camera frame, mm.
#pragma once

#include <opencv2/core.hpp>

namespace fringe {

/// Per-pixel unit normals (H×W CV_32FC3, camera frame) of an organized map xyz (H×W
/// CV_32FC3) by central differences: n ∝ (P(x+1) - P(x-1)) × (P(y+1) - P(y-1)), oriented
/// towards the camera (n·P < 0). NaN where a neighbour is missing (NaN or off the image) or
/// the cross product vanishes.
cv::Mat_<cv::Vec3f> ComputeMapNormals(const cv::Mat_<cv::Vec3f>& xyz);
/// As above, into a caller-owned buffer (allocates only when sized wrong; must not be xyz).
void ComputeMapNormals(const cv::Mat_<cv::Vec3f>& xyz, cv::Mat_<cv::Vec3f>* normals);

}  // namespace fringe
