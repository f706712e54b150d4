// A serial port over POSIX termios (no Qt): raw 8N1, bounded timeouts on every read and write,
// reconnection after the device went away. Used for the raster controller and turntable boards.
#pragma once

#include <chrono>
#include <optional>
#include <string>
#include <string_view>

namespace lasersnap::hw {

struct SerialOptions {
  int baud = 115200;                  // 9600, 19200, 38400, 57600, 115200, 230400
  int write_timeout_ms = 1000;
  // After opening: wait this long and drop what arrived (boot greeting of an Arduino that
  // resets on open). 0 = keep it.
  int settle_ms = 0;
};

class SerialPort {
 public:
  // Opens and configures `path` (e.g. /dev/ttyACM0, /dev/pts/3). Throws HardwareError:
  // kNoDevice when it does not exist, kBusy when another program holds it (TIOCEXCL/flock),
  // kIo otherwise.
  SerialPort(std::string path, SerialOptions options = {});
  ~SerialPort();
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;

  const std::string& path() const { return path_; }
  bool is_open() const { return fd_ >= 0; }

  // Writes all bytes or throws (kTimeout, kDisconnected).
  void Write(std::string_view data);
  // Reads one line terminated by '\n' (a trailing '\r' is dropped), waiting at most
  // timeout_ms overall. Returns nullopt on timeout (partial data stays buffered).
  // Throws HardwareError(kDisconnected) when the device went away.
  std::optional<std::string> ReadLine(int timeout_ms);
  // Reads until `terminator` has been received (returned text includes everything before it,
  // not the terminator). nullopt on timeout.
  std::optional<std::string> ReadUntil(std::string_view terminator, int timeout_ms);
  // Drops buffered and pending input.
  void DiscardInput();
  // Closes and opens the same path again, retrying for up to timeout_ms (a USB serial device
  // re-enumerating after a glitch). Throws the last open error when it never came back.
  void Reconnect(int timeout_ms);
  void Close();
  // Bytes received but not yet returned by ReadLine/ReadUntil.
  const std::string& buffered() const { return buffer_; }

 private:
  void Open();
  // Reads what is available within timeout_ms into buffer_; false on timeout.
  bool Fill(int timeout_ms);

  std::string path_;
  SerialOptions options_;
  int fd_ = -1;
  std::string buffer_;
};

}  // namespace lasersnap::hw
