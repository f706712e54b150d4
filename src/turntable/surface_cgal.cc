// The only turntable file with CGAL headers (slow to compile): kd-tree neighbour search,
// Poisson surface reconstruction and alpha wrapping.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <string>
#include <unordered_map>

#include <boost/iterator/counting_iterator.hpp>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Orthogonal_k_neighbor_search.h>
#include <CGAL/Random.h>
#include <CGAL/Search_traits_3.h>
#include <CGAL/Search_traits_adapter.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/alpha_wrap_3.h>
#include <CGAL/compute_average_spacing.h>
#include <CGAL/poisson_surface_reconstruction.h>
#include <CGAL/property_map.h>

#include <opencv2/core.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/turntable/surface.h"
#include "surface_internal.h"

namespace lasersnap::turntable {

namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point3 = Kernel::Point_3;
using Vector3 = Kernel::Vector_3;
using SurfaceMesh = CGAL::Surface_mesh<Point3>;

struct IndexPointMap {
  using value_type = Point3;
  using reference = const value_type&;
  using key_type = std::size_t;
  using category = boost::lvalue_property_map_tag;
  const std::vector<Point3>* points = nullptr;
  friend reference get(const IndexPointMap& map, key_type i) { return (*map.points)[i]; }
};

using TraitsBase = CGAL::Search_traits_3<Kernel>;
using Traits = CGAL::Search_traits_adapter<std::size_t, IndexPointMap, TraitsBase>;
using KNeighbourSearch = CGAL::Orthogonal_k_neighbor_search<Traits>;
using Tree = KNeighbourSearch::Tree;
using Distance = KNeighbourSearch::Distance;

Mesh ToMesh(const SurfaceMesh& sm) {
  Mesh mesh;
  std::unordered_map<std::size_t, int> index;
  index.reserve(sm.number_of_vertices());
  for (auto v : sm.vertices()) {
    const Point3& p = sm.point(v);
    index[static_cast<std::size_t>(v)] = static_cast<int>(mesh.vertices_mm.size());
    mesh.vertices_mm.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()),
                                  static_cast<float>(p.z()));
  }
  for (auto f : sm.faces()) {
    int ids[3], n = 0;
    for (auto v : CGAL::vertices_around_face(sm.halfedge(f), sm)) {
      if (n < 3) ids[n] = index[static_cast<std::size_t>(v)];
      ++n;
    }
    if (n != 3) throw Error(ExitCode::kOther, "surface reconstruction produced a non-triangle face");
    mesh.faces.emplace_back(ids[0], ids[1], ids[2]);
  }
  return mesh;
}

}  // namespace

struct PointIndex::Impl {
  std::vector<Point3> points;
  IndexPointMap map;
  std::unique_ptr<Tree> tree;
};

PointIndex::PointIndex(const std::vector<cv::Vec3f>& points_mm) : points_(points_mm) {
  impl_ = new Impl;
  impl_->points.reserve(points_mm.size());
  for (const auto& p : points_mm) impl_->points.emplace_back(p[0], p[1], p[2]);
  impl_->map.points = &impl_->points;
  impl_->tree = std::make_unique<Tree>(boost::counting_iterator<std::size_t>(0),
                                       boost::counting_iterator<std::size_t>(impl_->points.size()),
                                       Tree::Splitter(), Traits(impl_->map));
  impl_->tree->build();
}

PointIndex::~PointIndex() { delete impl_; }

std::vector<std::vector<int>> PointIndex::Nearest(const std::vector<cv::Vec3f>& queries, int k) const {
  std::vector<std::vector<int>> out(queries.size());
  if (points_.empty() || k <= 0) return out;
  const unsigned kk = static_cast<unsigned>(std::min<size_t>(k, points_.size()));
  cv::parallel_for_(cv::Range(0, static_cast<int>(queries.size())), [&](const cv::Range& r) {
    Distance distance(impl_->map);
    for (int i = r.start; i < r.end; ++i) {
      const Point3 q(queries[i][0], queries[i][1], queries[i][2]);
      KNeighbourSearch search(*impl_->tree, q, kk, 0, true, distance);
      out[i].reserve(kk);
      for (auto it = search.begin(); it != search.end(); ++it) {
        out[i].push_back(static_cast<int>(it->first));
      }
    }
  });
  return out;
}

namespace internal {

double AverageSpacingMm(const std::vector<cv::Vec3f>& points_mm, int k) {
  std::vector<Point3> pts;
  pts.reserve(points_mm.size());
  for (const auto& p : points_mm) pts.emplace_back(p[0], p[1], p[2]);
  return CGAL::compute_average_spacing<CGAL::Sequential_tag>(pts, static_cast<unsigned>(k));
}

Mesh PoissonSurface(const OrientedCloud& cloud, double spacing_factor) {
  using PointNormal = std::pair<Point3, Vector3>;
  std::vector<PointNormal> pn;
  pn.reserve(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) {
    const auto& p = cloud.points_mm[i];
    const auto& n = cloud.normals[i];
    pn.emplace_back(Point3(p[0], p[1], p[2]), Vector3(n[0], n[1], n[2]));
  }
  std::vector<Point3> pts;
  pts.reserve(pn.size());
  for (const auto& x : pn) pts.push_back(x.first);
  const double spacing = CGAL::compute_average_spacing<CGAL::Sequential_tag>(pts, 6u);
  SurfaceMesh sm;
  // The surface mesher seeds its initial points from CGAL's default generator, whose seed is
  // the clock: the same cloud gave a different mesh every run (max error 0.48-0.75 mm on the
  // virtual turntable). A fixed seed makes a scan reproducible.
  CGAL::get_default_random() = CGAL::Random(0);
  const bool ok = CGAL::poisson_surface_reconstruction_delaunay(
      pn.begin(), pn.end(), CGAL::First_of_pair_property_map<PointNormal>(),
      CGAL::Second_of_pair_property_map<PointNormal>(), sm, spacing * spacing_factor);
  if (!ok || sm.number_of_faces() == 0) {
    throw Error(ExitCode::kOther, "Poisson surface reconstruction failed (try --surface alpha-wrap)");
  }
  return ToMesh(sm);
}

Mesh AlphaWrapSurface(const std::vector<cv::Vec3f>& points_mm, double alpha_mm, double offset_mm) {
  std::vector<Point3> pts;
  pts.reserve(points_mm.size());
  for (const auto& p : points_mm) pts.emplace_back(p[0], p[1], p[2]);
  SurfaceMesh sm;
  CGAL::alpha_wrap_3(pts, alpha_mm, offset_mm, sm);
  if (sm.number_of_faces() == 0) throw Error(ExitCode::kOther, "alpha wrapping produced no surface");
  return ToMesh(sm);
}

}  // namespace internal

}  // namespace lasersnap::turntable
