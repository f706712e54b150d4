// The whole single-shot pipeline (paper sections 4.1-4.3), stage by stage with timings.
#include "lasersnap/core/reconstruction.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <future>
#include <memory>
#include <sstream>
#include <string>

#include <opencv2/imgproc.hpp>

#include "lasersnap/core/delaunay_2.h"
#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"
#include "by_column.h"

namespace lasersnap {

void ReconstructionOptions::Check() const {
  if (max_working_width_px != 0 && (max_working_width_px < 640 || max_working_width_px > 12800)) {
    ThrowUsage("--working-width must be 640 to 12800 px, or 0 (the photos' own size)");
  }
  alignment.Check();
  extraction.Check();
  segments.Check();
  labels.Check();
  tracking.Check();
  triangulation.Check();
  cleanup.Check();
  holes.Check();
  mesh.Check();
}

std::pair<double, double> WorkingDepthRangeMm(const Rig& rig, const LabelOptions& options) {
  if (options.min_working_depth_mm > 0 && options.max_working_depth_mm > options.min_working_depth_mm) {
    return {options.min_working_depth_mm, options.max_working_depth_mm};
  }
  const RasterParams& r = *rig.raster;
  const double y_top = (0.0 - rig.camera.cy()) / rig.camera.fy();
  const double y_bottom = (rig.camera.image_height - 1.0 - rig.camera.cy()) / rig.camera.fy();
  const double t_first = std::tan(r.elevation_angles_deg.front() * CV_PI / 180.0);
  const double t_last = std::tan(r.elevation_angles_deg.back() * CV_PI / 180.0);
  // Z = (d - a tan) / (y + tan): the top line leaves the image above at z_far, the bottom line
  // below at z_near.
  double z_far = (r.baseline_d_mm - r.offset_a_mm * t_first) / (y_top + t_first);
  double z_near = (r.baseline_d_mm - r.offset_a_mm * t_last) / (y_bottom + t_last);
  if (!(z_far > 0)) z_far = 1e5;
  if (!(z_near > 0) || z_near >= z_far) z_near = 0.5 * std::min(z_far, 1e4);
  return {0.88 * z_near, 1.12 * z_far};
}

namespace {

class StageTimer {
 public:
  explicit StageTimer(ReconstructionResult& r) : result_(r) {}
  template <typename Fn>
  void Run(const char* name, Fn&& fn) {
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    const auto t1 = std::chrono::steady_clock::now();
    result_.stage_ms.emplace_back(name, std::chrono::duration<double, std::milli>(t1 - t0).count());
  }

 private:
  ReconstructionResult& result_;
};

// The depth judged is the top-most lines' (the three lowest ids found), where line 0 must lie
// on the object: the whole surface's median can lie beyond the working volume with every id
// right, when a lit wall behind the object shows more of the raster than the object does.
void CheckWorkingVolume(const ReconstructionResult& result, const Rig& rig, const LabelOptions& options) {
  if (result.samples.empty()) return;
  int top_id = INT32_MAX;
  for (const Sample3D& s : result.samples) top_id = std::min(top_id, s.line_id);
  std::vector<float> z;
  for (const Sample3D& s : result.samples) {
    if (s.line_id <= top_id + 2) z.push_back(s.point_in_cam_mm[2]);
  }
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  const double median = z[z.size() / 2];
  const auto [lo, hi] = WorkingDepthRangeMm(rig, options);
  if (median < lo || median > hi) {
    char msg[400];
    std::snprintf(msg, sizeof msg,
                  "top-most laser line not found: taking the top-most visible line as line 1 puts "
                  "the top lines at %.0f mm, outside the rig's working volume %.0f-%.0f mm; make sure "
                  "the top line falls on the object",
                  median, lo, hi);
    ThrowNothingToReconstruct(msg);
  }
}

// The image-plane Delaunay triangulation of the samples, built on a second core and always the
// same way, so that Reconstruct and ReconstructFromLabels (the GUI's re-run) give the same mesh:
//  1. of every segment's untracked peaks that would be sampled if their segment were labelled
//     (the candidates: IsSampledPeak), in the order of their pixels;
//  2. less the candidates of unlabelled segments, in that order;
//  3. less the candidates that did not become samples (outside the depth limits), in that order;
//  4. renumbered to the samples' indices, and the tracked samples inserted in their order.
// Reconstruct starts step 1 when the segments are grouped, so that it overlaps labelling, and
// step 2 when they are labelled, so that it overlaps line tracking (which only adds peaks: the
// candidates stay what they were); ReconstructFromLabels does steps 1 and 2 at once.
// By column, then row (RowsByColumn, each column sorted): the triangulation's ids index items.
struct SampleCandidates : RowsByColumn {
  int Find(int u, float v) const {  // index of the candidate at (u, v), -1 if none
    if (u < 0 || u + 1 >= static_cast<int>(first.size())) return -1;
    const auto begin = items.begin() + first[u], end = items.begin() + first[u + 1];
    const auto it = std::lower_bound(begin, end, v);
    return it != end && *it == v ? static_cast<int>(it - items.begin()) : -1;
  }
};

// Steps 3 and 4's input: each candidate's sample (-1: none) and the tracked samples.
struct TriangulationFinish {
  std::vector<int> sample_of;
  std::vector<std::pair<cv::Point2d, int>> tracked;  // pixel, sample index
};

// One thread does steps 1-4 in turn, handed each step's input by promise: a thread per step
// cost 46 us each to start and join on this VM (0.15 ms of the main core's time per photo).
struct PendingTriangulation {
  // First, so that it is destroyed last: the promises below, destroyed unset when a stage
  // throws, end the task (broken promise) before this future's destructor waits for it.
  std::future<std::unique_ptr<EditableDelaunay2D>> building;
  SampleCandidates candidates;
  std::vector<char> unlabelled;  // candidates step 2 removes (set once the labels are known)
  double start_ms = 0.0;         // time taken on the main core to start it
  std::promise<std::vector<char>> unlabelled_ready;
  std::promise<TriangulationFinish> finish_ready;
};

// A peak the triangulation is built with (step 1), whether its segment is labelled or not.
bool IsCandidate(const LinePeak& p, int step, const TriangulationOptions& options) {
  return !p.tracked && p.u >= 0 && IsSampledPeak(p, step, options);
}

// The candidates by column (a counting sort), each column's by row.
SampleCandidates FindSampleCandidates(const std::vector<Segment>& segments, const Rig& rig,
                                      const TriangulationOptions& options) {
  const int step = SampleStepPx(options, rig);
  int width = 0;
  for (const Segment& s : segments) {
    if (!s.peaks.empty()) width = std::max(width, s.last_u() + 1);
  }
  SampleCandidates c{RowsByColumn::Build(width, [&](auto&& fn) {
    for (const Segment& s : segments) {
      for (const LinePeak& p : s.peaks) {
        if (IsCandidate(p, step, options)) fn(p.u, p.v);
      }
    }
  })};
  for (int u = 0; u < width; ++u) std::sort(c.items.begin() + c.first[u], c.items.begin() + c.first[u + 1]);
  return c;
}

// Step 2's list: the candidates that no labelled segment holds.
std::vector<char> UnlabelledCandidates(const SampleCandidates& candidates, const std::vector<Segment>& segments,
                                       const Rig& rig, const TriangulationOptions& options) {
  const int step = SampleStepPx(options, rig);
  std::vector<char> unlabelled(candidates.items.size(), 1);
  for (const Segment& s : segments) {
    if (!IsSampledSegment(s, rig)) continue;
    for (const LinePeak& p : s.peaks) {
      if (!IsCandidate(p, step, options)) continue;
      const int i = candidates.Find(p.u, p.v);
      if (i >= 0) unlabelled[i] = 0;
    }
  }
  return unlabelled;
}

// Starts the task of steps 1-4 on the second core; steps 2-4 wait for their promises.
void StartTriangulation(PendingTriangulation& pending) {
  std::vector<cv::Point2d> pixels;
  pixels.reserve(pending.candidates.items.size());
  const SampleCandidates& candidates = pending.candidates;
  for (int u = 0; u + 1 < static_cast<int>(candidates.first.size()); ++u) {
    for (int i = candidates.first[u]; i < candidates.first[u + 1]; ++i) pixels.emplace_back(u, candidates.items[i]);
  }
  pending.building = std::async(std::launch::async, [pixels = std::move(pixels), unlabelled_ready = pending.unlabelled_ready.get_future(),
                                                     finish_ready = pending.finish_ready.get_future()]() mutable {
    auto dt = std::make_unique<EditableDelaunay2D>(pixels);
    const std::vector<char> unlabelled = unlabelled_ready.get();
    for (size_t i = 0; i < unlabelled.size(); ++i) {
      if (unlabelled[i]) dt->Remove(static_cast<int>(i));
    }
    const TriangulationFinish finish = finish_ready.get();
    for (size_t c = 0; c < finish.sample_of.size(); ++c) {
      if (!unlabelled[c] && finish.sample_of[c] < 0) dt->Remove(static_cast<int>(c));
    }
    dt->Renumber(finish.sample_of);
    for (const auto& [pixel, index] : finish.tracked) dt->Insert(pixel, index);
    return dt;
  });
}

// Step 2's input, once the labels are known: the candidates of unlabelled segments.
void HandUnlabelled(PendingTriangulation& pending, const std::vector<Segment>& segments, const Rig& rig,
                    const TriangulationOptions& options) {
  pending.unlabelled = UnlabelledCandidates(pending.candidates, segments, rig, options);
  pending.unlabelled_ready.set_value(pending.unlabelled);
}

// The pixels of the peaks of the segments labelling dropped for which keep(segment index) holds.
template <typename Keep>
std::vector<cv::Point2f> DroppedPeaks(const std::vector<Segment>& segments, Keep&& keep) {
  std::vector<cv::Point2f> pixels;
  for (size_t i = 0; i < segments.size(); ++i) {
    if (segments[i].line_id >= 0 || !keep(i)) continue;
    for (const LinePeak& p : segments[i].peaks) pixels.emplace_back(static_cast<float>(p.u), p.v);
  }
  return pixels;
}

void FinishFromLabels(ReconstructionResult& result, const cv::Mat& texture_bgr, const Rig& rig,
                      const ReconstructionOptions& requested, ProgressSink* progress,
                      PendingTriangulation* started) {
  requested.Check();
  const ReconstructionOptions options = requested.scale_pixel_settings_to_image
                                            ? ScaledToImage(requested, rig.camera.image_width)
                                            : requested;
  StageTimer timer(result);
  // Stage timings of an earlier run of these stages (the GUI re-runs them) are dropped.
  auto forget = [&](const char* name) {
    result.stage_ms.erase(std::remove_if(result.stage_ms.begin(), result.stage_ms.end(),
                                         [&](const auto& s) { return s.first == name; }),
                          result.stage_ms.end());
  };
  for (const char* name : {"triangulate", "remove outliers", "fill holes", "mesh"}) forget(name);
  ReportProgress(progress, 0.55, "triangulate");
  // Timed by hand, not by the StageTimer: the stage ends once the triangulation is handed on.
  const auto triangulate_start = std::chrono::steady_clock::now();
  const double handed_in_ms = started ? started->start_ms : 0.0;  // Reconstruct's part, done earlier
  result.samples = TriangulateSegments(result.segments, rig, options.triangulation);
  CheckWorkingVolume(result, rig, options.labels);
  // The cleanup judges the triangulation's triangles and removes the outliers from it, and the
  // filled samples are inserted after: it is then the triangulation of exactly the samples that
  // remain, which the mesh takes.
  PendingTriangulation own;
  if (!started) {
    own.candidates = FindSampleCandidates(result.segments, rig, options.triangulation);
    StartTriangulation(own);
    HandUnlabelled(own, result.segments, rig, options.triangulation);
    started = &own;
  }
  // Each untracked sample's candidate; the candidates left without a sample go in step 3.
  TriangulationFinish finish;
  finish.sample_of.assign(started->candidates.items.size(), -1);
  bool all_found = true;
  for (size_t i = 0; i < result.samples.size() && all_found; ++i) {
    const Sample3D& s = result.samples[i];
    if (s.tracked) {
      finish.tracked.push_back({{s.pixel[0], s.pixel[1]}, static_cast<int>(i)});
      continue;
    }
    const int c = started->candidates.Find(static_cast<int>(s.pixel[0]), s.pixel[1]);
    if (c < 0 || started->unlabelled[c]) all_found = false;  // cannot happen: the same test chose both
    else if (finish.sample_of[c] < 0) finish.sample_of[c] = static_cast<int>(i);
  }
  CV_Assert(all_found);
  // Steps 3 and 4 on the second core too, while the cleanup's tests along the lines run.
  started->finish_ready.set_value(std::move(finish));
  // The stage's time includes handing the triangulation to the second core (the candidates,
  // the samples' map, the thread): about 0.3 ms at 640 px that no stage counted before.
  result.stage_ms.emplace_back(
      "triangulate",
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - triangulate_start).count() + handed_in_ms);
  std::unique_ptr<EditableDelaunay2D> dt;
  auto triangulation = [&]() -> EditableDelaunay2D& {
    if (!dt) dt = started->building.get();
    return *dt;
  };
  ReportProgress(progress, 0.65, "remove outliers");
  timer.Run("remove outliers", [&] { result.cleanup = RemoveOutliers(result.samples, options.cleanup, triangulation); });
  ReportProgress(progress, 0.75, "fill holes");
  timer.Run("fill holes", [&] {
    // Lines, not fragments (five islands' length, 40 peaks at 640 px): the dropped specks of
    // a dark patch or a dim rim must not keep its holes open (with 2 or 3 islands, the harsh
    // tilted plane and sphere lost 0.5-1 % of coverage; the dropped lips are 42-107 peaks).
    const size_t min_line = static_cast<size_t>(5 * options.labels.min_island_length_px);
    std::vector<char> in_patch(result.segments.size(), 0);
    for (const std::vector<int>* dropped :
         {&result.labelling.ambiguous_patch_segments, &result.labelling.consensus_dropped_segments}) {
      for (const int s : *dropped) {
        if (s < static_cast<int>(in_patch.size())) in_patch[s] = 1;
      }
    }
    // The lines of a dropped patch are lines, however short (the lower lip's bottom one), and
    // so are those the labelling's consensus dropped (their ids disagreed, not their reality).
    const std::vector<cv::Point2f> unplaced = DroppedPeaks(
        result.segments, [&](size_t i) { return result.segments[i].peaks.size() >= min_line || in_patch[i]; });
    // A photo that loses lines (Labelling::loses_lines): a gap is as likely lines lost as a
    // hole, and the lines dropped around it (islands' length or more) may be what lies in it.
    // Harsh head, noise seeds 1-10, with the labelling's consensus: > 4 mm 0.28-6.9 % (mean
    // 2.0 %) with the usual filling (bridges across the nose, whose lines were dropped, at
    // seeds 4, 8, 9 and 10), 0.03-6.3 % (mean 0.9 %) with bridges of at most 30 px that keep
    // off the dropped lines.
    std::vector<cv::Point2f> occupied;
    HoleFillOptions holes = options.holes;
    if (result.labelling.loses_lines) {
      holes.max_gap_px = std::min(holes.max_gap_px, holes.max_gap_px_when_lines_lost);
      holes.min_texture_ratio = std::max(holes.min_texture_ratio, holes.min_texture_ratio_when_lines_lost);
      occupied = DroppedPeaks(result.segments, [&](size_t i) {
        return result.segments[i].peaks.size() >= static_cast<size_t>(options.labels.min_island_length_px);
      });
    }
    result.filled = FillHoles(result.cleanup.kept, rig, holes, unplaced, occupied, texture_bgr);
  });
  ReportProgress(progress, 0.85, "mesh");
  timer.Run("mesh", [&] {
    EditableDelaunay2D& dt = triangulation();
    const int n = static_cast<int>(result.samples.size());
    // Cut ends (Sample3D::cut_end) leave the mesh; removing one that is already out is a no-op.
    for (int i = 0; i < n; ++i) {
      if (result.samples[i].cut_end) dt.Remove(i);
    }
    for (size_t k = 0; k < result.filled.size(); ++k) {
      dt.Insert({result.filled[k].pixel[0], result.filled[k].pixel[1]}, n + static_cast<int>(k));
    }
    std::vector<Sample3D> all = result.samples;  // removed ones stay unreferenced
    all.insert(all.end(), result.filled.begin(), result.filled.end());
    // On the harsh head at noise seed 1 the faces more than 4 mm off the true surface covered
    // 0.70 % of its area with the slivers across the dropped nose and chin, 0.27 % without
    // (coverage 50.3 -> 49.9 %). On realistic photos the same limit took 0.01-0.10 points of
    // the ball's coverage at 6 of 30 seeds, all of it right surface: it stays off there.
    // The limit is the longest gap hole filling bridges in such a photo (30 px at 640 px, not
    // 60): a face longer than that lies across a hole filling left open, like the strips of
    // the face's lines across a dropped nose. Harsh head, seeds 1-30: faces off 0.52 -> 0.21 %
    // of the area, the right surface covered 51.48 -> 51.41 % (ball -0.13, pot -0.08 points).
    MeshOptions mesh = options.mesh;
    if (result.labelling.loses_lines && mesh.max_image_edge_px == 0) {
      mesh.max_image_edge_px = std::min(options.holes.max_gap_px, options.holes.max_gap_px_when_lines_lost);
    }
    // Faces across lost lines must agree with the lines labelling dropped. Not in a photo that
    // loses lines, where a gap of several lines is as likely lines lost as a hole and the ids at
    // its ends are the least sure (harsh head, 640 px, seeds 1-30: faces > 4 mm off the true
    // surface 0.74 -> 1.28 % of the area with them, for 2 points of right surface).
    // Nor with hole filling off: those faces bridge holes too, and the user asked to keep them.
    std::vector<cv::Point2f> dropped;
    if (result.labelling.loses_lines || !options.holes.enabled) {
      mesh.max_long_edge_mm = 0.0;
    } else if (mesh.max_long_edge_mm > 0) {
      dropped = DroppedPeaks(result.segments, [](size_t) { return true; });
    }
    result.mesh = BuildMeshFromTriangles(all, dt.Faces(), rig, texture_bgr, mesh, dropped);
  });
  ReportProgress(progress, 1.0, "done");
}

}  // namespace

namespace {
// The widest photo the stages' pixel settings, scaled, stay valid for (20 x 640 px).
constexpr int kMaxWorkingWidthPx = 12800;
}  // namespace

void ReconstructFromLabels(ReconstructionResult& result, const cv::Mat& photo_texture_bgr, const Rig& rig,
                           const ReconstructionOptions& options, ProgressSink* progress) {
  const cv::Mat texture_bgr = AlignedTexture(photo_texture_bgr, result.texture_alignment);
  if (result.working_scale == 1.0) {
    FinishFromLabels(result, texture_bgr, rig, options, progress, nullptr);
    return;
  }
  // The labels are those of the working photo (Reconstruct shrank the photos).
  const cv::Size working = result.peaks.image_size;
  FinishFromLabels(result, ResizedByArea(texture_bgr, working), RigForImageSize(rig, working), options, progress, nullptr);
  if (!texture_bgr.empty()) result.mesh.texture_bgr = texture_bgr;
}

ReconstructionOptions ScaledToImage(const ReconstructionOptions& options, int image_width) {
  ReconstructionOptions o = options;
  // Already scaled: Reconstruct must not scale them again (at 1600 px twice over, the
  // occlusion search left its valid range and every reconstruction threw).
  o.scale_pixel_settings_to_image = false;
  const double k = std::max(1.0, image_width / 640.0);
  if (k == 1.0) return o;
  auto scale_int = [k](int px) { return static_cast<int>(std::lround(px * k)); };
  o.extraction.max_line_width_px *= k;
  o.extraction.background_half_window_px = scale_int(o.extraction.background_half_window_px);
  o.segments.max_row_jump_px *= k;
  o.segments.min_row_step_px *= k;
  o.segments.min_segment_length_px = scale_int(o.segments.min_segment_length_px);
  o.segments.smoothing_half_window = scale_int(o.segments.smoothing_half_window);
  o.segments.texture_window_px = scale_int(o.segments.texture_window_px);
  o.extraction.min_shadow_rows = scale_int(o.extraction.min_shadow_rows);
  o.labels.min_island_length_px = scale_int(o.labels.min_island_length_px);
  o.labels.min_top_line_extent_px = scale_int(o.labels.min_top_line_extent_px);
  o.tracking.max_offset_px *= k;
  o.tracking.max_extension_px = scale_int(o.tracking.max_extension_px);
  o.tracking.min_clearance_px *= k;
  o.tracking.lookahead_px = scale_int(o.tracking.lookahead_px);
  o.tracking.along_half_span_px = scale_int(o.tracking.along_half_span_px);
  o.tracking.max_passed_fragment_px = scale_int(o.tracking.max_passed_fragment_px);
  o.holes.max_gap_px *= k;
  o.holes.max_gap_px_when_lines_lost *= k;
  o.mesh.max_image_edge_px *= k;
  o.cleanup.occlusion_search_px *= k;
  o.cleanup.edge_trim_px *= k;
  o.holes.max_row_mismatch_px *= k;
  return o;
}

namespace {
// Reconstruct's stages on photos of the rig's size (checked by the caller); result may already
// hold the working size's fields and the downscaling's time.
void ReconstructAtSize(ReconstructionResult& result, const cv::Mat& laser_bgr, const cv::Mat& texture_bgr,
                       const Rig& rig, const ReconstructionOptions& requested, ProgressSink* progress) {
  const ReconstructionOptions options = requested.scale_pixel_settings_to_image
                                            ? ScaledToImage(requested, laser_bgr.cols)
                                            : requested;
  StageTimer timer(result);
  ReportProgress(progress, 0.0, "extract lines");
  timer.Run("extract lines", [&] { result.peaks = ExtractLinePeaks(laser_bgr, options.extraction, texture_bgr); });
  if (result.peaks.Count() == 0) {
    char msg[300];
    std::snprintf(msg, sizeof msg,
                  "no laser lines found in the laser photo (threshold %.1f); check that the laser "
                  "was on, the exposure, the laser channel, or pass a lower --threshold",
                  result.peaks.threshold_used);
    ThrowNothingToReconstruct(msg);
  }
  ReportProgress(progress, 0.25, "group segments");
  timer.Run("segments", [&] { result.segments = GroupIntoSegments(result.peaks, options.segments); });
  // The samples' triangulation starts on the second core now (see PendingTriangulation).
  PendingTriangulation started;
  auto start_timing = std::chrono::steady_clock::now();
  started.candidates = FindSampleCandidates(result.segments, rig, options.triangulation);
  StartTriangulation(started);
  started.start_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_timing).count();
  ReportProgress(progress, 0.35, "label lines");
  timer.Run("label", [&] { result.labelling = LabelSegments(result.segments, rig, options.labels); });
  start_timing = std::chrono::steady_clock::now();
  HandUnlabelled(started, result.segments, rig, options.triangulation);
  started.start_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_timing).count();
  if (options.tracking.enabled) {
    ReportProgress(progress, 0.45, "track lines");
    timer.Run("track lines", [&] {
      result.num_tracked_peaks = ExtendLabelledLines(result.segments, result.peaks, options.tracking,
                                                     options.segments.smoothing_half_window);
    });
  }
  std::vector<bool> seen(result.labelling.num_lines_in_rig, false);
  for (const Segment& s : result.segments) {
    if (s.line_id >= 0) seen[s.line_id] = true;
  }
  result.num_lines_found = static_cast<int>(std::count(seen.begin(), seen.end(), true));
  FinishFromLabels(result, texture_bgr, rig, requested, progress, &started);  // scales itself
}

}  // namespace

ReconstructionResult Reconstruct(const cv::Mat& laser_bgr, const cv::Mat& photo_texture_bgr, const Rig& rig,
                                 const ReconstructionOptions& requested, ProgressSink* progress) {
  requested.Check();
  if (!rig.raster) ThrowBadInput("rig has no 'raster' section; single-shot reconstruction needs the elevation angles");
  const cv::Size rig_size(rig.camera.image_width, rig.camera.image_height);
  if (laser_bgr.size() != rig_size) ThrowBadInput("laser photo size differs from the rig's image size");
  if (!photo_texture_bgr.empty() && photo_texture_bgr.size() != rig_size) {
    ThrowBadInput("texture photo size differs from the rig's image size");
  }
  ReconstructionResult result;
  result.photo_size = laser_bgr.size();
  cv::Mat texture_bgr = photo_texture_bgr;
  if (!texture_bgr.empty() && requested.alignment.enabled) {
    StageTimer(result).Run("align texture", [&] {
      result.texture_alignment = EstimateTextureShift(laser_bgr, photo_texture_bgr, requested.extraction.laser_channel,
                                                      requested.alignment);
      texture_bgr = AlignedTexture(photo_texture_bgr, result.texture_alignment);
    });
  }
  const cv::Size working = ShrunkToWidth(laser_bgr.size(), requested.max_working_width_px);
  if (working.width > kMaxWorkingWidthPx) {
    ThrowBadInput("the photos are " + std::to_string(working.width) + " px wide; reconstruction runs on photos up to " +
                  std::to_string(kMaxWorkingWidthPx) + " px wide (set a working width, or calibrate at a lower resolution)");
  }
  if (working == laser_bgr.size()) {
    ReconstructAtSize(result, laser_bgr, texture_bgr, rig, requested, progress);
    return result;
  }
  // A large photo: the stages run on a shrunk copy, the mesh keeps the full-size texture (its
  // texture coordinates are fractions of the photo, the same at either size).
  cv::Mat laser_small, texture_small;
  StageTimer(result).Run("downscale", [&] {
    laser_small = ResizedByArea(laser_bgr, working);
    texture_small = ResizedByArea(texture_bgr, working);
  });
  result.working_scale = static_cast<double>(working.width) / laser_bgr.cols;
  ReconstructAtSize(result, laser_small, texture_small, RigForImageSize(rig, working), requested, progress);
  if (!texture_bgr.empty()) result.mesh.texture_bgr = texture_bgr;
  return result;
}

std::string ReconstructionReportJson(const ReconstructionResult& r) {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(3);
  out << "{\n";
  // The photos' size, and the size the stages ran at (ReconstructionOptions::max_working_width_px).
  const cv::Size photo = r.photo_size.empty() ? r.peaks.image_size : r.photo_size;
  out << "  \"image_width\": " << photo.width << ",\n";
  out << "  \"image_height\": " << photo.height << ",\n";
  out << "  \"working_width\": " << r.peaks.image_size.width << ",\n";
  out << "  \"working_height\": " << r.peaks.image_size.height << ",\n";
  // The texture photo's shift and turn against the laser photo (photo pixels, degrees; zero
  // when the photos share too little to tell), its uncertainty, and whether it was moved back.
  out << "  \"texture_shift_px\": [" << r.texture_alignment.shift_px.x << ", " << r.texture_alignment.shift_px.y << "],\n";
  out << "  \"texture_turn_deg\": " << r.texture_alignment.turn_deg << ",\n";
  out << "  \"texture_shift_uncertainty_px\": " << r.texture_alignment.disagreement_px << ",\n";
  out << "  \"texture_aligned\": " << (r.texture_alignment.applied ? "true" : "false") << ",\n";
  out << "  \"threshold\": " << r.peaks.threshold_used << ",\n";
  out << "  \"peaks\": " << r.peaks.Count() << ",\n";
  // The share of peaks clipped in the photo (LinePeaks::num_clipped), and whether it is too many.
  out << "  \"clipped_peak_share\": " << r.peaks.ClippedShare() << ",\n";
  out << "  \"overexposed\": " << (r.peaks.Overexposed() ? "true" : "false") << ",\n";
  out << "  \"segments\": " << r.segments.size() << ",\n";
  out << "  \"segments_labelled\": " << r.labelling.num_labelled_segments << ",\n";
  out << "  \"segments_dropped\": " << r.labelling.num_dropped_segments << ",\n";
  // Labelling step 9: the share of lit gaps spanning lost lines, and what its consensus dropped.
  out << "  \"lost_line_share\": " << r.labelling.lost_line_share << ",\n";
  out << "  \"segments_dropped_by_consensus\": " << r.labelling.consensus_dropped_segments.size() << ",\n";
  out << "  \"reference_column\": " << r.labelling.reference_column << ",\n";
  out << "  \"lines_in_rig\": " << r.labelling.num_lines_in_rig << ",\n";
  out << "  \"lines_found\": " << r.num_lines_found << ",\n";
  out << "  \"peaks_tracked\": " << r.num_tracked_peaks << ",\n";
  out << "  \"samples\": " << r.samples.size() << ",\n";
  out << "  \"samples_removed\": " << r.cleanup.removed.size() << ",\n";
  out << "  \"samples_filled\": " << r.filled.size() << ",\n";
  out << "  \"vertices\": " << r.mesh.NumVertices() << ",\n";
  out << "  \"triangles\": " << r.mesh.NumFaces() << ",\n";
  out << "  \"timings_ms\": {";
  double total = 0.0;
  for (size_t i = 0; i < r.stage_ms.size(); ++i) {
    out << (i ? ", " : "") << "\"" << r.stage_ms[i].first << "\": " << r.stage_ms[i].second;
    total += r.stage_ms[i].second;
  }
  out << (r.stage_ms.empty() ? "" : ", ") << "\"total\": " << total << "}\n";
  out << "}\n";
  return out.str();
}

}  // namespace lasersnap
