// `lasersnap simulate` (SPEC section 4): renders a laser + texture pair of an analytic scene with
// the virtual raster rig, and writes the pair, the rig file and the ground truth.
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "args.h"
#include "cli_progress.h"
#include "commands.h"
#include "lasersnap/core/error.h"
#include "lasersnap/io/rig_file.h"
#include "lasersnap/sim/raster_render.h"
#include "lasersnap/sim/scene.h"

namespace lasersnap::cli {
namespace {

std::vector<double> ParseDistortion(const std::string& text) {
  std::vector<double> k;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      size_t used = 0;
      const double v = std::stod(item, &used);
      if (used != item.size() || !std::isfinite(v)) throw std::invalid_argument(item);
      k.push_back(v);
    } catch (const std::exception&) {
      ThrowUsage("option '--distortion' needs comma-separated numbers k1,k2,p1,p2[,k3], got '" +
                 text + "'");
    }
  }
  if (k.size() != 4 && k.size() != 5 && k.size() != 8) {
    ThrowUsage("option '--distortion' needs 4, 5 or 8 coefficients (k1,k2,p1,p2[,k3[,k4,k5,k6]]), got " +
               std::to_string(k.size()));
  }
  return k;
}

}  // namespace

int RunSimulate(int argc, char** argv) {
  ArgParser args("simulate",
                 "Render what the raster camera would photograph of an analytic scene (the virtual "
                 "rig): the laser photo, the texture photo, the rig file and the ground truth.");
  args.Option("scene", "NAME", "scene to render (see --list-scenes)")
      .Option("rig", "RIG.yml", "raster rig file (camera + raster section); e.g. calibration/prototype_rig.yml")
      .Option("output-dir", "DIR", "folder to write into (created if missing)")
      .Option("imaging", "PRESET",
              "clean (no noise, ambient 15), realistic (speckle 0.3, blur 0.8 px, noise 2, JPEG 88, "
              "ambient 30) or harsh (speckle 0.5, laser peak 90, blur 1 px, noise 4, JPEG 80)",
              false, "realistic")
      .Option("seed", "N", "seed of the speckle and sensor noise (same seed, same images)", false, "1")
      .Option("jpeg-quality", "Q", "JPEG round trip at quality Q (1-100; 0 = none) instead of the preset's")
      .Option("distortion", "K1,K2,P1,P2[,K3]",
              "render through a lens with these OpenCV distortion coefficients (written to rig.yml); "
              "default: the rig's own")
      .Option("supersample", "N", "N x N rays per pixel (1-8) instead of the preset's")
      .Option("backdrop-albedo", "A",
              "albedo (0-1) of the wall 900 mm away behind the sphere, head and pot: 0.015 is black "
              "velvet, 0.3 a room's wall, which the raster lights around the object",
              false, "0.015")
      .Option("format", "png|jpg",
              "image format of laser.* and texture.*; jpg writes the JPEG of the round trip as is "
              "(quality 95 when the preset has none)",
              false, "png")
      .Flag("no-ground-truth", "write only laser.*, texture.* and rig.yml (no depth_mm.tiff, "
                               "line_id.png, object_mask.png)")
      .Flag("list-scenes", "print the scene names with a description and exit")
      .Epilog(
          "Writes into DIR: laser.<fmt>, texture.<fmt>, rig.yml (the rig with the rendered "
          "distortion), depth_mm.tiff (float32 Z in mm per pixel centre, NaN = nothing), "
          "line_id.png (16-bit, line id + 1, 0 = no line) and object_mask.png (255 = object). "
          "All files appear together or none.\n"
          "example: lasersnap simulate --scene head --rig calibration/prototype_rig.yml "
          "--output-dir /tmp/head --format jpg --jpeg-quality 92");
  if (!args.Parse(argc, argv)) return 0;
  if (args.Has("list-scenes")) {
    for (const std::string& name : sim::SceneNames()) {
      std::printf("%-14s %s\n", name.c_str(), sim::SceneDescription(name).c_str());
    }
    return 0;
  }
  for (const char* required : {"scene", "rig", "output-dir"}) {
    if (!args.Has(required)) {
      ThrowUsage(std::string("missing required option '--") + required +
                 "'; see 'lasersnap simulate --help'");
    }
  }
  const std::string scene_name = args.Get("scene");
  const double backdrop_albedo = args.GetDouble("backdrop-albedo");
  if (!(backdrop_albedo >= 0.0 && backdrop_albedo <= 1.0)) ThrowUsage("option '--backdrop-albedo' must be 0-1");
  const auto scene = sim::MakeScene(scene_name, backdrop_albedo);
  sim::ImagingOptions options = sim::ImagingPreset(args.Get("imaging"));
  const int seed = args.GetInt("seed");
  if (seed < 0) ThrowUsage("option '--seed' needs a whole number >= 0");
  options.seed = static_cast<unsigned>(seed);
  if (args.Has("jpeg-quality")) {
    options.jpeg_quality = args.GetInt("jpeg-quality");
    if (options.jpeg_quality < 0 || options.jpeg_quality > 100) {
      ThrowUsage("option '--jpeg-quality' must be 0-100");
    }
  }
  if (args.Has("supersample")) {
    options.supersample = args.GetInt("supersample");
    if (options.supersample < 1 || options.supersample > 8) ThrowUsage("option '--supersample' must be 1-8");
  }
  if (args.Has("distortion")) options.distortion = ParseDistortion(args.Get("distortion"));
  std::string format = args.Get("format");
  if (format == "jpeg") format = "jpg";
  if (format != "png" && format != "jpg") ThrowUsage("option '--format' must be png or jpg");
  if (format == "jpg" && options.jpeg_quality == 0) options.jpeg_quality = 95;

  const Rig rig = ReadRigFile(args.Get("rig"));
  if (!rig.raster) {
    ThrowBadInput(args.Get("rig") + ": the rig has no 'raster' section; simulate needs a raster rig");
  }
  if (rig.image_rotation_cw_deg != 0) {
    ThrowBadInput(args.Get("rig") + ": image_rotation_cw_deg must be 0 for the virtual raster rig");
  }

  CliProgress progress;
  const sim::RasterShot shot = sim::RenderRasterShot(*scene, rig, options, &progress);
  progress.Update(1.0, "write files");
  const bool ground_truth = !args.Has("no-ground-truth");
  WriteRasterShot(shot, args.Get("output-dir"), "." + format, ground_truth);
  progress.Finish();

  // Summary on stdout.
  int object_px = 0, lit_px = 0, shadow_px = 0;
  std::vector<bool> line_seen(rig.raster->elevation_angles_deg.size(), false);
  double zmin = 1e300, zmax = -1e300;
  for (int v = 0; v < shot.line_id.rows; ++v) {
    for (int u = 0; u < shot.line_id.cols; ++u) {
      const bool object = shot.object_mask.at<uchar>(v, u) != 0;
      const short id = shot.line_id.at<short>(v, u);
      if (object) {
        ++object_px;
        const double z = shot.depth_mm.at<float>(v, u);
        zmin = std::min(zmin, z);
        zmax = std::max(zmax, z);
        if (id >= 0) {
          ++lit_px;
          line_seen[static_cast<size_t>(id)] = true;
        }
        if (shot.shadow_mask.at<uchar>(v, u)) ++shadow_px;
      }
    }
  }
  int lines_on_object = 0;
  for (bool b : line_seen) lines_on_object += b ? 1 : 0;
  std::printf("scene: %s (%s imaging, seed %u, %dx%d rays per pixel, JPEG %s)\n", scene_name.c_str(),
              args.Get("imaging").c_str(), options.seed, options.supersample, options.supersample,
              options.jpeg_quality > 0 ? std::to_string(options.jpeg_quality).c_str() : "none");
  std::printf("image: %dx%d, object pixels %d", shot.laser_bgr.cols, shot.laser_bgr.rows, object_px);
  if (object_px > 0) std::printf(", object depth %.1f-%.1f mm", zmin, zmax);
  std::printf("\nlaser: %d of %zu lines on the object, %d lit object pixels, %d in cast shadow\n",
              lines_on_object, line_seen.size(), lit_px, shadow_px);
  std::printf("render: %.0f ms\n", shot.render_ms);
  std::printf("wrote: %s/{laser.%s, texture.%s, rig.yml%s}\n", args.Get("output-dir").c_str(),
              format.c_str(), format.c_str(),
              ground_truth ? ", depth_mm.tiff, line_id.png, object_mask.png" : "");
  return 0;
}

}  // namespace lasersnap::cli
