// Elevation angles of the raster generator from photos of a flat wall (paper section 3.2,
// second step; SPEC section 2).
//
// A wall parallel to the image plane at depth Z shows every laser plane as a straight horizontal
// line. Each line's height is measured sub-pixel over the whole image width (robust fit with
// outlier rejection, lens distortion removed), evaluated at the principal point column, and
// turned into an angle with the inverse of raster_geometry.h's RasterRowOnWallNormalized:
//   tan(theta) = (d - y_n Z) / (Z + a).
// The ruler path (no camera file): two ruler ticks of known spacing and the optical-axis row give
// the wall's scale, Y = (v - v_axis) * mm_per_px, and tan(theta) = (d - Y) / (Z + a).
// Two or more walls at different depths also give d and a (least squares), and the residual says
// how far the real generator is from one common axis.
//
// Stages, all plain functions with typed results (the GUI wizard draws WallLine::inliers_px,
// outliers_px, the fitted curve and residual_rms_px of each line):
//   FindWallLines(photo, camera)            -> WallLines
//   AnglesFromWall(lines, Z, d, a)          -> RasterCalibration (one wall, camera file)
//   AnglesFromRuler(lines, ruler, Z, d, a)  -> RasterCalibration (one wall, ruler scale)
//   FitRasterFromWalls({lines, Z}..., d, a) -> RasterCalibration (two or more walls)
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "lasersnap/core/reconstruction.h"
#include "lasersnap/core/rig.h"

namespace lasersnap::calib {

struct WallLineOptions {
  // Laser channel and smoothing kernel (of core's LineExtractionOptions; the rest of it is used
  // only with use_core_peak_finder).
  LineExtractionOptions extraction;
  // false: the wall peak finder below (FindWallPeaks); true: core's ExtractLinePeaks, whose
  // width and blob tests are tuned for objects and drop peaks between dense, speckled wall lines.
  bool use_core_peak_finder = false;
  // FindWallPeaks: a peak must rise this much (grey levels, unset = core's
  // EstimatePeakThreshold) above the lower valley within valley_window_px rows on each side.
  std::optional<double> threshold;
  int valley_window_px = 4;
  // Re-measure every peak by a least-squares Gaussian + constant fit to the raw laser channel
  // (+-2 rows): the core's log-parabola subtracts the valley between dense lines as background,
  // which biases it by up to 0.07 px depending on the sub-pixel phase, and on a wall every
  // column of a line has the same phase, so averaging does not remove it.
  bool refine_peaks = true;
  // Fit the luma (0.299 R + 0.587 G + 0.114 B) instead of the laser channel: JPEG stores chroma
  // at half the vertical resolution (4:2:0), which moves a red line by up to 0.1 px depending
  // on its row phase, while luma keeps full resolution.
  bool refine_on_luma = true;
  SegmentOptions segments;
  // A line must be seen over at least this fraction of the image width.
  double min_coverage_fraction = 0.25;
  // Robust fit of y_n(x_n) per line: polynomial degree (1 = straight line, allows a slightly
  // non-parallel wall) and outlier rejection at reject_sigma robust standard deviations.
  int fit_degree = 1;
  double reject_sigma = 3.0;
  int reject_iterations = 5;
  // Peaks closer than this (pixels) to the line's fit belong to it.
  double max_peak_distance_px = 2.0;
  // A laser line on a flat wall is straight: a cluster of peaks whose fit residual exceeds this
  // (pixels RMS) is noise or a reflection, not a line.
  double max_line_residual_px = 0.6;
  // A spacing between consecutive lines above gap_factor times the expected local spacing means
  // a line is missing.
  double gap_factor = 1.6;
  int min_lines = 3;               // fewer lines found = Error(kNothingToReconstruct)
  std::optional<int> expected_lines;  // when set, any other count is an error
  void Check() const;
};

// One laser line on the wall, in the "fit frame": normalized undistorted coordinates with a
// camera file, plain pixels on the ruler path (see FindWallLinesInPixels).
struct WallLine {
  int index = -1;                         // 0 = top-most
  std::vector<cv::Point2f> inliers_px;    // distorted pixel positions of the peaks used
  std::vector<cv::Point2f> outliers_px;   // peaks rejected by the robust fit
  // y = sum_k fit_coeffs[k] * ((x - fit_centre) / fit_scale)^k, x and y in the fit frame.
  std::vector<double> fit_coeffs;
  double fit_centre = 0.0, fit_scale = 1.0;
  double y_at_axis = 0.0;                 // fit evaluated at the axis column (fit frame)
  double v_at_axis_px = 0.0;              // the same as a distorted image row, pixels
  double residual_rms_px = 0.0;           // RMS distance of the inliers from the fit, pixels
  double coverage_fraction = 0.0;         // share of image columns with an inlier
  double EvaluateFit(double x) const;
};

struct WallLines {
  cv::Size image_size;
  bool normalized = true;   // fit frame: true = normalized undistorted, false = pixels
  double axis_x = 0.0;      // where lines are evaluated (fit frame): 0 or the axis column
  double fit_unit_px = 1.0; // pixels per fit-frame unit along y (fy when normalized, else 1)
  std::vector<WallLine> lines;  // top-most first
  int num_peaks = 0;
  int num_segments = 0;
  int num_dropped_clusters = 0;  // short clusters (noise, reflections) ignored
};

// Finds, orders and fits the laser lines of a wall photo (CV_8UC3 BGR, already rotated and of
// the camera's size). Throws Error(kBadInput) on size mismatch, Error(kNothingToReconstruct)
// when too few lines are found, when a line is missing (a gap in the spacing: the message names
// the rows between which it lies) or when expected_lines does not match.
WallLines FindWallLines(const cv::Mat& wall_bgr, const CameraIntrinsics& camera,
                        const WallLineOptions& options = {}, const std::string& what = "wall photo");

// Ruler path: no intrinsics; lines fitted in pixels and evaluated at axis_column_px.
WallLines FindWallLinesInPixels(const cv::Mat& wall_bgr, double axis_column_px,
                                const WallLineOptions& options = {},
                                const std::string& what = "wall photo");

// Peaks of a wall photo: in every column, vertical maxima of the smoothed laser channel that
// rise above the valleys on both sides (within valley_window_px rows) by the threshold. Unlike
// core's ExtractLinePeaks there is no width test: on a wall neighbouring lines raise the
// valleys, and nothing else is bright. LinePeak::width_px is left 0.
LinePeaks FindWallPeaks(const cv::Mat& wall_bgr, const WallLineOptions& options);

// The refinement of WallLineOptions::refine_peaks: replaces each peak's v by the centre of a
// Gaussian + constant fitted to rows v-2..v+2 of `channel` (or the luma) of wall_bgr; peaks
// whose fit fails keep their v. Returns the number of peaks refined.
int RefinePeakRows(const cv::Mat& wall_bgr, int channel, LinePeaks& peaks, bool use_luma = true);

// The same from already extracted peaks (for tests and the GUI).
WallLines FitWallLinesFromPeaks(const LinePeaks& peaks, const CameraIntrinsics& fit_camera,
                                bool normalized, double axis_x, const WallLineOptions& options,
                                const std::string& what);

// The user's ruler marks (paper section 3.2, "wall-ruler"): two tick rows of known spacing and
// the row where the optical axis meets the wall.
struct RulerMarks {
  double tick1_row_px = 0.0;
  double tick2_row_px = 0.0;
  double tick_spacing_mm = 0.0;   // real distance between the two ticks on the ruler
  double axis_row_px = 0.0;
  std::optional<double> axis_column_px;  // default: image centre (W-1)/2
  void Check() const;                    // throws Error(kUsage)
  double MmPerPixel() const { return tick_spacing_mm / std::abs(tick2_row_px - tick1_row_px); }
};

struct PlaneResult {
  double angle_deg = 0.0;
  double residual_rms_px = 0.0;   // line fit residual (one wall) / worst wall (several)
  // Several walls: distance (mm) of the common axis from this plane fitted alone.
  double axis_residual_mm = 0.0;
};

struct WallResult {
  double wall_distance_mm = 0.0;
  int num_lines = 0;
  double rms_fit_px = 0.0;        // several walls: RMS of the joint model's row residuals
};

struct RasterCalibration {
  RasterParams raster;                 // angles top-most first, d, a
  std::vector<PlaneResult> planes;     // per angle
  std::vector<WallResult> walls;
  bool fitted_baseline_offset = false;  // d and a fitted (two or more walls)
  // Several walls: RMS distance (mm) between the common axis and each plane fitted on its own,
  // how well the generator agrees with the paper's model of one common axis.
  double axis_rms_mm = 0.0;
  // Ruler path: the pinhole camera implied by the ruler (f = Z / mm_per_px, principal point at
  // the axis marks, no distortion), used to write a usable rig file.
  std::optional<CameraIntrinsics> ruler_camera;
};

// One wall, camera file path. wall_distance_mm is Z of the wall plane in the camera frame.
RasterCalibration AnglesFromWall(const WallLines& lines, double wall_distance_mm,
                                 double baseline_d_mm, double offset_a_mm);

// One wall, ruler path (lines from FindWallLinesInPixels with the same axis column).
RasterCalibration AnglesFromRuler(const WallLines& lines, const RulerMarks& ruler,
                                  double wall_distance_mm, double baseline_d_mm, double offset_a_mm);

struct WallObservation {
  WallLines lines;            // normalized (camera file path)
  double wall_distance_mm = 0.0;
};

// Two or more walls at different depths, all showing the same lines: fits every angle and d and
// a jointly (Gauss-Newton on the rows, started from the closed form of each plane's line
// Y = c_i - t_i Z), d_init/a_init only seed it. Throws Error(kNothingToReconstruct) when the
// walls show different numbers of lines, Error(kUsage) when fewer than two distinct depths.
RasterCalibration FitRasterFromWalls(const std::vector<WallObservation>& walls,
                                     double baseline_d_init_mm, double offset_a_init_mm);

// Text report: per line angle and residual, per wall summary, d, a and the axis agreement.
std::string FormatRasterCalibrationReport(const RasterCalibration& calibration);

}  // namespace lasersnap::calib
