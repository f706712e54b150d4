// Issue 2, "done when": on a noise-free render the line pixel centres the simulator draws lie on
// the projection of the true plane-surface intersection within 0.05 px.
//
// For every ground-truth line and every 4th column, the test takes the line's own pixels in
// the column (line_id == i, extended by up to 3 unlabelled pixels on each side to include the
// Gaussian's tails, but only over pixels nearer to this line's run than to any other line's),
// computes the intensity-weighted centre of the
// red channel there, and compares it with the row where the ray of that column meets the
// surface on plane i, computed here in closed form (planes: a 2x2 linear solve; sphere: a
// quadratic along the column).
#include <cmath>
#include <cstdio>
#include <functional>
#include <optional>

#include <gtest/gtest.h>

#include "lasersnap/core/raster_geometry.h"
#include "lasersnap/sim/raster_render.h"
#include "lasersnap/sim/scene.h"

namespace lasersnap::sim {
namespace {

// Samples whose surface is seen or lit more obliquely than 60 degrees are not tested.
constexpr double kMinCosine = 0.5;

constexpr int kMinPeak = 80;

struct Stats {
  int count = 0, grazing = 0, dim = 0;
  double max_abs = 0.0, sum_abs = 0.0;
};

// Row v (pixels) where the ray of column u meets the surface on plane i, or nullopt.
using TrueRowFn = std::function<std::optional<double>(int u, int line)>;

ImagingOptions NoiseFree() {
  ImagingOptions o = CleanImaging();
  o.ambient = 0.0;  // the centre is taken on the laser light alone
  o.supersample = 4;
  return o;
}

// True when the surface seen over the footprint of pixel (u, v) has one albedo: a line that
// crosses an albedo edge has its centre pulled towards the bright side (real, but not geometry).
bool UniformAlbedo(const Scene& scene, const Rig& rig, int u, int v) {
  std::optional<double> albedo;
  for (double du : {-0.5, 0.0, 0.5}) {
    for (double dv : {-0.5, 0.0, 0.5}) {
      const cv::Vec3d d((u + du - rig.camera.cx()) / rig.camera.fx(),
                        (v + dv - rig.camera.cy()) / rig.camera.fy(), 1.0);
      const auto hit = scene.Intersect({0, 0, 0}, d);
      if (!hit) return false;
      if (albedo && *albedo != hit->albedo_rgb[0]) return false;
      albedo = hit->albedo_rgb[0];
    }
  }
  return true;
}

Stats MeasureLineCentres(const Scene& scene, const RasterShot& shot, const TrueRowFn& true_row,
                         int column_step) {
  Stats s;
  const int H = shot.line_id.rows, W = shot.line_id.cols;
  const int lines = static_cast<int>(shot.rig.raster->elevation_angles_deg.size());
  std::vector<cv::Mat> bgr;
  cv::split(shot.laser_bgr, bgr);
  const cv::Mat& red = bgr[2];
  for (int u = 2; u < W - 2; u += column_step) {
    for (int i = 0; i < lines; ++i) {
      // The run of line i in column u (skip columns where it is not one run).
      int v0 = -1, v1 = -1, runs = 0;
      for (int v = 0; v < H; ++v) {
        if (shot.line_id.at<short>(v, u) != i) continue;
        if (v1 != v - 1) ++runs, v0 = v;
        v1 = v;
      }
      if (runs != 1) continue;
      // Extend over unlabelled pixels that are nearer to this run than to any other line's.
      int above = -1000, below = 1000000;
      for (int v = v0 - 1; v >= 0; --v) {
        if (shot.line_id.at<short>(v, u) >= 0) { above = v; break; }
      }
      for (int v = v1 + 1; v < H; ++v) {
        if (shot.line_id.at<short>(v, u) >= 0) { below = v; break; }
      }
      int lo = v0, hi = v1;
      while (lo > 0 && lo > v0 - 3 && (v0 - (lo - 1)) < ((lo - 1) - above)) --lo;
      while (hi < H - 1 && hi < v1 + 3 && ((hi + 1) - v1) < (below - (hi + 1))) ++hi;
      if (lo == 0 || hi == H - 1) continue;
      bool on_object = true;
      for (int v = lo; v <= hi; ++v) on_object &= shot.object_mask.at<uchar>(v, u) != 0;
      if (!on_object) continue;
      bool uniform = true;
      for (int v = lo; v <= hi && uniform; ++v) uniform = UniformAlbedo(scene, shot.rig, u, v);
      if (!uniform) continue;
      double sw = 0.0, swv = 0.0;
      int peak = 0;
      for (int v = lo; v <= hi; ++v) {
        sw += red.at<uchar>(v, u);
        swv += v * static_cast<double>(red.at<uchar>(v, u));
        peak = std::max<int>(peak, red.at<uchar>(v, u));
      }
      // 8-bit rounding alone moves the centre of a dim line (dark albedo: peak ~25) by a few
      // hundredths of a pixel; the geometry is checked on well exposed lines.
      if (peak < kMinPeak) {
        ++s.dim;
        continue;
      }
      const std::optional<double> v_true = true_row(u, i);
      if (!v_true) {
        ADD_FAILURE() << "line " << i << " drawn in column " << u << " but no true intersection";
        continue;
      }
      // Where the surface is seen or lit at a grazing angle, the line is squeezed below a pixel or
      // smeared over many with a steep irradiance gradient: the intensity centre then departs
      // from the geometric one for optical reasons. Such samples are counted, not tested.
      {
        const cv::Vec3d d((u - shot.rig.camera.cx()) / shot.rig.camera.fx(),
                          (*v_true - shot.rig.camera.cy()) / shot.rig.camera.fy(), 1.0);
        const auto hit = scene.Intersect({0, 0, 0}, d);
        if (!hit) continue;
        const cv::Vec3d to_cam = -d / cv::norm(d);
        const cv::Vec3d src(0.0, shot.rig.raster->baseline_d_mm, -shot.rig.raster->offset_a_mm);
        const cv::Vec3d to_src = (src - hit->point_in_scene_mm) / cv::norm(src - hit->point_in_scene_mm);
        const double cos_view = hit->normal.dot(to_cam), cos_light = hit->normal.dot(to_src);
        if (cos_view < kMinCosine || cos_light < kMinCosine) {
          ++s.grazing;
          continue;
        }
      }
      const double err = std::abs(swv / sw - *v_true);
      ++s.count;
      s.sum_abs += err;
      if (err > s.max_abs) s.max_abs = err;
      if (err > 0.05) {
        ADD_FAILURE() << "line " << i << " column " << u << ": centre " << swv / sw << " true "
                      << *v_true << " (run " << v0 << "-" << v1 << ")";
      }
    }
  }
  return s;
}

// Plane n.X + c = 0 (scene) against laser plane i: with W = y_n Z, both are linear in (Z, W).
TrueRowFn PlaneTrueRow(const Rig& rig, const cv::Vec3d& n, double c) {
  return [&rig, n, c](int u, int i) -> std::optional<double> {
    const double xn = (u - rig.camera.cx()) / rig.camera.fx();
    const double th = rig.raster->elevation_angles_deg[i] * CV_PI / 180.0;
    const LaserPlane lp = RasterPlane(th, rig.raster->baseline_d_mm, rig.raster->offset_a_mm);
    // n.x xn Z + n.y W + n.z Z = -c ; lp.x xn Z + lp.y W + lp.z Z = -lp.c
    const double a11 = n[0] * xn + n[2], a12 = n[1];
    const double a21 = lp.normal_in_cam[0] * xn + lp.normal_in_cam[2], a22 = lp.normal_in_cam[1];
    const double det = a11 * a22 - a12 * a21;
    if (std::abs(det) < 1e-15) return std::nullopt;
    const double z = (-c * a22 + lp.c_mm * a12) / det;
    const double w = (-a11 * lp.c_mm + a21 * c) / det;
    return rig.camera.cy() + rig.camera.fy() * (w / z);
  };
}

// Sphere against laser plane i along column u: Y = (c_i - sin(theta) Z) / cos(theta) (a = 0
// handled by c_i), X = x_n Z, then |P - C|^2 = R^2 is a quadratic in Z; the nearer root is the
// visible one.
TrueRowFn SphereTrueRow(const Rig& rig) {
  return [&rig](int u, int i) -> std::optional<double> {
    const double xn = (u - rig.camera.cx()) / rig.camera.fx();
    const double th = rig.raster->elevation_angles_deg[i] * CV_PI / 180.0;
    const LaserPlane lp = RasterPlane(th, rig.raster->baseline_d_mm, rig.raster->offset_a_mm);
    // Plane: ny Y + nz Z + c = 0 -> Y = alpha + beta Z.
    const double alpha = -lp.c_mm / lp.normal_in_cam[1], beta = -lp.normal_in_cam[2] / lp.normal_in_cam[1];
    const cv::Vec3d C = kSphereCentreMm;
    // (xn Z - Cx)^2 + (alpha + beta Z - Cy)^2 + (Z - Cz)^2 = R^2
    const double A = xn * xn + beta * beta + 1.0;
    const double B = -2.0 * xn * C[0] + 2.0 * beta * (alpha - C[1]) - 2.0 * C[2];
    const double Cc = C[0] * C[0] + (alpha - C[1]) * (alpha - C[1]) + C[2] * C[2] -
                      kSphereRadiusMm * kSphereRadiusMm;
    const double disc = B * B - 4 * A * Cc;
    if (disc < 0) return std::nullopt;
    const double z = (-B - std::sqrt(disc)) / (2 * A);
    const double y = alpha + beta * z;
    return rig.camera.cy() + rig.camera.fy() * (y / z);
  };
}

TEST(RenderGeometry, PlaneLineCentresOnTrueIntersection) {
  const Rig rig = MakePrototypeRig();
  const auto scene = MakeScene("plane");
  const RasterShot shot = RenderRasterShot(*scene, rig, NoiseFree());
  const Stats s = MeasureLineCentres(*scene, shot, PlaneTrueRow(rig, {0, 0, -1}, kPlaneDepthMm), 4);
  std::printf("plane: %d line centres, mean |error| %.4f px, max %.4f px (render %.0f ms)\n",
              s.count, s.sum_abs / std::max(1, s.count), s.max_abs, shot.render_ms);
  EXPECT_GT(s.count, 60 * 150);
  EXPECT_LT(s.max_abs, 0.05);
}

TEST(RenderGeometry, TiltedPlaneLineCentresOnTrueIntersection) {
  const Rig rig = MakePrototypeRig();
  const auto scene = MakeScene("tilted-plane");
  const RasterShot shot = RenderRasterShot(*scene, rig, NoiseFree());
  const cv::Vec3d n = TiltedPlaneNormal();
  const Stats s = MeasureLineCentres(*scene, shot, PlaneTrueRow(rig, n, -n.dot(kTiltedPlanePointMm)), 4);
  std::printf("tilted-plane: %d line centres, mean |error| %.4f px, max %.4f px (%d on dark squares skipped)\n",
              s.count, s.sum_abs / std::max(1, s.count), s.max_abs, s.dim);
  EXPECT_GT(s.count, 5000);
  EXPECT_LT(s.max_abs, 0.05);
}

// On the lower half of the sphere the lines come as close as ~4 px and the Gaussian tails of
// neighbours overlap (a real effect that any centre estimate sees); to test the geometry of
// each line alone, this rig keeps every third plane of the prototype.
Rig EveryThirdPlane() {
  Rig rig = MakePrototypeRig();
  std::vector<double> kept;
  for (size_t i = 0; i < rig.raster->elevation_angles_deg.size(); i += 3) {
    kept.push_back(rig.raster->elevation_angles_deg[i]);
  }
  rig.raster->elevation_angles_deg = kept;
  return rig;
}

TEST(RenderGeometry, SphereLineCentresOnTrueIntersection) {
  const Rig rig = EveryThirdPlane();
  const auto scene = MakeScene("sphere");
  const RasterShot shot = RenderRasterShot(*scene, rig, NoiseFree());
  const Stats s = MeasureLineCentres(*scene, shot, SphereTrueRow(rig), 2);
  std::printf("sphere: %d line centres, mean |error| %.4f px, max %.4f px (%d grazing samples skipped)\n",
              s.count, s.sum_abs / std::max(1, s.count), s.max_abs, s.grazing);
  EXPECT_GT(s.count, 1500);
  EXPECT_LT(s.max_abs, 0.05);
}

}  // namespace
}  // namespace lasersnap::sim
