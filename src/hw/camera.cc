// Camera factory, enumeration, the V4L2 webcam backend and the simulated camera.
#include "lasersnap/hw/camera.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <mutex>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/hw/hw_error.h"
#include "lasersnap/hw/sim_camera.h"
#include "lasersnap/io/image_io.h"
#include "lasersnap/sim/raster_render.h"
#include "lasersnap/sim/scene.h"

namespace lasersnap::hw {

namespace fs = std::filesystem;

namespace {

double ParseShutterMs(const std::string& s) {
  try {
    const size_t slash = s.find('/');
    if (slash != std::string::npos) {
      return 1000.0 * std::stod(s.substr(0, slash)) / std::stod(s.substr(slash + 1));
    }
    return 1000.0 * std::stod(s);
  } catch (const std::exception&) {
    throw HardwareError(HwErrorKind::kRefused,
                        "shutter '" + s + "' is not an exposure time like 1/30 or 0.5");
  }
}

CapturedImage Encode(const cv::Mat& bgr, const std::string& extension) {
  CapturedImage image;
  image.bgr = bgr;
  image.extension = extension;
  std::vector<int> params;
  if (extension == ".jpg") params = {cv::IMWRITE_JPEG_QUALITY, 95};
  if (!cv::imencode(extension, bgr, image.encoded, params)) {
    throw HardwareError(HwErrorKind::kIo, "cannot encode the photo as " + extension);
  }
  return image;
}

// ------------------------------------------------------------------ webcam

class Webcam : public Camera {
 public:
  Webcam(const std::string& device, WebcamOptions options) : device_(device), options_(options) {
    bool opened = false;
    if (!device.empty() && std::all_of(device.begin(), device.end(),
                                        [](unsigned char c) { return std::isdigit(c) != 0; })) {
      opened = capture_.open(std::stoi(device), cv::CAP_V4L2);
    } else {
      if (!fs::exists(device)) {
        throw HardwareError(HwErrorKind::kNoDevice,
                            "webcam " + device + " does not exist (ls /dev/video*)");
      }
      opened = capture_.open(device, cv::CAP_V4L2);
    }
    if (!opened) {
      throw HardwareError(HwErrorKind::kBusy, "cannot open webcam " + device +
                                                  " with V4L2: busy, or not a capture device");
    }
    if (options_.width > 0) capture_.set(cv::CAP_PROP_FRAME_WIDTH, options_.width);
    if (options_.height > 0) capture_.set(cv::CAP_PROP_FRAME_HEIGHT, options_.height);
  }
  CameraInfo Info() const override { return {"webcam", device_, device_}; }
  std::map<std::string, std::string> GetSettings() override {
    std::map<std::string, std::string> s;
    const double exposure = capture_.get(cv::CAP_PROP_EXPOSURE);
    if (exposure > 0) s["shutter"] = std::to_string(exposure);
    s["image_format"] = std::to_string(static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_WIDTH))) +
                        "x" +
                        std::to_string(static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_HEIGHT)));
    return s;
  }
  void SetSetting(const std::string& name, const std::string& value) override {
    bool ok = false;
    if (name == "shutter") {
      capture_.set(cv::CAP_PROP_AUTO_EXPOSURE, 1);  // V4L2: 1 = manual
      ok = capture_.set(cv::CAP_PROP_EXPOSURE, std::stod(value));
    }
    if (!ok) {
      throw HardwareError(HwErrorKind::kRefused,
                          "webcam " + device_ + " does not accept " + name + " = " + value);
    }
  }
  std::vector<std::string> SettingChoices(const std::string&) override { return {}; }
  CapturedImage Capture() override {
    cv::Mat frame;
    for (int i = 0; i < std::max(0, options_.warmup_frames); ++i) capture_.grab();
    if (!capture_.read(frame) || frame.empty()) {
      throw HardwareError(HwErrorKind::kDisconnected,
                          "webcam " + device_ + " delivered no frame: unplugged?");
    }
    if (frame.channels() == 1) cv::cvtColor(frame, frame, cv::COLOR_GRAY2BGR);
    return Encode(frame, ".png");
  }
  bool SupportsPreview() const override { return true; }
  cv::Mat CapturePreview() override {
    cv::Mat frame;
    if (!capture_.read(frame) || frame.empty()) {
      throw HardwareError(HwErrorKind::kDisconnected, "webcam " + device_ + " delivered no frame");
    }
    return frame;
  }
  double ExposureMs() override { return 0.0; }

 private:
  std::string device_;
  WebcamOptions options_;
  cv::VideoCapture capture_;
};

// ------------------------------------------------------------------ simulated

class SimulatedCamera : public Camera {
 public:
  SimulatedCamera(SimFrameSource frames, SimCameraOptions options)
      : frames_(std::move(frames)), options_(std::move(options)) {
    settings_ = {{"shutter", options_.shutter},
                 {"aperture", "f/8"},
                 {"iso", "100"},
                 {"image_format", options_.encoding == ".jpg" ? "JPEG Fine" : "PNG"},
                 {"flash_mode", "on"}};
  }
  CameraInfo Info() const override { return {"sim", options_.model, ""}; }
  std::map<std::string, std::string> GetSettings() override {
    std::lock_guard<std::mutex> lock(mutex_);
    return settings_;
  }
  std::vector<std::string> SettingChoices(const std::string& name) override {
    static const std::map<std::string, std::vector<std::string>> choices = {
        {"shutter", {"1/250", "1/125", "1/60", "1/30", "1/15", "1/8", "1/4"}},
        {"aperture", {"f/2.8", "f/4", "f/5.6", "f/8", "f/11"}},
        {"iso", {"80", "100", "200", "400", "800"}},
        {"image_format", {"PNG", "JPEG Fine"}},
        {"flash_mode", {"on", "off"}}};
    const auto it = choices.find(name);
    if (it == choices.end()) {
      throw Error(ExitCode::kUsage, "unknown camera setting '" + name +
                                        "' (shutter, aperture, iso, image_format, flash_mode)");
    }
    return it->second;
  }
  void SetSetting(const std::string& name, const std::string& value) override {
    const std::vector<std::string> allowed = SettingChoices(name);
    if (std::find(allowed.begin(), allowed.end(), value) == allowed.end()) {
      std::string list;
      for (const std::string& c : allowed) list += (list.empty() ? "" : ", ") + c;
      throw HardwareError(HwErrorKind::kRefused, options_.model + ": '" + value +
                                                     "' is not a valid " + name +
                                                     " (choose one of: " + list + ")");
    }
    std::lock_guard<std::mutex> lock(mutex_);
    settings_[name] = value;
    if (name == "image_format") options_.encoding = value == "PNG" ? ".png" : ".jpg";
  }
  CapturedImage Capture() override {
    std::unique_lock<std::mutex> lock(mutex_);
    const int shot = shots_++;
    const SimCameraFaults& f = options_.faults;
    if (f.card_full_at_shot >= 0 && shot >= f.card_full_at_shot) {
      throw HardwareError(HwErrorKind::kStorageFull,
                          options_.model + ": the memory card is full; free space or insert "
                                           "another card");
    }
    const double exposure_ms = ParseShutterMs(settings_["shutter"]);
    const bool flash_on = settings_["flash_mode"] == "on";
    const std::string encoding = options_.encoding;
    lock.unlock();
    // The flash signal leaves the hot shoe when the shutter opens, even if the camera is
    // pulled out mid-download afterwards.
    const double laser_fraction = (flash_on && options_.flash) ? options_.flash(exposure_ms) : 0.0;
    if (f.unplug_at_shot >= 0 && shot >= f.unplug_at_shot) {
      throw HardwareError(HwErrorKind::kDisconnected,
                          options_.model + " was unplugged during the capture; reconnect it "
                                           "and retry");
    }
    return Encode(frames_(shot, laser_fraction), encoding);
  }
  bool SupportsPreview() const override { return true; }
  cv::Mat CapturePreview() override {
    cv::Mat frame = frames_(-1, 0.0);
    cv::Mat small;
    cv::resize(frame, small, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
    return small;
  }
  double ExposureMs() override {
    std::lock_guard<std::mutex> lock(mutex_);
    return ParseShutterMs(settings_["shutter"]);
  }

 private:
  SimFrameSource frames_;
  SimCameraOptions options_;
  std::mutex mutex_;
  std::map<std::string, std::string> settings_;
  int shots_ = 0;
};

}  // namespace

SimCameraFaults ParseSimCameraFault(const std::string& text) {
  SimCameraFaults f;
  const size_t colon = text.find(':');
  const std::string kind = text.substr(0, colon);
  int n = 0;
  if (colon != std::string::npos) {
    try {
      n = std::stoi(text.substr(colon + 1));
    } catch (const std::exception&) {
      ThrowUsage("--sim-fault '" + text + "': the shot number after ':' must be an integer");
    }
  }
  if (kind == "none") return f;
  if (kind == "no-camera") f.no_camera = true;
  else if (kind == "busy") f.busy = true;
  else if (kind == "unplug") f.unplug_at_shot = n;
  else if (kind == "card-full") f.card_full_at_shot = n;
  else {
    ThrowUsage("--sim-fault '" + text +
               "' is not one of none, no-camera, busy, unplug:N, card-full:N");
  }
  return f;
}

std::unique_ptr<Camera> OpenSimulatedCamera(SimFrameSource frames, SimCameraOptions options) {
  if (options.faults.no_camera) {
    throw HardwareError(HwErrorKind::kNoDevice,
                        "no camera found (simulated): connect the camera over USB and switch "
                        "it on");
  }
  if (options.faults.busy) {
    throw HardwareError(HwErrorKind::kBusy, "the camera is busy (simulated): another program "
                                            "holds it; close it and retry");
  }
  return std::make_unique<SimulatedCamera>(std::move(frames), std::move(options));
}

SimFrameSource MakeRasterSceneSource(const std::string& scene_name, const Rig& rig,
                                     const std::string& imaging_preset) {
  if (!rig.raster) ThrowBadInput("the simulated raster camera needs a rig with a 'raster' section");
  std::shared_ptr<const sim::Scene> scene = sim::MakeScene(scene_name);
  const sim::ImagingOptions imaging = sim::ImagingPreset(imaging_preset);
  struct Cache {
    std::mutex mutex;
    bool have = false;
    sim::RasterShot full;
  };
  auto cache = std::make_shared<Cache>();
  return [scene, rig, imaging, cache](int shot, double laser_fraction) -> cv::Mat {
    std::lock_guard<std::mutex> lock(cache->mutex);
    if (!cache->have) {
      sim::ImagingOptions o = imaging;
      o.seed = imaging.seed + 1;
      cache->full = sim::RenderRasterShot(*scene, rig, o);
      cache->have = true;
    }
    (void)shot;
    if (laser_fraction <= 0.0) return cache->full.texture_bgr.clone();
    if (laser_fraction >= 0.999) return cache->full.laser_bgr.clone();
    sim::ImagingOptions dim = imaging;
    dim.laser_peak = imaging.laser_peak * laser_fraction;
    return sim::RenderRasterShot(*scene, rig, dim).laser_bgr;
  };
}

SimFrameSource MakeReplaySource(const fs::path& dir) {
  if (!fs::is_directory(dir)) ThrowBadInput("replay folder " + dir.string() + " does not exist");
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_regular_file()) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  std::vector<std::pair<fs::path, fs::path>> pairs;  // texture, laser
  for (const fs::path& laser : files) {
    const std::string stem = laser.stem().string();
    if (stem.size() < 5 || stem.compare(stem.size() - 5, 5, "laser") != 0) continue;
    const fs::path texture =
        laser.parent_path() / (stem.substr(0, stem.size() - 5) + "texture" + laser.extension().string());
    if (fs::exists(texture)) pairs.emplace_back(texture, laser);
  }
  if (pairs.empty()) {
    ThrowBadInput("replay folder " + dir.string() +
                  " holds no pair (*laser.png with a matching *texture.png)");
  }
  struct State {
    std::mutex mutex;
    size_t next = 0;
  };
  auto state = std::make_shared<State>();
  return [pairs, state](int shot, double laser_fraction) -> cv::Mat {
    std::lock_guard<std::mutex> lock(state->mutex);
    const auto& pair = pairs[state->next % pairs.size()];
    if (shot >= 0 && laser_fraction > 0.0) {
      ++state->next;
      return ReadImageBgr(pair.second, "replay");
    }
    return ReadImageBgr(pair.first, "replay");
  };
}

std::unique_ptr<Camera> OpenWebcam(const std::string& device, WebcamOptions options) {
  return std::make_unique<Webcam>(device, options);
}

std::unique_ptr<Camera> OpenCamera(const std::string& backend, const CameraOpenOptions& options) {
  if (backend == "gphoto2") return OpenGphoto2Camera(options.model, options.port);
  if (backend == "webcam") {
    return OpenWebcam(options.port.empty() ? "/dev/video0" : options.port, options.webcam);
  }
  ThrowUsage("unknown camera backend '" + backend + "' (gphoto2, webcam, sim)");
}

std::vector<CameraInfo> EnumerateCameras(bool include_sim) {
  std::vector<CameraInfo> cameras;
  try {
    cameras = DetectGphoto2Cameras();
  } catch (const Error&) {
    // libgphoto2 failing to load its drivers is not "no camera": still list the others.
  }
  std::error_code ec;
  std::vector<fs::path> videos;
  for (const auto& entry : fs::directory_iterator("/dev", ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("video", 0) == 0) videos.push_back(entry.path());
  }
  std::sort(videos.begin(), videos.end());
  for (const fs::path& v : videos) {
    cv::VideoCapture probe;
    if (probe.open(v.string(), cv::CAP_V4L2) && probe.isOpened()) {
      cameras.push_back({"webcam", v.string(), v.string()});
    }
  }
  if (include_sim) cameras.push_back({"sim", "LaserSnap virtual camera", ""});
  return cameras;
}

}  // namespace lasersnap::hw
