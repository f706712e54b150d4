// Paper section 4.1: laser-line peaks. Laser channel, 3-pixel Gaussian, the peak test on the
// pairs top/bottom, top-left/bottom-right, top-right/bottom-left, then (beyond the paper) a
// sub-pixel centre per peak and rejection of bright things that are not laser lines.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/core/reconstruction.h"
#include "vertical_minimum.h"

namespace lasersnap {

void LineExtractionOptions::Check() const {
  if (laser_channel < 0 || laser_channel > 2) ThrowUsage("laser channel must be 0, 1 or 2 (B, G, R)");
  if (gaussian_kernel_px < 1 || gaussian_kernel_px % 2 == 0 || gaussian_kernel_px > 15) {
    ThrowUsage("Gaussian kernel must be an odd number of pixels from 1 to 15");
  }
  if (threshold && (!std::isfinite(*threshold) || *threshold < 0 || *threshold > 255)) {
    ThrowUsage("--threshold must be between 0 and 255");
  }
  if (!(min_albedo_fraction > 0 && min_albedo_fraction <= 1)) ThrowUsage("min albedo fraction must be in (0, 1]");
  if (!(rim_valley_ratio >= 0 && rim_valley_ratio < 1)) ThrowUsage("rim valley ratio must be in [0, 1)");
  if (min_shadow_rows < 1 || min_shadow_rows > 256) ThrowUsage("min shadow rows must be 1 to 256");
  if (background_half_window_px < 1 || background_half_window_px > 128) ThrowUsage("background window must be 1 to 128 px");
  if (!(faint_threshold_ratio >= 0 && faint_threshold_ratio <= 1)) ThrowUsage("faint threshold ratio must be in [0, 1]");
  if (!(slope_threshold >= 0) || !(max_line_width_px > 0) || !(max_other_channel_ratio > 0)) {
    ThrowUsage("line extraction options must be positive");
  }
}

size_t LinePeaks::Count() const {
  size_t n = 0;
  for (const auto& c : columns) n += c.size();
  return n;
}

double LinePeaks::ClippedShare() const {
  const size_t n = Count();
  return n ? static_cast<double>(num_clipped) / static_cast<double>(n) : 0.0;
}

bool LinePeaks::Overexposed() const { return ClippedShare() > kOverexposedShare; }

namespace {

// Bands of rows for the passes that run on all cores: at least 64 rows each, at most eight.
int NumRowBands(int rows) { return std::max(1, std::min(8, rows / 64)); }

// Default half-window (rows) in which the local background under a line is the minimum: lines
// are about 6-8 px apart on the prototype, so +-4 rows always reach the dark gap between two.
constexpr int kBackgroundHalfWindow = 4;

}  // namespace

// Whole rows at a time instead of a column walk per candidate peak, in bands of rows on all
// cores, each band reading the rows around it. Van Herk / Gil-Werman: in blocks of
// 2 half_window + 1 rows, the running minimum down each block and up it; a window spans the end
// of one block and the start of the next, so its minimum is one of each: three row passes
// whatever the window (cv::erode took 0.55 ms at 1280x960 with the +-8 rows used there, this
// 0.3 ms).
cv::Mat VerticalMinimum(const cv::Mat& s, int half_window) {
  CV_Assert(s.type() == CV_32F && half_window >= 0);
  cv::Mat bg(s.size(), s.type());
  const int num_bands = NumRowBands(s.rows), cols = s.cols, window = 2 * half_window + 1;
  cv::parallel_for_(cv::Range(0, num_bands), [&](const cv::Range& range) {
    for (int band = range.start; band < range.end; ++band) {
      const int r0 = band * s.rows / num_bands, r1 = (band + 1) * s.rows / num_bands;
      // Row j of the blocks is image row r0 - half_window + j, clamped.
      const int n = r1 - r0 + 2 * half_window;
      auto in = [&](int j) { return s.ptr<float>(std::clamp(r0 - half_window + j, 0, s.rows - 1)); };
      cv::Mat down(n, cols, CV_32F), up(n, cols, CV_32F);  // running minima within each block
      for (int j = 0; j < n; ++j) {
        const float* x = in(j);
        float* d = down.ptr<float>(j);
        if (j % window == 0) {
          std::copy(x, x + cols, d);
        } else {
          const float* prev = down.ptr<float>(j - 1);
          for (int u = 0; u < cols; ++u) d[u] = std::min(prev[u], x[u]);
        }
      }
      for (int j = n - 1; j >= 0; --j) {
        const float* x = in(j);
        float* h = up.ptr<float>(j);
        if (j % window == window - 1 || j == n - 1) {
          std::copy(x, x + cols, h);
        } else {
          const float* next = up.ptr<float>(j + 1);
          for (int u = 0; u < cols; ++u) h[u] = std::min(next[u], x[u]);
        }
      }
      for (int v = r0; v < r1; ++v) {
        const float* h = up.ptr<float>(v - r0);
        const float* d = down.ptr<float>(v - r0 + 2 * half_window);
        float* out = bg.ptr<float>(v);
        for (int u = 0; u < cols; ++u) out[u] = std::min(h[u], d[u]);
      }
    }
  });
  return bg;
}

namespace {

inline float LocalBackground(const cv::Mat& s, int v, int u, int half_window) {
  float bg = s.at<float>(v, u);
  const int v0 = std::max(0, v - half_window), v1 = std::min(s.rows - 1, v + half_window);
  for (int r = v0; r <= v1; ++r) bg = std::min(bg, s.at<float>(r, u));
  return bg;
}

// Rows of the nearest local minima of column u of s above and below row v, at most reach rows
// away: the dips that bound a line's profile.
void DipsAround(const cv::Mat& s, int u, int v, int reach, int* r_up, int* r_down) {
  int up = v, down = v;
  while (up > 0 && v - up < reach && s.at<float>(up - 1, u) <= s.at<float>(up, u)) --up;
  while (down + 1 < s.rows && down - v < reach && s.at<float>(down + 1, u) <= s.at<float>(down, u)) ++down;
  *r_up = up;
  *r_down = down;
}

// A line's profile across it, at the maximum at row v of column u of s, between its dips.
struct PeakProfile {
  float v;         // sub-pixel centre
  float width;     // full width at half height above the higher dip
  float symmetry;  // shorter half-width over the longer one, about the centre
};
PeakProfile MeasurePeak(const cv::Mat& s, int u, int v, int r_up, int r_down, float flat_background) {
  const float peak = s.at<float>(v, u);
  const float dip_up = s.at<float>(r_up, u), dip_down = s.at<float>(r_down, u);
  const float half = std::max(dip_up, dip_down) + 0.5f * (peak - std::max(dip_up, dip_down));
  int r = v;
  while (r > r_up && s.at<float>(r - 1, u) > half) --r;
  const float a0 = s.at<float>(std::max(r - 1, 0), u), b0 = s.at<float>(r, u);
  const float left = (v - r) + (b0 > a0 ? (b0 - half) / (b0 - a0) : 0.f);
  r = v;
  while (r < r_down && s.at<float>(r + 1, u) > half) ++r;
  const float c0 = s.at<float>(std::min(r + 1, s.rows - 1), u), d0 = s.at<float>(r, u);
  const float right = (r - v) + (d0 > c0 ? (d0 - half) / (d0 - c0) : 0.f);
  // Sub-pixel centre: a Gaussian (log-parabola) through the three background-subtracted
  // samples; exact for a Gaussian line profile, which blur and the 3x3 kernel preserve.
  // The background under the line is the straight run between the two dips: on a ramp
  // (shading, or a brighter neighbour line close by) a flat background would pull the
  // centre toward the brighter side.
  auto background_at = [&](int row) {
    return r_down > r_up ? dip_up + (dip_down - dip_up) * static_cast<float>(row - r_up) / (r_down - r_up)
                         : flat_background;
  };
  const float a = std::max(1e-3f, s.at<float>(v - 1, u) - background_at(v - 1)),
              b = std::max(1e-3f, peak - background_at(v)),
              c = std::max(1e-3f, s.at<float>(v + 1, u) - background_at(v + 1));
  // In logs relative to the centre sample: two single-precision logarithms, not three
  // double ones (they were a tenth of the extraction's instructions).
  const float la = std::log(a / b), lc = std::log(c / b);
  const float denom = la + lc;
  float delta = denom < -1e-6f ? 0.5f * (la - lc) / denom : 0.f;
  delta = std::clamp(delta, -0.5f, 0.5f);
  // Half-widths about the sub-pixel centre, not the peak row: a whole line centred
  // between rows has unequal ones about the row.
  const float l = left + delta, rr = right - delta;
  return {static_cast<float>(v + delta), left + right, std::max(0.f, std::min(l, rr)) / std::max({l, rr, 1e-3f})};
}

// The texture's level in channel ch under a line at row v of column u (its three rows), for the
// segments' and the labeller's texture-edge tests.
float TextureUnder(const cv::Mat& texture_bgr, int u, float v, int ch) {
  const int r = std::clamp(static_cast<int>(std::lround(v)), 1, texture_bgr.rows - 2);
  return (texture_bgr.at<cv::Vec3b>(r - 1, u)[ch] + texture_bgr.at<cv::Vec3b>(r, u)[ch] +
          texture_bgr.at<cv::Vec3b>(r + 1, u)[ch]) / 3.0f;
}

// Vertical local maxima at least min_prominence above the background image. The tests run
// branch-free over a whole row (the compiler vectorises them) into flags, and the flags are
// skipped eight at a time: most pixels are dark between the lines and few pass.
template <typename Fn>
void ForEachProminentVerticalMaximum(const cv::Mat& s, const cv::Mat& background, float min_prominence,
                                     int row_begin, int row_end, Fn&& fn) {
  const int cols = s.cols;
  std::vector<uint8_t> flags(static_cast<size_t>(cols) + 8, 0);  // zero tail for 8-byte reads
  for (int v = std::max(1, row_begin); v < std::min(s.rows - 1, row_end); ++v) {
    const float* up = s.ptr<float>(v - 1);
    const float* mid = s.ptr<float>(v);
    const float* down = s.ptr<float>(v + 1);
    const float* bg = background.ptr<float>(v);
    uint8_t* flag = flags.data();
    for (int u = 0; u < cols; ++u) {
      // >= above and > below: a two-pixel plateau yields exactly one peak.
      flag[u] = static_cast<uint8_t>((mid[u] - bg[u] >= min_prominence) & (mid[u] >= up[u]) & (mid[u] > down[u]));
    }
    for (int u = 0; u < cols;) {
      uint64_t word;
      std::memcpy(&word, flag + u, sizeof word);
      if (word == 0) {
        u += 8;
        continue;
      }
      const int end = std::min(cols, u + 8);
      for (; u < end; ++u) {
        if (flag[u]) fn(v, u, up, mid, down, bg[u]);
      }
    }
  }
}

// The ripple of column u of s over rows r0..r1 once a line's tail reaching in from either end
// is allowed: a ramp falling from one end, or rising to the other, counts nothing; what counts
// is the largest bump's prominence (its height above the higher of the lowest rows before and
// after it, the mark of a faint line) and a valley's smaller side (a rise on both sides of the
// lowest row).
float RippleAboveTails(const cv::Mat& s, int u, int r0, int r1) {
  const int n = r1 - r0 + 1;
  if (n < 3) return 0.f;
  std::vector<float> min_after(static_cast<size_t>(n));
  float m = 1e9f;
  int lowest = n - 1;
  for (int i = n - 1; i >= 0; --i) {
    const float x = s.at<float>(r0 + i, u);
    if (x < m) lowest = i;
    min_after[i] = m = std::min(m, x);
  }
  float min_before = 1e9f, bump = 0.f, rise_before = 0.f, rise_after = 0.f;
  for (int i = 0; i < n; ++i) {
    const float x = s.at<float>(r0 + i, u);
    min_before = std::min(min_before, x);
    bump = std::max(bump, x - std::max(min_before, min_after[i]));
    float& rise = i <= lowest ? rise_before : rise_after;
    rise = std::max(rise, x - m);
  }
  return std::max(bump, std::min(rise_before, rise_after));
}

// Beyond the paper: gaps between two peaks of a column that are laser shadows. The source is
// off the camera's centre, so a nearer surface hides the farther one behind it from some of
// the planes; the texture photo (other light) shows that surface lit, the laser photo shows
// no line on it. The labeller needs to know (labelling.cc): across a shadow the id steps by
// one (the blocked planes fall on the occluder), whatever the gap's size in line spacings.
// Gaps whose texture dips below rim_ratio of both peaks' surfaces hold the rim of a nearer
// surface (lit by the camera's flash at a grazing angle: the underside of a nose or lips, a
// cheek's flank) and hide an unknown number of lines; the labeller takes no vote across them.
// Measured on the realistic head over six noise seeds: ids 72.9-90.7 % without the rim votes
// dropped, 94.4-95.6 % with them (0.97-0.99 give the same; 0.95 misses the lips at two seeds).
// A rim above a nearer surface (the top of the upper lip, under the face) hides nothing: the
// camera, above the source, sees more of that flank than the laser lights. There the line
// below the rim runs on the flank, where the laser grazes (dim and broad); such gaps are
// flagged flank_below instead of rim_below.
void MarkGapsBelowPeaks(LinePeaks& peaks, const cv::Mat& s, const cv::Mat& texture_bgr, int channel,
                        float bright_level, float noise, double rim_ratio, int min_shadow_rows) {
  constexpr float kMinLineHalfWidth = 2.0f;  // half-maximum width at least assumed for a line
  constexpr float kMaxShadowRippleNoises = 3.0f;
  constexpr float kMaxShadowRippleOfLine = 0.2f;
  constexpr float kMaxTailOfLine = 0.6f;  // of the dimmer line's height: a tail, not a shoulder
  constexpr float kMinLitAlbedo = 0.3f;  // of the bright level: a lit surface, not a dark patch
  constexpr float kMaxShadowValley = 0.99f;  // LinePeak::rim_valley under a laser shadow, at most
  // A rim is judged only between lit surfaces: on a dark patch the texture's noise dips too.
  constexpr float kMinRimSideOfBright = 0.3f;
  // A rim with a line below it this much broader and dimmer than the one above is a nearer
  // surface's top flank (LinePeak::flank_below). Measured at the upper lip's top (realistic
  // head, 1280 px): width 7.6 vs 4.7 px, level 80 vs 263. 1.5 missed the flank at 640 px in
  // enough columns that the lips' lines came out one off; 1.2 did worse under harsh imaging.
  constexpr float kMinFlankWidening = 1.3f;
  constexpr float kMaxFlankDimming = 0.6f;
  // Columns are independent: ranges of them on all cores.
  cv::parallel_for_(cv::Range(0, static_cast<int>(peaks.columns.size())), [&](const cv::Range& range) {
    for (int u = range.start; u < range.end; ++u) {
      auto& col = peaks.columns[u];
      for (size_t k = 0; k + 1 < col.size(); ++k) {
        // The lines' own tails reach about 1.5 half-maximum widths beyond their centres.
        const int r0 = static_cast<int>(std::ceil(col[k].v + 1.5f * std::max(col[k].width_px, kMinLineHalfWidth)));
        const int r1 = static_cast<int>(std::floor(col[k + 1].v - 1.5f * std::max(col[k + 1].width_px, kMinLineHalfWidth)));
        const float side = std::min(col[k].albedo, col[k + 1].albedo);
        if (side >= kMinRimSideOfBright * bright_level) {
          // The darkest row strictly between the two peaks, averaged over three columns.
          const int g0 = static_cast<int>(std::ceil(col[k].v + 1)), g1 = static_cast<int>(std::floor(col[k + 1].v - 1));
          const int ul = std::max(0, u - 1), ur = std::min(texture_bgr.cols - 1, u + 1);
          float darkest = side;
          for (int r = g0; r <= g1; ++r) {
            const float level = (texture_bgr.at<cv::Vec3b>(r, ul)[channel] + texture_bgr.at<cv::Vec3b>(r, u)[channel] +
                                 texture_bgr.at<cv::Vec3b>(r, ur)[channel]) / 3.0f;
            darkest = std::min(darkest, level);
          }
          col[k].rim_valley = darkest / side;
          col[k].rim_below = rim_ratio > 0 && darkest < static_cast<float>(rim_ratio) * side;
          // The line below the rim dimmer and broader than the one above: the laser grazes it,
          // so it lies on a nearer surface's top flank, not on the far surface under a nose.
          if (col[k].rim_below && col[k + 1].width_px > kMinFlankWidening * col[k].width_px &&
              col[k + 1].intensity < kMaxFlankDimming * col[k].intensity) {
            col[k].rim_below = false;
            col[k].flank_below = true;
          }
        }
        if (r1 - r0 + 1 < min_shadow_rows) continue;  // the shadow itself, between the two lines
        float lo = 1e9f, hi = -1e9f;
        int lit = 0;
        for (int r = r0; r <= r1; ++r) {
          const float x = s.at<float>(r, u);
          lo = std::min(lo, x);
          hi = std::max(hi, x);
          lit += texture_bgr.at<cv::Vec3b>(r, u)[channel] >= kMinLitAlbedo * bright_level;
        }
        // Flat to within the noise (a line too dim to detect still makes a bump), and lit.
        // Flat also against the two lines' own height above it: in a dim photo the noise
        // estimate takes in faint lines, and a gap of missed faint lines must not pass.
        // Where the whole gap stays well below the dimmer line, a ramp is the tail of a line
        // (long under blur, or at a steep flank whose albedo gain lifts it) and is not counted:
        // measured over noise seeds 1-6, the realistic head's vertices > 4 mm went from
        // 4.0-4.7 % to 1.6-4.3 %, the harsh head's from 17-19 % to 11-17 % (there the nose's
        // top flank is found to be the shadow it is). On the realistic head the gain is not a
        // right step: above the upper lip the gap's rim lies next to the face's line and its
        // truth steps by two, not one; the shadow's vote of one against the spacing's three
        // leaves the lip's lines unplaced, where they were one id off. Above that share
        // (0.6: 0.5 and 0.7 did worse at some seeds) the ramp rises into a missed line's
        // shoulder, and counting it whole keeps the harsh pot's missed lines out. The price:
        // under harsh imaging, gaps of missed faint lines whose bumps stay within the noise pass
        // in more columns (tilted plane: 0 -> 90, plane: 0 -> 12); none forms a run the
        // labeller trusts there (their ids stay right), but see labelling's kMinShadowColumns.
        const float line_height = std::min(col[k].intensity, col[k + 1].intensity) - lo;
        const float ripple = hi - lo < kMaxTailOfLine * line_height ? RippleAboveTails(s, u, r0, r1) : hi - lo;
        // And the texture shows the occluder's edge: a laser shadow is cast by a nearer surface,
        // whose contour the camera (beside the source) sees in the gap, shaded darker at its
        // grazing rim (rim_valley below 1). A gap of lines too dim to see on a smooth surface
        // shows none. Measured over the head, pot, ball and tilted plane, noise seeds 1-6, on
        // the gaps flagged before: the 483 real shadows (one id across) had valleys of
        // 0.875-0.963 (10th-90th percentile), the 969 false ones on the head a median of 1.000
        // and 90 % of those elsewhere 0.977 or more. Harsh pot, seeds 1-10: mean > 4 mm 0.50 ->
        // 0.13 %, worst 3.8 -> 0.75 % (seed 7: a run of false shadows across missed lines
        // counted three steps as one); harsh head 13.4 -> 13.1 %; the other scenes and 1280 /
        // 1600 px moved by at most 0.013 points. At 0.97 the harsh head lost real shadows
        // (14.0 %).
        col[k].shadow_below = ripple < kMaxShadowRippleNoises * noise && ripple < kMaxShadowRippleOfLine * line_height &&
                              lit >= 0.9 * (r1 - r0 + 1) && col[k].rim_valley < kMaxShadowValley;
      }
    }
  });
}

}  // namespace

namespace {
// background: the +-kBackgroundHalfWindow-row minimum of s, or empty: then it is taken on the
// sampled rows alone (the same values; at 1280 px, where the peaks' background has a wider
// window, a whole second pass cost 0.4 ms of the cores' time).
double EstimateThresholdAndNoise(const cv::Mat& s, const cv::Mat& background, double* noise_out) {
  // Prominences of all vertical maxima form two populations: sensor noise and speckle between
  // the lines (a few grey levels) and the lines themselves. Take the noise scale from the lower
  // population (split by Otsu) and put the threshold well above it.
  // Subsample rows: the statistics need thousands of maxima, not all of them. Whole rows, not
  // columns: a column every few floats still loads every cache line of every row (at 1280 px
  // that pass took 1.5 ms, the most of any step of the extraction). A line's peak row crosses
  // the sampled rows in a share of its columns as large as the sampling's, so neither
  // population is favoured. Collected in bands of rows on all cores, each maximum's histogram
  // bin with it; only the set matters (medians and a histogram), not its order. The
  // background is the minimum over +-4 rows (kBackgroundHalfWindow, fixed: the statistics
  // were tuned with it).
  CV_Assert(background.empty() || (background.size() == s.size() && background.type() == CV_32F));
  // Otsu on a histogram of log prominences: the two populations differ by a factor, and in
  // log scale neither swamps the other however many noise maxima the background holds.
  constexpr int kBins = 128;
  // Bin i holds prominences from 0.25 * 1024^(i / kBins) up: found among the bins' lower edges
  // by bisection, not by a logarithm per maximum (a third of this pass's time).
  std::array<float, kBins> lower_edge;
  for (int i = 0; i < kBins; ++i) lower_edge[i] = static_cast<float>(0.25 * std::pow(1024.0, static_cast<double>(i) / kBins));
  auto bin_of = [&](float p) {  // the last bin whose lower edge is at most p; bin 0 below all
    int i = 0;
    for (int step = kBins / 2; step >= 1; step /= 2) i += step * (lower_edge[i + step] <= p);
    return i;
  };
  const int row_step = std::max(1, s.cols / 160);
  const int num_bands = NumRowBands(s.rows);
  struct Band {
    std::vector<float> prominences;
    std::vector<unsigned char> bins;
    std::array<int, kBins> hist{};
  };
  std::vector<Band> bands(num_bands);
  cv::parallel_for_(cv::Range(0, num_bands), [&](const cv::Range& range) {
    for (int b = range.start; b < range.end; ++b) {
      const int v0 = std::max(1, b * s.rows / num_bands), v1 = std::min(s.rows - 1, (b + 1) * s.rows / num_bands);
      Band& out = bands[b];
      std::vector<float> row_minimum(background.empty() ? s.cols : 0);
      for (int v = v0 + (row_step - v0 % row_step) % row_step; v < v1; v += row_step) {
        const float* up = s.ptr<float>(v - 1);
        const float* mid = s.ptr<float>(v);
        const float* down = s.ptr<float>(v + 1);
        const float* bg = background.empty() ? row_minimum.data() : background.ptr<float>(v);
        if (background.empty()) {  // VerticalMinimum's, with its replicated border
          const int r0 = std::max(0, v - kBackgroundHalfWindow), r1 = std::min(s.rows - 1, v + kBackgroundHalfWindow);
          std::copy(s.ptr<float>(r0), s.ptr<float>(r0) + s.cols, row_minimum.begin());
          for (int r = r0 + 1; r <= r1; ++r) {
            const float* row = s.ptr<float>(r);
            for (int u = 0; u < s.cols; ++u) row_minimum[u] = std::min(row_minimum[u], row[u]);
          }
        }
        // Branch-free: about a third of the noise's pixels are maxima, in no order a branch
        // predictor could learn. Every pixel's prominence is written, and kept if it is one.
        const size_t first = out.prominences.size();
        out.prominences.resize(first + s.cols);
        float* kept = out.prominences.data() + first;
        size_t n = 0;
        for (int u = 0; u < s.cols; ++u) {
          kept[n] = mid[u] - bg[u];
          n += (mid[u] >= up[u]) & (mid[u] > down[u]);
        }
        out.prominences.resize(first + n);
        for (size_t i = first; i < first + n; ++i) {
          const int bin = bin_of(out.prominences[i]);
          out.bins.push_back(static_cast<unsigned char>(bin));
          ++out.hist[bin];
        }
      }
    }
  });
  size_t count = 0;
  std::array<double, kBins> hist{};
  for (const Band& band : bands) {
    count += band.prominences.size();
    for (int i = 0; i < kBins; ++i) hist[i] += band.hist[i];
  }
  if (count < 16) {
    if (noise_out) *noise_out = 1.25;
    return 5.0;  // the paper's 5/255
  }
  const double total = static_cast<double>(count);
  double sum_all = 0.0;
  for (int i = 0; i < kBins; ++i) sum_all += i * hist[i];
  double w0 = 0.0, sum0 = 0.0, best_var = -1.0;
  int split = kBins / 2;
  for (int t = 0; t < kBins - 1; ++t) {
    w0 += hist[t];
    sum0 += t * hist[t];
    if (w0 <= 0 || w0 >= total) continue;
    const double m0 = sum0 / w0, m1 = (sum_all - sum0) / (total - w0);
    const double var = w0 * (total - w0) * (m0 - m1) * (m0 - m1);
    if (var > best_var) {
      best_var = var;
      split = t;
    }
  }
  std::vector<float> low, high;
  for (const Band& band : bands) {
    for (size_t i = 0; i < band.prominences.size(); ++i) {
      (band.bins[i] <= split ? low : high).push_back(band.prominences[i]);
    }
  }
  auto median = [](std::vector<float>& v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return static_cast<double>(v[v.size() / 2]);
  };
  const double noise = low.empty() ? 1.0 : std::max(0.5, median(low));
  if (noise_out) *noise_out = noise;
  const double line = high.empty() ? 255.0 : median(high);
  // Well above the noise, but never above a good share of a typical line (dim lines on dark
  // albedo must survive).
  return std::clamp(std::min(4.0 * noise, 0.35 * line), 5.0, 80.0);
}
}  // namespace

namespace {
// The faint candidates among the maxima of a profile down column u (profile row i = image row
// first_row + i), between image rows [row_begin, row_end).
std::vector<LinePeak> FaintCandidatesOfProfile(const LinePeaks& peaks, const cv::Mat& profile, int first_row, int u,
                                               int row_begin, int row_end) {
  std::vector<LinePeak> found;
  constexpr int kDipReach = 3;
  const int i0 = std::max(1, row_begin - first_row), i1 = std::min(profile.rows - 1, row_end - first_row);
  for (int i = i0; i < i1; ++i) {
    const float peak = profile.at<float>(i, 0);
    if (!(peak >= profile.at<float>(i - 1, 0) && peak > profile.at<float>(i + 1, 0))) continue;
    int r_up = i, r_down = i;
    DipsAround(profile, 0, i, kDipReach, &r_up, &r_down);
    const float dip_up = profile.at<float>(r_up, 0), dip_down = profile.at<float>(r_down, 0);
    if (peak - std::max(dip_up, dip_down) < peaks.faint_prominence) continue;
    const PeakProfile measured = MeasurePeak(profile, 0, i, r_up, r_down, std::min(dip_up, dip_down));
    LinePeak candidate{u, measured.v + first_row, peak, measured.width};
    candidate.symmetry = measured.symmetry;
    candidate.prominence = peak - std::min(dip_up, dip_down);
    if (!peaks.texture_bgr.empty()) candidate.albedo = TextureUnder(peaks.texture_bgr, u, candidate.v, peaks.laser_channel);
    found.push_back(candidate);
  }
  return found;
}
}  // namespace

std::vector<LinePeak> FaintCandidates(const LinePeaks& peaks, int u, int row_begin, int row_end) {
  const cv::Mat& s = peaks.unsmoothed;
  if (s.empty() || u < 0 || u >= s.cols) return {};
  return FaintCandidatesOfProfile(peaks, s.col(u), 0, u, row_begin, row_end);
}

std::vector<LinePeak> FaintCandidates(const LinePeaks& peaks, int u, int row_begin, int row_end, double course_slope,
                                      int along_half_span) {
  const cv::Mat& s = peaks.unsmoothed;
  if (s.empty() || u < 0 || u >= s.cols) return {};
  if (along_half_span <= 0) return FaintCandidates(peaks, u, row_begin, row_end);
  // The profile averaged over columns u - h .. u + h, each read at the rows the course passes
  // through there (linear interpolation down the column): speckle averages out over the
  // columns, the line does not.
  constexpr int kMargin = 5;  // the dips' reach and the centre fit's neighbours
  const int first = std::max(0, row_begin - kMargin), last = std::min(s.rows, row_end + kMargin);
  if (last - first < 3) return {};
  // On the stack for the few rows tracking asks for (it asks once per column it follows).
  constexpr int kStackRows = 64;
  std::array<float, kStackRows> stack_rows;
  std::vector<float> heap_rows;
  float* out = stack_rows.data();
  if (last - first > kStackRows) {
    heap_rows.resize(last - first);
    out = heap_rows.data();
  }
  std::fill(out, out + (last - first), 0.f);
  cv::Mat profile(last - first, 1, CV_32F, out);
  int columns = 0;
  // At most five columns, spread over the span: in a larger photo neighbouring columns see much
  // the same blur and speckle (at 1280 and 1600 px the results equal those of every column
  // within 0.02 points of coverage), and the cost stays that of the 640-px photo.
  const int stride = (along_half_span + 1) / 2;
  for (int k = -along_half_span; k <= along_half_span; k += stride) {
    const int uk = u + k;
    if (uk < 0 || uk >= s.cols) continue;
    ++columns;
    // The same sub-row shift for the whole column: one pair of weights.
    const double shifted = first + course_slope * k;
    const int r0 = static_cast<int>(std::floor(shifted));
    const float f = static_cast<float>(shifted - r0);
    const size_t row_step = s.step1();
    const float* col = s.ptr<float>() + uk;
    for (int i = 0; i < profile.rows; ++i) {
      const int r = r0 + i;
      if (r >= 0 && r + 1 < s.rows) {
        out[i] += (1 - f) * col[r * row_step] + f * col[(r + 1) * row_step];
      } else {  // past the image's top or bottom: its edge row
        out[i] += col[std::clamp(r, 0, s.rows - 1) * row_step];
      }
    }
  }
  profile /= columns;
  return FaintCandidatesOfProfile(peaks, profile, first, u, row_begin, row_end);
}

double EstimatePeakThreshold(const cv::Mat& s) {
  CV_Assert(s.type() == CV_32F);
  return EstimateThresholdAndNoise(s, cv::Mat(), nullptr);
}

LinePeaks ExtractLinePeaks(const cv::Mat& laser_bgr, const LineExtractionOptions& options,
                           const cv::Mat& texture_bgr) {
  options.Check();
  if (laser_bgr.empty() || laser_bgr.type() != CV_8UC3) {
    ThrowBadInput("laser photo must be an 8-bit colour image");
  }
  const cv::Size kernel(options.gaussian_kernel_px, options.gaussian_kernel_px);
  const int ch = options.laser_channel;
  const bool normalize = options.normalize_by_texture && !texture_bgr.empty();
  float bright = 1.0f;
  if (normalize) {
    if (texture_bgr.size() != laser_bgr.size() || texture_bgr.type() != CV_8UC3) {
      ThrowBadInput("texture photo must be an 8-bit colour image of the laser photo's size");
    }
    // The bright level: 95th percentile of the texture's laser channel, from a histogram.
    // Four interleaved counters: neighbouring pixels often share a level, and one counter
    // would chain every increment on the previous one.
    // Bands of rows on all cores, summed after. Sampled on a grid of every other pixel at 640 px
    // (of 640 columns, and as many rows, in wider photos): a percentile needs no more pixels
    // (every pixel at 640 px gave the same level on all scenes and presets, seeds 1-30).
    const int step = std::max(2, texture_bgr.cols / 640);
    const int num_hist_bands = NumRowBands(texture_bgr.rows);
    std::vector<std::array<std::array<int, 256>, 4>> sub_hist(num_hist_bands);
    cv::parallel_for_(cv::Range(0, num_hist_bands), [&](const cv::Range& range) {
      for (int band = range.start; band < range.end; ++band) {
        auto& h = sub_hist[band];
        for (auto& counters : h) counters.fill(0);
        // Local copies: the counters are ints the compiler would otherwise reload these after.
        const int cols = texture_bgr.cols, channel = ch;
        for (int r = band * texture_bgr.rows / num_hist_bands; r < (band + 1) * texture_bgr.rows / num_hist_bands; ++r) {
          if (r % step != 0) continue;
          const uchar* row = texture_bgr.ptr<uchar>(r) + channel;
          for (int c = 0, k = 0; c < cols; c += step, ++k) ++h[k & 3][row[c * 3]];
        }
      }
    });
    std::array<int, 256> hist{};
    for (const auto& h : sub_hist) {
      for (int level = 0; level < 256; ++level) hist[level] += h[0][level] + h[1][level] + h[2][level] + h[3][level];
    }
    int sampled = 0;
    for (int level = 0; level < 256; ++level) sampled += hist[level];
    const int target = static_cast<int>(0.95 * sampled);
    int bright_level = 255;
    for (int level = 0, seen = 0; level < 256; ++level) {
      seen += hist[level];
      if (seen >= target) {
        bright_level = level;
        break;
      }
    }
    bright = std::max(1.0f, static_cast<float>(bright_level));
  }
  // The laser channel and the brighter other channel, normalised by the albedo, then smoothed
  // (s, s_other), in bands of rows on all cores: first each band's rows of the normalised
  // channels (the albedo's 5x5 blur reads two rows around the band from the texture photo), then
  // each band's rows of their blurs, written in place; the blurs read the rows around their band
  // from the whole normalised images (a ROI, not BORDER_ISOLATED), so the result equals one
  // whole-image pass. The normalised laser channel is kept for the faint candidates.
  const bool faint = options.faint_threshold_ratio > 0;
  cv::Mat laser_n(laser_bgr.size(), CV_32F), other_n(laser_bgr.size(), CV_32F);
  cv::Mat s(laser_bgr.size(), CV_32F), s_other(laser_bgr.size(), CV_32F);
  const int num_prep_bands = NumRowBands(laser_bgr.rows);
  auto band_rows = [&](int band) {
    return cv::Range(band * laser_bgr.rows / num_prep_bands, (band + 1) * laser_bgr.rows / num_prep_bands);
  };
  const int other1 = (ch + 1) % 3, other2 = (ch + 2) % 3;
  const float inv_bright = 1.0f / bright, min_gain = static_cast<float>(options.min_albedo_fraction);
  const float max_level = static_cast<float>(255.0 / options.min_albedo_fraction);
  cv::parallel_for_(cv::Range(0, num_prep_bands), [&](const cv::Range& range) {
    for (int band = range.start; band < range.end; ++band) {
      const cv::Range rows = band_rows(band);
      // Albedo in the laser's colour from the texture photo, smoothed a little more than the
      // line so its own noise does not print into the profile; scaled so bright surfaces stay ~1.
      constexpr int kAlbedoHalo = 2;  // rows the 5x5 blur reaches
      cv::Mat albedo;
      if (normalize) {
        const int a0 = std::max(0, rows.start - kAlbedoHalo), a1 = std::min(laser_bgr.rows, rows.end + kAlbedoHalo);
        cv::Mat channel8;
        cv::extractChannel(texture_bgr.rowRange(a0, a1), channel8, ch);
        channel8.convertTo(albedo, CV_32F);
        cv::GaussianBlur(albedo, albedo, cv::Size(5, 5), 0, 0, cv::BORDER_REPLICATE);
        albedo = albedo.rowRange(rows.start - a0, rows.end - a0);
      }
      // One pass per row (the channel split, conversions and divisions each took a pass over
      // the band before): the laser channel and the brighter of the two others (white light is
      // bright there too, a laser is not), divided by the albedo's gain. Gains only lift dark
      // patches up to white, so the thresholds keep their 0-255 scale.
      // The planes split first (OpenCV's vectorised split), so the loop reads contiguous bytes.
      std::vector<cv::Mat> planes;
      cv::split(laser_bgr.rowRange(rows), planes);
      for (int r = rows.start; r < rows.end; ++r) {
        const uchar* own = planes[ch].ptr<uchar>(r - rows.start);
        const uchar* o1 = planes[other1].ptr<uchar>(r - rows.start);
        const uchar* o2 = planes[other2].ptr<uchar>(r - rows.start);
        float* laser = laser_n.ptr<float>(r);
        float* other = other_n.ptr<float>(r);
        if (!normalize) {
          for (int u = 0; u < laser_bgr.cols; ++u) {
            laser[u] = own[u];
            other[u] = std::max(o1[u], o2[u]);
          }
          continue;
        }
        const float* a = albedo.ptr<float>(r - rows.start);
        // Local copies: the lambda's captures are references the stores might alias, and
        // reloading them each pixel kept the loop from vectorising.
        const float k_bright = inv_bright, k_min_gain = min_gain, k_max_level = max_level;
        const int cols = laser_bgr.cols;
        for (int u = 0; u < cols; ++u) {
          const float gain = std::max(a[u] * k_bright, k_min_gain);
          laser[u] = std::min(own[u] / gain, k_max_level);
          other[u] = std::max(o1[u], o2[u]) / gain;
        }
      }
    }
  });
  cv::parallel_for_(cv::Range(0, num_prep_bands), [&](const cv::Range& range) {
    for (int band = range.start; band < range.end; ++band) {
      const cv::Range rows = band_rows(band);
      cv::Mat sb = s.rowRange(rows), sob = s_other.rowRange(rows);
      cv::GaussianBlur(laser_n.rowRange(rows), sb, kernel, 0, 0, cv::BORDER_REPLICATE);
      cv::GaussianBlur(other_n.rowRange(rows), sob, kernel, 0, 0, cv::BORDER_REPLICATE);
    }
  });
  const cv::Mat s_unsmoothed = faint ? laser_n : cv::Mat();

  LinePeaks result;
  result.image_size = laser_bgr.size();
  const cv::Mat background = VerticalMinimum(s, options.background_half_window_px);
  double noise = 0.0;  // prominence of the noise maxima between the lines, grey levels
  if (options.threshold) {
    result.threshold_used = *options.threshold;
    noise = 0.25 * *options.threshold;
  } else {
    // The statistics' background is the +-4-row minimum; the peaks' is usually the same.
    result.threshold_used = EstimateThresholdAndNoise(
        s, options.background_half_window_px == kBackgroundHalfWindow ? background : cv::Mat(),
        &noise);
  }
  result.columns.assign(laser_bgr.cols, {});
  const float threshold = static_cast<float>(result.threshold_used);
  const float slope = static_cast<float>(options.slope_threshold);
  const float max_width = static_cast<float>(options.max_line_width_px);
  const float max_other = static_cast<float>(options.max_other_channel_ratio);

  // Rows are processed in parallel bands; each band collects (row-major) peaks, merged after.
  const int num_bands = std::max(1, std::min(16, s.rows / 32));
  std::vector<std::vector<LinePeak>> band_peaks(num_bands);
  std::vector<size_t> band_clipped(num_bands, 0);
  cv::parallel_for_(cv::Range(0, num_bands), [&](const cv::Range& range) {
    for (int band = range.start; band < range.end; ++band) {
      const int r0 = band * s.rows / num_bands, r1 = (band + 1) * s.rows / num_bands;
      std::vector<LinePeak>& out = band_peaks[band];
      size_t& clipped = band_clipped[band];
      ForEachProminentVerticalMaximum(s, background, threshold, r0, r1, [&](int v, int u, const float* up,
                                                                            const float* mid, const float* down,
                                                                            float bg) {
        const float peak = mid[u];
        // The paper's test: opposite-sign slopes above the slope threshold for at least one
        // of the three neighbour pairs.
        // A line centred between two rows gives two equal top pixels, so each slope is taken
        // over one or two pixels, whichever is steeper.
        const int ul = std::max(0, u - 1), ur = std::min(s.cols - 1, u + 1);
        const float* up2 = s.ptr<float>(std::max(0, v - 2));
        const float* down2 = s.ptr<float>(std::min(s.rows - 1, v + 2));
        auto rises = [&](const float* row1, const float* row2, int col) {
          return peak - std::min(row1[col], row2[col]) >= slope;
        };
        const bool vertical = rises(up, up2, u) && rises(down, down2, u);
        const bool diag1 = rises(up, up2, ul) && rises(down, down2, ur);
        const bool diag2 = rises(up, up2, ur) && rises(down, down2, ul);
        if (!(vertical || diag1 || diag2)) return;
        // White light or a broad blob is not a laser line.
        const float other_peak =
            s_other.at<float>(v, u) - LocalBackground(s_other, v, u, options.background_half_window_px);
        if (other_peak > max_other * (peak - bg)) return;
        // Width at half height above the dips on either side of the peak: the nearest local
        // minima of the profile up and down the column. A broad blob has no dip near its top
        // and comes out wide; lines squeezed to ~4 px on a bright ramp (a rim seen at a grazing
        // angle, where the wide-window background lies far below the dips) stay narrow. Lines
        // closer than about 3 px lose their dips, merge into one broad profile and are rejected
        // with the blobs: their centres are too biased by the neighbours to triangulate.
        const int reach = static_cast<int>(2 * max_width);
        int r_up = v, r_down = v;
        DipsAround(s, u, v, reach, &r_up, &r_down);
        const float dip = std::max(s.at<float>(r_up, u), s.at<float>(r_down, u));
        // The dips must be real: the peak stands the threshold above the shallower of them
        // (speckle on a broad blob makes dips of the noise's size, which the threshold is
        // estimated well above).
        if (peak - dip < threshold) return;
        const PeakProfile profile = MeasurePeak(s, u, v, r_up, r_down, bg);
        if (profile.width > max_width) return;
        LinePeak found{u, profile.v, peak, profile.width};
        found.symmetry = profile.symmetry;
        found.prominence = peak - bg;
        if (normalize) found.albedo = TextureUnder(texture_bgr, u, found.v, ch);
        clipped += laser_bgr.at<cv::Vec3b>(v, u)[ch] >= kClippedLevel;
        out.push_back(found);
      });
    }
  });
  // Counted first: each column's vector is allocated once, not grown a peak at a time.
  std::vector<int> column_counts(laser_bgr.cols, 0);
  for (const auto& band : band_peaks) {
    for (const LinePeak& p : band) ++column_counts[p.u];
  }
  for (int u = 0; u < laser_bgr.cols; ++u) result.columns[u].reserve(column_counts[u]);
  for (const auto& band : band_peaks) {
    for (const LinePeak& p : band) result.columns[p.u].push_back(p);
  }
  for (const size_t c : band_clipped) result.num_clipped += c;
  // Bands are in row order, so each column is already sorted by v.
  if (faint) {
    result.unsmoothed = s_unsmoothed;
    result.faint_prominence = static_cast<float>(options.faint_threshold_ratio * threshold);
    if (normalize) result.texture_bgr = texture_bgr;
    result.laser_channel = ch;
  }
  if (normalize) {
    MarkGapsBelowPeaks(result, s, texture_bgr, ch, bright, static_cast<float>(noise), options.rim_valley_ratio,
                       options.min_shadow_rows);
  }
  return result;
}

}  // namespace lasersnap
