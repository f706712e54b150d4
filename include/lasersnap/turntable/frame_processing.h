// Turntable frame processing (issue 7, part 1): one laser photo of the turning object ->
// laser-line centres per image row -> ray/plane intersection (SPEC section 3: n.X + c = 0 in
// the camera frame) -> points in the object frame (SPEC section 1: the camera frame at frame 0).
//
// Geometry of the turntable (SPEC section 3): frame k was taken after the table turned
// theta_k = k * step_deg by the right-hand rule about axis_direction through axis_point. A point
// fixed to the object at X_0 (object frame) is seen at X_k = R(theta_k) (X_0 - P) + P, so
// X_0 = R(-theta_k) (X_k - P) + P  (ObjectFromCamAtFrame).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "lasersnap/core/progress.h"
#include "lasersnap/core/rig.h"

namespace lasersnap::turntable {

// ---------------------------------------------------------------- line centres per row
struct RowLineOptions {
  int laser_channel = 2;       // BGR index: 2 = red
  // Subtract the brightest other channel first (rejects white light; off for dark rooms).
  bool subtract_other_channels = false;
  double threshold = 30.0;     // peak must reach this smoothed level (0-255), FabScanPi: 30
  int smooth_kernel_px = 5;    // Gaussian kernel along the row (odd, 1 = none)
  int window_half_px = 4;      // centre of mass over the peak +- this many pixels
  // A row whose above-half-maximum run is wider than this is not a laser line (px).
  double max_line_width_px = 14.0;
  // Image columns searched: [u_begin, u_end). u_end <= 0 means the image width.
  int u_begin = 0;
  int u_end = 0;
  // Image rows searched: [v_begin, v_end). v_end <= 0 means the image height.
  int v_begin = 0;
  int v_end = 0;
  int row_step = 1;  // process every n-th row, counted from row 0 (tests on large real frames)
  void Check() const;  // throws Error(kUsage)
};

// One laser-line centre: the sub-pixel column of the line in image row v.
struct RowCentre {
  float u = 0.f;          // distorted pixel column (sub-pixel)
  int v = 0;              // image row
  float intensity = 0.f;  // smoothed peak level, 0-255
};

// laser_bgr: CV_8UC3, already rotated and rig-sized (PrepareImageForRig). At most one centre
// per row: the brightest line in [u_begin, u_end), refined by background-subtracted centre of
// mass in a window re-centred once on the estimate.
std::vector<RowCentre> ExtractRowCentres(const cv::Mat& laser_bgr, const RowLineOptions& options);

// ---------------------------------------------------------------- geometry
// Rotation by angle_rad about the unit axis (right-hand rule), 3x3.
cv::Matx33d AxisAngleRotation(const cv::Vec3d& unit_axis, double angle_rad);

// Rigid transform X_object = R X_cam + t of frame k (see the top of this file).
struct RigidTransform {
  cv::Matx33d rotation = cv::Matx33d::eye();
  cv::Vec3d translation_mm{0, 0, 0};
  cv::Vec3d Apply(const cv::Vec3d& x) const { return rotation * x + translation_mm; }
};
RigidTransform ObjectFromCamAtFrame(const TurntableParams& turntable, double frame_index);

// The table's "up": axis_direction or its opposite, whichever points to camera -y.
cv::Vec3d TableUp(const TurntableParams& turntable);

// Ray of a distorted pixel through the laser plane, camera frame (mm); nullopt when the ray is
// parallel to the plane or meets it behind the camera. Pixels must be undistorted already:
// xy_normalized = ((u-cx)/fx, (v-cy)/fy) after undistortion.
std::optional<cv::Vec3d> IntersectRayWithPlane(const cv::Vec2d& xy_normalized,
                                               const LaserPlane& plane_in_cam);

// ---------------------------------------------------------------- one frame -> points
// Region of interest, a cylinder about the axis (object frame = platform-aligned heights):
// height h = up.(X - axis_point), radius r = distance from the axis.
struct RoiOptions {
  double radius_mm = 80.0;       // keep r < radius (the table rim and beyond are dropped)
  // Keep h > this: the table surface (h = 0) is excluded with a margin, since near the table
  // the centre-of-mass window mixes the object's line with the table's.
  double min_height_mm = 2.0;
  double max_height_mm = 300.0;
  // Height of the table surface relative to axis_point along up (FabScanPi: 0, the platform
  // origin lies on the table).
  double table_height_mm = 0.0;
  bool enabled = true;
  // Search the laser line only inside the image rectangle where the laser plane meets the ROI
  // (RoiImageBounds): faster, and a brighter spot outside the ROI (table rim, background) no
  // longer hides the object's line in that row.
  bool crop_image = true;
  void Check() const;
};

// Image rectangle (rotated, rig-sized frame, pixels) holding every pixel whose ray meets laser
// plane `laser_index` inside the ROI cylinder, padded by margin_px and clipped to the image.
// Found from the exact boundary of the planar region (plane x cylinder, between the two
// heights), projected with the lens model. The whole image when the ROI is disabled, the plane
// is nearly parallel to the table, the region reaches behind the camera or the lens model folds
// it; an empty rectangle when the plane misses the ROI.
cv::Rect RoiImageBounds(const Rig& rig, int laser_index, const RoiOptions& roi, int margin_px);

struct FrameOptions {
  RowLineOptions line;
  RoiOptions roi;
  bool undistort = true;  // FabScanPi's own pipeline does not (see data/README.md)
  void Check() const;
};

// A triangulated laser point of one frame.
struct ScanPoint {
  cv::Vec3f point_in_object_mm;
  cv::Vec3f camera_in_object_mm;  // optical centre of its frame, object frame (for normals)
  cv::Vec3b color_rgb{200, 200, 200};
  cv::Vec2f pixel;                // distorted (u, v) in the rotated frame
  int frame = 0;            // rounded table position
  double position = 0.0;    // table position in steps: angle = position * step_deg
  int laser = 0;
};

// Processes one frame: laser_bgr (rotated, rig-sized) lit by laser `laser_index` of
// rig.laser_planes; frame_index k gives the table angle k * step_deg. color_bgr: the matching
// laser-off frame (same size) or empty (then points get a grey). rig.turntable must be set.
// Points in the camera frame before the ROI are returned in points_in_cam_mm when not null.
std::vector<ScanPoint> ProcessFrame(const cv::Mat& laser_bgr, const cv::Mat& color_bgr,
                                    const Rig& rig, int laser_index, double frame_index,
                                    const FrameOptions& options,
                                    std::vector<cv::Vec3d>* points_in_cam_mm = nullptr);

// Triangulates given row centres (same as ProcessFrame after extraction).
std::vector<ScanPoint> TriangulateCentres(const std::vector<RowCentre>& centres,
                                          const cv::Mat& color_bgr, const Rig& rig,
                                          int laser_index, double frame_index,
                                          const FrameOptions& options,
                                          std::vector<cv::Vec3d>* points_in_cam_mm = nullptr);

}  // namespace lasersnap::turntable
