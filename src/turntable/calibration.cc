#include "lasersnap/turntable/calibration.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"

namespace lasersnap::turntable {

void StandingBoardSpec::Check() const {
  if (inner_cols < 3 || inner_rows < 3) ThrowUsage("--board needs at least 3x3 inner corners");
  if (!(square_mm > 0.0)) ThrowUsage("--square-mm must be positive");
  if (!std::isfinite(origin_height_mm)) ThrowUsage("--origin-height-mm must be finite");
}

LaserPlane FitPlane(const std::vector<cv::Vec3d>& pts) { return FitPlaneWeighted(pts, {}); }

LaserPlane FitPlaneWeighted(const std::vector<cv::Vec3d>& pts, const std::vector<double>& weights) {
  const bool weighted = !weights.empty();
  auto weight = [&](size_t i) { return weighted ? weights[i] : 1.0; };
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  double sw = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    c += weight(i) * Eigen::Vector3d(pts[i][0], pts[i][1], pts[i][2]);
    sw += weight(i);
  }
  c /= sw;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector3d d = Eigen::Vector3d(pts[i][0], pts[i][1], pts[i][2]) - c;
    cov += weight(i) * d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(cov);
  Eigen::Vector3d n = solver.eigenvectors().col(0);
  if (n.x() < 0) n = -n;
  return LaserPlane{cv::Vec3d(n.x(), n.y(), n.z()), -n.dot(c)};
}

namespace {

struct BoardPose {
  cv::Matx33d rotation;  // cam_from_board
  cv::Vec3d translation_mm;
  std::vector<cv::Point2f> corners;  // image, ordered (first corner top-left)
  double rms_px = 0;
};

std::optional<BoardPose> FindBoard(const cv::Mat& bgr, const CameraIntrinsics& camera,
                                   const StandingBoardSpec& board) {
  cv::Mat gray;
  cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  std::vector<cv::Point2f> corners;
  const cv::Size pattern(board.inner_cols, board.inner_rows);
  if (!cv::findChessboardCorners(gray, pattern, corners,
                                 cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) {
    return std::nullopt;
  }
  cv::cornerSubPix(gray, corners, cv::Size(5, 5), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 50, 1e-4));
  // The board stands upright: make the first corner the top-left one in the image.
  if (corners.front().y > corners.back().y) std::reverse(corners.begin(), corners.end());
  std::vector<cv::Point3f> object;
  for (int j = 0; j < board.inner_rows; ++j) {
    for (int i = 0; i < board.inner_cols; ++i) {
      object.emplace_back(static_cast<float>(i * board.square_mm), static_cast<float>(j * board.square_mm), 0.f);
    }
  }
  cv::Vec3d rvec, tvec;
  const cv::Mat k(camera.camera_matrix);
  const cv::Mat dist = camera.DistortionMat();
  if (!cv::solvePnP(object, corners, k, dist, rvec, tvec, false, cv::SOLVEPNP_ITERATIVE)) return std::nullopt;
  cv::solvePnPRefineLM(object, corners, k, dist, rvec, tvec);
  BoardPose pose;
  cv::Rodrigues(rvec, pose.rotation);
  pose.translation_mm = tvec;
  pose.corners = corners;
  std::vector<cv::Point2f> projected;
  cv::projectPoints(object, rvec, tvec, k, dist, projected);
  double sq = 0;
  for (size_t i = 0; i < corners.size(); ++i) {
    const cv::Point2f d = projected[i] - corners[i];
    sq += d.dot(d);
  }
  pose.rms_px = std::sqrt(sq / corners.size());
  return pose;
}

// Laser points on the board of one pose, camera frame (mm).
// Only rows where the board is uniformly white around the line are kept: a square edge inside
// the centre-of-mass window biases the centre (the laser is dimmer on black).
// Albedo-normalised centre of the laser line in row v near u_init: the laser signal (laser
// channel minus the brightest other channel) divided by the board photo's laser channel (the
// same pose, lit: proportional to the board's reflectance), so a black/white square edge beside
// or under the line no longer pulls the centre of mass toward the white side. The board photo
// is averaged over rows v-1..v+1 (its noise is divided into the signal). Centre of mass above
// the window's lower end, re-centred once (as ExtractRowCentres). Returns false when the
// window leaves the image or holds no signal; *board_level = the mean board level in the
// window (the signal-to-noise ratio of the normalised profile scales with it).
bool AlbedoNormalisedCentre(const cv::Mat& laser_bgr, const cv::Mat& board_bgr, int channel, int v, double u_init,
                            int half, double* centre, double* board_level) {
  const int reach = half + 2;
  const int a = static_cast<int>(std::floor(u_init)) - reach, b = static_cast<int>(std::ceil(u_init)) + reach;
  if (a < 0 || b >= laser_bgr.cols || v < 1 || v + 1 >= laser_bgr.rows) return false;
  std::vector<double> s(static_cast<size_t>(b - a + 1));
  double level = 0;
  const int c1 = (channel + 1) % 3, c2 = (channel + 2) % 3;
  for (int u = a; u <= b; ++u) {
    const cv::Vec3b& l = laser_bgr.at<cv::Vec3b>(v, u);
    const double signal = std::max(0, static_cast<int>(l[channel]) - std::max(l[c1], l[c2]));
    double albedo = 0;
    for (int dv = -1; dv <= 1; ++dv) albedo += board_bgr.at<cv::Vec3b>(v + dv, u)[channel];
    albedo /= 3.0;
    level += albedo;
    s[static_cast<size_t>(u - a)] = signal / std::max(albedo, 4.0);
  }
  *board_level = level / (b - a + 1);
  double c = u_init;
  for (int pass = 0; pass < 2; ++pass) {
    const double lo = c - half, hi = c + half;
    const int i0 = std::max(a, static_cast<int>(std::floor(lo))), i1 = std::min(b, static_cast<int>(std::ceil(hi)));
    const double background = std::min(s[static_cast<size_t>(i0 - a)], s[static_cast<size_t>(i1 - a)]);
    double sw = 0, swx = 0;
    for (int i = i0; i <= i1; ++i) {
      double frac = 1.0;
      if (i < lo + 0.5) frac = std::clamp(i + 0.5 - lo, 0.0, 1.0);
      if (i > hi - 0.5) frac = std::min(frac, std::clamp(hi + 0.5 - i, 0.0, 1.0));
      const double w = frac * std::max(0.0, s[static_cast<size_t>(i - a)] - background);
      sw += w;
      swx += w * i;
    }
    if (!(sw > 0)) return false;
    c = swx / sw;
  }
  *centre = c;
  return std::abs(c - u_init) < half;
}

// The laser line's rays on the board of one pose (undistorted, normalised), with a weight per
// ray (inverse variance up to a constant: the squared board level under the line when
// albedo-normalised, else 1).
std::vector<cv::Point2d> LaserRaysOnBoard(const cv::Mat& laser_bgr, const cv::Mat& board_bgr,
                                          const BoardPose& pose, const CameraIntrinsics& camera,
                                          const TurntableCalibrationOptions& options, std::vector<double>* weights) {
  const RowLineOptions& line_options = options.line;
  cv::Mat gray;
  cv::cvtColor(board_bgr, gray, cv::COLOR_BGR2GRAY);
  std::vector<cv::Point2f> hull;
  cv::convexHull(pose.corners, hull);
  const cv::Rect box = cv::boundingRect(hull);
  RowLineOptions o = line_options;
  o.u_begin = std::max(0, box.x);
  o.u_end = std::min(laser_bgr.cols, box.x + box.width + 1);
  const auto centres = ExtractRowCentres(laser_bgr, o);
  std::vector<cv::Point2d> pixels;
  weights->clear();
  for (const auto& c : centres) {
    if (cv::pointPolygonTest(hull, cv::Point2f(c.u, static_cast<float>(c.v)), true) <= 2.0) continue;
    const int reach = o.window_half_px + 1;
    const int u0 = static_cast<int>(std::floor(c.u)) - reach, u1 = static_cast<int>(std::ceil(c.u)) + reach;
    if (u0 < 0 || u1 >= gray.cols) continue;
    int lo = 255, hi = 0;
    for (int v = std::max(0, c.v - 1); v <= std::min(gray.rows - 1, c.v + 1); ++v) {
      for (int u = u0; u <= u1; ++u) {
        lo = std::min<int>(lo, gray.at<uchar>(v, u));
        hi = std::max<int>(hi, gray.at<uchar>(v, u));
      }
    }
    if (lo < options.min_white_ratio * hi) continue;  // a black square or an edge in the window
    double u = c.u, w = 1.0;
    if (options.albedo_normalised_line) {
      double level = 0;
      if (!AlbedoNormalisedCentre(laser_bgr, board_bgr, o.laser_channel, c.v, c.u, o.window_half_px, &u, &level)) continue;
      w = level * level;
    }
    pixels.emplace_back(u, c.v);
    weights->push_back(w);
  }
  return UndistortToNormalized(pixels, camera);
}

LaserPlane BoardPlaneInCam(const BoardPose& pose) {
  // Board plane in the camera: normal R e_z through t.
  const cv::Vec3d n(pose.rotation(0, 2), pose.rotation(1, 2), pose.rotation(2, 2));
  return LaserPlane{n, -n.dot(pose.translation_mm)};
}



std::vector<cv::Point3f> BoardObjectPoints(const StandingBoardSpec& board) {
  std::vector<cv::Point3f> object;
  for (int j = 0; j < board.inner_rows; ++j) {
    for (int i = 0; i < board.inner_cols; ++i) {
      object.emplace_back(static_cast<float>(i * board.square_mm), static_cast<float>(j * board.square_mm), 0.f);
    }
  }
  return object;
}

struct AxisFit {
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ(), point = Eigen::Vector3d::Zero();  // unit direction (the table turns positively), point on the table
  double planarity_rms_mm = 0, circle_rms_mm = 0, centre_spread_mm = 0;
};

// Moves a point of the axis line along it to the table surface: the bottom corner row sits
// origin_height above it.
Eigen::Vector3d AxisPointOnTable(const Eigen::Vector3d& axis, Eigen::Vector3d on_axis, const std::vector<BoardPose>& poses,
                                 const StandingBoardSpec& board) {
  const Eigen::Vector3d up = axis.y() <= 0 ? axis : Eigen::Vector3d(-axis);
  double h_bottom = 0;
  int n_bottom = 0;
  for (const auto& pose : poses) {
    for (int i = 0; i < board.inner_cols; ++i) {
      const cv::Vec3d x = pose.rotation * cv::Vec3d(i * board.square_mm, (board.inner_rows - 1) * board.square_mm, 0) +
                          pose.translation_mm;
      h_bottom += up.dot(Eigen::Vector3d(x[0], x[1], x[2]) - on_axis);
      ++n_bottom;
    }
  }
  h_bottom /= n_bottom;
  return on_axis + up * (h_bottom - board.origin_height_mm);
}

// Axis from the corner traces of independent board poses (see the header).
AxisFit AxisFromPoses(const std::vector<BoardPose>& poses, const StandingBoardSpec& board,
                      const TurntableCalibrationOptions& options) {
  AxisFit fit;
  // Axis from the corner traces.
  const int n_corners = board.inner_cols * board.inner_rows;
  std::vector<std::vector<Eigen::Vector3d>> traces(n_corners);
  for (const auto& pose : poses) {
    for (int j = 0; j < board.inner_rows; ++j) {
      for (int i = 0; i < board.inner_cols; ++i) {
        const cv::Vec3d x = pose.rotation * cv::Vec3d(i * board.square_mm, j * board.square_mm, 0) + pose.translation_mm;
        traces[j * board.inner_cols + i].emplace_back(x[0], x[1], x[2]);
      }
    }
  }
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  std::vector<Eigen::Vector3d> means(n_corners);
  for (int c = 0; c < n_corners; ++c) {
    Eigen::Vector3d m = Eigen::Vector3d::Zero();
    for (const auto& x : traces[c]) m += x;
    m /= static_cast<double>(traces[c].size());
    means[c] = m;
    for (const auto& x : traces[c]) scatter += (x - m) * (x - m).transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(scatter);
  Eigen::Vector3d axis = solver.eigenvectors().col(0);
  // Sense: the board turns positively (right-hand rule) from each photo to the next.
  double sense = 0;
  for (size_t k = 1; k < poses.size(); ++k) {
    const cv::Matx33d rel = poses[k].rotation * poses[k - 1].rotation.t();
    cv::Vec3d rvec;
    cv::Rodrigues(rel, rvec);
    sense += axis.dot(Eigen::Vector3d(rvec[0], rvec[1], rvec[2]));
  }
  if (sense < 0) axis = -axis;
  fit.planarity_rms_mm = std::sqrt(std::max(0.0, solver.eigenvalues()[0]) /
                                                 static_cast<double>(n_corners * poses.size()));
  // Circle per corner in the plane perpendicular to the axis (Kasa fit).
  Eigen::Vector3d e1 = (std::abs(axis.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY());
  e1 = (e1 - axis * axis.dot(e1)).normalized();
  const Eigen::Vector3d e2 = axis.cross(e1);
  std::vector<Eigen::Vector2d> centres;
  std::vector<double> weights;
  double circle_sq = 0;
  size_t circle_n = 0;
  for (int c = 0; c < n_corners; ++c) {
    const auto& tr = traces[c];
    Eigen::MatrixXd a(tr.size(), 3);
    Eigen::VectorXd b(tr.size());
    for (size_t k = 0; k < tr.size(); ++k) {
      const double x = e1.dot(tr[k]), y = e2.dot(tr[k]);
      a(k, 0) = x;
      a(k, 1) = y;
      a(k, 2) = 1.0;
      b[k] = -(x * x + y * y);
    }
    const Eigen::Vector3d s = a.colPivHouseholderQr().solve(b);
    const Eigen::Vector2d centre(-s[0] / 2, -s[1] / 2);
    const double r2 = centre.squaredNorm() - s[2];
    if (!(r2 > 0)) continue;
    const double radius = std::sqrt(r2);
    if (radius < options.min_corner_radius_mm) continue;
    for (size_t k = 0; k < tr.size(); ++k) {
      const double d = (Eigen::Vector2d(e1.dot(tr[k]), e2.dot(tr[k])) - centre).norm() - radius;
      circle_sq += d * d;
      ++circle_n;
    }
    centres.push_back(centre);
    // Longer arcs locate their centre better: weight by radius squared.
    weights.push_back(r2);
  }
  if (centres.size() < 3) ThrowNothingToReconstruct("the board corners trace too few usable circles about the axis");
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double wsum = 0;
  for (size_t i = 0; i < centres.size(); ++i) {
    centre += weights[i] * centres[i];
    wsum += weights[i];
  }
  centre /= wsum;
  double spread = 0;
  for (const auto& c : centres) spread += (c - centre).squaredNorm();
  fit.centre_spread_mm = std::sqrt(spread / centres.size());
  fit.circle_rms_mm = circle_n ? std::sqrt(circle_sq / circle_n) : 0.0;
  // A point on the axis line, at the height of the mean corner.
  Eigen::Vector3d mean_all = Eigen::Vector3d::Zero();
  for (const auto& m : means) mean_all += m;
  mean_all /= static_cast<double>(means.size());
  Eigen::Vector3d on_axis = e1 * centre.x() + e2 * centre.y() + axis * axis.dot(mean_all);
  fit.direction = axis;
  fit.point = AxisPointOnTable(axis, on_axis, poses, board);
  return fit;
}

// Joint board refinement: every photo shows the same board turned about one axis, so
// cam_from_board_k = Rot(a, theta_k) * cam_from_board_0 about the axis line (a, p). Parameters:
// board pose 0 (6), axis direction (2) and point (2, perpendicular to a), theta_k (k >= 1):
// 10 + N - 1 instead of 6 N independent PnP poses. Levenberg-Marquardt on the reprojection
// error of all corners (distorted pixels, the camera's distortion model). A frontal board's
// tilt is poorly fixed by its own corners (depth errors up to 0.1 mm, tilt 0.1 deg measured on
// the virtual rig); shared by all photos it is fixed by the oblique ones. Updates the poses
// (rotation, translation, rms_px) in place and returns the axis (unit direction, point).
struct JointAxis {
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ(), point = Eigen::Vector3d::Zero();
  std::vector<double> theta_rad;
  bool ok = false;
};

JointAxis RefineBoardPosesJointly(std::vector<BoardPose>* poses, const StandingBoardSpec& board,
                                  const CameraIntrinsics& camera, const Eigen::Vector3d& axis0,
                                  const Eigen::Vector3d& point0) {
  JointAxis out;
  const size_t n = poses->size();
  if (n < 3) return out;
  const std::vector<cv::Point3f> object = BoardObjectPoints(board);
  const cv::Mat k(camera.camera_matrix);
  const cv::Mat dist = camera.DistortionMat();
  Eigen::Vector3d e1 = (std::abs(axis0.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY());
  e1 = (e1 - axis0 * axis0.dot(e1)).normalized();
  const Eigen::Vector3d e2 = axis0.cross(e1);
  const Eigen::Vector3d p0 = point0 - axis0 * axis0.dot(point0);  // any point of the line
  const cv::Matx33d r0 = (*poses)[0].rotation;
  const cv::Vec3d t0 = (*poses)[0].translation_mm;
  cv::Vec3d rvec0;
  cv::Rodrigues(r0, rvec0);
  const int np = 10 + static_cast<int>(n) - 1;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(np);
  for (int i = 0; i < 3; ++i) {
    x[i] = rvec0[i];
    x[3 + i] = t0[i];
  }
  // Initial angles: the rotation of each pose relative to pose 0 about the axis.
  for (size_t j = 1; j < n; ++j) {
    cv::Vec3d rv;
    cv::Rodrigues((*poses)[j].rotation * r0.t(), rv);
    x[10 + j - 1] = axis0.dot(Eigen::Vector3d(rv[0], rv[1], rv[2]));
  }
  struct Model {
    Eigen::Vector3d a, p;
    cv::Matx33d r0;
    cv::Vec3d t0;
  };
  auto model = [&](const Eigen::VectorXd& v) {
    Model m;
    m.a = (axis0 + v[6] * e1 + v[7] * e2).normalized();
    m.p = p0 + v[8] * e1 + v[9] * e2;
    cv::Rodrigues(cv::Vec3d(v[0], v[1], v[2]), m.r0);
    m.t0 = cv::Vec3d(v[3], v[4], v[5]);
    return m;
  };
  auto pose_of = [&](const Model& m, const Eigen::VectorXd& v, size_t j, cv::Matx33d* r, cv::Vec3d* t) {
    const double theta = j == 0 ? 0.0 : v[10 + j - 1];
    const cv::Matx33d rot = AxisAngleRotation(cv::Vec3d(m.a.x(), m.a.y(), m.a.z()), theta);
    const cv::Vec3d p(m.p.x(), m.p.y(), m.p.z());
    *r = rot * m.r0;
    *t = rot * (m.t0 - p) + p;
  };
  const size_t per = object.size() * 2;
  auto residuals = [&](const Eigen::VectorXd& v, Eigen::VectorXd* r) {
    r->resize(static_cast<Eigen::Index>(per * n));
    const Model m = model(v);
    std::vector<cv::Point2f> projected;
    for (size_t j = 0; j < n; ++j) {
      cv::Matx33d rot;
      cv::Vec3d t, rv;
      pose_of(m, v, j, &rot, &t);
      cv::Rodrigues(rot, rv);
      cv::projectPoints(object, rv, t, k, dist, projected);
      for (size_t i = 0; i < object.size(); ++i) {
        (*r)[static_cast<Eigen::Index>(j * per + 2 * i)] = projected[i].x - (*poses)[j].corners[i].x;
        (*r)[static_cast<Eigen::Index>(j * per + 2 * i + 1)] = projected[i].y - (*poses)[j].corners[i].y;
      }
    }
  };
  Eigen::VectorXd r;
  residuals(x, &r);
  double cost = r.squaredNorm();
  double lambda = 1e-3;
  bool converged = false;
  for (int it = 0; it < 50 && !converged; ++it) {
    Eigen::MatrixXd jac(r.size(), np);
    for (int c = 0; c < np; ++c) {
      const double h = (c >= 3 && c < 6) || c == 8 || c == 9 ? 1e-4 : 1e-7;
      Eigen::VectorXd xp = x, xm = x, rp, rm;
      xp[c] += h;
      xm[c] -= h;
      residuals(xp, &rp);
      residuals(xm, &rm);
      jac.col(c) = (rp - rm) / (2 * h);
    }
    const Eigen::MatrixXd jtj = jac.transpose() * jac;
    const Eigen::VectorXd g = jac.transpose() * r;
    bool improved = false;
    for (int tries = 0; tries < 10 && !improved; ++tries) {
      Eigen::MatrixXd a = jtj;
      for (int c = 0; c < np; ++c) a(c, c) += lambda * std::max(jtj(c, c), 1e-12);
      const Eigen::VectorXd step = a.ldlt().solve(-g);
      Eigen::VectorXd rn;
      residuals(x + step, &rn);
      const double cn = rn.squaredNorm();
      if (std::isfinite(cn) && cn < cost) {
        const double gain = cost - cn;
        x += step;
        r = rn;
        cost = cn;
        lambda = std::max(lambda * 0.3, 1e-9);
        improved = true;
        converged = gain < 1e-10 * cost;
      } else {
        lambda *= 10;
      }
    }
    if (!improved) break;
  }
  const Model m = model(x);
  for (size_t j = 0; j < n; ++j) {
    BoardPose& pose = (*poses)[j];
    pose_of(m, x, j, &pose.rotation, &pose.translation_mm);
    pose.rms_px = std::sqrt(r.segment(static_cast<Eigen::Index>(j * per), static_cast<Eigen::Index>(per)).squaredNorm() /
                            static_cast<double>(object.size()));
    out.theta_rad.push_back(j == 0 ? 0.0 : x[10 + j - 1]);
  }
  out.direction = m.a;
  out.point = m.p;
  out.ok = true;
  return out;
}
}  // namespace

TurntableCalibration CalibrateTurntable(const CameraIntrinsics& camera, const std::vector<BoardPhotoSet>& photos,
                                        const StandingBoardSpec& board, double step_deg,
                                        const TurntableCalibrationOptions& options) {
  board.Check();
  options.line.Check();
  if (!std::isfinite(step_deg)) ThrowUsage("--step-deg must be finite");
  TurntableCalibration result;
  std::vector<BoardPose> poses;
  size_t num_lasers = 0;
  for (const auto& set : photos) num_lasers = std::max(num_lasers, set.laser_bgr.size());
  // Per laser, per photo set: the line's rays on the board (empty when no photo / too few).
  std::vector<std::vector<std::vector<cv::Point2d>>> laser_rays(num_lasers);
  std::vector<std::vector<std::vector<double>>> laser_weights(num_lasers);
  for (const auto& set : photos) {
    if (set.board_bgr.empty()) ThrowBadInput(set.name + ": empty board photo");
    auto pose = FindBoard(set.board_bgr, camera, board);
    if (!pose) {
      ThrowBadInput(set.name + ": no " + std::to_string(board.inner_cols) + "x" + std::to_string(board.inner_rows) +
                    " checkerboard found; check --board (inner corners) and the photo");
    }
    for (size_t l = 0; l < num_lasers; ++l) {
      std::vector<cv::Point2d> rays;
      std::vector<double> w;
      if (l < set.laser_bgr.size() && !set.laser_bgr[l].empty()) {
        rays = LaserRaysOnBoard(set.laser_bgr[l], set.board_bgr, *pose, camera, options, &w);
      }
      if (rays.size() < 10) {
        rays.clear();
        w.clear();
      }
      laser_rays[l].push_back(std::move(rays));
      laser_weights[l].push_back(std::move(w));
    }
    poses.push_back(std::move(*pose));
  }
  if (poses.size() < 3) ThrowNothingToReconstruct("need the board at 3 or more table angles, got " + std::to_string(poses.size()));
  result.poses_used = poses.size();
  const std::vector<BoardPose> single_poses = poses;  // independent PnP poses (axis diagnostics)
  // Axis from the independent poses: the start of the joint refinement, and its diagnostics.
  const AxisFit fit = AxisFromPoses(single_poses, board, options);
  JointAxis joint;
  if (options.joint_board_refinement) joint = RefineBoardPosesJointly(&poses, board, camera, fit.direction, fit.point);
  for (const auto& pose : poses) {
    result.board_reprojection_rms_px.push_back(pose.rms_px);
    result.board_planes_in_cam.push_back(BoardPlaneInCam(pose));
  }
  std::vector<std::vector<cv::Vec3d>> laser_points(num_lasers);
  std::vector<std::vector<double>> point_weights(num_lasers);
  std::vector<size_t> laser_poses(num_lasers, 0);
  result.laser_points_in_cam_mm.assign(num_lasers, std::vector<std::vector<cv::Vec3d>>(poses.size()));
  for (size_t l = 0; l < num_lasers; ++l) {
    for (size_t k = 0; k < poses.size(); ++k) {
      if (laser_rays[l][k].empty()) continue;
      const LaserPlane board_plane = BoardPlaneInCam(poses[k]);
      std::vector<cv::Vec3d> pts;
      for (size_t i = 0; i < laser_rays[l][k].size(); ++i) {
        const cv::Point2d& xy = laser_rays[l][k][i];
        if (auto x = IntersectRayWithPlane({xy.x, xy.y}, board_plane)) {
          pts.push_back(*x);
          point_weights[l].push_back(laser_weights[l][k][i]);
        }
      }
      laser_points[l].insert(laser_points[l].end(), pts.begin(), pts.end());
      ++laser_poses[l];
      result.laser_points_in_cam_mm[l][k] = std::move(pts);
    }
  }

  // Laser planes: weighted fit, trim (weighted residuals beyond trim_sigma RMS), refit.
  for (size_t l = 0; l < num_lasers; ++l) {
    PlaneFitReport rep;
    rep.poses = laser_poses[l];
    if (laser_poses[l] < 2 || laser_points[l].size() < 30) {
      ThrowNothingToReconstruct("laser " + std::to_string(l) + ": its line was found on the board in " +
                                std::to_string(laser_poses[l]) + " pose(s); need 2 or more at different angles");
    }
    std::vector<cv::Vec3d> pts = laser_points[l];
    std::vector<double> w = point_weights[l];
    double mean_w = 0;
    for (double x : w) mean_w += x;
    mean_w /= static_cast<double>(w.size());
    for (double& x : w) x /= mean_w;
    LaserPlane plane = FitPlaneWeighted(pts, w);
    for (int pass = 0; pass < 3; ++pass) {
      double sq = 0, sw = 0;
      for (size_t i = 0; i < pts.size(); ++i) {
        sq += w[i] * std::pow(plane.SignedDistanceMm(pts[i]), 2);
        sw += w[i];
      }
      const double rms = std::sqrt(sq / sw);
      std::vector<cv::Vec3d> kept;
      std::vector<double> kept_w;
      for (size_t i = 0; i < pts.size(); ++i) {
        if (std::sqrt(w[i]) * std::abs(plane.SignedDistanceMm(pts[i])) <= options.trim_sigma * rms) {
          kept.push_back(pts[i]);
          kept_w.push_back(w[i]);
        }
      }
      if (kept.size() == pts.size() || kept.size() < 30) break;
      rep.trimmed += pts.size() - kept.size();
      pts = std::move(kept);
      w = std::move(kept_w);
      plane = FitPlaneWeighted(pts, w);
    }
    double sq = 0, mx = 0;
    for (const auto& p : pts) {
      const double d = std::abs(plane.SignedDistanceMm(p));
      sq += d * d;
      mx = std::max(mx, d);
    }
    rep.plane = plane;
    rep.points = pts.size();
    rep.rms_mm = std::sqrt(sq / pts.size());
    rep.max_mm = mx;
    result.laser_planes.push_back(plane);
    result.plane_reports.push_back(rep);
  }

  result.axis_trace_planarity_rms_mm = fit.planarity_rms_mm;
  result.axis_circle_rms_mm = fit.circle_rms_mm;
  result.axis_centre_spread_mm = fit.centre_spread_mm;
  Eigen::Vector3d axis = fit.direction, on_axis = fit.point;
  if (joint.ok) {
    axis = joint.direction.dot(fit.direction) >= 0 ? joint.direction : Eigen::Vector3d(-joint.direction);
    on_axis = AxisPointOnTable(axis, joint.point, poses, board);
  }
  result.turntable.axis_point_in_cam_mm = cv::Vec3d(on_axis.x(), on_axis.y(), on_axis.z());
  result.turntable.axis_direction_in_cam = cv::Vec3d(axis.x(), axis.y(), axis.z());
  result.turntable.step_deg = step_deg;
  return result;
}

}  // namespace lasersnap::turntable
