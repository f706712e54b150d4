// QtTest of the studio's turntable dock (issue 7) under a real X server (Xvfb) with real VTK
// rendering: a small virtual-turntable scan is rendered to a folder (sim/turntable_render.h),
// the dock finds its rig, processes it on the worker thread, shows the merged cloud and then
// the mesh in the 3D view; the test checks what VTK holds (vertex count against the library's
// own result, no boundary or non-manifold edge, vertices on the true object), exports STL /
// PLY / OBJ through File > Export, shows library errors as dialogs, cancels, and runs a
// "Scan with hardware" with the simulated board (on a pty) and the simulated camera,
// including a board that stops answering.
#include "turntable_panel.h"

#include <QVTKOpenGLNativeWidget.h>
#include <vtkActor.h>
#include <vtkActorCollection.h>
#include <vtkFeatureEdges.h>
#include <vtkMapper.h>
#include <vtkNew.h>
#include <vtkPolyData.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkRendererCollection.h>

#include <QAction>
#include <QComboBox>
#include <QDockWidget>
#include <QLabel>
#include <QLineEdit>
#include <QMessageBox>
#include <QProgressBar>
#include <QPushButton>
#include <QSignalSpy>
#include <QTabWidget>
#include <QTest>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "gui_test_util.h"
#include "image_convert.h"
#include "lasersnap/io/mesh_io.h"
#include "lasersnap/io/rig_file.h"
#include "lasersnap/sim/turntable_render.h"
#include "lasersnap/turntable/scan.h"
#include "lasersnap/turntable/surface.h"
#include "main_window.h"

namespace fs = std::filesystem;
using namespace lasersnap;
using namespace lasersnap::gui;

namespace {

double MsSince(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}

size_t CountFiles(const fs::path& dir) {
  if (!fs::exists(dir)) return 0;
  size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir)) n += e.is_regular_file() ? 1 : 0;
  return n;
}

// What the viewport's mesh actor renders (the mapper's input), read through VTK itself.
vtkPolyData* ShownPolyData(MeshViewport* viewport) {
  vtkRenderer* renderer =
      viewport->vtk_widget()->renderWindow()->GetRenderers()->GetFirstRenderer();
  vtkActorCollection* actors = renderer->GetActors();
  actors->InitTraversal();
  vtkActor* mesh_actor = actors->GetNextActor();  // added first; the silhouette comes second
  if (mesh_actor == nullptr || mesh_actor->GetMapper() == nullptr) return nullptr;
  mesh_actor->GetMapper()->Update();
  return vtkPolyData::SafeDownCast(mesh_actor->GetMapper()->GetInputAsDataSet());
}

// Fraction of pixels that differ by more than `tol` in any channel.
double ImageDifference(const QImage& a, const QImage& b, int tol = 24) {
  if (a.size() != b.size() || a.isNull()) return 1.0;
  const QImage x = a.convertToFormat(QImage::Format_RGB32),
               y = b.convertToFormat(QImage::Format_RGB32);
  long differ = 0;
  for (int r = 0; r < x.height(); ++r) {
    for (int c = 0; c < x.width(); ++c) {
      const QRgb p = x.pixel(c, r), q = y.pixel(c, r);
      differ += (std::abs(qRed(p) - qRed(q)) > tol || std::abs(qGreen(p) - qGreen(q)) > tol ||
                 std::abs(qBlue(p) - qBlue(q)) > tol)
                    ? 1
                    : 0;
    }
  }
  return static_cast<double>(differ) / (static_cast<double>(x.width()) * x.height());
}

struct EdgeCounts {
  long long boundary = 0, non_manifold = 0;
};
// VTK's own topology check of what is shown: edges used by one face / by three or more.
EdgeCounts CountOpenEdges(vtkPolyData* poly) {
  EdgeCounts c;
  for (int pass = 0; pass < 2; ++pass) {
    vtkNew<vtkFeatureEdges> edges;
    edges->SetInputData(poly);
    edges->FeatureEdgesOff();
    edges->ManifoldEdgesOff();
    edges->SetBoundaryEdges(pass == 0);
    edges->SetNonManifoldEdges(pass == 1);
    edges->Update();
    (pass == 0 ? c.boundary : c.non_manifold) = edges->GetOutput()->GetNumberOfLines();
  }
  return c;
}

}  // namespace

class TurntablePanelTest : public QObject {
  Q_OBJECT

 private:
  fs::path scratch_;
  fs::path scan_dir_;  // scan_dir_/frames/*.png, scan_dir_/rig.yml
  std::unique_ptr<sim::VirtualTurntable> tt_;
  Mesh reference_;
  std::unique_ptr<MainWindow> window_;
  static constexpr int kFrames = 90;

  TurntablePanel* panel() const { return window_->turntable_panel(); }

  TurntableOutcome WaitForScan(QSignalSpy& spy, int timeout_ms = 25000) {
    QElapsedTimer timer;
    timer.start();
    while (timer.elapsed() < timeout_ms) {
      while (!spy.isEmpty()) {
        const auto outcome = spy.takeFirst().at(0).value<TurntableOutcome>();
        if (outcome.job_id == panel()->job()->last_job_id() && !panel()->IsBusy()) return outcome;
      }
      spy.wait(std::max<int>(1, timeout_ms - static_cast<int>(timer.elapsed())));
    }
    qWarning("no turntable job finished within %d ms", timeout_ms);
    return {};
  }

  void CloseErrorBox() {
    if (window_->error_box()) window_->error_box()->close();
    QApplication::processEvents();
  }

 private slots:
  void initTestCase() {
    scratch_ =
        fs::temp_directory_path() / ("lasersnap_gui_turntable_" + std::to_string(::getpid()));
    scan_dir_ = scratch_ / "vase";
    fs::create_directories(scan_dir_ / "frames");
    // A small virtual scan: 90 frames of 320x240 (4-degree steps), laser 0, realistic noise.
    // (Fewer frames leave the laser lines farther apart than the 3-mm wrap alpha: the wrap
    // stays watertight but gets handles, 36 frames: Euler characteristic -28.)
    sim::VirtualTurntableOptions o;
    o.image_size = cv::Size(320, 240);
    o.num_frames = kFrames;
    tt_ = std::make_unique<sim::VirtualTurntable>(sim::MakeVirtualTurntable(o));
    auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < kFrames; ++k) {
      char name[32];
      std::snprintf(name, sizeof name, "frame_%03d.png", k);
      cv::imwrite((scan_dir_ / "frames" / name).string(),
                  sim::RenderTurntableFrame(*tt_, k, 0, sim::RealisticTurntableImaging()));
    }
    WriteRigFile(tt_->rig, scan_dir_ / "rig.yml");
    qInfo("rendered %d frames of 320x240 in %.0f ms", kFrames, MsSince(t0));

    window_ = std::make_unique<MainWindow>();
    window_->resize(1280, 800);
    window_->show();
    QVERIFY(QTest::qWaitForWindowExposed(window_.get()));
    QVERIFY(panel() != nullptr);
    QVERIFY(window_->turntable_dock() != nullptr);
    window_->turntable_dock()->show();
    window_->turntable_dock()->raise();

    // What the library itself makes of the folder with the panel's default options.
    t0 = std::chrono::steady_clock::now();
    try {
      const auto frames = turntable::ListFrameFiles(scan_dir_ / "frames", "frames");
      reference_ = turntable::ScanFromFiles(frames, {}, tt_->rig, panel()->CurrentOptions()).mesh;
    } catch (const std::exception& e) {
      QFAIL(e.what());
    }
    qInfo("direct ScanFromFiles: %.0f ms, %zu vertices, %zu faces", MsSince(t0),
          reference_.NumVertices(), reference_.NumFaces());
    QVERIFY(reference_.NumFaces() > 500);
  }

  void cleanupTestCase() {
    window_.reset();
    std::error_code ec;
    fs::remove_all(scratch_, ec);
  }

  void findsTheRigNextToTheFrames() {
    QVERIFY(panel()->SetFramesFolder(QString::fromStdString((scan_dir_ / "frames").string())));
    const TurntableFolder f =
        DetectTurntableFolder(QString::fromStdString((scan_dir_ / "frames").string()));
    QCOMPARE(f.num_frames, kFrames);
    QVERIFY(!f.per_laser_folders);
    QVERIFY(f.color_dir.isEmpty());
    QCOMPARE(
        QFileInfo(f.rig_path).canonicalFilePath(),
        QFileInfo(QString::fromStdString((scan_dir_ / "rig.yml").string())).canonicalFilePath());
    QVERIFY(panel()
                ->findChild<QLabel*>(QStringLiteral("turntableFound"))
                ->text()
                .contains(QStringLiteral("%1 frames</b>").arg(kFrames)));
    QVERIFY(panel()->run_button()->isEnabled());
    QVERIFY(!panel()->cancel_button()->isEnabled());
  }

  void processesFramesIntoAWatertightMeshInTheViewport() {
    QSignalSpy done(panel(), &TurntablePanel::jobFinished);
    // What the viewport holds when the cloud arrives (the window's slot runs first).
    long long cloud_points = -1, cloud_cells = -1;
    size_t cloud_size = 0;
    QImage cloud_frame;
    auto conn =
        connect(panel(), &TurntablePanel::cloudReady, this, [&](std::shared_ptr<const Mesh> cloud) {
          cloud_size = cloud->NumVertices();
          cloud_points = window_->viewport()->NumPoints();
          cloud_cells = window_->viewport()->NumCells();
          // Rendered now, without running the event loop (the mesh may be on its way).
          cloud_frame = window_->viewport()->GrabFrame();
        });
    panel()->source_tabs()->setCurrentIndex(TurntablePanel::kFramesTab);
    window_->tabs()->setCurrentIndex(MainWindow::k3DTab);
    QTest::qWait(100);
    const QImage empty_frame = window_->viewport()->GrabFrame();
    QCOMPARE(window_->viewport()->NumPoints(), 0LL);
    const auto t0 = std::chrono::steady_clock::now();
    QTest::mouseClick(panel()->run_button(), Qt::LeftButton);  // the real button
    QVERIFY(panel()->IsBusy());  // the click returned at once: the work is on the worker
    QVERIFY(panel()->cancel_button()->isEnabled());
    QVERIFY(!panel()->run_button()->isEnabled());
    QVERIFY(!panel()->findChild<QComboBox*>(QStringLiteral("turntableSurface"))->isEnabled());
    const TurntableOutcome outcome = WaitForScan(done);
    disconnect(conn);
    QVERIFY(panel()->findChild<QComboBox*>(QStringLiteral("turntableSurface"))->isEnabled());
    qInfo("GUI turntable scan finished %.0f ms after the click (job %.0f ms)", MsSince(t0),
          outcome.elapsed_ms);
    QVERIFY2(outcome.error.isEmpty(), qPrintable(outcome.error));
    QVERIFY(!outcome.cancelled);
    QVERIFY(outcome.mesh);
    QCOMPARE(outcome.frames_used, kFrames);

    // The merged cloud was shown first, as points (one vertex cell each).
    QVERIFY(cloud_size > 1000);
    QCOMPARE(cloud_points, static_cast<long long>(cloud_size));
    QCOMPARE(cloud_cells, static_cast<long long>(cloud_size));
    cloud_frame.save(test::ScreenshotDir() + QStringLiteral("/turntable_cloud_viewport.png"));
    const double cloud_pixels = ImageDifference(cloud_frame, empty_frame);
    qInfo("cloud in the viewport: %.1f %% of the pixels differ from the empty view",
          100 * cloud_pixels);
    QVERIFY(cloud_pixels > 0.01 && cloud_pixels < 0.5);  // points, not a filled surface

    // The viewport now holds the mesh: as many vertices as the library's own result (alpha
    // wrap is deterministic; 5 % leaves room for a different thread split), all triangles.
    MeshViewport* viewport = window_->viewport();
    const long long shown_vertices = viewport->NumPoints();
    qInfo("viewport: %lld points, %lld cells; library reference %zu vertices, %zu faces",
          shown_vertices, viewport->NumCells(), reference_.NumVertices(), reference_.NumFaces());
    QCOMPARE(shown_vertices, static_cast<long long>(outcome.mesh->NumVertices()));
    QCOMPARE(viewport->NumCells(), static_cast<long long>(outcome.mesh->NumFaces()));
    QVERIFY(std::abs(shown_vertices - static_cast<long long>(reference_.NumVertices())) <=
            static_cast<long long>(0.05 * reference_.NumVertices()) + 1);
    QVERIFY(shown_vertices > 300 && shown_vertices < 20000);
    QCOMPARE(window_->tabs()->currentIndex(), static_cast<int>(MainWindow::k3DTab));
    // Same view as the cloud (kept for the mesh): the surface covers more of it than its points.
    const double mesh_pixels = ImageDifference(viewport->GrabFrame(), empty_frame);
    qInfo("mesh in the viewport: %.1f %% of the pixels differ from the empty view",
          100 * mesh_pixels);
    QVERIFY(mesh_pixels > 1.5 * cloud_pixels);
    QVERIFY(window_->turntable_mesh() == outcome.mesh);

    // Watertight, by the library's check and by VTK's on what is rendered.
    QVERIFY(outcome.topology.Watertight());
    QCOMPARE(turntable::CheckTopology(*outcome.mesh).Watertight(), true);
    vtkPolyData* shown = ShownPolyData(viewport);
    QVERIFY(shown != nullptr);
    QCOMPARE(shown->GetNumberOfPolys(), static_cast<vtkIdType>(outcome.mesh->NumFaces()));
    const EdgeCounts open = CountOpenEdges(shown);
    qInfo(
        "VTK feature edges of the shown mesh: %lld boundary, %lld non-manifold; Euler "
        "characteristic %d",
        open.boundary, open.non_manifold, outcome.topology.euler_characteristic);
    QCOMPARE(open.boundary, 0LL);
    QCOMPARE(open.non_manifold, 0LL);
    // (2 = one closed surface without handles; the wrap's genus is the library's to tune, so
    // it is reported, not asserted.)

    // The shown vertices lie on the true object (object frame = camera frame at frame 0).
    std::vector<double> abs_d;
    for (vtkIdType i = 0; i < shown->GetNumberOfPoints(); ++i) {
      double p[3];
      shown->GetPoint(i, p);
      abs_d.push_back(std::abs(tt_->SignedDistanceToObjectMm(cv::Vec3d(p[0], p[1], p[2]))));
    }
    std::sort(abs_d.begin(), abs_d.end());
    const double median = abs_d[abs_d.size() / 2];
    const double p90 = abs_d[abs_d.size() * 9 / 10];
    qInfo("shown vertices vs the true capsule: median %.3f mm, 90th percentile %.3f mm", median,
          p90);
    QVERIFY(median < 0.5);
    QVERIFY(p90 < 2.5);  // the cap the laser never saw and the cut at the table are guessed

    // The summary says what happened.
    QVERIFY(panel()->summary_label()->text().contains(QStringLiteral("watertight"),
                                                      Qt::CaseInsensitive));
    QVERIFY(!panel()->IsBusy());
    QVERIFY(panel()->run_button()->isEnabled());

    window_->render_mode_action(RenderMode::kShaded)->trigger();
    viewport->Orbit(-35.0, 20.0);
    const QString shot = test::SaveScreenshot(window_.get(), "studio_turntable");
    qInfo("screenshot: %s", qPrintable(shot));
    QVERIFY(test::NonUniformFraction(viewport->GrabFrame()) > 0.05);
  }

  void exportsThroughTheFileMenuPath() {
    QVERIFY(window_->turntable_mesh());
    const Mesh& shown = *window_->turntable_mesh();
    for (const char* ext : {"stl", "ply", "obj"}) {
      const fs::path path = scratch_ / (std::string("export.") + ext);
      QVERIFY(window_->ExportMesh(QString::fromStdString(path.string())));
      const Mesh back = ReadMesh(path);
      qInfo("exported %s: %zu vertices, %zu faces", ext, back.NumVertices(), back.NumFaces());
      QCOMPARE(back.NumFaces(), shown.NumFaces());
      if (std::string(ext) != "stl") QCOMPARE(back.NumVertices(), shown.NumVertices());
      QVERIFY(turntable::CheckTopology(back).Watertight() || std::string(ext) == "stl");
    }
  }

  void flatBaseGivesAFlatBottom() {
    panel()->SetFlatBase(true);
    QSignalSpy done(panel(), &TurntablePanel::jobFinished);
    QVERIFY(panel()->StartProcessing());
    const TurntableOutcome outcome = WaitForScan(done);
    panel()->SetFlatBase(false);
    QVERIFY2(outcome.error.isEmpty(), qPrintable(outcome.error));
    QVERIFY(outcome.mesh && outcome.topology.Watertight());
    // Heights above the table (rig axis, object frame): the base clamps the bottom to a plane.
    auto flat_count = [&](const Mesh& mesh, double* min_h) {
      const cv::Vec3d up = turntable::TableUp(*tt_->rig.turntable);
      const cv::Vec3d p0 = tt_->rig.turntable->axis_point_in_cam_mm;
      std::vector<double> h;
      for (const cv::Vec3f& v : mesh.vertices_mm)
        h.push_back(up.dot(cv::Vec3d(v[0], v[1], v[2]) - p0));
      *min_h = *std::min_element(h.begin(), h.end());
      return std::count_if(h.begin(), h.end(), [&](double x) { return x < *min_h + 0.05; });
    };
    double base_h = 0, plain_h = 0;
    const long on_base = flat_count(*outcome.mesh, &base_h);
    const long plain = flat_count(reference_, &plain_h);
    qInfo(
        "flat base: %ld vertices within 0.05 mm of the lowest (%.2f mm above the table); "
        "without: %ld (lowest %.2f mm)",
        on_base, base_h, plain, plain_h);
    QVERIFY(on_base >= 20);
    QVERIFY(on_base > 4 * plain);
    QCOMPARE(window_->viewport()->NumPoints(), static_cast<long long>(outcome.mesh->NumVertices()));
  }

  void optionsReachTheScanOptions() {
    panel()->SetSurfaceMethod(turntable::SurfaceMethod::kPoisson);
    panel()->SetThreshold(42);
    panel()->SetFrameStride(3);
    panel()->SetFlatBase(true);
    turntable::ScanOptions o = panel()->CurrentOptions();
    QVERIFY(o.surface.method == turntable::SurfaceMethod::kPoisson);
    QCOMPARE(o.frame.line.threshold, 42.0);
    QCOMPARE(o.frame_stride, 3);
    QVERIFY(o.surface.base.enabled);
    QVERIFY(o.frame.roi.enabled && o.frame.undistort);
    panel()->SetSurfaceMethod(turntable::SurfaceMethod::kAlphaWrap);
    panel()->SetThreshold(30);
    panel()->SetFrameStride(1);
    panel()->SetFlatBase(false);
    o = panel()->CurrentOptions();
    QVERIFY(o.surface.method == turntable::SurfaceMethod::kAlphaWrap);
    QVERIFY(!o.surface.base.enabled);
  }

  void cancelStopsTheScan() {
    QSignalSpy done(panel(), &TurntablePanel::jobFinished);
    const auto previous = window_->turntable_mesh();
    bool cancelled_once = false;
    auto conn = connect(panel()->job(), &TurntableJob::progressChanged, this,
                        [&](double, const QString& stage) {
                          if (!cancelled_once) {
                            qInfo("cancel at '%s'", qPrintable(stage));
                            cancelled_once = true;
                            QTest::mouseClick(panel()->cancel_button(), Qt::LeftButton);
                          }
                        });
    QVERIFY(panel()->StartProcessing());
    const TurntableOutcome outcome = WaitForScan(done);
    disconnect(conn);
    QVERIFY(cancelled_once);
    qInfo("cancelled: stopped %.0f ms after Cancel (job %.0f ms)", outcome.stop_latency_ms,
          outcome.elapsed_ms);
    QVERIFY(outcome.cancelled);
    QVERIFY(!outcome.mesh);
    QVERIFY(outcome.error.isEmpty());
    // Frames stop within one frame; the CGAL surface step does not poll (~0.3 s here).
    QVERIFY(outcome.stop_latency_ms >= 0.0 && outcome.stop_latency_ms < 1500.0);
    QVERIFY(window_->error_box() == nullptr || !window_->error_box()->isVisible());
    QVERIFY(panel()->progress_bar()->text().contains(QStringLiteral("Cancelled")));
    QVERIFY(panel()->run_button()->isEnabled());
    // The scan before stays in the view (no cloud of the cancelled one arrived).
    QVERIFY(window_->turntable_mesh() == previous);
  }

  void cancelStopsAHardwareScanMidCapture() {
    const fs::path out = scratch_ / "hw_cancel";
    panel()->source_tabs()->setCurrentIndex(TurntablePanel::kHardwareTab);
    panel()->SetHardware(QStringLiteral("fabscan"), QStringLiteral("sim"), QStringLiteral("sim"));
    panel()->SetHardwareFrames(60);
    panel()->SetHardwareLasers(TurntableLasers::kLaser0);
    panel()->SetHardwareImageSize(QSize(320, 240));
    panel()->SetHardwareColorFrames(false);
    panel()->SetHardwareOutputFolder(QString::fromStdString(out.string()));
    QSignalSpy done(panel(), &TurntablePanel::jobFinished);
    bool cancelled_once = false;
    auto conn = connect(panel()->job(), &TurntableJob::progressChanged, this,
                        [&](double f, const QString& stage) {
                          if (!cancelled_once && stage == QLatin1String("capture") && f > 0.05) {
                            cancelled_once = true;
                            panel()->Cancel();
                          }
                        });
    QVERIFY(panel()->StartHardwareScan());
    const TurntableOutcome outcome = WaitForScan(done);
    disconnect(conn);
    QVERIFY(cancelled_once);
    qInfo("hardware scan cancelled mid-capture: stopped %.0f ms after Cancel, %d of 60 steps kept",
          outcome.stop_latency_ms, outcome.frames_captured);
    QVERIFY(outcome.cancelled);
    QVERIFY(outcome.error.isEmpty());
    QVERIFY(outcome.stop_latency_ms >= 0.0 && outcome.stop_latency_ms < 500.0);  // one step
    QVERIFY(outcome.frames_captured > 0 && outcome.frames_captured < 60);
    QCOMPARE(CountFiles(fs::path(QStringToPath(outcome.scan_dir)) / "frames/laser0"),
             static_cast<size_t>(outcome.frames_captured));
    panel()->source_tabs()->setCurrentIndex(TurntablePanel::kFramesTab);
  }

  void libraryErrorsAreDialogs() {
    // A rig without a turntable section (the single-shot prototype rig).
    panel()->SetRigPath(QStringLiteral(LASERSNAP_SOURCE_DIR "/calibration/prototype_rig.yml"));
    QVERIFY(!panel()->StartProcessing());
    QTRY_VERIFY(window_->error_box() && window_->error_box()->isVisible());
    qInfo("rig error dialog: %s", qPrintable(window_->error_box()->informativeText()));
    QVERIFY(window_->error_box()->informativeText().contains(QStringLiteral("turntable")));
    CloseErrorBox();
    // Laser 1 of a one-laser rig... the virtual turntable has two; frames of the wrong size:
    panel()->SetRigPath(QString::fromStdString((scan_dir_ / "rig.yml").string()));
    const fs::path odd = scratch_ / "odd";
    fs::create_directories(odd);
    fs::copy_file(scan_dir_ / "rig.yml", odd / "rig.yml");
    cv::imwrite((odd / "frame_000.png").string(), cv::Mat(100, 100, CV_8UC3, cv::Scalar(0, 0, 0)));
    QVERIFY(panel()->SetFramesFolder(QString::fromStdString(odd.string())));
    QSignalSpy done(panel(), &TurntablePanel::jobFinished);
    QVERIFY(panel()->StartProcessing());
    const TurntableOutcome outcome = WaitForScan(done);
    QVERIFY(!outcome.error.isEmpty());
    QTRY_VERIFY(window_->error_box() && window_->error_box()->isVisible());
    qInfo("processing error dialog: %s", qPrintable(window_->error_box()->informativeText()));
    QCOMPARE(window_->error_box()->informativeText(), outcome.error);
    CloseErrorBox();
    // A folder without frames.
    QVERIFY(!panel()->SetFramesFolder(QString::fromStdString(scratch_.string() + "/nothing")));
    QTRY_VERIFY(window_->error_box() && window_->error_box()->isVisible());
    CloseErrorBox();
    QVERIFY(!panel()->run_button()->isEnabled());
    QVERIFY(panel()->SetFramesFolder(QString::fromStdString((scan_dir_ / "frames").string())));
  }

  void scansWithTheSimulatedBoardAndCamera() {
    const fs::path out = scratch_ / "hw";
    panel()->source_tabs()->setCurrentIndex(TurntablePanel::kHardwareTab);
    QCOMPARE(panel()->run_button()->text(), QStringLiteral("Scan and Process"));
    panel()->SetHardware(QStringLiteral("horus"), QStringLiteral("sim"), QStringLiteral("sim"));
    panel()->SetHardwareFrames(72);
    panel()->SetHardwareLasers(TurntableLasers::kLaser0);
    panel()->SetHardwareImageSize(QSize(320, 240));
    panel()->SetHardwareColorFrames(false);  // colour frames cost ~0.1 s each: see below
    panel()->SetHardwareOutputFolder(QString::fromStdString(out.string()));
    QSignalSpy done(panel(), &TurntablePanel::jobFinished);
    const auto t0 = std::chrono::steady_clock::now();
    QTest::mouseClick(panel()->run_button(), Qt::LeftButton);
    QVERIFY(panel()->IsBusy());
    const TurntableOutcome outcome = WaitForScan(done);
    qInfo(
        "hardware scan (sim horus board on a pty, sim camera, 72 steps): %.0f ms, "
        "%d steps captured, %zu points, mesh %zu vertices, Euler characteristic %d",
        MsSince(t0), outcome.frames_captured, outcome.num_points,
        outcome.mesh ? outcome.mesh->NumVertices() : 0, outcome.topology.euler_characteristic);
    QVERIFY2(outcome.error.isEmpty(), qPrintable(outcome.error));
    QCOMPARE(outcome.frames_captured, 72);
    const fs::path dir = QStringToPath(outcome.scan_dir);
    QCOMPARE(CountFiles(dir / "frames/laser0"), size_t{72});
    QCOMPARE(CountFiles(dir / "frames/color"), size_t{0});
    QVERIFY(fs::exists(dir / "rig.yml"));
    QVERIFY(outcome.mesh && outcome.topology.Watertight());
    QCOMPARE(window_->viewport()->NumPoints(), static_cast<long long>(outcome.mesh->NumVertices()));
    QCOMPARE(CountOpenEdges(ShownPolyData(window_->viewport())).boundary, 0LL);
    QVERIFY(!outcome.mesh->HasColors());  // no laser-off frames: no placeholder grey either
    // The sim camera renders the default virtual turntable: the mesh lies on its capsule.
    sim::VirtualTurntableOptions vo;
    vo.image_size = cv::Size(320, 240);
    vo.num_frames = 72;
    const sim::VirtualTurntable tt = sim::MakeVirtualTurntable(vo);
    std::vector<double> abs_d;
    for (const cv::Vec3f& v : outcome.mesh->vertices_mm) {
      abs_d.push_back(std::abs(tt.SignedDistanceToObjectMm(cv::Vec3d(v[0], v[1], v[2]))));
    }
    std::sort(abs_d.begin(), abs_d.end());
    qInfo("hardware-scan mesh vs the true capsule: median %.3f mm", abs_d[abs_d.size() / 2]);
    QVERIFY(abs_d[abs_d.size() / 2] < 0.75);
    window_->render_mode_action(RenderMode::kTextured)->trigger();  // vertex colours
    window_->viewport()->Orbit(30.0, 15.0);
    test::SaveScreenshot(window_.get(), "turntable_hardware_scan");
    // The captured scan is now the frames folder (per-laser layout, colour and rig found).
    const TurntableFolder f = DetectTurntableFolder(outcome.scan_dir);
    QVERIFY(f.per_laser_folders);
    QCOMPARE(f.num_frames, 72);
    QVERIFY(f.color_dir.isEmpty());
    QVERIFY(f.rig_path.endsWith(QStringLiteral("rig.yml")));
  }

  void colourFramesColourTheMesh() {
    // Two lasers one after the other plus a laser-off frame per step (small and few: the
    // colour frames are the slow renders), both lasers' points merged.
    panel()->SetHardware(QStringLiteral("lasersnap"), QStringLiteral("sim"), QStringLiteral("sim"));
    panel()->SetHardwareFrames(16);
    panel()->SetHardwareLasers(TurntableLasers::kBoth);
    panel()->SetHardwareImageSize(QSize(160, 120));
    panel()->SetHardwareColorFrames(true);
    QSignalSpy done(panel(), &TurntablePanel::jobFinished);
    const auto t0 = std::chrono::steady_clock::now();
    QVERIFY(panel()->StartHardwareScan());
    const TurntableOutcome outcome = WaitForScan(done);
    qInfo("two-laser colour scan (16 steps, 160x120): %.0f ms, %zu points: %s", MsSince(t0),
          outcome.num_points, qPrintable(outcome.error));
    QVERIFY2(outcome.error.isEmpty(), qPrintable(outcome.error));
    const fs::path dir = QStringToPath(outcome.scan_dir);
    QCOMPARE(CountFiles(dir / "frames/laser0"), size_t{16});
    QCOMPARE(CountFiles(dir / "frames/laser1"), size_t{16});
    QCOMPARE(CountFiles(dir / "frames/color"), size_t{16});
    QVERIFY(outcome.mesh && outcome.topology.Watertight());
    QVERIFY(outcome.mesh->HasColors());
    QCOMPARE(outcome.mesh->colors_rgb.size(), outcome.mesh->NumVertices());
    // Lit colour, not the library's placeholder grey (200, 200, 200) everywhere.
    size_t placeholder = 0;
    for (const cv::Vec3b& c : outcome.mesh->colors_rgb)
      placeholder += c == cv::Vec3b(200, 200, 200) ? 1 : 0;
    QVERIFY(placeholder < outcome.mesh->colors_rgb.size() / 2);
    // Both lasers' frames were processed (each folder's points in the merge).
    const TurntableFolder f = DetectTurntableFolder(outcome.scan_dir);
    QVERIFY(!f.laser_dirs[0].isEmpty() && !f.laser_dirs[1].isEmpty());
    QCOMPARE(f.num_frames, 16);
    QVERIFY(!f.color_dir.isEmpty());

    // The same scan again from the "From Frames" tab (the panel switched to it): laser 0 alone,
    // then both folders merged, which gives more points.
    panel()->source_tabs()->setCurrentIndex(TurntablePanel::kFramesTab);
    auto* lasers = panel()->findChild<QComboBox*>(QStringLiteral("turntableLasers"));
    QCOMPARE(lasers->count(), 3);  // laser0/, laser1/, both
    size_t points[2] = {0, 0};
    for (const TurntableLasers which : {TurntableLasers::kLaser0, TurntableLasers::kBoth}) {
      panel()->SetLasers(which);
      QVERIFY(panel()->StartProcessing());
      const TurntableOutcome again = WaitForScan(done);
      QVERIFY2(again.error.isEmpty(), qPrintable(again.error));
      QVERIFY(again.mesh && again.mesh->HasColors());
      points[which == TurntableLasers::kBoth ? 1 : 0] = again.num_points;
    }
    qInfo("from the scan folder: laser 0 %zu points, both lasers %zu points", points[0], points[1]);
    QVERIFY(points[1] > points[0] + points[0] / 2);
    panel()->SetLasers(TurntableLasers::kLaser0);
  }

  void boardThatStopsAnsweringIsADialogAndKeepsTheFrames() {
    hw::PtyFaults faults;
    faults.stall_after = 14;
    panel()->SetHardwareSimFaults(faults);
    panel()->SetHardwareReplyTimeoutMs(300);
    panel()->SetHardware(QStringLiteral("lasersnap"), QStringLiteral("sim"), QStringLiteral("sim"));
    panel()->SetHardwareFrames(20);
    panel()->SetHardwareLasers(TurntableLasers::kLaser0);
    panel()->SetHardwareColorFrames(false);
    QSignalSpy done(panel(), &TurntablePanel::jobFinished);
    const auto t0 = std::chrono::steady_clock::now();
    QVERIFY(panel()->StartHardwareScan());
    const TurntableOutcome outcome = WaitForScan(done);
    const double ms = MsSince(t0);
    panel()->SetHardwareSimFaults({});
    panel()->SetHardwareReplyTimeoutMs(1500);
    qInfo("stalled board: %.0f ms, %d steps kept: %s", ms, outcome.frames_captured,
          qPrintable(outcome.error));
    QVERIFY(!outcome.error.isEmpty());
    QVERIFY(!outcome.mesh);
    QVERIFY(outcome.error.contains(QStringLiteral("kept")));
    QVERIFY(ms < 10000.0);  // no hang: 300-ms replies
    const fs::path dir = QStringToPath(outcome.scan_dir);
    const size_t kept = CountFiles(dir / "frames/laser0");
    QVERIFY(kept > 0 && kept < 20);
    QCOMPARE(static_cast<size_t>(outcome.frames_captured), kept);
    QTRY_VERIFY(window_->error_box() && window_->error_box()->isVisible());
    QCOMPARE(window_->error_box()->text(), QStringLiteral("Hardware scan failed"));
    CloseErrorBox();
    panel()->source_tabs()->setCurrentIndex(TurntablePanel::kFramesTab);
  }

  void closingWhileAScanRunsExitsCleanly() {
    QVERIFY(panel()->SetFramesFolder(QString::fromStdString((scan_dir_ / "frames").string())));
    panel()->SetRigPath(QString::fromStdString((scan_dir_ / "rig.yml").string()));
    panel()->SetThreshold(33);
    panel()->SetFlatBase(true);
    QVERIFY(panel()->StartProcessing());  // saves the settings
    QVERIFY(panel()->job()->IsWorkerRunning());
    const auto t0 = std::chrono::steady_clock::now();
    window_->close();
    QVERIFY(!panel()->job()->IsWorkerRunning());
    qInfo("closed with a scan running: %.0f ms", MsSince(t0));
    window_.reset();
    // The next window remembers the folder, the rig and the options (QSettings via the
    // studio's store).
    MainWindow again;
    QCOMPARE(
        again.turntable_panel()->findChild<QLineEdit*>(QStringLiteral("turntableFrames"))->text(),
        QString::fromStdString((scan_dir_ / "frames").string()));
    QCOMPARE(again.turntable_panel()->findChild<QLineEdit*>(QStringLiteral("turntableRig"))->text(),
             QString::fromStdString((scan_dir_ / "rig.yml").string()));
    QCOMPARE(again.turntable_panel()->CurrentOptions().frame.line.threshold, 33.0);
    QVERIFY(again.turntable_panel()->CurrentOptions().surface.base.enabled);
    QVERIFY(again.turntable_panel()->run_button()->isEnabled());
  }
};

LASERSNAP_GUI_TEST_MAIN(TurntablePanelTest)
#include "turntable_panel_test.moc"
