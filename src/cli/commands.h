// The lasersnap subcommands (SPEC section 4). Each runs with the arguments after its name and
// returns an exit code; user errors are thrown as lasersnap::Error.
#pragma once

namespace lasersnap::cli {

struct Command {
  const char* name;
  const char* summary;
  int (*run)(int argc, char** argv);
};

int RunReconstruct(int argc, char** argv);
int RunSimulate(int argc, char** argv);
int RunCalibrateCamera(int argc, char** argv);
int RunCalibrateRaster(int argc, char** argv);
int RunTurntable(int argc, char** argv);
int RunCalibrateTurntable(int argc, char** argv);
int RunImportFabscan(int argc, char** argv);
int RunCapture(int argc, char** argv);
int RunScanTurntable(int argc, char** argv);
int RunRefineLasers(int argc, char** argv);

// In SPEC order, then extensions.
inline constexpr Command kCommands[] = {
    {"reconstruct", "laser + texture photo -> textured mesh", RunReconstruct},
    {"calibrate-camera", "camera intrinsics from checkerboard photos", RunCalibrateCamera},
    {"calibrate-raster", "elevation angles from a photo of a flat wall", RunCalibrateRaster},
    {"turntable", "merge turntable frames into a scan of the object", RunTurntable},
    {"simulate", "render a laser + texture pair and ground truth with the virtual rig", RunSimulate},
    {"capture", "take a laser + texture pair with a tethered camera", RunCapture},
    {"calibrate-turntable", "laser plane(s) and turntable axis from checkerboard photos",
     RunCalibrateTurntable},
    {"import-fabscan", "rig file from a FabScanPi calibration", RunImportFabscan},
    {"scan-turntable", "run a whole turntable scan: home, lasers, step, capture, mesh",
     RunScanTurntable},
    {"refine-lasers", "make the two lasers of a turntable agree: measure, refine the laser-1 plane",
     RunRefineLasers},
};

}  // namespace lasersnap::cli
