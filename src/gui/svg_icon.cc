#include "svg_icon.h"

#include <QColor>
#include <QFile>
#include <QPainter>
#include <QPainterPath>
#include <QPixmap>
#include <QXmlStreamReader>

#include <cctype>
#include <vector>

// The icons are compiled into the static lasersnap_gui library; a static library's resource
// initializer is dropped by the linker unless referenced, so register them explicitly.
static void InitLasersnapResources() { Q_INIT_RESOURCE(lasersnap); }

namespace lasersnap::gui {
namespace {

struct Style {
  QString fill = QStringLiteral("#000000");
  QString stroke = QStringLiteral("none");
  double stroke_width = 1.0;
  Qt::PenCapStyle cap = Qt::FlatCap;
  Qt::PenJoinStyle join = Qt::MiterJoin;
  double opacity = 1.0;
  double fill_opacity = 1.0;
  double stroke_opacity = 1.0;
};

void ApplyAttributes(const QXmlStreamAttributes& a, Style& s) {
  if (a.hasAttribute("fill")) s.fill = a.value("fill").toString();
  if (a.hasAttribute("stroke")) s.stroke = a.value("stroke").toString();
  if (a.hasAttribute("stroke-width")) s.stroke_width = a.value("stroke-width").toDouble();
  if (a.hasAttribute("opacity")) s.opacity *= a.value("opacity").toDouble();
  if (a.hasAttribute("fill-opacity")) s.fill_opacity = a.value("fill-opacity").toDouble();
  if (a.hasAttribute("stroke-opacity")) s.stroke_opacity = a.value("stroke-opacity").toDouble();
  if (a.hasAttribute("stroke-linecap")) {
    const auto v = a.value("stroke-linecap");
    s.cap = v == QLatin1String("round")    ? Qt::RoundCap
            : v == QLatin1String("square") ? Qt::SquareCap
                                           : Qt::FlatCap;
  }
  if (a.hasAttribute("stroke-linejoin")) {
    const auto v = a.value("stroke-linejoin");
    s.join = v == QLatin1String("round")   ? Qt::RoundJoin
             : v == QLatin1String("bevel") ? Qt::BevelJoin
                                           : Qt::MiterJoin;
  }
}

// Reads the numbers of a path's data or a points list.
class NumberReader {
 public:
  explicit NumberReader(const QString& text) : t_(text) {}
  void SkipSeparators() {
    while (i_ < t_.size() && (t_[i_].isSpace() || t_[i_] == ',')) ++i_;
  }
  bool AtNumber() {
    SkipSeparators();
    if (i_ >= t_.size()) return false;
    const QChar c = t_[i_];
    return c.isDigit() || c == '-' || c == '+' || c == '.';
  }
  bool AtEnd() {
    SkipSeparators();
    return i_ >= t_.size();
  }
  QChar TakeCommand() {
    SkipSeparators();
    return i_ < t_.size() ? t_[i_++] : QChar();
  }
  double Number() {
    SkipSeparators();
    const int start = i_;
    if (i_ < t_.size() && (t_[i_] == '-' || t_[i_] == '+')) ++i_;
    bool seen_dot = false;
    while (i_ < t_.size() && (t_[i_].isDigit() || (t_[i_] == '.' && !seen_dot))) {
      if (t_[i_] == '.') seen_dot = true;
      ++i_;
    }
    if (i_ < t_.size() && (t_[i_] == 'e' || t_[i_] == 'E')) {
      ++i_;
      if (i_ < t_.size() && (t_[i_] == '-' || t_[i_] == '+')) ++i_;
      while (i_ < t_.size() && t_[i_].isDigit()) ++i_;
    }
    return t_.mid(start, i_ - start).toDouble();
  }

 private:
  const QString& t_;
  int i_ = 0;
};

QPainterPath ParsePathData(const QString& d) {
  QPainterPath path;
  NumberReader r(d);
  QPointF cur, start, last_ctrl;
  QChar cmd, prev_cmd;
  while (!r.AtEnd()) {
    if (!r.AtNumber()) cmd = r.TakeCommand();
    const bool rel = cmd.isLower();
    const QPointF base = rel ? cur : QPointF(0, 0);
    switch (cmd.toUpper().toLatin1()) {
      case 'M': {
        const double x = r.Number(), y = r.Number();
        cur = base + QPointF(x, y);
        path.moveTo(cur);
        start = cur;
        cmd = rel ? 'l' : 'L';  // further pairs are line-tos
        break;
      }
      case 'L': {
        const double x = r.Number(), y = r.Number();
        cur = base + QPointF(x, y);
        path.lineTo(cur);
        break;
      }
      case 'H': {
        const double x = r.Number();
        cur.setX(rel ? cur.x() + x : x);
        path.lineTo(cur);
        break;
      }
      case 'V': {
        const double y = r.Number();
        cur.setY(rel ? cur.y() + y : y);
        path.lineTo(cur);
        break;
      }
      case 'C': {
        const double a = r.Number(), b = r.Number(), c = r.Number(), e = r.Number(),
                     f = r.Number(), g = r.Number();
        const QPointF c1 = base + QPointF(a, b), c2 = base + QPointF(c, e);
        cur = base + QPointF(f, g);
        path.cubicTo(c1, c2, cur);
        last_ctrl = c2;
        break;
      }
      case 'S': {
        const double c = r.Number(), e = r.Number(), f = r.Number(), g = r.Number();
        const bool smooth = prev_cmd.toUpper() == 'C' || prev_cmd.toUpper() == 'S';
        const QPointF c1 = smooth ? 2 * cur - last_ctrl : cur;
        const QPointF c2 = base + QPointF(c, e);
        cur = base + QPointF(f, g);
        path.cubicTo(c1, c2, cur);
        last_ctrl = c2;
        break;
      }
      case 'Q': {
        const double a = r.Number(), b = r.Number(), f = r.Number(), g = r.Number();
        const QPointF c1 = base + QPointF(a, b);
        cur = base + QPointF(f, g);
        path.quadTo(c1, cur);
        break;
      }
      case 'Z':
        path.closeSubpath();
        cur = start;
        break;
      default:
        return path;  // unsupported command: draw what was read
    }
    prev_cmd = cmd;
  }
  return path;
}

QPolygonF ParsePoints(const QString& text) {
  QPolygonF poly;
  NumberReader r(text);
  while (r.AtNumber()) {
    const double x = r.Number();
    if (!r.AtNumber()) break;
    poly << QPointF(x, r.Number());
  }
  return poly;
}

void DrawShape(QPainter& p, const QPainterPath& shape, const Style& s, bool fillable) {
  p.save();
  p.setOpacity(s.opacity);
  if (fillable && s.fill != QLatin1String("none")) {
    QColor c(s.fill);
    c.setAlphaF(c.alphaF() * s.fill_opacity);
    p.fillPath(shape, c);
  }
  if (s.stroke != QLatin1String("none")) {
    QColor c(s.stroke);
    c.setAlphaF(c.alphaF() * s.stroke_opacity);
    QPen pen(c, s.stroke_width, Qt::SolidLine, s.cap, s.join);
    p.strokePath(shape, pen);
  }
  p.restore();
}

}  // namespace

QImage RenderSvg(const QByteArray& svg_text, const QSize& size) {
  QXmlStreamReader xml(svg_text);
  QImage image(size, QImage::Format_ARGB32_Premultiplied);
  image.fill(Qt::transparent);
  QPainter p(&image);
  p.setRenderHint(QPainter::Antialiasing);
  std::vector<Style> stack{Style()};
  bool seen_svg = false;
  while (!xml.atEnd()) {
    const auto token = xml.readNext();
    if (token == QXmlStreamReader::EndElement) {
      if (stack.size() > 1) stack.pop_back();
      continue;
    }
    if (token != QXmlStreamReader::StartElement) continue;
    const auto a = xml.attributes();
    Style s = stack.back();
    ApplyAttributes(a, s);
    stack.push_back(s);
    const auto name = xml.name();
    auto num = [&a](const char* key) { return a.value(QLatin1String(key)).toDouble(); };
    if (name == QLatin1String("svg")) {
      seen_svg = true;
      QRectF box(0, 0, 24, 24);
      if (a.hasAttribute("viewBox")) {
        QPolygonF vb = ParsePoints(a.value("viewBox").toString());
        if (vb.size() == 2) box = QRectF(vb[0], QSizeF(vb[1].x(), vb[1].y()));
      }
      p.scale(size.width() / box.width(), size.height() / box.height());
      p.translate(-box.topLeft());
      continue;
    }
    QPainterPath shape;
    bool fillable = true;
    if (name == QLatin1String("path")) {
      shape = ParsePathData(a.value("d").toString());
    } else if (name == QLatin1String("rect")) {
      const double rx = a.hasAttribute("rx") ? num("rx") : 0.0;
      shape.addRoundedRect(QRectF(num("x"), num("y"), num("width"), num("height")), rx, rx);
    } else if (name == QLatin1String("circle")) {
      shape.addEllipse(QPointF(num("cx"), num("cy")), num("r"), num("r"));
    } else if (name == QLatin1String("ellipse")) {
      shape.addEllipse(QPointF(num("cx"), num("cy")), num("rx"), num("ry"));
    } else if (name == QLatin1String("line")) {
      shape.moveTo(num("x1"), num("y1"));
      shape.lineTo(num("x2"), num("y2"));
      fillable = false;
    } else if (name == QLatin1String("polyline") || name == QLatin1String("polygon")) {
      const QPolygonF poly = ParsePoints(a.value("points").toString());
      if (!poly.isEmpty()) {
        shape.addPolygon(poly);
        if (name == QLatin1String("polygon")) shape.closeSubpath();
      }
      fillable = name == QLatin1String("polygon");
    } else {
      continue;  // g and unknown elements only carry style
    }
    DrawShape(p, shape, s, fillable);
  }
  p.end();
  if (xml.hasError() || !seen_svg) return {};
  return image;
}

QIcon SvgIcon(const QString& resource_path) {
  static const bool resources_ready = (InitLasersnapResources(), true);
  (void)resources_ready;
  QFile file(resource_path);
  if (!file.open(QIODevice::ReadOnly)) return {};
  const QByteArray text = file.readAll();
  QIcon icon;
  for (int px : {16, 22, 24, 32, 48, 64}) {
    const QImage image = RenderSvg(text, QSize(px, px));
    if (!image.isNull()) icon.addPixmap(QPixmap::fromImage(image));
  }
  return icon;
}

}  // namespace lasersnap::gui
