#include "reconstruction_job.h"

#include <QtConcurrent/QtConcurrentRun>

#include <chrono>
#include <exception>

#include "lasersnap/core/error.h"

namespace lasersnap::gui {
namespace {

double MsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

JobOutcome RunJob(const JobRequest& request, const std::shared_ptr<GuiProgressSink>& sink,
                  int job_id) {
  JobOutcome outcome;
  outcome.job_id = job_id;
  outcome.kind = request.kind;
  const auto start = std::chrono::steady_clock::now();
  RunCatchingErrors(outcome, "reconstruction", [&] {
    if (request.kind == JobKind::kFromLabels && request.previous) {
      auto result = std::make_shared<ReconstructionResult>(*request.previous);
      ReconstructFromLabels(*result, request.texture_bgr, request.rig, request.options,
                            sink.get());
      outcome.result = std::move(result);
    } else {
      outcome.kind = JobKind::kFull;
      auto result = std::make_shared<ReconstructionResult>(Reconstruct(
          request.laser_bgr, request.texture_bgr, request.rig, request.options, sink.get()));
      outcome.result = std::move(result);
    }
  });
  // A job that finished its last stage just as Cancel() came in still counts as cancelled:
  // the user asked for it not to be shown.
  if (sink->IsCancelRequested()) {
    outcome.cancelled = true;
    outcome.result.reset();
    outcome.stop_latency_ms = std::chrono::duration<double, std::milli>(
                                  std::chrono::steady_clock::now() - sink->cancel_time())
                                  .count();
  }
  outcome.elapsed_ms = MsSince(start);
  return outcome;
}

}  // namespace

ReconstructionJob::ReconstructionJob(QObject* parent) : QObject(parent) {
  qRegisterMetaType<JobOutcome>();
  connect(&watcher_, &QFutureWatcher<JobOutcome>::finished, this,
          &ReconstructionJob::OnWatcherFinished);
}

ReconstructionJob::~ReconstructionJob() {
  Cancel();
  WaitForFinished();
}

bool ReconstructionJob::Start(JobRequest request) {
  if (running_) return false;
  running_ = true;
  // Progress is posted to this object's (GUI) thread; a generation number drops late updates
  // of an earlier job.
  const int generation = ++generation_;
  sink_ = std::make_shared<GuiProgressSink>([this, generation](double fraction,
                                                               const QString& stage) {
    QMetaObject::invokeMethod(
        this,
        [this, generation, fraction, stage]() {
          if (generation == generation_ && running_) emit progressChanged(fraction, stage);
        },
        Qt::QueuedConnection);
  });
  auto sink = sink_;
  watcher_.setFuture(QtConcurrent::run(
      [request = std::move(request), sink, generation]() { return RunJob(request, sink, generation); }));
  return true;
}

bool ReconstructionJob::IsRunning() const { return running_; }

void ReconstructionJob::Cancel() {
  if (running_ && sink_) sink_->RequestCancel();
}

void ReconstructionJob::WaitForFinished() { watcher_.waitForFinished(); }

void ReconstructionJob::OnWatcherFinished() {
  if (!running_) return;
  running_ = false;
  const JobOutcome outcome = watcher_.result();
  emit finished(outcome);
}

}  // namespace lasersnap::gui
