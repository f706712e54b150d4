// A zoomable photo view (QGraphicsView) with switchable overlays of the pipeline's stages
// (core/reconstruction.h): extracted peaks (4.1), segments in pseudo-colours by line id as in
// the paper's Figure 10(c) (4.2), the reference column, hole-filling samples (4.3.1) and
// removed outliers (4.3). Scene coordinates are image pixels; pixel (u, v) (SPEC 1: the centre
// of the top-left pixel is (0, 0)) is drawn at scene point (u + 0.5, v + 0.5).
#pragma once

#include <QColor>
#include <QGraphicsView>
#include <QImage>
#include <QPointF>

#include <array>
#include <vector>

#include "lasersnap/core/reconstruction.h"

class QGraphicsPixmapItem;
class QGraphicsItem;
class QGraphicsSimpleTextItem;

namespace lasersnap::gui {

enum class Overlay { kPeaks = 0, kSegments, kReferenceColumn, kFilled, kOutliers, kShadows, kRims };
constexpr int kNumOverlays = 7;
const char* OverlayName(Overlay overlay);  // "Extracted peaks", "Segments by line", ...
const char* OverlayHint(Overlay overlay);  // one sentence, for the toggle's tooltip
QColor OverlayColor(Overlay overlay);      // the legend swatch colour
// Pseudo-colour of line `line_id` (neighbouring lines get well separated hues); grey for -1.
QColor LineColor(int line_id);

class ImageView : public QGraphicsView {
  Q_OBJECT

 public:
  explicit ImageView(QWidget* parent = nullptr);

  void SetImage(const QImage& image);  // keeps overlays only if the size is unchanged
  bool HasImage() const { return !image_size_.isEmpty(); }
  QSize image_size() const { return image_size_; }
  void SetPlaceholderText(const QString& text);

  void ClearOverlays();
  // The size of the photo the overlays' pixel positions refer to: a reconstruction's working
  // size (ReconstructionResult::working_scale), drawn scaled onto the shown photo. The shown
  // photo's own size until set; a new size clears the overlays.
  void SetOverlaySize(const QSize& size);
  void SetPeaks(const LinePeaks& peaks);
  void SetSegments(const std::vector<Segment>& segments);
  void SetReferenceColumn(int u);
  void SetFilledSamples(const std::vector<Sample3D>& samples);
  void SetRemovedOutliers(const std::vector<Sample3D>& samples);
  // The gaps the labeller treats specially: laser shadows and nearer surfaces' top flanks
  // (LinePeak::shadow_below, flank_below; the id steps by one across them) and rim gaps
  // (rim_below, no vote across them), each a vertical stroke from the flagged peak down to the
  // next peak of its column.
  void SetOcclusionCues(const LinePeaks& peaks);

  // Extra marks drawn by the calibration wizard: detected corners, wall lines, ruler clicks.
  void SetMarks(const std::vector<QPointF>& pixels, const QColor& color, double radius_px);
  void SetPolylines(const std::vector<std::vector<QPointF>>& lines,
                    const std::vector<QColor>& colors);

  void SetOverlayVisible(Overlay overlay, bool visible);
  bool IsOverlayVisible(Overlay overlay) const;
  // Number of elements drawn by an overlay (peaks, segments, ...), for the legend and tests.
  int OverlayElementCount(Overlay overlay) const;
  // Where an overlay is drawn, in the shown photo's pixels (scene coordinates), for tests.
  QRectF OverlayBounds(Overlay overlay) const;

  void FitToWindow();
  void ZoomBy(double factor);

 signals:
  void pixelHovered(bool inside, double u, double v);
  void pixelClicked(double u, double v);  // left click (not a drag), image pixels

 protected:
  void wheelEvent(QWheelEvent* event) override;
  void resizeEvent(QResizeEvent* event) override;
  void mouseMoveEvent(QMouseEvent* event) override;
  void mousePressEvent(QMouseEvent* event) override;
  void mouseReleaseEvent(QMouseEvent* event) override;

 private:
  void ClearLayer(Overlay overlay);
  void AddToLayer(Overlay overlay, QGraphicsItem* item, int elements);

  QGraphicsPixmapItem* photo_ = nullptr;
  QGraphicsSimpleTextItem* placeholder_ = nullptr;
  QSize image_size_;
  QSize overlay_size_;  // see SetOverlaySize
  std::array<std::vector<QGraphicsItem*>, kNumOverlays> layers_;
  std::array<int, kNumOverlays> counts_{};
  std::array<bool, kNumOverlays> visible_{};
  std::vector<QGraphicsItem*> marks_;
  std::vector<QGraphicsItem*> polylines_;
  bool fit_ = true;
  QPoint press_pos_;
};

}  // namespace lasersnap::gui
