// Shared helpers of the GUI tests: a main() that prepares the VTK surface format and an
// isolated settings folder before QApplication, screenshots into the build dir, waits.
#pragma once

#include <QApplication>
#include <QDir>
#include <QElapsedTimer>
#include <QGuiApplication>
#include <QImage>
#include <QScreen>
#include <QTest>
#include <QWidget>
#include <QWindow>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "mesh_viewport.h"

namespace lasersnap::gui::test {

inline QString ScreenshotDir() {
  const QString dir = QStringLiteral(LASERSNAP_BINARY_DIR "/screenshots");
  QDir().mkpath(dir);
  return dir;
}

// Fraction of pixels that differ from the most common colour: ~0 for a blank (all black) grab.
inline double NonUniformFraction(const QImage& image) {
  if (image.isNull()) return 0.0;
  const QImage small = image.scaled(160, 100).convertToFormat(QImage::Format_RGB32);
  const QRgb first = small.pixel(small.width() / 2, small.height() / 2);
  int differ = 0;
  for (int y = 0; y < small.height(); ++y) {
    for (int x = 0; x < small.width(); ++x) differ += small.pixel(x, y) != first ? 1 : 0;
  }
  return static_cast<double>(differ) / (small.width() * small.height());
}

// Lets pending paints and queued signals run, then grabs the window as the X server shows it
// (that includes the OpenGL viewport); falls back to QWidget::grab.
inline QImage GrabWindow(QWidget* window) {
  for (int i = 0; i < 5; ++i) {
    QApplication::processEvents();
    QTest::qWait(40);
  }
  QImage image;
  if (QScreen* screen = window->screen()) {
    image = screen->grabWindow(window->winId()).toImage();
  }
  if (image.isNull() || NonUniformFraction(image) < 0.01) image = window->grab().toImage();
  return image;
}

inline QString SaveScreenshot(QWidget* window, const QString& name) {
  const QImage image = GrabWindow(window);
  const QString path = ScreenshotDir() + QStringLiteral("/") + name + QStringLiteral(".png");
  image.save(path);
  return path;
}

}  // namespace lasersnap::gui::test

// main(): settings go to a fresh folder (XDG_CONFIG_HOME) so the tests never read or write the
// user's; the VTK surface format is installed before QApplication exists.
#define LASERSNAP_GUI_TEST_MAIN(TestClass)                                           \
  int main(int argc, char** argv) {                                                 \
    const std::string config = std::filesystem::temp_directory_path() /             \
                               ("lasersnap_gui_config_" + std::to_string(::getpid())); \
    ::setenv("XDG_CONFIG_HOME", config.c_str(), 1);                                 \
    lasersnap::gui::InstallVtkSurfaceFormat();                                      \
    QApplication app(argc, argv);                                                   \
    QApplication::setOrganizationName(QStringLiteral("LaserSnap"));                 \
    QApplication::setApplicationName(QStringLiteral("lasersnap-studio"));           \
    TestClass test;                                                                 \
    const int rc = QTest::qExec(&test, argc, argv);                                 \
    std::error_code ec;                                                             \
    std::filesystem::remove_all(config, ec);                                        \
    return rc;                                                                      \
  }
