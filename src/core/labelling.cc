// Paper section 4.2: labelling segments with line ids (the skeleton algorithm), made robust
// with global consistency.
//
// The paper walks from a reference column (the one crossing most segments), assumes the top-most
// line is visible, numbers the segments there from the top and links extensions and islands by
// interpolation. Here the same idea is cast as a small integer problem that uses every column:
//  1. In every column, two vertically adjacent peaks say "the lower one is n lines below the
//     upper one", with n = round(gap / local line spacing). Each column is one vote. Beyond
//     the paper: across a laser shadow (no laser light on a surface the texture shows lit, in
//     four columns or more) n = 1, since the planes that miss the far surface fall on the
//     occluder; two peaks on either side of a texture edge and closer than a spacing (the
//     silhouette under a nose), or with the dark rim of a nearer surface between them
//     (LinePeak::rim_below), cast no vote; onto a nearer surface's top flank
//     (LinePeak::flank_below), n = 1. Lines never cross: two segments with a solid third one
//     between them along a run of columns are two ids apart at least, whatever else votes.
//  2. Votes between the same two segments are pooled; the relative ids come from a maximum
//     spanning tree grown from the longest segment of the reference column, then from a robust
//     L1 fit over all pooled votes (IRLS), then are refined by weighted majority until stable
//     (a wrong vote across a nose or chin is outvoted by the columns where the same two lines
//     meet on smooth skin). Blocks of segments held by agreeing votes are then shifted by
//     whole ids where that lowers the fit's integer cost (MoveRigidBlocks). Patches of lines
//     whose border votes disagree about their offset (the lips) are dropped (AmbiguousBlocks),
//     and with them what only they linked to the rest (DropUnreachedSegments).
//  3. Segments unconnected to the skeleton (islands) are placed by interpolating the ids of the
//     labelled lines above and below them in every column they span, and kept only when the
//     columns agree (dropped, not guessed).
//  4. Lines never cross: ids must increase downwards in every column; segments that break the
//     order are dropped.
//  5. The top-most labelled line is line 0 (the paper's assumption).
//  6. Beyond the paper, in 3D: short segments are triangulated under their id and compared in
//     depth with the lines around them; they are kept, moved or dropped (CheckSurfaceContinuity).
//  7. Beyond the paper: segments on a dark patch must sit a whole number of lines from the
//     brighter lines around the patch (DropOffLatticeOnDarkPatches).
//  8. Beyond the paper: a fragment whose neighbours' votes agree and disagree with its id about
//     equally is dropped (ContestedFragments).
//  9. Beyond the paper: in a photo that loses lines (a dim laser), ids are kept only where the
//     labelling without the lost-line count, the laser shadows or the near flanks agrees.
#include <algorithm>
#include <array>
#include <cmath>
#include <future>
#include <limits>
#include <map>
#include <memory>
#include <numeric>
#include <optional>
#include <queue>
#include <unordered_map>

#include <Eigen/Sparse>

#include "insertion_sort.h"
#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"
#include "lasersnap/core/reconstruction.h"

namespace lasersnap {

void LabelOptions::Check() const {
  if (min_island_length_px < 1) ThrowUsage("min island length must be at least 1 px");
  if (!(max_spacing_residual > 0.0 && max_spacing_residual < 0.5)) {
    ThrowUsage("max spacing residual must be in (0, 0.5)");
  }
  if (!(max_vote_albedo_ratio == 0.0 || max_vote_albedo_ratio > 1.0)) {
    ThrowUsage("max vote albedo ratio must be 0 (off) or above 1");
  }
  if (!(min_block_attachment >= 0.0 && min_block_attachment < 1e6)) {
    ThrowUsage("min block attachment must be 0 (off) or positive");
  }
  if (!(min_patch_border_agreement >= 0.0 && min_patch_border_agreement <= 1.0)) {
    ThrowUsage("min patch border agreement must be in [0, 1]");
  }
  if (!(depth_edge_step_fraction > 0.0 && depth_edge_step_fraction <= 4.0)) {
    ThrowUsage("depth edge step fraction must be in (0, 4]");
  }
  if (!(min_moved_fragment_coverage >= 0.0 && min_moved_fragment_coverage <= 1.0)) {
    ThrowUsage("min moved fragment coverage must be in [0, 1]");
  }
  if (!(dark_vote_albedo_ratio == 0.0 || dark_vote_albedo_ratio > 1.0)) {
    ThrowUsage("dark vote albedo ratio must be 0 (off) or above 1");
  }
  if (!(dark_patch_albedo_ratio == 0.0 || dark_patch_albedo_ratio > 1.0)) {
    ThrowUsage("dark patch albedo ratio must be 0 (off) or above 1");
  }
  if (!(consensus_lost_line_share >= 0.0 && consensus_lost_line_share <= 1.0)) {
    ThrowUsage("consensus lost-line share must be in [0, 1] (0 = off)");
  }
}

namespace {

constexpr float kShadowVoteWeight = 2.0f;  // a shadow column outweighs two spacing columns
constexpr int kMinShadowColumns = 4;       // fewer flagged columns between two lines are noise
// Fewer columns onto a nearer surface's top flank between two lines are noise (at 640 px; under
// harsh imaging at 1600 px single columns put the lower left face one id off, seed 1).
constexpr int kMinFlankColumnsAt640 = 2;
constexpr int kMaxStep = 6;  // at most this many missing lines between two adjacent peaks
// A line between two others over fewer columns (at 640 px) bounds nothing: under harsh imaging
// a 15-column run between a lip's lines was a piece of the wrong line. Solid: 8 peaks or more.
constexpr int kMinBetweenColumnsAt640 = 16;
constexpr int kMinBetweenPeaksAt640 = 8;
// Segments longer than this (in peaks at 640 px width) are not verified by the depth check.
constexpr int kMaxCheckedLengthAt640 = 80;
// Segments up to this long (per 640 px) are fragments: the depth check verifies them against
// the longer lines, which it trusts.
constexpr int kTrustedLengthAt640 = 24;

struct Entry {
  float v;
  int segment;
  bool shadow_below = false;  // a laser shadow lies between this peak and the next one down
  float albedo = 0.f;         // texture level under the peak, 0 = unknown
  bool rim_below = false;     // a nearer surface's dark rim lies between this peak and the next
  bool flank_below = false;  // the next peak down is on a nearer surface's top flank
  bool dark_below = false;   // step 1 dropped dark-patch peaks between this one and the next
  float prominence = 0.f;    // LinePeak::prominence
};

struct EdgeVotes {
  std::array<float, 2 * kMaxStep + 1> votes{};  // index n + kMaxStep: L_b - L_a = n
  // Columns where a laser shadow separates the two, and what they would vote by spacing.
  int shadow_columns = 0, shadow_sign = 1;
  // Columns where the lower one's peak is on a nearer surface's top flank, a step of one.
  int flank_columns = 0, flank_sign = 1;
  std::array<float, 2 * kMaxStep + 1> shadow_fallback{};
};


struct Neighbour {
  int other;
  int step;       // L_other - L_self
  float weight;
  bool shadow = false;  // the vote comes from a trusted laser shadow (a depth edge)
};

// Photos w times 640 px wide have w times the peaks per line: counts tuned at 640 px scale by w.
int WidthScale(const Rig& rig) { return std::max(1, static_cast<int>(std::lround(rig.camera.image_width / 640.0))); }

// The first peak of a column (sorted by row) at or below row v.
std::vector<Entry>::const_iterator FirstAtOrBelow(const std::vector<Entry>& col, float v) {
  return std::lower_bound(col.begin(), col.end(), v, [](const Entry& e, float row) { return e.v < row; });
}

// Step 1's peaks of a column: all of them, less those on a patch of texture more than `ratio`
// times darker than the column's brightest peak. Dividing by the albedo lifts the noise there
// as much as the line, and under a dim laser their centres sit up to half a spacing off (see
// step 7): a chain of votes through them (bright, dark, dark, bright) miscounts the lines of
// the patch, and every line beyond it moves with the count. Without them the lines on either
// side vote across the patch directly, counting its hidden lines in spacings (the pot's dark
// band, harsh imaging over six seeds, with the cell fill of the spacing below: > 4 mm mean
// 0.32 -> 0.16 %, worst 0.77 -> 0.75 %; with the photos rendered at 2x supersampling instead
// of 3x, the body below the band came out one id off at three seeds: worst 68 -> 0.15 %). The
// patch's own peaks are placed as islands between those lines (step 3) and checked on the
// lattice (step 7); the price is a little of the band (realistic pot coverage 92.6 -> 91.8 %).
// The ratio stays well above a face's lips (about 3x darker than the skin: at 3 the clean
// head's lips came out one id off), whose lines their own votes place.
// A kept peak whose next one down is dropped loses its gap flags: they describe that gap, not
// the one across the patch; it is marked dark_below instead.
const std::vector<Entry>& VotingPeaks(const std::vector<Entry>& column, double ratio, std::vector<Entry>& bright_only) {
  if (ratio <= 0) return column;
  float brightest = 0.f;
  for (const Entry& e : column) brightest = std::max(brightest, e.albedo);
  const float limit = brightest / static_cast<float>(ratio);
  auto dark = [limit](const Entry& e) { return e.albedo > 0.f && e.albedo <= limit; };
  if (std::none_of(column.begin(), column.end(), dark)) return column;
  bright_only.clear();
  for (size_t k = 0; k < column.size(); ++k) {
    if (dark(column[k])) continue;
    bright_only.push_back(column[k]);
    if (k + 1 < column.size() && dark(column[k + 1])) {
      Entry& e = bright_only.back();
      e.shadow_below = e.rim_below = e.flank_below = false;
      e.dark_below = true;
    }
  }
  return bright_only;
}

// Nominal image spacing (px) between line i and i+1 on a fronto-parallel surface at a = 0:
// v_i = cy + fy (d/Z - tan(theta_i)), so v_{i+1} - v_i = fy (tan(theta_i) - tan(theta_{i+1})).
double NominalSpacingPx(const Rig& rig) {
  const auto& angles = rig.raster->elevation_angles_deg;
  if (angles.size() < 2) return 8.0;
  std::vector<double> d;
  for (size_t i = 0; i + 1 < angles.size(); ++i) {
    d.push_back(std::tan(angles[i] * CV_PI / 180) - std::tan(angles[i + 1] * CV_PI / 180));
  }
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  return rig.camera.fy() * d[d.size() / 2];
}


// 6. Surface continuity (beyond the paper). The image rules above see only rows; a fragment
// near a rim or in a dim patch can still sit one or two lines off, which puts it ~Z^2 s / (f d)
// (about 10 mm at 45 cm) in front of or behind the surface its neighbours describe. Each
// segment is triangulated (Eq. 1) under its own id and under ids up to two lines away, and its
// depth in every column is compared with the depth the neighbouring lines predict there: the
// nearest trusted lines above and below, interpolated, or two on one side, extrapolated (at a
// depth edge between the two sides, either side's own prediction). An id agrees in a column
// when it lands within half the depth step between two lines.
//  - Segments longer than kTrustedLength carry the skeleton and are trusted; shorter ones must
//    be vouched for by trusted neighbours (at least kMinAgreeing columns) and become trusted in
//    turn, so a chain of fragments down a rim is verified outward from the solid lines. What no
//    trusted line vouches for is dropped, not guessed: a fragment stack beside a silhouette (a
//    far surface seen past the rim) agrees with itself under one wrong offset.
//  - A segment whose neighbours clearly prefer another id takes it, if they predict its depth
//    in at least min_moved_coverage of its columns: a few columns at one end of a fragment (where
//    it crosses a cheek's outer rim into the face's lines) moved it, it became trusted, and the
//    strip of fragments below it followed it one id off (realistic head, noise seed 5: > 4 mm
//    0.38 -> 0.07 %, ids 99.63 -> 99.94 %; seed 2: 0.30 -> 0.16 %).
//    The move must also hold in the columns that do not interpolate between one line above
//    and one below with a line between them missing (direct_moves_only): a missing line there
//    is hidden, most often by a rim, and the two lines may lie on two surfaces whose depths the
//    interpolation mixes. Realistic head, seeds 1-30: mean > 4 mm 0.120 -> 0.115 % (seed 18
//    0.128 -> 0.071 %), none worse; at 1280 and 1600 px (seeds 1-6) the realistic heads'
//    means 0.086 -> 0.075 % and 0.163 -> 0.087 %, the harsh ones' 0.226 -> 0.211 % and
//    0.312 -> 0.261 %; every other scene unchanged.
// Depths use the pinhole model without undistortion: neighbours a few pixels apart share the
// distortion, and only their difference matters.
// Returns the number of segments moved to another id (the caller re-checks the line order).
int CheckSurfaceContinuity(const std::vector<Segment>& segments,
                           const std::vector<std::vector<Entry>>& columns, const Rig& rig, int top,
                           bool use_flanks, double min_moved_coverage, double edge_step_fraction,
                           bool direct_moves_only, bool extrapolate_across_rims, std::vector<int>& label,
                           std::vector<char>& labelled) {
  int moved = 0;
  const RasterParams& raster = *rig.raster;
  const int num_lines = static_cast<int>(raster.elevation_angles_deg.size());
  std::vector<double> tan_theta(num_lines);
  for (int i = 0; i < num_lines; ++i) tan_theta[i] = std::tan(raster.elevation_angles_deg[i] * CV_PI / 180.0);
  const double fy = rig.camera.fy(), cy = rig.camera.cy();
  auto depth = [&](float v, int id) {  // Eq. (1)
    return RasterDepthFromTanMm((v - cy) / fy, tan_theta[id], raster.baseline_d_mm, raster.offset_a_mm);
  };
  constexpr int kMaxOffset = 2;
  // Lengths in peaks at 640 px width; larger photos have proportionally more peaks per line,
  // and vote with every scale-th peak so that the counts (and the time) stay those of 640 px.
  const int scale = WidthScale(rig);
  const int kMaxCheckedLength = kMaxCheckedLengthAt640 * scale;  // longer segments are only ever trusted
  const int kTrustedLength = kTrustedLengthAt640 * scale;
  constexpr int kMinAgreeing = 3;
  const int num_segments = static_cast<int>(segments.size());
  auto length = [&](int s) { return static_cast<int>(segments[s].peaks.size()); };
  std::vector<char> trusted(num_segments);
  for (int s = 0; s < num_segments; ++s) trusted[s] = labelled[s] && length(s) > kTrustedLength;

  struct Votes {
    std::array<int, 2 * kMaxOffset + 1> agree{};  // index k + kMaxOffset: id + k agrees
    int columns = 0;                                // columns with a prediction
    int edge_columns = 0;                           // columns where a depth edge cut the search
    // The same, without the columns whose prediction interpolates between one line above and
    // one below with a line between them missing (see the fragments' moves).
    std::array<int, 2 * kMaxOffset + 1> agree_direct{};
    int direct_columns = 0;
  };
  // cut_at_rims: nor across a nearer surface's dark rim (LinePeak::rim_below).
  auto vote = [&](int s, bool cut_at_rims) {
    Votes votes;
    const int id = label[s] - top;
    struct Near {
      float v = 0.f;
      int id = -1;
      double z = 0.0;
    };
    auto usable = [&](const Entry& e, Near& n) {
      if (e.segment == s || !trusted[e.segment]) return false;
      n.id = label[e.segment] - top;
      // Only near lines: the surface between p and a line many rows away may bend.
      if (n.id < 0 || n.id >= num_lines || std::abs(n.id - id) > 3) return false;
      n.v = e.v;
      n.z = depth(e.v, n.id);
      return true;
    };
    auto along = [](const Near& a, const Near& b, float v) { return a.z + (b.z - a.z) * (v - a.v) / (b.v - a.v); };
    const auto& peaks = segments[s].peaks;
    for (size_t i = 0; i < peaks.size(); i += scale) {
      const LinePeak& p = peaks[i];
      const auto& col = columns[p.u];
      // p's depth under the ids around its own, each computed once.
      std::array<double, 2 * kMaxOffset + 3> z_row;
      std::array<char, 2 * kMaxOffset + 3> z_known{};
      const int z_base = id - kMaxOffset - 1;
      auto depth_here = [&](int line) {
        const int k = line - z_base;
        if (k < 0 || k >= static_cast<int>(z_row.size())) return depth(p.v, line);
        if (!z_known[k]) {
          z_row[k] = depth(p.v, line);
          z_known[k] = 1;
        }
        return z_row[k];
      };
      // The two nearest trusted peaks above p in its column, and below.
      std::array<Near, 2> above{}, below{};
      int num_above = 0, num_below = 0;
      const auto first_below = FirstAtOrBelow(col, p.v);
      // Not across a nearer surface's top flank: the surfaces either side are not one.
      auto is_edge = [&](const Entry& e) { return (use_flanks && e.flank_below) || (cut_at_rims && e.rim_below); };
      bool cut = false;
      // Whether a nearer surface's rim or a laser shadow lies between p and the nearest
      // trusted peak above it (below it).
      bool hidden_above = false, hidden_below = false;
      for (auto it = first_below; it != col.begin() && num_above < 2;) {
        --it;
        if (is_edge(*it)) { cut = true; break; }
        if (num_above == 0 && (it->rim_below || it->shadow_below)) hidden_above = true;
        if (usable(*it, above[num_above])) ++num_above;
      }
      for (auto it = first_below; it != col.end() && num_below < 2; ++it) {
        if (it->v > p.v && usable(*it, below[num_below])) ++num_below;
        if (it->v >= p.v && is_edge(*it)) { cut = true; break; }
        if (num_below == 0 && it->v >= p.v && (it->rim_below || it->shadow_below)) hidden_below = true;
      }
      // Extrapolated from one side only, across such a gap, the prediction continues the far
      // surface into the near one's place: the face's two lines above the top of a nose put a
      // fragment of the nose's line 21 where the face's line 23 would run (harsh head, noise
      // seed 3). With neighbours on both sides the depth edge test below sees the step.
      if (!extrapolate_across_rims && ((num_below == 0 && num_above == 2 && hidden_above) ||
                                       (num_above == 0 && num_below == 2 && hidden_below))) {
        continue;
      }
      votes.edge_columns += cut;
      // Locally planar across the lines: linear in the row between the neighbours above and
      // below, else extrapolated from two on one side (a receding surface, like the lower half
      // of a ball, changes depth steadily from line to line; one neighbour alone would pull
      // p's id toward its own depth).
      double z_expected;
      if (num_above >= 1 && num_below >= 1) z_expected = along(above[0], below[0], p.v);
      else if (num_above == 2) z_expected = along(above[1], above[0], p.v);
      else if (num_below == 2) z_expected = along(below[0], below[1], p.v);
      else continue;
      // A depth edge between the neighbours (the underside of a nose above the face): when
      // each side's own prediction (extrapolated from two lines, or one line's depth) differs
      // from the other side's by more than half a line's depth step, p lies on one of the two
      // surfaces, and an id agrees when it fits either side. The interpolation across the edge
      // puts p on neither: it moved the nose's lowest lines one id down on the clean head.
      // Half a step, not a whole one: below a cheek's lower rim the face behind lies about
      // 6-8 mm farther than the cheek (a line step is ~9 mm at 42 cm); the midpoint between the
      // two sides was nearer the id above, and fragments of the face's line just below the rim
      // were moved one id up (realistic head, noise seeds 14 and 20: > 4 mm 0.219 -> 0.146 %,
      // 0.287 -> 0.157 %; seeds 1-30, mean 0.131 -> 0.120 %, none worse; every other scene
      // and preset within 0.01 points).
      double z_other = 0.0;
      bool edge = false;
      if (num_above >= 1 && num_below >= 1 && num_above + num_below >= 3) {
        const double z_above = num_above == 2 ? along(above[1], above[0], p.v) : above[0].z;
        const double z_below = num_below == 2 ? along(below[0], below[1], p.v) : below[0].z;
        const int i0 = std::clamp(id, 0, num_lines - 2);
        const double line_step = std::abs(depth_here(i0 + 1) - depth_here(i0));
        if (std::abs(z_above - z_below) > edge_step_fraction * line_step) {
          edge = true;
          z_expected = z_above;
          z_other = z_below;
        }
      }
      const int above_id = num_above ? above[0].id : -1, below_id = num_below ? below[0].id : num_lines;
      const bool across_hidden = num_above == 1 && num_below == 1 && below_id - above_id >= 3;
      bool any = false;
      for (int k = -kMaxOffset; k <= kMaxOffset; ++k) {
        const int i = id + k;
        if (i < 0 || i >= num_lines || i <= above_id || i >= below_id) continue;  // lines never cross
        any = true;
        const double z = depth_here(i);
        const double step = std::abs(depth_here(i + 1 < num_lines ? i + 1 : i - 1) - z);
        if (std::abs(z - z_expected) < 0.5 * step || (edge && std::abs(z - z_other) < 0.5 * step)) {
          ++votes.agree[k + kMaxOffset];
          if (!across_hidden) ++votes.agree_direct[k + kMaxOffset];
        }
      }
      votes.columns += any;
      if (!across_hidden) votes.direct_columns += any;
    }
    return votes;
  };
  auto best_offset = [&](const Votes& votes) {
    int best = kMaxOffset;
    for (int k = 0; k < 2 * kMaxOffset + 1; ++k) {
      if (votes.agree[k] > votes.agree[best]) best = k;
    }
    return best - kMaxOffset;
  };

  // Whether the columns clearly prefer offset k to the segment's own id: k agrees in 3 columns
  // at least and in 60 % of them, the own id in a quarter at most.
  auto prefers = [&](const std::array<int, 2 * kMaxOffset + 1>& agree, int columns, int k) {
    const int best = agree[k + kMaxOffset];
    return best >= kMinAgreeing && best >= 0.6 * columns && agree[kMaxOffset] <= 0.25 * columns;
  };

  // Fragments, verified outward from the trusted lines.
  for (bool changed = true; changed;) {
    changed = false;
    for (int s = 0; s < num_segments; ++s) {
      if (!labelled[s] || trusted[s]) continue;
      const Votes votes = vote(s, false);
      const int k = best_offset(votes);
      const int own = votes.agree[kMaxOffset], best = votes.agree[k + kMaxOffset];
      if (own >= kMinAgreeing && own >= best) {
        trusted[s] = true;
        changed = true;
      } else if (k != 0 && prefers(votes.agree, votes.columns, k) &&
                 votes.columns >= min_moved_coverage * ((length(s) + scale - 1) / scale) &&
                 (!direct_moves_only || prefers(votes.agree_direct, votes.direct_columns, k))) {
        label[s] += k;
        trusted[s] = true;
        changed = true;
        ++moved;
      }
    }
  }
  for (int s = 0; s < num_segments; ++s) {
    if (!trusted[s]) labelled[s] = false;
  }
  // Longer segments: moved when their neighbours clearly prefer another id, dropped when no id
  // reconciles them with their neighbours. Their depths are not predicted across a nearer
  // surface's dark rim either: the upper lip's top line (realistic head, noise seed 23, 25
  // peaks) has the lip's rim above it in half its columns and its top flank in the others; the
  // lip's lines below, extrapolated, put it one id lower and moved it (> 4 mm 0.61 -> 0.16 %).
  // Realistic head, seeds 1-30: mean 0.146 -> 0.131 %; no other photo moved by more than 0.02
  // points. Not for the fragments: cut there too, fewer are vouched for, and the harsh ball,
  // pot and head lose 0.4-1.5 points of coverage.
  for (int s = 0; s < num_segments; ++s) {
    if (!labelled[s] || length(s) <= kTrustedLength || length(s) > kMaxCheckedLength) continue;
    trusted[s] = false;  // not its own witness
    const Votes votes = vote(s, true);
    trusted[s] = true;
    if (votes.columns < 4) continue;
    // Below a flank in most columns (the top line of a lip): the columns left to predict from
    // are its ends, where the flank fades into the surface around; they do not outvote the gap.
    if (votes.edge_columns >= votes.columns) continue;
    const int k = best_offset(votes);
    const int own = votes.agree[kMaxOffset], best = votes.agree[k + kMaxOffset];
    if (k != 0 && best >= 0.6 * votes.columns && own <= 0.25 * votes.columns) {
      label[s] += k;
      ++moved;
    } else if (best < 0.2 * votes.columns) {
      labelled[s] = false;
      trusted[s] = false;
    }
  }
  return moved;
}

// Two labelled segments of one component: their votes can be weighed against their labels.
bool Comparable(const std::vector<int>& label, const std::vector<int>& component, int a, int b) {
  return label[a] != INT32_MIN && label[b] != INT32_MIN && component[a] == component[b];
}

// The labels agree with a's vote to nb (L_other - L_a = step).
bool Satisfied(const std::vector<int>& label, const std::vector<int>& component, int a, const Neighbour& nb) {
  return Comparable(label, component, a, nb.other) && label[nb.other] - label[a] == nb.step;
}

// Union-find over the votes for which joins(a, neighbour) holds (each vote once). Returns each
// segment's block (a root index).
template <typename Joins>
std::vector<int> BlockRoots(const std::vector<std::vector<Neighbour>>& graph, Joins&& joins) {
  const int n = static_cast<int>(graph.size());
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];  // path halving
    return x;
  };
  for (int a = 0; a < n; ++a) {
    for (const Neighbour& nb : graph[a]) {
      if (nb.other > a && joins(a, nb)) parent[find(a)] = find(nb.other);
    }
  }
  for (int a = 0; a < n; ++a) parent[a] = find(a);
  return parent;
}

// Blocks of segments held together by agreeing votes: the votes of weight >= min_weight that
// the labels satisfy. Rigid blocks take kRigidWeight, strong votes only.
constexpr float kRigidWeight = 3.0f;
std::vector<int> AgreeingBlockRoots(const std::vector<std::vector<Neighbour>>& graph, const std::vector<int>& component,
                                    const std::vector<int>& label, float min_weight) {
  return BlockRoots(graph, [&](int a, const Neighbour& nb) {
    return nb.weight >= min_weight && Satisfied(label, component, a, nb);
  });
}

// Integer polish of the robust fit (beyond the paper). The IRLS minimises sum_e w_e |L_b - L_a
// - n_e| over real labels; rounding can leave a whole block of lines (say the lower half of a
// nose, held together by long agreeing votes) one id off when the L1 optimum is flat between
// two integers, and the per-segment majority below cannot move a block. Here blocks are the
// segments joined by satisfied votes of at least kRigidWeight; each block is shifted by the
// whole number (up to +-2) that lowers the integer cost most, one move at a time, until no
// move lowers it. Measured on the realistic head at a cut where this happened: cost 259.6 as
// rounded, 256.7 with the lower nose one id up, where its true ids are.
void MoveRigidBlocks(const std::vector<std::vector<Neighbour>>& graph, const std::vector<int>& component,
                     std::vector<int>& label) {
  constexpr int kMaxShift = 2;
  constexpr int kMaxMoves = 64;
  const int n = static_cast<int>(graph.size());
  for (int move = 0; move < kMaxMoves; ++move) {
    const std::vector<int> block = AgreeingBlockRoots(graph, component, label, kRigidWeight);
    // Cost change of shifting each block by d: only the votes that leave the block change.
    std::unordered_map<int, std::array<double, 2 * kMaxShift + 1>> delta;
    std::unordered_map<int, int> block_size;
    for (int a = 0; a < n; ++a) {
      if (label[a] == INT32_MIN) continue;
      const int ra = block[a];
      ++block_size[ra];
      auto& d = delta[ra];
      for (const Neighbour& nb : graph[a]) {
        if (!Comparable(label, component, a, nb.other) || block[nb.other] == ra) continue;
        // Vote L_other - L_a = step; shifting a's block by s changes the residual by -s.
        const int res = label[nb.other] - label[a] - nb.step;
        for (int k = 0; k <= 2 * kMaxShift; ++k) {
          const int shift = k - kMaxShift;
          d[k] += nb.weight * (std::abs(res - shift) - std::abs(res));
        }
      }
    }
    // The block whose best shift lowers the cost most; the largest block stays put (it anchors
    // the numbering; a whole component shifted changes no vote), ties leave things as they are.
    int best_block = -1, best_shift = 0;
    double best_gain = 1e-6;
    int anchor = -1;
    for (const auto& [root, size] : block_size) {
      if (anchor < 0 || size > block_size[anchor] || (size == block_size[anchor] && root < anchor)) anchor = root;
    }
    for (const auto& [root, d] : delta) {
      if (root == anchor) continue;
      for (int k = 0; k <= 2 * kMaxShift; ++k) {
        if (k == kMaxShift) continue;
        if (-d[k] > best_gain || (-d[k] == best_gain && best_block >= 0 && root < best_block)) {
          best_gain = -d[k];
          best_block = root;
          best_shift = k - kMaxShift;
        }
      }
    }
    if (best_block < 0) return;
    for (int a = 0; a < n; ++a) {
      if (label[a] != INT32_MIN && block[a] == best_block) label[a] += best_shift;
    }
  }
}

// The segments of groups (segment -> its group's root) that do not hold the anchor, whose
// satisfied votes to other groups weigh less than min_attachment, and whose root passes
// big_enough: 2b and 2b' below.
template <typename BigEnough>
std::vector<char> WeaklyAttachedGroups(const std::vector<std::vector<Neighbour>>& graph, const std::vector<int>& component,
                                       const std::vector<int>& label, const std::vector<int>& group, int anchor_segment,
                                       double min_attachment, BigEnough&& big_enough) {
  const int n = static_cast<int>(graph.size());
  std::vector<char> weak(n, 0);
  std::vector<double> attachment(n, 0.0);
  for (int a = 0; a < n; ++a) {
    for (const Neighbour& nb : graph[a]) {
      if (group[nb.other] != group[a] && Satisfied(label, component, a, nb)) attachment[group[a]] += nb.weight;
    }
  }
  const int anchor = group[anchor_segment];
  for (int a = 0; a < n; ++a) {
    const int r = group[a];
    if (r != anchor && label[a] != INT32_MIN && component[a] == component[anchor_segment] &&
        attachment[r] < min_attachment && big_enough(r)) {
      weak[a] = 1;
    }
  }
  return weak;
}

// 2b. Weakly attached blocks (beyond the paper). Blocks of segments joined by satisfied votes of
// weight >= 3 (as in MoveRigidBlocks) hold their relative ids firmly; a block's id offset against
// the rest of the skeleton comes from the votes that leave it. When those agreeing votes weigh
// less than min_attachment (a column of one-step gap weighs 1) and the block has a segment too
// long for the depth check (which verifies only shorter ones), its ids are a guess: its segments
// are returned, to be dropped. Measured on the clean head: the lips (five lines, 470 peaks, ids
// one too high) hang on two columns where a line hides under the lower lip and the gap counts
// one step for two; dropping them: > 4 mm 4.4 -> 2.2 %, ids 95.7 -> 98.0 %, coverage 93.8 ->
// 91.2 %. No other scene or preset changes (seeds 1-6 for the realistic and harsh heads and pots).
std::vector<char> WeaklyAttachedBlocks(const std::vector<std::vector<Neighbour>>& graph, const std::vector<int>& component,
                                       const std::vector<int>& label, const std::vector<Segment>& segments, int anchor_segment,
                                       double min_attachment, int min_longest) {
  const int n = static_cast<int>(graph.size());
  if (min_attachment <= 0) return std::vector<char>(n, 0);
  const std::vector<int> block = AgreeingBlockRoots(graph, component, label, kRigidWeight);
  std::vector<int> longest(n, 0);
  for (int a = 0; a < n; ++a) {
    longest[block[a]] = std::max(longest[block[a]], static_cast<int>(segments[a].peaks.size()));
  }
  return WeaklyAttachedGroups(graph, component, label, block, anchor_segment, min_attachment,
                              [&](int root) { return longest[root] > min_longest; });
}

// 2b'. Weakly attached regions (beyond the paper). The same test on regions: the segments
// joined by any satisfied vote of weight >= 1 (a column with a one-step gap, or more). A block
// of short lines with a protrusion's shift (the nose under harsh imaging) can hold its ids
// among its own fragments, which share its offset and count as the block's attachment in 2b,
// while the region of them all hangs on the face by a few columns of gaps of three to five
// lines (weights 0.2-0.3). The depth check does not catch it: the region's longer lines vouch
// for its fragments. Regions of min_peaks or more that do not hold the anchor and whose
// satisfied votes to the rest weigh less than min_attachment are returned, to be dropped.
// Measured over noise seeds 1-30: the harsh head's mean > 4 mm 13.09 -> 12.89 % (seed 4 15.8
// -> 12.6 %, its nose; seed 29 19.2 -> 17.4 %; seed 13 17.3 -> 17.7 % the worst loss), the harsh
// pot's 0.153 -> 0.140 %; no realistic or clean photo, and none at 1280 or 1600 px (seeds 1-6),
// moved by more than 0.01 points.
std::vector<char> WeaklyAttachedRegions(const std::vector<std::vector<Neighbour>>& graph, const std::vector<int>& component,
                                        const std::vector<int>& label, const std::vector<Segment>& segments,
                                        int anchor_segment, double min_attachment, int min_peaks) {
  const int n = static_cast<int>(graph.size());
  if (min_attachment <= 0) return std::vector<char>(n, 0);
  const std::vector<int> region = AgreeingBlockRoots(graph, component, label, 1.0f);
  std::vector<int> peaks(n, 0);
  for (int a = 0; a < n; ++a) {
    if (label[a] != INT32_MIN) peaks[region[a]] += static_cast<int>(segments[a].peaks.size());
  }
  return WeaklyAttachedGroups(graph, component, label, region, anchor_segment, min_attachment,
                              [&](int root) { return peaks[root] >= min_peaks; });
}

// 2d. Segments the skeleton no longer reaches (beyond the paper). The ids of the skeleton come
// from chains of votes; where the blocks dropped by 2b and 2c (a weakly attached block, an
// ambiguous patch) were the only links between a region and the rest, the region's ids came
// through them and are a guess as well. Labelled segments that no chain of agreeing votes among
// the labelled ones links to the anchor (the reference column's longest segment) are unlabelled:
// dropped, or placed as islands by step 3 if the lines around them agree. Measured on the harsh
// head, the lower face hung on a dropped patch of the lips: seed 2 > 4 mm 7.4 -> 0.05 %, seed 8
// 15.7 -> 8.6 %; no other scene, preset or seed of 1-30 (1-20 for the harsh head; 1280 px seeds
// 1-3, 1600 px seeds 1-6) moved, but for one harsh ball's coverage (-0.3 points). Done before
// the order check (step 4): what that check drops leaves right ids unlinked (the realistic
// nose, whose top line crosses the face's at its flank, is linked through that line only).
void DropUnreachedSegments(const std::vector<std::vector<Neighbour>>& graph, const std::vector<int>& component,
                           const std::vector<int>& label, int anchor_segment, std::vector<char>& labelled) {
  if (!labelled[anchor_segment]) return;
  const std::vector<int> block = BlockRoots(graph, [&](int a, const Neighbour& nb) {
    return labelled[a] && labelled[nb.other] && Satisfied(label, component, a, nb);
  });
  const int n = static_cast<int>(graph.size());
  for (int a = 0; a < n; ++a) {
    if (block[a] != block[anchor_segment]) labelled[a] = 0;
  }
}

constexpr float kPatchWeight = 10.0f;
constexpr int kMinPatchPeaksAt640 = 60;
// Each segment's patch (a root index): the segments joined by votes of `weight` per 640 px
// (w: WidthScale), shadows left out; 2c (kPatchWeight) and 5b (kTopPatchWeight).
std::vector<int> PatchRoots(const std::vector<std::vector<Neighbour>>& graph, const std::vector<int>& component,
                            const std::vector<int>& label, int w, float weight = kPatchWeight) {
  return BlockRoots(graph, [&](int a, const Neighbour& nb) {
    return !nb.shadow && nb.weight >= weight * w && Comparable(label, component, a, nb.other);
  });
}
// 5b's patches (DropPatchesAboveTheTop, where the weight is explained).
constexpr float kTopPatchWeight = 0.5f * kPatchWeight;

// Step 5's choice of the top-most line: the lowest label with real extent (a few short specks
// of noise above the raster must not shift every id by one), one of whose segments spans half
// the minimum extent at least, and, where seen_clear is given, seen clear of anything above it
// (seen_clear: label -> the peaks with that room of its segments seen clear, see
// TopMostVisibleLine) in half the minimum extent of columns. INT32_MAX when none qualifies.
int TopMostLine(const std::vector<Segment>& segments, const std::vector<int>& label, const std::vector<char>& labelled,
                int min_extent, const std::map<int, int>* seen_clear = nullptr) {
  std::map<int, int> extent;   // label -> number of peaks
  std::map<int, int> longest;  // label -> peaks of its longest segment
  for (size_t s = 0; s < segments.size(); ++s) {
    if (!labelled[s]) continue;
    const int n = static_cast<int>(segments[s].peaks.size());
    extent[label[s]] += n;
    longest[label[s]] = std::max(longest[label[s]], n);
  }
  if (extent.empty()) return INT32_MAX;
  // Real extent: a quarter of the median line's. With seen_clear, of the median line's longest
  // segment: a wall behind the object shows lines across the whole photo, and the object's own
  // top lines (a pot's neck, 116-152 peaks at 640 px) fell short of a quarter of the wall's
  // 640-peak ones.
  std::vector<int> extents;
  for (const auto& [l, n] : extent) extents.push_back(seen_clear ? longest[l] : n);
  std::nth_element(extents.begin(), extents.begin() + extents.size() / 2, extents.end());
  const int needed = std::max(min_extent, extents[extents.size() / 2] / 4);
  for (const auto& [l, n] : extent) {
    if (n < needed || 2 * longest[l] < min_extent) continue;
    if (seen_clear) {
      const auto it = seen_clear->find(l);
      if (it == seen_clear->end() || 2 * it->second < min_extent) continue;
    }
    return l;
  }
  return INT32_MAX;
}

// 5. The top-most line (beyond the paper's rule, which takes the top-most visible line): the
// lowest label seen with room above it, where the photo shows the rows up to two line spacings
// above the peak and no line in them. A line along the photo's top edge may have lines above it
// outside the photo, and one with a line just above it is not the top. Behind an object that
// does not fill the view, a lit wall shows lines up to the photo's top edge (lines 0-11 fall
// above the photo at 900 mm): its top line was taken for line 0, and every id of the object
// came out twelve off. Ball, head and pot before a grey wall (albedo 0.3 at 900 mm instead of
// the scenes' black velvet), > 4 mm, noise seeds 1-6 at 640 px: realistic ball 100 -> 0.23 %,
// pot 67 -> 0.07 %, head 17 -> 0.15 % (a seed at 100 %); clean ball 100 -> 0.15 %; seeds 1-2 at
// 1280 px: 100 -> 0.04-0.14 % for all but the realistic head (1.9 %) and the clean pot (see
// kMinOcclusionInversion). No photo of the scenes before black velvet changes (640 px seeds
// 1-10, 1280 px seeds 1-3, every scene and preset).
// Falls back to TopMostLine's rule where no line qualifies (line 0 near the top edge).
// Only segments of patches (patch: each segment's root, 5b's joins) that hold kMinTopPatchShare of
// the labelled peaks count: before a dim wall (albedo 0.1) its lines break into fragments, and a
// patch of a few of them in the object's frame, near the photo's top edge, was seen clear (the
// realistic ball at seed 1: a patch of 1.5 % of the peaks at row 17, 11 lines above the ball's
// top line, taken for line 0: 100 % of the vertices off). The harsh pot's neck, cut off from
// its body by the dark band, is a third of its peaks.
constexpr double kMinTopPatchShare = 0.05;
// Nor do ghosts of the top line: JPEG codes the red channel's colour at half resolution in
// blocks of 16 rows, and a bright line's ringing spreads through its block, above the line
// (where no line above hides it) a faint copy 5-8 px higher, as long as the line. Before a grey
// wall the threshold fell to its floor and the harsh pot's (seed 5) passed as line 0:
// prominence 8-11 against the real top line's 60. Every id came out one too high.
constexpr float kMaxGhostProminence = 0.3f;
constexpr double kGhostReachSpacings = 1.5;
int TopMostVisibleLine(const std::vector<Segment>& segments, const std::vector<std::vector<Entry>>& columns,
                       const std::vector<int>& label, const std::vector<char>& labelled, int min_extent,
                       double spacing_px, int min_line_peaks, const std::vector<int>& patch) {
  const float room = static_cast<float>(2.0 * spacing_px);
  // Ghosts first: peaks that stand out less than kMaxGhostProminence of the peak next below
  // them, within kGhostReachSpacings line spacings, in half their segment's columns.
  const float ghost_reach = static_cast<float>(kGhostReachSpacings * spacing_px);
  std::vector<int> faint_peaks(segments.size(), 0);
  for (const std::vector<Entry>& col : columns) {
    for (size_t k = 0; k + 1 < col.size(); ++k) {
      const Entry &e = col[k], &below = col[k + 1];
      faint_peaks[e.segment] += below.v - e.v <= ghost_reach && e.prominence < kMaxGhostProminence * below.prominence;
    }
  }
  const auto ghost = [&](int s) { return 2 * faint_peaks[s] >= static_cast<int>(segments[s].peaks.size()); };
  std::vector<int> clear_peaks(segments.size(), 0);
  for (const std::vector<Entry>& col : columns) {
    // The nearest peak above of a labelled segment, or of a dropped one longer than a fragment
    // (a dropped line is still a line; a speck of noise is not), ghosts left out.
    float above = -std::numeric_limits<float>::infinity();
    for (const Entry& e : col) {
      if (ghost(e.segment)) continue;
      if (!labelled[e.segment]) {
        if (static_cast<int>(segments[e.segment].peaks.size()) > min_line_peaks) above = e.v;
        continue;
      }
      if (e.v >= room && e.v - above > room) ++clear_peaks[e.segment];
      above = e.v;
    }
  }
  std::vector<long> patch_peaks(segments.size(), 0);  // labelled peaks per patch
  long all_peaks = 0;
  for (size_t s = 0; s < segments.size(); ++s) {
    if (!labelled[s]) continue;
    patch_peaks[patch[s]] += static_cast<long>(segments[s].peaks.size());
    all_peaks += static_cast<long>(segments[s].peaks.size());
  }
  // A segment is seen clear where half its peaks are: the lines of a wall behind an object end
  // raggedly at its contour, with a few columns clear above each end.
  std::map<int, int> seen_clear;
  for (size_t s = 0; s < segments.size(); ++s) {
    if (!labelled[s] || static_cast<double>(patch_peaks[patch[s]]) < kMinTopPatchShare * static_cast<double>(all_peaks)) {
      continue;
    }
    if (2 * clear_peaks[s] >= static_cast<int>(segments[s].peaks.size())) seen_clear[label[s]] += clear_peaks[s];
  }
  const int top = TopMostLine(segments, label, labelled, min_extent, &seen_clear);
  return top != INT32_MAX ? top : TopMostLine(segments, label, labelled, min_extent);
}

// 2c. Ambiguous blocks (beyond the paper). A patch of surface whose lines overlap each other
// over many columns (votes of weight >= kPatchWeight per 640 px, shadows left out: a shadow is
// a depth edge between two surfaces) holds its relative ids firmly; its offset against the
// rest comes from the votes that leave it, across its borders. Where those disagree among
// themselves, the offset is a guess: at a protrusion the gap to the surface around counts its
// parallax as lines (the upper lip's top: two steps for one), or hides lines under its rim.
// Measured over noise seeds 1-6: under realistic imaging no patch of 60 peaks or more on any
// scene falls below 86 % (before the flank votes of step 1, the lips' patch had 25-79 % and was
// one or two ids off at five seeds). Under harsh imaging the lips fall below at seed 2 (252
// peaks; dropped, the head's > 4 mm 10.2 -> 7.5 %) and at 1280 px at seed 3 (1002 peaks;
// 3.7 -> 0.4 %); so does one right patch of 257 peaks on the harsh pot at seed 4 (69 %;
// coverage 51.5 -> 47.6 %). Patches below min_agreement are returned, to be dropped, not
// guessed; none that hold the top-most lines are.
std::vector<char> AmbiguousBlocks(const std::vector<std::vector<Neighbour>>& graph, const std::vector<int>& component,
                                  const std::vector<int>& label, const std::vector<Segment>& segments,
                                  const std::vector<char>& labelled, int anchor_segment, double min_agreement,
                                  int min_top_extent, int w) {
  const int n = static_cast<int>(graph.size());
  std::vector<char> ambiguous(n, 0);
  if (min_agreement <= 0) return ambiguous;
  const std::vector<int> block = PatchRoots(graph, component, label, w);
  std::vector<double> border(n, 0.0), agreeing(n, 0.0);
  std::vector<int> peaks(n, 0);
  for (int a = 0; a < n; ++a) {
    if (label[a] == INT32_MIN) continue;
    const int ra = block[a];
    peaks[ra] += static_cast<int>(segments[a].peaks.size());
    for (const Neighbour& nb : graph[a]) {
      if (block[nb.other] == ra || !Comparable(label, component, a, nb.other)) continue;
      border[ra] += nb.weight;
      if (Satisfied(label, component, a, nb)) agreeing[ra] += nb.weight;
    }
  }
  // Patches on the top-most lines stay: without their peaks step 5 could take the next line
  // for line 0 and shift every id.
  constexpr int kTopLines = 3;
  const int top = TopMostLine(segments, label, labelled, min_top_extent);
  std::vector<char> holds_top(n, 0);
  for (int a = 0; a < n; ++a) {
    if (labelled[a] && label[a] < top + kTopLines) holds_top[block[a]] = 1;
  }
  const int anchor = block[anchor_segment];
  for (int a = 0; a < n; ++a) {
    const int ra = block[a];
    if (ra != anchor && !holds_top[ra] && label[a] != INT32_MIN && component[a] == component[anchor_segment] &&
        peaks[ra] >= kMinPatchPeaksAt640 * w && border[ra] > 0 && agreeing[ra] < min_agreement * border[ra]) {
      ambiguous[a] = 1;
    }
  }
  return ambiguous;
}

// 5b. Patches that reach above line 0 (beyond the paper). A patch (segments joined by votes of
// kTopPatchWeight per 640 px; see below) is one surface whose lines hold their relative ids; where
// a tenth of its peaks, and half the top line's minimum extent, lie on lines above the top-most
// line, its offset against the rest is impossible and its ids are a guess: all of it is
// dropped (the anchor's patch stays). Before a lit wall the wall's lines hang on the object by a
// few columns at its contour with the wrong offset (25 ids on the realistic ball), and came out
// as a sheet at wrong depths inside the working volume: a fifth to half of the mesh's vertices
// more than 4 mm off. Grey wall, every vertex, > 4 mm, seeds 1-6 at 640 px: realistic head
// 5.3 -> 0.14 %, pot 26.9 -> 0.06 %, ball 28.6 -> 7.3 % (its wall's patch holds no line above
// the top at two seeds); seeds 1-2 at 1280 px: clean head 49 -> 0.03 %, ball 33 -> 0, realistic
// pot 54 -> 0.09 %, head 47 -> 1.7 %, harsh head 24 -> 0.5 %, pot 39 -> 10 %, ball 27 -> 6 %,
// realistic ball 33 -> 26 %. Any share: the harsh pot (seed 10, black velvet) lost 12 points
// of coverage to a right patch with one fragment above the top; with a tenth no black-velvet
// photo changes (640 px seeds 1-10, 1280 px seeds 1-3, every scene and preset).
constexpr double kMinShareAboveTheTop = 0.1;
// The patches here are joined by votes of half 2c's weight (kTopPatchWeight): under harsh
// imaging at 1280 px the wall's lines break into fragments joined by votes of 6-15, so its
// lower patches, without a line above the top, stayed in the ball's frame (ball, pot and head before a grey wall at
// 1280 px, every vertex > 4 mm: harsh ball 11.8 -> 0.04 % at seed 1 and 0.68 -> 0 at seed 2,
// harsh pot 19.9 -> 0.02 %, harsh head 1.04 -> 0.06 %); the wall's votes with the object are
// 0.2-1.7. No black-velvet photo changes (640 px seeds 1-10 and the realistic head, ball and
// pot at seeds 11-30, 1280 px seeds 1-3), nor any before the wall at 640 px (seeds 1-6).
// block: each segment's patch (PatchRoots with kTopPatchWeight).
void DropPatchesAboveTheTop(const std::vector<int>& block, const std::vector<int>& label,
                            const std::vector<Segment>& segments, int anchor_segment, int top, int min_top_extent,
                            std::vector<char>& labelled) {
  const int n = static_cast<int>(block.size());
  std::vector<int> above(n, 0), all(n, 0);  // per patch: peaks of its labelled segments above line 0, all
  for (int a = 0; a < n; ++a) {
    if (!labelled[a]) continue;
    all[block[a]] += static_cast<int>(segments[a].peaks.size());
    if (label[a] < top) above[block[a]] += static_cast<int>(segments[a].peaks.size());
  }
  const int anchor = block[anchor_segment];
  for (int a = 0; a < n; ++a) {
    const int r = block[a];
    if (r != anchor && 2 * above[r] >= min_top_extent && above[r] >= kMinShareAboveTheTop * all[r]) labelled[a] = 0;
  }
}

// 7. Dark patches (beyond the paper). Dividing the laser photo by the albedo (line extraction)
// lifts the noise on a dark patch as much as the line; under a dim laser, noise and JPEG
// quantisation there make peaks that run smoothly for tens of columns but sit between two
// lines (measured on the pot's dark band under harsh imaging: up to half a spacing off;
// without the JPEG round trip the same peaks sit on their lines). They vote consistently with
// each other, and the depth check accepts them when their neighbours are such peaks too;
// whatever id they get, they are up to half a line step (~5 mm) off. A peak whose texture is
// more than `ratio` times darker than that of the nearest labelled peaks above and below it in
// its column is compared with those brighter lines, outside the patch: interpolated between
// them, its id must come out within max_spacing_residual of a whole number. Segments that miss
// in at least half of the (three or more) columns checked are dropped, not guessed. Peaks of
// real lines on a dark patch pass (they sit on the lattice of lines), and peaks between lines
// on bright surfaces are not checked (their gaps are measured well enough by steps 1-6).
struct EndCut {
  int segment;
  int first_u, last_u;  // the columns of the segment's peaks to cut off
};
std::vector<EndCut> DropOffLatticeOnDarkPatches(const std::vector<std::vector<Entry>>& columns, const std::vector<int>& label,
                                                double ratio, double max_residual, bool one_sided, bool cut_ends,
                                                std::vector<char>& labelled) {
  const size_t num_segments = labelled.size();
  std::vector<std::vector<std::pair<int, bool>>> verdicts(num_segments);  // (column, miss) of checked peaks
  for (size_t u = 0; u < columns.size(); ++u) {
    const auto& col = columns[u];
    // Most peaks lie on bright surfaces with nothing `ratio` times brighter in their column.
    float brightest = 0.f;
    for (const Entry& e : col) {
      if (labelled[e.segment]) brightest = std::max(brightest, e.albedo);
    }
    for (size_t i = 0; i < col.size(); ++i) {
      const Entry& p = col[i];
      if (!labelled[p.segment] || p.albedo <= 0.f || brightest < ratio * p.albedo) continue;
      // The nearest brighter labelled peak from index `from` (exclusive) up (-1) or down (+1).
      auto next_brighter = [&](size_t from, int dir) -> const Entry* {
        for (size_t j = from; dir < 0 ? j-- > 0 : ++j < col.size();) {
          if (labelled[col[j].segment] && col[j].albedo >= ratio * p.albedo) return &col[j];
        }
        return nullptr;
      };
      const Entry* above = next_brighter(i, -1);
      const Entry* below = next_brighter(i, +1);
      double x;  // the peak's id as the brighter lines around it place it
      if (above && below) {
        const int la = label[above->segment], lb = label[below->segment];
        if (lb - la < 2) continue;  // no line fits between them; the order check handles that
        x = la + (p.v - above->v) / (below->v - above->v) * (lb - la);
      } else if (above || below) {
        // At the patch's edge (the pot's dark band runs out past the neck's silhouette) only one
        // side has brighter lines: the peak must sit a whole number of their spacings (from the
        // two nearest there) from the nearer one. Within three spacings; further out the
        // surface may bend. Measured on the realistic pot at noise seed 6: a segment running
        // along a row of the band crossed two sloping lines and was checked only where lines
        // lay on both sides (> 4 mm 0.56 -> 0.07 %); harsh pot, seed 4: 0.83 -> 0.19 %.
        if (!one_sided) continue;
        const int dir = above ? -1 : +1;
        const Entry* nearest = above ? above : below;
        const Entry* beyond = next_brighter(static_cast<size_t>(nearest - col.data()), dir);
        if (!beyond) continue;
        const int lines_between = std::abs(label[beyond->segment] - label[nearest->segment]);
        if (lines_between < 1) continue;
        const double steps = std::abs(p.v - nearest->v) / (std::abs(beyond->v - nearest->v) / lines_between);
        if (steps > 3.0) continue;
        x = label[nearest->segment] - dir * steps;
      } else {
        continue;
      }
      verdicts[p.segment].push_back({static_cast<int>(u), std::abs(x - label[p.segment]) > max_residual});
    }
  }
  constexpr size_t kMinChecked = 3;
  std::vector<EndCut> cuts;
  for (size_t s = 0; s < num_segments; ++s) {
    const auto& v = verdicts[s];  // in column order
    if (!labelled[s] || v.size() < kMinChecked) continue;
    const size_t misses = static_cast<size_t>(std::count_if(v.begin(), v.end(), [](const auto& c) { return c.second; }));
    if (2 * misses >= v.size()) {
      labelled[s] = false;
      continue;
    }
    // Passed, but the checked peaks at one end all miss (three or more): the segment runs off
    // its line there, along a row of the patch across the sloping lines (the pot's dark band
    // at noise seed 5: 13 of 57 peaks, 5-11 mm off). That end is cut off, unlabelled; a passing
    // peak lies between the two ends, so the segment keeps some.
    if (!cut_ends) continue;
    size_t head = 0, tail = 0;
    while (v[head].second) ++head;
    while (v[v.size() - 1 - tail].second) ++tail;
    if (head >= kMinChecked) cuts.push_back({static_cast<int>(s), INT32_MIN, v[head - 1].first});
    if (tail >= kMinChecked) cuts.push_back({static_cast<int>(s), v[v.size() - tail].first, INT32_MAX});
  }
  return cuts;
}

// 8. Contested fragments (beyond the paper). A fragment's votes to its labelled neighbours
// normally agree with its id, or the depth check moved it to where they do. Where those that
// agree and those that disagree weigh about the same, both of 5 columns or more, its id is a
// guess and it is dropped. Realistic head, noise seed 10 (held out until then): a piece of line
// 49 on the lower lip, at the row where line 51 runs on the face beside the lip, voted one
// step above line 52 below the lip (11 columns: lines 50 and 51 hide behind the lip) and one
// step below line 48 (9 columns); it was labelled 51, 16 mm off: > 4 mm 0.201 -> 0.129 %. Seeds
// 1-30: no other head moved by more than 0.01 points and seed 14 lost 0.04 points of
// coverage, the ball at seed 24 0.14 points; at 1280 px the realistic head at seed 3 went
// 0.163 -> 0.136 % and the harsh ball at seed 5 lost 0.4 points of coverage. Fragments all of
// whose votes disagree are kept: at the ball's receding lower rim the depth check rightly put
// fragments two ids apart where every gap between them, squeezed, looked like one step.
std::vector<char> ContestedFragments(const std::vector<std::vector<Neighbour>>& graph, const std::vector<int>& label,
                                     const std::vector<char>& labelled, const std::vector<Segment>& segments,
                                     int max_length) {
  constexpr double kMinSideWeight = 5.0, kMinDisagreeing = 8.0, kMinDisagreeingShare = 0.8;
  std::vector<char> contested(segments.size(), 0);
  for (size_t s = 0; s < graph.size() && s < segments.size(); ++s) {
    if (!labelled[s] || static_cast<int>(segments[s].peaks.size()) > max_length) continue;
    double agree = 0.0, disagree = 0.0;
    for (const Neighbour& nb : graph[s]) {
      if (!labelled[nb.other]) continue;
      (label[nb.other] - label[s] == nb.step ? agree : disagree) += nb.weight;
    }
    contested[s] = agree >= kMinSideWeight && disagree >= kMinDisagreeing && disagree >= kMinDisagreeingShare * agree;
  }
  return contested;
}

// Column index: peaks of every column, top first. Counted first: each column's vector is
// allocated once.
std::vector<std::vector<Entry>> ColumnIndex(const std::vector<Segment>& segments, int width) {
  std::vector<std::vector<Entry>> columns(width);
  {
    std::vector<int> counts(width, 0);
    for (const Segment& s : segments) {
      for (const LinePeak& p : s.peaks) ++counts[p.u];
    }
    for (int u = 0; u < width; ++u) columns[u].reserve(counts[u]);
  }
  // Filled in InFirstRowOrder (the sort cost 0.5 ms at 1280 px in the segments' own order);
  // equal rows stay in the segments' index order, as before.
  for (const int si : InFirstRowOrder(segments)) {
    for (const LinePeak& p : segments[si].peaks) {
      Entry& e = columns[p.u].emplace_back(Entry{p.v, si, p.shadow_below, p.albedo, p.rim_below, p.flank_below});
      e.prominence = p.prominence;
    }
  }
  for (auto& c : columns) {
    InsertionSort(c.begin(), c.end(),
                  [](const Entry& a, const Entry& b) { return a.v < b.v || (a.v == b.v && a.segment < b.segment); });
  }
  return columns;
}

// Step 1's local line spacing (px): the median of the single-step gaps in 32 px cells, the rig's
// nominal spacing where a cell has too few. Tilted surfaces stretch or squeeze the spacing,
// hence local. columns: each column's peaks, top first.
class LineSpacing {
 public:
  LineSpacing(const std::vector<std::vector<Entry>>& columns, const std::vector<Segment>& segments, const Rig& rig,
              const LabelOptions& options)
      : max_spacing_residual_(options.max_spacing_residual) {
    const int width = static_cast<int>(columns.size());
    const double nominal = NominalSpacingPx(rig);
    int height = 0;
    for (const Segment& s : segments) {
      for (const LinePeak& p : s.peaks) height = std::max(height, static_cast<int>(p.v) + 1);
    }
    cells_x_ = width / kCell + 1;
    cells_y_ = height / kCell + 1;
    const int cells_x = cells_x_, cells_y = cells_y_;
    // The single-step gaps of every cell in one array (counted first, then filled): a vector per
    // cell grown a gap at a time cost more than the medians.
    const size_t num_cells = static_cast<size_t>(cells_x) * cells_y;
    std::vector<int> cell_first(num_cells + 1, 0);
    auto each_gap = [&](auto&& fn) {
      for (int u = 0; u < width; ++u) {
        const auto& c = columns[u];
        for (size_t k = 0; k + 1 < c.size(); ++k) {
          const float gap = c[k + 1].v - c[k].v;
          if (gap > 0.6 * nominal && gap < 1.45 * nominal) {
            const int cy = static_cast<int>(0.5f * (c[k].v + c[k + 1].v)) / kCell;
            fn(static_cast<size_t>(cy) * cells_x + u / kCell, gap);
          }
        }
      }
    };
    each_gap([&](size_t cell, float) { ++cell_first[cell + 1]; });
    for (size_t i = 0; i < num_cells; ++i) cell_first[i + 1] += cell_first[i];
    std::vector<float> gaps(cell_first.back());
    {
      std::vector<int> fill(cell_first.begin(), cell_first.end() - 1);
      each_gap([&](size_t cell, float gap) { gaps[fill[cell]++] = gap; });
    }
    auto cell_count = [&](size_t i) { return static_cast<size_t>(cell_first[i + 1] - cell_first[i]); };
    constexpr size_t kMinCellGaps = 8;
    std::vector<float> cell_spacing(num_cells, static_cast<float>(nominal));
    for (size_t i = 0; i < num_cells; ++i) {
      const size_t count = cell_count(i);
      if (count >= kMinCellGaps) {
        const auto first = gaps.begin() + cell_first[i];
        std::nth_element(first, first + count / 2, first + count);
        cell_spacing[i] = first[count / 2];
      }
    }
    // The median spacing of the measured cells around cell (cx, cy), itself left out; 0 when
    // fewer than min_cells are measured.
    std::vector<float> around;
    auto neighbours_median = [&](int cx, int cy, size_t min_cells) {
      around.clear();
      for (int y = std::max(0, cy - 1); y <= std::min(cells_y - 1, cy + 1); ++y) {
        for (int x = std::max(0, cx - 1); x <= std::min(cells_x - 1, cx + 1); ++x) {
          const size_t j = static_cast<size_t>(y) * cells_x + x;
          if ((x != cx || y != cy) && cell_count(j) >= kMinCellGaps) around.push_back(cell_spacing[j]);
        }
      }
      if (around.empty() || around.size() < min_cells) return 0.f;
      std::nth_element(around.begin(), around.begin() + around.size() / 2, around.end());
      return around[around.size() / 2];
    };
    // Where a receding rim loses every other line (the lower left of the ball), a cell can hold
    // only two-step gaps, and its median is twice the spacing: every gap there then counts one
    // step, and a line hung on them comes out one id off (the ball, realistic, noise seed 4:
    // > 4 mm 0.46 %). The spacing changes smoothly over a surface (it depends on the surface's
    // slope, not its depth), so a cell measuring 1.7-2.3 times the median of three or more
    // measured neighbours takes half its own.
    if (options.halve_doubled_spacing) {
      std::vector<float> halved = cell_spacing;
      for (int cy = 0; cy < cells_y; ++cy) {
        for (int cx = 0; cx < cells_x; ++cx) {
          const size_t i = static_cast<size_t>(cy) * cells_x + cx;
          if (cell_count(i) < kMinCellGaps) continue;
          const float median = neighbours_median(cx, cy, 3);
          if (median <= 0.f) continue;
          const float ratio = cell_spacing[i] / median;
          if (ratio > 1.7f && ratio < 2.3f) halved[i] = 0.5f * cell_spacing[i];
        }
      }
      cell_spacing = std::move(halved);
    }
    // A cell with too few single-step gaps of its own (a dark band's dim lines, a fragmented rim)
    // takes the median of its measured neighbours, for the same reason; the rig's nominal spacing
    // only where none is measured. On the pot's shoulder (8 px between lines, nominal 5.8) the
    // nominal spacing counted a gap of one line as two above the dark band (harsh imaging, seeds
    // 1-6, photos rendered at 2x supersampling: worst > 4 mm 3.6 % without this, 0.15 % with it;
    // at 3x, the harsh ball's mean 0.11 -> 0.01 %).
    {
      std::vector<float> filled = cell_spacing;
      for (int cy = 0; cy < cells_y; ++cy) {
        for (int cx = 0; cx < cells_x; ++cx) {
          const size_t i = static_cast<size_t>(cy) * cells_x + cx;
          if (cell_count(i) >= kMinCellGaps) continue;
          const float median = neighbours_median(cx, cy, 1);
          if (median > 0.f) filled[i] = median;
        }
      }
      cell_spacing = std::move(filled);
    }
    cell_spacing_ = std::move(cell_spacing);
  }
  // The spacing around pixel (u, v).
  float At(int u, float v) const {
    const int cx = std::clamp(u / kCell, 0, cells_x_ - 1);
    const int cy = std::clamp(static_cast<int>(v) / kCell, 0, cells_y_ - 1);
    return cell_spacing_[static_cast<size_t>(cy) * cells_x_ + cx];
  }
  // Number of line steps a vertical gap in column u spans, or 0 when it is ambiguous.
  int StepsForGap(int u, float v_top, float v_bottom) const {
    const float unit = At(u, 0.5f * (v_top + v_bottom));
    const double r = (v_bottom - v_top) / unit;
    if (!(r >= 0.5 && r < kMaxStep + 0.5)) return 0;
    const int n = static_cast<int>(r + 0.5);  // lround: r is positive (the column is sorted)
    // Allowed residual shrinks in absolute terms as gaps grow: relative error of the unit adds up.
    if (std::abs(r - n) > max_spacing_residual_) return 0;
    return n;
  }

 private:
  static constexpr int kCell = 32;
  double max_spacing_residual_;
  int cells_x_ = 1, cells_y_ = 1;
  std::vector<float> cell_spacing_;
};

// Step 1's votes, pooled per pair of segments (a < b). A segment meets a handful of others, so
// each finds its pairs in a short list of its own: cheaper than hashing the pair in every column.
struct PooledVotes {
  std::vector<EdgeVotes> edges;
  std::vector<std::pair<int, int>> edge_ends;
  std::vector<std::vector<std::pair<int, int>>> edges_of;  // a -> (b, edge index)
  explicit PooledVotes(int num_segments) : edges_of(num_segments) {}
  // The index of a's edge to b (a < b), -1 when they have none yet.
  int Find(int a, int b) const {
    for (const auto& [other, index] : edges_of[a]) {
      if (other == b) return index;
    }
    return -1;
  }
  EdgeVotes& Get(int a, int b) {
    if (const int index = Find(a, b); index >= 0) return edges[index];
    edges_of[a].push_back({b, static_cast<int>(edges.size())});
    edge_ends.push_back({a, b});
    return edges.emplace_back();
  }
};

// 1. Votes from every column. Counts the lit gaps of one spacing and of several (lines lost)
// for step 9.
PooledVotes CountColumnVotes(const std::vector<std::vector<Entry>>& columns, const LineSpacing& spacing,
                             const LabelOptions& options, int num_segments, long* single_step_gaps_out,
                             long* lost_line_gaps_out) {
  PooledVotes pooled(num_segments);
  const int width = static_cast<int>(columns.size());
  auto spacing_at = [&](int u, float v) { return spacing.At(u, v); };
  auto steps_for_gap = [&](int u, float v_top, float v_bottom) { return spacing.StepsForGap(u, v_top, v_bottom); };
  auto edge = [&](int a, int b) -> EdgeVotes& { return pooled.Get(a, b); };
  std::vector<Entry> bright_only;
  long single_step_gaps = 0, lost_line_gaps = 0;
  for (int u = 0; u < width; ++u) {
    const std::vector<Entry>& c = VotingPeaks(columns[u], options.dark_vote_albedo_ratio, bright_only);
    for (size_t k = 0; k + 1 < c.size(); ++k) {
      int n = steps_for_gap(u, c[k].v, c[k + 1].v);
      // Step 9's measure: lit gaps of one spacing against those of several (lines lost).
      if (n >= 1 && !c[k].rim_below && !c[k].shadow_below) {
        if (n == 1) ++single_step_gaps;
        else if (!c[k].dark_below) ++lost_line_gaps;
      }
      // Squeezed spacing (a surface seen at a grazing angle, like the rim of a ball) falls
      // outside the cell estimate; there the gap is judged against its two neighbours in the
      // column: equal to both is one step, twice both is two.
      if (k >= 1 && k + 2 < c.size()) {
        const float prev = c[k].v - c[k - 1].v, next = c[k + 2].v - c[k + 1].v;
        const float gap = c[k + 1].v - c[k].v, mean = 0.5f * (prev + next);
        const float cell = spacing_at(u, 0.5f * (c[k].v + c[k + 1].v));
        if (std::abs(prev - next) < 0.2f * mean && mean < 0.75f * cell && mean > 1.8f) {
          if (std::abs(gap - mean) < 0.2f * mean) n = 1;
          else if (std::abs(gap - 2 * mean) < 0.3f * mean) n = 2;
        } else if (gap > 1.5f * cell && prev > 0.5f * cell && prev < 1.5f * cell && next > 0.5f * cell &&
                   next < 1.5f * cell) {
          // A wide gap (a dark band hid several lines): count it in the spacing of the lines
          // just above and below it, which may differ from the cell's.
          const double r = gap / mean;
          const int m = static_cast<int>(std::lround(r));
          n = (m >= 1 && m <= kMaxStep && std::abs(r - m) <= options.max_spacing_residual) ? m : 0;
        }
      }
      if (!options.count_lost_lines_on_lit_surfaces && n >= 2 && !c[k].dark_below) n = 0;
      float weight = n > 0 ? 1.0f / n : 0.f;
      // Two peaks on either side of a texture edge are likely on two surfaces, one hiding the
      // other (the underside of a nose, dark in the texture, above the lit lip): the gap
      // between them says nothing about how many lines the nearer one hides.
      const float albedo_lo = std::min(c[k].albedo, c[k + 1].albedo);
      const float albedo_hi = std::max(c[k].albedo, c[k + 1].albedo);
      // (Only where the two lines look like neighbours, closer than a spacing and a bit: wider
      // gaps at a texture edge are dark patches, and their votes count the hidden lines.)
      if (options.max_vote_albedo_ratio > 0 && albedo_lo > 0 && albedo_hi > options.max_vote_albedo_ratio * albedo_lo &&
          c[k + 1].v - c[k].v < 1.2f * spacing_at(u, 0.5f * (c[k].v + c[k + 1].v))) {
        n = 0;
      }
      // Across a laser shadow the id steps by one: the planes that miss the far surface fall
      // on the occluder, whose top the camera (on the other side of the source) sees. Counting
      // the shadow in line spacings would put the occluder's lines one or two ids too far.
      const bool shadow = c[k].shadow_below && options.use_laser_shadows && c[k].segment != c[k + 1].segment;
      // Across the rim of a nearer surface (its underside or flank, dark in the texture photo)
      // the gap hides an unknown number of lines: no vote. Measured on the realistic head over
      // six noise seeds (ids 72.9-90.7 % -> 94.4-95.6 %): without it the lower face came out
      // one id off through the lips and cheek flanks at seed 2, the nose two ids off at seed 3.
      if (c[k].rim_below && !shadow) n = 0;
      // Onto a nearer surface's top flank (LinePeak::flank_below) nothing is hidden, but the
      // gap holds the flank's parallax: counted in spacings it says two for one. Between one
      // and two spacings the step is one (two would put the flank behind the surface above);
      // wider gaps may hide a line lost on the grazing flank: no vote. Weighed as a shadow.
      // Like a shadow, trusted along a run of columns only. (Off, the flank is a rim: no vote.)
      if (c[k].flank_below && !shadow) {
        const float r = (c[k + 1].v - c[k].v) / spacing_at(u, 0.5f * (c[k].v + c[k + 1].v));
        const int a = c[k].segment, b = c[k + 1].segment;
        if (options.use_near_flanks && r > 1.0f && r < 2.0f && a != b) {
          EdgeVotes& ev = edge(std::min(a, b), std::max(a, b));
          ++ev.flank_columns;
          ev.flank_sign = a < b ? 1 : -1;  // the upper peak's segment is the lower index: +1
        }
        continue;
      }
      if (n == 0 && !shadow) continue;
      int a = c[k].segment, b = c[k + 1].segment;
      const int sign = a < b ? 1 : -1;
      if (a > b) std::swap(a, b);
      if (a == b) continue;
      if (shadow) {
        // Decided once all columns are in: a shadow is trusted only along a run of columns.
        EdgeVotes& ev = edge(a, b);
        ++ev.shadow_columns;
        ev.shadow_sign = sign;  // the upper peak's segment is a: L_b - L_a = +1, else -1
        if (n != 0) ev.shadow_fallback[sign * n + kMaxStep] += weight;
        continue;
      }
      const int signed_n = sign * n;
      // Gaps of several lines are weaker evidence than a gap of one.
      edge(a, b).votes[signed_n + kMaxStep] += weight;
    }
  }
  *single_step_gaps_out = single_step_gaps;
  *lost_line_gaps_out = lost_line_gaps;
  return pooled;
}

// Lines never cross: where a solid third segment lies between two in a run of columns, the
// lower one is two ids below the upper one at least, and what votes for less cannot hold,
// though it is counted elsewhere along them. The realistic head's upper lip, noise seed 9:
// a laser shadow between the line over the lip and the lip's lower line voted a step of one
// over 9 columns, but the lip's top flank holds a line between them over 61 others (the one
// the shadow's columns lose on the grazing flank); the lips came out one id off (> 4 mm
// 1.44 -> 0.10 %). Realistic head, seeds 1-30: mean 0.190 -> 0.146 %, no other realistic
// photo moved; clean and 1280 px (seeds 1-6) unchanged; at 1600 px (seeds 1-3) the clean
// head keeps its upper lip (coverage 87.7 -> 91.4 %, RMS 0.140 -> 0.135 mm); the harsh
// head 12.84 -> 13.14 %: its chin, dropped with the lips' patch at seeds 8 and 29, links to
// its wrong upper face through a right vote instead (8.6 -> 19.7 %, 12.6 -> 19.2 %), while
// seeds 15, 16 and 19 gain 2-3 points.
void BoundByLinesBetween(PooledVotes& pooled, const std::vector<std::vector<Entry>>& columns,
                         const std::vector<Segment>& segments, const Rig& rig) {
  const int width = static_cast<int>(columns.size());
  std::vector<EdgeVotes>& edges = pooled.edges;
  auto find_edge = [&](int a, int b) { return pooled.Find(a, b); };
  const int scale = WidthScale(rig);
  // Per edge: the columns with a solid segment between its two, and which of them is above
  // there (+1: the lower index; 0: none yet; seen both ways, the count is spoilt).
  std::vector<int> between(edges.size(), 0), upper_sign(edges.size(), 0);
  for (int u = 0; u < width; ++u) {
    const std::vector<Entry>& c = columns[u];
    for (size_t k = 0; k + 2 < c.size(); ++k) {
      const int up = c[k].segment, mid = c[k + 1].segment, down = c[k + 2].segment;
      if (up == down || up == mid || mid == down) continue;
      if (static_cast<int>(segments[mid].peaks.size()) < kMinBetweenPeaksAt640 * scale) continue;
      const int a = std::min(up, down), b = std::max(up, down), sign = up == a ? 1 : -1;
      const int index = find_edge(a, b);
      if (index < 0) continue;
      if (upper_sign[index] == 0) upper_sign[index] = sign;
      between[index] = upper_sign[index] == sign && between[index] >= 0 ? between[index] + 1 : -1;
    }
  }
  for (size_t e = 0; e < edges.size(); ++e) {
    if (between[e] < kMinBetweenColumnsAt640 * scale) continue;
    EdgeVotes& ev = edges[e];
    const int sign = upper_sign[e];  // L_lower - L_upper = sign * (L_b - L_a) >= 2
    for (int i = 0; i < 2 * kMaxStep + 1; ++i) {
      if (sign * (i - kMaxStep) < 2) ev.votes[i] = ev.shadow_fallback[i] = 0.f;
    }
    // The shadow's and the flank's step of one: their columns vote by spacing, as above.
    if (ev.shadow_columns > 0) {
      for (int i = 0; i < 2 * kMaxStep + 1; ++i) ev.votes[i] += ev.shadow_fallback[i];
    }
    ev.shadow_columns = ev.flank_columns = 0;
  }
}

// The pooled votes' graph: each pair's heaviest step, weighed by how far it outvotes the rest,
// with the near flanks' and trusted shadows' steps of one. Each segment lists its neighbours
// in the order of their segment indices.
std::vector<std::vector<Neighbour>> VoteGraph(PooledVotes& pooled, const Rig& rig, int num_segments) {
  std::vector<EdgeVotes>& edges = pooled.edges;
  const std::vector<std::pair<int, int>>& edge_ends = pooled.edge_ends;
  for (EdgeVotes& ev : edges) {
    if (ev.flank_columns >= kMinFlankColumnsAt640 * WidthScale(rig)) {
      ev.votes[ev.flank_sign + kMaxStep] += kShadowVoteWeight * ev.flank_columns;
    }
  }
  for (EdgeVotes& ev : edges) {
    if (ev.shadow_columns == 0) continue;
    if (ev.shadow_columns >= kMinShadowColumns) {
      ev.votes[ev.shadow_sign + kMaxStep] += kShadowVoteWeight * ev.shadow_columns;
    } else {
      for (size_t i = 0; i < ev.votes.size(); ++i) ev.votes[i] += ev.shadow_fallback[i];
    }
  }
  std::vector<std::vector<Neighbour>> graph(num_segments);
  std::vector<int> edge_order(edges.size());
  std::iota(edge_order.begin(), edge_order.end(), 0);
  std::sort(edge_order.begin(), edge_order.end(), [&](int x, int y) { return edge_ends[x] < edge_ends[y]; });
  for (const int e : edge_order) {
    const EdgeVotes& ev = edges[e];
    const auto [a, b] = edge_ends[e];
    int best = 0;
    float total = 0.f;
    for (int i = 0; i < 2 * kMaxStep + 1; ++i) {
      total += ev.votes[i];
      if (ev.votes[i] > ev.votes[best]) best = i;
    }
    const float weight = 2.0f * ev.votes[best] - total;  // best minus all the others
    if (weight <= 0.f) continue;
    const int n = best - kMaxStep;
    const bool shadow = ev.shadow_columns >= kMinShadowColumns;
    graph[a].push_back({b, n, weight, shadow});
    graph[b].push_back({a, -n, weight, shadow});
  }

  return graph;
}

// 2. Maximum spanning forest, the first tree grown from the reference column's longest segment
// (reference_column: its peaks). label and component get one entry per segment; roots, each
// component's first segment.
void SpanningForest(const std::vector<std::vector<Neighbour>>& graph, const std::vector<Segment>& segments,
                    const std::vector<Entry>& reference_column, std::vector<int>& label, std::vector<int>& component,
                    std::vector<int>& roots) {
  const int num_segments = static_cast<int>(segments.size());
  label.assign(num_segments, INT32_MIN);
  component.assign(num_segments, -1);
  roots.clear();
  int root = -1;
  for (const Entry& e : reference_column) {
    if (root < 0 || segments[e.segment].peaks.size() > segments[root].peaks.size()) root = e.segment;
  }
  std::vector<int> order(num_segments);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    return segments[a].peaks.size() > segments[b].peaks.size();
  });
  if (root >= 0) order.insert(order.begin(), root);
  int num_components = 0;
  for (int start : order) {
    if (component[start] >= 0) continue;
    const int comp = num_components++;
    roots.push_back(start);
    using Item = std::tuple<float, int, int>;  // weight, segment, label
    std::priority_queue<Item> queue;
    queue.push({0.f, start, 0});
    while (!queue.empty()) {
      auto [w, s, l] = queue.top();
      queue.pop();
      if (component[s] >= 0) continue;
      component[s] = comp;
      label[s] = l;
      for (const Neighbour& nb : graph[s]) {
        if (component[nb.other] < 0) queue.push({nb.weight, nb.other, l + nb.step});
      }
    }
  }
}

// Global robust refinement: the tree commits to single paths, so one bad vote can carry a
// whole region off. Minimise sum_e w_e |L_b - L_a - n_e| over real-valued labels by
// iteratively reweighted least squares (an L1 fit: consistent majorities win over sparse wrong
// votes along every path, not just the tree's), starting from the tree, then round.
void FitLabelsRobustly(const std::vector<std::vector<Neighbour>>& graph, const std::vector<int>& component,
                       const std::vector<int>& roots, std::vector<int>& label) {
  const int num_segments = static_cast<int>(label.size());
  const int num_components = static_cast<int>(roots.size());
  std::vector<std::vector<int>> members(num_components);
  for (int s = 0; s < num_segments; ++s) members[component[s]].push_back(s);
  std::vector<int> local(num_segments, -1);
  for (int comp = 0; comp < num_components; ++comp) {
    const auto& m = members[comp];
    if (m.size() < 3) continue;
    for (size_t i = 0; i < m.size(); ++i) local[m[i]] = static_cast<int>(i);
    const int n = static_cast<int>(m.size());
    Eigen::VectorXd x(n);
    for (int i = 0; i < n; ++i) x[i] = label[m[i]];
    const int anchor = local[roots[comp]];
    // The pattern of the normal equations is the same in every iteration (only the weights
    // change): the fill-reducing ordering and symbolic analysis are done once.
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver;
    Eigen::SparseMatrix<double> a(n, n);
    std::vector<Eigen::Triplet<double>> triplets;
    std::vector<double*> slot;  // where each triplet's value lands in a, after the first pass
    for (int iter = 0; iter < 12; ++iter) {
      triplets.clear();
      Eigen::VectorXd rhs = Eigen::VectorXd::Zero(n);
      for (int i = 0; i < n; ++i) {
        for (const Neighbour& nb : graph[m[i]]) {
          const int j = local[nb.other];
          if (j < 0 || component[nb.other] != comp || j < i) continue;  // each edge once
          // L_j - L_i = step.
          const double residual = x[j] - x[i] - nb.step;
          const double w = nb.weight / std::max(std::abs(residual), 0.05);
          triplets.emplace_back(i, i, w);
          triplets.emplace_back(j, j, w);
          triplets.emplace_back(i, j, -w);
          triplets.emplace_back(j, i, -w);
          rhs[j] += w * nb.step;
          rhs[i] -= w * nb.step;
        }
      }
      // Pin the root (the system is defined up to a constant) and add a tiny pull toward the
      // current estimate so isolated nodes stay well posed.
      triplets.emplace_back(anchor, anchor, 1e6);
      rhs[anchor] += 1e6 * x[anchor];
      for (int i = 0; i < n; ++i) {
        triplets.emplace_back(i, i, 1e-6);
        rhs[i] += 1e-6 * x[i];
      }
      if (iter == 0) {
        a.setFromTriplets(triplets.begin(), triplets.end());
        for (const auto& t : triplets) slot.push_back(&a.coeffRef(t.row(), t.col()));
        solver.analyzePattern(a);
      } else {
        // Same pattern, new weights: summed into place in the triplets' order, as
        // setFromTriplets sums duplicates, without its sorting.
        std::fill(a.valuePtr(), a.valuePtr() + a.nonZeros(), 0.0);
        for (size_t k = 0; k < triplets.size(); ++k) *slot[k] += triplets[k].value();
      }
      solver.factorize(a);
      if (solver.info() != Eigen::Success) break;
      const Eigen::VectorXd next = solver.solve(rhs);
      if (solver.info() != Eigen::Success) break;
      const double change = (next - x).cwiseAbs().maxCoeff();
      x = next;
      if (change < 1e-3) break;
    }
    for (int i = 0; i < n; ++i) label[m[i]] = static_cast<int>(std::lround(x[i]));
    for (int s : m) local[s] = -1;
  }
}

// Refinement: each segment takes the label its neighbours' votes imply, weighted, until stable.
void RefineByMajority(const std::vector<std::vector<Neighbour>>& graph, const std::vector<int>& component,
                      std::vector<int>& label) {
  const int num_segments = static_cast<int>(label.size());
  std::vector<std::pair<int, float>> tally;
  for (int iter = 0; iter < 10; ++iter) {
    bool changed = false;
    for (int s = 0; s < num_segments; ++s) {
      if (label[s] == INT32_MIN) continue;
      tally.clear();  // (label, weight); a segment has a few neighbours
      for (const Neighbour& nb : graph[s]) {
        if (label[nb.other] == INT32_MIN || component[nb.other] != component[s]) continue;
        const int implied = label[nb.other] - nb.step;
        auto it = std::find_if(tally.begin(), tally.end(), [&](const auto& t) { return t.first == implied; });
        if (it == tally.end()) tally.push_back({implied, nb.weight});
        else it->second += nb.weight;
      }
      if (tally.empty()) continue;
      // The heaviest label, the lowest of equal weights.
      std::pair<int, float> best = tally.front();
      float current = 0.f;
      for (const auto& t : tally) {
        if (t.second > best.second || (t.second == best.second && t.first < best.first)) best = t;
        if (t.first == label[s]) current = t.second;
      }
      if (best.first != label[s] && best.second > current) {
        label[s] = best.first;
        changed = true;
      }
    }
    if (!changed) break;
  }
}

// 4. Lines never cross: drops the labelled segments that break the downward order of ids in
// some column, worst first. Each pass drops those whose share of crossing columns is at least
// half the worst one's; once the segments wrong along their course are gone, what crosses is
// local (a line's two pieces overlapping by a few columns where it steps at a lip's corner, a
// stray peak), the worst share is a few percent, and the rule would go on dropping whole lines
// for two or three columns each. A segment too long for the depth check to verify (the
// skeleton, min_solid_peaks) that crosses in under kMaxToleratedCrossingShare of its columns is
// kept. Measured on the clean head at 1600 px: 57 segments went, among them lines of 272 and
// 282 peaks, and a fragment whose only neighbour was one of them was then moved one id off
// by the depth check (8.7 mm); kept: no vertex > 4 mm (was 0.014 %), coverage 91.3 -> 93.5 %.
// 1280 px, seeds 1-3: the realistic head's > 4 mm 0.091 -> 0.055 %. At 640 px
// (seeds 1-30, realistic and harsh) and elsewhere nothing changes. Keeping shorter segments
// too (down to 24 peaks per 640 px) kept wrong fragments: the harsh head at 640 px, seed 2,
// 0.17 -> 0.85 %; the realistic head at 1600 px, one seed of six 0.08 -> 0.20 %.
constexpr double kMaxToleratedCrossingShare = 0.1;
// Where an object stands before a lit wall, the wall's lines above its top edge carry higher ids
// than the object's below them (lines 12-27 on the wall at 900 mm above the pot's lines 0-11 at
// 470 mm, in the columns where the wall's lines run on to the pot's contour): an occlusion, not
// two lines of one surface crossing. A wrong id inverts the order with its neighbours by one or
// two; an inversion by this many ids or more is taken for an occlusion and not counted. Before
// a grey wall the clean pot's top lines were dropped for such crossings and its body taken for
// line 0 (> 4 mm 100 -> 0 % at 640 px, 100 -> 0.016 % at 1280 px); no black-velvet photo changes
// (640 px seeds 1-10, 1280 px seeds 1-3, every scene and preset).
constexpr int kMinOcclusionInversion = 3;
void EnforceLineOrder(const std::vector<std::vector<Entry>>& columns, const std::vector<Segment>& segments,
                      const std::vector<int>& label, int min_solid_peaks, std::vector<char>& labelled) {
  const int width = static_cast<int>(columns.size()), num_segments = static_cast<int>(segments.size());
  std::vector<int> violations(num_segments);
  std::vector<int> crossing_columns, still_crossing;
  // Dropping segments cannot make an ordered column cross, so after the first pass only the
  // columns that crossed are scanned again.
  crossing_columns.resize(width);
  std::iota(crossing_columns.begin(), crossing_columns.end(), 0);
  for (int pass = 0; pass < 4; ++pass) {
    std::fill(violations.begin(), violations.end(), 0);
    still_crossing.clear();
    for (const int u : crossing_columns) {
      int prev = -1, prev_label = INT32_MIN;
      bool crosses = false;
      for (const Entry& e : columns[u]) {
        if (!labelled[e.segment]) continue;
        const int l = label[e.segment];
        if (prev >= 0 && l <= prev_label && prev_label - l < kMinOcclusionInversion) {
          ++violations[e.segment];
          ++violations[prev];
          crosses = true;
        }
        prev = e.segment;
        prev_label = l;
      }
      if (crosses) still_crossing.push_back(u);
    }
    if (still_crossing.empty()) return;
    crossing_columns.swap(still_crossing);
    // Drop the segments whose share of crossing columns is largest (at least one).
    double worst = 0.0;
    for (int s = 0; s < num_segments; ++s) {
      worst = std::max(worst, violations[s] / static_cast<double>(segments[s].peaks.size()));
    }
    for (int s = 0; s < num_segments; ++s) {
      const double share = violations[s] / static_cast<double>(segments[s].peaks.size());
      const bool solid = static_cast<int>(segments[s].peaks.size()) > min_solid_peaks;
      if (violations[s] > 0 && share >= 0.5 * worst && !(solid && share < kMaxToleratedCrossingShare)) {
        labelled[s] = false;
      }
    }
  }
}

// 3. Islands and other components: place each by interpolating, in every column it spans, the
// labelled lines above and below it; accept when the columns agree.
// Segments of the main component that the order check dropped are placed one by one; weak and
// ambiguous ones (dropped, not guessed) are not placed.
void PlaceIslands(const std::vector<std::vector<Entry>>& columns, const std::vector<Segment>& segments,
                  const LineSpacing& spacing, const LabelOptions& options, const std::vector<char>& weak,
                  const std::vector<char>& ambiguous, int main_comp, int min_solid_peaks, std::vector<int>& label,
                  std::vector<char>& labelled, std::vector<int>& component) {
  const int num_segments = static_cast<int>(segments.size());
  for (int pass = 0; pass < 4; ++pass) {
    // Group unlabelled segments by component: a component moves as one (its internal relative
    // labels are already consistent).
    std::map<int, std::vector<int>> pending;
    for (int s = 0; s < num_segments; ++s) {
      // Segments the order check dropped from the skeleton are placed one by one.
      if (!labelled[s] && !weak[s] && !ambiguous[s]) pending[component[s] == main_comp ? -1 - s : component[s]].push_back(s);
    }
    bool placed_any = false;
    for (auto& [comp, members] : pending) {
      std::map<int, float> offset_votes;
      float total = 0.f;
      int length = 0;
      for (int s : members) {
        length += static_cast<int>(segments[s].peaks.size());
        for (const LinePeak& p : segments[s].peaks) {
          // The nearest labelled peaks strictly above and below p (the column is sorted by row).
          const auto& col = columns[p.u];
          const Entry* above = nullptr;
          const Entry* below = nullptr;
          const auto it = FirstAtOrBelow(col, p.v);
          auto from = it, to = it;  // the peaks from above (or p) down to below (or p)
          for (auto up = it; up != col.begin();) {
            --up;
            if (labelled[up->segment]) {
              above = &*up;
              from = up;
              break;
            }
          }
          for (auto down = it; down != col.end(); ++down) {
            if (down->v > p.v && labelled[down->segment]) {
              below = &*down;
              to = down;
              break;
            }
          }
          // A nearer surface's rim between them hides an unknown number of lines (as for the
          // votes): neither the interpolation nor the spacing count holds there. On the clean
          // head the lips' top line, an island between the nose's last line and the chin,
          // came out one id off by interpolating over the hidden lip lines.
          bool rim = false;
          for (auto q = from; q != to && !rim; ++q) rim = q->rim_below;
          int candidate = INT32_MIN;
          if (rim) {
            // this column votes for nothing
          } else if (above && below) {
            const int la = label[above->segment], lb = label[below->segment];
            if (lb - la < 2) continue;  // no room between them: this column votes for nothing
            const double t = (p.v - above->v) / (below->v - above->v);
            const double x = la + t * (lb - la);
            const int r = static_cast<int>(std::lround(x));
            if (std::abs(x - r) <= options.max_spacing_residual && r > la && r < lb) candidate = r;
          } else if (above || below) {
            const Entry* e = above ? above : below;
            const int n = above ? spacing.StepsForGap(p.u, e->v, p.v) : -spacing.StepsForGap(p.u, p.v, e->v);
            if (n != 0) candidate = label[e->segment] + n;
          }
          total += 1.f;
          if (candidate != INT32_MIN) offset_votes[candidate - label[s]] += 1.f;
        }
      }
      if (offset_votes.empty() || length < options.min_island_length_px) continue;
      auto best = std::max_element(offset_votes.begin(), offset_votes.end(),
                                   [](const auto& x, const auto& y) { return x.second < y.second; });
      // Confident: most of the columns that could vote agree, and enough of them.
      if (best->second < 0.7f * total || best->second < options.min_island_length_px) continue;
      for (int s : members) {
        label[s] += best->first;
        labelled[s] = true;
        component[s] = main_comp;
      }
      placed_any = true;
    }
    if (!placed_any) break;
    EnforceLineOrder(columns, segments, label, min_solid_peaks, labelled);
  }
}

// 9. Consensus, finished: a segment keeps its id only where every run gives it the same. A
// run that agrees on less than half of the labelled peaks has lost the skeleton itself (on the
// harsh pot at noise seed 4 the run without lost-line counts put every line 20 ids off, its
// body taken for the top): like a run that finds no top line, it says nothing about single
// ids. The runs that count agreed on 82-100 % (harsh head, pot and ball, seeds 1-6).
// Returns, per segment, whether a run that counts gives it another id than line_id.
std::vector<char> ConsensusDisagreements(const std::vector<int>& line_id, const std::vector<Segment>& segments,
                                         const std::vector<std::vector<int>>& consensus_ids) {
  const int num_segments = static_cast<int>(line_id.size());
auto agreeing_peaks = [&](const std::vector<int>& ids) {
  size_t agree = 0, all = 0;
  for (int s = 0; s < num_segments; ++s) {
    if (line_id[s] < 0) continue;
    all += segments[s].peaks.size();
    if (s < static_cast<int>(ids.size()) && ids[s] == line_id[s]) agree += segments[s].peaks.size();
  }
  return 2 * agree >= all;
};
std::vector<char> disagreed(num_segments, 0);
for (const std::vector<int>& ids : consensus_ids) {
  if (!agreeing_peaks(ids)) continue;
  for (int s = 0; s < num_segments; ++s) {
    disagreed[s] |= line_id[s] >= 0 && (s >= static_cast<int>(ids.size()) || ids[s] != line_id[s]);
  }
}
  return disagreed;
}

}  // namespace

Labelling LabelSegments(std::vector<Segment>& segments, const Rig& rig, const LabelOptions& options) {
  options.Check();
  if (!rig.raster) ThrowBadInput("rig has no 'raster' section; single-shot reconstruction needs one");
  Labelling result;
  result.num_lines_in_rig = static_cast<int>(rig.raster->elevation_angles_deg.size());
  int num_segments = static_cast<int>(segments.size());  // grows when step 7 cuts off ends
  result.segment_line_id.assign(num_segments, -1);
  for (Segment& s : segments) s.line_id = -1;
  if (num_segments == 0) {
    ThrowNothingToReconstruct("no laser lines found in the laser photo; check that the laser was "
                              "on, the exposure, and --threshold / the laser channel");
  }
  int width = 0;
  for (const Segment& s : segments) width = std::max(width, s.last_u() + 1);

  // Column index: peaks of every column, top first.
  const std::vector<std::vector<Entry>> columns = ColumnIndex(segments, width);

  // Reference column (the paper): the column crossing the most segments, among the middle half
  // of the photo's columns. A point-and-shoot photo frames its object in the middle; at the
  // photo's edges a lit wall behind the object can cross more lines than the object does (a
  // grey wall behind the realistic ball at 640 px, seeds 2 and 4: the reference column at
  // u = 3 on the wall, the wall's lines the skeleton and 22 % of the mesh's vertices more than
  // 4 mm off; the clean ball at 1280 px under a laser four times too bright, where even black
  // velvet shows the lines, nothing of the ball labelled). Grey wall, seeds 1-6 at 640 px, every
  // vertex: realistic ball 7.3 -> 0.04 %; no black-velvet photo changes (640 px seeds 1-10,
  // 1280 px seeds 1-3, every scene and preset).
  const int u_begin = width / 4, u_end = width - width / 4;
  int ref = u_begin;
  for (int u = u_begin; u < u_end; ++u) {
    if (columns[u].size() > columns[ref].size()) ref = u;
  }
  result.reference_column = ref;

  const LineSpacing spacing(columns, segments, rig, options);

  // 1. Votes from every column.
  long single_step_gaps = 0, lost_line_gaps = 0;
  PooledVotes pooled =
      CountColumnVotes(columns, spacing, options, num_segments, &single_step_gaps, &lost_line_gaps);
  // 9. Consensus (beyond the paper), started here, while the segments are as they came in. Under a
  // dim laser, lines fade below detection in patches, and the rules that reason about lines
  // lost or hidden in a gap guess: the count of a gap of several spacings (under the harsh
  // head's lower lip, 12-19 px between lines 49 and 53-54 counted 2-3 steps: the lines there
  // are 3.5-4.5 px apart and every other one is lost), a laser shadow (a run of missed lines on
  // lit skin looks like one: the harsh head at noise seed 1 hung its whole lower face on a
  // false shadow's step of one over a gap of exactly three spacings) and a near flank. Each
  // such guess moves a whole region, and which region goes wrong depends on small changes
  // (each rule off on its own helped some seeds and harmed others by 5-10 points). Where the
  // three runs without one of them and this one agree, the id does not hang on a guess; where
  // they disagree, it is dropped. Lit gaps of several spacings: 0.1-8.2 % of the lit gaps on
  // the realistic photos (640 px, seeds 1-3, all scenes), 19-28 % on the harsh curved ones,
  // 10-12 % on the harsh planes, at most 7 % at 1280 and 1600 px: only the harsh curved scenes
  // at 640 px run the consensus, and every other photo keeps its result (checked row by row:
  // all scenes and presets at 640 and 1280 px, seeds 1-6; the realistic head, ball and pot at
  // 640 px, seeds 1-30; head and ball at 1600 px). On the realistic head it would drop 8 % of
  // the samples, the wrong ones no more than the right ones. With hole filling's share (see
  // Reconstruct), harsh imaging at 640 px, mesh vertices > 4 mm: the head over seeds 1-30
  // 12.9 -> 0.51 % mean, worst 19.7 -> 6.3 % (seed 3: all four runs agree on wrong ids under
  // the nose), 27 seeds within 1 %; the pot 0.140 -> 0.079 % (seed 20 1.4 -> 1.6 %: the same
  // wrong patch in a smaller mesh); the ball (seeds 1-6) 0.011 -> 0.007 %. The price is area:
  // coverage 64.9 -> 51.4 % (head), 51.7 -> 46.8 % (pot), 63.2 -> 60.6 % (ball).
  const long lit_gaps = single_step_gaps + lost_line_gaps;
  result.lost_line_share = lit_gaps > 0 ? static_cast<double>(lost_line_gaps) / lit_gaps : 0.0;
  std::vector<std::vector<int>> consensus_ids;
  result.loses_lines =
      options.consensus_lost_line_share > 0 && result.lost_line_share >= options.consensus_lost_line_share;
  // The three runs go beside this one, on their own copies of the segments: two on other
  // threads, one here first (harsh head at 640 px: labelling 9.2 ms one after another).
  std::vector<std::future<std::optional<std::vector<int>>>> consensus_runs;
  if (result.loses_lines) {
    auto run_without = [&rig, &options, original = std::make_shared<const std::vector<Segment>>(segments)](int run) {
      LabelOptions without = options;
      without.consensus_lost_line_share = 0;
      if (run == 0) without.count_lost_lines_on_lit_surfaces = false;
      if (run == 1) without.use_laser_shadows = false;
      if (run == 2) without.use_near_flanks = false;
      std::vector<Segment> copy = *original;
      try {
        return std::optional<std::vector<int>>(LabelSegments(copy, rig, without).segment_line_id);
      } catch (const Error& e) {
        // A run that finds no top-most line (the pot's body without its lost-line counts)
        // says nothing about the ids of the others.
        if (e.code() != ExitCode::kNothingToReconstruct) throw;
        return std::optional<std::vector<int>>();
      }
    };
    for (const int run : {1, 2}) consensus_runs.push_back(std::async(std::launch::async, run_without, run));
    if (auto ids = run_without(0)) consensus_ids.push_back(std::move(*ids));
  }

  if (options.use_lines_between) BoundByLinesBetween(pooled, columns, segments, rig);
  const std::vector<std::vector<Neighbour>> graph = VoteGraph(pooled, rig, num_segments);

  // 2. Maximum spanning forest, then the robust fit and the refinement by majority.
  std::vector<int> label, component, roots;
  SpanningForest(graph, segments, columns[ref], label, component, roots);
  FitLabelsRobustly(graph, component, roots, label);
  RefineByMajority(graph, component, label);
  if (options.move_rigid_blocks) {
    MoveRigidBlocks(graph, component, label);
    RefineByMajority(graph, component, label);
  }

  // Main component: the one of the reference column's root; the others are islands.
  const int main_comp = component[roots.front()];
  std::vector<char> labelled(num_segments, 0);  // char, not bool: read in the hot loops
  for (int s = 0; s < num_segments; ++s) labelled[s] = component[s] == main_comp;
  // Blocks that hang on the skeleton by a thread are dropped, not placed as islands: the
  // island rule would put them where the same few ambiguous gaps say.
  std::vector<char> weak = WeaklyAttachedBlocks(graph, component, label, segments, roots.front(),
                                                options.min_block_attachment, kMaxCheckedLengthAt640 * WidthScale(rig));
  if (options.drop_weakly_attached_regions) {
    const std::vector<char> weak_region =
        WeaklyAttachedRegions(graph, component, label, segments, roots.front(), options.min_block_attachment,
                              kMinPatchPeaksAt640 * WidthScale(rig));
    for (int s = 0; s < num_segments; ++s) weak[s] = weak[s] || weak_region[s];
  }
  for (int s = 0; s < num_segments; ++s) {
    if (weak[s]) labelled[s] = 0;
  }
  const std::vector<char> ambiguous = AmbiguousBlocks(graph, component, label, segments, labelled, roots.front(),
                                                      options.min_patch_border_agreement,
                                                      options.min_top_line_extent_px, WidthScale(rig));
  for (int s = 0; s < num_segments; ++s) {
    if (!ambiguous[s]) continue;
    labelled[s] = 0;
    result.ambiguous_patch_segments.push_back(s);
  }
  if (options.drop_unreached_segments) DropUnreachedSegments(graph, component, label, roots.front(), labelled);

  // 4. Lines never cross.
  // The skeleton's lines for step 4's tolerance: longer than the depth check verifies, per 640 px
  // of width (not WidthScale's whole factor: at 1600 px a 228-peak line of the upper lip, 12
  // crossing columns, went with 240; coverage 92.6 % instead of 93.5 %).
  const int solid_peaks = static_cast<int>(std::lround(kMaxCheckedLengthAt640 * rig.camera.image_width / 640.0));
  auto enforce_order = [&]() { EnforceLineOrder(columns, segments, label, solid_peaks, labelled); };
  enforce_order();

  // 3. Islands and other components.
  PlaceIslands(columns, segments, spacing, options, weak, ambiguous, main_comp, solid_peaks, label, labelled,
               component);

  // 5. Top-most labelled line is line 0 (TopMostLine). A line is only taken as the top one when
  // it has real extent, and one of its segments must span half the minimum extent at least:
  // specks about one spacing above line 0 (on the pot under harsh imaging, seed 5: three of
  // 9-11 px in the unlit gap above line 0, which the spacing votes and the depth check both put
  // one line higher: pieces of its JPEG ghost, kMaxGhostProminence) can add up to the extent,
  // but each is short.
  // Steps 5 and 5b judge the same patches (the labels do not change between them).
  const std::vector<int> top_patch = PatchRoots(graph, component, label, WidthScale(rig), kTopPatchWeight);
  const int top = TopMostVisibleLine(segments, columns, label, labelled, options.min_top_line_extent_px,
                                     NominalSpacingPx(rig), kTrustedLengthAt640 * WidthScale(rig), top_patch);
  if (top == INT32_MAX) {
    ThrowNothingToReconstruct("laser lines were found but none could be labelled; the top-most "
                              "line must be visible and long enough");
  }
  DropPatchesAboveTheTop(top_patch, label, segments, roots.front(), top, options.min_top_line_extent_px, labelled);
  if (options.check_surface_continuity) {
    if (CheckSurfaceContinuity(segments, columns, rig, top, options.use_near_flanks,
                               options.min_moved_fragment_coverage, options.depth_edge_step_fraction,
                               options.direct_fragment_moves, options.extrapolate_depth_across_rims, label,
                               labelled) > 0) {
      enforce_order();
    }
  }
  // After the depth check: its moves put fragments on the ids the brighter lines are checked with.
  if (options.dark_patch_albedo_ratio > 0) {
    const std::vector<EndCut> cuts = DropOffLatticeOnDarkPatches(columns, label, options.dark_patch_albedo_ratio,
                                                                 options.max_spacing_residual,
                                                                 options.check_dark_patch_edges,
                                                                 options.cut_dark_patch_ends, labelled);
    // The cut ends become segments of their own, unlabelled (shown as dropped).
    for (const EndCut& cut : cuts) {
      Segment piece;
      auto& peaks = segments[cut.segment].peaks;
      const auto in_cut = [&](const LinePeak& p) { return p.u >= cut.first_u && p.u <= cut.last_u; };
      std::copy_if(peaks.begin(), peaks.end(), std::back_inserter(piece.peaks), in_cut);
      peaks.erase(std::remove_if(peaks.begin(), peaks.end(), in_cut), peaks.end());
      segments.push_back(std::move(piece));
      label.push_back(INT32_MIN);
      labelled.push_back(0);
    }
    num_segments = static_cast<int>(segments.size());
    result.segment_line_id.assign(segments.size(), -1);
  }
  if (options.drop_contested_fragments) {
    const std::vector<char> contested =
        ContestedFragments(graph, label, labelled, segments, kTrustedLengthAt640 * WidthScale(rig));
    for (int s = 0; s < num_segments; ++s) {
      if (contested[s]) labelled[s] = 0;
    }
  }
  for (auto& run : consensus_runs) {
    if (auto ids = run.get()) consensus_ids.push_back(std::move(*ids));
  }
  std::vector<int> line_id(num_segments);
  for (int s = 0; s < num_segments; ++s) {
    int id = labelled[s] ? label[s] - top : -1;
    line_id[s] = id < 0 || id >= result.num_lines_in_rig ? -1 : id;
  }
  // 9. Consensus, finished.
  const std::vector<char> disagreed = ConsensusDisagreements(line_id, segments, consensus_ids);
  for (int s = 0; s < num_segments; ++s) {
    if (disagreed[s]) result.consensus_dropped_segments.push_back(s);
    const int id = disagreed[s] ? -1 : line_id[s];
    segments[s].line_id = id;
    result.segment_line_id[s] = id;
    if (id >= 0) ++result.num_labelled_segments;
    else ++result.num_dropped_segments;
  }
  return result;
}

}  // namespace lasersnap
