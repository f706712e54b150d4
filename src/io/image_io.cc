#include "lasersnap/io/image_io.h"

#include <fstream>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/io/atomic_file.h"

namespace lasersnap {
namespace fs = std::filesystem;

cv::Mat ReadImageBgr(const fs::path& path, const std::string& option) {
  const std::string who = (option.empty() ? std::string() : option + ": ") + "'" + path.string() + "'";
  std::error_code ec;
  if (!fs::exists(path, ec)) ThrowBadInput(who + " does not exist");
  if (fs::is_directory(path, ec)) ThrowBadInput(who + " is a folder, expected an image file");
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) ThrowBadInput(who + " cannot be opened for reading");
  }
  cv::Mat image;
  try {
    // Pixels as stored: EXIF orientation is ignored so the rig's image_rotation_cw_deg (SPEC
    // section 3) is the only rotation ever applied. 16-bit images are scaled to 8 bits and grey
    // images expanded to three channels by IMREAD_COLOR.
    image = cv::imread(path.string(), cv::IMREAD_COLOR | cv::IMREAD_IGNORE_ORIENTATION);
  } catch (const cv::Exception& e) {
    ThrowBadInput(who + " could not be decoded as an image (" + e.err + ")");
  }
  if (image.empty()) {
    ThrowBadInput(who + " is not a readable image (JPEG, PNG, TIFF, BMP ...)");
  }
  if (image.type() != CV_8UC3) {
    cv::Mat converted;
    if (image.channels() == 1) {
      cv::cvtColor(image, converted, cv::COLOR_GRAY2BGR);
    } else if (image.channels() == 4) {
      cv::cvtColor(image, converted, cv::COLOR_BGRA2BGR);
    } else {
      converted = image;
    }
    if (converted.depth() != CV_8U) converted.convertTo(converted, CV_8U);
    image = converted;
  }
  return image;
}

void WriteImageAtomically(const cv::Mat& image, const fs::path& path) {
  if (image.empty()) throw Error(ExitCode::kOther, "cannot write '" + path.string() + "': empty image");
  // Encode first: an unsupported extension or image type fails before anything touches disk.
  std::vector<uchar> bytes;
  bool ok = false;
  try {
    ok = cv::imencode(path.extension().string(), image, bytes);
  } catch (const cv::Exception& e) {
    throw Error(ExitCode::kOther, "cannot encode '" + path.string() + "' as " +
                                      path.extension().string() + " (" + e.err + ")");
  }
  if (!ok) {
    throw Error(ExitCode::kOther, "cannot encode '" + path.string() + "' as " + path.extension().string());
  }
  WriteFileAtomically(path, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error(ExitCode::kOther, "cannot create '" + tmp.string() + "'");
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) throw Error(ExitCode::kOther, "cannot write '" + tmp.string() + "' (disk full?)");
  });
}

}  // namespace lasersnap
