#include "lasersnap/turntable/surface.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <numeric>
#include <unordered_map>

#include <Eigen/Eigenvalues>
#include <opencv2/imgproc.hpp>

#include "lasersnap/core/error.h"
#include "surface_internal.h"

namespace lasersnap::turntable {

namespace {

double MsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  return v[mid];
}

// PCA of the neighbourhood: centroid and the unit normal (smallest eigenvector).
void FitLocalPlane(const std::vector<cv::Vec3f>& points, const std::vector<int>& ids,
                   cv::Vec3d* centroid, cv::Vec3d* normal) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (int id : ids) c += Eigen::Vector3d(points[id][0], points[id][1], points[id][2]);
  c /= static_cast<double>(ids.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (int id : ids) {
    const Eigen::Vector3d d = Eigen::Vector3d(points[id][0], points[id][1], points[id][2]) - c;
    cov += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(cov);
  const Eigen::Vector3d n = solver.eigenvectors().col(0);
  *centroid = cv::Vec3d(c.x(), c.y(), c.z());
  *normal = cv::Vec3d(n.x(), n.y(), n.z());
}

}  // namespace

void MergeOptions::Check() const {
  if (outlier_neighbours < 2 || outlier_neighbours > 200) ThrowUsage("outlier neighbours must be 2-200");
  if (!(outlier_sigma_factor > 0.0)) ThrowUsage("outlier sigma factor must be positive");
  if (!(radius_mm > 0.0)) ThrowUsage("outlier radius must be positive");
  if (radius_min_neighbours < 0 || radius_min_neighbours > 200) ThrowUsage("radius neighbours must be 0-200");
  if (normal_neighbours < 3 || normal_neighbours > 200) ThrowUsage("normal neighbours must be 3-200");
  if (!(grid_cell_mm >= 0.0)) ThrowUsage("grid cell must be >= 0 mm");
}

SurfaceMethod ParseSurfaceMethod(const std::string& name) {
  if (name == "poisson") return SurfaceMethod::kPoisson;
  if (name == "alpha-wrap") return SurfaceMethod::kAlphaWrap;
  ThrowUsage("--surface must be 'poisson' or 'alpha-wrap', not '" + name + "'");
}

void SurfaceOptions::Check() const {
  if (!(poisson_spacing_factor > 0.0)) ThrowUsage("Poisson spacing factor must be positive");
  if (!(wrap_alpha_mm > 0.0) || !(wrap_offset_mm > 0.0)) ThrowUsage("alpha wrap alpha and offset must be positive");
  if (!(wrap_cell_mm >= 0.0)) ThrowUsage("alpha wrap cell must be >= 0 mm");
  if (base.enabled && !(base.spacing_mm > 0.0)) ThrowUsage("base spacing must be positive");
}

OrientedCloud MergeAndOrient(const std::vector<ScanPoint>& points, const MergeOptions& options,
                             MergeStats* stats) {
  options.Check();
  MergeStats st;
  st.input_points = points.size();
  OrientedCloud cloud;
  if (points.size() < 10) {
    if (stats) *stats = st;
    ThrowNothingToReconstruct("only " + std::to_string(points.size()) +
                              " laser points in the region of interest; nothing to merge");
  }
  std::vector<cv::Vec3f> xyz(points.size());
  for (size_t i = 0; i < points.size(); ++i) xyz[i] = points[i].point_in_object_mm;

  // Outliers: statistical (mean kNN distance) and radius (k-th neighbour too far).
  const int k = std::max(options.outlier_neighbours, options.radius_min_neighbours) + 1;
  std::vector<char> keep(points.size(), 1);
  {
    PointIndex index(xyz);
    const auto nn = index.Nearest(xyz, k);
    std::vector<double> mean_d(points.size(), 0.0);
    for (size_t i = 0; i < points.size(); ++i) {
      double sum = 0;
      int count = 0;
      for (size_t j = 1; j < nn[i].size() && static_cast<int>(j) <= options.outlier_neighbours; ++j) {
        sum += cv::norm(xyz[nn[i][j]] - xyz[i]);
        ++count;
      }
      mean_d[i] = count > 0 ? sum / count : 0.0;
      if (options.radius_min_neighbours > 0) {
        const size_t j = static_cast<size_t>(options.radius_min_neighbours);
        if (j >= nn[i].size() || cv::norm(xyz[nn[i][j]] - xyz[i]) > options.radius_mm) {
          keep[i] = 0;
          ++st.radius_outliers;
        }
      }
    }
    const double med = Median(mean_d);
    std::vector<double> dev(mean_d.size());
    for (size_t i = 0; i < mean_d.size(); ++i) dev[i] = std::abs(mean_d[i] - med);
    const double limit = med + options.outlier_sigma_factor * 1.4826 * Median(dev);
    for (size_t i = 0; i < points.size(); ++i) {
      if (keep[i] && mean_d[i] > limit) {
        keep[i] = 0;
        ++st.statistical_outliers;
      }
    }
  }
  std::vector<cv::Vec3f> kept_xyz, kept_cam;
  std::vector<cv::Vec3b> kept_rgb;
  if (options.grid_cell_mm > 0.0) {
    // Average the points of each grid cell (keeps the first point's camera for orientation).
    struct Cell {
      cv::Vec3d sum{0, 0, 0};
      cv::Vec3d rgb{0, 0, 0};
      int n = 0;
      cv::Vec3f cam;
    };
    std::unordered_map<uint64_t, Cell> cells;
    std::vector<uint64_t> order;
    const double inv = 1.0 / options.grid_cell_mm;
    for (size_t i = 0; i < points.size(); ++i) {
      if (!keep[i]) continue;
      const auto key = [&](int a) {
        return static_cast<uint64_t>(static_cast<int64_t>(std::floor(xyz[i][a] * inv)) + (1 << 20)) & 0x1FFFFF;
      };
      const uint64_t id = key(0) | (key(1) << 21) | (key(2) << 42);
      auto [it, inserted] = cells.try_emplace(id);
      if (inserted) {
        order.push_back(id);
        it->second.cam = points[i].camera_in_object_mm;
      }
      it->second.sum += cv::Vec3d(xyz[i]);
      it->second.rgb += cv::Vec3d(points[i].color_rgb[0], points[i].color_rgb[1], points[i].color_rgb[2]);
      ++it->second.n;
    }
    for (uint64_t id : order) {
      const Cell& c = cells[id];
      kept_xyz.emplace_back(c.sum / c.n);
      kept_cam.push_back(c.cam);
      const cv::Vec3d rgb = c.rgb / c.n;
      kept_rgb.emplace_back(cv::saturate_cast<uchar>(rgb[0]), cv::saturate_cast<uchar>(rgb[1]),
                            cv::saturate_cast<uchar>(rgb[2]));
    }
  } else {
    for (size_t i = 0; i < points.size(); ++i) {
      if (!keep[i]) continue;
      kept_xyz.push_back(xyz[i]);
      kept_cam.push_back(points[i].camera_in_object_mm);
      kept_rgb.push_back(points[i].color_rgb);
    }
  }
  if (kept_xyz.size() < 10) {
    ThrowNothingToReconstruct("fewer than 10 laser points survive outlier removal");
  }
  // PCA normals, each turned toward the camera that saw the point; points far off their
  // neighbours' plane (beyond plane_sigma_factor robust sigmas) are dropped as well.
  {
    std::vector<cv::Vec3f> normals(kept_xyz.size());
    std::vector<double> residual(kept_xyz.size());
    PointIndex index(kept_xyz);
    const auto nn = index.Nearest(kept_xyz, options.normal_neighbours);
    cv::parallel_for_(cv::Range(0, static_cast<int>(kept_xyz.size())), [&](const cv::Range& r) {
      for (int i = r.start; i < r.end; ++i) {
        cv::Vec3d c, n;
        FitLocalPlane(kept_xyz, nn[i], &c, &n);
        const cv::Vec3d to_camera = cv::Vec3d(kept_cam[i]) - cv::Vec3d(kept_xyz[i]);
        if (n.dot(to_camera) < 0) n = -n;
        normals[i] = cv::Vec3f(n);
        residual[i] = std::abs(n.dot(cv::Vec3d(kept_xyz[i]) - c));
      }
    });
    const double limit = options.plane_sigma_factor > 0
                             ? options.plane_sigma_factor * 1.4826 * Median(residual) + 1e-9
                             : 1e300;
    for (size_t i = 0; i < kept_xyz.size(); ++i) {
      if (residual[i] > limit) {
        ++st.plane_outliers;
        continue;
      }
      cloud.points_mm.push_back(kept_xyz[i]);
      cloud.normals.push_back(normals[i]);
      cloud.colors_rgb.push_back(kept_rgb[i]);
    }
  }
  st.output_points = cloud.size();
  if (stats) *stats = st;
  return cloud;
}

namespace {

// Points of a flat base below the object: the outline of the lowest few millimetres,
// projected onto the base plane, filled on a grid, normals pointing down.
void AddBasePoints(OrientedCloud& cloud, const BaseOptions& base, double* base_height) {
  const cv::Vec3d up = base.up_in_object / cv::norm(base.up_in_object);
  // Two axes spanning the base plane.
  cv::Vec3d e1 = std::abs(up[0]) < 0.9 ? cv::Vec3d(1, 0, 0) : cv::Vec3d(0, 1, 0);
  e1 = e1 - up * up.dot(e1);
  e1 /= cv::norm(e1);
  const cv::Vec3d e2 = up.cross(e1);
  double h_min = 1e300;
  for (const auto& p : cloud.points_mm) {
    h_min = std::min(h_min, up.dot(cv::Vec3d(p) - base.axis_point_in_object_mm));
  }
  std::vector<cv::Point2f> outline;
  for (const auto& p : cloud.points_mm) {
    const cv::Vec3d rel = cv::Vec3d(p) - base.axis_point_in_object_mm;
    if (up.dot(rel) < h_min + 3.0) outline.emplace_back(static_cast<float>(e1.dot(rel)), static_cast<float>(e2.dot(rel)));
  }
  *base_height = h_min;
  if (outline.size() < 3) return;
  std::vector<cv::Point2f> hull;
  cv::convexHull(outline, hull);
  const cv::Rect2f box = cv::boundingRect(hull);
  const cv::Vec3b grey(180, 180, 180);
  for (float a = box.x; a <= box.x + box.width; a += static_cast<float>(base.spacing_mm)) {
    for (float b = box.y; b <= box.y + box.height; b += static_cast<float>(base.spacing_mm)) {
      if (cv::pointPolygonTest(hull, cv::Point2f(a, b), true) < 0.5 * base.spacing_mm) continue;
      const cv::Vec3d p = base.axis_point_in_object_mm + up * h_min + e1 * a + e2 * b;
      cloud.points_mm.emplace_back(p);
      cloud.normals.emplace_back(-up);
      cloud.colors_rgb.push_back(grey);
    }
  }
}

// One point per occupied grid cell: the centroid of the cell's points (first-seen order).
std::vector<cv::Vec3f> GridCentroids(const std::vector<cv::Vec3f>& points_mm, double cell_mm) {
  struct Cell {
    cv::Vec3d sum{0, 0, 0};
    int n = 0;
  };
  std::unordered_map<uint64_t, int> index;
  index.reserve(points_mm.size());
  std::vector<Cell> cells;
  const double inv = 1.0 / cell_mm;
  for (const auto& p : points_mm) {
    const auto key = [&](int a) {
      return static_cast<uint64_t>(static_cast<int64_t>(std::floor(p[a] * inv)) + (1 << 20)) & 0x1FFFFF;
    };
    const uint64_t id = key(0) | (key(1) << 21) | (key(2) << 42);
    auto [it, inserted] = index.try_emplace(id, static_cast<int>(cells.size()));
    if (inserted) cells.emplace_back();
    cells[it->second].sum += cv::Vec3d(p);
    ++cells[it->second].n;
  }
  std::vector<cv::Vec3f> out;
  out.reserve(cells.size());
  for (const Cell& c : cells) out.emplace_back(c.sum / c.n);
  return out;
}

double SignedVolume(const Mesh& mesh) {
  double v = 0;
  for (const auto& f : mesh.faces) {
    const cv::Vec3d a(mesh.vertices_mm[f[0]]), b(mesh.vertices_mm[f[1]]), c(mesh.vertices_mm[f[2]]);
    v += a.dot(b.cross(c)) / 6.0;
  }
  return v;
}

}  // namespace

Mesh ReconstructSurface(const OrientedCloud& input, const SurfaceOptions& options,
                        std::vector<std::pair<std::string, double>>* stage_ms) {
  options.Check();
  if (input.size() < 50) {
    ThrowNothingToReconstruct("only " + std::to_string(input.size()) + " points to mesh (need 50)");
  }
  auto t0 = std::chrono::steady_clock::now();
  OrientedCloud cloud = input;
  double base_height = 0;
  if (options.base.enabled) AddBasePoints(cloud, options.base, &base_height);
  Mesh mesh;
  if (options.method == SurfaceMethod::kPoisson) {
    mesh = internal::PoissonSurface(cloud, options.poisson_spacing_factor);
    if (stage_ms) stage_ms->emplace_back("poisson", MsSince(t0));
  } else {
    mesh = internal::AlphaWrapSurface(
        options.wrap_cell_mm > 0 ? GridCentroids(cloud.points_mm, options.wrap_cell_mm) : cloud.points_mm,
        options.wrap_alpha_mm, options.wrap_offset_mm);
    if (stage_ms) stage_ms->emplace_back("alpha wrap", MsSince(t0));
  }
  t0 = std::chrono::steady_clock::now();
  if (SignedVolume(mesh) < 0) {
    for (auto& f : mesh.faces) std::swap(f[1], f[2]);
  }
  PointIndex index(cloud.points_mm);
  const int k = 20;
  const auto nn = index.Nearest(mesh.vertices_mm, k);
  if (options.project_to_points) {
    // Pull the offset shell back onto the points: project each vertex on the PCA plane of its
    // nearest points, when they are close (vertices bridging unseen gaps stay).
    const double reach = options.method == SurfaceMethod::kAlphaWrap ? options.wrap_offset_mm + options.wrap_alpha_mm : 2.0;
    cv::parallel_for_(cv::Range(0, static_cast<int>(mesh.vertices_mm.size())), [&](const cv::Range& r) {
      for (int i = r.start; i < r.end; ++i) {
        if (nn[i].empty()) continue;
        const cv::Vec3d v(mesh.vertices_mm[i]);
        if (cv::norm(cv::Vec3d(cloud.points_mm[nn[i][0]]) - v) > reach) continue;
        cv::Vec3d c, n;
        FitLocalPlane(cloud.points_mm, nn[i], &c, &n);
        mesh.vertices_mm[i] = cv::Vec3f(v - n * n.dot(v - c));
      }
    });
  }
  if (options.base.enabled) {
    const cv::Vec3d up = options.base.up_in_object / cv::norm(options.base.up_in_object);
    for (auto& v : mesh.vertices_mm) {
      const double h = up.dot(cv::Vec3d(v) - options.base.axis_point_in_object_mm);
      if (h < base_height) v = cv::Vec3f(cv::Vec3d(v) + up * (base_height - h));
    }
  }
  if (options.color_vertices && !cloud.colors_rgb.empty()) {
    mesh.colors_rgb.resize(mesh.vertices_mm.size());
    for (size_t i = 0; i < mesh.vertices_mm.size(); ++i) {
      mesh.colors_rgb[i] = nn[i].empty() ? cv::Vec3b(180, 180, 180) : cloud.colors_rgb[nn[i][0]];
    }
  }
  // Area-weighted vertex normals.
  std::vector<cv::Vec3d> normals(mesh.vertices_mm.size(), cv::Vec3d(0, 0, 0));
  for (const auto& f : mesh.faces) {
    const cv::Vec3d a(mesh.vertices_mm[f[0]]), b(mesh.vertices_mm[f[1]]), c(mesh.vertices_mm[f[2]]);
    const cv::Vec3d n = (b - a).cross(c - a);
    for (int j = 0; j < 3; ++j) normals[f[j]] += n;
  }
  mesh.normals.resize(normals.size());
  for (size_t i = 0; i < normals.size(); ++i) {
    const double len = cv::norm(normals[i]);
    mesh.normals[i] = len > 0 ? cv::Vec3f(normals[i] / len) : cv::Vec3f(0, 0, 1);
  }
  if (stage_ms) stage_ms->emplace_back("mesh finish", MsSince(t0));
  return mesh;
}

TopologyReport CheckTopology(const Mesh& mesh) {
  TopologyReport r;
  r.vertices = mesh.vertices_mm.size();
  r.faces = mesh.faces.size();
  // Directed edge counts per undirected edge.
  struct EdgeUse {
    int forward = 0, backward = 0;
  };
  std::unordered_map<uint64_t, EdgeUse> edges;
  edges.reserve(mesh.faces.size() * 2);
  std::vector<std::vector<std::pair<int, int>>> links(mesh.vertices_mm.size());
  for (const auto& f : mesh.faces) {
    if (f[0] == f[1] || f[1] == f[2] || f[0] == f[2]) {
      ++r.degenerate_faces;
      continue;
    }
    for (int j = 0; j < 3; ++j) {
      const int a = f[j], b = f[(j + 1) % 3];
      const uint64_t key = (static_cast<uint64_t>(std::min(a, b)) << 32) | static_cast<uint32_t>(std::max(a, b));
      auto& use = edges[key];
      (a < b ? use.forward : use.backward)++;
      links[f[j]].emplace_back(f[(j + 1) % 3], f[(j + 2) % 3]);
    }
  }
  r.edges = edges.size();
  for (const auto& [key, use] : edges) {
    const int total = use.forward + use.backward;
    if (total == 1) ++r.boundary_edges;
    else if (total > 2) ++r.non_manifold_edges;
    else if (use.forward != 1) ++r.misoriented_edges;
  }
  // A vertex is manifold when the link edges of its faces form one connected chain.
  for (const auto& link : links) {
    if (link.empty()) continue;
    std::unordered_map<int, int> parent;
    std::function<int(int)> find = [&](int x) {
      while (parent[x] != x) x = parent[x] = parent[parent[x]];
      return x;
    };
    for (const auto& [a, b] : link) {
      parent.try_emplace(a, a);
      parent.try_emplace(b, b);
      parent[find(a)] = find(b);
    }
    int roots = 0;
    for (const auto& [x, p] : parent) roots += (find(x) == x);
    if (roots != 1) ++r.non_manifold_vertices;
  }
  r.euler_characteristic = static_cast<int>(r.vertices) - static_cast<int>(r.edges) + static_cast<int>(r.faces);
  return r;
}

}  // namespace lasersnap::turntable
