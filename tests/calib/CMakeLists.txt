lasersnap_test(calib camera_calibration SRCS camera_calibration_test.cc
  DEPS lasersnap_calib lasersnap_sim)
lasersnap_test(calib raster_calibration SRCS raster_calibration_test.cc
  DEPS lasersnap_calib lasersnap_sim)
# Runs the lasersnap executable: build it first.
lasersnap_test(calib calibrate_camera_cli SRCS calibrate_camera_cli_test.cc
  DEPS lasersnap_calib lasersnap_sim lasersnap_io)
add_dependencies(test_calib_calibrate_camera_cli lasersnap)
lasersnap_test(calib calibrate_raster_cli SRCS calibrate_raster_cli_test.cc
  DEPS lasersnap_calib lasersnap_sim lasersnap_io)
add_dependencies(test_calib_calibrate_raster_cli lasersnap)
lasersnap_test(calib end_to_end SRCS end_to_end_test.cc
  DEPS lasersnap_calib lasersnap_sim lasersnap_io)
add_dependencies(test_calib_end_to_end lasersnap)
