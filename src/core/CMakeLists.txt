configure_file(${PROJECT_SOURCE_DIR}/include/lasersnap/version.h.in
               ${PROJECT_BINARY_DIR}/include/lasersnap/version.h @ONLY)

find_package(CGAL 5 REQUIRED)

# CGAL headers are slow: they are confined to delaunay_2.cc.
lasersnap_library(core
  SRCS
    rig.cc
    raster_geometry.cc
    line_extraction.cc
    segments.cc
    labelling.cc
    triangulation.cc
    delaunay_2.cc
    cleanup.cc
    hole_fill.cc
    mesh_build.cc
    reconstruction.cc
    texture_alignment.cc
    memory.cc
  DEPS opencv_core opencv_imgproc opencv_calib3d Eigen3::Eigen Threads::Threads
  PRIVATE_DEPS CGAL::CGAL)
target_include_directories(lasersnap_core PUBLIC ${PROJECT_BINARY_DIR}/include)
