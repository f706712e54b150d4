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

LaserPlane FitPlane(const std::vector<cv::Vec3d>& pts) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : pts) c += Eigen::Vector3d(p[0], p[1], p[2]);
  c /= static_cast<double>(pts.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : pts) {
    const Eigen::Vector3d d = Eigen::Vector3d(p[0], p[1], p[2]) - c;
    cov += d * d.transpose();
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
std::vector<cv::Vec3d> LaserPointsOnBoard(const cv::Mat& laser_bgr, const cv::Mat& board_bgr,
                                          const BoardPose& pose, const CameraIntrinsics& camera,
                                          const RowLineOptions& line_options, double options_min_white_ratio) {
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
    if (lo < options_min_white_ratio * hi) continue;  // a black square or an edge in the window
    pixels.emplace_back(c.u, c.v);
  }
  const auto xy = UndistortToNormalized(pixels, camera);
  // Board plane in the camera: normal R e_z through t.
  const cv::Vec3d n(pose.rotation(0, 2), pose.rotation(1, 2), pose.rotation(2, 2));
  const LaserPlane board_plane{n, -n.dot(pose.translation_mm)};
  std::vector<cv::Vec3d> out;
  for (const auto& p : xy) {
    if (auto x = IntersectRayWithPlane({p.x, p.y}, board_plane)) out.push_back(*x);
  }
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
  std::vector<std::vector<cv::Vec3d>> laser_points(num_lasers);
  std::vector<size_t> laser_poses(num_lasers, 0);
  for (const auto& set : photos) {
    if (set.board_bgr.empty()) ThrowBadInput(set.name + ": empty board photo");
    auto pose = FindBoard(set.board_bgr, camera, board);
    if (!pose) {
      ThrowBadInput(set.name + ": no " + std::to_string(board.inner_cols) + "x" + std::to_string(board.inner_rows) +
                    " checkerboard found; check --board (inner corners) and the photo");
    }
    for (size_t l = 0; l < set.laser_bgr.size(); ++l) {
      if (set.laser_bgr[l].empty()) continue;
      auto pts = LaserPointsOnBoard(set.laser_bgr[l], set.board_bgr, *pose, camera, options.line,
                                    options.min_white_ratio);
      if (pts.size() >= 10) {
        laser_points[l].insert(laser_points[l].end(), pts.begin(), pts.end());
        ++laser_poses[l];
      }
    }
    result.board_reprojection_rms_px.push_back(pose->rms_px);
    poses.push_back(std::move(*pose));
  }
  if (poses.size() < 3) ThrowNothingToReconstruct("need the board at 3 or more table angles, got " + std::to_string(poses.size()));
  result.poses_used = poses.size();

  // Laser planes: fit, trim, refit.
  for (size_t l = 0; l < num_lasers; ++l) {
    PlaneFitReport rep;
    rep.poses = laser_poses[l];
    if (laser_poses[l] < 2 || laser_points[l].size() < 30) {
      ThrowNothingToReconstruct("laser " + std::to_string(l) + ": its line was found on the board in " +
                                std::to_string(laser_poses[l]) + " pose(s); need 2 or more at different angles");
    }
    std::vector<cv::Vec3d> pts = laser_points[l];
    LaserPlane plane = FitPlane(pts);
    for (int pass = 0; pass < 3; ++pass) {
      double sq = 0;
      for (const auto& p : pts) sq += std::pow(plane.SignedDistanceMm(p), 2);
      const double rms = std::sqrt(sq / pts.size());
      std::vector<cv::Vec3d> kept;
      for (const auto& p : pts) {
        if (std::abs(plane.SignedDistanceMm(p)) <= options.trim_sigma * rms) kept.push_back(p);
      }
      if (kept.size() == pts.size() || kept.size() < 30) break;
      rep.trimmed += pts.size() - kept.size();
      pts = std::move(kept);
      plane = FitPlane(pts);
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
  result.axis_trace_planarity_rms_mm = std::sqrt(std::max(0.0, solver.eigenvalues()[0]) /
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
  result.axis_centre_spread_mm = std::sqrt(spread / centres.size());
  result.axis_circle_rms_mm = circle_n ? std::sqrt(circle_sq / circle_n) : 0.0;
  const Eigen::Vector3d up = axis.y() <= 0 ? axis : Eigen::Vector3d(-axis);
  // A point on the axis line, at the height of the mean corner.
  Eigen::Vector3d mean_all = Eigen::Vector3d::Zero();
  for (const auto& m : means) mean_all += m;
  mean_all /= static_cast<double>(means.size());
  Eigen::Vector3d on_axis = e1 * centre.x() + e2 * centre.y() + axis * axis.dot(mean_all);
  // Down to the table: the bottom corner row sits origin_height above it.
  double h_bottom = 0;
  int n_bottom = 0;
  for (int i = 0; i < board.inner_cols; ++i) {
    for (const auto& x : traces[(board.inner_rows - 1) * board.inner_cols + i]) {
      h_bottom += up.dot(x - on_axis);
      ++n_bottom;
    }
  }
  h_bottom /= n_bottom;
  on_axis += up * (h_bottom - board.origin_height_mm);
  result.turntable.axis_point_in_cam_mm = cv::Vec3d(on_axis.x(), on_axis.y(), on_axis.z());
  result.turntable.axis_direction_in_cam = cv::Vec3d(axis.x(), axis.y(), axis.z());
  result.turntable.step_deg = step_deg;
  return result;
}

}  // namespace lasersnap::turntable
