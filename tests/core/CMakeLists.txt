lasersnap_test(core raster_geometry SRCS raster_geometry_test.cc DEPS lasersnap_core)
lasersnap_test(core line_extraction SRCS line_extraction_test.cc DEPS lasersnap_core)
# VerticalMinimum is internal to the core library (src/core/vertical_minimum.h).
target_include_directories(test_core_line_extraction PRIVATE ${PROJECT_SOURCE_DIR}/src/core)
lasersnap_test(core cleanup SRCS cleanup_test.cc DEPS lasersnap_core)
lasersnap_test(core hole_fill SRCS hole_fill_test.cc DEPS lasersnap_core)
lasersnap_test(core memory SRCS memory_test.cc DEPS lasersnap_core)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/reconstruction_test.cc)
  lasersnap_test(core reconstruction SRCS reconstruction_test.cc
                 DEPS lasersnap_core lasersnap_io lasersnap_sim TIMEOUT 900)
endif()
lasersnap_test(core texture_alignment SRCS texture_alignment_test.cc DEPS lasersnap_core lasersnap_sim)
