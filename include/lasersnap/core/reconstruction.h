// Single-shot reconstruction, paper sections 4.1-4.3: laser photo -> labelled lines -> 3D
// samples -> cleaned, hole-filled, textured mesh. Every stage is a function with typed input
// and output so tests, the CLI, GUI overlays and benchmarks can call it alone.
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "lasersnap/core/mesh.h"
#include "lasersnap/core/progress.h"
#include "lasersnap/core/rig.h"

namespace lasersnap {

class EditableDelaunay2D;  // delaunay_2.h

// ---------------------------------------------------------------- 4.1 line extraction
struct LineExtractionOptions {
  int laser_channel = 2;          // BGR index: 2 = red (the paper), 1 = green lasers
  int gaussian_kernel_px = 3;     // the paper's 3-pixel Gaussian
  // Intensity threshold (0-255) of the peak test; unset = estimated from the image.
  std::optional<double> threshold;
  // Minimum opposite-sign slope on each side of a peak, in grey levels per pixel.
  double slope_threshold = 1.0;
  // Reject bright things that are not laser lines: a peak whose half-maximum width across the
  // line exceeds this many pixels, or where the other channels are as bright (white light).
  double max_line_width_px = 6.0;
  // Rows above and below a peak searched for the background under it (the dark gap between
  // two lines).
  int background_half_window_px = 4;
  double max_other_channel_ratio = 0.85;
  // Beyond the paper: divide the laser photo by the albedo seen in the texture photo (same
  // viewpoint), so a line crossing a dark patch keeps its shape and its centre (no albedo-edge
  // bias). Albedo below this fraction of the bright level is clamped (noise would explode).
  bool normalize_by_texture = true;
  double min_albedo_fraction = 0.08;
  // Beyond the paper: the gap between two peaks of a column is flagged as the rim of a nearer
  // surface (LinePeak::rim_below) where the texture photo dips below this share of both peaks'
  // levels. 0 = never. Needs a texture photo.
  double rim_valley_ratio = 0.98;
  // Rows of a laser shadow between the two lines' tails, at least (scaled with the photo).
  int min_shadow_rows = 6;
  // Beyond the paper: faint candidates for line tracking (FaintCandidates), in the albedo-
  // normalised laser channel without the 3-pixel Gaussian (which merges lines 3-4 px apart at a
  // limb), at this share of the peak threshold. 0 = none.
  double faint_threshold_ratio = 0.5;
  void Check() const;  // throws Error(kUsage) for nonsense values
};

// One peak of a laser line in one image column (lines are quasi-horizontal).
struct LinePeak {
  int u = 0;               // column, pixels
  float v = 0.f;           // sub-pixel row of the line centre, pixels
  float intensity = 0.f;   // smoothed laser-channel value at the peak, 0-255
  float width_px = 0.f;    // full width at half maximum across the line
  // The rows between this peak and the next one down its column hold no laser light on a
  // surface the texture photo shows lit, with the occluder's rim a little darker there
  // (rim_valley): a laser shadow (cast by a nearer occluder, like the face above a nose), not a
  // dark patch or lines too dim to see. Set only when a texture photo is given.
  bool shadow_below = false;
  // The texture photo shows a dark valley in the rows between this peak and the next one down
  // its column, darker than both peaks' surfaces: the rim of a nearer surface (lit by the flash
  // at a grazing angle), where the gap hides an unknown number of lines.
  bool rim_below = false;
  // The texture photo shows a rim between this peak and the next one down, and that one is
  // dimmer and broader (the laser grazes it): the next peak is on a nearer surface's top flank
  // (the upper lip below the face). Nothing is hidden across such a gap (the camera, above the
  // source, sees more of the flank than the laser lights): the id steps by one.
  bool flank_below = false;
  // The darkest texture level in the rows between this peak and the next one down, over the
  // dimmer of the two peaks' levels (1 where not judged: no texture, a dark surface, the last
  // peak of the column). rim_below is this below LineExtractionOptions::rim_valley_ratio.
  float rim_valley = 1.f;
  // Texture photo's level in the laser channel at the peak (0-255), 0 without a texture.
  float albedo = 0.f;
  // The shorter half-width at half maximum over the longer, about the sub-pixel centre:
  // 1 for a whole line, low for one cut by an occlusion edge or leaning on a neighbour.
  float symmetry = 1.f;
  // Smoothed laser-channel level above the background under the peak (the lowest level within
  // LineExtractionOptions::background_half_window_px rows; for a faint candidate, its lower
  // dip), 0-255 scale: how far the line stands out, whatever the ambient light adds.
  float prominence = 0.f;
  // A faint candidate that line tracking appended to a labelled segment (ExtendLabelledLines).
  bool tracked = false;
};

struct LinePeaks {
  cv::Size image_size;
  double threshold_used = 0.0;
  // peaks[u] holds the peaks of column u sorted by v (top first).
  std::vector<std::vector<LinePeak>> columns;
  // For line tracking (ExtendLabelledLines, FaintCandidates): the albedo-normalised laser
  // channel before the 3-pixel Gaussian (CV_32F; empty when LineExtractionOptions::
  // faint_threshold_ratio is 0), the prominence a faint candidate needs in it, and the texture
  // photo (shared, not copied; may be empty) with the laser channel's index.
  cv::Mat unsmoothed;
  float faint_prominence = 0.f;
  cv::Mat texture_bgr;
  int laser_channel = 2;
  // Peaks whose pixel in the photo's laser channel is at kClippedLevel or more: the sensor
  // saturated there, the line's top is flat and its centre is a guess between the plateau's
  // edges. Overexposed() when they are more than kOverexposedShare of all peaks.
  size_t num_clipped = 0;
  size_t Count() const;
  double ClippedShare() const;  // num_clipped / Count(), 0 without peaks
  bool Overexposed() const;
};
// JPEG ringing keeps a saturated pixel a few levels below 255.
constexpr int kClippedLevel = 250;
// Measured at 640 px, seed 1: the simulator's presets clip none of their peaks. A laser 1.7x too
// bright (peak level 400) clips 17-54 % of a clean photo's, all ids right, and 0.1-1.6 % of a
// realistic one's; at 2.2x (500) clean photos clip 50-81 % and the head's lips come out one id
// off (2.8 % of its vertices > 4 mm), realistic ones 1-8 %, harmlessly; at 3.9x (900) realistic
// photos clip 20-46 % and the head is 3.7 % off. The share is a warning, not a verdict: it sits
// above what realistic imaging clips at twice the right brightness.
constexpr double kOverexposedShare = 0.2;

// Extracts the laser-line peaks of a (rotated, rig-sized) laser photo, CV_8UC3 BGR. The texture
// photo (same size, or empty) is used for albedo normalisation when the options ask for it.
LinePeaks ExtractLinePeaks(const cv::Mat& laser_bgr, const LineExtractionOptions& options,
                           const cv::Mat& texture_bgr = cv::Mat());

// Beyond the paper: the faint candidates of column u between rows [row_begin, row_end), top
// first. The 3-pixel Gaussian merges lines 3-4 px apart into one profile, which the peak test
// rejects; at a limb, where the lines crowd and fade, the unsmoothed channel still shows them
// apart. Maxima of peaks.unsmoothed standing peaks.faint_prominence above both dips within
// 3 rows, with centre, width, symmetry and albedo measured as for the peaks. Noise passes too:
// only a labelled line's course picks one (ExtendLabelledLines). Empty without peaks.unsmoothed.
std::vector<LinePeak> FaintCandidates(const LinePeaks& peaks, int u, int row_begin, int row_end);
// The same, with the profile averaged along a line's course (course_slope rows per column) over
// the columns u - along_half_span .. u + along_half_span (at most five of them, evenly spread;
// those inside the image): at a limb the line fades under the speckle, which the average lowers
// by about the square root of the columns. Centres and widths are those of the averaged profile;
// along_half_span 0 = the column alone.
std::vector<LinePeak> FaintCandidates(const LinePeaks& peaks, int u, int row_begin, int row_end, double course_slope,
                                      int along_half_span);

// Estimates the peak threshold from the laser channel (the paper wishes for it, 4.1).
double EstimatePeakThreshold(const cv::Mat& laser_channel_smoothed);

// ---------------------------------------------------------------- 4.2 segments and labels
struct Segment {
  // Peaks of adjacent columns, one per column, u strictly increasing.
  std::vector<LinePeak> peaks;
  int line_id = -1;  // 0 = top-most line; -1 = unlabelled (dropped)
  int first_u() const { return peaks.front().u; }
  int last_u() const { return peaks.back().u; }
};

struct SegmentOptions {
  double max_row_jump_px = 2.5;  // adjacent-column peaks closer than this join a segment
  int min_segment_length_px = 4;  // shorter runs are noise
  int max_column_gap = 2;         // a line may drop out for this many columns and go on
  // Local quadratic fit of the centres over +-n columns (0 = off): speckle jitter averages out.
  int smoothing_half_window = 4;
  // Beyond the paper: a line is cut where the texture under it changes by more than this
  // factor within a few columns (LinePeak::albedo). At the silhouette of a nearer surface (a
  // nose, a cheek) the far surface's line ends where the near one's begins, often at the same
  // row but several ids apart, and the texture photo shows the edge. A line is also cut where
  // it fades there (below 0.7 of its brightness a few columns either side). 0 = neither cut.
  double max_albedo_ratio = 1.6;
  // Beyond the paper: a line is also cut where the texture under it ramps by this factor over
  // a few columns (two peaks each side, one peak clear of the step) rather than stepping: the
  // underside of a nose turning into the lip below it, where the nose's line can run on into
  // the lip's, ids apart, at the same row. On lit surfaces only; 0 = off; only with
  // max_albedo_ratio on. Harsh head at 640 px, noise seeds 1-30: > 4 mm mean 0.461 -> 0.223 %,
  // worst 6.04 -> 1.07 %; realistic head 0.110 -> 0.105 % (worst 0.186 -> 0.172 %), realistic
  // pot 0.050 -> 0.045 % (its coverage 93.16 -> 93.08 %).
  double max_ramp_albedo_ratio = 1.6;
  // Beyond the paper: a line is also cut at a narrow valley of the texture under it (below this
  // share of both sides, on a lit surface): the dark rim of a nearer surface. 0 = off; only
  // with max_albedo_ratio on.
  double min_valley_ratio = 0.88;
  // Beyond the paper: where the chain bridged a dropout of the line, a texture step of this
  // factor already cuts it (a nearer surface's rim hides the line there). 0 = off; only with
  // max_albedo_ratio on.
  double max_bridged_albedo_ratio = 1.1;
  // Beyond the paper: a line that runs on at the same row through a rim where the line above
  // or below it (or both) ends and a new one begins is cut there when the texture under it, on
  // a lit surface, steps by this factor across (a depth step of whole line spacings, like a
  // cheek's outer rim). 0 = off.
  double min_junction_albedo_ratio = 1.15;
  // Beyond the paper: a line whose course bends by at least this much (image slope, px per
  // column, over 5 columns either side at 640 px) where the texture under it steps by
  // min_junction_albedo_ratio is cut there: a far surface's line emerging from behind a rim,
  // met at the same row by the near one's (segments.cc, SplitAtKinks). 0 = off.
  double min_kink_bend = 0.3;
  // ... or where the texture dips, within a few columns of the bend, into a valley right under
  // the line darker than this share of its sides (LinePeak::rim_valley), or along the line's
  // own course: a rim's shading crease. 0 = only the texture step.
  double max_kink_valley_ratio = 0.96;
  // Beyond the paper: a line is also cut at a corner of its course, whatever the texture: the
  // slope turns by at least this much (px per column, the same windows) and half as much at
  // most a window away on either side, on segments of 20 peaks or more (per 640 px). An
  // object's line runs on into a lit wall's at its limb, at the same row, ids apart (segments.cc,
  // SplitAtKinks). 0 = off.
  double min_corner_bend = 0.5;
  // Beyond the paper: a line is cut where its row steps by this much, the lines fitted to 5
  // columns either side (per 640 px) meeting that far apart: on one surface a line bends but
  // does not jump; where it fades out, the chain can walk on into the next line's continuation
  // (segments.cc, SplitAtSteps). 0 = off.
  double min_row_step_px = 2.0;
  // Columns per step of the windows of those texture tests (1 at 640 px; scaled with the photo).
  int texture_window_px = 1;
  void Check() const;
};

std::vector<Segment> GroupIntoSegments(const LinePeaks& peaks, const SegmentOptions& options);

// Beyond the paper: line tracking. After labelling, a labelled line is followed past its ends
// through the faint candidates, as long as the next one lies on its course (its slope over its
// last peaks) and nothing makes the continuation doubtful. Where a line fades at a limb or a
// grazing flank this gains the rim of the surface; labelling is not changed.
struct LineTrackingOptions {
  bool enabled = true;
  double max_offset_px = 1.0;    // from the course extrapolated one column on
  int max_extension_px = 60;     // columns added at one end, at most
  // Stop where the texture under the candidate differs from that under the line's last peaks by
  // this factor (a silhouette: the next surface's line meets the far one at the same row; the
  // reference follows the tracked peaks, so a limb's slow shading passes).
  double max_albedo_ratio = 1.15;
  // Stop where another candidate or peak lies this close in the column: crowded lines pull each
  // other's centres (at 3 px the extension's error on the clean head was 0.6 mm RMS).
  double min_clearance_px = 4.0;
  // Stop where, within this many columns ahead on the course, a peak of another line lies (a
  // junction at an occlusion edge) or one of the same line at another row (a step onto a nearer
  // surface).
  int lookahead_px = 11;
  // Candidates are looked for in the laser channel averaged along the line's course over this
  // many columns either side (FaintCandidates): at a limb the line fades into the speckle. On
  // the realistic curved scenes at 640 px (seeds 1-30) coverage gains 0.5-1.0 points. 0 = the
  // column alone.
  int along_half_span_px = 2;
  // Follow a line through the peaks of an unlabelled segment shorter than this many peaks that
  // lie on its course (within max_offset_px of the candidate): a fragment the labeller left out,
  // too short to place on its own, continues the line it lies on. Longer ones stop it as a
  // junction: at an occlusion edge another line meets the course, unlabelled where the
  // labelling was in doubt (the clean head's upper lip: a 100-px run of the line above).
  // 0 = every unlabelled peak stops it.
  int max_passed_fragment_px = 16;
  void Check() const;
};
// Appends faint candidates (FaintCandidates) to the ends of labelled segments; returns how
// many. Segments keep their order and ids; tracked peaks are marked LinePeak::tracked and
// smoothed along their line with smoothing_half_window (SegmentOptions).
size_t ExtendLabelledLines(std::vector<Segment>& segments, const LinePeaks& peaks,
                           const LineTrackingOptions& options, int smoothing_half_window);

struct LabelOptions {
  // Segments the labeller cannot place with confidence are dropped, not guessed.
  int min_island_length_px = 8;
  // A gap of r local line spacings counts as round(r) steps only if |r - round(r)| is below this.
  double max_spacing_residual = 0.3;
  // Beyond the paper: a cell of the local spacing estimate that measures about twice what its
  // neighbours measure sees every other line only (a receding rim loses alternate lines), and
  // takes half its own (labelling.cc, step 1).
  bool halve_doubled_spacing = true;
  // The top-most line must span at least this many columns (and a quarter of a typical line),
  // and one of its segments at least half as many.
  int min_top_line_extent_px = 30;
  // Working volume (mm). When the top-most visible line is taken as line 0 and the surface
  // lands outside it, the top-most line was not visible: exit 4 rather than a wrong mesh.
  // 0 = derive from the rig (depths at which the whole raster fits in the image, +-12 %).
  double min_working_depth_mm = 0.0;
  double max_working_depth_mm = 0.0;
  // Beyond the paper: short segments whose depth disagrees with the lines above and below them
  // are moved to the id that agrees, or dropped (labelling.cc, step 6).
  bool check_surface_continuity = true;
  // The depth check moves a short segment to another id only when at least this share of its
  // columns have neighbours to predict its depth from. 0 = any number (at least three).
  double min_moved_fragment_coverage = 0.5;
  // The depth check takes the neighbours above and below a segment for two surfaces (a depth
  // edge: either side's depth agrees) when their own predictions differ by more than this share
  // of a line's depth step; else it interpolates between them.
  double depth_edge_step_fraction = 0.5;
  // The depth check moves a short segment only if the move also holds without the columns
  // that interpolate its depth between one line above and one below with a line between them
  // missing (hidden: the two may lie on two surfaces).
  bool direct_fragment_moves = true;
  // The depth check extrapolates a segment's depth from two lines on one side across a nearer
  // surface's rim or a laser shadow between them and it (LinePeak::rim_below, shadow_below).
  // Off (the default), such columns predict nothing: the far surface does not continue across
  // that gap. Harsh head at 640 px, seeds 1-30, with the texture ramps cut: > 4 mm mean 0.223 ->
  // 0.180 %, worst 1.07 -> 0.62 % (seed 3: two fragments of the nose's top two ids off); the
  // realistic ball's coverage 89.69 -> 89.60 %, the other realistic scenes within 0.01 points.
  bool extrapolate_depth_across_rims = false;
  // Beyond the paper: across a laser shadow (LinePeak::shadow_below) the id steps by one.
  bool use_laser_shadows = true;
  // Beyond the paper: across a gap onto a nearer surface's top flank (LinePeak::flank_below)
  // the id steps by one, and the depth check does not predict across it (labelling.cc).
  bool use_near_flanks = true;
  // Beyond the paper: two segments with a third solid line between them along a run of columns
  // are two ids apart at least (lines never cross), so their votes for a smaller step, a laser
  // shadow's or a flank's step of one among them, are dropped (labelling.cc, step 1).
  bool use_lines_between = true;
  // The paper's count: a gap of two or more line spacings between neighbouring peaks votes
  // that many steps (lines lost in between). Off, such gaps vote only across a dark patch
  // (peaks of dark_vote_albedo_ratio inside them); on lit surfaces they cast no vote. The
  // consensus runs below turn it off.
  bool count_lost_lines_on_lit_surfaces = true;
  // Beyond the paper: consensus when the photo loses lines. When at least this share of the
  // gaps between neighbouring peaks on lit surfaces (no rim, no laser shadow) spans two line
  // spacings or more (a dim laser: lines fade below detection in patches), three rules that
  // reason about lost or hidden lines are no longer trusted to agree: the labelling runs again
  // with each of them off (count_lost_lines_on_lit_surfaces, use_laser_shadows,
  // use_near_flanks), and a segment whose id differs in any run is dropped (labelling.cc,
  // step 9). 0 = never.
  double consensus_lost_line_share = 0.15;
  // Beyond the paper: vertically adjacent peaks whose texture levels differ by more than this
  // factor cast no vote (they lie on either side of a silhouette). 0 = off.
  double max_vote_albedo_ratio = 1.6;
  // Beyond the paper: after the robust fit, blocks of segments held together by agreeing votes
  // are shifted by whole ids where that lowers the fit's cost (labelling.cc, MoveRigidBlocks).
  bool move_rigid_blocks = true;
  // Beyond the paper: a block of segments (held by agreeing votes) with a segment too long for
  // the depth check, whose agreeing votes to the rest weigh less than this (about one per
  // column), is dropped (labelling.cc, WeaklyAttachedBlocks). 0 = off.
  double min_block_attachment = 3.0;
  // Beyond the paper: the same for regions, the segments joined by any agreeing vote of a
  // column or more: one of 60 peaks or more (per 640 px) whose agreeing votes to the rest weigh
  // less than min_block_attachment is dropped (labelling.cc, WeaklyAttachedRegions).
  bool drop_weakly_attached_regions = true;
  // Beyond the paper: a fragment (a segment short enough for the depth check) whose labelled
  // neighbours' votes disagree about its id about as strongly as they agree is dropped
  // (labelling.cc, ContestedFragments).
  bool drop_contested_fragments = true;
  // Beyond the paper: a patch of lines held together by long overlaps whose votes across its
  // border agree with its ids by less than this share of their weight is dropped
  // (labelling.cc, AmbiguousBlocks). 0 = off.
  double min_patch_border_agreement = 0.8;
  // Beyond the paper: once those blocks and patches are dropped, segments that no chain of
  // agreeing votes still links to the reference column's longest segment are dropped too
  // (labelling.cc, DropUnreachedSegments): their ids came through what was dropped.
  bool drop_unreached_segments = true;
  // Beyond the paper: peaks on a texture more than this factor darker than the brightest peak of
  // their column cast no votes in step 1; the lines around the patch vote across it instead,
  // and its own lines are placed between them (labelling.cc, VotingPeaks). 0 = off.
  double dark_vote_albedo_ratio = 5.0;
  // Beyond the paper: segments on a texture more than this factor darker than the lines above
  // and below them must sit a whole number of lines from those lines, else they are dropped
  // (noise lifted by the albedo normalisation; labelling.cc, step 7). 0 = off.
  double dark_patch_albedo_ratio = 3.0;
  // ... and where brighter lines lie on one side only (the patch's edge), a whole number of
  // their spacings from them.
  bool check_dark_patch_edges = true;
  // ... and a segment that passes but misses at every checked peak of one end (three or more)
  // has that end cut off, unlabelled.
  bool cut_dark_patch_ends = true;
  void Check() const;
};

struct Labelling {
  int reference_column = -1;
  int num_lines_in_rig = 0;
  // segment index -> line id; every segment has an entry, -1 = dropped.
  std::vector<int> segment_line_id;
  int num_labelled_segments = 0;
  int num_dropped_segments = 0;
  // Segments dropped with a patch of lines whose offset was ambiguous (LabelOptions::
  // min_patch_border_agreement): real lines of a surface, whose place hole filling must not take.
  std::vector<int> ambiguous_patch_segments;
  // Share of the gaps between neighbouring peaks on lit surfaces that span two line spacings or
  // more (LabelOptions::consensus_lost_line_share), and the segments the consensus dropped:
  // like a patch's, real lines whose place hole filling must not take.
  double lost_line_share = 0.0;
  bool loses_lines = false;  // lost_line_share reached the consensus share: the consensus ran
  std::vector<int> consensus_dropped_segments;
};

// The skeleton algorithm of 4.2 plus global consistency (lines never cross, order along each
// column, smooth spacing). Throws Error(kNothingToReconstruct) when no lines exist or the
// top-most line cannot be found. Writes line ids into `segments`.
Labelling LabelSegments(std::vector<Segment>& segments, const Rig& rig, const LabelOptions& options);

// ---------------------------------------------------------------- 3.1 triangulation
struct Sample3D {
  cv::Vec3f point_in_cam_mm;
  cv::Vec2f pixel;      // distorted image position (u, v) in the laser photo
  int line_id = -1;
  int segment = -1;     // index into the segments, -1 for filled samples
  bool filled = false;  // created by hole filling (4.3.1)
  bool tracked = false;  // from a peak line tracking added (LinePeak::tracked)
  // At a run's end where an occluder cuts the beam (TriangulationOptions::
  // min_cut_end_width_ratio): the cleanup and hole filling judge with it, the mesh leaves it out.
  bool cut_end = false;
};

struct TriangulationOptions {
  // Keep every n-th column of each segment (the paper: 50). 0 = automatic: 2 px per 640 px of
  // image width. The segments' centres are smoothed over +-4 px per 640 px (SegmentOptions), so
  // denser samples add vertices, not detail; halving them halves the cleanup and mesh work.
  int sample_step_px = 0;
  // Peaks whose profile is this lopsided or worse are not triangulated (triangulation.cc);
  // they still count for segments and labels. 0 keeps all.
  double min_profile_symmetry = 0.5;
  // Beyond the paper: the peaks at a segment's end that lie over a laser shadow or a nearer
  // surface's rim (LinePeak::shadow_below, rim_below, flank_below) and are narrower than this
  // share of the segment's median width within 12 px per 640 px of them are marked
  // Sample3D::cut_end, walking in from the end. 0 = off.
  double min_cut_end_width_ratio = 0.9;
  double min_depth_mm = 50.0;
  double max_depth_mm = 5000.0;
  void Check() const;
};

// Eq. (1)-(3) with lens undistortion; samples outside [min, max] depth are dropped.
std::vector<Sample3D> TriangulateSegments(const std::vector<Segment>& segments, const Rig& rig,
                                          const TriangulationOptions& options);
// TriangulateSegments' choice of peaks, before depths: a segment is triangulated when it has a
// line id of the rig's raster, and its peak when it lies on the column grid of SampleStepPx and
// its profile is symmetric enough (the depth limits are checked after).
bool IsSampledSegment(const Segment& segment, const Rig& rig);
int SampleStepPx(const TriangulationOptions& options, const Rig& rig);
bool IsSampledPeak(const LinePeak& peak, int step_px, const TriangulationOptions& options);

// ---------------------------------------------------------------- 4.3 cleanup + 4.3.1 holes
struct CleanupOptions {
  double skinny_min_angle_deg = 12.0;  // in the spacing-normalised plane (see cleanup.cc)
  int max_passes = 2;
  double spike_threshold_mm = 3.0;  // along-line median test before the triangle test
  // Mixed pixels at occlusion edges (cleanup.cc): a line's run that ends within
  // occlusion_search_px of a surface nearer by this share of the depth loses its samples
  // within edge_trim_px of its end (both scale with the image width).
  double occlusion_depth_step_ratio = 0.015;
  double occlusion_search_px = 11.0;
  double edge_trim_px = 2.5;
  // Triangles spanning a depth jump or a long gap are not meshed.
  double max_edge_mm = 12.0;
  double max_depth_jump_ratio = 0.04;  // |dZ| / Z across one edge
  void Check() const;
};

struct CleanupResult {
  std::vector<Sample3D> kept;
  std::vector<Sample3D> removed;  // the outliers, for the GUI overlay
  std::vector<int> removed_index;  // their indices in the input samples
};

// CGAL 2D Delaunay triangulation of the samples in the image; removes the vertex at the acute
// angle of each skinny triangle (one vertex per triangle).
CleanupResult RemoveOutliers(const std::vector<Sample3D>& samples, const CleanupOptions& options);
// The same on a given Delaunay triangulation of the samples' pixels (ids = indices into
// samples), which it edits: the removed samples leave it. triangulation is called once, after
// the tests along the lines (it may wait for a triangulation built on another thread).
CleanupResult RemoveOutliers(const std::vector<Sample3D>& samples, const CleanupOptions& options,
                             const std::function<EditableDelaunay2D&()>& triangulation);

struct HoleFillOptions {
  bool enabled = true;
  double max_gap_px = 60.0;     // longest gap along a line that is bridged
  // ... in a photo that loses lines (Labelling::loses_lines), where a gap is as likely lines
  // lost as a hole (Reconstruct takes the smaller of the two).
  double max_gap_px_when_lines_lost = 30.0;
  double max_gap_mm = 40.0;
  double max_depth_step_ratio = 0.06;  // gap ends whose depths differ more are not bridged
  // Gap ends whose image rows disagree with the line's course on either side (extrapolated
  // across the gap) by more than this plus 4 % of the gap length (the slope's noise) are not
  // bridged: they are pieces of two laser lines that labelling gave one id, about one line
  // spacing (8 px) apart, and filling would spread the error (measured on the pot's rim).
  double max_row_mismatch_px = 2.0;
  // A gap is bridged only between runs of at least this many samples (consecutive along the
  // line): a lone sample at a gap's end (what the cleanup left of a fragment, or a fragment a
  // sample step long) fixes neither the line's course nor its depth there. 1 = any end.
  int min_end_run_samples = 2;
  // Beyond the paper: a gap is bridged only where no other line's sample lies on the bridge or
  // on the wrong side of it (a nearer surface hid the line there; hole_fill.cc).
  bool require_free_place = true;
  // Beyond the paper: a gap is bridged only where the texture photo along the bridge stays
  // above this share of its level at both ends (0 = off). A bridge that runs through a dark
  // valley crosses something else: the shadowed underside of a nose whose own lines are lost.
  double min_texture_ratio = 0.0;
  // ... in a photo that loses lines (Labelling::loses_lines, Reconstruct takes this one there).
  double min_texture_ratio_when_lines_lost = 0.8;
  void Check() const;
};

// Interpolates gaps of each line in 3D (4.3.1). Returns only the new samples. unplaced_peaks:
// pixels (u, v) of the peaks whose segments labelling dropped, if known: a gap along which such
// a line runs within a spacing of the bridge is not a hole but that line, unplaced.
// occupied_peaks: peaks of real lines whose ids are unknown (in a photo that loses lines, the
// segments labelling dropped): a bridge that passes within half a spacing of them in a third of
// its columns or more runs over seen lines, not a hole.
// texture_bgr: the texture photo (for HoleFillOptions::min_texture_ratio; empty = no check).
std::vector<Sample3D> FillHoles(const std::vector<Sample3D>& samples, const Rig& rig,
                                const HoleFillOptions& options,
                                const std::vector<cv::Point2f>& unplaced_peaks = {},
                                const std::vector<cv::Point2f>& occupied_peaks = {},
                                const cv::Mat& texture_bgr = cv::Mat());

// ---------------------------------------------------------------- mesh
struct MeshOptions {
  double max_edge_mm = 12.0;
  double max_depth_jump_ratio = 0.04;
  // Faces whose vertices lie on the same or neighbouring lines (ids differ by at most one) may
  // be longer: a steep but continuous surface (a limb) spreads two neighbouring lines far apart
  // in depth, while an occlusion edge shifts lines by two or more spacings and stays excluded.
  double max_edge_neighbour_lines_mm = 30.0;
  double max_depth_jump_ratio_neighbour_lines = 0.1;
  // Beyond the paper: faces across lines two or more ids apart (lines lost between them, too
  // dim on a dark band or a flank) may have edges up to max_long_edge_mm (0 = off) where
  //  - they face the camera: the cosine between the face's normal and the viewing ray is at
  //    least min_long_face_cos (a face across an occlusion edge, the nose's, is seen edge-on);
  //  - they are no sliver in the image: the smallest angle is at least min_long_face_angle_deg
  //    (chords along a limb's contour: the pot's neck, where the surface curves away);
  //  - they agree with the lines labelling dropped inside them (unplaced_peaks below): each such
  //    peak, put on the face, lies within max_unplaced_line_offset of a line spacing of a laser
  //    plane, the lost line seen in part. The lines of another surface do not: the clean head's
  //    lips, dropped, under faces across the mouth (0.4 let some through).
  // Realistic, 640 px, seeds 1-30: coverage pot 92.43 -> 93.16 %, head 91.11 -> 91.29 %, ball
  // 89.51 -> 89.69 %; faces > 4 mm off the true surface 0.079 -> 0.107 % of the area (pot),
  // 0.459 -> 0.480 % (head), 0.029 -> 0.031 % (ball). 1280 px: the pot +0.4-0.6 points, harsh
  // +0.8-1.7. Without the angle test the pot gained 1.4 points at seeds 1-2 with 2-3 times the
  // faces off (0.10 -> 0.27 %). Reconstruct turns them off in a photo that loses lines and
  // with hole filling off (they bridge holes too).
  double max_long_edge_mm = 25.0;
  double min_long_face_cos = 0.3;
  double min_long_face_angle_deg = 10.0;
  double max_unplaced_line_offset = 0.3;
  // No face has an image edge longer than this (pixels at 640 px, scaled with the photo; 0 =
  // off). In a photo that loses lines (Labelling::loses_lines) Reconstruct sets it to the
  // longest gap hole filling bridges there (HoleFillOptions::max_gap_px_when_lines_lost): a
  // longer face lies across a hole left open (slivers across the dropped nose and chin under a
  // dim laser).
  double max_image_edge_px = 0.0;
  void Check() const;
};

// Delaunay of the samples in the image plane, long/jumping triangles dropped, faces wound
// counter-clockwise as seen from the camera; texture coordinates from projecting each vertex
// into the texture photo with the rig's intrinsics and distortion (SPEC section 5).
Mesh BuildMesh(const std::vector<Sample3D>& samples, const Rig& rig, const cv::Mat& texture_bgr,
               const MeshOptions& options, const std::vector<cv::Point2f>& unplaced_peaks = {});

// The same from a given triangulation of the samples' image positions (index triples into
// samples; samples no triangle uses are left out): Reconstruct builds it alongside the cleanup.
// unplaced_peaks: pixels (u, v) of the peaks of the segments labelling dropped (empty: none
// known; faces across lost lines are then judged by their shape alone).
Mesh BuildMeshFromTriangles(const std::vector<Sample3D>& samples, const std::vector<cv::Vec3i>& image_triangles,
                            const Rig& rig, const cv::Mat& texture_bgr, const MeshOptions& options,
                            const std::vector<cv::Point2f>& unplaced_peaks = {});

// ---------------------------------------------------------------- texture alignment
// Beyond the paper: one press takes the two photos a moment apart, and a hand-held camera moves
// between them. The texture photo is moved onto the laser photo before anything reads it (the
// albedo normalisation, the shadow and rim tests, the mesh's texture). Its shift is found by
// phase correlation of the two channels the laser hardly lights, where the laser photo shows the
// scene under the ambient light and the texture photo under the flash.
struct TextureAlignmentOptions {
  bool enabled = true;
  // Below this phase correlation peak (0-1) the photos share too little structure to align on
  // (a plain wall, a dark room): they are left as they are.
  double min_response = 0.1;
  double min_shift_px = 0.3;          // smaller shifts are left alone (photo pixels)
  double max_shift_fraction = 0.05;   // of the photo's width: larger ones are not a shake
  // Also the turn about the lens's axis (about the photo's centre), up to 3 degrees, where it
  // explains why the photo's halves disagree on the shift.
  bool turn = true;
  void Check() const;  // throws Error(kUsage) for nonsense values
};

struct TextureAlignment {
  // Where the texture photo shows what the laser photo shows at pixel x: R(turn) (x - c) + c +
  // shift_px, c the photo's centre (photo pixels, degrees; y down, a positive turn takes x
  // towards y).
  cv::Point2d shift_px;
  double turn_deg = 0.0;
  double response = 0.0;  // the phase correlation's peak, 0-1
  // How far the shifts of the photos' left, right, top and bottom halves lie from shift_px
  // (photo pixels, the largest): the estimate's uncertainty. The motion is applied only when it
  // moves some pixel at least twice this and at least min_shift_px.
  double disagreement_px = 0.0;
  bool measured = false;  // the photos shared enough to tell; else everything here is zero
  bool applied = false;   // the texture photo was moved back by that motion
  // Measured, a shift of at least min_shift_px, yet not applied: too uncertain. The CLI and the
  // studio tell the user, as the mesh's texture may then sit off its geometry.
  bool LeftAsUncertain(const TextureAlignmentOptions& options) const;
};

// The texture photo's shift against the laser photo (both CV_8UC3 BGR, one size); applied only
// when the options accept it. Estimated on copies at most 320 px wide (area averaged): phase
// correlation for the whole shift, Lucas-Kanade steps for its fraction (and the turn); scaled up.
TextureAlignment EstimateTextureShift(const cv::Mat& laser_bgr, const cv::Mat& texture_bgr, int laser_channel,
                                      const TextureAlignmentOptions& options);
// The texture photo moved onto the laser photo (bilinear, the edges replicated); the photo
// itself (shared, not copied) when the alignment was not applied.
cv::Mat AlignedTexture(const cv::Mat& texture_bgr, const TextureAlignment& alignment);

// ---------------------------------------------------------------- the whole pipeline
struct ReconstructionOptions {
  // Pixel-valued settings are given for a 640-pixel-wide photo (the paper's camera) and scaled
  // by width / 640 for larger photos, where lines, gaps and jumps are proportionally wider.
  bool scale_pixel_settings_to_image = true;
  // Photos wider than this are reconstructed at a working size: shrunk by the smallest whole
  // factor that brings them within it (area averaging), with the rig's intrinsics scaled to
  // match; the mesh keeps the photo's full-size texture. The stages are tuned and measured at
  // 640-1920 px: a 12 MP camera's 4000 x 3000 photo at its own size, with the paper's 3-pixel
  // Gaussian on lines 14 px wide, lost ids under speckle (realistic head: > 4 mm 0.31 %,
  // coverage 81 %); at 2000 x 1500, none (0.00 %, 92.6 %) and in half the time. 0 = always
  // the photo's own size.
  int max_working_width_px = 2048;
  TextureAlignmentOptions alignment;
  LineExtractionOptions extraction;
  SegmentOptions segments;
  LabelOptions labels;
  LineTrackingOptions tracking;
  TriangulationOptions triangulation;
  CleanupOptions cleanup;
  HoleFillOptions holes;
  MeshOptions mesh;
  void Check() const;
};

struct ReconstructionResult {
  LinePeaks peaks;
  std::vector<Segment> segments;
  Labelling labelling;
  std::vector<Sample3D> samples;        // triangulated
  CleanupResult cleanup;
  std::vector<Sample3D> filled;         // hole-filling samples
  Mesh mesh;
  std::vector<std::pair<std::string, double>> stage_ms;  // per-stage timings, in order
  int num_lines_found = 0;
  size_t num_tracked_peaks = 0;  // faint candidates line tracking added to labelled segments
  // The photos' size, and the working size's share of its width (ReconstructionOptions::
  // max_working_width_px; 1 = reconstructed at the photos' size). The pixel positions in peaks,
  // segments and samples are in the working photo (peaks.image_size): a photo pixel (u, v) is
  // at ((u + 0.5) sx - 0.5, (v + 0.5) sy - 0.5) there, sx and sy the working size's share of the
  // photo's width and height (sx = working_scale; sy differs a little when a size does not divide).
  cv::Size photo_size;
  double working_scale = 1.0;
  TextureAlignment texture_alignment;  // the texture photo's shift (Reconstruct's first step)
};

// The options with every pixel-valued setting multiplied by image_width / 640 (at least 1), and
// scale_pixel_settings_to_image cleared: they are for that width as they stand.
ReconstructionOptions ScaledToImage(const ReconstructionOptions& options, int image_width);

// Runs all stages. laser_bgr and texture_bgr must already be rotated and rig-sized
// (PrepareImageForRig). texture_bgr may be empty (no texture).
ReconstructionResult Reconstruct(const cv::Mat& laser_bgr, const cv::Mat& texture_bgr,
                                 const Rig& rig, const ReconstructionOptions& options,
                                 ProgressSink* progress = nullptr);

// Later stages only, for the GUI's parameter panel: re-runs from triangulation on. texture_bgr
// is the texture photo as given to Reconstruct: result.texture_alignment moves it again.
void ReconstructFromLabels(ReconstructionResult& result, const cv::Mat& texture_bgr,
                           const Rig& rig, const ReconstructionOptions& options,
                           ProgressSink* progress = nullptr);

// The working volume used for the top-most-line check: {min, max} depth in mm.
std::pair<double, double> WorkingDepthRangeMm(const Rig& rig, const LabelOptions& options);

// JSON report of SPEC section 4 (--json-report): counts and per-stage timings in ms.
std::string ReconstructionReportJson(const ReconstructionResult& result);

}  // namespace lasersnap
