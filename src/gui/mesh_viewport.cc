// The only translation unit with VTK headers (slow to compile; STYLE.md).
#include "mesh_viewport.h"

#include <QEvent>
#include <QMouseEvent>
#include <QSurfaceFormat>
#include <QVBoxLayout>

#include <QVTKOpenGLNativeWidget.h>
#include <vtkActor.h>
#include <vtkCamera.h>
#include <vtkCellArray.h>
#include <vtkCellLocator.h>
#include <vtkCellPicker.h>
#include <vtkFloatArray.h>
#include <vtkGenericOpenGLRenderWindow.h>
#include <vtkImageData.h>
#include <vtkInteractorStyleTrackballCamera.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkPolyDataMapper.h>
#include <vtkPolyDataNormals.h>
#include <vtkPolyDataSilhouette.h>
#include <vtkProperty.h>
#include <vtkRenderWindowInteractor.h>
#include <vtkRenderer.h>
#include <vtkSmartPointer.h>
#include <vtkTexture.h>
#include <vtkUnsignedCharArray.h>

#include <algorithm>

namespace lasersnap::gui {

void InstallVtkSurfaceFormat() {
  QSurfaceFormat::setDefaultFormat(QVTKOpenGLNativeWidget::defaultFormat());
}

struct MeshViewport::Vtk {
  vtkNew<vtkGenericOpenGLRenderWindow> window;
  vtkNew<vtkRenderer> renderer;
  vtkNew<vtkPolyData> poly;
  vtkNew<vtkPolyDataNormals> normals;
  vtkNew<vtkPolyDataMapper> mapper;
  vtkNew<vtkActor> actor;
  vtkNew<vtkTexture> texture;
  vtkNew<vtkPolyDataSilhouette> silhouette;
  vtkNew<vtkPolyDataMapper> silhouette_mapper;
  vtkNew<vtkActor> silhouette_actor;
  vtkNew<vtkCellPicker> picker;
  vtkNew<vtkCellLocator> locator;
  bool has_texture = false;
  bool has_colors = false;
};

namespace {

// The photo's row 0 is its top; VTK images start at the bottom row, which is what the SPEC's
// t = 1 - (v + 0.5) / H expects.
vtkSmartPointer<vtkImageData> TextureImage(const cv::Mat& bgr) {
  auto image = vtkSmartPointer<vtkImageData>::New();
  image->SetDimensions(bgr.cols, bgr.rows, 1);
  image->AllocateScalars(VTK_UNSIGNED_CHAR, 3);
  auto* out = static_cast<unsigned char*>(image->GetScalarPointer());
  for (int y = 0; y < bgr.rows; ++y) {
    const cv::Vec3b* row = bgr.ptr<cv::Vec3b>(bgr.rows - 1 - y);
    unsigned char* dst = out + static_cast<size_t>(y) * bgr.cols * 3;
    for (int x = 0; x < bgr.cols; ++x) {
      dst[3 * x + 0] = row[x][2];
      dst[3 * x + 1] = row[x][1];
      dst[3 * x + 2] = row[x][0];
    }
  }
  return image;
}

}  // namespace

MeshViewport::MeshViewport(QWidget* parent) : QWidget(parent), vtk_(std::make_unique<Vtk>()) {
  auto* layout = new QVBoxLayout(this);
  layout->setContentsMargins(0, 0, 0, 0);
  vtk_widget_ = new QVTKOpenGLNativeWidget(this);
  vtk_widget_->setObjectName(QStringLiteral("vtkWidget"));
  vtk_widget_->setRenderWindow(vtk_->window.Get());
  vtk_widget_->setMouseTracking(true);
  vtk_widget_->installEventFilter(this);
  layout->addWidget(vtk_widget_);

  Vtk& v = *vtk_;
  v.window->AddRenderer(v.renderer);
  v.renderer->GradientBackgroundOn();
  v.renderer->SetBackground(0.13, 0.14, 0.17);   // bottom
  v.renderer->SetBackground2(0.32, 0.35, 0.42);  // top

  v.normals->SetInputData(v.poly);
  v.normals->SplittingOff();       // keep the vertex count (and the texture coordinates)
  v.normals->ConsistencyOff();     // faces are already wound counter-clockwise (SPEC 5)
  v.normals->AutoOrientNormalsOff();
  v.normals->ComputePointNormalsOn();
  v.mapper->SetInputConnection(v.normals->GetOutputPort());
  v.actor->SetMapper(v.mapper);
  v.actor->VisibilityOff();
  v.renderer->AddActor(v.actor);

  v.silhouette->SetInputData(v.poly);
  v.silhouette->SetCamera(v.renderer->GetActiveCamera());
  v.silhouette->SetDirectionToCameraOrigin();
  v.silhouette->BorderEdgesOn();
  v.silhouette->SetEnableFeatureAngle(0);
  v.silhouette_mapper->SetInputConnection(v.silhouette->GetOutputPort());
  v.silhouette_mapper->SetResolveCoincidentTopologyToPolygonOffset();
  v.silhouette_actor->SetMapper(v.silhouette_mapper);
  v.silhouette_actor->GetProperty()->SetColor(0.05, 0.05, 0.05);
  v.silhouette_actor->GetProperty()->SetLineWidth(2.5);
  v.silhouette_actor->GetProperty()->LightingOff();
  v.silhouette_actor->VisibilityOff();
  v.renderer->AddActor(v.silhouette_actor);

  v.texture->InterpolateOn();
  v.picker->SetTolerance(0.0005);
  v.picker->PickFromListOn();
  v.picker->AddPickList(v.actor);

  vtkNew<vtkInteractorStyleTrackballCamera> style;  // left: orbit, middle/shift: pan, wheel: zoom
  v.window->GetInteractor()->SetInteractorStyle(style);
  ResetView();
}

MeshViewport::~MeshViewport() = default;

void MeshViewport::SetMesh(const Mesh& mesh, const cv::Mat& texture_bgr, bool reset_view) {
  Vtk& v = *vtk_;
  vtkNew<vtkPoints> points;
  points->SetDataTypeToFloat();
  points->SetNumberOfPoints(static_cast<vtkIdType>(mesh.NumVertices()));
  for (size_t i = 0; i < mesh.NumVertices(); ++i) {
    const cv::Vec3f& p = mesh.vertices_mm[i];
    points->SetPoint(static_cast<vtkIdType>(i), p[0], p[1], p[2]);
  }
  vtkNew<vtkCellArray> polys;
  polys->AllocateExact(static_cast<vtkIdType>(mesh.NumFaces()),
                       static_cast<vtkIdType>(3 * mesh.NumFaces()));
  for (const cv::Vec3i& f : mesh.faces) {
    const vtkIdType ids[3] = {f[0], f[1], f[2]};
    polys->InsertNextCell(3, ids);
  }
  v.poly->Initialize();
  v.poly->SetPoints(points);
  v.poly->SetPolys(polys);
  if (mesh.faces.empty()) {
    // A point cloud: one vertex cell per point so it still renders and picks.
    vtkNew<vtkCellArray> verts;
    for (vtkIdType i = 0; i < static_cast<vtkIdType>(mesh.NumVertices()); ++i) {
      verts->InsertNextCell(1, &i);
    }
    v.poly->SetVerts(verts);
  }
  v.has_colors = mesh.HasColors() && mesh.colors_rgb.size() == mesh.NumVertices();
  if (v.has_colors) {
    vtkNew<vtkUnsignedCharArray> colors;
    colors->SetName("colors_rgb");
    colors->SetNumberOfComponents(3);
    colors->SetNumberOfTuples(static_cast<vtkIdType>(mesh.NumVertices()));
    for (size_t i = 0; i < mesh.NumVertices(); ++i) {
      const cv::Vec3b& c = mesh.colors_rgb[i];
      colors->SetTypedTuple(static_cast<vtkIdType>(i), c.val);
    }
    v.poly->GetPointData()->SetScalars(colors);
  }
  const cv::Mat& tex = !mesh.texture_bgr.empty() ? mesh.texture_bgr : texture_bgr;
  v.has_texture = mesh.HasTexcoords() && mesh.texcoords_st.size() == mesh.NumVertices() &&
                  !tex.empty() && tex.type() == CV_8UC3;
  if (v.has_texture) {
    vtkNew<vtkFloatArray> tcoords;
    tcoords->SetName("texcoords_st");
    tcoords->SetNumberOfComponents(2);
    tcoords->SetNumberOfTuples(static_cast<vtkIdType>(mesh.NumVertices()));
    for (size_t i = 0; i < mesh.NumVertices(); ++i) {
      tcoords->SetTypedTuple(static_cast<vtkIdType>(i), mesh.texcoords_st[i].val);
    }
    v.poly->GetPointData()->SetTCoords(tcoords);
    v.texture->SetInputData(TextureImage(tex));
  }
  v.poly->Modified();
  v.locator->SetDataSet(v.poly);
  v.locator->BuildLocator();
  v.picker->InitializePickList();
  v.picker->AddPickList(v.actor);
  v.picker->RemoveAllLocators();
  v.picker->AddLocator(v.locator);
  has_mesh_ = mesh.NumVertices() > 0;
  v.actor->SetVisibility(has_mesh_);
  ApplyMode();
  if (reset_view) {
    ResetView();
  } else {
    Render();
  }
}

void MeshViewport::ClearMesh() {
  vtk_->poly->Initialize();
  vtk_->poly->Modified();
  vtk_->has_texture = false;
  vtk_->has_colors = false;
  has_mesh_ = false;
  vtk_->actor->VisibilityOff();
  vtk_->silhouette_actor->VisibilityOff();
  Render();
}

void MeshViewport::SetRenderMode(RenderMode mode) {
  mode_ = mode;
  ApplyMode();
  Render();
}

void MeshViewport::SetSilhouetteVisible(bool visible) {
  silhouette_ = visible;
  ApplyMode();
  Render();
}

void MeshViewport::ApplyMode() {
  Vtk& v = *vtk_;
  vtkProperty* prop = v.actor->GetProperty();
  prop->SetRepresentationToSurface();
  prop->SetPointSize(1.0f);
  prop->SetLineWidth(1.0f);
  prop->SetColor(0.86, 0.84, 0.80);
  prop->SetAmbient(0.15);
  prop->SetDiffuse(0.85);
  prop->SetSpecular(0.0);
  prop->LightingOn();
  prop->EdgeVisibilityOff();
  v.actor->SetTexture(nullptr);
  v.mapper->ScalarVisibilityOff();
  const bool textured = v.has_texture;
  switch (mode_) {
    case RenderMode::kTextured:
      // The photo's own shading is in the texture: mostly ambient light, a little diffuse so
      // the relief still reads.
      if (textured) {
        v.actor->SetTexture(v.texture);
        prop->SetColor(1.0, 1.0, 1.0);
        prop->SetAmbient(0.75);
        prop->SetDiffuse(0.3);
      } else if (v.has_colors) {
        v.mapper->ScalarVisibilityOn();
        prop->SetAmbient(0.75);
        prop->SetDiffuse(0.3);
      }
      break;
    case RenderMode::kShaded:
      prop->SetSpecular(0.25);
      prop->SetSpecularPower(25.0);
      break;
    case RenderMode::kWireframe:
      prop->SetRepresentationToWireframe();
      prop->SetColor(0.55, 0.85, 1.0);
      prop->LightingOff();
      break;
    case RenderMode::kPoints:
      prop->SetRepresentationToPoints();
      prop->SetPointSize(2.5f);
      if (textured) {
        v.actor->SetTexture(v.texture);
        prop->SetColor(1.0, 1.0, 1.0);
      } else if (v.has_colors) {
        v.mapper->ScalarVisibilityOn();
      }
      prop->LightingOff();
      break;
  }
  v.silhouette_actor->SetVisibility(has_mesh_ && silhouette_);
}

void MeshViewport::ResetView() {
  Vtk& v = *vtk_;
  vtkCamera* camera = v.renderer->GetActiveCamera();
  // The mesh is in the camera frame (SPEC 1: y down, z forward): look from the optical centre
  // along +z with -y up, so the first view matches the photo; ResetCamera then backs off along
  // that direction to fit the whole mesh.
  double center[3] = {0.0, 0.0, 400.0};
  if (has_mesh_) v.poly->GetCenter(center);
  camera->SetPosition(0.0, 0.0, 0.0);
  camera->SetFocalPoint(center);
  camera->SetViewUp(0.0, -1.0, 0.0);
  camera->SetViewAngle(30.0);
  if (has_mesh_) {
    v.renderer->ResetCamera();
    camera->Zoom(1.15);
  }
  v.renderer->ResetCameraClippingRange();
  Render();
}

void MeshViewport::Orbit(double azimuth_deg, double elevation_deg) {
  vtkCamera* camera = vtk_->renderer->GetActiveCamera();
  camera->Azimuth(azimuth_deg);
  camera->Elevation(elevation_deg);
  camera->OrthogonalizeViewUp();
  Render();
}

long long MeshViewport::NumCells() const {
  if (!has_mesh_) return 0;
  vtk_->mapper->Update();
  vtkPolyData* shown = vtk_->mapper->GetInput();
  return shown ? shown->GetNumberOfCells() : 0;
}

long long MeshViewport::NumPoints() const {
  if (!has_mesh_) return 0;
  vtk_->mapper->Update();
  vtkPolyData* shown = vtk_->mapper->GetInput();
  return shown ? shown->GetNumberOfPoints() : 0;
}

long long MeshViewport::NumSilhouetteLines() const {
  if (!has_mesh_ || !silhouette_) return 0;
  vtkPolyData* lines = vtk_->silhouette->GetOutput();
  return lines ? lines->GetNumberOfLines() : 0;
}

bool MeshViewport::HasTexture() const { return vtk_->has_texture; }

std::optional<cv::Vec3d> MeshViewport::PickAt(const QPoint& pos) const {
  if (!has_mesh_) return std::nullopt;
  // VTK display coordinates: device pixels, origin at the bottom left.
  const double ratio = vtk_widget_->devicePixelRatioF();
  const double x = pos.x() * ratio;
  const double y = (vtk_widget_->height() - 1 - pos.y()) * ratio;
  if (vtk_->picker->Pick(x, y, 0.0, vtk_->renderer) == 0 || vtk_->picker->GetCellId() < 0) {
    return std::nullopt;
  }
  double p[3];
  vtk_->picker->GetPickPosition(p);
  return cv::Vec3d(p[0], p[1], p[2]);
}

QPointF MeshViewport::WorldToWidget(const cv::Vec3d& point_mm) const {
  vtkRenderer* renderer = vtk_->renderer;
  renderer->SetWorldPoint(point_mm[0], point_mm[1], point_mm[2], 1.0);
  renderer->WorldToDisplay();
  double display[3];
  renderer->GetDisplayPoint(display);
  const double ratio = vtk_widget_->devicePixelRatioF();
  return QPointF(display[0] / ratio, vtk_widget_->height() - 1 - display[1] / ratio);
}

QImage MeshViewport::GrabFrame() {
  Render();
  return vtk_widget_->grabFramebuffer();
}

void MeshViewport::Render() {
  vtk_->renderer->ResetCameraClippingRange();
  vtk_->window->Render();
  vtk_widget_->update();
}

bool MeshViewport::eventFilter(QObject* watched, QEvent* event) {
  if (watched == vtk_widget_ && event->type() == QEvent::MouseMove) {
    const auto* mouse = static_cast<QMouseEvent*>(event);
    // Only while hovering: dragging (orbit / pan) would pick thousands of times for nothing.
    if (mouse->buttons() == Qt::NoButton) {
      const auto hit = PickAt(mouse->pos());
      if (hit) {
        emit pointHovered(true, (*hit)[0], (*hit)[1], (*hit)[2]);
      } else {
        emit pointHovered(false, 0.0, 0.0, 0.0);
      }
    }
  }
  return QWidget::eventFilter(watched, event);
}

}  // namespace lasersnap::gui
