// Paper section 3.1, Eq. (1)-(3): labelled line pixels to 3D points in the camera frame.
#include <algorithm>
#include <cmath>
#include <vector>

#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"
#include "lasersnap/core/reconstruction.h"

namespace lasersnap {

void TriangulationOptions::Check() const {
  if (sample_step_px < 0 || sample_step_px > 200) ThrowUsage("--sample-step must be 1 to 200 px, or 0 for automatic");
  if (!(min_depth_mm > 0) || !(max_depth_mm > min_depth_mm)) ThrowUsage("invalid depth limits");
  if (!(min_profile_symmetry >= 0 && min_profile_symmetry <= 1)) ThrowUsage("profile symmetry must be in [0, 1]");
  if (!(min_cut_end_width_ratio >= 0 && min_cut_end_width_ratio <= 1)) ThrowUsage("cut end width ratio must be in [0, 1]");
}

namespace {
// The peaks [first, last) of a segment between its cut ends. Where the lit part of a line
// ends at an occluder's edge (the face's line above the lips' or the nose's laser shadow), the
// occluder takes the lower part of the beam: the light left is narrower (at 1600 px 3 px of
// the line's 5.5) and its centre sits above the plane's, up to 2 mm of depth. Such peaks are
// flagged by the gap below them and are narrower than the line around them. Measured on the
// clean head at 1600 px, before: samples narrower than 0.9 of their neighbours' median width
// were 2.2 % of them and carried 80 % of the squared depth error. Dropping them before the
// cleanup let hole filling bridge where the bent ends had kept it off (a cheek's rim,
// realistic head at 640 px, seed 27: > 4 mm 0.17 -> 0.20 %); so they only leave the mesh.
// Ratios 0.8 / 0.9: clean head RMS at 1600 px 0.108 -> 0.101 / 0.090 mm.
constexpr int kCutEndWindowAt640 = 12;
void BetweenCutEnds(const Segment& s, int half_window, double min_ratio, size_t* first, size_t* last) {
  *first = 0;
  *last = s.peaks.size();
  if (min_ratio <= 0 || s.peaks.size() < 3) return;
  std::vector<float> widths;
  auto cut = [&](size_t k) {
    const LinePeak& q = s.peaks[k];
    if (!(q.shadow_below || q.rim_below || q.flank_below)) return false;
    widths.clear();
    for (size_t j = k; j-- > 0 && s.peaks[j].u >= q.u - half_window;) widths.push_back(s.peaks[j].width_px);
    for (size_t j = k; j < s.peaks.size() && s.peaks[j].u <= q.u + half_window; ++j) widths.push_back(s.peaks[j].width_px);
    std::nth_element(widths.begin(), widths.begin() + widths.size() / 2, widths.end());
    return q.width_px < min_ratio * widths[widths.size() / 2];
  };
  while (*first < *last && cut(*first)) ++*first;
  while (*last > *first && cut(*last - 1)) --*last;
}
}  // namespace

bool IsSampledSegment(const Segment& segment, const Rig& rig) {
  return rig.raster && segment.line_id >= 0 && segment.line_id < static_cast<int>(rig.raster->elevation_angles_deg.size());
}

int SampleStepPx(const TriangulationOptions& options, const Rig& rig) {
  return options.sample_step_px > 0 ? options.sample_step_px
                                    : std::max(1, static_cast<int>(std::lround(2.0 * rig.camera.image_width / 640.0)));
}

bool IsSampledPeak(const LinePeak& p, int step_px, const TriangulationOptions& options) {
  // Columns on a global grid, so neighbouring lines are sampled at the same u.
  // A lopsided profile is a line cut by an occlusion edge (the lower lip's contour runs
  // along line 51 of the head, hiding its upper half) or leaning on a neighbour: its
  // centre is off the line's by up to half a pixel, 1.4 mm of depth there. Measured
  // (0.4/0.5/0.6/0.7): clean head inlier RMS 0.103 -> 0.092/0.088/0.084/0.083 mm,
  // coverage -0.1/-0.1/-0.3/-0.4 %; sphere, pot and planes lose at most 0.3 % at 0.5.
  return p.u % step_px == 0 && p.symmetry >= static_cast<float>(options.min_profile_symmetry);
}

std::vector<Sample3D> TriangulateSegments(const std::vector<Segment>& segments, const Rig& rig,
                                          const TriangulationOptions& options) {
  options.Check();
  if (!rig.raster) ThrowBadInput("rig has no 'raster' section");
  const RasterParams& raster = *rig.raster;
  const int step = SampleStepPx(options, rig);
  std::vector<cv::Point2d> pixels;
  std::vector<std::pair<int, int>> owner;  // segment, line id
  std::vector<char> tracked, cut_end;
  const int half_window = static_cast<int>(std::lround(kCutEndWindowAt640 * rig.camera.image_width / 640.0));
  for (size_t si = 0; si < segments.size(); ++si) {
    const Segment& s = segments[si];
    if (!IsSampledSegment(s, rig)) continue;
    size_t first = 0, last = 0;
    BetweenCutEnds(s, half_window, options.min_cut_end_width_ratio, &first, &last);
    for (size_t k = 0; k < s.peaks.size(); ++k) {
      const LinePeak& p = s.peaks[k];
      if (!IsSampledPeak(p, step, options)) continue;
      pixels.emplace_back(p.u, p.v);
      owner.emplace_back(static_cast<int>(si), s.line_id);
      tracked.push_back(p.tracked);
      cut_end.push_back(k < first || k >= last);
    }
  }
  const std::vector<cv::Point2d> normalized = UndistortToNormalized(pixels, rig.camera);
  std::vector<double> theta_rad(raster.elevation_angles_deg.size());
  for (size_t i = 0; i < theta_rad.size(); ++i) theta_rad[i] = raster.elevation_angles_deg[i] * CV_PI / 180.0;
  std::vector<Sample3D> samples;
  samples.reserve(pixels.size());
  for (size_t i = 0; i < pixels.size(); ++i) {
    const cv::Vec3d p = RasterPointInCam({normalized[i].x, normalized[i].y}, theta_rad[owner[i].second],
                                         raster.baseline_d_mm, raster.offset_a_mm);
    if (!(p[2] >= options.min_depth_mm && p[2] <= options.max_depth_mm)) continue;
    Sample3D s;
    s.point_in_cam_mm = cv::Vec3f(p);
    s.pixel = cv::Vec2f(static_cast<float>(pixels[i].x), static_cast<float>(pixels[i].y));
    s.line_id = owner[i].second;
    s.segment = owner[i].first;
    s.tracked = tracked[i];
    s.cut_end = cut_end[i];
    samples.push_back(s);
  }
  return samples;
}

}  // namespace lasersnap
