#include "lasersnap/calib/camera_calibration.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <numeric>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "lasersnap/core/error.h"

#ifdef LASERSNAP_HAVE_ARUCO
#include <opencv2/aruco/charuco.hpp>
#endif

namespace lasersnap::calib {

namespace {

std::string Fixed(double value, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, value);
  return buf;
}

double Median(std::vector<double> values) {
  if (values.empty()) return 0.0;
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + static_cast<long>(mid), values.end());
  double m = values[mid];
  if (values.size() % 2 == 0) {
    m = 0.5 * (m + *std::max_element(values.begin(), values.begin() + static_cast<long>(mid)));
  }
  return m;
}

#ifdef LASERSNAP_HAVE_ARUCO
cv::Ptr<cv::aruco::Dictionary> DictionaryByName(const std::string& name) {
  static const std::map<std::string, int> kNames = {
      {"DICT_4X4_50", cv::aruco::DICT_4X4_50},       {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
      {"DICT_4X4_250", cv::aruco::DICT_4X4_250},     {"DICT_4X4_1000", cv::aruco::DICT_4X4_1000},
      {"DICT_5X5_50", cv::aruco::DICT_5X5_50},       {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
      {"DICT_5X5_250", cv::aruco::DICT_5X5_250},     {"DICT_5X5_1000", cv::aruco::DICT_5X5_1000},
      {"DICT_6X6_50", cv::aruco::DICT_6X6_50},       {"DICT_6X6_100", cv::aruco::DICT_6X6_100},
      {"DICT_6X6_250", cv::aruco::DICT_6X6_250},     {"DICT_6X6_1000", cv::aruco::DICT_6X6_1000},
      {"DICT_7X7_50", cv::aruco::DICT_7X7_50},       {"DICT_7X7_100", cv::aruco::DICT_7X7_100},
      {"DICT_7X7_250", cv::aruco::DICT_7X7_250},     {"DICT_7X7_1000", cv::aruco::DICT_7X7_1000},
      {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL}};
  const auto it = kNames.find(name);
  if (it == kNames.end()) {
    ThrowUsage("unknown ArUco dictionary '" + name + "' (use e.g. DICT_4X4_50, DICT_5X5_100, DICT_6X6_250)");
  }
  return cv::aruco::getPredefinedDictionary(it->second);
}

cv::Ptr<cv::aruco::CharucoBoard> MakeCharuco(const BoardSpec& board) {
  const double marker = board.marker_mm > 0.0 ? board.marker_mm : 0.7 * board.square_mm;
  return cv::aruco::CharucoBoard::create(board.cols, board.rows, static_cast<float>(board.square_mm),
                                         static_cast<float>(marker), DictionaryByName(board.dictionary));
}
#endif

}  // namespace

bool HaveCharucoSupport() {
#ifdef LASERSNAP_HAVE_ARUCO
  return true;
#else
  return false;
#endif
}

void BoardSpec::Check() const {
  const int min_size = type == BoardType::kCheckerboard ? 2 : 3;
  if (cols < min_size || rows < min_size) {
    ThrowUsage(std::string("--board: the board needs at least ") + std::to_string(min_size) + "x" +
               std::to_string(min_size) +
               (type == BoardType::kCheckerboard ? " inner corners" : " squares"));
  }
  if (cols > 200 || rows > 200) ThrowUsage("--board: implausibly many squares (over 200)");
  if (!(square_mm > 0.0) || !std::isfinite(square_mm)) {
    ThrowUsage("--square-mm: the square size must be a positive number of millimetres");
  }
  if (type == BoardType::kCharuco) {
    if (!HaveCharucoSupport()) ThrowUsage("--charuco: this build has no OpenCV aruco module");
    if (marker_mm < 0.0 || marker_mm >= square_mm) {
      ThrowUsage("--marker-mm: the marker must be smaller than the square");
    }
  }
}

int BoardSpec::NumCorners() const {
  return type == BoardType::kCheckerboard ? cols * rows : (cols - 1) * (rows - 1);
}

std::vector<cv::Point3f> BoardSpec::CornerPositionsMm() const {
  std::vector<cv::Point3f> corners;
  if (type == BoardType::kCheckerboard) {
    for (int r = 0; r < rows; ++r) {
      for (int c = 0; c < cols; ++c) {
        corners.emplace_back(static_cast<float>(c * square_mm), static_cast<float>(r * square_mm), 0.f);
      }
    }
    return corners;
  }
#ifdef LASERSNAP_HAVE_ARUCO
  return MakeCharuco(*this)->chessboardCorners;
#else
  ThrowUsage("ChArUco boards need OpenCV's aruco module, which this build lacks");
#endif
}

cv::Size ParseBoardSize(const std::string& text, const std::string& option) {
  const size_t x = text.find_first_of("xX");
  try {
    if (x == std::string::npos) throw std::invalid_argument("no x");
    size_t used1 = 0, used2 = 0;
    const std::string a = text.substr(0, x), b = text.substr(x + 1);
    const int cols = std::stoi(a, &used1), rows = std::stoi(b, &used2);
    if (used1 != a.size() || used2 != b.size() || cols <= 0 || rows <= 0) {
      throw std::invalid_argument("bad");
    }
    return {cols, rows};
  } catch (const std::exception&) {
    ThrowUsage(option + ": expected COLSxROWS such as 9x6, got '" + text + "'");
  }
}

cv::Mat DrawCharucoBoard(const BoardSpec& board, int pixels_per_square) {
  board.Check();
  if (board.type != BoardType::kCharuco) ThrowUsage("DrawCharucoBoard: not a ChArUco board");
#ifdef LASERSNAP_HAVE_ARUCO
  cv::Mat image;
  MakeCharuco(board)->draw(cv::Size(board.cols * pixels_per_square, board.rows * pixels_per_square),
                           image, 0, 1);
  return image;
#else
  (void)pixels_per_square;
  ThrowUsage("ChArUco boards need OpenCV's aruco module, which this build lacks");
#endif
}

void DetectionOptions::Check() const {
  if (subpix_window_px < 1 || subpix_window_px > 50) ThrowUsage("sub-pixel window must be 1-50 px");
  if (min_charuco_corners < 4) ThrowUsage("min_charuco_corners must be at least 4");
}

BoardDetection DetectBoard(const cv::Mat& image, const BoardSpec& board,
                           const DetectionOptions& options, const std::string& name) {
  board.Check();
  options.Check();
  BoardDetection det;
  det.name = name;
  det.image_size = image.size();
  if (image.empty()) {
    det.failure = "empty image";
    return det;
  }
  cv::Mat grey;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  } else {
    grey = image;
  }
  if (grey.depth() != CV_8U) {
    det.failure = "not an 8-bit image";
    return det;
  }

  if (board.type == BoardType::kCheckerboard) {
    const cv::Size pattern(board.cols, board.rows);
    std::vector<cv::Point2f> corners;
    bool found = cv::findChessboardCorners(
        grey, pattern, corners, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
    if (!found) {
      det.failure = "no " + std::to_string(board.cols) + "x" + std::to_string(board.rows) +
                    " checkerboard found (whole board visible? sharp? well lit?)";
      return det;
    }
    // Sub-pixel refinement with a window that stays inside one square.
    double min_spacing = 1e9;
    for (int r = 0; r < board.rows; ++r) {
      for (int c = 0; c + 1 < board.cols; ++c) {
        const cv::Point2f d = corners[r * board.cols + c + 1] - corners[r * board.cols + c];
        min_spacing = std::min(min_spacing, static_cast<double>(std::hypot(d.x, d.y)));
      }
    }
    const int win = std::clamp(static_cast<int>(0.4 * min_spacing), 2, options.subpix_window_px);
    cv::cornerSubPix(grey, corners, cv::Size(win, win), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 60, 1e-4));
    det.found = true;
    det.corners_px = corners;
    det.corners_board_mm = board.CornerPositionsMm();
    det.corner_ids.resize(corners.size());
    std::iota(det.corner_ids.begin(), det.corner_ids.end(), 0);
    return det;
  }

#ifdef LASERSNAP_HAVE_ARUCO
  const cv::Ptr<cv::aruco::CharucoBoard> charuco = MakeCharuco(board);
  std::vector<std::vector<cv::Point2f>> marker_corners;
  std::vector<int> marker_ids;
  cv::Ptr<cv::aruco::DetectorParameters> params = cv::aruco::DetectorParameters::create();
  cv::aruco::detectMarkers(grey, charuco->dictionary, marker_corners, marker_ids, params);
  if (marker_ids.empty()) {
    det.failure = "no ArUco markers of " + board.dictionary + " found";
    return det;
  }
  std::vector<cv::Point2f> corners;
  std::vector<int> ids;
  cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, grey, charuco, corners, ids);
  if (static_cast<int>(ids.size()) < options.min_charuco_corners) {
    det.failure = "only " + std::to_string(ids.size()) + " ChArUco corners found (need " +
                  std::to_string(options.min_charuco_corners) + ")";
    return det;
  }
  det.found = true;
  det.corners_px = corners;
  det.corner_ids = ids;
  for (int id : ids) det.corners_board_mm.push_back(charuco->chessboardCorners[static_cast<size_t>(id)]);
  return det;
#else
  det.failure = "ChArUco detection needs OpenCV's aruco module";
  return det;
#endif
}

void CameraCalibrationOptions::Check() const {
  if (!(reject_factor > 1.0)) ThrowUsage("reject factor must be above 1");
  if (!(reject_floor_px >= 0.0)) ThrowUsage("reject floor must be non-negative");
  if (min_images < 2) ThrowUsage("at least two images are needed to calibrate");
  if (coverage_grid_cols < 1 || coverage_grid_rows < 1) ThrowUsage("coverage grid must be positive");
}

CoverageReport ComputeCoverage(const std::vector<std::vector<cv::Point2f>>& corners_per_image,
                               cv::Size image_size, int grid_cols, int grid_rows) {
  CoverageReport report;
  report.grid_cols = grid_cols;
  report.grid_rows = grid_rows;
  report.corner_count.assign(static_cast<size_t>(grid_cols * grid_rows), 0);
  int regions[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
  std::vector<cv::Point2f> all;
  for (const auto& corners : corners_per_image) {
    for (const cv::Point2f& p : corners) {
      if (p.x < -0.5f || p.y < -0.5f || p.x >= image_size.width - 0.5f || p.y >= image_size.height - 0.5f) continue;
      const double fx = (p.x + 0.5) / image_size.width, fy = (p.y + 0.5) / image_size.height;
      const int gx = std::min(grid_cols - 1, static_cast<int>(fx * grid_cols));
      const int gy = std::min(grid_rows - 1, static_cast<int>(fy * grid_rows));
      ++report.corner_count[static_cast<size_t>(gy * grid_cols + gx)];
      ++regions[std::min(2, static_cast<int>(fy * 3))][std::min(2, static_cast<int>(fx * 3))];
      all.push_back(p);
    }
  }
  const int covered = static_cast<int>(std::count_if(report.corner_count.begin(), report.corner_count.end(),
                                                     [](int c) { return c > 0; }));
  report.covered_percent = 100.0 * covered / (grid_cols * grid_rows);
  if (all.size() >= 3) {
    std::vector<cv::Point2f> hull;
    cv::convexHull(all, hull);
    report.hull_percent = 100.0 * cv::contourArea(hull) / (static_cast<double>(image_size.area()));
  }
  static const char* kNames[3][3] = {{"top-left", "top", "top-right"},
                                     {"left", "centre", "right"},
                                     {"bottom-left", "bottom", "bottom-right"}};
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      if (regions[r][c] == 0) report.empty_regions.emplace_back(kNames[r][c]);
    }
  }
  return report;
}

CameraCalibration CalibrateCameraFromDetections(const std::vector<BoardDetection>& detections,
                                                const BoardSpec& board,
                                                const CameraCalibrationOptions& options,
                                                ProgressSink* progress) {
  board.Check();
  options.Check();
  CameraCalibration result;
  result.images.resize(detections.size());
  cv::Size image_size;
  std::vector<size_t> candidates;
  for (size_t i = 0; i < detections.size(); ++i) {
    const BoardDetection& d = detections[i];
    ImageCalibrationResult& img = result.images[i];
    img.name = d.name;
    img.found = d.found;
    img.num_corners = static_cast<int>(d.corners_px.size());
    img.corners_px = d.corners_px;
    if (!d.found) {
      img.status = "board not found: " + d.failure;
      continue;
    }
    if (d.corners_px.size() != d.corners_board_mm.size() || d.corners_px.size() < 4) {
      img.found = false;
      img.status = "board not found: too few corners";
      continue;
    }
    if (image_size.area() == 0) image_size = d.image_size;
    if (d.image_size != image_size) {
      ThrowBadInput(d.name + ": image is " + std::to_string(d.image_size.width) + "x" +
                    std::to_string(d.image_size.height) + " but the first photo is " +
                    std::to_string(image_size.width) + "x" + std::to_string(image_size.height) +
                    "; calibrate photos of one size (one camera setting) at a time");
    }
    candidates.push_back(i);
  }
  if (static_cast<int>(candidates.size()) < options.min_images) {
    ThrowNothingToReconstruct("the board was found in " + std::to_string(candidates.size()) + " of " +
                              std::to_string(detections.size()) + " photos; at least " +
                              std::to_string(options.min_images) +
                              " are needed (check --board and --square-mm, take sharper photos)");
  }

  int flags = 0;
  if (options.fix_k3) flags |= cv::CALIB_FIX_K3;
  if (options.fix_aspect_ratio) flags |= cv::CALIB_FIX_ASPECT_RATIO;
  if (options.zero_tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;

  std::vector<size_t> used = candidates;
  cv::Mat k, dist;
  std::vector<cv::Mat> rvecs, tvecs;
  cv::Mat std_intr, std_extr, per_view;
  std::vector<double> rms_per_used;
  for (int iteration = 1;; ++iteration) {
    ReportProgress(progress, std::min(0.9, 0.1 * iteration), "calibrate");
    std::vector<std::vector<cv::Point3f>> object_points;
    std::vector<std::vector<cv::Point2f>> image_points;
    for (size_t i : used) {
      object_points.push_back(detections[i].corners_board_mm);
      image_points.push_back(detections[i].corners_px);
    }
    k = cv::Mat();
    dist = cv::Mat();
    cv::calibrateCamera(object_points, image_points, image_size, k, dist, rvecs, tvecs, std_intr,
                        std_extr, per_view, flags,
                        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-12));
    result.num_iterations = iteration;
    rms_per_used.assign(used.size(), 0.0);
    for (size_t j = 0; j < used.size(); ++j) {
      std::vector<cv::Point2f> projected;
      cv::projectPoints(object_points[j], rvecs[j], tvecs[j], k, dist, projected);
      double sum = 0.0;
      for (size_t c = 0; c < projected.size(); ++c) {
        const cv::Point2f e = projected[c] - image_points[j][c];
        sum += e.dot(e);
      }
      rms_per_used[j] = std::sqrt(sum / static_cast<double>(projected.size()));
    }
    const double threshold = std::max(options.reject_factor * Median(rms_per_used), options.reject_floor_px);
    std::vector<size_t> keep;
    for (size_t j = 0; j < used.size(); ++j) {
      if (rms_per_used[j] <= threshold) keep.push_back(used[j]);
    }
    if (keep.size() == used.size() || static_cast<int>(keep.size()) < options.min_images) break;
    for (size_t j = 0; j < used.size(); ++j) {
      if (rms_per_used[j] > threshold) {
        result.images[used[j]].status = "rejected: RMS " + Fixed(rms_per_used[j], 2) + " px > " +
                                        Fixed(threshold, 2) + " px (" +
                                        Fixed(options.reject_factor, 1) +
                                        " x median); board moved, blurred or bent?";
      }
    }
    used = keep;
  }

  result.camera.image_width = image_size.width;
  result.camera.image_height = image_size.height;
  result.camera.camera_matrix = cv::Matx33d(k);
  result.camera.distortion.assign(dist.begin<double>(), dist.end<double>());
  if (result.camera.distortion.size() < 5) result.camera.distortion.resize(5, 0.0);
  for (int i = 0; i < 4; ++i) result.intrinsics_std_dev[i] = std_intr.at<double>(i);
  result.num_images_used = static_cast<int>(used.size());

  // Final errors of every found image: used ones with their pose, rejected ones with a pose
  // solved against the final intrinsics.
  double total_sq = 0.0;
  size_t total_n = 0;
  std::vector<std::vector<cv::Point2f>> used_corners;
  for (size_t i : candidates) {
    ImageCalibrationResult& img = result.images[i];
    const BoardDetection& d = detections[i];
    const auto it = std::find(used.begin(), used.end(), i);
    cv::Mat rvec, tvec;
    if (it != used.end()) {
      const size_t j = static_cast<size_t>(it - used.begin());
      rvec = rvecs[j];
      tvec = tvecs[j];
      img.used = true;
      img.status = "ok";
      used_corners.push_back(d.corners_px);
    } else {
      cv::solvePnP(d.corners_board_mm, d.corners_px, k, dist, rvec, tvec);
    }
    cv::projectPoints(d.corners_board_mm, rvec, tvec, k, dist, img.reprojected_px);
    double sum = 0.0, worst = 0.0;
    for (size_t c = 0; c < d.corners_px.size(); ++c) {
      const cv::Point2f e = img.reprojected_px[c] - d.corners_px[c];
      sum += e.dot(e);
      worst = std::max(worst, std::sqrt(static_cast<double>(e.dot(e))));
    }
    img.rms_px = std::sqrt(sum / static_cast<double>(d.corners_px.size()));
    img.max_px = worst;
    img.rvec = cv::Vec3d(rvec.reshape(1, 3));
    img.tvec = cv::Vec3d(tvec.reshape(1, 3));
    if (img.used) {
      total_sq += sum;
      total_n += d.corners_px.size();
    }
  }
  result.rms_px = std::sqrt(total_sq / static_cast<double>(std::max<size_t>(1, total_n)));
  result.coverage = ComputeCoverage(used_corners, image_size, options.coverage_grid_cols,
                                    options.coverage_grid_rows);
  ReportProgress(progress, 1.0, "calibrate");
  return result;
}

std::string FormatCameraCalibrationReport(const CameraCalibration& cal) {
  std::ostringstream out;
  out << "camera calibration: " << cal.num_images_used << " of " << cal.images.size()
      << " photos used, RMS reprojection error " << Fixed(cal.rms_px, 3) << " px\n";
  out << "per photo (RMS / max reprojection error, corners, status):\n";
  std::vector<const ImageCalibrationResult*> retake;
  for (const ImageCalibrationResult& img : cal.images) {
    out << "  " << img.name << ": ";
    if (img.found) {
      out << Fixed(img.rms_px, 3) << " / " << Fixed(img.max_px, 3) << " px, " << img.num_corners
          << " corners, ";
    }
    out << img.status << "\n";
    if (!img.used) retake.push_back(&img);
  }
  if (retake.empty()) {
    out << "retake: none\n";
  } else {
    out << "retake (or delete) these photos:";
    for (const auto* img : retake) out << " " << img->name;
    out << "\n";
  }
  const CoverageReport& cov = cal.coverage;
  out << "coverage: corners fall in " << Fixed(cov.covered_percent, 0) << " % of the cells of a "
      << cov.grid_cols << "x" << cov.grid_rows << " grid over the image; their convex hull covers "
      << Fixed(cov.hull_percent, 0) << " % of the image area\n";
  if (cov.empty_regions.empty()) {
    out << "  every region of the image (3x3) holds corners\n";
  } else {
    out << "  no corners in:";
    for (const std::string& r : cov.empty_regions) out << " " << r;
    out << "; add photos with the board in those regions (and tilted) for a reliable distortion fit\n";
  }
  const CameraIntrinsics& c = cal.camera;
  out << "image " << c.image_width << "x" << c.image_height << "\n";
  out << "fx " << Fixed(c.fx(), 2) << " +- " << Fixed(cal.intrinsics_std_dev[0], 2) << "  fy "
      << Fixed(c.fy(), 2) << " +- " << Fixed(cal.intrinsics_std_dev[1], 2) << "  cx "
      << Fixed(c.cx(), 2) << " +- " << Fixed(cal.intrinsics_std_dev[2], 2) << "  cy "
      << Fixed(c.cy(), 2) << " +- " << Fixed(cal.intrinsics_std_dev[3], 2) << " px\n";
  out << "distortion (k1 k2 p1 p2 k3):";
  for (double v : c.distortion) out << " " << Fixed(v, 5);
  out << "\n";
  if (cal.rms_px > 0.5) {
    out << "warning: RMS above 0.5 px: check that the board is flat and the photos are sharp\n";
  }
  if (cal.num_images_used < 10) {
    out << "hint: 10-20 photos at varied tilts give steadier intrinsics\n";
  }
  return out.str();
}

}  // namespace lasersnap::calib
