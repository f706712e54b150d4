// The texture photo moved onto the laser photo when the camera shifted between the two shots
// (TextureAlignmentOptions), against shots of the virtual rig whose camera turned a little
// between them: the texture photo is rendered with the principal point moved by the shift, so
// every point projects that much further, with its own noise.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/core/reconstruction.h"
#include "lasersnap/sim/evaluate.h"
#include "lasersnap/sim/raster_render.h"
#include "lasersnap/sim/scene.h"

namespace lasersnap {
namespace {

struct ShakenPair {
  sim::RasterShot shot;  // the laser photo and its ground truth, and the unshaken texture photo
  cv::Mat texture_bgr;   // the texture photo taken after the camera moved by shift_px
};

ShakenPair RenderShakenPair(const sim::Scene& scene, const std::string& preset, unsigned seed, cv::Point2d shift_px,
                            int supersample = 2) {
  sim::ImagingOptions imaging = sim::ImagingPreset(preset);
  imaging.supersample = supersample;
  imaging.seed = seed;
  const Rig rig = MakePrototypeRig();
  ShakenPair pair{sim::RenderRasterShot(scene, rig, imaging), {}};
  Rig moved = rig;
  moved.camera.camera_matrix(0, 2) += shift_px.x;
  moved.camera.camera_matrix(1, 2) += shift_px.y;
  imaging.seed += 1000;  // a second exposure: its own sensor noise
  pair.texture_bgr = sim::RenderRasterShot(scene, moved, imaging).texture_bgr;
  return pair;
}

TEST(TextureAlignment, RecoversTheShiftOfACameraThatTurnedBetweenTheShots) {
  const auto head = sim::MakeScene("head");
  for (const cv::Point2d truth : {cv::Point2d(3, -2), cv::Point2d(1.4, -0.6), cv::Point2d(-12, -8)}) {
    for (const char* preset : {"realistic", "harsh"}) {
      const ShakenPair pair = RenderShakenPair(*head, preset, 1, truth);
      const TextureAlignment a = EstimateTextureShift(pair.shot.laser_bgr, pair.texture_bgr, 2, {});
      std::printf("%-9s shift (%.2f, %.2f): estimated (%.3f, %.3f), halves within %.3f px\n", preset, truth.x, truth.y,
                  a.shift_px.x, a.shift_px.y, a.disagreement_px);
      EXPECT_TRUE(a.measured);
      EXPECT_TRUE(a.applied);
      // Measured: at most 0.15 px off over the sweep of the issue note (640 px, 3 presets).
      EXPECT_LT(std::hypot(a.shift_px.x - truth.x, a.shift_px.y - truth.y), 0.15) << preset;
    }
  }
}

// Mean grey-level difference of two photos over the object's pixels.
double ObjectMismatch(const cv::Mat& a, const cv::Mat& b, const cv::Mat& object_mask) {
  cv::Mat difference, grey;
  cv::absdiff(a, b, difference);
  cv::cvtColor(difference, grey, cv::COLOR_BGR2GRAY);
  return cv::mean(grey, object_mask)[0];
}

// The camera also turned about its lens's axis between the shots: the texture photo is the
// shaken one turned about its centre (cv::getRotationMatrix2D's counter-clockwise degrees,
// which take x towards -y: a turn of -deg in TextureAlignment's terms).
TEST(TextureAlignment, FindsATurnAboutTheLensAxisWhereTheHalvesNeedIt) {
  const auto head = sim::MakeScene("head");
  const ShakenPair still = RenderShakenPair(*head, "realistic", 1, {0, 0});
  const ShakenPair shaken = RenderShakenPair(*head, "realistic", 1, {3, 2});
  for (const double deg : {0.3, 1.0}) {
    const cv::Mat turn = cv::getRotationMatrix2D(cv::Point2f(319.5f, 239.5f), deg, 1.0);
    cv::Mat turned;
    cv::warpAffine(shaken.texture_bgr, turned, turn, shaken.texture_bgr.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    TextureAlignmentOptions shift_only;
    shift_only.turn = false;
    const TextureAlignment with = EstimateTextureShift(shaken.shot.laser_bgr, turned, 2, {});
    const TextureAlignment without = EstimateTextureShift(shaken.shot.laser_bgr, turned, 2, shift_only);
    const double off_with = ObjectMismatch(AlignedTexture(turned, with), still.texture_bgr, still.shot.object_mask);
    const double off_without = ObjectMismatch(AlignedTexture(turned, without), still.texture_bgr, still.shot.object_mask);
    std::printf("turned %.1f deg: found %.3f deg, shift (%.2f, %.2f), halves within %.2f px (shift alone: %.2f px); "
                "texture off by %.2f grey levels (shift alone: %.2f)\n",
                deg, with.turn_deg, with.shift_px.x, with.shift_px.y, with.disagreement_px, without.disagreement_px,
                off_with, off_without);
    EXPECT_TRUE(with.applied && without.applied) << deg;
    EXPECT_LT(std::hypot(with.shift_px.x - 3, with.shift_px.y - 2), 0.15) << deg;
    if (deg < 0.5) {
      // A small turn leaves the halves within reach of the shift alone: no turn is fitted.
      EXPECT_EQ(with.turn_deg, 0.0);
    } else {
      // Measured: -1.015 degrees; the texture 1.32 grey levels off against 2.78 by the shift alone.
      EXPECT_NEAR(with.turn_deg, -deg, 0.05);
      EXPECT_LT(off_with, 0.6 * off_without);
      EXPECT_LT(with.disagreement_px, 0.6 * without.disagreement_px);
    }
  }
}

TEST(TextureAlignment, LeavesPhotosTakenWithoutAShiftAlone) {
  for (const char* name : {"sphere", "head", "pot", "tilted-plane"}) {
    const auto scene = sim::MakeScene(name);
    const ShakenPair pair = RenderShakenPair(*scene, "realistic", 2, {0, 0});
    const TextureAlignment a = EstimateTextureShift(pair.shot.laser_bgr, pair.texture_bgr, 2, {});
    EXPECT_TRUE(a.measured) << name;
    EXPECT_FALSE(a.applied) << name;
    EXPECT_LT(std::hypot(a.shift_px.x, a.shift_px.y), 0.2) << name;
    const cv::Mat same = AlignedTexture(pair.texture_bgr, a);
    EXPECT_EQ(same.data, pair.texture_bgr.data) << "an alignment not applied must not copy the photo";
  }
}

TEST(TextureAlignment, APlainWallHasNothingToAlignOn) {
  const auto wall = sim::MakeScene("plane");
  const ShakenPair pair = RenderShakenPair(*wall, "realistic", 1, {2.5, -1.5});
  const TextureAlignment a = EstimateTextureShift(pair.shot.laser_bgr, pair.texture_bgr, 2, {});
  EXPECT_FALSE(a.measured);
  EXPECT_FALSE(a.applied);
  EXPECT_EQ(a.shift_px, cv::Point2d(0, 0));
}

// A lit wall as grey under the ambient light as the pot: the laser photo shows the pot's
// outline hardly at all, the estimate leans on the painted band, and its halves disagree. A
// shift small against that disagreement is left alone rather than applied wrong.
TEST(TextureAlignment, AnUncertainSmallShiftIsNotApplied) {
  const auto pot = sim::MakeScene("pot", 0.3);
  const ShakenPair pair = RenderShakenPair(*pot, "realistic", 1, {1.4, -0.6});
  const TextureAlignment a = EstimateTextureShift(pair.shot.laser_bgr, pair.texture_bgr, 2, {});
  std::printf("pot before a lit wall: estimated (%.3f, %.3f), halves within %.3f px\n", a.shift_px.x, a.shift_px.y,
              a.disagreement_px);
  EXPECT_GT(a.disagreement_px, 0.5);
  EXPECT_FALSE(a.applied);
}

TEST(TextureAlignment, TheAlignedPhotoShowsAtEachPixelWhatTheLaserPhotoShows) {
  cv::Mat photo(240, 320, CV_8UC3);
  cv::randu(photo, 0, 255);
  cv::GaussianBlur(photo, photo, cv::Size(0, 0), 2.0);
  // The texture photo shows at (u + 3, v - 2) what the laser photo shows at (u, v).
  cv::Mat texture(photo.size(), photo.type(), cv::Scalar::all(0));
  photo(cv::Rect(0, 2, 317, 238)).copyTo(texture(cv::Rect(3, 0, 317, 238)));
  TextureAlignment a;
  a.shift_px = {3, -2};
  a.measured = a.applied = true;
  const cv::Mat aligned = AlignedTexture(texture, a);
  const cv::Rect inner(10, 10, 300, 220);
  EXPECT_EQ(cv::norm(aligned(inner), photo(inner), cv::NORM_INF), 0.0);
}

TEST(TextureAlignment, TheAlignedPhotoIsTurnedBackAboutItsCentre) {
  cv::Mat photo(240, 320, CV_8UC3);
  cv::randu(photo, 0, 255);
  cv::GaussianBlur(photo, photo, cv::Size(0, 0), 3.0);
  // The texture photo shows the laser photo's pixel x at R(turn) (x - c) + c + shift.
  const double turn_deg = 1.5;
  const cv::Point2d shift(2.0, -1.0);
  const double t = turn_deg * M_PI / 180, cx = 159.5, cy = 119.5;
  const cv::Mat forward = (cv::Mat_<double>(2, 3) << std::cos(t), -std::sin(t),
                           cx - std::cos(t) * cx + std::sin(t) * cy + shift.x, std::sin(t), std::cos(t),
                           cy - std::sin(t) * cx - std::cos(t) * cy + shift.y);
  cv::Mat inverse, texture;
  cv::invertAffineTransform(forward, inverse);
  // texture(R (x - c) + c + shift) = photo(x): texture(y) = photo(inverse y).
  cv::warpAffine(photo, texture, inverse, photo.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_REPLICATE);
  TextureAlignment a;
  a.shift_px = shift;
  a.turn_deg = turn_deg;
  a.measured = a.applied = true;
  const cv::Mat aligned = AlignedTexture(texture, a);
  const cv::Rect inner(20, 20, 280, 200);
  cv::Mat difference;
  cv::absdiff(aligned(inner), photo(inner), difference);
  EXPECT_LT(cv::mean(difference)[0], 1.0);  // two bilinear resamplings of a smooth image
}

TEST(TextureAlignment, OptionsAreChecked) {
  TextureAlignmentOptions o;
  EXPECT_NO_THROW(o.Check());
  o.max_shift_fraction = 0.0;
  EXPECT_THROW(o.Check(), Error);
  o = {};
  o.min_response = 1.5;
  EXPECT_THROW(o.Check(), Error);
  o = {};
  o.min_shift_px = -1.0;
  EXPECT_THROW(o.Check(), Error);
  o = {};
  o.enabled = false;
  cv::Mat photo(64, 64, CV_8UC3, cv::Scalar::all(100));
  EXPECT_FALSE(EstimateTextureShift(photo, photo, 2, o).measured);
  // Photos of different sizes or types are not compared.
  EXPECT_FALSE(EstimateTextureShift(photo, cv::Mat(32, 64, CV_8UC3), 2, {}).measured);
}

// Real photos: a FabScanPi's frames of a bust in a dark room (../shared/data/fabscanpi, levels
// of 1-6 grey in the channels the laser leaves), real sensor noise and JPEG. Frames 000 and 001
// show the same turntable position, 010 and 011 positions 3.6 degrees apart (the bust turned:
// no shift of the whole photo fits it).
cv::Mat FabscanFrame(int index) {
  char name[64];
  std::snprintf(name, sizeof name, "20210213-230202_%03d.jpg", index);
  const std::filesystem::path path = std::filesystem::path(LASERSNAP_SHARED_DATA_DIR) / "fabscanpi" / "1_1" / name;
  cv::Mat frame = cv::imread(path.string(), cv::IMREAD_COLOR), upright;
  if (!frame.empty()) cv::rotate(frame, upright, cv::ROTATE_90_CLOCKWISE);
  return upright;
}

TEST(TextureAlignment, RealPhotosOfOneSceneAreLeftAloneAndAMovedOneIsFound) {
  const cv::Mat a = FabscanFrame(0), same = FabscanFrame(1), turned0 = FabscanFrame(10), turned1 = FabscanFrame(11);
  if (a.empty() || same.empty() || turned0.empty() || turned1.empty()) GTEST_SKIP() << "../shared/data/fabscanpi missing";
  // Measured: 0.24 px, halves within 0.52 px.
  const TextureAlignment still = EstimateTextureShift(a, same, 2, {});
  EXPECT_FALSE(still.applied);
  EXPECT_LT(std::hypot(still.shift_px.x, still.shift_px.y), 0.5);
  // Measured: the halves disagree by 10.5 px.
  const TextureAlignment turned = EstimateTextureShift(turned0, turned1, 2, {});
  EXPECT_FALSE(turned.applied);
  // The frame moved by whole pixels (7, -5): measured within 0.06 px.
  cv::Mat moved;
  const cv::Mat by = (cv::Mat_<double>(2, 3) << 1, 0, 7, 0, 1, -5);
  cv::warpAffine(a, moved, by, a.size(), cv::INTER_NEAREST, cv::BORDER_REPLICATE);
  const TextureAlignment found = EstimateTextureShift(a, moved, 2, {});
  EXPECT_TRUE(found.applied);
  EXPECT_LT(std::hypot(found.shift_px.x - 7, found.shift_px.y + 5), 0.15);
}

// Any pair of photos of one size gives an answer, and a finite one: small, odd-sized, flat,
// noisy, or one black and one white.
TEST(TextureAlignment, AnyPairOfPhotosGivesAFiniteAnswer) {
  cv::RNG rng(7);
  for (int trial = 0; trial < 60; ++trial) {
    const cv::Size size(rng.uniform(32, 400), rng.uniform(32, 300));
    cv::Mat laser(size, CV_8UC3), texture(size, CV_8UC3);
    switch (trial % 4) {
      case 0: rng.fill(laser, cv::RNG::UNIFORM, 0, 256), rng.fill(texture, cv::RNG::UNIFORM, 0, 256); break;
      case 1: laser.setTo(cv::Scalar::all(0)), texture.setTo(cv::Scalar::all(255)); break;
      case 2: laser.setTo(cv::Scalar::all(rng.uniform(0, 256))), rng.fill(texture, cv::RNG::NORMAL, 128, 40); break;
      default:
        rng.fill(laser, cv::RNG::UNIFORM, 0, 256);
        cv::GaussianBlur(laser, laser, cv::Size(0, 0), 3.0);
        cv::flip(laser, texture, 1);
    }
    const TextureAlignment a = EstimateTextureShift(laser, texture, trial % 3, {});
    EXPECT_TRUE(std::isfinite(a.shift_px.x) && std::isfinite(a.shift_px.y) && std::isfinite(a.disagreement_px))
        << size << " trial " << trial;
    EXPECT_TRUE(a.measured || !a.applied);
    EXPECT_LE(std::hypot(a.shift_px.x, a.shift_px.y), 0.05 * size.width + 1e-9);
    const cv::Mat moved = AlignedTexture(texture, a);
    EXPECT_EQ(moved.size(), texture.size());
  }
}

// Mean difference (grey levels) between the mesh's texture at its vertices' texture coordinates
// and the unshaken texture photo at the vertices' true projections.
double TextureMismatch(const Mesh& mesh, const cv::Mat& unshaken_bgr) {
  double sum = 0;
  size_t n = 0;
  for (size_t i = 0; i < mesh.NumVertices(); ++i) {
    const cv::Vec2f st = mesh.texcoords_st[i];
    const int u = static_cast<int>(std::lround(st[0] * mesh.texture_bgr.cols - 0.5));
    const int v = static_cast<int>(std::lround((1.0 - st[1]) * mesh.texture_bgr.rows - 0.5));
    if (u < 0 || v < 0 || u >= unshaken_bgr.cols || v >= unshaken_bgr.rows) continue;
    const cv::Vec3b a = mesh.texture_bgr.at<cv::Vec3b>(v, u), b = unshaken_bgr.at<cv::Vec3b>(v, u);
    sum += (std::abs(a[0] - b[0]) + std::abs(a[1] - b[1]) + std::abs(a[2] - b[2])) / 3.0;
    ++n;
  }
  return n ? sum / n : 0.0;
}

// The whole pipeline on a hand-held pair: the camera moved (-5, 4) px between the shots.
TEST(TextureAlignment, AShakenPairReconstructsLikeAStillOne) {
  const auto head = sim::MakeScene("head");
  const ShakenPair still = RenderShakenPair(*head, "realistic", 1, {0, 0}, 3);
  const ShakenPair shaken = RenderShakenPair(*head, "realistic", 1, {-5, 4}, 3);
  ReconstructionOptions options;
  ReconstructionOptions unaligned;
  unaligned.alignment.enabled = false;
  struct Run { double over, coverage, mismatch; };
  const auto run = [&](const ShakenPair& pair, const ReconstructionOptions& o, const char* what) {
    const ReconstructionResult r = Reconstruct(pair.shot.laser_bgr, pair.texture_bgr, pair.shot.rig, o);
    const Run m{sim::EvaluatePointsAgainstScene(r.mesh.vertices_mm, *head, 4.0).fraction_over_threshold,
                sim::MeshCoverage(r.mesh, pair.shot, pair.shot.rig), TextureMismatch(r.mesh, still.texture_bgr)};
    std::printf("%-18s >4mm %.3f %%  coverage %.2f %%  texture off by %.2f levels  (shift %.2f, %.2f applied %d)\n",
                what, 100 * m.over, 100 * m.coverage, m.mismatch, r.texture_alignment.shift_px.x,
                r.texture_alignment.shift_px.y, r.texture_alignment.applied);
    return m;
  };
  const Run base = run(still, options, "still");
  const Run aligned = run(shaken, options, "shaken, aligned");
  const Run raw = run(shaken, unaligned, "shaken, as it is");
  // Measured: still 0.099 % > 4 mm, coverage 91.4 %; aligned 0.114 %, 91.4 %, its texture 1.4 grey
  // levels off (the second exposure's noise); as it is 0.227 %, 87.1 %, 6.4 levels off.
  EXPECT_LT(aligned.over, 0.002);
  EXPECT_GT(aligned.coverage, base.coverage - 0.01);
  EXPECT_LT(aligned.coverage, raw.coverage + 0.1);  // sanity: the same scene
  EXPECT_GT(base.coverage - raw.coverage, 0.02) << "the shake no longer matters: the test lost its point";
  EXPECT_LT(aligned.mismatch, 0.5 * raw.mismatch);
}

}  // namespace
}  // namespace lasersnap
