// Minimal register-level UART for the ATmega328P (Arduino Uno), no Arduino core: 115200 baud
// 8N1 at 16 MHz with U2X (UBRR 16, 2.1 % error, as the Arduino core uses). Polled, AVR only.
#pragma once

#include <stdint.h>

namespace lasersnap_fw {

void UartInit();
// Returns -1 when no byte is waiting.
int UartReadByte();
void UartWrite(const char* text);  // blocking
void UartWriteLine(const char* text);  // text + "\r\n"

// Collects bytes into a line; returns true when a full line (without CR/LF) is in `buffer`.
// Over-long lines are truncated to size-1 characters (the command then fails to parse).
class LineAssembler {
 public:
  bool Feed(char c, char* buffer, unsigned size);

 private:
  unsigned length_ = 0;
};

}  // namespace lasersnap_fw
