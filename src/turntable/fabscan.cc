#include "lasersnap/turntable/fabscan.h"

#include <cmath>
#include <cstdlib>
#include <sstream>

#include "lasersnap/core/error.h"

namespace lasersnap::turntable {

const JsonValue* JsonValue::Find(const std::string& key) const {
  const auto* obj = std::get_if<Object>(&value);
  if (obj == nullptr) return nullptr;
  for (const auto& [k, v] : *obj) {
    if (k == key) return &v;
  }
  return nullptr;
}

namespace {

class JsonParser {
 public:
  JsonParser(const std::string& text, const std::string& what) : s_(text), what_(what) {}

  JsonValue ParseDocument() {
    SkipSpace();
    JsonValue v = ParseValue(0);
    SkipSpace();
    if (pos_ != s_.size()) Fail("unexpected text after the end of the document");
    return v;
  }

 private:
  [[noreturn]] void Fail(const std::string& why) const {
    int line = 1, col = 1;
    for (size_t i = 0; i < pos_ && i < s_.size(); ++i) {
      if (s_[i] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
    ThrowBadInput(what_ + ": invalid JSON at line " + std::to_string(line) + ", column " +
                  std::to_string(col) + ": " + why);
  }
  void SkipSpace() {
    while (pos_ < s_.size() && (s_[pos_] == ' ' || s_[pos_] == '\t' || s_[pos_] == '\n' || s_[pos_] == '\r')) ++pos_;
  }
  char Peek() const { return pos_ < s_.size() ? s_[pos_] : '\0'; }
  void Expect(char c) {
    if (Peek() != c) Fail(std::string("expected '") + c + "'");
    ++pos_;
  }
  void Literal(const char* word) {
    for (const char* p = word; *p; ++p) {
      if (Peek() != *p) Fail(std::string("unknown literal (expected '") + word + "')");
      ++pos_;
    }
  }
  JsonValue ParseValue(int depth) {
    if (depth > 200) Fail("nesting deeper than 200 levels");
    JsonValue v;
    const char c = Peek();
    if (c == '{') {
      ++pos_;
      JsonValue::Object obj;
      SkipSpace();
      if (Peek() == '}') {
        ++pos_;
      } else {
        for (;;) {
          SkipSpace();
          if (Peek() != '"') Fail("expected a quoted key");
          std::string key = ParseString();
          SkipSpace();
          Expect(':');
          SkipSpace();
          obj.emplace_back(std::move(key), ParseValue(depth + 1));
          SkipSpace();
          if (Peek() == ',') {
            ++pos_;
            continue;
          }
          Expect('}');
          break;
        }
      }
      v.value = std::move(obj);
    } else if (c == '[') {
      ++pos_;
      JsonValue::Array arr;
      SkipSpace();
      if (Peek() == ']') {
        ++pos_;
      } else {
        for (;;) {
          SkipSpace();
          arr.push_back(ParseValue(depth + 1));
          SkipSpace();
          if (Peek() == ',') {
            ++pos_;
            continue;
          }
          Expect(']');
          break;
        }
      }
      v.value = std::move(arr);
    } else if (c == '"') {
      v.value = ParseString();
    } else if (c == 't') {
      Literal("true");
      v.value = true;
    } else if (c == 'f') {
      Literal("false");
      v.value = false;
    } else if (c == 'n') {
      Literal("null");
      v.value = nullptr;
    } else if (c == '-' || (c >= '0' && c <= '9')) {
      v.value = ParseNumber();
    } else if (c == '\0') {
      Fail("unexpected end of the document");
    } else {
      Fail(std::string("unexpected character '") + c + "'");
    }
    return v;
  }
  double ParseNumber() {
    const size_t start = pos_;
    if (Peek() == '-') ++pos_;
    if (Peek() == '0') {
      ++pos_;
    } else if (Peek() >= '1' && Peek() <= '9') {
      while (Peek() >= '0' && Peek() <= '9') ++pos_;
    } else {
      Fail("malformed number");
    }
    if (Peek() == '.') {
      ++pos_;
      if (!(Peek() >= '0' && Peek() <= '9')) Fail("malformed number (digits expected after '.')");
      while (Peek() >= '0' && Peek() <= '9') ++pos_;
    }
    if (Peek() == 'e' || Peek() == 'E') {
      ++pos_;
      if (Peek() == '+' || Peek() == '-') ++pos_;
      if (!(Peek() >= '0' && Peek() <= '9')) Fail("malformed number (exponent digits expected)");
      while (Peek() >= '0' && Peek() <= '9') ++pos_;
    }
    const std::string token = s_.substr(start, pos_ - start);
    std::istringstream in(token);
    in.imbue(std::locale::classic());
    double d = 0;
    in >> d;
    if (!std::isfinite(d)) Fail("number out of range");
    return d;
  }
  std::string ParseString() {
    Expect('"');
    std::string out;
    for (;;) {
      if (pos_ >= s_.size()) Fail("unterminated string");
      const char c = s_[pos_++];
      if (c == '"') break;
      if (static_cast<unsigned char>(c) < 0x20) Fail("control character inside a string");
      if (c != '\\') {
        out += c;
        continue;
      }
      if (pos_ >= s_.size()) Fail("unterminated escape");
      const char e = s_[pos_++];
      switch (e) {
        case '"': out += '"'; break;
        case '\\': out += '\\'; break;
        case '/': out += '/'; break;
        case 'b': out += '\b'; break;
        case 'f': out += '\f'; break;
        case 'n': out += '\n'; break;
        case 'r': out += '\r'; break;
        case 't': out += '\t'; break;
        case 'u': {
          unsigned code = 0;
          for (int i = 0; i < 4; ++i) {
            if (pos_ >= s_.size() || !std::isxdigit(static_cast<unsigned char>(s_[pos_]))) Fail("bad \\u escape");
            code = code * 16 + static_cast<unsigned>(std::stoi(std::string(1, s_[pos_++]), nullptr, 16));
          }
          // UTF-8 of the BMP code point (surrogates are kept as-is; names here are ASCII).
          if (code < 0x80) {
            out += static_cast<char>(code);
          } else if (code < 0x800) {
            out += static_cast<char>(0xC0 | (code >> 6));
            out += static_cast<char>(0x80 | (code & 0x3F));
          } else {
            out += static_cast<char>(0xE0 | (code >> 12));
            out += static_cast<char>(0x80 | ((code >> 6) & 0x3F));
            out += static_cast<char>(0x80 | (code & 0x3F));
          }
          break;
        }
        default: Fail(std::string("unknown escape '\\") + e + "'");
      }
    }
    return out;
  }

  const std::string& s_;
  const std::string& what_;
  size_t pos_ = 0;
};

[[noreturn]] void Bad(const std::string& what, const std::string& key, const std::string& why) {
  ThrowBadInput(what + ": FabScanPi config key '" + key + "' " + why);
}

const JsonValue& Need(const JsonValue& obj, const std::string& key, const std::string& path,
                      const std::string& what) {
  const JsonValue* v = obj.Find(key);
  if (v == nullptr) Bad(what, path.empty() ? key : path + "." + key, "is missing");
  return *v;
}

double Number(const JsonValue& v, const std::string& path, const std::string& what) {
  const double* d = std::get_if<double>(&v.value);
  if (d == nullptr) Bad(what, path, "must be a number");
  return *d;
}

std::vector<double> Numbers(const JsonValue& v, size_t n, const std::string& path, const std::string& what) {
  const auto* arr = std::get_if<JsonValue::Array>(&v.value);
  if (arr == nullptr || arr->size() != n) Bad(what, path, "must be an array of " + std::to_string(n) + " numbers");
  std::vector<double> out;
  for (size_t i = 0; i < n; ++i) out.push_back(Number((*arr)[i], path + "[" + std::to_string(i) + "]", what));
  return out;
}

cv::Matx33d Matrix3(const JsonValue& v, const std::string& path, const std::string& what) {
  const auto* arr = std::get_if<JsonValue::Array>(&v.value);
  if (arr == nullptr || arr->size() != 3) Bad(what, path, "must be a 3x3 array of arrays");
  cv::Matx33d m;
  for (int r = 0; r < 3; ++r) {
    const auto row = Numbers((*arr)[r], 3, path + "[" + std::to_string(r) + "]", what);
    for (int c = 0; c < 3; ++c) m(r, c) = row[c];
  }
  return m;
}

}  // namespace

JsonValue ParseJson(const std::string& text, const std::string& what) {
  return JsonParser(text, what).ParseDocument();
}

Rig RigFromFabscanJson(const std::string& json_text, const std::string& what,
                       const FabscanImportOptions& options) {
  if (options.frames_per_turn <= 0 || options.frames_per_turn > 100000) {
    ThrowUsage("--frames-per-turn must be a positive number of frames per full turn");
  }
  const JsonValue root = ParseJson(json_text, what);
  if (!std::holds_alternative<JsonValue::Object>(root.value)) ThrowBadInput(what + ": the FabScanPi config must be a JSON object");
  const JsonValue& calib = Need(root, "calibration", "", what);
  if (!std::holds_alternative<JsonValue::Object>(calib.value)) Bad(what, "calibration", "must be an object");
  Rig rig;
  rig.image_rotation_cw_deg = options.image_rotation_cw_deg;
  rig.camera.camera_matrix = Matrix3(Need(calib, "camera_matrix", "calibration", what), "calibration.camera_matrix", what);
  if (options.keep_distortion) {
    rig.camera.distortion = Numbers(Need(calib, "distortion_vector", "calibration", what), 5,
                                    "calibration.distortion_vector", what);
  } else {
    rig.camera.distortion = {0, 0, 0, 0, 0};
  }
  // Image size: camera.resolution (raw sensor), rotated.
  const JsonValue& camera = Need(root, "camera", "", what);
  const JsonValue& res = Need(camera, "resolution", "camera", what);
  const double w = Number(Need(res, "width", "camera.resolution", what), "camera.resolution.width", what);
  const double h = Number(Need(res, "height", "camera.resolution", what), "camera.resolution.height", what);
  if (!(w >= 1 && w <= 100000 && h >= 1 && h <= 100000) || w != std::floor(w) || h != std::floor(h)) {
    Bad(what, "camera.resolution", "must hold positive integer width and height");
  }
  const bool swap = options.image_rotation_cw_deg == 90 || options.image_rotation_cw_deg == 270;
  rig.camera.image_width = static_cast<int>(swap ? h : w);
  rig.camera.image_height = static_cast<int>(swap ? w : h);
  // Laser planes: n.X = distance  ->  n.X + c = 0 with c = -distance.
  const JsonValue& planes = Need(calib, "laser_planes", "calibration", what);
  const auto* arr = std::get_if<JsonValue::Array>(&planes.value);
  if (arr == nullptr || arr->empty()) Bad(what, "calibration.laser_planes", "must be a non-empty array");
  for (size_t i = 0; i < arr->size(); ++i) {
    const std::string path = "calibration.laser_planes[" + std::to_string(i) + "]";
    const auto n = Numbers(Need((*arr)[i], "normal", path, what), 3, path + ".normal", what);
    const double d = Number(Need((*arr)[i], "distance", path, what), path + ".distance", what);
    cv::Vec3d normal(n[0], n[1], n[2]);
    const double len = cv::norm(normal);
    if (!(len > 0.5 && len < 1.5)) Bad(what, path + ".normal", "must be a unit vector");
    rig.laser_planes.push_back(LaserPlane{normal / len, -d / len});
  }
  // Axis: X_cam = R X_platform + t; the platform origin (on the table) is t, its z axis R e_z
  // points up. Sense: axis R e_z with +step, the opposite of FabScanPi's own processing as the
  // data README describes it (+angle about platform z on the way to the object frame). The
  // recorded frames do not decide it: with planes passing near the axis the wrong sense only
  // turns one laser's cloud into the other's rotated, and both senses refine to ~0.1-0.2 mm
  // (0.11 mm this way, 0.17 mm the other; calib_fabscan_agreement_test.cc).
  const cv::Matx33d r = Matrix3(Need(calib, "platform_rotation", "calibration", what), "calibration.platform_rotation", what);
  const auto t = Numbers(Need(calib, "platform_translation", "calibration", what), 3, "calibration.platform_translation", what);
  const cv::Vec3d z_up = r * cv::Vec3d(0, 0, 1);
  if (!(cv::norm(z_up) > 0.5)) Bad(what, "calibration.platform_rotation", "must be a rotation matrix");
  TurntableParams tt;
  tt.axis_point_in_cam_mm = cv::Vec3d(t[0], t[1], t[2]);
  tt.axis_direction_in_cam = z_up / cv::norm(z_up);
  tt.step_deg = 360.0 / options.frames_per_turn;
  rig.turntable = tt;
  ValidateRig(rig, what);
  return rig;
}

}  // namespace lasersnap::turntable
