#include "turntable_state_machine.h"

#include <stdio.h>

#include "../common/line_protocol.h"

namespace lasersnap_fw {

const char kTurntableFirmwareVersion[] = "lasersnap-turntable 1.0";

void TurntableStateMachine::SetLaser(int index, bool on) {
  if (index >= 0 && index < 2) lasers_[index] = on;
}

bool TurntableStateMachine::StartMove(int32_t milli_deg, uint32_t now_us) {
  if (moving() || !motor_on_) return false;
  const bool positive = milli_deg >= 0;
  const int64_t magnitude = positive ? milli_deg : -static_cast<int64_t>(milli_deg);
  // steps = |deg| * steps_per_turn / 360, rounded to the nearest step.
  remaining_steps_ = static_cast<uint32_t>((magnitude * steps_per_turn_ + 180000) / 360000);
  direction_positive_ = positive;
  last_step_us_ = now_us - interval_us_;  // first step at once
  return true;
}

bool TurntableStateMachine::SetSpeed(int32_t milli_deg_per_s) {
  if (milli_deg_per_s < 100 || milli_deg_per_s > 360000) return false;
  speed_milli_deg_per_s_ = milli_deg_per_s;
  UpdateInterval();
  return true;
}

bool TurntableStateMachine::SetStepsPerTurn(uint32_t steps) {
  if (steps < 200 || steps > 200000 || moving()) return false;
  steps_per_turn_ = steps;
  UpdateInterval();
  return true;
}

void TurntableStateMachine::UpdateInterval() {
  // interval_us = 1e6 / (speed_deg_s * steps_per_turn / 360) = 3.6e11 / (mdeg_s * spt)
  const int64_t denom = static_cast<int64_t>(speed_milli_deg_per_s_) * steps_per_turn_;
  int64_t interval = 360000000000LL / (denom > 0 ? denom : 1);
  if (interval < 200) interval = 200;  // a pulse takes two 100-us ticks
  interval_us_ = static_cast<uint32_t>(interval);
}

int32_t TurntableStateMachine::position_milli_deg() const {
  const int64_t p = static_cast<int64_t>(position_steps_) * 360000;
  const int64_t spt = steps_per_turn_;
  return static_cast<int32_t>(p >= 0 ? (p + spt / 2) / spt : (p - spt / 2) / spt);
}

TurntableOutputs TurntableStateMachine::Step(uint32_t now_us) {
  if (pulse_high_) {
    pulse_high_ = false;  // pulse width = one tick
  } else if (remaining_steps_ > 0 && motor_on_ && now_us - last_step_us_ >= interval_us_) {
    pulse_high_ = true;
    last_step_us_ = now_us;
    --remaining_steps_;
    position_steps_ += direction_positive_ ? 1 : -1;
  } else if (!motor_on_) {
    remaining_steps_ = 0;  // motor switched off mid-move: the move is abandoned
  }
  TurntableOutputs out;
  out.step = pulse_high_;
  out.direction = direction_positive_;
  out.motor_enabled = motor_on_;
  out.laser[0] = lasers_[0];
  out.laser[1] = lasers_[1];
  return out;
}

void TurntableMoveReply(const TurntableStateMachine& machine, char* reply, unsigned reply_size) {
  snprintf(reply, reply_size, "OK pos_mdeg=%ld", static_cast<long>(machine.position_milli_deg()));
}

bool HandleTurntableCommand(TurntableStateMachine& machine, const char* line, uint32_t now_us,
                            char* reply, unsigned reply_size) {
  char word[16], arg[16];
  const char* rest = SplitCommand(line, word, sizeof(word));
  uint32_t value = 0;
  int32_t milli = 0;
  if (word[0] == '\0') {
    snprintf(reply, reply_size, "ERR empty command");
  } else if (StringsEqual(word, "VERSION")) {
    snprintf(reply, reply_size, "OK %s", kTurntableFirmwareVersion);
  } else if (StringsEqual(word, "MOTOR")) {
    SplitCommand(rest, arg, sizeof(arg));
    if (StringsEqual(arg, "ON") || StringsEqual(arg, "OFF")) {
      machine.SetMotor(StringsEqual(arg, "ON"));
      snprintf(reply, reply_size, "OK motor=%s", machine.motor_on() ? "on" : "off");
    } else {
      snprintf(reply, reply_size, "ERR motor needs ON or OFF");
    }
  } else if (StringsEqual(word, "LASER")) {
    const char* state = SplitCommand(rest, arg, sizeof(arg));
    char onoff[8];
    SplitCommand(state, onoff, sizeof(onoff));
    if ((StringsEqual(arg, "0") || StringsEqual(arg, "1")) &&
        (StringsEqual(onoff, "ON") || StringsEqual(onoff, "OFF"))) {
      const int index = arg[0] - '0';
      machine.SetLaser(index, StringsEqual(onoff, "ON"));
      snprintf(reply, reply_size, "OK laser%d=%s", index, machine.laser(index) ? "on" : "off");
    } else {
      snprintf(reply, reply_size, "ERR laser needs 0|1 ON|OFF");
    }
  } else if (StringsEqual(word, "ORIGIN")) {
    if (machine.moving()) {
      snprintf(reply, reply_size, "ERR busy: moving");
    } else {
      machine.SetOrigin();
      snprintf(reply, reply_size, "OK pos_mdeg=0");
    }
  } else if (StringsEqual(word, "MOVE")) {
    if (!ParseMilli(rest, &milli)) {
      snprintf(reply, reply_size, "ERR move needs degrees, e.g. MOVE 0.9");
    } else if (!machine.motor_on()) {
      snprintf(reply, reply_size, "ERR motor is off (MOTOR ON first)");
    } else if (!machine.StartMove(milli, now_us)) {
      snprintf(reply, reply_size, "ERR busy: moving");
    } else {
      return false;  // replied when the move ends
    }
  } else if (StringsEqual(word, "SPEED")) {
    if (ParseMilli(rest, &milli) && machine.SetSpeed(milli)) {
      snprintf(reply, reply_size, "OK speed_mdeg_s=%ld", static_cast<long>(milli));
    } else {
      snprintf(reply, reply_size, "ERR speed must be 0.1..360 deg/s");
    }
  } else if (StringsEqual(word, "STEPS_PER_TURN")) {
    if (ParseUnsigned(rest, 200000, &value) && machine.SetStepsPerTurn(value)) {
      snprintf(reply, reply_size, "OK steps_per_turn=%lu", static_cast<unsigned long>(value));
    } else {
      snprintf(reply, reply_size, "ERR steps_per_turn must be 200..200000, not while moving");
    }
  } else if (StringsEqual(word, "STATUS")) {
    snprintf(reply, reply_size, "OK pos_mdeg=%ld moving=%d motor=%d laser0=%d laser1=%d",
             static_cast<long>(machine.position_milli_deg()), machine.moving() ? 1 : 0,
             machine.motor_on() ? 1 : 0, machine.laser(0) ? 1 : 0, machine.laser(1) ? 1 : 0);
  } else {
    snprintf(reply, reply_size, "ERR unknown command '%s'", word);
  }
  return true;
}

}  // namespace lasersnap_fw
