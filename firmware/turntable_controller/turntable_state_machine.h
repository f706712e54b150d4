// LaserSnap turntable controller: a stepper (A4988/DRV8825 STEP/DIR/ENABLE) and two line
// lasers, driven over the serial line protocol of firmware/PROTOCOL.md. Plain C++ without the
// Arduino core, heap or standard library: built into the AVR firmware and the host tests.
// Time is microseconds on a 32-bit wrap-around clock; Step() runs every tick (100 us on AVR).
#pragma once

#include <stdint.h>

namespace lasersnap_fw {

struct TurntableOutputs {
  bool step = false;        // STEP pin level; a step happens on each rising edge
  bool direction = false;   // DIR pin: true = counter-clockwise seen from above (positive)
  bool motor_enabled = false;
  bool laser[2] = {false, false};
};

class TurntableStateMachine {
 public:
  TurntableStateMachine() = default;

  void SetMotor(bool on) { motor_on_ = on; }
  void SetLaser(int index, bool on);
  void SetOrigin() { position_steps_ = 0; }
  // Relative move in thousandths of a degree; refused (false) while moving or motor off.
  bool StartMove(int32_t milli_deg, uint32_t now_us);
  bool SetSpeed(int32_t milli_deg_per_s);  // 0.1 .. 360 deg/s
  bool SetStepsPerTurn(uint32_t steps);    // 200 .. 200000

  // Advances the step generator; returns the pin levels to drive.
  TurntableOutputs Step(uint32_t now_us);

  bool moving() const { return remaining_steps_ > 0 || pulse_high_; }
  bool motor_on() const { return motor_on_; }
  bool laser(int index) const { return index >= 0 && index < 2 && lasers_[index]; }
  int32_t position_steps() const { return position_steps_; }
  int32_t position_milli_deg() const;
  uint32_t steps_per_turn() const { return steps_per_turn_; }
  int32_t speed_milli_deg_per_s() const { return speed_milli_deg_per_s_; }
  uint32_t step_interval_us() const { return interval_us_; }

 private:
  void UpdateInterval();
  bool motor_on_ = false;
  bool lasers_[2] = {false, false};
  int32_t position_steps_ = 0;
  uint32_t remaining_steps_ = 0;
  bool direction_positive_ = true;
  bool pulse_high_ = false;
  uint32_t last_step_us_ = 0;
  uint32_t steps_per_turn_ = 3200;          // 200-step motor, 1/16 micro-stepping
  int32_t speed_milli_deg_per_s_ = 30000;   // 30 deg/s
  uint32_t interval_us_ = 3750;             // 1e6 / (30 * 3200 / 360)
};

// Handles one command line. Returns true when `reply` holds the reply now; false when the
// reply is deferred until the move finishes (MOVE): then call TurntableMoveReply() once
// moving() turns false.
bool HandleTurntableCommand(TurntableStateMachine& machine, const char* line, uint32_t now_us,
                            char* reply, unsigned reply_size);
void TurntableMoveReply(const TurntableStateMachine& machine, char* reply, unsigned reply_size);

extern const char kTurntableFirmwareVersion[];

}  // namespace lasersnap_fw
