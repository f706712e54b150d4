#include "lasersnap/calib/raster_calibration.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <sstream>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"

namespace lasersnap::calib {

namespace {

constexpr double kRadToDeg = 180.0 / CV_PI;

std::string Fixed(double value, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, value);
  return buf;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(mid), v.end());
  double m = v[mid];
  if (v.size() % 2 == 0) m = 0.5 * (m + *std::max_element(v.begin(), v.begin() + static_cast<long>(mid)));
  return m;
}

// A peak in both frames.
struct FitPoint {
  cv::Point2f pixel;  // distorted image position
  double x = 0.0, y = 0.0;  // fit frame
};

// Least-squares polynomial y(t), t = (x - centre) / scale, on the points flagged in `use`.
bool FitPolynomial(const std::vector<FitPoint>& pts, const std::vector<char>& use, int degree,
                   double centre, double scale, std::vector<double>& coeffs) {
  const int n_used = static_cast<int>(std::count(use.begin(), use.end(), 1));
  if (n_used < degree + 2) return false;
  Eigen::MatrixXd a(n_used, degree + 1);
  Eigen::VectorXd b(n_used);
  int row = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    if (!use[i]) continue;
    const double t = (pts[i].x - centre) / scale;
    double p = 1.0;
    for (int k = 0; k <= degree; ++k) {
      a(row, k) = p;
      p *= t;
    }
    b(row) = pts[i].y;
    ++row;
  }
  const Eigen::VectorXd c = a.colPivHouseholderQr().solve(b);
  coeffs.assign(c.data(), c.data() + c.size());
  return true;
}

double EvalPolynomial(const std::vector<double>& coeffs, double t) {
  double y = 0.0;
  for (size_t k = coeffs.size(); k-- > 0;) y = y * t + coeffs[k];
  return y;
}

// Robust fit of one line: iterative rejection at reject_sigma robust sigmas (MAD), with a floor
// so that clean data is not trimmed to nothing. Returns false when too few points remain.
bool RobustLineFit(const std::vector<FitPoint>& pts, const WallLineOptions& options, double unit_px,
                   double centre, double scale, std::vector<double>& coeffs, std::vector<char>& inlier) {
  inlier.assign(pts.size(), 1);
  if (!FitPolynomial(pts, inlier, options.fit_degree, centre, scale, coeffs)) return false;
  const double floor_sigma = 0.03 / unit_px;  // 0.03 px: below the peak finder's precision
  for (int it = 0; it < options.reject_iterations; ++it) {
    std::vector<double> abs_res;
    for (size_t i = 0; i < pts.size(); ++i) {
      if (inlier[i]) abs_res.push_back(std::abs(pts[i].y - EvalPolynomial(coeffs, (pts[i].x - centre) / scale)));
    }
    const double sigma = std::max(1.4826 * Median(abs_res), floor_sigma);
    const double limit = options.reject_sigma * sigma;
    std::vector<char> next(pts.size(), 0);
    for (size_t i = 0; i < pts.size(); ++i) {
      next[i] = std::abs(pts[i].y - EvalPolynomial(coeffs, (pts[i].x - centre) / scale)) <= limit;
    }
    if (next == inlier) break;
    std::vector<double> trial;
    if (!FitPolynomial(pts, next, options.fit_degree, centre, scale, trial)) break;
    inlier = next;
    coeffs = trial;
  }
  return true;
}

}  // namespace

double WallLine::EvaluateFit(double x) const { return EvalPolynomial(fit_coeffs, (x - fit_centre) / fit_scale); }

void WallLineOptions::Check() const {
  extraction.Check();
  segments.Check();
  if (!(min_coverage_fraction > 0.0 && min_coverage_fraction <= 1.0)) {
    ThrowUsage("wall lines: min_coverage_fraction must be in (0, 1]");
  }
  if (fit_degree < 0 || fit_degree > 4) ThrowUsage("wall lines: fit degree must be 0-4");
  if (!(reject_sigma > 1.0)) ThrowUsage("wall lines: reject_sigma must be above 1");
  if (!(max_peak_distance_px > 0.0)) ThrowUsage("wall lines: max_peak_distance_px must be positive");
  if (!(max_line_residual_px > 0.0)) ThrowUsage("wall lines: max_line_residual_px must be positive");
  if (!(gap_factor > 1.0)) ThrowUsage("wall lines: gap_factor must be above 1");
  if (min_lines < 1) ThrowUsage("wall lines: min_lines must be at least 1");
  if (threshold && !(*threshold > 0.0 && *threshold < 255.0)) ThrowUsage("wall lines: threshold must be in (0, 255)");
  if (valley_window_px < 2 || valley_window_px > 50) ThrowUsage("wall lines: valley window must be 2-50 px");
  if (expected_lines && *expected_lines < 1) ThrowUsage("--num-lines must be at least 1");
}

namespace {
// FitWallLinesFromPeaks on peaks of a photo shrunk to working_scale of its height: the messages
// give the photo's rows (the lines themselves stay in the working photo's pixels).
WallLines FitWallLines(const LinePeaks& peaks, const CameraIntrinsics& fit_camera, bool normalized, double axis_x,
                       const WallLineOptions& options, const std::string& what, double working_scale) {
  options.Check();
  WallLines out;
  out.image_size = peaks.image_size;
  out.normalized = normalized;
  out.axis_x = axis_x;
  out.fit_unit_px = normalized ? fit_camera.fy() : 1.0;
  out.num_peaks = static_cast<int>(peaks.Count());
  const int width = peaks.image_size.width;

  // Every peak in both frames, indexed per column for reassignment.
  std::vector<cv::Point2d> pixels;
  std::vector<int> column_start(static_cast<size_t>(width) + 1, 0);
  for (int u = 0; u < width && u < static_cast<int>(peaks.columns.size()); ++u) {
    column_start[static_cast<size_t>(u)] = static_cast<int>(pixels.size());
    for (const LinePeak& p : peaks.columns[static_cast<size_t>(u)]) pixels.emplace_back(p.u, p.v);
  }
  for (int u = static_cast<int>(std::min<size_t>(peaks.columns.size(), static_cast<size_t>(width)));
       u <= width; ++u) {
    column_start[static_cast<size_t>(u)] = static_cast<int>(pixels.size());
  }
  std::vector<FitPoint> all(pixels.size());
  {
    const std::vector<cv::Point2d> fit =
        normalized ? UndistortToNormalized(pixels, fit_camera) : pixels;
    for (size_t i = 0; i < pixels.size(); ++i) {
      all[i].pixel = cv::Point2f(static_cast<float>(pixels[i].x), static_cast<float>(pixels[i].y));
      all[i].x = fit[i].x;
      all[i].y = fit[i].y;
    }
  }
  const double unit_px = out.fit_unit_px;
  const double fit_centre = normalized ? 0.0 : axis_x;
  double fit_scale = 1.0;
  {
    // Half the image width in fit units keeps the polynomial well conditioned.
    const std::vector<cv::Point2d> ends =
        normalized ? UndistortToNormalized({{0.0, fit_camera.cy()}, {width - 1.0, fit_camera.cy()}}, fit_camera)
                   : std::vector<cv::Point2d>{{0.0, 0.0}, {width - 1.0, 0.0}};
    fit_scale = std::max(1e-9, 0.5 * std::abs(ends[1].x - ends[0].x));
  }

  // Segments give the initial grouping: cluster them by median height.
  const std::vector<Segment> segments = GroupIntoSegments(peaks, options.segments);
  out.num_segments = static_cast<int>(segments.size());
  struct SegInfo {
    double median_y;
    std::vector<FitPoint> pts;
  };
  std::vector<SegInfo> seg_info;
  {
    std::vector<cv::Point2d> seg_pixels;
    for (const Segment& s : segments) {
      for (const LinePeak& p : s.peaks) seg_pixels.emplace_back(p.u, p.v);
    }
    const std::vector<cv::Point2d> seg_fit =
        normalized ? UndistortToNormalized(seg_pixels, fit_camera) : seg_pixels;
    size_t k = 0;
    for (const Segment& s : segments) {
      SegInfo info;
      std::vector<double> ys;
      for (size_t j = 0; j < s.peaks.size(); ++j, ++k) {
        FitPoint fp;
        fp.pixel = cv::Point2f(static_cast<float>(seg_pixels[k].x), static_cast<float>(seg_pixels[k].y));
        fp.x = seg_fit[k].x;
        fp.y = seg_fit[k].y;
        info.pts.push_back(fp);
        ys.push_back(fp.y);
      }
      info.median_y = Median(ys);
      seg_info.push_back(std::move(info));
    }
  }
  std::sort(seg_info.begin(), seg_info.end(),
            [](const SegInfo& a, const SegInfo& b) { return a.median_y < b.median_y; });
  const double tol = options.max_peak_distance_px / unit_px;
  struct Cluster {
    std::vector<FitPoint> pts;
    double sum_wy = 0.0;
    double mean() const { return sum_wy / static_cast<double>(pts.size()); }
  };
  std::vector<Cluster> clusters;
  for (SegInfo& s : seg_info) {
    if (clusters.empty() || std::abs(s.median_y - clusters.back().mean()) > tol) clusters.emplace_back();
    Cluster& c = clusters.back();
    for (const FitPoint& p : s.pts) {
      c.pts.push_back(p);
      c.sum_wy += s.median_y;
    }
  }

  auto coverage_of = [&](const std::vector<FitPoint>& pts) {
    std::vector<char> seen(static_cast<size_t>(std::max(1, width)), 0);
    for (const FitPoint& p : pts) {
      const int u = static_cast<int>(std::lround(p.pixel.x));
      if (u >= 0 && u < width) seen[static_cast<size_t>(u)] = 1;
    }
    return static_cast<double>(std::count(seen.begin(), seen.end(), 1)) / std::max(1, width);
  };

  // First fit per long cluster.
  std::vector<std::vector<double>> fits;
  for (const Cluster& c : clusters) {
    if (coverage_of(c.pts) < options.min_coverage_fraction) {
      ++out.num_dropped_clusters;
      continue;
    }
    std::vector<double> coeffs;
    std::vector<char> inl;
    if (!RobustLineFit(c.pts, options, unit_px, fit_centre, fit_scale, coeffs, inl)) {
      ++out.num_dropped_clusters;
      continue;
    }
    fits.push_back(coeffs);
  }
  std::sort(fits.begin(), fits.end(), [&](const std::vector<double>& a, const std::vector<double>& b) {
    return EvalPolynomial(a, (axis_x - fit_centre) / fit_scale) < EvalPolynomial(b, (axis_x - fit_centre) / fit_scale);
  });

  // Reassign every peak to the nearest fitted line (within max_peak_distance_px), one peak per
  // line and column, then refit robustly: peaks the segmentation left out come back.
  std::vector<std::vector<FitPoint>> members(fits.size());
  for (int u = 0; u < width; ++u) {
    std::vector<double> best_dist(fits.size(), 1e300);
    std::vector<int> best_idx(fits.size(), -1);
    for (int i = column_start[static_cast<size_t>(u)]; i < column_start[static_cast<size_t>(u) + 1]; ++i) {
      const FitPoint& p = all[static_cast<size_t>(i)];
      int nearest = -1;
      double nearest_dist = tol;
      for (size_t l = 0; l < fits.size(); ++l) {
        const double d = std::abs(p.y - EvalPolynomial(fits[l], (p.x - fit_centre) / fit_scale));
        if (d <= nearest_dist) {
          nearest_dist = d;
          nearest = static_cast<int>(l);
        }
      }
      if (nearest >= 0 && nearest_dist < best_dist[static_cast<size_t>(nearest)]) {
        best_dist[static_cast<size_t>(nearest)] = nearest_dist;
        best_idx[static_cast<size_t>(nearest)] = i;
      }
    }
    for (size_t l = 0; l < fits.size(); ++l) {
      if (best_idx[l] >= 0) members[l].push_back(all[static_cast<size_t>(best_idx[l])]);
    }
  }

  for (size_t l = 0; l < fits.size(); ++l) {
    WallLine line;
    std::vector<char> inl;
    if (!RobustLineFit(members[l], options, unit_px, fit_centre, fit_scale, line.fit_coeffs, inl)) continue;
    line.fit_centre = fit_centre;
    line.fit_scale = fit_scale;
    std::vector<FitPoint> inlier_pts;
    double sum_sq = 0.0;
    for (size_t i = 0; i < members[l].size(); ++i) {
      const FitPoint& p = members[l][i];
      if (inl[i]) {
        line.inliers_px.push_back(p.pixel);
        inlier_pts.push_back(p);
        const double r = (p.y - line.EvaluateFit(p.x)) * unit_px;
        sum_sq += r * r;
      } else {
        line.outliers_px.push_back(p.pixel);
      }
    }
    line.coverage_fraction = coverage_of(inlier_pts);
    if (line.coverage_fraction < options.min_coverage_fraction) {
      ++out.num_dropped_clusters;
      continue;
    }
    line.residual_rms_px = std::sqrt(sum_sq / std::max<size_t>(1, line.inliers_px.size()));
    if (line.residual_rms_px > options.max_line_residual_px) {
      ++out.num_dropped_clusters;
      continue;
    }
    line.y_at_axis = line.EvaluateFit(axis_x);
    if (normalized) {
      line.v_at_axis_px = ProjectToPixels({cv::Point3d(axis_x, line.y_at_axis, 1.0)}, fit_camera)[0].y;
    } else {
      line.v_at_axis_px = line.y_at_axis;
    }
    out.lines.push_back(std::move(line));
  }
  std::sort(out.lines.begin(), out.lines.end(),
            [](const WallLine& a, const WallLine& b) { return a.y_at_axis < b.y_at_axis; });
  // Two fits may have converged onto the same line: keep the better covered one.
  for (size_t i = 1; i < out.lines.size();) {
    if (std::abs(out.lines[i].y_at_axis - out.lines[i - 1].y_at_axis) * unit_px < options.max_peak_distance_px) {
      const size_t drop = out.lines[i].coverage_fraction > out.lines[i - 1].coverage_fraction ? i - 1 : i;
      out.lines.erase(out.lines.begin() + static_cast<long>(drop));
      continue;
    }
    ++i;
  }
  for (size_t i = 0; i < out.lines.size(); ++i) out.lines[i].index = static_cast<int>(i);

  // Counts and gaps.
  const int n = static_cast<int>(out.lines.size());
  if (n < options.min_lines) {
    ThrowNothingToReconstruct(what + ": found " + std::to_string(n) + " laser line(s) across the wall, need at least " +
                              std::to_string(options.min_lines) +
                              " (laser on? wall lit too brightly? wall at the right distance?)");
  }
  if (n >= 3) {
    std::vector<double> spacing(static_cast<size_t>(n - 1));
    for (int i = 0; i + 1 < n; ++i) {
      spacing[static_cast<size_t>(i)] = out.lines[static_cast<size_t>(i + 1)].y_at_axis -
                                        out.lines[static_cast<size_t>(i)].y_at_axis;
    }
    for (int i = 0; i + 1 < n; ++i) {
      std::vector<double> local;
      for (int j = std::max(0, i - 4); j <= std::min(n - 2, i + 4); ++j) {
        if (j != i) local.push_back(spacing[static_cast<size_t>(j)]);
      }
      const double expected = Median(local);
      if (spacing[static_cast<size_t>(i)] > options.gap_factor * expected) {
        const WallLine& a = out.lines[static_cast<size_t>(i)];
        const WallLine& b = out.lines[static_cast<size_t>(i + 1)];
        ThrowNothingToReconstruct(
            what + ": a laser line is missing between lines " + std::to_string(i) + " and " +
            std::to_string(i + 1) + " (rows " + Fixed(FromResizedPixel(a.v_at_axis_px, working_scale), 1) +
            " and " + Fixed(FromResizedPixel(b.v_at_axis_px, working_scale), 1) + " px, spacing " +
            Fixed(spacing[static_cast<size_t>(i)] * unit_px / working_scale, 1) + " px where about " +
            Fixed(expected * unit_px / working_scale, 1) +
            " px is expected); the angles would be assigned to the wrong planes: retake the photo with every line visible");
      }
    }
  }
  if (options.expected_lines && n != *options.expected_lines) {
    ThrowNothingToReconstruct(what + ": found " + std::to_string(n) + " laser lines but --num-lines says " +
                              std::to_string(*options.expected_lines) +
                              "; the top-most or bottom-most line is probably outside the photo: move the wall");
  }
  return out;
}
}  // namespace

WallLines FitWallLinesFromPeaks(const LinePeaks& peaks, const CameraIntrinsics& fit_camera,
                                bool normalized, double axis_x, const WallLineOptions& options,
                                const std::string& what) {
  return FitWallLines(peaks, fit_camera, normalized, axis_x, options, what, 1.0);
}

LinePeaks FindWallPeaks(const cv::Mat& wall_bgr, const WallLineOptions& options) {
  options.Check();
  if (wall_bgr.empty() || wall_bgr.type() != CV_8UC3) ThrowBadInput("wall photo must be an 8-bit colour image");
  cv::Mat channel, s;
  cv::extractChannel(wall_bgr, channel, options.extraction.laser_channel);
  channel.convertTo(channel, CV_32F);
  const int k = options.extraction.gaussian_kernel_px;
  cv::GaussianBlur(channel, s, cv::Size(k, k), 0, 0, cv::BORDER_REPLICATE);
  LinePeaks result;
  result.image_size = wall_bgr.size();
  result.threshold_used = options.threshold ? *options.threshold : EstimatePeakThreshold(s);
  result.columns.assign(static_cast<size_t>(wall_bgr.cols), {});
  const float threshold = static_cast<float>(result.threshold_used);
  const int w = options.valley_window_px;
  for (int u = 0; u < s.cols; ++u) {
    std::vector<LinePeak>& column = result.columns[static_cast<size_t>(u)];
    for (int v = 1; v + 1 < s.rows; ++v) {
      const float peak = s.at<float>(v, u);
      // >= above and > below: a two-row plateau gives one peak.
      if (!(peak >= s.at<float>(v - 1, u) && peak > s.at<float>(v + 1, u))) continue;
      float left = peak, right = peak;
      for (int r = std::max(0, v - w); r < v; ++r) left = std::min(left, s.at<float>(r, u));
      for (int r = v + 1; r <= std::min(s.rows - 1, v + w); ++r) right = std::min(right, s.at<float>(r, u));
      if (peak - std::max(left, right) < threshold) continue;
      // Log-parabola start value; RefinePeakRows does the precise fit.
      const double bg = std::min(left, right);
      const double a = std::max(1e-3, s.at<float>(v - 1, u) - bg), b = std::max(1e-3, peak - bg),
                   c = std::max(1e-3, s.at<float>(v + 1, u) - bg);
      const double denom = std::log(a) - 2.0 * std::log(b) + std::log(c);
      const double delta = denom < -1e-9 ? std::clamp(0.5 * (std::log(a) - std::log(c)) / denom, -0.5, 0.5) : 0.0;
      column.push_back(LinePeak{u, static_cast<float>(v + delta), peak, 0.f});
    }
  }
  return result;
}

int RefinePeakRows(const cv::Mat& wall_bgr, int channel, LinePeaks& peaks, bool use_luma) {
  CV_Assert(wall_bgr.type() == CV_8UC3 && channel >= 0 && channel < 3);
  const int rows = wall_bgr.rows;
  int refined = 0;
  for (std::vector<LinePeak>& column : peaks.columns) {
    for (LinePeak& p : column) {
      const int v0 = static_cast<int>(std::lround(p.v));
      if (v0 < 2 || v0 + 2 >= rows || p.u < 0 || p.u >= wall_bgr.cols) continue;
      double y[5];
      for (int k = 0; k < 5; ++k) {
        const cv::Vec3b& px = wall_bgr.at<cv::Vec3b>(v0 - 2 + k, p.u);
        // JPEG keeps luma at full resolution but halves chroma vertically (4:2:0), which
        // shifts a red line by up to 0.1 px depending on its row phase; luma does not.
        y[k] = use_luma ? 0.299 * px[2] + 0.587 * px[1] + 0.114 * px[0] : px[channel];
      }
      // Model y(x) = b + a exp(-(x - mu)^2 / (2 s^2)), x = row - v0; Gauss-Newton from the
      // core's estimate, damped (Levenberg) for safety.
      double b = std::min({y[0], y[4]}), a = std::max(1.0, y[2] - b), mu = p.v - v0, s = 1.2;
      double lambda = 1e-3;
      auto cost_of = [&](double b_, double a_, double mu_, double s_) {
        double c = 0.0;
        for (int k = 0; k < 5; ++k) {
          const double x = k - 2.0, e = b_ + a_ * std::exp(-(x - mu_) * (x - mu_) / (2 * s_ * s_)) - y[k];
          c += e * e;
        }
        return c;
      };
      double cost = cost_of(b, a, mu, s);
      bool ok = true;
      for (int it = 0; it < 20; ++it) {
        cv::Matx44d jtj = cv::Matx44d::zeros();
        cv::Vec4d jtr(0, 0, 0, 0);
        for (int k = 0; k < 5; ++k) {
          const double x = k - 2.0, dx = x - mu, g = std::exp(-dx * dx / (2 * s * s));
          const double r = b + a * g - y[k];
          const cv::Vec4d j(1.0, g, a * g * dx / (s * s), a * g * dx * dx / (s * s * s));
          for (int m = 0; m < 4; ++m) {
            jtr[m] += j[m] * r;
            for (int q = 0; q < 4; ++q) jtj(m, q) += j[m] * j[q];
          }
        }
        cv::Matx44d damped = jtj;
        for (int m = 0; m < 4; ++m) damped(m, m) *= (1.0 + lambda);
        cv::Vec4d step;
        if (!cv::solve(damped, -jtr, step, cv::DECOMP_CHOLESKY)) {
          ok = false;
          break;
        }
        const double nb = b + step[0], na = a + step[1], nmu = mu + step[2], ns = s + step[3];
        if (!(na > 0.0) || !(ns > 0.2) || ns > 5.0) {
          lambda *= 10.0;
          if (lambda > 1e6) break;
          continue;
        }
        const double ncost = cost_of(nb, na, nmu, ns);
        if (ncost <= cost) {
          b = nb;
          a = na;
          mu = nmu;
          s = ns;
          const bool converged = std::abs(step[2]) < 1e-5;
          cost = ncost;
          lambda = std::max(1e-7, lambda * 0.1);
          if (converged) break;
        } else {
          lambda *= 10.0;
          if (lambda > 1e6) break;
        }
      }
      if (!ok || !(std::abs(mu) <= 1.0) || !(s > 0.3 && s < 4.0)) continue;
      p.v = static_cast<float>(v0 + mu);
      ++refined;
    }
  }
  return refined;
}

namespace {
void CheckWallImage(const cv::Mat& wall_bgr, cv::Size expected, const std::string& what) {
  if (wall_bgr.empty()) ThrowBadInput(what + ": image is empty or could not be decoded");
  if (wall_bgr.type() != CV_8UC3) ThrowBadInput(what + ": expected an 8-bit colour image");
  if (expected.area() > 0 && wall_bgr.size() != expected) {
    ThrowBadInput(what + ": image is " + std::to_string(wall_bgr.cols) + "x" + std::to_string(wall_bgr.rows) +
                  " but the camera file expects " + std::to_string(expected.width) + "x" +
                  std::to_string(expected.height) + "; use the camera file of this camera setting");
  }
}
}  // namespace

namespace {
// The wall's peak finder and fits work in pixels tuned at 640 px (the valleys' window, the
// 3-pixel Gaussian, the peaks' distance to a line): they hold up to 1600 px (measured on the
// virtual rig's wall at 640-1600 px: all 60 lines, angles within 0.0005 deg RMS of the truth),
// while at 1920 px a line went missing and at 2560 px none was found. Wider photos are shrunk
// by the smallest whole factor that fits, and the lines mapped back to the photo's pixels.
constexpr int kMaxWallWorkingWidthPx = 1600;

// A wall photo at its working size, and that size's share of the photo's width and height.
struct WorkingWall {
  cv::Mat image;
  double sx = 1.0, sy = 1.0;
  explicit WorkingWall(const cv::Mat& wall_bgr)
      : image(ResizedByArea(wall_bgr, ShrunkToWidth(wall_bgr.size(), kMaxWallWorkingWidthPx))),
        sx(static_cast<double>(image.cols) / wall_bgr.cols),
        sy(static_cast<double>(image.rows) / wall_bgr.rows) {}
  bool shrunk() const { return sx != 1.0 || sy != 1.0; }
};

// Lines found on a photo shrunk to (sx, sy) of its width and height, in the photo's pixels: a
// working pixel (x, y) is at (FromResizedPixel(x, sx), FromResizedPixel(y, sy)) there
// (cv::resize's pixel centres; sx and sy differ when the size does not divide). Normalised
// fits are the same at either size; pixel fits (the ruler path) are remapped term by term.
void ToPhotoPixels(WallLines& lines, cv::Size photo_size, double sx, double sy) {
  auto px = [sx](double x) { return FromResizedPixel(x, sx); };
  auto py = [sy](double y) { return FromResizedPixel(y, sy); };
  auto point = [&](const cv::Point2f& p) { return cv::Point2f(static_cast<float>(px(p.x)), static_cast<float>(py(p.y))); };
  lines.image_size = photo_size;
  if (lines.normalized) {
    lines.fit_unit_px /= sy;
  } else {
    lines.axis_x = px(lines.axis_x);
  }
  for (WallLine& line : lines.lines) {
    for (cv::Point2f& p : line.inliers_px) p = point(p);
    for (cv::Point2f& p : line.outliers_px) p = point(p);
    if (!lines.normalized) {
      // y = sum c_k t^k with t = (x - centre) / scale, in working pixels on both axes.
      for (size_t k = 0; k < line.fit_coeffs.size(); ++k) line.fit_coeffs[k] /= sy;
      if (!line.fit_coeffs.empty()) line.fit_coeffs[0] += 0.5 / sy - 0.5;
      line.fit_centre = px(line.fit_centre);
      line.fit_scale /= sx;
      line.y_at_axis = py(line.y_at_axis);
    }
    line.v_at_axis_px = py(line.v_at_axis_px);
    line.residual_rms_px /= sy;
  }
}

// Peaks of the wall photo (of the working size), refined as the options ask.
LinePeaks WallPeaks(const cv::Mat& wall_bgr, const WallLineOptions& options, const std::string& what) {
  LinePeaks peaks =
      options.use_core_peak_finder ? ExtractLinePeaks(wall_bgr, options.extraction) : FindWallPeaks(wall_bgr, options);
  if (peaks.Count() == 0) ThrowNothingToReconstruct(what + ": no laser line found (is the laser on?)");
  if (options.refine_peaks) RefinePeakRows(wall_bgr, options.extraction.laser_channel, peaks, options.refine_on_luma);
  return peaks;
}
}  // namespace

WallLines FindWallLines(const cv::Mat& wall_bgr, const CameraIntrinsics& camera,
                        const WallLineOptions& options, const std::string& what) {
  options.Check();
  CheckWallImage(wall_bgr, cv::Size(camera.image_width, camera.image_height), what);
  const WorkingWall working(wall_bgr);
  WallLines lines = FitWallLines(WallPeaks(working.image, options, what),
                                 IntrinsicsForImageSize(camera, working.image.size()), true, 0.0, options, what,
                                 working.sy);
  if (working.shrunk()) ToPhotoPixels(lines, wall_bgr.size(), working.sx, working.sy);
  return lines;
}

WallLines FindWallLinesInPixels(const cv::Mat& wall_bgr, double axis_column_px,
                                const WallLineOptions& options, const std::string& what) {
  options.Check();
  CheckWallImage(wall_bgr, cv::Size(), what);
  const WorkingWall working(wall_bgr);
  CameraIntrinsics identity;
  identity.image_width = working.image.cols;
  identity.image_height = working.image.rows;
  WallLines lines = FitWallLines(WallPeaks(working.image, options, what), identity, false,
                                 ToResizedPixel(axis_column_px, working.sx), options, what, working.sy);
  if (working.shrunk()) ToPhotoPixels(lines, wall_bgr.size(), working.sx, working.sy);
  return lines;
}

void RulerMarks::Check() const {
  if (!std::isfinite(tick1_row_px) || !std::isfinite(tick2_row_px) ||
      std::abs(tick2_row_px - tick1_row_px) < 5.0) {
    ThrowUsage("--ruler-ticks: give two tick rows at least 5 px apart, e.g. --ruler-ticks 41.5,402");
  }
  if (!(tick_spacing_mm > 0.0) || !std::isfinite(tick_spacing_mm)) {
    ThrowUsage("--tick-spacing-mm: the real distance between the two ticks must be positive (mm)");
  }
  if (!std::isfinite(axis_row_px)) ThrowUsage("--axis-row: must be a pixel row");
  if (axis_column_px && !std::isfinite(*axis_column_px)) ThrowUsage("--axis-column: must be a pixel column");
}

namespace {
void CheckGeometry(double wall_distance_mm, double baseline_d_mm, double offset_a_mm) {
  if (!(wall_distance_mm > 0.0) || !std::isfinite(wall_distance_mm)) {
    ThrowUsage("--wall-distance-mm: must be a positive distance in mm");
  }
  if (!std::isfinite(baseline_d_mm) || baseline_d_mm == 0.0) {
    ThrowUsage("--baseline-mm: must be a non-zero distance in mm");
  }
  if (!std::isfinite(offset_a_mm)) ThrowUsage("--offset-mm: must be finite");
  if (wall_distance_mm + offset_a_mm <= 0.0) ThrowUsage("--offset-mm: the wall must lie in front of the generator");
}

RasterCalibration FromTangents(const std::vector<double>& tangents, const std::vector<double>& residuals_px,
                               double wall_distance_mm, double d, double a) {
  RasterCalibration cal;
  cal.raster.baseline_d_mm = d;
  cal.raster.offset_a_mm = a;
  WallResult wall;
  wall.wall_distance_mm = wall_distance_mm;
  wall.num_lines = static_cast<int>(tangents.size());
  double sum_sq = 0.0;
  for (size_t i = 0; i < tangents.size(); ++i) {
    PlaneResult p;
    p.angle_deg = std::atan(tangents[i]) * kRadToDeg;
    p.residual_rms_px = residuals_px[i];
    sum_sq += residuals_px[i] * residuals_px[i];
    cal.raster.elevation_angles_deg.push_back(p.angle_deg);
    cal.planes.push_back(p);
  }
  wall.rms_fit_px = std::sqrt(sum_sq / std::max<size_t>(1, tangents.size()));
  cal.walls.push_back(wall);
  return cal;
}
}  // namespace

RasterCalibration AnglesFromWall(const WallLines& lines, double wall_distance_mm, double baseline_d_mm,
                                 double offset_a_mm) {
  CheckGeometry(wall_distance_mm, baseline_d_mm, offset_a_mm);
  if (!lines.normalized) ThrowUsage("AnglesFromWall needs lines fitted with a camera file (FindWallLines)");
  std::vector<double> tangents, residuals;
  for (const WallLine& l : lines.lines) {
    // Inverse of RasterRowOnWallNormalized: tan(theta) = (d - y_n Z) / (Z + a).
    tangents.push_back((baseline_d_mm - l.y_at_axis * wall_distance_mm) / (wall_distance_mm + offset_a_mm));
    residuals.push_back(l.residual_rms_px);
  }
  return FromTangents(tangents, residuals, wall_distance_mm, baseline_d_mm, offset_a_mm);
}

RasterCalibration AnglesFromRuler(const WallLines& lines, const RulerMarks& ruler, double wall_distance_mm,
                                  double baseline_d_mm, double offset_a_mm) {
  ruler.Check();
  CheckGeometry(wall_distance_mm, baseline_d_mm, offset_a_mm);
  if (lines.normalized) ThrowUsage("AnglesFromRuler needs lines fitted in pixels (FindWallLinesInPixels)");
  const double mm_per_px = ruler.MmPerPixel();
  std::vector<double> tangents, residuals;
  for (const WallLine& l : lines.lines) {
    const double y_on_wall_mm = (l.y_at_axis - ruler.axis_row_px) * mm_per_px;  // y down
    tangents.push_back((baseline_d_mm - y_on_wall_mm) / (wall_distance_mm + offset_a_mm));
    residuals.push_back(l.residual_rms_px);
  }
  RasterCalibration cal = FromTangents(tangents, residuals, wall_distance_mm, baseline_d_mm, offset_a_mm);
  CameraIntrinsics cam;
  cam.image_width = lines.image_size.width;
  cam.image_height = lines.image_size.height;
  const double f = wall_distance_mm / mm_per_px;
  const double cx = ruler.axis_column_px.value_or((cam.image_width - 1) * 0.5);
  cam.camera_matrix = cv::Matx33d(f, 0, cx, 0, f, ruler.axis_row_px, 0, 0, 1);
  cam.distortion = {0, 0, 0, 0, 0};
  cal.ruler_camera = cam;
  return cal;
}

RasterCalibration FitRasterFromWalls(const std::vector<WallObservation>& walls, double baseline_d_init_mm,
                                     double offset_a_init_mm) {
  if (walls.size() < 2) ThrowUsage("fitting baseline and offset needs photos of the wall at two or more distances");
  const size_t n_lines = walls[0].lines.lines.size();
  double z_min = 1e300, z_max = -1e300;
  for (size_t k = 0; k < walls.size(); ++k) {
    CheckGeometry(walls[k].wall_distance_mm, baseline_d_init_mm, offset_a_init_mm);
    if (!walls[k].lines.normalized) ThrowUsage("FitRasterFromWalls needs lines fitted with a camera file");
    if (walls[k].lines.lines.size() != n_lines) {
      ThrowNothingToReconstruct("wall photo " + std::to_string(k + 1) + " shows " +
                                std::to_string(walls[k].lines.lines.size()) + " laser lines but wall photo 1 shows " +
                                std::to_string(n_lines) + "; every photo must show all lines");
    }
    z_min = std::min(z_min, walls[k].wall_distance_mm);
    z_max = std::max(z_max, walls[k].wall_distance_mm);
  }
  if (z_max - z_min < 20.0) {
    ThrowUsage("--wall-distance-mm: the walls must be at least 20 mm apart in depth to fit baseline and offset");
  }
  const size_t n_walls = walls.size();
  // Closed form: on each plane Y = c_i - t_i Z (c_i = d - t_i a), so y_n Z = c_i - t_i Z is linear in Z.
  std::vector<double> t(n_lines), c(n_lines);
  for (size_t i = 0; i < n_lines; ++i) {
    double sz = 0, sy = 0, szz = 0, szy = 0;
    for (const WallObservation& w : walls) {
      const double z = w.wall_distance_mm, yz = w.lines.lines[i].y_at_axis * z;
      sz += z;
      sy += yz;
      szz += z * z;
      szy += z * yz;
    }
    const double nw = static_cast<double>(n_walls);
    const double slope = (nw * szy - sz * sy) / (nw * szz - sz * sz);
    t[i] = -slope;
    c[i] = (sy - slope * sz) / nw;
  }
  double d = baseline_d_init_mm, a = offset_a_init_mm;
  if (n_lines >= 2) {
    // c_i = d - a t_i: straight line through (t_i, c_i).
    Eigen::MatrixXd m(static_cast<long>(n_lines), 2);
    Eigen::VectorXd b(static_cast<long>(n_lines));
    for (size_t i = 0; i < n_lines; ++i) {
      m(static_cast<long>(i), 0) = 1.0;
      m(static_cast<long>(i), 1) = -t[i];
      b(static_cast<long>(i)) = c[i];
    }
    const Eigen::Vector2d sol = m.colPivHouseholderQr().solve(b);
    d = sol(0);
    a = sol(1);
  }
  // Joint Gauss-Newton on the rows: r_ik = y_ik - (d - t_i (Z_k + a)) / Z_k.
  const long n_params = static_cast<long>(n_lines) + 2;
  const long n_res = static_cast<long>(n_lines * n_walls);
  for (int it = 0; it < 10; ++it) {
    Eigen::MatrixXd j = Eigen::MatrixXd::Zero(n_res, n_params);
    Eigen::VectorXd r(n_res);
    long row = 0;
    for (size_t k = 0; k < n_walls; ++k) {
      const double z = walls[k].wall_distance_mm;
      for (size_t i = 0; i < n_lines; ++i, ++row) {
        r(row) = walls[k].lines.lines[i].y_at_axis - (d - t[i] * (z + a)) / z;
        j(row, 0) = -1.0 / z;
        j(row, 1) = t[i] / z;
        j(row, 2 + static_cast<long>(i)) = (z + a) / z;
      }
    }
    const Eigen::VectorXd step = j.colPivHouseholderQr().solve(-r);
    d += step(0);
    a += step(1);
    for (size_t i = 0; i < n_lines; ++i) t[i] += step(2 + static_cast<long>(i));
    if (step.cwiseAbs().maxCoeff() < 1e-12) break;
  }

  RasterCalibration cal;
  cal.fitted_baseline_offset = true;
  cal.raster.baseline_d_mm = d;
  cal.raster.offset_a_mm = a;
  double axis_sq = 0.0;
  std::vector<double> wall_sq(n_walls, 0.0);
  for (size_t i = 0; i < n_lines; ++i) {
    PlaneResult p;
    p.angle_deg = std::atan(t[i]) * kRadToDeg;
    // Distance of the common axis (Y = d, Z = -a) from plane i fitted alone (Y = c_i - t_i Z).
    p.axis_residual_mm = (d + t[i] * (-a) - c[i]) / std::sqrt(1.0 + t[i] * t[i]);
    double sq = 0.0;
    for (size_t k = 0; k < n_walls; ++k) {
      const double z = walls[k].wall_distance_mm;
      const double res_px =
          (walls[k].lines.lines[i].y_at_axis - (d - t[i] * (z + a)) / z) * walls[k].lines.fit_unit_px;
      wall_sq[k] += res_px * res_px;
      sq = std::max(sq, walls[k].lines.lines[i].residual_rms_px);
    }
    p.residual_rms_px = sq;
    axis_sq += p.axis_residual_mm * p.axis_residual_mm;
    cal.raster.elevation_angles_deg.push_back(p.angle_deg);
    cal.planes.push_back(p);
  }
  cal.axis_rms_mm = std::sqrt(axis_sq / std::max<size_t>(1, n_lines));
  for (size_t k = 0; k < n_walls; ++k) {
    WallResult w;
    w.wall_distance_mm = walls[k].wall_distance_mm;
    w.num_lines = static_cast<int>(n_lines);
    w.rms_fit_px = std::sqrt(wall_sq[k] / std::max<size_t>(1, n_lines));
    cal.walls.push_back(w);
  }
  return cal;
}

std::string FormatRasterCalibrationReport(const RasterCalibration& cal) {
  std::ostringstream out;
  const RasterParams& r = cal.raster;
  out << "raster calibration: " << r.elevation_angles_deg.size() << " laser planes, baseline d "
      << Fixed(r.baseline_d_mm, 3) << " mm" << (cal.fitted_baseline_offset ? " (fitted)" : " (given)")
      << ", offset a " << Fixed(r.offset_a_mm, 3) << " mm" << (cal.fitted_baseline_offset ? " (fitted)" : " (given)")
      << "\n";
  for (const WallResult& w : cal.walls) {
    out << "wall at " << Fixed(w.wall_distance_mm, 1) << " mm: " << w.num_lines << " lines";
    if (cal.fitted_baseline_offset) out << ", RMS row residual of the joint model " << Fixed(w.rms_fit_px, 3) << " px";
    out << "\n";
  }
  if (cal.fitted_baseline_offset) {
    out << "common axis: planes fitted one by one miss the common axis by " << Fixed(cal.axis_rms_mm, 3)
        << " mm RMS (0 = the generator matches the paper's model of one common axis)\n";
  }
  if (cal.ruler_camera) {
    const CameraIntrinsics& c = *cal.ruler_camera;
    out << "ruler scale: focal length " << Fixed(c.fx(), 2) << " px, principal point (" << Fixed(c.cx(), 1) << ", "
        << Fixed(c.cy(), 1) << "), no distortion model (calibrate the camera for better accuracy)\n";
  }
  out << "line  angle_deg  fit_residual_px" << (cal.fitted_baseline_offset ? "  axis_residual_mm" : "") << "\n";
  double worst = 0.0;
  for (size_t i = 0; i < cal.planes.size(); ++i) {
    const PlaneResult& p = cal.planes[i];
    char buf[128];
    std::snprintf(buf, sizeof(buf), "%4zu  %9.4f  %15.3f", i, p.angle_deg, p.residual_rms_px);
    out << buf;
    if (cal.fitted_baseline_offset) {
      std::snprintf(buf, sizeof(buf), "  %16.3f", p.axis_residual_mm);
      out << buf;
    }
    out << "\n";
    worst = std::max(worst, p.residual_rms_px);
  }
  if (worst > 0.5) out << "warning: some line fits exceed 0.5 px RMS: is the wall flat and evenly lit?\n";
  return out.str();
}

}  // namespace lasersnap::calib
