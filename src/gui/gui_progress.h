// The GUI's ProgressSink (core/progress.h). Update() is called from the worker thread; it hands
// the fraction and stage name to `on_update`, which posts them to the GUI thread (queued).
// Cancellation is an atomic flag the GUI thread sets and the job polls via IsCancelRequested().
#pragma once

#include <QString>

#include <atomic>
#include <chrono>
#include <exception>
#include <functional>

#include "lasersnap/core/error.h"
#include "lasersnap/core/progress.h"

namespace lasersnap::gui {

class GuiProgressSink : public ProgressSink {
 public:
  using UpdateFn = std::function<void(double fraction, const QString& stage)>;
  explicit GuiProgressSink(UpdateFn on_update) : on_update_(std::move(on_update)) {}

  void Update(double fraction, std::string_view stage) override;  // any thread
  bool IsCancelRequested() const override { return cancel_requested_.load(); }

  // GUI thread. Records when the request was made so the stop latency can be measured.
  void RequestCancel();
  std::chrono::steady_clock::time_point cancel_time() const;

 private:
  UpdateFn on_update_;
  std::atomic<bool> cancel_requested_{false};
  std::atomic<std::chrono::steady_clock::rep> cancel_ticks_{0};
};

// Runs a worker job's body: Cancelled sets outcome.cancelled; a lasersnap::Error or any other
// exception becomes outcome.error (shown as a dialog) with its exit code. `what` names the job
// in the message for an exception that is not a std::exception.
template <typename Outcome, typename Body>
void RunCatchingErrors(Outcome& outcome, const char* what, Body&& body) {
  try {
    body();
  } catch (const Cancelled&) {
    outcome.cancelled = true;
  } catch (const Error& e) {
    outcome.error = QString::fromStdString(e.what());
    outcome.exit_code = static_cast<int>(e.code());
  } catch (const std::exception& e) {
    outcome.error = QString::fromStdString(e.what());
    outcome.exit_code = static_cast<int>(ExitCode::kOther);
  } catch (...) {
    outcome.error = QStringLiteral("unexpected failure in the ") + QString::fromUtf8(what);
    outcome.exit_code = static_cast<int>(ExitCode::kOther);
  }
}

}  // namespace lasersnap::gui
