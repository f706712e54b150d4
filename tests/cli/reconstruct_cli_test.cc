// `lasersnap reconstruct` as users run it: exit codes, one-line errors, no partial outputs
// (SPEC section 4), the three mesh formats and the JSON report.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "../test_util.h"
#include "lasersnap/core/rig.h"
#include "lasersnap/io/mesh_io.h"
#include "lasersnap/io/rig_file.h"
#include "lasersnap/sim/raster_render.h"
#include "lasersnap/sim/scene.h"

namespace lasersnap {
namespace {

namespace fs = std::filesystem;
using test::RunLasersnap;
using test::ScratchDir;

class ReconstructCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new ScratchDir("reconstruct_cli");
    sim::ImagingOptions imaging = sim::RealisticImaging();
    imaging.supersample = 2;
    const sim::RasterShot shot = sim::RenderRasterShot(*sim::MakeScene("sphere"), MakePrototypeRig(), imaging);
    sim::WriteRasterShot(shot, dir_->path(), ".png", false);
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string P(const std::string& name) { return test::ShellQuote(dir_->path() / name); }
  static std::string Inputs() {
    return "--laser " + P("laser.png") + " --texture " + P("texture.png") + " --rig " + P("rig.yml");
  }
  // Renders scene under `imaging` (the prototype rig) into the folder `name` and returns the
  // folder and reconstruct's input options for that pair.
  static std::pair<fs::path, std::string> PairIn(const std::string& name, const std::string& scene,
                                                 const sim::ImagingOptions& imaging) {
    const fs::path folder = dir_->path() / name;
    fs::create_directories(folder);
    sim::WriteRasterShot(sim::RenderRasterShot(*sim::MakeScene(scene), MakePrototypeRig(), imaging), folder, ".png",
                         false);
    return {folder, "--laser " + test::ShellQuote(folder / "laser.png") + " --texture " +
                        test::ShellQuote(folder / "texture.png") + " --rig " + test::ShellQuote(folder / "rig.yml")};
  }
  static ScratchDir* dir_;
};
ScratchDir* ReconstructCli::dir_ = nullptr;

TEST_F(ReconstructCli, WritesEachFormatAndTheReport) {
  for (const std::string ext : {".obj", ".ply", ".stl"}) {
    const fs::path out = dir_->path() / ("mesh" + ext);
    const auto r = RunLasersnap("reconstruct " + Inputs() + " --output '" + out.string() +
                                "' --json-report " + P("report" + ext + ".json"));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.out.find("triangles"), std::string::npos) << r.out;
    const Mesh mesh = ReadMesh(out);
    EXPECT_GT(mesh.NumFaces(), 5000u) << ext;
    const std::string json = test::ReadWholeFile(dir_->path() / ("report" + ext + ".json"));
    EXPECT_NE(json.find("\"timings_ms\""), std::string::npos);
    // A realistic photo keeps its lines: labelling's consensus (step 9) does not run.
    EXPECT_NE(json.find("\"lost_line_share\": 0.0"), std::string::npos) << json;
    EXPECT_NE(json.find("\"segments_dropped_by_consensus\": 0,"), std::string::npos) << json;
  }
  EXPECT_TRUE(fs::exists(dir_->path() / "mesh.mtl"));
  // Progress went to stderr as plain lines (not a terminal here), results to stdout.
  const auto r = RunLasersnap("reconstruct " + Inputs() + " --output " + P("again.ply"));
  EXPECT_NE(r.err.find("lasersnap:"), std::string::npos);
  EXPECT_EQ(r.err.find("\r"), std::string::npos);
}

TEST_F(ReconstructCli, SaysWhenAPhotoLosesLinesAndWhatItDropped) {
  // A dim laser (harsh imaging): labelling's consensus drops the segments whose ids are
  // uncertain (step 9); the user is told why the mesh has holes, and the report counts them.
  sim::ImagingOptions imaging = sim::ImagingPreset("harsh");
  imaging.supersample = 3;
  const auto [dim, in] = PairIn("dim", "head", imaging);
  const auto r = RunLasersnap("reconstruct " + in + " --output " + test::ShellQuote(dim / "mesh.ply") +
                              " --json-report " + test::ShellQuote(dim / "report.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("the photo loses lines"), std::string::npos) << r.out;
  const std::string json = test::ReadWholeFile(dim / "report.json");
  EXPECT_EQ(json.find("\"segments_dropped_by_consensus\": 0,"), std::string::npos) << json;
  // The realistic photo says nothing of the kind.
  const auto plain = RunLasersnap("reconstruct " + Inputs() + " --output " + P("plain.ply"));
  EXPECT_EQ(plain.out.find("loses lines"), std::string::npos) << plain.out;
}

TEST_F(ReconstructCli, SaysWhenTheLaserIsOverexposed) {
  // A laser four times too bright: a fifth to a half of the realistic photo's line peaks are
  // clipped. The mesh is still written; the user is told, and the report says how many.
  sim::ImagingOptions imaging = sim::RealisticImaging();
  imaging.supersample = 2;
  imaging.laser_peak = 900;
  const auto [bright, in] = PairIn("bright", "sphere", imaging);
  const auto r = RunLasersnap("reconstruct " + in + " --output " + test::ShellQuote(bright / "mesh.ply") +
                              " --json-report " + test::ShellQuote(bright / "report.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(bright / "mesh.ply"));
  EXPECT_NE(r.out.find("the laser is overexposed"), std::string::npos) << r.out;
  const std::string json = test::ReadWholeFile(bright / "report.json");
  EXPECT_NE(json.find("\"overexposed\": true"), std::string::npos) << json;
  const size_t at = json.find("\"clipped_peak_share\": ");
  ASSERT_NE(at, std::string::npos) << json;
  EXPECT_GT(std::stod(json.substr(at + 22)), 0.2) << json;
  // The realistic photo clips nothing and says nothing of the kind.
  const auto plain = RunLasersnap("reconstruct " + Inputs() + " --output " + P("plain_exposure.ply") +
                                  " --json-report " + P("plain_exposure.json"));
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  EXPECT_EQ(plain.out.find("overexposed"), std::string::npos) << plain.out;
  const std::string plain_json = test::ReadWholeFile(dir_->path() / "plain_exposure.json");
  EXPECT_NE(plain_json.find("\"clipped_peak_share\": 0.000,"), std::string::npos) << plain_json;
  EXPECT_NE(plain_json.find("\"overexposed\": false"), std::string::npos) << plain_json;
}

TEST_F(ReconstructCli, NoFillHolesGivesFewerVertices) {
  ASSERT_EQ(RunLasersnap("reconstruct " + Inputs() + " --output " + P("filled.ply")).exit_code, 0);
  ASSERT_EQ(RunLasersnap("reconstruct " + Inputs() + " --no-fill-holes --output " + P("open.ply")).exit_code, 0);
  EXPECT_LT(ReadPly(dir_->path() / "open.ply").NumVertices(), ReadPly(dir_->path() / "filled.ply").NumVertices());
}

TEST_F(ReconstructCli, NoLineTrackingTracksNothing) {
  auto tracked = [&](const std::string& flags, const std::string& name) {
    EXPECT_EQ(RunLasersnap("reconstruct " + Inputs() + flags + " --json-report " + P(name + ".json") + " --output " +
                           P(name + ".ply")).exit_code, 0);
    const std::string json = test::ReadWholeFile(dir_->path() / (name + ".json"));
    const size_t at = json.find("\"peaks_tracked\": ");
    EXPECT_NE(at, std::string::npos) << json;
    return at == std::string::npos ? -1L : std::stol(json.substr(at + 17));
  };
  EXPECT_GT(tracked("", "tracked"), 0L);
  EXPECT_EQ(tracked(" --no-line-tracking", "untracked"), 0L);
  EXPECT_LT(ReadPly(dir_->path() / "untracked.ply").NumVertices(), ReadPly(dir_->path() / "tracked.ply").NumVertices());
}

TEST_F(ReconstructCli, MovesAShiftedTexturePhotoBackAndSaysSo) {
  // The texture photo as a camera that moved 4 px right and 3 px down between the shots saw it.
  const cv::Mat texture = cv::imread((dir_->path() / "texture.png").string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(texture.empty());
  cv::Mat shifted;
  cv::copyMakeBorder(texture, shifted, 3, 0, 4, 0, cv::BORDER_REPLICATE);
  ASSERT_TRUE(cv::imwrite((dir_->path() / "shifted_texture.png").string(), shifted(cv::Rect(0, 0, texture.cols, texture.rows))));
  const std::string in = "--laser " + P("laser.png") + " --texture " + P("shifted_texture.png") + " --rig " + P("rig.yml");
  const auto r = RunLasersnap("reconstruct " + in + " --output " + P("shaken.ply") + " --json-report " + P("shaken.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("the texture photo was moved by (-"), std::string::npos) << r.out;
  const std::string json = test::ReadWholeFile(dir_->path() / "shaken.json");
  EXPECT_NE(json.find("\"texture_aligned\": true"), std::string::npos) << json;
  const size_t at = json.find("\"texture_shift_px\": [");
  ASSERT_NE(at, std::string::npos) << json;
  EXPECT_NEAR(std::stod(json.substr(at + 21)), 4.0, 0.15) << json;
  // --no-align-texture takes it as it is; the unshifted pair is not moved.
  const auto raw = RunLasersnap("reconstruct " + in + " --no-align-texture --output " + P("raw.ply") +
                                " --json-report " + P("raw.json"));
  ASSERT_EQ(raw.exit_code, 0) << raw.err;
  EXPECT_EQ(raw.out.find("texture photo was moved"), std::string::npos) << raw.out;
  EXPECT_NE(test::ReadWholeFile(dir_->path() / "raw.json").find("\"texture_aligned\": false"), std::string::npos);
  const auto still = RunLasersnap("reconstruct " + Inputs() + " --output " + P("still.ply"));
  EXPECT_EQ(still.out.find("texture photo was moved"), std::string::npos) << still.out;
}

TEST_F(ReconstructCli, SaysWhenAShiftIsTooUncertainToApply) {
  // The pot before a lit wall as grey as it under the ambient light, the camera moved (1.4, -0.6)
  // px between the shots: the estimate's halves disagree by more than half the shift.
  sim::ImagingOptions imaging = sim::RealisticImaging();
  imaging.supersample = 2;
  const auto pot = sim::MakeScene("pot", 0.3);
  const fs::path folder = dir_->path() / "uncertain";
  sim::WriteRasterShot(sim::RenderRasterShot(*pot, MakePrototypeRig(), imaging), folder, ".png", false);
  Rig moved = MakePrototypeRig();
  moved.camera.camera_matrix(0, 2) += 1.4;
  moved.camera.camera_matrix(1, 2) -= 0.6;
  imaging.seed += 1000;
  ASSERT_TRUE(cv::imwrite((folder / "texture.png").string(), sim::RenderRasterShot(*pot, moved, imaging).texture_bgr));
  const std::string in = "--laser " + test::ShellQuote(folder / "laser.png") + " --texture " +
                         test::ShellQuote(folder / "texture.png") + " --rig " + test::ShellQuote(folder / "rig.yml");
  const auto r = RunLasersnap("reconstruct " + in + " --output " + test::ShellQuote(folder / "mesh.ply"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("the texture photo seems shifted by"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("texture photo was moved"), std::string::npos) << r.out;
}

TEST_F(ReconstructCli, UsageErrorsExitTwo) {
  EXPECT_EQ(RunLasersnap("reconstruct --laser x.png").exit_code, 2);
  EXPECT_EQ(RunLasersnap("reconstruct " + Inputs() + " --output " + P("m.xyz")).exit_code, 2);
  EXPECT_EQ(RunLasersnap("reconstruct " + Inputs() + " --output " + P("m.obj") + " --threshold abc").exit_code, 2);
  EXPECT_EQ(RunLasersnap("reconstruct " + Inputs() + " --output " + P("m.obj") + " --bogus").exit_code, 2);
  EXPECT_EQ(RunLasersnap("frobnicate").exit_code, 2);
  for (const char* width : {"100", "-1", "20000", "wide"}) {
    const auto r = RunLasersnap("reconstruct " + Inputs() + " --output " + P("m.obj") + " --working-width " + width);
    EXPECT_EQ(r.exit_code, 2) << width;
    EXPECT_NE(r.err.find("--working-width"), std::string::npos) << r.err;
  }
  const auto help = RunLasersnap("reconstruct --help");
  EXPECT_EQ(help.exit_code, 0);
  for (const char* opt : {"--laser", "--texture", "--rig", "--output", "--no-fill-holes", "--no-line-tracking", "--threshold",
                          "--json-report", "--working-width"}) {
    EXPECT_NE(help.out.find(opt), std::string::npos) << opt;
  }
  EXPECT_FALSE(fs::exists(dir_->path() / "m.obj"));
}

TEST_F(ReconstructCli, BadInputExitsThreeAndWritesNothing) {
  // An existing output must survive a failed run untouched.
  const fs::path keep = dir_->path() / "keep.ply";
  { std::ofstream(keep) << "precious"; }
  std::ofstream(dir_->path() / "corrupt.png") << "not a png at all";
  cv::Mat small(100, 100, CV_8UC3, cv::Scalar(0, 0, 200));
  cv::imwrite((dir_->path() / "small.png").string(), small);
  std::ofstream(dir_->path() / "bad_rig.yml") << "%YAML:1.0\n---\nimage_width: 640\n";
  const std::string out = " --output '" + keep.string() + "'";
  const std::string cases[] = {
      "--laser " + P("missing.png") + " --texture " + P("texture.png") + " --rig " + P("rig.yml"),
      "--laser " + P("corrupt.png") + " --texture " + P("texture.png") + " --rig " + P("rig.yml"),
      "--laser " + P("small.png") + " --texture " + P("texture.png") + " --rig " + P("rig.yml"),
      "--laser " + P("laser.png") + " --texture " + P("texture.png") + " --rig " + P("bad_rig.yml"),
      "--laser " + P("laser.png") + " --texture " + P("texture.png") + " --rig " + P("missing.yml"),
  };
  for (const std::string& c : cases) {
    const auto r = RunLasersnap("reconstruct " + c + out);
    EXPECT_EQ(r.exit_code, 3) << c << "\n" << r.err;
    EXPECT_EQ(r.err.rfind("lasersnap: error: ", 0), 0u) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_EQ(test::ReadWholeFile(keep), "precious");
  }
}

// Photos of another size than the rig's: refused (exit 3, nothing written) unless the user
// asks for them to be resized (--allow-rescale); the pair at twice the size, shrunk back,
// reconstructs about as the original does.
TEST_F(ReconstructCli, PhotosOfAnotherSizeNeedAllowRescale) {
  for (const std::string name : {"laser", "texture"}) {
    cv::Mat big;
    cv::resize(cv::imread((dir_->path() / (name + ".png")).string()), big, cv::Size(1280, 960), 0, 0, cv::INTER_CUBIC);
    cv::imwrite((dir_->path() / (name + "_1280.png")).string(), big);
  }
  const std::string big_inputs =
      "--laser " + P("laser_1280.png") + " --texture " + P("texture_1280.png") + " --rig " + P("rig.yml");
  const auto refused = RunLasersnap("reconstruct " + big_inputs + " --output " + P("big.ply"));
  EXPECT_EQ(refused.exit_code, 3) << refused.err;
  EXPECT_NE(refused.err.find("1280x960"), std::string::npos) << refused.err;
  EXPECT_NE(refused.err.find("--allow-rescale"), std::string::npos) << refused.err;
  EXPECT_FALSE(fs::exists(dir_->path() / "big.ply"));

  ASSERT_EQ(RunLasersnap("reconstruct " + big_inputs + " --allow-rescale --output " + P("big.ply")).exit_code, 0);
  ASSERT_EQ(RunLasersnap("reconstruct " + Inputs() + " --output " + P("own.ply")).exit_code, 0);
  const double big = static_cast<double>(ReadPly(dir_->path() / "big.ply").NumVertices());
  const double own = static_cast<double>(ReadPly(dir_->path() / "own.ply").NumVertices());
  EXPECT_NEAR(big / own, 1.0, 0.1) << big << " vs " << own;
}

TEST_F(ReconstructCli, NoLinesOrNoTopLineExitsFour) {
  cv::Mat dark(480, 640, CV_8UC3, cv::Scalar(10, 10, 10));
  cv::imwrite((dir_->path() / "dark.png").string(), dark);
  const auto r = RunLasersnap("reconstruct --laser " + P("dark.png") + " --texture " + P("texture.png") +
                              " --rig " + P("rig.yml") + " --output " + P("none.obj"));
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_NE(r.err.find("no laser lines"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_->path() / "none.obj"));
  EXPECT_FALSE(fs::exists(dir_->path() / "none.mtl"));
  // The upper part dark: the top-most visible line is not line 1.
  cv::Mat cut = cv::imread((dir_->path() / "laser.png").string());
  cut(cv::Rect(0, 0, 640, 300)).setTo(cv::Scalar(10, 10, 10));
  cv::imwrite((dir_->path() / "cut.png").string(), cut);
  const auto t = RunLasersnap("reconstruct --laser " + P("cut.png") + " --texture " + P("texture.png") +
                              " --rig " + P("rig.yml") + " --output " + P("cut.obj"));
  EXPECT_EQ(t.exit_code, 4) << t.err;
  EXPECT_NE(t.err.find("top-most"), std::string::npos) << t.err;
  EXPECT_FALSE(fs::exists(dir_->path() / "cut.obj"));
}

}  // namespace
}  // namespace lasersnap
