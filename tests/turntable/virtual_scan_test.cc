// Virtual turntable: a tilted capsule off the axis, 120 frames with realistic noise (blur,
// sensor noise, JPEG), processed, merged and meshed; every number against the analytic object.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "lasersnap/sim/turntable_render.h"
#include "lasersnap/turntable/scan.h"

namespace lasersnap::turntable {
namespace {

struct Errors {
  double rms = 0, max = 0, p99 = 0;
  size_t n = 0;
};

Errors PointErrors(const sim::VirtualTurntable& tt, const std::vector<cv::Vec3f>& pts) {
  Errors e;
  std::vector<double> d;
  for (const auto& p : pts) d.push_back(std::abs(tt.SignedDistanceToObjectMm(cv::Vec3d(p))));
  double s = 0;
  for (double x : d) s += x * x;
  e.n = d.size();
  if (d.empty()) return e;
  e.rms = std::sqrt(s / d.size());
  std::sort(d.begin(), d.end());
  e.max = d.back();
  e.p99 = d[static_cast<size_t>(0.99 * (d.size() - 1))];
  return e;
}

class VirtualScan : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    tt_ = new sim::VirtualTurntable(sim::MakeVirtualTurntable());
    for (int k = 0; k < tt_->options.num_frames; ++k) {
      frames_.push_back(sim::RenderTurntableFrame(*tt_, k, 0, sim::RealisticTurntableImaging()));
    }
  }
  static void TearDownTestSuite() {
    delete tt_;
    frames_.clear();
  }
  static sim::VirtualTurntable* tt_;
  static std::vector<cv::Mat> frames_;
};
sim::VirtualTurntable* VirtualScan::tt_ = nullptr;
std::vector<cv::Mat> VirtualScan::frames_;

TEST_F(VirtualScan, RotationSignMatters) {
  // Frames processed with the wrong rotation sense smear the object: compare both.
  ScanOptions options;
  options.points_only = true;
  Rig wrong = tt_->rig;
  wrong.turntable->step_deg = -wrong.turntable->step_deg;
  const ScanResult right_result = ScanFromImages(frames_, {}, tt_->rig, options);
  const ScanResult wrong_result = ScanFromImages(frames_, {}, wrong, options);
  const Errors right = PointErrors(*tt_, right_result.cloud.points_mm);
  const Errors bad = PointErrors(*tt_, wrong_result.cloud.points_mm);
  std::printf("rotation sign: RMS %.3f mm (rig's sign) vs %.3f mm (opposite)\n", right.rms, bad.rms);
  EXPECT_LT(right.rms, 0.3);
  EXPECT_GT(bad.rms, 3.0);
}

TEST_F(VirtualScan, PointsAndMeshMatchTheObject) {
  for (const SurfaceMethod method : {SurfaceMethod::kPoisson, SurfaceMethod::kAlphaWrap}) {
    ScanOptions options;
    options.surface.method = method;
    const ScanResult r = ScanFromImages(frames_, {}, tt_->rig, options);
    const Errors pts = PointErrors(*tt_, r.cloud.points_mm);
    std::printf("%zu raw points, %zu merged (%zu statistical + %zu radius + %zu off-plane outliers removed)\n",
                r.points.size(), r.cloud.size(), r.merge_stats.statistical_outliers,
                r.merge_stats.radius_outliers, r.merge_stats.plane_outliers);
    std::printf("merged points vs truth: RMS %.3f mm, p99 %.3f mm, max %.3f mm\n", pts.rms, pts.p99, pts.max);
    EXPECT_GT(r.cloud.size(), 10000u);
    EXPECT_LT(pts.rms, 0.3);
    // Mesh: watertight and manifold.
    const TopologyReport topo = CheckTopology(r.mesh);
    std::printf("%s mesh: %zu vertices, %zu faces, %zu boundary, %zu non-manifold edges, %zu misoriented, "
                "%zu non-manifold vertices, Euler %d\n",
                method == SurfaceMethod::kPoisson ? "Poisson" : "alpha-wrap", topo.vertices, topo.faces,
                topo.boundary_edges, topo.non_manifold_edges, topo.misoriented_edges,
                topo.non_manifold_vertices, topo.euler_characteristic);
    EXPECT_TRUE(topo.Watertight());
    // Mesh vertices where the laser saw (within 0.5 mm of a merged point) vs truth.
    PointIndex index(r.cloud.points_mm);
    const auto nn = index.Nearest(r.mesh.vertices_mm, 1);
    std::vector<cv::Vec3f> seen;
    for (size_t i = 0; i < nn.size(); ++i) {
      if (!nn[i].empty() && cv::norm(r.mesh.vertices_mm[i] - r.cloud.points_mm[nn[i][0]]) < 0.5) {
        seen.push_back(r.mesh.vertices_mm[i]);
      }
    }
    const Errors mesh = PointErrors(*tt_, seen);
    {
      double worst = -1;
      cv::Vec3d at;
      for (const auto& v : seen) {
        const double d = std::abs(tt_->SignedDistanceToObjectMm(cv::Vec3d(v)));
        if (d > worst) { worst = d; at = tt_->CamToPlatform(cv::Vec3d(v)); }
      }
      std::printf("worst seen vertex %.3f mm at platform (%.1f, %.1f, %.1f)\n", worst, at[0], at[1], at[2]);
    }
    std::printf("mesh vertices where the laser saw (%zu of %zu): RMS %.3f mm, p99 %.3f mm, max %.3f mm\n",
                seen.size(), r.mesh.vertices_mm.size(), mesh.rms, mesh.p99, mesh.max);
    for (const auto& [stage, ms] : r.stage_ms) std::printf("  %-16s %8.1f ms\n", stage.c_str(), ms);
    EXPECT_GT(seen.size(), r.mesh.vertices_mm.size() / 3);
    // Not only the vertices: the faces between them (centroids and edge midpoints of every
    // face whose three vertices are seen), where chords cut under a curved surface.
    std::vector<char> is_seen(nn.size(), 0);
    for (size_t i = 0; i < nn.size(); ++i) {
      is_seen[i] = !nn[i].empty() && cv::norm(r.mesh.vertices_mm[i] - r.cloud.points_mm[nn[i][0]]) < 0.5;
    }
    std::vector<cv::Vec3f> face_samples;
    for (const auto& f : r.mesh.faces) {
      if (!(is_seen[f[0]] && is_seen[f[1]] && is_seen[f[2]])) continue;
      const cv::Vec3f a = r.mesh.vertices_mm[f[0]], b = r.mesh.vertices_mm[f[1]], c = r.mesh.vertices_mm[f[2]];
      face_samples.push_back((a + b + c) / 3.f);
      face_samples.push_back((a + b) * 0.5f);
      face_samples.push_back((b + c) * 0.5f);
      face_samples.push_back((c + a) * 0.5f);
    }
    const Errors faces = PointErrors(*tt_, face_samples);
    std::printf("faces where the laser saw (%zu samples: centroids + edge midpoints): RMS %.3f mm, p99 %.3f mm, "
                "max %.3f mm\n", faces.n, faces.rms, faces.p99, faces.max);
    EXPECT_GT(faces.n, seen.size());
    // Issue target 0.5 mm (vertices and faces), met by both surfaces. (Poisson's mesher once
    // seeded from the clock and varied run to run, 0.48-0.75 mm; seeded, it gives 0.44 mm.)
    EXPECT_LT(mesh.max, 0.5);
    EXPECT_LT(faces.max, 0.5);
  }
}

}  // namespace
}  // namespace lasersnap::turntable
