#include "raster_state_machine.h"

#include <stdio.h>

#include "../common/line_protocol.h"

namespace lasersnap_fw {

const char kRasterFirmwareVersion[] = "lasersnap-raster 1.0";

namespace {
inline uint32_t Elapsed(uint32_t now_us, uint32_t since_us) { return now_us - since_us; }
inline uint32_t MsToUs(uint16_t ms) { return static_cast<uint32_t>(ms) * 1000u; }
}  // namespace

const char* RasterStateName(RasterState state) {
  switch (state) {
    case RasterState::kIdle: return "idle";
    case RasterState::kArmed: return "armed";
    case RasterState::kTextureDone: return "texture-done";
    case RasterState::kDelay: return "delay";
    case RasterState::kWaitMirror: return "wait-mirror";
    case RasterState::kLaserOn: return "laser-on";
    case RasterState::kTest: return "test";
  }
  return "?";
}

const char* RasterResultName(RasterResult result) {
  switch (result) {
    case RasterResult::kNone: return "none";
    case RasterResult::kOk: return "ok";
    case RasterResult::kFlashTimeout: return "flash-timeout";
    case RasterResult::kMirrorTimeout: return "mirror-timeout";
    case RasterResult::kDisarmed: return "disarmed";
  }
  return "?";
}

void RasterStateMachine::Enter(RasterState state, uint32_t now_us) {
  state_ = state;
  state_since_us_ = now_us;
  if (state == RasterState::kLaserOn || state == RasterState::kTest) laser_started_us_ = now_us;
}

void RasterStateMachine::Finish(RasterResult result) {
  last_result_ = result;
  if (result == RasterResult::kOk) ++sequences_;
  state_ = RasterState::kIdle;
}

void RasterStateMachine::Arm(uint32_t now_us) {
  if (state_ == RasterState::kTest) return;  // a test finishes first; host sees state=test
  last_result_ = RasterResult::kNone;
  Enter(RasterState::kArmed, now_us);
}

void RasterStateMachine::Disarm() {
  if (state_ != RasterState::kIdle && state_ != RasterState::kTest) {
    Finish(RasterResult::kDisarmed);
  }
  if (state_ == RasterState::kTest) state_ = RasterState::kIdle;
}

bool RasterStateMachine::SetLaserOnMs(uint16_t ms) {
  if (ms < 1 || ms > 1000) return false;
  config_.laser_on_ms = ms;
  return true;
}

bool RasterStateMachine::SetDelayMs(uint16_t ms) {
  if (ms > 1000) return false;
  config_.delay_ms = ms;
  return true;
}

bool RasterStateMachine::LaserTest(uint16_t ms, uint32_t now_us) {
  if (ms < 1 || ms > 5000 || state_ != RasterState::kIdle) return false;
  test_ms_ = ms;
  Enter(RasterState::kTest, now_us);
  return true;
}

void RasterStateMachine::Step(uint32_t now_us, bool flash_active, bool mirror_quarter) {
  // Edge detection with debounce: a flash edge within debounce_ms of the previous accepted
  // one is contact bounce of the same flash.
  bool flash_edge = false;
  if (flash_active && !prev_flash_) {
    if (!have_flash_ || Elapsed(now_us, last_flash_us_) >= MsToUs(config_.debounce_ms)) {
      flash_edge = true;
      have_flash_ = true;
      last_flash_us_ = now_us;
      ++flash_count_;
    }
  }
  const bool mirror_edge = mirror_quarter && !prev_mirror_;
  prev_flash_ = flash_active;
  prev_mirror_ = mirror_quarter;

  const uint32_t in_state = Elapsed(now_us, state_since_us_);
  switch (state_) {
    case RasterState::kIdle:
      break;
    case RasterState::kArmed:
      if (flash_edge) {
        Enter(RasterState::kTextureDone, now_us);  // texture photo: laser stays off
      } else if (in_state >= MsToUs(config_.flash_timeout_ms)) {
        Finish(RasterResult::kFlashTimeout);
      }
      break;
    case RasterState::kTextureDone:
      if (flash_edge) {
        if (config_.delay_ms > 0) {
          Enter(RasterState::kDelay, now_us);
        } else {
          Enter(RasterState::kWaitMirror, now_us);
        }
      } else if (in_state >= MsToUs(config_.flash_timeout_ms)) {
        Finish(RasterResult::kFlashTimeout);
      }
      break;
    case RasterState::kDelay:
      if (in_state >= MsToUs(config_.delay_ms)) Enter(RasterState::kWaitMirror, now_us);
      break;
    case RasterState::kWaitMirror:
      // The raster is only complete when the laser is lit from a known mirror phase: wait for
      // the quarter-position mark, then light it for exactly laser_on_ms.
      if (mirror_edge) {
        Enter(RasterState::kLaserOn, now_us);
      } else if (in_state >= MsToUs(config_.mirror_timeout_ms)) {
        Finish(RasterResult::kMirrorTimeout);
      }
      break;
    case RasterState::kLaserOn:
      if (in_state >= MsToUs(config_.laser_on_ms)) Finish(RasterResult::kOk);
      break;
    case RasterState::kTest:
      if (in_state >= MsToUs(test_ms_)) state_ = RasterState::kIdle;
      break;
  }
}

void HandleRasterCommand(RasterStateMachine& machine, const char* line, uint32_t now_us,
                         char* reply, unsigned reply_size) {
  char word[16];
  const char* rest = SplitCommand(line, word, sizeof(word));
  uint32_t value = 0;
  if (word[0] == '\0') {
    snprintf(reply, reply_size, "ERR empty command");
  } else if (StringsEqual(word, "VERSION")) {
    snprintf(reply, reply_size, "OK %s", kRasterFirmwareVersion);
  } else if (StringsEqual(word, "PING")) {
    snprintf(reply, reply_size, "OK pong");
  } else if (StringsEqual(word, "ARM")) {
    if (machine.state() == RasterState::kTest) {
      snprintf(reply, reply_size, "ERR busy: laser test running");
    } else {
      machine.Arm(now_us);
      snprintf(reply, reply_size, "OK armed");
    }
  } else if (StringsEqual(word, "DISARM")) {
    machine.Disarm();
    snprintf(reply, reply_size, "OK idle");
  } else if (StringsEqual(word, "STATUS")) {
    snprintf(reply, reply_size,
             "OK state=%s result=%s laser_ms=%u delay_ms=%u flashes=%lu sequences=%lu",
             RasterStateName(machine.state()), RasterResultName(machine.last_result()),
             static_cast<unsigned>(machine.config().laser_on_ms),
             static_cast<unsigned>(machine.config().delay_ms),
             static_cast<unsigned long>(machine.flash_count()),
             static_cast<unsigned long>(machine.sequence_count()));
  } else if (StringsEqual(word, "LASER_MS")) {
    if (*rest == '\0') {
      snprintf(reply, reply_size, "OK laser_ms=%u",
               static_cast<unsigned>(machine.config().laser_on_ms));
    } else if (ParseUnsigned(rest, 60000, &value) &&
               machine.SetLaserOnMs(static_cast<uint16_t>(value))) {
      snprintf(reply, reply_size, "OK laser_ms=%u", static_cast<unsigned>(value));
    } else {
      snprintf(reply, reply_size, "ERR laser_ms must be 1..1000");
    }
  } else if (StringsEqual(word, "DELAY_MS")) {
    if (*rest == '\0') {
      snprintf(reply, reply_size, "OK delay_ms=%u",
               static_cast<unsigned>(machine.config().delay_ms));
    } else if (ParseUnsigned(rest, 60000, &value) &&
               machine.SetDelayMs(static_cast<uint16_t>(value))) {
      snprintf(reply, reply_size, "OK delay_ms=%u", static_cast<unsigned>(value));
    } else {
      snprintf(reply, reply_size, "ERR delay_ms must be 0..1000");
    }
  } else if (StringsEqual(word, "TEST")) {
    if (!ParseUnsigned(rest, 60000, &value) || value < 1 || value > 5000) {
      snprintf(reply, reply_size, "ERR test needs a duration 1..5000 ms");
    } else if (!machine.LaserTest(static_cast<uint16_t>(value), now_us)) {
      snprintf(reply, reply_size, "ERR busy: state=%s", RasterStateName(machine.state()));
    } else {
      snprintf(reply, reply_size, "OK test %lu", static_cast<unsigned long>(value));
    }
  } else {
    snprintf(reply, reply_size, "ERR unknown command '%s'", word);
  }
}

}  // namespace lasersnap_fw
