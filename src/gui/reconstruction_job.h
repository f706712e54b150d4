// Runs Reconstruct / ReconstructFromLabels (core/reconstruction.h) on a worker thread
// (QtConcurrent) so the window never freezes. Progress and the outcome come back through
// signals delivered in the GUI thread; Cancel() sets the sink's atomic flag, which the library
// polls between and inside stages and answers by throwing Cancelled.
#pragma once

#include <QFutureWatcher>
#include <QObject>
#include <QString>

#include <memory>

#include <opencv2/core.hpp>

#include "gui_progress.h"
#include "lasersnap/core/reconstruction.h"
#include "lasersnap/core/rig.h"

namespace lasersnap::gui {

// Which stages a job runs: everything (threshold / channel / new photos changed) or only the
// stages after labelling (fill holes / sampling step changed).
enum class JobKind { kFull, kFromLabels };

struct JobRequest {
  JobKind kind = JobKind::kFull;
  cv::Mat laser_bgr;    // CV_8UC3, already rotated and rig-sized
  cv::Mat texture_bgr;  // CV_8UC3 or empty
  Rig rig;
  ReconstructionOptions options;
  // kFromLabels: the result whose peaks, segments and labels are reused (copied, not changed).
  std::shared_ptr<const ReconstructionResult> previous;
};

struct JobOutcome {
  int job_id = 0;  // ReconstructionJob::last_job_id() of the job this is the outcome of
  JobKind kind = JobKind::kFull;
  std::shared_ptr<const ReconstructionResult> result;  // null unless the job succeeded
  bool cancelled = false;
  QString error;     // Error::what() (or another exception's) when it failed
  int exit_code = 0; // ExitCode of SPEC section 4 for library errors
  double elapsed_ms = 0.0;
  double stop_latency_ms = -1.0;  // cancelled jobs: from Cancel() to the worker returning
};

class ReconstructionJob : public QObject {
  Q_OBJECT

 public:
  explicit ReconstructionJob(QObject* parent = nullptr);
  ~ReconstructionJob() override;  // cancels and waits: never leaves a worker behind

  // Starts a job; returns false (and does nothing) when one is still running.
  bool Start(JobRequest request);
  bool IsRunning() const;
  int last_job_id() const { return generation_; }  // id of the job started last
  // True while the worker thread is inside the library (IsRunning stays true until the
  // finished signal has been delivered).
  bool IsWorkerRunning() const { return watcher_.isRunning(); }
  void Cancel();
  // Blocks until the worker returned (used when the window closes). The finished signal of a
  // job waited for this way is still delivered if the event loop runs afterwards.
  void WaitForFinished();

 signals:
  void progressChanged(double fraction, const QString& stage);
  void finished(const lasersnap::gui::JobOutcome& outcome);

 private:
  void OnWatcherFinished();

  QFutureWatcher<JobOutcome> watcher_;
  std::shared_ptr<GuiProgressSink> sink_;
  bool running_ = false;
  int generation_ = 0;
};

}  // namespace lasersnap::gui

Q_DECLARE_METATYPE(lasersnap::gui::JobOutcome)
