// Cameras behind one interface (as Open3D's RGBDSensor / SLStudio's Camera): libgphoto2
// tethered cameras (the paper's point-and-shoot), V4L2 webcams (turntables) and a simulated
// camera, so the whole capture path runs and is tested without hardware.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace lasersnap::hw {

// One entry of EnumerateCameras(), also what OpenCamera() takes.
struct CameraInfo {
  std::string backend;  // "gphoto2", "webcam", "sim"
  std::string model;    // "Canon PowerShot G9", "/dev/video0", "virtual raster rig"
  std::string port;     // "usb:001,004", "/dev/video0", "" (sim)
};

// The settings that matter for laser photos (paper section 3.1.1). Names as the CLI and the
// sidecar use them; values are the camera's own strings ("1/30", "f/8", "100", "JPEG Fine").
inline const std::vector<std::string>& CameraSettingNames() {
  static const std::vector<std::string> names = {"shutter", "aperture", "iso", "image_format",
                                                 "flash_mode"};
  return names;
}

struct CapturedImage {
  std::vector<uint8_t> encoded;  // the file exactly as the camera made it (JPEG, PNG, ...)
  std::string extension;         // ".jpg", ".png" (lower case, with the dot)
  cv::Mat bgr;                   // decoded CV_8UC3
  std::string camera_filename;   // name on the camera card, if any
};

class Camera {
 public:
  virtual ~Camera() = default;
  virtual CameraInfo Info() const = 0;
  // Current values of CameraSettingNames() the camera has (missing ones are left out).
  virtual std::map<std::string, std::string> GetSettings() = 0;
  // Throws HardwareError(kRefused) naming the setting and listing the allowed values.
  virtual void SetSetting(const std::string& name, const std::string& value) = 0;
  virtual std::vector<std::string> SettingChoices(const std::string& name) = 0;
  // Takes one photo and downloads it. Throws HardwareError: kDisconnected (unplugged
  // mid-capture), kStorageFull (card full), kBusy, kTimeout, kIo.
  virtual CapturedImage Capture() = 0;
  virtual bool SupportsPreview() const = 0;
  // A low-resolution live-view frame (CV_8UC3). Throws kRefused when unsupported.
  virtual cv::Mat CapturePreview() = 0;
  // Exposure time in ms as set (for the flash/laser timing check); 0 when unknown.
  virtual double ExposureMs() = 0;
};

// Every camera that can be opened now: libgphoto2 autodetect, /dev/video* webcams that open
// with V4L2, and (include_sim) the simulated camera. Never throws for "none found".
std::vector<CameraInfo> EnumerateCameras(bool include_sim = true);

// ---------------------------------------------------------------- libgphoto2

// Cameras libgphoto2 autodetects right now (model + port). Empty with no camera attached.
std::vector<CameraInfo> DetectGphoto2Cameras();

// Opens a tethered camera: by model and/or port (both empty = the first detected camera).
// Throws HardwareError(kNoDevice) "no camera found ..." when none is attached, kBusy when
// another program (gvfs, a second lasersnap) holds it.
std::unique_ptr<Camera> OpenGphoto2Camera(const std::string& model = "",
                                          const std::string& port = "");

// ---------------------------------------------------------------- webcam (V4L2)

struct WebcamOptions {
  int width = 0, height = 0;  // 0 = the driver's default
  int warmup_frames = 5;      // frames dropped before each capture (auto exposure, buffers)
};
// device: "/dev/video0" or "0". Throws kNoDevice when it cannot be opened.
std::unique_ptr<Camera> OpenWebcam(const std::string& device, WebcamOptions options = {});

// ---------------------------------------------------------------- factory

struct CameraOpenOptions {
  std::string model, port;  // gphoto2 selection; webcam: port = device
  WebcamOptions webcam;
};
// backend: "gphoto2" | "webcam". The simulated cameras take a scene and a rig: see
// sim_camera.h. Throws Error(kUsage) for an unknown backend.
std::unique_ptr<Camera> OpenCamera(const std::string& backend, const CameraOpenOptions& options);

}  // namespace lasersnap::hw
