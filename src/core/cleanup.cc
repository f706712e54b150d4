// Paper section 4.3: outlier removal with a 2D Delaunay triangulation of the samples; the vertex
// at the acute angle of each skinny triangle is removed (one vertex per triangle).
//
// The triangulation is built in the (X, Y) plane of the camera frame, where a sample with a wrong
// depth lands off its line (X = x Z, Y = y Z scale with Z), with X and Y divided by the sample
// spacing along the lines and the spacing between lines, so that the triangles of a clean raster
// are well shaped and only irregular samples make skinny ones. Before it, a median test along each
// line removes single-sample spikes (a speckle grain that moved one centre), which a triangle
// test alone cannot see when the spike stays near its line.
#include <algorithm>
#include <cmath>
#include <map>

#include "lasersnap/core/delaunay_2.h"
#include "lasersnap/core/error.h"
#include "lasersnap/core/reconstruction.h"

namespace lasersnap {

void CleanupOptions::Check() const {
  if (!(skinny_min_angle_deg >= 0 && skinny_min_angle_deg < 60)) ThrowUsage("skinny angle must be in [0, 60)");
  if (max_passes < 0 || max_passes > 20) ThrowUsage("cleanup passes must be 0 to 20");
  if (!(max_edge_mm > 0) || !(max_depth_jump_ratio > 0)) ThrowUsage("mesh limits must be positive");
  if (!(spike_threshold_mm > 0)) ThrowUsage("spike threshold must be positive");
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

}  // namespace

CleanupResult RemoveOutliers(const std::vector<Sample3D>& samples, const CleanupOptions& options) {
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
  double along = 1.0, across = 1.0;
  {
    std::vector<double> d_along, d_across;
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
  }

  // Paper 4.3: Delaunay of the survivors in the normalised (X, Y) plane; edges longer than 2.5
  // spacings are hull slivers or bridges over gaps, not evidence of an outlier.
  {
    std::vector<int> index;
    std::vector<cv::Point2d> pts;
    std::vector<int> line_id;
    for (size_t i = 0; i < n; ++i) {
      if (!alive[i]) continue;
      index.push_back(static_cast<int>(i));
      pts.emplace_back(samples[i].point_in_cam_mm[0] / along, samples[i].point_in_cam_mm[1] / across);
      line_id.push_back(samples[i].line_id);
    }
    const std::vector<bool> skinny = RemoveSkinnyTriangleVertices(
        pts, line_id, options.skinny_min_angle_deg * CV_PI / 180.0, 2.5, options.max_passes);
    for (size_t k = 0; k < pts.size(); ++k) {
      if (skinny[k]) alive[index[k]] = false;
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
