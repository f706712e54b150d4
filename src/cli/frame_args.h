// The frame-processing options that every command reading turntable frames offers (line
// threshold, region of interest, undistortion), declared and read in one place.
#pragma once

#include "args.h"
#include "lasersnap/turntable/frame_processing.h"

namespace lasersnap::cli {

inline ArgParser& AddFrameOptions(ArgParser& args) {
  return args.Option("threshold", "N", "laser peak threshold, 0-255", false, "30")
      .Option("roi-radius-mm", "R", "keep points within R of the axis", false, "80")
      .Option("roi-min-height-mm", "H", "keep points higher than H above the table (drops the table)", false, "2.0")
      .Option("roi-max-height-mm", "H", "keep points lower than H", false, "300")
      .Flag("no-roi", "keep every triangulated point")
      .Flag("no-undistort", "do not undistort the line pixels (as FabScanPi)");
}

inline void ReadFrameOptions(const ArgParser& args, turntable::FrameOptions& frame) {
  frame.line.threshold = args.GetDouble("threshold");
  frame.roi.radius_mm = args.GetDouble("roi-radius-mm");
  frame.roi.min_height_mm = args.GetDouble("roi-min-height-mm");
  frame.roi.max_height_mm = args.GetDouble("roi-max-height-mm");
  frame.roi.enabled = !args.Has("no-roi");
  frame.undistort = !args.Has("no-undistort");
}

}  // namespace lasersnap::cli
