// lasersnap refine-lasers: the laser-0 and laser-1 scans of one object -> how well they agree,
// and a rig whose laser-1 plane (and, on request, laser-1 turn offset) makes them agree
// (issue 7, part 4: two-laser scanners famously give two offset surfaces).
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
#include "lasersnap/io/rig_file.h"
#include "lasersnap/turntable/agreement.h"
#include "lasersnap/turntable/scan.h"

namespace lasersnap::cli {

int RunRefineLasers(int argc, char** argv) {
  ArgParser args("refine-lasers",
                 "Scans the frames of laser 0 and of laser 1, measures how well the two clouds agree\n"
                 "(median point-to-surface distance over their overlap, both directions), and refines\n"
                 "the laser-1 plane (3 parameters; laser 0 is the reference) by robust least squares\n"
                 "over the overlap. With --find-turn-offset it also searches and refines the table\n"
                 "angle at which the laser-1 turn started (scanners without a home switch, FabScanPi);\n"
                 "pass that angle to `lasersnap turntable --laser 1 --turn-offset-deg`. Writes the rig\n"
                 "with the refined laser-1 plane.");
  args.Option("frames0", "DIR", "frames lit by laser 0, in file-name order", true)
      .Option("frames1", "DIR", "frames lit by laser 1, in file-name order", true)
      .Option("rig", "RIG.yml", "rig file with two laser_planes and turntable", true)
      .Option("output", "RIG.yml", "rig file to write with the refined laser-1 plane", true)
      .Option("split-column", "U", "laser 0's line lies right of column U, laser 1's left of it")
      .Flag("find-turn-offset", "search and refine the start angle of the laser-1 turn");
  AddFrameOptions(args)
      .Option("json-report", "FILE", "write the agreement before and after and the changes as JSON");
  if (!args.Parse(argc, argv)) return 0;
  const std::string output = args.Get("output");
  CheckOutputPathWritable(output, "--output");
  if (args.Has("json-report")) CheckOutputPathWritable(args.Get("json-report"), "--json-report");

  const Rig rig = ReadRigFile(args.Get("rig"));
  if (!rig.turntable) ThrowBadInput(args.Get("rig") + ": rig has no 'turntable' section");
  if (rig.laser_planes.size() < 2) ThrowBadInput(args.Get("rig") + ": rig has fewer than two laser planes");
  const bool undistort = !args.Has("no-undistort");
  int split = 0;
  if (args.Has("split-column")) {
    split = args.GetInt("split-column");
    if (split <= 0) ThrowUsage("--split-column must be a positive image column");
  }
  auto scan = [&](int laser, const std::string& option) {
    turntable::ScanOptions o;
    o.points_only = true;
    ReadFrameOptions(args, o.frame);
    o.lasers = {split == 0 ? turntable::LaserView{laser, 0, 0}
                           : (laser == 0 ? turntable::LaserView{0, split, 0} : turntable::LaserView{1, 0, split})};
    o.Check();
    const auto frames = turntable::ListFrameFiles(args.Get(option), "--" + option);
    CliProgress progress;
    auto points = turntable::ScanFromFiles(frames, {}, rig, o, &progress).points;
    progress.Finish();
    return points;
  };
  const std::vector<turntable::ScanPoint> a = scan(0, "frames0"), b = scan(1, "frames1");

  turntable::TwoLaserRefineOptions ro;
  if (args.Has("find-turn-offset")) {
    const turntable::TurnOffsetSearch t = turntable::FindTurnOffset(a, b, rig, undistort);
    std::printf("turn offset search: %.2f deg (%zu points within 1.5 mm, %zu at 0 deg)\n", t.offset_deg, t.inliers,
                t.inliers_at_zero);
    ro.refine_laser1_angle = true;
    ro.laser1_angle_start_deg = t.offset_deg;
  }
  const turntable::TwoLaserRefineResult r = turntable::RefineTwoLasers(a, b, rig, undistort, ro);
  const turntable::SurfaceAgreement at_zero = turntable::MeasureSurfaceAgreement(a, b);
  std::printf("laser 0: %zu points, laser 1: %zu points\n", a.size(), b.size());
  std::printf("agreement with the given rig:   median %.3f mm, p90 %.3f mm (%zu + %zu pairs)\n", at_zero.median_mm,
              at_zero.p90_mm, at_zero.pairs_ab, at_zero.pairs_ba);
  if (args.Has("find-turn-offset")) {
    std::printf("at the searched turn offset:    median %.3f mm, p90 %.3f mm\n", r.before.median_mm, r.before.p90_mm);
  }
  std::printf("after refinement:               median %.3f mm, p90 %.3f mm (%zu + %zu pairs)\n", r.after.median_mm,
              r.after.p90_mm, r.after.pairs_ab, r.after.pairs_ba);
  std::printf("laser-1 plane: normal moved %.4f deg, offset at the axis %.3f mm\n", r.plane_normal_change_deg,
              r.plane_offset_change_at_axis_mm);
  if (args.Has("find-turn-offset")) {
    std::printf("laser-1 turn offset: %.3f deg (lasersnap turntable --laser 1 --turn-offset-deg %.3f)\n",
                r.laser1_angle_offset_deg, r.laser1_angle_offset_deg);
  }
  if (args.Has("json-report")) {
    char json[1024];
    std::snprintf(json, sizeof json,
                  "{\n  \"points_laser0\": %zu,\n  \"points_laser1\": %zu,\n  \"median_given_mm\": %.4f,\n"
                  "  \"median_before_mm\": %.4f,\n  \"median_after_mm\": %.4f,\n  \"p90_after_mm\": %.4f,\n"
                  "  \"plane_normal_change_deg\": %.5f,\n  \"plane_offset_change_at_axis_mm\": %.4f,\n"
                  "  \"laser1_turn_offset_deg\": %.4f\n}\n",
                  a.size(), b.size(), at_zero.median_mm, r.before.median_mm, r.after.median_mm, r.after.p90_mm,
                  r.plane_normal_change_deg, r.plane_offset_change_at_axis_mm, r.laser1_angle_offset_deg);
    const std::string text = json;
    WriteFileAtomically(args.Get("json-report"), [&](const std::filesystem::path& tmp) {
      std::ofstream out(tmp, std::ios::binary);
      out << text;
      if (!out) throw Error(ExitCode::kOther, "cannot write " + tmp.string());
    });
  }
  WriteRigFile(r.rig, output);
  std::printf("wrote %s\n", output.c_str());
  return 0;
}

}  // namespace lasersnap::cli
