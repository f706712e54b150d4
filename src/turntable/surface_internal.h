// Private to the turntable library: the CGAL entry points of surface_cgal.cc.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "lasersnap/core/mesh.h"
#include "lasersnap/turntable/surface.h"

namespace lasersnap::turntable::internal {

// Mean distance to the k nearest neighbours, averaged over the set (CGAL), mm.
double AverageSpacingMm(const std::vector<cv::Vec3f>& points_mm, int k);
// CGAL::poisson_surface_reconstruction_delaunay with spacing = factor * average spacing.
Mesh PoissonSurface(const OrientedCloud& cloud, double spacing_factor);
// CGAL::alpha_wrap_3 of the points (watertight, 2-manifold, offset outward by offset_mm).
Mesh AlphaWrapSurface(const std::vector<cv::Vec3f>& points_mm, double alpha_mm, double offset_mm);

}  // namespace lasersnap::turntable::internal
