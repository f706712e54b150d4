// Exactness of the analytic scenes: every hit lies on the surface it claims, at the nearest
// root, to 1e-6 mm (double precision).
#include "lasersnap/sim/scene.h"

#include <cmath>

#include <gtest/gtest.h>

#include "lasersnap/core/error.h"
#include "lasersnap/core/rig.h"

namespace lasersnap::sim {
namespace {

// Normalized rays over the whole prototype image on a coarse grid.
std::vector<cv::Vec3d> ImageRays(int step_px) {
  const Rig rig = MakePrototypeRig();
  std::vector<cv::Vec3d> rays;
  for (int v = 0; v < rig.camera.image_height; v += step_px) {
    for (int u = 0; u < rig.camera.image_width; u += step_px) {
      rays.emplace_back((u - rig.camera.cx()) / rig.camera.fx(), (v - rig.camera.cy()) / rig.camera.fy(), 1.0);
    }
  }
  return rays;
}

TEST(Scene, NamesAndUnknownName) {
  for (const std::string& name : SceneNames()) {
    const auto scene = MakeScene(name);
    ASSERT_TRUE(scene);
    EXPECT_EQ(scene->Name(), name);
    EXPECT_FALSE(SceneDescription(name).empty());
  }
  try {
    MakeScene("teapot");
    FAIL() << "unknown scene accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kUsage);
    EXPECT_NE(std::string(e.what()).find("teapot"), std::string::npos);
  }
}

TEST(Scene, TheBackdropTakesTheAlbedoAsked) {
  // Straight ahead of the camera's top-left corner every scene with a backdrop shows the wall.
  const cv::Vec3d corner(-0.6, -0.45, 1.0);
  for (const std::string name : {"sphere", "head", "pot"}) {
    for (const double albedo : {kBackdropAlbedo, 0.3, 1.0}) {
      const auto hit = MakeScene(name, albedo)->Intersect({0, 0, 0}, corner);
      ASSERT_TRUE(hit) << name;
      EXPECT_FALSE(hit->is_object) << name;
      EXPECT_NEAR(hit->point_in_scene_mm[2], kBackdropDepthMm, 1e-9) << name;
      EXPECT_EQ(hit->albedo_rgb, cv::Vec3d::all(albedo)) << name;
    }
  }
  for (const double bad : {-0.01, 1.01, std::nan("")}) {
    try {
      MakeScene("sphere", bad);
      FAIL() << "backdrop albedo " << bad << " accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ExitCode::kUsage);
    }
  }
}

TEST(Scene, PlaneDepthIsExact) {
  const auto scene = MakeScene("plane");
  double worst = 0.0;
  for (const cv::Vec3d& d : ImageRays(7)) {
    const auto hit = scene->Intersect({0, 0, 0}, d);
    ASSERT_TRUE(hit);
    worst = std::max(worst, std::abs(hit->point_in_scene_mm[2] - kPlaneDepthMm));
    EXPECT_NEAR(hit->normal[2], -1.0, 1e-12);
    EXPECT_TRUE(hit->is_object);
  }
  EXPECT_LT(worst, 1e-9);
}

TEST(Scene, SphereHitsAreTheNearRoot) {
  const auto scene = MakeScene("sphere");
  int on_sphere = 0, on_wall = 0;
  double worst = 0.0;
  for (const cv::Vec3d& d : ImageRays(5)) {
    const auto hit = scene->Intersect({0, 0, 0}, d);
    ASSERT_TRUE(hit);
    const cv::Vec3d& p = hit->point_in_scene_mm;
    // On the ray: p = t d.
    EXPECT_LT(cv::norm(p - hit->t * d), 1e-9);
    // Independent closed form: |t d - C|^2 = R^2, nearer root.
    const double a = d.dot(d), b = -2.0 * d.dot(kSphereCentreMm),
                 c = kSphereCentreMm.dot(kSphereCentreMm) - kSphereRadiusMm * kSphereRadiusMm;
    const double disc = b * b - 4 * a * c;
    if (disc > 0) {
      const double t = (-b - std::sqrt(disc)) / (2 * a);
      ++on_sphere;
      EXPECT_TRUE(hit->is_object);
      worst = std::max(worst, std::abs(p[2] - t * d[2]));
      EXPECT_LT(cv::norm(hit->normal - (p - kSphereCentreMm) / kSphereRadiusMm), 1e-9);
    } else {
      ++on_wall;
      EXPECT_FALSE(hit->is_object);
      EXPECT_NEAR(p[2], kBackdropDepthMm, 1e-9);
      EXPECT_FALSE(scene->IsObject(p));
    }
  }
  EXPECT_LT(worst, 1e-6);
  // The sphere fills a good part of the image (radius ~165 px of a 640x480 image).
  EXPECT_GT(on_sphere, 0.25 * (on_sphere + on_wall));
  EXPECT_GT(on_wall, 0);
}

TEST(Scene, TiltedPlaneHasDarkSquaresAndStaysInTheWorkingVolume) {
  const auto scene = MakeScene("tilted-plane");
  const cv::Vec3d n = TiltedPlaneNormal();
  int dark = 0, light = 0;
  double zmin = 1e9, zmax = 0;
  for (const cv::Vec3d& d : ImageRays(4)) {
    const auto hit = scene->Intersect({0, 0, 0}, d);
    ASSERT_TRUE(hit);
    EXPECT_LT(std::abs(n.dot(hit->point_in_scene_mm - kTiltedPlanePointMm)), 1e-9);
    zmin = std::min(zmin, hit->point_in_scene_mm[2]);
    zmax = std::max(zmax, hit->point_in_scene_mm[2]);
    if (hit->albedo_rgb[0] == kAlbedoDark) ++dark;
    else if (hit->albedo_rgb[0] == kAlbedoLight) ++light;
    else ADD_FAILURE() << "unexpected albedo";
  }
  EXPECT_GT(dark, 0.05 * (dark + light));
  EXPECT_LT(dark, 0.4 * (dark + light));
  EXPECT_GT(zmin, 350.0);
  EXPECT_LT(zmax, 550.0);
  EXPECT_GT(zmax - zmin, 100.0);
}

TEST(Scene, PotHitsLieOnTheSurfaceOfRevolution) {
  const auto scene = MakeScene("pot");
  int on_pot = 0;
  double worst_residual = 0.0, worst_restart = 0.0;
  for (const cv::Vec3d& d : ImageRays(6)) {
    const auto hit = scene->Intersect({0, 0, 0}, d);
    ASSERT_TRUE(hit);
    if (!hit->is_object) {
      EXPECT_NEAR(hit->point_in_scene_mm[2], kBackdropDepthMm, 1e-9);
      continue;
    }
    ++on_pot;
    const cv::Vec3d& p = hit->point_in_scene_mm;
    const double rho = std::sqrt(p[0] * p[0] + (p[2] - kPotAxisZMm) * (p[2] - kPotAxisZMm));
    const double residual = (p[1] > kPotTopMm && p[1] < kPotBottomMm) ? rho - PotRadiusMm(p[1]) : 0.0;
    worst_residual = std::max(worst_residual, std::abs(residual));
    // Restarting 2 mm before the hit finds the same point (no earlier root was skipped there).
    const cv::Vec3d u = d / cv::norm(d);
    const auto again = scene->Intersect(p - 2.0 * u, u);
    ASSERT_TRUE(again);
    worst_restart = std::max(worst_restart, std::abs(again->t - 2.0));
    EXPECT_NEAR(cv::norm(hit->normal), 1.0, 1e-12);
    EXPECT_LT(hit->normal.dot(d), 0.0);
  }
  EXPECT_GT(on_pot, 1000);
  EXPECT_LT(worst_residual, 1e-6);
  EXPECT_LT(worst_restart, 1e-6);
}

TEST(Scene, PotProfileHasNeckAndBelly) {
  const double lip = PotRadiusMm(kPotTopMm + 1.0);
  double neck = 1e9, belly = 0.0;
  for (double y = kPotTopMm; y <= kPotBottomMm; y += 0.5) {
    if (y < kPotTopMm + 60.0) neck = std::min(neck, PotRadiusMm(y));
    belly = std::max(belly, PotRadiusMm(y));
  }
  EXPECT_GT(lip, neck + 5.0);
  EXPECT_GT(belly, neck + 30.0);
}

TEST(Scene, HeadIsClosedFormAndHasFeatures) {
  const auto scene = MakeScene("head");
  int object = 0, total = 0, dark = 0;
  double zmin = 1e9;
  for (const cv::Vec3d& d : ImageRays(4)) {
    const auto hit = scene->Intersect({0, 0, 0}, d);
    ++total;
    ASSERT_TRUE(hit);
    EXPECT_LT(cv::norm(hit->point_in_scene_mm - hit->t * d), 1e-9);
    if (!hit->is_object) continue;
    ++object;
    zmin = std::min(zmin, hit->point_in_scene_mm[2]);
    if (hit->albedo_rgb[0] < 0.2) ++dark;
    // Restart 1 mm before: same surface point.
    const cv::Vec3d u = d / cv::norm(d);
    const auto again = scene->Intersect(hit->point_in_scene_mm - u, u);
    ASSERT_TRUE(again);
    EXPECT_NEAR(again->t, 1.0, 1e-6);
  }
  EXPECT_GT(object, 0.25 * total);
  EXPECT_GT(dark, 20);                     // brows and irises
  EXPECT_LT(zmin, 392.0);                  // the nose tip stands out
  EXPECT_GT(zmin, 350.0);
}

}  // namespace
}  // namespace lasersnap::sim
