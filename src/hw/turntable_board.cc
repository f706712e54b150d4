#include "lasersnap/hw/turntable_board.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "../../firmware/turntable_controller/turntable_state_machine.h"
#include "lasersnap/core/error.h"
#include "lasersnap/hw/hw_error.h"

namespace lasersnap::hw {

namespace {

using Clock = std::chrono::steady_clock;

std::string Printable(const std::string& s) {
  std::string out = s.substr(0, 40);
  for (char& c : out) {
    if (static_cast<unsigned char>(c) < 32 || static_cast<unsigned char>(c) > 126) c = '?';
  }
  return out;
}

bool LooksLikeText(const std::string& s) {
  for (const char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (u > 126 || (u < 32 && c != '\r' && c != '\n' && c != '\t')) return false;
  }
  return true;
}

std::string FormatNumber(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.3f", v);
  std::string s = buf;
  while (!s.empty() && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  return s == "-0" ? "0" : s;
}

class SerialBoard : public TurntableBoard {
 public:
  SerialBoard(std::string name, const std::string& port, const BoardOptions& options)
      : name_(std::move(name)), port_(port, options.serial), options_(options) {}
  std::string Describe() const override { return name_ + " on " + port_.path(); }
  std::string Firmware() const override { return firmware_; }

 protected:
  [[noreturn]] void Stopped(const std::string& command, int timeout_ms) {
    throw HardwareError(HwErrorKind::kTimeout,
                        name_ + " turntable on " + port_.path() + " stopped answering ('" +
                            command + "' got no reply within " + std::to_string(timeout_ms) +
                            " ms): check its USB cable and power supply");
  }
  [[noreturn]] void Garbage(const std::string& command, const std::string& reply) {
    throw HardwareError(HwErrorKind::kProtocol,
                        name_ + " turntable on " + port_.path() + " answered '" + command +
                            "' with '" + Printable(reply) +
                            "': wrong board type or baud rate (--board horus|fabscan|lasersnap)");
  }
  void Rethrow(const HardwareError& e, const std::string& command) {
    if (e.kind() == HwErrorKind::kDisconnected) {
      throw HardwareError(HwErrorKind::kDisconnected,
                          name_ + " turntable on " + port_.path() + " disappeared during '" +
                              command + "' (unplugged or powered off)");
    }
    throw e;
  }
  // Move duration estimate for the reply timeout.
  int MoveTimeoutMs(double delta_deg) const {
    return options_.reply_timeout_ms +
           static_cast<int>(2000.0 * std::abs(delta_deg) / std::max(1.0, options_.speed_deg_s));
  }

  std::string name_;
  SerialPort port_;
  BoardOptions options_;
  std::string firmware_;
};

// ------------------------------------------------------------------ horus-fw (BQ Ciclop)

class HorusBoard : public SerialBoard {
 public:
  HorusBoard(const std::string& port, const BoardOptions& options)
      : SerialBoard("horus", port, options) {
    const auto deadline = Clock::now() + std::chrono::milliseconds(options.greeting_timeout_ms);
    try {
      while (firmware_.empty()) {
        const int left = static_cast<int>(
            std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count());
        if (left <= 0) break;
        std::optional<std::string> line = port_.ReadLine(left);
        if (!line) break;
        if (line->find("Horus 0.2") != std::string::npos) firmware_ = *line;
        else if (!LooksLikeText(*line)) Garbage("(greeting)", *line);
      }
    } catch (const HardwareError& e) {
      Rethrow(e, "(greeting)");
    }
    if (firmware_.empty()) {
      throw HardwareError(HwErrorKind::kProtocol,
                          "no 'Horus 0.2' greeting from " + port_.path() + " within " +
                              std::to_string(options.greeting_timeout_ms) +
                              " ms: is it a BQ Ciclop board with horus-fw at 115200 baud?");
    }
    Command("G1F" + FormatNumber(options.speed_deg_s));
    Command("$120=" + FormatNumber(options.acceleration_deg_s2));
  }
  void SetMotor(bool on) override { Command(on ? "M17" : "M18"); }
  void SetOrigin() override {
    Command("G50");
    angle_deg_ = 0.0;
  }
  void RotateTo(double angle_deg) override {
    const double delta = angle_deg - angle_deg_;
    Command("G1X" + FormatNumber(angle_deg), MoveTimeoutMs(delta));
    angle_deg_ = angle_deg;
  }
  void SetLaser(int index, bool on) override {
    if (index < 0 || index > 1) ThrowUsage("laser index must be 0 or 1");
    Command((on ? "M71T" : "M70T") + std::to_string(index + 1));
  }

 private:
  // Each command is answered with one line ("ok"; grbl-style "error: ..." refuses).
  void Command(const std::string& command, int timeout_ms = 0) {
    if (timeout_ms <= 0) timeout_ms = options_.reply_timeout_ms;
    try {
      port_.DiscardInput();
      port_.Write(command + "\r\n");
      std::optional<std::string> reply = port_.ReadLine(timeout_ms);
      if (!reply) Stopped(command, timeout_ms);
      std::string r = *reply;
      while (!r.empty() && (r.back() == ' ' || r.back() == '\r')) r.pop_back();
      if (r.rfind("error", 0) == 0) {
        throw HardwareError(HwErrorKind::kRefused,
                            "horus turntable on " + port_.path() + " refused '" + command +
                                "': " + r);
      }
      if (r != "ok" && r.rfind("ok", 0) != 0) Garbage(command, r);
    } catch (const HardwareError& e) {
      Rethrow(e, command);
    }
  }
};

// ------------------------------------------------------------------ FabScanPi firmware

class FabscanBoard : public SerialBoard {
 public:
  FabscanBoard(const std::string& port, const BoardOptions& options)
      : SerialBoard("fabscan", port, options) {
    const std::string version = Command("M200;");
    firmware_ = version;
    if (firmware_.empty()) {
      throw HardwareError(HwErrorKind::kProtocol, "the board on " + port_.path() +
                                                      " gave no version for M200: is it a "
                                                      "FabScanPi HAT with its firmware?");
    }
  }
  void SetMotor(bool on) override { Command(on ? "M17;" : "M18;"); }
  void SetOrigin() override {
    steps_ = 0;
    angle_deg_ = 0.0;
  }
  void RotateTo(double angle_deg) override {
    const long target = std::lround(angle_deg * options_.steps_per_turn / 360.0);
    const long delta = target - steps_;
    if (delta != 0) {
      // FabScanPi's F is a step rate (steps/s) for its stepper loop.
      const double steps_per_s = options_.speed_deg_s * options_.steps_per_turn / 360.0;
      Command("G02 T" + std::to_string(delta) + " F" + std::to_string(std::lround(steps_per_s)) +
                  ";",
              MoveTimeoutMs(angle_deg - angle_deg_));
    }
    steps_ = target;
    angle_deg_ = angle_deg;
  }
  void SetLaser(int index, bool on) override {
    if (index == 0) Command(on ? "M21;" : "M22;");
    else if (index == 1) Command(on ? "M19;" : "M20;");
    else ThrowUsage("laser index must be 0 or 1");
  }

 private:
  // The firmware echoes the command, may print a line or two, and ends with '>'.
  std::string Command(const std::string& command, int timeout_ms = 0) {
    if (timeout_ms <= 0) timeout_ms = options_.reply_timeout_ms;
    try {
      port_.DiscardInput();
      port_.Write(command + "\n");
      // Read in slices so garbage is reported at once instead of waiting for a '>' that a
      // babbling board never sends.
      std::optional<std::string> reply;
      const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
      while (!reply && Clock::now() < deadline) {
        reply = port_.ReadUntil(">", 50);
        if (!reply && !LooksLikeText(port_.buffered())) Garbage(command, port_.buffered());
      }
      if (!reply) Stopped(command, timeout_ms);
      if (!LooksLikeText(*reply)) Garbage(command, *reply);
      const std::string bare = command.substr(0, command.find(';'));
      const size_t echo = reply->find(bare);
      if (echo == std::string::npos) Garbage(command, *reply);
      // What follows the echo, trimmed: the version text for M200.
      std::string rest = reply->substr(echo + bare.size());
      const size_t a = rest.find_first_not_of("; \r\n");
      const size_t b = rest.find_last_not_of(" \r\n");
      return a == std::string::npos ? "" : rest.substr(a, b - a + 1);
    } catch (const HardwareError& e) {
      Rethrow(e, command);
    }
    return "";
  }
  long steps_ = 0;
};

// ------------------------------------------------------------------ LaserSnap firmware

class LasersnapBoard : public SerialBoard {
 public:
  LasersnapBoard(const std::string& port, const BoardOptions& options)
      : SerialBoard("lasersnap", port, options) {
    firmware_ = Command("VERSION");
    if (firmware_.rfind("lasersnap-turntable", 0) != 0) {
      throw HardwareError(HwErrorKind::kProtocol, "the device on " + port_.path() +
                                                      " is not a LaserSnap turntable (VERSION "
                                                      "said '" + Printable(firmware_) + "')");
    }
    Command("STEPS_PER_TURN " + std::to_string(options.steps_per_turn));
    Command("SPEED " + FormatNumber(options.speed_deg_s));
  }
  void SetMotor(bool on) override { Command(on ? "MOTOR ON" : "MOTOR OFF"); }
  void SetOrigin() override {
    Command("ORIGIN");
    angle_deg_ = 0.0;
  }
  void RotateTo(double angle_deg) override {
    const double delta = angle_deg - angle_deg_;
    Command("MOVE " + FormatNumber(delta), MoveTimeoutMs(delta));
    angle_deg_ = angle_deg;
  }
  void SetLaser(int index, bool on) override {
    if (index < 0 || index > 1) ThrowUsage("laser index must be 0 or 1");
    Command("LASER " + std::to_string(index) + (on ? " ON" : " OFF"));
  }

 private:
  std::string Command(const std::string& command, int timeout_ms = 0) {
    if (timeout_ms <= 0) timeout_ms = options_.reply_timeout_ms;
    try {
      port_.DiscardInput();
      port_.Write(command + "\n");
      for (;;) {
        std::optional<std::string> reply = port_.ReadLine(timeout_ms);
        if (!reply) Stopped(command, timeout_ms);
        if (reply->find(" ready") != std::string::npos) continue;  // boot greeting
        if (reply->rfind("OK", 0) == 0) return reply->size() > 3 ? reply->substr(3) : "";
        if (reply->rfind("ERR", 0) == 0) {
          throw HardwareError(HwErrorKind::kRefused, "lasersnap turntable on " + port_.path() +
                                                         " refused '" + command + "':" +
                                                         reply->substr(3));
        }
        Garbage(command, *reply);
      }
    } catch (const HardwareError& e) {
      Rethrow(e, command);
    }
    return "";
  }
};

// ------------------------------------------------------------------ simulated boards

class SimBoardBase : public PtyDevice {
 public:
  SimBoardBase(std::shared_ptr<SimTableState> state, PtyFaults faults)
      : PtyDevice(faults), state_(std::move(state)) {}

 protected:
  void MoveBy(double deg) {
    if (!state_->motor) return;  // a disabled motor does not turn
    state_->angle_deg = state_->angle_deg.load() + deg;
    ++state_->moves;
  }
  std::shared_ptr<SimTableState> state_;
};

class SimHorus : public SimBoardBase {
 public:
  SimHorus(std::shared_ptr<SimTableState> state, PtyFaults faults)
      : SimBoardBase(std::move(state), faults) {
    SendRaw("\r\nHorus 0.2 ['$' for help]\r\n");
    Start();
  }
  ~SimHorus() override { Stop(); }

 protected:
  std::string Handle(const std::string& c) override {
    auto number_after = [&](size_t pos) { return std::stod(c.substr(pos)); };
    try {
      if (c.rfind("G1X", 0) == 0) {
        const double target = number_after(3);
        MoveBy(target - position_deg_);
        position_deg_ = target;
      } else if (c.rfind("G1F", 0) == 0) {
        number_after(3);
      } else if (c.rfind("$120=", 0) == 0) {
        number_after(5);
      } else if (c == "M17") {
        state_->motor = true;
      } else if (c == "M18") {
        state_->motor = false;
      } else if (c == "G50") {
        position_deg_ = 0.0;
      } else if (c.rfind("M71T", 0) == 0 || c.rfind("M70T", 0) == 0) {
        const int n = std::stoi(c.substr(4));
        if (n < 1 || n > 2) return "error: bad laser\r\n";
        state_->laser[n - 1] = c[2] == '1';
      } else {
        return "error: Unsupported statement\r\n";
      }
    } catch (const std::exception&) {
      return "error: Bad number format\r\n";
    }
    return "ok\r\n";
  }

 private:
  double position_deg_ = 0.0;  // firmware's X coordinate
};

class SimFabscan : public SimBoardBase {
 public:
  SimFabscan(std::shared_ptr<SimTableState> state, PtyFaults faults, int steps_per_turn)
      : SimBoardBase(std::move(state), faults), steps_per_turn_(steps_per_turn) {
    Start();
  }
  ~SimFabscan() override { Stop(); }

 protected:
  bool NextCommand(std::string& pending, std::string& command) override {
    const size_t end = pending.find_first_of(";\n");
    if (end == std::string::npos) return false;
    command = pending.substr(0, end);
    pending.erase(0, end + 1);
    while (!command.empty() && (command.front() == '\r' || command.front() == '\n' ||
                                command.front() == ' ')) {
      command.erase(0, 1);
    }
    if (command.empty()) return NextCommand(pending, command);
    return true;
  }
  std::string Handle(const std::string& c) override {
    std::string out = c + "\r\n";  // echo
    if (c == "M200") {
      out += "FabScanPi-Firmware v.20170115 (simulated)\r\n";
    } else if (c.rfind("G02", 0) == 0) {
      std::istringstream in(c.substr(3));
      std::string t, f;
      in >> t >> f;
      if (t.size() < 2 || t[0] != 'T' || f.size() < 2 || f[0] != 'F') return out + "ERROR\r\n>";
      try {
        MoveBy(std::stod(t.substr(1)) * 360.0 / steps_per_turn_);
      } catch (const std::exception&) {
        return out + "ERROR\r\n>";
      }
    } else if (c == "M17") {
      state_->motor = true;
    } else if (c == "M18") {
      state_->motor = false;
    } else if (c == "M21" || c == "M22") {
      state_->laser[0] = c == "M21";
    } else if (c == "M19" || c == "M20") {
      state_->laser[1] = c == "M19";
    }
    return out + ">";
  }

 private:
  int steps_per_turn_;
};

// Our firmware's own state machine, stepped in simulated time: a MOVE is answered once the
// steps have been made (10x faster than real time so tests stay quick).
class SimLasersnap : public SimBoardBase {
 public:
  SimLasersnap(std::shared_ptr<SimTableState> state, PtyFaults faults)
      : SimBoardBase(std::move(state), faults) {
    Start();
  }
  ~SimLasersnap() override { Stop(); }

 protected:
  std::string Handle(const std::string& c) override {
    std::lock_guard<std::mutex> lock(mutex_);
    char reply[128];
    const bool ready =
        lasersnap_fw::HandleTurntableCommand(machine_, c.c_str(), now_us_, reply, sizeof(reply));
    Mirror();
    if (!ready) {
      pending_ = true;
      start_steps_ = machine_.position_steps();
      return "";
    }
    return std::string(reply) + "\r\n";
  }
  std::string Poll() override {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!pending_) return "";
    for (int i = 0; i < 500 && machine_.moving(); ++i) {
      now_us_ += 100;
      machine_.Step(now_us_);
    }
    Mirror();
    if (machine_.moving()) return "";
    pending_ = false;
    char reply[128];
    lasersnap_fw::TurntableMoveReply(machine_, reply, sizeof(reply));
    return std::string(reply) + "\r\n";
  }

 private:
  void Mirror() {
    state_->motor = machine_.motor_on();
    state_->laser[0] = machine_.laser(0);
    state_->laser[1] = machine_.laser(1);
    // Physical angle = steps made since power-on; ORIGIN only resets the firmware's count.
    const int32_t steps = machine_.position_steps();
    if (steps != last_steps_ && !(steps == 0 && !machine_.moving() && !pending_)) {
      state_->angle_deg = state_->angle_deg.load() +
                          (steps - last_steps_) * 360.0 / machine_.steps_per_turn();
      ++state_->moves;
    }
    last_steps_ = steps;
  }
  std::mutex mutex_;
  lasersnap_fw::TurntableStateMachine machine_;
  uint32_t now_us_ = 0;
  bool pending_ = false;
  int32_t start_steps_ = 0;
  int32_t last_steps_ = 0;
};

}  // namespace

std::unique_ptr<TurntableBoard> OpenTurntableBoard(const std::string& type,
                                                   const std::string& port,
                                                   const BoardOptions& options) {
  if (type == "horus") return std::make_unique<HorusBoard>(port, options);
  if (type == "fabscan") return std::make_unique<FabscanBoard>(port, options);
  if (type == "lasersnap") return std::make_unique<LasersnapBoard>(port, options);
  ThrowUsage("--board '" + type + "' is not horus, fabscan or lasersnap");
}

std::unique_ptr<PtyDevice> MakeSimulatedBoard(const std::string& type,
                                              std::shared_ptr<SimTableState> state,
                                              PtyFaults faults, int steps_per_turn) {
  if (type == "horus") return std::make_unique<SimHorus>(std::move(state), faults);
  if (type == "fabscan") {
    return std::make_unique<SimFabscan>(std::move(state), faults, steps_per_turn);
  }
  if (type == "lasersnap") return std::make_unique<SimLasersnap>(std::move(state), faults);
  ThrowUsage("no simulated board '" + type + "' (horus, fabscan, lasersnap)");
}

}  // namespace lasersnap::hw
