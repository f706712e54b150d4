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

namespace {

constexpr int kWidthPx = 320;  // the widest image the shift is estimated on
constexpr double kFineSigmaPx = 1.0;  // the band-pass's fine end (pixels at kWidthPx); coarse: 4
constexpr int kLineOpeningPx = 7;  // at 640 px
constexpr double kLogOffset = 4.0;  // grey levels: the velvet's noise stays noise in the logarithm
constexpr int kHalvesRowStep = 2;  // the halves' shifts measure the estimate's spread: every 2nd row will do
constexpr int kRefineIterations = 10;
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
// two cores: cv::phaseCorrelate took 2.1 ms at 320 x 240 on one.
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

// The sums of one Gauss-Newton step that depend on the shift: of a, b moved by -shift
// (m(x) = b(x + shift), bilinear) and a's gradient (gx, gy), over every row_step-th row of
// region, in one pass. One shift for every pixel means one set of four weights, exact, where
// cv::warpAffine rounds the fraction to 1/32 px (and the steps then hop between two such
// positions). region must keep floor(shift) and one more pixel inside b (Covers).
struct MatchSums {
  double am = 0, mm = 0, gxm = 0, gym = 0;
};
constexpr int kLanes = 8;
MatchSums SumsAt(const cv::Mat& a, const cv::Mat& gx, const cv::Mat& gy, const cv::Mat& b, const cv::Rect& region,
                 int row_step, cv::Point2d shift) {
  const int ix = static_cast<int>(std::floor(shift.x)), iy = static_cast<int>(std::floor(shift.y));
  const float fx = static_cast<float>(shift.x - ix), fy = static_cast<float>(shift.y - iy);
  const float w00 = (1 - fx) * (1 - fy), w10 = fx * (1 - fy), w01 = (1 - fx) * fy, w11 = fx * fy;
  MatchSums sums;
  for (int r = region.y; r < region.y + region.height; r += row_step) {
    const float* ar = a.ptr<float>(r) + region.x;
    const float* xr = gx.ptr<float>(r) + region.x;
    const float* yr = gy.ptr<float>(r) + region.x;
    const float* b0 = b.ptr<float>(r + iy) + region.x + ix;
    const float* b1 = b.ptr<float>(r + iy + 1) + region.x + ix;
    // A row's sums in kLanes partial sums each (float is exact enough over a row), which the
    // compiler turns into vector instructions; one running sum would keep it to one lane.
    float am[kLanes] = {}, mm[kLanes] = {}, gxm[kLanes] = {}, gym[kLanes] = {};
    int c = 0;
    for (; c + kLanes <= region.width; c += kLanes) {
      for (int l = 0; l < kLanes; ++l) {
        const int k = c + l;
        const float m = w00 * b0[k] + w10 * b0[k + 1] + w01 * b1[k] + w11 * b1[k + 1];
        am[l] += ar[k] * m, mm[l] += m * m, gxm[l] += xr[k] * m, gym[l] += yr[k] * m;
      }
    }
    for (; c < region.width; ++c) {
      const float m = w00 * b0[c] + w10 * b0[c + 1] + w01 * b1[c] + w11 * b1[c + 1];
      am[0] += ar[c] * m, mm[0] += m * m, gxm[0] += xr[c] * m, gym[0] += yr[c] * m;
    }
    for (int l = 0; l < kLanes; ++l) sums.am += am[l], sums.mm += mm[l], sums.gxm += gxm[l], sums.gym += gym[l];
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

// Whether SumsAt(..., region, shift) reads only pixels of b.
bool Covers(cv::Size size, const cv::Rect& region, cv::Point2d shift) {
  const int ix = static_cast<int>(std::floor(shift.x)), iy = static_cast<int>(std::floor(shift.y));
  return region.x + ix >= 0 && region.y + iy >= 0 && region.x + region.width + ix + 1 <= size.width &&
         region.y + region.height + iy + 1 <= size.height;
}

// The phase correlation's centroid pulls a fractional shift towards the whole pixel (by up to a
// fifth of a pixel here, 0.4 px at 640). Lucas and Kanade's (1981) Gauss-Newton steps on the
// band-passed images finish it: the step d solves H d = sum grad a (a - g b(x + shift)) over
// region, H the sum of grad a grad a^T there, g the gain that best matches b to a (the flash
// lights the scene brighter than the ambient light does). False when the region has no
// gradient in some direction or the shift leaves it no margin.
bool RefineShift(const cv::Mat& a, const cv::Mat& b, const cv::Mat& gx, const cv::Mat& gy, const cv::Rect& region,
                 int row_step, cv::Point2d& shift) {
  // H and sum grad a * a: they do not depend on the shift.
  double hxx = 0, hxy = 0, hyy = 0, gxa = 0, gya = 0;
  for (int r = region.y; r < region.y + region.height; r += row_step) {
    const float* ar = a.ptr<float>(r) + region.x;
    const float* xr = gx.ptr<float>(r) + region.x;
    const float* yr = gy.ptr<float>(r) + region.x;
    float sxx = 0, sxy = 0, syy = 0, sxa = 0, sya = 0;
    for (int c = 0; c < region.width; ++c) {
      sxx += xr[c] * xr[c], sxy += xr[c] * yr[c], syy += yr[c] * yr[c];
      sxa += xr[c] * ar[c], sya += yr[c] * ar[c];
    }
    hxx += sxx, hxy += sxy, hyy += syy, gxa += sxa, gya += sya;
  }
  const double det = hxx * hyy - hxy * hxy;
  if (!(det > 1e-9 * (hxx + hyy) * (hxx + hyy))) return false;
  for (int it = 0; it < kRefineIterations; ++it) {
    if (!Covers(a.size(), region, shift)) return false;
    const MatchSums m = SumsAt(a, gx, gy, b, region, row_step, shift);
    if (!(m.mm > 0)) return false;
    const double gain = m.am / m.mm;
    // sum grad a (a - gain m)
    const double ex = gxa - gain * m.gxm, ey = gya - gain * m.gym;
    const cv::Point2d step((hyy * ex - hxy * ey) / det, (hxx * ey - hxy * ex) / det);
    shift += step;  // b(x + shift + step) ~ a(x)
    if (std::hypot(step.x, step.y) < kRefineStopPx) break;
  }
  return Covers(a.size(), region, shift);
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
  if (!RefineShift(a, b, gx, gy, inner, 1, shift)) return TextureAlignment{};
  // Where the photos show different things (a lit wall beside an object of its shade under the
  // ambient light, laser light left in the gaps, the flash's shading) the shift fits those in
  // part, and the halves of the photos disagree on it: the estimate is only as good as that.
  const int w = inner.width / 2, h = inner.height / 2;
  const cv::Rect halves[4] = {{inner.x, inner.y, w, inner.height}, {inner.x + w, inner.y, inner.width - w, inner.height},
                              {inner.x, inner.y, inner.width, h}, {inner.x, inner.y + h, inner.width, inner.height - h}};
  double disagreement = 0.0;
  for (const cv::Rect& half : halves) {
    cv::Point2d s = shift;
    if (!RefineShift(a, b, gx, gy, half, kHalvesRowStep, s)) return TextureAlignment{};
    disagreement = std::max(disagreement, std::hypot(s.x - shift.x, s.y - shift.y));
  }
  const double sx = static_cast<double>(laser_bgr.cols) / a.cols, sy = static_cast<double>(laser_bgr.rows) / a.rows;
  const cv::Point2d shift_px(shift.x * sx, shift.y * sy);
  const double length = std::hypot(shift_px.x, shift_px.y);
  if (!std::isfinite(length) || length > options.max_shift_fraction * laser_bgr.cols) return TextureAlignment{};
  result.shift_px = shift_px;
  result.disagreement_px = disagreement * std::max(sx, sy);
  result.measured = true;
  result.applied = length >= std::max(options.min_shift_px, kSignificance * result.disagreement_px);
  return result;
}

cv::Mat AlignedTexture(const cv::Mat& texture_bgr, const TextureAlignment& alignment) {
  if (!alignment.applied || texture_bgr.empty()) return texture_bgr;
  const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, alignment.shift_px.x, 0, 1, alignment.shift_px.y);
  cv::Mat aligned;
  // The texture photo's pixel (u, v) + shift is the laser photo's (u, v): sampled there.
  cv::warpAffine(texture_bgr, aligned, m, texture_bgr.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                 cv::BORDER_REPLICATE);
  return aligned;
}

}  // namespace lasersnap
