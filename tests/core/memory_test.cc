// RetainFreedMemory (memory.h): repeated work reuses its buffers instead of touching fresh pages.
#include <sys/resource.h>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "lasersnap/core/memory.h"
#include "lasersnap/core/reconstruction.h"

namespace lasersnap {
namespace {

long MinorPageFaults() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_minflt;
}

// A third extraction of the same photo in one process (the studio re-runs the reconstruction
// on every parameter change) touches no fresh memory. Without the setting glibc hands each
// freed image buffer (1.2 MB at 640x480) back to the system, and this extraction took about
// 2000 page faults, most of its time on a virtual machine.
TEST(Memory, ARepeatedExtractionTouchesNoFreshPages) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer's allocator ignores mallopt";
#endif
  RetainFreedMemory();
  // On one thread: worker threads allocate from arenas of their own, which grow the first time
  // a worker takes a band of rows, whichever run that is under load.
  cv::setNumThreads(1);
  cv::Mat laser(480, 640, CV_8UC3, cv::Scalar(12, 12, 12));
  for (int v = 20; v < 470; v += 7) cv::line(laser, {0, v}, {639, v}, cv::Scalar(40, 40, 220), 2);
  cv::GaussianBlur(laser, laser, cv::Size(5, 5), 1.0);
  const cv::Mat texture(480, 640, CV_8UC3, cv::Scalar(150, 150, 150));
  for (int warm_up = 0; warm_up < 2; ++warm_up) ExtractLinePeaks(laser, LineExtractionOptions{}, texture);
  const long before = MinorPageFaults();
  const LinePeaks peaks = ExtractLinePeaks(laser, LineExtractionOptions{}, texture);
  const long touched = MinorPageFaults() - before;
  EXPECT_GT(peaks.Count(), 30000u);
  EXPECT_LT(touched, 100) << "page faults";
}

}  // namespace
}  // namespace lasersnap
