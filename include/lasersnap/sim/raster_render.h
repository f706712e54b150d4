// The virtual raster rig: renders the laser photo and the texture photo the point-and-shoot
// camera of the paper would take of an analytic scene, with ground truth.
#pragma once

#include <filesystem>
#include <string>

#include <opencv2/core.hpp>

#include "lasersnap/core/rig.h"
#include "lasersnap/sim/scene.h"

namespace lasersnap::sim {

struct ImagingOptions {
  double laser_sigma_mm = 0.35;     // Gaussian half-thickness of each laser sheet
  double laser_peak = 230.0;        // red level of a sheet on white albedo, 0-255, before noise
  double ambient = 20.0;            // ambient light on white albedo (laser photo), 0-255
  double texture_light = 200.0;     // texture photo illumination on white albedo
  double speckle_contrast = 0.0;    // std of multiplicative speckle (0 = none)
  double speckle_grain_px = 1.5;    // correlation length of the speckle
  double blur_sigma_px = 0.0;       // optical blur
  double noise_sigma = 0.0;         // additive sensor noise, grey levels
  int jpeg_quality = 0;             // 0 = no JPEG round trip
  int supersample = 4;              // n x n rays per pixel
  unsigned seed = 1;
  // Camera distortion used when rendering (the rig's distortion_coefficients are set to it).
  std::vector<double> distortion;
};

// Presets of issue 3: clean (no noise), realistic (speckle, blur 0.8 px, JPEG ~88, ambient),
// harsh (strong speckle, dim laser).
ImagingOptions CleanImaging();
ImagingOptions RealisticImaging();
ImagingOptions HarshImaging();
ImagingOptions ImagingPreset(const std::string& name);  // "clean" | "realistic" | "harsh"

struct RasterShot {
  Rig rig;                    // the rig used, with the distortion that was rendered
  cv::Mat laser_bgr;          // CV_8UC3
  cv::Mat texture_bgr;        // CV_8UC3
  cv::Mat depth_mm;           // CV_32F, Z of the surface seen at each pixel centre, NaN = none
  cv::Mat object_mask;        // CV_8U, 255 where the pixel centre sees the object
  // CV_16S: id of the laser line lighting the pixel centre (within 2 sigma of a sheet, not
  // shadowed), -1 elsewhere.
  cv::Mat line_id;
};

// Renders both photos and the ground truth. rig.raster must be set.
RasterShot RenderRasterShot(const Scene& scene, const Rig& rig, const ImagingOptions& options);

// Writes laser.png, texture.png, rig.yml, depth_mm.tiff (float), line_id.png (16-bit, id+1),
// object_mask.png into `dir` (created if missing).
void WriteRasterShot(const RasterShot& shot, const std::filesystem::path& dir,
                     const std::string& image_extension = ".png");

}  // namespace lasersnap::sim
