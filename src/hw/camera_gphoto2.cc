// libgphoto2 2.5 backend: tethered cameras (the paper's point-and-shoot, section 3.1.1).
#include <gphoto2/gphoto2.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <mutex>

#include <opencv2/imgcodecs.hpp>

#include "lasersnap/hw/camera.h"
#include "lasersnap/hw/hw_error.h"

#if defined(__SANITIZE_ADDRESS__)
#define LASERSNAP_LSAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define LASERSNAP_LSAN 1
#endif
#endif
#ifdef LASERSNAP_LSAN
#include <sanitizer/lsan_interface.h>
#endif

namespace lasersnap::hw {

namespace {

// libgphoto2 2.5.30 leaks a few thousand small blocks in its USB port library on every
// autodetect and port-list load (seen under LeakSanitizer with no camera attached). They are
// not ours: hide them from LSan in sanitizer builds so our own leaks stay visible.
struct LibraryLeakScope {
  LibraryLeakScope() {
#ifdef LASERSNAP_LSAN
    __lsan_disable();
#endif
  }
  ~LibraryLeakScope() {
#ifdef LASERSNAP_LSAN
    __lsan_enable();
#endif
  }
  LibraryLeakScope(const LibraryLeakScope&) = delete;
  LibraryLeakScope& operator=(const LibraryLeakScope&) = delete;
};

// Setting name -> the widget names cameras use for it (Canon, Nikon, Sony, PTP generic).
const std::map<std::string, std::vector<std::string>>& WidgetNames() {
  static const std::map<std::string, std::vector<std::string>> names = {
      {"shutter", {"shutterspeed", "shutterspeed2", "eosshutterspeed", "exptime"}},
      {"aperture", {"aperture", "f-number", "fnumber"}},
      {"iso", {"iso", "isospeed", "eoziso"}},
      {"image_format", {"imageformat", "imagequality", "imagesize", "capturetarget"}},
      {"flash_mode", {"flashmode", "canonflashmode", "flashmodemanual"}},
  };
  return names;
}

// Collects the last error text libgphoto2 reported through the context.
struct ContextMessages {
  std::mutex mutex;
  std::string last_error;
};

void OnContextError(GPContext*, const char* text, void* data) {
  auto* messages = static_cast<ContextMessages*>(data);
  std::lock_guard<std::mutex> lock(messages->mutex);
  messages->last_error = text != nullptr ? text : "";
}

HwErrorKind KindOf(int result) {
  switch (result) {
    case GP_ERROR_IO_USB_CLAIM:
    case GP_ERROR_IO_LOCK:
    case GP_ERROR_CAMERA_BUSY:
      return HwErrorKind::kBusy;
    case GP_ERROR_NO_SPACE:
      return HwErrorKind::kStorageFull;
    case GP_ERROR_IO:
    case GP_ERROR_IO_READ:
    case GP_ERROR_IO_WRITE:
    case GP_ERROR_IO_USB_FIND:
    case GP_ERROR_IO_INIT:
    case GP_ERROR_IO_UPDATE:
    case GP_ERROR_MODEL_NOT_FOUND:
    case GP_ERROR_UNKNOWN_PORT:
      return HwErrorKind::kDisconnected;
    case GP_ERROR_TIMEOUT:
      return HwErrorKind::kTimeout;
    case GP_ERROR_NOT_SUPPORTED:
    case GP_ERROR_BAD_PARAMETERS:
      return HwErrorKind::kRefused;
    default:
      return HwErrorKind::kIo;
  }
}

std::string Explain(HwErrorKind kind) {
  switch (kind) {
    case HwErrorKind::kBusy:
      return ": another program holds the camera (close gvfs-gphoto2-volume-monitor, the "
             "file manager or another gphoto2, then retry)";
    case HwErrorKind::kStorageFull:
      return ": the camera's memory card is full; free space or insert another card";
    case HwErrorKind::kDisconnected:
      return ": the camera was unplugged or switched off; reconnect it and retry";
    case HwErrorKind::kTimeout:
      return ": the camera stopped answering; switch it off and on";
    default:
      return "";
  }
}

class Gphoto2Session {
 public:
  Gphoto2Session() : context_(gp_context_new()) {
    gp_context_set_error_func(context_, &OnContextError, &messages_);
  }
  ~Gphoto2Session() { gp_context_unref(context_); }
  GPContext* context() { return context_; }
  // Throws HardwareError for result < 0, with libgphoto2's own text and what to do.
  void Check(int result, const std::string& what) {
    if (result >= 0) return;
    const HwErrorKind kind = KindOf(result);
    std::string detail;
    {
      std::lock_guard<std::mutex> lock(messages_.mutex);
      detail = messages_.last_error;
      messages_.last_error.clear();
    }
    for (char& c : detail) {
      if (c == '\n' || c == '\r') c = ' ';
    }
    throw HardwareError(kind, what + " failed: " + gp_result_as_string(result) +
                                  (detail.empty() ? "" : " (" + detail + ")") + Explain(kind));
  }

 private:
  GPContext* context_;
  ContextMessages messages_;
};

std::vector<CameraInfo> Autodetect(Gphoto2Session& session) {
  [[maybe_unused]] const LibraryLeakScope library_leaks;
  CameraList* list = nullptr;
  session.Check(gp_list_new(&list), "gphoto2: creating a list");
  const int count = gp_camera_autodetect(list, session.context());
  std::vector<CameraInfo> cameras;
  for (int i = 0; i < count; ++i) {
    const char* name = nullptr;
    const char* value = nullptr;
    gp_list_get_name(list, i, &name);
    gp_list_get_value(list, i, &value);
    cameras.push_back({"gphoto2", name != nullptr ? name : "", value != nullptr ? value : ""});
  }
  gp_list_free(list);
  if (count < 0) session.Check(count, "gphoto2: camera autodetection");
  return cameras;
}

class Gphoto2Camera : public Camera {
 public:
  explicit Gphoto2Camera(const CameraInfo& info) : info_(info) {
    [[maybe_unused]] const LibraryLeakScope library_leaks;
    session_.Check(gp_camera_new(&camera_), "gphoto2: creating a camera");
    try {
      CameraAbilitiesList* abilities_list = nullptr;
      session_.Check(gp_abilities_list_new(&abilities_list), "gphoto2: abilities list");
      const int loaded = gp_abilities_list_load(abilities_list, session_.context());
      const int model_index =
          loaded < 0 ? loaded : gp_abilities_list_lookup_model(abilities_list, info.model.c_str());
      CameraAbilities abilities;
      int got = model_index;
      if (model_index >= 0) {
        got = gp_abilities_list_get_abilities(abilities_list, model_index, &abilities);
      }
      gp_abilities_list_free(abilities_list);
      session_.Check(got, "gphoto2: looking up camera model '" + info.model + "'");
      session_.Check(gp_camera_set_abilities(camera_, abilities), "gphoto2: set abilities");
      supports_preview_ = (abilities.operations & GP_OPERATION_CAPTURE_PREVIEW) != 0;

      GPPortInfoList* ports = nullptr;
      session_.Check(gp_port_info_list_new(&ports), "gphoto2: port list");
      int port_index = gp_port_info_list_load(ports);
      if (port_index >= 0) port_index = gp_port_info_list_lookup_path(ports, info.port.c_str());
      GPPortInfo port_info;
      if (port_index >= 0) port_index = gp_port_info_list_get_info(ports, port_index, &port_info);
      if (port_index >= 0) port_index = gp_camera_set_port_info(camera_, port_info);
      gp_port_info_list_free(ports);
      session_.Check(port_index, "gphoto2: opening port '" + info.port + "'");

      session_.Check(gp_camera_init(camera_, session_.context()),
                     "gphoto2: connecting to " + info.model + " on " + info.port);
    } catch (...) {
      gp_camera_unref(camera_);
      throw;
    }
  }

  ~Gphoto2Camera() override {
    gp_camera_exit(camera_, session_.context());
    gp_camera_unref(camera_);
  }

  CameraInfo Info() const override { return info_; }

  std::map<std::string, std::string> GetSettings() override {
    std::map<std::string, std::string> values;
    for (const std::string& name : CameraSettingNames()) {
      CameraWidget* widget = FindWidget(name);
      if (widget == nullptr) continue;
      values[name] = WidgetValue(widget);
      gp_widget_free(widget);
    }
    return values;
  }

  std::vector<std::string> SettingChoices(const std::string& name) override {
    std::vector<std::string> choices;
    CameraWidget* widget = FindWidget(name);
    if (widget == nullptr) return choices;
    const int n = gp_widget_count_choices(widget);
    for (int i = 0; i < n; ++i) {
      const char* choice = nullptr;
      if (gp_widget_get_choice(widget, i, &choice) >= 0 && choice != nullptr) {
        choices.emplace_back(choice);
      }
    }
    gp_widget_free(widget);
    return choices;
  }

  void SetSetting(const std::string& name, const std::string& value) override {
    CameraWidget* widget = FindWidget(name);
    if (widget == nullptr) {
      throw HardwareError(HwErrorKind::kRefused,
                          info_.model + " has no '" + name + "' setting over USB");
    }
    const std::string widget_name = found_widget_name_;
    const std::vector<std::string> choices = SettingChoices(name);
    if (!choices.empty() && std::find(choices.begin(), choices.end(), value) == choices.end()) {
      gp_widget_free(widget);
      std::string list;
      for (const std::string& c : choices) list += (list.empty() ? "" : ", ") + c;
      throw HardwareError(HwErrorKind::kRefused, info_.model + ": '" + value +
                                                     "' is not a valid " + name +
                                                     " (choose one of: " + list + ")");
    }
    CameraWidgetType type;
    gp_widget_get_type(widget, &type);
    int result = GP_OK;
    if (type == GP_WIDGET_RANGE) {
      const float f = std::stof(value);
      result = gp_widget_set_value(widget, &f);
    } else if (type == GP_WIDGET_TOGGLE) {
      const int v = (value == "1" || value == "on" || value == "true") ? 1 : 0;
      result = gp_widget_set_value(widget, &v);
    } else {
      result = gp_widget_set_value(widget, value.c_str());
    }
    if (result >= 0) {
      result = gp_camera_set_single_config(camera_, widget_name.c_str(), widget,
                                           session_.context());
    }
    gp_widget_free(widget);
    session_.Check(result, "gphoto2: setting " + name + " = " + value + " on " + info_.model);
  }

  CapturedImage Capture() override {
    CheckStorage();
    CameraFilePath path;
    std::memset(&path, 0, sizeof(path));
    session_.Check(gp_camera_capture(camera_, GP_CAPTURE_IMAGE, &path, session_.context()),
                   "gphoto2: capture on " + info_.model);
    CameraFile* file = nullptr;
    session_.Check(gp_file_new(&file), "gphoto2: file");
    CapturedImage image;
    try {
      session_.Check(gp_camera_file_get(camera_, path.folder, path.name, GP_FILE_TYPE_NORMAL,
                                        file, session_.context()),
                     std::string("gphoto2: downloading ") + path.folder + "/" + path.name);
      const char* data = nullptr;
      unsigned long size = 0;
      session_.Check(gp_file_get_data_and_size(file, &data, &size), "gphoto2: reading file");
      image.encoded.assign(reinterpret_cast<const uint8_t*>(data),
                           reinterpret_cast<const uint8_t*>(data) + size);
    } catch (...) {
      gp_file_unref(file);
      throw;
    }
    gp_file_unref(file);
    // Keep the card from filling up: the photo now lives on the host.
    gp_camera_file_delete(camera_, path.folder, path.name, session_.context());
    image.camera_filename = path.name;
    std::string ext = std::strrchr(path.name, '.') ? std::strrchr(path.name, '.') : ".jpg";
    for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    image.extension = ext == ".jpeg" ? ".jpg" : ext;
    image.bgr = cv::imdecode(image.encoded, cv::IMREAD_COLOR);
    if (image.bgr.empty()) {
      throw HardwareError(HwErrorKind::kRefused,
                          info_.model + " delivered '" + path.name +
                              "', which OpenCV cannot decode: set image_format to JPEG");
    }
    return image;
  }

  bool SupportsPreview() const override { return supports_preview_; }

  cv::Mat CapturePreview() override {
    if (!supports_preview_) {
      throw HardwareError(HwErrorKind::kRefused, info_.model + " has no live view over USB");
    }
    CameraFile* file = nullptr;
    session_.Check(gp_file_new(&file), "gphoto2: file");
    const int result = gp_camera_capture_preview(camera_, file, session_.context());
    cv::Mat frame;
    if (result >= 0) {
      const char* data = nullptr;
      unsigned long size = 0;
      if (gp_file_get_data_and_size(file, &data, &size) >= 0 && size > 0) {
        std::vector<uint8_t> bytes(reinterpret_cast<const uint8_t*>(data),
                                   reinterpret_cast<const uint8_t*>(data) + size);
        frame = cv::imdecode(bytes, cv::IMREAD_COLOR);
      }
    }
    gp_file_unref(file);
    session_.Check(result, "gphoto2: live view on " + info_.model);
    if (frame.empty()) {
      throw HardwareError(HwErrorKind::kIo, info_.model + " sent an undecodable preview frame");
    }
    return frame;
  }

  double ExposureMs() override {
    const auto settings = GetSettings();
    const auto it = settings.find("shutter");
    if (it == settings.end()) return 0.0;
    // "1/30", "0.5", "2", "1/30s", "bulb"
    const std::string& s = it->second;
    try {
      const size_t slash = s.find('/');
      if (slash != std::string::npos) {
        return 1000.0 * std::stod(s.substr(0, slash)) / std::stod(s.substr(slash + 1));
      }
      return 1000.0 * std::stod(s);
    } catch (const std::exception&) {
      return 0.0;
    }
  }

 private:
  // Returns a widget (caller frees) for the first widget name the camera knows, or null.
  CameraWidget* FindWidget(const std::string& setting) {
    const auto it = WidgetNames().find(setting);
    if (it == WidgetNames().end()) {
      throw Error(ExitCode::kUsage, "unknown camera setting '" + setting +
                                        "' (shutter, aperture, iso, image_format, flash_mode)");
    }
    for (const std::string& name : it->second) {
      CameraWidget* widget = nullptr;
      if (gp_camera_get_single_config(camera_, name.c_str(), &widget, session_.context()) >= 0) {
        found_widget_name_ = name;
        return widget;
      }
    }
    return nullptr;
  }

  static std::string WidgetValue(CameraWidget* widget) {
    CameraWidgetType type;
    gp_widget_get_type(widget, &type);
    if (type == GP_WIDGET_RANGE) {
      float f = 0.f;
      gp_widget_get_value(widget, &f);
      return std::to_string(f);
    }
    if (type == GP_WIDGET_TOGGLE || type == GP_WIDGET_DATE) {
      int v = 0;
      gp_widget_get_value(widget, &v);
      return std::to_string(v);
    }
    const char* text = nullptr;
    gp_widget_get_value(widget, &text);
    return text != nullptr ? text : "";
  }

  // Card full is refused before the shutter fires, so no half sequence happens.
  void CheckStorage() {
    CameraStorageInformation* storage = nullptr;
    int count = 0;
    if (gp_camera_get_storageinfo(camera_, &storage, &count, session_.context()) < 0) return;
    bool any_space = count == 0;
    for (int i = 0; i < count; ++i) {
      const CameraStorageInformation& s = storage[i];
      const bool knows_images = (s.fields & GP_STORAGEINFO_FREESPACEIMAGES) != 0;
      const bool knows_kb = (s.fields & GP_STORAGEINFO_FREESPACEKBYTES) != 0;
      if ((!knows_images && !knows_kb) || (knows_images && s.freeimages > 0) ||
          (!knows_images && knows_kb && s.freekbytes > 2048)) {
        any_space = true;
      }
    }
    std::free(storage);
    if (!any_space) {
      throw HardwareError(HwErrorKind::kStorageFull,
                          info_.model + ": the memory card is full; free space or insert "
                                        "another card");
    }
  }

  CameraInfo info_;
  Gphoto2Session session_;
  ::Camera* camera_ = nullptr;
  bool supports_preview_ = false;
  std::string found_widget_name_;
};

}  // namespace

std::vector<CameraInfo> DetectGphoto2Cameras() {
  Gphoto2Session session;
  return Autodetect(session);
}

std::unique_ptr<Camera> OpenGphoto2Camera(const std::string& model, const std::string& port) {
  std::vector<CameraInfo> found;
  {
    Gphoto2Session session;
    found = Autodetect(session);
  }
  if (found.empty()) {
    throw HardwareError(HwErrorKind::kNoDevice,
                        "no camera found by libgphoto2: connect the camera over USB, switch it "
                        "on and set it to PTP/remote mode (gphoto2 --auto-detect lists it)");
  }
  for (const CameraInfo& info : found) {
    if ((model.empty() || info.model == model) && (port.empty() || info.port == port)) {
      return std::make_unique<Gphoto2Camera>(info);
    }
  }
  std::string list;
  for (const CameraInfo& info : found) list += (list.empty() ? "" : "; ") + info.model + " on " + info.port;
  throw HardwareError(HwErrorKind::kNoDevice, "no camera matches model '" + model + "' port '" +
                                                  port + "' (found: " + list + ")");
}

}  // namespace lasersnap::hw
