lasersnap_library(io
  SRCS
    atomic_file.cc
    rig_file.cc
    mesh_io.cc
    image_io.cc
  DEPS lasersnap_core opencv_core opencv_imgproc opencv_imgcodecs)
