// lasersnap-studio: the desktop application (issue 5).
#include <QApplication>
#include <QFileInfo>
#include <QStringList>

#include "lasersnap/core/memory.h"
#include "main_window.h"
#include "mesh_viewport.h"

int main(int argc, char** argv) {
  // Repeated reconstructions (every parameter change) reuse their memory: memory.h.
  lasersnap::RetainFreedMemory();
  // QVTKOpenGLNativeWidget needs its OpenGL format as the default before QApplication.
  lasersnap::gui::InstallVtkSurfaceFormat();
  QApplication app(argc, argv);
  QApplication::setOrganizationName(QStringLiteral("LaserSnap"));
  QApplication::setApplicationName(QStringLiteral("lasersnap-studio"));
  lasersnap::gui::MainWindow window;
  window.resize(1280, 800);
  window.show();
  // `lasersnap-studio FOLDER` or `lasersnap-studio LASER [TEXTURE]` opens a pair at start.
  const QStringList args = app.arguments().mid(1);
  if (args.size() == 1 && QFileInfo(args[0]).isDir()) {
    window.OpenFolder(args[0]);
  } else if (!args.isEmpty()) {
    window.OpenPair(args[0], args.size() > 1 ? args[1] : QString());
  }
  return app.exec();
}
