# The virtual rig. Files: scene + raster_render + evaluate (raster camera and ground-truth
# evaluation, issue 2), calib_targets
# (checkerboards and walls, issue 4), turntable_render (virtual turntable, issue 7).
lasersnap_library(sim
  SRCS
    scene.cc
    raster_render.cc
    evaluate.cc
    calib_targets.cc
    turntable_render.cc
  DEPS lasersnap_core lasersnap_io opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d)
