// Progress reporting and cancellation for long jobs (as CCCoreLib's GenericProgressCallback).
#pragma once

#include <atomic>
#include <string_view>

#include "lasersnap/core/error.h"

namespace lasersnap {

// Implemented by the CLI (stderr bar or lines) and the GUI (queued signals). Calls may come
// from a worker thread; implementations must be thread-safe.
class ProgressSink {
 public:
  virtual ~ProgressSink() = default;
  // fraction in [0, 1] of the whole job; stage names the current step ("extract lines", ...).
  virtual void Update(double fraction, std::string_view stage) = 0;
  // Polled by jobs between and inside stages; true makes the job throw Cancelled.
  virtual bool IsCancelRequested() const { return false; }
};

// Reports to a sink that may be null; throws Cancelled when the sink asks for it.
inline void ReportProgress(ProgressSink* sink, double fraction, std::string_view stage) {
  if (sink == nullptr) return;
  if (sink->IsCancelRequested()) throw Cancelled();
  sink->Update(fraction, stage);
}
inline void CheckCancel(const ProgressSink* sink) {
  if (sink != nullptr && sink->IsCancelRequested()) throw Cancelled();
}

}  // namespace lasersnap
