// Raster-rig geometry of the paper, section 3.1, Eq. (1)-(3) (SPEC section 2).
#pragma once

#include <opencv2/core.hpp>

#include "lasersnap/core/rig.h"

namespace lasersnap {

// Eq. (1): depth Z (mm) of the point seen at normalized, undistorted image coordinates
// (x_n, y_n) = ((u-cx)/fx, (v-cy)/fy) lying on the plane of elevation theta_rad.
// h/f = -y_n. Returns NaN when the ray is parallel to the plane.
double RasterDepthMm(double y_normalized, double theta_rad, double baseline_d_mm,
                     double offset_a_mm);
// The same with tan(theta) given: loops over many pixels and a few planes take the tangents once.
double RasterDepthFromTanMm(double y_normalized, double tan_theta, double baseline_d_mm,
                            double offset_a_mm);

// Eq. (1)-(3): the 3D point in the camera frame (mm) for normalized undistorted coordinates.
cv::Vec3d RasterPointInCam(const cv::Vec2d& xy_normalized, double theta_rad,
                           double baseline_d_mm, double offset_a_mm);

// Inverse: elevation angle (rad) of the plane through a camera-frame point,
// tan(theta) = (d - Y) / (Z + a).
double ElevationOfPointRad(const cv::Vec3d& point_in_cam, double baseline_d_mm,
                           double offset_a_mm);

// Row (normalized y) at which plane theta meets a fronto-parallel wall at depth Z:
// y_n = (d - tan(theta) (Z + a)) / Z.
double RasterRowOnWallNormalized(double theta_rad, double wall_depth_mm, double baseline_d_mm,
                                 double offset_a_mm);

// Laser plane i of a raster rig as n.X + c = 0 (unit n): the plane contains the x axis
// direction and passes through (0, d, -a) with elevation theta.
LaserPlane RasterPlane(double theta_rad, double baseline_d_mm, double offset_a_mm);

// Undistorts pixel coordinates to normalized coordinates with the camera's K and distortion.
// pixels: N points (u, v); returns N normalized (x, y).
std::vector<cv::Point2d> UndistortToNormalized(const std::vector<cv::Point2d>& pixels,
                                               const CameraIntrinsics& camera);

// Projects camera-frame points (mm) to pixels with K and distortion.
std::vector<cv::Point2d> ProjectToPixels(const std::vector<cv::Point3d>& points_in_cam,
                                         const CameraIntrinsics& camera);

}  // namespace lasersnap
