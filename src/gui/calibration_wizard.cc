#include "calibration_wizard.h"

#include <QApplication>
#include <QButtonGroup>
#include <QCheckBox>
#include <QDir>
#include <QDoubleSpinBox>
#include <QFileDialog>
#include <QFileInfo>
#include <QFontDatabase>
#include <QFormLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QHeaderView>
#include <QLabel>
#include <QLineEdit>
#include <QMessageBox>
#include <QPlainTextEdit>
#include <QPushButton>
#include <QRadioButton>
#include <QSpinBox>
#include <QSplitter>
#include <QTableWidget>
#include <QVBoxLayout>
#include <QtConcurrent/QtConcurrentRun>

#include <algorithm>
#include <exception>

#include "gui_settings.h"
#include "image_convert.h"
#include "image_view.h"
#include "lasersnap/core/error.h"
#include "lasersnap/io/image_io.h"
#include "lasersnap/io/rig_file.h"
#include "svg_icon.h"

namespace lasersnap::gui {
namespace {

QTableWidgetItem* Cell(const QString& text, Qt::Alignment align = Qt::AlignRight | Qt::AlignVCenter) {
  auto* item = new QTableWidgetItem(text);
  item->setTextAlignment(static_cast<int>(align));
  item->setFlags(item->flags() & ~Qt::ItemIsEditable);
  return item;
}

QTableWidget* MakeTable(const QStringList& headers, QWidget* parent) {
  auto* table = new QTableWidget(0, headers.size(), parent);
  table->setHorizontalHeaderLabels(headers);
  table->verticalHeader()->setVisible(false);
  table->setSelectionBehavior(QAbstractItemView::SelectRows);
  table->setSelectionMode(QAbstractItemView::SingleSelection);
  table->setAlternatingRowColors(true);
  table->horizontalHeader()->setStretchLastSection(true);
  table->verticalHeader()->setDefaultSectionSize(table->fontMetrics().height() + 8);
  return table;
}

QDoubleSpinBox* MmBox(double min, double max, double value, QWidget* parent) {
  auto* box = new QDoubleSpinBox(parent);
  box->setRange(min, max);
  box->setDecimals(1);
  box->setValue(value);
  box->setSuffix(QStringLiteral(" mm"));
  return box;
}

}  // namespace

// ============================================================================ intro

IntroPage::IntroPage(CalibrationWizard* wizard) : QWizardPage(wizard), wizard_(wizard) {
  setObjectName(QStringLiteral("introPage"));
  setTitle(tr("Calibrate the raster rig"));
  setSubTitle(tr("LaserSnap needs the camera's intrinsics and the elevation angle of every laser "
                 "plane (paper, section 3.2). Choose how to get them."));
  auto* layout = new QVBoxLayout(this);
  checkerboard_ = new QRadioButton(tr("Calibrate the camera from checkerboard photos, then measure "
                                      "the angles on a wall photo (most accurate)"), this);
  checkerboard_->setObjectName(QStringLiteral("pathCheckerboard"));
  camera_file_ = new QRadioButton(tr("Use an existing camera file, then measure the angles on a "
                                     "wall photo"), this);
  camera_file_->setObjectName(QStringLiteral("pathCameraFile"));
  ruler_ = new QRadioButton(tr("Ruler path: no camera calibration; click two ticks of a ruler "
                               "taped to the wall in the wall photo"), this);
  ruler_->setObjectName(QStringLiteral("pathRuler"));
  checkerboard_->setChecked(true);
  auto* group = new QButtonGroup(this);
  group->addButton(checkerboard_);
  group->addButton(camera_file_);
  group->addButton(ruler_);
  layout->addWidget(checkerboard_);
  layout->addSpacing(4);
  layout->addWidget(camera_file_);
  auto* file_row = new QHBoxLayout;
  file_row->setContentsMargins(24, 0, 0, 0);
  camera_path_ = new QLineEdit(this);
  camera_path_->setObjectName(QStringLiteral("cameraPath"));
  camera_path_->setPlaceholderText(tr("camera.yml written by lasersnap calibrate-camera"));
  browse_ = new QPushButton(SvgIcon(QStringLiteral(":/icons/folder.svg")), tr("Browse..."), this);
  file_row->addWidget(camera_path_, 1);
  file_row->addWidget(browse_);
  layout->addLayout(file_row);
  layout->addSpacing(4);
  layout->addWidget(ruler_);
  layout->addSpacing(16);
  auto* help = new QLabel(
      tr("<p><b>What you need</b></p><ul>"
         "<li>Checkerboard path: 10-20 photos of a printed checkerboard held at different angles "
         "and places, covering the whole image.</li>"
         "<li>Wall photo: the laser on, the camera square to a flat wall at a measured distance; "
         "every line must cross the image.</li>"
         "<li>Ruler path: a ruler taped vertically to the wall, visible in the wall photo.</li>"
         "<li>The baseline d (how far the generator sits below the lens) and its offset a "
         "behind the lens, in millimetres.</li></ul>"),
      this);
  help->setWordWrap(true);
  layout->addWidget(help);
  layout->addStretch(1);

  auto update = [this]() {
    camera_path_->setEnabled(camera_file_->isChecked());
    browse_->setEnabled(camera_file_->isChecked());
    emit completeChanged();
  };
  connect(group, qOverload<QAbstractButton*>(&QButtonGroup::buttonClicked), this, update);
  connect(camera_path_, &QLineEdit::textChanged, this, update);
  connect(browse_, &QPushButton::clicked, this, [this]() {
    const QString path = QFileDialog::getOpenFileName(this, tr("Camera File"), QString(),
                                                      tr("Camera files (*.yml *.yaml)"));
    if (!path.isEmpty()) camera_path_->setText(path);
  });
  update();
}

CalibrationPath IntroPage::path() const {
  if (camera_file_->isChecked()) return CalibrationPath::kCameraFile;
  if (ruler_->isChecked()) return CalibrationPath::kRuler;
  return CalibrationPath::kCheckerboard;
}

void IntroPage::SetPath(CalibrationPath path) {
  (path == CalibrationPath::kCameraFile ? camera_file_
   : path == CalibrationPath::kRuler    ? ruler_
                                        : checkerboard_)
      ->click();
}

void IntroPage::SetCameraFile(const QString& path) { camera_path_->setText(path); }

int IntroPage::nextId() const {
  return path() == CalibrationPath::kCheckerboard ? CalibrationWizard::kIntrinsicsPage
                                                  : CalibrationWizard::kWallPage;
}

bool IntroPage::isComplete() const {
  return path() != CalibrationPath::kCameraFile || !camera_path_->text().trimmed().isEmpty();
}

bool IntroPage::validatePage() {
  camera_rig_.reset();
  if (path() != CalibrationPath::kCameraFile) return true;
  try {
    camera_rig_ = ReadRigFile(QStringToPath(camera_path_->text().trimmed()));
  } catch (const std::exception& e) {
    wizard_->ShowProblem(tr("Cannot use the camera file"), QString::fromStdString(e.what()));
    return false;
  }
  return true;
}

// ============================================================================ intrinsics

IntrinsicsPage::IntrinsicsPage(CalibrationWizard* wizard) : QWizardPage(wizard), wizard_(wizard) {
  setObjectName(QStringLiteral("intrinsicsPage"));
  setTitle(tr("Camera intrinsics"));
  setSubTitle(tr("Add checkerboard photos. Detected corners are drawn on the selected photo; the "
                 "table gives each photo's reprojection error. Remove photos that fit badly."));
  auto* layout = new QVBoxLayout(this);
  auto* board_row = new QHBoxLayout;
  board_row->addWidget(new QLabel(tr("Inner corners:"), this));
  cols_ = new QSpinBox(this);
  cols_->setObjectName(QStringLiteral("boardCols"));
  cols_->setRange(2, 40);
  cols_->setValue(9);
  rows_ = new QSpinBox(this);
  rows_->setObjectName(QStringLiteral("boardRows"));
  rows_->setRange(2, 40);
  rows_->setValue(6);
  square_ = MmBox(1.0, 500.0, 25.0, this);
  square_->setObjectName(QStringLiteral("squareMm"));
  board_row->addWidget(cols_);
  board_row->addWidget(new QLabel(QStringLiteral("x"), this));
  board_row->addWidget(rows_);
  board_row->addSpacing(16);
  board_row->addWidget(new QLabel(tr("Square:"), this));
  board_row->addWidget(square_);
  board_row->addStretch(1);
  add_ = new QPushButton(SvgIcon(QStringLiteral(":/icons/open.svg")), tr("Add Photos..."), this);
  add_->setObjectName(QStringLiteral("addPhotos"));
  remove_ = new QPushButton(SvgIcon(QStringLiteral(":/icons/cancel.svg")), tr("Remove Photo"), this);
  remove_->setObjectName(QStringLiteral("removePhoto"));
  board_row->addWidget(add_);
  board_row->addWidget(remove_);
  layout->addLayout(board_row);

  auto* split = new QSplitter(Qt::Horizontal, this);
  auto* left = new QWidget(split);
  auto* ll = new QVBoxLayout(left);
  ll->setContentsMargins(0, 0, 0, 0);
  table_ = MakeTable({tr("Photo"), tr("Corners"), tr("RMS px"), tr("Max px"), tr("Status")}, left);
  table_->setObjectName(QStringLiteral("photoTable"));
  for (int c = 0; c < 4; ++c) table_->horizontalHeader()->setSectionResizeMode(c, QHeaderView::ResizeToContents);
  table_->horizontalHeader()->setSectionResizeMode(4, QHeaderView::Stretch);
  table_->setWordWrap(false);
  ll->addWidget(table_, 1);
  result_ = new QLabel(tr("No photos yet."), left);
  result_->setObjectName(QStringLiteral("intrinsicsResult"));
  result_->setWordWrap(true);
  result_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  ll->addWidget(result_);
  view_ = new ImageView(split);
  view_->setObjectName(QStringLiteral("boardView"));
  view_->SetPlaceholderText(tr("Select a photo to see its corners."));
  split->addWidget(left);
  split->addWidget(view_);
  split->setStretchFactor(0, 1);
  split->setStretchFactor(1, 1);
  split->setSizes({560, 600});
  layout->addWidget(split, 1);

  connect(add_, &QPushButton::clicked, this, [this]() {
    GuiSettings settings;
    const QStringList paths = QFileDialog::getOpenFileNames(
        this, tr("Checkerboard Photos"), settings.last_folder(QStringLiteral("calib")),
        tr("Images (*.png *.jpg *.jpeg *.tif *.tiff *.bmp)"));
    if (!paths.isEmpty()) {
      settings.set_last_folder(QStringLiteral("calib"), QFileInfo(paths[0]).absolutePath());
      AddPhotos(paths);
    }
  });
  connect(remove_, &QPushButton::clicked, this, [this]() { RemovePhoto(table_->currentRow()); });
  connect(table_, &QTableWidget::currentCellChanged, this,
          [this](int row, int, int, int) { SelectPhoto(row); });
  auto board_changed = [this]() {
    // A different board: every photo must be detected again (editingFinished also fires on a
    // mere focus change, so compare with the board the photos were detected with).
    const calib::BoardSpec now = board();
    if (photos_.empty() || busy_) return;
    if (now.cols == detected_board_.cols && now.rows == detected_board_.rows) {
      if (now.square_mm != detected_board_.square_mm) {
        detected_board_ = now;
        Recalibrate();
      }
      return;
    }
    QStringList paths;
    for (const Photo& p : photos_) paths << p.path;
    photos_.clear();
    calibration_.reset();
    UpdateTable();
    AddPhotos(paths);
  };
  connect(cols_, &QSpinBox::editingFinished, this, board_changed);
  connect(rows_, &QSpinBox::editingFinished, this, board_changed);
  connect(square_, &QDoubleSpinBox::editingFinished, this, board_changed);

  connect(&detect_watcher_, &QFutureWatcher<std::vector<Photo>>::finished, this, [this]() {
    for (Photo& p : detect_watcher_.result()) photos_.push_back(std::move(p));
    SetBusy(false);
    UpdateTable();
    Recalibrate();
    if (selected_ < 0 && !photos_.empty()) table_->selectRow(0);
  });
  connect(&calib_watcher_, &QFutureWatcher<std::optional<calib::CameraCalibration>>::finished,
          this, [this]() {
            calibration_ = calib_watcher_.result();
            SetBusy(false);
            if (recalibrate_again_) {
              recalibrate_again_ = false;
              Recalibrate();
              return;
            }
            UpdateTable();
            SelectPhoto(table_->currentRow());
            emit completeChanged();
          });
}

void IntrinsicsPage::SetBoard(int cols, int rows, double square_mm) {
  cols_->setValue(cols);
  rows_->setValue(rows);
  square_->setValue(square_mm);
}

calib::BoardSpec IntrinsicsPage::board() const {
  calib::BoardSpec board;
  board.type = calib::BoardType::kCheckerboard;
  board.cols = cols_->value();
  board.rows = rows_->value();
  board.square_mm = square_->value();
  return board;
}

bool IntrinsicsPage::IsBusy() const { return busy_; }

void IntrinsicsPage::SetBusy(bool busy) {
  busy_ = busy;
  add_->setEnabled(!busy);
  remove_->setEnabled(!busy && !photos_.empty());
  cols_->setEnabled(!busy);
  rows_->setEnabled(!busy);
  if (busy) result_->setText(tr("Working..."));
  emit busyChanged(busy);
  emit completeChanged();
}

void IntrinsicsPage::AddPhotos(const QStringList& paths) {
  if (busy_ || paths.isEmpty()) return;
  SetBusy(true);
  const calib::BoardSpec spec = board();
  detected_board_ = spec;
  QStringList existing;
  for (const Photo& p : photos_) existing << p.path;
  detect_watcher_.setFuture(QtConcurrent::run([paths, spec, existing]() {
    std::vector<Photo> photos;
    for (const QString& path : paths) {
      if (existing.contains(path)) continue;
      Photo photo;
      photo.path = path;
      const std::string name = QFileInfo(path).fileName().toStdString();
      try {
        photo.image = ReadImageBgr(QStringToPath(path), "checkerboard photo");
        photo.detection = calib::DetectBoard(photo.image, spec, {}, name);
      } catch (const std::exception& e) {
        photo.detection.name = name;
        photo.detection.found = false;
        photo.detection.failure = e.what();
      }
      photos.push_back(std::move(photo));
    }
    return photos;
  }));
}

void IntrinsicsPage::RemovePhoto(int index) {
  if (busy_ || index < 0 || index >= num_photos()) return;
  photos_.erase(photos_.begin() + index);
  selected_ = -1;
  UpdateTable();
  Recalibrate();
  if (!photos_.empty()) table_->selectRow(std::min(index, num_photos() - 1));
}

void IntrinsicsPage::Recalibrate() {
  if (busy_) {
    recalibrate_again_ = true;
    return;
  }
  calibration_.reset();
  last_error_.clear();
  std::vector<calib::BoardDetection> detections;
  int found = 0;
  for (const Photo& p : photos_) {
    detections.push_back(p.detection);
    found += p.detection.found ? 1 : 0;
  }
  if (found < 3) {
    result_->setText(tr("The board was found in %1 photo(s); add at least 3 (10-20 give good "
                        "intrinsics).").arg(found));
    UpdateTable();
    emit completeChanged();
    return;
  }
  SetBusy(true);
  const calib::BoardSpec spec = board();
  calib_watcher_.setFuture(QtConcurrent::run(
      [this, detections, spec]() -> std::optional<calib::CameraCalibration> {
        try {
          return calib::CalibrateCameraFromDetections(detections, spec);
        } catch (const std::exception& e) {
          // Read by the GUI thread only after the watcher reports finished.
          last_error_ = QString::fromStdString(e.what());
          return std::nullopt;
        }
      }));
}

void IntrinsicsPage::UpdateTable() {
  const int current = table_->currentRow();
  table_->blockSignals(true);
  table_->setRowCount(num_photos());
  for (int i = 0; i < num_photos(); ++i) {
    const Photo& p = photos_[i];
    table_->setItem(i, 0, Cell(QFileInfo(p.path).fileName(), Qt::AlignLeft | Qt::AlignVCenter));
    table_->setItem(i, 1, Cell(p.detection.found ? QString::number(p.detection.corners_px.size())
                                                 : QStringLiteral("-")));
    QString rms = QStringLiteral("-"), max = QStringLiteral("-");
    QString status = p.detection.found ? tr("found") : tr("not found: %1").arg(QString::fromStdString(p.detection.failure));
    bool bad = !p.detection.found;
    if (calibration_ && i < static_cast<int>(calibration_->images.size())) {
      const calib::ImageCalibrationResult& r = calibration_->images[i];
      if (r.found) {
        rms = QString::number(r.rms_px, 'f', 3);
        max = QString::number(r.max_px, 'f', 2);
      }
      status = QString::fromStdString(r.status);
      bad = !r.used;
    }
    table_->setItem(i, 2, Cell(rms));
    table_->setItem(i, 3, Cell(max));
    auto* s = Cell(status, Qt::AlignLeft | Qt::AlignVCenter);
    if (bad) s->setForeground(QColor(200, 40, 40));
    table_->setItem(i, 4, s);
  }
  table_->blockSignals(false);
  if (current >= 0 && current < num_photos()) table_->selectRow(current);
  remove_->setEnabled(!busy_ && !photos_.empty());

  if (calibration_) {
    const calib::CameraCalibration& c = *calibration_;
    QString empty;
    for (const std::string& r : c.coverage.empty_regions) {
      empty += (empty.isEmpty() ? QString() : QStringLiteral(", ")) + QString::fromStdString(r);
    }
    result_->setText(
        tr("<b>RMS reprojection error %1 px</b> over %2 photos<br>"
           "f<sub>x</sub> %3, f<sub>y</sub> %4, c<sub>x</sub> %5, c<sub>y</sub> %6 px; "
           "k1 %7, k2 %8<br>Coverage: %9% of the image grid%10")
            .arg(c.rms_px, 0, 'f', 3)
            .arg(c.num_images_used)
            .arg(c.camera.fx(), 0, 'f', 1)
            .arg(c.camera.fy(), 0, 'f', 1)
            .arg(c.camera.cx(), 0, 'f', 1)
            .arg(c.camera.cy(), 0, 'f', 1)
            .arg(c.camera.distortion.size() > 0 ? c.camera.distortion[0] : 0.0, 0, 'f', 4)
            .arg(c.camera.distortion.size() > 1 ? c.camera.distortion[1] : 0.0, 0, 'f', 4)
            .arg(c.coverage.covered_percent, 0, 'f', 0)
            .arg(empty.isEmpty() ? QString() : tr("; no corners in: %1 (add photos there)").arg(empty)));
  } else if (!last_error_.isEmpty()) {
    result_->setText(tr("<span style='color:#c02828'>Calibration failed: %1</span>").arg(last_error_.toHtmlEscaped()));
  }
}

void IntrinsicsPage::SelectPhoto(int index) {
  selected_ = index;
  if (index < 0 || index >= num_photos()) return;
  if (table_->currentRow() != index) {
    const QSignalBlocker block(table_);
    table_->selectRow(index);
  }
  const Photo& p = photos_[index];
  view_->SetImage(MatToQImage(p.image));
  std::vector<QPointF> corners;
  for (const cv::Point2f& c : p.detection.corners_px) corners.emplace_back(c.x, c.y);
  view_->SetMarks(corners, QColor(40, 230, 70), 3.5);
  // Rows of corners in rainbow colours (as OpenCV draws them), and each corner's reprojection
  // error magnified 20x in red.
  std::vector<std::vector<QPointF>> lines;
  std::vector<QColor> colors;
  const int per_row = cols_->value();
  for (size_t start = 0; start + per_row <= corners.size(); start += per_row) {
    lines.emplace_back(corners.begin() + start, corners.begin() + start + per_row);
    colors.push_back(QColor::fromHsvF(std::fmod(0.6 * lines.size() / 6.0, 1.0), 0.8, 0.95));
  }
  if (calibration_ && index < static_cast<int>(calibration_->images.size())) {
    const calib::ImageCalibrationResult& r = calibration_->images[index];
    for (size_t k = 0; k < r.corners_px.size() && k < r.reprojected_px.size(); ++k) {
      const cv::Point2f d = r.reprojected_px[k] - r.corners_px[k];
      lines.push_back({QPointF(r.corners_px[k].x, r.corners_px[k].y),
                       QPointF(r.corners_px[k].x + 20 * d.x, r.corners_px[k].y + 20 * d.y)});
      colors.push_back(QColor(255, 40, 40));
    }
  }
  view_->SetPolylines(lines, colors);
}

bool IntrinsicsPage::isComplete() const { return !busy_ && calibration_.has_value(); }
int IntrinsicsPage::nextId() const { return CalibrationWizard::kWallPage; }

// ============================================================================ wall

WallPage::WallPage(CalibrationWizard* wizard) : QWizardPage(wizard), wizard_(wizard) {
  setObjectName(QStringLiteral("wallPage"));
  setTitle(tr("Elevation angles"));
  setSubTitle(tr("Open the wall photo and enter the distances, then find the lines. Each line "
                 "found is drawn on the photo; the table gives its angle and fit residual."));
  auto* layout = new QHBoxLayout(this);
  auto* left = new QWidget(this);
  auto* ll = new QVBoxLayout(left);
  ll->setContentsMargins(0, 0, 0, 0);
  auto* form = new QFormLayout;
  auto* photo_row = new QHBoxLayout;
  photo_path_ = new QLineEdit(left);
  photo_path_->setObjectName(QStringLiteral("wallPhotoPath"));
  photo_path_->setReadOnly(true);
  auto* browse = new QPushButton(SvgIcon(QStringLiteral(":/icons/open.svg")), tr("Open..."), left);
  photo_row->addWidget(photo_path_, 1);
  photo_row->addWidget(browse);
  form->addRow(tr("Wall photo"), photo_row);
  distance_ = MmBox(50.0, 10000.0, 500.0, left);
  distance_->setObjectName(QStringLiteral("wallDistance"));
  distance_->setToolTip(tr("Distance Z from the lens to the wall, along the optical axis"));
  form->addRow(tr("Wall distance Z"), distance_);
  baseline_ = MmBox(-1000.0, 1000.0, 105.0, left);
  baseline_->setObjectName(QStringLiteral("baseline"));
  baseline_->setToolTip(tr("How far the generator sits below the optical axis (SPEC: d)"));
  form->addRow(tr("Baseline d"), baseline_);
  offset_ = MmBox(-1000.0, 1000.0, 0.0, left);
  offset_->setObjectName(QStringLiteral("offset"));
  offset_->setToolTip(tr("How far the generator sits behind the lens (SPEC: a)"));
  form->addRow(tr("Offset a"), offset_);
  expected_ = new QSpinBox(left);
  expected_->setObjectName(QStringLiteral("expectedLines"));
  expected_->setRange(0, 500);
  expected_->setSpecialValueText(tr("any"));
  form->addRow(tr("Expected lines"), expected_);
  ll->addLayout(form);

  ruler_box_ = new QGroupBox(tr("Ruler"), left);
  auto* rf = new QFormLayout(ruler_box_);
  tick_spacing_ = MmBox(0.1, 2000.0, 100.0, ruler_box_);
  tick_spacing_->setObjectName(QStringLiteral("tickSpacing"));
  tick_spacing_->setToolTip(tr("Real distance between the two ticks you click"));
  rf->addRow(tr("Tick spacing"), tick_spacing_);
  axis_row_ = new QDoubleSpinBox(ruler_box_);
  axis_row_->setObjectName(QStringLiteral("axisRow"));
  axis_row_->setRange(0.0, 20000.0);
  axis_row_->setDecimals(1);
  axis_row_->setSuffix(tr(" px"));
  axis_row_->setToolTip(tr("Image row where the optical axis meets the wall (default: centre)"));
  rf->addRow(tr("Axis row"), axis_row_);
  ruler_label_ = new QLabel(ruler_box_);
  ruler_label_->setObjectName(QStringLiteral("rulerLabel"));
  ruler_label_->setWordWrap(true);
  rf->addRow(ruler_label_);
  auto* clear = new QPushButton(tr("Clear Ticks"), ruler_box_);
  rf->addRow(clear);
  ll->addWidget(ruler_box_);

  auto* find = new QPushButton(SvgIcon(QStringLiteral(":/icons/reconstruct.svg")), tr("Find Lines"), left);
  find->setObjectName(QStringLiteral("findLines"));
  ll->addWidget(find);
  table_ = MakeTable({tr("Line"), tr("Angle (deg)"), tr("Residual px"), tr("Seen")}, left);
  table_->setObjectName(QStringLiteral("lineTable"));
  table_->horizontalHeader()->setSectionResizeMode(QHeaderView::Stretch);
  ll->addWidget(table_, 1);
  result_ = new QLabel(left);
  result_->setObjectName(QStringLiteral("wallResult"));
  result_->setWordWrap(true);
  ll->addWidget(result_);
  left->setMaximumWidth(440);
  layout->addWidget(left);

  view_ = new ImageView(this);
  view_->setObjectName(QStringLiteral("wallView"));
  view_->SetPlaceholderText(tr("Open the wall photo."));
  layout->addWidget(view_, 1);

  connect(browse, &QPushButton::clicked, this, [this]() {
    GuiSettings settings;
    const QString path = QFileDialog::getOpenFileName(
        this, tr("Wall Photo"), settings.last_folder(QStringLiteral("calib")),
        tr("Images (*.png *.jpg *.jpeg *.tif *.tiff *.bmp)"));
    if (!path.isEmpty()) SetWallPhoto(path);
  });
  connect(find, &QPushButton::clicked, this, [this]() { FindLines(); });
  connect(clear, &QPushButton::clicked, this, [this]() { ClearRulerClicks(); });
  connect(view_, &ImageView::pixelClicked, this, [this](double u, double v) {
    if (ruler_mode()) AddRulerClick(u, v);
  });
  for (QDoubleSpinBox* box : {distance_, baseline_, offset_, tick_spacing_, axis_row_}) {
    connect(box, qOverload<double>(&QDoubleSpinBox::valueChanged), this, [this]() { Invalidate(); });
  }
  connect(expected_, qOverload<int>(&QSpinBox::valueChanged), this, [this]() { Invalidate(); });
}

bool WallPage::ruler_mode() const { return wizard_->path() == CalibrationPath::kRuler; }

void WallPage::initializePage() {
  ruler_box_->setVisible(ruler_mode());
  setSubTitle(ruler_mode()
                  ? tr("Open the wall photo, click two ticks of the ruler on it and enter their "
                       "spacing and the distances; then find the lines.")
                  : tr("Open the wall photo and enter the distances, then find the lines. Each "
                       "line found is drawn on the photo with its angle and fit residual."));
  UpdateRulerLabel();
  Invalidate();
}

bool WallPage::SetWallPhoto(const QString& path) {
  try {
    photo_ = ReadImageBgr(QStringToPath(path), "wall photo");
  } catch (const std::exception& e) {
    wizard_->ShowProblem(tr("Cannot open the wall photo"), QString::fromStdString(e.what()));
    return false;
  }
  photo_path_->setText(path);
  view_->SetImage(MatToQImage(photo_));
  axis_row_->setValue((photo_.rows - 1) / 2.0);
  tick_rows_.clear();
  tick_columns_.clear();
  Invalidate();
  UpdateRulerLabel();
  return true;
}

void WallPage::SetGeometry(double wall_distance_mm, double baseline_mm, double offset_mm) {
  distance_->setValue(wall_distance_mm);
  baseline_->setValue(baseline_mm);
  offset_->setValue(offset_mm);
}

void WallPage::SetRulerSpacing(double tick_spacing_mm) { tick_spacing_->setValue(tick_spacing_mm); }
void WallPage::SetAxisRow(double row_px) { axis_row_->setValue(row_px); }

void WallPage::AddRulerClick(double u, double v) {
  if (tick_rows_.size() >= 2) {
    tick_rows_.clear();
    tick_columns_.clear();
  }
  tick_rows_.push_back(v);
  tick_columns_.push_back(u);
  std::vector<QPointF> marks;
  for (size_t i = 0; i < tick_rows_.size(); ++i) marks.emplace_back(tick_columns_[i], tick_rows_[i]);
  view_->SetMarks(marks, QColor(0, 230, 255), 5.0);
  Invalidate();
  UpdateRulerLabel();
}

void WallPage::ClearRulerClicks() {
  tick_rows_.clear();
  tick_columns_.clear();
  view_->SetMarks({}, Qt::white, 0);
  Invalidate();
  UpdateRulerLabel();
}

void WallPage::UpdateRulerLabel() {
  if (tick_rows_.empty()) {
    ruler_label_->setText(tr("Click the first tick on the ruler in the photo."));
  } else if (tick_rows_.size() == 1) {
    ruler_label_->setText(tr("Tick 1 at row %1. Click the second tick.").arg(tick_rows_[0], 0, 'f', 1));
  } else {
    const double px = std::abs(tick_rows_[1] - tick_rows_[0]);
    ruler_label_->setText(tr("Ticks at rows %1 and %2: %3 px apart, %4 mm/px on the wall.")
                              .arg(tick_rows_[0], 0, 'f', 1)
                              .arg(tick_rows_[1], 0, 'f', 1)
                              .arg(px, 0, 'f', 1)
                              .arg(px > 0 ? tick_spacing_->value() / px : 0.0, 0, 'f', 4));
  }
}

void WallPage::Invalidate() {
  if (!calibration_ && !lines_) return;
  calibration_.reset();
  lines_.reset();
  table_->setRowCount(0);
  view_->SetPolylines({}, {});
  result_->setText(tr("Values changed: find the lines again."));
  emit completeChanged();
}

bool WallPage::FindLines() {
  calibration_.reset();
  lines_.reset();
  last_error_.clear();
  table_->setRowCount(0);
  view_->SetPolylines({}, {});
  emit completeChanged();
  if (photo_.empty()) {
    last_error_ = tr("Open the wall photo first.");
    wizard_->ShowProblem(tr("No wall photo"), last_error_);
    return false;
  }
  calib::WallLineOptions options;
  if (expected_->value() > 0) options.expected_lines = expected_->value();
  QApplication::setOverrideCursor(Qt::WaitCursor);
  try {
    if (ruler_mode()) {
      if (tick_rows_.size() != 2) ThrowUsage("click two ruler ticks on the wall photo first");
      calib::RulerMarks ruler;
      ruler.tick1_row_px = tick_rows_[0];
      ruler.tick2_row_px = tick_rows_[1];
      ruler.tick_spacing_mm = tick_spacing_->value();
      ruler.axis_row_px = axis_row_->value();
      ruler.Check();
      const double axis_column = (photo_.cols - 1) / 2.0;
      ruler.axis_column_px = axis_column;
      lines_ = calib::FindWallLinesInPixels(photo_, axis_column, options, "wall photo");
      calibration_ = calib::AnglesFromRuler(*lines_, ruler, distance_->value(), baseline_->value(),
                                            offset_->value());
    } else {
      const std::optional<CameraIntrinsics> camera = wizard_->camera();
      if (!camera) ThrowUsage("the camera intrinsics are missing: go back and calibrate");
      lines_ = calib::FindWallLines(photo_, *camera, options, "wall photo");
      calibration_ = calib::AnglesFromWall(*lines_, distance_->value(), baseline_->value(),
                                           offset_->value());
    }
  } catch (const std::exception& e) {
    QApplication::restoreOverrideCursor();
    lines_.reset();
    calibration_.reset();
    last_error_ = QString::fromStdString(e.what());
    result_->setText(tr("<span style='color:#c02828'>%1</span>").arg(last_error_.toHtmlEscaped()));
    wizard_->ShowProblem(tr("Lines not found"), last_error_);
    emit completeChanged();
    return false;
  }
  QApplication::restoreOverrideCursor();

  std::vector<std::vector<QPointF>> polylines;
  std::vector<QColor> colors;
  std::vector<QPointF> outliers;
  double worst = 0.0;
  const int n = static_cast<int>(lines_->lines.size());
  table_->setRowCount(n);
  for (int i = 0; i < n; ++i) {
    const calib::WallLine& line = lines_->lines[i];
    std::vector<cv::Point2f> pts = line.inliers_px;
    std::sort(pts.begin(), pts.end(), [](const cv::Point2f& a, const cv::Point2f& b) { return a.x < b.x; });
    std::vector<QPointF> poly;
    for (const cv::Point2f& p : pts) poly.emplace_back(p.x, p.y);
    polylines.push_back(std::move(poly));
    colors.push_back(LineColor(i));
    for (const cv::Point2f& p : line.outliers_px) outliers.emplace_back(p.x, p.y);
    const double angle = i < static_cast<int>(calibration_->planes.size())
                             ? calibration_->planes[i].angle_deg
                             : std::nan("");
    worst = std::max(worst, line.residual_rms_px);
    table_->setItem(i, 0, Cell(QString::number(i)));
    table_->setItem(i, 1, Cell(QString::number(angle, 'f', 3)));
    table_->setItem(i, 2, Cell(QString::number(line.residual_rms_px, 'f', 3)));
    table_->setItem(i, 3, Cell(QStringLiteral("%1%").arg(line.coverage_fraction * 100.0, 0, 'f', 0)));
    table_->item(i, 0)->setForeground(LineColor(i).darker(140));
  }
  view_->SetPolylines(polylines, colors);
  if (!ruler_mode()) view_->SetMarks(outliers, QColor(255, 40, 200), 2.0);
  result_->setText(tr("<b>%1 lines</b>, angles %2 to %3 deg; worst line residual %4 px.")
                       .arg(n)
                       .arg(calibration_->raster.elevation_angles_deg.empty() ? 0.0 : calibration_->raster.elevation_angles_deg.front(), 0, 'f', 2)
                       .arg(calibration_->raster.elevation_angles_deg.empty() ? 0.0 : calibration_->raster.elevation_angles_deg.back(), 0, 'f', 2)
                       .arg(worst, 0, 'f', 3));
  emit completeChanged();
  return true;
}

bool WallPage::isComplete() const { return calibration_.has_value(); }
int WallPage::nextId() const { return CalibrationWizard::kSavePage; }

// ============================================================================ save

SavePage::SavePage(CalibrationWizard* wizard) : QWizardPage(wizard), wizard_(wizard) {
  setObjectName(QStringLiteral("savePage"));
  setTitle(tr("Save the rig file"));
  setSubTitle(tr("Check the report, choose where to write the rig file, and finish."));
  setFinalPage(true);
  auto* layout = new QVBoxLayout(this);
  report_ = new QPlainTextEdit(this);
  report_->setObjectName(QStringLiteral("calibrationReport"));
  report_->setReadOnly(true);
  report_->setFont(QFontDatabase::systemFont(QFontDatabase::FixedFont));
  layout->addWidget(report_, 1);
  auto* row = new QHBoxLayout;
  row->addWidget(new QLabel(tr("Rig file:"), this));
  output_ = new QLineEdit(this);
  output_->setObjectName(QStringLiteral("rigOutput"));
  auto* browse = new QPushButton(SvgIcon(QStringLiteral(":/icons/export.svg")), tr("Browse..."), this);
  row->addWidget(output_, 1);
  row->addWidget(browse);
  layout->addLayout(row);
  make_current_ = new QCheckBox(tr("Make it the current rig"), this);
  make_current_->setObjectName(QStringLiteral("makeCurrent"));
  make_current_->setChecked(true);
  layout->addWidget(make_current_);
  connect(output_, &QLineEdit::textChanged, this, &QWizardPage::completeChanged);
  connect(browse, &QPushButton::clicked, this, [this]() {
    const QString path = QFileDialog::getSaveFileName(this, tr("Rig File"), output_->text(),
                                                      tr("Rig files (*.yml *.yaml)"));
    if (!path.isEmpty()) output_->setText(path);
  });
}

void SavePage::initializePage() {
  QString text;
  if (wizard_->path() == CalibrationPath::kCheckerboard && wizard_->intrinsics()->calibration()) {
    text += QString::fromStdString(calib::FormatCameraCalibrationReport(*wizard_->intrinsics()->calibration()));
    text += QStringLiteral("\n");
  } else if (wizard_->path() == CalibrationPath::kCameraFile) {
    text += tr("Camera intrinsics from the camera file.\n\n");
  } else {
    text += tr("Ruler path: the pinhole camera implied by the ruler (no lens distortion).\n\n");
  }
  if (wizard_->wall()->calibration()) {
    text += QString::fromStdString(calib::FormatRasterCalibrationReport(*wizard_->wall()->calibration()));
  }
  report_->setPlainText(text);
  if (output_->text().isEmpty()) {
    GuiSettings settings;
    output_->setText(QDir(settings.last_folder(QStringLiteral("rig"))).filePath(QStringLiteral("rig.yml")));
  }
}

void SavePage::SetOutputPath(const QString& path) { output_->setText(path); }
void SavePage::SetMakeCurrent(bool on) { make_current_->setChecked(on); }
bool SavePage::isComplete() const { return !output_->text().trimmed().isEmpty(); }

Rig SavePage::BuildRig() const {
  Rig rig;
  if (wizard_->path() == CalibrationPath::kCameraFile && wizard_->intro()->camera_rig()) {
    rig = *wizard_->intro()->camera_rig();  // keeps its rotation and unknown keys
  }
  if (const auto camera = wizard_->camera()) rig.camera = *camera;
  if (wizard_->wall()->calibration()) rig.raster = wizard_->wall()->calibration()->raster;
  return rig;
}

bool SavePage::validatePage() {
  last_error_.clear();
  const QString path = output_->text().trimmed();
  try {
    WriteRigFile(BuildRig(), QStringToPath(path));
  } catch (const std::exception& e) {
    last_error_ = QString::fromStdString(e.what());
    wizard_->ShowProblem(tr("Cannot save the rig file"), last_error_);
    return false;
  }
  GuiSettings settings;
  settings.set_last_folder(QStringLiteral("rig"), QFileInfo(path).absolutePath());
  emit wizard_->rigSaved(path, make_current_->isChecked());
  return true;
}

// ============================================================================ wizard

CalibrationWizard::CalibrationWizard(QWidget* parent) : QWizard(parent) {
  setObjectName(QStringLiteral("calibrationWizard"));
  setWindowTitle(tr("Calibration Wizard"));
  setWizardStyle(QWizard::ModernStyle);
  setOption(QWizard::NoBackButtonOnStartPage);
  setPixmap(QWizard::LogoPixmap, SvgIcon(QStringLiteral(":/icons/wizard.svg")).pixmap(48, 48));
  intro_ = new IntroPage(this);
  intrinsics_ = new IntrinsicsPage(this);
  wall_ = new WallPage(this);
  save_ = new SavePage(this);
  setPage(kIntroPage, intro_);
  setPage(kIntrinsicsPage, intrinsics_);
  setPage(kWallPage, wall_);
  setPage(kSavePage, save_);
  setStartId(kIntroPage);
  resize(1180, 780);
}

std::optional<CameraIntrinsics> CalibrationWizard::camera() const {
  switch (path()) {
    case CalibrationPath::kCheckerboard:
      if (intrinsics_->calibration()) return intrinsics_->calibration()->camera;
      return std::nullopt;
    case CalibrationPath::kCameraFile:
      if (intro_->camera_rig()) return intro_->camera_rig()->camera;
      return std::nullopt;
    case CalibrationPath::kRuler:
      if (wall_->calibration() && wall_->calibration()->ruler_camera) {
        return *wall_->calibration()->ruler_camera;
      }
      return std::nullopt;
  }
  return std::nullopt;
}

void CalibrationWizard::ShowProblem(const QString& title, const QString& message) {
  auto* box = new QMessageBox(QMessageBox::Warning, title, title, QMessageBox::Ok, this);
  box->setObjectName(QStringLiteral("wizardProblemBox"));
  box->setInformativeText(message);
  box->setAttribute(Qt::WA_DeleteOnClose);
  box->open();
}

}  // namespace lasersnap::gui
