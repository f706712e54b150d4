// The virtual raster camera: ground truth, shadows, albedo, imaging presets, determinism,
// JPEG and lens distortion.
#include "lasersnap/sim/raster_render.h"

#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"
#include "lasersnap/sim/scene.h"

namespace lasersnap::sim {
namespace {

// A quarter-size prototype (320x240, same field of view) keeps the renders fast.
Rig SmallRig() {
  Rig rig = MakePrototypeRig();
  rig.camera.image_width = 320;
  rig.camera.image_height = 240;
  const double f = rig.camera.fx() / 2.0;
  rig.camera.camera_matrix = cv::Matx33d(f, 0, 159.5, 0, f, 119.5, 0, 0, 1);
  return rig;
}

cv::Mat Red(const cv::Mat& bgr) {
  std::vector<cv::Mat> ch;
  cv::split(bgr, ch);
  return ch[2];
}

TEST(RasterRender, DepthMapIsAnalyticForPlaneAndSphere) {
  const Rig rig = SmallRig();
  ImagingOptions o = CleanImaging();
  o.supersample = 1;
  {
    const RasterShot shot = RenderRasterShot(*MakeScene("plane"), rig, o);
    for (int v = 0; v < shot.depth_mm.rows; ++v) {
      for (int u = 0; u < shot.depth_mm.cols; ++u) {
        ASSERT_EQ(shot.depth_mm.at<float>(v, u), static_cast<float>(kPlaneDepthMm));
        ASSERT_EQ(shot.object_mask.at<uchar>(v, u), 255);
      }
    }
  }
  const RasterShot shot = RenderRasterShot(*MakeScene("sphere"), rig, o);
  double worst = 0.0;
  int on_sphere = 0;
  for (int v = 0; v < shot.depth_mm.rows; ++v) {
    for (int u = 0; u < shot.depth_mm.cols; ++u) {
      const cv::Vec3d d((u - rig.camera.cx()) / rig.camera.fx(), (v - rig.camera.cy()) / rig.camera.fy(), 1.0);
      const double a = d.dot(d), b = -2.0 * d.dot(kSphereCentreMm),
                   c = kSphereCentreMm.dot(kSphereCentreMm) - kSphereRadiusMm * kSphereRadiusMm;
      const double disc = b * b - 4 * a * c;
      const float depth = shot.depth_mm.at<float>(v, u);
      if (disc <= 0) {
        ASSERT_EQ(depth, static_cast<float>(kBackdropDepthMm));
        ASSERT_EQ(shot.object_mask.at<uchar>(v, u), 0);
        continue;
      }
      const double z = (-b - std::sqrt(disc)) / (2 * a);  // Z = t since d_z = 1
      ++on_sphere;
      ASSERT_EQ(shot.object_mask.at<uchar>(v, u), 255);
      // depth_mm is float32: it must be the analytic depth rounded to float (error <= half an
      // ulp, 3e-5 mm at 450 mm); the double hit itself is checked to 1e-6 mm in scene_test.
      worst = std::max(worst, std::abs(static_cast<double>(depth) - static_cast<float>(z)));
    }
  }
  EXPECT_GT(on_sphere, 10000);
  EXPECT_EQ(worst, 0.0);
}

TEST(RasterRender, LineIdsFollowTheElevationOfTheSurfacePoint) {
  const Rig rig = SmallRig();
  ImagingOptions o = CleanImaging();
  o.supersample = 1;
  const RasterShot shot = RenderRasterShot(*MakeScene("tilted-plane"), rig, o);
  int lit = 0;
  for (int v = 0; v < shot.line_id.rows; ++v) {
    for (int u = 0; u < shot.line_id.cols; ++u) {
      const int id = shot.line_id.at<short>(v, u);
      if (id < 0) continue;
      ++lit;
      const cv::Vec3d p = cv::Vec3d((u - rig.camera.cx()) / rig.camera.fx(),
                                    (v - rig.camera.cy()) / rig.camera.fy(), 1.0) *
                          shot.depth_mm.at<float>(v, u);
      const LaserPlane plane = RasterPlane(rig.raster->elevation_angles_deg[id] * CV_PI / 180.0,
                                           rig.raster->baseline_d_mm, rig.raster->offset_a_mm);
      ASSERT_LT(std::abs(plane.SignedDistanceMm(p)), 2.0 * o.laser_sigma_mm + 1e-3);
    }
  }
  EXPECT_GT(lit, 0.3 * shot.line_id.total());
}

TEST(RasterRender, NoseCastsALaserShadow) {
  const Rig rig = MakePrototypeRig();
  ImagingOptions o = CleanImaging();
  o.supersample = 2;
  const RasterShot shot = RenderRasterShot(*MakeScene("head"), rig, o);
  const cv::Mat red = Red(shot.laser_bgr);
  // The nose spans about u 290-350, v 215-330 (tip at z = 386 mm); its shadow falls above it
  // (the source is below the camera). Count shadowed pixels near the nose and elsewhere.
  int near_nose = 0, total = 0;
  double max_red_in_shadow = 0.0;
  for (int v = 0; v < shot.line_id.rows; ++v) {
    for (int u = 0; u < shot.line_id.cols; ++u) {
      // (The head also shadows the backdrop; only shadows on the head count here.)
      if (!shot.shadow_mask.at<uchar>(v, u) || !shot.object_mask.at<uchar>(v, u)) continue;
      ++total;
      EXPECT_EQ(shot.line_id.at<short>(v, u), -1);
      if (u > 280 && u < 360 && v > 180 && v < 300) ++near_nose;
      max_red_in_shadow = std::max(max_red_in_shadow, static_cast<double>(red.at<uchar>(v, u)));
    }
  }
  std::printf("head: %d shadowed line pixels, %d of them at the nose, max red there %.0f\n", total,
              near_nose, max_red_in_shadow);
  EXPECT_GT(near_nose, 100);
  // Within 2 sigma of a sheet but dark: ambient only (15 * 0.82) plus supersampled edges.
  int dark = 0;
  for (int v = 0; v < shot.line_id.rows; ++v) {
    for (int u = 0; u < shot.line_id.cols; ++u) {
      if (shot.shadow_mask.at<uchar>(v, u) && shot.object_mask.at<uchar>(v, u) &&
          red.at<uchar>(v, u) <= 15) {
        ++dark;
      }
    }
  }
  EXPECT_GT(dark, 0.5 * total);
}

TEST(RasterRender, DarkAlbedoReducesLaserIntensity) {
  const Rig rig = SmallRig();
  ImagingOptions o = CleanImaging();
  o.ambient = 0.0;
  const auto scene = MakeScene("tilted-plane");
  const RasterShot shot = RenderRasterShot(*scene, rig, o);
  const cv::Mat red = Red(shot.laser_bgr);
  // Peak red of each line in each column, grouped by the albedo at that pixel.
  double sum_dark = 0, sum_light = 0;
  int n_dark = 0, n_light = 0;
  for (int u = 0; u < red.cols; ++u) {
    for (int v = 1; v + 1 < red.rows; ++v) {
      if (shot.line_id.at<short>(v, u) < 0) continue;
      const int r = red.at<uchar>(v, u);
      if (r < red.at<uchar>(v - 1, u) || r < red.at<uchar>(v + 1, u)) continue;  // local peak
      const cv::Vec3d d((u - rig.camera.cx()) / rig.camera.fx(), (v - rig.camera.cy()) / rig.camera.fy(), 1.0);
      const auto hit = scene->Intersect({0, 0, 0}, d);
      ASSERT_TRUE(hit);
      if (hit->albedo_rgb[0] == kAlbedoDark) sum_dark += r, ++n_dark;
      else sum_light += r, ++n_light;
    }
  }
  ASSERT_GT(n_dark, 50);
  ASSERT_GT(n_light, 500);
  const double ratio = (sum_dark / n_dark) / (sum_light / n_light);
  std::printf("tilted-plane: line peak on dark squares / light = %.3f (albedo ratio %.3f)\n", ratio,
              kAlbedoDark / kAlbedoLight);
  EXPECT_NEAR(ratio, kAlbedoDark / kAlbedoLight, 0.05);
}

TEST(RasterRender, PresetsAreAsSpecified) {
  const ImagingOptions c = ImagingPreset("clean"), r = ImagingPreset("realistic"), h = ImagingPreset("harsh");
  EXPECT_EQ(c.speckle_contrast, 0.0);
  EXPECT_EQ(c.blur_sigma_px, 0.0);
  EXPECT_EQ(c.noise_sigma, 0.0);
  EXPECT_EQ(c.jpeg_quality, 0);
  EXPECT_NEAR(c.ambient, 15.0, 1e-12);
  EXPECT_GE(r.speckle_contrast, 0.25);
  EXPECT_LE(r.speckle_contrast, 0.35);
  EXPECT_NEAR(r.blur_sigma_px, 0.8, 1e-12);
  EXPECT_EQ(r.jpeg_quality, 88);
  EXPECT_NEAR(r.ambient, 30.0, 1e-12);
  EXPECT_NEAR(r.noise_sigma, 2.0, 1e-12);
  EXPECT_GE(h.speckle_contrast, 0.45);
  EXPECT_LE(h.laser_peak, 100.0);
  EXPECT_GE(h.noise_sigma, 4.0);
  EXPECT_EQ(h.jpeg_quality, 80);
  try {
    ImagingPreset("foggy");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kUsage);
  }
}

TEST(RasterRender, SpeckleFieldHasTheRequestedStatistics) {
  const double contrast = 0.3, grain = 1.5;
  const cv::Mat m = MakeSpeckleField(cv::Size(400, 400), contrast, grain, 7);
  cv::Scalar mean, stddev;
  cv::meanStdDev(m, mean, stddev);
  EXPECT_NEAR(mean[0], 1.0, 0.01);
  EXPECT_NEAR(stddev[0], contrast, 0.01);
  double min_value = 0;
  cv::minMaxLoc(m, &min_value);
  EXPECT_GT(min_value, 0.0);  // log-normal: never negative light
  // Correlation at lag L of Gaussian-filtered white noise: exp(-L^2 / (4 grain^2)); through the
  // log-normal map, (exp(s^2 rho) - 1) / (exp(s^2) - 1).
  const double s2 = std::log1p(contrast * contrast);
  for (int lag : {1, 2, 3, 5}) {
    const cv::Mat a = m(cv::Rect(0, 0, m.cols - lag, m.rows)) - mean[0];
    const cv::Mat b = m(cv::Rect(lag, 0, m.cols - lag, m.rows)) - mean[0];
    const double corr = a.dot(b) / std::sqrt(a.dot(a) * b.dot(b));
    const double rho = std::exp(-lag * lag / (4.0 * grain * grain));
    const double expected = (std::exp(s2 * rho) - 1.0) / (std::exp(s2) - 1.0);
    EXPECT_NEAR(corr, expected, 0.04) << "lag " << lag;
  }
}

TEST(RasterRender, SpeckleAndNoiseAsMeasuredInTheRender) {
  const Rig rig = SmallRig();
  const auto scene = MakeScene("plane");
  ImagingOptions base = CleanImaging();
  base.laser_peak = 100.0;  // keep speckled highlights below saturation
  base.supersample = 2;
  const RasterShot clean = RenderRasterShot(*scene, rig, base);
  ImagingOptions speckled = base;
  speckled.speckle_contrast = 0.3;
  const RasterShot sp = RenderRasterShot(*scene, rig, speckled);
  ImagingOptions noisy = base;
  noisy.noise_sigma = 2.0;
  const RasterShot no = RenderRasterShot(*scene, rig, noisy);
  const cv::Mat rc = Red(clean.laser_bgr), rs = Red(sp.laser_bgr), rn = Red(no.laser_bgr);
  const double ambient_red = base.ambient * kAlbedoLight;
  double sum = 0, sum2 = 0, nsum2 = 0;
  int n = 0, nn = 0;
  for (int v = 0; v < rc.rows; ++v) {
    for (int u = 0; u < rc.cols; ++u) {
      const double laser_c = rc.at<uchar>(v, u) - ambient_red;
      if (laser_c > 50.0) {
        const double ratio = (rs.at<uchar>(v, u) - ambient_red) / laser_c;
        sum += ratio, sum2 += ratio * ratio, ++n;
      }
      const double diff = static_cast<double>(rn.at<uchar>(v, u)) - rc.at<uchar>(v, u);
      nsum2 += diff * diff, ++nn;
    }
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  const double noise_sd = std::sqrt(nsum2 / nn);
  std::printf("speckle on laser light: mean %.3f std %.3f (asked 0.3); sensor noise std %.2f (asked 2)\n",
              mean, sd, noise_sd);
  EXPECT_NEAR(mean, 1.0, 0.03);
  EXPECT_NEAR(sd, 0.3, 0.03);
  EXPECT_NEAR(noise_sd, 2.0, 0.15);
  // Speckle touches the laser light only: pixels far from every line keep the ambient level.
  int off_line_changed = 0, off_line = 0;
  for (int v = 0; v < rc.rows; ++v) {
    for (int u = 0; u < rc.cols; ++u) {
      if (rc.at<uchar>(v, u) == std::lround(ambient_red)) {
        ++off_line;
        off_line_changed += std::abs(rs.at<uchar>(v, u) - rc.at<uchar>(v, u)) > 1 ? 1 : 0;
      }
    }
  }
  EXPECT_GT(off_line, 1000);
  EXPECT_EQ(off_line_changed, 0);
}

TEST(RasterRender, DeterministicGivenTheSeed) {
  const Rig rig = SmallRig();
  const auto scene = MakeScene("head");
  ImagingOptions o = RealisticImaging();
  o.supersample = 2;
  const RasterShot a = RenderRasterShot(*scene, rig, o);
  const RasterShot b = RenderRasterShot(*scene, rig, o);
  EXPECT_EQ(a.laser_jpeg, b.laser_jpeg);
  EXPECT_EQ(a.texture_jpeg, b.texture_jpeg);
  EXPECT_EQ(cv::norm(a.laser_bgr, b.laser_bgr, cv::NORM_INF), 0.0);
  o.seed = 2;
  const RasterShot c = RenderRasterShot(*scene, rig, o);
  EXPECT_NE(a.laser_jpeg, c.laser_jpeg);
  EXPECT_GT(cv::norm(a.laser_bgr, c.laser_bgr, cv::NORM_L1), 0.0);
  // Same geometry whatever the seed.
  EXPECT_EQ(cv::norm(a.line_id, c.line_id, cv::NORM_INF), 0.0);
}

TEST(RasterRender, JpegQualityChangesTheBytes) {
  const Rig rig = SmallRig();
  const auto scene = MakeScene("sphere");
  ImagingOptions o = RealisticImaging();
  o.supersample = 1;
  o.jpeg_quality = 60;
  const RasterShot low = RenderRasterShot(*scene, rig, o);
  o.jpeg_quality = 95;
  const RasterShot high = RenderRasterShot(*scene, rig, o);
  o.jpeg_quality = 0;
  const RasterShot none = RenderRasterShot(*scene, rig, o);
  EXPECT_TRUE(none.laser_jpeg.empty());
  ASSERT_FALSE(low.laser_jpeg.empty());
  EXPECT_LT(low.laser_jpeg.size(), high.laser_jpeg.size());
  EXPECT_NE(low.laser_jpeg, high.laser_jpeg);
  // The decoded JPEG is what the shot holds, and q 95 is closer to the uncompressed image.
  const cv::Mat decoded = cv::imdecode(low.laser_jpeg, cv::IMREAD_COLOR);
  EXPECT_EQ(cv::norm(decoded, low.laser_bgr, cv::NORM_INF), 0.0);
  EXPECT_LT(cv::norm(high.laser_bgr, none.laser_bgr, cv::NORM_L2), cv::norm(low.laser_bgr, none.laser_bgr, cv::NORM_L2));
}

TEST(RasterRender, DistortedRenderCastsTheUndistortedRay) {
  const Rig rig = SmallRig();
  const auto scene = MakeScene("tilted-plane");
  ImagingOptions o = CleanImaging();
  o.supersample = 1;
  o.distortion = {-0.28, 0.15, 0.0012, -0.0009, -0.02};
  const RasterShot shot = RenderRasterShot(*scene, rig, o);
  ASSERT_EQ(shot.rig.camera.distortion, o.distortion);
  const cv::Vec3d n = TiltedPlaneNormal();
  const double c = -n.dot(kTiltedPlanePointMm);
  double worst_depth = 0.0, worst_reproj = 0.0, worst_shift = 0.0;
  for (int v = 0; v < shot.depth_mm.rows; v += 9) {
    for (int u = 0; u < shot.depth_mm.cols; u += 9) {
      // Independent undistortion: OpenCV's iterative solver, run long.
      std::vector<cv::Point2d> px{{double(u), double(v)}}, xy;
      cv::undistortPoints(px, xy, cv::Mat(shot.rig.camera.camera_matrix), shot.rig.camera.DistortionMat(),
                          cv::noArray(), cv::noArray(),
                          cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 500, 1e-15));
      const cv::Vec3d d(xy[0].x, xy[0].y, 1.0);
      const double z = -c / n.dot(d);
      worst_depth = std::max(worst_depth, std::abs(shot.depth_mm.at<float>(v, u) - z));
      // The surface point seen at (u, v) projects back onto (u, v) through the lens.
      const std::vector<cv::Point2d> back = ProjectToPixels({cv::Point3d(d[0] * z, d[1] * z, z)}, shot.rig.camera);
      worst_reproj = std::max(worst_reproj, std::hypot(back[0].x - u, back[0].y - v));
      // And it is not the pinhole ray of (u, v).
      const cv::Vec3d d0((u - rig.camera.cx()) / rig.camera.fx(), (v - rig.camera.cy()) / rig.camera.fy(), 1.0);
      worst_shift = std::max(worst_shift, std::abs(-c / n.dot(d0) - z));
    }
  }
  std::printf("distortion: depth error %.2e mm, reprojection %.2e px, pinhole would be off by %.1f mm\n",
              worst_depth, worst_reproj, worst_shift);
  EXPECT_LT(worst_depth, 1e-3);  // float32 depth map, OpenCV's undistortion as the reference
  EXPECT_LT(worst_reproj, 1e-4);
  EXPECT_GT(worst_shift, 2.0);
  // The exact undistortion used by the renderer round-trips to 1e-8 px.
  std::vector<cv::Point2d> pixels;
  for (int v = 0; v < 240; v += 17) for (int u = 0; u < 320; u += 13) pixels.emplace_back(u + 0.3, v - 0.2);
  const std::vector<cv::Point2d> xy = UndistortPixelsExact(pixels, shot.rig.camera);
  std::vector<cv::Point3d> pts;
  for (const auto& q : xy) pts.emplace_back(q.x, q.y, 1.0);
  const std::vector<cv::Point2d> back = ProjectToPixels(pts, shot.rig.camera);
  double worst = 0.0;
  for (size_t i = 0; i < pixels.size(); ++i) worst = std::max(worst, cv::norm(back[i] - pixels[i]));
  EXPECT_LT(worst, 1e-8);
}

TEST(RasterRender, TexturePhotoHasNoLaserAndShowsAlbedo) {
  const Rig rig = SmallRig();
  ImagingOptions o = CleanImaging();
  o.supersample = 1;
  const RasterShot shot = RenderRasterShot(*MakeScene("head"), rig, o);
  // Skin is warmer than grey (r > g > b) and the texture has no stripes: along a column on
  // the forehead the texture varies smoothly while the laser photo alternates.
  int u = 160, stripes_laser = 0, stripes_texture = 0;
  for (int v = 40; v < 75; ++v) {
    const cv::Vec3b t = shot.texture_bgr.at<cv::Vec3b>(v, u);
    EXPECT_GT(t[2], t[1]);
    EXPECT_GT(t[1], t[0]);
    const int dl = std::abs(shot.laser_bgr.at<cv::Vec3b>(v + 1, u)[2] - shot.laser_bgr.at<cv::Vec3b>(v, u)[2]);
    const int dt = std::abs(shot.texture_bgr.at<cv::Vec3b>(v + 1, u)[2] - t[2]);
    stripes_laser += dl > 20 ? 1 : 0;
    stripes_texture += dt > 20 ? 1 : 0;
  }
  EXPECT_GT(stripes_laser, 5);
  EXPECT_EQ(stripes_texture, 0);
}

TEST(RasterRender, RejectsBadOptions) {
  const Rig rig = SmallRig();
  ImagingOptions o = CleanImaging();
  o.supersample = 0;
  EXPECT_THROW(RenderRasterShot(*MakeScene("plane"), rig, o), Error);
  o = CleanImaging();
  o.distortion = {0.1, 0.2, 0.3};
  EXPECT_THROW(RenderRasterShot(*MakeScene("plane"), rig, o), Error);
  Rig no_raster = rig;
  no_raster.raster.reset();
  EXPECT_THROW(RenderRasterShot(*MakeScene("plane"), no_raster, CleanImaging()), Error);
}

TEST(RasterRender, TimingAt640x480) {
  // Prints the render times (the CI machine is shared, so no tight bound); fails only on a
  // pathological slowdown, e.g. a root finder that stops converging.
  const Rig rig = MakePrototypeRig();
  for (const char* name : {"head", "sphere", "pot"}) {
    ImagingOptions o = RealisticImaging();
    const RasterShot shot = RenderRasterShot(*MakeScene(name), rig, o);
    std::printf("%s realistic 640x480, %dx%d rays per pixel: %.0f ms\n", name, o.supersample, o.supersample,
                shot.render_ms);
    EXPECT_LT(shot.render_ms, 60000.0);
  }
}

}  // namespace
}  // namespace lasersnap::sim
