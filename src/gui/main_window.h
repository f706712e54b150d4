// The main window of lasersnap-studio (issue 5): open a laser/texture pair (dialog, drag and
// drop, recent pairs, or a folder holding both), reconstruct on a worker thread with progress
// and Cancel, show every stage over the laser photo, the texture photo and the textured mesh in
// a VTK viewport, change parameters (re-running only the stages after the change), export
// OBJ/PLY/STL, calibrate with a wizard. It calls the library and contains no algorithm.
#pragma once

#include <QList>
#include <QMainWindow>
#include <QMessageBox>
#include <QPointer>
#include <QString>

#include <memory>
#include <optional>

#include <opencv2/core.hpp>

#include "calibration_wizard.h"
#include "gui_settings.h"
#include "image_view.h"
#include "lasersnap/core/reconstruction.h"
#include "lasersnap/core/rig.h"
#include "mesh_viewport.h"
#include "reconstruction_job.h"

class QAction;
class QActionGroup;
class QDockWidget;
class QLabel;
class QMenu;
class QProgressBar;
class QPushButton;
class QTabWidget;
class QTimer;

namespace lasersnap::gui {

class CapturePanel;
class ParametersPanel;
class TurntablePanel;

class MainWindow : public QMainWindow {
  Q_OBJECT

 public:
  explicit MainWindow(QWidget* parent = nullptr);
  ~MainWindow() override;

  // --- the actions behind the menus (public so tests drive the real paths without dialogs)
  // Loads, rotates and size-checks the photos against the current rig; texture may be empty.
  // Starts a reconstruction when "update automatically" is on. Errors -> dialog, false.
  bool OpenPair(const QString& laser_path, const QString& texture_path);
  // A folder holding *laser*.{png,jpg,...} and *texture*.*; its rig.yml becomes the rig.
  bool OpenFolder(const QString& folder);
  // Makes the rig current; the open photos are checked and reconstructed again with it unless
  // reload_photos is false (a folder that brings its own photos).
  bool OpenRig(const QString& rig_path, bool reload_photos = true);
  void SetRig(const Rig& rig, const QString& rig_path, bool reload_photos = true);
  void StartReconstruction();                             // everything, from the photos
  void RequestRun(JobKind kind);
  void CancelReconstruction();
  bool ExportMesh(const QString& path);
  void ShowCalibrationWizard();

  // Adds a dock (capture panel, turntable panel) listed in View > Panels.
  QDockWidget* AddPanelDock(const QString& title, QWidget* panel, Qt::DockWidgetArea area,
                            bool visible);

  // --- state, for the status bar and tests
  bool IsBusy() const;
  int last_job_id() const { return job_->last_job_id(); }
  bool IsWorkerRunning() const { return job_ && job_->IsWorkerRunning(); }
  std::shared_ptr<const ReconstructionResult> result() const { return result_; }
  const Rig& rig() const { return rig_; }
  QString rig_path() const { return rig_path_; }
  const ReconstructionOptions& options() const { return options_; }
  const cv::Mat& laser_image() const { return laser_bgr_; }
  const cv::Mat& texture_image() const { return texture_bgr_; }
  // What the Texture Photo tab shows and the 3D view drapes: the mesh's texture once there is one.
  const cv::Mat& shown_texture_image() const { return shown_texture_bgr_; }
  QString last_error() const { return last_error_; }
  QMessageBox* error_box() const { return error_box_; }
  CalibrationWizard* calibration_wizard() const { return wizard_; }
  int finished_jobs(JobKind kind) const { return kind == JobKind::kFull ? full_runs_ : label_runs_; }
  std::optional<JobOutcome> last_outcome() const { return last_outcome_; }

  ImageView* laser_view() const { return laser_view_; }
  ImageView* texture_view() const { return texture_view_; }
  MeshViewport* viewport() const { return viewport_; }
  ParametersPanel* parameters() const { return parameters_; }
  CapturePanel* capture_panel() const { return capture_panel_; }
  TurntablePanel* turntable_panel() const { return turntable_panel_; }
  QDockWidget* turntable_dock() const { return turntable_dock_; }
  // The turntable mesh the viewport shows and Export writes (null when it shows a single shot).
  std::shared_ptr<const Mesh> turntable_mesh() const { return turntable_mesh_; }
  QTabWidget* tabs() const { return tabs_; }
  QAction* overlay_action(Overlay overlay) const { return overlay_actions_[static_cast<int>(overlay)]; }
  QAction* render_mode_action(RenderMode mode) const { return mode_actions_[static_cast<int>(mode)]; }
  QAction* silhouette_action() const { return silhouette_action_; }
  QAction* cancel_action() const { return cancel_action_; }
  QProgressBar* progress_bar() const { return progress_; }
  QLabel* coordinate_label() const { return coordinate_label_; }

  enum Tab { kLaserTab = 0, kTextureTab = 1, k3DTab = 2 };

 signals:
  void jobFinished(const lasersnap::gui::JobOutcome& outcome);
  void rigChanged();

 protected:
  void closeEvent(QCloseEvent* event) override;
  void dragEnterEvent(QDragEnterEvent* event) override;
  void dropEvent(QDropEvent* event) override;

 private:
  void BuildActions();
  void BuildMenus();
  void BuildCentralTabs();
  void BuildDocks();
  void BuildStatusBar();
  void RestoreSettings();
  void SaveSettings();
  void UpdateRecentMenu();
  void UpdateActions();
  void UpdateOverlays();
  void UpdateSummary();
  void ShowTexture(const cv::Mat& texture_bgr, const TextureAlignment& alignment);
  void UpdateRigLabel();
  void ClearResult();
  void StartJob(JobKind kind);
  void OnJobFinished(const JobOutcome& outcome);
  void OnProgress(double fraction, const QString& stage);
  void OnParametersChanged(JobKind kind);
  void ShowError(const QString& title, const QString& message);
  // The turntable panel's merged cloud (points) or mesh, into the viewport and Export.
  void ShowTurntableMesh(std::shared_ptr<const Mesh> mesh, bool is_cloud);
  RenderMode CheckedRenderMode() const;
  void OpenPairDialog();
  void OpenFolderDialog();
  void OpenRigDialog();
  void ExportDialog();

  GuiSettings settings_;
  Rig rig_;
  QString rig_path_;  // empty = built-in prototype rig
  QString laser_path_, texture_path_;
  cv::Mat laser_bgr_, texture_bgr_;
  cv::Mat shown_texture_bgr_;  // what the Texture Photo tab shows: the photo, or the mesh's aligned texture
  ReconstructionOptions options_;
  std::shared_ptr<const ReconstructionResult> result_;
  // Extraction options the current result was made with (a "from labels" re-run reuses it).
  std::optional<LineExtractionOptions> result_extraction_;
  bool reset_view_on_next_mesh_ = true;

  ReconstructionJob* job_ = nullptr;
  std::optional<JobKind> pending_;  // to run when the cancelled job returns
  QTimer* rerun_timer_ = nullptr;   // debounces spin-box edits
  std::optional<JobKind> debounced_kind_;
  int full_runs_ = 0, label_runs_ = 0;
  std::optional<JobOutcome> last_outcome_;
  QString last_error_;
  QPointer<QMessageBox> error_box_;
  QPointer<CalibrationWizard> wizard_;
  bool closing_ = false;

  QTabWidget* tabs_ = nullptr;
  ImageView* laser_view_ = nullptr;
  ImageView* texture_view_ = nullptr;
  MeshViewport* viewport_ = nullptr;
  ParametersPanel* parameters_ = nullptr;
  CapturePanel* capture_panel_ = nullptr;
  TurntablePanel* turntable_panel_ = nullptr;
  QDockWidget* turntable_dock_ = nullptr;
  std::shared_ptr<const Mesh> turntable_mesh_;
  QMenu* recent_menu_ = nullptr;
  QMenu* panels_menu_ = nullptr;
  QLabel* status_label_ = nullptr;
  QLabel* coordinate_label_ = nullptr;
  QLabel* rig_label_ = nullptr;
  QProgressBar* progress_ = nullptr;
  QPushButton* cancel_button_ = nullptr;

  QAction* open_pair_action_ = nullptr;
  QAction* open_folder_action_ = nullptr;
  QAction* open_rig_action_ = nullptr;
  QAction* export_action_ = nullptr;
  QAction* reconstruct_action_ = nullptr;
  QAction* cancel_action_ = nullptr;
  QAction* wizard_action_ = nullptr;
  QAction* quit_action_ = nullptr;
  QAction* reset_view_action_ = nullptr;
  QAction* silhouette_action_ = nullptr;
  QAction* fit_image_action_ = nullptr;
  QAction* overlay_actions_[kNumOverlays] = {};
  QAction* mode_actions_[4] = {};
  QActionGroup* mode_group_ = nullptr;
};

}  // namespace lasersnap::gui
