// Ground-truth evaluation functions on inputs whose answer is known by construction.
#include "lasersnap/sim/evaluate.h"

#include <cmath>

#include <gtest/gtest.h>

#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"

namespace lasersnap::sim {
namespace {

// True surface points of the sphere seen through a grid of rays, as unit ray + range.
struct RayPoint {
  cv::Vec3d dir;
  double range;
};

std::vector<RayPoint> SpherePoints() {
  const auto scene = MakeScene("sphere");
  std::vector<RayPoint> out;
  for (double x = -0.12; x <= 0.12; x += 0.02) {
    for (double y = -0.12; y <= 0.12; y += 0.02) {
      const cv::Vec3d d = cv::Vec3d(x, y, 1.0) / cv::norm(cv::Vec3d(x, y, 1.0));
      const auto hit = scene->Intersect({0, 0, 0}, d);
      if (hit && hit->is_object) out.push_back({d, hit->t});
    }
  }
  return out;
}

std::vector<cv::Vec3f> Shifted(const std::vector<RayPoint>& pts, double shift_mm) {
  std::vector<cv::Vec3f> out;
  for (const RayPoint& p : pts) {
    const cv::Vec3d q = p.dir * (p.range + shift_mm);
    out.emplace_back(static_cast<float>(q[0]), static_cast<float>(q[1]), static_cast<float>(q[2]));
  }
  return out;
}

TEST(Evaluate, ExactPointsHaveNoError) {
  const auto scene = MakeScene("sphere");
  const auto pts = SpherePoints();
  ASSERT_GT(pts.size(), 50u);
  const PointErrorStats s = EvaluatePointsAgainstScene(Shifted(pts, 0.0), *scene);
  EXPECT_EQ(s.count, pts.size());
  EXPECT_LT(s.max_mm, 1e-4);  // float32 storage of the points
  EXPECT_EQ(s.num_over_threshold, 0u);
}

TEST(Evaluate, PointMovedAlongItsRayBy2MmHas2MmError) {
  const auto scene = MakeScene("sphere");
  const auto pts = SpherePoints();
  for (double shift : {2.0, -2.0}) {
    const PointErrorStats s = EvaluatePointsAgainstScene(Shifted(pts, shift), *scene, 4.0);
    EXPECT_NEAR(s.rms_mm, 2.0, 1e-4);
    EXPECT_NEAR(s.median_mm, 2.0, 1e-4);
    EXPECT_NEAR(s.max_mm, 2.0, 1e-4);
    EXPECT_NEAR(s.rms_inliers_mm, 2.0, 1e-4);
    EXPECT_EQ(s.num_over_threshold, 0u);
    EXPECT_EQ(s.fraction_over_threshold, 0.0);
  }
}

TEST(Evaluate, FiveMillimetresIsAnOutlier) {
  const auto scene = MakeScene("sphere");
  const auto pts = SpherePoints();
  std::vector<cv::Vec3f> mixed = Shifted(pts, 1.0);
  const std::vector<cv::Vec3f> far = Shifted(pts, 5.0);
  mixed[0] = far[0];
  mixed[1] = far[1];
  const PointErrorStats s = EvaluatePointsAgainstScene(mixed, *scene, 4.0);
  EXPECT_EQ(s.num_over_threshold, 2u);
  EXPECT_NEAR(s.fraction_over_threshold, 2.0 / pts.size(), 1e-12);
  EXPECT_NEAR(s.max_mm, 5.0, 1e-4);
  EXPECT_NEAR(s.median_mm, 1.0, 1e-4);
  EXPECT_NEAR(s.rms_inliers_mm, 1.0, 1e-4);
  const double n = static_cast<double>(pts.size());
  EXPECT_NEAR(s.rms_mm, std::sqrt(((n - 2) * 1.0 + 2 * 25.0) / n), 1e-4);
}

TEST(Evaluate, MissesAreOutliersAndBackgroundIsSkipped) {
  // Without the backdrop a ray beside the sphere hits nothing.
  const auto bare = MakeSphereScene(kSphereCentreMm, kSphereRadiusMm, false);
  const std::vector<cv::Vec3f> beside{{300.f, 0.f, 450.f}, {0.f, 0.f, 0.f}};
  PointErrorStats s = EvaluatePointsAgainstScene(beside, *bare);
  EXPECT_EQ(s.count, 2u);
  EXPECT_EQ(s.num_missed, 2u);
  EXPECT_EQ(s.num_over_threshold, 2u);
  EXPECT_EQ(s.fraction_over_threshold, 1.0);
  // With the backdrop the same ray hits the wall: skipped when object_only, else measured.
  const auto scene = MakeScene("sphere");
  const std::vector<cv::Vec3f> wall{{600.f, 0.f, 900.f}};
  s = EvaluatePointsAgainstScene(wall, *scene, 4.0, true);
  EXPECT_EQ(s.count, 0u);
  EXPECT_EQ(s.num_background, 1u);
  s = EvaluatePointsAgainstScene(wall, *scene, 4.0, false);
  EXPECT_EQ(s.count, 1u);
  EXPECT_LT(s.max_mm, 1e-3);
}

TEST(Evaluate, TrueLineIdIsTheNearestPlane) {
  const Rig rig = MakePrototypeRig();
  const auto& angles = rig.raster->elevation_angles_deg;
  for (size_t i = 0; i < angles.size(); ++i) {
    for (double frac : {-0.4, 0.0, 0.4}) {
      // Between plane i and its neighbour, 40% of the way: still plane i.
      const size_t j = frac < 0 ? (i == 0 ? 1 : i - 1) : (i + 1 < angles.size() ? i + 1 : i - 1);
      const double th = (angles[i] + std::abs(frac) * (angles[j] - angles[i])) * CV_PI / 180.0;
      const cv::Vec3d p = RasterPointInCam({0.05, 0.0}, th, rig.raster->baseline_d_mm, rig.raster->offset_a_mm);
      const cv::Vec3d q(p[0], (rig.raster->baseline_d_mm - std::tan(th) * 450.0), 450.0);
      EXPECT_EQ(TrueLineIdAtPoint(q, rig), static_cast<int>(i));
    }
  }
  Rig none = rig;
  none.raster.reset();
  EXPECT_THROW(TrueLineIdAtPoint({0, 0, 450}, none), Error);
}

// A mesh of two triangles covering the columns [u0, u1) of the whole image at Z = z (mm).
Mesh ScreenQuad(const Rig& rig, double u0, double u1, double z = 450.0) {
  Mesh m;
  const double v0 = -10.0, v1 = rig.camera.image_height + 10.0;
  auto back = [&](double u, double v) {
    return cv::Vec3f(static_cast<float>((u - rig.camera.cx()) / rig.camera.fx() * z),
                     static_cast<float>((v - rig.camera.cy()) / rig.camera.fy() * z), static_cast<float>(z));
  };
  m.vertices_mm = {back(u0, v0), back(u1, v0), back(u1, v1), back(u0, v1)};
  m.faces = {{0, 2, 1}, {0, 3, 2}};
  return m;
}

// The prototype rig at 160x120 and its clean shot of the wall at 450 mm.
Rig SmallRig() {
  Rig rig = MakePrototypeRig();
  rig.camera.image_width = 160;
  rig.camera.image_height = 120;
  rig.camera.camera_matrix = cv::Matx33d(rig.camera.fx() / 4, 0, 79.5, 0, rig.camera.fy() / 4, 59.5, 0, 0, 1);
  return rig;
}
RasterShot SmallWallShot(const Rig& rig) {
  ImagingOptions o = CleanImaging();
  o.supersample = 1;
  return RenderRasterShot(*MakeScene("plane"), rig, o);
}

TEST(Evaluate, MeshCoverageOfKnownMeshes) {
  const Rig rig = SmallRig();
  const RasterShot shot = SmallWallShot(rig);
  EXPECT_NEAR(MeshCoverage(ScreenQuad(rig, -10, 170), shot, rig), 1.0, 1e-12);
  EXPECT_NEAR(MeshCoverage(ScreenQuad(rig, -10, 79.5), shot, rig), 0.5, 0.02);
  EXPECT_EQ(MeshCoverage(Mesh{}, shot, rig), 0.0);
  // Faces behind the camera are ignored.
  Mesh behind = ScreenQuad(rig, -10, 170);
  for (auto& v : behind.vertices_mm) v = -v;
  EXPECT_EQ(MeshCoverage(behind, shot, rig), 0.0);
}

}  // namespace
// The faces' depth per pixel against the wall's (450 mm): a quad on it is right everywhere; one
// 10 mm in front is wrong where it covers, and one 2 mm in front is right at 4 mm but not at 1.
TEST(Evaluate, MeshSurfaceOfKnownMeshes) {
  const Rig rig = SmallRig();
  const RasterShot shot = SmallWallShot(rig);
  MeshSurfaceStats on = EvaluateMeshSurface(ScreenQuad(rig, -10, 170), shot, rig);
  EXPECT_NEAR(on.covered_right, 1.0, 1e-12);
  EXPECT_EQ(on.covered_wrong, 0.0);
  EXPECT_EQ(on.wrong_outside_px, 0u);
  const MeshSurfaceStats front = EvaluateMeshSurface(ScreenQuad(rig, -10, 79.5, 440.0), shot, rig);
  EXPECT_EQ(front.covered_right, 0.0);
  EXPECT_NEAR(front.covered_wrong, 0.5, 0.02);
  EXPECT_NEAR(EvaluateMeshSurface(ScreenQuad(rig, -10, 170, 448.0), shot, rig).covered_right, 1.0, 1e-12);
  EXPECT_NEAR(EvaluateMeshSurface(ScreenQuad(rig, -10, 170, 448.0), shot, rig, 1.0).covered_wrong, 1.0, 1e-12);
  // Where two faces cover a pixel, the nearer one is the surface seen.
  Mesh both = ScreenQuad(rig, -10, 170);
  const Mesh near = ScreenQuad(rig, -10, 170, 440.0);
  for (const cv::Vec3i& f : near.faces) both.faces.push_back(f + cv::Vec3i(4, 4, 4));
  both.vertices_mm.insert(both.vertices_mm.end(), near.vertices_mm.begin(), near.vertices_mm.end());
  EXPECT_NEAR(EvaluateMeshSurface(both, shot, rig).covered_wrong, 1.0, 1e-12);
  EXPECT_EQ(EvaluateMeshSurface(Mesh{}, shot, rig).covered_right, 0.0);
}

}  // namespace lasersnap::sim
