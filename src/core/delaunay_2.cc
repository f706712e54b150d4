#include "lasersnap/core/delaunay_2.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <CGAL/Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Spatial_sort_traits_adapter_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>
#include <CGAL/spatial_sort.h>

namespace lasersnap {

namespace {
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Vb = CGAL::Triangulation_vertex_base_with_info_2<int, Kernel>;
using Tds = CGAL::Triangulation_data_structure_2<Vb>;
using Delaunay = CGAL::Delaunay_triangulation_2<Kernel, Tds>;

// Inserted along a Hilbert curve (each point located from the face of the one before). The
// curve splits cells at their middle, not their median: CGAL's range insert uses the median,
// whose selections cost a quarter of the whole build on these few thousand samples (head at
// 640 px, 6.7k points: 3.8 -> 3.3 ms).
void Build(const std::vector<cv::Point2d>& points, Delaunay& dt) {
  std::vector<Kernel::Point_2> p;
  p.reserve(points.size());
  for (const cv::Point2d& q : points) p.emplace_back(q.x, q.y);
  std::vector<std::size_t> order(points.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  using Traits = CGAL::Spatial_sort_traits_adapter_2<Kernel, CGAL::Pointer_property_map<Kernel::Point_2>::type>;
  CGAL::spatial_sort(order.begin(), order.end(), Traits(CGAL::make_property_map(p)), CGAL::Hilbert_sort_middle_policy());
  Delaunay::Face_handle hint;
  for (const std::size_t i : order) {
    const auto before = dt.number_of_vertices();
    const Delaunay::Vertex_handle v = dt.insert(p[i], hint);
    const int id = static_cast<int>(i);
    // Of duplicate points the lowest id stays, whatever the order of insertion.
    v->info() = dt.number_of_vertices() > before ? id : std::min(v->info(), id);
    hint = v->face();
  }
}

std::vector<cv::Vec3i> FiniteFaces(const Delaunay& dt) {
  std::vector<cv::Vec3i> faces;
  faces.reserve(static_cast<size_t>(dt.number_of_faces()));
  for (auto f = dt.finite_faces_begin(); f != dt.finite_faces_end(); ++f) {
    faces.emplace_back(f->vertex(0)->info(), f->vertex(1)->info(), f->vertex(2)->info());
  }
  return faces;
}

}  // namespace

// The smallest angle is opposite the shortest edge, so one cosine decides it, without acos.
int SkinnyVertex(const cv::Point2d p[3], double cos_min_angle, double max_edge) {
  double len2[3];
  for (int k = 0; k < 3; ++k) {
    const cv::Point2d e = p[(k + 1) % 3] - p[(k + 2) % 3];  // edge opposite vertex k
    len2[k] = e.dot(e);
    if (len2[k] > max_edge * max_edge) return -1;
  }
  const int k = static_cast<int>(std::min_element(len2, len2 + 3) - len2);
  const double b2 = len2[(k + 1) % 3], c2 = len2[(k + 2) % 3];
  if (b2 <= 0 || c2 <= 0) return -1;
  const double cosine = (b2 + c2 - len2[k]) / (2 * std::sqrt(b2 * c2));
  return cosine > cos_min_angle ? k : -1;
}

std::vector<cv::Vec3i> Delaunay2D(const std::vector<cv::Point2d>& points) {
  Delaunay dt;
  Build(points, dt);
  return FiniteFaces(dt);
}

struct EditableDelaunay2D::Impl {
  Delaunay dt;
  std::vector<Delaunay::Vertex_handle> vertex;  // by id; null where no point has that id
  Delaunay::Face_handle hint;

  void Index() {
    vertex.clear();
    for (auto v = dt.finite_vertices_begin(); v != dt.finite_vertices_end(); ++v) Track(v);
  }
  void Track(Delaunay::Vertex_handle v) {
    const auto id = static_cast<size_t>(v->info());
    if (id >= vertex.size()) vertex.resize(id + 1, Delaunay::Vertex_handle());
    vertex[id] = v;
  }
};

EditableDelaunay2D::EditableDelaunay2D(const std::vector<cv::Point2d>& points) : impl_(std::make_unique<Impl>()) {
  Build(points, impl_->dt);
  impl_->Index();
}

EditableDelaunay2D::~EditableDelaunay2D() = default;

void EditableDelaunay2D::Remove(int id) {
  if (id < 0 || id >= static_cast<int>(impl_->vertex.size()) || impl_->vertex[id] == Delaunay::Vertex_handle()) return;
  impl_->dt.remove(impl_->vertex[id]);
  impl_->vertex[id] = Delaunay::Vertex_handle();
  impl_->hint = Delaunay::Face_handle();
}

void EditableDelaunay2D::Insert(const cv::Point2d& p, int id) {
  CV_Assert(id >= 0);
  // Consecutive insertions are usually neighbours (filled samples run along a line): start the
  // point location at the face of the previous one.
  const auto before = impl_->dt.number_of_vertices();
  const Delaunay::Vertex_handle v = impl_->dt.insert(Kernel::Point_2(p.x, p.y), impl_->hint);
  if (impl_->dt.number_of_vertices() > before) {  // a duplicate keeps the first id
    v->info() = id;
    impl_->Track(v);
  }
  impl_->hint = v->face();
}

void EditableDelaunay2D::Renumber(const std::vector<int>& new_id) {
  // Checked whole before any id changes: a bad map leaves the triangulation as it was.
  for (auto v = impl_->dt.finite_vertices_begin(); v != impl_->dt.finite_vertices_end(); ++v) {
    CV_Assert(v->info() < static_cast<int>(new_id.size()) && new_id[v->info()] >= 0);
  }
  for (auto v = impl_->dt.finite_vertices_begin(); v != impl_->dt.finite_vertices_end(); ++v) v->info() = new_id[v->info()];
  impl_->Index();
}

std::vector<cv::Vec3i> EditableDelaunay2D::Faces() const { return FiniteFaces(impl_->dt); }

std::vector<int> EditableDelaunay2D::RemoveSkinnyTriangleVertices(const std::vector<cv::Point2d>& metric_point,
                                                                  const std::vector<int>& line_id,
                                                                  double min_angle_rad, double max_edge,
                                                                  int max_passes) {
  std::vector<int> removed;
  Delaunay& dt = impl_->dt;
  if (dt.dimension() < 2 || max_passes <= 0) return removed;
  for (auto v = dt.finite_vertices_begin(); v != dt.finite_vertices_end(); ++v) {
    CV_Assert(v->info() < static_cast<int>(metric_point.size()));
    CV_Assert(line_id.empty() || v->info() < static_cast<int>(line_id.size()));
  }
  const double cos_min_angle = std::cos(min_angle_rad);

  std::vector<Delaunay::Face_handle> to_test;
  to_test.reserve(static_cast<size_t>(dt.number_of_faces()));
  for (auto f = dt.finite_faces_begin(); f != dt.finite_faces_end(); ++f) to_test.push_back(f);

  for (int pass = 0; pass < max_passes && !to_test.empty(); ++pass) {
    std::vector<Delaunay::Vertex_handle> doomed;
    std::vector<char> marked(metric_point.size(), 0);
    for (const Delaunay::Face_handle& f : to_test) {
      const int id[3] = {f->vertex(0)->info(), f->vertex(1)->info(), f->vertex(2)->info()};
      // One vertex per skinny triangle: skip if this triangle already lost one.
      if (marked[id[0]] || marked[id[1]] || marked[id[2]]) continue;
      if (!line_id.empty() && line_id[id[0]] == line_id[id[1]] && line_id[id[1]] == line_id[id[2]]) continue;
      const cv::Point2d p[3] = {metric_point[id[0]], metric_point[id[1]], metric_point[id[2]]};
      const int k = SkinnyVertex(p, cos_min_angle, max_edge);
      if (k < 0) continue;
      marked[id[k]] = 1;
      doomed.push_back(f->vertex(k));
    }
    if (doomed.empty()) break;
    // The neighbours of the removed vertices carry the new triangles that fill their holes.
    std::vector<Delaunay::Vertex_handle> around;
    for (const Delaunay::Vertex_handle& v : doomed) {
      auto c = dt.incident_vertices(v), done = c;
      do {
        if (!dt.is_infinite(c) && !marked[c->info()]) around.push_back(c);
      } while (++c != done);
    }
    for (const Delaunay::Vertex_handle& v : doomed) {
      removed.push_back(v->info());
      impl_->vertex[v->info()] = Delaunay::Vertex_handle();
      dt.remove(v);
    }
    impl_->hint = Delaunay::Face_handle();
    to_test.clear();
    if (pass + 1 == max_passes || dt.dimension() < 2) break;
    std::sort(around.begin(), around.end());
    around.erase(std::unique(around.begin(), around.end()), around.end());
    for (const Delaunay::Vertex_handle& v : around) {
      auto f = dt.incident_faces(v), done = f;
      do {
        if (!dt.is_infinite(f)) to_test.push_back(f);
      } while (++f != done);
    }
    // Each face once, in an order that does not depend on memory addresses (reproducible runs).
    std::vector<std::pair<cv::Vec3i, Delaunay::Face_handle>> keyed;
    keyed.reserve(to_test.size());
    for (const Delaunay::Face_handle& f : to_test) {
      int id[3] = {f->vertex(0)->info(), f->vertex(1)->info(), f->vertex(2)->info()};
      std::sort(id, id + 3);
      keyed.emplace_back(cv::Vec3i(id[0], id[1], id[2]), f);
    }
    const auto less = [](const auto& a, const auto& b) {
      return std::lexicographical_compare(a.first.val, a.first.val + 3, b.first.val, b.first.val + 3);
    };
    std::sort(keyed.begin(), keyed.end(), less);
    to_test.clear();
    for (size_t i = 0; i < keyed.size(); ++i) {
      if (i == 0 || keyed[i].first != keyed[i - 1].first) to_test.push_back(keyed[i].second);
    }
  }
  return removed;
}

std::vector<bool> RemoveSkinnyTriangleVertices(const std::vector<cv::Point2d>& points,
                                               const std::vector<int>& line_id, double min_angle_rad,
                                               double max_edge, int max_passes) {
  std::vector<bool> removed(points.size(), false);
  if (points.size() < 3 || max_passes <= 0) return removed;
  EditableDelaunay2D dt(points);
  for (const int id : dt.RemoveSkinnyTriangleVertices(points, line_id, min_angle_rad, max_edge, max_passes)) {
    removed[id] = true;
  }
  return removed;
}

}  // namespace lasersnap
