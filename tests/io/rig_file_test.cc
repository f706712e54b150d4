// Rig files (SPEC section 3, issue 2): exact round trip, unknown keys kept on rewrite, and every
// kind of invalid file refused with Error(kBadInput) naming the file and the key.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "../test_util.h"
#include "lasersnap/core/error.h"
#include "lasersnap/io/rig_file.h"

namespace lasersnap {
namespace {

// A rig with every field set, with values that are not short in decimal.
Rig FullRig() {
  Rig rig;
  rig.camera.image_width = 1280;
  rig.camera.image_height = 960;
  rig.camera.camera_matrix =
      cv::Matx33d(1060.0 / 3.0, 1e-17, 639.123456789012345, 0, 1061.7777777777777, 479.5 + 1.0 / 7.0, 0, 0, 1);
  rig.camera.distortion = {-0.123456789012345678, 0.5 / 3.0, 1e-5 / 7.0, -2.2e-6, 0.0, 1e-300, -0.1, 0.25};
  rig.image_rotation_cw_deg = 90;
  RasterParams raster;
  raster.baseline_d_mm = 105.0 + 1.0 / 3.0;
  raster.offset_a_mm = -12.345678901234567;
  for (int i = 0; i < 60; ++i) raster.elevation_angles_deg.push_back(24.0 - i * (0.35 + 1e-9) - 1.0 / 3.0);
  rig.raster = raster;
  const cv::Vec3d n0 = cv::normalize(cv::Vec3d(0.3, -1.0 / 3.0, 0.7));
  const cv::Vec3d n1 = cv::normalize(cv::Vec3d(-0.3, 0.1, 0.9));
  rig.laser_planes = {{n0, -123.456789012345678}, {n1, 77.0 / 9.0}};
  TurntableParams t;
  t.axis_point_in_cam_mm = cv::Vec3d(1.0 / 3.0, 51.2345678901234, 400.0 + 1.0 / 9.0);
  t.axis_direction_in_cam = cv::normalize(cv::Vec3d(0.01, -1.0, 0.02));
  t.step_deg = 360.0 / 513.0;
  rig.turntable = t;
  return rig;
}

void ExpectSameRig(const Rig& a, const Rig& b) {
  EXPECT_EQ(a.camera.image_width, b.camera.image_width);
  EXPECT_EQ(a.camera.image_height, b.camera.image_height);
  for (int i = 0; i < 9; ++i) EXPECT_EQ(a.camera.camera_matrix.val[i], b.camera.camera_matrix.val[i]) << i;
  EXPECT_EQ(a.camera.distortion, b.camera.distortion);
  EXPECT_EQ(a.image_rotation_cw_deg, b.image_rotation_cw_deg);
  ASSERT_EQ(a.raster.has_value(), b.raster.has_value());
  if (a.raster) {
    EXPECT_EQ(a.raster->baseline_d_mm, b.raster->baseline_d_mm);
    EXPECT_EQ(a.raster->offset_a_mm, b.raster->offset_a_mm);
    EXPECT_EQ(a.raster->elevation_angles_deg, b.raster->elevation_angles_deg);
  }
  ASSERT_EQ(a.laser_planes.size(), b.laser_planes.size());
  for (size_t i = 0; i < a.laser_planes.size(); ++i) {
    EXPECT_EQ(a.laser_planes[i].normal_in_cam, b.laser_planes[i].normal_in_cam);
    EXPECT_EQ(a.laser_planes[i].c_mm, b.laser_planes[i].c_mm);
  }
  ASSERT_EQ(a.turntable.has_value(), b.turntable.has_value());
  if (a.turntable) {
    EXPECT_EQ(a.turntable->axis_point_in_cam_mm, b.turntable->axis_point_in_cam_mm);
    EXPECT_EQ(a.turntable->axis_direction_in_cam, b.turntable->axis_direction_in_cam);
    EXPECT_EQ(a.turntable->step_deg, b.turntable->step_deg);
  }
}

TEST(RigFile, EveryFieldRoundTripsExactly) {
  const Rig rig = FullRig();
  const std::string yaml = RigToYaml(rig);
  // FileStorage writes %.16e: 17 significant digits, enough for every double.
  const Rig back = ParseRigYaml(yaml, "memory");
  ExpectSameRig(rig, back);
  EXPECT_EQ(back.source_yaml, yaml);
  EXPECT_NE(yaml.find("laser_planes"), std::string::npos);
  EXPECT_NE(yaml.find("image_rotation_cw_deg: 90"), std::string::npos);
}

TEST(RigFile, WriteAndReadFileRoundTrip) {
  test::ScratchDir dir("rig_rt");
  const Rig rig = FullRig();
  WriteRigFile(rig, dir / "rig.yml");
  const Rig back = ReadRigFile(dir / "rig.yml");
  ExpectSameRig(rig, back);
  // Rewriting what was read gives the same text (the writer is a fixed point).
  EXPECT_EQ(RigToYaml(back), test::ReadWholeFile(dir / "rig.yml"));
  // Only rig.yml is in the folder: no temporary left behind.
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) {
    ++files;
    EXPECT_EQ(e.path().filename(), "rig.yml");
  }
  EXPECT_EQ(files, 1);
}

TEST(RigFile, SinglePlaneUsesLaserPlaneKey) {
  Rig rig = FullRig();
  rig.raster.reset();
  rig.laser_planes.resize(1);
  const std::string yaml = RigToYaml(rig);
  EXPECT_NE(yaml.find("laser_plane:"), std::string::npos);
  EXPECT_EQ(yaml.find("laser_planes"), std::string::npos);
  ExpectSameRig(rig, ParseRigYaml(yaml, "memory"));
}

TEST(RigFile, CameraFileIsValid) {
  const std::string yaml =
      "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n"
      "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
      "   data: [ 1060., 0., 319.5, 0., 1060., 239.5, 0., 0., 1. ]\n"
      "distortion_coefficients: !!opencv-matrix\n   rows: 5\n   cols: 1\n   dt: d\n"
      "   data: [ 0.1, -0.2, 0., 0., 0.05 ]\n";
  const Rig rig = ParseRigYaml(yaml, "camera.yml");
  EXPECT_EQ(rig.camera.image_width, 640);
  EXPECT_EQ(rig.camera.fx(), 1060.0);
  EXPECT_EQ(rig.camera.cy(), 239.5);
  EXPECT_EQ(rig.camera.distortion, (std::vector<double>{0.1, -0.2, 0, 0, 0.05}));
  EXPECT_FALSE(rig.raster);
  EXPECT_FALSE(rig.turntable);
  EXPECT_TRUE(rig.laser_planes.empty());
  EXPECT_EQ(rig.image_rotation_cw_deg, 0);
  // Without the %YAML directive (hand-written files) it reads the same.
  const Rig bare = ParseRigYaml(yaml.substr(yaml.find("---\n") + 4), "bare.yml");
  ExpectSameRig(rig, bare);
  // Windows line ends and a UTF-8 byte order mark are fine too.
  std::string crlf = "\xEF\xBB\xBF";
  for (char c : yaml) crlf += c == '\n' ? std::string("\r\n") : std::string(1, c);
  ExpectSameRig(rig, ParseRigYaml(crlf, "crlf.yml"));
}

TEST(RigFile, UnknownKeysSurviveRewrite) {
  const std::string yaml =
      "%YAML:1.0\n---\n"
      "calibration_date: \"2026-12-13\"\n"
      "image_width: 640\nimage_height: 480\n"
      "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
      "   data: [ 1060., 0., 319.5, 0., 1060., 239.5, 0., 0., 1. ]\n"
      "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
      "   data: [ 0., 0., 0., 0., 0. ]\n"
      "raster:\n   baseline_d_mm: 105.\n   offset_a_mm: 0.\n   elevation_angles_deg: [ 20., 10. ]\n"
      "   wall_distance_mm: 612.5\n"
      "rms_reprojection_px: 0.3333333333333333\n"
      "board_squares: 63\n"
      "notes:\n   operator: \"jane doe\"\n   per_view_error_px: [ 0.25, 0.5, 1.25 ]\n"
      "   nested:\n      deeper:\n         value: -7\n         label: \"x: y\"\n"
      "      homography: !!opencv-matrix\n         rows: 2\n         cols: 2\n         dt: f\n"
      "         data: [ 1.5, 2.5, -3., 4.25 ]\n"
      "extrinsics: !!opencv-matrix\n   rows: 2\n   cols: 3\n   dt: d\n"
      "   data: [ 0.1, 0.2, 0.3, 0.4, 0.5, 0.6 ]\n"
      "views:\n   - { name: a, error: 0.1 }\n   - [ 1, 2, 3 ]\n   - 42\n";
  Rig rig = ParseRigYaml(yaml, "rig.yml");
  rig.raster->baseline_d_mm = 110.0;  // a tool changes a known field and rewrites the file
  const std::string rewritten = RigToYaml(rig);
  const Rig again = ParseRigYaml(rewritten, "rewritten");
  EXPECT_EQ(again.raster->baseline_d_mm, 110.0);

  cv::FileStorage fs(rewritten, cv::FileStorage::READ | cv::FileStorage::MEMORY);
  ASSERT_TRUE(fs.isOpened());
  EXPECT_EQ(fs["calibration_date"].string(), "2026-12-13");
  EXPECT_EQ(fs["rms_reprojection_px"].real(), 0.3333333333333333);
  EXPECT_TRUE(fs["board_squares"].isInt());
  EXPECT_EQ(static_cast<int>(fs["board_squares"]), 63);
  EXPECT_EQ(fs["raster"]["wall_distance_mm"].real(), 612.5);
  EXPECT_EQ(fs["notes"]["operator"].string(), "jane doe");
  std::vector<double> errors;
  fs["notes"]["per_view_error_px"] >> errors;
  EXPECT_EQ(errors, (std::vector<double>{0.25, 0.5, 1.25}));
  EXPECT_EQ(static_cast<int>(fs["notes"]["nested"]["deeper"]["value"]), -7);
  EXPECT_EQ(fs["notes"]["nested"]["deeper"]["label"].string(), "x: y");
  cv::Mat h, e;
  fs["notes"]["nested"]["homography"] >> h;
  ASSERT_EQ(h.type(), CV_32F);
  EXPECT_EQ(h.at<float>(1, 1), 4.25f);
  EXPECT_EQ(h.at<float>(1, 0), -3.f);
  fs["extrinsics"] >> e;
  ASSERT_EQ(e.rows, 2);
  ASSERT_EQ(e.cols, 3);
  EXPECT_EQ(e.at<double>(1, 2), 0.6);
  // Matrices are written back as !!opencv-matrix, not as plain maps.
  EXPECT_NE(rewritten.find("extrinsics: !!opencv-matrix"), std::string::npos);
  EXPECT_NE(rewritten.find("homography: !!opencv-matrix"), std::string::npos);
  const cv::FileNode views = fs["views"];
  ASSERT_TRUE(views.isSeq());
  ASSERT_EQ(views.size(), 3u);
  EXPECT_EQ(views[0]["name"].string(), "a");
  EXPECT_EQ(views[0]["error"].real(), 0.1);
  EXPECT_EQ(views[1].size(), 3u);
  EXPECT_EQ(static_cast<int>(views[1][2]), 3);
  EXPECT_EQ(static_cast<int>(views[2]), 42);
  // Keys are not duplicated and rewriting again changes nothing.
  EXPECT_EQ(rewritten.find("calibration_date"), rewritten.rfind("calibration_date"));
  EXPECT_EQ(RigToYaml(again), rewritten);
}

// ---- invalid files ----

const char* kValid =
    "%YAML:1.0\n---\n"
    "image_width: 640\n"
    "image_height: 480\n"
    "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
    "   data: [ 1060., 0., 319.5, 0., 1060., 239.5, 0., 0., 1. ]\n"
    "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
    "   data: [ 0., 0., 0., 0., 0. ]\n"
    "raster:\n   baseline_d_mm: 105.\n   offset_a_mm: 0.\n   elevation_angles_deg: [ 24.0, 23.5, 23.0 ]\n"
    "laser_plane: [ 0., 0.6, 0.8, -100. ]\n"
    "turntable:\n   axis_point_mm: [ 0., 50., 400. ]\n   axis_direction: [ 0., -1., 0. ]\n"
    "   step_deg: 0.7\n";

std::string Replace(const std::string& text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << "test bug: '" << from << "' not in the valid file";
  if (at == std::string::npos) return text;
  std::string out = text;
  out.replace(at, from.size(), to);
  return out;
}

struct BadCase {
  std::string name;
  std::string text;
  std::string expected;  // must appear in the message (the key, or what is wrong)
};

std::vector<BadCase> BadCases() {
  const std::string v = kValid;
  const std::string k3x3 = "rows: 3\n   cols: 3\n   dt: d\n   data: [ 1060., 0., 319.5, 0., 1060., 239.5, 0., 0., 1. ]";
  std::vector<BadCase> c = {
      // missing keys
      {"missing_width", Replace(v, "image_width: 640\n", ""), "'image_width' is missing"},
      {"missing_height", Replace(v, "image_height: 480\n", ""), "'image_height' is missing"},
      {"missing_matrix", Replace(v, "camera_matrix: !!opencv-matrix\n   " + k3x3 + "\n", ""),
       "'camera_matrix' is missing"},
      {"missing_distortion",
       Replace(v, "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\n", ""),
       "'distortion_coefficients' is missing"},
      {"missing_baseline", Replace(v, "   baseline_d_mm: 105.\n", ""), "'raster.baseline_d_mm' is missing"},
      {"missing_angles", Replace(v, "   elevation_angles_deg: [ 24.0, 23.5, 23.0 ]\n", ""),
       "'raster.elevation_angles_deg' is missing"},
      {"missing_step", Replace(v, "   step_deg: 0.7\n", ""), "'turntable.step_deg' is missing"},
      {"missing_matrix_data", Replace(v, "   data: [ 1060., 0., 319.5, 0., 1060., 239.5, 0., 0., 1. ]\n", ""),
       "'camera_matrix.data' is missing"},
      // wrong matrix shapes
      {"matrix_3x4", Replace(v, k3x3, "rows: 3\n   cols: 4\n   dt: d\n   data: [ 1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0. ]"),
       "'camera_matrix' must be 3x3, got 3x4"},
      {"matrix_2x3", Replace(v, k3x3, "rows: 2\n   cols: 3\n   dt: d\n   data: [ 1060., 0., 319.5, 0., 1060., 239.5 ]"),
       "'camera_matrix' must be 3x3, got 2x3"},
      {"matrix_short_data", Replace(v, k3x3, "rows: 3\n   cols: 3\n   dt: d\n   data: [ 1060., 0., 319.5 ]"),
       "'camera_matrix.data' holds 3 numbers but the matrix is 3x3"},
      {"matrix_huge_shape", Replace(v, k3x3, "rows: 300000\n   cols: 300000\n   dt: d\n   data: [ 1. ]"),
       "'camera_matrix' has an invalid shape"},
      {"matrix_multichannel", Replace(v, k3x3, "rows: 3\n   cols: 3\n   dt: \"3d\"\n   data: [ 1060., 0., 319.5, 0., 1060., 239.5, 0., 0., 1. ]"),
       "'camera_matrix.dt'"},
      {"distortion_2x5", Replace(v, "rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]",
                                 "rows: 2\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0., 0., 0., 0., 0., 0. ]"),
       "'distortion_coefficients' must be 1xN or Nx1, got 2x5"},
      {"distortion_3", Replace(v, "rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]",
                               "rows: 1\n   cols: 3\n   dt: d\n   data: [ 0., 0., 0. ]"),
       "'distortion_coefficients' must have 4, 5, 8, 12 or 14 entries"},
      // wrong types
      {"width_string", Replace(v, "image_width: 640", "image_width: wide"), "'image_width' must be an integer"},
      {"width_fraction", Replace(v, "image_width: 640", "image_width: 640.5"), "'image_width' must be an integer"},
      {"width_seq", Replace(v, "image_width: 640", "image_width: [ 640 ]"), "'image_width' must be an integer"},
      {"matrix_string", Replace(v, "camera_matrix: !!opencv-matrix\n   " + k3x3, "camera_matrix: identity"),
       "'camera_matrix' must be an !!opencv-matrix"},
      {"matrix_string_entry", Replace(v, "data: [ 1060., 0., 319.5,", "data: [ 1060., zero, 319.5,"),
       "'camera_matrix.data[1]' must be a number"},
      {"baseline_string", Replace(v, "baseline_d_mm: 105.", "baseline_d_mm: far"),
       "'raster.baseline_d_mm' must be a number"},
      {"angle_string", Replace(v, "[ 24.0, 23.5, 23.0 ]", "[ 24.0, high, 23.0 ]"),
       "'raster.elevation_angles_deg[1]' must be a number"},
      {"angles_scalar", Replace(v, "[ 24.0, 23.5, 23.0 ]", "24.0"), "'raster.elevation_angles_deg' must be a sequence"},
      {"angles_empty", Replace(v, "[ 24.0, 23.5, 23.0 ]", "[]"), "'raster.elevation_angles_deg' is an empty sequence"},
      {"raster_scalar", Replace(v, "raster:\n   baseline_d_mm: 105.\n   offset_a_mm: 0.\n   elevation_angles_deg: [ 24.0, 23.5, 23.0 ]",
                                "raster: 5"),
       "'raster' must be a map"},
      {"plane_three", Replace(v, "[ 0., 0.6, 0.8, -100. ]", "[ 0., 0.6, 0.8 ]"), "'laser_plane' must have 4 numbers"},
      {"planes_scalar", Replace(v, "laser_plane: [ 0., 0.6, 0.8, -100. ]", "laser_planes: 3"), "'laser_planes' must be"},
      {"planes_and_plane", Replace(v, "laser_plane: [ 0., 0.6, 0.8, -100. ]",
                                   "laser_plane: [ 0., 0.6, 0.8, -100. ]\nlaser_planes: [ [ 0., 0.6, 0.8, -100. ] ]"),
       "'laser_planes' and 'laser_plane' are both given"},
      {"axis_two", Replace(v, "axis_direction: [ 0., -1., 0. ]", "axis_direction: [ 0., -1. ]"),
       "'turntable.axis_direction' must have 3 numbers"},
      {"rotation_string", Replace(v, "image_width: 640\n", "image_width: 640\nimage_rotation_cw_deg: left\n"),
       "'image_rotation_cw_deg' must be an integer"},
      // NaN / infinity
      {"matrix_nan", Replace(v, "data: [ 1060., 0., 319.5,", "data: [ .nan, 0., 319.5,"),
       "'camera_matrix.data[0]' is not finite"},
      {"distortion_inf", Replace(v, "data: [ 0., 0., 0., 0., 0. ]", "data: [ 0., .inf, 0., 0., 0. ]"),
       "'distortion_coefficients.data[1]' is not finite"},
      {"baseline_nan", Replace(v, "baseline_d_mm: 105.", "baseline_d_mm: .nan"), "'raster.baseline_d_mm' is not finite"},
      {"angle_inf", Replace(v, "[ 24.0, 23.5, 23.0 ]", "[ 24.0, -.inf, 23.0 ]"),
       "'raster.elevation_angles_deg[1]' is not finite"},
      {"angle_overflow", Replace(v, "[ 24.0, 23.5, 23.0 ]", "[ 24.0, 1e999, 23.0 ]"),
       "'raster.elevation_angles_deg[1]' is not finite"},
      {"plane_nan", Replace(v, "[ 0., 0.6, 0.8, -100. ]", "[ 0., 0.6, 0.8, .nan ]"), "'laser_plane[3]' is not finite"},
      {"step_nan", Replace(v, "step_deg: 0.7", "step_deg: .NaN"), "'turntable.step_deg' is not finite"},
      // geometry (ValidateRig)
      {"angles_unsorted", Replace(v, "[ 24.0, 23.5, 23.0 ]", "[ 24.0, 23.0, 23.5 ]"),
       "'raster.elevation_angles_deg' must be strictly decreasing"},
      {"angles_repeated", Replace(v, "[ 24.0, 23.5, 23.0 ]", "[ 24.0, 23.5, 23.5 ]"),
       "'raster.elevation_angles_deg' must be strictly decreasing"},
      {"angles_ascending", Replace(v, "[ 24.0, 23.5, 23.0 ]", "[ 23.0, 23.5, 24.0 ]"),
       "'raster.elevation_angles_deg' must be strictly decreasing"},
      {"zero_focal", Replace(v, "data: [ 1060., 0., 319.5, 0., 1060.,", "data: [ 0., 0., 319.5, 0., 1060.,"),
       "'camera_matrix' needs positive focal lengths"},
      {"bad_last_row", Replace(v, "239.5, 0., 0., 1. ]", "239.5, 0., 0., 2. ]"), "'camera_matrix' must have last row"},
      {"zero_width", Replace(v, "image_width: 640", "image_width: 0"), "'image_width' must be a positive integer"},
      {"rotation_45", Replace(v, "image_width: 640\n", "image_width: 640\nimage_rotation_cw_deg: 45\n"),
       "'image_rotation_cw_deg' must be 0, 90, 180 or 270"},
      {"plane_not_unit", Replace(v, "[ 0., 0.6, 0.8, -100. ]", "[ 0., 0.6, 0.9, -100. ]"), "'laser_plane'"},
      {"axis_not_unit", Replace(v, "axis_direction: [ 0., -1., 0. ]", "axis_direction: [ 0., -2., 0. ]"),
       "'turntable.axis_direction' must be a finite unit vector"},
      // structure
      {"duplicate_key", Replace(v, "image_height: 480\n", "image_height: 480\nimage_height: 481\n"),
       "'image_height' appears more than once"},
      {"duplicate_subkey", Replace(v, "   step_deg: 0.7\n", "   step_deg: 0.7\n   step_deg: 0.8\n"),
       "'turntable.step_deg' appears more than once"},
      {"top_level_sequence", "%YAML:1.0\n---\n- 1\n- 2\n", "top level must be a map"},
      {"top_level_scalar", "%YAML:1.0\n---\njust some words\n", "not a valid rig file"},
      {"unclosed_bracket", Replace(v, "[ 24.0, 23.5, 23.0 ]", "[ 24.0, 23.5, 23.0"), "YAML syntax error (line "},
      {"deep_brackets", Replace(v, "[ 24.0, 23.5, 23.0 ]", std::string(10000, '[') + std::string(10000, ']')),
       "nested more than"},
      {"bad_indent", Replace(v, "   offset_a_mm: 0.\n", "      offset_a_mm: 0.\n"), "not a valid rig file"},
      // inputs on which OpenCV 4.6's parser throws std::length_error (found by fuzzing)
      {"empty_indented_key", Replace(v, "   offset_a_mm: 0.\n", "   :offset_a_mm: 0.\n"), "line 17: a key is empty"},
      {"empty_flow_key", Replace(v, "laser_plane: [ 0., 0.6, 0.8, -100. ]", "laser_plane: { : 1 }"), "YAML syntax error"},
      // inputs on which OpenCV 4.6's parser loops forever (found by fuzzing)
      {"indented_root", "%YAML:1.0\n---\n s: 1\n-1\n-x\n", "line 3: the top-level keys must start in the first column"},
      {"key_on_marker_line", "%YAML:1.0\n--- s: 1\n-1\n-x\n", "line 2: put the first key on its own line"},
      {"lone_cr_before_indented_root", "\r\r%L:1\n   rows: 1\n-1\n-x\n", "stray carriage return at offset 0"},
      // inputs that overflow the stack of OpenCV 4.6's recursive parser
      {"deep_dashes", "%YAML:1.0\n---\n" + [] { std::string d; for (int i = 0; i < 200000; ++i) d += "- "; return d; }() + "1\n",
       "line 3: more than 64 nested keys or '- ' entries on one line"},
      {"deep_colons", "%YAML:1.0\n---\n" + [] { std::string d; for (int i = 0; i < 100000; ++i) d += "a: "; return d; }() + "1\n",
       "line 3: more than 64 nested keys"},
      {"deep_indent", "%YAML:1.0\n---\n" + [] { std::string d; for (int i = 0; i < 1000; ++i) d += std::string(i, ' ') + "k:\n"; return d; }() + "v: 1\n",
       "indented by more than 256 columns"},
      {"second_document", v + "---\nimage_width: 320\n", "holds one YAML document"},
      // empty / garbage
      {"empty", "", "the file is empty"},
      {"blank", " \n\n\t\n", "the file is empty"},
      {"only_header", "%YAML:1.0\n---\n", "holds no keys"},
      {"png_bytes", std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16), "binary data"},
      {"nul_inside", Replace(v, "image_height: 480", std::string("image_height: 4\0" "80", 17)), "binary data (byte 0x00"},
      {"jpeg_bytes", std::string("\xff\xd8\xff\xe0\x00\x10JFIF\x00\x01", 12), "binary data"},
      {"huge", std::string(2 << 20, 'a'), "limit 1 MiB"},
  };
  return c;
}

TEST(RigFile, EveryKindOfInvalidFileIsRefusedNamingTheKey) {
  ASSERT_NO_THROW(ParseRigYaml(kValid, "valid.yml"));  // the base of every case is valid
  for (const BadCase& bad : BadCases()) {
    SCOPED_TRACE(bad.name);
    try {
      ParseRigYaml(bad.text, "bad/" + bad.name + ".yml");
      ADD_FAILURE() << "accepted";
    } catch (const Error& e) {
      const std::string msg = e.what();
      EXPECT_EQ(e.code(), ExitCode::kBadInput);
      EXPECT_NE(msg.find(bad.expected), std::string::npos) << msg;
      EXPECT_EQ(msg.rfind("bad/" + bad.name + ".yml: ", 0), 0u) << "must start with the file: " << msg;
      EXPECT_EQ(msg.find('\n'), std::string::npos) << "must be one line: " << msg;
      if (std::getenv("LASERSNAP_PRINT_MESSAGES") != nullptr) std::printf("%s\n", msg.c_str());
    } catch (const std::exception& e) {
      ADD_FAILURE() << "threw something other than lasersnap::Error: " << e.what();
    }
  }
}

TEST(RigFile, ReadRigFileNamesThePath) {
  test::ScratchDir dir("rig_bad");
  const auto expect_bad = [](const std::filesystem::path& p, const std::string& part) {
    try {
      ReadRigFile(p);
      ADD_FAILURE() << p << " accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ExitCode::kBadInput);
      EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  expect_bad(dir / "missing.yml", "does not exist");
  expect_bad(dir.path(), "is a folder");
  {
    std::ofstream(dir / "empty.yml");
  }
  expect_bad(dir / "empty.yml", "the file is empty");
  {
    std::ofstream out(dir / "unsorted.yml");
    out << Replace(kValid, "[ 24.0, 23.5, 23.0 ]", "[ 24.0, 25.0, 23.0 ]");
  }
  expect_bad(dir / "unsorted.yml", "'raster.elevation_angles_deg'");
}

TEST(RigFile, WriteRefusesInvalidRigAndLeavesNothing) {
  test::ScratchDir dir("rig_write_bad");
  Rig rig = FullRig();
  rig.raster->elevation_angles_deg[3] = 100.0;
  EXPECT_THROW(WriteRigFile(rig, dir / "rig.yml"), Error);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
  // An existing file is kept when writing fails (the target is replaced only by rename).
  WriteRigFile(FullRig(), dir / "rig.yml");
  const std::string before = test::ReadWholeFile(dir / "rig.yml");
  EXPECT_THROW(WriteRigFile(rig, dir / "rig.yml"), Error);
  EXPECT_EQ(test::ReadWholeFile(dir / "rig.yml"), before);
  EXPECT_THROW(WriteRigFile(FullRig(), dir / "no_such_folder" / "rig.yml"), Error);
  EXPECT_FALSE(std::filesystem::exists(dir / "no_such_folder"));
}

}  // namespace
}  // namespace lasersnap
