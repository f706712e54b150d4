// Cleanup (paper 4.3) alone: outliers of a known raster are found, clean samples stay, and the
// incremental Delaunay update leaves no skinny triangle untested.
#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <set>

#include <gtest/gtest.h>

#include "lasersnap/core/delaunay_2.h"
#include "lasersnap/core/reconstruction.h"

namespace lasersnap {
namespace {

constexpr double kFocalPx = 1059.9, kDepthMm = 450.0;

// Faces as sorted id triples, ids mapped through id when given: triangulations compared as sets.
std::set<std::array<int, 3>> CanonicalFaces(const std::vector<cv::Vec3i>& faces, const std::vector<int>* id = nullptr) {
  std::set<std::array<int, 3>> out;
  for (const cv::Vec3i& f : faces) {
    std::array<int, 3> a = {f[0], f[1], f[2]};
    if (id) a = {(*id)[f[0]], (*id)[f[1]], (*id)[f[2]]};
    std::sort(a.begin(), a.end());
    out.insert(a);
  }
  return out;
}

// Faces whose smallest angle, measured at the points, is below min_angle_rad and none of whose
// edges is longer than max_edge.
int CountSkinnyFaces(const std::vector<cv::Vec3i>& faces, const std::vector<cv::Point2d>& points, double min_angle_rad,
                     double max_edge) {
  int skinny = 0;
  for (const cv::Vec3i& f : faces) {
    const cv::Point2d p[3] = {points[f[0]], points[f[1]], points[f[2]]};
    bool long_edge = false;
    double smallest = CV_PI;
    for (int k = 0; k < 3; ++k) {
      const cv::Point2d a = p[(k + 1) % 3] - p[k], b = p[(k + 2) % 3] - p[k];
      if (std::hypot(a.x, a.y) > max_edge) long_edge = true;
      smallest = std::min(smallest, std::acos(a.dot(b) / (std::hypot(a.x, a.y) * std::hypot(b.x, b.y))));
    }
    skinny += !long_edge && smallest < min_angle_rad;
  }
  return skinny;
}

// A flat wall at 450 mm seen by the prototype camera: 40 lines, one sample every 2 columns.
// Every 97th sample gets the depth of a neighbouring line's plane (a wrong id moves a sample
// along its ray, off its line in the (X, Y) plane); those are the outliers.
std::vector<Sample3D> Wall(std::set<size_t>& outliers, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise_mm(0.0, 0.05);
  std::vector<Sample3D> samples;
  for (int line = 0; line < 40; ++line) {
    const double v = 60 + line * 8.0 - 240;  // pixels from the centre row
    for (int u = 100; u < 540; u += 2) {
      const double x = (u - 320) / kFocalPx, y = v / kFocalPx;
      double z = kDepthMm + noise_mm(rng);
      if (samples.size() % 97 == 50) {
        z *= (samples.size() % 2 ? 1.03 : 0.97);  // about one line spacing off in Y
        outliers.insert(samples.size());
      }
      Sample3D s;
      s.point_in_cam_mm = cv::Vec3f(static_cast<float>(x * z), static_cast<float>(y * z), static_cast<float>(z));
      s.pixel = cv::Vec2f(static_cast<float>(u), static_cast<float>(v + 240));
      s.line_id = line;
      samples.push_back(s);
    }
  }
  return samples;
}

TEST(Cleanup, RemovesWrongDepthSamplesAndKeepsTheRaster) {
  std::set<size_t> outliers;
  const std::vector<Sample3D> samples = Wall(outliers, 1);
  const CleanupResult r = RemoveOutliers(samples, CleanupOptions{});
  ASSERT_EQ(r.kept.size() + r.removed.size(), samples.size());
  // Identify removed samples by position (the result holds copies).
  size_t found = 0;
  for (const Sample3D& s : r.removed) {
    for (size_t i : outliers) found += s.point_in_cam_mm == samples[i].point_in_cam_mm;
  }
  const size_t false_alarms = r.removed.size() - found;
  std::printf("%zu outliers, %zu found, %zu clean samples removed of %zu\n", outliers.size(), found, false_alarms,
              samples.size() - outliers.size());
  EXPECT_EQ(found, outliers.size());
  // Measured 0 (with the triangles built in the (X, Y) plane: 27, at line ends, where the hull
  // made slivers across three lines).
  EXPECT_LT(false_alarms, (samples.size() - outliers.size()) / 200);  // < 0.5 %
}

// The cleanup edits the image triangulation it is given (the mesh is built on it): what it
// leaves must be the Delaunay triangulation of the samples it keeps.
TEST(Cleanup, LeavesTheTriangulationOfTheKeptSamples) {
  std::set<size_t> outliers;
  const std::vector<Sample3D> samples = Wall(outliers, 3);
  std::vector<cv::Point2d> pixels;
  for (const Sample3D& s : samples) pixels.emplace_back(s.pixel[0], s.pixel[1]);
  EditableDelaunay2D dt(pixels);
  const CleanupResult r = RemoveOutliers(samples, CleanupOptions{}, [&]() -> EditableDelaunay2D& { return dt; });
  ASSERT_GE(r.removed_index.size(), outliers.size());
  std::vector<char> removed(samples.size(), 0);
  for (const int i : r.removed_index) removed[i] = 1;
  std::vector<cv::Point2d> kept;
  std::vector<int> kept_id;
  for (size_t i = 0; i < samples.size(); ++i) {
    if (removed[i]) continue;
    kept.push_back(pixels[i]);
    kept_id.push_back(static_cast<int>(i));
  }
  // The wall's pixels form a regular grid: many cocircular quadruples, each of which two
  // triangulations may split either way. Compare the vertex sets and the face counts.
  const auto edited = CanonicalFaces(dt.Faces(), nullptr), fresh = CanonicalFaces(Delaunay2D(kept), &kept_id);
  std::set<int> edited_vertices, fresh_vertices;
  for (const auto& f : edited) edited_vertices.insert(f.begin(), f.end());
  for (const auto& f : fresh) fresh_vertices.insert(f.begin(), f.end());
  EXPECT_EQ(edited_vertices, fresh_vertices);
  EXPECT_EQ(edited.size(), fresh.size());
}

// A far wall (450 mm, columns 100-300) whose lines a nearer box (400 mm, columns 306-540) hides
// past column 300, the box's lines 3 rows lower. Blur leaves the far lines' last samples on the
// box's image: the far runs' ends are trimmed by edge_trim_px, nothing else is.
std::vector<Sample3D> WallBehindABox() {
  std::vector<Sample3D> samples;
  auto add = [&](int u, double v, double z, int line) {
    const double x = (u - 320) / kFocalPx, y = (v - 240) / kFocalPx;
    Sample3D s;
    s.point_in_cam_mm = cv::Vec3f(static_cast<float>(x * z), static_cast<float>(y * z), static_cast<float>(z));
    s.pixel = cv::Vec2f(static_cast<float>(u), static_cast<float>(v));
    s.line_id = line;
    samples.push_back(s);
  };
  for (int line = 0; line < 30; ++line) {
    for (int u = 100; u <= 300; u += 2) add(u, 60 + 8.0 * line, kDepthMm, line);
    for (int u = 306; u <= 540; u += 2) add(u, 63 + 8.0 * line, 400.0, line + 1);
  }
  return samples;
}

TEST(Cleanup, TrimsTheFarSideOfAnOcclusionEdgeOnly) {
  const std::vector<Sample3D> samples = WallBehindABox();
  CleanupOptions options;
  options.max_passes = 0;  // the edge test alone (hull slivers would remove line ends too)
  const CleanupResult r = RemoveOutliers(samples, options);
  size_t far_edge = 0, other = 0;
  for (const Sample3D& s : r.removed) {
    (s.point_in_cam_mm[2] > 420 && s.pixel[0] >= 298 ? far_edge : other) += 1;
  }
  EXPECT_EQ(far_edge, 2u * 30);  // columns 298 and 300 of each far line: within 2.5 px of its end
  EXPECT_EQ(other, 0u);          // the box's own edge, and the far wall's free end, stay whole

  options.edge_trim_px = 0.0;  // the test has teeth: without the trim, nothing goes
  EXPECT_TRUE(RemoveOutliers(samples, options).removed.empty());
}

// With passes until nothing changes, a fresh triangulation of the survivors must hold no skinny
// triangle: if the incremental update missed a changed face, one would be left.
TEST(Cleanup, IncrementalPassesLeaveNoSkinnyTriangle) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> jitter(-0.3, 0.3);
  std::vector<cv::Point2d> pts;
  for (int r = 0; r < 60; ++r) {
    for (int c = 0; c < 60; ++c) pts.emplace_back(c + jitter(rng), r + jitter(rng));
  }
  const double min_angle = 20.0 * CV_PI / 180.0;
  const std::vector<bool> removed = RemoveSkinnyTriangleVertices(pts, {}, min_angle, 2.5, 20);
  std::vector<cv::Point2d> survivors;
  for (size_t i = 0; i < pts.size(); ++i) {
    if (!removed[i]) survivors.push_back(pts[i]);
  }
  const size_t n_removed = pts.size() - survivors.size();
  EXPECT_GT(n_removed, 50u);  // the jitter makes many skinny triangles: the test has teeth
  EXPECT_LT(n_removed, pts.size() / 2);
  const int skinny = CountSkinnyFaces(Delaunay2D(survivors), survivors, min_angle, 2.5);
  std::printf("%zu of %zu removed; skinny triangles left: %d\n", n_removed, pts.size(), skinny);
  EXPECT_EQ(skinny, 0);
}

// The same on a triangulation judged in another plane (the cleanup: the image's triangulation,
// angles in the normalised (X, Y) plane): no face of what is left may be skinny there.
TEST(Cleanup, PassesJudgedInAnotherPlaneLeaveNoSkinnyFace) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> jitter(-0.3, 0.3);
  std::vector<cv::Point2d> image, metric;
  for (int r = 0; r < 60; ++r) {
    for (int c = 0; c < 60; ++c) {
      image.emplace_back(c + jitter(rng), 3.0 * r + jitter(rng));
      metric.push_back({image.back().x * (1.0 + 0.002 * r), image.back().y / 3.0});  // a gentle warp
    }
  }
  const double min_angle = 20.0 * CV_PI / 180.0;
  EditableDelaunay2D dt(image);
  const std::vector<int> removed = dt.RemoveSkinnyTriangleVertices(metric, {}, min_angle, 2.5, 20);
  EXPECT_GT(removed.size(), 50u);
  EXPECT_LT(removed.size(), image.size() / 2);
  const int skinny = CountSkinnyFaces(dt.Faces(), metric, min_angle, 2.5);
  std::printf("%zu of %zu removed; skinny faces left: %d\n", removed.size(), image.size(), skinny);
  EXPECT_EQ(skinny, 0);
}

}  // namespace
}  // namespace lasersnap

namespace lasersnap {
namespace {

// The triangulation is built along a Hilbert order with hinted insertion: it must still be
// Delaunay (no point strictly inside a triangle's circumcircle), cover every distinct point,
// and keep the lowest id of duplicate points whatever the order of insertion.
TEST(Delaunay2D, IsDelaunayAndKeepsTheLowestIdOfDuplicates) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> coord(0.0, 100.0);
  std::vector<cv::Point2d> pts(600);
  for (auto& p : pts) p = {coord(rng), coord(rng)};
  pts[400] = pts[17];
  pts[599] = pts[17];
  pts[450] = pts[451];  // the copy comes first here
  const std::vector<cv::Vec3i> faces = Delaunay2D(pts);
  std::set<int> used;
  for (const cv::Vec3i& f : faces) {
    for (int k = 0; k < 3; ++k) used.insert(f[k]);
    const cv::Point2d a = pts[f[0]], b = pts[f[1]], c = pts[f[2]];
    // Counter-clockwise, as documented.
    ASSERT_GT((b - a).cross(c - a), 0.0);
    for (size_t i = 0; i < pts.size(); ++i) {
      const cv::Point2d pa = a - pts[i], pb = b - pts[i], pc = c - pts[i];
      const double in_circle = pa.dot(pa) * pb.cross(pc) - pb.dot(pb) * pa.cross(pc) + pc.dot(pc) * pa.cross(pb);
      ASSERT_LE(in_circle, 1e-6) << "point " << i << " inside the circumcircle of a face";
    }
  }
  EXPECT_EQ(used.size(), 597u);  // 600 points, three of them copies
  EXPECT_TRUE(used.count(17) && used.count(450));
  EXPECT_FALSE(used.count(400) || used.count(599) || used.count(451));
}

// The mesh's triangulation is edited (outliers out, filled samples in) rather than rebuilt: the
// result must be the Delaunay triangulation of the final point set (unique for random points).
TEST(EditableDelaunay, EditsEqualANewTriangulation) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> coord(0.0, 100.0);
  std::vector<cv::Point2d> initial(2000);
  for (auto& p : initial) p = {coord(rng), coord(rng)};
  EditableDelaunay2D dt(initial);
  std::vector<int> final_ids;
  std::vector<cv::Point2d> final_pts;
  for (int i = 0; i < 2000; ++i) {
    if (i % 7 == 3) {
      dt.Remove(i);
    } else {
      final_ids.push_back(i);
      final_pts.push_back(initial[i]);
    }
  }
  for (int k = 0; k < 300; ++k) {
    const cv::Point2d p(coord(rng), coord(rng));
    dt.Insert(p, 5000 + k);
    final_ids.push_back(5000 + k);
    final_pts.push_back(p);
  }
  std::vector<cv::Vec3i> fresh = Delaunay2D(final_pts);
  for (cv::Vec3i& f : fresh) f = cv::Vec3i(final_ids[f[0]], final_ids[f[1]], final_ids[f[2]]);
  const auto edited = CanonicalFaces(dt.Faces());
  EXPECT_GT(edited.size(), 3500u);
  EXPECT_EQ(edited, CanonicalFaces(fresh));
}

// Ids renumbered, twice (the pipeline builds the triangulation before the samples' final
// indices are known): the faces follow the ids, and removal finds the new ones.
TEST(EditableDelaunay, IdsCanBeRenumbered) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> coord(0.0, 50.0);
  std::vector<cv::Point2d> pts(300);
  std::vector<int> sparse(300);
  for (size_t i = 0; i < pts.size(); ++i) {
    pts[i] = {coord(rng), coord(rng)};
    sparse[i] = 1000 + static_cast<int>(i);  // beyond the point count
  }
  EditableDelaunay2D dt(pts);
  dt.Renumber(sparse);
  std::vector<int> renumbered(1300, -1);
  for (int i = 0; i < 300; ++i) renumbered[1000 + i] = 2 * i;
  dt.Renumber(renumbered);
  dt.Remove(2 * 7);
  dt.Remove(7);  // an id no point has (any more): ignored
  std::vector<cv::Point2d> rest;
  std::vector<int> rest_id;
  for (int i = 0; i < 300; ++i) {
    if (i == 7) continue;
    rest.push_back(pts[i]);
    rest_id.push_back(2 * i);
  }
  EXPECT_EQ(CanonicalFaces(dt.Faces(), nullptr), CanonicalFaces(Delaunay2D(rest), &rest_id));
  // A map that leaves a point without an id is a programming error, not a silent loss.
  EXPECT_THROW(dt.Renumber(std::vector<int>(10, 0)), cv::Exception);
  EXPECT_EQ(CanonicalFaces(dt.Faces(), nullptr), CanonicalFaces(Delaunay2D(rest), &rest_id));  // untouched
}

}  // namespace
}  // namespace lasersnap
