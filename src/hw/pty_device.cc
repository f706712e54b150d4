#include "lasersnap/hw/pty_device.h"

#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "lasersnap/hw/hw_error.h"
#include "lasersnap/hw/raster_controller.h"

namespace lasersnap::hw {

PtyDevice::PtyDevice(PtyFaults faults) : faults_(faults) {
  int master = -1, slave = -1;
  char name[256] = {0};
  termios tio{};
  ::cfmakeraw(&tio);
  if (::openpty(&master, &slave, name, &tio, nullptr) != 0) {
    throw HardwareError(HwErrorKind::kIo, std::string("openpty failed: ") + std::strerror(errno));
  }
  ::fcntl(master, F_SETFD, FD_CLOEXEC);
  ::fcntl(slave, F_SETFD, FD_CLOEXEC);
  ::fcntl(master, F_SETFL, ::fcntl(master, F_GETFL) | O_NONBLOCK);
  master_fd_ = master;
  slave_keep_fd_ = slave;
  slave_path_ = name;
}

PtyDevice::~PtyDevice() {
  Stop();
  if (master_fd_ >= 0) ::close(master_fd_);
  if (slave_keep_fd_ >= 0) ::close(slave_keep_fd_);
}

void PtyDevice::Start() {
  if (!thread_.joinable()) thread_ = std::thread([this] { Serve(); });
}

void PtyDevice::Stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

void PtyDevice::WriteAll(const std::string& bytes) {
  std::lock_guard<std::mutex> lock(write_mutex_);
  if (master_fd_ < 0) return;
  size_t done = 0;
  int spins = 0;
  while (done < bytes.size() && spins < 200) {
    const ssize_t n = ::write(master_fd_, bytes.data() + done, bytes.size() - done);
    if (n > 0) {
      done += static_cast<size_t>(n);
    } else {
      ++spins;
      ::usleep(1000);
    }
  }
}

void PtyDevice::SendRaw(const std::string& bytes) { WriteAll(bytes); }

bool PtyDevice::NextCommand(std::string& pending, std::string& command) {
  const size_t nl = pending.find('\n');
  if (nl == std::string::npos) return false;
  command = pending.substr(0, nl);
  pending.erase(0, nl + 1);
  if (!command.empty() && command.back() == '\r') command.pop_back();
  return true;
}

void PtyDevice::Serve() {
  std::string pending;
  bool stalled = false;
  while (!stop_) {
    pollfd p{master_fd_, POLLIN, 0};
    const int r = ::poll(&p, 1, 5);
    if (r > 0 && (p.revents & POLLIN)) {
      char chunk[512];
      const ssize_t n = ::read(master_fd_, chunk, sizeof(chunk));
      if (n > 0) pending.append(chunk, static_cast<size_t>(n));
    }
    std::string command;
    while (NextCommand(pending, command)) {
      const int index = commands_seen_++;
      if (faults_.vanish_after >= 0 && index >= faults_.vanish_after) {
        // Unplugged: both ends of the pty go away, the host sees a hang-up.
        std::lock_guard<std::mutex> lock(write_mutex_);
        ::close(master_fd_);
        master_fd_ = -1;
        ::close(slave_keep_fd_);
        slave_keep_fd_ = -1;
        vanished_ = true;
        return;
      }
      if (faults_.stall_after >= 0 && index >= faults_.stall_after) stalled = true;
      if (stalled) continue;
      if (faults_.garbage_after >= 0 && index >= faults_.garbage_after) {
        WriteAll(std::string("\x93\xff\x01#!g4rb\xfe", 10) + "\r\n");
        continue;
      }
      WriteAll(Handle(command));
    }
    if (!stalled) {
      const std::string later = Poll();
      if (!later.empty()) WriteAll(later);
    }
  }
}

PtyRasterController::PtyRasterController(std::shared_ptr<SimulatedRasterDevice> device,
                                         PtyFaults faults)
    : PtyDevice(faults), device_(std::move(device)) {
  Start();
}

PtyRasterController::~PtyRasterController() { Stop(); }

std::string PtyRasterController::Handle(const std::string& command) {
  return device_->HandleLine(command) + "\r\n";
}

}  // namespace lasersnap::hw
