// calibration/prototype_rig.yml is WriteRigFile(MakePrototypeRig()) and matches issue 2:
// 640x480, horizontal field of view 33.6 degrees, baseline 105 mm, 60 strictly decreasing
// elevation angles whose lines stay in the image over a 20 cm deep working volume.
//
// Regenerate the file after changing MakePrototypeRig():
//   LASERSNAP_REGENERATE_PROTOTYPE_RIG=1 build/tests/io/test_io_prototype_rig
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "../test_util.h"
#include "lasersnap/core/rig.h"
#include "lasersnap/io/rig_file.h"

namespace lasersnap {
namespace {

const std::filesystem::path kRigPath =
    std::filesystem::path(LASERSNAP_SOURCE_DIR) / "calibration" / "prototype_rig.yml";

TEST(PrototypeRig, CommittedFileEqualsMakePrototypeRig) {
  if (std::getenv("LASERSNAP_REGENERATE_PROTOTYPE_RIG") != nullptr) {
    WriteRigFile(MakePrototypeRig(), kRigPath);
    GTEST_SKIP() << "rewrote " << kRigPath;
  }
  const Rig expected = MakePrototypeRig();
  const Rig rig = ReadRigFile(kRigPath);
  EXPECT_EQ(rig.camera.image_width, expected.camera.image_width);
  EXPECT_EQ(rig.camera.image_height, expected.camera.image_height);
  for (int i = 0; i < 9; ++i) {
    EXPECT_NEAR(rig.camera.camera_matrix.val[i], expected.camera.camera_matrix.val[i], 1e-9) << i;
  }
  ASSERT_EQ(rig.camera.distortion.size(), expected.camera.distortion.size());
  for (size_t i = 0; i < rig.camera.distortion.size(); ++i) {
    EXPECT_NEAR(rig.camera.distortion[i], expected.camera.distortion[i], 1e-9);
  }
  ASSERT_TRUE(rig.raster);
  EXPECT_NEAR(rig.raster->baseline_d_mm, expected.raster->baseline_d_mm, 1e-9);
  EXPECT_NEAR(rig.raster->offset_a_mm, expected.raster->offset_a_mm, 1e-9);
  ASSERT_EQ(rig.raster->elevation_angles_deg.size(), expected.raster->elevation_angles_deg.size());
  for (size_t i = 0; i < rig.raster->elevation_angles_deg.size(); ++i) {
    EXPECT_NEAR(rig.raster->elevation_angles_deg[i], expected.raster->elevation_angles_deg[i], 1e-9) << i;
  }
  EXPECT_EQ(rig.image_rotation_cw_deg, expected.image_rotation_cw_deg);
  EXPECT_TRUE(rig.laser_planes.empty());
  EXPECT_FALSE(rig.turntable);
  // And byte for byte what the writer produces today.
  EXPECT_EQ(test::ReadWholeFile(kRigPath), RigToYaml(expected))
      << "regenerate with LASERSNAP_REGENERATE_PROTOTYPE_RIG=1 (see the top of this file)";
}

TEST(PrototypeRig, MatchesTheIssue) {
  const Rig rig = ReadRigFile(kRigPath);
  const CameraIntrinsics& cam = rig.camera;
  EXPECT_EQ(cam.image_width, 640);
  EXPECT_EQ(cam.image_height, 480);
  // Horizontal field of view between the outer pixel edges.
  const double hfov_deg = 2.0 * std::atan(cam.image_width / 2.0 / cam.fx()) * 180.0 / CV_PI;
  EXPECT_NEAR(hfov_deg, 33.6, 1e-9);
  EXPECT_EQ(cam.fx(), cam.fy());
  EXPECT_NEAR(cam.cx(), 319.5, 1e-12);
  EXPECT_NEAR(cam.cy(), 239.5, 1e-12);
  EXPECT_FALSE(cam.HasDistortion());
  ASSERT_TRUE(rig.raster);
  EXPECT_EQ(rig.raster->baseline_d_mm, 105.0);
  const std::vector<double>& angles = rig.raster->elevation_angles_deg;
  ASSERT_EQ(angles.size(), 60u);
  for (size_t i = 1; i < angles.size(); ++i) EXPECT_LT(angles[i], angles[i - 1]) << i;

  // Every line is inside the image over a 20 cm deep volume around 40-50 cm (35..55 cm), and the
  // lines keep their top-to-bottom order: row of plane i at depth Z from tan(theta) =
  // (d - Y) / (Z + a) (SPEC 2), v = cy + fy Y / Z.
  const double d = rig.raster->baseline_d_mm, a = rig.raster->offset_a_mm;
  for (double z = 350.0; z <= 550.0 + 1e-9; z += 10.0) {
    double previous_v = -1.0;
    for (size_t i = 0; i < angles.size(); ++i) {
      const double y = d - std::tan(angles[i] * CV_PI / 180.0) * (z + a);
      const double v = cam.cy() + cam.fy() * y / z;
      EXPECT_GE(v, 0.0) << "line " << i << " above the image at Z = " << z;
      EXPECT_LE(v, cam.image_height - 1.0) << "line " << i << " below the image at Z = " << z;
      EXPECT_GT(v, previous_v) << "lines out of order at Z = " << z;
      previous_v = v;
    }
  }
}

}  // namespace
}  // namespace lasersnap
