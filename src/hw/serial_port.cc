#include "lasersnap/hw/serial_port.h"

#include <fcntl.h>
#include <poll.h>
#include <sys/file.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <thread>

#include "lasersnap/hw/hw_error.h"

namespace lasersnap::hw {

namespace {

using Clock = std::chrono::steady_clock;

speed_t BaudConstant(int baud, const std::string& path) {
  switch (baud) {
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    default:
      throw Error(ExitCode::kUsage, "serial port " + path + ": unsupported baud rate " +
                                        std::to_string(baud) +
                                        " (use 9600, 19200, 38400, 57600, 115200 or 230400)");
  }
}

int RemainingMs(Clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
  return left.count() < 0 ? 0 : static_cast<int>(left.count());
}

bool IsGoneErrno(int e) { return e == EIO || e == ENXIO || e == ENODEV || e == EBADF; }

}  // namespace

SerialPort::SerialPort(std::string path, SerialOptions options)
    : path_(std::move(path)), options_(options) {
  BaudConstant(options_.baud, path_);
  Open();
}

SerialPort::~SerialPort() { Close(); }

void SerialPort::Close() {
  if (fd_ >= 0) {
    ::flock(fd_, LOCK_UN);
    ::close(fd_);
  }
  fd_ = -1;
  buffer_.clear();
}

void SerialPort::Open() {
  const int fd = ::open(path_.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    const int e = errno;
    if (e == ENOENT || e == ENODEV || e == ENXIO) {
      throw HardwareError(HwErrorKind::kNoDevice,
                          "serial port " + path_ + " does not exist: is the controller plugged "
                          "in? (ls /dev/ttyACM* /dev/ttyUSB*)");
    }
    if (e == EBUSY) {
      throw HardwareError(HwErrorKind::kBusy, "serial port " + path_ +
                                                  " is busy: close the other program using it");
    }
    if (e == EACCES) {
      throw HardwareError(HwErrorKind::kIo, "serial port " + path_ +
                                                " is not accessible: add yourself to the "
                                                "'dialout' group");
    }
    throw HardwareError(HwErrorKind::kIo, "cannot open serial port " + path_ + ": " +
                                              std::strerror(e));
  }
  // Two programs talking to one controller interleave commands: refuse a second user.
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    ::close(fd);
    throw HardwareError(HwErrorKind::kBusy,
                        "serial port " + path_ + " is busy: another program has it open");
  }
  termios tio{};
  if (::tcgetattr(fd, &tio) != 0) {
    const int e = errno;
    ::close(fd);
    throw HardwareError(HwErrorKind::kIo, "serial port " + path_ + " is not a terminal device: " +
                                              std::strerror(e));
  }
  ::cfmakeraw(&tio);
  tio.c_cflag |= CLOCAL | CREAD;
  tio.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | CRTSCTS);
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  const speed_t speed = BaudConstant(options_.baud, path_);
  ::cfsetispeed(&tio, speed);
  ::cfsetospeed(&tio, speed);
  if (::tcsetattr(fd, TCSANOW, &tio) != 0) {
    const int e = errno;
    ::close(fd);
    throw HardwareError(HwErrorKind::kIo, "cannot configure serial port " + path_ + ": " +
                                              std::strerror(e));
  }
  fd_ = fd;
  buffer_.clear();
  if (options_.settle_ms > 0) {
    std::this_thread::sleep_for(std::chrono::milliseconds(options_.settle_ms));
    DiscardInput();
  }
}

void SerialPort::Reconnect(int timeout_ms) {
  Close();
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    try {
      Open();
      return;
    } catch (const HardwareError& e) {
      if (e.kind() == HwErrorKind::kBusy || Clock::now() >= deadline) {
        throw HardwareError(e.kind() == HwErrorKind::kNoDevice ? HwErrorKind::kDisconnected
                                                               : e.kind(),
                            std::string("reconnecting: ") + e.what());
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
}

void SerialPort::Write(std::string_view data) {
  if (fd_ < 0) throw HardwareError(HwErrorKind::kDisconnected, "serial port " + path_ + " is closed");
  const auto deadline = Clock::now() + std::chrono::milliseconds(options_.write_timeout_ms);
  size_t done = 0;
  while (done < data.size()) {
    const ssize_t n = ::write(fd_, data.data() + done, data.size() - done);
    if (n > 0) {
      done += static_cast<size_t>(n);
      continue;
    }
    const int e = errno;
    if (n < 0 && e != EAGAIN && e != EINTR) {
      throw HardwareError(IsGoneErrno(e) ? HwErrorKind::kDisconnected : HwErrorKind::kIo,
                          "writing to " + path_ + " failed: " + std::strerror(e) +
                              (IsGoneErrno(e) ? " (device unplugged?)" : ""));
    }
    const int left = RemainingMs(deadline);
    if (left == 0) {
      throw HardwareError(HwErrorKind::kTimeout, "writing to " + path_ + " timed out after " +
                                                     std::to_string(options_.write_timeout_ms) +
                                                     " ms");
    }
    pollfd p{fd_, POLLOUT, 0};
    ::poll(&p, 1, left);
  }
}

bool SerialPort::Fill(int timeout_ms) {
  if (fd_ < 0) throw HardwareError(HwErrorKind::kDisconnected, "serial port " + path_ + " is closed");
  pollfd p{fd_, POLLIN, 0};
  const int r = ::poll(&p, 1, timeout_ms);
  if (r < 0) {
    if (errno == EINTR) return false;
    throw HardwareError(HwErrorKind::kIo, "waiting on " + path_ + ": " + std::strerror(errno));
  }
  if (r == 0) return false;
  char chunk[512];
  const ssize_t n = ::read(fd_, chunk, sizeof(chunk));
  if (n > 0) {
    buffer_.append(chunk, static_cast<size_t>(n));
    return true;
  }
  const int e = errno;
  if (n == 0 || (p.revents & (POLLHUP | POLLERR)) || IsGoneErrno(e)) {
    throw HardwareError(HwErrorKind::kDisconnected,
                        "the device on " + path_ + " disappeared (unplugged or powered off)");
  }
  if (e == EAGAIN || e == EINTR) return false;
  throw HardwareError(HwErrorKind::kIo, "reading " + path_ + ": " + std::strerror(e));
}

std::optional<std::string> SerialPort::ReadUntil(std::string_view terminator, int timeout_ms) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    const size_t pos = buffer_.find(terminator);
    if (pos != std::string::npos) {
      std::string text = buffer_.substr(0, pos);
      buffer_.erase(0, pos + terminator.size());
      return text;
    }
    const int left = RemainingMs(deadline);
    if (left == 0) return std::nullopt;
    Fill(left);
  }
}

std::optional<std::string> SerialPort::ReadLine(int timeout_ms) {
  std::optional<std::string> line = ReadUntil("\n", timeout_ms);
  if (line && !line->empty() && line->back() == '\r') line->pop_back();
  return line;
}

void SerialPort::DiscardInput() {
  buffer_.clear();
  if (fd_ < 0) return;
  ::tcflush(fd_, TCIFLUSH);
  char chunk[256];
  while (::read(fd_, chunk, sizeof(chunk)) > 0) {
  }
}

}  // namespace lasersnap::hw
