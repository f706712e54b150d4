// The 3D view: a QVTKOpenGLNativeWidget (VTK 9.1) showing a lasersnap::Mesh (core/mesh.h) with
// orbit / zoom / pan (trackball camera), textured / shaded / wireframe / points modes, a
// silhouette overlay (vtkPolyDataSilhouette, the outline drawing of the paper's Figure 11) and
// a vtkCellPicker that reports the 3D point under the mouse, in mm, in the mesh's frame (the
// camera frame for a single shot). VTK types stay inside mesh_viewport.cc.
#pragma once

#include <QImage>
#include <QPointF>
#include <QWidget>

#include <memory>
#include <optional>

#include <opencv2/core.hpp>

#include "lasersnap/core/mesh.h"

class QVTKOpenGLNativeWidget;

namespace lasersnap::gui {

// QVTKOpenGLNativeWidget needs its surface format as the default before QApplication exists.
void InstallVtkSurfaceFormat();

enum class RenderMode { kTextured = 0, kShaded = 1, kWireframe = 2, kPoints = 3 };

class MeshViewport : public QWidget {
  Q_OBJECT

 public:
  explicit MeshViewport(QWidget* parent = nullptr);
  ~MeshViewport() override;

  // Shows `mesh`; its texture_bgr, or else `texture_bgr` when the mesh has texture coordinates,
  // textures it. Resets the view when `reset_view` (first mesh of a pair).
  void SetMesh(const Mesh& mesh, const cv::Mat& texture_bgr, bool reset_view);
  void ClearMesh();

  void SetRenderMode(RenderMode mode);
  RenderMode render_mode() const { return mode_; }
  void SetSilhouetteVisible(bool visible);
  bool silhouette_visible() const { return silhouette_; }
  // Looks from the camera's optical centre at the mesh, y down as in the photo, fitting it.
  void ResetView();
  // Turns the camera about the view-up axis / the horizontal axis through the focal point.
  void Orbit(double azimuth_deg, double elevation_deg);

  // What the viewport holds (the mapper input), for the status bar and tests.
  long long NumCells() const;
  long long NumPoints() const;
  long long NumSilhouetteLines() const;  // lines of the silhouette last rendered
  bool HasTexture() const;

  // The 3D point (mm) under the widget position `pos` (logical pixels of this widget), if any.
  std::optional<cv::Vec3d> PickAt(const QPoint& pos) const;

  // Where a 3D point (mm, the mesh's frame) appears in this widget (logical pixels).
  QPointF WorldToWidget(const cv::Vec3d& point_mm) const;

  // Renders now and returns the framebuffer (for screenshots).
  QImage GrabFrame();
  QVTKOpenGLNativeWidget* vtk_widget() const { return vtk_widget_; }

 signals:
  // Emitted as the mouse moves over the view: hit = false when it is over the background.
  void pointHovered(bool hit, double x_mm, double y_mm, double z_mm);

 protected:
  bool eventFilter(QObject* watched, QEvent* event) override;

 private:
  void ApplyMode();
  void Render();

  struct Vtk;
  std::unique_ptr<Vtk> vtk_;
  QVTKOpenGLNativeWidget* vtk_widget_ = nullptr;
  RenderMode mode_ = RenderMode::kTextured;
  bool silhouette_ = false;
  bool has_mesh_ = false;
};

}  // namespace lasersnap::gui
