// Two lasers agree (issue 7, part 4): scanners with two lasers produce two offset surfaces when
// the planes or the axis are slightly off. MeasureAgreement gives the distance between the two
// clouds of the same object; RefineTwoLaserAgreement solves a small least-squares problem over
// their overlap (laser-1 plane and the turntable axis, laser 0 kept as the reference) that
// makes them agree, and reports before / after.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "lasersnap/core/rig.h"
#include "lasersnap/turntable/frame_processing.h"

namespace lasersnap::turntable {

struct AgreementStats {
  size_t pairs = 0;                     // points of either cloud with a partner within reach
  double median_nn_mm = 0.0;            // median nearest-neighbour distance (both directions)
  double median_point_to_surface_mm = 0.0;  // median |distance| to the other cloud's local
                                        // PCA plane (20 neighbours, not collinear), both ways
  double rms_point_to_surface_mm = 0.0; // RMS of the same (pairs within reach)
};

// Points of a and b (object frame, mm). Pairs farther apart than max_distance_mm are not part
// of the overlap and are ignored.
AgreementStats MeasureAgreement(const std::vector<cv::Vec3f>& a_mm, const std::vector<cv::Vec3f>& b_mm,
                                double max_distance_mm = 5.0);

struct RefinementOptions {
  int max_points = 4000;       // residuals sampled from the overlap
  int icp_iterations = 8;      // correspondence updates
  double max_distance_mm = 4.0;
  bool refine_axis = true;     // axis direction (2) and position (2) besides the laser-1 plane (3)
  // Pull toward the start, in residual mm^2 per (mm or mrad)^2 of change: the overlap alone
  // does not fix every combination of plane and axis (both clouds may warp together).
  double prior_weight = 0.01;
};

struct RefinementResult {
  Rig rig;  // refined laser_planes[reference_laser ^ 1] and turntable
  AgreementStats before, after;
  double plane_normal_change_deg = 0.0, plane_offset_change_mm = 0.0;
  double axis_direction_change_deg = 0.0, axis_point_change_mm = 0.0;
};

// a: points of laser 0 (the reference), b: points of laser 1, as ProcessFrame made them with
// `rig` (their pixel, frame and laser fields are used to re-triangulate). undistort as used.
RefinementResult RefineTwoLaserAgreement(const std::vector<ScanPoint>& laser0_points,
                                         const std::vector<ScanPoint>& laser1_points, const Rig& rig,
                                         bool undistort, const RefinementOptions& options = {});

}  // namespace lasersnap::turntable
