// lasersnap scan-turntable: a whole hardware turntable scan (issue 7, part 5): home, laser(s)
// on, step, capture, process, with progress; writes the frames, the rig and the mesh.
#include <cstdio>
#include <memory>
#include <sstream>

#include "args.h"
#include "cli_progress.h"
#include "commands.h"
#include "lasersnap/core/error.h"
#include "lasersnap/hw/camera.h"
#include "lasersnap/hw/pty_device.h"
#include "lasersnap/hw/sim_camera.h"
#include "lasersnap/hw/turntable_board.h"
#include "lasersnap/hw/turntable_scan.h"
#include "lasersnap/io/atomic_file.h"
#include "lasersnap/io/rig_file.h"

namespace lasersnap::cli {

namespace {

std::vector<int> ParseLasers(const std::string& text) {
  std::vector<int> lasers;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (item != "0" && item != "1") ThrowUsage("--lasers '" + text + "' must be 0, 1 or 0,1");
    lasers.push_back(item[0] - '0');
  }
  if (lasers.empty()) ThrowUsage("--lasers needs 0, 1 or 0,1");
  return lasers;
}

hw::PtyFaults ParseBoardFault(const std::string& text) {
  hw::PtyFaults f;
  if (text == "none") return f;
  const size_t colon = text.find(':');
  int n = -1;
  try {
    if (colon != std::string::npos) n = std::stoi(text.substr(colon + 1));
  } catch (const std::exception&) {
    n = -1;
  }
  const std::string kind = text.substr(0, colon);
  if (n < 0 || (kind != "stall" && kind != "garbage" && kind != "vanish")) {
    ThrowUsage("--sim-board-fault '" + text + "' is not none, stall:N, garbage:N or vanish:N");
  }
  (kind == "stall" ? f.stall_after : kind == "garbage" ? f.garbage_after : f.vanish_after) = n;
  return f;
}

}  // namespace

int RunScanTurntable(int argc, char** argv) {
  ArgParser args("scan-turntable",
                 "run a whole turntable scan: home, laser(s) on, step, capture, process; writes "
                 "DIR/frames/laser<i>/, DIR/frames/color/, DIR/rig.yml and the mesh");
  args.Option("board", "horus|fabscan|lasersnap", "turntable firmware", true)
      .Option("port", "PORT|sim", "serial port of the board (/dev/ttyUSB0), or 'sim' for a "
                                  "simulated board on a pseudo-terminal", true)
      .Option("camera", "webcam|gphoto2|sim", "camera backend", true)
      .Option("camera-device", "DEV", "webcam device or gphoto2 port", false, "")
      .Option("rig", "RIG.yml", "rig with laser plane(s) and turntable axis (calibrate-turntable);"
                                " the sim camera uses the virtual turntable's rig when omitted")
      .Option("output-dir", "DIR", "output folder (created if missing)", true)
      .Option("frames", "N", "frames per turn (step = 360 / N degrees)", false, "120")
      .Option("lasers", "0|1|0,1", "lasers to scan with", false, "0")
      .Flag("no-color", "skip the laser-off colour frames")
      .Option("mesh", "NAME", "mesh file name in DIR (.ply, .obj, .stl)", false, "scan.ply")
      .Flag("no-process", "only capture the frames")
      .Option("speed", "DEG_S", "table speed", false, "30")
      .Option("steps-per-turn", "N", "motor steps per table turn (fabscan, lasersnap)", false,
              "3200")
      .Option("width", "PX", "sim/webcam image width", false, "640")
      .Option("height", "PX", "sim/webcam image height", false, "480")
      .Option("sim-board-fault", "FAULT", "simulated board: none, stall:N, garbage:N, vanish:N "
                                          "(after N commands)", false, "none")
      .Option("timeout-ms", "MS", "board reply timeout", false, "1500");
  if (!args.Parse(argc, argv)) return 0;

  hw::TurntableScanOptions options;
  options.output_dir = args.Get("output-dir");
  options.frames_per_turn = args.GetInt("frames");
  options.lasers = ParseLasers(args.Get("lasers"));
  options.color_frames = !args.Has("no-color");
  options.mesh_name = args.Has("no-process") ? "" : args.Get("mesh");
  options.Check();
  std::error_code ec;
  std::filesystem::create_directories(options.output_dir, ec);
  CheckOutputPathWritable(options.output_dir / "x", "--output-dir");

  const std::string board_type = args.Get("board");
  hw::BoardOptions board_options;
  board_options.speed_deg_s = args.GetDouble("speed");
  board_options.steps_per_turn = args.GetInt("steps-per-turn");
  board_options.reply_timeout_ms = args.GetInt("timeout-ms");
  if (board_options.speed_deg_s <= 0 || board_options.steps_per_turn < 200 ||
      board_options.reply_timeout_ms < 10) {
    ThrowUsage("--speed, --steps-per-turn (>= 200) and --timeout-ms (>= 10) must be positive");
  }

  // The simulated board lives on a real pty in this process; the host client opens it like
  // any serial port.
  std::shared_ptr<hw::SimTableState> table;
  std::unique_ptr<hw::PtyDevice> sim_board;
  std::string port = args.Get("port");
  if (port == "sim") {
    table = std::make_shared<hw::SimTableState>();
    sim_board = hw::MakeSimulatedBoard(board_type, table, ParseBoardFault(args.Get("sim-board-fault")),
                                       board_options.steps_per_turn);
    port = sim_board->slave_path();
  } else if (args.Get("sim-board-fault") != "none") {
    ThrowUsage("--sim-board-fault needs --port sim");
  }

  const cv::Size size(args.GetInt("width"), args.GetInt("height"));
  std::unique_ptr<hw::Camera> camera;
  std::optional<Rig> rig;
  if (args.Has("rig")) rig = ReadRigFile(args.Get("rig"));
  hw::SimTurntableCamera sim_camera;
  const std::string backend = args.Get("camera");
  if (backend == "sim") {
    if (!table) ThrowUsage("--camera sim renders the simulated table: use it with --port sim");
    sim_camera = hw::MakeSimTurntableCamera(table, options.frames_per_turn, size);
    camera = hw::OpenSimulatedCamera(sim_camera.frames, {});
    if (!rig) rig = sim_camera.rig;
  } else {
    hw::CameraOpenOptions open;
    open.port = args.Get("camera-device");
    open.webcam.width = size.width;
    open.webcam.height = size.height;
    camera = hw::OpenCamera(backend, open);
  }
  if (!rig) ThrowUsage("--rig RIG.yml is required with a real camera (lasersnap calibrate-turntable)");

  std::unique_ptr<hw::TurntableBoard> board = hw::OpenTurntableBoard(board_type, port, board_options);
  CliProgress progress;
  hw::TurntableScanController scan(*board, *camera, *rig, options);
  const hw::TurntableScanResult r = scan.Run(&progress);
  progress.Finish();
  std::printf("frames:  %d per laser in %s (%.1f s)\n", r.frames_captured,
              (options.output_dir / "frames").string().c_str(), r.capture_s);
  std::printf("rig:     %s\n", r.rig_path.string().c_str());
  if (r.mesh_path) {
    std::printf("mesh:    %s (%zu points, %zu vertices, %zu faces, %.1f s)\n",
                r.mesh_path->string().c_str(), r.num_points, r.num_vertices, r.num_faces,
                r.process_s);
  }
  return 0;
}

}  // namespace lasersnap::cli
