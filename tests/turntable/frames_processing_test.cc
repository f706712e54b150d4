// Turntable frame processing on the virtual turntable: the ROI crop of the line search
// (RoiImageBounds) holds every pixel whose laser point can pass the ROI and changes no point;
// colour from laser-off frames matches the rendered albedo and shading of the object;
// repeated (stale) frames are found and skipped, and a symmetric object loses no frame.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "lasersnap/core/raster_geometry.h"
#include "lasersnap/sim/turntable_render.h"
#include "lasersnap/turntable/fabscan.h"
#include "lasersnap/turntable/frame_processing.h"
#include "lasersnap/turntable/scan.h"
#include "lasersnap/turntable/surface.h"

namespace lasersnap::turntable {
namespace {

// Whether the ray of pixel (u, v) meets the laser plane inside the ROI (the test of
// TriangulateCentres, straight from the definitions).
bool PixelSeesRoi(const Rig& rig, int laser, const RoiOptions& roi, double u, double v) {
  const auto xy = UndistortToNormalized({cv::Point2d(u, v)}, rig.camera)[0];
  const auto x = IntersectRayWithPlane({xy.x, xy.y}, rig.laser_planes[laser]);
  if (!x) return false;
  const TurntableParams& tt = *rig.turntable;
  const cv::Vec3d up = TableUp(tt);
  const cv::Vec3d axis = tt.axis_direction_in_cam / cv::norm(tt.axis_direction_in_cam);
  const cv::Vec3d rel = *x - tt.axis_point_in_cam_mm;
  const double h = up.dot(rel) - roi.table_height_mm;
  return h > roi.min_height_mm && h < roi.max_height_mm && cv::norm(rel - axis * axis.dot(rel)) < roi.radius_mm;
}

TEST(FramesRoi, BoundsHoldEveryPixelThatSeesTheRoi) {
  const sim::VirtualTurntable tt = sim::MakeVirtualTurntable();
  const Rig& rig = tt.rig;
  for (const double radius : {80.0, 40.0, 15.0}) {
    for (const double max_height : {300.0, 60.0}) {
      for (int laser = 0; laser < 2; ++laser) {
        RoiOptions roi;
        roi.radius_mm = radius;
        roi.max_height_mm = max_height;
        const cv::Rect bounds = RoiImageBounds(rig, laser, roi, 0);
        int seen = 0, outside = 0;
        cv::Rect tight;  // bounding box of the pixels that see the ROI
        for (int v = 0; v < rig.camera.image_height; v += 2) {
          for (int u = 0; u < rig.camera.image_width; u += 2) {
            if (!PixelSeesRoi(rig, laser, roi, u, v)) continue;
            ++seen;
            tight |= cv::Rect(u, v, 1, 1);
            if (!bounds.contains(cv::Point(u, v))) ++outside;
          }
        }
        const double share = bounds.area() / static_cast<double>(rig.camera.image_width * rig.camera.image_height);
        std::printf("radius %.0f mm, height < %.0f mm, laser %d: bounds %dx%d at (%d, %d) = %.1f %% of the image; "
                    "pixels seeing the ROI span %dx%d at (%d, %d); %d of %d outside the bounds\n",
                    radius, max_height, laser, bounds.width, bounds.height, bounds.x, bounds.y, 100 * share,
                    tight.width, tight.height, tight.x, tight.y, outside, seen);
        EXPECT_GT(seen, 100);
        EXPECT_EQ(outside, 0);
        // Tight when the region lies inside the image: no more than 3 px beyond the pixels that
        // see the ROI (sampled every 2 px). A region reaching above the image is bounded by its
        // whole projection, which may be wider than its visible part.
        if (max_height > 100) continue;
        EXPECT_LE(tight.x - bounds.x, 3);
        EXPECT_LE(tight.y - bounds.y, 3);
        EXPECT_LE(bounds.br().x - tight.br().x, 3);
        EXPECT_LE(bounds.br().y - tight.br().y, 3);
      }
    }
  }
  RoiOptions off;
  off.enabled = false;
  EXPECT_EQ(RoiImageBounds(rig, 0, off, 0), cv::Rect(0, 0, rig.camera.image_width, rig.camera.image_height));
  // A ROI the plane misses: laser 0's plane passes near the axis, a thin cylinder far above
  // the image still yields an empty or off-image rectangle, and no points.
  RoiOptions high;
  high.min_height_mm = 1000;
  high.max_height_mm = 1001;
  const cv::Rect none = RoiImageBounds(rig, 0, high, 0);
  EXPECT_TRUE(none.empty()) << none;
}

TEST(FramesRoi, CropChangesNoPointOfTheVirtualScan) {
  const sim::VirtualTurntable tt = sim::MakeVirtualTurntable();
  size_t points = 0;
  for (int k = 0; k < tt.options.num_frames; k += 17) {
    for (int laser = 0; laser < 2; ++laser) {
      const cv::Mat img = sim::RenderTurntableFrame(tt, k, laser, sim::RealisticTurntableImaging());
      FrameOptions cropped, full;
      full.roi.crop_image = false;
      const auto a = ProcessFrame(img, {}, tt.rig, laser, k, cropped);
      const auto b = ProcessFrame(img, {}, tt.rig, laser, k, full);
      ASSERT_EQ(a.size(), b.size()) << "frame " << k << " laser " << laser;
      for (size_t i = 0; i < a.size(); ++i) {
        EXPECT_EQ(a[i].pixel, b[i].pixel);
        EXPECT_EQ(a[i].point_in_object_mm, b[i].point_in_object_mm);
      }
      points += a.size();
    }
  }
  std::printf("%zu points identical with and without the crop\n", points);
  EXPECT_GT(points, 1500u);
}


// True outward normal of the object at an object-frame point (central differences of the
// analytic signed distance).
cv::Vec3d TrueNormal(const sim::VirtualTurntable& tt, const cv::Vec3d& p) {
  const double h = 1e-3;
  cv::Vec3d g;
  for (int a = 0; a < 3; ++a) {
    cv::Vec3d e(0, 0, 0);
    e[a] = h;
    g[a] = (tt.SignedDistanceToObjectMm(p + e) - tt.SignedDistanceToObjectMm(p - e)) / (2 * h);
  }
  return g / cv::norm(g);
}

// The renderer's laser-off shading of the object (sim/turntable_render.cc): albedo x light x
// (0.25 + 0.75 |cos(normal, view ray)|), RGB 0-255.
cv::Vec3d ExpectedRgb(const sim::VirtualTurntable& tt, const ScanPoint& p) {
  const cv::Vec3d albedo(0.82, 0.78, 0.72);
  const double light = sim::RealisticTurntableImaging().light;
  const cv::Vec3d x(p.point_in_object_mm);
  const cv::Vec3d view = (x - cv::Vec3d(p.camera_in_object_mm)) / cv::norm(x - cv::Vec3d(p.camera_in_object_mm));
  const double cosv = std::abs(TrueNormal(tt, x).dot(view));
  return albedo * (light * (0.25 + 0.75 * cosv));
}

struct ColourErrors {
  double median = 0, p95 = 0, max = 0;
  double within_8 = 0;  // share of points with every channel within 8 levels
};

ColourErrors CompareColours(const sim::VirtualTurntable& tt, const std::vector<ScanPoint>& pts) {
  std::vector<double> worst_channel;
  size_t ok = 0;
  for (const ScanPoint& p : pts) {
    const cv::Vec3d expected = ExpectedRgb(tt, p);
    double e = 0;
    for (int c = 0; c < 3; ++c) e = std::max(e, std::abs(p.color_rgb[c] - expected[c]));
    worst_channel.push_back(e);
    ok += e <= 8.0;
  }
  ColourErrors r;
  if (pts.empty()) return r;
  std::sort(worst_channel.begin(), worst_channel.end());
  r.median = worst_channel[worst_channel.size() / 2];
  r.p95 = worst_channel[static_cast<size_t>(0.95 * (worst_channel.size() - 1))];
  r.max = worst_channel.back();
  r.within_8 = ok / static_cast<double>(pts.size());
  return r;
}

TEST(FramesColour, LaserOffFramesGiveTheObjectsRenderedColour) {
  sim::VirtualTurntableOptions vo;
  vo.num_frames = 36;  // 10 degrees per frame: enough views, a quick render
  const sim::VirtualTurntable tt = sim::MakeVirtualTurntable(vo);
  std::vector<cv::Mat> laser(vo.num_frames), colour(vo.num_frames);
  cv::parallel_for_(cv::Range(0, vo.num_frames), [&](const cv::Range& r) {
    for (int k = r.start; k < r.end; ++k) {
      laser[k] = sim::RenderTurntableFrame(tt, k, 0, sim::RealisticTurntableImaging());
      colour[k] = sim::RenderTurntableFrame(tt, k, -1, sim::RealisticTurntableImaging());
    }
  });
  ScanOptions options;
  options.points_only = true;
  const ScanResult r = ScanFromImages(laser, colour, tt.rig, options);
  const ColourErrors raw = CompareColours(tt, r.points);
  // Merged points: each is a kept raw point (no grid), found by position.
  PointIndex index([&] {
    std::vector<cv::Vec3f> xyz;
    for (const auto& p : r.points) xyz.push_back(p.point_in_object_mm);
    return xyz;
  }());
  const auto nn = index.Nearest(r.cloud.points_mm, 1);
  std::vector<ScanPoint> merged;
  size_t colour_kept = 0;
  for (size_t i = 0; i < nn.size(); ++i) {
    ScanPoint p = r.points[nn[i][0]];
    colour_kept += p.color_rgb == r.cloud.colors_rgb[i];
    p.color_rgb = r.cloud.colors_rgb[i];
    merged.push_back(p);
  }
  const ColourErrors m = CompareColours(tt, merged);
  std::printf("colour vs rendered albedo x shading (worst channel, 0-255): %zu points median %.1f, p95 %.1f, "
              "max %.1f, %.1f %% within 8 levels; %zu merged: median %.1f, p95 %.1f, max %.1f, %.1f %% within 8\n",
              r.points.size(), raw.median, raw.p95, raw.max, 100 * raw.within_8, merged.size(), m.median, m.p95,
              m.max, 100 * m.within_8);
  EXPECT_GT(merged.size(), 3000u);
  EXPECT_EQ(colour_kept, merged.size());
  EXPECT_LT(m.median, 4.0);
  EXPECT_LT(m.p95, 10.0);
  EXPECT_GT(m.within_8, 0.9);
  // The check can fail: colour taken from the laser frames themselves (dark room, red line).
  const ScanResult wrong = ScanFromImages(laser, laser, tt.rig, options);
  const ColourErrors w = CompareColours(tt, wrong.points);
  std::printf("laser frames as colour: median %.1f levels\n", w.median);
  EXPECT_GT(w.median, 40.0);
  // Without colour frames points are grey (200, 200, 200), as documented.
  const ScanResult none = ScanFromImages(laser, {}, tt.rig, options);
  ASSERT_FALSE(none.points.empty());
  EXPECT_EQ(none.points.front().color_rgb, cv::Vec3b(200, 200, 200));
}

// A scan with stale frames: file i shows table position i, except the listed files, which
// repeat the previous file's view (an exact copy, or a new capture of the same view with fresh
// sensor noise and JPEG).
struct StaleScan {
  std::vector<cv::Mat> frames;
  std::vector<int> stale;
};

StaleScan RenderStaleScan(const sim::VirtualTurntable& tt, const std::vector<int>& exact_copies,
                          const std::vector<int>& recaptured) {
  StaleScan s;
  const int n = tt.options.num_frames;
  s.frames.resize(n);
  std::vector<int> shows(n);
  for (int k = 0; k < n; ++k) shows[k] = k;
  for (int k : exact_copies) shows[k] = shows[k - 1];
  for (int k : recaptured) shows[k] = shows[k - 1];
  cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& r) {
    for (int k = r.start; k < r.end; ++k) {
      if (std::find(exact_copies.begin(), exact_copies.end(), k) != exact_copies.end()) continue;
      sim::TurntableImaging im = sim::RealisticTurntableImaging();
      if (shows[k] != k) im.seed = 1000 + k;  // same view, new noise
      s.frames[k] = sim::RenderTurntableFrame(tt, shows[k], 0, im);
    }
  });
  for (int k : exact_copies) s.frames[k] = s.frames[k - 1].clone();
  s.stale = exact_copies;
  s.stale.insert(s.stale.end(), recaptured.begin(), recaptured.end());
  std::sort(s.stale.begin(), s.stale.end());
  return s;
}

double CloudRms(const sim::VirtualTurntable& tt, const std::vector<cv::Vec3f>& pts) {
  double s = 0;
  for (const auto& p : pts) s += std::pow(tt.SignedDistanceToObjectMm(cv::Vec3d(p)), 2);
  return std::sqrt(s / std::max<size_t>(1, pts.size()));
}

TEST(FramesRepeated, StaleFramesAreFoundAndSkipped) {
  sim::VirtualTurntableOptions vo;
  vo.num_frames = 40;
  const sim::VirtualTurntable tt = sim::MakeVirtualTurntable(vo);
  // File 6 is a byte copy of 5; 16 and 31-32 are new captures of the views of 15 and 30.
  const StaleScan scan = RenderStaleScan(tt, {6}, {16, 31, 32});
  ScanOptions options;
  options.points_only = true;
  const ScanResult r = ScanFromImages(scan.frames, {}, tt.rig, options);
  std::printf("line shift against the previous frame (px):");
  std::vector<double> genuine;
  for (size_t j = 0; j < r.frame_shift_px.size(); ++j) {
    if (!std::isfinite(r.frame_shift_px[j])) continue;
    const bool stale = std::find(scan.stale.begin(), scan.stale.end(), static_cast<int>(j)) != scan.stale.end();
    if (stale) std::printf(" [stale %zu: %.3f]", j, r.frame_shift_px[j]);
    else genuine.push_back(r.frame_shift_px[j]);
  }
  std::sort(genuine.begin(), genuine.end());
  ASSERT_FALSE(genuine.empty());
  std::printf("; genuine frames: min %.3f, median %.3f; %zu of %zu frames with too few common rows to decide\n",
              genuine.front(), genuine[genuine.size() / 2],
              static_cast<size_t>(std::count_if(r.frame_shift_px.begin(), r.frame_shift_px.end(),
                                                [](double x) { return !std::isfinite(x); })),
              r.frame_shift_px.size());
  std::printf("repeated frames found:");
  for (int f : r.repeated_frames) std::printf(" %d", f);
  std::printf("\n");
  EXPECT_EQ(r.repeated_frames, scan.stale);
  EXPECT_EQ(r.frames_used, vo.num_frames - static_cast<int>(scan.stale.size()));
  for (const ScanPoint& p : r.points) {
    EXPECT_EQ(std::find(scan.stale.begin(), scan.stale.end(), p.frame), scan.stale.end()) << p.frame;
  }
  // Kept, the stale frames put the object at the wrong angle (10 degrees off).
  ScanOptions keep = options;
  keep.repeats.skip = false;
  const ScanResult k = ScanFromImages(scan.frames, {}, tt.rig, keep);
  EXPECT_EQ(k.repeated_frames, scan.stale);
  EXPECT_EQ(k.frames_used, vo.num_frames);
  const double rms_skip = CloudRms(tt, r.cloud.points_mm), rms_keep = CloudRms(tt, k.cloud.points_mm);
  std::printf("merged points RMS: %.3f mm with the repeats skipped, %.3f mm with them kept\n", rms_skip, rms_keep);
  EXPECT_LT(rms_skip, 0.3);
  EXPECT_GT(rms_keep, 1.5 * rms_skip);
  // Detection off: nothing reported.
  ScanOptions off = options;
  off.repeats.detect = false;
  EXPECT_TRUE(ScanFromImages(scan.frames, {}, tt.rig, off).repeated_frames.empty());
  EXPECT_TRUE(ScanReportJson(r).find("\"repeated_frames\": [6, 16, 31, 32]") != std::string::npos)
      << ScanReportJson(r);
}

TEST(FramesRepeated, NoFalseRepeatsOnAnObjectThatLooksTheSameAtEveryAngle) {
  // A vertical capsule centred on the axis: every frame shows the same line (shifts at the noise
  // level), so no frame may be taken for a repeat; and the off-axis default object's 120-frame
  // scan has none either.
  sim::VirtualTurntableOptions vo;
  vo.num_frames = 24;
  vo.object = sim::Capsule{{0.0, 0.0, 16.0}, {0.0, 0.0, 60.0}, 15.0};
  const sim::VirtualTurntable tt = sim::MakeVirtualTurntable(vo);
  std::vector<cv::Mat> frames(vo.num_frames);
  cv::parallel_for_(cv::Range(0, vo.num_frames), [&](const cv::Range& r) {
    for (int k = r.start; k < r.end; ++k) frames[k] = sim::RenderTurntableFrame(tt, k, 0, sim::RealisticTurntableImaging());
  });
  ScanOptions options;
  options.points_only = true;
  const ScanResult r = ScanFromImages(frames, {}, tt.rig, options);
  std::vector<double> shifts;
  for (double x : r.frame_shift_px) {
    if (std::isfinite(x)) shifts.push_back(x);
  }
  std::sort(shifts.begin(), shifts.end());
  ASSERT_FALSE(shifts.empty());
  std::printf("centred capsule: shifts %.3f-%.3f px (median %.3f), %zu repeats reported, RMS %.3f mm\n",
              shifts.front(), shifts.back(), shifts[shifts.size() / 2], r.repeated_frames.size(),
              CloudRms(tt, r.cloud.points_mm));
  EXPECT_LT(shifts[shifts.size() / 2], 0.1);  // the case the typical-shift test is for
  EXPECT_TRUE(r.repeated_frames.empty());
  EXPECT_EQ(r.frames_used, vo.num_frames);
}

TEST(FramesRepeated, FabscanFramesDocumentedAsRepeatsShiftLeast) {
  // ../shared/data/fabscanpi/README.md: in 1_1 frames 000 and 001 are the same and 029-032
  // repeat. They are new captures (different bytes, real sensor noise), so their line moves by
  // noise, not by zero. Measured, full resolution, ROI radius 68 mm (bust only).
  namespace fs = std::filesystem;
  const fs::path data = fs::path(LASERSNAP_SHARED_DATA_DIR) / "fabscanpi";
  std::ifstream in(data / "config" / "dummy.config.2021-02-17_39d360d.json", std::ios::binary);
  ASSERT_TRUE(in.good());
  std::stringstream text;
  text << in.rdbuf();
  FabscanImportOptions import;
  import.frames_per_turn = 100;
  const Rig rig = RigFromFabscanJson(text.str(), "dummy.config.2021-02-17_39d360d.json", import);
  ScanOptions o;
  o.points_only = true;
  o.frame.undistort = false;
  o.frame.line.threshold = 30;
  o.frame.roi.radius_mm = 68.0;
  o.frame.roi.max_height_mm = 250.0;
  o.lasers = {LaserView{0, 616, 0}};
  // Limits for such a camera: 0.3 px and a tenth of typical (one scan: the shifts do not
  // depend on the limits).
  o.repeats.max_shift_px = 0.3;
  o.repeats.typical_share = 0.1;
  const ScanResult r = ScanFromFiles(ListFrameFiles(data / "1_1", "frames"), {}, rig, o);
  std::vector<std::pair<double, int>> by_shift;
  for (size_t j = 0; j < r.frame_shift_px.size(); ++j) {
    if (std::isfinite(r.frame_shift_px[j])) by_shift.emplace_back(r.frame_shift_px[j], static_cast<int>(j));
  }
  ASSERT_GT(by_shift.size(), 90u);
  std::sort(by_shift.begin(), by_shift.end());
  const double typical = by_shift[by_shift.size() / 2].first;
  std::printf("FabScanPi 1_1: typical shift %.3f px; smallest:", typical);
  for (int i = 0; i < 5; ++i) std::printf(" frame %d %.3f px (%.3f of typical);", by_shift[i].second, by_shift[i].first, by_shift[i].first / typical);
  std::printf(" frame 30: %.3f px\n", r.frame_shift_px[30]);
  // The three smallest shifts are documented repeats (1, 31, 32), each about a tenth of
  // typical (measured 0.080, 0.096, 0.100; the next, frame 56, 0.115).
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(by_shift[i].second == 1 || (by_shift[i].second >= 29 && by_shift[i].second <= 32)) << by_shift[i].second;
    EXPECT_LT(by_shift[i].first, 0.11 * typical);
  }
  // The defaults (0.1 px, a quarter of typical) are for stale copies; real re-captures at
  // this resolution move by 0.2-0.25 px, so the defaults leave every frame of this scan.
  EXPECT_GT(by_shift.front().first, RepeatedFrameOptions{}.max_shift_px);
  std::printf("relaxed limits report:");
  for (int f : r.repeated_frames) std::printf(" %d", f);
  std::printf("\n");
  EXPECT_GE(r.repeated_frames.size(), 2u);
  for (int f : r.repeated_frames) EXPECT_TRUE(f == 1 || (f >= 29 && f <= 32)) << f;
}

}  // namespace
}  // namespace lasersnap::turntable
