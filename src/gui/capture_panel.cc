#include "capture_panel.h"

#include <QComboBox>
#include <QDir>
#include <QFileDialog>
#include <QFileInfo>
#include <QFormLayout>
#include <QHBoxLayout>
#include <QLabel>
#include <QLineEdit>
#include <QPushButton>
#include <QVBoxLayout>
#include <QtConcurrent/QtConcurrentRun>

#include <exception>

#include "image_convert.h"
#include "lasersnap/hw/capture.h"
#include "lasersnap/hw/sim_camera.h"
#include "lasersnap/sim/scene.h"
#include "svg_icon.h"

namespace lasersnap::gui {

CapturePanel::CapturePanel(QWidget* parent) : QWidget(parent), rig_(MakePrototypeRig()) {
  auto* layout = new QVBoxLayout(this);
  auto* form = new QFormLayout;
  camera_ = new QComboBox(this);
  camera_->setObjectName(QStringLiteral("captureCamera"));
  camera_->addItem(tr("Simulated (virtual rig)"), QStringLiteral("sim"));
  camera_->addItem(tr("gphoto2 camera (USB)"), QStringLiteral("gphoto2"));
  camera_->addItem(tr("Webcam"), QStringLiteral("webcam"));
  form->addRow(tr("Camera"), camera_);
  controller_ = new QLineEdit(QStringLiteral("sim"), this);
  controller_->setObjectName(QStringLiteral("captureController"));
  controller_->setToolTip(tr("Serial port of the raster controller (e.g. /dev/ttyUSB0), or sim"));
  form->addRow(tr("Controller"), controller_);
  scene_ = new QComboBox(this);
  scene_->setObjectName(QStringLiteral("captureScene"));
  for (const std::string& name : sim::SceneNames()) scene_->addItem(QString::fromStdString(name));
  scene_->setCurrentText(QStringLiteral("head"));
  form->addRow(tr("Scene (sim)"), scene_);
  auto* out_row = new QHBoxLayout;
  output_ = new QLineEdit(QDir::homePath(), this);
  output_->setObjectName(QStringLiteral("captureOutput"));
  auto* browse = new QPushButton(SvgIcon(QStringLiteral(":/icons/folder.svg")), QString(), this);
  browse->setToolTip(tr("Choose the folder the pairs are saved in"));
  out_row->addWidget(output_, 1);
  out_row->addWidget(browse);
  form->addRow(tr("Save in"), out_row);
  layout->addLayout(form);
  capture_ = new QPushButton(SvgIcon(QStringLiteral(":/icons/rig.svg")), tr("Capture Pair"), this);
  capture_->setObjectName(QStringLiteral("captureButton"));
  layout->addWidget(capture_);
  status_ = new QLabel(tr("Texture photo (laser off), then laser photo (laser on the flash)."), this);
  status_->setWordWrap(true);
  layout->addWidget(status_);
  layout->addStretch(1);

  connect(camera_, qOverload<int>(&QComboBox::currentIndexChanged), this,
          [this]() { scene_->setEnabled(camera_->currentData().toString() == QLatin1String("sim")); });
  connect(browse, &QPushButton::clicked, this, [this]() {
    const QString dir = QFileDialog::getExistingDirectory(this, tr("Save Pairs In"), output_->text());
    if (!dir.isEmpty()) output_->setText(dir);
  });
  connect(capture_, &QPushButton::clicked, this, &CapturePanel::StartCapture);
  connect(&watcher_, &QFutureWatcher<CaptureOutcome>::finished, this, [this]() {
    const CaptureOutcome outcome = watcher_.result();
    capture_->setEnabled(true);
    if (!outcome.error.isEmpty()) {
      last_error_ = outcome.error;
      status_->setText(tr("<span style='color:#c02828'>%1</span>").arg(outcome.error.toHtmlEscaped()));
      emit captureFailed(outcome.error);
      return;
    }
    status_->setText(tr("Captured %1 in %2 ms.").arg(QFileInfo(outcome.laser_path).fileName())
                         .arg(outcome.capture_ms, 0, 'f', 0));
    emit pairCaptured(outcome.laser_path, outcome.texture_path);
  });
}

CapturePanel::~CapturePanel() { watcher_.waitForFinished(); }

void CapturePanel::SetOutputFolder(const QString& folder) { output_->setText(folder); }
void CapturePanel::SetCamera(const QString& backend) {
  const int i = camera_->findData(backend);
  if (i >= 0) camera_->setCurrentIndex(i);
}
void CapturePanel::SetController(const QString& port) { controller_->setText(port); }
void CapturePanel::SetScene(const QString& scene) { scene_->setCurrentText(scene); }

void CapturePanel::StartCapture() {
  if (IsBusy()) return;
  last_error_.clear();
  hw::CaptureDeviceSpec spec;
  spec.camera = camera_->currentData().toString().toStdString();
  spec.controller = controller_->text().trimmed().toStdString();
  if (spec.controller != "sim") spec.port = spec.controller;
  spec.scene = scene_->currentText().toStdString();
  spec.rig = rig_;
  hw::CaptureOptions options;
  options.output_dir = QStringToPath(output_->text().trimmed());
  capture_->setEnabled(false);
  status_->setText(tr("Capturing..."));
  watcher_.setFuture(QtConcurrent::run([spec, options]() {
    CaptureOutcome outcome;
    try {
      hw::CaptureDevices devices = hw::OpenCaptureDevices(spec);
      hw::CaptureController controller(*devices.camera, *devices.controller, options);
      const hw::CaptureResult result = controller.Run();
      outcome.laser_path = PathToQString(result.laser_path.string());
      outcome.texture_path = PathToQString(result.texture_path.string());
      outcome.capture_ms = result.capture_ms;
    } catch (const std::exception& e) {
      outcome.error = QString::fromStdString(e.what());
    }
    return outcome;
  }));
}

}  // namespace lasersnap::gui
