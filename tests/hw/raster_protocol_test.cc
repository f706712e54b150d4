// The host client (SerialRasterController over termios) against the simulated raster
// controller on a real pseudo-terminal: the normal sequence, and a controller that stops
// answering, answers garbage or disappears mid-sequence: clear error, bounded time.
#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <memory>
#include <thread>

#include "lasersnap/hw/hw_error.h"
#include "lasersnap/hw/pty_device.h"
#include "lasersnap/hw/raster_controller.h"
#include "lasersnap/hw/serial_port.h"

namespace lasersnap::hw {
namespace {

using Clock = std::chrono::steady_clock;

// Short timeouts, so the tests of a silent or vanished controller end soon, yet long enough for
// a healthy reply on a loaded machine: at 300 ms one failed once while ctest ran the 12 MP
// photo tests beside it on both cores.
SerialControllerOptions FastOptions() {
  SerialControllerOptions o;
  o.reply_timeout_ms = 1000;
  o.retries = 1;
  o.reconnect_timeout_ms = 1500;
  return o;
}

double SecondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

TEST(RasterProtocol, ArmFlashFlashStatusOverPty) {
  auto device = std::make_shared<SimulatedRasterDevice>(40.0);
  PtyRasterController pty(device);
  SerialRasterController controller(pty.slave_path(), FastOptions());
  EXPECT_EQ(controller.Version(), "lasersnap-raster 1.0");
  controller.SetLaserOnMs(20);
  controller.Arm();
  EXPECT_EQ(controller.Status().state, "armed");
  EXPECT_DOUBLE_EQ(device->FireFlash(33.3), 0.0);  // texture: laser off
  EXPECT_EQ(controller.Status().state, "texture-done");
  const double fraction = device->FireFlash(33.3);  // laser: within 10 ms + 20 ms < 33 ms
  EXPECT_DOUBLE_EQ(fraction, 1.0);
  const RasterControllerStatus s = controller.Status();
  EXPECT_EQ(s.state, "idle");
  EXPECT_EQ(s.result, "ok");
  EXPECT_EQ(s.sequences, 1);
  EXPECT_EQ(s.flashes, 2);
  EXPECT_EQ(s.laser_on_ms, 20);
}

TEST(RasterProtocol, ShortExposureCatchesOnlyPartOfTheRaster) {
  auto device = std::make_shared<SimulatedRasterDevice>(40.0);
  PtyRasterController pty(device);
  SerialRasterController controller(pty.slave_path(), FastOptions());
  controller.Arm();
  device->FireFlash(4.0);
  const double fraction = device->FireFlash(4.0);  // 1/250 s: far shorter than 20 ms
  EXPECT_LT(fraction, 0.5);
}

TEST(RasterProtocol, RefusedCommandIsAClearError) {
  auto device = std::make_shared<SimulatedRasterDevice>();
  PtyRasterController pty(device);
  SerialRasterController controller(pty.slave_path(), FastOptions());
  try {
    controller.SetLaserOnMs(0);
    FAIL() << "LASER_MS 0 accepted";
  } catch (const HardwareError& e) {
    EXPECT_EQ(e.kind(), HwErrorKind::kRefused);
    EXPECT_NE(std::string(e.what()).find("laser_ms must be 1..1000"), std::string::npos);
  }
}

TEST(RasterProtocol, ControllerThatStopsAnsweringTimesOutBounded) {
  auto device = std::make_shared<SimulatedRasterDevice>();
  PtyFaults faults;
  faults.stall_after = 2;  // VERSION, ARM answered; then silence
  PtyRasterController pty(device, faults);
  SerialRasterController controller(pty.slave_path(), FastOptions());
  controller.Arm();
  const auto t0 = Clock::now();
  try {
    controller.Status();
    FAIL() << "no error";
  } catch (const HardwareError& e) {
    EXPECT_EQ(e.kind(), HwErrorKind::kTimeout);
    EXPECT_NE(std::string(e.what()).find("stopped answering"), std::string::npos) << e.what();
  }
  const double s = SecondsSince(t0);
  std::printf("stalled controller detected in %.2f s\n", s);
  EXPECT_LT(s, 6.0);  // 2 attempts x 1 s, plus slack for loaded sanitizer CI
}

TEST(RasterProtocol, ControllerAnsweringGarbageIsAProtocolError) {
  auto device = std::make_shared<SimulatedRasterDevice>();
  PtyFaults faults;
  faults.garbage_after = 1;
  PtyRasterController pty(device, faults);
  SerialRasterController controller(pty.slave_path(), FastOptions());
  try {
    controller.Arm();
    FAIL() << "no error";
  } catch (const HardwareError& e) {
    EXPECT_EQ(e.kind(), HwErrorKind::kProtocol);
    EXPECT_NE(std::string(e.what()).find("garbage"), std::string::npos) << e.what();
  }
}

TEST(RasterProtocol, GarbageAtConnectIsRefused) {
  auto device = std::make_shared<SimulatedRasterDevice>();
  PtyFaults faults;
  faults.garbage_after = 0;
  PtyRasterController pty(device, faults);
  EXPECT_THROW(SerialRasterController(pty.slave_path(), FastOptions()), HardwareError);
}

TEST(RasterProtocol, ControllerThatDisappearsMidSequenceIsDisconnected) {
  auto device = std::make_shared<SimulatedRasterDevice>();
  PtyFaults faults;
  faults.vanish_after = 2;  // VERSION, ARM; then it is unplugged
  PtyRasterController pty(device, faults);
  SerialRasterController controller(pty.slave_path(), FastOptions());
  controller.Arm();
  const auto t0 = Clock::now();
  try {
    controller.Status();
    FAIL() << "no error";
  } catch (const HardwareError& e) {
    EXPECT_TRUE(e.kind() == HwErrorKind::kDisconnected || e.kind() == HwErrorKind::kTimeout)
        << HwErrorKindName(e.kind());
    std::printf("vanished controller: %s (%.2f s)\n", e.what(), SecondsSince(t0));
  }
  EXPECT_LT(SecondsSince(t0), 4.0);
  EXPECT_TRUE(pty.vanished());
}

TEST(RasterProtocol, MissingPortAndBusyPortAreClearErrors) {
  try {
    SerialRasterController c("/dev/ttyLASERSNAP_NOPE", FastOptions());
    FAIL();
  } catch (const HardwareError& e) {
    EXPECT_EQ(e.kind(), HwErrorKind::kNoDevice);
    EXPECT_NE(std::string(e.what()).find("/dev/ttyLASERSNAP_NOPE"), std::string::npos);
  }
  auto device = std::make_shared<SimulatedRasterDevice>();
  PtyRasterController pty(device);
  SerialRasterController first(pty.slave_path(), FastOptions());
  try {
    SerialRasterController second(pty.slave_path(), FastOptions());
    FAIL() << "second open of a held port succeeded";
  } catch (const HardwareError& e) {
    EXPECT_EQ(e.kind(), HwErrorKind::kBusy);
  }
}

// A USB serial device that drops off the bus and comes back (udev re-creates its
// /dev/serial/by-id/... symlink to a new tty): the client reconnects and retries the command.
TEST(RasterProtocol, ReconnectsWhenTheDeviceComesBackUnderTheSameName) {
  const std::string link = ::testing::TempDir() + "lasersnap_by_id_" + std::to_string(::getpid());
  std::remove(link.c_str());
  auto device_a = std::make_shared<SimulatedRasterDevice>();
  PtyFaults faults;
  faults.vanish_after = 2;  // VERSION, ARM; the third command unplugs it
  PtyRasterController a(device_a, faults);
  ASSERT_EQ(::symlink(a.slave_path().c_str(), link.c_str()), 0);
  SerialControllerOptions o = FastOptions();
  o.reconnect_timeout_ms = 2000;
  SerialRasterController controller(link, o);
  controller.Arm();
  // The device re-enumerates as another tty before the next command.
  auto device_b = std::make_shared<SimulatedRasterDevice>();
  PtyRasterController b(device_b);
  const std::string tmp_link = link + ".new";
  ASSERT_EQ(::symlink(b.slave_path().c_str(), tmp_link.c_str()), 0);
  ASSERT_EQ(std::rename(tmp_link.c_str(), link.c_str()), 0);
  const RasterControllerStatus s = controller.Status();  // A vanishes, B answers
  EXPECT_TRUE(a.vanished());
  EXPECT_EQ(s.state, "idle");  // the new device has just booted: the sequence is gone
  EXPECT_EQ(b.commands_seen(), 1);
  std::remove(link.c_str());
}

TEST(SerialPort, ReadLineTimesOutWithoutData) {
  auto device = std::make_shared<SimulatedRasterDevice>();
  PtyRasterController pty(device);
  SerialPort port(pty.slave_path());
  const auto t0 = Clock::now();
  EXPECT_FALSE(port.ReadLine(150).has_value());
  const double s = SecondsSince(t0);
  EXPECT_GE(s, 0.14);
  EXPECT_LT(s, 2.0);
}

}  // namespace
}  // namespace lasersnap::hw
