// The capture dock (issue 5, item 5) over hw/capture.h: pick the camera and the raster
// controller (real ones, or the simulated pair that renders the virtual rig), take a
// texture + laser pair with the paper's tethered sequence on a worker thread, and open it.
#pragma once

#include <QFutureWatcher>
#include <QString>
#include <QWidget>

#include "lasersnap/core/rig.h"

class QComboBox;
class QLabel;
class QLineEdit;
class QPushButton;

namespace lasersnap::gui {

struct CaptureOutcome {
  QString laser_path, texture_path;
  QString error;  // empty on success
  double capture_ms = 0.0;
};

class CapturePanel : public QWidget {
  Q_OBJECT

 public:
  explicit CapturePanel(QWidget* parent = nullptr);
  ~CapturePanel() override;  // waits for a capture in progress

  void SetOutputFolder(const QString& folder);
  void SetCamera(const QString& backend);      // "sim" | "gphoto2" | "webcam"
  void SetController(const QString& port);     // "sim" or a serial port
  void SetScene(const QString& scene);         // simulated camera only
  void SetRig(const Rig& rig) { rig_ = rig; }  // what the simulated camera renders with
  void StartCapture();
  bool IsBusy() const { return watcher_.isRunning(); }
  QString last_error() const { return last_error_; }

 signals:
  void pairCaptured(const QString& laser_path, const QString& texture_path);
  void captureFailed(const QString& message);

 private:
  QComboBox* camera_ = nullptr;
  QLineEdit* controller_ = nullptr;
  QComboBox* scene_ = nullptr;
  QLineEdit* output_ = nullptr;
  QPushButton* capture_ = nullptr;
  QLabel* status_ = nullptr;
  Rig rig_;
  QString last_error_;
  QFutureWatcher<CaptureOutcome> watcher_;
};

}  // namespace lasersnap::gui
