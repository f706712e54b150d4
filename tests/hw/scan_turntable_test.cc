// lasersnap scan-turntable end to end with the simulated boards (each protocol on a real pty)
// and the simulated turntable camera (sim/turntable_render.h): frames, rig and mesh, accuracy
// against the virtual turntable's ground truth, and boards that stop answering or answer
// garbage: clear error, no hang, the frames captured so far kept.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "../test_util.h"
#include "lasersnap/hw/hw_error.h"
#include "lasersnap/hw/turntable_board.h"
#include "lasersnap/hw/turntable_scan.h"
#include "lasersnap/io/mesh_io.h"
#include "lasersnap/io/rig_file.h"
#include "lasersnap/sim/turntable_render.h"

namespace lasersnap::hw {
namespace {

namespace fs = std::filesystem;
using test::ScratchDir;

size_t CountFiles(const fs::path& dir) {
  if (!fs::exists(dir)) return 0;
  size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir)) n += e.is_regular_file() ? 1 : 0;
  return n;
}

class ScanBoards : public ::testing::TestWithParam<std::string> {};

// Capture only (no processing): every protocol turns the table to each frame's angle and
// switches the lasers, and the camera sees the table there.
TEST_P(ScanBoards, CapturesEveryFrameAtItsAngle) {
  ScratchDir dir("scan_capture");
  auto table = std::make_shared<SimTableState>();
  auto sim_board = MakeSimulatedBoard(GetParam(), table);
  BoardOptions bo;
  bo.reply_timeout_ms = 500;
  bo.speed_deg_s = 360.0;
  auto board = OpenTurntableBoard(GetParam(), sim_board->slave_path(), bo);
  const int n = 8;
  SimTurntableCamera cam = MakeSimTurntableCamera(table, n, cv::Size(160, 120), "clean");
  // Record the table angle and lasers at each shot.
  std::vector<std::pair<double, int>> shots;
  SimFrameSource recording = [&, inner = cam.frames](int shot, double f) {
    shots.emplace_back(table->angle_deg.load(), table->laser[0] ? 0 : table->laser[1] ? 1 : -1);
    return inner(shot, f);
  };
  auto camera = OpenSimulatedCamera(recording, {});
  TurntableScanOptions o;
  o.output_dir = dir.path();
  o.frames_per_turn = n;
  o.lasers = {0, 1};
  o.mesh_name = "";
  const TurntableScanResult r = TurntableScanController(*board, *camera, cam.rig, o).Run();
  EXPECT_EQ(r.frames_captured, n);
  EXPECT_EQ(CountFiles(dir / "frames/laser0"), static_cast<size_t>(n));
  EXPECT_EQ(CountFiles(dir / "frames/laser1"), static_cast<size_t>(n));
  EXPECT_EQ(CountFiles(dir / "frames/color"), static_cast<size_t>(n));
  ASSERT_EQ(shots.size(), static_cast<size_t>(3 * n));
  for (int k = 0; k < n; ++k) {
    for (int j = 0; j < 3; ++j) {
      EXPECT_NEAR(shots[3 * k + j].first, k * 360.0 / n, 360.0 / 3200) << "frame " << k;
    }
    EXPECT_EQ(shots[3 * k].second, 0);
    EXPECT_EQ(shots[3 * k + 1].second, 1);
    EXPECT_EQ(shots[3 * k + 2].second, -1);
  }
  EXPECT_FALSE(table->laser[0] || table->laser[1]);
  const Rig written = ReadRigFile(r.rig_path);
  ASSERT_TRUE(written.turntable.has_value());
  EXPECT_DOUBLE_EQ(written.turntable->step_deg, 45.0);
}

INSTANTIATE_TEST_SUITE_P(AllBoards, ScanBoards, ::testing::Values("horus", "fabscan", "lasersnap"));

TEST(ScanTurntable, CommandLineFullScanWritesFramesRigAndAccurateMesh) {
  ScratchDir dir("scan_cli");
  const int n = 72;
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = test::RunLasersnap("scan-turntable --board lasersnap --port sim --camera sim "
                                    "--frames " + std::to_string(n) + " --lasers 0 --no-color "
                                    "--speed 360 --width 480 --height 360 --output-dir '" + dir.path().string() + "'");
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(CountFiles(dir / "frames/laser0"), static_cast<size_t>(n));
  EXPECT_TRUE(fs::exists(dir / "rig.yml"));
  ASSERT_TRUE(fs::exists(dir / "scan.ply"));
  EXPECT_NE(r.out.find("mesh:"), std::string::npos);
  const Mesh mesh = ReadMesh(dir / "scan.ply");
  ASSERT_GT(mesh.NumFaces(), 100u);

  // Ground truth: the same virtual turntable the sim camera rendered (default options).
  sim::VirtualTurntableOptions vo;
  vo.num_frames = n;
  vo.image_size = cv::Size(480, 360);
  const sim::VirtualTurntable tt = sim::MakeVirtualTurntable(vo);
  // Distances of the mesh vertices to the true capsule. Poisson closes the ends the laser did
  // not see (the capsule's top cap, the cut at the table) with a guessed surface, so the
  // median speaks for where the laser saw, the rms for everything.
  double sum2 = 0.0;
  std::vector<double> abs_d;
  for (const cv::Vec3f& v : mesh.vertices_mm) {
    const double d = tt.SignedDistanceToObjectMm(cv::Vec3d(v[0], v[1], v[2]));
    sum2 += d * d;
    abs_d.push_back(std::abs(d));
  }
  std::sort(abs_d.begin(), abs_d.end());
  const double rms = std::sqrt(sum2 / std::max<size_t>(1, abs_d.size()));
  const double median = abs_d[abs_d.size() / 2];
  std::printf("scan-turntable (sim lasersnap board, %d frames, 1 laser): %zu vertices, %zu "
              "faces, vertex distance to the true object: median %.3f mm, rms %.3f mm; %.1f s\n",
              n, mesh.NumVertices(), mesh.NumFaces(), median, rms, s);
  // A frame taken at the wrong table angle (sign, step or a lost move) puts whole slices of
  // the surface millimetres off; the meshing itself is the turntable library's to tune.
  EXPECT_LT(median, 1.0);
  EXPECT_LT(rms, 2.0);
}

TEST(ScanTurntable, BoardThatStopsAnsweringOrBabblesKeepsTheFramesSoFar) {
  // Each fault on a different protocol (every fault x every protocol runs in turntable_board).
  const std::pair<std::string, std::string> cases[] = {
      {"stall:20", "horus"}, {"garbage:20", "fabscan"}, {"vanish:20", "lasersnap"}};
  for (const auto& [fault, board] : cases) {
    {
      ScratchDir dir("scan_fault");
      const auto t0 = std::chrono::steady_clock::now();
      const auto r = test::RunLasersnap(
          "scan-turntable --board " + board + " --port sim --camera sim --frames 40 --width 160 "
          "--height 120 --timeout-ms 300 --speed 360 --sim-board-fault " + fault +
          " --output-dir '" + dir.path().string() + "'");
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      EXPECT_EQ(r.exit_code, 1) << board << " " << fault << ": " << r.err;
      EXPECT_NE(r.err.find("lasersnap: error: "), std::string::npos);
      EXPECT_NE(r.err.find("frames captured so far are kept"), std::string::npos) << r.err;
      const size_t kept = CountFiles(dir / "frames/laser0");
      EXPECT_GT(kept, 2u);
      EXPECT_LT(kept, 40u);
      // A laser frame is saved as soon as it is taken; its colour frame may not have come.
      const size_t color = CountFiles(dir / "frames/color");
      EXPECT_TRUE(color == kept || color + 1 == kept) << color << " vs " << kept;
      EXPECT_TRUE(fs::exists(dir / "rig.yml"));
      EXPECT_FALSE(fs::exists(dir / "scan.ply"));
      EXPECT_LT(s, 60.0);  // no hang: 300-ms replies; generous for sanitizer CI
      const std::string last = r.err.substr(r.err.find("lasersnap: error: "));
      std::printf("%s %s: %zu frames kept, %.1f s: %s", board.c_str(), fault.c_str(), kept, s,
                  last.c_str());
    }
  }
}

TEST(ScanTurntable, UsageErrors) {
  ScratchDir dir("scan_usage");
  EXPECT_EQ(test::RunLasersnap("scan-turntable --board horus --port sim --camera sim --lasers 2 "
                               "--output-dir '" + dir.path().string() + "'").exit_code, 2);
  EXPECT_EQ(test::RunLasersnap("scan-turntable --board ciclop --port sim --camera sim "
                               "--output-dir '" + dir.path().string() + "'").exit_code, 2);
  const auto missing = test::RunLasersnap("scan-turntable --board horus --port /dev/ttyNOPE "
                                          "--camera sim --output-dir '" + dir.path().string() + "'");
  EXPECT_EQ(missing.exit_code, 2);  // sim camera needs the sim board
}

}  // namespace
}  // namespace lasersnap::hw
