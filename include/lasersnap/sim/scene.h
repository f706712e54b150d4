// Analytic scenes for the virtual rig: exact ray casting gives ground truth for every test.
//
// Every scene lives in the camera frame (SPEC section 1: x right, y down, z forward, mm) inside
// the working volume of the prototype rig (MakePrototypeRig(): lines in the image from 350 to
// 550 mm). Curved objects sit around 400-480 mm and fill a good part of the 640x480 image;
// "sphere", "head" and "pot" stand in front of a black backdrop wall at kBackdropDepthMm
// (albedo kBackdropAlbedo, IsObject() false), "plane" and "tilted-plane" fill the whole view.
// Hits are exact: sphere, planes and the head (a union of ellipsoids and a neck cylinder) in
// closed form; the pot (a spline surface of revolution) by a Lipschitz-certified march and a
// bracketed Illinois/bisection refinement to 1e-9 mm. Normals are analytic.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace lasersnap::sim {

struct Hit {
  double t = 0.0;              // ray parameter: point = origin + t * direction
  cv::Vec3d point_in_scene_mm;
  cv::Vec3d normal;            // unit, facing the ray origin
  cv::Vec3d albedo_rgb;        // diffuse reflectance per channel, 0-1 (r, g, b)
  bool is_object = true;       // false on the backdrop (same as Scene::IsObject of the point)
};

inline constexpr double kBackdropDepthMm = 900.0;  // fronto-parallel wall Z = 900 mm
inline constexpr double kBackdropAlbedo = 0.015;   // black velvet (MakeScene's default)

// A scene in the camera frame (mm). Background (a far wall) may be part of the scene.
class Scene {
 public:
  virtual ~Scene() = default;
  // Nearest hit with t > t_min along origin + t * direction (direction need not be unit).
  virtual std::optional<Hit> Intersect(const cv::Vec3d& origin, const cv::Vec3d& direction,
                                       double t_min = 1e-6) const = 0;
  // True when the point belongs to the object of interest (not the background), for
  // coverage and accuracy statistics.
  virtual bool IsObject(const cv::Vec3d& point_in_cam_mm) const = 0;
  virtual std::string Name() const = 0;
};

// Names: "sphere", "plane", "tilted-plane" (with dark patches), "head" (nose, dark brows),
// "pot" (surface of revolution). Throws Error(kUsage) for unknown names. backdrop_albedo (0-1)
// is the wall behind the sphere, head and pot: the default is black velvet; a lit room's wall
// (0.3, say) shows the raster's lines around the object, up to the photo's edges.
std::unique_ptr<Scene> MakeScene(const std::string& name, double backdrop_albedo = kBackdropAlbedo);
std::vector<std::string> SceneNames();
// One line describing the named scene (for `lasersnap simulate --list-scenes`).
std::string SceneDescription(const std::string& name);

// ---- Geometry of the named scenes (tests compute their analytic ground truth from these) ----
// "sphere": centre (0, -25, 450), radius 85, albedo 0.85 grey. Placed so that the top-most
// laser line falls on it (the paper's labelling needs the top line visible, section 4.2).
inline const cv::Vec3d kSphereCentreMm(0.0, -25.0, 450.0);
inline constexpr double kSphereRadiusMm = 85.0;
// "plane": Z = 450, albedo 0.85 grey, fills the view.
inline constexpr double kPlaneDepthMm = 450.0;
// "tilted-plane": n.X + c = 0 through (0, 0, 450) with n = normalize(0.3, -0.35, -1), albedo
// 0.85 with dark squares (albedo 0.12) of side 24 mm on a 60 mm grid in the plane.
cv::Vec3d TiltedPlaneNormal();
inline const cv::Vec3d kTiltedPlanePointMm(0.0, 0.0, 450.0);
inline constexpr double kAlbedoLight = 0.85;
inline constexpr double kAlbedoDark = 0.12;

// "pot": axis x = 0, z = kPotAxisZMm (vertical), between y = kPotTopMm and kPotBottomMm;
// the surface is hypot(x, z - kPotAxisZMm) = PotRadiusMm(y).
inline constexpr double kPotAxisZMm = 470.0, kPotTopMm = -85.0, kPotBottomMm = 85.0;
double PotRadiusMm(double y_mm);

// Building blocks, exposed for tests and for scenes assembled by other tools.
// A sphere (optionally in front of the backdrop).
std::unique_ptr<Scene> MakeSphereScene(const cv::Vec3d& centre_mm, double radius_mm,
                                       bool with_backdrop = true, double backdrop_albedo = kBackdropAlbedo);
// The plane n.X + c = 0 through point_mm (n is normalized here); dark_squares adds the
// albedo pattern of "tilted-plane".
std::unique_ptr<Scene> MakePlaneScene(const cv::Vec3d& normal, const cv::Vec3d& point_mm,
                                      bool dark_squares);

}  // namespace lasersnap::sim
