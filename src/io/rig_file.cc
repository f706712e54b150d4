// Rig and camera files (SPEC section 3), read and written with cv::FileStorage (YAML).
//
// Reading is defensive because rig files come from users and from other tools: the text is
// checked before cv::FileStorage sees it (size, NUL and other control bytes), every
// cv::Exception of the parser is turned into Error(kBadInput), and every key is checked for
// presence, type, shape and finiteness before ValidateRig checks the geometry. Matrices are
// decoded here rather than with cv::read so that a huge rows x cols cannot make OpenCV allocate
// before it notices the data is short.
#include "lasersnap/io/rig_file.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include <opencv2/core.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/io/atomic_file.h"

namespace lasersnap {
namespace {

constexpr size_t kMaxRigFileBytes = 1 << 20;  // rig files are a few kB; refuse anything > 1 MiB
constexpr int kMaxNesting = 64;               // maps/sequences inside each other
constexpr int kMaxMatrixElements = 1 << 16;
constexpr int kMaxIndentColumns = 256;        // block nesting depth <= indentation

[[noreturn]] void BadKey(const std::string& what, const std::string& key, const std::string& why) {
  ThrowBadInput(what + ": invalid rig: key '" + key + "' " + why);
}

[[noreturn]] void BadFile(const std::string& what, const std::string& why) {
  ThrowBadInput(what + ": not a valid rig file: " + why);
}

std::string OneLine(std::string s) {
  for (char& c : s) {
    if (c == '\n' || c == '\r' || c == '\t') c = ' ';
  }
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

// cv::FileStorage's parser puts "(LINE): what went wrong" in e.func and its own function name in
// e.err; other errors carry the text in e.err.
std::string CvMessage(const cv::Exception& e) {
  const std::string& f = e.func;
  const size_t close = f.find("): ");
  if (e.code == cv::Error::StsParseError && !f.empty() && f[0] == '(' && close != std::string::npos) {
    return OneLine("line " + f.substr(1, close - 1) + ": " + f.substr(close + 3));
  }
  return OneLine(e.err);
}

std::string TypeName(const cv::FileNode& node) {
  switch (node.type()) {
    case cv::FileNode::INT: return "an integer";
    case cv::FileNode::REAL: return "a real number";
    case cv::FileNode::STRING: return "the string '" + OneLine(node.string()).substr(0, 40) + "'";
    case cv::FileNode::SEQ: return "a sequence";
    case cv::FileNode::MAP: return "a map";
    default: return "nothing";
  }
}

// Bracket nesting outside quotes and comments: cv::FileStorage parses recursively, so a file
// of a million '[' must be refused before it reaches the parser.
int MaxFlowNesting(const std::string& text) {
  int depth = 0, max_depth = 0;
  char quote = 0;
  bool comment = false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '\n') comment = false;
    if (comment) continue;
    if (quote) {
      if (c == '\\' && quote == '"') {
        ++i;
      } else if (c == quote) {
        quote = 0;
      }
      continue;
    }
    if (c == '#') comment = true;
    else if (c == '"' || c == '\'') quote = c;
    else if (c == '[' || c == '{') max_depth = std::max(max_depth, ++depth);
    else if (c == ']' || c == '}') depth = std::max(0, depth - 1);
  }
  return max_depth;
}

// Line-level checks that keep cv::FileStorage (OpenCV 4.6) away from inputs it mishandles; each
// was found by fuzzing (tests/fuzz/corpus/rig/crash_*):
//  - a line starting with ':' (empty key) makes parseKey scan backwards over the indentation
//    and throw std::length_error instead of a parse error;
//  - a document whose first key is indented (" a: 1", or "--- a: 1") followed by less indented
//    '-' lines makes the parser loop forever;
//  - further documents ("---" / "..." after content) are not what a rig file holds;
//  - deep nesting on one line ("- - - - ... 1", "a: a: a: ... 1") or by huge indentation
//    overflows the stack of the recursive parser.
// PrepareText refuses lone carriage returns first, so "indentation" here is what OpenCV sees.
void CheckLayout(const std::string& text, size_t begin, const std::string& what) {
  bool content_seen = false, document_marker_seen = false;
  size_t line_no = 0, pos = begin;
  while (pos < text.size()) {
    size_t eol = text.find('\n', pos);
    if (eol == std::string::npos) eol = text.size();
    std::string line = text.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;  // blank or comment
    const std::string where = "line " + std::to_string(line_no) + ": ";
    if (line[first] == ':') BadFile(what, where + "a key is empty (the line starts with ':')");
    // The parser recurses once per level; "- - - ... 1" or "a: a: a: ... 1" on one line, or a
    // huge indentation, overflow the stack (found by a 200 kB "- - -" input). Rig files nest a
    // few levels; refuse lines that could nest deeper than a few hundred.
    if (first > static_cast<size_t>(kMaxIndentColumns)) {
      BadFile(what, where + "indented by more than " + std::to_string(kMaxIndentColumns) + " columns");
    }
    int inline_levels = 0;
    char quote = 0;
    for (size_t i = first; i < line.size(); ++i) {
      const char c = line[i];
      if (quote) {
        if (c == '\\' && quote == '"') ++i;
        else if (c == quote) quote = 0;
        continue;
      }
      if (c == '"' || c == '\'') quote = c;
      else if (c == '#' && i > 0 && line[i - 1] == ' ') break;  // comment
      else if (c == '-' && (i + 1 == line.size() || line[i + 1] == ' ') &&
               (i == first || line[i - 1] == ' ')) ++inline_levels;  // "- " sequence entry
      else if (c == ':' && (i + 1 == line.size() || line[i + 1] == ' ')) ++inline_levels;  // "key: "
    }
    if (inline_levels > kMaxNesting) {
      BadFile(what, where + "more than " + std::to_string(kMaxNesting) + " nested keys or '- ' entries on one line");
    }
    const bool marker = line.compare(0, 3, "---") == 0 || line.compare(0, 3, "...") == 0;
    if (!content_seen) {
      if (line[0] == '%') continue;  // directive (%YAML:1.0)
      if (marker && !document_marker_seen) {
        const size_t rest = line.find_first_not_of(" \t", 3);
        if (rest != std::string::npos && line[rest] != '#') {
          BadFile(what, where + "put the first key on its own line after '---'");
        }
        document_marker_seen = true;
        continue;
      }
      if (first != 0) BadFile(what, where + "the top-level keys must start in the first column");
      content_seen = true;
    } else if (marker) {
      BadFile(what, where + "a rig file holds one YAML document; remove the second '---' / '...'");
    }
  }
}

// Checks the raw bytes and returns the text to hand to cv::FileStorage (with a %YAML header,
// which FileStorage needs to recognise YAML in memory).
std::string PrepareText(const std::string& text, const std::string& what) {
  if (text.size() > kMaxRigFileBytes) {
    BadFile(what, "it is " + std::to_string(text.size()) + " bytes; rig files are YAML text of a " +
                      "few kB (limit 1 MiB)");
  }
  size_t begin = 0;
  if (text.compare(0, 3, "\xEF\xBB\xBF") == 0) begin = 3;  // UTF-8 byte order mark
  bool blank = true;
  for (size_t i = begin; i < text.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if ((c < 0x20 && c != '\n' && c != '\r' && c != '\t') || c == 0x7f) {
      char hex[8];
      std::snprintf(hex, sizeof(hex), "0x%02x", c);
      BadFile(what, std::string("binary data (byte ") + hex + " at offset " + std::to_string(i) +
                        "); expected YAML text as written by lasersnap or cv::FileStorage");
    }
    if (c == '\r' && (i + 1 == text.size() || text[i + 1] != '\n')) {
      // A lone CR hides indentation from CheckLayout (OpenCV skips it like a space); only
      // CRLF line ends are accepted (found by fuzzing: crash_hang_lone_cr.yml).
      BadFile(what, "stray carriage return at offset " + std::to_string(i) +
                        "; use LF or CRLF line ends");
    }
    if (c != ' ' && c != '\n' && c != '\r' && c != '\t') blank = false;
  }
  if (blank) BadFile(what, "the file is empty");
  CheckLayout(text, begin, what);
  if (MaxFlowNesting(text) > kMaxNesting) {
    BadFile(what, "brackets nested more than " + std::to_string(kMaxNesting) + " deep");
  }
  std::string body = text.substr(begin);
  // Leading blank lines and comments may precede the directive.
  size_t first = 0;
  while (first < body.size()) {
    const size_t eol = body.find('\n', first);
    const size_t end = eol == std::string::npos ? body.size() : eol;
    const size_t nonspace = body.find_first_not_of(" \t\r", first);
    if (nonspace < end && body[nonspace] != '#') break;
    if (eol == std::string::npos) break;
    first = eol + 1;
  }
  if (body.compare(first, 5, "%YAML") == 0) return body.substr(first);
  return "%YAML:1.0\n" + body;
}

// An open FileStorage over checked text; cv::Exception becomes Error(kBadInput).
cv::FileStorage OpenYaml(const std::string& text, const std::string& what) {
  const std::string prepared = PrepareText(text, what);
  cv::FileStorage fs;
  try {
    fs.open(prepared, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
  } catch (const cv::Exception& e) {
    BadFile(what, "YAML syntax error (" + CvMessage(e) + "); check indentation and brackets");
  } catch (const std::exception& e) {
    // OpenCV 4.6's YAML parser lets std::length_error escape on some malformed keys (e.g. an
    // empty key inside a flow map, "{ : 1}"); it is thrown before anything is written.
    BadFile(what, std::string("YAML syntax error (an empty or malformed key; cv::FileStorage: ") +
                      e.what() + ")");
  }
  if (!fs.isOpened()) BadFile(what, "cv::FileStorage could not parse it as YAML");
  return fs;
}

// Nesting depth of a parsed node (block-style nesting is not covered by MaxFlowNesting).
int NodeDepth(const cv::FileNode& node, int depth) {
  if (depth > kMaxNesting) return depth;
  int max_depth = depth;
  if (node.isMap() || node.isSeq()) {
    for (const cv::FileNode& child : node) max_depth = std::max(max_depth, NodeDepth(child, depth + 1));
  }
  return max_depth;
}

// ---- typed accessors: every one names the key (dotted path) it refuses ----

double ReadNumber(const cv::FileNode& node, const std::string& what, const std::string& key) {
  double v = 0.0;
  if (node.isInt()) {
    v = static_cast<int>(node);
  } else if (node.isReal()) {
    v = node.real();
  } else if (node.empty() || node.isNone()) {
    BadKey(what, key, "is missing");
  } else {
    BadKey(what, key, "must be a number, got " + TypeName(node));
  }
  if (!std::isfinite(v)) BadKey(what, key, "is not finite (NaN or infinity)");
  return v;
}

int ReadInt(const cv::FileNode& node, const std::string& what, const std::string& key) {
  if (node.isInt()) return static_cast<int>(node);
  if (node.isReal()) {
    const double v = node.real();
    if (!std::isfinite(v)) BadKey(what, key, "is not finite (NaN or infinity)");
    if (v == std::floor(v) && std::abs(v) < 2e9) return static_cast<int>(v);
    std::ostringstream got;
    got.precision(17);
    got << v;
    BadKey(what, key, "must be an integer, got " + got.str());
  }
  if (node.empty() || node.isNone()) BadKey(what, key, "is missing");
  BadKey(what, key, "must be an integer, got " + TypeName(node));
}

cv::FileNode Require(const cv::FileNode& map, const std::string& name, const std::string& what,
                     const std::string& key) {
  cv::FileNode node = map[name];
  if (node.empty() || node.isNone()) BadKey(what, key, "is missing");
  return node;
}

// A sequence of numbers; `expected` < 0 means any non-zero length.
std::vector<double> ReadNumberSeq(const cv::FileNode& node, const std::string& what,
                                  const std::string& key, int expected) {
  if (!node.isSeq()) {
    BadKey(what, key, "must be a sequence of numbers [a, b, ...], got " + TypeName(node));
  }
  std::vector<double> values;
  int i = 0;
  for (const cv::FileNode& item : node) {
    values.push_back(ReadNumber(item, what, key + "[" + std::to_string(i++) + "]"));
  }
  if (expected >= 0 && static_cast<int>(values.size()) != expected) {
    BadKey(what, key, "must have " + std::to_string(expected) + " numbers, got " +
                          std::to_string(values.size()));
  }
  if (expected < 0 && values.empty()) BadKey(what, key, "is an empty sequence");
  return values;
}

// Decoded !!opencv-matrix (rows, cols, dt, data), single channel, as CV_64F.
struct MatrixNode {
  int rows = 0, cols = 0;
  std::vector<double> data;
};

// The element type code of a single-channel dt ("d", "f", "i", "u", "c", "s", "w", "1d"...).
bool SingleChannelDt(const std::string& dt) {
  std::string t = dt;
  if (t.size() == 2 && t[0] == '1') t = t.substr(1);
  return t.size() == 1 && std::string("ucwsifd").find(t[0]) != std::string::npos;
}

MatrixNode ReadMatrix(const cv::FileNode& node, const std::string& what, const std::string& key) {
  if (!node.isMap()) {
    BadKey(what, key, "must be an !!opencv-matrix (rows, cols, dt, data), got " + TypeName(node));
  }
  MatrixNode m;
  m.rows = ReadInt(Require(node, "rows", what, key + ".rows"), what, key + ".rows");
  m.cols = ReadInt(Require(node, "cols", what, key + ".cols"), what, key + ".cols");
  const cv::FileNode dt = Require(node, "dt", what, key + ".dt");
  if (!dt.isString() || !SingleChannelDt(dt.string())) {
    BadKey(what, key + ".dt", "must be a single-channel element type such as d, got " + TypeName(dt));
  }
  if (m.rows < 1 || m.cols < 1 || static_cast<long long>(m.rows) * m.cols > kMaxMatrixElements) {
    BadKey(what, key, "has an invalid shape " + std::to_string(m.rows) + "x" + std::to_string(m.cols));
  }
  m.data = ReadNumberSeq(Require(node, "data", what, key + ".data"), what, key + ".data", -1);
  if (static_cast<long long>(m.data.size()) != static_cast<long long>(m.rows) * m.cols) {
    BadKey(what, key + ".data", "holds " + std::to_string(m.data.size()) + " numbers but the matrix is " +
                                    std::to_string(m.rows) + "x" + std::to_string(m.cols));
  }
  return m;
}

std::string ShapeText(const MatrixNode& m) {
  return std::to_string(m.rows) + "x" + std::to_string(m.cols);
}

cv::Vec3d ToVec3(const std::vector<double>& v) { return cv::Vec3d(v[0], v[1], v[2]); }

LaserPlane ReadPlane(const cv::FileNode& node, const std::string& what, const std::string& key) {
  const std::vector<double> v = ReadNumberSeq(node, what, key, 4);
  LaserPlane plane;
  plane.normal_in_cam = cv::Vec3d(v[0], v[1], v[2]);
  plane.c_mm = v[3];
  return plane;
}

void CheckUniqueKeys(const cv::FileNode& map, const std::string& what, const std::string& prefix) {
  std::set<std::string> seen;
  for (const cv::FileNode& child : map) {
    if (!seen.insert(child.name()).second) {
      BadKey(what, prefix + child.name(), "appears more than once");
    }
  }
}

const std::set<std::string>& KnownTopLevelKeys() {
  static const std::set<std::string> keys = {
      "image_width", "image_height", "camera_matrix",   "distortion_coefficients",
      "raster",      "laser_plane",  "laser_planes",    "turntable",
      "image_rotation_cw_deg"};
  return keys;
}
const std::set<std::string>& KnownRasterKeys() {
  static const std::set<std::string> keys = {"baseline_d_mm", "offset_a_mm", "elevation_angles_deg"};
  return keys;
}
const std::set<std::string>& KnownTurntableKeys() {
  static const std::set<std::string> keys = {"axis_point_mm", "axis_direction", "step_deg"};
  return keys;
}

Rig ParseRoot(const cv::FileNode& root, const std::string& what) {
  if (root.empty() || root.isNone() || (root.isMap() && root.size() == 0)) {
    BadFile(what, "the file holds no keys (expected image_width, image_height, camera_matrix, ...)");
  }
  if (!root.isMap()) {
    BadFile(what, "the top level must be a map of keys (image_width: ..., camera_matrix: ...), got " +
                      TypeName(root));
  }
  if (NodeDepth(root, 0) > kMaxNesting) {
    BadFile(what, "maps and sequences nested more than " + std::to_string(kMaxNesting) + " deep");
  }
  CheckUniqueKeys(root, what, "");

  Rig rig;
  CameraIntrinsics& cam = rig.camera;
  cam.image_width = ReadInt(Require(root, "image_width", what, "image_width"), what, "image_width");
  cam.image_height = ReadInt(Require(root, "image_height", what, "image_height"), what, "image_height");

  const MatrixNode k = ReadMatrix(Require(root, "camera_matrix", what, "camera_matrix"), what,
                                  "camera_matrix");
  if (k.rows != 3 || k.cols != 3) BadKey(what, "camera_matrix", "must be 3x3, got " + ShapeText(k));
  for (int i = 0; i < 9; ++i) cam.camera_matrix.val[i] = k.data[i];

  const cv::FileNode dist = Require(root, "distortion_coefficients", what, "distortion_coefficients");
  if (dist.isSeq()) {
    cam.distortion = ReadNumberSeq(dist, what, "distortion_coefficients", -1);
  } else {
    const MatrixNode d = ReadMatrix(dist, what, "distortion_coefficients");
    if (d.rows != 1 && d.cols != 1) {
      BadKey(what, "distortion_coefficients", "must be 1xN or Nx1, got " + ShapeText(d));
    }
    cam.distortion = d.data;
  }

  const cv::FileNode rotation = root["image_rotation_cw_deg"];
  if (!rotation.empty() && !rotation.isNone()) {
    rig.image_rotation_cw_deg = ReadInt(rotation, what, "image_rotation_cw_deg");
  }

  const cv::FileNode raster = root["raster"];
  if (!raster.empty() && !raster.isNone()) {
    if (!raster.isMap()) BadKey(what, "raster", "must be a map, got " + TypeName(raster));
    CheckUniqueKeys(raster, what, "raster.");
    RasterParams r;
    r.baseline_d_mm = ReadNumber(Require(raster, "baseline_d_mm", what, "raster.baseline_d_mm"),
                                 what, "raster.baseline_d_mm");
    const cv::FileNode offset = raster["offset_a_mm"];
    if (!offset.empty() && !offset.isNone()) {
      r.offset_a_mm = ReadNumber(offset, what, "raster.offset_a_mm");
    }
    r.elevation_angles_deg =
        ReadNumberSeq(Require(raster, "elevation_angles_deg", what, "raster.elevation_angles_deg"),
                      what, "raster.elevation_angles_deg", -1);
    rig.raster = r;
  }

  const cv::FileNode plane = root["laser_plane"];
  const cv::FileNode planes = root["laser_planes"];
  const bool has_plane = !plane.empty() && !plane.isNone();
  const bool has_planes = !planes.empty() && !planes.isNone();
  if (has_plane && has_planes) {
    BadKey(what, "laser_planes", "and 'laser_plane' are both given; keep one");
  }
  if (has_plane) rig.laser_planes.push_back(ReadPlane(plane, what, "laser_plane"));
  if (has_planes) {
    if (!planes.isSeq() || planes.size() == 0) {
      BadKey(what, "laser_planes", "must be a non-empty sequence [[nx, ny, nz, c], ...], got " +
                                       TypeName(planes));
    }
    int i = 0;
    for (const cv::FileNode& p : planes) {
      rig.laser_planes.push_back(ReadPlane(p, what, "laser_planes[" + std::to_string(i++) + "]"));
    }
  }

  const cv::FileNode turntable = root["turntable"];
  if (!turntable.empty() && !turntable.isNone()) {
    if (!turntable.isMap()) BadKey(what, "turntable", "must be a map, got " + TypeName(turntable));
    CheckUniqueKeys(turntable, what, "turntable.");
    TurntableParams t;
    t.axis_point_in_cam_mm = ToVec3(ReadNumberSeq(
        Require(turntable, "axis_point_mm", what, "turntable.axis_point_mm"), what,
        "turntable.axis_point_mm", 3));
    t.axis_direction_in_cam = ToVec3(ReadNumberSeq(
        Require(turntable, "axis_direction", what, "turntable.axis_direction"), what,
        "turntable.axis_direction", 3));
    t.step_deg = ReadNumber(Require(turntable, "step_deg", what, "turntable.step_deg"), what,
                            "turntable.step_deg");
    rig.turntable = t;
  }
  return rig;
}

// ---- writing ----

// Keys of an !!opencv-matrix / !!opencv-nd-matrix map.
bool LooksLikeMatrix(const cv::FileNode& map) {
  std::set<std::string> keys;
  for (const cv::FileNode& child : map) keys.insert(child.name());
  return keys == std::set<std::string>{"rows", "cols", "dt", "data"} ||
         keys == std::set<std::string>{"sizes", "dt", "data"};
}

// Decodes a matrix node as cv::read would, but only after checking that shape, type and data
// agree (cv::read allocates rows x cols first). Returns an empty Mat when it is not one.
cv::Mat DecodeMatrixSafely(const cv::FileNode& node) {
  const cv::FileNode dt = node["dt"], data = node["data"];
  if (!dt.isString() || !data.isSeq()) return cv::Mat();
  const std::string t = dt.string();
  // dt: optional channel count 1..4 and one element type.
  int channels = 1;
  std::string type = t;
  if (t.size() == 2 && t[0] >= '1' && t[0] <= '4') {
    channels = t[0] - '0';
    type = t.substr(1);
  }
  if (type.size() != 1 || std::string("ucwsifd").find(type[0]) == std::string::npos) return cv::Mat();
  long long total = 1;
  if (node["sizes"].isSeq()) {
    const cv::FileNode sizes = node["sizes"];
    if (sizes.size() < 1 || sizes.size() > 4) return cv::Mat();
    for (const cv::FileNode& s : sizes) {
      if (!s.isInt() || static_cast<int>(s) < 1) return cv::Mat();
      total *= static_cast<int>(s);
      if (total > kMaxMatrixElements) return cv::Mat();
    }
  } else {
    const cv::FileNode rows = node["rows"], cols = node["cols"];
    if (!rows.isInt() || !cols.isInt()) return cv::Mat();
    const long long r = static_cast<int>(rows), c = static_cast<int>(cols);
    if (r < 1 || c < 1 || r * c > kMaxMatrixElements) return cv::Mat();
    total = r * c;
  }
  if (static_cast<long long>(data.size()) != total * channels) return cv::Mat();
  for (const cv::FileNode& v : data) {
    if (!v.isInt() && !v.isReal()) return cv::Mat();
  }
  cv::Mat m;
  try {
    cv::read(node, m, cv::Mat());
  } catch (const cv::Exception&) {
    return cv::Mat();
  }
  return m;
}

void CopyNode(cv::FileStorage& out, const std::string& name, const cv::FileNode& node, int depth) {
  if (depth > kMaxNesting) {
    ThrowBadInput("rig: key '" + name + "' is nested too deeply to rewrite");
  }
  if (node.isMap()) {
    if (LooksLikeMatrix(node)) {
      const cv::Mat m = DecodeMatrixSafely(node);
      if (!m.empty()) {
        cv::write(out, name, m);
        return;
      }
    }
    out.startWriteStruct(name, cv::FileNode::MAP);
    for (const cv::FileNode& child : node) CopyNode(out, child.name(), child, depth + 1);
    out.endWriteStruct();
  } else if (node.isSeq()) {
    bool all_scalars = true;
    for (const cv::FileNode& child : node) all_scalars = all_scalars && !child.isMap() && !child.isSeq();
    out.startWriteStruct(name, cv::FileNode::SEQ | (all_scalars ? cv::FileNode::FLOW : 0));
    for (const cv::FileNode& child : node) CopyNode(out, std::string(), child, depth + 1);
    out.endWriteStruct();
  } else if (node.isInt()) {
    out.write(name, static_cast<int>(node));
  } else if (node.isReal()) {
    out.write(name, node.real());
  } else if (node.isString()) {
    out.write(name, node.string());
  } else {
    out.write(name, std::string());
  }
}

void CopyUnknownChildren(cv::FileStorage& out, const cv::FileNode& map,
                         const std::set<std::string>& known) {
  if (!map.isMap()) return;
  for (const cv::FileNode& child : map) {
    if (known.count(child.name()) == 0) CopyNode(out, child.name(), child, 1);
  }
}

void WriteNumberSeq(cv::FileStorage& out, const std::string& name, const std::vector<double>& v) {
  out.startWriteStruct(name, cv::FileNode::SEQ | cv::FileNode::FLOW);
  for (double x : v) out.write(std::string(), x);
  out.endWriteStruct();
}

}  // namespace

Rig ParseRigYaml(const std::string& yaml_text, const std::string& what) {
  Rig rig;
  try {
    cv::FileStorage fs = OpenYaml(yaml_text, what);
    rig = ParseRoot(fs.root(), what);
  } catch (const cv::Exception& e) {
    BadFile(what, "cv::FileStorage failed (" + CvMessage(e) + ")");
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    BadFile(what, std::string("cv::FileStorage failed (") + e.what() + ")");
  }
  ValidateRig(rig, what);
  rig.source_yaml = yaml_text;
  return rig;
}

Rig ReadRigFile(const std::filesystem::path& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    ThrowBadInput(path.string() + ": rig file does not exist");
  }
  if (fs::is_directory(path, ec)) {
    ThrowBadInput(path.string() + ": is a folder, expected a rig file (.yml)");
  }
  const auto size = fs::file_size(path, ec);
  if (!ec && size > kMaxRigFileBytes) {
    BadFile(path.string(), "it is " + std::to_string(size) + " bytes; rig files are YAML text of a " +
                               "few kB (limit 1 MiB)");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowBadInput(path.string() + ": cannot open rig file for reading");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) ThrowBadInput(path.string() + ": cannot read rig file");
  return ParseRigYaml(text.str(), path.string());
}

std::string RigToYaml(const Rig& rig) {
  // The unknown keys to carry over come from the text the rig was read from.
  cv::FileStorage source;
  cv::FileNode source_root;
  if (!rig.source_yaml.empty()) {
    try {
      source = OpenYaml(rig.source_yaml, "rig source text");
      source_root = source.root();
      if (!source_root.isMap()) source_root = cv::FileNode();
    } catch (const cv::Exception& e) {
      ThrowBadInput("rig source text: cannot parse it to keep its unknown keys (" + CvMessage(e) + ")");
    }
  }
  try {
    cv::FileStorage out(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                                    cv::FileStorage::FORMAT_YAML);
    const CameraIntrinsics& cam = rig.camera;
    out.write("image_width", cam.image_width);
    out.write("image_height", cam.image_height);
    out.write("camera_matrix", cv::Mat(cam.camera_matrix));
    std::vector<double> dist = cam.distortion;
    if (dist.empty()) dist.assign(5, 0.0);
    out.write("distortion_coefficients", cv::Mat(1, static_cast<int>(dist.size()), CV_64F, dist.data()));
    if (rig.image_rotation_cw_deg != 0) out.write("image_rotation_cw_deg", rig.image_rotation_cw_deg);
    if (rig.raster) {
      out.startWriteStruct("raster", cv::FileNode::MAP);
      out.write("baseline_d_mm", rig.raster->baseline_d_mm);
      out.write("offset_a_mm", rig.raster->offset_a_mm);
      WriteNumberSeq(out, "elevation_angles_deg", rig.raster->elevation_angles_deg);
      if (!source_root.empty()) CopyUnknownChildren(out, source_root["raster"], KnownRasterKeys());
      out.endWriteStruct();
    }
    auto plane_values = [](const LaserPlane& p) {
      return std::vector<double>{p.normal_in_cam[0], p.normal_in_cam[1], p.normal_in_cam[2], p.c_mm};
    };
    if (rig.laser_planes.size() == 1) {
      WriteNumberSeq(out, "laser_plane", plane_values(rig.laser_planes[0]));
    } else if (rig.laser_planes.size() > 1) {
      out.startWriteStruct("laser_planes", cv::FileNode::SEQ);
      for (const LaserPlane& p : rig.laser_planes) WriteNumberSeq(out, std::string(), plane_values(p));
      out.endWriteStruct();
    }
    if (rig.turntable) {
      const TurntableParams& t = *rig.turntable;
      out.startWriteStruct("turntable", cv::FileNode::MAP);
      WriteNumberSeq(out, "axis_point_mm",
                     {t.axis_point_in_cam_mm[0], t.axis_point_in_cam_mm[1], t.axis_point_in_cam_mm[2]});
      WriteNumberSeq(out, "axis_direction", {t.axis_direction_in_cam[0], t.axis_direction_in_cam[1],
                                             t.axis_direction_in_cam[2]});
      out.write("step_deg", t.step_deg);
      if (!source_root.empty()) CopyUnknownChildren(out, source_root["turntable"], KnownTurntableKeys());
      out.endWriteStruct();
    }
    if (!source_root.empty()) CopyUnknownChildren(out, source_root, KnownTopLevelKeys());
    return out.releaseAndGetString();
  } catch (const cv::Exception& e) {
    ThrowBadInput("cannot write the rig as YAML (" + CvMessage(e) +
                  "); an unknown key of the source file may not be representable");
  }
}

void WriteRigFile(const Rig& rig, const std::filesystem::path& path) {
  ValidateRig(rig, path.string());
  const std::string text = RigToYaml(rig);
  WriteFileAtomically(path, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error(ExitCode::kOther, "cannot create '" + tmp.string() + "'");
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    out.flush();
    if (!out) throw Error(ExitCode::kOther, "cannot write '" + tmp.string() + "' (disk full?)");
  });
}

}  // namespace lasersnap
