// Raster controller firmware for an Arduino Uno (ATmega328P, 16 MHz), register-level, no
// Arduino core. Wiring (docs/build-your-own-3d-camera.md):
//   D2  (PD2) flash sync input from the hot shoe X contact, internal pull-up, active low
//   D3  (PD3) y-mirror quarter-position sensor (opto interrupter), internal pull-up, active low
//   D9  (PB1) laser MOSFET gate, active high
//   D13 (PB5) on-board LED, follows the laser
//   USB serial 115200 8N1: the line protocol of firmware/PROTOCOL.md
// Timer1 interrupts every 100 us and steps the shared state machine, so the laser timing
// resolution is 0.1 ms; a serial command being handled can delay one step by < 1 ms.
#include <avr/interrupt.h>
#include <avr/io.h>

#include "../common/avr_uart.h"
#include "raster_state_machine.h"

namespace {

lasersnap_fw::RasterStateMachine g_machine;
volatile uint32_t g_now_us = 0;

}  // namespace

ISR(TIMER1_COMPA_vect) {
  g_now_us += 100;
  const uint8_t pins = PIND;
  const bool flash_active = (pins & (1 << PD2)) == 0;
  const bool mirror_quarter = (pins & (1 << PD3)) == 0;
  g_machine.Step(g_now_us, flash_active, mirror_quarter);
  if (g_machine.laser_on()) {
    PORTB |= (1 << PB1) | (1 << PB5);
  } else {
    PORTB &= static_cast<uint8_t>(~((1 << PB1) | (1 << PB5)));
  }
}

int main() {
  DDRB |= (1 << PB1) | (1 << PB5);  // laser gate + LED: outputs, low
  PORTB &= static_cast<uint8_t>(~((1 << PB1) | (1 << PB5)));
  DDRD &= static_cast<uint8_t>(~((1 << PD2) | (1 << PD3)));
  PORTD |= (1 << PD2) | (1 << PD3);  // pull-ups

  // Timer1, CTC mode 4, prescaler 8 -> 2 MHz, OCR1A 199 -> 100 us.
  TCCR1A = 0;
  TCCR1B = (1 << WGM12) | (1 << CS11);
  OCR1A = 199;
  TIMSK1 = (1 << OCIE1A);

  lasersnap_fw::UartInit();
  sei();
  lasersnap_fw::UartWriteLine("OK lasersnap-raster 1.0 ready");

  lasersnap_fw::LineAssembler assembler;
  char line[64];
  char reply[96];
  for (;;) {
    const int byte = lasersnap_fw::UartReadByte();
    if (byte < 0) continue;
    if (!assembler.Feed(static_cast<char>(byte), line, sizeof(line))) continue;
    cli();
    const uint32_t now_us = g_now_us;
    lasersnap_fw::HandleRasterCommand(g_machine, line, now_us, reply, sizeof(reply));
    sei();
    lasersnap_fw::UartWriteLine(reply);
  }
}
