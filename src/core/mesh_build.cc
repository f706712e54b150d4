// Mesh of the samples: Delaunay in the image plane, faces across depth jumps or long gaps
// dropped, counter-clockwise as seen from the camera, texture coordinates per SPEC section 5.
#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "lasersnap/core/delaunay_2.h"
#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"
#include "lasersnap/core/reconstruction.h"
#include "by_column.h"

namespace lasersnap {

void MeshOptions::Check() const {
  if (!(max_edge_mm > 0) || !(max_depth_jump_ratio > 0) || !(max_edge_neighbour_lines_mm > 0) ||
      !(max_depth_jump_ratio_neighbour_lines > 0) || !(max_image_edge_px >= 0) || !(max_long_edge_mm >= 0) ||
      !(min_long_face_cos >= 0 && min_long_face_cos <= 1) ||
      !(max_unplaced_line_offset >= 0 && max_unplaced_line_offset <= 0.5) ||
      !(min_long_face_angle_deg >= 0 && min_long_face_angle_deg <= 60)) {
    ThrowUsage("mesh limits must be positive (the image edge and long edge limits may be 0: off); the long "
               "faces' cosine in [0, 1], their smallest angle 0-60 degrees, their unplaced line offset in [0, 0.5]");
  }
}

namespace {
cv::Vec3b SampleBilinearRgb(const cv::Mat& bgr, double u, double v) {
  const double x = std::clamp(u, 0.0, bgr.cols - 1.0), y = std::clamp(v, 0.0, bgr.rows - 1.0);
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const int x1 = std::min(x0 + 1, bgr.cols - 1), y1 = std::min(y0 + 1, bgr.rows - 1);
  const double fx = x - x0, fy = y - y0;
  cv::Vec3d c = (1 - fx) * (1 - fy) * cv::Vec3d(bgr.at<cv::Vec3b>(y0, x0)) +
                fx * (1 - fy) * cv::Vec3d(bgr.at<cv::Vec3b>(y0, x1)) +
                (1 - fx) * fy * cv::Vec3d(bgr.at<cv::Vec3b>(y1, x0)) +
                fx * fy * cv::Vec3d(bgr.at<cv::Vec3b>(y1, x1));
  return cv::Vec3b(cv::saturate_cast<uchar>(c[2]), cv::saturate_cast<uchar>(c[1]), cv::saturate_cast<uchar>(c[0]));
}
}  // namespace

Mesh BuildMesh(const std::vector<Sample3D>& samples, const Rig& rig, const cv::Mat& texture_bgr,
               const MeshOptions& options, const std::vector<cv::Point2f>& unplaced_peaks) {
  options.Check();
  std::vector<cv::Point2d> image_pts;
  image_pts.reserve(samples.size());
  for (const Sample3D& s : samples) image_pts.emplace_back(s.pixel[0], s.pixel[1]);
  const std::vector<cv::Vec3i> tris = image_pts.size() >= 3 ? Delaunay2D(image_pts) : std::vector<cv::Vec3i>{};
  return BuildMeshFromTriangles(samples, tris, rig, texture_bgr, options, unplaced_peaks);
}

namespace {
// The peaks of the segments labelling dropped, by column (pixels (u, v)). Columns of an image
// (at most 1e5 px wide); anything else is left out.
RowsByColumn PeaksByColumn(const std::vector<cv::Point2f>& peaks) {
  auto usable = [](const cv::Point2f& p) { return p.x >= 0 && p.x < 1e5f && std::isfinite(p.y); };
  int width = 0;
  for (const cv::Point2f& p : peaks) {
    if (usable(p)) width = std::max(width, static_cast<int>(p.x) + 1);
  }
  return RowsByColumn::Build(width, [&](auto&& fn) {
    for (const cv::Point2f& p : peaks) {
      if (usable(p)) fn(static_cast<int>(p.x), p.y);
    }
  });
}

// Whether the dropped lines' peaks inside the image triangle of samples a, b, c agree with the
// face: each, put on the face's plane (its pixel's ray met with the plane), lies within
// max_offset of a line spacing of some laser plane. Pinhole rays: the peaks lie inside the
// face, a few pixels from its vertices, and share their distortion.
bool AgreesWithUnplacedLines(const RowsByColumn& unplaced, const Sample3D& a, const Sample3D& b, const Sample3D& c,
                             const Rig& rig, double max_offset) {
  const std::vector<double>& angles = rig.raster->elevation_angles_deg;
  const cv::Vec2f pa = a.pixel, pb = b.pixel, pc = c.pixel;
  const int u0 = std::max(0, static_cast<int>(std::ceil(std::min({pa[0], pb[0], pc[0]}))));
  const int u1 = std::min(unplaced.width() - 1, static_cast<int>(std::floor(std::max({pa[0], pb[0], pc[0]}))));
  const float v0 = std::min({pa[1], pb[1], pc[1]}), v1 = std::max({pa[1], pb[1], pc[1]});
  auto side = [](const cv::Vec2f& p, const cv::Vec2f& q, float x, float y) {
    return (q[0] - p[0]) * (y - p[1]) - (q[1] - p[1]) * (x - p[0]);
  };
  const cv::Vec3d pa3(a.point_in_cam_mm), normal = cv::Vec3d(b.point_in_cam_mm - a.point_in_cam_mm)
                                                        .cross(cv::Vec3d(c.point_in_cam_mm - a.point_in_cam_mm));
  const double fx = rig.camera.fx(), fy = rig.camera.fy(), cx = rig.camera.cx(), cy = rig.camera.cy();
  for (int u = u0; u <= u1; ++u) {
    for (int i = unplaced.first[u]; i < unplaced.first[u + 1]; ++i) {
      const float x = static_cast<float>(u), y = unplaced.items[i];
      if (y < v0 || y > v1) continue;
      const float s0 = side(pa, pb, x, y), s1 = side(pb, pc, x, y), s2 = side(pc, pa, x, y);
      if (!((s0 >= 0 && s1 >= 0 && s2 >= 0) || (s0 <= 0 && s1 <= 0 && s2 <= 0))) continue;
      const cv::Vec3d ray((u - cx) / fx, (y - cy) / fy, 1.0);
      const double den = normal.dot(ray);
      if (std::abs(den) < 1e-12) return false;
      const cv::Vec3d point = ray * (normal.dot(pa3) / den);
      // The point's place among the planes, in line spacings (the angles run one way).
      const double theta = ElevationOfPointRad(point, rig.raster->baseline_d_mm, rig.raster->offset_a_mm) * 180.0 / CV_PI;
      double best = 1e9;
      for (size_t k = 0; k + 1 < angles.size(); ++k) {
        const double lo = std::min(angles[k], angles[k + 1]), hi = std::max(angles[k], angles[k + 1]);
        if (theta < lo || theta > hi || hi <= lo) continue;
        const double f = (theta - lo) / (hi - lo);
        best = std::min(f, 1.0 - f);
      }
      if (best > max_offset) return false;
    }
  }
  return true;
}
}  // namespace

Mesh BuildMeshFromTriangles(const std::vector<Sample3D>& samples, const std::vector<cv::Vec3i>& tris,
                            const Rig& rig, const cv::Mat& texture_bgr, const MeshOptions& options,
                            const std::vector<cv::Point2f>& unplaced_peaks) {
  options.Check();
  Mesh mesh;

  const RowsByColumn unplaced = PeaksByColumn(unplaced_peaks);
  const double cos_min_long_face_angle = std::cos(options.min_long_face_angle_deg * CV_PI / 180.0);
  std::vector<int> remap(samples.size(), -1);
  auto vertex = [&](int i) {
    if (remap[i] < 0) {
      remap[i] = static_cast<int>(mesh.vertices_mm.size());
      mesh.vertices_mm.push_back(samples[i].point_in_cam_mm);
    }
    return remap[i];
  };
  for (const cv::Vec3i& t : tris) {
    const cv::Vec3f& a = samples[t[0]].point_in_cam_mm;
    const cv::Vec3f& b = samples[t[1]].point_in_cam_mm;
    const cv::Vec3f& c = samples[t[2]].point_in_cam_mm;
    const cv::Vec3f e[3] = {b - a, c - b, a - c};
    const int ids[3] = {samples[t[0]].line_id, samples[t[1]].line_id, samples[t[2]].line_id};
    const bool neighbours = std::max({ids[0], ids[1], ids[2]}) - std::min({ids[0], ids[1], ids[2]}) <= 1;
    const double max_edge = neighbours ? options.max_edge_neighbour_lines_mm : options.max_edge_mm;
    const double max_jump = neighbours ? options.max_depth_jump_ratio_neighbour_lines : options.max_depth_jump_ratio;
    bool ok = true;
    const double z_mean = (a[2] + b[2] + c[2]) / 3.0;
    // Across lost lines (ids two or more apart), edges up to max_long_edge_mm, judged below.
    const double max_any = neighbours || !rig.raster ? max_edge : std::max(max_edge, options.max_long_edge_mm);
    bool long_edge = false;
    for (int k = 0; k < 3 && ok; ++k) {
      const double length_sq = e[k].dot(e[k]);
      if (length_sq > max_any * max_any || std::abs(e[k][2]) > max_jump * z_mean) ok = false;
      long_edge = long_edge || length_sq > max_edge * max_edge;
    }
    if (ok && long_edge) {
      const cv::Vec3f normal = e[0].cross(c - a), ray = a + b + c;
      const double cosine = std::abs(normal.dot(ray)) / (cv::norm(normal) * cv::norm(ray) + 1e-12);
      const cv::Point2d image[3] = {cv::Point2d(samples[t[0]].pixel[0], samples[t[0]].pixel[1]),
                                    cv::Point2d(samples[t[1]].pixel[0], samples[t[1]].pixel[1]),
                                    cv::Point2d(samples[t[2]].pixel[0], samples[t[2]].pixel[1])};
      const bool sliver = SkinnyVertex(image, cos_min_long_face_angle, std::numeric_limits<double>::infinity()) >= 0;
      ok = cosine >= options.min_long_face_cos && !sliver &&
           AgreesWithUnplacedLines(unplaced, samples[t[0]], samples[t[1]], samples[t[2]], rig,
                                   options.max_unplaced_line_offset);
    }
    if (options.max_image_edge_px > 0) {
      const float max_edge_sq = static_cast<float>(options.max_image_edge_px * options.max_image_edge_px);
      for (int k = 0; k < 3 && ok; ++k) {
        const cv::Vec2f d = samples[t[k]].pixel - samples[t[(k + 1) % 3]].pixel;
        if (d.dot(d) > max_edge_sq) ok = false;
      }
    }
    // All three on one line: a sliver along the line, not surface.
    if (samples[t[0]].line_id == samples[t[1]].line_id && samples[t[1]].line_id == samples[t[2]].line_id) ok = false;
    if (!ok) continue;
    // Counter-clockwise as seen from the camera: the normal points back toward the origin.
    const cv::Vec3f normal = e[0].cross(c - a);
    cv::Vec3i face(vertex(t[0]), vertex(t[1]), vertex(t[2]));
    if (normal.dot(a + b + c) > 0) std::swap(face[1], face[2]);
    mesh.faces.push_back(face);
  }
  // Texture coordinates: each vertex projected into the texture photo with the rig's
  // intrinsics and distortion; s = (u + 0.5) / W, t = 1 - (v + 0.5) / H.
  std::vector<cv::Point3d> pts(mesh.vertices_mm.begin(), mesh.vertices_mm.end());
  const std::vector<cv::Point2d> uv = ProjectToPixels(pts, rig.camera);
  const double w = rig.camera.image_width, h = rig.camera.image_height;
  mesh.texcoords_st.resize(uv.size());
  for (size_t i = 0; i < uv.size(); ++i) {
    mesh.texcoords_st[i] = cv::Vec2f(static_cast<float>((uv[i].x + 0.5) / w), static_cast<float>(1.0 - (uv[i].y + 0.5) / h));
  }
  if (!texture_bgr.empty()) {
    mesh.texture_bgr = texture_bgr;
    mesh.colors_rgb.resize(uv.size());
    for (size_t i = 0; i < uv.size(); ++i) mesh.colors_rgb[i] = SampleBilinearRgb(texture_bgr, uv[i].x, uv[i].y);
  }
  return mesh;
}

}  // namespace lasersnap
