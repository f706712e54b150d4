// Analytic scenes for the virtual rig: exact ray casting gives ground truth for every test.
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
  cv::Vec3d albedo_rgb;        // diffuse reflectance per channel, 0-1
};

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
// "pot" (surface of revolution). Throws Error(kUsage) for unknown names.
std::unique_ptr<Scene> MakeScene(const std::string& name);
std::vector<std::string> SceneNames();

}  // namespace lasersnap::sim
