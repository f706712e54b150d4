// The camera the calibration CLI tests render their photos with: the prototype's 640x480
// sensor, a focal length and principal point a little off the prototype's, mild distortion.
#pragma once

#include "lasersnap/core/rig.h"

namespace lasersnap::test {

inline CameraIntrinsics TrueCliCamera() {
  CameraIntrinsics cam = MakePrototypeRig().camera;
  cam.camera_matrix = cv::Matx33d(1061.0, 0, 321.7, 0, 1059.0, 238.4, 0, 0, 1);
  cam.distortion = {-0.09, 0.12, 0.0006, -0.0004, 0.0};
  return cam;
}

}  // namespace lasersnap::test
