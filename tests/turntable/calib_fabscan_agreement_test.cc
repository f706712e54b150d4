// Why the two lasers of the real FabScanPi scan disagree (issue 7): each suspect measured with
// the ladder-mesh point-to-surface metric (MeasureSurfaceAgreement) on the bust of
// ../shared/data/fabscanpi with the recorded calibration: each cloud against itself, rotation
// sense, angle per frame, undistortion, repeated frames, and the start angle of the laser-1
// turn (each laser was taken in its own turn; the table has no home switch). Finding: the
// laser-1 turn started about half a turn away from the laser-0 turn, so at zero offset the
// "2 mm" compares different sides of the bust within the reach (few points overlap at all).
// The rotation sense cannot be decided from two-laser agreement: when the planes pass near the
// axis, the wrong sense turns the laser-1 cloud into the laser-0 one rotated (a turn offset),
// and both senses refine to ~0.1 mm.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "lasersnap/turntable/agreement.h"
#include "lasersnap/turntable/fabscan.h"
#include "lasersnap/turntable/scan.h"

namespace lasersnap::turntable {
namespace {

namespace fs = std::filesystem;
const fs::path kData = fs::path(LASERSNAP_SHARED_DATA_DIR) / "fabscanpi";

Rig ImportedRig(bool keep_distortion) {
  FabscanImportOptions o;
  o.frames_per_turn = 100;
  o.keep_distortion = keep_distortion;
  const fs::path config = kData / "config" / "dummy.config.2021-02-17_39d360d.json";
  std::ifstream in(config, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return RigFromFabscanJson(s.str(), config.string(), o);
}

ScanOptions BustOptions(int laser) {
  ScanOptions o;
  o.points_only = true;
  o.frame.undistort = false;
  o.frame.line.threshold = 30;
  o.frame.line.row_step = 2;
  o.frame.roi.radius_mm = 68.0;
  o.frame.roi.min_height_mm = 2.0;
  o.frame.roi.max_height_mm = 250.0;
  o.lasers = {laser == 0 ? LaserView{0, 616, 0} : LaserView{1, 0, 616}};
  return o;
}

std::vector<ScanPoint> Scan(int laser, const Rig& rig, const ScanOptions& o) {
  return ScanFromFiles(ListFrameFiles(kData / (laser == 0 ? "1_1" : "1_2"), "frames"), {}, rig, o).points;
}

void Print(const char* what, const SurfaceAgreement& s) {
  std::printf("%-52s median %.3f mm (0->1 %.3f, 1->0 %.3f; signed 0 vs 1 %+.3f), p90 %.3f, pairs %zu + %zu\n", what,
              s.median_mm, s.median_ab_mm, s.median_ba_mm, s.median_signed_ab_mm, s.p90_mm, s.pairs_ab, s.pairs_ba);
}


// One laser against itself: its odd frames against the ladder of its even frames.
SurfaceAgreement SelfAgreement(const std::vector<ScanPoint>& pts) {
  std::vector<ScanPoint> even, odd;
  for (const auto& p : pts) (p.frame % 2 == 0 ? even : odd).push_back(p);
  SurfaceAgreementOptions o;
  o.max_edge_mm = 12.0;
  return MeasureSurfaceAgreement(odd, even, o);
}

TEST(FabscanAgreement, SuspectsMeasured) {
  const Rig rig = ImportedRig(false);
  const auto a = Scan(0, rig, BustOptions(0));
  const auto b = Scan(1, rig, BustOptions(1));
  ASSERT_GT(a.size(), 5000u);
  ASSERT_GT(b.size(), 5000u);
  const SurfaceAgreement self0 = SelfAgreement(a), self1 = SelfAgreement(b);
  Print("laser 0: odd vs even frames", self0);
  Print("laser 1: odd vs even frames", self1);
  EXPECT_LT(self0.median_mm, 0.1);  // each cloud is smooth: the disagreement is between them
  EXPECT_LT(self1.median_mm, 0.1);

  const SurfaceAgreement base = MeasureSurfaceAgreement(a, b);
  Print("recorded calibration", base);
  EXPECT_GT(base.median_mm, 1.5);  // "about 2 mm", as FabScanPi's own processing
  EXPECT_LT(base.median_mm, 3.0);
  // Few points overlap at all (the foot of fewer than a quarter of the points falls on the
  // other surface within 5 mm): different sides of the bust.
  EXPECT_LT(base.pairs_ab, a.size() / 4);
  SurfaceAgreementOptions wide;
  wide.max_distance_mm = 25.0;
  Print("recorded calibration, reach 25 mm", MeasureSurfaceAgreement(a, b, wide));
  Rig flipped = rig;
  flipped.turntable->step_deg = -flipped.turntable->step_deg;
  Print("opposite rotation sense", MeasureSurfaceAgreement(Retriangulate(a, flipped, false), Retriangulate(b, flipped, false)));
  for (double scale : {0.99, 1.01}) {
    Rig r = rig;
    r.turntable->step_deg *= scale;
    char label[80];
    std::snprintf(label, sizeof label, "angle per frame x %.3f", scale);
    Print(label, MeasureSurfaceAgreement(Retriangulate(a, r, false), Retriangulate(b, r, false)));
  }
  Print("undistorted rays (recorded planes)",
        MeasureSurfaceAgreement(Retriangulate(a, ImportedRig(true), true), Retriangulate(b, ImportedRig(true), true)));
  {
    std::vector<ScanPoint> a2, b2;
    for (const auto& p : a) {
      if (p.frame != 1 && !(p.frame >= 30 && p.frame <= 32)) a2.push_back(p);
    }
    for (const auto& p : b) {
      if (p.frame != 58) b2.push_back(p);
    }
    Print("without the repeated frames of the README", MeasureSurfaceAgreement(a2, b2));
  }
  // The laser-1 turn's start: searched, then refined with the laser-1 plane (3 parameters),
  // in both rotation senses.
  double refined_median[2] = {0, 0};
  for (int sense = 0; sense < 2; ++sense) {
    const Rig& r = sense ? flipped : rig;
    const TurnOffsetSearch t = FindTurnOffset(a, b, r, false);
    std::printf("sense %s: turn offset search %.2f deg, %zu inliers (%zu at 0)\n", sense ? "opposite" : "as imported",
                t.offset_deg, t.inliers, t.inliers_at_zero);
    if (sense == 0) {
      EXPECT_GT(t.inliers, 2 * t.inliers_at_zero);
    }
    TwoLaserRefineOptions ro;
    ro.refine_laser1_angle = true;
    ro.laser1_angle_start_deg = t.offset_deg;
    const auto rr = RefineTwoLasers(a, b, r, false, ro);
    Print("  at the searched offset", rr.before);
    Print("  refined", rr.after);
    std::printf("  laser-1 normal moved %.4f deg, offset at the axis %.3f mm; turn offset %.3f deg\n",
                rr.plane_normal_change_deg, rr.plane_offset_change_at_axis_mm, rr.laser1_angle_offset_deg);
    refined_median[sense] = rr.after.median_mm;
  }
  EXPECT_LT(refined_median[0], 0.3);
  EXPECT_LT(refined_median[1], 0.3);  // the sense is not decided by the two lasers
}

}  // namespace
}  // namespace lasersnap::turntable
