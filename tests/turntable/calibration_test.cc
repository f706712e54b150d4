// calibrate-turntable on simulated checkerboard photos (board standing on the virtual table at
// 21 angles, laser off and each of two lasers on): planes and axis vs the virtual rig's truth.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "lasersnap/sim/turntable_render.h"
#include "lasersnap/turntable/calibration.h"

namespace lasersnap::turntable {
namespace {

double AngleDeg(cv::Vec3d a, cv::Vec3d b) {
  a /= cv::norm(a);
  b /= cv::norm(b);
  return std::acos(std::clamp(std::abs(a.dot(b)), 0.0, 1.0)) * 180.0 / CV_PI;
}

TEST(TurntableCalibration, PlanesAndAxisFromSimulatedBoards) {
  const sim::VirtualTurntable tt = sim::MakeVirtualTurntable();
  sim::StandingBoard board;
  board.plane_y_mm = 12.0;  // a little behind the axis, as a user would stand it
  board.centre_x_mm = 3.0;
  // 21 photos, -70 to +70 degrees in 7-degree steps: the turntable takes them by itself. With
  // 13 photos over +-60 degrees the laser points span too little of each plane (measured
  // 0.035 / 0.051 deg, c 0.18 / 0.28 mm).
  std::vector<double> angles;
  for (int k = -10; k <= 10; ++k) angles.push_back(7.0 * k);
  sim::TurntableImaging imaging = sim::RealisticTurntableImaging();
  imaging.supersample = 3;  // anti-aliased board edges; 4 measured no better and 1.7x slower
  const auto shots = sim::RenderBoardShots(tt, board, angles, imaging);
  std::vector<BoardPhotoSet> photos;
  for (size_t i = 0; i < shots.size(); ++i) {
    photos.push_back({shots[i].board_bgr, shots[i].laser_bgr, "shot " + std::to_string(i)});
  }
  StandingBoardSpec spec;
  spec.inner_cols = board.inner_cols;
  spec.inner_rows = board.inner_rows;
  spec.square_mm = board.square_mm;
  spec.origin_height_mm = board.origin_height_mm;
  const TurntableCalibration cal = CalibrateTurntable(tt.rig.camera, photos, spec, 3.0);
  ASSERT_EQ(cal.laser_planes.size(), 2u);
  for (size_t l = 0; l < 2; ++l) {
    const LaserPlane& truth = tt.rig.laser_planes[l];
    LaserPlane est = cal.laser_planes[l];
    if (est.normal_in_cam.dot(truth.normal_in_cam) < 0) est = {-est.normal_in_cam, -est.c_mm};
    const double normal_err = AngleDeg(est.normal_in_cam, truth.normal_in_cam);
    const double offset_err = std::abs(est.c_mm - truth.c_mm);
    // Offset where it matters: at the axis point.
    const double at_axis = std::abs(est.SignedDistanceMm(tt.rig.turntable->axis_point_in_cam_mm) -
                                    truth.SignedDistanceMm(tt.rig.turntable->axis_point_in_cam_mm));
    std::printf("laser %zu: %zu points from %zu poses (%zu trimmed), spread %.4f mm RMS (max %.3f); normal error "
                "%.4f deg, offset error %.4f mm (c), %.4f mm at the axis\n",
                l, cal.plane_reports[l].points, cal.plane_reports[l].poses, cal.plane_reports[l].trimmed,
                cal.plane_reports[l].rms_mm, cal.plane_reports[l].max_mm, normal_err, offset_err, at_axis);
    // Issue target: normal 0.05 deg, offset 0.1 mm. The offset c is taken at the camera origin,
    // ~300 mm from the board, so it inherits the normal error times that lever arm (0.1 mm there
    // needs ~0.02 deg); the offset at the axis is printed too. Measured (seeds 7 / 11 / 23):
    // normal <= 0.019 deg, c <= 0.071 mm.
    EXPECT_LT(normal_err, 0.05);
    EXPECT_LT(offset_err, 0.1);
    EXPECT_LT(at_axis, 0.05);
    EXPECT_LT(cal.plane_reports[l].rms_mm, 0.1);
  }
  const TurntableParams& truth = *tt.rig.turntable;
  const double dir_err = AngleDeg(cal.turntable.axis_direction_in_cam, truth.axis_direction_in_cam);
  const cv::Vec3d a = truth.axis_direction_in_cam / cv::norm(truth.axis_direction_in_cam);
  const cv::Vec3d d = cal.turntable.axis_point_in_cam_mm - truth.axis_point_in_cam_mm;
  const double off_line = cv::norm(d - a * a.dot(d));
  const double along = a.dot(d);
  double rms_px = 0;
  for (double r : cal.board_reprojection_rms_px) rms_px = std::max(rms_px, r);
  std::printf("axis: direction error %.4f deg (same sense: %s), point %.4f mm off the true axis, %.4f mm along it "
              "(table height); traces planar to %.4f mm, circles %.4f mm, centres spread %.4f mm; worst board "
              "reprojection %.3f px\n",
              dir_err, cal.turntable.axis_direction_in_cam.dot(a) > 0 ? "yes" : "NO", off_line, along,
              cal.axis_trace_planarity_rms_mm, cal.axis_circle_rms_mm, cal.axis_centre_spread_mm, rms_px);
  EXPECT_GT(cal.turntable.axis_direction_in_cam.dot(a), 0.0);  // the table turns the right way
  EXPECT_LT(dir_err, 0.05);
  EXPECT_LT(off_line, 0.2);
  EXPECT_LT(std::abs(along), 0.2);
}

}  // namespace
}  // namespace lasersnap::turntable
