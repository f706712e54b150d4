// Mesh of the samples: Delaunay in the image plane, faces across depth jumps or long gaps
// dropped, counter-clockwise as seen from the camera, texture coordinates per SPEC section 5.
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "lasersnap/core/delaunay_2.h"
#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"
#include "lasersnap/core/reconstruction.h"

namespace lasersnap {

void MeshOptions::Check() const {
  if (!(max_edge_mm > 0) || !(max_depth_jump_ratio > 0) || !(max_edge_neighbour_lines_mm > 0) ||
      !(max_depth_jump_ratio_neighbour_lines > 0) || !(max_image_edge_px >= 0)) {
    ThrowUsage("mesh limits must be positive (the image edge limit may be 0: off)");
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
               const MeshOptions& options) {
  options.Check();
  std::vector<cv::Point2d> image_pts;
  image_pts.reserve(samples.size());
  for (const Sample3D& s : samples) image_pts.emplace_back(s.pixel[0], s.pixel[1]);
  const std::vector<cv::Vec3i> tris = image_pts.size() >= 3 ? Delaunay2D(image_pts) : std::vector<cv::Vec3i>{};
  return BuildMeshFromTriangles(samples, tris, rig, texture_bgr, options);
}

Mesh BuildMeshFromTriangles(const std::vector<Sample3D>& samples, const std::vector<cv::Vec3i>& tris,
                            const Rig& rig, const cv::Mat& texture_bgr, const MeshOptions& options) {
  options.Check();
  Mesh mesh;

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
    for (int k = 0; k < 3 && ok; ++k) {
      if (e[k].dot(e[k]) > max_edge * max_edge || std::abs(e[k][2]) > max_jump * z_mean) ok = false;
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
