#include "lasersnap/turntable/frame_processing.h"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"

namespace lasersnap::turntable {

void RowLineOptions::Check() const {
  if (laser_channel < 0 || laser_channel > 2) ThrowUsage("laser channel must be 0, 1 or 2 (BGR)");
  if (!(threshold >= 0.0 && threshold <= 255.0)) ThrowUsage("--threshold must be in [0, 255]");
  if (smooth_kernel_px < 1 || smooth_kernel_px % 2 == 0 || smooth_kernel_px > 31) {
    ThrowUsage("line smoothing kernel must be an odd number of pixels in [1, 31]");
  }
  if (window_half_px < 1 || window_half_px > 30) ThrowUsage("line window must be 1-30 pixels");
  if (!(max_line_width_px > 0.0)) ThrowUsage("maximum line width must be positive");
  if (u_begin < 0) ThrowUsage("line search column range must start at >= 0");
  if (v_begin < 0) ThrowUsage("line search row range must start at >= 0");
  if (row_step < 1) ThrowUsage("row step must be >= 1");
}

void RoiOptions::Check() const {
  if (!(radius_mm > 0.0) || !std::isfinite(radius_mm)) ThrowUsage("--roi-radius-mm must be positive");
  if (!(max_height_mm > min_height_mm)) ThrowUsage("ROI maximum height must exceed the minimum");
  if (!std::isfinite(table_height_mm)) ThrowUsage("table height must be finite");
}

void FrameOptions::Check() const {
  line.Check();
  roi.Check();
}

std::vector<RowCentre> ExtractRowCentres(const cv::Mat& laser_bgr, const RowLineOptions& o) {
  o.Check();
  if (laser_bgr.empty() || laser_bgr.type() != CV_8UC3) {
    ThrowBadInput("laser frame must be a non-empty 8-bit colour image");
  }
  const int width = laser_bgr.cols;
  const int u0 = std::clamp(o.u_begin, 0, width);
  const int u1 = o.u_end <= 0 ? width : std::clamp(o.u_end, 0, width);
  const int v0 = std::clamp(o.v_begin, 0, laser_bgr.rows);
  const int v1 = o.v_end <= 0 ? laser_bgr.rows : std::clamp(o.v_end, 0, laser_bgr.rows);
  std::vector<RowCentre> out;
  if (u1 - u0 < 3 || v1 <= v0) return out;

  // 1D Gaussian weights along the row.
  const int half_k = o.smooth_kernel_px / 2;
  float kernel[31];
  std::fill(kernel, kernel + 31, 1.f);
  if (half_k > 0) {
    const double sigma = 0.3 * ((o.smooth_kernel_px - 1) * 0.5 - 1) + 0.8;  // OpenCV's rule
    double sum = 0;
    for (int i = -half_k; i <= half_k; ++i) {
      kernel[i + half_k] = static_cast<float>(std::exp(-i * i / (2 * sigma * sigma)));
      sum += kernel[i + half_k];
    }
    for (int i = 0; i < o.smooth_kernel_px; ++i) kernel[i] = static_cast<float>(kernel[i] / sum);
  }

  // One pass per row over the laser channel of [u0, u1): the raw profile and its maximum. The
  // smoothed profile is a convex combination of raw values, so it can reach the threshold
  // only within half_k pixels of a raw value that does: rows without one are skipped, and the
  // smoothing is evaluated only there and where the width test and the centre of mass look
  // (on demand, cached per row). Results are those of smoothing the whole row.
  const int n = u1 - u0;
  const int channel = o.laser_channel;
  const float threshold = static_cast<float>(o.threshold);
  // Slack for float rounding of the kernel sum (weights add up to 1 +- a few ulp).
  const float candidate_level = threshold - 1e-3f * (1.f + threshold);
  std::vector<float> raw(n), smooth(n);
  std::vector<int> smooth_row(n, -1);  // row for which smooth[i] is valid
  out.reserve((v1 - v0) / o.row_step + 1);
  // Every row_step-th row counted from row 0, whatever the row range.
  const int v_first = (v0 + o.row_step - 1) / o.row_step * o.row_step;
  for (int v = v_first; v < v1; v += o.row_step) {
    const uchar* px = laser_bgr.ptr<uchar>(v) + 3 * u0;
    float raw_max = 0.f;
    if (!o.subtract_other_channels) {
      for (int i = 0; i < n; ++i) {
        const float value = px[3 * i + channel];
        raw[i] = value;
        raw_max = std::max(raw_max, value);
      }
    } else {
      const int c1 = (channel + 1) % 3, c2 = (channel + 2) % 3;
      for (int i = 0; i < n; ++i) {
        const int d = static_cast<int>(px[3 * i + channel]) - std::max(px[3 * i + c1], px[3 * i + c2]);
        const float value = static_cast<float>(std::max(0, d));
        raw[i] = value;
        raw_max = std::max(raw_max, value);
      }
    }
    if (raw_max < candidate_level) continue;
    const auto smooth_at = [&](int i) -> float {
      if (smooth_row[i] == v) return smooth[i];
      float s = 0.f;
      if (i >= half_k && i + half_k < n) {
        const float* r = &raw[i - half_k];
        for (int k = 0; k < o.smooth_kernel_px; ++k) s += kernel[k] * r[k];
      } else {
        for (int k = -half_k; k <= half_k; ++k) s += kernel[k + half_k] * raw[std::clamp(i + k, 0, n - 1)];
      }
      smooth[i] = s;
      smooth_row[i] = v;
      return s;
    };
    // The peak: smoothed maximum >= threshold, ties keep the first (plateaus are centred by
    // the centre of mass below). Candidates in increasing order, each once.
    int best = -1;
    float best_value = threshold;
    int next_unvisited = 0;
    for (int j = 0; j < n; ++j) {
      if (raw[j] < candidate_level) continue;
      const int a = std::max(next_unvisited, j - half_k);
      const int b = std::min(n - 1, j + half_k);
      for (int i = a; i <= b; ++i) {
        const float s = smooth_at(i);
        if (s >= best_value && (s > best_value || best < 0)) {
          best_value = s;
          best = i;
        }
      }
      next_unvisited = std::max(next_unvisited, b + 1);
    }
    if (best < 0) continue;
    // Width test: the run above half the peak (relative to the row's background).
    const float half = 0.5f * best_value;
    int left = best, right = best;
    while (left > 0 && smooth_at(left - 1) > half) {
      --left;
      if (right - left + 1 > o.max_line_width_px) break;
    }
    while (right < n - 1 && smooth_at(right + 1) > half) {
      ++right;
      if (right - left + 1 > o.max_line_width_px) break;
    }
    if (right - left + 1 > o.max_line_width_px) continue;
    // Centre of mass of the smoothed profile above its local background, in a window that is
    // re-centred once on the first estimate (a window centred on the integer peak biases the
    // estimate toward it).
    double centre = best;
    for (int pass = 0; pass < 2; ++pass) {
      const double lo = centre - o.window_half_px, hi = centre + o.window_half_px;
      const int i0 = std::max(0, static_cast<int>(std::floor(lo)));
      const int i1 = std::min(n - 1, static_cast<int>(std::ceil(hi)));
      const float background = std::min(smooth_at(i0), smooth_at(i1));
      double sw = 0, swx = 0;
      for (int i = i0; i <= i1; ++i) {
        // Fractional weight for the two border pixels keeps the window exactly symmetric.
        double frac = 1.0;
        if (i < lo + 0.5) frac = std::clamp(i + 0.5 - lo, 0.0, 1.0);
        if (i > hi - 0.5) frac = std::min(frac, std::clamp(hi + 0.5 - i, 0.0, 1.0));
        const double w = frac * std::max(0.f, smooth_at(i) - background);
        sw += w;
        swx += w * i;
      }
      if (sw <= 0) break;
      centre = swx / sw;
    }
    out.push_back({static_cast<float>(u0 + centre), v, best_value});
  }
  return out;
}

cv::Matx33d AxisAngleRotation(const cv::Vec3d& unit_axis, double angle_rad) {
  cv::Vec3d rvec = unit_axis * angle_rad;
  cv::Matx33d r;
  cv::Rodrigues(rvec, r);
  return r;
}

RigidTransform ObjectFromCamAtFrame(const TurntableParams& tt, double frame_index) {
  const double theta = frame_index * tt.step_deg * CV_PI / 180.0;
  const cv::Vec3d axis = tt.axis_direction_in_cam / cv::norm(tt.axis_direction_in_cam);
  RigidTransform t;
  t.rotation = AxisAngleRotation(axis, -theta);
  t.translation_mm = tt.axis_point_in_cam_mm - t.rotation * tt.axis_point_in_cam_mm;
  return t;
}

cv::Vec3d TableUp(const TurntableParams& tt) {
  cv::Vec3d a = tt.axis_direction_in_cam / cv::norm(tt.axis_direction_in_cam);
  return a[1] <= 0 ? a : -a;
}

std::optional<cv::Vec3d> IntersectRayWithPlane(const cv::Vec2d& xy, const LaserPlane& plane) {
  const cv::Vec3d ray(xy[0], xy[1], 1.0);
  const double denom = plane.normal_in_cam.dot(ray);
  if (std::abs(denom) < 1e-9) return std::nullopt;
  const double t = -plane.c_mm / denom;
  if (!(t > 0.0)) return std::nullopt;
  return ray * t;
}

cv::Rect RoiImageBounds(const Rig& rig, int laser_index, const RoiOptions& roi, int margin_px) {
  const cv::Rect image(0, 0, rig.camera.image_width, rig.camera.image_height);
  if (!roi.enabled || !rig.turntable || laser_index < 0 ||
      laser_index >= static_cast<int>(rig.laser_planes.size())) {
    return image;
  }
  const TurntableParams& tt = *rig.turntable;
  const LaserPlane& plane = rig.laser_planes[laser_index];
  const double norm_n = cv::norm(plane.normal_in_cam);
  if (!(norm_n > 0)) return image;
  const cv::Vec3d n = plane.normal_in_cam / norm_n;
  const double c = plane.c_mm / norm_n;
  const cv::Vec3d up = TableUp(tt);
  const cv::Vec3d& axis_point = tt.axis_point_in_cam_mm;
  if (std::abs(n.dot(up)) > 0.999) return image;  // plane parallel to the table
  // Plane coordinates X = O + s w1 + t w2: w1 = up within the plane, w2 horizontal, O the
  // point of the plane nearest the axis point. Height h = up.(O - P) + s up.w1 - table;
  // squared radius at fixed s is t^2 + 2 t D.w2 + |D|^2 - (up.D)^2 with D = O - P + s w1.
  cv::Vec3d w1 = up - n * n.dot(up);
  w1 /= cv::norm(w1);
  const cv::Vec3d w2 = n.cross(w1);
  const cv::Vec3d origin = axis_point - n * (n.dot(axis_point) + c);
  const double h0 = up.dot(origin - axis_point) - roi.table_height_mm;
  const double dh_ds = up.dot(w1);
  double s_lo = (roi.min_height_mm - h0) / dh_ds, s_hi = (roi.max_height_mm - h0) / dh_ds;
  {
    // Where the chord exists: disc(s) = b^2 - q(s) >= 0 (a quadratic in s unless the plane is
    // vertical, when it is constant); sampling between its roots includes the ellipse's tips.
    const cv::Vec3d d0 = origin - axis_point;
    const double b0 = d0.dot(w2), u0 = up.dot(d0), k = dh_ds;
    const double qa = -(1.0 - k * k), qb = -2.0 * (d0.dot(w1) - u0 * k);
    const double qc = b0 * b0 - d0.dot(d0) + u0 * u0 + roi.radius_mm * roi.radius_mm;
    if (qa < -1e-12) {
      const double disc = qb * qb - 4 * qa * qc;
      if (disc < 0) return {};
      const double r1 = (-qb + std::sqrt(disc)) / (2 * qa), r2 = (-qb - std::sqrt(disc)) / (2 * qa);
      s_lo = std::max(s_lo, std::min(r1, r2));
      s_hi = std::min(s_hi, std::max(r1, r2));
    } else if (qc < 0) {
      return {};
    }
    if (!(s_hi > s_lo)) return {};
  }
  std::vector<cv::Point3d> boundary;
  const auto chord = [&](double s, double* t_lo, double* t_hi) {
    const cv::Vec3d d = origin - axis_point + w1 * s;
    const double b = d.dot(w2);
    const double q = d.dot(d) - std::pow(up.dot(d), 2) - roi.radius_mm * roi.radius_mm;
    double disc = b * b - q;
    if (disc < -1e-6 * (1.0 + roi.radius_mm * roi.radius_mm)) return false;
    disc = std::max(disc, 0.0);
    *t_lo = -b - std::sqrt(disc);
    *t_hi = -b + std::sqrt(disc);
    return true;
  };
  const auto add = [&](double s, double t) {
    const cv::Vec3d x = origin + w1 * s + w2 * t;
    boundary.emplace_back(x[0], x[1], x[2]);
  };
  constexpr int kSteps = 96, kChordSteps = 24;
  for (int i = 0; i <= kSteps; ++i) {
    const double s = s_lo + (s_hi - s_lo) * i / kSteps;
    double t_lo, t_hi;
    if (!chord(s, &t_lo, &t_hi)) continue;
    add(s, t_lo);
    add(s, t_hi);
    if (i == 0 || i == kSteps) {
      for (int j = 1; j < kChordSteps; ++j) add(s, t_lo + (t_hi - t_lo) * j / kChordSteps);
    }
  }
  if (boundary.empty()) return {};
  for (const auto& x : boundary) {
    if (!(x.z > 1.0)) return image;  // reaches behind (or into) the camera
  }
  const std::vector<cv::Point2d> pixels = ProjectToPixels(boundary, rig.camera);
  // The lens model must be invertible there (no fold): pixels inside the (enlarged) image
  // must undistort back to their rays.
  std::vector<cv::Point2d> check_px;
  std::vector<cv::Point2d> check_xy;
  const cv::Rect2d near_image(-0.5 * image.width, -0.5 * image.height, 2.0 * image.width, 2.0 * image.height);
  for (size_t i = 0; i < pixels.size(); ++i) {
    if (near_image.contains(pixels[i])) {
      check_px.push_back(pixels[i]);
      check_xy.emplace_back(boundary[i].x / boundary[i].z, boundary[i].y / boundary[i].z);
    }
  }
  const std::vector<cv::Point2d> back = UndistortToNormalized(check_px, rig.camera);
  for (size_t i = 0; i < back.size(); ++i) {
    if (cv::norm(back[i] - check_xy[i]) > 1e-4) return image;
  }
  double u_min = 1e300, u_max = -1e300, v_min = 1e300, v_max = -1e300;
  for (const auto& p : pixels) {
    u_min = std::min(u_min, p.x);
    u_max = std::max(u_max, p.x);
    v_min = std::min(v_min, p.y);
    v_max = std::max(v_max, p.y);
  }
  // Clamp before converting (far points project far outside).
  const auto clamp_to = [](double x, double lo, double hi) { return std::clamp(x, lo, hi); };
  const int u0 = static_cast<int>(std::floor(clamp_to(u_min - margin_px, 0, image.width)));
  const int u1 = static_cast<int>(std::ceil(clamp_to(u_max + margin_px + 1, 0, image.width)));
  const int v0 = static_cast<int>(std::floor(clamp_to(v_min - margin_px, 0, image.height)));
  const int v1 = static_cast<int>(std::ceil(clamp_to(v_max + margin_px + 1, 0, image.height)));
  if (u1 <= u0 || v1 <= v0) return {};
  return cv::Rect(u0, v0, u1 - u0, v1 - v0);
}

std::vector<ScanPoint> TriangulateCentres(const std::vector<RowCentre>& centres,
                                          const cv::Mat& color_bgr, const Rig& rig,
                                          int laser_index, double frame_index,
                                          const FrameOptions& options,
                                          std::vector<cv::Vec3d>* points_in_cam_mm) {
  if (!rig.turntable) ThrowBadInput("rig has no turntable section (axis and step)");
  if (laser_index < 0 || laser_index >= static_cast<int>(rig.laser_planes.size())) {
    ThrowUsage("--laser " + std::to_string(laser_index) + " is out of range: the rig has " +
               std::to_string(rig.laser_planes.size()) + " laser plane(s)");
  }
  const LaserPlane& plane = rig.laser_planes[laser_index];
  const TurntableParams& tt = *rig.turntable;
  std::vector<cv::Point2d> pixels;
  pixels.reserve(centres.size());
  for (const RowCentre& c : centres) pixels.emplace_back(c.u, c.v);
  std::vector<cv::Point2d> normalized;
  if (options.undistort) {
    normalized = UndistortToNormalized(pixels, rig.camera);
  } else {
    normalized.resize(pixels.size());
    for (size_t i = 0; i < pixels.size(); ++i) {
      normalized[i] = {(pixels[i].x - rig.camera.cx()) / rig.camera.fx(),
                       (pixels[i].y - rig.camera.cy()) / rig.camera.fy()};
    }
  }
  const RigidTransform object_from_cam = ObjectFromCamAtFrame(tt, frame_index);
  const cv::Vec3d camera_in_object = object_from_cam.Apply(cv::Vec3d(0, 0, 0));
  const cv::Vec3d up = TableUp(tt);
  const cv::Vec3d axis = tt.axis_direction_in_cam / cv::norm(tt.axis_direction_in_cam);
  const bool has_color = !color_bgr.empty() && color_bgr.type() == CV_8UC3;
  std::vector<ScanPoint> out;
  out.reserve(centres.size());
  for (size_t i = 0; i < centres.size(); ++i) {
    const auto x_cam = IntersectRayWithPlane({normalized[i].x, normalized[i].y}, plane);
    if (!x_cam) continue;
    if (points_in_cam_mm != nullptr) points_in_cam_mm->push_back(*x_cam);
    if (options.roi.enabled) {
      // The ROI is fixed to the table, so it is tested in the camera frame of this frame.
      const cv::Vec3d rel = *x_cam - tt.axis_point_in_cam_mm;
      const double h = up.dot(rel) - options.roi.table_height_mm;
      const cv::Vec3d radial = rel - axis * axis.dot(rel);
      if (!(h > options.roi.min_height_mm && h < options.roi.max_height_mm &&
            cv::norm(radial) < options.roi.radius_mm)) {
        continue;
      }
    }
    ScanPoint p;
    p.point_in_object_mm = cv::Vec3f(object_from_cam.Apply(*x_cam));
    p.camera_in_object_mm = cv::Vec3f(camera_in_object);
    p.pixel = cv::Vec2f(centres[i].u, static_cast<float>(centres[i].v));
    p.frame = static_cast<int>(std::lround(frame_index));
    p.position = frame_index;
    p.laser = laser_index;
    if (has_color) {
      const int u = std::clamp(static_cast<int>(std::lround(centres[i].u)), 0, color_bgr.cols - 1);
      const int v = std::clamp(centres[i].v, 0, color_bgr.rows - 1);
      const cv::Vec3b bgr = color_bgr.at<cv::Vec3b>(v, u);
      p.color_rgb = cv::Vec3b(bgr[2], bgr[1], bgr[0]);
    }
    out.push_back(p);
  }
  return out;
}

std::vector<ScanPoint> ProcessFrame(const cv::Mat& laser_bgr, const cv::Mat& color_bgr,
                                    const Rig& rig, int laser_index, double frame_index,
                                    const FrameOptions& options,
                                    std::vector<cv::Vec3d>* points_in_cam_mm) {
  options.Check();
  if (!color_bgr.empty() && color_bgr.size() != laser_bgr.size()) {
    ThrowBadInput("the laser-off colour frame differs in size from its laser frame");
  }
  RowLineOptions line = options.line;
  if (options.roi.enabled && options.roi.crop_image && rig.turntable &&
      laser_bgr.cols == rig.camera.image_width && laser_bgr.rows == rig.camera.image_height) {
    // Pad by the reach of the smoothing and the centre-of-mass window, so that lines at the
    // ROI's border are measured as without the crop.
    const int margin = line.window_half_px + line.smooth_kernel_px / 2 + 2;
    const cv::Rect bounds = RoiImageBounds(rig, laser_index, options.roi, margin);
    if (bounds.empty()) return {};
    const int u_end = line.u_end <= 0 ? laser_bgr.cols : line.u_end;
    const int v_end = line.v_end <= 0 ? laser_bgr.rows : line.v_end;
    line.u_begin = std::max(line.u_begin, bounds.x);
    line.v_begin = std::max(line.v_begin, bounds.y);
    line.u_end = std::min(u_end, bounds.x + bounds.width);
    line.v_end = std::min(v_end, bounds.y + bounds.height);
    if (line.u_end <= line.u_begin || line.v_end <= line.v_begin) return {};
  }
  return TriangulateCentres(ExtractRowCentres(laser_bgr, line), color_bgr, rig, laser_index,
                            frame_index, options, points_in_cam_mm);
}

}  // namespace lasersnap::turntable
