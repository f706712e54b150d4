#include "lasersnap/core/raster_geometry.h"

#include <cmath>
#include <limits>

#include <opencv2/calib3d.hpp>

namespace lasersnap {

double RasterDepthMm(double y_normalized, double theta_rad, double baseline_d_mm,
                     double offset_a_mm) {
  return RasterDepthFromTanMm(y_normalized, std::tan(theta_rad), baseline_d_mm, offset_a_mm);
}

double RasterDepthFromTanMm(double y_normalized, double tan_theta, double baseline_d_mm,
                            double offset_a_mm) {
  // Eq. (1) with h/f = -y_n: Z = (a tan(theta) - d) / (h/f - tan(theta)).
  const double h_over_f = -y_normalized;
  const double denominator = h_over_f - tan_theta;
  if (std::abs(denominator) < 1e-12) return std::numeric_limits<double>::quiet_NaN();
  return (offset_a_mm * tan_theta - baseline_d_mm) / denominator;
}

cv::Vec3d RasterPointInCam(const cv::Vec2d& xy_normalized, double theta_rad,
                           double baseline_d_mm, double offset_a_mm) {
  const double z = RasterDepthMm(xy_normalized[1], theta_rad, baseline_d_mm, offset_a_mm);
  // Eq. (2)-(3): X = x_n Z, Y = y_n Z.
  return {xy_normalized[0] * z, xy_normalized[1] * z, z};
}

double ElevationOfPointRad(const cv::Vec3d& point_in_cam, double baseline_d_mm,
                           double offset_a_mm) {
  return std::atan2(baseline_d_mm - point_in_cam[1], point_in_cam[2] + offset_a_mm);
}

double RasterRowOnWallNormalized(double theta_rad, double wall_depth_mm, double baseline_d_mm,
                                 double offset_a_mm) {
  return (baseline_d_mm - std::tan(theta_rad) * (wall_depth_mm + offset_a_mm)) / wall_depth_mm;
}

LaserPlane RasterPlane(double theta_rad, double baseline_d_mm, double offset_a_mm) {
  // (d - Y) cos(theta) = (Z + a) sin(theta)  <=>  n = (0, -cos, -sin), c = d cos - a sin.
  const double c = std::cos(theta_rad);
  const double s = std::sin(theta_rad);
  return LaserPlane{cv::Vec3d(0.0, -c, -s), baseline_d_mm * c - offset_a_mm * s};
}

std::vector<cv::Point2d> UndistortToNormalized(const std::vector<cv::Point2d>& pixels,
                                               const CameraIntrinsics& camera) {
  std::vector<cv::Point2d> normalized(pixels.size());
  if (pixels.empty()) return normalized;
  if (!camera.HasDistortion()) {
    for (size_t i = 0; i < pixels.size(); ++i) {
      normalized[i] = {(pixels[i].x - camera.cx()) / camera.fx(),
                       (pixels[i].y - camera.cy()) / camera.fy()};
    }
    return normalized;
  }
  // Iterative undistortion; the default 5 iterations leave ~0.1 px at the corners of
  // strongly distorted lenses, so ask for more.
  cv::undistortPoints(pixels, normalized, cv::Mat(camera.camera_matrix), camera.DistortionMat(),
                      cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 1e-10));
  return normalized;
}

std::vector<cv::Point2d> ProjectToPixels(const std::vector<cv::Point3d>& points_in_cam,
                                         const CameraIntrinsics& camera) {
  std::vector<cv::Point2d> pixels(points_in_cam.size());
  if (points_in_cam.empty()) return pixels;
  if (!camera.HasDistortion()) {
    for (size_t i = 0; i < points_in_cam.size(); ++i) {
      const cv::Point3d& p = points_in_cam[i];
      pixels[i] = {camera.fx() * p.x / p.z + camera.cx(), camera.fy() * p.y / p.z + camera.cy()};
    }
    return pixels;
  }
  cv::projectPoints(points_in_cam, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0),
                    cv::Mat(camera.camera_matrix), camera.DistortionMat(), pixels);
  return pixels;
}

}  // namespace lasersnap
