// Turntable calibration (issue 7, part 3; `lasersnap calibrate-turntable`): from photos of a
// checkerboard standing on the table at several table angles (camera intrinsics known):
//  - board pose per photo (findChessboardCorners + cornerSubPix + solvePnP), then all poses
//    refined jointly as one board turned about one axis (reprojection error of all corners);
//  - laser plane(s): the laser line on the board in the laser-on photo of each pose, each pixel's
//    ray cut with that pose's board plane, one robust plane fit (SVD, 3-sigma trimming) over all
//    poses (rows whose window holds a black square or an edge dropped); the spread is the RMS
//    distance of the points to the plane (mm). The photos should cover +-70 degrees in steps of
//    ~7 (20 or more): the wider the lines spread over the plane, the better its normal;
//  - turntable axis: every inner corner traces a circle about the axis as the table turns; the
//    axis direction is the common normal of all traces (pooled scatter), its position the mean
//    of the circle centres (algebraic circle fit per corner), moved along the axis down to the
//    table surface (board origin height known); this starts the joint refinement, whose axis is
//    the one returned (the trace figures below describe the independent poses). Direction
//    sign: the table turns positively from one photo to the next (increasing table angle).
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
  // brightest pixel: a square edge inside the centre-of-mass window biases the centre (the
  // laser is dimmer on black), by up to 0.05 mm over a whole pose when the line runs along a
  // column of edges. 0 = keep all. With 21 photos over +-70 degrees, 0.3 measured best on the
  // virtual rig (normal 0.0055-0.019 deg vs 0.05-0.09 with 0); with 13 photos too few remain.
  double min_white_ratio = 0.3;
  // Refine all board poses jointly as one board turned about one axis (see calibration.cc);
  // off = independent PnP poses, the axis from their corner traces.
  bool joint_board_refinement = true;
  // Line centre on the laser photo divided by the board photo (reflectance), see calibration.cc;
  // points weighted by the board level under the line in the plane fit. Off: on the virtual
  // rig it leaves up to 0.4 mm per-pose biases where the blurred line crosses an edge (the
  // ratio of blurred products is not the blurred ratio), worse than dropping those rows.
  bool albedo_normalised_line = false;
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
  // Diagnostics: the board plane of each photo set (camera frame) and, per laser, per photo
  // set, the laser points found on that board (camera frame, mm; before trimming).
  std::vector<LaserPlane> board_planes_in_cam;
  std::vector<std::vector<std::vector<cv::Vec3d>>> laser_points_in_cam_mm;  // [laser][photo]
};

// Throws Error(kBadInput) naming the photo when a board is not found, Error(kNothingToReconstruct)
// when too few poses (3) or laser points remain. step_deg is copied into the turntable.
TurntableCalibration CalibrateTurntable(const CameraIntrinsics& camera, const std::vector<BoardPhotoSet>& photos,
                                        const StandingBoardSpec& board, double step_deg,
                                        const TurntableCalibrationOptions& options = {});

// Least-squares plane n.X + c = 0 of points (SVD), |n| = 1; the sign of a plane is free, the
// normal returned has n.x >= 0.
LaserPlane FitPlane(const std::vector<cv::Vec3d>& points_mm);
// The same with a weight per point (inverse variance up to a constant; empty = all 1).
LaserPlane FitPlaneWeighted(const std::vector<cv::Vec3d>& points_mm, const std::vector<double>& weights);

}  // namespace lasersnap::turntable
