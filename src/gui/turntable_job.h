// Runs a turntable scan (issue 7, GUI turntable panel) on a worker thread (QtConcurrent), like
// ReconstructionJob does for single shots: optionally a hardware capture first
// (hw::TurntableScanController with a real or simulated board and camera, frames only), then
// the processing of the frames with the turntable library (turntable/scan.h: frames -> merged,
// oriented cloud; turntable/surface.h: cloud -> watertight mesh). The merged cloud is handed to
// the GUI thread as soon as it exists (cloudReady), the mesh with the outcome (finished).
// Cancel() sets the sink's atomic flag; the library polls it per frame (capture and line
// extraction) and between stages. The CGAL surface step itself does not poll: a Cancel that
// arrives during it is answered when it returns.
#pragma once

#include <QFutureWatcher>
#include <QObject>
#include <QString>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "gui_progress.h"
#include "lasersnap/core/mesh.h"
#include "lasersnap/core/rig.h"
#include "lasersnap/hw/turntable_board.h"
#include "lasersnap/turntable/scan.h"
#include "lasersnap/turntable/surface.h"

namespace lasersnap::gui {

// One folder of laser frames and the line(s) they show. A folder with two lines per frame has
// two views (split at a column); a two-laser hardware scan has two folders with one view each.
struct TurntableFrameSet {
  std::vector<std::filesystem::path> frames;  // in file-name order (turntable::ListFrameFiles)
  std::vector<turntable::LaserView> lasers;
};

// The hardware part: what `lasersnap scan-turntable` takes (src/cli/cmd_scan_turntable.cc).
struct TurntableHardwareRequest {
  std::string board = "lasersnap";  // "horus" | "fabscan" | "lasersnap"
  std::string port = "sim";         // serial port, or "sim": a simulated board on a pty
  std::string camera = "sim";       // "sim" | "webcam" | "gphoto2"
  std::string camera_device;        // webcam device or gphoto2 port
  cv::Size image_size{640, 480};    // sim / webcam
  std::string sim_imaging = "realistic";
  std::optional<Rig> rig;  // required with a real camera; sim: the virtual turntable's
  hw::BoardOptions board_options;
  hw::PtyFaults sim_faults;  // simulated board only (tests)
  int frames_per_turn = 120;
  std::vector<int> lasers{0};
  bool color_frames = true;
  std::filesystem::path output_dir;  // frames/laser<i>/, frames/color/, rig.yml
};

struct TurntableJobRequest {
  // Either frames already on disk (sets + rig) or a hardware scan that makes them.
  std::vector<TurntableFrameSet> sets;
  std::vector<std::filesystem::path> color_frames;  // laser-off frames (same count) or empty
  Rig rig;
  std::optional<TurntableHardwareRequest> hardware;
  turntable::ScanOptions options;  // lasers[] and points_only are set per frame set
};

struct TurntableOutcome {
  int job_id = 0;
  bool cancelled = false;
  QString error;                      // Error::what() when it failed
  int exit_code = 0;                  // ExitCode of SPEC section 4
  std::shared_ptr<const Mesh> cloud;  // merged cloud as a vertices-only mesh (null on failure)
  std::shared_ptr<const Mesh> mesh;   // watertight surface (null unless the job succeeded)
  turntable::TopologyReport topology;
  turntable::MergeStats merge_stats;
  size_t num_points = 0;  // triangulated, before merging
  int frames_used = 0;
  std::vector<std::pair<std::string, double>> stage_ms;
  double elapsed_ms = 0.0;
  double stop_latency_ms = -1.0;  // cancelled jobs: from Cancel() to the worker returning
  // Hardware scans: where the frames and the rig went (kept after a failure too), and how
  // many steps were captured.
  QString scan_dir;
  QString rig_path;
  int frames_captured = 0;
};

class TurntableJob : public QObject {
  Q_OBJECT

 public:
  explicit TurntableJob(QObject* parent = nullptr);
  ~TurntableJob() override;  // cancels and waits: never leaves a worker behind

  bool Start(TurntableJobRequest request);  // false (and nothing done) while one runs
  bool IsRunning() const { return running_; }
  bool IsWorkerRunning() const { return watcher_.isRunning(); }
  int last_job_id() const { return generation_; }
  void Cancel();
  void WaitForFinished();

 signals:
  void progressChanged(double fraction, const QString& stage);
  void cloudReady(int job_id, std::shared_ptr<const lasersnap::Mesh> cloud);
  void finished(const lasersnap::gui::TurntableOutcome& outcome);

 private:
  void OnWatcherFinished();

  QFutureWatcher<TurntableOutcome> watcher_;
  std::shared_ptr<GuiProgressSink> sink_;
  bool running_ = false;
  int generation_ = 0;
};

}  // namespace lasersnap::gui

Q_DECLARE_METATYPE(lasersnap::gui::TurntableOutcome)
Q_DECLARE_METATYPE(std::shared_ptr<const lasersnap::Mesh>)
