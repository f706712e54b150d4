// lasersnap import-fabscan: FabScanPi calibration JSON -> rig file (SPEC sections 3-4).
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "args.h"
#include "commands.h"
#include "lasersnap/core/error.h"
#include "lasersnap/io/atomic_file.h"
#include "lasersnap/io/rig_file.h"
#include "lasersnap/turntable/fabscan.h"

namespace lasersnap::cli {

int RunImportFabscan(int argc, char** argv) {
  ArgParser args("import-fabscan",
                 "Turns a FabScanPi calibration (JSON config) into a LaserSnap rig file: camera\n"
                 "matrix, laser planes (n.X = distance becomes n.X + c = 0 with c = -distance),\n"
                 "turntable axis from platform_rotation/translation, image_rotation_cw_deg 90.");
  args.Option("config", "FABSCAN.json", "FabScanPi config with a 'calibration' section", true)
      .Option("frames-per-turn", "N", "frames in a full turn (step_deg = 360 / N)", true)
      .Option("output", "RIG.yml", "rig file to write", true)
      .Option("rotation", "DEG", "image_rotation_cw_deg of the frames (0, 90, 180, 270)", false, "90")
      .Flag("keep-distortion", "copy distortion_vector (FabScanPi itself never undistorted its scans)");
  if (!args.Parse(argc, argv)) return 0;
  const std::string output = args.Get("output");
  CheckOutputPathWritable(output, "--output");
  const std::string config = args.Get("config");
  std::ifstream in(config, std::ios::binary);
  if (!in) ThrowBadInput("--config " + config + ": cannot open the file");
  std::stringstream text;
  text << in.rdbuf();
  if (in.bad()) ThrowBadInput("--config " + config + ": read error");
  turntable::FabscanImportOptions options;
  options.frames_per_turn = args.GetInt("frames-per-turn");
  options.image_rotation_cw_deg = args.GetInt("rotation");
  if (options.image_rotation_cw_deg % 90 != 0 || options.image_rotation_cw_deg < 0 ||
      options.image_rotation_cw_deg > 270) {
    ThrowUsage("--rotation must be 0, 90, 180 or 270");
  }
  options.keep_distortion = args.Has("keep-distortion");
  const Rig rig = turntable::RigFromFabscanJson(text.str(), "--config " + config, options);
  WriteRigFile(rig, output);
  std::printf("wrote %s: %dx%d (rotated %d deg), %zu laser plane(s), axis through (%.2f, %.2f, %.2f) mm, "
              "step %.4f deg\n",
              output.c_str(), rig.camera.image_width, rig.camera.image_height, rig.image_rotation_cw_deg,
              rig.laser_planes.size(), rig.turntable->axis_point_in_cam_mm[0],
              rig.turntable->axis_point_in_cam_mm[1], rig.turntable->axis_point_in_cam_mm[2],
              rig.turntable->step_deg);
  return 0;
}

}  // namespace lasersnap::cli
