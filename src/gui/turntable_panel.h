// The turntable dock (issue 7, GUI turntable panel; issue 5 item 5): choose a folder of
// turntable frames (its rig file found next to it or in calibration/), or scan with a
// turntable board and camera (real ones, or the simulated board on a pseudo-terminal and the
// virtual-turntable camera), set what `lasersnap turntable` offers (laser selection, surface
// method, flat base, threshold, region of interest, undistortion, frame stride), run the scan
// on a worker thread (TurntableJob) with progress and Cancel, and hand the merged cloud and
// then the watertight mesh to the main window's viewport. It calls the library only.
#pragma once

#include <QSize>
#include <QString>
#include <QWidget>
#include <memory>
#include <optional>

#include "lasersnap/core/mesh.h"
#include "lasersnap/turntable/surface.h"
#include "turntable_job.h"

class QCheckBox;
class QComboBox;
class QDoubleSpinBox;
class QLabel;
class QLineEdit;
class QProgressBar;
class QPushButton;
class QSpinBox;
class QTabWidget;

namespace lasersnap::gui {

// Which laser(s) to process. kBoth: two lines per frame split at a column (one folder), or
// the laser0/ and laser1/ folders of a two-laser hardware scan.
enum class TurntableLasers { kLaser0 = 0, kLaser1 = 1, kBoth = 2 };

// What a chosen folder holds, found by name (as `lasersnap scan-turntable` writes a scan:
// DIR/frames/laser<i>/, DIR/frames/color/, DIR/rig.yml).
struct TurntableFolder {
  QString laser_dirs[2];  // per-laser folders; a plain frames folder is laser_dirs[0] only
  bool per_laser_folders = false;
  QString color_dir;   // laser-off frames, or empty
  QString rig_path;    // default rig: next to the frames, or calibration/, or empty
  int num_frames = 0;  // in laser_dirs[0] (or [1] when only that exists)
};
// Throws nothing; num_frames == 0 when the folder holds no frames.
TurntableFolder DetectTurntableFolder(const QString& folder);

class TurntablePanel : public QWidget {
  Q_OBJECT

 public:
  explicit TurntablePanel(QWidget* parent = nullptr);
  ~TurntablePanel() override;  // cancels and waits for a running scan

  // --- the actions behind the buttons (public so tests drive the real paths without dialogs)
  // Sets the frames folder and fills in the colour folder, the rig and the laser choices it
  // implies. False (and an error via scanFailed) when it holds no frames.
  bool SetFramesFolder(const QString& folder);
  void SetRigPath(const QString& path);
  void SetColorFolder(const QString& folder);  // empty: no colour frames
  void SetLasers(TurntableLasers lasers);
  void SetSplitColumn(int u);
  void SetSurfaceMethod(turntable::SurfaceMethod method);
  void SetFlatBase(bool on);
  void SetThreshold(int level);
  void SetFrameStride(int stride);
  // Hardware: board "horus" | "fabscan" | "lasersnap", port or "sim", camera "sim" | "webcam"
  // | "gphoto2", lasers as {0}, {1} or {0, 1}.
  void SetHardware(const QString& board, const QString& port, const QString& camera);
  void SetHardwareFrames(int frames_per_turn);
  void SetHardwareLasers(TurntableLasers lasers);
  void SetHardwareImageSize(const QSize& size);
  void SetHardwareColorFrames(bool on);
  void SetHardwareOutputFolder(const QString& folder);
  void SetHardwareSimFaults(const hw::PtyFaults& faults) { sim_faults_ = faults; }  // tests
  void SetHardwareReplyTimeoutMs(int ms) { reply_timeout_ms_ = ms; }

  bool StartProcessing();    // frames on disk; errors -> scanFailed, false
  bool StartHardwareScan();  // capture into a new scan_<time> folder, then process it
  void Cancel();
  void CancelAndWait();  // the window is closing

  // --- state, for the main window and tests
  bool IsBusy() const { return job_->IsRunning(); }
  TurntableJob* job() const { return job_; }
  std::optional<TurntableOutcome> last_outcome() const { return last_outcome_; }
  std::shared_ptr<const Mesh> mesh() const { return mesh_; }
  QString last_error() const { return last_error_; }
  turntable::ScanOptions CurrentOptions() const;
  QTabWidget* source_tabs() const { return source_tabs_; }
  QPushButton* run_button() const { return run_; }
  QPushButton* cancel_button() const { return cancel_; }
  QProgressBar* progress_bar() const { return progress_; }
  QLabel* summary_label() const { return summary_; }

  enum SourceTab { kFramesTab = 0, kHardwareTab = 1 };

 signals:
  void cloudReady(std::shared_ptr<const lasersnap::Mesh> cloud);
  void meshReady(std::shared_ptr<const lasersnap::Mesh> mesh, const QString& summary);
  void scanFailed(const QString& title, const QString& message);
  void busyChanged(bool busy);
  void jobFinished(const lasersnap::gui::TurntableOutcome& outcome);

 private:
  QWidget* BuildFramesTab();
  QWidget* BuildHardwareTab();
  QWidget* BuildOptions();
  void UpdateLaserChoices();
  void UpdateState();
  void LoadSettings();
  void SaveSettings() const;
  void Fail(const QString& title, const QString& message);
  void OnProgress(double fraction, const QString& stage);
  void OnFinished(const TurntableOutcome& outcome);
  QString SummaryHtml(const TurntableOutcome& outcome) const;

  TurntableJob* job_ = nullptr;
  TurntableFolder folder_;
  QString detected_for_;  // the folder folder_ was detected from
  std::optional<TurntableOutcome> last_outcome_;
  std::shared_ptr<const Mesh> mesh_;
  QString last_error_;
  hw::PtyFaults sim_faults_;
  int reply_timeout_ms_ = 1500;
  bool loading_ = false;

  QTabWidget* source_tabs_ = nullptr;
  // From frames
  QLineEdit* frames_edit_ = nullptr;
  QLineEdit* color_edit_ = nullptr;
  QLineEdit* rig_edit_ = nullptr;
  QLabel* found_label_ = nullptr;
  // Hardware
  QComboBox* board_ = nullptr;
  QLineEdit* port_ = nullptr;
  QComboBox* camera_ = nullptr;
  QLineEdit* camera_device_ = nullptr;
  QComboBox* image_size_ = nullptr;
  QSpinBox* frames_per_turn_ = nullptr;
  QComboBox* hw_lasers_ = nullptr;
  QCheckBox* hw_color_ = nullptr;
  QLineEdit* hw_rig_edit_ = nullptr;
  QLineEdit* hw_output_ = nullptr;
  // Processing
  QComboBox* lasers_ = nullptr;
  QSpinBox* split_column_ = nullptr;
  QComboBox* surface_ = nullptr;
  QCheckBox* flat_base_ = nullptr;
  QSpinBox* threshold_ = nullptr;
  QCheckBox* roi_ = nullptr;
  QDoubleSpinBox* roi_radius_ = nullptr;
  QDoubleSpinBox* roi_min_height_ = nullptr;
  QCheckBox* undistort_ = nullptr;
  QSpinBox* stride_ = nullptr;
  // Run
  QPushButton* run_ = nullptr;
  QPushButton* cancel_ = nullptr;
  QProgressBar* progress_ = nullptr;
  QLabel* summary_ = nullptr;
};

}  // namespace lasersnap::gui
