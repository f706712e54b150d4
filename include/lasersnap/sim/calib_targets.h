// Calibration targets for the virtual rig (issue 4): photos of a planar board (checkerboard or
// any printed texture such as a ChArUco board) at random poses with blur, noise and lens
// distortion, and the flat wall at a known depth with the raster laser on and a vertical ruler
// drawn on it. Everything is rendered by exact ray casting with supersampling, so tests compare
// calibration results against the known camera and rig.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "lasersnap/core/rig.h"
#include "lasersnap/sim/raster_render.h"
#include "lasersnap/sim/scene.h"

namespace lasersnap::sim {

// A printed planar target: a grey texture (CV_8U, 0 = black ink, 255 = paper) on the board plane.
// Board frame: x along texture columns, y along texture rows, z = 0 on the board, mm.
// Texel (i, j) covers [origin + j*mm_per_texel, origin + (j+1)*mm_per_texel) in x (rows in y).
struct PlanarTarget {
  cv::Mat texture;                 // CV_8U
  double mm_per_texel = 1.0;
  cv::Point2d origin_mm;           // board-frame position of the texture's top-left corner
  cv::Size2d SizeMm() const {
    return {texture.cols * mm_per_texel, texture.rows * mm_per_texel};
  }
  // Board-frame corners of the texture rectangle (mm), for visibility checks.
  std::vector<cv::Point3d> OutlineMm() const;
};

// Checkerboard with cols x rows inner corners (OpenCV patternSize), squares of square_mm, a white
// margin of margin_squares squares around it. Board-frame origin at the first inner corner.
PlanarTarget MakeCheckerboardTarget(int cols, int rows, double square_mm,
                                    double margin_squares = 1.0, int texels_per_square = 16);

// Any board image whose squares are exactly texels_per_square texels (e.g. calib's
// DrawCharucoBoard), with a white margin of margin_mm added; board origin at the image's
// top-left corner.
PlanarTarget MakeTextureTarget(const cv::Mat& board_image, double square_mm,
                               int texels_per_square, double margin_mm = 10.0);

struct BoardPose {
  cv::Matx33d board_to_cam_rotation = cv::Matx33d::eye();
  cv::Vec3d board_origin_in_cam_mm;  // translation: X_cam = R X_board + t
};

struct BoardPhotoOptions {
  double paper_level = 210.0;    // grey level of white paper
  double ink_level = 25.0;       // grey level of black ink
  double background_level = 70.0;  // what lies around the board
  double blur_sigma_px = 0.7;    // optical blur
  double noise_sigma = 2.0;      // additive Gaussian sensor noise, grey levels
  double vignetting = 0.15;      // relative darkening at the image corners
  int supersample = 3;           // n x n rays per pixel
  int jpeg_quality = 0;          // 0 = no JPEG round trip
  unsigned seed = 1;
};

// Renders the photo (CV_8UC3 BGR, camera.image_width x image_height) the camera with its
// distortion takes of the target at `pose`.
cv::Mat RenderBoardPhoto(const PlanarTarget& target, const BoardPose& pose,
                         const CameraIntrinsics& camera, const BoardPhotoOptions& options);

// n random poses that keep the whole target inside the image with margin_px to spare: distance
// of the board centre in [min_distance_mm, max_distance_mm], tilt up to max_tilt_deg about a
// random axis in the board plane, spin about the board normal up to max_spin_deg, centre spread
// over the image. Deterministic for a seed; throws Error(kUsage) when no pose fits.
std::vector<BoardPose> RandomBoardPoses(const PlanarTarget& target, const CameraIntrinsics& camera,
                                        int n, unsigned seed, double min_distance_mm,
                                        double max_distance_mm, double max_tilt_deg = 40.0,
                                        double max_spin_deg = 15.0, double margin_px = 12.0);

// The flat wall of calibrate-raster: the plane Z = wall_distance_mm (fronto-parallel), white
// paint, and a vertical ruler strip (light card with black ticks every tick_spacing_mm,
// tick 0 at Y = 0, i.e. on the optical axis height).
struct RulerOptions {
  bool enabled = true;
  double x_mm = -80.0;            // left edge of the strip in the camera frame
  double width_mm = 14.0;
  double tick_spacing_mm = 10.0;
  double tick_thickness_mm = 0.5;
  double tick_length_mm = 7.0;    // ticks start at the strip's left edge
  double card_albedo = 0.85;
  double ink_albedo = 0.08;
};

class WallScene : public Scene {
 public:
  WallScene(double wall_distance_mm, RulerOptions ruler = {}, double wall_albedo = 0.9);
  std::optional<Hit> Intersect(const cv::Vec3d& origin, const cv::Vec3d& direction,
                               double t_min = 1e-6) const override;
  bool IsObject(const cv::Vec3d&) const override { return true; }
  std::string Name() const override { return "wall"; }
  double wall_distance_mm() const { return wall_distance_mm_; }
  const RulerOptions& ruler() const { return ruler_; }
  cv::Vec3d AlbedoAt(double x_mm, double y_mm) const;

 private:
  double wall_distance_mm_;
  RulerOptions ruler_;
  double wall_albedo_;
};

struct WallPhoto {
  RasterShot shot;                    // laser photo (with the ruler lit by ambient light) etc.
  double wall_distance_mm = 0.0;
  // Rows (distorted pixels) where tick k*spacing meets the ruler's centre column, for k in
  // [first_tick, first_tick + tick_rows_px.size()); ticks outside the image are left out.
  int first_tick = 0;
  std::vector<double> tick_rows_px;
  double ruler_column_px = 0.0;
  // True rows of each laser line at the principal point column (distorted pixels), top first,
  // and the true optical-axis row (= cy).
  std::vector<double> line_rows_at_axis_px;
};

// Renders the wall photo of `rig` (rig.raster set) with the renderer of raster_render.h.
// The ruler is lit by options.ambient; ambient_override, when set, replaces it (keep the laser
// peak plus ambient below 255 or the lines saturate).
WallPhoto RenderWallPhoto(const Rig& rig, double wall_distance_mm, const ImagingOptions& options,
                          const RulerOptions& ruler = {},
                          std::optional<double> ambient_override = std::nullopt);

}  // namespace lasersnap::sim
