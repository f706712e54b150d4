// lasersnap calibrate-camera: board photos -> camera file with the intrinsics (SPEC sections 3-4,
// paper section 3.2). The work is done by calib/camera_calibration.h; this file reads the
// photos, reports and writes the camera file atomically.
#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "args.h"
#include "cli_progress.h"
#include "commands.h"
#include "lasersnap/calib/camera_calibration.h"
#include "lasersnap/core/error.h"
#include "lasersnap/core/rig.h"
#include "lasersnap/io/atomic_file.h"
#include "lasersnap/io/image_io.h"
#include "lasersnap/io/rig_file.h"

namespace lasersnap::cli {

namespace {
namespace fs = std::filesystem;

bool IsImageFile(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".jpg" || ext == ".jpeg" || ext == ".png" || ext == ".tif" || ext == ".tiff" ||
         ext == ".bmp" || ext == ".pgm" || ext == ".ppm";
}

// Expands folders into their image files (file-name order); plain files are taken as given.
std::vector<fs::path> CollectImages(const std::vector<std::string>& args) {
  std::vector<fs::path> files;
  for (const std::string& a : args) {
    std::error_code ec;
    if (fs::is_directory(a, ec)) {
      std::vector<fs::path> in_dir;
      for (const auto& entry : fs::directory_iterator(a, ec)) {
        if (entry.is_regular_file() && IsImageFile(entry.path())) in_dir.push_back(entry.path());
      }
      if (ec) ThrowBadInput("--images: cannot list folder '" + a + "' (" + ec.message() + ")");
      if (in_dir.empty()) ThrowBadInput("--images: folder '" + a + "' holds no .jpg/.png/.tif images");
      std::sort(in_dir.begin(), in_dir.end());
      files.insert(files.end(), in_dir.begin(), in_dir.end());
    } else if (fs::exists(a, ec)) {
      files.emplace_back(a);
    } else {
      ThrowBadInput("--images: '" + a + "' does not exist");
    }
  }
  if (files.empty()) ThrowUsage("--images: give a folder or a list of photos of the board");
  return files;
}

int ParseRotation(const std::string& text) {
  if (text == "0") return 0;
  if (text == "90") return 90;
  if (text == "180") return 180;
  if (text == "270") return 270;
  ThrowUsage("--image-rotation-cw-deg must be 0, 90, 180 or 270, got '" + text + "'");
}

}  // namespace

int RunCalibrateCamera(int argc, char** argv) {
  ArgParser args("calibrate-camera",
                 "Camera intrinsics (camera matrix, distortion k1 k2 p1 p2 k3) from photos of a\n"
                 "printed checkerboard or ChArUco board (paper section 3.2). Prints the\n"
                 "reprojection error of every photo, which photos to retake and which parts of the\n"
                 "image lack corners, then writes the camera file (SPEC section 3).");
  args.MultiOption("images", "DIR_OR_FILES", "a folder of photos, or photo files", true)
      .Option("board", "COLSxROWS",
              "checkerboard: inner corners per row x per column (e.g. 9x6); ChArUco: squares", true)
      .Option("square-mm", "S", "side of one board square in mm", true)
      .Option("output", "CAMERA.yml", "camera file to write", true)
      .Flag("charuco", "the board is a ChArUco board (OpenCV aruco); partial views are fine")
      .Option("marker-mm", "M", "ChArUco marker side in mm (default 0.7 x square)")
      .Option("dictionary", "NAME", "ChArUco marker dictionary", false, "DICT_4X4_50")
      .Flag("fit-k3", "also fit the radial coefficient k3 (wide-angle lenses, many photos)")
      .Option("reject-factor", "F", "drop photos whose RMS error exceeds F x the median", false, "3")
      .Option("min-images", "N", "fewest usable photos to calibrate from", false, "3")
      .Option("image-rotation-cw-deg", "DEG",
              "rotate every photo clockwise first (0, 90, 180, 270; cameras mounted sideways)", false, "0")
      .Epilog("Take 10-20 sharp photos with the board tilted up to 40 degrees, covering every part\n"
              "of the image, with the focus and zoom used for scanning. Exit codes: 3 unreadable\n"
              "photo or mixed photo sizes, 4 the board was found in too few photos.");
  if (!args.Parse(argc, argv)) return 0;

  calib::BoardSpec board;
  board.type = args.Has("charuco") ? calib::BoardType::kCharuco : calib::BoardType::kCheckerboard;
  const cv::Size size = calib::ParseBoardSize(args.Get("board"), "--board");
  board.cols = size.width;
  board.rows = size.height;
  board.square_mm = args.GetDouble("square-mm");
  if (args.Has("marker-mm")) board.marker_mm = args.GetDouble("marker-mm");
  board.dictionary = args.Get("dictionary");
  board.Check();
  calib::CameraCalibrationOptions options;
  options.fix_k3 = !args.Has("fit-k3");
  options.reject_factor = args.GetDouble("reject-factor");
  options.min_images = args.GetInt("min-images");
  options.Check();
  const int rotation = ParseRotation(args.Get("image-rotation-cw-deg"));

  const fs::path output = args.Get("output");
  CheckOutputPathWritable(output, "--output");
  const std::vector<fs::path> files = CollectImages(args.GetAll("images"));

  CliProgress progress;
  std::vector<calib::BoardDetection> detections;
  for (size_t i = 0; i < files.size(); ++i) {
    ReportProgress(&progress, 0.8 * static_cast<double>(i) / static_cast<double>(files.size()), "detect board");
    const cv::Mat photo = RotateImageCw(ReadImageBgr(files[i], "--images"), rotation);
    detections.push_back(calib::DetectBoard(photo, board, {}, files[i].filename().string()));
  }
  ReportProgress(&progress, 0.8, "calibrate");
  const calib::CameraCalibration cal = calib::CalibrateCameraFromDetections(detections, board, options);
  progress.Finish();

  Rig rig;
  rig.camera = cal.camera;
  rig.image_rotation_cw_deg = rotation;
  // Extra keys kept beside the SPEC ones (readers ignore them): the quality of this calibration.
  std::ostringstream extra;
  extra << "%YAML:1.0\n---\nreprojection_rms_px: " << cal.rms_px << "\ncalibration_images_used: "
        << cal.num_images_used << "\ncalibration_board: \"" << (args.Has("charuco") ? "charuco " : "checkerboard ")
        << board.cols << "x" << board.rows << " " << board.square_mm << " mm\"\n";
  rig.source_yaml = extra.str();
  WriteRigFile(rig, output);

  std::fputs(calib::FormatCameraCalibrationReport(cal).c_str(), stdout);
  std::printf("wrote %s\n", output.string().c_str());
  return 0;
}

}  // namespace lasersnap::cli
