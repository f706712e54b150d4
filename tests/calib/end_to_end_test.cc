// End to end (issue 4): simulate the wall, calibrate the elevation angles, simulate an object,
// reconstruct it with the calibrated rig and with the true rig, and compare both with the
// analytic ground truth. The calibrated rig must be as good as the true one.
#include <cstdio>

#include <gtest/gtest.h>

#include "lasersnap/calib/raster_calibration.h"
#include "lasersnap/core/reconstruction.h"
#include "lasersnap/sim/calib_targets.h"
#include "lasersnap/sim/evaluate.h"
#include "lasersnap/sim/raster_render.h"
#include "lasersnap/sim/scene.h"

namespace lasersnap {
namespace {

std::vector<cv::Vec3f> Points(const std::vector<Sample3D>& samples) {
  std::vector<cv::Vec3f> pts;
  for (const Sample3D& s : samples) pts.push_back(s.point_in_cam_mm);
  return pts;
}

TEST(CalibEndToEnd, CalibratedRigReconstructsLikeTheTrueRig) {
  Rig truth = MakePrototypeRig();
  truth.camera.camera_matrix = cv::Matx33d(1061.0, 0, 321.7, 0, 1059.0, 238.4, 0, 0, 1);
  truth.camera.distortion = {-0.09, 0.12, 0.0006, -0.0004, 0.0};
  sim::ImagingOptions imaging = sim::RealisticImaging();
  imaging.distortion = truth.camera.distortion;

  // 1. The wall photo and the calibration (the camera file holds the true intrinsics).
  imaging.seed = 41;
  const sim::WallPhoto wall = sim::RenderWallPhoto(truth, 450.0, imaging);
  const calib::WallLines lines = calib::FindWallLines(wall.shot.laser_bgr, wall.shot.rig.camera);
  const calib::RasterCalibration cal =
      calib::AnglesFromWall(lines, 450.0, truth.raster->baseline_d_mm, truth.raster->offset_a_mm);
  Rig calibrated = truth;
  calibrated.raster = cal.raster;
  ASSERT_EQ(calibrated.raster->elevation_angles_deg.size(), truth.raster->elevation_angles_deg.size());
  double worst_angle = 0.0;
  for (size_t i = 0; i < cal.raster.elevation_angles_deg.size(); ++i) {
    worst_angle = std::max(worst_angle, std::abs(cal.raster.elevation_angles_deg[i] - truth.raster->elevation_angles_deg[i]));
  }

  // 2. An object photographed by the true rig, reconstructed with both rigs.
  const std::unique_ptr<sim::Scene> scene = sim::MakeScene("sphere");
  imaging.seed = 42;
  const sim::RasterShot shot = sim::RenderRasterShot(*scene, truth, imaging);
  ReconstructionOptions options;
  const ReconstructionResult with_true = Reconstruct(shot.laser_bgr, shot.texture_bgr, truth, options);
  const ReconstructionResult with_cal = Reconstruct(shot.laser_bgr, shot.texture_bgr, calibrated, options);
  ASSERT_GT(with_true.samples.size(), 1000u);
  ASSERT_EQ(with_true.samples.size(), with_cal.samples.size());

  const sim::PointErrorStats err_true = sim::EvaluatePointsAgainstScene(Points(with_true.samples), *scene);
  const sim::PointErrorStats err_cal = sim::EvaluatePointsAgainstScene(Points(with_cal.samples), *scene);
  // Same pixels, same labels: the depth of each sample differs only through the angles.
  double max_dz = 0.0, sum_dz2 = 0.0;
  for (size_t i = 0; i < with_true.samples.size(); ++i) {
    ASSERT_EQ(with_true.samples[i].line_id, with_cal.samples[i].line_id);
    const double dz = std::abs(with_true.samples[i].point_in_cam_mm[2] - with_cal.samples[i].point_in_cam_mm[2]);
    max_dz = std::max(max_dz, dz);
    sum_dz2 += dz * dz;
  }
  const double rms_dz = std::sqrt(sum_dz2 / static_cast<double>(with_true.samples.size()));
  std::printf("[calib] end to end: worst calibrated angle error %.5f deg; sphere samples %zu; error vs truth: "
              "true rig RMS %.3f mm (median %.3f), calibrated rig RMS %.3f mm (median %.3f); depth change from "
              "calibration RMS %.3f mm, max %.3f mm\n",
              worst_angle, with_true.samples.size(), err_true.rms_mm, err_true.median_mm, err_cal.rms_mm,
              err_cal.median_mm, rms_dz, max_dz);
  EXPECT_LT(worst_angle, 0.005);
  EXPECT_LT(max_dz, 0.2);  // the "depth error under 0.2 mm at 45 cm"
  EXPECT_LT(err_cal.rms_mm, err_true.rms_mm * 1.05 + 0.02);
  EXPECT_LT(err_cal.median_mm, err_true.median_mm + 0.05);
}

}  // namespace
}  // namespace lasersnap
