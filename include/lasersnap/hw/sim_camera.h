// The simulated camera: renders photos with the virtual rig (or replays photos from a folder)
// and takes part in the flash-sync wiring like a real camera: every Capture() fires the flash
// signal into the (simulated) raster controller, which decides whether the laser lit during
// the exposure. Failure modes on demand for tests: no camera, busy, unplugged mid-capture,
// card full.
#pragma once

#include <filesystem>
#include <functional>
#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "lasersnap/core/rig.h"
#include "lasersnap/hw/camera.h"

namespace lasersnap::hw {

// Makes the photo of shot `shot_index` (0-based): laser_fraction is the share of the laser
// raster that fell inside the exposure (0 = laser off, 1 = the full raster). CV_8UC3.
using SimFrameSource = std::function<cv::Mat(int shot_index, double laser_fraction)>;

// The hot-shoe wire: called with the exposure time at each capture; returns laser_fraction.
using FlashWire = std::function<double(double exposure_ms)>;

struct SimCameraFaults {
  bool no_camera = false;      // OpenSimulatedCamera throws kNoDevice
  bool busy = false;           // OpenSimulatedCamera throws kBusy
  int unplug_at_shot = -1;     // Capture() number n (0-based) throws kDisconnected, and all after
  int card_full_at_shot = -1;  // Capture() number n throws kStorageFull
};

// Parses "none", "no-camera", "busy", "unplug:N", "card-full:N" (the CLI's --sim-fault).
SimCameraFaults ParseSimCameraFault(const std::string& text);

struct SimCameraOptions {
  std::string model = "LaserSnap virtual camera";
  FlashWire flash;  // null: no controller wired, the laser never lights
  SimCameraFaults faults;
  std::string shutter = "1/30";  // exposure; the raster needs laser_on_ms + mirror wait
  std::string encoding = ".png"; // how Capture() encodes (".png" or ".jpg")
};

std::unique_ptr<Camera> OpenSimulatedCamera(SimFrameSource frames, SimCameraOptions options);

// Renders the analytic scene `scene_name` (sim/scene.h) with the raster rig (sim/raster_render.h)
// and imaging preset ("clean", "realistic", "harsh"). The laser photo of a partial raster is
// rendered with the laser power scaled by laser_fraction. rig.raster must be set.
SimFrameSource MakeRasterSceneSource(const std::string& scene_name, const Rig& rig,
                                     const std::string& imaging_preset = "clean");

// Replays pairs from `dir`: files named *laser.<ext> and *texture.<ext> (lasersnap simulate's
// laser.png / texture.png, or capture's pair_0001_laser.png ...), in file-name order; a shot
// with the laser lit returns the laser photo of the current pair and moves to the next pair.
// Throws Error(kBadInput) when the folder holds no pair.
SimFrameSource MakeReplaySource(const std::filesystem::path& dir);

}  // namespace lasersnap::hw
