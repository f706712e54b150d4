#include "turntable_job.h"

#include <QtConcurrent/QtConcurrentRun>
#include <algorithm>
#include <chrono>
#include <exception>
#include <functional>

#include "lasersnap/core/error.h"
#include "lasersnap/hw/camera.h"
#include "lasersnap/hw/hw_error.h"
#include "lasersnap/hw/pty_device.h"
#include "lasersnap/hw/sim_camera.h"
#include "lasersnap/hw/turntable_scan.h"
#include "lasersnap/io/atomic_file.h"
#include "lasersnap/io/rig_file.h"
#include "lasersnap/turntable/frame_processing.h"

namespace lasersnap::gui {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// Maps a sub-job's [0, 1] onto [begin, end] of the whole job; cancellation passes through.
class ScaledSink : public ProgressSink {
 public:
  ScaledSink(ProgressSink* inner, double begin, double end, std::string prefix = {})
      : inner_(inner), begin_(begin), end_(end), prefix_(std::move(prefix)) {}
  void Update(double fraction, std::string_view stage) override {
    if (prefix_.empty()) {
      inner_->Update(begin_ + (end_ - begin_) * fraction, stage);
    } else {
      inner_->Update(begin_ + (end_ - begin_) * fraction, prefix_ + std::string(stage));
    }
  }
  bool IsCancelRequested() const override { return inner_->IsCancelRequested(); }

 private:
  ProgressSink* inner_;
  double begin_, end_;
  std::string prefix_;
};

// Steps whose laser frames are all on disk (after a failure or Cancel the controller's result
// is lost; its frames are kept).
int StepsOnDisk(const hw::TurntableScanOptions& options) {
  int steps = -1;
  for (const int l : options.lasers) {
    const fs::path dir = options.output_dir / "frames" / ("laser" + std::to_string(l));
    int n = 0;
    std::error_code ec;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
      n += it->is_regular_file() ? 1 : 0;
    }
    steps = steps < 0 ? n : std::min(steps, n);
  }
  return std::max(0, steps);
}

// The hardware capture (frames only; the processing below is shared with frames on disk).
// Fills the request's sets, colour frames and rig from what was captured.
void RunHardwareCapture(TurntableJobRequest& request, ProgressSink* sink, double share,
                        TurntableOutcome& outcome) {
  const TurntableHardwareRequest& hw_request = *request.hardware;
  hw::TurntableScanOptions scan_options;
  scan_options.output_dir = hw_request.output_dir;
  scan_options.frames_per_turn = hw_request.frames_per_turn;
  scan_options.lasers = hw_request.lasers;
  scan_options.color_frames = hw_request.color_frames;
  scan_options.mesh_name.clear();  // capture only
  scan_options.processing = request.options;
  scan_options.Check();
  std::error_code ec;
  fs::create_directories(scan_options.output_dir, ec);
  CheckOutputPathWritable(scan_options.output_dir / "x", "scan folder");
  outcome.scan_dir = QString::fromStdString(scan_options.output_dir.string());

  // The simulated board lives on a real pseudo-terminal owned by this worker; the host client
  // opens it like any serial port (as `lasersnap scan-turntable --port sim`).
  std::shared_ptr<hw::SimTableState> table;
  std::unique_ptr<hw::PtyDevice> sim_board;
  std::string port = hw_request.port;
  if (port == "sim") {
    table = std::make_shared<hw::SimTableState>();
    sim_board = hw::MakeSimulatedBoard(hw_request.board, table, hw_request.sim_faults,
                                       hw_request.board_options.steps_per_turn);
    port = sim_board->slave_path();
  }
  std::optional<Rig> rig = hw_request.rig;
  std::unique_ptr<hw::Camera> camera;
  if (hw_request.camera == "sim") {
    if (!table) {
      ThrowUsage(
          "the simulated camera renders the simulated table: set the board's port to "
          "'sim', or choose a real camera");
    }
    hw::SimTurntableCamera sim_camera = hw::MakeSimTurntableCamera(
        table, hw_request.frames_per_turn, hw_request.image_size, hw_request.sim_imaging);
    camera = hw::OpenSimulatedCamera(sim_camera.frames, {});
    if (!rig) rig = sim_camera.rig;
  } else {
    hw::CameraOpenOptions open;
    open.port = hw_request.camera_device;
    open.webcam.width = hw_request.image_size.width;
    open.webcam.height = hw_request.image_size.height;
    camera = hw::OpenCamera(hw_request.camera, open);
  }
  if (!rig) {
    ThrowUsage(
        "a real camera needs the scanner's rig file (laser planes and turntable axis, "
        "from 'lasersnap calibrate-turntable')");
  }
  std::unique_ptr<hw::TurntableBoard> board =
      hw::OpenTurntableBoard(hw_request.board, port, hw_request.board_options);
  hw::TurntableScanController controller(*board, *camera, *rig, scan_options);
  ScaledSink capture_sink(sink, 0.0, share);
  hw::TurntableScanResult captured;
  try {
    captured = controller.Run(&capture_sink);
  } catch (const Cancelled&) {
    outcome.frames_captured = StepsOnDisk(scan_options);
    // The controller switches the lasers off on board failures only: do it on Cancel too.
    try {
      for (int l = 0; l < board->NumLasers(); ++l) board->SetLaser(l, false);
      board->SetMotor(false);
    } catch (const std::exception&) {
      // Best effort: the board may be what is slow.
    }
    throw;
  } catch (const std::exception&) {
    outcome.frames_captured = StepsOnDisk(scan_options);  // kept by the controller
    throw;
  }
  outcome.frames_captured = captured.frames_captured;
  outcome.rig_path = QString::fromStdString(captured.rig_path.string());
  // Process what is on disk, described by the rig written next to it (step = 360 / frames).
  request.rig = ReadRigFile(captured.rig_path);
  request.sets.clear();
  for (size_t i = 0; i < captured.laser_dirs.size(); ++i) {
    TurntableFrameSet set;
    set.frames = turntable::ListFrameFiles(captured.laser_dirs[i], "captured frames");
    set.lasers = {turntable::LaserView{hw_request.lasers[i], 0, 0}};
    request.sets.push_back(std::move(set));
  }
  request.color_frames.clear();
  if (captured.color_dir) {
    request.color_frames = turntable::ListFrameFiles(*captured.color_dir, "colour frames");
  }
}

TurntableOutcome RunJob(TurntableJobRequest request, const std::shared_ptr<GuiProgressSink>& sink,
                        int job_id,
                        const std::function<void(std::shared_ptr<const Mesh>)>& on_cloud) {
  TurntableOutcome outcome;
  outcome.job_id = job_id;
  const auto start = Clock::now();
  RunCatchingErrors(outcome, "turntable scan", [&] {
    double begin = 0.0;
    if (request.hardware) {
      begin = 0.5;
      RunHardwareCapture(request, sink.get(), begin, outcome);
    }
    if (request.sets.empty()) ThrowUsage("no frames to process");
    if (!request.rig.turntable) {
      ThrowBadInput(
          "the rig has no 'turntable' section (axis); run 'lasersnap "
          "calibrate-turntable' or 'lasersnap import-fabscan' first");
    }
    // Frames -> points per set (each in its share of the progress), merged into one cloud.
    const double points_end = begin + 0.6 * (1.0 - begin);
    const size_t num_sets = request.sets.size();
    turntable::OrientedCloud cloud;
    std::vector<turntable::ScanPoint> all_points;
    for (size_t i = 0; i < num_sets; ++i) {
      turntable::ScanOptions o = request.options;
      o.lasers = request.sets[i].lasers;
      o.points_only = true;
      ScaledSink set_sink(sink.get(), begin + (points_end - begin) * i / num_sets,
                          begin + (points_end - begin) * (i + 1) / num_sets);
      turntable::ScanResult r = turntable::ScanFromFiles(
          request.sets[i].frames, request.color_frames, request.rig, o, &set_sink);
      outcome.frames_used += r.frames_used;
      for (const auto& stage : r.stage_ms) outcome.stage_ms.push_back(stage);
      if (num_sets == 1) {
        cloud = std::move(r.cloud);
        outcome.merge_stats = r.merge_stats;
        outcome.num_points = r.points.size();
      } else {
        all_points.insert(all_points.end(), r.points.begin(), r.points.end());
      }
    }
    if (num_sets > 1) {
      // Both lasers' points merged together (as the hardware scan does).
      ReportProgress(sink.get(), points_end, "merge both lasers");
      const auto t0 = Clock::now();
      outcome.num_points = all_points.size();
      cloud = turntable::MergeAndOrient(all_points, request.options.merge, &outcome.merge_stats);
      outcome.stage_ms.emplace_back("merge both lasers", MsSince(t0));
    }
    // Without laser-off frames every point carries the library's placeholder grey: show and
    // write the geometry without colours rather than a flat grey paint.
    const bool real_colors = !request.color_frames.empty();
    auto cloud_mesh = std::make_shared<Mesh>(turntable::CloudAsMesh(cloud));
    if (!real_colors) cloud_mesh->colors_rgb.clear();
    outcome.cloud = cloud_mesh;
    CheckCancel(sink.get());  // a cancelled scan shows nothing new
    on_cloud(cloud_mesh);

    ReportProgress(sink.get(), points_end + 0.05 * (1.0 - begin), "surface");
    turntable::SurfaceOptions surface = request.options.surface;
    if (surface.base.enabled) {
      // The base plane from the rig: up and axis point in the object frame (= camera frame at
      // frame 0), as turntable::ScanFromFiles does.
      surface.base.up_in_object = turntable::TableUp(*request.rig.turntable);
      surface.base.axis_point_in_object_mm = request.rig.turntable->axis_point_in_cam_mm;
    }
    auto mesh =
        std::make_shared<Mesh>(turntable::ReconstructSurface(cloud, surface, &outcome.stage_ms));
    if (!real_colors) mesh->colors_rgb.clear();
    CheckCancel(sink.get());
    const auto t0 = Clock::now();
    outcome.topology = turntable::CheckTopology(*mesh);
    outcome.stage_ms.emplace_back("topology check", MsSince(t0));
    outcome.mesh = std::move(mesh);
    ReportProgress(sink.get(), 1.0, "done");
  });
  if (sink->IsCancelRequested()) {
    outcome.cancelled = true;
    outcome.error.clear();
    outcome.mesh.reset();
    outcome.stop_latency_ms =
        std::chrono::duration<double, std::milli>(Clock::now() - sink->cancel_time()).count();
  }
  if (!outcome.mesh) outcome.cloud.reset();
  outcome.elapsed_ms = MsSince(start);
  return outcome;
}

}  // namespace

TurntableJob::TurntableJob(QObject* parent) : QObject(parent) {
  qRegisterMetaType<TurntableOutcome>();
  qRegisterMetaType<std::shared_ptr<const Mesh>>();
  connect(&watcher_, &QFutureWatcher<TurntableOutcome>::finished, this,
          &TurntableJob::OnWatcherFinished);
}

TurntableJob::~TurntableJob() {
  Cancel();
  WaitForFinished();
}

bool TurntableJob::Start(TurntableJobRequest request) {
  if (running_) return false;
  running_ = true;
  const int generation = ++generation_;
  // Progress and the cloud are posted to this object's (GUI) thread; the generation number
  // drops late deliveries of an earlier job.
  sink_ =
      std::make_shared<GuiProgressSink>([this, generation](double fraction, const QString& stage) {
        QMetaObject::invokeMethod(
            this,
            [this, generation, fraction, stage]() {
              if (generation == generation_ && running_) emit progressChanged(fraction, stage);
            },
            Qt::QueuedConnection);
      });
  std::weak_ptr<GuiProgressSink> weak_sink = sink_;
  auto on_cloud = [this, generation, weak_sink](std::shared_ptr<const Mesh> cloud) {
    QMetaObject::invokeMethod(
        this,
        [this, generation, cloud, weak_sink]() {
          const auto sink = weak_sink.lock();
          if (generation == generation_ && running_ && sink && !sink->IsCancelRequested()) {
            emit cloudReady(generation, cloud);
          }
        },
        Qt::QueuedConnection);
  };
  auto sink = sink_;
  watcher_.setFuture(
      QtConcurrent::run([request = std::move(request), sink, generation, on_cloud]() mutable {
        return RunJob(std::move(request), sink, generation, on_cloud);
      }));
  return true;
}

void TurntableJob::Cancel() {
  if (running_ && sink_) sink_->RequestCancel();
}

void TurntableJob::WaitForFinished() { watcher_.waitForFinished(); }

void TurntableJob::OnWatcherFinished() {
  if (!running_) return;
  running_ = false;
  const TurntableOutcome outcome = watcher_.result();
  emit finished(outcome);
}

}  // namespace lasersnap::gui
