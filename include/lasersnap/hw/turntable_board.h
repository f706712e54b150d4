// Turntable boards behind one interface over termios serial (issue 7, part 5): the BQ Ciclop's
// horus-fw, FabScanPi's firmware and LaserSnap's own turntable firmware (firmware/). Every call
// is bounded in time; failures are HardwareError (kTimeout: stopped answering, kProtocol:
// garbage or wrong firmware, kDisconnected: vanished, kRefused: the board said no).
// Simulated boards speaking each protocol on a real pseudo-terminal are in this header too.
#pragma once

#include <atomic>
#include <memory>
#include <mutex>
#include <string>

#include "lasersnap/hw/pty_device.h"
#include "lasersnap/hw/serial_port.h"

namespace lasersnap::hw {

struct BoardOptions {
  SerialOptions serial;             // 115200 for all three
  int reply_timeout_ms = 1500;      // per command (moves: plus the move's own duration)
  int greeting_timeout_ms = 2500;   // an Arduino resets when the port opens
  double speed_deg_s = 30.0;        // table speed set at connect
  double acceleration_deg_s2 = 200.0;  // horus only ($120)
  int steps_per_turn = 3200;        // FabScanPi: its G02 counts motor steps
};

class TurntableBoard {
 public:
  virtual ~TurntableBoard() = default;
  virtual std::string Describe() const = 0;  // "horus on /dev/ttyUSB0"
  virtual std::string Firmware() const = 0;  // greeting / version text
  virtual int NumLasers() const { return 2; }
  virtual void SetMotor(bool on) = 0;
  // "Home": the boards have no end stop, so home is "this position is angle 0".
  virtual void SetOrigin() = 0;
  // Absolute table angle from the origin in degrees (right-hand rule about the axis, up);
  // returns when the move is done.
  virtual void RotateTo(double angle_deg) = 0;
  virtual void SetLaser(int index, bool on) = 0;
  double angle_deg() const { return angle_deg_; }

 protected:
  double angle_deg_ = 0.0;
};

// type: "horus" | "fabscan" | "lasersnap". Opens the port, checks the greeting / version,
// sets speed (and acceleration). Throws HardwareError naming the port and what to do.
std::unique_ptr<TurntableBoard> OpenTurntableBoard(const std::string& type,
                                                   const std::string& port,
                                                   const BoardOptions& options = {});

// ---------------------------------------------------------------- simulated boards

// What a simulated board's motor and lasers are doing, for the simulated camera to render.
struct SimTableState {
  std::atomic<double> angle_deg{0.0};  // physical table angle since power-on
  std::atomic<bool> laser[2] = {false, false};
  std::atomic<bool> motor{false};
  std::atomic<int> moves{0};
};

// A board of `type` on a pty with fault injection (PtyFaults: stall / garbage / vanish after N
// commands). The horus board greets "Horus 0.2 ['$' for help]" as soon as it exists.
std::unique_ptr<PtyDevice> MakeSimulatedBoard(const std::string& type,
                                              std::shared_ptr<SimTableState> state,
                                              PtyFaults faults = {}, int steps_per_turn = 3200);

}  // namespace lasersnap::hw
