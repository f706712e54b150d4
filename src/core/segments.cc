// Paper section 4.2, first step: adjacent peaks into segments.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

#include "insertion_sort.h"
#include "lasersnap/core/error.h"
#include "lasersnap/core/reconstruction.h"

namespace lasersnap {

void SegmentOptions::Check() const {
  if (!(max_row_jump_px > 0) || min_segment_length_px < 1 || max_column_gap < 0 ||
      smoothing_half_window < 0 || !(max_albedo_ratio == 0 || max_albedo_ratio > 1) ||
      !(max_ramp_albedo_ratio == 0 || max_ramp_albedo_ratio > 1) || !(min_valley_ratio >= 0 && min_valley_ratio < 1) ||
      !(max_bridged_albedo_ratio == 0 || max_bridged_albedo_ratio > 1) ||
      !(min_junction_albedo_ratio == 0 || min_junction_albedo_ratio > 1) || !(min_kink_bend >= 0) ||
      !(max_kink_valley_ratio >= 0 && max_kink_valley_ratio < 1) || !(min_corner_bend >= 0) || !(min_row_step_px >= 0) ||
      texture_window_px < 1 || texture_window_px > 32) {
    ThrowUsage("segment options must be positive");
  }
}

namespace {

// Least-squares slope (dv/du) of m points from their sums of u, v, u^2 and u v; 0 when the u
// are all the same.
double SlopeFromSums(double m, double su, double sv, double suu, double suv) {
  const double d = m * suu - su * su;
  return d > 0 ? (m * suv - su * sv) / d : 0.0;
}

// Savitzky-Golay style local quadratic fit of v(u) over +-h samples: speckle makes the centres
// jitter from column to column; a smooth surface makes the line smooth.
// The window's sums of x^k (k <= 4) and x^k v (k <= 2) slide along the segment instead of being
// summed anew for every peak (the window grows with the photo: +-10 peaks at 1600 px). They
// are kept about the segment's first peak, x = u - u_first (integers, so the power sums are
// exact in 64 bits, and v about the first peak's row), and moved to the peak's own origin by the
// binomial theorem.
void SmoothAlongSegment(Segment& seg, int h) {
  const int n = static_cast<int>(seg.peaks.size());
  if (h <= 0 || n < 5) return;
  const int u_first = seg.peaks[0].u;
  const double v_first = seg.peaks[0].v;
  int64_t sum_x[5] = {0, 0, 0, 0, 0};  // sum of x^k over the window
  double sum_xv[3] = {0, 0, 0};        // sum of x^k (v - v_first)
  auto slide = [&](int j, int sign) {
    const int64_t x = seg.peaks[j].u - u_first;
    const double v = seg.peaks[j].v - v_first;
    int64_t p = 1;
    for (int k = 0; k < 5; ++k) {
      sum_x[k] += sign * p;
      if (k < 3) sum_xv[k] += sign * static_cast<double>(p) * v;
      p *= x;
    }
  };
  std::vector<float> smoothed(n);
  int lo = 0, hi = -1;  // the window in the sums: peaks lo .. hi
  for (int i = 0; i < n; ++i) {
    const int i0 = std::max(0, i - h), i1 = std::min(n - 1, i + h);
    while (hi < i1) slide(++hi, +1);
    while (lo < i0) slide(lo++, -1);
    // Least squares v = c0 + c1 x + c2 x^2 with x = u - u_i: the sums about u_i.
    const int64_t c = seg.peaks[i].u - u_first;
    const int64_t c2 = c * c, c3 = c2 * c, c4 = c3 * c;
    const double s[5] = {
        static_cast<double>(sum_x[0]),
        static_cast<double>(sum_x[1] - c * sum_x[0]),
        static_cast<double>(sum_x[2] - 2 * c * sum_x[1] + c2 * sum_x[0]),
        static_cast<double>(sum_x[3] - 3 * c * sum_x[2] + 3 * c2 * sum_x[1] - c3 * sum_x[0]),
        static_cast<double>(sum_x[4] - 4 * c * sum_x[3] + 6 * c2 * sum_x[2] - 4 * c3 * sum_x[1] + c4 * sum_x[0])};
    const double cd = static_cast<double>(c);
    const double t[3] = {sum_xv[0], sum_xv[1] - cd * sum_xv[0],
                         sum_xv[2] - 2 * cd * sum_xv[1] + cd * cd * sum_xv[0]};
    const int m = i1 - i0 + 1;
    if (m >= 5) {
      // Solve the 3x3 normal equations by Cramer's rule.
      const double a[3][3] = {{s[0], s[1], s[2]}, {s[1], s[2], s[3]}, {s[2], s[3], s[4]}};
      const double det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
                         a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
                         a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
      if (std::abs(det) > 1e-9) {
        const double det0 = t[0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
                            a[0][1] * (t[1] * a[2][2] - a[1][2] * t[2]) +
                            a[0][2] * (t[1] * a[2][1] - a[1][1] * t[2]);
        smoothed[i] = static_cast<float>(v_first + det0 / det);
        continue;
      }
    }
    smoothed[i] = seg.peaks[i].v;
  }
  for (int i = 0; i < n; ++i) seg.peaks[i].v = smoothed[i];
}

// The line's brightness at a cut, at most this share of its level 3-5 peaks away either side.
constexpr float kMaxDipRatio = 0.7f;
// A texture valley is judged only where both sides are lit (at least this share of the bright
// level under the lines): on a dark patch the texture's noise makes valleys of its own.
constexpr float kMinValleySideOfBright = 0.3f;

// The bright level of the texture under the lines: the 95th percentile of the peaks' levels.
float BrightAlbedo(const std::vector<const LinePeak*>& peaks) {
  std::vector<float> levels;
  levels.reserve(peaks.size());
  for (const LinePeak* p : peaks) levels.push_back(p->albedo);
  if (levels.empty()) return 0.f;
  const auto k = levels.begin() + static_cast<std::ptrdiff_t>(levels.size() * 95 / 100);
  std::nth_element(levels.begin(), k, levels.end());
  return *k;
}

// Splits every segment at its cuts (peak indices, increasing), in order: segment i's pieces
// follow segment i - 1's. Segments without cuts are moved, not copied.
std::vector<Segment> SplitAtCuts(std::vector<Segment> segments, std::vector<std::vector<int>>& cuts) {
  std::vector<Segment> out;
  out.reserve(segments.size());
  for (size_t si = 0; si < segments.size(); ++si) {
    if (cuts[si].empty()) {
      out.push_back(std::move(segments[si]));
      continue;
    }
    const auto& p = segments[si].peaks;
    int start = 0;
    cuts[si].push_back(static_cast<int>(p.size()));
    for (int c : cuts[si]) {
      out.push_back(Segment{{p.begin() + start, p.begin() + c}, -1});
      start = c;
    }
  }
  return out;
}

// Calls find(i) for every segment index on all cores (each segment's cuts on its own).
template <typename Find>
void ForEachSegment(size_t num, Find&& find) {
  cv::parallel_for_(cv::Range(0, static_cast<int>(num)), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) find(i);
  });
}

// The texture level of a segment's peaks from..to (inclusive, clamped), averaged.
float MeanAlbedo(const std::vector<LinePeak>& p, int from, int to) {
  from = std::max(from, 0);
  to = std::min(to, static_cast<int>(p.size()) - 1);
  float sum = 0.f;
  for (int i = from; i <= to; ++i) sum += p[i].albedo;
  return to >= from ? sum / static_cast<float>(to - from + 1) : 0.f;
}

// Cuts a chain where the mean texture level of the two peaks before a step and the two after
// it differ by more than max_ratio (two peaks each side: texture noise on one pixel must not
// cut), where the line fades at the step, or where the texture has a narrow valley there
// (below valley_ratio of both sides), or steps by bridge_ratio across a bridged dropout. Cuts
// before the smoothing, so no fit reaches across a silhouette. The windows (in peaks, about
// columns) are w times those of a 640-pixel photo: rims and edges are w times as wide.
std::vector<Segment> SplitAtTextureEdges(std::vector<Segment> segments, float bright, double max_ratio,
                                         double valley_ratio, double bridge_ratio, double ramp_ratio, int w) {
  std::vector<std::vector<int>> cuts(segments.size());
  ForEachSegment(segments.size(), [&](int si) {
    const auto& p = segments[si].peaks;
    const int n = static_cast<int>(p.size());
    // Whether the texture steps from lo to hi (the levels either side of the peaks before `at`
    // and from it) by max_ratio, or by bridge_ratio across a bridged dropout.
    // Across a dropout the chain was bridged on the row alone. At the outer rim of a cheek the
    // near surface hides the far line for a column or two, and the far line (two ids on) meets
    // the near one's at the same row, with the texture stepping 1.18x (clean head, both
    // flanks); a milder step than elsewhere is enough there (on lit sides only: the noise of a
    // dark band steps as much).
    auto texture_steps = [&](float lo, float hi, int at) {
      const bool bridged = p[at].u - p[at - 1].u > 1;
      return (lo > 0.f && hi > max_ratio * lo) ||
             (bridged && bridge_ratio > 0 && lo >= kMinValleySideOfBright * bright && hi > bridge_ratio * lo);
    };
    for (int i = 2 * w; i + 2 * w - 1 < n; ++i) {
      const float before = 0.5f * (p[i - 2 * w].albedo + p[i - w].albedo);
      const float after = 0.5f * (p[i + w - 1].albedo + p[i + 2 * w - 1].albedo);
      const float lo = std::min(before, after), hi = std::max(before, after);
      // The laser line itself fades into a silhouette from both sides (grazing light on the
      // near surface, the far one's line cut off): a dip of its brightness at the step.
      bool dip = false;
      if (i >= 5 * w && i + 4 * w < n) {
        const float left = std::max({p[i - 5 * w].intensity, p[i - 4 * w].intensity, p[i - 3 * w].intensity});
        const float right = std::max({p[i + 2 * w].intensity, p[i + 3 * w].intensity, p[i + 4 * w].intensity});
        // The dip must hold over w peaks on one side of the step at least, as the windows
        // scale: at 1280 px and above, speckle along a line makes single-peak dips (the
        // realistic head at 1280 px had 581 segments, 531 with this; at 1600 px its vertices
        // > 4 mm over seeds 1-6 went 0.03-0.61 % -> 0.08-0.32 %). At 640 px (w = 1) it is the
        // dimmer of the two peaks at the step, as before.
        float before_step = 0.f, after_step = 0.f;
        for (int j = 0; j < w; ++j) {
          before_step = std::max(before_step, p[i - 1 - j].intensity);
          after_step = std::max(after_step, p[i + j].intensity);
        }
        const float here = std::min(before_step, after_step);
        dip = here < kMaxDipRatio * std::min(left, right);
        // The rim of a nearer surface is dark in the texture photo (lit by the camera's flash
        // at a grazing angle) and a few pixels wide; the far surface's line can meet the near
        // one's at the same row there, two ids apart (the head's nose: 0.80-0.85 of the
        // dimmer side, every junction of its flanks).
        const float side = std::min({std::max({p[i - 5 * w].albedo, p[i - 4 * w].albedo, p[i - 3 * w].albedo}),
                                     std::max({p[i + 2 * w].albedo, p[i + 3 * w].albedo, p[i + 4 * w].albedo})});
        const float valley = std::min(p[i - 1].albedo, p[i].albedo);
        if (valley_ratio > 0 && side >= kMinValleySideOfBright * bright && valley < valley_ratio * side) dip = true;
      }
      // A texture ramp: the same step spread over a few columns. Where the underside of a nose
      // turns into the lip below it, the nose's line can run on at the same row into the
      // lip's line three ids further (harsh head, noise seed 3: texture 65 -> 124 over four
      // columns, 1.54x in the two-peak windows); the windows a peak apart each side of the
      // step see it whole. On lit sides only, as across a bridged dropout: where a line enters
      // a dark band gently (the pot's, at its shoulder's limbs) the pieces inside are too dim
      // to place, and the cut only loses them (realistic pot, seeds 1-30: coverage 92.93 ->
      // 93.08 % with this).
      bool ramp = false;
      if (ramp_ratio > 0 && i >= 3 * w && i + 2 * w < n) {
        const float ramp_before = 0.5f * (p[i - 3 * w].albedo + p[i - 2 * w].albedo);
        const float ramp_after = 0.5f * (p[i + w].albedo + p[i + 2 * w].albedo);
        ramp = std::min(ramp_before, ramp_after) >= kMinValleySideOfBright * bright &&
               std::max(ramp_before, ramp_after) > ramp_ratio * std::min(ramp_before, ramp_after);
      }
      if (dip || ramp || texture_steps(lo, hi, i)) {
        cuts[si].push_back(i);
        i += 2 * w - 1;  // the next steps share these peaks
      }
    }
    // The ends of every piece, closer than 2w peaks to them, where the windows above do not
    // reach. Where a nearer surface hides the rest of a line, the line's last peaks can lie
    // on the nearer surface's image (mixed pixels: blur spreads the line onto it), under its
    // texture; a strip of such peaks between two cuts (the nose's edge) stays on the piece
    // after it, since the next cut must be 2w peaks on (clean head: the one vertex more than
    // 4 mm off at 1280 px, and three of four at 1600 px, 9-17 mm off at the nose's edges and
    // the chin, came from such ends). The end piece, all of it, is compared with the 2w
    // peaks next to it, by the same test; the cut goes where the ratio is largest. Pieces
    // cut off are too short to keep.
    std::vector<int> end_cuts;
    const auto& inner = cuts[si];
    for (size_t k = 0; k <= inner.size(); ++k) {
      const int begin = k == 0 ? 0 : inner[k - 1], end = k == inner.size() ? n : inner[k];
      if (end - begin < 4 * w) continue;
      for (const int dir : {+1, -1}) {
        int best = -1;
        float best_ratio = 1.f;
        for (int len = 1; len < 2 * w; ++len) {
          // The end piece is the first (last) len peaks; the window the 2w peaks after (before).
          const int piece_first = dir > 0 ? begin : end - len, window_first = dir > 0 ? begin + len : end - len - 2 * w;
          const float piece = MeanAlbedo(p, piece_first, piece_first + len - 1);
          const float window = MeanAlbedo(p, window_first, window_first + 2 * w - 1);
          const float lo = std::min(piece, window), hi = std::max(piece, window);
          if (!(lo > 0.f)) continue;
          const int step = dir > 0 ? begin + len : end - len;  // the first peak after the cut
          if (texture_steps(lo, hi, step) && hi / lo > best_ratio) {
            best_ratio = hi / lo;
            best = step;
          }
        }
        if (best >= 0) end_cuts.push_back(best);
      }
    }
    if (!end_cuts.empty()) {
      cuts[si].insert(cuts[si].end(), end_cuts.begin(), end_cuts.end());
      std::sort(cuts[si].begin(), cuts[si].end());
    }
  });
  return SplitAtCuts(std::move(segments), cuts);
}

// Cuts a segment where it runs on, at the same row, through a column where the line just
// above or just below it (or both) ends and a new one begins (an occluding rim that the other
// lines show), and the texture under it steps by min_ratio or more across. At a cheek's outer rim
// the flank's line k + 2 meets the face's line k at the same row: the depth step (15 mm on the
// clean head) shifts the line by two spacings exactly, so the chain runs straight on, but the
// flank lines above and below it end there while the face's begin. Left joined, the long
// segment takes the face's id and pulls the flank's lines one or two ids off. The neighbours
// must be solid lines (8 peaks at 640 px): fragments under noise come and go anywhere.
// At a mouth's corner the lip's line k meets the cheek's line k + 1 at the same row; under
// harsh imaging the lines around it fade there, so the old neighbour may end up to 10 columns
// before the new one begins (or overlap it by 2), and the lip's colour fades over several
// columns off that point: the cut then goes to the texture's steepest step near it. Measured on
// the harsh head, noise seeds 1-6: at 1280 px > 4 mm 0.16-3.53 % -> 0.14-0.33 % (seeds 5 and 6
// had the lips one id off), at 1600 px 0.17-3.66 % -> 0.17-0.68 % (seed 1); at 640 px no
// scene's figures moved by more than 0.04 % (vertices > 4 mm) or 0.6 % (coverage). The search
// reaching max_gap columns past the switch (not 2): realistic head, seeds 1-30, > 4 mm mean
// 0.200 -> 0.190 % (seed 12 0.39 -> 0.15 %, seed 29 0.20 -> 0.13 %; seeds 16 and 26 +0.03);
// realistic tilted plane seed 15 0.38 -> 0.01 %; no other scene at 640 px moved by more than
// 0.06 points; at 1280 px (seeds 1-6) none by more than 0.013.
// Windows are w times those of a 640-pixel photo.
std::vector<Segment> SplitAtOcclusionJunctions(std::vector<Segment> segments, float bright, double min_ratio, int w) {
  const int window = 4 * w, min_neighbour = 8 * w;
  // The old neighbour may end up to 10 columns (at 640 px) before the new one begins, or run on
  // 2 columns past it; a cut moved to the texture's step leaves pieces of 16 peaks at least.
  const int max_gap = 10 * w, max_overlap = 2 * w, min_piece = 16 * w;
  const int num = static_cast<int>(segments.size());
  int width = 0;
  std::vector<int> offset(num + 1, 0);  // peak i of segment s is flat index offset[s] + i
  for (int si = 0; si < num; ++si) {
    width = std::max(width, segments[si].last_u() + 1);
    offset[si + 1] = offset[si] + static_cast<int>(segments[si].peaks.size());
  }
  // The segments just above and below every peak in its column (-1: none), from the peaks
  // bucketed by column and sorted by row.
  const int total = offset[num];
  std::vector<int> segment_of(total), column_start(width + 1, 0);
  for (const Segment& s : segments) {
    for (const LinePeak& p : s.peaks) ++column_start[p.u + 1];
  }
  for (int u = 0; u < width; ++u) column_start[u + 1] += column_start[u];
  std::vector<std::pair<float, int>> by_column(total);  // (row, flat index)
  std::vector<int> fill(column_start.begin(), column_start.end() - 1);
  for (const int si : InFirstRowOrder(segments)) {
    const auto& p = segments[si].peaks;
    for (size_t i = 0; i < p.size(); ++i) {
      const int flat = offset[si] + static_cast<int>(i);
      segment_of[flat] = si;
      by_column[fill[p[i].u]++] = {p[i].v, flat};
    }
  }
  std::vector<int> above(total, -1), below(total, -1);
  for (int u = 0; u < width; ++u) {
    const auto first = by_column.begin() + column_start[u], last = by_column.begin() + column_start[u + 1];
    // Equal rows in the segments' order, as when filled in that order.
    InsertionSort(first, last, [](const auto& x, const auto& y) { return x < y; });
    for (auto it = first; it != last; ++it) {
      if (it != first) above[it->second] = segment_of[(it - 1)->second];
      if (it + 1 != last) below[it->second] = segment_of[(it + 1)->second];
    }
  }
  auto solid = [&](int s) { return s >= 0 && static_cast<int>(segments[s].peaks.size()) >= min_neighbour; };
  // All cuts are found first: the neighbours' extents are read from the segments as they came.
  std::vector<std::vector<int>> cuts(num);
  ForEachSegment(segments.size(), [&](int si) {
    const auto& p = segments[si].peaks;
    const int n = static_cast<int>(p.size());
    if (n >= 2 * window) {
      constexpr float kUnset = std::numeric_limits<float>::quiet_NaN();
      std::vector<std::pair<float, float>> side_levels;  // (lower, higher) texture level around each peak
      std::pair<int, int> columns_searched{-1, -1}, peaks_in_columns{0, 0};  // peaks [first, second)
      std::pair<int, int> searched{-1, -1};  // the peaks of the last steepest-step search
      int steepest_at = -1;                  // and its answer
      const int* a = above.data() + offset[si];
      const int* b = below.data() + offset[si];
      for (int i = window; i + window <= n; ++i) {
        // Neighbours window columns before and after; in between, either may be missing.
        const int a1 = a[i - window], b1 = b[i - window];
        const int a2 = a[i + window - 1], b2 = b[i + window - 1];
        // On one side at least, the old neighbour ends and a new one begins at the rim (within
        // a few columns). Both sides need not: next to a line that runs on through the rim,
        // another often does too (realistic head's right cheek, two adjacent lines).
        auto switches = [&](int old_one, int new_one) {
          if (old_one == new_one || !solid(old_one) || !solid(new_one)) return false;
          const int u_end = segments[old_one].last_u(), u_start = segments[new_one].first_u();
          return u_end < p[i + window - 1].u && u_start > p[i - window].u && u_start >= u_end - 1 - max_overlap &&
                 u_start <= u_end + max_gap;
        };
        const bool above_switches = switches(a1, a2), below_switches = switches(b1, b2);
        if (!above_switches && !below_switches) continue;
        const int u_start = std::min(above_switches ? segments[a2].first_u() : INT32_MAX,
                                     below_switches ? segments[b2].first_u() : INT32_MAX);
        const int u_end = std::max(above_switches ? segments[a1].last_u() : INT32_MIN,
                                   below_switches ? segments[b1].last_u() : INT32_MIN);
        int c = i - window + 1;
        while (c < i + window - 1 && p[c].u < u_start) ++c;
        // The texture's levels before and after peak at (lower, higher), and whether it steps
        // there, on lit surfaces: on a dark patch its noise steps as much.
        // Memoised per peak: the search below runs again for each i of a switch's window.
        auto sides = [&](int at) {
          if (side_levels.empty()) side_levels.assign(n, {kUnset, kUnset});
          auto& levels = side_levels[at];
          if (std::isnan(levels.first)) {
            const float before = MeanAlbedo(p, at - 6 * w, at - 3 * w), after = MeanAlbedo(p, at + 2 * w, at + 5 * w);
            levels = {std::min(before, after), std::max(before, after)};
          }
          return levels;
        };
        auto texture_steps = [&](int at) {
          const auto [lo, hi] = sides(at);
          return lo >= kMinValleySideOfBright * bright && hi >= min_ratio * lo;
        };
        // Where the neighbours end and begin a few columns from the texture's step (at a mouth's
        // corner the lip's colour fades over several columns), the cut goes to the steepest step
        // between them, if both pieces stay long enough to be labelled on their own. A rim that
        // crosses the lines obliquely meets this line up to max_gap columns past the point where
        // its neighbours switch (left cheek, realistic head seed 12: neighbours at u = 201-204,
        // the line's own switch and texture step 93 -> 79 at u = 212).
        if (!texture_steps(c)) {
          const int from_u = std::min(u_end, u_start) - 6 * w, to_u = std::max(u_end, u_start) + max_gap;
          // The peaks searched: within 20w of the window, at columns from_u .. to_u (the
          // peaks' columns increase along the segment). The next i usually searches the same
          // peaks again: their answer is kept.
          if (from_u != columns_searched.first || to_u != columns_searched.second) {
            const auto column_less = [](const LinePeak& q, int u) { return q.u < u; };
            columns_searched = {from_u, to_u};
            peaks_in_columns = {
                static_cast<int>(std::lower_bound(p.begin(), p.end(), from_u, column_less) - p.begin()),
                static_cast<int>(std::lower_bound(p.begin(), p.end(), to_u + 1, column_less) - p.begin())};
          }
          const int k_first = std::max({6 * w, i - window - 20 * w, peaks_in_columns.first});
          const int k_end = std::min({n - 5 * w, i + window + 20 * w, peaks_in_columns.second});
          if (k_first != searched.first || k_end != searched.second) {
            searched = {k_first, k_end};
            float steepest = 0.f;
            steepest_at = -1;
            for (int k = k_first; k < k_end; ++k) {
              const auto [lo, hi] = sides(k);
              const float ratio = hi / std::max(1e-3f, lo);
              if (ratio > steepest) steepest = ratio, steepest_at = k;
            }
          }
          const int at = steepest_at;
          const int prev = cuts[si].empty() ? 0 : cuts[si].back();
          if (at >= 0 && at - prev >= min_piece && n - at >= min_piece) c = at;
          if (!texture_steps(c)) continue;
        }
        cuts[si].push_back(c);
        i = c + window;
      }
    }
  });
  return SplitAtCuts(std::move(segments), cuts);
}

// Least-squares lines over runs of a segment's peaks, each in constant time: prefix sums of u,
// v, u^2 and u v (u relative to the first peak's column).
class PeakLineFits {
 public:
  explicit PeakLineFits(const std::vector<LinePeak>& p) : u0_(p.empty() ? 0 : p[0].u), sums_(p.size() + 1) {
    sums_[0] = {0.0, 0.0, 0.0, 0.0};
    for (size_t i = 0; i < p.size(); ++i) {
      const double u = p[i].u - u0_, v = p[i].v;
      sums_[i + 1] = {sums_[i][0] + u, sums_[i][1] + v, sums_[i][2] + u * u, sums_[i][3] + u * v};
    }
  }
  // Slope of the line fitted to peaks [a, b), rows per column.
  double Slope(int a, int b) const {
    return SlopeFromSums(b - a, sums_[b][0] - sums_[a][0], sums_[b][1] - sums_[a][1], sums_[b][2] - sums_[a][2],
                         sums_[b][3] - sums_[a][3]);
  }
  // Its row at column u.
  double RowAt(int a, int b, int u) const {
    const double m = b - a, su = sums_[b][0] - sums_[a][0], sv = sums_[b][1] - sums_[a][1];
    return sv / m + Slope(a, b) * (u - u0_ - su / m);
  }

 private:
  int u0_;
  std::vector<std::array<double, 4>> sums_;
};

// Cuts a chain where its course bends (the slopes over 5w peaks before and after differ by
// min_bend or more) and the texture under it, on a lit surface, steps by min_ratio across, or
// dips within 3w peaks of the bend into a valley below the line (LinePeak::rim_valley at most
// max_valley_ratio).
// At a cheek's outer rim the face's line behind it emerges at the row where the cheek's line,
// two ids lower, ends; the chain runs on, bending (realistic head, seed 6: slope 0.35 px per
// column on the face, 0.05 on the cheek; texture 93 -> 121), and SplitAtOcclusionJunctions
// misses it when the lines around end or begin too far off. A smooth surface's line bends
// gradually, and a crease (where two surfaces meet without occlusion) cut by mistake costs
// nothing but a segment: both pieces keep the same id. Measured over noise seeds 1-3 on all
// scenes: 0-8 cuts per photo, none on the plane or sphere under clean or realistic imaging.
// Every line crossing such a rim bends, but the texture steps under few of them; the rim's
// shading crease runs across them all (same photo: three adjacent lines bend 0.46-0.65 px per
// column, the texture steps 94 -> 115 under one, and dips to 0.91-0.96 of its sides under the
// two below it, which ran on two ids off).
// At the right cheek's rim the crease often shows along the line's course only: the texture
// under the cheek's line darkens towards the rim and the face's behind it is lighter (116 -> 85
// -> 93 over 12 columns), with no valley below and no step across. Measured on the realistic
// head, noise seeds 1-30: > 4 mm mean 0.242 -> 0.200 % (seed 19 1.04 -> 0.06 %, seed 10 0.52
// -> 0.20 %, seed 7 0.09 -> 0.12 %); harsh head 13.15 -> 12.84 % (seed 10 15.2 -> 5.8 %); no
// other scene at 640 px moved by more than 0.01 points, none at 1280 px (seeds 1-6) or 1600
// px (seeds 1-3). The valley is averaged over 2w + 1 peaks: one peak's texture noise on the dim
// chin at 1280 px dips as deep, and such cuts undid the harsh lips' patch test (seed 3).
// Beyond those: a corner of the course is cut whatever the texture (SegmentOptions::
// min_corner_bend). Before a lit wall, the object's line runs on at its limb into the wall's line
// at the same row, ids apart (clean ball at 640 px, the wall at 900 mm: its line 28 into the
// wall's 52 at both limbs, slopes 0.89 -> 0.00 px per column within two columns). The limb is
// dark, the wall too, so the texture does not step; joined, the long segments' votes tied the
// wall's lines to the ball's, 24 ids off, and 33 % of the mesh's vertices lay more than 4 mm
// off. A sphere's own lines near its limb turn as fast (slopes 1.3 -> 0.8), but gradually: a
// window away the turn is as large, at a corner it is gone.
// Before the smoothing (like the other cuts), on the raw sub-pixel centres.
std::vector<Segment> SplitAtKinks(std::vector<Segment> segments, float bright, double min_ratio, double min_bend,
                                  double max_valley_ratio, double min_corner_bend, int w) {
  const int k = 5 * w;
  // min_ratio or min_bend 0: no texture-step kinks; min_corner_bend 0: no corners.
  const bool texture_kinks = min_ratio > 0 && min_bend > 0, corners = min_corner_bend > 0;
  if (!texture_kinks && !corners) return segments;
  constexpr double kNever = std::numeric_limits<double>::infinity();
  const float min_any_bend =
      static_cast<float>(std::min(texture_kinks ? min_bend : kNever, corners ? min_corner_bend : kNever));
  std::vector<std::vector<int>> all_cuts(segments.size());
  ForEachSegment(segments.size(), [&](int si) {
    const auto& p = segments[si].peaks;
    const int n = static_cast<int>(p.size());
    if (n < 2 * k) return;
    const PeakLineFits fits(p);
    auto slope = [&](int a, int b) { return static_cast<float>(fits.Slope(a, b)); };  // peaks [a, b)
    std::vector<int>& cuts = all_cuts[si];
    auto bend = [&](int i) { return std::abs(slope(i - k, i) - slope(i, i + k)); };
    for (int i = k; i + k <= n; ++i) {
      if (bend(i) < min_any_bend) continue;
      // The sharpest bend of this run.
      int best = i;
      float best_bend = bend(i);
      for (int j = i + 1; j < i + k && j + k <= n; ++j) {
        const float b = bend(j);
        if (b > best_bend) best_bend = b, best = j;
      }
      const float before = MeanAlbedo(p, best - k, best - 1), after = MeanAlbedo(p, best, best + k - 1);
      const float lo = std::min(before, after), hi = std::max(before, after);
      // Or a dark valley of the texture right under the line near the bend: the rim's crease.
      auto crease = [&] {
        for (int j = std::max(0, best - 3 * w); j <= std::min(n - 1, best + 3 * w); ++j) {
          if (p[j].rim_valley <= max_valley_ratio) return true;
        }
        return false;
      };
      // Or the same crease along the line's own course: the near surface darkens towards its
      // rim, the far one behind it is lighter again (the valley's 2w + 1 peaks within 4w of the
      // bend, against the peaks 3w-5w away on either side of it).
      auto crease_along = [&] {
        float valley = std::numeric_limits<float>::max();
        int at = -1;
        for (int j = std::max(0, best - 4 * w); j <= std::min(n - 1, best + 4 * w); ++j) {
          const float level = MeanAlbedo(p, j - w, j + w);
          if (level < valley) valley = level, at = j;
        }
        if (at - 5 * w < 0 || at + 5 * w >= n) return false;
        const float side = std::min(MeanAlbedo(p, at - 5 * w, at - 3 * w), MeanAlbedo(p, at + 3 * w, at + 5 * w));
        return side >= kMinValleySideOfBright * bright && valley <= max_valley_ratio * side;
      };
      // (No texture photo, no levels: no cut.)
      // Or a corner of the course, whatever the texture: the slope turns by min_corner_bend or
      // more within a few columns, and a window away on either side it turns by half as much
      // at most (a line on a smooth surface turns gradually, even at a sphere's limb), on a
      // segment of 4k peaks at least.
      auto corner = [&] {
        // Lines, not fragments: cut into pieces of a few peaks, a fragment's ids are guesses
        // (realistic head, seed 6: an 11-peak fragment at the cheek's rim, cut 6 + 5, its first
        // piece placed two ids off).
        if (!corners || best_bend < min_corner_bend || n < 4 * k) return false;
        float around = 0.f;
        if (best - 2 * k >= 0) around = std::max(around, bend(best - k));
        if (best + 2 * k <= n) around = std::max(around, bend(best + k));
        return around <= 0.5f * best_bend;
      };
      const bool kink = texture_kinks && best_bend >= min_bend && lo > 0.f && lo >= kMinValleySideOfBright * bright &&
                        (hi >= min_ratio * lo || crease() || crease_along());
      if (kink || corner()) {
        cuts.push_back(best);
        i = best + k;
      } else {
        i = best;
      }
    }
  });
  return SplitAtCuts(std::move(segments), all_cuts);
}

// Beyond the paper: a line is cut where its row steps: the lines fitted to the k peaks before
// and after a peak (the one in the step, if the step took a column) meet its column min_step
// apart. On one surface a line bends but does not jump. Where a line fades out, the chain can
// walk on into the next line's continuation a few rows away (harsh pot, noise seed 20: line 41
// into line 42, 3 rows in two columns, and everything below one id off).
std::vector<Segment> SplitAtSteps(std::vector<Segment> segments, double min_step, int w) {
  const int k = 5 * w;
  std::vector<std::vector<int>> all_cuts(segments.size());
  ForEachSegment(segments.size(), [&](int si) {
    const auto& p = segments[si].peaks;
    const int n = static_cast<int>(p.size());
    if (n < 2 * k + 1) return;
    const PeakLineFits fits(p);
    auto row_at = [&](int a, int b, int i) { return fits.RowAt(a, b, p[i].u); };  // peaks [a, b) at peak i
    auto step = [&](int i) { return std::abs(row_at(i - k, i, i) - row_at(i + 1, i + 1 + k, i)); };
    std::vector<int>& cuts = all_cuts[si];
    for (int i = k; i + k < n; ++i) {
      if (step(i) < min_step) continue;
      int best = i;
      double best_step = step(i);
      for (int j = i + 1; j < i + k && j + k < n; ++j) {
        const double s = step(j);
        if (s > best_step) best_step = s, best = j;
      }
      // The peak in the step goes with the side whose line it is nearer.
      const bool with_before = std::abs(p[best].v - row_at(best - k, best, best)) <=
                               std::abs(p[best].v - row_at(best + 1, best + 1 + k, best));
      cuts.push_back(with_before ? best + 1 : best);
      i = best + k;
    }
  });
  return SplitAtCuts(std::move(segments), all_cuts);
}

}  // namespace

std::vector<Segment> GroupIntoSegments(const LinePeaks& peaks, const SegmentOptions& options) {
  options.Check();
  const int width = static_cast<int>(peaks.columns.size());
  // Chains of peak indices (column by column, top first: the peaks' order in peaks.columns),
  // linked through next_in_chain; the segments are copied out once their lengths are known.
  std::vector<const LinePeak*> flat;
  flat.reserve(peaks.Count());
  for (const auto& col : peaks.columns) {
    for (const LinePeak& p : col) flat.push_back(&p);
  }
  std::vector<int> next_in_chain(flat.size(), -1);
  struct Chain {
    int first, last, length;
  };
  std::vector<Chain> chains;
  // open[k]: an open chain whose last peak is at (last_u, last_v).
  struct Open {
    int chain;
    int last_u;
    float last_v;
  };
  std::vector<Open> open, next_open;
  std::vector<int> claimed, best_for_open;  // reused by every column
  for (int u = 0, first_index = 0; u < width; first_index += static_cast<int>(peaks.columns[u].size()), ++u) {
    const auto& col = peaks.columns[u];
    next_open.clear();
    claimed.assign(col.size(), -1);  // open index claiming peak
    best_for_open.assign(open.size(), -1);
    // Each open chain claims its nearest peak; a peak claimed twice goes to the nearer chain.
    // The open chains are sorted by row, as the column's peaks are: the first peak at or below
    // each chain's row only moves down.
    auto it = col.begin();
    for (size_t k = 0; k < open.size(); ++k) {
      const float v = open[k].last_v;
      while (it != col.end() && it->v < v) ++it;
      int best = -1;
      float best_d = static_cast<float>(options.max_row_jump_px);
      for (auto jt : {it, it == col.begin() ? col.end() : it - 1}) {
        if (jt == col.end()) continue;
        const float d = std::abs(jt->v - v);
        if (d <= best_d) {
          best_d = d;
          best = static_cast<int>(jt - col.begin());
        }
      }
      if (best < 0) continue;
      if (claimed[best] >= 0) {
        const float d_prev = std::abs(col[best].v - open[claimed[best]].last_v);
        if (d_prev <= best_d) continue;
        best_for_open[claimed[best]] = -1;
      }
      claimed[best] = static_cast<int>(k);
      best_for_open[k] = best;
    }
    for (size_t k = 0; k < open.size(); ++k) {
      if (best_for_open[k] >= 0) {
        const int index = first_index + best_for_open[k];
        Chain& chain = chains[open[k].chain];
        next_in_chain[chain.last] = index;
        chain.last = index;
        ++chain.length;
        next_open.push_back({open[k].chain, u, flat[index]->v});
      } else if (u - open[k].last_u <= options.max_column_gap) {
        next_open.push_back(open[k]);  // bridge a short dropout of the line
      }
    }
    for (size_t j = 0; j < col.size(); ++j) {
      if (claimed[j] >= 0) continue;
      const int index = first_index + static_cast<int>(j);
      chains.push_back({index, index, 1});
      next_open.push_back({static_cast<int>(chains.size()) - 1, u, col[j].v});
    }
    std::sort(next_open.begin(), next_open.end(),
              [](const Open& a, const Open& b) { return a.last_v < b.last_v; });
    open.swap(next_open);
  }
  // The bright level of the texture under the lines (both texture tests judge lit surfaces),
  // over all peaks: every peak is in one chain.
  const bool texture_tests = options.max_albedo_ratio > 0 || options.min_junction_albedo_ratio > 0;
  const float bright = texture_tests ? BrightAlbedo(flat) : 0.f;
  // Chains too short to keep are not copied out: the texture-edge cuts only shorten them.
  std::vector<Segment> segments;
  for (const Chain& chain : chains) {
    if (chain.length < options.min_segment_length_px) continue;
    Segment& seg = segments.emplace_back();
    seg.peaks.reserve(chain.length);
    for (int i = chain.first; i >= 0; i = next_in_chain[i]) seg.peaks.push_back(*flat[i]);
  }
  if (options.max_albedo_ratio > 0) {
    segments = SplitAtTextureEdges(std::move(segments), bright, options.max_albedo_ratio, options.min_valley_ratio,
                                   options.max_bridged_albedo_ratio, options.max_ramp_albedo_ratio,
                                   options.texture_window_px);
  }
  auto long_enough = [&](const Segment& s) { return static_cast<int>(s.peaks.size()) >= options.min_segment_length_px; };
  segments.erase(std::remove_if(segments.begin(), segments.end(), [&](const Segment& s) { return !long_enough(s); }),
                 segments.end());
  if (options.min_junction_albedo_ratio > 0) {
    // Among the lines that are kept: noise fragments are no rim.
    segments = SplitAtOcclusionJunctions(std::move(segments), bright, options.min_junction_albedo_ratio,
                                         options.texture_window_px);
  }
  if ((options.min_kink_bend > 0 && options.min_junction_albedo_ratio > 0) || options.min_corner_bend > 0) {
    segments = SplitAtKinks(std::move(segments), bright, options.min_junction_albedo_ratio, options.min_kink_bend,
                            options.max_kink_valley_ratio, options.min_corner_bend, options.texture_window_px);
  }
  if (options.min_row_step_px > 0) {
    segments = SplitAtSteps(std::move(segments), options.min_row_step_px, options.texture_window_px);
  }
  std::vector<Segment> kept;
  kept.reserve(segments.size());
  for (Segment& s : segments) {
    if (long_enough(s)) kept.push_back(std::move(s));
  }
  // Each segment on its own: ranges of them on all cores.
  cv::parallel_for_(cv::Range(0, static_cast<int>(kept.size())), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) SmoothAlongSegment(kept[i], options.smoothing_half_window);
  });
  return kept;
}

// ---------------------------------------------------------------- line tracking (beyond the paper)

void LineTrackingOptions::Check() const {
  // The limits leave room for the defaults scaled to photos 20 times 640 px wide (12800 px).
  if (!(max_offset_px > 0 && max_offset_px <= 32) || max_extension_px < 0 || max_extension_px > 4096 ||
      !(max_albedo_ratio == 0 || max_albedo_ratio > 1) || !(min_clearance_px >= 0 && min_clearance_px <= 128) ||
      lookahead_px < 0 || lookahead_px > 256 || along_half_span_px < 0 || along_half_span_px > 64 ||
      max_passed_fragment_px < 0 || max_passed_fragment_px > 4096) {
    ThrowUsage("line tracking options: offset 0-32 px, extension 0-4096 px, albedo ratio 0 or above 1, "
               "clearance 0-128 px, lookahead 0-256 px, span along the line 0-64 px, passed fragments 0-4096 px");
  }
}

namespace {
// What occupies a column besides the faint candidates: the peaks of every segment (with the
// segment's id, kUnlabelled for dropped ones, kFragment for dropped ones that tracking may
// pass), and every peak of the peak test (those of no segment count for the clearance only).
constexpr int kUnlabelled = -1;
constexpr int kFragment = -2;
struct Occupant {
  float v;
  int line_id;
};

// The segments' peaks by column and band of rows in one array (a counting sort: a vector per
// column cost as much as the tracking, and the look ahead reads a few rows of eleven columns at
// every step), plus the lines tracked so far.
class Occupancy {
 public:
  static constexpr int kBandRows = 8;
  Occupancy(const std::vector<Segment>& segments, const LinePeaks& peaks, int width, int height, int max_fragment)
      : peaks_(peaks), bands_(height / kBandRows + 1), first_(static_cast<size_t>(width) * bands_ + 1, 0), added_(width) {
    auto each = [&](auto&& fn) {
      for (const Segment& s : segments) {
        const int id = s.line_id >= 0 ? s.line_id
                       : static_cast<int>(s.peaks.size()) < max_fragment ? kFragment
                                                                         : kUnlabelled;
        for (const LinePeak& p : s.peaks) {
          if (p.u >= 0 && p.u < width) fn(Cell(p.u, p.v), Occupant{p.v, id});
        }
      }
    };
    each([&](int cell, const Occupant&) { ++first_[cell + 1]; });
    for (size_t i = 1; i < first_.size(); ++i) first_[i] += first_[i - 1];
    by_cell_.resize(first_.back());
    std::vector<int> fill(first_.begin(), first_.end() - 1);
    each([&](int cell, const Occupant& o) { by_cell_[fill[cell]++] = o; });
  }
  // Calls fn for every segment's peak in column u within half_window rows of v.
  template <typename Fn>
  void ForEachNear(int u, float v, float half_window, Fn&& fn) const {
    for (int cell = Cell(u, v - half_window), last = Cell(u, v + half_window); cell <= last; ++cell) {
      for (int i = first_[cell]; i < first_[cell + 1]; ++i) {
        if (std::abs(by_cell_[i].v - v) < half_window) fn(by_cell_[i]);
      }
    }
    for (const Occupant& o : added_[u]) {
      if (std::abs(o.v - v) < half_window) fn(o);
    }
  }
  // Whether any peak lies in column u within half_window rows of v: a segment's (a passable
  // fragment's at least same_line_within rows off), or one of no segment at least that far off
  // (closer, it is the tracked line's own peak, which the segments left out).
  bool AnyNear(int u, float v, float half_window, float same_line_within) const {
    bool any = false;
    ForEachNear(u, v, half_window, [&](const Occupant& o) {
      if (!(o.line_id == kFragment && std::abs(o.v - v) < same_line_within)) any = true;
    });
    if (any || u >= static_cast<int>(peaks_.columns.size())) return any;
    const auto& column = peaks_.columns[u];  // sorted by row
    for (auto it = std::lower_bound(column.begin(), column.end(), v - half_window,
                                    [](const LinePeak& p, float row) { return p.v < row; });
         it != column.end() && it->v < v + half_window; ++it) {
      if (std::abs(it->v - v) >= same_line_within) return true;
    }
    return false;
  }
  bool HasLine(int u, int line_id) const {
    auto same = [&](const Occupant& o) { return o.line_id == line_id; };
    return std::any_of(by_cell_.begin() + first_[u * bands_], by_cell_.begin() + first_[(u + 1) * bands_], same) ||
           std::any_of(added_[u].begin(), added_[u].end(), same);
  }
  void Add(int u, float v, int line_id) { added_[u].push_back({v, line_id}); }

 private:
  int Cell(int u, float v) const {
    return u * bands_ + std::clamp(static_cast<int>(std::floor(v / kBandRows)), 0, bands_ - 1);
  }
  const LinePeaks& peaks_;
  const int bands_;
  std::vector<int> first_;  // cell c = u * bands_ + band holds by_cell_[first_[c] .. first_[c + 1])
  std::vector<Occupant> by_cell_;
  std::vector<std::vector<Occupant>> added_;  // tracked peaks, by column
};
}  // namespace

size_t ExtendLabelledLines(std::vector<Segment>& segments, const LinePeaks& peaks, const LineTrackingOptions& options,
                           int smoothing_half_window) {
  options.Check();
  const int width = peaks.unsmoothed.cols;
  if (!options.enabled || peaks.unsmoothed.empty() || options.max_extension_px == 0) return 0;
  Occupancy occupants(segments, peaks, width, peaks.unsmoothed.rows, options.max_passed_fragment_px);
  std::vector<std::vector<float>> taken(width);  // rows of the candidates already tracked
  const float max_offset = static_cast<float>(options.max_offset_px);
  const float clearance = static_cast<float>(options.min_clearance_px);
  // Candidates are found where the course leads only, in rows that also show their neighbours.
  const int reach = static_cast<int>(std::ceil(max_offset + clearance)) + 1;
  // The course is the slope over the line's last peaks: as many as the smoothing window spans.
  const int fit_length = std::max(4, 2 * smoothing_half_window);
  size_t added = 0;
  for (Segment& seg : segments) {
    if (seg.line_id < 0 || static_cast<int>(seg.peaks.size()) < fit_length) continue;
    for (const int dir : {+1, -1}) {
      auto from_end = [&](int i) -> const LinePeak& { return dir > 0 ? seg.peaks[seg.peaks.size() - 1 - i] : seg.peaks[i]; };
      double su = 0, sv = 0, suu = 0, suv = 0, albedo = 0;
      for (int i = 0; i < fit_length; ++i) {
        const LinePeak& p = from_end(i);
        su += p.u;
        sv += p.v;
        suu += static_cast<double>(p.u) * p.u;
        suv += static_cast<double>(p.u) * p.v;
        albedo += p.albedo;
      }
      albedo /= fit_length;
      double slope = SlopeFromSums(fit_length, su, sv, suu, suv);  // rows per column
      float v = from_end(0).v;
      int u = from_end(0).u;
      std::vector<LinePeak> extension;
      for (int step = 0; step < options.max_extension_px; ++step) {
        u += dir;
        if (u < 0 || u >= width) break;
        const float predicted = v + static_cast<float>(slope * dir);
        const int row = static_cast<int>(std::lround(predicted));
        const std::vector<LinePeak> candidates =
            FaintCandidates(peaks, u, row - reach, row + reach + 1, slope, options.along_half_span_px);
        int best = -1;
        float best_offset = max_offset;
        for (size_t j = 0; j < candidates.size(); ++j) {
          const float offset = std::abs(candidates[j].v - predicted);
          const bool is_taken = std::any_of(taken[u].begin(), taken[u].end(),
                                            [&](float t) { return std::abs(t - candidates[j].v) < 0.5f; });
          if (!is_taken && offset < best_offset) {
            best_offset = offset;
            best = static_cast<int>(j);
          }
        }
        if (best < 0) break;
        const LinePeak& next = candidates[best];
        // Crowded: another candidate or peak close by, or this line already in the column.
        bool doubtful = false;
        for (size_t j = 0; j < candidates.size() && !doubtful; ++j) {
          doubtful = static_cast<int>(j) != best && std::abs(candidates[j].v - next.v) < clearance;
        }
        doubtful = doubtful || occupants.AnyNear(u, next.v, clearance, max_offset) || occupants.HasLine(u, seg.line_id);
        // A silhouette: the texture steps.
        if (options.max_albedo_ratio > 0 && albedo > 0 && next.albedo > 0 &&
            (next.albedo > options.max_albedo_ratio * albedo || albedo > options.max_albedo_ratio * next.albedo)) {
          doubtful = true;
        }
        // A junction ahead: another line on this course, or this one at another row.
        for (int d = 1; d <= options.lookahead_px && !doubtful; ++d) {
          const int ua = u + d * dir;
          if (ua < 0 || ua >= width) break;
          const float ahead = next.v + static_cast<float>(slope * d * dir);
          occupants.ForEachNear(ua, ahead, std::max(2 * max_offset, 2 * clearance), [&](const Occupant& o) {
            const float off = std::abs(o.v - ahead);
            if (o.line_id == kFragment && off < max_offset) return;  // more of this line
            if ((o.line_id != seg.line_id && off < 2 * max_offset) ||
                (o.line_id == seg.line_id && off >= 1.5f * max_offset && off < 2 * clearance)) {
              doubtful = true;
            }
          });
        }
        if (doubtful) break;
        taken[u].push_back(next.v);
        // The texture reference follows the line: a limb's shading darkens it slowly, a
        // silhouette steps.
        if (next.albedo > 0) albedo += (next.albedo - albedo) / fit_length;
        extension.push_back(next);
        extension.back().tracked = true;
        // The course follows the line as it bends (a limb curves), slowly against the noise.
        slope = 0.7 * slope + 0.3 * (next.v - v) * dir;
        v = next.v;
      }
      if (extension.empty()) continue;
      added += extension.size();
      const size_t n_before = seg.peaks.size();
      if (dir > 0) {
        seg.peaks.insert(seg.peaks.end(), extension.begin(), extension.end());
      } else {
        seg.peaks.insert(seg.peaks.begin(), extension.rbegin(), extension.rend());
      }
      // The tracked centres smoothed like the rest of the line (over the tracked end and the
      // window before it); the line's own peaks keep theirs.
      const size_t n_end = std::min(seg.peaks.size(), extension.size() + static_cast<size_t>(smoothing_half_window));
      const size_t end_first = dir > 0 ? seg.peaks.size() - n_end : 0;
      Segment smoothed;
      smoothed.peaks.assign(seg.peaks.begin() + end_first, seg.peaks.begin() + end_first + n_end);
      SmoothAlongSegment(smoothed, smoothing_half_window);
      for (size_t i = 0; i < extension.size(); ++i) {
        const size_t j = dir > 0 ? n_before + i : i;
        seg.peaks[j].v = smoothed.peaks[j - end_first].v;
        // Lines tracked later see this one where it now runs.
        occupants.Add(seg.peaks[j].u, seg.peaks[j].v, seg.line_id);
      }
    }
  }
  return added;
}

}  // namespace lasersnap
