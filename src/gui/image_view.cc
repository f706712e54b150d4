#include "image_view.h"

#include <algorithm>

#include <QGraphicsPathItem>
#include <QGraphicsPixmapItem>
#include <QGraphicsScene>
#include <QGraphicsSimpleTextItem>
#include <QMouseEvent>
#include <QPainter>
#include <QPainterPath>
#include <QPen>
#include <QScrollBar>
#include <QTransform>
#include <QWheelEvent>

#include <cmath>
#include <map>
#include <tuple>

#include <opencv2/imgproc.hpp>

namespace lasersnap::gui {
namespace {

QPointF ScenePoint(double u, double v) { return QPointF(u + 0.5, v + 0.5); }

// The resolution of a rasterised overlay layer: `preferred` times the overlay's photo, at most
// 4096 px wide (a 2000x1500 working photo's marker layer at 3x was 6000x4500 ARGB, 108 MB).
int LayerScale(const QSize& size, int preferred) {
  return std::clamp(4096 / std::max(1, size.width()), 1, preferred);
}

QPen CosmeticPen(const QColor& color, double width, Qt::PenStyle style = Qt::SolidLine) {
  QPen pen(color, width, style, Qt::RoundCap, Qt::RoundJoin);
  pen.setCosmetic(true);  // the same thickness on screen at every zoom
  return pen;
}

}  // namespace

const char* OverlayName(Overlay overlay) {
  switch (overlay) {
    case Overlay::kPeaks: return "Extracted peaks";
    case Overlay::kSegments: return "Segments by line";
    case Overlay::kReferenceColumn: return "Reference column";
    case Overlay::kFilled: return "Filled gaps";
    case Overlay::kOutliers: return "Removed outliers";
    case Overlay::kShadows: return "Shadows";
    case Overlay::kRims: return "Rim gaps";
  }
  return "";
}

const char* OverlayHint(Overlay overlay) {
  switch (overlay) {
    case Overlay::kPeaks: return "Every laser-line peak found in the photo (section 4.1)";
    case Overlay::kSegments:
      return "Segments coloured by their line id; dashed: followed where the line fades; grey: dropped, not guessed";
    case Overlay::kReferenceColumn: return "The column crossing the most segments, where labelling starts";
    case Overlay::kFilled: return "Samples added by hole filling along lines (section 4.3.1)";
    case Overlay::kOutliers: return "Samples removed at skinny Delaunay triangles (section 4.3)";
    case Overlay::kShadows:
      return "Gaps across which the line id steps by one: laser shadows, and a nearer surface's top flank";
    case Overlay::kRims: return "Rims of nearer surfaces: the gap may hide lines, so no vote is taken across it";
  }
  return "";
}

QColor OverlayColor(Overlay overlay) {
  switch (overlay) {
    case Overlay::kPeaks: return QColor(255, 236, 64);
    case Overlay::kSegments: return QColor(80, 200, 255);
    case Overlay::kReferenceColumn: return QColor(0, 255, 255);
    case Overlay::kFilled: return QColor(60, 255, 90);
    case Overlay::kOutliers: return QColor(255, 40, 200);
    case Overlay::kShadows: return QColor(255, 150, 40);
    case Overlay::kRims: return QColor(170, 120, 255);
  }
  return Qt::white;
}

QColor LineColor(int line_id) {
  if (line_id < 0) return QColor(150, 150, 150);
  // Golden-ratio hue steps: neighbouring lines are far apart on the colour wheel.
  const double hue = std::fmod(0.13 + line_id * 0.618033988749895, 1.0);
  return QColor::fromHsvF(hue, 0.85, 1.0);
}

ImageView::ImageView(QWidget* parent) : QGraphicsView(parent) {
  setScene(new QGraphicsScene(this));
  setBackgroundBrush(QColor(38, 40, 46));
  setRenderHint(QPainter::Antialiasing);
  setRenderHint(QPainter::SmoothPixmapTransform, false);  // see the pixels when zoomed in
  setDragMode(QGraphicsView::ScrollHandDrag);
  setTransformationAnchor(QGraphicsView::AnchorUnderMouse);
  setMouseTracking(true);
  setFrameShape(QFrame::NoFrame);
  visible_.fill(true);
  photo_ = scene()->addPixmap(QPixmap());
  photo_->setZValue(0);
  placeholder_ = scene()->addSimpleText(QString());
  placeholder_->setBrush(QColor(200, 200, 205));
  QFont font = placeholder_->font();
  font.setPointSizeF(font.pointSizeF() * 1.3);
  placeholder_->setFont(font);
}

void ImageView::SetPlaceholderText(const QString& text) {
  placeholder_->setText(text);
  placeholder_->setVisible(!HasImage());
  if (!HasImage()) {
    scene()->setSceneRect(placeholder_->boundingRect().adjusted(-20, -20, 20, 20));
    centerOn(placeholder_);
  }
}

void ImageView::SetImage(const QImage& image) {
  if (image.size() != image_size_) {
    ClearOverlays();
    overlay_size_ = image.size();
  }
  image_size_ = image.size();
  photo_->setPixmap(QPixmap::fromImage(image));
  placeholder_->setVisible(image.isNull());
  if (!image.isNull()) scene()->setSceneRect(QRectF(QPointF(0, 0), QSizeF(image.size())));
  fit_ = true;
  FitToWindow();
}

void ImageView::ClearLayer(Overlay overlay) {
  auto& items = layers_[static_cast<int>(overlay)];
  for (QGraphicsItem* item : items) {
    scene()->removeItem(item);
    delete item;
  }
  items.clear();
  counts_[static_cast<int>(overlay)] = 0;
}

void ImageView::SetOverlaySize(const QSize& size) {
  if (size == overlay_size_) return;
  ClearOverlays();
  overlay_size_ = size;
}

void ImageView::AddToLayer(Overlay overlay, QGraphicsItem* item, int elements) {
  const int i = static_cast<int>(overlay);
  // Overlays of a working size drawn on the full photo: pixel centres scale about the corner
  // (by width and height apart: a size that does not divide shrinks them slightly differently).
  if (!overlay_size_.isEmpty() && overlay_size_ != image_size_) {
    item->setTransform(QTransform::fromScale(static_cast<double>(image_size_.width()) / overlay_size_.width(),
                                             static_cast<double>(image_size_.height()) / overlay_size_.height()),
                       true);
  }
  item->setZValue(10 + i);
  // Repaints (hover, scrolling) reuse a pixmap of the item until the zoom changes.
  item->setCacheMode(QGraphicsItem::DeviceCoordinateCache);
  item->setVisible(visible_[i]);
  scene()->addItem(item);
  layers_[i].push_back(item);
  counts_[i] += elements;
}

void ImageView::ClearOverlays() {
  for (int i = 0; i < kNumOverlays; ++i) ClearLayer(static_cast<Overlay>(i));
  SetMarks({}, Qt::white, 0);
  SetPolylines({}, {});
}

void ImageView::SetPeaks(const LinePeaks& peaks) {
  ClearLayer(Overlay::kPeaks);
  if (peaks.image_size.empty()) return;
  // Tens of thousands of peaks: rasterised once into an image at 2x the photo's resolution (LayerScale)
  // (a path of that many pieces would take a second to stroke on every repaint). Each peak is a
  // short tick across the line at its sub-pixel row.
  const int scale = LayerScale(QSize(peaks.image_size.width, peaks.image_size.height), 2);
  QImage layer(peaks.image_size.width * scale, peaks.image_size.height * scale,
               QImage::Format_ARGB32_Premultiplied);
  layer.fill(Qt::transparent);
  const QRgb color = OverlayColor(Overlay::kPeaks).rgb();
  int n = 0;
  for (const auto& column : peaks.columns) {
    for (const LinePeak& p : column) {
      // A scale x scale block: one photo pixel wide, centred on the sub-pixel row.
      const int x0 = p.u * scale;
      const int y0 = static_cast<int>(std::lround((p.v + 0.5) * scale)) - scale / 2;
      for (int y = y0; y < y0 + scale; ++y) {
        if (y < 0 || y >= layer.height()) continue;
        QRgb* row = reinterpret_cast<QRgb*>(layer.scanLine(y));
        for (int x = x0; x < x0 + scale && x < layer.width(); ++x) row[x] = color;
      }
      ++n;
    }
  }
  auto* item = new QGraphicsPixmapItem(QPixmap::fromImage(layer));
  item->setScale(1.0 / scale);
  item->setTransformationMode(Qt::FastTransformation);
  AddToLayer(Overlay::kPeaks, item, n);
}

void ImageView::SetSegments(const std::vector<Segment>& segments) {
  ClearLayer(Overlay::kSegments);
  // One path (one colour) per line id, and per line the stretches line tracking added (dashed).
  std::map<int, QPainterPath> by_line, tracked_by_line;
  std::vector<cv::Point2f> polyline, simplified;
  for (const Segment& s : segments) {
    // Runs of peaks found by the peak test or by tracking; a tracked run starts at the peak
    // before it, so the line shows no gap where it changes.
    for (size_t begin = 0; begin < s.peaks.size();) {
      const bool tracked = s.peaks[begin].tracked;
      size_t end = begin;
      while (end < s.peaks.size() && s.peaks[end].tracked == tracked) ++end;
      // Drawing only: drop vertices within 0.1 px of the polyline (lines are smooth; a path
      // with a vertex per column is slow to stroke).
      polyline.clear();
      for (size_t i = begin > 0 ? begin - 1 : begin; i < std::min(end + (tracked ? 1 : 0), s.peaks.size()); ++i) {
        polyline.emplace_back(s.peaks[i].u + 0.5f, s.peaks[i].v + 0.5f);
      }
      cv::approxPolyDP(polyline, simplified, 0.1, false);
      QPainterPath& path = (tracked ? tracked_by_line : by_line)[s.line_id];
      path.moveTo(simplified.front().x, simplified.front().y);
      for (size_t i = 1; i < simplified.size(); ++i) path.lineTo(simplified[i].x, simplified[i].y);
      begin = end;
    }
  }
  for (auto& [line_id, path] : by_line) {
    auto* item = new QGraphicsPathItem(path);
    item->setPen(line_id < 0 ? CosmeticPen(LineColor(-1), 1.5, Qt::DotLine)
                             : CosmeticPen(LineColor(line_id), 2.0));
    item->setToolTip(line_id < 0 ? QStringLiteral("unlabelled (dropped)")
                                 : QStringLiteral("line %1").arg(line_id));
    AddToLayer(Overlay::kSegments, item, 0);
  }
  for (auto& [line_id, path] : tracked_by_line) {
    auto* item = new QGraphicsPathItem(path);
    item->setPen(CosmeticPen(LineColor(line_id), 2.0, Qt::DashLine));
    item->setToolTip(QStringLiteral("line %1, followed where it fades").arg(line_id));
    AddToLayer(Overlay::kSegments, item, 0);
  }
  counts_[static_cast<int>(Overlay::kSegments)] = static_cast<int>(segments.size());
}

void ImageView::SetReferenceColumn(int u) {
  ClearLayer(Overlay::kReferenceColumn);
  if (u < 0 || image_size_.isEmpty()) return;
  QPainterPath path;
  path.moveTo(u + 0.5, 0);
  path.lineTo(u + 0.5, overlay_size_.height());
  auto* item = new QGraphicsPathItem(path);
  item->setPen(CosmeticPen(OverlayColor(Overlay::kReferenceColumn), 1.5, Qt::DashLine));
  item->setToolTip(QStringLiteral("reference column u = %1").arg(u));
  AddToLayer(Overlay::kReferenceColumn, item, 1);
}

namespace {

// Thousands of markers: drawn once into a transparent image at 3x the photo's resolution (at
// most 4096 px wide; stroking them as one path on every repaint takes about half a second).
QGraphicsPixmapItem* MarkerLayer(const QSize& image_size, const std::vector<Sample3D>& samples,
                                 const QColor& color, bool cross) {
  const int layer_scale = LayerScale(image_size, 3);
  QImage layer(image_size * layer_scale, QImage::Format_ARGB32_Premultiplied);
  layer.fill(Qt::transparent);
  QPainter p(&layer);
  p.setRenderHint(QPainter::Antialiasing);
  p.scale(layer_scale, layer_scale);
  QPen pen(color, cross ? 0.45 : 0.35);
  p.setPen(pen);
  p.setBrush(Qt::NoBrush);
  for (const Sample3D& s : samples) {
    const QPointF c = ScenePoint(s.pixel[0], s.pixel[1]);
    if (cross) {
      p.drawLine(c + QPointF(-1.6, -1.6), c + QPointF(1.6, 1.6));
      p.drawLine(c + QPointF(-1.6, 1.6), c + QPointF(1.6, -1.6));
    } else {
      p.drawEllipse(c, 0.9, 0.9);
    }
  }
  p.end();
  auto* item = new QGraphicsPixmapItem(QPixmap::fromImage(layer));
  item->setScale(1.0 / layer_scale);
  item->setTransformationMode(Qt::SmoothTransformation);
  return item;
}

}  // namespace

void ImageView::SetFilledSamples(const std::vector<Sample3D>& samples) {
  ClearLayer(Overlay::kFilled);
  if (image_size_.isEmpty()) return;
  AddToLayer(Overlay::kFilled, MarkerLayer(overlay_size_, samples, OverlayColor(Overlay::kFilled), false),
             static_cast<int>(samples.size()));
}

void ImageView::SetRemovedOutliers(const std::vector<Sample3D>& samples) {
  ClearLayer(Overlay::kOutliers);
  if (image_size_.isEmpty()) return;
  AddToLayer(Overlay::kOutliers,
             MarkerLayer(overlay_size_, samples, OverlayColor(Overlay::kOutliers), true),
             static_cast<int>(samples.size()));
}

void ImageView::SetOcclusionCues(const LinePeaks& peaks) {
  ClearLayer(Overlay::kShadows);
  ClearLayer(Overlay::kRims);
  if (image_size_.isEmpty()) return;
  // Hundreds of short strokes: one path per cue (a pen per stroke would repaint slowly).
  QPainterPath shadows, rims;
  int num_shadows = 0, num_rims = 0;
  for (const auto& column : peaks.columns) {
    for (size_t k = 0; k + 1 < column.size(); ++k) {
      const LinePeak& p = column[k];
      if (!p.shadow_below && !p.flank_below && !p.rim_below) continue;
      const QPointF top = ScenePoint(p.u, p.v), bottom = ScenePoint(p.u, column[k + 1].v);
      // A nearer surface's top flank steps the id by one, as a shadow does: drawn with them.
      const bool one_step = p.shadow_below || p.flank_below;
      QPainterPath& path = one_step ? shadows : rims;
      path.moveTo(top);
      path.lineTo(bottom);
      ++(one_step ? num_shadows : num_rims);
    }
  }
  for (const auto& [overlay, path, count] :
       {std::tuple{Overlay::kShadows, &shadows, num_shadows}, std::tuple{Overlay::kRims, &rims, num_rims}}) {
    auto* item = new QGraphicsPathItem(*path);
    item->setPen(CosmeticPen(OverlayColor(overlay), 1.0, Qt::SolidLine));
    AddToLayer(overlay, item, count);
  }
}

void ImageView::SetMarks(const std::vector<QPointF>& pixels, const QColor& color,
                         double radius_px) {
  for (QGraphicsItem* item : marks_) {
    scene()->removeItem(item);
    delete item;
  }
  marks_.clear();
  if (pixels.empty()) return;
  QPainterPath path;
  for (const QPointF& p : pixels) {
    const QPointF c = ScenePoint(p.x(), p.y());
    path.addEllipse(c, radius_px, radius_px);
    path.moveTo(c - QPointF(radius_px * 0.5, 0));
    path.lineTo(c + QPointF(radius_px * 0.5, 0));
    path.moveTo(c - QPointF(0, radius_px * 0.5));
    path.lineTo(c + QPointF(0, radius_px * 0.5));
  }
  auto* item = new QGraphicsPathItem(path);
  item->setPen(CosmeticPen(color, 2.0));
  item->setZValue(30);
  scene()->addItem(item);
  marks_.push_back(item);
}

void ImageView::SetPolylines(const std::vector<std::vector<QPointF>>& lines,
                             const std::vector<QColor>& colors) {
  for (QGraphicsItem* item : polylines_) {
    scene()->removeItem(item);
    delete item;
  }
  polylines_.clear();
  for (size_t i = 0; i < lines.size(); ++i) {
    if (lines[i].empty()) continue;
    QPainterPath path;
    path.moveTo(ScenePoint(lines[i][0].x(), lines[i][0].y()));
    for (size_t k = 1; k < lines[i].size(); ++k) {
      path.lineTo(ScenePoint(lines[i][k].x(), lines[i][k].y()));
    }
    auto* item = new QGraphicsPathItem(path);
    item->setPen(CosmeticPen(i < colors.size() ? colors[i] : LineColor(static_cast<int>(i)), 2.0));
    item->setZValue(25);
    scene()->addItem(item);
    polylines_.push_back(item);
  }
}

void ImageView::SetOverlayVisible(Overlay overlay, bool visible) {
  const int i = static_cast<int>(overlay);
  visible_[i] = visible;
  for (QGraphicsItem* item : layers_[i]) item->setVisible(visible);
}

bool ImageView::IsOverlayVisible(Overlay overlay) const {
  return visible_[static_cast<int>(overlay)];
}

int ImageView::OverlayElementCount(Overlay overlay) const {
  return counts_[static_cast<int>(overlay)];
}

QRectF ImageView::OverlayBounds(Overlay overlay) const {
  QRectF bounds;
  for (const QGraphicsItem* item : layers_[static_cast<int>(overlay)]) bounds |= item->sceneBoundingRect();
  return bounds;
}

void ImageView::FitToWindow() {
  if (!HasImage()) return;
  fit_ = true;
  fitInView(QRectF(QPointF(0, 0), QSizeF(image_size_)), Qt::KeepAspectRatio);
}

void ImageView::ZoomBy(double factor) {
  fit_ = false;
  scale(factor, factor);
}

void ImageView::wheelEvent(QWheelEvent* event) {
  const double steps = event->angleDelta().y() / 120.0;
  if (steps != 0.0) ZoomBy(std::pow(1.2, steps));
  event->accept();
}

void ImageView::resizeEvent(QResizeEvent* event) {
  QGraphicsView::resizeEvent(event);
  if (fit_) FitToWindow();
}

void ImageView::mouseMoveEvent(QMouseEvent* event) {
  QGraphicsView::mouseMoveEvent(event);
  if (!HasImage()) return;
  const QPointF s = mapToScene(event->pos());
  const bool inside = s.x() >= 0 && s.y() >= 0 && s.x() < image_size_.width() &&
                      s.y() < image_size_.height();
  emit pixelHovered(inside, s.x() - 0.5, s.y() - 0.5);
}

void ImageView::mousePressEvent(QMouseEvent* event) {
  press_pos_ = event->pos();
  QGraphicsView::mousePressEvent(event);
}

void ImageView::mouseReleaseEvent(QMouseEvent* event) {
  QGraphicsView::mouseReleaseEvent(event);
  if (event->button() == Qt::LeftButton && HasImage() &&
      (event->pos() - press_pos_).manhattanLength() < 4) {
    const QPointF s = mapToScene(event->pos());
    emit pixelClicked(s.x() - 0.5, s.y() - 0.5);
  }
}

}  // namespace lasersnap::gui
