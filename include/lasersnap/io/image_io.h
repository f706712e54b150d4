// Image reading with the error conventions of SPEC section 4.
#pragma once

#include <filesystem>
#include <string>

#include <opencv2/core.hpp>

namespace lasersnap {

// Reads a colour image (CV_8UC3, BGR). Throws Error(kBadInput) naming `option` and the path
// when the file is missing, unreadable or not a decodable image.
cv::Mat ReadImageBgr(const std::filesystem::path& path, const std::string& option);

// Writes an image atomically (format from the extension).
void WriteImageAtomically(const cv::Mat& image, const std::filesystem::path& path);

}  // namespace lasersnap
