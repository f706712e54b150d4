// Raster controller state machine (paper section 3.1.4, Figure 5): the camera's flash signal
// drives the laser of the raster generator. Plain C++ with no Arduino, no heap and no C++
// standard library so the same file builds into the AVR firmware (avr-g++) and the host tests.
//
// Sequence after ARM:
//   armed --first flash edge--> texture shot (laser stays off) --second flash edge-->
//   [optional delay] --> wait for the y-mirror's quarter-position sensor edge --> laser on for
//   laser_on_ms (20 ms in the paper) --> idle (sequence complete, fired = 1).
// Timeouts bring it back to idle with an error code so a lost flash never leaves it armed.
// Times are microseconds on a free-running 32-bit clock; differences use unsigned wrap-around.
#pragma once

#include <stdint.h>

namespace lasersnap_fw {

enum class RasterState : uint8_t {
  kIdle = 0,         // not armed: flash edges are ignored
  kArmed = 1,        // waiting for the first flash (texture photo)
  kTextureDone = 2,  // texture photo taken, waiting for the second flash
  kDelay = 3,        // second flash seen, waiting delay_ms
  kWaitMirror = 4,   // waiting for the mirror's quarter position
  kLaserOn = 5,      // laser lit for laser_on_ms
  kTest = 6,         // laser test: lit for test_ms regardless of flash and mirror
};

enum class RasterResult : uint8_t {
  kNone = 0,           // no sequence finished since boot / last ARM
  kOk = 1,             // laser fired during the second photo
  kFlashTimeout = 2,   // armed, but a flash did not come within flash_timeout_ms
  kMirrorTimeout = 3,  // no quarter-position edge within mirror_timeout_ms after the flash
  kDisarmed = 4,       // the host disarmed before the sequence finished
};

struct RasterConfig {
  uint16_t laser_on_ms = 20;        // the paper's 20 ms
  uint16_t delay_ms = 0;            // extra wait after the second flash edge
  uint16_t flash_timeout_ms = 30000;
  uint16_t mirror_timeout_ms = 200;
  uint16_t debounce_ms = 5;         // flash edges closer than this to the previous are bounce
};

const char* RasterStateName(RasterState state);
const char* RasterResultName(RasterResult result);

class RasterStateMachine {
 public:
  RasterStateMachine() = default;

  // Commands from the serial link. Return false when refused (e.g. value out of range).
  void Arm(uint32_t now_us);
  void Disarm();
  bool SetLaserOnMs(uint16_t ms);  // 1..1000
  bool SetDelayMs(uint16_t ms);    // 0..1000
  bool LaserTest(uint16_t ms, uint32_t now_us);  // 1..5000, only when idle

  // Called periodically (the firmware: every 100 us from a timer interrupt) with the current
  // levels: flash_active = the hot-shoe X contact is closed; mirror_quarter = the y-mirror
  // position sensor sees its mark. Edges are detected here.
  void Step(uint32_t now_us, bool flash_active, bool mirror_quarter);

  bool laser_on() const { return state_ == RasterState::kLaserOn || state_ == RasterState::kTest; }
  RasterState state() const { return state_; }
  RasterResult last_result() const { return last_result_; }
  const RasterConfig& config() const { return config_; }
  uint32_t flash_count() const { return flash_count_; }      // flash edges accepted since boot
  uint32_t sequence_count() const { return sequences_; }     // completed sequences (kOk)
  uint32_t last_laser_on_us() const { return laser_started_us_; }

 private:
  void Enter(RasterState state, uint32_t now_us);
  void Finish(RasterResult result);

  RasterConfig config_;
  RasterState state_ = RasterState::kIdle;
  RasterResult last_result_ = RasterResult::kNone;
  uint32_t state_since_us_ = 0;
  uint32_t last_flash_us_ = 0;
  bool have_flash_ = false;
  bool prev_flash_ = false;
  bool prev_mirror_ = false;
  uint16_t test_ms_ = 0;
  uint32_t laser_started_us_ = 0;
  uint32_t flash_count_ = 0;
  uint32_t sequences_ = 0;
};

// The serial line protocol of firmware/PROTOCOL.md. One command a line; every command gets
// exactly one reply line starting with "OK" or "ERR". Writes a NUL-terminated reply into
// `reply` (capacity `reply_size`, >= 64) without the line terminator.
void HandleRasterCommand(RasterStateMachine& machine, const char* line, uint32_t now_us,
                         char* reply, unsigned reply_size);

extern const char kRasterFirmwareVersion[];

}  // namespace lasersnap_fw
