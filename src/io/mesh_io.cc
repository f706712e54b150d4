// Mesh export and import (SPEC section 5): OBJ + MTL + texture image, binary little-endian PLY,
// binary STL. Every export goes through AtomicFileSet so its files appear together or not at all.
#include "lasersnap/io/mesh_io.h"

#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <string_view>

#include <opencv2/imgcodecs.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/io/atomic_file.h"

namespace lasersnap {
namespace fs = std::filesystem;

namespace {

static_assert(std::endian::native == std::endian::little || std::endian::native == std::endian::big);

std::string LowerExtension(const fs::path& path) {
  std::string ext = path.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

// Meshes built by our code are consistent; this catches programming errors before any byte is
// written, so a bad mesh never produces a file other tools choke on.
void CheckMesh(const Mesh& mesh, const fs::path& path) {
  const size_t n = mesh.vertices_mm.size();
  auto bad = [&](const std::string& why) {
    throw Error(ExitCode::kOther, "cannot write '" + path.string() + "': inconsistent mesh: " + why);
  };
  if (!mesh.colors_rgb.empty() && mesh.colors_rgb.size() != n) bad("colors_rgb size != #vertices");
  if (!mesh.normals.empty() && mesh.normals.size() != n) bad("normals size != #vertices");
  if (!mesh.texcoords_st.empty() && mesh.texcoords_st.size() != n) bad("texcoords size != #vertices");
  if (n > static_cast<size_t>(std::numeric_limits<int32_t>::max())) bad("too many vertices");
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int i = mesh.faces[f][k];
      if (i < 0 || static_cast<size_t>(i) >= n) {
        bad("face " + std::to_string(f) + " refers to vertex " + std::to_string(i));
      }
    }
  }
  if (!mesh.texture_bgr.empty() && mesh.texture_bgr.type() != CV_8UC3 &&
      mesh.texture_bgr.type() != CV_8UC1) {
    bad("texture must be CV_8UC3");
  }
}

void WriteBytes(const fs::path& tmp, const std::string& bytes) {
  std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
  if (!out) throw Error(ExitCode::kOther, "cannot create '" + tmp.string() + "'");
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.flush();
  if (!out) throw Error(ExitCode::kOther, "cannot write '" + tmp.string() + "' (disk full?)");
}

// Little-endian binary output.
template <typename T>
void PutLe(std::string& out, T value) {
  static_assert(std::is_trivially_copyable_v<T>);
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  if constexpr (std::endian::native == std::endian::big) std::reverse(bytes, bytes + sizeof(T));
  out.append(bytes, sizeof(T));
}

template <typename T>
T GetLe(const char* p) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, p, sizeof(T));
  if constexpr (std::endian::native == std::endian::big) std::reverse(bytes, bytes + sizeof(T));
  T value;
  std::memcpy(&value, bytes, sizeof(T));
  return value;
}

// Shortest text that reads back as the same float.
void AppendFloat(std::string& out, float v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  out.append(buf, r.ptr);
}

bool IsTextured(const Mesh& mesh) { return !mesh.texture_bgr.empty() && mesh.HasTexcoords(); }

// Per-vertex colours for PLY: the mesh's own, else sampled from the texture (nearest pixel at
// u = s W - 0.5, v = (1 - t) H - 0.5, the inverse of SPEC section 5), else none.
std::vector<cv::Vec3b> VertexColorsRgb(const Mesh& mesh) {
  if (mesh.HasColors()) return mesh.colors_rgb;
  if (!IsTextured(mesh)) return {};
  cv::Mat tex = mesh.texture_bgr;
  if (tex.channels() == 1) cv::merge(std::vector<cv::Mat>{tex, tex, tex}, tex);
  std::vector<cv::Vec3b> colors(mesh.NumVertices());
  for (size_t i = 0; i < colors.size(); ++i) {
    const cv::Vec2f st = mesh.texcoords_st[i];
    const int u = std::clamp(static_cast<int>(std::lround(st[0] * tex.cols - 0.5)), 0, tex.cols - 1);
    const int v = std::clamp(static_cast<int>(std::lround((1.0f - st[1]) * tex.rows - 0.5)), 0, tex.rows - 1);
    const cv::Vec3b bgr = tex.at<cv::Vec3b>(v, u);
    colors[i] = cv::Vec3b(bgr[2], bgr[1], bgr[0]);
  }
  return colors;
}

std::string ReadWholeFile(const fs::path& path, const std::string& kind) {
  std::error_code ec;
  if (!fs::exists(path, ec)) ThrowBadInput(path.string() + ": " + kind + " file does not exist");
  if (fs::is_directory(path, ec)) ThrowBadInput(path.string() + ": is a folder, expected a " + kind + " file");
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowBadInput(path.string() + ": cannot open " + kind + " file for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// ---- OBJ text parsing helpers ----

std::string_view Trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> SplitWords(std::string_view s) {
  std::vector<std::string_view> words;
  size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
    const size_t start = i;
    while (i < s.size() && !std::isspace(static_cast<unsigned char>(s[i]))) ++i;
    if (i > start) words.push_back(s.substr(start, i - start));
  }
  return words;
}

bool ParseFloat(std::string_view s, float& v) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

bool ParseInt(std::string_view s, long long& v) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

// The texture file named by map_Kd in an MTL (options such as -o are skipped).
std::string TextureFromMtl(const fs::path& mtl_path) {
  std::ifstream in(mtl_path, std::ios::binary);
  if (!in) ThrowBadInput(mtl_path.string() + ": material file named by mtllib cannot be opened");
  std::string line;
  while (std::getline(in, line)) {
    const auto words = SplitWords(line);
    if (words.size() >= 2 && words[0] == "map_Kd") {
      // "map_Kd -o u v file" -> last word; "map_Kd my scan_texture.png" -> the rest of the line.
      if (words[1].front() == '-') return std::string(words.back());
      return std::string(Trim(std::string_view(line).substr(line.find("map_Kd") + 6)));
    }
  }
  return {};
}

// ---- PLY header ----

struct PlyProperty {
  std::string name;
  std::string type;        // scalar type, or the item type of a list
  std::string count_type;  // list count type; empty for scalars
};
struct PlyElement {
  std::string name;
  long long count = 0;
  std::vector<PlyProperty> properties;
};

int PlyTypeSize(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "int32" || t == "uint32" || t == "float" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

double PlyValue(const char* p, const std::string& t) {
  if (t == "char" || t == "int8") return static_cast<int8_t>(*p);
  if (t == "uchar" || t == "uint8") return static_cast<uint8_t>(*p);
  if (t == "short" || t == "int16") return GetLe<int16_t>(p);
  if (t == "ushort" || t == "uint16") return GetLe<uint16_t>(p);
  if (t == "int" || t == "int32") return GetLe<int32_t>(p);
  if (t == "uint" || t == "uint32") return GetLe<uint32_t>(p);
  if (t == "float" || t == "float32") return GetLe<float>(p);
  return GetLe<double>(p);
}

}  // namespace

bool IsMeshExtension(const fs::path& path) {
  const std::string ext = LowerExtension(path);
  return ext == ".obj" || ext == ".ply" || ext == ".stl";
}

void WriteMesh(const Mesh& mesh, const fs::path& path, const MeshWriteOptions& options) {
  const std::string ext = LowerExtension(path);
  if (ext == ".obj") return WriteObj(mesh, path, options);
  if (ext == ".ply") return WritePly(mesh, path, options);
  if (ext == ".stl") return WriteStl(mesh, path);
  ThrowUsage("'" + path.string() + "': unknown mesh format '" + path.extension().string() +
             "'; use .obj, .ply or .stl");
}

void WriteObj(const Mesh& mesh, const fs::path& path, const MeshWriteOptions& options) {
  CheckMesh(mesh, path);
  const bool textured = IsTextured(mesh);
  const std::string stem = path.stem().string();
  const fs::path folder = path.parent_path();
  const std::string mtl_name = stem + ".mtl";
  const std::string texture_name = stem + "_texture" + options.texture_extension;

  // Encode the texture before anything touches the disk.
  std::string texture_bytes;
  if (textured) {
    std::vector<uchar> buf;
    bool ok = false;
    try {
      ok = cv::imencode(options.texture_extension, mesh.texture_bgr, buf);
    } catch (const cv::Exception& e) {
      throw Error(ExitCode::kOther, "cannot write '" + (folder / texture_name).string() +
                                        "': cannot encode the texture (" + e.err + ")");
    }
    if (!ok) {
      throw Error(ExitCode::kOther, "cannot write '" + (folder / texture_name).string() +
                                        "': cannot encode the texture as " + options.texture_extension);
    }
    texture_bytes.assign(buf.begin(), buf.end());
  }

  std::string obj;
  obj.reserve(mesh.NumVertices() * 40 + mesh.NumFaces() * 30 + 256);
  obj += "# LaserSnap mesh: vertices in millimetres; vt s = (u + 0.5) / W, t = 1 - (v + 0.5) / H\n";
  if (textured) obj += "mtllib " + mtl_name + "\n";
  for (const cv::Vec3f& v : mesh.vertices_mm) {
    obj += "v ";
    AppendFloat(obj, v[0]);
    obj += ' ';
    AppendFloat(obj, v[1]);
    obj += ' ';
    AppendFloat(obj, v[2]);
    obj += '\n';
  }
  if (textured) {
    for (const cv::Vec2f& st : mesh.texcoords_st) {
      obj += "vt ";
      AppendFloat(obj, st[0]);
      obj += ' ';
      AppendFloat(obj, st[1]);
      obj += '\n';
    }
    obj += "usemtl lasersnap_texture\n";
  }
  for (const cv::Vec3i& f : mesh.faces) {
    obj += 'f';
    for (int k = 0; k < 3; ++k) {
      const std::string i = std::to_string(f[k] + 1);
      obj += ' ';
      obj += i;
      if (textured) {
        obj += '/';
        obj += i;
      }
    }
    obj += '\n';
  }

  AtomicFileSet files;
  if (textured) {
    const std::string mtl = "# LaserSnap material\nnewmtl lasersnap_texture\nKa 1 1 1\nKd 1 1 1\n"
                            "Ks 0 0 0\nd 1\nillum 1\nmap_Kd " + texture_name + "\n";
    WriteBytes(files.Add(folder / texture_name), texture_bytes);
    WriteBytes(files.Add(folder / mtl_name), mtl);
  }
  WriteBytes(files.Add(path), obj);  // the .obj last: it appears only once its parts are there
  files.Commit();
}

void WritePly(const Mesh& mesh, const fs::path& path, const MeshWriteOptions& options) {
  CheckMesh(mesh, path);
  const std::vector<cv::Vec3b> colors = VertexColorsRgb(mesh);
  const bool with_faces = !options.points_only;
  std::string header = "ply\nformat binary_little_endian 1.0\ncomment LaserSnap mesh, millimetres\n";
  header += "element vertex " + std::to_string(mesh.NumVertices()) + "\n";
  header += "property float x\nproperty float y\nproperty float z\n";
  if (!colors.empty()) header += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (mesh.HasNormals()) header += "property float nx\nproperty float ny\nproperty float nz\n";
  if (mesh.HasTexcoords()) header += "property float s\nproperty float t\n";
  header += "element face " + std::to_string(with_faces ? mesh.NumFaces() : 0) + "\n";
  header += "property list uchar int vertex_indices\nend_header\n";

  std::string data = header;
  data.reserve(header.size() + mesh.NumVertices() * 32 + mesh.NumFaces() * 13);
  for (size_t i = 0; i < mesh.NumVertices(); ++i) {
    for (int k = 0; k < 3; ++k) PutLe<float>(data, mesh.vertices_mm[i][k]);
    if (!colors.empty()) {
      for (int k = 0; k < 3; ++k) data += static_cast<char>(colors[i][k]);
    }
    if (mesh.HasNormals()) {
      for (int k = 0; k < 3; ++k) PutLe<float>(data, mesh.normals[i][k]);
    }
    if (mesh.HasTexcoords()) {
      PutLe<float>(data, mesh.texcoords_st[i][0]);
      PutLe<float>(data, mesh.texcoords_st[i][1]);
    }
  }
  if (with_faces) {
    for (const cv::Vec3i& f : mesh.faces) {
      data += static_cast<char>(3);
      for (int k = 0; k < 3; ++k) PutLe<int32_t>(data, f[k]);
    }
  }
  AtomicFileSet files;
  WriteBytes(files.Add(path), data);
  files.Commit();
}

void WriteStl(const Mesh& mesh, const fs::path& path) {
  CheckMesh(mesh, path);
  if (mesh.faces.empty()) {
    ThrowUsage("'" + path.string() + "': STL holds triangles but the mesh has none; write a .ply "
               "for a point cloud");
  }
  if (mesh.faces.size() > 0xffffffffull) throw Error(ExitCode::kOther, "too many faces for STL");
  std::string data(80, ' ');
  const std::string title = "LaserSnap binary STL, millimetres";
  data.replace(0, title.size(), title);
  PutLe<uint32_t>(data, static_cast<uint32_t>(mesh.faces.size()));
  for (const cv::Vec3i& f : mesh.faces) {
    const cv::Vec3f& a = mesh.vertices_mm[f[0]];
    const cv::Vec3f& b = mesh.vertices_mm[f[1]];
    const cv::Vec3f& c = mesh.vertices_mm[f[2]];
    // Right-handed normal of the winding (towards the camera for the CCW faces of SPEC 5).
    cv::Vec3d n = (cv::Vec3d(b) - cv::Vec3d(a)).cross(cv::Vec3d(c) - cv::Vec3d(a));
    const double len = cv::norm(n);
    n = len > 0.0 ? n / len : cv::Vec3d(0, 0, 0);
    for (int k = 0; k < 3; ++k) PutLe<float>(data, static_cast<float>(n[k]));
    for (const cv::Vec3f* v : {&a, &b, &c}) {
      for (int k = 0; k < 3; ++k) PutLe<float>(data, (*v)[k]);
    }
    PutLe<uint16_t>(data, 0);
  }
  AtomicFileSet files;
  WriteBytes(files.Add(path), data);
  files.Commit();
}

Mesh ReadObj(const fs::path& path) {
  const std::string text = ReadWholeFile(path, "OBJ");
  std::vector<cv::Vec3f> positions;
  std::vector<cv::Vec2f> texcoords;
  std::vector<std::vector<std::pair<long long, long long>>> polygons;  // (v, vt), 0-based, vt -1
  std::string mtllib;
  size_t line_no = 0, pos = 0;
  auto bad = [&](const std::string& why) {
    ThrowBadInput(path.string() + ": line " + std::to_string(line_no) + ": " + why);
  };
  while (pos < text.size()) {
    const size_t eol = std::min(text.find('\n', pos), text.size());
    std::string_view line = Trim(std::string_view(text).substr(pos, eol - pos));
    pos = eol + 1;
    ++line_no;
    if (line.empty() || line.front() == '#') continue;
    const auto words = SplitWords(line);
    const std::string_view key = words[0];
    if (key == "v") {
      if (words.size() < 4) bad("'v' needs x y z");
      cv::Vec3f v;
      for (int k = 0; k < 3; ++k) {
        if (!ParseFloat(words[1 + k], v[k]) || !std::isfinite(v[k])) bad("bad vertex coordinate");
      }
      positions.push_back(v);
    } else if (key == "vt") {
      if (words.size() < 2) bad("'vt' needs s [t]");
      cv::Vec2f st(0, 0);
      for (int k = 0; k < 2 && k + 1 < static_cast<int>(words.size()); ++k) {
        if (!ParseFloat(words[1 + k], st[k]) || !std::isfinite(st[k])) bad("bad texture coordinate");
      }
      texcoords.push_back(st);
    } else if (key == "f") {
      if (words.size() < 4) bad("a face needs at least 3 corners");
      std::vector<std::pair<long long, long long>> corners;
      for (size_t w = 1; w < words.size(); ++w) {
        const std::string_view c = words[w];
        const size_t s1 = c.find('/');
        long long vi = 0, ti = 0;
        if (!ParseInt(c.substr(0, s1), vi) || vi == 0) bad("bad face index '" + std::string(c) + "'");
        vi = vi > 0 ? vi - 1 : static_cast<long long>(positions.size()) + vi;
        if (vi < 0 || vi >= static_cast<long long>(positions.size())) bad("face refers to a missing vertex");
        long long tex = -1;
        if (s1 != std::string_view::npos) {
          const size_t s2 = c.find('/', s1 + 1);
          const std::string_view t = c.substr(s1 + 1, s2 == std::string_view::npos ? std::string_view::npos
                                                                                  : s2 - s1 - 1);
          if (!t.empty()) {
            if (!ParseInt(t, ti) || ti == 0) bad("bad texture index '" + std::string(c) + "'");
            tex = ti > 0 ? ti - 1 : static_cast<long long>(texcoords.size()) + ti;
            if (tex < 0 || tex >= static_cast<long long>(texcoords.size())) {
              bad("face refers to a missing texture coordinate");
            }
          }
        }
        corners.emplace_back(vi, tex);
      }
      polygons.push_back(std::move(corners));
    } else if (key == "mtllib") {
      if (words.size() < 2) bad("'mtllib' needs a file name");
      mtllib = std::string(Trim(line.substr(6)));
    }
    // vn, usemtl, o, g, s, l ...: not needed for a LaserSnap mesh.
  }

  // OBJ indexes positions and texture coordinates separately; the Mesh has one index. A vertex
  // keeps its index when all its corners use one vt (always so for our files), else it is split.
  Mesh mesh;
  mesh.vertices_mm = positions;
  const bool any_tex = std::any_of(polygons.begin(), polygons.end(), [](const auto& p) {
    return std::any_of(p.begin(), p.end(), [](const auto& c) { return c.second >= 0; });
  });
  std::vector<long long> vt_of(positions.size(), -1);
  std::map<std::pair<long long, long long>, int> split;
  if (any_tex) mesh.texcoords_st.assign(positions.size(), cv::Vec2f(0, 0));
  auto index_of = [&](const std::pair<long long, long long>& c) -> int {
    if (!any_tex || c.second < 0) return static_cast<int>(c.first);
    if (vt_of[c.first] < 0 || vt_of[c.first] == c.second) {
      vt_of[c.first] = c.second;
      mesh.texcoords_st[c.first] = texcoords[c.second];
      return static_cast<int>(c.first);
    }
    auto it = split.find(c);
    if (it != split.end()) return it->second;
    const int id = static_cast<int>(mesh.vertices_mm.size());
    mesh.vertices_mm.push_back(positions[c.first]);
    mesh.texcoords_st.push_back(texcoords[c.second]);
    split.emplace(c, id);
    return id;
  };
  for (const auto& poly : polygons) {
    const int i0 = index_of(poly[0]);
    for (size_t k = 1; k + 1 < poly.size(); ++k) {  // fan triangulation
      mesh.faces.emplace_back(i0, index_of(poly[k]), index_of(poly[k + 1]));
    }
  }
  // Point-only OBJ files with vt lines (one per vertex) keep them.
  if (!any_tex && !texcoords.empty() && texcoords.size() == positions.size()) mesh.texcoords_st = texcoords;

  if (!mtllib.empty()) {
    const fs::path mtl_path = path.parent_path() / mtllib;
    const std::string texture = TextureFromMtl(mtl_path);
    if (!texture.empty()) {
      const fs::path texture_path = path.parent_path() / texture;
      mesh.texture_bgr = cv::imread(texture_path.string(), cv::IMREAD_COLOR | cv::IMREAD_IGNORE_ORIENTATION);
      if (mesh.texture_bgr.empty()) {
        ThrowBadInput(mtl_path.string() + ": map_Kd texture '" + texture_path.string() +
                      "' is missing or not an image");
      }
    }
  }
  return mesh;
}

Mesh ReadPly(const fs::path& path) {
  const std::string data = ReadWholeFile(path, "PLY");
  auto bad = [&](const std::string& why) { ThrowBadInput(path.string() + ": not a readable PLY: " + why); };
  if (data.compare(0, 4, "ply\n") != 0 && data.compare(0, 5, "ply\r\n") != 0) bad("missing 'ply' magic");
  const size_t end = data.find("end_header");
  if (end == std::string::npos) bad("no end_header");
  const size_t body_start = data.find('\n', end);
  if (body_start == std::string::npos) bad("no data after end_header");
  std::vector<PlyElement> elements;
  bool binary_le = false;
  {
    std::istringstream header(data.substr(0, end));
    std::string line;
    while (std::getline(header, line)) {
      const auto words = SplitWords(line);
      if (words.empty()) continue;
      if (words[0] == "format") {
        if (words.size() < 2 || words[1] != "binary_little_endian") {
          bad("only 'format binary_little_endian 1.0' is supported");
        }
        binary_le = true;
      } else if (words[0] == "element") {
        if (words.size() != 3) bad("bad element line");
        PlyElement e;
        e.name = std::string(words[1]);
        if (!ParseInt(words[2], e.count) || e.count < 0) bad("bad element count");
        elements.push_back(e);
      } else if (words[0] == "property") {
        if (elements.empty()) bad("property before any element");
        PlyProperty p;
        if (words.size() == 5 && words[1] == "list") {
          p.count_type = std::string(words[2]);
          p.type = std::string(words[3]);
          p.name = std::string(words[4]);
          if (PlyTypeSize(p.count_type) == 0 || PlyTypeSize(p.type) == 0) bad("bad list type");
        } else if (words.size() == 3) {
          p.type = std::string(words[1]);
          p.name = std::string(words[2]);
          if (PlyTypeSize(p.type) == 0) bad("bad property type '" + p.type + "'");
        } else {
          bad("bad property line");
        }
        elements.back().properties.push_back(p);
      }
    }
  }
  if (!binary_le) bad("no format line");
  for (const PlyElement& e : elements) {
    if (e.properties.empty() && e.count > 0) bad("element '" + e.name + "' has no properties");
  }

  Mesh mesh;
  const char* p = data.data() + body_start + 1;
  const char* const limit = data.data() + data.size();
  auto need = [&](size_t n) {
    if (static_cast<size_t>(limit - p) < n) bad("file is truncated");
  };
  for (const PlyElement& e : elements) {
    const bool is_vertex = e.name == "vertex", is_face = e.name == "face";
    if (is_vertex) {
      need(static_cast<size_t>(e.count));  // at least one byte each: rejects absurd counts early
      mesh.vertices_mm.resize(static_cast<size_t>(e.count));
    }
    bool has_color = false, has_normal = false, has_st = false;
    for (const PlyProperty& prop : e.properties) {
      if (prop.name == "red") has_color = true;
      if (prop.name == "nx") has_normal = true;
      if (prop.name == "s" || prop.name == "u" || prop.name == "texture_u") has_st = true;
    }
    if (is_vertex && has_color) mesh.colors_rgb.assign(static_cast<size_t>(e.count), cv::Vec3b(0, 0, 0));
    if (is_vertex && has_normal) mesh.normals.assign(static_cast<size_t>(e.count), cv::Vec3f(0, 0, 0));
    if (is_vertex && has_st) mesh.texcoords_st.assign(static_cast<size_t>(e.count), cv::Vec2f(0, 0));
    for (long long i = 0; i < e.count; ++i) {
      for (const PlyProperty& prop : e.properties) {
        if (!prop.count_type.empty()) {
          const int cs = PlyTypeSize(prop.count_type), is = PlyTypeSize(prop.type);
          need(static_cast<size_t>(cs));
          const double count_value = PlyValue(p, prop.count_type);
          p += cs;
          if (!(count_value >= 0 && count_value <= 1e6)) bad("bad list length");  // NaN too
          const size_t count = static_cast<size_t>(count_value);
          need(count * static_cast<size_t>(is));
          if (is_face && (prop.name == "vertex_indices" || prop.name == "vertex_index")) {
            std::vector<int> idx(count);
            for (size_t k = 0; k < count; ++k) {
              const double v = PlyValue(p + k * is, prop.type);
              if (!(v >= 0 && v < static_cast<double>(mesh.vertices_mm.size()))) {
                bad("face refers to a missing vertex");
              }
              idx[k] = static_cast<int>(v);
            }
            for (size_t k = 1; k + 1 < count; ++k) mesh.faces.emplace_back(idx[0], idx[k], idx[k + 1]);
          }
          p += count * is;
          continue;
        }
        const int size = PlyTypeSize(prop.type);
        need(static_cast<size_t>(size));
        const double value = PlyValue(p, prop.type);
        p += size;
        if (!is_vertex) continue;
        // double properties beyond the float range would be undefined behaviour to convert.
        if (std::isfinite(value) && std::abs(value) > std::numeric_limits<float>::max()) {
          bad("property '" + prop.name + "' is out of the float range");
        }
        const double v = value;
        const size_t vi = static_cast<size_t>(i);
        const std::string& n = prop.name;
        if (n == "x") mesh.vertices_mm[vi][0] = static_cast<float>(v);
        else if (n == "y") mesh.vertices_mm[vi][1] = static_cast<float>(v);
        else if (n == "z") mesh.vertices_mm[vi][2] = static_cast<float>(v);
        else if (n == "red") mesh.colors_rgb[vi][0] = cv::saturate_cast<uchar>(v);
        else if (n == "green" && has_color) mesh.colors_rgb[vi][1] = cv::saturate_cast<uchar>(v);
        else if (n == "blue" && has_color) mesh.colors_rgb[vi][2] = cv::saturate_cast<uchar>(v);
        else if (n == "nx") mesh.normals[vi][0] = static_cast<float>(v);
        else if (n == "ny" && has_normal) mesh.normals[vi][1] = static_cast<float>(v);
        else if (n == "nz" && has_normal) mesh.normals[vi][2] = static_cast<float>(v);
        else if ((n == "s" || n == "u" || n == "texture_u") && has_st) mesh.texcoords_st[vi][0] = static_cast<float>(v);
        else if ((n == "t" || n == "v" || n == "texture_v") && has_st) mesh.texcoords_st[vi][1] = static_cast<float>(v);
      }
    }
  }
  return mesh;
}

Mesh ReadStl(const fs::path& path) {
  const std::string data = ReadWholeFile(path, "STL");
  if (data.size() < 84) ThrowBadInput(path.string() + ": not a binary STL (shorter than 84 bytes)");
  const uint32_t n = GetLe<uint32_t>(data.data() + 80);
  if (data.size() != 84 + 50ull * n) {
    ThrowBadInput(path.string() + ": not a binary STL (header says " + std::to_string(n) +
                  " triangles but the size is " + std::to_string(data.size()) + " bytes)");
  }
  Mesh mesh;
  mesh.vertices_mm.reserve(3ull * n);
  mesh.faces.reserve(n);
  const char* p = data.data() + 84;
  for (uint32_t f = 0; f < n; ++f, p += 50) {
    for (int c = 0; c < 3; ++c) {
      const char* q = p + 12 + 12 * c;
      mesh.vertices_mm.emplace_back(GetLe<float>(q), GetLe<float>(q + 4), GetLe<float>(q + 8));
    }
    const int base = static_cast<int>(3 * f);
    mesh.faces.emplace_back(base, base + 1, base + 2);
  }
  return mesh;
}

Mesh ReadMesh(const fs::path& path) {
  const std::string ext = LowerExtension(path);
  if (ext == ".obj") return ReadObj(path);
  if (ext == ".ply") return ReadPly(path);
  if (ext == ".stl") return ReadStl(path);
  ThrowBadInput("'" + path.string() + "': unknown mesh format '" + path.extension().string() +
                "'; expected .obj, .ply or .stl");
}

}  // namespace lasersnap
