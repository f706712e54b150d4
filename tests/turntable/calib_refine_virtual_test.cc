// Two-laser refinement on the virtual turntable (issue 7, part 4): scan the known capsule with
// both lasers, perturb the rig (laser-1 plane, axis direction) and, in a second case, give the
// laser-1 turn a wrong start angle; the refinement must move the parameters back toward the
// virtual rig's truth and bring the clouds onto each other and onto the true surface.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "lasersnap/sim/turntable_render.h"
#include "lasersnap/turntable/agreement.h"
#include "lasersnap/turntable/scan.h"

namespace lasersnap::turntable {
namespace {

double AngleDeg(cv::Vec3d a, cv::Vec3d b) {
  a /= cv::norm(a);
  b /= cv::norm(b);
  return std::acos(std::clamp(a.dot(b), -1.0, 1.0)) * 180.0 / CV_PI;
}

class RefineVirtual : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    sim::VirtualTurntableOptions o;
    o.num_frames = 60;  // 6 degrees per frame
    tt_ = new sim::VirtualTurntable(sim::MakeVirtualTurntable(o));
    for (int laser = 0; laser < 2; ++laser) {
      std::vector<cv::Mat> frames;
      for (int k = 0; k < o.num_frames; ++k) frames.push_back(sim::RenderTurntableFrame(*tt_, k, laser, sim::RealisticTurntableImaging()));
      ScanOptions so;
      so.points_only = true;
      so.lasers = {LaserView{laser, 0, 0}};
      points_[laser] = ScanFromImages(frames, {}, tt_->rig, so).points;
    }
  }
  static void TearDownTestSuite() { delete tt_; }
  static sim::VirtualTurntable* tt_;
  static std::vector<ScanPoint> points_[2];

  // Median |distance| of points to the true object.
  static double TruthMedian(const std::vector<ScanPoint>& pts) {
    std::vector<double> d;
    for (const auto& p : pts) d.push_back(std::abs(tt_->SignedDistanceToObjectMm(cv::Vec3d(p.point_in_object_mm))));
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    return d[d.size() / 2];
  }
  struct PlaneErr {
    double normal_deg, offset_at_axis_mm, axis_deg;
  };
  static PlaneErr Errors(const Rig& rig) {
    const LaserPlane& t = tt_->rig.laser_planes[1];
    LaserPlane e = rig.laser_planes[1];
    if (e.normal_in_cam.dot(t.normal_in_cam) < 0) e = {-e.normal_in_cam, -e.c_mm};
    const cv::Vec3d p = tt_->rig.turntable->axis_point_in_cam_mm + tt_->rig.turntable->axis_direction_in_cam * 40.0;
    return {AngleDeg(e.normal_in_cam, t.normal_in_cam), std::abs(e.SignedDistanceMm(p) - t.SignedDistanceMm(p)),
            AngleDeg(rig.turntable->axis_direction_in_cam, tt_->rig.turntable->axis_direction_in_cam)};
  }
  // The virtual rig with laser 1 tilted by tilt_deg about the horizontal in its plane, shifted
  // by offset_mm, and the axis tilted by axis_deg toward the camera.
  static Rig Perturbed(double tilt_deg, double offset_mm, double axis_deg) {
    Rig rig = tt_->rig;
    LaserPlane& pl = rig.laser_planes[1];
    const cv::Vec3d a = rig.turntable->axis_direction_in_cam;
    const cv::Vec3d horizontal = a.cross(pl.normal_in_cam) / cv::norm(a.cross(pl.normal_in_cam));
    pl.normal_in_cam = AxisAngleRotation(horizontal, tilt_deg * CV_PI / 180.0) * pl.normal_in_cam;
    pl.c_mm += offset_mm;
    rig.turntable->axis_direction_in_cam = AxisAngleRotation(cv::Vec3d(1, 0, 0), axis_deg * CV_PI / 180.0) * a;
    return rig;
  }
};
sim::VirtualTurntable* RefineVirtual::tt_ = nullptr;
std::vector<ScanPoint> RefineVirtual::points_[2];

TEST_F(RefineVirtual, PerturbedPlaneAndAxisMoveBackTowardTruth) {
  ASSERT_GT(points_[0].size(), 2000u);
  ASSERT_GT(points_[1].size(), 2000u);
  const SurfaceAgreement truth_agreement = MeasureSurfaceAgreement(points_[0], points_[1]);
  std::printf("true rig: lasers agree to %.4f mm median (%zu + %zu pairs)\n", truth_agreement.median_mm,
              truth_agreement.pairs_ab, truth_agreement.pairs_ba);
  const Rig start = Perturbed(0.3, 0.6, 0.15);
  const PlaneErr e0 = Errors(start);
  TwoLaserRefineOptions o;  // default: laser-1 plane only (3 parameters)
  const TwoLaserRefineResult r = RefineTwoLasers(points_[0], points_[1], start, true, o);
  const PlaneErr e1 = Errors(r.rig);
  // The axis direction as well: the overlap does not fix it (laser 0, the reference, warps
  // with it), measured: it does not move toward the truth.
  o.refine_axis_direction = true;
  const TwoLaserRefineResult ra = RefineTwoLasers(points_[0], points_[1], start, true, o);
  const PlaneErr ea = Errors(ra.rig);
  std::printf("with the axis direction free: agreement %.4f mm, laser-1 normal error %.4f deg, offset %.4f mm, axis "
              "error %.4f -> %.4f deg\n", ra.after.median_mm, ea.normal_deg, ea.offset_at_axis_mm, e0.axis_deg, ea.axis_deg);
  const double truth_before = TruthMedian(Retriangulate(points_[1], start, true));
  const double truth_after = TruthMedian(Retriangulate(points_[1], r.rig, true));
  std::printf("perturbed: agreement %.4f -> %.4f mm median; laser-1 normal error %.4f -> %.4f deg, offset at the "
              "object %.4f -> %.4f mm; axis error %.4f -> %.4f deg; laser-1 points to the true surface %.4f -> %.4f "
              "mm median\n",
              r.before.median_mm, r.after.median_mm, e0.normal_deg, e1.normal_deg, e0.offset_at_axis_mm,
              e1.offset_at_axis_mm, e0.axis_deg, e1.axis_deg, truth_before, truth_after);
  EXPECT_LT(r.after.median_mm, 0.5 * r.before.median_mm);
  EXPECT_LT(e1.normal_deg, 0.5 * e0.normal_deg);
  EXPECT_LT(e1.offset_at_axis_mm, 0.5 * e0.offset_at_axis_mm);
  EXPECT_NEAR(e1.axis_deg, e0.axis_deg, 1e-9);  // held
  EXPECT_LT(truth_after, 0.5 * truth_before);
}

TEST_F(RefineVirtual, WrongStartOfTheLaser1TurnIsFound) {
  // Laser 1 scanned in its own turn that started 40 degrees further than recorded, and its
  // plane off as above: search the offset, then refine plane 1 and the offset.
  const double step = tt_->rig.turntable->step_deg;
  std::vector<ScanPoint> b = points_[1];
  for (auto& p : b) p.position -= 40.0 / step;
  const Rig start = Perturbed(0.3, 0.6, 0.0);
  const TurnOffsetSearch search = FindTurnOffset(points_[0], b, start, true);
  TwoLaserRefineOptions o;
  o.refine_laser1_angle = true;
  o.laser1_angle_start_deg = search.offset_deg;
  const TwoLaserRefineResult r = RefineTwoLasers(points_[0], b, start, true, o);
  const PlaneErr e0 = Errors(start), e1 = Errors(r.rig);
  std::printf("turn offset: search %.2f deg (%zu inliers, %zu at 0), refined %.3f deg (truth 40); agreement %.4f -> "
              "%.4f mm; laser-1 normal error %.4f -> %.4f deg, offset at the object %.4f -> %.4f mm\n",
              search.offset_deg, search.inliers, search.inliers_at_zero, r.laser1_angle_offset_deg,
              r.before.median_mm, r.after.median_mm, e0.normal_deg, e1.normal_deg, e0.offset_at_axis_mm,
              e1.offset_at_axis_mm);
  EXPECT_NEAR(search.offset_deg, 40.0, 8.0);  // coarse (4-degree steps, plane still off)
  EXPECT_NEAR(r.laser1_angle_offset_deg, 40.0, 0.5);
  EXPECT_LT(e1.offset_at_axis_mm, 0.5 * e0.offset_at_axis_mm);
  EXPECT_LT(r.after.median_mm, 0.1);
}

}  // namespace
}  // namespace lasersnap::turntable
