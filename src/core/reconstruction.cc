// The whole single-shot pipeline (paper sections 4.1-4.3), stage by stage with timings.
#include "lasersnap/core/reconstruction.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <future>
#include <memory>
#include <sstream>

#include "lasersnap/core/delaunay_2.h"
#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"

namespace lasersnap {

void ReconstructionOptions::Check() const {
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

void CheckWorkingVolume(const ReconstructionResult& result, const Rig& rig, const LabelOptions& options) {
  if (result.samples.empty()) return;
  std::vector<float> z;
  z.reserve(result.samples.size());
  for (const Sample3D& s : result.samples) z.push_back(s.point_in_cam_mm[2]);
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  const double median = z[z.size() / 2];
  const auto [lo, hi] = WorkingDepthRangeMm(rig, options);
  if (median < lo || median > hi) {
    char msg[400];
    std::snprintf(msg, sizeof msg,
                  "top-most laser line not found: taking the top-most visible line as line 1 puts "
                  "the surface at %.0f mm, outside the rig's working volume %.0f-%.0f mm; make sure "
                  "the top line falls on the object",
                  median, lo, hi);
    ThrowNothingToReconstruct(msg);
  }
}

// The image-plane Delaunay triangulation of the samples, built on a second core and always the
// same way: the untracked samples at once (along a spatial sort), then the tracked ones
// inserted in the order of the samples. Reconstruct starts it before line tracking, from the
// samples of the labelled lines as they are then (line tracking only adds peaks: the lines' own
// samples stay as they were), so that it overlaps tracking, triangulation and the cleanup's
// tests along the lines; ReconstructFromLabels starts it after triangulation. Both give the
// same triangulation, hence the same mesh.
struct PendingTriangulation {
  std::future<std::unique_ptr<EditableDelaunay2D>> building;
  std::vector<Sample3D> untracked;  // what it is built of; its ids index these
  double start_ms = 0.0;            // time taken to start it (triangulating the samples)
};

PendingTriangulation StartTriangulation(std::vector<Sample3D> untracked) {
  PendingTriangulation t;
  t.untracked = std::move(untracked);
  std::vector<cv::Point2d> pixels;
  pixels.reserve(t.untracked.size());
  for (const Sample3D& s : t.untracked) pixels.emplace_back(s.pixel[0], s.pixel[1]);
  t.building = std::async(std::launch::async, [pixels = std::move(pixels)] {
    return std::make_unique<EditableDelaunay2D>(pixels);
  });
  return t;
}

std::vector<Sample3D> Untracked(const std::vector<Sample3D>& samples) {
  std::vector<Sample3D> out;
  out.reserve(samples.size());
  for (const Sample3D& s : samples) {
    if (!s.tracked) out.push_back(s);
  }
  return out;
}

// For each of pending's samples, the index of the same sample in samples; empty if they are not
// the untracked samples of samples, in order.
std::vector<int> MatchUntracked(const std::vector<Sample3D>& samples, const PendingTriangulation& pending) {
  std::vector<int> index(pending.untracked.size(), -1);
  size_t j = 0;
  for (size_t i = 0; i < samples.size(); ++i) {
    if (samples[i].tracked) continue;
    if (j == index.size()) return {};
    const Sample3D& before = pending.untracked[j];
    if (before.pixel != samples[i].pixel || before.segment != samples[i].segment) return {};
    index[j++] = static_cast<int>(i);
  }
  if (j != index.size()) return {};
  return index;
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
  timer.Run("triangulate", [&] { result.samples = TriangulateSegments(result.segments, rig, options.triangulation); });
  if (started) result.stage_ms.back().second += started->start_ms;
  CheckWorkingVolume(result, rig, options.labels);
  // The cleanup judges the triangulation's triangles and removes the outliers from it, and the
  // filled samples are inserted after: it is then the triangulation of exactly the samples that
  // remain, which the mesh takes.
  PendingTriangulation own;
  std::vector<int> index = started ? MatchUntracked(result.samples, *started) : std::vector<int>{};
  if (index.empty()) {  // ReconstructFromLabels; or, were tracking to change the lines' own samples, anew
    own = StartTriangulation(Untracked(result.samples));
    index = MatchUntracked(result.samples, own);
  }
  PendingTriangulation& pending = own.building.valid() ? own : *started;
  std::unique_ptr<EditableDelaunay2D> dt;
  auto triangulation = [&]() -> EditableDelaunay2D& {
    if (!dt) {
      dt = pending.building.get();
      dt->Renumber(index);
      for (size_t i = 0; i < result.samples.size(); ++i) {
        const Sample3D& s = result.samples[i];
        if (s.tracked) dt->Insert({s.pixel[0], s.pixel[1]}, static_cast<int>(i));
      }
    }
    return *dt;
  };
  ReportProgress(progress, 0.65, "remove outliers");
  timer.Run("remove outliers", [&] { result.cleanup = RemoveOutliers(result.samples, options.cleanup, triangulation); });
  ReportProgress(progress, 0.75, "fill holes");
  timer.Run("fill holes", [&] {
    std::vector<cv::Point2f> unplaced;
    // Lines, not fragments (five islands' length, 40 peaks at 640 px): the dropped specks of
    // a dark patch or a dim rim must not keep its holes open (with 2 or 3 islands, the harsh
    // tilted plane and sphere lost 0.5-1 % of coverage; the dropped lips are 42-107 peaks).
    const size_t min_line = static_cast<size_t>(5 * options.labels.min_island_length_px);
    std::vector<char> in_patch(result.segments.size(), 0);
    for (const int s : result.labelling.ambiguous_patch_segments) {
      if (s < static_cast<int>(in_patch.size())) in_patch[s] = 1;
    }
    // The lines of a dropped patch are lines, however short (the lower lip's bottom one).
    for (size_t i = 0; i < result.segments.size(); ++i) {
      const Segment& s = result.segments[i];
      if (s.line_id >= 0 || (s.peaks.size() < min_line && !in_patch[i])) continue;
      for (const LinePeak& p : s.peaks) unplaced.emplace_back(static_cast<float>(p.u), p.v);
    }
    result.filled = FillHoles(result.cleanup.kept, rig, options.holes, unplaced);
  });
  ReportProgress(progress, 0.85, "mesh");
  timer.Run("mesh", [&] {
    EditableDelaunay2D& dt = triangulation();
    const int n = static_cast<int>(result.samples.size());
    for (size_t k = 0; k < result.filled.size(); ++k) {
      dt.Insert({result.filled[k].pixel[0], result.filled[k].pixel[1]}, n + static_cast<int>(k));
    }
    std::vector<Sample3D> all = result.samples;  // removed ones stay unreferenced
    all.insert(all.end(), result.filled.begin(), result.filled.end());
    result.mesh = BuildMeshFromTriangles(all, dt.Faces(), rig, texture_bgr, options.mesh);
  });
  ReportProgress(progress, 1.0, "done");
}

}  // namespace

void ReconstructFromLabels(ReconstructionResult& result, const cv::Mat& texture_bgr, const Rig& rig,
                           const ReconstructionOptions& options, ProgressSink* progress) {
  FinishFromLabels(result, texture_bgr, rig, options, progress, nullptr);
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
  o.holes.max_gap_px *= k;
  o.cleanup.occlusion_search_px *= k;
  o.cleanup.edge_trim_px *= k;
  o.holes.max_row_mismatch_px *= k;
  return o;
}

ReconstructionResult Reconstruct(const cv::Mat& laser_bgr, const cv::Mat& texture_bgr, const Rig& rig,
                                 const ReconstructionOptions& requested, ProgressSink* progress) {
  requested.Check();
  const ReconstructionOptions options = requested.scale_pixel_settings_to_image
                                            ? ScaledToImage(requested, laser_bgr.cols)
                                            : requested;
  if (!rig.raster) ThrowBadInput("rig has no 'raster' section; single-shot reconstruction needs the elevation angles");
  const cv::Size rig_size(rig.camera.image_width, rig.camera.image_height);
  if (laser_bgr.size() != rig_size) ThrowBadInput("laser photo size differs from the rig's image size");
  if (!texture_bgr.empty() && texture_bgr.size() != rig_size) {
    ThrowBadInput("texture photo size differs from the rig's image size");
  }
  ReconstructionResult result;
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
  ReportProgress(progress, 0.35, "label lines");
  timer.Run("label", [&] { result.labelling = LabelSegments(result.segments, rig, options.labels); });
  PendingTriangulation started;
  if (options.tracking.enabled) {
    const auto t0 = std::chrono::steady_clock::now();
    started = StartTriangulation(TriangulateSegments(result.segments, rig, options.triangulation));
    started.start_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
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
  FinishFromLabels(result, texture_bgr, rig, requested, progress,  // scales itself
                   options.tracking.enabled ? &started : nullptr);
  return result;
}

std::string ReconstructionReportJson(const ReconstructionResult& r) {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(3);
  out << "{\n";
  out << "  \"image_width\": " << r.peaks.image_size.width << ",\n";
  out << "  \"image_height\": " << r.peaks.image_size.height << ",\n";
  out << "  \"threshold\": " << r.peaks.threshold_used << ",\n";
  out << "  \"peaks\": " << r.peaks.Count() << ",\n";
  out << "  \"segments\": " << r.segments.size() << ",\n";
  out << "  \"segments_labelled\": " << r.labelling.num_labelled_segments << ",\n";
  out << "  \"segments_dropped\": " << r.labelling.num_dropped_segments << ",\n";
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
