// Analytic scenes of the virtual rig (issue 2, part 4). Sphere, planes, the ellipsoids of the
// head and the neck cylinder are intersected in closed form; the pot (a surface of
// revolution with a neck and a belly) by a Lipschitz-safe march plus a bracketed
// Illinois/bisection refinement to 1e-9 mm.
#include "lasersnap/sim/scene.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "lasersnap/core/error.h"

namespace lasersnap::sim {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Smallest root of a t^2 + 2 b t + c = 0 with t > t_min (numerically stable form), or inf.
// `second` receives the other root (inf when none).
double SmallestRootAbove(double a, double b, double c, double t_min, double* second = nullptr) {
  if (second) *second = kInf;
  const double disc = b * b - a * c;
  if (disc < 0.0 || a == 0.0) return kInf;
  const double sq = std::sqrt(disc);
  const double q = -(b + std::copysign(sq, b));
  double t0 = q / a, t1 = (q != 0.0) ? c / q : -b / a;
  if (t0 > t1) std::swap(t0, t1);
  if (t0 > t_min) {
    if (second) *second = t1;
    return t0;
  }
  if (t1 > t_min) return t1;
  return kInf;
}

cv::Vec3d Normalized(const cv::Vec3d& v) { return v / cv::norm(v); }

cv::Vec3d FaceOrigin(const cv::Vec3d& n, const cv::Vec3d& direction) {
  return n.dot(direction) > 0.0 ? -n : n;
}

// ---------------------------------------------------------------------------------------------
// Primitives: first hit t > t_min, outward unit normal at a point.

struct Ellipsoid {
  cv::Vec3d centre, radii;
  double Intersect(const cv::Vec3d& o, const cv::Vec3d& d, double t_min) const {
    const cv::Vec3d oc((o[0] - centre[0]) / radii[0], (o[1] - centre[1]) / radii[1],
                       (o[2] - centre[2]) / radii[2]);
    const cv::Vec3d dd(d[0] / radii[0], d[1] / radii[1], d[2] / radii[2]);
    return SmallestRootAbove(dd.dot(dd), oc.dot(dd), oc.dot(oc) - 1.0, t_min);
  }
  cv::Vec3d Normal(const cv::Vec3d& p) const {
    return Normalized(cv::Vec3d((p[0] - centre[0]) / (radii[0] * radii[0]),
                                (p[1] - centre[1]) / (radii[1] * radii[1]),
                                (p[2] - centre[2]) / (radii[2] * radii[2])));
  }
};

// Infinite-plane hit of n.X + c = 0.
double IntersectPlane(const cv::Vec3d& n, double c, const cv::Vec3d& o, const cv::Vec3d& d,
                      double t_min) {
  const double denom = n.dot(d);
  if (denom == 0.0) return kInf;
  const double t = -(n.dot(o) + c) / denom;
  return t > t_min ? t : kInf;
}

// Vertical (y-axis) cylinder x^2 + (z - zc)^2 = r^2 kept only for y > y_min (open tube).
struct NeckCylinder {
  double zc, radius, y_min;
  double Intersect(const cv::Vec3d& o, const cv::Vec3d& d, double t_min) const {
    const double ox = o[0], oz = o[2] - zc;
    const double a = d[0] * d[0] + d[2] * d[2];
    const double b = ox * d[0] + oz * d[2];
    const double c = ox * ox + oz * oz - radius * radius;
    double second = kInf;
    const double t0 = SmallestRootAbove(a, b, c, t_min, &second);
    if (t0 < kInf && o[1] + t0 * d[1] > y_min) return t0;
    if (second < kInf && o[1] + second * d[1] > y_min) return second;
    return kInf;
  }
  cv::Vec3d Normal(const cv::Vec3d& p) const {
    return Normalized(cv::Vec3d(p[0], 0.0, p[2] - zc));
  }
};

// ---------------------------------------------------------------------------------------------

class SphereScene : public Scene {
 public:
  SphereScene(const cv::Vec3d& centre, double radius, bool backdrop, double backdrop_albedo)
      : centre_(centre), radius_(radius), backdrop_(backdrop), backdrop_albedo_(backdrop_albedo) {}
  std::optional<Hit> Intersect(const cv::Vec3d& o, const cv::Vec3d& d,
                               double t_min) const override {
    const cv::Vec3d oc = o - centre_;
    double t = SmallestRootAbove(d.dot(d), oc.dot(d), oc.dot(oc) - radius_ * radius_, t_min);
    bool object = true;
    if (t == kInf && backdrop_) {
      t = IntersectPlane({0, 0, -1}, kBackdropDepthMm, o, d, t_min);
      object = false;
    }
    if (t == kInf) return std::nullopt;
    Hit h;
    h.t = t;
    h.point_in_scene_mm = o + t * d;
    h.is_object = object;
    if (object) {
      h.normal = FaceOrigin(Normalized(h.point_in_scene_mm - centre_), d);
      h.albedo_rgb = cv::Vec3d::all(kAlbedoLight);
    } else {
      h.normal = FaceOrigin({0, 0, -1}, d);
      h.albedo_rgb = cv::Vec3d::all(backdrop_albedo_);
    }
    return h;
  }
  bool IsObject(const cv::Vec3d& p) const override {
    return std::abs(cv::norm(p - centre_) - radius_) < 1e-3 * std::max(1.0, radius_) ||
           cv::norm(p - centre_) < radius_;
  }
  std::string Name() const override { return "sphere"; }

 private:
  cv::Vec3d centre_;
  double radius_;
  bool backdrop_;
  double backdrop_albedo_;
};

class PlaneScene : public Scene {
 public:
  PlaneScene(const cv::Vec3d& normal, const cv::Vec3d& point, bool squares, std::string name)
      : n_(Normalized(normal)), c_(-n_.dot(point)), origin_(point), squares_(squares),
        name_(std::move(name)) {
    // In-plane axes for the albedo pattern: e1 ~ camera x, e2 ~ camera y.
    e1_ = Normalized(cv::Vec3d(0, 1, 0).cross(n_));
    if (e1_[0] < 0) e1_ = -e1_;
    e2_ = n_.cross(e1_);
    if (e2_[1] < 0) e2_ = -e2_;
  }
  std::optional<Hit> Intersect(const cv::Vec3d& o, const cv::Vec3d& d,
                               double t_min) const override {
    const double t = IntersectPlane(n_, c_, o, d, t_min);
    if (t == kInf) return std::nullopt;
    Hit h;
    h.t = t;
    h.point_in_scene_mm = o + t * d;
    h.normal = FaceOrigin(n_, d);
    h.albedo_rgb = cv::Vec3d::all(Albedo(h.point_in_scene_mm));
    return h;
  }
  bool IsObject(const cv::Vec3d&) const override { return true; }
  std::string Name() const override { return name_; }

 private:
  double Albedo(const cv::Vec3d& p) const {
    if (!squares_) return kAlbedoLight;
    const cv::Vec3d r = p - origin_;
    const double u = r.dot(e1_) + 30.0, w = r.dot(e2_) + 30.0;  // squares centred on origin
    const double uu = u - 60.0 * std::floor(u / 60.0), ww = w - 60.0 * std::floor(w / 60.0);
    return (std::abs(uu - 30.0) < 12.0 && std::abs(ww - 30.0) < 12.0) ? kAlbedoDark
                                                                       : kAlbedoLight;
  }
  cv::Vec3d n_;
  double c_;
  cv::Vec3d origin_, e1_, e2_;
  bool squares_;
  std::string name_;
};

// A head-like surface: the union of a face ellipsoid, a bulbous nose that stands ~22 mm off
// the face (its top overhangs the face a little, so it casts a laser shadow onto the face
// above it: the source is below the camera), cheeks, lips, a chin and a neck tube. Brows,
// eyes and lips are albedo patches. All pieces are quadrics: exact hits, analytic normals.
// Creases where pieces meet are sharp (no fillets).
class HeadScene : public Scene {
 public:
  explicit HeadScene(double backdrop_albedo) : backdrop_albedo_(backdrop_albedo) {
    parts_ = {
        {{0.0, -5.0, 480.0}, {70.0, 98.0, 72.0}},   // 0 face / skull
        {{0.0, 10.0, 399.0}, {11.0, 20.0, 13.0}},   // 1 nose (tip at z = 386)
        {{0.0, 70.0, 432.0}, {26.0, 15.0, 13.0}},   // 2 chin
        {{0.0, 45.0, 414.0}, {22.0, 7.0, 7.0}},     // 3 lips
        {{-32.0, 18.0, 422.0}, {18.0, 16.0, 8.0}},  // 4 cheeks
        {{32.0, 18.0, 422.0}, {18.0, 16.0, 8.0}},   // 5
    };
  }
  std::optional<Hit> Intersect(const cv::Vec3d& o, const cv::Vec3d& d,
                               double t_min) const override {
    double best = kInf;
    int part = -1;
    for (size_t i = 0; i < parts_.size(); ++i) {
      const double t = parts_[i].Intersect(o, d, t_min);
      if (t < best) best = t, part = static_cast<int>(i);
    }
    const double tn = neck_.Intersect(o, d, t_min);
    if (tn < best) best = tn, part = 100;
    const double tw = IntersectPlane({0, 0, -1}, kBackdropDepthMm, o, d, t_min);
    if (tw < best) best = tw, part = 200;
    if (part < 0) return std::nullopt;
    Hit h;
    h.t = best;
    h.point_in_scene_mm = o + best * d;
    const cv::Vec3d& p = h.point_in_scene_mm;
    if (part == 200) {
      h.is_object = false;
      h.normal = FaceOrigin({0, 0, -1}, d);
      h.albedo_rgb = cv::Vec3d::all(backdrop_albedo_);
      return h;
    }
    h.normal = FaceOrigin(part == 100 ? neck_.Normal(p) : parts_[part].Normal(p), d);
    h.albedo_rgb = Albedo(p, part);
    return h;
  }
  bool IsObject(const cv::Vec3d& p) const override {
    return std::abs(p[2] - kBackdropDepthMm) > 1e-3;
  }
  std::string Name() const override { return "head"; }

 private:
  double backdrop_albedo_;
  static cv::Vec3d Albedo(const cv::Vec3d& p, int part) {
    const cv::Vec3d skin(0.82, 0.62, 0.52);
    if (part == 3) return {0.70, 0.34, 0.32};  // lips
    if (part != 0) return skin;
    const double x = p[0], y = p[1], ax = std::abs(x);
    // Brows: arcs above the eyes, 9 mm tall, from |x| = 12 to 46 mm.
    const double brow_y = -36.0 + 0.012 * (ax - 29.0) * (ax - 29.0);
    if (ax > 12.0 && ax < 46.0 && std::abs(y - brow_y) < 4.5) return {0.10, 0.08, 0.07};
    // Eyes: white sclera ellipse with a dark iris.
    const double ex = (ax - 29.0) / 13.0, ey = (y + 20.0) / 5.5;
    if (ex * ex + ey * ey < 1.0) {
      const double r = std::hypot(ax - 29.0, y + 20.0);
      if (r < 4.5) return {0.12, 0.18, 0.22};
      return {0.88, 0.86, 0.84};
    }
    return skin;
  }
  std::vector<Ellipsoid> parts_;
  NeckCylinder neck_{485.0, 45.0, 40.0};
};

// A pot: surface of revolution about the vertical axis x = 0, z = kAxisZ, between y_top and
// y_bottom, radius r(y) with a flared lip, a narrow neck, a wide belly and a foot. Solid
// F(p) = max(hypot(x, z - zc) - r(y), y_top - y, y - y_bottom) <= 0. F is Lipschitz with
// constant L = sqrt(1 + max|r'|^2) per mm, so marching by F / L never steps over a root.
class PotScene : public Scene {
 public:
  static constexpr double kAxisZ = kPotAxisZMm, kTop = kPotTopMm, kBottom = kPotBottomMm;
  explicit PotScene(double backdrop_albedo) : backdrop_albedo_(backdrop_albedo) {
    double max_slope = 0.0;
    r_max_ = 0.0;
    for (int i = 0; i <= 20000; ++i) {
      const double y = kTop + (kBottom - kTop) * i / 20000.0;
      max_slope = std::max(max_slope, std::abs(RadiusSlope(y)));
      r_max_ = std::max(r_max_, Radius(y));
    }
    lipschitz_ = std::sqrt(1.0 + (1.2 * max_slope) * (1.2 * max_slope));
    // Bounding radius per horizontal slab: the sampled maximum plus the slope times the
    // sample spacing (so it bounds r between samples) plus a margin.
    const double slab_h = (kBottom - kTop + 2.0) / kSlabs;
    for (int k = 0; k < kSlabs; ++k) {
      const double ya = kTop - 1.0 + k * slab_h;
      double r = 0.0;
      for (int i = 0; i <= 200; ++i) {
        r = std::max(r, Radius(std::clamp(ya + slab_h * i / 200.0, kTop, kBottom)));
      }
      slab_radius_[k] = r + 1.2 * max_slope * slab_h / 200.0 + 0.05;
    }
  }
  // The profile r(y): a natural cubic spline (C2, so normals and curvature are continuous)
  // through kProfileKnots radii at s = (y - top) / (bottom - top) = 0, 0.1, ..., 1: flared
  // lip, narrow neck, wide belly, foot. Polynomial, so F costs a few multiplications.
  struct Profile {
    static constexpr int kKnots = 11;
    double r[kKnots] = {35.0, 28.0, 26.0, 33.0, 48.0, 62.0, 68.0, 66.0, 57.0, 46.0, 40.0};
    double m[kKnots] = {};  // second derivatives d2r/ds2 at the knots
    Profile() {
      const double h = 1.0 / (kKnots - 1);
      // Thomas algorithm for m[i-1] + 4 m[i] + m[i+1] = 6 (r[i+1] - 2 r[i] + r[i-1]) / h^2.
      double cp[kKnots] = {}, dp[kKnots] = {};
      for (int i = 1; i < kKnots - 1; ++i) {
        const double rhs = 6.0 * (r[i + 1] - 2.0 * r[i] + r[i - 1]) / (h * h);
        const double denom = 4.0 - (i > 1 ? cp[i - 1] : 0.0);
        cp[i] = 1.0 / denom;
        dp[i] = (rhs - (i > 1 ? dp[i - 1] : 0.0)) / denom;
      }
      for (int i = kKnots - 2; i >= 1; --i) m[i] = dp[i] - cp[i] * m[i + 1];
    }
    // r(s) and dr/ds.
    void Eval(double s, double* value, double* slope) const {
      const double h = 1.0 / (kKnots - 1);
      s = std::clamp(s, 0.0, 1.0);
      const int i = std::min(static_cast<int>(s / h), kKnots - 2);
      const double x = s - i * h;
      const double A = (m[i + 1] - m[i]) / (6.0 * h);
      const double B = (r[i + 1] - r[i]) / h - h * (2.0 * m[i] + m[i + 1]) / 6.0;
      *value = ((A * x + 0.5 * m[i]) * x + B) * x + r[i];
      if (slope) *slope = (3.0 * A * x + m[i]) * x + B;
    }
  };
  static const Profile& TheProfile() {
    static const Profile profile;
    return profile;
  }
  static double Radius(double y) {
    double r = 0.0;
    TheProfile().Eval((y - kTop) / (kBottom - kTop), &r, nullptr);
    return r;
  }
  static double RadiusSlope(double y) {  // dr/dy
    double r = 0.0, drds = 0.0;
    TheProfile().Eval((y - kTop) / (kBottom - kTop), &r, &drds);
    return drds / (kBottom - kTop);
  }
  static double F(const cv::Vec3d& p) {
    const double radial = std::sqrt(p[0] * p[0] + (p[2] - kAxisZ) * (p[2] - kAxisZ)) - Radius(p[1]);
    return std::max({radial, kTop - p[1], p[1] - kBottom});
  }

  std::optional<Hit> Intersect(const cv::Vec3d& o, const cv::Vec3d& d,
                               double t_min) const override {
    const double t_pot = IntersectPot(o, d, t_min);
    const double t_wall = IntersectPlane({0, 0, -1}, kBackdropDepthMm, o, d, t_min);
    if (t_pot == kInf && t_wall == kInf) return std::nullopt;
    Hit h;
    if (t_pot <= t_wall) {
      h.t = t_pot;
      h.point_in_scene_mm = o + t_pot * d;
      h.normal = FaceOrigin(Normal(h.point_in_scene_mm), d);
      const double s = (h.point_in_scene_mm[1] - kTop) / (kBottom - kTop);
      h.albedo_rgb = (s > 0.40 && s < 0.46) ? cv::Vec3d(0.08, 0.06, 0.05)  // painted band
                                            : cv::Vec3d(0.72, 0.40, 0.26);  // terracotta
    } else {
      h.t = t_wall;
      h.point_in_scene_mm = o + t_wall * d;
      h.normal = FaceOrigin({0, 0, -1}, d);
      h.albedo_rgb = cv::Vec3d::all(backdrop_albedo_);
      h.is_object = false;
    }
    return h;
  }
  bool IsObject(const cv::Vec3d& p) const override {
    return std::abs(p[2] - kBackdropDepthMm) > 1e-3;
  }
  std::string Name() const override { return "pot"; }

 private:
  double backdrop_albedo_;
  static double Sq(double x) { return x * x; }

  static cv::Vec3d Normal(const cv::Vec3d& p) {
    const double dx = p[0], dz = p[2] - kAxisZ;
    const double rho = std::sqrt(dx * dx + dz * dz);
    const double radial = rho - Radius(p[1]);
    const double top = kTop - p[1], bottom = p[1] - kBottom;
    if (top >= radial && top >= bottom) return {0, -1, 0};
    if (bottom >= radial && bottom >= top) return {0, 1, 0};
    if (rho < 1e-12) return {0, 0, -1};
    return Normalized(cv::Vec3d(dx / rho, -RadiusSlope(p[1]), dz / rho));
  }

  // First t > t_min with F(o + t d) = 0 entering the solid.
  double IntersectPot(const cv::Vec3d& o, const cv::Vec3d& d, double t_min) const {
    // Clip to the bounding cylinder (radius r_max + 1) and the slab of the pot.
    double t0 = t_min, t1 = kInf;
    const double R = r_max_ + 1.0;
    const double ox = o[0], oz = o[2] - kAxisZ;
    const double a = d[0] * d[0] + d[2] * d[2];
    if (a > 0.0) {
      const double b = ox * d[0] + oz * d[2], c = ox * ox + oz * oz - R * R;
      const double disc = b * b - a * c;
      if (disc < 0.0) return kInf;
      const double sq = std::sqrt(disc);
      t0 = std::max(t0, (-b - sq) / a);
      t1 = std::min(t1, (-b + sq) / a);
    } else if (ox * ox + oz * oz > R * R) {
      return kInf;
    }
    if (d[1] != 0.0) {
      double ya = (kTop - 1.0 - o[1]) / d[1], yb = (kBottom + 1.0 - o[1]) / d[1];
      if (ya > yb) std::swap(ya, yb);
      t0 = std::max(t0, ya);
      t1 = std::min(t1, yb);
    } else if (o[1] < kTop - 1.0 || o[1] > kBottom + 1.0) {
      return kInf;
    }
    if (!(t0 < t1)) return kInf;
    t0 = FirstInsideSlabBounds(o, d, t0, t1);
    if (t0 == kInf) return kInf;
    const double speed = cv::norm(d);  // mm per unit t
    const double lip_t = lipschitz_ * speed;  // bound on |dF/dt|
    const double step_scale = 1.0 / lip_t;
    // Sphere-tracing steps of F / L, at least 0.5 mm; a step that is longer than F / L is
    // certified root-free by the Lipschitz bound or subdivided, so no chord longer than 1e-5 mm
    // is missed.
    const double min_step = 0.5 / speed;
    double t = t0;
    double f = F(o + t * d);
    bool was_outside = f > 0.0;
    // A ray that starts on the surface (a shadow ray) leaves it over a first step of 0.01 mm
    // that is not certified: the Lipschitz bound cannot tell a departure from a touch there.
    bool on_surface = std::abs(f) < 1e-6;
    for (int iter = 0; iter < 100000 && t < t1; ++iter) {
      double step = std::max(std::abs(f) * step_scale, min_step);
      if (on_surface) step = 0.01 / speed;
      const double tn = std::min(t + step, t1);
      const double fn = F(o + tn * d);
      if (!was_outside || on_surface) {  // started inside or on the surface: get out first
        was_outside = fn > 0.0;
        on_surface = false;
      } else if (fn <= 0.0) {
        return Refine(o, d, t, f, tn, fn);
      } else if (f + fn < lip_t * (tn - t)) {
        double ta = 0, fa = 0, tb = 0, fb = 0;
        if (Subdivide(o, d, lip_t, t, f, tn, fn, 1e-5 / speed, &ta, &fa, &tb, &fb)) {
          return Refine(o, d, ta, fa, tb, fb);
        }
      }
      t = tn;
      f = fn;
    }
    return kInf;
  }

  // Earliest t in [t0, t1] at which the ray is inside the cylinder of the slab it is in (the
  // solid lies inside the union of these), or inf.
  double FirstInsideSlabBounds(const cv::Vec3d& o, const cv::Vec3d& d, double t0, double t1) const {
    const double y_lo = kTop - 1.0, slab_h = (kBottom - kTop + 2.0) / kSlabs;
    auto slab_of = [&](double y) { return std::clamp(static_cast<int>(std::floor((y - y_lo) / slab_h)), 0, kSlabs - 1); };
    const int k0 = slab_of(o[1] + t0 * d[1]), k1 = slab_of(o[1] + t1 * d[1]);
    const int dk = k1 >= k0 ? 1 : -1;
    const double ox = o[0], oz = o[2] - kAxisZ;
    const double a = d[0] * d[0] + d[2] * d[2];
    const double b = ox * d[0] + oz * d[2], c0 = ox * ox + oz * oz;
    for (int k = k0;; k += dk) {
      double ta = t0, tb = t1;
      if (d[1] != 0.0) {
        double ya = (y_lo + k * slab_h - o[1]) / d[1], yb = (y_lo + (k + 1) * slab_h - o[1]) / d[1];
        if (ya > yb) std::swap(ya, yb);
        ta = std::max(ta, ya);
        tb = std::min(tb, yb);
      }
      if (ta <= tb) {
        const double R = slab_radius_[k];
        if (a > 0.0) {
          const double disc = b * b - a * (c0 - R * R);
          if (disc >= 0.0) {
            const double sq = std::sqrt(disc);
            const double ca = (-b - sq) / a, cb = (-b + sq) / a;
            if (std::max(ta, ca) <= std::min(tb, cb)) return std::max(ta, ca);
          }
        } else if (c0 <= R * R) {
          return ta;
        }
      }
      if (k == k1) break;
    }
    return kInf;
  }

  // First sub-interval of [ta, tb] (F > 0 at both ends) where F drops to <= 0, found by
  // bisection wherever the Lipschitz bound (min F >= (fa + fb - L (tb - ta)) / 2) allows a root.
  static bool Subdivide(const cv::Vec3d& o, const cv::Vec3d& d, double lip_t, double ta, double fa,
                        double tb, double fb, double min_len, double* ra, double* rfa, double* rb,
                        double* rfb) {
    if (fa + fb - lip_t * (tb - ta) > 0.0 || tb - ta < min_len) return false;
    const double tm = 0.5 * (ta + tb);
    const double fm = F(o + tm * d);
    if (fm <= 0.0) {
      *ra = ta, *rfa = fa, *rb = tm, *rfb = fm;
      return true;
    }
    return Subdivide(o, d, lip_t, ta, fa, tm, fm, min_len, ra, rfa, rb, rfb) ||
           Subdivide(o, d, lip_t, tm, fm, tb, fb, min_len, ra, rfa, rb, rfb);
  }

  // Illinois false position with bisection safeguard on [ta, tb], F(ta) > 0 >= F(tb).
  static double Refine(const cv::Vec3d& o, const cv::Vec3d& d, double ta, double fa, double tb,
                       double fb) {
    const double tol = 1e-9 / cv::norm(d);
    int side = 0;
    for (int iter = 0; iter < 200 && (tb - ta) > tol; ++iter) {
      double tm = (fa - fb) != 0.0 ? tb - fb * (tb - ta) / (fb - fa) : 0.5 * (ta + tb);
      // Fall back to bisection when false position stalls near an end.
      if (!(tm > ta && tm < tb) || iter % 4 == 3) tm = 0.5 * (ta + tb);
      const double fm = F(o + tm * d);
      // Converged when the secant slope puts the root within tol of tm.
      const double slope = (fb - fa) / (tb - ta);
      if (slope != 0.0 && std::abs(fm / slope) < 0.1 * tol) return tm;
      if (fm > 0.0) {
        ta = tm, fa = fm;
        if (side == -1) fb *= 0.5;
        side = -1;
      } else {
        tb = tm, fb = fm;
        if (fm == 0.0) return tm;
        if (side == 1) fa *= 0.5;
        side = 1;
      }
    }
    return tb;  // the end inside the solid (or on it): |t - root| <= 1e-9 mm
  }

  static constexpr int kSlabs = 48;
  double r_max_ = 0.0, lipschitz_ = 1.0;
  double slab_radius_[kSlabs] = {};
};

}  // namespace

double PotRadiusMm(double y_mm) { return PotScene::Radius(y_mm); }

cv::Vec3d TiltedPlaneNormal() { return Normalized(cv::Vec3d(0.3, -0.35, -1.0)); }

std::unique_ptr<Scene> MakeSphereScene(const cv::Vec3d& centre_mm, double radius_mm,
                                       bool with_backdrop, double backdrop_albedo) {
  return std::make_unique<SphereScene>(centre_mm, radius_mm, with_backdrop, backdrop_albedo);
}

std::unique_ptr<Scene> MakePlaneScene(const cv::Vec3d& normal, const cv::Vec3d& point_mm,
                                      bool dark_squares) {
  return std::make_unique<PlaneScene>(normal, point_mm, dark_squares,
                                      dark_squares ? "tilted-plane" : "plane");
}

std::vector<std::string> SceneNames() { return {"sphere", "plane", "tilted-plane", "head", "pot"}; }

std::string SceneDescription(const std::string& name) {
  if (name == "sphere") return "sphere of radius 85 mm centred at (0, -25, 450) mm, black backdrop at 900 mm";
  if (name == "plane") return "white fronto-parallel wall at 450 mm filling the view";
  if (name == "tilted-plane")
    return "plane through (0,0,450) tilted ~19 deg about x and ~17 deg about y (depth ~385-545 "
           "mm), with dark 24 mm squares on a 60 mm grid";
  if (name == "head")
    return "head-like surface at ~390-480 mm: face, nose casting a laser shadow, cheeks, lips, "
           "chin, neck, dark brows and eyes; black backdrop at 900 mm";
  if (name == "pot")
    return "pot (surface of revolution, vertical axis at 470 mm): lip, neck, belly, foot, dark "
           "painted band; black backdrop at 900 mm";
  ThrowUsage("unknown scene '" + name + "'; known scenes: sphere, plane, tilted-plane, head, pot");
}

std::unique_ptr<Scene> MakeScene(const std::string& name, double backdrop_albedo) {
  if (!(backdrop_albedo >= 0.0 && backdrop_albedo <= 1.0)) ThrowUsage("backdrop albedo must be in [0, 1]");
  if (name == "sphere") return MakeSphereScene(kSphereCentreMm, kSphereRadiusMm, true, backdrop_albedo);
  if (name == "plane") return MakePlaneScene({0, 0, -1}, {0, 0, kPlaneDepthMm}, false);
  if (name == "tilted-plane") return MakePlaneScene(TiltedPlaneNormal(), kTiltedPlanePointMm, true);
  if (name == "head") return std::make_unique<HeadScene>(backdrop_albedo);
  if (name == "pot") return std::make_unique<PotScene>(backdrop_albedo);
  ThrowUsage("unknown scene '" + name +
             "' (option --scene); known scenes: sphere, plane, tilted-plane, head, pot");
}

}  // namespace lasersnap::sim
