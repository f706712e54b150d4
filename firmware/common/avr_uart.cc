#include "avr_uart.h"

#ifdef __AVR__
#include <avr/io.h>
#endif

namespace lasersnap_fw {

#ifdef __AVR__
void UartInit() {
  UCSR0A = (1 << U2X0);
  UBRR0H = 0;
  UBRR0L = 16;  // 16 MHz / (8 * (16 + 1)) = 117647 baud ~ 115200
  UCSR0B = (1 << RXEN0) | (1 << TXEN0);
  UCSR0C = (1 << UCSZ01) | (1 << UCSZ00);  // 8N1
}

int UartReadByte() {
  if ((UCSR0A & (1 << RXC0)) == 0) return -1;
  return UDR0;
}

void UartWrite(const char* text) {
  for (; *text != '\0'; ++text) {
    while ((UCSR0A & (1 << UDRE0)) == 0) {
    }
    UDR0 = static_cast<uint8_t>(*text);
  }
}

void UartWriteLine(const char* text) {
  UartWrite(text);
  UartWrite("\r\n");
}
#endif

bool LineAssembler::Feed(char c, char* buffer, unsigned size) {
  if (c == '\r' || c == '\n') {
    if (length_ == 0) return false;  // empty line or the LF of a CRLF
    buffer[length_] = '\0';
    length_ = 0;
    return true;
  }
  if (length_ + 1 < size) buffer[length_++] = c;
  return false;
}

}  // namespace lasersnap_fw
