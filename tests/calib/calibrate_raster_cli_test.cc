// The calibrate-raster command end to end on files rendered by the virtual
// rig: exit codes, reports, written files, and no output on failure (SPEC section 4).

#include <cstdio>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "../test_util.h"
#include "cli_camera.h"
#include "lasersnap/io/rig_file.h"
#include "lasersnap/sim/calib_targets.h"

namespace lasersnap {
namespace {

using test::RunLasersnap;
using test::ScratchDir;
namespace fs = std::filesystem;

const auto Q = test::ShellQuote;
using test::TrueCliCamera;

Rig PlainRig() {
  Rig rig = MakePrototypeRig();
  rig.camera = TrueCliCamera();
  rig.camera.distortion.assign(5, 0.0);
  return rig;
}

Rig TrueRig() {
  Rig rig = MakePrototypeRig();
  rig.camera = TrueCliCamera();
  return rig;
}

double WorstAngleError(const Rig& a, const Rig& b) {
  double worst = 0.0;
  EXPECT_EQ(a.raster->elevation_angles_deg.size(), b.raster->elevation_angles_deg.size());
  for (size_t i = 0; i < a.raster->elevation_angles_deg.size() && i < b.raster->elevation_angles_deg.size(); ++i) {
    worst = std::max(worst, std::abs(a.raster->elevation_angles_deg[i] - b.raster->elevation_angles_deg[i]));
  }
  return worst;
}

sim::WallPhoto RenderWall(const Rig& rig, double z, unsigned seed) {
  sim::ImagingOptions opt = sim::RealisticImaging();
  opt.seed = seed;
  opt.distortion = rig.camera.distortion;
  return sim::RenderWallPhoto(rig, z, opt);
}

class CalibrateRasterCli : public ::testing::Test {
 protected:
  void SetUp() override {
    Rig camera_only;
    camera_only.camera = TrueCliCamera();
    WriteRigFile(camera_only, dir_ / "camera.yml");
    camera_only.camera.distortion.assign(5, 0.0);
    WriteRigFile(camera_only, dir_ / "camera_plain.yml");
  }
  ScratchDir dir_{"calraster"};
};

TEST_F(CalibrateRasterCli, OneWallWithCameraFile) {
  const Rig truth = TrueRig();
  const sim::WallPhoto photo = RenderWall(truth, 450.0, 3);
  // Saved as a camera would: JPEG (on top of the renderer's own JPEG round trip).
  ASSERT_TRUE(cv::imwrite((dir_ / "wall.jpg").string(), photo.shot.laser_bgr, {cv::IMWRITE_JPEG_QUALITY, 92}));
  const fs::path out = dir_ / "rig.yml";
  const auto r = RunLasersnap("calibrate-raster --image " + Q(dir_ / "wall.jpg") + " --camera " +
                              Q(dir_ / "camera.yml") + " --wall-distance-mm 450 --baseline-mm 105 --num-lines 60 --output " +
                              Q(out));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("60 laser planes"), std::string::npos) << r.out;
  const Rig written = ReadRigFile(out);
  ASSERT_TRUE(written.raster);
  const double worst = WorstAngleError(written, truth);
  std::printf("[calib] CLI one wall (distortion in camera file): worst angle error %.5f deg\n", worst);
  EXPECT_LT(worst, 0.005);
  EXPECT_EQ(written.camera.distortion, truth.camera.distortion);
}

TEST_F(CalibrateRasterCli, TwoWallsFitBaselineAndOffset) {
  Rig truth = TrueRig();
  truth.raster->offset_a_mm = 6.0;
  const sim::WallPhoto near = RenderWall(truth, 420.0, 4), far = RenderWall(truth, 490.0, 5);
  ASSERT_TRUE(cv::imwrite((dir_ / "near.png").string(), near.shot.laser_bgr));
  ASSERT_TRUE(cv::imwrite((dir_ / "far.png").string(), far.shot.laser_bgr));
  const fs::path out = dir_ / "rig.yml";
  const auto r = RunLasersnap("calibrate-raster --image " + Q(dir_ / "near.png") + " " + Q(dir_ / "far.png") +
                              " --camera " + Q(dir_ / "camera.yml") +
                              " --wall-distance-mm 420 490 --baseline-mm 100 --output " + Q(out));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("common axis"), std::string::npos) << r.out;
  const Rig written = ReadRigFile(out);
  std::printf("[calib] CLI two walls: d %.3f a %.3f, worst angle error %.5f deg\n", written.raster->baseline_d_mm,
              written.raster->offset_a_mm, WorstAngleError(written, truth));
  EXPECT_NEAR(written.raster->baseline_d_mm, 105.0, 0.5);
  EXPECT_NEAR(written.raster->offset_a_mm, 6.0, 0.5);
  EXPECT_LT(WorstAngleError(written, truth), 0.01);
}

TEST_F(CalibrateRasterCli, RulerPathWithoutCameraFile) {
  Rig truth = MakePrototypeRig();  // no distortion: the ruler path has no lens model
  sim::ImagingOptions opt = sim::RealisticImaging();
  const sim::WallPhoto photo = sim::RenderWallPhoto(truth, 450.0, opt);
  ASSERT_TRUE(cv::imwrite((dir_ / "wall.png").string(), photo.shot.laser_bgr));
  const size_t k1 = 1, k2 = photo.tick_rows_px.size() - 2;
  char marks[256];
  std::snprintf(marks, sizeof(marks), " --ruler-ticks %.3f,%.3f --tick-spacing-mm %.1f --axis-row %.3f",
                photo.tick_rows_px[k1], photo.tick_rows_px[k2], 10.0 * static_cast<double>(k2 - k1), truth.camera.cy());
  const fs::path out = dir_ / "rig.yml";
  const auto r = RunLasersnap("calibrate-raster --image " + Q(dir_ / "wall.png") +
                              " --wall-distance-mm 450 --baseline-mm 105" + marks + " --output " + Q(out));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("ruler scale"), std::string::npos);
  const Rig written = ReadRigFile(out);
  std::printf("[calib] CLI ruler path: worst angle error %.5f deg, fx %.2f\n", WorstAngleError(written, truth),
              written.camera.fx());
  EXPECT_LT(WorstAngleError(written, truth), 0.005);
  EXPECT_NEAR(written.camera.fx(), truth.camera.fx(), 0.003 * truth.camera.fx());

  // A camera mounted sideways: the photo on disk is rotated; the rig records the rotation.
  cv::Mat sideways;
  cv::rotate(photo.shot.laser_bgr, sideways, cv::ROTATE_90_COUNTERCLOCKWISE);
  ASSERT_TRUE(cv::imwrite((dir_ / "sideways.png").string(), sideways));
  const auto r2 = RunLasersnap("calibrate-raster --image " + Q(dir_ / "sideways.png") +
                               " --image-rotation-cw-deg 90 --wall-distance-mm 450 --baseline-mm 105" + marks +
                               " --output " + Q(out));
  ASSERT_EQ(r2.exit_code, 0) << r2.err;
  const Rig rotated = ReadRigFile(out);
  EXPECT_EQ(rotated.image_rotation_cw_deg, 90);
  EXPECT_EQ(rotated.camera.image_width, 640);
  EXPECT_LT(WorstAngleError(rotated, truth), 0.005);
}

TEST_F(CalibrateRasterCli, ErrorsExitThreeOrFourAndWriteNothing) {
  const fs::path out = dir_ / "rig.yml";
  // An existing output must survive a failed run untouched.
  std::ofstream(out) << "old contents\n";
  // Rendered without distortion (three times faster), with the matching camera file.
  const std::string base = " --camera " + Q(dir_ / "camera_plain.yml") + " --baseline-mm 105 --output " + Q(out);

  Rig missing = PlainRig();
  missing.raster->elevation_angles_deg.erase(missing.raster->elevation_angles_deg.begin() + 30);
  ASSERT_TRUE(cv::imwrite((dir_ / "missing.png").string(), RenderWall(missing, 450.0, 8).shot.laser_bgr));
  auto r = RunLasersnap("calibrate-raster --image " + Q(dir_ / "missing.png") + " --wall-distance-mm 450" + base);
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_NE(r.err.find("a laser line is missing between lines 29 and 30"), std::string::npos) << r.err;

  Rig few = PlainRig();
  few.raster->elevation_angles_deg = {few.raster->elevation_angles_deg[20], few.raster->elevation_angles_deg[21]};
  ASSERT_TRUE(cv::imwrite((dir_ / "few.png").string(), RenderWall(few, 450.0, 9).shot.laser_bgr));
  r = RunLasersnap("calibrate-raster --image " + Q(dir_ / "few.png") + " --wall-distance-mm 450" + base);
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_NE(r.err.find("found 2 laser line(s)"), std::string::npos) << r.err;

  cv::Mat big(600, 800, CV_8UC3, cv::Scalar(20, 20, 20));
  ASSERT_TRUE(cv::imwrite((dir_ / "big.png").string(), big));
  r = RunLasersnap("calibrate-raster --image " + Q(dir_ / "big.png") + " --wall-distance-mm 450" + base);
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("800x600"), std::string::npos) << r.err;
  // Progress lines may precede it; the error itself is one line.
  EXPECT_NE(r.err.find("lasersnap: error: --image "), std::string::npos) << r.err;

  r = RunLasersnap("calibrate-raster --image " + Q(dir_ / "nonexistent.png") + " --wall-distance-mm 450" + base);
  EXPECT_EQ(r.exit_code, 3) << r.err;

  // Expected-count mismatch: the photo with one line missing has no gap at the top or bottom
  // when the top-most line is cut instead.
  Rig cut = PlainRig();
  cut.raster->elevation_angles_deg.erase(cut.raster->elevation_angles_deg.begin());
  ASSERT_TRUE(cv::imwrite((dir_ / "wall.png").string(), RenderWall(cut, 450.0, 10).shot.laser_bgr));
  r = RunLasersnap("calibrate-raster --image " + Q(dir_ / "wall.png") + " --wall-distance-mm 450 --num-lines 60" + base);
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_NE(r.err.find("found 59 laser lines but --num-lines says 60"), std::string::npos) << r.err;

  // Usage errors.
  r = RunLasersnap("calibrate-raster --image " + Q(dir_ / "wall.png") + " --wall-distance-mm 450 500" + base);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  r = RunLasersnap("calibrate-raster --image " + Q(dir_ / "wall.png") +
                   " --wall-distance-mm 450 --baseline-mm 105 --output " + Q(out));
  EXPECT_EQ(r.exit_code, 2) << r.err;  // no camera file and no ruler marks

  EXPECT_EQ(test::ReadWholeFile(out), "old contents\n");
  int others = 0;
  for (const auto& e : fs::directory_iterator(dir_.path())) {
    const std::string name = e.path().filename().string();
    if (name.find("rig.yml") != std::string::npos && name != "rig.yml") ++others;
  }
  EXPECT_EQ(others, 0) << "temporary files left behind";
}

}  // namespace
}  // namespace lasersnap
