#include "lasersnap/hw/raster_controller.h"

#include <cmath>
#include <sstream>

#include "../../firmware/raster_controller/raster_state_machine.h"
#include "lasersnap/hw/hw_error.h"

namespace lasersnap::hw {

namespace {

// Splits an "OK ..." / "ERR ..." reply; throws for ERR and for anything else.
std::string CheckReply(const std::string& reply, const std::string& command,
                       const std::string& source) {
  if (reply == "OK" || reply.rfind("OK ", 0) == 0) return reply.size() > 3 ? reply.substr(3) : "";
  if (reply.rfind("ERR", 0) == 0) {
    throw HardwareError(HwErrorKind::kRefused, "raster controller on " + source + " refused '" +
                                                   command + "': " + reply.substr(3));
  }
  std::string shown = reply.substr(0, 40);
  for (char& c : shown) {
    if (static_cast<unsigned char>(c) < 32 || static_cast<unsigned char>(c) > 126) c = '?';
  }
  throw HardwareError(HwErrorKind::kProtocol,
                      "raster controller on " + source + " answered '" + command +
                          "' with garbage ('" + shown +
                          "'): wrong baud rate, or not the LaserSnap raster firmware?");
}

}  // namespace

RasterControllerStatus ParseRasterStatus(const std::string& payload, const std::string& source) {
  RasterControllerStatus status;
  std::istringstream in(payload);
  std::string token;
  int fields = 0;
  try {
    while (in >> token) {
      const size_t eq = token.find('=');
      if (eq == std::string::npos) continue;
      const std::string key = token.substr(0, eq), value = token.substr(eq + 1);
      if (key == "state") status.state = value, ++fields;
      else if (key == "result") status.result = value, ++fields;
      else if (key == "laser_ms") status.laser_on_ms = std::stoi(value), ++fields;
      else if (key == "delay_ms") status.delay_ms = std::stoi(value), ++fields;
      else if (key == "flashes") status.flashes = std::stol(value), ++fields;
      else if (key == "sequences") status.sequences = std::stol(value), ++fields;
    }
  } catch (const std::exception&) {
    fields = -1;
  }
  if (fields != 6) {
    throw HardwareError(HwErrorKind::kProtocol, "raster controller on " + source +
                                                    " sent a malformed STATUS reply: '" +
                                                    payload.substr(0, 60) + "'");
  }
  return status;
}

// ------------------------------------------------------------------ serial

SerialRasterController::SerialRasterController(const std::string& port_path,
                                               SerialControllerOptions options)
    : port_(port_path, options.serial), options_(options) {
  // An Uno resets when the port opens and greets with "OK lasersnap-raster ... ready"; the
  // Version() handshake below skips any such line.
  const std::string version = Version();
  if (version.rfind("lasersnap-raster", 0) != 0) {
    throw HardwareError(HwErrorKind::kProtocol, "the device on " + port_path +
                                                    " is not a LaserSnap raster controller "
                                                    "(VERSION said '" + version + "')");
  }
}

std::string SerialRasterController::Command(const std::string& line) {
  for (int attempt = 0;; ++attempt) {
    try {
      port_.DiscardInput();
      port_.Write(line + "\n");
      const auto deadline =
          std::chrono::steady_clock::now() + std::chrono::milliseconds(options_.reply_timeout_ms);
      for (;;) {
        const int left = static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(
                                              deadline - std::chrono::steady_clock::now())
                                              .count());
        std::optional<std::string> reply = port_.ReadLine(left > 0 ? left : 0);
        if (!reply) break;
        if (reply->empty() || reply->find(" ready") != std::string::npos) continue;  // boot
        return CheckReply(*reply, line, port_.path());
      }
      if (attempt >= options_.retries) {
        throw HardwareError(HwErrorKind::kTimeout,
                            "raster controller on " + port_.path() + " stopped answering ('" +
                                line + "' got no reply within " +
                                std::to_string(options_.reply_timeout_ms) +
                                " ms): check the USB cable and power");
      }
    } catch (const HardwareError& e) {
      if (e.kind() != HwErrorKind::kDisconnected || attempt >= options_.retries) throw;
      try {
        port_.Reconnect(options_.reconnect_timeout_ms);
      } catch (const HardwareError&) {
        throw HardwareError(HwErrorKind::kDisconnected,
                            "raster controller on " + port_.path() + " disappeared during '" +
                                line + "' and did not come back within " +
                                std::to_string(options_.reconnect_timeout_ms) +
                                " ms: check the USB cable and power");
      }
    }
  }
}

std::string SerialRasterController::Version() { return Command("VERSION"); }
void SerialRasterController::Arm() { Command("ARM"); }
void SerialRasterController::Disarm() { Command("DISARM"); }
RasterControllerStatus SerialRasterController::Status() {
  return ParseRasterStatus(Command("STATUS"), port_.path());
}
void SerialRasterController::SetLaserOnMs(int ms) { Command("LASER_MS " + std::to_string(ms)); }
void SerialRasterController::SetDelayMs(int ms) { Command("DELAY_MS " + std::to_string(ms)); }
void SerialRasterController::LaserTest(int ms) { Command("TEST " + std::to_string(ms)); }

// ------------------------------------------------------------------ simulated device

SimulatedRasterDevice::SimulatedRasterDevice(double mirror_period_ms)
    : machine_(std::make_unique<lasersnap_fw::RasterStateMachine>()),
      mirror_period_us_(mirror_period_ms * 1000.0) {}

SimulatedRasterDevice::~SimulatedRasterDevice() = default;

void SimulatedRasterDevice::Tick(bool flash) {
  now_us_ += 100;
  // The quarter-position mark is seen for 1 ms four times per mirror period.
  const double quarter_us = mirror_period_us_ / 4.0;
  const double phase = std::fmod(static_cast<double>(now_us_), quarter_us);
  const bool mirror_mark = phase < 1000.0;
  machine_->Step(static_cast<uint32_t>(now_us_), flash, mirror_mark);
}

double SimulatedRasterDevice::FireFlash(double exposure_ms, double gap_after_ms) {
  std::lock_guard<std::mutex> lock(mutex_);
  const int exposure_ticks = static_cast<int>(std::lround(exposure_ms * 10.0));
  const int gap_ticks = static_cast<int>(std::lround(gap_after_ms * 10.0));
  int lit_in_exposure = 0, lit_total = 0;
  for (int i = 0; i < exposure_ticks + gap_ticks; ++i) {
    const bool flash = i < 20;  // the X contact stays closed ~2 ms
    Tick(flash);
    if (machine_->laser_on()) {
      ++lit_total;
      if (i < exposure_ticks) ++lit_in_exposure;
    }
  }
  return lit_total == 0 ? 0.0 : static_cast<double>(lit_in_exposure) / lit_total;
}

void SimulatedRasterDevice::AdvanceMs(double ms) {
  std::lock_guard<std::mutex> lock(mutex_);
  const int ticks = static_cast<int>(std::lround(ms * 10.0));
  for (int i = 0; i < ticks; ++i) Tick(false);
}

std::string SimulatedRasterDevice::HandleLine(const std::string& line) {
  std::lock_guard<std::mutex> lock(mutex_);
  char reply[128];
  lasersnap_fw::HandleRasterCommand(*machine_, line.c_str(), static_cast<uint32_t>(now_us_),
                                    reply, sizeof(reply));
  return reply;
}

double SimulatedRasterDevice::now_ms() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<double>(now_us_) / 1000.0;
}

// ------------------------------------------------------------------ simulated controller

SimulatedRasterController::SimulatedRasterController(std::shared_ptr<SimulatedRasterDevice> device)
    : device_(std::move(device)) {}

std::string SimulatedRasterController::Command(const std::string& line) {
  return CheckReply(device_->HandleLine(line), line, "simulated");
}
std::string SimulatedRasterController::Version() { return Command("VERSION"); }
void SimulatedRasterController::Arm() { Command("ARM"); }
void SimulatedRasterController::Disarm() { Command("DISARM"); }
RasterControllerStatus SimulatedRasterController::Status() {
  return ParseRasterStatus(Command("STATUS"), "simulated");
}
void SimulatedRasterController::SetLaserOnMs(int ms) { Command("LASER_MS " + std::to_string(ms)); }
void SimulatedRasterController::SetDelayMs(int ms) { Command("DELAY_MS " + std::to_string(ms)); }
void SimulatedRasterController::LaserTest(int ms) { Command("TEST " + std::to_string(ms)); }

std::unique_ptr<RasterController> OpenRasterController(
    const std::string& spec, std::shared_ptr<SimulatedRasterDevice> sim_device) {
  if (spec == "sim") {
    if (!sim_device) sim_device = std::make_shared<SimulatedRasterDevice>();
    return std::make_unique<SimulatedRasterController>(std::move(sim_device));
  }
  if (spec.empty()) ThrowUsage("--controller needs a serial port (e.g. /dev/ttyACM0) or 'sim'");
  return std::make_unique<SerialRasterController>(spec);
}

}  // namespace lasersnap::hw
