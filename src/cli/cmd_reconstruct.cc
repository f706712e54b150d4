// lasersnap reconstruct: laser photo + texture photo + rig -> textured mesh (SPEC section 4).
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "args.h"
#include "cli_progress.h"
#include "commands.h"
#include "lasersnap/core/error.h"
#include "lasersnap/core/reconstruction.h"
#include "lasersnap/io/atomic_file.h"
#include "lasersnap/io/image_io.h"
#include "lasersnap/io/mesh_io.h"
#include "lasersnap/io/rig_file.h"

namespace lasersnap::cli {

namespace {
int ParseChannel(const std::string& name) {
  if (name == "red") return 2;
  if (name == "green") return 1;
  if (name == "blue") return 0;
  ThrowUsage("--laser-channel must be red, green or blue, got '" + name + "'");
}
}  // namespace

int RunReconstruct(int argc, char** argv) {
  ArgParser args("reconstruct",
                 "Reconstructs a textured mesh from one laser photo and one texture photo taken\n"
                 "by the raster rig (paper sections 4.1-4.3). The mesh is in the camera frame, mm.");
  args.Option("laser", "IMG", "photo with the laser lines", true)
      .Option("texture", "IMG", "photo of the same scene without laser (texture)", true)
      .Option("rig", "RIG.yml", "rig file with intrinsics and elevation angles", true)
      .Option("output", "MESH", "output mesh: .obj (+ .mtl + texture), .ply or .stl", true)
      .Flag("no-fill-holes", "do not interpolate gaps of the lines nor span lost lines with faces (keep real holes open)")
      .Flag("no-align-texture", "use the texture photo as it is (default: moved onto the laser photo when the "
            "camera shifted between the two shots)")
      .Flag("no-line-tracking", "do not follow labelled lines past their ends where they fade "
            "(at a limb or a grazing flank)")
      .Option("threshold", "N", "peak threshold in grey levels above the local background (0-255); "
              "default: estimated from the photo")
      .Option("json-report", "FILE", "write counts and per-stage timings (ms) as JSON")
      .Option("sample-step", "PX", "keep every n-th column of each line (of the working photo, see "
              "--working-width); auto = 2 px per 640 px of its width", false, "auto")
      .Option("laser-channel", "NAME", "red, green or blue", false, "red")
      .Option("max-gap", "PX",
              "longest gap along a line that hole filling bridges (at most 30 in a photo that loses lines)", false,
              "60")
      .Option("depth-range", "MIN,MAX", "working volume in mm for the top-most line check; "
              "default: where the whole raster fits in the image")
      .Option("working-width", "PX", "photos wider than this are reconstructed shrunk to fit (by a whole "
              "factor; the mesh keeps the full-size texture); 0 = at their own size", false, "2048")
      .Flag("allow-rescale", "resize photos whose size differs from the rig's (not recommended)");
  if (!args.Parse(argc, argv)) return 0;

  const std::string output = args.Get("output");
  if (!IsMeshExtension(output)) ThrowUsage("--output must end in .obj, .ply or .stl: '" + output + "'");
  CheckOutputPathWritable(output, "--output");
  if (args.Has("json-report")) CheckOutputPathWritable(args.Get("json-report"), "--json-report");

  ReconstructionOptions options;
  options.extraction.laser_channel = ParseChannel(args.Get("laser-channel"));
  if (args.Has("threshold")) options.extraction.threshold = args.GetDouble("threshold");
  options.holes.enabled = !args.Has("no-fill-holes");
  options.tracking.enabled = !args.Has("no-line-tracking");
  options.alignment.enabled = !args.Has("no-align-texture");
  options.holes.max_gap_px = args.GetDouble("max-gap");
  options.max_working_width_px = args.GetInt("working-width");
  options.triangulation.sample_step_px = args.Get("sample-step") == "auto" ? 0 : args.GetInt("sample-step");
  if (args.Get("sample-step") != "auto" && options.triangulation.sample_step_px < 1) {
    ThrowUsage("--sample-step must be 1 to 200 px, or auto");
  }
  if (args.Has("depth-range")) {
    const std::string text = args.Get("depth-range");
    double lo = 0, hi = 0;
    char extra = 0;
    if (std::sscanf(text.c_str(), "%lf,%lf%c", &lo, &hi, &extra) != 2 || !(lo > 0) || !(hi > lo)) {
      ThrowUsage("--depth-range needs MIN,MAX in mm with 0 < MIN < MAX, got '" + text + "'");
    }
    options.labels.min_working_depth_mm = lo;
    options.labels.max_working_depth_mm = hi;
  }
  options.Check();

  const Rig rig = ReadRigFile(args.Get("rig"));
  if (!rig.raster) {
    ThrowBadInput(args.Get("rig") + ": rig has no 'raster' section (elevation angles); run "
                  "'lasersnap calibrate-raster' first");
  }
  const bool rescale = args.Has("allow-rescale");
  const cv::Mat laser = PrepareImageForRig(ReadImageBgr(args.Get("laser"), "--laser"), rig,
                                           "--laser " + args.Get("laser"), rescale);
  const cv::Mat texture = PrepareImageForRig(ReadImageBgr(args.Get("texture"), "--texture"), rig,
                                             "--texture " + args.Get("texture"), rescale);

  CliProgress progress;
  const ReconstructionResult result = Reconstruct(laser, texture, rig, options, &progress);
  progress.Finish();
  if (result.mesh.NumFaces() == 0) {
    ThrowNothingToReconstruct("laser lines were labelled but no surface could be meshed");
  }
  // Report first, mesh last: a failure of either leaves neither (the report is removed).
  if (args.Has("json-report")) {
    const std::string json = ReconstructionReportJson(result);
    WriteFileAtomically(args.Get("json-report"), [&](const std::filesystem::path& tmp) {
      std::ofstream out(tmp, std::ios::binary);
      out << json;
      if (!out.flush()) throw Error(ExitCode::kOther, "cannot write " + args.Get("json-report"));
    });
  }
  try {
    WriteMesh(result.mesh, output);
  } catch (...) {
    if (args.Has("json-report")) std::filesystem::remove(args.Get("json-report"));
    throw;
  }
  double total_ms = 0;
  for (const auto& s : result.stage_ms) total_ms += s.second;
  std::printf("lines found %d of %d, samples %zu (removed %zu, filled %zu), %zu vertices, %zu triangles, %.1f ms\n",
              result.num_lines_found, result.labelling.num_lines_in_rig, result.samples.size(),
              result.cleanup.removed.size(), result.filled.size(), result.mesh.NumVertices(),
              result.mesh.NumFaces(), total_ms);
  if (result.working_scale != 1.0) {
    std::printf("reconstructed at %dx%d px (the photos are %dx%d; the mesh keeps the full-size texture)\n",
                result.peaks.image_size.width, result.peaks.image_size.height, result.photo_size.width,
                result.photo_size.height);
  }
  const TextureAlignment& shift = result.texture_alignment;
  if (shift.applied) {
    // Moved back: by minus the shift and the turn; y points down, so a positive turn is clockwise.
    const double back_deg = -shift.turn_deg;
    char turn[64] = "";
    if (back_deg != 0.0) {
      std::snprintf(turn, sizeof turn, " and turned %.3f degrees %s", std::abs(back_deg),
                    back_deg > 0 ? "clockwise" : "counter-clockwise");
    }
    std::printf("the texture photo was moved by (%.2f, %.2f) px%s onto the laser photo (the camera moved "
                "between the shots; uncertain to %.2f px)\n",
                -shift.shift_px.x, -shift.shift_px.y, turn, shift.disagreement_px);
  }
  if (shift.LeftAsUncertain(options.alignment)) {
    std::printf("the texture photo seems shifted by (%.2f, %.2f) px against the laser photo, but the photos' "
                "halves disagree by %.2f px: left as it is (its texture may sit off the geometry; "
                "a tripod keeps the two shots together)\n",
                shift.shift_px.x, shift.shift_px.y, shift.disagreement_px);
  }
  if (result.labelling.loses_lines) {
    // Labelling step 9 dropped what it could not label with confidence: say why the mesh has holes.
    std::printf("the photo loses lines (%.0f %% of the gaps between lines span lost ones: a dim laser?); "
                "%zu segments whose line ids were uncertain were dropped; a brighter laser or a "
                "higher-resolution photo keeps more\n",
                100.0 * result.labelling.lost_line_share, result.labelling.consensus_dropped_segments.size());
  }
  if (result.peaks.Overexposed()) {
    std::printf("the laser is overexposed (%.0f %% of the line peaks are clipped at the sensor's top level); "
                "clipped lines lose their centres and, where they meet, their ids: a shorter exposure, a "
                "smaller aperture or a dimmer laser keeps them\n",
                100.0 * result.peaks.ClippedShare());
  }
  std::printf("wrote %s\n", output.c_str());
  return 0;
}

}  // namespace lasersnap::cli
