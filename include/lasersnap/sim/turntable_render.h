// The virtual turntable (issue 7): a known object off the axis on a turning table, a camera and
// one or two line lasers, rendered per frame at table angle k * step; and checkerboard-on-table
// photos (with and without the laser on the board) for calibrate-turntable. Ground truth for
// the turntable tests and benchmark.
//
// Platform frame: origin on the table surface at the axis, z up along the axis, mm. The camera
// looks at the table from in front and above; X_cam = cam_from_platform (X_platform - C).
// The table turns by theta (right-hand rule about platform z): the scene at frame k is the
// object rotated by k * step about the axis, so rig.turntable.axis_direction_in_cam = R e_z.
#pragma once

#include <memory>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "lasersnap/core/rig.h"
#include "lasersnap/sim/scene.h"

namespace lasersnap::sim {

// A capsule: all points within radius of the segment a-b (platform frame, mm).
struct Capsule {
  cv::Vec3d a_mm, b_mm;
  double radius_mm = 0.0;
  // Signed distance of a platform-frame point to the capsule surface (mm, > 0 outside).
  double SignedDistanceMm(const cv::Vec3d& p_platform_mm) const;
};

// A checkerboard standing upright on the table, facing the camera at table angle 0.
struct StandingBoard {
  int inner_cols = 9;      // inner corners per row
  int inner_rows = 6;      // inner corners per column
  double square_mm = 10.0;
  double origin_height_mm = 18.0;  // height of the lowest row of inner corners above the table
  double plane_y_mm = 0.0;         // board plane y = plane_y in the platform frame (at angle 0)
  double centre_x_mm = 0.0;        // horizontal centre of the corner grid
  double margin_mm = 8.0;          // white border around the squares
};

struct VirtualTurntableOptions {
  cv::Size image_size{640, 480};
  double focal_px = 900.0;  // at 640 wide; scaled with the width
  std::vector<double> distortion{-0.06, 0.04, 0.0, 0.0, 0.0};
  double camera_distance_mm = 300.0;   // from the axis, horizontally
  double camera_height_mm = 90.0;      // above the table
  double look_at_height_mm = 35.0;
  double laser_baseline_mm = 100.0;    // laser sources left/right of the camera
  int num_lasers = 2;                  // laser 0 to the right of the camera, laser 1 left
  int num_frames = 120;
  double table_radius_mm = 100.0;
  Capsule object{{12.0, -4.0, 14.0}, {22.0, 6.0, 62.0}, 14.0};
};

struct VirtualTurntable {
  VirtualTurntableOptions options;
  Rig rig;  // camera with distortion, laser_planes, turntable (axis on the table surface)
  cv::Matx33d cam_from_platform = cv::Matx33d::eye();
  cv::Vec3d camera_in_platform_mm;
  std::vector<cv::Vec3d> laser_source_in_cam_mm;  // fan apex of each laser
  // Undistorted normalized coordinates of the pixel corners (u - 0.5, v - 0.5), row-major
  // (W+1) x (H+1), computed once (rays of sub-samples are interpolated between them).
  std::shared_ptr<const std::vector<cv::Point2d>> corner_rays;
  // Platform frame -> camera frame at table angle 0 (the object frame of SPEC section 1).
  cv::Vec3d PlatformToCam(const cv::Vec3d& p_platform_mm) const;
  cv::Vec3d CamToPlatform(const cv::Vec3d& p_cam_mm) const;
  // Ground truth: distance (mm, signed, > 0 outside) of an object-frame point to the object.
  double SignedDistanceToObjectMm(const cv::Vec3d& point_in_object_mm) const;
};

VirtualTurntable MakeVirtualTurntable(const VirtualTurntableOptions& options = {});

// The scene at table angle theta: object (optional), table disk, board (optional), dark room.
class TurntableScene : public Scene {
 public:
  TurntableScene(const VirtualTurntable& tt, double table_angle_deg, bool with_object,
                 std::optional<StandingBoard> board = std::nullopt);
  std::optional<Hit> Intersect(const cv::Vec3d& origin, const cv::Vec3d& direction,
                               double t_min = 1e-6) const override;
  bool IsObject(const cv::Vec3d& point_in_cam_mm) const override;
  std::string Name() const override { return "turntable"; }

 private:
  const VirtualTurntable& tt_;
  cv::Matx33d platform_from_cam_;  // rotation including the table angle
  cv::Vec3d platform_from_cam_t_;
  bool with_object_;
  std::optional<StandingBoard> board_;
};

struct TurntableImaging {
  double laser_sigma_mm = 0.3;  // Gaussian half-thickness of the sheet
  double laser_peak = 235.0;    // red level on white, before noise
  double ambient = 12.0;        // laser frames (dark room), all channels
  double light = 190.0;         // laser-off colour frames
  double blur_sigma_px = 0.7;
  double noise_sigma = 2.0;     // grey levels
  int jpeg_quality = 90;        // 0 = none
  int supersample = 4;          // n x n rays per pixel near the laser (and everywhere for boards)
  unsigned seed = 7;
};
TurntableImaging RealisticTurntableImaging();
TurntableImaging CleanTurntableImaging();

// Renders one image of the scene at table angle theta. laser = index of the lit laser, or -1
// for the laser-off colour frame. CV_8UC3 BGR, rig-sized.
cv::Mat RenderTurntableImage(const VirtualTurntable& tt, const Scene& scene, int laser,
                             const TurntableImaging& imaging, unsigned seed);

// Frame k of a scan (table at k * step_deg) lit by `laser` (-1: laser off).
cv::Mat RenderTurntableFrame(const VirtualTurntable& tt, int frame, int laser,
                             const TurntableImaging& imaging);

// Calibration photos: the board at each table angle, laser off and with each laser on.
struct BoardShot {
  double table_angle_deg = 0.0;
  cv::Mat board_bgr;               // laser off, lit
  std::vector<cv::Mat> laser_bgr;  // one per laser, dim room light + laser
};
std::vector<BoardShot> RenderBoardShots(const VirtualTurntable& tt, const StandingBoard& board,
                                        const std::vector<double>& table_angles_deg,
                                        const TurntableImaging& imaging);

}  // namespace lasersnap::sim
