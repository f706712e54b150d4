// The real libgphoto2 backend on this machine: no camera is attached, so autodetection finds
// none and opening reports it cleanly (no crash, no hang, one-line message).
#include <gtest/gtest.h>

#include "lasersnap/hw/camera.h"
#include "lasersnap/hw/hw_error.h"

namespace lasersnap::hw {
namespace {

TEST(Gphoto2, AutodetectWithNoCameraAttached) {
  const std::vector<CameraInfo> cameras = DetectGphoto2Cameras();
  if (!cameras.empty()) GTEST_SKIP() << "a real camera is attached: " << cameras[0].model;
  try {
    OpenGphoto2Camera();
    FAIL() << "opened a camera that is not there";
  } catch (const HardwareError& e) {
    EXPECT_EQ(e.kind(), HwErrorKind::kNoDevice);
    const std::string msg = e.what();
    EXPECT_NE(msg.find("no camera found"), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos);
  }
  // Asking for a model by name is the same clean error.
  EXPECT_THROW(OpenGphoto2Camera("Canon PowerShot G9", "usb:"), HardwareError);
  EXPECT_THROW(OpenCamera("gphoto2", {}), HardwareError);
}

TEST(Gphoto2, EnumerationListsTheSimulatedCamera) {
  const std::vector<CameraInfo> all = EnumerateCameras(true);
  ASSERT_FALSE(all.empty());
  EXPECT_EQ(all.back().backend, "sim");
  for (const CameraInfo& c : EnumerateCameras(false)) EXPECT_NE(c.backend, "sim");
}

TEST(Webcam, MissingDeviceIsAClearError) {
  try {
    OpenWebcam("/dev/video_lasersnap_none");
    FAIL();
  } catch (const HardwareError& e) {
    EXPECT_EQ(e.kind(), HwErrorKind::kNoDevice);
  }
  EXPECT_THROW(OpenCamera("polaroid", {}), Error);
}

}  // namespace
}  // namespace lasersnap::hw
