// The turntable commands end to end through the lasersnap executable: import-fabscan (good and
// bad JSON), turntable on rendered frames written to disk (mesh and points), error exits
// without partial outputs.
#include <gtest/gtest.h>

#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include "lasersnap/io/mesh_io.h"
#include "lasersnap/io/rig_file.h"
#include "lasersnap/sim/turntable_render.h"
#include "lasersnap/turntable/surface.h"
#include "../test_util.h"

namespace lasersnap::turntable {
namespace {

namespace fs = std::filesystem;
using test::RunLasersnap;
using test::ScratchDir;

const fs::path kConfig = fs::path(LASERSNAP_SHARED_DATA_DIR) / "fabscanpi" / "config" /
                         "dummy.config.2021-02-17_39d360d.json";

TEST(TurntableCli, ImportFabscanWritesARig) {
  ScratchDir dir("import");
  const auto r = RunLasersnap("import-fabscan --config '" + kConfig.string() + "' --frames-per-turn 100 --output '" +
                              (dir / "rig.yml").string() + "'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Rig rig = ReadRigFile(dir / "rig.yml");
  EXPECT_EQ(rig.image_rotation_cw_deg, 90);
  EXPECT_EQ(rig.laser_planes.size(), 2u);
  ASSERT_TRUE(rig.turntable);
  EXPECT_NEAR(rig.turntable->step_deg, 3.6, 1e-9);
}

TEST(TurntableCli, ImportFabscanRefusesBadJson) {
  ScratchDir dir("import_bad");
  {
    std::ofstream(dir / "bad.json") << "{\"calibration\": {\"camera_matrix\": [[1, 0, 2], [0, 1, 2]],}";
  }
  const auto r = RunLasersnap("import-fabscan --config '" + (dir / "bad.json").string() +
                              "' --frames-per-turn 100 --output '" + (dir / "rig.yml").string() + "'");
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.err.find("lasersnap: error:"), std::string::npos);
  EXPECT_NE(r.err.find("invalid JSON"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "rig.yml"));
  const auto missing = RunLasersnap("import-fabscan --config '" + (dir / "nope.json").string() +
                                    "' --frames-per-turn 100 --output '" + (dir / "rig.yml").string() + "'");
  EXPECT_EQ(missing.exit_code, 3);
  const auto usage = RunLasersnap("import-fabscan --config '" + kConfig.string() + "' --frames-per-turn 0 --output '" +
                                  (dir / "rig.yml").string() + "'");
  EXPECT_EQ(usage.exit_code, 2);
}

TEST(TurntableCli, TurntableFromFramesOnDisk) {
  ScratchDir dir("scan");
  sim::VirtualTurntableOptions o;
  o.image_size = cv::Size(320, 240);
  o.num_frames = 90;
  const sim::VirtualTurntable tt = sim::MakeVirtualTurntable(o);
  fs::create_directories(dir / "frames");
  for (int k = 0; k < o.num_frames; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%03d.png", k);
    cv::imwrite((dir / "frames" / name).string(), sim::RenderTurntableFrame(tt, k, 0, sim::RealisticTurntableImaging()));
  }
  WriteRigFile(tt.rig, dir / "rig.yml");
  const std::string common = "--frames '" + (dir / "frames").string() + "' --rig '" + (dir / "rig.yml").string() + "'";
  auto r = RunLasersnap("turntable " + common + " --output '" + (dir / "scan.stl").string() + "' --flat-base");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Mesh stl = ReadMesh(dir / "scan.stl");
  EXPECT_GT(stl.NumFaces(), 500u);
  r = RunLasersnap("turntable " + common + " --output '" + (dir / "points.ply").string() + "' --points-only");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Mesh points = ReadMesh(dir / "points.ply");
  EXPECT_GT(points.NumVertices(), 1000u);
  EXPECT_EQ(points.NumFaces(), 0u);
  double sq = 0;
  for (const auto& p : points.vertices_mm) sq += std::pow(tt.SignedDistanceToObjectMm(cv::Vec3d(p)), 2);
  const double rms = std::sqrt(sq / points.NumVertices());
  std::printf("320x240, 90 frames through the CLI: %zu points, RMS %.3f mm to the true surface\n",
              points.NumVertices(), rms);
  EXPECT_LT(rms, 0.5);
  // A scan whose first frame was taken after the table had turned 40 degrees (frames 10..89,
  // 0..9 of the same turn): without --turn-offset-deg the object comes out turned, with it in place.
  fs::create_directories(dir / "late");
  for (int k = 0; k < o.num_frames; ++k) {
    char from[32], to[32];
    std::snprintf(from, sizeof from, "frame_%03d.png", (k + 10) % o.num_frames);
    std::snprintf(to, sizeof to, "frame_%03d.png", k);
    fs::copy_file(dir / "frames" / from, dir / "late" / to);
  }
  auto late_rms = [&](const std::string& extra) {
    const auto run = RunLasersnap("turntable --frames '" + (dir / "late").string() + "' --rig '" +
                                  (dir / "rig.yml").string() + "' --output '" + (dir / "late.ply").string() +
                                  "' --points-only" + extra);
    EXPECT_EQ(run.exit_code, 0) << run.err;
    const Mesh cloud = ReadMesh(dir / "late.ply");
    double sum = 0;
    for (const auto& p : cloud.vertices_mm) sum += std::pow(tt.SignedDistanceToObjectMm(cv::Vec3d(p)), 2);
    return std::sqrt(sum / std::max<size_t>(1, cloud.NumVertices()));
  };
  const double step_deg = tt.rig.turntable->step_deg;
  const double without = late_rms(""), with = late_rms(" --turn-offset-deg " + std::to_string(10 * step_deg));
  std::printf("scan started %.0f deg late: RMS %.3f mm without --turn-offset-deg, %.3f mm with it\n", 10 * step_deg,
              without, with);
  EXPECT_GT(without, 3.0);
  EXPECT_LT(with, 0.5);
  // Errors: laser out of range (usage), missing folder (bad input), neither leaves a file.
  r = RunLasersnap("turntable " + common + " --output '" + (dir / "x.ply").string() + "' --laser 5");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  r = RunLasersnap("turntable --frames '" + (dir / "none").string() + "' --rig '" + (dir / "rig.yml").string() +
                   "' --output '" + (dir / "x.ply").string() + "'");
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_FALSE(fs::exists(dir / "x.ply"));
  // A frame of the wrong size is refused (SPEC section 3), naming the frame.
  cv::imwrite((dir / "frames" / "frame_999.png").string(), cv::Mat(100, 100, CV_8UC3, cv::Scalar(0, 0, 0)));
  r = RunLasersnap("turntable " + common + " --output '" + (dir / "x.ply").string() + "'");
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("frame"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir / "x.ply"));
}

}  // namespace
}  // namespace lasersnap::turntable
