// Conversions between OpenCV images and Qt images for display (no algorithm).
#pragma once

#include <QImage>
#include <QString>

#include <opencv2/core.hpp>

namespace lasersnap::gui {

// CV_8UC3 BGR (or CV_8UC1 grey) -> deep-copied QImage (RGB888 / Grayscale8). Empty on empty.
QImage MatToQImage(const cv::Mat& image);

// Local-8-bit-safe conversions of file system paths.
QString PathToQString(const std::string& path);
std::string QStringToPath(const QString& path);

}  // namespace lasersnap::gui
