#include "lasersnap/turntable/scan.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <sstream>

#include "lasersnap/core/error.h"
#include "lasersnap/io/image_io.h"

namespace lasersnap::turntable {

namespace fs = std::filesystem;

namespace {

double MsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

bool IsImageFile(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".tif" || ext == ".tiff" ||
         ext == ".bmp";
}

}  // namespace

std::vector<fs::path> ListFrameFiles(const fs::path& dir, const std::string& option) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    ThrowBadInput(option + " " + dir.string() + ": not a folder; give the folder holding the frames");
  }
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (entry.is_regular_file() && IsImageFile(entry.path())) files.push_back(entry.path());
  }
  if (ec) ThrowBadInput(option + " " + dir.string() + ": cannot list the folder (" + ec.message() + ")");
  std::sort(files.begin(), files.end(),
            [](const fs::path& a, const fs::path& b) { return a.filename().string() < b.filename().string(); });
  if (files.empty()) ThrowBadInput(option + " " + dir.string() + ": holds no image (.png, .jpg, .tif, .bmp)");
  return files;
}

void ScanOptions::Check() const {
  frame.Check();
  merge.Check();
  surface.Check();
  if (lasers.empty()) ThrowUsage("no laser selected");
  if (frame_stride < 1) ThrowUsage("--frame-stride must be >= 1");
  repeats.Check();
}

void RepeatedFrameOptions::Check() const {
  if (!(max_shift_px >= 0.0) || !(typical_share >= 0.0)) ThrowUsage("repeated-frame limits must be >= 0");
  if (min_common_rows < 1) ThrowUsage("repeated-frame detection needs at least 1 common row");
}

namespace {

// Shared driver: get_frame(i) returns the raw laser photo (and colour photo) of frame i.
template <typename GetFrame>
ScanResult Scan(size_t num_frames, const GetFrame& get_frame, const Rig& rig, const ScanOptions& options,
                ProgressSink* progress) {
  options.Check();
  ValidateRig(rig, "rig");
  if (!rig.turntable) ThrowBadInput("rig: no 'turntable' section (axis_point_mm, axis_direction, step_deg)");
  for (const LaserView& view : options.lasers) {
    if (view.laser_index < 0 || view.laser_index >= static_cast<int>(rig.laser_planes.size())) {
      ThrowUsage("--laser " + std::to_string(view.laser_index) + " is out of range: the rig has " +
                 std::to_string(rig.laser_planes.size()) + " laser plane(s)");
    }
  }
  ScanResult result;
  auto t0 = std::chrono::steady_clock::now();
  std::vector<size_t> used;
  if (!options.frame_positions.empty() && options.frame_positions.size() != num_frames) {
    ThrowUsage("frame positions list has " + std::to_string(options.frame_positions.size()) +
               " entries for " + std::to_string(num_frames) + " frames");
  }
  for (size_t i = 0; i < num_frames; i += options.frame_stride) {
    if (!options.frame_positions.empty() && !std::isfinite(options.frame_positions[i])) continue;
    used.push_back(i);
  }
  // per_view[j][w]: points of used frame j seen through laser view w (rows in order).
  const size_t num_views = options.lasers.size();
  std::vector<std::vector<std::vector<ScanPoint>>> per_view(used.size(), std::vector<std::vector<ScanPoint>>(num_views));
  std::atomic<int> done{0};
  std::mutex error_mutex;
  std::exception_ptr first_error;
  std::atomic<int64_t> read_us{0}, lines_us{0};
  ReportProgress(progress, 0.0, "process frames");
  cv::parallel_for_(cv::Range(0, static_cast<int>(used.size())), [&](const cv::Range& r) {
    for (int j = r.start; j < r.end; ++j) {
      try {
        CheckCancel(progress);
        const size_t i = used[j];
        auto t_read = std::chrono::steady_clock::now();
        auto [laser_raw, color_raw] = get_frame(i);
        auto t_lines = std::chrono::steady_clock::now();
        read_us += std::chrono::duration_cast<std::chrono::microseconds>(t_lines - t_read).count();
        const std::string what = "frame " + std::to_string(i);
        const cv::Mat laser = PrepareImageForRig(laser_raw, rig, what, options.allow_rescale);
        cv::Mat color;
        if (!color_raw.empty()) color = PrepareImageForRig(color_raw, rig, what + " (colour)", options.allow_rescale);
        for (size_t w = 0; w < num_views; ++w) {
          const LaserView& view = options.lasers[w];
          FrameOptions fo = options.frame;
          fo.line.u_begin = view.u_begin;
          fo.line.u_end = view.u_end;
          const double position = options.frame_positions.empty() ? static_cast<double>(i) : options.frame_positions[i];
          per_view[j][w] = ProcessFrame(laser, color, rig, view.laser_index, position, fo);
        }
        lines_us += std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now() - t_lines)
                        .count();
        const int n = ++done;
        if (progress != nullptr && j % 4 == 0) {
          progress->Update(0.6 * n / static_cast<double>(used.size()), "process frames");
        }
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!first_error) first_error = std::current_exception();
      }
    }
  });
  if (first_error) std::rethrow_exception(first_error);
  result.read_thread_ms = read_us.load() / 1000.0;
  result.lines_thread_ms = lines_us.load() / 1000.0;
  // Repeated frames: the line of each used frame against the previous one, row by row.
  std::vector<char> skip(used.size(), 0);
  if (options.repeats.detect) {
    result.frame_shift_px.assign(used.size(), std::nan(""));
    for (size_t j = 1; j < used.size(); ++j) {
      std::vector<double> shifts;
      for (size_t w = 0; w < num_views; ++w) {
        const auto& a = per_view[j - 1][w];
        const auto& b = per_view[j][w];
        size_t ia = 0, ib = 0;
        while (ia < a.size() && ib < b.size()) {
          const float va = a[ia].pixel[1], vb = b[ib].pixel[1];
          if (va < vb) {
            ++ia;
          } else if (vb < va) {
            ++ib;
          } else {
            shifts.push_back(std::abs(a[ia].pixel[0] - b[ib].pixel[0]));
            ++ia;
            ++ib;
          }
        }
      }
      if (static_cast<int>(shifts.size()) < options.repeats.min_common_rows) continue;
      const size_t mid = shifts.size() / 2;
      std::nth_element(shifts.begin(), shifts.begin() + mid, shifts.end());
      result.frame_shift_px[j] = shifts[mid];
    }
    std::vector<double> finite;
    for (double x : result.frame_shift_px) {
      if (std::isfinite(x)) finite.push_back(x);
    }
    if (!finite.empty()) {
      std::nth_element(finite.begin(), finite.begin() + finite.size() / 2, finite.end());
      const double typical = finite[finite.size() / 2];
      for (size_t j = 1; j < used.size(); ++j) {
        const double shift = result.frame_shift_px[j];
        if (std::isfinite(shift) && shift < options.repeats.max_shift_px &&
            shift < options.repeats.typical_share * typical) {
          result.repeated_frames.push_back(static_cast<int>(used[j]));
          skip[j] = options.repeats.skip;
        }
      }
    }
  }
  result.frames_used = 0;
  for (size_t j = 0; j < used.size(); ++j) {
    if (skip[j]) continue;
    ++result.frames_used;
    for (const auto& pts : per_view[j]) result.points.insert(result.points.end(), pts.begin(), pts.end());
  }
  result.stage_ms.emplace_back("process frames", MsSince(t0));
  if (result.points.empty()) {
    ThrowNothingToReconstruct("no laser line found in any of the " + std::to_string(used.size()) +
                              " frames inside the region of interest (check --laser, --threshold, the rig)");
  }
  ReportProgress(progress, 0.6, "merge");
  t0 = std::chrono::steady_clock::now();
  result.cloud = MergeAndOrient(result.points, options.merge, &result.merge_stats);
  result.stage_ms.emplace_back("merge + normals", MsSince(t0));
  if (!options.points_only) {
    ReportProgress(progress, 0.7, "surface");
    SurfaceOptions so = options.surface;
    if (so.base.enabled) {
      // Base plane from the rig: up and axis point in the object frame (frame 0 = camera).
      so.base.up_in_object = TableUp(*rig.turntable);
      so.base.axis_point_in_object_mm = rig.turntable->axis_point_in_cam_mm;
    }
    result.mesh = ReconstructSurface(result.cloud, so, &result.stage_ms);
  }
  ReportProgress(progress, 1.0, "done");
  return result;
}

}  // namespace

ScanResult ScanFromImages(const std::vector<cv::Mat>& frames, const std::vector<cv::Mat>& color_frames,
                          const Rig& rig, const ScanOptions& options, ProgressSink* progress) {
  if (!color_frames.empty() && color_frames.size() != frames.size()) {
    ThrowBadInput("the colour frames (" + std::to_string(color_frames.size()) + ") do not match the laser frames (" +
                  std::to_string(frames.size()) + ")");
  }
  return Scan(
      frames.size(),
      [&](size_t i) { return std::make_pair(frames[i], color_frames.empty() ? cv::Mat() : color_frames[i]); },
      rig, options, progress);
}

ScanResult ScanFromFiles(const std::vector<fs::path>& frames, const std::vector<fs::path>& color_frames,
                         const Rig& rig, const ScanOptions& options, ProgressSink* progress) {
  if (!color_frames.empty() && color_frames.size() != frames.size()) {
    ThrowBadInput("--color-frames holds " + std::to_string(color_frames.size()) + " images but --frames holds " +
                  std::to_string(frames.size()) + "; give one laser-off frame per laser frame");
  }
  return Scan(
      frames.size(),
      [&](size_t i) {
        cv::Mat laser = ReadImageBgr(frames[i], "--frames");
        cv::Mat color = color_frames.empty() ? cv::Mat() : ReadImageBgr(color_frames[i], "--color-frames");
        return std::make_pair(laser, color);
      },
      rig, options, progress);
}

ScanResult ScanFromSource(size_t num_frames, const FrameSource& get_frame, const Rig& rig,
                          const ScanOptions& options, ProgressSink* progress) {
  if (!get_frame) ThrowUsage("no frame source");
  return Scan(num_frames, get_frame, rig, options, progress);
}

Mesh CloudAsMesh(const OrientedCloud& cloud) {
  Mesh mesh;
  mesh.vertices_mm = cloud.points_mm;
  mesh.normals = cloud.normals;
  mesh.colors_rgb = cloud.colors_rgb;
  return mesh;
}

std::string ScanReportJson(const ScanResult& r) {
  std::ostringstream s;
  s << "{\n  \"frames\": " << r.frames_used << ",\n  \"points\": " << r.points.size()
    << ",\n  \"statistical_outliers\": " << r.merge_stats.statistical_outliers
    << ",\n  \"radius_outliers\": " << r.merge_stats.radius_outliers
    << ",\n  \"plane_outliers\": " << r.merge_stats.plane_outliers
    << ",\n  \"merged_points\": " << r.cloud.size() << ",\n  \"mesh_vertices\": " << r.mesh.NumVertices()
    << ",\n  \"mesh_faces\": " << r.mesh.NumFaces() << ",\n  \"repeated_frames\": [";
  for (size_t i = 0; i < r.repeated_frames.size(); ++i) s << (i ? ", " : "") << r.repeated_frames[i];
  s << "]";
  if (r.mesh.NumFaces() > 0) {
    const TopologyReport t = CheckTopology(r.mesh);
    s << ",\n  \"watertight\": " << (t.Watertight() ? "true" : "false")
      << ",\n  \"boundary_edges\": " << t.boundary_edges << ",\n  \"non_manifold_edges\": " << t.non_manifold_edges;
  }
  s << ",\n  \"stage_ms\": {";
  for (size_t i = 0; i < r.stage_ms.size(); ++i) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.1f", r.stage_ms[i].second);
    s << (i ? ", " : "") << "\"" << r.stage_ms[i].first << "\": " << buf;
  }
  s << "}\n}\n";
  return s.str();
}

}  // namespace lasersnap::turntable
