// The real FabScanPi frames (../shared/data/fabscanpi, see its README) with the calibration
// recorded with them: import, table flat with its rim at 70 mm, the two lasers' clouds of the
// bust agree, and agree better after refinement. Every second row of every frame is used to
// keep the test short; the full-resolution figures are in the report of issue 7.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "lasersnap/io/rig_file.h"
#include "lasersnap/turntable/agreement.h"
#include "lasersnap/turntable/calibration.h"
#include "lasersnap/turntable/fabscan.h"
#include "lasersnap/turntable/scan.h"
#include "../test_util.h"

namespace lasersnap::turntable {
namespace {

namespace fs = std::filesystem;
const fs::path kData = fs::path(LASERSNAP_SHARED_DATA_DIR) / "fabscanpi";

std::string ReadText(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

Rig ImportedRig() {
  FabscanImportOptions o;
  o.frames_per_turn = 100;
  const fs::path config = kData / "config" / "dummy.config.2021-02-17_39d360d.json";
  return RigFromFabscanJson(ReadText(config), config.string(), o);
}

ScanOptions FabscanOptions(int laser, bool with_table) {
  ScanOptions o;
  o.points_only = true;
  o.frame.undistort = false;   // FabScanPi's planes were fitted on distorted pixels
  o.frame.line.threshold = 30;  // FabScanPi's own threshold
  o.frame.line.row_step = 2;
  o.frame.roi.radius_mm = with_table ? 95.0 : 68.0;
  o.frame.roi.min_height_mm = with_table ? -10.0 : 2.0;
  o.frame.roi.max_height_mm = 250.0;
  // Laser 0 lies right of column 616 in the rotated frames, laser 1 left of it.
  o.lasers = {laser == 0 ? LaserView{0, 616, 0} : LaserView{1, 0, 616}};
  return o;
}

fs::path Frames(int laser) { return kData / (laser == 0 ? "1_1" : "1_2"); }

TEST(Fabscan, ImportGivesTheRecordedCalibration) {
  const Rig rig = ImportedRig();
  EXPECT_EQ(rig.camera.image_width, 1232);
  EXPECT_EQ(rig.camera.image_height, 1640);
  EXPECT_EQ(rig.image_rotation_cw_deg, 90);
  ASSERT_EQ(rig.laser_planes.size(), 2u);
  EXPECT_NEAR(rig.laser_planes[0].c_mm, -90.15919331872892, 1e-9);
  EXPECT_NEAR(rig.laser_planes[1].normal_in_cam[0], -0.8296601029228783, 1e-6);
  ASSERT_TRUE(rig.turntable);
  EXPECT_NEAR(rig.turntable->step_deg, 3.6, 1e-12);
  EXPECT_NEAR(rig.turntable->axis_point_in_cam_mm[2], 159.85499134807057, 1e-9);
  // Axis along R e_z: camera -y (up). (The frames do not decide the sense; see fabscan.cc.)
  EXPECT_LT(rig.turntable->axis_direction_in_cam[1], -0.999);
}

TEST(Fabscan, BadJsonIsRefusedWithPosition) {
  FabscanImportOptions o;
  o.frames_per_turn = 100;
  for (const std::string& bad : std::vector<std::string>{"", "{", "{\"calibration\": [1, 2,]}", "{\"a\": 1} x", "[1e999]",
                                "{\"calibration\": {}}", "nul", "\"\\q\"", std::string(500, '[')}) {
    try {
      RigFromFabscanJson(bad, "cfg.json", o);
      ADD_FAILURE() << "accepted: " << bad.substr(0, 40);
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ExitCode::kBadInput) << bad.substr(0, 40);
      EXPECT_NE(std::string(e.what()).find("cfg.json"), std::string::npos);
    }
  }
}

TEST(Fabscan, TableIsFlatWithItsRimAt70mm) {
  const Rig rig = ImportedRig();
  const ScanResult r = ScanFromFiles(ListFrameFiles(Frames(0), "frames"), {}, rig, FabscanOptions(0, true));
  const cv::Vec3d up = TableUp(*rig.turntable);
  const cv::Vec3d axis = rig.turntable->axis_direction_in_cam;
  const cv::Vec3d p0 = rig.turntable->axis_point_in_cam_mm;
  // Table points: within 4 mm of the table plane, outside the bust's footprint.
  // Table points: within 4 mm of the platform origin's height, outside the bust's footprint
  // (the laser reaches the table only near its rim, r > 66 mm, on these frames).
  std::vector<double> heights, radii;
  std::vector<cv::Vec3d> table;
  for (const auto& p : r.points) {
    const cv::Vec3d rel = cv::Vec3d(p.point_in_object_mm) - p0;
    const double h = up.dot(rel);
    const double radius = cv::norm(rel - axis * axis.dot(rel));
    if (std::abs(h) < 4.0 && radius > 50.0) {
      heights.push_back(h);
      radii.push_back(radius);
      table.push_back(cv::Vec3d(p.point_in_object_mm));
    }
  }
  ASSERT_GT(heights.size(), 1000u);
  double mean = 0;
  for (double h : heights) mean += h;
  mean /= heights.size();
  // Flatness: least-squares plane of the table points, its tilt against the axis and the RMS
  // of the points about it.
  const LaserPlane plane = FitPlane(table);
  double sq = 0;
  for (const auto& p : table) sq += std::pow(plane.SignedDistanceMm(p), 2);
  const double flat_rms = std::sqrt(sq / table.size());
  const double tilt_deg = std::acos(std::min(1.0, std::abs(plane.normal_in_cam.dot(axis)))) * 180.0 / CV_PI;
  std::sort(radii.begin(), radii.end());
  const double rim = radii[static_cast<size_t>(0.995 * (radii.size() - 1))];
  std::printf("table: %zu points, mean height %.3f mm below/above the platform origin, plane tilt %.3f deg "
              "to the axis, flatness %.3f mm RMS; rim radius (99.5th percentile) %.2f mm\n",
              heights.size(), mean, tilt_deg, flat_rms, rim);
  EXPECT_LT(tilt_deg, 1.0);
  EXPECT_LT(flat_rms, 0.8);
  EXPECT_LT(std::abs(mean), 4.0);  // FabScanPi's platform origin sits ~3 mm above the rim
  EXPECT_NEAR(rim, 70.0, 1.5);
}

TEST(Fabscan, TwoLasersAgreeAndBetterAfterRefinement) {
  // Why they disagree and what each suspect does: calib_fabscan_agreement_test.cc. In short,
  // the laser-1 turn started about half a turn from the laser-0 turn (no home switch), so the
  // recorded calibration compares different sides of the bust; the turn offset is searched,
  // then refined with the laser-1 plane (3 parameters).
  const Rig rig = ImportedRig();
  const ScanResult a = ScanFromFiles(ListFrameFiles(Frames(0), "frames"), {}, rig, FabscanOptions(0, false));
  const ScanResult b = ScanFromFiles(ListFrameFiles(Frames(1), "frames"), {}, rig, FabscanOptions(1, false));
  std::printf("laser 0: %zu points, laser 1: %zu points\n", a.points.size(), b.points.size());
  const AgreementStats nn = MeasureAgreement(a.cloud.points_mm, b.cloud.points_mm);
  const SurfaceAgreement before = MeasureSurfaceAgreement(a.points, b.points);
  std::printf("recorded calibration: median point-to-surface %.3f mm over the overlap (%zu + %zu points; cloud "
              "to cloud: median NN %.3f mm, as the data README's ~2 mm)\n",
              before.median_mm, before.pairs_ab, before.pairs_ba, nn.median_nn_mm);
  EXPECT_LT(before.median_mm, 3.0);
  const TurnOffsetSearch search = FindTurnOffset(a.points, b.points, rig, false);
  TwoLaserRefineOptions o;
  o.refine_laser1_angle = true;
  o.laser1_angle_start_deg = search.offset_deg;
  const TwoLaserRefineResult refined = RefineTwoLasers(a.points, b.points, rig, false, o);
  std::printf("laser-1 turn offset: searched %.2f deg, refined %.3f deg; at the searched offset %.3f mm; after "
              "refinement: median point-to-surface %.3f mm (p90 %.3f, %zu + %zu points); laser-1 normal moved %.3f "
              "deg, offset at the axis %.3f mm\n",
              search.offset_deg, refined.laser1_angle_offset_deg, refined.before.median_mm, refined.after.median_mm,
              refined.after.p90_mm, refined.after.pairs_ab, refined.after.pairs_ba, refined.plane_normal_change_deg,
              refined.plane_offset_change_at_axis_mm);
  EXPECT_LT(refined.after.median_mm, 0.3);
  EXPECT_LT(refined.after.median_mm, 0.2 * before.median_mm);
  EXPECT_GT(refined.after.pairs_ab, 2 * before.pairs_ab);  // the overlap is real now
  EXPECT_LT(refined.plane_normal_change_deg, 1.0);
  EXPECT_LT(refined.plane_offset_change_at_axis_mm, 2.0);
}

}  // namespace
}  // namespace lasersnap::turntable
