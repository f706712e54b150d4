// The local background of the line extraction (internal to the core library; tested alone).
#pragma once

#include <opencv2/core.hpp>

namespace lasersnap {

// The minimum of s (CV_32F) over rows v +- half_window in every column, the rows beyond the
// image taken as its edge rows: cv::erode with a (2 half_window + 1) x 1 kernel and
// BORDER_REPLICATE, exactly.
cv::Mat VerticalMinimum(const cv::Mat& s, int half_window);

}  // namespace lasersnap
