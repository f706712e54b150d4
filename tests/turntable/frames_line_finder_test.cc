// The turntable line finder (ExtractRowCentres) skips rows without a candidate and smooths
// only around candidates; this checks it returns exactly what smoothing every pixel of every
// row gives (the straightforward finder below, the pre-optimisation implementation), on
// virtual turntable frames and on adversarial images (noise, plateaus, saturated rows, lines
// at the borders), and that a row range restricts the search.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "lasersnap/core/error.h"
#include "lasersnap/sim/turntable_render.h"
#include "lasersnap/turntable/frame_processing.h"

namespace lasersnap::turntable {
namespace {

// Reference: Gaussian-smooth the whole row, brightest smoothed value >= threshold (first on
// ties), half-maximum width test, re-centred centre of mass.
std::vector<RowCentre> ReferenceRowCentres(const cv::Mat& img, const RowLineOptions& o) {
  const int width = img.cols;
  const int u0 = std::clamp(o.u_begin, 0, width);
  const int u1 = o.u_end <= 0 ? width : std::clamp(o.u_end, 0, width);
  std::vector<RowCentre> out;
  if (u1 - u0 < 3) return out;
  const int half_k = o.smooth_kernel_px / 2;
  std::vector<float> kernel(o.smooth_kernel_px, 1.f);
  if (half_k > 0) {
    const double sigma = 0.3 * ((o.smooth_kernel_px - 1) * 0.5 - 1) + 0.8;
    double sum = 0;
    for (int i = -half_k; i <= half_k; ++i) {
      kernel[i + half_k] = static_cast<float>(std::exp(-i * i / (2 * sigma * sigma)));
      sum += kernel[i + half_k];
    }
    for (float& k : kernel) k = static_cast<float>(k / sum);
  }
  const int n = u1 - u0;
  std::vector<float> raw(n), smooth(n);
  for (int v = 0; v < img.rows; v += o.row_step) {
    const cv::Vec3b* row = img.ptr<cv::Vec3b>(v);
    for (int i = 0; i < n; ++i) {
      const cv::Vec3b& p = row[u0 + i];
      float value = p[o.laser_channel];
      if (o.subtract_other_channels) {
        float other = 0.f;
        for (int c = 0; c < 3; ++c) {
          if (c != o.laser_channel) other = std::max<float>(other, p[c]);
        }
        value = std::max(0.f, value - other);
      }
      raw[i] = value;
    }
    int best = -1;
    float best_value = static_cast<float>(o.threshold);
    for (int i = 0; i < n; ++i) {
      float s = 0.f;
      for (int k = -half_k; k <= half_k; ++k) s += kernel[k + half_k] * raw[std::clamp(i + k, 0, n - 1)];
      smooth[i] = s;
      if (s >= best_value && (s > best_value || best < 0)) {
        best_value = s;
        best = i;
      }
    }
    if (best < 0) continue;
    const float half = 0.5f * best_value;
    int left = best, right = best;
    while (left > 0 && smooth[left - 1] > half) --left;
    while (right < n - 1 && smooth[right + 1] > half) ++right;
    if (right - left + 1 > o.max_line_width_px) continue;
    double centre = best;
    for (int pass = 0; pass < 2; ++pass) {
      const double lo = centre - o.window_half_px, hi = centre + o.window_half_px;
      const int i0 = std::max(0, static_cast<int>(std::floor(lo)));
      const int i1 = std::min(n - 1, static_cast<int>(std::ceil(hi)));
      const float background = std::min(smooth[i0], smooth[i1]);
      double sw = 0, swx = 0;
      for (int i = i0; i <= i1; ++i) {
        double frac = 1.0;
        if (i < lo + 0.5) frac = std::clamp(i + 0.5 - lo, 0.0, 1.0);
        if (i > hi - 0.5) frac = std::min(frac, std::clamp(hi + 0.5 - i, 0.0, 1.0));
        const double w = frac * std::max(0.f, smooth[i] - background);
        sw += w;
        swx += w * i;
      }
      if (sw <= 0) break;
      centre = swx / sw;
    }
    out.push_back({static_cast<float>(u0 + centre), v, best_value});
  }
  return out;
}

// Returns the number of rows compared; fails on the first difference.
size_t ExpectSame(const cv::Mat& img, const RowLineOptions& o, const char* what) {
  const auto fast = ExtractRowCentres(img, o);
  const auto ref = ReferenceRowCentres(img, o);
  EXPECT_EQ(fast.size(), ref.size()) << what;
  for (size_t i = 0; i < std::min(fast.size(), ref.size()); ++i) {
    if (fast[i].v != ref[i].v || fast[i].u != ref[i].u || fast[i].intensity != ref[i].intensity) {
      ADD_FAILURE() << what << ": row " << ref[i].v << " reference u " << ref[i].u << " level "
                    << ref[i].intensity << ", fast row " << fast[i].v << " u " << fast[i].u << " level "
                    << fast[i].intensity;
      return i;
    }
  }
  return ref.size();
}

TEST(FramesLineFinder, SameAsSmoothingEveryPixelOnVirtualFrames) {
  sim::VirtualTurntableOptions vo;
  vo.num_frames = 8;
  const sim::VirtualTurntable tt = sim::MakeVirtualTurntable(vo);
  size_t rows = 0;
  for (int k = 0; k < vo.num_frames; k += 3) {
    for (int laser = 0; laser < 2; ++laser) {
      const cv::Mat img = sim::RenderTurntableFrame(tt, k, laser, sim::RealisticTurntableImaging());
      RowLineOptions o;
      rows += ExpectSame(img, o, "defaults");
      o.subtract_other_channels = true;
      o.threshold = 20;
      rows += ExpectSame(img, o, "subtract other channels");
      o = RowLineOptions{};
      o.smooth_kernel_px = 9;
      o.window_half_px = 6;
      o.u_begin = 100;
      o.u_end = 500;
      o.row_step = 3;
      rows += ExpectSame(img, o, "kernel 9, columns 100-500, every 3rd row");
    }
  }
  std::printf("virtual frames: %zu row centres identical\n", rows);
  EXPECT_GT(rows, 2000u);
}

TEST(FramesLineFinder, SameAsSmoothingEveryPixelOnAdversarialImages) {
  std::mt19937 rng(11);
  size_t rows = 0;
  for (int trial = 0; trial < 6; ++trial) {
    cv::Mat img(120, 97, CV_8UC3);
    // Noise around the threshold (many candidates, ties), plateaus, saturated rows, lines at
    // the first and last column, lines wider than the width limit.
    cv::randu(img, cv::Scalar::all(0), cv::Scalar::all(trial % 2 == 0 ? 60 : 255));
    for (int v = 0; v < img.rows; v += 7) img.row(v).setTo(cv::Scalar(0, 0, 255));
    for (int v = 3; v < img.rows; v += 11) {
      img.row(v).setTo(cv::Scalar(5, 5, 5));
      const int u = static_cast<int>(rng() % img.cols);
      for (int du = -2; du <= 2; ++du) {
        const int uu = std::clamp(u + du, 0, img.cols - 1);
        img.at<cv::Vec3b>(v, uu) = cv::Vec3b(10, 20, 200);
      }
    }
    for (int v = 5; v < img.rows; v += 13) {
      img.row(v).setTo(cv::Scalar(2, 2, 2));
      img.at<cv::Vec3b>(v, 0) = img.at<cv::Vec3b>(v, 1) = cv::Vec3b(0, 0, 240);
      img.at<cv::Vec3b>(v, img.cols - 1) = cv::Vec3b(0, 0, 240);
    }
    for (int v = 9; v < img.rows; v += 17) {
      img.row(v).setTo(cv::Scalar(1, 1, 1));
      for (int u = 30; u < 52; ++u) img.at<cv::Vec3b>(v, u) = cv::Vec3b(0, 0, 180);
    }
    RowLineOptions o;
    o.threshold = 30 + 7 * trial;
    rows += ExpectSame(img, o, "adversarial");
    o.subtract_other_channels = true;
    rows += ExpectSame(img, o, "adversarial, subtract");
    o.smooth_kernel_px = 1;
    rows += ExpectSame(img, o, "adversarial, no smoothing");
    o.smooth_kernel_px = 31;
    o.window_half_px = 30;
    o.max_line_width_px = 40;
    rows += ExpectSame(img, o, "adversarial, kernel 31");
  }
  std::printf("adversarial images: %zu row centres identical\n", rows);
  EXPECT_GT(rows, 500u);
}

TEST(FramesLineFinder, RowRangeRestrictsTheSearch) {
  cv::Mat img(50, 40, CV_8UC3, cv::Scalar(3, 3, 3));
  for (int v = 0; v < img.rows; ++v) img.at<cv::Vec3b>(v, 20) = cv::Vec3b(0, 0, 250);
  RowLineOptions o;
  o.v_begin = 10;
  o.v_end = 30;
  const auto c = ExtractRowCentres(img, o);
  ASSERT_EQ(c.size(), 20u);
  EXPECT_EQ(c.front().v, 10);
  EXPECT_EQ(c.back().v, 29);
  for (const auto& r : c) EXPECT_NEAR(r.u, 20.0, 1e-4);
  o.v_begin = -1;
  EXPECT_THROW(ExtractRowCentres(img, o), Error);
}

}  // namespace
}  // namespace lasersnap::turntable
