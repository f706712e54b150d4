// The virtual raster rig: renders the laser photo and the texture photo the point-and-shoot
// camera of the paper would take of an analytic scene, with ground truth.
//
// Image formation (per pixel, n x n supersampled rays through the (distorted) pixel):
//   laser(P) = laser_peak * albedo_r(P) * max(0, cos(normal, P->S)) * visible(P, S)
//              * sum_i exp(-dist_i(P)^2 / (2 laser_sigma_mm^2))
// with S = (0, d, -a) the raster source (SPEC section 2), dist_i the perpendicular distance of
// P to plane i (RasterPlane) and visible() a shadow ray P->S. The laser light lands mostly in
// red (a small leak into green and blue, as on a Bayer sensor), the ambient light
// (ambient * albedo) in every channel. Then: multiplicative, spatially correlated speckle on the
// laser light only, Gaussian blur, additive sensor noise, 8-bit quantization, optional JPEG.
// The texture photo is the same scene under soft white light without laser.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "lasersnap/core/progress.h"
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
  // Fractions of the laser light that leak into the green and blue channels.
  double laser_leak_green = 0.08;
  double laser_leak_blue = 0.04;

  // Throws Error(kUsage) naming the field when a setting is out of range.
  void Check() const;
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
  // When options.jpeg_quality > 0: the JPEG files whose decoding gave laser_bgr / texture_bgr
  // (WriteRasterShot writes these bytes as-is for ".jpg", so the files equal the images).
  std::vector<uchar> laser_jpeg, texture_jpeg;
  // CV_8U, 255 where the pixel centre is within 2 sigma of a sheet, faces the source, but the
  // segment to the source is blocked (cast shadow).
  cv::Mat shadow_mask;
  double render_ms = 0.0;     // wall-clock time of RenderRasterShot
};

// Renders both photos and the ground truth. rig.raster must be set. Deterministic given
// options.seed (also across thread counts). progress (may be null) hears "render" per rows
// done and can cancel (throws Cancelled).
RasterShot RenderRasterShot(const Scene& scene, const Rig& rig, const ImagingOptions& options,
                            ProgressSink* progress = nullptr);

// Writes laser.png, texture.png, rig.yml, depth_mm.tiff (float), line_id.png (16-bit, id+1),
// object_mask.png into `dir` (created if missing). All files appear together or none
// (AtomicFileSet). Without ground truth only laser, texture and rig.yml are written.
void WriteRasterShot(const RasterShot& shot, const std::filesystem::path& dir,
                     const std::string& image_extension = ".png", bool ground_truth = true);

// The speckle multiplier field: log-normal with mean 1 and standard deviation `contrast`, made
// from white Gaussian noise low-passed by a Gaussian of sigma grain_px (so its correlation
// falls to exp(-1/4) at a lag of grain_px). CV_32F of `size`. Deterministic in `seed`.
cv::Mat MakeSpeckleField(cv::Size size, double contrast, double grain_px, unsigned seed);

// Normalized undistorted coordinates (x, y) of distorted pixels (u, v): cv::undistortPoints
// followed by Newton steps on the forward OpenCV model (4, 5 or 8 coefficients) until the
// reprojection residual is below 1e-10 px. Without distortion: (u - cx) / fx, (v - cy) / fy.
std::vector<cv::Point2d> UndistortPixelsExact(const std::vector<cv::Point2d>& pixels,
                                              const CameraIntrinsics& camera);

}  // namespace lasersnap::sim
