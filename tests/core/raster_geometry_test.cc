// Eq. (1)-(3) against the plane model of SPEC section 2, and the prototype rig of issue 2.
#include <cmath>

#include <gtest/gtest.h>

#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"
#include "lasersnap/core/rig.h"

namespace lasersnap {
namespace {

constexpr double kDeg = CV_PI / 180.0;

TEST(RasterGeometry, Eq1PointLiesOnItsPlane) {
  for (double a : {0.0, 12.5, -7.0}) {
    for (double theta_deg : {22.0, 10.0, 3.5, -4.0}) {
      const LaserPlane plane = RasterPlane(theta_deg * kDeg, 105.0, a);
      for (double yn : {-0.2, -0.05, 0.0, 0.1, 0.2}) {
        const cv::Vec3d p = RasterPointInCam({0.13, yn}, theta_deg * kDeg, 105.0, a);
        if (!(p[2] > 0)) continue;
        EXPECT_NEAR(plane.SignedDistanceMm(p), 0.0, 1e-9) << theta_deg << " " << yn;
        // SPEC section 2: tan(theta) = (d - Y) / (Z + a).
        EXPECT_NEAR(std::tan(theta_deg * kDeg), (105.0 - p[1]) / (p[2] + a), 1e-12);
        EXPECT_NEAR(ElevationOfPointRad(p, 105.0, a), theta_deg * kDeg, 1e-12);
        EXPECT_NEAR(p[0], 0.13 * p[2], 1e-9);
        EXPECT_NEAR(p[1], yn * p[2], 1e-9);
      }
    }
  }
}

TEST(RasterGeometry, PaperFormWithHOverF) {
  // Z = (a tan(theta) - d) / (h/f - tan(theta)) with h/f = -(v - cy)/fy.
  const double theta = 15 * kDeg, d = 105, a = 20, fy = 1060, cy = 239.5, v = 100;
  const double hf = -(v - cy) / fy;
  const double expected = (a * std::tan(theta) - d) / (hf - std::tan(theta));
  EXPECT_NEAR(RasterDepthMm((v - cy) / fy, theta, d, a), expected, 1e-9);
  EXPECT_GT(expected, 0.0);
}

TEST(RasterGeometry, WallRowInvertsDepth) {
  for (double z : {350.0, 450.0, 550.0}) {
    const double yn = RasterRowOnWallNormalized(12 * kDeg, z, 105, 5);
    EXPECT_NEAR(RasterDepthMm(yn, 12 * kDeg, 105, 5), z, 1e-9);
  }
}

TEST(RasterGeometry, ProjectUndistortRoundTripWithDistortion) {
  CameraIntrinsics cam;
  cam.image_width = 640;
  cam.image_height = 480;
  cam.camera_matrix = cv::Matx33d(1000, 0, 320, 0, 1010, 240, 0, 0, 1);
  cam.distortion = {-0.12, 0.05, 0.001, -0.0005, 0.0};
  std::vector<cv::Point3d> pts;
  for (double x = -120; x <= 120; x += 40)
    for (double y = -90; y <= 90; y += 30) pts.emplace_back(x, y, 450);
  const auto px = ProjectToPixels(pts, cam);
  const auto n = UndistortToNormalized(px, cam);
  for (size_t i = 0; i < pts.size(); ++i) {
    EXPECT_NEAR(n[i].x, pts[i].x / pts[i].z, 1e-7);
    EXPECT_NEAR(n[i].y, pts[i].y / pts[i].z, 1e-7);
  }
}

TEST(PrototypeRig, MatchesThePaperPrototype) {
  const Rig rig = MakePrototypeRig();
  EXPECT_EQ(rig.camera.image_width, 640);
  EXPECT_EQ(rig.camera.image_height, 480);
  EXPECT_NEAR(2 * std::atan(320.0 / rig.camera.fx()) / kDeg, 33.6, 1e-9);
  ASSERT_TRUE(rig.raster);
  EXPECT_DOUBLE_EQ(rig.raster->baseline_d_mm, 105.0);
  ASSERT_EQ(rig.raster->elevation_angles_deg.size(), 60u);
  EXPECT_NO_THROW(ValidateRig(rig, "prototype"));
  // Working volume: the top line is in the image at 55 cm, the bottom line at 35 cm, and all
  // lines at 40-50 cm.
  const auto& th = rig.raster->elevation_angles_deg;
  auto row = [&](double theta_deg, double z) {
    return rig.camera.cy() + rig.camera.fy() * RasterRowOnWallNormalized(theta_deg * kDeg, z, 105, 0);
  };
  EXPECT_GE(row(th.front(), 550), 0.0);
  EXPECT_LE(row(th.back(), 350), 479.0);
  for (double z : {400.0, 450.0, 500.0}) {
    EXPECT_GE(row(th.front(), z), 0.0);
    EXPECT_LE(row(th.back(), z), 479.0);
  }
}

TEST(RigValidation, RefusesUnsortedAnglesAndBadFocal) {
  Rig rig = MakePrototypeRig();
  std::swap(rig.raster->elevation_angles_deg[3], rig.raster->elevation_angles_deg[4]);
  try {
    ValidateRig(rig, "r.yml");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("elevation_angles_deg"), std::string::npos);
  }
  rig = MakePrototypeRig();
  rig.camera.camera_matrix(0, 0) = -5;
  EXPECT_THROW(ValidateRig(rig, "r.yml"), Error);
}

TEST(PrepareImage, RotatesAndRefusesSizeMismatch) {
  Rig rig = MakePrototypeRig();
  cv::Mat landscape(480, 640, CV_8UC3, cv::Scalar(1, 2, 3));
  EXPECT_EQ(PrepareImageForRig(landscape, rig, "x").size(), cv::Size(640, 480));
  cv::Mat wrong(400, 640, CV_8UC3);
  try {
    PrepareImageForRig(wrong, rig, "--laser a.png");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("--laser a.png"), std::string::npos);
  }
  EXPECT_EQ(PrepareImageForRig(wrong, rig, "x", true).size(), cv::Size(640, 480));
  // FabScanPi style: a portrait rig and landscape photos rotated 90 degrees clockwise.
  rig.camera.image_width = 480;
  rig.camera.image_height = 640;
  rig.image_rotation_cw_deg = 90;
  cv::Mat marked = cv::Mat::zeros(480, 640, CV_8UC3);
  marked.at<cv::Vec3b>(0, 0) = cv::Vec3b(255, 255, 255);  // top-left goes to top-right
  const cv::Mat r = PrepareImageForRig(marked, rig, "x");
  EXPECT_EQ(r.size(), cv::Size(480, 640));
  EXPECT_EQ(r.at<cv::Vec3b>(0, 479)[0], 255);
}

}  // namespace
}  // namespace lasersnap
