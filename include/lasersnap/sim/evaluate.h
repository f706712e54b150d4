// Accuracy and coverage of a reconstruction against the analytic ground truth of the virtual
// rig (issue 2, part 4). Used by the reconstruction tests and benchmarks.
#pragma once

#include <cstddef>
#include <vector>

#include <opencv2/core.hpp>

#include "lasersnap/core/mesh.h"
#include "lasersnap/core/rig.h"
#include "lasersnap/sim/raster_render.h"
#include "lasersnap/sim/scene.h"

namespace lasersnap::sim {

struct PointErrorStats {
  size_t count = 0;               // points evaluated (hits + misses; background skipped)
  double rms_mm = 0.0;            // over the points whose ray hits the scene
  double median_mm = 0.0;         // over the points whose ray hits the scene
  double max_mm = 0.0;            // over the points whose ray hits the scene
  size_t num_over_threshold = 0;  // error > threshold, plus every miss
  double fraction_over_threshold = 0.0;  // num_over_threshold / count (0 when count == 0)
  size_t num_missed = 0;          // rays through the point that hit nothing (outliers)
  size_t num_background = 0;      // skipped because the ray's first hit is not the object
  double rms_inliers_mm = 0.0;    // rms over the points with error <= threshold
};

// Error of each reconstructed point (camera frame, mm): the distance along its camera ray (from
// the optical centre through the point) between the point and the first true surface hit,
// |‖p‖ - t_hit| with a unit ray. A ray that misses the scene counts as an outlier. With
// object_only, points whose true hit is on the background (Scene::IsObject false) are not
// counted (num_background). Points at the origin or with non-finite coordinates count as misses.
PointErrorStats EvaluatePointsAgainstScene(const std::vector<cv::Vec3f>& points_in_cam_mm,
                                           const Scene& scene, double outlier_threshold_mm = 4.0,
                                           bool object_only = true);

// Id (index into rig.raster->elevation_angles_deg, top-most first) of the plane nearest in
// elevation angle (ElevationOfPointRad, SPEC section 2) to a camera-frame point (mm).
// Throws Error(kUsage) when the rig has no raster.
int TrueLineIdAtPoint(const cv::Vec3d& point_in_cam_mm, const Rig& rig);

// Fraction of the object pixels that lie, in their column, between the top-most and the
// bottom-most pixel lit by a laser line on the object (ground truth shot.line_id), and that are
// covered by the mesh: its faces projected with rig.camera (intrinsics + distortion; faces
// with a vertex at Z <= 0 are skipped) and filled with cv::fillConvexPoly (1/256 px vertex
// precision). Returns 0 when no such pixel exists.
double MeshCoverage(const Mesh& mesh, const RasterShot& shot, const Rig& rig);

// Where the mesh's faces lie against the true surface, per pixel: each face projected as in
// MeshCoverage, its depth at a pixel where the pixel's ray meets the face's plane (the nearest
// face where several cover it), against the true depth there (shot.depth_mm). Faces bridging
// an occlusion edge cover pixels whose true surface lies far behind or in front of them, which
// the vertices' errors do not show.
struct MeshSurfaceStats {
  double covered_right = 0.0;  // share of MeshCoverage's object area covered within threshold
  double covered_wrong = 0.0;  // share of that area covered more than threshold off
  size_t wrong_outside_px = 0;  // covered pixels outside that area more than threshold off
};
MeshSurfaceStats EvaluateMeshSurface(const Mesh& mesh, const RasterShot& shot, const Rig& rig,
                                     double threshold_mm = 4.0);

// What the lines themselves allow: MeshCoverage of a mesh built (BuildMesh, default
// MeshOptions) from the true centres of the lit runs of the object's lines (shot.line_id) in
// every second column, each with its true id and the depth of its ray's true hit, keeping only
// the centres at least min_separation_px (rows) from the next line centre above and below in
// their column. With 0 every line counts: the coverage a perfect line finder would give. With
// 4, only lines the 3-pixel Gaussian can keep apart count.
double TrueLineCoverage(const RasterShot& shot, const Scene& scene, double min_separation_px);

}  // namespace lasersnap::sim
