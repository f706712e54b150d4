#include "lasersnap/turntable/agreement.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <random>

#include <Eigen/Dense>

#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"
#include "lasersnap/turntable/surface.h"

namespace lasersnap::turntable {

namespace {

constexpr int kPlaneNeighbours = 20;

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  return v[mid];
}

// Centroid and unit normal of points[ids].
// Returns false when the neighbours are nearly collinear (one stripe): no plane then.
bool LocalPlane(const std::vector<cv::Vec3f>& points, const std::vector<int>& ids, Eigen::Vector3d* c,
                Eigen::Vector3d* n) {
  *c = Eigen::Vector3d::Zero();
  for (int id : ids) *c += Eigen::Vector3d(points[id][0], points[id][1], points[id][2]);
  *c /= static_cast<double>(ids.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (int id : ids) {
    const Eigen::Vector3d d = Eigen::Vector3d(points[id][0], points[id][1], points[id][2]) - *c;
    cov += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(cov);
  *n = solver.eigenvectors().col(0);
  return solver.eigenvalues()[1] > 0.02 * solver.eigenvalues()[2];
}

// One direction of the agreement: distances of `from` to the surface of `to`.
void Distances(const std::vector<cv::Vec3f>& from, const std::vector<cv::Vec3f>& to, double reach,
               std::vector<double>* nn_d, std::vector<double>* plane_d) {
  if (from.empty() || to.size() < kPlaneNeighbours) return;
  PointIndex index(to);
  const auto nn = index.Nearest(from, kPlaneNeighbours);
  for (size_t i = 0; i < from.size(); ++i) {
    if (nn[i].empty()) continue;
    const double d0 = cv::norm(from[i] - to[nn[i][0]]);
    if (d0 > reach) continue;
    Eigen::Vector3d c, n;
    if (!LocalPlane(to, nn[i], &c, &n)) continue;
    nn_d->push_back(d0);
    plane_d->push_back(std::abs(n.dot(Eigen::Vector3d(from[i][0], from[i][1], from[i][2]) - c)));
  }
}

Eigen::Vector3d E(const cv::Vec3d& v) { return {v[0], v[1], v[2]}; }
cv::Vec3d C(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

// Two unit vectors perpendicular to n.
void Perpendiculars(const Eigen::Vector3d& n, Eigen::Vector3d* e1, Eigen::Vector3d* e2) {
  Eigen::Vector3d t = std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  *e1 = (t - n * n.dot(t)).normalized();
  *e2 = n.cross(*e1);
}

}  // namespace

AgreementStats MeasureAgreement(const std::vector<cv::Vec3f>& a, const std::vector<cv::Vec3f>& b,
                                double max_distance_mm) {
  std::vector<double> nn_d, plane_d;
  Distances(a, b, max_distance_mm, &nn_d, &plane_d);
  Distances(b, a, max_distance_mm, &nn_d, &plane_d);
  AgreementStats s;
  s.pairs = nn_d.size();
  s.median_nn_mm = Median(nn_d);
  s.median_point_to_surface_mm = Median(plane_d);
  double sq = 0;
  for (double d : plane_d) sq += d * d;
  s.rms_point_to_surface_mm = plane_d.empty() ? 0.0 : std::sqrt(sq / plane_d.size());
  return s;
}

}  // namespace lasersnap::turntable

// ====================================================================== surface agreement
namespace lasersnap::turntable {

namespace {

constexpr int kMeshNeighbours = 8;
constexpr double kFootTolerance = 0.05;  // barycentric slack: a foot on a shared edge counts

// Foot of p's perpendicular on the plane of triangle (a, b, c): when it lies inside (within
// the tolerance), the unit normal and the signed distance along it.
bool FootInTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                    const Eigen::Vector3d& c, Eigen::Vector3d* n_out, double* d_out) {
  Eigen::Vector3d n = (b - a).cross(c - a);
  const double area2 = n.norm();
  if (!(area2 > 1e-12)) return false;
  n /= area2;
  const double d = n.dot(p - a);
  const Eigen::Vector3d q = p - d * n;
  const double wa = n.dot((b - q).cross(c - q)) / area2;
  const double wb = n.dot((c - q).cross(a - q)) / area2;
  const double wc = 1.0 - wa - wb;
  if (wa < -kFootTolerance || wb < -kFootTolerance || wc < -kFootTolerance) return false;
  *n_out = n;
  *d_out = d;
  return true;
}

Eigen::Vector3d Ev(const cv::Vec3f& v) { return {v[0], v[1], v[2]}; }

// The mesh with its vertex index and vertex -> triangles.
struct IndexedMesh {
  LadderMesh mesh;
  std::unique_ptr<PointIndex> index;
  std::vector<std::vector<int>> incident;
  explicit IndexedMesh(LadderMesh m) : mesh(std::move(m)) {
    incident.assign(mesh.vertices_mm.size(), {});
    for (size_t t = 0; t < mesh.triangles.size(); ++t) {
      for (int k = 0; k < 3; ++k) incident[static_cast<size_t>(mesh.triangles[t][k])].push_back(static_cast<int>(t));
    }
    if (!mesh.vertices_mm.empty()) index = std::make_unique<PointIndex>(mesh.vertices_mm);
  }
};

struct MeshMatch {
  int query = -1;  // index into the query list
  int triangle = -1;
  Eigen::Vector3d normal;  // unit, toward the camera of the triangle's first vertex
  double signed_mm = 0;
};

// Each query against the mesh: the nearest triangle (among those around its kMeshNeighbours
// nearest vertices) whose plane the query's foot falls inside, within reach.
std::vector<MeshMatch> MatchToMesh(const std::vector<cv::Vec3f>& queries, const IndexedMesh& m,
                                   const std::vector<cv::Vec3f>& vertex_camera_mm, double reach) {
  std::vector<MeshMatch> out;
  if (!m.index || queries.empty()) return out;
  const auto nn = m.index->Nearest(queries, kMeshNeighbours);
  for (size_t i = 0; i < queries.size(); ++i) {
    const Eigen::Vector3d p = Ev(queries[i]);
    MeshMatch best;
    double best_abs = reach;
    for (int v : nn[i]) {
      for (int t : m.incident[static_cast<size_t>(v)]) {
        const cv::Vec3i& tri = m.mesh.triangles[static_cast<size_t>(t)];
        Eigen::Vector3d n;
        double d;
        if (!FootInTriangle(p, Ev(m.mesh.vertices_mm[tri[0]]), Ev(m.mesh.vertices_mm[tri[1]]),
                            Ev(m.mesh.vertices_mm[tri[2]]), &n, &d)) {
          continue;
        }
        if (std::abs(d) < best_abs) {
          const Eigen::Vector3d cam = Ev(vertex_camera_mm[static_cast<size_t>(tri[0])]);
          if (n.dot(cam - Ev(m.mesh.vertices_mm[tri[0]])) < 0) {
            n = -n;
            d = -d;
          }
          best_abs = std::abs(d);
          best = {static_cast<int>(i), t, n, d};
        }
      }
    }
    if (best.triangle >= 0) out.push_back(best);
  }
  return out;
}

std::vector<int> EvenSubset(size_t n, int max_points) {
  std::vector<int> ids;
  const size_t m = std::min(n, static_cast<size_t>(std::max(1, max_points)));
  for (size_t k = 0; k < m; ++k) ids.push_back(static_cast<int>(k * n / m));
  return ids;
}

double MedianOf(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(mid), v.end());
  return v[mid];
}

double QuantileOf(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const size_t k = static_cast<size_t>(q * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

}  // namespace

LadderMesh BuildLadderMesh(const std::vector<ScanPoint>& points, double max_edge_mm) {
  LadderMesh out;
  out.vertices_mm.reserve(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    out.vertices_mm.push_back(points[i].point_in_object_mm);
    out.vertex_point.push_back(static_cast<int>(i));
  }
  // Stripes: one per (table position, laser), rows -> point.
  std::map<std::pair<long long, int>, std::map<int, int>> stripes;
  for (size_t i = 0; i < points.size(); ++i) {
    const long long key = std::llround(points[i].position * 1000.0);
    stripes[{key, points[i].laser}][static_cast<int>(std::lround(points[i].pixel[1]))] = static_cast<int>(i);
  }
  // Row step: the most common gap between consecutive rows of a stripe.
  std::map<int, int> gap_count;
  for (const auto& [key, rows] : stripes) {
    for (auto it = rows.begin(); std::next(it) != rows.end(); ++it) ++gap_count[std::next(it)->first - it->first];
  }
  int step = 1, best_count = 0;
  for (const auto& [gap, count] : gap_count) {
    if (count > best_count) {
      best_count = count;
      step = gap;
    }
  }
  // Consecutive positions of the same laser, gap not larger than 1.5 x the typical gap.
  std::map<int, std::vector<std::pair<long long, const std::map<int, int>*>>> by_laser;
  for (const auto& [key, rows] : stripes) by_laser[key.second].push_back({key.first, &rows});
  const double max_edge2 = max_edge_mm * max_edge_mm;
  auto edge_ok = [&](int a, int b) {
    const cv::Vec3f d = out.vertices_mm[static_cast<size_t>(a)] - out.vertices_mm[static_cast<size_t>(b)];
    return d.dot(d) <= max_edge2;
  };
  auto add = [&](int a, int b, int c) {
    if (edge_ok(a, b) && edge_ok(b, c) && edge_ok(c, a)) out.triangles.emplace_back(a, b, c);
  };
  for (const auto& [laser, list] : by_laser) {
    std::vector<double> gaps;
    for (size_t k = 1; k < list.size(); ++k) gaps.push_back(static_cast<double>(list[k].first - list[k - 1].first));
    const double typical = MedianOf(gaps);
    for (size_t k = 1; k < list.size(); ++k) {
      if (static_cast<double>(list[k].first - list[k - 1].first) > 1.5 * typical) continue;
      const auto& ra = *list[k - 1].second;
      const auto& rb = *list[k].second;
      auto find = [](const std::map<int, int>& r, int v) {
        const auto it = r.find(v);
        return it == r.end() ? -1 : it->second;
      };
      // Rows present in either stripe.
      std::vector<int> rows;
      for (const auto& [v, id] : ra) rows.push_back(v);
      for (const auto& [v, id] : rb) rows.push_back(v);
      std::sort(rows.begin(), rows.end());
      rows.erase(std::unique(rows.begin(), rows.end()), rows.end());
      for (int v : rows) {
        const int a0 = find(ra, v), a1 = find(ra, v + step), b0 = find(rb, v), b1 = find(rb, v + step);
        const int present = (a0 >= 0) + (a1 >= 0) + (b0 >= 0) + (b1 >= 0);
        if (present == 4) {
          add(a0, a1, b0);
          add(a1, b1, b0);
        } else if (present == 3) {
          std::vector<int> ids;
          for (int id : {a0, a1, b1, b0}) {
            if (id >= 0) ids.push_back(id);
          }
          add(ids[0], ids[1], ids[2]);
        }
      }
    }
  }
  return out;
}

SurfaceAgreement MeasureSurfaceAgreement(const std::vector<ScanPoint>& a, const std::vector<ScanPoint>& b,
                                         const SurfaceAgreementOptions& options) {
  SurfaceAgreement s;
  const IndexedMesh ma(BuildLadderMesh(a, options.max_edge_mm));
  const IndexedMesh mb(BuildLadderMesh(b, options.max_edge_mm));
  auto cams = [](const std::vector<ScanPoint>& p) {
    std::vector<cv::Vec3f> c;
    c.reserve(p.size());
    for (const auto& x : p) c.push_back(x.camera_in_object_mm);
    return c;
  };
  auto queries = [&](const std::vector<ScanPoint>& p) {
    std::vector<cv::Vec3f> q;
    for (int id : EvenSubset(p.size(), options.max_points)) q.push_back(p[static_cast<size_t>(id)].point_in_object_mm);
    return q;
  };
  const auto ab = MatchToMesh(queries(a), mb, cams(b), options.max_distance_mm);
  const auto ba = MatchToMesh(queries(b), ma, cams(a), options.max_distance_mm);
  std::vector<double> all, d_ab, d_ba, signed_ab;
  for (const auto& m : ab) {
    d_ab.push_back(std::abs(m.signed_mm));
    signed_ab.push_back(m.signed_mm);
  }
  for (const auto& m : ba) d_ba.push_back(std::abs(m.signed_mm));
  all = d_ab;
  all.insert(all.end(), d_ba.begin(), d_ba.end());
  s.pairs_ab = ab.size();
  s.pairs_ba = ba.size();
  s.median_mm = MedianOf(all);
  s.median_ab_mm = MedianOf(d_ab);
  s.median_ba_mm = MedianOf(d_ba);
  s.median_signed_ab_mm = MedianOf(signed_ab);
  double sq = 0;
  for (double d : all) sq += d * d;
  s.rms_mm = all.empty() ? 0.0 : std::sqrt(sq / static_cast<double>(all.size()));
  s.p90_mm = QuantileOf(all, 0.9);
  return s;
}

}  // namespace lasersnap::turntable

// ====================================================================== well-posed refinement
namespace lasersnap::turntable {

namespace {

// A laser observation: its ray (undistorted, normalised) and table angle.
struct Ray {
  Eigen::Vector3d xy1;  // (x, y, 1)
  double angle_rad = 0;
  int laser = 0;
};

std::vector<Ray> Rays(const std::vector<ScanPoint>& pts, const Rig& rig, bool undistort) {
  std::vector<cv::Point2d> pixels;
  pixels.reserve(pts.size());
  for (const auto& p : pts) pixels.emplace_back(p.pixel[0], p.pixel[1]);
  std::vector<cv::Point2d> xy;
  if (undistort) {
    xy = UndistortToNormalized(pixels, rig.camera);
  } else {
    for (const auto& p : pixels) xy.emplace_back((p.x - rig.camera.cx()) / rig.camera.fx(), (p.y - rig.camera.cy()) / rig.camera.fy());
  }
  std::vector<Ray> out(pts.size());
  const double step_rad = rig.turntable->step_deg * CV_PI / 180.0;
  for (size_t i = 0; i < pts.size(); ++i) out[i] = {Eigen::Vector3d(xy[i].x, xy[i].y, 1.0), pts[i].position * step_rad, pts[i].laser};
  return out;
}

// The geometry being refined, in Eigen form.
struct Geometry {
  Eigen::Vector3d n[2];
  double c[2] = {0, 0};
  Eigen::Vector3d axis, point;
  double laser1_angle_rad = 0;
};

// Object-frame point of a ray: X_cam on the plane, then X_0 = R(-theta) (X - P) + P.
// Returns false when the ray misses the plane.
bool TriangulateRay(const Ray& r, const Geometry& g, Eigen::Vector3d* out) {
  const double denom = g.n[r.laser].dot(r.xy1);
  if (std::abs(denom) < 1e-12) return false;
  const double t = -g.c[r.laser] / denom;
  if (!(t > 0)) return false;
  const Eigen::Vector3d x = t * r.xy1;
  const double theta = r.angle_rad + (r.laser == 1 ? g.laser1_angle_rad : 0.0);
  const Eigen::AngleAxisd rot(-theta, g.axis);
  *out = rot * (x - g.point) + g.point;
  return true;
}

constexpr int kRefineParams = 8;
using RefineVec = Eigen::Matrix<double, kRefineParams, 1>;

struct RefineModel {
  Geometry start;
  Eigen::Vector3d f1, f2, q0, e1, e2;
  explicit RefineModel(const Rig& rig) {
    for (int l = 0; l < 2; ++l) {
      start.n[l] = E(rig.laser_planes[static_cast<size_t>(l)].normal_in_cam).normalized();
      start.c[l] = rig.laser_planes[static_cast<size_t>(l)].c_mm;
    }
    start.axis = E(rig.turntable->axis_direction_in_cam).normalized();
    start.point = E(rig.turntable->axis_point_in_cam_mm);
    // f1: the normal turning about the axis (the plane rotating about the axis line, which a
    // turn offset of laser 1 mimics exactly); f2: the plane tilting against the axis.
    const Eigen::Vector3d about = start.axis.cross(start.n[1]);
    if (about.norm() > 1e-6) {
      f1 = about.normalized();
      f2 = start.n[1].cross(f1);
    } else {
      Perpendiculars(start.n[1], &f1, &f2);
    }
    Perpendiculars(start.axis, &e1, &e2);
    q0 = start.point - start.n[1] * (start.n[1].dot(start.point) + start.c[1]);  // pivot on plane 1
  }
  // x: laser-1 normal (2, rad), offset at the pivot (mm), axis direction (2, rad), axis point
  // (2, mm), laser-1 angle (deg).
  Geometry Apply(const RefineVec& x) const {
    Geometry g = start;
    g.n[1] = (start.n[1] + x[0] * f1 + x[1] * f2).normalized();
    g.c[1] = -g.n[1].dot(q0) + x[2];
    g.axis = (start.axis + x[3] * e1 + x[4] * e2).normalized();
    g.point = start.point + x[5] * e1 + x[6] * e2;
    g.laser1_angle_rad = x[7] * CV_PI / 180.0;
    return g;
  }
  Rig ToRig(const Rig& rig, const RefineVec& x) const {
    const Geometry g = Apply(x);
    Rig out = rig;
    out.laser_planes[1].normal_in_cam = C(g.n[1]);
    out.laser_planes[1].c_mm = g.c[1];
    out.turntable->axis_direction_in_cam = C(g.axis);
    out.turntable->axis_point_in_cam_mm = C(g.point);
    return out;
  }
};

}  // namespace

std::vector<ScanPoint> Retriangulate(const std::vector<ScanPoint>& points, const Rig& rig, bool undistort,
                                     double angle_offset_deg) {
  if (!rig.turntable) ThrowBadInput("re-triangulation needs a rig with a turntable");
  const auto rays = Rays(points, rig, undistort);
  std::vector<ScanPoint> out;
  out.reserve(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    ScanPoint p = points[i];
    if (p.laser < 0 || p.laser >= static_cast<int>(rig.laser_planes.size())) continue;
    const auto x = IntersectRayWithPlane(cv::Vec2d(rays[i].xy1.x(), rays[i].xy1.y()), rig.laser_planes[static_cast<size_t>(p.laser)]);
    if (!x) continue;
    const RigidTransform t = ObjectFromCamAtFrame(*rig.turntable, p.position + angle_offset_deg / rig.turntable->step_deg);
    p.point_in_object_mm = cv::Vec3f(t.Apply(*x));
    p.camera_in_object_mm = cv::Vec3f(t.translation_mm);
    out.push_back(p);
  }
  return out;
}

TurnOffsetSearch FindTurnOffset(const std::vector<ScanPoint>& laser0_points, const std::vector<ScanPoint>& laser1_points,
                                const Rig& rig, bool undistort, double step_deg, double inlier_mm, int max_points) {
  if (!(step_deg > 0.0 && step_deg <= 90.0)) ThrowUsage("turn offset search step must be in (0, 90] degrees");
  const std::vector<ScanPoint> a = Retriangulate(laser0_points, rig, undistort);
  const IndexedMesh mesh(BuildLadderMesh(a, SurfaceAgreementOptions{}.max_edge_mm));
  std::vector<cv::Vec3f> cams;
  for (const auto& p : a) cams.push_back(p.camera_in_object_mm);
  std::vector<ScanPoint> b;
  for (int id : EvenSubset(laser1_points.size(), max_points)) b.push_back(laser1_points[static_cast<size_t>(id)]);
  const int n = static_cast<int>(std::round(360.0 / step_deg));
  std::vector<size_t> score(static_cast<size_t>(n), 0);
  for (int k = 0; k < n; ++k) {
    const double off = -180.0 + k * step_deg;
    std::vector<cv::Vec3f> q;
    for (const auto& p : Retriangulate(b, rig, undistort, off)) q.push_back(p.point_in_object_mm);
    for (const auto& m : MatchToMesh(q, mesh, cams, inlier_mm)) {
      if (std::abs(m.signed_mm) <= inlier_mm) ++score[static_cast<size_t>(k)];
    }
  }
  TurnOffsetSearch out;
  const int best = static_cast<int>(std::max_element(score.begin(), score.end()) - score.begin());
  const double s0 = static_cast<double>(score[static_cast<size_t>((best + n - 1) % n)]);
  const double s1 = static_cast<double>(score[static_cast<size_t>(best)]);
  const double s2 = static_cast<double>(score[static_cast<size_t>((best + 1) % n)]);
  const double denom = s0 - 2 * s1 + s2;
  const double frac = denom < 0 ? std::clamp(0.5 * (s0 - s2) / denom, -0.5, 0.5) : 0.0;
  out.offset_deg = -180.0 + (best + frac) * step_deg;
  out.inliers = score[static_cast<size_t>(best)];
  out.inliers_at_zero = score[static_cast<size_t>(std::lround(180.0 / step_deg) % n)];
  return out;
}

TwoLaserRefineResult RefineTwoLasers(const std::vector<ScanPoint>& laser0_points,
                                     const std::vector<ScanPoint>& laser1_points, const Rig& rig, bool undistort,
                                     const TwoLaserRefineOptions& options) {
  if (rig.laser_planes.size() < 2 || !rig.turntable) {
    ThrowBadInput("two-laser refinement needs a rig with two laser planes and a turntable");
  }
  if (laser0_points.size() < 100 || laser1_points.size() < 100) {
    ThrowNothingToReconstruct("two-laser refinement needs at least 100 points from each laser");
  }
  std::vector<ScanPoint> pts[2] = {laser0_points, laser1_points};
  for (auto& p : pts[0]) p.laser = 0;
  for (auto& p : pts[1]) p.laser = 1;
  const std::vector<Ray> rays[2] = {Rays(pts[0], rig, undistort), Rays(pts[1], rig, undistort)};
  const RefineModel model(rig);
  TwoLaserRefineResult result;
  result.before = MeasureSurfaceAgreement(Retriangulate(pts[0], rig, undistort),
                                          Retriangulate(pts[1], rig, undistort, options.laser1_angle_start_deg),
                                          options.agreement);
  // With the turn offset free, the plane's turn about the axis (f1) is left out: the two are
  // the same motion of the laser-1 cloud (the fit would trade one for the other).
  std::vector<int> active;
  if (!options.refine_laser1_angle) active.push_back(0);
  active.push_back(1);
  active.push_back(2);
  if (options.refine_axis_direction) {
    active.push_back(3);
    active.push_back(4);
  }
  if (options.refine_axis_point) {
    active.push_back(5);
    active.push_back(6);
  }
  if (options.refine_laser1_angle) active.push_back(7);
  const double sigma[kRefineParams] = {options.sigma_normal_mrad * 1e-3, options.sigma_normal_mrad * 1e-3,
                                       options.sigma_offset_mm,          options.sigma_axis_mrad * 1e-3,
                                       options.sigma_axis_mrad * 1e-3,   options.sigma_axis_point_mm,
                                       options.sigma_axis_point_mm,      options.sigma_angle_deg};
  const double h[kRefineParams] = {1e-6, 1e-6, 1e-4, 1e-6, 1e-6, 1e-4, 1e-4, 1e-4};
  RefineVec x = RefineVec::Zero();
  x[7] = options.laser1_angle_start_deg;
  const RefineVec x_prior = x;
  const size_t na = active.size();
  // A residual: a point of laser q against a triangle (3 points) of the other laser.
  struct Pair {
    int q_laser, q_id;
    int t_ids[3];
    Eigen::Vector3d normal;
  };
  for (int it = 0; it < options.iterations; ++it) {
    const Geometry g = model.Apply(x);
    // Current clouds (misses keep their old place; the ladder mesh needs every index).
    std::vector<ScanPoint> cur[2] = {pts[0], pts[1]};
    for (int l = 0; l < 2; ++l) {
      for (size_t i = 0; i < cur[l].size(); ++i) {
        Eigen::Vector3d p;
        if (TriangulateRay(rays[l][i], g, &p)) cur[l][i].point_in_object_mm = cv::Vec3f(C(p));
        const double theta = rays[l][i].angle_rad + (l == 1 ? g.laser1_angle_rad : 0.0);
        const Eigen::Vector3d cam = Eigen::AngleAxisd(-theta, g.axis) * (-g.point) + g.point;
        cur[l][i].camera_in_object_mm = cv::Vec3f(C(cam));
      }
    }
    std::vector<Pair> pairs;
    for (int q = 0; q < 2; ++q) {
      const int t = 1 - q;
      const IndexedMesh mesh(BuildLadderMesh(cur[t], options.agreement.max_edge_mm));
      std::vector<cv::Vec3f> cams, queries;
      for (const auto& p : cur[t]) cams.push_back(p.camera_in_object_mm);
      const std::vector<int> ids = EvenSubset(cur[q].size(), options.max_points);
      for (int id : ids) queries.push_back(cur[q][static_cast<size_t>(id)].point_in_object_mm);
      for (const auto& m : MatchToMesh(queries, mesh, cams, options.agreement.max_distance_mm)) {
        const cv::Vec3i& tri = mesh.mesh.triangles[static_cast<size_t>(m.triangle)];
        pairs.push_back({q, ids[static_cast<size_t>(m.query)], {tri[0], tri[1], tri[2]}, m.normal});
      }
    }
    if (pairs.size() < 100) {
      if (it == 0) ThrowNothingToReconstruct("the two lasers' scans overlap in fewer than 100 points");
      break;
    }
    auto residuals = [&](const RefineVec& v, Eigen::VectorXd* r) {
      const Geometry gv = model.Apply(v);
      r->resize(static_cast<Eigen::Index>(pairs.size()));
      for (size_t k = 0; k < pairs.size(); ++k) {
        const Pair& p = pairs[k];
        Eigen::Vector3d xq, xt;
        const int t = 1 - p.q_laser;
        if (!TriangulateRay(rays[p.q_laser][static_cast<size_t>(p.q_id)], gv, &xq) ||
            !TriangulateRay(rays[t][static_cast<size_t>(p.t_ids[0])], gv, &xt)) {
          (*r)[static_cast<Eigen::Index>(k)] = 0.0;
          continue;
        }
        (*r)[static_cast<Eigen::Index>(k)] = p.normal.dot(xq - xt);
      }
    };
    for (int gn = 0; gn < 2; ++gn) {
      Eigen::VectorXd r0;
      residuals(x, &r0);
      std::vector<double> absr(static_cast<size_t>(r0.size()));
      for (Eigen::Index k = 0; k < r0.size(); ++k) absr[static_cast<size_t>(k)] = std::abs(r0[k]);
      const double scale = std::max(1e-3, 1.4826 * MedianOf(absr));
      const double huber = 1.5 * scale;
      Eigen::MatrixXd jac(r0.size(), static_cast<Eigen::Index>(na));
      for (size_t j = 0; j < na; ++j) {
        RefineVec xp = x, xm = x;
        xp[active[j]] += h[active[j]];
        xm[active[j]] -= h[active[j]];
        Eigen::VectorXd rp, rm;
        residuals(xp, &rp);
        residuals(xm, &rm);
        jac.col(static_cast<Eigen::Index>(j)) = (rp - rm) / (2 * h[active[j]]);
      }
      Eigen::MatrixXd hess = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(na), static_cast<Eigen::Index>(na));
      Eigen::VectorXd grad = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(na));
      for (Eigen::Index k = 0; k < r0.size(); ++k) {
        const double w = (std::abs(r0[k]) <= huber ? 1.0 : huber / std::abs(r0[k])) / (scale * scale);
        hess += w * jac.row(k).transpose() * jac.row(k);
        grad += w * jac.row(k).transpose() * r0[k];
      }
      for (size_t j = 0; j < na; ++j) {
        const double s2 = sigma[active[j]] * sigma[active[j]];
        hess(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(j)) += 1.0 / s2;
        grad[static_cast<Eigen::Index>(j)] += (x[active[j]] - x_prior[active[j]]) / s2;
      }
      const Eigen::VectorXd step = hess.ldlt().solve(-grad);
      for (size_t j = 0; j < na; ++j) x[active[j]] += step[static_cast<Eigen::Index>(j)];
    }
    result.iterations_run = it + 1;
  }
  result.rig = model.ToRig(rig, x);
  result.laser1_angle_offset_deg = x[7];
  result.after = MeasureSurfaceAgreement(Retriangulate(pts[0], result.rig, undistort),
                                         Retriangulate(pts[1], result.rig, undistort, x[7]), options.agreement);
  const cv::Vec3d n_old = rig.laser_planes[1].normal_in_cam / cv::norm(rig.laser_planes[1].normal_in_cam);
  const cv::Vec3d n_new = result.rig.laser_planes[1].normal_in_cam;
  result.plane_normal_change_deg = std::acos(std::clamp(n_old.dot(n_new), -1.0, 1.0)) * 180.0 / CV_PI;
  result.plane_offset_change_at_axis_mm = std::abs(result.rig.laser_planes[1].SignedDistanceMm(C(model.q0)));
  const cv::Vec3d a_old = C(model.start.axis), a_new = result.rig.turntable->axis_direction_in_cam;
  result.axis_direction_change_deg = std::acos(std::clamp(a_old.dot(a_new), -1.0, 1.0)) * 180.0 / CV_PI;
  result.axis_point_change_mm = cv::norm(result.rig.turntable->axis_point_in_cam_mm - rig.turntable->axis_point_in_cam_mm);
  return result;
}

}  // namespace lasersnap::turntable
