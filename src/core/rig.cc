#include "lasersnap/core/rig.h"

#include <cmath>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "lasersnap/core/error.h"

namespace lasersnap {

bool CameraIntrinsics::HasDistortion() const {
  for (double k : distortion) {
    if (k != 0.0) return true;
  }
  return false;
}

cv::Mat CameraIntrinsics::DistortionMat() const {
  const int n = std::max<int>(4, static_cast<int>(distortion.size()));
  cv::Mat d = cv::Mat::zeros(1, n, CV_64F);
  for (size_t i = 0; i < distortion.size(); ++i) d.at<double>(0, static_cast<int>(i)) = distortion[i];
  return d;
}

namespace {
[[noreturn]] void Invalid(const std::string& what, const std::string& key, const std::string& why) {
  ThrowBadInput(what + ": invalid rig: key '" + key + "' " + why);
}
bool Finite(const cv::Vec3d& v) {
  return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}
}  // namespace

void ValidateRig(const Rig& rig, const std::string& what) {
  const CameraIntrinsics& cam = rig.camera;
  if (cam.image_width <= 0) Invalid(what, "image_width", "must be a positive integer");
  if (cam.image_height <= 0) Invalid(what, "image_height", "must be a positive integer");
  if (cam.image_width > 100000 || cam.image_height > 100000) {
    Invalid(what, "image_width", "is implausibly large (over 100000 pixels)");
  }
  for (int i = 0; i < 9; ++i) {
    if (!std::isfinite(cam.camera_matrix.val[i])) Invalid(what, "camera_matrix", "holds a non-finite value");
  }
  if (!(cam.fx() > 0.0) || !(cam.fy() > 0.0)) {
    Invalid(what, "camera_matrix", "needs positive focal lengths fx, fy");
  }
  if (cam.camera_matrix(1, 0) != 0.0 || cam.camera_matrix(2, 0) != 0.0 ||
      cam.camera_matrix(2, 1) != 0.0 || cam.camera_matrix(2, 2) != 1.0) {
    Invalid(what, "camera_matrix", "must have last row [0 0 1] and K(1,0) = 0");
  }
  if (!cam.distortion.empty() && cam.distortion.size() != 4 && cam.distortion.size() != 5 &&
      cam.distortion.size() != 8 && cam.distortion.size() != 12 && cam.distortion.size() != 14) {
    Invalid(what, "distortion_coefficients", "must have 4, 5, 8, 12 or 14 entries");
  }
  for (double k : cam.distortion) {
    if (!std::isfinite(k)) Invalid(what, "distortion_coefficients", "holds a non-finite value");
  }
  if (rig.image_rotation_cw_deg != 0 && rig.image_rotation_cw_deg != 90 &&
      rig.image_rotation_cw_deg != 180 && rig.image_rotation_cw_deg != 270) {
    Invalid(what, "image_rotation_cw_deg", "must be 0, 90, 180 or 270");
  }
  if (rig.raster) {
    const RasterParams& r = *rig.raster;
    if (!std::isfinite(r.baseline_d_mm) || r.baseline_d_mm == 0.0) {
      Invalid(what, "raster.baseline_d_mm", "must be a finite non-zero distance in mm");
    }
    if (!std::isfinite(r.offset_a_mm)) Invalid(what, "raster.offset_a_mm", "must be finite");
    if (r.elevation_angles_deg.empty()) Invalid(what, "raster.elevation_angles_deg", "is empty");
    for (size_t i = 0; i < r.elevation_angles_deg.size(); ++i) {
      const double t = r.elevation_angles_deg[i];
      if (!std::isfinite(t) || t <= -89.0 || t >= 89.0) {
        Invalid(what, "raster.elevation_angles_deg",
                "entry " + std::to_string(i) + " must be a finite angle in (-89, 89) degrees");
      }
      if (i > 0 && !(t < r.elevation_angles_deg[i - 1])) {
        Invalid(what, "raster.elevation_angles_deg",
                "must be strictly decreasing (top-most line first); entry " + std::to_string(i) +
                    " is not below entry " + std::to_string(i - 1));
      }
    }
  }
  for (size_t i = 0; i < rig.laser_planes.size(); ++i) {
    const LaserPlane& p = rig.laser_planes[i];
    if (!Finite(p.normal_in_cam) || !std::isfinite(p.c_mm)) {
      Invalid(what, "laser_plane", "plane " + std::to_string(i) + " holds a non-finite value");
    }
    if (std::abs(cv::norm(p.normal_in_cam) - 1.0) > 1e-3) {
      Invalid(what, "laser_plane", "plane " + std::to_string(i) + " needs a unit normal (|n| = 1)");
    }
  }
  if (rig.turntable) {
    const TurntableParams& t = *rig.turntable;
    if (!Finite(t.axis_point_in_cam_mm)) Invalid(what, "turntable.axis_point_mm", "must be finite");
    if (!Finite(t.axis_direction_in_cam) || std::abs(cv::norm(t.axis_direction_in_cam) - 1.0) > 1e-3) {
      Invalid(what, "turntable.axis_direction", "must be a finite unit vector");
    }
    if (!std::isfinite(t.step_deg)) Invalid(what, "turntable.step_deg", "must be finite");
  }
}

cv::Mat RotateImageCw(const cv::Mat& image, int rotation_cw_deg) {
  cv::Mat out;
  switch (rotation_cw_deg) {
    case 0: return image;
    case 90: cv::rotate(image, out, cv::ROTATE_90_CLOCKWISE); return out;
    case 180: cv::rotate(image, out, cv::ROTATE_180); return out;
    case 270: cv::rotate(image, out, cv::ROTATE_90_COUNTERCLOCKWISE); return out;
    default: ThrowBadInput("image_rotation_cw_deg must be 0, 90, 180 or 270");
  }
}

cv::Mat PrepareImageForRig(const cv::Mat& image, const Rig& rig, const std::string& what,
                           bool allow_rescale) {
  if (image.empty()) ThrowBadInput(what + ": image is empty or could not be decoded");
  cv::Mat rotated = RotateImageCw(image, rig.image_rotation_cw_deg);
  const cv::Size expected(rig.camera.image_width, rig.camera.image_height);
  if (rotated.size() != expected) {
    if (allow_rescale) return ResizedByArea(rotated, expected);
    std::ostringstream msg;
    msg << what << ": image is " << rotated.cols << "x" << rotated.rows
        << " (after rotation) but the rig expects " << expected.width << "x" << expected.height
        << "; use the matching rig or pass --allow-rescale";
    ThrowBadInput(msg.str());
  }
  return rotated;
}

Rig MakePrototypeRig() {
  Rig rig;
  rig.camera.image_width = 640;
  rig.camera.image_height = 480;
  // Horizontal field of view 33.6 degrees: fx = (W/2) / tan(16.8 deg) = 1060 px.
  const double f = 320.0 / std::tan(16.8 * CV_PI / 180.0);
  rig.camera.camera_matrix = cv::Matx33d(f, 0, 319.5, 0, f, 239.5, 0, 0, 1);
  rig.camera.distortion = {0, 0, 0, 0, 0};
  RasterParams raster;
  raster.baseline_d_mm = 105.0;
  raster.offset_a_mm = 0.0;
  // The top line must stay in the image up to 55 cm (row 0 there) and the bottom line down to
  // 35 cm (last row there): y_n = (d - tan(theta) Z) / Z.
  const double y_top = (0.0 - 239.5) / f, y_bottom = (479.0 - 239.5) / f;
  const double theta_top = std::atan((raster.baseline_d_mm - y_top * 550.0) / 550.0);
  const double theta_bottom = std::atan((raster.baseline_d_mm - y_bottom * 350.0) / 350.0);
  const int n = 60;
  // Keep a margin of a few rows so the lines are whole at the limits of the volume.
  const double margin = 0.4 * CV_PI / 180.0;
  for (int i = 0; i < n; ++i) {
    const double t = (theta_top - margin) +
                     ((theta_bottom + margin) - (theta_top - margin)) * i / (n - 1.0);
    raster.elevation_angles_deg.push_back(std::round(t * 180.0 / CV_PI * 1e4) / 1e4);
  }
  rig.raster = raster;
  return rig;
}

CameraIntrinsics IntrinsicsForImageSize(const CameraIntrinsics& camera, cv::Size size) {
  CameraIntrinsics resized = camera;
  const double sx = static_cast<double>(size.width) / camera.image_width;
  const double sy = static_cast<double>(size.height) / camera.image_height;
  resized.image_width = size.width;
  resized.image_height = size.height;
  cv::Matx33d& k = resized.camera_matrix;
  k(0, 0) *= sx;
  k(0, 1) *= sx;
  k(1, 1) *= sy;
  k(0, 2) = ToResizedPixel(k(0, 2), sx);
  k(1, 2) = ToResizedPixel(k(1, 2), sy);
  return resized;
}

Rig RigForImageSize(const Rig& rig, cv::Size size) {
  Rig resized = rig;
  resized.camera = IntrinsicsForImageSize(rig.camera, size);
  return resized;
}

cv::Size ShrunkToWidth(cv::Size size, int max_width) {
  if (max_width <= 0 || size.width <= max_width) return size;
  const int factor = (size.width + max_width - 1) / max_width;
  return cv::Size(std::max(1, static_cast<int>(std::lround(static_cast<double>(size.width) / factor))),
                  std::max(1, static_cast<int>(std::lround(static_cast<double>(size.height) / factor))));
}

cv::Mat ResizedByArea(const cv::Mat& image, cv::Size size) {
  if (image.empty() || image.size() == size) return image;
  cv::Mat resized;
  cv::resize(image, resized, size, 0, 0, cv::INTER_AREA);
  return resized;
}

Rig MakePrototypeRig(int image_width) {
  const double s = image_width / 640.0;
  return RigForImageSize(MakePrototypeRig(), cv::Size(image_width, static_cast<int>(std::lround(480 * s))));
}

}  // namespace lasersnap
