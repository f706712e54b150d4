#include "lasersnap/hw/hw_error.h"

namespace lasersnap::hw {

const char* HwErrorKindName(HwErrorKind kind) {
  switch (kind) {
    case HwErrorKind::kNoDevice: return "no device";
    case HwErrorKind::kBusy: return "busy";
    case HwErrorKind::kDisconnected: return "disconnected";
    case HwErrorKind::kTimeout: return "timeout";
    case HwErrorKind::kProtocol: return "protocol";
    case HwErrorKind::kStorageFull: return "storage full";
    case HwErrorKind::kRefused: return "refused";
    case HwErrorKind::kIo: return "i/o";
  }
  return "?";
}

}  // namespace lasersnap::hw
