// Two lasers agree (issue 7, part 4): scanners with two lasers produce two offset surfaces when
// the planes or the axis are slightly off (or, FabScanPi, when each laser's turn starts at
// another table angle). MeasureSurfaceAgreement gives the point-to-surface distance between
// the two scans of the same object over their overlap; RefineTwoLasers solves a small
// regularised least-squares problem over that overlap (laser-1 plane, optionally its turn
// offset and the axis; laser 0 kept as the reference) and reports before / after.
// MeasureAgreement is the cruder cloud-to-cloud figure (nearest neighbours, local PCA planes).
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

// ---------------------------------------------------------------- surface agreement
// The surface of one laser's scan: the points of consecutive table positions stitched row by
// row into triangles (a ladder between neighbouring stripes: quad (k, v), (k, v+s), (k+1, v),
// (k+1, v+s) -> 2 triangles, s = the row step), triangles with an edge longer than max_edge_mm
// dropped. Vertex i is points[vertex_point[i]].
struct LadderMesh {
  std::vector<cv::Vec3f> vertices_mm;  // object frame
  std::vector<cv::Vec3i> triangles;
  std::vector<int> vertex_point;       // index into the ScanPoint list
};
LadderMesh BuildLadderMesh(const std::vector<ScanPoint>& points, double max_edge_mm);

struct SurfaceAgreementOptions {
  double max_distance_mm = 5.0;  // farther: not part of the overlap
  double max_edge_mm = 8.0;      // ladder triangles (FabScanPi: stripes 3.6 deg apart, ~4 mm at r 60)
  int max_points = 30000;        // query points per direction (evenly subsampled)
};

// Median point-to-surface distance between two scans of the same object, over their overlap:
// every point of a (subsampled) against the ladder mesh of b and vice versa; a point counts
// when the foot of its perpendicular falls inside a triangle of the other mesh within
// max_distance_mm (points beyond the other's border or across a gap are not in the overlap).
// Signed distances are positive on the camera side of the other surface (outside).
struct SurfaceAgreement {
  size_t pairs_ab = 0, pairs_ba = 0;  // points of a on b's surface, of b on a's
  double median_mm = 0.0;             // median |d| over both directions
  double median_ab_mm = 0.0, median_ba_mm = 0.0;
  double median_signed_ab_mm = 0.0;   // > 0: a lies outside b
  double rms_mm = 0.0, p90_mm = 0.0;  // over both directions
};
SurfaceAgreement MeasureSurfaceAgreement(const std::vector<ScanPoint>& a, const std::vector<ScanPoint>& b,
                                         const SurfaceAgreementOptions& options = {});

// Well-posed two-laser refinement: laser 0 is the reference; parameters are the laser-1 plane
// (normal 2, offset at the axis 1), optionally the axis direction (2) and point (2), and
// optionally a table-angle offset of the laser-1 frames (1; FabScanPi takes each laser in a
// separate turn; then the plane's turn about the axis is dropped: the same motion). Residuals: point-to-plane distances of each laser's points to the other's
// ladder triangles (both directions), re-matched every iteration, Huber-weighted (k = 1.5
// robust sigma), plus a Gaussian prior on every parameter (sigma_* below) so directions the
// overlap does not fix stay put. Gauss-Newton, Jacobian by central differences.
struct TwoLaserRefineOptions {
  // Off by default: on the virtual rig the overlap does not fix the axis direction (laser 0,
  // the reference, warps with it; a 0.15 deg error grew to 0.24 deg), and on the FabScanPi
  // data it moved 0.8 deg where the flat table allows ~0.1 (calib_refine_virtual_test).
  bool refine_axis_direction = false;
  bool refine_axis_point = false;
  bool refine_laser1_angle = false;
  int iterations = 8;               // re-matchings
  int max_points = 3000;            // residuals per direction
  double sigma_normal_mrad = 2.0;   // prior sigmas
  double sigma_offset_mm = 1.0;
  double sigma_axis_mrad = 2.0;
  double sigma_axis_point_mm = 1.0;
  double sigma_angle_deg = 2.0;
  // Start (and prior centre) of the laser-1 turn offset, e.g. from FindTurnOffset.
  double laser1_angle_start_deg = 0.0;
  SurfaceAgreementOptions agreement;
};

struct TwoLaserRefineResult {
  Rig rig;                             // refined laser_planes[1] and turntable
  double laser1_angle_offset_deg = 0;  // add to laser 1's table angles (refine_laser1_angle)
  SurfaceAgreement before, after;
  double plane_normal_change_deg = 0.0, plane_offset_change_at_axis_mm = 0.0;
  double axis_direction_change_deg = 0.0, axis_point_change_mm = 0.0;
  int iterations_run = 0;
};

// laser0_points / laser1_points: ProcessFrame output with `rig` (pixel, position, laser used to
// re-triangulate). Throws Error(kNothingToReconstruct) when the scans have too little overlap.
TwoLaserRefineResult RefineTwoLasers(const std::vector<ScanPoint>& laser0_points,
                                     const std::vector<ScanPoint>& laser1_points, const Rig& rig,
                                     bool undistort, const TwoLaserRefineOptions& options = {});

// Coarse search for the table-angle offset of the laser-1 turn against the laser-0 turn (a
// scanner without a home switch starts each turn wherever the table stands): every offset in
// [-180, 180) in step_deg steps is scored by the number of laser-1 points (evenly subsampled)
// within inlier_mm of the laser-0 ladder surface; the best is refined by a parabola through
// its neighbours' scores. Returns degrees to add to laser 1's table angles.
struct TurnOffsetSearch {
  double offset_deg = 0.0;
  size_t inliers = 0, inliers_at_zero = 0;
};
TurnOffsetSearch FindTurnOffset(const std::vector<ScanPoint>& laser0_points, const std::vector<ScanPoint>& laser1_points,
                                const Rig& rig, bool undistort, double step_deg = 4.0, double inlier_mm = 1.5,
                                int max_points = 3000);

// The points re-triangulated with another rig (same pixels and positions); angle_offset_deg
// is added to every point's table angle.
std::vector<ScanPoint> Retriangulate(const std::vector<ScanPoint>& points, const Rig& rig, bool undistort,
                                     double angle_offset_deg = 0.0);

}  // namespace lasersnap::turntable
