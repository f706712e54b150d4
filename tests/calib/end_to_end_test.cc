// End to end (issue 4): simulate the wall, calibrate the elevation angles, simulate an object,
// reconstruct it with the calibrated rig and with the true rig, and compare both with the
// analytic ground truth. The calibrated rig must be as good as the true one.

#include <cstdio>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "../test_util.h"

#include "lasersnap/calib/raster_calibration.h"
#include "lasersnap/core/reconstruction.h"
#include "lasersnap/io/mesh_io.h"
#include "lasersnap/io/rig_file.h"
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

// The same chain through the command line and files: calibrate-raster writes the rig file that
// drives lasersnap reconstruct; its mesh is as accurate as the one from the true rig file.
TEST(CalibEndToEnd, CommandLineChain) {
  namespace fs = std::filesystem;
  test::ScratchDir dir("calib_e2e");
  auto q = [](const fs::path& p) {
    std::string s(1, '\'');
    s.append(p.string());
    s.push_back('\'');
    return s;
  };
  Rig truth = MakePrototypeRig();
  truth.camera.distortion = {-0.09, 0.12, 0.0006, -0.0004, 0.0};
  sim::ImagingOptions imaging = sim::RealisticImaging();
  imaging.distortion = truth.camera.distortion;
  imaging.seed = 51;
  Rig camera_only;
  camera_only.camera = truth.camera;
  WriteRigFile(camera_only, dir / "camera.yml");
  WriteRigFile(truth, dir / "true_rig.yml");
  ASSERT_TRUE(cv::imwrite((dir / "wall.png").string(), sim::RenderWallPhoto(truth, 460.0, imaging).shot.laser_bgr));
  auto r = test::RunLasersnap("calibrate-raster --image " + q(dir / "wall.png") + " --camera " + q(dir / "camera.yml") +
                              " --wall-distance-mm 460 --baseline-mm 105 --output " + q(dir / "rig.yml"));
  ASSERT_EQ(r.exit_code, 0) << r.err;

  const std::unique_ptr<sim::Scene> scene = sim::MakeScene("sphere");
  imaging.seed = 52;
  const sim::RasterShot shot = sim::RenderRasterShot(*scene, truth, imaging);
  ASSERT_TRUE(cv::imwrite((dir / "laser.png").string(), shot.laser_bgr));
  ASSERT_TRUE(cv::imwrite((dir / "texture.png").string(), shot.texture_bgr));
  double rms[2] = {0, 0};
  size_t vertices[2] = {0, 0};
  const char* rigs[2] = {"true_rig.yml", "rig.yml"};
  for (int k = 0; k < 2; ++k) {
    const fs::path mesh_path = dir / ("mesh" + std::to_string(k) + ".ply");
    r = test::RunLasersnap("reconstruct --laser " + q(dir / "laser.png") + " --texture " + q(dir / "texture.png") +
                           " --rig " + q(dir / rigs[k]) + " --output " + q(mesh_path));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const Mesh mesh = ReadPly(mesh_path);
    vertices[k] = mesh.NumVertices();
    rms[k] = sim::EvaluatePointsAgainstScene(mesh.vertices_mm, *scene).rms_inliers_mm;
  }
  std::printf("[calib] CLI chain: mesh vertices %zu (true rig) / %zu (calibrated); inlier RMS vs truth %.3f / %.3f mm\n",
              vertices[0], vertices[1], rms[0], rms[1]);
  ASSERT_GT(vertices[0], 1000u);
  EXPECT_NEAR(static_cast<double>(vertices[1]), static_cast<double>(vertices[0]), 0.02 * vertices[0]);
  EXPECT_LT(rms[1], rms[0] * 1.05 + 0.02);
}

}  // namespace
}  // namespace lasersnap
