# The turntable scanner (issue 7): frame processing, merge + mesh, calibration, two-laser
# agreement, FabScanPi import. CGAL headers are confined to surface_cgal.cc.
find_package(CGAL 5 REQUIRED)
lasersnap_library(turntable
  SRCS
    frame_processing.cc
    surface.cc
    surface_cgal.cc
    scan.cc
    fabscan.cc
    agreement.cc
    calibration.cc
  DEPS lasersnap_core lasersnap_io opencv_core opencv_imgproc opencv_calib3d Eigen3::Eigen
  PRIVATE_DEPS CGAL::CGAL)
target_compile_definitions(lasersnap_turntable PRIVATE CGAL_EIGEN3_ENABLED)
