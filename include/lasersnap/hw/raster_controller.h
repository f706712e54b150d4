// Host side of the raster controller (paper section 3.1.4): the microcontroller that lights the
// laser raster in sync with the camera's flash signal. Speaks firmware/PROTOCOL.md over a
// serial port, or drives the same firmware state machine in process (simulation).
#pragma once

#include <memory>
#include <mutex>
#include <string>

#include "lasersnap/hw/serial_port.h"

namespace lasersnap_fw {
class RasterStateMachine;
}

namespace lasersnap::hw {

struct RasterControllerStatus {
  std::string state;   // idle, armed, texture-done, delay, wait-mirror, laser-on, test
  std::string result;  // none, ok, flash-timeout, mirror-timeout, disarmed
  int laser_on_ms = 0;
  int delay_ms = 0;
  long flashes = 0;    // flash edges accepted since boot
  long sequences = 0;  // completed texture + laser sequences since boot
};

// Parses a STATUS reply payload ("state=... result=... ..."); throws HardwareError(kProtocol).
RasterControllerStatus ParseRasterStatus(const std::string& payload, const std::string& source);

class RasterController {
 public:
  virtual ~RasterController() = default;
  virtual std::string Describe() const = 0;  // "serial /dev/ttyACM0", "simulated"
  virtual std::string Version() = 0;
  virtual void Arm() = 0;
  virtual void Disarm() = 0;
  virtual RasterControllerStatus Status() = 0;
  virtual void SetLaserOnMs(int ms) = 0;  // 1..1000, the paper: 20
  virtual void SetDelayMs(int ms) = 0;    // 0..1000
  virtual void LaserTest(int ms) = 0;     // laser on for ms, for aiming
};

struct SerialControllerOptions {
  SerialOptions serial;
  int reply_timeout_ms = 1000;  // per command
  int retries = 1;              // on timeout: resend this many times (after reconnecting)
  int reconnect_timeout_ms = 2000;
};

// The firmware on a serial port. Every call is bounded by reply_timeout_ms x (retries + 1).
// Throws HardwareError: kTimeout (stopped answering), kProtocol (garbage or an unknown
// firmware), kDisconnected (vanished and did not come back), kRefused (an ERR reply).
class SerialRasterController : public RasterController {
 public:
  explicit SerialRasterController(const std::string& port_path,
                                  SerialControllerOptions options = {});
  std::string Describe() const override { return "serial " + port_.path(); }
  std::string Version() override;
  void Arm() override;
  void Disarm() override;
  RasterControllerStatus Status() override;
  void SetLaserOnMs(int ms) override;
  void SetDelayMs(int ms) override;
  void LaserTest(int ms) override;
  // Sends one command line, returns the payload after "OK ". Public for tools and tests.
  std::string Command(const std::string& line);

 private:
  SerialPort port_;
  SerialControllerOptions options_;
};

// The firmware's state machine in simulated time with a y-mirror whose quarter-position mark
// passes every mirror_period_ms / 4. The "hot-shoe cable" of the simulation: a simulated
// camera calls FireFlash for every photo.
class SimulatedRasterDevice {
 public:
  explicit SimulatedRasterDevice(double mirror_period_ms = 40.0);
  ~SimulatedRasterDevice();

  // One flash signal at the start of an exposure of exposure_ms: steps the state machine at
  // 100 us ticks through the exposure and then gap_after_ms more (camera cycle time).
  // Returns the fraction of the laser-on time that fell inside the exposure (0 = no laser
  // in this photo, 1 = the full raster).
  double FireFlash(double exposure_ms, double gap_after_ms = 300.0);
  // Advances simulated time without flash.
  void AdvanceMs(double ms);
  // One protocol line in, one reply line out (without terminator), as the firmware does.
  std::string HandleLine(const std::string& line);
  double now_ms() const;

 private:
  void Tick(bool flash);
  mutable std::mutex mutex_;
  std::unique_ptr<lasersnap_fw::RasterStateMachine> machine_;
  uint64_t now_us_ = 0;
  double mirror_period_us_;
};

// RasterController talking to a SimulatedRasterDevice in process (same protocol strings).
class SimulatedRasterController : public RasterController {
 public:
  explicit SimulatedRasterController(std::shared_ptr<SimulatedRasterDevice> device);
  std::string Describe() const override { return "simulated"; }
  std::string Version() override;
  void Arm() override;
  void Disarm() override;
  RasterControllerStatus Status() override;
  void SetLaserOnMs(int ms) override;
  void SetDelayMs(int ms) override;
  void LaserTest(int ms) override;

 private:
  std::string Command(const std::string& line);
  std::shared_ptr<SimulatedRasterDevice> device_;
};

// Opens "sim" (a fresh simulated device) or a serial port path.
std::unique_ptr<RasterController> OpenRasterController(
    const std::string& spec, std::shared_ptr<SimulatedRasterDevice> sim_device = nullptr);

}  // namespace lasersnap::hw
