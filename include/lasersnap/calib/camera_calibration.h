// Camera intrinsics from photos of a planar board (paper section 3.2, first step): checkerboard
// (OpenCV corner detection + sub-pixel refinement) or ChArUco (survives partial views),
// cv::calibrateCamera, per-image reprojection errors, iterative rejection of images that fit
// badly, and coverage of the image area by the corners so the user knows which photos to add.
//
// Every stage is a plain function with typed results, so the CLI (calibrate-camera) and the GUI
// wizard (which draws the detected corners, the per-image errors and the empty regions) call the
// same code:
//   DetectBoard(image)            -> BoardDetection   (corners in pixels, for drawing)
//   CalibrateCameraFromDetections -> CameraCalibration (intrinsics, per-image errors, rejections,
//                                                        per-corner residuals, coverage)
//   FormatCameraCalibrationReport -> the text report printed by the CLI.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "lasersnap/core/progress.h"
#include "lasersnap/core/rig.h"

namespace lasersnap::calib {

// True when this build has OpenCV's aruco module (ChArUco boards).
bool HaveCharucoSupport();

enum class BoardType { kCheckerboard, kCharuco };

// The printed calibration target. Board frame: origin at the first corner, x along a row, y
// along a column, z = 0 on the board, millimetres.
struct BoardSpec {
  BoardType type = BoardType::kCheckerboard;
  // Checkerboard: inner corners per row (cols) and per column (rows), OpenCV's patternSize.
  // ChArUco: squares per row (cols) and per column (rows), as cv::aruco::CharucoBoard::create;
  // the board then has (cols-1) x (rows-1) inner corners.
  int cols = 9;
  int rows = 6;
  double square_mm = 25.0;
  double marker_mm = 0.0;     // ChArUco marker side, mm (0 = 0.7 * square_mm)
  std::string dictionary = "DICT_4X4_50";  // ChArUco: a cv::aruco::PREDEFINED_DICTIONARY_NAME
  void Check() const;  // throws Error(kUsage)
  int NumCorners() const;  // inner corners of the whole board
  // All inner corners in the board frame (mm), index = ChArUco corner id / checkerboard order.
  std::vector<cv::Point3f> CornerPositionsMm() const;
};

// Parses "COLSxROWS" (e.g. "9x6"); throws Error(kUsage) naming `option`.
cv::Size ParseBoardSize(const std::string& text, const std::string& option);

// A ChArUco board image for printing or for the simulator: CV_8U, white = 255, exactly
// `pixels_per_square` pixels per square and no margin, so the board spans
// cols*square_mm x rows*square_mm. Throws Error(kUsage) when aruco is not available.
cv::Mat DrawCharucoBoard(const BoardSpec& board, int pixels_per_square);

// The board found in one photo.
struct BoardDetection {
  std::string name;          // file name or label, for reports
  cv::Size image_size;       // of the photo
  bool found = false;
  std::string failure;       // why not found (empty when found)
  std::vector<cv::Point2f> corners_px;      // #C sub-pixel corners, distorted pixels
  std::vector<cv::Point3f> corners_board_mm;  // #C matching board-frame positions
  std::vector<int> corner_ids;              // #C ChArUco ids (checkerboard: 0..C-1)
};

struct DetectionOptions {
  int subpix_window_px = 5;    // half size of cv::cornerSubPix's search window
  int min_charuco_corners = 8;  // fewer ChArUco corners than this = not found
  void Check() const;
};

// Finds the board in a BGR or grey photo (CV_8UC1/3). Never throws for "not found": sets
// found = false and failure.
BoardDetection DetectBoard(const cv::Mat& image, const BoardSpec& board,
                           const DetectionOptions& options = {}, const std::string& name = "");

struct CameraCalibrationOptions {
  // An image whose RMS reprojection error exceeds max(reject_factor * median, reject_floor_px)
  // is dropped and the camera recalibrated without it, until none is dropped.
  double reject_factor = 3.0;
  double reject_floor_px = 0.25;
  int min_images = 3;            // fewer usable images = Error(kNothingToReconstruct)
  bool fix_k3 = true;            // fit k1 k2 p1 p2 only (k3 overfits with few photos)
  bool fix_aspect_ratio = false;
  bool zero_tangential = false;
  int coverage_grid_cols = 8;    // coverage grid over the image area
  int coverage_grid_rows = 6;
  void Check() const;
};

// Per image, after the final calibration.
struct ImageCalibrationResult {
  std::string name;
  bool found = false;
  bool used = false;            // in the final calibration
  std::string status;           // "ok", "board not found: ...", "rejected: RMS 1.3 px > ..."
  double rms_px = 0.0;          // RMS reprojection error with the final intrinsics (found only)
  double max_px = 0.0;          // largest corner error
  int num_corners = 0;
  std::vector<cv::Point2f> corners_px;       // detected (for drawing)
  std::vector<cv::Point2f> reprojected_px;   // reprojected with the final intrinsics and pose
  cv::Vec3d rvec, tvec;                      // board_to_cam pose (Rodrigues, mm)
};

struct CoverageReport {
  int grid_cols = 0, grid_rows = 0;
  std::vector<int> corner_count;   // grid_rows x grid_cols, row-major: corners of used images
  double covered_percent = 0.0;    // cells holding at least one corner
  double hull_percent = 0.0;       // area of the convex hull of all corners / image area
  // Named image regions (3x3: "top-left", "top", ..., "bottom-right") without any corner.
  std::vector<std::string> empty_regions;
};

struct CameraCalibration {
  CameraIntrinsics camera;
  double rms_px = 0.0;   // RMS reprojection error over all corners of the used images
  int num_images_used = 0;
  int num_iterations = 0;          // calibrate / reject rounds
  std::vector<ImageCalibrationResult> images;  // one per detection, input order
  CoverageReport coverage;
  cv::Vec4d intrinsics_std_dev;    // standard deviations of fx, fy, cx, cy (pixels)
};

// Calibrates from the detections (all photos the same size). Throws Error(kBadInput) for mixed
// image sizes, Error(kNothingToReconstruct) when fewer than min_images boards were found.
CameraCalibration CalibrateCameraFromDetections(const std::vector<BoardDetection>& detections,
                                                const BoardSpec& board,
                                                const CameraCalibrationOptions& options = {},
                                                ProgressSink* progress = nullptr);

CoverageReport ComputeCoverage(const std::vector<std::vector<cv::Point2f>>& corners_per_image,
                               cv::Size image_size, int grid_cols, int grid_rows);

// Text report for the user: one line per photo (error, status), which photos to retake,
// coverage and the regions lacking corners, the intrinsics and the RMS error.
std::string FormatCameraCalibrationReport(const CameraCalibration& calibration);

}  // namespace lasersnap::calib
