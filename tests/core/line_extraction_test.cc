// Paper 4.1 on images with known line positions: sub-pixel centres, threshold, rejections.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "lasersnap/core/error.h"
#include "lasersnap/core/reconstruction.h"
#include "vertical_minimum.h"

namespace lasersnap {
namespace {

// Horizontal-ish Gaussian lines v = v0 + slope * u, sigma 1.1 px, integrated over each pixel.
cv::Mat DrawLines(const std::vector<double>& v0, double slope, double peak, double ambient,
                  double noise, int channel = 2, unsigned seed = 3) {
  cv::Mat img(240, 320, CV_8UC3);
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, noise);
  for (int v = 0; v < img.rows; ++v) {
    for (int u = 0; u < img.cols; ++u) {
      double value = 0;
      for (double c : v0) {
        const double centre = c + slope * u;
        // Pixel integral of a Gaussian profile (4 sub-rows).
        for (int k = 0; k < 4; ++k) {
          const double y = v - 0.375 + 0.25 * k;
          value += 0.25 * peak * std::exp(-0.5 * std::pow((y - centre) / 1.1, 2));
        }
      }
      cv::Vec3b px;
      for (int ch = 0; ch < 3; ++ch) {
        const double x = ambient + (ch == channel ? value : 0.0) + n(rng);
        px[ch] = cv::saturate_cast<uchar>(x);
      }
      img.at<cv::Vec3b>(v, u) = px;
    }
  }
  return img;
}

TEST(LineExtraction, SubPixelCentresOnCleanLines) {
  const std::vector<double> rows = {20.3, 30.05, 41.77, 60.5, 80.0, 99.91};
  const cv::Mat img = DrawLines(rows, 0.013, 200, 10, 0.0);
  LineExtractionOptions opt;
  const LinePeaks peaks = ExtractLinePeaks(img, opt);
  ASSERT_EQ(peaks.columns.size(), 320u);
  double sum2 = 0;
  int count = 0;
  for (int u = 5; u < 315; ++u) {
    ASSERT_EQ(peaks.columns[u].size(), rows.size()) << "column " << u;
    for (size_t i = 0; i < rows.size(); ++i) {
      const double truth = rows[i] + 0.013 * u;
      const double err = peaks.columns[u][i].v - truth;
      EXPECT_LT(std::abs(err), 0.05) << "u " << u << " line " << i;
      sum2 += err * err;
      ++count;
    }
  }
  EXPECT_LT(std::sqrt(sum2 / count), 0.03);
}

TEST(LineExtraction, AProminenceIsTheLinesLevelAboveTheAmbientLight) {
  // Labelling tells a JPEG ghost from a line by how far each stands out, which ambient light
  // must not change: the same lines over 10 and 50 grey levels of it.
  const std::vector<double> rows = {40.0, 62.0, 90.0};
  const LinePeaks dark = ExtractLinePeaks(DrawLines(rows, 0.0, 120, 10, 0.0), LineExtractionOptions{});
  const LinePeaks lit = ExtractLinePeaks(DrawLines(rows, 0.0, 120, 50, 0.0), LineExtractionOptions{});
  for (int u = 5; u < 315; u += 10) {
    ASSERT_EQ(dark.columns[u].size(), rows.size());
    ASSERT_EQ(lit.columns[u].size(), rows.size());
    for (size_t i = 0; i < rows.size(); ++i) {
      const LinePeak &a = dark.columns[u][i], &b = lit.columns[u][i];
      EXPECT_NEAR(b.intensity - a.intensity, 40.0, 0.6);
      EXPECT_NEAR(b.prominence, a.prominence, 0.6);
      // Above the lowest level within 4 rows, where the line's tails still add a grey level.
      EXPECT_NEAR(a.prominence, a.intensity - 11.0, 0.6);
    }
  }
}

// A nearer surface's contour running along a line: the rendered clean head's column 320,
// rows 369-380, where the lower lip hides the upper half of line 51 (its plane meets the chin
// at row 372.8, right at the contour) and the lip's underside is a dark rim in the texture
// photo. The cut line's profile leans into the rim and its centre comes out 0.7 px low (1.4 mm
// of depth); the whole lines on either side stay symmetric.
TEST(LineExtraction, ALineCutByAnOcclusionEdgeIsLopsidedAndNotTriangulated) {
  const int laser[] = {94, 105, 25, 21, 124, 61, 17, 37, 139, 156, 48, 16};
  const int tex[] = {63, 55, 49, 49, 86, 104, 104, 103, 103, 102, 102, 101};
  const int tex_above[] = {84, 78, 71};  // rows 366-368, the lip
  // The head photo's bright level (95th percentile of the texture) is 156.
  cv::Mat img(160, 320, CV_8UC3, cv::Scalar(10, 10, 10)), texture(160, 320, CV_8UC3, cv::Scalar(156, 156, 156));
  for (int k = 0; k < 12; ++k) {
    img.row(70 + k).setTo(cv::Scalar(10, 10, laser[k]));
    texture.row(70 + k).setTo(cv::Scalar(tex[k], tex[k], tex[k]));
  }
  for (int k = 0; k < 3; ++k) texture.row(67 + k).setTo(cv::Scalar(tex_above[k], tex_above[k], tex_above[k]));
  LineExtractionOptions options;
  options.threshold = 38.7;  // estimated on the whole head photo
  const LinePeaks peaks = ExtractLinePeaks(img, options, texture);
  int cut_lopsided = 0;
  for (int u = 5; u < 315; ++u) {
    ASSERT_EQ(peaks.columns[u].size(), 3u) << "column " << u;
    EXPECT_GT(peaks.columns[u][0].symmetry, 0.8f);
    EXPECT_GT(peaks.columns[u][2].symmetry, 0.8f);
    cut_lopsided += peaks.columns[u][1].symmetry < 0.5f;
  }
  EXPECT_EQ(cut_lopsided, 310);

  std::vector<Segment> segments(3);
  for (int u = 0; u < 320; ++u) {
    for (int i = 0; i < 3; ++i) segments[i].peaks.push_back(peaks.columns[u][i]);
  }
  for (int i = 0; i < 3; ++i) segments[i].line_id = 20 + i;
  TriangulationOptions triangulation;
  triangulation.sample_step_px = 1;
  Rig rig = MakePrototypeRig(320);
  std::vector<int> per_line(3, 0);
  for (const Sample3D& s : TriangulateSegments(segments, rig, triangulation)) ++per_line[s.line_id - 20];
  EXPECT_EQ(per_line[0], 320);
  EXPECT_EQ(per_line[1], 0);
  EXPECT_EQ(per_line[2], 320);
  triangulation.min_profile_symmetry = 0.0;  // the rule is what leaves it out
  per_line.assign(3, 0);
  for (const Sample3D& s : TriangulateSegments(segments, rig, triangulation)) ++per_line[s.line_id - 20];
  EXPECT_EQ(per_line[1], 320);
}

TEST(LineExtraction, TheNarrowEndsOfALineOverAShadowAreMarkedCut) {
  // A line of 5.5 px whose last four peaks lie over a laser shadow and narrow to 3-4 px (an
  // occluder takes the lower part of the beam): they are marked cut ends, walking in from the
  // end; the same narrow peaks with nothing under them, or one in the middle, are not.
  auto line = [](bool flagged, int narrow_from) {
    Segment s;
    s.line_id = 20;
    for (int u = 100; u < 140; ++u) {
      LinePeak p;
      p.u = u;
      p.v = 200.f;
      p.intensity = 150.f;
      p.width_px = u >= narrow_from && u < narrow_from + 4 ? 3.0f + 0.25f * (u - narrow_from) : 5.5f;
      p.shadow_below = flagged && u >= narrow_from;
      s.peaks.push_back(p);
    }
    return std::vector<Segment>{s};
  };
  TriangulationOptions triangulation;
  triangulation.sample_step_px = 1;
  const Rig rig = MakePrototypeRig(640);
  auto cut_columns = [&](const std::vector<Segment>& segments) {
    std::vector<int> cut;
    for (const Sample3D& s : TriangulateSegments(segments, rig, triangulation)) {
      if (s.cut_end) cut.push_back(static_cast<int>(s.pixel[0]));
    }
    return cut;
  };
  EXPECT_EQ(cut_columns(line(true, 136)), (std::vector<int>{136, 137, 138, 139}));
  EXPECT_TRUE(cut_columns(line(false, 136)).empty());
  EXPECT_TRUE(cut_columns(line(true, 120)).empty());  // narrow in the middle: the end is whole
  triangulation.min_cut_end_width_ratio = 0.0;
  EXPECT_TRUE(cut_columns(line(true, 136)).empty());
  EXPECT_EQ(TriangulateSegments(line(true, 136), rig, triangulation).size(), 40u);  // all kept as samples
}

TEST(LineExtraction, EstimatedThresholdSeparatesNoiseFromLines) {
  const cv::Mat img = DrawLines({40, 47, 54, 61, 120, 127}, 0.0, 60, 25, 3.0);
  LineExtractionOptions opt;
  const LinePeaks peaks = ExtractLinePeaks(img, opt);
  EXPECT_GT(peaks.threshold_used, 5.0);
  EXPECT_LT(peaks.threshold_used, 40.0);
  size_t lines = 0, false_peaks = 0;
  for (const auto& col : peaks.columns) {
    for (const LinePeak& p : col) {
      bool near_line = false;
      for (double r : {40, 47, 54, 61, 120, 127}) near_line |= std::abs(p.v - r) < 1.0;
      (near_line ? lines : false_peaks) += 1;
    }
  }
  EXPECT_GT(lines, 0.98 * 6 * 320);
  EXPECT_LT(false_peaks, 0.002 * 6 * 320);
}

TEST(LineExtraction, RejectsWhiteHighlightsAndBroadBlobs) {
  cv::Mat img = DrawLines({50, 100}, 0.0, 180, 10, 0.0);
  // A white highlight: bright in every channel.
  cv::circle(img, {160, 170}, 2, cv::Scalar(250, 250, 250), -1);
  // A broad red blob: much wider than a laser line.
  cv::Mat blob(240, 320, CV_32F, cv::Scalar(0));
  for (int v = 0; v < 240; ++v)
    for (int u = 0; u < 320; ++u) blob.at<float>(v, u) = 150.f * std::exp(-0.5f * ((v - 200) * (v - 200)) / 36.f);
  for (int v = 0; v < 240; ++v)
    for (int u = 200; u < 300; ++u) img.at<cv::Vec3b>(v, u)[2] = cv::saturate_cast<uchar>(img.at<cv::Vec3b>(v, u)[2] + blob.at<float>(v, u));
  const LinePeaks peaks = ExtractLinePeaks(img, LineExtractionOptions{});
  for (const auto& col : peaks.columns) {
    for (const LinePeak& p : col) {
      EXPECT_TRUE(std::abs(p.v - 50) < 1 || std::abs(p.v - 100) < 1) << "u " << p.u << " v " << p.v;
    }
  }
}

// A rim seen at a grazing angle: lines squeezed to 4 px on a steep brightness ramp (shading,
// and the albedo normalisation lifting a darker patch). The wide-window background lies far
// below the dips between the lines there; each line must still be found, centred on itself.
// Lines 2 px apart have no dips left and are rejected rather than centred between two.
TEST(LineExtraction, SqueezedLinesOnABrightRampAreFoundAndMergedOnesRejected) {
  std::vector<double> squeezed;
  for (double v = 60.3; v < 100; v += 4.1) squeezed.push_back(v);
  std::vector<double> merged;
  for (double v = 160.2; v < 190; v += 2.0) merged.push_back(v);
  std::vector<double> all = squeezed;
  all.insert(all.end(), merged.begin(), merged.end());
  cv::Mat img = DrawLines(all, 0.0, 120, 10, 0.0);
  for (int v = 0; v < img.rows; ++v) {
    for (int u = 0; u < img.cols; ++u) {
      auto& px = img.at<cv::Vec3b>(v, u);
      px[2] = cv::saturate_cast<uchar>(px[2] + 1.5 * std::max(0, v - 40));  // +60 over the squeezed band
    }
  }
  // The threshold is given: this image has no noise population to estimate it from, and
  // the test is about the width test, not the threshold.
  LineExtractionOptions options;
  options.threshold = 10.0;
  const LinePeaks peaks = ExtractLinePeaks(img, options);
  size_t found = 0, merged_peaks = 0;
  double sum2 = 0;
  for (int u = 5; u < 315; ++u) {
    for (const LinePeak& p : peaks.columns[u]) {
      if (p.v > 150) {
        ++merged_peaks;
        continue;
      }
      double nearest = 1e9;
      for (double r : squeezed) nearest = std::abs(p.v - r) < std::abs(nearest) ? p.v - r : nearest;
      ASSERT_LT(std::abs(nearest), 1.0) << "u " << u << " v " << p.v;
      sum2 += nearest * nearest;
      ++found;
    }
  }
  EXPECT_GT(found, 0.98 * squeezed.size() * 310);
  EXPECT_LT(std::sqrt(sum2 / found), 0.15);
  EXPECT_LT(merged_peaks, 0.02 * merged.size() * 310);
}

// Lines 3.4 px apart (a limb's crowded rim): the 3-pixel Gaussian leaves them too shallow a
// dip for the peak test, while the unsmoothed channel shows each; those faint candidates are
// what line tracking follows.
TEST(LineExtraction, FaintCandidatesResolveLinesTheGaussianMerges) {
  std::vector<double> crowded;
  for (double v = 80.3; v < 120; v += 3.4) crowded.push_back(v);
  const cv::Mat img = DrawLines(crowded, 0.0, 60, 10, 0.0);
  LineExtractionOptions options;
  options.threshold = 20.0;
  const LinePeaks peaks = ExtractLinePeaks(img, options);
  ASSERT_EQ(peaks.unsmoothed.size(), img.size());
  size_t strong = 0, faint = 0;
  double sum2 = 0;
  for (int u = 5; u < img.cols - 5; ++u) {
    strong += peaks.columns[u].size();
    for (const LinePeak& p : FaintCandidates(peaks, u, 0, img.rows)) {
      double nearest = 1e9;
      for (double r : crowded) nearest = std::abs(p.v - r) < std::abs(nearest) ? p.v - r : nearest;
      ASSERT_LT(std::abs(nearest), 0.5) << "u " << u << " v " << p.v;
      sum2 += nearest * nearest;
      ++faint;
    }
  }
  const size_t expected = crowded.size() * (img.cols - 10);
  EXPECT_LT(strong, 0.3 * expected);
  EXPECT_GT(faint, 0.98 * expected);
  EXPECT_LT(std::sqrt(sum2 / faint), 0.15);
  options.faint_threshold_ratio = 0.0;
  const LinePeaks without = ExtractLinePeaks(img, options);
  EXPECT_TRUE(without.unsmoothed.empty());
  EXPECT_TRUE(FaintCandidates(without, 160, 0, img.rows).empty());
}

// A faint sloped line in noise (a limb, where the line fades into the speckle). Line tracking
// stops at the first column without a candidate on the course: in a single column's profile the
// line shows in runs of a few columns, between noise maxima that pull the centre off; averaged
// along the course over five columns it shows in long runs, with its centres on the line.
TEST(LineExtraction, FaintCandidatesAlongTheCourseFollowAFadingLine) {
  constexpr double kSlope = 0.3;  // rows per column
  std::vector<double> rows;
  for (double v = 30.3; v < 200; v += 9.0) rows.push_back(v);
  const cv::Mat img = DrawLines(rows, kSlope, 12, 40, 5.0);
  LineExtractionOptions options;
  options.threshold = 14.0;  // faint prominence 7: the line's own, and the noise maxima's
  const LinePeaks peaks = ExtractLinePeaks(img, options);
  struct Result {
    size_t runs = 0, found = 0, off = 0;
    double sum2 = 0;
  };
  auto follow = [&](int half_span) {
    Result result;
    for (double r0 : rows) {
      bool in_run = false;
      for (int u = 10; u < img.cols - 10; ++u) {
        const double r = r0 + kSlope * u;
        if (r < 12 || r > img.rows - 12) continue;
        const int row = static_cast<int>(std::lround(r));
        double best = 1e9;
        for (const LinePeak& p : FaintCandidates(peaks, u, row - 2, row + 3, kSlope, half_span)) {
          if (std::abs(p.v - r) < std::abs(best)) best = p.v - r;
        }
        const bool on_line = std::abs(best) < 1.0;
        if (on_line) {
          ++result.found;
          result.sum2 += best * best;
        } else if (best < 1e9) {
          ++result.off;
        }
        if (on_line && !in_run) ++result.runs;
        in_run = on_line;
      }
    }
    return result;
  };
  const Result column = follow(0), along = follow(2);
  const double run_column = static_cast<double>(column.found) / column.runs,
               run_along = static_cast<double>(along.found) / along.runs;
  const double rms_column = std::sqrt(column.sum2 / column.found), rms_along = std::sqrt(along.sum2 / along.found);
  std::printf("column alone: runs of %.1f columns, %zu off the line, centre RMS %.3f px; along the course: "
              "%.1f, %zu, %.3f px\n", run_column, column.off, rms_column, run_along, along.off, rms_along);
  EXPECT_GT(run_along, 2.5 * run_column);  // measured 10.1 vs 3.5
  EXPECT_LT(along.off, column.off / 20);
  EXPECT_LT(rms_along, 0.7 * rms_column);
  EXPECT_LT(rms_along, 0.3);
  // Span 0 is the column alone.
  for (int u : {40, 160}) {
    const auto a = FaintCandidates(peaks, u, 0, img.rows), b = FaintCandidates(peaks, u, 0, img.rows, kSlope, 0);
    ASSERT_EQ(a.size(), b.size());
    for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i].v, b[i].v);
  }
  // At the image's edges the columns that exist are averaged.
  EXPECT_FALSE(FaintCandidates(peaks, 0, 0, img.rows, kSlope, 2).empty());
  EXPECT_TRUE(FaintCandidates(peaks, img.cols, 0, img.rows, kSlope, 2).empty());
}

// A broad blob with speckle on it has shallow dips near its top; they must not make it a line.
TEST(LineExtraction, SpeckledBroadBlobIsRejected) {
  cv::Mat img = DrawLines({50}, 0.0, 180, 10, 0.0);
  std::mt19937 rng(5);
  std::normal_distribution<float> speckle(0.f, 6.f);
  for (int v = 0; v < 240; ++v) {
    for (int u = 100; u < 300; ++u) {
      const float blob = 150.f * std::exp(-0.5f * ((v - 150) * (v - 150)) / 36.f);
      img.at<cv::Vec3b>(v, u)[2] = cv::saturate_cast<uchar>(img.at<cv::Vec3b>(v, u)[2] + blob + speckle(rng));
    }
  }
  size_t blob_peaks = 0;
  for (const auto& col : ExtractLinePeaks(img, LineExtractionOptions{}).columns) {
    for (const LinePeak& p : col) blob_peaks += std::abs(p.v - 150) < 12;
  }
  EXPECT_LT(blob_peaks, 0.02 * 200);
}

TEST(LineExtraction, ClippedPeaksAreCountedAndTooManyMeanOverexposed) {
  // The same lines at a level the sensor holds, and at three times that, where their tops
  // saturate at 255 over two or three rows.
  const std::vector<double> rows = {40.3, 80.6, 120.2, 160.9};
  const LinePeaks right = ExtractLinePeaks(DrawLines(rows, 0.01, 200, 10, 2.0), LineExtractionOptions{});
  ASSERT_GT(right.Count(), 1200u);
  EXPECT_EQ(right.num_clipped, 0u);
  EXPECT_FALSE(right.Overexposed());
  const LinePeaks bright = ExtractLinePeaks(DrawLines(rows, 0.01, 600, 10, 2.0), LineExtractionOptions{});
  ASSERT_GT(bright.Count(), 1200u);
  EXPECT_GT(bright.ClippedShare(), 0.95);
  EXPECT_TRUE(bright.Overexposed());
  // One line of four saturated: a quarter of the peaks, past the warning's share.
  cv::Mat one = DrawLines({40.3, 80.6, 120.2}, 0.01, 200, 10, 2.0);
  cv::max(one, DrawLines({160.9}, 0.01, 600, 10, 2.0), one);
  const LinePeaks some = ExtractLinePeaks(one, LineExtractionOptions{});
  EXPECT_NEAR(some.ClippedShare(), 0.25, 0.02);
  EXPECT_TRUE(some.Overexposed());
  EXPECT_EQ(LinePeaks{}.ClippedShare(), 0.0);  // no peaks: nothing clipped, no division by 0
}

TEST(LineExtraction, GreenLaserChannel) {
  const cv::Mat img = DrawLines({70.4}, 0.0, 150, 5, 0.0, /*channel=*/1);
  LineExtractionOptions opt;
  EXPECT_EQ(ExtractLinePeaks(img, opt).Count(), 0u);  // red channel: nothing
  opt.laser_channel = 1;
  const LinePeaks peaks = ExtractLinePeaks(img, opt);
  EXPECT_GT(peaks.Count(), 300u);
  EXPECT_NEAR(peaks.columns[100].at(0).v, 70.4, 0.05);
}

TEST(Segments, LinesBecomeOneSegmentEach) {
  const cv::Mat img = DrawLines({30, 37, 44.5}, 0.02, 180, 10, 1.0);
  const LinePeaks peaks = ExtractLinePeaks(img, LineExtractionOptions{});
  const std::vector<Segment> segs = GroupIntoSegments(peaks, SegmentOptions{});
  ASSERT_EQ(segs.size(), 3u);
  for (const Segment& s : segs) EXPECT_GE(s.peaks.size(), 310u);
}

// Laser shadows: lines at 40, 47, 54 and 80 on a lit surface; between 54 and 80 no laser light
// reaches it. In columns 0-99 the texture shows the surface lit there, and the occluder's rim
// a little darker above the line at 80 (a shadow); in columns 100-159 lit without a rim (lines
// too dim to see on a smooth surface), in columns 160-319 dark (a dark patch, 5 %). Only the
// first is a shadow.
TEST(LineExtraction, ShadowsAreGapsWithoutLaserLightOnALitSurface) {
  const cv::Mat laser = DrawLines({40, 47, 54, 80}, 0.0, 180, 12, 0.0);
  cv::Mat texture(laser.size(), CV_8UC3, cv::Scalar(150, 150, 150));
  texture(cv::Rect(0, 74, 100, 3)).setTo(cv::Scalar(140, 140, 140));
  texture(cv::Rect(160, 58, 160, 18)).setTo(cv::Scalar(8, 8, 8));
  const LinePeaks peaks = ExtractLinePeaks(laser, LineExtractionOptions{}, texture);
  int shadow = 0, smooth = 0, dark = 0;
  for (int u = 5; u < 315; ++u) {
    for (const LinePeak& p : peaks.columns[u]) {
      EXPECT_NEAR(p.albedo, 150.f, 1.0f);
      // (The valley is averaged over three columns: columns 100 and 159 take in the rim's or
      // the dark patch's.)
      if (!p.shadow_below || u == 100 || u == 159) continue;
      ASSERT_NEAR(p.v, 54, 0.5) << "u " << u;
      ++(u < 100 ? shadow : u < 160 ? smooth : dark);
    }
  }
  EXPECT_GE(shadow, 95);  // columns 5-99
  EXPECT_EQ(smooth, 0);
  EXPECT_EQ(dark, 0);
  // Without a texture photo there is nothing to tell a shadow from a dark surface.
  for (const auto& col : ExtractLinePeaks(laser, LineExtractionOptions{}).columns) {
    for (const LinePeak& p : col) EXPECT_FALSE(p.shadow_below);
  }
}

// A shadow below the line at 54 (as above, texture lit, threshold 24: noise taken as 6), into
// which that line's tail reaches (a ramp, as under strong blur or at a steep flank: 50 exp(-(v
// - 54) / 6) grey levels, 22 where the gap's test begins) in columns 0-159; in columns 160-319
// the gap holds a line too faint to be found (23 levels, under the threshold once smoothed)
// instead. The ramp is no bump and keeps the shadow (counted whole, its 22 levels were more
// than three noises); the faint line is a bump, and is no shadow. The texture shows the
// occluder's rim in every column.
TEST(LineExtraction, ALinesTailInAShadowKeepsItAShadowAndAFaintLineDoesNot) {
  cv::Mat laser = DrawLines({40, 47, 54, 80}, 0.0, 180, 12, 0.0);
  for (int v = 54; v < 78; ++v) {
    for (int u = 0; u < laser.cols; ++u) {
      const double extra = u < 160 ? 50.0 * std::exp(-(v - 54) / 6.0) : 23.0 * std::exp(-0.5 * std::pow((v - 67) / 1.1, 2));
      laser.at<cv::Vec3b>(v, u)[2] = cv::saturate_cast<uchar>(laser.at<cv::Vec3b>(v, u)[2] + extra);
    }
  }
  cv::Mat texture(laser.size(), CV_8UC3, cv::Scalar(150, 150, 150));
  texture(cv::Rect(0, 74, laser.cols, 3)).setTo(cv::Scalar(140, 140, 140));  // the occluder's rim
  LineExtractionOptions options;
  options.threshold = 24;
  const LinePeaks peaks = ExtractLinePeaks(laser, options, texture);
  int tail = 0, faint = 0;
  for (int u = 5; u < 315; ++u) {
    for (const LinePeak& p : peaks.columns[u]) {
      ASSERT_GE(std::abs(p.v - 67), 5.f) << "the faint line was found at u " << u;
      // (Columns 158-161 mix both sides in the 3-pixel Gaussian.)
      if (p.shadow_below && (u < 158 || u > 161)) ++(u < 160 ? tail : faint);
    }
  }
  EXPECT_GE(tail, 150);  // columns 5-157
  EXPECT_EQ(faint, 0);
}

// The rim of a nearer surface between two lines of a column: lines at 40 and 50 on a lit
// surface (140). In columns 0-159 the texture dips to 120 in rows 44-46 (the underside of a
// nose, dark in the flash photo): a rim. In columns 160-319 it does not dip; rows 80-100
// hold a dip on a dark patch (20 -> 14), texture noise, not a rim.
TEST(LineExtraction, RimsAreDarkValleysOfTheTextureBetweenTwoLitLines) {
  const cv::Mat laser = DrawLines({40, 50, 84, 94}, 0.0, 180, 12, 0.0);
  cv::Mat texture(laser.size(), CV_8UC3, cv::Scalar(140, 140, 140));
  texture(cv::Rect(0, 44, 160, 3)).setTo(cv::Scalar(120, 120, 120));
  texture(cv::Rect(0, 70, 320, 40)).setTo(cv::Scalar(20, 20, 20));
  texture(cv::Rect(0, 88, 320, 3)).setTo(cv::Scalar(14, 14, 14));
  const LinePeaks peaks = ExtractLinePeaks(laser, LineExtractionOptions{}, texture);
  int rims_left = 0;
  for (int u = 5; u < 315; ++u) {
    for (const LinePeak& p : peaks.columns[u]) {
      if (!p.rim_below) continue;
      // (Column 160 averages in the rim's last column.)
      if (u <= 160 && std::abs(p.v - 40) < 0.5) {
        ++rims_left;
      } else {
        ADD_FAILURE() << "rim at u " << u << " v " << p.v;
      }
    }
  }
  EXPECT_GE(rims_left, 150);
  LineExtractionOptions off;
  off.rim_valley_ratio = 0;
  for (const auto& col : ExtractLinePeaks(laser, off, texture).columns) {
    for (const LinePeak& p : col) EXPECT_FALSE(p.rim_below);
  }
}

// A line running from a bright surface onto a darker one (the grazing flank of a nearer
// surface beside a silhouette, in the texture photo) is cut there; a gentle ramp is not.
TEST(Segments, LinesAreCutWhereTheTextureUnderThemJumps) {
  const cv::Mat laser = DrawLines({60, 120}, 0.0, 180, 12, 0.0);
  cv::Mat texture(laser.size(), CV_8UC3);
  for (int v = 0; v < texture.rows; ++v) {
    for (int u = 0; u < texture.cols; ++u) {
      const int level = v < 90 ? (u < 160 ? 160 : 80) : 80 + u / 4;  // a jump above, a ramp below
      texture.at<cv::Vec3b>(v, u) = cv::Vec3b::all(static_cast<uchar>(level));
    }
  }
  const LinePeaks peaks = ExtractLinePeaks(laser, LineExtractionOptions{}, texture);
  std::vector<Segment> segs = GroupIntoSegments(peaks, SegmentOptions{});
  ASSERT_EQ(segs.size(), 3u);
  std::sort(segs.begin(), segs.end(), [](const Segment& a, const Segment& b) {
    return std::make_pair(a.peaks[0].v > 90, a.first_u()) < std::make_pair(b.peaks[0].v > 90, b.first_u());
  });
  EXPECT_NEAR(segs[0].last_u(), 159, 1);
  EXPECT_NEAR(segs[1].first_u(), 160, 1);
  EXPECT_GE(segs[2].peaks.size(), 315u);
  SegmentOptions no_cut;
  no_cut.max_albedo_ratio = 0;
  EXPECT_EQ(GroupIntoSegments(peaks, no_cut).size(), 2u);
}


// A strip of a nearer surface's image, narrower than the texture test's windows, where a line
// meets its silhouette (blur spreads the far line's light onto the nose's edge): the cut at the
// strip's first column leaves the strip on the piece after it, since the next cut must be two
// windows on. The piece's end is compared with the windows next to it and cut off. At 1600 px
// (windows of 3 columns) such ends put four vertices of the clean head 9-17 mm off.
TEST(Segments, AStripOfAnotherSurfaceAtALinesEndIsCutOff) {
  const cv::Mat laser = DrawLines({60}, 0.0, 180, 12, 0.0);
  cv::Mat texture(laser.size(), CV_8UC3);
  for (int v = 0; v < texture.rows; ++v) {
    for (int u = 0; u < texture.cols; ++u) {
      const bool strip = u >= 150 && u <= 152;
      texture.at<cv::Vec3b>(v, u) = cv::Vec3b::all(static_cast<uchar>(strip ? 120 : 57));
    }
  }
  const LinePeaks peaks = ExtractLinePeaks(laser, LineExtractionOptions{}, texture);
  SegmentOptions wide;
  wide.texture_window_px = 3;
  wide.min_segment_length_px = 10;
  std::vector<Segment> segs = GroupIntoSegments(peaks, wide);
  ASSERT_EQ(segs.size(), 2u);
  std::sort(segs.begin(), segs.end(), [](const Segment& a, const Segment& b) { return a.first_u() < b.first_u(); });
  EXPECT_NEAR(segs[0].last_u(), 149, 1);
  EXPECT_EQ(segs[1].first_u(), 153);
  for (const LinePeak& p : segs[1].peaks) EXPECT_LT(p.albedo, 90.f) << "u " << p.u;
}

// The dark rim of a nearer surface in the texture photo: a narrow valley under a line that runs
// on at the same row (the head's nose flanks, where the far surface's line meets the near
// one's two ids apart). Line 40 crosses such a rim (140, three columns of 90, then 110: no
// step large enough to cut, a valley at 0.82 of the dimmer side) and is cut there; line 80
// crosses a shallow one (0.93) and line 120 a valley on a dark patch (20 -> 14, texture noise
// there), neither of which cuts.
TEST(Segments, LinesAreCutAtTheDarkRimOfANearerSurface) {
  const cv::Mat laser = DrawLines({40, 80, 120}, 0.0, 180, 12, 0.0);
  cv::Mat texture(laser.size(), CV_8UC3);
  for (int v = 0; v < texture.rows; ++v) {
    for (int u = 0; u < texture.cols; ++u) {
      const bool rim = u >= 158 && u <= 160;
      int level = 140;
      if (v < 60) level = rim ? 90 : (u < 158 ? 140 : 110);
      else if (v < 100) level = rim ? 130 : 140;
      else level = rim ? 14 : 20;
      texture.at<cv::Vec3b>(v, u) = cv::Vec3b::all(static_cast<uchar>(level));
    }
  }
  const LinePeaks peaks = ExtractLinePeaks(laser, LineExtractionOptions{}, texture);
  std::vector<Segment> segs = GroupIntoSegments(peaks, SegmentOptions{});
  ASSERT_EQ(segs.size(), 4u);
  int cuts_on_line_40 = 0;
  for (const Segment& seg : segs) {
    if (seg.peaks[0].v < 60 && seg.first_u() > 100) {
      ++cuts_on_line_40;
      EXPECT_NEAR(seg.first_u(), 159, 2);
    }
    if (seg.peaks[0].v > 60) {
      EXPECT_GE(seg.peaks.size(), 315u);
    }
  }
  EXPECT_EQ(cuts_on_line_40, 1);
  SegmentOptions no_valley;
  no_valley.min_valley_ratio = 0;
  EXPECT_EQ(GroupIntoSegments(peaks, no_valley).size(), 3u);
}


// Five lines across every column of the photo, from row v0 every `spacing` rows, on a lit
// texture level: the lit level elsewhere in the photo (the bright level the texture tests judge
// by is a high percentile of the peaks' levels).
void AddLitLines(LinePeaks& peaks, float v0, float spacing, float albedo) {
  for (int u = 0; u < static_cast<int>(peaks.columns.size()); ++u) {
    for (int k = 0; k < 5; ++k) {
      LinePeak p;
      p.u = u;
      p.v = v0 + spacing * k;
      p.intensity = 150.f;
      p.width_px = 2.5f;
      p.albedo = albedo;
      peaks.columns[u].push_back(p);
    }
  }
}

// A cheek's outer rim: a depth step of exactly two line spacings makes the flank's line k + 2
// run on into the face's line k at the same row. The lines above and below it end at the rim
// and new ones begin (here a 3-column gap, too wide to bridge), and the texture under it steps
// 90 -> 120 (1.33x, below the general texture-edge cut): it is cut there. A rim on one side is
// enough (next to one line that runs on, another often does too). Without the texture step,
// with it on a dark patch (20 -> 27), or with neighbours that run on through the same columns,
// it is not cut.
TEST(Segments, ALineRunningOnThroughARimIsCutThere) {
  // step_u: where the texture under line 2 steps (the neighbours' rim is at u = 100-101).
  auto make = [](float albedo_left, float albedo_right, bool rim_above, bool rim_below, int step_u = 100) {
    LinePeaks peaks;
    peaks.image_size = cv::Size(200, 120);
    peaks.columns.resize(200);
    for (int u = 0; u < 200; ++u) {
      for (int k = 0; k < 5; ++k) {
        const bool rim = k < 2 ? rim_above : rim_below;  // line 2 is the one that runs on
        if (k != 2 && rim && u >= 100 && u <= 101) continue;
        LinePeak p;
        p.u = u;
        p.v = 40.f + 8.f * k;
        p.intensity = 150.f;
        p.width_px = 2.5f;
        p.albedo = u < (k == 2 ? step_u : 100) ? albedo_left : albedo_right;
        peaks.columns[u].push_back(p);
      }
    }
    AddLitLines(peaks, 100.f, 4.f, 120.f);
    return peaks;
  };
  auto pieces_of_line_2 = [](const std::vector<Segment>& segs) {
    std::vector<const Segment*> out;
    for (const Segment& s : segs) {
      if (std::abs(s.peaks[0].v - 56.f) < 1.f) out.push_back(&s);
    }
    return out;
  };
  auto pieces = [&](float left, float right, bool above, bool below, const SegmentOptions& o = SegmentOptions{}) {
    return pieces_of_line_2(GroupIntoSegments(make(left, right, above, below), o)).size();
  };
  const std::vector<Segment> segs = GroupIntoSegments(make(90.f, 120.f, true, true), SegmentOptions{});
  const auto cut = pieces_of_line_2(segs);  // pointers into segs
  ASSERT_EQ(cut.size(), 2u);
  EXPECT_NEAR(std::min(cut[0]->last_u(), cut[1]->last_u()), 101, 1);
  EXPECT_EQ(pieces(90.f, 120.f, true, false), 2u);
  EXPECT_EQ(pieces(90.f, 120.f, false, true), 2u);
  EXPECT_EQ(pieces(100.f, 100.f, true, true), 1u);
  EXPECT_EQ(pieces(20.f, 27.f, true, true), 1u);
  EXPECT_EQ(pieces(90.f, 120.f, false, false), 1u);
  SegmentOptions off;
  off.min_junction_albedo_ratio = 0;
  EXPECT_EQ(pieces(90.f, 120.f, true, true, off), 1u);
  // A rim crossing the lines obliquely meets line 2 some columns past its neighbours' switch
  // (realistic head, seed 12: 8 columns): cut at line 2's own step, up to 10 columns on.
  const std::vector<Segment> oblique = GroupIntoSegments(make(90.f, 120.f, true, true, 110), SegmentOptions{});
  const auto oblique_cut = pieces_of_line_2(oblique);
  ASSERT_EQ(oblique_cut.size(), 2u);
  EXPECT_NEAR(std::min(oblique_cut[0]->last_u(), oblique_cut[1]->last_u()), 108, 1);
  EXPECT_EQ(pieces_of_line_2(GroupIntoSegments(make(90.f, 120.f, true, true, 125), SegmentOptions{})).size(), 1u);
}

// One line's peaks over columns 40-159 of a 200 x 140 photo at rows row(x), x = u - 100, each
// finished by dress(peak, x) (its texture levels).
template <typename Row, typename Dress>
LinePeaks OneLineOfPeaks(Row row, Dress dress) {
  LinePeaks peaks;
  peaks.image_size = cv::Size(200, 140);
  peaks.columns.assign(200, {});
  for (int u = 40; u < 160; ++u) {
    LinePeak p;
    p.u = u;
    const float x = static_cast<float>(u - 100);
    p.v = row(x);
    p.intensity = 150.f;
    p.width_px = 2.5f;
    dress(p, x);
    peaks.columns[u].push_back(p);
  }
  return peaks;
}

// A far surface's line emerging from behind a cheek's outer rim meets the cheek's line at the
// same row and runs on, bending (measured on the realistic head, seed 6: slope 0.35 px per
// column on the face, 0.05 on the cheek, texture 93 -> 121 across). Cut there; not where the
// texture is the same on both sides, nor along a smooth curve, nor without a texture photo.
TEST(Segments, ALineThatBendsWhereTheTextureStepsIsCut) {
  auto make = [](float albedo_left, float albedo_right, bool sharp, float valley_at_bend = 1.f,
                 float course_valley = 1.f) {
    // Sharp: slopes 0.35 and 0.05 meeting at u = 100. Smooth: the same change of slope spread
    // over 60 columns (a parabola).
    LinePeaks peaks = OneLineOfPeaks(
        [&](float x) { return sharp ? 56.f + (x < 0 ? 0.35f * x : 0.05f * x) : 56.f + 0.2f * x - 0.0025f * x * x; },
        [&](LinePeak& p, float x) {
          p.albedo = x < 0 ? albedo_left : albedo_right;
          // The texture along the line dips in a V 9 columns wide, deepest at the bend.
          p.albedo *= 1.f - (1.f - course_valley) * std::max(0.f, 1.f - std::abs(x) / 4.f);
          if (p.u == 101) p.rim_valley = valley_at_bend;  // the texture dips in the gap below
        });
    AddLitLines(peaks, 100.f, 6.f, 125.f);
    return peaks;
  };
  auto pieces = [](const LinePeaks& peaks, const SegmentOptions& o = SegmentOptions{}) {
    const std::vector<Segment> segs = GroupIntoSegments(peaks, o);
    int n = 0, first_end = -1;
    for (const Segment& s : segs) {
      if (s.peaks[0].v < 80.f) {
        ++n;
        if (first_end < 0 || s.last_u() < first_end) first_end = s.last_u();
      }
    }
    return std::make_pair(n, first_end);
  };
  const auto cut = pieces(make(93.f, 121.f, true));
  EXPECT_EQ(cut.first, 2);
  EXPECT_NEAR(cut.second, 99, 2);
  EXPECT_EQ(pieces(make(121.f, 121.f, true)).first, 1);
  EXPECT_EQ(pieces(make(93.f, 121.f, false)).first, 1);
  EXPECT_EQ(pieces(make(0.f, 0.f, true)).first, 1);  // no texture photo
  SegmentOptions off;
  off.min_kink_bend = 0;
  EXPECT_EQ(pieces(make(93.f, 121.f, true), off).first, 1);
  // Or where it bends over a dark valley of the texture right under it (a rim's crease), not a
  // faint one, not along a smooth curve, and not with the crease test off.
  const auto crease = pieces(make(121.f, 121.f, true, 0.93f));
  EXPECT_EQ(crease.first, 2);
  EXPECT_NEAR(crease.second, 99, 2);
  EXPECT_EQ(pieces(make(121.f, 121.f, true, 0.98f)).first, 1);
  EXPECT_EQ(pieces(make(121.f, 121.f, false, 0.93f)).first, 1);
  SegmentOptions no_crease;
  no_crease.max_kink_valley_ratio = 0;
  EXPECT_EQ(pieces(make(121.f, 121.f, true, 0.93f), no_crease).first, 1);
  // Or where it bends over the crease along its own course: the texture under the line dips at
  // the bend (realistic head, seeds 10 and 19: 116 -> 85 -> 93 over 12 columns). Not a faint
  // dip, not along a smooth curve, not with the crease test off.
  const auto along = pieces(make(121.f, 121.f, true, 1.f, 0.9f));
  EXPECT_EQ(along.first, 2);
  EXPECT_NEAR(along.second, 99, 2);
  EXPECT_EQ(pieces(make(121.f, 121.f, true, 1.f, 0.98f)).first, 1);
  EXPECT_EQ(pieces(make(121.f, 121.f, false, 1.f, 0.9f)).first, 1);
  EXPECT_EQ(pieces(make(121.f, 121.f, true, 1.f, 0.9f), no_crease).first, 1);
}

// Before a lit wall the object's line runs on at its limb into the wall's line at the same row
// (clean ball at 640 px: slope 0.89 px per column on the limb, 0.00 on the wall), and the dark
// limb and the wall show the same texture. A corner of the course is cut whatever the texture;
// the same turn spread over the line (a sphere's line nearing its limb) is not, nor a corner
// of a short fragment (under 20 peaks at 640 px), nor one below the limit, nor with the cut off.
TEST(Segments, ALineIsCutAtACornerOfItsCourse) {
  // The line over columns first_u .. last_u.
  auto make = [](float turn, bool sharp, int first_u = 40, int last_u = 159) {
    LinePeaks peaks = OneLineOfPeaks(
        [&](float x) {
          // Sharp: flat, then rising `turn` px per column from u = 100. Smooth: the slope
          // growing from 0 to `turn` over the 120 columns.
          return sharp ? 56.f + (x < 0 ? 0.f : turn * x) : 56.f + turn * (x + 60.f) * (x + 60.f) / 240.f;
        },
        [](LinePeak& p, float) { p.albedo = 60.f; });
    for (int u = 0; u < peaks.image_size.width; ++u) {
      if (u < first_u || u > last_u) peaks.columns[u].clear();
    }
    return peaks;
  };
  auto pieces = [](const LinePeaks& peaks, const SegmentOptions& o = SegmentOptions{}) {
    std::vector<int> ends;
    for (const Segment& s : GroupIntoSegments(peaks, o)) ends.push_back(s.last_u());
    return ends;
  };
  const std::vector<int> cut = pieces(make(0.85f, true));
  ASSERT_EQ(cut.size(), 2u);
  EXPECT_NEAR(std::min(cut[0], cut[1]), 99, 1);
  EXPECT_EQ(pieces(make(0.85f, false)).size(), 1u);
  EXPECT_EQ(pieces(make(0.4f, true)).size(), 1u);
  EXPECT_EQ(pieces(make(0.85f, true, 91, 109)).size(), 1u);  // 19 peaks
  EXPECT_EQ(pieces(make(0.85f, true, 90, 109)).size(), 2u);  // 20
  SegmentOptions off;
  off.min_corner_bend = 0;
  EXPECT_EQ(pieces(make(0.85f, true), off).size(), 1u);
  // A line's course is cut where it turns whatever the texture: also without a texture photo.
  const std::vector<int> untextured =
      pieces(OneLineOfPeaks([](float x) { return 56.f + (x < 0 ? 0.f : 0.85f * x); }, [](LinePeak&, float) {}));
  EXPECT_EQ(untextured.size(), 2u);
}

// Where a line fades out, the chain walks on into the next line's continuation 3 rows lower
// (harsh pot, noise seed 20: line 41 into line 42 within two columns, with everything below one
// id off): the row steps, and the line is cut there. A sharp bend of the same lines, without a
// step, is no cut; nor is a step below the limit or with the cut off.
TEST(Segments, ALineIsCutWhereItsRowSteps) {
  auto make = [](float step, bool bend) {
    return OneLineOfPeaks(
        [&](float x) {
          // The step: a peak halfway at u = 100, then `step` rows lower from u = 101.
          if (bend) return 56.f + (x < 0 ? 0.35f * x : 0.05f * x);
          return 56.f + 0.05f * x + (x > 0 ? step : x == 0 ? 0.5f * step : 0.f);
        },
        [](LinePeak&, float) {});
  };
  auto pieces = [](const LinePeaks& peaks, const SegmentOptions& o = SegmentOptions{}) {
    const std::vector<Segment> segs = GroupIntoSegments(peaks, o);
    std::vector<int> ends;
    for (const Segment& s : segs) ends.push_back(s.last_u());
    std::sort(ends.begin(), ends.end());
    return ends;
  };
  const std::vector<int> cut = pieces(make(3.f, false));
  ASSERT_EQ(cut.size(), 2u);
  EXPECT_NEAR(cut[0], 100, 1);
  EXPECT_EQ(pieces(make(1.5f, false)).size(), 1u);
  EXPECT_EQ(pieces(make(0.f, true)).size(), 1u);
  SegmentOptions off;
  off.min_row_step_px = 0;
  EXPECT_EQ(pieces(make(3.f, false), off).size(), 1u);
  SegmentOptions bad;
  bad.min_row_step_px = -1;
  EXPECT_THROW(GroupIntoSegments(make(3.f, false), bad), Error);
}

// The smoothing along a segment (sliding window sums) equals a direct least-squares quadratic
// fit over +-h peaks for every peak, also across bridged column gaps and at 1600-px columns.
TEST(Segments, SmoothingIsTheLocalQuadraticFit) {
  std::mt19937 rng(5);
  std::normal_distribution<float> jitter(0.f, 0.3f);
  LinePeaks peaks;
  peaks.image_size = cv::Size(1700, 900);
  peaks.columns.assign(1700, {});
  std::vector<LinePeak> raw;
  for (int u = 100; u < 1650; ++u) {
    if (u % 97 == 0 || u % 131 == 0) continue;  // single dropped columns, bridged
    const float v = 600.f + 0.02f * (u - 800) + 2e-5f * (u - 800) * (u - 800) + jitter(rng);
    LinePeak p{u, v, 150.f, 3.f};
    peaks.columns[u].push_back(p);
    raw.push_back(p);
  }
  SegmentOptions options;
  options.smoothing_half_window = 10;
  const std::vector<Segment> segs = GroupIntoSegments(peaks, options);
  ASSERT_EQ(segs.size(), 1u);
  ASSERT_EQ(segs[0].peaks.size(), raw.size());
  const int h = options.smoothing_half_window, n = static_cast<int>(raw.size());
  double worst = 0.0;
  for (int i = 0; i < n; ++i) {
    cv::Mat a(0, 3, CV_64F), b(0, 1, CV_64F);
    for (int j = std::max(0, i - h); j <= std::min(n - 1, i + h); ++j) {
      const double x = raw[j].u - raw[i].u;
      a.push_back(cv::Mat(cv::Matx13d(1.0, x, x * x)));
      b.push_back(static_cast<double>(raw[j].v));
    }
    cv::Mat coef;
    cv::solve(a, b, coef, cv::DECOMP_SVD);
    worst = std::max(worst, std::abs(coef.at<double>(0) - segs[0].peaks[i].v));
  }
  EXPECT_LT(worst, 1e-3);
}

// Line tracking on a hand-made column set: line 5 ends at u = 100 and fades into faint
// candidates on its course (v = 100 + 0.1 (u - 50)); another labelled line meets that course at
// u = 160. The tracker follows the candidates and stops a lookahead short of the junction.
struct TrackingCase {
  LinePeaks peaks;
  std::vector<Segment> segments;
  // Draws a faint line (peak 40 above a dark background, sigma 0.8 px) into the unsmoothed
  // channel over columns [u0, u1), centred at course(u) + offset.
  template <typename Course>
  void DrawFaint(int u0, int u1, Course course, float offset = 0.f) {
    for (int u = u0; u < u1; ++u) {
      for (int v = 0; v < peaks.unsmoothed.rows; ++v) {
        const float d = (v - course(u) - offset) / 0.8f;
        peaks.unsmoothed.at<float>(v, u) += 40.f * std::exp(-0.5f * d * d);
      }
    }
  }
};
float Course(int u) { return 100.f + 0.1f * (u - 50); }
TrackingCase FadingLine(int junction_u, float other_line_offset_px) {
  TrackingCase c;
  c.peaks.image_size = cv::Size(300, 240);
  c.peaks.columns.assign(300, {});
  c.peaks.unsmoothed = cv::Mat::zeros(240, 300, CV_32F);
  c.peaks.faint_prominence = 10.f;
  c.peaks.texture_bgr = cv::Mat(240, 300, CV_8UC3, cv::Scalar(120, 120, 120));
  Segment line;
  line.line_id = 5;
  for (int u = 50; u <= 100; ++u) {
    LinePeak p{u, Course(u), 150.f, 3.f};
    p.albedo = 120.f;
    line.peaks.push_back(p);
    c.peaks.columns[u].push_back(p);
  }
  c.DrawFaint(101, std::min(junction_u, 250), Course);
  Segment other;
  other.line_id = 9;
  for (int u = junction_u; u < std::min(junction_u + 40, 300); ++u) {
    LinePeak p{u, Course(u) + other_line_offset_px, 150.f, 3.f};
    p.albedo = 120.f;
    other.peaks.push_back(p);
    c.peaks.columns[u].push_back(p);
  }
  c.segments = {line, other};
  return c;
}

TEST(Segments, TrackingFollowsAFadingLineAndStopsShortOfAJunction) {
  LineTrackingOptions options;  // the defaults at 640 px
  TrackingCase c = FadingLine(160, 0.5f);
  const size_t added = ExtendLabelledLines(c.segments, c.peaks, options, 4);
  const Segment& line = c.segments[0];
  EXPECT_EQ(added, line.peaks.size() - 51);
  EXPECT_EQ(line.line_id, 5);
  // Up to the lookahead before the junction (u 160 - 11), not into it.
  EXPECT_EQ(line.peaks.back().u, 160 - options.lookahead_px - 1);
  for (size_t i = 0; i < line.peaks.size(); ++i) {
    const LinePeak& p = line.peaks[i];
    EXPECT_EQ(p.tracked, p.u > 100) << p.u;
    EXPECT_NEAR(p.v, Course(p.u), 0.05f) << p.u;
    EXPECT_NEAR(p.albedo, 120.f, 1e-3f) << p.u;
  }
  // The other line, tracked after it, sees the tracked line ahead on its course and stays.
  EXPECT_EQ(c.segments[1].peaks.front().u, 160);
  EXPECT_EQ(c.segments[1].peaks.size(), 40u);
}

TEST(Segments, TrackingStopsWhereTheLineIsDoubtful) {
  LineTrackingOptions options;
  {
    // The same line continued by a segment of its own id at another row (a step onto a nearer
    // surface): stop a lookahead short of it.
    TrackingCase c = FadingLine(160, 5.f);
    c.segments[1].line_id = 5;
    ExtendLabelledLines(c.segments, c.peaks, options, 4);
    EXPECT_EQ(c.segments[0].peaks.back().u, 160 - options.lookahead_px - 1);
  }
  {
    // A second candidate 3 px away from u = 120 on: crowded, stop there (within the span the
    // candidates are averaged over along the course, which blurs where the crowding begins).
    TrackingCase c = FadingLine(255, 0.f);
    c.DrawFaint(120, 250, Course, 3.f);
    ExtendLabelledLines(c.segments, c.peaks, options, 4);
    EXPECT_NEAR(c.segments[0].peaks.back().u, 119, options.along_half_span_px);
    LineTrackingOptions column_alone = options;
    column_alone.along_half_span_px = 0;
    TrackingCase d = FadingLine(255, 0.f);
    d.DrawFaint(120, 250, Course, 3.f);
    ExtendLabelledLines(d.segments, d.peaks, column_alone, 4);
    EXPECT_EQ(d.segments[0].peaks.back().u, 119);
  }
  {
    // The texture under the candidates darkens by 1.3x from u = 130 on: a silhouette.
    TrackingCase c = FadingLine(255, 0.f);
    c.peaks.texture_bgr.colRange(130, 300).setTo(cv::Scalar(92, 92, 92));  // 120 / 1.3
    ExtendLabelledLines(c.segments, c.peaks, options, 4);
    EXPECT_EQ(c.segments[0].peaks.back().u, 129);
  }
  {
    // ...but a limb's shading, darkening it by the same 1.3x over 100 columns, does not stop it.
    TrackingCase c = FadingLine(255, 0.f);
    for (int u = 101; u < 300; ++u) {
      const double level = 120.0 / (1.0 + 0.3 * std::min(1.0, (u - 100) / 100.0));
      c.peaks.texture_bgr.col(u).setTo(cv::Scalar::all(level));
    }
    ExtendLabelledLines(c.segments, c.peaks, options, 4);
    EXPECT_EQ(c.segments[0].peaks.back().u, 100 + options.max_extension_px);
  }
  {
    // Off the course by more than max_offset_px from u = 140 on (a kink of 2 px).
    TrackingCase c = FadingLine(140, 0.f);
    c.segments[1].peaks.clear();  // no other line: only the faint one, 2 px lower from u 140 on
    c.DrawFaint(140, 250, Course, 2.f);
    ExtendLabelledLines(c.segments, c.peaks, options, 4);
    EXPECT_EQ(c.segments[0].peaks.back().u, 139);
  }
  {
    // Nonsense settings are a usage error, not a crash; segments reaching past the image and
    // rows outside it are no trouble.
    TrackingCase c = FadingLine(255, 0.f);
    for (auto bad : {&LineTrackingOptions::max_offset_px, &LineTrackingOptions::min_clearance_px}) {
      LineTrackingOptions nonsense;
      nonsense.*bad = -1.0;
      EXPECT_THROW(ExtendLabelledLines(c.segments, c.peaks, nonsense, 4), Error);
    }
    c.segments[0].peaks.push_back({400, 120.f, 150.f, 3.f});
    EXPECT_NO_THROW(ExtendLabelledLines(c.segments, c.peaks, options, 4));
    EXPECT_TRUE(FaintCandidates(c.peaks, 120, -50, 10000).size() >= 1u);
    EXPECT_TRUE(FaintCandidates(c.peaks, -3, 0, 240).empty());
    EXPECT_TRUE(FaintCandidates(c.peaks, 300, 0, 240).empty());
  }
  {
    // Unlabelled segments are not tracked; tracking off adds nothing.
    TrackingCase c = FadingLine(255, 0.f);
    c.segments[0].line_id = -1;
    EXPECT_EQ(ExtendLabelledLines(c.segments, c.peaks, options, 4), 0u);
    TrackingCase d = FadingLine(255, 0.f);
    options.enabled = false;
    EXPECT_EQ(ExtendLabelledLines(d.segments, d.peaks, options, 4), 0u);
  }
}

TEST(Segments, TrackingPassesTheLinesOwnPeaksThatNoSegmentHolds) {
  // Peaks of the line itself that the segments left out (too short a run) lie on its course:
  // they are not another line crowding it. A peak of no segment 2 px off still is.
  LineTrackingOptions options;
  TrackingCase c = FadingLine(255, 0.f);
  for (int u = 130; u < 133; ++u) c.peaks.columns[u].push_back({u, Course(u) + 0.3f, 60.f, 3.f});
  ExtendLabelledLines(c.segments, c.peaks, options, 4);
  EXPECT_EQ(c.segments[0].peaks.back().u, 100 + options.max_extension_px);
  TrackingCase d = FadingLine(255, 0.f);
  for (int u = 130; u < 133; ++u) d.peaks.columns[u].push_back({u, Course(u) + 2.f, 60.f, 3.f});
  ExtendLabelledLines(d.segments, d.peaks, options, 4);
  EXPECT_EQ(d.segments[0].peaks.back().u, 129);
}

TEST(Segments, TrackingFollowsALineThroughAFragmentTheLabellerLeftOut) {
  // A short unlabelled fragment on the line's course is more of the line (a dim stretch the
  // labeller could not place alone); one 2 px off is another line crowding it, and a long one
  // another line meeting the course at a junction.
  auto with_fragment = [](float offset_px, int length = 10) {
    TrackingCase c = FadingLine(255, 0.f);
    Segment fragment;  // line_id -1: left out by the labeller
    for (int u = 130; u < 130 + length; ++u) {
      LinePeak p{u, Course(u) + offset_px, 60.f, 3.f};
      p.albedo = 120.f;
      fragment.peaks.push_back(p);
      c.peaks.columns[u].push_back(p);
    }
    c.segments.push_back(fragment);
    return c;
  };
  for (const bool through : {true, false}) {
    LineTrackingOptions options;
    if (!through) options.max_passed_fragment_px = 0;
    TrackingCase on_course = with_fragment(0.3f);
    ExtendLabelledLines(on_course.segments, on_course.peaks, options, 4);
    EXPECT_EQ(on_course.segments[0].peaks.back().u, through ? 100 + options.max_extension_px : 118) << through;
    EXPECT_EQ(on_course.segments[2].line_id, -1);  // the fragment itself stays as it was
    TrackingCase off_course = with_fragment(2.f);
    ExtendLabelledLines(off_course.segments, off_course.peaks, options, 4);
    EXPECT_LT(off_course.segments[0].peaks.back().u, 130) << through;
    TrackingCase junction = with_fragment(0.3f, options.max_passed_fragment_px + 1);
    ExtendLabelledLines(junction.segments, junction.peaks, options, 4);
    EXPECT_EQ(junction.segments[0].peaks.back().u, 118) << through;
  }
}

}  // namespace
}  // namespace lasersnap

// The extraction's own vertical erosion equals OpenCV's, border rows included: random images
// of 1 to 700 rows (fewer than a window, one band, eight bands) and half-windows 0 to 12.
TEST(LineExtraction, VerticalMinimumIsTheVerticalErosion) {
  cv::RNG rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    const int rows = 1 + rng.uniform(0, 700), cols = 1 + rng.uniform(0, 300), half_window = rng.uniform(0, 13);
    cv::Mat s(rows, cols, CV_32F);
    rng.fill(s, cv::RNG::UNIFORM, 0.0, 255.0);
    cv::Mat expected;
    cv::erode(s, expected, cv::Mat::ones(2 * half_window + 1, 1, CV_8U), cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
    ASSERT_EQ(cv::norm(expected, lasersnap::VerticalMinimum(s, half_window), cv::NORM_INF), 0.0)
        << rows << " x " << cols << ", half-window " << half_window;
  }
}
