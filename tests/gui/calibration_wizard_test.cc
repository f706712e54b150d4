// QtTest of the calibration wizard under Xvfb, on photos of the virtual rig: the checkerboard
// path (intrinsics from simulated board photos, one photo without a board dropped, then the
// angles from a simulated wall photo) and the ruler path (two ticks clicked on the wall photo).
// Both are compared with the rig the photos were rendered with; each page is saved as a
// screenshot.
#include <QAbstractButton>
#include <QMessageBox>
#include <QSignalSpy>
#include <QTableWidget>
#include <QTest>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>

#include "calibration_wizard.h"
#include "gui_test_util.h"
#include "image_view.h"
#include "lasersnap/io/image_io.h"
#include "lasersnap/io/rig_file.h"
#include "lasersnap/sim/calib_targets.h"
#include "main_window.h"

namespace fs = std::filesystem;
using namespace lasersnap;
using namespace lasersnap::gui;

namespace {

double MsSince(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}

double MaxAngleErrorDeg(const std::vector<double>& measured, const std::vector<double>& truth) {
  double worst = 0.0;
  for (size_t i = 0; i < measured.size() && i < truth.size(); ++i) {
    worst = std::max(worst, std::abs(measured[i] - truth[i]));
  }
  return worst;
}

}  // namespace

class CalibrationWizardTest : public QObject {
  Q_OBJECT

 private:
  fs::path scratch_;
  std::unique_ptr<MainWindow> window_;

  CalibrationWizard* OpenWizard() {
    if (CalibrationWizard* old = window_->calibration_wizard()) {  // left open by a failed test
      old->reject();
      for (int i = 0; i < 100 && window_->calibration_wizard() != nullptr; ++i) QTest::qWait(20);
    }
    window_->ShowCalibrationWizard();
    auto* wizard = window_->calibration_wizard();
    if (wizard && !QTest::qWaitForWindowExposed(wizard)) return nullptr;
    return wizard;
  }

  void Finish(CalibrationWizard* wizard) {
    wizard->button(QWizard::FinishButton)->click();
  }

 private slots:
  void initTestCase() {
    scratch_ = fs::temp_directory_path() / ("lasersnap_gui_wizard_" + std::to_string(::getpid()));
    fs::create_directories(scratch_);
    window_ = std::make_unique<MainWindow>();
    window_->resize(1280, 800);
    window_->show();
    QVERIFY(QTest::qWaitForWindowExposed(window_.get()));
  }

  void cleanupTestCase() {
    window_.reset();
    std::error_code ec;
    fs::remove_all(scratch_, ec);
  }

  void checkerboardPath() {
    // The true rig: the prototype with some barrel distortion.
    Rig truth = MakePrototypeRig();
    truth.camera.distortion = {-0.12, 0.08, 0.0, 0.0, 0.0};
    auto t0 = std::chrono::steady_clock::now();
    const sim::PlanarTarget target = sim::MakeCheckerboardTarget(9, 6, 20.0);
    const auto poses = sim::RandomBoardPoses(target, truth.camera, 8, 7, 350.0, 650.0);
    QStringList photos;
    sim::BoardPhotoOptions photo_options;
    photo_options.supersample = 1;
    for (size_t i = 0; i < poses.size(); ++i) {
      const fs::path path = scratch_ / ("board_" + std::to_string(i) + ".png");
      WriteImageAtomically(sim::RenderBoardPhoto(target, poses[i], truth.camera, photo_options), path);
      photos << QString::fromStdString(path.string());
    }
    // A photo without the board, as users take by mistake.
    const fs::path stray = scratch_ / "board_stray.png";
    WriteImageAtomically(cv::Mat(480, 640, CV_8UC3, cv::Scalar(90, 90, 90)), stray);
    photos << QString::fromStdString(stray.string());
    sim::ImagingOptions imaging = sim::CleanImaging();
    imaging.supersample = 2;
    const sim::WallPhoto wall = sim::RenderWallPhoto(truth, 500.0, imaging);
    const fs::path wall_path = scratch_ / "wall.png";
    WriteImageAtomically(wall.shot.laser_bgr, wall_path);
    qInfo("rendered %lld board photos and the wall in %.0f ms", static_cast<long long>(photos.size()), MsSince(t0));

    CalibrationWizard* wizard = OpenWizard();
    QVERIFY(wizard);
    QCOMPARE(wizard->currentId(), static_cast<int>(CalibrationWizard::kIntroPage));
    wizard->intro()->SetPath(CalibrationPath::kCheckerboard);
    test::SaveScreenshot(wizard, "wizard_1_intro");
    wizard->next();
    QCOMPARE(wizard->currentId(), static_cast<int>(CalibrationWizard::kIntrinsicsPage));
    QVERIFY(!wizard->button(QWizard::NextButton)->isEnabled());  // nothing calibrated yet

    IntrinsicsPage* page = wizard->intrinsics();
    page->SetBoard(9, 6, 20.0);
    t0 = std::chrono::steady_clock::now();
    page->AddPhotos(photos);
    QVERIFY(page->IsBusy());
    QTRY_VERIFY_WITH_TIMEOUT(!page->IsBusy() && page->calibration().has_value(), 60000);
    qInfo("detection + calibration of %d photos: %.0f ms", page->num_photos(), MsSince(t0));
    const calib::CameraCalibration& c = *page->calibration();
    qInfo("intrinsics: rms %.3f px, fx %.2f (true %.2f), fy %.2f, cx %.2f (true %.2f), cy %.2f (true %.2f), k1 %.4f (true %.4f)",
          c.rms_px, c.camera.fx(), truth.camera.fx(), c.camera.fy(), c.camera.cx(), truth.camera.cx(),
          c.camera.cy(), truth.camera.cy(), c.camera.distortion[0], truth.camera.distortion[0]);
    QCOMPARE(page->table()->rowCount(), photos.size());
    const int stray_row = photos.size() - 1;
    QVERIFY(page->table()->item(stray_row, 4)->text().contains(QStringLiteral("not found")));
    QCOMPARE(c.num_images_used, 8);
    QVERIFY(c.rms_px < 0.3);
    QVERIFY(std::abs(c.camera.fx() / truth.camera.fx() - 1.0) < 0.01);
    QVERIFY(std::abs(c.camera.cx() - truth.camera.cx()) < 3.0);
    QVERIFY(std::abs(c.camera.cy() - truth.camera.cy()) < 3.0);
    page->SelectPhoto(2);
    test::SaveScreenshot(wizard, "wizard_2_intrinsics");

    // Drop the stray photo: the camera is recalibrated at once.
    page->RemovePhoto(stray_row);
    QTRY_VERIFY_WITH_TIMEOUT(!page->IsBusy() && page->calibration().has_value(), 30000);
    QCOMPARE(page->num_photos(), 8);
    QCOMPARE(page->table()->rowCount(), 8);
    QVERIFY(wizard->button(QWizard::NextButton)->isEnabled());
    wizard->next();
    QCOMPARE(wizard->currentId(), static_cast<int>(CalibrationWizard::kWallPage));

    WallPage* wall_page = wizard->wall();
    QVERIFY(wall_page->SetWallPhoto(QString::fromStdString(wall_path.string())));
    wall_page->SetGeometry(500.0, truth.raster->baseline_d_mm, truth.raster->offset_a_mm);
    t0 = std::chrono::steady_clock::now();
    QVERIFY2(wall_page->FindLines(), qPrintable(wall_page->last_error()));
    const auto& angles = wall_page->calibration()->raster.elevation_angles_deg;
    const double worst = MaxAngleErrorDeg(angles, truth.raster->elevation_angles_deg);
    qInfo("wall: %zu lines (true %zu) in %.0f ms, worst angle error %.4f deg", angles.size(),
          truth.raster->elevation_angles_deg.size(), MsSince(t0), worst);
    QCOMPARE(angles.size(), truth.raster->elevation_angles_deg.size());
    QVERIFY(worst < 0.05);
    test::SaveScreenshot(wizard, "wizard_3_wall");
    wizard->next();
    QCOMPARE(wizard->currentId(), static_cast<int>(CalibrationWizard::kSavePage));

    const fs::path rig_path = scratch_ / "rig_checkerboard.yml";
    wizard->save()->SetOutputPath(QString::fromStdString(rig_path.string()));
    test::SaveScreenshot(wizard, "wizard_4_save");
    QSignalSpy rig_changed(window_.get(), &MainWindow::rigChanged);
    Finish(wizard);
    QVERIFY(fs::exists(rig_path));
    const Rig saved = ReadRigFile(rig_path);
    QCOMPARE(saved.raster->elevation_angles_deg.size(), angles.size());
    QVERIFY(std::abs(saved.camera.fx() - c.camera.fx()) < 1e-6);
    QTRY_COMPARE(rig_changed.count(), 1);
    QCOMPARE(window_->rig_path(), QString::fromStdString(rig_path.string()));
  }

  void rulerPath() {
    // The ruler path assumes a pinhole camera: render without distortion.
    const Rig truth = MakePrototypeRig();
    sim::ImagingOptions imaging = sim::CleanImaging();
    imaging.supersample = 2;
    const sim::RulerOptions ruler;
    const sim::WallPhoto wall = sim::RenderWallPhoto(truth, 450.0, imaging, ruler);
    const fs::path wall_path = scratch_ / "wall_ruler.png";
    WriteImageAtomically(wall.shot.laser_bgr, wall_path);
    QVERIFY(wall.tick_rows_px.size() >= 3);

    CalibrationWizard* wizard = OpenWizard();
    QVERIFY(wizard);
    wizard->intro()->SetPath(CalibrationPath::kRuler);
    wizard->next();
    QCOMPARE(wizard->currentId(), static_cast<int>(CalibrationWizard::kWallPage));
    WallPage* page = wizard->wall();
    QVERIFY(page->SetWallPhoto(QString::fromStdString(wall_path.string())));
    page->SetGeometry(450.0, truth.raster->baseline_d_mm, truth.raster->offset_a_mm);
    // Click the first and the last tick in the image, as a user would, with the mouse.
    const size_t last = wall.tick_rows_px.size() - 1;
    ImageView* view = page->view();
    for (size_t k : {size_t{0}, last}) {
      const QPoint pos = view->mapFromScene(QPointF(wall.ruler_column_px + 0.5, wall.tick_rows_px[k] + 0.5));
      QTest::mouseClick(view->viewport(), Qt::LeftButton, {}, pos);
    }
    page->SetRulerSpacing(ruler.tick_spacing_mm * static_cast<double>(last));
    page->SetAxisRow(truth.camera.cy());
    QVERIFY2(page->FindLines(), qPrintable(page->last_error()));
    const calib::RasterCalibration& r = *page->calibration();
    const double worst = MaxAngleErrorDeg(r.raster.elevation_angles_deg, truth.raster->elevation_angles_deg);
    QVERIFY(r.ruler_camera.has_value());
    qInfo("ruler: ticks %d..%zu (rows %.1f, %.1f), %zu lines, worst angle error %.4f deg, implied f %.1f px (true %.1f)",
          wall.first_tick, wall.first_tick + last, wall.tick_rows_px[0], wall.tick_rows_px[last],
          r.raster.elevation_angles_deg.size(), worst, r.ruler_camera->fx(), truth.camera.fx());
    QCOMPARE(r.raster.elevation_angles_deg.size(), truth.raster->elevation_angles_deg.size());
    QVERIFY(worst < 0.15);
    QVERIFY(std::abs(r.ruler_camera->fx() / truth.camera.fx() - 1.0) < 0.01);
    test::SaveScreenshot(wizard, "wizard_ruler_wall");
    wizard->next();
    QCOMPARE(wizard->currentId(), static_cast<int>(CalibrationWizard::kSavePage));
    const fs::path rig_path = scratch_ / "rig_ruler.yml";
    wizard->save()->SetOutputPath(QString::fromStdString(rig_path.string()));
    test::SaveScreenshot(wizard, "wizard_ruler_save");
    Finish(wizard);
    QVERIFY(fs::exists(rig_path));
    QTRY_COMPARE(window_->rig_path(), QString::fromStdString(rig_path.string()));
    QCOMPARE(window_->rig().raster->elevation_angles_deg.size(), truth.raster->elevation_angles_deg.size());
  }

  void badCameraFileIsRefused() {
    const fs::path bad = scratch_ / "broken_camera.yml";
    {
      std::ofstream out(bad);
      out << "%YAML:1.0\n---\nimage_width: banana\n";
    }
    CalibrationWizard* wizard = OpenWizard();
    QVERIFY(wizard);
    wizard->intro()->SetPath(CalibrationPath::kCameraFile);
    wizard->intro()->SetCameraFile(QString::fromStdString(bad.string()));
    wizard->next();
    QCOMPARE(wizard->currentId(), static_cast<int>(CalibrationWizard::kIntroPage));  // stays
    auto* box = wizard->findChild<QMessageBox*>(QStringLiteral("wizardProblemBox"));
    QVERIFY(box);
    qInfo("camera file error: %s", qPrintable(box->informativeText()));
    QVERIFY(box->informativeText().contains(QStringLiteral("broken_camera.yml")));
    box->close();
    wizard->reject();
  }
};

LASERSNAP_GUI_TEST_MAIN(CalibrationWizardTest)
#include "calibration_wizard_test.moc"
