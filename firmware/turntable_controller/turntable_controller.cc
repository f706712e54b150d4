// LaserSnap turntable controller firmware for an Arduino Uno + A4988/DRV8825 stepper driver,
// register-level (no Arduino core). Wiring (docs/build-your-own-3d-camera.md):
//   D2  (PD2) STEP      D5 (PD5) DIR      D8 (PB0) ENABLE (active low)
//   D9  (PB1) laser 0 MOSFET gate         D10 (PB2) laser 1 MOSFET gate
//   USB serial 115200 8N1: the line protocol of firmware/PROTOCOL.md
// Timer1 interrupts every 100 us and steps the shared state machine.
#include <avr/interrupt.h>
#include <avr/io.h>

#include "../common/avr_uart.h"
#include "turntable_state_machine.h"

namespace {

lasersnap_fw::TurntableStateMachine g_machine;
volatile uint32_t g_now_us = 0;

void SetBit(volatile uint8_t& port, uint8_t bit, bool on) {
  if (on) {
    port |= static_cast<uint8_t>(1 << bit);
  } else {
    port &= static_cast<uint8_t>(~(1 << bit));
  }
}

}  // namespace

ISR(TIMER1_COMPA_vect) {
  g_now_us += 100;
  const lasersnap_fw::TurntableOutputs out = g_machine.Step(g_now_us);
  SetBit(PORTD, PD5, out.direction);
  SetBit(PORTD, PD2, out.step);
  SetBit(PORTB, PB0, !out.motor_enabled);
  SetBit(PORTB, PB1, out.laser[0]);
  SetBit(PORTB, PB2, out.laser[1]);
}

int main() {
  DDRD |= (1 << PD2) | (1 << PD5);
  DDRB |= (1 << PB0) | (1 << PB1) | (1 << PB2);
  PORTB |= (1 << PB0);  // driver disabled until MOTOR ON

  TCCR1A = 0;
  TCCR1B = (1 << WGM12) | (1 << CS11);  // CTC, clk/8
  OCR1A = 199;                          // 100 us
  TIMSK1 = (1 << OCIE1A);

  lasersnap_fw::UartInit();
  sei();
  lasersnap_fw::UartWriteLine("OK lasersnap-turntable 1.0 ready");

  lasersnap_fw::LineAssembler assembler;
  char line[64];
  char reply[96];
  bool reply_pending = false;
  for (;;) {
    if (reply_pending) {
      cli();
      const bool moving = g_machine.moving();
      if (!moving) lasersnap_fw::TurntableMoveReply(g_machine, reply, sizeof(reply));
      sei();
      if (!moving) {
        lasersnap_fw::UartWriteLine(reply);
        reply_pending = false;
      }
    }
    const int byte = lasersnap_fw::UartReadByte();
    if (byte < 0) continue;
    if (!assembler.Feed(static_cast<char>(byte), line, sizeof(line))) continue;
    if (reply_pending) {
      lasersnap_fw::UartWriteLine("ERR busy: moving");
      continue;
    }
    cli();
    const uint32_t now_us = g_now_us;
    const bool ready = lasersnap_fw::HandleTurntableCommand(g_machine, line, now_us, reply,
                                                            sizeof(reply));
    sei();
    if (ready) {
      lasersnap_fw::UartWriteLine(reply);
    } else {
      reply_pending = true;
    }
  }
}
