// lasersnap turntable: frames of a turntable scan + rig -> merged scan of the object
// (SPEC section 4; object frame = camera frame at frame 0).
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "args.h"
#include "cli_progress.h"
#include "commands.h"
#include "frame_args.h"
#include "lasersnap/core/error.h"
#include "lasersnap/io/atomic_file.h"
#include "lasersnap/io/mesh_io.h"
#include "lasersnap/io/rig_file.h"
#include "lasersnap/turntable/scan.h"

namespace lasersnap::cli {

int RunTurntable(int argc, char** argv) {
  ArgParser args("turntable",
                 "Merges the frames of a turntable scan into one scan of the object: laser line\n"
                 "per image row, ray/plane intersection, rotation back about the axis (frame k was\n"
                 "taken after the table turned k * step_deg), outlier removal, normals toward the\n"
                 "camera, watertight surface (CGAL). Output in the object frame (camera at frame 0).");
  args.Option("frames", "DIR", "folder of laser frames, in file-name order", true)
      .Option("rig", "RIG.yml", "rig file with laser_plane(s) and turntable", true)
      .Option("output", "MESH", "output: .ply (points with --points-only, or mesh), .stl, .obj", true)
      .Option("laser", "INDEX", "laser plane the frames show (two-laser rigs)", false, "0")
      .Option("split-column", "U", "frames show two lines: laser 0 right of column U, laser 1 left")
      .Option("color-frames", "DIR", "laser-off frames (same count and order) for point colours")
      .Flag("points-only", "write the merged points (PLY) instead of a surface")
      .Option("surface", "METHOD", "alpha-wrap (watertight by construction) or poisson", false, "alpha-wrap")
      .Flag("flat-base", "close the bottom with a flat base so the print stands");
  AddFrameOptions(args)
      .Option("frame-stride", "N", "use every n-th frame", false, "1")
      .Option("turn-offset-deg", "A", "the table had already turned A degrees at the first frame (a laser "
              "scanned in a turn of its own, as laser 1 of FabScanPi)", false, "0")
      .Option("json-report", "FILE", "write counts and per-stage timings (ms) as JSON")
      .Flag("allow-rescale", "resize frames whose size differs from the rig's (not recommended)");
  if (!args.Parse(argc, argv)) return 0;

  const std::string output = args.Get("output");
  if (!IsMeshExtension(output)) ThrowUsage("--output must end in .obj, .ply or .stl: '" + output + "'");
  const bool points_only = args.Has("points-only");
  if (points_only && output.size() >= 4 && output.substr(output.size() - 4) != ".ply") {
    ThrowUsage("--points-only writes a point cloud: --output must end in .ply");
  }
  CheckOutputPathWritable(output, "--output");
  if (args.Has("json-report")) CheckOutputPathWritable(args.Get("json-report"), "--json-report");

  turntable::ScanOptions options;
  options.points_only = points_only;
  ReadFrameOptions(args, options.frame);
  options.frame_stride = args.GetInt("frame-stride");
  options.allow_rescale = args.Has("allow-rescale");
  options.surface.method = turntable::ParseSurfaceMethod(args.Get("surface"));
  options.surface.base.enabled = args.Has("flat-base");
  if (args.Has("split-column")) {
    const int split = args.GetInt("split-column");
    if (split <= 0) ThrowUsage("--split-column must be a positive image column");
    options.lasers = {turntable::LaserView{0, split, 0}, turntable::LaserView{1, 0, split}};
  } else {
    options.lasers = {turntable::LaserView{args.GetInt("laser"), 0, 0}};
  }
  options.Check();

  const Rig rig = ReadRigFile(args.Get("rig"));
  if (!rig.turntable) {
    ThrowBadInput(args.Get("rig") + ": rig has no 'turntable' section; run 'lasersnap calibrate-turntable' "
                  "or 'lasersnap import-fabscan' first");
  }
  if (rig.laser_planes.empty()) ThrowBadInput(args.Get("rig") + ": rig has no laser_plane(s)");
  const auto frames = turntable::ListFrameFiles(args.Get("frames"), "--frames");
  std::vector<std::filesystem::path> colors;
  if (args.Has("color-frames")) colors = turntable::ListFrameFiles(args.Get("color-frames"), "--color-frames");

  const double turn_offset_deg = args.GetDouble("turn-offset-deg");
  if (!std::isfinite(turn_offset_deg)) ThrowUsage("--turn-offset-deg must be a number of degrees");
  if (turn_offset_deg != 0.0) {
    options.frame_positions.resize(frames.size());
    for (size_t i = 0; i < frames.size(); ++i) {
      options.frame_positions[i] = static_cast<double>(i) + turn_offset_deg / rig.turntable->step_deg;
    }
  }
  CliProgress progress;
  const turntable::ScanResult result = turntable::ScanFromFiles(frames, colors, rig, options, &progress);
  progress.Finish();
  MeshWriteOptions write_options;
  write_options.points_only = points_only;
  if (points_only) {
    WriteMesh(turntable::CloudAsMesh(result.cloud), output, write_options);
  } else {
    WriteMesh(result.mesh, output, write_options);
  }
  if (args.Has("json-report")) {
    const std::string json = turntable::ScanReportJson(result);
    WriteFileAtomically(args.Get("json-report"), [&](const std::filesystem::path& tmp) {
      std::ofstream out(tmp, std::ios::binary);
      out << json;
      if (!out) throw Error(ExitCode::kOther, "cannot write " + tmp.string());
    });
  }
  std::printf("%d frames, %zu points, %zu merged", result.frames_used, result.points.size(), result.cloud.size());
  if (!points_only) {
    const auto topo = turntable::CheckTopology(result.mesh);
    std::printf(", mesh %zu vertices %zu faces (%s)", result.mesh.NumVertices(), result.mesh.NumFaces(),
                topo.Watertight() ? "watertight" : "NOT watertight");
  }
  std::printf(" -> %s\n", output.c_str());
  for (const auto& [stage, ms] : result.stage_ms) std::printf("  %-16s %9.1f ms\n", stage.c_str(), ms);
  return 0;
}

}  // namespace lasersnap::cli
