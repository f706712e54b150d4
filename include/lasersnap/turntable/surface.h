// Merge and mesh (issue 7, part 2): the points of every frame -> outliers removed -> normals
// oriented toward the camera of their frame -> a watertight, manifold surface (CGAL 5.5:
// Poisson surface reconstruction or alpha wrapping) with an optional flat base.
// All coordinates are in the object frame (SPEC section 1), millimetres.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "lasersnap/core/mesh.h"
#include "lasersnap/core/progress.h"
#include "lasersnap/turntable/frame_processing.h"

namespace lasersnap::turntable {

// An oriented, coloured point cloud (object frame, mm). All vectors #N, normals unit.
struct OrientedCloud {
  std::vector<cv::Vec3f> points_mm;
  std::vector<cv::Vec3f> normals;
  std::vector<cv::Vec3b> colors_rgb;
  size_t size() const { return points_mm.size(); }
};

struct MergeOptions {
  // Statistical outliers: mean distance to the k nearest neighbours above
  // median + sigma_factor * 1.4826 MAD is dropped.
  int outlier_neighbours = 12;
  double outlier_sigma_factor = 3.0;
  // Radius outliers: fewer than radius_min_neighbours other points within radius_mm.
  double radius_mm = 2.0;
  int radius_min_neighbours = 4;
  int normal_neighbours = 16;  // PCA normals from this many neighbours
  // Points farther from their neighbours' PCA plane than this many robust sigmas (1.4826 x the
  // median residual) are dropped (0 = keep all).
  double plane_sigma_factor = 4.0;
  // Thin the cloud on a grid of this cell size before meshing (0 = keep all).
  double grid_cell_mm = 0.0;
  void Check() const;
};

struct MergeStats {
  size_t input_points = 0;
  size_t statistical_outliers = 0;
  size_t radius_outliers = 0;
  size_t plane_outliers = 0;
  size_t output_points = 0;
};

// Drops outliers and estimates normals (PCA), each flipped to face the camera position of the
// point's frame (ScanPoint::camera_in_object_mm, exact on a turntable).
OrientedCloud MergeAndOrient(const std::vector<ScanPoint>& points, const MergeOptions& options,
                             MergeStats* stats = nullptr);

enum class SurfaceMethod { kPoisson, kAlphaWrap };
SurfaceMethod ParseSurfaceMethod(const std::string& name);  // "poisson" | "alpha-wrap"

struct BaseOptions {
  bool enabled = false;
  // The base plane: height (along `up`, relative to axis_point) of the lowest point kept, or
  // this value when set explicitly. Points of the base are added on the disk below the
  // object's bottom outline, normals pointing down, then vertices under it are clamped to it.
  cv::Vec3d up_in_object{0, -1, 0};
  cv::Vec3d axis_point_in_object_mm{0, 0, 0};
  double spacing_mm = 1.0;
};

struct SurfaceOptions {
  // Alpha wrap measured better (virtual scan: mesh RMS 0.16 vs 0.20 mm; 400-frame bench: 5 s
  // vs 62 s for the surface step under load) and is watertight by construction.
  SurfaceMethod method = SurfaceMethod::kAlphaWrap;
  // Poisson (CGAL::poisson_surface_reconstruction_delaunay): surface approximation
  // parameters in units of the average point spacing.
  double poisson_spacing_factor = 1.0;
  // Alpha wrap (CGAL::alpha_wrap_3): alpha and offset in mm. The offset shell is then pulled
  // back onto the points (project_to_points). Chosen by measurement on the virtual scan (120
  // frames, 15k merged points; worst error over vertices, face centroids and edge midpoints of
  // the faces where the laser saw, and the wrap time): alpha/offset 3/0.4: 0.61 mm, 364 ms;
  // 3/0.3: 0.48 mm, 466 ms; 4/0.3: 0.59 mm; 5/0.3: 0.88 mm; 2/0.2 (2.5x the faces): 1.5 s.
  // 3/0.3 is the cheapest setting that keeps the whole seen surface within 0.5 mm.
  double wrap_alpha_mm = 3.0;
  double wrap_offset_mm = 0.3;
  // The wrap sees one point per cell of this size (centroid of the cell's points; 0 = all
  // points); the snapping below still uses every point. Measured (alpha 3, offset 0.3; worst
  // seen vertex / face sample, wrap time under load ~6): 120 frames 640x480, 15k points:
  // cell 0: 0.38 / 0.48 mm, 783 ms; cell 1: 0.41 / 0.44 mm, 589 ms. 400 frames 960x720, 75k
  // points: cell 0: 0.75 mm, 1477 ms; cell 0.5: 0.84 mm, 1110 ms; cell 1: 0.70 mm, 929 ms.
  double wrap_cell_mm = 1.0;
  // Snap each vertex near the data onto the PCA plane of its 12 nearest points (removes the
  // alpha-wrap offset and Poisson's smoothing bias where the laser saw).
  bool project_to_points = true;
  BaseOptions base;
  bool color_vertices = true;  // colour of the nearest cloud point
  void Check() const;
};

// Watertight, manifold triangle mesh of the cloud. Throws Error(kNothingToReconstruct) when
// the cloud is too small, Error(kOther) when CGAL fails. Faces face outward.
Mesh ReconstructSurface(const OrientedCloud& cloud, const SurfaceOptions& options,
                        std::vector<std::pair<std::string, double>>* stage_ms = nullptr);

// Topology check of a triangle mesh: every edge in exactly two faces, used in opposite
// directions (consistent orientation); vertex links single fans.
struct TopologyReport {
  size_t vertices = 0, faces = 0, edges = 0;
  size_t boundary_edges = 0;      // in one face
  size_t non_manifold_edges = 0;  // in three or more faces
  size_t misoriented_edges = 0;   // two faces using it in the same direction
  size_t non_manifold_vertices = 0;
  size_t degenerate_faces = 0;    // repeated vertex index
  int euler_characteristic = 0;   // V - E + F (2 per sphere-like component)
  bool Watertight() const {
    return faces > 0 && boundary_edges == 0 && non_manifold_edges == 0 &&
           misoriented_edges == 0 && non_manifold_vertices == 0 && degenerate_faces == 0;
  }
};
TopologyReport CheckTopology(const Mesh& mesh);

// Nearest-neighbour queries over a fixed point set (CGAL kd-tree), for agreement metrics.
class PointIndex {
 public:
  explicit PointIndex(const std::vector<cv::Vec3f>& points_mm);
  ~PointIndex();
  PointIndex(const PointIndex&) = delete;
  PointIndex& operator=(const PointIndex&) = delete;
  // Indices of the k nearest points to each query, nearest first (#Q x k, fewer if the set
  // is smaller).
  std::vector<std::vector<int>> Nearest(const std::vector<cv::Vec3f>& queries_mm, int k) const;
  const std::vector<cv::Vec3f>& points() const { return points_; }

 private:
  struct Impl;
  std::vector<cv::Vec3f> points_;
  Impl* impl_ = nullptr;
};

}  // namespace lasersnap::turntable
