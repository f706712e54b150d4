// Hardware failures (cameras, serial controllers, turntable boards) as lasersnap::Error with
// a kind the capture code, the GUI's status lights and the tests can tell apart.
#pragma once

#include <string>

#include "lasersnap/core/error.h"

namespace lasersnap::hw {

enum class HwErrorKind {
  kNoDevice,      // nothing attached / port does not exist
  kBusy,          // another program holds the device
  kDisconnected,  // unplugged or vanished mid-sequence
  kTimeout,       // the device stopped answering
  kProtocol,      // it answered something we do not understand (garbage, wrong firmware)
  kStorageFull,   // camera card full
  kRefused,       // the device said no (ERR reply, unsupported setting)
  kIo,            // other I/O failure
};

const char* HwErrorKindName(HwErrorKind kind);

// ExitCode::kOther (1); what() is the one-line message for the CLI and the GUI.
class HardwareError : public Error {
 public:
  HardwareError(HwErrorKind kind, const std::string& message)
      : Error(ExitCode::kOther, message), kind_(kind) {}
  HwErrorKind kind() const { return kind_; }

 private:
  HwErrorKind kind_;
};

}  // namespace lasersnap::hw
