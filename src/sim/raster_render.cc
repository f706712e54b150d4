// The virtual raster camera (issue 2, part 4): supersampled ray casting of an analytic scene
// lit by the N laser sheets of the raster generator (SPEC section 2), plus the texture photo
// and per-pixel ground truth. See raster_render.h for the image formation model.
#include "lasersnap/sim/raster_render.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"
#include "lasersnap/io/atomic_file.h"
#include "lasersnap/io/rig_file.h"

namespace lasersnap::sim {
namespace fs = std::filesystem;

void ImagingOptions::Check() const {
  auto bad = [](const std::string& field, const std::string& why) {
    ThrowUsage("imaging option " + field + " " + why);
  };
  if (!(laser_sigma_mm > 0.0) || !std::isfinite(laser_sigma_mm)) bad("laser_sigma_mm", "must be > 0");
  if (!(laser_peak >= 0.0) || !std::isfinite(laser_peak)) bad("laser_peak", "must be >= 0");
  if (!(ambient >= 0.0) || !std::isfinite(ambient)) bad("ambient", "must be >= 0");
  if (!(texture_light >= 0.0) || !std::isfinite(texture_light)) bad("texture_light", "must be >= 0");
  if (!(speckle_contrast >= 0.0) || speckle_contrast > 3.0) bad("speckle_contrast", "must be in [0, 3]");
  if (!(speckle_grain_px > 0.0) || speckle_grain_px > 50.0) bad("speckle_grain_px", "must be in (0, 50]");
  if (!(blur_sigma_px >= 0.0) || blur_sigma_px > 50.0) bad("blur_sigma_px", "must be in [0, 50]");
  if (!(noise_sigma >= 0.0) || noise_sigma > 255.0) bad("noise_sigma", "must be in [0, 255]");
  if (jpeg_quality < 0 || jpeg_quality > 100) bad("jpeg_quality", "must be 0 (none) or 1-100");
  if (supersample < 1 || supersample > 8) bad("supersample", "must be 1-8");
  if (!distortion.empty() && distortion.size() != 4 && distortion.size() != 5 &&
      distortion.size() != 8) {
    bad("distortion", "needs 4, 5 or 8 coefficients (k1 k2 p1 p2 [k3 [k4 k5 k6]])");
  }
  for (double k : distortion) {
    if (!std::isfinite(k)) bad("distortion", "holds a non-finite coefficient");
  }
  if (!(laser_leak_green >= 0.0 && laser_leak_green <= 1.0)) bad("laser_leak_green", "must be in [0, 1]");
  if (!(laser_leak_blue >= 0.0 && laser_leak_blue <= 1.0)) bad("laser_leak_blue", "must be in [0, 1]");
}

ImagingOptions CleanImaging() {
  ImagingOptions o;
  o.ambient = 15.0;
  o.supersample = 4;
  return o;
}

ImagingOptions RealisticImaging() {
  ImagingOptions o;
  o.ambient = 30.0;
  o.speckle_contrast = 0.3;
  o.speckle_grain_px = 1.5;
  o.blur_sigma_px = 0.8;
  o.noise_sigma = 2.0;
  o.jpeg_quality = 88;
  o.supersample = 3;
  return o;
}

ImagingOptions HarshImaging() {
  ImagingOptions o;
  o.ambient = 35.0;
  o.laser_peak = 90.0;
  o.speckle_contrast = 0.5;
  o.speckle_grain_px = 1.5;
  o.blur_sigma_px = 1.0;
  o.noise_sigma = 4.0;
  o.jpeg_quality = 80;
  o.supersample = 3;
  return o;
}

ImagingOptions ImagingPreset(const std::string& name) {
  if (name == "clean") return CleanImaging();
  if (name == "realistic") return RealisticImaging();
  if (name == "harsh") return HarshImaging();
  ThrowUsage("unknown imaging preset '" + name + "' (option --imaging): use clean, realistic or harsh");
}

// ---------------------------------------------------------------------------------------------

namespace {

// Forward OpenCV distortion of normalized coordinates (4, 5 or 8 coefficients).
cv::Point2d Distort(const cv::Point2d& p, const std::vector<double>& k) {
  auto at = [&](size_t i) { return i < k.size() ? k[i] : 0.0; };
  const double x = p.x, y = p.y, r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
  const double radial = (1.0 + at(0) * r2 + at(1) * r4 + at(4) * r6) /
                        (1.0 + at(5) * r2 + at(6) * r4 + at(7) * r6);
  const double p1 = at(2), p2 = at(3);
  return {x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
          y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y};
}

}  // namespace

std::vector<cv::Point2d> UndistortPixelsExact(const std::vector<cv::Point2d>& pixels,
                                              const CameraIntrinsics& camera) {
  std::vector<cv::Point2d> out(pixels.size());
  const double fx = camera.fx(), fy = camera.fy(), cx = camera.cx(), cy = camera.cy();
  const double skew = camera.camera_matrix(0, 1);
  // Distorted normalized coordinates of each pixel (inverse of K, with skew).
  auto to_normalized = [&](const cv::Point2d& px) {
    const double yd = (px.y - cy) / fy;
    return cv::Point2d((px.x - cx - skew * yd) / fx, yd);
  };
  if (!camera.HasDistortion()) {
    for (size_t i = 0; i < pixels.size(); ++i) out[i] = to_normalized(pixels[i]);
    return out;
  }
  if (pixels.empty()) return out;
  cv::undistortPoints(pixels, out, cv::Mat(camera.camera_matrix), camera.DistortionMat(),
                      cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-12));
  const std::vector<double>& k = camera.distortion;
  const double tol = 1e-10 / std::max(fx, fy);  // 1e-10 px in normalized units
  for (size_t i = 0; i < pixels.size(); ++i) {
    const cv::Point2d target = to_normalized(pixels[i]);
    cv::Point2d p = out[i];
    for (int it = 0; it < 8; ++it) {
      const cv::Point2d r = Distort(p, k) - target;
      if (std::abs(r.x) < tol && std::abs(r.y) < tol) break;
      const double h = 1e-7;
      const cv::Point2d jx = (Distort({p.x + h, p.y}, k) - Distort({p.x - h, p.y}, k)) / (2 * h);
      const cv::Point2d jy = (Distort({p.x, p.y + h}, k) - Distort({p.x, p.y - h}, k)) / (2 * h);
      const double det = jx.x * jy.y - jy.x * jx.y;
      if (std::abs(det) < 1e-12) break;
      p.x -= (jy.y * r.x - jy.x * r.y) / det;
      p.y -= (-jx.y * r.x + jx.x * r.y) / det;
    }
    out[i] = p;
  }
  return out;
}

cv::Mat MakeSpeckleField(cv::Size size, double contrast, double grain_px, unsigned seed) {
  cv::Mat field(size, CV_32F, cv::Scalar(1.0f));
  if (contrast <= 0.0 || size.area() == 0) return field;
  // Pad so the low-pass is not shaped by the border.
  const int pad = static_cast<int>(std::ceil(4.0 * grain_px)) + 1;
  cv::Mat white(size.height + 2 * pad, size.width + 2 * pad, CV_32F);
  cv::RNG rng(0x5eec1e00ULL ^ (static_cast<uint64_t>(seed) * 0x9E3779B97F4A7C15ULL));
  rng.fill(white, cv::RNG::NORMAL, 0.0, 1.0);
  cv::Mat low;
  cv::GaussianBlur(white, low, cv::Size(0, 0), grain_px, grain_px, cv::BORDER_REFLECT);
  cv::Mat crop = low(cv::Rect(pad, pad, size.width, size.height));
  cv::Scalar mean, stddev;
  cv::meanStdDev(crop, mean, stddev);
  // Log-normal with mean 1 and std `contrast`: exp(s n - s^2 / 2), s^2 = ln(1 + c^2).
  const double s = std::sqrt(std::log1p(contrast * contrast));
  cv::Mat n = (crop - mean[0]) / std::max(stddev[0], 1e-12);
  cv::Mat arg = n * s - 0.5 * s * s;
  cv::exp(arg, field);
  return field;
}

namespace {

struct PlaneSet {
  std::vector<double> theta_rad;  // decreasing
  std::vector<LaserPlane> planes;
  cv::Vec3d source_mm;
  double d = 0.0, a = 0.0;
};

struct LaserSample {
  double gauss_sum = 0.0;  // sum_i exp(-dist_i^2 / (2 sigma^2)), before visibility
  int nearest = -1;        // plane with the smallest distance
  double nearest_dist = std::numeric_limits<double>::infinity();
};

// Planes within 6 sigma of P (found by elevation angle: dist_i = r sin|phi - theta_i| with r
// the distance of P to the source line), their Gaussian sum and the nearest one.
LaserSample SampleSheets(const cv::Vec3d& p, const PlaneSet& ps, double sigma) {
  LaserSample s;
  const double dy = ps.d - p[1], dz = p[2] + ps.a;
  if (!(dz > 0.0)) return s;  // behind the generator: the sheets fan out forward only
  const double r = std::sqrt(dy * dy + dz * dz);
  const double phi = std::atan2(dy, dz);
  const double x = 6.0 * sigma / std::max(r, 1e-9);
  const double window = x < 0.1 ? x * 1.002 : std::asin(std::min(1.0, x));  // asin(x) <= 1.002 x
  // theta is decreasing: first index with theta <= phi + window.
  const auto& th = ps.theta_rad;
  auto it = std::lower_bound(th.begin(), th.end(), phi + window,
                             [](double a, double b) { return a > b; });
  const double inv2s2 = 1.0 / (2.0 * sigma * sigma);
  for (size_t i = static_cast<size_t>(it - th.begin()); i < th.size() && th[i] >= phi - window; ++i) {
    const double dist = std::abs(ps.planes[i].SignedDistanceMm(p));
    s.gauss_sum += std::exp(-dist * dist * inv2s2);
    if (dist < s.nearest_dist) s.nearest_dist = dist, s.nearest = static_cast<int>(i);
  }
  return s;
}

// Cosine of the incidence angle at P (normal facing the camera) and the shadow test.
double LaserCosine(const Scene& scene, const Hit& hit, const cv::Vec3d& source, bool* shadowed) {
  const cv::Vec3d to_source = source - hit.point_in_scene_mm;
  const double len = cv::norm(to_source);
  const double cosine = hit.normal.dot(to_source) / len;
  *shadowed = false;
  if (cosine <= 0.0) return 0.0;
  // Segment P -> S: any hit with t in (eps, 1) blocks the light.
  const auto blocker = scene.Intersect(hit.point_in_scene_mm, to_source, 1e-7);
  if (blocker && blocker->t < 1.0 - 1e-9) {
    *shadowed = true;
    return 0.0;
  }
  return cosine;
}

constexpr double kTextureFill = 0.35;  // soft white light: fill + key from above the camera
const cv::Vec3d kTextureLightMm(0.0, -350.0, -150.0);

void EncodeJpeg(const cv::Mat& bgr, int quality, cv::Mat* decoded, std::vector<uchar>* bytes) {
  if (!cv::imencode(".jpg", bgr, *bytes, {cv::IMWRITE_JPEG_QUALITY, quality})) {
    throw Error(ExitCode::kOther, "JPEG encoding failed in the simulator");
  }
  *decoded = cv::imdecode(*bytes, cv::IMREAD_COLOR);
}

}  // namespace

RasterShot RenderRasterShot(const Scene& scene, const Rig& rig_in, const ImagingOptions& options,
                            ProgressSink* progress) {
  const auto start = std::chrono::steady_clock::now();
  options.Check();
  if (!rig_in.raster) ThrowUsage("the rig has no raster section: the virtual rig needs one");
  RasterShot shot;
  shot.rig = rig_in;
  if (!options.distortion.empty()) shot.rig.camera.distortion = options.distortion;
  ValidateRig(shot.rig, "simulator rig");
  const Rig& rig = shot.rig;
  const CameraIntrinsics& cam = rig.camera;
  const int W = cam.image_width, H = cam.image_height, n = options.supersample;

  PlaneSet ps;
  ps.d = rig.raster->baseline_d_mm;
  ps.a = rig.raster->offset_a_mm;
  ps.source_mm = cv::Vec3d(0.0, ps.d, -ps.a);
  for (double deg : rig.raster->elevation_angles_deg) {
    const double th = deg * CV_PI / 180.0;
    ps.theta_rad.push_back(th);
    ps.planes.push_back(RasterPlane(th, ps.d, ps.a));
  }
  const double sigma = options.laser_sigma_mm;
  const double gt_dist = 2.0 * sigma;

  cv::Mat laser_f(H, W, CV_32F), ambient_f(H, W, CV_32FC3), texture_f(H, W, CV_32FC3);
  shot.depth_mm.create(H, W, CV_32F);
  shot.object_mask.create(H, W, CV_8U);
  shot.line_id.create(H, W, CV_16S);
  shot.shadow_mask.create(H, W, CV_8U);
  const bool distorted = cam.HasDistortion();

  std::atomic<int> rows_done{0};
  std::atomic<bool> cancelled{false};
  ReportProgress(progress, 0.0, "render");
  cv::parallel_for_(cv::Range(0, H), [&](const cv::Range& rows) {
    std::vector<cv::Point2d> px, dirs;
    for (int v = rows.start; v < rows.end; ++v) {
      if (cancelled.load()) return;
      if (progress != nullptr) {
        const int done = rows_done.fetch_add(1);
        if (progress->IsCancelRequested()) {
          cancelled = true;
          return;
        }
        if (done % 24 == 0) progress->Update(0.9 * done / H, "render");
      }
      // Sample positions of this row: n*n per pixel, then the W pixel centres.
      px.clear();
      for (int u = 0; u < W; ++u) {
        for (int j = 0; j < n; ++j) {
          for (int i = 0; i < n; ++i) {
            px.emplace_back(u + (i + 0.5) / n - 0.5, v + (j + 0.5) / n - 0.5);
          }
        }
      }
      for (int u = 0; u < W; ++u) px.emplace_back(u, v);
      if (distorted) {
        dirs = UndistortPixelsExact(px, cam);
      } else {
        dirs.resize(px.size());
        for (size_t k = 0; k < px.size(); ++k) {
          dirs[k] = {(px[k].x - cam.cx() - cam.camera_matrix(0, 1) * (px[k].y - cam.cy()) / cam.fy()) / cam.fx(),
                     (px[k].y - cam.cy()) / cam.fy()};
        }
      }
      float* laser_row = laser_f.ptr<float>(v);
      cv::Vec3f* amb_row = ambient_f.ptr<cv::Vec3f>(v);
      cv::Vec3f* tex_row = texture_f.ptr<cv::Vec3f>(v);
      const double inv = 1.0 / (n * n);
      for (int u = 0; u < W; ++u) {
        double laser = 0.0;
        cv::Vec3d amb(0, 0, 0), tex(0, 0, 0);  // r, g, b
        for (int k = 0; k < n * n; ++k) {
          const cv::Point2d& q = dirs[static_cast<size_t>(u) * n * n + k];
          const cv::Vec3d dir(q.x, q.y, 1.0);
          const auto hit = scene.Intersect(cv::Vec3d(0, 0, 0), dir, 1e-6);
          if (!hit) continue;
          amb += hit->albedo_rgb;
          const cv::Vec3d to_light = kTextureLightMm - hit->point_in_scene_mm;
          const double shade =
              kTextureFill + (1.0 - kTextureFill) * std::max(0.0, hit->normal.dot(to_light) / cv::norm(to_light));
          tex += hit->albedo_rgb * shade;
          const LaserSample ls = SampleSheets(hit->point_in_scene_mm, ps, sigma);
          if (ls.gauss_sum < 1e-9) continue;
          bool shadowed = false;
          const double cosine = LaserCosine(scene, *hit, ps.source_mm, &shadowed);
          laser += ls.gauss_sum * cosine * hit->albedo_rgb[0];
        }
        laser_row[u] = static_cast<float>(options.laser_peak * laser * inv);
        amb_row[u] = cv::Vec3f(static_cast<float>(amb[2] * inv), static_cast<float>(amb[1] * inv),
                               static_cast<float>(amb[0] * inv)) * static_cast<float>(options.ambient);
        tex_row[u] = cv::Vec3f(static_cast<float>(tex[2] * inv), static_cast<float>(tex[1] * inv),
                               static_cast<float>(tex[0] * inv)) * static_cast<float>(options.texture_light);
        // Ground truth at the pixel centre.
        const cv::Point2d& qc = dirs[static_cast<size_t>(W) * n * n + u];
        const auto hit = scene.Intersect(cv::Vec3d(0, 0, 0), cv::Vec3d(qc.x, qc.y, 1.0), 1e-6);
        float depth = std::numeric_limits<float>::quiet_NaN();
        uchar object = 0, shadow = 0;
        short id = -1;
        if (hit) {
          depth = static_cast<float>(hit->point_in_scene_mm[2]);
          object = hit->is_object ? 255 : 0;
          const LaserSample ls = SampleSheets(hit->point_in_scene_mm, ps, sigma);
          if (ls.nearest >= 0 && ls.nearest_dist <= gt_dist) {
            bool shadowed = false;
            const double cosine = LaserCosine(scene, *hit, ps.source_mm, &shadowed);
            if (cosine > 0.0) id = static_cast<short>(ls.nearest);
            if (shadowed) shadow = 255;
          }
        }
        shot.depth_mm.at<float>(v, u) = depth;
        shot.object_mask.at<uchar>(v, u) = object;
        shot.line_id.at<short>(v, u) = id;
        shot.shadow_mask.at<uchar>(v, u) = shadow;
      }
    }
  });

  if (cancelled.load()) throw Cancelled();
  ReportProgress(progress, 0.9, "speckle, blur, noise, JPEG");
  // Speckle on the laser light only, then the photo: ambient everywhere + laser (mostly red).
  if (options.speckle_contrast > 0.0) {
    laser_f = laser_f.mul(MakeSpeckleField(laser_f.size(), options.speckle_contrast,
                                           options.speckle_grain_px, options.seed));
  }
  cv::Mat laser_bgr_f;
  {
    cv::Mat laser3;
    cv::merge(std::vector<cv::Mat>{laser_f * options.laser_leak_blue,
                                   laser_f * options.laser_leak_green, laser_f},
              laser3);
    laser_bgr_f = ambient_f + laser3;
  }
  cv::Mat texture_bgr_f = texture_f;
  if (options.blur_sigma_px > 0.0) {
    cv::GaussianBlur(laser_bgr_f, laser_bgr_f, cv::Size(0, 0), options.blur_sigma_px,
                     options.blur_sigma_px, cv::BORDER_REFLECT);
    cv::GaussianBlur(texture_bgr_f, texture_bgr_f, cv::Size(0, 0), options.blur_sigma_px,
                     options.blur_sigma_px, cv::BORDER_REFLECT);
  }
  if (options.noise_sigma > 0.0) {
    cv::Mat noise(laser_bgr_f.size(), CV_32FC3);
    cv::RNG rng(0x0a15e000ULL ^ (static_cast<uint64_t>(options.seed) * 0xD1B54A32D192ED03ULL));
    rng.fill(noise, cv::RNG::NORMAL, 0.0, options.noise_sigma);
    laser_bgr_f += noise;
    rng.fill(noise, cv::RNG::NORMAL, 0.0, options.noise_sigma);
    texture_bgr_f = texture_bgr_f + noise;
  }
  laser_bgr_f.convertTo(shot.laser_bgr, CV_8UC3);  // rounds and saturates
  texture_bgr_f.convertTo(shot.texture_bgr, CV_8UC3);
  if (options.jpeg_quality > 0) {
    EncodeJpeg(shot.laser_bgr.clone(), options.jpeg_quality, &shot.laser_bgr, &shot.laser_jpeg);
    EncodeJpeg(shot.texture_bgr.clone(), options.jpeg_quality, &shot.texture_bgr, &shot.texture_jpeg);
  }
  ReportProgress(progress, 1.0, "render");
  shot.render_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return shot;
}

// ---------------------------------------------------------------------------------------------

namespace {

void WriteBytes(const fs::path& path, const std::vector<uchar>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) ThrowBadInput("cannot write '" + path.string() + "'");
}

std::vector<uchar> Encode(const cv::Mat& image, const std::string& ext, const fs::path& what,
                          const std::vector<int>& params = {}) {
  std::vector<uchar> bytes;
  if (!cv::imencode(ext, image, bytes, params)) {
    throw Error(ExitCode::kOther, "cannot encode '" + what.string() + "'");
  }
  return bytes;
}

}  // namespace

void WriteRasterShot(const RasterShot& shot, const fs::path& dir, const std::string& image_extension,
                     bool ground_truth) {
  std::string ext = image_extension;
  if (!ext.empty() && ext[0] != '.') ext = "." + ext;
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext == ".jpeg") ext = ".jpg";
  if (ext != ".png" && ext != ".jpg") ThrowUsage("image format must be png or jpg, not '" + image_extension + "'");
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (!fs::is_directory(dir)) ThrowBadInput("cannot create output folder '" + dir.string() + "'");

  // Encode everything first, so a failure leaves nothing behind.
  std::vector<std::pair<fs::path, std::vector<uchar>>> files;
  auto image_bytes = [&](const cv::Mat& img, const std::vector<uchar>& jpeg, const fs::path& p) {
    if (ext == ".jpg") {
      if (!jpeg.empty()) return jpeg;
      return Encode(img, ext, p, {cv::IMWRITE_JPEG_QUALITY, 95});
    }
    return Encode(img, ext, p);
  };
  files.emplace_back(dir / ("laser" + ext), image_bytes(shot.laser_bgr, shot.laser_jpeg, dir / ("laser" + ext)));
  files.emplace_back(dir / ("texture" + ext),
                     image_bytes(shot.texture_bgr, shot.texture_jpeg, dir / ("texture" + ext)));
  const std::string yaml = RigToYaml(shot.rig);
  files.emplace_back(dir / "rig.yml", std::vector<uchar>(yaml.begin(), yaml.end()));
  if (ground_truth) {
    files.emplace_back(dir / "depth_mm.tiff", Encode(shot.depth_mm, ".tiff", dir / "depth_mm.tiff"));
    cv::Mat id16;
    shot.line_id.convertTo(id16, CV_16U, 1.0, 1.0);  // -1 -> 0
    files.emplace_back(dir / "line_id.png", Encode(id16, ".png", dir / "line_id.png"));
    files.emplace_back(dir / "object_mask.png", Encode(shot.object_mask, ".png", dir / "object_mask.png"));
  }
  AtomicFileSet set;
  for (const auto& [path, bytes] : files) WriteBytes(set.Add(path), bytes);
  set.Commit();
}

}  // namespace lasersnap::sim
