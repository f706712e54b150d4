// lasersnap calibrate-turntable: checkerboard photos on the turntable + camera file -> rig file
// with laser plane(s) and the turntable axis (SPEC sections 3-4; issue 7 part 3).
#include <algorithm>
#include <cstdio>
#include <string>

#include "args.h"
#include "commands.h"
#include "lasersnap/core/error.h"
#include "lasersnap/io/atomic_file.h"
#include "lasersnap/io/image_io.h"
#include "lasersnap/io/rig_file.h"
#include "lasersnap/turntable/calibration.h"
#include "lasersnap/turntable/scan.h"

namespace lasersnap::cli {

int RunCalibrateTurntable(int argc, char** argv) {
  ArgParser args("calibrate-turntable",
                 "Calibrates the laser plane(s) and the turntable axis from photos of a checkerboard\n"
                 "standing upright on the table, taken at several table angles (in order of\n"
                 "increasing angle): one laser-off photo per angle and, per laser, one with that\n"
                 "laser on. Stand the board a little off the axis (10-20 mm behind it) and turn it\n"
                 "from -70 to +70 degrees in steps of about 7 (20 or more photos).");
  args.Option("camera", "CAMERA.yml", "camera file with the intrinsics (calibrate-camera)", true)
      .Option("board-images", "DIR", "laser-off board photos, one per table angle, in file-name order", true)
      .MultiOption("laser-images", "DIR...", "per laser, a folder of laser-on photos in the same order", true)
      .Option("board", "COLSxROWS", "inner corners of the checkerboard", true)
      .Option("square-mm", "S", "side of a square in mm", true)
      .Option("origin-height-mm", "H", "height of the lowest row of inner corners above the table", true)
      .Option("step-deg", "DEG", "table rotation between scan frames written to the rig")
      .Option("frames-per-turn", "N", "alternative to --step-deg: step = 360 / N")
      .Option("output", "RIG.yml", "rig file to write", true)
      .Flag("allow-rescale", "resize photos whose size differs from the camera's (not recommended)");
  if (!args.Parse(argc, argv)) return 0;
  const std::string output = args.Get("output");
  CheckOutputPathWritable(output, "--output");
  turntable::StandingBoardSpec board;
  {
    const std::string text = args.Get("board");
    int cols = 0, rows = 0;
    char extra = 0;
    if (std::sscanf(text.c_str(), "%dx%d%c", &cols, &rows, &extra) != 2) {
      ThrowUsage("--board needs COLSxROWS inner corners, e.g. 9x6, got '" + text + "'");
    }
    board.inner_cols = cols;
    board.inner_rows = rows;
  }
  board.square_mm = args.GetDouble("square-mm");
  board.origin_height_mm = args.GetDouble("origin-height-mm");
  board.Check();
  double step_deg = 0;
  if (args.Has("step-deg") == args.Has("frames-per-turn")) ThrowUsage("give exactly one of --step-deg and --frames-per-turn");
  if (args.Has("step-deg")) {
    step_deg = args.GetDouble("step-deg");
  } else {
    const int n = args.GetInt("frames-per-turn");
    if (n <= 0) ThrowUsage("--frames-per-turn must be positive");
    step_deg = 360.0 / n;
  }
  Rig rig = ReadRigFile(args.Get("camera"));
  const bool rescale = args.Has("allow-rescale");
  const auto board_files = turntable::ListFrameFiles(args.Get("board-images"), "--board-images");
  std::vector<std::vector<std::filesystem::path>> laser_files;
  for (const auto& dir : args.GetAll("laser-images")) {
    laser_files.push_back(turntable::ListFrameFiles(dir, "--laser-images"));
    if (laser_files.back().size() != board_files.size()) {
      ThrowBadInput("--laser-images " + dir + " holds " + std::to_string(laser_files.back().size()) +
                    " photos but --board-images holds " + std::to_string(board_files.size()) +
                    "; give one laser photo per board photo");
    }
  }
  std::vector<turntable::BoardPhotoSet> photos;
  for (size_t i = 0; i < board_files.size(); ++i) {
    turntable::BoardPhotoSet set;
    set.name = board_files[i].string();
    set.board_bgr = PrepareImageForRig(ReadImageBgr(board_files[i], "--board-images"), rig, set.name, rescale);
    for (const auto& files : laser_files) {
      set.laser_bgr.push_back(PrepareImageForRig(ReadImageBgr(files[i], "--laser-images"), rig, files[i].string(), rescale));
    }
    photos.push_back(std::move(set));
  }
  const turntable::TurntableCalibration cal = turntable::CalibrateTurntable(rig.camera, photos, board, step_deg);
  rig.laser_planes = cal.laser_planes;
  rig.turntable = cal.turntable;
  WriteRigFile(rig, output);
  std::printf("%zu board poses (worst reprojection RMS %.3f px)\n", cal.poses_used,
              *std::max_element(cal.board_reprojection_rms_px.begin(), cal.board_reprojection_rms_px.end()));
  for (size_t l = 0; l < cal.plane_reports.size(); ++l) {
    const auto& r = cal.plane_reports[l];
    std::printf("laser %zu: n = (%.5f, %.5f, %.5f), c = %.3f mm; %zu points from %zu poses, spread %.4f mm RMS "
                "(max %.4f mm, %zu trimmed)\n",
                l, r.plane.normal_in_cam[0], r.plane.normal_in_cam[1], r.plane.normal_in_cam[2], r.plane.c_mm,
                r.points, r.poses, r.rms_mm, r.max_mm, r.trimmed);
  }
  const auto& t = cal.turntable;
  std::printf("axis: point (%.3f, %.3f, %.3f) mm, direction (%.5f, %.5f, %.5f); circles %.4f mm RMS, centres "
              "spread %.4f mm\nwrote %s\n",
              t.axis_point_in_cam_mm[0], t.axis_point_in_cam_mm[1], t.axis_point_in_cam_mm[2],
              t.axis_direction_in_cam[0], t.axis_direction_in_cam[1], t.axis_direction_in_cam[2],
              cal.axis_circle_rms_mm, cal.axis_centre_spread_mm, output.c_str());
  return 0;
}

}  // namespace lasersnap::cli
