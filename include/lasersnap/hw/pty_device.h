// Simulated serial devices on a real pseudo-terminal (openpty): the host code under test opens
// slave_path() exactly as it would open /dev/ttyACM0. A background thread reads the master
// side, splits it into lines and answers with Handle(). Faults on demand, for the "controller
// stops answering / answers garbage / disappears mid-sequence" cases.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

namespace lasersnap::hw {

struct PtyFaults {
  int stall_after = -1;    // after this many commands answered, swallow everything
  int garbage_after = -1;  // after this many commands, answer binary garbage
  int vanish_after = -1;   // after this many commands, close the master (device unplugged)
};

class PtyDevice {
 public:
  // `terminator` ends incoming commands ("\n"; FabScan: "\n" or ";").
  explicit PtyDevice(PtyFaults faults = {});
  virtual ~PtyDevice();
  PtyDevice(const PtyDevice&) = delete;
  PtyDevice& operator=(const PtyDevice&) = delete;

  const std::string& slave_path() const { return slave_path_; }
  // Starts the serving thread (call once the derived object is fully built).
  void Start();
  void Stop();
  // Bytes sent to the host unprompted (a greeting).
  void SendRaw(const std::string& bytes);
  int commands_seen() const { return commands_seen_.load(); }
  bool vanished() const { return vanished_.load(); }

 protected:
  // Splits the input into commands: returns true and fills `command` when one is complete.
  // Default: lines ending in '\n' ('\r' dropped).
  virtual bool NextCommand(std::string& pending, std::string& command);
  // Reply bytes to send for one command, terminators included (may be empty).
  virtual std::string Handle(const std::string& command) = 0;
  // Called every ~5 ms on the serving thread (devices that answer later, e.g. after a move).
  virtual std::string Poll() { return {}; }

 private:
  void Serve();
  void WriteAll(const std::string& bytes);
  PtyFaults faults_;
  int master_fd_ = -1;
  int slave_keep_fd_ = -1;  // keeps the slave side open so the pty survives host reopen
  std::string slave_path_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<int> commands_seen_{0};
  std::atomic<bool> vanished_{false};
  std::mutex write_mutex_;
};

class SimulatedRasterDevice;

// The raster controller firmware on a pty, backed by a SimulatedRasterDevice that a simulated
// camera can fire flashes into.
class PtyRasterController : public PtyDevice {
 public:
  PtyRasterController(std::shared_ptr<SimulatedRasterDevice> device, PtyFaults faults = {});
  ~PtyRasterController() override;

 protected:
  std::string Handle(const std::string& command) override;

 private:
  std::shared_ptr<SimulatedRasterDevice> device_;
};

}  // namespace lasersnap::hw
