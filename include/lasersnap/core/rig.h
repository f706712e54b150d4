// The rig model of SPEC sections 2-3: camera intrinsics plus what the rig projects.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace lasersnap {

// Pinhole camera with OpenCV distortion (SPEC section 1: x right, y down, z forward, pixels).
struct CameraIntrinsics {
  int image_width = 0;   // pixels, after image_rotation_cw_deg is applied
  int image_height = 0;  // pixels
  cv::Matx33d camera_matrix = cv::Matx33d::eye();  // K, pixels
  std::vector<double> distortion;  // k1 k2 p1 p2 [k3 ...]; empty or all zero = none

  double fx() const { return camera_matrix(0, 0); }
  double fy() const { return camera_matrix(1, 1); }
  double cx() const { return camera_matrix(0, 2); }
  double cy() const { return camera_matrix(1, 2); }
  bool HasDistortion() const;
  cv::Mat DistortionMat() const;  // 1xN CV_64F (N >= 4), zeros when none
};

// The raster generator of the paper (Figure 2): N planes through the line
// {y = +d, z = -a} parallel to the camera x axis.
struct RasterParams {
  double baseline_d_mm = 0.0;   // generator sits d below the optical axis (y down)
  double offset_a_mm = 0.0;     // source behind the optical centre along z
  std::vector<double> elevation_angles_deg;  // top-most line first, strictly decreasing
};

// A laser plane n.X + c = 0 in the camera frame, |n| = 1, mm.
struct LaserPlane {
  cv::Vec3d normal_in_cam;
  double c_mm = 0.0;
  double SignedDistanceMm(const cv::Vec3d& point_in_cam) const {
    return normal_in_cam.dot(point_in_cam) + c_mm;
  }
};

// Turntable axis in the camera frame (SPEC section 3).
struct TurntableParams {
  cv::Vec3d axis_point_in_cam_mm;
  cv::Vec3d axis_direction_in_cam;  // unit; positive rotation by the right-hand rule
  double step_deg = 0.0;            // rotation between consecutive frames
};

struct Rig {
  CameraIntrinsics camera;
  int image_rotation_cw_deg = 0;  // 0, 90, 180 or 270; applied to every photo first
  std::optional<RasterParams> raster;
  std::vector<LaserPlane> laser_planes;  // single-line / two-laser rigs
  std::optional<TurntableParams> turntable;
  // Text of the file this rig was read from (empty for new rigs): the writer copies its
  // unknown top-level keys so a rewrite keeps them (SPEC section 3).
  std::string source_yaml;
};

// Throws Error(kBadInput) naming the key at fault. `what` names the file in messages.
void ValidateRig(const Rig& rig, const std::string& what);

// Rotates a photo clockwise by rotation_cw_deg (0/90/180/270), SPEC section 3.
cv::Mat RotateImageCw(const cv::Mat& image, int rotation_cw_deg);

// Applies the rig's rotation and checks the size against the rig; throws Error(kBadInput)
// naming `what` when it differs (SPEC section 3: never rescale silently). With
// allow_rescale the intrinsics are not touched but the image is resized to fit.
cv::Mat PrepareImageForRig(const cv::Mat& image, const Rig& rig, const std::string& what,
                           bool allow_rescale = false);

// The rig for the same photos resized to `size` (cv::resize's pixel-centre mapping: a pixel
// (u, v) lands at ((u + 0.5) sx - 0.5, (v + 0.5) sy - 0.5), sx = size.width / image_width): the
// focal lengths and the principal point scaled to match, the distortion (in normalised
// coordinates) and the raster unchanged.
Rig RigForImageSize(const Rig& rig, cv::Size size);
CameraIntrinsics IntrinsicsForImageSize(const CameraIntrinsics& camera, cv::Size size);
// That mapping along one axis: a pixel coordinate x of the image is (x + 0.5) s - 0.5 in the
// image resized by s along it; and back from the resized image.
inline double ToResizedPixel(double x, double s) { return (x + 0.5) * s - 0.5; }
inline double FromResizedPixel(double x, double s) { return (x + 0.5) / s - 0.5; }

// Photos of `size` shrunk by the smallest whole factor that brings their width to max_width or
// less (each side rounded, at least 1 px); `size` itself when max_width is 0 or they fit.
cv::Size ShrunkToWidth(cv::Size size, int max_width);
// The image resized to `size` by area averaging (cv::INTER_AREA); the image itself when it is
// empty or already that size.
cv::Mat ResizedByArea(const cv::Mat& image, cv::Size size);

// The default rig modelled on the paper's prototype (issue 2): 640x480, horizontal field of
// view 33.6 degrees, baseline 105 mm, 60 planes whose lines stay in the image from 35 to 55 cm.
Rig MakePrototypeRig();
// The same rig with a sensor image_width px wide (4:3, the same field of view, pixel centres
// kept): for simulated photos of other resolutions.
Rig MakePrototypeRig(int image_width);

}  // namespace lasersnap
