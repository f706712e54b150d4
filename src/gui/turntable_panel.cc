#include "turntable_panel.h"

#include <QCheckBox>
#include <QComboBox>
#include <QCoreApplication>
#include <QDateTime>
#include <QDir>
#include <QDoubleSpinBox>
#include <QFileDialog>
#include <QFileInfo>
#include <QFormLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QLabel>
#include <QLineEdit>
#include <QProgressBar>
#include <QPushButton>
#include <QSettings>
#include <QSpinBox>
#include <QTabWidget>
#include <QVBoxLayout>
#include <algorithm>
#include <exception>

#include "gui_settings.h"
#include "image_convert.h"
#include "lasersnap/core/error.h"
#include "lasersnap/io/rig_file.h"
#include "lasersnap/turntable/scan.h"
#include "svg_icon.h"

namespace lasersnap::gui {
namespace {

QIcon Icon(const char* name) {
  return SvgIcon(QStringLiteral(":/icons/%1.svg").arg(QLatin1String(name)));
}

int CountFrames(const QString& dir) {
  if (dir.isEmpty() || !QFileInfo(dir).isDir()) return 0;
  try {
    return static_cast<int>(turntable::ListFrameFiles(QStringToPath(dir), "frames").size());
  } catch (const std::exception&) {
    return 0;
  }
}

bool RigHasTurntable(const QString& path) {
  try {
    return ReadRigFile(QStringToPath(path)).turntable.has_value();
  } catch (const std::exception&) {
    return false;
  }
}

// A line edit with a browse button, in one row.
QHBoxLayout* BrowseRow(QLineEdit* edit, QPushButton** button, QWidget* parent) {
  auto* row = new QHBoxLayout;
  row->setSpacing(4);
  *button = new QPushButton(Icon("folder"), QString(), parent);
  (*button)->setFixedWidth(32);
  row->addWidget(edit, 1);
  row->addWidget(*button);
  return row;
}

// The options the studio remembers live next to GuiSettings' keys, in the same store
// (GuiSettings keeps the last folders).
const char kOrganization[] = "LaserSnap";
const char kApplication[] = "lasersnap-studio";

}  // namespace

TurntableFolder DetectTurntableFolder(const QString& folder) {
  TurntableFolder f;
  const QDir dir(folder);
  if (folder.isEmpty() || !dir.exists()) return f;
  // A hardware scan (DIR/frames/laser<i>/), or its frames/ folder, or a plain frames folder.
  QString frames_root, scan_root;
  if (dir.exists(QStringLiteral("frames/laser0")) || dir.exists(QStringLiteral("frames/laser1"))) {
    frames_root = dir.filePath(QStringLiteral("frames"));
    scan_root = dir.absolutePath();
  } else if (dir.exists(QStringLiteral("laser0")) || dir.exists(QStringLiteral("laser1"))) {
    frames_root = dir.absolutePath();
    scan_root = QFileInfo(dir.absolutePath()).absolutePath();
  }
  QStringList rig_dirs;
  if (!frames_root.isEmpty()) {
    f.per_laser_folders = true;
    const QDir root(frames_root);
    for (int i = 0; i < 2; ++i) {
      const QString d = root.filePath(QStringLiteral("laser%1").arg(i));
      if (CountFrames(d) > 0) f.laser_dirs[i] = d;
    }
    const QString c = root.filePath(QStringLiteral("color"));
    f.num_frames = CountFrames(!f.laser_dirs[0].isEmpty() ? f.laser_dirs[0] : f.laser_dirs[1]);
    if (CountFrames(c) == f.num_frames && f.num_frames > 0) f.color_dir = c;
    rig_dirs << scan_root << frames_root;
  } else {
    f.laser_dirs[0] = dir.absolutePath();
    f.num_frames = CountFrames(f.laser_dirs[0]);
    const QString parent = QFileInfo(dir.absolutePath()).absolutePath();
    for (const QString& c :
         {dir.filePath(QStringLiteral("color")), QDir(parent).filePath(QStringLiteral("color"))}) {
      if (QFileInfo(c).absoluteFilePath() != dir.absolutePath() && CountFrames(c) == f.num_frames &&
          f.num_frames > 0) {
        f.color_dir = QFileInfo(c).absoluteFilePath();
        break;
      }
    }
    rig_dirs << dir.absolutePath() << parent << QFileInfo(parent).absolutePath();
  }
  // The rig: rig.yml next to the frames (or up to two levels up), then any *rig*.yml there,
  // then a turntable rig in calibration/.
  for (const QString& d : rig_dirs) {
    const QString p = QDir(d).filePath(QStringLiteral("rig.yml"));
    if (QFileInfo::exists(p)) {
      f.rig_path = p;
      return f;
    }
  }
  for (const QString& d : rig_dirs) {
    const QFileInfoList rigs = QDir(d).entryInfoList(
        {QStringLiteral("*rig*.yml"), QStringLiteral("*rig*.yaml")}, QDir::Files, QDir::Name);
    if (!rigs.isEmpty()) {
      f.rig_path = rigs.first().absoluteFilePath();
      return f;
    }
  }
  const QString app_dir = QCoreApplication::applicationDirPath();
  for (const QString& d : {QDir::current().filePath(QStringLiteral("calibration")),
                           QDir(app_dir).filePath(QStringLiteral("calibration")),
                           QDir(app_dir).filePath(QStringLiteral("../calibration"))}) {
    for (const QFileInfo& r : QDir(d).entryInfoList(
             {QStringLiteral("*.yml"), QStringLiteral("*.yaml")}, QDir::Files, QDir::Name)) {
      if (RigHasTurntable(r.absoluteFilePath())) {
        f.rig_path = r.absoluteFilePath();
        return f;
      }
    }
  }
  return f;
}

// ------------------------------------------------------------------------- construction

TurntablePanel::TurntablePanel(QWidget* parent) : QWidget(parent) {
  job_ = new TurntableJob(this);
  connect(job_, &TurntableJob::progressChanged, this, &TurntablePanel::OnProgress);
  connect(job_, &TurntableJob::cloudReady, this, [this](int, std::shared_ptr<const Mesh> cloud) {
    summary_->setText(tr("Merged cloud: <b>%1</b> points. Meshing...").arg(cloud->NumVertices()));
    emit cloudReady(cloud);
  });
  connect(job_, &TurntableJob::finished, this, &TurntablePanel::OnFinished);

  auto* layout = new QVBoxLayout(this);
  source_tabs_ = new QTabWidget(this);
  source_tabs_->setObjectName(QStringLiteral("turntableSource"));
  source_tabs_->addTab(BuildFramesTab(), Icon("folder"), tr("From Frames"));
  source_tabs_->addTab(BuildHardwareTab(), Icon("rig"), tr("Scan with Hardware"));
  layout->addWidget(source_tabs_);
  layout->addWidget(BuildOptions());

  auto* run_row = new QHBoxLayout;
  run_ = new QPushButton(Icon("reconstruct"), tr("Process Frames"), this);
  run_->setObjectName(QStringLiteral("turntableRun"));
  run_->setDefault(true);
  cancel_ = new QPushButton(Icon("cancel"), tr("Cancel"), this);
  cancel_->setObjectName(QStringLiteral("turntableCancel"));
  run_row->addWidget(run_, 1);
  run_row->addWidget(cancel_);
  layout->addLayout(run_row);
  progress_ = new QProgressBar(this);
  progress_->setObjectName(QStringLiteral("turntableProgress"));
  progress_->setRange(0, 1000);
  progress_->setValue(0);
  progress_->setTextVisible(true);
  progress_->setFormat(tr("Idle"));
  layout->addWidget(progress_);
  summary_ =
      new QLabel(tr("Choose a folder of turntable frames, or scan with the hardware."), this);
  summary_->setObjectName(QStringLiteral("turntableSummary"));
  summary_->setWordWrap(true);
  summary_->setTextFormat(Qt::RichText);
  summary_->setAlignment(Qt::AlignTop | Qt::AlignLeft);
  layout->addWidget(summary_);
  layout->addStretch(1);

  connect(source_tabs_, &QTabWidget::currentChanged, this, [this]() { UpdateState(); });
  connect(run_, &QPushButton::clicked, this, [this]() {
    if (source_tabs_->currentIndex() == kHardwareTab) {
      StartHardwareScan();
    } else {
      StartProcessing();
    }
  });
  connect(cancel_, &QPushButton::clicked, this, &TurntablePanel::Cancel);

  LoadSettings();
  UpdateState();
}

TurntablePanel::~TurntablePanel() { CancelAndWait(); }

QWidget* TurntablePanel::BuildFramesTab() {
  auto* page = new QWidget(this);
  auto* form = new QFormLayout(page);
  form->setFieldGrowthPolicy(QFormLayout::AllNonFixedFieldsGrow);
  QPushButton* browse = nullptr;
  frames_edit_ = new QLineEdit(page);
  frames_edit_->setObjectName(QStringLiteral("turntableFrames"));
  frames_edit_->setPlaceholderText(tr("folder of laser frames, or a scan folder"));
  frames_edit_->setToolTip(
      tr("Laser frames in file-name order (frame k taken after k table steps), "
         "or a folder written by a hardware scan (frames/laser0, frames/color, rig.yml)"));
  form->addRow(tr("Frames"), BrowseRow(frames_edit_, &browse, page));
  connect(browse, &QPushButton::clicked, this, [this]() {
    GuiSettings settings;
    const QString start = frames_edit_->text().isEmpty()
                              ? settings.last_folder(QStringLiteral("turntable"))
                              : frames_edit_->text();
    const QString dir =
        QFileDialog::getExistingDirectory(this, tr("Folder of Turntable Frames"), start);
    if (!dir.isEmpty()) SetFramesFolder(dir);
  });
  connect(frames_edit_, &QLineEdit::editingFinished, this, [this]() {
    if (!loading_ && frames_edit_->isModified()) {
      frames_edit_->setModified(false);
      SetFramesFolder(frames_edit_->text().trimmed());
    }
  });

  color_edit_ = new QLineEdit(page);
  color_edit_->setObjectName(QStringLiteral("turntableColor"));
  color_edit_->setPlaceholderText(tr("none: points without colour"));
  color_edit_->setToolTip(tr("Laser-off frames, one per laser frame, for vertex colours"));
  form->addRow(tr("Colour"), BrowseRow(color_edit_, &browse, page));
  connect(browse, &QPushButton::clicked, this, [this]() {
    const QString dir = QFileDialog::getExistingDirectory(this, tr("Folder of Laser-Off Frames"),
                                                          frames_edit_->text());
    if (!dir.isEmpty()) SetColorFolder(dir);
  });

  rig_edit_ = new QLineEdit(page);
  rig_edit_->setObjectName(QStringLiteral("turntableRig"));
  rig_edit_->setPlaceholderText(tr("rig.yml with laser plane(s) and turntable axis"));
  rig_edit_->setToolTip(
      tr("From 'lasersnap calibrate-turntable' or 'lasersnap import-fabscan'; "
         "found next to the frames or in calibration/"));
  form->addRow(tr("Rig"), BrowseRow(rig_edit_, &browse, page));
  connect(browse, &QPushButton::clicked, this, [this]() {
    GuiSettings settings;
    const QString path = QFileDialog::getOpenFileName(
        this, tr("Turntable Rig File"),
        rig_edit_->text().isEmpty() ? settings.last_folder(QStringLiteral("rig"))
                                    : rig_edit_->text(),
        tr("Rig files (*.yml *.yaml)"));
    if (!path.isEmpty()) SetRigPath(path);
  });

  found_label_ = new QLabel(page);
  found_label_->setObjectName(QStringLiteral("turntableFound"));
  found_label_->setWordWrap(true);
  found_label_->setTextFormat(Qt::RichText);
  form->addRow(found_label_);
  auto* hint = new QLabel(tr("Frame k was taken after k table steps (the rig's step_deg). A folder "
                             "written by Scan with Hardware (frames/laser0, frames/color, rig.yml) "
                             "opens as a whole."),
                          page);
  hint->setWordWrap(true);
  hint->setStyleSheet(QStringLiteral("color: #6a6a6a;"));
  form->addRow(hint);
  return page;
}

QWidget* TurntablePanel::BuildHardwareTab() {
  auto* page = new QWidget(this);
  auto* form = new QFormLayout(page);
  form->setFieldGrowthPolicy(QFormLayout::AllNonFixedFieldsGrow);
  board_ = new QComboBox(page);
  board_->setObjectName(QStringLiteral("turntableBoard"));
  board_->addItem(tr("LaserSnap firmware (Arduino)"), QStringLiteral("lasersnap"));
  board_->addItem(tr("BQ Ciclop (horus-fw)"), QStringLiteral("horus"));
  board_->addItem(tr("FabScanPi"), QStringLiteral("fabscan"));
  form->addRow(tr("Board"), board_);
  port_ = new QLineEdit(QStringLiteral("sim"), page);
  port_->setObjectName(QStringLiteral("turntablePort"));
  port_->setToolTip(
      tr("Serial port of the board (/dev/ttyUSB0, /dev/ttyACM0), or 'sim' for a "
         "simulated board on a pseudo-terminal"));
  form->addRow(tr("Port"), port_);
  camera_ = new QComboBox(page);
  camera_->setObjectName(QStringLiteral("turntableCamera"));
  camera_->addItem(tr("Simulated (virtual turntable)"), QStringLiteral("sim"));
  camera_->addItem(tr("Webcam (V4L2)"), QStringLiteral("webcam"));
  camera_->addItem(tr("gphoto2 camera (USB)"), QStringLiteral("gphoto2"));
  camera_device_ = new QLineEdit(page);
  camera_device_->setObjectName(QStringLiteral("turntableCameraDevice"));
  camera_device_->setPlaceholderText(tr("device"));
  camera_device_->setToolTip(
      tr("Webcam device (/dev/video0) or gphoto2 port; empty: the first found"));
  auto* camera_row = new QHBoxLayout;
  camera_row->addWidget(camera_, 2);
  camera_row->addWidget(camera_device_, 1);
  form->addRow(tr("Camera"), camera_row);
  image_size_ = new QComboBox(page);
  image_size_->setObjectName(QStringLiteral("turntableImageSize"));
  for (const QSize& s : {QSize(320, 240), QSize(640, 480), QSize(960, 720), QSize(1280, 960)}) {
    image_size_->addItem(QStringLiteral("%1 x %2").arg(s.width()).arg(s.height()), s);
  }
  image_size_->setCurrentIndex(1);
  image_size_->setToolTip(tr("Frame size of the simulated camera or the webcam"));
  frames_per_turn_ = new QSpinBox(page);
  frames_per_turn_->setObjectName(QStringLiteral("turntableFramesPerTurn"));
  frames_per_turn_->setRange(4, 2000);
  frames_per_turn_->setValue(120);
  frames_per_turn_->setToolTip(tr("Frames per table turn: step = 360 / frames degrees"));
  auto* size_row = new QHBoxLayout;
  size_row->addWidget(image_size_, 1);
  size_row->addWidget(new QLabel(tr("Frames"), page));
  size_row->addWidget(frames_per_turn_);
  form->addRow(tr("Size"), size_row);
  hw_lasers_ = new QComboBox(page);
  hw_lasers_->setObjectName(QStringLiteral("turntableHwLasers"));
  hw_lasers_->addItem(tr("Laser 0"), static_cast<int>(TurntableLasers::kLaser0));
  hw_lasers_->addItem(tr("Laser 1"), static_cast<int>(TurntableLasers::kLaser1));
  hw_lasers_->addItem(tr("Both, one after the other"), static_cast<int>(TurntableLasers::kBoth));
  hw_color_ = new QCheckBox(tr("Colour frames"), page);
  hw_color_->setObjectName(QStringLiteral("turntableHwColor"));
  hw_color_->setChecked(true);
  hw_color_->setToolTip(tr("A laser-off frame at every step, for vertex colours"));
  auto* lasers_row = new QHBoxLayout;
  lasers_row->addWidget(hw_lasers_, 1);
  lasers_row->addWidget(hw_color_);
  form->addRow(tr("Lasers"), lasers_row);
  hw_rig_edit_ = new QLineEdit(page);
  hw_rig_edit_->setObjectName(QStringLiteral("turntableHwRig"));
  hw_rig_edit_->setPlaceholderText(tr("simulated camera: its own rig"));
  hw_rig_edit_->setToolTip(
      tr("The scanner's rig (laser planes, axis) from calibrate-turntable; "
         "required with a real camera"));
  QPushButton* browse = nullptr;
  form->addRow(tr("Rig"), BrowseRow(hw_rig_edit_, &browse, page));
  connect(browse, &QPushButton::clicked, this, [this]() {
    GuiSettings settings;
    const QString path = QFileDialog::getOpenFileName(this, tr("Scanner Rig File"),
                                                      settings.last_folder(QStringLiteral("rig")),
                                                      tr("Rig files (*.yml *.yaml)"));
    if (!path.isEmpty()) hw_rig_edit_->setText(path);
  });
  hw_output_ = new QLineEdit(page);
  hw_output_->setObjectName(QStringLiteral("turntableHwOutput"));
  hw_output_->setToolTip(tr("Each scan goes to a new scan_<date>_<time> folder in here"));
  form->addRow(tr("Save in"), BrowseRow(hw_output_, &browse, page));
  connect(browse, &QPushButton::clicked, this, [this]() {
    const QString dir =
        QFileDialog::getExistingDirectory(this, tr("Save Scans In"), hw_output_->text());
    if (!dir.isEmpty()) hw_output_->setText(dir);
  });
  connect(camera_, qOverload<int>(&QComboBox::currentIndexChanged), this,
          [this]() { UpdateState(); });
  return page;
}

QWidget* TurntablePanel::BuildOptions() {
  auto* box = new QGroupBox(tr("Processing"), this);
  auto* form = new QFormLayout(box);
  form->setFieldGrowthPolicy(QFormLayout::AllNonFixedFieldsGrow);
  lasers_ = new QComboBox(box);
  lasers_->setObjectName(QStringLiteral("turntableLasers"));
  split_column_ = new QSpinBox(box);
  split_column_->setObjectName(QStringLiteral("turntableSplit"));
  split_column_->setRange(1, 20000);
  split_column_->setValue(320);
  split_column_->setPrefix(tr("split u = "));
  split_column_->setToolTip(
      tr("Frames that show both lines: laser 0 right of this column, laser 1 left"));
  auto* lasers_row = new QHBoxLayout;
  lasers_row->addWidget(lasers_, 1);
  lasers_row->addWidget(split_column_);
  form->addRow(tr("Laser"), lasers_row);
  surface_ = new QComboBox(box);
  surface_->setObjectName(QStringLiteral("turntableSurface"));
  surface_->addItem(tr("Alpha wrap (watertight)"), QStringLiteral("alpha-wrap"));
  surface_->addItem(tr("Poisson"), QStringLiteral("poisson"));
  surface_->setToolTip(
      tr("CGAL surface: alpha wrapping is watertight by construction and "
         "measured closer and faster; Poisson is smoother"));
  flat_base_ = new QCheckBox(tr("Flat base"), box);
  flat_base_->setObjectName(QStringLiteral("turntableFlatBase"));
  flat_base_->setToolTip(
      tr("Close the bottom with a flat base on the table plane so the print stands"));
  auto* surface_row = new QHBoxLayout;
  surface_row->addWidget(surface_, 1);
  surface_row->addWidget(flat_base_);
  form->addRow(tr("Surface"), surface_row);
  threshold_ = new QSpinBox(box);
  threshold_->setObjectName(QStringLiteral("turntableThreshold"));
  threshold_->setRange(1, 254);
  threshold_->setValue(30);
  threshold_->setSuffix(tr(" / 255"));
  threshold_->setToolTip(tr("Smoothed laser level a line centre must reach (FabScanPi: 30)"));
  stride_ = new QSpinBox(box);
  stride_->setObjectName(QStringLiteral("turntableStride"));
  stride_->setRange(1, 100);
  stride_->setPrefix(tr("every "));
  stride_->setToolTip(tr("Use every n-th frame (a quick preview of a long scan)"));
  auto* threshold_row = new QHBoxLayout;
  threshold_row->addWidget(threshold_, 1);
  threshold_row->addWidget(stride_, 1);
  form->addRow(tr("Threshold"), threshold_row);
  roi_ = new QCheckBox(tr("Cylinder"), box);
  roi_->setObjectName(QStringLiteral("turntableRoi"));
  roi_->setChecked(true);
  roi_->setToolTip(tr("Keep points inside a cylinder about the axis, above the table"));
  roi_radius_ = new QDoubleSpinBox(box);
  roi_radius_->setObjectName(QStringLiteral("turntableRoiRadius"));
  roi_radius_->setRange(1.0, 2000.0);
  roi_radius_->setDecimals(0);
  roi_radius_->setValue(80.0);
  roi_radius_->setPrefix(tr("r "));
  roi_radius_->setSuffix(tr(" mm"));
  roi_radius_->setToolTip(tr("Radius about the turntable axis"));
  roi_min_height_ = new QDoubleSpinBox(box);
  roi_min_height_->setObjectName(QStringLiteral("turntableRoiMinHeight"));
  roi_min_height_->setRange(-100.0, 1000.0);
  roi_min_height_->setDecimals(1);
  roi_min_height_->setValue(2.0);
  roi_min_height_->setPrefix(tr("h > "));
  roi_min_height_->setSuffix(tr(" mm"));
  roi_min_height_->setToolTip(
      tr("Height above the table below which points are dropped (the table itself)"));
  auto* roi_row = new QHBoxLayout;
  roi_row->addWidget(roi_);
  roi_row->addWidget(roi_radius_, 1);
  roi_row->addWidget(roi_min_height_, 1);
  form->addRow(tr("Region"), roi_row);
  undistort_ = new QCheckBox(tr("Undistort line pixels"), box);
  undistort_->setObjectName(QStringLiteral("turntableUndistort"));
  undistort_->setChecked(true);
  undistort_->setToolTip(tr("Off to process like FabScanPi's own pipeline"));
  form->addRow(QString(), undistort_);
  connect(lasers_, qOverload<int>(&QComboBox::currentIndexChanged), this,
          [this]() { UpdateState(); });
  connect(roi_, &QCheckBox::toggled, this, [this]() { UpdateState(); });
  UpdateLaserChoices();
  return box;
}

// ------------------------------------------------------------------------- settings

void TurntablePanel::LoadSettings() {
  loading_ = true;
  QSettings s{QString::fromLatin1(kOrganization), QString::fromLatin1(kApplication)};
  s.beginGroup(QStringLiteral("turntable"));
  surface_->setCurrentIndex(
      std::max(0, surface_->findData(s.value(QStringLiteral("surface"), "alpha-wrap"))));
  flat_base_->setChecked(s.value(QStringLiteral("flat_base"), false).toBool());
  threshold_->setValue(s.value(QStringLiteral("threshold"), 30).toInt());
  stride_->setValue(s.value(QStringLiteral("stride"), 1).toInt());
  roi_->setChecked(s.value(QStringLiteral("roi"), true).toBool());
  roi_radius_->setValue(s.value(QStringLiteral("roi_radius_mm"), 80.0).toDouble());
  roi_min_height_->setValue(s.value(QStringLiteral("roi_min_height_mm"), 2.0).toDouble());
  undistort_->setChecked(s.value(QStringLiteral("undistort"), true).toBool());
  board_->setCurrentIndex(
      std::max(0, board_->findData(s.value(QStringLiteral("board"), "lasersnap"))));
  port_->setText(s.value(QStringLiteral("port"), QStringLiteral("sim")).toString());
  camera_->setCurrentIndex(
      std::max(0, camera_->findData(s.value(QStringLiteral("camera"), "sim"))));
  camera_device_->setText(s.value(QStringLiteral("camera_device")).toString());
  frames_per_turn_->setValue(s.value(QStringLiteral("frames_per_turn"), 120).toInt());
  hw_lasers_->setCurrentIndex(std::clamp(s.value(QStringLiteral("hw_lasers"), 0).toInt(), 0, 2));
  hw_color_->setChecked(s.value(QStringLiteral("hw_color"), true).toBool());
  const int size_index =
      image_size_->findData(s.value(QStringLiteral("image_size"), QSize(640, 480)).toSize());
  if (size_index >= 0) image_size_->setCurrentIndex(size_index);
  hw_rig_edit_->setText(s.value(QStringLiteral("hw_rig")).toString());
  source_tabs_->setCurrentIndex(std::clamp(s.value(QStringLiteral("source_tab"), 0).toInt(), 0, 1));
  s.endGroup();
  GuiSettings settings;
  hw_output_->setText(settings.last_folder(QStringLiteral("turntable_scans")));
  const QString frames = s.value(QStringLiteral("turntable/frames")).toString();
  if (!frames.isEmpty() && QFileInfo(frames).isDir()) {
    const QString rig = s.value(QStringLiteral("turntable/rig")).toString();
    const QString color = s.value(QStringLiteral("turntable/color")).toString();
    const int lasers = s.value(QStringLiteral("turntable/lasers"), 0).toInt();
    SetFramesFolder(frames);
    if (!rig.isEmpty()) SetRigPath(rig);
    SetColorFolder(color);
    SetLasers(static_cast<TurntableLasers>(std::clamp(lasers, 0, 2)));
  }
  loading_ = false;
}

void TurntablePanel::SaveSettings() const {
  QSettings s{QString::fromLatin1(kOrganization), QString::fromLatin1(kApplication)};
  s.beginGroup(QStringLiteral("turntable"));
  s.setValue(QStringLiteral("frames"), frames_edit_->text());
  s.setValue(QStringLiteral("rig"), rig_edit_->text());
  s.setValue(QStringLiteral("color"), color_edit_->text());
  s.setValue(QStringLiteral("lasers"), lasers_->currentData().toInt());
  s.setValue(QStringLiteral("surface"), surface_->currentData());
  s.setValue(QStringLiteral("flat_base"), flat_base_->isChecked());
  s.setValue(QStringLiteral("threshold"), threshold_->value());
  s.setValue(QStringLiteral("stride"), stride_->value());
  s.setValue(QStringLiteral("roi"), roi_->isChecked());
  s.setValue(QStringLiteral("roi_radius_mm"), roi_radius_->value());
  s.setValue(QStringLiteral("roi_min_height_mm"), roi_min_height_->value());
  s.setValue(QStringLiteral("undistort"), undistort_->isChecked());
  s.setValue(QStringLiteral("board"), board_->currentData());
  s.setValue(QStringLiteral("port"), port_->text());
  s.setValue(QStringLiteral("camera"), camera_->currentData());
  s.setValue(QStringLiteral("camera_device"), camera_device_->text());
  s.setValue(QStringLiteral("frames_per_turn"), frames_per_turn_->value());
  s.setValue(QStringLiteral("hw_lasers"), hw_lasers_->currentIndex());
  s.setValue(QStringLiteral("hw_color"), hw_color_->isChecked());
  s.setValue(QStringLiteral("image_size"), image_size_->currentData());
  s.setValue(QStringLiteral("hw_rig"), hw_rig_edit_->text());
  s.setValue(QStringLiteral("source_tab"), source_tabs_->currentIndex());
  s.endGroup();
  GuiSettings settings;
  if (!frames_edit_->text().isEmpty()) {
    settings.set_last_folder(QStringLiteral("turntable"), frames_edit_->text());
  }
  if (!hw_output_->text().isEmpty()) {
    settings.set_last_folder(QStringLiteral("turntable_scans"), hw_output_->text());
  }
}

// ------------------------------------------------------------------------- inputs

bool TurntablePanel::SetFramesFolder(const QString& folder) {
  frames_edit_->setText(folder);
  folder_ = DetectTurntableFolder(folder);
  detected_for_ = folder;
  UpdateLaserChoices();
  if (folder_.num_frames == 0) {
    found_label_->setText(tr("<span style='color:#c02828'>No frames in this folder.</span>"));
    UpdateState();
    if (!loading_) {
      Fail(tr("No turntable frames"),
           tr("%1 holds no images (.png, .jpg, .tif, .bmp), nor a scan's frames/laser0 folder.")
               .arg(QDir::toNativeSeparators(folder)));
    }
    return false;
  }
  color_edit_->setText(folder_.color_dir);
  if (!folder_.rig_path.isEmpty()) rig_edit_->setText(folder_.rig_path);
  QString what = folder_.per_laser_folders
                     ? tr("Scan folder: <b>%1 frames</b> per laser (%2)")
                           .arg(folder_.num_frames)
                           .arg(!folder_.laser_dirs[0].isEmpty() && !folder_.laser_dirs[1].isEmpty()
                                    ? tr("laser0 + laser1")
                                : !folder_.laser_dirs[0].isEmpty() ? tr("laser0")
                                                                   : tr("laser1"))
                     : tr("Found <b>%1 frames</b>").arg(folder_.num_frames);
  what += folder_.color_dir.isEmpty() ? tr(", no colour frames") : tr(", colour frames");
  what += folder_.rig_path.isEmpty() ? tr(", no rig found")
                                     : tr(", rig %1").arg(QFileInfo(folder_.rig_path).fileName());
  found_label_->setText(what);
  if (!loading_) SaveSettings();
  UpdateState();
  return true;
}

void TurntablePanel::SetRigPath(const QString& path) { rig_edit_->setText(path); }
void TurntablePanel::SetColorFolder(const QString& folder) { color_edit_->setText(folder); }

void TurntablePanel::SetLasers(TurntableLasers lasers) {
  const int i = lasers_->findData(static_cast<int>(lasers));
  if (i >= 0) lasers_->setCurrentIndex(i);
}
void TurntablePanel::SetSplitColumn(int u) { split_column_->setValue(u); }
void TurntablePanel::SetSurfaceMethod(turntable::SurfaceMethod method) {
  surface_->setCurrentIndex(method == turntable::SurfaceMethod::kPoisson ? 1 : 0);
}
void TurntablePanel::SetFlatBase(bool on) { flat_base_->setChecked(on); }
void TurntablePanel::SetThreshold(int level) { threshold_->setValue(level); }
void TurntablePanel::SetFrameStride(int stride) { stride_->setValue(stride); }

void TurntablePanel::SetHardware(const QString& board, const QString& port, const QString& camera) {
  const int b = board_->findData(board);
  if (b >= 0) board_->setCurrentIndex(b);
  port_->setText(port);
  const int c = camera_->findData(camera);
  if (c >= 0) camera_->setCurrentIndex(c);
}
void TurntablePanel::SetHardwareFrames(int frames_per_turn) {
  frames_per_turn_->setValue(frames_per_turn);
}
void TurntablePanel::SetHardwareLasers(TurntableLasers lasers) {
  hw_lasers_->setCurrentIndex(static_cast<int>(lasers));
}
void TurntablePanel::SetHardwareImageSize(const QSize& size) {
  int i = image_size_->findData(size);
  if (i < 0) {
    image_size_->addItem(QStringLiteral("%1 x %2").arg(size.width()).arg(size.height()), size);
    i = image_size_->count() - 1;
  }
  image_size_->setCurrentIndex(i);
}
void TurntablePanel::SetHardwareColorFrames(bool on) { hw_color_->setChecked(on); }
void TurntablePanel::SetHardwareOutputFolder(const QString& folder) { hw_output_->setText(folder); }

void TurntablePanel::UpdateLaserChoices() {
  const int previous = lasers_->currentIndex() >= 0 ? lasers_->currentData().toInt() : 0;
  lasers_->blockSignals(true);
  lasers_->clear();
  if (folder_.per_laser_folders) {
    if (!folder_.laser_dirs[0].isEmpty()) lasers_->addItem(tr("Laser 0 (laser0/)"), 0);
    if (!folder_.laser_dirs[1].isEmpty()) lasers_->addItem(tr("Laser 1 (laser1/)"), 1);
    if (!folder_.laser_dirs[0].isEmpty() && !folder_.laser_dirs[1].isEmpty()) {
      lasers_->addItem(tr("Both lasers, merged"), 2);
    }
  } else {
    lasers_->addItem(tr("Laser 0"), 0);
    lasers_->addItem(tr("Laser 1"), 1);
    lasers_->addItem(tr("Both lines in each frame"), 2);
  }
  const int i = lasers_->findData(previous);
  lasers_->setCurrentIndex(i >= 0 ? i : 0);
  lasers_->blockSignals(false);
}

void TurntablePanel::UpdateState() {
  const bool busy = job_->IsRunning();
  const bool hardware = source_tabs_->currentIndex() == kHardwareTab;
  run_->setText(hardware ? tr("Scan and Process") : tr("Process Frames"));
  run_->setEnabled(!busy && (hardware || folder_.num_frames > 0));
  cancel_->setEnabled(busy);
  source_tabs_->setEnabled(!busy);
  camera_device_->setEnabled(camera_->currentData().toString() != QLatin1String("sim"));
  // The options are fixed while a scan runs; the hardware tab says itself which lasers it
  // captures; the split column matters for two lines in one frame only.
  for (QWidget* w : std::initializer_list<QWidget*>{surface_, flat_base_, threshold_, stride_, roi_,
                                                    undistort_}) {
    w->setEnabled(!busy);
  }
  roi_radius_->setEnabled(!busy && roi_->isChecked());
  roi_min_height_->setEnabled(!busy && roi_->isChecked());
  lasers_->setEnabled(!busy && !hardware);
  split_column_->setVisible(!folder_.per_laser_folders);
  split_column_->setEnabled(!busy && !hardware && lasers_->currentData().toInt() == 2);
}

turntable::ScanOptions TurntablePanel::CurrentOptions() const {
  turntable::ScanOptions o;
  o.frame.line.threshold = threshold_->value();
  o.frame.roi.enabled = roi_->isChecked();
  o.frame.roi.radius_mm = roi_radius_->value();
  o.frame.roi.min_height_mm = roi_min_height_->value();
  o.frame.undistort = undistort_->isChecked();
  o.frame_stride = stride_->value();
  o.surface.method = surface_->currentIndex() == 1 ? turntable::SurfaceMethod::kPoisson
                                                   : turntable::SurfaceMethod::kAlphaWrap;
  o.surface.base.enabled = flat_base_->isChecked();
  return o;
}

// ------------------------------------------------------------------------- running

bool TurntablePanel::StartProcessing() {
  if (IsBusy()) return false;
  last_error_.clear();
  const QString frames = frames_edit_->text().trimmed();
  if (frames != detected_for_) {
    // Typed in without Enter: detect now (keeps what the folder implies, as on Enter).
    if (!SetFramesFolder(frames)) return false;
  }
  if (folder_.num_frames == 0) {
    Fail(tr("No turntable frames"),
         frames.isEmpty() ? tr("Choose the folder of laser frames first.")
                          : tr("%1 holds no frames.").arg(QDir::toNativeSeparators(frames)));
    return false;
  }
  TurntableJobRequest request;
  try {
    const QString rig_path = rig_edit_->text().trimmed();
    if (rig_path.isEmpty()) {
      ThrowUsage(
          "no rig file: choose the rig.yml of the scanner (laser planes and turntable axis; "
          "from 'lasersnap calibrate-turntable' or 'lasersnap import-fabscan')");
    }
    request.rig = ReadRigFile(QStringToPath(rig_path));
    if (!request.rig.turntable) {
      ThrowBadInput(QStringToPath(rig_path) +
                    ": rig has no 'turntable' section; run 'lasersnap "
                    "calibrate-turntable' or 'lasersnap import-fabscan' first");
    }
    if (request.rig.laser_planes.empty())
      ThrowBadInput(QStringToPath(rig_path) + ": rig has no laser_plane(s)");
    request.options = CurrentOptions();
    const int lasers = lasers_->currentData().toInt();
    if (folder_.per_laser_folders) {
      for (int l = 0; l < 2; ++l) {
        if ((lasers == l || lasers == 2) && !folder_.laser_dirs[l].isEmpty()) {
          TurntableFrameSet set;
          set.frames = turntable::ListFrameFiles(QStringToPath(folder_.laser_dirs[l]), "frames");
          set.lasers = {turntable::LaserView{l, 0, 0}};
          request.sets.push_back(std::move(set));
        }
      }
    } else {
      TurntableFrameSet set;
      set.frames = turntable::ListFrameFiles(QStringToPath(folder_.laser_dirs[0]), "frames");
      if (lasers == 2) {
        const int split = split_column_->value();
        set.lasers = {turntable::LaserView{0, split, 0}, turntable::LaserView{1, 0, split}};
      } else {
        set.lasers = {turntable::LaserView{lasers, 0, 0}};
      }
      request.sets.push_back(std::move(set));
    }
    const QString color = color_edit_->text().trimmed();
    if (!color.isEmpty())
      request.color_frames = turntable::ListFrameFiles(QStringToPath(color), "colour frames");
    for (const TurntableFrameSet& set : request.sets) {
      turntable::ScanOptions o = request.options;
      o.lasers = set.lasers;
      o.Check();
      for (const turntable::LaserView& view : set.lasers) {
        if (view.laser_index >= static_cast<int>(request.rig.laser_planes.size())) {
          ThrowUsage("laser " + std::to_string(view.laser_index) +
                     " is out of range: the rig has " +
                     std::to_string(request.rig.laser_planes.size()) + " laser plane(s)");
        }
      }
    }
  } catch (const std::exception& e) {
    Fail(tr("Cannot process the scan"), QString::fromStdString(e.what()));
    return false;
  }
  SaveSettings();
  mesh_.reset();
  job_->Start(std::move(request));
  progress_->setValue(0);
  progress_->setFormat(tr("Starting..."));
  summary_->setText(tr("Processing %1 frames...").arg(folder_.num_frames));
  UpdateState();
  emit busyChanged(true);
  return true;
}

bool TurntablePanel::StartHardwareScan() {
  if (IsBusy()) return false;
  last_error_.clear();
  TurntableJobRequest request;
  try {
    TurntableHardwareRequest h;
    h.board = board_->currentData().toString().toStdString();
    h.port = port_->text().trimmed().toStdString();
    h.camera = camera_->currentData().toString().toStdString();
    h.camera_device = camera_device_->text().trimmed().toStdString();
    const QSize size = image_size_->currentData().toSize();
    h.image_size = cv::Size(size.width(), size.height());
    h.frames_per_turn = frames_per_turn_->value();
    const int lasers = hw_lasers_->currentIndex();
    h.lasers = lasers == 2 ? std::vector<int>{0, 1} : std::vector<int>{lasers};
    h.color_frames = hw_color_->isChecked();
    h.sim_faults = sim_faults_;
    h.board_options.reply_timeout_ms = reply_timeout_ms_;
    if (h.port == "sim") h.board_options.speed_deg_s = 360.0;  // nothing to wait for
    if (h.port.empty())
      ThrowUsage("the board's serial port is empty: give /dev/ttyUSB0 (or similar), or 'sim'");
    const QString rig = hw_rig_edit_->text().trimmed();
    if (!rig.isEmpty()) h.rig = ReadRigFile(QStringToPath(rig));
    const QString out = hw_output_->text().trimmed();
    if (out.isEmpty()) ThrowUsage("choose the folder the scans are saved in");
    const QString name = QStringLiteral("scan_") + QDateTime::currentDateTime().toString(
                                                       QStringLiteral("yyyyMMdd_HHmmss_zzz"));
    h.output_dir = QStringToPath(QDir(out).filePath(name));
    request.hardware = h;
    request.options = CurrentOptions();
    request.options.Check();
  } catch (const std::exception& e) {
    Fail(tr("Cannot start the scan"), QString::fromStdString(e.what()));
    return false;
  }
  SaveSettings();
  mesh_.reset();
  job_->Start(std::move(request));
  progress_->setValue(0);
  progress_->setFormat(tr("Connecting..."));
  summary_->setText(tr("Scanning with %1 on %2...").arg(board_->currentText(), port_->text()));
  UpdateState();
  emit busyChanged(true);
  return true;
}

void TurntablePanel::Cancel() {
  if (!IsBusy()) return;
  job_->Cancel();
  progress_->setFormat(tr("Cancelling..."));
}

void TurntablePanel::CancelAndWait() {
  job_->Cancel();
  job_->WaitForFinished();
}

void TurntablePanel::OnProgress(double fraction, const QString& stage) {
  progress_->setValue(static_cast<int>(std::clamp(fraction, 0.0, 1.0) * 1000));
  progress_->setFormat(tr("%1  %p%").arg(stage));
}

void TurntablePanel::OnFinished(const TurntableOutcome& outcome) {
  last_outcome_ = outcome;
  UpdateState();
  emit busyChanged(false);
  if (!outcome.scan_dir.isEmpty() && outcome.frames_captured > 0) {
    // The captured scan becomes the frames folder (to re-process with other options).
    loading_ = true;
    SetFramesFolder(outcome.scan_dir);
    loading_ = false;
    SaveSettings();
  }
  if (outcome.cancelled) {
    progress_->setValue(0);
    progress_->setFormat(tr("Cancelled"));
    summary_->setText(tr("Cancelled after %1 ms.").arg(outcome.elapsed_ms, 0, 'f', 0));
  } else if (!outcome.mesh) {
    progress_->setValue(0);
    progress_->setFormat(tr("Failed"));
    summary_->setText(
        tr("<span style='color:#c02828'>%1</span>").arg(outcome.error.toHtmlEscaped()));
    Fail(outcome.scan_dir.isEmpty() ? tr("Turntable scan failed") : tr("Hardware scan failed"),
         outcome.error);
  } else {
    mesh_ = outcome.mesh;
    progress_->setValue(1000);
    progress_->setFormat(tr("Done in %1 s").arg(outcome.elapsed_ms / 1000.0, 0, 'f', 1));
    summary_->setText(SummaryHtml(outcome));
    const QString status =
        tr("Turntable: %1 frames, %2 points, mesh %3 vertices %4 triangles (%5)")
            .arg(outcome.frames_used)
            .arg(outcome.cloud ? outcome.cloud->NumVertices() : 0)
            .arg(mesh_->NumVertices())
            .arg(mesh_->NumFaces())
            .arg(outcome.topology.Watertight() ? tr("watertight") : tr("NOT watertight"));
    emit meshReady(mesh_, status);
  }
  emit jobFinished(outcome);
}

QString TurntablePanel::SummaryHtml(const TurntableOutcome& o) const {
  const auto& m = o.merge_stats;
  const auto& t = o.topology;
  double total_ms = 0;
  QStringList timings;
  for (const auto& [stage, ms] : o.stage_ms) {
    total_ms += ms;
    timings << tr("%1 %2").arg(QString::fromStdString(stage).toHtmlEscaped()).arg(ms, 0, 'f', 0);
  }
  QString html;
  if (o.frames_captured > 0) html += tr("Captured <b>%1</b> steps.<br>").arg(o.frames_captured);
  html += tr("<b>%1</b> frames &rarr; <b>%2</b> points &rarr; <b>%3</b> merged (%4 outliers "
             "removed)<br>")
              .arg(o.frames_used)
              .arg(o.num_points)
              .arg(o.cloud ? o.cloud->NumVertices() : 0)
              .arg(m.statistical_outliers + m.radius_outliers + m.plane_outliers);
  html += tr("Mesh: <b>%1</b> vertices, <b>%2</b> triangles<br>").arg(t.vertices).arg(t.faces);
  html += t.Watertight() ? tr("<span style='color:#1d7a2e'><b>Watertight</b></span> and manifold, "
                              "&chi; = %1%2<br>")
                               .arg(t.euler_characteristic)
                               .arg(t.euler_characteristic == 2 ? tr(" (one closed surface)")
                                                                : tr(" (handles: try more frames)"))
                         : tr("<span style='color:#c02828'><b>Open</b></span>: %1 boundary, %2 "
                              "non-manifold edges<br>")
                               .arg(t.boundary_edges)
                               .arg(t.non_manifold_edges);
  html += tr("<span style='color:#6a6a6a'>%1 ms: %2</span>")
              .arg(total_ms, 0, 'f', 0)
              .arg(timings.join(QStringLiteral(" &middot; ")));
  return html;
}

void TurntablePanel::Fail(const QString& title, const QString& message) {
  last_error_ = message;
  emit scanFailed(title, message);
}

}  // namespace lasersnap::gui
