// Mesh export (SPEC section 5, issue 2): round trips with our readers, the exact OBJ texture
// coordinates, file naming, and "all files or none; an existing file is never truncated".
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "../test_util.h"
#include "lasersnap/core/error.h"
#include "lasersnap/io/atomic_file.h"
#include "lasersnap/io/mesh_io.h"
#include "mesh_test_util.h"

namespace lasersnap {
namespace {
namespace fs = std::filesystem;

std::set<std::string> FilesIn(const fs::path& dir) {
  std::set<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.insert(e.path().filename().string());
  return names;
}

void ExpectSameVertices(const Mesh& a, const Mesh& b) {
  ASSERT_EQ(a.NumVertices(), b.NumVertices());
  for (size_t i = 0; i < a.NumVertices(); ++i) ASSERT_EQ(a.vertices_mm[i], b.vertices_mm[i]) << i;
}

void ExpectSameFaces(const Mesh& a, const Mesh& b) {
  ASSERT_EQ(a.NumFaces(), b.NumFaces());
  for (size_t f = 0; f < a.NumFaces(); ++f) ASSERT_EQ(a.faces[f], b.faces[f]) << f;
}

TEST(MeshIo, ObjRoundTripWithTexture) {
  test::ScratchDir dir("obj_rt");
  const Mesh mesh = test::MakeTexturedGridMesh();
  WriteObj(mesh, dir / "scan.obj");
  EXPECT_EQ(FilesIn(dir.path()), (std::set<std::string>{"scan.obj", "scan.mtl", "scan_texture.png"}));
  const Mesh back = ReadObj(dir / "scan.obj");
  ExpectSameVertices(mesh, back);
  ExpectSameFaces(mesh, back);
  ASSERT_EQ(back.texcoords_st.size(), mesh.texcoords_st.size());
  for (size_t i = 0; i < mesh.texcoords_st.size(); ++i) EXPECT_EQ(back.texcoords_st[i], mesh.texcoords_st[i]) << i;
  ASSERT_FALSE(back.texture_bgr.empty());
  EXPECT_EQ(cv::norm(back.texture_bgr, mesh.texture_bgr, cv::NORM_INF), 0.0);  // PNG is lossless
  const std::string mtl = test::ReadWholeFile(dir / "scan.mtl");
  EXPECT_NE(mtl.find("map_Kd scan_texture.png\n"), std::string::npos);
  const std::string obj = test::ReadWholeFile(dir / "scan.obj");
  EXPECT_NE(obj.find("mtllib scan.mtl\n"), std::string::npos);
  EXPECT_NE(obj.find("usemtl "), std::string::npos);
}

// SPEC section 5: vt are s = (u + 0.5) / W, t = 1 - (v + 0.5) / H and faces are f v/vt.
TEST(MeshIo, ObjTextureCoordinatesFollowSpec) {
  test::ScratchDir dir("obj_vt");
  const int w = 80, h = 60;
  // Vertices placed so that they project to known pixels of a pinhole camera (no distortion).
  const double f = 100.0, cx = 39.5, cy = 29.5, z = 500.0;
  const std::vector<cv::Point2d> pixels = {{0, 0}, {79, 59}, {39.5, 29.5}, {10.25, 20.75}, {79, 0}, {0, 59}};
  Mesh mesh;
  for (const cv::Point2d& p : pixels) {
    mesh.vertices_mm.emplace_back(static_cast<float>((p.x - cx) / f * z), static_cast<float>((p.y - cy) / f * z),
                                  static_cast<float>(z));
    // What the mesh builder computes from the projection of the vertex.
    const double u = f * mesh.vertices_mm.back()[0] / z + cx, v = f * mesh.vertices_mm.back()[1] / z + cy;
    mesh.texcoords_st.push_back(test::SpecTexcoord({u, v}, w, h));
  }
  mesh.faces = {{0, 5, 4}, {4, 5, 1}, {2, 3, 0}};
  mesh.texture_bgr = cv::Mat(h, w, CV_8UC3, cv::Scalar(0, 0, 0));
  // Mark the pixel of each vertex: sampling the texture at (s, t) must land on it.
  for (size_t i = 0; i < pixels.size(); ++i) {
    mesh.texture_bgr.at<cv::Vec3b>(static_cast<int>(std::lround(pixels[i].y)), static_cast<int>(std::lround(pixels[i].x))) =
        cv::Vec3b(static_cast<uchar>(40 * (i + 1)), 255, 0);
  }
  WriteObj(mesh, dir / "known.obj");

  std::istringstream obj(test::ReadWholeFile(dir / "known.obj"));
  std::vector<cv::Vec2d> vt;
  std::vector<std::string> faces;
  std::string line;
  while (std::getline(obj, line)) {
    if (line.rfind("vt ", 0) == 0) {
      std::istringstream in(line.substr(3));
      double s = 0, t = 0;
      in >> s >> t;
      vt.emplace_back(s, t);
    } else if (line.rfind("f ", 0) == 0) {
      faces.push_back(line);
    }
  }
  ASSERT_EQ(vt.size(), pixels.size());
  const cv::Mat texture = cv::imread((dir / "known_texture.png").string());
  ASSERT_FALSE(texture.empty());
  for (size_t i = 0; i < pixels.size(); ++i) {
    const double s = (pixels[i].x + 0.5) / w, t = 1.0 - (pixels[i].y + 0.5) / h;
    EXPECT_NEAR(vt[i][0], s, 2e-7) << i;  // float precision of the Mesh
    EXPECT_NEAR(vt[i][1], t, 2e-7) << i;
    // Inverse mapping hits the marked pixel of the written texture.
    const int u = static_cast<int>(std::lround(vt[i][0] * w - 0.5));
    const int v = static_cast<int>(std::lround((1.0 - vt[i][1]) * h - 0.5));
    EXPECT_EQ(texture.at<cv::Vec3b>(v, u), cv::Vec3b(static_cast<uchar>(40 * (i + 1)), 255, 0)) << i;
  }
  // The top-left pixel centre has t close to 1 (OBJ's t grows upwards).
  EXPECT_NEAR(vt[0][1], 1.0 - 0.5 / h, 1e-7);
  ASSERT_EQ(faces.size(), 3u);
  EXPECT_EQ(faces[0], "f 1/1 6/6 5/5");  // 1-based, same index for v and vt, winding kept
  EXPECT_EQ(faces[1], "f 5/5 6/6 2/2");
  EXPECT_EQ(faces[2], "f 3/3 4/4 1/1");
}

TEST(MeshIo, ObjNameWithSpaces) {
  test::ScratchDir dir("obj_spaces");
  const Mesh mesh = test::MakeTexturedGridMesh(4, 3);
  WriteMesh(mesh, dir / "my scan.obj");
  EXPECT_EQ(FilesIn(dir.path()), (std::set<std::string>{"my scan.obj", "my scan.mtl", "my scan_texture.png"}));
  const Mesh back = ReadMesh(dir / "my scan.obj");
  ExpectSameVertices(mesh, back);
  EXPECT_EQ(cv::norm(back.texture_bgr, mesh.texture_bgr, cv::NORM_INF), 0.0);
}

TEST(MeshIo, ObjWithoutTextureHasNoVtNorMaterial) {
  test::ScratchDir dir("obj_plain");
  Mesh mesh = test::MakeTexturedGridMesh(4, 3);
  mesh.texture_bgr.release();
  WriteMesh(mesh, dir / "plain.OBJ");  // extension is case-insensitive
  EXPECT_EQ(FilesIn(dir.path()), std::set<std::string>{"plain.OBJ"});
  const std::string obj = test::ReadWholeFile(dir / "plain.OBJ");
  EXPECT_EQ(obj.find("\nvt "), std::string::npos);
  EXPECT_EQ(obj.find("mtllib"), std::string::npos);
  EXPECT_NE(obj.find("\nf 1 5 2\n"), std::string::npos);
  const Mesh back = ReadMesh(dir / "plain.OBJ");
  ExpectSameVertices(mesh, back);
  ExpectSameFaces(mesh, back);
  EXPECT_TRUE(back.texture_bgr.empty());
  EXPECT_FALSE(back.HasTexcoords());
}

TEST(MeshIo, ObjReaderSplitsVerticesWithSeveralTexcoords) {
  test::ScratchDir dir("obj_split");
  std::ofstream(dir / "cube.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvt 0.5 0.5\n"
                                     "f 1/1 2/2 3/3\nf 2/4 4/2 3/3\nf -3/-3 -2/-2 -1/-1\n";
  const Mesh m = ReadObj(dir / "cube.obj");
  ASSERT_EQ(m.NumFaces(), 3u);
  // Vertex 2 is used with vt 2 and vt 4, vertex 4 with vt 2 and (as -1/-1) vt 4: two splits.
  ASSERT_EQ(m.NumVertices(), 6u);
  EXPECT_EQ(m.faces[0], cv::Vec3i(0, 1, 2));
  EXPECT_EQ(m.faces[1], cv::Vec3i(4, 3, 2));
  EXPECT_EQ(m.vertices_mm[4], cv::Vec3f(1, 0, 0));
  EXPECT_EQ(m.texcoords_st[4], cv::Vec2f(0.5f, 0.5f));
  EXPECT_EQ(m.faces[2], cv::Vec3i(1, 2, 5));
  EXPECT_EQ(m.vertices_mm[5], cv::Vec3f(1, 1, 0));
  EXPECT_EQ(m.texcoords_st[5], cv::Vec2f(0.5f, 0.5f));
  EXPECT_EQ(m.texcoords_st[3], cv::Vec2f(1.0f, 0.0f));
}

TEST(MeshIo, PlyRoundTripEveryAttribute) {
  test::ScratchDir dir("ply_rt");
  const Mesh mesh = test::MakeTexturedGridMesh();
  WritePly(mesh, dir / "scan.ply");
  EXPECT_EQ(FilesIn(dir.path()), std::set<std::string>{"scan.ply"});
  const std::string bytes = test::ReadWholeFile(dir / "scan.ply");
  const std::string header = bytes.substr(0, bytes.find("end_header\n") + 11);
  EXPECT_NE(header.find("format binary_little_endian 1.0\n"), std::string::npos);
  EXPECT_NE(header.find("property float x\nproperty float y\nproperty float z\n"
                        "property uchar red\nproperty uchar green\nproperty uchar blue\n"
                        "property float nx\nproperty float ny\nproperty float nz\n"
                        "property float s\nproperty float t\n"),
            std::string::npos)
      << header;
  EXPECT_NE(header.find("property list uchar int vertex_indices\n"), std::string::npos);
  // Size: header + V * (12 + 3 + 12 + 8) + F * (1 + 12).
  EXPECT_EQ(bytes.size(), header.size() + mesh.NumVertices() * 35 + mesh.NumFaces() * 13);
  const Mesh back = ReadPly(dir / "scan.ply");
  ExpectSameVertices(mesh, back);
  ExpectSameFaces(mesh, back);
  EXPECT_EQ(back.colors_rgb, mesh.colors_rgb);
  EXPECT_EQ(back.normals, mesh.normals);
  EXPECT_EQ(back.texcoords_st, mesh.texcoords_st);
}

TEST(MeshIo, PlyPointsOnlyAndColoursFromTexture) {
  test::ScratchDir dir("ply_points");
  Mesh mesh = test::MakeTexturedGridMesh();
  mesh.colors_rgb.clear();  // colours must then come from the texture at (s, t)
  MeshWriteOptions options;
  options.points_only = true;
  WriteMesh(mesh, dir / "points.ply", options);
  const std::string bytes = test::ReadWholeFile(dir / "points.ply");
  EXPECT_NE(bytes.find("element face 0\n"), std::string::npos);
  const Mesh back = ReadPly(dir / "points.ply");
  ExpectSameVertices(mesh, back);
  EXPECT_EQ(back.NumFaces(), 0u);
  ASSERT_EQ(back.colors_rgb.size(), mesh.NumVertices());
  for (size_t i = 0; i < mesh.NumVertices(); ++i) {
    const int u = static_cast<int>(std::lround(mesh.texcoords_st[i][0] * 80 - 0.5));
    const int v = static_cast<int>(std::lround((1.0f - mesh.texcoords_st[i][1]) * 60 - 0.5));
    const cv::Vec3b bgr = mesh.texture_bgr.at<cv::Vec3b>(std::clamp(v, 0, 59), std::clamp(u, 0, 79));
    EXPECT_EQ(back.colors_rgb[i], cv::Vec3b(bgr[2], bgr[1], bgr[0])) << i;
  }
}

TEST(MeshIo, StlRoundTripAndNormalsFaceTheCamera) {
  test::ScratchDir dir("stl_rt");
  const Mesh mesh = test::MakeTexturedGridMesh();
  WriteStl(mesh, dir / "print.stl");
  const std::string bytes = test::ReadWholeFile(dir / "print.stl");
  ASSERT_EQ(bytes.size(), 84 + 50 * mesh.NumFaces());
  uint32_t count = 0;
  std::memcpy(&count, bytes.data() + 80, 4);
  EXPECT_EQ(count, mesh.NumFaces());
  const Mesh back = ReadStl(dir / "print.stl");
  ASSERT_EQ(back.NumFaces(), mesh.NumFaces());
  ASSERT_EQ(back.NumVertices(), 3 * mesh.NumFaces());  // STL does not share vertices
  for (size_t f = 0; f < mesh.NumFaces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(back.vertices_mm[back.faces[f][k]], mesh.vertices_mm[mesh.faces[f][k]]) << f << " " << k;
    }
    float n[3];
    std::memcpy(n, bytes.data() + 84 + 50 * f, 12);
    EXPECT_NEAR(std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]), 1.0, 1e-5);
    EXPECT_LT(n[2], -0.5f) << "face " << f << " normal must point to the camera (-z)";
  }
}

TEST(MeshIo, StlOfPointsIsAUsageError) {
  test::ScratchDir dir("stl_points");
  Mesh mesh = test::MakeTexturedGridMesh(3, 3);
  mesh.faces.clear();
  try {
    WriteMesh(mesh, dir / "p.stl");
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kUsage);
  }
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

TEST(MeshIo, UnknownExtensionIsAUsageError) {
  test::ScratchDir dir("ext");
  EXPECT_FALSE(IsMeshExtension("a.xyz"));
  EXPECT_TRUE(IsMeshExtension("A.PLY"));
  try {
    WriteMesh(test::MakeTexturedGridMesh(3, 3), dir / "scan.xyz");
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kUsage);
    EXPECT_NE(std::string(e.what()).find(".xyz"), std::string::npos);
  }
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

// ---- no partial outputs ----

TEST(MeshIo, MissingFolderThrowsAndLeavesNothing) {
  test::ScratchDir dir("missing");
  for (const char* name : {"scan.obj", "scan.ply", "scan.stl"}) {
    try {
      WriteMesh(test::MakeTexturedGridMesh(3, 3), dir / "no_such_folder" / name);
      ADD_FAILURE() << name;
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ExitCode::kBadInput);
      EXPECT_NE(std::string(e.what()).find("no_such_folder"), std::string::npos) << e.what();
    }
  }
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

// A folder nobody can write into. Tests run as root, for whom chmod does not stop writes, so as
// root a file system that refuses new files is used (/proc).
TEST(MeshIo, ReadOnlyFolderThrowsAndLeavesNothing) {
  test::ScratchDir dir("readonly");
  fs::path target_dir = dir / "ro";
  fs::create_directories(target_dir);
  if (::geteuid() == 0) {
    target_dir = "/proc";
  } else {
    fs::permissions(target_dir, fs::perms::owner_read | fs::perms::owner_exec);
  }
  for (const char* name : {"lasersnap_scan.obj", "lasersnap_scan.ply", "lasersnap_scan.stl"}) {
    EXPECT_THROW(WriteMesh(test::MakeTexturedGridMesh(3, 3), target_dir / name), Error) << name;
    EXPECT_FALSE(fs::exists(target_dir / name));
  }
  EXPECT_FALSE(fs::exists(target_dir / "lasersnap_scan.mtl"));
  EXPECT_FALSE(fs::exists(target_dir / "lasersnap_scan_texture.png"));
  if (target_dir != "/proc") {
    EXPECT_TRUE(fs::is_empty(target_dir));
    fs::permissions(target_dir, fs::perms::owner_all);
  }
}

// The texture cannot be encoded (unknown image extension): nothing of the set is written and
// an existing export keeps its content.
TEST(MeshIo, FailedTextureKeepsExistingFilesIntact) {
  test::ScratchDir dir("keep");
  const Mesh mesh = test::MakeTexturedGridMesh();
  WriteObj(mesh, dir / "scan.obj");
  const std::string obj = test::ReadWholeFile(dir / "scan.obj");
  const std::string mtl = test::ReadWholeFile(dir / "scan.mtl");
  const std::string png = test::ReadWholeFile(dir / "scan_texture.png");
  Mesh changed = mesh;
  changed.vertices_mm[0][0] += 1.0f;
  MeshWriteOptions bad;
  bad.texture_extension = ".not_an_image_format";
  EXPECT_THROW(WriteObj(changed, dir / "scan.obj", bad), Error);
  EXPECT_EQ(test::ReadWholeFile(dir / "scan.obj"), obj);
  EXPECT_EQ(test::ReadWholeFile(dir / "scan.mtl"), mtl);
  EXPECT_EQ(test::ReadWholeFile(dir / "scan_texture.png"), png);
  EXPECT_EQ(FilesIn(dir.path()), (std::set<std::string>{"scan.obj", "scan.mtl", "scan_texture.png"}));
  // Into an empty folder: nothing at all.
  test::ScratchDir empty("keep_empty");
  EXPECT_THROW(WriteObj(changed, empty / "scan.obj", bad), Error);
  EXPECT_TRUE(fs::is_empty(empty.path()));
}

// One member of the set cannot be placed (a folder has the texture's name): the OBJ and MTL
// must not appear, and the existing OBJ is untouched.
TEST(MeshIo, BlockedMemberOfTheSetLeavesNothing) {
  test::ScratchDir dir("blocked");
  std::ofstream(dir / "scan.obj") << "old content\n";
  fs::create_directory(dir / "scan_texture.png");
  EXPECT_THROW(WriteObj(test::MakeTexturedGridMesh(), dir / "scan.obj"), Error);
  EXPECT_EQ(test::ReadWholeFile(dir / "scan.obj"), "old content\n");
  EXPECT_EQ(FilesIn(dir.path()), (std::set<std::string>{"scan.obj", "scan_texture.png"}));
  EXPECT_TRUE(fs::is_directory(dir / "scan_texture.png"));
  // The target itself is a folder.
  fs::create_directory(dir / "cloud.ply");
  EXPECT_THROW(WritePly(test::MakeTexturedGridMesh(), dir / "cloud.ply"), Error);
  EXPECT_TRUE(fs::is_directory(dir / "cloud.ply"));
  EXPECT_TRUE(fs::is_empty(dir / "cloud.ply"));
  EXPECT_EQ(FilesIn(dir.path()), (std::set<std::string>{"scan.obj", "scan_texture.png", "cloud.ply"}));
}

// ---- readers refuse broken files ----

TEST(MeshIo, ReadersRefuseBrokenFiles) {
  test::ScratchDir dir("broken");
  WritePly(test::MakeTexturedGridMesh(), dir / "good.ply");
  WriteStl(test::MakeTexturedGridMesh(), dir / "good.stl");
  const std::string ply = test::ReadWholeFile(dir / "good.ply");
  const std::string stl = test::ReadWholeFile(dir / "good.stl");
  std::ofstream(dir / "trunc.ply", std::ios::binary) << ply.substr(0, ply.size() - 7);
  std::ofstream(dir / "trunc.stl", std::ios::binary) << stl.substr(0, stl.size() - 7);
  std::ofstream(dir / "ascii.ply") << "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n";
  std::ofstream(dir / "bad_index.obj") << "v 0 0 0\nv 1 0 0\nf 1 2 3\n";
  std::ofstream(dir / "bad_number.obj") << "v 0 zero 0\n";
  std::ofstream(dir / "missing_tex.obj") << "mtllib m.mtl\nv 0 0 0\n";
  std::ofstream(dir / "m.mtl") << "newmtl a\nmap_Kd nowhere.png\n";
  for (const char* name : {"trunc.ply", "trunc.stl", "ascii.ply", "bad_index.obj", "bad_number.obj",
                           "missing_tex.obj", "does_not_exist.ply"}) {
    try {
      ReadMesh(dir / name);
      ADD_FAILURE() << name << " accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ExitCode::kBadInput) << name;
      EXPECT_NE(std::string(e.what()).find(dir.path().string()), std::string::npos) << e.what();
    }
  }
}

// ---- atomic file primitives ----

TEST(AtomicFile, FailingWriteCallbackKeepsOldContentAndLeavesNoTemporary) {
  test::ScratchDir dir("atomic");
  const fs::path target = dir / "out.txt";
  WriteFileAtomically(target, [](const fs::path& tmp) { std::ofstream(tmp) << "first"; });
  EXPECT_EQ(test::ReadWholeFile(target), "first");
  try {
    WriteFileAtomically(target, [](const fs::path& tmp) {
      std::ofstream(tmp) << "half of the new cont";  // a writer that dies half-way
      throw std::runtime_error("disk on fire");
    });
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kOther);
    EXPECT_NE(std::string(e.what()).find("out.txt"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("disk on fire"), std::string::npos);
  }
  EXPECT_EQ(test::ReadWholeFile(target), "first");
  // A writer that writes nothing is an error too.
  EXPECT_THROW(WriteFileAtomically(target, [](const fs::path&) {}), Error);
  EXPECT_EQ(FilesIn(dir.path()), std::set<std::string>{"out.txt"});
  // The temporary is beside the target and keeps its extension (cv::imwrite needs it).
  WriteFileAtomically(dir / "img.png", [&](const fs::path& tmp) {
    EXPECT_EQ(tmp.parent_path(), dir.path());
    EXPECT_EQ(tmp.extension(), ".png");
    std::ofstream(tmp) << "x";
  });
}

TEST(AtomicFile, SetIsAllOrNothing) {
  test::ScratchDir dir("set");
  {
    AtomicFileSet set;
    std::ofstream(set.Add(dir / "a.txt")) << "a";
    std::ofstream(set.Add(dir / "b.txt")) << "b";
    // No Commit: the destructor removes the temporaries.
  }
  EXPECT_TRUE(fs::is_empty(dir.path()));
  {
    AtomicFileSet set;
    std::ofstream(set.Add(dir / "a.txt")) << "a";
    set.Add(dir / "b.txt");  // never written
    EXPECT_THROW(set.Commit(), Error);
  }
  EXPECT_TRUE(fs::is_empty(dir.path()));
  {
    AtomicFileSet set;
    std::ofstream(set.Add(dir / "a.txt")) << "a";
    std::ofstream(set.Add(dir / "b.txt")) << "b";
    EXPECT_THROW(set.Add(dir / "a.txt"), Error);  // same file twice
    set.Commit();
  }
  EXPECT_EQ(FilesIn(dir.path()), (std::set<std::string>{"a.txt", "b.txt"}));
  EXPECT_EQ(test::ReadWholeFile(dir / "b.txt"), "b");
}

TEST(AtomicFile, CheckOutputPathWritableNamesTheOption) {
  test::ScratchDir dir("check");
  EXPECT_NO_THROW(CheckOutputPathWritable(dir / "x.obj", "--output"));
  try {
    CheckOutputPathWritable(dir / "nope" / "x.obj", "--output");
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_EQ(std::string(e.what()).rfind("--output: ", 0), 0u) << e.what();
  }
  EXPECT_THROW(CheckOutputPathWritable(dir.path(), "--output"), Error);  // a folder, not a file
}

}  // namespace
}  // namespace lasersnap
