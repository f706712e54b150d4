// Elevation angles from simulated wall photos (issue 4): the virtual rig renders the flat wall with
// the 60 laser lines and a ruler; calibration must give back the rig's angles.
#include <chrono>
#include <cstdio>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "lasersnap/calib/raster_calibration.h"
#include "lasersnap/core/error.h"
#include "lasersnap/core/raster_geometry.h"
#include "lasersnap/sim/calib_targets.h"

namespace lasersnap {
namespace {

double MaxAngleErrorDeg(const std::vector<double>& got, const std::vector<double>& truth, int* worst_index) {
  double worst = 0.0;
  for (size_t i = 0; i < got.size() && i < truth.size(); ++i) {
    const double e = std::abs(got[i] - truth[i]);
    if (e > worst) {
      worst = e;
      if (worst_index) *worst_index = static_cast<int>(i);
    }
  }
  return worst;
}

const std::vector<double> kMildDistortion = {-0.09, 0.12, 0.0006, -0.0004, 0.0};

sim::WallPhoto Render(const Rig& rig, double z, unsigned seed, const std::vector<double>& distortion = {}) {
  sim::ImagingOptions opt = sim::RealisticImaging();
  opt.seed = seed;
  opt.distortion = distortion;
  return sim::RenderWallPhoto(rig, z, opt);
}

// The ruler path's marks as a user would click them: two ticks far apart (ticks every 10 mm)
// and the optical axis (here: exactly where they are).
calib::RulerMarks MarksOf(const sim::WallPhoto& photo, const CameraIntrinsics& camera) {
  calib::RulerMarks marks;
  const size_t k1 = 1, k2 = photo.tick_rows_px.size() - 2;
  marks.tick1_row_px = photo.tick_rows_px[k1];
  marks.tick2_row_px = photo.tick_rows_px[k2];
  marks.tick_spacing_mm = static_cast<double>(k2 - k1) * 10.0;
  marks.axis_row_px = camera.cy();
  marks.axis_column_px = camera.cx();
  return marks;
}

TEST(RasterCalibration, OneWallEveryAngleWithin5Millidegrees) {
  const Rig truth = MakePrototypeRig();
  for (double z : {400.0, 450.0, 500.0}) {
    for (bool distorted : {false, true}) {
      const auto t0 = std::chrono::steady_clock::now();
      const sim::WallPhoto photo = Render(truth, z, static_cast<unsigned>(z) + distorted,
                                          distorted ? kMildDistortion : std::vector<double>{});
      const double render_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      // The camera file the user has: the true intrinsics (with distortion when rendered so).
      const CameraIntrinsics& camera = photo.shot.rig.camera;
      ASSERT_EQ(camera.HasDistortion(), distorted);
      const calib::WallLines lines = calib::FindWallLines(photo.shot.laser_bgr, camera);
      ASSERT_EQ(lines.lines.size(), truth.raster->elevation_angles_deg.size());
      const calib::RasterCalibration cal =
          calib::AnglesFromWall(lines, z, truth.raster->baseline_d_mm, truth.raster->offset_a_mm);
      int worst_i = -1;
      const double worst =
          MaxAngleErrorDeg(cal.raster.elevation_angles_deg, truth.raster->elevation_angles_deg, &worst_i);
      double worst_row = 0.0, worst_resid = 0.0;
      for (size_t i = 0; i < lines.lines.size(); ++i) {
        worst_row = std::max(worst_row, std::abs(lines.lines[i].v_at_axis_px - photo.line_rows_at_axis_px[i]));
        worst_resid = std::max(worst_resid, lines.lines[i].residual_rms_px);
      }
      std::printf("[calib] wall %.0f mm%s: worst angle error %.5f deg (line %d), worst row error %.4f px, "
                  "worst line residual %.3f px, render %.1f s\n",
                  z, distorted ? " distorted" : "", worst, worst_i, worst_row, worst_resid, render_s);
      EXPECT_LT(worst, 0.005) << "wall " << z << (distorted ? " distorted" : "");
      // The report lists every line.
      const std::string report = calib::FormatRasterCalibrationReport(cal);
      EXPECT_NE(report.find("  59  "), std::string::npos);
    }
  }
}

TEST(RasterCalibration, RulerPathWithoutCameraFile) {
  const Rig truth = MakePrototypeRig();
  const double z = 450.0;
  const sim::WallPhoto photo = Render(truth, z, 11);
  ASSERT_GE(photo.tick_rows_px.size(), 10u);
  calib::RulerMarks marks = MarksOf(photo, truth.camera);
  const calib::WallLines lines = calib::FindWallLinesInPixels(photo.shot.laser_bgr, *marks.axis_column_px);
  ASSERT_EQ(lines.lines.size(), 60u);
  const calib::RasterCalibration cal = calib::AnglesFromRuler(lines, marks, z, 105.0, 0.0);
  const double worst = MaxAngleErrorDeg(cal.raster.elevation_angles_deg, truth.raster->elevation_angles_deg, nullptr);
  ASSERT_TRUE(cal.ruler_camera);
  std::printf("[calib] ruler path at %.0f mm: worst angle error %.5f deg, focal from ruler %.2f px (true %.2f)\n", z,
              worst, cal.ruler_camera->fx(), truth.camera.fx());
  EXPECT_LT(worst, 0.005);
  EXPECT_NEAR(cal.ruler_camera->fx(), truth.camera.fx(), 0.002 * truth.camera.fx());
  // Ticks marked a pixel off still give usable angles (a user clicking whole pixels).
  marks.tick1_row_px = std::round(marks.tick1_row_px);
  marks.tick2_row_px = std::round(marks.tick2_row_px);
  const calib::RasterCalibration rough = calib::AnglesFromRuler(lines, marks, z, 105.0, 0.0);
  EXPECT_LT(MaxAngleErrorDeg(rough.raster.elevation_angles_deg, truth.raster->elevation_angles_deg, nullptr), 0.05);
}

TEST(RasterCalibration, TwoWallsRecoverBaselineAndOffset) {
  Rig truth = MakePrototypeRig();
  truth.raster->offset_a_mm = 8.0;  // a generator mounted behind the lens: must be found
  std::vector<calib::WallObservation> walls;
  for (double z : {420.0, 490.0}) {
    const sim::WallPhoto photo = Render(truth, z, static_cast<unsigned>(z), kMildDistortion);
    calib::WallObservation obs;
    obs.lines = calib::FindWallLines(photo.shot.laser_bgr, photo.shot.rig.camera);
    obs.wall_distance_mm = z;
    walls.push_back(obs);
  }
  // Seeded with the nominal (wrong) values a user would type.
  const calib::RasterCalibration cal = calib::FitRasterFromWalls(walls, 100.0, 0.0);
  const double worst = MaxAngleErrorDeg(cal.raster.elevation_angles_deg, truth.raster->elevation_angles_deg, nullptr);
  std::printf("[calib] two walls: d %.3f mm (true %.1f), a %.3f mm (true %.1f), worst angle error %.5f deg, "
              "axis RMS %.3f mm\n",
              cal.raster.baseline_d_mm, truth.raster->baseline_d_mm, cal.raster.offset_a_mm, truth.raster->offset_a_mm,
              worst, cal.axis_rms_mm);
  EXPECT_TRUE(cal.fitted_baseline_offset);
  EXPECT_NEAR(cal.raster.baseline_d_mm, truth.raster->baseline_d_mm, 0.5);
  EXPECT_NEAR(cal.raster.offset_a_mm, truth.raster->offset_a_mm, 0.5);
  EXPECT_LT(worst, 0.01);
  // The simulated generator has one common axis: the planes agree with it to a fraction of a mm.
  EXPECT_LT(cal.axis_rms_mm, 0.3);
  ASSERT_EQ(cal.walls.size(), 2u);
  EXPECT_LT(cal.walls[0].rms_fit_px, 0.1);
}

TEST(RasterCalibration, AxisResidualSeesPlanesOffTheCommonAxis) {
  // Exact synthetic rows (no rendering): shift plane 10's source by 2 mm; the fit must flag it.
  const Rig rig = MakePrototypeRig();
  const RasterParams& r = *rig.raster;
  std::vector<calib::WallObservation> walls;
  for (double z : {400.0, 500.0}) {
    calib::WallObservation obs;
    obs.wall_distance_mm = z;
    obs.lines.fit_unit_px = rig.camera.fy();
    for (size_t i = 0; i < r.elevation_angles_deg.size(); ++i) {
      const double d = r.baseline_d_mm + (i == 10 ? 2.0 : 0.0);
      calib::WallLine line;
      line.y_at_axis = RasterRowOnWallNormalized(r.elevation_angles_deg[i] * CV_PI / 180.0, z, d, r.offset_a_mm);
      obs.lines.lines.push_back(line);
    }
    walls.push_back(obs);
  }
  const calib::RasterCalibration cal = calib::FitRasterFromWalls(walls, 105.0, 0.0);
  size_t worst = 0;
  for (size_t i = 0; i < cal.planes.size(); ++i) {
    if (std::abs(cal.planes[i].axis_residual_mm) > std::abs(cal.planes[worst].axis_residual_mm)) worst = i;
  }
  EXPECT_EQ(worst, 10u);
  EXPECT_GT(std::abs(cal.planes[10].axis_residual_mm), 1.5);
  EXPECT_GT(cal.axis_rms_mm, 0.2);
}

TEST(RasterCalibration, MissingLineIsReported) {
  Rig rig = MakePrototypeRig();
  rig.raster->elevation_angles_deg.erase(rig.raster->elevation_angles_deg.begin() + 23);
  const sim::WallPhoto photo = Render(rig, 450.0, 5);
  try {
    calib::FindWallLines(photo.shot.laser_bgr, photo.shot.rig.camera);
    FAIL() << "expected a missing-line error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kNothingToReconstruct);
    EXPECT_NE(std::string(e.what()).find("missing between lines 22 and 23"), std::string::npos) << e.what();
  }
}

TEST(RasterCalibration, TooFewLinesAndWrongCountAreReported) {
  Rig rig = MakePrototypeRig();
  rig.raster->elevation_angles_deg = {rig.raster->elevation_angles_deg[10], rig.raster->elevation_angles_deg[40]};
  const sim::WallPhoto photo = Render(rig, 450.0, 6);
  try {
    calib::FindWallLines(photo.shot.laser_bgr, photo.shot.rig.camera);
    FAIL() << "expected a too-few-lines error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kNothingToReconstruct);
    EXPECT_NE(std::string(e.what()).find("found 2 laser line"), std::string::npos) << e.what();
  }
  const Rig full = MakePrototypeRig();
  const sim::WallPhoto photo60 = Render(full, 450.0, 7);
  calib::WallLineOptions options;
  options.expected_lines = 61;
  EXPECT_THROW(calib::FindWallLines(photo60.shot.laser_bgr, photo60.shot.rig.camera, options), Error);
}

TEST(RasterCalibration, ACamerasFullSizeWallPhotoIsMeasuredShrunk) {
  // A 12 MP camera's wall photo (4000x3000 px): lines 14 px wide, 30 px apart. The wall finder's
  // pixel settings (the valleys' window, the 3-pixel Gaussian) hold to 1600 px; at 1920 px a
  // line went missing and at 2560 px none was found. Wider photos are measured shrunk by a
  // whole factor (here 3) and the lines mapped back to the photo's pixels.
  const Rig truth = MakePrototypeRig(4000);
  sim::ImagingOptions opt = sim::RealisticImaging();
  opt.supersample = 1;
  opt.seed = 4;
  opt.distortion = kMildDistortion;
  const double z = 450.0;
  const sim::WallPhoto photo = sim::RenderWallPhoto(truth, z, opt);
  const calib::WallLines lines = calib::FindWallLines(photo.shot.laser_bgr, photo.shot.rig.camera);
  ASSERT_EQ(lines.lines.size(), 60u);
  EXPECT_EQ(lines.image_size, cv::Size(4000, 3000));
  EXPECT_NEAR(lines.fit_unit_px, photo.shot.rig.camera.fy(), 1e-6);
  double worst_row = 0.0, widest = 0.0;
  for (size_t i = 0; i < lines.lines.size(); ++i) {
    worst_row = std::max(worst_row, std::abs(lines.lines[i].v_at_axis_px - photo.line_rows_at_axis_px[i]));
    for (const cv::Point2f& p : lines.lines[i].inliers_px) widest = std::max(widest, static_cast<double>(p.x));
  }
  EXPECT_LT(worst_row, 0.5);  // rows of the 4000x3000 photo
  EXPECT_GT(widest, 3900.0);
  const calib::RasterCalibration cal = calib::AnglesFromWall(lines, z, 105.0, 0.0);
  const double worst = MaxAngleErrorDeg(cal.raster.elevation_angles_deg, truth.raster->elevation_angles_deg, nullptr);
  EXPECT_LT(worst, 0.005);
  // The ruler path (a lens without distortion): marks and the fitted camera in the photo's pixels.
  opt.distortion.clear();
  const sim::WallPhoto plain = sim::RenderWallPhoto(truth, z, opt);
  const calib::RulerMarks marks = MarksOf(plain, truth.camera);
  const calib::WallLines ruler_lines = calib::FindWallLinesInPixels(plain.shot.laser_bgr, *marks.axis_column_px);
  ASSERT_EQ(ruler_lines.lines.size(), 60u);
  const calib::RasterCalibration ruler = calib::AnglesFromRuler(ruler_lines, marks, z, 105.0, 0.0);
  ASSERT_TRUE(ruler.ruler_camera);
  EXPECT_LT(MaxAngleErrorDeg(ruler.raster.elevation_angles_deg, truth.raster->elevation_angles_deg, nullptr), 0.005);
  EXPECT_NEAR(ruler.ruler_camera->fx(), truth.camera.fx(), 0.002 * truth.camera.fx());
  EXPECT_EQ(ruler.ruler_camera->image_width, 4000);
  std::printf("[calib] 4000x3000 wall: worst angle error %.5f deg, worst row error %.3f px; ruler path focal %.1f px "
              "(true %.1f)\n", worst, worst_row, ruler.ruler_camera->fx(), truth.camera.fx());
}

TEST(RasterCalibration, SizeMismatchIsBadInput) {
  const Rig rig = MakePrototypeRig();
  cv::Mat big(600, 800, CV_8UC3, cv::Scalar(0, 0, 0));
  try {
    calib::FindWallLines(big, rig.camera);
    FAIL() << "expected a size mismatch";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("800x600"), std::string::npos);
  }
}

}  // namespace
}  // namespace lasersnap
