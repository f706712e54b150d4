// Ground-truth evaluation of reconstructions against the virtual rig (see evaluate.h).
#include "lasersnap/sim/evaluate.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include <opencv2/imgproc.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"
#include "lasersnap/core/reconstruction.h"

namespace lasersnap::sim {

PointErrorStats EvaluatePointsAgainstScene(const std::vector<cv::Vec3f>& points_in_cam_mm,
                                           const Scene& scene, double outlier_threshold_mm,
                                           bool object_only) {
  PointErrorStats stats;
  std::vector<double> errors;
  errors.reserve(points_in_cam_mm.size());
  double sum_sq = 0.0, sum_sq_in = 0.0;
  size_t inliers = 0;
  for (const cv::Vec3f& pf : points_in_cam_mm) {
    const cv::Vec3d p(pf[0], pf[1], pf[2]);
    const double range = cv::norm(p);
    const bool finite = std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
    std::optional<Hit> hit;
    if (finite && range > 0.0) hit = scene.Intersect(cv::Vec3d(0, 0, 0), p / range, 1e-9);
    if (!hit) {
      ++stats.count;
      ++stats.num_missed;
      ++stats.num_over_threshold;
      continue;
    }
    if (object_only && !hit->is_object) {
      ++stats.num_background;
      continue;
    }
    ++stats.count;
    const double e = std::abs(range - hit->t);
    errors.push_back(e);
    sum_sq += e * e;
    stats.max_mm = std::max(stats.max_mm, e);
    if (e > outlier_threshold_mm) {
      ++stats.num_over_threshold;
    } else {
      sum_sq_in += e * e;
      ++inliers;
    }
  }
  if (!errors.empty()) {
    stats.rms_mm = std::sqrt(sum_sq / errors.size());
    const size_t mid = errors.size() / 2;
    std::nth_element(errors.begin(), errors.begin() + mid, errors.end());
    double median = errors[mid];
    if (errors.size() % 2 == 0) {
      median = 0.5 * (median + *std::max_element(errors.begin(), errors.begin() + mid));
    }
    stats.median_mm = median;
  }
  if (inliers > 0) stats.rms_inliers_mm = std::sqrt(sum_sq_in / inliers);
  if (stats.count > 0) {
    stats.fraction_over_threshold = static_cast<double>(stats.num_over_threshold) / stats.count;
  }
  return stats;
}

int TrueLineIdAtPoint(const cv::Vec3d& point_in_cam_mm, const Rig& rig) {
  if (!rig.raster || rig.raster->elevation_angles_deg.empty()) {
    ThrowUsage("TrueLineIdAtPoint needs a rig with raster elevation angles");
  }
  const double phi = ElevationOfPointRad(point_in_cam_mm, rig.raster->baseline_d_mm,
                                         rig.raster->offset_a_mm);
  const auto& angles = rig.raster->elevation_angles_deg;
  int best = 0;
  double best_diff = std::abs(phi - angles[0] * CV_PI / 180.0);
  for (size_t i = 1; i < angles.size(); ++i) {
    const double diff = std::abs(phi - angles[i] * CV_PI / 180.0);
    if (diff < best_diff) best_diff = diff, best = static_cast<int>(i);
  }
  return best;
}

namespace {
// The object area the coverage figures count: object pixels that lie, in their column, between
// the top-most and the bottom-most pixel lit by a laser line on the object (CV_8U, 255 there).
cv::Mat CoverageArea(const RasterShot& shot) {
  const int W = shot.line_id.cols, H = shot.line_id.rows;
  cv::Mat area = cv::Mat::zeros(H, W, CV_8U);
  for (int u = 0; u < W; ++u) {
    int top = -1, bottom = -1;
    for (int v = 0; v < H; ++v) {
      if (shot.line_id.at<short>(v, u) >= 0 && shot.object_mask.at<uchar>(v, u)) {
        if (top < 0) top = v;
        bottom = v;
      }
    }
    for (int v = std::max(top, 0); top >= 0 && v <= bottom; ++v) {
      if (shot.object_mask.at<uchar>(v, u)) area.at<uchar>(v, u) = 255;
    }
  }
  return area;
}

// Faces are filled with cv::fillConvexPoly at this many sub-pixel bits (1/256 px vertex precision).
constexpr int kFaceShift = 8;
constexpr double kFaceScale = 1 << kFaceShift;

// A face's image polygon (projected vertices in kFaceShift fixed point); false when a vertex is
// missing, lies at Z <= 0 or projects off to infinity.
bool FacePolygon(const cv::Vec3i& f, const std::vector<cv::Point3d>& vertices, const std::vector<cv::Point2d>& pixels,
                 cv::Point poly[3]) {
  for (int k = 0; k < 3; ++k) {
    const int i = f[k];
    if (i < 0 || static_cast<size_t>(i) >= vertices.size() || !(vertices[i].z > 0.0) || !std::isfinite(pixels[i].x) ||
        !std::isfinite(pixels[i].y) || std::abs(pixels[i].x) > 1e6 || std::abs(pixels[i].y) > 1e6) {
      return false;
    }
    poly[k] = cv::Point(static_cast<int>(std::lround(pixels[i].x * kFaceScale)),
                        static_cast<int>(std::lround(pixels[i].y * kFaceScale)));
  }
  return true;
}
}  // namespace

double MeshCoverage(const Mesh& mesh, const RasterShot& shot, const Rig& rig) {
  const int W = shot.line_id.cols, H = shot.line_id.rows;
  if (W == 0 || H == 0) return 0.0;
  cv::Mat covered = cv::Mat::zeros(H, W, CV_8U);
  std::vector<cv::Point3d> vertices(mesh.vertices_mm.begin(), mesh.vertices_mm.end());
  const std::vector<cv::Point2d> pixels = ProjectToPixels(vertices, rig.camera);
  for (const cv::Vec3i& f : mesh.faces) {
    cv::Point poly[3];
    if (FacePolygon(f, vertices, pixels, poly)) cv::fillConvexPoly(covered, poly, 3, cv::Scalar(255), cv::LINE_8, kFaceShift);
  }
  const cv::Mat area = CoverageArea(shot);
  const size_t total = static_cast<size_t>(cv::countNonZero(area));
  cv::Mat hit_area;
  cv::bitwise_and(area, covered, hit_area);
  const size_t hit = static_cast<size_t>(cv::countNonZero(hit_area));
  return total == 0 ? 0.0 : static_cast<double>(hit) / total;
}

MeshSurfaceStats EvaluateMeshSurface(const Mesh& mesh, const RasterShot& shot, const Rig& rig, double threshold_mm) {
  MeshSurfaceStats stats;
  const int W = shot.line_id.cols, H = shot.line_id.rows;
  if (W == 0 || H == 0) return stats;
  std::vector<cv::Point3d> vertices(mesh.vertices_mm.begin(), mesh.vertices_mm.end());
  const std::vector<cv::Point2d> pixels = ProjectToPixels(vertices, rig.camera);
  // Every pixel centre's ray (undistorted, z = 1).
  std::vector<cv::Point2d> centres;
  centres.reserve(static_cast<size_t>(W) * H);
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) centres.emplace_back(u, v);
  }
  const std::vector<cv::Point2d> rays = UndistortToNormalized(centres, rig.camera);
  cv::Mat face_z(H, W, CV_64F, cv::Scalar(std::numeric_limits<double>::infinity()));
  constexpr int kScale = 1 << kFaceShift;
  cv::Mat mask;
  for (const cv::Vec3i& f : mesh.faces) {
    cv::Point poly[3];
    if (!FacePolygon(f, vertices, pixels, poly)) continue;
    cv::Rect box = cv::boundingRect(std::vector<cv::Point>{poly[0], poly[1], poly[2]});
    box = cv::Rect(box.x / kScale - 1, box.y / kScale - 1, box.width / kScale + 3, box.height / kScale + 3) &
          cv::Rect(0, 0, W, H);
    if (box.empty()) continue;
    mask.create(box.size(), CV_8U);
    mask.setTo(0);
    const cv::Point offset(box.x * kScale, box.y * kScale);
    const cv::Point local[3] = {poly[0] - offset, poly[1] - offset, poly[2] - offset};
    cv::fillConvexPoly(mask, local, 3, cv::Scalar(255), cv::LINE_8, kFaceShift);
    const cv::Vec3d a(vertices[f[0]]), b(vertices[f[1]]), c(vertices[f[2]]);
    const cv::Vec3d n = (b - a).cross(c - a);
    for (int y = 0; y < box.height; ++y) {
      for (int x = 0; x < box.width; ++x) {
        if (!mask.at<uchar>(y, x)) continue;
        const int u = box.x + x, v = box.y + y;
        const cv::Point2d& r = rays[static_cast<size_t>(v) * W + u];
        const double den = n.dot(cv::Vec3d(r.x, r.y, 1.0));
        if (std::abs(den) < 1e-12) continue;  // the face seen edge-on
        const double z = n.dot(a) / den;
        double& best = face_z.at<double>(v, u);
        if (z > 0.0 && z < best) best = z;
      }
    }
  }
  const cv::Mat area = CoverageArea(shot);
  const size_t total = static_cast<size_t>(cv::countNonZero(area));
  size_t right = 0, wrong = 0;
  for (int u = 0; u < W; ++u) {
    for (int v = 0; v < H; ++v) {
      const bool inside = area.at<uchar>(v, u) != 0;
      const double z = face_z.at<double>(v, u);
      if (!std::isfinite(z)) continue;
      const float truth = shot.depth_mm.at<float>(v, u);
      const bool off = !std::isfinite(truth) || std::abs(z - truth) > threshold_mm;
      if (inside) (off ? wrong : right) += 1;
      else if (off) ++stats.wrong_outside_px;
    }
  }
  if (total > 0) {
    stats.covered_right = static_cast<double>(right) / total;
    stats.covered_wrong = static_cast<double>(wrong) / total;
  }
  return stats;
}

double TrueLineCoverage(const RasterShot& shot, const Scene& scene, double min_separation_px) {
  const cv::Mat& ids = shot.line_id;
  std::vector<cv::Point2d> centres_px;
  std::vector<int> centre_ids;
  std::vector<double> column_centres;
  for (int u = 0; u < ids.cols; u += 2) {
    // The runs of one id down the column, on the object: their centres.
    const size_t first = centres_px.size();
    column_centres.clear();
    for (int v = 0; v < ids.rows; ++v) {
      const short id = ids.at<short>(v, u);
      if (id < 0) continue;
      int end = v;
      while (end + 1 < ids.rows && ids.at<short>(end + 1, u) == id) ++end;
      const double centre = 0.5 * (v + end);
      column_centres.push_back(centre);
      if (shot.object_mask.at<uchar>(static_cast<int>(std::lround(centre)), u)) {
        centres_px.emplace_back(u, centre);
        centre_ids.push_back(id);
      }
      v = end;
    }
    // Separation from the other lines' centres (the backdrop's too) in the column.
    size_t kept = first;
    for (size_t i = first; i < centres_px.size(); ++i) {
      const auto at = std::lower_bound(column_centres.begin(), column_centres.end(), centres_px[i].y);
      double nearest = std::numeric_limits<double>::infinity();
      if (at != column_centres.begin()) nearest = std::min(nearest, centres_px[i].y - *(at - 1));
      if (at + 1 < column_centres.end()) nearest = std::min(nearest, *(at + 1) - centres_px[i].y);
      if (nearest >= min_separation_px) {
        centres_px[kept] = centres_px[i];
        centre_ids[kept] = centre_ids[i];
        ++kept;
      }
    }
    centres_px.resize(kept);
    centre_ids.resize(kept);
  }
  const std::vector<cv::Point2d> rays = UndistortToNormalized(centres_px, shot.rig.camera);
  std::vector<Sample3D> samples;
  samples.reserve(rays.size());
  for (size_t i = 0; i < rays.size(); ++i) {
    const std::optional<Hit> hit = scene.Intersect(cv::Vec3d(0, 0, 0), cv::Vec3d(rays[i].x, rays[i].y, 1.0));
    if (!hit) continue;
    Sample3D s;
    s.point_in_cam_mm = cv::Vec3f(hit->point_in_scene_mm);
    s.pixel = cv::Vec2f(static_cast<float>(centres_px[i].x), static_cast<float>(centres_px[i].y));
    s.line_id = centre_ids[i];
    samples.push_back(s);
  }
  if (samples.size() < 3) return 0.0;
  // The mesh limits this bound was first measured with: no faces across lost lines.
  MeshOptions mesh;
  mesh.max_long_edge_mm = 0.0;
  return MeshCoverage(BuildMesh(samples, shot.rig, cv::Mat(), mesh), shot, shot.rig);
}

}  // namespace lasersnap::sim
