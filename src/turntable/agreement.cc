#include "lasersnap/turntable/agreement.h"

#include <algorithm>
#include <cmath>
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

constexpr int kParams = 7;  // laser-1 normal (2), offset (1), axis direction (2), axis point (2)

struct Model {
  Rig start;
  int moving_laser = 1;
  Eigen::Vector3d n0, f1, f2, q0;  // plane normal, its perpendiculars, pivot point on the plane
  Eigen::Vector3d a0, e1, e2, p0;  // axis
  explicit Model(const Rig& rig) : start(rig) {
    n0 = E(rig.laser_planes[moving_laser].normal_in_cam);
    Perpendiculars(n0, &f1, &f2);
    const TurntableParams& tt = *rig.turntable;
    a0 = E(tt.axis_direction_in_cam).normalized();
    Perpendiculars(a0, &e1, &e2);
    p0 = E(tt.axis_point_in_cam_mm);
    // Pivot: the axis point projected onto the plane (near the object).
    const double d = n0.dot(p0) + rig.laser_planes[moving_laser].c_mm;
    q0 = p0 - n0 * d;
  }
  Rig Apply(const Eigen::Matrix<double, kParams, 1>& x, bool refine_axis) const {
    Rig rig = start;
    const Eigen::Vector3d n = (n0 + x[0] * f1 + x[1] * f2).normalized();
    rig.laser_planes[moving_laser].normal_in_cam = C(n);
    rig.laser_planes[moving_laser].c_mm = -n.dot(q0) + x[2];
    if (refine_axis) {
      rig.turntable->axis_direction_in_cam = C((a0 + x[3] * e1 + x[4] * e2).normalized());
      rig.turntable->axis_point_in_cam_mm = C(p0 + x[5] * e1 + x[6] * e2);
    }
    return rig;
  }
};

struct Observation {
  cv::Vec2d xy;  // undistorted normalized ray
  double frame = 0;  // table position in steps
  int laser = 0;
};

std::vector<Observation> Observations(const std::vector<ScanPoint>& pts, const Rig& rig, bool undistort) {
  std::vector<cv::Point2d> pixels;
  pixels.reserve(pts.size());
  for (const auto& p : pts) pixels.emplace_back(p.pixel[0], p.pixel[1]);
  std::vector<cv::Point2d> xy;
  if (undistort) {
    xy = UndistortToNormalized(pixels, rig.camera);
  } else {
    for (const auto& p : pixels) {
      xy.emplace_back((p.x - rig.camera.cx()) / rig.camera.fx(), (p.y - rig.camera.cy()) / rig.camera.fy());
    }
  }
  std::vector<Observation> out(pts.size());
  for (size_t i = 0; i < pts.size(); ++i) out[i] = {cv::Vec2d(xy[i].x, xy[i].y), pts[i].position, pts[i].laser};
  return out;
}

std::vector<cv::Vec3f> Triangulate(const std::vector<Observation>& obs, const Rig& rig) {
  std::vector<cv::Vec3f> out(obs.size(), cv::Vec3f(0, 0, 0));
  for (size_t i = 0; i < obs.size(); ++i) {
    const auto x = IntersectRayWithPlane(obs[i].xy, rig.laser_planes[obs[i].laser]);
    if (!x) continue;
    const RigidTransform t = ObjectFromCamAtFrame(*rig.turntable, obs[i].frame);
    out[i] = cv::Vec3f(t.Apply(*x));
  }
  return out;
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

RefinementResult RefineTwoLaserAgreement(const std::vector<ScanPoint>& laser0_points,
                                         const std::vector<ScanPoint>& laser1_points, const Rig& rig,
                                         bool undistort, const RefinementOptions& options) {
  if (rig.laser_planes.size() < 2 || !rig.turntable) {
    ThrowBadInput("two-laser refinement needs a rig with two laser planes and a turntable");
  }
  if (laser0_points.size() < 100 || laser1_points.size() < 100) {
    ThrowNothingToReconstruct("two-laser refinement needs at least 100 points from each laser");
  }
  const Model model(rig);
  std::vector<Observation> obs_a = Observations(laser0_points, rig, undistort);
  std::vector<Observation> obs_b = Observations(laser1_points, rig, undistort);
  for (auto& o : obs_a) o.laser = 0;
  for (auto& o : obs_b) o.laser = 1;
  // Sample the moving cloud.
  std::mt19937 rng(12345);
  std::shuffle(obs_b.begin(), obs_b.end(), rng);
  if (static_cast<int>(obs_b.size()) > options.max_points) obs_b.resize(options.max_points);

  RefinementResult result;
  result.before = MeasureAgreement(Triangulate(Observations(laser0_points, rig, undistort), rig),
                                   Triangulate(Observations(laser1_points, rig, undistort), rig));
  using Vec = Eigen::Matrix<double, kParams, 1>;
  Vec x = Vec::Zero();
  const int n_active = options.refine_axis ? kParams : 3;
  for (int it = 0; it < options.icp_iterations; ++it) {
    const Rig current = model.Apply(x, options.refine_axis);
    const auto pa = Triangulate(obs_a, current);
    const auto pb = Triangulate(obs_b, current);
    PointIndex index(pa);
    const auto nn = index.Nearest(pb, kPlaneNeighbours);
    struct Pair {
      int b;
      std::vector<int> a;
      Eigen::Vector3d normal;
    };
    std::vector<Pair> pairs;
    std::vector<double> abs_r;
    for (size_t i = 0; i < pb.size(); ++i) {
      if (nn[i].size() < kPlaneNeighbours) continue;
      if (cv::norm(pb[i] - pa[nn[i][0]]) > options.max_distance_mm) continue;
      Eigen::Vector3d c, n;
      if (!LocalPlane(pa, nn[i], &c, &n)) continue;
      pairs.push_back({static_cast<int>(i), nn[i], n});
      abs_r.push_back(std::abs(n.dot(Eigen::Vector3d(pb[i][0], pb[i][1], pb[i][2]) - c)));
    }
    if (pairs.size() < 50) break;
    const double cut = 3.0 * 1.4826 * Median(abs_r) + 1e-6;
    // Residuals as a function of the parameters (normals fixed this iteration).
    auto residuals = [&](const Vec& params, std::vector<double>* r) {
      const Rig g = model.Apply(params, options.refine_axis);
      r->assign(pairs.size(), 0.0);
      for (size_t k = 0; k < pairs.size(); ++k) {
        const Pair& p = pairs[k];
        const auto xb = IntersectRayWithPlane(obs_b[p.b].xy, g.laser_planes[1]);
        if (!xb) continue;
        const Eigen::Vector3d b = E(ObjectFromCamAtFrame(*g.turntable, obs_b[p.b].frame).Apply(*xb));
        Eigen::Vector3d c = Eigen::Vector3d::Zero();
        for (int id : p.a) {
          const auto xa = IntersectRayWithPlane(obs_a[id].xy, g.laser_planes[0]);
          if (xa) c += E(ObjectFromCamAtFrame(*g.turntable, obs_a[id].frame).Apply(*xa));
        }
        c /= static_cast<double>(p.a.size());
        (*r)[k] = p.normal.dot(b - c);
      }
    };
    for (int gn = 0; gn < 2; ++gn) {
      std::vector<double> r0;
      residuals(x, &r0);
      Eigen::MatrixXd J(pairs.size(), n_active);
      for (int j = 0; j < n_active; ++j) {
        const double h = (j == 2 || j >= 5) ? 1e-3 : 1e-5;
        Vec xp = x;
        xp[j] += h;
        std::vector<double> rp;
        residuals(xp, &rp);
        for (size_t k = 0; k < pairs.size(); ++k) J(k, j) = (rp[k] - r0[k]) / h;
      }
      Eigen::MatrixXd Ha = Eigen::MatrixXd::Zero(n_active, n_active);
      Eigen::VectorXd ga = Eigen::VectorXd::Zero(n_active);
      for (size_t k = 0; k < pairs.size(); ++k) {
        const double w = std::abs(r0[k]) < cut ? 1.0 : 0.0;  // trimmed
        Ha += w * J.row(k).transpose() * J.row(k);
        ga += w * J.row(k).transpose() * r0[k];
      }
      // Prior toward the start, per residual: prior_weight per mm^2 and per mrad^2.
      const double lambda = options.prior_weight * static_cast<double>(pairs.size());
      for (int j = 0; j < n_active; ++j) {
        const double scale = (j == 2 || j >= 5) ? 1.0 : 1000.0;
        Ha(j, j) += lambda * scale * scale;
        ga[j] += lambda * scale * scale * x[j];
      }
      const Eigen::VectorXd step = Ha.ldlt().solve(-ga);
      for (int j = 0; j < n_active; ++j) x[j] += step[j];
    }
  }
  result.rig = model.Apply(x, options.refine_axis);
  result.after = MeasureAgreement(Triangulate(Observations(laser0_points, result.rig, undistort), result.rig),
                                  Triangulate(Observations(laser1_points, result.rig, undistort), result.rig));
  const cv::Vec3d n_old = rig.laser_planes[1].normal_in_cam, n_new = result.rig.laser_planes[1].normal_in_cam;
  result.plane_normal_change_deg = std::acos(std::clamp(n_old.dot(n_new), -1.0, 1.0)) * 180.0 / CV_PI;
  // Offset change measured at the pivot point (near the object).
  result.plane_offset_change_mm = std::abs(result.rig.laser_planes[1].SignedDistanceMm(C(model.q0)));
  const cv::Vec3d a_old = rig.turntable->axis_direction_in_cam, a_new = result.rig.turntable->axis_direction_in_cam;
  result.axis_direction_change_deg = std::acos(std::clamp(a_old.dot(a_new) / cv::norm(a_old) / cv::norm(a_new), -1.0, 1.0)) * 180.0 / CV_PI;
  result.axis_point_change_mm = cv::norm(result.rig.turntable->axis_point_in_cam_mm - rig.turntable->axis_point_in_cam_mm);
  return result;
}

}  // namespace lasersnap::turntable
