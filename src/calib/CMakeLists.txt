# Calibration (issue 4): camera intrinsics from board photos, raster elevation angles from wall
# photos. Depends on core only; the CLI does the file I/O.
lasersnap_library(calib
  SRCS
    camera_calibration.cc
    raster_calibration.cc
  DEPS lasersnap_core opencv_core opencv_imgproc opencv_calib3d Eigen3::Eigen)
# ChArUco boards need the aruco module of opencv_contrib (Debian: libopencv-contrib-dev).
if(TARGET opencv_aruco)
  target_link_libraries(lasersnap_calib PRIVATE opencv_aruco)
  target_compile_definitions(lasersnap_calib PRIVATE LASERSNAP_HAVE_ARUCO=1)
  message(STATUS "calib: ChArUco support (opencv_aruco) enabled")
else()
  message(STATUS "calib: opencv_aruco not found, ChArUco boards disabled")
endif()
