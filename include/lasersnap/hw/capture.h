// The tethered capture sequence of the paper (sections 3.1.1-3.1.4, 5): connect, arm the
// raster controller, take the texture photo (laser off) and the laser photo (laser synced to
// the flash signal), download, verify, save the pair with a JSON sidecar atomically, and
// optionally reconstruct at once. A controller-style class (COLMAP's BaseController) so the
// CLI and the GUI's capture panel run the same code with a ProgressSink.
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "lasersnap/core/progress.h"
#include "lasersnap/core/reconstruction.h"
#include "lasersnap/hw/camera.h"
#include "lasersnap/hw/raster_controller.h"

namespace lasersnap::hw {

// How much of a photo looks like thin red laser lines: per column, peaks of the redness
// R - max(G, B) (3-pixel Gaussian) above `min_redness` grey levels whose half-maximum width
// is at most max_width_px. A laser photo has them in most columns, a texture photo in almost
// none (red objects give wide blobs, not thin ridges).
struct RedLineOptions {
  double min_redness = 40.0;
  double max_width_px = 8.0;
};
struct RedLineStats {
  int columns = 0;
  int columns_with_lines = 0;
  double column_fraction = 0.0;  // columns_with_lines / columns
  double mean_lines_per_column = 0.0;  // over the columns with lines
};
RedLineStats MeasureRedLines(const cv::Mat& bgr, const RedLineOptions& options = {});

struct PairCheckOptions {
  RedLineOptions lines;
  double min_laser_column_fraction = 0.15;   // laser photo: lines in >= 15 % of the columns
  double min_lines_per_column = 2.0;         // ... and a raster, not a single stray line
  double max_texture_column_fraction = 0.03; // texture photo: (almost) none
};

struct CaptureOptions {
  std::filesystem::path output_dir;
  std::optional<std::filesystem::path> rig_path;  // copied into the sidecar; needed to reconstruct
  bool reconstruct = false;
  std::string mesh_extension = ".ply";  // .ply, .obj, .stl
  bool verify = true;
  PairCheckOptions check;
  int laser_on_ms = 20;  // the paper's 20 ms
  int delay_ms = 0;
  int sequence_timeout_ms = 2000;  // after the laser photo, wait this long for "result=ok"
  std::string name_prefix = "pair";
  ReconstructionOptions reconstruction;
  void Check() const;  // throws Error(kUsage)
};

struct CaptureResult {
  std::filesystem::path laser_path, texture_path, sidecar_path;
  std::optional<std::filesystem::path> mesh_path;
  RedLineStats laser_lines, texture_lines;
  RasterControllerStatus controller_status;
  int num_lines_found = 0;   // when reconstructed
  size_t num_vertices = 0, num_faces = 0;
  double capture_ms = 0.0, reconstruct_ms = 0.0;
};

// Runs one capture. Throws HardwareError (camera / controller failures, verification:
// kRefused with what to fix) or Error; on failure nothing is left in output_dir (the pair and
// its sidecar appear together or not at all). A failed reconstruction after a good capture
// keeps the saved pair and throws the reconstruction's error.
class CaptureController {
 public:
  CaptureController(Camera& camera, RasterController& controller, CaptureOptions options);
  CaptureResult Run(ProgressSink* progress = nullptr);

 private:
  Camera& camera_;
  RasterController& controller_;
  CaptureOptions options_;
};

// Next unused "<prefix>_NNNN" in dir (pair_0001, pair_0002, ...).
std::string NextPairName(const std::filesystem::path& dir, const std::string& prefix);

}  // namespace lasersnap::hw

namespace lasersnap::hw {

// Camera + raster controller chosen by name, as the CLI's `capture` and the GUI's capture panel
// pick them. camera: "gphoto2" | "webcam" | "sim"; controller: a serial port path or "sim".
// With camera "sim" and controller "sim" the simulated camera's flash is wired to the simulated
// controller, so the whole sequence runs in simulated time.
struct CaptureDeviceSpec {
  std::string camera = "sim";
  std::string controller = "sim";
  std::string model, port;            // gphoto2 / webcam selection
  std::string scene = "head";         // sim: scene to render
  std::string imaging = "clean";      // sim: imaging preset
  std::string replay_dir;             // sim: replay these pairs instead of rendering
  std::optional<Rig> rig;             // sim: render with this rig (default: the prototype rig)
  std::string sim_fault = "none";     // sim: ParseSimCameraFault
};

struct CaptureDevices {
  std::unique_ptr<Camera> camera;
  std::unique_ptr<RasterController> controller;
  std::shared_ptr<SimulatedRasterDevice> sim_device;  // set with controller "sim"
};

// Throws HardwareError (no camera, busy, no controller) or Error(kUsage) for unknown names.
CaptureDevices OpenCaptureDevices(const CaptureDeviceSpec& spec);

}  // namespace lasersnap::hw
