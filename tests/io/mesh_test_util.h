// A textured test mesh with known geometry, shared by mesh_io_test.cc and mesh_vtk_test.cc.
#pragma once

#include <cmath>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "lasersnap/core/mesh.h"
#include "lasersnap/core/rig.h"

namespace lasersnap::test {

// SPEC section 5: s = (u + 0.5) / W, t = 1 - (v + 0.5) / H.
inline cv::Vec2f SpecTexcoord(const cv::Point2d& uv, int width, int height) {
  return cv::Vec2f(static_cast<float>((uv.x + 0.5) / width), static_cast<float>(1.0 - (uv.y + 0.5) / height));
}

// A small camera (80x60 px, mild distortion) so textures are small and tests fast.
inline CameraIntrinsics SmallCamera() {
  CameraIntrinsics cam;
  cam.image_width = 80;
  cam.image_height = 60;
  cam.camera_matrix = cv::Matx33d(130.0, 0, 39.5, 0, 131.0, 29.5, 0, 0, 1);
  cam.distortion = {-0.05, 0.01, 0.001, -0.0005, 0.0};
  return cam;
}

// A bumpy height field z = 400 + 20 sin(x/30) cos(y/25) mm seen by SmallCamera(): nx x ny grid
// vertices, two triangles per cell, wound counter-clockwise as seen from the camera (SPEC 5),
// texcoords from the projection with intrinsics and distortion, per-vertex colours, normals,
// and a texture image with a distinct colour per pixel.
inline Mesh MakeTexturedGridMesh(int nx = 12, int ny = 9) {
  const CameraIntrinsics cam = SmallCamera();
  Mesh mesh;
  std::vector<cv::Point3d> points;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const double x = -80.0 + 160.0 * i / (nx - 1), y = -60.0 + 120.0 * j / (ny - 1);
      const double z = 400.0 + 20.0 * std::sin(x / 30.0) * std::cos(y / 25.0) + 1.0 / 3.0;
      points.emplace_back(x, y, z);
      mesh.vertices_mm.emplace_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
      mesh.colors_rgb.emplace_back(static_cast<uchar>(20 * i), static_cast<uchar>(25 * j), static_cast<uchar>(7 * (i + j)));
      // Normal of the height field, pointing towards the camera (-z).
      const double dzdx = 20.0 / 30.0 * std::cos(x / 30.0) * std::cos(y / 25.0);
      const double dzdy = -20.0 / 25.0 * std::sin(x / 30.0) * std::sin(y / 25.0);
      const cv::Vec3d n = cv::normalize(cv::Vec3d(dzdx, dzdy, -1.0));
      mesh.normals.emplace_back(static_cast<float>(n[0]), static_cast<float>(n[1]), static_cast<float>(n[2]));
    }
  }
  std::vector<cv::Point2d> uv;
  cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(cam.camera_matrix),
                    cam.DistortionMat(), uv);
  for (const cv::Point2d& p : uv) mesh.texcoords_st.push_back(SpecTexcoord(p, cam.image_width, cam.image_height));
  // b is right of a (+x), c below a (+y). a -> c -> b has the right-handed normal
  // (c - a) x (b - a) along -z, towards the camera: counter-clockwise as seen from the camera.
  for (int j = 0; j + 1 < ny; ++j) {
    for (int i = 0; i + 1 < nx; ++i) {
      const int a = j * nx + i, b = a + 1, c = a + nx, d = c + 1;
      mesh.faces.emplace_back(a, c, b);
      mesh.faces.emplace_back(b, c, d);
    }
  }
  mesh.texture_bgr.create(cam.image_height, cam.image_width, CV_8UC3);
  for (int v = 0; v < cam.image_height; ++v) {
    for (int u = 0; u < cam.image_width; ++u) {
      mesh.texture_bgr.at<cv::Vec3b>(v, u) = cv::Vec3b(static_cast<uchar>(3 * u), static_cast<uchar>(4 * v),
                                                       static_cast<uchar>((u * 7 + v * 13) % 256));
    }
  }
  return mesh;
}

}  // namespace lasersnap::test
