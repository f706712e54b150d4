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
  // Axis along R e_z: camera -y (up); the other sense makes the lasers disagree (below).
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
  const Rig rig = ImportedRig();
  const ScanResult a = ScanFromFiles(ListFrameFiles(Frames(0), "frames"), {}, rig, FabscanOptions(0, false));
  const ScanResult b = ScanFromFiles(ListFrameFiles(Frames(1), "frames"), {}, rig, FabscanOptions(1, false));
  const AgreementStats before = MeasureAgreement(a.cloud.points_mm, b.cloud.points_mm);
  std::printf("laser 0: %zu points, laser 1: %zu points\n", a.cloud.size(), b.cloud.size());
  std::printf("before: %zu pairs, median NN %.3f mm, median point-to-surface %.3f mm, RMS %.3f mm\n",
              before.pairs, before.median_nn_mm, before.median_point_to_surface_mm,
              before.rms_point_to_surface_mm);
  EXPECT_LT(before.median_point_to_surface_mm, 2.3);
  // Wrong rotation sense: the clouds cannot agree.
  Rig flipped = rig;
  flipped.turntable->step_deg = -flipped.turntable->step_deg;
  const ScanResult af = ScanFromFiles(ListFrameFiles(Frames(0), "frames"), {}, flipped, FabscanOptions(0, false));
  const ScanResult bf = ScanFromFiles(ListFrameFiles(Frames(1), "frames"), {}, flipped, FabscanOptions(1, false));
  const AgreementStats wrong = MeasureAgreement(af.cloud.points_mm, bf.cloud.points_mm);
  std::printf("opposite rotation sense: median point-to-surface %.3f mm\n", wrong.median_point_to_surface_mm);
  EXPECT_GT(wrong.median_point_to_surface_mm, 1.1 * before.median_point_to_surface_mm);

  const RefinementResult refined = RefineTwoLaserAgreement(a.points, b.points, rig, false);
  std::printf("after refinement: median NN %.3f mm, median point-to-surface %.3f mm, RMS %.3f mm; "
              "laser-1 normal moved %.3f deg, offset %.3f mm; axis %.3f deg, %.3f mm\n",
              refined.after.median_nn_mm, refined.after.median_point_to_surface_mm,
              refined.after.rms_point_to_surface_mm, refined.plane_normal_change_deg,
              refined.plane_offset_change_mm, refined.axis_direction_change_deg, refined.axis_point_change_mm);
  EXPECT_LT(refined.after.median_point_to_surface_mm, before.median_point_to_surface_mm);
  EXPECT_LT(refined.plane_normal_change_deg, 0.5);
  EXPECT_LT(refined.axis_direction_change_deg, 0.5);
}

}  // namespace
}  // namespace lasersnap::turntable
