// Icons of resources/icons/*.svg. The Qt SVG module is not part of the build environment, so a
// small renderer draws the subset of SVG the icons use (svg viewBox, g, path with M L H V C S Q
// Z in absolute and relative form, rect, circle, ellipse, line, polyline, polygon; fill, stroke,
// stroke-width, stroke-linecap, stroke-linejoin, opacity, fill-opacity, stroke-opacity).
#pragma once

#include <QByteArray>
#include <QIcon>
#include <QImage>
#include <QSize>
#include <QString>

namespace lasersnap::gui {

// Renders SVG text into a transparent image of `size`; empty image when it cannot be parsed.
QImage RenderSvg(const QByteArray& svg_text, const QSize& size);

// An icon from a resource such as ":/icons/open.svg", rendered at 16..64 px. Null when missing.
QIcon SvgIcon(const QString& resource_path);

}  // namespace lasersnap::gui
