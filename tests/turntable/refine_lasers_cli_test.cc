// lasersnap refine-lasers end to end: both lasers of the virtual turntable scanned to folders,
// the rig's laser-1 plane perturbed; the command must bring the plane back toward the truth and
// the clouds onto each other, and refuse bad input without writing a rig.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include <opencv2/imgcodecs.hpp>

#include "../test_util.h"
#include "lasersnap/io/rig_file.h"
#include "lasersnap/sim/turntable_render.h"
#include "lasersnap/turntable/frame_processing.h"

namespace lasersnap::turntable {
namespace {

namespace fs = std::filesystem;
using test::RunLasersnap;
using test::ScratchDir;

const auto Quoted = test::ShellQuote;

TEST(RefineLasersCli, PerturbedLaser1PlaneComesBack) {
  ScratchDir dir("refine");
  sim::VirtualTurntableOptions o;
  o.num_frames = 60;
  const sim::VirtualTurntable tt = sim::MakeVirtualTurntable(o);
  for (int laser = 0; laser < 2; ++laser) {
    const fs::path folder = dir / ("laser" + std::to_string(laser));
    fs::create_directories(folder);
    for (int k = 0; k < o.num_frames; ++k) {
      char name[32];
      std::snprintf(name, sizeof name, "frame_%03d.png", k);
      cv::imwrite((folder / name).string(), sim::RenderTurntableFrame(tt, k, laser, sim::RealisticTurntableImaging()));
    }
  }
  // Laser 1 tilted 0.3 deg about the horizontal in its plane and shifted 0.8 mm.
  Rig perturbed = tt.rig;
  LaserPlane& plane = perturbed.laser_planes[1];
  const cv::Vec3d axis = perturbed.turntable->axis_direction_in_cam;
  const cv::Vec3d horizontal = axis.cross(plane.normal_in_cam) / cv::norm(axis.cross(plane.normal_in_cam));
  plane.normal_in_cam = AxisAngleRotation(horizontal, 0.3 * CV_PI / 180.0) * plane.normal_in_cam;
  plane.c_mm += 0.8;
  WriteRigFile(perturbed, dir / "perturbed.yml");

  const std::string common = "refine-lasers --frames0 " + Quoted(dir / "laser0") + " --frames1 " +
                             Quoted(dir / "laser1") + " --rig " + Quoted(dir / "perturbed.yml");
  const auto r = RunLasersnap(common + " --output " + Quoted(dir / "refined.yml") + " --json-report " +
                              Quoted(dir / "report.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::printf("%s", r.out.c_str());
  const Rig refined = ReadRigFile(dir / "refined.yml");
  auto normal_error_deg = [&](const Rig& rig) {
    const double c = std::abs(rig.laser_planes[1].normal_in_cam.dot(tt.rig.laser_planes[1].normal_in_cam));
    return std::acos(std::min(1.0, c)) * 180.0 / CV_PI;
  };
  const cv::Vec3d at_axis = tt.rig.turntable->axis_point_in_cam_mm + tt.rig.turntable->axis_direction_in_cam * 40.0;
  const double offset_before = std::abs(perturbed.laser_planes[1].SignedDistanceMm(at_axis) -
                                        tt.rig.laser_planes[1].SignedDistanceMm(at_axis));
  const double offset_after = std::abs(refined.laser_planes[1].SignedDistanceMm(at_axis) -
                                       tt.rig.laser_planes[1].SignedDistanceMm(at_axis));
  std::printf("laser-1 normal error %.4f -> %.4f deg, offset at the axis %.3f -> %.3f mm\n", normal_error_deg(perturbed),
              normal_error_deg(refined), offset_before, offset_after);
  EXPECT_LT(normal_error_deg(refined), 0.1);
  EXPECT_LT(offset_after, 0.2);
  EXPECT_NEAR(normal_error_deg(perturbed), 0.3, 0.01);
  // Laser 0 is the reference and the turntable is unchanged.
  EXPECT_EQ(refined.laser_planes[0].normal_in_cam, perturbed.laser_planes[0].normal_in_cam);
  const std::string report = test::ReadWholeFile(dir / "report.json");
  EXPECT_NE(report.find("\"median_after_mm\""), std::string::npos);

  // A rig with one laser plane: bad input, nothing written.
  Rig one = tt.rig;
  one.laser_planes.resize(1);
  WriteRigFile(one, dir / "one.yml");
  const auto bad = RunLasersnap("refine-lasers --frames0 " + Quoted(dir / "laser0") + " --frames1 " +
                                Quoted(dir / "laser1") + " --rig " + Quoted(dir / "one.yml") + " --output " +
                                Quoted(dir / "x.yml"));
  EXPECT_EQ(bad.exit_code, 3) << bad.err;
  EXPECT_NE(bad.err.find("lasersnap: error:"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir / "x.yml"));
  const auto missing = RunLasersnap(common + " --output " + Quoted(dir / "y.yml") + " --frames1 " + Quoted(dir / "none"));
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_FALSE(fs::exists(dir / "y.yml"));
}

}  // namespace
}  // namespace lasersnap::turntable
