// The turntable firmware's state machine (firmware/turntable_controller) on the host: step
// counts, direction, speed and the deferred MOVE reply.
#include <gtest/gtest.h>

#include <string>

#include "../../firmware/turntable_controller/turntable_state_machine.h"

namespace {

using lasersnap_fw::HandleTurntableCommand;
using lasersnap_fw::TurntableStateMachine;

struct Bench {
  TurntableStateMachine machine;
  uint32_t now_us = 0;
  int rising_edges = 0;
  bool last_step = false;
  bool direction = false;
  uint32_t first_edge_us = 0, last_edge_us = 0;
  std::string Command(const std::string& line, bool* deferred = nullptr) {
    char reply[128] = {0};
    const bool ready = HandleTurntableCommand(machine, line.c_str(), now_us, reply, sizeof(reply));
    if (deferred) *deferred = !ready;
    return reply;
  }
  // Runs until the move is done (or max_us); returns the elapsed time.
  uint32_t RunMove(uint32_t max_us) {
    const uint32_t start = now_us;
    while (now_us - start < max_us) {
      now_us += 100;
      const auto out = machine.Step(now_us);
      if (out.step && !last_step) {
        if (rising_edges == 0) first_edge_us = now_us;
        last_edge_us = now_us;
        ++rising_edges;
        direction = out.direction;
      }
      last_step = out.step;
      if (!machine.moving()) break;
    }
    return now_us - start;
  }
};

TEST(TurntableStateMachine, MoveMakesTheRightNumberOfStepsAtTheSetSpeed) {
  Bench b;
  EXPECT_EQ(b.Command("MOTOR ON"), "OK motor=on");
  EXPECT_EQ(b.Command("SPEED 45"), "OK speed_mdeg_s=45000");
  bool deferred = false;
  b.Command("MOVE 9", &deferred);
  EXPECT_TRUE(deferred);
  b.RunMove(5000000);
  EXPECT_EQ(b.rising_edges, 80);  // 9 deg * 3200 / 360
  EXPECT_TRUE(b.direction);
  // 45 deg/s at 3200 steps per turn = 400 steps/s = one step every 2.5 ms.
  EXPECT_NEAR((b.last_edge_us - b.first_edge_us) / 79.0, 2500.0, 100.0);
  char reply[64];
  lasersnap_fw::TurntableMoveReply(b.machine, reply, sizeof(reply));
  EXPECT_STREQ(reply, "OK pos_mdeg=9000");
}

TEST(TurntableStateMachine, NegativeAndFractionalMovesAndOrigin) {
  Bench b;
  b.Command("MOTOR ON");
  b.Command("MOVE -0.9");
  b.RunMove(5000000);
  EXPECT_EQ(b.rising_edges, 8);
  EXPECT_FALSE(b.direction);
  EXPECT_EQ(b.machine.position_steps(), -8);
  EXPECT_EQ(b.Command("ORIGIN"), "OK pos_mdeg=0");
  EXPECT_EQ(b.machine.position_steps(), 0);
  EXPECT_EQ(b.Command("STATUS"), "OK pos_mdeg=0 moving=0 motor=1 laser0=0 laser1=0");
}

TEST(TurntableStateMachine, RefusesBadCommands) {
  Bench b;
  EXPECT_EQ(b.Command("MOVE 10").rfind("ERR motor is off", 0), 0u);
  b.Command("MOTOR ON");
  EXPECT_EQ(b.Command("MOVE ten").rfind("ERR", 0), 0u);
  EXPECT_EQ(b.Command("SPEED 0").rfind("ERR", 0), 0u);
  EXPECT_EQ(b.Command("LASER 2 ON").rfind("ERR", 0), 0u);
  EXPECT_EQ(b.Command("LASER 1 ON"), "OK laser1=on");
  EXPECT_TRUE(b.machine.laser(1));
  b.Command("MOVE 90");
  EXPECT_EQ(b.Command("MOVE 1").rfind("ERR busy", 0), 0u);
  EXPECT_EQ(b.Command("WHAT").rfind("ERR unknown", 0), 0u);
}

}  // namespace
