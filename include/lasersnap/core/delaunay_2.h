// 2D Delaunay triangulation (CGAL, confined to delaunay_2.cc because its headers are slow).
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace lasersnap {

// points: N 2D points (any units). Returns the finite triangles as index triples into points,
// counter-clockwise in the points' own axes. Duplicate points: all but one are left out.
std::vector<cv::Vec3i> Delaunay2D(const std::vector<cv::Point2d>& points);

}  // namespace lasersnap
