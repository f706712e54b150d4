#include "lasersnap/sim/turntable_render.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "lasersnap/core/raster_geometry.h"

namespace lasersnap::sim {

namespace {

constexpr double kDegToRad = CV_PI / 180.0;

cv::Matx33d RotZ(double angle_rad) {
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  return cv::Matx33d(c, -s, 0, s, c, 0, 0, 0, 1);
}

cv::Vec3d Normalized(const cv::Vec3d& v) { return v / cv::norm(v); }

// Entry hit of a ray (unit direction) with a capsule (convex), iq's closed form: the infinite
// cylinder first, then the sphere at either end.
std::optional<std::pair<double, cv::Vec3d>> IntersectCapsule(const Capsule& cap, const cv::Vec3d& ro,
                                                             const cv::Vec3d& rd, double t_min) {
  const cv::Vec3d ba = cap.b_mm - cap.a_mm, oa = ro - cap.a_mm;
  const double baba = ba.dot(ba), bard = ba.dot(rd), baoa = ba.dot(oa), rdoa = rd.dot(oa),
               oaoa = oa.dot(oa);
  const double a = baba - bard * bard;
  const double b = baba * rdoa - baoa * bard;
  const double c = baba * oaoa - baoa * baoa - cap.radius_mm * cap.radius_mm * baba;
  const double h = b * b - a * c;
  if (a > 1e-12) {
    if (h < 0.0) return std::nullopt;
    const double t = (-b - std::sqrt(h)) / a;
    const double y = baoa + t * bard;
    if (y > 0.0 && y < baba) {
      if (t <= t_min) return std::nullopt;
      const cv::Vec3d p = ro + rd * t;
      return std::make_pair(t, Normalized(p - (cap.a_mm + ba * (y / baba))));
    }
  }
  double best = -1;
  cv::Vec3d centre;
  for (int end = 0; end < 2; ++end) {
    const cv::Vec3d sc = end == 0 ? cap.a_mm : cap.b_mm;
    const cv::Vec3d oc = ro - sc;
    const double bb = rd.dot(oc), cc = oc.dot(oc) - cap.radius_mm * cap.radius_mm;
    const double hh = bb * bb - cc;
    if (hh <= 0.0) continue;
    const double t = -bb - std::sqrt(hh);
    if (t <= t_min) continue;
    const double proj = (ro + rd * t - cap.a_mm).dot(ba);
    if (end == 0 ? proj > 0.0 : proj < baba) continue;
    if (best < 0 || t < best) {
      best = t;
      centre = sc;
    }
  }
  if (best < 0) return std::nullopt;
  return std::make_pair(best, Normalized(ro + rd * best - centre));
}

}  // namespace

double Capsule::SignedDistanceMm(const cv::Vec3d& p) const {
  const cv::Vec3d ba = b_mm - a_mm;
  const double s = std::clamp((p - a_mm).dot(ba) / ba.dot(ba), 0.0, 1.0);
  return cv::norm(p - (a_mm + ba * s)) - radius_mm;
}

cv::Vec3d VirtualTurntable::PlatformToCam(const cv::Vec3d& p) const {
  return cam_from_platform * (p - camera_in_platform_mm);
}

cv::Vec3d VirtualTurntable::CamToPlatform(const cv::Vec3d& p) const {
  return cam_from_platform.t() * p + camera_in_platform_mm;
}

double VirtualTurntable::SignedDistanceToObjectMm(const cv::Vec3d& point_in_object_mm) const {
  return options.object.SignedDistanceMm(CamToPlatform(point_in_object_mm));
}

VirtualTurntable MakeVirtualTurntable(const VirtualTurntableOptions& o) {
  VirtualTurntable tt;
  tt.options = o;
  const double scale = o.image_size.width / 640.0;
  const double f = o.focal_px * scale;
  tt.rig.camera.image_width = o.image_size.width;
  tt.rig.camera.image_height = o.image_size.height;
  tt.rig.camera.camera_matrix =
      cv::Matx33d(f, 0, (o.image_size.width - 1) / 2.0 + 3.2 * scale, 0, f,
                  (o.image_size.height - 1) / 2.0 - 2.1 * scale, 0, 0, 1);
  tt.rig.camera.distortion = o.distortion;
  // Camera in front (-y) and above the table, looking at the object.
  tt.camera_in_platform_mm = cv::Vec3d(0, -o.camera_distance_mm, o.camera_height_mm);
  const cv::Vec3d target(0, 0, o.look_at_height_mm);
  const cv::Vec3d z_c = Normalized(target - tt.camera_in_platform_mm);
  const cv::Vec3d x_c = Normalized(z_c.cross(cv::Vec3d(0, 0, 1)));
  const cv::Vec3d y_c = z_c.cross(x_c);
  tt.cam_from_platform = cv::Matx33d(x_c[0], x_c[1], x_c[2], y_c[0], y_c[1], y_c[2], z_c[0],
                                     z_c[1], z_c[2]);
  // Lasers: fan apex beside the camera; each sheet passes near the axis (a few mm off, slightly
  // tilted, as real mounts are).
  for (int i = 0; i < o.num_lasers; ++i) {
    const double side = (i == 0) ? 1.0 : -1.0;
    const cv::Vec3d source = tt.camera_in_platform_mm + x_c * (side * o.laser_baseline_mm) +
                             cv::Vec3d(0, 0, 6.0 * side);
    const cv::Vec3d p0(2.0 * side + 1.0, 0.5, 0.0), p1(2.0 * side + 1.0 + 0.6 * side, 0.5 - 0.4, 100.0);
    const cv::Vec3d n_p = Normalized((p0 - source).cross(p1 - source));
    const cv::Vec3d n_c = tt.cam_from_platform * n_p;
    const cv::Vec3d src_c = tt.PlatformToCam(source);
    tt.rig.laser_planes.push_back(LaserPlane{n_c, -n_c.dot(src_c)});
    tt.laser_source_in_cam_mm.push_back(src_c);
  }
  TurntableParams t;
  t.axis_point_in_cam_mm = tt.PlatformToCam(cv::Vec3d(0, 0, 0));
  t.axis_direction_in_cam = tt.cam_from_platform * cv::Vec3d(0, 0, 1);
  t.step_deg = 360.0 / o.num_frames;
  tt.rig.turntable = t;
  std::vector<cv::Point2d> corners;
  corners.reserve(static_cast<size_t>(o.image_size.width + 1) * (o.image_size.height + 1));
  for (int v = 0; v <= o.image_size.height; ++v) {
    for (int u = 0; u <= o.image_size.width; ++u) corners.emplace_back(u - 0.5, v - 0.5);
  }
  tt.corner_rays = std::make_shared<const std::vector<cv::Point2d>>(UndistortToNormalized(corners, tt.rig.camera));
  return tt;
}

TurntableScene::TurntableScene(const VirtualTurntable& tt, double table_angle_deg, bool with_object,
                               std::optional<StandingBoard> board)
    : tt_(tt), with_object_(with_object), board_(board) {
  // X_platform(at angle) = Rz(-theta) * (R^T X_cam + C): the object turned by +theta.
  const cv::Matx33d rz_inv = RotZ(-table_angle_deg * kDegToRad);
  platform_from_cam_ = rz_inv * tt.cam_from_platform.t();
  platform_from_cam_t_ = rz_inv * tt.camera_in_platform_mm;
}

std::optional<Hit> TurntableScene::Intersect(const cv::Vec3d& origin_cam, const cv::Vec3d& dir_cam,
                                             double t_min) const {
  const double len = cv::norm(dir_cam);
  const cv::Vec3d ro = platform_from_cam_ * origin_cam + platform_from_cam_t_;
  const cv::Vec3d rd = platform_from_cam_ * (dir_cam / len);
  double best_t = -1;
  cv::Vec3d best_n, albedo;
  bool is_object = false;
  const double tmin = t_min * len;
  if (with_object_) {
    if (auto h = IntersectCapsule(tt_.options.object, ro, rd, tmin)) {
      const cv::Vec3d p = ro + rd * h->first;
      if (p[2] > 0.0) {
        best_t = h->first;
        best_n = h->second;
        albedo = cv::Vec3d(0.82, 0.78, 0.72);
        is_object = true;
      }
    }
  }
  // The table disk z = 0.
  if (std::abs(rd[2]) > 1e-12) {
    const double t = -ro[2] / rd[2];
    const cv::Vec3d p = ro + rd * t;
    if (t > tmin && (best_t < 0 || t < best_t) && p[0] * p[0] + p[1] * p[1] < std::pow(tt_.options.table_radius_mm, 2)) {
      best_t = t;
      best_n = cv::Vec3d(0, 0, ro[2] >= 0 ? 1 : -1);
      albedo = cv::Vec3d(0.45, 0.45, 0.45);
      is_object = false;
    }
  }
  if (board_) {
    const StandingBoard& b = *board_;
    if (std::abs(rd[1]) > 1e-12) {
      const double t = (b.plane_y_mm - ro[1]) / rd[1];
      const cv::Vec3d p = ro + rd * t;
      const double x0 = b.centre_x_mm - (b.inner_cols + 1) * 0.5 * b.square_mm;
      const double x1 = b.centre_x_mm + (b.inner_cols + 1) * 0.5 * b.square_mm;
      const double z0 = b.origin_height_mm - b.square_mm;
      const double z1 = b.origin_height_mm + b.inner_rows * b.square_mm;
      if (t > tmin && (best_t < 0 || t < best_t) && p[0] > x0 - b.margin_mm && p[0] < x1 + b.margin_mm &&
          p[2] > 0.0 && p[2] < z1 + b.margin_mm) {
        best_t = t;
        best_n = cv::Vec3d(0, ro[1] < b.plane_y_mm ? -1 : 1, 0);
        double a = 0.88;
        if (p[0] > x0 && p[0] < x1 && p[2] > z0 && p[2] < z1) {
          const int i = static_cast<int>(std::floor((p[0] - x0) / b.square_mm));
          const int j = static_cast<int>(std::floor((p[2] - z0) / b.square_mm));
          if ((i + j) % 2 == 0) a = 0.06;
        }
        albedo = cv::Vec3d(a, a, a);
        is_object = false;
      }
    }
  }
  if (best_t < 0) return std::nullopt;
  Hit hit;
  hit.t = best_t / len;
  hit.point_in_scene_mm = origin_cam + dir_cam * hit.t;
  cv::Vec3d n_cam = platform_from_cam_.t() * best_n;
  if (n_cam.dot(dir_cam) > 0) n_cam = -n_cam;
  hit.normal = n_cam;
  hit.albedo_rgb = albedo;
  hit.is_object = is_object;
  return hit;
}

bool TurntableScene::IsObject(const cv::Vec3d& p_cam) const {
  if (!with_object_) return false;
  const cv::Vec3d p = platform_from_cam_ * p_cam + platform_from_cam_t_;
  return p[2] > 0.0 && std::abs(tt_.options.object.SignedDistanceMm(p)) < 1e-3;
}

TurntableImaging RealisticTurntableImaging() { return TurntableImaging{}; }

TurntableImaging CleanTurntableImaging() {
  TurntableImaging im;
  im.blur_sigma_px = 0.0;
  im.noise_sigma = 0.0;
  im.jpeg_quality = 0;
  return im;
}

namespace {

// Radiance of one ray (BGR, 0-255 before noise).
cv::Vec3d Shade(const Scene& scene, const VirtualTurntable& tt, const cv::Vec3d& dir, int laser,
                const TurntableImaging& im, double* laser_distance_mm) {
  *laser_distance_mm = 1e9;
  const auto hit = scene.Intersect(cv::Vec3d(0, 0, 0), dir, 1e-6);
  if (!hit) return {0, 0, 0};
  const cv::Vec3d& a = hit->albedo_rgb;  // r, g, b
  cv::Vec3d rgb;
  if (laser < 0) {
    // Head light from the camera plus a little ambient.
    const double cosv = std::abs(hit->normal.dot(Normalized(dir)));
    rgb = a * (im.light * (0.25 + 0.75 * cosv));
    return {rgb[2], rgb[1], rgb[0]};
  }
  rgb = a * im.ambient;
  const LaserPlane& plane = tt.rig.laser_planes[laser];
  const double d = plane.SignedDistanceMm(hit->point_in_scene_mm);
  *laser_distance_mm = std::abs(d);
  if (std::abs(d) < 5.0 * im.laser_sigma_mm) {
    const cv::Vec3d src = tt.laser_source_in_cam_mm[laser];
    const cv::Vec3d to_src = src - hit->point_in_scene_mm;
    const double cosl = hit->normal.dot(Normalized(to_src));
    if (cosl > 0.0) {
      const auto blocker = scene.Intersect(hit->point_in_scene_mm, to_src, 1e-4);
      if (!blocker || blocker->t >= 1.0) {
        // Sheet irradiance falls with the sheet width across the surface: sigma / cos.
        const double e = std::exp(-d * d / (2 * im.laser_sigma_mm * im.laser_sigma_mm));
        rgb[0] += im.laser_peak * a[0] * e * (0.35 + 0.65 * cosl);
        rgb[1] += 0.08 * im.laser_peak * a[1] * e;
        rgb[2] += 0.05 * im.laser_peak * a[2] * e;
      }
    }
  }
  return {rgb[2], rgb[1], rgb[0]};
}

}  // namespace

cv::Mat RenderTurntableImage(const VirtualTurntable& tt, const Scene& scene, int laser,
                             const TurntableImaging& im, unsigned seed) {
  const CameraIntrinsics& cam = tt.rig.camera;
  const int w = cam.image_width, h = cam.image_height;
  // Normalized, undistorted coordinates of every pixel corner (u - 0.5, v - 0.5); sub-samples
  // interpolate bilinearly between them.
  const std::vector<cv::Point2d>& norm = *tt.corner_rays;
  auto ray = [&](double u, double v) {
    const double x = std::clamp(u + 0.5, 0.0, w - 1e-9), y = std::clamp(v + 0.5, 0.0, h - 1e-9);
    const int iu = static_cast<int>(x), iv = static_cast<int>(y);
    const double fu = x - iu, fv = y - iv;
    const auto& p00 = norm[static_cast<size_t>(iv) * (w + 1) + iu];
    const auto& p10 = norm[static_cast<size_t>(iv) * (w + 1) + iu + 1];
    const auto& p01 = norm[static_cast<size_t>(iv + 1) * (w + 1) + iu];
    const auto& p11 = norm[static_cast<size_t>(iv + 1) * (w + 1) + iu + 1];
    const double nx = (1 - fv) * ((1 - fu) * p00.x + fu * p10.x) + fv * ((1 - fu) * p01.x + fu * p11.x);
    const double ny = (1 - fv) * ((1 - fu) * p00.y + fu * p10.y) + fv * ((1 - fu) * p01.y + fu * p11.y);
    return cv::Vec3d(nx, ny, 1.0);
  };
  cv::Mat img(h, w, CV_32FC3);
  const int ss = std::max(1, std::abs(im.supersample));
  // Boards need anti-aliased edges everywhere; scan frames only near the laser sheet.
  cv::parallel_for_(cv::Range(0, h), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      for (int u = 0; u < w; ++u) {
        double dist = 0;
        cv::Vec3d c = Shade(scene, tt, ray(u, v), laser, im, &dist);
        const bool near_laser = laser >= 0 && dist < 3.0;
        const bool need_super = ss > 1 && (near_laser || laser < 0 || im.supersample < 0);
        if (need_super) {
          c = cv::Vec3d(0, 0, 0);
          for (int j = 0; j < ss; ++j) {
            for (int i = 0; i < ss; ++i) {
              double dd;
              c += Shade(scene, tt, ray(u - 0.5 + (i + 0.5) / ss, v - 0.5 + (j + 0.5) / ss), laser, im, &dd);
            }
          }
          c /= static_cast<double>(ss * ss);
        }
        img.at<cv::Vec3f>(v, u) = cv::Vec3f(c);
      }
    }
  });
  if (im.blur_sigma_px > 0) cv::GaussianBlur(img, img, cv::Size(0, 0), im.blur_sigma_px);
  if (im.noise_sigma > 0) {
    cv::Mat noise(img.size(), CV_32FC3);
    cv::RNG rng(seed);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, im.noise_sigma);
    img += noise;
  }
  cv::Mat out;
  img.convertTo(out, CV_8UC3);
  if (im.jpeg_quality > 0) {
    std::vector<uchar> buf;
    cv::imencode(".jpg", out, buf, {cv::IMWRITE_JPEG_QUALITY, im.jpeg_quality});
    out = cv::imdecode(buf, cv::IMREAD_COLOR);
  }
  return out;
}

cv::Mat RenderTurntableFrame(const VirtualTurntable& tt, int frame, int laser,
                             const TurntableImaging& imaging) {
  const TurntableScene scene(tt, frame * tt.rig.turntable->step_deg, true);
  TurntableImaging im = imaging;
  if (laser < 0) im.supersample = 1;  // colour frames need no anti-aliasing
  return RenderTurntableImage(tt, scene, laser, im, imaging.seed * 7919u + static_cast<unsigned>(frame) * 31u +
                                                        static_cast<unsigned>(laser + 1));
}

std::vector<BoardShot> RenderBoardShots(const VirtualTurntable& tt, const StandingBoard& board,
                                        const std::vector<double>& angles_deg,
                                        const TurntableImaging& imaging) {
  std::vector<BoardShot> shots;
  for (size_t k = 0; k < angles_deg.size(); ++k) {
    BoardShot shot;
    shot.table_angle_deg = angles_deg[k];
    const TurntableScene scene(tt, angles_deg[k], false, board);
    shot.board_bgr = RenderTurntableImage(tt, scene, -1, imaging, imaging.seed + 1000u * static_cast<unsigned>(k));
    for (int l = 0; l < static_cast<int>(tt.rig.laser_planes.size()); ++l) {
      TurntableImaging im = imaging;
      im.supersample = -std::abs(imaging.supersample);  // anti-alias everywhere
      im.ambient = 35.0;  // room light dimmed, board still visible
      shot.laser_bgr.push_back(RenderTurntableImage(tt, scene, l, im, imaging.seed + 1000u * static_cast<unsigned>(k) + 1u + static_cast<unsigned>(l)));
    }
    shots.push_back(std::move(shot));
  }
  return shots;
}

}  // namespace lasersnap::sim
