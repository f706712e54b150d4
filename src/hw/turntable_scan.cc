#include "lasersnap/hw/turntable_scan.h"

#include <chrono>
#include <cstdio>
#include <fstream>

#include "lasersnap/core/error.h"
#include "lasersnap/hw/hw_error.h"
#include "lasersnap/io/atomic_file.h"
#include "lasersnap/io/mesh_io.h"
#include "lasersnap/io/rig_file.h"
#include "lasersnap/sim/turntable_render.h"
#include "lasersnap/turntable/surface.h"

namespace lasersnap::hw {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

void TurntableScanOptions::Check() const {
  if (output_dir.empty()) ThrowUsage("--output-dir is required");
  if (frames_per_turn < 4 || frames_per_turn > 10000) ThrowUsage("--frames must be 4..10000");
  if (lasers.empty()) ThrowUsage("--lasers needs at least one laser (0, 1 or 0,1)");
  for (const int l : lasers) {
    if (l < 0 || l > 1) ThrowUsage("--lasers: laser index must be 0 or 1");
  }
  if (!mesh_name.empty() && !IsMeshExtension(mesh_name)) {
    ThrowUsage("--mesh '" + mesh_name + "' must end in .ply, .obj or .stl");
  }
}

namespace {

std::string FrameName(int k, const std::string& ext) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "frame_%04d", k);
  return buf + ext;
}

void SaveFrame(const CapturedImage& image, const fs::path& path) {
  WriteFileAtomically(path, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    out.write(reinterpret_cast<const char*>(image.encoded.data()),
              static_cast<std::streamsize>(image.encoded.size()));
    if (!out) throw Error(ExitCode::kOther, "cannot write " + path.string());
  });
}

}  // namespace

TurntableScanController::TurntableScanController(TurntableBoard& board, Camera& camera, Rig rig,
                                                 TurntableScanOptions options)
    : board_(board), camera_(camera), rig_(std::move(rig)), options_(std::move(options)) {}

TurntableScanResult TurntableScanController::Run(ProgressSink* progress) {
  options_.Check();
  if (!rig_.turntable) ThrowBadInput("the rig has no 'turntable' section (axis); calibrate first");
  for (const int l : options_.lasers) {
    if (l >= static_cast<int>(rig_.laser_planes.size())) {
      ThrowBadInput("the rig has no laser plane for laser " + std::to_string(l));
    }
  }
  CheckOutputPathWritable(options_.output_dir / "x", "--output-dir");
  TurntableScanResult result;
  const int n = options_.frames_per_turn;
  const double step_deg = 360.0 / n;
  rig_.turntable->step_deg = step_deg;

  // The rig first: the frames on disk are always described by it, even after a failure.
  result.rig_path = options_.output_dir / "rig.yml";
  WriteRigFile(rig_, result.rig_path);
  for (const int l : options_.lasers) {
    result.laser_dirs.push_back(options_.output_dir / "frames" / ("laser" + std::to_string(l)));
    fs::create_directories(result.laser_dirs.back());
  }
  if (options_.color_frames) {
    result.color_dir = options_.output_dir / "frames" / "color";
    fs::create_directories(*result.color_dir);
  }

  const auto t0 = Clock::now();
  auto all_lasers_off = [&] {
    for (int l = 0; l < board_.NumLasers(); ++l) board_.SetLaser(l, false);
  };
  const double capture_share = options_.mesh_name.empty() ? 1.0 : 0.6;
  try {
    ReportProgress(progress, 0.0, "home");
    board_.SetMotor(true);
    board_.SetOrigin();
    all_lasers_off();
    for (int k = 0; k < n; ++k) {
      ReportProgress(progress, capture_share * k / n, "capture");
      if (k > 0) board_.RotateTo(k * step_deg);
      for (size_t i = 0; i < options_.lasers.size(); ++i) {
        const int l = options_.lasers[i];
        board_.SetLaser(l, true);
        const CapturedImage image = camera_.Capture();
        SaveFrame(image, result.laser_dirs[i] / FrameName(k, image.extension));  // kept even if
        board_.SetLaser(l, false);  // the board fails right after
      }
      if (options_.color_frames) {
        const CapturedImage image = camera_.Capture();
        SaveFrame(image, *result.color_dir / FrameName(k, image.extension));
      }
      result.frames_captured = k + 1;
    }
    all_lasers_off();
    board_.SetMotor(false);
  } catch (const HardwareError& e) {
    try {
      all_lasers_off();
    } catch (...) {
      // The board may be what failed.
    }
    throw HardwareError(e.kind(), std::string(e.what()) + "; the frames captured so far are "
                                      "kept in " + (options_.output_dir / "frames").string() +
                                      " (" + std::to_string(result.frames_captured) + " of " +
                                      std::to_string(n) + " steps complete) with " +
                                      result.rig_path.string());
  }
  result.capture_s = std::chrono::duration<double>(Clock::now() - t0).count();
  if (options_.mesh_name.empty()) {
    ReportProgress(progress, 1.0, "done");
    return result;
  }

  // Process: each laser's frames against its own plane, merged into one cloud, then meshed.
  ReportProgress(progress, capture_share, "process");
  const auto t1 = Clock::now();
  std::vector<fs::path> color_files;
  if (result.color_dir) color_files = turntable::ListFrameFiles(*result.color_dir, "color frames");
  std::vector<turntable::ScanPoint> points;
  for (size_t i = 0; i < options_.lasers.size(); ++i) {
    turntable::ScanOptions o = options_.processing;
    o.lasers = {turntable::LaserView{options_.lasers[i], 0, 0}};
    o.points_only = true;
    const turntable::ScanResult r = turntable::ScanFromFiles(
        turntable::ListFrameFiles(result.laser_dirs[i], "frames"), color_files, rig_, o, nullptr);
    points.insert(points.end(), r.points.begin(), r.points.end());
    ReportProgress(progress, capture_share + 0.2 * (i + 1) / options_.lasers.size(), "process");
  }
  if (points.empty()) {
    ThrowNothingToReconstruct("no laser line found in any frame of " +
                              (options_.output_dir / "frames").string() +
                              ": check the laser, the exposure and the rig's laser planes");
  }
  const turntable::OrientedCloud cloud =
      turntable::MergeAndOrient(points, options_.processing.merge, nullptr);
  ReportProgress(progress, 0.85, "mesh");
  const Mesh mesh = turntable::ReconstructSurface(cloud, options_.processing.surface, nullptr);
  const fs::path mesh_path = options_.output_dir / options_.mesh_name;
  WriteMesh(mesh, mesh_path);
  result.mesh_path = mesh_path;
  result.num_points = points.size();
  result.num_vertices = mesh.NumVertices();
  result.num_faces = mesh.NumFaces();
  result.process_s = std::chrono::duration<double>(Clock::now() - t1).count();
  ReportProgress(progress, 1.0, "done");
  return result;
}

SimTurntableCamera MakeSimTurntableCamera(std::shared_ptr<SimTableState> table,
                                          int frames_per_turn, cv::Size image_size,
                                          const std::string& imaging) {
  sim::VirtualTurntableOptions o;
  o.image_size = image_size;
  o.num_frames = frames_per_turn;
  auto tt = std::make_shared<sim::VirtualTurntable>(sim::MakeVirtualTurntable(o));
  const sim::TurntableImaging im =
      imaging == "clean" ? sim::CleanTurntableImaging() : sim::RealisticTurntableImaging();
  SimTurntableCamera cam;
  cam.keep_alive = tt;
  cam.rig = tt->rig;
  cam.frames = [tt, im, table](int shot, double) -> cv::Mat {
    const double angle = table->angle_deg.load();
    int laser = -1;
    for (int l = 0; l < 2; ++l) {
      if (table->laser[l]) {
        laser = l;
        break;
      }
    }
    const sim::TurntableScene scene(*tt, angle, true);
    return sim::RenderTurntableImage(*tt, scene, laser, im,
                                     im.seed + static_cast<unsigned>(shot < 0 ? 0 : shot));
  };
  return cam;
}

}  // namespace lasersnap::hw
