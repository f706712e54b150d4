#include "main_window.h"

#include <QAction>
#include <QActionGroup>
#include <QApplication>
#include <QCloseEvent>
#include <QDir>
#include <QDockWidget>
#include <QDragEnterEvent>
#include <QDropEvent>
#include <QFileDialog>
#include <QFileInfo>
#include <QLabel>
#include <QMenu>
#include <QMenuBar>
#include <QMessageBox>
#include <QMimeData>
#include <QPainter>
#include <QProgressBar>
#include <QPushButton>
#include <QScrollArea>
#include <QStatusBar>
#include <QTabWidget>
#include <QTimer>
#include <QToolBar>
#include <QUrl>
#include <QVBoxLayout>

#include <algorithm>
#include <exception>

#include "calibration_wizard.h"
#include "capture_panel.h"
#include "image_convert.h"
#include "lasersnap/core/error.h"
#include "lasersnap/io/image_io.h"
#include "lasersnap/io/mesh_io.h"
#include "lasersnap/io/rig_file.h"
#include "parameters_panel.h"
#include "svg_icon.h"
#include "turntable_panel.h"

namespace lasersnap::gui {
namespace {

const QStringList kImageSuffixes = {"png", "jpg", "jpeg", "tif", "tiff", "bmp"};

bool IsImageFile(const QString& path) {
  return kImageSuffixes.contains(QFileInfo(path).suffix().toLower());
}

bool IsRigFile(const QString& path) {
  const QString s = QFileInfo(path).suffix().toLower();
  return s == "yml" || s == "yaml";
}

QIcon Icon(const char* name) {
  return SvgIcon(QStringLiteral(":/icons/%1.svg").arg(QLatin1String(name)));
}

QIcon SwatchIcon(const QColor& color) {
  QPixmap pixmap(16, 16);
  pixmap.fill(Qt::transparent);
  QPainter p(&pixmap);
  p.setRenderHint(QPainter::Antialiasing);
  p.setPen(QPen(QColor(40, 40, 40), 1));
  p.setBrush(color);
  p.drawRoundedRect(QRectF(1.5, 1.5, 13, 13), 3, 3);
  return QIcon(pixmap);
}

// Finds the laser and texture photos in a folder by name (laser*, texture*, as the simulator
// and `lasersnap capture` write them).
bool FindPairInFolder(const QString& folder, QString& laser, QString& texture, QString& rig) {
  const QDir dir(folder);
  const QFileInfoList files = dir.entryInfoList(QDir::Files, QDir::Name);
  for (const QFileInfo& f : files) {
    const QString name = f.fileName().toLower();
    if (IsImageFile(f.filePath())) {
      if (laser.isEmpty() && name.contains("laser")) laser = f.filePath();
      if (texture.isEmpty() && name.contains("texture")) texture = f.filePath();
    } else if (IsRigFile(f.filePath()) && rig.isEmpty() && name.contains("rig")) {
      rig = f.filePath();
    }
  }
  return !laser.isEmpty();
}

}  // namespace

MainWindow::MainWindow(QWidget* parent) : QMainWindow(parent), rig_(MakePrototypeRig()) {
  setObjectName(QStringLiteral("mainWindow"));
  setWindowTitle(tr("LaserSnap Studio"));
  setWindowIcon(Icon("app"));
  setAcceptDrops(true);
  setDockOptions(QMainWindow::AnimatedDocks | QMainWindow::AllowTabbedDocks);
  job_ = new ReconstructionJob(this);
  connect(job_, &ReconstructionJob::progressChanged, this, &MainWindow::OnProgress);
  connect(job_, &ReconstructionJob::finished, this, &MainWindow::OnJobFinished);
  rerun_timer_ = new QTimer(this);
  rerun_timer_->setSingleShot(true);
  rerun_timer_->setInterval(300);
  connect(rerun_timer_, &QTimer::timeout, this, [this]() {
    if (debounced_kind_) RequestRun(*debounced_kind_);
    debounced_kind_.reset();
  });

  BuildActions();
  BuildCentralTabs();
  BuildDocks();
  BuildMenus();
  BuildStatusBar();
  RestoreSettings();
  UpdateActions();
  UpdateRigLabel();
}

MainWindow::~MainWindow() {
  // The job object is a child: its destructor cancels and waits for the worker.
  closing_ = true;
  if (job_) {
    job_->Cancel();
    job_->WaitForFinished();
  }
}

// ------------------------------------------------------------------------- construction

void MainWindow::BuildActions() {
  open_pair_action_ = new QAction(Icon("open"), tr("&Open Photo Pair..."), this);
  open_pair_action_->setShortcut(QKeySequence::Open);
  open_pair_action_->setToolTip(tr("Open a laser photo and its texture photo"));
  connect(open_pair_action_, &QAction::triggered, this, &MainWindow::OpenPairDialog);

  open_folder_action_ = new QAction(Icon("folder"), tr("Open Pair &Folder..."), this);
  open_folder_action_->setShortcut(QKeySequence(tr("Ctrl+Shift+O")));
  open_folder_action_->setToolTip(tr("Open a folder holding laser.*, texture.* and rig.yml"));
  connect(open_folder_action_, &QAction::triggered, this, &MainWindow::OpenFolderDialog);

  open_rig_action_ = new QAction(Icon("rig"), tr("Open &Rig File..."), this);
  open_rig_action_->setToolTip(tr("Use a rig file (camera intrinsics and elevation angles)"));
  connect(open_rig_action_, &QAction::triggered, this, &MainWindow::OpenRigDialog);

  export_action_ = new QAction(Icon("export"), tr("&Export Mesh..."), this);
  export_action_->setShortcut(QKeySequence::SaveAs);
  export_action_->setToolTip(tr("Write the mesh as OBJ (textured), PLY or STL"));
  connect(export_action_, &QAction::triggered, this, &MainWindow::ExportDialog);

  reconstruct_action_ = new QAction(Icon("reconstruct"), tr("&Reconstruct"), this);
  reconstruct_action_->setShortcut(QKeySequence(Qt::Key_F5));
  reconstruct_action_->setToolTip(tr("Run every stage on the current photos (F5)"));
  connect(reconstruct_action_, &QAction::triggered, this, &MainWindow::StartReconstruction);

  cancel_action_ = new QAction(Icon("cancel"), tr("&Cancel"), this);
  cancel_action_->setShortcut(QKeySequence(Qt::Key_Escape));
  cancel_action_->setToolTip(tr("Stop the running reconstruction (Esc)"));
  connect(cancel_action_, &QAction::triggered, this, &MainWindow::CancelReconstruction);

  wizard_action_ = new QAction(Icon("wizard"), tr("&Calibration Wizard..."), this);
  wizard_action_->setToolTip(tr("Calibrate the camera and the raster generator"));
  connect(wizard_action_, &QAction::triggered, this, &MainWindow::ShowCalibrationWizard);

  quit_action_ = new QAction(tr("&Quit"), this);
  quit_action_->setShortcut(QKeySequence::Quit);
  connect(quit_action_, &QAction::triggered, this, &QWidget::close);

  reset_view_action_ = new QAction(Icon("reset_view"), tr("Reset &View"), this);
  reset_view_action_->setShortcut(QKeySequence(tr("R")));
  reset_view_action_->setToolTip(tr("Look from the camera at the whole mesh (R)"));

  fit_image_action_ = new QAction(Icon("fit"), tr("&Fit Photo"), this);
  fit_image_action_->setToolTip(tr("Fit the photo to the window"));

  silhouette_action_ = new QAction(Icon("silhouette"), tr("&Silhouette"), this);
  silhouette_action_->setCheckable(true);
  silhouette_action_->setToolTip(tr("Draw the mesh's silhouette edges (as in Figure 11)"));

  const char* mode_names[4] = {"Textured", "Shaded", "Wireframe", "Points"};
  const char* mode_icons[4] = {"textured", "shaded", "wireframe", "points"};
  mode_group_ = new QActionGroup(this);
  for (int i = 0; i < 4; ++i) {
    mode_actions_[i] = new QAction(Icon(mode_icons[i]), tr(mode_names[i]), this);
    mode_actions_[i]->setCheckable(true);
    mode_actions_[i]->setShortcut(QKeySequence(QString::number(i + 1)));
    mode_actions_[i]->setToolTip(tr("%1 (%2)").arg(tr(mode_names[i])).arg(i + 1));
    mode_group_->addAction(mode_actions_[i]);
  }
  mode_actions_[0]->setChecked(true);

  for (int i = 0; i < kNumOverlays; ++i) {
    const auto overlay = static_cast<Overlay>(i);
    overlay_actions_[i] = new QAction(SwatchIcon(OverlayColor(overlay)), tr(OverlayName(overlay)), this);
    overlay_actions_[i]->setToolTip(tr(OverlayHint(overlay)));
    overlay_actions_[i]->setCheckable(true);
    overlay_actions_[i]->setChecked(true);
    overlay_actions_[i]->setShortcut(QKeySequence(QStringLiteral("Ctrl+%1").arg(i + 1)));
  }
}

void MainWindow::BuildCentralTabs() {
  tabs_ = new QTabWidget(this);
  tabs_->setObjectName(QStringLiteral("viewTabs"));
  tabs_->setDocumentMode(true);

  // Laser photo + overlay bar.
  auto* laser_page = new QWidget(tabs_);
  auto* ll = new QVBoxLayout(laser_page);
  ll->setContentsMargins(0, 0, 0, 0);
  ll->setSpacing(0);
  auto* overlay_bar = new QToolBar(tr("Overlays"), laser_page);
  overlay_bar->setObjectName(QStringLiteral("overlayBar"));
  overlay_bar->setToolButtonStyle(Qt::ToolButtonTextBesideIcon);
  overlay_bar->setIconSize(QSize(16, 16));
  overlay_bar->addWidget(new QLabel(tr("  Show: "), overlay_bar));
  for (QAction* a : overlay_actions_) overlay_bar->addAction(a);
  overlay_bar->addSeparator();
  overlay_bar->addAction(fit_image_action_);
  ll->addWidget(overlay_bar);
  laser_view_ = new ImageView(laser_page);
  laser_view_->setObjectName(QStringLiteral("laserView"));
  laser_view_->SetPlaceholderText(
      tr("Open a laser photo and its texture photo (Ctrl+O),\n"
         "or drop them, or a folder holding both, here."));
  ll->addWidget(laser_view_, 1);
  tabs_->addTab(laser_page, Icon("laser"), tr("Laser Photo"));

  texture_view_ = new ImageView(tabs_);
  texture_view_->setObjectName(QStringLiteral("textureView"));
  texture_view_->SetPlaceholderText(tr("No texture photo: the mesh will be shaded."));
  tabs_->addTab(texture_view_, Icon("texture"), tr("Texture Photo"));

  // 3D view + its bar.
  auto* view_page = new QWidget(tabs_);
  auto* vl = new QVBoxLayout(view_page);
  vl->setContentsMargins(0, 0, 0, 0);
  vl->setSpacing(0);
  auto* view_bar = new QToolBar(tr("3D View"), view_page);
  view_bar->setObjectName(QStringLiteral("viewBar"));
  view_bar->setToolButtonStyle(Qt::ToolButtonTextBesideIcon);
  view_bar->setIconSize(QSize(18, 18));
  for (QAction* a : mode_actions_) view_bar->addAction(a);
  view_bar->addSeparator();
  view_bar->addAction(silhouette_action_);
  view_bar->addAction(reset_view_action_);
  auto* hint = new QLabel(tr("   Drag: orbit · Shift+drag: pan · Wheel: zoom"), view_bar);
  hint->setStyleSheet(QStringLiteral("color: palette(mid);"));
  view_bar->addWidget(hint);
  vl->addWidget(view_bar);
  viewport_ = new MeshViewport(view_page);
  viewport_->setObjectName(QStringLiteral("meshViewport"));
  vl->addWidget(viewport_, 1);
  tabs_->addTab(view_page, Icon("cube"), tr("3D View"));
  setCentralWidget(tabs_);

  for (int i = 0; i < kNumOverlays; ++i) {
    connect(overlay_actions_[i], &QAction::toggled, this, [this, i](bool on) {
      laser_view_->SetOverlayVisible(static_cast<Overlay>(i), on);
      settings_.set_overlay_visible(i, on);
    });
  }
  for (int i = 0; i < 4; ++i) {
    connect(mode_actions_[i], &QAction::triggered, this, [this, i]() {
      viewport_->SetRenderMode(static_cast<RenderMode>(i));
      settings_.set_render_mode(i);
    });
  }
  connect(silhouette_action_, &QAction::toggled, this, [this](bool on) {
    viewport_->SetSilhouetteVisible(on);
    settings_.set_silhouette(on);
  });
  connect(reset_view_action_, &QAction::triggered, viewport_, &MeshViewport::ResetView);
  connect(fit_image_action_, &QAction::triggered, this, [this]() {
    laser_view_->FitToWindow();
    texture_view_->FitToWindow();
  });
  connect(viewport_, &MeshViewport::pointHovered, this,
          [this](bool hit, double x, double y, double z) {
            coordinate_label_->setText(
                hit ? tr("X %1  Y %2  Z %3 mm (camera frame)")
                          .arg(x, 0, 'f', 1).arg(y, 0, 'f', 1).arg(z, 0, 'f', 1)
                    : QString());
          });
  auto pixel_readout = [this](ImageView* view, const cv::Mat* image) {
    connect(view, &ImageView::pixelHovered, this, [this, image](bool inside, double u, double v) {
      if (!inside || image->empty()) {
        coordinate_label_->clear();
        return;
      }
      const int x = static_cast<int>(u + 0.5), y = static_cast<int>(v + 0.5);
      if (x < 0 || y < 0 || x >= image->cols || y >= image->rows) return;
      const cv::Vec3b bgr = image->at<cv::Vec3b>(y, x);
      coordinate_label_->setText(tr("u %1  v %2   RGB %3 %4 %5")
                                     .arg(x).arg(y).arg(bgr[2]).arg(bgr[1]).arg(bgr[0]));
    });
  };
  pixel_readout(laser_view_, &laser_bgr_);
  pixel_readout(texture_view_, &shown_texture_bgr_);
}

void MainWindow::BuildDocks() {
  parameters_ = new ParametersPanel(this);
  parameters_->setObjectName(QStringLiteral("parametersPanel"));
  auto* scroll = new QScrollArea(this);
  scroll->setWidget(parameters_);
  scroll->setWidgetResizable(true);
  scroll->setFrameShape(QFrame::NoFrame);
  scroll->setHorizontalScrollBarPolicy(Qt::ScrollBarAlwaysOff);
  scroll->setMinimumWidth(std::max(330, parameters_->minimumSizeHint().width() + 24));
  QDockWidget* dock = AddPanelDock(tr("Parameters"), scroll, Qt::RightDockWidgetArea, true);
  dock->setObjectName(QStringLiteral("parametersDock"));
  resizeDocks({dock}, {340}, Qt::Horizontal);
  connect(parameters_, &ParametersPanel::parametersChanged, this, &MainWindow::OnParametersChanged);

  // Capture (hw/capture.h): a captured pair opens at once.
  capture_panel_ = new CapturePanel(this);
  capture_panel_->setObjectName(QStringLiteral("capturePanel"));
  capture_panel_->SetRig(rig_);
  capture_panel_->SetOutputFolder(settings_.last_folder(QStringLiteral("capture")));
  AddPanelDock(tr("Capture"), capture_panel_, Qt::RightDockWidgetArea, false);
  connect(capture_panel_, &CapturePanel::pairCaptured, this, [this](const QString& laser, const QString& texture) {
    settings_.set_last_folder(QStringLiteral("capture"), QFileInfo(laser).absolutePath());
    OpenPair(laser, texture);
  });
  connect(capture_panel_, &CapturePanel::captureFailed, this,
          [this](const QString& message) { ShowError(tr("Capture failed"), message); });
  connect(this, &MainWindow::rigChanged, this, [this]() { capture_panel_->SetRig(rig_); });
  connect(parameters_, &ParametersPanel::reconstructRequested, this, &MainWindow::StartReconstruction);

  // Turntable (issue 7): frames on disk or a hardware scan -> the merged cloud, then the
  // watertight mesh, in the 3D view; tabbed with the parameters.
  turntable_panel_ = new TurntablePanel(this);
  turntable_panel_->setObjectName(QStringLiteral("turntablePanel"));
  auto* tt_scroll = new QScrollArea(this);
  tt_scroll->setWidget(turntable_panel_);
  tt_scroll->setWidgetResizable(true);
  tt_scroll->setFrameShape(QFrame::NoFrame);
  tt_scroll->setHorizontalScrollBarPolicy(Qt::ScrollBarAlwaysOff);
  tt_scroll->setMinimumWidth(std::max(330, turntable_panel_->minimumSizeHint().width() + 24));
  turntable_dock_ = AddPanelDock(tr("Turntable"), tt_scroll, Qt::RightDockWidgetArea, false);
  tabifyDockWidget(dock, turntable_dock_);
  dock->raise();
  connect(turntable_panel_, &TurntablePanel::cloudReady, this,
          [this](std::shared_ptr<const Mesh> cloud) { ShowTurntableMesh(std::move(cloud), true); });
  connect(turntable_panel_, &TurntablePanel::meshReady, this,
          [this](std::shared_ptr<const Mesh> mesh, const QString& summary) {
            ShowTurntableMesh(std::move(mesh), false);
            status_label_->setText(summary);
          });
  connect(turntable_panel_, &TurntablePanel::scanFailed, this, &MainWindow::ShowError);
}

QDockWidget* MainWindow::AddPanelDock(const QString& title, QWidget* panel,
                                      Qt::DockWidgetArea area, bool visible) {
  auto* dock = new QDockWidget(title, this);
  dock->setObjectName(title.simplified().remove(' ') + QStringLiteral("Dock"));
  dock->setWidget(panel);
  dock->setFeatures(QDockWidget::DockWidgetMovable | QDockWidget::DockWidgetClosable |
                    QDockWidget::DockWidgetFloatable);
  addDockWidget(area, dock);
  dock->setVisible(visible);
  if (panels_menu_) panels_menu_->addAction(dock->toggleViewAction());
  return dock;
}

void MainWindow::BuildMenus() {
  QMenu* file = menuBar()->addMenu(tr("&File"));
  file->addAction(open_pair_action_);
  file->addAction(open_folder_action_);
  recent_menu_ = file->addMenu(Icon("open"), tr("Open &Recent"));
  recent_menu_->setObjectName(QStringLiteral("recentMenu"));
  file->addSeparator();
  file->addAction(open_rig_action_);
  file->addSeparator();
  file->addAction(export_action_);
  file->addSeparator();
  file->addAction(quit_action_);

  QMenu* run = menuBar()->addMenu(tr("&Reconstruction"));
  run->addAction(reconstruct_action_);
  run->addAction(cancel_action_);

  QMenu* view = menuBar()->addMenu(tr("&View"));
  QMenu* overlays = view->addMenu(tr("&Overlays"));
  for (QAction* a : overlay_actions_) overlays->addAction(a);
  view->addAction(fit_image_action_);
  view->addSeparator();
  for (QAction* a : mode_actions_) view->addAction(a);
  view->addAction(silhouette_action_);
  view->addAction(reset_view_action_);
  view->addSeparator();
  panels_menu_ = view->addMenu(tr("&Panels"));
  for (QDockWidget* dock : findChildren<QDockWidget*>()) {
    panels_menu_->addAction(dock->toggleViewAction());
  }

  QMenu* tools = menuBar()->addMenu(tr("&Tools"));
  tools->addAction(wizard_action_);

  QMenu* help = menuBar()->addMenu(tr("&Help"));
  help->addAction(tr("&About LaserSnap Studio"), this, [this]() {
    QMessageBox::about(this, tr("About LaserSnap Studio"),
                       tr("<b>LaserSnap Studio</b><p>3D from one laser photo and one texture "
                          "photo taken with a raster laser generator.</p>"));
  });

  QToolBar* main_bar = addToolBar(tr("Main"));
  main_bar->setObjectName(QStringLiteral("mainToolBar"));
  main_bar->setToolButtonStyle(Qt::ToolButtonTextUnderIcon);
  main_bar->setIconSize(QSize(24, 24));
  main_bar->addAction(open_pair_action_);
  main_bar->addAction(open_folder_action_);
  main_bar->addAction(open_rig_action_);
  main_bar->addSeparator();
  main_bar->addAction(reconstruct_action_);
  main_bar->addAction(cancel_action_);
  main_bar->addAction(export_action_);
  main_bar->addSeparator();
  main_bar->addAction(wizard_action_);
}

void MainWindow::BuildStatusBar() {
  status_label_ = new QLabel(tr("Ready"), this);
  status_label_->setObjectName(QStringLiteral("statusMessage"));
  statusBar()->addWidget(status_label_, 1);
  coordinate_label_ = new QLabel(this);
  coordinate_label_->setObjectName(QStringLiteral("coordinateLabel"));
  coordinate_label_->setMinimumWidth(300);
  statusBar()->addPermanentWidget(coordinate_label_);
  rig_label_ = new QLabel(this);
  rig_label_->setObjectName(QStringLiteral("rigLabel"));
  statusBar()->addPermanentWidget(rig_label_);
  progress_ = new QProgressBar(this);
  progress_->setObjectName(QStringLiteral("progressBar"));
  progress_->setRange(0, 1000);
  progress_->setFixedWidth(220);
  progress_->setTextVisible(true);
  progress_->setVisible(false);
  statusBar()->addPermanentWidget(progress_);
  cancel_button_ = new QPushButton(Icon("cancel"), tr("Cancel"), this);
  cancel_button_->setObjectName(QStringLiteral("cancelButton"));
  cancel_button_->setVisible(false);
  connect(cancel_button_, &QPushButton::clicked, this, &MainWindow::CancelReconstruction);
  statusBar()->addPermanentWidget(cancel_button_);
}

void MainWindow::RestoreSettings() {
  settings_.LoadOptions(options_);
  parameters_->SetFrom(options_);
  for (int i = 0; i < kNumOverlays; ++i) overlay_actions_[i]->setChecked(settings_.overlay_visible(i));
  const int mode = std::clamp(settings_.render_mode(), 0, 3);
  mode_actions_[mode]->setChecked(true);
  viewport_->SetRenderMode(static_cast<RenderMode>(mode));
  silhouette_action_->setChecked(settings_.silhouette());
  if (!settings_.window_geometry().isEmpty()) restoreGeometry(settings_.window_geometry());
  if (!settings_.window_state().isEmpty()) restoreState(settings_.window_state());
  const QString rig_path = settings_.rig_path();
  if (!rig_path.isEmpty()) {
    try {
      Rig rig = ReadRigFile(QStringToPath(rig_path));
      rig_ = std::move(rig);
      rig_path_ = rig_path;
      capture_panel_->SetRig(rig_);
    } catch (const std::exception& e) {
      // The remembered rig moved or broke: fall back to the built-in one and say so.
      status_label_->setText(tr("Could not load the last rig (%1); using the built-in rig.")
                                 .arg(QString::fromStdString(e.what())));
    }
  }
  UpdateRecentMenu();
}

void MainWindow::SaveSettings() {
  settings_.SaveOptions(options_);
  settings_.set_window_layout(saveGeometry(), saveState());
  settings_.Sync();
}

void MainWindow::UpdateRecentMenu() {
  recent_menu_->clear();
  const QList<RecentPair> pairs = settings_.recent_pairs();
  for (const RecentPair& pair : pairs) {
    const QString label = QFileInfo(pair.laser_path).dir().dirName() + QStringLiteral("/") +
                          QFileInfo(pair.laser_path).fileName() +
                          (pair.texture_path.isEmpty()
                               ? QString()
                               : QStringLiteral(" + ") + QFileInfo(pair.texture_path).fileName());
    QAction* a = recent_menu_->addAction(label);
    a->setToolTip(pair.laser_path);
    connect(a, &QAction::triggered, this, [this, pair]() { OpenPair(pair.laser_path, pair.texture_path); });
  }
  if (pairs.isEmpty()) {
    recent_menu_->addAction(tr("(none)"))->setEnabled(false);
  } else {
    recent_menu_->addSeparator();
    recent_menu_->addAction(tr("Clear List"), this, [this]() {
      settings_.clear_recent_pairs();
      UpdateRecentMenu();
    });
  }
}

void MainWindow::UpdateActions() {
  const bool busy = IsBusy();
  const bool has_photo = !laser_bgr_.empty();
  reconstruct_action_->setEnabled(has_photo);
  cancel_action_->setEnabled(busy);
  export_action_->setEnabled((result_ && result_->mesh.NumVertices() > 0) || turntable_mesh_);
  parameters_->SetBusy(busy || !has_photo);
  progress_->setVisible(busy);
  cancel_button_->setVisible(busy);
}

void MainWindow::UpdateRigLabel() {
  QString text;
  if (rig_path_.isEmpty()) {
    text = tr("Rig: built-in prototype");
  } else {
    text = tr("Rig: %1").arg(QFileInfo(rig_path_).fileName());
  }
  const int lines = rig_.raster ? static_cast<int>(rig_.raster->elevation_angles_deg.size()) : 0;
  text += tr(" (%1x%2, %3 lines)").arg(rig_.camera.image_width).arg(rig_.camera.image_height).arg(lines);
  rig_label_->setText(text);
  rig_label_->setToolTip(rig_path_.isEmpty() ? tr("MakePrototypeRig(): the paper's prototype") : rig_path_);
}

// ------------------------------------------------------------------------- opening

bool MainWindow::OpenPair(const QString& laser_path, const QString& texture_path) {
  cv::Mat laser, texture;
  try {
    laser = PrepareImageForRig(ReadImageBgr(QStringToPath(laser_path), "laser photo"), rig_,
                               QStringToPath(laser_path));
    if (!texture_path.isEmpty()) {
      texture = PrepareImageForRig(ReadImageBgr(QStringToPath(texture_path), "texture photo"),
                                   rig_, QStringToPath(texture_path));
    }
  } catch (const std::exception& e) {
    ShowError(tr("Cannot open the photos"), QString::fromStdString(e.what()));
    return false;
  }
  if (IsBusy()) job_->Cancel();
  pending_.reset();
  laser_path_ = laser_path;
  texture_path_ = texture_path;
  laser_bgr_ = laser;
  texture_bgr_ = texture;
  ClearResult();
  laser_view_->SetImage(MatToQImage(laser_bgr_));
  ShowTexture(texture_bgr_, TextureAlignment{});
  reset_view_on_next_mesh_ = true;
  tabs_->setCurrentIndex(kLaserTab);
  settings_.add_recent_pair({laser_path, texture_path});
  settings_.set_last_folder(QStringLiteral("photos"), QFileInfo(laser_path).absolutePath());
  UpdateRecentMenu();
  setWindowTitle(tr("%1 - LaserSnap Studio").arg(QFileInfo(laser_path).fileName()));
  status_label_->setText(tr("Opened %1 (%2x%3)%4")
                             .arg(QFileInfo(laser_path).fileName())
                             .arg(laser_bgr_.cols)
                             .arg(laser_bgr_.rows)
                             .arg(texture_bgr_.empty() ? tr(", no texture photo") : QString()));
  UpdateActions();
  if (parameters_->auto_update()) RequestRun(JobKind::kFull);
  return true;
}

bool MainWindow::OpenFolder(const QString& folder) {
  QString laser, texture, rig;
  if (!FindPairInFolder(folder, laser, texture, rig)) {
    ShowError(tr("No laser photo in the folder"),
              tr("%1 holds no image whose name contains \"laser\" (e.g. laser.png); "
                 "open the photos one by one with Open Photo Pair instead.")
                  .arg(QDir::toNativeSeparators(folder)));
    return false;
  }
  if (!rig.isEmpty() && !OpenRig(rig, /*reload_photos=*/false)) return false;
  return OpenPair(laser, texture);
}

bool MainWindow::OpenRig(const QString& rig_path, bool reload_photos) {
  try {
    Rig rig = ReadRigFile(QStringToPath(rig_path));
    SetRig(rig, rig_path, reload_photos);
  } catch (const std::exception& e) {
    ShowError(tr("Cannot use the rig file"), QString::fromStdString(e.what()));
    return false;
  }
  return true;
}

void MainWindow::SetRig(const Rig& rig, const QString& rig_path, bool reload_photos) {
  rig_ = rig;
  rig_path_ = rig_path;
  settings_.set_rig_path(rig_path);
  if (!rig_path.isEmpty()) settings_.set_last_folder(QStringLiteral("rig"), QFileInfo(rig_path).absolutePath());
  UpdateRigLabel();
  emit rigChanged();
  // The photos were checked against the old rig: reload them against the new one.
  if (reload_photos && !laser_path_.isEmpty()) {
    OpenPair(laser_path_, texture_path_);
  }
}

void MainWindow::OpenPairDialog() {
  const QString filter = tr("Images (*.png *.jpg *.jpeg *.tif *.tiff *.bmp)");
  const QString laser = QFileDialog::getOpenFileName(
      this, tr("Open the Laser Photo"), settings_.last_folder(QStringLiteral("photos")), filter);
  if (laser.isEmpty()) return;
  // Offer the matching texture photo (laser.png -> texture.png) as the default.
  QString guess = QFileInfo(laser).absolutePath();
  const QString name = QFileInfo(laser).fileName();
  if (name.contains(QLatin1String("laser"), Qt::CaseInsensitive)) {
    QString t = name;
    t.replace(QLatin1String("laser"), QLatin1String("texture"), Qt::CaseInsensitive);
    if (QFileInfo::exists(QDir(guess).filePath(t))) guess = QDir(guess).filePath(t);
  }
  const QString texture = QFileDialog::getOpenFileName(
      this, tr("Open the Texture Photo (Cancel: none)"), guess, filter);
  OpenPair(laser, texture);
}

void MainWindow::OpenFolderDialog() {
  const QString folder = QFileDialog::getExistingDirectory(
      this, tr("Open a Folder Holding a Photo Pair"), settings_.last_folder(QStringLiteral("photos")));
  if (!folder.isEmpty()) OpenFolder(folder);
}

void MainWindow::OpenRigDialog() {
  const QString path = QFileDialog::getOpenFileName(
      this, tr("Open a Rig File"), settings_.last_folder(QStringLiteral("rig")),
      tr("Rig files (*.yml *.yaml)"));
  if (!path.isEmpty()) OpenRig(path);
}

void MainWindow::ExportDialog() {
  QString selected;
  const QString base = turntable_mesh_ ? QStringLiteral("turntable")
                                       : QFileInfo(laser_path_).completeBaseName();
  const QString path = QFileDialog::getSaveFileName(
      this, tr("Export the Mesh"),
      QDir(settings_.last_folder(QStringLiteral("export"))).filePath(base + QStringLiteral("_mesh.obj")),
      tr("Textured OBJ (*.obj);;Binary PLY with colours (*.ply);;Binary STL for printing (*.stl)"),
      &selected);
  if (path.isEmpty()) return;
  QString final_path = path;
  if (QFileInfo(path).suffix().isEmpty()) {
    final_path += selected.contains("*.ply") ? ".ply" : selected.contains("*.stl") ? ".stl" : ".obj";
  }
  ExportMesh(final_path);
}

void MainWindow::dragEnterEvent(QDragEnterEvent* event) {
  if (event->mimeData()->hasUrls()) event->acceptProposedAction();
}

void MainWindow::dropEvent(QDropEvent* event) {
  QStringList files;
  for (const QUrl& url : event->mimeData()->urls()) {
    if (url.isLocalFile()) files << url.toLocalFile();
  }
  if (files.isEmpty()) return;
  event->acceptProposedAction();
  if (files.size() == 1 && QFileInfo(files[0]).isDir()) {
    OpenFolder(files[0]);
    return;
  }
  QString laser, texture;
  for (const QString& f : files) {
    if (IsRigFile(f)) {
      OpenRig(f);
    } else if (IsImageFile(f)) {
      const QString name = QFileInfo(f).fileName().toLower();
      if (name.contains("texture") && texture.isEmpty()) {
        texture = f;
      } else if (laser.isEmpty()) {
        laser = f;
      } else if (texture.isEmpty()) {
        texture = f;
      }
    }
  }
  if (!laser.isEmpty()) {
    OpenPair(laser, texture);
  } else if (!texture.isEmpty() && !laser_path_.isEmpty()) {
    OpenPair(laser_path_, texture);  // a texture photo for the current laser photo
  }
}

// ------------------------------------------------------------------------- running

bool MainWindow::IsBusy() const { return job_ && job_->IsRunning(); }

void MainWindow::StartReconstruction() { RequestRun(JobKind::kFull); }

void MainWindow::OnParametersChanged(JobKind kind) {
  parameters_->ApplyTo(options_);
  if (!parameters_->auto_update() || laser_bgr_.empty()) return;
  // Spin boxes fire per keystroke: wait until the value rests. Full dominates from-labels.
  if (!debounced_kind_ || kind == JobKind::kFull) debounced_kind_ = kind;
  rerun_timer_->start();
}

void MainWindow::RequestRun(JobKind kind) {
  if (laser_bgr_.empty() || closing_) return;
  parameters_->ApplyTo(options_);
  // Only the stages after labelling may be re-run, and only on a result made from the same
  // photos and the same extraction options.
  if (kind == JobKind::kFromLabels &&
      (!result_ || !result_extraction_ ||
       result_extraction_->laser_channel != options_.extraction.laser_channel ||
       result_extraction_->threshold != options_.extraction.threshold)) {
    kind = JobKind::kFull;
  }
  if (IsBusy()) {
    if (!pending_ || kind == JobKind::kFull) pending_ = kind;
    // A from-labels request can reuse the labels only if the running job is not a full one
    // that will replace them; queueing full is always right.
    if (pending_ == JobKind::kFromLabels) pending_ = JobKind::kFull;
    job_->Cancel();
    return;
  }
  StartJob(kind);
}

void MainWindow::StartJob(JobKind kind) {
  try {
    options_.Check();
  } catch (const std::exception& e) {
    ShowError(tr("Invalid parameters"), QString::fromStdString(e.what()));
    return;
  }
  JobRequest request;
  request.kind = kind;
  request.laser_bgr = laser_bgr_;
  request.texture_bgr = texture_bgr_;
  request.rig = rig_;
  request.options = options_;
  if (kind == JobKind::kFromLabels) request.previous = result_;
  job_->Start(std::move(request));
  progress_->setValue(0);
  progress_->setFormat(tr("Starting..."));
  status_label_->setText(kind == JobKind::kFull ? tr("Reconstructing...")
                                                : tr("Re-running the stages after labelling..."));
  UpdateActions();
}

void MainWindow::CancelReconstruction() {
  pending_.reset();
  debounced_kind_.reset();
  rerun_timer_->stop();
  if (IsBusy()) {
    job_->Cancel();
    status_label_->setText(tr("Cancelling..."));
  }
}

void MainWindow::OnProgress(double fraction, const QString& stage) {
  progress_->setValue(static_cast<int>(std::clamp(fraction, 0.0, 1.0) * 1000));
  progress_->setFormat(tr("%1  %p%").arg(stage));
}

void MainWindow::ShowTexture(const cv::Mat& texture_bgr, const TextureAlignment& alignment) {
  // Set only when it changes: a new image fits the view to the window again.
  if (texture_bgr.data == shown_texture_bgr_.data && texture_bgr.size() == shown_texture_bgr_.size() &&
      texture_view_->HasImage() == !texture_bgr.empty()) {
    return;
  }
  shown_texture_bgr_ = texture_bgr;
  texture_view_->SetImage(MatToQImage(shown_texture_bgr_));
  tabs_->setTabToolTip(kTextureTab, alignment.applied
                                        ? tr("The texture photo moved onto the laser photo (the camera moved "
                                             "between the shots), as the mesh uses it")
                                        : tr("The texture photo as taken"));
}

void MainWindow::OnJobFinished(const JobOutcome& outcome) {
  last_outcome_ = outcome;
  if (closing_) return;
  if (outcome.cancelled) {
    status_label_->setText(tr("Cancelled after %1 ms.").arg(outcome.elapsed_ms, 0, 'f', 0));
  } else if (!outcome.result) {
    ClearResult();
    status_label_->setText(tr("Reconstruction failed."));
    ShowError(tr("Reconstruction failed"), outcome.error);
  } else {
    if (outcome.kind == JobKind::kFull) {
      ++full_runs_;
    } else {
      ++label_runs_;
    }
    result_ = outcome.result;
    result_extraction_ = options_.extraction;
    turntable_mesh_.reset();
    // A turntable cloud left the view in points mode: back to the user's mode.
    if (viewport_->render_mode() != CheckedRenderMode()) viewport_->SetRenderMode(CheckedRenderMode());
    UpdateOverlays();
    // The mesh's own texture: the texture photo moved onto the laser photo where the camera moved
    // between the shots (ReconstructionResult::texture_alignment), else the photo itself.
    const cv::Mat& mesh_texture = result_->mesh.texture_bgr.empty() ? texture_bgr_ : result_->mesh.texture_bgr;
    viewport_->SetMesh(result_->mesh, mesh_texture, reset_view_on_next_mesh_);
    ShowTexture(mesh_texture, result_->texture_alignment);
    reset_view_on_next_mesh_ = false;
    UpdateSummary();
    status_label_->setText(tr("%1 lines, %2 triangles in %3 ms%4")
                               .arg(result_->num_lines_found)
                               .arg(result_->mesh.NumFaces())
                               .arg(outcome.elapsed_ms, 0, 'f', 0)
                               .arg(outcome.kind == JobKind::kFromLabels
                                        ? tr(" (stages after labelling only)")
                                        : QString()));
  }
  UpdateActions();
  emit jobFinished(outcome);
  if (pending_ && !closing_) {
    const JobKind next = *pending_;
    pending_.reset();
    RequestRun(next);
  }
}

void MainWindow::ClearResult() {
  result_.reset();
  turntable_mesh_.reset();
  result_extraction_.reset();
  laser_view_->ClearOverlays();
  viewport_->ClearMesh();
  parameters_->SetResultSummary(tr("Nothing reconstructed yet."));
  parameters_->SetThresholdUsed(0);
  UpdateActions();
}

void MainWindow::UpdateOverlays() {
  if (!result_) return;
  laser_view_->SetOverlaySize(QSize(result_->peaks.image_size.width, result_->peaks.image_size.height));
  laser_view_->SetPeaks(result_->peaks);
  laser_view_->SetSegments(result_->segments);
  laser_view_->SetReferenceColumn(result_->labelling.reference_column);
  laser_view_->SetFilledSamples(result_->filled);
  laser_view_->SetRemovedOutliers(result_->cleanup.removed);
  laser_view_->SetOcclusionCues(result_->peaks);
  for (int i = 0; i < kNumOverlays; ++i) {
    laser_view_->SetOverlayVisible(static_cast<Overlay>(i), overlay_actions_[i]->isChecked());
  }
}

void MainWindow::UpdateSummary() {
  if (!result_) return;
  const ReconstructionResult& r = *result_;
  parameters_->SetThresholdUsed(r.peaks.threshold_used);
  double total_ms = 0;
  QString timings;
  for (const auto& [stage, ms] : r.stage_ms) {
    total_ms += ms;
    timings += tr("<tr><td>%1</td><td align=right>%2 ms</td></tr>")
                   .arg(QString::fromStdString(stage).toHtmlEscaped())
                   .arg(ms, 0, 'f', 1);
  }
  QString html =
      tr("<table cellspacing=2>"
         "<tr><td>Lines found</td><td align=right><b>%1</b> of %2</td></tr>"
         "<tr><td>Peaks</td><td align=right>%3</td></tr>"
         "<tr><td>Segments labelled</td><td align=right>%4 (dropped %5)</td></tr>"
         "<tr><td>Reference column</td><td align=right>u = %6</td></tr>"
         "<tr><td>Peaks tracked</td><td align=right>%7</td></tr>"
         "<tr><td>3D samples</td><td align=right>%8</td></tr>"
         "<tr><td>Outliers removed</td><td align=right>%9</td></tr>"
         "<tr><td>Gap samples filled</td><td align=right>%10</td></tr>"
         "<tr><td>Mesh vertices</td><td align=right>%11</td></tr>"
         "<tr><td>Mesh triangles</td><td align=right><b>%12</b></td></tr>"
         "</table>")
          .arg(r.num_lines_found)
          .arg(r.labelling.num_lines_in_rig)
          .arg(r.peaks.Count())
          .arg(r.labelling.num_labelled_segments)
          .arg(r.labelling.num_dropped_segments)
          .arg(r.labelling.reference_column)
          .arg(r.num_tracked_peaks)
          .arg(r.samples.size())
          .arg(r.cleanup.removed.size())
          .arg(r.filled.size())
          .arg(r.mesh.NumVertices())
          .arg(r.mesh.NumFaces());
  if (r.working_scale != 1.0) {
    html += tr("<p>Reconstructed at %1 x %2 px (the photos are %3 x %4; the mesh keeps the full-size "
               "texture).</p>")
                .arg(r.peaks.image_size.width)
                .arg(r.peaks.image_size.height)
                .arg(r.photo_size.width)
                .arg(r.photo_size.height);
  }
  if (r.texture_alignment.applied) {
    // Moved back: by minus the shift and the turn; y points down, so a positive turn is clockwise.
    const double back_deg = -r.texture_alignment.turn_deg;
    const QString turn = back_deg == 0.0 ? QString()
                         : back_deg > 0  ? tr(" and turned %1 degrees clockwise").arg(back_deg, 0, 'f', 3)
                                         : tr(" and turned %1 degrees counter-clockwise").arg(-back_deg, 0, 'f', 3);
    html += tr("<p>The texture photo was moved by (%1, %2) px%3 onto the laser photo: the camera moved "
               "between the shots (uncertain to %4 px).</p>")
                .arg(-r.texture_alignment.shift_px.x, 0, 'f', 2)
                .arg(-r.texture_alignment.shift_px.y, 0, 'f', 2)
                .arg(turn)
                .arg(r.texture_alignment.disagreement_px, 0, 'f', 2);
  }
  if (r.texture_alignment.LeftAsUncertain(options_.alignment)) {
    html += tr("<p>The texture photo seems shifted by (%1, %2) px against the laser photo, but the photos' "
               "halves disagree by %3 px: it was left as it is, and its texture may sit off the geometry.</p>")
                .arg(r.texture_alignment.shift_px.x, 0, 'f', 2)
                .arg(r.texture_alignment.shift_px.y, 0, 'f', 2)
                .arg(r.texture_alignment.disagreement_px, 0, 'f', 2);
  }
  if (r.labelling.loses_lines) {
    // Labelling step 9 dropped what it could not label with confidence: say why the mesh has
    // holes, above the timings, where it is seen.
    html += tr("<p><b>The photo loses lines</b> (%1 % of the gaps between lines span lost ones: a dim "
               "laser?): %2 segments whose line ids were uncertain were dropped. A brighter laser or a "
               "higher-resolution photo keeps more.</p>")
                .arg(100.0 * r.labelling.lost_line_share, 0, 'f', 0)
                .arg(r.labelling.consensus_dropped_segments.size());
  }
  if (r.peaks.Overexposed()) {
    html += tr("<p><b>The laser is overexposed</b> (%1 % of the line peaks are clipped): clipped lines "
               "lose their centres and, where they meet, their ids. A shorter exposure, a smaller "
               "aperture or a dimmer laser keeps them.</p>")
                .arg(100.0 * r.peaks.ClippedShare(), 0, 'f', 0);
  }
  html += tr("<p><b>Timings</b> (%1 ms)</p><table cellspacing=1>%2</table>").arg(total_ms, 0, 'f', 0).arg(timings);
  parameters_->SetResultSummary(html);
}

bool MainWindow::ExportMesh(const QString& path) {
  if (turntable_mesh_) {  // the turntable panel's mesh is what the viewport shows
    try {
      WriteMesh(*turntable_mesh_, QStringToPath(path));
    } catch (const std::exception& e) {
      ShowError(tr("Export failed"), QString::fromStdString(e.what()));
      return false;
    }
    settings_.set_last_folder(QStringLiteral("export"), QFileInfo(path).absolutePath());
    status_label_->setText(tr("Exported %1 triangles of the turntable scan to %2")
                               .arg(turntable_mesh_->NumFaces())
                               .arg(QDir::toNativeSeparators(path)));
    return true;
  }
  if (!result_ || result_->mesh.NumVertices() == 0) {
    ShowError(tr("Nothing to export"), tr("Reconstruct a photo pair first."));
    return false;
  }
  try {
    Mesh mesh = result_->mesh;
    if (mesh.texture_bgr.empty() && mesh.HasTexcoords()) mesh.texture_bgr = texture_bgr_;
    WriteMesh(mesh, QStringToPath(path));
  } catch (const std::exception& e) {
    ShowError(tr("Export failed"), QString::fromStdString(e.what()));
    return false;
  }
  settings_.set_last_folder(QStringLiteral("export"), QFileInfo(path).absolutePath());
  status_label_->setText(tr("Exported %1 triangles to %2")
                             .arg(result_->mesh.NumFaces())
                             .arg(QDir::toNativeSeparators(path)));
  return true;
}

void MainWindow::ShowCalibrationWizard() {
  if (wizard_) {  // one wizard at a time
    wizard_->raise();
    wizard_->activateWindow();
    return;
  }
  auto* wizard = new CalibrationWizard(this);
  wizard_ = wizard;
  wizard->setAttribute(Qt::WA_DeleteOnClose);
  connect(wizard, &CalibrationWizard::rigSaved, this, [this](const QString& path, bool make_current) {
    if (make_current) OpenRig(path);
  });
  wizard->open();
}

void MainWindow::ShowError(const QString& title, const QString& message) {
  last_error_ = message;
  status_label_->setText(title + QStringLiteral(": ") + message);
  if (closing_) return;
  // Window-modal and non-blocking (open, not exec): the event loop, and a running job's
  // progress, go on while the message is shown.
  if (error_box_) error_box_->close();
  auto* box = new QMessageBox(QMessageBox::Warning, title, title, QMessageBox::Ok, this);
  box->setObjectName(QStringLiteral("errorBox"));
  box->setInformativeText(message);
  box->setAttribute(Qt::WA_DeleteOnClose);
  error_box_ = box;
  box->open();
}

void MainWindow::ShowTurntableMesh(std::shared_ptr<const Mesh> mesh, bool is_cloud) {
  if (closing_ || !mesh) return;
  // The cloud comes first (a new scan: fit the view to it, as points); the mesh replaces it
  // in the user's render mode and keeps the view the user may have turned meanwhile.
  turntable_mesh_ = is_cloud ? nullptr : mesh;
  const RenderMode mode = is_cloud ? RenderMode::kPoints : CheckedRenderMode();
  if (viewport_->render_mode() != mode) viewport_->SetRenderMode(mode);
  viewport_->SetMesh(*mesh, cv::Mat(), /*reset_view=*/is_cloud);
  tabs_->setCurrentIndex(k3DTab);
  if (is_cloud) status_label_->setText(tr("Turntable: merged cloud of %1 points, meshing...").arg(mesh->NumVertices()));
  UpdateActions();
}

RenderMode MainWindow::CheckedRenderMode() const {
  for (int i = 0; i < 4; ++i) {
    if (mode_actions_[i]->isChecked()) return static_cast<RenderMode>(i);
  }
  return RenderMode::kTextured;
}

void MainWindow::closeEvent(QCloseEvent* event) {
  // Cancel the worker and wait for it (the library stops within a fraction of a second), so the
  // process never exits with a thread still running on our images.
  closing_ = true;
  pending_.reset();
  rerun_timer_->stop();
  if (IsBusy()) {
    job_->Cancel();
    job_->WaitForFinished();
  }
  turntable_panel_->CancelAndWait();
  SaveSettings();
  event->accept();
}

}  // namespace lasersnap::gui
