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

# CGAL 5.5's Poisson_reconstruction_function::Cell_hint::get() forms a reference from its null
# hint pointer before the first locate (Poisson_reconstruction_function.h:265): formally UB, it
# only computes an iterator from the address and reads nothing. UBSan's null check stops the
# sanitizer run there, so that one check is off for the one CGAL file; every other check stays.
# With that flag GCC 12 also reports a false maybe-uninitialized inside boost::optional in
# CGAL's Side_of_triangle_mesh, silenced for this file in sanitizer builds only.
if(LASERSNAP_SANITIZE)
  set_source_files_properties(surface_cgal.cc PROPERTIES COMPILE_OPTIONS
                              "-fno-sanitize=null;-Wno-maybe-uninitialized")
endif()
