// `lasersnap calibrate-turntable` end to end through the executable (issue 7, part 3): the
// virtual rig renders the checkerboard photos (laser off, each laser on) to files, the command
// writes a rig, and the rig is compared with the virtual truth; bad inputs give a one-line
// error, the documented exit code and no rig file.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include <opencv2/imgcodecs.hpp>

#include "lasersnap/io/rig_file.h"
#include "lasersnap/sim/turntable_render.h"
#include "../test_util.h"

namespace lasersnap::turntable {
namespace {

namespace fs = std::filesystem;
using test::RunLasersnap;
using test::ScratchDir;

double AngleDeg(cv::Vec3d a, cv::Vec3d b) {
  a /= cv::norm(a);
  b /= cv::norm(b);
  return std::acos(std::clamp(std::abs(a.dot(b)), 0.0, 1.0)) * 180.0 / CV_PI;
}

const auto Q = test::ShellQuote;

class CalibrateTurntableCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new ScratchDir("calib_tt_cli");
    tt_ = new sim::VirtualTurntable(sim::MakeVirtualTurntable());
    sim::StandingBoard board;
    board.plane_y_mm = 12.0;
    board.centre_x_mm = 3.0;
    std::vector<double> angles;
    for (int k = -7; k <= 7; ++k) angles.push_back(10.0 * k);  // 15 photos, -70..70 degrees
    sim::TurntableImaging imaging = sim::RealisticTurntableImaging();
    imaging.supersample = 2;
    const auto shots = sim::RenderBoardShots(*tt_, board, angles, imaging);
    const fs::path d = dir_->path();
    for (const char* sub : {"board", "laser0", "laser1", "empty"}) fs::create_directories(d / sub);
    for (size_t i = 0; i < shots.size(); ++i) {
      char name[32];
      std::snprintf(name, sizeof name, "shot_%02zu.png", i);
      ASSERT_TRUE(cv::imwrite((d / "board" / name).string(), shots[i].board_bgr));
      ASSERT_TRUE(cv::imwrite((d / "laser0" / name).string(), shots[i].laser_bgr[0]));
      // laser1 misses its last photo in "laser1_short"
      ASSERT_TRUE(cv::imwrite((d / "laser1" / name).string(), shots[i].laser_bgr[1]));
    }
    fs::create_directories(d / "laser1_short");
    for (size_t i = 0; i + 1 < shots.size(); ++i) {
      char name[32];
      std::snprintf(name, sizeof name, "shot_%02zu.png", i);
      fs::copy_file(d / "laser1" / name, d / "laser1_short" / name);
    }
    // Blank photos (no board in them).
    fs::create_directories(d / "blank");
    for (size_t i = 0; i < shots.size(); ++i) {
      char name[32];
      std::snprintf(name, sizeof name, "shot_%02zu.png", i);
      cv::imwrite((d / "blank" / name).string(), cv::Mat(shots[0].board_bgr.size(), CV_8UC3, cv::Scalar(40, 40, 40)));
    }
    Rig camera_only;
    camera_only.camera = tt_->rig.camera;
    WriteRigFile(camera_only, d / "camera.yml");
  }
  static void TearDownTestSuite() {
    delete tt_;
    delete dir_;
  }
  static std::string Args(const std::string& board_dir, const std::string& lasers, const std::string& extra) {
    const fs::path d = dir_->path();
    return "calibrate-turntable --camera " + Q(d / "camera.yml") + " --board-images " + Q(d / board_dir) +
           " --laser-images " + lasers + " " + extra;
  }
  static ScratchDir* dir_;
  static sim::VirtualTurntable* tt_;
};
ScratchDir* CalibrateTurntableCli::dir_ = nullptr;
sim::VirtualTurntable* CalibrateTurntableCli::tt_ = nullptr;

TEST_F(CalibrateTurntableCli, WritesARigCloseToTheVirtualTruth) {
  const fs::path d = dir_->path();
  const fs::path out = d / "rig.yml";
  const auto r = RunLasersnap(Args("board", Q(d / "laser0") + " " + Q(d / "laser1"),
                                   "--board 9x6 --square-mm 10 --origin-height-mm 18 --frames-per-turn 120 --output " +
                                       Q(out)));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("wrote"), std::string::npos) << r.out;
  const Rig rig = ReadRigFile(out);
  ASSERT_EQ(rig.laser_planes.size(), 2u);
  ASSERT_TRUE(rig.turntable);
  EXPECT_NEAR(rig.turntable->step_deg, 3.0, 1e-12);
  const TurntableParams& truth = *tt_->rig.turntable;
  for (size_t l = 0; l < 2; ++l) {
    const LaserPlane& t = tt_->rig.laser_planes[l];
    LaserPlane e = rig.laser_planes[l];
    if (e.normal_in_cam.dot(t.normal_in_cam) < 0) e = {-e.normal_in_cam, -e.c_mm};
    const double normal = AngleDeg(e.normal_in_cam, t.normal_in_cam);
    const double at_axis = std::abs(e.SignedDistanceMm(truth.axis_point_in_cam_mm) - t.SignedDistanceMm(truth.axis_point_in_cam_mm));
    std::printf("CLI rig, laser %zu: normal error %.4f deg, offset error %.4f mm (c), %.4f mm at the axis\n", l, normal,
                std::abs(e.c_mm - t.c_mm), at_axis);
    // 15 photos, 2x2 anti-aliasing: plumbing check; the accuracy targets are held in
    // calibration_test.cc (21 photos).
    EXPECT_LT(normal, 0.1);
    EXPECT_LT(at_axis, 0.1);
  }
  const cv::Vec3d a = truth.axis_direction_in_cam / cv::norm(truth.axis_direction_in_cam);
  const cv::Vec3d dp = rig.turntable->axis_point_in_cam_mm - truth.axis_point_in_cam_mm;
  const double dir_err = AngleDeg(rig.turntable->axis_direction_in_cam, a);
  std::printf("CLI rig, axis: direction error %.4f deg, point %.4f mm off the axis, %.4f mm along it\n", dir_err,
              cv::norm(dp - a * a.dot(dp)), a.dot(dp));
  EXPECT_GT(rig.turntable->axis_direction_in_cam.dot(a), 0.0);
  EXPECT_LT(dir_err, 0.05);
  EXPECT_LT(cv::norm(dp - a * a.dot(dp)), 0.2);
  EXPECT_LT(std::abs(a.dot(dp)), 0.2);
  // The camera is copied unchanged.
  EXPECT_NEAR(rig.camera.fx(), tt_->rig.camera.fx(), 1e-9);
}

TEST_F(CalibrateTurntableCli, BadInputsFailCleanly) {
  const fs::path d = dir_->path();
  const fs::path out = d / "bad_rig.yml";
  const std::string lasers = Q(d / "laser0") + " " + Q(d / "laser1");
  const std::string good_board = "--square-mm 10 --origin-height-mm 18 --step-deg 3 --output " + Q(out);
  struct Case {
    const char* what;
    std::string args;
    int code;
    const char* message;
  };
  const std::vector<Case> cases = {
      {"wrong corner count", Args("board", lasers, "--board 7x5 " + good_board), 3, "checkerboard"},
      {"malformed --board", Args("board", lasers, "--board 9by6 " + good_board), 2, "--board"},
      {"laser photos missing one", Args("board", Q(d / "laser0") + " " + Q(d / "laser1_short"), "--board 9x6 " + good_board), 3,
       "laser-images"},
      {"no board in the photos", Args("blank", lasers, "--board 9x6 " + good_board), 3, "checkerboard"},
      {"empty folder", Args("empty", lasers, "--board 9x6 " + good_board), 3, "empty"},
      {"no such folder", Args("nope", lasers, "--board 9x6 " + good_board), 3, "nope"},
      {"both step options", Args("board", lasers, "--board 9x6 --frames-per-turn 120 " + good_board), 2, "step-deg"},
      {"missing camera file",
       "calibrate-turntable --camera " + Q(d / "none.yml") + " --board-images " + Q(d / "board") + " --laser-images " +
           lasers + " --board 9x6 " + good_board,
       3, "none.yml"},
      {"negative square", Args("board", lasers, "--board 9x6 --square-mm -1 --origin-height-mm 18 --step-deg 3 --output " + Q(out)), 2,
       "square"},
  };
  for (const Case& c : cases) {
    const auto r = RunLasersnap(c.args);
    EXPECT_EQ(r.exit_code, c.code) << c.what << ": " << r.err;
    EXPECT_EQ(r.err.rfind("lasersnap: error:", 0), 0u) << c.what << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << c.what << ": " << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << c.what << ": " << r.err;
    EXPECT_FALSE(fs::exists(out)) << c.what;
  }
}

}  // namespace
}  // namespace lasersnap::turntable
