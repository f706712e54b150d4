// `lasersnap simulate` end to end: files, formats, ground truth, errors, no partial outputs.
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "lasersnap/io/rig_file.h"
#include "lasersnap/sim/raster_render.h"
#include "../test_util.h"

namespace lasersnap::sim {
namespace {
namespace fs = std::filesystem;
using test::RunLasersnap;
using test::ScratchDir;

// Command lines built by appending (GCC 12 at -O3 flags "'" + std::string with a false
// -Wrestrict positive).
const auto Quote = test::ShellQuote;
std::string Join(std::initializer_list<std::string> parts) {
  std::string s;
  for (const std::string& part : parts) s.append(part);
  return s;
}

// A small rig (quarter size) keeps the runs fast.
fs::path WriteSmallRig(const ScratchDir& dir) {
  Rig rig = MakePrototypeRig();
  rig.camera.image_width = 160;
  rig.camera.image_height = 120;
  rig.camera.camera_matrix =
      cv::Matx33d(rig.camera.fx() / 4, 0, 79.5, 0, rig.camera.fy() / 4, 59.5, 0, 0, 1);
  const fs::path path = dir / "rig.yml";
  WriteRigFile(rig, path);
  return path;
}

TEST(SimulateCli, ListAndHelp) {
  const auto list = RunLasersnap("simulate --list-scenes");
  EXPECT_EQ(list.exit_code, 0) << list.err;
  for (const std::string& name : SceneNames()) EXPECT_NE(list.out.find(name), std::string::npos);
  const auto help = RunLasersnap("simulate --help");
  EXPECT_EQ(help.exit_code, 0);
  for (const char* opt : {"--scene", "--rig", "--output-dir", "--imaging", "--seed", "--jpeg-quality",
                          "--distortion", "--format", "--no-ground-truth", "--list-scenes", "--backdrop-albedo"}) {
    EXPECT_NE(help.out.find(opt), std::string::npos) << opt;
  }
}

TEST(SimulateCli, WritesPairRigAndGroundTruth) {
  ScratchDir dir("simulate_cli");
  const fs::path rig = WriteSmallRig(dir);
  const fs::path out = dir / "head";
  const auto r = RunLasersnap(Join({"simulate --scene head --rig ", Quote(rig), " --output-dir ", Quote(out),
                                    " --imaging clean --seed 3"}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("scene: head"), std::string::npos);
  EXPECT_FALSE(r.err.empty());  // progress on stderr
  const cv::Mat laser = cv::imread((out / "laser.png").string(), cv::IMREAD_COLOR);
  const cv::Mat texture = cv::imread((out / "texture.png").string(), cv::IMREAD_COLOR);
  ASSERT_EQ(laser.size(), cv::Size(160, 120));
  ASSERT_EQ(texture.size(), cv::Size(160, 120));
  const cv::Mat depth = cv::imread((out / "depth_mm.tiff").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(depth.type(), CV_32F);
  const cv::Mat ids = cv::imread((out / "line_id.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(ids.type(), CV_16U);
  const cv::Mat mask = cv::imread((out / "object_mask.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(mask.type(), CV_8U);
  // The files hold what the library renders for the same settings.
  const Rig read_back = ReadRigFile(out / "rig.yml");
  ImagingOptions o = CleanImaging();
  o.seed = 3;
  const RasterShot shot = RenderRasterShot(*MakeScene("head"), ReadRigFile(rig), o);
  EXPECT_EQ(cv::norm(laser, shot.laser_bgr, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(depth, shot.depth_mm, cv::NORM_INF), 0.0);
  cv::Mat ids_expected;
  shot.line_id.convertTo(ids_expected, CV_16U, 1.0, 1.0);
  EXPECT_EQ(cv::norm(ids, ids_expected, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(mask, shot.object_mask, cv::NORM_INF), 0.0);
  EXPECT_EQ(read_back.raster->elevation_angles_deg, shot.rig.raster->elevation_angles_deg);
}

TEST(SimulateCli, JpegWithoutGroundTruthAndDistortion) {
  ScratchDir dir("simulate_cli_jpg");
  const fs::path rig = WriteSmallRig(dir);
  const fs::path out = dir / "pair";
  const auto r = RunLasersnap(Join({"simulate --scene sphere --rig ", Quote(rig), " --output-dir ", Quote(out),
                                    " --format jpg --jpeg-quality 92 --no-ground-truth",
                                    " --distortion -0.2,0.1,0,0,0"}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(out / "laser.jpg"));
  EXPECT_TRUE(fs::exists(out / "texture.jpg"));
  EXPECT_FALSE(fs::exists(out / "depth_mm.tiff"));
  EXPECT_FALSE(fs::exists(out / "line_id.png"));
  const Rig written = ReadRigFile(out / "rig.yml");
  ASSERT_GE(written.camera.distortion.size(), 2u);
  EXPECT_DOUBLE_EQ(written.camera.distortion[0], -0.2);
  EXPECT_DOUBLE_EQ(written.camera.distortion[1], 0.1);
}

TEST(SimulateCli, ALitBackdropShowsTheLinesAroundTheObject) {
  // The sphere in front of a room's grey wall instead of black velvet: the raster's lines on
  // the wall, off the object, are in the photo and in the ground truth's line ids.
  ScratchDir dir("simulate_cli_wall");
  const fs::path rig = WriteSmallRig(dir);
  size_t lit_off_object[2] = {0, 0};
  int k = 0;
  for (const char* albedo : {"0.015", "0.3"}) {
    const fs::path out = dir / (std::string("wall_") + albedo);
    const auto r = RunLasersnap(Join({"simulate --scene sphere --imaging clean --rig ", Quote(rig), " --output-dir ",
                                      Quote(out), " --backdrop-albedo ", albedo}));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const cv::Mat laser = cv::imread((out / "laser.png").string(), cv::IMREAD_COLOR);
    const cv::Mat mask = cv::imread((out / "object_mask.png").string(), cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(laser.empty());
    cv::Mat near_object;  // pixels within 3 px of the object (edge pixels partly on it)
    cv::dilate(mask, near_object, cv::Mat::ones(7, 7, CV_8U));
    for (int v = 0; v < laser.rows; ++v) {
      for (int u = 0; u < laser.cols; ++u) {
        lit_off_object[k] += !near_object.at<uchar>(v, u) && laser.at<cv::Vec3b>(v, u)[2] > 20;
      }
    }
    ++k;
  }
  EXPECT_EQ(lit_off_object[0], 0u);     // black velvet: no line off the object
  EXPECT_GT(lit_off_object[1], 200u);  // the wall's lines
  for (const char* bad : {"-0.1", "1.5", "grey"}) {
    const auto r = RunLasersnap(Join({"simulate --scene sphere --rig ", Quote(rig), " --output-dir ",
                                      Quote(dir / "bad"), " --backdrop-albedo ", bad}));
    EXPECT_EQ(r.exit_code, 2) << bad;
    EXPECT_NE(r.err.find("--backdrop-albedo"), std::string::npos) << r.err;
  }
  EXPECT_FALSE(fs::exists(dir / "bad"));
}

TEST(SimulateCli, ErrorsAreOneLineAndLeaveNothing) {
  ScratchDir dir("simulate_cli_err");
  const fs::path rig = WriteSmallRig(dir);
  const fs::path out = dir / "out";
  auto r = RunLasersnap(Join({"simulate --scene teapot --rig ", Quote(rig), " --output-dir ", Quote(out)}));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err.rfind("lasersnap: error:", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("teapot"), std::string::npos);
  r = RunLasersnap(Join({"simulate --scene head --rig ", Quote(dir / "missing.yml"), " --output-dir ", Quote(out)}));
  EXPECT_EQ(r.exit_code, 3) << r.err;
  r = RunLasersnap(Join({"simulate --scene head --rig ", Quote(rig), " --output-dir ", Quote(out), " --distortion 1,2"}));
  EXPECT_EQ(r.exit_code, 2);
  r = RunLasersnap(Join({"simulate --scene head --rig ", Quote(rig)}));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--output-dir"), std::string::npos);
  EXPECT_FALSE(fs::exists(out / "laser.png"));
}

}  // namespace
}  // namespace lasersnap::sim
