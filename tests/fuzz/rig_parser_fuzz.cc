// Fuzz entry point for the rig parser (issue 2): ParseRigYaml must either return a valid rig or
// throw lasersnap::Error; any other exception, crash, hang or sanitizer report is a finding.
// When a rig is accepted, it must also survive RigToYaml -> ParseRigYaml with identical known
// fields, and RigToYaml must be a fixed point of that rewrite.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "lasersnap/core/error.h"
#include "lasersnap/io/rig_file.h"

namespace {

[[noreturn]] void Finding(const char* what) {
  std::fprintf(stderr, "rig_parser_fuzz: %s\n", what);
  std::abort();
}

bool SameKnownFields(const lasersnap::Rig& a, const lasersnap::Rig& b) {
  if (a.camera.image_width != b.camera.image_width || a.camera.image_height != b.camera.image_height ||
      a.camera.camera_matrix != b.camera.camera_matrix || a.image_rotation_cw_deg != b.image_rotation_cw_deg) {
    return false;
  }
  // Empty distortion is written as five zeros.
  const auto dist_a = a.camera.distortion.empty() ? std::vector<double>(5, 0.0) : a.camera.distortion;
  if (dist_a != b.camera.distortion) return false;
  if (a.raster.has_value() != b.raster.has_value() || a.turntable.has_value() != b.turntable.has_value() ||
      a.laser_planes.size() != b.laser_planes.size()) {
    return false;
  }
  if (a.raster && (a.raster->baseline_d_mm != b.raster->baseline_d_mm ||
                   a.raster->offset_a_mm != b.raster->offset_a_mm ||
                   a.raster->elevation_angles_deg != b.raster->elevation_angles_deg)) {
    return false;
  }
  for (size_t i = 0; i < a.laser_planes.size(); ++i) {
    if (a.laser_planes[i].normal_in_cam != b.laser_planes[i].normal_in_cam ||
        a.laser_planes[i].c_mm != b.laser_planes[i].c_mm) {
      return false;
    }
  }
  if (a.turntable && (a.turntable->axis_point_in_cam_mm != b.turntable->axis_point_in_cam_mm ||
                      a.turntable->axis_direction_in_cam != b.turntable->axis_direction_in_cam ||
                      a.turntable->step_deg != b.turntable->step_deg)) {
    return false;
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  lasersnap::Rig rig;
  try {
    rig = lasersnap::ParseRigYaml(text, "fuzz.yml");
  } catch (const lasersnap::Error& e) {
    if (e.code() != lasersnap::ExitCode::kBadInput) Finding("parser threw an Error that is not kBadInput");
    if (std::string(e.what()).find('\n') != std::string::npos) Finding("error message is not one line");
    return 0;
  }
  // Accepted: the rewrite must keep it.
  std::string rewritten;
  try {
    rewritten = lasersnap::RigToYaml(rig);
  } catch (const lasersnap::Error&) {
    return 0;  // an unknown key OpenCV cannot write back (reported as kBadInput): acceptable
  }
  lasersnap::Rig again;
  try {
    again = lasersnap::ParseRigYaml(rewritten, "rewritten.yml");
  } catch (const lasersnap::Error& e) {
    std::fprintf(stderr, "%s\n--- rewritten ---\n%s\n", e.what(), rewritten.c_str());
    Finding("RigToYaml wrote a file ParseRigYaml refuses");
  }
  if (!SameKnownFields(rig, again)) Finding("rewrite changed a known field");
  if (lasersnap::RigToYaml(again) != rewritten) Finding("RigToYaml is not a fixed point");
  return 0;
}
