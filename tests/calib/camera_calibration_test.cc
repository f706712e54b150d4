// Camera intrinsics against the virtual rig (issue 4): simulated board photos at random poses with
// blur, noise and mild distortion; the calibration must recover the known camera.
#include <chrono>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "lasersnap/calib/camera_calibration.h"
#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"
#include "lasersnap/sim/calib_targets.h"

namespace lasersnap {
namespace {

// The prototype camera (640x480, fx 1060) with an off-centre principal point and mild
// distortion (about 2.5 px at the image corners).
CameraIntrinsics TrueCamera() {
  CameraIntrinsics cam;
  cam.image_width = 640;
  cam.image_height = 480;
  cam.camera_matrix = cv::Matx33d(1062.0, 0, 323.4, 0, 1058.5, 236.2, 0, 0, 1);
  cam.distortion = {-0.09, 0.12, 0.0006, -0.0004, 0.0};
  return cam;
}

std::vector<calib::BoardDetection> RenderAndDetect(const sim::PlanarTarget& target,
                                                   const calib::BoardSpec& board, int n, unsigned seed,
                                                   std::vector<cv::Mat>* photos = nullptr) {
  const CameraIntrinsics cam = TrueCamera();
  const std::vector<sim::BoardPose> poses =
      sim::RandomBoardPoses(target, cam, n, seed, 330.0, 520.0, 40.0, 20.0);
  std::vector<calib::BoardDetection> detections;
  for (int i = 0; i < n; ++i) {
    sim::BoardPhotoOptions opt;
    opt.seed = seed * 100 + static_cast<unsigned>(i);
    const cv::Mat photo = sim::RenderBoardPhoto(target, poses[static_cast<size_t>(i)], cam, opt);
    if (photos) photos->push_back(photo);
    detections.push_back(calib::DetectBoard(photo, board, {}, "board_" + std::to_string(i) + ".png"));
  }
  return detections;
}

calib::BoardSpec Checkerboard() {
  calib::BoardSpec board;
  board.cols = 9;
  board.rows = 6;
  board.square_mm = 15.0;
  return board;
}

// The 15 simulated checkerboard photos, rendered once for all tests of this file (keeps the
// executable fast).
const std::vector<calib::BoardDetection>& FifteenCheckerboards() {
  static const std::vector<calib::BoardDetection> detections =
      RenderAndDetect(sim::MakeCheckerboardTarget(9, 6, 15.0), Checkerboard(), 15, 7);
  return detections;
}

TEST(CameraCalibration, CheckerboardFifteenPosesRecoversIntrinsics) {
  const auto t0 = std::chrono::steady_clock::now();
  const calib::BoardSpec board = Checkerboard();
  const std::vector<calib::BoardDetection>& detections = FifteenCheckerboards();
  int found = 0;
  for (const auto& d : detections) found += d.found;
  EXPECT_EQ(found, 15);
  const calib::CameraCalibration cal = calib::CalibrateCameraFromDetections(detections, board);
  const CameraIntrinsics truth = TrueCamera();
  const double fx_err = std::abs(cal.camera.fx() / truth.fx() - 1.0) * 100.0;
  const double fy_err = std::abs(cal.camera.fy() / truth.fy() - 1.0) * 100.0;
  const double cx_err = std::abs(cal.camera.cx() - truth.cx());
  const double cy_err = std::abs(cal.camera.cy() - truth.cy());
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("[calib] checkerboard 15 poses: fx err %.3f %%, fy err %.3f %%, cx err %.2f px, cy err %.2f px, "
              "RMS %.3f px, used %d, k1 %.4f (true %.4f), k2 %.4f (true %.4f), %.1f s\n",
              fx_err, fy_err, cx_err, cy_err, cal.rms_px, cal.num_images_used, cal.camera.distortion[0],
              truth.distortion[0], cal.camera.distortion[1], truth.distortion[1], secs);
  EXPECT_LT(fx_err, 0.3);
  EXPECT_LT(fy_err, 0.3);
  EXPECT_LT(cx_err, 2.0);
  EXPECT_LT(cy_err, 2.0);
  EXPECT_LT(cal.rms_px, 0.3);
  EXPECT_GE(cal.num_images_used, 14);
  EXPECT_EQ(cal.camera.image_width, 640);
  EXPECT_EQ(cal.camera.image_height, 480);

  // The distortion model must reproduce the true lens: compare where both put image points
  // over the whole image (a stricter check than the coefficients, which trade off).
  std::vector<cv::Point3d> rays;
  for (double y = -0.2; y <= 0.2; y += 0.05) {
    for (double x = -0.28; x <= 0.28; x += 0.07) rays.emplace_back(x, y, 1.0);
  }
  CameraIntrinsics fitted_with_true_k = cal.camera;
  fitted_with_true_k.camera_matrix = truth.camera_matrix;
  const std::vector<cv::Point2d> a = ProjectToPixels(rays, truth);
  const std::vector<cv::Point2d> b = ProjectToPixels(rays, fitted_with_true_k);
  double worst = 0.0;
  for (size_t i = 0; i < a.size(); ++i) worst = std::max(worst, cv::norm(a[i] - b[i]));
  std::printf("[calib] distortion model: worst difference %.3f px over the image\n", worst);
  EXPECT_LT(worst, 0.5);

  const std::string report = calib::FormatCameraCalibrationReport(cal);
  EXPECT_NE(report.find("RMS reprojection error"), std::string::npos);
  EXPECT_NE(report.find("coverage"), std::string::npos);
  std::printf("[calib] coverage: %.0f %% of the 8x6 grid, hull %.0f %% of the image\n",
              cal.coverage.covered_percent, cal.coverage.hull_percent);
  EXPECT_GE(cal.coverage.covered_percent, 40.0);
  EXPECT_GT(cal.coverage.hull_percent, 30.0);
  for (const auto& img : cal.images) {
    EXPECT_EQ(img.reprojected_px.size(), img.corners_px.size());
  }
  EXPECT_LT(secs, 30.0);
}

TEST(CameraCalibration, RejectsBadPhotosAndNamesThem) {
  const calib::BoardSpec board = Checkerboard();
  std::vector<calib::BoardDetection> detections(FifteenCheckerboards().begin(), FifteenCheckerboards().begin() + 10);
  // A photo without the board.
  cv::Mat blank(480, 640, CV_8UC3, cv::Scalar(90, 90, 90));
  detections.push_back(calib::DetectBoard(blank, board, {}, "blank.png"));
  EXPECT_FALSE(detections.back().found);
  // A photo whose corners are off by about 1.5 px (the board moved during the exposure).
  ASSERT_TRUE(detections[3].found);
  std::mt19937 rng(5);
  std::normal_distribution<float> jitter(0.f, 1.5f);
  for (cv::Point2f& p : detections[3].corners_px) p += cv::Point2f(jitter(rng), jitter(rng));
  const calib::CameraCalibration cal = calib::CalibrateCameraFromDetections(detections, board);
  EXPECT_EQ(cal.num_images_used, 9);
  EXPECT_FALSE(cal.images[3].used);
  EXPECT_NE(cal.images[3].status.find("rejected"), std::string::npos) << cal.images[3].status;
  EXPECT_FALSE(cal.images.back().used);
  EXPECT_NE(cal.images.back().status.find("not found"), std::string::npos);
  EXPECT_GE(cal.num_iterations, 2);
  EXPECT_LT(cal.rms_px, 0.3);
  const std::string report = calib::FormatCameraCalibrationReport(cal);
  EXPECT_NE(report.find("retake (or delete) these photos: board_3.png blank.png"), std::string::npos) << report;
}

TEST(CameraCalibration, TooFewBoardsIsNothingToCalibrate) {
  calib::BoardSpec board;
  cv::Mat blank(480, 640, CV_8UC3, cv::Scalar(90, 90, 90));
  std::vector<calib::BoardDetection> detections;
  for (int i = 0; i < 4; ++i) detections.push_back(calib::DetectBoard(blank, board, {}, "b"));
  try {
    calib::CalibrateCameraFromDetections(detections, board);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kNothingToReconstruct);
  }
}

TEST(CameraCalibration, CoverageNamesEmptyRegions) {
  std::vector<std::vector<cv::Point2f>> corners(1);
  for (int y = 0; y < 480; y += 20) {
    for (int x = 0; x < 300; x += 20) corners[0].emplace_back(static_cast<float>(x), static_cast<float>(y));
  }
  const calib::CoverageReport cov = calib::ComputeCoverage(corners, {640, 480}, 8, 6);
  EXPECT_NEAR(cov.covered_percent, 50.0, 1e-9);  // 4 of 8 columns
  EXPECT_NEAR(cov.hull_percent, 280.0 * 460.0 / (640.0 * 480.0) * 100.0, 1e-6);
  const std::vector<std::string> expected = {"top-right", "right", "bottom-right"};
  EXPECT_EQ(cov.empty_regions, expected);
}

TEST(CameraCalibration, CharucoBoardWithPartialViews) {
  if (!calib::HaveCharucoSupport()) GTEST_SKIP() << "no aruco module";
  calib::BoardSpec board;
  board.type = calib::BoardType::kCharuco;
  board.cols = 8;
  board.rows = 6;
  board.square_mm = 20.0;
  board.marker_mm = 14.0;
  const cv::Mat image = calib::DrawCharucoBoard(board, 60);
  ASSERT_EQ(image.cols, 480);
  const sim::PlanarTarget target = sim::MakeTextureTarget(image, 20.0, 60, 8.0);
  // Poses close enough that the board sometimes leaves the image: ChArUco survives that.
  const CameraIntrinsics cam = TrueCamera();
  std::vector<sim::BoardPose> poses = sim::RandomBoardPoses(target, cam, 10, 3, 420.0, 560.0, 40.0, 20.0);
  std::vector<calib::BoardDetection> detections;
  int partial = 0;
  for (size_t i = 0; i < poses.size(); ++i) {
    if (i % 3 == 0) {
      // Push the board sideways so part of it is outside the photo.
      poses[i].board_origin_in_cam_mm[0] += (i % 2 == 0 ? 1.0 : -1.0) * 90.0;
    }
    sim::BoardPhotoOptions opt;
    opt.seed = 300 + static_cast<unsigned>(i);
    const cv::Mat photo = sim::RenderBoardPhoto(target, poses[i], cam, opt);
    detections.push_back(calib::DetectBoard(photo, board, {}, "charuco_" + std::to_string(i)));
    if (detections.back().found && static_cast<int>(detections.back().corners_px.size()) < board.NumCorners()) ++partial;
  }
  const calib::CameraCalibration cal = calib::CalibrateCameraFromDetections(detections, board);
  const double fx_err = std::abs(cal.camera.fx() / cam.fx() - 1.0) * 100.0;
  std::printf("[calib] charuco 10 poses (%d partial): fx err %.3f %%, cx err %.2f, cy err %.2f px, RMS %.3f px, "
              "used %d\n",
              partial, fx_err, std::abs(cal.camera.cx() - cam.cx()), std::abs(cal.camera.cy() - cam.cy()),
              cal.rms_px, cal.num_images_used);
  EXPECT_GE(partial, 2);
  EXPECT_GE(cal.num_images_used, 9);
  EXPECT_LT(fx_err, 0.5);
  EXPECT_LT(std::abs(cal.camera.cx() - cam.cx()), 3.0);
  EXPECT_LT(std::abs(cal.camera.cy() - cam.cy()), 3.0);
  EXPECT_LT(cal.rms_px, 0.3);
}

TEST(CameraCalibration, ParseBoardSize) {
  EXPECT_EQ(calib::ParseBoardSize("9x6", "--board"), cv::Size(9, 6));
  EXPECT_EQ(calib::ParseBoardSize("11X8", "--board"), cv::Size(11, 8));
  EXPECT_THROW(calib::ParseBoardSize("9x", "--board"), Error);
  EXPECT_THROW(calib::ParseBoardSize("nine", "--board"), Error);
  EXPECT_THROW(calib::ParseBoardSize("9x6x2", "--board"), Error);
}

}  // namespace
}  // namespace lasersnap
