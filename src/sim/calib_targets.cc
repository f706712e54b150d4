#include "lasersnap/sim/calib_targets.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"

namespace lasersnap::sim {

namespace {

// Distortion coefficients k1 k2 p1 p2 k3 (missing ones zero).
struct Distortion5 {
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;
  bool any = false;
};

Distortion5 ToDistortion5(const CameraIntrinsics& camera) {
  Distortion5 d;
  const std::vector<double>& k = camera.distortion;
  for (size_t i = 5; i < k.size(); ++i) {
    if (k[i] != 0.0) {
      ThrowUsage("the calibration-target renderer supports k1 k2 p1 p2 k3 distortion only");
    }
  }
  if (k.size() > 0) d.k1 = k[0];
  if (k.size() > 1) d.k2 = k[1];
  if (k.size() > 2) d.p1 = k[2];
  if (k.size() > 3) d.p2 = k[3];
  if (k.size() > 4) d.k3 = k[4];
  d.any = camera.HasDistortion();
  return d;
}

// Distorted normalized -> undistorted normalized, OpenCV's fixed-point iteration.
inline void UndistortNormalized(const Distortion5& k, double xd, double yd, double& x, double& y) {
  x = xd;
  y = yd;
  if (!k.any) return;
  for (int it = 0; it < 30; ++it) {
    const double r2 = x * x + y * y;
    const double radial = 1.0 + ((k.k3 * r2 + k.k2) * r2 + k.k1) * r2;
    const double dx = 2.0 * k.p1 * x * y + k.p2 * (r2 + 2.0 * x * x);
    const double dy = k.p1 * (r2 + 2.0 * y * y) + 2.0 * k.p2 * x * y;
    const double nx = (xd - dx) / radial;
    const double ny = (yd - dy) / radial;
    const double change = std::abs(nx - x) + std::abs(ny - y);
    x = nx;
    y = ny;
    if (change < 1e-14) break;
  }
}

// Bilinear lookup of a CV_8U texture at continuous texel coordinates (texel centres at
// integer + 0.5); returns false outside.
inline bool SampleTexture(const cv::Mat& tex, double tx, double ty, double& value) {
  const double fx = tx - 0.5, fy = ty - 0.5;
  if (tx < 0.0 || ty < 0.0 || tx >= tex.cols || ty >= tex.rows) return false;
  int x0 = static_cast<int>(std::floor(fx)), y0 = static_cast<int>(std::floor(fy));
  const double ax = fx - x0, ay = fy - y0;
  const int x1 = std::min(x0 + 1, tex.cols - 1), y1 = std::min(y0 + 1, tex.rows - 1);
  x0 = std::max(x0, 0);
  y0 = std::max(y0, 0);
  const uchar* r0 = tex.ptr<uchar>(y0);
  const uchar* r1 = tex.ptr<uchar>(y1);
  value = (1 - ay) * ((1 - ax) * r0[x0] + ax * r0[x1]) + ay * ((1 - ax) * r1[x0] + ax * r1[x1]);
  return true;
}

cv::Matx33d RotationAboutAxis(const cv::Vec3d& axis_unit, double angle_rad) {
  cv::Matx33d r;
  cv::Rodrigues(axis_unit * angle_rad, r);
  return r;
}

}  // namespace

std::vector<cv::Point3d> PlanarTarget::OutlineMm() const {
  const cv::Size2d s = SizeMm();
  return {{origin_mm.x, origin_mm.y, 0.0},
          {origin_mm.x + s.width, origin_mm.y, 0.0},
          {origin_mm.x + s.width, origin_mm.y + s.height, 0.0},
          {origin_mm.x, origin_mm.y + s.height, 0.0}};
}

PlanarTarget MakeCheckerboardTarget(int cols, int rows, double square_mm, double margin_squares,
                                    int texels_per_square) {
  if (cols < 2 || rows < 2 || !(square_mm > 0.0) || texels_per_square < 2 || margin_squares < 0) {
    ThrowUsage("checkerboard target needs at least 2x2 inner corners and a positive square size");
  }
  const int margin_texels = static_cast<int>(std::lround(margin_squares * texels_per_square));
  const int squares_x = cols + 1, squares_y = rows + 1;
  PlanarTarget target;
  target.texture = cv::Mat(squares_y * texels_per_square + 2 * margin_texels,
                           squares_x * texels_per_square + 2 * margin_texels, CV_8U, cv::Scalar(255));
  for (int sy = 0; sy < squares_y; ++sy) {
    for (int sx = 0; sx < squares_x; ++sx) {
      if ((sx + sy) % 2 != 0) continue;  // the top-left square is black (OpenCV convention)
      target.texture(cv::Rect(margin_texels + sx * texels_per_square,
                              margin_texels + sy * texels_per_square, texels_per_square,
                              texels_per_square))
          .setTo(0);
    }
  }
  target.mm_per_texel = square_mm / texels_per_square;
  // The first inner corner is one square in from the top-left of the squares.
  const double offset_mm = -(square_mm + margin_texels * target.mm_per_texel);
  target.origin_mm = {offset_mm, offset_mm};
  return target;
}

PlanarTarget MakeTextureTarget(const cv::Mat& board_image, double square_mm, int texels_per_square,
                               double margin_mm) {
  if (board_image.empty() || board_image.type() != CV_8U || !(square_mm > 0.0) ||
      texels_per_square < 1) {
    ThrowUsage("texture target needs a non-empty CV_8U board image and a positive square size");
  }
  PlanarTarget target;
  target.mm_per_texel = square_mm / texels_per_square;
  const int margin_texels = static_cast<int>(std::lround(margin_mm / target.mm_per_texel));
  cv::copyMakeBorder(board_image, target.texture, margin_texels, margin_texels, margin_texels,
                     margin_texels, cv::BORDER_CONSTANT, cv::Scalar(255));
  target.origin_mm = {-margin_texels * target.mm_per_texel, -margin_texels * target.mm_per_texel};
  return target;
}

cv::Mat RenderBoardPhoto(const PlanarTarget& target, const BoardPose& pose,
                         const CameraIntrinsics& camera, const BoardPhotoOptions& options) {
  const int w = camera.image_width, h = camera.image_height;
  if (w <= 0 || h <= 0) ThrowUsage("RenderBoardPhoto: camera has no image size");
  const int ss = std::max(1, options.supersample);
  const Distortion5 k = ToDistortion5(camera);
  const cv::Matx33d& r = pose.board_to_cam_rotation;
  const cv::Vec3d normal(r(0, 2), r(1, 2), r(2, 2));
  const cv::Vec3d& t = pose.board_origin_in_cam_mm;
  const double n_dot_t = normal.dot(t);
  const cv::Matx33d r_t = r.t();
  const double inv_texel = 1.0 / target.mm_per_texel;
  const double rmax2 = (w * 0.5) * (w * 0.5) + (h * 0.5) * (h * 0.5);

  cv::Mat radiance(h, w, CV_64F);
  for (int v = 0; v < h; ++v) {
    double* row = radiance.ptr<double>(v);
    for (int u = 0; u < w; ++u) {
      double sum = 0.0;
      for (int j = 0; j < ss; ++j) {
        const double vs = v - 0.5 + (j + 0.5) / ss;
        for (int i = 0; i < ss; ++i) {
          const double us = u - 0.5 + (i + 0.5) / ss;
          double x, y;
          UndistortNormalized(k, (us - camera.cx()) / camera.fx(), (vs - camera.cy()) / camera.fy(),
                              x, y);
          const cv::Vec3d ray(x, y, 1.0);
          const double denom = normal.dot(ray);
          double value = options.background_level;
          if (std::abs(denom) > 1e-12) {
            const double s = n_dot_t / denom;
            if (s > 0.0) {
              const cv::Vec3d p = r_t * (ray * s - t);
              double tex;
              if (SampleTexture(target.texture, (p[0] - target.origin_mm.x) * inv_texel,
                                (p[1] - target.origin_mm.y) * inv_texel, tex)) {
                value = options.ink_level + (options.paper_level - options.ink_level) * tex / 255.0;
              }
            }
          }
          sum += value;
        }
      }
      const double du = u - (w - 1) * 0.5, dv = v - (h - 1) * 0.5;
      row[u] = sum / (ss * ss) * (1.0 - options.vignetting * (du * du + dv * dv) / rmax2);
    }
  }
  if (options.blur_sigma_px > 0.0) {
    cv::GaussianBlur(radiance, radiance, cv::Size(0, 0), options.blur_sigma_px);
  }
  if (options.noise_sigma > 0.0) {
    cv::Mat noise(h, w, CV_64F);
    cv::RNG rng(options.seed * 7919u + 17u);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, options.noise_sigma);
    radiance += noise;
  }
  cv::Mat grey;
  radiance.convertTo(grey, CV_8U);  // rounds and saturates
  cv::Mat bgr;
  cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
  if (options.jpeg_quality > 0) {
    std::vector<uchar> buffer;
    cv::imencode(".jpg", bgr, buffer, {cv::IMWRITE_JPEG_QUALITY, options.jpeg_quality});
    bgr = cv::imdecode(buffer, cv::IMREAD_COLOR);
  }
  return bgr;
}

std::vector<BoardPose> RandomBoardPoses(const PlanarTarget& target, const CameraIntrinsics& camera,
                                        int n, unsigned seed, double min_distance_mm,
                                        double max_distance_mm, double max_tilt_deg,
                                        double max_spin_deg, double margin_px) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const std::vector<cv::Point3d> outline = target.OutlineMm();
  const cv::Size2d size = target.SizeMm();
  const cv::Vec3d centre_board(target.origin_mm.x + size.width / 2, target.origin_mm.y + size.height / 2,
                               0.0);
  const double w = camera.image_width, h = camera.image_height;
  std::vector<BoardPose> poses;
  int attempts = 0;
  while (static_cast<int>(poses.size()) < n) {
    if (++attempts > 20000 * std::max(1, n)) {
      ThrowUsage("RandomBoardPoses: no pose keeps the target inside the image; move it farther");
    }
    // Centre pixel spread over the image, distance, tilt about an in-plane axis (at least a
    // third of the maximum so the views differ), spin about the normal.
    const double cu = w * (0.1 + 0.8 * unit(rng)), cv_ = h * (0.1 + 0.8 * unit(rng));
    const double distance = min_distance_mm + (max_distance_mm - min_distance_mm) * unit(rng);
    const double axis_angle = 2.0 * CV_PI * unit(rng);
    const double tilt = (1.0 / 3.0 + 2.0 / 3.0 * unit(rng)) * max_tilt_deg * CV_PI / 180.0 *
                        (unit(rng) < 0.5 ? -1.0 : 1.0);
    const double spin = (2.0 * unit(rng) - 1.0) * max_spin_deg * CV_PI / 180.0;
    const cv::Matx33d rot = RotationAboutAxis({std::cos(axis_angle), std::sin(axis_angle), 0.0}, tilt) *
                            RotationAboutAxis({0.0, 0.0, 1.0}, spin);
    cv::Vec3d ray((cu - camera.cx()) / camera.fx(), (cv_ - camera.cy()) / camera.fy(), 1.0);
    ray /= cv::norm(ray);
    BoardPose pose;
    pose.board_to_cam_rotation = rot;
    pose.board_origin_in_cam_mm = ray * distance - rot * centre_board;
    std::vector<cv::Point3d> outline_in_cam;
    bool in_front = true;
    for (const cv::Point3d& p : outline) {
      const cv::Vec3d q = rot * cv::Vec3d(p.x, p.y, p.z) + pose.board_origin_in_cam_mm;
      if (q[2] < 10.0) in_front = false;
      outline_in_cam.emplace_back(q[0], q[1], q[2]);
    }
    if (!in_front) continue;
    const std::vector<cv::Point2d> px = ProjectToPixels(outline_in_cam, camera);
    bool inside = true;
    for (const cv::Point2d& p : px) {
      if (p.x < margin_px || p.y < margin_px || p.x > w - 1 - margin_px || p.y > h - 1 - margin_px) {
        inside = false;
      }
    }
    if (inside) poses.push_back(pose);
  }
  return poses;
}

WallScene::WallScene(double wall_distance_mm, RulerOptions ruler, double wall_albedo)
    : wall_distance_mm_(wall_distance_mm), ruler_(ruler), wall_albedo_(wall_albedo) {
  if (!(wall_distance_mm > 0.0)) ThrowUsage("WallScene: the wall distance must be positive");
}

cv::Vec3d WallScene::AlbedoAt(double x_mm, double y_mm) const {
  const RulerOptions& r = ruler_;
  if (r.enabled && x_mm >= r.x_mm && x_mm < r.x_mm + r.width_mm) {
    const double k = std::round(y_mm / r.tick_spacing_mm);
    const bool long_tick = static_cast<long>(k) % 5 == 0;
    const double length = long_tick ? r.width_mm : r.tick_length_mm;
    if (std::abs(y_mm - k * r.tick_spacing_mm) <= r.tick_thickness_mm / 2 && x_mm < r.x_mm + length) {
      return {r.ink_albedo, r.ink_albedo, r.ink_albedo};
    }
    // A slightly yellow card.
    return {r.card_albedo, r.card_albedo, r.card_albedo * 0.8};
  }
  return {wall_albedo_, wall_albedo_, wall_albedo_};
}

std::optional<Hit> WallScene::Intersect(const cv::Vec3d& origin, const cv::Vec3d& direction,
                                        double t_min) const {
  if (std::abs(direction[2]) < 1e-15) return std::nullopt;
  const double t = (wall_distance_mm_ - origin[2]) / direction[2];
  if (!(t > t_min)) return std::nullopt;
  Hit hit;
  hit.t = t;
  hit.point_in_scene_mm = origin + t * direction;
  hit.normal = cv::Vec3d(0.0, 0.0, direction[2] > 0 ? -1.0 : 1.0);
  hit.albedo_rgb = AlbedoAt(hit.point_in_scene_mm[0], hit.point_in_scene_mm[1]);
  hit.is_object = true;
  return hit;
}

WallPhoto RenderWallPhoto(const Rig& rig, double wall_distance_mm, const ImagingOptions& options,
                          const RulerOptions& ruler, std::optional<double> ambient_override) {
  if (!rig.raster) ThrowUsage("RenderWallPhoto: the rig has no raster section");
  ImagingOptions imaging = options;
  if (ambient_override) imaging.ambient = *ambient_override;
  const WallScene scene(wall_distance_mm, ruler);
  WallPhoto photo;
  photo.wall_distance_mm = wall_distance_mm;
  photo.shot = RenderRasterShot(scene, rig, imaging);
  const CameraIntrinsics& cam = photo.shot.rig.camera;
  const RasterParams& raster = *photo.shot.rig.raster;

  // Ticks along the ruler's centre column.
  if (ruler.enabled) {
    const double x_centre = ruler.x_mm + ruler.tick_length_mm / 2;
    const double y_half = wall_distance_mm * 2.0;  // generous: filter by image bounds below
    const int k_min = static_cast<int>(std::floor(-y_half / ruler.tick_spacing_mm));
    const int k_max = static_cast<int>(std::ceil(y_half / ruler.tick_spacing_mm));
    std::vector<cv::Point3d> ticks;
    for (int k = k_min; k <= k_max; ++k) ticks.emplace_back(x_centre, k * ruler.tick_spacing_mm, wall_distance_mm);
    const std::vector<cv::Point2d> px = ProjectToPixels(ticks, cam);
    photo.first_tick = k_min;
    bool started = false;
    for (int k = k_min; k <= k_max; ++k) {
      const cv::Point2d& p = px[static_cast<size_t>(k - k_min)];
      const bool inside = p.y >= 0.0 && p.y <= cam.image_height - 1.0;
      if (!inside) {
        if (!started) photo.first_tick = k + 1;
        continue;
      }
      started = true;
      photo.tick_rows_px.push_back(p.y);
    }
    photo.ruler_column_px = px.empty() ? 0.0 : px.front().x;
  }
  std::vector<cv::Point3d> on_axis;
  for (double theta_deg : raster.elevation_angles_deg) {
    const double y = raster.baseline_d_mm -
                     std::tan(theta_deg * CV_PI / 180.0) * (wall_distance_mm + raster.offset_a_mm);
    on_axis.emplace_back(0.0, y, wall_distance_mm);
  }
  for (const cv::Point2d& p : ProjectToPixels(on_axis, cam)) photo.line_rows_at_axis_px.push_back(p.y);
  return photo;
}

}  // namespace lasersnap::sim
