// The raster controller firmware's state machine (firmware/raster_controller) run on the host
// against a simulated flash signal and y-mirror: laser timing and the sequence of the paper's
// section 3.1.4 (texture shot with the laser off, then the laser lit from the mirror's quarter
// position for laser_on_ms).
#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

#include "../../firmware/raster_controller/raster_state_machine.h"

namespace {

using lasersnap_fw::HandleRasterCommand;
using lasersnap_fw::RasterResult;
using lasersnap_fw::RasterState;
using lasersnap_fw::RasterStateMachine;

constexpr uint32_t kTickUs = 100;  // the firmware's timer period

// A bench: 100-us ticks, a flash signal you can pulse, a mirror with a quarter mark every
// quarter_period_us lasting 1 ms, and a log of laser on/off edges.
struct Bench {
  RasterStateMachine machine;
  uint32_t now_us = 0;
  uint32_t quarter_period_us = 10000;
  uint32_t mirror_phase_us = 3700;  // first mark at 3.7 ms
  std::vector<std::pair<uint32_t, bool>> laser_edges;
  bool laser = false;

  bool MirrorMark(uint32_t t) const {
    if (t < mirror_phase_us) return false;
    return (t - mirror_phase_us) % quarter_period_us < 1000;
  }
  void Run(uint32_t duration_us, uint32_t flash_from_us = 0, uint32_t flash_len_us = 0) {
    for (uint32_t ticks = duration_us / kTickUs; ticks > 0; --ticks) {
      now_us += kTickUs;
      const bool flash = flash_len_us > 0 && now_us - flash_from_us < flash_len_us;
      machine.Step(now_us, flash, MirrorMark(now_us));
      if (machine.laser_on() != laser) {
        laser = machine.laser_on();
        laser_edges.emplace_back(now_us, laser);
      }
    }
  }
  // A 2-ms X-contact closure starting at the next tick.
  void Flash(uint32_t then_run_us) { Run(then_run_us, now_us + kTickUs, 2000); }
  std::string Command(const std::string& line) {
    char reply[128];
    HandleRasterCommand(machine, line.c_str(), now_us, reply, sizeof(reply));
    return reply;
  }
};

TEST(RasterStateMachine, FullSequenceLightsLaserOnlyForSecondPhotoFor20ms) {
  Bench b;
  EXPECT_EQ(b.Command("ARM"), "OK armed");
  EXPECT_EQ(b.machine.state(), RasterState::kArmed);
  b.Run(50000);
  b.Flash(300000);  // texture photo: no laser at all
  EXPECT_EQ(b.machine.state(), RasterState::kTextureDone);
  EXPECT_TRUE(b.laser_edges.empty());

  const uint32_t flash2_us = b.now_us + kTickUs;
  b.Flash(200000);  // laser photo
  ASSERT_EQ(b.laser_edges.size(), 2u);
  const uint32_t on_us = b.laser_edges[0].first, off_us = b.laser_edges[1].first;
  EXPECT_TRUE(b.laser_edges[0].second);
  EXPECT_FALSE(b.laser_edges[1].second);
  // Lit at the first quarter mark after the flash...
  uint32_t first_mark = flash2_us;
  while (!b.MirrorMark(first_mark) || b.MirrorMark(first_mark - kTickUs)) first_mark += kTickUs;
  EXPECT_EQ(on_us, first_mark);
  // ...for the paper's 20 ms, to the tick.
  EXPECT_EQ(off_us - on_us, 20000u);
  std::printf("laser on %.1f ms after the flash, lit %.1f ms\n", (on_us - flash2_us) / 1000.0,
              (off_us - on_us) / 1000.0);
  EXPECT_EQ(b.machine.state(), RasterState::kIdle);
  EXPECT_EQ(b.machine.last_result(), RasterResult::kOk);
  EXPECT_EQ(b.machine.sequence_count(), 1u);
  EXPECT_EQ(b.machine.flash_count(), 2u);
}

TEST(RasterStateMachine, LaserOnTimeAndDelayAreHonoured) {
  Bench b;
  EXPECT_EQ(b.Command("LASER_MS 35"), "OK laser_ms=35");
  EXPECT_EQ(b.Command("DELAY_MS 12"), "OK delay_ms=12");
  b.Command("ARM");
  b.Flash(100000);
  const uint32_t flash2_us = b.now_us + kTickUs;
  b.Flash(200000);
  ASSERT_EQ(b.laser_edges.size(), 2u);
  const uint32_t on_us = b.laser_edges[0].first;
  EXPECT_GE(on_us - flash2_us, 12000u);  // not before the delay has passed
  uint32_t first_mark = flash2_us + 12000;
  while (!b.MirrorMark(first_mark) || b.MirrorMark(first_mark - kTickUs)) first_mark += kTickUs;
  EXPECT_EQ(on_us, first_mark);
  EXPECT_EQ(b.laser_edges[1].first - on_us, 35000u);
}

TEST(RasterStateMachine, IgnoresFlashWhenNotArmedAndDebouncesContactBounce) {
  Bench b;
  b.Flash(100000);
  b.Flash(100000);
  EXPECT_TRUE(b.laser_edges.empty());
  EXPECT_EQ(b.machine.state(), RasterState::kIdle);

  b.Command("ARM");
  // A bouncing contact: three closures within 2 ms count as one flash.
  const uint32_t t0 = b.now_us;
  b.Run(400, t0 + 100, 300);
  b.Run(400, t0 + 600, 200);
  b.Run(100000, t0 + 1000, 300);
  EXPECT_EQ(b.machine.state(), RasterState::kTextureDone);
  EXPECT_TRUE(b.laser_edges.empty());
}

TEST(RasterStateMachine, MirrorThatNeverReachesQuarterPositionTimesOutLaserOff) {
  Bench b;
  b.quarter_period_us = 0xFFFFFFF0u;  // mark never seen again after phase
  b.mirror_phase_us = 0xFFFFFF00u;
  b.Command("ARM");
  b.Flash(100000);
  b.Flash(400000);
  EXPECT_TRUE(b.laser_edges.empty());
  EXPECT_EQ(b.machine.state(), RasterState::kIdle);
  EXPECT_EQ(b.machine.last_result(), RasterResult::kMirrorTimeout);
  EXPECT_NE(b.Command("STATUS").find("result=mirror-timeout"), std::string::npos);
}

TEST(RasterStateMachine, MissingSecondFlashTimesOut) {
  Bench b;
  b.Command("ARM");
  b.Flash(100000);
  b.Run(31000000);  // flash_timeout_ms = 30 s
  EXPECT_EQ(b.machine.state(), RasterState::kIdle);
  EXPECT_EQ(b.machine.last_result(), RasterResult::kFlashTimeout);
}

TEST(RasterStateMachine, ClockWrapAroundDoesNotBreakTiming) {
  Bench b;
  b.now_us = 0xFFFFFFFFu - 30000u;  // wraps 30 ms from now
  b.mirror_phase_us = 0;
  b.quarter_period_us = 10000;
  b.Command("ARM");
  b.Flash(5000);
  b.Flash(100000);
  ASSERT_EQ(b.laser_edges.size(), 2u);
  EXPECT_EQ(b.laser_edges[1].first - b.laser_edges[0].first, 20000u);
}

TEST(RasterStateMachine, LaserTestAndProtocolReplies) {
  Bench b;
  EXPECT_EQ(b.Command("version"), "OK lasersnap-raster 1.0");
  EXPECT_EQ(b.Command("TEST 50"), "OK test 50");
  EXPECT_TRUE(b.machine.laser_on());
  EXPECT_EQ(b.Command("ARM").rfind("ERR busy", 0), 0u);
  b.Run(60000);
  EXPECT_FALSE(b.machine.laser_on());
  ASSERT_EQ(b.laser_edges.size(), 2u);
  // The test starts at the command, the pin follows at the next 100-us tick.
  EXPECT_NEAR(static_cast<double>(b.laser_edges[1].first - b.laser_edges[0].first), 50000.0, 100.0);
  EXPECT_EQ(b.Command("LASER_MS 0").rfind("ERR", 0), 0u);
  EXPECT_EQ(b.Command("LASER_MS 20x").rfind("ERR", 0), 0u);
  EXPECT_EQ(b.Command("LASER_MS 99999999999").rfind("ERR", 0), 0u);
  EXPECT_EQ(b.Command("DELAY_MS 1001").rfind("ERR", 0), 0u);
  EXPECT_EQ(b.Command("TEST").rfind("ERR", 0), 0u);
  EXPECT_EQ(b.Command("FROB").rfind("ERR unknown command", 0), 0u);
  EXPECT_EQ(b.Command("").rfind("ERR", 0), 0u);
  EXPECT_EQ(b.Command("STATUS"),
            "OK state=idle result=none laser_ms=20 delay_ms=0 flashes=0 sequences=0");
  b.Command("ARM");
  EXPECT_EQ(b.Command("DISARM"), "OK idle");
  EXPECT_NE(b.Command("STATUS").find("result=disarmed"), std::string::npos);
}

}  // namespace
