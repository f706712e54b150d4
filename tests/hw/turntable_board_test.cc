// Turntable boards (horus-fw, FabScanPi, LaserSnap firmware) through the host clients against
// simulated boards on real pseudo-terminals: moves, lasers, and boards that stop answering,
// answer garbage or vanish: clear error, bounded time.
#include <gtest/gtest.h>

#include <chrono>
#include <memory>

#include "lasersnap/hw/hw_error.h"
#include "lasersnap/hw/turntable_board.h"

namespace lasersnap::hw {
namespace {

using Clock = std::chrono::steady_clock;

BoardOptions Fast() {
  BoardOptions o;
  o.reply_timeout_ms = 300;
  o.greeting_timeout_ms = 500;
  o.speed_deg_s = 200.0;
  return o;
}

class Boards : public ::testing::TestWithParam<std::string> {};

TEST_P(Boards, MovesAndLasersReachTheTable) {
  auto state = std::make_shared<SimTableState>();
  auto sim = MakeSimulatedBoard(GetParam(), state);
  auto board = OpenTurntableBoard(GetParam(), sim->slave_path(), Fast());
  EXPECT_FALSE(board->Firmware().empty());
  board->SetMotor(true);
  EXPECT_TRUE(state->motor);
  board->SetOrigin();
  const double start = state->angle_deg;
  for (int k = 1; k <= 10; ++k) {
    board->RotateTo(k * 4.5);
    EXPECT_NEAR(state->angle_deg - start, k * 4.5, 360.0 / 3200) << "step " << k;
  }
  board->RotateTo(0.0);
  EXPECT_NEAR(state->angle_deg - start, 0.0, 1e-9);
  board->SetLaser(0, true);
  EXPECT_TRUE(state->laser[0]);
  EXPECT_FALSE(state->laser[1]);
  board->SetLaser(1, true);
  board->SetLaser(0, false);
  EXPECT_FALSE(state->laser[0]);
  EXPECT_TRUE(state->laser[1]);
  board->SetMotor(false);
  EXPECT_FALSE(state->motor);
  EXPECT_EQ(board->angle_deg(), 0.0);
}

TEST_P(Boards, StallGarbageVanishGiveClearBoundedErrors) {
  for (int mode = 0; mode < 3; ++mode) {
    auto state = std::make_shared<SimTableState>();
    PtyFaults f;
    // Connect takes up to 3 commands; break the 6th (a move).
    (mode == 0 ? f.stall_after : mode == 1 ? f.garbage_after : f.vanish_after) = 5;
    auto sim = MakeSimulatedBoard(GetParam(), state, f);
    auto board = OpenTurntableBoard(GetParam(), sim->slave_path(), Fast());
    board->SetMotor(true);
    board->SetOrigin();
    const auto t0 = Clock::now();
    try {
      for (int k = 1; k <= 20; ++k) board->RotateTo(k * 1.0);
      ADD_FAILURE() << "no error, mode " << mode;
    } catch (const HardwareError& e) {
      const HwErrorKind expected = mode == 0   ? HwErrorKind::kTimeout
                                   : mode == 1 ? HwErrorKind::kProtocol
                                               : HwErrorKind::kDisconnected;
      EXPECT_EQ(e.kind(), expected) << e.what();
      EXPECT_NE(std::string(e.what()).find(sim->slave_path()), std::string::npos);
      std::printf("%s %s: %s\n", GetParam().c_str(), HwErrorKindName(e.kind()), e.what());
    }
    EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 6.0);
  }
}

INSTANTIATE_TEST_SUITE_P(AllBoards, Boards, ::testing::Values("horus", "fabscan", "lasersnap"));

TEST(Boards, WrongBoardTypeIsAClearProtocolError) {
  auto state = std::make_shared<SimTableState>();
  auto fabscan = MakeSimulatedBoard("fabscan", state);
  const auto t0 = Clock::now();
  try {
    OpenTurntableBoard("horus", fabscan->slave_path(), Fast());
    FAIL();
  } catch (const HardwareError& e) {
    EXPECT_EQ(e.kind(), HwErrorKind::kProtocol);
    EXPECT_NE(std::string(e.what()).find("Horus 0.2"), std::string::npos) << e.what();
  }
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 4.0);
  auto horus = MakeSimulatedBoard("horus", state);
  EXPECT_THROW(OpenTurntableBoard("lasersnap", horus->slave_path(), Fast()), HardwareError);
  EXPECT_THROW(OpenTurntableBoard("ciclop9000", horus->slave_path(), Fast()), Error);
  try {
    OpenTurntableBoard("horus", "/dev/ttyLASERSNAP_NONE", Fast());
    FAIL();
  } catch (const HardwareError& e) {
    EXPECT_EQ(e.kind(), HwErrorKind::kNoDevice);
  }
}

TEST(Boards, HorusRefusalIsReported) {
  auto state = std::make_shared<SimTableState>();
  auto sim = MakeSimulatedBoard("horus", state);
  auto board = OpenTurntableBoard("horus", sim->slave_path(), Fast());
  EXPECT_THROW(board->SetLaser(2, true), Error);
}

}  // namespace
}  // namespace lasersnap::hw
