// QtTest of lasersnap-studio's main window under a real X server (Xvfb) with real VTK
// rendering (Mesa llvmpipe): open a simulated pair, reconstruct on the worker thread, check the
// viewport against the library's own result, switch overlays and render modes, pick a 3D point
// and compare it with the analytic scene, change parameters (only the later stages re-run),
// export, show library errors as dialogs, cancel within half a second, close while a job runs.
#include <QAction>
#include <QCheckBox>
#include <QComboBox>
#include <QDoubleSpinBox>
#include <QLabel>
#include <QMessageBox>
#include <QMouseEvent>
#include <QProgressBar>
#include <QSignalSpy>
#include <QSpinBox>
#include <QTabWidget>
#include <QTest>
#include <QTimer>

#include <QVTKOpenGLNativeWidget.h>

#include <chrono>
#include <filesystem>
#include <memory>

#include "gui_test_util.h"
#include "image_convert.h"
#include "lasersnap/core/reconstruction.h"
#include "lasersnap/io/image_io.h"
#include "lasersnap/io/mesh_io.h"
#include "lasersnap/io/rig_file.h"
#include "lasersnap/sim/evaluate.h"
#include "lasersnap/sim/raster_render.h"
#include "lasersnap/sim/scene.h"
#include "capture_panel.h"
#include "main_window.h"
#include "parameters_panel.h"

namespace fs = std::filesystem;
using namespace lasersnap;
using namespace lasersnap::gui;

namespace {

double MsSince(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}

// Fraction of pixels that differ by more than `tol` in any channel.
double ImageDifference(const QImage& a, const QImage& b, int tol = 24) {
  if (a.size() != b.size() || a.isNull()) return 1.0;
  const QImage x = a.convertToFormat(QImage::Format_RGB32), y = b.convertToFormat(QImage::Format_RGB32);
  long differ = 0;
  for (int r = 0; r < x.height(); ++r) {
    const QRgb* p = reinterpret_cast<const QRgb*>(x.constScanLine(r));
    const QRgb* q = reinterpret_cast<const QRgb*>(y.constScanLine(r));
    for (int c = 0; c < x.width(); ++c) {
      if (std::abs(qRed(p[c]) - qRed(q[c])) > tol || std::abs(qGreen(p[c]) - qGreen(q[c])) > tol ||
          std::abs(qBlue(p[c]) - qBlue(q[c])) > tol) {
        ++differ;
      }
    }
  }
  return static_cast<double>(differ) / (x.width() * x.height());
}

}  // namespace

class MainWindowTest : public QObject {
  Q_OBJECT

 private:
  fs::path scratch_;
  fs::path pair_dir_;
  fs::path big_pair_dir_;
  Rig rig_;
  cv::Mat laser_, texture_;
  ReconstructionResult reference_;
  std::unique_ptr<sim::Scene> scene_;
  std::unique_ptr<MainWindow> window_;

  // Waits for the outcome of the job started last (earlier, cancelled jobs may report first).
  JobOutcome WaitForJob(MainWindow* w, QSignalSpy& spy, int timeout_ms = 30000) {
    QElapsedTimer timer;
    timer.start();
    while (timer.elapsed() < timeout_ms) {
      while (!spy.isEmpty()) {
        const JobOutcome outcome = spy.takeFirst().at(0).value<JobOutcome>();
        if (outcome.job_id == w->last_job_id() && !w->IsBusy()) return outcome;
      }
      spy.wait(std::max<int>(1, timeout_ms - static_cast<int>(timer.elapsed())));
    }
    qWarning("no job finished within %d ms", timeout_ms);
    return {};
  }

 private slots:
  void initTestCase() {
    scratch_ = fs::temp_directory_path() / ("lasersnap_gui_main_" + std::to_string(::getpid()));
    fs::create_directories(scratch_);
    pair_dir_ = scratch_ / "head";
    rig_ = MakePrototypeRig();
    scene_ = sim::MakeScene("head");
    sim::ImagingOptions imaging = sim::RealisticImaging();
    imaging.supersample = 2;
    auto t0 = std::chrono::steady_clock::now();
    const sim::RasterShot shot = sim::RenderRasterShot(*scene_, rig_, imaging);
    sim::WriteRasterShot(shot, pair_dir_);
    qInfo("rendered the 640x480 head pair in %.0f ms", MsSince(t0));

    // What the library itself makes of the pair: the GUI must show exactly this.
    laser_ = PrepareImageForRig(ReadImageBgr(pair_dir_ / "laser.png", "laser"), rig_, "laser");
    texture_ = PrepareImageForRig(ReadImageBgr(pair_dir_ / "texture.png", "texture"), rig_, "texture");
    t0 = std::chrono::steady_clock::now();
    try {
      reference_ = Reconstruct(laser_, texture_, ReadRigFile(pair_dir_ / "rig.yml"), ReconstructionOptions{});
    } catch (const std::exception& e) {
      QFAIL(e.what());
    }
    qInfo("direct Reconstruct: %.0f ms, %d lines, %zu faces", MsSince(t0), reference_.num_lines_found,
          reference_.mesh.NumFaces());
    QVERIFY(reference_.mesh.NumFaces() > 1000);
    const sim::PointErrorStats mesh_err =
        sim::EvaluatePointsAgainstScene(reference_.mesh.vertices_mm, *scene_, 4.0, false);
    qInfo("mesh vertices vs the true head: rms %.2f mm, median %.2f mm, %zu of %zu over 4 mm",
          mesh_err.rms_mm, mesh_err.median_mm, mesh_err.num_over_threshold, mesh_err.count);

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

  void opensFolderAndReconstructs() {
    QSignalSpy spy(window_.get(), &MainWindow::jobFinished);
    const auto t0 = std::chrono::steady_clock::now();
    QVERIFY(window_->OpenFolder(QString::fromStdString(pair_dir_.string())));
    QCOMPARE(window_->rig_path(), QString::fromStdString((pair_dir_ / "rig.yml").string()));
    QVERIFY(window_->IsBusy());  // the work runs on the worker, the call returned at once
    QVERIFY(window_->progress_bar()->isVisible());
    const JobOutcome outcome = WaitForJob(window_.get(), spy);
    qInfo("GUI reconstruction finished %.0f ms after opening (job %.0f ms)", MsSince(t0), outcome.elapsed_ms);
    QVERIFY2(outcome.error.isEmpty(), qPrintable(outcome.error));
    QVERIFY(!outcome.cancelled);
    QVERIFY(outcome.result);
    QVERIFY(!window_->progress_bar()->isVisible());

    // The viewport holds the library's mesh, cell for cell.
    MeshViewport* viewport = window_->viewport();
    QCOMPARE(viewport->NumCells(), static_cast<long long>(reference_.mesh.NumFaces()));
    QCOMPARE(viewport->NumPoints(), static_cast<long long>(reference_.mesh.NumVertices()));
    QVERIFY(viewport->HasTexture());
    qInfo("viewport: %lld cells, %lld points", viewport->NumCells(), viewport->NumPoints());

    // Every stage's overlay holds the stage's output.
    ImageView* view = window_->laser_view();
    QCOMPARE(view->OverlayElementCount(Overlay::kPeaks), static_cast<int>(reference_.peaks.Count()));
    QCOMPARE(view->OverlayElementCount(Overlay::kSegments), static_cast<int>(reference_.segments.size()));
    QCOMPARE(view->OverlayElementCount(Overlay::kReferenceColumn), reference_.labelling.reference_column >= 0 ? 1 : 0);
    QCOMPARE(view->OverlayElementCount(Overlay::kFilled), static_cast<int>(reference_.filled.size()));
    QCOMPARE(view->OverlayElementCount(Overlay::kOutliers), static_cast<int>(reference_.cleanup.removed.size()));
    int shadows = 0, rims = 0;
    for (const auto& column : reference_.peaks.columns) {
      for (size_t k = 0; k + 1 < column.size(); ++k) {
        shadows += column[k].shadow_below || column[k].flank_below;
        rims += column[k].rim_below && !column[k].shadow_below && !column[k].flank_below;
      }
    }
    QCOMPARE(view->OverlayElementCount(Overlay::kShadows), shadows);
    QCOMPARE(view->OverlayElementCount(Overlay::kRims), rims);
    QVERIFY(rims > 0);  // the head's nose, lips and cheeks
    qInfo("overlays: %d peaks, %d segments, %d filled, %d outliers",
          view->OverlayElementCount(Overlay::kPeaks), view->OverlayElementCount(Overlay::kSegments),
          view->OverlayElementCount(Overlay::kFilled), view->OverlayElementCount(Overlay::kOutliers));
  }

  void switchesOverlays() {
    window_->tabs()->setCurrentIndex(MainWindow::kLaserTab);
    ImageView* view = window_->laser_view();
    for (int i = 0; i < kNumOverlays; ++i) {
      if (window_->overlay_action(static_cast<Overlay>(i))->isChecked()) {
        window_->overlay_action(static_cast<Overlay>(i))->trigger();
      }
      QVERIFY(!view->IsOverlayVisible(static_cast<Overlay>(i)));
    }
    view->ZoomBy(1.01);  // a zoom at which nothing is cached yet
    QApplication::processEvents();
    const QImage all_off = view->grab().toImage();
    // Each overlay alone changes the picture (when it has anything to draw); its first paint
    // at this zoom is timed.
    double first_paint_ms = 0.0;
    for (int i = 0; i < kNumOverlays; ++i) {
      const auto overlay = static_cast<Overlay>(i);
      window_->overlay_action(overlay)->trigger();
      QVERIFY(view->IsOverlayVisible(overlay));
      QApplication::processEvents();
      const auto t_one = std::chrono::steady_clock::now();
      const QImage alone = view->grab().toImage();
      const double ms = MsSince(t_one);
      first_paint_ms += ms;
      const double d = ImageDifference(alone, all_off, 16);
      qInfo("  %s alone: %.3f%% of pixels, painted in %.1f ms", OverlayName(overlay), 100 * d, ms);
      if (view->OverlayElementCount(overlay) > 0) QVERIFY2(d > 0.0, OverlayName(overlay));
      window_->overlay_action(overlay)->trigger();
      QVERIFY(!view->IsOverlayVisible(overlay));
    }
    for (int i = 0; i < kNumOverlays; ++i) window_->overlay_action(static_cast<Overlay>(i))->trigger();
    QApplication::processEvents();
    auto t_paint = std::chrono::steady_clock::now();
    const QImage all_on = view->grab().toImage();
    const double repaint_ms = MsSince(t_paint);
    const double diff_all = ImageDifference(all_on, all_off);
    qInfo("overlays on vs off: %.1f%% of the view's pixels differ; first paints %.1f ms in all, "
          "repaint of all %.1f ms", 100 * diff_all, first_paint_ms, repaint_ms);
    QVERIFY(diff_all > 0.02);
    QVERIFY(first_paint_ms < 300.0);  // the window must not stall on its overlays
    QVERIFY(repaint_ms < 150.0);
    view->FitToWindow();
    test::SaveScreenshot(window_.get(), "main_laser_overlays");
    // Peaks off and the rest on, zoomed in on the nose, for a readable close-up.
    for (int i = 0; i < kNumOverlays; ++i) window_->overlay_action(static_cast<Overlay>(i))->setChecked(i != 0);
    QVERIFY(!view->IsOverlayVisible(Overlay::kPeaks));
    QVERIFY(view->IsOverlayVisible(Overlay::kSegments));
    view->ZoomBy(2.5);
    view->centerOn(QPointF(320, 300));
    test::SaveScreenshot(window_.get(), "main_laser_overlays_zoom");
    for (int i = 0; i < kNumOverlays; ++i) window_->overlay_action(static_cast<Overlay>(i))->setChecked(true);
    view->FitToWindow();
  }

  void showsTextureTab() {
    window_->tabs()->setCurrentIndex(MainWindow::kTextureTab);
    QVERIFY(window_->texture_view()->HasImage());
    test::SaveScreenshot(window_.get(), "main_texture");
  }

  void rendersAndPicksIn3D() {
    window_->tabs()->setCurrentIndex(MainWindow::k3DTab);
    MeshViewport* viewport = window_->viewport();
    window_->render_mode_action(RenderMode::kTextured)->trigger();
    QTest::qWait(100);
    const QImage textured = viewport->GrabFrame();
    QVERIFY(test::NonUniformFraction(textured) > 0.05);
    test::SaveScreenshot(window_.get(), "main_3d_textured");

    for (RenderMode mode : {RenderMode::kShaded, RenderMode::kWireframe, RenderMode::kPoints}) {
      window_->render_mode_action(mode)->trigger();
      QCOMPARE(viewport->render_mode(), mode);
      const QImage frame = viewport->GrabFrame();
      const double d = ImageDifference(frame, textured);
      qInfo("render mode %d differs from textured in %.1f%% of pixels", static_cast<int>(mode), 100 * d);
      QVERIFY(d > 0.01);
    }
    window_->render_mode_action(RenderMode::kShaded)->trigger();
    window_->silhouette_action()->setChecked(true);
    const QImage with_silhouette = viewport->GrabFrame();
    qInfo("silhouette: %lld line cells", viewport->NumSilhouetteLines());
    QVERIFY(viewport->NumSilhouetteLines() > 50);
    // From the side the silhouette shows the profile (nose, lips, chin), as in Figure 11.
    viewport->Orbit(60.0, 10.0);
    test::SaveScreenshot(window_.get(), "main_3d_silhouette");
    viewport->ResetView();
    window_->silhouette_action()->setChecked(false);
    QVERIFY(ImageDifference(viewport->GrabFrame(), with_silhouette) > 0.001);
    window_->render_mode_action(RenderMode::kTextured)->trigger();

    // Picking: aim at the centres of faces whose vertices are accurately reconstructed
    // (projected into the view; a vertex itself may lie on the mesh's border, where the pixel
    // it rounds to can miss the surface); the pick must land on the surface there and agree
    // with the analytic head.
    QVTKOpenGLNativeWidget* vtk = viewport->vtk_widget();
    const QPoint centre(vtk->width() / 2, vtk->height() / 2);
    const Mesh& mesh = window_->result()->mesh;
    std::vector<double> pick_to_vertex, pick_to_truth;
    cv::Vec3f last_pick;
    QPoint last_pos;
    for (size_t i = 0; i < mesh.NumFaces() && pick_to_vertex.size() < 25; i += 397) {
      const cv::Vec3i& f = mesh.faces[i];
      const std::vector<cv::Vec3f> corners = {mesh.vertices_mm[f[0]], mesh.vertices_mm[f[1]], mesh.vertices_mm[f[2]]};
      if (sim::EvaluatePointsAgainstScene(corners, *scene_, 4.0, false).max_mm > 1.0) continue;
      const cv::Vec3f v = (corners[0] + corners[1] + corners[2]) / 3.0f;
      const QPointF at = viewport->WorldToWidget(cv::Vec3d(v[0], v[1], v[2]));
      const QPoint pos = at.toPoint();
      const auto picked = viewport->PickAt(pos);
      QVERIFY2(picked.has_value(), "nothing picked over a face of the mesh");
      const cv::Vec3f p((*picked)[0], (*picked)[1], (*picked)[2]);
      pick_to_vertex.push_back(cv::norm(p - v));
      pick_to_truth.push_back(sim::EvaluatePointsAgainstScene({p}, *scene_, 4.0, false).rms_mm);
      last_pick = p;
      last_pos = pos;
    }
    QVERIFY(pick_to_vertex.size() >= 10);
    std::sort(pick_to_vertex.begin(), pick_to_vertex.end());
    std::sort(pick_to_truth.begin(), pick_to_truth.end());
    const double median_vertex = pick_to_vertex[pick_to_vertex.size() / 2];
    const double median_truth = pick_to_truth[pick_to_truth.size() / 2];
    qInfo("%zu picks over faces: median %.2f mm from the face centre aimed at (max %.2f), median %.2f mm "
          "from the true surface", pick_to_vertex.size(), median_vertex, pick_to_vertex.back(), median_truth);
    QVERIFY(median_vertex < 2.0);
    QVERIFY(median_truth < 1.5);
    // Hovering shows the picked coordinate in the status bar, in mm.
    QMouseEvent move(QEvent::MouseMove, last_pos, vtk->mapToGlobal(last_pos), Qt::NoButton, Qt::NoButton, Qt::NoModifier);
    QApplication::sendEvent(vtk, &move);
    const QString text = window_->coordinate_label()->text();
    qInfo("status bar: %s", qPrintable(text));
    QVERIFY(text.contains(QStringLiteral("mm")));
    QVERIFY(text.contains(QString::number(last_pick[2], 'f', 1)));
    // Over the background corner nothing is picked.
    QVERIFY(!viewport->PickAt(QPoint(2, 2)).has_value());

    // Orbit with the mouse, then Reset View brings the first view back.
    const QImage before = viewport->GrabFrame();
    auto send = [vtk](QEvent::Type type, QPoint pos, Qt::MouseButton button, Qt::MouseButtons buttons) {
      QMouseEvent e(type, pos, vtk->mapToGlobal(pos), button, buttons, Qt::NoModifier);
      QApplication::sendEvent(vtk, &e);
    };
    send(QEvent::MouseButtonPress, centre, Qt::LeftButton, Qt::LeftButton);
    for (int k = 1; k <= 10; ++k) send(QEvent::MouseMove, centre + QPoint(15 * k, 4 * k), Qt::NoButton, Qt::LeftButton);
    send(QEvent::MouseButtonRelease, centre + QPoint(150, 40), Qt::LeftButton, Qt::NoButton);
    const QImage orbited = viewport->GrabFrame();
    const double moved = ImageDifference(orbited, before);
    qInfo("orbit changed %.1f%% of pixels", 100 * moved);
    QVERIFY(moved > 0.02);
    viewport->ResetView();
    const double back = ImageDifference(viewport->GrabFrame(), before);
    qInfo("after Reset View %.2f%% of pixels differ from the first view", 100 * back);
    QVERIFY(back < 0.01);
  }

  void changingParametersRerunsOnlyLaterStages() {
    ParametersPanel* panel = window_->parameters();
    QSignalSpy spy(window_.get(), &MainWindow::jobFinished);
    const int full_before = window_->finished_jobs(JobKind::kFull);

    // Fill holes off: only the stages after labelling.
    QVERIFY(panel->fill_holes_box()->isChecked());
    QTest::mouseClick(panel->fill_holes_box(), Qt::LeftButton, {}, QPoint(8, panel->fill_holes_box()->height() / 2));
    QVERIFY(!panel->fill_holes_box()->isChecked());
    JobOutcome outcome = WaitForJob(window_.get(), spy);
    QVERIFY2(outcome.error.isEmpty(), qPrintable(outcome.error));
    QCOMPARE(outcome.kind, JobKind::kFromLabels);
    QCOMPARE(window_->finished_jobs(JobKind::kFull), full_before);
    ReconstructionOptions no_holes;
    no_holes.holes.enabled = false;
    ReconstructionResult expected = reference_;
    ReconstructFromLabels(expected, texture_, rig_, no_holes);
    QVERIFY(window_->result()->filled.empty());
    QCOMPARE(window_->laser_view()->OverlayElementCount(Overlay::kFilled), 0);
    QCOMPARE(window_->viewport()->NumCells(), static_cast<long long>(expected.mesh.NumFaces()));
    qInfo("fill holes off: %zu faces (was %zu), job %.0f ms", expected.mesh.NumFaces(),
          reference_.mesh.NumFaces(), outcome.elapsed_ms);

    // Sampling step 4: also from labels, fewer cells.
    panel->sampling_step_box()->setValue(4);
    outcome = WaitForJob(window_.get(), spy);
    QCOMPARE(outcome.kind, JobKind::kFromLabels);
    ReconstructionOptions step4 = no_holes;
    step4.triangulation.sample_step_px = 4;
    ReconstructionResult expected4 = reference_;
    ReconstructFromLabels(expected4, texture_, rig_, step4);
    QCOMPARE(window_->viewport()->NumCells(), static_cast<long long>(expected4.mesh.NumFaces()));
    QVERIFY(expected4.mesh.NumFaces() < expected.mesh.NumFaces());
    qInfo("sampling step 4: %zu faces", expected4.mesh.NumFaces());

    // Line tracking off: the labelled segments change, so everything re-runs; no peak is
    // tracked and the mesh loses the rims the tracked lines gave it.
    QVERIFY(panel->track_lines_box()->isChecked());
    panel->track_lines_box()->setChecked(false);
    outcome = WaitForJob(window_.get(), spy);
    QVERIFY2(outcome.error.isEmpty(), qPrintable(outcome.error));
    QCOMPARE(outcome.kind, JobKind::kFull);
    QCOMPARE(window_->result()->num_tracked_peaks, size_t{0});
    QVERIFY(reference_.num_tracked_peaks > 0);
    qInfo("line tracking off: %lld cells", window_->viewport()->NumCells());
    panel->track_lines_box()->setChecked(true);
    outcome = WaitForJob(window_.get(), spy);
    QCOMPARE(outcome.kind, JobKind::kFull);
    QVERIFY(window_->result()->num_tracked_peaks > 0);

    // A fixed threshold: everything re-runs, with that threshold.
    panel->auto_threshold_box()->setChecked(false);
    outcome = WaitForJob(window_.get(), spy);
    panel->threshold_box()->setValue(40.0);
    outcome = WaitForJob(window_.get(), spy);
    while (!spy.isEmpty() || window_->IsBusy()) outcome = WaitForJob(window_.get(), spy);
    QCOMPARE(outcome.kind, JobKind::kFull);
    QCOMPARE(window_->result()->peaks.threshold_used, 40.0);
    QVERIFY(window_->finished_jobs(JobKind::kFull) > full_before);

    // Back to the defaults: the same mesh as at the start.
    panel->SetFrom(ReconstructionOptions{});
    window_->StartReconstruction();
    outcome = WaitForJob(window_.get(), spy);
    QCOMPARE(outcome.kind, JobKind::kFull);
    QCOMPARE(window_->viewport()->NumCells(), static_cast<long long>(reference_.mesh.NumFaces()));
    test::SaveScreenshot(window_.get(), "main_after_parameters");
  }

  void exportsMeshes() {
    const long long cells = window_->viewport()->NumCells();
    for (const char* name : {"export.obj", "export.ply", "export.stl"}) {
      const fs::path path = scratch_ / name;
      QVERIFY(window_->ExportMesh(QString::fromStdString(path.string())));
      QVERIFY(fs::exists(path));
      const Mesh read = ReadMesh(path);
      QCOMPARE(static_cast<long long>(read.NumFaces()), cells);
      if (path.extension() == ".obj") QVERIFY(read.HasTexcoords());
    }
    // A folder that does not exist: a readable dialog, no file, no crash.
    const fs::path bad = scratch_ / "no_such_folder" / "mesh.obj";
    QVERIFY(!window_->ExportMesh(QString::fromStdString(bad.string())));
    QVERIFY(!fs::exists(bad));
    QVERIFY(window_->error_box() != nullptr);
    QTRY_VERIFY(window_->error_box()->isVisible());
    qInfo("export error dialog: %s", qPrintable(window_->error_box()->informativeText()));
    QVERIFY(!window_->error_box()->informativeText().isEmpty());
    window_->error_box()->close();
  }

  void showsLibraryErrorsAsDialogs() {
    // Missing photo.
    QVERIFY(!window_->OpenPair(QString::fromStdString((scratch_ / "missing_laser.png").string()), QString()));
    QTRY_VERIFY(window_->error_box() && window_->error_box()->isVisible());
    QVERIFY(window_->error_box()->informativeText().contains(QStringLiteral("missing_laser.png")));
    test::SaveScreenshot(window_.get(), "main_error_dialog");
    window_->error_box()->close();
    QCOMPARE(window_->laser_image().cols, 640);  // the open pair is untouched

    // A photo of the wrong size for the rig.
    const fs::path small = scratch_ / "small_laser.png";
    WriteImageAtomically(cv::Mat(240, 320, CV_8UC3, cv::Scalar(0, 0, 0)), small);
    QVERIFY(!window_->OpenPair(QString::fromStdString(small.string()), QString()));
    qInfo("size mismatch: %s", qPrintable(window_->last_error()));
    QVERIFY(window_->last_error().contains(QStringLiteral("small_laser.png")));
    QTRY_VERIFY(window_->error_box() && window_->error_box()->isVisible());
    window_->error_box()->close();

    // A folder without a pair.
    const fs::path empty = scratch_ / "empty";
    fs::create_directories(empty);
    QVERIFY(!window_->OpenFolder(QString::fromStdString(empty.string())));
    window_->error_box()->close();

    // A photo without laser lines: the library says so (exit code 4), the window survives.
    const fs::path dark = scratch_ / "dark_laser.png";
    WriteImageAtomically(cv::Mat(480, 640, CV_8UC3, cv::Scalar(20, 20, 20)), dark);
    QSignalSpy spy(window_.get(), &MainWindow::jobFinished);
    QVERIFY(window_->OpenPair(QString::fromStdString(dark.string()), QString()));
    const JobOutcome outcome = WaitForJob(window_.get(), spy);
    qInfo("no lines: exit code %d, '%s'", outcome.exit_code, qPrintable(outcome.error));
    QCOMPARE(outcome.exit_code, static_cast<int>(ExitCode::kNothingToReconstruct));
    QTRY_VERIFY(window_->error_box() && window_->error_box()->isVisible());
    QCOMPARE(window_->error_box()->informativeText(), outcome.error);
    QCOMPARE(window_->viewport()->NumCells(), 0LL);
    window_->error_box()->close();
  }

  void cancelStopsWithinHalfASecond() {
    QSignalSpy spy(window_.get(), &MainWindow::jobFinished);
    QVERIFY(window_->OpenFolder(QString::fromStdString(pair_dir_.string())));
    WaitForJob(window_.get(), spy);
    QVERIFY(!window_->IsBusy());
    QTest::qWait(300);  // let the new photo and mesh paint

    // The window never freezes: a 10 ms timer keeps firing while a job runs and its result is
    // shown (overlays, mesh upload).
    {
      QElapsedTimer clock;
      qint64 last = 0, worst_gap = 0;
      QTimer ticker;
      ticker.setInterval(10);
      connect(&ticker, &QTimer::timeout, [&]() {
        worst_gap = std::max(worst_gap, clock.elapsed() - last);
        last = clock.elapsed();
      });
      clock.start();
      ticker.start();
      window_->StartReconstruction();
      WaitForJob(window_.get(), spy);
      QTest::qWait(300);
      ticker.stop();
      qInfo("event loop during a reconstruction and its display: longest gap %lld ms", worst_gap);
      const auto tm = std::chrono::steady_clock::now();
      window_->laser_view()->SetPeaks(window_->result()->peaks);
      window_->laser_view()->SetSegments(window_->result()->segments);
      window_->laser_view()->SetFilledSamples(window_->result()->filled);
      window_->laser_view()->SetRemovedOutliers(window_->result()->cleanup.removed);
      qInfo("  of which building the overlays: %.1f ms", MsSince(tm));
      QVERIFY(worst_gap < 500);
    }
    spy.clear();
    // The 640x480 pair takes ~15-40 ms now, too short to cancel at several moments: the cancel
    // runs use a 1600x1200 pair (the same rig scaled), whose reconstruction takes ~100-300 ms.
    big_pair_dir_ = scratch_ / "head_1600";
    {
      const Rig big = MakePrototypeRig(1600);
      sim::ImagingOptions imaging = sim::RealisticImaging();
      imaging.supersample = 1;
      sim::WriteRasterShot(sim::RenderRasterShot(*scene_, big, imaging), big_pair_dir_);
    }
    QVERIFY(window_->OpenFolder(QString::fromStdString(big_pair_dir_.string())));
    const JobOutcome big_outcome = WaitForJob(window_.get(), spy);
    QVERIFY(big_outcome.error.isEmpty());
    const long long big_faces = window_->viewport()->NumCells();
    qInfo("1600x1200 pair: %.0f ms, %lld faces", big_outcome.elapsed_ms, big_faces);
    // Let the window draw the big result first: under Xvfb's software GL its first render takes
    // longer than a whole job (measured 70 ms), and the first wait below would spend it there.
    QTest::qWait(300);
    spy.clear();
    int cancelled = 0;
    double worst_ms = 0.0;
    // Cancel at several moments: during each stage the job reaches.
    for (int delay_ms : {0, 15, 40, 80, 120, 200}) {
      window_->StartReconstruction();
      const int id = window_->last_job_id();
      QVERIFY(window_->IsWorkerRunning());
      QTest::qWait(delay_ms);
      if (!window_->IsWorkerRunning()) {  // this pair finished before that moment
        QTRY_VERIFY_WITH_TIMEOUT(!spy.isEmpty(), 2000);
        const JobOutcome done = spy.takeFirst().at(0).value<JobOutcome>();
        qInfo("the job finished within %d ms (%.1f ms, error '%s', cancelled %d)", delay_ms,
              done.elapsed_ms, qPrintable(done.error), done.cancelled ? 1 : 0);
        break;
      }
      const auto t0 = std::chrono::steady_clock::now();
      window_->cancel_action()->trigger();
      QTRY_VERIFY_WITH_TIMEOUT(!spy.isEmpty(), 2000);
      const double ms = MsSince(t0);
      const JobOutcome outcome = spy.takeFirst().at(0).value<JobOutcome>();
      QCOMPARE(outcome.job_id, id);
      if (!outcome.cancelled) {
        // The worker returned between the check above and the click: not a cancellation.
        qInfo("the job finished just before the cancel at %d ms", delay_ms);
        break;
      }
      qInfo("cancel after %d ms: stopped in %.1f ms (worker latency %.1f ms), cancelled=%d", delay_ms, ms,
            outcome.stop_latency_ms, outcome.cancelled ? 1 : 0);
      QVERIFY(outcome.cancelled);
      QVERIFY(ms < 500.0);
      worst_ms = std::max(worst_ms, ms);
      ++cancelled;
      QVERIFY(!window_->IsBusy());
      QVERIFY(!window_->progress_bar()->isVisible());
      // The result from before the cancelled run is still shown.
      QCOMPARE(window_->viewport()->NumCells(), big_faces);
    }
    qInfo("%d cancellations, slowest stop %.1f ms", cancelled, worst_ms);
    QVERIFY(cancelled >= 2);
    // Back to the 640x480 pair for the tests that follow.
    spy.clear();
    QVERIFY(window_->OpenFolder(QString::fromStdString(pair_dir_.string())));
    WaitForJob(window_.get(), spy);
    QCOMPARE(window_->viewport()->NumCells(), static_cast<long long>(reference_.mesh.NumFaces()));
  }

  void aCameraSizedPairIsShownWithItsOverlaysInPlace() {
    // A 2560x1920 pair is reconstructed at 1280x960 (ReconstructionOptions::max_working_width_px);
    // the overlays, in the working photo's pixels, are drawn over the full-size photo.
    const fs::path dir = scratch_ / "head_2560";
    {
      sim::ImagingOptions imaging = sim::RealisticImaging();
      imaging.supersample = 1;
      sim::WriteRasterShot(sim::RenderRasterShot(*scene_, MakePrototypeRig(2560), imaging), dir);
    }
    QSignalSpy spy(window_.get(), &MainWindow::jobFinished);
    QVERIFY(window_->OpenFolder(QString::fromStdString(dir.string())));
    const JobOutcome outcome = WaitForJob(window_.get(), spy);
    QVERIFY2(outcome.error.isEmpty(), qPrintable(outcome.error));
    const ReconstructionResult& r = *window_->result();
    QCOMPARE(r.working_scale, 0.5);
    QCOMPARE(r.peaks.image_size, cv::Size(1280, 960));
    ImageView* view = window_->laser_view();
    QCOMPARE(view->image_size(), QSize(2560, 1920));
    // The peaks' layer spans the full photo; the reference column sits at its photo column.
    const QRectF peaks = view->OverlayBounds(Overlay::kPeaks);
    QVERIFY2(std::abs(peaks.width() - 2560) < 2 && std::abs(peaks.height() - 1920) < 2,
             qPrintable(QStringLiteral("%1 x %2").arg(peaks.width()).arg(peaks.height())));
    const QRectF ref = view->OverlayBounds(Overlay::kReferenceColumn);
    QVERIFY2(std::abs(ref.center().x() - 2 * (r.labelling.reference_column + 0.5)) < 1.5,
             qPrintable(QStringLiteral("%1 vs column %2").arg(ref.center().x()).arg(r.labelling.reference_column)));
    QVERIFY(std::abs(ref.height() - 1920) < 4);
    QVERIFY(window_->viewport()->NumCells() > 5000);
    window_->tabs()->setCurrentIndex(MainWindow::kLaserTab);
    view->FitToWindow();
    view->ZoomBy(6.0);
    view->centerOn(1150, 1000);  // the nose's left flank
    QTest::qWait(100);
    test::SaveScreenshot(window_.get(), "main_laser_overlays_camera_size");
    // Back to the 640x480 pair for the tests that follow.
    spy.clear();
    QVERIFY(window_->OpenFolder(QString::fromStdString(pair_dir_.string())));
    WaitForJob(window_.get(), spy);
  }

  void saysWhenTheLaserIsOverexposed() {
    // The realistic head clips none of its peaks, and the summary says nothing of it.
    QVERIFY(!window_->parameters()->summary_label()->text().contains(QStringLiteral("overexposed")));
    // A laser four times too bright clips a fifth to a half of the ball's line peaks: the
    // summary of the last reconstruction says so, beside the counts.
    sim::ImagingOptions imaging = sim::RealisticImaging();
    imaging.supersample = 2;
    imaging.laser_peak = 900;
    const fs::path bright = scratch_ / "bright";
    sim::WriteRasterShot(sim::RenderRasterShot(*sim::MakeScene("sphere"), rig_, imaging), bright);
    QSignalSpy spy(window_.get(), &MainWindow::jobFinished);
    QVERIFY(window_->OpenFolder(QString::fromStdString(bright.string())));
    const JobOutcome outcome = WaitForJob(window_.get(), spy);
    QVERIFY2(outcome.error.isEmpty(), qPrintable(outcome.error));
    QVERIFY(outcome.result && outcome.result->peaks.Overexposed());
    const QString summary = window_->parameters()->summary_label()->text();
    QVERIFY2(summary.contains(QStringLiteral("The laser is overexposed")), qPrintable(summary));
    QVERIFY(window_->viewport()->NumCells() > 1000);  // the mesh is still made and shown
    spy.clear();
    QVERIFY(window_->OpenFolder(QString::fromStdString(pair_dir_.string())));
    WaitForJob(window_.get(), spy);
  }

  void movesAShiftedTexturePhotoOntoTheLaserPhoto() {
    // A hand-held pair: the camera turned between the shots, and the texture photo sees the
    // head 4 px further right and 3 px lower (the principal point moved by that much).
    sim::ImagingOptions imaging = sim::RealisticImaging();
    imaging.supersample = 2;
    const auto head = sim::MakeScene("head");
    const fs::path shaken = scratch_ / "shaken";
    sim::WriteRasterShot(sim::RenderRasterShot(*head, rig_, imaging), shaken);
    Rig moved = rig_;
    moved.camera.camera_matrix(0, 2) += 4;
    moved.camera.camera_matrix(1, 2) += 3;
    imaging.seed += 1000;
    WriteImageAtomically(sim::RenderRasterShot(*head, moved, imaging).texture_bgr, shaken / "texture.png");
    QSignalSpy spy(window_.get(), &MainWindow::jobFinished);
    QVERIFY(window_->OpenFolder(QString::fromStdString(shaken.string())));
    JobOutcome outcome = WaitForJob(window_.get(), spy);
    QVERIFY2(outcome.error.isEmpty(), qPrintable(outcome.error));
    QVERIFY(outcome.result && outcome.result->texture_alignment.applied);
    QVERIFY(std::abs(outcome.result->texture_alignment.shift_px.x - 4) < 0.2);
    QVERIFY(std::abs(outcome.result->texture_alignment.shift_px.y - 3) < 0.2);
    const QString summary = window_->parameters()->summary_label()->text();
    QVERIFY2(summary.contains(QStringLiteral("The texture photo was moved by (-")), qPrintable(summary));
    // The Texture Photo tab and the 3D view show the moved photo, the one the mesh's texture
    // coordinates point into, not the photo as taken.
    QVERIFY(window_->shown_texture_image().data == outcome.result->mesh.texture_bgr.data);
    QVERIFY(window_->shown_texture_image().data != window_->texture_image().data);
    // Unticked, the photo is taken as it is, and the whole run starts over.
    ParametersPanel* panel = window_->parameters();
    QVERIFY(panel->align_texture_box()->isChecked());
    panel->align_texture_box()->setChecked(false);
    outcome = WaitForJob(window_.get(), spy);
    QCOMPARE(outcome.kind, JobKind::kFull);
    QVERIFY(!window_->result()->texture_alignment.applied);
    QVERIFY(!panel->summary_label()->text().contains(QStringLiteral("texture photo was moved")));
    QVERIFY(window_->shown_texture_image().data == window_->texture_image().data);
    panel->align_texture_box()->setChecked(true);
    outcome = WaitForJob(window_.get(), spy);
    QVERIFY(window_->result()->texture_alignment.applied);
    spy.clear();
    QVERIFY(window_->OpenFolder(QString::fromStdString(pair_dir_.string())));
    outcome = WaitForJob(window_.get(), spy);
    // The still pair is not moved.
    QVERIFY(!window_->result()->texture_alignment.applied);
  }

  void captureDockTakesAndOpensAPair() {
    // The simulated camera + raster controller of hw/capture.h, wired by their flash signal.
    CapturePanel* panel = window_->capture_panel();
    QVERIFY(panel);
    const fs::path out = scratch_ / "captures";
    fs::create_directories(out);
    panel->SetCamera(QStringLiteral("sim"));
    panel->SetController(QStringLiteral("sim"));
    panel->SetScene(QStringLiteral("sphere"));
    panel->SetOutputFolder(QString::fromStdString(out.string()));
    QSignalSpy captured(panel, &CapturePanel::pairCaptured);
    QSignalSpy jobs(window_.get(), &MainWindow::jobFinished);
    const auto t0 = std::chrono::steady_clock::now();
    panel->StartCapture();
    QVERIFY(panel->IsBusy());
    QTRY_VERIFY_WITH_TIMEOUT(!captured.isEmpty() || !panel->last_error().isEmpty(), 30000);
    QVERIFY2(panel->last_error().isEmpty(), qPrintable(panel->last_error()));
    const QString laser = captured.at(0).at(0).toString();
    qInfo("captured %s in %.0f ms", qPrintable(laser), MsSince(t0));
    QVERIFY(fs::exists(QStringToPath(laser)));
    QVERIFY(fs::exists(QStringToPath(captured.at(0).at(1).toString())));
    // The pair opened and reconstructs.
    const JobOutcome outcome = WaitForJob(window_.get(), jobs);
    QVERIFY2(outcome.error.isEmpty(), qPrintable(outcome.error));
    QVERIFY(window_->viewport()->NumCells() > 1000);
    qInfo("captured sphere: %lld cells", window_->viewport()->NumCells());
  }

  void closingWhileAJobRunsExitsCleanly() {
    auto window = std::make_unique<MainWindow>();
    window->resize(1280, 800);
    window->show();
    QVERIFY(QTest::qWaitForWindowExposed(window.get()));
    QVERIFY(window->OpenFolder(QString::fromStdString(pair_dir_.string())));
    QVERIFY(window->IsWorkerRunning());
    const auto t0 = std::chrono::steady_clock::now();
    QVERIFY(window->close());
    const double close_ms = MsSince(t0);
    QVERIFY(!window->IsWorkerRunning());  // closeEvent waited for the worker to return
    window.reset();  // destroying the window with its job object must not hang or crash
    const double total_ms = MsSince(t0);
    qInfo("close while running: closeEvent %.1f ms, close + destroy %.1f ms", close_ms, total_ms);
    QVERIFY(total_ms < 1000.0);
    QApplication::processEvents();  // late queued progress of the dead job must go nowhere
  }
};

LASERSNAP_GUI_TEST_MAIN(MainWindowTest)
#include "main_window_test.moc"
