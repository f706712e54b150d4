#include "image_convert.h"

#include <QFile>

#include <opencv2/imgproc.hpp>

namespace lasersnap::gui {

QImage MatToQImage(const cv::Mat& image) {
  if (image.empty()) return {};
  if (image.type() == CV_8UC1) {
    QImage grey(image.data, image.cols, image.rows, static_cast<int>(image.step),
                QImage::Format_Grayscale8);
    return grey.copy();
  }
  cv::Mat rgb;
  if (image.type() == CV_8UC3) {
    cv::cvtColor(image, rgb, cv::COLOR_BGR2RGB);
  } else if (image.type() == CV_8UC4) {
    cv::cvtColor(image, rgb, cv::COLOR_BGRA2RGB);
  } else {
    return {};
  }
  QImage wrapped(rgb.data, rgb.cols, rgb.rows, static_cast<int>(rgb.step), QImage::Format_RGB888);
  return wrapped.copy();
}

QString PathToQString(const std::string& path) { return QFile::decodeName(path.c_str()); }

std::string QStringToPath(const QString& path) { return QFile::encodeName(path).toStdString(); }

}  // namespace lasersnap::gui
