// FabScanPi calibration import (issue 7, part 6; SPEC sections 3-4 `lasersnap import-fabscan`).
// FabScanPi fields (see ../shared/data/README.md): camera_matrix K in rotated pixels,
// laser_planes[i] {normal n, distance d} with n.X = d in the camera frame (so c = -d here),
// platform_rotation R and platform_translation t with X_cam = R X_platform + t, platform z the
// turntable axis pointing up, origin on the table surface at the axis.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <variant>
#include <vector>

#include "lasersnap/core/rig.h"

namespace lasersnap::turntable {

// A strict JSON value (RFC 8259: no comments, no trailing commas, no NaN).
struct JsonValue {
  using Array = std::vector<JsonValue>;
  using Object = std::vector<std::pair<std::string, JsonValue>>;  // in file order
  std::variant<std::nullptr_t, bool, double, std::string, Array, Object> value;
  const JsonValue* Find(const std::string& key) const;  // objects only; nullptr if absent
};

// Throws Error(kBadInput) "`what`: invalid JSON at line L, column C: ..." on any defect.
// Nesting deeper than 200 levels is refused (fuzz safety).
JsonValue ParseJson(const std::string& text, const std::string& what);

struct FabscanImportOptions {
  int frames_per_turn = 0;   // step_deg = 360 / N
  int image_rotation_cw_deg = 90;  // FabScanPi cameras are mounted sideways
  bool keep_distortion = false;  // FabScanPi never undistorted its scans (README)
};

// Builds the rig: camera (image size from camera.resolution, swapped for 90/270 rotation),
// laser_planes, turntable {axis_point = t, axis_direction = R e_z (up), step = 360 / N}; the sense of
// rotation is not decided by the recorded frames (see fabscan.cc).
Rig RigFromFabscanJson(const std::string& json_text, const std::string& what,
                       const FabscanImportOptions& options);

}  // namespace lasersnap::turntable
