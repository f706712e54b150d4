// Beyond the paper: the texture photo moved onto the laser photo (TextureAlignmentOptions).
#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/core/reconstruction.h"

namespace lasersnap {

void TextureAlignmentOptions::Check() const {
  if (!(min_response >= 0 && min_response <= 1) || !(min_shift_px >= 0) ||
      !(max_shift_fraction > 0 && max_shift_fraction <= 0.5)) {
    ThrowUsage("texture alignment: response in [0, 1], minimum shift >= 0, maximum shift in (0, 0.5] of the width");
  }
}

bool TextureAlignment::LeftAsUncertain(const TextureAlignmentOptions& options) const {
  return measured && !applied && std::hypot(shift_px.x, shift_px.y) >= options.min_shift_px;
}

namespace {

constexpr int kWidthPx = 320;  // the widest image the shift is estimated on
constexpr double kFineSigmaPx = 1.0;  // the band-pass's fine end (pixels at kWidthPx); coarse: 4
constexpr int kLineOpeningPx = 7;  // at 640 px
constexpr double kLogOffset = 4.0;  // grey levels: the velvet's noise stays noise in the logarithm
constexpr int kHalvesRowStep = 2;  // the halves' shifts measure the estimate's spread: every 2nd row will do
constexpr double kMaxTurnRad = 3.0 * M_PI / 180;  // more is not a shake
// Halves' disagreement from which a turn is fitted (pixels at kWidthPx: 0.5 px of a 640-px
// photo). Without a turn it is 0.04-0.25 before black velvet (so the turn is seldom tried
// there) and up to 0.8 before lit walls (tried, and on the sweep never kept).
constexpr double kTryTurnPx = 0.25;
constexpr double kTurnExplains = 0.4;  // share of the halves' disagreement a kept turn takes away
// Gauss-Newton steps at most: the shift converges in 3-6; the turn, whose derivative from a's
// gradient alone is rougher, by about a third per step (40 took a pot's 1-degree turn from
// 0.938 to 0.989 degrees, where 10 stopped).
constexpr int kShiftIterations = 10, kTurnIterations = 40;
constexpr double kRefineStopPx = 0.005;  // at kWidthPx
// A shift is applied when it is at least this many times the halves' disagreement. Measured at
// 640 px (3 presets, 4 seeds, backdrops of albedo 0.015-0.6, shifts 0 and (1.4, -0.6)): with 2,
// no photo pair taken without a shift was moved, and the shifted pairs that were came out
// within 0.2 px; 1.5 moved some by 0.28 px off.
constexpr double kSignificance = 2.0;

// The image the shift is measured on: the brighter of the two channels the laser hardly lights
// (its leak into them is a few per cent) at 640 px, the leaked lines opened away, area averaged
// to kWidthPx, in the logarithm, band-passed: smoothed by kFineSigmaPx (sensor noise and JPEG
// blocks are no structure to align on) less its blur at 4 px, which leaves the edges.
// - The laser photo shows the scene under the ambient light, the texture photo under the flash
//   lighting it from above: on the plain images that shading decided the correlation (the
//   ball's peaked at half its true shift), and in the linear band-pass it still pulled the
//   estimate 0.15-0.3 px upwards. In the logarithm the shading is a sum, smooth, and the
//   band-pass takes it out: 0.01-0.1 px.
// - Without the opening the leaked lines before a lit wall took the estimate up to 3 px off.
cv::Mat AlignmentImage(const cv::Mat& bgr, int laser_channel) {
  // A photo more than twice as wide is read at every step-th pixel of every step-th row: the
  // shift of the whole needs no more, and a 1600-px photo's pass cost more than the rest.
  const int step = std::max(1, bgr.cols / (2 * kWidthPx));
  const int c1 = (laser_channel + 1) % 3, c2 = (laser_channel + 2) % 3;
  cv::Mat small(bgr.rows / step, bgr.cols / step, CV_8U);
  if (step == 1) {  // OpenCV's vectorised channel copies and maximum
    cv::Mat other;
    cv::extractChannel(bgr, small, c1);
    cv::extractChannel(bgr, other, c2);
    cv::max(small, other, small);
  } else {
    for (int r = 0; r < small.rows; ++r) {
      const uint8_t* in = bgr.ptr<uint8_t>(r * step);
      uint8_t* out = small.ptr<uint8_t>(r);
      for (int c = 0; c < small.cols; ++c) out[c] = std::max(in[3 * step * c + c1], in[3 * step * c + c2]);
    }
  }
  if (small.cols > 2 * kWidthPx) {
    cv::resize(small, small, cv::Size(2 * kWidthPx, std::max(1, small.rows * 2 * kWidthPx / small.cols)), 0, 0, cv::INTER_LINEAR);
  }
  // The laser's leaked lines, about 3 px wide and 8 apart at 640 px: a vertical opening as long
  // as most of the gap between two takes them out and keeps anything taller.
  const int opening = std::max(3, (kLineOpeningPx * small.cols / (2 * kWidthPx)) | 1);
  cv::morphologyEx(small, small, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(1, opening)));
  if (small.cols > kWidthPx) {
    cv::resize(small, small, cv::Size(kWidthPx, std::max(1, small.rows * kWidthPx / small.cols)), 0, 0, cv::INTER_AREA);
  }
  cv::Mat f, shading;
  small.convertTo(f, CV_32F, 1.0, kLogOffset);
  cv::log(f, f);
  cv::GaussianBlur(f, f, cv::Size(0, 0), kFineSigmaPx);
  // Two box filters (9 and 11 px: a Gaussian of 4.1 px, near enough) cost a sixth of it.
  cv::boxFilter(f, shading, -1, cv::Size(9, 9), cv::Point(-1, -1), true, cv::BORDER_REFLECT_101);
  cv::boxFilter(shading, shading, -1, cv::Size(11, 11), cv::Point(-1, -1), true, cv::BORDER_REFLECT_101);
  return f - shading;
}

// Phase correlation (Kuglin and Hines 1975): the cross-power spectrum of the windowed images,
// each frequency's magnitude set to one, transformed back, peaks where b shows what a shows,
// a shift d (b(x + d) = a(x)); sub-pixel by the centroid of the 5x5 values around the peak,
// their sum the response (cv::phaseCorrelate's definitions). The two forward transforms run on
// two cores: 0.31 ms at 160 x 120. cv::phaseCorrelate, given the same images and window, took as
// long and returned shifts 3-5 px off on these band-passed images, with negative responses.
cv::Point2d PhaseCorrelate(const cv::Mat& a, const cv::Mat& b, double* response) {
  cv::Mat window;
  cv::createHanningWindow(window, a.size(), CV_32F);
  cv::Mat spectrum[2];
  const cv::Mat* images[2] = {&a, &b};
  cv::parallel_for_(cv::Range(0, 2), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) cv::dft(images[i]->mul(window), spectrum[i], cv::DFT_COMPLEX_OUTPUT);
  });
  cv::Mat cross(a.size(), CV_32FC2);
  for (int r = 0; r < a.rows; ++r) {
    const cv::Vec2f* fa = spectrum[0].ptr<cv::Vec2f>(r);
    const cv::Vec2f* fb = spectrum[1].ptr<cv::Vec2f>(r);
    cv::Vec2f* out = cross.ptr<cv::Vec2f>(r);
    for (int c = 0; c < a.cols; ++c) {
      // conj(fa) * fb, normalised
      const float re = fa[c][0] * fb[c][0] + fa[c][1] * fb[c][1], im = fa[c][0] * fb[c][1] - fa[c][1] * fb[c][0];
      const float mag = std::sqrt(re * re + im * im);
      out[c] = mag > 1e-12f ? cv::Vec2f(re / mag, im / mag) : cv::Vec2f(0.f, 0.f);
    }
  }
  cv::Mat correlation;
  cv::idft(cross, correlation, cv::DFT_REAL_OUTPUT | cv::DFT_SCALE);
  cv::Point peak;
  cv::minMaxLoc(correlation, nullptr, nullptr, nullptr, &peak);
  double sum = 0.0, sx = 0.0, sy = 0.0;
  for (int dy = -2; dy <= 2; ++dy) {
    for (int dx = -2; dx <= 2; ++dx) {
      const int y = (peak.y + dy + a.rows) % a.rows, x = (peak.x + dx + a.cols) % a.cols;
      const double v = correlation.at<float>(y, x);
      sum += v;
      sx += v * (peak.x + dx);
      sy += v * (peak.y + dy);
    }
  }
  *response = sum;
  cv::Point2d shift = sum != 0.0 ? cv::Point2d(sx / sum, sy / sum) : cv::Point2d(peak);
  // The transform wraps: the upper half of each axis is a negative shift.
  if (shift.x > a.cols / 2.0) shift.x -= a.cols;
  if (shift.y > a.rows / 2.0) shift.y -= a.rows;
  return shift;
}

// Where a's pixel x is in b: R(angle) (x - centre) + centre + shift. Most shakes move the whole
// photo (a turn about a horizontal or vertical axis); a turn about the lens's axis turns it too.
struct Motion {
  cv::Point2d shift;
  double angle = 0.0;  // radians, y down: positive turns x towards y
};

// The sums of one Gauss-Newton step that depend on the motion: of a, b moved back (m(x) = b at
// x's place, bilinear) and the three derivatives of a along the motion's parameters (gx, gy and
// gx * -(y - cy) + gy * (x - cx) for the angle), over every row_step-th row of region, in one
// pass. Without a turn every pixel has the same four weights: exact sums of shifted rows,
// where cv::warpAffine rounds the fraction to 1/32 px (and the steps then hop between two such
// positions). region must keep the motion one pixel inside b (Covers).
struct MatchSums {
  double am = 0, mm = 0, jm[3] = {0, 0, 0};
};
constexpr int kLanes = 8;
MatchSums SumsAt(const cv::Mat& a, const cv::Mat& gx, const cv::Mat& gy, const cv::Mat& b, const cv::Rect& region,
                 int row_step, const Motion& motion, cv::Point2d centre) {
  MatchSums sums;
  if (motion.angle == 0.0) {
    const cv::Point2d shift = motion.shift;
    const int ix = static_cast<int>(std::floor(shift.x)), iy = static_cast<int>(std::floor(shift.y));
    const float fx = static_cast<float>(shift.x - ix), fy = static_cast<float>(shift.y - iy);
    const float w00 = (1 - fx) * (1 - fy), w10 = fx * (1 - fy), w01 = (1 - fx) * fy, w11 = fx * fy;
    for (int r = region.y; r < region.y + region.height; r += row_step) {
      const float* ar = a.ptr<float>(r) + region.x;
      const float* xr = gx.ptr<float>(r) + region.x;
      const float* yr = gy.ptr<float>(r) + region.x;
      const float* b0 = b.ptr<float>(r + iy) + region.x + ix;
      const float* b1 = b.ptr<float>(r + iy + 1) + region.x + ix;
      // A row's sums in kLanes partial sums each (float is exact enough over a row), which the
      // compiler turns into vector instructions; one running sum would keep it to one lane.
      float am[kLanes] = {}, mm[kLanes] = {}, gxm[kLanes] = {}, gym[kLanes] = {}, gymk[kLanes] = {};
      int c = 0;
      for (; c + kLanes <= region.width; c += kLanes) {
        for (int l = 0; l < kLanes; ++l) {
          const int k = c + l;
          const float m = w00 * b0[k] + w10 * b0[k + 1] + w01 * b1[k] + w11 * b1[k + 1];
          am[l] += ar[k] * m, mm[l] += m * m, gxm[l] += xr[k] * m, gym[l] += yr[k] * m;
          gymk[l] += yr[k] * m * static_cast<float>(k);  // the angle's gy (x - cx), x = region.x + k
        }
      }
      for (; c < region.width; ++c) {
        const float m = w00 * b0[c] + w10 * b0[c + 1] + w01 * b1[c] + w11 * b1[c + 1];
        am[0] += ar[c] * m, mm[0] += m * m, gxm[0] += xr[c] * m, gym[0] += yr[c] * m;
        gymk[0] += yr[c] * m * static_cast<float>(c);
      }
      const double dy = r - centre.y, dx0 = region.x - centre.x;
      for (int l = 0; l < kLanes; ++l) {
        sums.am += am[l], sums.mm += mm[l], sums.jm[0] += gxm[l], sums.jm[1] += gym[l];
        sums.jm[2] += -dy * gxm[l] + dx0 * gym[l] + gymk[l];
      }
    }
    return sums;
  }
  const float cs = static_cast<float>(std::cos(motion.angle)), sn = static_cast<float>(std::sin(motion.angle));
  for (int r = region.y; r < region.y + region.height; r += row_step) {
    const float* ar = a.ptr<float>(r) + region.x;
    const float* xr = gx.ptr<float>(r) + region.x;
    const float* yr = gy.ptr<float>(r) + region.x;
    const float dy = static_cast<float>(r - centre.y), dx0 = static_cast<float>(region.x - centre.x);
    // The place of the row's first pixel in b, and its step along the row.
    const float px0 = cs * dx0 - sn * dy + static_cast<float>(centre.x + motion.shift.x);
    const float py0 = sn * dx0 + cs * dy + static_cast<float>(centre.y + motion.shift.y);
    float am = 0, mm = 0, gxm = 0, gym = 0, gtm = 0;
    for (int c = 0; c < region.width; ++c) {
      const float px = px0 + static_cast<float>(c) * cs, py = py0 + static_cast<float>(c) * sn;
      const int ix = static_cast<int>(px), iy = static_cast<int>(py);  // >= 0 (Covers): truncation is floor
      const float fx = px - static_cast<float>(ix), fy = py - static_cast<float>(iy);
      const float* b0 = b.ptr<float>(iy) + ix;
      const float* b1 = b.ptr<float>(iy + 1) + ix;
      const float m = (1 - fy) * ((1 - fx) * b0[0] + fx * b0[1]) + fy * ((1 - fx) * b1[0] + fx * b1[1]);
      am += ar[c] * m, mm += m * m, gxm += xr[c] * m, gym += yr[c] * m;
      gtm += (-dy * xr[c] + (dx0 + static_cast<float>(c)) * yr[c]) * m;
    }
    sums.am += am, sums.mm += mm, sums.jm[0] += gxm, sums.jm[1] += gym, sums.jm[2] += gtm;
  }
  return sums;
}

// The rows and columns both images cover at a shift, a margin kept for the interpolation.
cv::Rect Overlap(cv::Size size, cv::Point2d shift) {
  const int mx = static_cast<int>(std::ceil(std::abs(shift.x))) + 3, my = static_cast<int>(std::ceil(std::abs(shift.y))) + 3;
  if (2 * mx >= size.width || 2 * my >= size.height) return {};
  return {mx, my, size.width - 2 * mx, size.height - 2 * my};
}

// The gradient of a by central differences (a is smoothed already), zero on its border.
void CentralDifferences(const cv::Mat& a, cv::Mat& gx, cv::Mat& gy) {
  gx = cv::Mat::zeros(a.size(), CV_32F);
  gy = cv::Mat::zeros(a.size(), CV_32F);
  for (int r = 1; r + 1 < a.rows; ++r) {
    const float* up = a.ptr<float>(r - 1);
    const float* mid = a.ptr<float>(r);
    const float* down = a.ptr<float>(r + 1);
    float* x = gx.ptr<float>(r);
    float* y = gy.ptr<float>(r);
    for (int c = 1; c + 1 < a.cols; ++c) {
      x[c] = 0.5f * (mid[c + 1] - mid[c - 1]);
      y[c] = 0.5f * (down[c] - up[c]);
    }
  }
}

// Whether SumsAt(..., region, motion) reads only pixels of b: the region's corners moved.
bool Covers(cv::Size size, const cv::Rect& region, const Motion& motion, cv::Point2d centre) {
  const double cs = std::cos(motion.angle), sn = std::sin(motion.angle);
  for (const cv::Point2d corner : {cv::Point2d(region.x, region.y), cv::Point2d(region.x + region.width - 1, region.y),
                                   cv::Point2d(region.x, region.y + region.height - 1),
                                   cv::Point2d(region.x + region.width - 1, region.y + region.height - 1)}) {
    const cv::Point2d d = corner - centre;
    const double px = cs * d.x - sn * d.y + centre.x + motion.shift.x, py = sn * d.x + cs * d.y + centre.y + motion.shift.y;
    if (!(px >= 0 && py >= 0 && px < size.width - 2 && py < size.height - 2)) return false;
  }
  return true;
}

// The phase correlation's centroid pulls a fractional shift towards the whole pixel (by up to a
// fifth of a pixel here, 0.4 px at 640). Lucas and Kanade's (1981) Gauss-Newton steps on the
// band-passed images finish it: the step d solves H d = sum J (a - g m) over region, J the
// derivatives of a along the motion's parameters (the shift's two, and the angle's when
// with_angle), H the sum of J J^T, g the gain that best matches b to a (the flash lights the
// scene brighter than the ambient light does). False when the region has no gradient in some
// direction or the motion leaves it no margin.
bool RefineMotion(const cv::Mat& a, const cv::Mat& b, const cv::Mat& gx, const cv::Mat& gy, const cv::Rect& region,
                  int row_step, bool with_angle, cv::Point2d centre, Motion& motion) {
  // H and sum J a: they do not depend on the motion.
  cv::Matx33d h = cv::Matx33d::zeros();
  cv::Vec3d ja(0, 0, 0);
  for (int r = region.y; r < region.y + region.height; r += row_step) {
    const float* ar = a.ptr<float>(r) + region.x;
    const float* xr = gx.ptr<float>(r) + region.x;
    const float* yr = gy.ptr<float>(r) + region.x;
    const double dy = r - centre.y, dx0 = region.x - centre.x;
    double sxx = 0, sxy = 0, syy = 0, sxa = 0, sya = 0, stx = 0, sty = 0, stt = 0, sta = 0;
    for (int c = 0; c < region.width; ++c) {
      const double x = xr[c], y = yr[c], t = -dy * x + (dx0 + c) * y;
      sxx += x * x, sxy += x * y, syy += y * y, sxa += x * ar[c], sya += y * ar[c];
      stx += t * x, sty += t * y, stt += t * t, sta += t * ar[c];
    }
    h(0, 0) += sxx, h(0, 1) += sxy, h(1, 1) += syy, h(0, 2) += stx, h(1, 2) += sty, h(2, 2) += stt;
    ja[0] += sxa, ja[1] += sya, ja[2] += sta;
  }
  h(1, 0) = h(0, 1), h(2, 0) = h(0, 2), h(2, 1) = h(1, 2);
  const double det2 = h(0, 0) * h(1, 1) - h(0, 1) * h(0, 1);
  if (!(det2 > 1e-9 * (h(0, 0) + h(1, 1)) * (h(0, 0) + h(1, 1)))) return false;
  cv::Matx33d h_inv;
  if (with_angle && !(cv::invert(h, h_inv, cv::DECOMP_CHOLESKY) > 0)) return false;
  const double half_diagonal = std::hypot(region.width, region.height) / 2;
  for (int it = 0, n = with_angle ? kTurnIterations : kShiftIterations; it < n; ++it) {
    if (!Covers(a.size(), region, motion, centre)) return false;
    const MatchSums m = SumsAt(a, gx, gy, b, region, row_step, motion, centre);
    if (!(m.mm > 0)) return false;
    const double gain = m.am / m.mm;
    const cv::Vec3d e(ja[0] - gain * m.jm[0], ja[1] - gain * m.jm[1], ja[2] - gain * m.jm[2]);  // sum J (a - g m)
    const cv::Vec3d step = with_angle ? cv::Vec3d(h_inv * e)
                                      : cv::Vec3d((h(1, 1) * e[0] - h(0, 1) * e[1]) / det2,
                                                  (h(0, 0) * e[1] - h(0, 1) * e[0]) / det2, 0.0);
    // b at the moved place ~ a: the step adds to the motion.
    motion.shift += cv::Point2d(step[0], step[1]);
    motion.angle += step[2];
    if (std::hypot(step[0], step[1]) + std::abs(step[2]) * half_diagonal < kRefineStopPx) break;
  }
  return Covers(a.size(), region, motion, centre);
}

// The halves' disagreement with a motion: each half's own shift, the turn kept, against the
// motion's (at kWidthPx); negative when a half cannot be measured.
double HalvesDisagreement(const cv::Mat& a, const cv::Mat& b, const cv::Mat& gx, const cv::Mat& gy, const cv::Rect& inner,
                          cv::Point2d centre, const Motion& motion) {
  const int w = inner.width / 2, h = inner.height / 2;
  const cv::Rect halves[4] = {{inner.x, inner.y, w, inner.height}, {inner.x + w, inner.y, inner.width - w, inner.height},
                              {inner.x, inner.y, inner.width, h}, {inner.x, inner.y + h, inner.width, inner.height - h}};
  double disagreement = 0.0;
  for (const cv::Rect& half : halves) {
    Motion m = motion;
    if (!RefineMotion(a, b, gx, gy, half, kHalvesRowStep, false, centre, m)) return -1.0;
    disagreement = std::max(disagreement, std::hypot(m.shift.x - motion.shift.x, m.shift.y - motion.shift.y));
  }
  return disagreement;
}

}  // namespace

TextureAlignment EstimateTextureShift(const cv::Mat& laser_bgr, const cv::Mat& texture_bgr, int laser_channel,
                                      const TextureAlignmentOptions& options) {
  options.Check();
  TextureAlignment result;
  if (!options.enabled || laser_bgr.empty() || texture_bgr.size() != laser_bgr.size() || laser_bgr.type() != CV_8UC3 ||
      texture_bgr.type() != CV_8UC3 || laser_channel < 0 || laser_channel > 2 || laser_bgr.cols < 32 || laser_bgr.rows < 32) {
    return result;
  }
  // At most kWidthPx wide: the shift of a whole photo needs no more pixels. The two images on
  // two cores.
  cv::Mat images[2];
  const cv::Mat* photos[2] = {&laser_bgr, &texture_bgr};
  cv::parallel_for_(cv::Range(0, 2), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) images[i] = AlignmentImage(*photos[i], laser_channel);
  });
  const cv::Mat& a = images[0];
  const cv::Mat& b = images[1];
  // The whole pixels by phase correlation at half that width: it need only land within the
  // refinement's reach, and costs a quarter.
  cv::Mat a_half, b_half;
  cv::resize(a, a_half, cv::Size(a.cols / 2, a.rows / 2), 0, 0, cv::INTER_AREA);
  cv::resize(b, b_half, cv::Size(b.cols / 2, b.rows / 2), 0, 0, cv::INTER_AREA);
  cv::Point2d shift = 2.0 * PhaseCorrelate(a_half, b_half, &result.response);
  const cv::Rect inner = Overlap(a.size(), shift);
  if (!(result.response >= options.min_response) || inner.empty()) return TextureAlignment{};
  cv::Mat gx, gy;
  CentralDifferences(a, gx, gy);
  const cv::Point2d centre((a.cols - 1) / 2.0, (a.rows - 1) / 2.0);
  Motion motion{shift, 0.0};
  if (!RefineMotion(a, b, gx, gy, inner, 1, false, centre, motion)) return TextureAlignment{};
  // Where the photos show different things (a lit wall beside an object of its shade under the
  // ambient light, laser light left in the gaps, the flash's shading) the shift fits those in
  // part, and the halves of the photos disagree on it: the estimate is only as good as that.
  double disagreement = HalvesDisagreement(a, b, gx, gy, inner, centre, motion);
  if (disagreement < 0) return TextureAlignment{};
  const double scale = static_cast<double>(laser_bgr.cols) / a.cols;
  // A turn about the lens's axis shows as halves that disagree (each half's shift is the
  // turn's at the half's structure). The turn is fitted too, and kept only where it moves the
  // photo's corners by min_shift_px and by kSignificance times the disagreement that remains,
  // and takes kTurnExplains of the disagreement away: a free turn also fits some of what the
  // photos do not share (before a grey wall it took a pot's shift 2.6 px off, and it turned two
  // real photos of one scene by 0.026 degrees, 0.5 px at their corners, where the halves still
  // disagreed by 0.27 px).
  if (options.turn && disagreement >= kTryTurnPx) {
    Motion turned = motion;
    if (RefineMotion(a, b, gx, gy, inner, 1, true, centre, turned) && std::abs(turned.angle) <= kMaxTurnRad) {
      const double turned_disagreement = HalvesDisagreement(a, b, gx, gy, inner, centre, turned);
      const double corner_move_px = std::abs(turned.angle) * std::hypot(laser_bgr.cols, laser_bgr.rows) / 2;
      if (turned_disagreement >= 0 &&
          corner_move_px >= std::max(options.min_shift_px, kSignificance * turned_disagreement * scale) &&
          turned_disagreement <= (1 - kTurnExplains) * disagreement) {
        motion = turned;
        disagreement = turned_disagreement;
      }
    }
  }
  // To photo pixels: the centres correspond, and one scale serves both axes (the small image
  // keeps the photo's aspect to a row).
  const cv::Point2d shift_px = motion.shift * scale;
  // The largest distance a pixel of the photo moves.
  const double reach = std::hypot(shift_px.x, shift_px.y) +
                       std::abs(motion.angle) * std::hypot(laser_bgr.cols, laser_bgr.rows) / 2;
  if (!std::isfinite(reach) || reach > options.max_shift_fraction * laser_bgr.cols) return TextureAlignment{};
  result.shift_px = shift_px;
  result.turn_deg = motion.angle * 180.0 / M_PI;
  result.disagreement_px = disagreement * scale;
  result.measured = true;
  result.applied = reach >= std::max(options.min_shift_px, kSignificance * result.disagreement_px);
  return result;
}

cv::Mat AlignedTexture(const cv::Mat& texture_bgr, const TextureAlignment& alignment) {
  if (!alignment.applied || texture_bgr.empty()) return texture_bgr;
  // The texture photo's place of the laser photo's pixel x: R (x - c) + c + shift.
  const double angle = alignment.turn_deg * M_PI / 180.0, cs = std::cos(angle), sn = std::sin(angle);
  const double cx = (texture_bgr.cols - 1) / 2.0, cy = (texture_bgr.rows - 1) / 2.0;
  const cv::Mat m = (cv::Mat_<double>(2, 3) << cs, -sn, cx - cs * cx + sn * cy + alignment.shift_px.x,  //
                     sn, cs, cy - sn * cx - cs * cy + alignment.shift_px.y);
  cv::Mat aligned;
  cv::warpAffine(texture_bgr, aligned, m, texture_bgr.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                 cv::BORDER_REPLICATE);
  return aligned;
}

}  // namespace lasersnap
