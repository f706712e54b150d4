// The calibrate-camera command end to end on files rendered by the virtual
// rig: exit codes, reports, written files, and no output on failure (SPEC section 4).
// GCC 12 reports false -Wrestrict errors on this file's std::string operator+ chains at -O3
// (GCC bug 105329).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wrestrict"
#endif

#include <cstdio>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "../test_util.h"
#include "cli_camera.h"
#include "lasersnap/calib/camera_calibration.h"
#include "lasersnap/io/rig_file.h"
#include "lasersnap/sim/calib_targets.h"

namespace lasersnap {
namespace {

using test::RunLasersnap;
using test::ScratchDir;
namespace fs = std::filesystem;

const auto Q = test::ShellQuote;
using test::TrueCliCamera;

TEST(CalibrateCameraCli, WritesCameraFileAndNamesPhotosToRetake) {
  ScratchDir dir("calcam");
  fs::create_directories(dir / "photos");
  const CameraIntrinsics cam = TrueCliCamera();
  const sim::PlanarTarget target = sim::MakeCheckerboardTarget(9, 6, 15.0);
  const auto poses = sim::RandomBoardPoses(target, cam, 9, 99, 330.0, 520.0, 40.0, 20.0);
  for (size_t i = 0; i < poses.size(); ++i) {
    sim::BoardPhotoOptions opt;
    opt.seed = static_cast<unsigned>(i) + 1;
    char name[32];
    std::snprintf(name, sizeof(name), "img_%02zu.png", i);
    ASSERT_TRUE(cv::imwrite((dir / "photos" / name).string(), sim::RenderBoardPhoto(target, poses[i], cam, opt)));
  }
  ASSERT_TRUE(cv::imwrite((dir / "photos" / "zz_blank.png").string(),
                          cv::Mat(480, 640, CV_8UC3, cv::Scalar(80, 80, 80))));
  const fs::path out = dir / "camera.yml";
  const auto r = RunLasersnap("calibrate-camera --images " + Q(dir / "photos") +
                              " --board 9x6 --square-mm 15 --output " + Q(out));
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  std::printf("%s", r.out.c_str());
  EXPECT_NE(r.out.find("9 of 10 photos used"), std::string::npos);
  EXPECT_NE(r.out.find("retake (or delete) these photos: zz_blank.png"), std::string::npos);
  EXPECT_NE(r.out.find("coverage:"), std::string::npos);
  const Rig written = ReadRigFile(out);
  EXPECT_EQ(written.camera.image_width, 640);
  EXPECT_EQ(written.camera.image_height, 480);
  EXPECT_LT(std::abs(written.camera.fx() / cam.fx() - 1.0), 0.003);
  EXPECT_LT(std::abs(written.camera.cx() - cam.cx()), 2.0);
  EXPECT_LT(std::abs(written.camera.cy() - cam.cy()), 2.0);
  EXPECT_NE(test::ReadWholeFile(out).find("reprojection_rms_px"), std::string::npos);
}

TEST(CalibrateCameraCli, CharucoBoard) {
  ScratchDir dir("calcam_charuco");
  const CameraIntrinsics cam = TrueCliCamera();
  // The board the user printed, drawn by the same code the detector uses.
  const auto r0 = RunLasersnap("calibrate-camera --help");
  ASSERT_EQ(r0.exit_code, 0);
  EXPECT_NE(r0.out.find("--charuco"), std::string::npos);
  calib::BoardSpec board;
  board.type = calib::BoardType::kCharuco;
  board.cols = 8;
  board.rows = 6;
  board.square_mm = 20.0;
  board.marker_mm = 14.0;
  if (!calib::HaveCharucoSupport()) GTEST_SKIP() << "no aruco module";
  const sim::PlanarTarget target = sim::MakeTextureTarget(calib::DrawCharucoBoard(board, 60), 20.0, 60, 8.0);
  const auto poses = sim::RandomBoardPoses(target, cam, 8, 17, 420.0, 560.0, 40.0, 20.0);
  std::string files;
  for (size_t i = 0; i < poses.size(); ++i) {
    sim::BoardPhotoOptions opt;
    opt.seed = static_cast<unsigned>(i) + 50;
    const fs::path p = dir / ("c" + std::to_string(i) + ".png");
    ASSERT_TRUE(cv::imwrite(p.string(), sim::RenderBoardPhoto(target, poses[i], cam, opt)));
    files += " " + Q(p);
  }
  const fs::path out = dir / "camera.yml";
  const auto r = RunLasersnap("calibrate-camera --images" + files +
                              " --charuco --board 8x6 --square-mm 20 --marker-mm 14 --output " + Q(out));
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  EXPECT_NE(r.out.find("8 of 8 photos used"), std::string::npos) << r.out;
  const Rig written = ReadRigFile(out);
  std::printf("[calib] CLI charuco 8 photos: fx err %.3f %%\n", 100.0 * std::abs(written.camera.fx() / cam.fx() - 1.0));
  EXPECT_LT(std::abs(written.camera.fx() / cam.fx() - 1.0), 0.005);
}

TEST(CalibrateCameraCli, ErrorsLeaveNoFile) {
  ScratchDir dir("calcam_err");
  fs::create_directories(dir / "blank");
  for (int i = 0; i < 4; ++i) {
    cv::imwrite((dir / "blank" / ("b" + std::to_string(i) + ".png")).string(),
                cv::Mat(480, 640, CV_8UC3, cv::Scalar(80, 80, 80)));
  }
  const fs::path out = dir / "camera.yml";
  auto r = RunLasersnap("calibrate-camera --images " + Q(dir / "blank") + " --board 9x6 --square-mm 15 --output " +
                        Q(out));
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_NE(r.err.find("lasersnap: error: the board was found in 0 of 4 photos"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = RunLasersnap("calibrate-camera --images " + Q(dir / "missing") + " --board 9x6 --square-mm 15 --output " +
                   Q(out));
  EXPECT_EQ(r.exit_code, 3) << r.err;
  r = RunLasersnap("calibrate-camera --images " + Q(dir / "blank") + " --board 9by6 --square-mm 15 --output " +
                   Q(out));
  EXPECT_EQ(r.exit_code, 2) << r.err;
  std::ofstream(dir / "blank" / "broken.jpg") << "not a jpeg";
  r = RunLasersnap("calibrate-camera --images " + Q(dir / "blank") + " --board 9x6 --square-mm 15 --output " +
                   Q(out));
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
}  // namespace lasersnap
