// Paper section 4.3.1: fill gaps of each line by interpolating it in 3D. Beyond the paper: the
// gap length is bounded (in pixels and mm), ends whose depths differ a lot (an occlusion edge,
// not a hole) are not bridged, and gaps that run to the edge of a line are left open (Figure 12's
// eyebrow case: never a wild extrapolation), nor where other lines cross the bridge's place (a
// nearer surface hid the line there) or a nearer surface lies right under it (its top flank).
#include <algorithm>
#include <cmath>
#include <map>

#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"
#include "lasersnap/core/reconstruction.h"

namespace lasersnap {

void HoleFillOptions::Check() const {
  if (!(max_gap_px > 0) || !(max_gap_px_when_lines_lost > 0) || !(max_gap_mm > 0) || !(max_depth_step_ratio > 0) ||
      !(max_row_mismatch_px > 0) || min_end_run_samples < 1 || !(min_texture_ratio >= 0 && min_texture_ratio < 1) ||
      !(min_texture_ratio_when_lines_lost >= 0 && min_texture_ratio_when_lines_lost < 1)) {
    ThrowUsage("hole filling limits must be positive");
  }
}

namespace {
// A sample nearer than the bridge by this share of its depth is on another surface.
constexpr double kOccluderDepthStep = 0.03;

// Cubic Hermite between p1 and p2 with tangents (per unit t) m1, m2.
cv::Vec3d Hermite(const cv::Vec3d& p1, const cv::Vec3d& m1, const cv::Vec3d& p2, const cv::Vec3d& m2,
                  double t) {
  const double t2 = t * t, t3 = t2 * t;
  return (2 * t3 - 3 * t2 + 1) * p1 + (t3 - 2 * t2 + t) * m1 + (-2 * t3 + 3 * t2) * p2 + (t3 - t2) * m2;
}
}  // namespace

std::vector<Sample3D> FillHoles(const std::vector<Sample3D>& samples, const Rig& rig,
                                const HoleFillOptions& options, const std::vector<cv::Point2f>& unplaced_peaks,
                                const std::vector<cv::Point2f>& occupied_peaks, const cv::Mat& texture_bgr) {
  options.Check();
  std::vector<Sample3D> filled;
  if (!options.enabled || samples.empty()) return filled;
  std::map<int, std::vector<const Sample3D*>> lines;
  for (const Sample3D& s : samples) lines[s.line_id].push_back(&s);
  // The sampling step along lines: the most common u difference.
  std::map<int, int> step_count;
  for (auto& [id, pts] : lines) {
    std::sort(pts.begin(), pts.end(), [](const Sample3D* a, const Sample3D* b) { return a->pixel[0] < b->pixel[0]; });
    for (size_t k = 0; k + 1 < pts.size(); ++k) {
      const int du = static_cast<int>(std::lround(pts[k + 1]->pixel[0] - pts[k]->pixel[0]));
      if (du > 0 && du < 64) ++step_count[du];
    }
  }
  if (step_count.empty()) return filled;
  const int step = std::max_element(step_count.begin(), step_count.end(),
                                    [](const auto& a, const auto& b) { return a.second < b.second; })->first;
  std::vector<cv::Point3d> new_points;
  std::vector<int> new_ids;
  // One per bridged gap: its range of new_points, and the samples either side.
  struct Gap {
    size_t first, last;
    const Sample3D* a;
    const Sample3D* b;
  };
  std::vector<Gap> gaps;
  // Samples consecutive along a line (at most 1.5 sampling steps apart) form a run.
  auto consecutive = [&](const Sample3D* x, const Sample3D* y) { return std::abs(y->pixel[0] - x->pixel[0]) <= 1.5 * step; };
  std::vector<int> run_before, run_after;  // run length ending at / starting at each sample
  for (auto& [id, pts] : lines) {
    const size_t n = pts.size();
    run_before.assign(n, 1);
    run_after.assign(n, 1);
    for (size_t k = 1; k < n; ++k) {
      if (consecutive(pts[k - 1], pts[k])) run_before[k] = run_before[k - 1] + 1;
    }
    for (size_t k = n - 1; k-- > 0;) {
      if (consecutive(pts[k], pts[k + 1])) run_after[k] = run_after[k + 1] + 1;
    }
    for (size_t k = 0; k + 1 < n; ++k) {
      const Sample3D& a = *pts[k];
      const Sample3D& b = *pts[k + 1];
      const double du = b.pixel[0] - a.pixel[0];
      if (consecutive(&a, &b) || du > options.max_gap_px) continue;
      if (run_before[k] < options.min_end_run_samples || run_after[k + 1] < options.min_end_run_samples) continue;
      const cv::Vec3d pa(a.point_in_cam_mm), pb(b.point_in_cam_mm);
      if (cv::norm(pb - pa) > options.max_gap_mm) continue;
      if (std::abs(pb[2] - pa[2]) > options.max_depth_step_ratio * 0.5 * (pa[2] + pb[2])) continue;
      // Tangents from a baseline of several samples outside the gap (per unit t over the gap):
      // a two-sample difference would amplify centre noise by gap/step. Linear where a side
      // has too few samples.
      cv::Vec3d ma = pb - pa, mb = pb - pa;
      constexpr size_t kBaseline = 8;
      // The row where each side's course (its image slope over the baseline) meets the other
      // end. Where a side has fewer samples within the baseline's reach (a short run, or the
      // cleanup took samples out of it), its course from its run of consecutive samples, if at
      // least kMinCourseSamples long: without it a bridge across an occlusion edge went unchecked
      // (realistic head, seed 22: line 41 bridged 11 rows up across a cheek's rim).
      constexpr size_t kMinCourseSamples = 4;
      const double reach = 1.5 * kBaseline * step;
      // A short baseline's slope is noisier: its course's row at the far end may be off by about
      // a pixel of centre noise times the gap over the baseline, on top of the tolerance.
      constexpr double kShortCourseNoisePx = 1.0;
      double row_mismatch = 0.0;  // beyond a short course's noise
      // Side dir (-1 before the gap, from a; +1 after it, from b): its course from the farthest
      // of kBaseline samples within reach, or from its own run where it has fewer.
      auto check_course = [&](int dir, const Sample3D& end, const Sample3D& other, cv::Vec3d* tangent) {
        const size_t at = dir < 0 ? k : k + 1;
        size_t n = std::min(kBaseline, dir < 0 ? at : pts.size() - 1 - at);
        auto far = [&](size_t m) -> const Sample3D& { return *pts[dir < 0 ? at - m : at + m]; };
        while (n > 0 && std::abs(far(n).pixel[0] - end.pixel[0]) > reach) --n;
        if (n < kBaseline) n = std::min(n, static_cast<size_t>((dir < 0 ? run_before[k] : run_after[k + 1]) - 1));
        const Sample3D& baseline_end = far(n);
        const double d = std::abs(end.pixel[0] - baseline_end.pixel[0]);
        if (n + 1 < kMinCourseSamples || !(d > 0)) return;
        const double mismatch = std::abs(end.pixel[1] + (end.pixel[1] - baseline_end.pixel[1]) * (du / d) - other.pixel[1]);
        if (n == kBaseline) {
          // Per unit t over the gap, pointing from a to b.
          *tangent = (cv::Vec3d(end.point_in_cam_mm) - cv::Vec3d(baseline_end.point_in_cam_mm)) * (-dir * du / d);
          row_mismatch = std::max(row_mismatch, mismatch);
        } else {
          row_mismatch = std::max(row_mismatch, mismatch - kShortCourseNoisePx * du / d);
        }
      };
      check_course(-1, a, b, &ma);
      check_course(+1, b, a, &mb);
      if (row_mismatch > options.max_row_mismatch_px + 0.04 * du) continue;
      const size_t first = new_points.size();
      for (double u = a.pixel[0] + step; u < b.pixel[0] - 0.5 * step; u += step) {
        const double t = (u - a.pixel[0]) / du;
        new_points.push_back(cv::Point3d(Hermite(pa, ma, pb, mb, t)));
        new_ids.push_back(id);
      }
      if (new_points.size() > first) {
        gaps.push_back({first, new_points.size(), &a, &b});
      }
    }
  }
  const std::vector<cv::Point2d> pixels = ProjectToPixels(new_points, rig.camera);
  // Beyond the paper: a gap is bridged only where the line's place in the image is free. Where
  // a nearer surface hid the line (a nose, lips, a cheek), that surface's own lines lie across
  // the bridge: the other lines' samples in the bridge's columns must stay on their sides of it
  // (lower ids above, higher ids below) and off its row by half a spacing. Measured on the
  // realistic head: 23 % of the filled samples were more than 4 mm off, bridging in front of
  // or behind the nose and lips.
  std::vector<char> keep(new_points.size(), 1);
  // The texture along each bridge against its ends (the mean of the colour channels over 3x3
  // pixels): where it dips, the bridge crosses something else, like a nose's dark underside.
  if (options.min_texture_ratio > 0 && !texture_bgr.empty() && texture_bgr.type() == CV_8UC3) {
    auto level_at = [&](double u, double v) {
      const int c = std::clamp(static_cast<int>(std::lround(u)), 1, texture_bgr.cols - 2);
      const int r = std::clamp(static_cast<int>(std::lround(v)), 1, texture_bgr.rows - 2);
      int sum = 0;
      for (int dr = -1; dr <= 1; ++dr) {
        const cv::Vec3b* row = texture_bgr.ptr<cv::Vec3b>(r + dr);
        for (int dc = -1; dc <= 1; ++dc) sum += row[c + dc][0] + row[c + dc][1] + row[c + dc][2];
      }
      return sum / 27.0;
    };
    for (const auto& [first, last, a, b] : gaps) {
      const double ends = std::min(level_at(a->pixel[0], a->pixel[1]), level_at(b->pixel[0], b->pixel[1]));
      for (size_t i = first; i < last; ++i) {
        if (level_at(pixels[i].x, pixels[i].y) < options.min_texture_ratio * ends) {
          std::fill(keep.begin() + first, keep.begin() + last, 0);
          break;
        }
      }
    }
  }
  if (options.require_free_place && !gaps.empty()) {
    // Measured samples by column bucket (the sampling step), and the median line spacing there.
    const int num_buckets = static_cast<int>(std::lround(rig.camera.image_width / static_cast<double>(step))) + 2;
    std::vector<std::vector<const Sample3D*>> bucket(std::max(1, num_buckets));
    auto bucket_of = [&](double u) { return std::clamp(static_cast<int>(std::lround(u / step)), 0, static_cast<int>(bucket.size()) - 1); };
    for (const Sample3D& m : samples) bucket[bucket_of(m.pixel[0])].push_back(&m);
    std::vector<float> spacings;
    for (auto& b : bucket) {
      std::sort(b.begin(), b.end(), [](const Sample3D* x, const Sample3D* y) { return x->pixel[1] < y->pixel[1]; });
      for (size_t k = 0; k + 1 < b.size(); ++k) {
        if (b[k + 1]->line_id == b[k]->line_id + 1) spacings.push_back(b[k + 1]->pixel[1] - b[k]->pixel[1]);
      }
    }
    float half_spacing = 2.0f;
    if (!spacings.empty()) {
      std::nth_element(spacings.begin(), spacings.begin() + spacings.size() / 2, spacings.end());
      half_spacing = 0.5f * spacings[spacings.size() / 2];
    }
    std::vector<std::vector<float>> unplaced_rows(bucket.size()), occupied_rows(bucket.size());
    for (const cv::Point2f& p : unplaced_peaks) unplaced_rows[bucket_of(p.x)].push_back(p.y);
    for (const cv::Point2f& p : occupied_peaks) occupied_rows[bucket_of(p.x)].push_back(p.y);
    // Whether peaks (rows by bucket) lie within `radius` rows of the bridge first..last in a third
    // of its samples or more.
    auto held_by = [&](const std::vector<std::vector<float>>& rows_of, float radius, size_t first, size_t last) {
      size_t near = 0;
      for (size_t i = first; i < last; ++i) {
        const auto& rows = rows_of[bucket_of(pixels[i].x)];
        near += std::any_of(rows.begin(), rows.end(), [&](float v) { return std::abs(v - pixels[i].y) < radius; });
      }
      return 3 * near >= last - first;
    };
    for (const Gap& gap : gaps) {
      const size_t first = gap.first, last = gap.last;
      // A line labelling could not place, running along the bridge within a spacing of it in a
      // third of its columns, is the gap's own line more likely than a hole: on the clean head
      // the lips' lines were dropped, and line 44 was bridged 44 px across the face 5 px above
      // its own unplaced course on the upper lip (1.4 mm RMS, a third of the head's squared
      // error).
      bool free = unplaced_peaks.empty() || !held_by(unplaced_rows, 2 * half_spacing, first, last);
      // Lines seen there whose ids the labelling left open hold the place: a bridge through them
      // would lay this line over theirs. On the harsh head at noise seed 4, the cheeks' lines
      // 22-40 were bridged straight across the nose, whose own lines were dropped: 119 filled
      // samples 8-30 mm behind it.
      if (free && !occupied_peaks.empty()) free = !held_by(occupied_rows, half_spacing, first, last);
      for (size_t i = first; i < last && free; ++i) {
        const float u = static_cast<float>(pixels[i].x), v = static_cast<float>(pixels[i].y);
        // The nearest sample below the bridge in its column: on a nearer surface, the
        // bridge lies across that surface's top. The camera, above the source, sees the top
        // flank the laser leaves dark; the line was cut by the laser shadow the surface casts
        // up onto the farther one, and the bridge would lay the farther surface over the
        // nearer one's flank. Measured at 1600 px over noise seeds 1-3: the clean head's line 21
        // was bridged across the nose's top (7 of 10 such samples more than 1 mm off, up to
        // 2.4 mm): RMS 0.118 -> 0.108 mm; realistic head > 4 mm 0.067 -> 0.018 % (coverage
        // 92.95 -> 92.56 %), harsh head 0.162 -> 0.130 %; at 1280 px the harsh head 0.213 ->
        // 0.180 %, all else the same; at 640 px nothing changes (seeds 1-4, all presets). A step
        // of 1.5-4.5 % of the depth gives the same; 6 % finds none.
        const Sample3D* below = nullptr;
        for (int bi = bucket_of(u - 0.5 * step); bi <= bucket_of(u + 0.5 * step); ++bi) {
          for (const Sample3D* m : bucket[bi]) {
            if (std::abs(m->pixel[0] - u) > 0.5f * step || m->pixel[1] <= v) continue;
            if (!below || m->pixel[1] < below->pixel[1]) below = m;
          }
        }
        if (below && below->point_in_cam_mm[2] < (1.0 - kOccluderDepthStep) * new_points[i].z) free = false;
        for (int bi = bucket_of(u - 0.5 * step); bi <= bucket_of(u + 0.5 * step) && free; ++bi) {
          for (const Sample3D* m : bucket[bi]) {
            if (m->line_id == new_ids[i] || std::abs(m->pixel[0] - u) > 0.5f * step) continue;
            const float dv = m->pixel[1] - v;
            // Lines k apart closer than k/4 of a spacing (at least half a spacing) cannot share
            // one surface with the bridge: under the nose's tip its line 37 ran 3.5 px above a
            // bridge of line 40, which passed behind the tip (realistic head, seed 5: 9 filled
            // samples 16-18 mm off).
            const float lines_apart = static_cast<float>(std::abs(m->line_id - new_ids[i]));
            const float need = half_spacing * std::max(1.f, 0.5f * lines_apart);
            if (std::abs(dv) < need || (m->line_id < new_ids[i]) != (dv < 0)) free = false;
          }
        }
      }
      if (!free) std::fill(keep.begin() + first, keep.begin() + last, 0);
    }
  }
  filled.reserve(new_points.size());
  for (size_t i = 0; i < new_points.size(); ++i) {
    if (!keep[i]) continue;
    Sample3D s;
    s.point_in_cam_mm = cv::Vec3f(static_cast<float>(new_points[i].x), static_cast<float>(new_points[i].y),
                                  static_cast<float>(new_points[i].z));
    s.pixel = cv::Vec2f(static_cast<float>(pixels[i].x), static_cast<float>(pixels[i].y));
    s.line_id = new_ids[i];
    s.segment = -1;
    s.filled = true;
    filled.push_back(s);
  }
  return filled;
}

}  // namespace lasersnap
