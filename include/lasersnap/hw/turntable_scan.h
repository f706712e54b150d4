// A whole hardware turntable scan (issue 7, part 5): home, lasers on one at a time, step,
// capture, then process with the turntable library (lasersnap/turntable/scan.h). Frames are
// written as they are captured, so a board or camera failure mid-scan keeps everything taken
// so far (usable with `lasersnap turntable --frames DIR/frames/laser0 --rig DIR/rig.yml`).
// Controller-style (Run + ProgressSink) for the CLI and the GUI's turntable panel.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "lasersnap/core/progress.h"
#include "lasersnap/core/rig.h"
#include "lasersnap/hw/camera.h"
#include "lasersnap/hw/sim_camera.h"
#include "lasersnap/hw/turntable_board.h"
#include "lasersnap/turntable/scan.h"

namespace lasersnap::hw {

struct TurntableScanOptions {
  std::filesystem::path output_dir;   // gets frames/laser<i>/, frames/color/, rig.yml, mesh
  int frames_per_turn = 120;          // table step = 360 / frames_per_turn degrees
  std::vector<int> lasers{0};         // lasers to capture (each frame once per laser)
  bool color_frames = true;           // a laser-off frame at every step (vertex colours)
  std::string mesh_name = "scan.ply"; // .ply, .obj, .stl; empty = do not process
  turntable::ScanOptions processing;  // lasers[] is filled per captured laser
  void Check() const;
};

struct TurntableScanResult {
  int frames_captured = 0;  // steps completed
  std::filesystem::path rig_path;
  std::vector<std::filesystem::path> laser_dirs;  // one per laser
  std::optional<std::filesystem::path> color_dir;
  std::optional<std::filesystem::path> mesh_path;
  size_t num_points = 0, num_vertices = 0, num_faces = 0;
  double capture_s = 0.0, process_s = 0.0;
};

// rig: camera intrinsics, laser plane(s) and turntable axis of this scanner; its step_deg is
// replaced by 360 / frames_per_turn in the written rig.yml.
class TurntableScanController {
 public:
  TurntableScanController(TurntableBoard& board, Camera& camera, Rig rig,
                          TurntableScanOptions options);
  // Throws HardwareError for board/camera failures (message says how many frames were kept and
  // where), Error for processing failures (frames and rig kept).
  TurntableScanResult Run(ProgressSink* progress = nullptr);

 private:
  TurntableBoard& board_;
  Camera& camera_;
  Rig rig_;
  TurntableScanOptions options_;
};

// The simulated turntable camera: renders the virtual turntable (sim/turntable_render.h) at
// the simulated board's current table angle, lit by whichever laser the board has on.
// `imaging`: "clean" or "realistic".
struct SimTurntableCamera {
  std::shared_ptr<const void> keep_alive;  // owns the virtual turntable
  Rig rig;                                 // its rig (laser planes, axis)
  SimFrameSource frames;
};
SimTurntableCamera MakeSimTurntableCamera(std::shared_ptr<SimTableState> table,
                                          int frames_per_turn, cv::Size image_size,
                                          const std::string& imaging = "realistic");

}  // namespace lasersnap::hw
