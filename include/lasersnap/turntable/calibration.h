// Turntable calibration (issue 7, part 3; `lasersnap calibrate-turntable`): from photos of a
// checkerboard standing on the table at several table angles (camera intrinsics known):
//  - board pose per photo (findChessboardCorners + cornerSubPix + solvePnP);
//  - laser plane(s): the laser line on the board in the laser-on photo of each pose, each pixel's
//    ray cut with that pose's board plane, one robust plane fit (SVD, 3-sigma trimming) over all
//    poses; the spread is the RMS distance of the points to the plane (mm);
//  - turntable axis: every inner corner traces a circle about the axis as the table turns; the
//    axis direction is the common normal of all traces (pooled scatter), its position the mean
//    of the circle centres (algebraic circle fit per corner), moved along the axis down to the
//    table surface (board origin height known). Direction sign: the table turns positively from
//    one photo to the next (photos in order of increasing table angle).
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "lasersnap/core/rig.h"
#include "lasersnap/turntable/frame_processing.h"

namespace lasersnap::turntable {

struct StandingBoardSpec {
  int inner_cols = 9;   // inner corners per row (OpenCV pattern size width)
  int inner_rows = 6;
  double square_mm = 10.0;
  // Height of the lowest row of inner corners above the table surface (FabScanPi's
  // origin_distance plays this role); places axis_point_mm on the table.
  double origin_height_mm = 18.0;
  void Check() const;
};

// One table angle: the board photo (laser off, lit) and, per laser, a photo with that laser on
// (empty Mat when not taken). All rotated and rig-sized (PrepareImageForRig).
struct BoardPhotoSet {
  cv::Mat board_bgr;
  std::vector<cv::Mat> laser_bgr;
  std::string name;  // for messages
};

struct TurntableCalibrationOptions {
  RowLineOptions line;         // laser line on the board (red minus other channels by default)
  double trim_sigma = 3.0;     // plane points beyond this many RMS are dropped, then refit
  double min_corner_radius_mm = 5.0;  // corners nearer the axis do not trace usable circles
  // Drop line pixels whose window on the board photo is darker than this fraction of its
  // brightest pixel (square edges bias the centre). 0 = keep all (measured best on the sim).
  double min_white_ratio = 0.0;
  TurntableCalibrationOptions() {
    line.subtract_other_channels = true;
    line.threshold = 40.0;
  }
};

struct PlaneFitReport {
  LaserPlane plane;
  size_t points = 0, poses = 0, trimmed = 0;
  double rms_mm = 0.0;  // spread: RMS distance of the points to the plane
  double max_mm = 0.0;
};

struct TurntableCalibration {
  std::vector<LaserPlane> laser_planes;
  std::vector<PlaneFitReport> plane_reports;
  TurntableParams turntable;
  std::vector<double> board_reprojection_rms_px;  // per photo set used
  size_t poses_used = 0;
  double axis_trace_planarity_rms_mm = 0.0;  // corners' distance to their trace plane
  double axis_circle_rms_mm = 0.0;           // corners' distance to their fitted circle
  double axis_centre_spread_mm = 0.0;        // RMS distance of the circle centres to the axis
};

// Throws Error(kBadInput) naming the photo when a board is not found, Error(kNothingToReconstruct)
// when too few poses (3) or laser points remain. step_deg is copied into the turntable.
TurntableCalibration CalibrateTurntable(const CameraIntrinsics& camera, const std::vector<BoardPhotoSet>& photos,
                                        const StandingBoardSpec& board, double step_deg,
                                        const TurntableCalibrationOptions& options = {});

// Least-squares plane n.X + c = 0 of points (SVD), |n| = 1; the sign of a plane is free, the
// normal returned has n.x >= 0.
LaserPlane FitPlane(const std::vector<cv::Vec3d>& points_mm);

}  // namespace lasersnap::turntable
