// A whole turntable scan from frames (issue 7, parts 1-2; SPEC section 4 `lasersnap turntable`):
// frames in file-name order -> ProcessFrame each (in parallel) -> MergeAndOrient ->
// ReconstructSurface. Entry point for the CLI, the hardware scan command, the GUI and the bench.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "lasersnap/core/mesh.h"
#include "lasersnap/core/progress.h"
#include "lasersnap/core/rig.h"
#include "lasersnap/turntable/frame_processing.h"
#include "lasersnap/turntable/surface.h"

namespace lasersnap::turntable {

// The images of `dir` (.png .jpg .jpeg .tif .tiff .bmp, case-insensitive) in file-name order.
// Throws Error(kBadInput) naming `option` when the folder is missing or holds no image.
std::vector<std::filesystem::path> ListFrameFiles(const std::filesystem::path& dir,
                                                  const std::string& option);

// One laser view of a frame: which plane lit it and where in the image its line may be.
struct LaserView {
  int laser_index = 0;
  int u_begin = 0;  // column range searched (two lines in one frame: split at a column)
  int u_end = 0;    // 0 = image width
};

// Repeated frames (a stalled table or a stale camera buffer delivers the previous view again,
// as in the FabScanPi data): frame i repeats the previous used frame when, over the image rows
// where both found their line in the ROI (same laser view), the median |u_i - u_prev| is below
// max_shift_px AND below typical_share x the median of that shift over all consecutive pairs
// of the scan. The second test keeps every frame of an object that looks the same at every
// angle (rotationally symmetric about the axis), whose shifts are all at the noise level.
// Measured: virtual turntable (640x480, JPEG): stale copies 0.000-0.038 px, genuine frames
// >= 0.33 px (median 1.8). FabScanPi 1_1 (1232x1640): the documented repeats 001, 031, 032
// are new captures that move 0.20-0.25 px (0.08-0.10 of the typical 2.55 px; 030 moves
// 0.58 px), the nearest genuine frame 0.29 px; the defaults (for stale copies) leave them,
// max_shift_px 0.3 with typical_share 0.1 finds exactly 001, 031, 032.
struct RepeatedFrameOptions {
  bool detect = true;
  bool skip = true;             // drop detected repeats (false: only report them)
  double max_shift_px = 0.1;
  double typical_share = 0.25;
  int min_common_rows = 20;     // fewer rows in common: no decision (frame kept)
  void Check() const;
};

struct ScanOptions {
  FrameOptions frame;
  RepeatedFrameOptions repeats;
  MergeOptions merge;
  SurfaceOptions surface;
  std::vector<LaserView> lasers{LaserView{}};  // one entry per line in each frame
  int frame_stride = 1;      // use every n-th frame (frame index k stays the file's position)
  bool allow_rescale = false;
  bool points_only = false;  // stop after merging (no surface)
  // Table position of each frame in steps (frame i was taken at frame_positions[i] * step_deg),
  // for scanners whose table stalled or whose camera delivered stale frames; NaN = skip the
  // frame. Empty: frame i at position i.
  std::vector<double> frame_positions;
  void Check() const;
};

struct ScanResult {
  std::vector<ScanPoint> points;  // all frames, object frame
  OrientedCloud cloud;            // merged, oriented
  MergeStats merge_stats;
  Mesh mesh;                      // empty faces with points_only
  std::vector<std::pair<std::string, double>> stage_ms;  // per-stage timings, in order
  int frames_used = 0;
  // Repeated frames found (file positions i), skipped unless repeats.skip is false, and the
  // median line shift (px) of each used frame against the previous one (NaN: no decision).
  std::vector<int> repeated_frames;
  std::vector<double> frame_shift_px;
  // Thread time summed over the workers of "process frames": getting (reading, decoding)
  // the frames vs extracting and triangulating their lines, ms.
  double read_thread_ms = 0.0;
  double lines_thread_ms = 0.0;
};

// A source of frames: returns the raw laser photo of frame i (as taken) and its laser-off
// colour photo (or an empty Mat). Called from worker threads, each frame once, so reading and
// decoding run in parallel with processing and only a few frames are held at a time.
using FrameSource = std::function<std::pair<cv::Mat, cv::Mat>(size_t frame_index)>;
ScanResult ScanFromSource(size_t num_frames, const FrameSource& get_frame, const Rig& rig,
                          const ScanOptions& options, ProgressSink* progress = nullptr);

// Frames already in memory (raw photos as taken: rotation is applied here). color_frames: the
// matching laser-off frames, or empty. Frame i has table angle i * step_deg.
ScanResult ScanFromImages(const std::vector<cv::Mat>& frames, const std::vector<cv::Mat>& color_frames,
                          const Rig& rig, const ScanOptions& options, ProgressSink* progress = nullptr);

// Frames from files (read lazily, a few at a time, so 400 large frames do not fill memory).
ScanResult ScanFromFiles(const std::vector<std::filesystem::path>& frames,
                         const std::vector<std::filesystem::path>& color_frames, const Rig& rig,
                         const ScanOptions& options, ProgressSink* progress = nullptr);

// Points to a mesh with vertices only (PLY --points-only), colours and normals kept.
Mesh CloudAsMesh(const OrientedCloud& cloud);

// JSON summary: counts, topology, per-stage timings in ms.
std::string ScanReportJson(const ScanResult& result);

}  // namespace lasersnap::turntable
