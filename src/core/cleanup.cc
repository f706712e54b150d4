// Paper section 4.3: outlier removal with a 2D Delaunay triangulation of the samples; the vertex
// at the acute angle of each skinny triangle is removed (one vertex per triangle).
//
// The triangulation is the samples' in the image, the one the mesh is then built on (one CGAL
// triangulation for both). Its triangles are judged in the (X, Y) plane of the camera frame, where
// a sample with a wrong depth lands off its line (X = x Z, Y = y Z scale with Z), with X and Y
// divided by the sample spacing along the lines and the spacing between lines, so that the
// triangles of a clean raster are well shaped and only irregular samples make skinny ones. A
// triangulation of its own in that plane (as before) removed as many samples on every scene
// (seed 1: 0-4 per photo on the curved scenes, 26-31 on the tilted plane), the results over
// all scenes, presets and seeds 1-6 were equal to 0.06 % coverage and 0.001 mm RMS, and it
// cost 3 ms at 640 px. The test is weak against wrong depths: a sample that lands on a
// neighbouring line squeezes the angles at its new neighbours, and it is their vertex that
// goes. Before it, a median test along each line removes single-sample spikes (a speckle grain
// that moved one centre, or a wrong depth), which do that job.
#include <algorithm>
#include <cmath>
#include <map>
#include <memory>

#include "lasersnap/core/delaunay_2.h"
#include "lasersnap/core/error.h"
#include "lasersnap/core/reconstruction.h"
#include "by_column.h"

namespace lasersnap {

void CleanupOptions::Check() const {
  if (!(skinny_min_angle_deg >= 0 && skinny_min_angle_deg < 60)) ThrowUsage("skinny angle must be in [0, 60)");
  if (max_passes < 0 || max_passes > 20) ThrowUsage("cleanup passes must be 0 to 20");
  if (!(max_edge_mm > 0) || !(max_depth_jump_ratio > 0)) ThrowUsage("mesh limits must be positive");
  if (!(spike_threshold_mm > 0)) ThrowUsage("spike threshold must be positive");
  // The limits leave room for the defaults scaled to photos 20 times 640 px wide (12800 px).
  if (!(occlusion_depth_step_ratio > 0) || !(edge_trim_px >= 0 && edge_trim_px <= 64) ||
      !(occlusion_search_px >= 1 && occlusion_search_px <= 256)) {
    ThrowUsage("occlusion edge limits: depth step positive, trim 0 to 64 px, search 1 to 256 px");
  }
}

namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Samples of each line, sorted along u.
std::map<int, std::vector<int>> ByLine(const std::vector<Sample3D>& samples,
                                       const std::vector<bool>& alive) {
  std::map<int, std::vector<int>> lines;
  for (size_t i = 0; i < samples.size(); ++i) {
    if (alive[i]) lines[samples[i].line_id].push_back(static_cast<int>(i));
  }
  for (auto& [id, idx] : lines) {
    std::sort(idx.begin(), idx.end(), [&](int a, int b) { return samples[a].pixel[0] < samples[b].pixel[0]; });
  }
  return lines;
}

// Beyond the paper: mixed pixels at occlusion edges. Where a nearer surface hides the rest of
// a line, blur and the 3-pixel kernel spread the line's light a pixel or two onto the nearer
// surface's image. Those peaks are triangulated on the far line's plane but seen along rays
// that meet the nearer surface: on the clean head they were all 9 vertices off by more than
// 4 mm (9-19 mm, at the nose, cheeks and lips). A run of a line ends at an occlusion edge
// where, within occlusion_search_px beyond its end and half a line spacing in rows, another
// sample is nearer by more than occlusion_depth_step_ratio of the depth; the run's samples
// within edge_trim_px of its end are then dropped. Only the far side is trimmed: the nearer
// surface's own edge is seen whole. The search reaches 11 px at 640 px: the nearer surface's
// lines often stop short of its contour (grazing flank, its own shadow), 4-8 px on the head's
// nose. The trim is 2.5 px, more than the 1.5 px of blur: where a nearer and a farther line
// meet in the image, the segments' split point can be a sample step off (the cheeks' rims).
// On the clean head: vertices > 4 mm 9 -> 0 (1.5 px trim, 6 px search: 2), coverage -0.8 %.
void TrimRunEndsAtOcclusionEdges(const std::vector<Sample3D>& samples, const std::map<int, std::vector<int>>& lines,
                                 double spacing_px, const CleanupOptions& options, std::vector<bool>& alive) {
  if (options.edge_trim_px <= 0 || samples.empty()) return;
  // Alive samples by column (column u holds order[first[u] .. first[u + 1])), for the look
  // beyond each run's end.
  int max_u = 0;
  for (const Sample3D& s : samples) max_u = std::max(max_u, static_cast<int>(std::lround(s.pixel[0])));
  const ByColumn<int> alive_by_column = ByColumn<int>::Build(max_u + 1, [&](auto&& fn) {
    for (size_t i = 0; i < samples.size(); ++i) {
      const int u = alive[i] ? static_cast<int>(std::lround(samples[i].pixel[0])) : -1;
      if (u >= 0) fn(u, static_cast<int>(i));
    }
  });
  const std::vector<int>& first = alive_by_column.first;
  const std::vector<int>& order = alive_by_column.items;
  const int reach_px = static_cast<int>(std::ceil(options.occlusion_search_px));
  const float half_spacing_px = static_cast<float>(0.5 * spacing_px);
  // Runs break where samples of a line are more than two sample steps apart along u.
  std::vector<double> steps;
  for (const auto& [id, line] : lines) {
    for (size_t k = 0; k + 1 < line.size(); ++k) steps.push_back(samples[line[k + 1]].pixel[0] - samples[line[k]].pixel[0]);
  }
  const float run_gap_px = static_cast<float>(2.5 * std::max(1.0, Median(steps)));
  std::vector<int> trim;
  std::vector<int> idx;
  for (const auto& [id, line] : lines) {
    idx.clear();
    for (int i : line) {
      if (alive[i]) idx.push_back(i);
    }
    const int m = static_cast<int>(idx.size());
    for (int k = 0; k < m; ++k) {
      const Sample3D& end = samples[idx[k]];
      for (const int dir : {-1, +1}) {
        const int j = k + dir;
        const bool is_end = j < 0 || j >= m || std::abs(samples[idx[j]].pixel[0] - end.pixel[0]) > run_gap_px;
        if (!is_end) continue;
        const int u_end = static_cast<int>(std::lround(end.pixel[0]));
        const float z_end = end.point_in_cam_mm[2];
        bool occluded = false;
        for (int step = 1; step <= reach_px && !occluded; ++step) {
          const int u = u_end + dir * step;
          if (u < 0 || u > max_u) break;
          for (int c = first[u]; c < first[u + 1]; ++c) {
            const int o = order[c];
            if (std::abs(samples[o].pixel[1] - end.pixel[1]) <= half_spacing_px &&
                z_end - samples[o].point_in_cam_mm[2] > options.occlusion_depth_step_ratio * z_end) {
              occluded = true;
              break;
            }
          }
        }
        if (!occluded) continue;
        // The run's samples within edge_trim_px of its end, walking inward.
        for (int i = k; i >= 0 && i < m && std::abs(samples[idx[i]].pixel[0] - end.pixel[0]) <= options.edge_trim_px;
             i -= dir) {
          trim.push_back(idx[i]);
        }
      }
    }
  }
  for (int i : trim) alive[i] = false;
}

}  // namespace

CleanupResult RemoveOutliers(const std::vector<Sample3D>& samples, const CleanupOptions& options) {
  std::unique_ptr<EditableDelaunay2D> dt;
  return RemoveOutliers(samples, options, [&]() -> EditableDelaunay2D& {
    std::vector<cv::Point2d> pixels;
    pixels.reserve(samples.size());
    for (const Sample3D& s : samples) pixels.emplace_back(s.pixel[0], s.pixel[1]);
    dt = std::make_unique<EditableDelaunay2D>(pixels);
    return *dt;
  });
}

CleanupResult RemoveOutliers(const std::vector<Sample3D>& samples, const CleanupOptions& options,
                             const std::function<EditableDelaunay2D&()>& triangulation) {
  options.Check();
  const size_t n = samples.size();
  std::vector<bool> alive(n, true);
  const auto lines = ByLine(samples, alive);

  // Spikes along each line: depth far from the median of its neighbours on the line.
  for (const auto& [id, idx] : lines) {
    const int m = static_cast<int>(idx.size());
    for (int k = 0; k < m; ++k) {
      float z[7];
      int count = 0;
      const float u = samples[idx[k]].pixel[0];
      for (int j = std::max(0, k - 3); j <= std::min(m - 1, k + 3); ++j) {
        if (std::abs(samples[idx[j]].pixel[0] - u) <= 12.f) z[count++] = samples[idx[j]].point_in_cam_mm[2];
      }
      if (count < 4) continue;
      std::nth_element(z, z + count / 2, z + count);
      if (std::abs(samples[idx[k]].point_in_cam_mm[2] - z[count / 2]) > options.spike_threshold_mm) alive[idx[k]] = false;
    }
  }

  // Spacing along lines and between lines, in mm, for the normalised plane.
  double along = 1.0, across = 1.0, across_px = 8.0;
  {
    std::vector<double> d_along, d_across, d_across_px;
    for (auto it = lines.begin(); it != lines.end(); ++it) {
      const auto& idx = it->second;
      for (size_t k = 0; k + 1 < idx.size(); ++k) {
        const cv::Vec3f& a = samples[idx[k]].point_in_cam_mm;
        const cv::Vec3f& b = samples[idx[k + 1]].point_in_cam_mm;
        d_along.push_back(std::hypot(a[0] - b[0], a[1] - b[1]));
      }
      // Adjacent lines: |dY| between line id and id + 1 at the same column (both sorted by u).
      const auto next = std::next(it);
      if (next == lines.end() || next->first != it->first + 1) continue;
      const auto& jdx = next->second;
      for (size_t a = 0, b = 0; a < idx.size() && b < jdx.size();) {
        const float ua = samples[idx[a]].pixel[0], ub = samples[jdx[b]].pixel[0];
        if (std::abs(ua - ub) < 0.5f) {
          d_across.push_back(std::abs(samples[jdx[b]].point_in_cam_mm[1] - samples[idx[a]].point_in_cam_mm[1]));
          d_across_px.push_back(std::abs(samples[jdx[b]].pixel[1] - samples[idx[a]].pixel[1]));
          ++a;
          ++b;
        } else if (ua < ub) {
          ++a;
        } else {
          ++b;
        }
      }
    }
    if (!d_along.empty()) along = std::max(1e-3, Median(d_along));
    if (!d_across.empty()) across = std::max(1e-3, Median(d_across));
    if (!d_across_px.empty()) across_px = std::max(1.0, Median(d_across_px));
  }

  TrimRunEndsAtOcclusionEdges(samples, lines, across_px, options, alive);

  // Paper 4.3: the Delaunay triangulation of the survivors in the image, with every triangle
  // judged in the normalised (X, Y) plane; edges longer than 2.5 spacings there are hull
  // slivers or bridges over gaps, not evidence of an outlier.
  {
    EditableDelaunay2D& dt = triangulation();
    std::vector<cv::Point2d> normalised(n);
    std::vector<int> line_id(n);
    for (size_t i = 0; i < n; ++i) {
      if (!alive[i]) dt.Remove(static_cast<int>(i));
      normalised[i] = cv::Point2d(samples[i].point_in_cam_mm[0] / along, samples[i].point_in_cam_mm[1] / across);
      line_id[i] = samples[i].line_id;
    }
    for (const int i : dt.RemoveSkinnyTriangleVertices(normalised, line_id, options.skinny_min_angle_deg * CV_PI / 180.0,
                                                       2.5, options.max_passes)) {
      alive[i] = false;
    }
  }

  CleanupResult result;
  for (size_t i = 0; i < n; ++i) {
    (alive[i] ? result.kept : result.removed).push_back(samples[i]);
    if (!alive[i]) result.removed_index.push_back(static_cast<int>(i));
  }
  return result;
}

}  // namespace lasersnap
