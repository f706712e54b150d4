// The capture sequence end to end with the simulated camera and the raster controller firmware
// (in process and on a real pty): capture -> verify -> save -> reconstruct, accuracy of the
// mesh against the virtual rig's ground truth, and every failure leaving no half-saved pair.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>

#include "../test_util.h"
#include "lasersnap/hw/capture.h"
#include "lasersnap/hw/hw_error.h"
#include "lasersnap/hw/pty_device.h"
#include "lasersnap/hw/raster_controller.h"
#include "lasersnap/hw/sim_camera.h"
#include "lasersnap/io/mesh_io.h"
#include "lasersnap/io/rig_file.h"
#include "lasersnap/sim/evaluate.h"
#include "lasersnap/sim/scene.h"

namespace lasersnap::hw {
namespace {

namespace fs = std::filesystem;
using test::ScratchDir;

size_t CountFiles(const fs::path& dir) {
  size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    (void)e;
    ++n;
  }
  return n;
}

struct SimRig {
  std::shared_ptr<SimulatedRasterDevice> device = std::make_shared<SimulatedRasterDevice>(40.0);
  Rig rig = MakePrototypeRig();
  std::unique_ptr<Camera> MakeCamera(const std::string& scene, SimCameraFaults faults = {},
                                     bool wired = true) {
    SimCameraOptions o;
    o.faults = faults;
    if (wired) {
      auto d = device;
      o.flash = [d](double ms) { return d->FireFlash(ms); };
    }
    return OpenSimulatedCamera(Source(scene), o);
  }
  // One renderer per scene for the whole test program: each renders its photos once.
  SimFrameSource Source(const std::string& scene) {
    static std::map<std::string, SimFrameSource> sources;
    auto it = sources.find(scene);
    if (it == sources.end()) it = sources.emplace(scene, MakeRasterSceneSource(scene, rig, "clean")).first;
    return it->second;
  }
};

class ProgressLog : public ProgressSink {
 public:
  void Update(double fraction, std::string_view stage) override {
    EXPECT_GE(fraction, last_);
    last_ = fraction;
    stages.emplace_back(stage);
  }
  std::vector<std::string> stages;
  double last_ = 0.0;
};

TEST(Capture, SimulatedCameraCaptureSaveReconstructMatchesGroundTruth) {
  ScratchDir dir("capture");
  SimRig sim;
  const fs::path rig_path = dir / "rig.yml";
  WriteRigFile(sim.rig, rig_path);
  const fs::path out = dir / "pairs";
  fs::create_directories(out);
  auto camera = sim.MakeCamera("sphere");
  SimulatedRasterController controller(sim.device);
  CaptureOptions o;
  o.output_dir = out;
  o.rig_path = rig_path;
  o.reconstruct = true;
  ProgressLog progress;
  const CaptureResult r = CaptureController(*camera, controller, o).Run(&progress);
  EXPECT_TRUE(fs::exists(r.laser_path));
  EXPECT_TRUE(fs::exists(r.texture_path));
  EXPECT_TRUE(fs::exists(r.sidecar_path));
  ASSERT_TRUE(r.mesh_path.has_value());
  EXPECT_EQ(r.laser_path.filename(), "pair_0001_laser.png");
  EXPECT_EQ(r.controller_status.result, "ok");
  EXPECT_GT(r.laser_lines.column_fraction, 0.15);
  EXPECT_EQ(r.texture_lines.columns_with_lines, 0);
  EXPECT_EQ(progress.stages.back(), "done");

  const std::string sidecar = test::ReadWholeFile(r.sidecar_path);
  EXPECT_NE(sidecar.find("\"model\": \"LaserSnap virtual camera\""), std::string::npos);
  EXPECT_NE(sidecar.find("\"shutter\": \"1/30\""), std::string::npos);
  EXPECT_NE(sidecar.find("\"firmware\": \"lasersnap-raster 1.0\""), std::string::npos);
  EXPECT_NE(sidecar.find(fs::absolute(rig_path).string()), std::string::npos);
  EXPECT_NE(sidecar.find("\"time_utc\": \"20"), std::string::npos);

  const Mesh mesh = ReadMesh(*r.mesh_path);
  ASSERT_GT(mesh.NumVertices(), 500u);
  ASSERT_GT(mesh.NumFaces(), 500u);
  const auto scene = sim::MakeScene("sphere");
  const sim::PointErrorStats err = sim::EvaluatePointsAgainstScene(mesh.vertices_mm, *scene);
  std::printf("capture->reconstruct (sphere, clean): %zu vertices, %d lines, rms %.3f mm, "
              "median %.3f mm, %.1f %% over 4 mm; capture %.0f ms, reconstruct %.0f ms\n",
              mesh.NumVertices(), r.num_lines_found, err.rms_mm, err.median_mm,
              100 * err.fraction_over_threshold, r.capture_ms, r.reconstruct_ms);
  EXPECT_LT(err.median_mm, 1.0);
  EXPECT_LT(err.fraction_over_threshold, 0.05);

  // A second capture gets the next name; the first pair is untouched.
  auto camera2 = sim.MakeCamera("sphere");
  o.reconstruct = false;
  const CaptureResult r2 = CaptureController(*camera2, controller, o).Run();
  EXPECT_EQ(r2.laser_path.filename(), "pair_0002_laser.png");
}

TEST(Capture, CameraUnpluggedMidCaptureLeavesNothing) {
  ScratchDir dir("capture_unplug");
  SimRig sim;
  SimCameraFaults f;
  f.unplug_at_shot = 1;  // the laser photo
  auto camera = sim.MakeCamera("plane", f);
  SimulatedRasterController controller(sim.device);
  CaptureOptions o;
  o.output_dir = dir.path();
  try {
    CaptureController(*camera, controller, o).Run();
    FAIL();
  } catch (const HardwareError& e) {
    EXPECT_EQ(e.kind(), HwErrorKind::kDisconnected);
    EXPECT_NE(std::string(e.what()).find("unplugged"), std::string::npos);
  }
  EXPECT_EQ(CountFiles(dir.path()), 0u);
  EXPECT_EQ(controller.Status().state, "idle");  // disarmed after the failure
}

TEST(Capture, CardFullNoCameraBusyAreClearErrors) {
  ScratchDir dir("capture_full");
  SimRig sim;
  SimCameraFaults full;
  full.card_full_at_shot = 0;
  auto camera = sim.MakeCamera("plane", full);
  SimulatedRasterController controller(sim.device);
  CaptureOptions o;
  o.output_dir = dir.path();
  try {
    CaptureController(*camera, controller, o).Run();
    FAIL();
  } catch (const HardwareError& e) {
    EXPECT_EQ(e.kind(), HwErrorKind::kStorageFull);
  }
  EXPECT_EQ(CountFiles(dir.path()), 0u);
  SimCameraFaults none;
  none.no_camera = true;
  EXPECT_THROW(sim.MakeCamera("plane", none), HardwareError);
  SimCameraFaults busy;
  busy.busy = true;
  try {
    sim.MakeCamera("plane", busy);
    FAIL();
  } catch (const HardwareError& e) {
    EXPECT_EQ(e.kind(), HwErrorKind::kBusy);
  }
}

TEST(Capture, MissingFlashWireAndShortShutterAreCaughtBeforeSaving) {
  ScratchDir dir("capture_noflash");
  SimRig sim;
  SimulatedRasterController controller(sim.device);
  CaptureOptions o;
  o.output_dir = dir.path();
  {
    auto camera = sim.MakeCamera("plane", {}, /*wired=*/false);
    try {
      CaptureController(*camera, controller, o).Run();
      FAIL();
    } catch (const HardwareError& e) {
      EXPECT_NE(std::string(e.what()).find("no flash signal"), std::string::npos) << e.what();
    }
  }
  {
    auto camera = sim.MakeCamera("plane");
    camera->SetSetting("shutter", "1/250");
    try {
      CaptureController(*camera, controller, o).Run();
      FAIL();
    } catch (const HardwareError& e) {
      EXPECT_NE(std::string(e.what()).find("shorter than the laser raster"), std::string::npos);
    }
  }
  {
    // Laser time plus delay longer than the 1/30 s exposure: refused before the shutter fires.
    auto camera = sim.MakeCamera("plane");
    CaptureOptions late = o;
    late.laser_on_ms = 20;
    late.delay_ms = 40;
    EXPECT_THROW(CaptureController(*camera, controller, late).Run(), HardwareError);
  }
  EXPECT_EQ(CountFiles(dir.path()), 0u);
}

TEST(Capture, LaserRasterOutsideTheExposureFailsVerification) {
  ScratchDir dir("capture_verify");
  SimRig sim;
  SimulatedRasterController controller(sim.device);
  // A laser that never shows in the photos (unpowered, blocked) although the controller fired:
  // the photo check itself must catch it. The source ignores the flash wire.
  SimCameraOptions co;
  auto d = sim.device;
  co.flash = [d](double ms) { return d->FireFlash(ms); };
  auto texture_only = sim.Source("plane");
  auto camera = OpenSimulatedCamera(
      [texture_only](int shot, double) { return texture_only(shot, 0.0); }, co);
  CaptureOptions o;
  o.output_dir = dir.path();
  try {
    CaptureController(*camera, controller, o).Run();
    FAIL();
  } catch (const HardwareError& e) {
    EXPECT_NE(std::string(e.what()).find("shows no laser raster"), std::string::npos) << e.what();
  }
  EXPECT_EQ(CountFiles(dir.path()), 0u);
  // And the other way round: laser lines in the texture photo.
  auto laser_always = OpenSimulatedCamera(
      [texture_only](int shot, double) { return texture_only(shot, 1.0); }, co);
  try {
    CaptureController(*laser_always, controller, o).Run();
    FAIL();
  } catch (const HardwareError& e) {
    EXPECT_NE(std::string(e.what()).find("texture photo shows laser lines"), std::string::npos);
  }
  EXPECT_EQ(CountFiles(dir.path()), 0u);
}

SerialControllerOptions FastSerial() {
  SerialControllerOptions s;
  s.reply_timeout_ms = 150;
  s.reconnect_timeout_ms = 150;
  return s;
}

TEST(Capture, OverARealPtyControllerAndItsFailuresMidSequence) {
  ScratchDir dir("capture_pty");
  {
    SimRig sim;
    PtyRasterController pty(sim.device);
    SerialRasterController controller(pty.slave_path(), FastSerial());
    auto camera = sim.MakeCamera("plane");
    CaptureOptions o;
    o.output_dir = dir.path();
    const CaptureResult r = CaptureController(*camera, controller, o).Run();
    EXPECT_TRUE(fs::exists(r.laser_path));
    EXPECT_EQ(CountFiles(dir.path()), 3u);
  }
  // Commands: VERSION (connect), VERSION, LASER_MS, DELAY_MS, ARM, STATUS (after texture),
  // STATUS (after laser). Break it at the STATUS after the texture photo and after the laser.
  for (int at : {5, 6}) {
    for (int mode = 0; mode < 3; ++mode) {
      ScratchDir d("capture_pty_fault");
      SimRig sim;
      PtyFaults f;
      (mode == 0 ? f.stall_after : mode == 1 ? f.garbage_after : f.vanish_after) = at;
      PtyRasterController pty(sim.device, f);
      SerialRasterController controller(pty.slave_path(), FastSerial());
      auto camera = sim.MakeCamera("plane");
      CaptureOptions o;
      o.output_dir = d.path();
      const auto t0 = std::chrono::steady_clock::now();
      try {
        CaptureController(*camera, controller, o).Run();
        ADD_FAILURE() << "no error for mode " << mode << " at " << at;
      } catch (const HardwareError& e) {
        const double s =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::printf("fault %s at command %d: %.2f s: %s\n",
                    mode == 0 ? "stall" : mode == 1 ? "garbage" : "vanish", at, s, e.what());
        EXPECT_LT(s, 8.0);
      }
      EXPECT_EQ(CountFiles(d.path()), 0u) << "half-saved pair";
    }
  }
}

TEST(Capture, CommandLineSimCaptureAndReconstruct) {
  ScratchDir dir("capture_cli");
  const fs::path rig_path = dir / "rig.yml";
  WriteRigFile(MakePrototypeRig(), rig_path);
  const fs::path out = dir / "out";
  fs::create_directories(out);
  const auto ok = test::RunLasersnap("capture --camera sim --controller sim --scene sphere "
                                     "--rig '" + rig_path.string() + "' --output-dir '" +
                                     out.string() + "' --reconstruct");
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_TRUE(fs::exists(out / "pair_0001_laser.png"));
  EXPECT_TRUE(fs::exists(out / "pair_0001_texture.png"));
  EXPECT_TRUE(fs::exists(out / "pair_0001.json"));
  EXPECT_TRUE(fs::exists(out / "pair_0001.ply"));
  EXPECT_NE(ok.out.find("mesh:"), std::string::npos);

  // (Replaying the pair just saved keeps this quick: no second render.)
  const auto unplug = test::RunLasersnap("capture --camera sim --controller sim --sim-fault "
                                         "unplug:1 --replay '" + out.string() + "' --output-dir '" +
                                         out.string() + "'");
  EXPECT_EQ(unplug.exit_code, 1);
  EXPECT_NE(unplug.err.find("\nlasersnap: error: "), std::string::npos) << unplug.err;
  EXPECT_NE(unplug.err.find("unplugged"), std::string::npos);
  EXPECT_FALSE(fs::exists(out / "pair_0002.json"));
  EXPECT_FALSE(fs::exists(out / "pair_0002_texture.png"));

  const auto usage = test::RunLasersnap("capture --camera sim --output-dir '" + out.string() + "'");
  EXPECT_EQ(usage.exit_code, 2);
  const auto none = test::RunLasersnap("capture --camera gphoto2 --controller sim --output-dir '" +
                                       out.string() + "'");
  EXPECT_EQ(none.exit_code, 1);
  EXPECT_NE(none.err.find("no camera found"), std::string::npos) << none.err;

  // Replaying the saved pair through the sim camera gives the same photos again.
  const fs::path again = dir / "again";
  fs::create_directories(again);
  const auto replay = test::RunLasersnap("capture --camera sim --controller sim --replay '" +
                                         out.string() + "' --output-dir '" + again.string() + "'");
  ASSERT_EQ(replay.exit_code, 0) << replay.err;
  EXPECT_EQ(test::ReadWholeFile(again / "pair_0001_laser.png"),
            test::ReadWholeFile(out / "pair_0001_laser.png"));
}

}  // namespace
}  // namespace lasersnap::hw
