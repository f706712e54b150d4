// lasersnap calibrate-raster: wall photo(s) with the laser on -> rig file with the elevation
// angles (SPEC sections 2-4, paper section 3.2). The work is done by calib/raster_calibration.h;
// this file reads the files, reports and writes the rig atomically.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "args.h"
#include "cli_progress.h"
#include "commands.h"
#include "lasersnap/calib/raster_calibration.h"
#include "lasersnap/core/error.h"
#include "lasersnap/core/rig.h"
#include "lasersnap/io/atomic_file.h"
#include "lasersnap/io/image_io.h"
#include "lasersnap/io/rig_file.h"

namespace lasersnap::cli {

namespace {

int ParseChannel(const std::string& name) {
  if (name == "red") return 2;
  if (name == "green") return 1;
  if (name == "blue") return 0;
  ThrowUsage("--laser-channel must be red, green or blue, got '" + name + "'");
}

double ParseNumber(const std::string& text, const std::string& option) {
  try {
    size_t used = 0;
    const double v = std::stod(text, &used);
    if (used != text.size() || !std::isfinite(v)) throw std::invalid_argument("bad");
    return v;
  } catch (const std::exception&) {
    ThrowUsage(option + ": expected a number, got '" + text + "'");
  }
}

std::pair<double, double> ParsePair(const std::string& text, const std::string& option) {
  const size_t comma = text.find(',');
  if (comma == std::string::npos) ThrowUsage(option + ": expected two pixel rows V1,V2, got '" + text + "'");
  return {ParseNumber(text.substr(0, comma), option), ParseNumber(text.substr(comma + 1), option)};
}

}  // namespace

int RunCalibrateRaster(int argc, char** argv) {
  ArgParser args("calibrate-raster",
                 "Elevation angles of the raster generator's laser planes from a photo of a flat wall\n"
                 "parallel to the image plane at a known distance, with the laser on (paper section\n"
                 "3.2). Every line is measured over the whole width (sub-pixel, outliers rejected,\n"
                 "distortion removed) and its angle follows from tan(theta) = (d - y Z) / (Z + a).\n"
                 "With photos at two or more distances the baseline and offset are fitted too.\n"
                 "Without a camera file, mark two ruler ticks and the optical-axis row instead.");
  args.MultiOption("image", "WALL.jpg", "wall photo(s) with the laser on", true)
      .Option("camera", "CAMERA.yml", "camera file (from calibrate-camera); omit for the ruler path")
      .MultiOption("wall-distance-mm", "Z",
                   "distance of the wall from the camera's optical centre along the axis, one per photo",
                   true)
      .Option("baseline-mm", "D", "generator below the optical axis (mm); the start value with several walls",
              true)
      .Option("offset-mm", "A", "generator behind the optical centre (mm)", false, "0")
      .Option("output", "RIG.yml", "rig file to write (the camera file plus the raster section)", true)
      .Option("num-lines", "N", "number of lines the generator projects (checked when given)")
      .Option("laser-channel", "NAME", "red, green or blue", false, "red")
      .Option("ruler-ticks", "V1,V2", "ruler path: pixel rows of two ruler ticks")
      .Option("tick-spacing-mm", "S", "ruler path: real distance between those two ticks (mm)")
      .Option("axis-row", "V0", "ruler path: pixel row where the optical axis meets the wall")
      .Option("axis-column", "U0", "ruler path: pixel column of the optical axis (default: image centre)")
      .Option("image-rotation-cw-deg", "DEG",
              "ruler path: rotate the photo clockwise first (0, 90, 180, 270); marks refer to the "
              "rotated photo. With --camera the camera file's rotation is used",
              false, "0")
      .Epilog("Exit codes: 3 unreadable file or a photo not matching the camera file's size, 4 too few\n"
              "lines or a missing line (a gap in the spacing). No rig file is written on error.");
  if (!args.Parse(argc, argv)) return 0;

  const std::vector<std::string> images = args.GetAll("image");
  const std::vector<std::string> distance_texts = args.GetAll("wall-distance-mm");
  if (images.size() != distance_texts.size()) {
    ThrowUsage("give one --wall-distance-mm per --image (" + std::to_string(images.size()) + " photos, " +
               std::to_string(distance_texts.size()) + " distances)");
  }
  std::vector<double> distances;
  for (const std::string& t : distance_texts) {
    const double z = ParseNumber(t, "--wall-distance-mm");
    if (!(z > 0.0)) ThrowUsage("--wall-distance-mm: distances must be positive (mm), got '" + t + "'");
    distances.push_back(z);
  }
  const double baseline = args.GetDouble("baseline-mm");
  const double offset = args.GetDouble("offset-mm");
  calib::WallLineOptions options;
  options.extraction.laser_channel = ParseChannel(args.Get("laser-channel"));
  if (args.Has("num-lines")) options.expected_lines = args.GetInt("num-lines");
  options.Check();
  const bool ruler_path = !args.Has("camera");
  const bool ruler_given = args.Has("ruler-ticks") || args.Has("tick-spacing-mm") || args.Has("axis-row");
  calib::RulerMarks marks;
  if (ruler_path) {
    if (!args.Has("ruler-ticks") || !args.Has("tick-spacing-mm") || !args.Has("axis-row")) {
      ThrowUsage("without --camera, give the ruler marks: --ruler-ticks V1,V2 --tick-spacing-mm S --axis-row V0");
    }
    if (images.size() != 1) ThrowUsage("the ruler path takes exactly one wall photo");
    const auto ticks = ParsePair(args.Get("ruler-ticks"), "--ruler-ticks");
    marks.tick1_row_px = ticks.first;
    marks.tick2_row_px = ticks.second;
    marks.tick_spacing_mm = args.GetDouble("tick-spacing-mm");
    marks.axis_row_px = args.GetDouble("axis-row");
    if (args.Has("axis-column")) marks.axis_column_px = args.GetDouble("axis-column");
    marks.Check();
  } else if (args.Get("image-rotation-cw-deg") != "0") {
    ThrowUsage("--image-rotation-cw-deg is for the ruler path; with --camera the camera file's rotation applies");
  } else if (ruler_given) {
    ThrowUsage("--ruler-ticks/--tick-spacing-mm/--axis-row are for the path without --camera; drop them or --camera");
  }
  const std::filesystem::path output = args.Get("output");
  CheckOutputPathWritable(output, "--output");

  CliProgress progress;
  Rig rig;
  calib::RasterCalibration cal;
  if (ruler_path) {
    ReportProgress(&progress, 0.1, "find wall lines");
    const std::string rot = args.Get("image-rotation-cw-deg");
    if (rot != "0" && rot != "90" && rot != "180" && rot != "270") {
      ThrowUsage("--image-rotation-cw-deg must be 0, 90, 180 or 270, got '" + rot + "'");
    }
    rig.image_rotation_cw_deg = std::stoi(rot);
    const cv::Mat photo = RotateImageCw(ReadImageBgr(images[0], "--image"), rig.image_rotation_cw_deg);
    const double axis_column = marks.axis_column_px.value_or((photo.cols - 1) * 0.5);
    const calib::WallLines lines =
        calib::FindWallLinesInPixels(photo, axis_column, options, "--image " + images[0]);
    cal = calib::AnglesFromRuler(lines, marks, distances[0], baseline, offset);
    const int rotation = rig.image_rotation_cw_deg;
    rig.camera = *cal.ruler_camera;
    rig.image_rotation_cw_deg = rotation;
  } else {
    rig = ReadRigFile(args.Get("camera"));
    std::vector<calib::WallObservation> walls;
    for (size_t i = 0; i < images.size(); ++i) {
      ReportProgress(&progress, 0.8 * static_cast<double>(i) / static_cast<double>(images.size()),
                     "find wall lines");
      const std::string what = "--image " + images[i];
      // Rotation and the size check against the camera file (SPEC section 3: never rescale).
      const cv::Mat photo = PrepareImageForRig(ReadImageBgr(images[i], "--image"), rig, what);
      calib::WallObservation obs;
      obs.lines = calib::FindWallLines(photo, rig.camera, options, what);
      obs.wall_distance_mm = distances[i];
      walls.push_back(std::move(obs));
    }
    cal = walls.size() == 1 ? calib::AnglesFromWall(walls[0].lines, distances[0], baseline, offset)
                            : calib::FitRasterFromWalls(walls, baseline, offset);
  }
  progress.Finish();
  rig.raster = cal.raster;
  WriteRigFile(rig, output);
  std::fputs(calib::FormatRasterCalibrationReport(cal).c_str(), stdout);
  std::printf("wrote %s\n", output.string().c_str());
  return 0;
}

}  // namespace lasersnap::cli
