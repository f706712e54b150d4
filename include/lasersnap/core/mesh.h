// Triangle mesh / point cloud in millimetres (SPEC section 5).
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace lasersnap {

// Vertices are in the camera frame for a single shot, the object frame for a turntable scan.
struct Mesh {
  std::vector<cv::Vec3f> vertices_mm;   // #V
  std::vector<cv::Vec3b> colors_rgb;    // #V or empty
  std::vector<cv::Vec3f> normals;       // #V or empty, unit
  std::vector<cv::Vec2f> texcoords_st;  // #V or empty; s = (u+0.5)/W, t = 1-(v+0.5)/H
  std::vector<cv::Vec3i> faces;         // #F, vertex indices, counter-clockwise seen from camera
  cv::Mat texture_bgr;                  // CV_8UC3 texture photo, or empty

  bool HasColors() const { return !colors_rgb.empty(); }
  bool HasNormals() const { return !normals.empty(); }
  bool HasTexcoords() const { return !texcoords_st.empty(); }
  size_t NumVertices() const { return vertices_mm.size(); }
  size_t NumFaces() const { return faces.size(); }
};

}  // namespace lasersnap
