// 2D Delaunay triangulation (CGAL, confined to delaunay_2.cc because its headers are slow).
#pragma once

#include <memory>
#include <vector>

#include <opencv2/core.hpp>

namespace lasersnap {

// The vertex (0-2) at the smallest angle of triangle p if that angle is below the one whose
// cosine is cos_min_angle and no edge is longer than max_edge; -1 otherwise (also for a triangle
// with an edge of length 0). The outlier test's and the mesh's judge of skinny triangles.
int SkinnyVertex(const cv::Point2d p[3], double cos_min_angle, double max_edge);

// points: N 2D points (any units). Returns the finite triangles as index triples into points,
// counter-clockwise in the points' own axes. Duplicate points: all but one are left out.
std::vector<cv::Vec3i> Delaunay2D(const std::vector<cv::Point2d>& points);

// A Delaunay triangulation that can be edited: built once (e.g. on another thread while the
// outlier test runs), then points removed and added; CGAL keeps it Delaunay, so the faces equal
// those of a new triangulation of the surviving points.
class EditableDelaunay2D {
 public:
  explicit EditableDelaunay2D(const std::vector<cv::Point2d>& points);  // ids 0 .. n-1
  ~EditableDelaunay2D();
  EditableDelaunay2D(const EditableDelaunay2D&) = delete;
  EditableDelaunay2D& operator=(const EditableDelaunay2D&) = delete;
  void Remove(int id);                        // a point in the triangulation; others are ignored
  void Insert(const cv::Point2d& p, int id);  // any id >= 0 the caller chooses
  // Every point's id becomes new_id[id] (ids outside new_id's range, or mapped to -1, are an error).
  void Renumber(const std::vector<int>& new_id);
  std::vector<cv::Vec3i> Faces() const;  // finite triangles as id triples, counter-clockwise

  // Paper section 4.3's outlier test on this triangulation: for every triangle whose smallest
  // angle is below min_angle_rad (and none of whose edges is longer than max_edge: hull slivers
  // and bridges over gaps are no evidence), the vertex at that angle is removed, at most one
  // per triangle. The angles and lengths are measured at metric_point[id], which need not be
  // the points triangulated: the image's triangulation can be judged in another plane (the
  // cleanup's spacing-normalised X, Y, where a sample with a wrong depth lands off its line).
  // Repeated up to max_passes times; after the first pass only the triangles around the
  // removed vertices are tested again: the others are the same triangles a new triangulation
  // of the survivors would have, and passed already. Triangles whose three points share a
  // line_id (a sliver along one laser line) are skipped; line_id (by id) may be empty.
  // Returns the ids removed, in the order of removal.
  std::vector<int> RemoveSkinnyTriangleVertices(const std::vector<cv::Point2d>& metric_point,
                                                const std::vector<int>& line_id, double min_angle_rad,
                                                double max_edge, int max_passes);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The same test on a new triangulation of points (metric and triangulated plane the same).
// Returns, per point, whether it was removed.
std::vector<bool> RemoveSkinnyTriangleVertices(const std::vector<cv::Point2d>& points,
                                               const std::vector<int>& line_id, double min_angle_rad,
                                               double max_edge, int max_passes);

}  // namespace lasersnap
