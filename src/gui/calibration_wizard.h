// The calibration wizard (issue 5, item 4) over calib/camera_calibration.h and
// calib/raster_calibration.h (paper section 3.2):
//   1. choose a path: checkerboard photos -> intrinsics, or an existing camera file, or the
//      ruler path (no camera calibration: two ruler ticks clicked on the wall photo);
//   2. intrinsics: add checkerboard photos, see the detected corners and each photo's error,
//      drop bad photos (the camera is recalibrated at once);
//   3. elevation angles: wall photo, wall distance, baseline, offset; the lines found are drawn
//      on the photo, each with its angle and fit residual;
//   4. save the rig file and (optionally) make it the current rig.
// Detection and calibration run on a worker thread; the wizard stays responsive.
#pragma once

#include <QFutureWatcher>
#include <QStringList>
#include <QWizard>
#include <QWizardPage>

#include <memory>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "lasersnap/calib/camera_calibration.h"
#include "lasersnap/calib/raster_calibration.h"
#include "lasersnap/core/rig.h"

class QCheckBox;
class QDoubleSpinBox;
class QLabel;
class QLineEdit;
class QPlainTextEdit;
class QPushButton;
class QRadioButton;
class QSpinBox;
class QTableWidget;

namespace lasersnap::gui {

class ImageView;
class CalibrationWizard;

enum class CalibrationPath { kCheckerboard = 0, kCameraFile = 1, kRuler = 2 };

class IntroPage : public QWizardPage {
  Q_OBJECT
 public:
  explicit IntroPage(CalibrationWizard* wizard);
  CalibrationPath path() const;
  void SetPath(CalibrationPath path);
  void SetCameraFile(const QString& path);
  int nextId() const override;
  bool isComplete() const override;
  bool validatePage() override;  // loads the camera file on that path
  std::optional<Rig> camera_rig() const { return camera_rig_; }

 private:
  CalibrationWizard* wizard_;
  QRadioButton* checkerboard_ = nullptr;
  QRadioButton* camera_file_ = nullptr;
  QRadioButton* ruler_ = nullptr;
  QLineEdit* camera_path_ = nullptr;
  QPushButton* browse_ = nullptr;
  std::optional<Rig> camera_rig_;
};

class IntrinsicsPage : public QWizardPage {
  Q_OBJECT
 public:
  explicit IntrinsicsPage(CalibrationWizard* wizard);
  void SetBoard(int cols, int rows, double square_mm);
  calib::BoardSpec board() const;
  // Reads and detects the photos on a worker thread, then recalibrates.
  void AddPhotos(const QStringList& paths);
  void RemovePhoto(int index);
  void SelectPhoto(int index);
  bool IsBusy() const;
  int num_photos() const { return static_cast<int>(photos_.size()); }
  const std::optional<calib::CameraCalibration>& calibration() const { return calibration_; }
  QString last_error() const { return last_error_; }
  ImageView* view() const { return view_; }
  QTableWidget* table() const { return table_; }
  bool isComplete() const override;
  int nextId() const override;

 signals:
  void busyChanged(bool busy);

 private:
  struct Photo {
    QString path;
    cv::Mat image;
    calib::BoardDetection detection;
  };
  void Recalibrate();
  void UpdateTable();
  void SetBusy(bool busy);

  CalibrationWizard* wizard_;
  QSpinBox* cols_ = nullptr;
  QSpinBox* rows_ = nullptr;
  QDoubleSpinBox* square_ = nullptr;
  QTableWidget* table_ = nullptr;
  ImageView* view_ = nullptr;
  QLabel* result_ = nullptr;
  QPushButton* add_ = nullptr;
  QPushButton* remove_ = nullptr;
  std::vector<Photo> photos_;
  calib::BoardSpec detected_board_;  // the board the photos were detected with
  std::optional<calib::CameraCalibration> calibration_;
  QFutureWatcher<std::vector<Photo>> detect_watcher_;
  QFutureWatcher<std::optional<calib::CameraCalibration>> calib_watcher_;
  bool busy_ = false;
  bool recalibrate_again_ = false;
  QString last_error_;
  int selected_ = -1;
};

class WallPage : public QWizardPage {
  Q_OBJECT
 public:
  explicit WallPage(CalibrationWizard* wizard);
  void initializePage() override;
  bool SetWallPhoto(const QString& path);
  void SetGeometry(double wall_distance_mm, double baseline_mm, double offset_mm);
  void SetRulerSpacing(double tick_spacing_mm);
  void SetAxisRow(double row_px);
  // A click on the photo, in pixels (the view forwards clicks here; tests call it too).
  void AddRulerClick(double u, double v);
  void ClearRulerClicks();
  // Finds the lines and computes the angles; false (and an explanation) on failure.
  bool FindLines();
  const std::optional<calib::RasterCalibration>& calibration() const { return calibration_; }
  const std::optional<calib::WallLines>& lines() const { return lines_; }
  QString last_error() const { return last_error_; }
  ImageView* view() const { return view_; }
  bool isComplete() const override;
  int nextId() const override;

 private:
  void UpdateRulerLabel();
  void Invalidate();
  bool ruler_mode() const;

  CalibrationWizard* wizard_;
  QLineEdit* photo_path_ = nullptr;
  QDoubleSpinBox* distance_ = nullptr;
  QDoubleSpinBox* baseline_ = nullptr;
  QDoubleSpinBox* offset_ = nullptr;
  QSpinBox* expected_ = nullptr;
  QWidget* ruler_box_ = nullptr;
  QDoubleSpinBox* tick_spacing_ = nullptr;
  QDoubleSpinBox* axis_row_ = nullptr;
  QLabel* ruler_label_ = nullptr;
  ImageView* view_ = nullptr;
  QTableWidget* table_ = nullptr;
  QLabel* result_ = nullptr;
  cv::Mat photo_;
  std::vector<double> tick_rows_;     // clicked ruler ticks, pixels
  std::vector<double> tick_columns_;
  std::optional<calib::WallLines> lines_;
  std::optional<calib::RasterCalibration> calibration_;
  QString last_error_;
};

class SavePage : public QWizardPage {
  Q_OBJECT
 public:
  explicit SavePage(CalibrationWizard* wizard);
  void initializePage() override;
  bool validatePage() override;  // writes the rig file
  void SetOutputPath(const QString& path);
  void SetMakeCurrent(bool on);
  Rig BuildRig() const;
  QString last_error() const { return last_error_; }
  bool isComplete() const override;

 private:
  CalibrationWizard* wizard_;
  QPlainTextEdit* report_ = nullptr;
  QLineEdit* output_ = nullptr;
  QCheckBox* make_current_ = nullptr;
  QString last_error_;
};

class CalibrationWizard : public QWizard {
  Q_OBJECT
 public:
  enum PageId { kIntroPage = 0, kIntrinsicsPage = 1, kWallPage = 2, kSavePage = 3 };
  explicit CalibrationWizard(QWidget* parent = nullptr);

  CalibrationPath path() const { return intro_->path(); }
  // The intrinsics in use: calibrated, from the camera file, or implied by the ruler.
  std::optional<CameraIntrinsics> camera() const;
  IntroPage* intro() const { return intro_; }
  IntrinsicsPage* intrinsics() const { return intrinsics_; }
  WallPage* wall() const { return wall_; }
  SavePage* save() const { return save_; }
  // Shows a message box (non-blocking) and remembers the text for tests.
  void ShowProblem(const QString& title, const QString& message);

 signals:
  void rigSaved(const QString& path, bool make_current);

 private:
  IntroPage* intro_;
  IntrinsicsPage* intrinsics_;
  WallPage* wall_;
  SavePage* save_;
};

}  // namespace lasersnap::gui
