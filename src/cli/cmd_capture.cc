// lasersnap capture: one tethered laser + texture pair (issue 6, paper sections 3.1.1-3.1.4).
#include <cstdio>
#include <memory>

#include "args.h"
#include "cli_progress.h"
#include "commands.h"
#include "lasersnap/core/error.h"
#include "lasersnap/hw/camera.h"
#include "lasersnap/hw/capture.h"
#include "lasersnap/hw/raster_controller.h"
#include "lasersnap/hw/sim_camera.h"
#include "lasersnap/io/atomic_file.h"
#include "lasersnap/io/rig_file.h"

namespace lasersnap::cli {

int RunCapture(int argc, char** argv) {
  ArgParser args("capture", "take a laser + texture pair with a tethered camera and the raster "
                            "controller, verify it and save it with a JSON sidecar");
  args.Option("camera", "gphoto2|sim", "camera backend", false)
      .Option("controller", "PORT|sim", "raster controller serial port (/dev/ttyACM0) or 'sim'")
      .Option("output-dir", "DIR", "folder for pair_NNNN_laser/_texture + pair_NNNN.json")
      .Option("rig", "RIG.yml", "rig file (recorded in the sidecar; needed for --reconstruct; "
                                "the sim camera renders with it, default: the prototype rig)")
      .Flag("reconstruct", "reconstruct the new pair at once")
      .Option("mesh-format", ".ply|.obj|.stl", "mesh format for --reconstruct", false, ".ply")
      .Option("model", "NAME", "gphoto2: camera model to open (default: the first detected)")
      .Option("port", "PORT", "gphoto2: camera port, e.g. usb:001,004")
      .Option("shutter", "VALUE", "set the exposure first, e.g. 1/30")
      .Option("aperture", "VALUE", "set the aperture first, e.g. f/8")
      .Option("iso", "VALUE", "set the ISO first, e.g. 100")
      .Option("image-format", "VALUE", "set the image format first (the camera's name for JPEG)")
      .Option("flash-mode", "VALUE", "set the flash mode first (the flash signal must fire)")
      .Option("laser-ms", "MS", "laser-on time per raster", false, "20")
      .Option("delay-ms", "MS", "extra delay after the second flash signal", false, "0")
      .Flag("no-verify", "save the pair even if the laser photo shows no raster")
      .Option("scene", "NAME", "sim camera: scene to render (sphere, plane, tilted-plane, head, "
                               "pot)", false, "head")
      .Option("imaging", "PRESET", "sim camera: clean, realistic or harsh", false, "clean")
      .Option("replay", "DIR", "sim camera: replay the pairs in DIR instead of rendering")
      .Option("sim-fault", "FAULT", "sim camera: none, no-camera, busy, unplug:N, card-full:N",
              false, "none")
      .Flag("list-cameras", "list the cameras that can be opened now and exit")
      .Epilog("Exit codes: 0 saved, 1 camera/controller failure or verification failed (nothing "
              "saved), 2 usage, 3 bad rig, 4 saved but nothing to reconstruct.\n");
  if (!args.Parse(argc, argv)) return 0;

  if (args.Has("list-cameras")) {
    for (const hw::CameraInfo& c : hw::EnumerateCameras(true)) {
      std::printf("%-8s %-40s %s\n", c.backend.c_str(), c.model.c_str(), c.port.c_str());
    }
    return 0;
  }
  for (const char* required : {"camera", "controller", "output-dir"}) {
    if (!args.Has(required)) {
      ThrowUsage(std::string("missing required option '--") + required +
                 "'; see 'lasersnap capture --help'");
    }
  }

  hw::CaptureOptions options;
  options.output_dir = args.Get("output-dir");
  if (args.Has("rig")) options.rig_path = args.Get("rig");
  options.reconstruct = args.Has("reconstruct");
  options.mesh_extension = args.Get("mesh-format");
  if (!options.mesh_extension.empty() && options.mesh_extension[0] != '.') {
    options.mesh_extension = "." + options.mesh_extension;
  }
  options.verify = !args.Has("no-verify");
  options.laser_on_ms = args.GetInt("laser-ms");
  options.delay_ms = args.GetInt("delay-ms");
  options.Check();
  CheckOutputPathWritable(options.output_dir / "x", "--output-dir");

  hw::CaptureDeviceSpec spec;
  spec.camera = args.Get("camera");
  spec.controller = args.Get("controller");
  spec.model = args.Get("model");
  spec.port = args.Get("port");
  spec.scene = args.Get("scene");
  spec.imaging = args.Get("imaging");
  spec.replay_dir = args.Get("replay");
  spec.sim_fault = args.Get("sim-fault");
  if (spec.camera == "sim" && options.rig_path && spec.replay_dir.empty()) {
    spec.rig = ReadRigFile(*options.rig_path);
  }
  hw::CaptureDevices devices = hw::OpenCaptureDevices(spec);
  hw::Camera* camera = devices.camera.get();
  const std::pair<const char*, const char*> settings[] = {{"shutter", "shutter"},
                                                          {"aperture", "aperture"},
                                                          {"iso", "iso"},
                                                          {"image-format", "image_format"},
                                                          {"flash-mode", "flash_mode"}};
  for (const auto& [option, setting] : settings) {
    if (args.Has(option)) camera->SetSetting(setting, args.Get(option));
  }

  CliProgress progress;
  hw::CaptureController capture(*camera, *devices.controller, options);
  const hw::CaptureResult r = capture.Run(&progress);
  progress.Finish();
  std::printf("laser:   %s (lines in %.0f %% of the columns, %.1f per column)\n",
              r.laser_path.string().c_str(), 100 * r.laser_lines.column_fraction,
              r.laser_lines.mean_lines_per_column);
  std::printf("texture: %s\n", r.texture_path.string().c_str());
  std::printf("sidecar: %s\n", r.sidecar_path.string().c_str());
  std::printf("capture: %.0f ms\n", r.capture_ms);
  if (r.mesh_path) {
    std::printf("mesh:    %s (%d lines, %zu vertices, %zu faces, %.0f ms)\n",
                r.mesh_path->string().c_str(), r.num_lines_found, r.num_vertices, r.num_faces,
                r.reconstruct_ms);
  }
  return 0;
}

}  // namespace lasersnap::cli
