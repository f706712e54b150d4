// Hole filling (paper 4.3.1) alone: a gap in one line is bridged along the line, pieces of two
// different lines that share an id are not, nor gaps another line holds (a nearer surface's,
// or the line itself, unplaced), and the user can turn filling off.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"
#include "lasersnap/core/reconstruction.h"

namespace lasersnap {
namespace {

// Samples of one line on a flat wall at z_mm (450 mm unless said), every 2nd column of
// [u0, u1), at image row v.
void AddLine(std::vector<Sample3D>& out, const Rig& rig, int u0, int u1, double v, int id, double z = 450.0) {
  const double fx = rig.camera.camera_matrix(0, 0), cx = rig.camera.camera_matrix(0, 2);
  const double fy = rig.camera.camera_matrix(1, 1), cy = rig.camera.camera_matrix(1, 2);
  for (int u = u0; u < u1; u += 2) {
    Sample3D s;
    s.point_in_cam_mm = cv::Vec3f(static_cast<float>((u - cx) / fx * z), static_cast<float>((v - cy) / fy * z),
                                  static_cast<float>(z));
    s.pixel = cv::Vec2f(static_cast<float>(u), static_cast<float>(v));
    s.line_id = id;
    out.push_back(s);
  }
}

// Line 5 at row 150 with a 40 px gap (198 -> 240).
std::vector<Sample3D> LineFiveWithAGap(const Rig& rig) {
  std::vector<Sample3D> samples;
  AddLine(samples, rig, 100, 200, 150.0, 5);
  AddLine(samples, rig, 240, 340, 150.0, 5);
  return samples;
}

// Lines 4-6, 8 px apart, each with the same 40 px gap (198 -> 240).
std::vector<Sample3D> ThreeLinesWithAGap(const Rig& rig) {
  std::vector<Sample3D> samples;
  for (int id = 4; id <= 6; ++id) {
    AddLine(samples, rig, 100, 200, 150.0 + 8 * (id - 5), id);
    AddLine(samples, rig, 240, 340, 150.0 + 8 * (id - 5), id);
  }
  return samples;
}

long CountOfLine(const std::vector<Sample3D>& samples, int id) {
  return std::count_if(samples.begin(), samples.end(), [id](const Sample3D& s) { return s.line_id == id; });
}

TEST(HoleFill, BridgesAGapAlongItsLine) {
  const Rig rig = MakePrototypeRig();
  const std::vector<Sample3D> samples = LineFiveWithAGap(rig);
  const std::vector<Sample3D> filled = FillHoles(samples, rig, HoleFillOptions{});
  ASSERT_EQ(filled.size(), 20u);  // 200, 202, ..., 238
  for (const Sample3D& s : filled) {
    EXPECT_TRUE(s.filled);
    EXPECT_EQ(s.line_id, 5);
    EXPECT_NEAR(s.pixel[1], 150.0, 0.01);  // on the line's row, projected from 3D
    EXPECT_NEAR(s.point_in_cam_mm[2], 450.0, 1e-3);
    EXPECT_GT(s.pixel[0], 197.f);
    EXPECT_LT(s.pixel[0], 241.f);
  }
  HoleFillOptions off;
  off.enabled = false;
  EXPECT_TRUE(FillHoles(samples, rig, off).empty());
}

TEST(HoleFill, NeedsARunOfSamplesAtEachEndOfAGap) {
  // A lone sample between two gaps (what the cleanup left of a fragment): on the realistic
  // head (seed 6) such ends held 5 of the 6 filled samples more than 4 mm off.
  const Rig rig = MakePrototypeRig();
  std::vector<Sample3D> samples;
  AddLine(samples, rig, 100, 200, 150.0, 5);
  AddLine(samples, rig, 220, 221, 150.0, 5);  // one sample at u = 220
  AddLine(samples, rig, 240, 340, 150.0, 5);
  EXPECT_TRUE(FillHoles(samples, rig, HoleFillOptions{}).empty());
  HoleFillOptions any_end;
  any_end.min_end_run_samples = 1;
  EXPECT_EQ(FillHoles(samples, rig, any_end).size(), 19u);  // 200-218 and 222-238
  // Two samples make a run: both gaps are bridged.
  AddLine(samples, rig, 222, 223, 150.0, 5);
  EXPECT_EQ(FillHoles(samples, rig, HoleFillOptions{}).size(), 18u);  // 200-218 and 224-238
  HoleFillOptions bad;
  bad.min_end_run_samples = 0;
  EXPECT_THROW(FillHoles(samples, rig, bad), Error);
}

TEST(HoleFill, DoesNotJoinTwoLinesThatShareAnId) {
  const Rig rig = MakePrototypeRig();
  std::vector<Sample3D> samples;
  AddLine(samples, rig, 100, 200, 150.0, 5);
  AddLine(samples, rig, 240, 340, 158.0, 5);  // the next line down, mislabelled as 5
  EXPECT_TRUE(FillHoles(samples, rig, HoleFillOptions{}).empty());
  // A gentle slope that continues across the gap is still one line.
  std::vector<Sample3D> sloped;
  for (int u = 100; u < 340; u += 2) {
    if (u >= 200 && u < 240) continue;
    AddLine(sloped, rig, u, u + 1, 150.0 + 0.1 * (u - 100), 5);
  }
  EXPECT_EQ(FillHoles(sloped, rig, HoleFillOptions{}).size(), 20u);
}

TEST(HoleFill, ChecksTheCourseOfAShortRunAtAGapsEnd) {
  // Line 5 runs flat at row 150 and ends in a short run of 5 samples (the cleanup took the
  // samples before it); across the gap a run of 6 samples 8 rows lower (the next line, seen past
  // an occlusion edge with the same id). Neither side has the 8-sample baseline; each run's own
  // course still says the ends are not one line. The gap between the long run and the short one
  // on the same row is bridged.
  const Rig rig = MakePrototypeRig();
  std::vector<Sample3D> samples;
  AddLine(samples, rig, 100, 160, 150.0, 5);
  AddLine(samples, rig, 176, 186, 150.0, 5);  // 176-184
  AddLine(samples, rig, 200, 212, 158.0, 5);  // 200-210
  std::vector<Sample3D> filled = FillHoles(samples, rig, HoleFillOptions{});
  EXPECT_EQ(filled.size(), 8u);  // 160-174
  for (const Sample3D& s : filled) {
    EXPECT_LT(s.pixel[0], 176.f);
    EXPECT_NEAR(s.pixel[1], 150.0, 0.01);
  }
  // The same ends on one course (the far run on row 150 too) are bridged, 186-198 included.
  samples.clear();
  AddLine(samples, rig, 100, 160, 150.0, 5);
  AddLine(samples, rig, 176, 186, 150.0, 5);
  AddLine(samples, rig, 200, 212, 150.0, 5);
  EXPECT_EQ(FillHoles(samples, rig, HoleFillOptions{}).size(), 15u);
  // Runs of fewer than 4 samples give no course (their slope is noise): 3-sample runs on both
  // sides of the step are bridged, as before.
  samples.clear();
  AddLine(samples, rig, 100, 160, 150.0, 5);
  AddLine(samples, rig, 176, 182, 150.0, 5);  // 176-180
  AddLine(samples, rig, 200, 206, 158.0, 5);  // 200-204
  EXPECT_EQ(FillHoles(samples, rig, HoleFillOptions{}).size(), 17u);  // 160-174 and 182-198
}

TEST(HoleFill, LeavesAGapOpenWhereTheTextureAlongItDips) {
  // Line 40 of the harsh head (seeds 14 and 23) was bridged 20 px straight under the nose's
  // tip, whose own lines were lost: the texture photo is dark along that bridge (the nose's
  // shadowed underside) and bright at its ends.
  const Rig rig = MakePrototypeRig();
  const std::vector<Sample3D> samples = LineFiveWithAGap(rig);
  cv::Mat texture(rig.camera.image_height, rig.camera.image_width, CV_8UC3, cv::Scalar(150, 160, 170));
  HoleFillOptions check;
  check.min_texture_ratio = 0.8;
  EXPECT_EQ(FillHoles(samples, rig, check, {}, {}, texture).size(), 20u);  // even texture: bridged
  cv::Mat shadowed = texture.clone();
  shadowed(cv::Rect(210, 140, 12, 20)).setTo(cv::Scalar(90, 95, 100));  // 0.6 of the ends
  EXPECT_TRUE(FillHoles(samples, rig, check, {}, {}, shadowed).empty());
  cv::Mat faint = texture.clone();
  faint(cv::Rect(210, 140, 12, 20)).setTo(cv::Scalar(130, 140, 150));  // 0.88 of the ends
  EXPECT_EQ(FillHoles(samples, rig, check, {}, {}, faint).size(), 20u);
  // Off, or without a texture photo: bridged.
  EXPECT_EQ(FillHoles(samples, rig, HoleFillOptions{}, {}, {}, shadowed).size(), 20u);
  EXPECT_EQ(FillHoles(samples, rig, check).size(), 20u);
  HoleFillOptions bad;
  bad.min_texture_ratio = 1.0;
  EXPECT_THROW(FillHoles(samples, rig, bad), Error);
}

TEST(HoleFill, LeavesAGapOpenWhereANearerSurfaceHoldsOtherLines) {
  // Line 5 is hidden over u 200-238 by a nearer surface whose own lines (ids 7 and 8, shifted
  // down by the nearer depth) cross the place where line 5 would run.
  const Rig rig = MakePrototypeRig();
  std::vector<Sample3D> samples = ThreeLinesWithAGap(rig);
  AddLine(samples, rig, 204, 236, 151.0, 7);
  AddLine(samples, rig, 204, 236, 159.0, 8);
  // Only the free gaps of lines 4 and 6 (whose rows the near lines leave alone) are filled.
  const std::vector<Sample3D> filled = FillHoles(samples, rig, HoleFillOptions{});
  EXPECT_EQ(CountOfLine(filled, 5), 0);
  // Line 6's bridge would run above line 8's samples but below line 7's (ids out of order at
  // 151 < 158): not free either. Line 4 (at 142) stays above both and is filled.
  EXPECT_EQ(CountOfLine(filled, 6), 0);
  EXPECT_EQ(CountOfLine(filled, 4), 20);
  // The paper's plain interpolation fills all three.
  HoleFillOptions plain;
  plain.require_free_place = false;
  EXPECT_EQ(FillHoles(samples, rig, plain).size(), 60u);
}

TEST(HoleFill, LeavesAGapOpenUnderALineSeveralIdsAwayCloseAbove) {
  // Under a nose's tip: the nose's line runs 5 px above the place of line 5's gap (lines 8 px
  // apart elsewhere: half a spacing is 4 px). Three ids in 5 px share no surface with the
  // bridge (k ids need k/4 of a spacing); two ids may (a squeezed surface), and line 5 is
  // bridged under them.
  const Rig rig = MakePrototypeRig();
  auto with_line_above = [&](int id) {
    std::vector<Sample3D> samples = LineFiveWithAGap(rig);
    AddLine(samples, rig, 100, 340, 158.0, 6);
    AddLine(samples, rig, 204, 236, 145.0, id);
    return CountOfLine(FillHoles(samples, rig, HoleFillOptions{}), 5);
  };
  EXPECT_EQ(with_line_above(2), 0);
  EXPECT_EQ(with_line_above(3), 20);
}

TEST(HoleFill, LeavesAGapOpenOverTheTopOfANearerSurface) {
  // A nose's top seen from the camera, above the source: line 5 is cut over u 200-238 by the
  // laser shadow the nose casts up onto the face, and under the gap the first samples are
  // the nose's own (its top flank stays dark), 20 px down and 20 mm nearer. A bridge there
  // would lay the face over the nose's flank. The same line at the face's depth (a hole with
  // the face's next line below it) leaves the bridge free.
  const Rig rig = MakePrototypeRig();
  auto filled_over = [&](double z_below_mm) {
    std::vector<Sample3D> samples = LineFiveWithAGap(rig);
    AddLine(samples, rig, 100, 200, 158.0, 6);
    AddLine(samples, rig, 240, 340, 158.0, 6);
    AddLine(samples, rig, 196, 244, 170.0, 6, z_below_mm);
    return CountOfLine(FillHoles(samples, rig, HoleFillOptions{}), 5);
  };
  EXPECT_EQ(filled_over(430.0), 0);
  EXPECT_EQ(filled_over(450.0), 20);
}

TEST(HoleFill, LeavesAGapOpenWhereAnUnplacedLineRunsAlongIt) {
  // Lines 4-6, 8 px apart; line 5's gap over u 200-238 holds a line labelling dropped, 5 px
  // below the bridge's row (its own course, on a nearer surface): no hole to fill. Dropped
  // peaks a spacing and more away (line 6's place) or in fewer than a third of the gap's
  // columns keep the bridge.
  const Rig rig = MakePrototypeRig();
  const std::vector<Sample3D> samples = ThreeLinesWithAGap(rig);
  auto count_line_5 = [&](const std::vector<cv::Point2f>& unplaced) {
    return CountOfLine(FillHoles(samples, rig, HoleFillOptions{}, unplaced), 5);
  };
  EXPECT_EQ(count_line_5({}), 20);
  std::vector<cv::Point2f> alongside, farther, short_piece;
  for (int u = 200; u < 240; ++u) {
    alongside.emplace_back(static_cast<float>(u), 155.f);
    farther.emplace_back(static_cast<float>(u), 158.5f);
    if (u < 210) short_piece.emplace_back(static_cast<float>(u), 155.f);
  }
  EXPECT_EQ(count_line_5(alongside), 0);
  EXPECT_EQ(count_line_5(farther), 20);
  EXPECT_EQ(count_line_5(short_piece), 20);
}

TEST(HoleFill, LeavesAGapOpenOverLinesSeenButNotPlaced) {
  // In a photo that loses lines, the lines labelling dropped there are seen lines: a bridge
  // within half a spacing (4 px) of them in a third of its columns or more runs over them, not
  // over a hole, whatever their course (here lines crossing the gap's place steeply, as a
  // nose's do between the cheeks). Farther off, or over fewer columns, the bridge stays.
  const Rig rig = MakePrototypeRig();
  const std::vector<Sample3D> samples = ThreeLinesWithAGap(rig);
  auto count_line_5 = [&](const std::vector<cv::Point2f>& occupied) {
    return CountOfLine(FillHoles(samples, rig, HoleFillOptions{}, {}, occupied), 5);
  };
  EXPECT_EQ(count_line_5({}), 20);
  std::vector<cv::Point2f> crossing, beside, few;
  for (int u = 200; u < 240; ++u) {
    // Two steep lines across the bridge's row 150, one running from row 140 to 160 over the gap,
    // one from 170 to 150: within 4 px of the bridge at half of its 20 samples between them.
    crossing.emplace_back(static_cast<float>(u), 140.f + 0.5f * (u - 200));
    crossing.emplace_back(static_cast<float>(u), 170.f - 0.5f * (u - 200));
    beside.emplace_back(static_cast<float>(u), 154.5f);
    if (u < 210) few.emplace_back(static_cast<float>(u), 150.f);
  }
  EXPECT_EQ(count_line_5(crossing), 0);
  EXPECT_EQ(count_line_5(beside), 20);
  EXPECT_EQ(count_line_5(few), 20);
}

TEST(HoleFill, TheMeshDoesNotSpanAGapFillingWouldNotBridge) {
  // Lines 4-6, 8 px apart, with a gap at the same place: 40 px (200-238) may be spanned by
  // faces; 66 px (198-264, 28 mm at 450 mm: within the faces' 3D limit of 30 mm) is longer than
  // a 60 px limit (hole filling's max_gap_px; Reconstruct's limit in a photo that loses lines
  // is the 30 px it bridges there), and no face lies across it unless the limit is off (the
  // default).
  const Rig rig = MakePrototypeRig();
  auto faces_in_gap = [&](int gap_end, double max_image_edge_px) {
    std::vector<Sample3D> samples;
    for (int id = 4; id <= 6; ++id) {
      AddLine(samples, rig, 100, 200, 150.0 + 8 * (id - 5), id);
      AddLine(samples, rig, gap_end, gap_end + 100, 150.0 + 8 * (id - 5), id);
    }
    MeshOptions options;
    options.max_image_edge_px = max_image_edge_px;
    const Mesh mesh = BuildMesh(samples, rig, cv::Mat(), options);
    const std::vector<cv::Point3d> vertices(mesh.vertices_mm.begin(), mesh.vertices_mm.end());
    const std::vector<cv::Point2d> px = ProjectToPixels(vertices, rig.camera);
    int inside = 0;
    for (const cv::Vec3i& f : mesh.faces) {
      const double u = (px[f[0]].x + px[f[1]].x + px[f[2]].x) / 3.0;
      inside += u > 205 && u < gap_end - 5;
    }
    return inside;
  };
  EXPECT_EQ(faces_in_gap(264, 60.0), 0);
  EXPECT_GT(faces_in_gap(264, MeshOptions{}.max_image_edge_px), 0);
  EXPECT_GT(faces_in_gap(240, 60.0), 0);
  MeshOptions bad;
  bad.max_image_edge_px = -1;
  EXPECT_THROW(bad.Check(), Error);
}

// Beyond the paper: faces across lost lines. Lines 10-18 on a flat wall at 450 mm, each at the
// row where its laser plane meets the wall, with lines 12-15 lost over columns 186-214: faces
// from line 11 to line 16 cover the hole (5 spacings, 17 mm: longer than max_edge_mm), unless
// the long faces are off or a line labelling dropped runs inside at a row no plane meets the
// wall at (another surface: the lips under a face across the mouth). A dropped piece of line
// 13 at its own row agrees with the face.
TEST(HoleFill, TheMeshSpansLostLinesWhereTheLinesSeenAgree) {
  const Rig rig = MakePrototypeRig();
  const RasterParams& raster = *rig.raster;
  const double fx = rig.camera.fx(), fy = rig.camera.fy(), cx = rig.camera.cx(), cy = rig.camera.cy();
  const double z = 450.0;
  auto row_of = [&](double id) {  // fractional ids: between the planes' rows, linearly
    const int i = static_cast<int>(std::floor(id));
    const double t = id - i;
    auto row = [&](int k) {
      return cy + fy * RasterRowOnWallNormalized(raster.elevation_angles_deg[k] * CV_PI / 180.0, z,
                                                 raster.baseline_d_mm, raster.offset_a_mm);
    };
    return (1 - t) * row(i) + t * row(i + 1);
  };
  std::vector<Sample3D> samples;
  for (int id = 10; id <= 18; ++id) {
    for (int u = 100; u < 300; u += 2) {
      if (id >= 12 && id <= 15 && u >= 186 && u < 214) continue;
      const double v = row_of(id);
      Sample3D s;
      s.point_in_cam_mm = cv::Vec3f(static_cast<float>((u - cx) / fx * z), static_cast<float>((v - cy) / fy * z),
                                    static_cast<float>(z));
      s.pixel = cv::Vec2f(static_cast<float>(u), static_cast<float>(v));
      s.line_id = id;
      samples.push_back(s);
    }
  }
  ASSERT_GT(row_of(13) - row_of(12), 4.0);  // lines resolved in the photo
  const double hole_top = row_of(11), hole_bottom = row_of(16);
  // Share of the hole's pixels (columns 188-211, rows between lines 11 and 16) the faces cover.
  auto hole_covered = [&](const MeshOptions& options, const std::vector<cv::Point2f>& unplaced) {
    const Mesh mesh = BuildMesh(samples, rig, cv::Mat(), options, unplaced);
    const std::vector<cv::Point3d> vertices(mesh.vertices_mm.begin(), mesh.vertices_mm.end());
    const std::vector<cv::Point2d> px = ProjectToPixels(vertices, rig.camera);
    cv::Mat covered = cv::Mat::zeros(rig.camera.image_height, rig.camera.image_width, CV_8U);
    for (const cv::Vec3i& f : mesh.faces) {
      cv::Point poly[3];
      for (int k = 0; k < 3; ++k) poly[k] = cv::Point(static_cast<int>(std::lround(px[f[k]].x * 256)), static_cast<int>(std::lround(px[f[k]].y * 256)));
      cv::fillConvexPoly(covered, poly, 3, cv::Scalar(255), cv::LINE_8, 8);
    }
    const cv::Rect hole(188, static_cast<int>(std::ceil(hole_top)) + 1, 24,
                        static_cast<int>(std::floor(hole_bottom) - std::ceil(hole_top)) - 1);
    return static_cast<double>(cv::countNonZero(covered(hole))) / hole.area();
  };
  auto dropped_line_at = [&](double id) {
    std::vector<cv::Point2f> peaks;
    for (int u = 190; u < 210; ++u) peaks.emplace_back(static_cast<float>(u), static_cast<float>(row_of(id)));
    return peaks;
  };
  const MeshOptions defaults;
  MeshOptions off;
  off.max_long_edge_mm = 0;
  const double off_share = hole_covered(off, {}), on_share = hole_covered(defaults, {});
  // Measured: 0.42 off, 1.0 on, 1.0 with line 13's piece, 0.66 with the piece between planes.
  EXPECT_LT(off_share, 0.6);
  EXPECT_GT(on_share, 0.98);
  EXPECT_GT(hole_covered(defaults, dropped_line_at(13.0)), 0.98);
  EXPECT_LT(hole_covered(defaults, dropped_line_at(13.5)), 0.8);
  // Points that are no pixel are left out.
  const float nan = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(hole_covered(defaults, {{nan, 130.f}, {-3.f, 130.f}, {1e9f, 130.f}, {200.f, nan}}), on_share);
  MeshOptions bad;
  bad.max_unplaced_line_offset = 0.6;
  EXPECT_THROW(bad.Check(), Error);
}

}  // namespace
}  // namespace lasersnap
