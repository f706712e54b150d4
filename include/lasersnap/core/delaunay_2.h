// 2D Delaunay triangulation (CGAL, confined to delaunay_2.cc because its headers are slow).
#pragma once

#include <memory>
#include <vector>

#include <opencv2/core.hpp>

namespace lasersnap {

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
  void Remove(int id);                   // a point given at construction
  void Insert(const cv::Point2d& p, int id);  // any id the caller chooses
  std::vector<cv::Vec3i> Faces() const;  // finite triangles as id triples, counter-clockwise

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Paper section 4.3's outlier test on the Delaunay triangulation of points: for every triangle
// whose smallest angle is below min_angle_rad (and none of whose edges is longer than
// max_edge, in the points' units: hull slivers and bridges over gaps are no evidence), the
// vertex at that angle is removed, at most one per triangle. Repeated up to max_passes times;
// after the first pass the triangulation is updated by removing the vertices (CGAL keeps it
// Delaunay) and only the triangles around the removed ones are tested again: the others are
// the same triangles a new triangulation of the survivors would have, and passed already.
// Triangles whose three points share a line_id (a sliver along one laser line, e.g. on the
// convex hull) are no evidence either and are skipped; line_id may be empty.
// Returns, per point, whether it was removed.
std::vector<bool> RemoveSkinnyTriangleVertices(const std::vector<cv::Point2d>& points,
                                               const std::vector<int>& line_id, double min_angle_rad,
                                               double max_edge, int max_passes);

}  // namespace lasersnap
