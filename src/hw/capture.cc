#include "lasersnap/hw/capture.h"

#include <chrono>
#include <cmath>
#include <ctime>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <thread>

#include <opencv2/imgproc.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/hw/hw_error.h"
#include "lasersnap/io/atomic_file.h"
#include "lasersnap/io/mesh_io.h"
#include "lasersnap/io/rig_file.h"

namespace lasersnap::hw {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

RedLineStats MeasureRedLines(const cv::Mat& bgr, const RedLineOptions& options) {
  RedLineStats stats;
  if (bgr.empty() || bgr.type() != CV_8UC3) return stats;
  std::vector<cv::Mat> ch;
  cv::split(bgr, ch);
  cv::Mat other, redness;
  cv::max(ch[0], ch[1], other);
  cv::subtract(ch[2], other, redness, cv::noArray(), CV_32F);  // may be negative
  cv::GaussianBlur(redness, redness, cv::Size(1, 3), 0.0);
  stats.columns = redness.cols;
  long total_lines = 0;
  for (int u = 0; u < redness.cols; ++u) {
    int lines = 0;
    for (int v = 1; v + 1 < redness.rows; ++v) {
      const float r = redness.at<float>(v, u);
      if (r < options.min_redness) continue;
      if (!(r > redness.at<float>(v - 1, u) && r >= redness.at<float>(v + 1, u))) continue;
      // Half-maximum width of the ridge across the column.
      const float half = r * 0.5f;
      int top = v, bottom = v;
      while (top > 0 && redness.at<float>(top - 1, u) > half && v - top < 64) --top;
      while (bottom + 1 < redness.rows && redness.at<float>(bottom + 1, u) > half &&
             bottom - v < 64) {
        ++bottom;
      }
      if (bottom - top + 1 <= options.max_width_px) ++lines;
    }
    if (lines > 0) {
      ++stats.columns_with_lines;
      total_lines += lines;
    }
  }
  stats.column_fraction =
      stats.columns > 0 ? static_cast<double>(stats.columns_with_lines) / stats.columns : 0.0;
  stats.mean_lines_per_column =
      stats.columns_with_lines > 0 ? static_cast<double>(total_lines) / stats.columns_with_lines
                                   : 0.0;
  return stats;
}

void CaptureOptions::Check() const {
  if (output_dir.empty()) ThrowUsage("--output-dir is required");
  if (laser_on_ms < 1 || laser_on_ms > 1000) ThrowUsage("--laser-ms must be 1..1000");
  if (delay_ms < 0 || delay_ms > 1000) ThrowUsage("--delay-ms must be 0..1000");
  if (reconstruct && !rig_path) ThrowUsage("--reconstruct needs --rig RIG.yml");
  if (!IsMeshExtension("x" + mesh_extension)) {
    ThrowUsage("mesh format '" + mesh_extension + "' is not .ply, .obj or .stl");
  }
  reconstruction.Check();
}

std::string NextPairName(const fs::path& dir, const std::string& prefix) {
  for (int n = 1; n < 100000; ++n) {
    std::ostringstream name;
    name << prefix << "_" << std::setw(4) << std::setfill('0') << n;
    bool used = false;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(dir, ec)) {
      if (entry.path().filename().string().rfind(name.str() + "_", 0) == 0 ||
          entry.path().stem().string() == name.str()) {
        used = true;
        break;
      }
    }
    if (!used) return name.str();
  }
  throw Error(ExitCode::kOther, "no free pair name left in " + dir.string());
}

namespace {

std::string JsonEscape(const std::string& s) {
  std::string out;
  for (const char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof(buf), "\\u%04x", c);
          out += buf;
        } else {
          out += c;
        }
    }
  }
  return "\"" + out + "\"";
}

std::string UtcNowIso8601() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

void WriteBytes(const fs::path& path, const std::vector<uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw Error(ExitCode::kOther, "cannot write " + path.string());
}

void WriteText(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  if (!out) throw Error(ExitCode::kOther, "cannot write " + path.string());
}

std::string StatsJson(const RedLineStats& s) {
  std::ostringstream o;
  o << "{\"column_fraction\": " << s.column_fraction
    << ", \"mean_lines_per_column\": " << s.mean_lines_per_column << "}";
  return o.str();
}

}  // namespace

CaptureController::CaptureController(Camera& camera, RasterController& controller,
                                     CaptureOptions options)
    : camera_(camera), controller_(controller), options_(std::move(options)) {}

CaptureResult CaptureController::Run(ProgressSink* progress) {
  options_.Check();
  CheckOutputPathWritable(options_.output_dir / "x", "--output-dir");
  const auto t0 = Clock::now();
  CaptureResult result;

  // A bad rig is found before the shutter fires, not after.
  std::optional<Rig> rig;
  if (options_.rig_path) rig = ReadRigFile(*options_.rig_path);

  ReportProgress(progress, 0.02, "connect");
  const std::string firmware = controller_.Version();
  const CameraInfo info = camera_.Info();
  const std::map<std::string, std::string> settings = camera_.GetSettings();
  const double exposure_ms = camera_.ExposureMs();
  if (exposure_ms > 0.0 && exposure_ms < options_.laser_on_ms + options_.delay_ms) {
    throw HardwareError(HwErrorKind::kRefused,
                        "the camera's shutter (" + settings.at("shutter") +
                            " s) is shorter than the laser raster (" +
                            std::to_string(options_.laser_on_ms + options_.delay_ms) +
                            " ms): set a slower shutter, e.g. 1/30");
  }
  controller_.SetLaserOnMs(options_.laser_on_ms);
  controller_.SetDelayMs(options_.delay_ms);

  ReportProgress(progress, 0.08, "arm");
  controller_.Arm();
  CapturedImage texture, laser;
  try {
    ReportProgress(progress, 0.12, "texture photo");
    texture = camera_.Capture();
    const RasterControllerStatus after_texture = controller_.Status();
    if (after_texture.state == "armed") {
      throw HardwareError(HwErrorKind::kRefused,
                          "the raster controller saw no flash signal from the camera: check "
                          "the hot-shoe cable and that the flash mode is on");
    }
    ReportProgress(progress, 0.35, "laser photo");
    laser = camera_.Capture();
    // The laser finishes laser_on_ms after the mirror mark; wait for the verdict.
    const auto deadline = Clock::now() + std::chrono::milliseconds(options_.sequence_timeout_ms);
    RasterControllerStatus status = controller_.Status();
    while (status.state != "idle" && Clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      status = controller_.Status();
    }
    result.controller_status = status;
    if (status.state != "idle" || status.result != "ok") {
      throw HardwareError(HwErrorKind::kRefused,
                          "the raster controller did not complete the laser shot (state=" +
                              status.state + " result=" + status.result +
                              "): check the mirror position sensor and the flash cable");
    }
  } catch (...) {
    try {
      controller_.Disarm();
    } catch (...) {
      // The controller may be the thing that failed; the original error is what matters.
    }
    throw;
  }
  if (texture.bgr.size() != laser.bgr.size()) {
    throw HardwareError(HwErrorKind::kRefused, "the two photos differ in size: the camera "
                                               "changed its image format between them");
  }

  ReportProgress(progress, 0.55, "verify");
  result.laser_lines = MeasureRedLines(laser.bgr, options_.check.lines);
  result.texture_lines = MeasureRedLines(texture.bgr, options_.check.lines);
  if (options_.verify) {
    const PairCheckOptions& c = options_.check;
    if (result.laser_lines.column_fraction < c.min_laser_column_fraction ||
        result.laser_lines.mean_lines_per_column < c.min_lines_per_column) {
      std::ostringstream msg;
      msg << "the laser photo shows no laser raster (lines in "
          << std::lround(100 * result.laser_lines.column_fraction)
          << " % of the columns): is the laser powered, the shutter slow enough, the room dark "
             "enough? Nothing was saved";
      throw HardwareError(HwErrorKind::kRefused, msg.str());
    }
    if (result.texture_lines.column_fraction > c.max_texture_column_fraction) {
      std::ostringstream msg;
      msg << "the texture photo shows laser lines (in "
          << std::lround(100 * result.texture_lines.column_fraction)
          << " % of the columns): the laser must be off for the first photo; check the "
             "controller wiring. Nothing was saved";
      throw HardwareError(HwErrorKind::kRefused, msg.str());
    }
  }

  ReportProgress(progress, 0.65, "save");
  const std::string name = NextPairName(options_.output_dir, options_.name_prefix);
  result.laser_path = options_.output_dir / (name + "_laser" + laser.extension);
  result.texture_path = options_.output_dir / (name + "_texture" + texture.extension);
  result.sidecar_path = options_.output_dir / (name + ".json");
  std::ostringstream json;
  json << std::setprecision(6);
  json << "{\n  \"time_utc\": " << JsonEscape(UtcNowIso8601()) << ",\n";
  json << "  \"camera\": {\"backend\": " << JsonEscape(info.backend)
       << ", \"model\": " << JsonEscape(info.model) << ", \"port\": " << JsonEscape(info.port)
       << ",\n    \"settings\": {";
  bool first = true;
  for (const auto& [key, value] : settings) {
    json << (first ? "" : ", ") << JsonEscape(key) << ": " << JsonEscape(value);
    first = false;
  }
  json << "}},\n";
  json << "  \"controller\": {\"describe\": " << JsonEscape(controller_.Describe())
       << ", \"firmware\": " << JsonEscape(firmware)
       << ", \"laser_on_ms\": " << options_.laser_on_ms << ", \"delay_ms\": " << options_.delay_ms
       << ", \"sequences\": " << result.controller_status.sequences << "},\n";
  json << "  \"rig_file\": "
       << (options_.rig_path ? JsonEscape(fs::absolute(*options_.rig_path).string()) : "null")
       << ",\n";
  json << "  \"laser_image\": " << JsonEscape(result.laser_path.filename().string())
       << ",\n  \"texture_image\": " << JsonEscape(result.texture_path.filename().string())
       << ",\n  \"verification\": {\"laser\": " << StatsJson(result.laser_lines)
       << ", \"texture\": " << StatsJson(result.texture_lines)
       << ", \"checked\": " << (options_.verify ? "true" : "false") << "}\n}\n";
  {
    AtomicFileSet files;
    WriteBytes(files.Add(result.texture_path), texture.encoded);
    WriteBytes(files.Add(result.laser_path), laser.encoded);
    WriteText(files.Add(result.sidecar_path), json.str());
    files.Commit();
  }
  result.capture_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();

  if (options_.reconstruct) {
    ReportProgress(progress, 0.7, "reconstruct");
    const auto t1 = Clock::now();
    const cv::Mat laser_rig = PrepareImageForRig(laser.bgr, *rig, result.laser_path.string());
    const cv::Mat texture_rig =
        PrepareImageForRig(texture.bgr, *rig, result.texture_path.string());
    const ReconstructionResult r =
        Reconstruct(laser_rig, texture_rig, *rig, options_.reconstruction, nullptr);
    const fs::path mesh_path = options_.output_dir / (name + options_.mesh_extension);
    WriteMesh(r.mesh, mesh_path);
    result.mesh_path = mesh_path;
    result.num_lines_found = r.num_lines_found;
    result.num_vertices = r.mesh.NumVertices();
    result.num_faces = r.mesh.NumFaces();
    result.reconstruct_ms = std::chrono::duration<double, std::milli>(Clock::now() - t1).count();
  }
  ReportProgress(progress, 1.0, "done");
  return result;
}

}  // namespace lasersnap::hw

#include "lasersnap/hw/sim_camera.h"

namespace lasersnap::hw {

CaptureDevices OpenCaptureDevices(const CaptureDeviceSpec& spec) {
  CaptureDevices devices;
  if (spec.controller == "sim") devices.sim_device = std::make_shared<SimulatedRasterDevice>();
  if (spec.camera == "sim") {
    SimCameraOptions sim;
    sim.faults = ParseSimCameraFault(spec.sim_fault);
    if (devices.sim_device) {
      auto device = devices.sim_device;
      sim.flash = [device](double ms) { return device->FireFlash(ms); };
    }
    SimFrameSource frames =
        !spec.replay_dir.empty()
            ? MakeReplaySource(spec.replay_dir)
            : MakeRasterSceneSource(spec.scene, spec.rig ? *spec.rig : MakePrototypeRig(),
                                    spec.imaging);
    devices.camera = OpenSimulatedCamera(std::move(frames), std::move(sim));
  } else if (spec.camera == "gphoto2" || spec.camera == "webcam") {
    CameraOpenOptions open;
    open.model = spec.model;
    open.port = spec.port;
    devices.camera = OpenCamera(spec.camera, open);
  } else {
    ThrowUsage("camera '" + spec.camera + "' is not gphoto2, webcam or sim");
  }
  devices.controller = OpenRasterController(spec.controller, devices.sim_device);
  return devices;
}

}  // namespace lasersnap::hw
